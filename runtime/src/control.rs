//! Control laws of the actuators: one trait, [`ActuatorLaw`], that maps what is measured at an
//! instant to the actuator force amplitudes, written into a caller-provided slice without
//! allocation. The solutions apply the forces through the actuators' input matrix (eqs. 26-28;
//! in the first-order system (78) as `x1' = A x1 + B u + d`, see `first_order::synthesis`).
//!
//! Implementations: direct velocity feedback, eq. (87) ([`Feedback`]), and the time-varying LQR
//! with its feedforward ([`Lqr`], designed by `lqr`), and the LQR on the estimate of a
//! Kalman-Bucy observer (`observer::OutputFeedback`), a law with a state of its own that
//! the solutions integrate with the plant ([`ActuatorLaw::state_dim`]). All saturate at the actuators'
//! force limit (`[control] force_limit`).
//!
//! The trait, [`Measured`], the saturation and [`Feedback`] are defined in [`crate::law`], below
//! the formulation that applies them, and re-exported here; this module adds the tabulated law
//! [`Lqr`].

use crate::law::unsaturated;
pub use crate::law::{merged_breakpoints, saturate, ActuatorLaw, Feedback, Measured};

/// A time-varying state feedback with feedforward, `u = sat(u_ff(t) - K(t) (x - x_ref(t)))`,
/// tabulated at `times` and interpolated linearly. `K` is stored row-major per instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Lqr {
    pub times: Vec<f64>,
    pub n_x: usize,
    pub n_u: usize,
    /// `K(t_k)`, `n_u x n_x` row-major, one after the other.
    pub gains: Vec<f64>,
    /// `u_ff(t_k)`, `n_u` each.
    pub feedforward: Vec<f64>,
    /// `x_ref(t_k)`, `n_x` each, or empty (reference zero: the first-order state).
    pub reference: Vec<f64>,
    pub limit: Option<f64>,
    pub enabled: bool,
}

impl Lqr {
    /// Interval index and weight of `t` (clamped to the table).
    fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.times.len();
        if n < 2 || t <= self.times[0] {
            return (0, 0.0);
        }
        if t >= self.times[n - 1] {
            return (n - 2, 1.0);
        }
        let k = self
            .times
            .partition_point(|&s| s <= t)
            .saturating_sub(1)
            .min(n - 2);
        let w = (t - self.times[k]) / (self.times[k + 1] - self.times[k]);
        (k, w)
    }

    /// The gain `K(t)` entry `(i, j)`, interpolated.
    pub fn gain(&self, t: f64, i: usize, j: usize) -> f64 {
        let (k, w) = self.locate(t);
        let at = |k: usize| self.gains[(k * self.n_u + i) * self.n_x + j];
        (1.0 - w) * at(k) + w * at((k + 1).min(self.times.len() - 1))
    }
}

impl Lqr {
    /// The forces before saturation; `false` (and zeros) when the law does not apply.
    fn unsaturated_forces(&self, m: &Measured, out: &mut [f64]) -> bool {
        if !self.enabled || self.times.is_empty() || m.state.len() != self.n_x {
            out.iter_mut().for_each(|o| *o = 0.0);
            return false;
        }
        let (k, w) = self.locate(m.t);
        let k1 = (k + 1).min(self.times.len() - 1);
        let (nx, nu) = (self.n_x, self.n_u);
        for (i, o) in out.iter_mut().enumerate().take(nu) {
            let mut u =
                (1.0 - w) * self.feedforward[k * nu + i] + w * self.feedforward[k1 * nu + i];
            let g0 = &self.gains[(k * nu + i) * nx..(k * nu + i + 1) * nx];
            let g1 = &self.gains[(k1 * nu + i) * nx..(k1 * nu + i + 1) * nx];
            for j in 0..nx {
                let mut x = m.state[j];
                if !self.reference.is_empty() {
                    x -= (1.0 - w) * self.reference[k * nx + j] + w * self.reference[k1 * nx + j];
                }
                u -= ((1.0 - w) * g0[j] + w * g1[j]) * x;
            }
            *o = u;
        }
        true
    }
}

impl ActuatorLaw for Lqr {
    fn forces(&self, m: &Measured, out: &mut [f64]) {
        self.unsaturated_forces(m, out);
        for o in out.iter_mut() {
            *o = saturate(*o, self.limit);
        }
    }
    fn active(&self) -> bool {
        self.enabled
    }
    /// The table's nodes strictly between its first and last time: `K`, `u_ff` and `x_ref`
    /// are linear in time between them (and jump at a torque switch, held twice), so the
    /// right-hand side is smooth on each interval and kinked at the nodes.
    fn breakpoints(&self) -> Vec<f64> {
        if !self.enabled || self.times.len() < 3 {
            return Vec::new();
        }
        let (first, last) = (self.times[0], self.times[self.times.len() - 1]);
        let mut v: Vec<f64> = self
            .times
            .iter()
            .copied()
            .filter(|&t| t > first && t < last)
            .collect();
        v.dedup();
        v
    }
    /// `du/dx = -K(t)` where the force is inside its limit; the law reads the time and the
    /// state only (the tabulated feedforward and reference depend on time).
    fn sensitivities(&self, m: &Measured, _du_dy: &mut [f64], du_dstate: &mut [f64]) -> bool {
        let mut u = vec![0.0; self.n_u];
        if !self.unsaturated_forces(m, &mut u) {
            return true;
        }
        for (i, &ui) in u.iter().enumerate() {
            if unsaturated(ui, self.limit) {
                for j in 0..self.n_x {
                    du_dstate[i * self.n_x + j] = -self.gain(m.t, i, j);
                }
            }
        }
        true
    }
}
