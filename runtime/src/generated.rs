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
//! and the nonlinear one has a generated Jacobian (`eqs18_19_jacobian`). Torque profiles and the control switch stay
//! here, in Rust, so that a model's time inputs can change without regenerating.

use crate::control::Feedback;
use crate::dynamics::{Dynamics, DynamicsError};
use crate::kinematics::GIMBAL_LOCK_COS;
use crate::model::{ControlLaw, FirstOrderForm, Model, Profile};
use crate::solution::{Options, Solution, SolutionKind};

pub mod perturbed;

/// Why the generator does not expand this model, if it does not: the generated code has no
/// prescribed motion and no geometric stiffening (issue 5). The build skips such a model and
/// `--path generated` says why; `--path generic` runs it.
pub fn declined(model: &Model) -> Option<String> {
    let what = if model.prescribed.is_some() {
        "a prescribed rotation (`[[prescribed]]`)"
    } else if model.simulation.geometric_stiffening {
        "geometric stiffening (`[simulation] geometric_stiffening = true`)"
    } else {
        return None;
    };
    Some(format!(
        "model `{}` has {what}, which the generated code does not implement yet; run it with \
         --path generic",
        model.name
    ))
}

/// Why the generated elastic solutions cannot run this model's actuator control, if they cannot:
/// the generated functions take the direct velocity feedback gains of eq. (87) as inputs and
/// apply `-g v` unsaturated, so an LQR (`[control] law = "lqr"`) and a `[control] force_limit`
/// would be silently ignored. The seam is `control::ActuatorLaw`: the actuator forces as inputs.
pub fn unsupported_control(model: &Model) -> Option<String> {
    if !model.control.enabled || model.actuators.is_empty() {
        return None;
    }
    let what = if model.control.law == ControlLaw::Lqr {
        "`[control] law = \"lqr\"`"
    } else if model.force_limit.is_some() {
        "`[control] force_limit` (saturated actuators)"
    } else {
        return None;
    };
    Some(format!(
        "model `{}` uses {what}, which the generated path does not run yet; use --path generic \
         (or --control off)",
        model.name
    ))
}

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

/// The generated function of a scene's solution: `(x, tau, gain) -> (kin, mass, rhs)`.
pub type SystemFn<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> = fn(&[f64; NX], &[f64; NU], &[f64; NA], &mut [f64; NP], &mut [f64; NT], &mut [f64; NF]);

/// The generated Jacobian of a scene's nonlinear solution: `(x, a, tau, gain) -> (dkin, dres)`,
/// `dkin` = d(kinematic rows)/dx row-major (`NP x NX`), `dres` = dR/dx of the residual
/// `R = M a - F` on the free velocities, column-major (`NF x NX`).
pub type JacobianFn<const NX: usize, const NP: usize, const NU: usize, const NA: usize> =
    fn(&[f64; NX], &[f64; NP], &[f64; NU], &[f64; NA], &mut [f64], &mut [f64]);

/// The generated solve of a scene's projected system: `mass` (the packed triangle the system
/// function wrote; consumed) and `rhs` -> the free accelerations in `rhs`. `Err(i)`: the pivot
/// of row `i` is not positive (the matrix is not positive definite).
pub type SolveFn<const NF: usize, const NT: usize> =
    fn(&mut [f64; NT], &mut [f64; NF]) -> Result<(), usize>;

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
    /// The state entries the generated function reads; the others (locked velocities, a planar
    /// scene's out-of-plane positions) are held at zero and do not enter it.
    pub reads: &'static [usize],
    pub system: SystemFn<NX, NP, NF, NT, NU, NA>,
    /// The Jacobian of the state equation (the nonlinear solution; `None` for the others).
    pub jacobian: Option<JacobianFn<NX, NP, NU, NA>>,
    /// Solves the projected system `system` wrote: a straight-line LDL^T for the scene's
    /// sparsity pattern, or the packed Cholesky loop for a large system (`flexmb-codegen`).
    pub solve: SolveFn<NF, NT>,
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
    /// One evaluation of the generated function (allocating; for tests): `(kin, mass, rhs)`.
    fn evaluate(&self, x: &[f64], tau: &[f64], gain: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>);
    /// See [`NonlinearSpec::free`].
    fn free(&self) -> Vec<usize>;
    /// The first-order form of a perturbed solution's entry (`None` for the others).
    fn form(&self) -> Option<FirstOrderForm> {
        None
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
    fn evaluate(&self, x: &[f64], tau: &[f64], gain: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (mut kin, mut mass, mut rhs) = ([0.0; NP], [0.0; NT], [0.0; NF]);
        let x: [f64; NX] = x.try_into().expect("state of the scene's dimension");
        let tau: [f64; NU] = tau.try_into().expect("one torque per torquer");
        let gain: [f64; NA] = gain.try_into().expect("one gain per actuator");
        (self.system)(&x, &tau, &gain, &mut kin, &mut mass, &mut rhs);
        (kin.to_vec(), mass.to_vec(), rhs.to_vec())
    }
    fn free(&self) -> Vec<usize> {
        self.free.to_vec()
    }
}

/// A generated scene's solution as a [`Dynamics`]: allocation-free `rhs` on fixed-size working
/// memory (the generated function, then its generated solve).
pub struct Scene<
    const NX: usize,
    const NP: usize,
    const NF: usize,
    const NT: usize,
    const NU: usize,
    const NA: usize,
