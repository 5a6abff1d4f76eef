//! First-order substructure equations, eqs. (35)-(41), as re-derived in `docs/derivation.md`
//! Sec. 5: the linearization of the full nonlinear equations (18*) of one body about its
//! zero-order (rigid-body) motion.
//!
//! With the zero-order state `V = V0, w = w0, q = 0, p = 0`, zero-order accelerations
//! `V0_dot, w0_dot` (`p0_dot = 0`) and zero-order loads (forces `f_i0` at `r_i`, torques `m_j0` at
//! `r_j`), the perturbations `V1, w1, q, p` and first-order loads `f_i1, m_j1` obey
//!
//! ```text
//! M_s1 x_dot_s1 = C_s1 x_s1 + B_s1 f_s1 + d_s1,    x_s1 = [U1, beta1, q, V1, w1, p]   (40), (39a)
//!
//! M_s1 = diag(I, I, I, Mass(0))                                                          (41a)
//! C_s1 = [[-w0~, -V0~, 0,       I,            0,         0              ],              (41b)
//!         [0,     -w0~, 0,       0,            I,         0              ],
//!         [0,     0,    0,       0,            0,         I              ],
//!         [0,     0,    -Aleph,  -m w0~,       -Gamma,    -2 w0~ Phibar  ],
//!         [0,     0,    -Xi,     -S0~ w0~,     -Delta,    -2 Phihat(w0)  ],
//!         [0,     0,    -K_hat,  -Phibar^T w0~, -Upsilon, -2 Htilde(w0) - C_s]]
//! B_s1 = [0; 0; 0; [I .. 0 ..]; [r_i~ .. I ..]; [Phi(r_i)^T .. Psi(r_j)^T ..]]             (41c)
//! d_s1 = [0; 0; 0; delta]                                                               (41d)
//! ```
//!
//! The kinematic rows are (38) and `q_dot = p` (19). The q-column of the dynamic rows holds
//! `d rhs/dq + d loads/dq - d(Mass(q) nu0_dot)/dq`: the q-dependent part of the mass matrix
//! times the known zero-order accelerations is why `w0_dot`, `V0_dot` appear in `Aleph`, `Xi`
//! and `K_hat` (the paper's `Phihat(w0_dot)`, `Htilde(w0_dot)`).
//!
//! Corrections to the printed (35)-(36) (OCR copy; derivation Sec. 5, sympy checks E2-E5):
//! - symbols: `Phibar`, `Phitilde`, `Phihat` are all printed as `Phi-tilde`; each function below
//!   says which one it uses;
//! - `Aleph_s` has no `sum f~_i0 Phi(r_i)` term: it belongs in `Xi_s` (it comes from the moment
//!   arm `(Phi(r_i) q)~ f_i0` of (28b); the resultant force (28a) does not depend on `q`);
//! - in `Aleph_s` and `Xi_s` the printed `(w0~ + w0~^2)` is `(w0_dot~ + w0~^2)`;
//! - in `Xi_s` the printed `([V0~ w0~] - V0~)` is `((V0~ w0)~ - V0_dot~)`;
//! - in `delta_s1` the printed `Phitilde w0_dot` is `Phitilde^T w0_dot`;
//! - the residual `delta` is kept in all `6 + n_q` dynamic rows (see [`FirstOrderSubstructure::delta`]).

use super::synthesis::BodyBlocks;
use crate::integrals::Integrals;
use crate::kinematics::skew;
use crate::nonlinear::Substructure;
use crate::scalar::{lift3, lift33, Scalar};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The zero-order motion of one substructure at one instant (body axes): `V0` (m/s), `w0`
/// (rad/s) and their time derivatives as the zero-order problem (30) gives them, in the scalar
/// `T` of the evaluation (`f64`, or dual numbers for the perturbed Jacobian's zero-order
/// columns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroOrderMotion<T: Scalar = f64> {
    pub v0: Vector3<T>,
    pub w0: Vector3<T>,
    pub v0_dot: Vector3<T>,
    pub w0_dot: Vector3<T>,
}

