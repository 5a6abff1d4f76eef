//! The generated perturbed solution (eq. 57 plus the first-order functions of eq. 78, both
//! forms) and the generated Jacobian of the nonlinear solution, against the generic path on
//! every shipped model: right-hand sides at random states (control on and off), a three-beam
//! trajectory, the Jacobians against Richardson differences of the generated right-hand side
//! and the generic exact ones under every law (DVF and LQR, with and without a force limit),
//! TR-BDF2 on the stiff beam and TR-BDF2 / ESDIRK4 on the nonlinear three_beam_lqr with the
//! generated and the finite-difference Jacobian.

use flexmb::generated::{NONLINEAR, PERTURBED};
use flexmb_runtime::control::{Feedback, Measured};
use flexmb_runtime::dynamics::{richardson_jacobian, Dynamics, JacobianKind};
use flexmb_runtime::first_order::{FirstOrder, FirstOrderForm};
use flexmb_runtime::generated::SceneFactory;
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings, Stats};
use flexmb_runtime::model::{ControlLaw, Model};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{actuator_law, Options, Solution, SolutionKind};
use nalgebra::{DMatrix, DVector};

mod common;
use common::{
    has_observer, largest_relative_difference, model_of, out_of_plane, random_nonlinear_state,
    random_perturbed_state, rel_inf, trajectory, trajectory_difference,
};

/// The direct velocity feedback forces (87) of the generic first-order solution at `x1` (its
/// form's layout): `-g_i y_i` with the collocated velocity sensors `y = C_v x1`.
fn dvf_forces(fo: &FirstOrder, model: &Model, x1: &[f64]) -> DVector<f64> {
    let y = fo.velocity_sensors() * DVector::from_column_slice(x1);
    let g = gains(model);
    DVector::from_fn(y.len(), |i, _| -g[i] * y[i])
}

/// The feedback gains of the model's actuators (0 when its control is off).
fn gains(model: &Model) -> Vec<f64> {
    let fb = Feedback::from_model(model);
    let on = fb.enabled && fb.law == ControlLaw::DirectVelocityFeedback;
    fb.gains.iter().map(|&g| if on { g } else { 0.0 }).collect()
}

/// The torquers' torques at `t` on the piece `[t, t + 0.01]`.
/// The generated `tau` at `t`: the torquers' torques, then a prescribed rotation's acceleration.
fn torques(model: &Model, t: f64) -> Vec<f64> {
    (model.torquers.iter())
        .map(|tq| tq.profile.value_on_piece(t, t + 0.005))
        .chain((model.prescribed.iter()).map(|p| p.rotation.acceleration(t, t + 0.005)))
        .collect()
}

/// The relative differences of the generated function's `(kin, mass, rhs)` from `reference`.
fn differences(
    f: &(dyn SceneFactory + Sync),
    x: &[f64],
    tau: &[f64],
    force: &[f64],
    reference: [&[f64]; 3],
) -> [f64; 3] {
    let (k, m, r) = f.evaluate(x, tau, force);
    [
        rel_inf(&k, reference[0]),
        rel_inf(&m, reference[1]),
        rel_inf(&r, reference[2]),
    ]
}

/// The lower triangle of `m` on the indices `free`, packed by rows.
fn packed_on(m: &DMatrix<f64>, free: &[usize]) -> Vec<f64> {
    (0..free.len())
        .flat_map(|i| (0..=i).map(move |j| m[(free[i], free[j])]))
        .collect()
}

#[test]
fn every_shipped_model_has_both_generated_first_order_forms() {
    for f in NONLINEAR {
        for form in [FirstOrderForm::FreeJoint, FirstOrderForm::Paper] {
            let p = flexmb::generated::find_perturbed(f.name(), form)
                .unwrap_or_else(|| panic!("{} has no generated {form:?} form", f.name()));
            assert_eq!(p.solution(), SolutionKind::Perturbed);
            println!(
                "{}: {} {} arithmetic operations (state {})",
                f.name(),
                p.function(),
                p.operations(),
                p.sizes().0
            );
        }
    }
}

#[test]
fn generated_perturbed_rhs_matches_generic_at_random_states() {
    for f in PERTURBED.iter().filter(|f| !has_observer(**f)) {
        let model = model_of(*f);
        let form = f.form().unwrap();
        for control in [true, false] {
            let opts = Options {
                control: Some(control),
                torque_scale: 1.5,
                first_order: Some(form),
            };
            let mut generic = Solution::new(&model, SolutionKind::Perturbed, &opts).dynamics;
            let mut gen = f.dynamics(&model, &opts).unwrap();
            assert_eq!(gen.dim(), generic.dim());
            let n0 = 6 * (model.bodies.len() + 1);
            let (mut w0, mut w1) = (0.0f64, 0.0f64);
            for seed in 0..12 {
                let t = 0.33 * seed as f64;
                let x = random_perturbed_state(&model, form, seed);
                let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
                generic.begin_segment(t, t + 0.01);
                gen.begin_segment(t, t + 0.01);
                generic.rhs(t, &x, &mut d1).unwrap();
                gen.rhs(t, &x, &mut d2).unwrap();
                let (e0, e1) = (rel_inf(&d2[..n0], &d1[..n0]), rel_inf(&d2[n0..], &d1[n0..]));
                w0 = w0.max(e0);
                w1 = w1.max(e1);
                // The first order adds the conditioning of its mass matrix (the projected
                // system itself agrees to 1e-12, see below).
                assert!(
                    e0 < 1e-11 && e1 < 1e-9,
                    "{} {form:?} control {control} seed {seed}: zero order {e0:.2e}, first \
                     order {e1:.2e}",
                    f.name()
                );
            }
            println!(
                "{} {form:?} control {}: worst relative difference zero order {w0:.2e}, first \
                 order {w1:.2e}",
                f.name(),
                if control { "on" } else { "off" },
            );
        }
    }
}

