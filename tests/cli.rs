//! The command line, end to end: the three-beam example writes the documented states.csv and
//! the pictures; bad input gives a clear error and a non-zero exit, never a panic.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{read_csv, run_ok};

fn flexmb() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flexmb"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn simulate_three_beam_zero_writes_states_and_figures() {
    // (zero order: no elastic columns, but every body's tip)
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
    // Without --path the build's code for the file steps it, holding the planar scene's
    // out-of-plane coordinates; the generic zero order integrates them instead (checked below
    // to stay at zero), and the summary says which.
    for s in [
        "path: generated (the code built from models/three_beam.toml",
        "planar scene: yes (out-of-plane coordinates held at zero)",
    ] {
        assert!(stdout.contains(s), "{stdout}");
    }
    // The same summary is in summary.txt: stdout is it and then the `wrote:` line.
    let file = std::fs::read_to_string(out.path().join("summary.txt")).unwrap();
    assert!(stdout.starts_with(&file), "{file}\nvs\n{stdout}");
    assert!(stdout[file.len()..].starts_with("wrote: ") && stdout.contains("summary.txt"));
    // Under --quiet nothing is printed, and summary.txt still says which path stepped it.
    let quiet = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args(["simulate", "models/three_beam.toml", "--path", "generic"])
        .args(["--t-end", "1", "--no-plots", "--quiet", "--out"])
        .arg(quiet.path())
        .output()
        .unwrap();
    assert!(o.status.success() && o.stdout.is_empty());
    let file = std::fs::read_to_string(quiet.path().join("summary.txt")).unwrap();
    assert!(file.contains("path: generic (--path generic)"), "{file}");
    let generic = tempfile::tempdir().unwrap();
    let summary = run_ok(
        &[
            "simulate",
            "models/three_beam.toml",
            "--path",
            "generic",
            "--no-plots",
        ],
        generic.path(),
    );
    for s in [
        "path: generic (--path generic)",
        "planar scene: yes (out-of-plane coordinates integrated",
    ] {
        assert!(summary.contains(s), "{summary}");
    }
    let out_of_plane = ["R.z", "theta.1", "theta.2", "V.z", "omega.x", "omega.y"];
    for dir in [out.path(), generic.path()] {
        let (header, rows) = read_csv(&dir.join("states.csv"));
        for (i, h) in header.iter().enumerate() {
            if out_of_plane.iter().any(|c| h.ends_with(&format!(".{c}"))) {
                assert!(rows.iter().all(|r| r[i] == 0.0), "{h} left the plane");
            }
        }
    }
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
    for body in ["beam1", "beam2", "beam3"] {
        for q in ["tip.x", "tip.y", "tip.z"] {
            let col = format!("{body}.{q}");
            assert!(header.contains(&col), "missing column {col}");
        }
    }
    assert_eq!(header.len(), 1 + 3 * 15);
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

/// `--integrator etdrk4 --dt X` steps at X, not at the 2 ms samples `simulate` takes of an
/// elastic run (which bound a fixed-step method's step): on high_gain (perturbed, clamped, so
/// linear and time-invariant; output step 0.05 s) at 2.5e-2 s, 240 steps over 6 s. On such a
/// system ETDRK4 is exact up to rounding whatever its step: its states.csv equals the run at a
/// quarter of the step to 1e-9 of each column's range. It also agrees with DOP853 at rtol 1e-12
/// (`bench`'s reference, 20 000 steps) to 1e-5 of the range: the scene is stiff for the explicit
/// method (its run says so), whose error at the stability limit is some 1e-7..1e-6 of the range
/// in the stiffest column, whatever its tolerance.
#[test]
fn etdrk4_steps_at_its_dt_in_simulate_and_agrees_with_a_tight_dop853() {
    let dirs = [(); 3].map(|_| tempfile::tempdir().unwrap());
    let common = [
        "simulate",
        "models/high_gain.toml",
        "--solution",
        "perturbed",
        "--no-compare-control",
        "--no-plots",
    ];
    let stdout = run_ok(
        &[&common[..], &["--integrator", "etdrk4", "--dt", "0.025"]].concat(),
        dirs[0].path(),
    );
    assert!(
        stdout.contains("steps: 240 accepted")
            && stdout.contains("step size in [2.500e-2, 2.500e-2] s"),
        "{stdout}"
    );
    run_ok(
        &[&common[..], &["--integrator", "etdrk4", "--dt", "0.00625"]].concat(),
        dirs[1].path(),
    );
    run_ok(&[&common[..], &TIGHT_DOP853[..]].concat(), dirs[2].path());
    let states = |k: usize| dirs[k].path().join("states.csv");
    let (halved, dop) = (
        worst_of_range(&states(0), &states(1)),
        worst_of_range(&states(0), &states(2)),
    );
    println!(
        "etdrk4 dt 0.025 vs dt 0.00625: {:.2e} of the range of {}; vs dop853 rtol 1e-12: {:.2e} \
         of the range of {}",
        halved.0, halved.1, dop.0, dop.1
    );
    assert!(halved.0 < 1e-9, "{halved:?}");
    assert!(dop.0 < 1e-5, "{dop:?}");
}

/// The reference run of the CLI comparisons: DOP853 at rtol 1e-12, atol 1e-14 (`bench`'s).
const TIGHT_DOP853: [&str; 6] = [
    "--integrator",
    "dop853",
    "--rtol",
    "1e-12",
    "--atol",
    "1e-14",
];

/// The largest difference of a column of states.csv `a` from the same column of `b` over the
/// column's range in `b` (columns that move less than 1e-9 left out), and that column's name.
fn worst_of_range(a: &Path, b: &Path) -> (f64, String) {
    let (h, a) = read_csv(a);
    let (_, b) = read_csv(b);
    assert_eq!(a.len(), b.len());
    let mut worst = (0.0f64, String::new());
    for c in 1..h.len() {
        let (lo, hi) = b
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), r| {
                (l.min(r[c]), u.max(r[c]))
            });
        if hi - lo < 1e-9 {
            continue;
        }
        let d = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x[c] - y[c]).abs())
            .fold(0.0, f64::max);
        if d / (hi - lo) > worst.0 {
            worst = (d / (hi - lo), h[c].clone());
        }
    }
    worst
}

/// `--relinearize K` forms ETDRK4's linear part again every K steps. On the three-beam maneuver
/// (perturbed, controlled, 3 s across the torque's switch) at 5 ms steps, a linear part formed
/// once at rest leaves the change of the modes with the configuration to the explicit stages;
/// formed every 10 steps it follows them, and the states are more than 10 times closer to
/// DOP853 at rtol 1e-12. The summary counts the Jacobians: the first and one per refresh, 1 +
/// 599 / 10 over 600 steps. With another method the flag is named as unused (0 is refused:
/// `sizes_no_run_can_honour_are_refused_up_front`).
#[test]
fn relinearize_refreshes_etdrk4s_linear_part_and_follows_the_maneuver() {
    let dirs: Vec<tempfile::TempDir> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    let common = [
        "simulate",
        "models/three_beam.toml",
        "--solution",
        "perturbed",
        "--control",
        "on",
        "--no-compare-control",
        "--no-plots",
        "--t-end",
        "3",
    ];
    let etd = ["--integrator", "etdrk4", "--dt", "0.005"];
    run_ok(&[&common[..], &etd[..]].concat(), dirs[0].path());
    let stdout = run_ok(
        &[&common[..], &etd[..], &["--relinearize", "10"]].concat(),
        dirs[1].path(),
    );
    assert!(
        stdout.contains("steps: 600 accepted") && stdout.contains(" 60 Jacobians"),
        "{stdout}"
    );
    run_ok(&[&common[..], &TIGHT_DOP853[..]].concat(), dirs[2].path());
    let reference = dirs[2].path().join("states.csv");
    let frozen = worst_of_range(&dirs[0].path().join("states.csv"), &reference);
    let fresh = worst_of_range(&dirs[1].path().join("states.csv"), &reference);
    println!("etdrk4 dt 5e-3 vs dop853 rtol 1e-12: frozen {frozen:?}, every 10 steps {fresh:?}");
    assert!(fresh.0 < frozen.0 / 10.0, "{fresh:?} vs {frozen:?}");
    let stdout = run_ok(
        &[
            &common[..],
            &[
                "--integrator",
                "rk4",
                "--dt",
                "0.0005",
                "--relinearize",
                "5",
            ],
        ]
        .concat(),
        dirs[0].path(),
    );
    assert!(stdout.contains("--relinearize (only etdrk4"), "{stdout}");
}

