//! Zero-order kinematical synthesis, eqs. (42)-(58), for any tree.
//!
//! Independent state (45a): `x^c = [R_1, theta_1..theta_N, V_1, omega_1..omega_N]`, dimension
//! `6(N+1)`. For every body, `x_s^u = T_s0 x^c + e_s0` (44): its position follows from the root
//! through the hinges (43a), its velocity from (42c) applied along the path from the root,
//!
//! ```text
//! V_s = C_s1 V_1 - sum over hinges (j -> k) on the path of C_sj L~_jk omega_j        (43b)
//! ```
//!
//! and its angles and angular velocity are its own (42b), (42d). Projecting the disjoint
//! equations (48) on the constraint with `T_0^T` gives (56)-(58):
//!
//! ```text
//! (T^T M T) x_dot = T^T [ C x^u + B f - M (T_dot x + e_dot) ]
//! ```
//!
//! `T_s0` is stored as its non-zero 3x3 blocks (a tree path, not a dense 12 x 6(N+1) matrix);
//! [`dense_t0`] builds the paper's full `T_0`, `T_0-dot`, `e_0` for checks and inspection.

use crate::kinematics::{direction_cosines, skew};
use crate::scalar::{lift3n, v3, Lift, Scalar};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// The tree, as the synthesis needs it; its numbers (the hinge points) in `N` (see
/// [`crate::scalar::Lift`]).
#[derive(Debug, Clone)]
pub struct Tree<N: Scalar = f64> {
    /// `parent[s]`, `None` for the root (index 0). Parents precede children.
    pub parent: Vec<Option<usize>>,
    /// Hinge point `L_ps` of body `s` on its parent, parent body axes (m).
    pub hinge: Vec<Vector3<N>>,
    /// For every body, the hinges from the root to it, as (parent, child) pairs, root first.
    pub path: Vec<Vec<(usize, usize)>>,
}

impl<N: Scalar> Tree<N> {
    pub fn new(parent: Vec<Option<usize>>, hinge: Vec<Vector3<N>>) -> Tree<N> {
        let n = parent.len();
        let mut path: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n];
        for s in 0..n {
            if let Some(p) = parent[s] {
                debug_assert!(p < s, "bodies must be in tree order");
                let mut v = path[p].clone();
                v.push((p, s));
                path[s] = v;
            }
        }
        Tree {
            parent,
            hinge,
            path,
        }
    }

    pub fn len(&self) -> usize {
        self.parent.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// The same tree with its numbers mapped by `f`, in the order of [`Self::numbers`].
    pub fn map_numbers<M: Scalar>(&self, f: &mut impl FnMut(N) -> M) -> Tree<M> {
        Tree {
            parent: self.parent.clone(),
            hinge: self.hinge.iter().map(|h| h.map(&mut *f)).collect(),
            path: self.path.clone(),
        }
    }
}

/// Index layout of the independent zero-order state (45a).
#[derive(Debug, Clone, Copy)]
pub struct Layout0 {
    pub n_bodies: usize,
}

impl Layout0 {
    /// Number of position coordinates `3 + 3N` (also the number of velocities).
    pub fn n_pos(&self) -> usize {
        3 + 3 * self.n_bodies
    }
    /// State dimension `6(N+1)`.
    pub fn dim(&self) -> usize {
        2 * self.n_pos()
    }
    pub fn r1(&self) -> usize {
        0
    }
    pub fn theta(&self, s: usize) -> usize {
        3 + 3 * s
    }
    pub fn v1(&self) -> usize {
        self.n_pos()
    }
    pub fn omega(&self, s: usize) -> usize {
        self.n_pos() + 3 + 3 * s
    }
}

