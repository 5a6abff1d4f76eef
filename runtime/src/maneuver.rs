//! Minimum-time maneuver design for the zero-order problem (eqs. 30-58).
//!
//! The zero-order system `x_dot = f(x) + b(x) u` (eq. 57; the torque `u` of one torquer enters
//! linearly through the projected mass matrix) is steered from the model's initial state to the
//! `[maneuver]` target with `|u| <= max_torque` in the least time. By Pontryagin's principle the
//! control is bang-bang, `u = -M sign(lambda^T b)`, so the two-point boundary-value problem is a
//! shooting problem in the lengths of the pieces of a [`Profile::Switched`]:
//!
//! 1. [`Shooter`] integrates the zero-order system (DOP853, rtol 1e-12) and returns the miss
//!    `x_i(T) - target_i` of every targeted state component;
//! 2. [`design`] solves `miss = 0` for the `k + 1` piece lengths by Levenberg-Marquardt with
//!    central finite-difference sensitivities, from several starts, for `k = 1, 2, ..` switches,
//!    and keeps the shortest `T` that reaches the target;
//! 3. [`pmp_check`] verifies the result: it integrates the costates backward (the adjoint
//!    `lambda_dot = -(df/dx)^T lambda` of the zero-order equations, Jacobian by central
//!    differences) from `lambda(T) = sum nu_i grad g_i`, fixes the multipliers `nu` by
//!    `S(t_j) = 0` at the switches, and reports where the switching function `S = lambda^T b`
//!    changes sign, whether `u = -M sign S` everywhere, and how constant `H = lambda^T (f + b u)`
//!    is (normalised to -1, i.e. `lambda_0 = 1`);
//! 4. [`min_miss_at`] shows that a shorter `T` cannot reach the target: the least miss over all
//!    switch times at that `T` is positive;
//! 5. [`smooth`] redesigns a [`Profile::VersineSwitched`] of the same duration that reaches the
//!    same target (its amplitude and switch times solved for, its ramp fixed);
//! 6. where the check of step 3 shows a singular arc (`u S > 0` only where `|S|` hovers about
//!    zero), [`design_singular`] designs the bang-singular-bang profile: bang arcs around a free
//!    arc `[t_a, t_b]` on which the torque is piecewise constant on `K` cells. The cells are set
//!    to the closed-form singular control `u_sing = -lambda^T [f,[f,b]] / lambda^T [b,[f,b]]`
//!    (from `S = dS/dt = d2S/dt2 = 0`, with `dS/dt = lambda^T [f,b]` and
//!    `d2S/dt2 = lambda^T [f,[f,b]] + u lambda^T [b,[f,b]]`, Lie brackets by central
//!    differences), the durations restored and descended to the least `T`, and the two repeated
//!    to a fixed point; [`pmp_check_singular`] adds the arc's conditions (`S = 0`, `|u| < M`, the
//!    generalized Legendre-Clebsch condition `-d/du (d2S/dt2) >= 0`) and [`min_miss_singular`]
//!    the shorter times.
//!
//! Levenberg-Marquardt is written here (a dozen lines on nalgebra) rather than taken from a crate
//! because the residual is an ODE solution that can fail (a singular attitude); a failed
//! evaluation is an infinitely bad trial step, which a generic least-squares crate cannot express.

