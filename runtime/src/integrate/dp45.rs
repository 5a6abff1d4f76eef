//! Dormand-Prince 5(4) with error control and its 4th-order continuous extension for output
//! (Hairer, Norsett & Wanner, Solving ODEs I, Sec. II.4-II.6; coefficients as in DOPRI5).
//! Local extrapolation (the 5th-order solution is propagated), FSAL within a segment.

use super::{check_finite, IntegrateError, Observer, Settings, Stats};
use crate::dynamics::Dynamics;

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

struct Work {
    k: [Vec<f64>; 7],
    y1: Vec<f64>,
    tmp: Vec<f64>,
    dense: [Vec<f64>; 5],
    out: Vec<f64>,
}

fn rms_norm(v: &[f64], y0: &[f64], y1: &[f64], s: &Settings) -> f64 {
    let mut acc = 0.0;
    for i in 0..v.len() {
        let sk = s.atol + s.rtol * y0[i].abs().max(y1[i].abs());
        acc += (v[i] / sk).powi(2);
    }
    (acc / v.len().max(1) as f64).sqrt()
}

/// Initial step (Hairer's `hinit`), with `w.k[0] = f(t, x)` given.
fn initial_step<D: Dynamics + ?Sized>(
    sys: &mut D,
    t: f64,
    x: &[f64],
    w: &mut Work,
    s: &Settings,
    h_max: f64,
    stats: &mut Stats,
) -> Result<f64, IntegrateError> {
    let f0 = &w.k[0];
    let d0 = rms_norm(x, x, x, s);
    let d1 = rms_norm(f0, x, x, s);
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    h0 = h0.min(h_max);
    for ((y, &xi), &fi) in w.tmp.iter_mut().zip(x).zip(f0) {
        *y = xi + h0 * fi;
    }
    sys.rhs(t + h0, &w.tmp, &mut w.y1)?;
    stats.rhs_evals += 1;
    for (d, &fi) in w.y1.iter_mut().zip(&w.k[0]) {
        *d -= fi;
    }
    let d2 = rms_norm(&w.y1, x, x, s) / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(0.2)
    };
    Ok((100.0 * h0).min(h1).min(h_max))
}

