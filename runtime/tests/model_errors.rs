//! Model files: the canonical example parses to the data of shared/FORMULATION.md, and every
//! broken file in `tests/broken_models/` fails with the file, the exact `line:column` of the
//! offending value, a message saying what is wrong and a fix line. No input may panic.

use flexmb_runtime::model::error::ErrorKind;
use flexmb_runtime::model::*;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn broken_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/broken_models")
        .join(name)
}

fn three_beam_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/three_beam.toml")
}

/// Reads a broken file and checks the error: file, position, message phrase, fix line, kind.
#[track_caller]
fn check(name: &str, line: usize, column: usize, phrase: &str, kind: ErrorKind) -> ModelError {
    let path = broken_path(name);
    let e = match Model::from_file(&path) {
        Ok(_) => panic!("{name}: expected an error, the model was accepted"),
        Err(e) => e,
    };
    let shown = e.to_string();
    assert_eq!(e.file(), path.as_path(), "{shown}");
    assert_eq!(
        (e.line(), e.column()),
        (Some(line), Some(column)),
        "{name}: wrong position in\n{shown}"
    );
    assert!(
        e.message().contains(phrase),
        "{name}: message lacks {phrase:?}:\n{shown}"
    );
    assert_eq!(e.kind(), Some(kind), "{shown}");
    let fix = e.fix().expect("a fix");
    assert!(!fix.trim().is_empty(), "{shown}");
    // The rendered form: `file:line:column: message` then `  fix: ...`.
    let head = format!("{}:{line}:{column}: {}", path.display(), e.message());
    assert!(shown.starts_with(&head), "{shown}");
    assert!(shown.contains(&format!("\n  fix: {fix}")), "{shown}");
    e
}

// ---------------------------------------------------------------------------------------------
// Positive cases

#[test]
fn three_beam_parses_to_the_formulation_data() {
    let m = Model::from_file(three_beam_path()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.name, "three_beam");
    let names: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["beam1", "beam2", "beam3"]);
    assert_eq!(m.bodies[0].parent, None);
    assert_eq!(m.bodies[1].parent, Some(0));
    assert_eq!(m.bodies[2].parent, Some(0));
    assert_eq!(m.bodies[1].hinge, nalgebra::Vector3::new(5.0, 0.0, 0.0));
    assert_eq!(m.bodies[2].hinge, nalgebra::Vector3::new(-5.0, 0.0, 0.0));
    assert_eq!(m.bodies[1].hinge_xi, Some(0.5));
    assert_eq!(m.bodies[2].hinge_xi, Some(-0.5));
    assert_eq!(
        m.bodies.iter().map(|b| b.declared_at).collect::<Vec<_>>(),
        [0, 1, 2]
    );

    for b in &m.bodies {
        let BodyKind::Beam(beam) = &b.kind else {
            panic!("{} is not a beam", b.name)
        };
        assert_eq!(beam.length, 10.0);
        assert_eq!(beam.diameter, Some(0.032));
        assert!((beam.area - PI * 0.032f64.powi(2) / 4.0).abs() < 1e-18);
        assert!((beam.iy - PI * 0.032f64.powi(4) / 64.0).abs() < 1e-22);
        assert_eq!(beam.iy, beam.iz);
        assert_eq!(beam.density, 2700.0);
        assert_eq!(beam.youngs_modulus, 70e9);
        assert_eq!(beam.bending, [BendDir::Y]);
    }
    let beam = |i: usize| match &m.bodies[i].kind {
        BodyKind::Beam(b) => b.clone(),
        _ => unreachable!(),
    };
    let b1 = beam(0);
    assert_eq!(b1.xi, [-0.5, 0.5]);
    assert_eq!(b1.shapes.halves, Halves::Antisymmetric);
    let labels: Vec<&str> = b1
        .shapes
        .functions
        .iter()
        .map(|f| f.label.as_str())
        .collect();
    assert_eq!(labels, ["CF1", "CP1", "CF2", "CP2"]);
    assert_eq!(
        b1.shapes.functions[1].terms,
        [ShapeTerm {
            coef: 1.0,
            family: Family::ClampedPinned,
            index: 1
        }]
    );
    assert_eq!(b1.n_q(), 4);
    for i in [1, 2] {
        let b = beam(i);
        assert_eq!(b.xi, [0.0, 1.0]);
        assert_eq!(b.shapes.halves, Halves::OneSided);
        assert_eq!(b.shapes.functions.len(), 3);
        assert!(b
            .shapes
            .functions
            .iter()
            .all(|f| f.terms[0].family == Family::ClampedFree));
    }
    assert_eq!(
        m.bodies[2].initial.theta,
        nalgebra::Vector3::new(0.0, 0.0, PI)
    );
    assert_eq!(m.bodies[1].initial.theta, nalgebra::Vector3::zeros());

    assert_eq!(m.torquers.len(), 1);
    let t = &m.torquers[0];
    assert_eq!((t.name.as_str(), t.body), ("maneuver", 0));
    assert_eq!(t.point, nalgebra::Vector3::zeros());
    assert_eq!(t.axis, nalgebra::Vector3::z());
    assert_eq!(t.max_torque, Some(100.0));
    let man = m.maneuver.as_ref().expect("[maneuver]");
    assert_eq!((man.torquer, man.at_rest, man.switches), (0, true, None));
    assert_eq!(man.targets.len(), 1);
    assert_eq!(man.targets[0].body, 0);
    assert!((man.targets[0].theta.unwrap().z - 41f64.to_radians()).abs() < 1e-15);
    assert_eq!(
        t.profile,
        Profile::BangBang {
            amplitude: 100.0,
            switch: 2.0,
            end: 4.0
        }
    );

    assert_eq!(m.actuators.len(), 6);
    let where_: Vec<(usize, Option<f64>)> = m.actuators.iter().map(|a| (a.body, a.xi)).collect();
    assert_eq!(
        where_,
        [
            (0, Some(-0.25)),
            (0, Some(0.25)),
            (1, Some(0.5)),
            (1, Some(1.0)),
            (2, Some(0.5)),
            (2, Some(1.0))
        ]
    );
    assert_eq!(m.actuators[3].point, nalgebra::Vector3::new(10.0, 0.0, 0.0));
    assert!(m
        .actuators
        .iter()
        .all(|a| a.direction == nalgebra::Vector3::y() && a.gain.is_none()));

    assert_eq!(
        m.control,
        Control {
            law: ControlLaw::DirectVelocityFeedback,
            gain: 0.5,
            enabled: true
        }
    );
    assert_eq!(m.simulation.t_end, 10.0);
    assert_eq!(m.simulation.output_step, 0.02);
    assert_eq!(m.simulation.integrator, IntegratorKind::Dp45);
    assert_eq!(m.simulation.rtol, 1e-8);
    assert_eq!(m.simulation.atol, 1e-10);
    assert!((m.simulation.dt - 0.002).abs() < 1e-15);
}

