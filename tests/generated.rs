//! The generated path against the generic reference, on every shipped model: the projected
//! system (18)-(28) and the kinematic rows (19) at random states, the solved right-hand sides,
//! and a three-beam trajectory.

use flexmb::generated::NONLINEAR;
use flexmb_runtime::control::Feedback;
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::integrate::{integrate, IntegratorKind, Settings};
use flexmb_runtime::model::{ControlLaw, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::Options;

/// A deterministic pseudo-random state: angles with |theta_2| < 1 rad (away from the
/// singularity of eq. 81), elastic coordinates of a few cm, rates of order 1.
fn random_state(nl: &Nonlinear, seed: u64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let lay = &nl.layout;
    let np = lay.n_pos();
    (0..lay.dim())
        .map(|i| {
            let j = i % np;
            let r = rnd();
            if j < 3 {
                r * 5.0
            } else if j < 3 + 3 * lay.n_bodies {
                if i < np {
                    r * 1.0
                } else {
                    r * 0.5
                }
            } else {
                r * 0.05
            }
        })
        .collect()
}

fn rel_inf(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn model_of(f: &(dyn flexmb_runtime::generated::SceneFactory + Sync)) -> Model {
    Model::from_str(f.model_text(), f.source()).expect("shipped model is valid")
}

#[test]
fn every_shipped_model_has_generated_code() {
    let mut names: Vec<String> = std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/models"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
        .map(|e| Model::from_file(e.path()).unwrap().name)
        .collect();
    names.sort();
    let mut generated: Vec<String> = NONLINEAR.iter().map(|f| f.name().to_string()).collect();
    generated.sort();
    assert_eq!(names, generated);
    for f in NONLINEAR {
        println!("{}: {} arithmetic operations", f.name(), f.operations());
    }
}

#[test]
fn projected_system_matches_generic_at_random_states() {
    for f in NONLINEAR {
        let model = model_of(*f);
        let nl = Nonlinear::new(&model);
        let fb = Feedback::from_model(&model);
        let on = fb.enabled && fb.law == ControlLaw::DirectVelocityFeedback;
        let gain: Vec<f64> = fb.gains.iter().map(|&g| if on { g } else { 0.0 }).collect();
        let free = f.free();
        let np = nl.layout.n_pos();
        for seed in 0..20 {
            let t = 0.37 * seed as f64;
            let x = random_state(&nl, seed);
            let tau: Vec<f64> = nl
                .torquers
                .iter()
                .map(|(_, p)| nl.torque_value(p, t))
                .collect();
            let mut dx = vec![0.0; x.len()];
            let (a, b) = nl.assemble(t, &x, &mut dx).unwrap();
            let (kin, mass, rhs) = f.evaluate(&x, &tau, &gain);
            let tri: Vec<f64> = (0..free.len())
                .flat_map(|i| (0..=i).map(move |j| (i, j)))
                .map(|(i, j)| a[(free[i], free[j])])
                .collect();
            let bf: Vec<f64> = free.iter().map(|&i| b[i]).collect();
            let (ek, em, er) = (
                rel_inf(&kin, &dx[..np]),
                rel_inf(&mass, &tri),
                rel_inf(&rhs, &bf),
            );
            assert!(
                ek < 1e-12 && em < 1e-12 && er < 1e-12,
                "{} seed {seed}: kinematic rows {ek:.2e}, mass {em:.2e}, rhs {er:.2e}",
                f.name()
            );
            // The locked velocities are exactly those the generic model holds.
            let locked: Vec<usize> = (0..np).filter(|i| !free.contains(i)).collect();
            assert_eq!(locked, nl.locked);
        }
    }
}

#[test]
fn solved_rhs_matches_generic_at_random_states() {
    for f in NONLINEAR {
        let model = model_of(*f);
        for control in [true, false] {
            let opts = Options {
                control: Some(control),
                torque_scale: 1.5,
                ..Options::default()
            };
            let sol = flexmb_runtime::solution::Solution::new(
                &model,
                flexmb_runtime::solution::SolutionKind::Nonlinear,
                &opts,
            );
            let mut generic = sol.dynamics;
            let mut gen = f.nonlinear(&model, &opts).unwrap();
            assert_eq!(gen.dim(), generic.dim());
            let nl = Nonlinear::new(&model);
            for seed in 100..110 {
                let t = 0.29 * (seed - 100) as f64;
                let x = random_state(&nl, seed);
                let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                generic.rhs(t, &x, &mut d1).unwrap();
                gen.rhs(t, &x, &mut d2).unwrap();
                // The solve adds the mass matrix's conditioning to the 1e-12 of the system.
                let e = rel_inf(&d2, &d1);
                assert!(
                    e < 1e-9,
                    "{} seed {seed} control {control}: {e:.2e}",
                    f.name()
                );
            }
        }
    }
}

#[test]
fn three_beam_trajectory_matches_generic_to_the_tolerance() {
    let f = flexmb::generated::find("three_beam").expect("three_beam is shipped");
    let model = model_of(f);
    let opts = Options::default();
    let sol = flexmb_runtime::solution::Solution::new(
        &model,
        flexmb_runtime::solution::SolutionKind::Nonlinear,
        &opts,
    );
    let mut generic = sol.dynamics;
    let mut gen = f.nonlinear(&model, &opts).unwrap();
    let settings = Settings::new(IntegratorKind::Dp45, 1e-9, 1e-11, 0.01);
    let grid: Vec<f64> = (0..=50).map(|i| i as f64 * 0.02).collect();
    let run = |d: &mut dyn Dynamics| {
        let mut out = Vec::new();
        let stats = integrate(d, sol.x0.as_slice(), &grid, &settings, &mut |_, x| {
            out.push(x.to_vec());
            Ok(())
        })
        .unwrap();
        (out, stats)
    };
    let (a, sa) = run(generic.as_mut());
    let (b, sb) = run(gen.as_mut());
    let mut worst = 0.0f64;
    for (xa, xb) in a.iter().zip(&b) {
        for (u, v) in xa.iter().zip(xb) {
            worst = worst.max((u - v).abs() / (1.0 + u.abs()));
        }
    }
    println!(
        "three_beam 1 s: max difference {worst:.2e}; steps {} vs {}",
        sa.steps, sb.steps
    );
    assert!(worst < 1e-7, "trajectories differ by {worst:.2e}");
    // The state moved (the maneuver torque acts from t = 0).
    assert!(a
        .last()
        .unwrap()
        .iter()
        .zip(&a[0])
        .any(|(u, v)| (u - v).abs() > 1e-3));
}
