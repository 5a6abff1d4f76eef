//! The pictures of a zero-order run, as the paper shows them (Sec. VIII): the time-lapse
//! configuration (Fig. 5), the joint translations (Fig. 6) and the rotations (Fig. 8). Each is
//! written as PNG and SVG. The font is bundled (DejaVu Sans) so that a machine without system
//! fonts draws the same labels.

use crate::simulate::Sample;
use anyhow::{anyhow, Result};
use flexmb_runtime::model::{BodyKind, Model};
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        // NOTE: the bytes are a valid TrueType file shipped in the repository; failure here
        // would only lose the labels, so it is not fatal.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/fonts/DejaVuSans.ttf"),
        );
    });
}

const SIZE: (u32, u32) = (1000, 650);

/// One curve: label, colour, dashed, points.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub dashed: bool,
    pub points: Vec<(f64, f64)>,
}

fn palette(i: usize) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    P[i % P.len()]
}

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for s in series {
        for &(x, y) in &s.points {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-9 * a.abs().max(b.abs())).max(1e-12);
        (a - 0.05 * d, b + 0.05 * d)
    };
    (pad(x0, x1), pad(y0, y1))
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for s in series {
        let style = ShapeStyle::from(s.color).stroke_width(2);
        let anno = if s.dashed {
            chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 8, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(s.points.iter().copied(), style))?
        };
        let c = s.color;
        anno.label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Draws a line chart to `<stem>.png` and `<stem>.svg`; returns the two paths.
pub fn line_chart(
    stem: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<Vec<String>> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw_lines(
        BitMapBackend::new(&png, SIZE).into_drawing_area(),
        title,
        xlabel,
        ylabel,
        series,
    )
    .map_err(|e| anyhow!("cannot draw {}: {e}", png.display()))?;
    draw_lines(
        SVGBackend::new(&svg, SIZE).into_drawing_area(),
        title,
        xlabel,
        ylabel,
        series,
    )
    .map_err(|e| anyhow!("cannot draw {}: {e}", svg.display()))?;
    Ok(vec![png.display().to_string(), svg.display().to_string()])
}

/// Endpoints of the line that draws a body, in its body axes (beam: its two ends; rigid body:
/// the origin and the centre of mass).
fn body_segment(model: &Model, s: usize) -> (Vector3<f64>, Vector3<f64>) {
    match &model.bodies[s].kind {
        BodyKind::Beam(b) => (
            Vector3::new(b.xi[0] * b.length, 0.0, 0.0),
            Vector3::new(b.xi[1] * b.length, 0.0, 0.0),
        ),
        BodyKind::Rigid(r) => (Vector3::zeros(), r.center_of_mass),
    }
}

fn draw_time_lapse<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    model: &Model,
    samples: &[Sample],
    snapshots: &[usize],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    // Inertial X-Y projection of every body at the chosen times.
    // (snapshot index, one end, the other end)
    type Line = (usize, (f64, f64), (f64, f64));
    let mut lines: Vec<Line> = Vec::new();
    for (k, &i) in snapshots.iter().enumerate() {
        for (s, st) in samples[i].bodies.iter().enumerate() {
            let (a, b) = body_segment(model, s);
            let pa = st.r + st.c.transpose() * a;
            let pb = st.r + st.c.transpose() * b;
            lines.push((k, (pa.x, pa.y), (pb.x, pb.y)));
        }
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (_, a, b) in &lines {
        for p in [a, b] {
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
    }
    // Equal scales on both axes.
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let aspect = SIZE.0 as f64 / SIZE.1 as f64;
    let half_w = (0.55 * (x1 - x0)).max(0.55 * (y1 - y0) * aspect).max(1e-3);
    let half_h = half_w / aspect;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Time-lapse configuration (zero order), inertial X-Y",
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((cx - half_w)..(cx + half_w), (cy - half_h)..(cy + half_h))?;
    chart
        .configure_mesh()
        .x_desc("X (m)")
        .y_desc("Y (m)")
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let n = snapshots.len().max(2) - 1;
    for (k, a, b) in &lines {
        let w = *k as f64 / n as f64;
        let col = RGBColor(
            (30.0 + 200.0 * w) as u8,
            (60.0 * (1.0 - w)) as u8,
            (200.0 * (1.0 - w)) as u8,
        );
        chart.draw_series(LineSeries::new(vec![*a, *b], col.stroke_width(2)))?;
        chart.draw_series(std::iter::once(Circle::new(*a, 3, col.filled())))?;
    }
    for (k, &i) in snapshots.iter().enumerate() {
        if k == 0 || k + 1 == snapshots.len() {
            let w = k as f64 / n as f64;
            let col = RGBColor(
                (30.0 + 200.0 * w) as u8,
                (60.0 * (1.0 - w)) as u8,
                (200.0 * (1.0 - w)) as u8,
            );
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(cx, cy)], col)))?
                .label(format!("t = {:.2} s", samples[i].t))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Writes Figs. 5, 6 and 8 of the paper for a zero-order run into `dir`.