/// A point actuator (eq. 28): its location `r_i` in body axes (m), `Phi(r_i)` (dim 3 x n_q) and
/// the zero-order force `f_i0` it applies (N, body axes).
#[derive(Debug, Clone, PartialEq)]
pub struct ForcePoint {
    pub r: Vector3<f64>,
    pub phi: DMatrix<f64>,
    pub f0: Vector3<f64>,
}

/// A torquer (eq. 28): its location `r_j` in body axes (m), `Psi(r_j)` (dim 3 x n_q) and the
/// zero-order torque `m_j0` it applies (N m, body axes).
#[derive(Debug, Clone, PartialEq)]
pub struct TorquePoint {
    pub r: Vector3<f64>,
    pub psi: DMatrix<f64>,
    pub m0: Vector3<f64>,
}

/// `xi = r_x / l` for a beam; `None` for a rigid body (whose shape matrices have 0 columns).
fn beam_xi(ig: &Integrals, r: &Vector3<f64>) -> Option<f64> {
    ig.basis.as_ref().map(|b| r.x / b.length)
}

impl ForcePoint {
    /// A force point with `Phi(r)` evaluated from the body's shape functions at `xi = r_x / l`.
    pub fn on_body(ig: &Integrals, r: Vector3<f64>, f0: Vector3<f64>) -> ForcePoint {
        let phi = match beam_xi(ig, &r) {
            Some(xi) => ig.phi_at(xi),
            None => DMatrix::zeros(3, 0),
        };
        ForcePoint { r, phi, f0 }
    }
}

impl TorquePoint {
    /// A torque point with `Psi(r)` evaluated from the body's shape functions at `xi = r_x / l`.
    pub fn on_body(ig: &Integrals, r: Vector3<f64>, m0: Vector3<f64>) -> TorquePoint {
        let psi = match beam_xi(ig, &r) {
            Some(xi) => ig.psi_at(xi),
            None => DMatrix::zeros(3, 0),
        };
        TorquePoint { r, psi, m0 }
    }
}

/// The first-order equations of one substructure about a given zero-order motion.
///
/// The actuator and torquer points fix the columns of `B_s1` (3 per force, then 3 per torque,
/// eq. 39b); their zero-order loads enter `Xi_s` and the residual `delta`.
#[derive(Debug, Clone)]
pub struct FirstOrderSubstructure<'a, T: Scalar = f64> {
    pub ig: &'a Integrals,
    pub zero: ZeroOrderMotion<T>,
    pub forces: Vec<ForcePoint>,
    pub torques: Vec<TorquePoint>,
}

/// `v` as an n-vector (for products with run-time sized matrices).
fn dvec<T: Scalar>(v: &Vector3<T>) -> DVector<T> {
    DVector::from_column_slice(v.as_slice())
}

/// A 3x3 matrix as a run-time sized one.
fn dm3<T: Scalar>(a: &Matrix3<T>) -> DMatrix<T> {
    DMatrix::from_column_slice(3, 3, a.as_slice())
}

/// `a (3x3) * b (3 x n)` for a constant `b`.
fn mul3<T: Scalar>(a: &Matrix3<T>, b: &DMatrix<f64>) -> DMatrix<T> {
    T::mul_const(&dm3(a), b)
}

/// `b^T d` for a constant `b` (3 x n) and a 3-vector `d` in `T`.
fn tr3<T: Scalar>(b: &DMatrix<f64>, d: &Vector3<T>) -> DVector<T> {
    T::tr_mat_vec(b, d.as_slice())
}

