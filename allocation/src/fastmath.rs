//! A fast `atan2` for the per-tick tilt read-out: libm's costs about 20 ns per call on
//! arbitrary arguments, which was half of the fast path. This is the Cephes rational
//! approximation of `atan` on `[0, 0.66]` with the `pi/4` reduction above it (relative error
//! about 1e-16), checked against libm by the tests below.

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

const P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136e2,
    -6.485_021_904_942_025e1,
];
const Q: [f64; 5] = [
    2.485_846_490_142_306e1,
    1.650_270_098_316_988e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];
/// The part of `pi/4` a double misses.
const MOREBITS: f64 = 6.123_233_995_736_766e-17;

/// `atan(z)` for `z` in `[0, 1]`. Both reductions are computed and one is selected, so the
/// compiler can emit selects instead of a branch that random directions mispredict.
#[inline]
fn atan_unit(z: f64) -> f64 {
    let big = z > 0.66;
    let reduced = (z - 1.0) / (z + 1.0);
    let t = if big { reduced } else { z };
    let base = if big { FRAC_PI_4 } else { 0.0 };
    let extra = if big { 0.5 * MOREBITS } else { 0.0 };
    let s = t * t;
    let p = (((P[0] * s + P[1]) * s + P[2]) * s + P[3]) * s + P[4];
    let q = ((((s + Q[0]) * s + Q[1]) * s + Q[2]) * s + Q[3]) * s + Q[4];
    base + (t * s * p / q + t + extra)
}

/// Four-quadrant arc tangent of `y / x`, rad, in `[-pi, pi]`, for finite arguments not both
/// zero (the caller guarantees it: a group's force above its direction threshold), with no
/// checks, written with selects (no branch on the octant).
#[inline]
#[must_use]
pub fn atan2_finite(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let z = if swap { ax } else { ay } / if swap { ay } else { ax };
    let u = atan_unit(z);
    let a = if swap { FRAC_PI_2 - u } else { u };
    let a = if x < 0.0 { PI - a } else { a };
    a.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm_everywhere() {
        let mut worst = 0.0_f64;
        let mut seed = 1u64;
        for k in 0..2_000_000u64 {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let a = ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 * PI - PI;
            let r = 10f64.powi((k % 13) as i32 - 6);
            let (y, x) = (r * a.sin(), r * a.cos());
            let e = (atan2_finite(y, x) - libm::atan2(y, x)).abs();
            worst = worst.max(e);
        }
        for &(y, x) in &[
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1e-300, -1.0),
            (-0.0, -1.0),
            (0.0, -1.0),
            (-0.0, 1.0),
        ] {
            let (a, b) = (atan2_finite(y, x), libm::atan2(y, x));
            worst = worst.max((a - b).abs());
            assert_eq!(
                a.is_sign_negative(),
                b.is_sign_negative(),
                "sign at ({y}, {x})"
            );
        }
        assert!(worst <= 1e-15, "worst error {worst}");
    }
}
