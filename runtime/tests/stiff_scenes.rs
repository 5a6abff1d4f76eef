//! The shipped stiff scenes beyond `stiff_beam`: a very stiff, very light appendage
//! on a heavy hub (`models/stiff_appendage.toml`) and direct velocity feedback of very high gain
//! (`models/high_gain.toml`). On each the implicit TR-BDF2 must take far fewer steps than DP45,
//! whose step the fastest eigenvalue bounds, and both must agree where both finish.

use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

/// Runs the nonlinear solution of `models/<name>.toml` over `[0, t_end]` with `method` at the
/// file's tolerances; returns the elastic coordinates at every output time and the statistics.
fn run(name: &str, method: IntegratorKind, t_end: f64) -> (Vec<Vec<f64>>, Stats) {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut sol = Solution::new(&m, SolutionKind::Nonlinear, &Options::default());
    let lay = Nonlinear::new(&m).layout;
    let (q0, nq) = (lay.q(0), lay.n_q_total());
    let sim = &m.simulation;
    let mut rows = Vec::new();
    let st = integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        &output_grid(t_end, sim.output_step),
        &Settings::new(method, sim.rtol, sim.atol, sim.dt),
        &mut |_, x| {
            rows.push(x[q0..q0 + nq].to_vec());
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{name} {method:?}: {e}"));
    (rows, st)
}

/// Both integrators on one scene: step counts, and the largest difference of the elastic
/// coordinates over the output grid against their largest value.
fn compare(name: &str, t_end: f64, min_ratio: usize, rel: f64) {
    let (qi, si) = run(name, IntegratorKind::TrBdf2, t_end);
    let (qe, se) = run(name, IntegratorKind::Dp45, t_end);
    let peak = qe.iter().flatten().fold(0.0_f64, |a, v| a.max(v.abs()));
    let diff = qi
        .iter()
        .flatten()
        .zip(qe.iter().flatten())
        .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
    println!(
        "{name} over {t_end} s: trbdf2 {} steps ({} rejected, {} rhs, {} Jacobians), dp45 {} \
         steps ({} rejected, {} rhs, largest step {:.2e} s); elastic coordinates differ by \
         {diff:.2e} m of {peak:.2e} m",
        si.steps,
        si.rejected,
        si.rhs_evals,
        si.jacobian_evals,
        se.steps,
        se.rejected,
        se.rhs_evals,
        se.h_max
    );
    assert!(
        si.steps * min_ratio < se.steps,
        "{} vs {}",
        si.steps,
        se.steps
    );
    assert!(diff < rel * peak, "{diff} vs {peak}");
}

#[test]
fn the_stiff_appendage_takes_far_fewer_steps_with_trbdf2_and_both_agree() {
    // Two of the file's six seconds (the torque's rise) keep the explicit run to seconds.
    compare("stiff_appendage", 2.0, 10, 2e-2);
}

#[test]
fn the_high_gain_feedback_takes_far_fewer_steps_with_trbdf2_and_both_agree() {
    compare("high_gain", 6.0, 10, 2e-2);
}
