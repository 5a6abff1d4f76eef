//! The simplified Newton machinery of the singly diagonally implicit methods (TR-BDF2, ESDIRK4):
//! every implicit stage solves `z = psi + g h f(t_z, z)` with the same diagonal coefficient `g`, so
//! one iteration matrix `W = I - g h J` and its LU factors serve every stage of a step, and they
//! are kept across steps while the step size changes by less than 20 %.
//!
//! The iteration is RADAU5's (Hairer & Wanner, *Solving ODEs II*, Sec. IV.8): the contraction rate
//! `theta`, `eta = theta / (1 - theta)`, stop when `eta |dz| <= kappa`, give up when it is predicted
//! not to converge in the iterations left. The Jacobian comes from [`Dynamics::jacobian`] when the
//! system provides it (the generated path, or a test problem) or else from forward differences of
//! the right-hand side; it is reused over steps while Newton converges fast (`theta <= 0.2`) and
//! re-formed when an iteration fails or converges slowly.
//!
//! The storage (Jacobian, factors, scratch) is allocated once in [`Newton::new`]; nothing in a
//! step allocates. The dense LU is hand-written for the same reason: `nalgebra`'s `LU` takes its
//! matrix by value and allocates its permutation on every decomposition (the Jacobian must be kept
//! for the next factorization), and the scenes are small (n up to a few hundred).

// The stage loops index several arrays by component at once; iterators would hide that.
#![allow(clippy::needless_range_loop)]

use super::{IntegrateError, Settings};
use crate::dynamics::{Dynamics, JacobianKind};
// flexmb-core's LU over slices (the one the fixed-size solve of the generated path wraps): the
// factors and pivots live in this struct's buffers and are reused across Newton iterations and
// steps, so no factorization allocates (nalgebra's `LU` returns new matrices).
use flexmb_core::linalg::{lu_factor, lu_solve};

/// Newton iterations per stage before giving up.
const MAX_NEWTON: usize = 10;
/// Re-form the Jacobian at the next step when a stage contracted more slowly than this.
const THETA_REFRESH: f64 = 0.2;

pub(super) struct Newton {
    n: usize,
    rtol: f64,
    atol: f64,
    /// Newton tolerance on the tolerance-scaled correction.
    kappa: f64,
    /// `f` at the current iterate.
    fz: Vec<f64>,
    /// The Newton correction; also the scratch of [`Newton::solve`]'s callers.
    pub delta: Vec<f64>,
    jac: Vec<f64>,
    lu: Vec<f64>,
    piv: Vec<usize>,
    /// Scratch of the finite-difference Jacobian.
    xp: Vec<f64>,
    f0: Vec<f64>,
    /// A Jacobian is held / was formed at the current step's start.
    have_jac: bool,
    jac_current: bool,
    /// The step size `W` was factored for (0: none).
    h_lu: f64,
    /// Contraction estimate carried between solves (RADAU5's `faccon`).
    eta: f64,
    /// Slowest contraction of the last step.
    theta_max: f64,
    /// The last step failed to converge even with a fresh Jacobian.
    pub failed: bool,
    pub jac_evals: usize,
    pub lu_factorizations: usize,
    /// How the last Jacobian was formed.
    pub jac_kind: Option<JacobianKind>,
}

/// A method built on [`Newton`]: its diagonal coefficient and its stages.
pub(super) trait Implicit {
    /// The diagonal coefficient `g` of `W = I - g h J`.
    const GAMMA: f64;
    /// Keep the step size of the factors when the controller would grow it by less than 20 %
    /// ([`Newton::propose`], RADAU5's rule), and re-factor at every other change. Without it the
    /// factors serve any step within 20 % of theirs, and on a very stiff component the Newton
    /// iteration then contracts only by `|h / h_lu - 1|` per iteration.
    const HOLD_STEP: bool;
    fn newton(&mut self) -> &mut Newton;
    /// Every implicit stage and the error estimate with the current factors; false if Newton did
    /// not converge.
    fn stages<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
        evals: &mut usize,
    ) -> Result<bool, IntegrateError>;
}

