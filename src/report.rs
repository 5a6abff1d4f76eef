//! `flexmb report`: work-precision diagrams. A reference run (DOP853 at rtol 1e-12, checked
//! against rtol 1e-11: runs whose error is within 10x of their difference are marked as not
//! resolved), then every integrator over a sweep of tolerances (RK4: steps), each run's
//! error at the end and largest error over the output grid against the reference, against wall
//! time per simulated second. Written as `work_precision.csv` and drawn (log-log) as
//! `work_precision.png` and `.svg` (the diagram uses the absolute `err_max`; the CSV also has
//! the errors relative to each state component's range over the run).

use crate::cli::{ReportArgs, ReportPath, Solution};
use crate::measure::{max_nan_wins, Ranges};
use crate::plots::{line_chart, Series};
use anyhow::{bail, Context, Result};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{self, Options, SolutionKind};
use plotters::style::RGBColor;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The CSV header (a `note` column follows it on every row: empty, why a run stopped or was
/// capped, or from when an explicit method found the problem stiff). `err_end`/`err_max` are absolute max-norms (the diagram's); `err_end_rel`/`err_max_rel`
/// scale each component by its range over the reference run first (see [`Ranges`]).
pub const HEADER: &str = "integrator,path,tolerance_or_step,steps,rejected,rhs_evals,\
                          jacobian_evals,wall_s,wall_s_per_sim_s,err_end,err_max,\
                          lu_factorizations,err_end_rel,err_max_rel,jacobian";

/// The adaptive sweep: rtol 1e-4 .. 1e-10 by decades (atol = rtol * 1e-2).
const RTOLS: [f64; 7] = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10];
/// Reference and convergence-check tolerances (DOP853).
const REF_RTOL: f64 = 1e-12;
const CHECK_RTOL: f64 = 1e-11;
/// A run's error is resolved when it is at least this many times the reference's uncertainty
/// (the difference between the reference and its check).
const RESOLVED: f64 = 10.0;
/// RK4 steps: the model's output step halved this many times (including the step itself).
const RK4_STEPS: usize = 5;
/// Step cap of every sweep run, per simulated second (a run that needs more is recorded as
/// capped, not waited for).
const MAX_STEPS_PER_SIM_S: f64 = 25_000.0;

/// One integration: the states on the output grid and the statistics.
struct Trajectory {
    states: Vec<Vec<f64>>,
    stats: Stats,
    wall: f64,
}

/// Which implementation steps a run.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Impl {
    Generic,
    Generated,
}

impl Impl {
    fn name(self) -> &'static str {
        match self {
            Impl::Generic => "generic",
            Impl::Generated => "generated",
        }
    }
}

/// One row of the report.
struct Row {
    method: IntegratorKind,
    path: Impl,
    tol: f64,
    stats: Stats,
    wall: f64,
    err_end: f64,
    err_max: f64,
    err_end_rel: f64,
    err_max_rel: f64,
    note: String,
}

#[allow(clippy::too_many_arguments)]
fn run_one(
    model: &Model,
    kind: SolutionKind,
    path: Impl,
    text: &str,
    grid: &[f64],
    settings: &Settings,
) -> Result<Trajectory, (String, Stats)> {
    let opts = Options::default();
    let sol = solution::Solution::new(model, kind, &opts);
    let mut dynamics = sol.dynamics;
    if path == Impl::Generated {
        dynamics = crate::generated::dynamics_for(model, text, kind, &opts)
            .map_err(|e| (e, Stats::default()))?;
    }
    let mut states: Vec<Vec<f64>> = Vec::with_capacity(grid.len());
    let start = Instant::now();
    let res = {
        let mut obs = |_t: f64, x: &[f64]| -> Result<(), String> {
            states.push(x.to_vec());
            Ok(())
        };
        integrate(
            dynamics.as_mut(),
            sol.x0.as_slice(),
            grid,
            settings,
            &mut obs,
        )
    };
    let wall = start.elapsed().as_secs_f64();
    match res {
        Ok(stats) => Ok(Trajectory {
            states,
            stats,
            wall,
        }),
        Err(e) => Err((e.to_string(), Stats::default())),
    }
}

/// (error at the end, largest error over the grid), max-norms of the state difference (a NaN
/// wins, as in the relative measure).
fn errors(a: &[Vec<f64>], reference: &[Vec<f64>]) -> (f64, f64) {
    let norm = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, max_nan_wins)
    };
    let mut err_max: f64 = 0.0;
    for (x, y) in a.iter().zip(reference) {
        err_max = max_nan_wins(err_max, norm(x, y));
    }
    let err_end = match (a.last(), reference.last()) {
        (Some(x), Some(y)) => norm(x, y),
        _ => f64::NAN,
    };
    (err_end, err_max)
}

