//! The functions the generator traces from the runtime's formulation (see [`crate::trace`]):
//! the runtime's generic assembly, run on the symbolic scalar with the model's numbers as
//! inputs, and the packing of its outputs as the generated functions return them.
//!
//! Traced: the zero-order equations (57) ([`zero_order`], from
//! `flexmb_runtime::zero_order::Equations0::system`, the model's numbers inputs) and the
//! nonlinear equations (18)-(19) ([`nonlinear`], from
//! `flexmb_runtime::nonlinear::Nonlinear::system_at_loads`, the numbers constants).
//! `python/expand.py` rebuilds each graph in CasADi: the zero order as the generated function,
//! the nonlinear one as what it builds the nonlinear solution, its Jacobian and the
//! first-order systems (78) on.

use crate::scene;
use crate::trace::{Sym, Trace, Traced};
use flexmb_runtime::generated::numbers;
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::scalar::Scalar;
use flexmb_runtime::zero_order::{Equations0, Layout0, Work0};
use serde_json::json;

/// Input slots of a traced system function, in the order of the generated function's
/// arguments: the state, the time-given inputs `tau`, the actuator forces, the model's numbers.
pub const SLOT_X: usize = 0;
pub const SLOT_TAU: usize = 1;
pub const SLOT_PARAMS: usize = 3;

/// A traced system function: `main`, `(x, tau, force, params) -> (kin, mass, rhs)`, `mass` the
/// packed lower triangle (by rows) of the projected mass matrix on the free velocities, `rhs`
/// the projected right-hand side on them; and `prepare`, `numbers -> params`, the values of the
/// model's numbers alone that `main` reads ([`Traced::hoist`]), computed once per model.
pub struct TracedSystem {
    pub main: Traced,
    pub prepare: Traced,
    /// Velocities (within the velocity block) that are not held: the unknowns of the system.
    pub free: Vec<usize>,
    /// Sizes of the inputs `x`, `tau`, `force`, `params` of `main`.
    pub sizes: [usize; 4],
    /// The model's numbers the trace took as inputs of `prepare` (its nonzero numbers, in
    /// `Equations0::map_numbers` order, [`numbers::zero_order`]).
    pub numbers: Vec<f64>,
    /// `prepare` at `numbers`: the `params` of `main` for this model.
    pub params: Vec<f64>,
}

impl TracedSystem {
    /// What `expand.py` reads: the graphs of `main` (named `name`) and of `prepare` (named
    /// `<name>_params`), their inputs' sizes, the free velocities, the model's `params`.
    pub fn to_json(&self, name: &str) -> serde_json::Value {
        json!({
            "name": name,
            "graph": self.main.to_json(),
            "inputs": ["x", "tau", "force", "params"],
            "outputs": ["kin", "mass", "rhs"],
            "sizes": self.sizes,
            "free": self.free,
            "params": self.params,
            "prepare": {
                "name": format!("{name}_params"),
                "graph": self.prepare.to_json(),
                "inputs": ["numbers"],
                "outputs": ["params"],
                "sizes": [self.numbers.len()],
            },
        })
    }

    /// `main` evaluated at the model numbers `numbers` through `prepare`, in `f64`.
    pub fn eval(&self, x: &[f64], tau: &[f64], numbers: &[f64]) -> Vec<Vec<f64>> {
        let params = self.prepare.eval(&[numbers]).remove(0);
        self.main.eval(&[x, tau, &[], &params])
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
/// model an input where it is not exactly zero
/// ([`flexmb_runtime::generated::numbers::zero_order`]); split into `prepare` and `main` at
/// those inputs.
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
    let numbers = numbers::zero_order(model);
    debug_assert_eq!(numbers.len(), k);
    let split = trace.finish(&outputs).hoist(SLOT_PARAMS as u32);
    let params = split.prepare.eval(&[&numbers]).remove(0);
    TracedSystem {
        sizes: [lay.dim(), eqs.n_tau(), 0, params.len()],
        main: split.main,
        prepare: split.prepare,
        free,
        numbers,
        params,
    }
}

/// A traced function with named inputs and outputs, as `expand.py` rebuilds it.
pub struct TracedFn {
    pub traced: Traced,
    pub inputs: Vec<&'static str>,
    pub sizes: Vec<usize>,
    pub outputs: Vec<&'static str>,
}

impl TracedFn {
    /// What `expand.py` reads (its `traced_function` rebuilds it).
    pub fn to_json(&self, name: &str) -> serde_json::Value {
        json!({
            "name": name,
            "graph": self.traced.to_json(),
            "inputs": self.inputs,
            "sizes": self.sizes,
            "outputs": self.outputs,
        })
    }
}

/// Eqs. (18)-(19) of `model` traced: `Nonlinear::system_at_loads` on the symbolic scalar,
/// `(x, tau, force) -> (kin, a, b)` with `x` the whole nonlinear state, `tau` the torquers'
/// torques, `force` the actuators' force amplitudes, `kin` the kinematic rows (19), `a` the
/// projected mass matrix `sum T^T Mass T` on every velocity (row-major) and `b` the projected
/// right-hand side, no velocity held. The model's numbers are constants of the graph.
pub fn nonlinear(model: &Model) -> TracedFn {
    let nl = Nonlinear::new(model);
    let lay = &nl.layout;
    let (n_x, np) = (lay.dim(), lay.n_pos());
    let (n_t, n_a) = (nl.torquers.len(), nl.actuators.len());
    let trace = Trace::begin();
    let input =
        |slot: usize, n: usize| -> Vec<Sym> { (0..n).map(|i| Sym::input(slot, i)).collect() };
    let (x, tau, force) = (input(0, n_x), input(1, n_t), input(2, n_a));
    let mut kin = vec![Sym::c(0.0); np];
    // A traced scalar skips the attitude check, the only way `system_at_loads` fails.
    let (a, b) = nl
        .system_at_loads(&x, &tau, &force, &mut kin)
        .expect("the traced system has no attitude check");
    let a_rows: Vec<Sym> = (0..np)
        .flat_map(|i| (0..np).map(move |j| (i, j)))
        .map(|ij| a[ij])
        .collect();
    TracedFn {
        traced: trace.finish(&[kin, a_rows, b.as_slice().to_vec()]),
        inputs: vec!["x", "tau", "force"],
        sizes: vec![n_x, n_t, n_a],
        outputs: vec!["kin", "a", "b"],
    }
}
