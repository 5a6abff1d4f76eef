//! Stepping a generated scene allocates nothing: a counting global allocator (per thread, so that
//! the test harness's own threads do not count) around its `rhs` in a loop and around an RK4
//! loop on preallocated fixed-size arrays; the same for the perturbed solution's rhs (both
//! first-order forms).

use flexmb::generated::three_beam;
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

    // RK4 on preallocated arrays: 1000 steps of 1 ms.
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        [0.0; three_beam::N_X],
        [0.0; three_beam::N_X],
        [0.0; three_beam::N_X],
        [0.0; three_beam::N_X],
        [0.0; three_beam::N_X],
    );
    let h = 1e-3;
    let before = allocations();
    for i in 0..1000 {
        let t = i as f64 * h;
        scene.rhs_inplace(t, &x, &mut k1).unwrap();
        for j in 0..x.len() {
            tmp[j] = x[j] + 0.5 * h * k1[j];
        }
        scene.rhs_inplace(t + 0.5 * h, &tmp, &mut k2).unwrap();
        for j in 0..x.len() {
            tmp[j] = x[j] + 0.5 * h * k2[j];
        }
        scene.rhs_inplace(t + 0.5 * h, &tmp, &mut k3).unwrap();
        for j in 0..x.len() {
            tmp[j] = x[j] + h * k3[j];
        }
        scene.rhs_inplace(t + h, &tmp, &mut k4).unwrap();
        for j in 0..x.len() {
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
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
    // The counter does count: one heap allocation is seen.
    let before = allocations();
    let v = vec![1.0f64; 8];
    assert!(allocations() > before && v.len() == 8);
}

/// `steps` RK4 steps of `h` from `x` through `Dynamics::rhs` on preallocated buffers, starting at
/// `t0`: the heap allocations they made.
fn rk4_allocations(d: &mut dyn Dynamics, x: &mut [f64], t0: f64, h: f64, steps: usize) -> usize {
    let n = x.len();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    let before = allocations();
    for i in 0..steps {
        let t = t0 + i as f64 * h;
        d.rhs(t, x, &mut k1).unwrap();
        for j in 0..n {
            tmp[j] = x[j] + 0.5 * h * k1[j];
        }
        d.rhs(t + 0.5 * h, &tmp, &mut k2).unwrap();
        for j in 0..n {
            tmp[j] = x[j] + 0.5 * h * k2[j];
        }
        d.rhs(t + 0.5 * h, &tmp, &mut k3).unwrap();
        for j in 0..n {
            tmp[j] = x[j] + h * k3[j];
        }
        d.rhs(t + h, &tmp, &mut k4).unwrap();
        for j in 0..n {
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    let n_alloc = allocations() - before;
    assert!(x.iter().all(|v| v.is_finite()));
    n_alloc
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
    let mut xn = nl.initial_state(&model).as_slice().to_vec();
    // Elastic rates, so that the sensors read something and the limit is reached.
    let n = xn.len();
    for (k, v) in xn[n - nl.layout.n_q_total()..].iter_mut().enumerate() {
        *v = 0.05 * (k as f64 + 1.0);
    }
    let form = |f: FirstOrderForm| Options {
        first_order: Some(f),
        ..Options::default()
    };
    let mut x1 = vec![0.01; lqr::N0_X + lqr::N1F_X];
    x1[..lqr::N0_X].fill(0.0);
    let mut x1p = vec![0.01; lqr::N0_X + lqr::N1P_X];
    x1p[..lqr::N0_X].fill(0.0);
    let mut scenes: Vec<(&str, Box<dyn Dynamics>, Vec<f64>)> = vec![
        (
            "perturbed LQR, free joint",
            Box::new(
                PerturbedScene::new(
                    &lqr::FIRST_ORDER_FREE_JOINT,
                    &model,
                    &form(FirstOrderForm::FreeJoint),
                )
                .unwrap(),
            ),
            x1,
        ),
        (
            "perturbed LQR, paper",
            Box::new(
                PerturbedScene::new(
                    &lqr::FIRST_ORDER_PAPER,
                    &model,
                    &form(FirstOrderForm::Paper),
                )
                .unwrap(),
            ),
            x1p,
        ),
    ];
    scenes.push((
        "nonlinear LQR",
        Box::new(NonlinearScene::new(&lqr::NONLINEAR, &model, &Options::default()).unwrap()),
        xn.clone(),
    ));
    scenes.push((
        "nonlinear DVF, force limit",
        Box::new(NonlinearScene::new(&three_beam::NONLINEAR, &dvf, &Options::default()).unwrap()),
        xn.clone(),
    ));
    scenes.push((
        "perturbed DVF, force limit",
        Box::new(
            PerturbedScene::new(
                &three_beam::FIRST_ORDER_PAPER,
                &dvf,
                &form(FirstOrderForm::Paper),
            )
            .unwrap(),
        ),
        vec![0.01; three_beam::N0_X + three_beam::N1P_X],
    ));
    for (what, mut scene, mut x) in scenes {
        scene.begin_segment(0.0, 2.0);
        let mut dx = vec![0.0; x.len()];
        let before = allocations();
        for i in 0..1000 {
            // Across the gain table (0 .. 10 s, 0.01 s apart).
            scene.rhs(0.01 * i as f64, &x, &mut dx).unwrap();
        }
        assert_eq!(allocations() - before, 0, "{what}: rhs allocated");
        assert_eq!(
            rk4_allocations(scene.as_mut(), &mut x, 0.5, 1e-4, 1000),
            0,
            "{what}: the RK4 steps allocated"
        );
    }
}
