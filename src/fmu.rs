//! `flexmb fmu MODEL [--solution zero|perturbed|nonlinear] [--dt X] --out DIR`: an FMI 2.0
//! co-simulation FMU of a model's solution, `DIR/<model name>.fmu`. Its shared library is the
//! `flexmb-fmu` crate (`fmu/`, built by `cargo build --release` next to this binary): it reads
//! the model file and the settings the archive carries in `resources/`, and steps the solution
//! with [`flexmb_runtime::integrate::FixedStepper`] (RK4 at `dt`, substeps within each
//! communication step) on the generated path where the build has the model's structure.
//!
//! The variables ([`Variables`]), shared by the archive's `modelDescription.xml` and the
//! library, in the order of their value references:
//! - inputs: each torquer's torque `<torquer>.torque` (N m) and, but for the zero-order
//!   solution (which has no elastic motion), each actuator's force `<actuator>.force` (N),
//!   added to what the model file applies (zero inputs: the model file's run);
//! - outputs: the `states.csv` columns after `t`, by their names;
//! - parameters: every number of the model file by its path (`beam2.length`), set before the
//!   initialization ends.

use crate::cli::FmuArgs;
use anyhow::{anyhow, bail, Context, Result};
use flexmb_runtime::model::{edit, Model};
use flexmb_runtime::output::states_header;
use flexmb_runtime::solution::SolutionKind;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The settings the archive carries in `resources/fmu.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub solution: SolutionKind,
    /// RK4's step (s).
    pub dt: f64,
}

impl Config {
    pub fn to_toml(&self) -> String {
        format!("solution = \"{}\"\ndt = {:?}\n", self.solution, self.dt)
    }

    pub fn from_toml(text: &str) -> Result<Config, String> {
        let v: toml::Value = toml::from_str(text).map_err(|e| format!("fmu.toml: {e}"))?;
        let name = v.get("solution").and_then(toml::Value::as_str);
        let solution = name
            .and_then(SolutionKind::from_name)
            .ok_or_else(|| format!("fmu.toml: solution = {name:?}"))?;
        let dt = v
            .get("dt")
            .and_then(toml::Value::as_float)
            .filter(|d| *d > 0.0 && d.is_finite())
            .ok_or("fmu.toml: dt must be a positive number")?;
        Ok(Config { solution, dt })
    }
}

/// The FMU's variables. Value references: the inputs from 0, then the outputs, then the
/// parameters.
#[derive(Debug, Clone)]
pub struct Variables {
    /// `<torquer>.torque`, then `<actuator>.force`.
    pub inputs: Vec<String>,
    /// How many of the inputs are torques (the first ones).
    pub n_torques: usize,
    /// The `states.csv` columns after `t`.
    pub outputs: Vec<String>,
    /// The model file's numbers by path, with their values in the file.
    pub parameters: Vec<(String, f64)>,
}

impl Variables {
    /// The variables of solution `kind` of `model` (read from `text`).
    pub fn of(model: &Model, text: &str, kind: SolutionKind) -> Result<Variables, String> {
        let mut inputs: Vec<String> = (model.torquers.iter())
            .map(|t| format!("{}.torque", t.name))
            .collect();
        // The zero-order solution has no elastic motion for the actuators to act on.
        if kind != SolutionKind::Zero {
            inputs.extend(model.actuators.iter().map(|a| format!("{}.force", a.name)));
        }
        let counts = crate::request::elastic_counts(model, kind);
        let outputs: Vec<String> = states_header(model, &counts).into_iter().skip(1).collect();
        let doc: toml::Value = toml::from_str(text).map_err(|e| e.to_string())?;
        let taken: std::collections::HashSet<&String> = inputs.iter().chain(&outputs).collect();
        let parameters = (edit::numbers(&doc).into_iter())
            .filter(|(p, _)| !taken.contains(p))
            .collect();
        Ok(Variables {
            n_torques: model.torquers.len(),
            inputs,
            outputs,
            parameters,
        })
    }

    pub fn first_output(&self) -> usize {
        self.inputs.len()
    }

    pub fn first_parameter(&self) -> usize {
        self.inputs.len() + self.outputs.len()
    }

    pub fn len(&self) -> usize {
        self.first_parameter() + self.parameters.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The model's name as a C identifier: the FMU's `modelIdentifier` and its library's name.
pub fn identifier(name: &str) -> String {
    let mut id: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if !id.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') {
        id.insert(0, '_');
    }
    id
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A GUID of the model text and the settings (FNV-1a, shaped as a GUID): the library checks it.
pub fn guid(text: &str, config: &Config) -> String {
    let h = |seed: u64| {
        let mut h: u64 = 0xcbf29ce484222325 ^ seed;
        for b in text.bytes().chain(config.to_toml().bytes()) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
        h
    };
    let (a, b) = (h(0), h(0x9e3779b97f4a7c15));
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// `modelDescription.xml` of the FMU of `model` (read from `text`).
pub fn model_description(
    model: &Model,
    text: &str,
    config: &Config,
    vars: &Variables,
    path_note: &str,
) -> String {
    let id = identifier(&model.name);
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" generationTool="flexmb {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        xml(&model.name),
        guid(text, config),
        xml(&format!(
            "flexmb, {} solution of {}, RK4 at dt = {} s; {path_note}",
            config.solution,
            model.source.display(),
            config.dt
        )),
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        s,
        r#"  <CoSimulation modelIdentifier="{id}" canHandleVariableCommunicationStepSize="true" canNotUseMemoryManagementFunctions="true"/>"#
    );
    let _ = writeln!(
        s,
        r#"  <DefaultExperiment startTime="0" stopTime="{:?}" stepSize="{:?}"/>"#,
        model.simulation.t_end,
        model.simulation.output_step.min(model.simulation.t_end)
    );
    s.push_str("  <ModelVariables>\n");
    let mut vr = 0usize;
    for (i, name) in vars.inputs.iter().enumerate() {
        let what = if i < vars.n_torques {
            "torque (N m) added to the torquer's profile"
        } else {
            "force (N) added to the actuator's law"
        };
        let _ = writeln!(
            s,
            r#"    <ScalarVariable name="{}" valueReference="{vr}" causality="input" variability="continuous" description="{what}"><Real start="0.0"/></ScalarVariable>"#,
            xml(name)
        );
        vr += 1;
    }
    for name in &vars.outputs {
        let _ = writeln!(
            s,
            r#"    <ScalarVariable name="{}" valueReference="{vr}" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>"#,
            xml(name)
        );
        vr += 1;
    }
    for (name, v) in &vars.parameters {
        let _ = writeln!(
            s,
            r#"    <ScalarVariable name="{}" valueReference="{vr}" causality="parameter" variability="fixed" initial="exact" description="the model file's number"><Real start="{v:?}"/></ScalarVariable>"#,
            xml(name)
        );
        vr += 1;
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    // Indices are 1-based positions in ModelVariables. The outputs are functions of the state
    // alone: no input reaches them within a step (no direct feedthrough).
    let outputs = (vars.first_output() + 1)..=(vars.first_parameter());
    for k in outputs.clone() {
        let _ = writeln!(s, r#"      <Unknown index="{k}" dependencies=""/>"#);
    }
    s.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for k in outputs {
        let _ = writeln!(s, r#"      <Unknown index="{k}"/>"#);
    }
    s.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    s
}

/// The FMU's shared library of this build, next to the running binary.
fn library() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the running binary")?;
    let dir = exe
        .parent()
        .ok_or_else(|| anyhow!("the binary has no folder"))?;
    let name = format!(
        "{}flexmb_fmu{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    // `cargo run` and the installed binary sit next to it; the tests' binaries one folder down.
    for d in [dir, dir.parent().unwrap_or(dir)] {
        let p = d.join(&name);
        if p.exists() {
            return Ok(p);
        }
    }
    bail!(
        "the FMU's library {name} is not next to {}\n  fix: `cargo build --release` builds it \
         (the flexmb-fmu crate, fmu/)",
        exe.display()
    )
}

/// FMI's name of this platform's binaries folder.
fn platform() -> Result<&'static str> {
    Ok(match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => "linux64",
        ("linux", "x86") => "linux32",
        ("macos", _) => "darwin64",
        ("windows", "x86_64") => "win64",
        (os, arch) => bail!("no FMI 2.0 platform name for {os} on {arch}"),
    })
}

pub fn run(args: &FmuArgs) -> Result<()> {
    let text = std::fs::read_to_string(&args.model)
        .with_context(|| format!("cannot read {}", args.model.display()))?;
    let model = Model::from_str(&text, &args.model)?;
    let solution = match args.solution {
        crate::cli::Solution::Zero => SolutionKind::Zero,
        crate::cli::Solution::Perturbed => SolutionKind::Perturbed,
        crate::cli::Solution::Nonlinear => SolutionKind::Nonlinear,
    };
    if !(args.dt > 0.0 && args.dt.is_finite()) {
        bail!("--dt must be a positive number, got {}", args.dt);
    }
    let config = Config {
        solution,
        dt: args.dt,
    };
    // The path the FMU will step, and a check that the solution builds.
    let resolved = crate::request::rk4_stepper(
        &model,
        &text,
        &crate::request::Request::new(solution),
        args.dt,
        crate::request::Names::Flags,
    )?
    .resolved;
    let vars = Variables::of(&model, &text, solution).map_err(|e| anyhow!("{e}"))?;
    let id = identifier(&model.name);
    let lib = library()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let file = args.out.join(format!("{id}.fmu"));
    let description = model_description(&model, &text, &config, &vars, &resolved.path_note);
    write_archive(
        &file,
        &[
            ("modelDescription.xml", description.into_bytes()),
            (
                &format!(
                    "binaries/{}/{id}{}",
                    platform()?,
                    std::env::consts::DLL_SUFFIX
                ),
                std::fs::read(&lib).with_context(|| format!("cannot read {}", lib.display()))?,
            ),
            ("resources/model.toml", text.clone().into_bytes()),
            ("resources/fmu.toml", config.to_toml().into_bytes()),
        ],
    )
    .with_context(|| format!("cannot write {}", file.display()))?;
    println!(
        "wrote {} (FMI 2.0 co-simulation, {} solution, RK4 at dt = {} s; {} inputs, {} \
         outputs, {} parameters; path: {})",
        file.display(),
        solution,
        args.dt,
        vars.inputs.len(),
        vars.outputs.len(),
        vars.parameters.len(),
        resolved.path_note
    );
    Ok(())
}

/// A zip archive of `entries` (deflated), FMI's layout.
fn write_archive(file: &Path, entries: &[(&str, Vec<u8>)]) -> Result<()> {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(file)?);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in entries {
        zip.start_file(*name, options)?;
        zip.write_all(bytes)?;
    }
    zip.finish()?;
    Ok(())
}
