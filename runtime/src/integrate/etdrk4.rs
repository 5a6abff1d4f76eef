//! Exponential time differencing Runge-Kutta of order 4 (Cox & Matthews 2002, "Exponential time
//! differencing for stiff systems", J. Comput. Phys. 176), fixed step.
//!
//! The system is split as `x_dot = L x + N(t, x)` with `L` the Jacobian `df/dx` at the start of
//! the run (the system's own, [`Dynamics::jacobian`], else central differences) and
//! `N = f - L x` the rest. The linear part is integrated exactly, through the matrix functions
//! `phi_k(h L)`, so the elastic modes' fast oscillation does not bound the step: the step only has
//! to follow how `N` varies along the solution (the maneuver, the configuration's effect on the
//! modes, the control). A step is
//!
//! ```text
//! a = e^{hL/2} x + h/2 phi1(hL/2) N(t, x)
//! b = e^{hL/2} x + h/2 phi1(hL/2) N(t + h/2, a)
//! c = e^{hL/2} a + h/2 phi1(hL/2) (2 N(t + h/2, b) - N(t, x))
//! x+ = e^{hL} x + h [ (phi1 - 3 phi2 + 4 phi3) N(t, x) + 2 (phi2 - 2 phi3) (N(a) + N(b))
//!                   + (4 phi3 - phi2) N(t + h, c) ]
//! ```
//!
//! (Hochbruck & Ostermann 2010, "Exponential integrators", Acta Numerica, Sec. 2.3, in their
//! `phi` notation). Steps are shortened, as RK4's, so that they end on every output time and
//! breakpoint; the matrix functions are formed once per distinct step (a run on an even output
//! grid has one or two).
//!
//! With [`Settings::relinearize`] `= k > 0`, `L` is formed again, at the state and time where
//! the step starts, every `k` steps, and the matrix functions with it. A scene whose stiff modes
//! move with its configuration (the maneuver turns the outer beams, which changes the modes the
//! first-order solution sees; a spin-up stiffens them) then keeps the stiff part in `L` where a
//! frozen `L` leaves the change of it in `N`, whose explicit stages set the error. It costs one
//! Jacobian and one set of matrix functions (about 1.4 ms at n = 56) per refresh; the step and
//! the stages are unchanged.
//!
//! The matrix functions `phi_0 = exp`, `phi_1`, `phi_2`, `phi_3` of `A = hL` are computed here,
//! not by a crate: nalgebra has `exp` but not the `phi_k`, and `L` is singular (a free body's
//! positions integrate its velocities), so `phi_1 = A^-1 (e^A - I)` cannot be formed from `exp`.
//! They come from their Taylor series at `A / 2^s` and the modified squaring of Skaflestad &
//! Wright (2009, "The scaling and modified squaring method for matrix functions related to the
//! exponential", Appl. Numer. Math. 59), `phi_k(2z) = 2^-k [phi_0(z) phi_k(z) + sum_{j=1..k}
//! phi_j(z) / (k-j)!]`.

use super::{fixed, IntegrateError, OnOutput, Settings, Stats};
use crate::dynamics::Dynamics;
use nalgebra::DMatrix;

/// Taylor degree at the scaled argument (`alpha_4(A / 2^s) <= 1/2`, below): the truncation
/// error of every `phi_k` is below `sum_{i > 14} 0.5^i / i! ~ 2e-17`.
const TAYLOR_DEGREE: usize = 14;

/// The matrix 1-norm (largest column sum); NaN if an entry is (`f64::max` would drop it).
fn norm1(a: &DMatrix<f64>) -> f64 {
    a.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, |m, v| {
            if m.is_nan() || v.is_nan() {
                f64::NAN
            } else {
                m.max(v)
            }
        })
}

