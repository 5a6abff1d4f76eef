//! Golden file of the generator (as prost's `fixtures/`): the source generated from
//! `codegen/fixtures/two_link.toml` is committed as `codegen/fixtures/two_link.rs`; this test
//! regenerates it and compares. After an intended change of the generator, rewrite it with
//!
//! ```sh
//! FLEXMB_BLESS=1 cargo test --release -p flexmb-codegen --test golden
//! ```
//!
//! and review the diff. The committed file is also compiled here (module `two_link`) and
//! checked against the generic path, so a golden file that no longer fits the runtime fails.
//! The test is skipped, with a message, only if no Python with the pinned CasADi can be
//! provisioned (CI provisions it: the build of the root package installs it).

use flexmb_codegen::{generate_model, CodegenError};
use std::path::{Path, PathBuf};

#[allow(
    clippy::all,
    clippy::pedantic,
    unused_variables,
    non_snake_case,
    dead_code
)]
mod two_link {
    include!("../fixtures/two_link.rs");
}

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

#[test]
fn golden_two_link_is_pruned_and_agrees_with_the_generic_path() {
    use flexmb_runtime::dynamics::Dynamics;
    use flexmb_runtime::model::Model;
    use flexmb_runtime::solution::{Options, Solution, SolutionKind};
    // No torquer, no actuator: no torque or gain input. Planar: no out-of-plane velocity.
    assert_eq!((two_link::N_TAU, two_link::N_ACT), (0, 0));
    assert_eq!(two_link::N_FREE, two_link::N_POS - 5);
    assert_eq!(two_link::N0_FREE, two_link::N0_POS - 5);
    let model = Model::from_str(two_link::MODEL_TEXT, two_link::SOURCE).unwrap();
    for (spec, kind) in [
        (&two_link::NONLINEAR, SolutionKind::Nonlinear),
        (&two_link::ZERO, SolutionKind::Zero),
    ] {
        let sol = Solution::new(&model, kind, &Options::default());
        let mut generic = sol.dynamics;
        let mut gen = flexmb_runtime::generated::Scene::new(spec, &model, &Options::default())
            .map(|s| Box::new(s) as Box<dyn Dynamics>)
            .unwrap();
        // A planar state away from the start.
        let mut x = sol.x0.as_slice().to_vec();
        let np = x.len() / 2;
        x[0] = 0.3;
        x[5] = 0.7;
        x[8] = -0.4;
        x[np] = 0.2;
        x[np + 1] = -0.1;
        x[np + 5] = 0.5;
        x[np + 8] = -0.9;
        let (mut a, mut b) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        generic.rhs(0.0, &x, &mut a).unwrap();
        gen.rhs(0.0, &x, &mut b).unwrap();
        let scale = a.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        let e = a
            .iter()
            .zip(&b)
            .fold(0.0f64, |m, (u, v)| m.max((u - v).abs()))
            / scale;
        assert!(e < 1e-12, "{kind:?}: {e:.2e}");
    }
}
