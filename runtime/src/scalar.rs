//! The scalar of the generic assembly, nonlinear (eqs. 18-28), zero order (30-58) and first
//! order (59-79): `f64` for the right-hand side and `num-dual`'s vector dual numbers [`Dual`]
//! for its exact Jacobian by forward-mode automatic differentiation (`Nonlinear::jacobian`,
//! `ZeroOrder::jacobian`, `FirstOrder::jacobian`). The assembly is written once over [`Scalar`] and
//! monomorphized; the `f64` instance calls nalgebra's own kernels through the products below,
//! so it runs the code it ran before the assembly became generic.
//!
//! The model's constant integrals stay `f64`: nalgebra does not multiply a `DMatrix<f64>` by a
//! `DVector<T>`, so the few mixed products are methods of [`Scalar`], written once for any
//! scalar and overridden by nalgebra's `f64` kernels.

use nalgebra::{DMatrix, DVector, Matrix3, RealField, Vector3};
use num_dual::DualSVec64;

/// Columns of the Jacobian carried by one dual number (one pass of the assembly gives this many
/// columns; a state of dim n takes `ceil(n / DUAL_WIDTH)` passes).
pub const DUAL_WIDTH: usize = 8;

/// The dual number of the Jacobian passes: value and [`DUAL_WIDTH`] directional derivatives.
pub type Dual = DualSVec64<DUAL_WIDTH>;

/// A real scalar the generic assembly runs on.
pub trait Scalar: RealField + Copy {
    /// Whether the scalar carries derivatives (`false` for `f64`: work that only matters for a
    /// derivative, such as a control law's sensitivity, is skipped).
    const DUAL: bool;
    /// Whether the scalar records an expression graph instead of computing values (the
    /// build-time generator's symbolic scalar): checks that read values (a singular attitude, a
    /// deflection past its beam) are skipped, and the generated code makes them on its own.
    const TRACED: bool = false;
    /// A constant (no derivative).
    fn c(v: f64) -> Self;
    /// The value (real part).
    fn re(&self) -> f64;

    /// `a x` for a constant matrix `a` (rows x cols) and `x` of length cols.
    fn mat_vec(a: &DMatrix<f64>, x: &[Self]) -> DVector<Self> {
        DVector::from_fn(a.nrows(), |i, _| {
            let mut acc = Self::zero();
            for (j, &xj) in x.iter().enumerate() {
                let aij = a[(i, j)];
                if aij != 0.0 {
                    acc += Self::c(aij) * xj;
                }
            }
            acc
        })
    }

    /// `a^T x` for a constant matrix `a` (rows x cols) and `x` of length rows.
    fn tr_mat_vec(a: &DMatrix<f64>, x: &[Self]) -> DVector<Self> {
        DVector::from_fn(a.ncols(), |j, _| Self::dot(a.column(j).as_slice(), x))
    }

    /// `a . x` for constant `a`.
    fn dot(a: &[f64], x: &[Self]) -> Self {
        let mut acc = Self::zero();
        for (&ai, &xi) in a.iter().zip(x) {
            if ai != 0.0 {
                acc += Self::c(ai) * xi;
            }
        }
        acc
    }

    /// `a s` for a constant matrix and a scalar.
    fn scaled(a: &DMatrix<f64>, s: Self) -> DMatrix<Self> {
        a.map(|v| Self::c(v) * s)
    }

    /// The constant matrix in this scalar.
    fn lift(a: &DMatrix<f64>) -> DMatrix<Self> {
        a.map(Self::c)
    }

    /// `a b` for a matrix `a` in this scalar and a constant `b`.
    fn mul_const(a: &DMatrix<Self>, b: &DMatrix<f64>) -> DMatrix<Self> {
        a * Self::lift(b)
    }

    /// `a b` for a constant `a` and a matrix `b` in this scalar.
    fn const_mul(a: &DMatrix<f64>, b: &DMatrix<Self>) -> DMatrix<Self> {
        Self::lift(a) * b
    }

    /// `a^T b` for a constant `a` and a matrix `b` in this scalar.
    fn const_tr_mul(a: &DMatrix<f64>, b: &DMatrix<Self>) -> DMatrix<Self> {
        Self::lift(a).tr_mul(b)
    }
}

impl Scalar for f64 {
    const DUAL: bool = false;
    #[inline]
    fn c(v: f64) -> f64 {
        v
    }
    #[inline]
    fn re(&self) -> f64 {
        *self
    }
    fn mat_vec(a: &DMatrix<f64>, x: &[f64]) -> DVector<f64> {
        a * DVector::from_column_slice(x)
    }
    fn tr_mat_vec(a: &DMatrix<f64>, x: &[f64]) -> DVector<f64> {
        a.tr_mul(&DVector::from_column_slice(x))
    }
    fn dot(a: &[f64], x: &[f64]) -> f64 {
        a.iter().zip(x).map(|(a, b)| a * b).sum()
    }
    fn scaled(a: &DMatrix<f64>, s: f64) -> DMatrix<f64> {
        a * s
    }
    fn lift(a: &DMatrix<f64>) -> DMatrix<f64> {
        a.clone()
    }
    fn mul_const(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
        a * b
    }
    fn const_mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
        a * b
    }
    fn const_tr_mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
        a.tr_mul(b)
    }
}

impl<const N: usize> Scalar for DualSVec64<N> {
    const DUAL: bool = true;
    #[inline]
    fn c(v: f64) -> Self {
        DualSVec64::from_re(v)
    }
    #[inline]
    fn re(&self) -> f64 {
        self.re
    }
}

