//! First-order kinematical synthesis, eqs. (59)-(79), and the projected first-order system (78).
//!
//! Per body, the perturbation state (39a) is `x_s1 = [U_s1, beta_s1, q_s, V_s1, w_s1, p_s]`; the
//! independent state (73) of the free-joint form is `[U_11, beta_1..N, q_1..N, V_11, w_1..N,
//! p_1..N]` (the layout of the nonlinear state), that of the paper's form `[U_11, beta_11, q,
//! V_11, w_11, p]`. For a child q of p (eq. 59, with the correction of `docs/derivation.md`: the
//! leading `V~_p0` of (59)/(65a) is `V~_q0`):
//!
//! ```text
//! U_q1 = C_qp (U_p1 - L~ beta_p1 + Phi_pq q_p)
//! V_q1 = V~_q0 (beta_q1 - C_qp beta_p1) + C_qp (V_p1 - L~ w_p1 + w~_p0 Phi_pq q_p + Phi_pq p_p)
//! paper's form (59):  beta_q1 = C_qp (beta_p1 + Psi_pq q_p),
//!                     w_q1 = C_qp (w~_p0 Psi_pq q_p + w_p1 + Psi_pq p_p)
//! free joint:         beta_q1, w_q1 independent
//! ```
//!
//! Projection. The kinematic rows of the independent coordinates are (38) of their own bodies;
//! the dynamic rows are projected with the velocity part `T22` of `T_1` (the partial velocities):
//!
//! ```text
//! T22^T M0 (T21 xi_dot + T21_dot xi + T22 eta_dot + T22_dot eta)
//!     = T22^T (C_nu nu^u + C_q q^u + r0) + G xi
//! ```
//!
//! NOTE (eqs. 77-79): the paper multiplies the whole of (77) by `T_1^T`, which also adds
//! `T^(21)^T` times the dynamic rows to the position equations; the per-body dynamic rows carry
//! the hinge reactions, so that mixes reactions into the kinematics. Here they stay apart.
//! NOTE (eq. 41d): `r0`, the zero-order residual of every body's equations, keeps its rigid rows
//! (the hinge reactions of the maneuver, which excite the parent's elastic coordinates through
//! `Phi_pq`), and `G xi = delta(T^T) r0` is the first-order change of the partial velocities
//! under those reactions (their geometric stiffness). The paper drops both; without them the
//! first-order system is not the linearization of the nonlinear one.
//! The paper's form is the free-joint system projected onto the constraint (59) in the same way.

use crate::dynamics::{Dynamics, DynamicsError, JacobianKind};
use crate::kinematics::{angular_velocity_matrix, direction_cosines, skew};
use crate::law::{ActuatorLaw, Measured};
pub use crate::model::FirstOrderForm;
use crate::model::Model;
use crate::nonlinear::{Layout, Nonlinear};
use crate::output::{BodySnapshot, Snapshots};
use crate::scalar::{eps, lift3, lift33, seeded, v3, Dual, Scalar, DUAL_WIDTH};
use crate::zero_order::ZeroOrder;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use std::sync::Arc;

/// A matrix and its time derivative along the zero-order trajectory.
#[derive(Debug, Clone)]
pub struct Td<T: Scalar = f64> {
    pub v: DMatrix<T>,
    pub d: DMatrix<T>,
}

impl<T: Scalar> Td<T> {
    fn zeros(r: usize, c: usize) -> Td<T> {
        Td {
            v: DMatrix::zeros(r, c),
            d: DMatrix::zeros(r, c),
        }
    }
    /// `a * self` for a 3x3 `a` with derivative `ad`.
    fn lmul(&self, a: &Matrix3<T>, ad: &Matrix3<T>) -> Td<T> {
        let a = m3(a);
        let ad = m3(ad);
        Td {
            v: &a * &self.v,
            d: &ad * &self.v + &a * &self.d,
        }
    }
    fn add(&self, o: &Td<T>) -> Td<T> {
        Td {
            v: &self.v + &o.v,
            d: &self.d + &o.d,
        }
    }
    fn sub(&self, o: &Td<T>) -> Td<T> {
        Td {
            v: &self.v - &o.v,
            d: &self.d - &o.d,
        }
    }
    /// A constant matrix.
    fn constant(v: DMatrix<T>) -> Td<T> {
        let (r, c) = v.shape();
        Td {
            v,
            d: DMatrix::zeros(r, c),
        }
    }
    /// `a self` for a constant `a` (its derivative zero).
    fn cmul(&self, a: &DMatrix<f64>) -> Td<T> {
        Td {
            v: T::const_mul(a, &self.v),
            d: T::const_mul(a, &self.d),
        }
    }
}

/// Selection of `n` consecutive columns starting at `c0` in a `n x cols` matrix.
fn sel<T: Scalar>(n: usize, cols: usize, c0: usize) -> DMatrix<T> {
    let mut m = DMatrix::zeros(n, cols);
    for i in 0..n {
        m[(i, c0 + i)] = T::one();
    }
    m
}

fn m3<T: Scalar>(a: &Matrix3<T>) -> DMatrix<T> {
    DMatrix::from_column_slice(3, 3, a.as_slice())
}

/// Zero-order data of every body at one instant, in the scalar `T` of the evaluation: `f64`,
/// or the dual numbers of the Jacobian's zero-order columns ([`Dynamics::jacobian`]).
#[derive(Debug, Clone)]
pub struct ZeroData<T: Scalar = f64> {
    pub c: Vec<Matrix3<T>>,
    pub theta: Vec<Vector3<T>>,
    pub r: Vec<Vector3<T>>,
    pub v: Vec<Vector3<T>>,
    pub w: Vec<Vector3<T>>,
    pub vd: Vec<Vector3<T>>,
    pub wd: Vec<Vector3<T>>,
    /// The zero-order state's derivative (eq. 57) that the accelerations come from.
    pub x_dot: Vec<T>,
}

/// The per-body first-order blocks: `M0 nu1_dot = C_nu nu1 + C_q q + C_beta beta1 + r0`
/// (dynamic rows of 41; `C_beta`, the loads' change with the body's attitude, is gravity's and
/// zero without it).
#[derive(Debug, Clone)]
pub struct BodyBlocks<T: Scalar = f64> {
    pub m0: DMatrix<T>,
    pub c_nu: DMatrix<T>,
    pub c_q: DMatrix<T>,
    pub c_beta: DMatrix<T>,
    pub r0: DVector<T>,
}

/// The projected first-order system at one instant: `x1_dot = A x1 + d` (eq. 78, with the
/// direct velocity feedback of the actuators closed inside `A`).
#[derive(Debug, Clone)]
pub struct System1<T: Scalar = f64> {
    pub a: DMatrix<T>,
    pub d: DVector<T>,
}