use crate::dynamics::{Dynamics, DynamicsError};
use crate::integrate::{integrate, IntegratorKind, Settings};
use crate::model::{Interpolation, Maneuver, Model, Profile};
use crate::zero_order::ZeroOrder;
use nalgebra::{DMatrix, DVector};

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
    x0: DVector<f64>,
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
    fn felt_inertia(&mut self) -> Result<f64, String> {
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
    fn target_change(&self, rates: bool) -> f64 {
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
fn clamped(floor: f64, cap: f64) -> impl Fn(&mut [f64]) {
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

/// A residual map `p -> r(p)` that may fail (an integration that stops).
pub type Residual<'a> = dyn FnMut(&[f64]) -> Result<DVector<f64>, String> + 'a;

/// What Levenberg-Marquardt reached.
#[derive(Debug, Clone)]
pub struct LmResult {
    pub p: Vec<f64>,
    /// Largest |residual| at `p`.
    pub miss: f64,
    pub iterations: usize,
}

/// Levenberg-Marquardt on `f(p) = 0` (least squares), central-difference Jacobian with steps
/// `h`, `project` keeping `p` feasible. A failed evaluation counts as an infinite residual.
pub fn levenberg_marquardt(
    f: &mut Residual<'_>,
    p0: &[f64],
    h: f64,
    project: &dyn Fn(&mut [f64]),
    max_iter: usize,
) -> Option<LmResult> {
    let n = p0.len();
    let mut p = p0.to_vec();
    project(&mut p);
    let mut r = f(&p).ok()?;
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < max_iter && r.amax() > MISS_TOL * 1e-2 {
        it += 1;
        let jac = fd_jacobian(f, &p, h)?;
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let dmax = jtj.diagonal().amax().max(1e-300);
        let mut accepted = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-9 * dmax);
            }
            let Some(dp) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial: Vec<f64> = p.iter().zip(dp.iter()).map(|(a, b)| a + b).collect();
            project(&mut trial);
            if let Ok(rt) = f(&trial) {
                let c = rt.norm_squared();
                if c < cost {
                    let step: f64 = p
                        .iter()
                        .zip(&trial)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    p = trial;
                    r = rt;
                    cost = c;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    if step < 1e-15 * (1.0 + p.iter().map(|x| x.abs()).fold(0.0, f64::max)) {
                        return Some(LmResult {
                            p,
                            miss: r.amax(),
                            iterations: it,
                        });
                    }
                    break;
                }
            }
            lambda *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    Some(LmResult {
        p,
        miss: r.amax(),
        iterations: it,
    })
}

/// Central-difference Jacobian of `f` at `p` (steps `h`); `None` if an evaluation fails.
fn fd_jacobian(f: &mut Residual<'_>, p: &[f64], h: f64) -> Option<DMatrix<f64>> {
    let mut jac: Option<DMatrix<f64>> = None;
    for j in 0..p.len() {
        let (mut a, mut b) = (p.to_vec(), p.to_vec());
        a[j] += h;
        b[j] -= h;
        let (ra, rb) = (f(&a).ok()?, f(&b).ok()?);
        let jac = jac.get_or_insert_with(|| DMatrix::zeros(ra.len(), p.len()));
        jac.set_column(j, &((ra - rb) / (2.0 * h)));
    }
    jac
}

/// What [`shortest_reaching`] reached: piece lengths on the target, their sum, and the
/// reduced gradient `|Z^T 1|` of `T` along the solutions (zero at a local minimum).
#[derive(Debug, Clone)]
pub struct Shortest {
    pub p: Vec<f64>,
    pub t_final: f64,
    pub miss: f64,
    /// Dimension of the set of solutions through `p` (parameters minus independent conditions).
    pub freedom: usize,
    pub reduced_gradient: f64,
    pub iterations: usize,
}

/// The least `T = sum p` over the piece lengths `p` that reach the target (`f(p) = 0`), from
/// `p0`: Levenberg-Marquardt restores `f = 0`; where there are more pieces than independent
/// conditions (the null space `Z` of the Jacobian, from its singular values), the
/// reduced-gradient method steps along `-Z Z^T 1` and restores, with the step length adapted,
/// until the reduced gradient vanishes (the first-order condition `1 = J^T nu`: in switch-time
/// form, Pontryagin's). `None` if `f = 0` cannot be restored from `p0`.
pub fn shortest_reaching(
    f: &mut Residual<'_>,
    p0: &[f64],
    h: f64,
    project: &dyn Fn(&mut [f64]),
    max_iter: usize,
) -> Option<Shortest> {
    shortest_weighted(f, p0, &vec![1.0; p0.len()], h, project, max_iter)
}

/// [`shortest_reaching`] with `T = w . p`: the parameters with weight 0 (the torque values of
/// a free arc) are not durations.
pub fn shortest_weighted(
    f: &mut Residual<'_>,
    p0: &[f64],
    w: &[f64],
    h: f64,
    project: &dyn Fn(&mut [f64]),
    max_iter: usize,
) -> Option<Shortest> {
    let dur = |p: &[f64]| p.iter().zip(w).map(|(a, b)| a * b).sum::<f64>();
    let wv = DVector::from_column_slice(w);
    let restore = |f: &mut Residual<'_>, p: &[f64]| {
        levenberg_marquardt(f, p, h, project, 40).filter(|r| r.miss < MISS_TOL)
    };
    let mut cur = restore(f, p0)?;
    let n = cur.p.len();
    let mut t = dur(&cur.p);
    let mut step = 0.02 * t;
    let (mut freedom, mut grad, mut it) = (0, 0.0, 0);
    while it < max_iter {
        it += 1;
        let jac = fd_jacobian(f, &cur.p, h)?;
        let eig = (jac.transpose() * &jac).symmetric_eigen();
        let top = eig.eigenvalues.amax();
        let null: Vec<usize> = (0..n)
            .filter(|&i| eig.eigenvalues[i] <= 1e-10 * top)
            .collect();
        freedom = null.len();
        // d = -Z Z^T w, the steepest descent of T among the directions that keep f = 0.
        let mut d = DVector::zeros(n);
        for &i in &null {
            let z = eig.eigenvectors.column(i);
            d -= z * z.dot(&wv);
        }
        grad = d.norm();
        if grad < 1e-9 {
            break;
        }
        let mut moved = false;
        while step > 1e-10 * t {
            let scale = step / d.amax();
            let mut trial: Vec<f64> = cur
                .p
                .iter()
                .zip(d.iter())
                .map(|(a, b)| a + scale * b)
                .collect();
            project(&mut trial);
            if let Some(r) = restore(f, &trial) {
                let tr = dur(&r.p);
                if tr < t {
                    let gain = t - tr;
                    cur = r;
                    t = tr;
                    step *= 2.0;
                    moved = gain > 1e-13 * t;
                    break;
                }
            }
            step *= 0.25;
        }
        if !moved {
            break;
        }
    }
    Some(Shortest {
        t_final: t,
        miss: cur.miss,
        p: cur.p,
        freedom,
        reduced_gradient: grad,
        iterations: it,
    })
}

/// The best attempt with a given number of switches.
#[derive(Debug, Clone)]
pub struct Attempt {
    pub switches: usize,
    /// Sign of the first piece.
    pub sign: f64,
    pub lengths: Vec<f64>,
    pub t_final: f64,
    pub miss: f64,
}

/// A designed minimum-time maneuver.
#[derive(Debug, Clone)]
pub struct Design {
    /// Signed amplitude (the sign of the first piece times the limit).
    pub amplitude: f64,
    pub switches: Vec<f64>,
    pub t_final: f64,
    /// Largest |x_i(T) - target_i| of the zero-order run with the designed profile.
    pub miss: f64,
    /// The best attempt at every number of switches tried (reached or not).
    pub attempts: Vec<Attempt>,
}

impl Design {
    pub fn profile(&self) -> Profile {
        Profile::Switched {
            amplitude: self.amplitude,
            switches: self.switches.clone(),
            end: self.t_final,
        }
    }
}

/// Point `i` of the Halton sequence in `dim` dimensions (bases 2, 3, 5, ..), in `[0, 1)^dim`:
/// well-spread deterministic starts for the shooting.
fn halton(i: usize, dim: usize) -> Vec<f64> {
    const PRIMES: [usize; 9] = [2, 3, 5, 7, 11, 13, 17, 19, 23];
    PRIMES[..dim]
        .iter()
        .map(|&b| {
            let (mut f, mut r, mut n) = (1.0, 0.0, i);
            while n > 0 {
                f /= b as f64;
                r += f * (n % b) as f64;
                n /= b;
            }
            r
        })
        .collect()
}

/// Number of samples of the start search.
const SAMPLES: usize = 1500;
/// Starts refined by Levenberg-Marquardt.
const REFINED: usize = 6;

/// The `REFINED` best of `SAMPLES` quasi-random parameter vectors by `|miss|`.
fn best_starts(
    f: &mut Residual<'_>,
    dim: usize,
    map: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Vec<Vec<f64>> {
    let mut scored: Vec<(f64, Vec<f64>)> = (1..=SAMPLES)
        .filter_map(|i| {
            let p = map(&halton(i, dim));
            f(&p).ok().map(|r| (r.norm(), p))
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    scored.into_iter().take(REFINED).map(|s| s.1).collect()
}

/// The best solution with `k` switches: piece lengths sampled quasi-randomly in
/// `[0.02, 2.5] t_guess` (both first signs), the best refined by Levenberg-Marquardt; the
/// shortest `T` among those that reach the target, else the smallest miss.
pub fn solve_switches(shooter: &mut Shooter, k: usize, t_guess: f64) -> Result<Attempt, String> {
    let mut best: Option<Attempt> = None;
    for &sign in &[1.0, -1.0] {
        let amp = sign * shooter.max_torque;
        let floor = 1e-9 * t_guess;
        let cap = 10.0 * t_guess;
        let mut f = |p: &[f64]| shooter.miss(&switched_from_lengths(amp, p), p.iter().sum());
        let map = |u: &[f64]| u.iter().map(|x| t_guess * (0.02 + 2.48 * x)).collect();
        let starts = best_starts(&mut f, k + 1, &map);
        let project = clamped(floor, cap);
        let mut found: Vec<Attempt> = Vec::new();
        for p0 in starts {
            let Some(r) = levenberg_marquardt(&mut f, &p0, 1e-6 * t_guess, &project, 60) else {
                continue;
            };
            found.push(Attempt {
                switches: k,
                sign,
                t_final: r.p.iter().sum(),
                lengths: r.p,
                miss: r.miss,
            });
        }
        // With more pieces than independent end conditions the solutions form a family: the
        // shortest one that reaches the target is descended to the least T along it.
        if let Some(a) = found
            .iter_mut()
            .filter(|a| a.miss < MISS_TOL)
            .min_by(|a, b| a.t_final.total_cmp(&b.t_final))
        {
            if let Some(r) = shortest_reaching(&mut f, &a.lengths, 1e-6 * t_guess, &project, 60) {
                a.t_final = r.t_final;
                a.lengths = r.p;
                a.miss = r.miss;
            }
        }
        for a in found {
            if better_attempt(&a, best.as_ref()) {
                best = Some(a);
            }
        }
    }
    best.ok_or_else(|| format!("no start with {k} switches could be integrated"))
}

/// Whether `a` beats `b`: reaching the target (with no piece of nearly zero length, which is a
/// solution with fewer switches) beats not reaching it; then the shorter `T`, else the smaller
/// miss.
fn better_attempt(a: &Attempt, b: Option<&Attempt>) -> bool {
    let Some(b) = b else { return true };
    let degenerate = a.lengths.iter().any(|&d| d < 1e-6 * a.t_final);
    let (ra, rb) = (a.miss < MISS_TOL && !degenerate, b.miss < MISS_TOL);
    if ra != rb {
        ra
    } else if ra {
        a.t_final < b.t_final
    } else {
        a.miss < b.miss
    }
}

/// A first guess of the maneuver time: the rigid-body answers `2 sqrt(theta J / M)` for the
/// angle and `J omega / M` for the rate, whichever is longer, with the inertia the designed body
/// feels at the start (the pieces are sampled up to 2.5 times it and capped at 10 times: a rate
/// target with no angle had a guess of 1 s, and a one-pulse answer over 10 s could not be found).
pub fn time_guess(shooter: &mut Shooter) -> Result<f64, String> {
    let j = shooter.felt_inertia()?;
    let (th, w) = (shooter.target_change(false), shooter.target_change(true));
    let t = (2.0 * (th * j / shooter.max_torque).sqrt()).max(w * j / shooter.max_torque);
    Ok(if t > 0.0 { t } else { 1.0 })
}

/// `a` with its pieces shorter than 1e-6 T taken out and the neighbours of like sign they
/// leave merged, the lengths then refined on the target: the profile with fewer switches that
/// it is in effect (a search with `k` switches can end on one, and its two switches a
/// nanosecond apart failed the design's own Pontryagin check); `a` itself where the refined
/// profile does not reach the target.
fn collapsed(shooter: &mut Shooter, a: &Attempt) -> Result<Attempt, String> {
    let keep = |d: f64| d >= 1e-6 * a.t_final;
    if a.lengths.iter().all(|&d| keep(d)) {
        return Ok(a.clone());
    }
    // (piece sign, length), the shrunk ones out, then runs of one sign summed.
    let mut pieces: Vec<(f64, f64)> = Vec::new();
    for (k, &d) in a.lengths.iter().enumerate() {
        let sign = if k % 2 == 0 { a.sign } else { -a.sign };
        if !keep(d) {
            continue;
        }
        match pieces.last_mut() {
            Some(last) if last.0 == sign => last.1 += d,
            _ => pieces.push((sign, d)),
        }
    }
    let Some(&(sign, _)) = pieces.first() else {
        return Ok(a.clone());
    };
    let lengths: Vec<f64> = pieces.iter().map(|p| p.1).collect();
    // The shrunk pieces' impulse (up to 1e-6 T of torque) moved the end state: refine the
    // collapsed lengths on the target again (a profile that then misses keeps `a`).
    let amp = sign * shooter.max_torque;
    let (floor, cap) = (1e-9 * a.t_final, 10.0 * a.t_final);
    let project = clamped(floor, cap);
    let mut f = |p: &[f64]| shooter.miss(&switched_from_lengths(amp, p), p.iter().sum());
    let Some(r) = levenberg_marquardt(&mut f, &lengths, 1e-6 * a.t_final, &project, 60) else {
        return Ok(a.clone());
    };
    if r.miss >= MISS_TOL {
        return Ok(a.clone());
    }
    Ok(Attempt {
        switches: r.p.len() - 1,
        sign,
        t_final: r.p.iter().sum(),
        lengths: r.p,
        miss: r.miss,
    })
}

/// Designs the minimum-time bang-bang maneuver of `model`'s `[maneuver]`.
pub fn design(model: &Model) -> Result<(Design, Shooter), String> {
    design_with(model, Shooter::new(model)?)
}

/// [`design`] with the given shooting map of `model` (for example on its generated zero-order
/// scene, [`Shooter::with_run`]).
pub fn design_with(model: &Model, mut shooter: Shooter) -> Result<(Design, Shooter), String> {
    let m = model
        .maneuver
        .as_ref()
        .ok_or("the model has no `[maneuver]` section")?;
    // A target the start already meets has no maneuver (the search would return a "design" of
    // a microsecond that fails its own check).
    if shooter
        .conditions
        .iter()
        .all(|&(i, v)| (shooter.x0[i] - v).abs() < MISS_TOL)
    {
        return Err(format!(
            "{}: the target of `[maneuver]` ({}) is the initial state, so there is nothing to \
             maneuver; set `theta_deg` (or `omega`) of `[[maneuver.target]]` to where the body \
             should go",
            model.source.display(),
            shooter.names.join(", ")
        ));
    }
    let t_guess = time_guess(&mut shooter)?;
    // Without `at_rest` one pulse (no switch) can be the answer (a rate to reach, or an angle
    // passed at any rate); at rest it never is (full torque to the end leaves the body moving).
    let counts: Vec<usize> = match m.switches {
        Some(k) => vec![k],
        None => (usize::from(m.at_rest)..=m.max_switches).collect(),
    };
    let mut attempts = Vec::new();
    let mut chosen: Option<Attempt> = None;
    for &k in &counts {
        let a = solve_switches(&mut shooter, k, t_guess)?;
        attempts.push(a.clone());
        let a = collapsed(&mut shooter, &a)?;
        if a.miss < MISS_TOL {
            // Not a profile whose extra pieces shrank to nothing (in effect the fewer switches
            // already chosen, and shorter only by round-off).
            let better = better_attempt(&a, chosen.as_ref());
            let stop = chosen.is_some();
            if better {
                chosen = Some(a);
            }
            // The fewest switches that reach the target, and one more to see that it is not
            // faster.
            if stop {
                break;
            }
        }
    }
    let Some(c) = chosen else {
        let best = attempts
            .iter()
            .map(|a| format!("{} switches: miss {:.3e}", a.switches, a.miss))
            .collect::<Vec<_>>()
            .join("; ");
        return Err(format!(
            "{}: no bang-bang profile with {counts:?} switches reaches the target of \
             `[maneuver]` (best: {best}); the target may not be reachable with this torquer \
             (one torquer cannot place every body, nor turn a body about another axis than its \
             own), or allow more switches with `max_switches`",
            model.source.display()
        ));
    };
    let max_torque = shooter.max_torque;
    let of = |c: &Attempt, attempts: Vec<Attempt>| Design {
        amplitude: c.sign * max_torque,
        switches: switch_times(&c.lengths),
        t_final: c.t_final,
        miss: 0.0,
        attempts,
    };
    let mut c = c;
    // Where the switching function of the best profile has the wrong sign, a short pulse of
    // the other sign shortens the maneuver (to first order in its width): insert it where
    // `u S` is largest and descend again, while switches are allowed and `T` falls.
    if m.switches.is_none() {
        while c.switches + 2 <= m.max_switches {
            let pmp = pmp_check(&shooter, &of(&c, Vec::new()), 1001)?;
            let Some(p) = with_needle(&c, &pmp) else {
                break;
            };
            let amp = c.sign * shooter.max_torque;
            let (floor, cap) = (1e-9 * t_guess, 10.0 * t_guess);
            let project = clamped(floor, cap);
            let mut f = |p: &[f64]| shooter.miss(&switched_from_lengths(amp, p), p.iter().sum());
            let Some(r) = shortest_reaching(&mut f, &p, 1e-6 * t_guess, &project, 60) else {
                break;
            };
            let a = Attempt {
                switches: c.switches + 2,
                sign: c.sign,
                t_final: r.t_final,
                lengths: r.p,
                miss: r.miss,
            };
            attempts.push(a.clone());
            if !(better_attempt(&a, Some(&c)) && a.t_final < c.t_final) {
                break;
            }
            c = a;
        }
    }
    let d = of(&c, attempts);
    let miss = shooter.miss(&d.profile(), d.t_final)?.amax();
    Ok((Design { miss, ..d }, shooter))
}

/// The piece lengths of `c` with a pulse of the other sign (1 % of `T`, at most a third of its
/// piece) centred where `pmp` finds `u S` largest (the wrong sign for `u = -M sign S`), or
/// `None` if the sign is right everywhere.
fn with_needle(c: &Attempt, pmp: &PmpCheck) -> Option<Vec<f64>> {
    let smax = pmp.s.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let profile = switched_from_lengths(c.sign, &c.lengths);
    let (at, worst) = pmp
        .t
        .iter()
        .zip(&pmp.s)
        .map(|(&t, &s)| (t, profile.value(t) * s / smax))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if worst <= 0.0 {
        return None;
    }
    let mut start = 0.0;
    let mut out = Vec::with_capacity(c.lengths.len() + 2);
    for (i, &d) in c.lengths.iter().enumerate() {
        if at > start && at < start + d && out.len() == i {
            let w = (0.01 * c.t_final).min(d / 3.0);
            let a = (at - start - 0.5 * w).clamp(0.25 * w, d - 1.25 * w);
            out.extend([a, w, d - a - w]);
        } else {
            out.push(d);
        }
        start += d;
    }
    (out.len() == c.lengths.len() + 2).then_some(out)
}

/// The least miss over the switch times of `k`-switch profiles (both first signs) of duration
/// `t_final` at the limit: `starts` and quasi-random switch times, the best refined by
/// Levenberg-Marquardt.
pub fn min_miss_at(shooter: &mut Shooter, t_final: f64, k: usize, starts: &[Vec<f64>]) -> f64 {
    let mut best = f64::INFINITY;
    let eps = 1e-9 * t_final;
    let project = |s: &mut [f64]| {
        s.sort_by(f64::total_cmp);
        let mut lo = eps;
        for x in s.iter_mut() {
            // `max` then `min`, not `clamp`: switches crowded at the end push `lo` past
            // `t_final - eps`, where `clamp` panics (a one-pulse design, `at_rest = false`).
            *x = x.max(lo).min(t_final - eps);
            lo = *x + eps;
        }
    };
    for &sign in &[1.0, -1.0] {
        let amp = sign * shooter.max_torque;
        if k == 0 {
            // One pulse: nothing to fit, its miss is the answer.
            let one = Profile::Switched {
                amplitude: amp,
                switches: vec![],
                end: t_final,
            };
            if let Ok(r) = shooter.miss(&one, t_final) {
                best = best.min(r.amax());
            }
            continue;
        }
        let mut f = |s: &[f64]| {
            shooter.miss(
                &Profile::Switched {
                    amplitude: amp,
                    switches: s.to_vec(),
                    end: t_final,
                },
                t_final,
            )
        };
        let map = |u: &[f64]| {
            let mut s: Vec<f64> = u.iter().map(|x| x * t_final).collect();
            project(&mut s);
            s
        };
        let mut all = best_starts(&mut f, k, &map);
        all.extend(starts.iter().filter(|s| s.len() == k).cloned());
        for s0 in all {
            if let Some(r) = levenberg_marquardt(&mut f, &s0, 1e-6 * t_final, &project, 60) {
                best = best.min(r.miss);
            }
        }
    }
    best
}

/// The adjoint of the zero-order system run backward: state `[x, Lambda]` in `tau = T - t`,
/// `dx/dtau = -f`, `dLambda/dtau = (df/dx)^T Lambda` (Jacobian by central differences).
struct Adjoint {
    sys: Box<dyn Profiled>,
    t_final: f64,
    n: usize,
    m: usize,
    f: Vec<f64>,
    fp: Vec<f64>,
    fm: Vec<f64>,
    xp: Vec<f64>,
    jac: DMatrix<f64>,
}

impl Adjoint {
    fn jacobian(&mut self, t: f64, x: &[f64]) -> Result<(), DynamicsError> {
        for j in 0..self.n {
            let h = 1e-7 * (1.0 + x[j].abs());
            self.xp.copy_from_slice(x);
            self.xp[j] = x[j] + h;
            self.sys.rhs(t, &self.xp, &mut self.fp)?;
            self.xp[j] = x[j] - h;
            self.sys.rhs(t, &self.xp, &mut self.fm)?;
            for i in 0..self.n {
                self.jac[(i, j)] = (self.fp[i] - self.fm[i]) / (2.0 * h);
            }
        }
        Ok(())
    }
}

impl Dynamics for Adjoint {
    fn dim(&self) -> usize {
        self.n * (1 + self.m)
    }
    fn rhs(&mut self, tau: f64, z: &[f64], dz: &mut [f64]) -> Result<(), DynamicsError> {
        let t = self.t_final - tau;
        let n = self.n;
        let x = &z[..n];
        self.sys.rhs(t, x, &mut self.f)?;
        self.jacobian(t, x)?;
        for (d, f) in dz[..n].iter_mut().zip(&self.f) {
            *d = -f;
        }
        for c in 0..self.m {
            let lam = &z[n * (1 + c)..n * (2 + c)];
            for j in 0..n {
                dz[n * (1 + c) + j] = self.jac.column(j).dot(&nalgebra::DVectorView::from(lam));
            }
        }
        Ok(())
    }
    fn begin_segment(&mut self, t_start: f64, t_end: f64) {
        self.sys
            .begin_segment(self.t_final - t_end, self.t_final - t_start);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.sys
            .breakpoints()
            .into_iter()
            .map(|b| self.t_final - b)
            .collect()
    }
}

/// Pontryagin's conditions along a designed maneuver.
#[derive(Debug, Clone)]
pub struct PmpCheck {
    /// Grid times (s), increasing, the switch times among them.
    pub t: Vec<f64>,
    /// Number of switches of the checked profile.
    pub switches_checked: usize,
    /// Switching function `S = lambda^T b` on the grid, `lambda` normalised so that `H = -1`.
    pub s: Vec<f64>,
    /// Hamiltonian part `lambda^T (f + b u)` on the grid.
    pub h: Vec<f64>,
    /// Singular values of the switching functions of the end conditions (how many independent
    /// conditions the torque sees).
    pub singular_values: Vec<f64>,
    pub rank: usize,
    /// Where `S` changes sign (linear interpolation on the grid).
    pub sign_changes: Vec<f64>,
    /// Largest distance of a designed switch from the nearest sign change (s); infinite if a
    /// switch has none.
    pub switch_offset: f64,
    /// Sign changes farther than 1 % of `T` from every switch.
    pub extra_sign_changes: usize,
    /// Grid points (off the switches) where `u S > 0`, against `u = -M sign S`.
    pub wrong_sign: usize,
    /// Largest `|H - mean H| / |mean H|` over the grid.
    pub h_spread: f64,
    /// Mean of `lambda^T (f + b u)` before normalisation, relative to its size (abnormal if ~0).
    pub h_raw: f64,
    /// Smallest `|S| / max |S|` on the grid farther than 2 % of `T` from every switch.
    pub margin: f64,
    /// The multipliers `nu` of the end conditions (in `Shooter::conditions` order, scaled as
    /// `S`): transversality, `lambda(T) = sum nu_i grad g_i`, the coordinates without a target
    /// (the outer beams' angles, `R_1`, `V_1`) with `lambda = 0` at `T`.
    pub nu: Vec<f64>,
    /// The first and last grid times where `u S > 0` (the wrong sign), if any.
    pub wrong_window: Option<(f64, f64)>,
    /// Largest `|S| / max |S|` where the sign is wrong: small when `S` only hovers about zero
    /// there, as it does where the optimum has a singular arc.
    pub wrong_peak: f64,
    /// The free arc of a bang-singular-bang design ([`pmp_check_singular`]).
    pub arc: Option<ArcCheck>,
}

/// Pontryagin's conditions on the free arc `[t_a, t_b]` of a [`SingularDesign`].
#[derive(Debug, Clone)]
pub struct ArcCheck {
    pub t_a: f64,
    pub t_b: f64,
    /// Largest `|S| / max |S|` on the arc (zero on a singular arc; the cells make it finite).
    pub s_peak: f64,
    /// Largest distance (s) of a sign change of `S` from a junction `t_a`, `t_b` within 1e-3 T
    /// of it (0 if none): such a change is the junction's, not an extra one.
    pub junction_offset: f64,
    /// Largest `|u| / M` on the arc (below 1: the torque is off the limit).
    pub u_peak: f64,
    /// The closed-form singular control `u_sing = -lambda^T [f,[f,b]] / lambda^T [b,[f,b]]`
    /// (from `S = dS/dt = d2S/dt2 = 0`, Lie brackets by central differences) at the arc's
    /// grid points, `(t, u_sing)` (N m).
    pub u_sing: Vec<(f64, f64)>,
    /// Largest `|u_k - mean of u_sing over cell k| / M`: how far the designed cells are from
    /// the closed-form singular control.
    pub u_sing_gap: f64,
    /// The mean of `u_sing` on each cell (N m).
    pub u_sing_cells: Vec<f64>,
    /// Smallest and largest `-lambda^T [b,[f,b]] = -d/du (d2S/dt2)` on the arc, relative to
    /// `max |S|` (s^-2): the generalized Legendre-Clebsch condition wants it `>= 0`.
    pub glc: (f64, f64),
}

/// `|S| / max |S|` allowed on a free arc for [`PmpCheck::holds`]: the torque there is piecewise
/// constant on cells set from the closed-form singular control, and `S` on the arc is at the
/// noise of the costates' finite differences (measured
/// 1.3e-5, 1.2e-5 and 4.9e-6 with 5, 10 and 20 cells on the three-beam maneuver, README
/// "Maneuver design"; the 4-switch bang-bang's S hovers at 2.9e-3).
pub const ARC_S_TOL: f64 = 1e-3;

impl PmpCheck {
    /// Whether the conditions hold: sign changes at the switches only (as many as there are
    /// switches, each within `tol` s of one), the sign of `u` right everywhere, `H` constant to
    /// `h_tol`; on a free arc (if any) `|S| <= ARC_S_TOL max |S|`, `|u| < M` and the generalized
    /// Legendre-Clebsch condition.
    pub fn holds(&self, tol: f64, h_tol: f64) -> bool {
        self.switch_offset <= tol
            && self.extra_sign_changes == 0
            && self.sign_changes.len() == self.switches_checked
            && self.wrong_sign == 0
            && self.h_spread <= h_tol
            && self
                .arc
                .as_ref()
                .is_none_or(|a| a.s_peak <= ARC_S_TOL && a.u_peak < 1.0 && a.glc.0 >= 0.0)
    }
}

/// Integrates the costates along `design` and checks Pontryagin's conditions on `n_grid` points.
pub fn pmp_check(shooter: &Shooter, design: &Design, n_grid: usize) -> Result<PmpCheck, String> {
    check_profile(
        shooter,
        &design.profile(),
        design.t_final,
        &design.switches,
        None,
        n_grid,
    )
}

/// [`pmp_check`] of a bang-singular-bang design: the bang arcs as there, and on the free arc
/// `S = 0`, `|u| < M`, the closed-form singular control and the generalized Legendre-Clebsch
/// condition ([`ArcCheck`]).
pub fn pmp_check_singular(
    shooter: &Shooter,
    design: &SingularDesign,
    n_grid: usize,
) -> Result<PmpCheck, String> {
    check_profile(
        shooter,
        &design.profile(),
        design.t_final,
        &design.switches(),
        Some(design),
        n_grid,
    )
}

fn check_profile(
    shooter: &Shooter,
    profile: &Profile,
    t_f: f64,
    switches: &[f64],
    arc: Option<&SingularDesign>,
    n_grid: usize,
) -> Result<PmpCheck, String> {
    let profile = profile.clone();
    let on_arc = |t: f64| arc.is_some_and(|a| t >= a.t_a && t <= a.t_b);
    // Switches and junctions: where `S` may vanish on a bang arc's edge.
    let corners: Vec<f64> = switches
        .iter()
        .copied()
        .chain(arc.iter().flat_map(|a| [a.t_a, a.t_b]))
        .collect();
    let sys = shooter.system(&profile);
    let n = sys.dim();
    let m = shooter.conditions.len();
    // The state at T, then [x(T), e_{c_1}, .., e_{c_m}].
    let mut sh = shooter.clone();
    let x_t = sh.end_state(&profile, t_f)?;
    let mut z0 = vec![0.0; n * (1 + m)];
    z0[..n].copy_from_slice(x_t.as_slice());
    for (c, &(i, _)) in shooter.conditions.iter().enumerate() {
        z0[n * (1 + c) + i] = 1.0;
    }
    let mut grid: Vec<f64> = (0..n_grid)
        .map(|i| t_f * i as f64 / (n_grid - 1) as f64)
        .chain(corners.iter().copied())
        // On a free arc, three points a cell (at 1/6, 1/2, 5/6 of it) for its means.
        .chain(arc.iter().flat_map(|a| {
            let (k, h) = (a.values.len(), (a.t_b - a.t_a) / a.values.len() as f64);
            (0..3 * k).map(move |i| a.t_a + h * (i as f64 + 0.5) / 3.0)
        }))
        .collect();
    grid.sort_by(f64::total_cmp);
    grid.dedup_by(|a, b| (*a - *b).abs() < 1e-12 * t_f);
    let taus: Vec<f64> = grid.iter().rev().map(|t| t_f - t).collect();
    let mut adj = Adjoint {
        sys,
        t_final: t_f,
        n,
        m,
        f: vec![0.0; n],
        fp: vec![0.0; n],
        fm: vec![0.0; n],
        xp: vec![0.0; n],
        jac: DMatrix::zeros(n, n),
    };
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(taus.len());
    // NOTE: fixed-step RK4, not an adaptive method: the finite-difference Jacobian carries
    // rounding noise (~1e-9 relative) that an error controller would chase with ever smaller
    // steps. 8 steps per output interval of T / (n_grid - 1).
    let settings = Settings::new(
        IntegratorKind::Rk4,
        1e-9,
        1e-11,
        t_f / (8 * (n_grid - 1)) as f64,
    );
    integrate(&mut adj, &z0, &taus, &settings, &mut |_, z| {
        out.push(z.to_vec());
        Ok(())
    })
    .map_err(|e| format!("costate integration: {e}"))?;
    out.reverse();
    // b(x) = f(x, u = 1) - f(x, u = 0) (u enters linearly), and f(x, u(t)).
    let constant = |u: f64| Profile::Table {
        t: vec![0.0, 2.0 * t_f + 1.0],
        value: vec![u, u],
        interpolation: Interpolation::Hold,
    };
    let mut one = shooter.system(&constant(1.0));
    let mut zero = shooter.system(&constant(0.0));
    let mut actual = shooter.system(&profile);
    let (mut f1, mut f0, mut fu) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let ng = grid.len();
    let mut smat = DMatrix::zeros(ng, m);
    let mut hmat = DMatrix::zeros(ng, m);
    let mut u = vec![0.0; ng];
    for (g, (&t, z)) in grid.iter().zip(&out).enumerate() {
        let x = &z[..n];
        for sys in [&mut one, &mut zero, &mut actual] {
            sys.begin_segment(t, t);
        }
        let e = |e: DynamicsError| e.to_string();
        one.rhs(t, x, &mut f1).map_err(e)?;
        zero.rhs(t, x, &mut f0).map_err(e)?;
        actual.rhs(t, x, &mut fu).map_err(e)?;
        u[g] = profile.value(t);
        for c in 0..m {
            let lam = &z[n * (1 + c)..n * (2 + c)];
            smat[(g, c)] = (0..n).map(|i| lam[i] * (f1[i] - f0[i])).sum::<f64>();
            hmat[(g, c)] = (0..n).map(|i| lam[i] * fu[i]).sum::<f64>();
        }
    }
    // The independent switching functions: the end conditions the torque can move.
    let svd = smat.clone().svd(false, true);
    let sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    let vt = svd.v_t.ok_or("SVD failed")?;
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
    let basis: Vec<usize> = order
        .iter()
        .copied()
        .filter(|&i| sv[i] > 1e-6 * smax)
        .collect();
    let rank = basis.len();
    let vr = DMatrix::from_fn(m, rank, |i, j| vt[(basis[j], i)]);
    // Multipliers: S(t_j) = 0 at every switch, the least-squares null vector.
    let at: Vec<usize> = switches
        .iter()
        .map(|s| {
            grid.iter()
                .position(|t| (t - s).abs() < 1e-12 * t_f)
                .unwrap_or(0)
        })
        .collect();
    let psi = &smat * &vr;
    let gm = DMatrix::from_fn(at.len(), rank, |i, j| psi[(at[i], j)] / smax);
    let eig = (gm.transpose() * &gm).symmetric_eigen();
    let kmin = (0..rank)
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
        .ok_or("no switching function")?;
    let nu = &vr * eig.eigenvectors.column(kmin);
    let mut s: Vec<f64> = (&smat * &nu).iter().copied().collect();
    let mut h: Vec<f64> = (&hmat * &nu).iter().copied().collect();
    let hmean = h.iter().sum::<f64>() / ng as f64;
    let hscale = h.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-300);
    let k = -1.0 / hmean;
    for v in s.iter_mut().chain(h.iter_mut()) {
        *v *= k;
    }
    let h_spread = h.iter().map(|x| (x + 1.0).abs()).fold(0.0, f64::max);
    let is_switch = |g: usize| at.contains(&g);
    let keep: Vec<usize> = (0..ng)
        .filter(|&g| !is_switch(g) && !on_arc(grid[g]))
        .collect();
    let mut sign_changes = Vec::new();
    for w in keep.windows(2) {
        let (a, b) = (w[0], w[1]);
        // Not across the free arc: S is zero on it, and its sides may have either sign.
        if arc.is_some_and(|c| grid[a] < c.t_a && grid[b] > c.t_b) {
            continue;
        }
        if s[a] == 0.0 || s[a] * s[b] < 0.0 {
            let r = grid[a] + (grid[b] - grid[a]) * s[a] / (s[a] - s[b]);
            sign_changes.push(r);
        }
    }
    // A sign change within 1e-3 T of a junction of the free arc (the tolerance `flexmb design`
    // gives the switches) is the junction's: `S` leaves zero there, and the junction is placed
    // to that accuracy. The grid points between them are not counted as the wrong sign.
    let junction_tol = 1e-3 * t_f;
    let mut junction_offset = 0.0f64;
    let mut near_junction: Vec<(f64, f64)> = Vec::new();
    if let Some(a) = arc {
        sign_changes.retain(|&r| {
            for j in [a.t_a, a.t_b] {
                if (r - j).abs() <= junction_tol {
                    junction_offset = junction_offset.max((r - j).abs());
                    near_junction.push((r.min(j), r.max(j)));
                    return false;
                }
            }
            true
        });
    }
    let switch_offset = switches
        .iter()
        .map(|sw| {
            sign_changes
                .iter()
                .map(|r| (r - sw).abs())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    let extra = sign_changes
        .iter()
        .filter(|r| switches.iter().all(|sw| (*r - sw).abs() > 0.01 * t_f))
        .count();
    let wrong: Vec<usize> = keep
        .iter()
        .copied()
        .filter(|&g| u[g] * s[g] > 0.0)
        .filter(|&g| {
            !near_junction
                .iter()
                .any(|&(lo, hi)| grid[g] >= lo - 1e-12 && grid[g] <= hi + 1e-12)
        })
        .collect();
    let wrong_sign = wrong.len();
    let smax_n = s.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let wrong_window = wrong
        .first()
        .map(|&a| (grid[a], grid[*wrong.last().unwrap_or(&a)]));
    let wrong_peak = wrong
        .iter()
        .map(|&g| s[g].abs() / smax_n)
        .fold(0.0, f64::max);
    let margin = (0..ng)
        .filter(|&g| !on_arc(grid[g]) && corners.iter().all(|sw| (grid[g] - sw).abs() > 0.02 * t_f))
        .map(|g| s[g].abs() / smax_n)
        .fold(f64::INFINITY, f64::min);
    let arc_check = match arc {
        Some(a) => Some(
            arc_check(shooter, a, &grid, &out, &s, &u, &nu, k, smax_n, n, m).map(|c| ArcCheck {
                junction_offset,
                ..c
            })?,
        ),
        None => None,
    };
    Ok(PmpCheck {
        arc: arc_check,
        t: grid,
        switches_checked: switches.len(),
        s,
        h,
        singular_values: order.iter().map(|&i| sv[i]).collect(),
        rank,
        sign_changes,
        switch_offset,
        extra_sign_changes: extra,
        wrong_sign,
        h_spread,
        h_raw: hmean.abs() / hscale,
        margin,
        nu: nu.iter().map(|v| v * k).collect(),
        wrong_window,
        wrong_peak,
    })
}

/// A bang-singular-bang maneuver: arcs at the limit before and after a free arc `[t_a, t_b]`
/// on which the torque is piecewise constant on `K` equal cells, inside the limits. Where the
/// minimum-time optimum has a singular arc (`S = lambda^T b = 0` on an interval), no bang-bang
/// profile meets Pontryagin's sign condition; this one does, to a tolerance that shrinks with
/// the cells (README "Maneuver design").
#[derive(Debug, Clone)]
pub struct SingularDesign {
    /// The torque limit (N m).
    pub max_torque: f64,
    /// Sign of the first bang arc; the arcs before the free arc alternate from it.
    pub sign: f64,
    /// Lengths of the bang arcs before the free arc (s).
    pub before: Vec<f64>,
    pub t_a: f64,
    pub t_b: f64,
    /// Torque on the cells of `[t_a, t_b]` (N m).
    pub values: Vec<f64>,
    /// Sign of the first bang arc after the free arc; they alternate from it.
    pub after_sign: f64,
    /// Lengths of the bang arcs after the free arc (s).
    pub after: Vec<f64>,
    pub t_final: f64,
    /// Largest |x_i(T) - target_i|.
    pub miss: f64,
    /// Reduced gradient of `T` at the end of the descent (zero at a minimum).
    pub reduced_gradient: f64,
}

impl SingularDesign {
    /// The parameters `[before.., t_b - t_a, after.., u_k / M..]`.
    fn params(&self) -> Vec<f64> {
        let mut p = self.before.clone();
        p.push(self.t_b - self.t_a);
        p.extend(&self.after);
        p.extend(self.values.iter().map(|u| u / self.max_torque));
        p
    }

    /// The design with parameters `p` (as [`SingularDesign::params`]).
    fn with_params(&self, p: &[f64]) -> SingularDesign {
        let (m, r) = (self.before.len(), self.after.len());
        let before = p[..m].to_vec();
        let t_a: f64 = before.iter().sum();
        let t_b = t_a + p[m];
        let after = p[m + 1..m + 1 + r].to_vec();
        SingularDesign {
            before,
            t_a,
            t_b,
            t_final: t_b + after.iter().sum::<f64>(),
            after,
            values: p[m + 1 + r..].iter().map(|v| v * self.max_torque).collect(),
            ..self.clone()
        }
    }

    /// The switch times of the bang arcs (not the junctions `t_a`, `t_b`).
    pub fn switches(&self) -> Vec<f64> {
        let mut out = switch_times(&self.before);
        out.extend(switch_times(&self.after).iter().map(|s| s + self.t_b));
        out
    }

    /// The profile: a `table` with `hold` interpolation (the bang arcs and the cells are its
    /// pieces), 0 after `T`.
    pub fn profile(&self) -> Profile {
        let mut t = vec![0.0];
        let mut value = Vec::new();
        let mut acc = 0.0;
        for (i, d) in self.before.iter().enumerate() {
            value.push(self.sign * self.max_torque * if i % 2 == 0 { 1.0 } else { -1.0 });
            acc += d;
            t.push(acc);
        }
        let k = self.values.len();
        for (i, &u) in self.values.iter().enumerate() {
            value.push(u);
            t.push(if i + 1 == k {
                self.t_b
            } else {
                self.t_a + (self.t_b - self.t_a) * (i + 1) as f64 / k as f64
            });
        }
        let mut acc = self.t_b;
        for (i, d) in self.after.iter().enumerate() {
            value.push(self.after_sign * self.max_torque * if i % 2 == 0 { 1.0 } else { -1.0 });
            acc += d;
            t.push(acc);
        }
        // The value at T itself (the profile is 0 after).
        value.push(*value.last().unwrap_or(&0.0));
        Profile::Table {
            t,
            value,
            interpolation: Interpolation::Hold,
        }
    }

    /// The same profile on `2 K` cells (each cell split in two).
    fn refined(&self) -> SingularDesign {
        SingularDesign {
            values: self.values.iter().flat_map(|&u| [u, u]).collect(),
            ..self.clone()
        }
    }
}

/// The bang-singular-bang designs that follow from the bang-bang `bang` whose check `pmp`
/// shows the signature of a singular arc (`u S > 0` only where `|S|` hovers near zero, in
/// `pmp.wrong_window`): the free arc starts as that window (widened by 5 % on each side), its
/// cells as the means of the bang-bang torque on them, the bang arcs as the bang-bang's outside
/// it; then `T` is descended along the solutions that reach the target (as the bang-bang
/// design, [`shortest_weighted`]), for `cells[0]` cells, then from that answer with each cell
/// split, `cells[1]`, and so on (each a power-of-two multiple of the one before). One design
/// per entry of `cells`; `Err` if there is no wrong-sign window or a descent cannot reach the
/// target.
pub fn design_singular(
    shooter: &mut Shooter,
    bang: &Design,
    pmp: &PmpCheck,
    cells: &[usize],
) -> Result<Vec<SingularDesign>, String> {
    let (wa, wb) = pmp
        .wrong_window
        .ok_or("the bang-bang design meets the sign condition; there is no singular arc")?;
    let t_f = bang.t_final;
    let pad = 0.05 * (wb - wa);
    let (t_a, t_b) = ((wa - pad).max(0.0), (wb + pad).min(t_f));
    let profile = bang.profile();
    let ends = |lo: f64, hi: f64| -> Vec<f64> {
        let mut e = vec![lo];
        e.extend(bang.switches.iter().copied().filter(|&s| s > lo && s < hi));
        e.push(hi);
        e.windows(2).map(|w| w[1] - w[0]).collect()
    };
    let before = ends(0.0, t_a);
    let after = ends(t_b, t_f);
    let k0 = *cells.first().ok_or("no cell count")?;
    // Mean of the bang-bang torque on each cell (midpoint rule on 200 points a cell: the
    // starting guess only).
    let h = (t_b - t_a) / k0 as f64;
    let values = (0..k0)
        .map(|c| {
            (0..200)
                .map(|i| profile.value(t_a + h * (c as f64 + (i as f64 + 0.5) / 200.0)))
                .sum::<f64>()
                / 200.0
        })
        .collect();
    let mut cur = SingularDesign {
        max_torque: shooter.max_torque,
        sign: bang.amplitude.signum(),
        before,
        t_a,
        t_b,
        values,
        after_sign: profile.value(0.5 * (t_b + t_f)).signum(),
        after,
        t_final: t_f,
        miss: f64::INFINITY,
        reduced_gradient: f64::INFINITY,
    };
    let mut out = Vec::new();
    for &k in cells {
        while cur.values.len() < k {
            cur = cur.refined();
        }
        if cur.values.len() != k {
            return Err(format!(
                "cell counts {cells:?}: each must be a power-of-two multiple of the one before"
            ));
        }
        let mut t_prev = f64::INFINITY;
        for _ in 0..SINGULAR_ITER {
            cur = shortest_durations(shooter, &cur)?;
            // The torque on the cells from the costates: the closed-form singular control,
            // its mean on each cell (within the limits). 401 grid points: 3 200 RK4 steps of the
            // costates, 3 more points a cell on the arc.
            let check = pmp_check_singular(shooter, &cur, 401)?;
            let arc = check.arc.as_ref().ok_or("no arc check")?;
            let moved = cur
                .values
                .iter()
                .zip(&arc.u_sing_cells)
                .map(|(a, b)| (a - b.clamp(-cur.max_torque, cur.max_torque)).abs())
                .fold(0.0, f64::max);
            for (v, u) in cur.values.iter_mut().zip(&arc.u_sing_cells) {
                *v = u.clamp(-cur.max_torque, cur.max_torque);
            }
            // Converged: the cells move by less than 1e-5 of the limit, or T by less than 1e-11 of
            // itself (the noise of the costates' finite differences is ~1e-6 of the limit).
            let done = moved < 1e-5 * cur.max_torque || (t_prev - cur.t_final).abs() < 1e-11 * t_f;
            t_prev = cur.t_final;
            if done {
                break;
            }
        }
        cur = shortest_durations(shooter, &cur)?;
        out.push(cur.clone());
    }
    Ok(out)
}

/// The least miss of bang-singular-bang profiles of `design`'s structure (as many bang arcs,
/// cells) of duration `t_final`: Levenberg-Marquardt over the durations (the last bang arc takes
/// the rest of `t_final`) and the cell torques (within the limits), from `design` scaled to
/// `t_final`.
pub fn min_miss_singular(shooter: &mut Shooter, design: &SingularDesign, t_final: f64) -> f64 {
    let scale = t_final / design.t_final;
    let all = design.params();
    let nd = design.before.len() + 1 + design.after.len();
    let mut p0: Vec<f64> = all[..nd - 1].iter().map(|x| x * scale).collect();
    p0.extend(&all[nd..]);
    let rebuild = |p: &[f64]| -> Option<SingularDesign> {
        let used: f64 = p[..nd - 1].iter().sum();
        let last = t_final - used;
        if last <= 0.0 {
            return None;
        }
        let mut q = p[..nd - 1].to_vec();
        q.push(last);
        q.extend(&p[nd - 1..]);
        Some(design.with_params(&q))
    };
    let project = |p: &mut [f64]| {
        for (i, x) in p.iter_mut().enumerate() {
            *x = if i < nd - 1 {
                x.clamp(1e-9 * t_final, t_final)
            } else {
                x.clamp(-1.0, 1.0)
            };
        }
    };
    let mut f = |p: &[f64]| match rebuild(p) {
        Some(d) => shooter.miss(&d.profile(), t_final),
        None => Err("the pieces are longer than T".to_string()),
    };
    levenberg_marquardt(&mut f, &p0, 1e-6 * t_final, &project, 60).map_or(f64::INFINITY, |r| r.miss)
}

/// Rounds of [`design_singular`]: cells from the singular control, then durations.
const SINGULAR_ITER: usize = 12;

/// `design` with its cell torques fixed and its durations (bang arcs and free arc) restored to
/// the target and descended to the least `T` ([`shortest_reaching`]).
fn shortest_durations(
    shooter: &mut Shooter,
    design: &SingularDesign,
) -> Result<SingularDesign, String> {
    let t_f = design.t_final;
    let (floor, cap) = (1e-9 * t_f, 10.0 * t_f);
    let nd = design.before.len() + 1 + design.after.len();
    let project = clamped(floor, cap);
    let all = design.params();
    let values = all[nd..].to_vec();
    let mut f = |p: &[f64]| {
        let mut q = p.to_vec();
        q.extend(&values);
        let d = design.with_params(&q);
        shooter.miss(&d.profile(), d.t_final)
    };
    let r = shortest_reaching(&mut f, &all[..nd], 1e-6 * t_f, &project, 60).ok_or_else(|| {
        format!(
            "the bang-singular-bang profile with {} cells does not reach the target",
            design.values.len()
        )
    })?;
    let mut q = r.p.clone();
    q.extend(&values);
    let mut d = SingularDesign {
        reduced_gradient: r.reduced_gradient,
        ..design.with_params(&q)
    };
    d.miss = shooter.miss(&d.profile(), d.t_final)?.amax();
    Ok(d)
}

/// Lie brackets of the zero-order fields at `x` (time `t`): `f = x_dot(u = 0)`,
/// `b = x_dot(u = 1) - f`; returns `([f,b], [f,[f,b]], [b,[f,b]])` with
/// `[X,Y] = DY X - DX Y`, directional derivatives by central differences. Along a trajectory
/// `dS/dt = lambda^T [f,b]` and `d2S/dt2 = lambda^T [f,[f,b]] + u lambda^T [b,[f,b]]`.
struct Brackets<'a> {
    zero: &'a mut dyn Profiled,
    one: &'a mut dyn Profiled,
    t: f64,
    n: usize,
}

/// A vector field of the bracket computation, evaluated on the brackets' own state.
type VectorField<'a, 'b> =
    dyn FnMut(&mut Brackets<'b>, &[f64]) -> Result<DVector<f64>, DynamicsError> + 'a;

impl<'s> Brackets<'s> {
    fn f(&mut self, x: &[f64]) -> Result<DVector<f64>, DynamicsError> {
        let mut d = vec![0.0; self.n];
        self.zero.rhs(self.t, x, &mut d)?;
        Ok(DVector::from_vec(d))
    }
    fn b(&mut self, x: &[f64]) -> Result<DVector<f64>, DynamicsError> {
        let mut d = vec![0.0; self.n];
        self.one.rhs(self.t, x, &mut d)?;
        Ok(DVector::from_vec(d) - self.f(x)?)
    }
    /// `(W(x + h V) - W(x - h V)) / 2h`, `h |V|_inf = delta (1 + |x|_inf)`.
    fn along(
        &mut self,
        w: &mut VectorField<'_, 's>,
        x: &[f64],
        v: &DVector<f64>,
        delta: f64,
    ) -> Result<DVector<f64>, DynamicsError> {
        let xs = DVector::from_column_slice(x);
        let h = delta * (1.0 + xs.amax()) / v.amax().max(1e-300);
        let a = w(self, (&xs + v * h).as_slice())?;
        let b = w(self, (&xs - v * h).as_slice())?;
        Ok((a - b) / (2.0 * h))
    }
    /// `[f,b]` at `x`.
    fn fb(&mut self, x: &[f64]) -> Result<DVector<f64>, DynamicsError> {
        const D: f64 = 1e-5;
        let (f, b) = (self.f(x)?, self.b(x)?);
        let db_f = self.along(&mut |s, y| s.b(y), x, &f, D)?;
        let df_b = self.along(&mut |s, y| s.f(y), x, &b, D)?;
        Ok(db_f - df_b)
    }
    fn all(&mut self, x: &[f64]) -> Result<[DVector<f64>; 3], DynamicsError> {
        const D: f64 = 1e-4;
        let (f, b, g) = (self.f(x)?, self.b(x)?, self.fb(x)?);
        let dg_f = self.along(&mut |s, y| s.fb(y), x, &f, D)?;
        let dg_b = self.along(&mut |s, y| s.fb(y), x, &b, D)?;
        let df_g = self.along(&mut |s, y| s.f(y), x, &g, D)?;
        let db_g = self.along(&mut |s, y| s.b(y), x, &g, D)?;
        Ok([g, dg_f - df_g, dg_b - db_g])
    }
}

/// The free-arc part of [`check_profile`]: `S`, `u`, the singular control and the generalized
/// Legendre-Clebsch condition on the grid points of `[t_a, t_b]`.
#[allow(clippy::too_many_arguments)]
fn arc_check(
    shooter: &Shooter,
    a: &SingularDesign,
    grid: &[f64],
    out: &[Vec<f64>],
    s: &[f64],
    u: &[f64],
    nu: &DVector<f64>,
    scale: f64,
    smax: f64,
    n: usize,
    m: usize,
) -> Result<ArcCheck, String> {
    let constant = |u: f64| Profile::Table {
        t: vec![0.0, 2.0 * a.t_final + 1.0],
        value: vec![u, u],
        interpolation: Interpolation::Hold,
    };
    let mut one = shooter.system(&constant(1.0));
    let mut zero = shooter.system(&constant(0.0));
    let inside: Vec<usize> = (0..grid.len())
        .filter(|&g| grid[g] > a.t_a && grid[g] < a.t_b)
        .collect();
    let s_peak = inside
        .iter()
        .map(|&g| s[g].abs() / smax)
        .fold(0.0, f64::max);
    let u_peak = inside
        .iter()
        .map(|&g| u[g].abs() / a.max_torque)
        .fold(0.0, f64::max);
    let mut u_sing = Vec::new();
    let (mut glc_lo, mut glc_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &g in &inside {
        let t = grid[g];
        let z = &out[g];
        let mut lam = DVector::zeros(n);
        for c in 0..m {
            lam += DVector::from_column_slice(&z[n * (1 + c)..n * (2 + c)]) * (nu[c] * scale);
        }
        zero.begin_segment(t, t);
        one.begin_segment(t, t);
        let mut br = Brackets {
            zero: zero.as_mut(),
            one: one.as_mut(),
            t,
            n,
        };
        let [_, ffb, bfb] = br.all(&z[..n]).map_err(|e| e.to_string())?;
        let (c0, c1) = (lam.dot(&ffb), lam.dot(&bfb));
        u_sing.push((t, -c0 / c1));
        glc_lo = glc_lo.min(-c1 / smax);
        glc_hi = glc_hi.max(-c1 / smax);
    }
    let k = a.values.len();
    let h = (a.t_b - a.t_a) / k as f64;
    let mut u_sing_gap = 0.0f64;
    let mut u_sing_cells = Vec::with_capacity(k);
    for (c, &uc) in a.values.iter().enumerate() {
        let lo = a.t_a + h * c as f64;
        let pts: Vec<f64> = u_sing
            .iter()
            .filter(|(t, _)| *t >= lo && *t < lo + h)
            .map(|p| p.1)
            .collect();
        let mean = if pts.is_empty() {
            uc
        } else {
            pts.iter().sum::<f64>() / pts.len() as f64
        };
        u_sing_gap = u_sing_gap.max((uc - mean).abs() / a.max_torque);
        u_sing_cells.push(mean);
    }
    Ok(ArcCheck {
        junction_offset: 0.0,
        t_a: a.t_a,
        t_b: a.t_b,
        s_peak,
        u_peak,
        u_sing,
        u_sing_gap,
        u_sing_cells,
        glc: (glc_lo, glc_hi),
    })
}

/// A smoothed maneuver of the same duration.
#[derive(Debug, Clone)]
pub struct Smooth {
    pub profile: Profile,
    /// Largest |torque| of the smooth profile over the limit (> 1: the same time needs more).
    pub peak_over_limit: f64,
    pub miss: f64,
}

/// A [`Profile::VersineSwitched`] of the same duration and number of switches as `design`
/// that reaches the same target: its ramp is fixed at `ramp_fraction` of the shortest bang-bang
/// piece (at most 1/2), its amplitude and switch times are solved for (Levenberg-Marquardt, as
/// the design); if that fails the fraction is halved, down to 1/8; `Err` if none reaches the
/// target.
pub fn smooth(
    shooter: &mut Shooter,
    design: &Design,
    ramp_fraction: f64,
) -> Result<Smooth, String> {
    let t_f = design.t_final;
    let ends: Vec<f64> = std::iter::once(0.0)
        .chain(design.switches.iter().copied())
        .chain(std::iter::once(t_f))
        .collect();
    let shortest = ends
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let mut frac = ramp_fraction.min(0.5);
    let k = design.switches.len();
    while frac >= 0.125 {
        let ramp = frac * shortest;
        let mut p0 = vec![design.amplitude * 1.3];
        p0.extend(design.switches.iter().copied());
        let make = |p: &[f64]| Profile::VersineSwitched {
            amplitude: p[0],
            switches: p[1..].to_vec(),
            end: t_f,
            ramp,
        };
        let mut f = |p: &[f64]| shooter.miss(&make(p), t_f);
        let project = |p: &mut [f64]| {
            let s = &mut p[1..];
            s.sort_by(f64::total_cmp);
            let mut lo = 2.0 * ramp;
            for (i, x) in s.iter_mut().enumerate() {
                let hi = t_f - 2.0 * ramp * (k - i) as f64;
                *x = x.clamp(lo, hi);
                lo = *x + 2.0 * ramp;
            }
        };
        if let Some(r) = levenberg_marquardt(&mut f, &p0, 1e-6 * t_f, &project, 80) {
            if r.miss < MISS_TOL {
                let profile = make(&r.p);
                let miss = shooter.miss(&profile, t_f)?.amax();
                return Ok(Smooth {
                    peak_over_limit: r.p[0].abs() / shooter.max_torque,
                    profile,
                    miss,
                });
            }
        }
        frac *= 0.5;
    }
    Err(format!(
        "no versine profile of {t_f} s with {k} switches reaches the target"
    ))
}

#[cfg(test)]
mod tests {
    use super::{collapsed, Attempt, Shooter, MISS_TOL};
    use crate::model::Model;

    /// A piece that shrank to nothing goes, and the pieces of like sign it separated merge: the
    /// profile keeps its torque history but not the two switches a nanosecond apart.
    #[test]
    fn a_shrunk_piece_is_taken_out_and_its_neighbours_merged() {
        let model = Model::from_str(
            r#"
[simulation]
t_end = 10.0
output_step = 0.1
[[body]]
name = "block"
kind = "rigid"
mass = 3.0
inertia_diag = [2.0, 3.0, 4.0]
[[torquer]]
name = "wheel"
body = "block"
axis = [0.0, 0.0, 1.0]
max_torque = 2.0
profile = { kind = "bang_bang", amplitude = 1.0, switch = 1.0, end = 2.0 }
[maneuver]
at_rest = false
[[maneuver.target]]
body = "block"
omega = [0.0, 0.0, 1.0]
"#,
            "collapse.toml",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let mut shooter = Shooter::new(&model).unwrap_or_else(|e| panic!("{e}"));
        let attempt = |sign: f64, lengths: Vec<f64>| Attempt {
            switches: lengths.len() - 1,
            sign,
            t_final: lengths.iter().sum(),
            lengths,
            miss: 1.0,
        };
        // + 1 s, - 1 ns, + 1 s: one pulse of 2 s (J omega / M = 4 * 1 / 2 = 2 s: on target).
        let c = collapsed(&mut shooter, &attempt(1.0, vec![1.0, 1e-9, 1.0])).unwrap();
        assert_eq!((c.switches, c.sign), (0, 1.0));
        assert!((c.lengths[0] - 2.0).abs() < 1e-8, "{c:?}");
        assert!(c.miss < MISS_TOL, "{c:?}");
        // A sliver of 1.5 us (under 1e-6 T = 2 us) on a profile on target: taken out, the rest
        // merged would end at 2 + 1.5e-6 s, 7.5e-7 rad/s past the target; refined, 2 s again.
        let c = collapsed(&mut shooter, &attempt(1.0, vec![1.0, 1.5e-6, 1.0 + 1.5e-6])).unwrap();
        assert_eq!((c.switches, c.sign), (0, 1.0));
        assert!((c.lengths[0] - 2.0).abs() < 1e-8, "{c:?}");
        assert!(c.miss < MISS_TOL, "{c:?}");
        // A shrunk first piece: the sign of the profile is its second piece's (- 0.5 s, then
        // + 2.5 s ends at 1 rad/s).
        let c = collapsed(&mut shooter, &attempt(1.0, vec![1e-9, 0.5, 2.5])).unwrap();
        assert_eq!((c.switches, c.sign), (1, -1.0), "{c:?}");
        assert!(c.miss < MISS_TOL, "{c:?}");
        let net = c.lengths[1] - c.lengths[0];
        assert!((net - 2.0).abs() < 1e-8, "{c:?}");
        // Nothing shrunk: unchanged, its miss too.
        let a = attempt(1.0, vec![1.0, 0.5]);
        let c = collapsed(&mut shooter, &a).unwrap();
        assert_eq!((c.lengths, c.miss), (a.lengths, a.miss));
    }
}
