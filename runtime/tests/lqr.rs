//! The LQR: the Riccati solution against the closed form of a single clamped beam
//! mode, the algebraic Riccati residual after the maneuver, the frozen-coefficient closed loop
//! of the three-beam example, the control-law trait's saturation and interpolation.

use flexmb_runtime::control::lqr;
use flexmb_runtime::control::{ActuatorLaw, Feedback, Lqr, Measured};
use flexmb_runtime::dynamics::{Dynamics, DynamicsError};
use flexmb_runtime::first_order::synthesis::FirstOrder;
use flexmb_runtime::model::{BodyKind, ControlLaw, FirstOrderForm, Model};
use std::path::Path;

/// A cantilever with its first clamped-free function only and a tip actuator.
fn one_mode_cantilever(q_e: f64, q_r: f64, r: f64) -> Model {
    let text = format!(
        r#"
[simulation]
t_end = 10.0
output_step = 0.01
[[body]]
name = "arm"
kind = "beam"
fixed = true
length = 10.0
diameter = 0.032
density = 2700.0
youngs_modulus = 70e9
xi = [0.0, 1.0]
shape_functions = ["CF1"]
[[actuator]]
name = "tip"
body = "arm"
at_xi = 1.0
direction = [0.0, 1.0, 0.0]
[control]
law = "lqr"
[control.lqr]
q_elastic = {q_e}
q_rate = {q_r}
r = {r}
"#
    );
    Model::from_str(&text, "one_mode.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn single_clamped_mode_riccati_solution_is_the_closed_form() {
    let (q_e, q_r, r) = (1.0, 1.0, 1e-3);
    let m = one_mode_cantilever(q_e, q_r, r);
    let BodyKind::Beam(b) = &m.bodies[0].kind else {
        unreachable!()
    };
    // Closed form from the beam data alone: unit mass integral int phi^2 dxi = 1, so the modal
    // mass is rho A L; stiffness EI lambda^4 / L^3; the clamped-free function is 2 at the tip.
    let lambda = 1.875_104_068_711_96_f64;
    let mass = b.density * b.area * b.length;
    let w2 = b.youngs_modulus * b.iz * lambda.powi(4) / b.length.powi(3) / mass;
    let gain = 2.0 / mass;
    let beta = gain * gain / r;
    let p2 = (-w2 + (w2 * w2 + beta * q_e).sqrt()) / beta;
    let p3 = ((2.0 * p2 + q_r) / beta).sqrt();
    let p1 = p3 * (w2 + beta * p2);
    let mut fo = FirstOrder::new(&m, FirstOrderForm::Paper);
    let d = lqr::design(&mut fo, &m).unwrap_or_else(|e| panic!("{e}"));
    let n = d.law.n_x;
    let (iq, ip) = (n / 2 - 1, n - 1);
    let p = &d.p[0];
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let e = [
        rel(p[(iq, iq)], p1),
        rel(p[(iq, ip)], p2),
        rel(p[(ip, ip)], p3),
    ];
    let k = d.gain(0);
    let ek = [
        rel(k[(0, iq)].abs(), gain * p2 / r),
        rel(k[(0, ip)].abs(), gain * p3 / r),
    ];
    println!(
        "one clamped mode: omega = {:.4} rad/s, P closed form [{p1:.6e} {p2:.6e} {p3:.6e}], \
         relative errors of P(0) {e:?}, of K(0) {ek:?}; ARE residual {:.2e}",
        w2.sqrt(),
        d.are_residual(0)
    );
    assert!(e.iter().chain(&ek).all(|&x| x < 1e-6), "{e:?} {ek:?}");
    assert!(d.are_residual(0) < 1e-6);
    // At the end of the horizon P(T) = Q.
    let last = d.p.len() - 1;
    assert!((d.p[last][(iq, iq)] - q_e).abs() < 1e-12);
}

#[test]
fn three_beam_frozen_closed_loop_is_stable_apart_from_the_rigid_modes() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut fo = FirstOrder::new(&m, FirstOrderForm::Paper);
    let d = lqr::design(&mut fo, &m).unwrap_or_else(|e| panic!("{e}"));
    // During the maneuver (printed only: frozen coefficients of a time-varying system need
    // not be stable there), then after it (checked).
    print!("{}", lqr::frozen_report(&d, &[1.0, 3.0], 0.1));
    let at = [5.0, 7.0];
    print!("{}", lqr::frozen_report(&d, &at, 0.1));
    for t in at {
        let k = d.index(t);
        let closed = d.closed_loop_eigenvalues(k);
        let open = d.open_loop_eigenvalues(k);
        // The rigid-body perturbations of the paper's form (U_11, beta_11, V_11, w_11: 12
        // states) are slow (|lambda| < 0.1 rad/s: the zero-order scene still turns after the
        // maneuver, its hinges being free) and have no weight in Q; internal actuator forces
        // cannot change the momenta. The feedback must leave them where the open loop has them
        // and put every elastic mode (|lambda| > 0.1 rad/s) in the left half plane.
        let slow = 0.1;
        let rigid_cl: Vec<_> = closed.iter().filter(|c| c.norm() < slow).collect();
        let elastic_worst = closed
            .iter()
            .filter(|c| c.norm() >= slow)
            .map(|c| c.re)
            .fold(f64::NEG_INFINITY, f64::max);
        let open_elastic_worst = open
            .iter()
            .filter(|c| c.norm() >= slow)
            .map(|c| c.re)
            .fold(f64::NEG_INFINITY, f64::max);
        let unc = d.uncontrollable_at_zero(k);
        let right = |v: &[nalgebra::Complex<f64>]| -> Vec<String> {
            v.iter()
                .filter(|c| c.re > -1e-6)
                .map(|c| format!("{:.4}{:+.4}i", c.re, c.im))
                .collect()
        };
        println!(
            "t = {t}: {} slow rigid-body eigenvalues (|lambda| < {slow}); elastic modes: largest \
             real part {elastic_worst:.4e} closed loop, {open_elastic_worst:.4e} open loop; \
             rank deficiency of [A B] {unc}; Re >= 0 open loop {:?}, closed loop {:?}",
            rigid_cl.len(),
            right(&open),
            right(&closed)
        );
        assert!(
            elastic_worst < 0.0,
            "t = {t}: elastic closed-loop eigenvalue {elastic_worst}"
        );
        assert!(rigid_cl.len() <= 12, "{} slow modes", rigid_cl.len());
        for c in &rigid_cl {
            let near = open
                .iter()
                .map(|o| (*o - **c).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                near < 1e-2,
                "slow closed-loop mode {c} is not an open-loop one ({near})"
            );
        }
    }
}

