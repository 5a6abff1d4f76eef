//! `flexmb control MODEL`: the feedback comparison on a model with `[control.lqr]`.
//!
//! Runs the perturbed solution (and with `--nonlinear` the nonlinear one) with the actuators
//! off, with direct velocity feedback (eq. 87), with the LQR alone, with the LQR and its
//! disturbance feedforward and with that LQR on the estimate of the Kalman-Bucy observer, which
//! the solution integrates with the plant (`lqr_ff_output`, `nonlinear_lqr_ff_output`;
//! `flexmb_runtime::control::observer::OutputFeedback`), every controlled run at the model's
//! `[control] force_limit`; prints
//! the elastic energy at the end of the maneuver (the last torque switch) and at the end, the
//! mean and largest strain energy after the maneuver (the frame-independent measure, see
//! `lqr::strain_energy`), the frozen-coefficient closed-loop eigenvalues of the design, and
//! writes `DIR/control_energy.csv`, `DIR/control_strain_energy.csv` and
//! `DIR/elastic_energy.{png,svg}`.

use crate::cli::ControlArgs;
use crate::cli::PathArg;
use crate::plots::{line_chart, Series};
use anyhow::{anyhow, bail, Context, Result};
use flexmb_runtime::control::lqr;
use flexmb_runtime::control::modes;
use flexmb_runtime::control::observer::{self, ObserverWeights};
use flexmb_runtime::control::{ActuatorLaw, Feedback};
use flexmb_runtime::integrate::{integrate, output_grid, Settings};
use flexmb_runtime::model::{ControlLaw, FirstOrderForm, Model, ObserverSettings};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use nalgebra::DVector;
use plotters::style::RGBColor;
use std::io::Write;
use std::time::Instant;

/// One case of the comparison.
struct Case {
    label: &'static str,
    kind: SolutionKind,
    model: Model,
}

/// Elastic energy on the sampling grid, and the wall time.
struct Outcome {
    energy: Vec<f64>,
    /// Strain energy `1/2 q^T K q` on the same grid (the frame-independent measure).
    strain: Vec<f64>,
    /// The state at the end of the run.
    last: Vec<f64>,
    wall: f64,
}

/// Mean and largest of `v` over `[i, end]`.
fn mean_max(v: &[f64], i: usize) -> (f64, f64) {
    let after = &v[i..];
    (
        after.iter().sum::<f64>() / after.len() as f64,
        after.iter().fold(0.0f64, |m, x| m.max(*x)),
    )
}

/// Direct velocity feedback of every actuator at `gain`, saturated at `limit`.
fn dvf(n: usize, gain: f64, limit: Option<f64>) -> Feedback {
    Feedback {
        law: ControlLaw::DirectVelocityFeedback,
        enabled: true,
        gains: vec![gain; n],
        limit,
    }
}

/// The initial estimate error of the output-feedback runs on every elastic coordinate (m).
const OUTPUT_INITIAL_ERROR: f64 = 0.01;

/// The gains of the DVF sweep (N s/m).
const DVF_SWEEP: [f64; 9] = [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0];

/// One case, on the generated scene of the model file `generated` (its text) when given: the
/// case's model differs from the file's only in its control settings, which the generated
/// scene takes from the model it is built with.
fn run_case(case: &Case, grid: &[f64], generated: Option<&str>) -> Result<Outcome> {
    let start = Instant::now();
    let sol = Solution::try_new(&case.model, case.kind, &Options::default())
        .map_err(|e| anyhow!("{}: LQR design: {e}", case.label))?;
    let Solution {
        mut dynamics,
        observer,
        x0,
        ..
    } = sol;
    if let Some(text) = generated {
        dynamics =
            crate::generated::dynamics_for(&case.model, text, case.kind, &Options::default())
                .map_err(|e| anyhow!("{}: {e}", case.label))?;
    }
    let nl = Nonlinear::new(&case.model);
    let s = &case.model.simulation;
    let settings = Settings::new(s.integrator, s.rtol, s.atol, s.dt);
    let mut energy = Vec::with_capacity(grid.len());
    let mut strain = Vec::with_capacity(grid.len());
    let mut last = Vec::new();
    integrate(
        dynamics.as_mut(),
        x0.as_slice(),
        grid,
        &settings,
        &mut |_, x| {
            let snap = observer.snapshot(x);
            energy.push(lqr::elastic_energy(&nl, &snap));
            strain.push(lqr::strain_energy(&nl, &snap));
            last = x.to_vec();
            Ok(())
        },
    )
    .map_err(|e| anyhow!("{} ({}): {e}", case.label, case.kind))?;
    Ok(Outcome {
        energy,
        strain,
        last,
        wall: start.elapsed().as_secs_f64(),
    })
}

