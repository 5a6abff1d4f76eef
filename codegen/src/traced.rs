//! The functions the generator traces from the runtime's formulation (see [`crate::trace`]):
//! the runtime's generic assembly, run on the symbolic scalar with the model's numbers as
//! inputs, and the packing of its outputs as the generated functions return them.
//!
//! Today the zero-order equations (57) are traced ([`zero_order`]), from
//! `flexmb_runtime::zero_order::Equations0::system`; `python/expand.py` rebuilds the graph in
//! CasADi and hands back its instruction list as it does for the functions it expands itself.

use crate::scene;
use crate::trace::{Sym, Trace, Traced};
use flexmb_runtime::generated::numbers;
use flexmb_runtime::model::Model;
use flexmb_runtime::scalar::Scalar;
use flexmb_runtime::zero_order::{Equations0, Layout0, Work0};
use serde_json::json;

/// Input slots of a traced system function, in the order of the generated function's
/// arguments: the state, the time-given inputs `tau`, the actuator forces, the model's numbers.
pub const SLOT_X: usize = 0;
pub const SLOT_TAU: usize = 1;
pub const SLOT_PARAMS: usize = 3;

/// A traced system function: `(x, tau, force, params) -> (kin, mass, rhs)`, `mass` the packed
/// lower triangle (by rows) of the projected mass matrix on the free velocities, `rhs` the
/// projected right-hand side on them.
pub struct TracedSystem {
    pub traced: Traced,
    /// Velocities (within the velocity block) that are not held: the unknowns of the system.
    pub free: Vec<usize>,
    /// Sizes of the inputs `x`, `tau`, `force`, `params`.
    pub sizes: [usize; 4],
    /// The model's numbers the trace took as `params` (its nonzero numbers, in
    /// `Equations0::map_numbers` order).
    pub params: Vec<f64>,
}

impl TracedSystem {
    /// What `expand.py` reads: the graph, the inputs' sizes, the free velocities.
    pub fn to_json(&self, name: &str) -> serde_json::Value {
        json!({
            "name": name,
            "graph": self.traced.to_json(),
            "inputs": ["x", "tau", "force", "params"],
            "sizes": self.sizes,
            "free": self.free,
            "params": self.params,
        })
    }
}

/// `kin`, the packed lower triangle of `a` on `free`, and `b` on `free`.
fn packed(
    kin: Vec<Sym>,
    a: &nalgebra::DMatrix<Sym>,
    b: &nalgebra::DVector<Sym>,
    free: &[usize],
) -> Vec<Vec<Sym>> {
    let tri = (0..free.len())
        .flat_map(|i| (0..=i).map(move |j| (i, j)))
        .map(|(i, j)| a[(free[i], free[j])])
        .collect();
    let rhs = free.iter().map(|&i| b[i]).collect();
    vec![kin, tri, rhs]
}

/// Eq. (57) of `model` traced: `Equations0::system` on the symbolic scalar, the state entries
/// the scene holds at zero ([`scene::zeroed_zero`]) the constant 0, every other number of the
/// model an input `params[k]` where it is not exactly zero
/// ([`flexmb_runtime::generated::numbers::zero_order`]).
pub fn zero_order(model: &Model) -> TracedSystem {
    let eqs = Equations0::new(model);
    let lay = Layout0 {
        n_bodies: model.bodies.len(),
    };
    let trace = Trace::begin();
    let mut k = 0;
    let eqs_sym: Equations0<Sym> = eqs.map_numbers(|v| {
        if v == 0.0 {
            Sym::c(0.0)
        } else {
            k += 1;
            Sym::input(SLOT_PARAMS, k - 1)
        }
    });
    let zeroed = scene::zeroed_zero(model);
    let x: Vec<Sym> = (0..lay.dim())
        .map(|i| {
            if zeroed.contains(&i) {
                Sym::c(0.0)
            } else {
                Sym::input(SLOT_X, i)
            }
        })
        .collect();
    let tau: Vec<Sym> = (0..eqs.n_tau()).map(|i| Sym::input(SLOT_TAU, i)).collect();
    let mut kin = vec![Sym::c(0.0); lay.n_pos()];
    let mut work = Work0::new(lay.n_bodies);
    // A traced scalar skips the attitude check, the only way `system` fails.
    let _ = eqs_sym.system(&x, &tau, &mut kin, &mut work);
    let locked = scene::zero_order_locked(model);
    let free: Vec<usize> = (0..lay.n_pos()).filter(|i| !locked.contains(i)).collect();
    let outputs = packed(kin, &work.a_dyn, &work.b_dyn, &free);
    let params = numbers::zero_order(model);
    debug_assert_eq!(params.len(), k);
    TracedSystem {
        traced: trace.finish(&outputs),
        free,
        sizes: [lay.dim(), eqs.n_tau(), 0, k],
        params,
    }
}
