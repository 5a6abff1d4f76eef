//! `flexmb simulate`: load a model, run it (and, for a controlled model, its counterpart with
//! the other control setting), write the `states*.csv` files, draw, summarize.
//!
//! Every solution is built through [`flexmb_runtime::solution::Solution`], so that the output,
//! pictures and summary are written once for all of them.

use crate::csv::{write_estimate_csv, write_states_csv};
use crate::run::{Run, Sample};
use crate::{
    CompareArg, ControlArg, FirstOrderArg, IntegratorArg, PathArg, SimulateArgs, Solution,
};
use anyhow::{bail, Context, Result};
use flexmb_runtime::first_order::{FirstOrder, Totals};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{BodyKind, ControlLaw, FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::output::snapshots_of_row;
use flexmb_runtime::solution::{self, BodySnapshot, Options, SolutionKind};
use nalgebra::DVector;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

fn positive(name: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x > 0.0 && x.is_finite()) => {
            bail!("--{name} must be a positive number, got {x}")
        }
        _ => Ok(v),
    }
}

/// An elastic coordinate larger than this fraction of its beam's length draws the summary's
/// warning that the small-deflection model no longer holds.
const LARGE_DEFLECTION: f64 = 0.1;

/// `n` and the word for it: `1 body`, `3 bodies`.
pub(crate) fn counted(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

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
fn solution_kind(s: Solution) -> Result<SolutionKind> {
    Ok(match s {
        Solution::Zero => SolutionKind::Zero,
        Solution::Nonlinear => SolutionKind::Nonlinear,
        Solution::Perturbed => SolutionKind::Perturbed,
    })
}

fn solution_name(s: Solution) -> &'static str {
    match s {
        Solution::Zero => "zero",
        Solution::Perturbed => "perturbed",
        Solution::Nonlinear => "nonlinear",
    }
}

/// Progress of the runs going on together, on stderr, once a second after the first second.
pub(crate) struct Progress {
    quiet: bool,
    /// Whether stderr is a terminal: there one line, rewritten every second; into a file or pipe
    /// (a CI log) a line every 10 s, not carriage returns. Asked once (a system call), not at
    /// every sample the runs report.
    terminal: bool,
    t_end: f64,
    labels: Vec<String>,
    /// Time of the last report, current time of each run, whether anything was printed.
    state: Mutex<(Instant, Vec<f64>, bool)>,
}

impl Progress {
    pub(crate) fn new(quiet: bool, t_end: f64, labels: Vec<String>) -> Progress {
        let n = labels.len();
        Progress {
            quiet,
            terminal: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            t_end,
            labels,
            state: Mutex::new((Instant::now(), vec![0.0; n], false)),
        }
    }

    fn report(&self, run: usize, t: f64) {
        if self.quiet {
            return;
        }
        let Ok(mut st) = self.state.lock() else {
            return;
        };
        st.1[run] = t;
        let terminal = self.terminal;
        let every = if terminal { 1.0 } else { 10.0 };
        if st.0.elapsed().as_secs_f64() > every {
            st.0 = Instant::now();
            st.2 = terminal;
            let parts: Vec<String> =
                st.1.iter()
                    .zip(&self.labels)
                    .map(|(t, l)| format!("{l}: t = {t:.3} s ({:.0}%)", 100.0 * t / self.t_end))
                    .collect();
            if terminal {
                eprint!("\r  {} of {} s   ", parts.join(", "), self.t_end);
            } else {
                eprintln!("  {} of {} s", parts.join(", "), self.t_end);
            }
            let _ = std::io::stderr().flush();
        }
    }

    pub(crate) fn finish(&self) {
        if let Ok(st) = self.state.lock() {
            if st.2 {
                eprintln!();
            }
        }
    }
}

/// Finest sampling step of the pictures and the summary of elastic solutions (s).
// NOTE: the model's output step (0.02 s for the three-beam example) is coarser than the period of
// the beams' higher modes (up to ~320 rad/s, 20 ms), so curves drawn from it alone alias. 2 ms
// draws 10 points per period of a 50 Hz vibration; the refinement is capped at 20 000 samples.
pub(crate) const SAMPLE_STEP: f64 = 2e-3;

