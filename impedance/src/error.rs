//! The error type of the impedance crate (construction and configuration only: the per-tick
//! calls never fail, they report a status instead).

use alloc::string::String;
use omav_model::ModelError;

/// The preset names, in Table III order, for error messages.
pub(crate) const PRESET_NAMES: &str = "rope-pull-1, rope-pull-2, rope-pull-3, rope-pull-4, \
     rope-pull-5, push-and-slide, tof-servoing, contact-ndt, force-eval-1, force-eval-2";

/// What is wrong with an impedance or estimator configuration.
///
/// Every variant names the offending field with its path in the configuration (for example
/// `gains.damping_ratio[3]`), so a user can fix the file directly.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ImpedanceError {
    /// No Table III preset has this name.
    #[error("unknown impedance preset `{name}` (known presets: {known})", known = PRESET_NAMES)]
    UnknownPreset {
        /// The name asked for.
        name: String,
    },
    /// A number is NaN or infinite.
    #[error("{field}: must be finite, got {value}")]
    NonFinite {
        /// Path of the field.
        field: String,
        /// The value found.
        value: f64,
    },
    /// A quantity that must be strictly positive is not.
    #[error("{field}: must be > 0, got {value}")]
    NonPositive {
        /// Path of the field.
        field: String,
        /// The value found.
        value: f64,
    },
    /// The configuration's tool angle differs from the vehicle's, so the tool frame the
    /// impedance is expressed in would not be the tool the vehicle carries.
    #[error(
        "phi_t_rad: the impedance config says {config_rad} rad but the vehicle's tool.phi_t_rad \
         is {vehicle_rad} rad (call ImpedanceConfig::apply_tool_angle on the vehicle first)"
    )]
    ToolAngleMismatch {
        /// `phi_t` of the impedance configuration, rad.
        config_rad: f64,
        /// `phi_t` of the vehicle, rad.
        vehicle_rad: f64,
    },
    /// A gain matrix built from the configuration is not positive definite (possible only for
    /// raw gains mixed with strongly non-diagonal tool-frame inertia).
    #[error("{field}: the resulting matrix is not positive definite")]
    NotPositiveDefinite {
        /// Which matrix.
        field: String,
    },
    /// The TOML text could not be parsed (syntax error, unknown key, wrong type).
    #[error("impedance config: {message}")]
    Parse {
        /// The parser's message, which names the line and the key.
        message: String,
    },
    /// The vehicle failed its own validation.
    #[error("vehicle: {0}")]
    Vehicle(#[from] ModelError),
}
