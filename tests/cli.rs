//! The command line, end to end: the three-beam example writes the documented states.csv and
//! the pictures; bad input gives a clear error and a non-zero exit, never a panic.

use std::path::{Path, PathBuf};
use std::process::Command;

fn flexmb() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flexmb"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn simulate_three_beam_zero_writes_states_and_figures() {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "simulate",
            "models/three_beam.toml",
            "--solution",
            "zero",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{}",
        stdout,
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("final angles") && stdout.contains("wall time"),
        "{stdout}"
    );
    let (header, rows) = read_csv(&out.path().join("states.csv"));
    assert_eq!(header[0], "t");
    for body in ["beam1", "beam2", "beam3"] {
        for q in [
            "R.x", "R.y", "R.z", "theta.1", "theta.2", "theta.3", "V.x", "V.y", "V.z", "omega.x",
            "omega.y", "omega.z",
        ] {
            let col = format!("{body}.{q}");
            assert!(header.contains(&col), "missing column {col}");
        }
    }
    assert_eq!(header.len(), 1 + 3 * 12);
    // One row per output step of the model file (0.02 s over 10 s), the last at t_end.
    assert_eq!(rows.len(), 501);
    assert!((rows.last().unwrap()[0] - 10.0).abs() < 1e-12);
    // beam3's R is its hinge: at t = 0 it is at (-5, 0, 0) (FORMULATION.md geometry).
    let i = header.iter().position(|h| h == "beam3.R.x").unwrap();
    assert!((rows[0][i] + 5.0).abs() < 1e-12);
    for f in ["configuration", "joint_translations", "rotations"] {
        for ext in ["png", "svg"] {
            let p = out.path().join(format!("{f}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 5000, "{} missing or empty", p.display());
        }
    }
}

#[test]
fn rk4_with_dt_override_runs() {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "simulate",
            "models/three_beam.toml",
            "--integrator",
            "rk4",
            "--dt",
            "0.01",
            "--no-plots",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("rk4"));
}

#[test]
fn broken_model_gives_file_line_and_fix_without_panic() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let good = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    std::fs::write(
        &bad,
        good.replacen("length = 10.0             # m", "length = -10.0", 1),
    )
    .unwrap();
    let o = flexmb()
        .args(["simulate"])
        .arg(&bad)
        .args(["--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("bad.toml:") && err.contains("length") && err.contains("fix"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_arguments_give_clear_errors() {
    let out = tempfile::tempdir().unwrap();
    for args in [
        vec!["simulate", "models/three_beam.toml", "--rtol", "-1"],
        vec!["simulate", "models/does_not_exist.toml"],
        vec![
            "simulate",
            "models/three_beam.toml",
            "--solution",
            "nonlinear",
        ],
    ] {
        let o = flexmb()
            .current_dir(root())
            .args(&args)
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(
            err.starts_with("error:") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}