/// One step attempt of an implicit method: forms the Jacobian if none is held, factors `W` when
/// the step size moved, solves the stages; on a failure with an old Jacobian forms a fresh one and
/// tries again at the same step, on a failure with a fresh one sets [`Newton::failed`] (the
/// driver then shrinks the step). Returns the right-hand sides used.
pub(super) fn step<M: Implicit, D: Dynamics + ?Sized>(
    m: &mut M,
    sys: &mut D,
    t: f64,
    h: f64,
    x: &[f64],
) -> Result<usize, IntegrateError> {
    let mut evals = 0;
    let hold = M::HOLD_STEP;
    if !m.newton().have_jac {
        m.newton().form_jacobian(sys, t, x, &mut evals)?;
    }
    loop {
        let nw = m.newton();
        let refactor = if hold {
            h != nw.h_lu
        } else {
            nw.h_lu == 0.0 || (h / nw.h_lu - 1.0).abs() > 0.2
        };
        let factored = if refactor {
            nw.factor(M::GAMMA, h)
        } else {
            true
        };
        let ok = factored && m.stages(sys, t, h, x, &mut evals)?;
        let nw = m.newton();
        if ok {
            nw.failed = false;
            return Ok(evals);
        }
        if !nw.jac_current {
            // An old Jacobian: form it here and try again with the same step.
            nw.form_jacobian(sys, t, x, &mut evals)?;
            continue;
        }
        // A fresh Jacobian and still no convergence: a smaller step; W must be re-factored.
        nw.failed = true;
        nw.h_lu = 0.0;
        nw.eta = 1.0;
        return Ok(evals);
    }
}

impl Newton {
    pub fn new(n: usize, s: &Settings) -> Newton {
        let z = || vec![0.0; n];
        Newton {
            n,
            rtol: s.rtol,
            atol: s.atol,
            kappa: (10.0 * f64::EPSILON / s.rtol).max(0.03_f64.min(s.rtol.sqrt())),
            fz: z(),
            delta: z(),
            jac: vec![0.0; n * n],
            lu: vec![0.0; n * n],
            piv: vec![0; n],
            xp: z(),
            f0: z(),
            have_jac: false,
            jac_current: false,
            h_lu: 0.0,
            eta: 1.0,
            theta_max: 0.0,
            failed: false,
            jac_evals: 0,
            lu_factorizations: 0,
            jac_kind: None,
        }
    }

    #[inline]
    pub fn scale(&self, a: f64, b: f64) -> f64 {
        self.atol + self.rtol * a.abs().max(b.abs())
    }

    /// `sqrt(mean((v_i / scale(a_i, b_i))^2))`.
    pub fn rms(&self, v: &[f64], a: &[f64], b: &[f64]) -> f64 {
        let mut acc = 0.0;
        for i in 0..self.n {
            acc += (v[i] / self.scale(a[i], b[i])).powi(2);
        }
        (acc / self.n.max(1) as f64).sqrt()
    }

