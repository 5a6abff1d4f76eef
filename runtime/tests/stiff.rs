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

#[test]
fn trbdf2_converges_at_order_2_across_a_switch() {
    // Constant step (a loose tolerance never rejects, the step is capped): order 2 at the step
    // ends.
    let mut errs = Vec::new();
    for h in [0.1, 0.05, 0.025] {
        let mut sys = Oscillator::new();
        let exact = Oscillator::new();
        let mut s = Settings::new(IntegratorKind::TrBdf2, 1.0, 1.0, 0.0);
        s.h_max = h;
        let mut e: f64 = 0.0;
        integrate(&mut sys, &[0.0, 0.0], &[0.0, 1.3, 3.0], &s, &mut |t, x| {
            let ex = exact.exact(t);
            e = e.max((x[0] - ex[0]).abs().max((x[1] - ex[1]).abs()));
            Ok(())
        })
        .unwrap();
        errs.push(e);
    }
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
        let mut errs = Vec::new();
        let mut stats = Vec::new();
        for h in [0.1, 0.05, 0.025] {
            let mut s = Settings::new(IntegratorKind::TrBdf2, 1.0, 1.0, 0.0);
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
            errs.push(e);
            stats.push((st.steps, st.rhs_evals, st.jacobian_evals));
        }
        let p = (errs[1] / errs[2]).log2();
        println!(
            "trbdf2 constant step, logistic + stiff relaxation (exact Jacobian: {jac}): errors \
             {}, order {p:.3}; (steps, rhs, Jacobians) {stats:?}",
            sci(&errs)
        );
        assert!((p - 2.0).abs() < 0.3, "{p}");
    }
}

#[test]
fn trbdf2_meets_its_tolerance_adaptively() {
    let grid = output_grid(3.0, 0.1);
    let mut prev = None;
    for rtol in [1e-5, 1e-7, 1e-9] {
        let mut sys = Oscillator::new();
        let exact = Oscillator::new();
        let mut e: f64 = 0.0;
        let st = integrate(
            &mut sys,
            &[0.0, 0.0],
            &grid,
            &Settings::new(IntegratorKind::TrBdf2, rtol, rtol * 1e-2, 0.0),
            &mut |t, x| {
                let ex = exact.exact(t);
                e = e.max((x[0] - ex[0]).abs().max((x[1] - ex[1]).abs()));
                Ok(())
            },
        )
        .unwrap();
        println!(
            "trbdf2 rtol {rtol:.0e}: max error {e:.3e} (dense output included), {} steps, {} \
             rejected, {} rhs, {} Jacobians",
            st.steps, st.rejected, st.rhs_evals, st.jacobian_evals
        );
        // Error per step control of an order-2 method: global error ~ rtol^(2/3).
        assert!(e < 2.0 * rtol.powf(2.0 / 3.0), "{e}");
        if let Some((n0, _)) = prev {
            // Order 2 (error estimate of order 3): steps grow like rtol^(-1/3).
            let growth = st.steps as f64 / n0 as f64;
            assert!(growth > 2.5 && growth < 8.0, "{growth}");
        }
        prev = Some((st.steps, e));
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
    let (ee, se) = run_stiff_linear(IntegratorKind::Dp45, rtol);
    println!(
        "x' = -1e6 (x - cos t) - sin t on [0, 10], rtol = atol = {rtol:.0e}:\n  trbdf2: {} steps, \
         {} rejected, {} rhs, {} Jacobians, max error {ei:.3e}\n  dp45:   {} steps, {} \
         rejected, {} rhs, max error {ee:.3e}",
        si.steps, si.rejected, si.rhs_evals, si.jacobian_evals, se.steps, se.rejected, se.rhs_evals
    );
    assert!(ei < 1e-5 && ee < 1e-5, "{ei} {ee}");
    assert!(si.steps * 100 < se.steps, "{} vs {}", si.steps, se.steps);
    assert!(si.jacobian_evals < si.steps / 5, "the Jacobian is reused");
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
fn the_stiff_beam_takes_far_fewer_steps_with_trbdf2_and_both_agree() {
    use flexmb_runtime::model::Family;
    use flexmb_runtime::shape::eigenvalue;
    let ratio = (eigenvalue(Family::ClampedFree, 20) / eigenvalue(Family::ClampedFree, 1)).powi(2);
    println!("stiff_beam: 20 clamped-free functions, omega_20 / omega_1 = {ratio:.1}");
    assert!(ratio > 1000.0);
    let (xi, si, wi, qi, q0) = run_stiff_beam(IntegratorKind::TrBdf2);
    let (xe, se, we, _, _) = run_stiff_beam(IntegratorKind::Dp45);
    let max_diff =
        |r: std::ops::Range<usize>| r.map(|i| (xi[i] - xe[i]).abs()).fold(0.0_f64, f64::max);
    // Elastic coordinates, then their rates (the velocity block starts at n / 2).
    let diff = max_diff(q0..q0 + 20);
    let h = xi.len() / 2;
    let diff_p = max_diff(h + q0..h + q0 + 20);
    let p_end = (h + q0..h + q0 + 20)
        .map(|i| xe[i].abs())
        .fold(0.0_f64, f64::max);
    println!(
        "  trbdf2: {} steps, {} rejected, {} rhs, {} Jacobians, {wi:.3} s\n  dp45:   {} steps, \
         {} rejected, {} rhs, {we:.3} s",
        si.steps, si.rejected, si.rhs_evals, si.jacobian_evals, se.steps, se.rejected, se.rhs_evals
    );
    println!(
        "  end q_1..q_3: trbdf2 {:.6e} {:.6e} {:.6e}, dp45 {:.6e} {:.6e} {:.6e}",
        xi[q0],
        xi[q0 + 1],
        xi[q0 + 2],
        xe[q0],
        xe[q0 + 1],
        xe[q0 + 2]
    );
    println!(
        "  largest end difference: q {diff:.3e} m (largest |q| over the run {qi:.3e} m), p \
         {diff_p:.3e} m/s (largest |p| at the end {p_end:.3e} m/s)"
    );
    assert!(si.steps * 5 < se.steps, "{} vs {}", si.steps, se.steps);
    assert!(diff < 1e-3 * qi, "{diff}");
}
