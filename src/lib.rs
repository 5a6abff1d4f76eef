//! The `flexmb` library: the generated scenes (one module per `models/*.toml`, written by
//! `build.rs` through `flexmb-codegen`) and their registry.

pub mod generated;