/// The three-beam model with its `[[body]]` tables in another order, and a grandchild.
#[test]
fn children_declared_before_parents_resolve_to_dfs_order() {
    let text = std::fs::read_to_string(three_beam_path()).unwrap();
    let start = text.find("[[body]]").unwrap();
    let end = text.find("[[torquer]]").unwrap();
    let tables: Vec<String> = text[start..end]
        .split("[[body]]")
        .skip(1)
        .map(|t| format!("[[body]]{t}"))
        .collect();
    assert_eq!(tables.len(), 3);
    let tip = "[[body]]\nname = \"tip\"\nkind = \"rigid\"\nparent = \"beam2\"\nhinge = [10.0, 0.0, 0.0]\nmass = 1.0\ninertia_diag = [0.1, 0.1, 0.1]\n\n";
    // tip, beam3, beam2, beam1: every child before its parent.
    let reordered = format!(
        "{}{tip}{}{}{}{}",
        &text[..start],
        tables[2],
        tables[1],
        tables[0],
        &text[end..]
    );
    let m = Model::from_str(&reordered, "reordered.toml").unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
    // DFS pre-order, siblings in declaration order: beam3 was declared before beam2.
    assert_eq!(names, ["beam1", "beam3", "beam2", "tip"]);
    assert_eq!(
        m.bodies.iter().map(|b| b.parent).collect::<Vec<_>>(),
        [None, Some(0), Some(0), Some(2)]
    );
    assert_eq!(
        m.bodies.iter().map(|b| b.declared_at).collect::<Vec<_>>(),
        [3, 1, 2, 0]
    );
    assert_eq!(m.bodies[1].hinge.x, -5.0);
    assert_eq!(m.bodies[2].hinge.x, 5.0);
    // Indices of torquers and actuators follow the tree order.
    assert_eq!(m.torquers[0].body, 0);
    assert_eq!(
        m.actuators.iter().map(|a| a.body).collect::<Vec<_>>(),
        [0, 0, 2, 2, 1, 1]
    );
    assert_eq!(m.name, "three_beam");
    let original = Model::from_file(three_beam_path()).unwrap();
    assert_eq!(original.bodies[1].name, "beam2");
}

