//! TR-BDF2: the L-stable, stiffly accurate one-step method of Bank et al. in the formulation of
//! Hosea & Shampine (M. E. Hosea and L. F. Shampine, "Analysis and implementation of TR-BDF2",
//! *Applied Numerical Mathematics* 20 (1996) 21-37; the method of MATLAB's `ode23tb`), for stiff
//! scenes. A step is a trapezoidal stage to `t + gamma h` followed by a BDF2 stage to `t + h`,
//! with `gamma = 2 - sqrt 2`; as an ESDIRK its tableau is
//!
//! ```text
//!   0     | 0
//!   gamma | d  d
//!   1     | w  w  d          d = gamma / 2 = 1 - sqrt(2)/2,  w = sqrt(2)/4
//!   ------+---------
//!         | w  w  d          (order 2, L-stable; b = the last row: stiffly accurate)
//!         | (1-w)/3  (3w+1)/3  d/3   (the embedded order-3 companion of Hosea & Shampine)
//! ```
//!
//! Both implicit stages have the same iteration matrix `W = I - d h J`, so one LU factorization
//! serves a step (the Newton machinery, Jacobian reuse and factor reuse are in `newton.rs`,
//! shared with ESDIRK4). The local error estimate `h sum (b_i - bhat_i) k_i` is filtered through
//! `W^-1` (Shampine's device; Hairer & Wanner, *Solving ODEs II*, Sec. IV.8) so that it stays
//! bounded on the stiff components. Dense output is the cubic Hermite interpolant of the step
//! (third order, more than the method's second); a step is accepted only if that interpolant also
//! matches the stage value `z_gamma` to the tolerance, so the continuous solution is controlled,
//! not only the step ends (on a stiff component these can be exact over steps no interpolant spans).
//!
//! Why this method: it is L-stable (the stiff, unresolved high modes of a beam are damped, not
//! carried along at amplitude 1 as by the trapezoidal rule), needs one factorization per
//! Jacobian and step size for both stages, and tolerates an old Jacobian (it is a Newton method,
//! not a Rosenbrock method, whose order depends on an exact Jacobian at every step). Its order 2
//! makes it the method for loose tolerances on stiff scenes, not for tight ones.
//!
//! Why hand-written rather than from a crate (`diffsol`, `differential-equations`): the core works
//! on slices with storage allocated once (no allocation per step), reuses the shared adaptive
//! driver (`adaptive.rs`: steps end on the breakpoints of the piecewise inputs, dense output on
//! the output grid, the stop conditions and messages) and reports the same statistics as the
//! explicit methods, plus the Jacobian evaluations.

// The stage loops index several arrays by component at once; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use super::adaptive::Pair;
use super::newton::{self, hermite, Implicit, Newton};
use super::{IntegrateError, Settings};
use crate::dynamics::Dynamics;
use std::f64::consts::SQRT_2;

const GAMMA: f64 = 2.0 - SQRT_2;
const D: f64 = 1.0 - SQRT_2 / 2.0;
const W: f64 = SQRT_2 / 4.0;
/// `b - bhat`.
const E1: f64 = (4.0 * W - 1.0) / 3.0;
const E2: f64 = -1.0 / 3.0;
const E3: f64 = 2.0 * D / 3.0;
/// The error reported for a step whose Newton iteration failed: the driver shrinks the step by
/// about 4 (`0.9 err^-1/3 = 0.25`).
const NEWTON_FAILED: f64 = 46.7;

pub(super) struct TrBdf2 {
    n: usize,
    nw: Newton,
    /// `f` at `t`, `t + gamma h`, `t + h` (the last two from the stage equations).
    k0: Vec<f64>,
    kg: Vec<f64>,
    k1: Vec<f64>,
    zg: Vec<f64>,
    y1: Vec<f64>,
    psi: Vec<f64>,
    err: f64,
    h: f64,
}

impl Implicit for TrBdf2 {
    const GAMMA: f64 = D;
    const HOLD_STEP: bool = false;

    fn newton(&mut self) -> &mut Newton {
        &mut self.nw
    }

