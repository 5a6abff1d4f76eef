//! Golden file of the generator (as prost's `fixtures/`): the source generated from
//! `codegen/fixtures/two_link.toml` is committed as `codegen/fixtures/two_link.rs`; this test
//! regenerates it and compares. After an intended change of the generator, rewrite it with
//!
//! ```sh
//! FLEXMB_BLESS=1 cargo test --release -p flexmb-codegen --test golden
//! ```
//!
//! and review the diff. The committed file is compiled and checked against the generic path in
//! `golden_compiles.rs`, a test binary of its own, so that a golden file that no longer fits the
//! runtime fails there while this one can still rewrite it.
//! The test is skipped, with a message, only if no Python with the pinned CasADi can be
//! provisioned (CI provisions it: the build of the root package installs it).

use flexmb_codegen::{generate_model, CodegenError};
use std::path::{Path, PathBuf};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Where the build installs the pinned CasADi: `<target>/flexmb-python`.
fn python_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest().join("../target"))
        .join("flexmb-python")
}

#[test]
fn two_link_source_matches_the_golden_file() {
    let model = manifest().join("fixtures/two_link.toml");
    let golden = manifest().join("fixtures/two_link.rs");
    // A fresh cache: the generator really runs.
    let cache = std::env::temp_dir().join(format!("flexmb-golden-{}", std::process::id()));
    let result = generate_model(&model, "fixtures/two_link.toml", &cache, &python_dir());
    let _ = std::fs::remove_dir_all(&cache);
    let generated = match result {
        Ok(g) => g,
        Err(CodegenError::Python(e)) => {
            eprintln!(
                "SKIPPED two_link_source_matches_the_golden_file: no Python with CasADi: {e}"
            );
            return;
        }
        Err(e) => panic!("generation failed: {e}"),
    };
    assert!(!generated.cached);
    println!("two_link operations: {:?}", generated.operations);
    if std::env::var_os("FLEXMB_BLESS").is_some_and(|v| v == "1") {
        std::fs::write(&golden, &generated.source).unwrap();
        println!("FLEXMB_BLESS=1: rewrote {}", golden.display());
        return;
    }
    let expected = std::fs::read_to_string(&golden).unwrap_or_default();
    if expected != generated.source {
        let line = expected
            .lines()
            .zip(generated.source.lines())
            .position(|(a, b)| a != b)
            .map_or(
                expected
                    .lines()
                    .count()
                    .min(generated.source.lines().count()),
                |i| i,
            );
        panic!(
            "the generated source differs from {} from line {} on:\n  golden:    {:?}\n  generated: {:?}\n\
             if the change is intended, run `FLEXMB_BLESS=1 cargo test --release -p flexmb-codegen \
             --test golden` and review the diff",
            golden.display(),
            line + 1,
            expected.lines().nth(line).unwrap_or("<end>"),
            generated.source.lines().nth(line).unwrap_or("<end>")
        );
    }
}

/// Two models of one structure (the golden model and a copy with other masses, inertias and
/// hinge point) get the same scene part, which `build_all` compiles once for both, and differ
/// only in their own numbers (`ZERO_PARAMS`, `NONLINEAR_PARAMS`) and constants.
#[test]
fn models_of_one_structure_share_the_scene_part() {
    let dir = std::env::temp_dir().join(format!("flexmb-shared-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(manifest().join("fixtures/two_link.toml")).unwrap();
    let other = text
        .replace("mass = 10.0", "mass = 12.5")
        .replace("mass = 2.0", "mass = 1.7")
        .replace(
            "inertia_diag = [0.01, 0.1, 0.1]",
            "inertia_diag = [0.02, 0.13, 0.13]",
        )
        .replace("hinge = [1.0, 0.0, 0.0]", "hinge = [1.2, 0.0, 0.0]");
    assert_ne!(other, text);
    let (a, b) = (dir.join("a.toml"), dir.join("b.toml"));
    std::fs::write(&a, &text).unwrap();
    std::fs::write(&b, &other).unwrap();
    let cache = dir.join("cache");
    let gen = |p: &Path, rel: &str| generate_model(p, rel, &cache, &python_dir());
    let results = (gen(&a, "a.toml"), gen(&b, "b.toml"));
    let _ = std::fs::remove_dir_all(&dir);
    let (ga, gb) = match results {
        (Ok(ga), Ok(gb)) => (ga, gb),
        (Err(CodegenError::Python(e)), _) | (_, Err(CodegenError::Python(e))) => {
            eprintln!(
                "SKIPPED models_of_one_structure_share_the_scene_part: no Python with CasADi: {e}"
            );
            return;
        }
        (Err(e), _) | (_, Err(e)) => panic!("generation failed: {e}"),
    };
    assert_eq!(
        ga.scene_hash, gb.scene_hash,
        "one structure, one scene part"
    );
    assert_ne!(ga.own, gb.own, "each model has its own numbers");
    let params = |own: &str| {
        own.split("pub const NONLINEAR_PARAMS")
            .nth(1)
            .and_then(|r| r.split("= [").nth(1))
            .and_then(|r| r.split("];").next())
            .map(str::to_string)
    };
    assert!(params(&ga.own).is_some(), "{}", ga.own);
    assert_ne!(params(&ga.own), params(&gb.own));
}