/// Writes `dir/name` (creating `dir`): `header,note`, then each row's fields and its note, quoted.
pub(crate) fn write_csv(
    dir: &Path,
    name: &str,
    header: &str,
    rows: &[(String, &str)],
) -> Result<PathBuf> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
    let csv = dir.join(name);
    let mut s = String::new();
    writeln!(s, "{header},note")?;
    for (fields, note) in rows {
        let note = note.replace(['"', '\n', '\r'], " ");
        writeln!(s, "{fields},\"{note}\"")?;
    }
    std::fs::write(&csv, s).with_context(|| format!("cannot write {}", csv.display()))?;
    Ok(csv)
}

/// The path of a report: `--path` as given, or without it the generated code where this build
/// has it for solution `kind` of the model file (its text checked), else the generic path; with
/// the line the report prints about it.
pub(crate) fn report_path(
    args: &ReportArgs,
    model: &Model,
    text: &str,
    kind: SolutionKind,
    other_paths: &str,
) -> (ReportPath, String) {
    let name = |p: ReportPath| match p {
        ReportPath::Generic => "generic",
        ReportPath::Generated => "generated",
        ReportPath::Both => "both",
    };
    if let Some(p) = args.path {
        return (p, format!("path: {} (--path {})", name(p), name(p)));
    }
    match crate::generated::code_for(model, text, kind, None) {
        Ok(_) => (
            ReportPath::Generated,
            format!("path: generated (the code built from the model file; {other_paths})"),
        ),
        Err(e) => (
            ReportPath::Generic,
            format!("path: generic ({})", crate::generated::reason_only(&e)),
        ),
    }
}

