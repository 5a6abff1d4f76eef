//! Stepping a generated scene allocates nothing: a counting global allocator (per thread, so that
//! the test harness's own threads do not count) around its `rhs` in a loop and around an RK4
//! loop on preallocated fixed-size arrays; the same for the perturbed solution's rhs (both
//! first-order forms) and for its output (the totals written into one row); and with the LQR,
//! a force limit, or the output feedback (the observer's estimate in the scene's state).

use flexmb::generated::three_beam;
use flexmb_core::fixed_step::rk4_step;
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::first_order::FirstOrderForm;
use flexmb_runtime::generated::perturbed::PerturbedScene;
use flexmb_runtime::generated::NonlinearScene;
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::Options;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn stepping_a_generated_scene_does_not_allocate() {
    let model = Model::from_str(three_beam::MODEL_TEXT, three_beam::SOURCE).unwrap();
    let mut scene =
        NonlinearScene::new(&three_beam::NONLINEAR, &model, &Options::default()).unwrap();
    let nl = flexmb_runtime::nonlinear::Nonlinear::new(&model);
    let x0 = nl.initial_state(&model);
    let mut x = [0.0; three_beam::N_X];
    x.copy_from_slice(x0.as_slice());
    let mut dx = [0.0; three_beam::N_X];
    scene.begin_segment(0.0, 2.0);

    let before = allocations();
    for i in 0..1000 {
        scene.rhs(1e-3 * i as f64, &x, &mut dx).unwrap();
    }
    assert_eq!(allocations() - before, 0, "rhs allocated");

    // RK4 on fixed-size arrays (flexmb-core's, its work vectors on the stack): 1000 steps of 1 ms.
    let h = 1e-3;
    let mut f = |t: f64, x: &[f64; three_beam::N_X], dx: &mut [f64; three_beam::N_X]| {
        scene.rhs_inplace(t, x, dx)
    };
    let before = allocations();
    for i in 0..1000 {
        rk4_step(&mut f, i as f64 * h, &mut x, h).unwrap();
    }
    assert_eq!(allocations() - before, 0, "the RK4 loop allocated");
    assert!(x.iter().all(|v| v.is_finite()));
    // The perturbed solution (zero order, then the first-order function and its solve), both
    // first-order forms, control on.
    let opts = Options {
        control: Some(true),
        ..Options::default()
    };
    let mut free_joint = PerturbedScene::new(
        &three_beam::FIRST_ORDER_FREE_JOINT,
        &model,
        &Options {
            first_order: Some(FirstOrderForm::FreeJoint),
            ..opts.clone()
        },
    )
    .unwrap();
    let mut paper = PerturbedScene::new(
        &three_beam::FIRST_ORDER_PAPER,
        &model,
        &Options {
            first_order: Some(FirstOrderForm::Paper),
            ..opts
        },
    )
    .unwrap();
    let mut x0 = [0.0; three_beam::N0_X];
    x0[three_beam::N0_POS + 5] = 0.3;
    let (mut d0, mut x1f, mut d1f) = (
        [0.0; three_beam::N0_X],
        [0.01; three_beam::N1F_X],
        [0.0; three_beam::N1F_X],
    );
    let (mut x1p, mut d1p) = ([0.01; three_beam::N1P_X], [0.0; three_beam::N1P_X]);
    free_joint.begin_segment(0.0, 2.0);
    paper.begin_segment(0.0, 2.0);
    let before = allocations();
    for i in 0..1000 {
        let t = 1e-3 * i as f64;
        free_joint
            .rhs_split(t, &x0, &x1f, &mut d0, &mut d1f)
            .unwrap();
        paper.rhs_split(t, &x0, &x1p, &mut d0, &mut d1p).unwrap();
        // Euler steps so that the states change.
        for (x, d) in x1f.iter_mut().zip(&d1f) {
            *x += 1e-6 * d;
        }
        for (x, d) in x1p.iter_mut().zip(&d1p) {
            *x += 1e-6 * d;
        }
        for (x, d) in x0.iter_mut().zip(&d0) {
            *x += 1e-6 * d;
        }
    }
    assert_eq!(allocations() - before, 0, "the perturbed rhs allocated");
    assert!(x1f.iter().chain(&x1p).all(|v| v.is_finite()));
    // The same through the Dynamics interface, on the whole state [x0; x1].
    let mut z = vec![0.0; three_beam::N0_X + three_beam::N1F_X];
    z[three_beam::N0_X..].copy_from_slice(&x1f);
    let mut dz = vec![0.0; z.len()];
    let before = allocations();
    for i in 0..1000 {
        free_joint.rhs(1e-3 * i as f64, &z, &mut dz).unwrap();
    }
    assert_eq!(
        allocations() - before,
        0,
        "the perturbed Dynamics::rhs allocated"
    );
    // The output of the generated perturbed path: the totals of every body into one row.
    let fo = flexmb_runtime::first_order::FirstOrder::new(&model, FirstOrderForm::Paper);
    let mut totals = flexmb_runtime::first_order::Totals::new(&fo);
    let mut zp = vec![0.0; three_beam::N0_X + three_beam::N1P_X];
    zp[..three_beam::N0_X].copy_from_slice(&x0);
    zp[three_beam::N0_X..].copy_from_slice(&x1p);
    let mut row = vec![0.0; totals.width()];
    let before = allocations();
    for i in 0..1000 {
        zp[three_beam::N0_X] = 1e-3 * i as f64;
        totals.write(&zp, &mut row);
    }
    assert_eq!(allocations() - before, 0, "the output totals allocated");
    assert!(row.iter().all(|v| v.is_finite()));
    // The counter does count: one heap allocation is seen.
    let before = allocations();
    #[allow(clippy::useless_vec)] // the heap allocation is the point
    let v = vec![1.0f64; 8];
    assert!(allocations() > before && v.len() == 8);
}

