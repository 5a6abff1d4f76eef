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

/// How far the output `rows` are from `reference` (same grid and columns, `width` per row): the
/// largest absolute difference, and the largest difference of a column divided by that
/// column's range over the reference (columns that move less than 1e-9 left out), each with
/// its column index.
pub fn row_error(rows: &[f64], reference: &[f64], width: usize) -> ((f64, usize), (f64, usize)) {
    let (mut abs, mut rel) = ((0.0f64, 0), (0.0f64, 0));
    for c in 0..width {
        let col = |r: &[f64]| r.iter().skip(c).step_by(width).copied().collect::<Vec<_>>();
        let (a, b) = (col(rows), col(reference));
        let (lo, hi) = b
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        let d = a
            .iter()
            .zip(&b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        // A NaN difference wins: it must not hide behind a finite one.
        if d > abs.0 || d.is_nan() {
            abs = (d, c);
        }
        let r = d / (hi - lo);
        if hi - lo > 1e-9 && (r > rel.0 || r.is_nan()) {
            rel = (r, c);
        }
    }
    if rows.len() != reference.len() {
        return ((f64::INFINITY, 0), (f64::INFINITY, 0));
    }
    (abs, rel)
}
