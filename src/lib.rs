//! The `flexmb` library: the generated scenes (one module per `models/*.toml`, written by
//! `build.rs` through `flexmb-codegen`) and their registry, what the benchmarks time, and the
//! commands themselves (`simulate`, `check`, `sweep`, ...), which the command line (`main.rs`)
//! and the Python package (`python/`) call.

pub mod bench;
pub mod cause;
pub mod check;
pub mod cli;
pub mod compare;
pub mod control;
pub mod csv;
pub mod design;
pub mod fmu;
pub mod generated;
pub mod measure;
pub mod plots;
pub mod progress;
pub mod report;
pub mod report_perturbation;
pub mod request;
pub mod run;
pub mod simulate;
pub mod summary;
pub mod sweep;