#[test]
fn generated_free_joint_system_matches_the_generic_mass_form() {
    // Before the solve: kinematic rows `kx xi + ke eta`, the packed `T^T M T` and the right-hand
    // side `a21 xi + a22 eta + d` of `FirstOrder::free_parts` on the free velocities.
    for f in PERTURBED
        .iter()
        .filter(|f| f.form() == Some(FirstOrderForm::FreeJoint))
    {
        let mut model = model_of(*f);
        for control in [true, false] {
            model.control.enabled = control;
            let mut fo = FirstOrder::new(&model, FirstOrderForm::FreeJoint);
            let n0 = fo.n0();
            let free = f.free();
            let mut worst = [0.0f64; 3];
            for seed in 40..52 {
                let t = 0.41 * (seed - 40) as f64;
                let x = random_perturbed_state(&model, FirstOrderForm::FreeJoint, seed);
                fo.begin_segment(t, t + 0.01);
                let tau = torques(&model, t);
                let mf = fo.free_parts(t, &x[..n0]).unwrap();
                let np = mf.kx.nrows();
                let xi = DVector::from_column_slice(&x[n0..n0 + np]);
                let eta = DVector::from_column_slice(&x[n0 + np..]);
                let kin = &mf.kx * &xi + &mf.ke * &eta;
                // The actuators are inputs of the generic mass form (`b`) and of the generated
                // function: the direct velocity feedback (87) forces of the generic sensors.
                let u = dvf_forces(&fo, &model, &x[n0..]);
                let rhs = &mf.a21 * &xi + &mf.a22 * &eta + &mf.d + &mf.b * &u;
                let tri = packed_on(&mf.mm, &free);
                let rf: Vec<f64> = free.iter().map(|&i| rhs[i]).collect();
                let e = differences(*f, &x, &tau, u.as_slice(), [kin.as_slice(), &tri, &rf]);
                for (w, e) in worst.iter_mut().zip(e) {
                    *w = w.max(e);
                }
                assert!(
                    e.iter().all(|e| *e < 1e-12),
                    "{} control {control} seed {seed}: kinematic rows {:.2e}, mass {:.2e}, rhs \
                     {:.2e}",
                    f.name(),
                    e[0],
                    e[1],
                    e[2]
                );
            }
            println!(
                "{} free joint, control {control}: kinematic rows {:.2e}, mass {:.2e}, rhs {:.2e} \
                 (worst relative differences)",
                f.name(),
                worst[0],
                worst[1],
                worst[2]
            );
        }
    }
}

#[test]
fn generated_paper_system_matches_the_generic_projection() {
    // Before the solve, the paper's form: the generic projection onto (59) of
    // `project_on_constraint`, `P22^T mm P22` and `P22^T (a21 P11 xi + a22 (P21 xi + P22 eta)
    // + d - mm (P21_dot xi + P21 xi_dot + P22_dot eta))` with the least-squares kinematic rows,
    // on the free velocities of the tied coordinates.
    for f in PERTURBED
        .iter()
        .filter(|f| f.form() == Some(FirstOrderForm::Paper))
    {
        let model = model_of(*f);
        let mut fo = FirstOrder::new(&model, FirstOrderForm::Paper);
        let n0 = fo.n0();
        let free = f.free();
        let mut worst = [0.0f64; 3];
        for seed in 60..70 {
            let t = 0.37 * (seed - 60) as f64;
            let x = random_perturbed_state(&model, FirstOrderForm::Paper, seed);
            fo.begin_segment(t, t + 0.01);
            let tau = torques(&model, t);
            let mf = fo.free_parts(t, &x[..n0]).unwrap();
            let (pi, pid) = fo.tied_map(&mf.z);
            let (npf, npt) = (mf.kx.nrows(), pi.ncols() / 2);
            let blk =
                |m: &DMatrix<f64>, r: usize, c: usize| m.view((r, c), (npf, npt)).into_owned();
            let (p11, p21, p22) = (blk(&pi, 0, 0), blk(&pi, npf, 0), blk(&pi, npf, npt));
            let (p11d, p21d, p22d) = (blk(&pid, 0, 0), blk(&pid, npf, 0), blk(&pid, npf, npt));
            let xi = DVector::from_column_slice(&x[n0..n0 + npt]);
            let eta = DVector::from_column_slice(&x[n0 + npt..]);
            let c11 = (p11.transpose() * &p11).cholesky().unwrap();
            let xi_dot = c11.solve(
                &(p11.transpose()
                    * ((&mf.kx * &p11 + &mf.ke * &p21 - &p11d) * &xi + &mf.ke * &p22 * &eta)),
            );
            let pt = p22.transpose();
            let mass = &pt * &mf.mm * &p22;
            let u = dvf_forces(&fo, &model, &x[n0..]);
            let rhs = &pt
                * (&mf.a21 * &p11 * &xi
                    + &mf.a22 * (&p21 * &xi + &p22 * &eta)
                    + &mf.d
                    + &mf.b * &u
                    - &mf.mm * (&p21d * &xi + &p21 * &xi_dot + &p22d * &eta));
            let tri = packed_on(&mass, &free);
            let rf: Vec<f64> = free.iter().map(|&i| rhs[i]).collect();
            let e = differences(*f, &x, &tau, u.as_slice(), [xi_dot.as_slice(), &tri, &rf]);
            for (w, e) in worst.iter_mut().zip(e) {
                *w = w.max(e);
            }
            assert!(
                e.iter().all(|e| *e < 1e-12),
                "{} seed {seed}: kinematic rows {:.2e}, mass {:.2e}, rhs {:.2e}",
                f.name(),
                e[0],
                e[1],
                e[2]
            );
        }
        println!(
            "{} paper's form: kinematic rows {:.2e}, mass {:.2e}, rhs {:.2e} (worst relative \
             differences)",
            f.name(),
            worst[0],
            worst[1],
            worst[2]
        );
    }
}

