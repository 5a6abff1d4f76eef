//! Fixed-size linear algebra without allocation.
//!
//! NOTE: hand-written rather than nalgebra's because it must be allocation-free and `no_std` on
//! fixed arrays whose sizes are a generated scene's constants, and work on the packed triangle
//! the generated code writes (half the stores of a dense matrix). The sizes are small (tens).
//! The LU ([`lu_factor`], [`lu_solve`]) is written once over slices with a run-time `n`, so that
//! the fixed-size solve ([`lu_solve_inplace`]) and the runtime's implicit integrators (whose
//! size is the model's, known at run time) share it; both keep their buffers, nothing allocates.

/// Solves `A x = b` in place for a symmetric positive definite `A` of dim `N`, given as its lower
/// triangle packed by rows (`a[i (i + 1) / 2 + j]`, `j <= i`, `T = N (N + 1) / 2`). `a` is
/// overwritten by the Cholesky factor `L`, `b` by `x`. `Err(i)`: the leading minor of order
/// `i + 1` is not positive.
///
/// The loop form, for any size; the generator emits a straight-line LDL^T for the scene's own
/// pattern instead when the system is small enough (`flexmb-codegen`, `emit::ldlt_solve`).
/// `T` cannot be computed from `N` in stable const generics, so it is checked at compile time.
pub fn cholesky_solve_packed_inplace<const N: usize, const T: usize>(
    a: &mut [f64; T],
    b: &mut [f64; N],
) -> Result<(), usize> {
    const { assert!(T == N * (N + 1) / 2) };
    let row = |i: usize| i * (i + 1) / 2;
    // The reciprocals of the diagonal of L: one division per row instead of one per entry.
    let mut inv = [0.0; N];
    for i in 0..N {
        let ri = row(i);
        for j in 0..=i {
            let rj = row(j);
            let mut s = a[ri + j];
            for (aik, ajk) in a[ri..ri + j].iter().zip(&a[rj..rj + j]) {
                s -= aik * ajk;
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return Err(i);
                }
                let d = crate::math::sqrt(s);
                a[ri + i] = d;
                inv[i] = 1.0 / d;
            } else {
                a[ri + j] = s * inv[j];
            }
        }
    }
    for i in 0..N {
        let ri = row(i);
        let mut s = b[i];
        for (lik, bk) in a[ri..ri + i].iter().zip(&b[..i]) {
            s -= lik * bk;
        }
        b[i] = s * inv[i];
    }
    // L^T x = y by rows of L (contiguous in the packed layout): once x_i is known, subtract its
    // multiple from every earlier entry.
    for i in (0..N).rev() {
        let ri = row(i);
        let xi = b[i] * inv[i];
        b[i] = xi;
        for (bk, lik) in b[..i].iter_mut().zip(&a[ri..ri + i]) {
            *bk -= lik * xi;
        }
    }
    Ok(())
}

