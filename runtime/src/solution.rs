//! What every solution (zero order, perturbed, full nonlinear) gives its users: a [`Dynamics`]
//! to integrate and, for any state, a [`BodySnapshot`] of every body in the same physical terms,
//! so that output, plots and comparisons are written once.

use crate::dynamics::Dynamics;
use crate::model::Model;
pub use crate::output::{tip_points, BodySnapshot, Snapshots};
use crate::zero_order::ZeroOrder;
use nalgebra::{DVector, Vector3};

/// The zero-order solution as an observable (no elastic coordinates).
#[derive(Debug, Clone)]
pub struct ZeroOrderObserver {
    pub sys: ZeroOrder,
    pub tips: Vec<Vector3<f64>>,
}

impl Snapshots for ZeroOrderObserver {
    fn snapshot(&self, x: &[f64]) -> Vec<BodySnapshot> {
        self.sys
            .body_states(x)
            .iter()
            .zip(&self.tips)
            .map(|(b, tip)| BodySnapshot {
                r: b.r,
                theta: b.theta,
                v: b.v,
                omega: b.omega,
                q: Vec::new(),
                p: Vec::new(),
                c: b.c,
                tip: b.r + b.c.transpose() * tip,
            })
            .collect()
    }
}

/// Which solution of the paper to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolutionKind {
    /// The zero-order (rigid-body maneuver) problem, eqs. (30)-(58).
    Zero,
    /// Zero- plus first-order (eqs. 30-79), integrated together; totals are reported.
    Perturbed,
    /// The full nonlinear model, eqs. (18)-(28).
    Nonlinear,
}

/// The name the command line gives it (`--solution zero|perturbed|nonlinear`).
impl std::fmt::Display for SolutionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SolutionKind::Zero => "zero",
            SolutionKind::Perturbed => "perturbed",
            SolutionKind::Nonlinear => "nonlinear",
        })
    }
}

impl SolutionKind {
    /// The solution of that name (`zero`, `perturbed`, `nonlinear`: its `Display`).
    pub fn from_name(name: &str) -> Option<SolutionKind> {
        [
            SolutionKind::Zero,
            SolutionKind::Perturbed,
            SolutionKind::Nonlinear,
        ]
        .into_iter()
        .find(|k| k.to_string() == name)
    }
}

/// A ready-to-integrate solution of a model.
pub struct Solution {
    pub kind: SolutionKind,
    pub dynamics: Box<dyn Dynamics>,
    pub observer: Box<dyn Snapshots>,
    pub x0: DVector<f64>,
    /// Whether the out-of-plane coordinates are held at zero (see [`Model::is_planar`]).
    pub planar: bool,
}

/// Options that change a solution without changing the model file.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Overrides `[control].enabled`.
    pub control: Option<bool>,
    /// Multiplies every torquer profile.
    pub torque_scale: f64,
    /// Overrides `[simulation] first_order` (the first-order synthesis of a perturbed run).
    pub first_order: Option<crate::model::FirstOrderForm>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            control: None,
            torque_scale: 1.0,
            first_order: None,
        }
    }
}

