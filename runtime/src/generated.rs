//! What the generated (build-time specialized) scenes need from the runtime: the fixed-size
//! Cholesky that solves their projected mass matrices, the [`Scene`] that turns a generated
//! function into a [`Dynamics`] (written once here, over const-generic sizes), the
//! [`SceneFactory`] registry entry, and the content hash that ties a module to its model file.
//!
//! Each generated function of a scene (see `flexmb-codegen`) evaluates, for one solution, the
//! kinematic rows, the packed lower triangle of the projected mass matrix on the free
//! velocities and the projected right-hand side: `eqs18_19_nonlinear` for the nonlinear
//! solution (eqs. 18-28), `eq57_zero_order` for the zero-order one (eq. 57, no actuators); the
//! perturbed solution adds a first-order function on top of the zero-order one ([`perturbed`]),
//! and the nonlinear one has a generated Jacobian (`eqs18_19_jacobian`). Torque profiles and the
//! control law stay here, in Rust, so that a model's time inputs can change without regenerating:
//! the generated functions take the actuator FORCES as inputs, a small generated function
//! (`eq87_velocity_sensors`) measures the collocated velocities, and [`Actuation`] runs the
//! model's [`ActuatorLaw`] (direct velocity feedback, LQR, with the force limit) between the two,
//! the same law object the generic path runs.

use crate::dynamics::{Dynamics, DynamicsError, JacobianKind};
use crate::kinematics::{GimbalLock, GIMBAL_LOCK_COS};
use crate::law::{ActuatorLaw, Feedback, Measured};
use crate::model::{ControlLaw, FirstOrderForm, Model, Profile, SpinProfile};
use crate::nonlinear::Nonlinear;
use crate::solution::{actuator_law, Options, Solution, SolutionKind};
use std::sync::Arc;

pub mod numbers;

use numbers::Family;
pub mod perturbed;

/// The velocity (index within the velocity block, the same in the nonlinear and the
/// zero-order layout) that a prescribed root rotation (`[[prescribed]]`) drives: the root's
/// `omega_1z`. The generated functions read its rate from the state and take its acceleration
/// as the last `tau` input; the scene sets its rate of change to that acceleration.
pub const PRESCRIBED_VELOCITY: usize = 5;

