//! The paper's first-order form's constraint (59) as a map of states: the free-joint
//! first-order state `x_free = [U_11, beta_1..beta_N, q; V_11, w_1..w_N, p]` (the nonlinear
//! layout) of a tied state `x_tied = [U_11, beta_1, q; V_11, w_1, p]`, in which every child's
//! rotation perturbation follows its parent's through the hinge:
//!
//! ```text
//! beta_q1 = C_qp0 (beta_p1 + Psi_p(L_pq) q_p)
//! w_q1    = C_qp0 (w_p0~ Psi_p(L_pq) q_p + w_p1 + Psi_p(L_pq) p_p)
//! ```
//!
//! `C_qp0 = C_q0 C_p0^T` and `w_p0` along the zero-order motion. Generic over the model's
//! numbers `N` (see [`Nonlinear`]): the build-time generator traces [`tied_to_free`] for the
//! generated paper form, whose projection (77)-(79) it forms with CasADi's derivatives of this
//! map. [`super::FirstOrder::tied_map`] is the same constraint as the matrix `Pi` and its rate
//! on the generic path.

use crate::kinematics::direction_cosines;
use crate::nonlinear::Nonlinear;
use crate::scalar::{v3, Lift, Scalar};
use nalgebra::{Matrix3, Vector3};

/// `x_free` of the tied state `xt` (dim `2 (6 + n_q)`) at the zero-order state `x0`
/// (`[R_1, theta_1..theta_N, V_1, omega_1..omega_N]`, eq. 45a), eq. (59).
pub fn tied_to_free<N: Scalar, T: Lift<N>>(nl: &Nonlinear<N>, x0: &[T], xt: &[T]) -> Vec<T> {
    let lay = &nl.layout;
    let n = lay.n_bodies;
    let (np0, nqt) = (3 + 3 * n, lay.n_q_total());
    let npt = 6 + nqt;
    let (xi_t, eta_t) = xt.split_at(npt);
    let c: Vec<Matrix3<T>> = (0..n)
        .map(|s| direction_cosines(&v3(&x0[3 + 3 * s..])))
        .collect();
    let w0 = |s: usize| v3(&x0[np0 + 3 + 3 * s..]);
    let mut beta: Vec<Vector3<T>> = Vec::with_capacity(n);
    let mut w: Vec<Vector3<T>> = Vec::with_capacity(n);
    for s in 0..n {
        match nl.parent[s] {
            None => {
                beta.push(v3(&xi_t[3..]));
                w.push(v3(&eta_t[3..]));
            }
            Some(p) => {
                let cqp = c[s] * c[p].transpose();
                let (pq, pp) = if lay.n_q[p] > 0 {
                    let o = 6 + lay.q_off[p];
                    let q = &xi_t[o..o + lay.n_q[p]];
                    let r = &eta_t[o..o + lay.n_q[p]];
                    let psi = &nl.psi_hinge[s];
                    (
                        v3(T::mat_vec_n(psi, q).as_slice()),
                        v3(T::mat_vec_n(psi, r).as_slice()),
                    )
                } else {
                    (Vector3::zeros(), Vector3::zeros())
                };
                beta.push(cqp * (beta[p] + pq));
                w.push(cqp * (w0(p).cross(&pq) + w[p] + pp));
            }
        }
    }
    let block = |t: &[T], rot: &[Vector3<T>]| {
        (t[..3].iter().copied())
            .chain(
                rot.iter()
                    .flat_map(|v| v.iter().copied().collect::<Vec<_>>()),
            )
            .chain(t[6..].iter().copied())
            .collect::<Vec<T>>()
    };
    let mut out = block(xi_t, &beta);
    out.extend(block(eta_t, &w));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::first_order::{FirstOrder, FirstOrderForm};
    use crate::model::Model;
    use nalgebra::DVector;

    /// The map equals the generic path's matrix `Pi` of (59) on every shipped model with a
    /// flexible parent, at a zero-order state and a tied state off every axis.
    #[test]
    fn the_map_is_the_generic_paths_constraint() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
        let mut checked = 0;
        for name in ["three_beam", "hub_arm_3d", "spin_up"] {
            let model = Model::from_file(format!("{dir}/{name}.toml")).unwrap();
            let mut fo = FirstOrder::new(&model, FirstOrderForm::Paper);
            let n = model.bodies.len();
            let x0: Vec<f64> = (0..6 * (n + 1))
                .map(|i| 0.3 * ((i as f64) * 0.77).sin())
                .collect();
            let npt = 6 + fo.nl.layout.n_q_total();
            let xt: Vec<f64> = (0..2 * npt)
                .map(|i| 0.01 * ((i as f64) * 1.3 + 0.2).cos())
                .collect();
            let z = fo.zero_data(0.0, &x0).unwrap();
            let want = fo.tied_map(&z).0 * DVector::from_column_slice(&xt);
            let got = tied_to_free(&fo.nl, &x0, &xt);
            assert_eq!(got.len(), want.len());
            for (i, (g, w)) in got.iter().zip(want.iter()).enumerate() {
                assert!(
                    (g - w).abs() <= 1e-14 * (1.0 + w.abs()),
                    "{name}: entry {i}: {g} vs {w}"
                );
            }
            checked += 1;
        }
        assert_eq!(checked, 3);
    }
}