/// The output grid with points added between its points so that no step exceeds `step`; returns
/// the refined grid and the indices of the original points in it (kept exactly).
pub fn refine(grid: &[f64], step: f64) -> (Vec<f64>, Vec<usize>) {
    let mut fine = Vec::with_capacity(grid.len());
    let mut rows = Vec::with_capacity(grid.len());
    for (i, &t) in grid.iter().enumerate() {
        if i > 0 {
            let a = grid[i - 1];
            let k = ((t - a) / step - 1e-9).ceil().max(1.0) as usize;
            fine.extend((1..k).map(|j| a + (t - a) * j as f64 / k as f64));
        }
        rows.push(fine.len());
        fine.push(t);
    }
    (fine, rows)
}

/// Builds and integrates one solution over `grid`, recording every body's snapshot.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_one(
    model: &Model,
    kind: SolutionKind,
    opts: &Options,
    grid: &[f64],
    rows: &[usize],
    settings: &Settings,
    progress: &Progress,
    index: usize,
    generated: Option<&str>,
) -> Result<Run, String> {
    let start = Instant::now();
    let sol = solution::Solution::try_new(model, kind, opts).map_err(|e| e.to_string())?;
    let solution::Solution {
        mut dynamics,
        observer,
        x0,
        planar,
        ..
    } = sol;
    // --path generated: the same solution, stepped by the scene's generated code, whose
    // projected systems hold a planar scene's out-of-plane coordinates in every solution (the
    // generic zero order integrates them; they stay exactly zero).
    let mut planar = planar;
    if let Some(text) = generated {
        dynamics = flexmb::generated::dynamics_for(model, text, kind, opts)?;
        planar |= model.is_planar();
    }
    let setup = start.elapsed();
    let mut samples: Vec<Sample> = Vec::with_capacity(grid.len());
    let mut x_end = x0.as_slice().to_vec();
    // The plant's dimension: what the state holds after it is the law's state (an observer's
    // estimate of the design form's first-order state, named after it).
    let form = opts.first_order.unwrap_or(model.simulation.first_order);
    let plant = match kind {
        SolutionKind::Nonlinear => Nonlinear::new(model).layout.dim(),
        SolutionKind::Perturbed => {
            flexmb_runtime::dynamics::Dynamics::dim(&FirstOrder::new(model, form))
        }
        SolutionKind::Zero => x0.len(),
    };
    let estimate_names: Vec<String> = if x0.len() > plant {
        let fo = FirstOrder::new(model, form);
        (0..x0.len() - plant)
            .map(|i| {
                let name = flexmb_runtime::dynamics::Dynamics::state_name(&fo, fo.n0() + i);
                format!("x_hat.{}", name.trim_end_matches(" (first order)"))
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut estimate: Vec<Vec<f64>> = Vec::new();
    // The generated perturbed path writes its output rows without allocating
    // (`first_order::Totals`); the generic path keeps the generic totals, its reference.
    let mut fast = (generated.is_some() && kind == SolutionKind::Perturbed).then(|| {
        let form = opts.first_order.unwrap_or(model.simulation.first_order);
        Totals::new(&FirstOrder::new(model, form))
    });
    let width = fast.as_ref().map_or(0, Totals::width);
    let mut out_rows: Vec<f64> = Vec::with_capacity(grid.len() * width);
    let stats = {
        let mut obs = |t: f64, x: &[f64]| -> Result<(), String> {
            match fast.as_mut() {
                Some(totals) => {
                    let n = out_rows.len();
                    out_rows.resize(n + width, 0.0);
                    totals.write(x, &mut out_rows[n..]);
                }
                None => samples.push(Sample {
                    t,
                    bodies: observer.snapshot(x),
                }),
            }
            if x.len() > plant {
                estimate.push(x[plant..].to_vec());
            }
            x_end.clear();
            x_end.extend_from_slice(x);
            progress.report(index, t);
            Ok(())
        };
        integrate(dynamics.as_mut(), x0.as_slice(), grid, settings, &mut obs)
    }
    .map_err(|e| e.to_string())?;
    if width > 0 {
        // The rows back into snapshots for the pictures and the summary (after the run).
        let n_q: Vec<usize> = model.bodies.iter().map(|b| b.n_q()).collect();
        samples.extend(
            grid.iter()
                .zip(out_rows.chunks_exact(width))
                .map(|(&t, row)| Sample {
                    t,
                    bodies: snapshots_of_row(row, &n_q),
                }),
        );
    }
    let control = opts.control.unwrap_or(model.control.enabled);
    Ok(Run {
        control,
        controlled: control && model.control.law != ControlLaw::None && !model.actuators.is_empty(),
        samples,
        rows: rows.to_vec(),
        x_end,
        stats,
        wall: start.elapsed(),
        setup,
        planar,
        estimate,
        estimate_names,
    })
}

pub fn run(args: &SimulateArgs) -> Result<()> {
    let model = Model::from_file(&args.model)?;
    let sim = &model.simulation;
    let method = match args.integrator {
        Some(IntegratorArg::Rk4) => IntegratorKind::Rk4,
        Some(IntegratorArg::Dp45) => IntegratorKind::Dp45,
        Some(IntegratorArg::Dop853) => IntegratorKind::Dop853,
        Some(IntegratorArg::TrBdf2) => IntegratorKind::TrBdf2,
        Some(IntegratorArg::Esdirk4) => IntegratorKind::Esdirk4,
        Some(IntegratorArg::Etdrk4) => IntegratorKind::Etdrk4,
        None => sim.integrator,
    };
    let rtol = positive("rtol", args.rtol)?.unwrap_or(sim.rtol);
    let atol = positive("atol", args.atol)?.unwrap_or(if args.rtol.is_some() {
        rtol * 1e-2
    } else {
        sim.atol
    });
    let dt = positive("dt", args.dt)?.unwrap_or(sim.dt);
    let t_end = positive("t-end", args.t_end)?.unwrap_or(sim.t_end);
    if !method.is_fixed_step() {
        check_rtol(rtol)?;
    }
    if args.t_end.is_some() {
        check_points(
            t_end,
            sim.output_step.min(t_end),
            "the model's `output_step`",
        )?;
    }
    let torque_scale = positive("torque-scale", args.torque_scale)?.unwrap_or(1.0);
    let kind = solution_kind(args.solution)?;
    let control = match args.control {
        Some(ControlArg::On) => true,
        Some(ControlArg::Off) => false,
        None => model.control.enabled,
    };
    // The zero-order problem has no elastic motion, so the actuators' feedback does nothing.
    let compare = kind != SolutionKind::Zero
        && model.control.law != ControlLaw::None
        && !model.actuators.is_empty()
        && !args.no_compare_control;
    let mut settings = Settings::new(method, rtol, atol, dt);
    settings.relinearize = match args.relinearize {
        None => 0,
        Some(k) if k >= 1 => k as usize,
        Some(k) => bail!(
            "--relinearize {k}: the steps between two refreshes of ETDRK4's linear part must \
             be a whole number of 1 or more (1: every step)"
        ),
    };
    let (grid, rows) = {
        let grid = output_grid(t_end, sim.output_step.min(t_end));
        if kind == SolutionKind::Zero {
            let rows = (0..grid.len()).collect();
            (grid, rows)
        } else {
            // A fixed-step method steps to every sample: sampled finer than a `--dt` it was
            // given, it would take 2 ms steps whatever `--dt` says (ETDRK4's point is the
            // longer step). Its default step keeps the 2 ms samples (and steps).
            let sample = if method.is_fixed_step() && args.dt.is_some() {
                SAMPLE_STEP.max(dt)
            } else {
                SAMPLE_STEP
            };
            refine(&grid, sample.max(t_end / 20_000.0))
        }
    };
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
    let first_order = args.first_order.map(|f| match f {
        FirstOrderArg::Paper => FirstOrderForm::Paper,
        FirstOrderArg::FreeJoint => FirstOrderForm::FreeJoint,
    });
    if args.compare.is_some() && kind != SolutionKind::Perturbed {
        bail!("--compare nonlinear compares a perturbed run with the nonlinear one; add --solution perturbed");
    }
    // The generated path: check up front that this model has generated code (without
    // `--path`, take it where it has, else the generic path, and say why).
    let (generated, path_note) = match args.path {
        Some(PathArg::Generic) => (None, "generic (--path generic)".to_string()),
        Some(PathArg::Generated) | None => {
            let text = std::fs::read_to_string(&args.model)
                .with_context(|| format!("cannot read {}", args.model.display()))?;
            match flexmb::generated::code_for(&model, &text, kind, first_order) {
                Ok(f) => {
                    let served = if flexmb_runtime::generated::source_hash(&text) == f.source_hash()
                    {
                        ""
                    } else {
                        ", a model of the same structure: the code takes this file's numbers as \
                         inputs"
                    };
                    let note = format!(
                        "generated (the code built from {}{served}{})",
                        // The file it was built from (a copy of its text matches too).
                        f.source(),
                        if args.path.is_none() {
                            "; --path generic for the reference"
                        } else {
                            ""
                        }
                    );
                    (Some(text), note)
                }
                Err(e) if args.path.is_some() => {
                    bail!("{}: {e}", args.model.display())
                }
                Err(e) => (
                    None,
                    format!("generic ({})", flexmb::generated::reason_only(&e)),
                ),
            }
        }
    };
    let opts = |c: bool| Options {
        control: Some(c),
        torque_scale,
        first_order,
    };
    // The two control settings are independent runs: one on a second thread.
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
        let other = other.map(|h| h.join().unwrap_or_else(|_| Err("the run panicked".into())));
        (main, other)
    });
    progress.finish();
    let stopped = |c: bool, e: String| {
        anyhow::anyhow!(
            "the {} run ({name}, {}) of {} stopped: {e}",
            method.name(),
            on_off(c),
            args.model.display()
        )
    };
    let main = main.map_err(|e| stopped(control, e))?;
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
        use std::fmt::Write as _;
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
                (rtol, atol, dt),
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

/// How far a perturbed run is from the nonlinear reference, for one body: the largest
/// difference over the run of its angles (rad, max-norm), its tip position (m, Euclidean) and its
/// elastic coordinates (m, max-norm), and the reference's own range of each over the run (the
/// largest `max - min` of a component) for relative measures.
#[derive(Debug, Clone, Copy, Default)]
pub struct BodyDifference {
    pub angle: f64,
    pub tip: f64,
    pub q: f64,
    /// Largest |q| of the reference.
    pub q_max: f64,
    pub angle_range: f64,
    pub tip_range: f64,
    pub q_range: f64,
}

/// [`BodyDifference`] of every body, over the samples both runs have.
pub fn differences(model: &Model, pert: &Run, nl: &Run) -> Vec<BodyDifference> {
    (0..model.bodies.len())
        .map(|i| {
            let mut d = BodyDifference::default();
            let n_q = nl.samples.first().map_or(0, |s| s.bodies[i].q.len());
            let (mut lo, mut hi) = (
                vec![f64::INFINITY; 6 + n_q],
                vec![f64::NEG_INFINITY; 6 + n_q],
            );
            for (a, c) in pert.samples.iter().zip(&nl.samples) {
                let (x, y) = (&a.bodies[i], &c.bodies[i]);
                d.angle = d.angle.max((x.theta - y.theta).amax());
                d.tip = d.tip.max((x.tip - y.tip).norm());
                for (p, q) in x.q.iter().zip(&y.q) {
                    d.q = d.q.max((p - q).abs());
                    d.q_max = d.q_max.max(q.abs());
                }
                let vals = y.theta.iter().chain(y.tip.iter()).chain(y.q.iter());
                for (k, v) in vals.enumerate() {
                    lo[k] = lo[k].min(*v);
                    hi[k] = hi[k].max(*v);
                }
            }
            let range = |r: std::ops::Range<usize>| {
                r.map(|k| hi[k] - lo[k])
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max)
            };
            d.angle_range = range(0..3);
            d.tip_range = range(3..6);
            d.q_range = range(6..6 + n_q);
            d
        })
        .collect()
}

/// The largest difference between a perturbed run and the nonlinear reference, per body.
pub fn difference_report(model: &Model, pert: &Run, nl: &Run) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "perturbed vs nonlinear (largest difference over the run, {}):",
        pert.label()
    );
    for (b, d) in model.bodies.iter().zip(differences(model, pert, nl)) {
        let elastic = if d.q_max > 0.0 {
            format!(", q {:.3e} m (largest |q| {:.3e} m)", d.q, d.q_max)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "  {:<12} angles {:.3e} deg, tip {:.3e} m{elastic}",
            b.name,
            d.angle.to_degrees(),
            d.tip
        );
    }
    s
}

