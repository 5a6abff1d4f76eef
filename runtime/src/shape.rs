//! Beam functions (eq. 88) and the matrices `Phi_s` (eq. 12) and `Psi_s` (eq. 22) of a beam.
//!
//! The admissible functions of Sec. VIII are clamped-free (CF) and clamped-pinned (CP) beam
//! functions of `z in [0, 1]`, clamped at `z = 0`,
//!
//! `psi_i(z) = cosh(lambda_i z) - cos(lambda_i z) - sigma_i (sinh(lambda_i z) - sin(lambda_i z))`,
//!
//! laid on a beam's range `[xi_l, xi_r]` as [`Halves`] says, and combined linearly as a
//! [`ShapeCombo`](crate::model::ShapeCombo) says. Both families are normalized so that `int_0^1 psi_i^2 dz = 1` and
//! `int_0^1 psi_i''^2 dz = lambda_i^4` (checked in `tests/integrals.rs`).
//!
//! NOTE: the textbook form of (88) subtracts two numbers of size `e^lambda / 2` (about 1e26 at the
//! 20th function) and loses every digit. [`BeamFunction`] evaluates the equivalent form
//! `((1 - sigma) e^lambda) e^{lambda (z - 1)} / 2 + (1 + sigma) e^{-lambda z} / 2 - cos + sigma sin`,
//! with `(1 - sigma)` from a cancellation-free expression, so that every term is `O(1)` (times
//! `lambda^k` for the k-th derivative) on `[0, 1]`.

use crate::model::{Beam, BendDir, Family, Halves};
use nalgebra::DMatrix;
use std::f64::consts::PI;

/// Newton's method on a smooth scalar function from `x0`, to the last bit.
fn newton(mut x: f64, f: impl Fn(f64) -> (f64, f64)) -> f64 {
    for _ in 0..100 {
        let (v, d) = f(x);
        let dx = v / d;
        x -= dx;
        if dx.abs() <= 2.0 * f64::EPSILON * x.abs() {
            break;
        }
    }
    x
}

/// Eigenvalue `lambda_i` of eq. (88), full double precision, for `index >= 1`.
///
/// - clamped-free: the `i`-th positive root of `cos(l) cosh(l) = -1`, solved in the bounded form
///   `cos(l) + 1/cosh(l) = 0` by Newton from `(2i - 1) pi / 2`;
/// - clamped-pinned: the `i`-th positive root of `tan(l) = tanh(l)`, solved in the form
///   `sin(l) - cos(l) tanh(l) = 0` by Newton from `(4i + 1) pi / 4`.
///
/// # Panics
/// If `index == 0` (indices are 1-based and validated upstream).
pub fn eigenvalue(family: Family, index: usize) -> f64 {
    assert!(index >= 1, "beam-function indices are 1-based");
    let i = index as f64;
    match family {
        Family::ClampedFree => newton((2.0 * i - 1.0) * PI / 2.0, |l| {
            let ch = l.cosh();
            (l.cos() + 1.0 / ch, -l.sin() - l.tanh() / ch)
        }),
        Family::ClampedPinned => newton((4.0 * i + 1.0) * PI / 4.0, |l| {
            let (s, c, t) = (l.sin(), l.cos(), l.tanh());
            let sech2 = 1.0 / (l.cosh() * l.cosh());
            (s - c * t, c + s * t - c * sech2)
        }),
    }
}

/// `1 - sigma_i` and `(1 - sigma_i) e^{lambda_i}`, both without cancellation or overflow.
///
/// - CF: `1 - sigma = (sin l - cos l - e^{-l}) / (sinh l + sin l)`: at the roots `|sin l|` is
///   close to 1 and dominates the numerator.
/// - CP: at the roots `sigma = (cosh l - cos l)/(sinh l - sin l) = coth l` (cross-multiply and use
///   `sinh l cos l = cosh l sin l`), so `1 - sigma = -2 e^{-2l} / (1 - e^{-2l})`. The textbook
///   numerator `cos l - sin l - e^{-l}` would cancel, since `sin l ~ cos l` there.
fn one_minus_sigma(family: Family, l: f64) -> (f64, f64) {
    let em = (-l).exp();
    match family {
        Family::ClampedFree => {
            let num = l.sin() - l.cos() - em;
            // sinh l + sin l = e^l (1 - e^{-2l} + 2 sin l e^{-l}) / 2
            let scaled_den = 1.0 - em * em + 2.0 * l.sin() * em;
            let times_el = 2.0 * num / scaled_den;
            (times_el * em, times_el)
        }
        Family::ClampedPinned => {
            let den = -(-2.0 * l).exp_m1();
            (-2.0 * em * em / den, -2.0 * em / den)
        }
    }
}

