//! Time integration of any [`Dynamics`]: classical RK4 (fixed step), Dormand-Prince 5(4) (adaptive,
//! with its 4th-order dense output), DOP853 (adaptive 8th order, 7th-order dense output) and, for
//! stiff scenes, TR-BDF2 (implicit, L-stable, adaptive 2nd order with Newton iterations),
//! ESDIRK4 (Kennedy & Carpenter's ESDIRK4(3)6L[2]SA: implicit, L-stable, adaptive 4th order) and
//! ETDRK4 (Cox & Matthews' exponential integrator, fixed step: the linear part at the start is
//! integrated exactly). RK4 and ETDRK4 share one fixed-step driver (`fixed.rs`).
//!
//! Hand-written rather than taken from an ODE crate because the same steppers must later run on
//! fixed-size, heap-free generated scenes (`no_std`), step on slices, stop exactly at the
//! breakpoints of piecewise inputs (a step never straddles a torque switch) and report the
//! statistics the error reports need. `runtime/benches/` compares them with another crate ([integrators.md](../../docs/integrators.md)).

mod adaptive;
mod dop853;
mod dp45;
mod esdirk4;
mod etdrk4;
mod fixed;
mod newton;
mod rk4;
mod stepper;
mod trbdf2;

use crate::dynamics::{Dynamics, DynamicsError, Seconds};
use crate::kinematics::{GIMBAL_LOCK_COS, GIMBAL_LOCK_FIX};
pub use crate::limits::{
    check_output_points, rtol_too_small, short, Refusal, MAX_OUTPUT_POINTS, MIN_RTOL,
};
pub use crate::model::IntegratorKind;
use std::fmt;
pub use stepper::FixedStepper;

/// Integrator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub method: IntegratorKind,
    /// Relative tolerance (adaptive methods).
    pub rtol: f64,
    /// Absolute tolerance (adaptive methods).
    pub atol: f64,
    /// Step (fixed-step methods), s.
    pub dt: f64,
    /// Largest step of adaptive methods, s (default: unbounded).
    pub h_max: f64,
    /// Give up after this many steps.
    pub max_steps: usize,
    /// ETDRK4 only: form its linear part `L` again every this many steps, at the step's start
    /// (0, the default: once, at the start of the run). See `etdrk4`'s module documentation.
    pub relinearize: usize,
}

impl Settings {
    /// The default of `max_steps`: a run gives up after this many steps
    /// ([`crate::limits::MAX_STEPS`]).
    pub const MAX_STEPS: usize = crate::limits::MAX_STEPS;

    /// The error scale of one component: `atol + rtol * max(|a|, |b|)`.
    #[inline]
    pub fn scale(&self, a: f64, b: f64) -> f64 {
        self.atol + self.rtol * a.abs().max(b.abs())
    }