#[test]
fn the_feedback_changes_the_first_order_rhs_alike_on_both_paths() {
    // The actuators' share of the first-order accelerations (control on minus off) on the
    // generated path against the generic one: not zero, and the same.
    for form in [FirstOrderForm::FreeJoint, FirstOrderForm::Paper] {
        let f = flexmb::generated::find_perturbed("three_beam", form).unwrap();
        let model = model_of(f);
        let x = random_perturbed_state(&model, form, 7);
        let share = |generated: bool| -> (Vec<f64>, f64) {
            let mut d = [vec![0.0; x.len()], vec![0.0; x.len()]];
            for (k, on) in [true, false].into_iter().enumerate() {
                let opts = Options {
                    control: Some(on),
                    first_order: Some(form),
                    ..Options::default()
                };
                let mut sys = if generated {
                    f.dynamics(&model, &opts).unwrap()
                } else {
                    Solution::new(&model, SolutionKind::Perturbed, &opts).dynamics
                };
                sys.rhs(1.0, &x, &mut d[k]).unwrap();
            }
            let rhs = d[0].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let share = d[0].iter().zip(&d[1]).map(|(a, b)| a - b).collect();
            (share, rhs)
        };
        let ((gen, _), (generic, rhs)) = (share(true), share(false));
        let size = generic.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let e = rel_inf(&gen, &generic);
        // The share is a difference of two right-hand sides: besides 1e-9 of itself, its error
        // may be the rhs's own rounding, 1e-12 of the whole rhs (which agrees to ~1e-11).
        println!(
            "three_beam {form:?}: the feedback's share of the rhs, largest {size:.2e} (the rhs \
             {rhs:.2e}); generated vs generic {e:.2e} of it, {:.2e} of the rhs",
            e * size / rhs
        );
        assert!(
            size > 1e-6 && (e < 1e-9 || e * size < 1e-12 * rhs),
            "{form:?}: {size:.2e} {e:.2e}"
        );
    }
}

#[test]
fn generated_perturbed_trajectory_matches_generic_to_the_tolerance() {
    let model = model_of(flexmb::generated::find("three_beam").unwrap());
    for form in [FirstOrderForm::FreeJoint, FirstOrderForm::Paper] {
        let opts = Options {
            control: Some(true),
            first_order: Some(form),
            ..Options::default()
        };
        let sol = Solution::new(&model, SolutionKind::Perturbed, &opts);
        let mut generic = sol.dynamics;
        let mut gen = flexmb::generated::find_perturbed("three_beam", form)
            .unwrap()
            .dynamics(&model, &opts)
            .unwrap();
        let settings = Settings::new(IntegratorKind::Dp45, 1e-9, 1e-11, 0.01);
        let grid = output_grid(1.5, 0.05);
        let (worst, a, sa, sb) = trajectory_difference(
            generic.as_mut(),
            gen.as_mut(),
            sol.x0.as_slice(),
            &grid,
            &settings,
        );
        let moved = a.last().unwrap()[sol.x0.len() / 2..]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        // The integrator's own share: the generated path at rtol 1e-9 against 1e-10 (the two
        // paths take different steps, so they differ by about that much; the paper form's
        // rhs agree to ~1e-10 only, tests/generated.rs).
        let tight = Settings::new(IntegratorKind::Dp45, 1e-10, 1e-12, 0.01);
        let run = |settings: &Settings| {
            let mut d = flexmb::generated::find_perturbed("three_beam", form)
                .unwrap()
                .dynamics(&model, &opts)
                .unwrap();
            trajectory(d.as_mut(), sol.x0.as_slice(), &grid, settings).0
        };
        let own = largest_relative_difference(&run(&settings), &run(&tight));
        println!(
            "three_beam perturbed {form:?}, 1.5 s, dp45 rtol 1e-9: max difference {worst:.2e} \
             (generated rtol 1e-9 vs 1e-10: {own:.2e}); steps {} (generic) vs {} (generated); \
             largest |x1| entry at the end {moved:.2e}",
            sa.steps, sb.steps
        );
        assert!(
            worst < (10.0 * own).max(1e-7),
            "{form:?}: trajectories differ by {worst:.2e} (own {own:.2e})"
        );
        assert!(moved > 1e-3);
    }
}

