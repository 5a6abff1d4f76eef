//! The committed golden file `codegen/fixtures/two_link.rs` (see `golden.rs`) compiled against
//! the runtime and checked against the generic path: a golden file that no longer fits the
//! runtime fails here. Kept apart from `golden.rs` so that `FLEXMB_BLESS=1 cargo test --release
//! -p flexmb-codegen --test golden` can rewrite a fixture that no longer compiles.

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
