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
pub mod python;
pub mod scene;
pub mod trace;
pub mod traced;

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

fn indices(v: &serde_json::Value) -> Vec<usize> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_u64())
                .map(|v| v as usize)
                .collect()
        })
        .unwrap_or_default()
}

/// The largest first-order or nonlinear system (in operations) that is inlined, with its solve,
/// into a fused `<function>_rate` (the zero order always is): the three-beam scene's first-order
/// systems (1 045 and 899) are (its perturbed rhs took 619 instead of 688 ns in one `flexmb
/// bench` run), hub_arm_3d's (5 711 and 7 252) are not, so that their build does not compile them
/// twice, nor their AVX2 twins ([`fused_rate`]).
const FUSE_LIMIT: usize = 3000;

/// How a generated module's header names the functions left out over the size limits.
pub const LEFT_OUT: &str = "// Left out over flexmb-codegen's size limits: ";

/// The Rust of one model, see [`module_source`].
pub struct ModuleSource {
    /// The whole module (with its header): [`ModuleSource::equations`] and a `SceneSpec` for
    /// each solution.
    pub source: String,
    /// The part that compiles without std (with its header): the size constants, the generated
    /// functions and their solves; it uses `core` and `flexmb_core` only.
    pub equations: String,
    /// Arithmetic operations per generated function.
    pub operations: Vec<(String, usize)>,
    /// What is the model's own in the module (formatted, no header): its `use`s, `SOURCE`,
    /// `MODEL_TEXT`, `SOURCE_HASH`, `OPERATIONS`, `NAME` and the solution specs. With the scene's
    /// part (the size constants, the functions and their solves) it is the whole module.
    pub own: String,
    /// `source_hash` of the scene's part: two models with the same scene (say, a model and a
    /// copy with other control settings) have the same one, and `build_all` compiles that part
    /// once ([`shared_module`]).
    pub scene_hash: u64,
}

/// The module of a model whose scene's part is that of the module `canonical` (generated from
/// `canonical_rel`): a glob `pub use` of it, then the model's `own` items, which shadow the
/// canonical module's items of the same names (its `NAME`, `SOURCE`, specs, ...).
pub fn shared_module(rel: &str, own: &str, canonical: &str, canonical_rel: &str) -> String {
    format!(
        "// @generated by flexmb-codegen from {rel}; do not edit.\n\
         // The same scene as {canonical_rel}: its size constants, functions and solves are module\n\
         // `{canonical}`'s (the `pub use` below); this module has the model's own constants and\n\
         // solution specs.\n\n\
         pub use super::{canonical}::*;\n\n{own}"
    )
}

