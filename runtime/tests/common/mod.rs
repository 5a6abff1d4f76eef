//! Test problems shared by the test files (STYLE.md: shared test models): an oscillator with a
//! bang-bang force and a known solution, a beam whose integrals are all non-trivial, and the
//! nonlinear system with its inputs' work and damping loss as one more state.

// Each test file uses only some of these.
#![allow(dead_code)]

use flexmb_runtime::dynamics::{Dynamics, DynamicsError};

/// `x'' = -w^2 x + F(t)` with a bang-bang force switching at `t_s`; exact solution known.
pub struct Oscillator {
    pub w: f64,
    pub f: f64,
    pub t_s: f64,
    pub mid: Option<f64>,
}

impl Oscillator {
    /// w = 2 rad/s, F = 1, switching at 1.3 s.
    pub fn new() -> Oscillator {
        Oscillator {
            w: 2.0,
            f: 1.0,
            t_s: 1.3,
            mid: None,
        }
    }
    pub fn force(&self, t: f64) -> f64 {
        if self.mid.unwrap_or(t) <= self.t_s {
            self.f
        } else {
            -self.f
        }
    }
    /// The exact state from rest at t = 0.
    pub fn exact(&self, t: f64) -> [f64; 2] {
        let a = self.f / (self.w * self.w);
        let w = self.w;
        let mut x = a * (1.0 - (w * t).cos());
        let mut v = a * w * (w * t).sin();
        if t > self.t_s {
            let tau = t - self.t_s;
            x -= 2.0 * a * (1.0 - (w * tau).cos());
            v -= 2.0 * a * w * (w * tau).sin();
        }
        [x, v]
    }
}

impl Dynamics for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn begin_segment(&mut self, a: f64, b: f64) {
        self.mid = Some(0.5 * (a + b));
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), DynamicsError> {
        dx[0] = x[1];
        dx[1] = -self.w * self.w * x[0] + self.force(t);
        Ok(())
    }
    fn breakpoints(&self) -> Vec<f64> {
        vec![self.t_s]
    }
}

impl Default for Oscillator {
    fn default() -> Self {
        Self::new()
    }
}

/// A beam bending in y and z, two functions each (one a combination), with its body-axes origin
/// inside and a symmetric layout, so that every substructure integral is non-trivial.
pub const BEAM_YZ: &str = r#"
[simulation]
t_end = 1.0
output_step = 0.1
[[body]]
name = "b"
kind = "beam"
length = 3.0
area = 2e-3
iy = 4e-7
iz = 9e-7
density = 2000.0
youngs_modulus = 5e10
xi = [-0.4, 0.6]
halves = "symmetric"
bending = ["y", "z"]
shape_functions = ["CF1", "CP1 + 0.3*CF2"]
"#;

/// A planar chain of `n` aluminium beams, 1 m long, each with two clamped-free functions,
/// hinged tip to root, free in space, with alternating initial spin rates and a first bending
/// deflection of the first beam: a long-chain scene whose motion must conserve linear
/// and angular momentum and energy (no torquer, no actuator).
pub fn chain_model(n: usize) -> String {
    let mut s = format!(
        "name = \"chain{n}\"\n[simulation]\nt_end = 1.0\noutput_step = 0.05\nintegrator = \"dop853\"\n"
    );
    for k in 0..n {
        s.push_str(&format!(
            "[[body]]\nname = \"b{k}\"\nkind = \"beam\"\nlength = 1.0\ndiameter = 0.02\n\
             density = 2700.0\nyoungs_modulus = 70e9\nxi = [0.0, 1.0]\nbending = [\"y\"]\n\
             shape_functions = [\"CF1\", \"CF2\"]\n"
        ));
        if k > 0 {
            s.push_str(&format!("parent = \"b{}\"\nhinge_xi = 1.0\n", k - 1));
        }
        let w = if k % 2 == 0 { 0.3 } else { -0.2 };
        let q = if k == 0 { ", q = [0.01, 0.0]" } else { "" };
        s.push_str(&format!("initial = {{ omega = [0.0, 0.0, {w}]{q} }}\n"));
    }
    s
}

/// The states of `nl` from `x0` over `[0, t_end]` every 0.05 s (DOP853, rtol 1e-10), each with
/// one more entry: the work of the inputs less the damping's loss since 0 ([`WithWork`]).
pub fn states_with_work(
    nl: &flexmb_runtime::nonlinear::Nonlinear,
    x0: &[f64],
    t_end: f64,
) -> Vec<Vec<f64>> {
    use flexmb_runtime::integrate::{integrate, output_grid, IntegratorKind, Settings};
    let mut y0 = x0.to_vec();
    y0.push(0.0);
    let mut ys = Vec::new();
    integrate(
        &mut WithWork(nl.clone()),
        &y0,
        &output_grid(t_end, 0.05),
        &Settings::new(IntegratorKind::Dop853, 1e-10, 1e-12, 0.0),
        &mut |_, y| {
            ys.push(y.to_vec());
            Ok(())
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    ys
}

/// The nonlinear system with one more state: the work of the inputs less the energy the
/// structural damping takes, `w_dot = P(t, x) - p^T C p`.
pub struct WithWork(pub flexmb_runtime::nonlinear::Nonlinear);

impl Dynamics for WithWork {
    fn dim(&self) -> usize {
        self.0.dim() + 1
    }
    fn begin_segment(&mut self, a: f64, b: f64) {
        self.0.begin_segment(a, b);
    }
    fn breakpoints(&self) -> Vec<f64> {
        self.0.breakpoints()
    }
    fn rhs(
        &mut self,
        t: f64,
        x: &[f64],
        dx: &mut [f64],
    ) -> Result<(), flexmb_runtime::dynamics::DynamicsError> {
        let n = self.0.dim();
        self.0.rhs(t, &x[..n], &mut dx[..n])?;
        dx[n] = self.0.input_power(t, &x[..n]) - self.0.damping_power(&x[..n]);
        Ok(())
    }
}
