//! What `flexmb bench` and the Criterion benches (`benches/paths.rs`) time, written once:
//! nanoseconds per right-hand side and per integrator step of a [`Dynamics`], at the same state
//! on both paths. Measurements for people, not timed tests.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::integrate::{integrate, IntegratorKind, Settings};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// The time at which the benches evaluate (the torquers act) and integration windows start.
pub const T_BENCH: f64 = 0.5;

/// The integrators whose steps are timed, with the JSON/CLI name of each.
pub const STEP_METHODS: [(IntegratorKind, &str); 2] = [
    (IntegratorKind::Rk4, "rk4"),
    (IntegratorKind::Dop853, "dop853"),
];

/// The settings of a timed step: RK4 at 1 ms, DOP853 at rtol 1e-8, atol 1e-10 with steps of at
/// most 20 ms (as an output grid would bound them; without a bound, a trial step of the 3-D
/// scene from rest reaches deflections whose rhs stops the run instead of being rejected).
pub fn step_settings(method: IntegratorKind) -> Settings {
    let mut s = Settings::new(method, 1e-8, 1e-10, 1e-3);
    s.h_max = 0.02;
    s
}

/// `calls` right-hand sides of `d` at `(T_BENCH, x)` (after a warm-up of up to 100 calls);
/// their wall time.
pub fn time_rhs(d: &mut dyn Dynamics, x: &[f64], calls: usize) -> Result<Duration, String> {
    let mut dx = vec![0.0; x.len()];
    d.begin_segment(0.0, 1.0);
    for _ in 0..calls.min(100) {
        d.rhs(T_BENCH, x, &mut dx).map_err(|e| e.to_string())?;
    }
    let start = Instant::now();
    for _ in 0..calls {
        d.rhs(black_box(T_BENCH), black_box(x), black_box(&mut dx))
            .map_err(|e| e.to_string())?;
    }
    Ok(start.elapsed())
}

/// `calls` Jacobians of `d` at `(T_BENCH, x)` (after one warm-up call); their wall time, or
/// `None` when the system has no Jacobian of its own (`Dynamics::jacobian` returns `false`).
pub fn time_jacobian(
    d: &mut dyn Dynamics,
    x: &[f64],
    calls: usize,
) -> Result<Option<Duration>, String> {
    let mut jac = vec![0.0; x.len() * x.len()];
    d.begin_segment(0.0, 1.0);
    if !d
        .jacobian(T_BENCH, x, &mut jac)
        .map_err(|e| e.to_string())?
    {
        return Ok(None);
    }
    let start = Instant::now();
    for _ in 0..calls {
        d.jacobian(black_box(T_BENCH), black_box(x), black_box(&mut jac))
            .map_err(|e| e.to_string())?;
    }
    Ok(Some(start.elapsed()))
}

/// Integrates `d` from `(T_BENCH, x0)` over `window` seconds with `settings` (no output
/// between the ends): the wall time and the accepted steps.
pub fn time_steps(
    d: &mut dyn Dynamics,
    x0: &[f64],
    window: f64,
    settings: &Settings,
) -> Result<(Duration, usize), String> {
    let start = Instant::now();
    let stats = integrate(
        d,
        x0,
        &[T_BENCH, T_BENCH + window],
        settings,
        &mut |_, x| {
            black_box(x);
            Ok(())
        },
    )
    .map_err(|e| e.to_string())?;
    Ok((start.elapsed(), stats.steps.max(1)))
}

/// The settings and window of a timed step on `d`: [`step_settings`] (RK4's step halved, at
/// most ten times, while it diverges: the scenes' highest modes differ) and a window from
/// `T_BENCH` with at least `min_steps` steps (from 0.01 s, times 4 while fewer, at most 1.5 s,
/// before the shipped models' first torque switch).
pub fn step_setup(
    d: &mut dyn Dynamics,
    x0: &[f64],
    method: IntegratorKind,
    min_steps: usize,
) -> Result<(Settings, f64), String> {
    let mut settings = step_settings(method);
    let mut window = 0.01;
    let mut halvings = 0;
    loop {
        match time_steps(d, x0, window, &settings) {
            Ok((_, steps)) if steps >= min_steps || window >= 1.5 => return Ok((settings, window)),
            Ok(_) => window = (window * 4.0).min(1.5),
            Err(_) if method == IntegratorKind::Rk4 && halvings < 10 => {
                settings.dt /= 2.0;
                halvings += 1;
            }
            Err(e) => return Err(e),
        }
    }
}

