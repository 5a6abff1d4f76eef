//! What a stopped run can learn about its cause, from what is cheap to run: the same run with
//! the control off (does the law cause the stop?), a fixed-step run with a quarter of the step
//! (was the step too long?), and, where the law is the cause, the modes it makes grow in the
//! free-joint linearization (`control::modes`). The advice then fits the cause.

use crate::run::Stop;
use std::time::Duration;

/// The stopped run.
pub struct Stopped {
    /// When it stopped (s).
    pub t: f64,
    /// Whether its control was on, with a law that acts (actuators and a law).
    pub controlled: bool,
    /// Its fixed step (s), for a fixed-step method.
    pub fixed_step: Option<f64>,
    /// How long it ran before it stopped (wall time).
    pub wall: Duration,
}

/// A run to learn from, up to the stop.
pub enum Trial {
    /// The same run with the control off.
    ControlOff,
    /// The same run with a quarter of the fixed step.
    QuarterStep,
}

/// The reruns cost about what the stopped run did (the quarter step four times that): they are
/// made only when it stopped within this much wall time.
const CHEAP: Duration = Duration::from_secs(20);

/// The lines that explain `stop` (empty when nothing can be learned: a stop at t = 0 is the
/// initial state's, which `flexmb check` reports). `control_off` is the control-off run of the
/// same settings where one ran alongside (`Ok(())` if it passed the stop), `rerun` runs a
/// [`Trial`] up to the stop, `law_modes` names the modes the law makes grow (`None` if none).
pub fn explain(
    stopped: &Stopped,
    control_off: Option<Result<(), Stop>>,
    rerun: &mut dyn FnMut(Trial) -> Result<(), Stop>,
    law_modes: &dyn Fn() -> Option<String>,
) -> Vec<String> {
    let t = stopped.t;
    if t <= 0.0 {
        return Vec::new();
    }
    let cheap = stopped.wall <= CHEAP;
    let mut lines = Vec::new();
    if stopped.controlled {
        let off = control_off.or_else(|| cheap.then(|| rerun(Trial::ControlOff)));
        match off {
            Some(Ok(())) => {
                let modes = law_modes();
                lines.push(format!(
                    "with the control off the same run passes t = {t:.6} s: the feedback law \
                     causes the stop, not the maneuver{}",
                    match &modes {
                        Some(m) => format!("; it makes {m}"),
                        None => String::new(),
                    }
                ));
                lines.push(
                    "fix: a law that is stable on this structure (`flexmb check MODEL` gives the \
                     closed-loop verdict; velocity feedback is stable where the sensor and the \
                     actuator are collocated, on a beam that does not turn freely at its hinge, \
                     or try the LQR), a lower gain, or --control off"
                        .to_string(),
                );
                return lines;
            }
            Some(Err(e)) => lines.push(format!(
                "with the control off the run stops too ({e}): the feedback law is not the cause"
            )),
            None => {}
        }
    }
    if let Some(dt) = stopped.fixed_step.filter(|_| cheap) {
        match rerun(Trial::QuarterStep) {
            Ok(()) => {
                lines.push(format!(
                    "with a quarter of the step ({:.3e} s) the same run passes t = {t:.6} s: \
                     the step was too long for the scene's fastest mode",
                    dt / 4.0
                ));
                lines.push(format!(
                    "fix: --dt {:.3e} or shorter, or an adaptive method (--integrator dop853)",
                    dt / 4.0
                ));
                return lines;
            }
            Err(_) => lines.push(format!(
                "with a quarter of the step ({:.3e} s) the run stops too: the step is not the \
                 cause",
                dt / 4.0
            )),
        }
    }
    lines
}
