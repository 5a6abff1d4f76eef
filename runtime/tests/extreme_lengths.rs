//! Very short and very long beams: a 0.05 m and a 200 m cantilever vibrate at the
//! clamped frequency `lambda_1^2 sqrt(EI / (rho A L^4))`, and a free chain of a 200 m beam
//! carrying a 0.2 m beam (length ratio 1e3, mass ratio 2.5e8) conserves linear and angular
//! momentum and energy in the nonlinear solution, and momentum in the zero-order one.

use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use flexmb_runtime::zero_order::ZeroOrder;
use nalgebra::Vector3;
use std::f64::consts::PI;

fn cantilever(length: f64, diameter: f64) -> Model {
    let text = format!(
        r#"
[simulation]
t_end = 1.0
output_step = 0.01

[[body]]
name = "beam"
kind = "beam"
fixed = true
length = {length}
diameter = {diameter}
density = 2700.0
youngs_modulus = 7e10
xi = [0.0, 1.0]
bending = ["y"]
shape_functions = ["CF1", "CF2"]
initial = {{ q = [{}, 0.0] }}
"#,
        1e-4 * length
    );
    Model::from_str(&text, "cantilever.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn very_short_and_very_long_cantilevers_vibrate_at_the_clamped_frequency() {
    for (length, diameter) in [(0.05, 0.002), (200.0, 1.0)] {
        let m = cantilever(length, diameter);
        let (e, rho) = (7e10, 2700.0);
        let area = PI * diameter * diameter / 4.0;
        let i = PI * diameter.powi(4) / 64.0;
        let w1 = 1.875_104_068_711_961f64.powi(2) * (e * i / (rho * area * length.powi(4))).sqrt();
        let period = 2.0 * PI / w1;
        let mut sys = Nonlinear::new(&m);
        let x0 = sys.initial_state(&m);
        let q0 = sys.layout.q(0);
        // Three periods: q.1 = q0 cos(w1 t) exactly (CF1 is the first clamped mode).
        let grid = output_grid(3.0 * period, period / 200.0);
        let amp = 1e-4 * length;
        let mut err: f64 = 0.0;
        let st = integrate(
            &mut sys,
            x0.as_slice(),
            &grid,
            &Settings::new(IntegratorKind::Dop853, 1e-11, 1e-13 * amp, 0.0),
            &mut |t, x| {
                err = err.max((x[q0] - amp * (w1 * t).cos()).abs());
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{length} m: {e}"));
        println!(
            "cantilever {length} m: first clamped frequency {w1:.6e} rad/s; q.1 vs q0 cos(w1 t) \
             over 3 periods: {:.2e} of the amplitude ({} steps)",
            err / amp,
            st.steps
        );
        assert!(err < 1e-8 * amp, "{length}: {err}");
    }
}

#[test]
fn a_chain_of_a_200_m_and_a_0_2_m_beam_conserves_momentum_and_energy() {
    let text = r#"
[simulation]
t_end = 4.0
output_step = 0.05

[[body]]
name = "long"
kind = "beam"
length = 200.0
diameter = 1.0
density = 2700.0
youngs_modulus = 7e10
xi = [0.0, 1.0]
bending = ["y"]
shape_functions = ["CF1", "CF2"]
initial = { omega = [0.0, 0.0, 0.01], q = [0.5, 0.0] }

[[body]]
name = "short"
kind = "beam"
parent = "long"
hinge_xi = 1.0
length = 0.2
diameter = 0.002
density = 2700.0
youngs_modulus = 7e10
xi = [0.0, 1.0]
bending = ["y"]
shape_functions = ["CF1"]
initial = { omega = [0.0, 0.0, 0.5], q = [1e-5] }
"#;
    let m = Model::from_str(text, "long_short.toml").unwrap_or_else(|e| panic!("{e}"));
    let s = Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.0);
    let grid = output_grid(4.0, 0.05);

    // Nonlinear: P, H about the inertial origin, kinetic + strain energy.
    let mut sys = Nonlinear::new(&m);
    let probe = sys.clone();
    let x0 = sys.initial_state(&m);
    let o = Vector3::zeros();
    let (p0, h0) = probe.momenta(x0.as_slice(), &o);
    let e0 = {
        let (t, u) = probe.energy(x0.as_slice());
        t + u
    };
    let (mut dp, mut dh, mut de, mut swing) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    let (th_long, th_short) = (probe.layout.theta(0) + 2, probe.layout.theta(1) + 2);
    let st = integrate(&mut sys, x0.as_slice(), &grid, &s, &mut |_, x| {
        let (p, h) = probe.momenta(x, &o);
        let (t, u) = probe.energy(x);
        dp = dp.max((p - p0).norm());
        dh = dh.max((h - h0).norm());
        de = de.max((t + u - e0).abs());
        swing = swing.max((x[th_short] - x[th_long]).abs());
        Ok(())
    })
    .unwrap_or_else(|e| panic!("nonlinear: {e}"));
    println!(
        "200 m + 0.2 m chain, nonlinear over 4 s ({} steps): |dP| {:.2e} of {:.3e} kg m/s, |dH| \
         {:.2e} of {:.3e} kg m^2/s, |dE| {:.2e} of {:.3e} J; the short beam turns {swing:.2} rad \
         relative to the long one",
        st.steps,
        dp,
        p0.norm(),
        dh,
        h0.norm(),
        de,
        e0
    );
    assert!(dp < 1e-8 * p0.norm(), "{dp}");
    assert!(dh < 1e-8 * h0.norm(), "{dh}");
    assert!(de < 1e-8 * e0, "{de}");
    assert!(swing > 1.0, "{swing}");

    // Zero order: the same chain, rigid.
    let mut sol = Solution::new(&m, SolutionKind::Zero, &Options::default());
    let zero = ZeroOrder::new(&m);
    let z0 = sol.x0.clone();
    let (p0, h0) = (
        zero.linear_momentum(z0.as_slice()),
        zero.angular_momentum(z0.as_slice(), &o),
    );
    let (mut dp, mut dh) = (0.0_f64, 0.0_f64);
    integrate(
        sol.dynamics.as_mut(),
        z0.as_slice(),
        &grid,
        &s,
        &mut |_, x| {
            dp = dp.max((zero.linear_momentum(x) - p0).norm());
            dh = dh.max((zero.angular_momentum(x, &o) - h0).norm());
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("zero order: {e}"));
    println!(
        "  zero order: |dP| {dp:.2e} of {:.3e}, |dH| {dh:.2e} of {:.3e}",
        p0.norm(),
        h0.norm()
    );
    assert!(dp < 1e-8 * p0.norm(), "{dp}");
    assert!(dh < 1e-8 * h0.norm(), "{dh}");
}
