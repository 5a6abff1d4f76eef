//! What a control law of the actuators is: one trait, [`ActuatorLaw`], that maps what is
//! measured at an instant ([`Measured`]) to the actuator force amplitudes, written into a
//! caller-provided slice without allocation. The solutions apply the forces through the
//! actuators' input matrix (eqs. 26-28; in the first-order system (78) as `x1' = A x1 + B u + d`,
//! see `first_order::synthesis`).
//!
//! Here also what every law shares, the saturation at the actuators' force limit
//! (`[control] force_limit`, [`saturate`]), and the law every solution applies unless a designed
//! one replaces it: direct velocity feedback, eq. (87) ([`Feedback`]). The designed laws (the
//! tabulated LQR, `control::Lqr`, and the observer's output feedback) implement the same trait
//! above the formulation.
//!
//! NOTE (shared/FORMULATION.md): the loop of (87) measures the velocity relative to the body axes
//! but its force acts on the body's absolute motion; where a body rotates freely at its hinge the
//! loop is not collocated and is not guaranteed to remove energy. The energy balance
//! `dE/dt = power of the inputs` is what checks it.

use crate::model::{ControlLaw, Model};
use std::fmt::Debug;
use std::sync::Arc;

/// What a law may read at one instant.
#[derive(Debug, Clone, Copy)]
pub struct Measured<'a> {
    pub t: f64,
    /// Collocated velocity sensors: the elastic velocity at each actuator along its direction
    /// (m/s), `d_i^T Phi_i p`.
    pub velocity: &'a [f64],
    /// The state the law was designed on (the first-order state `x1` of (78) for the perturbed
    /// solution, the nonlinear state for the nonlinear one), when the solution provides it.
    pub state: &'a [f64],
}

/// A control law: forces of all actuators (N) into `out` (one entry per actuator).
/// Evaluation must not allocate: gains are precomputed.
pub trait ActuatorLaw: Debug + Send + Sync {
    fn forces(&self, m: &Measured, out: &mut [f64]);
    /// Whether any actuator can apply a force.
    fn active(&self) -> bool;
    /// The derivatives of the forces at `m` (for the exact Jacobian of a solution):
    /// `du_dy[i * n_y + j] = du_i / dy_j` (the sensors, `n_y = m.velocity.len()`) and
    /// `du_dstate[i * n_x + k] = du_i / dx_k` (`n_x = m.state.len()`), both zeroed by the
    /// caller; a saturated force has none (the derivative of the active branch). Returns `false`
    /// when the law does not provide them: the solution's Jacobian then falls back to finite
    /// differences.
    fn sensitivities(&self, _m: &Measured, _du_dy: &mut [f64], _du_dstate: &mut [f64]) -> bool {
        false
    }
    /// Times at which the law's forces are not smooth (the nodes of a tabulated law): the
    /// solutions add them to their [`Dynamics::breakpoints`], so that an integrator step never
    /// straddles a kink and its error estimate holds on every step. None by default.
    ///
    /// [`Dynamics::breakpoints`]: crate::dynamics::Dynamics::breakpoints
    fn breakpoints(&self) -> Vec<f64> {
        Vec::new()
    }
    /// Dimension of the law's own state `z` (an observer's estimate, `observer`), which
    /// the solutions integrate alongside the plant: their state is `[plant state; z]`. Zero by
    /// default (a static law).
    fn state_dim(&self) -> usize {
        0
    }
    /// The law state at the start of the run into `z0` (`state_dim()` entries).
    fn initial_state(&self, _z0: &mut [f64]) {}
    /// The forces of a law with a state: `m` the plant as for [`ActuatorLaw::forces`], `z` the
    /// law state. The default ignores `z`.
    fn forces_with_state(&self, m: &Measured, _z: &[f64], out: &mut [f64]) {
        self.forces(m, out)
    }
    /// `dz = z'` given the plant `m` (the law forms its sensors' outputs from `m.state`), its
    /// state `z` and the forces `u` it applies (those of [`ActuatorLaw::forces_with_state`]).
    /// Must not allocate.
    fn state_rhs(&self, _m: &Measured, _z: &[f64], _u: &[f64], _dz: &mut [f64]) {}
}

/// `law` with the input forces of `inputs` added (the model's [`Model::inputs`]); `law`
/// itself without inputs. The input forces are not saturated: they are what the caller asks.
pub fn with_inputs(
    law: Arc<dyn ActuatorLaw>,
    inputs: Option<&Arc<crate::model::inputs::Inputs>>,
) -> Arc<dyn ActuatorLaw> {
    match inputs {
        Some(inputs) if inputs.n_forces() > 0 => Arc::new(WithInputs {
            law,
            inputs: inputs.clone(),
        }),
        _ => law,
    }
}

