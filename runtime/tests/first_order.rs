//! The first-order system (eqs. 35-79) against a numerical linearization of the full nonlinear
//! model about the zero-order trajectory, at several instants of the maneuver.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::synthesis::project_on_constraint;
use flexmb_runtime::first_order::{FirstOrder, FirstOrderForm};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::kinematics::{angular_velocity_matrix, direction_cosines};
use flexmb_runtime::model::{BodyKind, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use nalgebra::{DMatrix, DVector, Vector3};

/// A shipped model by name, with variants: `<name>+damped` has modal damping on every beam
/// (ratios 0.01, 0.02, ... by mode), `<name>+gravity` its root clamped and a gravity field
/// (in the plane of a planar scene) that swings the other bodies on their hinges.
fn model(name: &str) -> Model {
    let mut parts = name.split('+');
    let file = parts.next().unwrap();
    let path = format!("{}/../models/{file}.toml", env!("CARGO_MANIFEST_DIR"));
    let mut m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    for variant in parts {
        match variant {
            "damped" => {
                for b in &mut m.bodies {
                    if let BodyKind::Beam(beam) = &mut b.kind {
                        beam.damping_ratio =
                            (0..beam.n_q()).map(|k| 0.01 * (k + 1) as f64).collect();
                    }
                }
            }
            "gravity" => {
                let z = if m.is_planar() { 0.0 } else { 0.2 };
                m.simulation.gravity = Vector3::new(0.1, -0.3, z);
                m.bodies[0].fixed = true;
            }
            _ => panic!("no variant {variant}"),
        }
    }
    m
}

/// The scenes whose first-order systems are checked against the numerical linearization.
const LINEARIZED: [&str; 5] = [
    "three_beam",
    "hub_arm_3d",
    "three_beam+damped",
    "three_beam+gravity",
    "hub_arm_3d+gravity",
];

/// Zero-order states at a few instants of the run.
fn zero_states(m: &Model, times: &[f64]) -> Vec<(f64, DVector<f64>)> {
    let fo = FirstOrder::new(m, FirstOrderForm::FreeJoint);
    let z0 = fo.initial_state(m);
    let n0 = fo.n0();
    let mut zero = fo.zero.clone();
    let mut grid = vec![0.0];
    grid.extend_from_slice(times);
    let mut out = Vec::new();
    integrate(
        &mut zero,
        &z0.as_slice()[..n0],
        &grid,
        &Settings::new(IntegratorKind::Dp45, 1e-10, 1e-12, 0.0),
        &mut |t, x| {
            if t > 0.0 {
                out.push((t, DVector::from_column_slice(x)));
            }
            Ok(())
        },
    )
    .unwrap();
    out
}

/// The nonlinear model linearized about the zero-order state `x0` at `t`, in the free-joint
/// first-order coordinates: `x1_dot = A x1 + d`. Richardson-extrapolated central differences.
fn numerical_linearization(
    m: &Model,
    t: f64,
    t_mid: f64,
    x0: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>) {
    let mut nl = Nonlinear::new(m);
    nl.begin_segment(t_mid - 1e-9, t_mid + 1e-9);
    let mut fo = FirstOrder::new(m, FirstOrderForm::FreeJoint);
    fo.begin_segment(t_mid - 1e-9, t_mid + 1e-9);
    let lay = nl.layout.clone();
    let (nb, np) = (lay.n_bodies, lay.n_pos());
    let n0 = fo.n0();
    // Embed the zero-order state [R1, theta, V1, omega] into the nonlinear one (q = p = 0).
    let embed = |x: &DVector<f64>| {
        let mut y = DVector::zeros(2 * np);
        y.rows_mut(0, 3 + 3 * nb).copy_from(&x.rows(0, 3 + 3 * nb));
        y.rows_mut(np, 3 + 3 * nb)
            .copy_from(&x.rows(3 + 3 * nb, 3 + 3 * nb));
        y
    };
    let xe = embed(x0);
    let mut dz = DVector::zeros(n0);
    fo.zero.rhs(t, x0.as_slice(), dz.as_mut_slice()).unwrap();
    let vd0 = embed(&dz).rows(np, np).into_owned();
    // NOTE: the perturbation expansion linearizes the implicit equations A(x) v_dot = b(x) about
    // the zero-order accelerations, not the explicit v_dot = A^-1 b about x0 (whose Jacobian
    // also holds dA/dx times the first-order disturbance, a second-order term):
    // g(y) = [kinematics(y); vd0 + A0^-1 (b(y) - A(y) vd0)].
    let mut scratch = vec![0.0; 2 * np];
    let (a0, _) = nl.assemble(t, xe.as_slice(), &mut scratch).unwrap();
    let a0 = a0.cholesky().unwrap();
    let mut f = |y: &DVector<f64>| {
        let mut d = vec![0.0; 2 * np];
        let (a, b) = nl.assemble(t, y.as_slice(), &mut d).unwrap();
        let mut out = DVector::from_vec(d);
        let acc = &vd0 + a0.solve(&(b - a * &vd0));
        out.rows_mut(np, np).copy_from(&acc);
        out
    };
    let mut jac = DMatrix::zeros(2 * np, 2 * np);
    for j in 0..2 * np {
        let col = |f: &mut dyn FnMut(&DVector<f64>) -> DVector<f64>, h: f64| {
            let (mut a, mut b) = (xe.clone(), xe.clone());
            a[j] += h;
            b[j] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        };
        let h = 1e-4;
        let c1 = col(&mut f, h);
        let c2 = col(&mut f, h / 2.0);
        jac.set_column(j, &((&c2 * 4.0 - c1) / 3.0));
    }
    // Residual: nonlinear rhs at the zero-order state minus the zero-order derivative.
    let r = f(&xe) - embed(&dz);
    // x1 = S^-1 dx: U_11 = C_10 dR_1, beta_s = D_s0 dtheta_s.
    let sinv = |x: &DVector<f64>| {
        let mut s = DMatrix::identity(2 * np, 2 * np);
        let th = |s: usize| Vector3::new(x[3 + 3 * s], x[4 + 3 * s], x[5 + 3 * s]);
        s.view_mut((0, 0), (3, 3))
            .copy_from(&direction_cosines(&th(0)));
        for b in 0..nb {
            s.view_mut((3 + 3 * b, 3 + 3 * b), (3, 3))
                .copy_from(&angular_velocity_matrix(&th(b)));
        }
        s
    };
    let s_inv = sinv(&xe);
    let s = s_inv.clone().try_inverse().unwrap();
    let hs = 1e-6;
    let xp = &xe + &embed(&dz) * hs;
    let xm = &xe - &embed(&dz) * hs;
    let s_inv_dot = (sinv(&xp) - sinv(&xm)) / (2.0 * hs);
    let a = &s_inv_dot * &s + &s_inv * &jac * &s;
    let d = &s_inv * r;
    (a, d)
}

fn compare(name: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, np: usize) -> f64 {
    let mut worst: f64 = 0.0;
    let names = [
        "positions <- positions",
        "positions <- velocities",
        "velocities <- positions",
        "velocities <- velocities",
    ];
    for (k, (r, c)) in [(0, 0), (0, np), (np, 0), (np, np)].iter().enumerate() {
        let (x, y) = (a.view((*r, *c), (np, np)), b.view((*r, *c), (np, np)));
        // Relative to the block's size; a block that vanishes (the positions of a clamped
        // root, whose finite differences leave 1e-11 of noise) against a rate of 1e-3.
        let scale = y.amax().max(x.amax()).max(1e-3);
        let e = (x - y).amax() / scale;
        println!("  {name}: {} block: {e:.2e} (scale {scale:.2e})", names[k]);
        worst = worst.max(e);
    }
    worst
}

#[test]
fn free_joint_first_order_system_is_the_linearization_of_the_nonlinear_model() {
    let only = std::env::var("FO_MODEL").ok();
    for name in LINEARIZED {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let m = model(name);
        for (t, x0) in zero_states(&m, &[0.7, 2.6, 5.0]) {
            let t_mid = t;
            let mut fo = FirstOrder::new(&m, FirstOrderForm::FreeJoint);
            fo.begin_segment(t_mid - 1e-9, t_mid + 1e-9);
            let (sys, _) = fo.free_system(t, x0.as_slice()).unwrap();
            let (a_ref, d_ref) = numerical_linearization(&m, t, t_mid, &x0);
            let np = sys.a.nrows() / 2;
            println!("{name} at t = {t}:");
            let e = compare("A", &sys.a, &a_ref, np);
            if std::env::var("FO_DEBUG").is_ok() {
                let nl = Nonlinear::new(&m);
                for i in 0..2 * np {
                    for j in 0..2 * np {
                        let df = sys.a[(i, j)] - a_ref[(i, j)];
                        if df.abs() > 1e-6 * a_ref.amax() {
                            println!(
                                "    ({}, {}) ours {:.6e} ref {:.6e}",
                                nl.state_name(i),
                                nl.state_name(j),
                                sys.a[(i, j)],
                                a_ref[(i, j)]
                            );
                        }
                    }
                }
            }
            let dscale = d_ref.amax().max(1e-300);
            let ed = (&sys.d - &d_ref).amax() / dscale;
            println!("  d: {ed:.2e} (scale {dscale:.2e})");
            assert!(e < 1e-7, "{name} t={t}: A differs by {e}");
            assert!(ed < 1e-7, "{name} t={t}: d differs by {ed}");
        }
    }
}

#[test]
fn paper_form_is_the_linearization_projected_on_its_constraint() {
    // The numerical linearization in mass form (metric: the free system's T^T M T), projected
    // onto (59) by the same projection, against the paper's form flexmb integrates.
    for name in LINEARIZED {
        let m = model(name);
        for (t, x0) in zero_states(&m, &[0.7, 2.6]) {
            let mut fo = FirstOrder::new(&m, FirstOrderForm::Paper);
            fo.begin_segment(t - 1e-9, t + 1e-9);
            let (sys, z) = fo.paper_system(t, x0.as_slice()).unwrap();
            let parts = fo.free_parts(t, x0.as_slice()).unwrap();
            let (a_ref, d_ref) = numerical_linearization(&m, t, t, &x0);
            let np = parts.kx.nrows();
            let kx = a_ref.view((0, 0), (np, np)).into_owned();
            let ke = a_ref.view((0, np), (np, np)).into_owned();
            let a21 = &parts.mm * a_ref.view((np, 0), (np, np));
            let a22 = &parts.mm * a_ref.view((np, np), (np, np));
            let d = &parts.mm * d_ref.rows(np, np);
            let pi = fo.tied_map(&z);
            let reference =
                project_on_constraint(&kx, &ke, &parts.mm, &a21, &a22, &d, &pi, &fo.tied_held(), t)
                    .unwrap();
            let npt = sys.a.nrows() / 2;
            println!("{name} at t = {t} (paper's form, {npt} positions):");
            let e = compare("A", &sys.a, &reference.a, npt);
            let ed = (&sys.d - &reference.d).amax() / reference.d.amax().max(1e-300);
            println!("  d: {ed:.2e}");
            assert!(e < 1e-7 && ed < 1e-7, "{name} t={t}: {e} {ed}");
            // (59) is consistent with (38): the w line of (59) is the time derivative of its
            // beta line, so the tied kinematics hold exactly (no least-squares residual).
            let (p, pd) = &pi;
            let npf = np;
            let p11 = p.view((0, 0), (npf, npt)).into_owned();
            let p21 = p.view((npf, 0), (npf, npt)).into_owned();
            let p22 = p.view((npf, npt), (npf, npt)).into_owned();
            let p11d = pd.view((0, 0), (npf, npt)).into_owned();
            let kxt = sys.a.view((0, 0), (npt, npt)).into_owned();
            let ket = sys.a.view((0, npt), (npt, npt)).into_owned();
            let r1 = (&p11 * &kxt + &p11d - (&parts.kx * &p11 + &parts.ke * &p21)).amax();
            let r2 = (&p11 * &ket - &parts.ke * &p22).amax();
            println!("  (59) against (38): residuals {r1:.2e}, {r2:.2e}");
            assert!(r1 < 1e-10 && r2 < 1e-10, "{r1} {r2}");
        }
    }
}

/// Largest |q_perturbed - q_nonlinear| over [0, t_end] (all bodies), and the largest |q|.
fn elastic_difference(m: &Model, form: FirstOrderForm, scale: f64, t_end: f64) -> (f64, f64) {
    use flexmb_runtime::solution::{Options, Solution, SolutionKind};
    let opts = Options {
        control: Some(true),
        torque_scale: scale,
        first_order: Some(form),
    };
    let grid = output_grid(t_end, 0.005);
    let settings = Settings::new(IntegratorKind::Dp45, 1e-7, 1e-11, 0.0);
    let mut runs = Vec::new();
    for kind in [SolutionKind::Perturbed, SolutionKind::Nonlinear] {
        let mut sol = Solution::new(m, kind, &opts);
        let mut qs: Vec<Vec<f64>> = Vec::new();
        let obs = &sol.observer;
        integrate(
            sol.dynamics.as_mut(),
            sol.x0.as_slice(),
            &grid,
            &settings,
            &mut |_, x| {
                qs.push(obs.snapshot(x).iter().flat_map(|b| b.q.clone()).collect());
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        runs.push(qs);
    }
    let (mut diff, mut size): (f64, f64) = (0.0, 0.0);
    for (a, b) in runs[0].iter().zip(&runs[1]) {
        for (x, y) in a.iter().zip(b) {
            diff = diff.max((x - y).abs());
            size = size.max(y.abs());
        }
    }
    (diff, size)
}

#[test]
fn the_perturbation_error_is_second_order_in_the_torque() {
    // Torque scaled by 0.1 and 0.01 (over the first 2.5 s, across the switch at 2 s): the
    // free-joint first-order system is the linearization, so its error shrinks like the square
    // of the torque; the paper's form holds the joint angles and errs at first order.
    let m = model("three_beam");
    for form in [FirstOrderForm::FreeJoint, FirstOrderForm::Paper] {
        let (d1, s1) = elastic_difference(&m, form, 0.1, 2.5);
        let (d2, s2) = elastic_difference(&m, form, 0.01, 2.5);
        let ratio = d1 / d2;
        println!("{form:?}: torque x0.1: max |q_pert - q_nl| = {d1:.3e} m (|q| up to {s1:.3e}); x0.01: {d2:.3e} m (|q| up to {s2:.3e}); ratio {ratio:.1}");
        match form {
            FirstOrderForm::FreeJoint => assert!(ratio > 50.0, "free joint: ratio {ratio}"),
            FirstOrderForm::Paper => assert!(ratio > 5.0, "paper: ratio {ratio}"),
        }
    }
}

#[test]
fn perturbed_three_beam_outer_beams_have_the_same_elastic_coordinates() {
    use flexmb_runtime::solution::{Options, Solution, SolutionKind};
    let m = model("three_beam");
    let (b2, b3) = (
        m.body_index("beam2").unwrap(),
        m.body_index("beam3").unwrap(),
    );
    for form in [FirstOrderForm::Paper, FirstOrderForm::FreeJoint] {
        let opts = Options {
            first_order: Some(form),
            ..Default::default()
        };
        let mut sol = Solution::new(&m, SolutionKind::Perturbed, &opts);
        let obs = &sol.observer;
        let (mut worst, mut size): (f64, f64) = (0.0, 0.0);
        let grid = output_grid(3.0, 0.05);
        integrate(
            sol.dynamics.as_mut(),
            sol.x0.as_slice(),
            &grid,
            &Settings::new(IntegratorKind::Dp45, 1e-7, 1e-10, 0.0),
            &mut |_, x| {
                let s = obs.snapshot(x);
                for k in 0..3 {
                    worst = worst.max((s[b2].q[k] - s[b3].q[k]).abs());
                    size = size.max(s[b2].q[k].abs());
                }
                Ok(())
            },
        )
        .unwrap();
        println!("{form:?}: max |q_beam2 - q_beam3| = {worst:.3e} m (|q| up to {size:.3e} m)");
        assert!(size > 1e-2 && worst < 1e-9 * size.max(1.0), "{worst}");
    }
}

#[test]
fn eq_59_position_and_velocity_maps_are_the_derivatives_of_the_hinge_kinematics() {
    // U_q1 and V_q1 of (59) (with V~_q0 for the printed V~_p0), free-joint coordinates, against
    // central differences of the nonlinear R_q(x) and V_q(x) in every position direction.
    for name in ["three_beam", "hub_arm_3d"] {
        let m = model(name);
        let (t, x0) = zero_states(&m, &[1.3]).remove(0);
        let mut fo = FirstOrder::new(&m, FirstOrderForm::FreeJoint);
        fo.begin_segment(t - 1e-9, t + 1e-9);
        let z = fo.zero_data(t, x0.as_slice()).unwrap();
        let (pos, vel) = fo.free_maps(&z);
        let nl = Nonlinear::new(&m);
        let lay = nl.layout.clone();
        let (nb, np) = (lay.n_bodies, lay.n_pos());
        let mut xe = DVector::zeros(2 * np);
        xe.rows_mut(0, 3 + 3 * nb)
            .copy_from(&x0.rows(0, 3 + 3 * nb));
        xe.rows_mut(np, 3 + 3 * nb)
            .copy_from(&x0.rows(3 + 3 * nb, 3 + 3 * nb));
        let (mut eu, mut ev): (f64, f64) = (0.0, 0.0);
        for j in 0..np {
            // The direction in x of the first-order coordinate j (beta via D^-1, U via C^T).
            let mut dx = DVector::zeros(2 * np);
            let th = |b: usize| Vector3::new(xe[3 + 3 * b], xe[4 + 3 * b], xe[5 + 3 * b]);
            if (3..3 + 3 * nb).contains(&j) {
                let b = (j - 3) / 3;
                let mut e = Vector3::zeros();
                e[(j - 3) % 3] = 1.0;
                let d = angular_velocity_matrix(&th(b)).try_inverse().unwrap() * e;
                dx.rows_mut(3 + 3 * b, 3).copy_from(&d);
            } else if j < 3 {
                let mut e = Vector3::zeros();
                e[j] = 1.0;
                dx.rows_mut(0, 3)
                    .copy_from(&(direction_cosines(&th(0)).transpose() * e));
            } else {
                dx[j] = 1.0;
            }
            let h = 1e-6;
            let (kp, km) = (
                nl.kinematics((&xe + &dx * h).as_slice()),
                nl.kinematics((&xe - &dx * h).as_slice()),
            );
            for s in 0..nb {
                let c0 = direction_cosines(&th(s));
                let du = c0 * (kp.r[s] - km.r[s]) / (2.0 * h);
                let dv = (kp.v[s] - km.v[s]) / (2.0 * h);
                let u = pos[s].0.v.column(j);
                let v = vel[s].0.v.column(j);
                eu = eu.max((Vector3::new(u[0], u[1], u[2]) - du).norm());
                ev = ev.max((Vector3::new(v[0], v[1], v[2]) - dv).norm());
            }
        }
        println!("{name}: U_q1 map vs finite differences {eu:.2e}; V_q1 map {ev:.2e}");
        assert!(eu < 1e-8 && ev < 1e-8, "{eu} {ev}");
    }
}

#[test]
fn a_perturbed_run_that_outgrows_small_deflections_stops_with_a_clear_message() {
    // Twenty times the paper's torque: the first-order beams deflect by more than their length
    // within the first 2 s; the run must stop and say so, not return garbage.
    use flexmb_runtime::integrate::IntegrateError;
    use flexmb_runtime::solution::{Options, Solution, SolutionKind};
    let m = model("three_beam");
    let opts = Options {
        torque_scale: 20.0,
        ..Default::default()
    };
    let mut sol = Solution::new(&m, SolutionKind::Perturbed, &opts);
    let err = integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        &output_grid(2.0, 0.1),
        &Settings::new(IntegratorKind::Dp45, 1e-6, 1e-8, 0.0),
        &mut |_, _| Ok(()),
    )
    .unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, IntegrateError::Dynamics(_)), "{err:?}");
    assert!(
        msg.contains("larger than the beam")
            && msg.contains("--torque-scale")
            && msg.contains("t = "),
        "{msg}"
    );
}
