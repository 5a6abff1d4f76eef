//! ESDIRK4(3)6L[2]SA: the L-stable, stiffly accurate explicit-first-stage singly diagonally
//! implicit Runge-Kutta method of order 4 with an embedded method of order 3 and stage order 2, of
//! C. A. Kennedy and M. H. Carpenter, "Additive Runge-Kutta schemes for convection-diffusion-
//! reaction equations", *Applied Numerical Mathematics* 44 (2003) 139-181 (the implicit part of
//! ARK4(3)6L[2]SA; also Kennedy & Carpenter, NASA/TM-2016-219173, Sec. 5.2.3; the
//! method of SUNDIALS' `ARK436L2SA_DIRK_6_3_4` and of OrdinaryDiffEq's `KenCarp4`), for stiff
//! scenes at tighter tolerances than TR-BDF2 (order 2) serves. The coefficients are the paper's
//! rationals; `tests::order_conditions_hold` checks every order condition of the method (order 4:
//! 8 conditions), of the embedded one (order 3: 4), the stage order 2, L-stability
//! (`R(inf) = 0`) and the dense output (order 3: 4 conditions, and `b*(1) = b`).
//!
//! A step: `k_1 = f(t, x)` (the last stage of the step before: first same as last), then for
//! `i = 2..6` the stage `Y_i = psi_i + gamma h f(t + c_i h, Y_i)` with
//! `psi_i = x + h sum_{j<i} a_ij k_j`, solved by the simplified Newton iteration of `newton.rs`
//! (one factorization of `W = I - gamma h J`, `gamma = 1/4`, for all five stages, kept across
//! steps); `y1 = Y_6` (stiffly accurate: `b` is the last row of `A`). The error estimate
//! `h sum (b_i - bhat_i) k_i` (order 3, so the controller's exponent is 1/4) is filtered through
//! `W^-1` as in TR-BDF2 and RADAU5. The dense output is the paper's third-order continuous
//! extension `x + h sum b*_i(theta) k_i`; a step with an output time inside is accepted only if
//! that extension also agrees at mid-step with the cubic Hermite interpolant of the step ends
//! (another third-order interpolant), so that the continuous solution is controlled where it is
//! used, not only the step ends (on a stiff component the step ends can be right over steps
//! that no interpolant spans, as on `x' = -1e6 (x - cos t) - sin t`). Steps with no output time
//! inside are not held to it.
//!
//! Why this method: L-stable (unresolved high modes are damped), stage order 2 (little order
//! reduction on stiff problems, unlike SDIRKs of stage order 1), one real factorization per step
//! size (against Radau IIA's real and complex ones), and as a Newton method it tolerates an old
//! Jacobian (a Rosenbrock method's order needs the exact one at every step). Hand-written for the
//! reasons TR-BDF2 is (`trbdf2.rs`): the shared adaptive driver (breakpoints, dense output on the
//! output grid, the stop messages, the statistics) and no allocation in a step.

// The stage loops index several arrays by component at once; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use super::adaptive::Pair;
use super::newton::{self, hermite, Implicit, Newton};
use super::{IntegrateError, Settings};
use crate::dynamics::Dynamics;

