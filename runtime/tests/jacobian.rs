//! The exact Jacobians of the generic path: the nonlinear solution's and the perturbed
//! solution's (both first-order forms) by dual numbers, against
//! Richardson-extrapolated central differences of the right-hand side at random states of every
//! shipped model and of the test models with control laws, saturation, prescribed spin and
//! stiffening; a closed form on a clamped beam; and the implicit integrators on the stiff beam
//! with the exact Jacobian against finite differences.

use flexmb_runtime::dynamics::{
    richardson_jacobian, Dynamics, JacobianKind, WithoutJacobian as NoJacobian,
};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::{FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

fn model(rel: &str) -> Model {
    let path = format!("{}/../{rel}", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"))
}

/// Every shipped model and the test models with control laws (LQR, force limits).
const MODELS: &[&str] = &[
    "models/three_beam.toml",
    "models/hub_arm_3d.toml",
    "models/stiff_beam.toml",
    "models/stiff_appendage.toml",
    "models/high_gain.toml",
    "models/spin_up.toml",
    "models/control/three_beam_lqr.toml",
    "runtime/tests/models/cantilever_lqr.toml",
];

/// A small pseudo-random number in [-1, 1) (xorshift; deterministic).
fn rng(seed: &mut u64) -> f64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A random nonlinear state near `x0`: angles and rates of order 1 (0.3 rad/s), elastic
/// coordinates of a few mm (well inside the deflection limit), positions and velocities of
/// order 1; slow enough for the spin-stiffness check of a prescribed spin.
fn random_state(nl: &Nonlinear, x0: &[f64], seed: u64) -> Vec<f64> {
    let lay = &nl.layout;
    let np = lay.n_pos();
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut x = x0.to_vec();
    for (i, xi) in x.iter_mut().enumerate() {
        let j = i % np;
        let elastic = j >= 3 + 3 * lay.n_bodies;
        let amp = if elastic {
            if i < np {
                3e-3
            } else {
                3e-2
            }
        } else if i < np {
            0.8
        } else {
            0.3
        };
        *xi += amp * rng(&mut s);
    }
    x
}

/// Largest difference relative to the largest entry of `b`, and that entry.
fn rel_diff(a: &[f64], b: &[f64]) -> (f64, f64) {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let e = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
    (e / scale, scale)
}

/// Checks `kind`'s exact Jacobian on every model, control on and off, at three random states,
/// against Richardson differences of base step `h0` (the perturbed solution in the first-order
/// form `form`, the model's when `None`).
fn check_against_fd(kind: SolutionKind, form: Option<FirstOrderForm>, tol: f64, h0: f64) {
    for rel in MODELS {
        let m = model(rel);
        let nl = Nonlinear::new(&m);
        for control in [true, false] {
            let opts = Options {
                control: Some(control),
                first_order: form,
                ..Options::default()
            };
            let mut sol = Solution::try_new(&m, kind, &opts).unwrap_or_else(|e| panic!("{e}"));
            let n = sol.dynamics.dim();
            let mut worst = 0.0f64;
            for seed in 1..4u64 {
                let t = 0.37 * seed as f64;
                let x = match kind {
                    SolutionKind::Nonlinear => random_state(&nl, sol.x0.as_slice(), seed),
                    _ => {
                        // Zero-order part and first-order part both perturbed a little.
                        let mut s = seed | 1;
                        sol.x0
                            .iter()
                            .map(|v| v + 0.05 * rng(&mut s))
                            .collect::<Vec<_>>()
                    }
                };
                sol.dynamics.begin_segment(t, t + 0.01);
                let mut jac = vec![0.0; n * n];
                assert!(
                    sol.dynamics.jacobian(t, &x, &mut jac).unwrap(),
                    "{rel}: no exact Jacobian"
                );
                let fd = richardson_jacobian(sol.dynamics.as_mut(), t, &x, h0).unwrap();
                let (e, _) = rel_diff(&jac, &fd);
                if e > tol {
                    let k = (0..n * n)
                        .max_by(|&a, &b| (jac[a] - fd[a]).abs().total_cmp(&(jac[b] - fd[b]).abs()))
                        .unwrap();
                    println!(
                        "worst entry ({}, {}) = {:.6e} exact, {:.6e} FD; {} / {}",
                        k / n,
                        k % n,
                        jac[k],
                        fd[k],
                        sol.dynamics.state_name(k / n),
                        sol.dynamics.state_name(k % n)
                    );
                }
                worst = worst.max(e);
                assert!(
                    e < tol,
                    "{rel} control {control} seed {seed}: the exact Jacobian differs from \
                     Richardson differences by {e:.2e} of the largest entry"
                );
            }
            println!(
                "{rel} ({kind:?}{}, control {control}, dim {n}, {}): exact vs Richardson FD \
                 {worst:.2e} of the largest entry",
                form.map_or(String::new(), |f| format!(" {f:?}")),
                sol.dynamics.jacobian_kind()
            );
        }
    }
}

#[test]
fn the_nonlinear_exact_jacobian_matches_richardson_differences_on_every_model() {
    check_against_fd(SolutionKind::Nonlinear, None, 1e-7, 1e-4);
}

#[test]
fn the_zero_order_jacobian_matches_richardson_differences_on_every_model() {
    check_against_fd(SolutionKind::Zero, None, 1e-8, 1e-3);
}

#[test]
fn the_perturbed_jacobian_matches_richardson_differences_on_every_model() {
    // NOTE: a larger base step than for the nonlinear solution: the perturbed rhs of the
    // paper's form carries rounding near 2e-10 of its size (its mass matrix's conditioning),
    // which steps of 1e-4 amplify to 4e-7 of the three-beam Jacobian's largest entry; the
    // remaining 4e-8 there is the differences' own error, not the (exact) Jacobian's.
    check_against_fd(
        SolutionKind::Perturbed,
        Some(FirstOrderForm::Paper),
        1e-7,
        1e-3,
    );
    // The free-joint form's rhs is clean: the nonlinear solution's step. (At 1e-3 the
    // differences of three_beam_lqr cross its 1 N force limit's kink at one state: 2.1e-6,
    // against 1.9e-10 without the limit and 3.8e-9 at 1e-4.)
    check_against_fd(
        SolutionKind::Perturbed,
        Some(FirstOrderForm::FreeJoint),
        2e-8,
        1e-4,
    );
}

#[test]
fn a_saturated_feedback_has_the_derivative_of_its_active_branch() {
    // The three-beam scene with a force limit that some actuators pass and some do not at
    // the random states: the exact Jacobian still matches the differences (away from the
    // kink, which the random states miss), and a limit passed by every actuator removes the
    // feedback from the Jacobian altogether.
    let mut m = model("models/high_gain.toml");
    let nl0 = Nonlinear::new(&m);
    let x = random_state(&nl0, Nonlinear::new(&m).initial_state(&m).as_slice(), 7);
    let y = nl0.velocity_sensors(&x);
    let g = m.control.gain;
    let forces: Vec<f64> = y.iter().map(|v| (g * v).abs()).collect();
    println!("high_gain: unsaturated forces at the state {forces:?} N");
    let mut jacs = Vec::new();
    for limit in [None, Some(0.5 * forces.iter().cloned().fold(0.0, f64::max))] {
        m.force_limit = limit;
        let mut sol = Solution::try_new(&m, SolutionKind::Nonlinear, &Options::default()).unwrap();
        let n = sol.dynamics.dim();
        let mut jac = vec![0.0; n * n];
        assert!(sol.dynamics.jacobian(0.3, &x, &mut jac).unwrap());
        let fd = richardson_jacobian(sol.dynamics.as_mut(), 0.3, &x, 1e-4).unwrap();
        let (e, _) = rel_diff(&jac, &fd);
        println!("high_gain, force limit {limit:?}: exact vs Richardson FD {e:.2e}");
        assert!(e < 1e-7, "{e:.2e}");
        jacs.push(jac);
    }
    // The feedback's share (the saturated force has none) is visible in the Jacobian: the check
    // above would see a missing or wrong law derivative.
    let (share, _) = rel_diff(&jacs[0], &jacs[1]);
    println!("high_gain: the feedback's share of the Jacobian, {share:.2e} of its largest entry");
    assert!(share > 1e-3, "{share:.2e}");
}

#[test]
fn a_clamped_beam_has_the_closed_form_jacobian() {
    // One clamped beam, no rotation, no load: x_dot = [p; -M^-1 K q] exactly linear, so the
    // Jacobian is [[0, I], [-M^-1 K, 0]] on the elastic coordinates, at any state with zero
    // rates (the rigid coordinates are held).
    let m = model("models/stiff_beam.toml");
    let mut nl = Nonlinear::new(&m);
    let lay = nl.layout.clone();
    let (np, n) = (lay.n_pos(), lay.dim());
    let nq = lay.n_q[0];
    let q0 = lay.q(0);
    let mut x = nl.initial_state(&m).as_slice().to_vec();
    x.iter_mut().for_each(|v| *v = 0.0);
    for k in 0..nq {
        x[q0 + k] = 1e-3 * (k as f64 + 1.0).recip();
    }
    nl.torquers.clear();
    let mut jac = vec![0.0; n * n];
    assert!(nl.jacobian(0.0, &x, &mut jac).unwrap());
    let ig = &nl.subs[0].ig;
    let mk = ig.m_q.clone().cholesky().unwrap().solve(&ig.k_q);
    let mut e = 0.0f64;
    let scale = mk.amax();
    for i in 0..nq {
        for j in 0..nq {
            let dqdp = if i == j { 1.0 } else { 0.0 };
            e = e.max((jac[(q0 + i) * n + np + lay.v_p(0) + j] - dqdp).abs());
            e = e.max((jac[(q0 + i) * n + q0 + j]).abs());
            e = e.max((jac[(np + lay.v_p(0) + i) * n + q0 + j] + mk[(i, j)]).abs() / scale);
            e = e.max((jac[(np + lay.v_p(0) + i) * n + np + lay.v_p(0) + j]).abs() / scale);
        }
    }
    println!(
        "stiff_beam clamped, {nq} functions: exact Jacobian vs [[0, I], [-M^-1 K, 0]]: {e:.2e} \
         (of max |M^-1 K| = {scale:.3e})"
    );
    assert!(e < 1e-12, "{e:.2e}");
}

#[test]
fn the_implicit_methods_on_the_stiff_beam_with_the_exact_jacobian_and_with_differences() {
    let m = model("models/stiff_beam.toml");
    let sim = &m.simulation;
    let grid = output_grid(sim.t_end, sim.output_step);
    for kind in [SolutionKind::Nonlinear, SolutionKind::Perturbed] {
        let sol = Solution::new(&m, kind, &Options::default());
        let x0 = sol.x0.clone();
        let run = |d: &mut dyn Dynamics, method| -> (Vec<f64>, Stats, f64) {
            let settings = Settings::new(method, sim.rtol, sim.atol, sim.dt);
            let mut end = Vec::new();
            let start = std::time::Instant::now();
            let st = integrate(d, x0.as_slice(), &grid, &settings, &mut |_, x| {
                end = x.to_vec();
                Ok(())
            })
            .unwrap_or_else(|e| panic!("{e}"));
            (end, st, start.elapsed().as_secs_f64())
        };
        println!(
            "stiff_beam {kind:?}, rtol {} atol {}: {:8} {:>28} {:>6} {:>7} {:>5} {:>5} {:>7}",
            sim.rtol, sim.atol, "method", "Jacobian", "steps", "rhs", "jac", "LU", "wall s"
        );
        for method in [IntegratorKind::TrBdf2, IntegratorKind::Esdirk4] {
            let mut exact = Solution::new(&m, kind, &Options::default()).dynamics;
            let (xe, se, we) = run(exact.as_mut(), method);
            let mut fd = NoJacobian(Solution::new(&m, kind, &Options::default()).dynamics);
            let (xf, sf, wf) = run(&mut fd, method);
            for (st, w) in [(&se, we), (&sf, wf)] {
                println!(
                    "  {:8} {:>28} {:>6} {:>7} {:>5} {:>5} {:>7.3}",
                    method.name(),
                    st.jacobian
                        .map_or("-".to_string(), |k: JacobianKind| k.to_string()),
                    st.steps,
                    st.rhs_evals,
                    st.jacobian_evals,
                    st.lu_factorizations,
                    w
                );
            }
            // Both solutions' Jacobians are exact in every column (dual numbers).
            assert_eq!(se.jacobian, Some(JacobianKind::DualNumbers));
            assert_eq!(sf.jacobian, Some(JacobianKind::FiniteDifferences));
            let scale = xf.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let diff = xe
                .iter()
                .zip(&xf)
                .fold(0.0f64, |a, (u, v)| a.max((u - v).abs()));
            println!("  end states differ by {diff:.2e} (largest |x| {scale:.2e})");
            assert!(diff < 100.0 * sim.rtol * scale, "{diff:.2e}");
            // An exact Jacobian costs no rhs, differences `n + 1`: with no more Jacobians
            // than the differenced run, fewer rhs. NOTE: the runs' Newton iterations differ
            // (the Jacobians differ near the differences' error), so their step sequences do
            // too; the perturbed TR-BDF2 run refreshes its exact Jacobian once more (Newton
            // contracted slowly after one step: 2 Jacobians, 6 048 rhs, against 1 and 6 014).
            if se.jacobian_evals <= sf.jacobian_evals {
                assert!(
                    se.rhs_evals < sf.rhs_evals,
                    "{}: {} rhs with the exact Jacobian, {} with differences",
                    method.name(),
                    se.rhs_evals,
                    sf.rhs_evals
                );
            }
        }
    }
}

#[test]
fn the_lqr_law_is_in_the_jacobian() {
    // The LQR's share of the Jacobian (control on minus off) is there, in both solutions: the
    // Richardson check on cantilever_lqr.toml would see it missing.
    let m = model("runtime/tests/models/cantilever_lqr.toml");
    for kind in [SolutionKind::Nonlinear, SolutionKind::Perturbed] {
        let jac = |control: bool| {
            let opts = Options {
                control: Some(control),
                ..Options::default()
            };
            let mut sol = Solution::try_new(&m, kind, &opts).unwrap();
            let n = sol.dynamics.dim();
            let mut s = 11u64;
            let x: Vec<f64> = sol.x0.iter().map(|v| v + 1e-3 * rng(&mut s)).collect();
            sol.dynamics.begin_segment(0.5, 0.51);
            let mut j = vec![0.0; n * n];
            assert!(sol.dynamics.jacobian(0.5, &x, &mut j).unwrap());
            j
        };
        let (share, _) = rel_diff(&jac(true), &jac(false));
        println!("cantilever_lqr {kind:?}: the LQR's share of the Jacobian {share:.2e}");
        assert!(share > 1e-6, "{share:.2e}");
    }
}