pub(super) fn run<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    stops: &[f64],
    settings: &Settings,
    observer: &mut Observer<'_>,
) -> Result<Stats, IntegrateError> {
    let n = x0.len();
    let z = || vec![0.0; n];
    let mut w = Work {
        k: [z(), z(), z(), z(), z(), z(), z()],
        y1: z(),
        tmp: z(),
        dense: [z(), z(), z(), z(), z()],
        out: z(),
    };
    let mut x = x0.to_vec();
    let mut stats = Stats {
        max_error_estimate: Some(0.0),
        ..Default::default()
    };
    let mut t = t_out[0];
    let mut next_out = 1;
    let mut h = 0.0;
    for &seg_end in stops {
        sys.begin_segment(t, seg_end);
        // The input may jump at the segment start: re-evaluate the first stage there.
        sys.rhs(t, &x, &mut w.k[0])?;
        stats.rhs_evals += 1;
        let seg_len = seg_end - t;
        if h == 0.0 {
            h = initial_step(
                sys,
                t,
                &x,
                &mut w,
                settings,
                seg_len.min(settings.h_max),
                &mut stats,
            )?;
        }
        let mut last_rejected = false;
        while t < seg_end {
            if stats.steps + stats.rejected > settings.max_steps {
                return Err(IntegrateError::TooManySteps {
                    t,
                    steps: stats.steps,
                });
            }
            h = h.min(settings.h_max);
            // Do not leave a sliver at the segment end.
            // The step that lands on the segment end is cut short; the next segment starts
            // from the step size the controller wanted, not from the remnant.
            let mut h_wanted = None;
            if t + 1.01 * h >= seg_end {
                h_wanted = Some(h);
                h = seg_end - t;
            }
            if h <= 1e-14 * t.abs().max(1.0) {
                return Err(IntegrateError::StepTooSmall { t, h });
            }
            step(sys, t, h, &x, &mut w)?;
            stats.rhs_evals += 6;
            // Error estimate.
            for i in 0..n {
                let k = &w.k;
                w.tmp[i] = h
                    * (E1 * k[0][i]
                        + E3 * k[2][i]
                        + E4 * k[3][i]
                        + E5 * k[4][i]
                        + E6 * k[5][i]
                        + E7 * k[6][i]);
            }
            let err = rms_norm(&w.tmp, &x, &w.y1, settings);
            if err <= 1.0 && w.y1.iter().all(|v| v.is_finite()) {
                let t_new = if h == seg_end - t { seg_end } else { t + h };
                // Dense output coefficients (contd5).
                for i in 0..n {
                    let k = &w.k;
                    let ydiff = w.y1[i] - x[i];
                    let bspl = h * k[0][i] - ydiff;
                    w.dense[0][i] = x[i];
                    w.dense[1][i] = ydiff;
                    w.dense[2][i] = bspl;
                    w.dense[3][i] = ydiff - h * k[6][i] - bspl;
                    w.dense[4][i] = h
                        * (D1 * k[0][i]
                            + D3 * k[2][i]
                            + D4 * k[3][i]
                            + D5 * k[4][i]
                            + D6 * k[5][i]
                            + D7 * k[6][i]);
                }
                while next_out < t_out.len() && t_out[next_out] <= t_new {
                    let th = (t_out[next_out] - t) / h;
                    let th1 = 1.0 - th;
                    for i in 0..n {
                        let d = &w.dense;
                        w.out[i] = d[0][i]
                            + th * (d[1][i] + th1 * (d[2][i] + th * (d[3][i] + th1 * d[4][i])));
                    }
                    if t_out[next_out] == t_new {
                        w.out.copy_from_slice(&w.y1);
                    }
                    observer(t_out[next_out], &w.out).map_err(IntegrateError::Observer)?;
                    next_out += 1;
                }
                x.copy_from_slice(&w.y1);
                let (k0, rest) = w.k.split_at_mut(1);
                k0[0].copy_from_slice(&rest[5]); // FSAL
                stats.record_step(h);
                let m = stats.max_error_estimate.unwrap_or(0.0);
                stats.max_error_estimate = Some(m.max(err));
                t = t_new;
                check_finite(sys, t, &x)?;
                let mut fac = if err == 0.0 {
                    5.0
                } else {
                    (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
                };
                if last_rejected {
                    fac = fac.min(1.0);
                }
                h *= fac;
                if t >= seg_end {
                    if let Some(hw) = h_wanted {
                        h = h.max(hw);
                    }
                }
                last_rejected = false;
            } else {
                stats.rejected += 1;
                let fac = if err.is_finite() {
                    (0.9 * err.powf(-0.2)).clamp(0.1, 0.9)
                } else {
                    0.1
                };
                h *= fac;
                last_rejected = true;
            }
        }
    }
    Ok(stats)
}

/// One Dormand-Prince step of size `h` from `(t, x)` with `k[0] = f(t, x)` given; leaves the
/// 5th-order solution in `w.y1` and `f(t + h, y1)` in `k[6]`.
fn step<D: Dynamics + ?Sized>(
    sys: &mut D,
    t: f64,
    h: f64,
    x: &[f64],
    w: &mut Work,
) -> Result<(), IntegrateError> {
    let n = x.len();
    macro_rules! stage {
        ($dst:expr, $c:expr, $($a:expr => $ki:expr),+) => {{
            for i in 0..n {
                w.tmp[i] = x[i] + h * (0.0 $(+ $a * w.k[$ki][i])+);
            }
            let (_, rest) = w.k.split_at_mut($dst);
            sys.rhs(t + $c * h, &w.tmp, &mut rest[0])?;
        }};
    }
    stage!(1, C2, A21 => 0);
    stage!(2, C3, A31 => 0, A32 => 1);
    stage!(3, C4, A41 => 0, A42 => 1, A43 => 2);
    stage!(4, C5, A51 => 0, A52 => 1, A53 => 2, A54 => 3);
    stage!(5, 1.0, A61 => 0, A62 => 1, A63 => 2, A64 => 3, A65 => 4);
    for i in 0..n {
        let k = &w.k;
        w.y1[i] = x[i]
            + h * (A71 * k[0][i] + A73 * k[2][i] + A74 * k[3][i] + A75 * k[4][i] + A76 * k[5][i]);
    }
    sys.rhs(t + h, &w.y1, &mut w.k[6])?;
    Ok(())
}