/// No heap allocation in 1000 `rhs` calls of `scene` at `x` across the LQR's gain table
/// (0 .. 10 s) nor in 1000 RK4 steps of 0.1 ms from it (`flexmb_core`'s fixed-array RK4).
fn assert_no_allocation<const N: usize>(what: &str, scene: &mut dyn Dynamics, mut x: [f64; N]) {
    scene.begin_segment(0.0, 2.0);
    let mut dx = [0.0; N];
    let before = allocations();
    for i in 0..1000 {
        scene.rhs(0.01 * i as f64, &x, &mut dx).unwrap();
    }
    assert_eq!(allocations() - before, 0, "{what}: rhs allocated");
    let mut f = |t: f64, x: &[f64; N], dx: &mut [f64; N]| scene.rhs(t, x, dx);
    let before = allocations();
    for i in 0..1000 {
        rk4_step(&mut f, 0.5 + 1e-4 * i as f64, &mut x, 1e-4).unwrap();
    }
    assert_eq!(allocations() - before, 0, "{what}: the RK4 steps allocated");
    assert!(x.iter().all(|v| v.is_finite()));
}

#[test]
fn the_lqr_and_a_force_limit_do_not_allocate_on_the_generated_path() {
    // models/control/three_beam_lqr.toml: the time-varying LQR with feedforward (its gain table
    // interpolated into the scene's fixed buffers) saturated at 1 N, on the perturbed solution
    // (both forms) and the nonlinear one; then the three-beam direct velocity feedback with a
    // force limit. Building a scene designs the law (allocating); stepping it must not.
    use flexmb::generated::three_beam_lqr as lqr;
    let model = Model::from_str(lqr::MODEL_TEXT, lqr::SOURCE).unwrap();
    assert!(model.force_limit.is_some());
    let mut dvf = Model::from_str(three_beam::MODEL_TEXT, three_beam::SOURCE).unwrap();
    dvf.force_limit = Some(0.01);
    let nl = flexmb_runtime::nonlinear::Nonlinear::new(&model);
    let mut xn = [0.0; lqr::N_X];
    xn.copy_from_slice(nl.initial_state(&model).as_slice());
    // Elastic rates, so that the sensors read something and the limit is reached.
    for (k, v) in xn[lqr::N_X - lqr::N_Q..].iter_mut().enumerate() {
        *v = 0.05 * (k as f64 + 1.0);
    }
    let form = |f: FirstOrderForm| Options {
        first_order: Some(f),
        ..Options::default()
    };
    // Perturbed states: the zero-order part at rest, every first-order entry 0.01.
    let perturbed = |n0: usize| move |i: usize| if i < n0 { 0.0 } else { 0.01 };
    assert_no_allocation::<{ lqr::N0_X + lqr::N1F_X }>(
        "perturbed LQR, free joint",
        &mut PerturbedScene::new(
            &lqr::FIRST_ORDER_FREE_JOINT,
            &model,
            &form(FirstOrderForm::FreeJoint),
        )
        .unwrap(),
        std::array::from_fn(perturbed(lqr::N0_X)),
    );
    assert_no_allocation::<{ lqr::N0_X + lqr::N1P_X }>(
        "perturbed LQR, paper",
        &mut PerturbedScene::new(
            &lqr::FIRST_ORDER_PAPER,
            &model,
            &form(FirstOrderForm::Paper),
        )
        .unwrap(),
        std::array::from_fn(perturbed(lqr::N0_X)),
    );
    assert_no_allocation(
        "nonlinear LQR",
        &mut NonlinearScene::new(&lqr::NONLINEAR, &model, &Options::default()).unwrap(),
        xn,
    );
    assert_no_allocation(
        "nonlinear DVF, force limit",
        &mut NonlinearScene::new(&three_beam::NONLINEAR, &dvf, &Options::default()).unwrap(),
        xn,
    );
    assert_no_allocation::<{ three_beam::N0_X + three_beam::N1P_X }>(
        "perturbed DVF, force limit",
        &mut PerturbedScene::new(
            &three_beam::FIRST_ORDER_PAPER,
            &dvf,
            &form(FirstOrderForm::Paper),
        )
        .unwrap(),
        std::array::from_fn(perturbed(three_beam::N0_X)),
    );
}

