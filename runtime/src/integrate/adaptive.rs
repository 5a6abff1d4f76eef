//! The adaptive driver shared by the embedded Runge-Kutta pairs (DP45, DOP853, TR-BDF2, ESDIRK4): step-size
//! control, segments between breakpoints (a step never straddles an input switch), dense output
//! on the output grid, statistics and the stop conditions.

use super::{check_finite, IntegrateError, OnOutput, Settings, Stats};
use crate::dynamics::Dynamics;

/// One embedded pair with a continuous extension, as the driver uses it.
pub(super) trait Pair {
    /// Order of the propagated solution (for the initial step guess).
    const ORDER: i32;
    /// Exponent of the controller, `1 / (q + 1)` with `q` the order of the error estimate.
    const EXPONENT: f64;
    /// Largest growth of the step after an accepted step.
    const MAX_GROWTH: f64;
    /// Smallest shrink factor after an accepted step.
    const MIN_SHRINK: f64;

    fn new(n: usize, s: &Settings) -> Self;
    /// The slot of the first stage `f(t, x)` (first same as last).
    fn k0(&mut self) -> &mut [f64];
    /// A step of size `h` from `(t, x)` with the first stage given: the new state into
    /// [`Pair::y1`] and `f(t + h, y1)` into the last stage. Returns the right-hand sides used.
    fn step<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError>;
    fn y1(&self) -> &[f64];
    /// The normalized error estimate of the last step (accept when `<= 1`).
    fn error(&self, h: f64, x: &[f64], s: &Settings) -> f64;
    /// The normalized error estimate of the last step's continuous extension, for a step with an
    /// output time inside it (0 for the methods whose [`Pair::error`] already covers it).
    fn dense_error(&self) -> f64 {
        0.0
    }
    /// Builds the continuous extension of the last step; returns the extra right-hand sides.
    fn prepare_dense<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError>;
    /// The continuous extension at `theta = (t_out - t) / h`, into `out`.
    fn dense(&self, theta: f64, x: &[f64], out: &mut [f64]);
    /// After an accepted step: the last stage becomes the first.
    fn accept(&mut self);
    /// The step to attempt when the controller asks for `h` (implicit methods may keep the step
    /// their iteration matrix was factored for).
    fn propose(&self, h: f64) -> f64 {
        h
    }
    /// Hairer's stiffness test (Hairer & Wanner, "Solving ODEs II", Sec. IV.2, automatic
    /// stiffness detection; as in their codes DOPRI5 and DOP853): `h |lambda|` estimated from the
    /// last step as
    /// `h ||f(t + h, y1) - f(t + h, Y)|| / ||y1 - Y||`, with `Y` the last stage's state at
    /// `c = 1`; exact, `h |lambda|`, for `x' = lambda x`. Called after an accepted step, before
    /// [`Pair::prepare_dense`]. `None` for the implicit methods (A-stable: no such limit).
    fn stiffness(&self, _h: f64) -> Option<f64> {
        None
    }
    /// The `h |lambda|` of the method's stability limit that [`Pair::stiffness`] is compared
    /// with (Hairer's: 3.25 for DOPRI5, 6.1 for DOP853).
    const STIFF_BOUND: f64 = f64::INFINITY;
    /// The `h rho` (`rho` the Jacobian's spectral radius) below which a mark of Hairer's test
    /// is set aside ([`SpectralRadius`]): under the radius of the largest half disk
    /// `{|z| < r, Re z <= 0}` inside the method's stability region, so that every eigenvalue is
    /// inside it. 0: every mark stands (DP45, whose region leaves the imaginary axis at
    /// `|z| = 1`: an undamped mode is weakly unstable there at any `h |lambda|` above that, so
    /// no size of `h rho` clears it).
    const STIFF_CONFIRM: f64 = 0.0;
    /// Jacobians formed so far (implicit methods).
    fn jacobian_evals(&self) -> usize {
        0
    }
    /// LU factorizations so far (implicit methods).
    fn lu_factorizations(&self) -> usize {
        0
    }
    /// How the last Jacobian was formed (implicit methods).
    fn jacobian_kind(&self) -> Option<crate::dynamics::JacobianKind> {
        None
    }
}

/// `sqrt(mean((v_i / (atol + rtol max(|y0_i|, |y1_i|)))^2))`.
pub(super) fn rms_norm(v: &[f64], y0: &[f64], y1: &[f64], s: &Settings) -> f64 {
    let mut acc = 0.0;
    for i in 0..v.len() {
        acc += (v[i] / s.scale(y0[i], y1[i])).powi(2);
    }
    (acc / v.len().max(1) as f64).sqrt()
}

