//! The seeded wrench sequences `omav bench` times every allocation strategy on (smooth
//! hover and trajectory with the tilt-rate limit, aggressive random, saturated far outside the
//! attainable set), here so that profiling drivers replay exactly the same calls
//! (`examples/saturated_calls.rs`).

use crate::rng::Rng;
use omav_model::Vehicle;

/// The sequences' seed: the generator's state starts at `0x5eed_0001` (`Rng::new` mixes its
/// seed with this constant), as it always has in `omav bench`.
const SEED: u64 = 0x5eed_0001 ^ 0x9E37_79B9_7F4A_7C15;

/// A wrench sequence and the `dt` it runs at.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Time between calls for the tilt-rate limit, s (0: independent calls).
    pub dt_s: f64,
    /// Body wrenches `[fx, fy, fz, tx, ty, tz]`, N and N m.
    pub wrenches: Vec<[f64; 6]>,
}

/// The three seeded sequences, `len` wrenches each: smooth (with the rate limit), aggressive and
/// saturated (`dt = 0`).
#[must_use]
pub fn sequences(v: &Vehicle, len: usize) -> Vec<Sequence> {
    let mg = v.weight_n();
    let dt = v.control_period_s();
    let mut rng = Rng::new(SEED);
    let smooth = (0..len)
        .map(|k| {
            let t = k as f64 * dt;
            // Hover with a slow trajectory: lateral forces up to 6 N, torques up to 0.6 N m,
            // and a push of 15 N along x every 20 s (the tool pressing on a wall).
            let push = if (t % 20.0) > 12.0 { 15.0 } else { 0.0 };
            [
                4.0 * (0.5 * t).sin() + push + 0.05 * rng.uniform_in(-1.0, 1.0),
                3.0 * (0.31 * t).cos() + 0.05 * rng.uniform_in(-1.0, 1.0),
                mg + 3.0 * (0.7 * t).sin() + 0.05 * rng.uniform_in(-1.0, 1.0),
                0.4 * (1.1 * t).sin() + 0.01 * rng.uniform_in(-1.0, 1.0),
                0.3 * (0.9 * t).cos() + 0.01 * rng.uniform_in(-1.0, 1.0),
                0.2 * (0.4 * t).sin() + 0.01 * rng.uniform_in(-1.0, 1.0),
            ]
        })
        .collect();
    let mut random = |f: f64, tq: f64| -> Vec<[f64; 6]> {
        (0..len)
            .map(|_| {
                [
                    f * rng.uniform_in(-1.0, 1.0),
                    f * rng.uniform_in(-1.0, 1.0),
                    mg + f * rng.uniform_in(-1.0, 1.0),
                    tq * rng.uniform_in(-1.0, 1.0),
                    tq * rng.uniform_in(-1.0, 1.0),
                    tq * rng.uniform_in(-1.0, 1.0),
                ]
            })
            .collect()
    };
    let aggressive = random(30.0, 3.0);
    let saturated = random(150.0, 15.0);
    vec![
        Sequence {
            dt_s: dt,
            wrenches: smooth,
        },
        Sequence {
            dt_s: 0.0,
            wrenches: aggressive,
        },
        Sequence {
            dt_s: 0.0,
            wrenches: saturated,
        },
    ]
}
