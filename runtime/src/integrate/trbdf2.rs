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
//! serves a step, and it is kept across steps while the step size changes by less than 20 %.
//! The local error estimate `h sum (b_i - bhat_i) k_i` is filtered through `W^-1` (Shampine's
//! device; Hairer & Wanner, *Solving ODEs II*, Sec. IV.8) so that it stays bounded on the stiff
//! components. Stages are solved by simplified Newton iterations in the `z` form with the
//! convergence test of RADAU5 (the contraction rate `theta`, `eta = theta / (1 - theta)`,
//! `eta |dz| <= kappa`); the Jacobian comes from [`Dynamics::jacobian`] or, when the system
//! does not provide one, from forward differences of the right-hand side; it is reused over
//! steps while Newton converges fast (`theta <= 0.2`) and re-formed when an iteration fails or
//! converges slowly. Dense output is the cubic Hermite interpolant of the step (third order,
//! more than the method's second); a step is accepted only if that interpolant also matches the
//! stage value `z_gamma` to the tolerance, so the continuous solution is controlled, not only
//! the step ends (on a stiff component these can be exact over steps no interpolant spans).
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

use super::adaptive::Pair;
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
/// Newton iterations per stage before giving up.
const MAX_NEWTON: usize = 10;
/// Re-form the Jacobian at the next step when a stage contracted more slowly than this.
const THETA_REFRESH: f64 = 0.2;
/// The error reported for a step whose Newton iteration failed: the driver shrinks the step by
/// about 4 (`0.9 err^-1/3 = 0.25`).
const NEWTON_FAILED: f64 = 46.7;

pub(super) struct TrBdf2 {
    n: usize,
    rtol: f64,
    atol: f64,
    /// Newton tolerance on the tolerance-scaled correction.
    kappa: f64,
    /// `f` at `t`, `t + gamma h`, `t + h` (the last two from the stage equations).
    k0: Vec<f64>,
    kg: Vec<f64>,
    k1: Vec<f64>,
    zg: Vec<f64>,
    y1: Vec<f64>,
    psi: Vec<f64>,
    fz: Vec<f64>,
    delta: Vec<f64>,
    jac: Vec<f64>,
    lu: Vec<f64>,
    piv: Vec<usize>,
    /// A Jacobian is held / was formed at the current step's start.
    have_jac: bool,
    jac_current: bool,
    /// The step size `W` was factored for (0: none).
    h_lu: f64,
    /// Contraction estimate carried between solves (RADAU5's `faccon`).
    eta: f64,
    /// Slowest contraction of the last step.
    theta_max: f64,
    newton_failed: bool,
    err: f64,
    h: f64,
    jac_evals: usize,
}

impl TrBdf2 {
    #[inline]
    fn scale(&self, a: f64, b: f64) -> f64 {
        self.atol + self.rtol * a.abs().max(b.abs())
    }

