//! The scene description handed to `python/expand.py`: sizes, tree, hinge points, the numeric
//! substructure integrals (eqs. 5a, 14, 16), `Phi`/`Psi` at hinges (for the joints and for
//! the paper's constraint (59)), whether the scene is planar, actuators and torquers, and
//! the locked velocities, all taken from the runtime's [`Nonlinear`] so that both paths start from
//! the same numbers.

use flexmb_runtime::first_order::{FirstOrder, FirstOrderForm};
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

/// Velocities the generated zero-order solution holds (indices within the velocity block): for
/// a planar scene `V_1z`, `omega_x`, `omega_y` of every body, as the nonlinear solution does
/// ([`Nonlinear::locked`]); with a fixed root or a prescribed root rotation also the root's
/// `V_1` and `omega_1`, as `ZeroOrder` does (at zero, or with the prescribed acceleration on
/// `omega_1z`, see [`ZERO_ORDER_PRESCRIBED`]).
pub fn zero_order_locked(model: &Model) -> Vec<usize> {
    let mut v = Vec::new();
    if model.root_held() {
        v.extend(0..6);
    }
    if model.is_planar() {
        v.push(2);
        for s in 0..model.bodies.len() {
            v.extend([3 + 3 * s, 4 + 3 * s]);
        }
    }
    v.sort_unstable();
    v.dedup();
    v
}

/// The velocity (index within the velocity block) a prescribed root rotation drives, in the
/// nonlinear and in the zero-order layout alike: the root's `omega_1z`.
pub use flexmb_runtime::generated::PRESCRIBED_VELOCITY as ZERO_ORDER_PRESCRIBED;

/// State entries a solution's generated code replaces by the constant 0: its locked velocities
/// and, for a planar scene, the out-of-plane positions `R_1z`, `theta_1`, `theta_2` of every
/// body (zero at the start by [`Model::is_planar`], and held there since their rates are).
fn zeroed(model: &Model, n_pos: usize, locked: &[usize]) -> Vec<usize> {
    let mut z: Vec<usize> = locked.iter().map(|&i| n_pos + i).collect();
    if model.is_planar() {
        z.push(2);
        for s in 0..model.bodies.len() {
            z.extend([3 + 3 * s, 4 + 3 * s]);
        }
    }
    z.sort_unstable();
    z
}

/// State entries of the zero-order solution its generated code replaces by the constant 0.
pub fn zeroed_zero(model: &Model) -> Vec<usize> {
    let pr = model.prescribed.as_ref().map(|_| ZERO_ORDER_PRESCRIBED);
    let locked = zero_order_locked(model);
    let moving: Vec<usize> = locked.into_iter().filter(|&i| Some(i) != pr).collect();
    zeroed(model, 3 + 3 * model.bodies.len(), &moving)
}

/// The JSON description of a model's scene (both solutions).
pub fn describe(model: &Model) -> Value {
    let nl = Nonlinear::new(model);
    let fo = FirstOrder::new(model, FirstOrderForm::Paper);
    let psi_hinge = fo.psi_hinge();
    let lay = &nl.layout;
    let locked_zero = zero_order_locked(model);
    // A prescribed rate is held (its acceleration given), not zero: the code reads it.
    let pr_nl = nl.prescribed.as_ref().map(|(i, _)| *i);
    let moving = |locked: &[usize], pr: Option<usize>| -> Vec<usize> {
        locked.iter().copied().filter(|&i| Some(i) != pr).collect()
    };
    let zeroed_nonlinear = zeroed(model, lay.n_pos(), &moving(&nl.locked, pr_nl));
    let zeroed_zero = zeroed_zero(model);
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
                "k_g": m(&ig.k_g),
                "c_q": m(&ig.c_q),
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
        "psi_hinge": psi_hinge.iter().map(m).collect::<Vec<_>>(),
        "planar": model.is_planar(),
        "bodies": bodies,
        "torquers": nl.torquers.iter().map(|(t, _)| json!({
            "body": t.body, "axis": v3(&t.dir), "psi": m(&t.shape),
        })).collect::<Vec<_>>(),
        "actuators": nl.actuators.iter().map(|a| json!({
            "body": a.body, "point": v3(&a.point), "dir": v3(&a.dir), "phi": m(&a.shape),
        })).collect::<Vec<_>>(),
        "locked": nl.locked,
        "locked_zero": locked_zero,
        // A prescribed root rotation: the held velocity whose acceleration is the last `tau`
        // input (after the torquers), in the nonlinear and in the zero-order velocity block.
        "prescribed": nl.prescribed.as_ref().map(|(i, _)| json!({
            "nonlinear": i, "zero": ZERO_ORDER_PRESCRIBED,
        })),
        // `[simulation] geometric_stiffening`: `-K_g(omega) q` in the elastic equations.
        "stiffening": nl.stiffening,
        "zeroed": { "nonlinear": zeroed_nonlinear, "zero": zeroed_zero },
    })
}
