//! Sensors: the state estimate in two modes, and a wall-mounted force sensor.
//!
//! # State estimate
//! - **External** (motion capture at 100 Hz fused with a 250 Hz IMU, the paper's "external
//!   state estimation"): the estimate is the true state of the body origin, delayed by a small
//!   latency, with white noise on position, velocity, attitude and angular velocity.
//! - **On-board** (visual-inertial odometry, the paper's Rovio): larger white noise plus a slow
//!   random-walk drift in position (x, y, z) and yaw, as the paper observes (section V-F: the
//!   error grows while moving and stays small in quasi-static hover). The default drift gives a
//!   position error of about 1 cm after a 60 s flight, the order of Table IV.
//!
//! Estimates are produced at `rate_hz` and held in between (zero-order hold); latency is
//! modelled by reading the truth `latency_s` in the past from a ring buffer.
//!
//! # Force sensor
//! The paper's Rokubi 210 on the wall: the true contact force on the sensor's surface at 800 Hz
//! with white noise and a 0.1 N resolution.

use std::collections::VecDeque;

use nalgebra::{UnitQuaternion, Vector3};
use omav_model::so3::exp_so3;
use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// Which state estimation the run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EstimationMode {
    /// Motion capture fused with an IMU.
    #[default]
    External,
    /// Visual-inertial odometry with drift.
    Onboard,
}

/// Noise and timing of the state estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateSensorConfig {
    /// Estimation mode; selects the defaults of the other fields.
    pub mode: EstimationMode,
    /// Output rate, Hz.
    pub rate_hz: f64,
    /// Latency, s.
    pub latency_s: f64,
    /// Position white noise, m (1 sigma per axis).
    pub position_noise_m: f64,
    /// Velocity white noise, m/s.
    pub velocity_noise_m_s: f64,
    /// Attitude white noise, rad (per axis).
    pub attitude_noise_rad: f64,
    /// Angular velocity white noise, rad/s.
    pub angular_velocity_noise_rad_s: f64,
    /// Position random-walk drift, m/sqrt(s).
    pub position_drift_m_sqrt_s: f64,
    /// Yaw random-walk drift, rad/sqrt(s).
    pub yaw_drift_rad_sqrt_s: f64,
}

impl StateSensorConfig {
    /// Defaults of a mode.
    #[must_use]
    pub fn for_mode(mode: EstimationMode) -> Self {
        match mode {
            EstimationMode::External => Self {
                mode,
                rate_hz: 250.0,
                latency_s: 0.004,
                position_noise_m: 0.0005,
                velocity_noise_m_s: 0.005,
                attitude_noise_rad: 0.001,
                angular_velocity_noise_rad_s: 0.002,
                position_drift_m_sqrt_s: 0.0,
                yaw_drift_rad_sqrt_s: 0.0,
            },
            EstimationMode::Onboard => Self {
                mode,
                rate_hz: 250.0,
                latency_s: 0.01,
                position_noise_m: 0.003,
                velocity_noise_m_s: 0.01,
                attitude_noise_rad: 0.003,
                angular_velocity_noise_rad_s: 0.003,
                position_drift_m_sqrt_s: 0.0015,
                yaw_drift_rad_sqrt_s: 0.0015,
            },
        }
    }
}

impl Default for StateSensorConfig {
    fn default() -> Self {
        Self::for_mode(EstimationMode::External)
    }
}

/// An estimate of the state of the body origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEstimate {
    /// Time of the estimate, s.
    pub time_s: f64,
    /// Body origin position, world frame, m.
    pub position_m: Vector3<f64>,
    /// Body origin velocity, world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Attitude `R_Wb`.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity, body frame, rad/s.
    pub angular_velocity_rad_s: Vector3<f64>,
}

/// The state sensor.
#[derive(Debug, Clone)]
pub struct StateSensor {
    config: StateSensorConfig,
    rng: Rng,
    history: VecDeque<StateEstimate>,
    drift_position_m: Vector3<f64>,
    drift_yaw_rad: f64,
    last_output_s: f64,
    output: Option<StateEstimate>,
}

