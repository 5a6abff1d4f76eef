//! The driver of the fixed-step methods (RK4, ETDRK4): steps of at most `dt`, shortened so that
//! they end exactly on every output time and breakpoint (equal steps in each interval), with the
//! step count cap and the finiteness check after every step.

use super::{check_finite, IntegrateError, IntegratorKind, OnOutput, Settings, Stats};
use crate::dynamics::Dynamics;

/// Runs `step(sys, t, h, x)`, which advances `x` from `t` to `t + h` with `rhs_per_step`
/// right-hand sides, over the output grid `t_out` with the segment ends `stops`. The arguments
/// are the integrators' common `run` ones plus the method's two.
#[allow(clippy::too_many_arguments)]
pub(super) fn run<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    stops: &[f64],
    settings: &Settings,
    observer: &mut OnOutput<'_>,
    rhs_per_step: usize,
    mut step: impl FnMut(&mut D, f64, f64, &mut [f64]) -> Result<(), IntegrateError>,
) -> Result<Stats, IntegrateError> {
    let mut x = x0.to_vec();
    let mut stats = Stats::default();
    let mut t = t_out[0];
    let mut next_out = 1;
    for &seg_end in stops {
        sys.begin_segment(t, seg_end);
        while t < seg_end {
            // Next stop: the next output time or the segment end, whichever comes first.
            let target = if next_out < t_out.len() && t_out[next_out] < seg_end {
                t_out[next_out]
            } else {
                seg_end
            };
            let span = target - t;
            let m = ((span / settings.dt) - 1e-9).ceil().max(1.0) as usize;
            let h = span / m as f64;
            for i in 0..m {
                let ti = t + i as f64 * h;
                step(sys, ti, h, &mut x)
                    .map_err(|e| fixed_step_hint(e, settings.method, h, stats.steps))?;
                stats.rhs_evals += rhs_per_step;
                stats.record_step(h);
                check_finite(sys, ti + h, &x)?;
                if stats.steps > settings.max_steps {
                    return Err(IntegrateError::TooManySteps {
                        t: ti + h,
                        steps: stats.steps,
                    });
                }
            }
            t = target;
            while next_out < t_out.len() && t_out[next_out] <= t {
                observer(t_out[next_out], &x).map_err(IntegrateError::OnOutput)?;
                next_out += 1;
            }
        }
    }
    Ok(stats)
}

/// A fixed-step run that the model's checks stop after its first step (a deflection past its
/// beam, say) has often taken too long a step for the scene's fastest mode, whatever the model's
/// own message suggests (a smaller torque does not help then): the error says how to tell. Not
/// before the first step is done (the initial state's own errors, a singular attitude at
/// t = 0, have nothing to do with the step). `NonFinite` says "reduce --dt" itself.
fn fixed_step_hint(
    e: IntegrateError,
    method: IntegratorKind,
    h: f64,
    done: usize,
) -> IntegrateError {
    match e {
        IntegrateError::Dynamics(mut d) if done > 0 => {
            let rk4 = if method == IntegratorKind::Rk4 {
                " (RK4 is stable while the step times that mode's frequency stays below about \
                 2.8)"
            } else {
                ""
            };
            d.message = format!(
                "{}'s fixed step is {h:.3e} s: if a shorter step or an adaptive method (dop853) \
                 does not stop here, this one was too long for the scene's fastest mode{rk4}. \
                 What the model's check found: {}",
                method.name(),
                d.message
            );
            IntegrateError::Dynamics(d)
        }
        e => e,
    }
}
