//! Helpers shared by the allocation tests: vehicles, strategies, wrench generators.
#![allow(dead_code)]

use omav_allocation::{AllocatorSettings, AnyAllocator, Strategy};
use omav_model::Vehicle;

/// The property tests' configuration: `cases` cases from a fixed seed, so that a run is
/// reproducible and CI cannot fail on a case no earlier run met, unless `PROPTEST_RNG_SEED`
/// chooses other cases (`PROPTEST_RNG_SEED=7 cargo test -p omav-allocation --test agreement`).
/// About 1.1e-5 of `realtime_matches_clarabel_everywhere`'s random calls need more than the
/// work budget and return `MaxIterations`: `cargo run --release -p omav-sim --example
/// budget_misses` counts them (see the allocation crate's docs on the work budget).
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    let mut config = proptest::test_runner::Config::with_cases(cases);
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        config.rng_seed = proptest::test_runner::RngSeed::Fixed(0x0a11_0ca7e);
    }
    config
}

/// The strategies this build has.
pub fn strategies() -> Vec<Strategy> {
    Strategy::ALL
        .into_iter()
        .filter(|s| s.available())
        .collect()
}

pub fn build(v: &Vehicle, s: Strategy, dt: f64) -> AnyAllocator {
    let settings = AllocatorSettings {
        dt_s: dt,
        ..AllocatorSettings::default()
    };
    s.build(v, &settings).expect("strategy builds")
}

/// The vehicles from TOML in tests/vehicles, by file stem.
pub fn vehicle(name: &str) -> Vehicle {
    let path = format!("{}/tests/vehicles/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("vehicle file");
    Vehicle::from_toml_str(&text).expect("valid vehicle")
}

/// `A x` with the model's effectiveness matrix.
pub fn wrench_of(v: &Vehicle, x: &[f64]) -> [f64; 6] {
    let a = v.effectiveness_matrix();
    let mut w = [0.0; 6];
    for (j, xj) in x.iter().enumerate() {
        for k in 0..6 {
            w[k] += a[(k, j)] * xj;
        }
    }
    w
}

/// A wrench the vehicle can make: random group forces (N, within 90% of the limit) along
/// tilts inside each group's range.
pub fn feasible_wrench(v: &Vehicle, forces: &[f64], angles: &[f64]) -> [f64; 6] {
    let mut x = Vec::new();
    for (i, arm) in v.arms.iter().enumerate() {
        let f = forces[i % forces.len()] * 0.9 * arm.thrust_max_n();
        let a = if arm.is_unlimited_tilt() {
            angles[i % angles.len()] * std::f64::consts::PI
        } else {
            let mid = 0.5 * (arm.tilt_min_rad + arm.tilt_max_rad);
            let half = 0.5 * (arm.tilt_max_rad - arm.tilt_min_rad).min(std::f64::consts::PI);
            mid + angles[i % angles.len()] * half
        };
        x.push(f * a.sin());
        x.push(f * a.cos());
    }
    wrench_of(v, &x)
}

pub fn max_abs_diff(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A seeded linear congruential generator: portable, reproducible test sequences.
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in [-1, 1].
    pub fn sym(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A random wrench around hover: forces up to `s` N, torques up to `s / 10` N m.
pub fn random_wrench(v: &Vehicle, s: f64, rng: &mut Lcg) -> [f64; 6] {
    [
        s * rng.sym(),
        s * rng.sym(),
        v.weight_n() + s * rng.sym(),
        0.1 * s * rng.sym(),
        0.1 * s * rng.sym(),
        0.1 * s * rng.sym(),
    ]
}
