//! # omav-impedance
//!
//! The momentum-based external wrench estimator and the selective impedance controller of
//! Bodie et al., *An Omnidirectional Aerial Manipulation Platform for Contact-Based
//! Inspection* (RSS 2019), sections IV-B and IV-C, with the presets of its Table III.
//! Allocation-free, `no_std` (feature `std`, on by default, adds TOML loading), never NaN.
//!
//! ## The plant, eq. (1)
//! ```text
//! M v' + C(v) v + g(R) = tau_a + tau_e                                              (1)
//! ```
//! with `v = [v_b; w_b]` in the body frame, `M = blockdiag(m I, J)`,
//! `C(v) v = [m w x v_b; w x J w]`, `g(R) = [m g R^T e3; 0]` ([`omav_model::RigidBody`]).
//! The translational rows are `m R^T p'' + m g R^T e3 = f_a + f_e` for the world position `p`.
//!
//! ## External wrench estimator, eq. (2)-(3) ([`WrenchEstimator`])
//! ```text
//! tau_e^ = K_I ( M v - int (tau_a - C v - g + tau_e^) dt )                          (2)
//! tau_e^' = K_I (tau_e - tau_e^)                                                    (3)
//! ```
//! `K_I` diagonal (the paper: unity). Frames: the force part runs on the **world-frame**
//! linear momentum `m R v_b` (no Coriolis term, constant gravity), the torque part on the
//! **body-frame** angular momentum `J w` with the gyroscopic term `w x J w`; the output is the
//! body-frame wrench. Discretized exactly: per step,
//! `tau_e^_k = exp(-K_I dt) tau_e^_{k-1} + (1 - exp(-K_I dt)) y_k` with `y_k` the mean external
//! wrench over the step from the momentum balance, so a constant external wrench is tracked as
//! `1 - exp(-K_I t)` at any step size; the initial momentum is subtracted at start and reset.
//! Details in [`estimator`].
//!
//! ## Selective impedance, eq. (4)-(6) ([`ImpedanceController`])
//! The desired closed loop is
//! ```text
//! M_v v~' + D_v v~ + K_v x~ = tau_e                                                 (4)
//! ```
//! and substituting `v'` from (4) into (1) gives the paper's law
//! ```text
//! tau_a = (M M_v^-1 - I) tau_e^ - M M_v^-1 (D_v v~ + K_v x~) + C v + g              (5)
//! ```
//! With `M~_v = M^-1 M_v`, `D~_v = M~_v^-1 D_v`, `K~_v = M~_v^-1 K_v` and the multipliers
//! rotated into the tool frame by `R = blockdiag(R_bt, R_bt)`:
//! ```text
//! tau_a = (R^T M~_v^-1 R - I) tau_e^ - D~_v v~ - K~_v x~ + C v + g                  (6)
//! ```
//!
//! (The paper prints `I_3` in (5)-(6); it is the 6 x 6 identity.)
//!
//! **Feed-forward.** Eq. (4) as printed uses `v'`, not `v~'`: it regulates to a fixed set point
//! and, on a moving one, the PD alone must produce the trajectory's acceleration, which lags.
//! Writing (4) on the tracking error, `M_v (a - a_d) + D_v v~ + K_v x~ = tau_e`, with
//! `a = [R^T p''; w']` and `a_d = [R^T p_d''; alpha_d]`,
//! `alpha_d = d/dt (R^T R_d w_d) = R^T R_d w_d' - w x (R^T R_d w_d)`, and eq. (1) in the
//! same terms, `M a + [0; w x J w] + g = tau_a + tau_e` (the `m w x v_b` of `C v` is the
//! difference between `v_b'` and `R^T p''`), solving for `tau_a` adds `M a_d`:
//! ```text
//! tau_a = M a_d + [0; w x J w] + g + (Lambda_b^-1 - I) tau_e^ - K~_b x~ - D~_b v~
//! ```
//! where `Lambda_b = R M~_v R^T` is the body-frame multiplier matrix and `K~_b = R K~ R^T`,
//! `D~_b = R D~ R^T`. This is eq. (6) plus `M a_d` (and with `M v_d' + C v = M a_d +
//! [0; w x J w]` for `v_d' = a_d - [w x v_b; 0]`). With a perfect estimate the closed loop is
//! `Lambda_b M (a - a_d) + Lambda_b D~_b v~ + Lambda_b K~_b x~ = tau_e`: eq. (4) with
//! `M_v = Lambda_b M`, `D_v = Lambda_b D~`, `K_v = Lambda_b K~`.
//!
//! **Errors.** `x~ = [R^T (p - p_d); log(R_d^T R)]` and
//! `v~ = [v_b - R^T p_d'; w - R^T R_d w_d]`, body frame of the actual attitude. The attitude
//! error is the log map by default; [`AttitudeErrorKind::Vee`] selects
//! `vee(R_d^T R - R^T R_d) / 2 = sin(theta) axis`, which loses stiffness past 90 deg and
//! vanishes at 180 deg.
//!
//! **Rotation.** The paper writes `R^T M~_v^-1 R` with `R = blockdiag(R_bt, R_bt)`; a matrix
//! diagonal in the tool frame is `R_bt Lambda R_bt^T` in the body frame, which is what is
//! implemented (the two agree at `phi_t` = 90 deg; at 30 deg only the latter is compliant
//! along `z_t`). Stiffness and damping are rotated the same way.
//!
//! **Gains.** Per axis of the multiplier frame, raw or as natural frequency and damping ratio
//! ([`GainConfig`]). Because `K~` and `D~` are normalized by the multipliers, the free-flight
//! PD does not depend on them, and along an axis with multiplier `lambda` the response to an
//! external force keeps the natural frequency but has static compliance `1 / (lambda k)`:
//! `lambda < 1` yields (the deviation follows the stiffness, amplified), `lambda > 1` rejects.
//!
//! ## Presets ([`Preset`])
//! The ten rows of Table III by name, `phi_t` and multipliers exactly as printed. The
//! rope-pull rows are read in the body frame, the contact rows in the tool frame; see
//! [`preset`] for why.
//!
//! ## Example: one tick of estimator and controller
//! ```
//! use omav_impedance::{BodyState, ImpedanceConfig, ImpedanceController, Setpoint, WrenchEstimator};
//! use omav_model::{Vehicle, Wrench};
//! use omav_model::nalgebra::{Matrix3, Vector3};
//!
//! let config = ImpedanceConfig::preset("rope-pull-1").unwrap();
//! let mut vehicle = Vehicle::bodie2019();
//! config.apply_tool_angle(&mut vehicle);
//! let mut estimator = WrenchEstimator::from_vehicle(&vehicle, &config.estimator).unwrap();
//! let mut controller = ImpedanceController::new(&vehicle, &config).unwrap();
//! let state = BodyState::at_rest(Vector3::new(0.0, 0.0, 1.0), Matrix3::identity());
//! let setpoint = Setpoint::hold(state.position_m, Matrix3::identity());
//! let mut tau_a = controller.last_wrench(); // the wrench that acted over the last step
//! for _ in 0..3 {
//!     let est = estimator.update(0.004, &state.attitude, &state.velocity(), &tau_a);
//!     let out = controller.update(&state, &setpoint, &est.wrench);
//!     tau_a = out.wrench; // send to the allocator
//! }
//! assert!((tau_a.force.z - vehicle.weight_n()).abs() < 1e-9);
//! ```
//!
//! ## Limits (honest notes)
//! - The estimator cannot tell contact from model error: a wrong mass, centre of mass or
//!   thrust model shows up as external wrench (the paper sees this too), and wall or ground
//!   effect is "external". With `K_I` = 1/s it lags a step by a 1 s time constant.
//! - Multipliers below 1 feed the estimate back with gain `1/lambda - 1` (9 at 0.1): sensor
//!   noise in the velocity is amplified into the wrench; against a stiff surface the lag of
//!   the estimator and the allocator limits how low `lambda` can go stably. Nothing here
//!   checks that; the simulation must.
//! - `M_v = Lambda_b M` is the realized apparent inertia. It equals the paper's `M M~_v` (and
//!   is symmetric) when `Lambda_b` commutes with `M`: always for translation, and for rotation
//!   when the rotational multipliers are equal or the multiplier axes are principal axes of
//!   `J` (true of every Table III preset on the default vehicle). Otherwise the rotational
//!   apparent inertia is not symmetric.
//! - Natural-frequency gains are exact per axis only where the system inertia is diagonal in
//!   the multiplier frame (always for translation; see [`GainConfig`]).
//! - The closed loop is eq. (4) exactly for translation and for rotation about a fixed axis;
//!   for general large rotations the attitude error's kinematics (`log` is not linear) make it
//!   eq. (4) to first order.
//! - No saturation handling: the allocator reports what it could not produce; feeding its
//!   achieved wrench to the estimator keeps the estimate honest under saturation.

#![cfg_attr(not(feature = "std"), no_std)]

extern crate alloc;

pub mod config;
pub mod controller;
pub mod error;
pub mod estimator;
pub mod preset;

pub use config::{
    AttitudeErrorKind, EstimatorConfig, GainConfig, ImpedanceConfig, MultiplierFrame,
};
pub use controller::{BodyState, ControlOutput, ControlStatus, ImpedanceController, Setpoint};
pub use error::ImpedanceError;
pub use estimator::{EstimatorOutput, EstimatorStatus, WrenchEstimator};
pub use preset::Preset;
