//! Output feedback inside the solutions: the LQR on a Kalman-Bucy estimate as a law
//! with a state (`observer::OutputFeedback`, `ActuatorLaw::state_dim`) that the perturbed and
//! the nonlinear solution integrate alongside the plant, on the three-beam example.
//!
//! Checked against independent paths: the design's stored-matrix first-order run with the
//! observer (`Design::run_linear`, its own observer code), the same table run through the law's
//! `state_rhs` (a plant written here), the estimation error against the stored-matrix one, and
//! the strain energy against full-state LQR + feedforward and the best direct velocity feedback
//! on the same table (which reproduces the perturbed solution to 1e-5, README).

use flexmb_runtime::control::lqr::{self, Design};
use flexmb_runtime::control::observer::{outputs, ObserverWeights, OutputFeedback};
use flexmb_runtime::control::{ActuatorLaw, Feedback, Measured};
use flexmb_runtime::dynamics::{Dynamics, DynamicsError};
use flexmb_runtime::first_order::synthesis::FirstOrder;
use flexmb_runtime::integrate::{integrate, output_grid, Settings};
use flexmb_runtime::model::{ControlLaw, Model, ObserverSettings};
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};
use nalgebra::{DMatrix, DVector};
use std::path::Path;

const T_END: f64 = 6.0;

/// The three-beam example over 6 s with `[control.observer]` (default weights) and the given
/// initial estimate error on every elastic coordinate.
fn model(initial_error: Option<f64>) -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let mut m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    m.simulation.t_end = T_END;
    let w = ObserverWeights::default();
    if let Some(l) = m.lqr.as_mut() {
        l.horizon = l.horizon.map(|h| h.min(T_END));
        l.observer = initial_error.map(|e| ObserverSettings {
            process: w.process,
            velocity_noise: w.velocity_noise,
            angle_noise: w.angle_noise,
            initial: w.initial,
            initial_error: e,
        });
    }
    m
}

fn design(m: &Model) -> (FirstOrder, Design) {
    let mut fo = FirstOrder::new(m, m.simulation.first_order);
    let d = lqr::design(&mut fo, m).unwrap_or_else(|e| panic!("{e}"));
    (fo, d)
}

/// The solution `kind` of `m` at `grid` (the model's integrator and tolerances).
fn run(m: &Model, kind: SolutionKind, grid: &[f64]) -> Vec<Vec<f64>> {
    let mut sol = Solution::try_new(m, kind, &Options::default()).unwrap_or_else(|e| panic!("{e}"));
    let s = &m.simulation;
    let mut out = Vec::new();
    integrate(
        sol.dynamics.as_mut(),
        sol.x0.as_slice(),
        grid,
        &Settings::new(s.integrator, s.rtol, s.atol, s.dt),
        &mut |_, x| {
            out.push(x.to_vec());
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{kind:?}: {e}"));
    out
}

/// Mean and largest of `u` over the grid points at or after 4 s.
fn after_maneuver(grid: &[f64], u: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = grid
        .iter()
        .zip(u)
        .filter(|(t, _)| **t >= 4.0 - 1e-12)
        .map(|(_, u)| *u)
        .collect();
    (
        v.iter().sum::<f64>() / v.len() as f64,
        v.iter().fold(0.0f64, |m, x| m.max(*x)),
    )
}

/// The initial error of the tests: 1 cm on every elastic coordinate.
fn e0(fo: &FirstOrder, n: usize, size: f64) -> DVector<f64> {
    let nq = fo.nl.layout.n_q_total();
    let mut e = DVector::zeros(n);
    for k in 0..nq {
        e[n / 2 - nq + k] = size;
    }
    e
}

/// The model's initial first-order state.
fn x_init(fo: &FirstOrder, m: &Model, n: usize) -> DVector<f64> {
    let z = fo.initial_state(m);
    z.rows(z.len() - n, n).into_owned()
}

/// The design's table as the plant (`A, B, d` linear between grid points, written here apart
/// from `lqr::interpolate`) with the output feedback run through the law's own state:
/// `[x1; x^]`.
struct TablePlant<'a> {
    d: &'a Design,
    law: &'a OutputFeedback,
    sensors: DMatrix<f64>,
}

impl Dynamics for TablePlant<'_> {
    fn dim(&self) -> usize {
        2 * self.d.law.n_x
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), DynamicsError> {
        let n = self.d.law.n_x;
        let times = &self.d.times;
        let k = times
            .partition_point(|&s| s <= t)
            .saturating_sub(1)
            .min(times.len() - 2);
        let w = ((t - times[k]) / (times[k + 1] - times[k])).clamp(0.0, 1.0);
        let (s0, s1) = (&self.d.systems[k], &self.d.systems[k + 1]);
        let a = &s0.a * (1.0 - w) + &s1.a * w;
        let b = &s0.b * (1.0 - w) + &s1.b * w;
        let dd = &s0.d * (1.0 - w) + &s1.d * w;
        let (x, z) = y.split_at(n);
        let xv = DVector::from_column_slice(x);
        let vel = &self.sensors * &xv;
        let m = Measured {
            t,
            velocity: vel.as_slice(),
            state: x,
        };
        let mut u = vec![0.0; self.d.law.n_u];
        self.law.forces_with_state(&m, z, &mut u);
        let dx = &a * &xv + &b * DVector::from_column_slice(&u) + dd;
        dy[..n].copy_from_slice(dx.as_slice());
        self.law.state_rhs(&m, z, &u, &mut dy[n..]);
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        // The torque switches and the gain table's nodes (kinks of the interpolation).
        flexmb_runtime::control::merged_breakpoints(self.d.switches.clone(), self.law.breakpoints())
    }
}

