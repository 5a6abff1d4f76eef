//! Integrators against problems with known solutions: convergence at their orders, breakpoints.

use flexmb_runtime::dynamics::{Dynamics, DynamicsError};
use flexmb_runtime::integrate::{integrate, output_grid, IntegrateError, IntegratorKind, Settings};

mod common;
use common::Oscillator;

fn run(method: IntegratorKind, rtol: f64, dt: f64) -> (f64, usize) {
    let mut sys = Oscillator {
        w: 2.0,
        f: 1.0,
        t_s: 1.3,
        mid: None,
    };
    let grid = output_grid(3.0, 0.1);
    let mut max_err: f64 = 0.0;
    let exact = Oscillator {
        w: 2.0,
        f: 1.0,
        t_s: 1.3,
        mid: None,
    };
    let mut obs = |t: f64, x: &[f64]| {
        let e = exact.exact(t);
        max_err = max_err.max((x[0] - e[0]).abs()).max((x[1] - e[1]).abs());
        Ok(())
    };
    let st = integrate(
        &mut sys,
        &[0.0, 0.0],
        &grid,
        &Settings::new(method, rtol, rtol * 1e-2, dt),
        &mut obs,
    )
    .unwrap();
    (max_err, st.steps)
}

#[test]
fn rk4_converges_at_order_4_across_a_switch() {
    let (e1, _) = run(IntegratorKind::Rk4, 1e-6, 0.02);
    let (e2, _) = run(IntegratorKind::Rk4, 1e-6, 0.01);
    let order = (e1 / e2).log2();
    println!("rk4: err(dt=0.02) = {e1:.3e}, err(dt=0.01) = {e2:.3e}, order {order:.3}");
    assert!((order - 4.0).abs() < 0.3, "order {order}");
}

#[test]
fn dp45_converges_at_order_5_with_dense_output() {
    // Error against work: err ~ steps^-5 for a 5th-order method.
    let (e1, n1) = run(IntegratorKind::Dp45, 1e-6, 0.0);
    let (e2, n2) = run(IntegratorKind::Dp45, 1e-9, 0.0);
    let order = (e1 / e2).ln() / (n2 as f64 / n1 as f64).ln();
    println!("dp45: err {e1:.3e} ({n1} steps) -> {e2:.3e} ({n2} steps), order {order:.3}");
    assert!(e2 < 1e-8, "{e2}");
    assert!(order > 4.0 && order < 6.5, "order {order}");
}

#[test]
fn dp45_at_constant_step_has_order_5() {
    // Loose tolerance (never rejects) and a step cap: a constant-step Dormand-Prince.
    let mut errs = Vec::new();
    for h in [0.1, 0.05, 0.025] {
        let mut sys = Oscillator {
            w: 2.0,
            f: 1.0,
            t_s: 1.3,
            mid: None,
        };
        let exact = Oscillator {
            w: 2.0,
            f: 1.0,
            t_s: 1.3,
            mid: None,
        };
        let mut s = Settings::new(IntegratorKind::Dp45, 1.0, 1.0, 0.0);
        s.h_max = h;
        let grid = [0.0, 1.3, 3.0];
        let mut e: f64 = 0.0;
        integrate(&mut sys, &[0.0, 0.0], &grid, &s, &mut |t, x| {
            let ex = exact.exact(t);
            e = e.max((x[0] - ex[0]).abs().max((x[1] - ex[1]).abs()));
            Ok(())
        })
        .unwrap();
        errs.push(e);
    }
    let p1 = (errs[0] / errs[1]).log2();
    let p2 = (errs[1] / errs[2]).log2();
    println!("dp45 constant step: errors {errs:?}, orders {p1:.2}, {p2:.2}");
    assert!((p2 - 5.0).abs() < 0.3, "{p2}");
}

struct Blowup;
impl Dynamics for Blowup {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = x[0] * x[0];
        Ok(())
    }
    fn state_name(&self, _i: usize) -> String {
        "blowup.x".into()
    }
}