/// 64-bit FNV-1a of a text: ties a generated module to the model text it came from, and keys the
/// generator's cache. Not cryptographic; stable across platforms and Rust versions.
pub fn source_hash(text: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The packed Cholesky solve (the loop form), from the `no_std` core: see
/// [`flexmb_core::linalg::cholesky_solve_packed_inplace`].
pub use flexmb_core::linalg::cholesky_solve_packed_inplace;

/// The generated function of a scene's solution: `(x, tau, force, params) -> (kin, mass,
/// rhs)`, `force` the actuator force amplitudes (N), `params` the model's numbers the function
/// takes as inputs ([`numbers`]; empty for a function whose numbers are constants in it).
pub type SystemFn<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> = fn(&[f64; NX], &[f64; NU], &[f64; NA], &[f64], &mut [f64; NP], &mut [f64; NT], &mut [f64; NF]);

/// A generated function that computes, once per model, what a family of generated functions
/// reads of the model's numbers alone (`eq57_zero_order_params` for the zero order,
/// `eqs18_19_params` for everything built on the nonlinear formulation): `(numbers, params)`.
pub type PrepareFn = fn(&[f64], &mut [f64]);

/// The generated Jacobian of a scene's nonlinear solution:
/// `(x, a, tau, force, params) -> (dkin, dres, dres_force)`, `dkin` = d(kinematic rows)/dx row-major
/// (`NP x NX`), `dres` = dR/dx of the residual `R = M a - F` (18) on the free velocities at the
/// actuator forces `force` (N), column-major (`NF x NX`), `dres_force` = dR/d(force) row-major
/// (`NF x NA`): the law's `du/dx` is chained in the runtime ([`Actuation::force_jacobian`]);
/// `params` as the nonlinear [`SystemFn`]'s.
pub type JacobianFn<const NX: usize, const NP: usize, const NU: usize, const NA: usize> =
    fn(&[f64; NX], &[f64; NP], &[f64; NU], &[f64; NA], &[f64], &mut [f64], &mut [f64], &mut [f64]);

/// The generated collocated velocity sensors of eq. (87): `(p, params, velocity)`, `p` the
/// elastic rates of all bodies (the tail of every state layout), `params` the nonlinear
/// family's (`eqs18_19_params`), `velocity` one entry per actuator.
pub type SensorFn = fn(&[f64], &[f64], &mut [f64]);

/// [`SceneFactory::sensors`]: the generated sensors at `x` (allocating; for tests).
pub fn sensor_values(
    sensors: Option<SensorFn>,
    params: &[f64],
    n_act: usize,
    n_q: usize,
    x: &[f64],
) -> Vec<f64> {
    let mut v = vec![0.0; n_act];
    if let Some(s) = sensors {
        s(&x[x.len() - n_q..], params, &mut v);
    }
    v
}

/// The actuators of a generated scene: the control law, called through [`ActuatorLaw`] on what
/// the generated sensors measure, into fixed-size buffers (no allocation per call; the law's
/// gain tables are built with the scene). A law with a state of its own (an observer's
/// estimate, [`ActuatorLaw::state_dim`]) has it after the scene's state, `[plant; z]`, the
/// layout of the generic solutions.
#[derive(Clone)]
pub struct Actuation<const NA: usize> {
    law: Arc<dyn ActuatorLaw>,
    active: bool,
    /// Dimension of the law's state `z` (0 for a static law).
    n_z: usize,
    sensors: Option<SensorFn>,
    /// The sensors' `params` (the nonlinear family's, for the model run).
    params: Vec<f64>,
    /// Elastic coordinates of the scene: `p` is the last `n_q` entries of the state.
    n_q: usize,
    velocity: [f64; NA],
    force: [f64; NA],
}

impl<const NA: usize> Actuation<NA> {
    /// The law of solution `kind` of `model` (options applied), with the scene's sensors and
    /// their `params` for this model.
    pub fn new(
        model: &Model,
        kind: SolutionKind,
        form: FirstOrderForm,
        (sensors, params): (Option<SensorFn>, Vec<f64>),
        n_q: usize,
    ) -> Self {
        let fb = Feedback::from_model(model);
        let law = match actuator_law(model, kind, form) {
            Ok((law, _)) => law,
            // As `Solution::new` does on the generic path, so that both paths run the same.
            Err(e) => {
                eprintln!("warning: {e}; the actuators are off");
                let mut off = fb.clone();
                off.enabled = false;
                Arc::new(off)
            }
        };
        let active = NA > 0 && law.active();
        Actuation {
            n_z: law.state_dim(),
            law,
            active,
            sensors,
            params,
            n_q,
            velocity: [0.0; NA],
            force: [0.0; NA],
        }
    }

    /// The actuator forces (N) of the law at `t` for `state` (the state the law reads: the
    /// nonlinear state, or the first-order state `x1` of the perturbed solution): sensors, then
    /// `law.forces` into the fixed buffer. Zero when no actuator acts.
    pub fn forces(&mut self, t: f64, state: &[f64]) -> &[f64; NA] {
        self.forces_with_state(t, state, &[])
    }

    /// Dimension of the law's own state (0 for a static law): the scene's state is
    /// `[plant; z]` with `z` of this size.
    pub fn state_dim(&self) -> usize {
        self.n_z
    }

    /// The generated sensors on `state` into the velocity buffer.
    fn measure(&mut self, state: &[f64]) {
        if let Some(sensors) = self.sensors {
            sensors(
                &state[state.len() - self.n_q..],
                &self.params,
                &mut self.velocity,
            );
        }
    }

    /// [`Self::forces`] of a law with a state `z` (`law.forces_with_state`; `z` empty: the
    /// static `law.forces`), as the generic solutions call it.
    pub fn forces_with_state(&mut self, t: f64, state: &[f64], z: &[f64]) -> &[f64; NA] {
        if self.active {
            self.measure(state);
            let m = Measured {
                t,
                velocity: &self.velocity,
                state,
            };
            if z.is_empty() {
                self.law.forces(&m, &mut self.force);
            } else {
                self.law.forces_with_state(&m, z, &mut self.force);
            }
        }
        &self.force
    }

    /// The rate of the law's state, `dz = law.state_rhs(...)`, at `t` for the plant `state` (as
    /// in [`Self::forces`]) and `z`, with the forces of the last [`Self::forces_with_state`]
    /// call (the caller makes it at the same `(t, state, z)` first; zero when no actuator acts,
    /// as on the generic path). The sensors that call measured (it does when the law is active)
    /// are reused, not evaluated again. Without allocation when the law's `state_rhs` has none.
    pub fn state_rhs(&mut self, t: f64, state: &[f64], z: &[f64], dz: &mut [f64]) {
        if self.n_z == 0 {
            return;
        }
        if !self.active {
            self.measure(state);
        }
        let m = Measured {
            t,
            velocity: &self.velocity,
            state,
        };
        self.law.state_rhs(&m, z, &self.force, dz);
    }

    /// The derivative of the forces with respect to the state the law reads,
    /// `du[i * n + k] = du_i / dstate_k` (`n = state.len()`): the law's sensitivities through
    /// the (linear) generated sensors; zero when no actuator acts; `false` when the law gives
    /// none (the caller then leaves the Jacobian to finite differences). Allocates (a Jacobian
    /// is rare).
    pub fn force_jacobian(&mut self, t: f64, state: &[f64], du: &mut [f64]) -> bool {
        du.fill(0.0);
        if !self.active {
            return true;
        }
        let n = state.len();
        let mut du_dy = vec![0.0; NA * NA];
        let mut du_dstate = vec![0.0; NA * n];
        if let Some(sensors) = self.sensors {
            sensors(&state[n - self.n_q..], &self.params, &mut self.velocity);
        }
        let m = Measured {
            t,
            velocity: &self.velocity,
            state,
        };
        if !self.law.sensitivities(&m, &mut du_dy, &mut du_dstate) {
            return false;
        }
        du.copy_from_slice(&du_dstate);
        // dy/dp column by column (the sensors are linear in the elastic rates `p`, the tail).
        if let Some(sensors) = self.sensors {
            let mut unit = vec![0.0; self.n_q];
            let mut y = [0.0; NA];
            for c in 0..self.n_q {
                unit[c] = 1.0;
                sensors(&unit, &self.params, &mut y);
                unit[c] = 0.0;
                for i in 0..NA {
                    let s: f64 = (0..NA).map(|j| du_dy[i * NA + j] * y[j]).sum();
                    du[i * n + n - self.n_q + c] += s;
                }
            }
        }
        true
    }

    /// Where the law's forces are not smooth (an LQR's table nodes, [`ActuatorLaw::breakpoints`]):
    /// breakpoints of the scene.
    pub fn breakpoints(&self) -> Vec<f64> {
        self.law.breakpoints()
    }
}

/// The `params` of a family of generated functions (the zero order's, or the nonlinear
/// formulation's) for the model run, `model`: its numbers ([`Family::numbers`]) through the
/// generated `prepare` (`(prepare, how many numbers it reads, how many params it writes)`);
/// empty without one. `Err`: the code generated from `source` (whose text is `model_text`) does
/// not serve `model`, with the structural difference that keeps it off: another structure
/// would run on the wrong terms.
pub fn model_params(
    family: Family,
    (source, model_text): (&str, &str),
    (prepare, n_numbers, n_params): (Option<PrepareFn>, usize, usize),
    model: &Model,
) -> Result<Vec<f64>, String> {
    let mut params = vec![0.0; n_params];
    let Some(prepare) = prepare else {
        return Ok(params);
    };
    let built = Model::from_str(model_text, source)
        .map_err(|e| format!("the model the code was generated from: {e}"))?;
    if let Some(why) = family.difference(&built, model) {
        return Err(format!(
            "the generated {} code of {source} does not serve model `{}`: {why}",
            family.what(),
            model.name
        ));
    }
    let numbers = family.numbers(model);
    if numbers.len() != n_numbers {
        return Err(format!(
            "model `{}` has {} nonzero numbers in its {} equations where the code generated \
             from {source} takes {n_numbers}; rebuild",
            model.name,
            numbers.len(),
            family.what(),
        ));
    }
    prepare(&numbers, &mut params);
    Ok(params)
}

/// The generated solve of a scene's projected system: `mass` (the packed triangle the system
/// function wrote; consumed) and `rhs` -> the free accelerations in `rhs`. `Err(i)`: the pivot
/// of row `i` is not positive (the matrix is not positive definite).
pub type SolveFn<const NF: usize, const NT: usize> =
    fn(&mut [f64; NT], &mut [f64; NF]) -> Result<(), usize>;

/// A generated scene's whole state rate `(x, tau, force, dx)`: its system function and its solve
/// fused into one function (`eq57_zero_order_rate`, `eqs18_19_nonlinear_rate`), `dx` as
/// [`assemble_state_rate`] writes it; `Err(i)` as [`SolveFn`].
pub type RateFn<const NX: usize, const NU: usize, const NA: usize> =
    fn(&[f64; NX], &[f64; NU], &[f64; NA], &[f64], &mut [f64; NX]) -> Result<(), usize>;

/// A fused rate's AVX2 twin (`<function>_rate_avx2`: the same function compiled with
/// `#[target_feature(enable = "avx2")]`, the same results bit for bit); `unsafe` because it may
/// be called only on a CPU with AVX2 ([`cpu_has_avx2`]).
pub type RateAvx2Fn<const NX: usize, const NU: usize, const NA: usize> =
    unsafe fn(&[f64; NX], &[f64; NU], &[f64; NA], &[f64], &mut [f64; NX]) -> Result<(), usize>;

/// The AVX2 twin a scene calls (`None` where the CPU has no AVX2, [`cpu_has_avx2`]): the own
/// twin `own` where the run's numbers `params` are those of the model the code was generated
/// from (`generated`, bit for bit), the twin `twin` otherwise.
pub fn own_twin<F>(twins: (Option<F>, Option<F>), generated: &[f64], params: &[f64]) -> Option<F> {
    own(twins, generated, params).filter(|_| cpu_has_avx2())
}

/// Of a generated function `function` and its own twin `own_twin` (the function at the numbers
/// `generated` of the model the code was generated from, folded into its code), the one a run
/// with the numbers `params` calls: the twin where they are `generated` bit for bit (the same
/// results, sooner), else the function.
pub fn own<F>(
    (function, own_twin): (Option<F>, Option<F>),
    generated: &[f64],
    params: &[f64],
) -> Option<F> {
    let same = generated.len() == params.len()
        && (generated.iter().zip(params)).all(|(a, b)| a.to_bits() == b.to_bits());
    if same {
        own_twin.or(function)
    } else {
        function
    }
}

/// Whether the generated scenes call their fused rates' AVX2 twins: on x86_64 when the CPU
/// reports AVX2 and the environment variable `FLEXMB_NO_AVX2` is not set (set it to time or
/// run the baseline SSE2 code).
pub fn cpu_has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::env::var_os("FLEXMB_NO_AVX2").is_none() && std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The constants a generated module gives about one of its solutions.
/// `NX` state, `NP` positions, `NF` free velocities, `NT` packed triangle, `NU` torquers,
/// `NA` actuators (0 for the zero-order solution).
pub struct SceneSpec<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> {
    pub name: &'static str,
    /// `models/<file>.toml`.
    pub source: &'static str,
    pub model_text: &'static str,
    /// [`source_hash`] of `model_text`.
    pub source_hash: u64,
    /// Which solution `system` computes.
    pub solution: SolutionKind,
    /// Name of the generated function (after the paper's equations).
    pub function: &'static str,
    /// Velocity indices (within the velocity block) of the projected system's unknowns; the
    /// others are locked (`v_dot = 0`), as in `Nonlinear::locked`.
    pub free: [usize; NF],
    /// State indices of every body's `theta_2` (gimbal-lock check of eq. 81).
    pub theta_2: &'static [usize],
    /// The held velocity driven by a prescribed root rotation ([`PRESCRIBED_VELOCITY`]), whose
    /// acceleration is the last `tau` input; `None` without `[[prescribed]]`.
    pub prescribed: Option<usize>,
    /// The state entries the generated function reads; the others (locked velocities, a planar
    /// scene's out-of-plane positions) are held at zero and do not enter it.
    pub reads: &'static [usize],
    pub system: SystemFn<NX, NP, NF, NT, NU, NA>,
    /// The values `system` takes as `params`, for the model the code was generated from; empty
    /// when its numbers are constants in it. A run computes its own with `prepare`.
    pub params: &'static [f64],
    /// `(numbers, params)`: `params` from the model's numbers ([`numbers`]), where `system`
    /// takes them.
    pub prepare: Option<PrepareFn>,
    /// How many numbers `prepare` reads.
    pub numbers: usize,
    /// The collocated velocity sensors the actuators' law reads (`None` without actuators and
    /// for the zero-order solution).
    pub sensors: Option<SensorFn>,
    /// `sensors` at the numbers `params` of the model the code was generated from, folded into
    /// its code (`eq87_velocity_sensors_own`), which the law calls instead where the run's
    /// numbers are those bit for bit ([`own`]).
    pub sensors_own: Option<SensorFn>,
    /// Elastic coordinates of the scene (`p`, the input of `sensors`, is the state's tail).
    pub n_q: usize,
    /// The Jacobian of the state equation (the nonlinear solution; `None` for the others).
    pub jacobian: Option<JacobianFn<NX, NP, NU, NA>>,
    /// Solves the projected system `system` wrote: a straight-line LDL^T for the scene's
    /// sparsity pattern, or the packed Cholesky loop for a large system (`flexmb-codegen`).
    pub solve: SolveFn<NF, NT>,
    /// `system`, `solve` and the state rate's assembly in one generated function, which
    /// [`Scene::rhs_inplace`] calls instead of the three (the zero order, and a nonlinear system
    /// small enough to inline, see `flexmb-codegen`'s `FUSE_LIMIT`); `None` for a larger one.
    pub rate: Option<RateFn<NX, NU, NA>>,
    /// `rate` compiled for AVX2, which [`Scene`] calls instead where [`cpu_has_avx2`] (`None`
    /// without `rate` and off x86_64).
    pub rate_avx2: Option<RateAvx2Fn<NX, NU, NA>>,
    /// `rate_avx2` at the numbers `params` of the model the code was generated from, folded
    /// into its code (`<function>_rate_own`, its `params` unread), which [`Scene`] calls instead
    /// where the run's numbers are those bit for bit ([`own_twin`]); the same results bit for
    /// bit. `None` without `rate_avx2`.
    pub rate_own: Option<RateAvx2Fn<NX, NU, NA>>,
    /// Arithmetic operations of the generated code.
    pub operations: usize,
}

/// The nonlinear solution's spec (the name the first generated modules used).
pub type NonlinearSpec<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> = SceneSpec<NX, NP, NF, NT, NU, NA>;

/// See [`Scene`].
pub type NonlinearScene<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> = Scene<NX, NP, NF, NT, NU, NA>;

/// `model` with the control switch and the torque scale of `opts` applied.
fn with_options(model: &Model, opts: &Options) -> Model {
    let mut model = model.clone();
    if let Some(on) = opts.control {
        model.control.enabled = on;
    }
    if opts.torque_scale != 1.0 {
        for t in &mut model.torquers {
            t.profile = t.profile.scaled(opts.torque_scale);
        }
    }
    model
}

/// A registry entry of a generated scene, type-erased over its sizes.
pub trait SceneFactory {
    fn name(&self) -> &'static str;
    fn source(&self) -> &'static str;
    fn model_text(&self) -> &'static str;
    fn source_hash(&self) -> u64;
    fn operations(&self) -> usize;
    /// Which solution this entry computes.
    fn solution(&self) -> SolutionKind;
    /// Name of the generated function.
    fn function(&self) -> &'static str;
    /// Sizes `(state, torque inputs, gain inputs, free velocities)`.
    fn sizes(&self) -> (usize, usize, usize, usize);
    /// See [`SceneSpec::reads`].
    fn reads(&self) -> &'static [usize];
    /// This solution of `model` (which must be the scene's model) on the generated path.
    fn dynamics(&'static self, model: &Model, opts: &Options) -> Result<Box<dyn Dynamics>, String>;
    /// One evaluation of the generated function at the actuator forces `force` (allocating; for
    /// tests): `(kin, mass, rhs)`.
    fn evaluate(&self, x: &[f64], tau: &[f64], force: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>);
    /// The generated collocated velocity sensors at the state `x` (allocating; for tests): one
    /// per actuator, empty without actuators.
    fn sensors(&self, x: &[f64]) -> Vec<f64>;
    /// See [`NonlinearSpec::free`].
    fn free(&self) -> Vec<usize>;
    /// The first-order form of a perturbed solution's entry (`None` for the others).
    fn form(&self) -> Option<FirstOrderForm> {
        None
    }
    /// This solution of `model` as a system whose torque profiles can be replaced, for the
    /// maneuver design's shooting (`crate::maneuver::Shooter::with_run`).
    fn profiled(
        &'static self,
        _model: &Model,
        _opts: &Options,
    ) -> Result<Box<dyn crate::maneuver::Profiled>, String> {
        Err(format!(
            "{}: the maneuver design shoots with the zero-order scene, not `{}`",
            self.name(),
            self.function()
        ))
    }
}

impl<
        const NX: usize,
        const NP: usize,
        const NF: usize,
        const NT: usize,
        const NU: usize,
        const NA: usize,
    > SceneFactory for SceneSpec<NX, NP, NF, NT, NU, NA>
{
    fn name(&self) -> &'static str {
        self.name
    }
    fn source(&self) -> &'static str {
        self.source
    }
    fn model_text(&self) -> &'static str {
        self.model_text
    }
    fn source_hash(&self) -> u64 {
        self.source_hash
    }
    fn operations(&self) -> usize {
        self.operations
    }
    fn solution(&self) -> SolutionKind {
        self.solution
    }
    fn function(&self) -> &'static str {
        self.function
    }
    fn sizes(&self) -> (usize, usize, usize, usize) {
        (NX, NU, NA, NF)
    }
    fn reads(&self) -> &'static [usize] {
        self.reads
    }
    fn dynamics(&'static self, model: &Model, opts: &Options) -> Result<Box<dyn Dynamics>, String> {
        Ok(Box::new(Scene::new(self, model, opts)?))
    }
    fn profiled(
        &'static self,
        model: &Model,
        opts: &Options,
    ) -> Result<Box<dyn crate::maneuver::Profiled>, String> {
        Ok(Box::new(Scene::new(self, model, opts)?))
    }
    fn evaluate(&self, x: &[f64], tau: &[f64], force: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (mut kin, mut mass, mut rhs) = ([0.0; NP], [0.0; NT], [0.0; NF]);
        let x: [f64; NX] = x.try_into().expect("state of the scene's dimension");
        let tau: [f64; NU] = tau.try_into().expect("one torque per torquer");
        let force: [f64; NA] = force.try_into().expect("one force per actuator");
        (self.system)(&x, &tau, &force, self.params, &mut kin, &mut mass, &mut rhs);
        (kin.to_vec(), mass.to_vec(), rhs.to_vec())
    }
    fn sensors(&self, x: &[f64]) -> Vec<f64> {
        sensor_values(self.sensors, self.params, NA, self.n_q, x)
    }
    fn free(&self) -> Vec<usize> {
        self.free.to_vec()
    }
}

