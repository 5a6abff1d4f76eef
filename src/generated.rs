//! The generated scenes: one module per `models/*.toml` (see `flexmb-codegen`), included from
//! `OUT_DIR`, and the registry that finds one by model name.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::generated::{source_hash, SceneFactory};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::Options;

mod modules {
    include!(concat!(env!("OUT_DIR"), "/generated.rs"));
}
pub use modules::*;

/// The generated scene of the model named `name`.
pub fn find(name: &str) -> Option<&'static (dyn SceneFactory + Sync)> {
    NONLINEAR.iter().copied().find(|f| f.name() == name)
}

/// The generated nonlinear solution of the model named `name`, with the model file it was
/// generated from and default options.
pub fn generated(name: &str) -> Option<Box<dyn Dynamics>> {
    let f = find(name)?;
    let model = Model::from_str(f.model_text(), f.source()).ok()?;
    f.nonlinear(&model, &Options::default()).ok()
}

/// The generated nonlinear solution of `model` (read from `text`), or why there is none.
pub fn nonlinear_for(
    model: &Model,
    text: &str,
    opts: &Options,
) -> Result<Box<dyn Dynamics>, String> {
    let f = find(&model.name).ok_or_else(|| {
        format!(
            "there is no generated code for model `{}`; put its file in models/ and rebuild \
             (`cargo build --release`), or use --path generic",
            model.name
        )
    })?;
    if source_hash(text) != f.source_hash() {
        return Err(format!(
            "the generated code for model `{}` was built from {}, which differs from {}; put \
             this file in models/ and rebuild, or use --path generic",
            model.name,
            f.source(),
            model.source.display()
        ));
    }
    f.nonlinear(model, opts)
}