pub fn zero_order_figures(dir: &Path, model: &Model, samples: &[Sample]) -> Result<Vec<String>> {
    register_font();
    let mut written = Vec::new();
    // Fig. 5: about 20 snapshots over the run.
    let every = (samples.len() / 20).max(1);
    let mut snaps: Vec<usize> = (0..samples.len()).step_by(every).collect();
    if *snaps.last().unwrap_or(&0) != samples.len() - 1 {
        snaps.push(samples.len() - 1);
    }
    let png = dir.join("configuration.png");
    let svg = dir.join("configuration.svg");
    draw_time_lapse(
        BitMapBackend::new(&png, SIZE).into_drawing_area(),
        model,
        samples,
        &snaps,
    )
    .map_err(|e| anyhow!("cannot draw {}: {e}", png.display()))?;
    draw_time_lapse(
        SVGBackend::new(&svg, SIZE).into_drawing_area(),
        model,
        samples,
        &snaps,
    )
    .map_err(|e| anyhow!("cannot draw {}: {e}", svg.display()))?;
    written.push(png.display().to_string());
    written.push(svg.display().to_string());

    // Fig. 6: translations of the joints (the origins of the child bodies).
    let mut series = Vec::new();
    for (s, b) in model.bodies.iter().enumerate().skip(1) {
        for (c, axis) in ["X", "Y", "Z"].iter().enumerate() {
            let pts: Vec<(f64, f64)> = samples.iter().map(|p| (p.t, p.bodies[s].r[c])).collect();
            if pts.iter().all(|p| p.1.abs() < 1e-12) {
                continue;
            }
            series.push(Series {
                label: format!(
                    "{} joint {axis}{}",
                    b.name,
                    if c == 1 { " (dashed)" } else { "" }
                ),
                color: palette(s - 1),
                dashed: c == 1,
                points: pts,
            });
        }
    }
    written.extend(line_chart(
        &dir.join("joint_translations"),
        "Joint translations (zero order)",
        "t (s)",
        "inertial position (m)",
        &series,
    )?);

    // Fig. 8: rotations of the bodies (every 1-2-3 angle that moves).
    let mut series = Vec::new();
    for (s, b) in model.bodies.iter().enumerate() {
        for k in 0..3 {
            let pts: Vec<(f64, f64)> = samples
                .iter()
                .map(|p| (p.t, p.bodies[s].theta[k].to_degrees()))
                .collect();
            let first = pts[0].1;
            if k < 2 && pts.iter().all(|p| (p.1 - first).abs() < 1e-9) {
                continue;
            }
            series.push(Series {
                label: format!(
                    "{} theta.{}{}",
                    b.name,
                    k + 1,
                    if k != 2 { " (dashed)" } else { "" }
                ),
                color: palette(s),
                dashed: k != 2,
                points: pts,
            });
        }
    }
    written.extend(line_chart(
        &dir.join("rotations"),
        "Rotations of the bodies, 1-2-3 angles (zero order)",
        "t (s)",
        "angle (deg)",
        &series,
    )?);
    Ok(written)
}