impl<'a, T: Scalar> FirstOrderSubstructure<'a, T> {
    /// The first-order equations of the body with integrals `ig` about the motion `zero`, with
    /// point actuators `forces` and torquers `torques` (each with its zero-order load). The
    /// shape matrices must be 3 x n_q.
    pub fn new(
        ig: &'a Integrals,
        zero: ZeroOrderMotion<T>,
        forces: Vec<ForcePoint>,
        torques: Vec<TorquePoint>,
    ) -> Self {
        for f in &forces {
            assert_eq!(f.phi.shape(), (3, ig.n_q), "Phi(r_i) must be 3 x n_q");
        }
        for t in &torques {
            assert_eq!(t.psi.shape(), (3, ig.n_q), "Psi(r_j) must be 3 x n_q");
        }
        FirstOrderSubstructure {
            ig,
            zero,
            forces,
            torques,
        }
    }

    /// Number of elastic coordinates `n_q`.
    pub fn n_q(&self) -> usize {
        self.ig.n_q
    }

    /// Dimension of `x_s1`, `12 + 2 n_q` (eq. 39a).
    pub fn n_x(&self) -> usize {
        12 + 2 * self.ig.n_q
    }

    /// Dimension of `f_s1`, `3 (n_forces + n_torques)` (eq. 39b).
    pub fn n_f(&self) -> usize {
        3 * (self.forces.len() + self.torques.len())
    }

    // ---- the named matrices of (36) ----------------------------------------------------------

    /// `Gamma_s = S0~ w0~ - 2 w0~ S0~ - m V0~` (3x3), eq. (36), the `w1` column of the
    /// translational row (35a). Correct as printed.
    pub fn gamma_s(&self) -> Matrix3<T> {
        let (s, w) = (skew(&lift3::<T>(&self.ig.s0)), skew(&self.zero.w0));
        s * w - w * T::c(2.0) * s - skew(&self.zero.v0) * T::c(self.ig.mass)
    }

    /// `Aleph_s = (w0_dot~ + w0~^2) Phibar` (3 x n_q), eq. (36), the `q` column of (35a).
    ///
    /// Corrected: the print has `(w0~ + w0~^2)` (lost dot) and `Phi-tilde` for `Phibar`, and adds
    /// `sum_i f~_i0 Phi(r_i)`, which belongs in [`Self::xi_s`]: the resultant force (28a) does
    /// not depend on `q`.
    pub fn aleph_s(&self) -> DMatrix<T> {
        let w = skew(&self.zero.w0);
        mul3(&(skew(&self.zero.w0_dot) + w * w), &self.ig.phi_bar)
    }

    /// `Delta_s = 2 w0~ J0 + J0 w0~ - (tr J0) w0~ - S0~ V0~` (3x3), eq. (36), the `w1` column of
    /// the rotational row (35b). Correct as printed (`(J0 w0)~ = (tr J0) w0~ - J0 w0~ - w0~ J0`).
    pub fn delta_s(&self) -> Matrix3<T> {
        let (j, w) = (lift33::<T>(&self.ig.j0), skew(&self.zero.w0));
        w * T::c(2.0) * j + j * w
            - w * T::c(self.ig.j0.trace())
            - skew(&lift3::<T>(&self.ig.s0)) * skew(&self.zero.v0)
    }