#[test]
fn laws_saturate_and_interpolate() {
    let fb = Feedback {
        law: ControlLaw::DirectVelocityFeedback,
        enabled: true,
        gains: vec![2.0, 2.0],
        limit: Some(1.0),
    };
    let mut u = [0.0; 2];
    let v = [0.1, -3.0];
    fb.forces(
        &Measured {
            t: 0.0,
            velocity: &v,
            state: &[],
        },
        &mut u,
    );
    assert_eq!(u, [-0.2, 1.0]);
    let lqr = Lqr {
        times: vec![0.0, 1.0],
        n_x: 2,
        n_u: 1,
        gains: vec![1.0, 0.0, 3.0, 2.0],
        feedforward: vec![0.5, -0.5],
        reference: Vec::new(),
        limit: None,
        enabled: true,
    };
    let x = [1.0, 1.0];
    let mut u = [0.0; 1];
    lqr.forces(
        &Measured {
            t: 0.25,
            velocity: &[],
            state: &x,
        },
        &mut u,
    );
    // K(0.25) = [1.5, 0.5], u_ff = 0.25.
    assert!((u[0] - (0.25 - 2.0)).abs() < 1e-15, "{}", u[0]);
}

#[test]
fn energy_weights_are_the_beam_energies_and_give_the_closed_form() {
    // `weights = "energy"`: x^T Q x = 2 q_e U + 2 q_r T. For one clamped mode U = 1/2 k q^2 with
    // k = EI lambda^4 / L^3 and T = 1/2 m p^2 with m = rho A L (unit mass integral), from the
    // beam data alone; the Riccati solution is then the closed form with weights q_e k, q_r m.
    let (q_e, q_r, r) = (2.0, 3.0, 1e-3);
    let mut m = one_mode_cantilever(q_e, q_r, r);
    m.lqr.as_mut().unwrap().weighting = flexmb_runtime::model::LqrWeighting::Energy;
    let BodyKind::Beam(b) = &m.bodies[0].kind else {
        unreachable!()
    };
    let lambda = 1.875_104_068_711_96_f64;
    let mass = b.density * b.area * b.length;
    let k = b.youngs_modulus * b.iz * lambda.powi(4) / b.length.powi(3);
    let mut fo = FirstOrder::new(&m, FirstOrderForm::Paper);
    let d = lqr::design(&mut fo, &m).unwrap_or_else(|e| panic!("{e}"));
    let n = d.law.n_x;
    let (iq, ip) = (n / 2 - 1, n - 1);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let e_strain = rel(d.strain[(iq, iq)], k);
    let e_kin = rel(d.kinetic[0][(ip, ip)], mass);
    // Nothing else is weighted (the root is fixed: its rigid velocities are held).
    let mut others = d.q[0].clone();
    others[(iq, iq)] = 0.0;
    others[(ip, ip)] = 0.0;
    // The strain energy of a state through `Design::strain_energy` is 1/2 k q^2.
    let mut x = vec![0.0; n];
    x[iq] = 0.03;
    let e_u = rel(d.strain_energy(&x), 0.5 * k * 0.03 * 0.03);
    let (qe, qr) = (q_e * k, q_r * mass);
    let w2 = k / mass;
    let gain = 2.0 / mass;
    let beta = gain * gain / r;
    let p2 = (-w2 + (w2 * w2 + beta * qe).sqrt()) / beta;
    let p3 = ((2.0 * p2 + qr) / beta).sqrt();
    let p1 = p3 * (w2 + beta * p2);
    let p = &d.p[0];
    let e = [
        rel(p[(iq, iq)], p1),
        rel(p[(iq, ip)], p2),
        rel(p[(ip, ip)], p3),
    ];
    println!(
        "energy weights, one clamped mode: K_qq {:.6e} vs EI lambda^4/L^3 {k:.6e} ({e_strain:.1e}), \
         M {:.6e} vs rho A L {mass:.6e} ({e_kin:.1e}), 1/2 k q^2 {e_u:.1e}, other weights {:.1e}; \
         P(0) vs closed form {e:?}; ARE residual {:.2e}",
        d.strain[(iq, iq)],
        d.kinetic[0][(ip, ip)],
        others.amax(),
        d.are_residual(0)
    );
    assert!(
        e_strain < 1e-10 && e_kin < 1e-10 && e_u < 1e-12,
        "{e_strain} {e_kin} {e_u}"
    );
    assert!(others.amax() < 1e-12 * qe);
    assert!(e.iter().all(|&x| x < 1e-6), "{e:?}");
    assert!(d.are_residual(0) < 1e-6);
}

