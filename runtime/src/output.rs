//! What a solution reports for a state, in the same physical terms whatever the solution: a
//! [`BodySnapshot`] of every body ([`Snapshots`]) and the bodies' far ends ([`tip_points`]). The
//! solutions of every order produce these; output, plots and comparisons read them.
//!
//! The `states.csv` layout is defined here once: a body's columns in order
//! ([`BodySnapshot::columns`]), their names ([`states_header`]) and the snapshots read back from
//! a row ([`snapshots_of_row`]).

use crate::kinematics::direction_cosines;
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

/// The `states.csv` header: `t`, then per body `R.x..z`, `theta.1..3`, `V.x..z`, `omega.x..z`,
/// `q.1..n`, `p.1..n` (bodies with elastic coordinates in the solution) and `tip.x..z`.
pub fn states_header(model: &Model, n_q: &[usize]) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    for (b, &n) in model.bodies.iter().zip(n_q) {
        for q in [
            "R.x", "R.y", "R.z", "theta.1", "theta.2", "theta.3", "V.x", "V.y", "V.z", "omega.x",
            "omega.y", "omega.z",
        ] {
            h.push(format!("{}.{q}", b.name));
        }
        for c in ["q", "p"] {
            for k in 1..=n {
                h.push(format!("{}.{c}.{k}", b.name));
            }
        }
        for q in ["tip.x", "tip.y", "tip.z"] {
            h.push(format!("{}.{q}", b.name));
        }
    }
    h
}

/// Every body's snapshot from one output row (the `states.csv` columns after `t`, `n_q[s]`
/// elastic coordinates for body `s`).
pub fn snapshots_of_row(row: &[f64], n_q: &[usize]) -> Vec<BodySnapshot> {
    let mut col = 0;
    n_q.iter()
        .map(|&n| {
            let b = &row[col..col + 15 + 2 * n];
            col += 15 + 2 * n;
            let v3 = |i: usize| Vector3::new(b[i], b[i + 1], b[i + 2]);
            let theta = v3(3);
            BodySnapshot {
                r: v3(0),
                theta,
                v: v3(6),
                omega: v3(9),
                q: b[12..12 + n].to_vec(),
                p: b[12 + n..12 + 2 * n].to_vec(),
                c: direction_cosines(&theta),
                tip: v3(12 + 2 * n),
            }
        })
        .collect()
}

/// Maps a state of a solution to the bodies' snapshots.
pub trait Snapshots {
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
            BodyKind::Modal(m) => m.nodes[m.tip].position,
        })
        .collect()
}
