//! `flexmb bench MODEL [--json]`: nanoseconds per right-hand-side evaluation on the generic and
//! the generated path, for every solution that has generated code (zero order, perturbed in the
//! model's first-order form, nonlinear), at the
//! same state (the model's initial state, at t = 0.5 s, so that the torquers act), median of
//! batches. A measurement for people, not a timed test.

use anyhow::{anyhow, Context, Result};
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

/// Median ns per `rhs` call over `batches` batches of `reps` calls.
fn ns_per_rhs(d: &mut dyn Dynamics, x: &[f64], reps: usize, batches: usize) -> Result<f64> {
    let mut dx = vec![0.0; x.len()];
    d.begin_segment(0.0, 1.0);
    for _ in 0..reps.min(100) {
        d.rhs(0.5, x, &mut dx).map_err(|e| anyhow!("{e}"))?;
    }
    let mut times = Vec::with_capacity(batches);
    for _ in 0..batches {
        let start = Instant::now();
        for _ in 0..reps {
            d.rhs(black_box(0.5), black_box(x), black_box(&mut dx))
                .map_err(|e| anyhow!("{e}"))?;
        }
        times.push(start.elapsed().as_nanos() as f64 / reps as f64);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

pub fn run(path: &Path, json: bool, reps: usize) -> Result<()> {
    let model = Model::from_file(path)?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let opts = Options::default();
    let mut rows = Vec::new();
    let mut n_x = Vec::new();
    for kind in flexmb::generated::SOLUTIONS {
        let sol = Solution::new(&model, kind, &opts);
        let mut generic = sol.dynamics;
        let mut generated = flexmb::generated::dynamics_for(&model, &text, kind, &opts)
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let x = sol.x0.as_slice();
        let gen_ns = ns_per_rhs(generated.as_mut(), x, reps, 31)?;
        // Fewer generic repetitions: it is the slow one.
        let gen_reps = (reps / 20).max(10);
        let generic_ns = ns_per_rhs(generic.as_mut(), x, gen_reps, 31)?;
        let name = match kind {
            SolutionKind::Zero => "zero",
            SolutionKind::Perturbed => "perturbed",
            SolutionKind::Nonlinear => "nonlinear",
        };
        n_x.push(format!("{name} {}", x.len()));
        rows.push((name, gen_ns, generic_ns, generic_ns / gen_ns));
    }
    if json {
        let sols: Vec<String> = rows
            .iter()
            .map(|(name, g, c, r)| {
                format!(
                    "\"{name}\": {{\"generated_rhs_ns\": {g:.1}, \"generic_rhs_ns\": {c:.1}, \
                     \"ratio\": {r:.2}}}"
                )
            })
            .collect();
        println!(
            "{{\"model\": \"{}\", \"solutions\": {{{}}}}}",
            model.name,
            sols.join(", ")
        );
    } else {
        println!(
            "{} (states: {}), median ns per right-hand side, same state:",
            model.name,
            n_x.join(", ")
        );
        println!("  solution   generated     generic    ratio");
        for (name, g, c, r) in &rows {
            println!("  {name:9}  {g:9.1}  {c:10.1}  {r:7.1}x");
        }
        println!(
            "  (perturbed: the model's first-order form, {:?})",
            model.simulation.first_order
        );
    }
    Ok(())
}