/// Per-evaluation kinematic quantities of every body, computed once from `x^c`, in the scalar
/// `T` of the evaluation (`f64` for the right-hand side, [`crate::scalar::Dual`] for the
/// perturbed solution's zero-order Jacobian columns).
#[derive(Debug, Clone)]
pub struct Kinematics0<T: Scalar = f64> {
    /// `C_s` (eq. 80).
    pub c: Vec<Matrix3<T>>,
    pub theta: Vec<Vector3<T>>,
    pub omega: Vec<Vector3<T>>,
    /// Inertial position of each body-axes origin (43a).
    pub r: Vec<Vector3<T>>,
    /// Body-axes velocity of each origin (43b).
    pub v: Vec<Vector3<T>>,
    /// `e_dot_s` (R rows of eq. 45b differentiated): `sum C_j^T w~_j L_jk` along the path.
    pub e_dot: Vec<Vector3<T>>,
    /// `(T_dot_s x)` for the V rows: `C_dot_s1 V_1 - sum C_dot_sj L~_jk w_j`.
    pub t_dot_x_v: Vec<Vector3<T>>,
}

impl<T: Scalar> Kinematics0<T> {
    pub fn new(n: usize) -> Self {
        Kinematics0 {
            c: vec![Matrix3::identity(); n],
            theta: vec![Vector3::zeros(); n],
            omega: vec![Vector3::zeros(); n],
            r: vec![Vector3::zeros(); n],
            v: vec![Vector3::zeros(); n],
            e_dot: vec![Vector3::zeros(); n],
            t_dot_x_v: vec![Vector3::zeros(); n],
        }
    }

    /// Evaluates eqs. (43)-(45) and the time derivatives of `T_s0` and `e_s0` at `x^c`.
    pub fn update<N: Scalar>(&mut self, tree: &Tree<N>, x: &[T])
    where
        T: Lift<N>,
    {
        let lay = Layout0 {
            n_bodies: tree.len(),
        };
        for s in 0..tree.len() {
            self.theta[s] = v3(&x[lay.theta(s)..]);
            self.omega[s] = v3(&x[lay.omega(s)..]);
            self.c[s] = direction_cosines(&self.theta[s]);
        }
        let r1 = v3(&x[lay.r1()..]);
        let v1 = v3(&x[lay.v1()..]);
        for s in 0..tree.len() {
            let cs = self.c[s];
            let ws = self.omega[s];
            // C_s1 = C_s C_1^T and its derivative -w~_s C_s1 + C_s1 w~_1 (from C_dot = -w~ C).
            let cs1 = cs * self.c[0].transpose();
            let cs1_dot = -skew(&ws) * cs1 + cs1 * skew(&self.omega[0]);
            let mut r = r1;
            let mut v = cs1 * v1;
            let mut e_dot = Vector3::zeros();
            let mut tdx = cs1_dot * v1;
            for &(j, k) in &tree.path[s] {
                let l = lift3n::<N, T>(&tree.hinge[k]);
                let cj = self.c[j];
                let wj = self.omega[j];
                r += cj.transpose() * l;
                let csj = cs * cj.transpose();
                let csj_dot = -skew(&ws) * csj + csj * skew(&wj);
                // -C_sj L~ w_j = -C_sj (L x w_j) = C_sj (w_j x L)
                let wl = wj.cross(&l);
                v += csj * wl;
                e_dot += cj.transpose() * wl;
                tdx += csj_dot * wl;
            }
            self.r[s] = r;
            self.v[s] = v;
            self.e_dot[s] = e_dot;
            self.t_dot_x_v[s] = tdx;
        }
    }

