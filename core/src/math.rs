//! The elementary functions the generated code calls, one shim for `std` and `no_std` builds.
//!
//! `sin` and `cos` are written here (see [`sin`]): inlined, so that the sine and cosine of one
//! angle share one argument reduction and the angles of a scene are evaluated side by side. The
//! others are, with the feature `std`, the `f64` methods (the platform's libm); without it, the
//! `libm` crate (a port of musl's libm, correctly rounded to within an ulp). All agree with libm
//! to an ulp or two, far below the generated path's agreement tests (1e-12 relative).

// The constants below are fdlibm's, digit for digit as its sources print them (more digits than
// an f64 holds, and `INV_PIO2` is `FRAC_2_PI` written out): kept so, so that they can be checked
// against fdlibm by eye, which is what clippy's two lints would take away.
#![allow(clippy::excessive_precision, clippy::approx_constant)]

macro_rules! unary {
    ($($(#[$doc:meta])* $name:ident),* $(,)?) => {$(
        $(#[$doc])*
        #[inline(always)]
        pub fn $name(x: f64) -> f64 {
            #[cfg(feature = "std")]
            {
                x.$name()
            }
            #[cfg(not(feature = "std"))]
            {
                libm::$name(x)
            }
        }
    )*};
}

unary!(tan, exp, sqrt);

/// Where the inlined reduction below stops being exact enough: beyond it (and for NaN and the
/// infinities) `sin` and `cos` call the library.
const REDUCED_MAX: f64 = 1.0e5;

/// `x = n pi/2 + r`, `|r| <= pi/4` (about), for `|x| <= REDUCED_MAX`: fdlibm's (`__rem_pio2`)
/// Cody-Waite reduction with `pi/2` in a 33-bit head (so `n * PIO2_1` is exact for `n < 2^20`)
/// and a tail; the error of `r` is below `1e-21` absolute. `n` is rounded to nearest by the
/// `1.5 * 2^52` shift (no `round` in `core`).
#[inline(always)]
fn reduce(x: f64) -> (f64, u64) {
    const INV_PIO2: f64 = 6.36619772367581382433e-01;
    const PIO2_1: f64 = 1.57079632673412561417e+00;
    const PIO2_1T: f64 = 6.07710050650619224932e-11;
    const SHIFT: f64 = 6755399441055744.0; // 1.5 * 2^52
    let k = x * INV_PIO2 + SHIFT;
    let n = k.to_bits(); // the low bits hold n mod 2^51 (two's complement for n < 0)
    let f = k - SHIFT;
    ((x - f * PIO2_1) - f * PIO2_1T, n)
}

/// musl's `__sin(r, 0, 0)` on `|r| <= pi/4` (fdlibm k_sin.c), < 1 ulp.
#[inline(always)]
fn kernel_sin(r: f64) -> f64 {
    const S1: f64 = -1.66666666666666324348e-01;
    const S2: f64 = 8.33333333332248946124e-03;
    const S3: f64 = -1.98412698298579493134e-04;
    const S4: f64 = 2.75573137070700676789e-06;
    const S5: f64 = -2.50507602534068634195e-08;
    const S6: f64 = 1.58969099521155010221e-10;
    let z = r * r;
    let w = z * z;
    let p = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    r + z * r * (S1 + z * p)
}

/// musl's `__cos(r, 0)` on `|r| <= pi/4` (fdlibm k_cos.c), < 1 ulp.
#[inline(always)]
fn kernel_cos(r: f64) -> f64 {
    const C1: f64 = 4.16666666666666019037e-02;
    const C2: f64 = -1.38888888888741095749e-03;
    const C3: f64 = 2.48015872894767294178e-05;
    const C4: f64 = -2.75573143513906633035e-07;
    const C5: f64 = 2.08757232129817482790e-09;
    const C6: f64 = -1.13596475577881948265e-11;
    let z = r * r;
    let w = z * z;
    let p = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let v = 1.0 - hz;
    v + (((1.0 - v) - hz) + z * p)
}

/// `(sin x, cos x)` from one reduction: quadrant `n mod 4` picks and signs the kernels.
#[inline(always)]
fn sin_cos_reduced(x: f64) -> (f64, f64) {
    let (r, n) = reduce(x);
    let (s, c) = (kernel_sin(r), kernel_cos(r));
    let (s, c) = if n & 1 == 0 { (s, c) } else { (c, -s) };
    let sign = |v: f64, neg: bool| f64::from_bits(v.to_bits() ^ ((neg as u64) << 63));
    (sign(s, n & 2 != 0), sign(c, n & 2 != 0))
}

/// The library's `sin` / `cos` (beyond the inlined reduction's range).
#[cold]
#[inline(never)]
fn sin_cos_library(x: f64) -> (f64, f64) {
    #[cfg(feature = "std")]
    {
        (x.sin(), x.cos())
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sincos(x)
    }
}

/// `(sin x, cos x)`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if abs(x) <= REDUCED_MAX {
        sin_cos_reduced(x)
    } else {
        sin_cos_library(x)
    }
}