    /// The Jacobian at `(t, x)`: the system's, or forward differences (`n + 1` right-hand sides).
    fn form_jacobian<D2: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D2,
        t: f64,
        x: &[f64],
        evals: &mut usize,
    ) -> Result<(), IntegrateError> {
        let n = self.n;
        self.jac_evals += 1;
        self.have_jac = true;
        self.jac_current = true;
        self.h_lu = 0.0;
        if sys.jacobian(t, x, &mut self.jac)? {
            return Ok(());
        }
        // Forward differences; `y1` and `psi` are free scratch here. f(t, x) is evaluated afresh:
        // `k0` comes from the last stage equation and differs from it by the Newton error.
        let (xp, f0) = (&mut self.y1, &mut self.psi);
        sys.rhs(t, x, f0)?;
        xp.copy_from_slice(x);
        for j in 0..n {
            let dj = (1e-16 * x[j].abs().max(1e-5)).sqrt();
            xp[j] = x[j] + dj;
            sys.rhs(t, xp, &mut self.fz)?;
            xp[j] = x[j];
            for i in 0..n {
                self.jac[i * n + j] = (self.fz[i] - f0[i]) / dj;
            }
        }
        *evals += n + 1;
        Ok(())
    }

    /// Factors `W = I - d h J`; false if it is singular.
    fn factor(&mut self, h: f64) -> bool {
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                self.lu[i * n + j] = -D * h * self.jac[i * n + j];
            }
            self.lu[i * n + i] += 1.0;
        }
        self.h_lu = h;
        lu_factor(&mut self.lu, &mut self.piv, n)
    }

    /// Solves the stage equation `z = psi + d h f(tz, z)` for `z` (initial guess in `z`) by
    /// simplified Newton; false if it does not converge.
    #[allow(clippy::too_many_arguments)]
    fn newton<D2: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D2,
        tz: f64,
        h: f64,
        z: &mut [f64],
        evals: &mut usize,
    ) -> Result<bool, IntegrateError> {
        let n = self.n;
        let mut norm_old = 0.0;
        let mut eta = self.eta.max(f64::EPSILON).powf(0.8);
        for it in 0..MAX_NEWTON {
            sys.rhs(tz, z, &mut self.fz)?;
            *evals += 1;
            for i in 0..n {
                self.delta[i] = self.psi[i] + D * h * self.fz[i] - z[i];
            }
            lu_solve(&self.lu, &self.piv, n, &mut self.delta);
            let mut acc = 0.0;
            for i in 0..n {
                z[i] += self.delta[i];
                acc += (self.delta[i] / self.scale(z[i], z[i])).powi(2);
            }
            let nd = (acc / n.max(1) as f64).sqrt();
            if !nd.is_finite() {
                return Ok(false);
            }
            if it > 0 {
                let theta = nd / norm_old;
                self.theta_max = self.theta_max.max(theta);
                if theta >= 0.99 {
                    return Ok(false);
                }
                eta = theta / (1.0 - theta);
                // Predicted not to converge within the iterations left.
                let left = (MAX_NEWTON - 1 - it) as i32;
                if theta.powi(left) / (1.0 - theta) * nd > self.kappa {
                    return Ok(false);
                }
            }
            if eta * nd <= self.kappa || nd == 0.0 {
                self.eta = eta;
                return Ok(true);
            }
            norm_old = nd;
        }
        Ok(false)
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
        self.theta_max = 0.0;
        // Trapezoidal stage to t + gamma h, predicted by explicit Euler.
        let mut z = std::mem::take(&mut self.zg);
        for i in 0..n {
            self.psi[i] = x[i] + D * h * self.k0[i];
            z[i] = x[i] + GAMMA * h * self.k0[i];
        }
        let ok = self.newton(sys, t + GAMMA * h, h, &mut z, evals)?;
        self.zg = z;
        if !ok {
            return Ok(false);
        }
        for i in 0..n {
            self.kg[i] = (self.zg[i] - self.psi[i]) / (D * h);
        }
        // BDF2 stage to t + h, predicted by the line through x and z_gamma.
        let mut z = std::mem::take(&mut self.y1);
        for i in 0..n {
            self.psi[i] = x[i] + W * h * (self.k0[i] + self.kg[i]);
            z[i] = x[i] + (self.zg[i] - x[i]) / GAMMA;
        }
        let ok = self.newton(sys, t + h, h, &mut z, evals)?;
        self.y1 = z;
        if !ok {
            return Ok(false);
        }
        for i in 0..n {
            self.k1[i] = (self.y1[i] - self.psi[i]) / (D * h);
        }
        // Error estimate, filtered by W^-1.
        for i in 0..n {
            self.delta[i] = h * (E1 * self.k0[i] + E2 * self.kg[i] + E3 * self.k1[i]);
        }
        lu_solve(&self.lu, &self.piv, n, &mut self.delta);
        let mut acc = 0.0;
        for i in 0..n {
            acc += (self.delta[i] / self.scale(x[i], self.y1[i])).powi(2);
        }
        self.err = (acc / n.max(1) as f64).sqrt();
        // The continuous solution: the Hermite interpolant at t + gamma h against z_gamma. On a
        // stiff component the step-end values can be right to the tolerance over steps far too
        // long for any interpolant (x' = -1e6 (x - cos t) - sin t: steps of 5 s); this bounds them.
        let [h00, h10, h01, h11] = hermite(GAMMA);
        let mut acc = 0.0;
        for i in 0..n {
            let p = h00 * x[i] + h10 * h * self.k0[i] + h01 * self.y1[i] + h11 * h * self.k1[i];
            acc += ((p - self.zg[i]) / self.scale(self.zg[i], self.zg[i])).powi(2);
        }
        // That defect is O(h^4): the power 3/4 makes the driver's `err^(-1/3)` its own law.
        self.err = self.err.max((acc / n.max(1) as f64).sqrt().powf(0.75));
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
            rtol: s.rtol,
            atol: s.atol,
            kappa: (10.0 * f64::EPSILON / s.rtol).max(0.03_f64.min(s.rtol.sqrt())),
            k0: z(),
            kg: z(),
            k1: z(),
            zg: z(),
            y1: z(),
            psi: z(),
            fz: z(),
            delta: z(),
            jac: vec![0.0; n * n],
            lu: vec![0.0; n * n],
            piv: vec![0; n],
            have_jac: false,
            jac_current: false,
            h_lu: 0.0,
            eta: 1.0,
            theta_max: 0.0,
            newton_failed: false,
            err: 0.0,
            h: 0.0,
            jac_evals: 0,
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
        let mut evals = 0;
        if !self.have_jac {
            self.form_jacobian(sys, t, x, &mut evals)?;
        }
        loop {
            let factored = if self.h_lu == 0.0 || (h / self.h_lu - 1.0).abs() > 0.2 {
                self.factor(h)
            } else {
                true
            };
            let ok = factored && self.stages(sys, t, h, x, &mut evals)?;
            if ok {
                self.newton_failed = false;
                return Ok(evals);
            }
            if !self.jac_current {
                // An old Jacobian: form it here and try again with the same step.
                self.form_jacobian(sys, t, x, &mut evals)?;
                continue;
            }
            // A fresh Jacobian and still no convergence: a smaller step; W must be re-factored.
            self.newton_failed = true;
            self.h_lu = 0.0;
            self.eta = 1.0;
            return Ok(evals);
        }
    }

    fn y1(&self) -> &[f64] {
        &self.y1
    }

    fn error(&self, _h: f64, _x: &[f64], _s: &Settings) -> f64 {
        if self.newton_failed {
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
        self.jac_current = false;
        if self.theta_max > THETA_REFRESH {
            self.have_jac = false;
        }
    }

    fn jacobian_evals(&self) -> usize {
        self.jac_evals
    }
}

