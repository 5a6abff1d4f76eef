//! The least total duration over the parameters that reach the target: the reduced-gradient
//! method along the null space of the miss's Jacobian, restored onto the target by
//! Levenberg-Marquardt after every step.

use super::levenberg_marquardt::{fd_jacobian, levenberg_marquardt, Residual};
use super::shooting::MISS_TOL;
use nalgebra::DVector;

/// What [`shortest_reaching`] reached: piece lengths on the target, their sum, and the
/// reduced gradient `|Z^T 1|` of `T` along the solutions (zero at a local minimum).
#[derive(Debug, Clone)]
pub struct Shortest {
    pub p: Vec<f64>,
    pub t_final: f64,
    pub miss: f64,
    /// Dimension of the set of solutions through `p` (parameters minus independent conditions).
    pub freedom: usize,
    pub reduced_gradient: f64,
    pub iterations: usize,
}

/// The least `T = sum p` over the piece lengths `p` that reach the target (`f(p) = 0`), from
/// `p0`: Levenberg-Marquardt restores `f = 0`; where there are more pieces than independent
/// conditions (the null space `Z` of the Jacobian, from its singular values), the
/// reduced-gradient method steps along `-Z Z^T 1` and restores, with the step length adapted,
/// until the reduced gradient vanishes (the first-order condition `1 = J^T nu`: in switch-time
/// form, Pontryagin's). `None` if `f = 0` cannot be restored from `p0`.
pub fn shortest_reaching(
    f: &mut Residual<'_>,
    p0: &[f64],
    h: f64,
    project: &dyn Fn(&mut [f64]),
    max_iter: usize,
) -> Option<Shortest> {
    shortest_weighted(f, p0, &vec![1.0; p0.len()], h, project, max_iter)
}

/// [`shortest_reaching`] with `T = w . p`: the parameters with weight 0 (the torque values of
/// a free arc) are not durations.
pub fn shortest_weighted(
    f: &mut Residual<'_>,
    p0: &[f64],
    w: &[f64],
    h: f64,
    project: &dyn Fn(&mut [f64]),
    max_iter: usize,
) -> Option<Shortest> {
    let dur = |p: &[f64]| p.iter().zip(w).map(|(a, b)| a * b).sum::<f64>();
    let wv = DVector::from_column_slice(w);
    let restore = |f: &mut Residual<'_>, p: &[f64]| {
        levenberg_marquardt(f, p, h, project, 40).filter(|r| r.miss < MISS_TOL)
    };
    let mut cur = restore(f, p0)?;
    let n = cur.p.len();
    let mut t = dur(&cur.p);
    let mut step = 0.02 * t;
    let (mut freedom, mut grad, mut it) = (0, 0.0, 0);
    while it < max_iter {
        it += 1;
        let jac = fd_jacobian(f, &cur.p, h)?;
        let eig = (jac.transpose() * &jac).symmetric_eigen();
        let top = eig.eigenvalues.amax();
        let null: Vec<usize> = (0..n)
            .filter(|&i| eig.eigenvalues[i] <= 1e-10 * top)
            .collect();
        freedom = null.len();
        // d = -Z Z^T w, the steepest descent of T among the directions that keep f = 0.
        let mut d = DVector::zeros(n);
        for &i in &null {
            let z = eig.eigenvectors.column(i);
            d -= z * z.dot(&wv);
        }
        grad = d.norm();
        if grad < 1e-9 {
            break;
        }
        let mut moved = false;
        while step > 1e-10 * t {
            let scale = step / d.amax();
            let mut trial: Vec<f64> = cur
                .p
                .iter()
                .zip(d.iter())
                .map(|(a, b)| a + scale * b)
                .collect();
            project(&mut trial);
            if let Some(r) = restore(f, &trial) {
                let tr = dur(&r.p);
                if tr < t {
                    let gain = t - tr;
                    cur = r;
                    t = tr;
                    step *= 2.0;
                    moved = gain > 1e-13 * t;
                    break;
                }
            }
            step *= 0.25;
        }
        if !moved {
            break;
        }
    }
    Some(Shortest {
        t_final: t,
        miss: cur.miss,
        p: cur.p,
        freedom,
        reduced_gradient: grad,
        iterations: it,
    })
}
