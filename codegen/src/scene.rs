//! The scene description handed to `python/expand.py`: sizes, tree, hinge points, the numeric
//! substructure integrals (eqs. 5a, 14, 16), `Phi`/`Psi` at hinges, actuators and torquers, and
//! the locked velocities, all taken from the runtime's [`Nonlinear`] so that both paths start from
//! the same numbers.

use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use serde_json::{json, Value};

fn m(a: &DMatrix<f64>) -> Value {
    Value::from(
        (0..a.nrows())
            .map(|i| (0..a.ncols()).map(|j| a[(i, j)]).collect::<Vec<_>>())
            .collect::<Vec<_>>(),
    )
}

fn m3(a: &Matrix3<f64>) -> Value {
    Value::from(
        (0..3)
            .map(|i| (0..3).map(|j| a[(i, j)]).collect::<Vec<_>>())
            .collect::<Vec<_>>(),
    )
}

fn v3(a: &Vector3<f64>) -> Value {
    json!([a.x, a.y, a.z])
}

fn dv(a: &DVector<f64>) -> Value {
    Value::from(a.as_slice().to_vec())
}

/// The JSON description of a model's nonlinear scene.
pub fn describe(model: &Model) -> Value {
    let nl = Nonlinear::new(model);
    let lay = &nl.layout;
    let bodies: Vec<Value> = nl
        .subs
        .iter()
        .map(|s| {
            let ig = &s.ig;
            json!({
                "n_q": ig.n_q,
                "mass": ig.mass,
                "s0": v3(&ig.s0),
                "j0": m3(&ig.j0),
                "phi_bar": m(&ig.phi_bar),
                "phi_tilde": m(&ig.phi_tilde),
                "phi_hat": ig.phi_hat.iter().map(m).collect::<Vec<_>>(),
                "n": ig.n.iter().map(|r| r.iter().map(m).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "m_q": m(&ig.m_q),
                "k_q": m(&ig.k_q),
                "first_moments": ig.first_moments.iter()
                    .map(|r| r.iter().map(dv).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "h_tilde": ig.h_tilde.iter().map(m).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({
        "name": model.name,
        "n_bodies": lay.n_bodies,
        "n_q": lay.n_q,
        "parent": nl.parent,
        "hinge": nl.hinge.iter().map(v3).collect::<Vec<_>>(),
        "phi_hinge": nl.phi_hinge.iter().map(m).collect::<Vec<_>>(),
        "bodies": bodies,
        "torquers": nl.torquers.iter().map(|(t, _)| json!({
            "body": t.body, "axis": v3(&t.dir), "psi": m(&t.shape),
        })).collect::<Vec<_>>(),
        "actuators": nl.actuators.iter().map(|a| json!({
            "body": a.body, "point": v3(&a.point), "dir": v3(&a.dir), "phi": m(&a.shape),
        })).collect::<Vec<_>>(),
        "locked": nl.locked,
    })
}