/// The actuator forces of `model`'s nonlinear law at `(t, x)` before its force limit (N): the
/// generic law on the generic sensors.
fn unlimited_forces(model: &Model, nl: &Nonlinear, t: f64, x: &[f64]) -> Vec<f64> {
    let mut free = model.clone();
    free.force_limit = None;
    let (law, _) =
        actuator_law(&free, SolutionKind::Nonlinear, model.simulation.first_order).unwrap();
    let y = nl.velocity_sensors(x);
    let mut u = vec![0.0; y.len()];
    if law.active() {
        law.forces(
            &Measured {
                t,
                velocity: &y,
                state: x,
            },
            &mut u,
        );
    }
    u
}

/// A force limit (N) that saturates about half of `model`'s unlimited forces at the states
/// `(t, x)`: between the two magnitudes around the median with the widest relative gap near
/// it, so that no force sits at the kink (where differences would straddle it).
fn median_limit(model: &Model, nl: &Nonlinear, states: &[(f64, Vec<f64>)]) -> f64 {
    let mut all: Vec<f64> = states
        .iter()
        .flat_map(|(t, x)| unlimited_forces(model, nl, *t, x))
        .map(f64::abs)
        .filter(|u| *u > 0.0)
        .collect();
    all.sort_by(f64::total_cmp);
    let m = all.len() / 2;
    let k = (m.saturating_sub(3).max(1)..(m + 3).min(all.len()))
        .max_by(|&a, &b| (all[a] / all[a - 1]).total_cmp(&(all[b] / all[b - 1])))
        .unwrap_or(1);
    (all[k] * all[k - 1]).sqrt()
}

/// The laws the generated nonlinear Jacobian is checked under on `base` (its actuators'): the
/// model as shipped; for an LQR model the LQR without its force limit and with a limit that
/// saturates about half of the forces at `states`; the direct velocity feedback (87) without
/// and with such a limit. Each is run with the control on and off (`Options::control`).
fn jacobian_laws(base: &Model, nl: &Nonlinear, states: &[(f64, Vec<f64>)]) -> Vec<(String, Model)> {
    let mut v = vec![(format!("as shipped ({:?})", base.control.law), base.clone())];
    if base.actuators.is_empty() {
        return v;
    }
    let mut laws = Vec::new();
    if base.control.law == ControlLaw::Lqr {
        laws.push(("lqr", base.clone()));
    }
    let mut dvf = base.clone();
    dvf.control.law = ControlLaw::DirectVelocityFeedback;
    dvf.lqr = None;
    laws.push(("dvf", dvf));
    for (name, law) in laws {
        let mut free = law.clone();
        free.force_limit = None;
        let mut sat = law.clone();
        let limit = median_limit(&law, nl, states);
        sat.force_limit = Some(limit);
        v.push((format!("{name}, no force limit"), free));
        v.push((format!("{name}, force_limit {limit:.3e} N"), sat));
    }
    v
}

/// The largest `|a - b|` over the entries of two row-major `n x n` matrices whose row and
/// column are both kept.
fn kept_difference(a: &[f64], b: &[f64], n: usize, keep: &dyn Fn(usize) -> bool) -> f64 {
    let mut e = 0.0f64;
    for i in (0..n).filter(|&i| keep(i)) {
        for j in (0..n).filter(|&j| keep(j)) {
            e = e.max((a[i * n + j] - b[i * n + j]).abs());
        }
    }
    e
}

