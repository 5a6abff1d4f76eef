//! Output feedback on the generated path: the LQR on a Kalman-Bucy estimate
//! (`observer::OutputFeedback`, a law with a state of its own) run by the generated scenes, which
//! carry the estimate after their fixed-size state, `[plant; x^]`, as the generic solutions do.
//! On `models/control/three_beam_observer.toml` (three_beam_lqr.toml with `[control.observer]`,
//! soft weights), generated against generic: the right-hand sides at random states (plant and
//! estimate) of the nonlinear and both perturbed entries, and trajectories to the integrator's
//! tolerance; the exact Jacobian falls back to finite differences on both paths.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::FirstOrderForm;
use flexmb_runtime::generated::SceneFactory;
use flexmb_runtime::integrate::{output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{ControlLaw, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution};

mod common;
use common::{
    largest_relative_difference, model_of, random_nonlinear_state, random_perturbed_state,
    read_csv, rel_inf, run_ok, stream, trajectory, trajectory_difference,
};

/// The shipped observer model's generated entries: nonlinear, perturbed free joint, paper.
fn factories() -> [&'static (dyn SceneFactory + Sync); 3] {
    let name = "three_beam_observer";
    [
        flexmb::generated::find(name).expect("models/control/ is generated"),
        flexmb::generated::find_perturbed(name, FirstOrderForm::FreeJoint).unwrap(),
        flexmb::generated::find_perturbed(name, FirstOrderForm::Paper).unwrap(),
    ]
}

fn options(f: &(dyn SceneFactory + Sync)) -> Options {
    Options {
        first_order: f.form(),
        ..Options::default()
    }
}

/// The plant's dimension of `f`'s solution (the generic one without the law's state).
fn plant_dim(f: &(dyn SceneFactory + Sync), model: &Model) -> usize {
    match f.form() {
        Some(form) => flexmb_runtime::first_order::FirstOrder::new(model, form).dim(),
        None => Nonlinear::new(model).layout.dim(),
    }
}

/// A random plant state of `f`'s solution on the scene's manifold, then a random estimate of
/// `n_z` entries (a few cm and cm/s, as the elastic coordinates of the random plant).
fn random_state(f: &(dyn SceneFactory + Sync), model: &Model, n_z: usize, seed: u64) -> Vec<f64> {
    let mut x = match f.form() {
        Some(form) => random_perturbed_state(model, form, seed),
        None => random_nonlinear_state(model, &Nonlinear::new(model), seed),
    };
    let mut r = stream(seed + 1000);
    x.extend((0..n_z).map(|_| 0.02 * r()));
    x
}

fn largest(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Entry `f` (with an observer) generated against generic: the right-hand sides at random
/// states (plant and estimate), then 0.2 s of the maneuver from the model's initial state and
/// estimate (off by 1 cm on every elastic coordinate). Without the force limit, so that (a) the
/// forces are linear in the estimate and every difference in how the estimate reaches the plant
/// shows (a saturated force would hide it), and (b) the rhs is smooth between the LQR table's
/// nodes, which are breakpoints of the run: the integrator's error estimate then holds and the
/// two paths must agree to the tolerance (the saturated law runs in the CLI test below).
fn check_entry(f: &'static (dyn SceneFactory + Sync)) {
    let mut model = model_of(f);
    assert_eq!(model.control.law, ControlLaw::Lqr);
    assert!(model.lqr.as_ref().is_some_and(|l| l.observer.is_some()));
    assert!(model.force_limit.is_some());
    model.force_limit = None;
    // Over 0.2 s: the LQR's horizon with it (the designs are most of the test's time).
    model.simulation.t_end = 0.2;
    let opts = options(f);
    let sol = Solution::try_new(&model, f.solution(), &opts).unwrap_or_else(|e| panic!("{e}"));
    let mut generic = sol.dynamics;
    let mut gen = f.dynamics(&model, &opts).unwrap();
    let np = plant_dim(f, &model);
    let n = generic.dim();
    assert!(n > np, "the generic solution carries the estimate");
    assert_eq!(gen.dim(), n, "{}: [plant; x^] on both paths", f.function());
    assert_eq!(sol.x0.len(), n);
    let n_z = n - np;
    // The same state names (the CSV's columns and estimate.csv's come from them).
    for i in [0, np - 1, np, n - 1] {
        assert_eq!(gen.state_name(i), generic.state_name(i), "{i}");
    }
    let (mut worst_plant, mut worst_est, mut reads) = (0.0f64, 0.0f64, 0.0f64);
    for seed in 700..708 {
        let t = 0.025 * (seed - 700) as f64;
        let x = random_state(f, &model, n_z, seed);
        let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
        generic.begin_segment(t, t + 0.01);
        gen.begin_segment(t, t + 0.01);
        generic.rhs(t, &x, &mut d1).unwrap();
        gen.rhs(t, &x, &mut d2).unwrap();
        // The plant: the generated equations against the generic assembly (the bounds of
        // generated_law.rs: the solve adds the mass matrix's conditioning to 1e-12).
        let e = rel_inf(&d2[..np], &d1[..np]);
        worst_plant = worst_plant.max(e);
        let bound = if f.form() == Some(FirstOrderForm::Paper) {
            3e-9
        } else {
            1e-9
        };
        assert!(e < bound, "{} seed {seed}: plant {e:.2e}", f.function());
        // The estimate's rate: the same law on the same (plant, estimate, forces), so it agrees
        // to rounding; and it is not zero (the observer moves).
        let e = rel_inf(&d2[np..], &d1[np..]);
        worst_est = worst_est.max(e);
        assert!(largest(&d1[np..]) > 1e-3, "seed {seed}: x^' = 0");
        assert!(e < 1e-12, "{} seed {seed}: estimate {e:.2e}", f.function());
        // The plant reads the estimate (the forces are the LQR's on x^, not on the plant):
        // another estimate moves the plant's rates on the generated path.
        let mut y = x.clone();
        for v in &mut y[np..] {
            *v = -*v;
        }
        let mut d3 = vec![0.0; n];
        gen.rhs(t, &y, &mut d3).unwrap();
        let moved: Vec<f64> = d3[..np].iter().zip(&d2[..np]).map(|(a, b)| a - b).collect();
        reads = reads.max(largest(&moved));
    }
    println!(
        "{:28}: generated vs generic rhs, plant {worst_plant:.2e}, estimate {worst_est:.2e} \
         relative; the plant's rates move by up to {reads:.2e} with the estimate",
        f.function()
    );
    assert!(
        reads > 1e-6,
        "{}: the estimate drives the forces",
        f.function()
    );
    // The exact Jacobian does not cover the law's state: finite differences on both.
    let x = random_state(f, &model, n_z, 9);
    let mut jac = vec![0.0; n * n];
    assert!(!gen.jacobian(0.1, &x, &mut jac).unwrap());
    assert!(!generic.jacobian(0.1, &x, &mut jac).unwrap());

    // The trajectory, DOP853 at rtol 1e-9: both paths to 1e-7 (|a - b| / (1 + |a|)).
    let settings = Settings::new(IntegratorKind::Dop853, 1e-9, 1e-11, 0.01);
    let grid = output_grid(0.2, 0.02);
    let x0 = sol.x0.as_slice();
    let (worst, a, sa, sb) =
        trajectory_difference(generic.as_mut(), gen.as_mut(), x0, &grid, &settings);
    // The estimate moves away from its start (it follows the plant).
    let est_moved = a.last().unwrap()[np..]
        .iter()
        .zip(&x0[np..])
        .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
    println!(
        "{:28}: 0.2 s, dop853 rtol 1e-9: generated vs generic {worst:.2e}; steps {} vs {}, \
         rejected {} vs {}; the estimate moved by up to {est_moved:.2e}",
        f.function(),
        sa.steps,
        sb.steps,
        sa.rejected,
        sb.rejected
    );
    assert!(est_moved > 1e-4, "{}: the estimate moves", f.function());
    // What the generic path itself moves from rtol 1e-9 to 1e-10 (the observer's fast gains
    // amplify a step taken differently; the paper form's rhs agree to ~6e-10 only).
    let tight = Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.01);
    let own = largest_relative_difference(&a, &trajectory(generic.as_mut(), x0, &grid, &tight).0);
    println!("{:28}: generic rtol 1e-9 vs 1e-10 {own:.2e}", f.function());
    assert!(
        worst < (10.0 * own).max(1e-7),
        "{}: trajectories differ by {worst:.2e} (the generic path's own {own:.2e})",
        f.function()
    );
}

#[test]
fn nonlinear_output_feedback_runs_alike_on_both_paths() {
    check_entry(factories()[0]);
}

#[test]
fn perturbed_free_joint_output_feedback_runs_alike_on_both_paths() {
    check_entry(factories()[1]);
}

#[test]
fn perturbed_paper_output_feedback_runs_alike_on_both_paths() {
    check_entry(factories()[2]);
}

/// `estimate.csv` of `flexmb simulate MODEL --solution SOLUTION --path PATH` over 0.05 s.
fn cli_estimate(solution: &str, path: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let out = tempfile::tempdir().unwrap();
    run_ok(
        &[
            "simulate",
            "models/control/three_beam_observer.toml",
            "--solution",
            solution,
            "--path",
            path,
            "--t-end",
            "0.05",
            "--no-plots",
            "--no-compare-control",
            "--quiet",
        ],
        out.path(),
    );
    read_csv(&out.path().join("estimate.csv"))
}

#[test]
fn simulate_on_the_generated_path_writes_the_estimate() {
    // `flexmb simulate --path generated` runs the output feedback and writes estimate.csv with
    // the generic run's columns and rows. The shipped model saturates its forces at 1 N: the
    // rhs has kinks the error estimate does not see (generated_law.rs), so the values agree to
    // the integrator's accuracy across them, not to its tolerance: 1e-5 (|a - b| / (1 + |a|))
    // over 0.05 s at the model's DP45, rtol 1e-8 (the exact agreement, on the smooth law, is
    // checked above). Perturbed solution (the nonlinear one runs the same scene code above).
    let (gh, gen) = cli_estimate("perturbed", "generated");
    let (rh, generic) = cli_estimate("perturbed", "generic");
    assert_eq!(gh, rh, "the columns");
    assert!(rh.len() > 10 && rh[1].starts_with("x_hat."), "{rh:?}");
    assert_eq!(gen.len(), generic.len(), "the rows");
    let mut worst = 0.0f64;
    for (a, b) in generic.iter().zip(&gen) {
        for (u, v) in a.iter().zip(b) {
            worst = worst.max((u - v).abs() / (1.0 + u.abs()));
        }
    }
    let moved = generic
        .last()
        .unwrap()
        .iter()
        .zip(&generic[0])
        .skip(1)
        .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()));
    println!(
        "simulate --solution perturbed, 0.05 s: estimate.csv generated vs generic {worst:.2e} \
         ({} rows; the estimate moved by up to {moved:.2e})",
        gen.len()
    );
    assert!(moved > 1e-4, "the estimate moves");
    assert!(worst < 1e-5, "{worst:.2e}");
}

