//! Attitude kinematics with 1-2-3 angles: direction cosines `C_s` (eq. 80) and the
//! angular-velocity transformation `D_s` (eq. 81), `omega_s = D_s theta_dot_s` (eq. 3b).
//!
//! `C_s` maps inertial components to body components (`V_s = C_s R_dot_s`, eq. 3a). `D_s` is
//! singular where `cos(theta_2) = 0`; [`theta_dot`] reports that instead of dividing by zero.

use crate::scalar::Scalar;
use nalgebra::{Matrix3, Vector3};

/// `|cos(theta_2)|` below which the 1-2-3 angles are treated as singular (eq. 81).
pub const GIMBAL_LOCK_COS: f64 = 1e-4;

/// The skew-symmetric (tilde) matrix of a vector: `skew(a) * b = a x b`.
#[inline]
pub fn skew<T: Scalar>(a: &Vector3<T>) -> Matrix3<T> {
    let o = T::zero();
    Matrix3::new(o, -a.z, a.y, a.z, o, -a.x, -a.y, a.x, o)
}

/// Direction cosines `C_s(theta)` of eq. (80): body components = `C_s` * inertial components.
pub fn direction_cosines<T: Scalar>(theta: &Vector3<T>) -> Matrix3<T> {
    let (s1, c1) = theta.x.sin_cos();
    let (s2, c2) = theta.y.sin_cos();
    let (s3, c3) = theta.z.sin_cos();
    Matrix3::new(
        c2 * c3,
        c1 * s3 + s1 * s2 * c3,
        s1 * s3 - c1 * s2 * c3,
        -c2 * s3,
        c1 * c3 - s1 * s2 * s3,
        s1 * c3 + c1 * s2 * s3,
        s2,
        -s1 * c2,
        c1 * c2,
    )
}

/// `D_s(theta)` of eq. (81): `omega_s = D_s theta_dot_s`.
pub fn angular_velocity_matrix<T: Scalar>(theta: &Vector3<T>) -> Matrix3<T> {
    let (s2, c2) = theta.y.sin_cos();
    let (s3, c3) = theta.z.sin_cos();
    let (zero, one) = (T::zero(), T::one());
    Matrix3::new(c2 * c3, s3, zero, -c2 * s3, c3, zero, s2, zero, one)
}

/// The attitude is at (or within [`GIMBAL_LOCK_COS`] of) `theta_2 = +-90 deg`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GimbalLock {
    pub theta_2: f64,
}

/// Why `theta_2 = +-90 deg` stops a run and what to do, in the words of every check that finds it
/// (the right-hand sides' and `integrate`'s check of its output samples).
pub const GIMBAL_LOCK_FIX: &str = "where the 1-2-3 angles of eq. (81) are singular; start the \
    body with other angles (rotate its body axes) so that its motion stays away from theta.2 = \
    +-90 deg";

impl GimbalLock {
    /// The right-hand sides' message for body `name`.
    pub fn message(&self, name: &str) -> String {
        format!(
            "body `{name}`: theta.2 = {:.6} rad reached +-90 deg, {GIMBAL_LOCK_FIX}",
            self.theta_2
        )
    }
}

/// `theta_dot = D_s^-1 omega_s` (eq. 19), in closed form; `Err` at `cos(theta_2) ~ 0`.
pub fn theta_dot<T: Scalar>(
    theta: &Vector3<T>,
    omega: &Vector3<T>,
) -> Result<Vector3<T>, GimbalLock> {
    let (s2, c2) = theta.y.sin_cos();
    let (s3, c3) = theta.z.sin_cos();
    // A traced formulation has no values to check: the generated code checks theta_2 itself.
    if !T::TRACED && c2.re().abs() < GIMBAL_LOCK_COS {
        return Err(GimbalLock {
            theta_2: theta.y.re(),
        });
    }
    let t1 = (c3 * omega.x - s3 * omega.y) / c2;
    let t2 = s3 * omega.x + c3 * omega.y;
    let t3 = omega.z - s2 * t1;
    Ok(Vector3::new(t1, t2, t3))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: usize, a: f64) -> Matrix3<f64> {
        // Frame rotation about a coordinate axis (passive), the building block of eq. (80).
        let (s, c) = a.sin_cos();
        match axis {
            0 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c),
            1 => Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c),
            _ => Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0),
        }
    }

    #[test]
    fn direction_cosines_are_the_1_2_3_product() {
        let th = Vector3::new(0.3, -0.7, 2.1);
        let c = direction_cosines(&th);
        let p = rot(2, th.z) * rot(1, th.y) * rot(0, th.x);
        assert!((c - p).norm() < 1e-15);
        assert!((c * c.transpose() - Matrix3::identity()).norm() < 1e-15);
    }

    #[test]
    fn d_matches_finite_difference_of_c() {
        // omega~ = -C_dot C^T (from C_dot = -omega~ C), checked against D theta_dot.
        let th = Vector3::new(0.4, 0.9, -1.3);
        let thd = Vector3::new(0.7, -0.2, 1.1);
        let h = 1e-6;
        let cp = direction_cosines(&(th + thd * h));
        let cm = direction_cosines(&(th - thd * h));
        let cdot = (cp - cm) / (2.0 * h);
        let w = -cdot * direction_cosines(&th).transpose();
        let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        let d = angular_velocity_matrix(&th);
        assert!(
            (d * thd - omega).norm() < 1e-8,
            "{}",
            (d * thd - omega).norm()
        );
        let back = theta_dot(&th, &omega).unwrap();
        assert!((back - thd).norm() < 1e-8);
    }

    #[test]
    fn gimbal_lock_is_reported() {
        let th = Vector3::new(0.1, std::f64::consts::FRAC_PI_2, 0.2);
        assert!(theta_dot(&th, &Vector3::new(1.0, 0.0, 0.0)).is_err());
    }
}
