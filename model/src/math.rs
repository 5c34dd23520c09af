//! Scalar math that works the same with and without `std`.
//!
//! `core` has no transcendental functions, so every crate of the workspace that must build
//! without `std` calls these thin wrappers over [`libm`] instead of the inherent `f64` methods.
//! They are `#[inline]` and cost the same as the `std` versions on x86_64, with one exception
//! that [`sqrt`] works around: see there.

/// Square root (correctly rounded, so the same bits with and without `std`).
///
/// With `std`, the inherent `f64::sqrt`, which the compiler knows: it emits the instruction in
/// the encoding of the enabled target features. Without `std`, [`libm::sqrt`], which on x86_64
/// is an inline-assembly `sqrtsd` in the legacy SSE encoding: in a build with AVX enabled
/// (`-C target-cpu=native` on most machines) every such instruction mixes with the
/// compiler's VEX-encoded code, and on the AMD EPYC VM of session 8 that made `realtime`'s
/// saturated calls 2.6x slower (p50 3.2 -> 8.4-9.0 us, `saturated_calls 40000`, pinned to one
/// core) where `f64::sqrt` makes them about 6% faster than the baseline build.
#[inline]
#[must_use]
pub fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(not(feature = "std"))]
    {
        libm::sqrt(x)
    }
}

/// Sine of an angle in rad.
#[inline]
#[must_use]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// Cosine of an angle in rad.
#[inline]
#[must_use]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// Sine and cosine of an angle in rad, computed together.
#[inline]
#[must_use]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// Four-quadrant arc tangent of `y / x`, in rad, in `[-pi, pi]`.
#[inline]
#[must_use]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// Arc cosine in rad; the argument is clamped to `[-1, 1]` so rounding never yields NaN.
#[inline]
#[must_use]
pub fn acos(x: f64) -> f64 {
    libm::acos(x.clamp(-1.0, 1.0))
}

/// Natural exponential.
#[inline]
#[must_use]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// `exp(x) - 1`, accurate for small `x`.
#[inline]
#[must_use]
pub fn exp_m1(x: f64) -> f64 {
    libm::expm1(x)
}

/// Hyperbolic tangent.
#[inline]
#[must_use]
pub fn tanh(x: f64) -> f64 {
    libm::tanh(x)
}

/// Euclidean norm of `(x, y)` without undue overflow.
#[inline]
#[must_use]
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}

/// Wraps an angle in rad to `(-pi, pi]`.
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let mut r = libm::fmod(a, TAU);
    if r <= -PI {
        r += TAU;
    } else if r > PI {
        r -= TAU;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn wrap_angle_lands_in_half_open_interval() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5 + 4.0 * PI) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-12);
    }

    /// `f64::sqrt` (with `std`) and `libm::sqrt` (without) are both correctly rounded: the same
    /// bits on normal, subnormal, huge, zero and non-finite arguments.
    #[test]
    fn sqrt_is_libm_bit_for_bit() {
        let mut x = f64::MIN_POSITIVE / 1024.0;
        let mut seed = 7u64;
        while x < 1e300 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let v = x * (1.0 + (seed >> 11) as f64 / (1u64 << 53) as f64);
            assert_eq!(sqrt(v).to_bits(), libm::sqrt(v).to_bits(), "{v:e}");
            x *= 1.37;
        }
        for v in [0.0, -0.0, 1.0, 4.0, f64::MAX, f64::INFINITY] {
            assert_eq!(sqrt(v).to_bits(), libm::sqrt(v).to_bits(), "{v:e}");
        }
        assert!(sqrt(-1.0).is_nan() && sqrt(f64::NAN).is_nan());
    }

    #[test]
    fn acos_clamps_rounding() {
        assert_eq!(acos(1.0 + 1e-15), 0.0);
        assert!((acos(-1.0 - 1e-15) - PI).abs() < 1e-15);
    }
}
