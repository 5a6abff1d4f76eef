//! The pictures of a run, as the paper shows them for the three-beam example (Sec. VIII), for any
//! model: the time-lapse configuration (Fig. 5), the joint translations (Fig. 6) and the rotations
//! (Fig. 8); for the perturbed and nonlinear solutions also each child's translations (Fig. 7),
//! the rotations and every body's elastic coordinates (Figs. 10-13), uncontrolled against
//! controlled. Each is written as PNG and SVG. The font is bundled (DejaVu Sans) so that a machine
//! without system fonts draws the same labels.

use crate::run::{Run, Sample};
use anyhow::{anyhow, Result};
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::model::{BodyKind, Model};
use nalgebra::{DVector, Vector3};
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

/// Width of the legend panel at the right of every picture (px).
const LEGEND_W: u32 = 235;

/// One curve: legend label (none: no legend entry), colour, dashed, points. A series with no
/// points is a legend entry only (e.g. what the dashed style means).
pub struct Series {
    pub label: Option<String>,
    pub color: RGBColor,
    pub dashed: bool,
    pub points: Vec<(f64, f64)>,
}

/// Draws the legend entries of `series` (label, colour, line style) down the panel `side`.
fn draw_legend<DB: DrawingBackend>(
    side: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor, bool)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = ("sans-serif", 15).into_font().color(&BLACK);
    for (i, (label, c, dashed)) in entries.iter().enumerate() {
        let y = 30 + 24 * i as i32;
        let st = c.stroke_width(2);
        let pieces: &[(i32, i32)] = if *dashed {
            &[(5, 12), (16, 23), (27, 34)]
        } else {
            &[(5, 34)]
        };
        for &(a, b) in pieces {
            side.draw(&PathElement::new(vec![(a, y), (b, y)], st))?;
        }
        side.draw(&Text::new(label.clone(), (42, y - 8), font.clone()))?;
    }
    Ok(())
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

/// Tick labels with as many decimals as the axis range needs, and never `-0.0`.
fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let step = (hi - lo).abs() / 10.0;
    let decimals = if step > 0.0 {
        (-step.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        2
    };
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    }
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let (plot, side) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut chart = ChartBuilder::on(&plot)
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let (fx, fy) = (tick_formatter(x0, x1), tick_formatter(y0, y1));
    chart
        .configure_mesh()
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for s in series {
        let style = ShapeStyle::from(s.color).stroke_width(2);
        if s.dashed {
            chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 8, 5, style))?;
        } else {
            chart.draw_series(LineSeries::new(s.points.iter().copied(), style))?;
        }
    }
    let entries: Vec<(String, RGBColor, bool)> = series
        .iter()
        .filter_map(|s| s.label.clone().map(|l| (l, s.color, s.dashed)))
        .collect();
    draw_legend(&side, &entries)?;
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

/// Points at which a body is drawn, in its body axes, with the shape functions there: a beam at
/// 11 points along it (its elastic displacement `Phi(xi) q` is added, eq. 12); a rigid body as the
/// line from its origin to its centre of mass.
fn body_stations(model: &Model) -> Vec<Vec<(Vector3<f64>, nalgebra::DMatrix<f64>)>> {
    model
        .bodies
        .iter()
        .map(|b| {
            let ig = Integrals::of_body(b);
            match &b.kind {
                BodyKind::Beam(bm) => (0..=10)
                    .map(|i| {
                        let xi = bm.xi[0] + (bm.xi[1] - bm.xi[0]) * i as f64 / 10.0;
                        (Vector3::new(xi * bm.length, 0.0, 0.0), ig.phi_at(xi))
                    })
                    .collect(),
                BodyKind::Rigid(r) => vec![
                    (Vector3::zeros(), ig.phi_at(0.0)),
                    (r.center_of_mass, ig.phi_at(0.0)),
                ],
                // Its origin, then its nodes in the file's order.
                BodyKind::Modal(_) => {
                    std::iter::once((Vector3::zeros(), nalgebra::DMatrix::zeros(3, ig.n_q)))
                        .chain(ig.nodes.iter().map(|(p, phi, _)| (*p, phi.clone())))
                        .collect()
                }
            }
        })
        .collect()
}