    /// `Xi_s = ((V0~ w0)~ - V0_dot~) Phibar + 2 Phihat(w0_dot) + 2 w0~ Phihat(w0)
    ///        - (w0_dot~ + w0~^2) Phitilde + sum_i f~_i0 Phi(r_i)` (3 x n_q), eq. (36), the `q`
    /// column of (35b).
    ///
    /// Corrected: the print has `([V0~ w0~] - V0~)` for `((V0~ w0)~ - V0_dot~)` (lost dot),
    /// `(w0~ + w0~^2)` for `(w0_dot~ + w0~^2)`, and lacks the force term `sum f~_i0 Phi(r_i)`
    /// (printed in `Aleph_s`; it comes from the moment arm `(Phi(r_i) q)~ f_i0`, eq. 28b).
    /// Sources of the terms: `-(Phibar q)~ w0~ V0` and `-w0~ J1(q) w0` from the right-hand side,
    /// `-(Phibar q)~ V0_dot - J1(q) w0_dot` from the mass matrix, `J1(q) w = 2 Phihat(w) q - w~ Phitilde q`.
    pub fn xi_s(&self) -> DMatrix<T> {
        let ig = self.ig;
        let z = &self.zero;
        let w = skew(&z.w0);
        let mut xi = mul3(
            &(skew(&(skew(&z.v0) * z.w0)) - skew(&z.v0_dot)),
            &ig.phi_bar,
        );
        xi += ig.phi_hat(&z.w0_dot) * T::c(2.0);
        xi += dm3(&(w * T::c(2.0))) * ig.phi_hat(&z.w0);
        xi -= mul3(&(skew(&z.w0_dot) + w * w), &ig.phi_tilde);
        for f in &self.forces {
            xi += mul3(&lift33::<T>(&skew(&f.f0)), &f.phi);
        }
        xi
    }

    /// `Upsilon_s = -Phitilde^T w0~ - 2 Phihat(w0)^T - Phibar^T V0~` (n_q x 3), eq. (36), the `w1`
    /// column of the elastic row (35c). Correct as printed once the symbols are identified
    /// (printed `T~_s`, with `Phi-tilde` standing for all three matrices).
    pub fn upsilon_s(&self) -> DMatrix<T> {
        let ig = self.ig;
        let w = dm3(&skew(&self.zero.w0));
        let v = dm3(&skew(&self.zero.v0));
        -(T::const_tr_mul(&ig.phi_tilde, &w))
            - ig.phi_hat(&self.zero.w0).transpose() * T::c(2.0)
            - T::const_tr_mul(&ig.phi_bar, &v)
    }

    /// `K-hat_s = K + Hbar(w0) + Htilde(w0_dot)` (n_q x n_q), eq. (36), the `q` column of (35c).
    /// Correct as printed once `Hbar` (printed `H-tilde`) and the dot of `w0_dot` are read;
    /// `Htilde(w0_dot) q = G(q)^T w0_dot` is the mass matrix's q-dependent part.
    pub fn k_hat_s(&self) -> DMatrix<T> {
        let ig = self.ig;
        T::lift(&ig.k_q) + ig.h_bar(&self.zero.w0) + ig.h_tilde(&self.zero.w0_dot)
    }

    /// `delta_s1 = -Phibar^T (V0_dot + w0~ V0) - Phitilde^T w0_dot + Phihat(w0)^T w0
    ///            + sum_i Phi(r_i)^T f_i0 + sum_j Psi(r_j)^T m_j0` (n_q), eq. (36): the elastic
    /// rows of [`Self::delta`]. Corrected: the print has `Phitilde w0_dot` for
    /// `Phitilde^T w0_dot`.
    pub fn delta_s1(&self) -> DVector<T> {
        let ig = self.ig;
        let z = &self.zero;
        let mut d = -tr3(&ig.phi_bar, &(z.v0_dot + z.w0.cross(&z.v0)))
            - tr3(&ig.phi_tilde, &z.w0_dot)
            + ig.phi_hat(&z.w0).tr_mul(&dvec(&z.w0));
        for f in &self.forces {
            d += f.phi.tr_mul(&dvec(&f.f0)).map(T::c);
        }
        for t in &self.torques {
            d += t.psi.tr_mul(&dvec(&t.m0)).map(T::c);
        }
        d
    }

