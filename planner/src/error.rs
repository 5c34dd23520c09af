//! Errors of the planner: configuration and per-tick input problems.

use thiserror::Error;

/// Everything that can go wrong in the planner. Each variant names the bad field or value.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlannerError {
    /// A configuration value is NaN or infinite.
    #[error("config field `{field}` is not finite")]
    NonFinite {
        /// Dotted path of the field, e.g. `limits.velocity_max_m_s`.
        field: &'static str,
    },
    /// A configuration value must be strictly positive.
    #[error("config field `{field}` must be > 0, got {value}")]
    NotPositive {
        /// Dotted path of the field.
        field: &'static str,
        /// The value found.
        value: f64,
    },
    /// A configuration value lies outside its allowed range.
    #[error("config field `{field}` = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Dotted path of the field.
        field: &'static str,
        /// The value found.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// Two configuration values contradict each other.
    #[error("config: {message}")]
    Inconsistent {
        /// What contradicts what.
        message: &'static str,
    },
    /// The TOML text did not parse into a planner configuration.
    #[error("planner config TOML: {0}")]
    Toml(String),
    /// A per-tick input is NaN or infinite.
    #[error("input `{field}` is not finite")]
    NonFiniteInput {
        /// Name of the input.
        field: &'static str,
    },
    /// The tick time went backwards.
    #[error("time went backwards: {time_s} s after {previous_s} s")]
    TimeWentBackwards {
        /// Time of this tick, s.
        time_s: f64,
        /// Time of the previous tick, s.
        previous_s: f64,
    },
    /// A coverage patch would need more points than the configured capacity.
    #[error("coverage patch needs {needed} points, more than `coverage.max_points` = {max}")]
    TooManyCoveragePoints {
        /// Points the raster needs.
        needed: usize,
        /// The configured capacity.
        max: usize,
    },
}