/// Inertial X-Y polylines of every body at sample `smp`, elastic displacements times `scale`.
fn body_polylines(
    stations: &[Vec<(Vector3<f64>, nalgebra::DMatrix<f64>)>],
    smp: &Sample,
    scale: f64,
) -> Vec<Vec<(f64, f64)>> {
    smp.bodies
        .iter()
        .zip(stations)
        .map(|(st, pts)| {
            let q = DVector::from_column_slice(&st.q);
            pts.iter()
                .map(|(x, phi)| {
                    let mut local = *x;
                    if !st.q.is_empty() {
                        let d = phi * &q;
                        local += scale * Vector3::new(d[0], d[1], d[2]);
                    }
                    let p = st.r + st.c.transpose() * local;
                    (p.x, p.y)
                })
                .collect()
        })
        .collect()
}

/// The largest elastic displacement of any drawn point over the samples (m).
fn largest_deflection(
    stations: &[Vec<(Vector3<f64>, nalgebra::DMatrix<f64>)>],
    samples: &[Sample],
) -> f64 {
    let mut m: f64 = 0.0;
    for smp in samples {
        for (st, pts) in smp.bodies.iter().zip(stations) {
            if st.q.is_empty() {
                continue;
            }
            let q = DVector::from_column_slice(&st.q);
            for (_, phi) in pts {
                m = m.max((phi * &q).norm());
            }
        }
    }
    m
}

/// A round factor (1, 2 or 5 times a power of ten) that makes the largest elastic displacement
/// about 10% of the largest body, or 1 if it is visible as it is.
fn exaggeration(deflection: f64, scene: f64) -> f64 {
    if deflection.is_nan() || deflection <= 0.0 || deflection >= 0.05 * scene {
        return 1.0;
    }
    let want = 0.1 * scene / deflection;
    let p = 10f64.powf(want.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&k| k <= want)
        .unwrap_or(p)
        .max(1.0)
}

/// One frame of the time-lapse: the sample index and every body's X-Y polyline.
type Snapshot = (usize, Vec<Vec<(f64, f64)>>);

fn draw_time_lapse<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    samples: &[Sample],
    lines: &[Snapshot],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let (plot, side) = root.split_horizontally(SIZE.0 - LEGEND_W);
    let (w, h) = plot.dim_in_pixel();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (_, bodies) in lines {
        for p in bodies.iter().flatten() {
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
    }
    // Equal scales on both axes.
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    // The plotting area is the panel less the label areas and margins.
    let aspect = (w as f64 - 90.0) / (h as f64 - 75.0);
    let half_w = (0.55 * (x1 - x0)).max(0.55 * (y1 - y0) * aspect).max(1e-3);
    let half_h = half_w / aspect;
    let mut chart = ChartBuilder::on(&plot)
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
    let n = lines.len().max(2) - 1;
    let colour = |k: usize| {
        let w = k as f64 / n as f64;
        RGBColor(
            (30.0 + 200.0 * w) as u8,
            (60.0 * (1.0 - w)) as u8,
            (200.0 * (1.0 - w)) as u8,
        )
    };
    for (k, (_, bodies)) in lines.iter().enumerate() {
        let col = colour(k);
        for pts in bodies {
            chart.draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))?;
            chart.draw_series(std::iter::once(Circle::new(pts[0], 3, col.filled())))?;
        }
    }
    let last = lines.len() - 1;
    let entries: Vec<(String, RGBColor, bool)> = [0, last]
        .iter()
        .map(|&k| {
            (
                format!("t = {:.2} s", samples[lines[k].0].t),
                colour(k),
                false,
            )
        })
        .chain(std::iter::once((
            "dot: body-axes origin".to_string(),
            WHITE,
            false,
        )))
        .collect();
    draw_legend(&side, &entries)?;
    root.present()?;
    Ok(())
}

