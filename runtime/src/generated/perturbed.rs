//! The generated perturbed solution (zero plus first order, eqs. 30-79): the generated zero-order
//! function (eq. 57) gives `x0_dot`; its velocity rates `a0` and the state feed the generated
//! first-order function (`eq78_first_order_free_joint` or `eqs59_78_first_order_paper`), whose
//! mass matrix is factored by its own generated solve (`ldlt_solve_first_order_<form>`). State
//! `[x0; x1]` as on the generic path ([`FirstOrder`]), so the generic observer (totals) reads it,
//! and after it the control law's own state if it has one (an observer's estimate `x^`).

use super::numbers::Family;
use super::{
    assemble_state_rate, cholesky_solve_packed_inplace, model_params, sensor_values, Actuation,
    PrepareFn, Scene, SceneFactory, SceneSpec, SensorFn, SolveFn,
};
use crate::dynamics::{Dynamics, DynamicsError, JacobianKind};
use crate::first_order::FirstOrder;
use crate::model::{ControlLaw, FirstOrderForm, Model};
use crate::solution::{Options, SolutionKind};

/// The generated first-order function: `(x0, a0, x1, tau, force, params) -> (kin, mass,
/// rhs)`, `force` the (first-order) actuator forces (N), `params` the nonlinear family's
/// (`eqs18_19_params`).
pub type FirstOrderFn<
    const NX0: usize,
    const NP0: usize,
    const NX1: usize,
    const NP1: usize,
    const NF1: usize,
    const NT1: usize,
    const NU: usize,
    const NA: usize,
> = fn(
    &[f64; NX0],
    &[f64; NP0],
    &[f64; NX1],
    &[f64; NU],
    &[f64; NA],
    &[f64],
    &mut [f64; NP1],
    &mut [f64; NT1],
    &mut [f64; NF1],
);

/// The generated first-order state rate (`<function>_rate`): the first-order function and its
/// solve fused into one, `(x0, a0, x1, tau, force, params) -> dx1` as [`assemble_state_rate`] writes it;
/// `Err(i)` as [`SolveFn`].
pub type FirstOrderRateFn<
    const NX0: usize,
    const NP0: usize,
    const NX1: usize,
    const NU: usize,
    const NA: usize,
> = fn(
    &[f64; NX0],
    &[f64; NP0],
    &[f64; NX1],
    &[f64; NU],
    &[f64; NA],
    &[f64],
    &mut [f64; NX1],
) -> Result<(), usize>;

/// A fused first-order rate's AVX2 twin (`<function>_rate_avx2`), as
/// [`super::RateAvx2Fn`]: callable only where [`super::cpu_has_avx2`].
pub type FirstOrderRateAvx2Fn<
    const NX0: usize,
    const NP0: usize,
    const NX1: usize,
    const NU: usize,
    const NA: usize,
> = unsafe fn(
    &[f64; NX0],
    &[f64; NP0],
    &[f64; NX1],
    &[f64; NU],
    &[f64; NA],
    &[f64],
    &mut [f64; NX1],
) -> Result<(), usize>;

/// The generated Jacobian of the perturbed solution (`eqs57_78_jacobian_<form>`):
/// `(x0, a0, x1, e1, tau, force, params0, params) -> (dkin0, dres0, dkin1, dkin1_a0, dres1,
/// dres1_a0, dres1_force)`, the partial derivatives of the kinematic rows and of the residuals
/// `R0 = M0 a0 - b0` (57), `R1 = M1 e1 - r1` (78) on their free velocities, row-major but
/// `dres1` (column-major; sizes in `flexmb-codegen`'s doc of the function); `params0` the zero
/// order's, `params` the nonlinear family's.
pub type PerturbedJacobianFn<
    const NX0: usize,
    const NP0: usize,
    const NX1: usize,
    const NF1: usize,
    const NU: usize,
    const NA: usize,
> = fn(
    &[f64; NX0],
    &[f64; NP0],
    &[f64; NX1],
    &[f64; NF1],
    &[f64; NU],
    &[f64; NA],
    &[f64],
    &[f64],
    &mut [f64],
    &mut [f64],
    &mut [f64],
    &mut [f64],
    &mut [f64],
    &mut [f64],
    &mut [f64],
);

