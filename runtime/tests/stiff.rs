//! The implicit integrator (TR-BDF2) on problems with known solutions and on stiff scenes:
//! convergence at its order, far fewer steps than the explicit methods where the problem is
//! stiff, agreement where both finish.

use flexmb_runtime::dynamics::{Dynamics, DynamicsError};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

mod common;
use common::Oscillator;

/// A nonlinear problem with a known solution: the logistic `x' = x (1 - x)` (exact
/// `x = 1 / (1 + 3 e^-t)` from 1/4) coupled to a stiff relaxation `y' = -1e3 (y - x^2)`; only `x`
/// is checked (it does not depend on `y`, but the Newton iterations solve for both).
struct Logistic {
    jac: bool,
}

impl Dynamics for Logistic {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = x[0] * (1.0 - x[0]);
        dx[1] = -1e3 * (x[1] - x[0] * x[0]);
        Ok(())
    }
    fn jacobian(&mut self, _t: f64, x: &[f64], j: &mut [f64]) -> Result<bool, DynamicsError> {
        if !self.jac {
            return Ok(false);
        }
        j.copy_from_slice(&[1.0 - 2.0 * x[0], 0.0, 2e3 * x[0], -1e3]);
        Ok(true)
    }
}

fn sci(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|e| format!("{e:.3e}")).collect();
    s.join(", ")
}

fn logistic_exact(t: f64) -> f64 {
    1.0 / (1.0 + 3.0 * (-t).exp())
}

/// Constant-step runs (a loose tolerance never rejects, the step is capped) on the oscillator,
/// across its switch: the largest error at the step ends for each step.
fn oscillator_constant_step(method: IntegratorKind, hs: &[f64]) -> Vec<f64> {
    let mut errs = Vec::new();
    for &h in hs {
        let mut sys = Oscillator::new();
        let exact = Oscillator::new();
        let mut s = Settings::new(method, 1.0, 1.0, 0.0);
        s.h_max = h;
        let mut e: f64 = 0.0;
        let st = integrate(&mut sys, &[0.0, 0.0], &[0.0, 1.3, 3.0], &s, &mut |t, x| {
            let ex = exact.exact(t);
            e = e.max((x[0] - ex[0]).abs().max((x[1] - ex[1]).abs()));
            Ok(())
        })
        .unwrap();
        assert_eq!(st.rejected, 0);
        errs.push(e);
    }
    errs
}

/// (steps, rhs, Jacobians, LU factorizations).
type Counts = (usize, usize, usize, usize);