/// `sigma_i` of eq. (88): CF `(cosh l + cos l)/(sinh l + sin l)`, CP `(cosh l - cos l)/(sinh l -
/// sin l)`, evaluated as `1 - (1 - sigma)` (see [`one_minus_sigma_of`]).
pub fn sigma(family: Family, index: usize) -> f64 {
    1.0 - one_minus_sigma_of(family, index)
}

/// `1 - sigma_i`, cancellation-free (about `-+2 e^{-lambda}` for CF, `-2 e^{-2 lambda}` for CP).
pub fn one_minus_sigma_of(family: Family, index: usize) -> f64 {
    one_minus_sigma(family, eigenvalue(family, index)).0
}

/// One beam function `psi_i(z)` of eq. (88), with its constants precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamFunction {
    pub family: Family,
    /// 1-based index.
    pub index: usize,
    /// `lambda_i`.
    pub lambda: f64,
    /// `sigma_i`.
    pub sigma: f64,
    /// `(1 - sigma_i) e^{lambda_i} / 2`.
    a_scaled: f64,
    /// `(1 + sigma_i) / 2`.
    b: f64,
}

impl BeamFunction {
    pub fn new(family: Family, index: usize) -> BeamFunction {
        let lambda = eigenvalue(family, index);
        let (oms, oms_el) = one_minus_sigma(family, lambda);
        let sigma = 1.0 - oms;
        BeamFunction {
            family,
            index,
            lambda,
            sigma,
            a_scaled: 0.5 * oms_el,
            b: 0.5 * (1.0 + sigma),
        }
    }

    /// `[psi(z), dpsi/dz, d2psi/dz2]`, accurate to a few ulps of `lambda^k` for `z in [0, 1]`.
    pub fn eval(&self, z: f64) -> [f64; 3] {
        let l = self.lambda;
        let ep = self.a_scaled * (l * (z - 1.0)).exp(); // (cosh - sigma sinh) growing part
        let em = self.b * (-l * z).exp(); // decaying part
        let (s, c) = (l * z).sin_cos();
        [
            ep + em - c + self.sigma * s,
            l * (ep - em + s + self.sigma * c),
            l * l * (ep + em + c - self.sigma * s),
        ]
    }
}

/// The shape functions of one beam, laid on its range: evaluates `phi_k(xi)` and its
/// xi-derivatives for all `n_f` functions, and the matrices `Phi(xi)` (eq. 12) and `Psi(xi)`
/// (eq. 22).
///
/// Mapping of [`Halves`] (`z` is the argument of the beam functions, clamped at `z = 0`):
/// - `OneSided`: the origin is an end; `z = xi / xi_r` on `[0, xi_r]`, or `z = xi / xi_l` on
///   `[xi_l, 0]`;
/// - `Antisymmetric`: `phi(xi) = psi(xi / xi_r)` for `xi >= 0`, `-psi(xi / xi_l)` for `xi < 0`;
/// - `Symmetric`: as antisymmetric, with `+psi(xi / xi_l)` on the left.
#[derive(Debug, Clone)]
pub struct BeamBasis {
    /// Beam length `l` (m).
    pub length: f64,
    /// `[xi_l, xi_r]`.
    pub xi: [f64; 2],
    pub halves: Halves,
    /// Bending directions, in elastic-coordinate order.
    pub bending: Vec<BendDir>,
    /// For each function, its terms `(coef, psi)`.
    functions: Vec<Vec<(f64, BeamFunction)>>,
}

/// Values of all `n_f` functions at one `xi`; derivatives are with respect to `xi`.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeValues {
    /// `phi_k(xi)`; dim `n_f`.
    pub phi: Vec<f64>,
    /// `d phi_k / d xi`; dim `n_f`.
    pub d1: Vec<f64>,
    /// `d2 phi_k / d xi2`; dim `n_f`.
    pub d2: Vec<f64>,
}

impl BeamBasis {
    /// The basis of a (validated) beam.
    pub fn new(beam: &Beam) -> BeamBasis {
        let functions = beam
            .shapes
            .functions
            .iter()
            .map(|f| {
                f.terms
                    .iter()
                    .map(|t| (t.coef, BeamFunction::new(t.family, t.index)))
                    .collect()
            })
            .collect();
        BeamBasis {
            length: beam.length,
            xi: beam.xi,
            halves: beam.shapes.halves,
            bending: beam.bending.clone(),
            functions,
        }
    }