/// The open-loop first-order system (78) at one instant: `x1_dot = A x1 + B u + d`, `u` the
/// actuator force amplitudes (N), `B` from the actuator rows (eqs. 28, 39).
#[derive(Debug, Clone)]
pub struct OpenLoop<T: Scalar = f64> {
    pub a: DMatrix<T>,
    pub b: DMatrix<T>,
    pub d: DVector<T>,
}

/// Zero- and first-order problems integrated together: state `[x0; x1]`.
#[derive(Debug, Clone)]
pub struct FirstOrder {
    pub zero: ZeroOrder,
    pub nl: Nonlinear,
    pub joints: FirstOrderForm,
    n0: usize,
    segment_mid: Option<f64>,
    /// The actuators' control law (default: the model's direct velocity feedback); it reads
    /// the first-order state `x1` of this form.
    pub law: Arc<dyn ActuatorLaw>,
}

impl FirstOrder {
    pub fn new(model: &Model, joints: FirstOrderForm) -> FirstOrder {
        let nl = Nonlinear::new(model);
        let zero = ZeroOrder::new(model);
        let n0 = zero.layout().dim();
        let nl_feedback = nl.feedback.clone();
        FirstOrder {
            zero,
            nl,
            joints,
            n0,
            segment_mid: None,
            law: crate::law::with_inputs(Arc::new(nl_feedback), model.inputs.as_ref()),
        }
    }

    fn lay(&self) -> &Layout {
        &self.nl.layout
    }

    /// `Psi_p(L_pq)` of every body's hinge on its parent (3 x n_q of the parent; empty for the
    /// root), the rotation the paper's constraint (59) carries over a joint.
    pub fn psi_hinge(&self) -> &[DMatrix<f64>] {
        &self.nl.psi_hinge
    }

    /// Dimension of the independent first-order positions (and velocities).
    pub fn n_pos1(&self) -> usize {
        match self.joints {
            FirstOrderForm::FreeJoint => self.lay().n_pos(),
            FirstOrderForm::Paper => 6 + self.lay().n_q_total(),
        }
    }

    pub fn n0(&self) -> usize {
        self.n0
    }

    /// Initial state `[x0; x1]`: the model's rigid-body initial state, its elastic coordinates
    /// in `x1`, no other perturbation; then the law's initial state, if it has one.
    pub fn initial_state(&self, model: &Model) -> DVector<f64> {
        let x0 = ZeroOrder::initial_state(model);
        let np = self.n_pos1();
        let mut z = DVector::zeros(self.n0 + 2 * np + self.law.state_dim());
        z.rows_mut(0, self.n0).copy_from(&x0);
        let qbase = np - self.lay().n_q_total();
        for (s, b) in model.bodies.iter().enumerate() {
            let off = self.lay().q_off[s];
            for (k, &v) in b.initial.q.iter().enumerate() {
                z[self.n0 + qbase + off + k] = v;
            }
            for (k, &v) in b.initial.p.iter().enumerate() {
                z[self.n0 + np + qbase + off + k] = v;
            }
        }
        let n1 = self.n0 + 2 * np;
        self.law.initial_state(&mut z.as_mut_slice()[n1..]);
        z
    }

    /// Zero-order positions, velocities and accelerations of every body at `(t, x0)`.
    pub fn zero_data<T: Scalar>(&mut self, t: f64, x0: &[T]) -> Result<ZeroData<T>, DynamicsError> {
        zero_data_of(&mut self.zero, t, x0)
    }
}

/// Zero-order positions, velocities and accelerations of every body at `(t, x0)` (eqs. 43-57,
/// [`ZeroOrder::eval`]), in the scalar of `x0`.
fn zero_data_of<T: Scalar>(
    zero: &mut ZeroOrder,
    t: f64,
    x0: &[T],
) -> Result<ZeroData<T>, DynamicsError> {
    let lay0 = zero.layout();
    let mut dx0 = vec![T::zero(); lay0.dim()];
    let k = zero.eval(t, x0, &mut dx0)?.kin;
    let mut blocks = Vec::new();
    let n = lay0.n_bodies;
    let mut vd = Vec::with_capacity(n);
    let mut wd = Vec::with_capacity(n);
    for s in 0..n {
        // V_s_dot = T_s0 x_dot + T_s0_dot x (V rows of eq. 55 differentiated).
        k.v_row_blocks(&zero.eqs.tree, s, &mut blocks);
        let mut a = k.t_dot_x_v[s];
        for (c, b) in &blocks {
            a += b * v3(&dx0[*c..]);
        }
        vd.push(a);
        wd.push(v3(&dx0[lay0.omega(s)..]));
    }
    Ok(ZeroData {
        c: k.c,
        theta: k.theta,
        r: k.r,
        v: k.v,
        w: k.omega,
        vd,
        wd,
        x_dot: dx0,
    })
}

impl FirstOrder {
    /// Per-body blocks of the first-order equations at the zero-order state (eqs. 35-36 with
    /// the corrections of `docs/derivation.md`). The actuators are inputs, see [`Self::input_columns`].
    pub fn body_blocks<T: Scalar>(&self, t: f64, z: &ZeroData<T>) -> Vec<BodyBlocks<T>> {
        let lay = self.lay();
        let out: Vec<BodyBlocks<T>> = (0..lay.n_bodies)
            .map(|s| {
                let mut b = super::substructure::linearize(
                    &self.nl.subs[s],
                    &z.v[s],
                    &z.w[s],
                    &z.vd[s],
                    &z.wd[s],
                );
                let n = lay.n_q[s];
                if self.nl.stiffening && n > 0 {
                    // Centrifugal (geometric) stiffening about the zero-order rate: -K_g(omega_0)
                    // q_1 (its omega_1 part multiplies q_0 = 0), docs/derivation.md.
                    let kg = self.nl.subs[s].ig.k_geometric(&z.w[s]);
                    let mut blk = b.c_q.rows_mut(6, n);
                    blk -= kg;
                }
                self.gravity_blocks(s, z, &mut b);
                // Zero-order loads: the torquers (their q-independent moment and Psi^T m).
                for (tq, profile) in &self.nl.torquers {
                    if tq.body != s {
                        continue;
                    }
                    let m = tq.dir * self.torque(profile, t);
                    let mut r = b.r0.fixed_rows_mut::<3>(3);
                    r += lift3::<T>(&m);
                    if n > 0 {
                        let q = tq.shape.tr_mul(&DVector::from_column_slice(m.as_slice()));
                        let mut r = b.r0.rows_mut(6, n);
                        r += q.map(T::c);
                    }
                }
                b
            })
            .collect();
        out
    }

