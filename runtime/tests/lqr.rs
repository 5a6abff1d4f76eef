//! The LQR of issue 6: the Riccati solution against the closed form of a single clamped beam
//! mode, the algebraic Riccati residual after the maneuver, the frozen-coefficient closed loop
//! of the three-beam example, the control-law trait's saturation and interpolation.

use flexmb_runtime::control::{ActuatorLaw, Feedback, Lqr, Measured};
use flexmb_runtime::first_order::synthesis::FirstOrder;
use flexmb_runtime::lqr;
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
fn kalman_bucy_observer_of_the_collocated_sensors_bounds_the_estimation_error() {
    // Output feedback needs the state from what the model's sensors measure: the collocated
    // velocity sensors of the six actuators and beam 1's attitude (the joint angles of the
    // paper's form are held). The estimation error e' = (A - L C) e on the elastic coordinates,
    // with the Kalman-Bucy gain and without.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut fo = FirstOrder::new(&m, FirstOrderForm::Paper);
    let d = lqr::design(&mut fo, &m).unwrap_or_else(|e| panic!("{e}"));
    let cv = fo.velocity_sensors();
    let n = cv.ncols();
    let mut c = nalgebra::DMatrix::zeros(cv.nrows() + 1, n);
    c.rows_mut(0, cv.nrows()).copy_from(&cv);
    c[(cv.nrows(), 5)] = 1.0; // beta_11.z
    let gains = d
        .observer_gains(&c, 1.0, 1e-4)
        .unwrap_or_else(|e| panic!("{e}"));
    let np = n / 2;
    let nq = fo.nl.layout.n_q_total();
    let mut e0 = nalgebra::DVector::zeros(n);
    for k in 0..nq {
        e0[np - nq + k] = 0.01;
    }
    let elastic = |e: &nalgebra::DVector<f64>| {
        (0..nq)
            .map(|k| e[np - nq + k].powi(2) + e[n - nq + k].powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let with = d
        .estimation_error(&c, &gains, &e0)
        .unwrap_or_else(|e| panic!("{e}"));
    let zero: Vec<_> = gains.iter().map(|g| g * 0.0).collect();
    let without = d
        .estimation_error(&c, &zero, &e0)
        .unwrap_or_else(|e| panic!("{e}"));
    let k6 = d.index(6.0);
    let (e_in, e_obs, e_open) = (elastic(&e0), elastic(&with[k6]), elastic(&without[k6]));
    let k2 = d.index(2.0);
    println!(
        "observer: elastic estimation error {e_in:.3e} at t = 0, {:.3e} at 2 s and {e_obs:.3e} \
         at 6 s with the Kalman-Bucy gain, {e_open:.3e} at 6 s without",
        elastic(&with[k2])
    );
    // NOTE: measured, the observer holds the error (a thousandth of the open loop's, which the
    // maneuver's frozen-unstable modes make grow) but does not bring it below its initial size by
    // 6 s, with these sensors and weights (also with the hub position and attitude measured).
    // Output-feedback LQR on this estimate is not done.
    assert!(e_obs < 1e-2 * e_open, "{e_obs} vs open loop {e_open}");
    assert!(e_obs < 2.0 * e_in, "{e_obs} vs {e_in}");
}
