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

mod halton;
mod levenberg_marquardt;
mod pontryagin;
mod reduced_gradient;
mod shooting;
mod singular_arc;
mod smoothing;

pub use self::levenberg_marquardt::{levenberg_marquardt, LmResult, Residual};
pub use self::pontryagin::{pmp_check, pmp_check_singular, PmpCheck, ARC_S_TOL};
pub use self::reduced_gradient::{shortest_reaching, shortest_weighted, Shortest};
pub use self::shooting::{switch_times, switched_from_lengths, Profiled, Shooter, MISS_TOL};
pub use self::singular_arc::{design_singular, min_miss_singular, ArcCheck, SingularDesign};
pub use self::smoothing::{smooth, Smooth};

use self::halton::best_starts;
use self::shooting::clamped;
use crate::model::{Model, Profile};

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
pub struct ManeuverDesign {
    /// Signed amplitude (the sign of the first piece times the limit).
    pub amplitude: f64,
    pub switches: Vec<f64>,
    pub t_final: f64,
    /// Largest |x_i(T) - target_i| of the zero-order run with the designed profile.
    pub miss: f64,
    /// The best attempt at every number of switches tried (reached or not).
    pub attempts: Vec<Attempt>,
}

impl ManeuverDesign {
    pub fn profile(&self) -> Profile {
        Profile::Switched {
            amplitude: self.amplitude,
            switches: self.switches.clone(),
            end: self.t_final,
        }
    }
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
pub fn design(model: &Model) -> Result<(ManeuverDesign, Shooter), String> {
    design_with(model, Shooter::new(model)?)
}

/// [`design`] with the given shooting map of `model` (for example on its generated zero-order
/// scene, [`Shooter::with_run`]).
pub fn design_with(
    model: &Model,
    mut shooter: Shooter,
) -> Result<(ManeuverDesign, Shooter), String> {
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
    let of = |c: &Attempt, attempts: Vec<Attempt>| ManeuverDesign {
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
    Ok((ManeuverDesign { miss, ..d }, shooter))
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