#[test]
fn a_solution_that_blows_up_stops_with_a_named_error() {
    // x' = x^2, x(0) = 1 blows up at t = 1.
    for method in [IntegratorKind::Rk4, IntegratorKind::Dp45] {
        let grid = output_grid(2.0, 0.1);
        let err = integrate(
            &mut Blowup,
            &[1.0],
            &grid,
            &Settings::new(method, 1e-8, 1e-10, 0.01),
            &mut |_, _| Ok(()),
        )
        .unwrap_err();
        let msg = err.to_string();
        println!("{method:?}: {msg}");
        match err {
            IntegrateError::NonFinite { t, .. } => assert!(t > 0.9 && t < 1.2, "{t}"),
            IntegrateError::StepTooSmall { t, .. } => assert!(t > 0.9 && t < 1.01, "{t}"),
            other => panic!("unexpected {other:?}"),
        }
        assert!(msg.contains("t = "));
    }
}

/// `x' = x^2 / T`, `x(0) = 1`: blows up at `t = T`.
struct SlowBlowup(f64);
impl Dynamics for SlowBlowup {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = x[0] * x[0] / self.0;
        Ok(())
    }
    fn state_name(&self, _i: usize) -> String {
        "blowup.x".into()
    }
}

#[test]
fn a_run_that_stops_at_an_absurd_time_says_when_in_a_short_number() {
    // Blowing up at t = 1e158 s: `{:.6}` of that time is 166 characters; the message gives it in
    // exponent form, and at an ordinary time as before.
    for (blowup, dt, when) in [
        (1e158, 1e155, "at t = 1.003000e158 s"),
        (1.0, 1e-3, "at t = 1.003000 s"),
    ] {
        let err = integrate(
            &mut SlowBlowup(blowup),
            &[1.0],
            &[0.0, 2.0 * blowup],
            &Settings::new(IntegratorKind::Rk4, 1e-8, 1e-10, dt),
            &mut |_, _| Ok(()),
        )
        .unwrap_err();
        let msg = err.to_string();
        println!("{msg}");
        assert!(matches!(err, IntegrateError::NonFinite { .. }), "{err:?}");
        assert!(msg.contains(when) && msg.len() < 200, "{msg}");
    }
}

/// Settings a run cannot honour are refused before the first right-hand side: an `rtol` below
/// round-off (it ran until the step fell to zero) and a fixed step that needs more than
/// `max_steps` steps (a `dt = 1e-300` ran 50 million RK4 steps first).
#[test]
fn settings_a_run_cannot_honour_are_refused_up_front() {
    struct Counted(usize);
    impl Dynamics for Counted {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
            self.0 += 1;
            dx[0] = 1.0;
            Ok(())
        }
    }
    let grid = output_grid(10.0, 0.1);
    for (settings, phrase) in [
        (
            Settings::new(IntegratorKind::Dop853, 1e-300, 1e-10, 0.0),
            "rtol = 1e-300 is below 1e-14",
        ),
        (
            Settings::new(IntegratorKind::Esdirk4, 5e-15, 1e-10, 0.0),
            "is below 1e-14",
        ),
        (
            Settings::new(IntegratorKind::Rk4, 1e-8, 1e-10, 1e-300),
            "1.000e301 steps, more than the cap of 50000000",
        ),
        (
            Settings::new(IntegratorKind::Etdrk4, 1e-8, 1e-10, 1e-7),
            "1.000e8 steps, more than the cap",
        ),
    ] {
        let mut sys = Counted(0);
        let err = integrate(&mut sys, &[0.0], &grid, &settings, &mut |_, _| Ok(())).unwrap_err();
        println!("{:?}: {err}", settings.method);
        assert!(matches!(err, IntegrateError::Settings(_)), "{err:?}");
        assert!(err.to_string().contains(phrase), "{err}");
        assert_eq!(sys.0, 0, "{:?}: the run started", settings.method);
    }
    // At the bound the run goes: rtol 1e-14 (dop853 on x' = 1 is exact).
    let mut sys = Counted(0);
    let ok = Settings::new(IntegratorKind::Dop853, 1e-14, 1e-16, 0.0);
    integrate(&mut sys, &[0.0], &grid, &ok, &mut |_, _| Ok(())).unwrap();
}

