//! Limits, defaults and tolerances every layer may use: the refusals of values no run can
//! honour (with their fix), the bounds that set them (the tolerance, output points, steps and
//! gains a run takes), the round-off below which an integral is an exact zero, and the default
//! weights of the Kalman-Bucy observer. Nothing here depends on another module of the crate, so
//! that the model's validation, the formulation and the solvers read the same values without
//! reaching up into one another.

use std::fmt;

/// The smallest relative tolerance the adaptive methods take. Below it the error an estimate
/// should hold is the round-off of the step itself (double precision: 2.2e-16 per operation,
/// summed over a method's stages), so the controller shrinks the step until it falls to nothing
/// (`rtol = 1e-300` ran to "the step size fell to 0").
pub const MIN_RTOL: f64 = 1e-14;

/// Why a value no run can honour is refused, and what to give instead: the model file's error
/// puts the two in its message and `fix:` line, the command line and the integrator join them
/// (`Display`: "what; fix").
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub what: String,
    pub fix: String,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}; {}", self.what, self.fix)
    }
}

/// Why `rtol` is refused, and the fix (see [`MIN_RTOL`]).
pub fn rtol_too_small(rtol: f64) -> Refusal {
    Refusal {
        what: format!(
            "a relative tolerance rtol = {rtol:e} is below {MIN_RTOL:e}: a relative error that \
             small is the round-off of a step itself (double precision resolves about \
             2.2e-16), so the step would shrink to nothing"
        ),
        fix: format!("use rtol >= {MIN_RTOL:e}"),
    }
}

/// The most output points a run takes (`t_end / output_step`): beyond it the output grid and
/// the rows alone take gigabytes (a 10 s run at `output_step = 1e-5` wrote a 618 MB CSV with
/// 1e6 rows; `1e-300` asked for more memory than exists and aborted).
pub const MAX_OUTPUT_POINTS: f64 = 1e6;

/// `Err` when an output grid of step `dt` to `t_end` would have more than
/// [`MAX_OUTPUT_POINTS`] points; `what_end` and `what_step` name the two values as the user
/// gave them.
pub fn check_output_points(
    t_end: f64,
    dt: f64,
    what_end: &str,
    what_step: &str,
) -> Result<(), Refusal> {
    let points = t_end / dt;
    if points > MAX_OUTPUT_POINTS {
        return Err(Refusal {
            what: format!(
                "{what_end} = {} s at {what_step} = {} s is {points:.3e} output points, more \
                 than {MAX_OUTPUT_POINTS:e}",
                short(t_end),
                short(dt)
            ),
            fix: format!(
                "give an end time of at most {} s at this output step, or make {what_step} at \
                 least {} s",
                short(dt * MAX_OUTPUT_POINTS),
                short(t_end / MAX_OUTPUT_POINTS)
            ),
        });
    }
    Ok(())
}

/// `v` as a message shows it: plain where that is short, else in exponent form (`1e300`, not
/// three hundred digits).
pub fn short(v: f64) -> String {
    if v == 0.0 || (1e-4..1e7).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The default of `max_steps` (`integrate::Settings::MAX_STEPS`): a run gives up after this
/// many steps.
pub const MAX_STEPS: usize = 50_000_000;

/// The most gains an LQR table holds (`(horizon + tail) / step`): each is a Riccati step and a
/// gain matrix kept for the run (the default 0.01 s over 10 s is 1 000; a `step = 1e-9` asked
/// for 112 GB and aborted, a `tail = 1e6` 800 MB).
pub const MAX_GAINS: f64 = 1e5;

/// Why a table of `step` over `span` seconds is refused, and the fix.
pub fn gains_refused(step: f64, span: f64) -> Refusal {
    Refusal {
        what: format!(
            "an LQR gain table of step {} s over {} s (horizon + tail) is {:.3e} gains, more \
             than {MAX_GAINS:e} (each a Riccati step and a gain matrix kept for the run)",
            short(step),
            short(span),
            span / step
        ),
        fix: format!(
            "set `step` in `[control.lqr]` to at least {:e} s, or shorten the horizon or the tail",
            span / MAX_GAINS
        ),
    }
}

/// Integrals at or below this fraction of their Cauchy-Schwarz bound are round-off of an exact
/// zero and are set to 0.0 (see `Roundoff` in `integrals`). The quadrature is accurate to about
/// 1e-14 of that bound, the zeros it leaves are 1e-15 to 1e-18 of it, and the smallest true
/// integral of the shipped models is far above (`integrals_snap_only_round_off`: the snapped set
/// is the same at 1e-14 and at 1e-6 of the bound). The beam functions' values are snapped by the
/// same fraction of their natural size (`BeamBasis` in `shape`).
pub const ROUNDOFF: f64 = 1e-12;

/// The weights of the Kalman-Bucy observer.
#[derive(Debug, Clone, PartialEq)]
pub struct ObserverWeights {
    /// Process noise intensity `w` on every velocity row (`W = w I` there).
    pub process: f64,
    /// Noise variance of a velocity sensor ((m/s)^2 s).
    pub velocity_noise: f64,
    /// Noise variance of an angle sensor (rad^2 s).
    pub angle_noise: f64,
    /// Initial covariance `s_0` of every state (`S(0) = s_0 I`).
    pub initial: f64,
}

/// The defaults put the observer's bandwidth at the plant's: on the three-beam example the fastest
/// eigenvalue of the output-feedback loop is 400 rad/s (the plant's fastest mode ~320 rad/s), and
/// `S(0) = 1e-4` is the variance of a 1 cm error. The earlier defaults (`W = 100`, `V` = 1e-6 /
/// 1e-8, `S(0) = 1e-2`) gave 3.5e4 rad/s and `L(0)` ~ 2e6: an observer far faster than anything
/// it observes, whose start made every explicit integrator take steps of 1e-8 s, for a worse
/// estimate (README, Output feedback, has both).
impl Default for ObserverWeights {
    fn default() -> Self {
        ObserverWeights {
            process: 1.0,
            velocity_noise: 1e-4,
            angle_noise: 1e-6,
            initial: 1e-4,
        }
    }
}