/// Flags a run does not use are named in its summary, not dropped in silence.
#[test]
fn simulate_names_the_flags_it_does_not_use() {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "simulate",
            "models/three_beam.toml",
            "--t-end",
            "0.1",
            "--integrator",
            "rk4",
        ])
        .args([
            "--rtol",
            "1e-6",
            "--first-order",
            "free-joint",
            "--no-plots",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout
            .contains("note: not used by this run: --rtol (a fixed-step method, rk4, takes none)")
            && stdout.contains("note: not used by this run: --first-order"),
        "{stdout}"
    );
    let o = flexmb()
        .current_dir(root())
        .args([
            "simulate",
            "models/three_beam.toml",
            "--t-end",
            "0.1",
            "--no-plots",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&o.stdout).contains("not used by this run"));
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
            "--compare",
            "nonlinear",
        ],
        vec!["simulate", "models/three_beam.toml", "--torque-scale", "-1"],
        // The perturbation report runs one path.
        vec![
            "report",
            "models/three_beam.toml",
            "--perturbation",
            "--path",
            "both",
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

/// Sizes and tolerances on the command line that no run can honour are refused before any work
/// with what to give instead (`--t-end 1e300` panicked in the output grid, `--t-end 1e9` aborted
/// on 400 GB, `--rtol 1e-20` ran silently past a minute, `--dt 1e-300` ran 50 million steps);
/// a fixed-step run that diverges says first that its step is the likely cause.
#[test]
fn sizes_no_run_can_honour_are_refused_up_front() {
    let out = tempfile::tempdir().unwrap();
    let tb = "models/three_beam.toml";
    for (args, phrase) in [
        (
            vec!["simulate", tb, "--t-end", "1e300"],
            "--t-end = 1e300 s at the model's `output_step` = 0.02 s is 5.000e301 output points",
        ),
        (
            vec!["simulate", tb, "--t-end", "1e9"],
            "give an end time of at most 20000 s",
        ),
        (
            vec!["report", tb, "--t-end", "1e300"],
            "output points, more than 1e6",
        ),
        (
            vec!["simulate", tb, "--rtol", "1e-20", "--solution", "nonlinear"],
            "rtol = 1e-20 is below 1e-14",
        ),
        // Flags `report` would drop in silence: its perturbation study runs both first-order
        // forms and the nonlinear model, and only it takes torque scales.
        (
            vec!["report", tb, "--solution", "zero", "--perturbation"],
            "the argument '--solution <SOLUTION>' cannot be used with '--perturbation'",
        ),
        (
            vec!["report", tb, "--torque-scales", "1"],
            "the following required arguments were not provided:\n  --perturbation",
        ),
        (
            vec![
                "simulate",
                tb,
                "--integrator",
                "etdrk4",
                "--relinearize",
                "0",
            ],
            "--relinearize 0: the steps between two refreshes of ETDRK4's linear part must be a \
             whole number of 1 or more",
        ),
        (
            vec!["simulate", tb, "--integrator", "rk4", "--dt", "1e-300"],
            "more than the cap of 50000000 steps; use a longer step",
        ),
        (
            vec![
                "simulate",
                "models/high_gain.toml",
                "--solution",
                "perturbed",
                "--integrator",
                "rk4",
                "--dt",
                "0.01",
            ],
            "stopped: at t = 0.020000 s: rk4's fixed step is 1.000e-2 s: if a shorter step or an \
             adaptive method (dop853) does not stop here, this one was too long",
        ),
    ] {
        let start = std::time::Instant::now();
        let o = flexmb()
            .current_dir(root())
            .args(&args)
            .args(if args[0] == "simulate" {
                &["--no-plots", "--quiet"][..]
            } else {
                &["--quiet"][..]
            })
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(
            err.starts_with("error:") && !err.contains("panicked") && err.contains(phrase),
            "{args:?}: wanted {phrase:?} in\n{err}"
        );
        // Refused, not run: well under the seconds that running them took.
        assert!(start.elapsed().as_secs_f64() < 10.0, "{args:?}");
    }
}

/// `check` runs each solution's first right-hand side: a file whose every elastic run stops at
/// t = 0 (an initial deflection larger than its beam) is not called valid; the shipped models
/// are (they all run).
#[test]
fn check_refuses_an_initial_state_no_run_can_start_from() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("deflected.toml");
    let good = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    let text = good.replacen(
        "initial = { theta = [0.0, 0.0, 3.141592653589793] }",
        "initial = { theta = [0.0, 0.0, 3.141592653589793], q = [20.0, 0.0, 0.0] }",
        1,
    );
    assert_ne!(text, good);
    std::fs::write(&bad, text).unwrap();
    let o = flexmb().arg("check").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("deflected.toml: the file parses, but a run of perturbed, nonlinear stops")
            && err.contains(
                "body `beam3`: elastic coordinate q.1 = 2.0000e1 m is larger than the beam"
            )
            && err.contains("fix:")
            && !err.contains("panicked"),
        "{err}"
    );
    let o = flexmb()
        .current_dir(root())
        .args(["check", "models/three_beam.toml"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("initial state: every solution"));
    // An RK4 run that stops at its initial state is not told its step may be too long.
    let o = flexmb()
        .arg("simulate")
        .arg(&bad)
        .args([
            "--solution",
            "nonlinear",
            "--integrator",
            "rk4",
            "--no-plots",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("at t = 0.000000 s") && !err.contains("fixed step"),
        "{err}"
    );
}

/// A run into a directory that holds an earlier run's other files names them (a zero-order run
/// after a nonlinear one left `elastic_*.png` beside its pictures without a word).
#[test]
fn simulate_names_the_files_it_did_not_write() {
    let out = tempfile::tempdir().unwrap();
    let run = |solution: &str| {
        let o = flexmb()
            .current_dir(root())
            .args([
                "simulate",
                "models/three_beam.toml",
                "--t-end",
                "0.1",
                "--solution",
                solution,
            ])
            .args(["--no-compare-control", "--out"])
            .arg(out.path())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let first = run("nonlinear");
    assert!(!first.contains("this run did not write"), "{first}");
    let second = run("zero");
    let note = second
        .lines()
        .find(|l| l.starts_with("note: ") && l.contains("this run did not write"))
        .unwrap_or_else(|| panic!("no note in\n{second}"));
    assert!(note.contains("elastic_beam1.png"), "{note}");
    assert!(
        !note.contains("states.csv,") && !note.contains("configuration.png"),
        "{note}"
    );
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("missing column {name}"))
}

#[test]
fn simulate_three_beam_nonlinear_writes_elastic_columns_comparison_and_figures() {
    let out = tempfile::tempdir().unwrap();
    let stdout = run_ok(
        &[
            "simulate",
            "models/three_beam.toml",
            "--solution",
            "nonlinear",
            "--t-end",
            "2",
        ],
        out.path(),
    );
    for s in [
        "largest |q|",
        "energy at t = 2 s",
        "planar scene: yes",
        "wall time",
    ] {
        assert!(stdout.contains(s), "summary lacks `{s}`:\n{stdout}");
    }
    // The model file has control on: the main file is controlled, the counterpart is off.
    for file in ["states.csv", "states_control_off.csv"] {
        let (header, rows) = read_csv(&out.path().join(file));
        // Per body: R, theta, V, omega (12), q and p (n each), tip (3); beam1 has 4 elastic
        // coordinates, beams 2 and 3 have 3.
        assert_eq!(header.len(), 1 + (12 + 8 + 3) + 2 * (12 + 6 + 3), "{file}");
        let b1 = column(&header, "beam1.omega.z");
        assert_eq!(
            header[b1 + 1..b1 + 12],
            [
                "beam1.q.1",
                "beam1.q.2",
                "beam1.q.3",
                "beam1.q.4",
                "beam1.p.1",
                "beam1.p.2",
                "beam1.p.3",
                "beam1.p.4",
                "beam1.tip.x",
                "beam1.tip.y",
                "beam1.tip.z",
            ]
        );
        for body in ["beam2", "beam3"] {
            for q in ["q.1", "q.2", "q.3", "p.1", "p.2", "p.3"] {
                column(&header, &format!("{body}.{q}"));
            }
            assert!(!header.contains(&format!("{body}.q.4")));
        }
        // One row per output step (0.02 s over 2 s), the last at t_end.
        assert_eq!(rows.len(), 101, "{file}");
        assert!((rows.last().unwrap()[0] - 2.0).abs() < 1e-12);
        // Tips at t = 0: 10 m beams hinged at +-5 m of the centre beam's middle.
        let at = |name: &str| rows[0][column(&header, name)];
        for (name, want) in [
            ("beam2.tip.x", 15.0),
            ("beam2.tip.y", 0.0),
            ("beam2.tip.z", 0.0),
            ("beam3.tip.x", -15.0),
            ("beam3.tip.y", 0.0),
            ("beam3.tip.z", 0.0),
        ] {
            assert!(
                (at(name) - want).abs() < 1e-9,
                "{file}: {name} = {}",
                at(name)
            );
        }
        // The beams vibrate: beam2's first elastic coordinate leaves zero.
        let q = column(&header, "beam2.q.1");
        assert!(rows.iter().any(|r| r[q].abs() > 1e-3), "{file}");
    }
    let mut figures = vec![
        "configuration".to_string(),
        "joint_translations".to_string(),
        "rotations".to_string(),
        "translations_beam2".to_string(),
        "translations_beam3".to_string(),
    ];
    figures.extend(["beam1", "beam2", "beam3"].map(|b| format!("elastic_{b}")));
    for f in figures {
        for ext in ["png", "svg"] {
            let p = out.path().join(format!("{f}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 5000, "{} missing or empty", p.display());
        }
    }
    assert!(!out.path().join("translations_beam1.png").exists());
}

#[test]
fn control_off_writes_the_controlled_counterpart() {
    let out = tempfile::tempdir().unwrap();
    run_ok(
        &[
            "simulate",
            "models/three_beam.toml",
            "--solution",
            "nonlinear",
            "--control",
            "off",
            "--t-end",
            "0.5",
            "--no-plots",
            "--quiet",
        ],
        out.path(),
    );
    assert!(!out.path().join("states_control_off.csv").exists());
    let (h_off, off) = read_csv(&out.path().join("states.csv"));
    let (h_on, on) = read_csv(&out.path().join("states_control_on.csv"));
    assert_eq!(h_off, h_on);
    // Same start, different responses: the feedback acts on the elastic velocities.
    let p = column(&h_on, "beam2.p.1");
    assert_eq!(off[0], on[0]);
    assert!(off.iter().zip(&on).any(|(a, b)| (a[p] - b[p]).abs() > 1e-6));
    // --no-compare-control skips the counterpart.
    let out2 = tempfile::tempdir().unwrap();
    run_ok(
        &[
            "simulate",
            "models/three_beam.toml",
            "--solution",
            "nonlinear",
            "--t-end",
            "0.2",
            "--no-plots",
            "--quiet",
            "--no-compare-control",
        ],
        out2.path(),
    );
    assert!(out2.path().join("states.csv").exists());
    assert!(!out2.path().join("states_control_off.csv").exists());
}

#[test]
fn torque_scale_scales_the_maneuver() {
    // Zero order: at the start, before the velocity-squared terms count, twice the torque turns
    // the centre beam twice as far (later the hinged outer beams make it nonlinear).
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let base = [
        "simulate",
        "models/three_beam.toml",
        "--t-end",
        "1",
        "--no-plots",
        "--quiet",
    ];
    run_ok(&base, a.path());
    let mut scaled = base.to_vec();
    scaled.extend(["--torque-scale", "2"]);
    run_ok(&scaled, b.path());
    let (h, r1) = read_csv(&a.path().join("states.csv"));
    let (_, r2) = read_csv(&b.path().join("states.csv"));
    let i = column(&h, "beam1.theta.3");
    let (t1, t2) = (r1[1][i], r2[1][i]);
    assert!(t1 > 1e-6 && (t2 / t1 - 2.0).abs() < 1e-3, "{t1} {t2}");
    let (t1, t2) = (r1.last().unwrap()[i], r2.last().unwrap()[i]);
    assert!(t2 > 1.5 * t1, "{t1} {t2}");
}

#[test]
fn perturbed_with_compare_nonlinear_reports_the_difference() {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "simulate",
            "models/three_beam.toml",
            "--solution",
            "perturbed",
            "--first-order",
            "free-joint",
        ])
        .args([
            "--compare",
            "nonlinear",
            "--t-end",
            "0.3",
            "--no-compare-control",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("perturbed vs nonlinear"), "{stdout}");
    for b in ["beam1", "beam2", "beam3"] {
        assert!(
            stdout.lines().any(|l| l.trim_start().starts_with(b)
                && l.contains("angles")
                && l.contains("tip")),
            "{stdout}"
        );
    }
    let (header, rows) = read_csv(&out.path().join("states.csv"));
    for c in ["beam1.q.4", "beam2.p.3", "beam3.tip.y"] {
        assert!(header.iter().any(|h| h == c), "missing {c}");
    }
    // At t = 0 the totals are the zero-order initial state: beam2's tip at (15, 0, 0).
    let i = header.iter().position(|h| h == "beam2.tip.x").unwrap();
    assert!((rows[0][i] - 15.0).abs() < 1e-12);
    assert!(out.path().join("perturbed_vs_nonlinear_beam1.png").exists());
}

/// `control` and `design` treat an explicit `--path generated` as `simulate` does: a file without
/// generated code in this build (a shipped model under another name, with another structure) is
/// an error that names the file and says why, before any design or run. (Without `--path` they fall back to the generic
/// path: `design_turns_a_link_on_a_fixed_base_in_the_textbook_time` runs that.)
#[test]
fn control_and_design_with_path_generated_need_the_code() {
    let dir = tempfile::tempdir().unwrap();
    // The generated code serves any file of its structure: a renamed copy designs on the
    // generated path. `control` on a file of another structure needs code this build does not
    // have.
    let text = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    let model = dir.path().join("design.toml");
    std::fs::write(
        &model,
        text.replacen("name = \"three_beam\"", "name = \"elsewhere\"", 1),
    )
    .unwrap();
    let o = flexmb()
        .args([
            "design",
            model.to_str().unwrap(),
            "--path",
            "generated",
            "--out",
        ])
        .arg(dir.path().join("design"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("generated zero-order scene"),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for (cmd, file, name) in [(
        "control",
        "models/control/three_beam_lqr.toml",
        "three_beam_lqr",
    )] {
        let text = std::fs::read_to_string(root().join(file)).unwrap();
        // Renamed, and its beam2 hinged at beam1's origin: no generated code has the structure.
        let renamed = text
            .replacen(&format!("name = \"{name}\""), "name = \"elsewhere\"", 1)
            .replacen("hinge_xi = 0.5", "hinge_xi = 0.0", 1);
        assert!(
            renamed.contains("elsewhere") && !renamed.contains("hinge_xi = 0.5"),
            "{file} names its model `{name}` and hangs beam2 at mid-span"
        );
        let model = dir.path().join(format!("{cmd}.toml"));
        std::fs::write(&model, renamed).unwrap();
        let o = flexmb()
            .args([cmd, model.to_str().unwrap(), "--path", "generated", "--out"])
            .arg(dir.path().join(cmd))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{cmd}: {err}");
        assert!(
            err.contains(&format!("{}: ", model.display()))
                && err.contains("code has the structure of model `elsewhere`")
                && err.contains("use --path generic"),
            "{cmd}: {err}"
        );
    }
}

#[test]
fn path_generated_without_generated_code_names_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("nowhere.toml");
    std::fs::write(
        &model,
        "name = \"nowhere\"\n[simulation]\nt_end = 1.0\noutput_step = 0.1\n\
         [[body]]\nname = \"b\"\nkind = \"rigid\"\nmass = 1.0\n\
         center_of_mass = [0.0, 0.0, 0.0]\ninertia_diag = [1.0, 1.0, 1.0]\n",
    )
    .unwrap();
    let o = flexmb()
        .args([
            "simulate",
            model.to_str().unwrap(),
            "--solution",
            "nonlinear",
        ])
        .args(["--path", "generated", "--no-plots", "--quiet", "--out"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no generated nonlinear code has the structure of model `nowhere`")
            && err.contains("models/")
            && err.contains("or use --path generic"),
        "{err}"
    );
    // Without --path the same file runs on the generic path, and the summary says why (without
    // the advice to pass --path generic, which is what ran).
    let summary = run_ok(
        &[
            "simulate",
            model.to_str().unwrap(),
            "--solution",
            "nonlinear",
            "--no-plots",
        ],
        &dir.path().join("out"),
    );
    assert!(
        summary.contains(
            "path: generic (no generated nonlinear code has the structure of model `nowhere`"
        ) && !summary.contains("use --path generic"),
        "{summary}"
    );
}

#[test]
fn check_says_which_solutions_have_generated_code_for_the_file() {
    let check = |path: &std::path::Path| {
        let o = flexmb().arg("check").arg(path).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(o.status.success(), "{text}");
        text
    };
    let shipped = check(&root().join("models/three_beam.toml"));
    assert!(
        shipped.contains(
            "generated code (what `simulate` steps without --path): zero, perturbed (paper's \
             form), nonlinear"
        ) && !shipped.contains("generic path only"),
        "{shipped}"
    );
    // A copy with a comment added is served by the shipped code (it differs only in what runs
    // take from the file); one with another density has no code of its own: one line, with the
    // reason.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("three_beam.toml");
    let text = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    std::fs::write(&copy, text.clone() + "# edited\n").unwrap();
    let commented = check(&copy);
    assert!(
        commented.contains("generated code (what `simulate` steps without --path): zero"),
        "{commented}"
    );
    std::fs::write(
        &copy,
        text.replacen("density = 2700.0", "density = 2701.0", 1),
    )
    .unwrap();
    // The generated code takes the numbers as inputs: the shipped code serves every solution,
    // and check says whose code it is.
    let edited = check(&copy);
    assert!(
        edited.contains(
            "generated code (what `simulate` steps without --path): zero (the code built from \
             models/three_beam.toml), perturbed (paper's form) (the code built from \
             models/three_beam.toml), nonlinear (the code built from models/three_beam.toml)"
        ) && !edited.contains("generic path only"),
        "{edited}"
    );
    // A hinge moved to the beam's origin makes numbers zero and others nonzero: another
    // structure for every solution, named.
    std::fs::write(&copy, text.replacen("hinge_xi = 0.5", "hinge_xi = 0.0", 1)).unwrap();
    let moved = check(&copy);
    assert!(
        moved.contains("generic path only for zero")
            && moved.contains("generic path only for nonlinear")
            && moved.contains("`beam2.hinge.x` is zero here and nonzero in the code's model"),
        "{moved}"
    );
}

/// A copy of the three-beam model with other sections, materials and masses and another name,
/// in a folder of its own: `simulate --path generated` runs it on the shipped code in every
/// solution (no rebuild: the binary was built before the copy existed), says so, and writes the
/// states the generic path writes for the same copy, at the same fixed steps.
#[test]
fn a_numbers_only_copy_runs_on_the_generated_path() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    let copy = dir.path().join("my_beams.toml");
    std::fs::write(&copy, common::with_other_sections(&text, 4242)).unwrap();
    for solution in ["zero", "perturbed", "nonlinear"] {
        let run = |path: &str| {
            let out = dir.path().join(format!("{solution}_{path}"));
            let o = flexmb()
                .arg("simulate")
                .arg(&copy)
                .args([
                    "--solution",
                    solution,
                    "--path",
                    path,
                    "--integrator",
                    "rk4",
                ])
                .args(["--dt", "1e-3", "--t-end", "1", "--no-plots", "--out"])
                .arg(&out)
                .output()
                .unwrap();
            let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
            assert!(
                o.status.success(),
                "{solution}: {stdout}\n{}",
                String::from_utf8_lossy(&o.stderr)
            );
            (stdout, read_csv(&out.join("states.csv")))
        };
        let (said, (names, generated)) = run("generated");
        assert!(
            said.contains(
                "path: generated (the code built from models/three_beam.toml, a model of the \
                 same structure: the code takes this file's numbers as inputs"
            ),
            "{solution}: {said}"
        );
        let (_, (names_generic, generic)) = run("generic");
        assert_eq!(names, names_generic);
        assert_eq!(generated.len(), generic.len());
        let mut worst = 0.0f64;
        for (a, b) in generated.iter().zip(&generic) {
            for (x, y) in a.iter().zip(b) {
                worst = worst.max((x - y).abs() / y.abs().max(1.0));
            }
        }
        println!("{solution}: generated vs generic states of the copy: {worst:.2e}");
        // The same runs of the shipped file differ by 1e-15 (zero), 6e-9 (nonlinear) and 7e-8
        // (perturbed): the projected systems agree to 1e-12 of the right-hand side's scale, and
        // the elastic rates are small against it; the copy must not do worse.
        let bound = match solution {
            "zero" => 1e-12,
            "nonlinear" => 1e-7,
            _ => 1e-6,
        };
        assert!(
            worst < bound,
            "{solution}: generated vs generic states: {worst:.2e}"
        );
    }
}

/// Runs the three-beam model on the generated path and checks that it wrote its states; its
/// summary.
fn run_generated(solution: &str, t_end: &str) -> String {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args(["simulate", "models/three_beam.toml", "--solution", solution])
        .args([
            "--path",
            "generated",
            "--t-end",
            t_end,
            "--no-plots",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_csv(&out.path().join("states.csv"));
    assert!(header.len() > 10 && rows.len() > 10);
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn path_generated_runs_the_three_beam_model() {
    run_generated("nonlinear", "0.5");
}

#[test]
fn path_generated_runs_the_zero_order_solution() {
    // Its projected system has no out-of-plane velocities (`FREE_ZERO`).
    let stdout = run_generated("zero", "1");
    assert!(
        stdout.contains("planar scene: yes (out-of-plane coordinates held at zero)"),
        "{stdout}"
    );
}

#[test]
fn report_writes_the_work_precision_csv_and_diagram() {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "report",
            "models/three_beam.toml",
            "--t-end",
            "0.2",
            "--quiet",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("reference: dop853"), "{stdout}");
    // Without --path: the code the build generated for the file (every row says so).
    assert!(
        stdout.starts_with("path: generated (the code built from the model file"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(out.path().join("work_precision.csv")).unwrap();
    assert!(
        text.lines()
            .skip(1)
            .all(|l| l.split(',').nth(1) == Some("generated")),
        "{text}"
    );
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "integrator,path,tolerance_or_step,steps,rejected,rhs_evals,jacobian_evals,wall_s,\
         wall_s_per_sim_s,err_end,err_max,lu_factorizations,err_end_rel,err_max_rel,jacobian,note"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.splitn(16, ',').collect()).collect();
    // 4 adaptive methods x 7 tolerances + 5 RK4 steps + 5 ETDRK4 steps.
    assert_eq!(rows.len(), 38);
    let err_max = |m: &str, tol: f64| -> f64 {
        let r = rows
            .iter()
            .find(|r| r[0] == m && (r[2].parse::<f64>().unwrap() / tol - 1.0).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no row {m} {tol}"));
        r[10].parse().unwrap()
    };
    let (loose, tight) = (err_max("dop853", 1e-6), err_max("dop853", 1e-10));
    assert!(
        tight < loose,
        "dop853 err_max: 1e-10 {tight} vs 1e-6 {loose}"
    );
    assert!(
        tight < 1e-2 * loose,
        "dop853 err_max: 1e-10 {tight} vs 1e-6 {loose}"
    );
    // The relative measure falls with the tolerance too, and ESDIRK4 has its rows with LU counts.
    let col = |m: &str, tol: f64, c: usize| -> String {
        rows.iter()
            .find(|r| r[0] == m && (r[2].parse::<f64>().unwrap() / tol - 1.0).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no row {m} {tol}"))[c]
            .to_string()
    };
    let rel = |m: &str, tol: f64| -> f64 { col(m, tol, 13).parse().unwrap() };
    assert!(rel("dop853", 1e-10) < 1e-2 * rel("dop853", 1e-6));
    assert!(col("esdirk4", 1e-6, 11).parse::<usize>().unwrap() > 0);
    // A run whose err_max is within 10x of the reference's own uncertainty (the printed
    // difference from its rtol 1e-11 check) is marked as not resolved, and no other run is.
    let conv: f64 = stdout
        .split("largest difference ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no difference printed: {stdout}"));
    let mut marked = 0;
    for r in &rows {
        let e: f64 = r[10].parse().unwrap();
        let flagged = r[15].contains("not resolved");
        marked += usize::from(flagged);
        if (e / (10.0 * conv) - 1.0).abs() < 1e-3 {
            continue; // at the printed difference's rounding
        }
        assert_eq!(
            flagged,
            e < 10.0 * conv,
            "{} {}: err_max {e}, reference {conv}",
            r[0],
            r[2]
        );
    }
    assert_eq!(
        stdout.contains(&format!(
            "warning: {marked} run{} err_max within 10x",
            if marked == 1 { " has" } else { "s have" }
        )),
        marked > 0,
        "{stdout}"
    );
    // Which Jacobian the implicit runs used (exact on either path), none for explicit ones.
    assert!(col("esdirk4", 1e-6, 14).starts_with("exact ("), "{text}");
    assert_eq!(col("dop853", 1e-6, 14), "");
    for ext in ["png", "svg"] {
        let p = out.path().join(format!("work_precision.{ext}"));
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 5000, "{} missing or empty", p.display());
    }
}

#[test]
fn report_sweeps_the_perturbed_solution_on_both_paths() {
    // The perturbed solution's integrated state [x0; x1] on both paths, 0.2 s: the reference
    // is the generic path's; the generated rows converge on it (an independent path), and the
    // implicit rows use the exact Jacobian of each path.
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "report",
            "models/three_beam.toml",
            "--solution",
            "perturbed",
            "--path",
            "both",
            "--t-end",
            "0.2",
            "--quiet",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.path().join("work_precision.csv")).unwrap();
    let rows: Vec<Vec<&str>> = (text.lines().skip(1))
        .map(|l| l.splitn(16, ',').collect())
        .collect();
    assert_eq!(rows.len(), 2 * 38);
    let col = |m: &str, path: &str, tol: f64, c: usize| -> String {
        (rows.iter())
            .find(|r| {
                r[0] == m && r[1] == path && (r[2].parse::<f64>().unwrap() / tol - 1.0).abs() < 1e-9
            })
            .unwrap_or_else(|| panic!("no row {m} {path} {tol}"))[c]
            .to_string()
    };
    let rel = |m: &str, path: &str, tol: f64| -> f64 { col(m, path, tol, 13).parse().unwrap() };
    for path in ["generic", "generated"] {
        assert!(
            rel("dop853", path, 1e-10) < 1e-2 * rel("dop853", path, 1e-6),
            "{path}: {text}"
        );
        assert!(rel("dop853", path, 1e-10) < 1e-7, "{path}: {text}");
        assert!(
            col("esdirk4", path, 1e-6, 14).starts_with("exact ("),
            "{text}"
        );
    }
}

/// The largest difference `|a - b| / (1 + |a|)` of two `states.csv` tables, which must have the
/// same columns and rows.
fn largest_difference(a: &(Vec<String>, Vec<Vec<f64>>), b: &(Vec<String>, Vec<Vec<f64>>)) -> f64 {
    assert_eq!(a.0, b.0, "the two runs write other columns");
    assert_eq!(a.1.len(), b.1.len());
    let mut worst = 0.0f64;
    for (ra, rb) in a.1.iter().zip(&b.1) {
        for (u, v) in ra.iter().zip(rb) {
            worst = worst.max((u - v).abs() / (1.0 + u.abs()));
        }
    }
    worst
}

#[test]
fn the_lqr_model_runs_alike_on_both_paths() {
    // models/control/three_beam_lqr.toml (time-varying LQR with feedforward, force limit 1 N):
    // `--path generated` against `--path generic`, perturbed (the model's form, the paper's) and
    // nonlinear, 0.2 s, DOP853 at rtol 1e-9. The law's saturation and its gain table (linear in
    // time) make the right-hand side only continuous, so the yardstick is the generic path
    // against itself at rtol 1e-10 (see tests/generated_law.rs).
    for solution in ["perturbed", "nonlinear"] {
        let run = |path: &str, rtol: &str| {
            let out = tempfile::tempdir().unwrap();
            let o = flexmb()
                .current_dir(root())
                .args(["simulate", "models/control/three_beam_lqr.toml"])
                .args(["--solution", solution, "--path", path])
                .args(["--integrator", "dop853", "--rtol", rtol, "--atol", "1e-11"])
                .args([
                    "--t-end",
                    "0.2",
                    "--no-compare-control",
                    "--no-plots",
                    "--quiet",
                ])
                .arg("--out")
                .arg(out.path())
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            read_csv(&out.path().join("states.csv"))
        };
        let generic = run("generic", "1e-9");
        let worst = largest_difference(&generic, &run("generated", "1e-9"));
        let own = largest_difference(&generic, &run("generic", "1e-10"));
        println!(
            "three_beam_lqr {solution}: generated vs generic states {worst:.2e}; generic rtol \
             1e-9 vs 1e-10 {own:.2e}"
        );
        assert!(generic.1.len() == 11, "0.2 s at the output step 0.02 s");
        assert!(
            worst < (10.0 * own).max(1e-7),
            "{solution}: {worst:.2e} (own {own:.2e})"
        );
    }
}

#[test]
fn perturbed_on_the_generated_path_writes_the_generic_columns_and_values() {
    // Both first-order forms, with the nonlinear comparison and the uncontrolled run beside the
    // controlled one, on both paths: the same files, the same columns, the same numbers to the
    // integrator's tolerance.
    for form in ["paper", "free-joint"] {
        let run = |path: &str| {
            let out = tempfile::tempdir().unwrap();
            let o = flexmb()
                .current_dir(root())
                .args([
                    "simulate",
                    "models/three_beam.toml",
                    "--solution",
                    "perturbed",
                ])
                .args([
                    "--first-order",
                    form,
                    "--compare",
                    "nonlinear",
                    "--path",
                    path,
                ])
                .args(["--t-end", "0.3", "--no-plots", "--quiet", "--out"])
                .arg(out.path())
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            ["states.csv", "states_control_off.csv"].map(|f| read_csv(&out.path().join(f)))
        };
        let (generic, generated) = (run("generic"), run("generated"));
        for (g, d) in generic.iter().zip(&generated) {
            let worst = largest_difference(g, d);
            println!("{form}: generated vs generic states, largest difference {worst:.2e}");
            assert!(worst < 1e-6, "{form}: {worst:.2e}");
        }
    }
}

#[test]
fn control_compares_the_laws_on_a_clamped_beam() {
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "control",
            "runtime/tests/models/cantilever_lqr.toml",
            "-q",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    println!("{stdout}");
    let (header, rows) = read_csv(&out.path().join("control_energy.csv"));
    assert_eq!(
        header,
        [
            "t",
            "off",
            "dvf",
            "lqr",
            "lqr_ff",
            "dvf_best",
            "lqr_ff_output"
        ]
    );
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    // Without control the clamped beam conserves its energy; both laws remove some at the same
    // force limit; without a maneuver there is no disturbance, so the feedforward is zero.
    assert!(
        (last[1] - first[1]).abs() < 1e-6 * first[1],
        "{} {}",
        last[1],
        first[1]
    );
    assert!(
        last[2] < 0.9 * first[1] && last[3] < 0.9 * first[1],
        "{last:?}"
    );
    assert_eq!(last[3], last[4]);
    // The strain energy is the potential part of the clamped beam's elastic energy: never more,
    // and, without control, it swings between zero and nearly all of it (a standing vibration).
    let (sh, srows) = read_csv(&out.path().join("control_strain_energy.csv"));
    assert_eq!(sh, header);
    assert_eq!(srows.len(), rows.len());
    for (e, u) in rows.iter().zip(&srows) {
        for c in 1..e.len() {
            assert!(
                u[c] >= 0.0 && u[c] <= e[c] * (1.0 + 1e-9) + 1e-12,
                "{u:?} {e:?}"
            );
        }
    }
    let off_max = srows.iter().fold(0.0f64, |m, r| m.max(r[1]));
    assert!(off_max > 0.9 * first[1], "{off_max} of {}", first[1]);
    assert!(stdout.contains("mean U_strain"), "{stdout}");
    for f in ["elastic_energy.png", "elastic_energy.svg"] {
        assert!(out.path().join(f).exists(), "{f}");
    }
    assert!(stdout.contains("closed-loop eigenvalues"), "{stdout}");
    // The runs on the design's table agree with the perturbed solution (the same law, A, B, d
    // interpolated in time instead of evaluated), and the observer report is printed.
    let (th, trows) = read_csv(&out.path().join("control_table_strain_energy.csv"));
    assert_eq!(
        th,
        [
            "t",
            "off",
            "dvf",
            "dvf_best",
            "lqr",
            "lqr_ff",
            "lqr_ff_output",
            "lqr_ff_output_perturbed"
        ]
    );
    // The output feedback with the observer in the perturbed solution against the table's.
    for (c, tc) in [(1, 1), (2, 2), (3, 4), (4, 5), (5, 3), (6, 6)] {
        let worst = srows
            .iter()
            .zip(&trows)
            .map(|(u, v)| (u[c] - v[tc]).abs())
            .fold(0.0f64, f64::max);
        println!(
            "strain energy, table vs perturbed solution, {}: {worst:.2e} J",
            sh[c]
        );
        assert!(worst < 1e-5 * off_max, "column {c}: {worst} of {off_max}");
    }
    // Collocated velocity feedback on the clamped beam is stable at every gain of the sweep.
    assert!(
        stdout.contains("dvf gain")
            && stdout.contains("stable (free-joint linearization)")
            && !stdout.contains("UNSTABLE")
            && stdout.contains("best: gain"),
        "{stdout}"
    );
    assert!(
        stdout.contains("estimation error strain energy"),
        "{stdout}"
    );
    assert!(stdout.contains("output-feedback loop"), "{stdout}");
    // The file is not one of models/: no generated code, so the generic path, and it says why.
    assert!(
        stdout.contains(
            "cases run on the generic path (no generated perturbed code has the structure of \
             model `cantilever_lqr`"
        ),
        "{stdout}"
    );
    for f in ["strain_energy.png", "strain_energy.svg"] {
        assert!(out.path().join(f).exists(), "{f}");
    }
    // The LQR model runs through `simulate` like any other law.
    let o = flexmb()
        .current_dir(root())
        .args([
            "simulate",
            "runtime/tests/models/cantilever_lqr.toml",
            "--solution",
            "perturbed",
            "--t-end",
            "0.2",
            "--no-plots",
            "-q",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.path().join("states.csv").exists());
}

// ---------------------------------------------------------------------------------------------
// Prescribed motion

#[test]
fn spin_up_checks_and_runs_on_both_paths_and_both_stop_without_stiffening() {
    let model = root().join("models/spin_up.toml");
    let out = flexmb().arg("check").arg(&model).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("prescribed: `beam`") && text.contains("stiffening of the beams: on"),
        "{text}"
    );
    let dir = std::env::temp_dir().join(format!("flexmb_spin_up_{}", std::process::id()));
    let out = flexmb()
        .args(["simulate"])
        .arg(&model)
        .args([
            "--solution",
            "nonlinear",
            "--path",
            "generic",
            "--no-plots",
            "--quiet",
            "--t-end",
            "2",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The angle column follows the spin-up profile: theta(2) = (6/15)(2 + (15/2pi)^2 (cos(2pi 2/15) - 1)).
    let (head, rows) = read_csv(&dir.join("states.csv"));
    let col = head.iter().position(|h| h == "beam.theta.3").unwrap();
    let last = rows.last().unwrap();
    let ts = 15.0_f64;
    let a = 2.0 * std::f64::consts::PI / ts;
    let th = 6.0 / ts * (2.0 + ((a * 2.0).cos() - 1.0) / (a * a));
    assert!(
        (last[0] - 2.0).abs() < 1e-12 && (last[col] - th).abs() < 1e-8,
        "{} vs {th}",
        last[col]
    );
    // The generated path (prescribed rotation and stiffening expanded by the generator) follows
    // the same closed form and the generic trajectory.
    let gdir = dir.with_extension("generated");
    let out = flexmb()
        .args(["simulate"])
        .arg(&model)
        .args([
            "--solution",
            "nonlinear",
            "--path",
            "generated",
            "--no-plots",
            "--quiet",
            "--t-end",
            "2",
            "--out",
        ])
        .arg(&gdir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (ghead, grows) = read_csv(&gdir.join("states.csv"));
    assert_eq!(ghead, head);
    let glast = grows.last().unwrap();
    assert!((glast[col] - th).abs() < 1e-8, "{} vs {th}", glast[col]);
    let q1 = head.iter().position(|h| h == "beam.q.1").unwrap();
    let range = rows.iter().map(|r| r[q1].abs()).fold(0.0, f64::max);
    let dq = (rows.iter().zip(&grows))
        .map(|(a, b)| (a[q1] - b[q1]).abs())
        .fold(0.0, f64::max);
    assert!(
        range > 0.0 && dq < 1e-6 * range,
        "q.1 differs by {dq:e} of {range:e}"
    );
    // Without the stiffening (models/spin_up_linear.toml) every solution on both paths stops at
    // the same time, when the closed-form rate passes the first clamped bending frequency
    // 3.7977 rad/s (t = 8.512 s), and names the fix.
    let linear = root().join("models/spin_up_linear.toml");
    let mut stops = Vec::new();
    for path in ["generic", "generated"] {
        for solution in ["nonlinear", "perturbed"] {
            let out = flexmb()
                .args(["simulate"])
                .arg(&linear)
                .args([
                    "--solution",
                    solution,
                    "--path",
                    path,
                    "--no-plots",
                    "--quiet",
                ])
                .arg("--out")
                .arg(dir.with_extension("linear"))
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr).to_string();
            assert!(!out.status.success(), "{path} {solution} did not stop");
            assert!(
                err.contains("geometric_stiffening = true") && err.contains("3.7977 rad/s"),
                "{path} {solution}: {err}"
            );
            let at = err
                .split("at t = ")
                .nth(1)
                .and_then(|r| r.split(' ').next());
            let t: f64 = at
                .and_then(|v| v.parse().ok())
                .expect("the time of the stop");
            stops.push(t);
        }
    }
    // The closed-form rate (W/T)(t - T/(2 pi) sin(2 pi t/T)) reaches 3.7977 rad/s at 8.512 s.
    let (w, ts) = (6.0_f64, 15.0_f64);
    let rate = |t: f64| w / ts * (t - ts / (2.0 * std::f64::consts::PI) * (a * t).sin());
    for &t in &stops {
        assert!((t - stops[0]).abs() < 1e-9, "stops at {stops:?}");
        assert!(
            rate(t) >= 3.7977 - 1e-3 && rate(t - 0.05) < 3.7977,
            "stop at {t}: rate {}",
            rate(t)
        );
    }
    for d in [dir.clone(), gdir, dir.with_extension("linear")] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn report_perturbation_errs_at_second_order_free_joint_and_first_order_paper() {
    // The sweep's own measures at torque x0.01 and x0.1 over 1 s: the free-joint first order is
    // the linearization of the nonlinear model (its error ~ torque^2, a factor ~100 here), the
    // paper's form holds the joint angles (~ torque, a factor ~10). Relative to the nonlinear
    // run's range (~ torque) that is ~ torque and ~ constant. The same law as
    // runtime/tests/first_order.rs `the_perturbation_error_is_second_order_in_the_torque`, here
    // read from the CSV that the diagram draws.
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "report",
            "models/three_beam.toml",
            "--perturbation",
            "--torque-scales",
            "0.01,0.1",
            "--t-end",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.path().join("perturbation_vs_torque.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "torque_scale,first_order,path_perturbed,path_nonlinear,t_end,angle_err_deg,tip_err_m,\
         q_err_m,angle_err_rel,tip_err_rel,q_err_rel,wall_perturbed_s,wall_nonlinear_s,\
         steps_perturbed,steps_nonlinear,note"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.splitn(16, ',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 4);
    let get = |scale: f64, form: &str, col: usize| -> f64 {
        rows.iter()
            .find(|r| r[1] == form && (r[0].parse::<f64>().unwrap() / scale - 1.0).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no row {scale} {form}"))[col]
            .parse()
            .unwrap()
    };
    for (col, name) in [(5, "angle"), (6, "tip")] {
        let free = get(0.1, "free-joint", col) / get(0.01, "free-joint", col);
        let paper = get(0.1, "paper", col) / get(0.01, "paper", col);
        let free_rel = get(0.1, "free-joint", col + 3) / get(0.01, "free-joint", col + 3);
        let paper_rel = get(0.1, "paper", col + 3) / get(0.01, "paper", col + 3);
        println!(
            "{name} error, torque x0.1 / x0.01: free joint {free:.1} (relative {free_rel:.1}), \
             paper {paper:.1} (relative {paper_rel:.2})"
        );
        // (~100 for torque^2; the next-order terms show on top: 200-450 over 1-2.5 s.)
        assert!(free > 50.0 && free < 1000.0, "{name}: free joint {free}");
        assert!(free > 5.0 * paper, "{name}: {free} vs {paper}");
        assert!(paper > 5.0 && paper < 20.0, "{name}: paper {paper}");
        assert!(
            free_rel > 5.0 && paper_rel < 2.0,
            "{name}: {free_rel} {paper_rel}"
        );
    }
    for ext in ["png", "svg"] {
        for stem in ["perturbation_vs_torque", "perturbation_vs_torque_time"] {
            let p = out.path().join(format!("{stem}.{ext}"));
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(len > 5000, "{} missing or empty", p.display());
        }
    }
}

#[test]
fn report_perturbation_says_why_a_run_stopped_instead_of_printing_nan() {
    // At torque x20 beam 1 of the first-order solution deflects past its own length within 1.5 s
    // (the small-deflection limit of eq. 12): the summary must give that reason, not NaN errors.
    let out = tempfile::tempdir().unwrap();
    let o = flexmb()
        .current_dir(root())
        .args([
            "report",
            "models/three_beam.toml",
            "--perturbation",
            "--torque-scales",
            "20",
            "--t-end",
            "4",
            "--path",
            "generated",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    for form in ["paper", "free-joint"] {
        assert!(
            err.contains(&format!(
                "torque x20 {form}: no comparison: perturbed run stopped: at t ="
            )),
            "{err}"
        );
    }
    assert!(!err.contains("NaN"), "{err}");
    let csv = std::fs::read_to_string(out.path().join("perturbation_vs_torque.csv")).unwrap();
    assert_eq!(csv.matches("perturbed run stopped").count(), 2, "{csv}");
}

/// A link on a fixed base (a robot arm's joint): the zero order holds the base at rest, so the
/// link turns about its hinge with `J = I_zz + m d^2` and the minimum-time rest-to-rest turn is
/// the textbook one, `T = 2 sqrt(theta J / M)`; a target on the fixed base itself is refused up
/// front, with the file named.
#[test]
fn design_turns_a_link_on_a_fixed_base_in_the_textbook_time() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("arm.toml");
    let text = r#"
[simulation]
t_end = 2.0
output_step = 0.05
[[body]]
name = "base"
kind = "rigid"
fixed = true
mass = 100.0
inertia_diag = [10.0, 10.0, 10.0]
[[body]]
name = "link"
kind = "rigid"
parent = "base"
hinge = [0.5, 0.0, 0.0]
mass = 2.0
center_of_mass = [0.5, 0.0, 0.0]
inertia_diag = [0.1, 0.1, 0.1]
[[torquer]]
name = "joint"
body = "link"
axis = [0.0, 0.0, 1.0]
max_torque = 1.5
profile = { kind = "bang_bang", amplitude = 1.0, switch = 0.5, end = 1.0 }
[maneuver]
[[maneuver.target]]
body = "link"
theta_deg = [0.0, 0.0, 30.0]
"#;
    std::fs::write(&model, text).unwrap();
    let out = dir.path().join("out");
    // With the residual vibration (the default path, generated, has no code for this file: the
    // shooting and the vibration fall back to the generic path and say so).
    run_ok(&["design", model.to_str().unwrap()], &out);
    let summary = std::fs::read_to_string(out.join("summary.txt")).unwrap();
    assert!(
        summary.contains(
            "residual vibration, nonlinear model (generic path (there is no generated code for \
             model `arm`)"
        ),
        "{summary}"
    );
    let written = flexmb_runtime::model::Model::from_file(out.join("maneuver.toml")).unwrap();
    let j = 0.1 + 2.0 * 0.5f64.powi(2);
    let t = 2.0 * (30f64.to_radians() * j / 1.5).sqrt();
    match &written.torquers[0].profile {
        flexmb_runtime::model::Profile::Switched { switches, end, .. } => {
            println!(
                "link on a fixed base: designed T = {end:.15} s, closed form {t:.15} s, switch at \
                 {:.15} s",
                switches[0]
            );
            assert!((end - t).abs() < 1e-8, "T = {end}, closed form {t}");
            assert_eq!(switches.len(), 1);
            assert!((switches[0] - t / 2.0).abs() < 1e-8, "{switches:?}");
        }
        p => panic!("not a switched profile: {p:?}"),
    }
    std::fs::write(
        &model,
        text.replace(
            "[[maneuver.target]]\nbody = \"link\"",
            "[[maneuver.target]]\nbody = \"base\"",
        ),
    )
    .unwrap();
    let o = flexmb()
        .args(["design", model.to_str().unwrap(), "--no-vibration", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("arm.toml") && err.contains("body `base`: the root is `fixed`"),
        "{err}"
    );
}

#[test]
fn design_writes_a_model_with_the_textbook_profile_of_a_rigid_body() {
    // One rigid body, J = 4 kg m^2 about z, limit 2.5 N m, turn 30 deg rest to rest:
    // T = 2 sqrt(theta J / M), one switch at T / 2.
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("block.toml");
    std::fs::write(
        &model,
        r#"
[simulation]
t_end = 3.0
output_step = 0.1
[[body]]
name = "block"
kind = "rigid"
mass = 3.0
inertia_diag = [2.0, 3.0, 4.0]
[[torquer]]
name = "wheel"
body = "block"
axis = [0.0, 0.0, 1.0]
max_torque = 2.5
profile = { kind = "bang_bang", amplitude = 1.0, switch = 1.0, end = 2.0 }
[maneuver]
[[maneuver.target]]
body = "block"
theta_deg = [0.0, 0.0, 30.0]
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = flexmb()
        .args(["design", model.to_str().unwrap(), "--no-vibration", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written = flexmb_runtime::model::Model::from_file(out.join("maneuver.toml")).unwrap();
    let t = 2.0 * (30f64.to_radians() * 4.0 / 2.5).sqrt();
    match &written.torquers[0].profile {
        flexmb_runtime::model::Profile::Switched {
            amplitude,
            switches,
            end,
        } => {
            assert_eq!(*amplitude, 2.5);
            assert!((end - t).abs() < 1e-8, "T = {end}, closed form {t}");
            assert_eq!(switches.len(), 1);
            assert!((switches[0] - t / 2.0).abs() < 1e-8);
        }
        p => panic!("not a switched profile: {p:?}"),
    }
    let summary = std::fs::read_to_string(out.join("summary.txt")).unwrap();
    assert!(summary.contains("target missed by"), "{summary}");
    // The textbook profile is a Pontryagin extremal, and the summary says so.
    assert!(summary.contains("Pontryagin check: PASSED"), "{summary}");
    assert!(out.join("switching_function.csv").exists());
    assert!(out.join("maneuver_smooth.toml").exists());
    // The smoothed profile of a one-switch slew at ramp fraction 0.5 keeps T by a peak of
    // 1 / (1 - 0.5) = 2 times the limit: said, not left for the file to show.
    assert!(
        summary.contains("smoothed profile peaks at 2.0000 x the torquer's max_torque"),
        "{summary}"
    );
    assert!(!summary.contains("warning: t_end"), "{summary}");
    // A t_end (1 s) shorter than the maneuver (T = 1.83 s): design warns, and simulate of the
    // written file notes that the torque runs past the run's end.
    let short = dir.path().join("short.toml");
    std::fs::write(
        &short,
        std::fs::read_to_string(&model)
            .unwrap()
            .replace("t_end = 3.0", "t_end = 1.0"),
    )
    .unwrap();
    let out_short = dir.path().join("out_short");
    let o = flexmb()
        .args(["design", short.to_str().unwrap(), "--no-vibration", "--out"])
        .arg(&out_short)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = std::fs::read_to_string(out_short.join("summary.txt")).unwrap();
    assert!(
        summary.contains("warning: t_end = 1 s of") && summary.contains("ends before the maneuver"),
        "{summary}"
    );
    let o = flexmb()
        .args([
            "simulate",
            out_short.join("maneuver.toml").to_str().unwrap(),
            "--no-plots",
            "--out",
        ])
        .arg(dir.path().join("sim_short"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    assert!(
        stdout.contains("note: torquer `wheel`'s profile runs until")
            && stdout.contains("the run stops before the maneuver ends"),
        "{stdout}"
    );
    // A model without [maneuver] is refused with the file named.
    let o = flexmb()
        .args([
            "design",
            root().join("models/stiff_beam.toml").to_str().unwrap(),
            "--out",
        ])
        .arg(dir.path().join("none"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("stiff_beam.toml") && err.contains("[maneuver]"),
        "{err}"
    );
}

/// `flexmb control` without actuators has no law to compare (it ran all six cases to the same
/// energies, "best gain 0.1", a NaN decay rate), and a bad `--r-sweep` weight was refused only
/// after the whole DVF sweep: both are refused before any run, the first with the file named.
#[test]
fn control_refuses_a_model_without_actuators_and_a_bad_weight_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("models/control/three_beam_lqr.toml")).unwrap();
    // Everything from the first `[[actuator]]` table to the next table that is not one.
    let mut kept = Vec::new();
    let mut in_actuator = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            in_actuator = t.starts_with("[[actuator]]");
        }
        if !in_actuator {
            kept.push(line);
        }
    }
    let model = dir.path().join("no_actuators.toml");
    std::fs::write(&model, kept.join("\n")).unwrap();
    assert!(flexmb_runtime::model::Model::from_file(&model)
        .unwrap_or_else(|e| panic!("{e}"))
        .actuators
        .is_empty());
    let o = flexmb()
        .args(["control", model.to_str().unwrap(), "--out"])
        .arg(dir.path().join("a"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("no_actuators.toml") && err.contains("[[actuator]]"),
        "{err}"
    );
    let o = flexmb()
        .current_dir(root())
        .args([
            "control",
            "models/control/three_beam_lqr.toml",
            "--r-sweep=-1",
            "--out",
        ])
        .arg(dir.path().join("b"))
        .output()
        .unwrap();
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(!o.status.success());
    assert!(err.contains("--r-sweep") && err.contains("-1"), "{err}");
    assert!(!out.contains("dvf gain"), "ran the sweep first:\n{out}");
}

/// `flexmb control` runs its cases on the model's generated scenes by default: the same cases,
/// columns and energies as `--path generic`, every law of the comparison (off, DVF, LQR with and
/// without feedforward, the observer's output feedback), to within ten times what the generic
/// path itself moves between rtol 1e-9 and 1e-10 (the saturated DVF switches inside steps).
#[test]
fn control_runs_the_same_cases_on_both_paths() {
    let run = |path: &str, rtol: &str| {
        let out = tempfile::tempdir().unwrap();
        let o = flexmb()
            .current_dir(root())
            .args([
                "control",
                "models/control/three_beam_lqr.toml",
                "--t-end",
                "0.1",
                "--rtol",
                rtol,
                "--path",
                path,
                "-q",
                "--out",
            ])
            .arg(out.path())
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let csv = ["control_energy.csv", "control_strain_energy.csv"]
            .map(|f| read_csv(&out.path().join(f)));
        (stdout, csv)
    };
    let (gen_out, gen) = run("generated", "1e-9");
    let (ref_out, reference) = run("generic", "1e-9");
    let (_, tighter) = run("generic", "1e-10");
    assert!(
        gen_out.contains("cases run on the generated path"),
        "{gen_out}"
    );
    // Velocity feedback on the three-beam example's free hinges makes a mode grow at every gain
    // of the sweep (the free-joint linearization, which the nonlinear run follows:
    // runtime/tests/stability.rs): none is called best.
    assert!(
        gen_out.contains("UNSTABLE in the free-joint linearization")
            && gen_out.contains("best: none: every gain of the sweep makes a mode grow")
            && !gen_out.contains("best: gain"),
        "{gen_out}"
    );
    assert!(
        ref_out.contains("cases run on the generic path (--path generic)"),
        "{ref_out}"
    );
    let worst = |a: &[(Vec<String>, Vec<Vec<f64>>); 2], b: &[(Vec<String>, Vec<Vec<f64>>); 2]| {
        let mut w: Vec<(String, f64)> = Vec::new();
        for ((ah, ar), (bh, br)) in a.iter().zip(b) {
            assert_eq!(ah, bh);
            assert_eq!(ar.len(), br.len());
            for c in 1..ah.len() {
                let d = ar
                    .iter()
                    .zip(br)
                    .map(|(x, y)| (x[c] - y[c]).abs())
                    .fold(0.0f64, f64::max);
                w.push((ah[c].clone(), d));
            }
        }
        w
    };
    let (paths, own) = (worst(&gen, &reference), worst(&reference, &tighter));
    for ((case, d), (_, o)) in paths.iter().zip(&own) {
        println!("{case}: generated vs generic {d:.2e} J, generic rtol 1e-9 vs 1e-10 {o:.2e} J");
        assert!(*d <= 10.0 * o + 1e-9, "{case}: {d:e} (own {o:e})");
    }
}

/// `flexmb bench MODEL --json`: one JSON object with the model's name and, for every
/// solution, the two paths' ns per rhs and their ratio; for an actuated elastic solution the
/// law's cost with its timing noise; the maneuver with its integrators' steps and errors. On
/// the small actuated `high_gain` model (under a second).
#[test]
fn bench_json_gives_both_paths_their_ratio_and_the_maneuver() {
    let o = flexmb()
        .current_dir(root())
        .args(["bench", "models/high_gain.toml", "--json", "--reps", "200"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("bench --json did not print one JSON object ({e}):\n{stdout}"));
    assert_eq!(v["model"], "high_gain");
    let num = |s: &serde_json::Value, k: &str| {
        s[k].as_f64()
            .unwrap_or_else(|| panic!("missing number `{k}` in {s}"))
    };
    for name in ["zero", "perturbed", "nonlinear"] {
        let s = &v["solutions"][name];
        let (g, c, r, noise) = (
            num(s, "generated_rhs_ns"),
            num(s, "generic_rhs_ns"),
            num(s, "ratio"),
            num(s, "ratio_noise"),
        );
        assert!(g > 0.0 && c > 0.0 && noise >= 0.0, "{name}: {s}");
        // The ratio is the median of the alternating batches' generic ns over generated ns: near
        // the ratio of the two medians, within its noise (half the batches' interquartile range)
        // and a few percent.
        assert!(
            (r - c / g).abs() <= 0.05 * r + 2.0 * noise,
            "{name}: ratio {r} (+-{noise}) vs {}",
            c / g
        );
        for m in ["rk4", "dop853"] {
            assert!(
                num(s, &format!("generated_{m}_step_ns")) > 0.0,
                "{name} {m}: {s}"
            );
        }
        if name != "zero" {
            // high_gain's actuators act (DVF on): the law's cost is measured with its noise.
            assert!(num(s, "generated_rhs_control_off_ns") > 0.0, "{name}: {s}");
            assert!(num(s, "law_cost_noise_ns") >= 0.0, "{name}: {s}");
            assert!(num(s, "law_cost_ns").is_finite(), "{name}: {s}");
        }
    }
    let man = &v["maneuver"];
    assert_eq!(man["controlled"], true, "{man}");
    let runs = man["runs"]
        .as_array()
        .unwrap_or_else(|| panic!("no maneuver runs: {man}"));
    assert!(!runs.is_empty(), "{man}");
    for run in runs {
        assert!(num(run, "steps") > 0.0 && num(run, "rhs_evals") >= num(run, "steps"));
        assert!(
            num(run, "wall_ms") > 0.0 && num(run, "err_rel").is_finite(),
            "{run}"
        );
        // high_gain's large feedback gain makes it stiff for an explicit method: DOP853 says so
        // at once, the model's implicit TR-BDF2 never; the exponential integrator (fixed steps,
        // no such test) integrates the feedback's linear part exactly, at steps a quarter of the
        // output step and finer, and is as close to the reference as TR-BDF2 or closer.
        let label = run["integrator"].as_str().unwrap_or_default();
        if label.starts_with("dop853") {
            let at = num(run, "stiff_at_s");
            assert!(at > 0.0 && at < 0.1, "{run}");
        } else {
            assert!(
                label.starts_with("trbdf2") || label.starts_with("etdrk4"),
                "{run}"
            );
            assert!(run["stiff_at_s"].is_null(), "{run}");
        }
    }
    let err_rel = |prefix: &str| -> Vec<f64> {
        runs.iter()
            .filter(|r| r["integrator"].as_str().unwrap_or("").starts_with(prefix))
            .map(|r| num(r, "err_rel"))
            .collect()
    };
    let (etd, trbdf2) = (err_rel("etdrk4"), err_rel("trbdf2"));
    // Three steps with the linear part formed once, and the first of them with it formed again
    // every 10 and every 40 steps.
    assert!(etd.len() == 5 && trbdf2.len() == 1, "{man}");
    for e in etd {
        // The scene is linear (clamped) and its torque piecewise linear, which the method
        // integrates exactly, with its linear part formed once or again along the run (the
        // same matrix): what remains is the reference's own error (2.9e-7 of a range
        // measured, TR-BDF2 at the model's rtol 1e-4 0.38).
        assert!(
            e < 1e-5 && e < 1e-4 * trbdf2[0],
            "etdrk4 {e} vs trbdf2 {}: {man}",
            trbdf2[0]
        );
    }
}

/// The work-precision CSV's `note` says where an explicit method found the problem stiff. On
/// `high_gain` (stiff for them from the start, see the bench test) over 0.1 s: every DP45 and
/// DOP853 row at rtol 1e-4 to 1e-8 is marked inside the run, no implicit row is.
#[test]
fn report_notes_where_an_explicit_method_finds_the_problem_stiff() {
    let out = tempfile::tempdir().unwrap();
    run_ok(
        &[
            "report",
            "models/high_gain.toml",
            "--t-end",
            "0.1",
            "--quiet",
        ],
        out.path(),
    );
    let text = std::fs::read_to_string(out.path().join("work_precision.csv")).unwrap();
    let rows: Vec<Vec<&str>> = (text.lines().skip(1))
        .map(|l| l.splitn(16, ',').collect())
        .collect();
    let mut marked = 0;
    for r in &rows {
        let (method, tol, note) = (r[0], r[2].parse::<f64>().unwrap(), r[15]);
        match method {
            "dp45" | "dop853" if tol >= 1e-8 => {
                let prefix = format!("\"stiff for {method} from t = ");
                let t: f64 = note
                    .strip_prefix(&prefix)
                    .and_then(|rest| rest.split(' ').next())
                    .and_then(|v| v.parse().ok())
                    .unwrap_or_else(|| panic!("{method} {tol}: note {note}"));
                assert!(t > 0.0 && t < 0.1, "{method} {tol}: {note}");
                marked += 1;
            }
            "trbdf2" | "esdirk4" => assert!(!note.contains("stiff"), "{method} {tol}: {note}"),
            _ => {}
        }
    }
    assert_eq!(marked, 10, "{text}");
}

/// `simulate` says where an explicit method found the problem stiff (`Stats::stiff_at`), and
/// that the error estimate then misses the stiffest components, checked against a tight run:
/// DOP853 at the stiff beam's rtol 1e-5 is marked, and its `arm.p.20` (the top mode, range
/// about 3e-6) is off by more than 30 times its atol at some output; TR-BDF2 there and DOP853 on
/// three_beam (steps set by accuracy) are not marked.
#[test]
fn simulate_warns_where_an_explicit_method_finds_the_problem_stiff() {
    let out = tempfile::tempdir().unwrap();
    let dir = |s: &str| out.path().join(s);
    let args = |m: &'static str, i: &'static str, rtol: &'static str, atol: &'static str| {
        [
            "simulate",
            m,
            "--solution",
            "perturbed",
            "--path",
            "generated",
            "--no-plots",
            "--integrator",
            i,
            "--rtol",
            rtol,
            "--atol",
            atol,
        ]
    };
    let warned = |s: &str| s.contains("warning: stiff for this explicit method from t = ");
    let sb = "models/stiff_beam.toml";
    let loose = run_ok(&args(sb, "dop853", "1e-5", "1e-7"), &dir("loose"));
    assert!(warned(&loose), "{loose}");
    // The scene has no actuators: the summary calls the control setting moot, not "on".
    assert!(
        loose.contains("control n/a (no actuators)") && loose.contains("run (states.csv):"),
        "{loose}"
    );
    let tight = run_ok(&args(sb, "dop853", "1e-11", "1e-13"), &dir("tight"));
    assert!(!warned(&tight), "{tight}");
    // The largest difference of arm.p.20 from the tight run, its time, and the column's range.
    let (h, b) = read_csv(&dir("tight").join("states.csv"));
    let j = h.iter().position(|c| c == "arm.p.20").unwrap();
    let range = b.iter().map(|r| r[j]).fold(f64::NEG_INFINITY, f64::max)
        - b.iter().map(|r| r[j]).fold(f64::INFINITY, f64::min);
    let worst_of = |run: &str| {
        let (_, a) = read_csv(&dir(run).join("states.csv"));
        a.iter()
            .zip(&b)
            .map(|(x, y)| ((x[j] - y[j]).abs(), x[0]))
            .fold((0.0, 0.0), |m, v| if v.0 > m.0 { v } else { m })
    };
    let line = |s: &str| {
        s.lines()
            .find(|l| warned(l))
            .unwrap_or("")
            .trim()
            .to_string()
    };
    let (worst, at) = worst_of("loose");
    println!(
        "dop853 rtol 1e-5 atol 1e-7: {}\n  arm.p.20 (range {range:.2e}): largest difference \
         {worst:.2e} at t = {at:.2} s",
        line(&loose)
    );
    assert!(worst > 30.0 * 1e-7, "{worst:e}");
    // The same with atol one ulp larger: another step sequence at the limit, another error
    // (printed, not asserted: which sequence is worse is a matter of chance).
    let ulp = run_ok(
        &args(sb, "dop853", "1e-5", "1.0000000000000001e-7"),
        &dir("ulp"),
    );
    let (worst, at) = worst_of("ulp");
    println!(
        "dop853 rtol 1e-5 atol 1.0000000000000001e-7: {}\n  arm.p.20: largest difference \
         {worst:.2e} at t = {at:.2} s",
        line(&ulp)
    );
    let implicit = run_ok(&args(sb, "trbdf2", "1e-5", "1e-7"), &dir("implicit"));
    assert!(!warned(&implicit), "{implicit}");
    let tb = args("models/three_beam.toml", "dop853", "1e-8", "1e-10");
    let three = run_ok(&[&tb[..], &["--t-end", "3"]].concat(), &dir("three"));
    assert!(!warned(&three), "{three}");
    // At rtol 1e-4 Hairer's estimate alone marked three_beam at t = 0.42 s, with steps of at
    // most 7.5 ms where the Jacobian's eigenvalues are imaginary and at most 316 rad/s
    // (h |lambda| <= 2.4, inside DOP853's region, 5.9 on the imaginary axis): the spectral radius
    // does not confirm it. At rtol 1e-2 the steps reach 25 ms (h |lambda| up to 7.9): marked.
    let loose_tb = args("models/three_beam.toml", "dop853", "1e-4", "1e-6");
    let three = run_ok(&loose_tb, &dir("three_loose"));
    assert!(!warned(&three), "{three}");
    let coarse_tb = args("models/three_beam.toml", "dop853", "1e-2", "1e-4");
    let three = run_ok(&coarse_tb, &dir("three_coarse"));
    assert!(warned(&three), "{three}");
    // DP45's region leaves the imaginary axis at |z| = 1, so an undamped mode is past its limit
    // at any h |lambda| above that: its marks stand unchecked (with the check it ran this run,
    // marked from 0.2 s, to a beam1 q.2 of 7.9 m, against 0.18 m of DOP853, with no warning).
    let dp45_tb = args("models/three_beam.toml", "dp45", "1e-2", "1e-4");
    let three = run_ok(
        &[&dp45_tb[..], &["--t-end", "1"]].concat(),
        &dir("three_dp45"),
    );
    assert!(warned(&three), "{three}");
}

/// `bench` on a file whose generated code this build does not have (a copy of a shipped model
/// with another density) says why and what to do, without the other commands' advice to pass `--path
/// generic`, a flag `bench` does not have.
#[test]
fn bench_without_generated_code_gives_advice_it_can_follow() {
    let dir = tempfile::tempdir().unwrap();
    let edited = dir.path().join("three_beam.toml");
    let text = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    // A hinge at its parent's origin: another structure, which no generated code has.
    std::fs::write(
        &edited,
        text.replacen("hinge_xi = 0.5", "hinge_xi = 0.0", 1),
    )
    .unwrap();
    let o = flexmb()
        .current_dir(root())
        .arg("bench")
        .arg(&edited)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("put this file in models/")
            && err.contains("bench times the generated code against the generic path")
            && !err.contains("--path")
            && !err.contains("panicked"),
        "{err}"
    );
}

/// A copy of a shipped model that differs from it only in what runs take from the file (here
/// the torque profile, as `flexmb design` writes it, the end time and the feedback gain, in
/// another folder under a name with a space) runs on the code built from the shipped file, and
/// its states agree with the generic path's run of the same copy to 1e-6 of each column's range
/// (DOP853 at rtol 1e-10 on both).
#[test]
fn a_copy_with_other_run_settings_runs_on_the_shipped_code() {
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("my maneuver.toml");
    let text = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    let text = text
        .replacen(
            "profile = { kind = \"bang_bang\", amplitude = 100.0, switch = 2.0, end = 4.0 }",
            "profile = { kind = \"switched\", amplitude = 80.0, switches = [1.0, 2.5], end = 3.0 }",
            1,
        )
        .replacen("t_end = 10.0 ", "t_end = 3.5 ", 1)
        .replacen("gain = 0.5 ", "gain = 1.5 ", 1);
    std::fs::write(&copy, text).unwrap();
    let (generated, generic) = (dir.path().join("g"), dir.path().join("c"));
    let common = [
        "simulate",
        copy.to_str().unwrap(),
        "--solution",
        "nonlinear",
        "--integrator",
        "dop853",
        "--rtol",
        "1e-10",
        "--no-plots",
        "--no-compare-control",
    ];
    let stdout = run_ok(
        &[&common[..], &["--path", "generated"]].concat(),
        &generated,
    );
    assert!(
        stdout.contains("path: generated (the code built from models/three_beam.toml"),
        "{stdout}"
    );
    run_ok(&[&common[..], &["--path", "generic"]].concat(), &generic);
    let worst = worst_of_range(&generated.join("states.csv"), &generic.join("states.csv"));
    println!(
        "served copy, generated vs generic: {:.2e} of the range of {}",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-6, "{worst:?}");
}

/// Unit slips pass `check` (an unusual number can be meant) with a warning that names the
/// likely slip: a diameter in mm, a modulus in GPa, a density in g/cm^3, an angle in degrees,
/// and the body mass a diameter in mm makes.
#[test]
fn check_warns_of_unit_slips() {
    let base = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (k, (from, to, expect)) in [
        ("diameter = 0.032          # m", "diameter = 32 #", &["body `beam1`, `diameter`: 32 m is larger than the beam's length (10 m): in mm? write 0.032", "body `beam1`, `mass`: a body of"][..]),
        ("youngs_modulus = 70e9     # Pa", "youngs_modulus = 70", &["body `beam1`, `youngs_modulus`: 70 Pa is outside the moduli of structural materials (1 MPa-1200 GPa): in GPa? write 7e10"][..]),
        ("density = 2700.0          # kg/m^3", "density = 2.7", &["body `beam1`, `density`: 2.7 kg/m^3", "in g/cm^3? write 2700"][..]),
        ("theta = [0.0, 0.0, 3.141592653589793]", "theta = [0.0, 0.0, 180.0]", &["body `beam3`, `initial.theta[2]`: 180 rad is 28.65 turns: in degrees? write 3.1416"][..]),
        ("rtol = 1e-8", "rtol = 1e-8\ngravity = [0.0, -981.0, 0.0]", &["`[simulation]`, `gravity`: a field of 981 m/s^2 is above the 30 m/s^2 of any planet's surface: in cm/s^2? write 9.81"][..]),
        ("shape_functions = [\"CF1\", \"CP1\", \"CF2\", \"CP2\"]", "shape_functions = [\"CF1\", \"CP1\", \"CF2\", \"CP2\"]\ndamping_ratio = 2", &["body `beam1`, `damping_ratio`: a damping ratio of 2 is above the 0.2 of built structures (1 is critical damping): a percentage? write 0.02"][..]),
    ]
    .into_iter()
    .enumerate()
    {
        assert!(base.contains(from), "{from}");
        let path = dir.path().join(format!("slip{k}.toml"));
        std::fs::write(&path, base.replacen(from, to, 1)).unwrap();
        let o = flexmb().arg("check").arg(&path).output().unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{to}: {out}{}", String::from_utf8_lossy(&o.stderr));
        for e in expect {
            assert!(out.contains(&format!("warning: {e}")) || out.contains(e), "{to}: no `{e}` in\n{out}");
        }
    }
    // The shipped example has none.
    let o = flexmb()
        .arg("check")
        .arg(root().join("models/three_beam.toml"))
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&o.stdout).contains("warning:"));
}

/// `check` gives the feedback's closed-loop verdict: the README's own example is stable, the same
/// law at the arm's tip (on a free hinge, not collocated) is not, and the three-beam example's is
/// not.
#[test]
fn check_tells_whether_the_feedback_is_stable() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let own = &readme[readme.find("## Write your own model").unwrap()..];
    let start = own.find("```toml\n").unwrap() + "```toml\n".len();
    let example = &own[start..start + own[start..].find("```").unwrap()];
    let dir = tempfile::tempdir().unwrap();
    let check = |text: &str, name: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let o = flexmb().arg("check").arg(&path).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let out = check(example, "hub_beam.toml");
    assert!(
        out.contains("at the initial state: stable")
            && out.contains("along the maneuver: stable at every time")
            && out.contains("the paper's form (59) agrees: stable")
            && out.contains("elastic: 14.5, 67.94 Hz"),
        "{out}"
    );
    let tip = example.replace("at_xi = 0.75", "at_xi = 1.0");
    let out = check(&tip, "hub_beam_tip.toml");
    assert!(
        out.contains("at the initial state: UNSTABLE, 1 elastic mode(s) grow: 67.94 Hz (arm.q.1)")
            && out.contains("the law causes it"),
        "{out}"
    );
    let o = flexmb()
        .arg("check")
        .arg(root().join("models/three_beam.toml"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("at the initial state: UNSTABLE, 3 elastic mode(s) grow")
            && out.contains("the paper's form (59) agrees: unstable"),
        "{out}"
    );
}

/// A stopped run says what it can learn about the cause, and the advice fits it: the feedback
/// law (the control-off run passes the stop; the modes the law makes grow), too long a fixed
/// step (a quarter of it passes), or neither (the control-off run stops too).
#[test]
fn a_stopped_run_names_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let stop = |args: &[&str], model: &Path| {
        let o = flexmb()
            .current_dir(root())
            .arg("simulate")
            .arg(model)
            .args(args)
            .args(["--solution", "nonlinear", "--no-plots", "--quiet", "--out"])
            .arg(dir.path().join("out"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success() && !err.contains("panicked"), "{err}");
        err
    };
    // The README's hub and arm, the actuator at the tip (not collocated on the free hinge) at a
    // high gain: the arm leaves the small-deflection model within a fraction of a second.
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let own = &readme[readme.find("## Write your own model").unwrap()..];
    let start = own.find("```toml\n").unwrap() + "```toml\n".len();
    let example = &own[start..start + own[start..].find("```").unwrap()];
    let tip = dir.path().join("hub_beam_tip.toml");
    let text = example
        .replace("at_xi = 0.75", "at_xi = 1.0")
        .replace("gain = 2.0", "gain = 200.0");
    std::fs::write(&tip, text).unwrap();
    let err = stop(&[], &tip);
    assert!(
        err.contains("is larger than the beam")
            && err.contains("with the control off the same run passes t = ")
            && err
                .contains("the feedback law causes the stop, not the maneuver; it makes modes at")
            && err.contains("(arm.q.1) grow at up to")
            && err.contains("fix: a law that is stable on this structure"),
        "{err}"
    );
    // RK4 at 10 ms on the three-beam scene, whose fastest mode is 57 Hz.
    let three_beam = root().join("models/three_beam.toml");
    let err = stop(
        &["--integrator", "rk4", "--dt", "0.01", "--control", "off"],
        &three_beam,
    );
    assert!(
        err.contains("with a quarter of the step (2.500e-3 s) the same run passes t = ")
            && err.contains("the step was too long for the scene's fastest mode")
            && err.contains("fix: --dt 2.500e-3 or shorter"),
        "{err}"
    );
    // A hundred times the maneuver's torque: both control settings stop.
    let err = stop(&["--torque-scale", "100"], &three_beam);
    assert!(
        err.contains("with the control off the run stops too")
            && err.contains("the feedback law is not the cause"),
        "{err}"
    );
}

/// The sweep file of the sweep tests: a grid of beam2's length, a normal density and a uniform
/// torque, the nonlinear solution by RK4.
const SWEEP: &str = "seed = 11\nsolution = \"nonlinear\"\nintegrator = \"rk4\"\ndt = 1e-3\n\
    t_end = 0.5\n[[vary]]\npath = \"beam2.length\"\nvalues = [9.5, 10.0]\n[[vary]]\n\
    path = \"beam2.density\"\nnormal = { mean = 2700.0, std = 50.0 }\n[[vary]]\n\
    path = \"maneuver.profile.amplitude\"\nuniform = { low = 80.0, high = 120.0 }\n";

/// Runs `flexmb sweep` on the three-beam model with `spec` (threads: `RAYON_NUM_THREADS`) and
/// returns summary.csv.
fn sweep(spec: &str, threads: &str, dir: &Path) -> (Vec<String>, Vec<Vec<String>>, String) {
    let spec_file = dir.join("sweep.toml");
    std::fs::write(&spec_file, spec).unwrap();
    let out = dir.join(format!("out_{threads}"));
    let o = flexmb()
        .current_dir(root())
        .env("RAYON_NUM_THREADS", threads)
        .args(["sweep", "models/three_beam.toml", "--quiet", "--spec"])
        .arg(&spec_file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (head, rows, stdout)
}

/// A sweep runs the shipped code with each run's numbers (no rebuild), draws the same numbers
/// whatever the number of threads, and each run is the `simulate` run of its numbers.
#[test]
fn a_sweep_runs_each_draw_on_the_generated_path() {
    let dir = tempfile::tempdir().unwrap();
    let (head, rows, stdout) = sweep(&format!("{SWEEP}"), "2", dir.path());
    let (_, rows1, _) = sweep(SWEEP, "1", dir.path());
    assert!(
        stdout.contains("2 runs, 2 ok") && stdout.contains("2 on the generated path"),
        "{stdout}"
    );
    let col = |name: &str| {
        head.iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{name}: {head:?}"))
    };
    let wall = col("wall_s");
    let without_wall = |r: &Vec<Vec<String>>| -> Vec<Vec<String>> {
        r.iter()
            .map(|row| {
                row.iter()
                    .enumerate()
                    .filter(|(i, _)| *i != wall)
                    .map(|(_, v)| v.clone())
                    .collect()
            })
            .collect()
    };
    assert_eq!(
        without_wall(&rows),
        without_wall(&rows1),
        "the draws depend on the threads"
    );
    // The grid in order; the draws in their ranges, different from run to run.
    let num = |r: &Vec<String>, c: &str| r[col(c)].parse::<f64>().unwrap();
    assert_eq!(
        (num(&rows[0], "beam2.length"), num(&rows[1], "beam2.length")),
        (9.5, 10.0)
    );
    for r in &rows {
        assert_eq!(r[col("path")], "generated");
        let a = num(r, "maneuver.profile.amplitude");
        assert!((80.0..120.0).contains(&a), "{a}");
    }
    assert_ne!(
        num(&rows[0], "beam2.density"),
        num(&rows[1], "beam2.density")
    );
    // Run 1 against `flexmb simulate` of a file with its numbers.
    let base = std::fs::read_to_string(root().join("models/three_beam.toml")).unwrap();
    let r = &rows[1];
    let mut doc: toml::Value = toml::from_str(&base).unwrap();
    for b in doc["body"].as_array_mut().unwrap() {
        if b["name"].as_str() == Some("beam2") {
            b.as_table_mut().unwrap().insert(
                "density".into(),
                toml::Value::Float(num(r, "beam2.density")),
            );
        }
    }
    doc["torquer"][0]["profile"].as_table_mut().unwrap().insert(
        "amplitude".into(),
        toml::Value::Float(num(r, "maneuver.profile.amplitude")),
    );
    let file = dir.path().join("run1.toml");
    std::fs::write(&file, toml::to_string(&doc).unwrap()).unwrap();
    let out = dir.path().join("run1");
    run_ok(
        &[
            "simulate",
            file.to_str().unwrap(),
            "--solution",
            "nonlinear",
            "--integrator",
            "rk4",
            "--dt",
            "1e-3",
            "--t-end",
            "0.5",
            "--no-plots",
            "--quiet",
            "--control",
            "on",
        ],
        &out,
    );
    let (sh, srows) = read_csv(&out.join("states.csv"));
    let last = &srows[srows.len() - 1];
    for name in ["beam1.theta.3", "beam2.theta.3", "beam3.theta.3"] {
        let s = last[sh.iter().position(|h| h == name).unwrap()];
        let w = num(r, name);
        assert!(
            (s - w).abs() <= 1e-12 * s.abs().max(1.0),
            "{name}: simulate {s}, sweep {w}"
        );
    }
}

/// The draws of a normal law have its mean and spread; a bad `[[vary]]` is named with its place
/// and the fix.
#[test]
fn sweep_draws_follow_their_law_and_a_bad_spec_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let spec = "runs = 400\nseed = 3\nsolution = \"zero\"\nt_end = 0.02\n[[vary]]\n\
                path = \"beam1.density\"\nnormal = { mean = 2700.0, std = 100.0 }\n";
    let (head, rows, _) = sweep(spec, "2", dir.path());
    let c = head.iter().position(|h| h == "beam1.density").unwrap();
    let x: Vec<f64> = rows.iter().map(|r| r[c].parse().unwrap()).collect();
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    // Four standard errors of the mean, and of the standard deviation (std / sqrt(2 n)).
    assert!(
        (mean - 2700.0).abs() < 4.0 * 100.0 / n.sqrt(),
        "mean {mean}"
    );
    assert!(
        (std - 100.0).abs() < 4.0 * 100.0 / (2.0 * n).sqrt(),
        "std {std}"
    );
    let spec_file = dir.path().join("bad.toml");
    std::fs::write(
        &spec_file,
        "runs = 2\n[[vary]]\npath = \"beam9.length\"\nuniform = { low = 1.0, high = 2.0 }\n",
    )
    .unwrap();
    let o = flexmb()
        .current_dir(root())
        .args(["sweep", "models/three_beam.toml", "--spec"])
        .arg(&spec_file)
        .arg("--out")
        .arg(dir.path().join("bad"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("bad.toml: [[vary]] 1 (`beam9.length`)")
            && err.contains("no table or named body")
            && err.contains("fix:"),
        "{err}"
    );
    let refused = |spec: &str| {
        std::fs::write(&spec_file, spec).unwrap();
        let o = flexmb()
            .current_dir(root())
            .args(["sweep", "models/three_beam.toml", "--spec"])
            .arg(&spec_file)
            .arg("--out")
            .arg(dir.path().join("bad"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // A normal length that can draw a negative one: refused up front, by the model's own rule.
    let err = refused(
        "runs = 2\n[[vary]]\npath = \"beam2.length\"\nnormal = { mean = 1.0, std = 0.5 }\n",
    );
    assert!(
        err.contains("bad.toml: [[vary]] 1 (`beam2.length`) can draw -2e0")
            && err.contains("which the model refuses")
            && err.contains("fix: a law within the valid range"),
        "{err}"
    );
    let err = refused("seed = 1\n");
    assert!(
        err.contains("bad.toml: no runs") && err.contains("fix:"),
        "{err}"
    );
}