/// A law whose forces gain the input forces set from outside between steps.
#[derive(Debug)]
pub struct WithInputs {
    law: Arc<dyn ActuatorLaw>,
    inputs: Arc<crate::model::inputs::Inputs>,
}

impl WithInputs {
    fn add(&self, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o += self.inputs.force(i);
        }
    }
}

impl ActuatorLaw for WithInputs {
    fn forces(&self, m: &Measured, out: &mut [f64]) {
        if self.law.active() {
            self.law.forces(m, out);
        } else {
            out.fill(0.0);
        }
        self.add(out);
    }
    fn active(&self) -> bool {
        true
    }
    fn sensitivities(&self, m: &Measured, du_dy: &mut [f64], du_dstate: &mut [f64]) -> bool {
        // The inputs do not depend on the state.
        !self.law.active() || self.law.sensitivities(m, du_dy, du_dstate)
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.law.breakpoints()
    }
    fn state_dim(&self) -> usize {
        self.law.state_dim()
    }
    fn initial_state(&self, z0: &mut [f64]) {
        self.law.initial_state(z0)
    }
    fn forces_with_state(&self, m: &Measured, z: &[f64], out: &mut [f64]) {
        if self.law.active() {
            self.law.forces_with_state(m, z, out);
        } else {
            out.fill(0.0);
        }
        self.add(out);
    }
    fn state_rhs(&self, m: &Measured, z: &[f64], u: &[f64], dz: &mut [f64]) {
        self.law.state_rhs(m, z, u, dz)
    }
}

/// `a` and `b` merged, sorted, without repeats: a solution's own breakpoints (torque switches)
/// with its law's ([`ActuatorLaw::breakpoints`]).
pub fn merged_breakpoints(a: Vec<f64>, b: Vec<f64>) -> Vec<f64> {
    let mut v = a;
    v.extend(b);
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

/// Whether `f` is inside the force limit, where `saturate` passes it through (on the limit
/// itself the unsaturated branch counts).
pub(crate) fn unsaturated(f: f64, limit: Option<f64>) -> bool {
    limit.is_none_or(|l| f.abs() <= l)
}

/// Clamps `f` to `+-limit` (no limit: unchanged).
pub fn saturate(f: f64, limit: Option<f64>) -> f64 {
    match limit {
        Some(l) => f.clamp(-l, l),
        None => f,
    }
}

/// Direct velocity feedback of all actuators, eq. (87).
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    pub law: ControlLaw,
    pub enabled: bool,
    /// Gain of each actuator (N s/m).
    pub gains: Vec<f64>,
    /// Force limit of every actuator (N), `[control] force_limit`.
    pub limit: Option<f64>,
}

impl Feedback {
    pub fn from_model(model: &Model) -> Feedback {
        Feedback {
            law: model.control.law,
            enabled: model.control.enabled,
            gains: model
                .actuators
                .iter()
                .map(|a| a.gain.unwrap_or(model.control.gain))
                .collect(),
            limit: model.force_limit,
        }
    }

    /// Force of actuator `i` (N) given the measured elastic velocity along its direction (m/s),
    /// before saturation.
    pub fn force(&self, i: usize, elastic_velocity: f64) -> f64 {
        match (self.enabled, self.law) {
            (true, ControlLaw::DirectVelocityFeedback) => -self.gains[i] * elastic_velocity,
            _ => 0.0,
        }
    }

    /// Whether any actuator can apply a force.
    pub fn active(&self) -> bool {
        self.enabled
            && self.law == ControlLaw::DirectVelocityFeedback
            && self.gains.iter().any(|&g| g != 0.0)
    }
}

impl ActuatorLaw for Feedback {
    fn forces(&self, m: &Measured, out: &mut [f64]) {
        for (i, (o, &v)) in out.iter_mut().zip(m.velocity).enumerate() {
            *o = saturate(self.force(i, v), self.limit);
        }
    }
    fn active(&self) -> bool {
        Feedback::active(self)
    }
    fn sensitivities(&self, m: &Measured, du_dy: &mut [f64], _du_dstate: &mut [f64]) -> bool {
        let n_y = m.velocity.len();
        for (i, &v) in m.velocity.iter().enumerate() {
            if unsaturated(self.force(i, v), self.limit) {
                du_dy[i * n_y + i] = self.force(i, 1.0);
            }
        }
        true
    }
}