/// Constant-step runs on the logistic with its stiff relaxation: the largest error of `x` on the
/// output grid (at step ends) and (steps, rhs, Jacobians, LU factorizations) for each step.
fn logistic_constant_step(
    method: IntegratorKind,
    jac: bool,
    tol: f64,
    hs: &[f64],
) -> (Vec<f64>, Vec<Counts>) {
    let mut errs = Vec::new();
    let mut stats = Vec::new();
    for &h in hs {
        let mut s = Settings::new(method, tol, tol, 0.0);
        s.h_max = h;
        let mut e: f64 = 0.0;
        let st = integrate(
            &mut Logistic { jac },
            &[0.25, 0.0625],
            &output_grid(4.0, 0.5),
            &s,
            &mut |t, x| {
                e = e.max((x[0] - logistic_exact(t)).abs());
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(
            st.rejected,
            0,
            "{} at h = {h}: a constant step",
            method.name()
        );
        errs.push(e);
        stats.push((
            st.steps,
            st.rhs_evals,
            st.jacobian_evals,
            st.lu_factorizations,
        ));
    }
    (errs, stats)
}

#[test]
fn trbdf2_converges_at_order_2_across_a_switch() {
    let errs = oscillator_constant_step(IntegratorKind::TrBdf2, &[0.1, 0.05, 0.025]);
    let p1 = (errs[0] / errs[1]).log2();
    let p2 = (errs[1] / errs[2]).log2();
    println!(
        "trbdf2 constant step, oscillator: errors {}, orders {p1:.3}, {p2:.3}",
        sci(&errs)
    );
    assert!((p2 - 2.0).abs() < 0.15, "{p2}");
}

#[test]
fn trbdf2_converges_at_order_2_on_a_nonlinear_stiff_problem() {
    for jac in [true, false] {
        let (errs, stats) =
            logistic_constant_step(IntegratorKind::TrBdf2, jac, 1.0, &[0.1, 0.05, 0.025]);
        let p = (errs[1] / errs[2]).log2();
        println!(
            "trbdf2 constant step, logistic + stiff relaxation (exact Jacobian: {jac}): errors \
             {}, order {p:.3}; (steps, rhs, Jacobians, LUs) {stats:?}",
            sci(&errs)
        );
        assert!((p - 2.0).abs() < 0.3, "{p}");
    }
}

#[test]
fn esdirk4_converges_at_order_4_across_a_switch() {
    let errs = oscillator_constant_step(IntegratorKind::Esdirk4, &[0.2, 0.1, 0.05, 0.025]);
    let p: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!(
        "esdirk4 constant step, oscillator: errors {}, orders {}",
        sci(&errs),
        sci(&p)
    );
    assert!((p[2] - 4.0).abs() < 0.3, "{p:?}");
}

#[test]
fn esdirk4_converges_at_order_4_on_a_nonlinear_stiff_problem() {
    // The relaxation y' = -1e3 (y - x^2) is stiff at every step. Measured adaptively, error
    // against steps: the Newton iterations stop at a fraction of the tolerance (RADAU5's rule),
    // so at a constant step and a loose tolerance their error, not the method's, would show.
    for jac in [true, false] {
        let mut pts = Vec::new();
        for rtol in [1e-6, 1e-8, 1e-10] {
            let mut e: f64 = 0.0;
            let st = integrate(
                &mut Logistic { jac },
                &[0.25, 0.0625],
                &output_grid(4.0, 0.5),
                &Settings::new(IntegratorKind::Esdirk4, rtol, rtol, 0.0),
                &mut |t, x| {
                    e = e.max((x[0] - logistic_exact(t)).abs());
                    Ok(())
                },
            )
            .unwrap();
            pts.push((
                rtol,
                e,
                st.steps,
                st.rhs_evals,
                st.jacobian_evals,
                st.lu_factorizations,
            ));
        }
        let order = |i: usize| {
            (pts[i].1 / pts[i + 1].1).ln() / (pts[i + 1].2 as f64 / pts[i].2 as f64).ln()
        };
        let (p1, p2) = (order(0), order(1));
        println!(
            "esdirk4 adaptive, logistic + stiff relaxation (exact Jacobian: {jac}): (rtol, error, \
             steps, rhs, Jacobians, LUs) {pts:?}; order (error against steps) {p1:.2}, {p2:.2}"
        );
        // (The stiff component's error also sets steps here, so the order read off x alone is
        // near, not at, 4; TR-BDF2 measures 2 the same way.)
        assert!(p1 > 3.0 && p2 > 3.0 && p1.max(p2) < 5.5, "{p1} {p2}");
        assert!(pts[2].1 < 1e-8, "{pts:?}");
        if jac {
            // The system's Jacobian is used: no finite-difference right-hand sides (5 implicit
            // stages per step at a few iterations each, plus the rejected steps).
            let (_, _, steps, rhs, _, _) = pts[2];
            assert!(rhs < 5 * 4 * steps, "{rhs} rhs for {steps} steps");
        }
    }
}

/// An adaptive run on the oscillator: the largest error on the output grid (dense output
/// included) and the statistics.
fn oscillator_adaptive(method: IntegratorKind, rtol: f64) -> (f64, Stats) {
    let mut sys = Oscillator::new();
    let exact = Oscillator::new();
    let mut e: f64 = 0.0;
    let st = integrate(
        &mut sys,
        &[0.0, 0.0],
        &output_grid(3.0, 0.1),
        &Settings::new(method, rtol, rtol * 1e-2, 0.0),
        &mut |t, x| {
            let ex = exact.exact(t);
            e = e.max((x[0] - ex[0]).abs().max((x[1] - ex[1]).abs()));
            Ok(())
        },
    )
    .unwrap();
    println!(
        "{} rtol {rtol:.0e}: max error {e:.3e} (dense output included), {} steps, {} rejected, \
         {} rhs, {} Jacobians, {} LUs",
        method.name(),
        st.steps,
        st.rejected,
        st.rhs_evals,
        st.jacobian_evals,
        st.lu_factorizations
    );
    (e, st)
}

#[test]
fn trbdf2_meets_its_tolerance_adaptively() {
    let mut prev: Option<usize> = None;
    for rtol in [1e-5, 1e-7, 1e-9] {
        let (e, st) = oscillator_adaptive(IntegratorKind::TrBdf2, rtol);
        // Error per step control of an order-2 method: global error ~ rtol^(2/3).
        assert!(e < 2.0 * rtol.powf(2.0 / 3.0), "{e}");
        if let Some(n0) = prev {
            // Order 2 (error estimate of order 3): steps grow like rtol^(-1/3).
            let growth = st.steps as f64 / n0 as f64;
            assert!(growth > 2.5 && growth < 8.0, "{growth}");
        }
        prev = Some(st.steps);
    }
}

#[test]
fn esdirk4_meets_its_tolerance_adaptively_in_fewer_steps_than_trbdf2() {
    let mut prev: Option<usize> = None;
    for rtol in [1e-5, 1e-7, 1e-9] {
        let (e, st) = oscillator_adaptive(IntegratorKind::Esdirk4, rtol);
        let (_, st2) = oscillator_adaptive(IntegratorKind::TrBdf2, rtol);
        // Error per step control with a 3rd-order estimate of a 4th-order method: the global
        // error follows rtol (here within a factor of 20 of it).
        assert!(e < 20.0 * rtol, "{e}");
        if let Some(n0) = prev {
            // Steps grow like rtol^(-1/4) = 3.2 per factor 100 of the tolerance.
            let growth = st.steps as f64 / n0 as f64;
            assert!(growth > 2.0 && growth < 5.0, "{growth}");
        }
        if rtol <= 1e-7 {
            assert!(st.steps * 5 < st2.steps, "{} vs {}", st.steps, st2.steps);
        }
        prev = Some(st.steps);
    }
}

/// `x' = -lambda (x - cos t) - sin t`, exact `cos t` from `x(0) = 1`.
struct StiffLinear {
    lambda: f64,
}

impl Dynamics for StiffLinear {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = -self.lambda * (x[0] - t.cos()) - t.sin();
        Ok(())
    }
}

fn run_stiff_linear(method: IntegratorKind, rtol: f64) -> (f64, Stats) {
    let mut e: f64 = 0.0;
    let st = integrate(
        &mut StiffLinear { lambda: 1e6 },
        &[1.0],
        &output_grid(10.0, 0.1),
        &Settings::new(method, rtol, rtol, 0.0),
        &mut |t, x| {
            e = e.max((x[0] - t.cos()).abs());
            Ok(())
        },
    )
    .unwrap();
    (e, st)
}

#[test]
fn a_stiff_linear_problem_takes_far_fewer_steps_implicitly() {
    let rtol = 1e-6;
    let (ei, si) = run_stiff_linear(IntegratorKind::TrBdf2, rtol);
    let (ek, sk) = run_stiff_linear(IntegratorKind::Esdirk4, rtol);
    let (ee, se) = run_stiff_linear(IntegratorKind::Dp45, rtol);
    println!(
        "x' = -1e6 (x - cos t) - sin t on [0, 10], rtol = atol = {rtol:.0e}:\n  trbdf2:  {} steps, \
         {} rejected, {} rhs, {} Jacobians, {} LUs, max error {ei:.3e}\n  esdirk4: {} steps, {} \
         rejected, {} rhs, {} Jacobians, {} LUs, max error {ek:.3e}\n  dp45:    {} steps, {} \
         rejected, {} rhs, max error {ee:.3e}",
        si.steps,
        si.rejected,
        si.rhs_evals,
        si.jacobian_evals,
        si.lu_factorizations,
        sk.steps,
        sk.rejected,
        sk.rhs_evals,
        sk.jacobian_evals,
        sk.lu_factorizations,
        se.steps,
        se.rejected,
        se.rhs_evals
    );
    assert!(ei < 1e-5 && ee < 1e-5 && ek < 1e-5, "{ei} {ee} {ek}");
    assert!(si.steps * 100 < se.steps, "{} vs {}", si.steps, se.steps);
    assert!(sk.steps * 100 < se.steps, "{} vs {}", sk.steps, se.steps);
    assert!(si.jacobian_evals < si.steps / 5, "the Jacobian is reused");
    assert!(sk.jacobian_evals < sk.steps / 5, "the Jacobian is reused");
}

#[test]
fn esdirk4_is_l_stable_on_the_stiff_linear_problem() {
    // From x(0) = 2 the exact solution is cos t + exp(-1e6 t): a transient that dies in a
    // microsecond. With output only at t = 10 the steps reach h lambda ~ 1e6; an L-stable method
    // damps the transient in its first step (R(-inf) = 0), an A-stable one such as the
    // trapezoidal rule would carry it at amplitude ~1 (|R(-inf)| = 1).
    for method in [IntegratorKind::Esdirk4, IntegratorKind::TrBdf2] {
        let mut end = 0.0;
        let st = integrate(
            &mut StiffLinear { lambda: 1e6 },
            &[2.0],
            &[0.0, 10.0],
            &Settings::new(method, 1e-8, 1e-8, 0.0),
            &mut |_, x| {
                end = x[0];
                Ok(())
            },
        )
        .unwrap();
        let e = (end - 10f64.cos()).abs();
        println!(
            "x' = -1e6 (x - cos t) - sin t from x(0) = 2, output at t = 10 only, rtol 1e-8: {} {} \
             steps ({} rejected, {} rhs, largest step {:.3} s), error at t = 10 {e:.3e}",
            method.name(),
            st.steps,
            st.rejected,
            st.rhs_evals,
            st.h_max
        );
        assert!(e < 1e-7, "{e}");
        assert!(st.h_max * 1e6 > 1e4, "steps far beyond the explicit limit");
    }
    // With the output grid of every 0.1 s the dense output sets the steps (both interpolants of
    // ESDIRK4 are third order, TR-BDF2's Hermite one too): the two need similar step counts.
    for rtol in [1e-8, 1e-10] {
        let (ei, si) = run_stiff_linear(IntegratorKind::TrBdf2, rtol);
        let (ek, sk) = run_stiff_linear(IntegratorKind::Esdirk4, rtol);
        println!(
            "x' = -1e6 (x - cos t) - sin t, outputs every 0.1 s, rtol = atol = {rtol:.0e}: trbdf2 \
             {} steps ({} rhs), max error {ei:.3e}; esdirk4 {} steps ({} rhs), max error {ek:.3e}",
            si.steps, si.rhs_evals, sk.steps, sk.rhs_evals
        );
        // (On this problem the stiff-case order of the step is its stage order + 1 = 3, so the
        // error per tolerance is looser than on a non-stiff one.)
        assert!(ek < 50.0 * rtol, "{ek}");
    }
}

/// The shipped stiff scene, nonlinear solution, with its own tolerances; returns the end state,
/// the statistics and the wall time.
fn run_stiff_beam(method: IntegratorKind) -> (Vec<f64>, Stats, f64, f64, usize) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/stiff_beam.toml");
    let m = Model::from_file(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
    let mut sol = Solution::new(&m, SolutionKind::Nonlinear, &Options::default());
    let sim = &m.simulation;
    let mut end = Vec::new();
    let mut q_peak: f64 = 0.0;
    let q0 = flexmb_runtime::nonlinear::Nonlinear::new(&m).layout.q(0);
    let start = std::time::Instant::now();
    let st = integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        &output_grid(sim.t_end, sim.output_step),
        &Settings::new(method, sim.rtol, sim.atol, sim.dt),
        &mut |_, x| {
            q_peak = q_peak.max(x[q0..q0 + 20].iter().fold(0.0, |a, v| a.max(v.abs())));
            end = x.to_vec();
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{method:?}: {e}"));
    (end, st, start.elapsed().as_secs_f64(), q_peak, q0)
}

#[test]
fn the_stiff_beam_takes_far_fewer_steps_implicitly_and_all_agree() {
    use flexmb_runtime::model::Family;
    use flexmb_runtime::shape::eigenvalue;
    let ratio = (eigenvalue(Family::ClampedFree, 20) / eigenvalue(Family::ClampedFree, 1)).powi(2);
    println!("stiff_beam: 20 clamped-free functions, omega_20 / omega_1 = {ratio:.1}");
    assert!(ratio > 1000.0);
    let (xe, se, we, _, q0) = run_stiff_beam(IntegratorKind::Dp45);
    let h = xe.len() / 2;
    let p_end = (h + q0..h + q0 + 20)
        .map(|i| xe[i].abs())
        .fold(0.0_f64, f64::max);
    println!(
        "  {:8} {:>7} {:>9} {:>8} {:>10} {:>5} {:>8}  end difference from dp45: q (m), p (m/s)",
        "method", "steps", "rejected", "rhs", "Jacobians", "LUs", "wall s"
    );
    println!(
        "  {:8} {:>7} {:>9} {:>8} {:>10} {:>5} {:>8.3}",
        "dp45", se.steps, se.rejected, se.rhs_evals, 0, 0, we
    );
    for method in [
        IntegratorKind::Dop853,
        IntegratorKind::TrBdf2,
        IntegratorKind::Esdirk4,
    ] {
        let (xi, si, wi, qi, _) = run_stiff_beam(method);
        let max_diff =
            |r: std::ops::Range<usize>| r.map(|i| (xi[i] - xe[i]).abs()).fold(0.0_f64, f64::max);
        // Elastic coordinates, then their rates (the velocity block starts at n / 2).
        let diff = max_diff(q0..q0 + 20);
        let diff_p = max_diff(h + q0..h + q0 + 20);
        println!(
            "  {:8} {:>7} {:>9} {:>8} {:>10} {:>5} {:>8.3}  {diff:.3e}, {diff_p:.3e} (largest |q| \
             over the run {qi:.3e} m, largest |p| at the end {p_end:.3e} m/s)",
            method.name(),
            si.steps,
            si.rejected,
            si.rhs_evals,
            si.jacobian_evals,
            si.lu_factorizations,
            wi
        );
        assert!(diff < 1e-3 * qi, "{}: {diff}", method.name());
        if method != IntegratorKind::Dop853 {
            // Implicit: steps set by the maneuver, not by the highest mode.
            assert!(si.steps * 5 < se.steps, "{} vs {}", si.steps, se.steps);
        }
    }
}

#[test]
fn esdirk4_converges_at_order_4_on_the_three_beam_maneuver() {
    // The zero-order three-beam maneuver (nonlinear, with the torque switches at 2 and 4 s),
    // against DOP853 at rtol 1e-13: error at t = 10 s against steps, adaptively (see the
    // logistic test for why not at a constant step).
    use flexmb_runtime::zero_order::ZeroOrder;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/three_beam.toml");
    let m = Model::from_file(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
    let x0 = ZeroOrder::initial_state(&m);
    let grid = output_grid(m.simulation.t_end, 1.0);
    let end = |method: IntegratorKind, rtol: f64| {
        let mut x_end = vec![0.0; x0.len()];
        let st = integrate(
            &mut ZeroOrder::new(&m),
            x0.as_slice(),
            &grid,
            &Settings::new(method, rtol, rtol * 1e-2, 0.0),
            &mut |_, x| {
                x_end.copy_from_slice(x);
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        (x_end, st)
    };
    let (reference, _) = end(IntegratorKind::Dop853, 1e-13);
    let mut pts = Vec::new();
    for rtol in [1e-5, 1e-7, 1e-9, 1e-11] {
        let (x, st) = end(IntegratorKind::Esdirk4, rtol);
        let e = x
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        pts.push((
            rtol,
            e,
            st.steps,
            st.rhs_evals,
            st.jacobian_evals,
            st.lu_factorizations,
        ));
    }
    // Order = -slope of log(error) against log(steps), least squares.
    let n = pts.len() as f64;
    let (xs, ys): (Vec<f64>, Vec<f64>) = pts.iter().map(|p| ((p.2 as f64).ln(), p.1.ln())).unzip();
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let order = -sxy / sxx;
    println!(
        "esdirk4 on the three-beam maneuver (zero order, 10 s): (rtol, error at t = 10, steps, \
         rhs, Jacobians, LUs) {pts:?}; order (error against steps, least squares) {order:.2}"
    );
    assert!((order - 4.0).abs() < 0.8, "{order}");
}
