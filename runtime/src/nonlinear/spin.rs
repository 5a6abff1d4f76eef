//! Spinning bodies: held and prescribed velocities in the projected equations, and
//! the frozen-rate stiffness check that detects the centrifugal softening of the small-deflection
//! model (eq. 18 has no foreshortening, so a beam spinning faster than its first bending
//! frequency has an indefinite effective stiffness `K + H-bar(omega)` and its response grows
//! without bound; docs/derivation.md "Centrifugal stiffening").

use super::Nonlinear;
use crate::dynamics::DynamicsError;
use crate::integrals::Integrals;
use crate::scalar::Scalar;
use nalgebra::{DMatrix, DVector, Vector3};

/// Holds velocities of the projected system `a v_dot = b`: every index in `locked` gets
/// `v_dot_i = 0`, except those in `known`, which get the given acceleration; the columns of
/// the known accelerations move to the right-hand side first, so that the free equations see
/// them as inputs.
pub fn hold<T: Scalar>(
    a: &mut DMatrix<T>,
    b: &mut DVector<T>,
    locked: &[usize],
    known: &[(usize, T)],
) {
    for &(i, acc) in known {
        if acc != T::zero() {
            b.axpy(-acc, &a.column(i), T::one());
        }
    }
    for &i in locked {
        a.row_mut(i).fill(T::zero());
        a.column_mut(i).fill(T::zero());
        a[(i, i)] = T::one();
        b[i] = T::zero();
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
        for s in self.spin_checked() {
            let Some(spin) = self.softened(s, &omega(s)) else {
                continue;
            };
            let w1 = self.first_frequency[s].unwrap_or(0.0);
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

    /// The bodies the hard check covers: the one whose rotation is prescribed. There the
    /// frozen-rate criterion is exact (the spin is given, nothing couples back); on a free hinge
    /// the body's own rotation couples with its elastic motion and the criterion is only a hint
    /// (see [`Self::spin_hint`]).
    fn spin_checked(&self) -> impl Iterator<Item = usize> + '_ {
        self.prescribed.iter().map(|_| 0)
    }

    /// `Some(spin across the beam)` when body `s`'s frozen-rate effective stiffness at body rate
    /// `w` is not positive definite.
    fn softened(&self, s: usize, w: &Vector3<f64>) -> Option<f64> {
        // Only the spin across the beam (about body y and z) counts: a spin about the beam's
        // own axis x also softens K + H-bar, but it couples the two bending directions through
        // the gyroscopic H-tilde(omega_x) (a whirling shaft), so an indefinite stiffness does not
        // mean divergence there. Across the beam H-tilde vanishes on the elastic coordinates.
        let w1 = self.first_frequency[s]?;
        let w = Vector3::new(0.0, w.y, w.z);
        let spin = w.norm();
        // Cheap exit: the softening -H-bar is at most |omega|^2 M_s <= |omega|^2 / w1^2 K_s.
        if spin < 0.5 * w1 {
            return None;
        }
        let k = self.subs[s].ig.k_effective(&w, self.stiffening);
        k.cholesky().is_none().then_some(spin)
    }

    /// Adds to a stopped run's message which beams, if any, spin across their axis faster than
    /// their effective stiffness allows (`omega(s)` the body rates), with the fix.
    pub fn spin_hint(
        &self,
        mut e: DynamicsError,
        omega: impl Fn(usize) -> Vector3<f64>,
    ) -> DynamicsError {
        for s in 0..self.subs.len() {
            if let Some(spin) = self.softened(s, &omega(s)) {
                e.message.push_str(&format!(
                    "; note: body `{}` spins across its axis at {spin:.4} rad/s, where its \
                     frozen-rate effective stiffness is not positive definite (first clamped \
                     bending frequency {:.4} rad/s){}",
                    self.names[s],
                    self.first_frequency[s].unwrap_or(0.0),
                    if self.stiffening {
                        ""
                    } else {
                        ": the model lacks the centrifugal stiffening of a spinning beam; if the \
                         maneuver itself spins the body that fast (rather than a run that \
                         diverged, whose rates grew with it), `geometric_stiffening = true` in \
                         `[simulation]` adds it"
                    }
                ));
            }
        }
        e
    }
}