#[test]
fn defaults_and_alternative_forms() {
    let text = r#"
[simulation]
t_end = 2.0
output_step = 0.5
integrator = "rk4"

[[body]]
name = "hub"
kind = "rigid"
mass = 4.0
center_of_mass = [0.0, 0.1, 0.0]
inertia = [[2.0, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 3.0]]
initial = { theta_deg = [0.0, 0.0, 90.0], omega = [0.0, 0.0, 0.1], position = [1.0, 2.0, 3.0], velocity = [0.1, 0.0, 0.0] }

[[body]]
name = "arm"
kind = "beam"
parent = "hub"
hinge = [0.5, 0.0, 0.0]
length = 2.0
area = 1e-4
iy = 1e-9
iz = 2e-9
density = 1000.0
youngs_modulus = 1e9
bending = ["z", "y"]
shape_functions = ["CF1", "0.8*CF2 - CP1", "CF2 + 2e-1 CP3"]
initial = { q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.001] }

[[torquer]]
name = "spin"
body = "hub"
axis = [0.0, 0.0, 2.0]
profile = { kind = "table", t = [0.0, 1.0], value = [1.0, 0.0], interpolation = "hold" }

[[actuator]]
name = "push"
body = "arm"
at = [1.0, 0.0, 0.0]
direction = [0.0, 3.0, 4.0]
gain = 2.0
"#;
    let m = Model::from_str(text, "dir/example.toml").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.name, "example");
    assert_eq!(m.simulation.integrator, IntegratorKind::Rk4);
    assert_eq!(m.simulation.dt, 0.05);
    assert_eq!(
        m.control,
        Control {
            law: ControlLaw::None,
            gain: 0.0,
            enabled: true
        }
    );
    let hub = &m.bodies[0];
    assert!((hub.initial.theta.z - PI / 2.0).abs() < 1e-15);
    assert_eq!(hub.initial.position, nalgebra::Vector3::new(1.0, 2.0, 3.0));
    let BodyKind::Rigid(r) = &hub.kind else {
        panic!()
    };
    assert_eq!(r.inertia[(0, 1)], 0.1);
    let arm = &m.bodies[1];
    assert_eq!(arm.hinge_xi, None);
    let BodyKind::Beam(b) = &arm.kind else {
        panic!()
    };
    assert_eq!(b.xi, [0.0, 1.0]);
    assert_eq!(b.diameter, None);
    assert_eq!((b.area, b.iy, b.iz), (1e-4, 1e-9, 2e-9));
    assert_eq!(b.bending, [BendDir::Z, BendDir::Y]);
    assert_eq!(b.n_q(), 6);
    assert_eq!(b.shapes.functions[1].terms.len(), 2);
    assert_eq!(b.shapes.functions[1].terms[1].coef, -1.0);
    assert_eq!(
        b.shapes.functions[2].terms[1],
        ShapeTerm {
            coef: 0.2,
            family: Family::ClampedPinned,
            index: 3
        }
    );
    assert_eq!(arm.initial.q.len(), 6);
    assert_eq!(m.torquers[0].point, nalgebra::Vector3::zeros());
    assert_eq!(m.torquers[0].axis, nalgebra::Vector3::z());
    assert!(matches!(
        m.torquers[0].profile,
        Profile::Table {
            interpolation: Interpolation::Hold,
            ..
        }
    ));
    assert_eq!(
        m.actuators[0].direction,
        nalgebra::Vector3::new(0.0, 0.6, 0.8)
    );
    assert_eq!(m.actuators[0].xi, None);
    assert_eq!(m.actuators[0].gain, Some(2.0));
}

// ---------------------------------------------------------------------------------------------
// Broken files, one per case

#[test]
fn missing_required_field() {
    check(
        "missing_length.toml",
        6,
        1,
        "missing `length`",
        ErrorKind::Missing,
    );
}

#[test]
fn unknown_field_lists_allowed_keys() {
    let e = check(
        "unknown_field.toml",
        13,
        1,
        "unknown key `lenght`",
        ErrorKind::Unknown,
    );
    assert!(e.message().contains("`length`") && e.message().contains("`youngs_modulus`"));
    assert!(
        e.fix().unwrap().contains("`length`"),
        "suggests the near key"
    );
}