    /// Gravity's part of body `s`'s first-order blocks, about the zero-order attitude `C_s0`:
    /// with `g_s0 = C_s0 g` and the perturbed attitude `C_s = (I - beta~) C_s0`, the loads
    /// `F = m g_s`, `M = S(q) x g_s`, `Q = Phibar^T g_s` of [`Nonlinear`] have the zero-order
    /// part `[m g_s0; S0 x g_s0; Phibar^T g_s0]` (into `r0`) and the first-order part
    ///
    /// ```text
    /// delta g_s = g_s0~ beta1:   C_beta = [m g_s0~; S0~ g_s0~; Phibar^T g_s0~]
    /// delta S   = Phibar q:      C_q (M rows) += -g_s0~ Phibar
    /// ```
    fn gravity_blocks<T: Scalar>(&self, s: usize, z: &ZeroData<T>, b: &mut BodyBlocks<T>) {
        if !self.nl.gravity_on {
            return;
        }
        let g = self.nl.gravity;
        let ig = &self.nl.subs[s].ig;
        let n = ig.n_q;
        let gs = z.c[s] * lift3::<T>(&g);
        let gx = skew(&gs);
        let m = T::c(ig.mass);
        let s0 = lift3::<T>(&ig.s0);
        let phibar = T::lift(&ig.phi_bar);
        {
            let mut r = b.r0.fixed_rows_mut::<3>(0);
            r += gs * m;
        }
        {
            let mut r = b.r0.fixed_rows_mut::<3>(3);
            r += s0.cross(&gs);
        }
        b.c_beta.view_mut((0, 0), (3, 3)).copy_from(&m3(&(gx * m)));
        b.c_beta
            .view_mut((3, 0), (3, 3))
            .copy_from(&m3(&(skew(&s0) * gx)));
        if n > 0 {
            let mut r = b.r0.rows_mut(6, n);
            r += phibar.tr_mul(&DVector::from_column_slice(gs.as_slice()));
            b.c_beta
                .view_mut((6, 0), (n, 3))
                .copy_from(&(phibar.transpose() * m3(&gx)));
            let mut cq = b.c_q.view_mut((3, 0), (3, n));
            cq -= m3(&gx) * &phibar;
        }
    }

    /// Per actuator: its body and the generalized load of a unit force at its point (eq. 28),
    /// `[d; r x d; Phi^T d]` (rows of that body's `nu`); `None` for a body without elastic
    /// coordinates (its feedback measures nothing, eq. 87).
    pub fn input_columns(&self) -> Vec<Option<(usize, DVector<f64>)>> {
        let lay = self.lay();
        self.nl
            .actuators
            .iter()
            .map(|a| {
                let n = lay.n_q[a.body];
                if n == 0 {
                    return None;
                }
                let d = a.dir;
                let mut col = DVector::zeros(6 + n);
                col.fixed_rows_mut::<3>(0).copy_from(&d);
                col.fixed_rows_mut::<3>(3).copy_from(&a.point.cross(&d));
                col.rows_mut(6, n)
                    .copy_from(&a.shape.tr_mul(&DVector::from_column_slice(d.as_slice())));
                Some((a.body, col))
            })
            .collect()
    }

    /// The collocated velocity sensors of (87) as rows over `x1` (this form's layout):
    /// `y_i = d_i^T Phi_i p` of the actuator's body.
    pub fn velocity_sensors(&self) -> DMatrix<f64> {
        let lay = self.lay();
        let np = self.n_pos1();
        let qbase = np - lay.n_q_total();
        let mut c = DMatrix::zeros(self.nl.actuators.len(), 2 * np);
        for (i, a) in self.nl.actuators.iter().enumerate() {
            let off = np + qbase + lay.q_off[a.body];
            let row = a
                .shape
                .tr_mul(&DVector::from_column_slice(a.dir.as_slice()));
            for k in 0..lay.n_q[a.body] {
                c[(i, off + k)] = row[k];
            }
        }
        c
    }

