//! flexmb-codegen: the build-time generator. Model file in, specialized Rust out.
//!
//! For every `models/*.toml` and `models/*/*.toml` (`models/control/`), [`build_all`]:
//! 1. reads the model with the runtime's own types (a broken file fails the build with the
//!    runtime's `file:line:col: ... fix: ...` message) and writes its scene description
//!    ([`scene::describe`]: sizes, tree, the numeric integrals of eqs. 5a, 14, 16, `Phi`/`Psi`
//!    at hinges, actuators and torquers, the locked velocities);
//! 2. runs `python/expand.py` (CasADi SX, pinned in `python/requirements.txt`), which expands the
//!    projected nonlinear equations (18)-(28) and the kinematic rows (19) of that scene alone
//!    and hands back CasADi's instruction lists;
//! 3. emits Rust from them ([`emit`]) with `quote`, formats it with `prettyplease`, and writes
//!    `OUT_DIR/<model>.rs` (only if it changed) plus the index `OUT_DIR/generated.rs`.
//!
//! Results are cached in `OUT_DIR/cache/` by a content hash of the scene, the model file, the
//! script and this generator's source, so an unchanged model is not expanded again.

pub mod emit;
mod module;
pub mod python;
pub mod scene;
pub mod trace;
pub mod traced;

use flexmb_runtime::generated::source_hash;
use flexmb_runtime::model::{Model, ModelError};
use quote::{format_ident, quote};
use std::path::{Path, PathBuf};

pub use module::{module_source, shared_module, ModuleSource, LEFT_OUT};

/// The expansion script and its pinned requirements (embedded, so they enter the cache key).
pub const SCRIPT: &str = include_str!("../python/expand.py");
pub const REQUIREMENTS: &str = include_str!("../python/requirements.txt");
const GENERATOR_SOURCE: [&str; 10] = [
    include_str!("lib.rs"),
    include_str!("module/mod.rs"),
    include_str!("module/header.rs"),
    include_str!("module/solution.rs"),
    include_str!("module/first_order.rs"),
    include_str!("module/jacobian.rs"),
    include_str!("module/rate.rs"),
    include_str!("emit.rs"),
    include_str!("scene.rs"),
    include_str!("python.rs"),
];

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum CodegenError {
    /// The model file is broken: the same message the CLI gives.
    #[error("{0}")]
    Model(#[from] ModelError),
    #[error("flexmb-codegen: {0}")]
    Python(String),
    #[error("flexmb-codegen: the expansion script failed: {0}")]
    Script(String),
    #[error("flexmb-codegen: {path}: {message}")]
    Io { path: PathBuf, message: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CodegenError + '_ {
    move |e| CodegenError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// A Rust identifier for a model name.
pub fn module_name(model: &str) -> String {
    let mut s: String = model
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, 'm');
    }
    s
}

/// One generated model.
pub struct Generated {
    pub name: String,
    pub module: String,
    /// The formatted Rust source of the module (with its header).
    pub source: String,
    /// The part of `source` that compiles without std (see [`ModuleSource::equations`]).
    pub equations: String,
    /// Arithmetic operations per generated function.
    pub operations: Vec<(String, usize)>,
    /// See [`ModuleSource::own`].
    pub own: String,
    /// See [`ModuleSource::scene_hash`].
    pub scene_hash: u64,
    /// Whether the cache answered (no Python run).
    pub cached: bool,
}

/// Writes `path` only if its content differs (so that Cargo does not rebuild needlessly).
pub fn write_if_changed(path: &Path, content: &str) -> Result<(), CodegenError> {
    if std::fs::read_to_string(path).is_ok_and(|old| old == content) {
        return Ok(());
    }
    std::fs::write(path, content).map_err(io(path))
}

/// Generates the module of one model file. `rel` is the path shown in messages and headers
/// (`models/<name>.toml`); `cache_dir` holds earlier results; `python_dir` is where the pinned
/// CasADi goes if it has to be installed.
pub fn generate_model(
    path: &Path,
    rel: &str,
    cache_dir: &Path,
    python_dir: &Path,
) -> Result<Generated, CodegenError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    let model = Model::from_str(&text, rel)?;
    let mut scene = scene::describe(&model);
    // The functions traced from the runtime's formulation, which expand.py only rebuilds.
    scene["traced"] = serde_json::json!({
        "zero": traced::zero_order(&model).to_json("eq57_zero_order"),
        "nonlinear": traced::nonlinear(&model).to_json("eqs18_19_system"),
    });
    let scene = scene.to_string();
    let mut key_text = String::new();
    for part in [&scene[..], &text, SCRIPT, REQUIREMENTS]
        .into_iter()
        .chain(GENERATOR_SOURCE)
    {
        key_text.push_str(part);
        key_text.push('\u{0}');
    }
    let module = module_name(&model.name);
    let key = source_hash(&key_text);
    let cached_file = cache_dir.join(format!("{module}-{key:016x}.rs"));
    let ops_file = cache_dir.join(format!("{module}-{key:016x}.ops"));
    let eqs_file = cache_dir.join(format!("{module}-{key:016x}.eqs.rs"));
    // The model's own part, after a first line with the scene hash.
    let own_file = cache_dir.join(format!("{module}-{key:016x}.own.rs"));
    if let (Ok(source), Ok(ops), Ok(equations), Some((scene_hash, own))) = (
        std::fs::read_to_string(&cached_file),
        std::fs::read_to_string(&ops_file),
        std::fs::read_to_string(&eqs_file),
        std::fs::read_to_string(&own_file).ok().and_then(|t| {
            let (first, rest) = t.split_once('\n')?;
            Some((u64::from_str_radix(first, 16).ok()?, rest.to_string()))
        }),
    ) {
        let operations = ops
            .lines()
            .filter_map(|l| l.split_once(' '))
            .map(|(n, c)| (n.to_string(), c.parse().unwrap_or(0)))
            .collect();
        return Ok(Generated {
            name: model.name,
            module,
            source,
            equations,
            operations,
            own,
            scene_hash,
            cached: true,
        });
    }
    let py = python::provision(python_dir)?;
    let out = python::run_script(&py, SCRIPT, &scene)?;
    let json: serde_json::Value =
        serde_json::from_str(&out).map_err(|e| CodegenError::Script(format!("bad JSON: {e}")))?;
    let ModuleSource {
        source,
        equations,
        operations,
        own,
        scene_hash,
    } = module_source(&model, rel, &text, &json)?;
    std::fs::create_dir_all(cache_dir).map_err(io(cache_dir))?;
    write_if_changed(&cached_file, &source)?;
    write_if_changed(&eqs_file, &equations)?;
    let ops: String = operations
        .iter()
        .map(|(n, c)| format!("{n} {c}\n"))
        .collect();
    write_if_changed(&ops_file, &ops)?;
    write_if_changed(&own_file, &format!("{scene_hash:016x}\n{own}"))?;
    Ok(Generated {
        name: model.name,
        module,
        source,
        equations,
        operations,
        own,
        scene_hash,
        cached: false,
    })
}

