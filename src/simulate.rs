//! `flexmb simulate`: load a model, run it (and, for a controlled model, its counterpart with
//! the other control setting), write the `states*.csv` files, draw, summarize.
//!
//! Every solution is built through [`flexmb_runtime::solution::Solution`], so that the output,
//! pictures and summary are written once for all of them.

use crate::cli::{
    CompareArg, ControlArg, FirstOrderArg, IntegratorArg, PathArg, SimulateArgs, Solution,
};
use crate::compare::difference_report;
use crate::csv::{write_estimate_csv, write_states_csv};
use crate::progress::Progress;
use crate::request::{resolve, run_one, Names, PathKind, Request, Resolved};
use crate::run::{control_moot, Run, Stop};
use crate::summary::{counted, print_run};
use anyhow::{bail, Context, Result};
use flexmb_runtime::integrate::{IntegratorKind, Settings};
use flexmb_runtime::model::{ControlLaw, FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, SolutionKind};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Refuses a command-line end time whose output grid would have more points than a run takes
/// (`flexmb_runtime::integrate::MAX_OUTPUT_POINTS`; `--t-end 1e9` aborted on 400 GB).
pub(crate) fn check_points(t_end: f64, step: f64, what_step: &str) -> Result<()> {
    flexmb_runtime::integrate::check_output_points(t_end, step, "--t-end", what_step)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Refuses a command-line `--rtol` below what the adaptive methods resolve.
pub(crate) fn check_rtol(rtol: f64) -> Result<()> {
    if rtol < flexmb_runtime::integrate::MIN_RTOL {
        bail!(
            "--rtol: {}",
            flexmb_runtime::integrate::rtol_too_small(rtol)
        );
    }
    Ok(())
}

/// The runtime's solution for the command line's `--solution`.
fn solution_kind(s: Solution) -> SolutionKind {
    match s {
        Solution::Zero => SolutionKind::Zero,
        Solution::Nonlinear => SolutionKind::Nonlinear,
        Solution::Perturbed => SolutionKind::Perturbed,
    }
}

fn solution_name(s: Solution) -> &'static str {
    match s {
        Solution::Zero => "zero",
        Solution::Perturbed => "perturbed",
        Solution::Nonlinear => "nonlinear",
    }
}

/// What the stop `e` of the run of `model` (`kind`, the options `opts` of a control setting)
/// can learn about its cause ([`crate::cause::explain`]): the control-off run `other` where it
/// ran alongside, else reruns up to the stop on the same `grid`, `settings` and path.
#[allow(clippy::type_complexity)]
fn cause_of(
    e: &Stop,
    (model, kind, opts): (&Model, SolutionKind, &dyn Fn(bool) -> Options),
    (control, wall, other): (bool, std::time::Duration, Option<&Result<Run, Stop>>),
    (grid, rows, settings, generated): (&[f64], &[usize], &Settings, Option<&str>),
) -> Vec<String> {
    use crate::cause::{explain, Stopped, Trial};
    let Some(t) = e.t else {
        return Vec::new();
    };
    let controlled = control && !control_moot(model, kind);
    let stopped = Stopped {
        t,
        controlled,
        fixed_step: settings.method.is_fixed_step().then_some(settings.dt),
        wall,
    };
    // The control-off run passed the stop if it finished or stopped later.
    let passed = |r: &Result<Run, Stop>| match r {
        Ok(_) => Ok(()),
        Err(s) if s.t.is_some_and(|u| u > t) => Ok(()),
        Err(s) => Err(s.clone()),
    };
    let control_off = other.filter(|_| controlled).map(passed);
    // The grid up to the stop, the stop itself its last point.
    let mut until: Vec<f64> = grid.iter().copied().filter(|&g| g < t).collect();
    until.push(t);
    let mut rerun = |trial: Trial| -> Result<(), Stop> {
        let (o, mut s) = (opts(control), settings.clone());
        let o = match trial {
            Trial::ControlOff => opts(false),
            Trial::QuarterStep => {
                s.dt = settings.dt / 4.0;
                o
            }
        };
        let quiet = Progress::new(true, t, vec![String::new()]);
        run_one(model, kind, &o, &until, rows, &s, &quiet, 0, generated).map(drop)
    };
    let law_modes = || {
        let v = flexmb_runtime::control::modes::closed_loop(model, FirstOrderForm::FreeJoint)
            .ok()??;
        let g = v.growing().into_iter().find(|g| g.by_the_law)?;
        Some(format!(
            "modes at {:.3}-{:.3} Hz ({}) grow at up to {:.3} 1/s in the free-joint \
             linearization",
            g.frequency_hz.0,
            g.frequency_hz.1,
            g.dominant.join(", "),
            g.growth
        ))
    };
    explain(&stopped, control_off, &mut rerun, &law_modes)
}

