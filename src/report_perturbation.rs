//! `flexmb report --perturbation`: the perturbation solution (zero plus first order, eqs. 30-79,
//! in both first-order forms of eq. 59: `paper` and `free-joint`) against the full nonlinear one
//! (eqs. 18-28) as the maneuver torque grows, and the run time of each, so that a user sees where
//! the perturbation approach pays and where it fails. Written as `perturbation_vs_torque.csv` and
//! drawn (log-log) as `perturbation_vs_torque.png`/`.svg` (errors) and
//! `perturbation_vs_torque_time.png`/`.svg` (wall time).
//!
//! The error measures are those `flexmb simulate --compare nonlinear` prints
//! ([`crate::compare::differences`]): per body the largest difference over the run of its angles,
//! tip position and elastic coordinates; each also relative to the nonlinear run's own range of
//! it; a row has the largest over the bodies.

use crate::cli::{ReportArgs, ReportPath};
use crate::compare::differences;
use crate::plots::{line_chart, Series};
use crate::progress::Progress;
use crate::report::write_csv;
use crate::request::{refine, run_one};
use crate::run::Run;
use crate::run::SAMPLE_STEP;
use anyhow::{bail, Context, Result};
use flexmb_runtime::integrate::{output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{FirstOrderForm, Model};
use flexmb_runtime::solution::{Options, SolutionKind};
use plotters::style::RGBColor;

/// The CSV header (a `note` column follows: empty, or why a run stopped).
pub const HEADER: &str = "torque_scale,first_order,path_perturbed,path_nonlinear,t_end,\
                          angle_err_deg,tip_err_m,q_err_m,angle_err_rel,tip_err_rel,q_err_rel,\
                          wall_perturbed_s,wall_nonlinear_s,steps_perturbed,steps_nonlinear";

/// The sweep's end time when `--t-end` is not given: past the first torque switch of the
/// three-beam maneuver (2 s), short because the generic perturbed path costs ~0.1 ms per rhs.
const DEFAULT_T_END: f64 = 2.5;

const FORMS: [(FirstOrderForm, &str); 2] = [
    (FirstOrderForm::Paper, "paper"),
    (FirstOrderForm::FreeJoint, "free-joint"),
];

/// A named column of [`Row`], for the diagram.
type Measure = (&'static str, fn(&Row) -> f64);

/// One row: a torque scale and a first-order form.
struct Row {
    scale: f64,
    form: &'static str,
    path_pert: &'static str,
    path_nl: &'static str,
    /// (angle rad, tip m, q m) absolute and relative; NaN when a run stopped.
    abs: [f64; 3],
    rel: [f64; 3],
    wall_pert: f64,
    wall_nl: f64,
    steps_pert: usize,
    steps_nl: usize,
    note: String,
}

/// The largest over the bodies of each measure, absolute and relative to the reference's range.
fn measures(model: &Model, pert: &Run, nl: &Run) -> ([f64; 3], [f64; 3]) {
    let mut abs = [0.0_f64; 3];
    let mut rel = [0.0_f64; 3];
    for d in differences(model, pert, nl) {
        for (k, (e, r)) in [
            (d.angle, d.angle_range),
            (d.tip, d.tip_range),
            (d.q, d.q_range),
        ]
        .into_iter()
        .enumerate()
        {
            abs[k] = abs[k].max(e);
            if r > 0.0 {
                rel[k] = rel[k].max(e / r);
            }
        }
    }
    (abs, rel)
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let model = Model::from_file(&args.model)?;
    let sim = &model.simulation;
    let t_end = match args.t_end {
        Some(x) if !(x > 0.0 && x.is_finite()) => {
            bail!("--t-end must be a positive number, got {x}")
        }
        Some(x) => {
            crate::simulate::check_points(x, sim.output_step.min(x), "the model's `output_step`")?;
            x
        }
        None => DEFAULT_T_END.min(sim.t_end),
    };
    if args.torque_scales.is_empty()
        || args
            .torque_scales
            .iter()
            .any(|s| !(*s > 0.0 && s.is_finite()))
    {
        bail!(
            "--torque-scales must be positive numbers, comma-separated (e.g. 0.01,0.1,1), got \
             {:?}",
            args.torque_scales
        );
    }
    if model.torquers.is_empty() {
        bail!(
            "{}: the model has no [[torquer]], so there is no maneuver torque to scale",
            args.model.display()
        );
    }
    // --path (without it: generated where the build has code for the file): the nonlinear
    // reference on that path, and each perturbed form on it where that form has generated code
    // (else on the generic path; the CSV's `path_perturbed` says which).
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    if args.path == Some(ReportPath::Both) {
        bail!(
            "--path both is for the work-precision sweep; the perturbation report runs one path: \
             use --path generated or --path generic"
        );
    }
    let (path, path_note) = crate::report::report_path(
        args,
        &model,
        &text,
        SolutionKind::Nonlinear,
        "--path generic for the generic path",
    );
    println!("{path_note}");
    let gen_nl = match path {
        ReportPath::Generic => None,
        _ => Some(
            crate::generated::code_for(&model, &text, SolutionKind::Nonlinear, None)
                .map(|_| text.as_str())
                .map_err(|e| anyhow::anyhow!("{}: {e}", args.model.display()))?,
        ),
    };
    // Each first-order form on its own generated code where it has some (the CSV's
    // `path_perturbed` says which path ran it), looked up once.
    let gen_pert = FORMS.map(|(form, _)| {
        gen_nl.filter(|_| {
            crate::generated::code_for(&model, &text, SolutionKind::Perturbed, Some(form)).is_ok()
        })
    });
    let path_name = |g: Option<&str>| if g.is_some() { "generated" } else { "generic" };
    // DOP853 at the model's tolerance: the elastic solutions are 3-5x cheaper with it than with
    // DP45, and the errors measured here are far above the integration error.
    let settings = Settings::new(IntegratorKind::Dop853, sim.rtol, sim.atol, sim.dt);
    let (grid, rows_idx) = refine(
        &output_grid(t_end, sim.output_step.min(t_end)),
        SAMPLE_STEP.max(t_end / 20_000.0),
    );
    let quiet = args.quiet;
    let mut rows = Vec::new();
    for &scale in &args.torque_scales {
        let opts = |form: Option<FirstOrderForm>| Options {
            control: None,
            torque_scale: scale,
            first_order: form,
        };
        let progress = Progress::new(quiet, t_end, vec![format!("nonlinear x{scale}")]);
        let nl = run_one(
            &model,
            SolutionKind::Nonlinear,
            &opts(None),
            &grid,
            &rows_idx,
            &settings,
            &progress,
            0,
            gen_nl,
        );
        progress.finish();
        for (fi, (form, form_name)) in FORMS.into_iter().enumerate() {
            let progress = Progress::new(
                quiet,
                t_end,
                vec![format!("perturbed ({form_name}) x{scale}")],
            );
            let pert = run_one(
                &model,
                SolutionKind::Perturbed,
                &opts(Some(form)),
                &grid,
                &rows_idx,
                &settings,
                &progress,
                0,
                gen_pert[fi],
            );
            progress.finish();
            let mut row = Row {
                scale,
                form: form_name,
                path_pert: path_name(gen_pert[fi]),
                path_nl: path_name(gen_nl),
                abs: [f64::NAN; 3],
                rel: [f64::NAN; 3],
                wall_pert: f64::NAN,
                wall_nl: f64::NAN,
                steps_pert: 0,
                steps_nl: 0,
                note: String::new(),
            };
            if let Ok(n) = &nl {
                row.wall_nl = n.wall.as_secs_f64();
                row.steps_nl = n.stats.steps;
            }
            if let Ok(p) = &pert {
                row.wall_pert = p.wall.as_secs_f64();
                row.steps_pert = p.stats.steps;
            }
            match (&pert, &nl) {
                (Ok(p), Ok(n)) => (row.abs, row.rel) = measures(&model, p, n),
                (Err(e), _) => row.note = format!("perturbed run stopped: {e}"),
                (_, Err(e)) => row.note = format!("nonlinear run stopped: {e}"),
            }
            if !quiet {
                if row.note.is_empty() {
                    eprintln!(
                        "torque x{scale} {form_name}: angle {:.3e} deg, tip {:.3e} m ({:.2e} of its \
                         range), wall {:.2} s perturbed, {:.2} s nonlinear",
                        row.abs[0].to_degrees(),
                        row.abs[1],
                        row.rel[1],
                        row.wall_pert,
                        row.wall_nl,
                    );
                } else {
                    // A stopped run has no error to show: say why instead of printing NaN.
                    eprintln!("torque x{scale} {form_name}: no comparison: {}", row.note);
                }
            }
            rows.push(row);
        }
    }

    let lines: Vec<(String, &str)> = rows
        .iter()
        .map(|r| {
            (
                format!(
                    "{:e},{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{}",
                    r.scale,
                    r.form,
                    r.path_pert,
                    r.path_nl,
                    t_end,
                    r.abs[0].to_degrees(),
                    r.abs[1],
                    r.abs[2],
                    r.rel[0],
                    r.rel[1],
                    r.rel[2],
                    r.wall_pert,
                    r.wall_nl,
                    r.steps_pert,
                    r.steps_nl
                ),
                r.note.as_str(),
            )
        })
        .collect();
    let csv = write_csv(&args.out, "perturbation_vs_torque.csv", HEADER, &lines)?;

    // Errors: colour for the measure, solid for the paper's form, dashed for the free joint.
    let log_points = |f: &dyn Fn(&Row) -> f64, form: &str| -> Vec<(f64, f64)> {
        rows.iter()
            .filter(|r| r.form == form)
            .map(|r| (r.scale, f(r)))
            .filter(|(_, v)| *v > 0.0 && v.is_finite())
            .map(|(x, v)| (x.log10(), v.log10()))
            .collect()
    };
    let mut series = Vec::new();
    let measures: [Measure; 3] = [
        ("angle", |r| r.rel[0]),
        ("tip", |r| r.rel[1]),
        ("q", |r| r.rel[2]),
    ];
    for (fi, (_, form)) in FORMS.iter().enumerate() {
        for (mi, (name, f)) in measures.iter().enumerate() {
            let points = log_points(f, form);
            if !points.is_empty() {
                series.push(Series {
                    label: Some(format!("{name}, {form}")),
                    color: COLORS[mi],
                    dashed: fi > 0,
                    points,
                });
            }
        }
    }
    let mut written = line_chart(
        &args.out.join("perturbation_vs_torque"),
        &format!(
            "Perturbed vs nonlinear: {} (t_end = {t_end} s; solid: paper (59), dashed: free joint)",
            model.name
        ),
        "log10(torque scale)",
        "log10(largest difference / nonlinear range)",
        &series,
    )?;
    // Run time: the perturbed runs of each form and the nonlinear one.
    let mut series = Vec::new();
    for (fi, (_, form)) in FORMS.iter().enumerate() {
        series.push(Series {
            label: Some(format!("perturbed, {form}")),
            color: COLORS[fi],
            dashed: false,
            points: log_points(&|r| r.wall_pert, form),
        });
    }
    series.push(Series {
        label: Some("nonlinear".into()),
        color: COLORS[2],
        dashed: true,
        points: log_points(&|r| r.wall_nl, FORMS[0].1),
    });
    series.retain(|s| !s.points.is_empty());
    written.extend(line_chart(
        &args.out.join("perturbation_vs_torque_time"),
        &format!(
            "Run time: {} (t_end = {t_end} s, dop853 rtol {:e})",
            model.name, sim.rtol
        ),
        "log10(torque scale)",
        "log10(wall s)",
        &series,
    )?);
    println!("wrote: {}, {}", csv.display(), written.join(", "));
    Ok(())
}

const COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];
