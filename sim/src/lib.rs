//! # omav-sim
//!
//! A rigid-body simulation of an omnidirectional aerial manipulator in contact with its
//! environment, and the `omav` command-line program. It reproduces the experiments of Bodie et
//! al. (RSS 2019) and runs user-written contact tests with force limits. No other crate depends
//! on it; it depends on every controller crate, whose closed loop it runs.
//!
//! ## Models
//! - **Plant** ([`plant`]): eq. (1) as a 6-DoF rigid body, `m v' = f_W - m g e3`,
//!   `J w' = t_b - w x J w`, `q' = 1/2 q (0, w)`, integrated by RK4 at the physics rate
//!   (1 kHz by default), with an optional mass error and centre-of-mass offset.
//! - **Actuators** ([`actuators`]): first-order rotor lags with separate up and down time
//!   constants (exact discretization), speed limits, rate-limited servo lags; the plant feels the
//!   forward model of the actual speeds and tilts. Injectable faults.
//! - **Contact** ([`environment`]): the tool tip sphere against the surfaces (walls by their
//!   exact plane distance, boxes and meshes through parry3d), normal force
//!   `max(0, k delta + c delta')` (it cannot pull), friction `-mu f_n tanh(|v_t|/v_s) v_t/|v_t|`;
//!   sub-steps while in contact to the stable RK4 step
//!   `min(0.5 / sqrt(k / m_eff), 2 m_eff / (c + mu f_n / v_s))`, `m_eff` the tool tip's effective
//!   mass.
//! - **Disturbances** ([`disturbance`]): rope pulls at the tool tip, wind with Gauss-Markov
//!   gusts.
//! - **Sensors** ([`sensors`], [`camera`]): external or on-board state estimation (latency,
//!   white noise, random-walk drift), a wall force sensor, a ray-cast ToF camera with range
//!   noise, dropouts and flying pixels.
//!
//! ## Running experiments
//! [`scenario::Scenario`] is the TOML description of a run; [`runner::run`] closes the loop
//! (planner or waypoints -> impedance -> allocation -> actuators -> plant) and returns the
//! metrics, assertions and log; [`builtin`] holds the paper's experiments.
//!
//! ```
//! use omav_sim::builtin::builtin;
//! use omav_sim::runner::{RunOptions, run};
//!
//! let scenario = builtin("rope-pull-5").unwrap();
//! let short = RunOptions { duration_s: Some(2.0), ..RunOptions::default() };
//! let result = run(&scenario, std::path::Path::new("."), &short).unwrap();
//! assert_eq!(result.metrics["non_finite"], false);
//! assert!(result.metrics["max_group_thrust_n"].as_f64().unwrap() <= 20.0 + 1e-9);
//! ```
//!
//! ## Limits
//! The tool tip is the only contact point (the body and propellers do not collide); rotors
//! produce thrust without aerodynamic interference, ground or wall effect; the ToF camera is
//! a pinhole without multipath; estimation noise is white plus drift, not a filter's dynamics.

pub mod actuators;
pub mod bench_sequences;
pub mod builtin;
pub mod camera;
pub mod disturbance;
pub mod environment;
#[cfg(feature = "plots")]
pub mod figures;
pub mod log;
pub mod metrics;
pub mod plant;
#[cfg(feature = "plots")]
pub mod plots;
pub mod rng;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod world;