/// Stages.
const S: usize = 6;
const G: f64 = 0.25;
/// Nodes `c`.
const C: [f64; S] = [0.0, 0.5, 83.0 / 250.0, 31.0 / 50.0, 17.0 / 20.0, 1.0];
/// The strictly lower part of `A` (the diagonal is `G` from the second stage on).
const A: [[f64; S]; S] = [
    [0.0; S],
    [0.25, 0.0, 0.0, 0.0, 0.0, 0.0],
    [8611.0 / 62500.0, -1743.0 / 31250.0, 0.0, 0.0, 0.0, 0.0],
    [
        5012029.0 / 34652500.0,
        -654441.0 / 2922500.0,
        174375.0 / 388108.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        15267082809.0 / 155376265600.0,
        -71443401.0 / 120774400.0,
        730878875.0 / 902184768.0,
        2285395.0 / 8070912.0,
        0.0,
        0.0,
    ],
    B_LOWER,
];
/// `b` without its last entry `G` (stiffly accurate: the last row of `A`).
const B_LOWER: [f64; S] = [
    82889.0 / 524892.0,
    0.0,
    15625.0 / 83664.0,
    69875.0 / 102672.0,
    -2260.0 / 8211.0,
    0.0,
];
/// The embedded weights `bhat` (order 3).
const BHAT: [f64; S] = [
    4586570599.0 / 29645900160.0,
    0.0,
    178811875.0 / 945068544.0,
    814220225.0 / 1159782912.0,
    -3700637.0 / 11593932.0,
    61727.0 / 225920.0,
];
/// Dense output: `b*_i(theta) = sum_j DENSE[i][j] theta^(j+1)` (order 3; the paper's `b*_ij`).
const DENSE: [[f64; 3]; S] = [
    [
        6943876665148.0 / 7220017795957.0,
        -54480133.0 / 30881146.0,
        6818779379841.0 / 7100303317025.0,
    ],
    [0.0, 0.0, 0.0],
    [
        7640104374378.0 / 9702883013639.0,
        -11436875.0 / 14766696.0,
        2173542590792.0 / 12501825683035.0,
    ],
    [
        -20649996744609.0 / 7521556579894.0,
        174696575.0 / 18121608.0,
        -31592104683404.0 / 5083833661969.0,
    ],
    [
        8854892464581.0 / 2390941311638.0,
        -12120380.0 / 966161.0,
        61146701046299.0 / 7138195549469.0,
    ],
    [
        -11397109935349.0 / 6675773540249.0,
        3843.0 / 706.0,
        -17219254887155.0 / 4939391667607.0,
    ],
];
/// The error reported for a step whose Newton iteration failed: the driver shrinks the step by
/// about 4 (`0.9 err^-1/4 = 0.25`).
const NEWTON_FAILED: f64 = 167.9;

/// `b_i`, the last row of the full `A`.
const fn b(i: usize) -> f64 {
    if i == S - 1 {
        G
    } else {
        B_LOWER[i]
    }
}

/// `b*_i(theta)`.
fn dense_weight(i: usize, th: f64) -> f64 {
    let d = &DENSE[i];
    th * (d[0] + th * (d[1] + th * d[2]))
}

pub(super) struct Esdirk4 {
    n: usize,
    nw: Newton,
    /// The stage derivatives `k_1..k_6`, stage after stage (`S n`).
    k: Vec<f64>,
    psi: Vec<f64>,
    /// The current stage value; after the last stage, `y1`.
    z: Vec<f64>,
    err: f64,
    /// The continuous extension's estimate (see [`Pair::dense_error`]).
    dense_err: f64,
    h: f64,
}

impl Esdirk4 {
    fn k(&self, i: usize) -> &[f64] {
        &self.k[i * self.n..(i + 1) * self.n]
    }
}

impl Implicit for Esdirk4 {
    const GAMMA: f64 = G;
    const HOLD_STEP: bool = true;

    fn newton(&mut self) -> &mut Newton {
        &mut self.nw
    }

