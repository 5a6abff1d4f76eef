//! flexmb-codegen: the build-time generator (issue 4). Model file in, specialized Rust out.
//!
//! For every `models/*.toml`, [`build_all`]:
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
pub mod python;
pub mod scene;

use flexmb_runtime::generated::source_hash;
use flexmb_runtime::model::{Model, ModelError};
use quote::{format_ident, quote};
use std::path::{Path, PathBuf};

/// The expansion script and its pinned requirements (embedded, so they enter the cache key).
pub const SCRIPT: &str = include_str!("../python/expand.py");
pub const REQUIREMENTS: &str = include_str!("../python/requirements.txt");
const GENERATOR_SOURCE: [&str; 4] = [
    include_str!("lib.rs"),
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
    /// Arithmetic operations per generated function.
    pub operations: Vec<(String, usize)>,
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
    let scene = scene::describe(&model).to_string();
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
    if let (Ok(source), Ok(ops)) = (
        std::fs::read_to_string(&cached_file),
        std::fs::read_to_string(&ops_file),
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
            operations,
            cached: true,
        });
    }
    let py = python::provision(python_dir)?;
    let out = python::run_script(&py, SCRIPT, &scene)?;
    let json: serde_json::Value =
        serde_json::from_str(&out).map_err(|e| CodegenError::Script(format!("bad JSON: {e}")))?;
    let (source, operations) = module_source(&model, rel, &text, &json)?;
    std::fs::create_dir_all(cache_dir).map_err(io(cache_dir))?;
    write_if_changed(&cached_file, &source)?;
    let ops: String = operations
        .iter()
        .map(|(n, c)| format!("{n} {c}\n"))
        .collect();
    write_if_changed(&ops_file, &ops)?;
    Ok(Generated {
        name: model.name,
        module,
        source,
        operations,
        cached: false,
    })
}

/// The Rust module of one model from the script's output.
pub fn module_source(
    model: &Model,
    rel: &str,
    text: &str,
    json: &serde_json::Value,
) -> Result<(String, Vec<(String, usize)>), CodegenError> {
    let nl = flexmb_runtime::nonlinear::Nonlinear::new(model);
    let lay = &nl.layout;
    let (n_x, n_pos) = (lay.dim(), lay.n_pos());
    let free: Vec<usize> = json["free"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_u64())
                .map(|v| v as usize)
                .collect()
        })
        .unwrap_or_default();
    let n_free = free.len();
    let n_tri = n_free * (n_free + 1) / 2;
    let (n_tau, n_act) = (nl.torquers.len(), nl.actuators.len());
    let theta_2: Vec<usize> = (0..lay.n_bodies).map(|s| lay.theta(s) + 1).collect();
    let name = &model.name;
    let hash = proc_macro2::Literal::u64_unsuffixed(source_hash(text));
    let free: Vec<_> = free.iter().map(|&i| emit::index(i)).collect();
    let theta_2: Vec<_> = theta_2.iter().map(|&i| emit::index(i)).collect();
    let [n_x, n_pos, n_free, n_tri, n_tau, n_act, n_bodies] =
        [n_x, n_pos, n_free, n_tri, n_tau, n_act, lay.n_bodies].map(emit::index);
    let funcs = json["functions"]
        .as_array()
        .ok_or_else(|| CodegenError::Script("no functions".into()))?;
    let mut items = Vec::new();
    let mut operations = Vec::new();
    for f in funcs {
        let fname = f["name"].as_str().unwrap_or("");
        let doc = match fname {
            "eqs18_19_nonlinear" => {
                "The full nonlinear equations of this scene: `kin` = the kinematic rows (19) \
                 (`R_dot_1`, `theta_dot`, `q_dot`; dim N_POS), `mass` = the lower triangle, \
                 packed by rows, of the projected mass matrix `sum T_s^T Mass_s(q) T_s` of eq. (18) \
                 on the free velocities `FREE` (dim N_TRI), `rhs` = the projected right-hand side \
                 `sum T_s^T (rhs_s + loads_s - Mass_s a_s)` of eqs. (18), (25)-(28) on the same \
                 velocities (dim N_FREE). `tau`: torquer torques (N m), `gain`: feedback gains \
                 of eq. (87) (N s/m, 0 when the control is off)."
            }
            _ => "A generated function.",
        };
        let t = emit::function(
            f,
            doc,
            &[quote!(N_X), quote!(N_TAU), quote!(N_ACT)],
            &[quote!(N_POS), quote!(N_TRI), quote!(N_FREE)],
        )?;
        items.push(t);
        operations.push((fname.to_string(), emit::operation_count(f)));
    }
    let ops_sum: usize = operations.iter().map(|o| o.1).sum();
    let ops_total = emit::index(ops_sum);
    let model_path = format!("/{rel}");
    let sys = format_ident!("eqs18_19_nonlinear");
    let tokens = quote! {
        use flexmb_runtime::generated::NonlinearSpec;
        /// Model name.
        pub const NAME: &str = #name;
        /// The model file this module was generated from.
        pub const SOURCE: &str = #rel;
        /// Its text, for building the scene without the file.
        pub const MODEL_TEXT: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), #model_path));
        /// `flexmb_runtime::generated::source_hash` of the model text.
        pub const SOURCE_HASH: u64 = #hash;
        /// State dimension `2 (3 + 3 N + sum n_q)`.
        pub const N_X: usize = #n_x;
        /// Positions (= velocities) `3 + 3 N + sum n_q`.
        pub const N_POS: usize = #n_pos;
        /// Free (not locked) velocities: the size of the projected system.
        pub const N_FREE: usize = #n_free;
        /// Packed lower triangle of the projected mass matrix, `N_FREE (N_FREE + 1) / 2`.
        pub const N_TRI: usize = #n_tri;
        /// Torquers (one torque value each).
        pub const N_TAU: usize = #n_tau;
        /// Actuators (one feedback gain each).
        pub const N_ACT: usize = #n_act;
        /// Bodies.
        pub const N_BODIES: usize = #n_bodies;
        /// Arithmetic operations of all generated functions.
        pub const OPERATIONS: usize = #ops_total;
        /// The nonlinear solution of this scene (eqs. 18-28), for [`flexmb_runtime::generated::NonlinearScene`].
        pub static NONLINEAR: NonlinearSpec<N_X, N_POS, N_FREE, N_TRI, N_TAU, N_ACT> = NonlinearSpec {
            name: NAME,
            source: SOURCE,
            model_text: MODEL_TEXT,
            source_hash: SOURCE_HASH,
            free: [#(#free),*],
            theta_2: &[#(#theta_2),*],
            system: #sys,
            operations: OPERATIONS,
        };
        #(#items)*
    };
    let file = syn::parse2::<syn::File>(tokens)
        .map_err(|e| CodegenError::Script(format!("emitted Rust does not parse: {e}")))?;
    let body = prettyplease::unparse(&file);
    let header = format!(
        "// @generated by flexmb-codegen from {rel}; do not edit.\n\
         // CasADi {}, {} arithmetic operations.\n\n",
        json["casadi"].as_str().unwrap_or("?"),
        ops_sum
    );
    Ok((header + &body, operations))
}

