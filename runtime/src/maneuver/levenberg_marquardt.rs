//! Levenberg-Marquardt on a residual that may fail (an integration that stops), with
//! central finite-difference Jacobians: a failed evaluation is an infinitely bad trial step.

use super::shooting::MISS_TOL;
use nalgebra::{DMatrix, DVector};

/// A residual map `p -> r(p)` that may fail (an integration that stops).
pub type Residual<'a> = dyn FnMut(&[f64]) -> Result<DVector<f64>, String> + 'a;

/// What Levenberg-Marquardt reached.
#[derive(Debug, Clone)]
pub struct LmResult {
    pub p: Vec<f64>,
    /// Largest |residual| at `p`.
    pub miss: f64,
    pub iterations: usize,
}

/// Levenberg-Marquardt on `f(p) = 0` (least squares), central-difference Jacobian with steps
/// `h`, `project` keeping `p` feasible. A failed evaluation counts as an infinite residual.
pub fn levenberg_marquardt(
    f: &mut Residual<'_>,
    p0: &[f64],
    h: f64,
    project: &dyn Fn(&mut [f64]),
    max_iter: usize,
) -> Option<LmResult> {
    let n = p0.len();
    let mut p = p0.to_vec();
    project(&mut p);
    let mut r = f(&p).ok()?;
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut it = 0;
    while it < max_iter && r.amax() > MISS_TOL * 1e-2 {
        it += 1;
        let jac = fd_jacobian(f, &p, h)?;
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let dmax = jtj.diagonal().amax().max(1e-300);
        let mut accepted = false;
        for _ in 0..12 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-9 * dmax);
            }
            let Some(dp) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial: Vec<f64> = p.iter().zip(dp.iter()).map(|(a, b)| a + b).collect();
            project(&mut trial);
            if let Ok(rt) = f(&trial) {
                let c = rt.norm_squared();
                if c < cost {
                    let step: f64 = p
                        .iter()
                        .zip(&trial)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    p = trial;
                    r = rt;
                    cost = c;
                    lambda = (lambda / 3.0).max(1e-12);
                    accepted = true;
                    if step < 1e-15 * (1.0 + p.iter().map(|x| x.abs()).fold(0.0, f64::max)) {
                        return Some(LmResult {
                            p,
                            miss: r.amax(),
                            iterations: it,
                        });
                    }
                    break;
                }
            }
            lambda *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    Some(LmResult {
        p,
        miss: r.amax(),
        iterations: it,
    })
}

/// Central-difference Jacobian of `f` at `p` (steps `h`); `None` if an evaluation fails.
pub(super) fn fd_jacobian(f: &mut Residual<'_>, p: &[f64], h: f64) -> Option<DMatrix<f64>> {
    let mut jac: Option<DMatrix<f64>> = None;
    for j in 0..p.len() {
        let (mut a, mut b) = (p.to_vec(), p.to_vec());
        a[j] += h;
        b[j] -= h;
        let (ra, rb) = (f(&a).ok()?, f(&b).ok()?);
        let jac = jac.get_or_insert_with(|| DMatrix::zeros(ra.len(), p.len()));
        jac.set_column(j, &((ra - rb) / (2.0 * h)));
    }
    jac
}