/// What a generated module gives about its perturbed solution in one first-order form:
/// the zero-order spec it builds on (sizes `NX0` .. `NT0`), and the first-order function with
/// its sizes `NX1` (first-order state), `NP1` (positions), `NF1` (free velocities), `NT1`
/// (packed triangle); `NU` torquers, `NA` actuators.
pub struct PerturbedSpec<
    const NX0: usize,
    const NP0: usize,
    const NF0: usize,
    const NT0: usize,
    const NX1: usize,
    const NP1: usize,
    const NF1: usize,
    const NT1: usize,
    const NU: usize,
    const NA: usize,
> {
    pub zero: &'static SceneSpec<NX0, NP0, NF0, NT0, NU, 0>,
    pub form: FirstOrderForm,
    /// Name of the generated first-order function (after the paper's equations).
    pub function: &'static str,
    /// Velocity indices (within the first-order velocity block) of the projected system's
    /// unknowns; the others are held (`eta_dot = 0`).
    pub free: [usize; NF1],
    /// The entries of `x1` the first-order function reads.
    pub reads: &'static [usize],
    pub system: FirstOrderFn<NX0, NP0, NX1, NP1, NF1, NT1, NU, NA>,
    /// The Jacobian of the perturbed rhs (`None` when it was over the generator's size limit:
    /// the integrators then form it by finite differences).
    pub jacobian: Option<PerturbedJacobianFn<NX0, NP0, NX1, NF1, NU, NA>>,
    /// The `params` of the first-order function, the Jacobian and the sensors for the model
    /// the code was generated from (the nonlinear family's); a run computes its own with
    /// `prepare` (`eqs18_19_params`) from `numbers` of the model's numbers.
    pub params: &'static [f64],
    pub prepare: Option<PrepareFn>,
    pub numbers: usize,
    /// The collocated velocity sensors the actuators' law reads (on `x1`; `None` without
    /// actuators).
    pub sensors: Option<SensorFn>,
    /// `sensors` at the numbers `params` of the model the code was generated from, as
    /// [`super::SceneSpec::sensors_own`].
    pub sensors_own: Option<SensorFn>,
    /// Elastic coordinates of the scene (`p`, the input of `sensors`, is the tail of `x1`).
    pub n_q: usize,
    /// Solves the first-order system `system` wrote: a straight-line LDL^T for its sparsity
    /// pattern, or the packed Cholesky loop for a large system (`flexmb-codegen`).
    pub solve: SolveFn<NF1, NT1>,
    /// `system`, `solve` and the state rate's assembly in one generated function, which
    /// [`PerturbedScene`] calls instead of the three (a system small enough to inline, see
    /// `flexmb-codegen`'s `FUSE_LIMIT`); `None` for a larger one.
    pub rate: Option<FirstOrderRateFn<NX0, NP0, NX1, NU, NA>>,
    /// `rate` compiled for AVX2, which [`PerturbedScene`] calls instead where
    /// [`super::cpu_has_avx2`] (`None` without `rate` and off x86_64).
    pub rate_avx2: Option<FirstOrderRateAvx2Fn<NX0, NP0, NX1, NU, NA>>,
    /// `rate_avx2` at the numbers `params` of the model the code was generated from, as
    /// [`super::SceneSpec::rate_own`].
    pub rate_own: Option<FirstOrderRateAvx2Fn<NX0, NP0, NX1, NU, NA>>,
    /// Arithmetic operations of the first-order function.
    pub operations: usize,
}

/// A generated scene's perturbed solution as a [`Dynamics`], allocation-free in `rhs`.
pub struct PerturbedScene<
    const NX0: usize,
    const NP0: usize,
    const NF0: usize,
    const NT0: usize,
    const NX1: usize,
    const NP1: usize,
    const NF1: usize,
    const NT1: usize,
    const NU: usize,
    const NA: usize,
> {
    spec: &'static PerturbedSpec<NX0, NP0, NF0, NT0, NX1, NP1, NF1, NT1, NU, NA>,
    /// The zero-order scene (also the torque profiles, on the integrator's piece).
    zero: Scene<NX0, NP0, NF0, NT0, NU, 0>,
    /// The actuators' law on the first-order state (DVF, LQR), with its buffers.
    actuation: Actuation<NA>,
    /// The generic solution: state names, breakpoints and the small-deflection check.
    reference: FirstOrder,
    /// The elastic coordinates `q` within `x1`.
    q_start: usize,
    /// `spec.rate_avx2` (or `spec.rate_own`, see [`super::own_twin`]) where the CPU has AVX2
    /// (at construction), else `None`.
    rate_avx2: Option<FirstOrderRateAvx2Fn<NX0, NP0, NX1, NU, NA>>,
    /// The first-order function's `params` for the model run (the nonlinear family's).
    params: Vec<f64>,
    kin: [f64; NP1],
    mass: [f64; NT1],
    rhs: [f64; NF1],
}

