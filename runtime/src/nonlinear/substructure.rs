//! Full nonlinear substructure equations, eqs. (18)-(19), with every term the exact kinetic
//! energy (13) implies (derivation and sympy check: `docs/derivation.md`).
//!
//! With `nu = [V; omega; p]` (dim 6 + n_q) the equations read `Mass(q) nu_dot = rhs`, where
//!
//! ```text
//! Mass(q) = [[m I,     S(q)~^T,         Phibar        ],
//!            [S(q)~,   J(q),            Phitilde + G(q)],
//!            [Phibar^T, (Phitilde+G)^T, M              ]]
//! rhs = [F - m w~V - w~^2 S(q) - 2 w~ Phibar p,
//!        M - S(q)~ w~ V - w~ J(q) w - 2 (Phihat(w) + L(w, q)) p,
//!        Q - K q - Phibar^T w~ V + Phihat(w)^T w - 2 Htilde(w) p - Hbar(w) q]
//! ```
//!
//! NOTE: the paper's (18a)-(18b) keep the `omega_dot` and `p_dot` terms that depend on `q` on the
//! right-hand side and (18b) drops the terms of second order in `q`; here they are all in the
//! state-dependent mass matrix, as (13) implies.

use crate::integrals::Integrals;
use crate::kinematics::skew;
use crate::scalar::{lift33n, lift3n, v3, Lift, Scalar};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The q-dependent inertia of one substructure at one instant (eq. 5 with `u = Phi q`), in
/// scalar `T` (`f64`, or dual numbers for the Jacobian).
#[derive(Debug, Clone)]
pub struct Inertia<T: Scalar = f64> {
    /// `S(q) = S0 + Phibar q` (kg m).
    pub s: Vector3<T>,
    /// `J(q)` about the body-axes origin (kg m^2).
    pub j: Matrix3<T>,
    /// `Phitilde + G(q)`, `G(q) = int rho u~ Phi` (kg m), 3 x n_q.
    pub gamma: DMatrix<T>,
}

/// One substructure of the full nonlinear model, its numbers in `N` (see [`Integrals`]).
#[derive(Debug, Clone)]
pub struct Substructure<N: Scalar = f64> {
    pub ig: Integrals<N>,
}

impl<N: Scalar> Substructure<N> {
    pub fn new(ig: Integrals<N>) -> Self {
        Substructure { ig }
    }

    pub fn n_q(&self) -> usize {
        self.ig.n_q
    }

    /// `S(q)`, `J(q)` and `Phitilde + G(q)` from the constant integrals (no quadrature).
    pub fn inertia<T: Lift<N>>(&self, q: &[T]) -> Inertia<T> {
        let ig = &self.ig;
        let n = ig.n_q;
        if n == 0 {
            return Inertia {
                s: lift3n(&ig.s0),
                j: lift33n(&ig.j0),
                gamma: DMatrix::zeros(3, 0),
            };
        }
        let qv = DVector::from_column_slice(q);
        let s = lift3n::<N, T>(&ig.s0) + v3(T::mat_vec_n(&ig.phi_bar, q).as_slice());
        // G_ab = int rho r_a u_b, W_ab = int rho u_a u_b.
        let mut g = Matrix3::zeros();
        let mut w = Matrix3::zeros();
        let mut nq: [[DVector<T>; 3]; 3] =
            std::array::from_fn(|_| std::array::from_fn(|_| DVector::zeros(n)));
        for a in 0..3 {
            for b in 0..3 {
                g[(a, b)] = T::dot_n(ig.first_moments[a][b].as_slice(), q);
                nq[a][b] = T::tr_mat_vec_n(&ig.n[a][b], q); // (q^T N_ab)^T
                w[(a, b)] = nq[a][b].dot(&qv);
            }
        }
        // int rho (r~^T u~ + u~^T r~) = 2 tr(G) I - G - G^T; int rho u~^T u~ = tr(W) I - W.
        let two = T::c(2.0);
        let j = lift33n::<N, T>(&ig.j0) + Matrix3::identity() * (two * g.trace() + w.trace())
            - g
            - g.transpose()
            - w;
        let mut gamma = T::lift_n(&ig.phi_tilde);
        for (row, (b, c)) in [(1usize, 2usize), (2, 0), (0, 1)].iter().enumerate() {
            let r = &nq[*b][*c] - &nq[*c][*b];
            for k in 0..n {
                gamma[(row, k)] += r[k];
            }
        }
        Inertia { s, j, gamma }
    }