/// A generated scene's solution as a [`Dynamics`]: allocation-free `rhs` on fixed-size working
/// memory (the generated function, then its generated solve).
#[derive(Clone)]
pub struct Scene<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> {
    spec: &'static SceneSpec<NX, NP, NF, NT, NU, NA>,
    /// The model's numbers `spec.system` takes ([`numbers`]; empty where they are constants).
    params: Vec<f64>,
    /// The torquers' profiles (the first `tau` inputs).
    profiles: Vec<Profile>,
    /// A prescribed root rotation (the last `tau` input is its acceleration).
    spin: Option<SpinProfile>,
    /// The generic nonlinear model of the nonlinear solution (`None` for the zero order), for
    /// the checks its right-hand side makes (`Nonlinear::check_motion`): the elastic coordinates
    /// within their beams, and a prescribed spin's frozen-rate stiffness.
    checks: Option<Box<Nonlinear>>,
    /// The actuators' control law and its buffers.
    actuation: Actuation<NA>,
    segment_mid: Option<f64>,
    /// `spec.rate_avx2` (or `spec.rate_own`, see [`own_twin`]) where the CPU has AVX2
    /// ([`cpu_has_avx2`] at construction), else `None`.
    rate_avx2: Option<RateAvx2Fn<NX, NU, NA>>,
    breakpoints: Vec<f64>,
    /// The state names of the generic solution.
    state_names: Vec<String>,
    names: Vec<String>,
    /// `(body, state index)` of every `theta_2` the generated function reads (a planar scene
    /// holds them at zero and reads none: its equations cannot reach the singularity).
    gimbal_checks: Vec<(usize, usize)>,
    kin: [f64; NP],
    mass: [f64; NT],
    rhs: [f64; NF],
    /// Working memory of the generated Jacobian (empty without one): `NP x NX`, `NF x NX`.
    dkin: Vec<f64>,
    dres: Vec<f64>,
}