    /// Number of functions per bending direction, `n_f`.
    pub fn n_f(&self) -> usize {
        self.functions.len()
    }

    /// Number of elastic coordinates, `n_q = bending.len() * n_f`.
    pub fn n_q(&self) -> usize {
        self.bending.len() * self.n_f()
    }

    /// Interior points of `[xi_l, xi_r]` where the second derivative may jump: `xi = 0` when the
    /// origin is inside the beam. Quadrature must split there.
    pub fn breakpoints(&self) -> Vec<f64> {
        if self.xi[0] < 0.0 && self.xi[1] > 0.0 {
            vec![0.0]
        } else {
            Vec::new()
        }
    }

    /// The largest `lambda` among all terms (0 without functions): sets the quadrature density.
    pub fn max_lambda(&self) -> f64 {
        self.functions
            .iter()
            .flatten()
            .map(|(_, f)| f.lambda)
            .fold(0.0, f64::max)
    }

    /// The largest `lambda / |xi_end|` over both halves: oscillations per unit of xi.
    fn max_wavenumber(&self) -> f64 {
        let shortest = match self.breakpoints().is_empty() {
            true => self.xi[1] - self.xi[0],
            false => (-self.xi[0]).min(self.xi[1]),
        };
        self.max_lambda() / shortest
    }

    /// Sign and end of the half that holds `xi`: `phi(xi) = sign * sum coef psi(xi / end)`.
    fn half(&self, xi: f64) -> (f64, f64) {
        let [xl, xr] = self.xi;
        // NOTE: validation guarantees a OneSided beam has its origin at an end, and a two-sided one
        // inside; the tests below only choose the side.
        let right = match self.halves {
            Halves::OneSided => xl >= 0.0,
            Halves::Antisymmetric | Halves::Symmetric => xi >= 0.0 && xr > 0.0,
        };
        if right {
            (1.0, xr)
        } else {
            let sign = match self.halves {
                Halves::Antisymmetric => -1.0,
                Halves::OneSided | Halves::Symmetric => 1.0,
            };
            (sign, xl)
        }
    }

    /// `phi_k(xi)`, `dphi_k/dxi`, `d2phi_k/dxi2` for every function into slices of length `n_f`.
    /// `xi` should lie in `[xi_l, xi_r]` (outside, the functions are extrapolated).
    ///
    /// # Panics
    /// If a slice is shorter than `n_f`.
    pub fn eval_inplace(&self, xi: f64, phi: &mut [f64], d1: &mut [f64], d2: &mut [f64]) {
        let (sign, end) = self.half(xi);
        let z = xi / end;
        let dz = 1.0 / end;
        for (k, terms) in self.functions.iter().enumerate() {
            let mut v = [0.0; 3];
            for (coef, f) in terms {
                let p = f.eval(z);
                for j in 0..3 {
                    v[j] += coef * p[j];
                }
            }
            phi[k] = sign * v[0];
            d1[k] = sign * v[1] * dz;
            d2[k] = sign * v[2] * dz * dz;
        }
    }

    /// Allocating wrapper of [`BeamBasis::eval_inplace`].
    pub fn eval(&self, xi: f64) -> ShapeValues {
        let n = self.n_f();
        let mut s = ShapeValues {
            phi: vec![0.0; n],
            d1: vec![0.0; n],
            d2: vec![0.0; n],
        };
        self.eval_inplace(xi, &mut s.phi, &mut s.d1, &mut s.d2);
        s
    }

    /// `Phi(xi)` of eq. (12), dim 3 x n_q: `u = Phi q` in body axes (m per unit of `q`). Column
    /// `d * n_f + k` is the `k`-th function in the `d`-th bending direction; direction `Y` fills row
    /// y, `Z` fills row z. `out` must be 3 x n_q; `values` is scratch of dim `n_f` (see
    /// [`BeamBasis::eval`]).
    pub fn phi_inplace(&self, xi: f64, values: &mut ShapeValues, out: &mut DMatrix<f64>) {
        self.eval_inplace(xi, &mut values.phi, &mut values.d1, &mut values.d2);
        out.fill(0.0);
        let n_f = self.n_f();
        for (d, dir) in self.bending.iter().enumerate() {
            let row = match dir {
                BendDir::Y => 1,
                BendDir::Z => 2,
            };
            for k in 0..n_f {
                out[(row, d * n_f + k)] = values.phi[k];
            }
        }
    }

