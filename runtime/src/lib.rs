//! flexmb-runtime: what runs a flexible multibody simulation.
//!
//! - [`model`]: model files (TOML) parsed and validated into a [`model::Model`];
//! - [`shape`], [`quadrature`], [`integrals`]: beam functions (eq. 88) and the constant
//!   substructure matrices of eqs. (5), (14), (16), (83)-(86);
//! - [`kinematics`]: direction cosines and the angular-velocity transformation (eqs. 80-81);
//! - [`zero_order`]: the zero-order (rigid-body maneuver) problem, eqs. (30)-(34), and its
//!   recursive kinematical synthesis, eqs. (42)-(58), on the generic (run-time sized) path;
//! - [`maneuver`]: minimum-time bang-bang design of the zero-order maneuver, its Pontryagin
//!   check and a smoothed profile of the same duration;
//! - [`dynamics`]: the [`dynamics::Dynamics`] trait every path implements;
//! - [`nonlinear`]: the full nonlinear model, eqs. (18)-(28) with free hinges, the reference;
//! - [`control`]: the actuators' control laws (trait `ActuatorLaw`, defined with the direct
//!   velocity feedback of eq. (87) in [`law`]): [`control::lqr`], the time-varying LQR on the
//!   first-order system (78) with disturbance feedforward, its design and its tabulated law, and
//!   [`control::observer`], a Kalman-Bucy observer and the LQR on its estimate (output feedback);
//! - [`integrate`]: the integrators (RK4, Dormand-Prince 5(4) and 8(5,3), TR-BDF2, ESDIRK4, ETDRK4);
//! - [`generated`]: what the build-time generated scenes use (fixed-size Cholesky, their `Dynamics`);
//! - [`limits`]: refusals, bounds, defaults and tolerances every layer reads;
//! - [`output`]: what a solution reports of a state ([`output::BodySnapshot`], the `states.csv`
//!   columns);
//! - [`law`]: the trait of the actuators' laws and the direct velocity feedback every solution
//!   applies by default;
//! - [`first_order`]: the first-order (perturbation) equations, eqs. (35)-(79);
//! - [`solution`]: a model's zero-order, perturbed or nonlinear solution, ready to integrate.
//!
//! The modules depend one way: each uses only modules of its own row listed before it or of the
//! rows above (`tests/module_cycles.rs` checks that no chain of `crate::` references closes a
//! cycle).
//!
//! | layer | modules |
//! |---|---|
//! | foundations | `scalar`, `limits`, `quadrature`, `kinematics`, `dynamics` |
//! | the model and what is read of it | `model`, `output`, `law` |
//! | the formulation | `shape`, `integrals`, `nonlinear`, `zero_order`, `first_order` |
//! | integration | `integrate` |
//! | control and maneuver design | `control`, `maneuver` |
//! | solutions | `solution` |
//! | generated scenes | `generated` |

pub mod control;
pub mod dynamics;
pub mod first_order;
pub mod generated;
pub mod integrals;
pub mod integrate;
pub mod kinematics;
pub mod law;
pub mod limits;
pub mod maneuver;
pub mod model;
pub mod nonlinear;
pub mod output;
pub mod plausible;
pub mod quadrature;
pub mod scalar;
pub mod shape;
pub mod solution;
pub mod zero_order;