/// Fig. 5: about 20 snapshots of the run, every beam drawn through 11 points with its elastic
/// displacement (exaggerated, and the caption says by how much, when it would not show).
fn configuration(dir: &Path, model: &Model, solution: &str, run: &Run) -> Result<Vec<String>> {
    let samples = &run.samples;
    let rows = &run.rows;
    let every = (rows.len() / 20).max(1);
    let mut snaps: Vec<usize> = rows.iter().step_by(every).copied().collect();
    if *snaps.last().unwrap_or(&0) != samples.len() - 1 {
        snaps.push(samples.len() - 1);
    }
    let stations = body_stations(model);
    let scene = model
        .bodies
        .iter()
        .map(|b| match &b.kind {
            BodyKind::Beam(bm) => bm.length,
            BodyKind::Rigid(r) => r.center_of_mass.norm(),
            BodyKind::Modal(m) => m.size(),
        })
        .fold(0.0, f64::max);
    let scale = exaggeration(largest_deflection(&stations, samples), scene);
    let lines: Vec<Snapshot> = snaps
        .iter()
        .map(|&i| (i, body_polylines(&stations, &samples[i], scale)))
        .collect();
    let mut title = format!("Time-lapse configuration ({solution}");
    if solution != "zero" {
        title.push_str(&format!(", {}", run.label()));
    }
    title.push_str("), inertial X-Y");
    if scale > 1.0 {
        title.push_str(&format!("; elastic displacement x{scale}"));
    }
    let png = dir.join("configuration.png");
    let svg = dir.join("configuration.svg");
    draw_time_lapse(
        BitMapBackend::new(&png, SIZE).into_drawing_area(),
        &title,
        samples,
        &lines,
    )
    .map_err(|e| anyhow!("cannot draw {}: {e}", png.display()))?;
    draw_time_lapse(
        SVGBackend::new(&svg, SIZE).into_drawing_area(),
        &title,
        samples,
        &lines,
    )
    .map_err(|e| anyhow!("cannot draw {}: {e}", svg.display()))?;
    Ok(vec![png.display().to_string(), svg.display().to_string()])
}

/// Fig. 6: translations of the joints (the origins of the child bodies) of one run.
fn joint_translations(dir: &Path, model: &Model, solution: &str, run: &Run) -> Result<Vec<String>> {
    let samples = &run.samples;
    let mut series = Vec::new();
    for (s, b) in model.bodies.iter().enumerate().skip(1) {
        for (c, axis) in ["X", "Y", "Z"].iter().enumerate() {
            let pts: Vec<(f64, f64)> = samples.iter().map(|p| (p.t, p.bodies[s].r[c])).collect();
            if pts.iter().all(|p| p.1.abs() < 1e-12) {
                continue;
            }
            series.push(Series {
                label: Some(format!(
                    "{} joint {axis}{}",
                    b.name,
                    if c == 1 { " (dashed)" } else { "" }
                )),
                color: palette(s - 1),
                dashed: c == 1,
                points: pts,
            });
        }
    }
    let which = if solution == "zero" {
        "zero order".to_string()
    } else {
        format!("{solution}, {}", run.label())
    };
    line_chart(
        &dir.join("joint_translations"),
        &format!("Joint translations ({which})"),
        "t (s)",
        "inertial position (m)",
        &series,
    )
}

/// Fig. 8 of a zero-order run: every 1-2-3 angle that moves.
fn rotations_zero(dir: &Path, model: &Model, samples: &[Sample]) -> Result<Vec<String>> {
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
                label: Some(format!(
                    "{} theta.{}{}",
                    b.name,
                    k + 1,
                    if k != 2 { " (dashed)" } else { "" }
                )),
                color: palette(s),
                dashed: k != 2,
                points: pts,
            });
        }
    }
    line_chart(
        &dir.join("rotations"),
        "Rotations of the bodies, 1-2-3 angles (zero order)",
        "t (s)",
        "angle (deg)",
        &series,
    )
}

