//! The elementary functions the generated code calls, one shim for `std` and `no_std` builds.
//!
//! `sin` and `cos` are this module's own ([`sin`]: a table of `sin(j pi/64)` and a short
//! polynomial, inlined into the generated code: no call, and sin and cos of one angle share
//! their reduction), within 2 ulp of the platform's for `|x| < 1e5` and the platform's beyond.
//! The others, with the feature `std`, are the `f64` methods (the platform's libm); without it,
//! the `libm` crate (a port of musl's libm, correctly rounded to within an ulp). All agree with
//! the platform's to a few ulp, far below the generated path's agreement tests (1e-12 relative).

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

/// `|x|` below which [`sin`] and [`cos`] use the table (a reduction exact enough for
/// `|k| < 2^21` multiples of `pi/64`); beyond, the platform's or `libm`'s.
const TABLE_RANGE: f64 = 1.0e5;

/// `sin(j pi / 64)`, `j = 0..=32`, correctly rounded (mpmath at 200 bits); `cos(j pi/64)` is
/// entry `32 - j`.
static SIN_PI_64: [f64; 33] = [
    0.0,
    0.049067674327418015,
    0.0980171403295606,
    0.14673047445536175,
    0.19509032201612828,
    0.2429801799032639,
    0.2902846772544624,
    0.33688985339222005,
    0.3826834323650898,
    0.4275550934302821,
    0.47139673682599764,
    0.5141027441932218,
    0.5555702330196022,
    0.5956993044924334,
    0.6343932841636455,
    0.6715589548470184,
    0.7071067811865476,
    0.7409511253549591,
    0.773010453362737,
    0.8032075314806449,
    0.8314696123025452,
    0.8577286100002721,
    0.881921264348355,
    0.9039892931234433,
    0.9238795325112867,
    0.9415440651830208,
    0.9569403357322088,
    0.970031253194544,
    0.9807852804032304,
    0.989176509964781,
    0.9951847266721969,
    0.9987954562051724,
    1.0,
];

/// `sin(k pi/64)` and `cos(k pi/64)` for `k` modulo 128 (quadrant `k / 32`, then the table).
#[inline(always)]
fn node(k: u64) -> (f64, f64) {
    let j = (k & 31) as usize;
    let (s, c) = (SIN_PI_64[j], SIN_PI_64[32 - j]);
    match (k >> 5) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `x = k h + r`, `h = pi/64`, `|r| <= h/2`: `(sin kh, cos kh, sin r, cos r - 1)`. The
/// reduction (Cody-Waite, `h` in three parts, the first two of 33 bits so that `k h_1`,
/// `k h_2` are exact) keeps `r` to about an ulp even next to a multiple of `pi`; the Taylor
/// polynomials are exact to 4e-19 relative on `|r| <= pi/128`.
#[inline(always)]
fn table_parts(x: f64) -> (f64, f64, f64, f64) {
    const TOINT: f64 = 1.5 / f64::EPSILON;
    const INV_H: f64 = 20.371832715762604; // 64 / pi
    const H1: f64 = 0.049087385210441425; // pi/64, first 33 bits
    const H2: f64 = 1.8990939082199894e-12; // next 33 bits
    const H3: f64 = 6.319582027487346e-23; // the rest
                                           // k = round(x / h) in the low bits of t (two's complement modulo 2^51).
    let t = x * INV_H + TOINT;
    let k = t.to_bits();
    let f = t - TOINT;
    let r = ((x - f * H1) - f * H2) - f * H3;
    let z = r * r;
    let sin_r = r + r * z * (-1.0 / 6.0 + z * (1.0 / 120.0 - z * (1.0 / 5040.0)));
    let cos_r_1 = z * (-0.5 + z * (1.0 / 24.0 - z * (1.0 / 720.0)));
    let (s, c) = node(k);
    (s, c, sin_r, cos_r_1)
}

/// Sine: `sin(kh + r) = sin kh + (cos kh sin r + sin kh (cos r - 1))` ([`table_parts`]) for
/// `|x| < 1e5`, within 2 ulp of the platform's; the platform's (or `libm`'s) beyond and for
/// NaN and infinities.
#[inline(always)]
pub fn sin(x: f64) -> f64 {
    if !(abs(x) < TABLE_RANGE) {
        return sin_far(x);
    }
    let (s, c, sin_r, cos_r_1) = table_parts(x);
    s + (c * sin_r + s * cos_r_1)
}

/// Cosine: `cos(kh + r) = cos kh + (cos kh (cos r - 1) - sin kh sin r)`, as [`sin`].
#[inline(always)]
pub fn cos(x: f64) -> f64 {
    if !(abs(x) < TABLE_RANGE) {
        return cos_far(x);
    }
    let (s, c, sin_r, cos_r_1) = table_parts(x);
    c + (c * cos_r_1 - s * sin_r)
}

#[cold]
fn sin_far(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sin()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sin(x)
    }
}

#[cold]
fn cos_far(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.cos()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::cos(x)
    }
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
    extern crate std;

    /// `|a - b|` in units of the last place of `b` (`b`'s ulp: `2^-52 |b|`, at least the
    /// smallest normal number's).
    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (f64::EPSILON * b.abs().max(f64::MIN_POSITIVE))
    }

    /// The table sine and cosine against `libm` (musl's, another method: a polynomial on the
    /// whole of `[-pi/4, pi/4]` after its own reduction; within an ulp), at random angles up to
    /// the table's range and next to every multiple of `pi/2` and of the table step `pi/64`
    /// (where the reduction cancels most), and `sin^2 + cos^2 = 1`.
    #[test]
    fn table_sine_and_cosine_agree_with_libm_to_3_ulp() {
        let mut worst = (0.0f64, 0.0f64);
        let mut check = |x: f64| {
            let (s, c) = (super::sin(x), super::cos(x));
            let e = ulps(s, libm::sin(x)).max(ulps(c, libm::cos(x)));
            if e > worst.0 {
                worst = (e, x);
            }
            assert!((s * s + c * c - 1.0).abs() < 4.0 * f64::EPSILON, "{x}");
        };
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for k in 0..400_000u64 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            let scale = [1.0, 4.0, 10.0, 1e3, 0.99e5][(k % 5) as usize];
            check((2.0 * u - 1.0) * scale);
        }
        for k in -3000i64..3000 {
            for step in [core::f64::consts::FRAC_PI_2, core::f64::consts::PI / 64.0] {
                let x = k as f64 * step;
                for y in [x.next_down().next_down(), x.next_down(), x, x.next_up()] {
                    check(y);
                    check(y.next_up().next_up());
                }
            }
        }
        for x in [0.0, -0.0, 1e-300, 5e-324, 1e-8, -1e-8, 99_999.9] {
            check(x);
        }
        std::println!(
            "table sin/cos vs libm: worst {:.2} ulp at {:e}",
            worst.0,
            worst.1
        );
        assert!(worst.0 <= 3.0, "{} ulp at {:e}", worst.0, worst.1);
        assert_eq!((super::sin(0.0), super::cos(0.0)), (0.0, 1.0));
        // Beyond the table, and NaN and infinities: the fallback (the platform's with `std`).
        for x in [1e5, -3e7, 1e300] {
            assert!(ulps(super::sin(x), libm::sin(x)) <= 1.0, "{x}");
            assert!(ulps(super::cos(x), libm::cos(x)) <= 1.0, "{x}");
        }
        assert!(super::sin(f64::NAN).is_nan() && super::cos(f64::INFINITY).is_nan());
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
