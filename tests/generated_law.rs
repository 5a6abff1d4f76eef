//! The actuators' control law on the generated path: the generated functions take the actuator
//! forces, `eq87_velocity_sensors` measures the collocated velocities, and
//! `flexmb_runtime::generated::Actuation` calls the model's `ActuatorLaw` in between, the same law
//! the generic path runs. On `models/control/three_beam_lqr.toml` (time-varying LQR with
//! feedforward, force limit 1 N) and on variants of it (LQR without the limit; direct velocity
//! feedback with a limit that saturates), generated against generic: the solved right-hand sides
//! at random states, and trajectories of the perturbed (both first-order forms) and nonlinear
//! solutions to the integrator's tolerance.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::FirstOrderForm;
use flexmb_runtime::generated::SceneFactory;
use flexmb_runtime::integrate::{output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{ControlLaw, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

mod common;
use common::{
    largest_relative_difference, model_of, random_nonlinear_state, random_perturbed_state, rel_inf,
    trajectory, trajectory_difference, Jittered,
};

/// The shipped LQR model and its generated entries: nonlinear, perturbed free joint, paper.
fn factories() -> [&'static (dyn SceneFactory + Sync); 3] {
    let name = "three_beam_lqr";
    [
        flexmb::generated::find(name).expect("models/control/ is generated"),
        flexmb::generated::find_perturbed(name, FirstOrderForm::FreeJoint).unwrap(),
        flexmb::generated::find_perturbed(name, FirstOrderForm::Paper).unwrap(),
    ]
}

/// The laws to check: the model as shipped (LQR + feedforward, saturated at 1 N), the LQR
/// unsaturated, and direct velocity feedback (87) saturated at `dvf_limit` (N).
fn variants(base: &Model, dvf_limit: f64) -> Vec<(&'static str, Model)> {
    let mut free = base.clone();
    free.force_limit = None;
    let mut dvf = base.clone();
    dvf.control.law = ControlLaw::DirectVelocityFeedback;
    dvf.lqr = None;
    dvf.force_limit = Some(dvf_limit);
    vec![
        ("lqr, force_limit 1 N", base.clone()),
        ("lqr, no force limit", free),
        ("dvf, force_limit", dvf),
    ]
}

fn options(f: &(dyn SceneFactory + Sync)) -> Options {
    Options {
        first_order: f.form(),
        ..Options::default()
    }
}

fn kind(f: &(dyn SceneFactory + Sync)) -> SolutionKind {
    f.solution()
}

/// A random state of `f`'s solution on the scene's manifold.
fn random_state(f: &(dyn SceneFactory + Sync), model: &Model, seed: u64) -> Vec<f64> {
    match f.form() {
        Some(form) => random_perturbed_state(model, form, seed),
        None => random_nonlinear_state(model, &Nonlinear::new(model), seed),
    }
}

#[test]
fn the_law_runs_alike_on_both_paths_at_random_states() {
    for f in factories() {
        let base = model_of(f);
        assert_eq!(base.control.law, ControlLaw::Lqr);
        assert!(base.force_limit.is_some());
        for (what, model) in variants(&base, 0.005) {
            let opts = options(f);
            let mut generic = Solution::new(&model, kind(f), &opts).dynamics;
            let mut gen = f.dynamics(&model, &opts).unwrap();
            let mut off = f
                .dynamics(
                    &model,
                    &Options {
                        control: Some(false),
                        ..opts.clone()
                    },
                )
                .unwrap();
            let (mut worst, mut share) = (0.0f64, 0.0f64);
            for seed in 500..510 {
                let t = 0.53 * (seed - 500) as f64;
                let x = random_state(f, &model, seed);
                let n = x.len();
                let (mut d1, mut d2, mut d3) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                generic.begin_segment(t, t + 0.01);
                gen.begin_segment(t, t + 0.01);
                off.begin_segment(t, t + 0.01);
                generic.rhs(t, &x, &mut d1).unwrap();
                gen.rhs(t, &x, &mut d2).unwrap();
                off.rhs(t, &x, &mut d3).unwrap();
                // The solve adds the mass matrix's conditioning to the 1e-12 of the system (see
                // generated_perturbed.rs, which checks the system before the solve to 1e-12). The
                // paper's form (59) is the worse conditioned: its two solves (the straight-line
                // LDL^T here, nalgebra's there) differ by up to 1.2e-9 at the LQR's states.
                let e = rel_inf(&d2, &d1);
                worst = worst.max(e);
                let bound = if f.form() == Some(FirstOrderForm::Paper) {
                    3e-9
                } else {
                    1e-9
                };
                assert!(
                    e < bound,
                    "{} {} {what} seed {seed}: {e:.2e}",
                    f.name(),
                    f.function()
                );
                let act: Vec<f64> = d2.iter().zip(&d3).map(|(a, b)| a - b).collect();
                share = share.max(act.iter().fold(0.0f64, |m, v| m.max(v.abs())));
            }
            println!(
                "{} {:28} {what:22}: generated vs generic rhs {worst:.2e} relative; the law's \
                 share of the rhs up to {share:.2e}",
                f.name(),
                f.function()
            );
            assert!(share > 1e-6, "{what}: the law acts");
        }
    }
}

#[test]
fn lqr_and_saturated_trajectories_match_generic_to_the_tolerance() {
    // 0.2 s of the maneuver (the torque acts from t = 0, the LQR's feedforward and feedback with
    // it), DOP853 at rtol 1e-9. Both laws make the right-hand side only continuous: a saturated
    // force has a kink where it reaches its limit, and the LQR's gain table is interpolated
    // linearly in time (a kink every `[control.lqr] step`); the step size falls there and the
    // error estimate does not bound the error across a kink. The yardstick is therefore the
    // integrator's own error, each path's difference from itself at rtol 1e-10: the generated
    // path must be as close to the generic one as that (x 10), or within 1e-7. And on the same
    // fixed steps (RK4) both paths must agree to 1e-8, or to 10x what their right-hand sides'
    // difference along the run does to the generic path: there the kinks cannot make them differ.
    let settings = Settings::new(IntegratorKind::Dop853, 1e-9, 1e-11, 0.01);
    let tighter = Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.01);
    let rk4 = Settings::new(IntegratorKind::Rk4, 0.0, 0.0, 2e-4);
    let grid = output_grid(0.2, 0.02);
    for f in factories() {
        let base = model_of(f);
        for (what, model) in variants(&base, 0.02) {
            let opts = options(f);
            let sol = Solution::new(&model, kind(f), &opts);
            let mut generic = sol.dynamics;
            let mut gen = f.dynamics(&model, &opts).unwrap();
            let x0 = sol.x0.as_slice();
            let (worst, a, sa, sb) =
                trajectory_difference(generic.as_mut(), gen.as_mut(), x0, &grid, &settings);
            // Each path against itself at rtol 1e-10: the step control's own error on this
            // only-continuous rhs, measured on both paths (the generated one must not be held to
            // a yardstick only the generic one sets).
            let own = |d: &mut dyn Dynamics, at: &[Vec<f64>]| {
                largest_relative_difference(at, &trajectory(d, x0, &grid, &tighter).0)
            };
            // Each path's dynamics serve every run below (building one designs its LQR anew,
            // seconds): a run starts from `x0` and sets its pieces itself.
            let gen_run = trajectory(gen.as_mut(), x0, &grid, &settings).0;
            let own = own(generic.as_mut(), &a).max(own(gen.as_mut(), &gen_run));
            // The same fixed-step scheme on both paths (RK4, 1000 steps): the kinks hit both
            // alike, so what differs is only the right-hand side. Its difference along the run
            // (`delta`, relative to the largest rate) is the yardstick: the generic path with its
            // rhs off by `delta` in every component (`Jittered`) moves by `jitter`.
            let (same_scheme, samples, ..) =
                trajectory_difference(generic.as_mut(), gen.as_mut(), x0, &grid, &rk4);
            let delta = {
                let (g, d) = (&mut generic, &mut gen);
                let (mut fa, mut fb) = (vec![0.0; x0.len()], vec![0.0; x0.len()]);
                samples.iter().zip(&grid).fold(0.0f64, |m, (x, &t)| {
                    // On the piece after t, as the integrator calls it (a torque switch at t).
                    g.begin_segment(t, t + 1e-6);
                    d.begin_segment(t, t + 1e-6);
                    g.rhs(t, x, &mut fa).unwrap();
                    d.rhs(t, x, &mut fb).unwrap();
                    let size = fa.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    fa.iter()
                        .zip(&fb)
                        .fold(m, |m, (u, v)| m.max((u - v).abs() / size))
                })
            };
            let (jitter, ..) = trajectory_difference(
                generic.as_mut(),
                &mut Jittered(Solution::new(&model, kind(f), &opts).dynamics, delta),
                x0,
                &grid,
                &rk4,
            );
            let moved = a.last().unwrap()[sol.x0.len() / 2..]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            println!(
                "{} {:28} {what:22}: 0.2 s, dop853 rtol 1e-9: generated vs generic {worst:.2e} \
                 (each path rtol 1e-9 vs 1e-10: up to {own:.2e}); steps {} vs {}, rejected {} vs \
                 {}; rk4 dt 2e-4 on both: {same_scheme:.2e} (rhs {delta:.1e} apart; the generic \
                 path with its rhs off by that: {jitter:.2e})",
                f.name(),
                f.function(),
                sa.steps,
                sb.steps,
                sa.rejected,
                sb.rejected
            );
            assert!(moved > 1e-3);
            assert!(
                same_scheme < (10.0 * jitter).max(1e-8),
                "{} {what}: the same RK4 steps differ by {same_scheme:.2e} (jitter {jitter:.2e})",
                f.function()
            );
            let bound = (10.0 * own).max(1e-7);
            assert!(
                worst < bound,
                "{} {what}: trajectories differ by {worst:.2e} (bound {bound:.2e})",
                f.function()
            );
        }
    }
}

#[test]
fn the_generated_jacobian_answers_under_every_law() {
    // The generated Jacobians take the actuator forces as inputs and chain the law's
    // sensitivities (`Actuation::force_jacobian`): every variant (LQR with and without its
    // limit, saturated DVF) gets the generated exact Jacobian on all three generated entries;
    // their values are checked against Richardson differences and the generic Jacobians in
    // generated_perturbed.rs.
    for f in factories() {
        let base = model_of(f);
        let x = random_state(f, &base, 9);
        let n = x.len();
        let mut jac = vec![0.0; n * n];
        for (what, model) in variants(&base, 0.02) {
            let mut gen = f.dynamics(&model, &options(f)).unwrap();
            assert!(
                gen.jacobian(0.3, &x, &mut jac).unwrap(),
                "{} {what}",
                f.function()
            );
        }
    }
}
