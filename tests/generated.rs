//! The generated path against the generic reference, on every shipped model: the projected
//! system (18)-(28) and the kinematic rows (19) at random states, the solved right-hand sides of
//! the nonlinear and the zero-order (eq. 57) solutions, and a three-beam trajectory; and what the
//! generator pruned for each scene (operation counts, inputs, held states).

use flexmb::generated::{NONLINEAR, ZERO};
use flexmb_runtime::control::Feedback;
use flexmb_runtime::dynamics::Dynamics;
use flexmb_runtime::generated::PRESCRIBED_VELOCITY;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::{ControlLaw, Model, Profile};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use nalgebra::{DMatrix, DVector};

mod common;
use common::{has_observer, model_of, rel_inf, stream, trajectory_difference};

/// A deterministic pseudo-random state of `n_pos` positions (the first `3 + 3 n_bodies` rigid)
/// and as many velocities: angles with |theta_2| < 1 rad (away from the singularity of eq. 81),
/// elastic coordinates of a few cm, rates of order 1.
fn random_state_of(np: usize, n_bodies: usize, seed: u64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..2 * np)
        .map(|i| {
            let j = i % np;
            let r = rnd();
            if j < 3 {
                r * 5.0
            } else if j < 3 + 3 * n_bodies {
                if i < np {
                    r * 1.0
                } else {
                    r * 0.5
                }
            } else {
                r * 0.05
            }
        })
        .collect()
}

/// The state entries a scene holds at zero (the generated code does not read them): the locked
/// velocities but a prescribed rate (held at its given value, read) and, for a planar scene,
/// every body's out-of-plane positions `R_1z`, `theta_1`, `theta_2`.
fn held(model: &Model, np: usize, locked: &[usize]) -> Vec<usize> {
    let prescribed = model.prescribed.as_ref().map(|_| PRESCRIBED_VELOCITY);
    let mut h: Vec<usize> = (locked.iter())
        .filter(|&&i| Some(i) != prescribed)
        .map(|&i| np + i)
        .collect();
    if model.is_planar() {
        h.push(2);
        for s in 0..model.bodies.len() {
            h.extend([3 + 3 * s, 4 + 3 * s]);
        }
    }
    h.sort_unstable();
    h
}

/// A random state on the scene's manifold: the held entries at zero.
fn random_scene_state(model: &Model, np: usize, locked: &[usize], seed: u64) -> Vec<f64> {
    let mut x = random_state_of(np, model.bodies.len(), seed);
    for i in held(model, np, locked) {
        x[i] = 0.0;
    }
    x
}

/// The data files beside the model file `path` (a modal body's JSON) copied into `dir`, so that a
/// copy of the model written there reads them.
fn copy_data_files(path: &std::path::Path, dir: &std::path::Path) {
    for e in std::fs::read_dir(path.parent().unwrap()).unwrap().flatten() {
        if e.path().extension().is_some_and(|x| x == "json") {
            std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
        }
    }
}

/// `models/*.toml` and `models/*/*.toml` (the generator reads one level of folders).
fn shipped_model_files() -> Vec<std::path::PathBuf> {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/models"));
    let entries = |d: &std::path::Path| -> Vec<std::path::PathBuf> {
        std::fs::read_dir(d)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect()
    };
    let mut files = Vec::new();
    for p in entries(dir) {
        if p.is_dir() {
            files.extend(entries(&p));
        } else {
            files.push(p);
        }
    }
    files.retain(|p| p.extension().is_some_and(|x| x == "toml"));
    files
}

#[test]
fn every_shipped_model_has_generated_code() {
    let files = shipped_model_files();
    assert!(
        files
            .iter()
            .any(|p| p.ends_with("control/three_beam_lqr.toml")),
        "models/control/ is expanded too"
    );
    let mut names: Vec<String> = files
        .into_iter()
        .map(|p| Model::from_file(p).unwrap())
        .map(|m| m.name)
        .collect();
    names.sort();
    let mut generated: Vec<String> = NONLINEAR.iter().map(|f| f.name().to_string()).collect();
    generated.sort();
    assert_eq!(names, generated);
    for f in NONLINEAR {
        println!("{}: {} arithmetic operations", f.name(), f.operations());
    }
}