    /// Both stages and the error estimate with the current `W`; false if Newton failed.
    fn stages<D2: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D2,
        t: f64,
        h: f64,
        x: &[f64],
        evals: &mut usize,
    ) -> Result<bool, IntegrateError> {
        let n = self.n;
        self.nw.begin_stages();
        // Trapezoidal stage to t + gamma h, predicted by explicit Euler.
        for i in 0..n {
            self.psi[i] = x[i] + D * h * self.k0[i];
            self.zg[i] = x[i] + GAMMA * h * self.k0[i];
        }
        if !self
            .nw
            .solve_stage(sys, t + GAMMA * h, D * h, &self.psi, &mut self.zg, evals)?
        {
            return Ok(false);
        }
        for i in 0..n {
            self.kg[i] = (self.zg[i] - self.psi[i]) / (D * h);
        }
        // BDF2 stage to t + h, predicted by the line through x and z_gamma.
        for i in 0..n {
            self.psi[i] = x[i] + W * h * (self.k0[i] + self.kg[i]);
            self.y1[i] = x[i] + (self.zg[i] - x[i]) / GAMMA;
        }
        if !self
            .nw
            .solve_stage(sys, t + h, D * h, &self.psi, &mut self.y1, evals)?
        {
            return Ok(false);
        }
        for i in 0..n {
            self.k1[i] = (self.y1[i] - self.psi[i]) / (D * h);
        }
        // Error estimate, filtered by W^-1.
        for i in 0..n {
            self.nw.delta[i] = h * (E1 * self.k0[i] + E2 * self.kg[i] + E3 * self.k1[i]);
        }
        self.err = self.nw.filtered_norm(x, &self.y1);
        // The continuous solution: the Hermite interpolant at t + gamma h against z_gamma. On a
        // stiff component the step-end values can be right to the tolerance over steps far too
        // long for any interpolant (x' = -1e6 (x - cos t) - sin t: steps of 5 s); this bounds them.
        let [h00, h10, h01, h11] = hermite(GAMMA);
        for i in 0..n {
            let p = h00 * x[i] + h10 * h * self.k0[i] + h01 * self.y1[i] + h11 * h * self.k1[i];
            self.nw.delta[i] = p - self.zg[i];
        }
        let defect = self.nw.rms(&self.nw.delta, &self.zg, &self.zg);
        // That defect is O(h^4): the power 3/4 makes the driver's `err^(-1/3)` its own law.
        self.err = self.err.max(defect.powf(0.75));
        if !self.err.is_finite() {
            self.err = NEWTON_FAILED;
        }
        Ok(true)
    }
}

impl Pair for TrBdf2 {
    const ORDER: i32 = 2;
    const EXPONENT: f64 = 1.0 / 3.0;
    const MAX_GROWTH: f64 = 5.0;
    const MIN_SHRINK: f64 = 0.2;

    fn new(n: usize, s: &Settings) -> Self {
        let z = || vec![0.0; n];
        TrBdf2 {
            n,
            nw: Newton::new(n, s),
            k0: z(),
            kg: z(),
            k1: z(),
            zg: z(),
            y1: z(),
            psi: z(),
            err: 0.0,
            h: 0.0,
        }
    }

    fn k0(&mut self) -> &mut [f64] {
        &mut self.k0
    }

    fn step<D2: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D2,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError> {
        newton::step(self, sys, t, h, x)
    }

    fn y1(&self) -> &[f64] {
        &self.y1
    }

    fn error(&self, _h: f64, _x: &[f64], _s: &Settings) -> f64 {
        if self.nw.failed {
            NEWTON_FAILED
        } else {
            self.err
        }
    }

    fn prepare_dense<D2: Dynamics + ?Sized>(
        &mut self,
        _sys: &mut D2,
        _t: f64,
        h: f64,
        _x: &[f64],
    ) -> Result<usize, IntegrateError> {
        self.h = h;
        Ok(0)
    }

    /// Cubic Hermite through `(x, f0)` and `(y1, f1)`.
    fn dense(&self, th: f64, x: &[f64], out: &mut [f64]) {
        let [h00, h10, h01, h11] = hermite(th);
        let h = self.h;
        for (i, o) in out.iter_mut().enumerate() {
            *o = h00 * x[i] + h10 * h * self.k0[i] + h01 * self.y1[i] + h11 * h * self.k1[i];
        }
    }

    fn accept(&mut self) {
        self.k0.copy_from_slice(&self.k1);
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