/// A collapsed adaptive step names the method and the state that changed most in the last step
/// tried, and does not call an implicit method explicit.
#[test]
fn a_collapsed_step_names_the_method_and_the_state() {
    for (method, explicit) in [
        (IntegratorKind::Dp45, true),
        (IntegratorKind::TrBdf2, false),
    ] {
        let grid = output_grid(2.0, 0.1);
        let err = integrate(
            &mut Blowup,
            &[1.0],
            &grid,
            &Settings::new(method, 1e-8, 1e-10, 0.01),
            &mut |_, _| Ok(()),
        )
        .unwrap_err();
        let msg = err.to_string();
        println!("{method:?}: {msg}");
        if let IntegrateError::StepTooSmall { component, .. } = &err {
            assert_eq!(component.as_deref(), Some("blowup.x"), "{msg}");
            assert!(
                msg.contains(&format!("{}'s step size fell", method.name())),
                "{msg}"
            );
            assert_eq!(msg.contains("explicit method"), explicit, "{msg}");
        } else {
            // Blowing up may also end as a non-finite state first; that names the state too.
            assert!(msg.contains("blowup.x"), "{msg}");
        }
    }
}

#[test]
fn dop853_at_constant_step_has_order_8_and_its_dense_output_order_7() {
    // Outputs at the step ends measure the 8th-order solution; outputs inside the steps the
    // 7th-order continuous extension.
    let mut end_errs = Vec::new();
    let mut mid_errs = Vec::new();
    for h in [0.2, 0.1, 0.05] {
        for (grid, errs) in [
            (vec![0.0, 1.3, 3.0], &mut end_errs),
            (output_grid(3.0, 0.0371), &mut mid_errs),
        ] {
            let mut sys = Oscillator {
                w: 2.0,
                f: 1.0,
                t_s: 1.3,
                mid: None,
            };
            let exact = Oscillator {
                w: 2.0,
                f: 1.0,
                t_s: 1.3,
                mid: None,
            };
            let mut s = Settings::new(IntegratorKind::Dop853, 1.0, 1.0, 0.0);
            s.h_max = h;
            let mut e: f64 = 0.0;
            let st = integrate(&mut sys, &[0.0, 0.0], &grid, &s, &mut |t, x| {
                let ex = exact.exact(t);
                e = e.max((x[0] - ex[0]).abs().max((x[1] - ex[1]).abs()));
                Ok(())
            })
            .unwrap();
            assert_eq!(st.rejected, 0);
            errs.push(e);
        }
    }
    let p_end = (end_errs[1] / end_errs[2]).log2();
    let p_mid = (mid_errs[1] / mid_errs[2]).log2();
    println!("dop853 constant step: step-end errors {end_errs:?} (order {p_end:.2}); dense {mid_errs:?} (order {p_mid:.2})");
    assert!((p_end - 8.0).abs() < 0.6, "{p_end}");
    assert!(p_mid > 6.4, "{p_mid}");
}

#[test]
fn dop853_meets_its_tolerance_in_fewer_steps_than_dp45() {
    let (e45, n45) = run(IntegratorKind::Dp45, 1e-10, 0.0);
    let (e853, n853) = run(IntegratorKind::Dop853, 1e-10, 0.0);
    println!(
        "rtol 1e-10: dp45 {n45} steps, error {e45:.2e}; dop853 {n853} steps, error {e853:.2e}"
    );
    assert!(e853 < 1e-8, "{e853}");
    assert!(n853 * 2 < n45, "{n853} vs {n45}");
}

/// `x' = cos t` from 0 (`x = sin t`) with a right-hand side that refuses states above `limit`,
/// as a deflection or attitude check does.
struct Bounded {
    limit: f64,
}

impl Dynamics for Bounded {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        if x[0] > self.limit {
            return Err(DynamicsError {
                t,
                message: format!("x = {} is above the limit {}", x[0], self.limit),
            });
        }
        dx[0] = t.cos();
        Ok(())
    }
}