impl<
        const NX: usize,
        const NP: usize,
        const NF: usize,
        const NT: usize,
        const NU: usize,
        const NA: usize,
    > Scene<NX, NP, NF, NT, NU, NA>
{
    /// The scene with the time profiles, gains and options of `model`; `Err` if `model` does not
    /// have the scene's sizes.
    pub fn new(
        spec: &'static SceneSpec<NX, NP, NF, NT, NU, NA>,
        model: &Model,
        opts: &Options,
    ) -> Result<Self, String> {
        let model = with_options(model, opts);
        // The generic solution of the same model (options applied above, so none here), for
        // names and breakpoints: without an LQR to design (the law is built once, below).
        let mut plain = model.clone();
        if plain.control.law == ControlLaw::Lqr {
            plain.control.law = ControlLaw::None;
        }
        let reference = Solution::new(&plain, spec.solution, &Options::default()).dynamics;
        let n_act = match spec.solution {
            SolutionKind::Zero => 0,
            _ => model.actuators.len(),
        };
        let n_tau = model.torquers.len() + usize::from(model.prescribed.is_some());
        if reference.dim() != NX
            || n_tau != NU
            || n_act != NA
            || model.prescribed.is_some() != spec.prescribed.is_some()
        {
            return Err(format!(
                "model `{}` does not match the code generated from {} (state {} vs {NX}, \
                 torquers and prescribed rotations {n_tau} vs {NU}, actuators {} vs {NA}); \
                 rebuild",
                model.name,
                spec.source,
                reference.dim(),
                n_act
            ));
        }
        // The values of the model run's numbers the generated functions take.
        let family = match spec.solution {
            SolutionKind::Zero => Family::Zero,
            _ => Family::Nonlinear,
        };
        let params = model_params(
            family,
            (spec.source, spec.model_text),
            (spec.prepare, spec.numbers, spec.params.len()),
            &model,
        )?;
        let form = opts.first_order.unwrap_or(model.simulation.first_order);
        let sensors = own((spec.sensors, spec.sensors_own), spec.params, &params);
        let sensors = (sensors, params.clone());
        let actuation = Actuation::new(&model, spec.solution, form, sensors, spec.n_q);
        let profiles = model.torquers.iter().map(|t| t.profile.clone()).collect();
        let spin = model.prescribed.as_ref().map(|p| p.rotation.clone());
        let checks =
            (spec.solution == SolutionKind::Nonlinear).then(|| Box::new(Nonlinear::new(&plain)));
        // The reference has no LQR: the law's nodes are added here.
        let breakpoints =
            crate::law::merged_breakpoints(reference.breakpoints(), actuation.breakpoints());
        let rate_avx2 = own_twin((spec.rate_avx2, spec.rate_own), spec.params, &params);
        Ok(Scene {
            spec,
            params,
            profiles,
            spin,
            checks,
            actuation,
            segment_mid: None,
            rate_avx2,
            breakpoints,
            state_names: (0..NX).map(|i| reference.state_name(i)).collect(),
            names: model.bodies.iter().map(|b| b.name.clone()).collect(),
            gimbal_checks: (spec.theta_2.iter().copied().enumerate())
                .filter(|(_, i)| spec.reads.contains(i))
                .collect(),
            kin: [0.0; NP],
            mass: [0.0; NT],
            rhs: [0.0; NF],
            dkin: vec![0.0; if spec.jacobian.is_some() { NP * NX } else { 0 }],
            dres: vec![0.0; if spec.jacobian.is_some() { NF * NX } else { 0 }],
        })
    }

    /// Replaces the profile of torquer `i` (index into `Model::torquers`), with its breakpoints
    /// (as `ZeroOrder::set_profile` does on the generic path).
    pub fn set_profile(&mut self, i: usize, profile: Profile) {
        self.profiles[i] = profile;
        let b = crate::model::profile_breakpoints(self.profiles.iter(), self.spin.as_ref());
        self.breakpoints = crate::law::merged_breakpoints(b, self.actuation.breakpoints());
    }

    /// The time-given inputs at `t` (on the integrator's current piece): the torquers'
    /// torques, then a prescribed rotation's acceleration.
    fn torques(&self, t: f64) -> [f64; NU] {
        let t_ref = self.segment_mid.unwrap_or(t);
        let n = self.profiles.len();
        std::array::from_fn(|i| match &self.spin {
            Some(spin) if i == n => spin.acceleration(t, t_ref),
            _ => self.profiles[i].value_on_piece(t, t_ref),
        })
    }

    /// `dx = f(t, x)` on fixed-size arrays, without allocating (a static law: see
    /// [`Self::rhs_with_law`]).
    pub fn rhs_inplace(
        &mut self,
        t: f64,
        x: &[f64; NX],
        dx: &mut [f64; NX],
    ) -> Result<(), DynamicsError> {
        self.rhs_with_law(t, x, &[], dx, &mut [])
    }

    /// `[dx; dz] = f(t, [x; z])`: the plant `x` on fixed-size arrays and the law's own state `z`
    /// ([`Actuation::state_dim`] entries, empty for a static law; an observer's estimate), as
    /// the generic nonlinear solution integrates `[x; z]`: the forces
    /// `law.forces_with_state(x, z)`, then `dz = law.state_rhs(x, z, u)`. Without allocating
    /// (the observer's `state_rhs` does not allocate).
    pub fn rhs_with_law(
        &mut self,
        t: f64,
        x: &[f64; NX],
        z: &[f64],
        dx: &mut [f64; NX],
        dz: &mut [f64],
    ) -> Result<(), DynamicsError> {
        // As the generic nonlinear rhs: the motion checks first, then the attitude.
        if let Some(nl) = &self.checks {
            nl.check_motion(t, x)?;
        }
        for &(s, i) in &self.gimbal_checks {
            if x[i].cos().abs() < GIMBAL_LOCK_COS {
                return Err(DynamicsError {
                    t,
                    message: GimbalLock { theta_2: x[i] }.message(&self.names[s]),
                });
            }
        }
        let tau = self.torques(t);
        const WHAT: &str = "the system mass matrix T^T M T";
        let force = self.actuation.forces_with_state(t, x, z);
        let fused = match (self.rate_avx2, self.spec.rate) {
            // SAFETY: `rate_avx2` is set only where the CPU reports AVX2 (`Scene::new`).
            (Some(twin), _) => Some(unsafe { twin(x, &tau, force, &self.params, dx) }),
            (None, Some(rate)) => Some(rate(x, &tau, force, &self.params, dx)),
            (None, None) => None,
        };
        if let Some(result) = fused {
            result.map_err(|_| not_positive_definite(t, WHAT))?;
        } else {
            (self.spec.system)(
                x,
                &tau,
                force,
                &self.params,
                &mut self.kin,
                &mut self.mass,
                &mut self.rhs,
            );
            assemble_state_rate(
                t,
                WHAT,
                &self.kin,
                &mut self.mass,
                &mut self.rhs,
                &self.spec.free,
                dx,
                self.spec.solve,
            )?;
        }
        if let Some(i) = self.spec.prescribed {
            dx[NP + i] = tau[NU - 1];
        }
        self.actuation.state_rhs(t, x, z, dz);
        Ok(())
    }
}

