//! flexmb's implicit integrators (ESDIRK4, TR-BDF2) against the `differential-equations` crate
//! (RADAU5 and Kvaerno's ESDIRK 5(4), both adaptive, with its finite-difference Jacobian) on the
//! same stiff problems, at the same tolerances:
//!
//! - `scalar`: `x' = -1e6 (x - cos t) - sin t` on [0, 10] (Prothero-Robinson, exact `cos t`);
//! - `linear4`: `y' = Q D Q^T y`, `D = diag(-1, -1e2, -1e4, -1e6)`, `Q` a product of plane
//!   rotations, on [0, 10] (exact `Q exp(D t) Q^T y0`);
//! - `stiff_beam`: the nonlinear right-hand side of `models/stiff_beam.toml` (a cantilever with 20
//!   clamped-free functions, 44 states; no closed form: both are compared with a DOP853 run at
//!   rtol 1e-11).
//!
//! Before the timings it prints, per problem and method: accepted and rejected steps,
//! right-hand sides, Jacobians, LU factorizations (each as the solver counts them: the crate's
//! right-hand-side count leaves out those of its finite-difference Jacobians, and its DIRK counts
//! no factorizations), the largest error over the output grid (dense output included) and the
//! error at the end.
//! `cargo bench -p flexmb-runtime --bench stiff_crates` runs it all; a name filter after `--`
//! picks benches (e.g. `-- scalar`). The crate is a dev-dependency only.

use criterion::{criterion_group, criterion_main, Criterion};
use differential_equations::prelude::*;
use flexmb_runtime::dynamics::{Dynamics, DynamicsError};
use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
use flexmb_runtime::model::Model;
use flexmb_runtime::solution::{Options, Solution as FlexSolution, SolutionKind};
use std::cell::RefCell;
use std::time::Duration;

/// A test problem: its right-hand side as flexmb's `Dynamics`, initial state, span, output step,
/// tolerances and the exact (or reference) solution on the output grid.
trait Problem: Dynamics {
    fn x0(&self) -> Vec<f64>;
}

struct Scalar;
impl Dynamics for Scalar {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = -1e6 * (x[0] - t.cos()) - t.sin();
        Ok(())
    }
}
impl Problem for Scalar {
    fn x0(&self) -> Vec<f64> {
        vec![1.0]
    }
}

/// `Q`, row-major 4x4: rotations by 0.3 in (0, 1), 0.7 in (1, 2), 1.1 in (2, 3), 0.5 in (0, 3).
fn q4() -> [[f64; 4]; 4] {
    let mut q = [[0.0; 4]; 4];
    for (i, row) in q.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for (a, b, th) in [(0, 1, 0.3), (1, 2, 0.7), (2, 3, 1.1), (0, 3, 0.5)] {
        let (s, c) = f64::sin_cos(th);
        for row in q.iter_mut() {
            let (x, y) = (row[a], row[b]);
            row[a] = c * x - s * y;
            row[b] = s * x + c * y;
        }
    }
    q
}
const D4: [f64; 4] = [-1.0, -1e2, -1e4, -1e6];

struct Linear4 {
    m: [[f64; 4]; 4],
}
impl Linear4 {
    fn new() -> Linear4 {
        let q = q4();
        let mut m = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                m[i][j] = (0..4).map(|k| q[i][k] * D4[k] * q[j][k]).sum();
            }
        }
        Linear4 { m }
    }
    fn exact(&self, t: f64) -> Vec<f64> {
        let q = q4();
        let y0 = [1.0, 1.0, 1.0, 1.0];
        // Modal coordinates Q^T y0, each decays by exp(d t).
        let z: Vec<f64> = (0..4)
            .map(|k| (0..4).map(|i| q[i][k] * y0[i]).sum::<f64>() * (D4[k] * t).exp())
            .collect();
        (0..4)
            .map(|i| (0..4).map(|k| q[i][k] * z[k]).sum())
            .collect()
    }
}
impl Dynamics for Linear4 {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        for (d, row) in dx.iter_mut().zip(&self.m) {
            *d = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
        Ok(())
    }
}
impl Problem for Linear4 {
    fn x0(&self) -> Vec<f64> {
        vec![1.0; 4]
    }
}

