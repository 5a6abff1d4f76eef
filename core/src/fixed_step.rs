//! Fixed-step integrators on `[f64; N]`, with no heap: what an embedded controller runs.
//!
//! The right-hand side is any `FnMut(t, &x, &mut dx) -> Result<(), E>` (a generated scene's
//! function and solve, a test problem); its error comes back as [`StepError::Rhs`].

use crate::linalg::lu_solve_inplace;
use crate::math::abs;

/// Why a fixed step failed.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError<E> {
    /// The right-hand side failed.
    Rhs(E),
    /// The Newton matrix `I - h gamma J` is singular (column given).
    Singular(usize),
    /// The Newton iteration did not converge in the allowed iterations (stage given).
    NoConvergence(usize),
}

/// One classical Runge-Kutta step of order 4 from `(t, x)` with step `h`; `x` is overwritten by
/// the state at `t + h`. Four right-hand sides.
///
/// On fixed arrays, the five work vectors on the stack: [`rk4_step_with`] for `[f64; N]`.
pub fn rk4_step<const N: usize, E>(
    f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N]) -> Result<(), E>,
    t: f64,
    x: &mut [f64; N],
    h: f64,
) -> Result<(), StepError<E>> {
    let [k1, k2, k3, k4, tmp] = &mut [[0.0; N]; 5];
    rk4_step_with(f, t, x, h, [k1, k2, k3, k4, tmp]).map_err(StepError::Rhs)
}

