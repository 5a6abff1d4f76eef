//! Fixed-size linear algebra without allocation.
//!
//! NOTE: hand-written rather than nalgebra's because it must be allocation-free and `no_std` on
//! fixed arrays whose sizes are a generated scene's constants, and work on the packed triangle
//! the generated code writes (half the stores of a dense matrix). The sizes are small (tens).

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

/// Solves `A x = b` in place by LU with partial pivoting (`A` is overwritten). `Err(k)`: no
/// usable pivot in column `k` (the matrix is singular to working precision).
pub fn lu_solve_inplace<const N: usize>(
    a: &mut [[f64; N]; N],
    b: &mut [f64; N],
) -> Result<(), usize> {
    for k in 0..N {
        let mut p = k;
        for i in k + 1..N {
            if crate::math::abs(a[i][k]) > crate::math::abs(a[p][k]) {
                p = i;
            }
        }
        let piv = a[p][k];
        if piv == 0.0 || !piv.is_finite() {
            return Err(k);
        }
        a.swap(k, p);
        b.swap(k, p);
        let inv = 1.0 / piv;
        for i in k + 1..N {
            let f = a[i][k] * inv;
            if f != 0.0 {
                let (top, bottom) = a.split_at_mut(i);
                for (aij, akj) in bottom[0][k + 1..].iter_mut().zip(&top[k][k + 1..]) {
                    *aij -= f * akj;
                }
                b[i] -= f * b[k];
            }
        }
    }
    for k in (0..N).rev() {
        let mut s = b[k];
        for j in k + 1..N {
            s -= a[k][j] * b[j];
        }
        b[k] = s / a[k][k];
    }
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
}