pub fn run(args: &ControlArgs) -> Result<()> {
    let mut model = Model::from_file(&args.model).map_err(|e| anyhow!("{e}"))?;
    if model.lqr.is_none() {
        bail!(
            "{}: `flexmb control` needs `[control] law = \"lqr\"` and a `[control.lqr]` table \
             (see docs/model-format.md)",
            args.model.display()
        );
    }
    if model.actuators.is_empty() {
        bail!(
            "{}: `flexmb control` compares feedback laws of the actuators, and the model has \
             none; add `[[actuator]]` tables (docs/model-format.md)",
            args.model.display()
        );
    }
    // Before any run: a bad weight was refused only after the whole DVF sweep.
    if let Some(r) = args.r_sweep.iter().find(|r| !(**r > 0.0 && r.is_finite())) {
        bail!("--r-sweep: every weight must be positive, got {r}");
    }
    if let Some(t) = args.t_end {
        if !(t > 0.0 && t.is_finite()) {
            bail!("--t-end must be positive, got {t}");
        }
        // The comparison's grid is 0.01 s.
        crate::simulate::check_points(t, 0.01, "the comparison's output step")?;
        model.simulation.t_end = t;
        if let Some(w) = model.lqr.as_mut() {
            w.horizon = w.horizon.map(|h| h.min(t));
        }
    }
    if let Some(r) = args.rtol {
        if !(r > 0.0 && r < 1.0) {
            bail!("--rtol must be in (0, 1), got {r}");
        }
        crate::simulate::check_rtol(r)?;
        model.simulation.rtol = r;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    // The path of the cases: the generated scenes of the file when it has them (checked up
    // front with the control off: the check needs the code, not the law).
    let (generated, path_note) = match args.path {
        Some(PathArg::Generic) => (None, "generic path (--path generic)".to_string()),
        Some(PathArg::Generated) | None => {
            let text = std::fs::read_to_string(&args.model)
                .with_context(|| format!("cannot read {}", args.model.display()))?;
            let off = Options {
                control: Some(false),
                ..Options::default()
            };
            let kinds: &[SolutionKind] = if args.nonlinear {
                &[SolutionKind::Perturbed, SolutionKind::Nonlinear]
            } else {
                &[SolutionKind::Perturbed]
            };
            match kinds
                .iter()
                .try_for_each(|&k| crate::generated::dynamics_for(&model, &text, k, &off).map(drop))
            {
                Ok(()) => (Some(text), "generated path".to_string()),
                // Asked for by name: as `flexmb simulate --path generated`, an error.
                Err(why) if args.path.is_some() => bail!("{}: {why}", args.model.display()),
                Err(why) => (
                    None,
                    format!("generic path ({})", crate::generated::reason_only(&why)),
                ),
            }
        }
    };
    let t_end = model.simulation.t_end;
    let grid = output_grid(t_end, 0.01);
    // End of the maneuver: where the torquers' profiles stop (a zero tail of a table does not
    // count, nor a prescribed rotation: the comparison is of the vibration after the torque)
    // when the run sees it; else the last switch inside the run, and the header says so.
    let profile_end = model
        .torquers
        .iter()
        .map(|tq| tq.profile.active_until())
        .fold(0.0, f64::max);
    let eps = 1e-9 * t_end;
    let maneuver_end = if profile_end < t_end - eps {
        profile_end
    } else {
        model
            .torquers
            .iter()
            .flat_map(|tq| tq.profile.breakpoints())
            .filter(|&b| b < t_end - eps)
            .fold(0.0, f64::max)
    };
    let cut_short = (profile_end >= t_end - eps).then(|| {
        format!(
            " (the torque runs until {profile_end} s, {} t_end = {t_end} s: no time of this run \
             is after the maneuver, so \"after the maneuver\" below means after {})",
            if profile_end > t_end + eps {
                "after"
            } else {
                "which is"
            },
            if maneuver_end > 0.0 {
                format!("its last switch inside the run, t = {maneuver_end} s")
            } else {
                "t = 0: the whole run".to_string()
            }
        )
    });
    let i_end = grid
        .iter()
        .position(|&t| t >= maneuver_end - 1e-12)
        .unwrap_or(grid.len() - 1);

    let with = |law: ControlLaw, ff: bool, on: bool| {
        let mut m = model.clone();
        m.control.law = law;
        // Full state unless a case asks for the observer.
        if let Some(w) = m.lqr.as_mut() {
            w.observer = None;
        }
        m.control.enabled = on;
        if let Some(w) = m.lqr.as_mut() {
            w.feedforward = ff;
        }
        if law != ControlLaw::Lqr {
            m.lqr = None;
        }
        m
    };
    // The design (with feedforward, the model's setting), then the runs on its table of the
    // first-order system (78): the DVF gain sweep at the same force limit, and the output
    // feedback (LQR on a Kalman-Bucy estimate, `flexmb_runtime::control::observer`).
    let design_model = with(ControlLaw::Lqr, true, true);
    let mut fo = flexmb_runtime::first_order::FirstOrder::new(
        &design_model,
        design_model.simulation.first_order,
    );
    let design = lqr::design(&mut fo, &design_model).map_err(|e| anyhow!("LQR design: {e}"))?;
    let n_x = design.law.n_x;
    let n_u = design.law.n_u;
    // The model's initial first-order state (its initial elastic coordinates).
    let x_init: DVector<f64> = {
        let z = fo.initial_state(&design_model);
        z.rows(z.len() - n_x, n_x).into_owned()
    };
    let table = |law: &dyn ActuatorLaw| -> Result<Vec<f64>> {
        let out = design
            .run_linear(law, None, &x_init, &x_init, &grid)
            .map_err(|e| anyhow!("first-order run on the design's table: {e}"))?;
        Ok(out.iter().map(|x| design.strain_energy(x)).collect())
    };
    let limit = model.force_limit;
    let mut best = (f64::INFINITY, model.control.gain);
    println!(
        "direct velocity feedback sweep at force limit {} (first-order system on the design's \
         table): gain N s/m, mean / largest strain energy after the maneuver (J)",
        limit.map_or("none".to_string(), |l| format!("{l} N"))
    );
    // Each gain's closed loop on the free-joint linearization (the exact one of the nonlinear
    // model, `control::modes`): a gain that makes a mode grow is never the best, whatever its
    // energy on the design's table (the paper's form may miss it).
    let mut least = (f64::INFINITY, model.control.gain);
    for g in DVF_SWEEP {
        let (mean, max) = mean_max(&table(&dvf(n_u, g, limit))?, i_end);
        let mut m = with(ControlLaw::DirectVelocityFeedback, false, true);
        m.control.gain = g;
        m.actuators.iter_mut().for_each(|a| a.gain = None);
        let verdict = modes::closed_loop(&m, FirstOrderForm::FreeJoint)
            .map_err(|e| anyhow!("the closed loop of DVF gain {g}: {e}"))?;
        let unstable = verdict.as_ref().and_then(|v| {
            let g = v.growing();
            g.into_iter().find(|g| g.significant())
        });
        let note = match &unstable {
            None => "stable (free-joint linearization)".to_string(),
            Some(u) => format!(
                "UNSTABLE in the free-joint linearization: {:.3}-{:.3} Hz ({}) grows at {:.3} 1/s",
                u.frequency_hz.0,
                u.frequency_hz.1,
                u.dominant.join(", "),
                u.growth
            ),
        };
        println!("  dvf gain {g:>5}: {mean:.4} / {max:.4}; {note}");
        if mean < least.0 {
            least = (mean, g);
        }
        if unstable.is_none() && mean < best.0 {
            best = (mean, g);
        }
    }
    let best_gain = if best.0.is_finite() {
        println!(
            "  best: gain {} N s/m (the least energy of the stable gains)",
            best.1
        );
        best.1
    } else {
        println!(
            "  best: none: every gain of the sweep makes a mode grow in the free-joint \
             linearization (velocity feedback on a beam that turns freely at its hinge is not \
             collocated); the `dvf_best` cases below run the gain of the least energy, {} N s/m, \
             which is unstable",
            least.1
        );
        least.1
    };
    if !args.r_sweep.is_empty() {
        println!(
            "LQR + feedforward force-weight sweep at the same limit (design's table): r 1/N^2, \
             mean / largest strain energy after the maneuver (J), largest unsaturated force (N)"
        );
    }
    for &r in &args.r_sweep {
        let mut m = design_model.clone();
        if let Some(w) = m.lqr.as_mut() {
            w.r = r;
        }
        let mut f = flexmb_runtime::first_order::FirstOrder::new(&m, m.simulation.first_order);
        let d = lqr::design(&mut f, &m).map_err(|e| anyhow!("LQR design at r = {r}: {e}"))?;
        let out = d
            .run_linear(&d.law, None, &x_init, &x_init, &grid)
            .map_err(|e| anyhow!("first-order run at r = {r}: {e}"))?;
        let u: Vec<f64> = out.iter().map(|x| d.strain_energy(x)).collect();
        let (mean, max) = mean_max(&u, i_end);
        // The force the law asks for before the limit clamps it.
        let free = flexmb_runtime::control::Lqr {
            limit: None,
            ..d.law.clone()
        };
        let mut f_max: f64 = 0.0;
        let mut uu = vec![0.0; n_u];
        for (t, x) in grid.iter().zip(&out) {
            let vel = &d.sensors * DVector::from_column_slice(x);
            free.forces(
                &flexmb_runtime::control::Measured {
                    t: *t,
                    velocity: vel.as_slice(),
                    state: x,
                },
                &mut uu,
            );
            f_max = uu.iter().fold(f_max, |m, v| m.max(v.abs()));
        }
        println!("  lqr_ff r {r:>7}: {mean:.4} / {max:.4}, asks up to {f_max:.3} N");
    }
    let with_gain = |g: f64| {
        let mut m = with(ControlLaw::DirectVelocityFeedback, false, true);
        m.control.gain = g;
        m.actuators.iter_mut().for_each(|a| a.gain = None);
        m
    };
    let p = SolutionKind::Perturbed;
    let mut cases = vec![
        Case {
            label: "off",
            kind: p,
            model: with(ControlLaw::None, false, false),
        },
        Case {
            label: "dvf",
            kind: p,
            model: with(ControlLaw::DirectVelocityFeedback, false, true),
        },
        Case {
            label: "lqr",
            kind: p,
            model: with(ControlLaw::Lqr, false, true),
        },
        Case {
            label: "lqr_ff",
            kind: p,
            model: with(ControlLaw::Lqr, true, true),
        },
    ];
    if args.nonlinear {
        let n = SolutionKind::Nonlinear;
        cases.push(Case {
            label: "nonlinear_dvf",
            kind: n,
            model: with(ControlLaw::DirectVelocityFeedback, false, true),
        });
        cases.push(Case {
            label: "nonlinear_lqr_ff",
            kind: n,
            model: with(ControlLaw::Lqr, true, true),
        });
    }
    // Added after the model's cases, so the CSV columns of those keep their places.
    cases.push(Case {
        label: "dvf_best",
        kind: p,
        model: with_gain(best_gain),
    });
    if args.nonlinear {
        cases.push(Case {
            label: "nonlinear_dvf_best",
            kind: SolutionKind::Nonlinear,
            model: with_gain(best_gain),
        });
    }
    // Output feedback inside the solutions: the LQR + feedforward on the estimate of the
    // Kalman-Bucy observer, which the solution integrates with the plant
    // (`observer::OutputFeedback`), from an estimate 1 cm off in every elastic coordinate (the
    // model's `[control.observer]` weights, or the defaults).
    let output_model = {
        let mut m = with(ControlLaw::Lqr, true, true);
        if let Some(l) = m.lqr.as_mut() {
            let mut o = l.observer.clone().unwrap_or(ObserverSettings {
                process: ObserverWeights::default().process,
                velocity_noise: ObserverWeights::default().velocity_noise,
                angle_noise: ObserverWeights::default().angle_noise,
                initial: ObserverWeights::default().initial,
                initial_error: 0.0,
            });
            o.initial_error = OUTPUT_INITIAL_ERROR;
            l.observer = Some(o);
        }
        m
    };
    cases.push(Case {
        label: "lqr_ff_output",
        kind: p,
        model: output_model.clone(),
    });
    if args.nonlinear {
        cases.push(Case {
            label: "nonlinear_lqr_ff_output",
            kind: SolutionKind::Nonlinear,
            model: output_model.clone(),
        });
    }
    if !args.quiet {
        eprintln!(
            "running {} cases over {t_end} s on 2 threads, on the {path_note}",
            cases.len()
        );
    }
    // Two at a time (this machine has two cores).
    let mut outcomes: Vec<Option<Result<Outcome>>> = (0..cases.len()).map(|_| None).collect();
    for (chunk, out) in cases.chunks(2).zip(outcomes.chunks_mut(2)) {
        std::thread::scope(|sc| {
            let hs: Vec<_> = chunk
                .iter()
                .map(|c| sc.spawn(|| run_case(c, &grid, generated.as_deref())))
                .collect();
            for (h, o) in hs.into_iter().zip(out.iter_mut()) {
                *o = Some(h.join().unwrap_or_else(|_| Err(anyhow!("a run panicked"))));
            }
        });
    }
    let outcomes: Vec<Outcome> = outcomes
        .into_iter()
        .map(|o| o.unwrap_or_else(|| Err(anyhow!("a run did not start"))))
        .collect::<Result<_>>()?;

    let limit = model
        .force_limit
        .map_or("none".to_string(), |l| format!("{l} N"));
    let k_end = design.index(t_end);
    println!(
        "{}: force limit {limit}, end of maneuver t = {:.2} s{}; strain energy U = 1/2 q^T K q \
         (J) after the maneuver, mean and largest over [{:.2}, {t_end}] s, at the end, and U + T \
         (T the kinetic energy of the first-order velocities) at the end; E_el the body-axes \
         elastic energy; cases run on the {path_note}",
        model.name,
        grid[i_end],
        cut_short.as_deref().unwrap_or(""),
        grid[i_end]
    );
    println!(
        "{:<20} {:>14} {:>14} {:>12} {:>12} {:>12} {:>12} {:>8}",
        "case",
        "E_el(maneuver)",
        "E_el(t_end)",
        "mean U_strain",
        "max U_strain",
        "U(t_end)",
        "U+T(t_end)",
        "wall s"
    );
    // NOTE: `E_el` counts the elastic rates' kinetic energy in the body axes, which a nearly
    // dependent basis inflates (see `lqr::strain_energy`); the strain energy after the maneuver
    // is the measure to compare laws by.
    for (c, o) in cases.iter().zip(&outcomes) {
        let (mean, max) = mean_max(&o.strain, i_end);
        // x1 after the zero-order state (an observer's estimate follows it).
        let n0 = fo.n0();
        let total = if c.kind == SolutionKind::Perturbed && o.last.len() >= n0 + n_x {
            format!("{:.4}", design.energy(k_end, &o.last[n0..n0 + n_x]))
        } else {
            "-".to_string()
        };
        println!(
            "{:<20} {:>14.4e} {:>14.4e} {:>12.4} {:>12.4} {:>12.4} {:>12} {:>8.1}",
            c.label,
            o.energy[i_end],
            o.energy[o.energy.len() - 1],
            mean,
            max,
            o.strain[o.strain.len() - 1],
            total,
            o.wall
        );
    }
    // The nonlinear run has the last word on a law's stability: a gain whose nonlinear run
    // gains elastic energy after the maneuver, or ends far above its perturbed run, is unstable.
    let energy_of = |label: &str| {
        (cases.iter().zip(&outcomes))
            .find(|(c, _)| c.label == label)
            .map(|(_, o)| (o.energy[i_end], o.energy[o.energy.len() - 1]))
    };
    if let (Some((nl_man, nl_end)), Some((_, p_end))) =
        (energy_of("nonlinear_dvf_best"), energy_of("dvf_best"))
    {
        let after = grid[i_end] < t_end - 1e-9;
        if (after && nl_end > 10.0 * nl_man.max(1e-300)) || nl_end > 100.0 * p_end.max(1e-300) {
            println!(
                "the nonlinear run of DVF gain {best_gain} N s/m is UNSTABLE: its elastic energy \
                 goes from {nl_man:.3e} J at the end of the maneuver to {nl_end:.3e} J at t = \
                 {t_end} s (the perturbed run ends at {p_end:.3e} J): that gain is not the best"
            );
        } else {
            println!(
                "the nonlinear run of DVF gain {best_gain} N s/m confirms it: elastic energy \
                 {nl_man:.3e} J at the end of the maneuver, {nl_end:.3e} J at t = {t_end} s \
                 (the perturbed run: {p_end:.3e} J)"
            );
        }
    }

    // The same laws on the design's table, and the output feedback.
    let w = model
        .lqr
        .as_ref()
        .and_then(|l| l.observer.as_ref())
        .map_or_else(ObserverWeights::default, ObserverWeights::from_settings);
    let (c_out, v_out) = observer::outputs(&fo, &w);
    let gains = design
        .observer_gains(&c_out, &v_out, &w)
        .map_err(|e| anyhow!("observer design: {e}"))?;
    // A wrong initial estimate: every elastic coordinate off by 1 cm.
    let nq = fo.nl.layout.n_q_total();
    let mut e0 = DVector::zeros(n_x);
    for k in 0..nq {
        e0[n_x / 2 - nq + k] = OUTPUT_INITIAL_ERROR;
    }
    let mut ff_off = design.law.clone();
    ff_off.feedforward.iter_mut().for_each(|v| *v = 0.0);
    let output_run = design
        .run_linear(
            &design.law,
            Some((&c_out, &gains)),
            &x_init,
            &(&x_init + &e0),
            &grid,
        )
        .map_err(|e| anyhow!("output-feedback run: {e}"))?;
    let output_strain: Vec<f64> = output_run.iter().map(|x| design.strain_energy(x)).collect();
    let off_law = Feedback {
        enabled: false,
        ..dvf(n_u, 0.0, model.force_limit)
    };
    let mut table_runs: Vec<(&str, Vec<f64>)> = vec![
        ("off", table(&off_law)?),
        (
            "dvf",
            table(&dvf(n_u, model.control.gain, model.force_limit))?,
        ),
        ("dvf_best", table(&dvf(n_u, best_gain, model.force_limit))?),
        ("lqr", table(&ff_off)?),
        ("lqr_ff", table(&design.law)?),
        ("lqr_ff_output", output_strain),
    ];
    // The output feedback inside the solutions, for the table CSV and the comparison.
    for (label, column) in [
        ("lqr_ff_output", "lqr_ff_output_perturbed"),
        ("nonlinear_lqr_ff_output", "nonlinear_lqr_ff_output"),
    ] {
        if let Some((_, o)) = cases.iter().zip(&outcomes).find(|(c, _)| c.label == label) {
            table_runs.push((column, o.strain.clone()));
        }
    }
    println!(
        "on the design's table ({} outputs: collocated velocities, root attitude, joint angles; \
         output feedback from an estimate 1 cm off in every elastic coordinate):",
        c_out.nrows()
    );
    for (label, u) in table_runs
        .iter()
        .filter(|(l, _)| !l.ends_with("_perturbed") && !l.starts_with("nonlinear"))
    {
        let (mean, max) = mean_max(u, i_end);
        let agree = cases
            .iter()
            .zip(&outcomes)
            .find(|(c, _)| c.label == *label && c.kind == SolutionKind::Perturbed)
            .map(|(_, o)| {
                let (pm, _) = mean_max(&o.strain, i_end);
                format!(
                    " (perturbed solution {pm:.4}, relative difference {:.1e})",
                    (mean - pm).abs() / pm
                )
            })
            .unwrap_or_default();
        println!("  {label:<14} mean U {mean:.4}, max U {max:.4}{agree}");
    }
    let err = design
        .estimation_error(&c_out, &gains, &e0)
        .map_err(|e| anyhow!("estimation error: {e}"))?;
    let mut at: Vec<f64> = [0.5 * maneuver_end, maneuver_end + 0.5, t_end - 0.5]
        .into_iter()
        .filter(|&t| t > 0.0 && t < t_end)
        .collect();
    // One line per node of the design's table, which each time is reported at (a short run
    // put `maneuver_end + 0.5` and `t_end - 0.5` on one node and printed it twice).
    at.sort_by(f64::total_cmp);
    at.dedup_by_key(|t| design.index(*t));
    print!("{}", lqr::frozen_report(&design, &at, 0.1));
    print!(
        "{}",
        observer::report(
            &design,
            &c_out,
            &gains,
            &err,
            &[0.0, maneuver_end, t_end],
            &at
        )
    );

    let csv = args.out.join("control_energy.csv");
    let mut f =
        std::fs::File::create(&csv).with_context(|| format!("cannot write {}", csv.display()))?;
    let head: Vec<&str> = cases.iter().map(|c| c.label).collect();
    writeln!(f, "t,{}", head.join(","))?;
    for (i, t) in grid.iter().enumerate() {
        let row: Vec<String> = outcomes
            .iter()
            .map(|o| format!("{:.9e}", o.energy[i]))
            .collect();
        writeln!(f, "{t},{}", row.join(","))?;
    }
    let strain_csv = args.out.join("control_strain_energy.csv");
    let mut f = std::fs::File::create(&strain_csv)
        .with_context(|| format!("cannot write {}", strain_csv.display()))?;
    writeln!(f, "t,{}", head.join(","))?;
    for (i, t) in grid.iter().enumerate() {
        let row: Vec<String> = outcomes
            .iter()
            .map(|o| format!("{:.9e}", o.strain[i]))
            .collect();
        writeln!(f, "{t},{}", row.join(","))?;
    }
    let table_csv = args.out.join("control_table_strain_energy.csv");
    let mut f = std::fs::File::create(&table_csv)
        .with_context(|| format!("cannot write {}", table_csv.display()))?;
    let th: Vec<&str> = table_runs.iter().map(|(l, _)| *l).collect();
    writeln!(f, "t,{}", th.join(","))?;
    for (i, t) in grid.iter().enumerate() {
        let row: Vec<String> = table_runs
            .iter()
            .map(|(_, u)| format!("{:.9e}", u[i]))
            .collect();
        writeln!(f, "{t},{}", row.join(","))?;
    }
    let color = |label: &str| {
        if label.ends_with("output") {
            RGBColor(148, 103, 189)
        } else if label.ends_with("dvf_best") {
            RGBColor(255, 127, 14)
        } else if label.ends_with("lqr_ff") {
            RGBColor(44, 160, 44)
        } else if label.ends_with("lqr") {
            RGBColor(31, 119, 180)
        } else if label.ends_with("dvf") {
            RGBColor(214, 39, 40)
        } else {
            RGBColor(120, 120, 120)
        }
    };
    let series: Vec<Series> = cases
        .iter()
        .zip(&outcomes)
        .map(|(c, o)| Series {
            label: Some(
                c.label
                    .replace('_', " + ")
                    .replace("lqr + ff", "lqr + feedforward"),
            ),
            color: color(c.label),
            dashed: c.kind == SolutionKind::Nonlinear,
            points: grid.iter().copied().zip(o.energy.iter().copied()).collect(),
        })
        .collect();
    let files = line_chart(
        &args.out.join("elastic_energy"),
        &format!(
            "{}: elastic energy, actuator force limit {limit} (dashed: nonlinear)",
            model.name
        ),
        "t (s)",
        "elastic energy (J)",
        &series,
    )?;
    let strain_series: Vec<Series> = cases
        .iter()
        .zip(&outcomes)
        // The output feedback is the perturbed solution's run (the table's agrees to 1e-5).
        .map(|(c, o)| (c.label, c.kind == SolutionKind::Nonlinear, &o.strain))
        .map(|(label, dashed, u)| Series {
            label: Some(label.replace('_', " ")),
            color: color(label),
            dashed,
            points: grid.iter().copied().zip(u.iter().copied()).collect(),
        })
        .collect();
    let strain_files = line_chart(
        &args.out.join("strain_energy"),
        &format!(
            "{}: strain energy, actuator force limit {limit} (dashed: nonlinear)",
            model.name
        ),
        "t (s)",
        "strain energy 1/2 q^T K q (J)",
        &strain_series,
    )?;
    println!(
        "wrote {}, {}, {} and {}, {}",
        csv.display(),
        strain_csv.display(),
        table_csv.display(),
        files.join(", "),
        strain_files.join(", ")
    );
    Ok(())
}
