//! The `flexmb` library: the generated scenes (one module per `models/*.toml`, written by
//! `build.rs` through `flexmb-codegen`) and their registry, and what the benchmarks time.

pub mod generated;
pub mod measure;