/// The Rust module of one model from the script's output: its size constants, one function per
/// equation set (`eqs18_19_nonlinear`, `eq57_zero_order`, the first-order `eq78_first_order_free_joint`
/// and `eqs59_78_first_order_paper`, the Jacobian `eqs18_19_jacobian`), the solve of the zero-order
/// and nonlinear projected systems (`ldlt_solve_<solution>`) and a spec for each solution.
///
/// [`SceneSpec`]: flexmb_runtime::generated::SceneSpec
pub fn module_source(
    model: &Model,
    rel: &str,
    text: &str,
    json: &serde_json::Value,
) -> Result<ModuleSource, CodegenError> {
    let nl = flexmb_runtime::nonlinear::Nonlinear::new(model);
    let lay = &nl.layout;
    let n_bodies = lay.n_bodies;
    // `tau`: the torquers' torques, then a prescribed root rotation's acceleration (expand.py's
    // `tau_symbol`).
    let prescribed = nl.prescribed.is_some();
    let (n_tau, n_act) = (
        nl.torquers.len() + usize::from(prescribed),
        nl.actuators.len(),
    );
    let theta_2: Vec<_> = (0..n_bodies)
        .map(|s| emit::index(lay.theta(s) + 1))
        .collect();
    let name = &model.name;
    let hash = proc_macro2::Literal::u64_unsuffixed(source_hash(text));
    let funcs = json["functions"]
        .as_array()
        .ok_or_else(|| CodegenError::Script("no functions".into()))?;
    // `eqs`: what compiles without std (constants, the equations, their solves); `specs`: the
    // runtime's `SceneSpec` of each solution.
    let (mut eqs, mut specs) = (Vec::new(), Vec::new());
    // Whether a perturbed spec is emitted (its imports are, only then: no unused imports in the
    // module of a model that asks for other solutions only).
    let mut perturbed = false;
    let mut operations = Vec::new();
    let n_q = emit::index(lay.n_q_total());
    // The sensors of the actuators' control law (absent without actuators).
    let sensors = if funcs
        .iter()
        .any(|g| g["name"].as_str() == Some("eq87_velocity_sensors"))
    {
        quote!(Some(eq87_velocity_sensors))
    } else {
        quote!(None)
    };
    // Perturbed Jacobians generated in parts (each under the size limit).
    let split: Vec<serde_json::Value> = json["split"].as_array().cloned().unwrap_or_default();
    for sp in &split {
        eqs.push(split_wrapper(sp)?);
    }
    for f in funcs {
        let fname = f["name"].as_str().unwrap_or("");
        if fname == "eq87_velocity_sensors" {
            eqs.push(emit::function(
                f,
                "The collocated velocity sensors of eq. (87): `velocity[i] = d_i^T Phi_i p` of \
                 actuator `i` (m/s; 0 on a rigid body) from the elastic rates `p` of all bodies \
                 (the last entries of the nonlinear state and of both first-order states; one \
                 per elastic coordinate), `velocity` one per actuator. What \
                 `flexmb_runtime::control::Measured` carries besides the state.",
                &[quote!()],
                &[quote!()],
            )?);
            operations.push((fname.to_string(), emit::operation_count(f)));
            continue;
        }
        if fname == "eqs18_19_jacobian" {
            eqs.push(emit::function(
                f,
                "The Jacobian of the nonlinear state equation from the residual `R = M a - F` of \
                 eq. (18): `dkin` = d(kinematic rows (19))/dx, row-major (N_POS x N_X), `dres` = \
                 dR/dx on the free velocities at the accelerations `a` (dim N_POS, locked entries \
                 0), column-major (N_FREE x N_X). At `a = M^-1 F` the dynamic rows of the \
                 Jacobian are `-M^-1 (dres + dres_force du/dx)` \
                 (`flexmb_runtime::generated::Scene::jacobian`), `dres_force` = dR/d(force) \
                 row-major (N_FREE x N_ACT) at the actuator forces `force` (N), `du/dx` the \
                 control law's through the generated sensors (every law).",
                &[quote!(N_X), quote!(N_POS), quote!(N_TAU), quote!(N_ACT)],
                &[quote!(), quote!(), quote!()],
            )?);
            operations.push((fname.to_string(), emit::operation_count(f)));
            continue;
        }
        // The parts of a perturbed Jacobian over the size limit (`expand_perturbed_jacobian`):
        // `<name>_head` (every output but `dres1`) and `<name>_dres1_<c0>_<c1>` (a block of
        // `dres1`'s columns); `split_wrappers` below calls them from `<name>`.
        if let Some((form, part)) = fname
            .strip_prefix("eqs57_78_jacobian_")
            .and_then(|r| {
                ["free_joint", "paper"]
                    .iter()
                    .find_map(|f| Some((*f, r.strip_prefix(f)?)))
            })
            .filter(|(_, part)| !part.is_empty())
        {
            let p = if form == "free_joint" { "N1F" } else { "N1P" };
            let c = |s: &str| format_ident!("{p}_{s}");
            let (cx, cf) = (c("X"), c("FREE"));
            let (doc, outs) = if part == "_head" {
                (
                    format!(
                        "Part of `eqs57_78_jacobian_{form}` (over flexmb-codegen's size limit, \
                         generated in parts each under it): every output but `dres1`, as there."
                    ),
                    vec![quote!(); 6],
                )
            } else {
                (
                    format!(
                        "Part of `eqs57_78_jacobian_{form}` (over flexmb-codegen's size limit, \
                         generated in parts each under it): the columns{} of `dres1` = \
                         dR1/d[x0; x1], column-major.",
                        part.trim_start_matches("_dres1").replace('_', " ")
                    ),
                    vec![quote!()],
                )
            };
            eqs.push(emit::function(
                f,
                &doc,
                &[
                    quote!(N0_X),
                    quote!(N0_POS),
                    quote!(#cx),
                    quote!(#cf),
                    quote!(N_TAU),
                    quote!(N_ACT),
                ],
                &outs,
            )?);
            operations.push((fname.to_string(), emit::operation_count(f)));
            continue;
        }
        if fname == "eq57_zero_order_params" {
            eqs.push(emit::function(
                f,
                "What `eq57_zero_order` reads of the model's numbers alone, from those numbers \
                 (`numbers`: the nonzero masses, first moments, inertias, hinge points and \
                 torquer axes in the order of `flexmb_runtime::zero_order::Equations0::map_numbers`, \
                 as `flexmb_runtime::generated::numbers::zero_order` lists them): its `params`, \
                 computed once per model so that the right-hand side does not compute them again.",
                &[quote!()],
                &[quote!()],
            )?);
            operations.push((fname.to_string(), emit::operation_count(f)));
            continue;
        }
        if let Some(form) = fname.strip_prefix("eqs57_78_jacobian_") {
            let p = if form == "free_joint" { "N1F" } else { "N1P" };
            let c = |s: &str| format_ident!("{p}_{s}");
            let (cx, cf) = (c("X"), c("FREE"));
            eqs.push(emit::function(
                f,
                "The Jacobian of the perturbed solution (eq. 57 and the first-order system (78) \
                 of the same form) from its two residuals, `R0 = M0 a0 - b0` (57) on \
                 `ZERO.free` and `R1 = M1 e1 - r1` (78) on the form's free velocities, at the \
                 rates `a0`, `e1` the right-hand side found: the partial derivatives, row-major \
                 but `dres1`, `dkin0` = d(kin0)/dx0, `dres0` = dR0/dx0, `dkin1` = \
                 d(kin1)/d[x0; x1], `dkin1_a0` = d(kin1)/da0, `dres1` = dR1/d[x0; x1] \
                 (column-major), `dres1_a0` = dR1/da0, \
                 `dres1_force` = dR1/d(force). `flexmb_runtime::generated::perturbed` chains \
                 them (`da0/dx0 = -M0^-1 dres0`, `de1/dx = -M1^-1 (dres1 + dres1_a0 da0/dx + \
                 dres1_force du/dx1)`, `du/dx1` the control law's).",
                &[
                    quote!(N0_X),
                    quote!(N0_POS),
                    quote!(#cx),
                    quote!(#cf),
                    quote!(N_TAU),
                    quote!(N_ACT),
                ],
                &[
                    quote!(),
                    quote!(),
                    quote!(),
                    quote!(),
                    quote!(),
                    quote!(),
                    quote!(),
                ],
            )?);
            operations.push((fname.to_string(), emit::operation_count(f)));
            continue;
        }
        if let Some(form) = fname
            .strip_prefix("eq78_first_order_")
            .or(fname.strip_prefix("eqs59_78_first_order_"))
        {
            let (p, key, spec, variant) = match form {
                "free_joint" => (
                    "N1F",
                    "first_order_free_joint",
                    "FIRST_ORDER_FREE_JOINT",
                    quote!(FreeJoint),
                ),
                _ => (
                    "N1P",
                    "first_order_paper",
                    "FIRST_ORDER_PAPER",
                    quote!(Paper),
                ),
            };
            let n_pos1 = if form == "free_joint" {
                lay.n_pos()
            } else {
                6 + lay.n_q_total()
            };
            let doc = if form == "free_joint" {
                "The first-order system (78) of the perturbed solution, free-joint form: the \
                 linearization of eqs. (18)-(19) about the zero-order motion, at the zero-order \
                 state `x0` with its velocity rates `a0` (from `eq57_zero_order`), for the \
                 first-order state `x1 = [U_11, beta_1..N, q, V_11, w_1..N, p]` (the nonlinear \
                 layout; R = R_0 + C_0^T U_11, theta = theta_0 + D_0^-1 beta): `kin` = the \
                 kinematic rows (38), `mass` = the packed `T^T M T` at the zero-order state on \
                 `FIRST_ORDER_FREE_JOINT.free`, `rhs` = `-(R0 + dR)`: the nonlinear residual at \
                 the zero-order motion (the disturbance, with the hinge reactions) and its \
                 directional derivative along `x1`."
            } else {
                "The first-order system (78) of the perturbed solution in the paper's form: the \
                 free-joint system on the constraint (59) (`beta_q1 = C_qp (beta_p1 + Psi q_p)`, \
                 `w_q1 = C_qp (w~_p0 Psi q_p + w_p1 + Psi p_p)`), first-order state `x1 = [U_11, \
                 beta_11, q, V_11, w_11, p]`: `kin` = the tied coordinates' kinematic rows (38), \
                 exact since (59) is consistent with them, `mass` = `P22^T (T^T M T) P22` \
                 packed on `FIRST_ORDER_PAPER.free`, `rhs` = `P22^T` times the free-joint \
                 right-hand side less the known part of the free-joint accelerations."
            };
            let free = indices(&json["free"][key]);
            let (n_free, n_tri) = (free.len(), free.len() * (free.len() + 1) / 2);
            let c = |s: &str| format_ident!("{p}_{s}");
            let (cx, cp, cf, ct) = (c("X"), c("POS"), c("FREE"), c("TRI"));
            let ops = emit::operation_count(f);
            // A first-order system of at most `FUSE_LIMIT` operations and its solve are
            // inlined into a fused `<function>_rate` (below), as the zero order's are.
            let fused = ops <= FUSE_LIMIT;
            let inline = if fused {
                emit::Inline::Always
            } else {
                emit::Inline::Never
            };
            eqs.push(emit::function_inlined(
                f,
                doc,
                &[
                    quote!(N0_X),
                    quote!(N0_POS),
                    quote!(#cx),
                    quote!(N_TAU),
                    quote!(N_ACT),
                ],
                &[quote!(#cp), quote!(#ct), quote!(#cf)],
                inline,
            )?);
            // The first-order mass matrix gets its own straight-line LDL^T too (the packed
            // Cholesky loop was 45 % of a three-beam perturbed run's profile).
            let solve = push_solve(&mut eqs, key, n_free, f, &quote!(#ct), &quote!(#cf), inline);
            operations.push((fname.to_string(), ops));
            let reads: Vec<_> = emit::input_reads(f, 2)
                .into_iter()
                .map(emit::index)
                .collect();
            let free: Vec<_> = free.into_iter().map(emit::index).collect();
            let [n_x, n_pos, n_free, n_tri, ops] =
                [2 * n_pos1, n_pos1, n_free, n_tri, ops].map(emit::index);
            let spec = format_ident!("{spec}");
            let fid = format_ident!("{}", fname);
            let jac_name = format!("eqs57_78_jacobian_{form}");
            let jac = if funcs
                .iter()
                .chain(split.iter())
                .any(|g| g["name"].as_str() == Some(jac_name.as_str()))
            {
                let j = format_ident!("{jac_name}");
                quote!(Some(#j))
            } else {
                quote!(None)
            };
            let what = format!("the first-order system ({form})");
            let spec_doc = format!(
                "The generated perturbed solution (eq. 57 and {what}) of this scene, for \
                 `flexmb_runtime::generated::perturbed::PerturbedScene`."
            );
            eqs.push(quote! {
                #[doc = concat!("State dimension of ", #what, ".")]
                pub const #cx: usize = #n_x;
                #[doc = concat!("Positions (= velocities) of ", #what, ".")]
                pub const #cp: usize = #n_pos;
                #[doc = concat!("Free (not held) velocities of ", #what, ": the size of its projected system.")]
                pub const #cf: usize = #n_free;
                #[doc = concat!("Packed lower triangle of the mass matrix of ", #what, ".")]
                pub const #ct: usize = #n_tri;
            });
            let mut spec_twin = quote!(rate_avx2: None,);
            let spec_rate = if fused {
                let rate = format_ident!("{fname}_rate");
                let free_const = format_ident!("FREE_{}", key.to_uppercase());
                let rate_doc = format!(
                    "The first-order state rate `dx1 = [kin; e1_dot]` of eq. (78) ({form} form) \
                     at `(x0, a0, x1, tau, force)`: `{fname}`, then `{solve}` on its mass \
                     matrix, both inlined here (the mass matrix's constant entries fold into \
                     the factorization), `e1_dot` on the free velocities `{free_const}` and 0 \
                     on the held ones; what `flexmb_runtime::generated::perturbed::\
                     PerturbedScene` calls per right-hand side. `Err(i)`: as `{solve}`."
                );
                let (twin, rate_fn, twin_field) = fused_rate(
                    &rate,
                    &rate_doc,
                    &[
                        ("x0", quote!(N0_X)),
                        ("a0", quote!(N0_POS)),
                        ("x1", quote!(#cx)),
                        ("tau", quote!(N_TAU)),
                        ("force", quote!(N_ACT)),
                    ],
                    ("dx1", &cx),
                    [&cp, &ct, &cf],
                    &fid,
                    &solve,
                    &free_const,
                );
                spec_twin = twin_field;
                eqs.push(twin);
                eqs.push(quote! {
                    #[doc = concat!("Velocity indices (within the first-order velocity block) of the unknowns of ", #what, "'s projected system; the others are held.")]
                    pub const #free_const: [usize; #cf] = [#(#free),*];
                    #rate_fn
                });
                quote!(Some(#rate))
            } else {
                quote!(None)
            };
            perturbed = true;
            specs.push(quote! {
                #[doc = #spec_doc]
                pub static #spec: PerturbedSpec<N0_X, N0_POS, N0_FREE, N0_TRI, #cx, #cp, #cf, #ct, N_TAU, N_ACT> = PerturbedSpec {
                    zero: &ZERO,
                    form: FirstOrderForm::#variant,
                    function: #fname,
                    free: [#(#free),*],
                    reads: &[#(#reads),*],
                    system: #fid,
                    jacobian: #jac,
                    sensors: #sensors,
                    n_q: #n_q,
                    solve: #solve,
                    rate: #spec_rate,
                    #spec_twin
                    operations: #ops,
                };
            });
            continue;
        }
        // (prefix of the size constants, solution, key of `free`, state dim, positions, doc)
        let (p, kind, key, n_x, n_pos, doc) = match fname {
            "eqs18_19_nonlinear" => (
                "N",
                quote!(Nonlinear),
                "nonlinear",
                lay.dim(),
                lay.n_pos(),
                "The full nonlinear equations of this scene: `kin` = the kinematic rows (19) \
                 (`R_dot_1`, `theta_dot`, `q_dot`; dim N_POS), `mass` = the lower triangle, \
                 packed by rows, of the projected mass matrix `sum T_s^T Mass_s(q) T_s` of eq. (18) \
                 on the free velocities `NONLINEAR.free` (dim N_TRI), `rhs` = the projected \
                 right-hand side `sum T_s^T (rhs_s + loads_s - Mass_s a_s)` of eqs. (18), (25)-(28) \
                 on the same velocities (dim N_FREE). `tau`: torquer torques (N m), `force`: \
                 actuator force amplitudes (N; the runtime's control law computes them from \
                 `eq87_velocity_sensors`).",
            ),
            "eq57_zero_order" => (
                "N0",
                quote!(Zero),
                "zero",
                6 * (n_bodies + 1),
                3 + 3 * n_bodies,
                "The zero-order (rigid-body maneuver) equations of this scene, eq. (57), on the \
                 state `[R_1, theta_1..theta_N, V_1, omega_1..omega_N]` (45a): `kin` = the \
                 kinematic rows (31) (`R_dot_1 = C_1^T V_1`, `theta_dot`; dim N0_POS), `mass` = \
                 the packed lower triangle of `T_0^T M_0 T_0` on the free velocities `ZERO.free` \
                 (dim N0_TRI), `rhs` = `T_0^T [C_0 x^u + B_0 f - M_0 T_0-dot x]` on the same \
                 velocities (dim N0_FREE). `tau`: torquer torques (N m); `force` is empty (the \
                 actuators feed back elastic motion, which is first order).",
            ),
            other => {
                return Err(CodegenError::Script(format!(
                    "unknown generated function `{other}`"
                )))
            }
        };
        let free = indices(&json["free"][key]);
        let (n_free, n_tri) = (free.len(), free.len() * (free.len() + 1) / 2);
        let c = |s: &str| format_ident!("{p}_{s}");
        let (cx, cp, cf, ct) = (c("X"), c("POS"), c("FREE"), c("TRI"));
        let na = if key == "zero" {
            quote!(0)
        } else {
            quote!(N_ACT)
        };
        // The zero-order system and a nonlinear one of at most `FUSE_LIMIT` operations run once
        // per right-hand side with their solve: both are inlined into a fused `<function>_rate`
        // (below).
        let ops = emit::operation_count(f);
        let fused = key == "zero" || ops <= FUSE_LIMIT;
        let inline = if fused {
            emit::Inline::Always
        } else {
            emit::Inline::Never
        };
        eqs.push(emit::function_inlined(
            f,
            doc,
            &[quote!(#cx), quote!(N_TAU), na.clone(), quote!()],
            &[quote!(#cp), quote!(#ct), quote!(#cf)],
            inline,
        )?);
        let solve = push_solve(&mut eqs, key, n_free, f, &quote!(#ct), &quote!(#cf), inline);
        operations.push((fname.to_string(), ops));
        let reads: Vec<_> = emit::input_reads(f, 0)
            .into_iter()
            .map(emit::index)
            .collect();
        let free: Vec<_> = free.into_iter().map(emit::index).collect();
        let free_const = format_ident!("FREE_{}", key.to_uppercase());
        let [n_x, n_pos, n_free, n_tri, ops] = [n_x, n_pos, n_free, n_tri, ops].map(emit::index);
        let spec = format_ident!("{}", key.to_uppercase());
        let has_jacobian = funcs
            .iter()
            .any(|g| g["name"].as_str() == Some("eqs18_19_jacobian"));
        let jac = if key == "nonlinear" && has_jacobian {
            quote!(Some(eqs18_19_jacobian))
        } else {
            quote!(None)
        };
        let (spec_sensors, spec_n_q) = if key == "zero" {
            (quote!(None), emit::index(0))
        } else {
            (sensors.clone(), n_q.clone())
        };
        let fid = format_ident!("{}", fname);
        let what = format!("the `{key}` solution");
        let spec_doc =
            format!("The generated {what} of this scene, for `flexmb_runtime::generated::Scene`.");
        eqs.push(quote! {
            #[doc = concat!("State dimension of ", #what, ".")]
            pub const #cx: usize = #n_x;
            #[doc = concat!("Positions (= velocities) of ", #what, ".")]
            pub const #cp: usize = #n_pos;
            #[doc = concat!("Free (not locked) velocities of ", #what, ": the size of its projected system.")]
            pub const #cf: usize = #n_free;
            #[doc = concat!("Packed lower triangle of the projected mass matrix of ", #what, ".")]
            pub const #ct: usize = #n_tri;
            #[doc = concat!("Velocity indices (within the velocity block) of the unknowns of ", #what, "'s projected system; the others are locked.")]
            pub const #free_const: [usize; #cf] = [#(#free),*];
        });
        // The whole state rate in one function (what `Scene` calls per right-hand side): the
        // system and its solve inlined into it, `dx` written directly.
        let mut spec_twin = quote!(rate_avx2: None,);
        let spec_rate = if fused {
            let rate = format_ident!("{fname}_rate");
            let (what_rate, eq) = if key == "zero" {
                ("zero-order", "eq. (57)")
            } else {
                ("nonlinear", "eqs. (18)-(19)")
            };
            let rate_doc = format!(
                "The {what_rate} state rate `dx = [kin; v_dot]` of {eq} at `(x, tau, force)`: \
                 `{fname}`, then `{solve}` on its mass matrix, both inlined here (the mass \
                 matrix's constant entries fold into the factorization), `v_dot` on the free \
                 velocities `{free_const}` and 0 on the locked ones; what \
                 `flexmb_runtime::generated::Scene` calls per right-hand side. `Err(i)`: as \
                 `{solve}`."
            );
            let (twin, rate_fn, twin_field) = fused_rate(
                &rate,
                &rate_doc,
                &[
                    ("x", quote!(#cx)),
                    ("tau", quote!(N_TAU)),
                    ("force", quote!(#na)),
                    ("params", quote!()),
                ],
                ("dx", &cx),
                [&cp, &ct, &cf],
                &fid,
                &solve,
                &free_const,
            );
            spec_twin = twin_field;
            eqs.push(twin);
            eqs.push(rate_fn);
            quote!(Some(#rate))
        } else {
            quote!(None)
        };
        let spec_prescribed = if prescribed {
            let i = emit::index(flexmb_runtime::generated::PRESCRIBED_VELOCITY);
            quote!(Some(#i))
        } else {
            quote!(None)
        };
        // The numbers the function takes (`params`): those of the model it was generated from,
        // for a caller without the runtime (the runtime fills them from the model it runs).
        let (spec_params, spec_prepare, spec_numbers) = if key == "zero" {
            let t = traced::zero_order(model);
            let n = emit::index(t.params.len());
            let values = t.params.iter().map(|&v| emit::number(v));
            eqs.push(quote! {
                #[doc = "The `params` of `eq57_zero_order` for the model this module was \
                         generated from (`eq57_zero_order_params` at its numbers). Another \
                         model of the same structure runs the same function with its own."]
                pub const ZERO_PARAMS: [f64; #n] = [#(#values),*];
            });
            (
                quote!(&ZERO_PARAMS),
                quote!(Some(eq57_zero_order_params)),
                emit::index(t.numbers.len()),
            )
        } else {
            (quote!(&[]), quote!(None), emit::index(0))
        };
        specs.push(quote! {
            #[doc = #spec_doc]
            pub static #spec: SceneSpec<#cx, #cp, #cf, #ct, N_TAU, #na> = SceneSpec {
                name: NAME,
                source: SOURCE,
                model_text: MODEL_TEXT,
                source_hash: SOURCE_HASH,
                solution: SolutionKind::#kind,
                function: #fname,
                free: #free_const,
                theta_2: &[#(#theta_2),*],
                reads: &[#(#reads),*],
                prescribed: #spec_prescribed,
                system: #fid,
                params: #spec_params,
                prepare: #spec_prepare,
                numbers: #spec_numbers,
                sensors: #spec_sensors,
                n_q: #spec_n_q,
                jacobian: #jac,
                solve: #solve,
                rate: #spec_rate,
                #spec_twin
                operations: #ops,
            };
        });
    }
    let ops_sum: usize = operations.iter().map(|o| o.1).sum();
    let ops_total = emit::index(ops_sum);
    let model_path = format!("/{rel}");
    let [n_tau, n_act, n_bodies] = [n_tau, n_act, n_bodies].map(emit::index);
    let tau_doc = if prescribed {
        " Time-given inputs `tau`: the torquers' torques (N m, one each), then the angular \
         acceleration (rad/s^2) of the prescribed root rotation (`[[prescribed]]`), whose rate \
         the functions read from the state and whose velocity is held out of the projected \
         system (`b - A[:, i] a_i`, as `spin::hold` on the generic path)."
    } else {
        " Torquers (one torque value each)."
    };
    let name_const = quote! {
        /// Model name.
        pub const NAME: &str = #name;
    };
    let scene_tokens = quote! {
        #[doc = #tau_doc]
        pub const N_TAU: usize = #n_tau;
        /// Actuators (one force input each).
        pub const N_ACT: usize = #n_act;
        /// Bodies.
        pub const N_BODIES: usize = #n_bodies;
        /// Elastic coordinates (the length of the sensors' input `p`, the state's tail).
        pub const N_Q: usize = #n_q;
        #(#eqs)*
    };
    let eq_tokens = quote! {
        #name_const
        #scene_tokens
    };
    let perturbed_spec = perturbed.then(|| {
        quote!(
            use flexmb_runtime::generated::perturbed::PerturbedSpec;
        )
    });
    let first_order_form = perturbed.then(|| {
        quote!(
            use flexmb_runtime::model::FirstOrderForm;
        )
    });
    let own_head = quote! {
        #perturbed_spec
        use flexmb_runtime::generated::SceneSpec;
        #first_order_form
        use flexmb_runtime::solution::SolutionKind;
        /// The model file this module was generated from.
        pub const SOURCE: &str = #rel;
        /// Its text, for building the scene without the file.
        pub const MODEL_TEXT: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), #model_path));
        /// `flexmb_runtime::generated::source_hash` of the model text.
        pub const SOURCE_HASH: u64 = #hash;
        /// Arithmetic operations of all generated functions.
        pub const OPERATIONS: usize = #ops_total;
    };
    let tokens = quote! {
        #own_head
        #eq_tokens
        #(#specs)*
    };
    let own_tokens = quote! {
        #own_head
        #name_const
        #(#specs)*
    };
    let unparse = |tokens: proc_macro2::TokenStream| {
        syn::parse2::<syn::File>(tokens)
            .map(|file| prettyplease::unparse(&file))
            .map_err(|e| CodegenError::Script(format!("emitted Rust does not parse: {e}")))
    };
    // Functions the script left out over its size limits (the runtime then uses finite
    // differences, or the generic path for a missing first-order system).
    let left_out: Vec<String> = json["left_out"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| format!("{} ({} operations)", e[0].as_str().unwrap_or("?"), e[1]))
                .collect()
        })
        .unwrap_or_default();
    let left_out = if left_out.is_empty() {
        String::new()
    } else {
        format!("{LEFT_OUT}{}\n", left_out.join(", "))
    };
    let header = format!(
        "// @generated by flexmb-codegen from {rel}; do not edit.\n\
         // CasADi {}, {} arithmetic operations.\n{left_out}\n",
        json["casadi"].as_str().unwrap_or("?"),
        ops_sum
    );
    let source = header.clone() + &unparse(tokens)?;
    let equations = header + &unparse(eq_tokens)?;
    Ok(ModuleSource {
        source,
        equations,
        operations,
        own: unparse(own_tokens)?,
        // The scene's tokens as text: the same for the same scene (this is not the source
        // written, so it need not be formatted).
        scene_hash: source_hash(&scene_tokens.to_string()),
    })
}

/// A fused `<function>_rate` (doc `doc`): the system `system` on the `inputs` (name, size of
/// each `&[f64; size]`), then its solve `solve`, both inlined, the state rate written into the
/// output `dx` (name, size) as `kin`, then the solved velocities on `free` (`[kin, triangle,
/// free]` sizes in `sizes`) and 0 on the others; and its AVX2 twin `<function>_rate_avx2`, the
/// same function compiled with `#[target_feature(enable = "avx2")]`. The three-operand encoding
/// spares the register copies of the two-operand SSE2 code (the three-beam first-order rate:
/// about 24 % faster in a throwaway measurement); Rust does not contract `a * b + c` into FMA,
/// so the twin gives the same results bit for bit (`tests/generated_avx2.rs` checks it). x86_64
/// only; the runtime calls it where the CPU reports AVX2
/// (`flexmb_runtime::generated::cpu_has_avx2`). Returns `(twin, rate, the spec's rate_avx2
/// field)`.
#[allow(clippy::too_many_arguments)]
fn fused_rate(
    rate: &proc_macro2::Ident,
    doc: &str,
    inputs: &[(&str, proc_macro2::TokenStream)],
    (dx, dx_size): (&str, &proc_macro2::Ident),
    [cp, ct, cf]: [&proc_macro2::Ident; 3],
    system: &proc_macro2::Ident,
    solve: &proc_macro2::Ident,
    free: &proc_macro2::Ident,
) -> (
    proc_macro2::TokenStream,
    proc_macro2::TokenStream,
    proc_macro2::TokenStream,
) {
    let names: Vec<_> = inputs.iter().map(|(n, _)| format_ident!("{n}")).collect();
    // An empty size: a slice (the model's numbers).
    let types: Vec<_> = (inputs.iter())
        .map(|(_, s)| {
            if s.is_empty() {
                quote!(&[f64])
            } else {
                quote!(&[f64; #s])
            }
        })
        .collect();
    let dx = format_ident!("{dx}");
    let params = quote!(#(#names: #types),*, #dx: &mut [f64; #dx_size]);
    let twin = format_ident!("{rate}_avx2");
    let twin_doc = format!(
        "`{rate}` compiled for AVX2 (same operations, the same results bit for bit), which the \
         runtime calls where the CPU has it."
    );
    (
        quote! {
            #[doc = #twin_doc]
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            #[inline(never)]
            pub fn #twin(#params) -> Result<(), usize> {
                #rate(#(#names),*, #dx)
            }
        },
        quote! {
            #[doc = #doc]
            #[inline(always)]
            pub fn #rate(#params) -> Result<(), usize> {
                let (mut kin, mut mass, mut rhs) = ([0.0; #cp], [0.0; #ct], [0.0; #cf]);
                #system(#(#names),*, &mut kin, &mut mass, &mut rhs);
                #solve(&mut mass, &mut rhs)?;
                #dx[..#cp].copy_from_slice(&kin);
                #dx[#cp..].fill(0.0);
                for (k, &i) in #free.iter().enumerate() {
                    #dx[#cp + i] = rhs[k];
                }
                Ok(())
            }
        },
        quote! {
            #[cfg(target_arch = "x86_64")]
            rate_avx2: Some(#twin),
            #[cfg(not(target_arch = "x86_64"))]
            rate_avx2: None,
        },
    )
}

/// `eqs57_78_jacobian_<form>` of a scene whose perturbed Jacobian is over the size limit: the
/// same signature as the whole function, calling its parts (`expand_perturbed_jacobian`): the
/// head for every output but `dres1`, then each block of `dres1`'s columns into its contiguous
/// (column-major) slice.
fn split_wrapper(sp: &serde_json::Value) -> Result<proc_macro2::TokenStream, CodegenError> {
    let bad = |what: &str| CodegenError::Script(format!("bad split entry: {what}"));
    let name = sp["name"].as_str().ok_or_else(|| bad("name"))?;
    let form = name
        .strip_prefix("eqs57_78_jacobian_")
        .ok_or_else(|| bad("name"))?;
    let p = if form == "free_joint" { "N1F" } else { "N1P" };
    let (cx, cf) = (format_ident!("{p}_X"), format_ident!("{p}_FREE"));
    let id = format_ident!("{name}");
    let head = format_ident!("{}", sp["head"].as_str().ok_or_else(|| bad("head"))?);
    let blocks = sp["blocks"].as_array().ok_or_else(|| bad("blocks"))?;
    let calls = blocks
        .iter()
        .map(|b| {
            let f = format_ident!("{}", b[0].as_str().ok_or_else(|| bad("block"))?);
            let (c0, c1) = (b[1].as_u64().unwrap_or(0), b[2].as_u64().unwrap_or(0));
            let [c0, c1] = [c0, c1].map(|c| emit::index(c as usize));
            Ok(quote! {
                #f(x0, a0, x1, e1, tau, force, &mut dres1[#c0 * #cf..#c1 * #cf]);
            })
        })
        .collect::<Result<Vec<_>, CodegenError>>()?;
    let doc = format!(
        "The Jacobian of the perturbed solution ({form}), as `eqs57_78_jacobian_<form>` of a \
         smaller scene (`dres1` column-major): its {} instructions are over flexmb-codegen's \
         size limit, so it is generated in {} parts each under it (`{}` and the column blocks \
         of `dres1`), which this calls in turn.",
        sp["whole"],
        blocks.len() + 1,
        sp["head"].as_str().unwrap_or("")
    );
    Ok(quote! {
        #[doc = #doc]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        pub fn #id(
            x0: &[f64; N0_X],
            a0: &[f64; N0_POS],
            x1: &[f64; #cx],
            e1: &[f64; #cf],
            tau: &[f64; N_TAU],
            force: &[f64; N_ACT],
            dkin0: &mut [f64],
            dres0: &mut [f64],
            dkin1: &mut [f64],
            dkin1_a0: &mut [f64],
            dres1: &mut [f64],
            dres1_a0: &mut [f64],
            dres1_force: &mut [f64],
        ) {
            #head(x0, a0, x1, e1, tau, force, dkin0, dres0, dkin1, dkin1_a0, dres1_a0, dres1_force);
            #(#calls)*
        }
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
                "{rel}: the same scene as {canon_rel}: its equations are compiled once, in \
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

/// Emits `ldlt_solve_<key>`, the solve of the `n_free` x `n_free` mass matrix (packed size
/// `tri`) of the generated function `f` on its sparsity pattern, into `eqs`; returns its name.
fn push_solve(
    eqs: &mut Vec<proc_macro2::TokenStream>,
    key: &str,
    n_free: usize,
    f: &serde_json::Value,
    tri: &proc_macro2::TokenStream,
    free: &proc_macro2::TokenStream,
    inline: emit::Inline,
) -> proc_macro2::Ident {
    let name = format!("ldlt_solve_{key}");
    eqs.push(emit::ldlt_solve(
        &name,
        n_free,
        &mass_nonzeros(f),
        tri,
        free,
        inline,
    ));
    format_ident!("{}", name)
}

/// The row-packed nonzero entries of a generated function's mass matrix (its second output),
/// sorted: the pattern `emit::ldlt_solve` follows.
fn mass_nonzeros(f: &serde_json::Value) -> Vec<usize> {
    let mut nonzeros = f["outputs"][1]["rows"]
        .as_array()
        .map(|r| {
            r.iter()
                .filter_map(|v| v.as_u64())
                .map(|v| v as usize)
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    nonzeros.sort_unstable();
    nonzeros.dedup();
    nonzeros
}
