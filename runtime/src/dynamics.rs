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
        write!(f, "at t = {} s: {}", Seconds(self.t), self.message)
    }
}

/// A time in a message (s): six decimals, as `{:.6}`, while that stays short, and from 1e9 s on
/// six in exponent form (`{:.6}` of the end time of an absurd run, 5e158 s, is 166 digits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seconds(pub f64);

impl fmt::Display for Seconds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.abs() < 1e9 || !self.0.is_finite() {
            write!(f, "{:.6}", self.0)
        } else {
            write!(f, "{:.6e}", self.0)
        }
    }
}

impl std::error::Error for DynamicsError {}

/// How a Jacobian `df/dx` was formed (what [`Dynamics::jacobian_kind`] reports and the run
/// statistics print).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JacobianKind {
    /// The generated scene's own (CasADi's `eqs18_19_jacobian`).
    Generated,
    /// The generic path's (the nonlinear and the perturbed solutions), by forward-mode automatic
    /// differentiation on dual numbers.
    DualNumbers,
    /// Forward differences of [`Dynamics::rhs`], formed by the integrator.
    FiniteDifferences,
}

impl fmt::Display for JacobianKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JacobianKind::Generated => write!(f, "exact (generated)"),
            JacobianKind::DualNumbers => write!(f, "exact (dual numbers)"),
            JacobianKind::FiniteDifferences => write!(f, "finite differences"),
        }
    }
}

/// A system with its Jacobian hidden: the implicit integrators form it by finite differences
/// (to compare an exact Jacobian's effect against them).
pub struct WithoutJacobian(pub Box<dyn Dynamics>);

impl Dynamics for WithoutJacobian {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        self.0.rhs(t, x, dx)
    }
    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.0.begin_segment(t_start, t_end)
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.0.breakpoints()
    }
    fn state_name(&self, i: usize) -> String {
        self.0.state_name(i)
    }
    fn attitude_angles(&self) -> Vec<(String, usize)> {
        self.0.attitude_angles()
    }
}

/// The Jacobian of `d` at `(t, x)` by Richardson-extrapolated central differences (steps
/// `h0 (1 + |x_j|)` and half that; error of order `h^4` plus rounding over `h`), row-major: the
/// independent reference the exact Jacobians are checked against (`runtime/tests/jacobian.rs`).
pub fn richardson_jacobian(
    d: &mut dyn Dynamics,
    t: f64,
    x: &[f64],
    h0: f64,
) -> Result<Vec<f64>, DynamicsError> {
    let n = x.len();
    let mut jac = vec![0.0; n * n];
    let (mut xp, mut fa, mut fb) = (x.to_vec(), vec![0.0; n], vec![0.0; n]);
    let mut col = |j: usize, h: f64| -> Result<Vec<f64>, DynamicsError> {
        xp[j] = x[j] + h;
        d.rhs(t, &xp, &mut fa)?;
        xp[j] = x[j] - h;
        d.rhs(t, &xp, &mut fb)?;
        xp[j] = x[j];
        Ok(fa
            .iter()
            .zip(&fb)
            .map(|(u, v)| (u - v) / (2.0 * h))
            .collect())
    };
    for j in 0..n {
        let h = h0 * (1.0 + x[j].abs());
        let (c1, c2) = (col(j, h)?, col(j, h / 2.0)?);
        for i in 0..n {
            jac[i * n + j] = (4.0 * c2[i] - c1[i]) / 3.0;
        }
    }
    Ok(jac)
}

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

    /// How [`Dynamics::jacobian`] forms the Jacobian when it returns `Ok(true)`. The default
    /// is [`JacobianKind::Generated`]: the generated scenes are the systems that provide one
    /// without saying how; the generic solutions override it.
    fn jacobian_kind(&self) -> JacobianKind {
        JacobianKind::Generated
    }

    /// A human name for state component `i` (e.g. `beam2.omega.z`), for error messages.
    fn state_name(&self, i: usize) -> String {
        format!("x[{i}]")
    }

    /// Every body's `theta_2` of its 1-2-3 angles (eq. 81) that the state holds: the body's
    /// name and the state index. The right-hand side stops where `|cos theta_2|` is below
    /// [`crate::kinematics::GIMBAL_LOCK_COS`], but only where it is evaluated, and a long step
    /// can step over `+-90 deg`: `integrate` also stops a run whose output samples have a
    /// `theta_2` on the two sides of it (`integrate::integrate`). Empty (the default):
    /// no attitude angles.
    fn attitude_angles(&self) -> Vec<(String, usize)> {
        Vec::new()
    }
}