/// The counters of Hairer's stiffness test (`IASTI`, `NONSTI` of DOPRI5 / DOP853): accepted steps
/// at the stability limit, reset after 6 in a row off it. Unlike Hairer's codes (whose default
/// `NSTIFF` tests every 1000th step until a first hit) every accepted step is tested, the
/// counters run on across segments (a step cut short at a segment's end counts as off the
/// limit), and a step whose two states coincide is not counted either way.
#[derive(Debug, Default)]
pub(super) struct StiffnessTest {
    at_limit: usize,
    off_limit: usize,
    /// The largest step among those at the limit since the last reset (what [`SpectralRadius`]
    /// checks: the controller hovers about the limit, so the marking step may be a short one).
    h_max: f64,
}

impl StiffnessTest {
    /// One accepted step, at the limit or not; `true` on the 15th at the limit since the last
    /// reset (the run is stiff from there).
    #[cfg(test)]
    pub(super) fn observe(&mut self, at_limit: bool) -> bool {
        self.observe_step(at_limit, 0.0)
    }

    /// [`StiffnessTest::observe`] of a step of size `h`.
    pub(super) fn observe_step(&mut self, at_limit: bool, h: f64) -> bool {
        if at_limit {
            self.off_limit = 0;
            self.at_limit += 1;
            self.h_max = self.h_max.max(h.abs());
            self.at_limit == 15
        } else {
            self.off_limit += 1;
            if self.off_limit == 6 {
                self.at_limit = 0;
                self.h_max = 0.0;
            }
            false
        }
    }
}

/// The check of a mark of [`StiffnessTest`]: Hairer's estimate is `||J d|| / ||d||` in the one
/// direction `d` in which two states of the step differ, which is at most the Jacobian's largest
/// singular value but can exceed its spectral radius several times where the state mixes units
/// and the Jacobian is far from normal (kinematic rows of unit size beside `M^-1 K`). On the
/// three-beam perturbed solution at rtol 1e-4 DOP853 was marked stiff at t = 0.42 s with steps
/// of at most 7.5 ms, where the Jacobian's eigenvalues are imaginary and at most 316 rad/s in
/// modulus: `h |lambda| <= 2.4`, inside DOP853's stability region (it reaches 5.9 on the
/// imaginary axis); the warning sent the user to TR-BDF2 and ESDIRK4, which take more steps there.
/// So a mark stands only where `h rho`, `rho` the spectral radius, is at least
/// [`Pair::STIFF_CONFIRM`] (DOP853: 0.8 x 6.1 = 4.88; its region holds the half disk of radius
/// 5.97, computed from its tableau; DP45 keeps every mark). `rho` is estimated by power
/// iteration on directional differences `(f(y + e v) - f(y)) / e` ([`RADIUS_ROUNDS`] right-hand
/// sides; the geometric mean of the growth over the second half, exact for a complex pair whose
/// growth alternates), and an estimate serves the marks of the next twentieth of the run.
struct SpectralRadius {
    /// The last estimate and its time.
    last: Option<(f64, f64)>,
    /// How long an estimate serves.
    serves: f64,
}

/// Right-hand sides of one estimate of the spectral radius.
const RADIUS_ROUNDS: usize = 64;

impl SpectralRadius {
    fn new(t_out: &[f64]) -> SpectralRadius {
        let span = t_out[t_out.len() - 1] - t_out[0];
        SpectralRadius {
            last: None,
            serves: span.abs() / 20.0,
        }
    }

    /// Whether the mark at `(t, y)`, largest step at the limit `h`, stands against `confirm`
    /// ([`Pair::STIFF_CONFIRM`]; 0: always). A failed estimate (a perturbed state the model
    /// refuses) keeps Hairer's verdict.
    fn confirms<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        y: &[f64],
        h: f64,
        confirm: f64,
        stats: &mut Stats,
    ) -> bool {
        if confirm <= 0.0 {
            return true;
        }
        let rho = match self.last {
            Some((at, rho)) if (t - at).abs() <= self.serves => rho,
            _ => match spectral_radius(sys, t, y, stats) {
                Some(rho) => {
                    self.last = Some((t, rho));
                    rho
                }
                None => return true,
            },
        };
        h.abs() * rho >= confirm
    }
}