    /// The zero-order residual of all `6 + n_q` dynamic rows,
    /// `delta = rhs(V0, w0, 0, 0) + loads0 - Mass(0) nu0_dot` with `nu0_dot = [V0_dot; w0_dot; 0]`.
    ///
    /// NOTE: the paper's `d_s1` (41d) keeps only the elastic rows ([`Self::delta_s1`]). The rigid
    /// rows vanish for a free body that follows the zero-order equations (30); for a body in a
    /// chain they are the hinge reactions of the zero-order maneuver (the zero-order synthesis
    /// solves for the whole chain, not body by body), which the paper drops. They are kept here so
    /// that the synthesis can cancel them with its own constraint forces.
    pub fn delta(&self) -> DVector<T> {
        let ig = self.ig;
        let z = &self.zero;
        let (s, w, m, j0) = (lift3::<T>(&ig.s0), z.w0, T::c(ig.mass), lift33::<T>(&ig.j0));
        let mut force =
            -(w.cross(&z.v0) * m) - w.cross(&w.cross(&s)) - z.v0_dot * m - z.w0_dot.cross(&s); // S0~^T w0_dot = w0_dot x S0
        let mut moment =
            -s.cross(&w.cross(&z.v0)) - w.cross(&(j0 * w)) - s.cross(&z.v0_dot) - j0 * z.w0_dot;
        for f in &self.forces {
            force += lift3::<T>(&f.f0);
            moment += lift3::<T>(&f.r.cross(&f.f0));
        }
        for t in &self.torques {
            moment += lift3::<T>(&t.m0);
        }
        let mut d = DVector::zeros(6 + ig.n_q);
        d.fixed_rows_mut::<3>(0).copy_from(&force);
        d.fixed_rows_mut::<3>(3).copy_from(&moment);
        d.rows_mut(6, ig.n_q).copy_from(&self.delta_s1());
        d
    }

    // ---- the unnamed blocks of (41b) ---------------------------------------------------------
    // Rows are named by the acceleration they carry (V_dot: 35a, w_dot: 35b, p_dot: 35c),
    // columns by the state they multiply.

    /// `-m w0~` (3x3), the `V1` column of (35a).
    pub fn c_vv(&self) -> Matrix3<T> {
        skew(&self.zero.w0) * T::c(-self.ig.mass)
    }

    /// `-2 w0~ Phibar` (3 x n_q), the `p` column of (35a).
    pub fn c_vp(&self) -> DMatrix<T> {
        mul3(&(skew(&self.zero.w0) * T::c(-2.0)), &self.ig.phi_bar)
    }

    /// `-S0~ w0~` (3x3), the `V1` column of (35b).
    pub fn c_wv(&self) -> Matrix3<T> {
        -skew(&lift3::<T>(&self.ig.s0)) * skew(&self.zero.w0)
    }

    /// `-2 Phihat(w0)` (3 x n_q), the `p` column of (35b) (printed `2 Phi-tilde(w0)`).
    pub fn c_wp(&self) -> DMatrix<T> {
        self.ig.phi_hat(&self.zero.w0) * T::c(-2.0)
    }

    /// `-Phibar^T w0~` (n_q x 3), the `V1` column of (35c).
    pub fn c_pv(&self) -> DMatrix<T> {
        -T::const_tr_mul(&self.ig.phi_bar, &dm3(&skew(&self.zero.w0)))
    }

    /// `-2 Htilde(w0) - C_s` (n_q x n_q), the `p` column of (35c), with the modal damping
    /// [`Integrals::c_q`].
    pub fn c_pp(&self) -> DMatrix<T> {
        self.ig.h_tilde(&self.zero.w0) * T::c(-2.0) - T::lift(&self.ig.c_q)
    }

    // ---- the state matrices (41) -------------------------------------------------------------

