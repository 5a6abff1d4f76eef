//! The driver of the fixed-step methods (RK4, ETDRK4): steps of at most `dt`, shortened so that
//! they end exactly on every output time and breakpoint (equal steps in each interval), with the
//! step count cap and the finiteness check after every step.

use super::{check_finite, IntegrateError, Observer, Settings, Stats};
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
    observer: &mut Observer<'_>,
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
                step(sys, ti, h, &mut x).map_err(|e| fixed_step_hint(e, settings))?;
                stats.rhs_evals += rhs_per_step;
                stats.record_step(h);
                check_finite(sys, ti + h, &x).map_err(|e| fixed_step_hint(e, settings))?;
                if stats.steps > settings.max_steps {
                    return Err(IntegrateError::TooManySteps {
                        t: ti + h,
                        steps: stats.steps,
                    });
                }
            }
            t = target;
            while next_out < t_out.len() && t_out[next_out] <= t {
                observer(t_out[next_out], &x).map_err(IntegrateError::Observer)?;
                next_out += 1;
            }
        }
    }
    Ok(stats)
}

/// A fixed-step run that the model's checks stop (a deflection past its beam, an attitude
/// singularity) or that goes non-finite has most often taken too long a step for the scene's
/// fastest mode, whatever the model's own message suggests (a smaller torque does not help
/// then): the error says so first.
fn fixed_step_hint(e: IntegrateError, settings: &Settings) -> IntegrateError {
    match e {
        IntegrateError::Dynamics(mut d) => {
            d.message = format!(
                "the fixed step dt = {:e} s is probably too long for the scene's fastest mode \
                 (RK4 is stable while dt times its frequency stays below about 2.8): try a \
                 shorter --dt, or an adaptive method (dop853), first. What the model's check \
                 found: {}",
                settings.dt, d.message
            );
            IntegrateError::Dynamics(d)
        }
        // `NonFinite` says "reduce --dt" itself.
        e => e,
    }
}
