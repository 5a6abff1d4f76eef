//! Thin build script: all logic lives in the `flexmb-codegen` crate.
fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    if let Err(e) = flexmb_codegen::build_all(&dir) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