/// Body `s`'s angular velocity in a state whose velocity block starts at `np` and holds `V_1`,
/// then every body's `omega` (the nonlinear and the zero-order layouts).
pub fn body_rate(x: &[f64], np: usize, s: usize) -> nalgebra::Vector3<f64> {
    let o = np + 3 + 3 * s;
    nalgebra::Vector3::new(x[o], x[o + 1], x[o + 2])
}

/// The error of a generated solve (or fused rate) whose pivot was not positive at `t`; `what`
/// names the mass matrix.
pub fn not_positive_definite(t: f64, what: &str) -> DynamicsError {
    DynamicsError {
        t,
        message: format!("{what} is not positive definite"),
    }
}

/// The state's rate from a generated function's outputs: `dx = [kin; v_dot]`, `v_dot` solved from
/// the packed `mass` and `rhs` (overwritten by the factor and the solution) on the velocities
/// `free`, 0 on the others. `what` names the mass matrix in the error. (Eight arguments: the
/// generated functions' outputs and the solution's layout, each a fixed-size array of its own.)
#[allow(clippy::too_many_arguments)]
pub fn assemble_state_rate<const NX: usize, const NP: usize, const NF: usize, const NT: usize>(
    t: f64,
    what: &str,
    kin: &[f64; NP],
    mass: &mut [f64; NT],
    rhs: &mut [f64; NF],
    free: &[usize; NF],
    dx: &mut [f64; NX],
    solve: SolveFn<NF, NT>,
) -> Result<(), DynamicsError> {
    solve(mass, rhs).map_err(|_| not_positive_definite(t, what))?;
    dx[..NP].copy_from_slice(kin);
    dx[NP..].fill(0.0);
    for (k, &i) in free.iter().enumerate() {
        dx[NP + i] = rhs[k];
    }
    Ok(())
}

