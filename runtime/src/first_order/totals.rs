//! The perturbed solution's output quantities without allocating: the totals of
//! [`FirstOrder::totals`] (`R = R_0 + C_0^T U_1`, `theta = theta_0 + D_0^-1 beta_1`,
//! `V = V_0 + V_1`, `omega = omega_0 + omega_1`, `q`, `p`, and the tip) written straight into one
//! row of `states.csv` columns.
//!
//! `FirstOrder::totals` builds the whole first-order maps (`free_maps`, and `tied_map` for the
//! paper's form: dense `n x n_pos` matrices with their time derivatives, and the zero-order
//! right-hand side for those derivatives) and then multiplies them by the state; every output
//! sample allocated tens of matrices. The totals need only the maps' values applied to one
//! state, so here the recursions of eq. (59) run on the state itself, body by body (parents
//! first), on nalgebra's fixed-size 3-vectors and 3x3 matrices and buffers sized once in
//! [`Totals::new`]:
//!
//! ```text
//! paper's form (59):  beta_q1 = C_qp (beta_p1 + Psi_pq q_p)
//!                     w_q1    = C_qp (w~_p0 Psi_pq q_p + w_p1 + Psi_pq p_p)
//! U_q1 = C_qp (U_p1 - L~ beta_p1 + Phi_pq q_p)
//! V_q1 = V~_q0 (beta_q1 - C_qp beta_p1) + C_qp (V_p1 - L~ w_p1 + w~_p0 Phi_pq q_p + Phi_pq p_p)
//! ```
//!
//! NOTE: hand-written rather than taken from a crate: no crate knows these maps, and the fixed
//! 3x3 blocks (nalgebra's stack types) are all it needs. `tests/generated_perturbed.rs` checks it
//! against `FirstOrder::totals` on every shipped model and form, and that it does not allocate.

use super::synthesis::FirstOrder;
use crate::kinematics::{angular_velocity_matrix, direction_cosines};
use crate::model::FirstOrderForm;
use crate::zero_order::{Kinematics0, Tree};
use nalgebra::{Matrix3, Vector3};

/// One body's constants of the output (copied from the [`FirstOrder`] once).
#[derive(Debug, Clone)]
struct BodyOut {
    parent: Option<usize>,
    /// Hinge point on the parent, parent axes (`L`).
    hinge: Vector3<f64>,
    /// `Phi_p` and `Psi_p` at the hinge, 3 x n_q of the parent, column-major.
    phi_hinge: Vec<f64>,
    psi_hinge: Vec<f64>,
    /// The undeformed far end, body axes, and `Phi` there (3 x n_q, column-major).
    tip: Vector3<f64>,
    phi_tip: Vec<f64>,
    n_q: usize,
    /// Offset of the body's `q` within the elastic block.
    q_off: usize,
}

/// `sum_k m[:, k] v[k]` for a 3 x n column-major `m`.
fn times(m: &[f64], v: &[f64]) -> Vector3<f64> {
    let mut out = Vector3::zeros();
    for (k, vk) in v.iter().enumerate() {
        out += Vector3::new(m[3 * k], m[3 * k + 1], m[3 * k + 2]) * *vk;
    }
    out
}

fn v3(x: &[f64], i: usize) -> Vector3<f64> {
    Vector3::new(x[i], x[i + 1], x[i + 2])
}

/// Working memory and constants of the allocation-free totals of one [`FirstOrder`].
#[derive(Debug, Clone)]
pub struct Totals {
    form: FirstOrderForm,
    tree: Tree,
    bodies: Vec<BodyOut>,
    n_bodies: usize,
    /// Dimension of the zero-order state.
    n0: usize,
    /// Positions of the first-order state (the nonlinear layout's or the paper's `6 + n_q`).
    np1: usize,
    k0: Kinematics0,
    /// Per body: `U_1`, `beta_1`, `V_1`, `w_1` (the first-order perturbations, body axes).
    u: Vec<Vector3<f64>>,
    beta: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    w: Vec<Vector3<f64>>,
}

impl Totals {
    pub fn new(fo: &FirstOrder) -> Totals {
        let nl = &fo.nl;
        let lay = &nl.layout;
        let n = lay.n_bodies;
        let col_major = |m: &nalgebra::DMatrix<f64>| m.as_slice().to_vec();
        let bodies = (0..n)
            .map(|s| BodyOut {
                parent: nl.parent[s],
                hinge: nl.hinge[s],
                phi_hinge: col_major(&nl.phi_hinge[s]),
                psi_hinge: col_major(&fo.psi_hinge()[s]),
                tip: nl.tip[s].0,
                phi_tip: col_major(&nl.tip[s].1),
                n_q: lay.n_q[s],
                q_off: lay.q_off[s],
            })
            .collect();
        let np1 = match fo.joints {
            FirstOrderForm::FreeJoint => lay.n_pos(),
            FirstOrderForm::Paper => 6 + lay.n_q_total(),
        };
        Totals {
            form: fo.joints,
            tree: fo.zero.eqs.tree.clone(),
            bodies,
            n_bodies: n,
            n0: fo.zero.layout().dim(),
            np1,
            k0: Kinematics0::new(n),
            u: vec![Vector3::zeros(); n],
            beta: vec![Vector3::zeros(); n],
            v: vec![Vector3::zeros(); n],
            w: vec![Vector3::zeros(); n],
        }
    }

