//! The change of variables (38) between the free-joint first-order state and the perturbation
//! of the nonlinear state it stands for: the first-order positions
//! `xi = [U_11, beta_1..beta_N, q]` are the nonlinear positions' perturbation
//! `dy = [dR_1, dtheta_1..dtheta_N, q]` through
//!
//! ```text
//! dR_1 = C_10^T U_11,    dtheta_s = D_s0^-1 beta_s,    q unchanged
//! ```
//!
//! (`C_10` the root's zero-order direction cosines, `D_s0` eq. (81) at the zero-order angles),
//! and the velocities `[V_11, w_s, p]` are the nonlinear velocities' perturbation unchanged.
//! Generic over the scalar: the build-time generator traces [`nonlinear_positions`] and
//! [`first_order_rates`] for the generated free-joint first order, which linearizes the traced
//! nonlinear residual along `dy` (`python/expand.py` `first_order_free`); the generic first
//! order forms the same maps as matrices (`FirstOrder::to_free`, [`super::totals`]).

use crate::kinematics::{angular_velocity_matrix, direction_cosines, theta_dot, GimbalLock};
use crate::scalar::{v3, Scalar};

/// `dy` of the first-order positions `xi` (dim `3 + 3 N + n_q`) at the zero-order state `x0`
/// (`[R_1, theta_1..theta_N, V_1, omega_1..omega_N]`, eq. 45a): `[C_10^T U_11, D_s0^-1 beta_s,
/// q]`. `Err`: a zero-order attitude at the 1-2-3 angles' singularity (not checked when
/// `T::TRACED`).
pub fn nonlinear_positions<T: Scalar>(
    x0: &[T],
    xi: &[T],
    n_bodies: usize,
) -> Result<Vec<T>, (usize, GimbalLock)> {
    let c1 = direction_cosines(&v3(&x0[3..]));
    let mut out: Vec<T> = (c1.transpose() * v3(xi)).iter().copied().collect();
    for s in 0..n_bodies {
        let o = 3 + 3 * s;
        let d = theta_dot(&v3(&x0[o..]), &v3(&xi[o..])).map_err(|g| (s, g))?;
        out.extend(d.iter().copied());
    }
    out.extend_from_slice(&xi[3 + 3 * n_bodies..]);
    Ok(out)
}

/// The first-order rates of the rates `r` of the nonlinear positions' perturbation (dim
/// `3 + 3 N + n_q`) at the zero-order state `x0`, the inverse map of [`nonlinear_positions`]
/// applied to rates: `[C_10 r_R, D_s0 r_theta_s, r_q]`. (The rate of `xi` also has the map's
/// own rate along the zero-order motion, which the caller subtracts from `r` first.)
pub fn first_order_rates<T: Scalar>(x0: &[T], r: &[T], n_bodies: usize) -> Vec<T> {
    let c1 = direction_cosines(&v3(&x0[3..]));
    let mut out: Vec<T> = (c1 * v3(r)).iter().copied().collect();
    for s in 0..n_bodies {
        let o = 3 + 3 * s;
        let d = angular_velocity_matrix(&v3(&x0[o..])) * v3(&r[o..]);
        out.extend(d.iter().copied());
    }
    out.extend_from_slice(&r[3 + 3 * n_bodies..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The two maps are inverse to each other at a zero-order state off every axis, and the
    /// angle part is `D^-1` (eq. 81) as `theta_dot` computes it.
    #[test]
    fn the_maps_are_inverse() {
        let n = 3;
        let x0: Vec<f64> = (0..6 * (n + 1))
            .map(|i| 0.4 * ((i as f64) * 0.9).sin())
            .collect();
        let xi: Vec<f64> = (0..3 + 3 * n + 5)
            .map(|i| 0.01 * ((i as f64) * 1.7).cos())
            .collect();
        let dy = nonlinear_positions(&x0, &xi, n).unwrap();
        let back = first_order_rates(&x0, &dy, n);
        for (a, b) in back.iter().zip(&xi) {
            assert!((a - b).abs() <= 1e-15, "{a} vs {b}");
        }
        // The root's position perturbation is rotated, its norm kept.
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm(&dy[..3]) - norm(&xi[..3])).abs() < 1e-16);
    }
}