/// One classical Runge-Kutta step of order 4 from `(t, x)` with step `h` on any state that is a
/// slice of `f64` (`[f64; N]`, or `[f64]` of a run-time size), with the caller's work vectors
/// `[k1, k2, k3, k4, tmp]` (each as long as `x`); `x` is overwritten by the state at `t + h`.
/// Four right-hand sides; the right-hand side's error is returned as it is.
///
/// The one RK4 step of flexmb: [`rk4_step`] is this on fixed arrays, the runtime's fixed-step
/// driver calls it on its own buffers. Hand-written rather than taken from an ODE crate because
/// it must be `no_std`, allocation-free and generic over the fixed-size state of a generated
/// scene.
pub fn rk4_step_with<S: ?Sized + AsRef<[f64]> + AsMut<[f64]>, E>(
    f: &mut impl FnMut(f64, &S, &mut S) -> Result<(), E>,
    t: f64,
    x: &mut S,
    h: f64,
    [k1, k2, k3, k4, tmp]: [&mut S; 5],
) -> Result<(), E> {
    // tmp <- x + c k
    fn stage(tmp: &mut [f64], x: &[f64], c: f64, k: &[f64]) {
        for ((tj, xj), kj) in tmp.iter_mut().zip(x).zip(k) {
            *tj = xj + c * kj;
        }
    }
    let n = x.as_ref().len();
    assert!(
        [&*k1, &*k2, &*k3, &*k4, &*tmp]
            .iter()
            .all(|k| k.as_ref().len() == n),
        "RK4 work vectors of another length than the state's {n}"
    );
    f(t, x, k1)?;
    stage(tmp.as_mut(), x.as_ref(), 0.5 * h, k1.as_ref());
    f(t + 0.5 * h, tmp, k2)?;
    stage(tmp.as_mut(), x.as_ref(), 0.5 * h, k2.as_ref());
    f(t + 0.5 * h, tmp, k3)?;
    stage(tmp.as_mut(), x.as_ref(), h, k3.as_ref());
    f(t + h, tmp, k4)?;
    let (k1, k2, k3, k4) = (k1.as_ref(), k2.as_ref(), k3.as_ref(), k4.as_ref());
    for (j, xj) in x.as_mut().iter_mut().enumerate() {
        *xj += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    Ok(())
}

/// `gamma = 1 - 1/sqrt(2)` of [`Sdirk2`] (a constant: no square root at run time).
pub const SDIRK2_GAMMA: f64 = 1.0 - core::f64::consts::FRAC_1_SQRT_2;

/// The two-stage, stiffly accurate, L-stable SDIRK of order 2 (R. Alexander, SIAM J. Numer.
/// Anal. 14, 1977): `c = (g, 1)`, `A = [[g, 0], [1 - g, g]]`, `b = (1 - g, g)`,
/// `g = 1 - 1/sqrt(2)`. Each stage solves `Z = s + h g f(t_i, Z)` by a simplified Newton
/// iteration on the matrix `I - h g J`, with `J` the finite-difference Jacobian at the step's
/// start (`N + 1` right-hand sides), factored once per stage on fixed arrays.
#[derive(Debug, Clone, Copy)]
pub struct Sdirk2 {
    /// Newton stops when the max-norm of the update is below `tol * (1 + |Z|_max)` (the default
    /// 1e-10 sits above the round-off floor of a finite-difference Jacobian's iteration).
    pub tol: f64,
    /// Newton iterations per stage before [`StepError::NoConvergence`].
    pub max_iter: usize,
}

impl Default for Sdirk2 {
    fn default() -> Self {
        Sdirk2 {
            tol: 1e-10,
            max_iter: 20,
        }
    }
}

impl Sdirk2 {
    /// One step from `(t, x)` with step `h`; `x` is overwritten by the state at `t + h`.
    /// Returns the number of right-hand sides evaluated.
    pub fn step<const N: usize, E>(
        &self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N]) -> Result<(), E>,
        t: f64,
        x: &mut [f64; N],
        h: f64,
    ) -> Result<usize, StepError<E>> {
        let g = SDIRK2_GAMMA;
        let hg = h * g;
        let mut evals = 0;
        // The Jacobian by forward differences at (t, x).
        let mut f0 = [0.0; N];
        f(t, x, &mut f0).map_err(StepError::Rhs)?;
        evals += 1;
        let mut jac = [[0.0; N]; N];
        let mut xp = *x;
        let mut fp = [0.0; N];
        for j in 0..N {
            // sqrt(machine epsilon) relative step
            let d = 1.490_116_119_384_765_6e-8 * abs(x[j]).max(1.0);
            xp[j] = x[j] + d;
            f(t, &xp, &mut fp).map_err(StepError::Rhs)?;
            evals += 1;
            xp[j] = x[j];
            for i in 0..N {
                jac[i][j] = (fp[i] - f0[i]) / d;
            }
        }
        let mut newton = [[0.0; N]; N];
        for i in 0..N {
            for j in 0..N {
                newton[i][j] = if i == j { 1.0 } else { 0.0 } - hg * jac[i][j];
            }
        }
        // Stage 1: Z1 = x + h g f(t + g h, Z1); then K1 = (Z1 - x) / (h g).
        let mut z1 = *x;
        evals += self.solve_stage(f, t + g * h, x, hg, &newton, &mut z1, 0)?;
        // Stage 2: Z2 = x + h (1 - g) K1 + h g f(t + h, Z2); x_new = Z2 (stiffly accurate).
        let mut s = [0.0; N];
        for i in 0..N {
            s[i] = x[i] + (1.0 - g) / g * (z1[i] - x[i]);
        }
        // Start from the explicit Euler guess x + h K1.
        let mut z2 = [0.0; N];
        for i in 0..N {
            z2[i] = x[i] + (z1[i] - x[i]) / g;
        }
        evals += self.solve_stage(f, t + h, &s, hg, &newton, &mut z2, 1)?;
        *x = z2;
        Ok(evals)
    }

    /// Solves `Z = s + hg f(t, Z)` for `Z` (starting from the given `z`); returns the rhs count.
    #[allow(clippy::too_many_arguments)]
    fn solve_stage<const N: usize, E>(
        &self,
        f: &mut impl FnMut(f64, &[f64; N], &mut [f64; N]) -> Result<(), E>,
        t: f64,
        s: &[f64; N],
        hg: f64,
        newton: &[[f64; N]; N],
        z: &mut [f64; N],
        stage: usize,
    ) -> Result<usize, StepError<E>> {
        let mut fz = [0.0; N];
        for it in 0..self.max_iter {
            f(t, z, &mut fz).map_err(StepError::Rhs)?;
            let mut r = [0.0; N];
            for i in 0..N {
                r[i] = s[i] + hg * fz[i] - z[i];
            }
            // NOTE: the matrix is refactored each iteration (a copy, then LU): simpler than
            // keeping the factors and pivots, and these systems are small.
            let mut m = *newton;
            lu_solve_inplace(&mut m, &mut r).map_err(StepError::Singular)?;
            let (mut dz, mut zn) = (0.0f64, 0.0f64);
            for i in 0..N {
                z[i] += r[i];
                dz = dz.max(abs(r[i]));
                zn = zn.max(abs(z[i]));
            }
            if dz <= self.tol * (1.0 + zn) {
                return Ok(it + 1);
            }
        }
        Err(StepError::NoConvergence(stage))
    }
}