impl<
        const NX0: usize,
        const NP0: usize,
        const NF0: usize,
        const NT0: usize,
        const NX1: usize,
        const NP1: usize,
        const NF1: usize,
        const NT1: usize,
        const NU: usize,
        const NA: usize,
    > PerturbedScene<NX0, NP0, NF0, NT0, NX1, NP1, NF1, NT1, NU, NA>
{
    /// The scene with the profiles, gains and options of `model`; `Err` if `model` does not have
    /// the scene's sizes or asks for the other first-order form.
    pub fn new(
        spec: &'static PerturbedSpec<NX0, NP0, NF0, NT0, NX1, NP1, NF1, NT1, NU, NA>,
        model: &Model,
        opts: &Options,
    ) -> Result<Self, String> {
        let zero = Scene::new(spec.zero, model, opts)?;
        let model = super::with_options(model, opts);
        let form = opts.first_order.unwrap_or(model.simulation.first_order);
        if form != spec.form {
            return Err(format!(
                "the generated function `{}` is the {:?} first-order form, the run asks for {form:?}",
                spec.function, spec.form
            ));
        }
        // The generic first-order solution without an LQR to design (names, breakpoints, the
        // deflection check); the law is designed once, in `Actuation::new`.
        let mut plain = model.clone();
        if plain.control.law == ControlLaw::Lqr {
            plain.control.law = ControlLaw::None;
        }
        let reference = FirstOrder::new(&plain, form);
        if reference.dim() != NX0 + NX1 || model.actuators.len() != NA {
            return Err(format!(
                "model `{}` does not match the code generated from {} (perturbed state {} vs {}, \
                 actuators {} vs {NA}); rebuild",
                model.name,
                spec.zero.source,
                reference.dim(),
                NX0 + NX1,
                model.actuators.len()
            ));
        }
        let params = model_params(
            Family::Nonlinear,
            (spec.zero.source, spec.zero.model_text),
            (spec.prepare, spec.numbers, spec.params.len()),
            &model,
        )?;
        let actuation = Actuation::new(
            &model,
            SolutionKind::Perturbed,
            form,
            (
                super::own((spec.sensors, spec.sensors_own), spec.params, &params),
                params.clone(),
            ),
            spec.n_q,
        );
        let q_start = NP1 - reference.nl.layout.n_q_total();
        let rate_avx2 = super::own_twin((spec.rate_avx2, spec.rate_own), spec.params, &params);
        Ok(PerturbedScene {
            spec,
            zero,
            actuation,
            reference,
            q_start,
            rate_avx2,
            params,
            kin: [0.0; NP1],
            mass: [0.0; NT1],
            rhs: [0.0; NF1],
        })
    }

    /// Whether the scene has a prescribed root rotation (whose frozen-rate stiffness is checked).
    fn zero_prescribed(&self) -> bool {
        self.spec.zero.prescribed.is_some()
    }

    /// `[x0; x1]_dot` without allocating (a static law: see [`Self::rhs_with_law`]).
    pub fn rhs_split(
        &mut self,
        t: f64,
        x0: &[f64; NX0],
        x1: &[f64; NX1],
        dx0: &mut [f64; NX0],
        dx1: &mut [f64; NX1],
    ) -> Result<(), DynamicsError> {
        self.rhs_with_law(t, x0, x1, &[], dx0, dx1, &mut [])
    }

    /// `[x0; x1; z]_dot` without allocating: `z` the law's own state (an observer's estimate,
    /// [`Actuation::state_dim`] entries; empty for a static law), after `[x0; x1]` as in the
    /// generic perturbed solution, whose forces and rates it reproduces: the law reads the
    /// first-order state `x1` (its sensors `y = C x1`), `u = law.forces_with_state(x1, z)` and
    /// `dz = law.state_rhs(x1, z, u)`.
    #[allow(clippy::too_many_arguments)]
    pub fn rhs_with_law(
        &mut self,
        t: f64,
        x0: &[f64; NX0],
        x1: &[f64; NX1],
        z: &[f64],
        dx0: &mut [f64; NX0],
        dx1: &mut [f64; NX1],
        dz: &mut [f64],
    ) -> Result<(), DynamicsError> {
        self.reference.nl.check_deflections(
            t,
            &x1[self.q_start..NP1],
            "the perturbed (first-order) solution has lost validity: reduce the torque \
             (--torque-scale) or use --solution nonlinear",
        )?;
        if self.zero_prescribed() {
            self.reference.nl.check_spin_stiffness(
                t,
                |s| super::body_rate(x0, NP0, s),
                "first-order (perturbed)",
            )?;
        }
        self.zero.rhs_inplace(t, x0, dx0)?;
        let a0: [f64; NP0] = std::array::from_fn(|i| dx0[NP0 + i]);
        let tau = self.zero.torques(t);
        let force = self.actuation.forces_with_state(t, x1, z);
        const WHAT: &str = "the first-order mass matrix T^T M T";
        let fused = match (self.rate_avx2, self.spec.rate) {
            // SAFETY: `rate_avx2` is set only where the CPU reports AVX2 (`PerturbedScene::new`).
            (Some(twin), _) => Some(unsafe { twin(x0, &a0, x1, &tau, force, &self.params, dx1) }),
            (None, Some(rate)) => Some(rate(x0, &a0, x1, &tau, force, &self.params, dx1)),
            (None, None) => None,
        };
        if let Some(result) = fused {
            result.map_err(|_| super::not_positive_definite(t, WHAT))?;
        } else {
            (self.spec.system)(
                x0,
                &a0,
                x1,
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
                dx1,
                self.spec.solve,
            )?;
        }
        self.actuation.state_rhs(t, x1, z, dz);
        Ok(())
    }
}