    pub fn new(method: IntegratorKind, rtol: f64, atol: f64, dt: f64) -> Settings {
        Settings {
            method,
            rtol,
            atol,
            dt,
            h_max: f64::INFINITY,
            max_steps: Settings::MAX_STEPS,
            relinearize: 0,
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (adaptive methods).
    pub rejected: usize,
    /// Right-hand-side evaluations (including those of finite-difference Jacobians).
    pub rhs_evals: usize,
    /// Jacobians formed (implicit methods, and ETDRK4, whose linear part is one; by the system
    /// or by finite differences).
    pub jacobian_evals: usize,
    /// LU factorizations of the Newton iteration matrix (implicit methods).
    pub lu_factorizations: usize,
    /// How the last Jacobian was formed (implicit methods and ETDRK4; `None` when none was).
    pub jacobian: Option<crate::dynamics::JacobianKind>,
    /// Largest normalized local error estimate of an accepted step (`<= 1` by construction;
    /// adaptive methods only).
    pub max_error_estimate: Option<f64>,
    /// Where an explicit adaptive method (DP45, DOP853) found the problem stiff for it: the end
    /// of the 15th accepted step at its stability limit with no 6 in a row off it in between,
    /// Hairer's test (`h |lambda| > 3.25` for DP45, `> 6.1` for DOP853, with
    /// `lambda` estimated from the step's last two stages). From there the step size is set by
    /// stability, not by the error estimate, and the stiffest components can be wrong by far more
    /// than the tolerance without that estimate seeing it; an implicit method (TR-BDF2, ESDIRK4)
    /// is the one to use. `None`: not found stiff (or an implicit or fixed-step method).
    pub stiff_at: Option<f64>,
    /// Smallest and largest accepted step (s).
    pub h_min: f64,
    pub h_max: f64,
}

impl Stats {
    fn record_step(&mut self, h: f64) {
        self.steps += 1;
        if self.steps == 1 {
            self.h_min = h;
            self.h_max = h;
        } else {
            self.h_min = self.h_min.min(h);
            self.h_max = self.h_max.max(h);
        }
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq)]
pub enum IntegrateError {
    /// The right-hand side could not be evaluated (e.g. a singular attitude).
    Dynamics(DynamicsError),
    /// A state component became NaN or infinite.
    NonFinite {
        t: f64,
        component: String,
        value: f64,
    },
    /// The adaptive step fell below what double precision can resolve: `method` ran, and
    /// `component` is the state that changes fastest over its error scale (in the last step
    /// tried, else by the rate at the point).
    StepTooSmall {
        t: f64,
        h: f64,
        method: IntegratorKind,
        component: Option<String>,
    },
    /// More than `max_steps` steps.
    TooManySteps { t: f64, steps: usize },
    /// The output callback asked to stop.
    OnOutput(String),
    /// Bad settings (non-positive step or tolerance, a bad output grid).
    Settings(String),
}

impl IntegrateError {
    /// When the run stopped (s), where the error knows.
    pub fn time(&self) -> Option<f64> {
        match self {
            IntegrateError::Dynamics(e) => Some(e.t),
            IntegrateError::NonFinite { t, .. }
            | IntegrateError::StepTooSmall { t, .. }
            | IntegrateError::TooManySteps { t, .. } => Some(*t),
            IntegrateError::OnOutput(_) | IntegrateError::Settings(_) => None,
        }
    }
}

impl fmt::Display for IntegrateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IntegrateError::Dynamics(e) => write!(f, "{e}"),
            IntegrateError::NonFinite {
                t,
                component,
                value,
            } => write!(
                f,
                "at t = {} s: state `{component}` became {value}; the run diverged \
                 (reduce --dt or --rtol, or check the model's data)",
                Seconds(*t)
            ),
            IntegrateError::StepTooSmall {
                t,
                h,
                method,
                component,
            } => {
                write!(
                    f,
                    "at t = {} s: {}'s step size fell to {h:.3e} s, below what double \
                     precision resolves",
                    Seconds(*t),
                    method.name()
                )?;
                if let Some(c) = component {
                    write!(
                        f,
                        " (the state that changes fastest over its error scale: `{c}`)"
                    )?;
                }
                if method.is_implicit() {
                    write!(
                        f,
                        "; the solution is probably blowing up (check the model's data and \
                         the torques), or its Newton iterations fail at every step size"
                    )
                } else {
                    write!(
                        f,
                        "; the solution is probably blowing up (check the model's data and \
                         the torques) or the problem is too stiff for an explicit method \
                         (try --integrator esdirk4, or etdrk4 with a --dt)"
                    )
                }
            }
            IntegrateError::TooManySteps { t, steps } => {
                write!(f, "at t = {} s: gave up after {steps} steps", Seconds(*t))
            }
            IntegrateError::OnOutput(m) => write!(f, "{m}"),
            IntegrateError::Settings(m) => write!(f, "integrator settings: {m}"),
        }
    }
}

impl std::error::Error for IntegrateError {}

impl From<DynamicsError> for IntegrateError {
    fn from(e: DynamicsError) -> Self {
        IntegrateError::Dynamics(e)
    }
}

/// Callback at every output time with the state there.
pub type OnOutput<'a> = dyn FnMut(f64, &[f64]) -> Result<(), String> + 'a;

