//! Control laws of the actuators: one trait, [`ActuatorLaw`], that maps what is measured at an
//! instant to the actuator force amplitudes, written into a caller-provided slice without
//! allocation. The solutions apply the forces through the actuators' input matrix (eqs. 26-28;
//! in the first-order system (78) as `x1' = A x1 + B u + d`, see `first_order::synthesis`).
//!
//! Implementations: direct velocity feedback, eq. (87) ([`Feedback`]), and the time-varying LQR
//! with its feedforward ([`Lqr`], designed by `lqr`), and the LQR on the estimate of a
//! Kalman-Bucy observer (`observer::OutputFeedback`), a law with a state of its own that
//! the solutions integrate with the plant ([`ActuatorLaw::state_dim`]). All saturate at the actuators'
//! force limit (`[control] force_limit`).
//!
//! The trait, [`Measured`], the saturation and [`Feedback`] are defined in [`crate::law`], below
//! the formulation that applies them, and re-exported here. The LQR, its design and its
//! tabulated law [`Lqr`], is [`lqr`]; the Kalman-Bucy observer and the LQR on its estimate are
//! [`observer`].

pub mod lqr;
pub mod modes;
pub mod observer;

pub use crate::law::{merged_breakpoints, saturate, ActuatorLaw, Feedback, Measured};
pub use lqr::Lqr;
