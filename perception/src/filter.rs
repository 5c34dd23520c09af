//! A gate-and-smooth filter for the 5 Hz surface estimates the planner consumes.
//!
//! The paper notes its normal and distance estimates were smooth and drift-free (V-D); a
//! single frame with a bad fit (a hand in the view, a depth edge under the axis) must not
//! turn the vehicle. For each new valid estimate `(n, d, c)` against the filtered state
//! `(n_f, d_f, c_f)`:
//!
//! 1. **Gates.** Reject when `angle(n, n_f) > max_angle_jump_rad` or
//!    `|d - d_f| > max_distance_jump_m`. Rejected estimates that agree with each other
//!    (each within the gates of the previous one) for `reset_after` frames in a row mean the
//!    surface really changed: the filter restarts from the latest one.
//! 2. **Smoothing.** Accepted estimates enter a first-order low-pass filter with time
//!    constant `tau`, discretized exactly for the time step `dt` since the last accepted
//!    estimate: `a = 1 - exp(-dt / tau)` (PITFALLS: forward Euler's `dt / tau` is wrong for
//!    large steps), `d_f += a (d - d_f)`, `c_f += a (c - c_f)`,
//!    `n_f = normalize(n_f + a (n - n_f))` (within the angle gate this chord interpolation
//!    is within 0.1% of the geodesic one).
//! 3. **Staleness.** With no accepted estimate for `timeout_s`, the state is dropped and the
//!    next valid estimate starts afresh.
//!
//! Limits: the smoothing lags a moving contact point by about `tau` (0.2 s by default, one
//! frame at 5 Hz); the gates assume the surface changes by less than the gate per frame.

use crate::error::ConfigError;
use crate::estimate::SurfaceEstimate;

/// Settings of [`SurfaceFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct FilterConfig {
    /// Largest accepted change of the normal between the state and a new estimate, rad.
    pub max_angle_jump_rad: f64,
    /// Largest accepted change of the distance, m.
    pub max_distance_jump_m: f64,
    /// Smoothing time constant, s (0 disables smoothing).
    pub time_constant_s: f64,
    /// Consistent rejected estimates in a row that restart the filter.
    pub reset_after: usize,
    /// Age of the last accepted estimate after which the state is dropped, s.
    pub timeout_s: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            max_angle_jump_rad: 15f64.to_radians(),
            max_distance_jump_m: 0.1,
            time_constant_s: 0.2,
            reset_after: 3,
            timeout_s: 1.0,
        }
    }
}

impl FilterConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`ConfigError::OutOfRange`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |field, value: f64, expected| {
            Err(ConfigError::OutOfRange {
                field,
                value,
                expected,
            })
        };
        if !(self.max_angle_jump_rad > 0.0 && self.max_angle_jump_rad <= std::f64::consts::PI) {
            return err("max_angle_jump_rad", self.max_angle_jump_rad, "in (0, pi]");
        }
        if !(self.max_distance_jump_m.is_finite() && self.max_distance_jump_m > 0.0) {
            return err(
                "max_distance_jump_m",
                self.max_distance_jump_m,
                "finite and > 0",
            );
        }
        if !(self.time_constant_s.is_finite() && self.time_constant_s >= 0.0) {
            return err("time_constant_s", self.time_constant_s, "finite and >= 0");
        }
        if self.reset_after == 0 {
            return err("reset_after", 0.0, ">= 1");
        }
        if self.timeout_s.is_nan() || self.timeout_s <= 0.0 {
            return err("timeout_s", self.timeout_s, "> 0");
        }
        Ok(())
    }
}

/// What [`SurfaceFilter::update`] did with an estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterStatus {
    /// First estimate (or first after a timeout): the state starts from it.
    Initialized,
    /// Within the gates: smoothed into the state.
    Accepted,
    /// The normal jumped by `angle_rad`: not used.
    RejectedAngle {
        /// Angle to the filtered normal, rad.
        angle_rad: f64,
    },
    /// The distance jumped by `jump_m`: not used.
    RejectedDistance {
        /// Signed change from the filtered distance, m.
        jump_m: f64,
    },
    /// Consistent rejected estimates persisted: the state restarted from this one.
    Reset,
    /// No valid estimate this frame: the state is kept.
    NoEstimate,
    /// The time stamp is not after the previous one (or not finite): ignored.
    OutOfOrder,
}

