//! `flexmb bench MODEL [--json]`: nanoseconds per right-hand-side evaluation and per integrator
//! step (RK4 at 1 ms, DOP853 at rtol 1e-8) on the generic and the generated path, for every
//! solution that has generated code (`flexmb::generated::SOLUTIONS`; perturbed in the model's
//! first-order form), at the same state (the
//! model's initial state, at t = 0.5 s, so that the torquers act), median of batches; the timing
//! itself is `flexmb::measure`. A measurement for people, not a timed test. For an elastic
//! solution of a model whose actuators act, the generated rhs is also timed with the control off
//! (no sensors, no law call), in batches alternating with the control on: the median of the
//! paired differences is what the actuators' law costs through `ActuatorLaw` on the generated
//! path, printed with half their interquartile range (the timing noise). For the elastic solutions the Jacobian is timed too (each
//! path's own, exact; `-` where the system has none), beside what the integrators' forward
//! differences would cost, `n + 1` generic right-hand sides.

use anyhow::{anyhow, Context, Result};
use flexmb::measure::{
    row_error, step_setup, time_jacobian, time_maneuver, time_rhs, time_steps, STEP_METHODS,
};
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::{FirstOrder, Totals};
use flexmb_runtime::integrate::{output_grid, IntegratorKind, Settings};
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

/// The law's cost on the generated path: `on` and `off` (the same scene with the control off)
/// timed in alternating batches of `reps` calls, so that a drift of the machine's speed reaches
/// both alike; `(median ns of on, median ns of off, median of the paired differences, half the
/// interquartile range of those differences)`. The last is the timing noise the difference is
/// to be read against.
fn law_cost(
    on: &mut dyn Dynamics,
    off: &mut dyn Dynamics,
    x_on: &[f64],
    x_off: &[f64],
    reps: usize,
    batches: usize,
) -> Result<(f64, f64, f64, f64)> {
    let (mut t_on, mut t_off, mut diff) = (Vec::new(), Vec::new(), Vec::new());
    let ns = |t: std::time::Duration| t.as_nanos() as f64 / reps as f64;
    for _ in 0..batches {
        let a = ns(time_rhs(on, x_on, reps).map_err(|e| anyhow!("{e}"))?);
        let b = ns(time_rhs(off, x_off, reps).map_err(|e| anyhow!("{e}"))?);
        t_on.push(a);
        t_off.push(b);
        diff.push(a - b);
    }
    diff.sort_by(f64::total_cmp);
    let n = diff.len();
    let half_iqr = 0.5 * (diff[(3 * n) / 4] - diff[n / 4]);
    Ok((median(t_on), median(t_off), median(diff), half_iqr))
}