> {
    spec: &'static SceneSpec<NX, NP, NF, NT, NU, NA>,
    profiles: [Profile; NU],
    /// Feedback gains of eq. (87), zero when the control is off.
    gain: [f64; NA],
    segment_mid: Option<f64>,
    breakpoints: Vec<f64>,
    /// The generic solution, for state names only (never on the hot path).
    reference: Box<dyn Dynamics>,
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
        // The generic solution of the same model (options applied above, so none here).
        let reference = Solution::new(&model, spec.solution, &Options::default()).dynamics;
        let n_act = match spec.solution {
            SolutionKind::Zero => 0,
            _ => model.actuators.len(),
        };
        if reference.dim() != NX || model.torquers.len() != NU || n_act != NA {
            return Err(format!(
                "model `{}` does not match the code generated from {} (state {} vs {NX}, \
                 torquers {} vs {NU}, actuators {} vs {NA}); rebuild",
                model.name,
                spec.source,
                reference.dim(),
                model.torquers.len(),
                n_act
            ));
        }
        if spec.solution != SolutionKind::Zero {
            if let Some(why) = unsupported_control(&model) {
                return Err(why);
            }
        }
        let fb = Feedback::from_model(&model);
        let on = fb.enabled
            && fb.law == ControlLaw::DirectVelocityFeedback
            && spec.solution != SolutionKind::Zero;
        let gain = std::array::from_fn(|i| if on { fb.gains[i] } else { 0.0 });
        let profiles = std::array::from_fn(|i| model.torquers[i].profile.clone());
        let breakpoints = reference.breakpoints();
        Ok(Scene {
            spec,
            profiles,
            gain,
            segment_mid: None,
            breakpoints,
            reference,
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

    /// The torquers' torques at `t` (on the integrator's current piece).
    fn torques(&self, t: f64) -> [f64; NU] {
        let t_ref = self.segment_mid.unwrap_or(t);
        std::array::from_fn(|i| self.profiles[i].value_on_piece(t, t_ref))
    }

    /// `dx = f(t, x)` on fixed-size arrays, without allocating.
    pub fn rhs_inplace(
        &mut self,
        t: f64,
        x: &[f64; NX],
        dx: &mut [f64; NX],
    ) -> Result<(), DynamicsError> {
        for &(s, i) in &self.gimbal_checks {
            if x[i].cos().abs() < GIMBAL_LOCK_COS {
                return Err(DynamicsError {
                    t,
                    message: format!(
                        "body `{}`: theta.2 = {:.6} rad reached +-90 deg, where the 1-2-3 angles of \
                         eq. (81) are singular; start the body with other angles so that its motion \
                         stays away from theta.2 = +-90 deg",
                        self.names[s], x[i]
                    ),
                });
            }
        }
        let tau = self.torques(t);
        (self.spec.system)(
            x,
            &tau,
            &self.gain,
            &mut self.kin,
            &mut self.mass,
            &mut self.rhs,
        );
        assemble_state_rate(
            t,
            "the system mass matrix T^T M T",
            &self.kin,
            &mut self.mass,
            &mut self.rhs,
            &self.spec.free,
            dx,
            self.spec.solve,
        )
    }
}

/// The state's rate from a generated function's outputs: `dx = [kin; v_dot]`, `v_dot` solved from
/// the packed `mass` and `rhs` (overwritten by the factor and the solution) on the velocities
/// `free`, 0 on the others. `what` names the mass matrix in the error.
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
    solve(mass, rhs).map_err(|_| DynamicsError {
        t,
        message: format!("{what} is not positive definite"),
    })?;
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
    fn dim(&self) -> usize {
        NX
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        let size = |what: &str, n: usize| DynamicsError {
            t,
            message: format!("{what} has {n} components, the generated scene {NX}"),
        };
        let x: &[f64; NX] = x.try_into().map_err(|_| size("the state", x.len()))?;
        let n = dx.len();
        let dx: &mut [f64; NX] = dx.try_into().map_err(|_| size("the derivative", n))?;
        self.rhs_inplace(t, x, dx)
    }

    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.segment_mid = Some(0.5 * (t_start + t_end));
    }

    fn breakpoints(&self) -> Vec<f64> {
        self.breakpoints.clone()
    }

    /// The generated Jacobian (the nonlinear solution): kinematic rows `d(kin)/dx`, dynamic
    /// rows `-M^-1 dR/dx` at `a = M^-1 F`, solved with the factor of `M` that the right-hand
    /// side at the same `(t, x)` leaves; locked velocities have zero rows.
    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        let Some(jf) = self.spec.jacobian else {
            return Ok(false);
        };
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
        let a: [f64; NP] = std::array::from_fn(|i| dx[NP + i]);
        let tau = self.torques(t);
        jf(x, &a, &tau, &self.gain, &mut self.dkin, &mut self.dres);
        // The solve consumed the mass matrix: evaluate it again and solve every column with a
        // copy (the generated solve factors and solves in one pass; a Jacobian is rare).
        let (mut kin, mut mass, mut rhs) = ([0.0; NP], [0.0; NT], [0.0; NF]);
        (self.spec.system)(x, &tau, &self.gain, &mut kin, &mut mass, &mut rhs);
        jac[..NP * NX].copy_from_slice(&self.dkin);
        jac[NP * NX..].fill(0.0);
        for j in 0..NX {
            let mut col: [f64; NF] = std::array::from_fn(|k| -self.dres[j * NF + k]);
            let mut m = mass;
            (self.spec.solve)(&mut m, &mut col).map_err(|_| DynamicsError {
                t,
                message: "the system mass matrix T^T M T is not positive definite".into(),
            })?;
            for (k, &i) in self.spec.free.iter().enumerate() {
                jac[(NP + i) * NX + j] = col[k];
            }
        }
        Ok(true)
    }

    fn state_name(&self, i: usize) -> String {
        self.reference.state_name(i)
    }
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
