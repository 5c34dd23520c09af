//! The arc tangents of the per-tick tilt read-out: each group's tilt step from its previous
//! thrust direction, two groups at a time in 2-lane SIMD ([`wide::f64x2`]: SSE2 on x86-64,
//! NEON on aarch64, scalar elsewhere), with no branch on the data but one, which smooth
//! sequences always take and random steps almost never. libm's `atan2` costs about 20 ns a
//! call on arbitrary arguments, which was half of the fast path in session 13. The forms are
//! Cephes' (the rational approximation of `atan` on `[0, 0.66]`, relative error about 1e-16,
//! and its reductions above), checked against libm by the tests below to 1e-15 rad.
//!
//! History (measured with `omav bench` pinned to one core, see the README): session 14 took
//! the step from the previous direction one group at a time (the series within 2.9 degrees,
//! the half-angle identity within 67, a branchy `atan2` beyond) and p50 over all calls went
//! 0.25 -> 0.21 us; session 15 takes the six steps as three independent pairs of lanes, all
//! computed before the rest of the read-out, and it went 0.21 -> 0.18 us.

use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};
use wide::f64x2;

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
/// Below this ratio `|c| / d` [`angle_between_pair`] takes the arc tangent's Taylor series.
const SMALL: f64 = 0.05;
const C3: f64 = -1.0 / 3.0;
const C5: f64 = 1.0 / 5.0;
const C7: f64 = -1.0 / 7.0;
const C9: f64 = 1.0 / 9.0;
const C11: f64 = -1.0 / 11.0;
/// `tan(3 pi / 8) = 1 + sqrt(2)`: the top of Cephes' middle range.
const TAN_3PI_8: f64 = 2.414_213_562_373_095;
/// The part of `pi/4` a double misses.
const MOREBITS: f64 = 6.123_233_995_736_766e-17;

