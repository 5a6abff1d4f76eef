//! The shooting map of a `[maneuver]`: the zero-order system (eq. 57) integrated from the
//! initial state under a candidate torque profile, and its miss of the target at the end; the
//! bang-bang profiles of given piece lengths that the design searches over.

use crate::dynamics::Dynamics;
use crate::integrate::{integrate, IntegratorKind, Settings};
use crate::model::{Maneuver, Model, Profile};
use crate::zero_order::ZeroOrder;
use nalgebra::DVector;

/// Convergence tolerance of the shooting: the largest |miss| (rad, rad/s).
pub const MISS_TOL: f64 = 1e-9;

/// A zero-order system whose torquers' profiles the shooting replaces: the generic
/// [`ZeroOrder`], or the model's generated zero-order scene (`generated::Scene`, through
/// `SceneFactory::profiled`), which evaluates the same equations (57) 15-20 times faster.
pub trait Profiled: Dynamics + Send {
    /// Replaces the profile of torquer `torquer` (index into `Model::torquers`).
    fn set_profile(&mut self, torquer: usize, profile: Profile);
    /// A copy of the system.
    fn boxed(&self) -> Box<dyn Profiled>;
}

impl Profiled for ZeroOrder {
    fn set_profile(&mut self, torquer: usize, profile: Profile) {
        ZeroOrder::set_profile(self, torquer, profile);
    }
    fn boxed(&self) -> Box<dyn Profiled> {
        Box::new(self.clone())
    }
}

/// The system a [`Shooter`] integrates.
struct Run(Box<dyn Profiled>);

impl Clone for Run {
    fn clone(&self) -> Self {
        Run(self.0.boxed())
    }
}

/// The zero-order shooting map of a model's `[maneuver]`.
#[derive(Clone)]
pub struct Shooter {
    /// The generic zero-order system: layout and torquer axes.
    sys: ZeroOrder,
    /// What the shooting integrates: `sys` itself, or the generated scene of the same model.
    run: Run,
    /// Index of the designed torquer.
    pub torquer: usize,
    /// Its limit (N m).
    pub max_torque: f64,
    pub(super) x0: DVector<f64>,
    /// `(state index, target value)` of every condition at the end.
    pub conditions: Vec<(usize, f64)>,
    /// Names of the conditions (`beam1.theta.3`, ...).
    pub names: Vec<String>,
    pub settings: Settings,
    /// Zero-order simulations run so far.
    pub runs: usize,
}

impl Shooter {
    /// The shooting map of `model`'s `[maneuver]`, or why there is none.
    pub fn new(model: &Model) -> Result<Shooter, String> {
        let m: &Maneuver = model.maneuver.as_ref().ok_or_else(|| {
            format!(
                "{}: the model has no `[maneuver]` section; add one with the target, e.g. \
                 `[maneuver]` and `[[maneuver.target]]` with `body = \"{}\"` and \
                 `theta_deg = [0.0, 0.0, 41.0]` (docs/model-format.md)",
                model.source.display(),
                model.bodies[0].name
            )
        })?;
        let max_torque = model.torquers[m.torquer]
            .max_torque
            .ok_or("the designed torquer has no max_torque")?;
        // (Validation makes every target name `theta` or `omega`.)
        if model.root_held() && m.targets.iter().any(|t| t.body == 0) {
            let why = if model.bodies[0].fixed {
                "is `fixed`: it stays at its initial attitude"
            } else {
                "turns as `[[prescribed]]` says"
            };
            return Err(format!(
                "{}: `[[maneuver.target]]` of body `{}`: the root {why}, so no torque can \
                 maneuver it; target a body that moves on its hinge instead",
                model.source.display(),
                model.bodies[0].name
            ));
        }
        let sys = ZeroOrder::new(model);
        let lay = sys.layout();
        let mut conditions = Vec::new();
        for t in &m.targets {
            if let Some(th) = t.theta {
                for k in 0..3 {
                    conditions.push((lay.theta(t.body) + k, th[k]));
                }
            }
        }
        for s in 0..model.bodies.len() {
            let target = m.targets.iter().find(|t| t.body == s);
            let omega = match (target.and_then(|t| t.omega), m.at_rest) {
                (Some(w), _) => Some(w),
                (None, true) => Some(nalgebra::Vector3::zeros()),
                (None, false) => None,
            };
            if let Some(w) = omega {
                for k in 0..3 {
                    conditions.push((lay.omega(s) + k, w[k]));
                }
            }
        }
        let names = conditions.iter().map(|c| sys.state_name(c.0)).collect();
        Ok(Shooter {
            run: Run(Box::new(sys.clone())),
            x0: ZeroOrder::initial_state(model),
            sys,
            torquer: m.torquer,
            max_torque,
            conditions,
            names,
            settings: Settings {
                // A trial far from the answer (a huge T) fails fast instead of running long.
                max_steps: 20_000,
                ..Settings::new(IntegratorKind::Dop853, 1e-12, 1e-14, 1e-3)
            },
            runs: 0,
        })
    }

