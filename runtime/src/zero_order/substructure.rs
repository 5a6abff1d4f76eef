//! Zero-order substructure equations, eqs. (30)-(34): each body as if it were rigid, with its
//! undeformed mass integrals `m_s`, `S_s0`, `J_s0`.
//!
//! Eq. (33) reads `M_s0 x_dot_s0 = C_s0 x_s0 + B_s0 f_s0` with the 12x12 matrices of (34a)-(34c);
//! the kinematic rows (31) have identity mass, the dynamic rows the 6x6 rigid-body mass matrix.

use crate::integrals::Integrals;
use crate::kinematics::skew;
use crate::scalar::{lift33n, lift3n, Lift, Scalar};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// The constant zero-order data of one substructure, in numbers `N` (see
/// [`crate::scalar::Lift`]).
#[derive(Debug, Clone)]
pub struct Substructure0<N: Scalar = f64> {
    pub mass: N,
    /// First moment `S_s0` (kg m), body axes, eq. (14).
    pub s0: Vector3<N>,
    /// Inertia `J_s0` about the body-axes origin (kg m^2), eq. (14).
    pub j0: Matrix3<N>,
    /// Dynamic block of `M_s0`, eq. (34a): `[[m I, S~^T], [S~, J]]` (6x6), from the three above.
    pub mass_matrix: Matrix6<N>,
}

impl Substructure0 {
    pub fn new(integrals: &Integrals) -> Self {
        Substructure0::from_parts(integrals.mass, integrals.s0, integrals.j0)
    }
}

impl<N: Scalar> Substructure0<N> {
    /// The data of a body of mass `m`, first moment `s0` and inertia `j0`.
    pub fn from_parts(m: N, s0: Vector3<N>, j0: Matrix3<N>) -> Self {
        let st = skew(&s0);
        let mut mm = Matrix6::zeros();
        mm.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * m));
        mm.fixed_view_mut::<3, 3>(0, 3).copy_from(&st.transpose());
        mm.fixed_view_mut::<3, 3>(3, 0).copy_from(&st);
        mm.fixed_view_mut::<3, 3>(3, 3).copy_from(&j0);
        Substructure0 {
            mass: m,
            s0,
            j0,
            mass_matrix: mm,
        }
    }

    /// The same data with its numbers mapped by `f`: the mass, `S_s0`, `J_s0` (column-major);
    /// the mass matrix is formed from them again.
    pub fn map_numbers<M: Scalar>(&self, f: &mut impl FnMut(N) -> M) -> Substructure0<M> {
        let m = f(self.mass);
        let s0 = self.s0.map(&mut *f);
        let j0 = self.j0.map(&mut *f);
        Substructure0::from_parts(m, s0, j0)
    }

    /// Dynamic rows of `C_s0 x_s0 + B_s0 f_s0`, eqs. (30a)-(30b), (34b)-(34c):
    /// `[-m w~ V + w~ S~ w + F ; -S~ w~ V - w~ J w + M]`, with `force` and `moment` the resultant
    /// actuator force and moment about the body-axes origin (body axes). Generic over the scalar
    /// of the state (`V`, `w`); the loads are given.
    pub fn dynamic_rhs<T: Lift<N>>(
        &self,
        v: &Vector3<T>,
        w: &Vector3<T>,
        force: &Vector3<T>,
        moment: &Vector3<T>,
    ) -> Vector6<T> {
        let s = lift3n::<N, T>(&self.s0);
        let m = T::num(self.mass);
        // w~ S~ w = w x (S x w); S~ w~ V = S x (w x V).
        let lin = -(w.cross(v) * m) + w.cross(&s.cross(w)) + force;
        let ang = -s.cross(&w.cross(v)) - w.cross(&(lift33n::<N, T>(&self.j0) * w)) + moment;
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }
}

impl Substructure0 {
    /// Kinetic energy `1/2 [V; w]^T M [V; w]` (J), eq. (4) with `u = 0`.
    pub fn kinetic_energy(&self, v: &Vector3<f64>, w: &Vector3<f64>) -> f64 {
        let y = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
        0.5 * y.dot(&(self.mass_matrix * y))
    }

    /// Linear momentum `m V + w x S` and angular momentum about the body-axes origin
    /// `S x V + J w`, both in body axes.
    pub fn momenta(&self, v: &Vector3<f64>, w: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        (
            self.mass * v + w.cross(&self.s0),
            self.s0.cross(v) + self.j0 * w,
        )
    }
}