/// The request of `flexmb simulate`'s flags.
fn request(args: &SimulateArgs) -> Request {
    Request {
        solution: solution_kind(args.solution),
        control: args.control.map(|c| c == ControlArg::On),
        integrator: args.integrator.map(|i| match i {
            IntegratorArg::Rk4 => IntegratorKind::Rk4,
            IntegratorArg::Dp45 => IntegratorKind::Dp45,
            IntegratorArg::Dop853 => IntegratorKind::Dop853,
            IntegratorArg::TrBdf2 => IntegratorKind::TrBdf2,
            IntegratorArg::Esdirk4 => IntegratorKind::Esdirk4,
            IntegratorArg::Etdrk4 => IntegratorKind::Etdrk4,
        }),
        rtol: args.rtol,
        atol: args.atol,
        dt: args.dt,
        t_end: args.t_end,
        relinearize: args.relinearize,
        first_order: args.first_order.map(|f| match f {
            FirstOrderArg::Paper => FirstOrderForm::Paper,
            FirstOrderArg::FreeJoint => FirstOrderForm::FreeJoint,
        }),
        torque_scale: args.torque_scale,
        path: args.path.map(|p| match p {
            PathArg::Generic => PathKind::Generic,
            PathArg::Generated => PathKind::Generated,
        }),
    }
}

