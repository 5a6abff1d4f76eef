//! The committed fixture `codegen/fixtures/ldlt_patterns.rs` (the reordered straight-line LDL^T
//! solves `emit::ldlt_solve` writes for the patterns of `emit::fixture_patterns`; the unit test
//! `emit::tests::ldlt_fixture_matches_the_emitter` keeps it current) compiled and checked against
//! a dense nalgebra Cholesky solve, and its `Err(i)` against the coordinate made indefinite.

#[allow(clippy::all, clippy::pedantic, unused_variables)]
mod fixture {
    include!("../fixtures/ldlt_patterns.rs");
}

use flexmb_codegen::emit::fixture_patterns;
use nalgebra::{DMatrix, DVector};

type Solve<const N: usize, const T: usize> = fn(&mut [f64; T], &mut [f64; N]) -> Result<(), usize>;

/// A small pseudo-random number in [-1, 1) (xorshift; deterministic).
fn next(s: &mut u64) -> f64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    (*s >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A random symmetric positive definite matrix with the packed pattern `nonzeros` (diagonally
/// dominant), packed and dense.
fn random_spd(n: usize, nonzeros: &[usize], s: &mut u64) -> (Vec<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        for j in 0..i {
            if nonzeros.contains(&(i * (i + 1) / 2 + j)) {
                let v = next(s);
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
        }
    }
    for i in 0..n {
        a[(i, i)] = 0.5 + next(s).abs() + a.row(i).iter().map(|v| v.abs()).sum::<f64>();
    }
    let packed = (0..n).flat_map(|i| (0..=i).map(move |j| (i, j)));
    (packed.map(|(i, j)| a[(i, j)]).collect(), a)
}

fn check<const N: usize, const T: usize>(name: &str, solve: Solve<N, T>) {
    let (_, n, nonzeros) = fixture_patterns()
        .into_iter()
        .find(|p| p.0 == name)
        .unwrap();
    assert_eq!((n, n * (n + 1) / 2), (N, T), "{name}");
    let mut s = 0x2545_f491_4f6c_dd1d_u64;
    for _ in 0..50 {
        let (packed, a) = random_spd(N, &nonzeros, &mut s);
        let b: [f64; N] = std::array::from_fn(|_| next(&mut s));
        let expected = a
            .clone()
            .cholesky()
            .unwrap()
            .solve(&DVector::from_row_slice(&b));
        let mut mass: [f64; T] = packed.clone().try_into().unwrap();
        let mut x = b;
        solve(&mut mass, &mut x).unwrap();
        assert_eq!(
            mass.as_slice(),
            packed.as_slice(),
            "{name}: mass left unchanged"
        );
        let scale = expected.amax();
        for k in 0..N {
            assert!(
                (x[k] - expected[k]).abs() <= 1e-13 * scale,
                "{name}: x[{k}] = {} vs nalgebra {}",
                x[k],
                expected[k]
            );
        }
        // The coordinate k made indefinite: its pivot fails first whatever the order (the
        // pivots eliminated before it do not read a_kk), and Err names k itself.
        for k in 0..N {
            let mut bad: [f64; T] = packed.clone().try_into().unwrap();
            bad[k * (k + 1) / 2 + k] = -1.0;
            assert_eq!(solve(&mut bad, &mut b.clone()), Err(k), "{name}");
        }
    }
}

#[test]
fn the_reordered_solves_agree_with_nalgebra() {
    check("ldlt_solve_tree", fixture::ldlt_solve_tree);
    check("ldlt_solve_arrow", fixture::ldlt_solve_arrow);
    check("ldlt_solve_dense", fixture::ldlt_solve_dense);
    check("ldlt_solve_three_beam", fixture::ldlt_solve_three_beam);
}
