//! The first-order problem (eqs. 35-79): the elastic motion and the perturbations of the maneuver,
//! a linear time-varying system driven by the zero-order solution, integrated together with it.
//!
//! - [`coordinates`]: the change of variables (38) between the first-order and the nonlinear
//!   state;
//! - [`substructure`]: the per-substructure first-order matrices (35)-(41);
//! - [`synthesis`]: the first-order kinematical synthesis (59)-(68) and the projected system
//!   (77)-(79), in the paper's form (joint-angle perturbations held at zero, eq. 59) and the
//!   free-joint form (every body keeps its own rotation perturbation);
//! - [`tied`]: the paper's form's constraint (59) as a map of states, generic over the numbers;
//! - [`totals`]: the output quantities (totals) of a perturbed state without allocating.

pub mod coordinates;
pub mod substructure;
pub mod synthesis;
pub mod tied;
pub mod totals;

pub use synthesis::{FirstOrder, FirstOrderForm};
pub use totals::Totals;