/// What `flexmb simulate` says of the run of `resolved` (of `model`, read from `file`) that
/// stopped with `e` after `wall`: which run, why, and what it can learn about the cause
/// ([`crate::cause::explain`]; `other`, the run with the other control setting, where it ran).
pub fn stop_message(
    model: &Model,
    file: &Path,
    resolved: &Resolved,
    e: &Stop,
    wall: std::time::Duration,
    other: Option<&Result<Run, Stop>>,
) -> String {
    let (kind, control) = (resolved.kind, resolved.control);
    let on_off = match (control_moot(model, kind), control) {
        (true, _) => "control n/a",
        (false, true) => "control on",
        (false, false) => "control off",
    };
    let why = cause_of(
        e,
        (model, kind, &|c| resolved.options(c)),
        (control, wall, other),
        (
            &resolved.grid,
            &resolved.rows,
            &resolved.settings,
            resolved.generated.as_deref(),
        ),
    );
    let mut err = format!(
        "the {} run ({kind}, {on_off}) of {} stopped: {e}",
        resolved.method.name(),
        file.display()
    );
    for line in why {
        err.push_str("\n  ");
        err.push_str(&line);
    }
    err
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    let model = Model::from_file(&args.model)?;
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    let resolved = resolve(&model, &text, &request(args), Names::Flags)?;
    let Resolved {
        kind,
        method,
        ref settings,
        t_end,
        ref grid,
        ref rows,
        control,
        ref generated,
        ref path_note,
        torque_scale,
        ..
    } = resolved;
    let opts = |c: bool| resolved.options(c);
    // The zero-order problem has no elastic motion, so the actuators' feedback does nothing.
    let compare = kind != SolutionKind::Zero
        && model.control.law != ControlLaw::None
        && !model.actuators.is_empty()
        && !args.no_compare_control;
    let name = solution_name(args.solution);
    // Flags this run does not use, said in the summary rather than dropped in silence.
    let mut unused = Vec::new();
    if method.is_fixed_step() {
        for (flag, given) in [
            ("--rtol", args.rtol.is_some()),
            ("--atol", args.atol.is_some()),
        ] {
            if given {
                unused.push(format!(
                    "{flag} (a fixed-step method, {}, takes none)",
                    method.name()
                ));
            }
        }
    } else if args.dt.is_some() {
        unused.push(format!("--dt (only the fixed-step methods rk4 and etdrk4 take one; {} adapts its step to --rtol)", method.name()));
    }
    if args.relinearize.is_some() && method != IntegratorKind::Etdrk4 {
        unused.push(format!(
            "--relinearize (only etdrk4 has a linear part to form again; {} has none)",
            method.name()
        ));
    }
    if args.first_order.is_some() && kind == SolutionKind::Zero {
        unused.push("--first-order (the zero-order solution has no first order)".to_string());
    }

    let moot = control_moot(&model, kind);
    let on_off = |c: bool| match (moot, c) {
        (true, _) => "control n/a",
        (false, true) => "control on",
        (false, false) => "control off",
    };
    let mut labels = vec![on_off(control).to_string()];
    if compare {
        labels.push(on_off(!control).to_string());
    }
    let progress = Progress::new(args.quiet, t_end, labels);
    if args.compare.is_some() && kind != SolutionKind::Perturbed {
        bail!("--compare nonlinear compares a perturbed run with the nonlinear one; add --solution perturbed");
    }
    // The two control settings are independent runs: one on a second thread.
    let started = Instant::now();
    let (main, other) = std::thread::scope(|scope| {
        let other = compare.then(|| {
            let (model, grid, rows, settings, progress) =
                (&model, &grid, &rows, &settings, &progress);
            let o = opts(!control);
            let generated = generated.as_deref();
            scope.spawn(move || {
                run_one(
                    model, kind, &o, grid, rows, settings, progress, 1, generated,
                )
            })
        });
        let main = run_one(
            &model,
            kind,
            &opts(control),
            &grid,
            &rows,
            &settings,
            &progress,
            0,
            generated.as_deref(),
        );
        let other = other.map(|h| {
            h.join()
                .unwrap_or_else(|_| Err(Stop::from("the run panicked".to_string())))
        });
        (main, other)
    });
    progress.finish();
    let stopped = |c: bool, e: Stop| {
        anyhow::anyhow!(
            "the {} run ({name}, {}) of {} stopped: {e}",
            method.name(),
            on_off(c),
            args.model.display()
        )
    };
    let main = match main {
        Ok(run) => run,
        Err(e) => bail!(
            "{}",
            stop_message(
                &model,
                &args.model,
                &resolved,
                &e,
                started.elapsed(),
                other.as_ref()
            )
        ),
    };
    // --compare nonlinear: the reference run, same control setting, same grid.
    let reference = match args.compare {
        Some(CompareArg::Nonlinear) => {
            let progress = Progress::new(args.quiet, t_end, vec!["nonlinear reference".into()]);
            let r = run_one(
                &model,
                SolutionKind::Nonlinear,
                &opts(control),
                &grid,
                &rows,
                &settings,
                &progress,
                0,
                // On the generated path the reference is the generated nonlinear solution too.
                generated.as_deref(),
            )
            .map_err(|e| {
                anyhow::anyhow!(
                    "the nonlinear reference run of {} stopped: {e}",
                    args.model.display()
                )
            })?;
            progress.finish();
            Some(r)
        }
        None => None,
    };
    let other = other.transpose().map_err(|e| stopped(!control, e))?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))?;
    let mut written = Vec::new();
    let csv = args.out.join("states.csv");
    write_states_csv(&csv, &model, &main)
        .with_context(|| format!("cannot write {}", csv.display()))?;
    written.push(csv.display().to_string());
    if !main.estimate.is_empty() {
        let est = args.out.join("estimate.csv");
        write_estimate_csv(&est, &main)
            .with_context(|| format!("cannot write {}", est.display()))?;
        written.push(est.display().to_string());
    }
    let other_csv = args.out.join(if control {
        "states_control_off.csv"
    } else {
        "states_control_on.csv"
    });
    if let Some(o) = &other {
        write_states_csv(&other_csv, &model, o)
            .with_context(|| format!("cannot write {}", other_csv.display()))?;
        written.push(other_csv.display().to_string());
    }
    if let (Some(r), false) = (&reference, args.no_plots) {
        written.extend(crate::plots::perturbed_vs_nonlinear(
            &args.out, &model, &main, r,
        )?);
    }
    if !args.no_plots {
        written.extend(crate::plots::figures(
            &args.out,
            &model,
            name,
            &main,
            other.as_ref(),
        )?);
    }

    // The summary: on stdout (unless --quiet) and in summary.txt (always, so that a quiet run
    // still records which path stepped it and its statistics).
    {
        let mut text = String::new();
        let elastic = kind != SolutionKind::Zero;
        let nl = elastic.then(|| Nonlinear::new(&model));
        let control_note = if kind == SolutionKind::Zero {
            "control n/a (no elastic motion at zero order)".to_string()
        } else if model.actuators.is_empty() || model.control.law == ControlLaw::None {
            format!(
                "control n/a ({})",
                if model.actuators.is_empty() {
                    "no actuators"
                } else {
                    "no feedback law"
                }
            )
        } else {
            format!(
                "{} (model file: {})",
                on_off(control),
                if model.control.enabled { "on" } else { "off" }
            )
        };
        writeln!(
            text,
            "flexmb: {} ({}), solution {name}, {} over [0, {t_end}] s, {control_note}, \
             torque scale {torque_scale}",
            model.name,
            counted(model.bodies.len(), "body", "bodies"),
            method.name()
        )?;
        writeln!(text, "path: {path_note}")?;
        for u in &unused {
            writeln!(text, "note: not used by this run: {u}")?;
        }
        // A profile still running at t_end (a designed maneuver.toml whose t_end was shorter
        // than the maneuver, say): the run ends mid-maneuver, so say so.
        for tq in &model.torquers {
            let ends = tq.profile.active_until();
            if ends > t_end * (1.0 + 1e-12) {
                writeln!(
                    text,
                    "note: torquer `{}`'s profile runs until {ends} s, after the end of this run \
                     (t = {t_end} s): the run stops before the maneuver ends (raise t_end or \
                     --t-end to see it through)",
                    tq.name
                )?;
            }
        }
        writeln!(
            text,
            "planar scene: {}",
            if main.planar {
                "yes (out-of-plane coordinates held at zero)"
            } else if model.is_planar() {
                "yes (out-of-plane coordinates integrated; the zero-order equations keep them at \
                 zero)"
            } else {
                "no (full 3-D)"
            }
        )?;
        let mut runs = vec![(&main, "states.csv".to_string())];
        if let Some(o) = &other {
            runs.push((
                o,
                other_csv
                    .file_name()
                    .map_or(String::new(), |f| f.to_string_lossy().into_owned()),
            ));
        }
        for (r, file) in runs {
            let mut s = String::new();
            print_run(
                &mut s,
                &model,
                kind,
                nl.as_ref(),
                r,
                &file,
                (settings.rtol, settings.atol, settings.dt),
            )?;
            text.push_str(&s);
        }
        if let Some(r) = &reference {
            text.push_str(&difference_report(&model, &main, r));
        }
        let summary = args.out.join("summary.txt");
        std::fs::write(&summary, &text)
            .with_context(|| format!("cannot write {}", summary.display()))?;
        written.push(summary.display().to_string());
        if !args.quiet {
            print!("{text}");
            println!("wrote: {}", written.join(", "));
            let stale = stale_outputs(&args.out, &written);
            if !stale.is_empty() {
                println!(
                    "note: {} also holds {} this run did not write (an earlier run's?): {}",
                    args.out.display(),
                    if stale.len() == 1 { "a file" } else { "files" },
                    stale.join(", ")
                );
            }
        }
    }
    Ok(())
}

/// The CSV, PNG, SVG and text files in `dir` that this run did not write (`written`): what an
/// earlier run with other options left there (say, `elastic_*.png` of a nonlinear run beside a
/// zero-order one's pictures), named so that they are not read as this run's.
fn stale_outputs(dir: &Path, written: &[String]) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mine: Vec<&std::ffi::OsStr> = written
        .iter()
        .filter_map(|w| Path::new(w).file_name())
        .collect();
    let mut stale: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .is_some_and(|x| ["csv", "png", "svg", "txt"].iter().any(|e| x == *e))
                && p.file_name().is_some_and(|n| !mine.contains(&n))
        })
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    stale.sort();
    stale
}

/// Whether `--control` is moot for solution `kind` of `model`: no law runs (the zero order, no
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refine_keeps_the_output_times_exactly() {
        let grid = output_grid(1.0, 0.3);
        let (fine, rows) = refine(&grid, 0.07);
        assert_eq!(rows.len(), grid.len());
        for (r, t) in rows.iter().zip(&grid) {
            assert_eq!(fine[*r], *t);
        }
        assert!(fine
            .windows(2)
            .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.07 + 1e-12));
    }
}