/// Whether `--control` is moot for solution `kind` of `model`: no law runs (the zero order, no
/// actuators, law "none").
fn control_moot(model: &Model, kind: SolutionKind) -> bool {
    kind == SolutionKind::Zero
        || model.actuators.is_empty()
        || model.control.law == ControlLaw::None
}

/// The summary of one run (see `flexmb simulate`).
fn print_run(
    s: &mut String,
    model: &Model,
    kind: SolutionKind,
    nl: Option<&Nonlinear>,
    r: &Run,
    file: &str,
    (rtol, atol, dt): (f64, f64, f64),
) -> std::fmt::Result {
    let last = r.samples.last().expect("the grid has at least one point");
    if control_moot(model, kind) {
        writeln!(s, "run ({file}):")?;
    } else {
        writeln!(
            s,
            "run control {} ({}, {file}):",
            if r.control { "on" } else { "off" },
            r.label()
        )?;
    }
    writeln!(s, "  final angles at t = {} s (deg):", last.t)?;
    for (b, st) in model.bodies.iter().zip(&last.bodies) {
        let d = st.theta.map(f64::to_degrees);
        writeln!(
            s,
            "    {:<12} theta = [{:>10.4}, {:>10.4}, {:>10.4}]",
            b.name, d.x, d.y, d.z
        )?;
    }
    if kind != SolutionKind::Zero {
        let (mut parts, mut large) = (Vec::new(), Vec::new());
        for (i, b) in model.bodies.iter().enumerate() {
            // (|q|, coordinate, time) of the largest elastic coordinate over the run.
            let mut best: Option<(f64, usize, f64)> = None;
            for smp in &r.samples {
                for (k, q) in smp.bodies[i].q.iter().enumerate() {
                    if best.is_none_or(|(m, _, _)| q.abs() > m) {
                        best = Some((q.abs(), k + 1, smp.t));
                    }
                }
            }
            if let Some((m, k, t)) = best {
                parts.push(format!("{} {m:.4e} (q.{k}, t = {t:.2} s)", b.name));
                if let BodyKind::Beam(beam) = &b.kind {
                    if m > LARGE_DEFLECTION * beam.length {
                        large.push(format!(
                            "{}'s q.{k} reaches {m:.3e} m at t = {t:.2} s, {:.0} % of its {} m",
                            b.name,
                            100.0 * m / beam.length,
                            beam.length
                        ));
                    }
                }
            }
        }
        if !parts.is_empty() {
            writeln!(s, "  largest |q| (m): {}", parts.join("; "))?;
        }
        if !large.is_empty() {
            writeln!(
                s,
                "  warning: {}: past {:.0} % of a beam's length the small-deflection model \
                 (u = Phi q, eq. 12, no foreshortening) is far outside its validity, and these \
                 results describe no real beam (the run stops only when a coordinate passes the \
                 whole length); reduce the torques (--torque-scale) or stiffen the beams",
                large.join("; "),
                100.0 * LARGE_DEFLECTION
            )?;
        }
        if let Some(nl) = nl {
            let x = if kind == SolutionKind::Nonlinear {
                DVector::from_column_slice(&r.x_end)
            } else {
                nonlinear_state(nl, &last.bodies)
            };
            let (t, u) = nl.energy(x.as_slice());
            writeln!(
                s,
                "  energy at t = {} s: kinetic {t:.6e} J + strain {u:.6e} J = {:.6e} J",
                last.t,
                t + u
            )?;
        }
    }
    let st = &r.stats;
    let err = match st.max_error_estimate {
        Some(e) => format!(
            "{e:.3} (normalized by rtol = {rtol:.1e}, atol = {atol:.1e}; per step: the run's \
             own error can be far larger; `flexmb report MODEL --solution .. --path ..` \
             measures a sweep of methods and tolerances against a tight reference)"
        ),
        None => {
            // Samples coarser than 2 ms: a fixed-step method's longer `--dt` (see `run`).
            let spacing = r
                .samples
                .windows(2)
                .map(|w| w[1].t - w[0].t)
                .fold(0.0, f64::max);
            let coarse = kind != SolutionKind::Zero && spacing > SAMPLE_STEP * (1.0 + 1e-9);
            // A `dt` longer than the intervals between samples and breakpoints is never taken:
            // each step ends on them (`--dt 100` stepped at 2e-2 s).
            let cut = if st.steps > 0 && st.h_max < dt * (1.0 - 1e-9) {
                format!(
                    ", never taken: the longest step was {:.3e} s, since a fixed-step method \
                     ends a step on every sample and breakpoint",
                    st.h_max
                )
            } else {
                String::new()
            };
            format!(
                "n/a (fixed step dt = {dt}{cut}){}",
                if coarse {
                    format!(
                        "; sampled at its steps, every {spacing:.3e} s at most, for the pictures \
                         and this summary (2 ms otherwise: the higher modes may alias)"
                    )
                } else {
                    String::new()
                }
            )
        }
    };
    writeln!(
        s,
        "  steps: {} accepted, {} rejected, {} rhs evaluations, {}, {}; step size in \
         [{:.3e}, {:.3e}] s",
        st.steps,
        st.rejected,
        st.rhs_evals,
        counted(st.jacobian_evals, "Jacobian", "Jacobians"),
        counted(
            st.lu_factorizations,
            "LU factorization",
            "LU factorizations"
        ),
        st.h_min,
        st.h_max
    )?;
    if let Some(k) = st.jacobian {
        writeln!(s, "  jacobian: {k}")?;
    }
    writeln!(s, "  largest local error estimate: {err}")?;
    if let Some(t) = st.stiff_at {
        writeln!(s, "  {}", stiff_warning(t))?;
    }
    writeln!(
        s,
        "  wall time: {:.3} s ({:.3} s of it building the solution{})",
        r.wall.as_secs_f64(),
        r.setup.as_secs_f64(),
        // As `solution::actuator_law`: an LQR (and its observer) is designed for the run
        // with the control on; the other run finds it made.
        if !(r.control && kind != SolutionKind::Zero && model.control.law == ControlLaw::Lqr) {
            ""
        } else if model.lqr.as_ref().is_some_and(|l| l.observer.is_some()) {
            ", the LQR's and the observer's designs included"
        } else {
            ", the LQR's design included"
        }
    )?;
    Ok(())
}