impl StateSensor {
    /// A sensor with a seed for its noise.
    #[must_use]
    pub fn new(config: StateSensorConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Rng::new(seed),
            history: VecDeque::new(),
            drift_position_m: Vector3::zeros(),
            drift_yaw_rad: 0.0,
            last_output_s: f64::NEG_INFINITY,
            output: None,
        }
    }

    /// Accumulated drift: position (m) and yaw (rad).
    #[must_use]
    pub fn drift(&self) -> (Vector3<f64>, f64) {
        (self.drift_position_m, self.drift_yaw_rad)
    }

    /// Feeds the truth at time `truth.time_s` (call every physics step) and returns the
    /// current (held) estimate.
    pub fn update(&mut self, truth: StateEstimate) -> StateEstimate {
        let c = &self.config;
        self.history.push_back(truth);
        while self
            .history
            .front()
            .is_some_and(|h| h.time_s < truth.time_s - c.latency_s - 1e-12)
            && self.history.len() > 1
        {
            // Keep the newest sample at least `latency` old.
            if self
                .history
                .get(1)
                .is_some_and(|h| h.time_s <= truth.time_s - c.latency_s + 1e-12)
            {
                self.history.pop_front();
            } else {
                break;
            }
        }
        let due = truth.time_s - self.last_output_s >= 1.0 / c.rate_hz - 1e-9;
        if due || self.output.is_none() {
            // The random walk is only seen at the outputs: advance it over the time since the
            // last one (the same distribution as stepping it every physics step, for less).
            let elapsed = if self.last_output_s.is_finite() {
                (truth.time_s - self.last_output_s).max(0.0)
            } else {
                0.0
            };
            let sq = elapsed.sqrt();
            let (sp, sy) = (c.position_drift_m_sqrt_s, c.yaw_drift_rad_sqrt_s);
            if sp > 0.0 {
                for k in 0..3 {
                    self.drift_position_m[k] += sp * sq * self.rng.normal();
                }
            }
            if sy > 0.0 {
                self.drift_yaw_rad += sy * sq * self.rng.normal();
            }
            self.last_output_s = truth.time_s;
            let delayed = *self.history.front().unwrap_or(&truth);
            self.output = Some(self.corrupt(delayed, truth.time_s));
        }
        self.output.unwrap_or(truth)
    }

    fn corrupt(&mut self, s: StateEstimate, now: f64) -> StateEstimate {
        let c = self.config.clone();
        let n3 = |sigma: f64, rng: &mut Rng| {
            Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma
        };
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.drift_yaw_rad);
        let att_noise = exp_so3(&n3(c.attitude_noise_rad, &mut self.rng));
        let att = yaw
            * s.attitude
            * UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
                att_noise,
            ));
        StateEstimate {
            time_s: now,
            position_m: s.position_m
                + self.drift_position_m
                + n3(c.position_noise_m, &mut self.rng),
            velocity_m_s: yaw * s.velocity_m_s + n3(c.velocity_noise_m_s, &mut self.rng),
            attitude: att,
            angular_velocity_rad_s: s.angular_velocity_rad_s
                + n3(c.angular_velocity_noise_rad_s, &mut self.rng),
        }
    }
}

/// The wall-mounted force sensor's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForceSensorConfig {
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// White noise per axis, N.
    pub noise_n: f64,
    /// Resolution, N.
    pub resolution_n: f64,
}

impl Default for ForceSensorConfig {
    fn default() -> Self {
        // Rokubi 210 as the paper reports it: 800 Hz, 0.1 N resolution, noisy raw signal.
        Self {
            rate_hz: 800.0,
            noise_n: 0.3,
            resolution_n: 0.1,
        }
    }
}

/// The force sensor: quantized noisy readings of the true force.
#[derive(Debug, Clone)]
pub struct ForceSensor {
    config: ForceSensorConfig,
    rng: Rng,
}

impl ForceSensor {
    /// A sensor with a seed for its noise.
    #[must_use]
    pub fn new(config: ForceSensorConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Rng::new(seed),
        }
    }

    /// Sample period, s.
    #[must_use]
    pub fn period_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }

    /// One reading of the true force `f` (N).
    pub fn read(&mut self, f: &Vector3<f64>) -> Vector3<f64> {
        let q = self.config.resolution_n.max(1e-12);
        f.map(|x| ((x + self.config.noise_n * self.rng.normal()) / q).round() * q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(t: f64) -> StateEstimate {
        StateEstimate {
            time_s: t,
            position_m: Vector3::new(t, 0.0, 1.0),
            velocity_m_s: Vector3::new(1.0, 0.0, 0.0),
            attitude: UnitQuaternion::identity(),
            angular_velocity_rad_s: Vector3::zeros(),
        }
    }

    #[test]
    fn external_estimate_is_delayed_and_noisy_at_its_rate() {
        let cfg = StateSensorConfig::for_mode(EstimationMode::External);
        let mut s = StateSensor::new(cfg.clone(), 1);
        let dt = 1e-3;
        let mut errs = Vec::new();
        let mut last = None;
        let mut changes = 0;
        for k in 0..5000 {
            let t = k as f64 * dt;
            let e = s.update(truth(t));
            if last != Some(e.position_m) {
                changes += 1;
                last = Some(e.position_m);
            }
            if k > 100 {
                // Moving at 1 m/s: the latency shows as a lag of about latency * 1 m/s.
                errs.push(e.position_m.x - t);
            }
        }
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        // Lag = latency plus the mean age of a held sample: (period - dt) / 2 with the hold
        // sampled every dt (1.5 ms at 250 Hz and dt = 1 ms).
        let expected = -(cfg.latency_s + 0.5 * (1.0 / cfg.rate_hz - dt));
        assert!(
            (mean - expected).abs() < 5e-4,
            "mean lag {mean} vs {expected}"
        );
        // About 250 outputs per second.
        assert!((changes as f64 - 1250.0).abs() < 20.0, "{changes} updates");
    }

    #[test]
    fn onboard_estimate_drifts() {
        let cfg = StateSensorConfig::for_mode(EstimationMode::Onboard);
        let mut drifts = Vec::new();
        for seed in 0..20 {
            let mut s = StateSensor::new(cfg.clone(), seed);
            for k in 0..60_000 {
                s.update(truth(k as f64 * 1e-3));
            }
            drifts.push(s.drift().0.x);
        }
        // Random walk: std after 60 s = 0.0015 * sqrt(60) = 0.0116 m.
        let std = (drifts.iter().map(|d| d * d).sum::<f64>() / drifts.len() as f64).sqrt();
        assert!(std > 0.005 && std < 0.025, "drift std {std}");
    }

    #[test]
    fn force_sensor_quantizes() {
        let mut f = ForceSensor::new(
            ForceSensorConfig {
                noise_n: 0.0,
                ..ForceSensorConfig::default()
            },
            0,
        );
        let r = f.read(&Vector3::new(1.234, -0.06, 0.0));
        assert!((r - Vector3::new(1.2, -0.1, 0.0)).norm() < 1e-12);
    }
}
