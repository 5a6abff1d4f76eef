//! The zero-order problem (eqs. 30-58) checked against conservation laws, the symmetry of the
//! three-beam maneuver, the paper's published rotation, the literal dense form of eq. (58) and
//! the convergence of two different integrators.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::kinematics::{direction_cosines, skew};
use flexmb_runtime::model::Model;
use flexmb_runtime::zero_order::{dense_t0, Kinematics0, Layout0, ZeroOrder};
use nalgebra::{DMatrix, DVector, Vector3};
use std::f64::consts::PI;

fn model(name: &str) -> Model {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn test_model(name: &str) -> Model {
    let path = format!("{}/tests/models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the zero-order problem and returns (grid, states, stats).
fn run(
    model: &Model,
    method: IntegratorKind,
    rtol: f64,
    dt: f64,
    step: f64,
) -> (Vec<f64>, Vec<DVector<f64>>, Stats) {
    let mut sys = ZeroOrder::new(model);
    let x0 = ZeroOrder::initial_state(model);
    let grid = output_grid(model.simulation.t_end, step);
    let mut xs = Vec::new();
    let st = integrate(
        &mut sys,
        x0.as_slice(),
        &grid,
        &Settings::new(method, rtol, rtol * 1e-2, dt),
        &mut |_, x| {
            xs.push(DVector::from_column_slice(x));
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (grid, xs, st)
}

#[test]
fn three_beam_angular_momentum_follows_the_torque_impulse_and_linear_momentum_stays_zero() {
    let m = model("three_beam");
    let sys = ZeroOrder::new(&m);
    let (grid, xs, _) = run(&m, IntegratorKind::Dp45, 1e-10, 0.0, 0.05);
    let profile = &m.torquers[0].profile;
    let mut worst_h: f64 = 0.0;
    let mut worst_p: f64 = 0.0;
    for (t, x) in grid.iter().zip(&xs) {
        let cm = sys.center_of_mass(x.as_slice());
        let h = sys.angular_momentum(x.as_slice(), &cm);
        let p = sys.linear_momentum(x.as_slice());
        // The torquer's axis is body z of beam 1, which stays along inertial Z in this planar scene.
        let impulse = Vector3::new(0.0, 0.0, profile.integral(*t));
        worst_h = worst_h.max((h - impulse).norm());
        worst_p = worst_p.max(p.norm());
    }
    println!("max |H_cm - impulse| = {worst_h:.3e} N m s (peak impulse 200), max |P| = {worst_p:.3e} kg m/s");
    assert!(worst_h < 1e-6 * 200.0, "{worst_h}");
    assert!(worst_p < 1e-8, "{worst_p}");
}

#[test]
fn three_beam_maneuver_is_antisymmetric() {
    let m = model("three_beam");
    let sys = ZeroOrder::new(&m);
    let (_, xs, _) = run(&m, IntegratorKind::Dp45, 1e-10, 0.0, 0.05);
    let (b1, b2, b3) = (
        m.body_index("beam1").unwrap(),
        m.body_index("beam2").unwrap(),
        m.body_index("beam3").unwrap(),
    );
    let mut worst: f64 = 0.0;
    let mut moved: f64 = 0.0;
    for x in &xs {
        let st = sys.body_states(x.as_slice());
        worst = worst.max(st[b1].r.norm()); // the middle of beam 1 stays put
        worst = worst.max((st[b2].r + st[b3].r).norm()); // joints move antisymmetrically
        worst = worst.max((st[b3].theta.z - st[b2].theta.z - PI).abs()); // angle difference pi
        moved = moved.max((st[b2].r - Vector3::new(5.0, 0.0, 0.0)).norm());
    }
    println!("antisymmetry defect {worst:.3e}; the joints moved up to {moved:.3} m");
    assert!(moved > 0.5);
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn three_beam_centre_beam_turns_about_42_deg_in_the_4_s_of_torque() {
    // Published: about 41 deg (paper, Sec. VIII); with the data of shared/FORMULATION.md, about 42.
    let m = model("three_beam");
    let sys = ZeroOrder::new(&m);
    let (grid, xs, _) = run(&m, IntegratorKind::Dp45, 1e-10, 0.0, 0.05);
    let i4 = grid.iter().position(|&t| (t - 4.0).abs() < 1e-9).unwrap();
    let th = sys.body_states(xs[i4].as_slice())[0].theta.z.to_degrees();
    println!("beam1 turned {th:.3} deg at t = 4 s");
    assert!((th - 42.0).abs() < 1.5, "{th}");
}

#[test]
fn three_beam_energy_changes_by_the_work_of_the_torque() {
    // Kinetic energy is the only energy of the zero-order problem; dE/dt = M . omega_1.
    let m = model("three_beam");
    let sys = ZeroOrder::new(&m);
    let (grid, xs, _) = run(&m, IntegratorKind::Dp45, 1e-11, 0.0, 0.001);
    let mut work = 0.0;
    let e0 = sys.kinetic_energy(xs[0].as_slice());
    let mut worst: f64 = 0.0;
    let mut emax: f64 = 0.0;
    for i in 1..grid.len() {
        // Trapezoid on each side of the switches (the grid contains 2 s and 4 s).
        let (ta, tb) = (grid[i - 1], grid[i]);
        let tm = 0.5 * (ta + tb);
        let pa = power_on_piece(&m, &sys, ta, tm, xs[i - 1].as_slice());
        let pb = power_on_piece(&m, &sys, tb, tm, xs[i].as_slice());
        work += 0.5 * (pa + pb) * (tb - ta);
        let e = sys.kinetic_energy(xs[i].as_slice());
        emax = emax.max(e);
        worst = worst.max((e - e0 - work).abs());
    }
    println!("max |E - E0 - W| = {worst:.3e} J (peak energy {emax:.3} J)");
    assert!(worst < 1e-5 * emax, "{worst}");
}

fn power_on_piece(m: &Model, sys: &ZeroOrder, t: f64, t_ref: f64, x: &[f64]) -> f64 {
    let st = sys.body_states(x);
    m.torquers
        .iter()
        .map(|tq| (tq.axis * tq.profile.value_on_piece(t, t_ref)).dot(&st[tq.body].omega))
        .sum()
}

#[test]
fn rk4_and_dp45_agree_at_their_orders() {
    // Each method is measured against a tight run of the other one, so neither checks itself.
    let m = model("three_beam");
    let last = |xs: &[DVector<f64>]| xs.last().unwrap().clone();
    let (_, xr, _) = run(&m, IntegratorKind::Rk4, 0.0, 0.002, 0.1);
    let ref_rk4 = last(&xr);
    let (_, xd, _) = run(&m, IntegratorKind::Dp45, 1e-12, 0.0, 0.1);
    let ref_dp = last(&xd);
    let agree = (&ref_rk4 - &ref_dp).amax();
    println!("rk4 (dt 0.002) vs dp45 (rtol 1e-12) at t = 10 s: {agree:.3e}");
    assert!(agree < 1e-9, "{agree}");

    let mut rk4 = Vec::new();
    for dt in [0.04, 0.02, 0.01] {
        let (_, xs, st) = run(&m, IntegratorKind::Rk4, 0.0, dt, 0.1);
        rk4.push((st.steps as f64, (last(&xs) - &ref_dp).amax()));
    }
    // Dormand-Prince at a loose tolerance that never rejects, with the step capped: a constant
    // step, so that its 5th order shows cleanly.
    let mut dp = Vec::new();
    for h_max in [0.2, 0.1, 0.05] {
        let mut sys = ZeroOrder::new(&m);
        let grid = output_grid(m.simulation.t_end, 1.0);
        let mut s = Settings::new(IntegratorKind::Dp45, 1.0, 1.0, 0.0);
        s.h_max = h_max;
        let mut x_end = DVector::zeros(sys.dim());
        let st = integrate(
            &mut sys,
            ZeroOrder::initial_state(&m).as_slice(),
            &grid,
            &s,
            &mut |_, x| {
                x_end.copy_from_slice(x);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(st.rejected, 0);
        dp.push((st.steps as f64, (x_end - &ref_rk4).amax()));
    }
    // Order = -slope of log(error) against log(steps), least squares.
    let order = |pts: &[(f64, f64)]| {
        let n = pts.len() as f64;
        let (xs, ys): (Vec<f64>, Vec<f64>) = pts.iter().map(|(s, e)| (s.ln(), e.ln())).unzip();
        let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
        -sxy / sxx
    };
    // DOPRI5's leading error coefficients are small by design, so at the coarsest step the
    // next-order terms still show; the order is read off the two finest runs.
    let (p_rk4, p_dp) = (order(&rk4), order(&dp[1..]));
    println!("rk4 (steps, error): {rk4:?} -> order {p_rk4:.2}");
    println!("dp45 (steps, error): {dp:?} -> order {p_dp:.2}");
    assert!((p_rk4 - 4.0).abs() < 0.3, "{p_rk4}");
    // (On the oscillator of tests/integrators.rs, with an exact solution, it measures 4.98.)
    assert!(p_dp > 4.5 && p_dp < 6.5, "{p_dp}");
}

#[test]
fn blockwise_rhs_equals_the_dense_form_of_eq_58() {
    // (T^T M T)^-1 T^T [C x^u + B f - M (T_dot x + e_dot)] with the paper's dense T_0, T_0-dot,
    // e_0 of eqs. (44)-(55), built separately, at a random 3-D state of the branched model.
    let m = model("hub_arm_3d");
    let mut sys = ZeroOrder::new(&m);
    let lay: Layout0 = sys.layout();
    let n = m.bodies.len();
    let mut x = DVector::zeros(lay.dim());
    let mut seed = 12345u64;
    for v in x.iter_mut() {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *v = ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1.5;
    }
    let mut dx = DVector::zeros(lay.dim());
    sys.rhs(0.3, x.as_slice(), dx.as_mut_slice()).unwrap();

    let mut k = Kinematics0::new(n);
    k.update(&sys.eqs.tree, x.as_slice());
    let (t0, t0d, e0, e0d) = dense_t0(&sys.eqs.tree, &k);
    let xu = &t0 * &x + &e0;
    let mut mm = DMatrix::zeros(12 * n, 12 * n);
    let mut cx = DVector::zeros(12 * n);
    for s in 0..n {
        let sub = &sys.eqs.subs[s];
        let o = 12 * s;
        for i in 0..6 {
            mm[(o + i, o + i)] = 1.0;
        }
        mm.view_mut((o + 6, o + 6), (6, 6))
            .copy_from(&sub.mass_matrix);
        let th = Vector3::new(xu[o + 3], xu[o + 4], xu[o + 5]);
        let v = Vector3::new(xu[o + 6], xu[o + 7], xu[o + 8]);
        let w = Vector3::new(xu[o + 9], xu[o + 10], xu[o + 11]);
        let c = direction_cosines(&th);
        // Eq. (34b) applied to x^u, written out independently of the library's helper.
        let rdot = c.transpose() * v;
        let thd = flexmb_runtime::kinematics::angular_velocity_matrix(&th)
            .try_inverse()
            .unwrap()
            * w;
        let st = skew(&sub.s0);
        let lin = -sub.mass * skew(&w) * v + skew(&w) * st * w;
        let ang = -st * skew(&w) * v - skew(&w) * sub.j0 * w;
        for i in 0..3 {
            cx[o + i] = rdot[i];
            cx[o + 3 + i] = thd[i];
            cx[o + 6 + i] = lin[i];
            cx[o + 9 + i] = ang[i];
        }
    }
    // No torquers in this scene, so B f = 0.
    let lhs = t0.transpose() * &mm * &t0;
    let rhs = t0.transpose() * (cx - &mm * (&t0d * &x + e0d));
    let dense = lhs.lu().solve(&rhs).unwrap();
    let diff = (&dense - &dx).amax() / dense.amax();
    println!("dense (58) vs blockwise: {diff:.3e} relative");
    assert!(diff < 1e-12, "{diff}");
    // And T_0-dot is the time derivative of T_0 (central difference along x_dot).
    let h = 1e-6;
    let mut kp = Kinematics0::new(n);
    let mut km = Kinematics0::new(n);
    kp.update(&sys.eqs.tree, (&x + &dx * h).as_slice());
    km.update(&sys.eqs.tree, (&x - &dx * h).as_slice());
    let fd = (dense_t0(&sys.eqs.tree, &kp).0 - dense_t0(&sys.eqs.tree, &km).0) / (2.0 * h);
    let e = (&fd - &t0d).amax() / t0d.amax();
    println!("T_0-dot vs finite difference: {e:.3e} relative");
    assert!(e < 1e-7, "{e}");
}

#[test]
fn branched_3d_scene_conserves_momentum_and_energy() {
    let m = model("hub_arm_3d");
    let sys = ZeroOrder::new(&m);
    let (_, xs, st) = run(&m, IntegratorKind::Dp45, 1e-10, 0.0, 0.1);
    let x0 = xs[0].as_slice();
    let p0 = sys.linear_momentum(x0);
    let h0 = sys.angular_momentum(x0, &sys.center_of_mass(x0));
    let e0 = sys.kinetic_energy(x0);
    let (mut dp, mut dh, mut de, mut spread): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
    for x in &xs {
        let x = x.as_slice();
        dp = dp.max((sys.linear_momentum(x) - p0).norm());
        dh = dh.max((sys.angular_momentum(x, &sys.center_of_mass(x)) - h0).norm());
        de = de.max((sys.kinetic_energy(x) - e0).abs());
        // Out of any plane: every body's angles move in all three components.
        let s = sys.body_states(x);
        spread = spread.max(
            s.iter()
                .map(|b| b.theta.x.abs().min(b.theta.y.abs()))
                .fold(f64::MAX, f64::min),
        );
    }
    println!("{} steps; |dP| {dp:.3e} (|P| {:.3e}), |dH| {dh:.3e} (|H| {:.3e}), |dE| {de:.3e} (E {e0:.3e})", st.steps, p0.norm(), h0.norm());
    assert!(dp < 1e-8 * p0.norm().max(1.0));
    assert!(dh < 1e-7 * h0.norm());
    assert!(de < 1e-7 * e0);
    assert!(
        spread > 0.05,
        "the motion should leave every plane, {spread}"
    );
}

#[test]
fn branched_3d_scene_does_not_depend_on_declaration_order() {
    let a = model("hub_arm_3d");
    let b = test_model("hub_arm_3d_reordered");
    assert_ne!(
        a.bodies.iter().map(|b| b.declared_at).collect::<Vec<_>>(),
        b.bodies.iter().map(|b| b.declared_at).collect::<Vec<_>>(),
        "the fixture must declare the bodies in another order"
    );
    let (sa, sb) = (ZeroOrder::new(&a), ZeroOrder::new(&b));
    let (_, xa, _) = run(&a, IntegratorKind::Dp45, 1e-10, 0.0, 0.5);
    let (_, xb, _) = run(&b, IntegratorKind::Dp45, 1e-10, 0.0, 0.5);
    let mut worst: f64 = 0.0;
    for (x, y) in xa.iter().zip(&xb) {
        let (pa, pb) = (sa.body_states(x.as_slice()), sb.body_states(y.as_slice()));
        for (i, body) in a.bodies.iter().enumerate() {
            let j = b.body_index(&body.name).unwrap();
            worst = worst
                .max((pa[i].r - pb[j].r).norm())
                .max((pa[i].c - pb[j].c).norm());
        }
    }
    println!("max difference between declaration orders: {worst:.3e}");
    assert!(worst < 1e-7, "{worst}");
}

#[test]
fn single_rigid_body_spins_up_as_the_closed_form_says() {
    // One rigid body, torque about a principal axis through its centre of mass:
    // theta_3(t) = M t^2 / (2 J) while the torque is on.
    let text = r#"
[simulation]
t_end = 2.0
output_step = 0.1
[[body]]
name = "block"
kind = "rigid"
mass = 3.0
inertia_diag = [2.0, 3.0, 4.0]
[[torquer]]
name = "wheel"
body = "block"
axis = [0.0, 0.0, 1.0]
profile = { kind = "bang_bang", amplitude = 2.0, switch = 1.0, end = 2.0 }
"#;
    let m = Model::from_str(text, "inline.toml").unwrap_or_else(|e| panic!("{e}"));
    let (grid, xs, _) = run(&m, IntegratorKind::Dp45, 1e-11, 0.0, 0.1);
    let lay = Layout0 { n_bodies: 1 };
    let mut worst: f64 = 0.0;
    for (t, x) in grid.iter().zip(&xs) {
        let exact = if *t <= 1.0 {
            0.25 * t * t
        } else {
            0.25 + 0.5 * (t - 1.0) - 0.25 * (t - 1.0).powi(2)
        };
        worst = worst.max((x[lay.theta(0) + 2] - exact).abs());
    }
    println!("max |theta_3 - closed form| = {worst:.3e} rad");
    assert!(worst < 1e-9, "{worst}");
}
