//! The elementary functions the generated code calls, one shim for `std` and `no_std` builds.
//!
//! With the feature `std` these are the `f64` methods (the platform's libm, which LLVM may fuse,
//! e.g. `sin` and `cos` of one angle into one `sincos` call); without it, the `libm` crate (a
//! port of musl's libm, correctly rounded to within an ulp). Both agree to rounding, far below
//! the generated path's agreement tests (1e-12 relative).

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

unary!(sin, cos, tan, exp, sqrt);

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
