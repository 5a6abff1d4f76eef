//! The generated scenes: one module per `models/*.toml` (see `flexmb-codegen`), included from
//! `OUT_DIR`, and the registry that finds one by model name and solution.

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::generated::numbers::Family;
use flexmb_runtime::generated::{source_hash, SceneFactory};
use flexmb_runtime::model::{FirstOrderForm, Model};
use flexmb_runtime::solution::{Options, SolutionKind};

mod modules {
    include!(concat!(env!("OUT_DIR"), "/generated.rs"));
}
pub use modules::*;

/// The solutions that have generated code.
pub const SOLUTIONS: [SolutionKind; 3] = [
    SolutionKind::Zero,
    SolutionKind::Perturbed,
    SolutionKind::Nonlinear,
];

/// Every generated entry of solution `kind` (empty if it has no generated code).
pub fn registry(kind: SolutionKind) -> &'static [&'static (dyn SceneFactory + Sync)] {
    match kind {
        SolutionKind::Nonlinear => NONLINEAR,
        SolutionKind::Zero => ZERO,
        SolutionKind::Perturbed => PERTURBED,
    }
}

/// The generated nonlinear solution of the model named `name`.
pub fn find(name: &str) -> Option<&'static (dyn SceneFactory + Sync)> {
    find_solution(name, SolutionKind::Nonlinear)
}

/// The generated solution `kind` of the model named `name` (for the perturbed solution, its
/// first entry: the free-joint form; see [`find_perturbed`]).
pub fn find_solution(name: &str, kind: SolutionKind) -> Option<&'static (dyn SceneFactory + Sync)> {
    registry(kind).iter().copied().find(|f| f.name() == name)
}

/// The generated perturbed solution of the model named `name` in the first-order form `form`.
pub fn find_perturbed(
    name: &str,
    form: FirstOrderForm,
) -> Option<&'static (dyn SceneFactory + Sync)> {
    PERTURBED
        .iter()
        .copied()
        .find(|f| f.name() == name && f.form() == Some(form))
}

/// The model a generated scene was built from: its file's text as the build read it, its paths
/// (a modal body's data file) resolved against the source tree it was built in.
pub fn built_model(
    f: &(dyn SceneFactory + Sync),
) -> Result<Model, flexmb_runtime::model::ModelError> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(f.source());
    Model::from_str(f.model_text(), path)
}

/// The generated nonlinear solution of the model named `name`, with the model file it was
/// generated from and default options.
pub fn generated(name: &str) -> Option<Box<dyn Dynamics>> {
    let f = find(name)?;
    let model = built_model(f).ok()?;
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
    factory_for(model, text, kind, opts)?.dynamics(model, opts)
}

/// The registry entry whose code this build has for solution `kind` of `model` (read from
/// `text`; a perturbed one in first-order form `form`, `None`: the model's), its scene built
/// once to check that it fits, or why there is none: what `simulate`, `report`, `check` and
/// `design` ask before they pick the generated path. With the control off: the check needs the
/// code, not the law (an LQR's design, seconds, runs once per run later).
pub fn code_for(
    model: &Model,
    text: &str,
    kind: SolutionKind,
    form: Option<FirstOrderForm>,
) -> Result<&'static (dyn SceneFactory + Sync), String> {
    let off = Options {
        control: Some(false),
        first_order: form,
        ..Options::default()
    };
    let f = factory_for(model, text, kind, &off)?;
    f.dynamics(model, &off)?;
    Ok(f)
}

/// The generated zero-order scene of `model` (read from `text`) as a system whose torque
/// profiles the maneuver design replaces, or why there is none.
pub fn zero_order_for(
    model: &Model,
    text: &str,
) -> Result<Box<dyn flexmb_runtime::maneuver::Profiled>, String> {
    let opts = Options::default();
    factory_for(model, text, SolutionKind::Zero, &opts)?.profiled(model, &opts)
}

/// How the messages of [`dynamics_for`] (and the others built on `factory_for`) end: the way
/// out for a user who asked for `--path generated`.
const USE_GENERIC: &str = ", or use --path generic";
const USE_GENERIC_PERTURBED: &str = "; use --path generic for --solution perturbed";

/// Why a model has no usable generated code, from a message of [`dynamics_for`], without its
/// advice to pass `--path generic`: for a caller that falls back to the generic path itself.
pub fn reason_only(message: &str) -> &str {
    [USE_GENERIC, USE_GENERIC_PERTURBED]
        .iter()
        .find_map(|hint| message.strip_suffix(hint))
        .unwrap_or(message)
}

