//! Generates the std-free part of `models/three_beam.toml`'s module (its size constants, the
//! generated equations and their solves; `flexmb_codegen::Generated::equations`) into `OUT_DIR`.
use std::path::{Path, PathBuf};

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let model = root.join("models/three_beam.toml");
    println!("cargo:rerun-if-changed={}", model.display());
    println!("cargo:rerun-if-env-changed=FLEXMB_PYTHON");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("OUT_DIR of a build script"));
    // target/<profile>/build/<pkg>/out -> target/flexmb-python (where the root build puts it)
    let target = out.ancestors().nth(4).unwrap_or(&out).to_path_buf();
    let generated = flexmb_codegen::generate_model(
        &model,
        "models/three_beam.toml",
        &out.join("cache"),
        &target.join("flexmb-python"),
    );
    match generated {
        Ok(g) => {
            if let Err(e) =
                flexmb_codegen::write_if_changed(&out.join("three_beam_eqs.rs"), &g.equations)
            {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
