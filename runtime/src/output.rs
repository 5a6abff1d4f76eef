//! What a solution reports for a state, in the same physical terms whatever the solution: a
//! [`BodySnapshot`] of every body ([`Observe`]), the bodies' far ends ([`tip_points`]) and the
//! order of a body's `states.csv` columns ([`BodySnapshot::columns`]). The solutions of every
//! order produce these; output, plots and comparisons read them.

use crate::model::{BodyKind, Model};
use nalgebra::{Matrix3, Vector3};

/// State of one body at one instant, in physical terms.
#[derive(Debug, Clone, PartialEq)]
pub struct BodySnapshot {
    /// Inertial position of the body-axes origin (m).
    pub r: Vector3<f64>,
    /// 1-2-3 angles (rad), eq. (80).
    pub theta: Vector3<f64>,
    /// Body-axes velocity of the origin (m/s).
    pub v: Vector3<f64>,
    /// Body-axes angular velocity (rad/s).
    pub omega: Vector3<f64>,
    /// Elastic coordinates `q_s` (m) and velocities `p_s` (m/s); empty for rigid bodies and for
    /// the zero-order solution.
    pub q: Vec<f64>,
    pub p: Vec<f64>,
    /// Direction cosines `C_s` (inertial to body).
    pub c: Matrix3<f64>,
    /// Inertial position of the far end: a beam's `xi = xi_r` with its elastic displacement, a
    /// rigid body's centre of mass (m).
    pub tip: Vector3<f64>,
}

impl BodySnapshot {
    /// The body's `states.csv` columns in order: `R`, `theta`, `V`, `omega`, `q`, `p`, `tip`.
    pub fn columns(&self) -> impl Iterator<Item = f64> + '_ {
        self.r
            .iter()
            .chain(self.theta.iter())
            .chain(self.v.iter())
            .chain(self.omega.iter())
            .chain(self.q.iter())
            .chain(self.p.iter())
            .chain(self.tip.iter())
            .copied()
    }
}

/// Maps a state of a solution to the bodies' snapshots.
pub trait Observe {
    fn snapshot(&self, x: &[f64]) -> Vec<BodySnapshot>;
}

/// The undeformed far end of each body in its body axes (see [`BodySnapshot::tip`]).
pub fn tip_points(model: &Model) -> Vec<Vector3<f64>> {
    model
        .bodies
        .iter()
        .map(|b| match &b.kind {
            BodyKind::Beam(bm) => Vector3::new(bm.xi[1] * bm.length, 0.0, 0.0),
            BodyKind::Rigid(r) => r.center_of_mass,
        })
        .collect()
}
