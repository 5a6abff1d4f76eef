//! Control laws of the actuators. For now: direct velocity feedback, eq. (87),
//! `f_i = -g_i * (elastic velocity at actuator i along its direction)`, with a gain per actuator
//! or one for all, switched on or off as a whole (`--control on|off`).
//!
//! NOTE (shared/FORMULATION.md): the loop measures the velocity relative to the body axes but
//! its force acts on the body's absolute motion; where a body rotates freely at its hinge the loop
//! is not collocated and is not guaranteed to remove energy. The energy balance
//! `dE/dt = power of the inputs` is what checks it.

use crate::model::{ControlLaw, Model};

/// The feedback of all actuators.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    pub law: ControlLaw,
    pub enabled: bool,
    /// Gain of each actuator (N s/m).
    pub gains: Vec<f64>,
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
        }
    }

    /// Force of actuator `i` (N) given the measured elastic velocity along its direction (m/s).
    pub fn force(&self, i: usize, elastic_velocity: f64) -> f64 {
        match (self.enabled, self.law) {
            (true, ControlLaw::DirectVelocityFeedback) => -self.gains[i] * elastic_velocity,
            _ => 0.0,
        }
    }

    /// Whether any actuator can apply a force.
    pub fn active(&self) -> bool {
        self.enabled && self.law != ControlLaw::None && self.gains.iter().any(|&g| g != 0.0)
    }
}