    fn stages<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
        evals: &mut usize,
    ) -> Result<bool, IntegrateError> {
        let n = self.n;
        self.nw.begin_stages();
        for s in 1..S {
            for i in 0..n {
                let mut acc = 0.0;
                for (j, a) in A[s].iter().enumerate().take(s) {
                    acc += a * self.k[j * n + i];
                }
                self.psi[i] = x[i] + h * acc;
                // Predictor: the stage equation with the previous stage's derivative.
                self.z[i] = self.psi[i] + G * h * self.k[(s - 1) * n + i];
            }
            if !self
                .nw
                .solve_stage(sys, t + C[s] * h, G * h, &self.psi, &mut self.z, evals)?
            {
                return Ok(false);
            }
            for i in 0..n {
                self.k[s * n + i] = (self.z[i] - self.psi[i]) / (G * h);
            }
        }
        // Error estimate, filtered by W^-1.
        for i in 0..n {
            let mut acc = 0.0;
            for s in 0..S {
                acc += (b(s) - BHAT[s]) * self.k[s * n + i];
            }
            self.nw.delta[i] = h * acc;
        }
        self.err = self.nw.filtered_norm(x, &self.z);
        // The continuous extension at mid-step against the cubic Hermite interpolant.
        let [h00, h10, h01, h11] = hermite(0.5);
        let mut wd = [0.0; S];
        for (s, w) in wd.iter_mut().enumerate() {
            *w = dense_weight(s, 0.5);
        }
        for i in 0..n {
            let mut acc = 0.0;
            for (s, w) in wd.iter().enumerate() {
                acc += w * self.k[s * n + i];
            }
            let kc = x[i] + h * acc;
            let k_last = self.k[(S - 1) * n + i];
            let p = h00 * x[i] + h10 * h * self.k[i] + h01 * self.z[i] + h11 * h * k_last;
            self.nw.delta[i] = kc - p;
            // The mid-step value, for the scale (psi is free now).
            self.psi[i] = kc;
        }
        // Both interpolants are third order: their difference is O(h^4), as the step's estimate.
        self.dense_err = self.nw.rms(&self.nw.delta, &self.psi, &self.psi);
        if !self.err.is_finite() {
            self.err = NEWTON_FAILED;
        }
        if !self.dense_err.is_finite() {
            self.dense_err = NEWTON_FAILED;
        }
        Ok(true)
    }
}

impl Pair for Esdirk4 {
    const ORDER: i32 = 4;
    const EXPONENT: f64 = 0.25;
    const MAX_GROWTH: f64 = 5.0;
    const MIN_SHRINK: f64 = 0.2;

    fn new(n: usize, s: &Settings) -> Self {
        Esdirk4 {
            n,
            nw: Newton::new(n, s),
            k: vec![0.0; S * n],
            psi: vec![0.0; n],
            z: vec![0.0; n],
            err: 0.0,
            dense_err: 0.0,
            h: 0.0,
        }
    }

    fn k0(&mut self) -> &mut [f64] {
        &mut self.k[..self.n]
    }

    fn step<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError> {
        newton::step(self, sys, t, h, x)
    }

    fn y1(&self) -> &[f64] {
        &self.z
    }

    fn dense_error(&self) -> f64 {
        if self.nw.failed {
            NEWTON_FAILED
        } else {
            self.dense_err
        }
    }

    fn propose(&self, h: f64) -> f64 {
        self.nw.propose(h)
    }

    fn error(&self, _h: f64, _x: &[f64], _s: &Settings) -> f64 {
        if self.nw.failed {
            NEWTON_FAILED
        } else {
            self.err
        }
    }

    fn prepare_dense<D: Dynamics + ?Sized>(
        &mut self,
        _sys: &mut D,
        _t: f64,
        h: f64,
        _x: &[f64],
    ) -> Result<usize, IntegrateError> {
        self.h = h;
        Ok(0)
    }

    /// `x + h sum_i b*_i(theta) k_i`.
    fn dense(&self, th: f64, x: &[f64], out: &mut [f64]) {
        let mut w = [0.0; S];
        for (s, ws) in w.iter_mut().enumerate() {
            *ws = self.h * dense_weight(s, th);
        }
        for (i, o) in out.iter_mut().enumerate() {
            let mut acc = x[i];
            for (s, ws) in w.iter().enumerate() {
                acc += ws * self.k(s)[i];
            }
            *o = acc;
        }
    }

    fn accept(&mut self) {
        let n = self.n;
        self.k.copy_within((S - 1) * n..S * n, 0);
        self.nw.accept();
    }

    fn jacobian_evals(&self) -> usize {
        self.nw.jac_evals
    }
    fn jacobian_kind(&self) -> Option<crate::dynamics::JacobianKind> {
        self.nw.jac_kind
    }