/// `(sin x_i, cos x_i)` of `N` angles side by side: lane for lane the operations of [`sin_cos`],
/// so every lane gives the same bits as `sin_cos(x_i)`
/// (`tests::the_lanes_give_sin_cos_bit_for_bit`), but written as loops over the lanes with the
/// quadrant picked by bit masks instead of a branch, which LLVM turns into SIMD (two lanes with
/// SSE2, four in an AVX2 function such as a generated `<function>_rate_avx2`). The generated code
/// calls it once at the top of a function for all the angles that are entries of its inputs,
/// with `N` 2 or a multiple of 4 (padded with zeros). No portable-SIMD crate does this on stable Rust
/// with the reduction and kernels of [`sin_cos`]; `wide`'s `sin_cos` has its own polynomials, so
/// its results would differ from the scalar path's. If any lane is outside the inlined
/// reduction's range (or not finite), every lane goes through [`sin_cos`].
#[inline(always)]
pub fn sin_cos_n<const N: usize>(x: [f64; N]) -> ([f64; N], [f64; N]) {
    let mut inside = true;
    for v in x {
        inside &= abs(v) <= REDUCED_MAX;
    }
    if !inside {
        return sin_cos_each(x);
    }
    let (mut r, mut n) = ([0.0; N], [0u64; N]);
    for i in 0..N {
        (r[i], n[i]) = reduce(x[i]);
    }
    let (mut s, mut c) = ([0.0; N], [0.0; N]);
    for i in 0..N {
        let (sb, cb) = (kernel_sin(r[i]).to_bits(), kernel_cos(r[i]).to_bits());
        // As `sin_cos_reduced`: an odd quadrant swaps to `(c, -s)`, bit 1 negates both.
        let odd = (n[i] & 1).wrapping_neg();
        let neg = (n[i] & 2) << 62;
        s[i] = f64::from_bits(((sb & !odd) | (cb & odd)) ^ neg);
        c[i] = f64::from_bits(((cb & !odd) | ((sb ^ (1u64 << 63)) & odd)) ^ neg);
    }
    (s, c)
}

/// [`sin_cos`] lane by lane (the path of [`sin_cos_n`] for an angle beyond the inlined range).
#[cold]
#[inline(never)]
fn sin_cos_each<const N: usize>(x: [f64; N]) -> ([f64; N], [f64; N]) {
    let (mut s, mut c) = ([0.0; N], [0.0; N]);
    for i in 0..N {
        (s[i], c[i]) = sin_cos(x[i]);
    }
    (s, c)
}

/// Sine. Hand-written, not the library's: glibc's and the `libm` crate's are calls that cannot be
/// inlined, so a generated function paid one call (with its own reduction) per `sin` and per
/// `cos` of each angle, in sequence (38 % of three_beam's zero-order rhs in a `perf` profile).
/// Inlined, the sine and cosine of one angle share the reduction (LLVM merges the common part of
/// [`sin`] and [`cos`] of one argument) and the angles overlap. The kernels are fdlibm's (via
/// musl), so the result is within an ulp or two of libm's (`tests::sin_cos_agree_with_libm`).
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    sin_cos(x).0
}

/// Cosine; see [`sin`].
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    sin_cos(x).1
}

/// Natural logarithm.
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.ln()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::log(x)
    }
}

/// `x^y`.
#[inline(always)]
pub fn powf(x: f64, y: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.powf(y)
    }
    #[cfg(not(feature = "std"))]
    {
        libm::pow(x, y)
    }
}

/// `|x|` (in `core`: no library call).
#[inline(always)]
pub fn abs(x: f64) -> f64 {
    f64::from_bits(x.to_bits() & !(1u64 << 63))
}

/// The smaller of two numbers (NaN-ignoring, as `f64::min`).
#[inline(always)]
pub fn min(x: f64, y: f64) -> f64 {
    x.min(y)
}

/// The larger of two numbers (NaN-ignoring, as `f64::max`).
#[inline(always)]
pub fn max(x: f64, y: f64) -> f64 {
    x.max(y)
}

#[cfg(test)]
mod tests {
    use std::{println, vec::Vec};