fn split<'a, const A: usize, const B: usize>(
    t: f64,
    x: &'a [f64],
    what: &str,
) -> Result<(&'a [f64; A], &'a [f64; B]), DynamicsError> {
    let bad = || DynamicsError {
        t,
        message: format!(
            "{what} has {} components, the generated perturbed scene {}",
            x.len(),
            A + B
        ),
    };
    if x.len() != A + B {
        return Err(bad());
    }
    let (a, b) = x.split_at(A);
    Ok((
        a.try_into().map_err(|_| bad())?,
        b.try_into().map_err(|_| bad())?,
    ))
}

impl<
        const NX0: usize,
        const NP0: usize,
        const NF0: usize,
        const NT0: usize,
        const NX1: usize,
        const NP1: usize,
        const NF1: usize,
        const NT1: usize,
        const NU: usize,
        const NA: usize,
    > Dynamics for PerturbedScene<NX0, NP0, NF0, NT0, NX1, NP1, NF1, NT1, NU, NA>
{
    /// `[x0; x1]` and, for a law with a state (an observer's estimate), that state after them.
    fn dim(&self) -> usize {
        NX0 + NX1 + self.actuation.state_dim()
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        let n_z = self.actuation.state_dim();
        let n = NX0 + NX1 + n_z;
        if x.len() != n || dx.len() != n {
            return Err(DynamicsError {
                t,
                message: format!(
                    "the state has {} and the derivative {} components, the generated perturbed \
                     scene {n} ({} of [x0; x1], {n_z} of the control law's state)",
                    x.len(),
                    dx.len(),
                    NX0 + NX1
                ),
            });
        }
        let (x, z) = x.split_at(NX0 + NX1);
        let (dx, dz) = dx.split_at_mut(NX0 + NX1);
        let (x0, x1) = split::<NX0, NX1>(t, x, "the state")?;
        let (d0, d1) = dx.split_at_mut(NX0);
        let (Ok(d0), Ok(d1)) = (d0.try_into(), d1.try_into()) else {
            unreachable!("lengths checked above")
        };
        self.rhs_with_law(t, x0, x1, z, d0, d1, dz)
    }

    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.zero.begin_segment(t_start, t_end);
    }

    /// The torque switches (the reference has no LQR) and the law's nodes.
    fn breakpoints(&self) -> Vec<f64> {
        crate::law::merged_breakpoints(self.reference.breakpoints(), self.actuation.breakpoints())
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

    /// The generated Jacobian (`eqs57_78_jacobian_<form>`) chained with the two generated
    /// solves: `da0/dx0 = -M0^-1 dR0/dx0`, then the first-order rates
    /// `de1/dx = -M1^-1 (dR1/dx + dR1/da0 da0/dx + dR1/du du/dx1)`, `du/dx1` the control law's
    /// ([`Actuation::force_jacobian`]); `Ok(false)` (finite differences) for a law without
    /// derivatives or a scene whose Jacobian was too large to generate. Allocates its work
    /// memory (a Jacobian is rare; `rhs` stays allocation-free).
    fn jacobian(&mut self, t: f64, x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        let Some(jf) = self.spec.jacobian else {
            return Ok(false);
        };
        if self.actuation.state_dim() > 0 {
            // As the generic perturbed solution: a law with a state (an observer) gives no
            // sensitivities of its state's rhs; the implicit integrators difference the system.
            return Ok(false);
        }
        let n = NX0 + NX1;
        let (x0, x1) = split::<NX0, NX1>(t, x, "the state")?;
        if jac.len() != n * n {
            return Err(DynamicsError {
                t,
                message: format!("the Jacobian has {} entries, not {n} x {n}", jac.len()),
            });
        }
        let mut du = vec![0.0; NA * NX1];
        if !self.actuation.force_jacobian(t, x1, &mut du) {
            return Ok(false);
        }
        let (mut dx0, mut dx1) = ([0.0; NX0], [0.0; NX1]);
        self.rhs_split(t, x0, x1, &mut dx0, &mut dx1)?;
        let a0: [f64; NP0] = std::array::from_fn(|i| dx0[NP0 + i]);
        let e1: [f64; NF1] = std::array::from_fn(|k| dx1[NP1 + self.spec.free[k]]);
        let tau = self.zero.torques(t);
        let force = *self.actuation.forces(t, x1);
        let nf0 = self.spec.zero.free.len();
        let mut dkin0 = vec![0.0; NP0 * NX0];
        let mut dres0 = vec![0.0; nf0 * NX0];
        let mut dkin1 = vec![0.0; NP1 * n];
        let mut dkin1_a0 = vec![0.0; NP1 * NP0];
        let mut dres1 = vec![0.0; NF1 * n];
        let mut dres1_a0 = vec![0.0; NF1 * NP0];
        let mut dres1_u = vec![0.0; NF1 * NA];
        jf(
            x0,
            &a0,
            x1,
            &e1,
            &tau,
            &force,
            &self.zero.params,
            &self.params,
            &mut dkin0,
            &mut dres0,
            &mut dkin1,
            &mut dkin1_a0,
            &mut dres1,
            &mut dres1_a0,
            &mut dres1_u,
        );
        let singular = |what: &str| super::not_positive_definite(t, what);
        // The mass matrices again (the solves of `rhs_split` consumed them).
        let (mut kin0, mut m0, mut r0) = ([0.0; NP0], [0.0; NT0], [0.0; NF0]);
        (self.spec.zero.system)(
            x0,
            &tau,
            &[],
            &self.zero.params,
            &mut kin0,
            &mut m0,
            &mut r0,
        );
        (self.spec.system)(
            x0,
            &a0,
            x1,
            &tau,
            &force,
            &self.params,
            &mut self.kin,
            &mut self.mass,
            &mut self.rhs,
        );
        // da0/dx0 (NP0 x NX0, row-major; locked rows zero).
        let mut da0 = vec![0.0; NP0 * NX0];
        for j in 0..NX0 {
            let mut col: [f64; NF0] = std::array::from_fn(|k| -dres0[k * NX0 + j]);
            let mut m = m0;
            (self.spec.zero.solve)(&mut m, &mut col)
                .map_err(|_| singular("the zero-order mass matrix T_0^T M_0 T_0"))?;
            for (k, &i) in self.spec.zero.free.iter().enumerate() {
                da0[i * NX0 + j] = col[k];
            }
        }
        jac.fill(0.0);
        for i in 0..NP0 {
            jac[i * n..i * n + NX0].copy_from_slice(&dkin0[i * NX0..(i + 1) * NX0]);
            jac[(NP0 + i) * n..(NP0 + i) * n + NX0].copy_from_slice(&da0[i * NX0..(i + 1) * NX0]);
        }
        // The first-order kinematic rows: partials plus the chain through a0.
        for i in 0..NP1 {
            let row = &mut jac[(NX0 + i) * n..(NX0 + i + 1) * n];
            row.copy_from_slice(&dkin1[i * n..(i + 1) * n]);
            for k in 0..NP0 {
                let c = dkin1_a0[i * NP0 + k];
                if c != 0.0 {
                    for j in 0..NX0 {
                        row[j] += c * da0[k * NX0 + j];
                    }
                }
            }
        }
        // The first-order dynamic rows, one column at a time through the solve of M1.
        for j in 0..n {
            let mut col: [f64; NF1] = std::array::from_fn(|r| {
                let mut v = dres1[j * NF1 + r];
                if j < NX0 {
                    for k in 0..NP0 {
                        v += dres1_a0[r * NP0 + k] * da0[k * NX0 + j];
                    }
                } else {
                    for a in 0..NA {
                        v += dres1_u[r * NA + a] * du[a * NX1 + (j - NX0)];
                    }
                }
                -v
            });
            let mut m = self.mass;
            (self.spec.solve)(&mut m, &mut col)
                .map_err(|_| singular("the first-order mass matrix T^T M T"))?;
            for (k, &i) in self.spec.free.iter().enumerate() {
                jac[(NX0 + NP1 + i) * n + j] = col[k];
            }
        }
        Ok(true)
    }

    /// As the generic perturbed solution's (the same layout).
    fn attitude_angles(&self) -> Vec<(String, usize)> {
        self.reference.attitude_angles()
    }

    fn state_name(&self, i: usize) -> String {
        match i.checked_sub(NX0 + NX1) {
            Some(k) => super::law_state_name(k),
            None => self.reference.state_name(i),
        }
    }
}