/// Integrates `sys` from `t_out[0]` with state `x0`, calling `observer(t, x)` at every time of
/// the increasing grid `t_out` (the first included). Steps end at every breakpoint of `sys`.
pub fn integrate<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    settings: &Settings,
    observer: &mut OnOutput<'_>,
) -> Result<Stats, IntegrateError> {
    if t_out.is_empty() {
        return Err(IntegrateError::Settings("the output grid is empty".into()));
    }
    if t_out.windows(2).any(|w| w[1] <= w[0]) || t_out.iter().any(|t| !t.is_finite()) {
        return Err(IntegrateError::Settings(
            "output times must increase strictly".into(),
        ));
    }
    if x0.len() != sys.dim() {
        return Err(IntegrateError::Settings(format!(
            "initial state has {} components, the system {}",
            x0.len(),
            sys.dim()
        )));
    }
    let span = t_out[t_out.len() - 1] - t_out[0];
    match settings.method {
        m if m.is_fixed_step() && !(settings.dt > 0.0 && settings.dt.is_finite()) => {
            return Err(IntegrateError::Settings(format!(
                "the step dt must be positive, got {}",
                settings.dt
            )))
        }
        // Refused before the first step, not after `max_steps` of them (a `--dt 1e-300` ran
        // 50 million RK4 steps, 20 s, before it said so).
        m if m.is_fixed_step() && span / settings.dt > settings.max_steps as f64 => {
            return Err(IntegrateError::Settings(format!(
                "a fixed step dt = {:e} s over this run's {} s is {:.3e} steps, more than \
                 the cap of {} steps; use a longer step, of at least {:.3e} s",
                settings.dt,
                short(span),
                span / settings.dt,
                settings.max_steps,
                span / settings.max_steps as f64
            )))
        }
        IntegratorKind::Dp45
        | IntegratorKind::Dop853
        | IntegratorKind::TrBdf2
        | IntegratorKind::Esdirk4
            if !(settings.rtol > 0.0 && settings.atol > 0.0 && settings.rtol.is_finite()) =>
        {
            return Err(IntegrateError::Settings(format!(
                "tolerances must be positive, got rtol = {}, atol = {}",
                settings.rtol, settings.atol
            )))
        }
        IntegratorKind::Dp45
        | IntegratorKind::Dop853
        | IntegratorKind::TrBdf2
        | IntegratorKind::Esdirk4
            if settings.rtol < MIN_RTOL =>
        {
            return Err(IntegrateError::Settings(
                rtol_too_small(settings.rtol).to_string(),
            ))
        }
        _ => {}
    }
    check_finite(sys, t_out[0], x0)?;
    observer(t_out[0], x0).map_err(IntegrateError::OnOutput)?;
    let angles = sys.attitude_angles();
    if angles.is_empty() {
        return run_method(sys, x0, t_out, settings, observer);
    }
    // A theta_2 on the two sides of +-90 deg at two output samples: a step stepped over the
    // singularity of eq. (81) that the right-hand side reports only where it is evaluated.
    let mut last: Vec<f64> = angles.iter().map(|&(_, i)| x0[i]).collect();
    let mut t_last = t_out[0];
    let mut crossed: Option<DynamicsError> = None;
    let result = {
        let mut checked = |t: f64, x: &[f64]| -> Result<(), String> {
            for (k, (name, i)) in angles.iter().enumerate() {
                let (a, b) = (last[k], x[*i]);
                let across = a.cos().is_sign_positive() != b.cos().is_sign_positive();
                if across || b.cos().abs() < GIMBAL_LOCK_COS {
                    let what = if across {
                        format!(
                            "went from {a:.6} rad at t = {} s to {b:.6} rad at t = {} s, across \
                             +-90 deg (the steps stepped over it)",
                            Seconds(t_last),
                            Seconds(t)
                        )
                    } else {
                        format!("= {b:.6} rad at t = {} s is at +-90 deg", Seconds(t))
                    };
                    crossed = Some(DynamicsError {
                        t,
                        message: format!("body `{name}`: theta.2 {what}, {GIMBAL_LOCK_FIX}"),
                    });
                    return Err(String::new());
                }
                last[k] = b;
            }
            t_last = t;
            observer(t, x)
        };
        run_method(sys, x0, t_out, settings, &mut checked)
    };
    match (result, crossed) {
        (Err(IntegrateError::OnOutput(_)), Some(e)) => Err(IntegrateError::Dynamics(e)),
        (result, _) => result,
    }
}

/// [`integrate`] after its checks and the first output sample: the steps of
/// `settings.method`.
fn run_method<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    settings: &Settings,
    observer: &mut OnOutput<'_>,
) -> Result<Stats, IntegrateError> {
    let (t0, t_end) = (t_out[0], t_out[t_out.len() - 1]);
    // Segment ends: the breakpoints strictly inside the run, then the end.
    let mut stops: Vec<f64> = sys
        .breakpoints()
        .into_iter()
        .filter(|&b| b > t0 && b < t_end)
        .collect();
    stops.sort_by(f64::total_cmp);
    stops.dedup();
    stops.push(t_end);
    match settings.method {
        IntegratorKind::Rk4 => rk4::run(sys, x0, t_out, &stops, settings, observer),
        IntegratorKind::Etdrk4 => etdrk4::run(sys, x0, t_out, &stops, settings, observer),
        IntegratorKind::Dp45 => {
            adaptive::run::<dp45::Dp45, D>(sys, x0, t_out, &stops, settings, observer)
        }
        IntegratorKind::Dop853 => {
            adaptive::run::<dop853::Dop853, D>(sys, x0, t_out, &stops, settings, observer)
        }
        IntegratorKind::TrBdf2 => {
            adaptive::run::<trbdf2::TrBdf2, D>(sys, x0, t_out, &stops, settings, observer)
        }
        IntegratorKind::Esdirk4 => {
            adaptive::run::<esdirk4::Esdirk4, D>(sys, x0, t_out, &stops, settings, observer)
        }
    }
}

/// Fails with the name of the first non-finite component.
pub(crate) fn check_finite<D: Dynamics + ?Sized>(
    sys: &D,
    t: f64,
    x: &[f64],
) -> Result<(), IntegrateError> {
    match x.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(IntegrateError::NonFinite {
            t,
            component: sys.state_name(i),
            value: x[i],
        }),
    }
}

/// An evenly spaced output grid `0, dt, 2dt, ..., t_end` (the last point is `t_end` exactly).
pub fn output_grid(t_end: f64, dt: f64) -> Vec<f64> {
    let n = (t_end / dt - 1e-9).ceil().max(1.0) as usize;
    let mut v: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
    v.push(t_end);
    v
}