/// The spectral radius of `df/dy` at `(t, y)` by power iteration on directional differences
/// (see [`SpectralRadius`]); `None` where a right-hand side fails or is not finite.
fn spectral_radius<D: Dynamics + ?Sized>(
    sys: &mut D,
    t: f64,
    y: &[f64],
    stats: &mut Stats,
) -> Option<f64> {
    let n = y.len();
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (mut f0, mut fp) = (vec![0.0; n], vec![0.0; n]);
    sys.rhs(t, y, &mut f0).ok()?;
    stats.rhs_evals += 1;
    // A start with a share of every direction (no fixed pattern an eigenvector could miss).
    let mut v: Vec<f64> = (0..n)
        .map(|i| ((i as f64 + 1.0) * 0.618_033_988_749_895).fract() - 0.5)
        .collect();
    let v_norm = norm(&v);
    v.iter_mut().for_each(|x| *x /= v_norm);
    let e = 1e-7 * (1.0 + norm(y));
    let mut yp = vec![0.0; n];
    let mut log_growth = 0.0;
    for round in 0..RADIUS_ROUNDS {
        for i in 0..n {
            yp[i] = y[i] + e * v[i];
        }
        sys.rhs(t, &yp, &mut fp).ok()?;
        stats.rhs_evals += 1;
        for i in 0..n {
            v[i] = (fp[i] - f0[i]) / e;
        }
        let g = norm(&v);
        if !g.is_finite() {
            return None;
        }
        if g == 0.0 {
            return Some(0.0);
        }
        v.iter_mut().for_each(|x| *x /= g);
        if round >= RADIUS_ROUNDS / 2 {
            log_growth += g.ln();
        }
    }
    Some((log_growth / (RADIUS_ROUNDS / 2) as f64).exp())
}

/// `h ||f1 - f_stage|| / ||y1 - y_stage||` (Euclidean norms), the estimate of
/// [`Pair::stiffness`]; `None` where the two states coincide.
pub(super) fn h_lambda(
    h: f64,
    f1: &[f64],
    f_stage: &[f64],
    y1: &[f64],
    y_stage: &[f64],
) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..y1.len() {
        num += (f1[i] - f_stage[i]).powi(2);
        den += (y1[i] - y_stage[i]).powi(2);
    }
    (den > 0.0).then(|| h.abs() * (num / den).sqrt())
}

/// Initial step (Hairer's `hinit`) from `f0 = f(t, x)`.
#[allow(clippy::too_many_arguments)]
fn initial_step<D: Dynamics + ?Sized>(
    sys: &mut D,
    t: f64,
    x: &[f64],
    f0: &[f64],
    order: i32,
    s: &Settings,
    h_max: f64,
    stats: &mut Stats,
) -> Result<f64, IntegrateError> {
    let d0 = rms_norm(x, x, x, s);
    let d1 = rms_norm(f0, x, x, s);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
    .min(h_max);
    let x1: Vec<f64> = x.iter().zip(f0).map(|(xi, fi)| xi + h0 * fi).collect();
    let mut f1 = vec![0.0; x.len()];
    sys.rhs(t + h0, &x1, &mut f1)?;
    stats.rhs_evals += 1;
    for (a, b) in f1.iter_mut().zip(f0) {
        *a -= b;
    }
    let d2 = rms_norm(&f1, x, x, s) / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / (order as f64 + 1.0))
    };
    Ok((100.0 * h0).min(h1).min(h_max))
}

/// The component that changed most over its error scale from `x` to `y` (a non-finite one
/// first): what a collapsed step names; `None` when nothing changed.
fn most_changed(x: &[f64], y: &[f64], settings: &Settings) -> Option<usize> {
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Some(i);
    }
    let mut best = (0, 0.0);
    for (i, (a, b)) in x.iter().zip(y).enumerate() {
        let r = (b - a).abs() / settings.scale(*a, *b);
        if r > best.1 {
            best = (i, r);
        }
    }
    (best.1 > 0.0).then_some(best.0)
}

