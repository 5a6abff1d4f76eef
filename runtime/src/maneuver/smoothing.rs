//! A smooth (versine-ramped) profile of the same duration as a bang-bang design that reaches
//! the same target.

use super::levenberg_marquardt::levenberg_marquardt;
use super::shooting::{Shooter, MISS_TOL};
use super::ManeuverDesign;
use crate::model::Profile;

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
    design: &ManeuverDesign,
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