#[test]
fn the_observer_law_does_not_allocate_on_the_generated_path() {
    // models/control/three_beam_observer.toml: the LQR on a Kalman-Bucy estimate
    // (`observer::OutputFeedback`), whose state the scenes carry after theirs, `[plant; x^]`
    // (`x^` the first-order state of the design's form: the paper's for the nonlinear solution,
    // the model's). Over 0.3 s (a short design); stepping must not allocate: the law's
    // `forces_with_state` and `state_rhs` sum in place.
    use flexmb::generated::three_beam_observer as obs;
    let mut model = Model::from_str(obs::MODEL_TEXT, obs::SOURCE).unwrap();
    model.simulation.t_end = 0.3;
    assert!(model.lqr.as_ref().is_some_and(|l| l.observer.is_some()));
    let form = |f: FirstOrderForm| Options {
        first_order: Some(f),
        ..Options::default()
    };
    let nl = flexmb_runtime::nonlinear::Nonlinear::new(&model);
    let mut xn = [0.0; obs::N_X + obs::N1P_X];
    xn[..obs::N_X].copy_from_slice(nl.initial_state(&model).as_slice());
    for v in xn[obs::N_X - obs::N_Q..].iter_mut() {
        *v = 0.01;
    }
    let perturbed = |n0: usize| move |i: usize| if i < n0 { 0.0 } else { 0.01 };
    let mut fj = PerturbedScene::new(
        &obs::FIRST_ORDER_FREE_JOINT,
        &model,
        &form(FirstOrderForm::FreeJoint),
    )
    .unwrap();
    assert_eq!(fj.dim(), obs::N0_X + 2 * obs::N1F_X);
    assert_no_allocation::<{ obs::N0_X + 2 * obs::N1F_X }>(
        "perturbed output feedback, free joint",
        &mut fj,
        std::array::from_fn(perturbed(obs::N0_X)),
    );
    assert_no_allocation::<{ obs::N0_X + 2 * obs::N1P_X }>(
        "perturbed output feedback, paper",
        &mut PerturbedScene::new(
            &obs::FIRST_ORDER_PAPER,
            &model,
            &form(FirstOrderForm::Paper),
        )
        .unwrap(),
        std::array::from_fn(perturbed(obs::N0_X)),
    );
    assert_no_allocation(
        "nonlinear output feedback",
        &mut NonlinearScene::new(&obs::NONLINEAR, &model, &Options::default()).unwrap(),
        xn,
    );
}

/// What the FMU's `fmi2DoStep` and the Python stepper run: `FixedStepper` over the generated
/// scene of each solution, built as they build it (`request::rk4_stepper`, the model with
/// inputs), advanced over communication steps with the inputs set between them, across the
/// torque switch at 2 s.
#[test]
fn the_fixed_stepper_with_inputs_does_not_allocate() {
    use flexmb::request::{rk4_stepper, Names, Request, Stepping};
    use flexmb_runtime::solution::SolutionKind;
    let model = Model::from_str(three_beam::MODEL_TEXT, three_beam::SOURCE).unwrap();
    for kind in [
        SolutionKind::Zero,
        SolutionKind::Perturbed,
        SolutionKind::Nonlinear,
    ] {
        let Stepping {
            resolved,
            mut stepper,
            inputs,
            ..
        } = rk4_stepper(
            &model,
            three_beam::MODEL_TEXT,
            &Request::new(kind),
            1e-3,
            Names::Keys,
        )
        .unwrap();
        assert!(resolved.on_generated(), "{kind:?}");
        stepper.advance_to(1.9).unwrap();
        let before = allocations();
        for k in 1..=20 {
            inputs.set_torque(0, 10.0 * k as f64);
            inputs.set_force(k % 6, 2.0);
            stepper.advance_to(1.9 + 0.01 * k as f64).unwrap();
        }
        assert_eq!(allocations() - before, 0, "{kind:?}: the stepper allocated");
        assert!(stepper.t() > 2.0 && stepper.state().iter().all(|v| v.is_finite()));
    }
}