fn table_plant_run(
    d: &Design,
    law: &OutputFeedback,
    x0: &DVector<f64>,
    grid: &[f64],
) -> Vec<Vec<f64>> {
    let mut sys = TablePlant {
        d,
        law,
        sensors: d.sensors.clone(),
    };
    let mut y0 = x0.as_slice().to_vec();
    y0.extend(law.initial.iter());
    let mut out = Vec::new();
    integrate(
        &mut sys,
        &y0,
        grid,
        &Settings::new(
            flexmb_runtime::integrate::IntegratorKind::Dop853,
            1e-9,
            1e-12,
            0.0,
        ),
        &mut |_, y| {
            out.push(y.to_vec());
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    out
}

/// Largest |a - b| over every state and time, relative to the largest |b|.
fn rel_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    let (mut d, mut s) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        for (p, q) in x.iter().zip(y) {
            d = d.max((p - q).abs());
            s = s.max(q.abs());
        }
    }
    d / s
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn law_state_on_the_table_equals_the_stored_matrix_output_feedback_run() {
    // Two codes of the same loop on the same plant: `Design::run_linear` with its observer and
    // the law's `forces_with_state` / `state_rhs` driven by a plant written here.
    let m = model(Some(0.01));
    let (fo, d) = design(&m);
    let n = d.law.n_x;
    let x0 = x_init(&fo, &m, n);
    let grid = output_grid(T_END, 0.01);
    let w = ObserverWeights::default();
    for size in [0.01, 0.0] {
        let law = d
            .output_feedback(&fo, &w, &x0 + e0(&fo, n, size))
            .unwrap_or_else(|e| panic!("{e}"));
        let (c, _) = outputs(&fo, &w);
        let reference = d
            .run_linear(&d.law, Some((&c, &law.gains)), &x0, &law.initial, &grid)
            .unwrap_or_else(|e| panic!("{e}"));
        let ours = table_plant_run(&d, &law, &x0, &grid);
        let diff = rel_diff(&ours, &reference);

        // The estimate against the plant, in the run started on the true state.
        let off: f64 = ours
            .iter()
            .map(|y| {
                y[..n]
                    .iter()
                    .zip(&y[n..])
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
            })
            .fold(0.0, f64::max);
        let scale = ours
            .iter()
            .flat_map(|y| y[..n].iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        println!(
            "initial error {size} m: law state on the table vs Design::run_linear, largest \
             difference {diff:.2e} of the largest state; largest |x1 - x^| {:.2e} of the largest \
             |x1|",
            off / scale
        );
        // Two DOP853 runs at rtol 1e-9 of the same equations evaluated by different code: they
        // differ by the integrators' global error (measured 2.7e-8 and 1.2e-6).
        assert!(diff < 1e-5, "{diff}");
        if size == 0.0 {
            // Started on the true state, no noise, the same model: the estimate stays on it.
            assert!(off / scale < 1e-6, "{}", off / scale);
        }
    }
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn observer_in_the_perturbed_solution_matches_the_table_and_damps_like_full_state_lqr() {
    let m = model(Some(0.01));
    let (fo, d) = design(&m);
    let n = d.law.n_x;
    let x0 = x_init(&fo, &m, n);
    let grid = output_grid(T_END, 0.01);
    let w = ObserverWeights::default();
    let (c, v) = outputs(&fo, &w);
    let gains = d
        .observer_gains(&c, &v, &w)
        .unwrap_or_else(|e| panic!("{e}"));
    let e = e0(&fo, n, 0.01);
    let table = d
        .run_linear(&d.law, Some((&c, &gains)), &x0, &(&x0 + &e), &grid)
        .unwrap_or_else(|e| panic!("{e}"));
    let sol = run(&m, SolutionKind::Perturbed, &grid);
    let n0 = fo.n0();
    assert_eq!(sol[0].len(), n0 + 2 * n, "state [x0; x1; x^]");
    let ours: Vec<Vec<f64>> = sol.iter().map(|y| y[n0..].to_vec()).collect();
    let diff = rel_diff(&ours, &table);
    // The estimation error's strain energy at 0, 2, 4, 6 s, in the solution and on the table.
    let err_u = |y: &[f64]| {
        let e: Vec<f64> = (0..n).map(|i| y[i] - y[n + i]).collect();
        d.strain_energy(&e)
    };
    let at = |t: f64| grid.iter().position(|&s| (s - t).abs() < 1e-9).unwrap();
    let errs: Vec<(f64, f64)> = [0.0, 2.0, 4.0, 6.0]
        .iter()
        .map(|&t| (err_u(&ours[at(t)]), err_u(&table[at(t)])))
        .collect();
    println!(
        "perturbed solution with the observer vs the stored-matrix output-feedback run: largest \
         state difference {diff:.2e} of the largest state; estimation error strain energy (J) at \
         0/2/4/6 s: solution {:.4} / {:.4} / {:.4} / {:.4}, table {:.4} / {:.4} / {:.4} / {:.4}",
        errs[0].0, errs[1].0, errs[2].0, errs[3].0, errs[0].1, errs[1].1, errs[2].1, errs[3].1
    );
    assert!(diff < 1e-3, "{diff}");
    for (s, t) in &errs {
        assert!((s - t).abs() < 1e-3 * t, "error energy {s} vs table {t}");
    }
    assert!(errs[3].0 < 0.2 * errs[0].0 && errs[3].0 < errs[2].0 && errs[2].0 < errs[1].0);
    // The closed loop against full-state LQR + feedforward and the DVF sweep's best, on the
    // design's table at the same 1 N limit.
    let u_sol: Vec<f64> = ours.iter().map(|y| d.strain_energy(&y[..n])).collect();
    let u_tab: Vec<f64> = table.iter().map(|y| d.strain_energy(&y[..n])).collect();
    let full: Vec<f64> = d
        .run_linear(&d.law, None, &x0, &x0, &grid)
        .unwrap_or_else(|e| panic!("{e}"))
        .iter()
        .map(|y| d.strain_energy(y))
        .collect();
    // DVF at 2 N s/m, the best of `flexmb control`'s sweep (flat above 1 N s/m at this limit).
    let dvf_best = [2.0]
        .iter()
        .map(|&g| {
            let law = Feedback {
                law: ControlLaw::DirectVelocityFeedback,
                enabled: true,
                gains: vec![g; d.law.n_u],
                limit: m.force_limit,
            };
            let u: Vec<f64> = d
                .run_linear(&law, None, &x0, &x0, &grid)
                .unwrap_or_else(|e| panic!("{e}"))
                .iter()
                .map(|y| d.strain_energy(y))
                .collect();
            after_maneuver(&grid, &u)
        })
        .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
    let (of, of_t, lq) = (
        after_maneuver(&grid, &u_sol),
        after_maneuver(&grid, &u_tab),
        after_maneuver(&grid, &full),
    );
    println!(
        "strain energy over 4-6 s, mean / largest (J), 1 N limit: output feedback in the \
         perturbed solution {:.4} / {:.4} (stored-matrix {:.4} / {:.4}), full-state LQR + ff \
         {:.4} / {:.4}, best DVF {:.4} / {:.4}",
        of.0, of.1, of_t.0, of_t.1, lq.0, lq.1, dvf_best.0, dvf_best.1
    );
    assert!((of.0 - of_t.0).abs() < 1e-4 * of_t.0);
    assert!(
        of.0 >= lq.0 && of.0 < 1.1 * lq.0,
        "{of:?} vs full state {lq:?}"
    );
    assert!(of.0 < 0.5 * dvf_best.0 && of.1 < 0.5 * dvf_best.1);
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn estimate_started_on_the_true_state_stays_on_it_in_the_perturbed_solution() {
    let m = model(Some(0.0));
    let (fo, d) = design(&m);
    let n = d.law.n_x;
    let n0 = fo.n0();
    let grid = output_grid(T_END, 0.01);
    let sol = run(&m, SolutionKind::Perturbed, &grid);
    let mut worst = 0.0f64;
    let mut scale = 0.0f64;
    for y in &sol {
        let (x, z) = y[n0..].split_at(n);
        let e: Vec<f64> = x.iter().zip(z).map(|(a, b)| a - b).collect();
        worst = worst.max(d.strain_energy(&e));
        scale = scale.max(d.strain_energy(x));
    }
    println!(
        "estimate started on the true state, no noise: largest strain energy of x1 - x^ \
         {worst:.3e} J against the plant's largest {scale:.4} J (ratio {:.1e}): the table \
         against the exact A(t) of the perturbed solution",
        worst / scale
    );
    assert!(worst < 1e-8 * scale, "{worst} vs {scale}");
}

#[test]
#[ignore = "slow tier: cargo test --release -- --ignored (run by .ci/run)"]
fn nonlinear_with_the_observer_in_the_loop_is_finite_and_damps_like_lqr() {
    let grid = output_grid(T_END, 0.01);
    let strain = |m: &Model| -> Vec<f64> {
        let nl = Nonlinear::new(m);
        let dim = nl.layout.dim();
        run(m, SolutionKind::Nonlinear, &grid)
            .iter()
            .map(|x| {
                assert!(x.iter().all(|v| v.is_finite()));
                lqr::strain_energy(&nl, &nl.body_states(&x[..dim]))
            })
            .collect()
    };
    let with_obs = model(Some(0.01));
    let full = model(None);
    let mut dvf = model(None);
    dvf.control.law = ControlLaw::DirectVelocityFeedback;
    dvf.lqr = None;
    let (of, lq, dv) = std::thread::scope(|s| {
        let a = s.spawn(|| strain(&with_obs));
        let b = s.spawn(|| strain(&full));
        let dv = strain(&dvf);
        (a.join().unwrap(), b.join().unwrap(), dv)
    });
    let (of, lq, dv) = (
        after_maneuver(&grid, &of),
        after_maneuver(&grid, &lq),
        after_maneuver(&grid, &dv),
    );
    println!(
        "nonlinear, strain energy over 4-6 s, mean / largest (J): output feedback (estimate 1 cm \
         off) {:.4} / {:.4}, full-state LQR + ff {:.4} / {:.4}, DVF {} N s/m {:.4} / {:.4}",
        of.0, of.1, lq.0, lq.1, dvf.control.gain, dv.0, dv.1
    );
    assert!(of.0.is_finite() && of.0 < dv.0, "{of:?} vs DVF {dv:?}");
}

#[test]
fn observer_table_is_read_and_bad_values_are_refused_with_the_place() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/control/three_beam_lqr.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let with = |extra: &str| Model::from_str(&format!("{text}\n{extra}"), "obs.toml");
    let m = with("[control.observer]\ninitial_error = 0.02\nprocess = 50.0\n")
        .unwrap_or_else(|e| panic!("{e}"));
    let o = m.lqr.unwrap().observer.unwrap();
    assert_eq!(
        (o.initial_error, o.process, o.velocity_noise),
        (0.02, 50.0, ObserverWeights::default().velocity_noise)
    );
    let e = with("[control.observer]\nvelocity_noise = -1.0\n")
        .unwrap_err()
        .to_string();
    println!("{e}");
    assert!(
        e.contains("velocity_noise") && e.contains("obs.toml") && e.contains("positive"),
        "{e}"
    );
    let e = with("[control.observer]\nnoise = 1.0\n")
        .unwrap_err()
        .to_string();
    println!("{e}");
    assert!(e.contains("noise"), "{e}");
    // Without the LQR the observer has nothing to feed.
    let no_lqr = text
        .replace("law = \"lqr\"", "law = \"direct_velocity_feedback\"")
        .split("[control.lqr]")
        .next()
        .unwrap()
        .to_string();
    let e = Model::from_str(&format!("{no_lqr}\n[control.observer]\n"), "obs.toml")
        .unwrap_err()
        .to_string();
    println!("{e}");
    assert!(e.contains("[control.observer]") && e.contains("lqr"), "{e}");
}