    /// The Jacobian at `(t, x)`: the system's, or forward differences (`n + 1` right-hand sides).
    fn form_jacobian<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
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
            self.jac_kind = Some(sys.jacobian_kind());
            return Ok(());
        }
        self.jac_kind = Some(JacobianKind::FiniteDifferences);
        // f(t, x) is evaluated afresh: the method's first stage comes from the last stage
        // equation of the previous step and differs from it by the Newton error.
        sys.rhs(t, x, &mut self.f0)?;
        self.xp.copy_from_slice(x);
        for j in 0..n {
            let dj = (1e-16 * x[j].abs().max(1e-5)).sqrt();
            self.xp[j] = x[j] + dj;
            sys.rhs(t, &self.xp, &mut self.fz)?;
            self.xp[j] = x[j];
            for i in 0..n {
                self.jac[i * n + j] = (self.fz[i] - self.f0[i]) / dj;
            }
        }
        *evals += n + 1;
        Ok(())
    }

    /// Factors `W = I - g h J`; false if it is singular.
    fn factor(&mut self, g: f64, h: f64) -> bool {
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                self.lu[i * n + j] = -g * h * self.jac[i * n + j];
            }
            self.lu[i * n + i] += 1.0;
        }
        self.h_lu = h;
        self.lu_factorizations += 1;
        lu_factor(&mut self.lu, &mut self.piv, n).is_ok()
    }

    /// `delta <- W^-1 delta` (the error-estimate filter of Shampine), returned as a norm scaled
    /// by `x` and `y1`.
    pub fn filtered_norm(&mut self, x: &[f64], y1: &[f64]) -> f64 {
        lu_solve(&self.lu, &self.piv, self.n, &mut self.delta);
        self.rms(&self.delta, x, y1)
    }

    /// Solves the stage equation `z = psi + gh f(tz, z)` for `z` (initial guess in `z`) by
    /// simplified Newton; false if it does not converge.
    pub fn solve_stage<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        tz: f64,
        gh: f64,
        psi: &[f64],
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
                self.delta[i] = psi[i] + gh * self.fz[i] - z[i];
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

    /// The step to take when the controller asks for `h`: the factors' step if `h` is at most
    /// 20 % larger (RADAU5's `facr` rule: no new factorization for a small growth).
    pub fn propose(&self, h: f64) -> f64 {
        if self.h_lu > 0.0 && h >= self.h_lu && h <= 1.2 * self.h_lu {
            self.h_lu
        } else {
            h
        }
    }

    /// Called at the start of a step's stages.
    pub fn begin_stages(&mut self) {
        self.theta_max = 0.0;
    }

    /// After an accepted step: the Jacobian is no longer at the step start; re-form it at the
    /// next step if Newton contracted slowly.
    pub fn accept(&mut self) {
        self.jac_current = false;
        if self.theta_max > THETA_REFRESH {
            self.have_jac = false;
        }
    }
}

/// The cubic Hermite basis at `theta`: weights of `x0`, `h f0`, `x1`, `h f1`.
pub(super) fn hermite(th: f64) -> [f64; 4] {
    let th2 = th * th;
    let th3 = th2 * th;
    [
        2.0 * th3 - 3.0 * th2 + 1.0,
        th3 - 2.0 * th2 + th,
        -2.0 * th3 + 3.0 * th2,
        th3 - th2,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_a_pivoting_system() {
        let mut a = vec![0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let orig = a.clone();
        let mut piv = vec![0; 3];
        assert!(lu_factor(&mut a, &mut piv, 3).is_ok());
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| orig[i * 3 + j] * x[j]).sum())
            .collect();
        lu_solve(&a, &piv, 3, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
    }

    /// The LU the implicit methods use (flexmb-core's, the one the fixed-size solve wraps) at
    /// run-time sizes against nalgebra's: the same solution of `I - g h J` systems of the kind
    /// the Newton iterations solve, and the same verdict on a singular matrix.
    #[test]
    fn lu_matches_nalgebras_at_run_time_sizes() {
        for n in [1usize, 2, 3, 8, 21] {
            let jac = nalgebra::DMatrix::from_fn(n, n, |i, j| {
                ((i * 13 + j * 7) % 11) as f64 - 5.0 + if i == j { 0.0 } else { 0.25 }
            });
            let w = nalgebra::DMatrix::<f64>::identity(n, n) - 0.4 * &jac;
            let rhs = nalgebra::DVector::from_fn(n, |i, _| (i as f64 + 0.5).sin());
            let expected = w.clone().lu().solve(&rhs).expect("nonsingular");
            // Row-major, as the Newton matrix is stored.
            let mut a: Vec<f64> = (0..n * n).map(|k| w[(k / n, k % n)]).collect();
            let mut piv = vec![0; n];
            lu_factor(&mut a, &mut piv, n).unwrap();
            let mut b = rhs.as_slice().to_vec();
            lu_solve(&a, &piv, n, &mut b);
            let scale = expected.amax().max(1.0);
            for i in 0..n {
                assert!(
                    (b[i] - expected[i]).abs() < 1e-12 * scale,
                    "dim {n}, row {i}: {} against nalgebra's {}",
                    b[i],
                    expected[i]
                );
            }
        }
        let singular =
            nalgebra::DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0]);
        let mut a = singular.transpose().as_slice().to_vec();
        assert!(singular.lu().solve(&nalgebra::DVector::zeros(3)).is_none());
        assert!(lu_factor(&mut a, &mut [0; 3], 3).is_err());
    }
}