    /// The non-zero 3x3 blocks of the V rows of `T_s0` (47b) for body `s` with the rotation
    /// `C_s1` factored out on the left (`T_s0`'s V rows are `C_s1 U_s`, `U_s` in the root's
    /// axes), as `(column of x^c, block)`: the identity at `V_1`, `-C_1j L~_jk` at `omega_j`
    /// (`C_1j = C_1 C_j^T`, the identity for the root). With them the projection uses
    /// `C_s1^T C_s1 = I` exactly (`Equations0::system`).
    pub fn v_row_blocks_root<N: Scalar>(
        &self,
        tree: &Tree<N>,
        s: usize,
        out: &mut Vec<(usize, Matrix3<T>)>,
    ) where
        T: Lift<N>,
    {
        let lay = Layout0 {
            n_bodies: tree.len(),
        };
        out.clear();
        out.push((lay.v1(), Matrix3::identity()));
        for &(j, k) in &tree.path[s] {
            let l = skew(&lift3n::<N, T>(&tree.hinge[k]));
            let block = if j == 0 {
                -l
            } else {
                -(self.c[0] * self.c[j].transpose()) * l
            };
            out.push((lay.omega(j), block));
        }
    }

    /// The non-zero 3x3 blocks of the V rows of `T_s0` (47b) for body `s`, as
    /// `(column of x^c, block)`: `C_s1` at `V_1`, `-C_sj L~_jk` at `omega_j`
    /// ([`Self::v_row_blocks_root`] with `C_s1` multiplied in).
    pub fn v_row_blocks<N: Scalar>(
        &self,
        tree: &Tree<N>,
        s: usize,
        out: &mut Vec<(usize, Matrix3<T>)>,
    ) where
        T: Lift<N>,
    {
        self.v_row_blocks_root(tree, s, out);
        let cs1 = self.c[s] * self.c[0].transpose();
        for (_, block) in out.iter_mut() {
            *block = cs1 * *block;
        }
    }
}

/// The paper's dense `T_0` (12N x 6(N+1)), `T_0-dot`, `e_0` and `e_0-dot` (12N), eqs. (44)-(55),
/// with the unconstrained per-body states ordered `[R_s, theta_s, V_s, omega_s]` as in (32a).
pub fn dense_t0(
    tree: &Tree,
    k: &Kinematics0,
) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let n = tree.len();
    let lay = Layout0 { n_bodies: n };
    let mut t = DMatrix::zeros(12 * n, lay.dim());
    let mut td = DMatrix::zeros(12 * n, lay.dim());
    let mut e = DVector::zeros(12 * n);
    let mut ed = DVector::zeros(12 * n);
    let id = Matrix3::<f64>::identity();
    for s in 0..n {
        let row = 12 * s;
        t.fixed_view_mut::<3, 3>(row, lay.r1()).copy_from(&id);
        t.fixed_view_mut::<3, 3>(row + 3, lay.theta(s))
            .copy_from(&id);
        t.fixed_view_mut::<3, 3>(row + 9, lay.omega(s))
            .copy_from(&id);
        let cs = k.c[s];
        let ws = k.omega[s];
        let cs1 = cs * k.c[0].transpose();
        t.fixed_view_mut::<3, 3>(row + 6, lay.v1()).copy_from(&cs1);
        td.fixed_view_mut::<3, 3>(row + 6, lay.v1())
            .copy_from(&(-skew(&ws) * cs1 + cs1 * skew(&k.omega[0])));
        let mut es = Vector3::zeros();
        let mut esd = Vector3::zeros();
        for &(j, kk) in &tree.path[s] {
            let l = tree.hinge[kk];
            let csj = cs * k.c[j].transpose();
            let csj_dot = -skew(&ws) * csj + csj * skew(&k.omega[j]);
            let mut blk = t.fixed_view_mut::<3, 3>(row + 6, lay.omega(j));
            blk -= csj * skew(&l);
            let mut blkd = td.fixed_view_mut::<3, 3>(row + 6, lay.omega(j));
            blkd -= csj_dot * skew(&l);
            es += k.c[j].transpose() * l;
            esd += k.c[j].transpose() * k.omega[j].cross(&l);
        }
        e.fixed_rows_mut::<3>(row).copy_from(&es);
        ed.fixed_rows_mut::<3>(row).copy_from(&esd);
    }
    (t, td, e, ed)
}
