//! Prescribed motion of the root body: its rotation about its body z axis (= the
//! inertial Z axis: the root starts with `theta.1 = theta.2 = 0`) is a given function of time,
//! its translation is held. A prescribed coordinate is a held velocity with a given value and
//! rate: the solvers hold the root's `V_1` and `omega_1.x`, `omega_1.y` at zero and drive
//! `omega_1.z` with the known acceleration [`SpinProfile::acceleration`] (see
//! `runtime/src/nonlinear/mod.rs`, `Nonlinear::assemble`).

use std::f64::consts::PI;

/// The prescribed motion of one body (today: the root).
#[derive(Debug, Clone, PartialEq)]
pub struct Prescribed {
    /// Index of the body in `Model::bodies` (always 0, the root).
    pub body: usize,
    /// Its rotation angle about body z, measured from the initial `theta.3`.
    pub rotation: SpinProfile,
}

/// A rotation angle `theta(t)` with its rate and acceleration, all known in closed form.
#[derive(Debug, Clone, PartialEq)]
pub enum SpinProfile {
    /// Kane, Ryan & Banerjee (1987) spin-up to `rate` (rad/s) in `duration` `T_s` (s):
    /// `theta = (W/T_s) (t^2/2 + (T_s/2 pi)^2 (cos(2 pi t/T_s) - 1))` for `t < T_s`, then
    /// `W t - W T_s / 2`.
    SpinUp { rate: f64, duration: f64 },
    /// `theta = rate * t`.
    ConstantRate { rate: f64 },
    /// The rate tabulated at times `t` (`t[0] = 0`), linear in between, held at the last value
    /// afterwards; the angle is its exact integral, the acceleration its slope.
    RateTable { t: Vec<f64>, rate: Vec<f64> },
}

/// As the model file writes it: `spin_up to 6 rad/s in 15 s`.
impl std::fmt::Display for SpinProfile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SpinProfile::SpinUp { rate, duration } => {
                write!(f, "spin_up to {rate} rad/s in {duration} s")
            }
            SpinProfile::ConstantRate { rate } => write!(f, "constant_rate {rate} rad/s"),
            SpinProfile::RateTable { t, .. } => write!(
                f,
                "rate_table of {} points over [0, {}] s",
                t.len(),
                t.last().copied().unwrap_or(0.0)
            ),
        }
    }
}

impl SpinProfile {
    /// `(theta, theta_dot, theta_ddot)` at time `t >= 0` (rad, rad/s, rad/s^2). `t_ref` picks
    /// the piece of a table (the step's midpoint, so that a step starting at a corner sees the
    /// slope after it); closed forms ignore it.
    pub fn at(&self, t: f64, t_ref: f64) -> (f64, f64, f64) {
        match self {
            SpinProfile::SpinUp { rate, duration } => {
                let (w, ts) = (*rate, *duration);
                if t < ts {
                    let a = 2.0 * PI / ts;
                    let th = (w / ts) * (0.5 * t * t + ((a * t).cos() - 1.0) / (a * a));
                    let thd = (w / ts) * (t - (a * t).sin() / a);
                    let thdd = (w / ts) * (1.0 - (a * t).cos());
                    (th, thd, thdd)
                } else {
                    (w * t - 0.5 * w * ts, w, 0.0)
                }
            }
            SpinProfile::ConstantRate { rate } => (rate * t, *rate, 0.0),
            SpinProfile::RateTable { t: ts, rate } => {
                let n = ts.len();
                // NOTE: tables are short; a linear scan keeps this allocation-free.
                let piece = |tt: f64| {
                    let mut i = 0;
                    while i + 2 < n && tt >= ts[i + 1] {
                        i += 1;
                    }
                    i
                };
                let slope = |i: usize| (rate[i + 1] - rate[i]) / (ts[i + 1] - ts[i]);
                // Angle: exact integral of the piecewise-linear rate up to t.
                let mut th = 0.0;
                for i in 0..n - 1 {
                    if t <= ts[i] {
                        break;
                    }
                    let te = t.min(ts[i + 1]);
                    th += rate[i] * (te - ts[i]) + 0.5 * slope(i) * (te - ts[i]).powi(2);
                }
                if t > ts[n - 1] {
                    th += rate[n - 1] * (t - ts[n - 1]);
                    return (th, rate[n - 1], 0.0);
                }
                let i = piece(t_ref.min(ts[n - 1]));
                if t_ref >= ts[n - 1] {
                    return (th, rate[n - 1], 0.0);
                }
                (th, rate[i] + slope(i) * (t - ts[i]), slope(i))
            }
        }
    }

    /// `theta_ddot(t)` on the piece of `t_ref` (rad/s^2).
    pub fn acceleration(&self, t: f64, t_ref: f64) -> f64 {
        self.at(t, t_ref).2
    }

    /// `theta_dot(t)` (rad/s).
    pub fn rate(&self, t: f64) -> f64 {
        self.at(t, t).1
    }

    /// The largest rate of the profile (rad/s), for messages.
    pub fn max_rate(&self) -> f64 {
        match self {
            SpinProfile::SpinUp { rate, .. } | SpinProfile::ConstantRate { rate } => rate.abs(),
            SpinProfile::RateTable { rate, .. } => rate.iter().fold(0.0, |m, r| m.max(r.abs())),
        }
    }

    /// Times where the acceleration has a corner or a jump: steps must not straddle them.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            SpinProfile::SpinUp { duration, .. } => vec![0.0, *duration],
            SpinProfile::ConstantRate { .. } => vec![0.0],
            SpinProfile::RateTable { t, .. } => t.clone(),
        }
    }
}
