//! The exponential integrator (ETDRK4, `runtime/src/integrate/etdrk4.rs`) against closed-form
//! solutions and a stiff shipped scene: exact on a linear system with piecewise-constant forcing
//! at any step, order 4 on a nonlinear problem off stiffness and 3 on it at `lambda h` in the
//! thousands, and stable at the maneuver's step on the stiff appendage, where RK4 at the same
//! step diverges.

use flexmb_runtime::dynamics::{Dynamics, DynamicsError};
use flexmb_runtime::integrate::{integrate, output_grid, IntegrateError, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::nonlinear::Nonlinear;
use flexmb_runtime::solution::{Options, Solution, SolutionKind};

mod common;
use common::Oscillator;

fn fixed(method: IntegratorKind, dt: f64) -> Settings {
    Settings::new(method, 0.0, 0.0, dt)
}

/// Runs `sys` from `x0` over `grid`; the state at every output time.
fn run(
    sys: &mut dyn Dynamics,
    x0: &[f64],
    grid: &[f64],
    s: &Settings,
) -> Result<Vec<Vec<f64>>, IntegrateError> {
    let mut rows = Vec::new();
    integrate(sys, x0, grid, s, &mut |_, x| {
        rows.push(x.to_vec());
        Ok(())
    })?;
    Ok(rows)
}

/// Whether a run stopped non-finite or ended beyond any physical size (`1e6`).
fn blew_up(r: Result<Vec<Vec<f64>>, IntegrateError>) -> bool {
    match r {
        Err(IntegrateError::NonFinite { .. }) => true,
        Ok(rows) => rows.iter().flatten().any(|v| v.abs() > 1e6),
        Err(_) => false,
    }
}

/// `x'' = -w^2 x + F(t)` is `L x` plus a forcing that is constant between the switches, so the
/// method is exact there at any step (its weights sum to `h phi_1(hL)`): at `w h = 100` the
/// states match the closed form to round-off, where RK4 at the same step blows up.
#[test]
fn a_stiff_oscillator_with_a_bang_bang_force_is_exact_at_any_step() {
    let w = 1e3;
    let make = || Oscillator {
        w,
        f: w * w, // static deflection 1
        t_s: 1.3,
        mid: None,
    };
    let grid = output_grid(2.0, 0.1);
    let rows = run(
        &mut make(),
        &[0.0, 0.0],
        &grid,
        &fixed(IntegratorKind::Etdrk4, 0.1),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let exact = make();
    let mut worst = 0.0f64;
    for (t, x) in grid.iter().zip(&rows) {
        let e = exact.exact(*t);
        // Scales: the static deflection (1) and the velocity amplitude (w).
        worst = worst.max((x[0] - e[0]).abs()).max((x[1] - e[1]).abs() / w);
    }
    println!(
        "etdrk4 at w h = {}: largest error {worst:.2e} of the amplitude",
        w * 0.1
    );
    // Round-off of the matrix functions' few squarings (`w h / 2 = 50`, spectral radius).
    assert!(worst < 1e-11, "{worst:e}");
    assert!(blew_up(run(
        &mut make(),
        &[0.0, 0.0],
        &grid,
        &fixed(IntegratorKind::Rk4, 0.1)
    )));
}

/// A stiff component driven by a nonlinear function of a slow one:
/// `x' = -lambda x + y^2`, `y' = -y + cos t` from `y(0) = 1/2` and the `x(0)` without a fast
/// transient. Exactly `y = (cos t + sin t) / 2`, so `y^2 = (1 + sin 2t) / 4` and
/// `x = 1 / (4 lambda) + a sin 2t + b cos 2t`, `a = lambda / (4 (lambda^2 + 4))`,
/// `b = -1 / (2 (lambda^2 + 4))`. The stiff part's forcing has derivatives independent of
/// `lambda`, the setting of the method's stiff order (Hochbruck & Ostermann 2005): a forcing of
/// order `lambda` (Prothero-Robinson, `x' = -lambda (x - g) + g'`) is known to lower it. Its
/// Jacobian is left to the integrator (central differences at the start).
struct Driven {
    lambda: f64,
}

impl Driven {
    fn exact(&self, t: f64) -> [f64; 2] {
        let l = self.lambda;
        let (a, b) = (l / (4.0 * (l * l + 4.0)), -1.0 / (2.0 * (l * l + 4.0)));
        [
            1.0 / (4.0 * l) + a * (2.0 * t).sin() + b * (2.0 * t).cos(),
            (t.cos() + t.sin()) / 2.0,
        ]
    }
}

impl Dynamics for Driven {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = -self.lambda * x[0] + x[1] * x[1];
        dx[1] = -x[1] + t.cos();
        Ok(())
    }
}

/// The largest error over `[0, 2]` of `Driven` at each step of `steps`, each component against
/// its amplitude (`x`'s is about `1 / (4 lambda)`, `y`'s 1), and the observed orders.
fn driven_errors(lambda: f64, steps: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let grid = output_grid(2.0, 0.2);
    let x0 = Driven { lambda }.exact(0.0);
    let scale = 4.0 * lambda.max(1.0);
    let errs: Vec<f64> = steps
        .iter()
        .map(|&dt| {
            let mut sys = Driven { lambda };
            let rows = run(&mut sys, &x0, &grid, &fixed(IntegratorKind::Etdrk4, dt))
                .unwrap_or_else(|e| panic!("{e}"));
            grid.iter().zip(&rows).fold(0.0f64, |a, (t, x)| {
                let e = sys.exact(*t);
                a.max((x[0] - e[0]).abs() * scale).max((x[1] - e[1]).abs())
            })
        })
        .collect();
    let orders = errs.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
    println!(
        "lambda {lambda:e}, lambda h = {:?}: errors {:?}, observed orders {orders:.2?}",
        steps.iter().map(|h| h * lambda).collect::<Vec<_>>(),
        errs.iter().map(|e| format!("{e:.2e}")).collect::<Vec<_>>()
    );
    (errs, orders)
}

/// Order 4 where the problem is not stiff (`lambda = 1`); where it is (`lambda = 1e4`, steps up
/// to `lambda h = 2000`), order 3: Cox and Matthews' method meets the stiff order conditions of
/// order 4 only in a weakened form (Hochbruck & Ostermann 2005), and this problem shows it. RK4
/// at the smallest of those steps blows up.
#[test]
fn etdrk4_has_order_4_off_stiffness_and_3_at_lambda_h_in_the_thousands() {
    let steps = [0.2, 0.1, 0.05, 0.025];
    let (errs, orders) = driven_errors(1.0, &steps);
    assert!(errs[0] < 1e-4, "{errs:?}");
    for p in &orders {
        assert!(*p > 3.8, "observed order {p:.2} (errors {errs:?})");
    }
    let lambda = 1e4;
    let (errs, orders) = driven_errors(lambda, &steps);
    assert!(errs[0] < 1e-3, "{errs:?}");
    for p in &orders {
        assert!(
            *p > 2.8 && *p < 3.5,
            "observed order {p:.2} (errors {errs:?})"
        );
    }
    let grid = output_grid(2.0, 0.2);
    let x0 = Driven { lambda }.exact(0.0);
    assert!(blew_up(run(
        &mut Driven { lambda },
        &x0,
        &grid,
        &fixed(IntegratorKind::Rk4, 0.025)
    )));
}

/// The stiff appendage's nonlinear solution over the torque's rise (2 s): ETDRK4 at a quarter of
/// the output step (12.5 ms, where the appendage's clamped modes reach 7.6e3 rad/s) takes a tenth
/// of the steps of DP45 at the file's tolerance (held below 3.1e-4 s) and follows DOP853 at rtol
/// 1e-10 (the reference) closer than DP45 does; RK4 at that step diverges.
#[test]
fn etdrk4_steps_the_stiff_appendage_at_the_maneuvers_pace() {
    let path = format!(
        "{}/../models/stiff_appendage.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let m = Model::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let lay = Nonlinear::new(&m).layout;
    let (q0, nq) = (lay.q(0), lay.n_q_total());
    let sim = &m.simulation;
    let grid = output_grid(2.0, sim.output_step);
    let dt = sim.output_step / 4.0;
    let go = |s: &Settings| {
        let mut sol = Solution::new(&m, SolutionKind::Nonlinear, &Options::default());
        let mut st = None;
        let mut rows = Vec::new();
        let r = integrate(
            sol.dynamics.as_mut(),
            sol.x0.as_slice(),
            &grid,
            s,
            &mut |_, x| {
                rows.push(x[q0..q0 + nq].to_vec());
                Ok(())
            },
        )
        .map(|stats| st = Some(stats));
        r.map(|_| (rows, st.expect("stats")))
    };
    let (qe, se) = go(&fixed(IntegratorKind::Etdrk4, dt)).unwrap_or_else(|e| panic!("{e}"));
    let (qd, sd) = go(&Settings::new(
        IntegratorKind::Dp45,
        sim.rtol,
        sim.atol,
        sim.dt,
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let (qr, _) = go(&Settings::new(IntegratorKind::Dop853, 1e-10, 1e-16, sim.dt))
        .unwrap_or_else(|e| panic!("{e}"));
    let peak = qr.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    let diff = |q: &[Vec<f64>]| {
        q.iter()
            .flatten()
            .zip(qr.iter().flatten())
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
    };
    let (de, dd) = (diff(&qe), diff(&qd));
    println!(
        "stiff_appendage over 2 s: etdrk4 dt {dt} s {} steps ({} rhs), dp45 {} steps \
         (largest {:.2e} s); elastic coordinates off the reference (dop853 rtol 1e-10) by \
         {de:.2e} m (etdrk4) and {dd:.2e} m (dp45) of {peak:.2e} m",
        se.steps, se.rhs_evals, sd.steps, sd.h_max
    );
    assert!(se.steps * 10 < sd.steps);
    // Measured 1.0e-4 of the peak, DP45 9.5e-4.
    assert!(de < 3e-4 * peak && de < dd, "{de:e} vs {peak:e} and {dd:e}");
    // RK4 diverges: the deflection outgrows the beam (the model's own stop) or goes non-finite.
    match go(&fixed(IntegratorKind::Rk4, dt)) {
        Err(IntegrateError::NonFinite { .. }) => {}
        Err(IntegrateError::Dynamics(e)) if e.message.contains("is larger than the beam") => {}
        other => panic!(
            "rk4 at the same step should diverge: {:?}",
            other.map(|(_, st)| st.steps)
        ),
    }
}

/// `x' = sqrt(x)` from 0: the central differences of the linear part straddle 0 and give NaN.
/// The run stops before its first step with an error that names the entry, instead of stepping
/// with matrix functions of NaN and stopping at the first step with a non-finite state.
struct Root;

impl Dynamics for Root {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = x[0].sqrt();
        Ok(())
    }
    fn state_name(&self, _i: usize) -> String {
        "root.x".to_string()
    }
}

#[test]
fn a_non_finite_linear_part_stops_the_run_with_the_entry_named() {
    let r = run(
        &mut Root,
        &[0.0],
        &output_grid(1.0, 0.1),
        &fixed(IntegratorKind::Etdrk4, 0.1),
    );
    match r {
        Err(IntegrateError::Dynamics(e)) => {
            let m = e.to_string();
            assert!(
                m.contains(
                    "linear part is NaN in row `root.x` (the rate of that state), column `root.x`"
                ) && m.contains("at t = 0.000000 s"),
                "{m}"
            );
        }
        other => panic!("expected an error naming the entry, got {other:?}"),
    }
}

/// `x' = w(t) J x`, `J = [[0, 1], [-1, 0]]`, `w(t) = w0 + a t`: a rotation whose rate changes
/// along the run, as a stiff mode whose frequency follows the configuration. Its closed form is
/// the rotation by `theta(t) = w0 t + a t^2 / 2`. The Jacobian is the system's own (exact).
struct Chirp {
    w0: f64,
    a: f64,
}

impl Chirp {
    fn w(&self, t: f64) -> f64 {
        self.w0 + self.a * t
    }
    /// The closed form at `t` from `x(0) = (1, 0)`.
    fn exact(&self, t: f64) -> [f64; 2] {
        let th = self.w0 * t + 0.5 * self.a * t * t;
        [th.cos(), -th.sin()]
    }
}

impl Dynamics for Chirp {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        let w = self.w(t);
        dx[0] = w * x[1];
        dx[1] = -w * x[0];
        Ok(())
    }
    fn jacobian(&mut self, t: f64, _x: &[f64], jac: &mut [f64]) -> Result<bool, DynamicsError> {
        let w = self.w(t);
        jac.copy_from_slice(&[0.0, w, -w, 0.0]);
        Ok(true)
    }
}

/// The largest distance of ETDRK4's states from the closed form of [`Chirp`] over `grid`, with
/// the linear part formed every `relinearize` steps (0: once).
fn chirp_error(sys: &mut Chirp, grid: &[f64], dt: f64, relinearize: usize) -> (f64, usize) {
    let mut s = fixed(IntegratorKind::Etdrk4, dt);
    s.relinearize = relinearize;
    let mut rows = Vec::new();
    let stats = integrate(sys, &[1.0, 0.0], grid, &s, &mut |t, x| {
        rows.push((t, x.to_vec()));
        Ok(())
    })
    .expect("the chirp runs");
    let worst = rows
        .iter()
        .map(|(t, x)| {
            let e = sys.exact(*t);
            (x[0] - e[0]).hypot(x[1] - e[1])
        })
        .fold(0.0, f64::max);
    (worst, stats.jacobian_evals)
}

/// A frozen linear part leaves the change of the rate in `N`: with `w` from 100 to 300 rad/s
/// over the run at 0.01 s steps (`w h` from 1 to 3) the explicit stages see the change of the
/// stiffness, and the phase is lost (an error of order one). Formed again at every step, `L`
/// carries `w(t_n)` and `N` only `a (t - t_n)`: the error is 20 times smaller and falls by more
/// than 8 when the step is halved (order 3 or more); refreshing every 4 steps lies between the
/// two. The number of Jacobians formed is the first plus one per refresh.
#[test]
fn a_refreshed_linear_part_follows_a_stiff_mode_whose_frequency_changes() {
    let mut sys = Chirp {
        w0: 100.0,
        a: 200.0,
    };
    let grid = output_grid(1.0, 0.1);
    let (frozen, j0) = chirp_error(&mut sys, &grid, 0.01, 0);
    let (every, j1) = chirp_error(&mut sys, &grid, 0.01, 1);
    let (every4, j4) = chirp_error(&mut sys, &grid, 0.01, 4);
    let (half, _) = chirp_error(&mut sys, &grid, 0.005, 1);
    println!(
        "frozen {frozen:.2e}, every step {every:.2e}, every 4 {every4:.2e}, every step at h/2 \
         {half:.2e}"
    );
    assert_eq!(
        (j0, j1, j4),
        (1, 100, 25),
        "Jacobians: 1, 1 + 99, 1 + 24 over 100 steps"
    );
    assert!(frozen > 0.5, "frozen L: {frozen:e}");
    assert!(
        every < frozen / 10.0,
        "refreshed {every:e} vs frozen {frozen:e}"
    );
    assert!(
        every < every4 && every4 < frozen,
        "{every:e} < {every4:e} < {frozen:e}"
    );
    assert!(half < every / 8.0, "h/2: {half:e} vs h: {every:e}");
}
