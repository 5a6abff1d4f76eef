//! `flexmb bench MODEL [--json]`: nanoseconds per right-hand-side evaluation and per integrator
//! step (RK4 at 1 ms, DOP853 at rtol 1e-8) on the generic and the generated path, for every
//! solution that has generated code (`flexmb::generated::SOLUTIONS`; perturbed in the model's
//! first-order form), at the same state (the
//! model's initial state, at t = 0.5 s, so that the torquers act), median of batches; the timing
//! itself is `flexmb::measure`. A measurement for people, not a timed test. For an elastic
//! solution of a model whose actuators act, the generated rhs is also timed with the control off
//! (no sensors, no law call): the difference is what the actuators' law costs through
//! `ActuatorLaw` on the generated path.

use anyhow::{anyhow, Context, Result};
use flexmb::measure::{step_setup, time_rhs, time_steps, STEP_METHODS};
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use std::path::Path;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median ns per `rhs` call over `batches` batches of `reps` calls.
fn ns_per_rhs(d: &mut dyn Dynamics, x: &[f64], reps: usize, batches: usize) -> Result<f64> {
    let times = (0..batches)
        .map(|_| time_rhs(d, x, reps).map(|t| t.as_nanos() as f64 / reps as f64))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(median(times))
}

/// Median ns per accepted step of each of `STEP_METHODS` over `batches` runs of a window of at
/// least 20 steps (settings and window found on `generic`, the same for both paths), with the
/// RK4 step used.
fn ns_per_step(
    generated: &mut dyn Dynamics,
    generic: &mut dyn Dynamics,
    x: &[f64],
    batches: usize,
) -> Result<(Vec<(f64, f64)>, f64)> {
    let (mut out, mut dt) = (Vec::new(), 0.0);
    for (method, _) in STEP_METHODS {
        let (settings, window) = step_setup(generic, x, method, 20).map_err(|e| anyhow!("{e}"))?;
        if method == flexmb_runtime::integrate::IntegratorKind::Rk4 {
            dt = settings.dt;
        }
        let per_step = |d: &mut dyn Dynamics, batches: usize| -> Result<f64> {
            let times = (0..batches)
                .map(|_| {
                    time_steps(d, x, window, &settings)
                        .map(|(t, steps)| t.as_nanos() as f64 / steps as f64)
                })
                .collect::<Result<Vec<_>, _>>()
                .map_err(|e| anyhow!("{e}"))?;
            Ok(median(times))
        };
        let g = per_step(generated, 4 * batches)?;
        let c = per_step(generic, batches)?;
        out.push((g, c));
    }
    Ok((out, dt))
}

pub fn run(path: &Path, json: bool, reps: usize) -> Result<()> {
    let model = Model::from_file(path)?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let opts = Options::default();
    let mut rows = Vec::new();
    let mut n_x = Vec::new();
    for kind in flexmb::generated::SOLUTIONS {
        let sol = Solution::new(&model, kind, &opts);
        let mut generic = sol.dynamics;
        let mut generated = flexmb::generated::dynamics_for(&model, &text, kind, &opts)
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let x = sol.x0.as_slice();
        let gen_ns = ns_per_rhs(generated.as_mut(), x, reps, 31)?;
        // Fewer generic repetitions: it is the slow one.
        let gen_reps = (reps / 20).max(10);
        let generic_ns = ns_per_rhs(generic.as_mut(), x, gen_reps, 31)?;
        let (steps, dt) = ns_per_step(generated.as_mut(), generic.as_mut(), x, 5)?;
        let law_acts = kind != SolutionKind::Zero
            && !model.actuators.is_empty()
            && Solution::prepared(&model, &opts).control.enabled;
        let off_ns = if law_acts {
            let off = Options {
                control: Some(false),
                ..opts.clone()
            };
            let mut d = flexmb::generated::dynamics_for(&model, &text, kind, &off)
                .map_err(|e| anyhow!("{}: {e}", path.display()))?;
            Some(ns_per_rhs(d.as_mut(), x, reps, 31)?)
        } else {
            None
        };
        let name = match kind {
            SolutionKind::Zero => "zero",
            SolutionKind::Perturbed => "perturbed",
            SolutionKind::Nonlinear => "nonlinear",
        };
        n_x.push(format!("{name} {}", x.len()));
        rows.push((
            name,
            gen_ns,
            generic_ns,
            generic_ns / gen_ns,
            steps,
            dt,
            off_ns,
        ));
    }
    if json {
        let sols: Vec<String> = rows
            .iter()
            .map(|(name, g, c, r, steps, dt, off)| {
                let step_fields: String = STEP_METHODS
                    .iter()
                    .zip(steps)
                    .map(|((_, m), (sg, sc))| {
                        format!(
                            ", \"generated_{m}_step_ns\": {sg:.1}, \"generic_{m}_step_ns\": \
                             {sc:.1}, \"{m}_step_ratio\": {:.2}",
                            sc / sg
                        )
                    })
                    .collect();
                let off_field = off
                    .map(|o| format!(", \"generated_rhs_control_off_ns\": {o:.1}"))
                    .unwrap_or_default();
                format!(
                    "\"{name}\": {{\"generated_rhs_ns\": {g:.1}, \"generic_rhs_ns\": {c:.1}, \
                     \"ratio\": {r:.2}{step_fields}, \"rk4_step_s\": {dt:e}{off_field}}}"
                )
            })
            .collect();
        println!(
            "{{\"model\": \"{}\", \"solutions\": {{{}}}}}",
            model.name,
            sols.join(", ")
        );
    } else {
        println!(
            "{} (states: {}), median ns, same state (t = 0.5 s); steps: RK4 (step in brackets), \
             DOP853 at rtol 1e-8:",
            model.name,
            n_x.join(", ")
        );
        println!("  solution   per            generated       generic    ratio");
        for (name, g, c, r, steps, dt, off) in &rows {
            println!("  {name:9}  {:11}  {g:10.1}  {c:12.1}  {r:7.1}x", "rhs");
            if let Some(o) = off {
                println!(
                    "  {:9}  {:11}  {o:10.1}  (generated, control off: the law costs {:.1} ns)",
                    "",
                    "rhs law off",
                    g - o
                );
            }
            for ((method, m), (sg, sc)) in STEP_METHODS.iter().zip(steps) {
                let what = if *method == flexmb_runtime::integrate::IntegratorKind::Rk4 {
                    format!("{m} ({dt:.0e})")
                } else {
                    format!("{m} step")
                };
                println!(
                    "  {:9}  {what:11}  {sg:10.1}  {sc:12.1}  {:7.1}x",
                    "",
                    sc / sg
                );
            }
        }
        let missing: Vec<_> = [
            SolutionKind::Zero,
            SolutionKind::Perturbed,
            SolutionKind::Nonlinear,
        ]
        .into_iter()
        .filter(|k| !flexmb::generated::SOLUTIONS.contains(k))
        .map(|k| format!("{k:?}").to_lowercase())
        .collect();
        if !missing.is_empty() {
            println!("  (no generated code yet: {})", missing.join(", "));
        }
        println!(
            "  (perturbed: the model's first-order form, {:?})",
            model.simulation.first_order
        );
    }
    Ok(())
}
