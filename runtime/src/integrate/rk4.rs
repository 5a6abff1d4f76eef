//! Classical fixed-step Runge-Kutta of order 4. Steps are shortened so that they end exactly on
//! every output time and breakpoint (`h <= dt`, equal steps in each interval; [`super::fixed`]).

use super::{fixed, IntegrateError, Observer, Settings, Stats};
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
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    fixed::run(
        sys,
        x0,
        t_out,
        stops,
        settings,
        observer,
        4,
        |sys, ti, h, x| {
            sys.rhs(ti, x, &mut k1)?;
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
            Ok(())
        },
    )
}
