//! One finished run of a solution and its samples: what `flexmb simulate` computes and writes,
//! and what the pictures (`plots`) and the comparisons draw from.

use flexmb_runtime::integrate::Stats;
use flexmb_runtime::model::{ControlLaw, Model};
use flexmb_runtime::output::BodySnapshot;
use flexmb_runtime::solution::SolutionKind;
use std::time::Duration;

/// One output row: time and the state of every body.
pub struct Sample {
    pub t: f64,
    pub bodies: Vec<BodySnapshot>,
}

/// One finished run of a solution.
pub struct Run {
    /// Whether the feedback law was switched on (`--control`, else the model file's).
    pub control: bool,
    /// Whether any actuator could apply a force (control on, a law, at least one actuator).
    pub controlled: bool,
    /// Every sample taken: the output grid, refined for elastic solutions (see
    /// `request::refine`).
    pub samples: Vec<Sample>,
    /// Indices in `samples` of the output grid (the rows of `states.csv`).
    pub rows: Vec<usize>,
    /// The solution's state at the end.
    pub x_end: Vec<f64>,
    pub stats: Stats,
    pub wall: Duration,
    /// The part of `wall` spent building the solution before its first step (the scene, and
    /// an LQR's or an observer's design: seconds, where the stepping may take milliseconds).
    pub setup: Duration,
    /// Whether the out-of-plane coordinates were held at zero.
    pub planar: bool,
    /// The law's own state at every sample (an observer's estimate `x^` of the first-order
    /// state, `[control.observer]`), with its column names; empty without one.
    pub estimate: Vec<Vec<f64>>,
    pub estimate_names: Vec<String>,
}

impl Run {
    /// `controlled` or `uncontrolled`, for legends and the summary.
    pub fn label(&self) -> &'static str {
        if self.controlled {
            "controlled"
        } else {
            "uncontrolled"
        }
    }
}

/// Finest sampling step of the pictures and the summary of elastic solutions (s).
// NOTE: the model's output step (0.02 s for the three-beam example) is coarser than the period of
// the beams' higher modes (up to ~320 rad/s, 20 ms), so curves drawn from it alone alias. 2 ms
// draws 10 points per period of a 50 Hz vibration; the refinement is capped at 20 000 samples.
pub(crate) const SAMPLE_STEP: f64 = 2e-3;

/// Whether `--control` is moot for solution `kind` of `model`: no law runs (the zero order, no
/// actuators, law "none").
pub(crate) fn control_moot(model: &Model, kind: SolutionKind) -> bool {
    kind == SolutionKind::Zero
        || model.actuators.is_empty()
        || model.control.law == ControlLaw::None
}

/// Why a run stopped: the message, and when (where the error knows).
#[derive(Debug, Clone)]
pub struct Stop {
    pub t: Option<f64>,
    pub message: String,
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<String> for Stop {
    fn from(message: String) -> Stop {
        Stop { t: None, message }
    }
}