/// One run of a perturbed maneuver over the output `grid` with `settings`: with `totals`, the
/// `states.csv` row of every output time is written into `rows` (reserved up front, so that no
/// output sample allocates); without, the output only sees the state (the integration alone).
/// The wall time covers the integration and the output.
pub fn time_maneuver(
    d: &mut dyn Dynamics,
    x0: &[f64],
    grid: &[f64],
    settings: &Settings,
    mut totals: Option<&mut flexmb_runtime::first_order::Totals>,
    rows: &mut Vec<f64>,
) -> Result<(Duration, flexmb_runtime::integrate::Stats), String> {
    rows.clear();
    if let Some(t) = &totals {
        rows.reserve(grid.len() * t.width());
    }
    let start = Instant::now();
    let stats = integrate(d, x0, grid, settings, &mut |_, x| {
        match totals.as_deref_mut() {
            Some(t) => {
                let n = rows.len();
                rows.resize(n + t.width(), 0.0);
                t.write(x, &mut rows[n..]);
            }
            None => {
                black_box(x);
            }
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    Ok((start.elapsed(), stats))
}

/// `max(a, b)`, but a NaN wins (`f64::max` drops it): an error measure must not hide a run that
/// went non-finite behind the finite rows.
pub fn max_nan_wins(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// How far the output `rows` are from `reference` (same grid and columns, `width` per row): the
/// largest absolute difference, and the largest difference of a column divided by that column's
/// scale over the reference ([`Ranges`]: its range, at least [`RANGE_FLOOR`] of the largest
/// range among the columns of its `kind`; columns that move less than [`HELD_RANGE`] left out,
/// as in the work-precision report), each with its column index. A NaN difference wins.
pub fn row_error(
    rows: &[f64],
    reference: &[f64],
    width: usize,
    kind: impl Fn(usize) -> String,
) -> ((f64, usize), (f64, usize)) {
    if rows.len() != reference.len() || width == 0 {
        return ((f64::INFINITY, 0), (f64::INFINITY, 0));
    }
    let mut abs = (0.0f64, 0);
    for (x, y) in rows.chunks(width).zip(reference.chunks(width)) {
        for (c, (p, q)) in x.iter().zip(y).enumerate() {
            let d = (p - q).abs();
            if d > abs.0 || (d.is_nan() && !abs.0.is_nan()) {
                abs = (d, c);
            }
        }
    }
    let reference: Vec<Vec<f64>> = reference.chunks(width).map(|r| r.to_vec()).collect();
    let ranges = Ranges::of(&reference, kind);
    let mut rel = (0.0f64, 0);
    for (x, y) in rows.chunks(width).zip(&reference) {
        let w = ranges.worst(x, y);
        if w.0 > rel.0 || (w.0.is_nan() && !rel.0.is_nan()) {
            rel = w;
        }
    }
    (abs, rel)
}

/// Below this range over the reference run (m, rad, m/s, rad/s) a state component counts as
/// held and is left out of the relative errors: a locked or out-of-plane coordinate (exactly
/// zero), or one that stays put up to rounding (the root's velocity in a scene with no net force:
/// 1e-13 m/s in the three-beam example, where a relative error would be rounding over rounding).
pub const HELD_RANGE: f64 = 1e-9;
/// A component that moves less than this fraction of the most-moving component of its kind
/// (`R`, `theta`, `V`, `omega`, `q`, `p` over all bodies) is scaled by that fraction instead of its
/// own range: a body at rest along one axis would otherwise make rounding look like a 100 %
/// error.
pub const RANGE_FLOOR: f64 = 1e-3;

/// Each state component's scale for the relative error measure: its range `max - min` over the
/// reference run's output grid (a component's error divided by how far it moves), at least
/// [`RANGE_FLOOR`] times the largest range of its kind.
pub struct Ranges(Vec<f64>);

impl Ranges {
    /// `kind(i)`: the kind of component `i` (its state name without the body).
    pub fn of(reference: &[Vec<f64>], kind: impl Fn(usize) -> String) -> Ranges {
        let n = reference.first().map_or(0, |x| x.len());
        let mut lo = vec![f64::INFINITY; n];
        let mut hi = vec![f64::NEG_INFINITY; n];
        for x in reference {
            for i in 0..n {
                lo[i] = lo[i].min(x[i]);
                hi[i] = hi[i].max(x[i]);
            }
        }
        let range: Vec<f64> = hi.iter().zip(&lo).map(|(h, l)| h - l).collect();
        let kinds: Vec<String> = (0..n).map(kind).collect();
        let scale: Vec<f64> = (0..n)
            .map(|i| {
                if range[i] <= HELD_RANGE {
                    return 0.0;
                }
                let widest = (0..n)
                    .filter(|&j| kinds[j] == kinds[i])
                    .map(|j| range[j])
                    .fold(0.0, f64::max);
                range[i].max(RANGE_FLOOR * widest)
            })
            .collect();
        Ranges(scale)
    }

    /// The largest `|x_i - y_i| / range_i` over the moving components, and where (index); a
    /// NaN difference wins (it must not hide behind a finite one).
    pub fn worst(&self, x: &[f64], y: &[f64]) -> (f64, usize) {
        let mut best = (0.0, 0);
        for (i, (p, q)) in x.iter().zip(y).enumerate() {
            let r = self.0[i];
            if r > HELD_RANGE {
                let e = (p - q).abs() / r;
                if e > best.0 || (e.is_nan() && !best.0.is_nan()) {
                    best = (e, i);
                }
            }
        }
        best
    }

    /// (relative error at the end, largest relative error over the grid).
    pub fn errors(&self, a: &[Vec<f64>], reference: &[Vec<f64>]) -> (f64, f64) {
        let err_max = a
            .iter()
            .zip(reference)
            .map(|(x, y)| self.worst(x, y).0)
            .fold(0.0, |m: f64, e| {
                if e.is_nan() || m.is_nan() {
                    f64::NAN
                } else {
                    m.max(e)
                }
            });
        let err_end = match (a.last(), reference.last()) {
            (Some(x), Some(y)) => self.worst(x, y).0,
            _ => f64::NAN,
        };
        (err_end, err_max)
    }
}

#[cfg(test)]
mod tests {
    use super::row_error;

    /// Two rows of three columns: `a.p.1` moves by 1, `a.p.2` by 1e-6, `a.V.x` not at all.
    const REFERENCE: [f64; 6] = [0.0, 0.0, 5.0, 1.0, 1e-6, 5.0];

    fn kind(c: usize) -> String {
        ["p", "p", "V"][c].to_string()
    }

    #[test]
    fn a_weak_column_is_scaled_by_its_kind_and_a_held_one_is_left_out() {
        // 1e-6 off in the weak column: 1e-3 of the floor 1e-3 * 1 (not 1 of its own range).
        let rows = [0.0, 1e-6, 5.0, 1.0, 1e-6, 5.0];
        let ((abs, ca), (rel, cr)) = row_error(&rows, &REFERENCE, 3, kind);
        assert_eq!((ca, cr), (1, 1));
        assert!(
            (abs - 1e-6).abs() < 1e-18 && (rel - 1e-3).abs() < 1e-12,
            "{abs} {rel}"
        );
        // 0.1 off in the held column: the largest absolute error, but no relative one.
        let rows = [0.0, 0.0, 5.1, 1.0, 1e-6, 5.0];
        let ((abs, ca), (rel, _)) = row_error(&rows, &REFERENCE, 3, kind);
        assert_eq!(ca, 2);
        assert!((abs - 0.1).abs() < 1e-12 && rel == 0.0, "{abs} {rel}");
    }

    #[test]
    fn a_nan_wins_and_a_short_run_is_infinitely_wrong() {
        let rows = [0.0, f64::NAN, 5.0, 3.0, 1e-6, 5.0];
        let ((abs, ca), (rel, cr)) = row_error(&rows, &REFERENCE, 3, kind);
        assert!(abs.is_nan() && rel.is_nan() && ca == 1 && cr == 1);
        let ((abs, _), (rel, _)) = row_error(&rows[..3], &REFERENCE, 3, kind);
        assert!(abs.is_infinite() && rel.is_infinite());
    }
}