    /// The shooting on `run` instead of the generic zero-order system: a system of the same
    /// model's equations (57) (the generated scene; its state must be the generic one's, which
    /// `tests/generated.rs` checks to 1e-12 at random states).
    pub fn with_run(mut self, run: Box<dyn Profiled>) -> Result<Shooter, String> {
        if run.dim() != self.sys.dim() {
            return Err(format!(
                "the zero-order system to shoot with has {} states, the model's {}",
                run.dim(),
                self.sys.dim()
            ));
        }
        self.run = Run(run);
        Ok(self)
    }

    /// The zero-order system with `profile` on the designed torquer.
    pub fn system(&self, profile: &Profile) -> Box<dyn Profiled> {
        let mut sys = self.run.0.boxed();
        sys.set_profile(self.torquer, profile.clone());
        sys
    }

    /// The initial state.
    pub fn x0(&self) -> &DVector<f64> {
        &self.x0
    }

    /// The zero-order state at `t_end` under `profile`.
    pub fn end_state(&mut self, profile: &Profile, t_end: f64) -> Result<DVector<f64>, String> {
        self.runs += 1;
        self.run.0.set_profile(self.torquer, profile.clone());
        let mut last = self.x0.clone();
        integrate(
            self.run.0.as_mut(),
            self.x0.as_slice(),
            &[0.0, t_end],
            &self.settings,
            &mut |_, x| {
                last.copy_from_slice(x);
                Ok(())
            },
        )
        .map_err(|e| e.to_string())?;
        Ok(last)
    }

    /// `x_i(T) - target_i` for every condition.
    pub fn miss(&mut self, profile: &Profile, t_end: f64) -> Result<DVector<f64>, String> {
        let x = self.end_state(profile, t_end)?;
        Ok(DVector::from_iterator(
            self.conditions.len(),
            self.conditions.iter().map(|&(i, v)| x[i] - v),
        ))
    }

    /// The response of the designed body to a short push at the limit: `M dt / omega`, the
    /// inertia it feels at the start (kg m^2), for first guesses of `T`.
    pub(super) fn felt_inertia(&mut self) -> Result<f64, String> {
        let dt = 1e-3;
        let p = Profile::Switched {
            amplitude: self.max_torque,
            switches: vec![],
            end: dt,
        };
        let x = self.end_state(&p, dt)?;
        let tq = self.sys.torquer_axis(self.torquer);
        let lay = self.sys.layout();
        let mut best = 0.0f64;
        for s in 0..lay.n_bodies {
            let w =
                nalgebra::Vector3::new(x[lay.omega(s)], x[lay.omega(s) + 1], x[lay.omega(s) + 2]);
            best = best.max(w.dot(&tq).abs());
        }
        if best > 0.0 {
            Ok(self.max_torque * dt / best)
        } else {
            Err("the designed torquer does not turn any body".into())
        }
    }

    /// The largest change of angle (rad; `rates` false) or of rate (rad/s; `rates` true) the
    /// targets ask of any body, for first guesses of `T`.
    pub(super) fn target_change(&self, rates: bool) -> f64 {
        let lay = self.sys.layout();
        self.conditions
            .iter()
            .filter(|(i, _)| (*i >= lay.n_pos()) == rates)
            .map(|&(i, v)| (v - self.x0[i]).abs())
            .fold(0.0, f64::max)
    }
}

/// A bang-bang profile of amplitude `amplitude` (its sign is that of the first piece) with the
/// given piece lengths.
pub fn switched_from_lengths(amplitude: f64, lengths: &[f64]) -> Profile {
    Profile::Switched {
        amplitude,
        switches: switch_times(lengths),
        end: lengths.iter().sum(),
    }
}

/// The projection of Levenberg-Marquardt on piece lengths (or switch times) kept in
/// `[floor, cap]`.
pub(super) fn clamped(floor: f64, cap: f64) -> impl Fn(&mut [f64]) {
    move |p: &mut [f64]| {
        for x in p.iter_mut() {
            *x = x.clamp(floor, cap);
        }
    }
}

/// The switch times (the ends of all pieces but the last) of the given piece lengths.
pub fn switch_times(lengths: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    lengths[..lengths.len().saturating_sub(1)]
        .iter()
        .map(|d| {
            acc += d;
            acc
        })
        .collect()
}
