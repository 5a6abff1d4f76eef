//! Spinning bodies (issue 5): held and prescribed velocities in the projected equations, and
//! the frozen-rate stiffness check that detects the centrifugal softening of the small-deflection
//! model (eq. 18 has no foreshortening, so a beam spinning faster than its first bending
//! frequency has an indefinite effective stiffness `K + H-bar(omega)` and its response grows
//! without bound; docs/derivation.md "Centrifugal stiffening").

use super::Nonlinear;
use crate::dynamics::DynamicsError;
use crate::integrals::Integrals;
use nalgebra::{DMatrix, DVector, Vector3};

/// Holds velocities of the projected system `a v_dot = b`: every index in `locked` gets
/// `v_dot_i = 0`, except those in `known`, which get the given acceleration; the columns of
/// the known accelerations move to the right-hand side first, so that the free equations see
/// them as inputs.
pub fn hold(a: &mut DMatrix<f64>, b: &mut DVector<f64>, locked: &[usize], known: &[(usize, f64)]) {
    for &(i, acc) in known {
        if acc != 0.0 {
            b.axpy(-acc, &a.column(i), 1.0);
        }
    }
    for &i in locked {
        a.row_mut(i).fill(0.0);
        a.column_mut(i).fill(0.0);
        a[(i, i)] = 1.0;
        b[i] = 0.0;
    }
    for &(i, acc) in known {
        b[i] = acc;
    }
}

/// The lowest natural frequency of a body's elastic coordinates with its origin clamped,
/// `sqrt(min eig(M_s^-1 K_s))` (rad/s); `None` for a rigid body.
pub fn first_frequency(ig: &Integrals) -> Option<f64> {
    if ig.n_q == 0 {
        return None;
    }
    let l = ig.m_q.clone().cholesky()?.l();
    let li = l.try_inverse()?;
    let a = &li * &ig.k_q * li.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let lo = a.symmetric_eigenvalues().min();
    Some(lo.max(0.0).sqrt())
}

impl Nonlinear {
    /// Stops a run when some beam's frozen-rate effective stiffness
    /// [`Integrals::k_effective`] at its current spin across the beam (the y, z components of
    /// `omega(s)`) is not positive definite: the elastic equations then have an exponentially
    /// growing solution. `solution`
    /// names the solution in the message.
    pub fn check_spin_stiffness(
        &self,
        t: f64,
        omega: impl Fn(usize) -> Vector3<f64>,
        solution: &str,
    ) -> Result<(), DynamicsError> {
        if !self.stiffness_check {
            return Ok(());
        }
        for (s, sub) in self.subs.iter().enumerate() {
            let Some(w1) = self.first_frequency[s] else {
                continue;
            };
            // Only the spin across the beam (about body y and z) counts: a spin about the beam's
            // own axis x also softens K + H-bar, but it couples the two bending directions
            // through the gyroscopic H-tilde(omega_x) (a whirling shaft), so an indefinite
            // stiffness does not mean divergence there. Across the beam H-tilde vanishes on the
            // elastic coordinates and the frozen-rate criterion is exact.
            let w = omega(s);
            let w = Vector3::new(0.0, w.y, w.z);
            let spin = w.norm();
            // Cheap exit: the softening -H-bar is at most |omega|^2 M_s <= |omega|^2 / w1^2 K_s.
            if spin < 0.5 * w1 {
                continue;
            }
            if sub.ig.k_effective(&w, self.stiffening).cholesky().is_some() {
                continue;
            }
            let message = if self.stiffening {
                format!(
                    "body `{}`: the frozen-rate effective stiffness K + H-bar(omega) + K_g(omega) \
                     is not positive definite at the spin rate {spin:.4} rad/s (first clamped \
                     bending frequency {w1:.4} rad/s): the {solution} elastic equations are \
                     unstable about this spin even with the geometric stiffening; reduce the spin \
                     rate",
                    self.names[s]
                )
            } else {
                format!(
                    "body `{}`: the spin rate {spin:.4} rad/s has passed the first clamped \
                     bending frequency {w1:.4} rad/s and the frozen-rate effective stiffness \
                     K + H-bar(omega) is no longer positive definite: the {solution} model \
                     (small deflections, eq. 12, no foreshortening) lacks the centrifugal \
                     stiffening of a spinning beam, so its elastic response would grow without \
                     bound; set `geometric_stiffening = true` in `[simulation]` to add it",
                    self.names[s]
                )
            };
            return Err(DynamicsError { t, message });
        }
        Ok(())
    }
}