    /// The direct velocity feedback (87) as `u = -G y`: `-G` diagonal, zero when off.
    pub(crate) fn dvf_matrix(&self) -> Option<DMatrix<f64>> {
        let fb = &self.nl.feedback;
        if !fb.active() {
            return None;
        }
        let n = self.nl.actuators.len();
        Some(DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                fb.force(i, 1.0)
            } else {
                0.0
            }
        }))
    }

    fn torque(&self, profile: &crate::model::Profile, t: f64) -> f64 {
        let t_ref = self.segment_mid.unwrap_or(t);
        profile.value_on_piece(t, t_ref)
    }

    /// The free-joint maps of every body: positions `[U; beta; q]_s = T11 xi` (as (U, beta, q)
    /// blocks), velocities `nu_s = T21 xi + T22 eta`, with time derivatives.
    #[allow(clippy::type_complexity)]
    pub fn free_maps<T: Scalar>(
        &self,
        z: &ZeroData<T>,
    ) -> (Vec<(Td<T>, Td<T>, Td<T>)>, Vec<(Td<T>, Td<T>)>) {
        let lay = self.lay();
        let (n, np) = (lay.n_bodies, lay.n_pos());
        let mut pos: Vec<(Td<T>, Td<T>, Td<T>)> = Vec::with_capacity(n);
        let mut vel: Vec<(Td<T>, Td<T>)> = Vec::with_capacity(n);
        for s in 0..n {
            let nq = lay.n_q[s];
            let tb = Td::constant(sel(3, np, lay.theta(s)));
            let tq = Td::constant(sel(nq, np, lay.q(s)));
            let tw22 = Td::constant(sel(3, np, lay.v_omega(s)));
            let tp22 = Td::constant(sel(nq, np, lay.v_p(s)));
            let (tu, tv21, tv22) = match self.nl.parent[s] {
                None => (
                    Td::constant(sel(3, np, 0)),
                    Td::zeros(3, np),
                    Td::constant(sel(3, np, 0)),
                ),
                Some(p) => {
                    let cqp = z.c[s] * z.c[p].transpose();
                    let cqp_d = -skew(&z.w[s]) * cqp + cqp * skew(&z.w[p]);
                    let l = lift33::<T>(&skew(&self.nl.hinge[s]));
                    let phi = &self.nl.phi_hinge[s];
                    let (pu, pb, pq) = &pos[p];
                    let (pv21, pv22) = &vel[p];
                    // U_q = C_qp (U_p - L~ beta_p + Phi q_p)
                    let inner = pu.sub(&pb.lmul(&l, &Matrix3::zeros())).add(&pq.cmul(phi));
                    let tu = inner.lmul(&cqp, &cqp_d);
                    // V_q1 = V~_q0 (beta_q - C_qp beta_p) + C_qp (V_p - L~ w_p + w~_p0 Phi q_p + Phi p_p)
                    let vq = skew(&z.v[s]);
                    let vq_d = skew(&(z.vd[s]));
                    let rel = tb.sub(&pb.lmul(&cqp, &cqp_d));
                    let wp = skew(&z.w[p]);
                    let wp_d = skew(&z.wd[p]);
                    let pw21 = vel_rows(pv21, 3, 3);
                    let pvv21 = vel_rows(pv21, 0, 3);
                    let (wphi_v, wphi_d) =
                        (T::mul_const(&m3(&wp), phi), T::mul_const(&m3(&wp_d), phi));
                    let wphi = Td {
                        v: &wphi_v * &pq.v,
                        d: wphi_d * &pq.v + wphi_v * &pq.d,
                    };
                    let t21_inner = pvv21.sub(&pw21.lmul(&l, &Matrix3::zeros())).add(&wphi);
                    let tv21 = rel.lmul(&vq, &vq_d).add(&t21_inner.lmul(&cqp, &cqp_d));
                    let pvv22 = vel_rows(pv22, 0, 3);
                    let pw22 = vel_rows(pv22, 3, 3);
                    let pp22 = vel_rows(pv22, 6, lay.n_q[p]);
                    let t22_inner = pvv22
                        .sub(&pw22.lmul(&l, &Matrix3::zeros()))
                        .add(&pp22.cmul(phi));
                    (tu, tv21, t22_inner.lmul(&cqp, &cqp_d))
                }
            };
            // Stack nu = [V; w; p]: T21 (w and p rows zero), T22.
            let mut t21 = Td::zeros(6 + nq, np);
            t21.v.rows_mut(0, 3).copy_from(&tv21.v);
            t21.d.rows_mut(0, 3).copy_from(&tv21.d);
            let mut t22 = Td::zeros(6 + nq, np);
            t22.v.rows_mut(0, 3).copy_from(&tv22.v);
            t22.d.rows_mut(0, 3).copy_from(&tv22.d);
            t22.v.rows_mut(3, 3).copy_from(&tw22.v);
            t22.v.rows_mut(6, nq).copy_from(&tp22.v);
            pos.push((tu, tb, tq));
            vel.push((t21, t22));
        }
        (pos, vel)
    }

    /// `G xi = delta(T22^T) r0`: the change of the partial velocities with the configuration,
    /// against the zero-order residual (free-joint coordinates), dim n_vel x n_pos.
    fn reaction_stiffness<T: Scalar>(
        &self,
        z: &ZeroData<T>,
        vel: &[(Td<T>, Td<T>)],
        blocks: &[BodyBlocks<T>],
    ) -> DMatrix<T> {
        let lay = self.lay();
        let (n, np) = (lay.n_bodies, lay.n_pos());
        let mut g = DMatrix::zeros(np, np);
        let mut dt: Vec<DMatrix<T>> = vec![DMatrix::zeros(3, np); n];
        for i in 0..np {
            for s in 0..n {
                let d = match self.nl.parent[s] {
                    None => DMatrix::zeros(3, np),
                    Some(p) => {
                        // delta C_qp = -beta_q~ C_qp + C_qp beta_p~ (C_s = (I - beta~) C_s0).
                        let unit = |b: usize| {
                            let o = lay.theta(b);
                            if i >= o && i < o + 3 {
                                let mut e = Vector3::zeros();
                                e[i - o] = T::one();
                                e
                            } else {
                                Vector3::zeros()
                            }
                        };
                        let (bq, bp) = (unit(s), unit(p));
                        let cqp = z.c[s] * z.c[p].transpose();
                        let tq = &vel[s].1.v.rows(0, 3).into_owned();
                        let mut d =
                            m3(&(-skew(&bq))) * tq + m3(&(cqp * skew(&bp) * cqp.transpose())) * tq;
                        // C_qp (delta T_p^V - (Phi delta q_p)~ at w_p)
                        let mut inner = dt[p].clone();
                        let nqp = lay.n_q[p];
                        if nqp > 0 && i >= lay.q(p) && i < lay.q(p) + nqp {
                            let dq = self.nl.phi_hinge[s].column(i - lay.q(p)).into_owned();
                            let arm = Vector3::new(T::c(dq[0]), T::c(dq[1]), T::c(dq[2]));
                            let mut blk = inner.view_mut((0, lay.v_omega(p)), (3, 3));
                            blk -= m3(&skew(&arm));
                        }
                        d += m3(&cqp) * inner;
                        d
                    }
                };
                let r0v = blocks[s].r0.fixed_rows::<3>(0).into_owned();
                let col = d.tr_mul(&DVector::from_column_slice(r0v.as_slice()));
                let mut gc = g.column_mut(i);
                gc += col;
                dt[s] = d;
            }
        }
        g
    }

    /// The free-joint system in mass form at `(t, x0)`:
    /// `xi_dot = kx xi + ke eta`, `mm eta_dot = a21 xi + a22 eta + d`.
    pub fn free_parts<T: Scalar>(
        &mut self,
        t: f64,
        x0: &[T],
    ) -> Result<MassForm<T>, DynamicsError> {
        let z = self.zero_data(t, x0)?;
        let blocks = self.body_blocks(t, &z);
        let (pos, vel) = self.free_maps(&z);
        let lay = self.lay().clone();
        let (n, np) = (lay.n_bodies, lay.n_pos());
        // Kinematics (38) of the independent coordinates: xi_dot = K_xi xi + K_eta eta.
        let mut kx = DMatrix::zeros(np, np);
        let mut ke = DMatrix::zeros(np, np);
        kx.view_mut((0, 0), (3, 3))
            .copy_from(&m3(&(-skew(&z.w[0]))));
        kx.view_mut((0, lay.theta(0)), (3, 3))
            .copy_from(&m3(&(-skew(&z.v[0]))));
        ke.view_mut((0, 0), (3, 3))
            .copy_from(&DMatrix::identity(3, 3));
        for s in 0..n {
            let o = lay.theta(s);
            kx.view_mut((o, o), (3, 3))
                .copy_from(&m3(&(-skew(&z.w[s]))));
            ke.view_mut((o, lay.v_omega(s)), (3, 3))
                .copy_from(&DMatrix::identity(3, 3));
            for k in 0..lay.n_q[s] {
                ke[(lay.q(s) + k, lay.v_p(s) + k)] = T::one();
            }
        }
        let mut mm = DMatrix::zeros(np, np);
        let mut a21 = DMatrix::zeros(np, np);
        let mut a22 = DMatrix::zeros(np, np);
        let mut d = DVector::zeros(np);
        // Input matrix of the actuators in mass form (eqs. 28, 39): T22^T [d; r x d; Phi^T d].
        let mut bm = DMatrix::zeros(np, self.nl.actuators.len());
        for (i, col) in self.input_columns().into_iter().enumerate() {
            if let Some((s, col)) = col {
                let mut c = bm.column_mut(i);
                c += vel[s].1.v.tr_mul(&col.map(T::c));
            }
        }
        for s in 0..n {
            let b = &blocks[s];
            let (t21, t22) = &vel[s];
            let tq = &pos[s].2.v;
            let m0t21 = &b.m0 * &t21.v;
            let proj = t22.v.transpose();
            mm += &proj * &b.m0 * &t22.v;
            a21 += &proj * (&b.c_nu * &t21.v + &b.c_q * tq - &b.m0 * &t21.d - &m0t21 * &kx);
            if self.nl.gravity_on {
                a21 += &proj * &b.c_beta * &pos[s].1.v;
            }
            a22 += &proj * (&b.c_nu * &t22.v - &m0t21 * &ke - &b.m0 * &t22.d);
            d += &proj * &b.r0;
        }
        a21 += self.reaction_stiffness(&z, &vel, &blocks);
        // Held velocities of the nonlinear model (a fixed root, the out-of-plane motion of a
        // planar scene) are held in the first-order problem too.
        for &i in &self.nl.locked {
            mm.row_mut(i).fill(T::zero());
            mm.column_mut(i).fill(T::zero());
            mm[(i, i)] = T::one();
            a21.row_mut(i).fill(T::zero());
            a22.row_mut(i).fill(T::zero());
            bm.row_mut(i).fill(T::zero());
            d[i] = T::zero();
        }
        Ok(MassForm {
            kx,
            ke,
            mm,
            a21,
            a22,
            d,
            b: bm,
            z,
        })
    }

    /// The free-joint first-order system at `(t, x0)`, in the free layout, with the direct
    /// velocity feedback (87) closed inside `A` when it is on.
    pub fn free_system(
        &mut self,
        t: f64,
        x0: &[f64],
    ) -> Result<(System1, ZeroData), DynamicsError> {
        let (o, z) = self.free_open(t, x0)?;
        Ok((self.close_dvf(o), z))
    }

    /// The open-loop system (78) of this form at `(t, x0)`: `x1' = A x1 + B u + d`.
    pub fn open_system<T: Scalar>(
        &mut self,
        t: f64,
        x0: &[T],
    ) -> Result<(OpenLoop<T>, ZeroData<T>), DynamicsError> {
        match self.joints {
            FirstOrderForm::FreeJoint => self.free_open(t, x0),
            FirstOrderForm::Paper => self.paper_open(t, x0),
        }
    }

    /// `A + B (-G) C_v` for the direct velocity feedback.
    fn close_dvf(&self, o: OpenLoop) -> System1 {
        let mut a = o.a;
        if let Some(g) = self.dvf_matrix() {
            a += &o.b * g * self.velocity_sensors();
        }
        System1 { a, d: o.d }
    }

    /// The open-loop free-joint system at `(t, x0)`.
    pub fn free_open<T: Scalar>(
        &mut self,
        t: f64,
        x0: &[T],
    ) -> Result<(OpenLoop<T>, ZeroData<T>), DynamicsError> {
        let f = self.free_parts(t, x0)?;
        let np = f.kx.nrows();
        let chol = f.mm.clone().cholesky().ok_or_else(|| DynamicsError {
            t,
            message: "the first-order mass matrix T^T M T is not positive definite".into(),
        })?;
        let mut a = DMatrix::zeros(2 * np, 2 * np);
        a.view_mut((0, 0), (np, np)).copy_from(&f.kx);
        a.view_mut((0, np), (np, np)).copy_from(&f.ke);
        a.view_mut((np, 0), (np, np)).copy_from(&chol.solve(&f.a21));
        a.view_mut((np, np), (np, np))
            .copy_from(&chol.solve(&f.a22));
        let mut dd = DVector::zeros(2 * np);
        dd.rows_mut(np, np).copy_from(&chol.solve(&f.d));
        let mut b = DMatrix::zeros(2 * np, f.b.ncols());
        b.rows_mut(np, np).copy_from(&chol.solve(&f.b));
        Ok((OpenLoop { a, b, d: dd }, f.z))
    }
}