/// The state size of the stiff beam's nonlinear solution, 2 (6 + 20) (checked in [`solve`]).
const BEAM_N: usize = 52;

struct Beam {
    dynamics: Box<dyn Dynamics>,
    x0: Vec<f64>,
}
impl Beam {
    fn new() -> Beam {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/stiff_beam.toml");
        let m = Model::from_file(std::path::Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
        let sol = FlexSolution::new(&m, SolutionKind::Nonlinear, &Options::default());
        Beam {
            x0: sol.x0.as_slice().to_vec(),
            dynamics: sol.dynamics,
        }
    }
}
impl Dynamics for Beam {
    fn dim(&self) -> usize {
        self.dynamics.dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        self.dynamics.rhs(t, x, dx)
    }
    fn begin_segment(&mut self, a: f64, b: f64) {
        self.dynamics.begin_segment(a, b)
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.dynamics.breakpoints()
    }
}
impl Problem for Beam {
    fn x0(&self) -> Vec<f64> {
        self.x0.clone()
    }
}

/// A flexmb problem seen through the crate's `ODE` trait (which takes `&self`), on a fixed-size
/// state (the crate's RADAU5 does not run on `Vec` states in 0.7: it sizes a work state from an
/// empty one and panics).
struct Crate<'a, P: Problem>(RefCell<&'a mut P>);
impl<P: Problem, const N: usize> ODE<f64, [f64; N]> for Crate<'_, P> {
    fn diff(&self, t: f64, y: &[f64; N], dydt: &mut [f64; N]) {
        // A failed evaluation is NaN: the crate then rejects the step.
        if self.0.borrow_mut().rhs(t, y, dydt).is_err() {
            dydt.iter_mut().for_each(|v| *v = f64::NAN);
        }
    }
}

/// What one run did: (accepted, rejected, rhs, Jacobians, LU factorizations), states on the grid.
type Outcome = ((usize, usize, usize, usize, usize), Vec<Vec<f64>>);

#[derive(Clone, Copy, Debug)]
enum Method {
    Flexmb(IntegratorKind),
    Radau5,
    Kvaerno745,
}

impl Method {
    fn name(self) -> String {
        match self {
            Method::Flexmb(k) => format!("flexmb {}", k.name()),
            Method::Radau5 => "d-e radau5".into(),
            Method::Kvaerno745 => "d-e kvaerno745".into(),
        }
    }
}

const METHODS: [Method; 4] = [
    Method::Flexmb(IntegratorKind::Esdirk4),
    Method::Flexmb(IntegratorKind::TrBdf2),
    Method::Radau5,
    Method::Kvaerno745,
];

/// Runs `method` on `p`; `N` must be the problem's dimension (the crate's state is `[f64; N]`).
fn solve<P: Problem, const N: usize>(
    p: &mut P,
    method: Method,
    t_end: f64,
    dt: f64,
    tol: (f64, f64),
) -> Outcome {
    assert_eq!(p.dim(), N, "the state size of the crate's runs");
    let grid = output_grid(t_end, dt);
    let x0 = p.x0();
    match method {
        Method::Flexmb(kind) => {
            let mut states = Vec::new();
            let st = integrate(
                p,
                &x0,
                &grid,
                &Settings::new(kind, tol.0, tol.1, 0.0),
                &mut |_, x| {
                    states.push(x.to_vec());
                    Ok(())
                },
            )
            .unwrap_or_else(|e| panic!("{}: {e}", method.name()));
            (
                (
                    st.steps,
                    st.rejected,
                    st.rhs_evals,
                    st.jacobian_evals,
                    st.lu_factorizations,
                ),
                states,
            )
        }
        Method::Radau5 | Method::Kvaerno745 => {
            let y0: [f64; N] = x0.try_into().expect("dimension");
            let ode = Crate(RefCell::new(p));
            let ivp = IVP::ode(&ode, 0.0, t_end, y0).even(dt);
            let sol = match method {
                Method::Radau5 => ivp
                    .method(ImplicitRungeKutta::radau5().rtol(tol.0).atol(tol.1))
                    .solve(),
                _ => ivp
                    .method(
                        DiagonallyImplicitRungeKutta::kvaerno745()
                            .rtol(tol.0)
                            .atol(tol.1),
                    )
                    .solve(),
            }
            .unwrap_or_else(|e| panic!("{}: {e:?}", method.name()));
            (
                (
                    sol.steps.accepted,
                    sol.steps.rejected,
                    sol.evals.function,
                    sol.evals.jacobian,
                    sol.evals.decompositions,
                ),
                sol.y.iter().map(|y| y.to_vec()).collect(),
            )
        }
    }
}