/// `phi_0(A) .. phi_3(A)`: `phi_k(A) = sum_i A^i / (i + k)!`.
///
/// The scaling `s` is set by `alpha_4 = max(||A^4||^(1/4), ||A^5||^(1/5))`, not by `||A||`:
/// for a series with non-negative coefficients from degree 15 on, the tail at `A` is bounded by
/// the scalar tail at `alpha_4` (Al-Mohy & Higham 2009, "A new scaling and squaring algorithm
/// for the matrix exponential", SIAM J. Matrix Anal. Appl. 31, Thm. 4.2, `p = 4`,
/// `p (p - 1) <= 15`). A flexible scene's `L` is far from normal: the three-beam example's
/// `||hL||_1` is about 1e4 times its spectral radius, the stiff appendage's 3e5 times, and each
/// squaring saved is one less amplification of round-off.
///
/// Before that, `A` is balanced (nalgebra's Parlett-Reinsch: `B = D^-1 A D`, `D` diagonal with
/// powers of two, so exactly), and `phi_k(A) = D phi_k(B) D^-1`. Where `A` is far from normal
/// because its rows and columns are of different sizes (an elastic rate row holds `omega^2`,
/// its position row 1), `B` has the smaller powers, so fewer squarings amplify round-off.
///
/// `None` when `A` has a non-finite entry or its norm overflows (its functions would be NaN).
pub(crate) fn phi_functions(a: &DMatrix<f64>) -> Option<[DMatrix<f64>; 4]> {
    let n = a.nrows();
    if !norm1(a).is_finite() {
        return None;
    }
    let mut a = a.clone();
    // nalgebra's balancing sums squares of a column and a row: beyond 1e150 they overflow and
    // its loop never ends (`inf / 2` is `inf`). Such an `hL` overflows its powers anyway; it
    // goes through unbalanced, as before, to the `None` or the non-finite step it gives.
    let scaling = if a.iter().all(|v| v.abs() < 1e150) {
        nalgebra::linalg::balancing::balance_parlett_reinsch(&mut a)
    } else {
        nalgebra::DVector::from_element(n, 1.0)
    };
    let a = &a;
    let norm = norm1(a);
    if !norm.is_finite() {
        return None;
    }
    let a2 = a * a;
    let a4 = &a2 * &a2;
    // A power that overflowed (inf, or NaN from inf - inf) bounds nothing: `||A||` still does.
    let d = |v: f64| if v.is_finite() { v } else { f64::INFINITY };
    let alpha = d(norm1(&a4).powf(0.25))
        .max(d(norm1(&(&a4 * a)).powf(0.2)))
        .min(norm);
    // At most 2 + log2(f64::MAX) = 1026 squarings.
    let s = if alpha > 0.5 {
        (2.0 * alpha).log2().ceil() as i32
    } else {
        0
    };
    let scaled = a * 2f64.powi(-s);
    // Powers A^0 .. A^m of the scaled argument.
    let mut powers = vec![DMatrix::identity(n, n)];
    for i in 1..=TAYLOR_DEGREE {
        powers.push(&powers[i - 1] * &scaled);
    }
    let mut factorial = [1.0f64; TAYLOR_DEGREE + 4];
    for i in 1..factorial.len() {
        factorial[i] = factorial[i - 1] * i as f64;
    }
    let mut phi: [DMatrix<f64>; 4] = std::array::from_fn(|k| {
        let mut m = DMatrix::zeros(n, n);
        // Smallest terms first.
        for i in (0..=TAYLOR_DEGREE).rev() {
            m += &powers[i] / factorial[i + k];
        }
        m
    });
    for _ in 0..s {
        phi = doubled(&phi);
    }
    for m in phi.iter_mut() {
        nalgebra::linalg::balancing::unbalance(m, &scaling);
    }
    Some(phi)
}

/// `phi_k(2A)` from `phi_k(A)`, `k = 0..3`: the modified squaring.
fn doubled([p0, p1, p2, p3]: &[DMatrix<f64>; 4]) -> [DMatrix<f64>; 4] {
    [
        p0 * p0,
        (p0 * p1 + p1) / 2.0,
        (p0 * p2 + p1 + p2) / 4.0,
        (p0 * p3 + p1 / 2.0 + p2 + p3) / 8.0,
    ]
}

