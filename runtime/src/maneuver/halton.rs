//! Quasi-random starts for the shooting: points of the Halton sequence mapped to parameters,
//! the best few by miss kept for Levenberg-Marquardt.

use super::levenberg_marquardt::Residual;

/// Point `i` of the Halton sequence in `dim` dimensions (bases 2, 3, 5, ..), in `[0, 1)^dim`:
/// well-spread deterministic starts for the shooting.
fn halton(i: usize, dim: usize) -> Vec<f64> {
    const PRIMES: [usize; 9] = [2, 3, 5, 7, 11, 13, 17, 19, 23];
    PRIMES[..dim]
        .iter()
        .map(|&b| {
            let (mut f, mut r, mut n) = (1.0, 0.0, i);
            while n > 0 {
                f /= b as f64;
                r += f * (n % b) as f64;
                n /= b;
            }
            r
        })
        .collect()
}

/// Number of samples of the start search.
const SAMPLES: usize = 1500;
/// Starts refined by Levenberg-Marquardt.
const REFINED: usize = 6;

/// The `REFINED` best of `SAMPLES` quasi-random parameter vectors by `|miss|`.
pub(super) fn best_starts(
    f: &mut Residual<'_>,
    dim: usize,
    map: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Vec<Vec<f64>> {
    let mut scored: Vec<(f64, Vec<f64>)> = (1..=SAMPLES)
        .filter_map(|i| {
            let p = map(&halton(i, dim));
            f(&p).ok().map(|r| (r.norm(), p))
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    scored.into_iter().take(REFINED).map(|s| s.1).collect()
}
