//! The error type of the allocation crate.

use alloc::string::String;

/// What is wrong with a vehicle, a setting or a run-time request to an allocator.
///
/// Returned by construction and reconfiguration only: the per-tick
/// [`crate::Allocator::allocate`] never fails, it reports a [`crate::Status`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AllocError {
    /// The vehicle description failed [`omav_model::Vehicle::validate`].
    #[error("invalid vehicle: {0}")]
    Vehicle(#[from] omav_model::ModelError),
    /// A setting is NaN, infinite or out of its range.
    #[error("allocator setting {field}: {reason}, got {value}")]
    InvalidSetting {
        /// Name of the setting.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
        /// The value found.
        value: f64,
    },
    /// The `realtime` strategy's dual needs `lambda > 0` (`allocation.regularization`).
    #[error("allocation.regularization must be > 0 for strategy {strategy}, got {value}")]
    NeedsRegularization {
        /// The strategy that needs it.
        strategy: &'static str,
        /// The value found.
        value: f64,
    },
    /// The groups that are not failed cannot make every wrench direction (rank of `A` below 6)
    /// and `lambda = 0`, so the unconstrained problem has no unique solution.
    #[error("the effectiveness matrix is rank deficient and regularization is 0")]
    RankDeficient,
    /// A group index is out of range.
    #[error("group index {index} out of range (vehicle has {count} groups)")]
    GroupOutOfRange {
        /// The index given.
        index: usize,
        /// Number of groups.
        count: usize,
    },
    /// A rotor index is out of range for its group.
    #[error("rotor index {rotor} out of range for group {group} ({count} rotors)")]
    RotorOutOfRange {
        /// Group index.
        group: usize,
        /// Rotor index within the group.
        rotor: usize,
        /// Number of rotors in the group.
        count: usize,
    },
    /// A slice has the wrong length.
    #[error("{field}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// Name of the argument.
        field: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A tilt given to [`crate::Allocator::reset`] is non-finite or outside its range.
    #[error("tilt of group {group}: {value} rad is outside [{min}, {max}] or not finite")]
    TiltOutOfRange {
        /// Group index.
        group: usize,
        /// Value given, rad.
        value: f64,
        /// Lowest tilt, rad.
        min: f64,
        /// Highest tilt, rad.
        max: f64,
    },
    /// An unknown strategy name.
    #[error("unknown allocation strategy {name:?} (known: pinv, clarabel, osqp, realtime)")]
    UnknownStrategy {
        /// The name given.
        name: String,
    },
    /// The strategy exists but this build lacks its cargo feature.
    #[error("strategy {name} needs the cargo feature {feature} of omav-allocation")]
    FeatureDisabled {
        /// Strategy name.
        name: &'static str,
        /// The feature to enable.
        feature: &'static str,
    },
    /// A solver back end refused the problem at setup or update.
    #[error("solver back end {backend}: {message}")]
    Backend {
        /// Back end name.
        backend: &'static str,
        /// Its message.
        message: String,
    },
}