    /// Columns of one body: `R`, `theta`, `V`, `omega` (3 each), `q`, `p` (`n_q` each), `tip`.
    pub fn body_width(&self, s: usize) -> usize {
        15 + 2 * self.bodies[s].n_q
    }

    /// Columns of one row (every body, without `t`): the `states.csv` columns after `t`.
    pub fn width(&self) -> usize {
        (0..self.n_bodies).map(|s| self.body_width(s)).sum()
    }

    /// The totals of the perturbed state `x = [x0; x1]` into `out` (length [`Self::width`]), in
    /// the column order of `states.csv`; never allocates.
    pub fn write(&mut self, x: &[f64], out: &mut [f64]) {
        let (x0, x1) = x.split_at(self.n0);
        self.k0.update(&self.tree, x0);
        let n = self.n_bodies;
        let np1 = self.np1;
        let (xi, eta) = x1.split_at(np1);
        // Where body s's rotation (free joint) and elastic coordinates sit in xi/eta.
        let q_base = match self.form {
            FirstOrderForm::FreeJoint => 3 + 3 * n,
            FirstOrderForm::Paper => 6,
        };
        let mut col = 0;
        for s in 0..n {
            let b = &self.bodies[s];
            let q = &xi[q_base + b.q_off..q_base + b.q_off + b.n_q];
            let p = &eta[q_base + b.q_off..q_base + b.q_off + b.n_q];
            let (c0, w0, v0) = (self.k0.c[s], self.k0.omega[s], self.k0.v[s]);
            match b.parent {
                None => {
                    self.u[s] = v3(xi, 0);
                    self.v[s] = v3(eta, 0);
                    self.beta[s] = v3(xi, 3);
                    self.w[s] = v3(eta, 3);
                }
                Some(pa) => {
                    let pb = &self.bodies[pa];
                    let qp = &xi[q_base + pb.q_off..q_base + pb.q_off + pb.n_q];
                    let pp = &eta[q_base + pb.q_off..q_base + pb.q_off + pb.n_q];
                    let cqp = c0 * self.k0.c[pa].transpose();
                    let wp0 = self.k0.omega[pa];
                    match self.form {
                        FirstOrderForm::FreeJoint => {
                            self.beta[s] = v3(xi, 3 + 3 * s);
                            self.w[s] = v3(eta, 3 + 3 * s);
                        }
                        FirstOrderForm::Paper => {
                            let psi_q = times(&b.psi_hinge, qp);
                            let psi_p = times(&b.psi_hinge, pp);
                            self.beta[s] = cqp * (self.beta[pa] + psi_q);
                            self.w[s] = cqp * (wp0.cross(&psi_q) + self.w[pa] + psi_p);
                        }
                    }
                    let l = b.hinge;
                    let phi_q = times(&b.phi_hinge, qp);
                    let phi_p = times(&b.phi_hinge, pp);
                    // -L~ a = a x L
                    self.u[s] = cqp * (self.u[pa] + self.beta[pa].cross(&l) + phi_q);
                    self.v[s] = v0.cross(&(self.beta[s] - cqp * self.beta[pa]))
                        + cqp * (self.v[pa] + self.w[pa].cross(&l) + wp0.cross(&phi_q) + phi_p);
                }
            }
            let th0 = self.k0.theta[s];
            let dinv = angular_velocity_matrix(&th0)
                .try_inverse()
                .unwrap_or_else(Matrix3::zeros);
            let theta = th0 + dinv * self.beta[s];
            let c = direction_cosines(&theta);
            let r = self.k0.r[s] + c0.transpose() * self.u[s];
            let tip = r + c.transpose() * (b.tip + times(&b.phi_tip, q));
            let row = &mut out[col..col + 15 + 2 * b.n_q];
            row[0..3].copy_from_slice(r.as_slice());
            row[3..6].copy_from_slice(theta.as_slice());
            row[6..9].copy_from_slice((v0 + self.v[s]).as_slice());
            row[9..12].copy_from_slice((w0 + self.w[s]).as_slice());
            row[12..12 + b.n_q].copy_from_slice(q);
            row[12 + b.n_q..12 + 2 * b.n_q].copy_from_slice(p);
            row[12 + 2 * b.n_q..].copy_from_slice(tip.as_slice());
            col += 15 + 2 * b.n_q;
        }
    }
}