#[test]
fn the_observer_model_has_the_equations_of_three_beam_lqr() {
    // three_beam_observer.toml is three_beam_lqr.toml with `[control.observer]`: the same scene,
    // so the same generated functions (the tests over every shipped model that run the law on
    // plant-sized states check three_beam_lqr's and leave this one out, `common::has_observer`).
    let lqr = [
        flexmb::generated::find("three_beam_lqr").unwrap(),
        flexmb::generated::find_perturbed("three_beam_lqr", FirstOrderForm::FreeJoint).unwrap(),
        flexmb::generated::find_perturbed("three_beam_lqr", FirstOrderForm::Paper).unwrap(),
    ];
    for (f, g) in factories().into_iter().zip(lqr) {
        assert_eq!(f.sizes(), g.sizes(), "{}", f.function());
        assert_eq!(f.operations(), g.operations(), "{}", f.function());
        assert_eq!(f.free(), g.free());
        let model = model_of(g);
        let (n_x, n_tau, n_act, _) = f.sizes();
        let x: Vec<f64> = match f.form() {
            Some(form) => random_perturbed_state(&model, form, 3),
            None => random_nonlinear_state(&model, &Nonlinear::new(&model), 3),
        };
        assert_eq!(x.len(), n_x);
        let tau = vec![7.0; n_tau];
        let force = vec![0.3; n_act];
        assert_eq!(f.evaluate(&x, &tau, &force), g.evaluate(&x, &tau, &force));
        assert_eq!(f.sensors(&x), g.sensors(&x));
    }
}