#[test]
fn generated_jacobian_matches_richardson_and_the_generic_under_every_law() {
    for f in NONLINEAR.iter().filter(|f| !has_observer(**f)) {
        let base = model_of(*f);
        let nl = Nonlinear::new(&base);
        let np = nl.layout.n_pos();
        let n = 2 * np;
        // The held entries (not read by the generated code, rows and columns zero there).
        let mut held: Vec<usize> = nl.locked.iter().map(|&i| np + i).collect();
        if base.is_planar() {
            held.extend(out_of_plane(base.bodies.len()));
        }
        let keep = |i: usize| !held.contains(&i);
        let states: Vec<(f64, Vec<f64>)> = (300..304u64)
            .map(|s| {
                (
                    0.7 * (s - 300) as f64,
                    random_nonlinear_state(&base, &nl, s),
                )
            })
            .collect();
        for (what, model) in jacobian_laws(&base, &nl, &states) {
            let opts = |control: bool| Options {
                control: Some(control),
                ..Options::default()
            };
            let mut gen: Vec<_> = [true, false]
                .map(|c| f.dynamics(&model, &opts(c)).unwrap())
                .into();
            let mut generic: Vec<_> = [true, false]
                .map(|c| Solution::new(&model, SolutionKind::Nonlinear, &opts(c)).dynamics)
                .into();
            // Worst, over the states, with the control on / off: vs Richardson, vs the generic;
            // the law's part (on minus off) vs the generic's and Richardson's, relative to its
            // own largest entry; and that part's size relative to the Jacobian's.
            let (mut w_fd, mut w_exact) = ([0.0f64; 2], [0.0f64; 2]);
            let (mut w_law, mut w_law_fd, mut share) = (0.0f64, 0.0f64, 0.0f64);
            let (mut mixed, mut n_sat) = (0, 0);
            for (seed, (t, x)) in states.iter().enumerate() {
                let t = *t;
                if let Some(limit) = model.force_limit {
                    let u = unlimited_forces(&model, &nl, t, x);
                    let k = u.iter().filter(|u| u.abs() > limit).count();
                    n_sat += k;
                    mixed += usize::from(k > 0 && k < u.len());
                }
                let mut j = [vec![0.0; n * n], vec![0.0; n * n]];
                let mut fd = [Vec::new(), Vec::new()];
                let mut exact = [vec![0.0; n * n], vec![0.0; n * n]];
                for c in 0..2 {
                    gen[c].begin_segment(t, t + 0.01);
                    generic[c].begin_segment(t, t + 0.01);
                    assert!(
                        gen[c].jacobian(t, x, &mut j[c]).unwrap(),
                        "{} {what}: no generated Jacobian",
                        f.name()
                    );
                    // Two independent references: Richardson-extrapolated central
                    // differences of the generated right-hand side, and the generic assembly
                    // on dual numbers (its own law object and sensors).
                    fd[c] = richardson_jacobian(gen[c].as_mut(), t, x, 1e-4).unwrap();
                    assert!(generic[c].jacobian(t, x, &mut exact[c]).unwrap());
                    // Held rows of the generated Jacobian are zero.
                    for &i in held.iter().filter(|&&i| i >= np) {
                        assert!(j[c][i * n..(i + 1) * n].iter().all(|v| *v == 0.0));
                    }
                }
                let scale = kept_difference(&fd[0], &vec![0.0; n * n], n, &keep);
                for c in 0..2 {
                    let e = kept_difference(&j[c], &fd[c], n, &keep) / scale;
                    let e_exact = kept_difference(&j[c], &exact[c], n, &keep) / scale;
                    w_fd[c] = w_fd[c].max(e);
                    w_exact[c] = w_exact[c].max(e_exact);
                    assert!(
                        e < 1e-6 && e_exact < 1e-10,
                        "{} {what} control {} seed {seed}: the Jacobian differs from Richardson \
                         differences by {e:.2e}, from the generic one ({}) by {e_exact:.2e}",
                        f.name(),
                        c == 0,
                        generic[c].jacobian_kind()
                    );
                }
                let part = |a: &[Vec<f64>; 2]| -> Vec<f64> {
                    a[0].iter().zip(&a[1]).map(|(p, q)| p - q).collect()
                };
                let (law, law_exact, law_fd) = (part(&j), part(&exact), part(&fd));
                let size = kept_difference(&law_exact, &vec![0.0; n * n], n, &keep);
                share = share.max(size / scale);
                if size > 0.0 {
                    let e = kept_difference(&law, &law_exact, n, &keep) / size;
                    let e_fd = kept_difference(&law, &law_fd, n, &keep) / size;
                    w_law = w_law.max(e);
                    w_law_fd = w_law_fd.max(e_fd);
                    // A difference of two Jacobians: besides 1e-8 of itself, its error may be
                    // rounding of the whole, 1e-12 of the Jacobian's largest entry (the wholes
                    // agree to 1e-10 of it, above). Richardson's part carries the differences'
                    // error of the whole (1e-8 of its largest entry) over a part of 1e-5 of it:
                    // up to 1e-3 of the part in principle, up to 1.1e-5 measured.
                    assert!(
                        (e < 1e-8 || e * size < 1e-12 * scale) && e_fd < 1e-4,
                        "{} {what} seed {seed}: the law's part of the Jacobian differs from \
                         the generic one's by {e:.2e}, from Richardson's by {e_fd:.2e} of its \
                         largest entry",
                        f.name()
                    );
                }
            }
            let sat = match model.force_limit {
                Some(_) => format!(
                    " [{n_sat} of {} forces saturated, {mixed} of {} states mixed]",
                    states.len() * model.actuators.len(),
                    states.len()
                ),
                None => String::new(),
            };
            println!(
                "{} {what}{sat}: generated Jacobian vs Richardson FD of the generated rhs \
                 {:.2e} (control on) / {:.2e} (off), vs the generic exact one: {:.2e} / {:.2e} \
                 (relative to the largest entry); the law's part (on - off, {share:.2e} of the \
                 largest entry) vs the generic's {w_law:.2e}, vs Richardson's {w_law_fd:.2e} \
                 (relative to its largest entry)",
                f.name(),
                w_fd[0],
                w_fd[1],
                w_exact[0],
                w_exact[1]
            );
            if what.contains("force_limit") && !what.starts_with("as shipped") {
                // Some forces saturated and some not: within one state (several actuators),
                // else over the states (one actuator).
                let total = states.len() * model.actuators.len();
                assert!(
                    mixed > 0 || (model.actuators.len() == 1 && n_sat > 0 && n_sat < total),
                    "{} {what}: no state mixes saturated forces",
                    f.name()
                );
            }
            if what.contains("no force limit") {
                assert!(share > 0.0, "{} {what}: the law does not enter", f.name());
            }
        }
    }
}

