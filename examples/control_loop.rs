//! A fixed-step control loop on the generated three-beam scene (`models/three_beam.toml`), the
//! way an embedded controller would run it: RK4 on `[f64; N_X]` arrays, no heap in the loop, a
//! 1 kHz sample rate with the inputs held over each step.
//!
//! - Sensors read the state: beam1's attitude angle `theta_3` and rate `omega_z`, and the
//!   elastic coordinates of beam2 (its tip deflection).
//! - Actuators are written through the generated function's inputs: the maneuver torque `tau`
//!   (a saturated PD slew of beam1's body axes to 0.5 rad; a demonstration of the loop, not a
//!   tuned controller: with free hinges and pinned shape functions the body-axes angle is not
//!   the whole attitude of beam1) and the direct velocity feedback gains `gain` of
//!   eq. (87) (the model's gains, switched on at t = 1 s).
//!
//! ```sh
//! cargo run --release --example control_loop
//! ```

use flexmb::generated::three_beam as scene;
use flexmb_core::fixed_step::rk4_step;
use flexmb_runtime::control::Feedback;
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use scene::{N_ACT, N_FREE, N_POS, N_TAU, N_TRI, N_X};

/// Working memory of the generated function (sized at compile time).
struct Work {
    kin: [f64; N_POS],
    mass: [f64; N_TRI],
    rhs: [f64; N_FREE],
}

/// `dx = f(x, tau, gain)`: the generated eqs. (18)-(28), then their generated LDL^T solve.
fn rhs(
    w: &mut Work,
    x: &[f64; N_X],
    tau: &[f64; N_TAU],
    gain: &[f64; N_ACT],
    dx: &mut [f64; N_X],
) -> Result<(), usize> {
    // Direct velocity feedback (87) on the generated collocated sensors: u_i = -g_i y_i.
    let mut force = [0.0; N_ACT];
    scene::eq87_velocity_sensors(&x[N_X - scene::N_Q..], &scene::NONLINEAR_PARAMS, &mut force);
    for (u, g) in force.iter_mut().zip(gain) {
        *u *= -g;
    }
    scene::eqs18_19_nonlinear(
        x,
        tau,
        &force,
        &scene::NONLINEAR_PARAMS,
        &mut w.kin,
        &mut w.mass,
        &mut w.rhs,
    );
    scene::ldlt_solve_nonlinear(&mut w.mass, &mut w.rhs)?;
    dx[..N_POS].copy_from_slice(&w.kin);
    dx[N_POS..].fill(0.0);
    for (k, &i) in scene::FREE_NONLINEAR.iter().enumerate() {
        dx[N_POS + i] = w.rhs[k];
    }
    Ok(())
}

fn main() {
    // Setup (may allocate): the model the scene was generated from, its initial state and gains.
    let model = Model::from_str(scene::MODEL_TEXT, scene::SOURCE).expect("shipped model");
    let nl = Nonlinear::new(&model);
    let lay = &nl.layout;
    let mut x = [0.0; N_X];
    x.copy_from_slice(nl.initial_state(&model).as_slice());
    let gains = Feedback::from_model(&model).gains;
    // Sensor addresses in the state.
    let theta3 = lay.theta(0) + 2;
    let omega_z = N_POS + lay.v_omega(0) + 2;
    let beam2 = model.bodies.iter().position(|b| b.name == "beam2").unwrap();
    let q2 = lay.q(beam2);
    let n_q2 = lay.n_q[beam2];

    let (h, t_end, target): (f64, f64, f64) = (1e-3, 20.0, 0.5);
    let (kp, kd, limit) = (60.0, 300.0, 100.0);
    let mut w = Work {
        kin: [0.0; N_POS],
        mass: [0.0; N_TRI],
        rhs: [0.0; N_FREE],
    };
    let (mut tau, mut gain) = ([0.0; N_TAU], [0.0; N_ACT]);
    let steps = (t_end / h).round() as usize;
    println!("    t     theta_3   omega_z     tau   beam2 q (m)");
    let start = std::time::Instant::now();
    for k in 0..=steps {
        let t = k as f64 * h;
        // Sensor reads.
        let (th, om) = (x[theta3], x[omega_z]);
        let q_norm = x[q2..q2 + n_q2].iter().map(|q| q * q).sum::<f64>().sqrt();
        // Actuator writes: the slew torque and the vibration-suppression gains.
        tau[0] = (kp * (target - th) - kd * om).clamp(-limit, limit);
        for (g, &model_gain) in gain.iter_mut().zip(&gains) {
            *g = if t >= 1.0 { model_gain } else { 0.0 };
        }
        if k % 2000 == 0 {
            println!("{t:6.2}  {th:9.5}  {om:8.5}  {:7.2}  {q_norm:.3e}", tau[0]);
        }
        if k == steps {
            break;
        }
        // One classical Runge-Kutta step (flexmb-core, no heap) with the inputs held.
        let mut f = |_t: f64, x: &[f64; N_X], dx: &mut [f64; N_X]| rhs(&mut w, x, &tau, &gain, dx);
        if let Err(e) = rk4_step(&mut f, t, &mut x, h) {
            eprintln!("t = {t}: the mass matrix is not positive definite ({e:?})");
            std::process::exit(1);
        }
        if !x.iter().all(|v| v.is_finite()) {
            eprintln!("t = {t}: the state is not finite");
            std::process::exit(1);
        }
    }
    let wall = start.elapsed();
    println!(
        "{steps} RK4 steps of {h} s ({t_end:.1} s simulated) in {:.1} ms wall time; \
         theta_3 - target = {:.2e} rad",
        wall.as_secs_f64() * 1e3,
        x[theta3] - target
    );
    if (x[theta3] - target).abs() > 0.05 {
        eprintln!("the slew did not settle near its target");
        std::process::exit(1);
    }
}