#[test]
fn a_refusal_at_a_trial_stage_rejects_the_step_and_a_real_crossing_stops_the_run() {
    // The solution peaks at 1 (t = pi/2). Limit 1 + 1e-3: the solution never passes it, but the
    // stages of a large trial step do; every adaptive method must shrink the step and finish.
    // Limit 0.9: the solution passes it at t = asin(0.9); the run must stop with the right-hand
    // side's own message near that time, not with "step too small".
    for method in [
        IntegratorKind::Dp45,
        IntegratorKind::Dop853,
        IntegratorKind::TrBdf2,
        IntegratorKind::Esdirk4,
    ] {
        let settings = Settings::new(method, 1e-6, 1e-8, 0.0);
        let grid = output_grid(3.0, 1.5);
        let mut peak: f64 = 0.0;
        let st = integrate(
            &mut Bounded { limit: 1.0 + 1e-3 },
            &[0.0],
            &grid,
            &settings,
            &mut |_, x| {
                peak = peak.max(x[0]);
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{method:?}: {e}"));
        println!(
            "{method:?}: finished with {} steps, {} rejected",
            st.steps, st.rejected
        );
        let err = integrate(
            &mut Bounded { limit: 0.9 },
            &[0.0],
            &grid,
            &settings,
            &mut |_, _| Ok(()),
        )
        .unwrap_err();
        let IntegrateError::Dynamics(e) = &err else {
            panic!("{method:?}: {err}");
        };
        println!("{method:?}: stopped: {e}");
        assert!(e.message.contains("above the limit 0.9"), "{e}");
        assert!(
            (e.t - 0.9f64.asin()).abs() < 0.05,
            "{method:?}: stopped at {} s, crossing at {} s",
            e.t,
            0.9f64.asin()
        );
    }
}

/// `x' = -lambda (x - cos t) - sin t` (exact `cos t` from 1) and its oscillating twin
/// `x'' = -w^2 x` as a first-order pair: how stiff they are for an explicit method is known.
struct Relaxation {
    lambda: f64,
}

impl Dynamics for Relaxation {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = -self.lambda * (x[0] - t.cos()) - t.sin();
        Ok(())
    }
}

/// Hairer's stiffness test (`Stats::stiff_at`) on problems whose stiffness is known:
/// - `lambda = 1e4` over 2 s at rtol 1e-6: the steps reach the stability limit within the first
///   0.1 s, so both methods mark the run there, and the largest step is near `bound / lambda`
///   (0.9 to 1.6 times: the controller overshoots the limit until the error grows; the estimate
///   itself is exact for a linear problem);
/// - `lambda = 1` and the undamped oscillator at w = 2 (the step set by accuracy, `h |lambda|`
///   well below the limit): not marked;
/// - the implicit methods never mark a run.
#[test]
fn the_explicit_methods_say_where_a_problem_is_stiff_for_them() {
    let grid = output_grid(2.0, 0.1);
    let run = |lambda: f64, method| {
        integrate(
            &mut Relaxation { lambda },
            &[1.0],
            &grid,
            &Settings::new(method, 1e-6, 1e-8, 0.0),
            &mut |_, _| Ok(()),
        )
        .unwrap()
    };
    for (method, bound) in [(IntegratorKind::Dp45, 3.25), (IntegratorKind::Dop853, 6.1)] {
        let st = run(1e4, method);
        println!(
            "{method:?}, lambda 1e4: stiff at {:?}, steps in [{:.3e}, {:.3e}] s ({:.2} / lambda at most)",
            st.stiff_at,
            st.h_min,
            st.h_max,
            st.h_max * 1e4
        );
        let at = st.stiff_at.expect("stiff");
        assert!(at < 0.1, "{method:?}: found stiff only at {at}");
        // At the limit the controller hovers about h lambda = bound (a little above: the
        // stability region of both reaches a bit beyond the test's bound on the real axis).
        assert!(st.h_max * 1e4 > 0.9 * bound && st.h_max * 1e4 < 1.6 * bound);
        assert_eq!(run(1.0, method).stiff_at, None, "{method:?}, lambda 1");
        let mut osc = Oscillator::new();
        let st = integrate(
            &mut osc,
            &[0.0, 0.0],
            &output_grid(3.0, 0.1),
            &Settings::new(method, 1e-8, 1e-10, 0.0),
            &mut |_, _| Ok(()),
        )
        .unwrap();
        assert_eq!(st.stiff_at, None, "{method:?}, the oscillator");
    }
    for method in [
        IntegratorKind::TrBdf2,
        IntegratorKind::Esdirk4,
        IntegratorKind::Rk4,
    ] {
        let mut s = Settings::new(method, 1e-6, 1e-8, 1e-5);
        s.max_steps = 1_000_000;
        let st = integrate(
            &mut Relaxation { lambda: 1e4 },
            &[1.0],
            &grid,
            &s,
            &mut |_, _| Ok(()),
        )
        .unwrap();
        assert_eq!(st.stiff_at, None, "{method:?}");
    }
}
