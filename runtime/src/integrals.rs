//! TEMPORARY stub (replaced by the real substructure integrals on merge).
use crate::model::{Body, BodyKind};
use nalgebra::{Matrix3, Vector3};
#[derive(Debug, Clone)]
pub struct Integrals {
    pub mass: f64,
    pub s0: Vector3<f64>,
    pub j0: Matrix3<f64>,
    pub n_q: usize,
}
impl Integrals {
    pub fn of_body(body: &Body) -> Integrals {
        match &body.kind {
            BodyKind::Rigid(r) => {
                let c = r.center_of_mass;
                Integrals {
                    mass: r.mass,
                    s0: c * r.mass,
                    j0: r.inertia + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * r.mass,
                    n_q: 0,
                }
            }
            BodyKind::Beam(b) => {
                let m = b.mass();
                let l = b.length;
                let (a, c) = (b.xi[0], b.xi[1]);
                let s = m * l * (c * c - a * a) / 2.0;
                let j = m * l * l * (c.powi(3) - a.powi(3)) / 3.0;
                let rho = b.density * l;
                Integrals {
                    mass: m,
                    s0: Vector3::new(s, 0.0, 0.0),
                    j0: Matrix3::from_diagonal(&Vector3::new(
                        rho * (b.iy + b.iz),
                        rho * b.iy + j,
                        rho * b.iz + j,
                    )),
                    n_q: 0,
                }
            }
        }
    }
}
