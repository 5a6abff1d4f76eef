//! `flexmb_runtime::generated::scene_key` against the generator's own scene description
//! ([`describe`], what the generated code is built from): a model file edited only where runs
//! take their settings from the file itself keeps both its key and its description, so that the
//! code built from the original serves it; an edit of what the code is built from changes both.
//! A key that stayed while the description changed would run the code of another scene.

use flexmb_codegen::scene::describe;
use flexmb_runtime::generated::scene_key;
use flexmb_runtime::model::Model;
use std::path::Path;

fn shipped(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../models/{name}.toml"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `text` with `from` replaced by `to` (which must occur), as a model.
fn edited(text: &str, from: &str, to: &str) -> Model {
    assert!(text.contains(from), "{from:?} not in the model");
    Model::from_str(&text.replacen(from, to, 1), "edited.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn run_settings_keep_the_scene_and_the_rest_changes_it() {
    let text = shipped("three_beam");
    let original = Model::from_str(&text, "models/three_beam.toml").unwrap();
    let (key, scene) = (scene_key(&original), describe(&original));
    // What runs take from the file: the code built from three_beam.toml serves these copies.
    let same = [
        ("t_end = 10.0 ", "t_end = 3.5 "),
        ("output_step = 0.02 ", "output_step = 0.01 "),
        ("integrator = \"dp45\"", "integrator = \"dop853\""),
        ("rtol = 1e-8", "rtol = 1e-6"),
        (
            "profile = { kind = \"bang_bang\", amplitude = 100.0, switch = 2.0, end = 4.0 }",
            "profile = { kind = \"switched\", amplitude = 80.0, switches = [1.0, 3.0], end = 4.5 }",
        ),
        ("max_torque = 100.0 ", "max_torque = 90.0 "),
        ("gain = 0.5 ", "gain = 2.0 "),
        ("name = \"beam1_left\"", "name = \"left\"\ngain = 0.7"),
        ("name = \"maneuver\"", "name = \"slew\""),
        ("enabled = true", "enabled = false"),
        (
            "theta_deg = [0.0, 0.0, 41.0]",
            "theta_deg = [0.0, 0.0, 30.0]",
        ),
        ("# N m, s, s", "# another comment"),
    ];
    for (from, to) in same {
        let m = edited(&text, from, to);
        assert_eq!(scene_key(&m), key, "{from} -> {to}: the key changed");
        assert_eq!(
            describe(&m),
            scene,
            "{from} -> {to}: the description changed"
        );
    }
    // What the code is built from: each edit changes the description, and so must the key.
    let other = [
        ("density = 2700.0", "density = 2701.0"),
        ("hinge_xi = 0.5 ", "hinge_xi = 0.4 "),
        (
            "shape_functions = [\"CF1\", \"CF2\", \"CF3\"]",
            "shape_functions = [\"CF1\", \"CF2\"]",
        ),
        ("at_xi = -0.25", "at_xi = -0.3"),
        ("at_xi = 0.0", "at_xi = 0.1"),
        ("axis = [0.0, 0.0, 1.0]", "axis = [0.0, 1.0, 0.0]"),
        (
            "initial = { theta = [0.0, 0.0, 3.141592653589793] }",
            "initial = { theta = [0.0, 0.1, 3.141592653589793] }",
        ),
        ("rtol = 1e-8", "rtol = 1e-8\ngeometric_stiffening = true"),
    ];
    for (from, to) in other {
        let m = edited(&text, from, to);
        assert_ne!(
            describe(&m),
            scene,
            "{from} -> {to}: the description stayed"
        );
        assert_ne!(scene_key(&m), key, "{from} -> {to}: the key stayed");
    }
}

/// The same on a scene with a prescribed root rotation: its profile is an input of the code
/// (another spin-up, from rest as the original, so that the initial rate the file derives from
/// the profile stays), the body it drives is not. A comment line above a body keeps both.
#[test]
fn a_prescribed_rotation_keeps_the_scene_with_another_profile() {
    let text = shipped("spin_up");
    let original = Model::from_str(&text, "models/spin_up.toml").unwrap();
    let prof = text
        .lines()
        .find(|l| l.starts_with("rotation ="))
        .expect("spin_up has a prescribed rotation")
        .to_string();
    let m = edited(
        &text,
        &prof,
        "rotation = { kind = \"spin_up\", rate = 4.0, duration = 9.0 }",
    );
    assert_eq!(scene_key(&m), scene_key(&original));
    assert_eq!(describe(&m), describe(&original));
    let m = edited(&text, "[[body]]", "# a new line\n[[body]]");
    assert_eq!(scene_key(&m), scene_key(&original));
}