    /// `M_s0 = Mass(0) = [[m I, S0~^T, Phibar], [S0~, J0, Phitilde], [Phibar^T, Phitilde^T, M]]`,
    /// dim (6 + n_q)^2: the dynamic block of (41a) (the print shows `Phi-tilde` for `Phibar`).
    pub fn m_s0(&self) -> DMatrix<T> {
        let ig = self.ig;
        let n = ig.n_q;
        let mut m = DMatrix::zeros(6 + n, 6 + n);
        let st = skew(&ig.s0);
        m.view_mut((0, 0), (3, 3))
            .copy_from(&(Matrix3::identity() * ig.mass));
        m.view_mut((0, 3), (3, 3)).copy_from(&st.transpose());
        m.view_mut((3, 0), (3, 3)).copy_from(&st);
        m.view_mut((3, 3), (3, 3)).copy_from(&ig.j0);
        m.view_mut((0, 6), (3, n)).copy_from(&ig.phi_bar);
        m.view_mut((6, 0), (n, 3))
            .copy_from(&ig.phi_bar.transpose());
        m.view_mut((3, 6), (3, n)).copy_from(&ig.phi_tilde);
        m.view_mut((6, 3), (n, 3))
            .copy_from(&ig.phi_tilde.transpose());
        m.view_mut((6, 6), (n, n)).copy_from(&ig.m_q);
        T::lift(&m)
    }

    /// First-order substructure mass matrix, eq. (41a), dim (12 + 2 n_q)^2:
    /// `diag(I_3, I_3, I_nq, M_s0)`.
    pub fn m_s1(&self) -> DMatrix<T> {
        let n = self.ig.n_q;
        let mut m = DMatrix::identity(self.n_x(), self.n_x());
        m.view_mut((6 + n, 6 + n), (6 + n, 6 + n))
            .copy_from(&self.m_s0());
        m
    }

    /// First-order substructure state matrix, eq. (41b), into `out` (dim (12 + 2 n_q)^2), with
    /// the kinematic rows (38) `U1_dot = -w0~ U1 - V0~ beta1 + V1`, `beta1_dot = -w0~ beta1 + w1`
    /// and `q_dot = p`. State order `[U1, beta1, q, V1, w1, p]` (39a).
    pub fn c_s1_inplace(&self, out: &mut DMatrix<T>) {
        let n = self.ig.n_q;
        assert_eq!(out.shape(), (self.n_x(), self.n_x()));
        let (iu, ib, iq, iv, iw, ip) = (0, 3, 6, 6 + n, 9 + n, 12 + n);
        let w = skew(&self.zero.w0);
        let i3 = Matrix3::identity();
        out.fill(T::zero());
        // Kinematic rows (38), (19).
        out.view_mut((iu, iu), (3, 3)).copy_from(&-w);
        out.view_mut((iu, ib), (3, 3))
            .copy_from(&-skew(&self.zero.v0));
        out.view_mut((iu, iv), (3, 3)).copy_from(&i3);
        out.view_mut((ib, ib), (3, 3)).copy_from(&-w);
        out.view_mut((ib, iw), (3, 3)).copy_from(&i3);
        out.view_mut((iq, ip), (n, n))
            .copy_from(&DMatrix::identity(n, n));
        // Dynamic rows (35a)-(35c).
        let (rv, rw, rp) = (iv, iw, ip);
        out.view_mut((rv, iq), (3, n)).copy_from(&-self.aleph_s());
        out.view_mut((rv, iv), (3, 3)).copy_from(&self.c_vv());
        out.view_mut((rv, iw), (3, 3)).copy_from(&-self.gamma_s());
        out.view_mut((rv, ip), (3, n)).copy_from(&self.c_vp());
        out.view_mut((rw, iq), (3, n)).copy_from(&-self.xi_s());
        out.view_mut((rw, iv), (3, 3)).copy_from(&self.c_wv());
        out.view_mut((rw, iw), (3, 3)).copy_from(&-self.delta_s());
        out.view_mut((rw, ip), (3, n)).copy_from(&self.c_wp());
        out.view_mut((rp, iq), (n, n)).copy_from(&-self.k_hat_s());
        out.view_mut((rp, iv), (n, 3)).copy_from(&self.c_pv());
        out.view_mut((rp, iw), (n, 3)).copy_from(&-self.upsilon_s());
        out.view_mut((rp, ip), (n, n)).copy_from(&self.c_pp());
    }

