//! The CSV files of a run: `states.csv` (the columns of `flexmb_runtime::output`) and
//! `estimate.csv` (the observer's estimate).

use crate::run::{Run, Sample};
use anyhow::Result;
use flexmb_runtime::model::Model;
use flexmb_runtime::output::states_header;
use std::fmt::Write as _;
use std::path::Path;

/// Number of elastic coordinates of each body in a solution's output (zero for every body of a
/// zero-order run).
fn elastic_counts(model: &Model, samples: &[Sample]) -> Vec<usize> {
    match samples.first() {
        Some(s) => s.bodies.iter().map(|b| b.q.len()).collect(),
        None => vec![0; model.bodies.len()],
    }
}

pub(crate) fn write_states_csv(path: &Path, model: &Model, run: &Run) -> Result<()> {
    let mut out = String::new();
    out.push_str(&states_header(model, &elastic_counts(model, &run.samples)).join(","));
    out.push('\n');
    let mut row = Vec::new();
    for s in run.rows.iter().map(|&i| &run.samples[i]) {
        row.clear();
        row.push(s.t);
        for b in &s.bodies {
            row.extend(b.columns());
        }
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            let _ = write!(out, "{v:e}");
        }
        out.push('\n');
    }
    std::fs::write(path, out)?;
    Ok(())
}

/// `estimate.csv`: `t`, then the observer's estimate of every first-order state (output
/// feedback, `[control.observer]`), at the rows of `states.csv`.
pub(crate) fn write_estimate_csv(path: &Path, run: &Run) -> Result<()> {
    let mut out = String::from("t");
    for n in &run.estimate_names {
        let _ = write!(out, ",{n}");
    }
    out.push('\n');
    for &i in &run.rows {
        let _ = write!(out, "{:e}", run.samples[i].t);
        for v in &run.estimate[i] {
            let _ = write!(out, ",{v:e}");
        }
        out.push('\n');
    }
    std::fs::write(path, out)?;
    Ok(())
}