/// The matrices of one step `h`, column-major `n x n`.
struct StepMatrices {
    h: f64,
    /// `e^{hL/2}`, `h/2 phi1(hL/2)`, `e^{hL}` and the three weights of the last stage.
    e_half: Vec<f64>,
    q_half: Vec<f64>,
    e_full: Vec<f64>,
    w1: Vec<f64>,
    w2: Vec<f64>,
    w3: Vec<f64>,
}

impl StepMatrices {
    /// `None` when `hL` overflows (see [`phi_functions`]).
    fn new(l: &DMatrix<f64>, h: f64) -> Option<StepMatrices> {
        let half = phi_functions(&(l * (h / 2.0)))?;
        let full = doubled(&half);
        let [e, p1, p2, p3] = &full;
        let col = |m: &DMatrix<f64>| m.as_slice().to_vec();
        Some(StepMatrices {
            h,
            e_half: col(&half[0]),
            q_half: col(&(&half[1] * (h / 2.0))),
            e_full: col(e),
            w1: col(&((p1 - p2 * 3.0 + p3 * 4.0) * h)),
            w2: col(&((p2 - p3 * 2.0) * (2.0 * h))),
            w3: col(&((p3 * 4.0 - p2) * h)),
        })
    }
}

/// `y = M v` (`accumulate = false`) or `y += M v` (`true`), `M` column-major `n x n`: by
/// columns, two per pass over `y`, so that the inner loop is an axpy the compiler vectorizes.
/// Each `y_i` adds its terms in column order whatever the lane width, so the AVX2 twin (four
/// lanes, where the CPU has it) gives the same bits as the SSE2 code (two): `a * b + c` is never
/// contracted into an FMA in Rust. Hand-written rather than nalgebra's `gemv`: the matrices are
/// kept as flat column-major slices, and nalgebra's generic kernel neither takes two columns a
/// pass nor has the AVX2 twin (the products are most of a step's cost at n = 56).
#[inline]
fn gemv(m: &[f64], v: &[f64], y: &mut [f64], accumulate: bool) {
    if !accumulate {
        y.iter_mut().for_each(|y| *y = 0.0);
    }
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { gemv_avx2(m, v, y) };
    }
    gemv_lanes(m, v, y)
}

/// [`gemv_lanes`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gemv_avx2(m: &[f64], v: &[f64], y: &mut [f64]) {
    gemv_lanes(m, v, y)
}

/// `y += M v`, the body of [`gemv`].
#[inline(always)]
fn gemv_lanes(m: &[f64], v: &[f64], y: &mut [f64]) {
    let n = v.len();
    let mut j = 0;
    while j + 1 < n {
        let (c0, c1) = (&m[j * n..(j + 1) * n], &m[(j + 1) * n..(j + 2) * n]);
        let (v0, v1) = (v[j], v[j + 1]);
        for ((yi, a), b) in y.iter_mut().zip(c0).zip(c1) {
            *yi = (*yi + a * v0) + b * v1;
        }
        j += 2;
    }
    if j < n {
        let (c, vj) = (&m[j * n..(j + 1) * n], v[j]);
        for (yi, a) in y.iter_mut().zip(c) {
            *yi += a * vj;
        }
    }
}

/// The linear part `L`: the system's Jacobian at `(t, x)`, else central differences.
fn linear_part<D: Dynamics + ?Sized>(
    sys: &mut D,
    t: f64,
    x: &[f64],
    stats: &mut Stats,
) -> Result<DMatrix<f64>, IntegrateError> {
    let n = x.len();
    let mut jac = vec![0.0; n * n];
    stats.jacobian_evals += 1;
    if sys.jacobian(t, x, &mut jac)? {
        stats.jacobian = Some(sys.jacobian_kind());
        return finite(sys, t, DMatrix::from_row_slice(n, n, &jac));
    }
    let (mut xp, mut fa, mut fb) = (x.to_vec(), vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        let d = 1e-6 * (1.0 + x[j].abs());
        xp[j] = x[j] + d;
        sys.rhs(t, &xp, &mut fa)?;
        xp[j] = x[j] - d;
        sys.rhs(t, &xp, &mut fb)?;
        xp[j] = x[j];
        for i in 0..n {
            jac[i * n + j] = (fa[i] - fb[i]) / (2.0 * d);
        }
    }
    stats.rhs_evals += 2 * n;
    stats.jacobian = Some(crate::dynamics::JacobianKind::FiniteDifferences);
    finite(sys, t, DMatrix::from_row_slice(n, n, &jac))
}

