//! Cost of long chains against N: one right-hand side and one RK4 step (four right-hand
//! sides and the stage sums) of the zero-order and the nonlinear solution on the generic path,
//! for chains of 10, 20 and 50 flexible beams (`tests/common` `chain_model`, shared with the
//! momentum tests of `tests/chains.rs`). `cargo bench -p flexmb-runtime --bench chains`; the
//! bench names carry N.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use flexmb_runtime::integrate::{integrate, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use std::hint::black_box;
use std::time::Duration;

#[path = "../tests/common/mod.rs"]
mod common;

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("chains");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for n in [10, 20, 50] {
        let m = Model::from_str(&common::chain_model(n), "chain.toml").expect("chain model");
        for (kind, name) in [
            (SolutionKind::Zero, "zero"),
            (SolutionKind::Nonlinear, "nonlinear"),
        ] {
            let sol = Solution::new(&m, kind, &Options::default());
            let mut d = sol.dynamics;
            let x = sol.x0.as_slice().to_vec();
            let mut dx = vec![0.0; x.len()];
            println!("chain of {n} beams, {name}: {} states", x.len());
            g.bench_with_input(BenchmarkId::new(format!("{name}_rhs"), n), &n, |b, _| {
                b.iter(|| d.rhs(black_box(0.1), black_box(&x), &mut dx).unwrap())
            });
            // One RK4 step of 1 ms (the integrator's own work arrays included).
            let s = Settings::new(IntegratorKind::Rk4, 0.0, 0.0, 1e-3);
            g.bench_with_input(
                BenchmarkId::new(format!("{name}_rk4_step"), n),
                &n,
                |b, _| {
                    b.iter(|| {
                        integrate(d.as_mut(), &x, &[0.0, 1e-3], &s, &mut |_, _| Ok(())).unwrap()
                    })
                },
            );
        }
    }
    g.finish();
}

criterion_group!(chains, benches);
criterion_main!(chains);