impl Solution {
    /// [`Solution::try_new`]; a model whose LQR cannot be designed runs with its actuators off,
    /// and says so on stderr.
    pub fn new(model: &Model, kind: SolutionKind, opts: &Options) -> Solution {
        match Solution::try_new(model, kind, opts) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("warning: {e}; the actuators are off");
                let mut m = model.clone();
                m.control.enabled = false;
                m.control.law = crate::model::ControlLaw::None;
                Solution::build(&m, kind, opts)
            }
        }
    }

    /// The solution of `kind`; with `[control] law = "lqr"` (and the control on) the LQR is
    /// designed first (`crate::control::lqr`), which fails with the time and the reason.
    pub fn try_new(
        model: &Model,
        kind: SolutionKind,
        opts: &Options,
    ) -> Result<Solution, crate::dynamics::DynamicsError> {
        let mut sol = Solution::build(model, kind, opts);
        let on = opts.control.unwrap_or(model.control.enabled);
        if model.control.law != crate::model::ControlLaw::Lqr || !on {
            return Ok(sol);
        }
        let m = Solution::prepared(model, opts);
        let form = opts.first_order.unwrap_or(model.simulation.first_order);
        let (law, designed_on) = actuator_law(&m, kind, form)?;
        match kind {
            SolutionKind::Zero => {}
            SolutionKind::Perturbed => {
                let mut fo =
                    designed_on.unwrap_or_else(|| crate::first_order::FirstOrder::new(&m, form));
                fo.law = law;
                sol.x0 = fo.initial_state(&m);
                sol.observer = Box::new(fo.clone());
                sol.dynamics = Box::new(fo);
            }
            SolutionKind::Nonlinear => {
                let mut nl = crate::nonlinear::Nonlinear::new(&m);
                nl.law = law;
                sol.x0 = nl.initial_state(&m);
                sol.observer = Box::new(nl.clone());
                sol.dynamics = Box::new(nl);
            }
        }
        Ok(sol)
    }

    /// The model with the options applied (control switch, torque scale).
    pub fn prepared(model: &Model, opts: &Options) -> Model {
        let mut model = model.clone();
        if let Some(on) = opts.control {
            model.control.enabled = on;
        }
        for t in &mut model.torquers {
            if opts.torque_scale != 1.0 {
                t.profile = t.profile.scaled(opts.torque_scale);
            }
        }
        model
    }

    fn build(model: &Model, kind: SolutionKind, opts: &Options) -> Solution {
        let model = Solution::prepared(model, opts);
        let planar = model.is_planar();
        match kind {
            SolutionKind::Zero => {
                let sys = ZeroOrder::new(&model);
                let x0 = ZeroOrder::initial_state(&model);
                Solution {
                    kind,
                    observer: Box::new(ZeroOrderObserver {
                        sys: sys.clone(),
                        tips: tip_points(&model),
                    }),
                    dynamics: Box::new(sys),
                    x0,
                    planar: false,
                }
            }
            SolutionKind::Perturbed => {
                let form = opts.first_order.unwrap_or(model.simulation.first_order);
                let sys = crate::first_order::FirstOrder::new(&model, form);
                let x0 = sys.initial_state(&model);
                Solution {
                    kind,
                    observer: Box::new(sys.clone()),
                    dynamics: Box::new(sys),
                    x0,
                    planar,
                }
            }
            SolutionKind::Nonlinear => {
                let sys = crate::nonlinear::Nonlinear::new(&model);
                let x0 = sys.initial_state(&model);
                Solution {
                    kind,
                    observer: Box::new(sys.clone()),
                    dynamics: Box::new(sys),
                    x0,
                    planar,
                }
            }
        }
    }
}

/// The actuators' control law of solution `kind` of `model` (options already applied, see
/// [`Solution::prepared`]), shared by the generic and the generated paths: the direct velocity
/// feedback of eq. (87) ([`Feedback`], inactive when the control is off or the law is none);
/// with `[control] law = "lqr"` and the control on, the time-varying LQR designed on the
/// first-order form `form` (`crate::control::lqr::design`; on the first-order state for the perturbed
/// solution, on the nonlinear state for the nonlinear one), returned with the [`FirstOrder`] it
/// was designed on. The zero-order solution has no actuators: its law is the inactive feedback.
/// A design is made once per process and model (`designs`): the next solution of the same model
/// gets the same law.
///
/// [`Feedback`]: crate::law::Feedback
/// [`FirstOrder`]: crate::first_order::FirstOrder
pub fn actuator_law(
    model: &Model,
    kind: SolutionKind,
    form: crate::model::FirstOrderForm,
) -> Result<LawAndForm, crate::dynamics::DynamicsError> {
    let feedback = || std::sync::Arc::new(crate::law::Feedback::from_model(model));
    let inputs = model.inputs.as_ref();
    if model.control.law != crate::model::ControlLaw::Lqr
        || !model.control.enabled
        || kind == SolutionKind::Zero
    {
        return Ok((crate::law::with_inputs(feedback(), inputs), None));
    }
    let (law, designed_on) =
        designs::get_or_design(model, kind, form, || design_law(model, kind, form))?;
    Ok((crate::law::with_inputs(law, inputs), designed_on))
}