/// `L` itself, or the error naming its first non-finite entry (its matrix functions would be
/// NaN, and the run would stop at its first step without saying why).
fn finite<D: Dynamics + ?Sized>(
    sys: &D,
    t: f64,
    l: DMatrix<f64>,
) -> Result<DMatrix<f64>, IntegrateError> {
    match l.iter().position(|v| !v.is_finite()) {
        None => Ok(l),
        Some(k) => {
            let (i, j) = (k % l.nrows(), k / l.nrows());
            Err(IntegrateError::Dynamics(crate::dynamics::DynamicsError {
                t,
                message: format!(
                    "the Jacobian that ETDRK4 takes as its linear part is {} in row `{}` \
                     (the rate of that state), column `{}`: the state is outside the model's \
                     validity or the model's data are wrong",
                    l[(i, j)],
                    sys.state_name(i),
                    sys.state_name(j),
                ),
            }))
        }
    }
}

pub(super) fn run<D: Dynamics + ?Sized>(
    sys: &mut D,
    x0: &[f64],
    t_out: &[f64],
    stops: &[f64],
    settings: &Settings,
    observer: &mut OnOutput<'_>,
) -> Result<Stats, IntegrateError> {
    let n = x0.len();
    let mut setup = Stats::default();
    if t_out.len() == 1 {
        // Nothing to step: no linear part either.
        return Ok(setup);
    }
    sys.begin_segment(t_out[0], stops[0]);
    let mut l = linear_part(sys, t_out[0], x0, &mut setup)?;
    // Steps taken with the current `l` (the refresh of `Settings::relinearize`).
    let mut with_l = 0usize;
    let mut cache: Vec<StepMatrices> = Vec::new();
    let [mut n0, mut na, mut nb, mut nc, mut a, mut b, mut ex, mut lx]: [Vec<f64>; 8] =
        std::array::from_fn(|_| vec![0.0; n]);
    // N(t, x) = f(t, x) - L x into `out`.
    fn nonlinear<D: Dynamics + ?Sized>(
        sys: &mut D,
        l: &DMatrix<f64>,
        t: f64,
        x: &[f64],
        out: &mut [f64],
        lx: &mut [f64],
    ) -> Result<(), IntegrateError> {
        sys.rhs(t, x, out)?;
        gemv(l.as_slice(), x, lx, false);
        out.iter_mut().zip(lx.iter()).for_each(|(o, l)| *o -= l);
        Ok(())
    }
    let mut stats = fixed::run(
        sys,
        x0,
        t_out,
        stops,
        settings,
        observer,
        4,
        |sys, ti, h, x| {
            if settings.relinearize > 0 && with_l == settings.relinearize {
                l = linear_part(sys, ti, x, &mut setup)?;
                cache.clear();
                with_l = 0;
            }
            with_l += 1;
            // The output grid's points are `i dt`, so the steps of its intervals differ by a few
            // ulps: within 64 ulps of `h` a cached step's matrices serve (their error,
            // `64 eps ||hL||`, is far below the method's).
            let c = match cache
                .iter()
                .position(|c| (c.h - h).abs() <= 64.0 * f64::EPSILON * h)
            {
                Some(k) => &cache[k],
                None => {
                    let m = StepMatrices::new(&l, h).ok_or_else(|| {
                        IntegrateError::Settings(format!(
                            "ETDRK4: the linear part times the step h = {h:e} s overflows; \
                             reduce --dt"
                        ))
                    })?;
                    cache.push(m);
                    &cache[cache.len() - 1]
                }
            };
            nonlinear(sys, &l, ti, x, &mut n0, &mut lx)?;
            // a = e^{hL/2} x + h/2 phi1(hL/2) N(t, x); e^{hL/2} x is kept for b.
            gemv(&c.e_half, x, &mut ex, false);
            a.copy_from_slice(&ex);
            gemv(&c.q_half, &n0, &mut a, true);
            nonlinear(sys, &l, ti + 0.5 * h, &a, &mut na, &mut lx)?;
            // b = e^{hL/2} x + h/2 phi1(hL/2) N(a)
            b.copy_from_slice(&ex);
            gemv(&c.q_half, &na, &mut b, true);
            nonlinear(sys, &l, ti + 0.5 * h, &b, &mut nb, &mut lx)?;
            // c = e^{hL/2} a + h/2 phi1(hL/2) (2 N(b) - N(t, x)), into `ex`.
            for j in 0..n {
                lx[j] = 2.0 * nb[j] - n0[j];
            }
            gemv(&c.e_half, &a, &mut ex, false);
            gemv(&c.q_half, &lx, &mut ex, true);
            nonlinear(sys, &l, ti + h, &ex, &mut nc, &mut lx)?;
            // x+ = e^{hL} x + W1 N(t, x) + W2 (N(a) + N(b)) + W3 N(c)
            for j in 0..n {
                na[j] += nb[j];
            }
            gemv(&c.e_full, x, &mut b, false);
            gemv(&c.w1, &n0, &mut b, true);
            gemv(&c.w2, &na, &mut b, true);
            gemv(&c.w3, &nc, &mut b, true);
            x.copy_from_slice(&b);
            Ok(())
        },
    )?;
    stats.rhs_evals += setup.rhs_evals;
    stats.jacobian_evals = setup.jacobian_evals;
    stats.jacobian = setup.jacobian;
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paired-column product (and its AVX2 twin where the CPU has one) gives the same bits
    /// as the column-by-column sum it replaced, odd and even sizes, `y =` and `y +=`.
    #[test]
    fn gemv_matches_the_column_sum_bit_for_bit() {
        for n in [1usize, 2, 7, 56] {
            let m: Vec<f64> = (0..n * n)
                .map(|k| ((k * 7919 % 1009) as f64 - 504.0) * 1.37e-3 + 1.0 / (k + 1) as f64)
                .collect();
            let v: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 0.77).sin() * 3.0 + 1e-9)
                .collect();
            for accumulate in [false, true] {
                let start: Vec<f64> = (0..n).map(|i| i as f64 / 3.0).collect();
                let mut want = if accumulate {
                    start.clone()
                } else {
                    vec![0.0; n]
                };
                for (j, &vj) in v.iter().enumerate() {
                    for (i, w) in want.iter_mut().enumerate() {
                        *w += m[j * n + i] * vj;
                    }
                }
                let mut got = start.clone();
                gemv(&m, &v, &mut got, accumulate);
                let mut lanes = if accumulate {
                    start.clone()
                } else {
                    vec![0.0; n]
                };
                gemv_lanes(&m, &v, &mut lanes);
                for i in 0..n {
                    assert_eq!(got[i].to_bits(), want[i].to_bits(), "n {n} row {i}");
                    assert_eq!(lanes[i].to_bits(), want[i].to_bits(), "n {n} row {i}");
                }
            }
        }
    }

    /// The scalar `phi_0 .. phi_3` at `z`, by the series where the closed forms cancel.
    fn scalar(z: f64) -> [f64; 4] {
        if z.abs() < 1e-2 {
            let s = |k: usize| {
                (0..20)
                    .map(|j| z.powi(j as i32) / (1..=j + k).map(|v| v as f64).product::<f64>())
                    .sum::<f64>()
            };
            [s(0), s(1), s(2), s(3)]
        } else {
            let e = z.exp();
            [
                e,
                (e - 1.0) / z,
                (e - 1.0 - z) / (z * z),
                (e - 1.0 - z - z * z / 2.0) / (z * z * z),
            ]
        }
    }

    fn phi(a: &DMatrix<f64>) -> [DMatrix<f64>; 4] {
        phi_functions(a).expect("a finite argument")
    }

    /// The modified squaring's `phi_k` against their scalar closed forms on diagonal arguments
    /// (entries from -300 to 25: ten squarings; entries below 1/2: none), on a far from normal
    /// triangle against divided differences, and `phi_0` against nalgebra's `exp` on a full
    /// matrix; a non-finite or overflowing argument gives `None`.
    #[test]
    fn phi_functions_match_closed_forms_and_nalgebra_exp() {
        for z in [
            vec![-300.0, -7.5, -0.3, 1e-3, 0.0, 2.0, 25.0],
            vec![-0.4, -0.1, 1e-3, 0.0, 0.3],
        ] {
            let a = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&z));
            let p = phi(&a);
            for (i, &z) in z.iter().enumerate() {
                let exact = scalar(z);
                for k in 0..4 {
                    let got = p[k][(i, i)];
                    assert!(
                        (got - exact[k]).abs() <= 1e-12 * exact[k].abs().max(1e-300),
                        "phi_{k}({z}) = {got}, closed form {}",
                        exact[k]
                    );
                }
            }
        }
        // An elastic mode's block `tau [[0, 1], [-w^2, 0]]` (`||A||_1` = `tau w^2`, 2.5e3 at
        // `w tau` = 2.5, its rows of sizes 1 and `w^2`, as a flexible scene's `hL`): `phi_0` and
        // `phi_1 = A^-1 (e^A - I)` against the rotation's closed form.
        let (w, tau) = (1e3f64, 2.5e-3f64);
        let p = phi(&DMatrix::from_row_slice(
            2,
            2,
            &[0.0, tau, -w * w * tau, 0.0],
        ));
        let (c, sn) = ((w * tau).cos(), (w * tau).sin());
        let e = [c, sn / w, -w * sn, c];
        // A^-1 = [[0, -1 / w^2], [1, 0]] / tau.
        let p1 = [
            sn / (w * tau),
            (1.0 - c) / (w * w * tau),
            (c - 1.0) / tau,
            sn / (w * tau),
        ];
        for (k, want) in [(0, e), (1, p1)] {
            for (i, want) in want.iter().enumerate() {
                let got = p[k][(i / 2, i % 2)];
                assert!(
                    (got - want).abs() <= 1e-13 * want.abs().max(1.0),
                    "phi_{k} of the mode, entry {i}: {got} vs {want}"
                );
            }
        }
        // Far from normal (`||A||_1` 1e6, spectral radius 3): the off-diagonal entry of `phi_k`
        // of an upper triangle is `c` times the divided difference of the scalar `phi_k`.
        let (za, zb, c) = (-3.0f64, -0.5f64, 1e6);
        let p = phi(&DMatrix::from_row_slice(2, 2, &[za, c, 0.0, zb]));
        let (fa, fb) = (scalar(za), scalar(zb));
        for k in 0..4 {
            let off = c * (fa[k] - fb[k]) / (za - zb);
            for (got, want) in [
                (p[k][(0, 0)], fa[k]),
                (p[k][(1, 1)], fb[k]),
                (p[k][(0, 1)], off),
            ] {
                assert!(
                    (got - want).abs() <= 1e-13 * want.abs(),
                    "phi_{k} of the triangle: {got} vs {want}"
                );
            }
            assert_eq!(p[k][(1, 0)], 0.0);
        }
        let full = DMatrix::from_fn(6, 6, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + (i == j) as i32 as f64 * -4.0
        });
        let mine = &phi(&full)[0];
        let theirs = full.clone().exp();
        let err = (mine - &theirs).abs().max() / theirs.abs().max();
        assert!(err < 1e-13, "phi_0 vs exp: {err:e}");
        assert!(phi_functions(&DMatrix::from_element(2, 2, f64::NAN)).is_none());
        assert!(phi_functions(&DMatrix::from_element(2, 2, f64::MAX)).is_none());
        // Finite, with squares beyond f64::MAX: balancing would loop forever on its sums of
        // squares; the function returns (what it returns is the unbalanced path's, as before).
        let _ = phi_functions(&DMatrix::from_element(2, 2, 1e160));
    }
}