/// The cubic Hermite basis at `theta`: weights of `x0`, `h f0`, `x1`, `h f1`.
fn hermite(th: f64) -> [f64; 4] {
    let th2 = th * th;
    let th3 = th2 * th;
    [
        2.0 * th3 - 3.0 * th2 + 1.0,
        th3 - 2.0 * th2 + th,
        -2.0 * th3 + 3.0 * th2,
        th3 - th2,
    ]
}

/// In-place LU factorization with partial pivoting of the row-major `n x n` matrix `a`
/// (LAPACK's `getrf` convention: `piv[k]` is the row swapped with row `k`). False if singular.
fn lu_factor(a: &mut [f64], piv: &mut [usize], n: usize) -> bool {
    for k in 0..n {
        let mut p = k;
        let mut m = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > m {
                m = v;
                p = i;
            }
        }
        if m == 0.0 || !m.is_finite() {
            return false;
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let inv = 1.0 / a[k * n + k];
        for i in k + 1..n {
            let l = a[i * n + k] * inv;
            a[i * n + k] = l;
            if l != 0.0 {
                for j in k + 1..n {
                    a[i * n + j] -= l * a[k * n + j];
                }
            }
        }
    }
    true
}

/// Solves `A x = b` in place from the factors of [`lu_factor`].
fn lu_solve(a: &[f64], piv: &[usize], n: usize, b: &mut [f64]) {
    for k in 0..n {
        if piv[k] != k {
            b.swap(k, piv[k]);
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for j in 0..i {
            s -= a[i * n + j] * b[j];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for j in i + 1..n {
            s -= a[i * n + j] * b[j];
        }
        b[i] = s / a[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_a_pivoting_system() {
        let mut a = vec![0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let orig = a.clone();
        let mut piv = vec![0; 3];
        assert!(lu_factor(&mut a, &mut piv, 3));
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| orig[i * 3 + j] * x[j]).sum())
            .collect();
        lu_solve(&a, &piv, 3, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
    }
}
