//! External disturbances: a rope pulling at the tool tip and wind on the body.
//!
//! - A rope pull is a list of pulls, each a force (world frame, N) applied at the tool tip from
//!   `start_s` to `end_s`, ramped up and down over `ramp_s` with a raised cosine so the force
//!   is smooth (a hand pulling a cord, as in the paper's section V-B).
//! - Wind is a mean force on the centre of mass plus gusts: a first-order Gauss-Markov process
//!   per axis with standard deviation `gust_std_n` and correlation time `gust_time_constant_s`.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// One pull of the rope.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pull {
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// Peak force at the tool tip, world frame, N.
    pub force_n: [f64; 3],
    /// Duration of the smooth rise and fall, s.
    #[serde(default = "default_ramp")]
    pub ramp_s: f64,
}

fn default_ramp() -> f64 {
    0.3
}

impl Pull {
    /// Force of this pull at time `t`, N.
    #[must_use]
    pub fn force_at(&self, t: f64) -> Vector3<f64> {
        if t <= self.start_s || t >= self.end_s {
            return Vector3::zeros();
        }
        let ramp = self.ramp_s.max(1e-9).min(0.5 * (self.end_s - self.start_s));
        let rise = ((t - self.start_s) / ramp).min(1.0);
        let fall = ((self.end_s - t) / ramp).min(1.0);
        let s = rise.min(fall);
        let shape = 0.5 - 0.5 * (std::f64::consts::PI * s).cos();
        Vector3::from(self.force_n) * shape
    }
}

/// Wind on the body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Wind {
    /// Mean force, world frame, N.
    pub mean_n: [f64; 3],
    /// Standard deviation of the gust force per axis, N.
    pub gust_std_n: f64,
    /// Correlation time of the gusts, s.
    pub gust_time_constant_s: f64,
}

impl Default for Wind {
    fn default() -> Self {
        Self {
            mean_n: [0.0; 3],
            gust_std_n: 0.0,
            gust_time_constant_s: 1.0,
        }
    }
}

/// Disturbances of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Disturbances {
    /// Rope pulls at the tool tip.
    pub pulls: Vec<Pull>,
    /// Wind.
    pub wind: Wind,
}

/// Time-stepped state of the disturbances.
#[derive(Debug, Clone)]
pub struct DisturbanceState {
    config: Disturbances,
    gust: Vector3<f64>,
    rng: Rng,
}

impl DisturbanceState {
    /// Starts the disturbances with a seed for the gusts.
    #[must_use]
    pub fn new(config: Disturbances, seed: u64) -> Self {
        Self {
            config,
            gust: Vector3::zeros(),
            rng: Rng::new(seed),
        }
    }

    /// Advances the gust process by `dt` (exact discretization of the Gauss-Markov process).
    pub fn step(&mut self, dt: f64) {
        let w = &self.config.wind;
        if w.gust_std_n > 0.0 {
            let a = (-dt / w.gust_time_constant_s.max(1e-6)).exp();
            let s = w.gust_std_n * (1.0 - a * a).sqrt();
            for k in 0..3 {
                self.gust[k] = a * self.gust[k] + s * self.rng.normal();
            }
        }
    }

    /// Rope force at the tool tip at time `t`, world frame, N.
    #[must_use]
    pub fn rope_force_n(&self, t: f64) -> Vector3<f64> {
        self.config.pulls.iter().map(|p| p.force_at(t)).sum()
    }

    /// Wind force on the centre of mass now, world frame, N.
    #[must_use]
    pub fn wind_force_n(&self) -> Vector3<f64> {
        Vector3::from(self.config.wind.mean_n) + self.gust
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pull_is_smooth_and_peaks_at_its_force() {
        let p = Pull {
            start_s: 1.0,
            end_s: 3.0,
            force_n: [-25.0, 0.0, 0.0],
            ramp_s: 0.5,
        };
        assert_eq!(p.force_at(0.5), Vector3::zeros());
        assert!((p.force_at(2.0).x + 25.0).abs() < 1e-12);
        assert!(p.force_at(1.25).x > -25.0 && p.force_at(1.25).x < 0.0);
        assert_eq!(p.force_at(3.5), Vector3::zeros());
        // Continuous at the ends.
        assert!(p.force_at(1.0 + 1e-6).norm() < 1e-6);
    }

    #[test]
    fn gusts_have_the_configured_spread() {
        let mut d = DisturbanceState::new(
            Disturbances {
                pulls: vec![],
                wind: Wind {
                    mean_n: [1.0, 0.0, 0.0],
                    gust_std_n: 2.0,
                    gust_time_constant_s: 0.1,
                },
            },
            5,
        );
        let (mut s2, n) = (0.0, 200_000);
        for _ in 0..n {
            d.step(0.01);
            s2 += d.gust.y * d.gust.y;
        }
        let std = (s2 / n as f64).sqrt();
        // 200 000 samples with correlation time 10 steps: about 10 000 independent ones.
        assert!((std - 2.0).abs() < 0.1, "gust std {std}");
    }
}
