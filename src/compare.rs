//! A perturbed run against the nonlinear reference, body by body: what `simulate --compare
//! nonlinear` prints and `report --perturbation` tabulates.

use crate::run::Run;
use flexmb_runtime::model::Model;
use std::fmt::Write as _;

/// How far a perturbed run is from the nonlinear reference, for one body: the largest
/// difference over the run of its angles (rad, max-norm), its tip position (m, Euclidean) and its
/// elastic coordinates (m, max-norm), and the reference's own range of each over the run (the
/// largest `max - min` of a component) for relative measures.
#[derive(Debug, Clone, Copy, Default)]
pub struct BodyDifference {
    pub angle: f64,
    pub tip: f64,
    pub q: f64,
    /// Largest |q| of the reference.
    pub q_max: f64,
    pub angle_range: f64,
    pub tip_range: f64,
    pub q_range: f64,
}

/// [`BodyDifference`] of every body, over the samples both runs have.
pub fn differences(model: &Model, pert: &Run, nl: &Run) -> Vec<BodyDifference> {
    (0..model.bodies.len())
        .map(|i| {
            let mut d = BodyDifference::default();
            let n_q = nl.samples.first().map_or(0, |s| s.bodies[i].q.len());
            let (mut lo, mut hi) = (
                vec![f64::INFINITY; 6 + n_q],
                vec![f64::NEG_INFINITY; 6 + n_q],
            );
            for (a, c) in pert.samples.iter().zip(&nl.samples) {
                let (x, y) = (&a.bodies[i], &c.bodies[i]);
                d.angle = d.angle.max((x.theta - y.theta).amax());
                d.tip = d.tip.max((x.tip - y.tip).norm());
                for (p, q) in x.q.iter().zip(&y.q) {
                    d.q = d.q.max((p - q).abs());
                    d.q_max = d.q_max.max(q.abs());
                }
                let vals = y.theta.iter().chain(y.tip.iter()).chain(y.q.iter());
                for (k, v) in vals.enumerate() {
                    lo[k] = lo[k].min(*v);
                    hi[k] = hi[k].max(*v);
                }
            }
            let range = |r: std::ops::Range<usize>| {
                r.map(|k| hi[k] - lo[k])
                    .filter(|v| v.is_finite())
                    .fold(0.0, f64::max)
            };
            d.angle_range = range(0..3);
            d.tip_range = range(3..6);
            d.q_range = range(6..6 + n_q);
            d
        })
        .collect()
}

/// The largest difference between a perturbed run and the nonlinear reference, per body.
pub fn difference_report(model: &Model, pert: &Run, nl: &Run) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "perturbed vs nonlinear (largest difference over the run, {}):",
        pert.label()
    );
    for (b, d) in model.bodies.iter().zip(differences(model, pert, nl)) {
        let elastic = if d.q_max > 0.0 {
            format!(", q {:.3e} m (largest |q| {:.3e} m)", d.q, d.q_max)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "  {:<12} angles {:.3e} deg, tip {:.3e} m{elastic}",
            b.name,
            d.angle.to_degrees(),
            d.tip
        );
    }
    s
}
