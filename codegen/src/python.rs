//! Finding a Python with the pinned CasADi, installing it into the target directory if needed
//! (never system-wide), and running the expansion script.

use crate::{CodegenError, REQUIREMENTS};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A Python interpreter and the `PYTHONPATH` entry that holds the pinned CasADi (if any).
pub struct Python {
    pub program: String,
    pub path: Option<PathBuf>,
}

fn pinned_casadi() -> &'static str {
    REQUIREMENTS
        .lines()
        .find_map(|l| l.trim().strip_prefix("casadi=="))
        .unwrap_or("3.6.7")
}

fn command(py: &Python) -> Command {
    let mut c = Command::new(&py.program);
    if let Some(p) = &py.path {
        let mut paths = vec![p.clone()];
        if let Some(old) = std::env::var_os("PYTHONPATH") {
            paths.extend(std::env::split_paths(&old));
        }
        c.env(
            "PYTHONPATH",
            std::env::join_paths(paths).unwrap_or_default(),
        );
    }
    c
}

/// Whether `py` imports the pinned CasADi. `Err` if the interpreter cannot be started.
fn has_casadi(py: &Python) -> Result<bool, CodegenError> {
    let check = format!(
        "import sys, casadi; sys.exit(0 if casadi.__version__ == '{}' else 3)",
        pinned_casadi()
    );
    match command(py)
        .args(["-c", &check])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
    {
        Ok(s) => Ok(s.success()),
        Err(e) => Err(CodegenError::Python(format!(
            "cannot run Python `{}` ({e}). The build expands the model equations with CasADi \
             and needs Python 3.9+ with pip: install it (e.g. `apt-get install python3 \
             python3-pip`) or set FLEXMB_PYTHON to an interpreter",
            py.program
        ))),
    }
}

/// A Python that imports the pinned CasADi: `FLEXMB_PYTHON` (else `python3`), with the copy in
/// `dir` if there is one, else its own; else the pinned requirements are installed into `dir`.
pub fn provision(dir: &Path) -> Result<Python, CodegenError> {
    let program = std::env::var("FLEXMB_PYTHON").unwrap_or_else(|_| "python3".into());
    let local = Python {
        program: program.clone(),
        path: Some(dir.to_path_buf()),
    };
    if dir.exists() && has_casadi(&local)? {
        return Ok(local);
    }
    let own = Python {
        program: program.clone(),
        path: None,
    };
    if has_casadi(&own)? {
        return Ok(own);
    }
    // Install beside, then rename: two builds at once never see a half-installed copy.
    let tmp = dir.with_extension(format!("tmp{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let req = tmp.with_extension("requirements.txt");
    std::fs::create_dir_all(dir.parent().unwrap_or(dir)).map_err(|e| CodegenError::Io {
        path: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(&req, REQUIREMENTS).map_err(|e| CodegenError::Io {
        path: req.clone(),
        message: e.to_string(),
    })?;
    let out = Command::new(&program)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "--target",
        ])
        .arg(&tmp)
        .arg("-r")
        .arg(&req)
        .output()
        .map_err(|e| CodegenError::Python(format!("cannot run `{program} -m pip`: {e}")))?;
    let _ = std::fs::remove_file(&req);
    if !out.status.success() {
        return Err(CodegenError::Python(format!(
            "`{program} -m pip install --target {} -r requirements.txt` failed; install pip \
             (e.g. `apt-get install python3-pip`) or `pip install casadi=={}` yourself, or set \
             FLEXMB_PYTHON to a Python that has it:\n{}",
            tmp.display(),
            pinned_casadi(),
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    if std::fs::rename(&tmp, dir).is_err() {
        // Another build finished first; use its copy.
        let _ = std::fs::remove_dir_all(&tmp);
    }
    if !has_casadi(&local)? {
        return Err(CodegenError::Python(format!(
            "casadi=={} was installed into {} but `{program}` cannot import it",
            pinned_casadi(),
            dir.display()
        )));
    }
    // Said once it is done, in the past tense: cargo shows a build script's warnings again on
    // every later build that does not rerun it, where "installing" would be untrue.
    println!(
        "cargo:warning=flexmb-codegen: the build installed the pinned casadi=={} \
         (python/requirements.txt) into {} with `{program} -m pip` (once; not system-wide)",
        pinned_casadi(),
        dir.display()
    );
    Ok(local)
}

/// Runs the expansion script on a scene description; returns its standard output.
pub fn run_script(py: &Python, script: &str, scene: &str) -> Result<String, CodegenError> {
    let mut child = command(py)
        .args(["-c", script])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| CodegenError::Python(format!("cannot run `{}`: {e}", py.program)))?;
    if let Some(mut stdin) = child.stdin.take() {
        stdin
            .write_all(scene.as_bytes())
            .map_err(|e| CodegenError::Script(format!("cannot write the scene: {e}")))?;
    }
    let out = child
        .wait_with_output()
        .map_err(|e| CodegenError::Script(e.to_string()))?;
    if !out.status.success() {
        return Err(CodegenError::Script(
            String::from_utf8_lossy(&out.stderr).into_owned(),
        ));
    }
    String::from_utf8(out.stdout).map_err(|e| CodegenError::Script(e.to_string()))
}