#[test]
fn kalman_bucy_estimate_converges_and_output_feedback_is_stable() {
    use flexmb_runtime::control::observer::{outputs, split_unmoved, ObserverWeights};
    // The model's sensors: the six collocated velocity sensors, the root attitude and the two
    // joint angles. From an estimate 1 cm off in every elastic coordinate.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let mut m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    m.simulation.t_end = 6.0;
    let mut fo = FirstOrder::new(&m, FirstOrderForm::Paper);
    let d = lqr::design(&mut fo, &m).unwrap_or_else(|e| panic!("{e}"));
    let w = ObserverWeights::default();
    let (c, v) = outputs(&fo, &w);
    let gains = d
        .observer_gains(&c, &v, &w)
        .unwrap_or_else(|e| panic!("{e}"));
    let n = d.law.n_x;
    let nq = fo.nl.layout.n_q_total();
    let mut e0 = nalgebra::DVector::zeros(n);
    for k in 0..nq {
        e0[n / 2 - nq + k] = 0.01;
    }
    let u0 = d.strain_energy(e0.as_slice());
    // Along the maneuver.
    let err = d
        .estimation_error(&c, &gains, &e0)
        .unwrap_or_else(|e| panic!("{e}"));
    let at = |t: f64| d.strain_energy(err[d.index(t)].as_slice());
    let zero: Vec<_> = gains.iter().map(|g| g * 0.0).collect();
    let open = d
        .estimation_error(&c, &zero, &e0)
        .unwrap_or_else(|e| panic!("{e}"));
    let u_open = d.strain_energy(open[d.index(6.0)].as_slice());
    println!(
        "{} outputs; along the maneuver the estimation error's strain energy is {u0:.3e} J at \
         t = 0, {:.3e} at 2 s, {:.3e} at 4 s, {:.3e} at 6 s (mean decay rate {:.3} 1/s; \
         {u_open:.3e} at 6 s without the observer)",
        c.nrows(),
        at(2.0),
        at(4.0),
        at(6.0),
        (u0 / at(6.0)).ln() / 6.0
    );
    assert!(at(6.0) < 0.2 * u0 && at(6.0) < at(4.0) && at(4.0) < at(2.0));
    // Frozen coefficients after the maneuver: the error decays, and the output-feedback loop
    // has its elastic modes in the left half plane.
    for t in [4.5, 5.5] {
        let k = d.index(t);
        let mut frozen = d.clone();
        frozen.systems = vec![d.systems[k].clone(); d.times.len()];
        let fixed = vec![gains[k].clone(); d.times.len()];
        let fe = frozen
            .estimation_error(&c, &fixed, &e0)
            .unwrap_or_else(|e| panic!("{e}"));
        let (u1, u2) = (
            d.strain_energy(fe[d.index(1.0)].as_slice()),
            d.strain_energy(fe[d.index(3.0)].as_slice()),
        );
        let rate = (u1 / u2).ln() / 2.0;
        let a_open = d.open_loop_eigenvalues(k);
        let obs = d.observer_eigenvalues(k, &c, &gains[k]);
        let (n_obs, worst_obs) = split_unmoved(&obs, &a_open);
        let of = d.output_feedback_eigenvalues(k, &c, &gains[k]);
        let (n_of, _) = split_unmoved(&of, &a_open);
        let elastic_worst = of
            .iter()
            .filter(|z| z.norm() >= 0.1)
            .filter(|z| z.re.abs() >= 1e-8)
            .map(|z| z.re)
            .fold(f64::NEG_INFINITY, f64::max);
        // Separation: the loop's eigenvalues are those of A - B K and A - L C together.
        let mut union = d.closed_loop_eigenvalues(k);
        union.retain(|z| z.re.abs() > 1e-12 || z.norm() > 1e-12);
        let far = union
            .iter()
            .filter(|z| z.norm() >= 0.1)
            .map(|z| {
                of.iter()
                    .map(|o| (o - z).norm())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0f64, f64::max);
        println!(
            "frozen t = {t}: error strain energy decays at {rate:.3} 1/s (1 to 3 s); A - L C: \
             {n_obs} unobservable on the imaginary axis, the rest Re <= {worst_obs:.4e}; \
             output-feedback loop: {} eigenvalues, {n_of} unmoved, elastic (|lambda| >= 0.1) \
             Re <= {elastic_worst:.4e}; A - B K's eigenvalues found in it to {far:.1e}; U_11 \
             coupling {:.1e}",
            of.len(),
            d.u11_coupling(k)
        );
        assert!(rate > 0.0, "frozen error grows at t = {t}");
        assert!(
            worst_obs < 0.0,
            "observer eigenvalue {worst_obs} at t = {t}"
        );
        assert!(
            elastic_worst < 0.0,
            "output-feedback eigenvalue {elastic_worst} at t = {t}"
        );
        assert!(far < 1e-6 * 100.0, "separation {far}");
        assert_eq!(d.u11_coupling(k), 0.0);
    }
}

/// A solution with its breakpoints replaced (to run it as it was before the law's nodes were
/// breakpoints).
struct Breakpoints<'a>(&'a mut dyn Dynamics, Vec<f64>);

