//! `flexmb bench MODEL [--json]`: nanoseconds per right-hand-side evaluation and per integrator
//! step (RK4 at 1 ms, DOP853 at rtol 1e-8) on the generic and the generated path, for every
//! solution that has generated code (`crate::generated::SOLUTIONS`; perturbed in the model's
//! first-order form), at the same state (the
//! model's initial state, at t = 0.5 s, so that the torquers act), median of batches, the two
//! paths in alternating batches (their ratio: the median of the batches' ratios, with half their
//! interquartile range as its noise); the timing itself is `crate::measure`. A measurement for people, not a timed test. For an elastic
//! solution of a model whose actuators act, the generated rhs is also timed with the control off
//! (no sensors, no law call), in batches alternating with the control on: the median of the
//! paired differences is what the actuators' law costs through `ActuatorLaw` on the generated
//! path, printed with half their interquartile range (the timing noise). For the elastic solutions the Jacobian is timed too (each
//! path's own, exact; `-` where the system has none), beside what the integrators' forward
//! differences would cost, `n + 1` generic right-hand sides.

use crate::measure::{
    row_error, step_setup, time_jacobian, time_maneuver, time_rhs, time_steps, STEP_METHODS,
};
use anyhow::{anyhow, Context, Result};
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

/// `batches` pairs of measurements, `a` then `b` in each: what two things cost timed in
/// alternating batches, so that a change of the machine's speed reaches both alike. This
/// machine (a 2-core VM) runs for seconds at a time about 1.3 times slower or faster (the same
/// binary, pinned to one core: 78 or 104 ns per generated zero-order rhs from one run to the
/// next), so two paths timed one after the other gave ratios from 14x to 25x.
fn alternating(
    batches: usize,
    mut a: impl FnMut() -> Result<f64>,
    mut b: impl FnMut() -> Result<f64>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut va, mut vb) = (Vec::with_capacity(batches), Vec::with_capacity(batches));
    for _ in 0..batches {
        va.push(a()?);
        vb.push(b()?);
    }
    Ok((va, vb))
}

/// Half the interquartile range of `v` (sorted here).
fn half_iqr(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    0.5 * (v[(3 * n) / 4] - v[n / 4])
}

/// Two paths timed in alternating batches: each one's median ns, and the median and half the
/// interquartile range of the per-batch ratios `slow / fast` (the ratio and its timing noise).
struct Paired {
    fast: f64,
    slow: f64,
    ratio: f64,
    ratio_noise: f64,
}

impl Paired {
    fn new(fast: Vec<f64>, slow: Vec<f64>) -> Paired {
        let ratios: Vec<f64> = slow.iter().zip(&fast).map(|(s, f)| s / f).collect();
        Paired {
            fast: median(fast),
            slow: median(slow),
            ratio: median(ratios.clone()),
            ratio_noise: half_iqr(ratios),
        }
    }
}

/// ns per `rhs` call of `generated` (batches of `reps` calls) and `generic` (batches of
/// `generic_reps`), timed in alternating batches.
fn paired_rhs(
    generated: &mut dyn Dynamics,
    generic: &mut dyn Dynamics,
    x: &[f64],
    reps: usize,
    generic_reps: usize,
    batches: usize,
) -> Result<Paired> {
    let per_call = |d: &mut dyn Dynamics, reps: usize| -> Result<f64> {
        let t = time_rhs(d, x, reps).map_err(|e| anyhow!("{e}"))?;
        Ok(t.as_nanos() as f64 / reps as f64)
    };
    let (g, c) = alternating(
        batches,
        || per_call(generated, reps),
        || per_call(generic, generic_reps),
    )?;
    Ok(Paired::new(g, c))
}

