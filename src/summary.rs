//! The summary a run prints (`flexmb simulate`, and `summary.txt` beside its states): the final
//! angles and elastic coordinates, the energy and its balance, the integrator's statistics and
//! warnings; with the state of any solution measured through the nonlinear model's energy
//! ([`nonlinear_state`]).

use crate::run::Run;
use crate::run::{control_moot, SAMPLE_STEP};
use flexmb_runtime::model::{BodyKind, ControlLaw, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{BodySnapshot, SolutionKind};
use nalgebra::DVector;
use std::fmt::Write as _;

/// An elastic coordinate larger than this fraction of its beam's length draws the summary's
/// warning that the small-deflection model no longer holds.
const LARGE_DEFLECTION: f64 = 0.1;

/// `n` and the word for it: `1 body`, `3 bodies`.
pub(crate) fn counted(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// The summary of one run (see `flexmb simulate`).
pub(crate) fn print_run(
    s: &mut String,
    model: &Model,
    kind: SolutionKind,
    nl: Option<&Nonlinear>,
    r: &Run,
    file: &str,
    (rtol, atol, dt): (f64, f64, f64),
) -> std::fmt::Result {
    let last = r.samples.last().expect("the grid has at least one point");
    if control_moot(model, kind) {
        writeln!(s, "run ({file}):")?;
    } else {
        writeln!(
            s,
            "run control {} ({}, {file}):",
            if r.control { "on" } else { "off" },
            r.label()
        )?;
    }
    writeln!(s, "  final angles at t = {} s (deg):", last.t)?;
    for (b, st) in model.bodies.iter().zip(&last.bodies) {
        let d = st.theta.map(f64::to_degrees);
        writeln!(
            s,
            "    {:<12} theta = [{:>10.4}, {:>10.4}, {:>10.4}]",
            b.name, d.x, d.y, d.z
        )?;
    }
    if kind != SolutionKind::Zero {
        let (mut parts, mut large) = (Vec::new(), Vec::new());
        for (i, b) in model.bodies.iter().enumerate() {
            // (|q|, coordinate, time) of the largest elastic coordinate over the run.
            let mut best: Option<(f64, usize, f64)> = None;
            for smp in &r.samples {
                for (k, q) in smp.bodies[i].q.iter().enumerate() {
                    if best.is_none_or(|(m, _, _)| q.abs() > m) {
                        best = Some((q.abs(), k + 1, smp.t));
                    }
                }
            }
            if let Some((m, k, t)) = best {
                parts.push(format!("{} {m:.4e} (q.{k}, t = {t:.2} s)", b.name));
                if let BodyKind::Beam(beam) = &b.kind {
                    if m > LARGE_DEFLECTION * beam.length {
                        large.push(format!(
                            "{}'s q.{k} reaches {m:.3e} m at t = {t:.2} s, {:.0} % of its {} m",
                            b.name,
                            100.0 * m / beam.length,
                            beam.length
                        ));
                    }
                }
            }
        }
        if !parts.is_empty() {
            writeln!(s, "  largest |q| (m): {}", parts.join("; "))?;
        }
        if !large.is_empty() {
            writeln!(
                s,
                "  warning: {}: past {:.0} % of a beam's length the small-deflection model \
                 (u = Phi q, eq. 12, no foreshortening) is far outside its validity, and these \
                 results describe no real beam (the run stops only when a coordinate passes the \
                 whole length); reduce the torques (--torque-scale) or stiffen the beams",
                large.join("; "),
                100.0 * LARGE_DEFLECTION
            )?;
        }
        if let Some(nl) = nl {
            let x = if kind == SolutionKind::Nonlinear {
                DVector::from_column_slice(&r.x_end)
            } else {
                nonlinear_state(nl, &last.bodies)
            };
            let (t, u) = nl.energy(x.as_slice());
            let g = nl.gravity_energy(x.as_slice());
            let gravity = if nl.gravity == nalgebra::Vector3::zeros() {
                String::new()
            } else {
                format!(" + gravity {g:.6e} J")
            };
            writeln!(
                s,
                "  energy at t = {} s: kinetic {t:.6e} J + strain {u:.6e} J{gravity} = {:.6e} J",
                last.t,
                t + u + g
            )?;
        }
    }
    let st = &r.stats;
    let err = match st.max_error_estimate {
        Some(e) => format!(
            "{e:.3} (normalized by rtol = {rtol:.1e}, atol = {atol:.1e}; per step: the run's \
             own error can be far larger; `flexmb report MODEL --solution .. --path ..` \
             measures a sweep of methods and tolerances against a tight reference)"
        ),
        None => {
            // Samples coarser than 2 ms: a fixed-step method's longer `--dt` (see `run`).
            let spacing = r
                .samples
                .windows(2)
                .map(|w| w[1].t - w[0].t)
                .fold(0.0, f64::max);
            let coarse = kind != SolutionKind::Zero && spacing > SAMPLE_STEP * (1.0 + 1e-9);
            // A `dt` longer than the intervals between samples and breakpoints is never taken:
            // each step ends on them (`--dt 100` stepped at 2e-2 s).
            let cut = if st.steps > 0 && st.h_max < dt * (1.0 - 1e-9) {
                format!(
                    ", never taken: the longest step was {:.3e} s, since a fixed-step method \
                     ends a step on every sample and breakpoint",
                    st.h_max
                )
            } else {
                String::new()
            };
            format!(
                "n/a (fixed step dt = {dt}{cut}){}",
                if coarse {
                    format!(
                        "; sampled at its steps, every {spacing:.3e} s at most, for the pictures \
                         and this summary (2 ms otherwise: the higher modes may alias)"
                    )
                } else {
                    String::new()
                }
            )
        }
    };
    writeln!(
        s,
        "  steps: {} accepted, {} rejected, {} rhs evaluations, {}, {}; step size in \
         [{:.3e}, {:.3e}] s",
        st.steps,
        st.rejected,
        st.rhs_evals,
        counted(st.jacobian_evals, "Jacobian", "Jacobians"),
        counted(
            st.lu_factorizations,
            "LU factorization",
            "LU factorizations"
        ),
        st.h_min,
        st.h_max
    )?;
    if let Some(k) = st.jacobian {
        writeln!(s, "  jacobian: {k}")?;
    }
    writeln!(s, "  largest local error estimate: {err}")?;
    if let Some(t) = st.stiff_at {
        writeln!(s, "  {}", stiff_warning(t))?;
    }
    writeln!(
        s,
        "  wall time: {:.3} s ({:.3} s of it building the solution{})",
        r.wall.as_secs_f64(),
        r.setup.as_secs_f64(),
        // As `solution::actuator_law`: an LQR (and its observer) is designed for the run
        // with the control on; the other run finds it made.
        if !(r.control && kind != SolutionKind::Zero && model.control.law == ControlLaw::Lqr) {
            ""
        } else if model.lqr.as_ref().is_some_and(|l| l.observer.is_some()) {
            ", the LQR's and the observer's designs included"
        } else {
            ", the LQR's design included"
        }
    )?;
    Ok(())
}

/// What a run that an explicit method found stiff at `t` (`Stats::stiff_at`) prints.
pub fn stiff_warning(t: f64) -> String {
    format!(
        "warning: stiff for this explicit method from t = {t:.4} s (Hairer's test: 15 steps at its \
         stability limit); from there its stiffest components can be wrong by far more \
         than the tolerance without its error estimate showing it; use --integrator trbdf2 or \
         esdirk4"
    )
}

/// The full nonlinear state with the bodies' snapshots (the layout of
/// [`flexmb_runtime::nonlinear`]), so that any solution's energy is measured by the same
/// expression, eqs. (6) and (9).
pub fn nonlinear_state(nl: &Nonlinear, bodies: &[BodySnapshot]) -> DVector<f64> {
    let lay = &nl.layout;
    let np = lay.n_pos();
    let mut x = DVector::zeros(lay.dim());
    x.fixed_rows_mut::<3>(0).copy_from(&bodies[0].r);
    x.fixed_rows_mut::<3>(np).copy_from(&bodies[0].v);
    for (s, b) in bodies.iter().enumerate() {
        x.fixed_rows_mut::<3>(lay.theta(s)).copy_from(&b.theta);
        x.fixed_rows_mut::<3>(np + lay.v_omega(s))
            .copy_from(&b.omega);
        for (k, (&q, &p)) in b.q.iter().zip(&b.p).enumerate() {
            x[lay.q(s) + k] = q;
            x[np + lay.v_p(s) + k] = p;
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexmb_runtime::solution::Snapshots;

    /// The snapshot-to-state map used for the energy of non-nonlinear solutions gives back the
    /// nonlinear state itself (so both measure energy the same way).
    #[test]
    fn nonlinear_state_of_snapshots_round_trips() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/three_beam.toml");
        let model = Model::from_file(path).unwrap();
        let nl = Nonlinear::new(&model);
        let mut x = nl.initial_state(&model);
        for (i, v) in x.iter_mut().enumerate() {
            *v += 1e-3 * ((i * 7 % 11) as f64 - 5.0);
        }
        let back = nonlinear_state(&nl, &nl.snapshot(x.as_slice()));
        let (t0, u0) = nl.energy(x.as_slice());
        let (t1, u1) = nl.energy(back.as_slice());
        assert!((t0 - t1).abs() <= 1e-12 * t0.abs() && (u0 - u1).abs() <= 1e-12 * u0.abs());
        // The children's R and V are not in the state; everything that is round-trips.
        assert_eq!(back, x);
    }
}
