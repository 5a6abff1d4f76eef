//! The [`Dynamics`] trait: a first-order system `x_dot = f(t, x)` that every path implements
//! (the generic, run-time sized path of this crate and, later, the generated fixed-size one), so
//! that integrators, checks and benchmarks are written once.

use std::fmt;

/// Why a right-hand side could not be evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicsError {
    /// Time of the failed evaluation (s).
    pub t: f64,
    /// What failed, naming the body and coordinate.
    pub message: String,
}

impl fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at t = {:.6} s: {}", self.t, self.message)
    }
}

impl std::error::Error for DynamicsError {}

/// A first-order ODE system. Hot methods take `&mut self` so that an implementor can keep its
/// working memory (sized once from the model) inside and evaluate without allocating.
pub trait Dynamics {
    /// Dimension of the state.
    fn dim(&self) -> usize;

    /// `dx = f(t, x)`.
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError>;

    /// Called by the integrator before it steps over `[t_start, t_end]`, an interval with no
    /// breakpoint inside: inputs should be evaluated on the piece of that interval, so that a step
    /// starting exactly at a switch sees the value after it.
    fn begin_segment(&mut self, _t_start: f64, _t_end: f64) {}

    /// Times in the run at which the inputs jump (torque switches): integrator steps end there.
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }

    /// The Jacobian `df/dx` at `(t, x)` into `jac` (row-major, `jac[i * n + j] = df_i / dx_j`,
    /// `n = dim()`). Returns `Ok(false)` when the system does not provide one (the default): the
    /// implicit integrators then form it by finite differences of [`Dynamics::rhs`].
    fn jacobian(&mut self, _t: f64, _x: &[f64], _jac: &mut [f64]) -> Result<bool, DynamicsError> {
        Ok(false)
    }

    /// A human name for state component `i` (e.g. `beam2.omega.z`), for error messages.
    fn state_name(&self, i: usize) -> String {
        format!("x[{i}]")
    }
}