/// The runs of a comparison, controlled first (solid), then uncontrolled (dashed).
fn ordered<'a>(main: &'a Run, other: Option<&'a Run>) -> Vec<&'a Run> {
    let mut runs: Vec<&Run> = std::iter::once(main).chain(other).collect();
    runs.sort_by_key(|r| !r.controlled);
    runs
}

/// What the line styles mean, for a caption: `controlled and uncontrolled` or the one run's.
fn style_note(runs: &[&Run]) -> String {
    runs.iter()
        .map(|r| r.label())
        .collect::<Vec<_>>()
        .join(" and ")
}

/// Legend entries (no points) that say which line style is which run, after a blank line.
fn style_entries(runs: &[&Run]) -> Vec<Series> {
    if runs.len() < 2 {
        return Vec::new();
    }
    let mut v = vec![Series {
        label: Some(String::new()),
        color: WHITE,
        dashed: false,
        points: Vec::new(),
    }];
    v.extend(runs.iter().enumerate().map(|(i, r)| Series {
        label: Some(format!(
            "{} ({})",
            r.label(),
            if i == 0 { "solid" } else { "dashed" }
        )),
        color: RGBColor(60, 60, 60),
        dashed: i > 0,
        points: Vec::new(),
    }));
    v
}

/// Series of one quantity for every run: the first solid and named in the legend (the colour
/// stands for the quantity), the others dashed (see [`style_entries`]).
fn compare(
    runs: &[&Run],
    label: &str,
    color: RGBColor,
    value: impl Fn(&Sample) -> f64,
) -> Vec<Series> {
    runs.iter()
        .enumerate()
        .map(|(i, r)| Series {
            label: (i == 0).then(|| label.to_string()),
            color,
            dashed: i > 0,
            points: r.samples.iter().map(|s| (s.t, value(s))).collect(),
        })
        .collect()
}

/// Writes the pictures of a run (and its counterpart with the other control setting, if any)
/// into `dir`; returns the files written.
pub fn figures(
    dir: &Path,
    model: &Model,
    solution: &str,
    main: &Run,
    other: Option<&Run>,
) -> Result<Vec<String>> {
    register_font();
    let mut written = configuration(dir, model, solution, main)?;
    written.extend(joint_translations(dir, model, solution, main)?);
    if solution == "zero" {
        written.extend(rotations_zero(dir, model, &main.samples)?);
        return Ok(written);
    }
    let runs = ordered(main, other);
    let note = style_note(&runs);

    // Fig. 7: the inertial X and Y (and Z, if it moves) of each child's origin.
    for (s, b) in model.bodies.iter().enumerate().skip(1) {
        let mut series = Vec::new();
        for (c, axis) in ["X", "Y", "Z"].iter().enumerate() {
            let moves = runs
                .iter()
                .any(|r| r.samples.iter().any(|p| p.bodies[s].r[c].abs() > 1e-12));
            if c == 2 && !moves {
                continue;
            }
            series.extend(compare(&runs, axis, palette(c), |p| p.bodies[s].r[c]));
        }
        series.extend(style_entries(&runs));
        written.extend(line_chart(
            &dir.join(format!("translations_{}", b.name)),
            &format!("Translations of {} ({solution}, {note})", b.name),
            "t (s)",
            "inertial position of the hinge (m)",
            &series,
        )?);
    }

    // Fig. 9: theta.3 of every body, and any other angle that moves.
    let mut series = Vec::new();
    let mut colour = 0;
    for (s, b) in model.bodies.iter().enumerate() {
        for k in 0..3 {
            let moves = runs.iter().any(|r| {
                let first = r.samples[0].bodies[s].theta[k];
                r.samples
                    .iter()
                    .any(|p| (p.bodies[s].theta[k] - first).abs() > 1e-9)
            });
            if k < 2 && !moves {
                continue;
            }
            series.extend(compare(
                &runs,
                &format!("{} theta.{}", b.name, k + 1),
                palette(colour),
                |p| p.bodies[s].theta[k].to_degrees(),
            ));
            colour += 1;
        }
    }
    series.extend(style_entries(&runs));
    written.extend(line_chart(
        &dir.join("rotations"),
        &format!("Rotations of the bodies, 1-2-3 angles ({solution}, {note})"),
        "t (s)",
        "angle (deg)",
        &series,
    )?);

    // Figs. 10-13: the elastic coordinates of each body.
    for (s, b) in model.bodies.iter().enumerate() {
        let n = main.samples[0].bodies[s].q.len();
        if n == 0 {
            continue;
        }
        let mut series = Vec::new();
        for k in 0..n {
            series.extend(compare(&runs, &format!("q.{}", k + 1), palette(k), |p| {
                p.bodies[s].q[k]
            }));
        }
        series.extend(style_entries(&runs));
        written.extend(line_chart(
            &dir.join(format!("elastic_{}", b.name)),
            &format!("Elastic coordinates of {} ({solution}, {note})", b.name),
            "t (s)",
            "q (m)",
            &series,
        )?);
    }
    Ok(written)
}