impl Dynamics for Breakpoints<'_> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        self.0.rhs(t, x, dx)
    }
    fn begin_segment(&mut self, a: f64, b: f64) {
        self.0.begin_segment(a, b)
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.1.clone()
    }
}

/// The LQR's gain table is linear in time between its nodes, so the closed
/// loop's right-hand side is kinked at every node. The nodes are breakpoints of the solution
/// (`ActuatorLaw::breakpoints`): DP45 restarts there, its steps see a smooth right-hand side and
/// its error estimate holds. Checked on the three-beam LQR model over 0.1 s (no torque switch
/// inside) against classical RK4 at dt = 1e-5 s (its steps end on the output grid of 0.01 s,
/// the table's nodes: exact for the piecewise-linear law; RK4 at 2e-5 s bounds its own error),
/// the perturbed and the nonlinear solution, with and without the nodes as breakpoints.
#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn lqr_table_nodes_are_breakpoints_and_dp45_meets_its_tolerance() {
    use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
    use flexmb_runtime::solution::{Options, Solution, SolutionKind};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let mut m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let t_end = 0.1;
    m.simulation.t_end = t_end;
    let (rtol, atol) = (1e-8, 1e-10);
    let grid = output_grid(t_end, 0.01);
    let limit = m.force_limit;
    for (kind, limit) in [
        (SolutionKind::Perturbed, None),
        (SolutionKind::Nonlinear, None),
        (SolutionKind::Perturbed, limit),
        (SolutionKind::Nonlinear, limit),
    ] {
        m.force_limit = limit;
        let mut sol = Solution::try_new(&m, kind, &Options::default()).unwrap();
        let bp = sol.dynamics.breakpoints();
        for k in 1..10 {
            let node = 0.01 * k as f64;
            assert!(
                bp.iter().any(|&b| (b - node).abs() < 1e-12),
                "{kind:?}: table node {node} s is not a breakpoint ({} breakpoints)",
                bp.len()
            );
        }
        let x0 = sol.x0.clone();
        let run = |sys: &mut dyn Dynamics, method, dt: f64| {
            let mut all = Vec::new();
            let st = integrate(
                sys,
                x0.as_slice(),
                &grid,
                &Settings::new(method, rtol, atol, dt),
                &mut |_, y| {
                    all.extend_from_slice(y);
                    Ok(())
                },
            )
            .unwrap_or_else(|e| panic!("{kind:?} {method:?}: {e}"));
            (all, st)
        };
        let sys = sol.dynamics.as_mut();
        let (ad, st) = run(sys, IntegratorKind::Dp45, 0.0);
        let (r1, _) = run(sys, IntegratorKind::Rk4, 1e-5);
        let (r2, _) = run(sys, IntegratorKind::Rk4, 2e-5);
        let (ad0, st0) = run(&mut Breakpoints(sys, Vec::new()), IntegratorKind::Dp45, 0.0);
        let n = sys.dim();
        // Largest difference over the output grid, normalized by `atol + rtol X_i` (`X_i` the
        // largest |x_i| of the reference over the run: a coordinate passing through zero is
        // not held to `atol`), and where.
        let mut scale = vec![0.0f64; n];
        for (i, y) in r1.iter().enumerate() {
            scale[i % n] = scale[i % n].max(y.abs());
        }
        let norm = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .enumerate()
                .map(|(i, (x, y))| ((x - y).abs() / (atol + rtol * scale[i % n]), i))
                .fold((0.0, 0), |w, v| if v.0 > w.0 { v } else { w })
        };
        let (err, at) = norm(&ad, &r1);
        let (err0, at0) = norm(&ad0, &r1);
        // RK4's own error at 1e-5 s: (its 2e-5 s difference) / (2^4 - 1).
        let rk4_own = norm(&r2, &r1).0 / 15.0;
        println!(
            "{kind:?}, force limit {limit:?}, dp45 rtol {rtol:e} atol {atol:e} over {t_end} s, against rk4 dt 1e-5 s \
             (its own error {rk4_own:.3}), in units of atol + rtol max|x|:\n  \
             table nodes as breakpoints: {} steps, {} rejected, {} rhs, error {err:.2} ({} at \
             t = {:.2} s)\n  without:                    {} steps, {} rejected, {} rhs, error \
             {err0:.2} ({} at t = {:.2} s)",
            st.steps,
            st.rejected,
            st.rhs_evals,
            sys.state_name(at % n),
            grid[at / n],
            st0.steps,
            st0.rejected,
            st0.rhs_evals,
            sys.state_name(at0 % n),
            grid[at0 / n],
        );
        assert!(
            rk4_own < 1.0,
            "{kind:?}: the RK4 reference is not converged ({rk4_own})"
        );
        if limit.is_some() {
            continue;
        }
        assert!(err < 10.0, "{kind:?}: dp45 misses its tolerance: {err}");
        let frac = st.rejected as f64 / st.steps as f64;
        assert!(
            frac < 0.1,
            "{kind:?}: {} of {} steps rejected",
            st.rejected,
            st.steps
        );
    }
}