#[test]
fn negative_length() {
    let e = check(
        "negative_length.toml",
        20,
        10,
        "`length` must be positive, got -10",
        ErrorKind::Value,
    );
    assert!(e.message().starts_with("body `beam2`"));
}

#[test]
fn parent_does_not_exist() {
    let e = check(
        "parent_missing.toml",
        18,
        10,
        "parent `beam9` is not a body",
        ErrorKind::Name,
    );
    assert!(e.fix().unwrap().contains("beam1"));
}

#[test]
fn cycle_beside_a_root() {
    check(
        "cycle.toml",
        18,
        10,
        "cycle `a` -> `b` -> `a`",
        ErrorKind::Tree,
    );
}

#[test]
fn self_parent() {
    check(
        "self_parent.toml",
        18,
        10,
        "is its own parent",
        ErrorKind::Tree,
    );
}

#[test]
fn actuator_outside_its_body() {
    check(
        "actuator_outside_end.toml",
        18,
        9,
        "`at_xi = 1.7` lies outside body `beam1`",
        ErrorKind::Value,
    );
    check(
        "actuator_outside_centre.toml",
        18,
        9,
        "`at_xi = -0.6` lies outside body `beam1`",
        ErrorKind::Value,
    );
    check(
        "actuator_at_outside.toml",
        18,
        6,
        "x / length = 0.7",
        ErrorKind::Value,
    );
}

#[test]
fn hinge_outside_its_parent() {
    check(
        "hinge_outside_parent.toml",
        19,
        12,
        "`hinge_xi = 1.5` lies outside body `beam1`",
        ErrorKind::Value,
    );
}

#[test]
fn root_with_hinge() {
    check(
        "root_with_hinge.toml",
        9,
        12,
        "is the root and has no hinge",
        ErrorKind::Value,
    );
}

#[test]
fn duplicate_name_across_kinds() {
    check(
        "duplicate_name.toml",
        16,
        8,
        "duplicate name `beam1`: the body at line 7",
        ErrorKind::Name,
    );
}

#[test]
fn malformed_name() {
    check(
        "bad_name.toml",
        7,
        8,
        "must start with a letter",
        ErrorKind::Name,
    );
}

#[test]
fn no_root() {
    check("no_root.toml", 9, 10, "no root body", ErrorKind::Tree);
}

#[test]
fn two_roots() {
    check(
        "two_roots.toml",
        15,
        1,
        "is already the root",
        ErrorKind::Tree,
    );
}

#[test]
fn wrong_type() {
    let e = check(
        "wrong_type.toml",
        9,
        10,
        "`length` must be a number",
        ErrorKind::Type,
    );
    assert!(e.fix().unwrap().contains("without quotes"));
}

/// A value of the wrong type names the key's own example, not a generic one of the type
/// (`direction = [0.0, 1.0]` is no direction); an enum given as a number and a single table
/// written as an array of tables say so (they gave "wanted string or table", "wanted exactly 1
/// element" or an enum variant named after the first key).
#[test]
fn wrong_types_name_the_keys_own_example() {
    let e = check(
        "direction_as_word.toml",
        19,
        13,
        "`direction` must be a list, got string \"y\"",
        ErrorKind::Type,
    );
    assert!(
        e.fix().unwrap().contains("`direction = [0.0, 1.0, 0.0]`"),
        "{e}"
    );
    let e = check(
        "enum_as_number.toml",
        5,
        14,
        "`integrator` must be one of its allowed words, in double quotes",
        ErrorKind::Type,
    );
    assert!(e.fix().unwrap().contains("\"etdrk4\""), "{e}");
    let e = check(
        "single_table_as_array.toml",
        16,
        1,
        "`[control]` is a single table, not an array of tables",
        ErrorKind::Type,
    );
    assert!(e.fix().unwrap().contains("`[control]`"), "{e}");
}

#[test]
fn unknown_choice() {
    let e = check(
        "unknown_kind.toml",
        8,
        8,
        "`kind` must be one of \"beam\", \"rigid\", \"modal\", got \"beem\"",
        ErrorKind::Type,
    );
    assert!(e.fix().unwrap().contains("\"beam\""));
}

#[test]
fn body_as_plain_table() {
    let e = check(
        "body_not_array.toml",
        6,
        1,
        "array of tables",
        ErrorKind::Type,
    );
    assert!(e.fix().unwrap().contains("[[body]]"));
}

