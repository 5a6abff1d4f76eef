//! `cargo run --release -p flexmb-codegen --example generate -- MODEL.toml OUT.rs [REL]`: runs
//! the generator on one model file (no cache) and writes its module source, printing the
//! expansion time and the operation counts. `REL` is the path the module's header and
//! `include_str!` name (default `models/<file name>`). Used by `scripts/chain_build_cost.sh` (build cost of a model
//! that is not shipped in models/).

use std::path::{Path, PathBuf};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (model, out, rel) = match &args[..] {
        [model, out] => (model, out, None),
        [model, out, rel] => (model, out, Some(rel.clone())),
        _ => {
            eprintln!("usage: generate MODEL.toml OUT.rs [REL]");
            std::process::exit(2);
        }
    };
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"));
    let cache = std::env::temp_dir().join(format!("flexmb-generate-{}", std::process::id()));
    let name = Path::new(model)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let start = std::time::Instant::now();
    let result = flexmb_codegen::generate_model(
        Path::new(model),
        &rel.unwrap_or(format!("models/{name}")),
        &cache,
        &target.join("flexmb-python"),
    );
    let _ = std::fs::remove_dir_all(&cache);
    match result {
        Ok(g) => {
            println!(
                "{model}: generated in {:.2} s, operations {:?}",
                start.elapsed().as_secs_f64(),
                g.operations
            );
            if let Err(e) = std::fs::write(out, &g.source) {
                eprintln!("error: {out}: {e}");
                std::process::exit(1);
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
