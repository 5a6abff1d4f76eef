//! The full nonlinear model (eqs. 18-28, free hinges) checked against independent references:
//! a pointwise quadrature of d'Alembert's principle, the zero-order solution (no shape
//! functions), conservation of energy and momentum, the energy balance with inputs, the
//! cantilever's natural frequencies and the symmetry of the three-beam example.

mod common;

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::integrals::Integrals;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::{BodyKind, Model};
use flexmb_runtime::nonlinear::{nu_vector, Nonlinear, Substructure};
use flexmb_runtime::shape::ShapeValues;
use flexmb_runtime::zero_order::ZeroOrder;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

fn model(name: &str) -> Model {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
    fn vec3(&mut self, s: f64) -> Vector3<f64> {
        Vector3::new(self.next() * s, self.next() * s, self.next() * s)
    }
    fn vec(&mut self, n: usize, s: f64) -> Vec<f64> {
        (0..n).map(|_| self.next() * s).collect()
    }
}

fn run(
    sys: &mut Nonlinear,
    x0: &DVector<f64>,
    t_end: f64,
    step: f64,
    rtol: f64,
) -> (Vec<f64>, Vec<DVector<f64>>, Stats) {
    run_tol(sys, x0, t_end, step, rtol, rtol * 1e-2)
}