/// The free-joint first-order system in mass form (see [`FirstOrder::free_parts`]).
#[derive(Debug, Clone)]
pub struct MassForm<T: Scalar = f64> {
    pub kx: DMatrix<T>,
    pub ke: DMatrix<T>,
    pub mm: DMatrix<T>,
    pub a21: DMatrix<T>,
    pub a22: DMatrix<T>,
    pub d: DVector<T>,
    /// Input matrix of the actuators (dynamic rows, mass form), `n_pos x n_actuators`.
    pub b: DMatrix<T>,
    pub z: ZeroData<T>,
}

/// Rows `r0..r0+n` of a `Td`.
fn vel_rows<T: Scalar>(t: &Td<T>, r0: usize, n: usize) -> Td<T> {
    Td {
        v: t.v.rows(r0, n).into_owned(),
        d: t.d.rows(r0, n).into_owned(),
    }
}

impl Dynamics for FirstOrder {
    /// `[x0; x1]` and, for a law with a state (an observer's estimate), that state after them.
    fn dim(&self) -> usize {
        self.n0 + 2 * self.n_pos1() + self.law.state_dim()
    }

    fn begin_segment(&mut self, a: f64, b: f64) {
        self.segment_mid = Some(0.5 * (a + b));
        self.zero.begin_segment(a, b);
        self.nl.begin_segment(a, b);
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        let n0 = self.n0;
        let nqt = self.lay().n_q_total();
        let q0 = n0 + self.n_pos1() - nqt;
        let lay0 = self.zero.layout();
        let omega = |s: usize| {
            let o = lay0.omega(s);
            Vector3::new(x[o], x[o + 1], x[o + 2])
        };
        self.nl
            .check_deflections(
                t,
                &x[q0..q0 + nqt],
                "the perturbed (first-order) solution has lost validity: reduce the torque \
                 (--torque-scale) or use --solution nonlinear",
            )
            .map_err(|e| self.nl.spin_hint(e, omega))?;
        self.nl
            .check_spin_stiffness(t, omega, "first-order (perturbed)")?;
        let (sys, zd) = self.open_system(t, &x[..n0])?;
        dx[..n0].copy_from_slice(&zd.x_dot);
        let n1 = 2 * self.n_pos1();
        let (x1s, z) = x[n0..].split_at(n1);
        let x1 = DVector::from_column_slice(x1s);
        let mut d1 = &sys.a * &x1 + &sys.d;
        let u = self.actuator_forces_with_state(t, x1s, z);
        if u.iter().any(|&f| f != 0.0) {
            d1 += &sys.b * DVector::from_column_slice(&u);
        }
        dx[n0..n0 + n1].copy_from_slice(d1.as_slice());
        if !z.is_empty() {
            // The law's own state (an observer's estimate), from the sensors on x1.
            let y = self.velocity_sensors() * &x1;
            let m = Measured {
                t,
                velocity: y.as_slice(),
                state: x1s,
            };
            self.law.state_rhs(&m, z, &u, &mut dx[n0 + n1..]);
        }
        Ok(())
    }