/// What a run that an explicit method found stiff at `t` (`Stats::stiff_at`) prints.
pub fn stiff_warning(t: f64) -> String {
    format!(
        "warning: stiff for this explicit method from t = {t:.4} s (Hairer's test: 15 steps at its \
         stability limit); from there its stiffest components can be wrong by far more \
         than the tolerance without its error estimate showing it; use --integrator trbdf2 or \
         esdirk4"
    )
}

/// The full nonlinear state with the bodies' snapshots (the layout of
/// [`flexmb_runtime::nonlinear`]), so that any solution's energy is measured by the same
/// expression, eqs. (6) and (9).
pub fn nonlinear_state(nl: &Nonlinear, bodies: &[BodySnapshot]) -> DVector<f64> {
    let lay = &nl.layout;
    let np = lay.n_pos();
    let mut x = DVector::zeros(lay.dim());
    x.fixed_rows_mut::<3>(0).copy_from(&bodies[0].r);
    x.fixed_rows_mut::<3>(np).copy_from(&bodies[0].v);
    for (s, b) in bodies.iter().enumerate() {
        x.fixed_rows_mut::<3>(lay.theta(s)).copy_from(&b.theta);
        x.fixed_rows_mut::<3>(np + lay.v_omega(s))
            .copy_from(&b.omega);
        for (k, (&q, &p)) in b.q.iter().zip(&b.p).enumerate() {
            x[lay.q(s) + k] = q;
            x[np + lay.v_p(s) + k] = p;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexmb_runtime::solution::Snapshots;

    /// The snapshot-to-state map used for the energy of non-nonlinear solutions gives back the
    /// nonlinear state itself (so both measure energy the same way).
    #[test]
    fn nonlinear_state_of_snapshots_round_trips() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/three_beam.toml");
        let model = Model::from_file(path).unwrap();
        let nl = Nonlinear::new(&model);
        let mut x = nl.initial_state(&model);
        for (i, v) in x.iter_mut().enumerate() {
            *v += 1e-3 * ((i * 7 % 11) as f64 - 5.0);
        }
        let back = nonlinear_state(&nl, &nl.snapshot(x.as_slice()));
        let (t0, u0) = nl.energy(x.as_slice());
        let (t1, u1) = nl.energy(back.as_slice());
        assert!((t0 - t1).abs() <= 1e-12 * t0.abs() && (u0 - u1).abs() <= 1e-12 * u0.abs());
        // The children's R and V are not in the state; everything that is round-trips.
        assert_eq!(back, x);
    }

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