    fn lu_factorizations(&self) -> usize {
        self.nw.lu_factorizations
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full `A` (with the diagonal).
    fn a_full() -> [[f64; S]; S] {
        let mut a = A;
        for (s, row) in a.iter_mut().enumerate().skip(1) {
            row[s] = G;
        }
        a
    }

    #[test]
    fn order_conditions_hold() {
        let a = a_full();
        let bw: Vec<f64> = (0..S).map(b).collect();
        let ac = |v: &[f64]| -> Vec<f64> {
            (0..S)
                .map(|i| (0..S).map(|j| a[i][j] * v[j]).sum())
                .collect()
        };
        let dot = |u: &[f64], v: &[f64]| -> f64 { u.iter().zip(v).map(|(x, y)| x * y).sum() };
        let c = C.to_vec();
        let c2: Vec<f64> = c.iter().map(|x| x * x).collect();
        let c3: Vec<f64> = c.iter().map(|x| x * x * x).collect();
        let one = vec![1.0; S];
        let a1 = ac(&one);
        let acv = ac(&c);
        let ac2 = ac(&c2);
        let aac = ac(&acv);
        let cac: Vec<f64> = c.iter().zip(&acv).map(|(x, y)| x * y).collect();
        let mut worst: f64 = 0.0;
        let mut check = |what: &str, got: f64, want: f64| {
            let e = (got - want).abs();
            worst = worst.max(e);
            assert!(e < 1e-14, "{what}: {got} vs {want}");
        };
        for i in 0..S {
            // Row sums are the nodes; stage order 2.
            check("row sum", a1[i], c[i]);
            check("stage order 2", acv[i], c[i] * c[i] / 2.0);
        }
        for (name, w, p) in [("b", &bw, 4), ("bhat", &BHAT.to_vec(), 3)] {
            check(&format!("{name}: 1"), dot(w, &one), 1.0);
            check(&format!("{name}: c"), dot(w, &c), 0.5);
            check(&format!("{name}: Ac"), dot(w, &acv), 1.0 / 6.0);
            check(&format!("{name}: c2"), dot(w, &c2), 1.0 / 3.0);
            if p >= 4 {
                check(&format!("{name}: c3"), dot(w, &c3), 0.25);
                check(&format!("{name}: cAc"), dot(w, &cac), 0.125);
                check(&format!("{name}: Ac2"), dot(w, &ac2), 1.0 / 12.0);
                check(&format!("{name}: AAc"), dot(w, &aac), 1.0 / 24.0);
            }
        }
        // The embedded method is not of order 4 (else the estimate would vanish).
        assert!((dot(&BHAT, &c3) - 0.25).abs() > 1e-4);
        // L-stability: the stability function R(z) (stiffly accurate: R = the last stage value
        // on y' = lambda y) vanishes as z -> -inf; evaluated at z = -1e12.
        let z = -1e12;
        // Stage values of y' = lambda y, y0 = 1, h lambda = z: Y = 1 + z A Y.
        let mut y = [0.0; S];
        y[0] = 1.0;
        for s in 1..S {
            let mut acc = 1.0;
            for j in 0..s {
                acc += z * a[s][j] * y[j];
            }
            y[s] = acc / (1.0 - z * G);
        }
        assert!(y[S - 1].abs() < 1e-10, "R(-1e12) = {}", y[S - 1]);
        // Dense output: order 3 at every theta, and b*(1) = b.
        for th in [0.1, 0.37, 0.5, 0.8, 1.0] {
            let w: Vec<f64> = (0..S).map(|s| dense_weight(s, th)).collect();
            check("dense 1", dot(&w, &one), th);
            check("dense c", dot(&w, &c), th * th / 2.0);
            check("dense c2", dot(&w, &c2), th.powi(3) / 3.0);
            check("dense Ac", dot(&w, &acv), th.powi(3) / 6.0);
        }
        for s in 0..S {
            check("b*(1) = b", dense_weight(s, 1.0), b(s));
        }
        println!("esdirk4: order conditions (4, embedded 3, stage 2, dense 3) hold to {worst:.1e}");
    }
}