    /// The torque switches and the law's nodes (an LQR's table, [`ActuatorLaw::breakpoints`]).
    fn breakpoints(&self) -> Vec<f64> {
        crate::law::merged_breakpoints(self.zero.breakpoints(), self.law.breakpoints())
    }

    /// `d[x0_dot; x1_dot]/d[x0; x1]` with `x1_dot = A(t, x0) x1 + d(t, x0) + B(t, x0) u(t, x1)`
    /// (eq. 78), every column exact. The first-order columns are `A + B du/dx1` (the law's
    /// sensitivities, `du/dx1 = du/dy C_v + du/dx1|_y`; `x0_dot` does not depend on `x1`). The
    /// `n0` zero-order columns, `d x0_dot / dx0` (eq. 57) and `(dA/dx0) x1 + dd/dx0 + (dB/dx0) u`,
    /// come from the same assembly (eqs. 30-79) run on dual numbers seeded in `x0`,
    /// [`DUAL_WIDTH`] columns per pass (`u` depends on `x1` only). The first pass's real parts
    /// are `A` and `B`.
    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        if self.law.state_dim() > 0 {
            // NOTE: a law with a state (an observer) gives no sensitivities of its state's
            // right-hand side; the implicit integrators difference the whole system.
            return Ok(false);
        }
        let n0 = self.n0;
        let n = self.dim();
        let n1 = n - n0;
        let x1 = &x[n0..];
        let n_u = self.nl.actuators.len();
        let mut du = DMatrix::zeros(n_u, n1);
        if n_u > 0 && self.law.active() {
            let cv = self.velocity_sensors();
            let y = &cv * DVector::from_column_slice(x1);
            let m = Measured {
                t,
                velocity: y.as_slice(),
                state: x1,
            };
            let (mut du_dy, mut du_dx) = (vec![0.0; n_u * n_u], vec![0.0; n_u * n1]);
            if !self.law.sensitivities(&m, &mut du_dy, &mut du_dx) {
                return Ok(false);
            }
            du = DMatrix::from_row_slice(n_u, n_u, &du_dy) * cv
                + DMatrix::from_row_slice(n_u, n1, &du_dx);
        }
        let u = self.actuator_forces(t, x1);
        let x1d = DVector::from_iterator(n1, x1.iter().map(|&v| Dual::from_re(v)));
        let ud = DVector::from_iterator(n_u, u.iter().map(|&v| Dual::from_re(v)));
        jac.fill(0.0);
        for j0 in (0..n0).step_by(DUAL_WIDTH) {
            let (sys, z) = self.open_system(t, &seeded(&x[..n0], j0))?;
            if j0 == 0 {
                let a = sys.a.map(|v| v.re) + sys.b.map(|v| v.re) * &du;
                for i in 0..n1 {
                    for j in 0..n1 {
                        jac[(n0 + i) * n + n0 + j] = a[(i, j)];
                    }
                }
            }
            let mut d1 = &sys.a * &x1d + &sys.d;
            if n_u > 0 {
                d1 += &sys.b * &ud;
            }
            for k in 0..DUAL_WIDTH.min(n0 - j0) {
                let j = j0 + k;
                for (i, v) in z.x_dot.iter().enumerate() {
                    jac[i * n + j] = eps(v, k);
                }
                for (i, v) in d1.iter().enumerate() {
                    jac[(n0 + i) * n + j] = eps(v, k);
                }
            }
        }
        Ok(true)
    }

    fn jacobian_kind(&self) -> JacobianKind {
        JacobianKind::DualNumbers
    }

    /// The zero-order angles (`x0` first in the state): the motion whose kinematics (81) the
    /// first order is linearized about.
    fn attitude_angles(&self) -> Vec<(String, usize)> {
        self.zero.attitude_angles()
    }

    fn state_name(&self, i: usize) -> String {
        if i < self.n0 {
            return format!("zero-order {}", self.zero.state_name(i));
        }
        if i >= self.n0 + 2 * self.n_pos1() {
            return format!(
                "the law's state (estimate x^[{}])",
                i - self.n0 - 2 * self.n_pos1()
            );
        }
        let j = i - self.n0;
        let np = self.n_pos1();
        let (vel, j) = if j >= np { (true, j - np) } else { (false, j) };
        let lay = self.lay();
        let ax = ["x", "y", "z"];
        let n_rot = match self.joints {
            FirstOrderForm::FreeJoint => lay.n_bodies,
            FirstOrderForm::Paper => 1,
        };
        let name = if j < 3 {
            format!(
                "{}.{}1.{}",
                self.nl.names[0],
                if vel { "V" } else { "U" },
                ax[j]
            )
        } else if j < 3 + 3 * n_rot {
            let (s, c) = ((j - 3) / 3, (j - 3) % 3);
            format!(
                "{}.{}1.{}",
                self.nl.names[s],
                if vel { "omega" } else { "beta" },
                ax[c]
            )
        } else {
            let e = j - 3 - 3 * n_rot;
            let s = (0..lay.n_bodies)
                .rfind(|&b| lay.n_q[b] > 0 && lay.q_off[b] <= e)
                .unwrap_or(0);
            format!(
                "{}.{}.{}",
                self.nl.names[s],
                if vel { "p" } else { "q" },
                e - lay.q_off[s] + 1
            )
        };
        format!("{name} (first order)")
    }
}

impl FirstOrder {
    /// The paper's form: the free-joint system projected onto the constraint (59),
    /// `x_f = Pi x_t`, by the same `T^T M T` projection, with the direct velocity feedback (87)
    /// closed inside `A` when it is on.
    pub fn paper_system(
        &mut self,
        t: f64,
        x0: &[f64],
    ) -> Result<(System1, ZeroData), DynamicsError> {
        let (o, z) = self.paper_open(t, x0)?;
        Ok((self.close_dvf(o), z))
    }

    /// The open-loop paper's form.
    pub fn paper_open<T: Scalar>(
        &mut self,
        t: f64,
        x0: &[T],
    ) -> Result<(OpenLoop<T>, ZeroData<T>), DynamicsError> {
        let f = self.free_parts(t, x0)?;
        let pi = self.tied_map(&f.z);
        let held = self.tied_held();
        let (sys, b) = project_with_input(
            &f.kx, &f.ke, &f.mm, &f.a21, &f.a22, &f.d, &f.b, &pi, &held, t,
        )?;
        Ok((
            OpenLoop {
                a: sys.a,
                b,
                d: sys.d,
            },
            f.z,
        ))
    }