/// The law's cost on the generated path: `on` and `off` (the same scene with the control off)
/// timed in alternating batches of `reps` calls ([`alternating`]); `(median ns of on, median
/// ns of off, median of the paired differences, half the interquartile range of those
/// differences)`. The last is the timing noise the difference is to be read against.
fn law_cost(
    on: &mut dyn Dynamics,
    off: &mut dyn Dynamics,
    x_on: &[f64],
    x_off: &[f64],
    reps: usize,
    batches: usize,
) -> Result<(f64, f64, f64, f64)> {
    let ns = |t: std::time::Duration| t.as_nanos() as f64 / reps as f64;
    let (t_on, t_off) = alternating(
        batches,
        || Ok(ns(time_rhs(on, x_on, reps).map_err(|e| anyhow!("{e}"))?)),
        || Ok(ns(time_rhs(off, x_off, reps).map_err(|e| anyhow!("{e}"))?)),
    )?;
    let diff: Vec<f64> = t_on.iter().zip(&t_off).map(|(a, b)| a - b).collect();
    Ok((
        median(t_on),
        median(t_off),
        median(diff.clone()),
        half_iqr(diff),
    ))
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

/// ns per accepted step of each of `STEP_METHODS` on both paths, over `batches` runs of a window
/// of at least 20 steps (settings and window found on `generic`, the same for both paths) timed
/// in alternating batches ([`alternating`]: a batch is the median of four generated runs, then
/// one generic run), with the RK4 step used.
fn ns_per_step(
    generated: &mut dyn Dynamics,
    generic: &mut dyn Dynamics,
    x: &[f64],
    batches: usize,
) -> Result<(Vec<Paired>, f64)> {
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
        let (g, c) = alternating(batches, || per_step(generated, 4), || per_step(generic, 1))?;
        out.push(Paired::new(g, c));
    }
    Ok((out, dt))
}

/// The 10 s maneuver (the model's `t_end`): the generated perturbed solution, control
/// on, over the `states.csv` grid with its output rows (`first_order::Totals`), timed (median of
/// three runs) at the model's integrator and tolerances and with DOP853 at the same tolerances,
/// each also without output; the error of the rows against a reference run (DOP853 at rtol
/// 1e-12, atol 1e-14, same path): see [`crate::measure::row_error`].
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
/// The maneuver runs of the exponential integrator at the first of those steps with its linear
/// part formed again every this many steps (`Settings::relinearize`).
const ETDRK4_RELINEARIZE: [usize; 2] = [10, 40];