#[test]
fn key_of_the_other_kind() {
    check(
        "wrong_kind_field.toml",
        14,
        8,
        "`mass` is a key of rigid bodies",
        ErrorKind::Unknown,
    );
}

#[test]
fn bad_shape_function_points_into_the_string() {
    // Line 14 is `shape_functions = ["CF1", "CX1"]`; column 28 is the `C` of `CX1`.
    check(
        "bad_shape_function.toml",
        14,
        28,
        "unknown beam function family `CX`",
        ErrorKind::Value,
    );
    // `"CF1 + 0.5*CP0"` starting at column 20: the `0` of `CP0` is at column 20 + 1 + 12.
    check(
        "bad_shape_combination.toml",
        14,
        33,
        "mode number `0`",
        ErrorKind::Value,
    );
}

#[test]
fn halves_missing_for_centre_origin() {
    check(
        "halves_missing.toml",
        6,
        1,
        "missing `halves`",
        ErrorKind::Missing,
    );
}

#[test]
fn halves_given_for_end_origin() {
    check(
        "halves_at_end.toml",
        14,
        10,
        "`halves` applies only when",
        ErrorKind::Value,
    );
}

#[test]
fn xi_range_not_of_length_one() {
    check(
        "xi_length.toml",
        13,
        6,
        "must span exactly 1",
        ErrorKind::Value,
    );
}

#[test]
fn toml_syntax_error() {
    check(
        "syntax_error.toml",
        7,
        14,
        "TOML syntax error",
        ErrorKind::Syntax,
    );
}

#[test]
fn inertia_not_positive_definite() {
    check(
        "inertia_not_pd.toml",
        10,
        11,
        "not positive definite",
        ErrorKind::Value,
    );
}

#[test]
fn inertia_violating_triangle_inequality() {
    check(
        "inertia_triangle.toml",
        10,
        16,
        "triangle inequality",
        ErrorKind::Value,
    );
}

#[test]
fn bang_bang_switch_after_end() {
    check(
        "profile_switch_after_end.toml",
        20,
        61,
        "`switch` = 5 s must come before `end` = 4 s",
        ErrorKind::Value,
    );
}

#[test]
fn table_profile_not_increasing() {
    check(
        "profile_table_unsorted.toml",
        20,
        33,
        "strictly increasing",
        ErrorKind::Value,
    );
}

#[test]
fn switched_profile_not_increasing() {
    check(
        "profile_switches_unsorted.toml",
        20,
        62,
        "`switches` must increase strictly inside (0, end = 4 s), but switches[1] = 1 s",
        ErrorKind::Value,
    );
}

#[test]
fn versine_ramp_longer_than_half_a_piece() {
    check(
        "profile_ramp_too_long.toml",
        20,
        100,
        "`ramp` = 0.8 s is longer than half the shortest piece (1 s)",
        ErrorKind::Value,
    );
}

#[test]
fn maneuver_without_a_torque_limit() {
    check(
        "maneuver_no_max_torque.toml",
        22,
        1,
        "no torquer has a `max_torque`",
        ErrorKind::Missing,
    );
}

#[test]
fn maneuver_target_unknown_body() {
    check(
        "maneuver_unknown_body.toml",
        25,
        8,
        "there is no body named `beam9`",
        ErrorKind::Name,
    );
}