/// The registry entry of solution `kind` of `model` (read from `text`; a perturbed one in the
/// form the options or the model ask for), or why there is none. The generated code takes the
/// model's numbers as inputs, so it serves any model of its structure
/// ([`Family::structure`] of each family it runs), whatever the file's
/// name or place: the code generated from the model of the same name first, then any other of
/// the same structure.
fn factory_for(
    model: &Model,
    text: &str,
    kind: SolutionKind,
    opts: &Options,
) -> Result<&'static (dyn SceneFactory + Sync), String> {
    let form = opts.first_order.unwrap_or(model.simulation.first_order);
    let of_kind = |f: &&'static (dyn SceneFactory + Sync)| {
        kind != SolutionKind::Perturbed || f.form() == Some(form)
    };
    let same_name = (registry(kind).iter().copied())
        .filter(of_kind)
        .find(|f| f.name() == model.name);
    if same_name.is_some_and(|f| source_hash(text) == f.source_hash()) {
        return Ok(same_name.unwrap());
    }
    // The model's structure once; each module's from the model it was generated from.
    let wanted = structure(model, kind);
    if let Some(f) = same_name.filter(|f| serves(*f, kind, &wanted)) {
        return Ok(f);
    }
    // Models that share a module (models/control/ beside models/) are equal here: the one
    // with the shortest path names it.
    if let Some(f) = (registry(kind).iter().copied())
        .filter(of_kind)
        .filter(|f| serves(*f, kind, &wanted))
        .min_by_key(|f| f.source().len())
    {
        return Ok(f);
    }
    let what = match kind {
        SolutionKind::Zero => "zero-order",
        SolutionKind::Perturbed => "perturbed",
        SolutionKind::Nonlinear => "nonlinear",
    };
    let hint = if kind == SolutionKind::Perturbed {
        USE_GENERIC_PERTURBED
    } else {
        USE_GENERIC
    };
    if kind == SolutionKind::Perturbed
        && same_name.is_none()
        && find(&model.name).is_some_and(|f| {
            let nonlinear = SolutionKind::Nonlinear;
            serves(f, nonlinear, &structure(model, nonlinear))
        })
    {
        return Err(format!(
            "the generated code of model `{}` has no perturbed solution (its first-order system \
             is too large to generate: flexmb-codegen leaves out functions over 40 000 \
             operations){hint}",
            model.name
        ));
    }
    Err(match same_name {
        Some(f) => format!(
            "the generated {what} code for model `{}` was built from {}, whose structure \
             differs from {}'s: {}; put this file in models/ and rebuild{hint}",
            model.name,
            f.source(),
            model.source.display(),
            difference(f, model, kind).unwrap_or_default()
        ),
        None => format!(
            "no generated {what} code has the structure of model `{}` (its tree, root, \
             planarity, bodies' shape functions, torquers' and actuators' bodies and which of \
             its numbers are zero); put its file in models/ and rebuild (`cargo build \
             --release`){hint}",
            model.name
        ),
    })
}

/// The families of generated functions solution `kind` runs: the perturbed solution runs the
/// zero order's and the nonlinear formulation's.
fn families(kind: SolutionKind) -> &'static [Family] {
    match kind {
        SolutionKind::Zero => &[Family::Zero],
        SolutionKind::Nonlinear => &[Family::Nonlinear],
        SolutionKind::Perturbed => &[Family::Zero, Family::Nonlinear],
    }
}

/// What decides the generated code of solution `kind` of `model`, besides its numbers.
fn structure(model: &Model, kind: SolutionKind) -> String {
    let parts: Vec<String> = families(kind).iter().map(|f| f.structure(model)).collect();
    parts.join(" ")
}

/// Whether the code of `f` for solution `kind` serves a model of structure `wanted`
/// ([`structure`]).
fn serves(f: &(dyn SceneFactory + Sync), kind: SolutionKind, wanted: &str) -> bool {
    built_model(f).is_ok_and(|built| structure(&built, kind) == wanted)
}

/// What keeps the generated code of solution `kind` of `f` off `model` (`None`: it serves it).
fn difference(f: &(dyn SceneFactory + Sync), model: &Model, kind: SolutionKind) -> Option<String> {
    match built_model(f) {
        Ok(built) => families(kind)
            .iter()
            .find_map(|family| family.difference(&built, model)),
        Err(e) => Some(format!("its model file no longer reads ({e})")),
    }
}