#[test]
fn projected_system_matches_generic_at_random_states() {
    for f in NONLINEAR {
        let model = model_of(*f);
        let nl = Nonlinear::new(&model);
        let fb = Feedback::from_model(&model);
        let on = fb.enabled && fb.law == ControlLaw::DirectVelocityFeedback;
        let free = f.free();
        let np = nl.layout.n_pos();
        for seed in 0..20 {
            let t = 0.37 * seed as f64;
            let x = random_scene_state(&model, np, &nl.locked, seed);
            // The torques, then a prescribed rotation's acceleration (the generated `tau`).
            let tau: Vec<f64> = (nl.torquers.iter())
                .map(|(_, p)| nl.torque_value(p, t))
                .chain(nl.held_accelerations(t).iter().map(|&(_, a)| a))
                .collect();
            let mut dx = vec![0.0; x.len()];
            let (a, b) = nl.assemble(t, &x, &mut dx).unwrap();
            // The generated sensors against the generic ones; the generic law's forces (the
            // model's DVF, saturated at its force limit, if any) as the generated inputs.
            let sensors = f.sensors(&x);
            let ey = rel_inf(&sensors, &nl.velocity_sensors(&x));
            assert!(ey < 1e-12, "{} seed {seed}: sensors {ey:.2e}", f.name());
            assert_eq!(sensors.len(), model.actuators.len());
            let force = nl.actuator_forces(t, &x);
            if on && seed == 0 && !force.is_empty() {
                assert!(force.iter().any(|&u| u != 0.0), "{}: forces act", f.name());
            }
            let (kin, mass, rhs) = f.evaluate(&x, &tau, &force);
            let tri: Vec<f64> = (0..free.len())
                .flat_map(|i| (0..=i).map(move |j| (i, j)))
                .map(|(i, j)| a[(free[i], free[j])])
                .collect();
            let bf: Vec<f64> = free.iter().map(|&i| b[i]).collect();
            let (ek, em, er) = (
                rel_inf(&kin, &dx[..np]),
                rel_inf(&mass, &tri),
                rel_inf(&rhs, &bf),
            );
            assert!(
                ek < 1e-12 && em < 1e-12 && er < 1e-12,
                "{} seed {seed}: kinematic rows {ek:.2e}, mass {em:.2e}, rhs {er:.2e}",
                f.name()
            );
            // The locked velocities are exactly those the generic model holds.
            let locked: Vec<usize> = (0..np).filter(|i| !free.contains(i)).collect();
            assert_eq!(locked, nl.locked);
        }
    }
}

#[test]
fn solved_rhs_matches_generic_at_random_states() {
    for f in NONLINEAR.iter().filter(|f| !has_observer(**f)) {
        let model = model_of(*f);
        for control in [true, false] {
            let opts = Options {
                control: Some(control),
                torque_scale: 1.5,
                ..Options::default()
            };
            let sol = flexmb_runtime::solution::Solution::new(
                &model,
                flexmb_runtime::solution::SolutionKind::Nonlinear,
                &opts,
            );
            let mut generic = sol.dynamics;
            let mut gen = f.dynamics(&model, &opts).unwrap();
            assert_eq!(gen.dim(), generic.dim());
            let nl = Nonlinear::new(&model);
            for seed in 100..110 {
                let t = 0.29 * (seed - 100) as f64;
                let x = random_scene_state(&model, nl.layout.n_pos(), &nl.locked, seed);
                let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                generic.rhs(t, &x, &mut d1).unwrap();
                gen.rhs(t, &x, &mut d2).unwrap();
                // The solve adds the mass matrix's conditioning to the 1e-12 of the system.
                let e = rel_inf(&d2, &d1);
                assert!(
                    e < 1e-9,
                    "{} seed {seed} control {control}: {e:.2e}",
                    f.name()
                );
            }
        }
    }
}

/// The three-beam nonlinear trajectory over 1 s on both paths (dp45, rtol 1e-9), with the
/// torque profile of `model`: the largest relative difference; asserts that the state moved.
fn three_beam_difference(model: &Model) -> f64 {
    let f = flexmb::generated::find("three_beam").expect("three_beam is shipped");
    let opts = Options::default();
    let sol = flexmb_runtime::solution::Solution::new(
        model,
        flexmb_runtime::solution::SolutionKind::Nonlinear,
        &opts,
    );
    let mut generic = sol.dynamics;
    let mut gen = f.dynamics(model, &opts).unwrap();
    let settings = Settings::new(IntegratorKind::Dp45, 1e-9, 1e-11, 0.01);
    let grid: Vec<f64> = (0..=50).map(|i| i as f64 * 0.02).collect();
    let (worst, a, sa, sb) = trajectory_difference(
        generic.as_mut(),
        gen.as_mut(),
        sol.x0.as_slice(),
        &grid,
        &settings,
    );
    println!(
        "three_beam 1 s, {:?}: max difference {worst:.2e}; steps {} vs {}",
        model.torquers[0].profile, sa.steps, sb.steps
    );
    // The state moved (the maneuver torque acts from t = 0).
    assert!(a
        .last()
        .unwrap()
        .iter()
        .zip(&a[0])
        .any(|(u, v)| (u - v).abs() > 1e-3));
    worst
}

#[test]
fn three_beam_trajectory_matches_generic_to_the_tolerance() {
    let f = flexmb::generated::find("three_beam").expect("three_beam is shipped");
    let worst = three_beam_difference(&model_of(f));
    assert!(worst < 1e-7, "trajectories differ by {worst:.2e}");
}

/// The profile kinds of `flexmb design` (switched, versine_switched) drive the generated scene
/// as they drive the generic one (profiles are evaluated in Rust, outside the generated code).
#[test]
fn designed_profile_kinds_run_on_the_generated_path() {
    let f = flexmb::generated::find("three_beam").expect("three_beam is shipped");
    let mut model = model_of(f);
    for p in [
        Profile::Switched {
            amplitude: -100.0,
            switches: vec![0.3, 0.7],
            end: 0.9,
        },
        Profile::VersineSwitched {
            amplitude: 120.0,
            switches: vec![0.4, 0.8],
            end: 0.95,
            ramp: 0.1,
        },
    ] {
        model.torquers[0].profile = p;
        let worst = three_beam_difference(&model);
        assert!(worst < 1e-7, "trajectories differ by {worst:.2e}");
    }
}

