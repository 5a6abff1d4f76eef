//! Gravity and structural damping against independent references: a cantilever's sag under its
//! own weight (Euler-Bernoulli's `w l^4 / 8 E I`), a pendulum's period (small amplitude and the
//! elliptic integral of a large one), the equivalence principle (a free scene in a uniform
//! field moves as without it, its origin falling at `g t^2 / 2`), and the energy balance with
//! gravity's potential, the inputs' power and the damping's loss.

mod common;

use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::{BodyKind, FirstOrderForm, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::output::BodySnapshot;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use nalgebra::Vector3;
use std::f64::consts::PI;

fn shipped(name: &str) -> Model {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn parse(text: &str) -> Model {
    Model::from_str(text, "gravity_test.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The snapshots of `kind` (first-order form `form`) of `m` on the output grid.
fn run(
    m: &Model,
    kind: SolutionKind,
    form: FirstOrderForm,
    t_end: f64,
    step: f64,
) -> (Vec<f64>, Vec<Vec<BodySnapshot>>) {
    let opts = Options {
        first_order: Some(form),
        ..Options::default()
    };
    let mut sol = Solution::try_new(m, kind, &opts).unwrap_or_else(|e| panic!("{e}"));
    let grid = output_grid(t_end, step);
    let mut out = Vec::new();
    let observer = &sol.observer;
    integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        &grid,
        &Settings::new(IntegratorKind::Dop853, 1e-11, 1e-13, 0.0),
        &mut |_, x| {
            out.push(observer.snapshot(x));
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (grid, out)
}

/// A 2 m aluminium cantilever along x, clamped at the ground, bending in y under
/// `gravity = [0, -9.81, 0]`, its modes damped at `zeta`, with `functions` clamped-free
/// functions.
fn cantilever(functions: usize, zeta: f64) -> Model {
    let f: Vec<String> = (1..=functions).map(|k| format!("\"CF{k}\"")).collect();
    parse(&format!(
        r#"
[simulation]
t_end = 20.0
output_step = 0.1
gravity = [0.0, -9.81, 0.0]
[[body]]
name = "boom"
kind = "beam"
fixed = true
length = 2.0
diameter = 0.05
density = 2700.0
youngs_modulus = 70e9
shape_functions = [{}]
damping_ratio = {zeta}
"#,
        f.join(", ")
    ))
}

#[test]
fn a_damped_cantilever_settles_at_the_sag_of_beam_theory() {
    // Euler-Bernoulli: a uniform load w = rho A g on a cantilever bends its tip by
    // w l^4 / (8 E I). The Ritz solution of clamped-free modes approaches it from below.
    let m = cantilever(4, 0.7);
    let BodyKind::Beam(b) = &m.bodies[0].kind else {
        unreachable!()
    };
    let w = b.density * b.area * 9.81;
    let exact = -w * b.length.powi(4) / (8.0 * b.youngs_modulus * b.iz);
    let mut sags = Vec::new();
    for (kind, form) in [
        (SolutionKind::Nonlinear, FirstOrderForm::FreeJoint),
        (SolutionKind::Perturbed, FirstOrderForm::Paper),
        (SolutionKind::Perturbed, FirstOrderForm::FreeJoint),
    ] {
        let (_, snaps) = run(&m, kind, form, 20.0, 0.1);
        let end = &snaps[snaps.len() - 1][0];
        let sag = end.tip.y;
        let rel = (sag - exact).abs() / exact.abs();
        println!(
            "{kind:?} ({form:?}): tip {sag:.6e} m against w l^4 / 8EI = {exact:.6e} m ({rel:.1e}); \
             |p| at the end {:.1e} m/s",
            end.p.iter().fold(0.0f64, |a, v| a.max(v.abs()))
        );
        assert!(rel < 2e-3, "{kind:?}: {sag} vs {exact}");
        sags.push(sag);
    }
    // The three solutions agree: the clamped beam at rest is the linear problem itself.
    for s in &sags[1..] {
        assert!((s - sags[0]).abs() < 1e-9 * exact.abs(), "{sags:?}");
    }
    // And the Ritz sag converges to beam theory as functions are added.
    let err = |n: usize| {
        let (_, snaps) = run(
            &cantilever(n, 0.7),
            SolutionKind::Nonlinear,
            FirstOrderForm::Paper,
            20.0,
            1.0,
        );
        (snaps[snaps.len() - 1][0].tip.y - exact).abs()
    };
    let (e1, e2, e6) = (err(1), err(2), err(6));
    println!("sag error with 1, 2, 6 functions: {e1:.2e}, {e2:.2e}, {e6:.2e} m");
    assert!(e6 < e2 && e2 < e1, "{e1} {e2} {e6}");
}

/// A rigid pendulum: a fixed base and a bob on a free hinge at the base's origin, its centre of
/// mass `d` along its x axis, hanging in `gravity = [0, -g, 0]`, started `theta0` from the
/// downward vertical.
fn pendulum(theta0: f64) -> (Model, f64) {
    let (mass, d, izz, g): (f64, f64, f64, f64) = (3.0, 0.8, 0.05, 9.81);
    let m = parse(&format!(
        r#"
[simulation]
t_end = 10.0
output_step = 0.001
gravity = [0.0, -{g}, 0.0]
[[body]]
name = "base"
kind = "rigid"
fixed = true
mass = 1.0
inertia_diag = [1.0, 1.0, 1.0]
[[body]]
name = "bob"
kind = "rigid"
parent = "base"
hinge = [0.0, 0.0, 0.0]
mass = {mass}
center_of_mass = [{d}, 0.0, 0.0]
inertia_diag = [0.01, {izz}, {izz}]
initial = {{ theta = [0.0, 0.0, {}] }}
"#,
        -PI / 2.0 + theta0
    ));
    let j = izz + mass * d * d;
    (m, (mass * g * d / j).sqrt())
}

/// The complete elliptic integral of the first kind `K(k)` by the arithmetic-geometric mean.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0, (1.0 - k * k).sqrt());
    while (a - b).abs() > 1e-16 * a {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    PI / (2.0 * a)
}

/// The mean period of the swing in `snaps`: the times the bob passes the downward vertical.
fn period(grid: &[f64], snaps: &[Vec<BodySnapshot>]) -> f64 {
    let angle: Vec<f64> = snaps.iter().map(|s| s[1].theta.z + PI / 2.0).collect();
    let mut crossings = Vec::new();
    for i in 1..angle.len() {
        let (a, b) = (angle[i - 1], angle[i]);
        if a.signum() != b.signum() {
            crossings.push(grid[i - 1] + (grid[i] - grid[i - 1]) * a / (a - b));
        }
    }
    let n = crossings.len();
    assert!(n >= 5, "{n} crossings");
    2.0 * (crossings[n - 1] - crossings[0]) / (n - 1) as f64
}

#[test]
fn a_pendulum_swings_at_its_closed_form_period() {
    for theta0 in [0.01, 2.0] {
        let (m, w0) = pendulum(theta0);
        let exact = 4.0 / w0 * elliptic_k((theta0 / 2.0).sin());
        for kind in [SolutionKind::Zero, SolutionKind::Nonlinear] {
            let (grid, snaps) = run(&m, kind, FirstOrderForm::Paper, 10.0, 0.001);
            let p = period(&grid, &snaps);
            let rel = (p - exact).abs() / exact;
            println!(
                "pendulum at {theta0} rad, {kind:?}: period {p:.9} s against {exact:.9} s ({rel:.1e}); \
                 small-amplitude 2 pi / w0 = {:.6} s",
                2.0 * PI / w0
            );
            assert!(rel < 1e-7, "{theta0} {kind:?}: {p} vs {exact}");
        }
    }
}

/// `m` with gravity `g` and damping on every beam's modes (0.01, 0.02, ... by mode).
fn with_gravity(mut m: Model, g: Vector3<f64>, damped: bool) -> Model {
    m.simulation.gravity = g;
    if damped {
        for b in &mut m.bodies {
            if let BodyKind::Beam(beam) = &mut b.kind {
                beam.damping_ratio = (0..beam.n_q()).map(|k| 0.01 * (k + 1) as f64).collect();
            }
        }
    }
    m
}

#[test]
fn a_free_scene_in_uniform_gravity_falls_as_one_and_deforms_as_without_it() {
    // The equivalence principle: in a uniform field, a free scene's motion relative to a
    // falling frame is the field-free motion. Every body's attitude and elastic coordinates
    // are the same; every position is shifted by g t^2 / 2.
    let base = shipped("three_beam");
    let g = Vector3::new(0.3, -0.7, 0.0);
    let falling = with_gravity(base.clone(), g, false);
    for (kind, form) in [
        (SolutionKind::Zero, FirstOrderForm::Paper),
        (SolutionKind::Perturbed, FirstOrderForm::Paper),
        (SolutionKind::Perturbed, FirstOrderForm::FreeJoint),
        (SolutionKind::Nonlinear, FirstOrderForm::Paper),
    ] {
        let (grid, a) = run(&base, kind, form, 3.0, 0.1);
        let (_, b) = run(&falling, kind, form, 3.0, 0.1);
        let (mut dq, mut dth, mut dr, mut qmax): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        for ((t, sa), sb) in grid.iter().zip(&a).zip(&b) {
            for (x, y) in sa.iter().zip(sb) {
                dth = dth.max((x.theta - y.theta).amax());
                let fall = g * (0.5 * t * t);
                dr = dr.max((y.r - x.r - fall).amax());
                for (u, v) in x.q.iter().zip(&y.q) {
                    dq = dq.max((u - v).abs());
                    qmax = qmax.max(u.abs());
                }
            }
        }
        println!("{kind:?} ({form:?}): |d theta| {dth:.1e} rad, |d R - g t^2/2| {dr:.1e} m, |d q| {dq:.1e} m (|q| up to {qmax:.2e} m)");
        assert!(
            dth < 1e-9 && dr < 1e-8 && dq < 1e-8 * qmax.max(1e-3),
            "{kind:?}"
        );
    }
}

#[test]
fn under_gravity_energy_changes_at_the_inputs_power_less_the_damping() {
    // The three-beam scene clamped at its centre, its outer beams swinging on their free hinges
    // in a weak in-plane field, with the feedback on and the beams damped: the kinetic, strain
    // and gravity energy change at the actuators' power less the damping power.
    let mut m = with_gravity(shipped("three_beam"), Vector3::new(0.02, -0.05, 0.0), true);
    m.bodies[0].fixed = true;
    m.torquers.clear();
    let b2 = m.body_index("beam2").unwrap();
    m.bodies[b2].initial.q = vec![0.2, -0.05, 0.01];
    let nl = Nonlinear::new(&m);
    let ys = common::states_with_work(&nl, nl.initial_state(&m).as_slice(), 20.0);
    let n = nl.dim();
    let e = |x: &[f64]| {
        let (t, u) = nl.energy(x);
        t + u + nl.gravity_energy(x)
    };
    let e0 = e(&ys[0][..n]);
    let (mut worst, mut swing, mut work): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for y in &ys {
        worst = worst.max((e(&y[..n]) - e0 - y[n]).abs());
        swing = swing.max((nl.gravity_energy(&y[..n]) - nl.gravity_energy(&ys[0][..n])).abs());
        work = work.max(y[n].abs());
    }
    println!("under gravity: max |E - E0 - int (P - D) dt| = {worst:.2e} J; gravity's energy moves by up to {swing:.3} J, the inputs and damping by {work:.3} J");
    assert!(swing > 1e-2 && work > 1e-3, "{swing} {work}");
    assert!(worst < 1e-8 * (e0.abs() + swing), "{worst}");
}
