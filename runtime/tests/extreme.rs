//! Extreme cases: many turns without angle wrapping, the 1-2-3 angle
//! singularity reported instead of integrated through silently (reached, or stepped over), a
//! mass ratio of 1e4 between neighbours.

use flexmb_runtime::integrate::{integrate, output_grid, IntegrateError, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

fn spinner(omega: [f64; 3]) -> Model {
    spinner_at(omega, 0.0)
}

fn spinner_at(omega: [f64; 3], theta_3: f64) -> Model {
    let text = format!(
        r#"
[simulation]
t_end = 10.0
output_step = 0.1
[[body]]
name = "top"
kind = "rigid"
mass = 2.0
inertia_diag = [1.0, 1.0, 1.5]
initial = {{ omega = [{}, {}, {}], theta = [0.0, 0.0, {}] }}
"#,
        omega[0], omega[1], omega[2], theta_3
    );
    Model::from_str(&text, "spinner.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn sixteen_turns_do_not_wrap_the_angle() {
    // A free symmetric body spinning about its axis of symmetry: theta_3 = 10 t, 100 rad = 15.9
    // turns, continuous (no wrapping into [-pi, pi]).
    let m = spinner([0.0, 0.0, 10.0]);
    for kind in [SolutionKind::Zero, SolutionKind::Nonlinear] {
        let mut sol = Solution::new(&m, kind, &Options::default());
        let obs = &sol.observer;
        let grid = output_grid(10.0, 0.1);
        let mut worst: f64 = 0.0;
        integrate(
            sol.dynamics.as_mut(),
            sol.x0.as_slice(),
            &grid,
            &Settings::new(IntegratorKind::Dp45, 1e-10, 1e-12, 0.0),
            &mut |t, x| {
                worst = worst.max((obs.snapshot(x)[0].theta.z - 10.0 * t).abs());
                Ok(())
            },
        )
        .unwrap();
        println!("{kind:?}: max |theta_3 - 10 t| over 16 turns = {worst:.3e} rad");
        assert!(worst < 1e-8, "{worst}");
    }
}

#[test]
fn reaching_theta_2_of_90_deg_stops_with_a_clear_error() {
    // Spinning about body y with theta_3 = 1e-5: theta_2 climbs to within 1e-5 of pi/2 near
    // t = 1.57 s, where D_s of eq. (81) is singular and theta_1's rate -sin(theta_3) /
    // cos(theta_2) jumps; the run must stop there and say so.
    let m = spinner_at([0.0, 1.0, 0.0], 1e-5);
    for kind in [SolutionKind::Zero, SolutionKind::Nonlinear] {
        let mut sol = Solution::new(&m, kind, &Options::default());
        let err = integrate(
            sol.dynamics.as_mut(),
            sol.x0.as_slice(),
            &output_grid(3.0, 0.1),
            &Settings::new(IntegratorKind::Dp45, 1e-10, 1e-12, 0.0),
            &mut |_, _| Ok(()),
        )
        .unwrap_err();
        let msg = err.to_string();
        println!("{kind:?}: {msg}");
        let IntegrateError::Dynamics(d) = &err else {
            panic!("{err:?}")
        };
        assert!(d.t > 1.0 && d.t < 2.5, "{}", d.t);
        assert!(
            msg.contains("`top`") && msg.contains("theta.2") && msg.contains("90 deg"),
            "{msg}"
        );
    }
}

/// Spinning about body y with theta_3 = 0 exactly, theta_1's rate `-sin(theta_3) / cos(theta_2)`
/// is 0 on both sides of theta_2 = 90 deg: the right-hand side stays smooth, and the adaptive
/// steps (up to 1.45 s on this rigid body) step over the singularity without an evaluation
/// near it. The output samples (0.1 s) find theta_2 on the two sides of 90 deg, at 1.5 and
/// 1.6 s, and the run stops there with the body, the coordinate and the two samples, for each
/// method (RK4 at 0.05 s too) and solution.
#[test]
fn stepping_over_theta_2_of_90_deg_stops_at_the_output_sample_after_it() {
    let m = spinner_at([0.0, 1.0, 0.0], 0.0);
    for kind in [SolutionKind::Zero, SolutionKind::Nonlinear] {
        for (method, dt) in [
            (IntegratorKind::Dp45, 0.0),
            (IntegratorKind::Dop853, 0.0),
            (IntegratorKind::Rk4, 0.05),
        ] {
            let mut sol = Solution::new(&m, kind, &Options::default());
            let mut last = 0.0;
            let err = integrate(
                sol.dynamics.as_mut(),
                sol.x0.as_slice(),
                &output_grid(3.0, 0.1),
                &Settings::new(method, 1e-10, 1e-12, dt),
                &mut |t, _| {
                    last = t;
                    Ok(())
                },
            )
            .unwrap_err();
            let msg = err.to_string();
            println!("{kind:?} {method:?}: {msg}");
            let IntegrateError::Dynamics(d) = &err else {
                panic!("{err:?}")
            };
            // The first sample past pi/2 = 1.5708, not passed to the observer.
            assert!(
                (d.t - 1.6).abs() < 1e-9 && (last - 1.5).abs() < 1e-9,
                "{} {last}",
                d.t
            );
            assert!(
                msg.contains(
                    "body `top`: theta.2 went from 1.500000 rad at t = 1.500000 s to \
                              1.600000 rad at t = 1.600000 s, across +-90 deg"
                ),
                "{msg}"
            );
        }
    }
}

#[test]
fn a_mass_ratio_of_ten_thousand_between_neighbours_conserves_momentum() {
    // A 1e4 kg hub carrying a 1 kg flexible arm, both spinning: the nonlinear model keeps its
    // momenta to integration accuracy.
    let text = r#"
[simulation]
t_end = 5.0
output_step = 0.05
[[body]]
name = "hub"
kind = "rigid"
mass = 1e4
inertia_diag = [1e4, 1.2e4, 1.5e4]
initial = { omega = [0.01, -0.02, 0.05] }
[[body]]
name = "arm"
kind = "beam"
parent = "hub"
hinge = [1.0, 0.0, 0.2]
length = 2.0
area = 5e-4
iy = 2e-9
iz = 4e-9
density = 1000.0
youngs_modulus = 2e9
xi = [0.0, 1.0]
bending = ["y", "z"]
shape_functions = ["CF1", "CF2"]
initial = { omega = [0.3, 0.2, -0.4], q = [0.05, 0.0, -0.03, 0.0] }
"#;
    let m = Model::from_str(text, "ratio.toml").unwrap_or_else(|e| panic!("{e}"));
    let mut nl = Nonlinear::new(&m);
    let x0 = nl.initial_state(&m);
    let c0 = nl.center_of_mass(x0.as_slice());
    let (p0, h0) = nl.momenta(x0.as_slice(), &c0);
    let (t0, u0) = nl.energy(x0.as_slice());
    let probe = nl.clone();
    let (mut dh, mut dp, mut de): (f64, f64, f64) = (0.0, 0.0, 0.0);
    integrate(
        &mut nl,
        x0.as_slice(),
        &output_grid(5.0, 0.05),
        &Settings::new(IntegratorKind::Dop853, 1e-11, 1e-13, 0.0),
        &mut |_, x| {
            let c = probe.center_of_mass(x);
            let (p, h) = probe.momenta(x, &c);
            let (t, u) = probe.energy(x);
            dh = dh.max((h - h0).norm() / h0.norm());
            dp = dp.max((p - p0).norm() / p0.norm().max(1.0));
            de = de.max(((t + u) - (t0 + u0)).abs() / (t0 + u0));
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("mass ratio 1e4: relative drift of H {dh:.2e}, of P {dp:.2e}, of E {de:.2e}");
    assert!(dh < 1e-8 && dp < 1e-8 && de < 1e-8, "{dh} {dp} {de}");
}