/// The designs of [`actuator_law`] already made in this process. An LQR design integrates
/// Riccati equations over the horizon (seconds); a run that builds several solutions of one model
/// (both paths, a tolerance sweep, control on and off) would repeat the same design. The design
/// is a pure function of the (prepared) model, the solution and the form, so it is kept under
/// that key: the model's `Debug` text, which prints every value (f64 round-trip exact). The
/// last [`designs::KEPT`] designs are kept; the lock is not held while designing.
mod designs {
    use super::{LawAndForm, SolutionKind};
    use crate::model::{FirstOrderForm, Model};
    use std::sync::Mutex;

    pub(super) const KEPT: usize = 8;

    type Entry = (String, SolutionKind, FirstOrderForm, LawAndForm);
    static DESIGNS: Mutex<Vec<Entry>> = Mutex::new(Vec::new());

    pub(super) fn get_or_design(
        model: &Model,
        kind: SolutionKind,
        form: FirstOrderForm,
        design: impl FnOnce() -> Result<LawAndForm, crate::dynamics::DynamicsError>,
    ) -> Result<LawAndForm, crate::dynamics::DynamicsError> {
        let key = format!("{model:?}");
        let found = |v: &Vec<Entry>| {
            v.iter()
                .find(|(k, s, f, _)| *k == key && *s == kind && *f == form)
                .map(|(.., d)| d.clone())
        };
        // A poisoned lock (a panic while it was held) holds nothing wrong: the list is only
        // pushed to and trimmed, so its entries are whole.
        if let Some(d) = found(&DESIGNS.lock().unwrap_or_else(|p| p.into_inner())) {
            return Ok(d);
        }
        let d = design()?;
        let mut v = DESIGNS.lock().unwrap_or_else(|p| p.into_inner());
        if found(&v).is_none() {
            if v.len() == KEPT {
                v.remove(0);
            }
            v.push((key, kind, form, d.clone()));
        }
        Ok(d)
    }
}

/// A law and the first-order system it was designed on ([`actuator_law`]).
type LawAndForm = (
    std::sync::Arc<dyn crate::law::ActuatorLaw>,
    Option<crate::first_order::FirstOrder>,
);

/// The LQR design behind [`actuator_law`] (uncached).
fn design_law(
    model: &Model,
    kind: SolutionKind,
    form: crate::model::FirstOrderForm,
) -> Result<LawAndForm, crate::dynamics::DynamicsError> {
    let mut fo = crate::first_order::FirstOrder::new(model, form);
    let design = crate::control::lqr::design(&mut fo, model)?;
    if let Some(obs) = model.lqr.as_ref().and_then(|l| l.observer.as_ref()) {
        let law = output_feedback(model, kind, &mut fo, &design, obs)?;
        return Ok((law, Some(fo)));
    }
    let law: std::sync::Arc<dyn crate::law::ActuatorLaw> = match kind {
        SolutionKind::Nonlinear => std::sync::Arc::new(design.nonlinear_law(&mut fo)?),
        _ => std::sync::Arc::new(design.law),
    };
    Ok((law, Some(fo)))
}

/// `[control.observer]`: the LQR of `design` on a Kalman-Bucy estimate
/// (`crate::control::observer::OutputFeedback`), for the perturbed or the nonlinear solution. The initial
/// estimate is the model's initial first-order state (its initial elastic coordinates and
/// rates) with `initial_error` added to every elastic coordinate.
pub fn output_feedback(
    model: &Model,
    kind: SolutionKind,
    fo: &mut crate::first_order::FirstOrder,
    design: &crate::control::lqr::Design,
    obs: &crate::model::ObserverSettings,
) -> Result<std::sync::Arc<dyn crate::law::ActuatorLaw>, crate::dynamics::DynamicsError> {
    let w = crate::control::observer::ObserverWeights::from_settings(obs);
    let n_x = design.law.n_x;
    let z = fo.initial_state(model);
    let mut x_hat0 = z.rows(z.len() - n_x, n_x).into_owned();
    let nq = fo.nl.layout.n_q_total();
    for k in 0..nq {
        x_hat0[n_x / 2 - nq + k] += obs.initial_error;
    }
    Ok(match kind {
        SolutionKind::Nonlinear => {
            std::sync::Arc::new(design.nonlinear_output_feedback(fo, &w, x_hat0)?)
        }
        _ => std::sync::Arc::new(design.output_feedback(fo, &w, x_hat0)?),
    })
}
