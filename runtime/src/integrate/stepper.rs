//! A system stepped by classical RK4 at a fixed step, advanced on request to any later time and
//! without allocating once built: what a co-simulation master (the FMU's `fmi2DoStep`) and a
//! script's loop (the Python package's stepper) step. Its steps are those of a `flexmb simulate
//! --integrator rk4` run ([`super::fixed`]): at most `dt`, equal within each stretch, ending
//! on every breakpoint of the system (a torque switch) and on every time it is advanced to.

use super::{check_finite, IntegrateError};
use crate::dynamics::Dynamics;
use flexmb_core::fixed_step::rk4_step_with;

pub struct FixedStepper {
    sys: Box<dyn Dynamics>,
    x: Vec<f64>,
    t: f64,
    dt: f64,
    /// The breakpoints after the start, sorted: the steps end on them.
    stops: Vec<f64>,
    /// RK4's stages, its scratch state, and the step's trial state (the state is kept until
    /// the step succeeds).
    work: [Vec<f64>; 6],
    steps: usize,
}

impl FixedStepper {
    /// `sys` from state `x0` at time `t0`, with steps of at most `dt` (> 0).
    pub fn new(sys: Box<dyn Dynamics>, x0: &[f64], t0: f64, dt: f64) -> FixedStepper {
        let mut stops: Vec<f64> = sys.breakpoints().into_iter().filter(|&b| b > t0).collect();
        stops.sort_by(f64::total_cmp);
        stops.dedup();
        let n = x0.len();
        FixedStepper {
            sys,
            x: x0.to_vec(),
            t: t0,
            dt,
            stops,
            work: std::array::from_fn(|_| vec![0.0; n]),
            steps: 0,
        }
    }

    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// Sets the state (as many entries as it has).
    pub fn set_state(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }

    pub fn t(&self) -> f64 {
        self.t
    }

    /// Back to state `x` at time `t` (a state and time it had: before a failed advance, say).
    pub fn restore(&mut self, x: &[f64], t: f64) {
        self.x.copy_from_slice(x);
        self.t = t;
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    pub fn system(&self) -> &dyn Dynamics {
        self.sys.as_ref()
    }

    /// Steps to `t_end` (no step if it is not after the present time). On an error the state
    /// and time are those at the start of the failed step.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), IntegrateError> {
        while self.t < t_end {
            // This stretch: to the next breakpoint or to `t_end`, whichever comes first.
            let next = self.stops.iter().copied().find(|&b| b > self.t);
            let target = next.map_or(t_end, |b| b.min(t_end));
            self.sys.begin_segment(self.t, target);
            let span = target - self.t;
            let m = ((span / self.dt) - 1e-9).ceil().max(1.0) as usize;
            let h = span / m as f64;
            let t0 = self.t;
            for i in 0..m {
                let ti = t0 + i as f64 * h;
                let [k1, k2, k3, k4, scratch, trial] = &mut self.work;
                trial.copy_from_slice(&self.x);
                let sys = &mut self.sys;
                rk4_step_with(
                    &mut |t, x: &[f64], dx: &mut [f64]| sys.rhs(t, x, dx),
                    ti,
                    trial.as_mut_slice(),
                    h,
                    [
                        k1.as_mut_slice(),
                        k2.as_mut_slice(),
                        k3.as_mut_slice(),
                        k4.as_mut_slice(),
                        scratch.as_mut_slice(),
                    ],
                )
                .map_err(IntegrateError::from)?;
                check_finite(self.sys.as_ref(), ti + h, trial)?;
                self.x.copy_from_slice(trial);
                self.t = if i + 1 == m { target } else { ti + h };
                self.steps += 1;
            }
        }
        Ok(())
    }
}