/// Largest max-norm difference over the grid.
fn max_err(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    if a.len() != b.len() {
        return f64::NAN;
    }
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

fn table<P: Problem, const N: usize>(
    name: &str,
    make: impl Fn() -> P,
    exact: &[Vec<f64>],
    t_end: f64,
    dt: f64,
    tol: (f64, f64),
) {
    println!(
        "\n{name}: rtol {:e}, atol {:e}, outputs every {dt} s over [0, {t_end}] s",
        tol.0, tol.1
    );
    println!(
        "  {:18} {:>7} {:>8} {:>9} {:>9} {:>7} {:>10} {:>12}",
        "method", "steps", "rejected", "rhs", "Jacobians", "LUs", "max error", "error at end"
    );
    for m in METHODS {
        let ((s, r, f, j, lu), states) = solve::<P, N>(&mut make(), m, t_end, dt, tol);
        let n = states.len().min(exact.len());
        println!(
            "  {:18} {:>7} {:>8} {:>9} {:>9} {:>7} {:>10.3e} {:>12.3e}",
            m.name(),
            s,
            r,
            f,
            j,
            lu,
            max_err(&states, exact),
            max_err(&states[n - 1..n], &exact[n - 1..n])
        );
    }
}

fn benches(c: &mut Criterion) {
    let grid = output_grid(10.0, 0.1);
    let scalar_exact: Vec<Vec<f64>> = grid.iter().map(|t| vec![t.cos()]).collect();
    let lin = Linear4::new();
    let lin_exact: Vec<Vec<f64>> = grid.iter().map(|&t| lin.exact(t)).collect();
    let beam = Beam::new();
    let beam_t = 1.0;
    let beam_dt = 0.01;
    let (_, beam_ref) = solve::<Beam, BEAM_N>(
        &mut Beam::new(),
        Method::Flexmb(IntegratorKind::Dop853),
        beam_t,
        beam_dt,
        (1e-11, 1e-13),
    );
    drop(beam);
    let tol6 = (1e-6, 1e-6);
    let tol_beam = (1e-5, 1e-7);
    table::<_, 1>("scalar", || Scalar, &scalar_exact, 10.0, 0.1, tol6);
    table::<_, 1>("scalar", || Scalar, &scalar_exact, 10.0, 0.1, (1e-8, 1e-8));
    table::<_, 4>("linear4", Linear4::new, &lin_exact, 10.0, 0.1, tol6);
    table::<_, 4>("linear4", Linear4::new, &lin_exact, 10.0, 0.1, (1e-8, 1e-8));
    table::<_, BEAM_N>(
        "stiff_beam",
        Beam::new,
        &beam_ref,
        beam_t,
        beam_dt,
        tol_beam,
    );

    let mut g = c.benchmark_group("stiff_crates");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for m in METHODS {
        let label = m.name().replace(' ', "_");
        g.bench_function(format!("scalar_rtol1e-6/{label}"), |b| {
            b.iter(|| solve::<_, 1>(&mut Scalar, m, 10.0, 0.1, tol6))
        });
        g.bench_function(format!("linear4_rtol1e-6/{label}"), |b| {
            b.iter(|| solve::<_, 4>(&mut Linear4::new(), m, 10.0, 0.1, tol6))
        });
        let mut beam = Beam::new();
        g.bench_function(format!("stiff_beam_1s_rtol1e-5/{label}"), |b| {
            b.iter(|| solve::<_, BEAM_N>(&mut beam, m, beam_t, beam_dt, tol_beam))
        });
    }
    g.finish();
}

criterion_group!(stiff, benches);
criterion_main!(stiff);