#[test]
fn switched_and_versine_profiles_integrate_to_their_quadrature() {
    // Profile::integral (closed form) against a midpoint sum of Profile::value on every interval
    // between breakpoints (so that no jump falls inside a cell); the versine form is continuous
    // and reaches the amplitude between its ramps.
    let profiles = [
        Profile::Switched {
            amplitude: 3.0,
            switches: vec![1.0, 2.5],
            end: 4.0,
        },
        Profile::VersineSwitched {
            amplitude: -2.0,
            switches: vec![1.0, 2.5],
            end: 4.0,
            ramp: 0.4,
        },
    ];
    for p in &profiles {
        for t in [0.3, 1.0, 1.7, 2.5, 3.9, 4.0, 5.0] {
            let mut cuts: Vec<f64> = p.breakpoints().into_iter().filter(|&b| b < t).collect();
            cuts.push(t);
            let sum: f64 = cuts
                .windows(2)
                .map(|w| {
                    let n = 20_000;
                    let h = (w[1] - w[0]) / n as f64;
                    (0..n)
                        .map(|i| p.value(w[0] + (i as f64 + 0.5) * h) * h)
                        .sum::<f64>()
                })
                .sum();
            assert!(
                (p.integral(t) - sum).abs() < 1e-8,
                "{p:?} at {t}: {} vs {sum}",
                p.integral(t)
            );
        }
    }
    let v = &profiles[1];
    assert_eq!(v.value(1.75), 2.0); // second piece: sign -1 times amplitude -2
    assert_eq!(v.value(1.0), 0.0);
    assert!((v.value(0.2) + 1.0).abs() < 1e-12); // half-way down the first ramp (to -2)
    let just_after = v.value(1.0 + 1e-3); // continuous: starts from 0 after the switch
    assert!(just_after > 0.0 && just_after < 1e-4, "{just_after}");
    assert_eq!(profiles[0].value(1.0), 3.0);
    assert_eq!(profiles[0].value(1.0 + 1e-12), -3.0);
    assert_eq!(profiles[0].value(3.0), 3.0);
    assert_eq!(profiles[0].value(4.1), 0.0);
}

#[test]
fn missing_simulation_table() {
    check(
        "missing_simulation.toml",
        1,
        1,
        "missing the `[simulation]` table",
        ErrorKind::Missing,
    );
}

#[test]
fn output_step_longer_than_run() {
    check(
        "output_step_too_long.toml",
        4,
        15,
        "is longer than `t_end`",
        ErrorKind::Value,
    );
}

/// Sizes past what a run can hold are refused at the value, before anything is allocated (a
/// `t_end = 1e300`, an LQR `step = 1e-9` and a fixed `dt = 1e-12` panicked or aborted on memory,
/// an `rtol = 1e-300` ran until its step fell to zero).
#[test]
fn sizes_past_what_a_run_holds() {
    check(
        "output_points_too_many.toml",
        4,
        15,
        "5.000e301 output points, more than 1e6",
        ErrorKind::Value,
    );
    check(
        "rtol_below_round_off.toml",
        5,
        8,
        "rtol = 1e-300 is below 1e-14",
        ErrorKind::Value,
    );
    check(
        "fixed_dt_too_many_steps.toml",
        6,
        6,
        "is 1.000e12 steps, more than the integrators' cap",
        ErrorKind::Value,
    );
    let e = check(
        "lqr_step_too_many_gains.toml",
        22,
        8,
        "1.000e9 gains, more than 1e5",
        ErrorKind::Value,
    );
    assert!(e.fix().unwrap().contains("at least 1e-5 s"), "{e}");
    // The table spans horizon + tail, the default step too (a `tail = 1e6` aborted on 800 MB).
    check(
        "lqr_tail_too_many_gains.toml",
        22,
        8,
        "step 0.01 s over 1000001 s (horizon + tail) is 1.000e8 gains",
        ErrorKind::Value,
    );
}

#[test]
fn initial_position_on_a_child() {
    check(
        "position_on_child.toml",
        25,
        24,
        "for the root body only",
        ErrorKind::Value,
    );
}

#[test]
fn unreadable_file_is_an_io_error() {
    let e = Model::from_file(broken_path("does_not_exist.toml")).unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }));
    assert_eq!(e.line(), None);
}

// ---------------------------------------------------------------------------------------------
// No panic on any input

/// Every result is `Ok` or a positioned error whose position lies inside the text.
fn no_panic(text: &str) {
    match Model::from_str(text, "fuzz.toml") {
        Ok(_) => {}
        Err(e) => {
            let (line, column) = (e.line().unwrap(), e.column().unwrap());
            assert!(line >= 1 && column >= 1);
            assert!(
                line <= text.lines().count().max(1) + 1,
                "line {line} past the end:\n{e}"
            );
            assert!(!e.fix().unwrap().is_empty());
        }
    }
}

