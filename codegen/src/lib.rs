//! flexmb-codegen: the build-time generator (issue 4).
//!
//! It will read each `models/*.toml`, expand eqs. (18)/(35) and the recursive T matrices
//! (44)-(47), (59)-(68) symbolically with CasADi, and emit allocation-free Rust. For now it only
//! tells Cargo which inputs the build depends on, so that the build is re-run when a model changes.

use std::path::Path;

/// Called from the root package's `build.rs`. Prints `cargo:rerun-if-changed` for the models
/// directory and every model file in it.
pub fn build_all(models_dir: &Path) {
    println!("cargo:rerun-if-changed={}", models_dir.display());
    if let Ok(entries) = std::fs::read_dir(models_dir) {
        let mut files: Vec<_> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        for f in files {
            println!("cargo:rerun-if-changed={}", f.display());
        }
    }
}
