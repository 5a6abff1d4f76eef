//! The functions the generator traces from the runtime's formulation (see [`crate::trace`]):
//! the runtime's generic assembly, run on the symbolic scalar with the model's numbers as
//! inputs, and the packing of its outputs as the generated functions return them.
//!
//! Traced, each with the model's numbers as inputs: the zero-order equations (57)
//! ([`zero_order`], from `flexmb_runtime::zero_order::Equations0::system`) and the nonlinear
//! equations (18)-(19) with the velocity sensors (87) and the tied form's constraint (59)
//! ([`nonlinear`], from `flexmb_runtime::nonlinear::Nonlinear::system_at_loads`,
//! `velocity_sensors_of` and `flexmb_runtime::first_order::tied::tied_to_free`).
//! `python/expand.py` rebuilds each graph in CasADi: the zero order as the generated function,
//! the nonlinear one as what it builds the nonlinear solution, its Jacobian, the sensors and
//! the first-order systems (78) on.

use crate::scene;
use crate::trace::{Sym, Trace, Traced};
use flexmb_runtime::first_order::{coordinates, tied};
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

/// How a traced formulation takes the model's numbers: a number that is exactly zero is the
/// constant 0 (the terms it multiplies vanish), every other one the next input of
/// [`SLOT_PARAMS`]; `count` counts them.
fn number_inputs(count: &mut usize) -> impl FnMut(f64) -> Sym + '_ {
    move |v| {
        if v == 0.0 {
            Sym::c(0.0)
        } else {
            *count += 1;
            Sym::input(SLOT_PARAMS, *count - 1)
        }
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
    let eqs_sym: Equations0<Sym> = eqs.map_numbers(number_inputs(&mut k));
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

/// The nonlinear formulation traced (see [`nonlinear`]): `main` (the function of the state and
/// the inputs, the model's `params` among them) and `prepare` (`numbers -> params`), with the
/// model's numbers and its `params`.
pub struct TracedNonlinear {
    pub main: Traced,
    pub prepare: Traced,
    /// Sizes of the inputs of `main`, in the order of [`NONLINEAR_INPUTS`].
    pub sizes: Vec<usize>,
    /// The model's nonzero numbers, in `Nonlinear::map_numbers` order
    /// ([`numbers::nonlinear`]).
    pub numbers: Vec<f64>,
    /// `prepare` at `numbers`.
    pub params: Vec<f64>,
}

/// The inputs of the traced nonlinear formulation: the nonlinear state, the torquers'
/// torques, the actuators' force amplitudes, the model's `params`, a zero-order state, a tied
/// first-order state (of the paper's form), free-joint first-order positions and rates of the
/// nonlinear positions.
pub const NONLINEAR_INPUTS: [&str; 8] = ["x", "tau", "force", "params", "x0", "xt", "xi", "rate"];
/// Its outputs: the kinematic rows (19), the projected mass matrix (row-major) and right-hand
/// side of (18) at `(x, tau, force)`, the velocity sensors (87) at `x`, the free-joint
/// first-order state of the tied state `xt` at the zero-order state `x0` (59), and the change
/// of variables (38) at `x0`: the nonlinear positions' perturbation of `xi`, and the first-order
/// rates of `rate`.
pub const NONLINEAR_OUTPUTS: [&str; 7] =
    ["kin", "a", "b", "velocity", "free", "positions", "rates"];

impl TracedNonlinear {
    /// What `expand.py` reads (its `traced_function` rebuilds `main` and `prepare`).
    pub fn to_json(&self, name: &str) -> serde_json::Value {
        json!({
            "name": name,
            "graph": self.main.to_json(),
            "inputs": NONLINEAR_INPUTS,
            "sizes": self.sizes,
            "outputs": NONLINEAR_OUTPUTS,
            "params": self.params,
            "prepare": {
                "name": "eqs18_19_params",
                "graph": self.prepare.to_json(),
                "inputs": ["numbers"],
                "outputs": ["params"],
                "sizes": [self.numbers.len()],
            },
        })
    }

    /// `main` evaluated at the model numbers `numbers` through `prepare`, in `f64`, at
    /// `(x, tau, force)`, the zero-order state `x0`, the tied state `xt`, the first-order
    /// positions `xi` and the rates `rate`.
    pub fn eval(&self, numbers: &[f64], ins: [&[f64]; 7]) -> Vec<Vec<f64>> {
        let params = self.prepare.eval(&[numbers]).remove(0);
        let [x, tau, force, x0, xt, xi, rate] = ins;
        self.main.eval(&[x, tau, force, &params, x0, xt, xi, rate])
    }
}

/// Eqs. (18)-(19) of `model` traced: `Nonlinear::system_at_loads` on the symbolic scalar, with
/// `x` the whole nonlinear state, `tau` the torquers' torques, `force` the actuators' force
/// amplitudes; `kin` the kinematic rows (19), `a` the projected mass matrix
/// `sum T^T Mass T` on every velocity (row-major) and `b` the projected right-hand side, no
/// velocity held. With them, from the same numbers, the velocity sensors (87)
/// (`Nonlinear::velocity_sensors_of` at `x`) and the tied form's constraint (59)
/// (`flexmb_runtime::first_order::tied::tied_to_free`), and the change of variables (38)
/// (`flexmb_runtime::first_order::coordinates`). Every number of the model that is not
/// exactly zero is an input ([`numbers::nonlinear`]); the trace is split into `prepare` and
/// `main` at them.
pub fn nonlinear(model: &Model) -> TracedNonlinear {
    let nl = Nonlinear::new(model);
    let lay = &nl.layout;
    let (n_x, np) = (lay.dim(), lay.n_pos());
    let (n_t, n_a) = (nl.torquers.len(), nl.actuators.len());
    let n_x0 = 6 * (lay.n_bodies + 1);
    let n_xt = 2 * (6 + lay.n_q_total());
    let trace = Trace::begin();
    let mut k = 0;
    let nl_sym: Nonlinear<Sym> = nl.map_numbers(number_inputs(&mut k));
    let input =
        |slot: usize, n: usize| -> Vec<Sym> { (0..n).map(|i| Sym::input(slot, i)).collect() };
    let (x, tau, force) = (input(0, n_x), input(1, n_t), input(2, n_a));
    let (x0, xt) = (input(4, n_x0), input(5, n_xt));
    let (xi, rate) = (input(6, np), input(7, np));
    let mut kin = vec![Sym::c(0.0); np];
    // A traced scalar skips the attitude check, the only way `system_at_loads` fails.
    let (a, b) = nl_sym
        .system_at_loads(&x, &tau, &force, &mut kin)
        .expect("the traced system has no attitude check");
    let a_rows: Vec<Sym> = (0..np)
        .flat_map(|i| (0..np).map(move |j| (i, j)))
        .map(|ij| a[ij])
        .collect();
    let velocity = nl_sym.velocity_sensors_of(&x);
    let free = tied::tied_to_free(&nl_sym, &x0, &xt);
    let n = lay.n_bodies;
    // A traced scalar skips the attitude check, the only way `nonlinear_positions` fails.
    let positions = coordinates::nonlinear_positions(&x0, &xi, n)
        .expect("the traced change of variables has no attitude check");
    let rates = coordinates::first_order_rates(&x0, &rate, n);
    let numbers = numbers::nonlinear(model);
    debug_assert_eq!(numbers.len(), k);
    let split = trace
        .finish(&[
            kin,
            a_rows,
            b.as_slice().to_vec(),
            velocity,
            free,
            positions,
            rates,
        ])
        .hoist(SLOT_PARAMS as u32);
    let params = split.prepare.eval(&[&numbers]).remove(0);
    TracedNonlinear {
        sizes: vec![n_x, n_t, n_a, params.len(), n_x0, n_xt, np, np],
        main: split.main,
        prepare: split.prepare,
        numbers,
        params,
    }
}