    /// Against libm (musl's, within an ulp of the true values) on a sweep over the inlined
    /// range, points next to multiples of pi/2 and pi/4 (the quadrant and kernel seams), tiny
    /// arguments and the library fallback: the error is at most 2 ulp of `max(|value|, 2^-10)`
    /// (near a zero of sin or cos the absolute error, ~1e-21 from the reduction, is what counts).
    #[test]
    fn sin_cos_agree_with_libm() {
        let mut xs: Vec<f64> = (0..200_001).map(|i| -1.0e5 + i as f64).collect();
        xs.extend((0..100_000).map(|i| -7.0 + 1.4e-4 * i as f64));
        for k in -4000i32..4000 {
            let q = k as f64 * core::f64::consts::FRAC_PI_4;
            for d in [-1e-9, -1e-15, 0.0, 1e-15, 1e-9] {
                xs.push(q + d);
            }
        }
        xs.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            1e-8,
            3e5,
            -7e8,
            1e300,
            f64::MIN_POSITIVE,
        ]);
        let mut worst: f64 = 0.0;
        for &x in &xs {
            let (s, c) = super::sin_cos(x);
            for (got, want) in [(s, libm::sin(x)), (c, libm::cos(x))] {
                let ulps = (got - want).abs() / (f64::EPSILON * want.abs().max(1.0 / 1024.0));
                worst = worst.max(ulps);
                assert!(ulps <= 2.0, "x = {x:e}: {got:e} vs libm {want:e}");
            }
            assert_eq!((super::sin(x), super::cos(x)), (s, c));
        }
        println!("{} points, worst {worst:.2} ulp", xs.len());
        assert!(super::sin(f64::NAN).is_nan() && super::cos(f64::INFINITY).is_nan());
    }

    /// Lanes of `sin_cos_n::<N>` against `sin_cos`, bit for bit, over `xs` (a multiple of `N`
    /// long); the number of lanes checked.
    fn lanes_agree<const N: usize>(xs: &[f64]) -> usize {
        assert_eq!(xs.len() % N, 0);
        for w in xs.chunks_exact(N) {
            let x: [f64; N] = core::array::from_fn(|i| w[i]);
            let (s, c) = super::sin_cos_n(x);
            for i in 0..N {
                let (ws, wc) = super::sin_cos(x[i]);
                assert_eq!(
                    (s[i].to_bits(), c[i].to_bits()),
                    (ws.to_bits(), wc.to_bits()),
                    "N = {N}, lane {i} of {x:?}"
                );
            }
        }
        xs.len()
    }

    /// Every lane of `sin_cos_n` is `sin_cos` of its angle, bit for bit, for the lane counts the
    /// generator uses (2, 4, 8): over the inlined range, at the quadrant seams, signed zeros, the
    /// range's ends, and with one lane beyond the range or not finite (which sends all lanes
    /// through the scalar path).
    #[test]
    fn the_lanes_give_sin_cos_bit_for_bit() {
        let mut xs: Vec<f64> = (0..400_000)
            .map(|i| -1.0e5 + 0.5 * i as f64 + 0.123)
            .collect();
        for k in -400i32..400 {
            let q = k as f64 * core::f64::consts::FRAC_PI_4;
            xs.extend([q - 1e-12, q, q + 1e-12]);
        }
        xs.extend([0.0, -0.0, 1e-300, -1e-300, 1.0e5, -1.0e5]);
        while !xs.len().is_multiple_of(8) {
            xs.push(0.7);
        }
        let checked = lanes_agree::<2>(&xs) + lanes_agree::<4>(&xs) + lanes_agree::<8>(&xs);
        let mut odd_lanes = Vec::new();
        for odd in [3e5, -7e8, 1e300, f64::INFINITY, f64::NAN] {
            odd_lanes.extend([0.3, odd, -2.0, 1.0e4, -1.0e5, 1.0e5, odd, 5.5]);
        }
        lanes_agree::<2>(&odd_lanes);
        lanes_agree::<4>(&odd_lanes);
        lanes_agree::<8>(&odd_lanes);
        println!("{checked} lanes");
    }

    #[test]
    fn the_shim_agrees_with_libm() {
        for k in 0..50 {
            let x = -3.0 + 0.13 * k as f64;
            for (a, b) in [
                (super::sin(x), libm::sin(x)),
                (super::cos(x), libm::cos(x)),
                (super::exp(x), libm::exp(x)),
                (super::abs(x), libm::fabs(x)),
            ] {
                assert!(
                    (a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(1.0),
                    "{x}: {a} {b}"
                );
            }
        }
    }
}