/// In-place LU factorization with partial pivoting of the row-major `n x n` matrix `a`
/// (`a[i * n + j]`), run-time sized: `a` is overwritten by the unit lower factor `L` (below the
/// diagonal) and `U` (on and above it), `piv[k]` is the row swapped with row `k` (LAPACK's
/// `getrf` convention). `Err(k)`: no usable pivot in column `k` (the matrix is singular to
/// working precision).
///
/// The one LU of flexmb: [`lu_solve_inplace`] is this on a fixed `[[f64; N]; N]`, and the
/// runtime's implicit integrators keep these factors across their Newton iterations. Written
/// over slices the caller owns, so that neither size allocates (no `Vec`, `no_std`).
pub fn lu_factor(a: &mut [f64], piv: &mut [usize], n: usize) -> Result<(), usize> {
    assert!(
        a.len() >= n * n && piv.len() >= n,
        "LU of dim {n}: buffers too short"
    );
    for k in 0..n {
        let mut p = k;
        let mut m = crate::math::abs(a[k * n + k]);
        for i in k + 1..n {
            let v = crate::math::abs(a[i * n + k]);
            if v > m {
                m = v;
                p = i;
            }
        }
        if m == 0.0 || !m.is_finite() {
            return Err(k);
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let inv = 1.0 / a[k * n + k];
        let (top, bottom) = a.split_at_mut((k + 1) * n);
        let row_k = &top[k * n + k + 1..k * n + n];
        for row_i in bottom[..(n - k - 1) * n].chunks_exact_mut(n) {
            let l = row_i[k] * inv;
            row_i[k] = l;
            if l != 0.0 {
                for (aij, akj) in row_i[k + 1..].iter_mut().zip(row_k) {
                    *aij -= l * akj;
                }
            }
        }
    }
    Ok(())
}

/// Solves `A x = b` in place (`b` is overwritten by `x`) from the factors and pivots of
/// [`lu_factor`] of the `n x n` matrix `A`.
pub fn lu_solve(a: &[f64], piv: &[usize], n: usize, b: &mut [f64]) {
    for (k, &p) in piv[..n].iter().enumerate() {
        if p != k {
            b.swap(k, p);
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for (lij, bj) in a[i * n..i * n + i].iter().zip(&b[..i]) {
            s -= lij * bj;
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for (uij, bj) in a[i * n + i + 1..i * n + n].iter().zip(&b[i + 1..n]) {
            s -= uij * bj;
        }
        b[i] = s / a[i * n + i];
    }
}

/// Solves `A x = b` in place by LU with partial pivoting (`A` is overwritten by its factors,
/// `b` by `x`). `Err(k)`: no usable pivot in column `k` (the matrix is singular to working
/// precision).
///
/// The fixed-size form of [`lu_factor`] and [`lu_solve`] (the pivots on the stack): what the
/// Newton iterations of [`crate::fixed_step`] call, allocation-free for a generated scene's `N`.
pub fn lu_solve_inplace<const N: usize>(
    a: &mut [[f64; N]; N],
    b: &mut [f64; N],
) -> Result<(), usize> {
    let mut piv = [0usize; N];
    let a = a.as_flattened_mut();
    lu_factor(a, &mut piv, N)?;
    lu_solve(a, &piv, N, b);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed SPD matrix `G G^T + I` and a right-hand side, with `A x` to check against.
    fn spd<const N: usize>() -> ([[f64; N]; N], [f64; N]) {
        let g = |i: usize, j: usize| ((i * 7 + j * 3) % 5) as f64 - 2.0 + (i == j) as u8 as f64;
        let a = core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                (0..N).map(|k| g(i, k) * g(j, k)).sum::<f64>() + (i == j) as u8 as f64
            })
        });
        (a, core::array::from_fn(|i| libm::sin(i as f64)))
    }

    fn residual<const N: usize>(a: &[[f64; N]; N], x: &[f64; N], b: &[f64; N]) -> f64 {
        (0..N)
            .map(|i| ((0..N).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i]).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn packed_cholesky_solves_an_spd_system() {
        const N: usize = 11;
        let (a, b) = spd::<N>();
        let mut packed = [0.0; N * (N + 1) / 2];
        for i in 0..N {
            for j in 0..=i {
                packed[i * (i + 1) / 2 + j] = a[i][j];
            }
        }
        let mut x = b;
        cholesky_solve_packed_inplace(&mut packed, &mut x).unwrap();
        assert!(residual(&a, &x, &b) < 1e-11, "{}", residual(&a, &x, &b));
        let mut neg = [1.0, 2.0, 1.0];
        assert_eq!(
            cholesky_solve_packed_inplace::<2, 3>(&mut neg, &mut [1.0, 1.0]),
            Err(1)
        );
    }

    #[test]
    fn pivoted_lu_solves_a_system_that_needs_pivoting() {
        const N: usize = 6;
        let (mut a, b) = spd::<N>();
        a[0][0] = 0.0; // no longer SPD; the first pivot must come from another row
        let a0 = a;
        let mut x = b;
        lu_solve_inplace(&mut a, &mut x).unwrap();
        assert!(residual(&a0, &x, &b) < 1e-11, "{}", residual(&a0, &x, &b));
        assert_eq!(
            lu_solve_inplace(&mut [[1.0, 2.0], [2.0, 4.0]], &mut [1.0, 1.0]),
            Err(1)
        );
    }

    /// The run-time sized LU and the fixed-size solve are one implementation: the same factors
    /// and the same solution bit for bit at every size, and the closed form of Cramer's rule on
    /// a 2 x 2 whose first pivot must come from the second row.
    #[test]
    fn one_lu_serves_the_fixed_and_the_run_time_size() {
        fn both<const N: usize>() {
            let (mut a, b) = spd::<N>();
            if N > 1 {
                a[0][0] = 0.0; // a row swap at the first column
            }
            let a0 = a;
            let mut x_fixed = b;
            lu_solve_inplace(&mut a, &mut x_fixed).unwrap();
            let mut flat: std::vec::Vec<f64> = a0.iter().flatten().copied().collect();
            let mut piv = std::vec![0; N];
            lu_factor(&mut flat, &mut piv, N).unwrap();
            assert_eq!(flat.as_slice(), a.as_flattened(), "dim {N}: factors differ");
            let mut x = b.to_vec();
            lu_solve(&flat, &piv, N, &mut x);
            assert_eq!(
                x.as_slice(),
                x_fixed.as_slice(),
                "dim {N}: solutions differ"
            );
            assert!(residual(&a0, &x_fixed, &b) < 1e-11, "dim {N}");
        }
        both::<1>();
        both::<2>();
        both::<5>();
        both::<17>();

        let (p, q, r, s) = (1e-3, 2.0, 3.0, -1.5);
        let (e, f) = (0.7, -4.0);
        let mut a = [[p, q], [r, s]];
        let mut x = [e, f];
        lu_solve_inplace(&mut a, &mut x).unwrap();
        let det = p * s - q * r;
        let exact = [(e * s - q * f) / det, (p * f - e * r) / det];
        for i in 0..2 {
            assert!(
                (x[i] - exact[i]).abs() < 1e-15 * exact[i].abs().max(1.0),
                "{x:?}"
            );
        }
        // A zero column: singular at that column, in either form.
        let mut z = [0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 3.0, 1.0];
        assert_eq!(lu_factor(&mut z, &mut [0; 3], 3), Err(0));
    }
}