    /// Actuator forces (N) of the law at `(t, x1)` with the law's state `z` (an observer's
    /// estimate; empty for a static law).
    pub fn actuator_forces_with_state(&self, t: f64, x1: &[f64], z: &[f64]) -> Vec<f64> {
        if z.is_empty() {
            return self.actuator_forces(t, x1);
        }
        let n = self.nl.actuators.len();
        let mut u = vec![0.0; n];
        if n == 0 || !self.law.active() {
            return u;
        }
        let y = self.velocity_sensors() * DVector::from_column_slice(x1);
        self.law.forces_with_state(
            &Measured {
                t,
                velocity: y.as_slice(),
                state: x1,
            },
            z,
            &mut u,
        );
        u
    }

    /// Actuator forces (N) of the law at `(t, x1)`: velocity sensors `C_v x1` and the state.
    pub fn actuator_forces(&self, t: f64, x1: &[f64]) -> Vec<f64> {
        let n = self.nl.actuators.len();
        let mut u = vec![0.0; n];
        if n == 0 || !self.law.active() {
            return u;
        }
        let y = self.velocity_sensors() * DVector::from_column_slice(x1);
        self.law.forces(
            &Measured {
                t,
                velocity: y.as_slice(),
                state: x1,
            },
            &mut u,
        );
        u
    }

    /// The velocities of the paper's form that the scene holds: the root's held velocities
    /// (a fixed or prescribed root, a planar scene's out-of-plane ones), which are the first six
    /// of both forms' velocity blocks.
    pub fn tied_held(&self) -> Vec<usize> {
        self.nl.locked.iter().copied().filter(|&i| i < 6).collect()
    }

    /// The constraint (59) of the paper's form as `x_free = Pi x_tied`, and `Pi_dot`.
    pub fn tied_map<T: Scalar>(&self, z: &ZeroData<T>) -> (DMatrix<T>, DMatrix<T>) {
        let lay = self.lay();
        let (n, npf) = (lay.n_bodies, lay.n_pos());
        let npt = 6 + lay.n_q_total();
        let qt = |s: usize| 6 + lay.q_off[s];
        // beta_s = Bb_s xi_t; w_s = Bw21_s xi_t + Bw22_s eta_t
        let mut bb: Vec<Td<T>> = Vec::with_capacity(n);
        let mut bw21: Vec<Td<T>> = Vec::with_capacity(n);
        let mut bw22: Vec<Td<T>> = Vec::with_capacity(n);
        for s in 0..n {
            match self.nl.parent[s] {
                None => {
                    bb.push(Td::constant(sel(3, npt, 3)));
                    bw21.push(Td::zeros(3, npt));
                    bw22.push(Td::constant(sel(3, npt, 3)));
                }
                Some(p) => {
                    let cqp = z.c[s] * z.c[p].transpose();
                    let cqp_d = -skew(&z.w[s]) * cqp + cqp * skew(&z.w[p]);
                    let psi = &self.nl.psi_hinge[s];
                    let nqp = lay.n_q[p];
                    let (sq, sp) = if nqp > 0 {
                        let s = T::lift(&(psi * sel::<f64>(nqp, npt, qt(p))));
                        (s.clone(), s)
                    } else {
                        (DMatrix::zeros(3, npt), DMatrix::zeros(3, npt))
                    };
                    // beta_q = C_qp (beta_p + Psi q_p)
                    bb.push(bb[p].add(&Td::constant(sq.clone())).lmul(&cqp, &cqp_d));
                    // w_q = C_qp (w~_p0 Psi q_p + w_p + Psi p_p)
                    let wpsi = Td {
                        v: m3(&skew(&z.w[p])) * &sq,
                        d: m3(&skew(&z.wd[p])) * &sq,
                    };
                    bw21.push(bw21[p].add(&wpsi).lmul(&cqp, &cqp_d));
                    bw22.push(bw22[p].add(&Td::constant(sp)).lmul(&cqp, &cqp_d));
                }
            }
        }
        let mut pi = DMatrix::zeros(2 * npf, 2 * npt);
        let mut pid = DMatrix::zeros(2 * npf, 2 * npt);
        for i in 0..3 {
            pi[(i, i)] = T::one();
            pi[(npf + i, npt + i)] = T::one();
        }
        for s in 0..n {
            let o = lay.theta(s);
            pi.view_mut((o, 0), (3, npt)).copy_from(&bb[s].v);
            pid.view_mut((o, 0), (3, npt)).copy_from(&bb[s].d);
            pi.view_mut((npf + o, 0), (3, npt)).copy_from(&bw21[s].v);
            pid.view_mut((npf + o, 0), (3, npt)).copy_from(&bw21[s].d);
            pi.view_mut((npf + o, npt), (3, npt)).copy_from(&bw22[s].v);
            pid.view_mut((npf + o, npt), (3, npt)).copy_from(&bw22[s].d);
            for k in 0..lay.n_q[s] {
                pi[(lay.q(s) + k, qt(s) + k)] = T::one();
                pi[(npf + lay.q(s) + k, npt + qt(s) + k)] = T::one();
            }
        }
        (pi, pid)
    }

    /// The free-joint first-order state of a state `x1` of this form.
    pub fn to_free(
        &mut self,
        t: f64,
        x0: &[f64],
        x1: &[f64],
    ) -> Result<DVector<f64>, DynamicsError> {
        let x1 = DVector::from_column_slice(x1);
        Ok(match self.joints {
            FirstOrderForm::FreeJoint => x1,
            FirstOrderForm::Paper => {
                let z = self.zero_data(t, x0)?;
                self.tied_map(&z).0 * x1
            }
        })
    }

