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

/// The table of `states.csv`: its column names, and its rows one after the other (`t` first in
/// each).
pub fn states_table(model: &Model, run: &Run) -> (Vec<String>, Vec<f64>) {
    let header = states_header(model, &elastic_counts(model, &run.samples));
    let mut values = Vec::with_capacity(run.rows.len() * header.len());
    for s in run.rows.iter().map(|&i| &run.samples[i]) {
        values.push(s.t);
        for b in &s.bodies {
            values.extend(b.columns());
        }
    }
    (header, values)
}

pub fn write_states_csv(path: &Path, model: &Model, run: &Run) -> Result<()> {
    let (header, values) = states_table(model, run);
    let mut out = header.join(",");
    out.push('\n');
    for row in values.chunks(header.len().max(1)) {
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
