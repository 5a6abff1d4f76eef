//! Dormand-Prince 5(4) with error control and its 4th-order continuous extension for output
//! (Hairer, Norsett & Wanner, Solving ODEs I, Sec. II.4-II.6; coefficients as in DOPRI5).
//! Local extrapolation (the 5th-order solution is propagated), FSAL within a segment.

use super::adaptive::Pair;
use super::{IntegrateError, Settings};
use crate::dynamics::Dynamics;

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The stages, the new state and the dense-output coefficients of one step.
pub(super) struct Dp45 {
    k: [Vec<f64>; 7],
    y1: Vec<f64>,
    tmp: Vec<f64>,
    dense: [Vec<f64>; 5],
}

impl Pair for Dp45 {
    const ORDER: i32 = 5;
    const EXPONENT: f64 = 0.2;
    const MAX_GROWTH: f64 = 5.0;
    const MIN_SHRINK: f64 = 0.2;

    fn new(n: usize, _s: &Settings) -> Self {
        let z = || vec![0.0; n];
        Dp45 {
            k: [z(), z(), z(), z(), z(), z(), z()],
            y1: z(),
            tmp: z(),
            dense: [z(), z(), z(), z(), z()],
        }
    }

    fn k0(&mut self) -> &mut [f64] {
        &mut self.k[0]
    }

    /// One Dormand-Prince step: the 5th-order solution into `y1`, `f(t + h, y1)` into `k[6]`.
    fn step<D: Dynamics + ?Sized>(
        &mut self,
        sys: &mut D,
        t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError> {
        let n = x.len();
        let w = self;
        macro_rules! stage {
            ($dst:expr, $c:expr, $($a:expr => $ki:expr),+) => {{
                // Slices of length `n` so that the loop has no bounds checks left.
                let k: [&[f64]; 7] = std::array::from_fn(|j| &w.k[j][..n]);
                let (tmp, x) = (&mut w.tmp[..n], &x[..n]);
                for i in 0..n {
                    tmp[i] = x[i] + h * (0.0 $(+ $a * k[$ki][i])+);
                }
                let (_, rest) = w.k.split_at_mut($dst);
                sys.rhs(t + $c * h, &w.tmp, &mut rest[0])?;
            }};
        }
        stage!(1, C2, A21 => 0);
        stage!(2, C3, A31 => 0, A32 => 1);
        stage!(3, C4, A41 => 0, A42 => 1, A43 => 2);
        stage!(4, C5, A51 => 0, A52 => 1, A53 => 2, A54 => 3);
        stage!(5, 1.0, A61 => 0, A62 => 1, A63 => 2, A64 => 3, A65 => 4);
        let k: [&[f64]; 7] = std::array::from_fn(|j| &w.k[j][..n]);
        let (y1, x) = (&mut w.y1[..n], &x[..n]);
        for i in 0..n {
            y1[i] = x[i]
                + h * (A71 * k[0][i]
                    + A73 * k[2][i]
                    + A74 * k[3][i]
                    + A75 * k[4][i]
                    + A76 * k[5][i]);
        }
        sys.rhs(t + h, &w.y1, &mut w.k[6])?;
        Ok(6)
    }

    /// From `k[6] = f(t + h, y1)` and the 6th stage (`c = 1`: `k[5]` at the state `tmp` still
    /// holds).
    fn stiffness(&self, h: f64) -> Option<f64> {
        super::adaptive::h_lambda(h, &self.k[6], &self.k[5], &self.y1, &self.tmp)
    }

    const STIFF_BOUND: f64 = 3.25;

    fn y1(&self) -> &[f64] {
        &self.y1
    }

    fn error(&self, h: f64, x: &[f64], s: &Settings) -> f64 {
        let n = x.len();
        let k: [&[f64]; 7] = std::array::from_fn(|j| &self.k[j][..n]);
        let y1 = &self.y1[..n];
        let mut acc = 0.0;
        for i in 0..n {
            let e = h
                * (E1 * k[0][i]
                    + E3 * k[2][i]
                    + E4 * k[3][i]
                    + E5 * k[4][i]
                    + E6 * k[5][i]
                    + E7 * k[6][i]);
            acc += (e / s.scale(x[i], y1[i])).powi(2);
        }
        (acc / x.len().max(1) as f64).sqrt()
    }

    /// The coefficients of the continuous extension (`contd5`).
    fn prepare_dense<D: Dynamics + ?Sized>(
        &mut self,
        _sys: &mut D,
        _t: f64,
        h: f64,
        x: &[f64],
    ) -> Result<usize, IntegrateError> {
        let w = self;
        for i in 0..x.len() {
            let k = &w.k;
            let ydiff = w.y1[i] - x[i];
            let bspl = h * k[0][i] - ydiff;
            w.dense[0][i] = x[i];
            w.dense[1][i] = ydiff;
            w.dense[2][i] = bspl;
            w.dense[3][i] = ydiff - h * k[6][i] - bspl;
            w.dense[4][i] = h
                * (D1 * k[0][i]
                    + D3 * k[2][i]
                    + D4 * k[3][i]
                    + D5 * k[4][i]
                    + D6 * k[5][i]
                    + D7 * k[6][i]);
        }
        Ok(0)
    }

    fn dense(&self, th: f64, _x: &[f64], out: &mut [f64]) {
        let th1 = 1.0 - th;
        let d = &self.dense;
        for (i, o) in out.iter_mut().enumerate() {
            *o = d[0][i] + th * (d[1][i] + th1 * (d[2][i] + th * (d[3][i] + th1 * d[4][i])));
        }
    }

    fn accept(&mut self) {
        let (k0, rest) = self.k.split_at_mut(1);
        k0[0].copy_from_slice(&rest[5]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    /// DP45's stability function at `z`, from the tableau (stage values of `y' = lambda y` from
    /// `y = 1`, `h lambda = z`).
    fn stability(z: Complex<f64>) -> Complex<f64> {
        let one = Complex::new(1.0, 0.0);
        let g1 = one;
        let g2 = one + z * (g1 * A21);
        let g3 = one + z * (g1 * A31 + g2 * A32);
        let g4 = one + z * (g1 * A41 + g2 * A42 + g3 * A43);
        let g5 = one + z * (g1 * A51 + g2 * A52 + g3 * A53 + g4 * A54);
        let g6 = one + z * (g1 * A61 + g2 * A62 + g3 * A63 + g4 * A64 + g5 * A65);
        one + z * (g1 * A71 + g3 * A73 + g4 * A74 + g5 * A75 + g6 * A76)
    }

    /// Why the stiffness check keeps every DP45 mark (`STIFF_CONFIRM` 0): an undamped mode at
    /// `h |lambda|` above about 1 grows, however small `h rho` is next to the test's 3.25.
    #[test]
    fn dp45_leaves_the_imaginary_axis_near_one() {
        for y in [1.1, 1.5, 2.0, 3.0] {
            let r = stability(Complex::new(0.0, y)).norm();
            println!("|R({y} i)| = {r:.6}");
            assert!(r > 1.0, "|R({y} i)| = {r}");
        }
        assert_eq!(Dp45::STIFF_CONFIRM, 0.0);
        // The tableau is DP45's: R agrees with exp(z) to 5th order near 0.
        let z = Complex::new(-0.01, 0.02);
        assert!((stability(z) - z.exp()).norm() < 1e-13);
    }
}