/// Integrates `d` from `x0` over `grid`: the end state and the statistics.
fn run_to_end(
    d: &mut dyn Dynamics,
    x0: &[f64],
    grid: &[f64],
    settings: &Settings,
) -> (Vec<f64>, Stats) {
    let mut end = Vec::new();
    let st = integrate(d, x0, grid, settings, &mut |_, x| {
        end = x.to_vec();
        Ok(())
    })
    .unwrap();
    (end, st)
}

// The generated scene without its Jacobian: TR-BDF2 forms it by finite differences.
use flexmb_runtime::dynamics::WithoutJacobian as NoJacobian;

#[test]
fn trbdf2_on_the_stiff_beam_with_the_generated_jacobian_agrees_with_finite_differences() {
    let f = flexmb::generated::find("stiff_beam").unwrap();
    let model = model_of(f);
    let sim = &model.simulation;
    let settings = Settings::new(IntegratorKind::TrBdf2, sim.rtol, sim.atol, sim.dt);
    let grid = output_grid(sim.t_end, sim.output_step);
    let x0 = Solution::new(&model, SolutionKind::Nonlinear, &Options::default()).x0;
    let run = |d: &mut dyn Dynamics| run_to_end(d, x0.as_slice(), &grid, &settings);
    let (a, sa) = run(f.dynamics(&model, &Options::default()).unwrap().as_mut());
    let (b, sb) = run(&mut NoJacobian(
        f.dynamics(&model, &Options::default()).unwrap(),
    ));
    let q0 = Nonlinear::new(&model).layout.q(0);
    let diff = (q0..q0 + 20).fold(0.0f64, |m, i| m.max((a[i] - b[i]).abs()));
    let q_end = (q0..q0 + 20).fold(0.0f64, |m, i| m.max(b[i].abs()));
    println!(
        "stiff_beam trbdf2 (rtol {}, atol {}), generated Jacobian: {} steps, {} rejected, {} rhs, \
         {} Jacobians; finite-difference Jacobian: {} steps, {} rejected, {} rhs, {} Jacobians; \
         end q differ by {diff:.2e} m (largest |q| at the end {q_end:.2e} m)",
        sim.rtol,
        sim.atol,
        sa.steps,
        sa.rejected,
        sa.rhs_evals,
        sa.jacobian_evals,
        sb.steps,
        sb.rejected,
        sb.rhs_evals,
        sb.jacobian_evals
    );
    assert!(sa.jacobian_evals >= 1 && sb.jacobian_evals >= 1);
    // The same answer to well within the tolerance.
    assert!(diff < 0.1 * sim.rtol * q_end + sim.atol, "{diff}");
}

/// The generic totals of `x` flattened in the `states.csv` column order (without `t`).
fn generic_row(fo: &FirstOrder, x: &[f64]) -> Vec<f64> {
    fo.totals(x).iter().flat_map(|b| b.columns()).collect()
}

/// The allocation-free totals (`first_order::Totals`, the output of `--path generated`) equal
/// the generic `FirstOrder::totals` column by column at random perturbed states, on every
/// shipped model and in both first-order forms.
#[test]
fn allocation_free_totals_equal_the_generic_totals() {
    use flexmb_runtime::first_order::Totals;
    let mut worst = 0.0f64;
    for f in PERTURBED {
        let model = model_of(*f);
        let form = f.form().expect("a perturbed entry has a form");
        let fo = FirstOrder::new(&model, form);
        let mut fast = Totals::new(&fo);
        for seed in 0..20 {
            let x = random_perturbed_state(&model, form, 100 + seed);
            let reference = generic_row(&fo, &x);
            let mut row = vec![f64::NAN; fast.width()];
            fast.write(&x, &mut row);
            assert_eq!(row.len(), reference.len(), "{}: columns", f.name());
            // Each column against its own magnitude (positions of metres, rates of order 1).
            for (i, (a, b)) in row.iter().zip(&reference).enumerate() {
                let d = (a - b).abs() / b.abs().max(1.0);
                worst = worst.max(d);
                assert!(
                    d <= 1e-12,
                    "{} {form:?} seed {seed}: column {i}: {a} vs generic {b}",
                    f.name()
                );
            }
        }
    }
    println!("allocation-free totals vs FirstOrder::totals: largest difference {worst:.1e}");
}

/// The largest `|a - b|` over the block `rows x cols` of two row-major `n x n` Jacobians,
/// relative to the largest `|b|` of the block.
/// Rows and columns in `held` are left out.
fn block_difference(
    a: &[f64],
    b: &[f64],
    n: usize,
    rows: std::ops::Range<usize>,
    cols: std::ops::Range<usize>,
    held: &[usize],
) -> (f64, f64) {
    let (mut e, mut scale) = (0.0f64, 0.0f64);
    for i in rows.filter(|i| !held.contains(i)) {
        for j in cols.clone().filter(|j| !held.contains(j)) {
            e = e.max((a[i * n + j] - b[i * n + j]).abs());
            scale = scale.max(b[i * n + j].abs());
        }
    }
    (e / scale.max(f64::MIN_POSITIVE), scale)
}