    /// Allocating wrapper of [`Self::c_s1_inplace`].
    pub fn c_s1(&self) -> DMatrix<T> {
        let mut c = DMatrix::zeros(self.n_x(), self.n_x());
        self.c_s1_inplace(&mut c);
        c
    }

    /// First-order input matrix, eq. (41c), dim (12 + 2 n_q) x 3 (n_forces + n_torques): per
    /// force `f_i1` the columns `[0; 0; 0; I; r_i~; Phi(r_i)^T]`, then per torque `m_j1` the
    /// columns `[0; 0; 0; 0; I; Psi(r_j)^T]` (eq. 39b order). The moment arm is `r_i`: its
    /// elastic part `Phi(r_i) q` times `f_i1` is of second order.
    pub fn b_s1(&self) -> DMatrix<T> {
        let n = self.ig.n_q;
        let (rv, rw, rp) = (6 + n, 9 + n, 12 + n);
        let mut b = DMatrix::zeros(self.n_x(), self.n_f());
        for (k, f) in self.forces.iter().enumerate() {
            let c = 3 * k;
            b.view_mut((rv, c), (3, 3)).copy_from(&Matrix3::identity());
            b.view_mut((rw, c), (3, 3)).copy_from(&skew(&f.r));
            b.view_mut((rp, c), (n, 3)).copy_from(&f.phi.transpose());
        }
        for (k, t) in self.torques.iter().enumerate() {
            let c = 3 * (self.forces.len() + k);
            b.view_mut((rw, c), (3, 3)).copy_from(&Matrix3::identity());
            b.view_mut((rp, c), (n, 3)).copy_from(&t.psi.transpose());
        }
        T::lift(&b)
    }

    /// First-order disturbance vector, eq. (41d), dim 12 + 2 n_q: `[0; 0; 0; delta]`, with the
    /// full residual [`Self::delta`] in the dynamic rows (the paper keeps only `delta_s1`).
    pub fn d_s1(&self) -> DVector<T> {
        let n = self.ig.n_q;
        let mut d = DVector::zeros(self.n_x());
        d.rows_mut(6 + n, 6 + n).copy_from(&self.delta());
        d
    }
}

/// The dynamic rows of (41) for the synthesis, without applied loads (the caller adds the
/// zero-order loads to `r0`): `M0 nu1_dot = C_nu nu1 + C_q q + r0` with `nu1 = [V1; w1; p]`,
/// `M0 = Mass(0)` (41a), `C_nu` the `[V1, w1, p]` columns and `C_q` the `q` column of the
/// dynamic rows of `C_s1` (41b), `r0` = [`FirstOrderSubstructure::delta`] with no loads.
///
/// NOTE: loads whose moment arm is elastic (point forces with a zero-order value) add
/// `-sum f~_i0 Phi(r_i)` to the rotational rows of `C_q` (the force term of `Xi_s`); use
/// [`FirstOrderSubstructure`] with its `forces` for those.
pub fn linearize<T: Scalar>(
    sub: &Substructure,
    v0: &Vector3<T>,
    w0: &Vector3<T>,
    v0_dot: &Vector3<T>,
    w0_dot: &Vector3<T>,
) -> BodyBlocks<T> {
    let zero = ZeroOrderMotion {
        v0: *v0,
        w0: *w0,
        v0_dot: *v0_dot,
        w0_dot: *w0_dot,
    };
    let fo = FirstOrderSubstructure::new(&sub.ig, zero, Vec::new(), Vec::new());
    let n = fo.n_q();
    let c = fo.c_s1();
    let rows = c.rows(6 + n, 6 + n);
    BodyBlocks {
        m0: fo.m_s0(),
        c_nu: rows.columns(6 + n, 6 + n).into_owned(),
        c_q: rows.columns(6, n).into_owned(),
        c_beta: DMatrix::zeros(6 + n, 3),
        r0: fo.delta(),
    }
}