impl<
        const NX: usize,
        const NP: usize,
        const NF: usize,
        const NT: usize,
        const NU: usize,
        const NA: usize,
    > Dynamics for Scene<NX, NP, NF, NT, NU, NA>
{
    /// The scene's state and, for a law with a state (an observer's estimate), that state
    /// after it (the generic nonlinear solution's layout).
    fn dim(&self) -> usize {
        NX + self.actuation.state_dim()
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        let (x, z, dx, dz) = split_law_state::<NX>(t, x, dx, self.actuation.state_dim())?;
        self.rhs_with_law(t, x, z, dx, dz)
    }

    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.segment_mid = Some(0.5 * (t_start + t_end));
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }

    /// The generated Jacobian where the generator made one; finite differences where it left it
    /// out over its size limit.
    fn jacobian_kind(&self) -> JacobianKind {
        if self.spec.jacobian.is_some() {
            JacobianKind::Generated
        } else {
            JacobianKind::FiniteDifferences
        }
    }

    /// The generated Jacobian (the nonlinear solution), eqs. (18)-(19): kinematic rows
    /// `d(kin)/dx`, dynamic rows `-M^-1 (dR/dx + dR/du du/dx)` at `a = M^-1 F`, solved with the
    /// mass matrix at the same `(t, x)`; locked velocities have zero rows. `du/dx` is the control
    /// law's ([`Actuation::force_jacobian`]: DVF, saturated or not, LQR with its feedforward and
    /// limit, through the generated sensors), as in the perturbed Jacobian; `Ok(false)` (finite
    /// differences) only for a law without derivatives or a scene whose Jacobian was too large to
    /// generate. Allocates its work memory (a Jacobian is rare; `rhs` stays allocation-free).
    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        let Some(jf) = self.spec.jacobian else {
            return Ok(false);
        };
        if self.actuation.state_dim() > 0 {
            // As the generic nonlinear solution: a law with a state (an observer) gives no
            // sensitivities of its state's rhs; the implicit integrators difference the system.
            return Ok(false);
        }
        let mut dx = [0.0; NX];
        self.rhs(t, x, &mut dx)?;
        let x: &[f64; NX] = x.try_into().map_err(|_| DynamicsError {
            t,
            message: format!(
                "the state has {} components, the generated scene {NX}",
                x.len()
            ),
        })?;
        if jac.len() != NX * NX {
            return Err(DynamicsError {
                t,
                message: format!("the Jacobian has {} entries, not {NX} x {NX}", jac.len()),
            });
        }
        let mut du = vec![0.0; NA * NX];
        if !self.actuation.force_jacobian(t, x, &mut du) {
            return Ok(false);
        }
        let a: [f64; NP] = std::array::from_fn(|i| dx[NP + i]);
        let tau = self.torques(t);
        let force = *self.actuation.forces(t, x);
        let mut dres_u = vec![0.0; NF * NA];
        jf(
            x,
            &a,
            &tau,
            &force,
            &self.params,
            &mut self.dkin,
            &mut self.dres,
            &mut dres_u,
        );
        // The solve consumed the mass matrix: evaluate it again and solve every column with a
        // copy (the generated solve factors and solves in one pass; a Jacobian is rare).
        let (mut kin, mut mass, mut rhs) = ([0.0; NP], [0.0; NT], [0.0; NF]);
        (self.spec.system)(x, &tau, &force, &self.params, &mut kin, &mut mass, &mut rhs);
        jac[..NP * NX].copy_from_slice(&self.dkin);
        jac[NP * NX..].fill(0.0);
        for j in 0..NX {
            let mut col: [f64; NF] = std::array::from_fn(|k| {
                let chain: f64 = (0..NA).map(|i| dres_u[k * NA + i] * du[i * NX + j]).sum();
                -(self.dres[j * NF + k] + chain)
            });
            let mut m = mass;
            (self.spec.solve)(&mut m, &mut col)
                .map_err(|_| not_positive_definite(t, "the system mass matrix T^T M T"))?;
            for (k, &i) in self.spec.free.iter().enumerate() {
                jac[(NP + i) * NX + j] = col[k];
            }
        }
        Ok(true)
    }

    fn attitude_angles(&self) -> Vec<(String, usize)> {
        (self.spec.theta_2.iter().enumerate())
            .map(|(s, &i)| (self.names[s].clone(), i))
            .collect()
    }

    fn state_name(&self, i: usize) -> String {
        match i.checked_sub(NX) {
            Some(k) => law_state_name(k),
            None => self.state_names[i].clone(),
        }
    }
}