    /// Totals (zero plus first order) of every body: `R = R_0 + C_0^T U_1`,
    /// `theta = theta_0 + D_0^-1 beta_1`, `V = V_0 + V_1`, `omega = omega_0 + omega_1`.
    pub fn totals(&self, z: &[f64]) -> Vec<BodySnapshot> {
        let n0 = self.n0;
        // NOTE: the maps use zero-order positions and velocities only; the time (which would
        // only change the torque in the accelerations) does not matter here.
        let Ok(zd) = zero_data_of(&mut self.zero.clone(), 0.0, &z[..n0]) else {
            return Vec::new();
        };
        let x1 = DVector::from_column_slice(&z[n0..n0 + 2 * self.n_pos1()]);
        let xf = match self.joints {
            FirstOrderForm::FreeJoint => x1,
            FirstOrderForm::Paper => self.tied_map(&zd).0 * x1,
        };
        let me = self;
        let (pos, vel) = me.free_maps(&zd);
        let lay = self.lay();
        let np = lay.n_pos();
        let (xi, eta) = (xf.rows(0, np).into_owned(), xf.rows(np, np).into_owned());
        (0..lay.n_bodies)
            .map(|s| {
                let u = &pos[s].0.v * &xi;
                let b = &pos[s].1.v * &xi;
                let q = &pos[s].2.v * &xi;
                let nu = &vel[s].0.v * &xi + &vel[s].1.v * &eta;
                let (u, b) = (
                    Vector3::new(u[0], u[1], u[2]),
                    Vector3::new(b[0], b[1], b[2]),
                );
                let dinv = angular_velocity_matrix(&zd.theta[s])
                    .try_inverse()
                    .unwrap_or_else(Matrix3::zeros);
                let theta = zd.theta[s] + dinv * b;
                let c = direction_cosines(&theta);
                let r = zd.r[s] + zd.c[s].transpose() * u;
                let nq = lay.n_q[s];
                let qv: Vec<f64> = q.iter().copied().collect();
                let pv: Vec<f64> = nu.rows(6, nq).iter().copied().collect();
                let (mut local, phi) = me.nl.tip[s].clone();
                if nq > 0 {
                    let dq = phi * &q;
                    local += Vector3::new(dq[0], dq[1], dq[2]);
                }
                BodySnapshot {
                    r,
                    theta,
                    v: zd.v[s] + Vector3::new(nu[0], nu[1], nu[2]),
                    omega: zd.w[s] + Vector3::new(nu[3], nu[4], nu[5]),
                    q: qv,
                    p: pv,
                    c,
                    tip: r + c.transpose() * local,
                }
            })
            .collect()
    }
}

impl Snapshots for FirstOrder {
    fn snapshot(&self, x: &[f64]) -> Vec<BodySnapshot> {
        self.totals(x)
    }
}

/// Projects a free-joint system in mass form onto a constraint `x_f = Pi x_t` (`pi = (Pi,
/// Pi_dot)`): kinematic rows with `Pi11^T`, dynamic rows with `Pi22^T` (eqs. 77-79). The tied
/// velocities `held` keep a zero rate: their rows of the projected equations are replaced by
/// `eta_i_dot = 0` (a child's rotation tied to a held root velocity would otherwise drive it).
#[allow(clippy::too_many_arguments)]
pub fn project_on_constraint<T: Scalar>(
    kx: &DMatrix<T>,
    ke: &DMatrix<T>,
    mm: &DMatrix<T>,
    a21: &DMatrix<T>,
    a22: &DMatrix<T>,
    d: &DVector<T>,
    pi: &(DMatrix<T>, DMatrix<T>),
    held: &[usize],
    t: f64,
) -> Result<System1<T>, DynamicsError> {
    let none = DMatrix::zeros(kx.nrows(), 0);
    Ok(project_with_input(kx, ke, mm, a21, a22, d, &none, pi, held, t)?.0)
}

/// [`project_on_constraint`] with an input matrix `b` (mass form, dynamic rows): also returns
/// the projected input matrix `[0; (P22^T mm P22)^-1 P22^T b]`.
#[allow(clippy::too_many_arguments)]
pub fn project_with_input<T: Scalar>(
    kx: &DMatrix<T>,
    ke: &DMatrix<T>,
    mm: &DMatrix<T>,
    a21: &DMatrix<T>,
    a22: &DMatrix<T>,
    d: &DVector<T>,
    b: &DMatrix<T>,
    pi: &(DMatrix<T>, DMatrix<T>),
    held: &[usize],
    t: f64,
) -> Result<(System1<T>, DMatrix<T>), DynamicsError> {
    let (pi, pi_d) = pi;
    let npf = kx.nrows();
    let npt = pi.ncols() / 2;
    let blk = |m: &DMatrix<T>, r: usize, c: usize| m.view((r, c), (npf, npt)).into_owned();
    let (p11, p21, p22) = (blk(pi, 0, 0), blk(pi, npf, 0), blk(pi, npf, npt));
    let (p11d, p21d, p22d) = (blk(pi_d, 0, 0), blk(pi_d, npf, 0), blk(pi_d, npf, npt));
    // Kinematic rows: (P11^T P11) xi_t_dot = P11^T ((kx P11 + ke P21 - P11_dot) xi_t + ke P22 eta_t).
    let c11 = (p11.transpose() * &p11)
        .cholesky()
        .ok_or_else(|| DynamicsError {
            t,
            message: "the constraint (59) has dependent position coordinates".into(),
        })?;
    let kx_t = c11.solve(&(p11.transpose() * (kx * &p11 + ke * &p21 - &p11d)));
    let ke_t = c11.solve(&(p11.transpose() * (ke * &p22)));
    // Dynamic rows: P22^T [mm (P21 xi_t_dot + P21_dot xi_t + P22 eta_t_dot + P22_dot eta_t)
    //                     - a21 P11 xi_t - a22 (P21 xi_t + P22 eta_t) - d] = 0.
    let pt = p22.transpose();
    let mut mt = &pt * mm * &p22;
    let mut ax = &pt * (a21 * &p11 + a22 * &p21 - mm * (&p21d + &p21 * &kx_t));
    let mut ae = &pt * (a22 * &p22 - mm * (&p22d + &p21 * &ke_t));
    let mut dt = &pt * d;
    let mut bp = &pt * b;
    for &i in held {
        mt.row_mut(i).fill(T::zero());
        mt.column_mut(i).fill(T::zero());
        mt[(i, i)] = T::one();
        ax.row_mut(i).fill(T::zero());
        ae.row_mut(i).fill(T::zero());
        dt[i] = T::zero();
        bp.row_mut(i).fill(T::zero());
    }
    let ct = mt.cholesky().ok_or_else(|| DynamicsError {
        t,
        message: "the first-order mass matrix of the paper's form is not positive definite".into(),
    })?;
    let mut a = DMatrix::zeros(2 * npt, 2 * npt);
    a.view_mut((0, 0), (npt, npt)).copy_from(&kx_t);
    a.view_mut((0, npt), (npt, npt)).copy_from(&ke_t);
    a.view_mut((npt, 0), (npt, npt)).copy_from(&ct.solve(&ax));
    a.view_mut((npt, npt), (npt, npt)).copy_from(&ct.solve(&ae));
    let mut dd = DVector::zeros(2 * npt);
    dd.rows_mut(npt, npt).copy_from(&ct.solve(&dt));
    let mut bt = DMatrix::zeros(2 * npt, b.ncols());
    bt.rows_mut(npt, npt).copy_from(&ct.solve(&bp));
    Ok((System1 { a, d: dd }, bt))
}