/// Perturbed (solid) against nonlinear (dashed): the elastic coordinates of each body and the
/// rotations, `perturbed_vs_nonlinear_<body>` and `perturbed_vs_nonlinear_rotations`.
pub fn perturbed_vs_nonlinear(
    dir: &Path,
    model: &Model,
    pert: &Run,
    nl: &Run,
) -> Result<Vec<String>> {
    register_font();
    let mut written = Vec::new();
    let legend = || {
        vec![
            Series {
                label: Some(String::new()),
                color: WHITE,
                dashed: false,
                points: Vec::new(),
            },
            Series {
                label: Some("perturbed (solid)".into()),
                color: RGBColor(60, 60, 60),
                dashed: false,
                points: Vec::new(),
            },
            Series {
                label: Some("nonlinear (dashed)".into()),
                color: RGBColor(60, 60, 60),
                dashed: true,
                points: Vec::new(),
            },
        ]
    };
    let pair = |label: String, color: RGBColor, f: &dyn Fn(&Sample) -> f64| {
        vec![
            Series {
                label: Some(label),
                color,
                dashed: false,
                points: pert.samples.iter().map(|s| (s.t, f(s))).collect(),
            },
            Series {
                label: None,
                color,
                dashed: true,
                points: nl.samples.iter().map(|s| (s.t, f(s))).collect(),
            },
        ]
    };
    for (s, b) in model.bodies.iter().enumerate() {
        let n = pert.samples[0].bodies[s].q.len();
        if n == 0 {
            continue;
        }
        let mut series = Vec::new();
        for k in 0..n {
            series.extend(pair(format!("q.{}", k + 1), palette(k), &|p: &Sample| {
                p.bodies[s].q[k]
            }));
        }
        series.extend(legend());
        written.extend(line_chart(
            &dir.join(format!("perturbed_vs_nonlinear_{}", b.name)),
            &format!(
                "Generalized displacements of {}, perturbed vs nonlinear ({})",
                b.name,
                pert.label()
            ),
            "t (s)",
            "q (m)",
            &series,
        )?);
    }
    let mut series = Vec::new();
    for (s, b) in model.bodies.iter().enumerate() {
        series.extend(pair(
            format!("{} theta.3", b.name),
            palette(s),
            &|p: &Sample| p.bodies[s].theta[2].to_degrees(),
        ));
    }
    series.extend(legend());
    written.extend(line_chart(
        &dir.join("perturbed_vs_nonlinear_rotations"),
        &format!("Rotations, perturbed vs nonlinear ({})", pert.label()),
        "t (s)",
        "theta.3 (deg)",
        &series,
    )?);
    Ok(written)
}
