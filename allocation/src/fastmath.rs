//! Fast arc tangents for the per-tick tilt read-out: libm's `atan2` costs about 20 ns per call
//! on arbitrary arguments, which was half of the fast path. [`atan2_finite`] is the Cephes
//! rational approximation of `atan` on `[0, 0.66]` with the `pi/4` reduction above it
//! (relative error about 1e-16); [`angle_between`], what the read-out calls since session 14,
//! is the step from the previous direction without the octant reduction's branches (the
//! series for small steps, the half-angle identity up to 67 degrees, `atan2_finite` beyond).
//! Both are checked against libm by the tests below.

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
/// Below this ratio `|c| / d` [`angle_between`] takes the arc tangent's Taylor series.
const SMALL: f64 = 0.05;
const C3: f64 = -1.0 / 3.0;
const C5: f64 = 1.0 / 5.0;
const C7: f64 = -1.0 / 7.0;
const C9: f64 = 1.0 / 9.0;
const C11: f64 = -1.0 / 11.0;
/// The part of `pi/4` a double misses.
const MOREBITS: f64 = 6.123_233_995_736_766e-17;

/// Cephes' rational form `atan(t) = t + t s P(s) / Q(s)`, `s = t^2`, for `|t| <= 0.66`
/// (relative error about 1e-16): the core of [`atan2_finite`] and of [`angle_between`].
#[inline(always)]
fn atan_rational(t: f64) -> f64 {
    let s = t * t;
    let p = (((P[0] * s + P[1]) * s + P[2]) * s + P[3]) * s + P[4];
    let q = ((((s + Q[0]) * s + Q[1]) * s + Q[2]) * s + Q[3]) * s + Q[4];
    t * s * p / q + t
}

/// `atan(z)` for `z` in `[0, 1]`. Both reductions are computed and one is selected; on the
/// baseline x86-64 target the compiler makes those selects branches all the same (seen in the
/// disassembly, session 14), which random directions mispredict: see [`angle_between`].
#[inline]
fn atan_unit(z: f64) -> f64 {
    let big = z > 0.66;
    let reduced = (z - 1.0) / (z + 1.0);
    let t = if big { reduced } else { z };
    let base = if big { FRAC_PI_4 } else { 0.0 };
    let extra = if big { 0.5 * MOREBITS } else { 0.0 };
    base + (atan_rational(t) + extra)
}

/// Four-quadrant arc tangent of `y / x`, rad, in `[-pi, pi]`, for finite arguments not both
/// zero (the caller guarantees it: a group's force above its direction threshold), with no
/// checks, written with selects (which the compiler makes branches on the octant, see
/// [`atan_unit`]).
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

/// The signed angle, rad, from a unit direction `p` to a vector `x` of magnitude `f = |x| >
/// 0`, from `c = p x x` (the cross product's component) and `d = p . x`, for finite
/// arguments: the tilt read-out's step from the previous direction. Within 2.9 degrees
/// (`d > 0`, `|c| <= 0.05 d`: a smooth sequence's steps) the series of `atan(c / d)`; within
/// 67 degrees (`|c| <= 0.66 (f + d)`) `2 atan(c / (f + d))`, the half-angle identity, with
/// Cephes' rational form on `[-0.66, 0.66]` as in [`atan2_finite`] but without its octant
/// reduction; beyond, [`atan2_finite`]. The octant's selects, which the compiler makes
/// branches, mispredict on directions that change at random from call to call; here the two
/// tests are predictable both on smooth sequences and on random steps within 67 degrees.
/// Measured with a throw-away driver (six angles a call, as the read-out takes them, pinned
/// to one core): 51-53 ns against `atan2_finite`'s 98-120 ns on random steps within 60
/// degrees, 28 ns against 59-61 ns on steps within 1 degree; `omav bench`'s p50 over all
/// calls, set by the fast path, fell by a median pair ratio of 0.84 in six interleaved runs
/// on a loaded host (0.26-0.28 us -> 0.21-0.24 in five, one hit by the host; with `P w` by
/// columns, see `ReferenceProblem::unconstrained`), and reads 0.210-0.211 us in quiet runs.
#[inline]
#[must_use]
pub fn angle_between(c: f64, d: f64, f: f64) -> f64 {
    if d > 0.0 && c.abs() <= SMALL * d {
        // Within 2.9 degrees (a smooth sequence's steps): the series of atan(c / d) to z^11
        // (the next term is below 1e-18 here), by Estrin's scheme, with no square root on its
        // chain (`f` is not read).
        let z = c / d;
        let s = z * z;
        let s2 = s * s;
        let tail = (C3 + s * C5) + s2 * ((C7 + s * C9) + s2 * C11);
        return z + z * s * tail;
    }
    let den = f + d;
    if d > 0.0 && c.abs() <= 0.66 * den {
        2.0 * atan_rational(c / den)
    } else {
        atan2_finite(c, d)
    }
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

    /// `angle_between` against libm's `atan2` of the same cross and dot products, as the
    /// read-out forms them, on steps from 1e-8 rad to a half turn (log-uniform, both signs:
    /// each of its three branches) and magnitudes from 1e-6 to 1e6.
    #[test]
    fn the_step_from_the_previous_direction_matches_libm() {
        let mut worst = 0.0_f64;
        let mut seed = 3u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut taken = [0usize; 3];
        for _ in 0..2_000_000 {
            let a = (uniform() * 2.0 - 1.0) * PI;
            let step = 10f64.powf(-8.0 + 8.5 * uniform()).min(PI)
                * if uniform() < 0.5 { -1.0 } else { 1.0 };
            let r = 10f64.powf(-6.0 + 12.0 * uniform());
            let pd = [a.sin(), a.cos()];
            let x = [r * (a + step).sin(), r * (a + step).cos()];
            let f = (x[0] * x[0] + x[1] * x[1]).sqrt();
            let (c, d) = (x[0] * pd[1] - x[1] * pd[0], x[0] * pd[0] + x[1] * pd[1]);
            let e = (angle_between(c, d, f) - libm::atan2(c, d)).abs();
            worst = worst.max(e);
            taken[if d > 0.0 && c.abs() <= SMALL * d {
                0
            } else if d > 0.0 && c.abs() <= 0.66 * (f + d) {
                1
            } else {
                2
            }] += 1;
        }
        assert!(
            taken.iter().all(|&k| k > 100_000),
            "branches taken {taken:?}"
        );
        assert!(worst <= 1e-15, "worst error {worst}");
    }
}