    /// The mass matrix `Mass(q)` of eq. (18), dim (6 + n_q)^2, into `out`.
    pub fn mass_matrix_inplace<T: Lift<N>>(&self, inr: &Inertia<T>, out: &mut DMatrix<T>) {
        let ig = &self.ig;
        let n = ig.n_q;
        out.fill(T::zero());
        let st = skew(&inr.s);
        let m = T::num(ig.mass);
        for i in 0..3 {
            out[(i, i)] = m;
        }
        out.view_mut((0, 3), (3, 3)).copy_from(&st.transpose());
        out.view_mut((3, 0), (3, 3)).copy_from(&st);
        out.view_mut((3, 3), (3, 3)).copy_from(&inr.j);
        if n > 0 {
            for a in 0..3 {
                for k in 0..n {
                    let v = T::num(ig.phi_bar[(a, k)]);
                    out[(a, 6 + k)] = v;
                    out[(6 + k, a)] = v;
                    out[(3 + a, 6 + k)] = inr.gamma[(a, k)];
                    out[(6 + k, 3 + a)] = inr.gamma[(a, k)];
                }
            }
            for k in 0..n {
                for l in 0..n {
                    out[(6 + k, 6 + l)] = T::num(ig.m_q[(k, l)]);
                }
            }
        }
    }

    /// The right-hand side of eq. (18) without the applied loads (which the caller adds:
    /// `F`, `M` about the body-axes origin, `Q`, eq. 28), into `out` (dim 6 + n_q).
    pub fn rhs_inplace<T: Lift<N>>(
        &self,
        inr: &Inertia<T>,
        v: &Vector3<T>,
        w: &Vector3<T>,
        q: &[T],
        p: &[T],
        out: &mut DVector<T>,
    ) {
        let ig = &self.ig;
        let n = ig.n_q;
        let two = T::c(2.0);
        let mut lin = -w.cross(v) * T::num(ig.mass) - w.cross(&w.cross(&inr.s));
        let mut ang = -inr.s.cross(&w.cross(v)) - w.cross(&(inr.j * w));
        if n > 0 {
            let qv = DVector::from_column_slice(q);
            let pv = DVector::from_column_slice(p);
            let phibar_p = T::mat_vec_n(&ig.phi_bar, p);
            lin -= w.cross(&v3(phibar_p.as_slice())) * two;
            // 2 int rho (r + u) x (w x Phi p) = 2 (Phihat(w) p + w (q^T M p) - c), with
            // c_b = sum_a w_a q^T N_ab p.
            let ph = ig.phi_hat(w);
            let php = &ph * &pv;
            let qmp = qv.dot(&T::mat_vec_n(&ig.m_q, p));
            let mut c = Vector3::zeros();
            for a in 0..3 {
                for b in 0..3 {
                    c[b] += w[a] * qv.dot(&T::mat_vec_n(&ig.n[a][b], p));
                }
            }
            ang -= (v3(php.as_slice()) + w * qmp - c) * two;
            let wv = w.cross(v);
            let mut el = -T::mat_vec_n(&ig.k_q, q) - T::tr_mat_vec_n(&ig.phi_bar, wv.as_slice())
                + ph.tr_mul(&DVector::from_column_slice(w.as_slice()))
                - (ig.h_tilde(w) * &pv) * two
                - ig.h_bar(w) * &qv;
            if ig.damped {
                el -= T::mat_vec_n(&ig.c_q, p);
            }
            out.rows_mut(6, n).copy_from(&el);
        }
        out.fixed_rows_mut::<3>(0).copy_from(&lin);
        out.fixed_rows_mut::<3>(3).copy_from(&ang);
    }
}

impl Substructure {
    /// Kinetic energy `1/2 nu^T Mass(q) nu` (J) and strain energy `1/2 q^T K q` (J).
    pub fn energies(&self, inr: &Inertia, nu: &DVector<f64>, q: &[f64]) -> (f64, f64) {
        let n = 6 + self.ig.n_q;
        let mut m = DMatrix::zeros(n, n);
        self.mass_matrix_inplace(inr, &mut m);
        let qv = DVector::from_column_slice(q);
        let strain = if q.is_empty() {
            0.0
        } else {
            0.5 * qv.dot(&(&self.ig.k_q * &qv))
        };
        (0.5 * nu.dot(&(&m * nu)), strain)
    }

    /// Linear momentum and angular momentum about the body-axes origin, body axes:
    /// `m V + w x S(q) + Phibar p` and `S(q) x V + J(q) w + (Phitilde + G(q)) p`.
    pub fn momenta(
        &self,
        inr: &Inertia,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        p: &[f64],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut lin = self.ig.mass * v + w.cross(&inr.s);
        let mut ang = inr.s.cross(v) + inr.j * w;
        if !p.is_empty() {
            let pv = DVector::from_column_slice(p);
            let a = &self.ig.phi_bar * &pv;
            let b = &inr.gamma * &pv;
            lin += Vector3::new(a[0], a[1], a[2]);
            ang += Vector3::new(b[0], b[1], b[2]);
        }
        (lin, ang)
    }
}
