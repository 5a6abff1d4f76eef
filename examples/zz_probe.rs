use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use std::hint::black_box;
fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("models/three_beam.toml".into());
    let m = Model::from_file(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let opts = Options::default();
    let sol = Solution::new(&m, SolutionKind::Zero, &opts);
    let mut d = flexmb::generated::dynamics_for(&m, &text, SolutionKind::Zero, &opts).unwrap();
    let x = sol.x0.as_slice().to_vec();
    let mut dx = vec![0.0; x.len()];
    d.begin_segment(0.0, 1.0);
    let n = 20_000_000;
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        d.rhs(black_box(0.5), black_box(&x), black_box(&mut dx))
            .unwrap();
    }
    println!("{:.1} ns", t0.elapsed().as_nanos() as f64 / n as f64);
}