fn run_tol(
    sys: &mut Nonlinear,
    x0: &DVector<f64>,
    t_end: f64,
    step: f64,
    rtol: f64,
    atol: f64,
) -> (Vec<f64>, Vec<DVector<f64>>, Stats) {
    let grid = output_grid(t_end, step);
    let mut xs = Vec::new();
    let st = integrate(
        sys,
        x0.as_slice(),
        &grid,
        &Settings::new(IntegratorKind::Dop853, rtol, atol, 0.0),
        &mut |_, x| {
            xs.push(DVector::from_column_slice(x));
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (grid, xs, st)
}

#[test]
fn substructure_equations_equal_a_pointwise_quadrature_of_dalembert() {
    // A beam bending in y and z (two functions each, a symmetric centre-origin layout so that
    // every integral is non-trivial), at a random state and random accelerations:
    // Mass(q) nu_dot - rhs must equal  [int a dm ; int (r+u) x a dm ; int Phi^T a dm + K q]
    // with a = V_dot + w x V + w_dot x (r+u) + w x (w x (r+u)) + 2 w x Phi p + Phi p_dot.
    let text = common::BEAM_YZ;
    let m = Model::from_str(text, "inline.toml").unwrap_or_else(|e| panic!("{e}"));
    let ig = Integrals::of_body(&m.bodies[0]);
    let BodyKind::Beam(beam) = &m.bodies[0].kind else {
        unreachable!()
    };
    let basis = ig.basis.clone().unwrap();
    let n = ig.n_q;
    let sub = Substructure::new(ig.clone());
    let mut g = Lcg(7);
    for _ in 0..5 {
        let (v, w, vd, wd) = (g.vec3(2.0), g.vec3(1.5), g.vec3(3.0), g.vec3(2.0));
        let (q, p, pd) = (g.vec(n, 0.3), g.vec(n, 1.0), g.vec(n, 2.0));
        let inr = sub.inertia(&q);
        let mut mass = DMatrix::zeros(6 + n, 6 + n);
        sub.mass_matrix_inplace(&inr, &mut mass);
        let mut rhs = DVector::zeros(6 + n);
        sub.rhs_inplace(&inr, &v, &w, &q, &p, &mut rhs);
        let mut nud = nu_vector(&vd, &wd, &pd);
        let lhs = &mass * &nud - &rhs;
        // Direct: composite Gauss-Legendre over the beam, centreline plus rotary inertia.
        let mut direct = DVector::zeros(6 + n);
        let rule = basis.rule();
        let mut vals: ShapeValues = basis.eval(0.0);
        let mut phi = DMatrix::zeros(3, n);
        let dm = beam.density * beam.area * beam.length;
        let (qv, pv, pdv) = (
            DVector::from_column_slice(&q),
            DVector::from_column_slice(&p),
            DVector::from_column_slice(&pd),
        );
        rule.for_each(|xi, wq| {
            basis.phi_inplace(xi, &mut vals, &mut phi);
            let to3 = |d: DVector<f64>| Vector3::new(d[0], d[1], d[2]);
            let u = to3(&phi * &qv);
            let up = to3(&phi * &pv);
            let upd = to3(&phi * &pdv);
            let rp = Vector3::new(beam.length * xi, 0.0, 0.0) + u;
            let a = vd
                + w.cross(&v)
                + wd.cross(&rp)
                + w.cross(&w.cross(&rp))
                + 2.0 * w.cross(&up)
                + upd;
            let wt = wq * dm;
            let mut lin = direct.fixed_rows_mut::<3>(0);
            lin += a * wt;
            let mut ang = direct.fixed_rows_mut::<3>(3);
            ang += rp.cross(&a) * wt;
            let mut el = direct.rows_mut(6, n);
            el += phi.tr_mul(&DVector::from_column_slice(a.as_slice())) * wt;
        });
        let jr = Matrix3::from_diagonal(&Vector3::new(beam.iy + beam.iz, beam.iy, beam.iz))
            * (beam.density * beam.length);
        let mut ang = direct.fixed_rows_mut::<3>(3);
        ang += jr * wd + w.cross(&(jr * w));
        let mut el = direct.rows_mut(6, n);
        el += &ig.k_q * &qv;
        let diff = (&lhs - &direct).amax() / direct.amax();
        println!("Mass nu_dot - rhs vs pointwise d'Alembert: {diff:.3e} relative");
        assert!(diff < 1e-12, "{diff}\n{lhs}\n{direct}");
        nud.fill(0.0);
    }
}

fn strip_shapes(m: &mut Model) {
    for b in &mut m.bodies {
        if let BodyKind::Beam(bm) = &mut b.kind {
            bm.shapes.functions.clear();
        }
        b.initial.q.clear();
        b.initial.p.clear();
    }
}

#[test]
fn without_shape_functions_the_nonlinear_model_is_the_zero_order_one() {
    for name in ["three_beam", "hub_arm_3d"] {
        let mut m = model(name);
        strip_shapes(&mut m);
        let mut nl = Nonlinear::new(&m);
        let x0 = nl.initial_state(&m);
        let (_, xs, _) = run(&mut nl, &x0, m.simulation.t_end, 0.5, 1e-10);
        let zo = ZeroOrder::new(&m);
        let mut zsys = zo.clone();
        let grid = output_grid(m.simulation.t_end, 0.5);
        let mut zs = Vec::new();
        integrate(
            &mut zsys,
            ZeroOrder::initial_state(&m).as_slice(),
            &grid,
            &Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.0),
            &mut |_, x| {
                zs.push(zo.body_states(x));
                Ok(())
            },
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for (x, z) in xs.iter().zip(&zs) {
            for (a, b) in nl.body_states(x.as_slice()).iter().zip(z) {
                worst = worst
                    .max((a.r - b.r).norm())
                    .max((a.c - b.c).norm())
                    .max((a.omega - b.omega).norm());
            }
        }
        println!("{name}: nonlinear (no shape functions) vs zero order: {worst:.3e}");
        assert!(worst < 1e-7, "{name}: {worst}");
    }
}

/// The three-beam model, free of inputs, with an initial deflection and spin.
fn free_three_beam() -> (Model, Nonlinear, DVector<f64>) {
    let mut m = model("three_beam");
    m.torquers.clear();
    m.control.enabled = false;
    let b2 = m.body_index("beam2").unwrap();
    let b1 = m.body_index("beam1").unwrap();
    m.bodies[b2].initial.q = vec![0.3, -0.05, 0.01];
    m.bodies[b1].initial.q = vec![0.02, 0.0, -0.01, 0.0];
    m.bodies[b1].initial.omega = Vector3::new(0.0, 0.0, 0.1);
    let nl = Nonlinear::new(&m);
    let x0 = nl.initial_state(&m);
    (m, nl, x0)
}

#[test]
fn free_motion_conserves_energy_and_momentum_over_20_s() {
    free_motion_conserves_energy_and_momentum(20.0);
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn free_motion_conserves_energy_and_momentum_over_100_s() {
    free_motion_conserves_energy_and_momentum(100.0);
}

/// The free three-beam scene over `t_end`: energy, linear and angular momentum conserved to
/// the integrator's tolerance.
fn free_motion_conserves_energy_and_momentum(t_end: f64) {
    let (_, mut nl, x0) = free_three_beam();
    // NOTE: the highest mode of the discretized scene is about 320 rad/s, 5000 periods in 100 s:
    // DOP853 (8th order) at rtol 1e-10 does it in far fewer steps than Dormand-Prince 5(4).
    let rtol = 1e-10;
    let grid = output_grid(t_end, 0.5);
    let mut xs = Vec::new();
    let st = integrate(
        &mut nl,
        x0.as_slice(),
        &grid,
        &Settings::new(IntegratorKind::Dop853, rtol, rtol * 1e-2, 0.0),
        &mut |_, x| {
            xs.push(DVector::from_column_slice(x));
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let e = |x: &DVector<f64>| {
        let (t, u) = nl.energy(x.as_slice());
        t + u
    };
    let e0 = e(&xs[0]);
    let c0 = nl.center_of_mass(xs[0].as_slice());
    let (p0, h0) = nl.momenta(xs[0].as_slice(), &c0);
    let (mut de, mut dh, mut dp): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut qmax: f64 = 0.0;
    for x in &xs {
        de = de.max((e(x) - e0).abs());
        let c = nl.center_of_mass(x.as_slice());
        let (p, h) = nl.momenta(x.as_slice(), &c);
        dh = dh.max((h - h0).norm());
        dp = dp.max((p - p0).norm());
        qmax = qmax.max(x[nl.layout.q(1)].abs());
    }
    println!("{} steps; |dE| {de:.3e} of {e0:.4} J, |dH| {dh:.3e} of {:.4}, |dP| {dp:.3e}; max |q| {qmax:.3}", st.steps, h0.norm());
    assert!(de < 1e3 * rtol * e0, "{de}");
    assert!(dh < 1e2 * rtol * h0.norm(), "{dh}");
    assert!(dp < 1e-7, "{dp}");
}

#[test]
fn with_the_maneuver_torque_angular_momentum_follows_the_impulse() {
    let mut m = model("three_beam");
    m.control.enabled = false;
    let mut nl = Nonlinear::new(&m);
    let x0 = nl.initial_state(&m);
    let (grid, xs, _) = run(&mut nl, &x0, 10.0, 0.05, 1e-10);
    let prof = &m.torquers[0].profile;
    let mut worst: f64 = 0.0;
    for (t, x) in grid.iter().zip(&xs) {
        let c = nl.center_of_mass(x.as_slice());
        let (p, h) = nl.momenta(x.as_slice(), &c);
        worst = worst
            .max((h - Vector3::new(0.0, 0.0, prof.integral(*t))).norm())
            .max(p.norm());
    }
    println!("max |H_cm - impulse|, |P|: {worst:.3e} (peak impulse 200 N m s)");
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn with_torque_and_control_energy_changes_at_the_power_of_the_inputs() {
    for (torque, control) in [(true, false), (false, true), (true, true)] {
        energy_balance(torque, control, false);
    }
}

#[test]
fn with_structural_damping_energy_falls_at_the_damping_power() {
    // Free (no input), then with the maneuver torque and the feedback.
    energy_balance(false, false, true);
    energy_balance(true, true, true);
}

fn energy_balance(torque: bool, control: bool, damped: bool) {
    let mut m = model("three_beam");
    m.control.enabled = control;
    if damped {
        for b in &mut m.bodies {
            if let BodyKind::Beam(beam) = &mut b.kind {
                beam.damping_ratio = (0..beam.n_q()).map(|k| 0.01 * (k + 1) as f64).collect();
            }
        }
    }
    if !torque {
        m.torquers.clear();
        let b2 = m.body_index("beam2").unwrap();
        m.bodies[b2].initial.q = vec![0.3, -0.05, 0.01];
    }
    let nl = Nonlinear::new(&m);
    let ys = common::states_with_work(&nl, nl.initial_state(&m).as_slice(), 10.0);
    let n = nl.dim();
    let e = |x: &[f64]| {
        let (t, u) = nl.energy(x);
        t + u
    };
    let e0 = e(&ys[0][..n]);
    let (mut worst, mut peak, mut work_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for y in &ys {
        let ei = e(&y[..n]);
        peak = peak.max(ei);
        work_max = work_max.max(y[n].abs());
        worst = worst.max((ei - e0 - y[n]).abs());
    }
    println!("torque {torque}, control {control}, damped {damped}: max |E - E0 - int (P - D) dt| = {worst:.3e} J (peak E {peak:.3} J, |work| up to {work_max:.3} J)");
    assert!(work_max > 1e-3, "the inputs should do work");
    assert!(worst < 1e-7 * peak.max(e0), "{worst}");
}

fn cantilever(control: bool) -> (Model, Nonlinear, DVector<f64>) {
    cantilever_with(control, "")
}

/// The clamped cantilever, with `extra` lines in its `[[body]]` table.
fn cantilever_with(control: bool, extra: &str) -> (Model, Nonlinear, DVector<f64>) {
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
shape_functions = ["CF1", "CF2", "CF3"]
initial = {{ q = [0.05, 0.01, 0.002] }}
{extra}
[[actuator]]
name = "tip"
body = "arm"
at_xi = 1.0
direction = [0.0, 1.0, 0.0]
[control]
law = "direct_velocity_feedback"
gain = 0.5
enabled = {control}
"#
    );
    let m = Model::from_str(&text, "cantilever.toml").unwrap_or_else(|e| panic!("{e}"));
    let nl = Nonlinear::new(&m);
    let x0 = nl.initial_state(&m);
    (m, nl, x0)
}

#[test]
fn a_clamped_beam_vibrates_at_its_natural_frequencies() {
    let (m, mut nl, x0) = cantilever(false);
    let BodyKind::Beam(b) = &m.bodies[0].kind else {
        unreachable!()
    };
    let ei = b.youngs_modulus * b.iz;
    let base = (ei / (b.density * b.area * b.length.powi(4))).sqrt();
    let lambdas = [1.87510406871196, 4.69409113297418, 7.85475743823761];
    let (grid, xs, _) = run(&mut nl, &x0, 10.0, 0.01, 1e-11);
    let q0 = nl.layout.q(0);
    let mut worst: f64 = 0.0;
    for (t, x) in grid.iter().zip(&xs) {
        for (k, l) in lambdas.iter().enumerate() {
            let exact = x0[q0 + k] * (l * l * base * t).cos();
            worst = worst.max((x[q0 + k] - exact).abs());
        }
    }
    println!(
        "cantilever: first frequency {:.6} rad/s; max |q_k - q_k0 cos(w_k t)| = {worst:.3e} m",
        lambdas[0].powi(2) * base
    );
    assert!(worst < 1e-8, "{worst}");
}

#[test]
fn a_damped_clamped_beam_decays_at_its_modal_ratios() {
    // The clamped-free functions are the cantilever's modes, so each coordinate is a damped
    // oscillator: q_k = q_k0 e^(-zeta w t) (cos w_d t + zeta / sqrt(1 - zeta^2) sin w_d t),
    // w_d = w sqrt(1 - zeta^2), with w from the closed-form roots of cos l cosh l = -1.
    let zetas: [f64; 3] = [0.01, 0.03, 0.2];
    let (m, mut nl, x0) = cantilever_with(false, "damping_ratio = [0.01, 0.03, 0.2]");
    let BodyKind::Beam(b) = &m.bodies[0].kind else {
        unreachable!()
    };
    let base = (b.youngs_modulus * b.iz / (b.density * b.area * b.length.powi(4))).sqrt();
    let lambdas = [1.87510406871196, 4.69409113297418, 7.85475743823761];
    let (grid, xs, _) = run(&mut nl, &x0, 10.0, 0.01, 1e-11);
    let q0 = nl.layout.q(0);
    let mut worst: f64 = 0.0;
    for (t, x) in grid.iter().zip(&xs) {
        for (k, (l, z)) in lambdas.iter().zip(zetas).enumerate() {
            let w = l * l * base;
            let wd = w * (1.0 - z * z).sqrt();
            let exact = x0[q0 + k]
                * (-z * w * t).exp()
                * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin());
            worst = worst.max((x[q0 + k] - exact).abs());
        }
    }
    let last = &xs[xs.len() - 1];
    println!(
        "damped cantilever: max |q_k - closed form| = {worst:.3e} m; q_1 {:.4e} -> {:.4e} m",
        x0[q0], last[q0]
    );
    assert!(worst < 1e-8, "{worst}");
    // The first mode has lost what e^(-zeta w t) says (and not nothing).
    assert!(last[q0].abs() < 0.5 * x0[q0].abs());
}

#[test]
fn velocity_feedback_on_a_clamped_beam_damps_and_never_adds_energy() {
    let (_, mut nl, x0) = cantilever(true);
    let (_, xs, _) = run(&mut nl, &x0, 10.0, 0.01, 1e-11);
    let e: Vec<f64> = xs
        .iter()
        .map(|x| {
            let (t, u) = nl.energy(x.as_slice());
            t + u
        })
        .collect();
    let rises = e.windows(2).map(|w| w[1] - w[0]).fold(f64::MIN, f64::max);
    println!("DVF on a cantilever: E {:.4e} -> {:.4e} J in 10 s; largest rise between samples {rises:.3e} J", e[0], e[e.len() - 1]);
    assert!(rises <= 1e-12 * e[0], "{rises}");
    assert!(e[e.len() - 1] < 0.9 * e[0]);
    // And the power of the actuator is never positive.
    for x in &xs {
        assert!(nl.input_power(0.0, x.as_slice()) <= 1e-15);
    }
}

#[test]
fn three_beam_outer_beams_have_the_same_elastic_coordinates() {
    for control in [false, true] {
        let mut m = model("three_beam");
        m.control.enabled = control;
        let mut nl = Nonlinear::new(&m);
        let x0 = nl.initial_state(&m);
        let (_, xs, _) = run(&mut nl, &x0, 10.0, 0.05, 1e-10);
        let (b2, b3) = (
            m.body_index("beam2").unwrap(),
            m.body_index("beam3").unwrap(),
        );
        let (mut worst, mut size): (f64, f64) = (0.0, 0.0);
        for x in &xs {
            let s = nl.body_states(x.as_slice());
            for k in 0..3 {
                worst = worst.max((s[b2].q[k] - s[b3].q[k]).abs());
                size = size.max(s[b2].q[k].abs());
            }
        }
        println!(
            "control {control}: max |q_beam2 - q_beam3| = {worst:.3e} m (max |q| {size:.3e} m)"
        );
        assert!(size > 1e-3);
        assert!(worst < 1e-9 * size.max(1.0), "{worst}");
    }
}