/// The velocities the generated zero order holds: a fixed or prescribed root's `V_1` and
/// `omega_1` (as the generic `ZeroOrder` does) and a planar scene's out-of-plane velocities
/// (exact on the plane, as for the nonlinear solution; the generic zero order solves for them).
fn zero_order_locked(model: &Model) -> Vec<usize> {
    let mut v = Vec::new();
    if model.bodies[0].fixed || model.prescribed.is_some() {
        v.extend(0..6);
    }
    if model.is_planar() {
        v.push(2);
        for s in 0..model.bodies.len() {
            v.extend([3 + 3 * s, 4 + 3 * s]);
        }
    }
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn zero_order_rhs_matches_generic_at_random_states() {
    assert_eq!(ZERO.len(), NONLINEAR.len());
    for f in ZERO {
        let model = model_of(*f);
        let np = 3 + 3 * model.bodies.len();
        let locked = zero_order_locked(&model);
        let free: Vec<usize> = (0..np).filter(|i| !locked.contains(i)).collect();
        assert_eq!(f.free(), free, "{}", f.name());
        for scale in [1.0, 1.5] {
            let opts = Options {
                torque_scale: scale,
                ..Options::default()
            };
            let sol = flexmb_runtime::solution::Solution::new(
                &model,
                flexmb_runtime::solution::SolutionKind::Zero,
                &opts,
            );
            let mut generic = sol.dynamics;
            let mut gen = f.dynamics(&model, &opts).unwrap();
            assert_eq!(gen.dim(), generic.dim());
            let mut worst = 0.0f64;
            for seed in 200..220 {
                let t = 0.31 * (seed - 200) as f64;
                let x = random_scene_state(&model, np, &locked, seed);
                let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                generic.rhs(t, &x, &mut d1).unwrap();
                gen.rhs(t, &x, &mut d2).unwrap();
                let e = rel_inf(&d2, &d1);
                worst = worst.max(e);
                assert!(e < 1e-12, "{} seed {seed}: {e:.2e}", f.name());
            }
            println!(
                "{} zero order: worst relative difference {worst:.2e}",
                f.name()
            );
        }
    }
}

#[test]
fn operation_counts_and_scene_pruning() {
    println!("model          function             ops  state  tau  force  free  reads");
    for f in NONLINEAR.iter().chain(ZERO) {
        let model = model_of(*f);
        let (n_x, n_tau, n_gain, n_free) = f.sizes();
        println!(
            "{:14} {:19} {:5}  {:5}  {:3}  {:5}  {:4}  {:5}",
            f.name(),
            f.function(),
            f.operations(),
            n_x,
            n_tau,
            n_gain,
            n_free,
            f.reads().len()
        );
        // Only a scene with nothing to solve (spin_up's zero order: its one body's rotation is
        // prescribed) has no arithmetic.
        assert!(f.operations() > 0 || n_free == 0, "{}", f.name());
        // One torque input per torquer (none without a torquer), and one for a prescribed
        // rotation's acceleration; one force input per actuator for the nonlinear solution,
        // none for the zero-order one.
        let n_prescribed = usize::from(model.prescribed.is_some());
        assert_eq!(n_tau, model.torquers.len() + n_prescribed, "{}", f.name());
        let n_act = match f.solution() {
            flexmb_runtime::solution::SolutionKind::Zero => 0,
            _ => model.actuators.len(),
        };
        assert_eq!(n_gain, n_act, "{}", f.name());
        // The held entries are neither solved for nor read.
        let np = n_x / 2;
        let locked: Vec<usize> = (0..np).filter(|i| !f.free().contains(i)).collect();
        let held = held(&model, np, &locked);
        for i in &held {
            assert!(
                !f.reads().contains(i),
                "{} {}: reads the held state entry {i}",
                f.name(),
                f.function()
            );
        }
    }
    // The planar three-beam scene: no out-of-plane velocity is solved for or read, no
    // out-of-plane position is read.
    for f in [
        flexmb::generated::find("three_beam").unwrap(),
        flexmb::generated::find_solution(
            "three_beam",
            flexmb_runtime::solution::SolutionKind::Zero,
        )
        .unwrap(),
    ] {
        let model = model_of(f);
        assert!(model.is_planar());
        let np = f.sizes().0 / 2;
        let mut out_of_plane_v = vec![2];
        let mut out_of_plane_x = vec![2];
        for s in 0..model.bodies.len() {
            out_of_plane_v.extend([3 + 3 * s, 4 + 3 * s]);
            out_of_plane_x.extend([3 + 3 * s, 4 + 3 * s]);
        }
        for i in &out_of_plane_v {
            assert!(
                !f.free().contains(i),
                "{}: velocity {i} is free",
                f.function()
            );
            assert!(
                !f.reads().contains(&(np + i)),
                "{}: reads velocity {i}",
                f.function()
            );
        }
        for i in &out_of_plane_x {
            assert!(
                !f.reads().contains(i),
                "{}: reads position {i}",
                f.function()
            );
        }
        assert_eq!(f.free().len(), np - out_of_plane_v.len());
    }
    // The torque-free, actuator-free 3-D scene has neither input, and keeps all its velocities.
    let hub = flexmb::generated::find("hub_arm_3d").unwrap();
    assert_eq!(hub.sizes().1, 0, "hub_arm_3d has no torquer: N_TAU = 0");
    assert_eq!(hub.sizes().2, 0, "hub_arm_3d has no actuator: N_ACT = 0");
    assert_eq!(flexmb::generated::hub_arm_3d::N_TAU, 0);
    assert_eq!(flexmb::generated::hub_arm_3d::N_ACT, 0);
    assert_eq!(hub.free().len(), hub.sizes().0 / 2);
}

/// The generated straight-line LDL^T solve of each shipped scene against the packed Cholesky loop
/// of flexmb-core (another algorithm) on the scene's own mass matrix at random states, and its
/// pivot check: a matrix made indefinite at row `k` fails at row `k`.
macro_rules! check_solve {
    ($m:ident, $system:ident, $solve:ident, $x:ident, $pos:ident, $tri:ident, $free:ident, $act:expr, $params:expr) => {{
        use flexmb::generated::$m as scene;
        let (n_bodies, n_pos) = (scene::N_BODIES, scene::$pos);
        let mut worst = 0.0f64;
        for seed in 0..20 {
            let x: [f64; scene::$x] = random_state_of(n_pos, n_bodies, seed).try_into().unwrap();
            let (mut kin, mut mass, mut rhs) =
                ([0.0; scene::$pos], [0.0; scene::$tri], [0.0; scene::$free]);
            let tau = [1.0; scene::N_TAU];
            let gain = [0.5; $act];
            scene::$system(&x, &tau, &gain, $params, &mut kin, &mut mass, &mut rhs);
            let (mut m2, mut r2) = (mass, rhs);
            flexmb_core::linalg::cholesky_solve_packed_inplace(&mut m2, &mut r2).unwrap();
            let m0 = mass;
            scene::$solve(&mut mass, &mut rhs).unwrap();
            assert_eq!(
                mass, m0,
                "the straight-line solve leaves the matrix as it was"
            );
            let scale = r2.iter().fold(1e-300f64, |a, v| a.max(v.abs()));
            for (a, b) in rhs.iter().zip(&r2) {
                worst = worst.max((a - b).abs() / scale);
            }
            // Indefinite at the last row: every earlier pivot is untouched. (A clamped single
            // body's zero order has no free velocity, so nothing to solve.)
            if let Some(k) = scene::$free.checked_sub(1) {
                mass[k * (k + 1) / 2 + k] = -1e3 * mass[k * (k + 1) / 2 + k].abs() - 1.0;
                assert_eq!(scene::$solve(&mut mass, &mut rhs), Err(k));
            }
        }
        println!(
            "{} {}: LDL^T vs Cholesky, largest difference {worst:.2e}",
            stringify!($m),
            stringify!($solve)
        );
        assert!(worst < 1e-10, "{worst}");
    }};
}

/// [`check_solve!`] for both generated solutions of a scene.
macro_rules! check_both_solves {
    ($m:ident) => {
        check_solve!(
            $m,
            eqs18_19_nonlinear,
            ldlt_solve_nonlinear,
            N_X,
            N_POS,
            N_TRI,
            N_FREE,
            flexmb::generated::$m::N_ACT,
            &scene::NONLINEAR_PARAMS
        );
        check_solve!(
            $m,
            eq57_zero_order,
            ldlt_solve_zero,
            N0_X,
            N0_POS,
            N0_TRI,
            N0_FREE,
            0,
            &scene::ZERO_PARAMS
        );
    };
}

#[test]
fn generated_ldlt_solves_like_the_cholesky_loop() {
    check_both_solves!(three_beam);
    check_both_solves!(hub_arm_3d);
    check_both_solves!(stiff_beam);
}

/// The generated scenes make the generic solutions' check of every right-hand side that the
/// elastic coordinates stay within their beams (`Nonlinear::check_motion`, `FirstOrder`'s
/// small-deflection check): on three_beam, a state where any one elastic coordinate `q` is
/// longer than its beam (10 m) or NaN stops both paths of the nonlinear and of the perturbed
/// solution with the same message, and one where it is large but smaller passes on both.
#[test]
fn an_elastic_coordinate_longer_than_its_beam_stops_both_paths_alike() {
    use flexmb_runtime::solution::{Solution, SolutionKind};
    let f = flexmb::generated::find("three_beam").expect("three_beam is shipped");
    let model = model_of(f);
    let text = std::fs::read_to_string("models/three_beam.toml").unwrap();
    let opts = Options::default();
    for (kind, suffix) in [
        (SolutionKind::Nonlinear, ""),
        (SolutionKind::Perturbed, " (first order)"),
    ] {
        let sol = Solution::new(&model, kind, &opts);
        let mut generic = sol.dynamics;
        let mut gen = flexmb::generated::dynamics_for(&model, &text, kind, &opts).unwrap();
        // Every elastic coordinate `<body>.q.<k>` of the (first-order) state.
        let qs: Vec<(usize, String)> = (0..generic.dim())
            .map(|i| (i, generic.state_name(i)))
            .filter(|(_, n)| {
                n.contains(".q.")
                    && match suffix {
                        "" => !n.contains('('),
                        s => n.ends_with(s),
                    }
            })
            .collect();
        // 4 + 3 + 3 shape functions.
        assert_eq!(qs.len(), 10, "{kind:?}: {qs:?}");
        let mut dx = vec![0.0; generic.dim()];
        for (i, name) in &qs {
            for (q, outgrown) in [(0.5, false), (-10.5, true), (f64::NAN, true)] {
                let mut x = sol.x0.as_slice().to_vec();
                x[*i] = q;
                let a = generic
                    .rhs(0.3, &x, &mut dx)
                    .err()
                    .map(|e| (e.t, e.message));
                let b = gen.rhs(0.3, &x, &mut dx).err().map(|e| (e.t, e.message));
                if outgrown {
                    assert!(
                        a.as_ref()
                            .is_some_and(|(_, m)| m.contains("larger than the beam")),
                        "{kind:?}, {name} = {q}: {a:?}"
                    );
                    assert_eq!(a, b, "{kind:?}, {name} = {q}");
                } else {
                    assert!(
                        a.is_none() && b.is_none(),
                        "{kind:?}, {name}: {a:?} / {b:?}"
                    );
                }
            }
        }
        println!(
            "{kind:?}: {} elastic coordinates checked on both paths",
            qs.len()
        );
    }
}

/// The shipped stiff scene's exact solution on the output grid. With its beam clamped
/// (`fixed = true`), the rigid-body states stay at `x0` and the full nonlinear equations are
/// linear in the elastic ones: `y' = J y + f(t, x0)` for `y = x - x0`, with the constant `J` of the
/// generated scene's exact Jacobian at `(0, x0)`; the torque table makes `f(t, x0)` linear in `t`
/// between its breakpoints.
/// Both are checked here, row by row, to 1e-10 of each row's terms. So each output interval
/// `[t0, t0 + w]` is one matrix exponential (Van Loan's augmentation):
/// `[y; s; 1]' = [[J, c1, c0], [0, 0, 1], [0, 0, 0]] [y; s; 1]`, `c0 = f(t0, x0)`,
/// `c1 = (f(t0 + w, x0) - c0) / w`. No time-stepping method is involved. Returns the rows `x`.
fn stiff_beam_exact(d: &mut dyn Dynamics, x0: &[f64], grid: &[f64]) -> Vec<Vec<f64>> {
    let n = d.dim();
    let mut jac = vec![0.0; n * n];
    let exact = d.jacobian(0.0, x0, &mut jac).unwrap();
    assert!(exact, "the scene has an exact Jacobian");
    // Row-major `jac[i * n + j] = d f_i / d x_j`.
    let j = DMatrix::from_row_slice(n, n, &jac);
    let f = |d: &mut dyn Dynamics, t: f64, y: &[f64]| {
        let x: Vec<f64> = x0.iter().zip(y).map(|(a, b)| a + b).collect();
        let mut dx = vec![0.0; n];
        d.rhs(t, &x, &mut dx).unwrap();
        DVector::from_vec(dx)
    };
    let zero = vec![0.0; n];
    let elastic: Vec<bool> = (0..n)
        .map(|i| {
            let name = d.state_name(i);
            name.starts_with("arm.q.") || name.starts_with("arm.p.")
        })
        .collect();
    assert_eq!(elastic.iter().filter(|&&e| e).count(), 40);
    // Linear in the elastic state, at deviations of the run's size (1e-2); the rigid-body states
    // do not move.
    let mut r = stream(41);
    for t in [0.3, 3.1, 7.0] {
        let y: Vec<f64> = (0..n)
            .map(|i| if elastic[i] { 5e-3 * r() } else { 0.0 })
            .collect();
        let (fy, f0) = (f(d, t, &y), f(d, t, &zero));
        for i in 0..n {
            // The row's terms: J_ik y_k one by one, and the forcing.
            let size = (0..n).map(|k| (j[(i, k)] * y[k]).abs()).sum::<f64>() + f0[i].abs();
            let jy: f64 = (0..n).map(|k| j[(i, k)] * y[k]).sum();
            assert!(
                (fy[i] - f0[i] - jy).abs() <= 1e-10 * size,
                "row {} ({}) is not linear at t = {t}: {:e} of {:e}",
                i,
                d.state_name(i),
                fy[i] - f0[i] - jy,
                size
            );
            if !elastic[i] {
                assert!(fy[i] == 0.0, "the clamped beam moves: {}", d.state_name(i));
            }
        }
    }
    let mut y = DVector::<f64>::zeros(n);
    let mut rows = vec![x0.to_vec()];
    for win in grid.windows(2) {
        let (t0, t1) = (win[0], win[1]);
        let w = t1 - t0;
        // The torque is evaluated on this interval's piece of its table, as in a run.
        d.begin_segment(t0, t1);
        let c0 = f(d, t0, &zero);
        let c1 = (f(d, t1, &zero) - &c0) / w;
        // Linear in time on the interval (no breakpoint of the table inside it).
        let mid = f(d, 0.5 * (t0 + t1), &zero);
        for i in 0..n {
            let lin = c0[i] + 0.5 * w * c1[i];
            assert!(
                (mid[i] - lin).abs() <= 1e-10 * mid[i].abs().max(c0[i].abs()),
                "row {i}: f(t, x0) is not linear on [{t0}, {t1}]"
            );
        }
        let mut z = DMatrix::<f64>::zeros(n + 2, n + 2);
        z.view_mut((0, 0), (n, n)).copy_from(&j);
        z.view_mut((0, n), (n, 1)).copy_from(&c1);
        z.view_mut((0, n + 1), (n, 1)).copy_from(&c0);
        z[(n, n + 1)] = 1.0;
        let e = (z * w).exp();
        let mut aug = DVector::<f64>::zeros(n + 2);
        aug.rows_mut(0, n).copy_from(&y);
        aug[n + 1] = 1.0;
        y = (e * aug).rows(0, n).into_owned();
        rows.push(x0.iter().zip(y.iter()).map(|(a, b)| a + b).collect());
    }
    rows
}

/// One run of the stiff scene at the given tolerances: the rows on the grid.
fn stiff_beam_rows(
    d: &mut dyn Dynamics,
    x0: &[f64],
    dt: f64,
    grid: &[f64],
    method: IntegratorKind,
    rtol: f64,
    atol: f64,
) -> (Vec<Vec<f64>>, Stats) {
    let mut rows = Vec::new();
    let st = integrate(
        d,
        x0,
        grid,
        &Settings::new(method, rtol, atol, dt),
        &mut |_, x| {
            rows.push(x.to_vec());
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{method:?}: {e}"));
    (rows, st)
}

#[test]
fn the_stiff_beam_against_its_exact_solution() {
    // The nonlinear solution of models/stiff_beam.toml on the generated path. Over the run: the
    // largest error of the elastic coordinates and of their rates against the exact solution,
    // each over the largest |q| (|p|) of the run, and the worst rate column relative to its own
    // amplitude (the higher modes' rates are small). The perturbed solution of the clamped beam
    // is the same linear system reached another way (the zero order holds the root at rest, the
    // first-order synthesis of eqs. (59)-(78) gives the elastic equations): its exact solution
    // must be the nonlinear one's.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/stiff_beam.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let m = Model::from_str(&text, path).unwrap_or_else(|e| panic!("{e}"));
    let sim = &m.simulation;
    let grid = output_grid(sim.t_end, sim.output_step);
    let opts = Options::default();
    let scene = |kind: SolutionKind| {
        let x0 = Solution::new(&m, kind, &opts).x0.as_slice().to_vec();
        let d = flexmb::generated::dynamics_for(&m, &text, kind, &opts)
            .unwrap_or_else(|e| panic!("{e}"));
        (x0, d)
    };
    // The columns of `arm.q.k` and `arm.p.k` (names ending in `suffix`).
    let cols = |d: &dyn Dynamics, what: &str, suffix: &str| -> Vec<usize> {
        (1..=20)
            .map(|k| {
                let name = format!("arm.{what}.{k}{suffix}");
                (0..d.dim())
                    .find(|&i| d.state_name(i) == name)
                    .unwrap_or_else(|| panic!("no state {name}"))
            })
            .collect()
    };
    let (x0, mut d) = scene(SolutionKind::Nonlinear);
    let x0 = x0.as_slice();
    let (cq, cp) = (cols(d.as_ref(), "q", ""), cols(d.as_ref(), "p", ""));
    let exact = stiff_beam_exact(d.as_mut(), x0, &grid);
    let amp = |r: &[usize]| -> Vec<f64> {
        r.iter()
            .map(|&c| exact.iter().map(|row| row[c].abs()).fold(0.0, f64::max))
            .collect()
    };
    let (aq, ap) = (amp(&cq), amp(&cp));
    let (q_peak, p_peak) = (
        aq.iter().cloned().fold(0.0, f64::max),
        ap.iter().cloned().fold(0.0, f64::max),
    );
    // The perturbed solution, on the generated path and on the generic one (the runtime's own
    // zero order and first-order synthesis, with its dual-number Jacobian).
    for path in ["generated", "generic"] {
        let (x0p, mut dp) = if path == "generated" {
            scene(SolutionKind::Perturbed)
        } else {
            let sol = Solution::new(&m, SolutionKind::Perturbed, &opts);
            (sol.x0.as_slice().to_vec(), sol.dynamics)
        };
        let (pq, pp) = (
            cols(dp.as_ref(), "q", " (first order)"),
            cols(dp.as_ref(), "p", " (first order)"),
        );
        let exact_p = stiff_beam_exact(dp.as_mut(), &x0p, &grid);
        let diff = |a: &[usize], b: &[usize]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(&i, &j)| {
                    exact
                        .iter()
                        .zip(&exact_p)
                        .map(|(r, rp)| (r[i] - rp[j]).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max)
        };
        let (dq, dpp) = (diff(&cq, &pq) / q_peak, diff(&cp, &pp) / p_peak);
        println!(
            "stiff_beam, exact solutions of the perturbed ({path}) and the nonlinear solution: q \
             differ by {dq:.2e} of the largest |q|, p by {dpp:.2e} of the largest |p|"
        );
        // The same linear system, reached by two formulations: equal up to rounding.
        assert!(dq < 1e-12 && dpp < 1e-12, "{path}: {dq:e} {dpp:e}");
    }
    println!(
        "stiff_beam, exact solution (matrix exponentials, 0.05 s grid): largest |q| {q_peak:.3e} m, \
         |p| {p_peak:.3e} m/s; largest |p_k| of modes 1, 4, 10, 13, 16, 20: {:.2e}, {:.2e}, {:.2e}, \
         {:.2e}, {:.2e}, {:.2e} m/s",
        ap[0], ap[3], ap[9], ap[12], ap[15], ap[19]
    );
    println!(
        "  {:8} {:>7} {:>7} {:>8}  {:>9} {:>9}  worst rate column (error / its amplitude)",
        "method", "rtol", "steps", "rhs", "q err/max", "p err/max"
    );
    let mut errors = Vec::new();
    for (method, rtol, atol) in [
        (IntegratorKind::Dop853, 1e-12, 1e-14),
        (IntegratorKind::Dop853, sim.rtol, sim.atol),
        (IntegratorKind::Dp45, sim.rtol, sim.atol),
        (IntegratorKind::TrBdf2, sim.rtol, sim.atol),
        (IntegratorKind::Esdirk4, sim.rtol, sim.atol),
        (IntegratorKind::Esdirk4, 1e-8, 1e-10),
        (IntegratorKind::Etdrk4, 0.0, 0.0),
    ] {
        // ETDRK4 at the output step (it has no tolerance).
        let dt = if method == IntegratorKind::Etdrk4 {
            sim.output_step
        } else {
            sim.dt
        };
        let (rows, st) = stiff_beam_rows(d.as_mut(), x0, dt, &grid, method, rtol, atol);
        assert_eq!(rows.len(), exact.len());
        let err = |c: usize| {
            rows.iter()
                .zip(&exact)
                .map(|(a, b)| (a[c] - b[c]).abs())
                .fold(0.0, f64::max)
        };
        let eq = cq.iter().map(|&c| err(c)).fold(0.0, f64::max) / q_peak;
        let ep: Vec<f64> = cp.iter().map(|&c| err(c)).collect();
        let (k, worst) = ep
            .iter()
            .zip(&ap)
            .map(|(e, a)| if *a > 0.0 { e / a } else { f64::INFINITY })
            .enumerate()
            .fold((0, 0.0), |b, (k, r)| if r > b.1 { (k, r) } else { b });
        let ep_max = ep.iter().cloned().fold(0.0, f64::max) / p_peak;
        println!(
            "  {:8} {:>7.0e} {:>7} {:>8}  {eq:>9.2e} {ep_max:>9.2e}  arm.p.{}: {worst:.2e}{}",
            method.name(),
            rtol,
            st.steps,
            st.rhs_evals,
            k + 1,
            st.stiff_at
                .map(|t| format!(" (stiff for it from t = {t:.3} s)"))
                .unwrap_or_default()
        );
        errors.push((method, rtol, eq, ep_max, worst));
    }
    // The reference of `flexmb bench` and `report` (DOP853 at rtol 1e-12) is the exact solution
    // to far below the errors it measures, in every column.
    let (_, _, eq, ep, worst) = errors[0];
    assert!(
        eq < 1e-10 && ep < 1e-8 && worst < 1e-3,
        "{eq:e} {ep:e} {worst:e}"
    );
    // At the model's tolerances every method has the coordinates to 1e-3 of their largest value.
    for &(method, rtol, eq, _, _) in &errors[1..5] {
        assert!(eq < 1e-3, "{}, rtol {rtol:e}: {eq:e}", method.name());
    }
    // The error follows the tolerance: ESDIRK4 at rtol 1e-8 against 1e-5, at least 100x smaller
    // in the coordinates and 10x in the rates (the undamped high modes keep what each step
    // leaves in them, so the rates gain less).
    let (e5, e8) = (errors[4], errors[5]);
    assert!(e8.2 * 100.0 < e5.2 && e8.3 * 10.0 < e5.3, "{e5:?} {e8:?}");
    // The scene is linear and its torque piecewise linear: ETDRK4, whose linear part is the
    // whole system, is exact at the output step (0.05 s: 76 rad of the top mode, 1 528 rad/s)
    // up to the round-off of its matrix functions.
    let (_, _, eq, ep, worst) = errors[6];
    assert!(
        eq < 1e-10 && ep < 1e-10 && worst < 1e-8,
        "etdrk4: {eq:e} {ep:e} {worst:e}"
    );
}

/// The generated zero order takes the model's numbers as inputs: every shipped model with
/// other numbers and another name (`common::with_other_numbers`), read from a folder outside
/// models/, runs on the code built from the shipped file, and equals the generic zero order
/// of the copy at random states. No rebuild: this binary was built before the copies existed.
#[test]
fn numbers_only_copies_run_on_the_generated_zero_order() {
    let dir = tempfile::tempdir().unwrap();
    for (k, path) in shipped_model_files().into_iter().enumerate() {
        let text = std::fs::read_to_string(&path).unwrap();
        let copy = common::with_other_numbers(&text, 900 + k as u64);
        let file = dir.path().join(path.file_name().unwrap());
        std::fs::write(&file, &copy).unwrap();
        copy_data_files(&path, dir.path());
        let model = Model::from_file(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let shipped = Model::from_file(&path).unwrap();
        assert_ne!(
            flexmb_runtime::generated::numbers::zero_order(&model),
            flexmb_runtime::generated::numbers::zero_order(&shipped),
            "{}: the copy has other numbers",
            path.display()
        );
        let opts = Options::default();
        let mut gen = flexmb::generated::dynamics_for(&model, &copy, SolutionKind::Zero, &opts)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut generic =
            flexmb_runtime::solution::Solution::new(&model, SolutionKind::Zero, &opts).dynamics;
        let np = 3 + 3 * model.bodies.len();
        let locked = zero_order_locked(&model);
        let mut worst = 0.0f64;
        for seed in 300..310 {
            let t = 0.37 * (seed - 300) as f64;
            let x = random_scene_state(&model, np, &locked, seed);
            let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            generic.rhs(t, &x, &mut d1).unwrap();
            gen.rhs(t, &x, &mut d2).unwrap();
            worst = worst.max(rel_inf(&d2, &d1));
        }
        assert!(worst < 1e-12, "{}: {worst:.2e}", path.display());
        println!(
            "{} with other numbers, zero order: worst relative difference {worst:.2e}",
            model.name
        );
    }
}

/// Every shipped model, copied with other sections, materials and masses (its hinges in place)
/// and another name into a temporary folder, runs the generated nonlinear and perturbed
/// solutions (both first-order forms) of the shipped file with no rebuild, and they follow the
/// generic path of the copy at random states.
#[test]
fn numbers_only_copies_run_on_the_generated_nonlinear_and_perturbed_solutions() {
    use flexmb_runtime::model::FirstOrderForm;
    let dir = tempfile::tempdir().unwrap();
    for (k, path) in shipped_model_files().into_iter().enumerate() {
        let text = std::fs::read_to_string(&path).unwrap();
        let copy = common::with_other_sections(&text, 700 + k as u64);
        let file = dir.path().join(path.file_name().unwrap());
        std::fs::write(&file, &copy).unwrap();
        copy_data_files(&path, dir.path());
        let model = Model::from_file(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let shipped = Model::from_file(&path).unwrap();
        assert_ne!(
            flexmb_runtime::generated::numbers::nonlinear(&model),
            flexmb_runtime::generated::numbers::nonlinear(&shipped),
            "{}: the copy has other numbers",
            path.display()
        );
        let nl = Nonlinear::new(&model);
        let mut cases: Vec<(SolutionKind, Option<FirstOrderForm>)> =
            vec![(SolutionKind::Nonlinear, None)];
        if flexmb::generated::find_perturbed(&shipped.name, FirstOrderForm::Paper).is_some() {
            cases.push((SolutionKind::Perturbed, Some(FirstOrderForm::FreeJoint)));
            cases.push((SolutionKind::Perturbed, Some(FirstOrderForm::Paper)));
        }
        for (kind, form) in cases {
            let opts = Options {
                first_order: form,
                ..Options::default()
            };
            let mut gen = flexmb::generated::dynamics_for(&model, &copy, kind, &opts)
                .unwrap_or_else(|e| panic!("{} {kind:?} {form:?}: {e}", path.display()));
            let mut generic = Solution::new(&model, kind, &opts).dynamics;
            let mut worst = 0.0f64;
            for seed in 500..506 {
                let t = 0.41 * (seed - 500) as f64;
                let mut x = match form {
                    None => common::random_nonlinear_state(&model, &nl, seed),
                    Some(f) => common::random_perturbed_state(&model, f, seed),
                };
                x.resize(generic.dim(), 0.0);
                let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                generic.begin_segment(t, t + 0.01);
                gen.begin_segment(t, t + 0.01);
                generic.rhs(t, &x, &mut d1).unwrap();
                gen.rhs(t, &x, &mut d2).unwrap();
                worst = worst.max(rel_inf(&d2, &d1));
            }
            // The solve adds the mass matrix's conditioning to the 1e-12 of the system (before
            // the solve both paths agree to 1e-12: generated_perturbed.rs); the paper's form of
            // the three-beam family, whose tied mass matrix is the worst conditioned, reaches
            // 1.3e-9 on some copies.
            let tol = if form == Some(FirstOrderForm::Paper) {
                5e-9
            } else {
                1e-9
            };
            assert!(
                worst < tol,
                "{} {kind:?} {form:?}: {worst:.2e}",
                path.display()
            );
            println!(
                "{} with other numbers, {kind:?} {form:?}: worst relative difference {worst:.2e}",
                model.name
            );
        }
    }
}

/// The generated zero order refuses a model of another structure when asked directly (not
/// through the lookup, which would not pick it): a hinge at its parent's origin is a number
/// that is zero there and not in the code's model.
#[test]
fn the_generated_zero_order_refuses_a_model_of_another_structure() {
    let f = flexmb::generated::find_solution("three_beam", SolutionKind::Zero).unwrap();
    let text = f
        .model_text()
        .replacen("hinge_xi = 0.5", "hinge_xi = 0.0", 1);
    assert_ne!(text, f.model_text());
    let model = Model::from_str(&text, "moved.toml").unwrap();
    let err = match f.dynamics(&model, &Options::default()) {
        Ok(_) => panic!("a model of another structure ran on the generated zero order"),
        Err(e) => e,
    };
    assert!(
        err.contains("does not serve model `three_beam`")
            && err.contains("is zero here and nonzero in the code's model"),
        "{err}"
    );
}
