//! The no_std build of the generated three-beam scene against the generic path (the run-time
//! sized nonlinear model of flexmb-runtime): the right-hand side at the model's initial state,
//! 0.2 s of fixed-step RK4 against the runtime's RK4 on the generic model, and the order of the
//! fixed-step SDIRK2 on the scene.

use flexmb_embedded::three_beam::{N_ACT, N_X};
use flexmb_embedded::{rhs, step_rk4, step_sdirk2};
use flexmb_runtime::integrate::{integrate, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

const MODEL: &str = include_str!("../../models/three_beam.toml");
/// Torque of the maneuver while it is positive (t < 2 s) and the model's feedback gain, eq. (87).
const TAU: [f64; 1] = [100.0];
const GAIN: [f64; N_ACT] = [0.5; N_ACT];

fn generic() -> Solution {
    let model = Model::from_str(MODEL, "models/three_beam.toml").unwrap();
    assert!(model.control.enabled && model.torquers.len() == 1);
    Solution::new(&model, SolutionKind::Nonlinear, &Options::default())
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

#[test]
fn the_no_std_scene_agrees_with_the_generic_path() {
    let mut sol = generic();
    // A state away from rest: the initial one with the in-plane velocities and elastic
    // coordinates set (the planar scene holds R_z, theta_1, theta_2 and their rates at zero).
    let mut x: Vec<f64> = sol.x0.as_slice().to_vec();
    let n = x.len() / 2;
    let in_plane: Vec<usize> = [0, 1, 5, 8, 11].into_iter().chain(12..n).collect();
    for &i in &in_plane {
        x[n + i] += 0.05 * (1.0 + i as f64).sin();
        if i >= 12 {
            x[i] += 0.01 * (2.0 + i as f64).cos();
        }
    }
    let mut dx_generic = vec![0.0; x.len()];
    sol.dynamics.rhs(0.5, &x, &mut dx_generic).unwrap();
    let xa: [f64; N_X] = x.clone().try_into().unwrap();
    let mut dx = [0.0; N_X];
    rhs(&xa, &TAU, &GAIN, &mut dx).unwrap();
    let e = max_rel(&dx, &dx_generic);
    println!("rhs: largest difference {e:.2e} (relative to the largest entry)");
    assert!(e < 1e-9, "{e}");
}

#[test]
fn fixed_step_rk4_follows_the_generic_rk4_and_sdirk2_converges_at_order_two() {
    let mut sol = generic();
    let (h, t_end) = (1e-3, 0.2);
    let mut x: [f64; N_X] = sol.x0.as_slice().try_into().unwrap();
    let x0 = x;
    for _ in 0..200 {
        step_rk4(&mut x, &TAU, &GAIN, h).unwrap();
    }
    let settings = Settings::new(IntegratorKind::Rk4, 1e-8, 1e-10, h);
    let mut end = Vec::new();
    integrate(
        sol.dynamics.as_mut(),
        &x0,
        &[0.0, t_end],
        &settings,
        &mut |_, x| {
            end = x.to_vec();
            Ok(())
        },
    )
    .unwrap();
    let e = max_rel(&x, &end);
    println!("RK4 over {t_end} s: no_std vs generic {e:.2e}");
    assert!(e < 1e-9, "{e}");
    // SDIRK2 at 2h and h against the RK4 solution (error ~ h^2).
    let sdirk = |h: f64| {
        let mut y = x0;
        for _ in 0..(t_end / h).round() as usize {
            step_sdirk2(&mut y, &TAU, &GAIN, h).unwrap();
        }
        max_rel(&y, &x)
    };
    let (e2, e1) = (sdirk(1e-3), sdirk(5e-4));
    println!(
        "SDIRK2 errors {e2:.3e} (h = 1 ms), {e1:.3e} (h = 0.5 ms), ratio {:.2}",
        e2 / e1
    );
    assert!((3.5..4.5).contains(&(e2 / e1)), "{}", e2 / e1);
}