impl<
        const NX: usize,
        const NP: usize,
        const NF: usize,
        const NT: usize,
        const NU: usize,
        const NA: usize,
    > crate::maneuver::Profiled for Scene<NX, NP, NF, NT, NU, NA>
{
    fn set_profile(&mut self, torquer: usize, profile: Profile) {
        Scene::set_profile(self, torquer, profile);
    }
    fn boxed(&self) -> Box<dyn crate::maneuver::Profiled> {
        Box::new(self.clone())
    }
}

/// The name of entry `k` of a law's state, as the generic solutions name it.
pub fn law_state_name(k: usize) -> String {
    format!("the law's state (estimate x^[{k}])")
}

/// `x = [plant; z]` and `dx` likewise split into the fixed-size plant (`N` entries) and the
/// law's state (`n_z` entries); `Err` naming the sizes when either has another length.
#[allow(clippy::type_complexity)]
pub fn split_law_state<'a, 'b, const N: usize>(
    t: f64,
    x: &'a [f64],
    dx: &'b mut [f64],
    n_z: usize,
) -> Result<(&'a [f64; N], &'a [f64], &'b mut [f64; N], &'b mut [f64]), DynamicsError> {
    let n = N + n_z;
    for (what, len) in [("the state", x.len()), ("the derivative", dx.len())] {
        if len != n {
            return Err(DynamicsError {
                t,
                message: format!(
                    "{what} has {len} components, the generated scene {n} ({N} of the plant, \
                     {n_z} of the control law's state)"
                ),
            });
        }
    }
    let (x, z) = x.split_at(N);
    let (dx, dz) = dx.split_at_mut(N);
    let (Ok(x), Ok(dx)) = (x.try_into(), dx.try_into()) else {
        unreachable!("lengths checked above")
    };
    Ok((x, z, dx, dz))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn packed_cholesky_solves_like_nalgebra() {
        const N: usize = 11;
        let g = DMatrix::from_fn(N, N, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + (i == j) as u8 as f64
        });
        let a = &g * g.transpose() + DMatrix::identity(N, N);
        let b = DVector::from_fn(N, |i, _| (i as f64).sin());
        let mut packed = [0.0; N * (N + 1) / 2];
        for i in 0..N {
            for j in 0..=i {
                packed[i * (i + 1) / 2 + j] = a[(i, j)];
            }
        }
        let mut x: [f64; N] = std::array::from_fn(|i| b[i]);
        cholesky_solve_packed_inplace(&mut packed, &mut x).unwrap();
        let r = a.cholesky().unwrap().solve(&b);
        for i in 0..N {
            assert!(
                (x[i] - r[i]).abs() < 1e-12 * (1.0 + r[i].abs()),
                "{i}: {} vs {}",
                x[i],
                r[i]
            );
        }
        let mut neg = [1.0, 2.0, 1.0];
        assert_eq!(
            cholesky_solve_packed_inplace::<2, 3>(&mut neg, &mut [1.0, 1.0]),
            Err(1)
        );
    }
}
