//! Classical fixed-step Runge-Kutta of order 4. Steps are shortened so that they end exactly on
//! every output time and breakpoint (`h <= dt`, equal steps in each interval; [`super::fixed`]).
//! The step is flexmb-core's [`rk4_step_with`] (the one the fixed-size `rk4_step` of the
//! generated and embedded path wraps) on work vectors allocated once per run.

use super::{fixed, IntegrateError, OnOutput, Settings, Stats};
use crate::dynamics::Dynamics;
use flexmb_core::fixed_step::rk4_step_with;

pub(super) fn run<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    stops: &[f64],
    settings: &Settings,
    observer: &mut OnOutput<'_>,
) -> Result<Stats, IntegrateError> {
    let n = x0.len();
    let [mut k1, mut k2, mut k3, mut k4, mut tmp]: [Vec<f64>; 5] =
        std::array::from_fn(|_| vec![0.0; n]);
    fixed::run(
        sys,
        x0,
        t_out,
        stops,
        settings,
        observer,
        4,
        |sys, ti, h, x| {
            rk4_step_with(
                &mut |t, x: &[f64], dx: &mut [f64]| sys.rhs(t, x, dx),
                ti,
                x,
                h,
                [&mut k1, &mut k2, &mut k3, &mut k4, &mut tmp],
            )
            .map_err(IntegrateError::from)
        },
    )
}