#[test]
fn garbage_does_not_panic() {
    for text in [
        "",
        "\0\0\0",
        "[[[",
        "body = 3",
        "[simulation]\nt_end = nan\noutput_step = inf\n",
        "[simulation]\nt_end = 1e400\n",
        "name = \"\"\n",
        "[[body]]\n[[body]]\n[[body]]\n",
        "[simulation]\nt_end = 1.0\noutput_step = 0.1\n[[body]]\nname = \"a\"\nkind = \"rigid\"\nmass = 1.0\ninertia = [[1.0], [], [1.0, 2.0, 3.0, 4.0]]\n",
        "[simulation]\nt_end = 1.0\noutput_step = 0.1\n[[body]]\nname = \"a\"\nkind = \"beam\"\nlength = 1.0\ndiameter = 0.1\ndensity = 1.0\nyoungs_modulus = 1.0\nshape_functions = [\"\", \"+\", \"1e\", \"CF\", \"é\", \"CF1 CF1\", \"CF1\\u0020\"]\n",
        "[simulation]\nt_end = 1.0\noutput_step = 0.1\n[[body]]\nname = \"é\"\n",
        "\u{feff}[simulation]\r\nt_end = 1.0\r\n",
    ] {
        no_panic(text);
    }
}

/// Every prefix of the example, and the example with each line replaced by junk.
#[test]
fn mutilated_examples_do_not_panic() {
    let text = std::fs::read_to_string(three_beam_path()).unwrap();
    for (i, _) in text.char_indices() {
        no_panic(&text[..i]);
    }
    let lines: Vec<&str> = text.lines().collect();
    for junk in [
        "= 1",
        "x = [",
        "parent = \"beam2\"",
        "hinge_xi = 99",
        "[[body]]",
        "kind = \"rigid\"",
        "xi = []",
        "at_xi = \"0\"",
    ] {
        for i in 0..lines.len() {
            let mut l = lines.clone();
            l[i] = junk;
            no_panic(&l.join("\n"));
        }
    }
}

#[test]
fn duplicate_key_is_a_syntax_error() {
    check(
        "duplicate_key.toml",
        5,
        1,
        "duplicate key `t_end`",
        ErrorKind::Syntax,
    );
}

// ---------------------------------------------------------------------------------------------
// Prescribed motion (`[[prescribed]]`)

#[test]
fn prescribed_body_must_be_the_root() {
    check(
        "prescribed_not_root.toml",
        21,
        8,
        "is not the root",
        ErrorKind::Value,
    );
}

#[test]
fn prescribed_body_must_exist() {
    let e = check(
        "prescribed_unknown_body.toml",
        13,
        8,
        "there is no body named `hb`",
        ErrorKind::Name,
    );
    assert!(e.fix().unwrap().contains("hub"));
}

#[test]
fn prescribed_spin_up_takes_no_table() {
    check(
        "prescribed_wrong_key.toml",
        14,
        65,
        "a spin_up rotation does not take `t`",
        ErrorKind::Unknown,
    );
}

#[test]
fn prescribed_spin_up_needs_its_duration() {
    check(
        "prescribed_missing_duration.toml",
        14,
        12,
        "missing `duration`",
        ErrorKind::Missing,
    );
}

#[test]
fn prescribed_rotation_sets_the_initial_rate() {
    check(
        "prescribed_initial_omega.toml",
        11,
        21,
        "has an initial `omega`",
        ErrorKind::Value,
    );
}

#[test]
fn prescribed_rate_table_starts_at_zero() {
    check(
        "prescribed_table_start.toml",
        14,
        39,
        "a rate table starts at 0 s",
        ErrorKind::Value,
    );
}

#[test]
fn prescribed_rate_table_integrates_exactly() {
    // Rate 0 -> 1 rad/s linearly over [0, 2] s, held to 4 s and after: by hand, the angle is
    // t^2/4 on [0, 2], then 1 + (t - 2).
    let p = SpinProfile::RateTable {
        t: vec![0.0, 2.0, 4.0],
        rate: vec![0.0, 1.0, 1.0],
    };
    for (t, th, rate, acc) in [
        (1.0, 0.25, 0.5, 0.5),
        (3.0, 2.0, 1.0, 0.0),
        (5.0, 4.0, 1.0, 0.0),
    ] {
        let got = p.at(t, t);
        assert!((got.0 - th).abs() < 1e-15, "{t}: {got:?}");
        assert!((got.1 - rate).abs() < 1e-15, "{t}: {got:?}");
        assert!((got.2 - acc).abs() < 1e-15, "{t}: {got:?}");
    }
    // At the corner t = 2 the step's piece decides the acceleration.
    assert_eq!(p.at(2.0, 1.9).2, 0.5);
    assert_eq!(p.at(2.0, 2.1).2, 0.0);
}

// ---------------------------------------------------------------------------------------------
// `[control]` additions: force limit and LQR weights

#[test]
fn lqr_without_its_weights() {
    check(
        "lqr_missing_weights.toml",
        16,
        1,
        "needs its weights in a `[control.lqr]` table",
        ErrorKind::Missing,
    );
}