/// The signed angles, rad, from two unit directions `p_l` to two vectors `x_l` of magnitudes
/// `f_l = |x_l| > 0`, from `c_l = p_l x x_l` (the cross product's component) and `d_l = p_l .
/// x_l` (lane `l` of each argument), for finite arguments: the read-out's tilt steps from the
/// previous directions, two groups at once.
///
/// When both steps are within 2.9 degrees (`d > 0`, `|c| <= 0.05 d`), the series of
/// `atan(c / d)` on both lanes. Otherwise each lane takes one form, whatever its angle: with
/// `a = |c|` and `b = f + |d|`, the tangent of the half angle is `u = a / b` for `d >= 0` and
/// `u = b / a` for `d < 0` (that is `(f - d) / |c|`: the same tangent without the
/// cancellation of `f + d` near a half turn); Cephes' reduction of `atan(u)` (`u <= 0.66` as
/// it is, up to `tan(3 pi / 8)` through `pi/4 + atan((u - 1) / (u + 1))`, above through
/// `pi/2 - atan(1 / u)`) is folded into that one division, its numerator and denominator
/// chosen by masks, then the rational form, doubled, with the sign of `c`. A lane with
/// `f = 0` (`c = d = 0`) gives NaN; the read-out keeps the previous tilt there and never
/// reads it.
///
/// Why lanes without branches: one group at a time, the steps were chains of dependent
/// divisions that the rest of each group's read-out kept from overlapping, and the choice of
/// form mispredicted on random steps. Throw-away drivers, pinned to one core: six angles a
/// call 49 ns on any steps, against session 14's one-group form at 65 ns on random steps
/// within 60 degrees and 98-100 ns up to a half turn (28 ns within 1 degree, where both take
/// the series); in the read-out, the bench's aggressive sequence's fast calls 183 -> 156 ns
/// (median of six interleaved runs) once the three pairs are computed before the rest.
#[inline]
#[must_use]
pub fn angle_between_pair(c: f64x2, d: f64x2, f: f64x2) -> f64x2 {
    let small = d.simd_gt(f64x2::ZERO) & c.abs().simd_le(d * f64x2::splat(SMALL));
    if small.all() {
        // Within 2.9 degrees (a smooth sequence's steps): the series of atan(c / d) to z^11
        // (the next term is below 1e-18 here), by Estrin's scheme, with no square root on
        // its chain (`f` is not read).
        let z = c / d;
        let s = z * z;
        let s2 = s * s;
        let tail = (f64x2::splat(C3) + s * f64x2::splat(C5))
            + s2 * ((f64x2::splat(C7) + s * f64x2::splat(C9)) + s2 * f64x2::splat(C11));
        return z + z * s * tail;
    }
    let a = c.abs();
    let b = f + d.abs();
    let forward = d.simd_ge(f64x2::ZERO);
    let p = forward.select(a, b);
    let q = forward.select(b, a);
    let mid = p.simd_gt(q * f64x2::splat(0.66));
    let top = p.simd_gt(q * f64x2::splat(TAN_3PI_8));
    let num = top.select(-q, mid.select(p - q, p));
    let den = top.select(p, mid.select(p + q, q));
    let base = top.select(
        f64x2::splat(FRAC_PI_2),
        mid.select(f64x2::splat(FRAC_PI_4), f64x2::ZERO),
    );
    let extra = top.select(
        f64x2::splat(MOREBITS),
        mid.select(f64x2::splat(0.5 * MOREBITS), f64x2::ZERO),
    );
    let t = num / den;
    let s = t * t;
    let pp = (((f64x2::splat(P[0]) * s + f64x2::splat(P[1])) * s + f64x2::splat(P[2])) * s
        + f64x2::splat(P[3]))
        * s
        + f64x2::splat(P[4]);
    let qq = ((((s + f64x2::splat(Q[0])) * s + f64x2::splat(Q[1])) * s + f64x2::splat(Q[2])) * s
        + f64x2::splat(Q[3]))
        * s
        + f64x2::splat(Q[4]);
    // Cephes' rational form `atan(t) = t + t s P(s) / Q(s)`, `s = t^2`, `|t| <= 0.66`.
    let half = base + (t * s * pp / qq + t + extra);
    let sign = c & f64x2::splat(-0.0);
    (half + half).abs() | sign
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    /// The pair's lanes against libm's `atan2` of the same cross and dot products, as the
    /// read-out forms them: 2,000,000 pairs whose steps are log-uniform from 1e-8 rad to a
    /// half turn or uniform over the circle (lane by lane, so pairs mix forms), magnitudes
    /// from 1e-9 to 1e9. Every form is taken more than 100,000 times.
    #[test]
    fn the_pair_of_steps_matches_libm() {
        let mut worst = 0.0_f64;
        let mut seed = 3u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        // Pairs on the series; lanes at u <= 0.66, in the middle range, in the top one; lanes
        // with d < 0.
        let mut taken = [0usize; 5];
        for _ in 0..2_000_000 {
            let (mut c, mut d, mut f) = ([0.0; 2], [0.0; 2], [0.0; 2]);
            for l in 0..2 {
                let a = (uniform() * 2.0 - 1.0) * PI;
                let step = if uniform() < 0.5 {
                    10f64.powf(-8.0 + 8.5 * uniform()).min(PI)
                        * if uniform() < 0.5 { -1.0 } else { 1.0 }
                } else {
                    (uniform() * 2.0 - 1.0) * PI
                };
                let r = 10f64.powf(-9.0 + 18.0 * uniform());
                let pd = [a.sin(), a.cos()];
                let x = [r * (a + step).sin(), r * (a + step).cos()];
                f[l] = (x[0] * x[0] + x[1] * x[1]).sqrt();
                (c[l], d[l]) = (x[0] * pd[1] - x[1] * pd[0], x[0] * pd[0] + x[1] * pd[1]);
            }
            let got = angle_between_pair(f64x2::new(c), f64x2::new(d), f64x2::new(f)).to_array();
            let small = |l: usize| d[l] > 0.0 && c[l].abs() <= SMALL * d[l];
            if small(0) && small(1) {
                taken[0] += 1;
            } else {
                for l in 0..2 {
                    let (a, b) = (c[l].abs(), f[l] + d[l].abs());
                    let (p, q) = if d[l] >= 0.0 { (a, b) } else { (b, a) };
                    taken[if p > TAN_3PI_8 * q {
                        3
                    } else if p > 0.66 * q {
                        2
                    } else {
                        1
                    }] += 1;
                    taken[4] += usize::from(d[l] < 0.0);
                }
            }
            for l in 0..2 {
                worst = worst.max((got[l] - libm::atan2(c[l], d[l])).abs());
            }
        }
        assert!(taken.iter().all(|&k| k > 100_000), "forms taken {taken:?}");
        assert!(worst <= 1e-15, "worst error {worst}");
    }

    /// Zero steps, right angles, half turns (`c = +-0`, `d = -f`: the `d < 0` form's top
    /// range) and pairs mixing a tiny step with a half turn, against libm, with the sign of
    /// every nonzero angle.
    #[test]
    fn the_pair_of_steps_handles_the_edges() {
        let cases: [(f64, f64); 10] = [
            (0.0, 1.0),
            (-0.0, 1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1e-300, -1.0),
            (-1e-300, -1.0),
            (1e-12, 1.0),
            (-1.0, -1.0),
        ];
        for &(c0, d0) in &cases {
            for &(c1, d1) in &cases {
                let f = [c0.hypot(d0), c1.hypot(d1)];
                let got =
                    angle_between_pair(f64x2::new([c0, c1]), f64x2::new([d0, d1]), f64x2::new(f))
                        .to_array();
                for (g, (c, d)) in got.iter().zip([(c0, d0), (c1, d1)]) {
                    let want = libm::atan2(c, d);
                    assert!((g - want).abs() <= 1e-15, "({c}, {d}): {g} against {want}");
                    // (A zero step's sign is immaterial, `prev + 0 = prev`, and the series
                    // does not keep it.)
                    if want != 0.0 {
                        assert_eq!(
                            g.is_sign_negative(),
                            want.is_sign_negative(),
                            "sign at ({c}, {d})"
                        );
                    }
                }
            }
        }
    }
}
