//! Shared setup of the unit tests: the test vehicles and seeded random wrenches.

use crate::linalg::Mat6;
use crate::problem::ReferenceProblem;
use omav_model::Vehicle;

/// A seeded generator of numbers uniform in `[-1, 1]` (a linear congruential generator).
pub(crate) fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A random wrench around hover: forces up to `s` N, torques up to `s / 10` N m.
pub(crate) fn wrench(v: &Vehicle, s: f64, sym: &mut impl FnMut() -> f64) -> [f64; 6] {
    [
        s * sym(),
        s * sym(),
        v.weight_n() + s * sym(),
        0.1 * s * sym(),
        0.1 * s * sym(),
        0.1 * s * sym(),
    ]
}

/// A ten-group tilt-rotor built from the eight-group one: more than the compiled sizes, so
/// the run-time-size paths of the primal method (`k > 12`) and the interior point (`2n >
/// 16`) run too.
pub(crate) fn ten_groups() -> Vehicle {
    let mut v =
        Vehicle::from_toml_str(include_str!("../tests/vehicles/octo_tilt_rotor.toml")).unwrap();
    let arm = v.arms[0].clone();
    v.arms = (0..10)
        .map(|k| {
            let a = core::f64::consts::TAU * (k as f64 + 0.5) / 10.0;
            let mut m = arm.clone();
            m.position_m = [0.35 * a.cos(), 0.35 * a.sin(), 0.0];
            m.tilt_axis = [a.cos(), a.sin(), 0.0];
            for r in &mut m.rotors {
                r.drag_sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            }
            m
        })
        .collect();
    v.name = "ten_tilt_rotor".into();
    v
}

pub(crate) fn vehicles() -> [(&'static str, Vehicle); 5] {
    let toml = |s: &str| Vehicle::from_toml_str(s).unwrap();
    [
        ("bodie2019", Vehicle::bodie2019()),
        (
            "hexa_fixed_tilt",
            toml(include_str!("../tests/vehicles/hexa_fixed_tilt.toml")),
        ),
        (
            "quad_tilt_arms",
            toml(include_str!("../tests/vehicles/quad_tilt_arms.toml")),
        ),
        (
            "octo_tilt_rotor",
            toml(include_str!("../tests/vehicles/octo_tilt_rotor.toml")),
        ),
        ("ten_tilt_rotor", ten_groups()),
    ]
}

/// `A_i A_i^T` per group (the certificates' Woodbury blocks), as `Realtime` keeps them.
pub(crate) fn g_blocks(p: &ReferenceProblem) -> Vec<Mat6> {
    (0..p.group_count())
        .map(|i| {
            let mut g = Mat6::zero();
            g.add_outer(&p.cols[2 * i], 1.0);
            g.add_outer(&p.cols[2 * i + 1], 1.0);
            g
        })
        .collect()
}