/// Median ns per `jacobian` call over `batches` batches of `reps` calls; `None` without one.
fn ns_per_jacobian(
    d: &mut dyn Dynamics,
    x: &[f64],
    reps: usize,
    batches: usize,
) -> Result<Option<f64>> {
    let mut times = Vec::with_capacity(batches);
    for _ in 0..batches {
        match time_jacobian(d, x, reps).map_err(|e| anyhow!("{e}"))? {
            Some(t) => times.push(t.as_nanos() as f64 / reps as f64),
            None => return Ok(None),
        }
    }
    Ok(Some(median(times)))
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

/// The 10 s maneuver of issue 4 (the model's `t_end`): the generated perturbed solution, control
/// on, over the `states.csv` grid with its output rows (`first_order::Totals`), timed (median of
/// three runs) at the model's integrator and tolerances and with DOP853 at the same tolerances,
/// each also without output; the error of the rows against a reference run (DOP853 at rtol
/// 1e-12, atol 1e-14, same path): see [`flexmb::measure::row_error`].
struct Maneuver {
    t_end: f64,
    controlled: bool,
    runs: Vec<ManeuverRun>,
}

/// One integrator's run of the maneuver.
struct ManeuverRun {
    label: String,
    /// Wall time with the output rows and without them, ms (median of three runs).
    wall_ms: f64,
    wall_no_output_ms: f64,
    steps: usize,
    rhs: usize,
    /// The largest absolute error of the rows, and its column.
    err_abs: f64,
    err_abs_column: String,
    /// The largest error of a column over its range, and that column.
    err_rel: f64,
    err_rel_column: String,
    /// Where the method found the problem stiff for it (`Stats::stiff_at`).
    stiff_at: Option<f64>,
    /// Why the run stopped, if it did (then the figures above are not measured).
    failed: Option<String>,
}

impl ManeuverRun {
    fn failed(label: String, why: String) -> ManeuverRun {
        ManeuverRun {
            label,
            wall_ms: f64::NAN,
            wall_no_output_ms: f64::NAN,
            steps: 0,
            rhs: 0,
            err_abs: f64::NAN,
            err_abs_column: String::new(),
            err_rel: f64::NAN,
            err_rel_column: String::new(),
            stiff_at: None,
            failed: Some(why),
        }
    }
}

/// `s` as a JSON string literal (quotes, backslashes and control characters escaped).
fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => {
                out.push_str(&format!("\\u{:04x}", c as u32))
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The steps of the exponential integrator's maneuver runs: the output step divided by these.
const ETDRK4_STEP_DIVISORS: [f64; 3] = [4.0, 10.0, 20.0];

fn maneuver(model: &Model, text: &str) -> Result<Maneuver> {
    let opts = Options {
        control: Some(true),
        ..Options::default()
    };
    let sol = Solution::new(model, SolutionKind::Perturbed, &opts);
    let mut d = flexmb::generated::dynamics_for(model, text, SolutionKind::Perturbed, &opts)
        .map_err(|e| anyhow!("{e}"))?;
    let form = model.simulation.first_order;
    let mut totals = Totals::new(&FirstOrder::new(model, form));
    let width = totals.width();
    let names: Vec<String> = {
        let n_q: Vec<usize> = model.bodies.iter().map(|b| b.n_q()).collect();
        crate::simulate::states_header(model, &n_q)
            .into_iter()
            .skip(1)
            .collect()
    };
    let sim = &model.simulation;
    let grid = output_grid(sim.t_end, sim.output_step.min(sim.t_end));
    let x0 = sol.x0.as_slice();
    let mut reference = Vec::new();
    let tight = Settings::new(IntegratorKind::Dop853, 1e-12, 1e-14, sim.dt);
    time_maneuver(
        d.as_mut(),
        x0,
        &grid,
        &tight,
        Some(&mut totals),
        &mut reference,
    )
    .map_err(|e| anyhow!("the reference run: {e}"))?;
    let mut runs = Vec::new();
    let mut rows = Vec::new();
    let mut methods: Vec<Settings> =
        vec![Settings::new(sim.integrator, sim.rtol, sim.atol, sim.dt)];
    if sim.integrator != IntegratorKind::Dop853 {
        methods.push(Settings::new(
            IntegratorKind::Dop853,
            sim.rtol,
            sim.atol,
            sim.dt,
        ));
    }
    for k in ETDRK4_STEP_DIVISORS {
        let dt = sim.output_step / k;
        methods.push(Settings::new(IntegratorKind::Etdrk4, 0.0, 0.0, dt));
    }
    for settings in methods {
        let method = settings.method;
        let label = if method.is_fixed_step() {
            format!("{} dt {:.3e}", method.name(), settings.dt)
        } else {
            format!(
                "{} rtol {:.1e} atol {:.1e}",
                method.name(),
                sim.rtol,
                sim.atol
            )
        };
        let mut with = Vec::new();
        let mut without = Vec::new();
        let mut stats = None;
        let mut timed = || -> Result<(), String> {
            for _ in 0..3 {
                let (t, st) = time_maneuver(
                    d.as_mut(),
                    x0,
                    &grid,
                    &settings,
                    Some(&mut totals),
                    &mut rows,
                )?;
                with.push(t.as_secs_f64() * 1e3);
                stats = Some(st);
                let (t, _) =
                    time_maneuver(d.as_mut(), x0, &grid, &settings, None, &mut Vec::new())?;
                without.push(t.as_secs_f64() * 1e3);
            }
            Ok(())
        };
        match timed() {
            Ok(()) => {}
            // The exponential integrator's fixed steps may be too long for a scene: that run
            // fails on its own (a row that says why), the others are still measured.
            Err(e) if method == IntegratorKind::Etdrk4 => {
                runs.push(ManeuverRun::failed(label, e));
                continue;
            }
            Err(e) => return Err(anyhow!("{label}: {e}")),
        }
        let st = stats.expect("three runs");
        // `beam1.p.2` -> `p`, `beam2.tip.x` -> `tip`: the kinds whose largest range floors a
        // column's scale.
        let ((ea, ca), (er, cr)) = row_error(&rows, &reference, width, |c| {
            names[c].split('.').nth(1).unwrap_or("").to_string()
        });
        runs.push(ManeuverRun {
            label,
            wall_ms: median(with),
            wall_no_output_ms: median(without),
            steps: st.steps,
            rhs: st.rhs_evals,
            err_abs: ea,
            err_abs_column: names[ca].clone(),
            err_rel: er,
            err_rel_column: names[cr].clone(),
            stiff_at: st.stiff_at,
            failed: None,
        });
    }
    let controlled = model.control.enabled || opts.control == Some(true);
    Ok(Maneuver {
        t_end: sim.t_end,
        controlled: controlled
            && model.control.law != flexmb_runtime::model::ControlLaw::None
            && !model.actuators.is_empty(),
        runs,
    })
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
            // Off, a law with a state (an observer) has none: the plant's part of `x`.
            let n = d.dim().min(x.len());
            Some(law_cost(
                generated.as_mut(),
                d.as_mut(),
                x,
                &x[..n],
                reps,
                31,
            )?)
        } else {
            None
        };
        let jac = if kind == SolutionKind::Zero {
            None
        } else {
            Some((
                ns_per_jacobian(generated.as_mut(), x, (reps / 20).max(10), 11)?,
                ns_per_jacobian(generic.as_mut(), x, 3, 11)?,
                (x.len() + 1) as f64 * generic_ns,
            ))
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
            jac,
        ));
    }
    let man = maneuver(&model, &text);
    if json {
        let sols: Vec<String> = rows
            .iter()
            .map(|(name, g, c, r, steps, dt, off, jac)| {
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
                    .map(|(_, o, cost, noise)| {
                        format!(
                            ", \"generated_rhs_control_off_ns\": {o:.1}, \"law_cost_ns\": \
                             {cost:.1}, \"law_cost_noise_ns\": {noise:.1}"
                        )
                    })
                    .unwrap_or_default();
                let num = |v: &Option<f64>| v.map_or("null".to_string(), |v| format!("{v:.1}"));
                let jac_field = jac
                    .map(|(g, c, fd)| {
                        format!(
                            ", \"generated_jacobian_ns\": {}, \"generic_jacobian_ns\": {}, \
                             \"generic_differences_jacobian_ns\": {fd:.1}",
                            num(&g),
                            num(&c)
                        )
                    })
                    .unwrap_or_default();
                format!(
                    "\"{name}\": {{\"generated_rhs_ns\": {g:.1}, \"generic_rhs_ns\": {c:.1}, \
                     \"ratio\": {r:.2}{step_fields}, \"rk4_step_s\": {dt:e}{off_field}\
                     {jac_field}}}"
                )
            })
            .collect();
        let man = match &man {
            Ok(m) => {
                let runs: Vec<String> = m
                    .runs
                    .iter()
                    .map(|r| {
                        let ManeuverRun {
                            label,
                            wall_ms,
                            wall_no_output_ms,
                            steps,
                            rhs,
                            err_abs,
                            err_abs_column,
                            err_rel,
                            err_rel_column,
                            stiff_at,
                            failed,
                        } = r;
                        if let Some(why) = failed {
                            return format!(
                                "{{\"integrator\": \"{label}\", \"failed\": {}}}",
                                json_string(why)
                            );
                        }
                        // JSON has no NaN or infinity: a run that went non-finite (or lost rows)
                        // has `null` errors, one never found stiff a `null` time.
                        let num = |v: Option<f64>| {
                            v.filter(|v| v.is_finite())
                                .map_or("null".to_string(), |v| format!("{v:e}"))
                        };
                        let stiff = num(*stiff_at);
                        let (err_abs, err_rel) = (num(Some(*err_abs)), num(Some(*err_rel)));
                        format!(
                            "{{\"integrator\": \"{label}\", \"wall_ms\": {wall_ms:.3}, \
                             \"wall_no_output_ms\": {wall_no_output_ms:.3}, \"steps\": {steps}, \
                             \"rhs_evals\": {rhs}, \"err_abs\": {err_abs}, \"err_abs_column\": \
                             \"{err_abs_column}\", \"err_rel\": {err_rel}, \"err_rel_column\": \
                             \"{err_rel_column}\", \"stiff_at_s\": {stiff}}}"
                        )
                    })
                    .collect();
                format!(
                    ", \"maneuver\": {{\"t_end_s\": {}, \"controlled\": {}, \"path\": \
                             \"generated\", \"reference\": \"dop853 rtol 1e-12 atol 1e-14\", \
                             \"runs\": [{}]}}",
                    m.t_end,
                    m.controlled,
                    runs.join(", ")
                )
            }
            Err(e) => format!(", \"maneuver\": {{\"error\": {:?}}}", e.to_string()),
        };
        println!(
            "{{\"model\": \"{}\", \"solutions\": {{{}}}{man}}}",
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
        for (name, g, c, r, steps, dt, off, jac) in &rows {
            println!("  {name:9}  {:11}  {g:10.1}  {c:12.1}  {r:7.1}x", "rhs");
            if let Some((on, o, cost, noise)) = off {
                println!(
                    "  {:9}  {:11}  {o:10.1}  (generated, control off; timed alternately with \
                     the control on, {on:.1}: the law costs {cost:.1} ns, timing noise \
                     +-{noise:.1} ns)",
                    "", "rhs law off",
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
            if let Some((g, c, fd)) = jac {
                let cell = |v: &Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
                println!(
                    "  {:9}  {:11}  {:>10}  {:>12}  (exact; forward differences: n + 1 generic \
                     rhs = {fd:.1} ns)",
                    "",
                    "jacobian",
                    cell(g),
                    cell(c)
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
        match &man {
            Ok(m) => {
                let what = if m.controlled {
                    "controlled"
                } else {
                    "uncontrolled"
                };
                for r in &m.runs {
                    let ManeuverRun {
                        label,
                        wall_ms,
                        wall_no_output_ms,
                        steps,
                        rhs,
                        err_abs,
                        err_abs_column,
                        err_rel,
                        err_rel_column,
                        stiff_at,
                        failed,
                    } = r;
                    if let Some(why) = failed {
                        println!(
                            "maneuver {} s (perturbed, {what}, generated, {label}): failed: {why}",
                            m.t_end
                        );
                        continue;
                    }
                    let stiff = stiff_at.map_or(String::new(), |t| {
                        format!(
                            "; stiff for this method from t = {t:.3} s (at its stability limit)"
                        )
                    });
                    println!(
                        "maneuver {} s (perturbed, {what}, generated, {label}): {wall_ms:.2} ms \
                         ({wall_no_output_ms:.2} ms without output; {steps} steps, {rhs} rhs), \
                         error {err_abs:.2e} ({err_abs_column}), {err_rel:.2e} of its range \
                         ({err_rel_column}) vs reference (dop853 rtol 1e-12){stiff}",
                        m.t_end,
                    );
                }
            }
            Err(e) => println!("maneuver: not measured ({e})"),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    /// A failed run's message goes into the JSON through `json_string`: serde_json reads back
    /// the same string, quotes, backslashes, control characters and non-ASCII included.
    #[test]
    fn json_string_round_trips_through_serde_json() {
        for s in [
            "plain",
            "a \"quoted\" \\ path\\x",
            "tab\there\nnew\u{1}\u{7f}",
            "θ₂ = 90°",
            "",
        ] {
            let back: String = serde_json::from_str(&super::json_string(s)).unwrap();
            assert_eq!(back, s);
        }
    }
}