#[test]
fn generated_perturbed_jacobian_matches_richardson_and_the_generic_exact_jacobian() {
    for f in PERTURBED.iter().filter(|f| !has_observer(**f)) {
        let model = model_of(*f);
        let form = f.form().unwrap();
        let n0 = 6 * (model.bodies.len() + 1);
        for control in [true, false] {
            let opts = Options {
                control: Some(control),
                torque_scale: 1.5,
                first_order: Some(form),
            };
            let mut gen = f.dynamics(&model, &opts).unwrap();
            let mut generic = Solution::new(&model, SolutionKind::Perturbed, &opts).dynamics;
            let n = gen.dim();
            let (mut w_fd, mut w_exact, mut w_zero) = (0.0f64, 0.0f64, 0.0f64);
            for seed in 500..503 {
                let t = 0.9 * (seed - 500) as f64;
                let x = random_perturbed_state(&model, form, seed);
                gen.begin_segment(t, t + 0.01);
                generic.begin_segment(t, t + 0.01);
                // The held entries (a planar scene's out-of-plane coordinates, locked
                // velocities): exactly 0 in the random state and not read by the generated
                // code, whose rows and columns are 0 there; the generic solution's derivatives
                // through them are not, and do not enter the run.
                let held: Vec<usize> = (0..n).filter(|&i| x[i] == 0.0).collect();
                let mut jac = vec![0.0; n * n];
                // hub_arm_3d's is over the generator's size limit and left out: its implicit
                // integrators difference the generated rhs, and the scene says so.
                if gen.jacobian_kind() == JacobianKind::FiniteDifferences {
                    assert!(!gen.jacobian(t, &x, &mut jac).unwrap());
                    assert_eq!(f.name(), "hub_arm_3d", "only hub_arm_3d's is left out");
                    println!(
                        "{} {form:?}: Jacobian left out (finite differences)",
                        f.name()
                    );
                    break;
                }
                assert!(
                    gen.jacobian(t, &x, &mut jac).unwrap(),
                    "{} {form:?}: no generated perturbed Jacobian",
                    f.name()
                );
                // Independent reference 1: Richardson-extrapolated central differences of the
                // generated right-hand side.
                let fd = richardson_jacobian(gen.as_mut(), t, &x, 1e-4).unwrap();
                let (e_fd, _) = block_difference(&jac, &fd, n, 0..n, 0..n, &held);
                // Independent reference 2: the generic solution's exact Jacobian (dual
                // numbers through its own assembly of eqs. 30-79): the first-order block
                // `A(t) + B du/dx1` (eq. 78) and the zero-order columns, every row.
                let mut exact = vec![0.0; n * n];
                assert!(generic.jacobian(t, &x, &mut exact).unwrap());
                let (e_exact, _) = block_difference(&jac, &exact, n, n0..n, n0..n, &held);
                let (e_zero, _) = block_difference(&jac, &exact, n, 0..n, 0..n0, &held);
                w_fd = w_fd.max(e_fd);
                w_exact = w_exact.max(e_exact);
                w_zero = w_zero.max(e_zero);
                // The paper's form solves a poorly conditioned projected system (its rhs
                // agrees with the generic one to 1e-9, above); the free-joint form is clean.
                let (exact_bound, zero_bound) = match form {
                    FirstOrderForm::FreeJoint => (1e-10, 1e-9),
                    FirstOrderForm::Paper => (5e-9, 2e-8),
                };
                assert!(
                    e_fd < 1e-6 && e_exact < exact_bound && e_zero < zero_bound,
                    "{} {form:?} control {control} seed {seed}: vs Richardson {e_fd:.2e}, vs \
                     the generic first-order block {e_exact:.2e}, zero-order columns \
                     {e_zero:.2e}",
                    f.name()
                );
            }
            let on = if control { "on" } else { "off" };
            println!(
                "{} {form:?} control {on} (model law {:?}): generated perturbed Jacobian vs Richardson FD \
                 {w_fd:.2e}; vs the generic exact Jacobian: first-order block {w_exact:.2e}, \
                 zero-order columns {w_zero:.2e} (relative to the \
                 largest entry of each block)",
                f.name(),
                model.control.law
            );
        }
    }
}

#[test]
fn implicit_methods_on_the_stiff_beam_perturbed_with_the_generated_jacobian() {
    let model = model_of(flexmb::generated::find("stiff_beam").unwrap());
    let form = model.simulation.first_order;
    let f = flexmb::generated::find_perturbed("stiff_beam", form).unwrap();
    let sim = &model.simulation;
    let grid = output_grid(sim.t_end, sim.output_step);
    let opts = Options::default();
    let x0 = Solution::new(&model, SolutionKind::Perturbed, &opts).x0;
    for method in [IntegratorKind::TrBdf2, IntegratorKind::Esdirk4] {
        let settings = Settings::new(method, sim.rtol, sim.atol, sim.dt);
        let run = |d: &mut dyn Dynamics| run_to_end(d, x0.as_slice(), &grid, &settings);
        let (a, sa) = run(f.dynamics(&model, &opts).unwrap().as_mut());
        let (b, sb) = run(&mut NoJacobian(f.dynamics(&model, &opts).unwrap()));
        let diff = a
            .iter()
            .zip(&b)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
        let size = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        println!(
            "stiff_beam perturbed {form:?} {method:?} (rtol {}, atol {}): generated Jacobian \
             ({}): {} steps, {} rejected, {} rhs, {} Jacobians, {} LU; finite differences: {} \
             steps, {} rejected, {} rhs, {} Jacobians, {} LU; end states differ by {diff:.2e} \
             (largest |x| {size:.2e})",
            sim.rtol,
            sim.atol,
            sa.jacobian.map(|k| k.to_string()).unwrap_or_default(),
            sa.steps,
            sa.rejected,
            sa.rhs_evals,
            sa.jacobian_evals,
            sa.lu_factorizations,
            sb.steps,
            sb.rejected,
            sb.rhs_evals,
            sb.jacobian_evals,
            sb.lu_factorizations,
        );
        assert_eq!(
            sa.jacobian,
            Some(flexmb_runtime::dynamics::JacobianKind::Generated)
        );
        assert_eq!(
            sb.jacobian,
            Some(flexmb_runtime::dynamics::JacobianKind::FiniteDifferences)
        );
        assert!(sa.jacobian_evals >= 1);
        assert!(
            diff < 10.0 * (sim.rtol * size + sim.atol),
            "{method:?}: {diff:.2e}"
        );
    }
}