impl<
        const NX0: usize,
        const NP0: usize,
        const NF0: usize,
        const NT0: usize,
        const NX1: usize,
        const NP1: usize,
        const NF1: usize,
        const NT1: usize,
        const NU: usize,
        const NA: usize,
    > SceneFactory for PerturbedSpec<NX0, NP0, NF0, NT0, NX1, NP1, NF1, NT1, NU, NA>
{
    fn name(&self) -> &'static str {
        self.zero.name
    }
    fn source(&self) -> &'static str {
        self.zero.source
    }
    fn model_text(&self) -> &'static str {
        self.zero.model_text
    }
    fn source_hash(&self) -> u64 {
        self.zero.source_hash
    }
    fn operations(&self) -> usize {
        self.operations
    }
    fn solution(&self) -> SolutionKind {
        SolutionKind::Perturbed
    }
    fn function(&self) -> &'static str {
        self.function
    }
    fn sizes(&self) -> (usize, usize, usize, usize) {
        (NX0 + NX1, NU, NA, NF1)
    }
    /// The entries of `x1` the first-order function reads (indices within `x1`).
    fn reads(&self) -> &'static [usize] {
        self.reads
    }
    fn dynamics(&'static self, model: &Model, opts: &Options) -> Result<Box<dyn Dynamics>, String> {
        Ok(Box::new(PerturbedScene::new(self, model, opts)?))
    }
    /// `x` is the whole perturbed state `[x0; x1]`; `a0` comes from the zero-order function.
    fn evaluate(&self, x: &[f64], tau: &[f64], force: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (x0, x1) = split::<NX0, NX1>(0.0, x, "the state").expect("perturbed state");
        let (_, m0, r0) = self.zero.evaluate(x0, tau, &[]);
        let mut m0: [f64; NT0] = m0.try_into().expect("zero-order triangle");
        let mut r0: [f64; NF0] = r0.try_into().expect("zero-order free velocities");
        cholesky_solve_packed_inplace(&mut m0, &mut r0).expect("zero-order mass matrix");
        let mut a0 = [0.0; NP0];
        for (k, &i) in self.zero.free.iter().enumerate() {
            a0[i] = r0[k];
        }
        let tau: [f64; NU] = tau.try_into().expect("one torque per torquer");
        if let Some(i) = self.zero.prescribed {
            a0[i] = tau[NU - 1];
        }
        let force: [f64; NA] = force.try_into().expect("one force per actuator");
        let (mut kin, mut mass, mut rhs) = ([0.0; NP1], [0.0; NT1], [0.0; NF1]);
        (self.system)(
            x0,
            &a0,
            x1,
            &tau,
            &force,
            self.params,
            &mut kin,
            &mut mass,
            &mut rhs,
        );
        (kin.to_vec(), mass.to_vec(), rhs.to_vec())
    }
    /// `x` is the whole perturbed state (`p` of `x1` is its tail).
    fn sensors(&self, x: &[f64]) -> Vec<f64> {
        sensor_values(self.sensors, self.params, NA, self.n_q, x)
    }
    fn free(&self) -> Vec<usize> {
        self.free.to_vec()
    }
    fn form(&self) -> Option<FirstOrderForm> {
        Some(self.form)
    }
}
