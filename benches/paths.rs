//! Criterion benches of both paths for every shipped model and every solution with generated
//! code: one right-hand side at the model's initial state (t = 0.5 s), one RK4 step (1 ms, halved
//! while it diverges) and one DOP853 step (rtol 1e-8), generated and generic (`flexmb::measure`, the same timing as
//! `flexmb bench`).
//!
//! ```sh
//! cargo bench --bench paths               # all
//! cargo bench --bench paths -- three_beam # one model
//! ```

use criterion::{criterion_group, criterion_main, Criterion};
use flexmb::measure::{step_setup, time_rhs, time_steps, STEP_METHODS};
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution};
use std::time::Duration;

fn paths(c: &mut Criterion) {
    for kind in flexmb::generated::SOLUTIONS {
        for f in flexmb::generated::registry(kind) {
            let model = Model::from_str(f.model_text(), f.source()).expect("a shipped model");
            let opts = Options::default();
            let sol = Solution::new(&model, kind, &opts);
            let x0 = sol.x0.as_slice().to_vec();
            let mut generic = sol.dynamics;
            let mut generated = f.dynamics(&model, &opts).expect("its generated code");
            let solution = format!("{kind:?}").to_lowercase();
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

criterion_group!(benches, paths);
criterion_main!(benches);