#[test]
fn lqr_force_weight_not_positive() {
    check(
        "lqr_negative_r.toml",
        21,
        5,
        "`r` must be positive, got -1",
        ErrorKind::Value,
    );
}

#[test]
fn lqr_horizon_after_the_run() {
    check(
        "lqr_horizon_after_end.toml",
        22,
        11,
        "`horizon` 5 s is after the simulation's `t_end` 1 s",
        ErrorKind::Value,
    );
}

#[test]
fn lqr_table_with_another_law() {
    check(
        "lqr_table_with_other_law.toml",
        20,
        1,
        "`[control.lqr]` is given but `[control] law` is not \"lqr\"",
        ErrorKind::Value,
    );
}

#[test]
fn force_limit_not_positive() {
    check(
        "force_limit_zero.toml",
        19,
        15,
        "`force_limit` must be positive, got 0",
        ErrorKind::Value,
    );
}

#[test]
fn lqr_model_parses() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.control.law, ControlLaw::Lqr);
    assert_eq!(m.force_limit, Some(1.0));
    let w = m.lqr.expect("weights");
    assert_eq!((w.q_elastic, w.q_rate, w.r), (1.0, 1.0, 0.3));
    assert!(w.feedforward && w.horizon.is_none() && w.step == 0.01);
    assert_eq!(w.weighting, flexmb_runtime::model::LqrWeighting::Energy);
    assert_eq!(w.tail, 4.0);
}

#[test]
fn damping_ratios_of_the_wrong_count() {
    let e = check(
        "damping_count.toml",
        16,
        17,
        "`damping_ratio` lists 3 ratios, but the beam has 4 modes",
        ErrorKind::Value,
    );
    assert!(e.fix().unwrap().contains("4 of them"), "{e}");
}

#[test]
fn a_negative_damping_ratio() {
    check(
        "damping_negative.toml",
        15,
        17,
        "`damping_ratio` must be finite and not negative, got -0.02",
        ErrorKind::Value,
    );
}

#[test]
fn damping_ratio_on_a_beam_without_modes() {
    check(
        "damping_no_modes.toml",
        14,
        17,
        "it has no shape functions",
        ErrorKind::Value,
    );
}

#[test]
fn damping_ratio_one_for_all_or_one_per_mode() {
    let text = std::fs::read_to_string(three_beam_path()).unwrap();
    let one = text.replacen(
        "shape_functions = [\"CF1\", \"CF2\", \"CF3\"]\n",
        "shape_functions = [\"CF1\", \"CF2\", \"CF3\"]\ndamping_ratio = 0.02\n",
        1,
    );
    let m = Model::from_str(&one, "one.toml").unwrap_or_else(|e| panic!("{e}"));
    let BodyKind::Beam(b) = &m.bodies[1].kind else {
        unreachable!()
    };
    assert_eq!(b.damping_ratio, vec![0.02; 3]);
    let each = one.replacen(
        "damping_ratio = 0.02",
        "damping_ratio = [0.01, 0.0, 0.03]",
        1,
    );
    let m = Model::from_str(&each, "each.toml").unwrap_or_else(|e| panic!("{e}"));
    let BodyKind::Beam(b) = &m.bodies[1].kind else {
        unreachable!()
    };
    assert_eq!(b.damping_ratio, vec![0.01, 0.0, 0.03]);
    // All zero is the undamped beam.
    let zero = one.replacen("damping_ratio = 0.02", "damping_ratio = 0.0", 1);
    let m = Model::from_str(&zero, "zero.toml").unwrap_or_else(|e| panic!("{e}"));
    let BodyKind::Beam(b) = &m.bodies[1].kind else {
        unreachable!()
    };
    assert!(b.damping_ratio.is_empty());
}

#[test]
fn a_section_table_with_a_uniform_key() {
    check(
        "section_table_and_density.toml",
        10,
        11,
        "`density` describes a uniform section, but this beam gives its section in `section_table`",
        ErrorKind::Value,
    );
}

#[test]
fn a_section_table_short_of_the_beams_end() {
    let e = check(
        "section_table_short.toml",
        11,
        24,
        "`section_table.xi` runs from 0 to 0.8, but the beam's `xi` range is [0, 1]",
        ErrorKind::Value,
    );
    assert!(e.fix().unwrap().contains("end it at xi = 1"), "{e}");
}
