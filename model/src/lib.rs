//! # omav-model
//!
//! The vehicle description and the physics every other omav crate shares: frames, SO(3) and
//! SE(3) helpers, the effectiveness matrix of a tilt-rotor vehicle and the rigid-body dynamics
//! of eq. (1) of Bodie et al., *An Omnidirectional Aerial Manipulation Platform for
//! Contact-Based Inspection* (RSS 2019). No solver, no I/O beyond optional TOML parsing.
//!
//! ## Frames and units
//! SI units everywhere (m, s, kg, N, N m, rad). World `W` has `z` up and gravity along `-z_W`;
//! body `b` has its origin at the centre of mass and principal axes; tool `t` and ToF camera `c`
//! are fixed to the body. `R_ab` maps coordinates in `b` to `a`. See [`so3`] for the rotation
//! conventions and quaternion component orders.
//!
//! ## Rigid-body dynamics, eq. (1)
//! ```text
//! M v' + C(v) v + g(R) = tau_a + tau_e                                            (1)
//! ```
//! with `v = [v_b; w_b]` in the body frame; [`RigidBody`] gives `M`, `C(v)` and `g(R)`.
//!
//! ## Effectiveness of a tilt-rotor
//! Group `i` thrusts `f_i` along `d_i(a_i) = cos(a_i) z_i + sin(a_i) (e_i x z_i)`. With the
//! lateral/vertical split `x_i = f_i [sin a_i, cos a_i]` the body wrench is linear,
//! `w = A x` ([`Vehicle::effectiveness_matrix`]); [`Vehicle::body_wrench`] is the forward
//! model from rotor speeds and tilts. Limit: the split assumes the rotors of a group share
//! one speed (true of the allocator's commands); with unequal speeds inside a group the
//! drag torque differs from `A x` by the rotors' imbalance.
//!
//! ## Example
//! ```
//! use omav_model::Vehicle;
//!
//! let v = Vehicle::bodie2019();
//! v.validate().unwrap();
//! assert_eq!(v.group_count(), 6);
//! assert_eq!(v.rotor_count(), 12);
//! // 20 N per group (Table I), 120 N in all against a weight of 46.6 N.
//! assert!((v.arms[0].thrust_max_n() - 20.0).abs() < 1e-9);
//! assert!(v.hover_thrust_share() < 0.4);
//! let a = v.effectiveness_matrix();
//! assert_eq!((a.nrows(), a.ncols()), (6, 12));
//! ```
//!
//! ## `no_std`
//! With `default-features = false` the crate builds without `std` (it needs `alloc` for the
//! arm list); TOML parsing needs the `std` feature. Math goes through [`math`] (libm).

#![cfg_attr(not(test), no_std)]
#![cfg_attr(docsrs, feature(doc_auto_cfg))]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod dynamics;
pub mod error;
pub mod geometry;
pub mod math;
pub mod so3;
pub mod vehicle;

pub use dynamics::{RigidBody, Wrench};
pub use error::ModelError;
pub use geometry::Effectiveness;
pub use vehicle::{
    AllocationConfig, Arm, BODIE2019_TOML, Camera, MAX_CAMERA_PIXELS, Rotor, Tool, Vehicle,
};

/// Re-export of the linear algebra crate, so users name the same versions of its types.
pub use nalgebra;