    /// `Psi(xi)` of eq. (22), dim 3 x n_q: the small rotation `curl u = Psi q` (rad per unit of
    /// `q`). `Y` bending rotates about z by `+(1/l) dphi/dxi` (row z); `Z` bending rotates about y
    /// by `-(1/l) dphi/dxi` (row y).
    pub fn psi_inplace(&self, xi: f64, values: &mut ShapeValues, out: &mut DMatrix<f64>) {
        self.eval_inplace(xi, &mut values.phi, &mut values.d1, &mut values.d2);
        out.fill(0.0);
        let n_f = self.n_f();
        for (d, dir) in self.bending.iter().enumerate() {
            let (row, sign) = match dir {
                BendDir::Y => (2, 1.0),
                BendDir::Z => (1, -1.0),
            };
            for k in 0..n_f {
                out[(row, d * n_f + k)] = sign * values.d1[k] / self.length;
            }
        }
    }

    /// `Phi(xi)` at one point (a hinge, an actuator, a tip; allocating), its round-off zeros
    /// snapped ([`Self::snap_round_off`]).
    pub fn phi(&self, xi: f64) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(3, self.n_q());
        self.phi_inplace(xi, &mut self.eval(xi), &mut out);
        self.snap_round_off(xi, 0, &mut out);
        out
    }

    /// `Psi(xi)` at one point (allocating), its round-off zeros snapped.
    pub fn psi(&self, xi: f64) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(3, self.n_q());
        self.psi_inplace(xi, &mut self.eval(xi), &mut out);
        self.snap_round_off(xi, 1, &mut out);
        out
    }

    /// Sets to 0.0 the entries of `Phi(xi)` (`order` 0) or `Psi(xi)` (1) that are round-off of
    /// an exact zero: a pinned end's value, a symmetric function's slope at the middle. A beam
    /// function and its derivatives are accurate to a few ulps of `lambda^k` (their natural
    /// size, [`BeamFunction::eval`]), so a value of function `k` at most
    /// [`crate::limits::ROUNDOFF`] times `sum_terms |coef| (2 lambda^order |dz|^order)` is
    /// zero (as for the integrals: such values would enter the generated code as live
    /// terms). `Psi` carries the factor `1 / l`.
    fn snap_round_off(&self, xi: f64, order: i32, out: &mut DMatrix<f64>) {
        let dz = 1.0 / self.half(xi).1;
        let scale = if order == 0 { 1.0 } else { 1.0 / self.length };
        let n_f = self.n_f();
        for (k, terms) in self.functions.iter().enumerate() {
            let size: f64 = terms
                .iter()
                .map(|(coef, f)| coef.abs() * 2.0 * (f.lambda * dz.abs()).powi(order))
                .sum::<f64>()
                * scale;
            for d in 0..self.bending.len() {
                for row in 0..3 {
                    let v = &mut out[(row, d * n_f + k)];
                    if v.abs() <= crate::limits::ROUNDOFF * size {
                        *v = 0.0;
                    }
                }
            }
        }
    }

    /// A composite Gauss-Legendre rule on `[xi_l, xi_r]`, split at [`BeamBasis::breakpoints`],
    /// fine enough that integrals of products of two functions or their derivatives (times
    /// polynomials of low degree in xi) are accurate to about 1e-14 relative.
    pub fn rule(&self) -> crate::quadrature::Composite {
        self.rule_with(&[])
    }

    /// [`Self::rule`] broken at the points `extra` too (a section table's rows).
    pub fn rule_with(&self, extra: &[f64]) -> crate::quadrature::Composite {
        // NOTE: 20 points per panel integrate exactly to degree 39; with at most ~2 radians of the
        // fastest product `e^{2 lambda z}` or `cos(2 lambda z)` per half-panel the truncation error
        // is far below an ulp.
        let panels = ((self.max_wavenumber() * self.pieces_width() / 2.0).ceil() as usize).max(4);
        let mut breaks = self.breakpoints();
        breaks.extend_from_slice(extra);
        crate::quadrature::Composite::new(self.xi[0], self.xi[1], &breaks, 20, panels)
    }

    /// Width of the widest piece between breakpoints.
    fn pieces_width(&self) -> f64 {
        match self.breakpoints().is_empty() {
            true => self.xi[1] - self.xi[0],
            false => (-self.xi[0]).max(self.xi[1]),
        }
    }
}