/// Called from the root package's `build.rs`: generates every `models/*.toml` into `OUT_DIR`.
pub fn build_all(models_dir: &Path) -> Result<(), CodegenError> {
    println!("cargo:rerun-if-changed={}", models_dir.display());
    println!("cargo:rerun-if-env-changed=FLEXMB_PYTHON");
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").ok_or_else(|| {
        CodegenError::Python("OUT_DIR is not set; build_all runs from a build script".into())
    })?);
    let mut files: Vec<PathBuf> = std::fs::read_dir(models_dir)
        .map_err(io(models_dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    // target/<profile>/build/<pkg>/out -> target/flexmb-python
    let target = out_dir.ancestors().nth(4).unwrap_or(&out_dir).to_path_buf();
    let python_dir = target.join("flexmb-python");
    let cache_dir = out_dir.join("cache");
    let mut index = Vec::new();
    let mut times = String::new();
    let mut seen = std::collections::BTreeMap::new();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
        let rel = format!(
            "models/{}",
            f.file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default()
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
        if let Some(other) = seen.insert(g.module.clone(), rel.clone()) {
            return Err(CodegenError::Script(format!(
                "{rel} and {other} both generate the module `{}`; give the models different names",
                g.module
            )));
        }
        write_if_changed(&out_dir.join(format!("{}.rs", g.module)), &g.source)?;
        index.push(g.module);
    }
    let mods = index.iter().map(|m| {
        let id = format_ident!("{}", m);
        let file = format!("/{m}.rs");
        quote! {
            #[allow(clippy::all, clippy::pedantic, unused_variables, non_snake_case)]
            pub mod #id { include!(concat!(env!("OUT_DIR"), #file)); }
        }
    });
    let entries = index.iter().map(|m| {
        let id = format_ident!("{}", m);
        quote!(&#id::NONLINEAR)
    });
    let tokens = quote! {
        #(#mods)*
        /// Every generated scene (nonlinear solution), in the order of the model files.
        pub static NONLINEAR: &[&(dyn flexmb_runtime::generated::SceneFactory + Sync)] = &[#(#entries),*];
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