#[test]
fn implicit_methods_on_the_generated_nonlinear_lqr_use_the_generated_jacobian() {
    // The shipped LQR model (feedforward, force limit 1 N): the generated nonlinear Jacobian
    // chains the law's `du/dx` and answers, so the implicit methods report it and need fewer
    // right-hand sides than with finite differences.
    let f = flexmb::generated::find("three_beam_lqr").unwrap();
    let model = model_of(f);
    assert_eq!(model.control.law, ControlLaw::Lqr);
    assert!(model.force_limit.is_some());
    let opts = Options::default();
    let x0 = Solution::new(&model, SolutionKind::Nonlinear, &opts).x0;
    let grid = output_grid(1.0, 0.02);
    let (rtol, atol) = (1e-6, 1e-9);
    // The reference: DOP853 at rtol 1e-11 on the same scene.
    let tight = Settings::new(IntegratorKind::Dop853, 1e-11, 1e-13, model.simulation.dt);
    let (reference, _) = run_to_end(
        f.dynamics(&model, &opts).unwrap().as_mut(),
        x0.as_slice(),
        &grid,
        &tight,
    );
    let error = |x: &[f64]| {
        x.iter()
            .zip(&reference)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
    };
    for method in [IntegratorKind::TrBdf2, IntegratorKind::Esdirk4] {
        let settings = Settings::new(method, rtol, atol, model.simulation.dt);
        let run = |d: &mut dyn Dynamics| run_to_end(d, x0.as_slice(), &grid, &settings);
        let (a, sa) = run(f.dynamics(&model, &opts).unwrap().as_mut());
        let (b, sb) = run(&mut NoJacobian(f.dynamics(&model, &opts).unwrap()));
        let diff = a
            .iter()
            .zip(&b)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
        let size = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        println!(
            "three_beam_lqr nonlinear {method:?} 1 s (rtol {rtol}, atol {atol}): generated \
             Jacobian ({}): {} steps, {} rejected, {} rhs, {} Jacobians, {} LU; finite \
             differences ({}): {} steps, {} rejected, {} rhs, {} Jacobians, {} LU; end states \
             differ by {diff:.2e} (largest |x| {size:.2e}); vs DOP853 rtol 1e-11: \
             {:.2e} / {:.2e}",
            sa.jacobian.map(|k| k.to_string()).unwrap_or_default(),
            sa.steps,
            sa.rejected,
            sa.rhs_evals,
            sa.jacobian_evals,
            sa.lu_factorizations,
            sb.jacobian.map(|k| k.to_string()).unwrap_or_default(),
            sb.steps,
            sb.rejected,
            sb.rhs_evals,
            sb.jacobian_evals,
            sb.lu_factorizations,
            error(&a),
            error(&b),
        );
        assert_eq!(
            sa.jacobian,
            Some(flexmb_runtime::dynamics::JacobianKind::Generated)
        );
        assert_eq!(
            sb.jacobian,
            Some(flexmb_runtime::dynamics::JacobianKind::FiniteDifferences)
        );
        assert!(sa.jacobian_evals >= 1);
        // The differences cost n + 1 rhs per Jacobian, the generated Jacobian none; but with a
        // few Jacobians per run that saving is smaller than the scatter of the Newton
        // iterations between two runs whose step sequences the saturating law makes differ
        // (round-off apart). So: no more rhs than the differences' run spends outside its
        // Jacobians, within that scatter (2 %).
        let differences = (sb.jacobian_evals * (x0.len() + 1)) as f64;
        assert!(
            sa.rhs_evals as f64 <= 1.02 * (sb.rhs_evals as f64 - differences),
            "{method:?}: {} rhs with the generated Jacobian, {} with finite differences",
            sa.rhs_evals,
            sb.rhs_evals
        );
        // The saturating LQR makes the global error of both runs far larger than rtol
        // (printed: against DOP853 at rtol 1e-11); the Jacobian changes only the Newton
        // iterations, so the two runs agree to a small part of that error, and the generated
        // one is no less accurate.
        let (err_a, err_b) = (error(&a), error(&b));
        assert!(
            diff < 0.1 * err_b && err_a < 1.5 * err_b,
            "{method:?}: runs differ by {diff:.2e}, errors {err_a:.2e} (generated) and \
             {err_b:.2e} (finite differences), largest |x| {size:.2e}"
        );
    }
}