fn maneuver(model: &Model, text: &str) -> Result<Maneuver> {
    let opts = Options {
        control: Some(true),
        ..Options::default()
    };
    let sol = Solution::new(model, SolutionKind::Perturbed, &opts);
    let mut d = crate::generated::dynamics_for(model, text, SolutionKind::Perturbed, &opts)
        .map_err(|e| anyhow!("{e}"))?;
    let form = model.simulation.first_order;
    let mut totals = Totals::new(&FirstOrder::new(model, form));
    let width = totals.width();
    let names: Vec<String> = {
        let n_q: Vec<usize> = model.bodies.iter().map(|b| b.n_q()).collect();
        flexmb_runtime::output::states_header(model, &n_q)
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
    // The longest of those steps with the linear part formed again along the run: what a
    // frozen `L` costs in accuracy where the scene's stiff modes move with the maneuver.
    for every in ETDRK4_RELINEARIZE {
        let mut s = Settings::new(
            IntegratorKind::Etdrk4,
            0.0,
            0.0,
            sim.output_step / ETDRK4_STEP_DIVISORS[0],
        );
        s.relinearize = every;
        methods.push(s);
    }
    for settings in methods {
        let method = settings.method;
        let label = if settings.relinearize > 0 {
            format!(
                "{} dt {:.3e} relinearized every {} steps",
                method.name(),
                settings.dt,
                settings.relinearize
            )
        } else if method.is_fixed_step() {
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

/// Why `bench` cannot run on `path`: the generated code is missing or stale (`message`, from
/// `dynamics_for`, without its advice to take the generic path, which `bench` has no flag for:
/// it times one path against the other).
fn no_code(path: &Path, message: &str) -> anyhow::Error {
    anyhow!(
        "{}: {} (bench times the generated code against the generic path, so it needs the \
         code)",
        path.display(),
        crate::generated::reason_only(message)
    )
}

pub fn run(path: &Path, json: bool, reps: usize) -> Result<()> {
    let model = Model::from_file(path)?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let opts = Options::default();
    let mut rows = Vec::new();
    let mut n_x = Vec::new();
    for kind in crate::generated::SOLUTIONS {
        let sol = Solution::new(&model, kind, &opts);
        let mut generic = sol.dynamics;
        let mut generated = crate::generated::dynamics_for(&model, &text, kind, &opts)
            .map_err(|e| no_code(path, &e))?;
        let x = sol.x0.as_slice();
        // Fewer generic repetitions: it is the slow one.
        let gen_reps = (reps / 20).max(10);
        let rhs = paired_rhs(generated.as_mut(), generic.as_mut(), x, reps, gen_reps, 31)?;
        let generic_ns = rhs.slow;
        let (steps, dt) = ns_per_step(generated.as_mut(), generic.as_mut(), x, 5)?;
        let law_acts = kind != SolutionKind::Zero
            && !model.actuators.is_empty()
            && Solution::prepared(&model, &opts).control.enabled;
        let off_ns = if law_acts {
            let off = Options {
                control: Some(false),
                ..opts.clone()
            };
            let mut d = crate::generated::dynamics_for(&model, &text, kind, &off)
                .map_err(|e| no_code(path, &e))?;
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
        rows.push((name, rhs, steps, dt, off_ns, jac));
    }
    let man = maneuver(&model, &text);
    if json {
        let sols: Vec<String> = rows
            .iter()
            .map(|(name, rhs, steps, dt, off, jac)| {
                let step_fields: String = STEP_METHODS
                    .iter()
                    .zip(steps)
                    .map(|((_, m), p)| {
                        format!(
                            ", \"generated_{m}_step_ns\": {:.1}, \"generic_{m}_step_ns\": \
                             {:.1}, \"{m}_step_ratio\": {:.2}, \"{m}_step_ratio_noise\": {:.2}",
                            p.fast, p.slow, p.ratio, p.ratio_noise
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
                    "\"{name}\": {{\"generated_rhs_ns\": {:.1}, \"generic_rhs_ns\": {:.1}, \
                     \"ratio\": {:.2}, \"ratio_noise\": {:.2}{step_fields}, \"rk4_step_s\": \
                     {dt:e}{off_field}{jac_field}}}",
                    rhs.fast, rhs.slow, rhs.ratio, rhs.ratio_noise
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
             DOP853 at rtol 1e-8; the two paths timed in alternating batches, ratio = median of \
             the batches' ratios (noise: half their interquartile range):",
            model.name,
            n_x.join(", ")
        );
        println!("  solution   per            generated       generic    ratio (noise)");
        for (name, rhs, steps, dt, off, jac) in &rows {
            println!(
                "  {name:9}  {:11}  {:10.1}  {:12.1}  {:7.1}x (+-{:.1})",
                "rhs", rhs.fast, rhs.slow, rhs.ratio, rhs.ratio_noise
            );
            if let Some((on, o, cost, noise)) = off {
                println!(
                    "  {:9}  {:11}  {o:10.1}  (generated, control off; timed alternately with \
                     the control on, {on:.1}: the law costs {cost:.1} ns, timing noise \
                     +-{noise:.1} ns)",
                    "", "rhs law off",
                );
            }
            for ((method, m), p) in STEP_METHODS.iter().zip(steps) {
                let what = if *method == flexmb_runtime::integrate::IntegratorKind::Rk4 {
                    format!("{m} ({dt:.0e})")
                } else {
                    format!("{m} step")
                };
                println!(
                    "  {:9}  {what:11}  {:10.1}  {:12.1}  {:7.1}x (+-{:.1})",
                    "", p.fast, p.slow, p.ratio, p.ratio_noise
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
        .filter(|k| !crate::generated::SOLUTIONS.contains(k))
        .map(|k| format!("{k:?}").to_lowercase())
        .collect();
        if !missing.is_empty() {
            println!("  (no generated code yet: {})", missing.join(", "));
        }
        println!(
            "  (perturbed: the model's first-order form, {})",
            match model.simulation.first_order {
                flexmb_runtime::model::FirstOrderForm::Paper => "the paper's (59)",
                flexmb_runtime::model::FirstOrderForm::FreeJoint => "free joint",
            }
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
    /// The ratio of two paths timed in alternating batches is the median of the batches' own
    /// ratios: a machine that turns 2x slower from the third batch on (the fast path's third
    /// batch already slow, the slow path's not yet) leaves it at 10, where the ratio of the two
    /// medians (10 / 2) is off by that factor.
    #[test]
    fn paired_ratio_is_the_median_of_the_batches_ratios() {
        let fast = vec![1.0, 1.0, 2.0, 2.0, 2.0];
        let slow = vec![10.0, 10.0, 10.0, 20.0, 20.0];
        let p = super::Paired::new(fast, slow);
        assert_eq!((p.fast, p.slow), (2.0, 10.0));
        // Batch ratios 10, 10, 5, 10, 10.
        assert_eq!(p.ratio, 10.0);
        assert_eq!(p.ratio_noise, 0.0);
        let p = super::Paired::new(vec![1.0; 4], vec![8.0, 10.0, 12.0, 14.0]);
        // Sorted ratios 8, 10, 12, 14: median the upper middle one, half the IQR (14 - 10) / 2.
        assert_eq!((p.ratio, p.ratio_noise), (12.0, 2.0));
    }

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