pub(super) fn run<P: Pair, D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    stops: &[f64],
    settings: &Settings,
    observer: &mut OnOutput<'_>,
) -> Result<Stats, IntegrateError> {
    let n = x0.len();
    let mut m = P::new(n, settings);
    let mut out = vec![0.0; n];
    let mut x = x0.to_vec();
    let mut stats = Stats {
        max_error_estimate: Some(0.0),
        ..Default::default()
    };
    let mut t = t_out[0];
    let mut next_out = 1;
    let mut h: f64 = 0.0;
    let mut stiffness = StiffnessTest::default();
    let mut radius = SpectralRadius::new(t_out);
    for &seg_end in stops {
        sys.begin_segment(t, seg_end);
        // The input may jump at the segment start: evaluate the first stage there again.
        sys.rhs(t, &x, m.k0())?;
        stats.rhs_evals += 1;
        if h == 0.0 {
            let f0 = m.k0().to_vec();
            let h_max = (seg_end - t).min(settings.h_max);
            h = initial_step(sys, t, &x, &f0, P::ORDER, settings, h_max, &mut stats)?;
        }
        let mut last_rejected = false;
        // The right-hand side's refusal at a trial step's stage (a deflection or attitude limit
        // passed inside the step): the step is rejected and shrunk, and the refusal is the
        // run's error only if the step can shrink no further before it.
        let mut refused: Option<crate::dynamics::DynamicsError> = None;
        // Whether `m.y1()` holds a step tried since the last accepted one (what the step-size
        // error names).
        let mut tried = false;
        // Refusals since the last 20 accepted steps in a row without one: a solution that
        // creeps up to the limit (Zeno-like, ever smaller accepted steps) is stopped too.
        let (mut refusals, mut clean_steps) = (0usize, 0usize);
        while t < seg_end {
            if stats.steps + stats.rejected > settings.max_steps {
                return Err(IntegrateError::TooManySteps {
                    t,
                    steps: stats.steps,
                });
            }
            h = m.propose(h).min(settings.h_max);
            // The step that lands on the segment end is cut short (no sliver is left); the next
            // segment starts from the step size the controller wanted, not from the remnant.
            let mut h_wanted = None;
            if t + 1.01 * h >= seg_end {
                h_wanted = Some(h);
                h = seg_end - t;
            }
            if h <= 1e-14 * t.abs().max(1.0) {
                return Err(match refused {
                    Some(e) => IntegrateError::Dynamics(e),
                    None => IntegrateError::StepTooSmall {
                        t,
                        h,
                        method: settings.method,
                        component: if tried {
                            most_changed(&x, m.y1(), settings)
                        } else {
                            // No step tried since the last accepted one: the rate at `(t, x)`.
                            let mut f = vec![0.0; x.len()];
                            sys.rhs(t, &x, &mut f).ok().and_then(|()| {
                                let y: Vec<f64> = x.iter().zip(&f).map(|(a, b)| a + b).collect();
                                most_changed(&x, &y, settings)
                            })
                        }
                        .map(|i| sys.state_name(i)),
                    },
                });
            }
            tried = true;
            match m.step(sys, t, h, &x) {
                Ok(n) => stats.rhs_evals += n,
                Err(IntegrateError::Dynamics(e)) => {
                    refusals += 1;
                    clean_steps = 0;
                    if refusals > 60 {
                        return Err(IntegrateError::Dynamics(e));
                    }
                    stats.rejected += 1;
                    h *= 0.25;
                    last_rejected = true;
                    refused = Some(e);
                    continue;
                }
                Err(e) => return Err(e),
            }
            let t_new = if h == seg_end - t { seg_end } else { t + h };
            let mut err = m.error(h, &x, settings);
            if next_out < t_out.len() && t_out[next_out] < t_new {
                err = err.max(m.dense_error());
            }
            if err <= 1.0 && m.y1().iter().all(|v| v.is_finite()) {
                // Stiffness: 15 accepted steps at the limit, with no 6 in a row off it in
                // between, mark the run, as in Hairer's codes (they stop there; this run goes on
                // and says so in its statistics).
                if let Some(h_lambda) = m.stiffness(h) {
                    if stiffness.observe_step(h_lambda > P::STIFF_BOUND, h)
                        && stats.stiff_at.is_none()
                    {
                        let h_max = stiffness.h_max;
                        if radius.confirms(sys, t_new, m.y1(), h_max, P::STIFF_CONFIRM, &mut stats)
                        {
                            stats.stiff_at = Some(t_new);
                        } else {
                            stiffness = StiffnessTest::default();
                        }
                    }
                }
                if next_out < t_out.len() && t_out[next_out] <= t_new {
                    stats.rhs_evals += m.prepare_dense(sys, t, h, &x)?;
                    while next_out < t_out.len() && t_out[next_out] <= t_new {
                        if t_out[next_out] == t_new {
                            out.copy_from_slice(m.y1());
                        } else {
                            m.dense((t_out[next_out] - t) / h, &x, &mut out);
                        }
                        observer(t_out[next_out], &out).map_err(IntegrateError::OnOutput)?;
                        next_out += 1;
                    }
                }
                x.copy_from_slice(m.y1());
                m.accept();
                // A refusal before this accepted step is not what a later collapse is about.
                (tried, refused) = (false, None);
                clean_steps += 1;
                if clean_steps >= 20 {
                    refusals = 0;
                }
                stats.record_step(h);
                let worst = stats.max_error_estimate.unwrap_or(0.0);
                stats.max_error_estimate = Some(worst.max(err));
                t = t_new;
                check_finite(sys, t, &x)?;
                let mut fac = if err == 0.0 {
                    P::MAX_GROWTH
                } else {
                    (0.9 * err.powf(-P::EXPONENT)).clamp(P::MIN_SHRINK, P::MAX_GROWTH)
                };
                if last_rejected {
                    fac = fac.min(1.0);
                }
                h *= fac;
                if t >= seg_end {
                    if let Some(hw) = h_wanted {
                        h = h.max(hw);
                    }
                }
                last_rejected = false;
            } else {
                stats.rejected += 1;
                let fac = if err.is_finite() {
                    (0.9 * err.powf(-P::EXPONENT)).clamp(0.1, 0.9)
                } else {
                    0.1
                };
                h *= fac;
                last_rejected = true;
            }
        }
    }
    stats.jacobian_evals = m.jacobian_evals();
    stats.lu_factorizations = m.lu_factorizations();
    stats.jacobian = m.jacobian_kind();
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::StiffnessTest;

    /// The power iteration of [`super::spectral_radius`] against the eigenvalues of the exact
    /// (dual-number) Jacobian, on the three-beam perturbed solution at rest and on a relaxation
    /// `x' = -1e4 x` beside an oscillator at 3 rad/s (a real dominant eigenvalue).
    #[test]
    fn the_spectral_radius_estimate_meets_the_jacobians_eigenvalues() {
        use crate::dynamics::Dynamics;
        use crate::solution::{Options, Solution, SolutionKind};
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/three_beam.toml");
        let model = crate::model::Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let mut sol = Solution::new(&model, SolutionKind::Perturbed, &Options::default());
        let x = sol.x0.as_slice().to_vec();
        let n = x.len();
        let mut jac = vec![0.0; n * n];
        assert!(sol.dynamics.jacobian(0.0, &x, &mut jac).unwrap());
        let exact = nalgebra::DMatrix::from_row_slice(n, n, &jac)
            .complex_eigenvalues()
            .iter()
            .map(|c| c.norm())
            .fold(0.0, f64::max);
        let mut stats = super::Stats::default();
        let est = super::spectral_radius(sol.dynamics.as_mut(), 0.0, &x, &mut stats).unwrap();
        println!("three_beam perturbed at rest: rho {exact:.3} (eigenvalues), {est:.3} (estimate)");
        assert!((est / exact - 1.0).abs() < 0.05, "{est} vs {exact}");
        assert_eq!(stats.rhs_evals, super::RADIUS_ROUNDS + 1);

        struct Mixed;
        impl Dynamics for Mixed {
            fn dim(&self) -> usize {
                3
            }
            fn rhs(
                &mut self,
                _t: f64,
                x: &[f64],
                dx: &mut [f64],
            ) -> Result<(), crate::dynamics::DynamicsError> {
                dx[0] = -1e4 * x[0];
                dx[1] = x[2];
                dx[2] = -9.0 * x[1];
                Ok(())
            }
            fn state_name(&self, i: usize) -> String {
                format!("x{i}")
            }
        }
        let est = super::spectral_radius(&mut Mixed, 0.0, &[1.0, 1.0, 0.0], &mut stats).unwrap();
        assert!((est / 1e4 - 1.0).abs() < 1e-3, "{est}");
    }

    /// The counters of Hairer's test on given sequences of steps at the limit (`true`) or off it:
    /// the run is marked at the 15th step at the limit, not at the 14th; up to 5 steps off it in
    /// a row do not reset the count, 6 do.
    #[test]
    fn the_stiffness_test_counts_as_hairers_codes_do() {
        let marked = |steps: &[(bool, usize)]| -> Option<usize> {
            let mut test = StiffnessTest::default();
            let mut k = 0;
            for &(at, n) in steps {
                for _ in 0..n {
                    k += 1;
                    if test.observe(at) {
                        return Some(k);
                    }
                }
            }
            None
        };
        assert_eq!(marked(&[(true, 14)]), None);
        assert_eq!(marked(&[(true, 15)]), Some(15));
        assert_eq!(marked(&[(false, 3), (true, 20)]), Some(18));
        assert_eq!(marked(&[(true, 14), (false, 5), (true, 1)]), Some(20));
        assert_eq!(marked(&[(true, 14), (false, 6), (true, 1)]), None);
        assert_eq!(marked(&[(true, 14), (false, 6), (true, 15)]), Some(35));
        // Alternating: never 6 off in a row, so the 15th at the limit marks it (step 29).
        let alternating: Vec<(bool, usize)> = (0..40).map(|i| (i % 2 == 0, 1)).collect();
        assert_eq!(marked(&alternating), Some(29));
    }
}
