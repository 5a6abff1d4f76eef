//! The closed-loop eigenvalues of the first-order linearization (`control::modes`) against the
//! energy of the nonlinear run: where the eigenvalues say a mode grows at `sigma` (1/s), the
//! nonlinear model under the same law, started near rest with the maneuver off, gains elastic
//! energy at `2 sigma`; where they say every mode decays, its energy decays at twice the
//! slowest rate. The LQR is the law as the nonlinear run applies it: designed on the paper's
//! form, which calls it stable.

use flexmb_runtime::control::modes::{closed_loop, Verdict};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use nalgebra::DVector;

/// The elastic energy `sum_s 1/2 p^T M_qq p + 1/2 q^T K_qq q` of the nonlinear run of `model`
/// (its own law, no maneuver torque) at every `step` up to `t_end`.
fn nonlinear_energy(model: &Model, t_end: f64, step: f64) -> (Vec<f64>, Vec<f64>) {
    let sol = Solution::new(model, SolutionKind::Nonlinear, &Options::default());
    let mut d = sol.dynamics;
    let nl = Nonlinear::new(model);
    let lay = &nl.layout;
    let np = lay.n_pos();
    let grid = output_grid(t_end, step);
    let mut energy = Vec::new();
    integrate(
        d.as_mut(),
        sol.x0.as_slice(),
        &grid,
        &Settings::new(IntegratorKind::Dop853, 1e-10, 1e-14, 0.0),
        &mut |_, x| {
            let mut e = 0.0;
            for (s, sub) in nl.subs.iter().enumerate() {
                let n = lay.n_q[s];
                let q = DVector::from_column_slice(&x[lay.q(s)..lay.q(s) + n]);
                let p = DVector::from_column_slice(&x[np + lay.v_p(s)..np + lay.v_p(s) + n]);
                e += 0.5 * p.dot(&(&sub.ig.m_q * &p)) + 0.5 * q.dot(&(&sub.ig.k_q * &q));
            }
            energy.push(e);
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (grid, energy)
}

/// `sigma` from the energy: `ln(E2 / E1) / (2 (t2 - t1))`, `E1`, `E2` the largest energies over
/// the windows of length `w` that end at `t_end / 2` and at `t_end` (a window over a period or
/// more of the slowest mode, so that the energy's exchange between strain and motion drops out).
fn energy_rate(t: &[f64], e: &[f64], w: f64) -> f64 {
    let t_end = t[t.len() - 1];
    let window = |end: f64| {
        (t.iter().zip(e))
            .filter(|(&s, _)| s > end - w - 1e-9 && s <= end + 1e-9)
            .map(|(_, &v)| v)
            .fold(0.0, f64::max)
    };
    (window(t_end) / window(t_end / 2.0)).ln() / (2.0 * (t_end / 2.0))
}

/// The largest growth rate of an elastic mode in the closed loop at `t = 0`.
fn largest_growth(v: &Verdict) -> f64 {
    v.closed[0]
        .elastic
        .iter()
        .map(|m| m.growth())
        .fold(f64::MIN, f64::max)
}

/// `text` with its maneuver torque off (the run stays near rest) and `initial` on `body`'s
/// table.
fn near_rest(text: &str, body: &str, initial: &str) -> Model {
    let mut doc: toml::Value = toml::from_str(text).unwrap();
    for t in doc["torquer"].as_array_mut().into_iter().flatten() {
        t["profile"] = toml::from_str::<toml::Value>(
            "p = { kind = \"bang_bang\", amplitude = 0.0, switch = 2.0, end = 4.0 }",
        )
        .unwrap()["p"]
            .clone();
    }
    if let Some(t) = doc.as_table_mut() {
        t.remove("maneuver");
    }
    for b in doc["body"].as_array_mut().unwrap() {
        if b["name"].as_str() == Some(body) {
            let i = toml::from_str::<toml::Value>(&format!("i = {initial}")).unwrap()["i"].clone();
            b.as_table_mut().unwrap().insert("initial".into(), i);
        }
    }
    Model::from_str(&toml::to_string(&doc).unwrap(), "near_rest.toml").unwrap()
}

#[test]
fn the_three_beam_laws_growth_is_the_nonlinear_runs() {
    // The shipped example's direct velocity feedback (gain 0.5 N s/m) at rest.
    let text = include_str!("../../models/three_beam.toml");
    let model = near_rest(text, "beam2", "{ q = [1e-4, 0.0, 0.0] }");
    let v = closed_loop(&model, FirstOrderForm::FreeJoint)
        .unwrap()
        .unwrap();
    assert!(
        !v.stable(),
        "the eigenvalues call the three-beam law stable"
    );
    let sigma = largest_growth(&v);
    let (t, e) = nonlinear_energy(&model, 30.0, 0.01);
    let measured = energy_rate(&t, &e, 2.0);
    println!("three_beam: eigenvalue growth {sigma:.4} 1/s, nonlinear energy {measured:.4} 1/s");
    assert!(
        (measured - sigma).abs() < 0.05 * sigma,
        "growth {sigma} 1/s from the eigenvalues, {measured} 1/s from the nonlinear energy"
    );
}

#[test]
fn collocated_feedback_on_a_clamped_beam_damps_as_its_eigenvalues_say() {
    let text = "name = \"clamped\"\n[simulation]\nt_end = 1.0\noutput_step = 0.1\n\
        [[body]]\nname = \"arm\"\nkind = \"beam\"\nfixed = true\nlength = 5.0\n\
        diameter = 0.032\ndensity = 2700.0\nyoungs_modulus = 70e9\nxi = [0.0, 1.0]\n\
        bending = [\"y\"]\nshape_functions = [\"CF1\", \"CF2\", \"CF3\"]\n\
        initial = { q = [1e-3, 1e-4, 0.0] }\n\
        [[actuator]]\nname = \"tip\"\nbody = \"arm\"\nat_xi = 1.0\ndirection = [0.0, 1.0, 0.0]\n\
        [control]\nlaw = \"direct_velocity_feedback\"\ngain = 2.0\nenabled = true\n";
    let model = Model::from_str(text, "clamped.toml").unwrap();
    let v = closed_loop(&model, FirstOrderForm::FreeJoint)
        .unwrap()
        .unwrap();
    assert!(
        v.stable(),
        "collocated feedback called unstable: {:?}",
        v.growing()
    );
    let sigma = largest_growth(&v);
    assert!(sigma < 0.0, "{sigma}");
    let (t, e) = nonlinear_energy(&model, 40.0, 0.005);
    let measured = energy_rate(&t, &e, 1.0);
    println!("clamped: eigenvalue growth {sigma:.4} 1/s, nonlinear energy {measured:.4} 1/s");
    assert!(
        (measured - sigma).abs() < 0.05 * sigma.abs(),
        "decay {sigma} 1/s from the eigenvalues, {measured} 1/s from the nonlinear energy"
    );
}

#[test]
fn velocity_feedback_on_a_free_hinged_beam_grows_as_its_eigenvalues_say() {
    // A hub with an arm on a free (spherical) hinge, a tip actuator under direct velocity
    // feedback: the elastic velocity it measures is relative to the arm's axes, which turn on
    // the hinge, so the loop is not collocated and the second mode grows at every gain.
    let text = "name = \"hub_arm\"\n[simulation]\nt_end = 1.0\noutput_step = 0.1\n\
        [[body]]\nname = \"hub\"\nkind = \"rigid\"\nmass = 50.0\n\
        center_of_mass = [0.0, 0.0, 0.0]\ninertia_diag = [5.0, 5.0, 5.0]\n\
        [[body]]\nname = \"arm\"\nkind = \"beam\"\nparent = \"hub\"\nhinge = [0.5, 0.0, 0.0]\n\
        length = 5.0\ndiameter = 0.032\ndensity = 2700.0\nyoungs_modulus = 70e9\n\
        xi = [0.0, 1.0]\nbending = [\"y\"]\nshape_functions = [\"CF1\", \"CF2\", \"CF3\"]\n\
        initial = { q = [1e-6, 1e-6, 0.0] }\n\
        [[actuator]]\nname = \"tip\"\nbody = \"arm\"\nat_xi = 1.0\ndirection = [0.0, 1.0, 0.0]\n\
        [control]\nlaw = \"direct_velocity_feedback\"\ngain = 0.5\nenabled = true\n";
    let model = Model::from_str(text, "hub_arm.toml").unwrap();
    let v = closed_loop(&model, FirstOrderForm::FreeJoint)
        .unwrap()
        .unwrap();
    let growing = v.growing();
    assert!(!v.stable() && growing[0].by_the_law, "{growing:?}");
    assert_eq!(growing[0].dominant[0], "arm.q.1", "{growing:?}");
    let sigma = largest_growth(&v);
    let (t, e) = nonlinear_energy(&model, 20.0, 0.002);
    let measured = energy_rate(&t, &e, 1.0);
    println!("hub_arm: eigenvalue growth {sigma:.4} 1/s, nonlinear energy {measured:.4} 1/s");
    assert!(
        (measured - sigma).abs() < 0.05 * sigma,
        "growth {sigma} 1/s from the eigenvalues, {measured} 1/s from the nonlinear energy"
    );
}

#[test]
fn the_lqr_as_the_nonlinear_run_applies_it_grows_as_its_eigenvalues_say() {
    // The LQR of the three-beam example, designed on the paper's form as a run designs it,
    // without its force limit; on the free-joint linearization it is the run's gain on the
    // nonlinear deviation seen from the free-joint state.
    let text = include_str!("../../models/control/three_beam_lqr.toml");
    let mut model = near_rest(text, "beam2", "{ q = [1e-9, 0.0, 0.0] }");
    model.force_limit = None;
    model.simulation.t_end = 6.0;
    let v = closed_loop(&model, FirstOrderForm::FreeJoint)
        .unwrap()
        .unwrap();
    let paper = closed_loop(&model, FirstOrderForm::Paper).unwrap().unwrap();
    let sigma = largest_growth(&v);
    let (t, e) = nonlinear_energy(&model, 6.0, 0.002);
    let measured = energy_rate(&t, &e, 1.0);
    println!(
        "three_beam_lqr: eigenvalue growth {sigma:.4} 1/s (free joint; paper's form {:.4}), \
         nonlinear energy {measured:.4} 1/s",
        largest_growth(&paper)
    );
    // The paper's form, on which the law was designed, calls it stable; the free-joint form,
    // which the nonlinear run follows, does not.
    assert!(paper.stable() && !v.stable() && v.disagrees(&paper));
    assert!(
        (measured - sigma).abs() < 0.05 * sigma,
        "growth {sigma} 1/s from the eigenvalues, {measured} 1/s from the nonlinear energy"
    );
}