fn adaptive(method: IntegratorKind, rtol: f64) -> Settings {
    Settings::new(method, rtol, rtol * 1e-2, 0.0)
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
        None => sim.t_end,
    };
    let kind = match args.solution {
        Solution::Zero => SolutionKind::Zero,
        Solution::Nonlinear => SolutionKind::Nonlinear,
        // The integrated state [x0; x1] (zero order and the model's first-order form) is
        // compared, not the totals written by `flexmb simulate`.
        Solution::Perturbed => SolutionKind::Perturbed,
    };
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    let (path, path_note) = report_path(
        args,
        &model,
        &text,
        kind,
        "--path generic or both for the generic path",
    );
    println!("{path_note}");
    let paths: Vec<Impl> = match path {
        ReportPath::Generic => vec![Impl::Generic],
        ReportPath::Generated => vec![Impl::Generated],
        ReportPath::Both => vec![Impl::Generic, Impl::Generated],
    };
    if paths.contains(&Impl::Generated) {
        crate::generated::dynamics_for(&model, &text, kind, &Options::default())
            .map_err(|e| anyhow::anyhow!("{}: {e}", args.model.display()))?;
    }
    let output_step = sim.output_step.min(t_end);
    let grid = output_grid(t_end, output_step);
    let max_steps = ((MAX_STEPS_PER_SIM_S * t_end).ceil() as usize).max(10_000);
    let say = |s: String| {
        if !args.quiet {
            eprintln!("{s}");
        }
    };
    say(format!(
        "flexmb report: {} ({}), t_end = {t_end} s, {} output points, paths: {}",
        model.name,
        kind,
        grid.len(),
        paths
            .iter()
            .map(|p| p.name())
            .collect::<Vec<_>>()
            .join(", ")
    ));

    // The reference (on the first path: generic with --path both), and its convergence check.
    let ref_path = paths[0];
    let reference = run_one(
        &model,
        kind,
        ref_path,
        &text,
        &grid,
        &Settings::new(IntegratorKind::Dop853, REF_RTOL, REF_RTOL * 1e-2, 0.0),
    )
    .map_err(|(e, _)| {
        anyhow::anyhow!("the reference run (dop853, rtol {REF_RTOL:e}) stopped: {e}")
    })?;
    let check = run_one(
        &model,
        kind,
        ref_path,
        &text,
        &grid,
        &adaptive(IntegratorKind::Dop853, CHECK_RTOL),
    )
    .map_err(|(e, _)| {
        anyhow::anyhow!("the convergence check (dop853, rtol {CHECK_RTOL:e}) stopped: {e}")
    })?;
    let (_, conv) = errors(&check.states, &reference.states);
    let names = solution::Solution::new(&model, kind, &Options::default()).dynamics;
    // `beam1.V.y` -> `V`; `beam2.tip.x` would be `tip` (the state has none).
    let ranges = Ranges::of(&reference.states, |i| {
        names
            .state_name(i)
            .split('.')
            .nth(1)
            .unwrap_or("")
            .to_string()
    });
    // Where the convergence check differs most (state component, time), absolutely and relative
    // to each component's range.
    let (worst, worst_rel, conv_rel) = {
        let mut best = (0.0, 0, 0);
        let mut best_rel = (0.0, 0, 0);
        for (k, (x, y)) in check.states.iter().zip(&reference.states).enumerate() {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                if (p - q).abs() > best.0 {
                    best = ((p - q).abs(), i, k);
                }
            }
            let (e, i) = ranges.worst(x, y);
            if e > best_rel.0 {
                best_rel = (e, i, k);
            }
        }
        let at = |(_, i, k): (f64, usize, usize)| {
            format!(
                "`{}` at t = {:.3} s",
                names.state_name(i),
                grid.get(k).copied().unwrap_or(0.0)
            )
        };
        (at(best), at(best_rel), best_rel.0)
    };
    println!(
        "reference: dop853 rtol {REF_RTOL:e} ({} steps, {:.3} s); against rtol {CHECK_RTOL:e}: \
         largest difference {conv:.3e} ({worst}); relative to each component's range over \
         the run {conv_rel:.3e} ({worst_rel})",
        reference.stats.steps, reference.wall
    );
    if !conv.is_finite() {
        bail!("the reference and its convergence check differ by {conv}: no error is measurable");
    }

    let mut rows: Vec<Row> = Vec::new();
    for &path in &paths {
        let mut sweep: Vec<(IntegratorKind, f64, Settings)> = Vec::new();
        for method in [
            IntegratorKind::Dp45,
            IntegratorKind::Dop853,
            IntegratorKind::TrBdf2,
            IntegratorKind::Esdirk4,
        ] {
            for &r in &RTOLS {
                sweep.push((method, r, adaptive(method, r)));
            }
        }
        for method in [IntegratorKind::Rk4, IntegratorKind::Etdrk4] {
            for i in 0..RK4_STEPS {
                let dt = output_step / f64::powi(2.0, i as i32);
                sweep.push((method, dt, Settings::new(method, 0.0, 0.0, dt)));
            }
        }
        // Accepted steps of the last two finished runs of the method, and whether it was capped.
        let mut history: Vec<(IntegratorKind, usize)> = Vec::new();
        let mut capped: Vec<IntegratorKind> = Vec::new();
        for (method, tol, mut settings) in sweep {
            settings.max_steps = max_steps;
            // A tighter tolerance than one that hit the cap, or one whose step count (from the
            // growth of the last two) is predicted past the cap, is skipped, not waited for.
            let prev: Vec<usize> = history
                .iter()
                .filter(|(m, _)| *m == method)
                .map(|&(_, n)| n)
                .collect();
            let predicted = match prev.as_slice() {
                [.., a, b] if *a > 0 => Some(*b as f64 * (*b as f64 / *a as f64)),
                _ => None,
            };
            let skip = if capped.contains(&method) {
                Some(format!(
                    "skipped: a looser setting already hit the cap max_steps = {max_steps}"
                ))
            } else {
                predicted.filter(|&p| p > max_steps as f64).map(|p| {
                    format!("skipped: predicted {p:.0} steps, over the cap max_steps = {max_steps}")
                })
            };
            let result = match skip {
                Some(note) => Err((note, Stats::default())),
                None => run_one(&model, kind, path, &text, &grid, &settings),
            };
            let row = match result {
                Ok(tr) => {
                    history.push((method, tr.stats.steps));
                    let (err_end, err_max) = errors(&tr.states, &reference.states);
                    let (err_end_rel, err_max_rel) = ranges.errors(&tr.states, &reference.states);
                    Row {
                        method,
                        path,
                        tol,
                        wall: tr.wall,
                        err_end,
                        err_max,
                        err_end_rel,
                        err_max_rel,
                        // Hairer's stiffness test (`Stats::stiff_at`): the errors past that
                        // time are the stability limit's, not the tolerance's.
                        note: tr.stats.stiff_at.map_or(String::new(), |t| {
                            format!(
                                "stiff for {} from t = {t:.4} s: steps at its stability limit",
                                method.name()
                            )
                        }),
                        stats: tr.stats,
                    }
                }
                Err((e, stats)) => Row {
                    method,
                    path,
                    tol,
                    stats,
                    wall: f64::NAN,
                    err_end: f64::NAN,
                    err_max: f64::NAN,
                    err_end_rel: f64::NAN,
                    err_max_rel: f64::NAN,
                    // A fixed step whose count would pass the cap is refused before it runs.
                    note: if e.contains("gave up after") || e.contains("more than the cap of") {
                        capped.push(method);
                        format!("capped at max_steps = {max_steps}: {e}")
                    } else {
                        e
                    },
                },
            };
            say(format!(
                "  {:<7} {:<9} {:<8.1e} steps {:>8}  wall {:>9.4} s  err_max {:.3e}{}",
                row.method.name(),
                row.path.name(),
                row.tol,
                row.stats.steps,
                row.wall,
                row.err_max,
                if row.note.is_empty() {
                    String::new()
                } else {
                    format!("  ({})", row.note)
                }
            ));
            rows.push(row);
        }
    }

    // The reference is known only to about `conv` (how far the rtol 1e-11 run is from it): an
    // error within 10x of that is not resolved, whatever its run's tolerance.
    let unresolved = rows
        .iter_mut()
        .filter(|r| r.err_max < RESOLVED * conv)
        .map(|r| {
            let why = format!(
                "not resolved: err_max within {RESOLVED}x of the reference's own uncertainty \
                 {conv:.1e}"
            );
            r.note = if r.note.is_empty() {
                why
            } else {
                format!("{}; {why}", r.note)
            };
        })
        .count();
    if unresolved > 0 {
        println!(
            "warning: {unresolved} run{} err_max within {RESOLVED}x of {conv:.3e}, how far \
             the reference is from its rtol {CHECK_RTOL:e} check: not resolved (`not resolved` \
             in the CSV's note)",
            if unresolved == 1 { " has" } else { "s have" }
        );
    }

    let mut lines = Vec::new();
    for r in &rows {
        lines.push((
            format!(
                "{},{},{:e},{},{},{},{},{:e},{:e},{:e},{:e},{},{:e},{:e},{}",
                r.method.name(),
                r.path.name(),
                r.tol,
                r.stats.steps,
                r.stats.rejected,
                r.stats.rhs_evals,
                r.stats.jacobian_evals,
                r.wall,
                r.wall / t_end,
                r.err_end,
                r.err_max,
                r.stats.lu_factorizations,
                r.err_end_rel,
                r.err_max_rel,
                r.stats.jacobian.map_or(String::new(), |k| k.to_string())
            ),
            r.note.as_str(),
        ));
    }
    let csv = write_csv(&args.out, "work_precision.csv", HEADER, &lines)?;

    // One series per integrator (and path): log10 wall s per simulated s against log10 err_max.
    let mut series = Vec::new();
    let methods: [IntegratorKind; COLORS.len()] = IntegratorKind::ALL;
    for (pi, &path) in paths.iter().enumerate() {
        for (mi, &m) in methods.iter().enumerate() {
            let mut points: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.method == m && r.path == path)
                .filter(|r| r.wall > 0.0 && r.err_max > 0.0 && r.err_max.is_finite())
                .map(|r| ((r.wall / t_end).log10(), r.err_max.log10()))
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            if points.is_empty() {
                continue;
            }
            series.push(Series {
                label: Some(if paths.len() > 1 {
                    format!("{} ({})", m.name(), path.name())
                } else {
                    m.name().to_string()
                }),
                color: COLORS[mi],
                dashed: pi > 0,
                points,
            });
        }
    }
    // Where the reference stops resolving errors: a grey line across the runs' span.
    let span = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
    if span.0 < span.1 && conv > 0.0 {
        let floor = (RESOLVED * conv).log10();
        series.push(Series {
            // (10x the reference's uncertainty; the legend panel holds about 30 characters)
            label: Some("not resolved below".to_string()),
            color: RGBColor(150, 150, 150),
            dashed: true,
            points: vec![(span.0, floor), (span.1, floor)],
        });
    }
    let written = line_chart(
        &args.out.join("work_precision"),
        &format!(
            "Work-precision: {} ({}, t_end = {t_end} s)",
            model.name, kind
        ),
        "log10(wall s per simulated s)",
        "log10(largest error over the run)",
        &series,
    )?;
    println!("wrote: {}, {}", csv.display(), written.join(", "));
    Ok(())
}

/// One colour per integrator of the work-precision plot, in the order of its `methods`.
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];
