//! flexmb-embedded: the generated three-beam scene (`models/three_beam.toml`, nonlinear
//! equations 18-28) built with `#![no_std]`, stepped by the fixed-step integrators of
//! `flexmb-core` on `[f64; N_X]` arrays, with no heap. It is the build that shows the generated
//! code and the core it calls need neither std nor an allocator (`.ci/run` builds it alone:
//! `cargo build --release -p flexmb-embedded`, so that no std feature of another package reaches
//! `flexmb-core`); a controller on a microcontroller would use it the same way.
//!
//! Inputs are held over a step: `tau` (torquer torques, N m) and `gain` (the feedback gains of
//! eq. 87, N s/m). The generated function takes the actuator forces; [`rhs`] closes the direct
//! velocity feedback `u_i = -gain_i y_i` on the generated sensors `eq87_velocity_sensors`.

#![no_std]

use flexmb_core::fixed_step::{rk4_step, Sdirk2, StepError};

/// The std-free part of the generated module of `models/three_beam.toml` (see build.rs).
#[allow(
    clippy::all,
    clippy::pedantic,
    unused_variables,
    unused_mut,
    non_snake_case
)]
pub mod three_beam {
    include!(concat!(env!("OUT_DIR"), "/three_beam_eqs.rs"));
}

use three_beam::{N_ACT, N_FREE, N_POS, N_Q, N_TAU, N_TRI, N_X};

/// `dx = f(x)` of the nonlinear three-beam scene: the generated eqs. (18)-(28), their
/// generated LDL^T solve, and the locked velocities' zero accelerations. `Err(i)`: the mass
/// matrix is not positive definite (pivot `i`).
pub fn rhs(
    x: &[f64; N_X],
    tau: &[f64; N_TAU],
    gain: &[f64; N_ACT],
    dx: &mut [f64; N_X],
) -> Result<(), usize> {
    let (mut kin, mut mass, mut acc) = ([0.0; N_POS], [0.0; N_TRI], [0.0; N_FREE]);
    let mut force = [0.0; N_ACT];
    three_beam::eq87_velocity_sensors(&x[N_X - N_Q..], &three_beam::NONLINEAR_PARAMS, &mut force);
    for (u, g) in force.iter_mut().zip(gain) {
        *u *= -g;
    }
    three_beam::eqs18_19_nonlinear(
        x,
        tau,
        &force,
        &three_beam::NONLINEAR_PARAMS,
        &mut kin,
        &mut mass,
        &mut acc,
    );
    three_beam::ldlt_solve_nonlinear(&mut mass, &mut acc)?;
    dx[..N_POS].copy_from_slice(&kin);
    dx[N_POS..].fill(0.0);
    for (k, &i) in three_beam::FREE_NONLINEAR.iter().enumerate() {
        dx[N_POS + i] = acc[k];
    }
    Ok(())
}

/// One RK4 step of length `h` with the inputs held.
pub fn step_rk4(
    x: &mut [f64; N_X],
    tau: &[f64; N_TAU],
    gain: &[f64; N_ACT],
    h: f64,
) -> Result<(), StepError<usize>> {
    rk4_step(&mut |_t, x, dx| rhs(x, tau, gain, dx), 0.0, x, h)
}

/// One step of the L-stable SDIRK2 of `flexmb-core` (finite-difference Jacobian, Newton on
/// fixed arrays) of length `h` with the inputs held; returns the right-hand sides it took.
pub fn step_sdirk2(
    x: &mut [f64; N_X],
    tau: &[f64; N_TAU],
    gain: &[f64; N_ACT],
    h: f64,
) -> Result<usize, StepError<usize>> {
    Sdirk2::default().step(&mut |_t, x, dx| rhs(x, tau, gain, dx), 0.0, x, h)
}
