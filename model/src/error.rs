//! The error type of the model crate.

use alloc::string::String;

/// What is wrong with a vehicle description or an input to a model function.
///
/// Every variant names the offending field with its path in the configuration
/// (for example `arms[2].rotors[1].speed_max_rad_s`), so a user can fix the file directly.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The TOML text could not be parsed (syntax error, unknown key, wrong type).
    #[error("vehicle config: {message}")]
    Parse {
        /// The parser's message, which names the line and the key.
        message: String,
    },
    /// A number is NaN or infinite.
    #[error("{field}: must be finite")]
    NonFinite {
        /// Path of the field.
        field: String,
    },
    /// A quantity that must be strictly positive is not.
    #[error("{field}: must be > 0, got {value}")]
    NonPositive {
        /// Path of the field.
        field: String,
        /// The value found.
        value: f64,
    },
    /// A quantity that must be non-negative is negative.
    #[error("{field}: must be >= 0, got {value}")]
    Negative {
        /// Path of the field.
        field: String,
        /// The value found.
        value: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("{field}: must be symmetric (largest asymmetry {asymmetry})")]
    NotSymmetric {
        /// Path of the field.
        field: String,
        /// Largest `|m_ij - m_ji|`.
        asymmetry: f64,
    },
    /// A matrix that must be positive definite is not.
    #[error("{field}: must be positive definite (smallest eigenvalue {min_eigenvalue})")]
    NotPositiveDefinite {
        /// Path of the field.
        field: String,
        /// Smallest eigenvalue found.
        min_eigenvalue: f64,
    },
    /// Principal moments of inertia that no mass distribution can have.
    #[error(
        "{field}: principal moments {moments:?} violate the triangle inequality (each must be at most the sum of the other two)"
    )]
    NotPhysical {
        /// Path of the field.
        field: String,
        /// The principal moments, kg m^2.
        moments: [f64; 3],
    },
    /// A direction that must be a unit vector has another length.
    #[error("{field}: must be a unit vector, got length {norm}")]
    NotUnit {
        /// Path of the field.
        field: String,
        /// The vector's length.
        norm: f64,
    },
    /// A vector that must be non-zero is zero.
    #[error("{field}: must not be zero")]
    ZeroVector {
        /// Path of the field.
        field: String,
    },
    /// Two axes that must be perpendicular are not.
    #[error("{field}: must be perpendicular to {other} (dot product {dot})")]
    NotPerpendicular {
        /// Path of the field.
        field: String,
        /// Path of the other axis.
        other: String,
        /// Their dot product.
        dot: f64,
    },
    /// A lower bound exceeds its upper bound.
    #[error("{field}: minimum {min} exceeds maximum {max}")]
    InvalidRange {
        /// Path of the pair of fields.
        field: String,
        /// The lower bound.
        min: f64,
        /// The upper bound.
        max: f64,
    },
    /// A value outside the interval it must lie in.
    #[error("{field}: must lie in [{min}, {max}], got {value}")]
    OutOfRange {
        /// Path of the field.
        field: String,
        /// The value found.
        value: f64,
        /// Lowest allowed value.
        min: f64,
        /// Highest allowed value.
        max: f64,
    },
    /// A sign field that must be +1 or -1.
    #[error("{field}: must be +1 or -1, got {value}")]
    InvalidSign {
        /// Path of the field.
        field: String,
        /// The value found.
        value: f64,
    },
    /// The vehicle has no arm.
    #[error("arms: the vehicle needs at least one arm")]
    NoArms,
    /// An arm has no rotor.
    #[error("arms[{arm}].rotors: an arm needs at least one rotor")]
    NoRotors {
        /// Index of the arm.
        arm: usize,
    },
    /// A slice argument has the wrong length.
    #[error("{field}: expected {expected} values, got {got}")]
    LengthMismatch {
        /// Name of the argument.
        field: String,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
}
