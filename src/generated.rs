//! The generated scenes: one module per `models/*.toml` (see `flexmb-codegen`), included from
//! `OUT_DIR`, and the registry that finds one by model name and solution.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::generated::{source_hash, SceneFactory};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, SolutionKind};

mod modules {
    include!(concat!(env!("OUT_DIR"), "/generated.rs"));
}
pub use modules::*;

/// The solutions that have generated code.
pub const SOLUTIONS: [SolutionKind; 2] = [SolutionKind::Zero, SolutionKind::Nonlinear];

/// Every generated entry of solution `kind` (empty if it has no generated code).
pub fn registry(kind: SolutionKind) -> &'static [&'static (dyn SceneFactory + Sync)] {
    match kind {
        SolutionKind::Nonlinear => NONLINEAR,
        SolutionKind::Zero => ZERO,
        SolutionKind::Perturbed => &[],
    }
}

/// The generated nonlinear solution of the model named `name`.
pub fn find(name: &str) -> Option<&'static (dyn SceneFactory + Sync)> {
    find_solution(name, SolutionKind::Nonlinear)
}

/// The generated solution `kind` of the model named `name`.
pub fn find_solution(name: &str, kind: SolutionKind) -> Option<&'static (dyn SceneFactory + Sync)> {
    registry(kind).iter().copied().find(|f| f.name() == name)
}

/// The generated nonlinear solution of the model named `name`, with the model file it was
/// generated from and default options.
pub fn generated(name: &str) -> Option<Box<dyn Dynamics>> {
    let f = find(name)?;
    let model = Model::from_str(f.model_text(), f.source()).ok()?;
    f.dynamics(&model, &Options::default()).ok()
}

/// The generated nonlinear solution of `model` (read from `text`), or why there is none.
pub fn nonlinear_for(
    model: &Model,
    text: &str,
    opts: &Options,
) -> Result<Box<dyn Dynamics>, String> {
    dynamics_for(model, text, SolutionKind::Nonlinear, opts)
}

/// The generated solution `kind` of `model` (read from `text`), or why there is none.
pub fn dynamics_for(
    model: &Model,
    text: &str,
    kind: SolutionKind,
    opts: &Options,
) -> Result<Box<dyn Dynamics>, String> {
    if registry(kind).is_empty() {
        return Err(format!(
            "--path generated has the zero-order and nonlinear solutions only so far, not \
             {kind:?}; use --solution zero|nonlinear or --path generic"
        ));
    }
    if let Some(why) = flexmb_runtime::generated::declined(model) {
        return Err(why);
    }
    let f = find_solution(&model.name, kind).ok_or_else(|| {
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
    f.dynamics(model, opts)
}