/// The gate-and-smooth filter (see the module docs for the math).
#[derive(Debug, Clone)]
pub struct SurfaceFilter {
    config: FilterConfig,
    state: Option<SurfaceEstimate>,
    last_accept_s: f64,
    last_time_s: f64,
    candidate: Option<SurfaceEstimate>,
    candidate_count: usize,
}

fn angle(a: &SurfaceEstimate, b: &SurfaceEstimate) -> f64 {
    // atan2 of |a x b| and a . b stays accurate for small angles (acos does not).
    a.normal
        .cross(&b.normal)
        .norm()
        .atan2(a.normal.dot(&b.normal))
}

impl SurfaceFilter {
    /// A filter with validated settings and no state.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first bad setting.
    pub fn new(config: FilterConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            state: None,
            last_accept_s: f64::NEG_INFINITY,
            last_time_s: f64::NEG_INFINITY,
            candidate: None,
            candidate_count: 0,
        })
    }

    /// The filtered estimate, if any.
    #[must_use]
    pub fn estimate(&self) -> Option<&SurfaceEstimate> {
        self.state.as_ref()
    }

    /// Drops the state.
    pub fn reset(&mut self) {
        self.state = None;
        self.candidate = None;
        self.candidate_count = 0;
    }

    fn gate(&self, a: &SurfaceEstimate, b: &SurfaceEstimate) -> Option<FilterStatus> {
        let angle_rad = angle(a, b);
        if angle_rad > self.config.max_angle_jump_rad {
            return Some(FilterStatus::RejectedAngle { angle_rad });
        }
        let jump_m = b.distance_m - a.distance_m;
        if jump_m.abs() > self.config.max_distance_jump_m {
            return Some(FilterStatus::RejectedDistance { jump_m });
        }
        None
    }

    /// Feeds the estimate of the frame taken at `time_s` (`None` when the fit was invalid).
    pub fn update(&mut self, time_s: f64, estimate: Option<&SurfaceEstimate>) -> FilterStatus {
        if !(time_s.is_finite() && time_s > self.last_time_s) {
            return FilterStatus::OutOfOrder;
        }
        self.last_time_s = time_s;
        if time_s - self.last_accept_s > self.config.timeout_s {
            self.reset();
        }
        let Some(new) = estimate else {
            return FilterStatus::NoEstimate;
        };
        let Some(state) = self.state else {
            self.state = Some(*new);
            self.last_accept_s = time_s;
            return FilterStatus::Initialized;
        };
        if let Some(rejected) = self.gate(&state, new) {
            let consistent = self.candidate.is_some_and(|c| self.gate(&c, new).is_none());
            self.candidate_count = if consistent {
                self.candidate_count + 1
            } else {
                1
            };
            self.candidate = Some(*new);
            if self.candidate_count >= self.config.reset_after {
                self.state = Some(*new);
                self.last_accept_s = time_s;
                self.candidate = None;
                self.candidate_count = 0;
                return FilterStatus::Reset;
            }
            return rejected;
        }
        self.candidate = None;
        self.candidate_count = 0;
        let dt = time_s - self.last_accept_s;
        let a = if self.config.time_constant_s > 0.0 {
            -(-dt / self.config.time_constant_s).exp_m1()
        } else {
            1.0
        };
        let n = state.normal + (new.normal - state.normal) * a;
        let n_norm = n.norm();
        self.state = Some(SurfaceEstimate {
            contact_point_m: state.contact_point_m
                + (new.contact_point_m - state.contact_point_m) * a,
            normal: if n_norm > 0.0 { n / n_norm } else { new.normal },
            distance_m: state.distance_m + (new.distance_m - state.distance_m) * a,
            points_used: new.points_used,
            rms_residual_m: new.rms_residual_m,
            curvature: new.curvature,
        });
        self.last_accept_s = time_s;
        FilterStatus::Accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn est(normal: Vector3<f64>, distance_m: f64) -> SurfaceEstimate {
        SurfaceEstimate {
            contact_point_m: Vector3::new(0.0, 0.0, distance_m),
            normal: normal.normalize(),
            distance_m,
            points_used: 100,
            rms_residual_m: 0.001,
            curvature: 0.001,
        }
    }

    #[test]
    fn one_bad_frame_is_rejected_and_the_state_kept() {
        let mut f = SurfaceFilter::new(FilterConfig::default()).unwrap();
        let good = est(-Vector3::z(), 0.5);
        assert_eq!(f.update(0.0, Some(&good)), FilterStatus::Initialized);
        assert_eq!(f.update(0.2, Some(&good)), FilterStatus::Accepted);
        let tipped = est(Vector3::new(1.0, 0.0, -1.0), 0.5);
        assert!(
            matches!(f.update(0.4, Some(&tipped)), FilterStatus::RejectedAngle { angle_rad } if (angle_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-12)
        );
        let far = est(-Vector3::z(), 0.9);
        assert!(
            matches!(f.update(0.6, Some(&far)), FilterStatus::RejectedDistance { jump_m } if (jump_m - 0.4).abs() < 1e-12)
        );
        assert_eq!(f.update(0.8, None), FilterStatus::NoEstimate);
        assert_eq!(f.estimate(), Some(&good));
        assert_eq!(f.update(0.8, Some(&good)), FilterStatus::OutOfOrder);
    }

    #[test]
    fn a_persistent_change_restarts_the_filter() {
        let mut f = SurfaceFilter::new(FilterConfig::default()).unwrap();
        f.update(0.0, Some(&est(-Vector3::z(), 0.5)));
        let moved = est(-Vector3::z(), 0.8);
        assert!(matches!(
            f.update(0.2, Some(&moved)),
            FilterStatus::RejectedDistance { .. }
        ));
        assert!(matches!(
            f.update(0.4, Some(&moved)),
            FilterStatus::RejectedDistance { .. }
        ));
        assert_eq!(f.update(0.6, Some(&moved)), FilterStatus::Reset);
        assert_eq!(f.estimate(), Some(&moved));
    }

    #[test]
    fn inconsistent_junk_never_restarts_it() {
        let mut f = SurfaceFilter::new(FilterConfig::default()).unwrap();
        let good = est(-Vector3::z(), 0.5);
        f.update(0.0, Some(&good));
        for k in 1..20 {
            let junk = est(
                Vector3::new(if k % 2 == 0 { 1.0 } else { -1.0 }, 0.0, -0.5),
                0.5,
            );
            assert!(matches!(
                f.update(0.2 * k as f64, Some(&junk)),
                FilterStatus::RejectedAngle { .. }
            ));
            // Keep the state alive.
            if k % 4 == 0 {
                assert_eq!(
                    f.update(0.2 * k as f64 + 0.1, Some(&good)),
                    FilterStatus::Accepted
                );
            }
        }
    }

    #[test]
    fn smoothing_follows_the_exact_first_order_gain_and_reduces_noise() {
        let cfg = FilterConfig::default();
        let mut f = SurfaceFilter::new(cfg).unwrap();
        f.update(0.0, Some(&est(-Vector3::z(), 0.5)));
        f.update(0.2, Some(&est(-Vector3::z(), 0.55)));
        let a = 1.0 - (-0.2f64 / cfg.time_constant_s).exp();
        assert!((f.estimate().unwrap().distance_m - (0.5 + a * 0.05)).abs() < 1e-12);
        // Alternating +-2 cm noise at 5 Hz comes out attenuated.
        let mut g = SurfaceFilter::new(cfg).unwrap();
        g.update(0.0, Some(&est(-Vector3::z(), 0.5)));
        let mut worst: f64 = 0.0;
        for k in 1..50 {
            let d = 0.5 + if k % 2 == 0 { 0.02 } else { -0.02 };
            assert_eq!(
                g.update(0.2 * k as f64, Some(&est(-Vector3::z(), d))),
                FilterStatus::Accepted
            );
            if k > 10 {
                worst = worst.max((g.estimate().unwrap().distance_m - 0.5).abs());
            }
        }
        assert!(worst < 0.02 * 0.5, "{worst}");
    }

    #[test]
    fn a_stale_state_is_dropped() {
        let mut f = SurfaceFilter::new(FilterConfig::default()).unwrap();
        f.update(0.0, Some(&est(-Vector3::z(), 0.5)));
        assert_eq!(f.update(1.5, None), FilterStatus::NoEstimate);
        assert!(f.estimate().is_none());
        assert_eq!(
            f.update(1.7, Some(&est(Vector3::x(), 2.0))),
            FilterStatus::Initialized
        );
    }

    #[test]
    fn bad_settings_are_named() {
        let cfg = FilterConfig {
            max_distance_jump_m: -1.0,
            ..FilterConfig::default()
        };
        assert!(matches!(
            SurfaceFilter::new(cfg),
            Err(ConfigError::OutOfRange {
                field: "max_distance_jump_m",
                ..
            })
        ));
    }
}
