//! Criterion benches of both paths for every shipped model and every solution with generated
//! code: one right-hand side at the model's initial state (t = 0.5 s), one RK4 step (1 ms, halved
//! while it diverges) and one DOP853 step (rtol 1e-8), generated and generic (`flexmb::measure`, the same timing as
//! `flexmb bench`); and the whole perturbed maneuver (`<model>/maneuver`, see [`maneuver`]).
//!
//! ```sh
//! cargo bench --bench paths               # all
//! cargo bench --bench paths -- three_beam # one model
//! cargo bench --bench paths -- maneuver   # the 10 s perturbed maneuvers only
//! ```

use criterion::{criterion_group, criterion_main, Criterion};
use flexmb::measure::{step_setup, time_maneuver, time_rhs, time_steps, STEP_METHODS};
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::{FirstOrder, Totals};
use flexmb_runtime::integrate::{output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use std::time::Duration;

fn paths(c: &mut Criterion) {
    for kind in flexmb::generated::SOLUTIONS {
        for f in flexmb::generated::registry(kind) {
            let model = Model::from_str(f.model_text(), f.source()).expect("a shipped model");
            // A perturbed entry is one first-order form; both paths run that form.
            let opts = Options {
                first_order: f.form(),
                ..Options::default()
            };
            let sol = Solution::new(&model, kind, &opts);
            let x0 = sol.x0.as_slice().to_vec();
            let mut generic = sol.dynamics;
            let mut generated = f.dynamics(&model, &opts).expect("its generated code");
            let solution = match f.form() {
                Some(form) => format!("{kind:?}_{form:?}").to_lowercase(),
                None => format!("{kind:?}").to_lowercase(),
            };
            let mut group = c.benchmark_group(format!("{}/{solution}", f.name()));
            group.warm_up_time(Duration::from_millis(500));
            group.measurement_time(Duration::from_secs(2));
            group.sample_size(20);
            let mut paths: [(&str, &mut Box<dyn Dynamics>); 2] =
                [("generated", &mut generated), ("generic", &mut generic)];
            for (path, d) in paths.iter_mut() {
                group.bench_function(format!("rhs/{path}"), |b| {
                    b.iter_custom(|n| time_rhs(d.as_mut(), &x0, n as usize).unwrap())
                });
            }
            for (method, name) in STEP_METHODS {
                let (settings, window) = step_setup(generic.as_mut(), &x0, method, 20).unwrap();
                let mut paths: [(&str, &mut Box<dyn Dynamics>); 2] =
                    [("generated", &mut generated), ("generic", &mut generic)];
                for (path, d) in paths.iter_mut() {
                    // One iteration = one step: the time of a window, per accepted step.
                    group.bench_function(format!("{name}_step/{path}"), |b| {
                        b.iter_custom(|n| {
                            let (t, steps) =
                                time_steps(d.as_mut(), &x0, window, &settings).unwrap();
                            t.mul_f64(n as f64 / steps as f64)
                        })
                    });
                }
            }
            group.finish();
        }
    }
}

/// The 10 s maneuver on the generated perturbed path (control on, the model's
/// first-order form), each shipped model with a perturbed solution: the whole run over the
/// `states.csv` grid at the model's integrator, with DOP853 at the model's tolerances and with
/// ETDRK4 at a quarter of the output step (where that step does not stop the run: `flexmb
/// bench` says why where it does), with the output rows (`first_order::Totals`) and without
/// (`flexmb bench` prints the error of each against a tight reference).
fn maneuver(c: &mut Criterion) {
    for f in flexmb::generated::registry(SolutionKind::Perturbed) {
        let model = Model::from_str(f.model_text(), f.source()).expect("a shipped model");
        if f.form() != Some(model.simulation.first_order) {
            continue;
        }
        let opts = Options {
            control: Some(true),
            ..Options::default()
        };
        let sol = Solution::new(&model, SolutionKind::Perturbed, &opts);
        let x0 = sol.x0.as_slice().to_vec();
        let mut d = f.dynamics(&model, &opts).expect("its generated code");
        let mut totals = Totals::new(&FirstOrder::new(&model, model.simulation.first_order));
        let sim = &model.simulation;
        let grid = output_grid(sim.t_end, sim.output_step.min(sim.t_end));
        let mut group = c.benchmark_group(format!("{}/maneuver", f.name()));
        group.warm_up_time(Duration::from_millis(500));
        group.measurement_time(Duration::from_secs(3));
        group.sample_size(10);
        let mut rows = Vec::new();
        // DOP853 once where it is the model's integrator (spin_up's): a second run of the same
        // name stopped the whole bench (Criterion's IDs are unique within a group).
        let mut methods = vec![sim.integrator];
        if sim.integrator != IntegratorKind::Dop853 {
            methods.push(IntegratorKind::Dop853);
        }
        let mut candidates: Vec<Settings> = (methods.into_iter())
            .map(|m| Settings::new(m, sim.rtol, sim.atol, sim.dt))
            .collect();
        candidates.push(Settings::new(
            IntegratorKind::Etdrk4,
            0.0,
            0.0,
            sim.output_step / 4.0,
        ));
        // A run that stops is not timed (it would stop the whole bench): ETDRK4's step may be
        // too long for a scene, and spin_up_linear stops by design (README, "Spin-up").
        let mut runs = Vec::new();
        for s in candidates {
            match time_maneuver(d.as_mut(), &x0, &grid, &s, None, &mut rows) {
                Ok(_) => runs.push(s),
                Err(e) => eprintln!("{}: {} stops, not timed: {e}", f.name(), s.method.name()),
            }
        }
        for settings in runs {
            let method = settings.method;
            for output in [true, false] {
                let name = format!(
                    "{}_{}",
                    method.name(),
                    if output { "output" } else { "no_output" }
                );
                group.bench_function(name, |b| {
                    b.iter_custom(|n| {
                        (0..n)
                            .map(|_| {
                                let t = output.then_some(&mut totals);
                                time_maneuver(d.as_mut(), &x0, &grid, &settings, t, &mut rows)
                                    .unwrap()
                                    .0
                            })
                            .sum()
                    })
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, paths, maneuver);
criterion_main!(benches);