/// Called from the root package's `build.rs`: generates every `models/*.toml` and
/// `models/*/*.toml` into `OUT_DIR`.
pub fn build_all(models_dir: &Path) -> Result<(), CodegenError> {
    println!("cargo:rerun-if-changed={}", models_dir.display());
    println!("cargo:rerun-if-env-changed=FLEXMB_PYTHON");
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").ok_or_else(|| {
        CodegenError::Python("OUT_DIR is not set; build_all runs from a build script".into())
    })?);
    // `models/*.toml` and one level of folders (`models/control/*.toml`).
    let toml_files = |dir: &Path| -> Result<Vec<PathBuf>, CodegenError> {
        Ok(std::fs::read_dir(dir)
            .map_err(io(dir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect())
    };
    let mut files = toml_files(models_dir)?;
    let mut folders: Vec<PathBuf> = std::fs::read_dir(models_dir)
        .map_err(io(models_dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    folders.sort();
    for d in &folders {
        println!("cargo:rerun-if-changed={}", d.display());
        files.extend(toml_files(d)?);
    }
    files.sort();
    // target/<profile>/build/<pkg>/out -> target/flexmb-python
    let target = out_dir.ancestors().nth(4).unwrap_or(&out_dir).to_path_buf();
    let python_dir = target.join("flexmb-python");
    let cache_dir = out_dir.join("cache");
    let mut index = Vec::new();
    let mut times = String::new();
    let mut seen = std::collections::BTreeMap::new();
    let mut generated: Vec<(String, Generated)> = Vec::new();
    // The modules with a generated perturbed solution (a very large scene has none).
    let mut perturbed = Vec::new();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
        let rel = format!(
            "models/{}",
            f.strip_prefix(models_dir)
                .unwrap_or(f)
                .components()
                .map(|c| c.as_os_str().to_string_lossy())
                .collect::<Vec<_>>()
                .join("/")
        );
        let start = std::time::Instant::now();
        let g = generate_model(f, &rel, &cache_dir, &python_dir)?;
        times.push_str(&format!(
            "{rel}: {:.2} s{}, operations {:?}\n",
            start.elapsed().as_secs_f64(),
            if g.cached {
                " (cached)"
            } else {
                " (expanded with CasADi)"
            },
            g.operations
        ));
        if let Some(l) = g.source.lines().find_map(|l| l.strip_prefix(LEFT_OUT)) {
            times.push_str(&format!("{rel}: left out: {l}\n"));
        }
        if let Some(other) = seen.insert(g.module.clone(), rel.clone()) {
            return Err(CodegenError::Script(format!(
                "{rel} and {other} both generate the module `{}`; give the models different names",
                g.module
            )));
        }
        if g.operations
            .iter()
            .any(|(n, _)| n == "eq78_first_order_free_joint")
        {
            perturbed.push(g.module.clone());
        }
        index.push(g.module.clone());
        generated.push((rel, g));
    }
    // One compiled copy of each scene's part: the module of the model nearest the top of
    // models/ (then by path) has it, the others of the same scene use it (`shared_module`).
    let mut canonical: std::collections::BTreeMap<u64, (usize, &str, &str)> = Default::default();
    for (rel, g) in &generated {
        let rank = (rel.matches('/').count(), rel.as_str(), g.module.as_str());
        let e = canonical.entry(g.scene_hash).or_insert(rank);
        if rank < *e {
            *e = rank;
        }
    }
    for (rel, g) in &generated {
        let (_, canon_rel, canon) = canonical[&g.scene_hash];
        let file = out_dir.join(format!("{}.rs", g.module));
        if canon == g.module {
            write_if_changed(&file, &g.source)?;
        } else {
            times.push_str(&format!(
                "{rel}: the same structure as {canon_rel}: its equations are compiled once, in \
                 module `{canon}`\n"
            ));
            write_if_changed(&file, &shared_module(rel, &g.own, canon, canon_rel))?;
        }
    }
    let mods = index.iter().map(|m| {
        let id = format_ident!("{}", m);
        let file = format!("/{m}.rs");
        quote! {
            #[allow(clippy::all, clippy::pedantic, unused_variables, unused_mut, non_snake_case)]
            pub mod #id { include!(concat!(env!("OUT_DIR"), #file)); }
        }
    });
    let entries_of = |modules: &[String], spec: &str| {
        let spec = format_ident!("{}", spec);
        modules
            .iter()
            .map(|m| {
                let id = format_ident!("{}", m);
                quote!(&#id::#spec)
            })
            .collect::<Vec<_>>()
    };
    let (nonlinear, zero) = (entries_of(&index, "NONLINEAR"), entries_of(&index, "ZERO"));
    let (free_joint, paper) = (
        entries_of(&perturbed, "FIRST_ORDER_FREE_JOINT"),
        entries_of(&perturbed, "FIRST_ORDER_PAPER"),
    );
    let tokens = quote! {
        #(#mods)*
        /// Every generated scene's nonlinear solution (eqs. 18-28), in the order of the model files.
        pub static NONLINEAR: &[&(dyn flexmb_runtime::generated::SceneFactory + Sync)] = &[#(#nonlinear),*];
        /// Every generated scene's zero-order solution (eq. 57), in the order of the model files.
        pub static ZERO: &[&(dyn flexmb_runtime::generated::SceneFactory + Sync)] = &[#(#zero),*];
        /// Every generated scene's perturbed solution (eqs. 57 and 78), both first-order forms
        /// (free joint, then the paper's), in the order of the model files.
        pub static PERTURBED: &[&(dyn flexmb_runtime::generated::SceneFactory + Sync)] = &[#(#free_joint,)* #(#paper),*];
    };
    // NOTE: a record for people (README's build-cost figures), not an input of anything.
    write_if_changed(&out_dir.join("codegen-times.txt"), &times)?;
    let file = syn::parse2::<syn::File>(tokens)
        .map_err(|e| CodegenError::Script(format!("emitted index does not parse: {e}")))?;
    let src = format!(
        "// @generated by flexmb-codegen from models/*.toml; do not edit.\n\n{}",
        prettyplease::unparse(&file)
    );
    write_if_changed(&out_dir.join("generated.rs"), &src)
}
