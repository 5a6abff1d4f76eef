//! Classical fixed-step Runge-Kutta of order 4. Steps are shortened so that they end exactly on
//! every output time and breakpoint (`h <= dt`, equal steps in each interval).

use super::{check_finite, IntegrateError, Observer, Settings, Stats};
use crate::dynamics::Dynamics;

pub(super) fn run<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    stops: &[f64],
    settings: &Settings,
    observer: &mut Observer<'_>,
) -> Result<Stats, IntegrateError> {
    let n = x0.len();
    let mut x = x0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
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
                sys.rhs(ti, &x, &mut k1)?;
                for j in 0..n {
                    tmp[j] = x[j] + 0.5 * h * k1[j];
                }
                sys.rhs(ti + 0.5 * h, &tmp, &mut k2)?;
                for j in 0..n {
                    tmp[j] = x[j] + 0.5 * h * k2[j];
                }
                sys.rhs(ti + 0.5 * h, &tmp, &mut k3)?;
                for j in 0..n {
                    tmp[j] = x[j] + h * k3[j];
                }
                sys.rhs(ti + h, &tmp, &mut k4)?;
                for j in 0..n {
                    x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
                }
                stats.rhs_evals += 4;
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
                observer(t_out[next_out], &x).map_err(IntegrateError::Observer)?;
                next_out += 1;
            }
        }
    }
    Ok(stats)
}