/// A scalar that the model's numbers of type `N` lift into: the formulation's constant data
/// (masses, integrals, hinge points, axes) is held in `N`, and the assembly in scalar `T`
/// reads it through [`Lift::num`]. On the generic path `N = f64` (for `T = f64` and the dual
/// numbers of the Jacobians); the build-time generator traces the same assembly with `N = T`
/// its symbolic scalar, so that the model's numbers are inputs of the generated code.
pub trait Lift<N: Scalar>: Scalar {
    fn num(n: N) -> Self;

    /// `a x` for a matrix `a` of numbers (rows x cols) and `x` of length cols.
    fn mat_vec_n(a: &DMatrix<N>, x: &[Self]) -> DVector<Self> {
        DVector::from_fn(a.nrows(), |i, _| {
            (x.iter().enumerate()).fold(Self::zero(), |acc, (j, &xj)| {
                acc + Self::num(a[(i, j)]) * xj
            })
        })
    }

    /// `a^T x` for a matrix `a` of numbers (rows x cols) and `x` of length rows.
    fn tr_mat_vec_n(a: &DMatrix<N>, x: &[Self]) -> DVector<Self> {
        DVector::from_fn(a.ncols(), |j, _| Self::dot_n(a.column(j).as_slice(), x))
    }

    /// `a . x` for numbers `a`.
    fn dot_n(a: &[N], x: &[Self]) -> Self {
        (a.iter().zip(x)).fold(Self::zero(), |acc, (&ai, &xi)| acc + Self::num(ai) * xi)
    }

    /// `a s` for a matrix of numbers and a scalar.
    fn scaled_n(a: &DMatrix<N>, s: Self) -> DMatrix<Self> {
        a.map(|v| Self::num(v) * s)
    }

    /// The matrix of numbers in this scalar.
    fn lift_n(a: &DMatrix<N>) -> DMatrix<Self> {
        a.map(Self::num)
    }
}

/// The generic path's numbers: `f64`, through [`Scalar`]'s products (nalgebra's kernels for
/// `T = f64`).
impl<T: Scalar> Lift<f64> for T {
    #[inline]
    fn num(n: f64) -> T {
        T::c(n)
    }
    fn mat_vec_n(a: &DMatrix<f64>, x: &[T]) -> DVector<T> {
        T::mat_vec(a, x)
    }
    fn tr_mat_vec_n(a: &DMatrix<f64>, x: &[T]) -> DVector<T> {
        T::tr_mat_vec(a, x)
    }
    fn dot_n(a: &[f64], x: &[T]) -> T {
        T::dot(a, x)
    }
    fn scaled_n(a: &DMatrix<f64>, s: T) -> DMatrix<T> {
        T::scaled(a, s)
    }
    fn lift_n(a: &DMatrix<f64>) -> DMatrix<T> {
        T::lift(a)
    }
}

/// A 3-vector of numbers `N` in scalar `T`.
#[inline]
pub fn lift3n<N: Scalar, T: Lift<N>>(v: &Vector3<N>) -> Vector3<T> {
    v.map(T::num)
}

/// A 3x3 matrix of numbers `N` in scalar `T`.
#[inline]
pub fn lift33n<N: Scalar, T: Lift<N>>(m: &Matrix3<N>) -> Matrix3<T> {
    m.map(T::num)
}

/// A constant 3-vector in scalar `T`.
#[inline]
pub fn lift3<T: Scalar>(v: &Vector3<f64>) -> Vector3<T> {
    v.map(T::c)
}

/// A constant 3x3 matrix in scalar `T`.
#[inline]
pub fn lift33<T: Scalar>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(T::c)
}

/// `Vector3` from the first three entries of a slice.
#[inline]
pub fn v3<T: Scalar>(x: &[T]) -> Vector3<T> {
    Vector3::new(x[0], x[1], x[2])
}

/// The dual numbers of `x` seeded for columns `j0 .. j0 + DUAL_WIDTH` of a Jacobian: entry
/// `j0 + k` carries the unit derivative `k`, every other entry none.
pub fn seeded(x: &[f64], j0: usize) -> Vec<Dual> {
    x.iter()
        .enumerate()
        .map(|(j, &v)| {
            let d = Dual::from_re(v);
            if j >= j0 && j < j0 + DUAL_WIDTH {
                d.derivative(j - j0)
            } else {
                d
            }
        })
        .collect()
}

/// Derivative `k` of a dual number (0 where it carries none).
#[inline]
pub fn eps(d: &Dual, k: usize) -> f64 {
    d.eps.0.as_ref().map_or(0.0, |e| e[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mixed_products_agree_on_both_scalars() {
        let a = DMatrix::from_fn(3, 4, |i, j| (i as f64 + 1.0) * (j as f64 - 1.5));
        let x = [0.3, -1.2, 2.0, 0.7];
        let y = [1.0, -2.0, 0.5];
        let xd: Vec<Dual> = seeded(&x, 0);
        let yd: Vec<Dual> = seeded(&y, 0);
        let f = f64::mat_vec(&a, &x);
        let d = Dual::mat_vec(&a, &xd);
        let g = f64::tr_mat_vec(&a, &y);
        let e = Dual::tr_mat_vec(&a, &yd);
        for i in 0..3 {
            assert_eq!(f[i], d[i].re);
            // d(a x)_i / dx_k = a_ik, exactly.
            for k in 0..4 {
                assert_eq!(eps(&d[i], k), a[(i, k)]);
            }
        }
        for j in 0..4 {
            assert!((g[j] - e[j].re).abs() < 1e-15);
            for k in 0..3 {
                assert_eq!(eps(&e[j], k), a[(k, j)]);
            }
        }
    }
}
