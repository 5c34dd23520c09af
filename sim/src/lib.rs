//! # omav-sim
//!
//! The rigid-body simulation (plant, actuators, contact, sensors, ToF camera) and the `omav`
//! command-line program. **The simulation engine is not implemented yet**: the simulation issue
//! fills this library. Today the crate carries the `omav` binary, whose `vehicle` subcommand
//! works; subcommands that are not built yet say so and exit with status 2.

pub mod actuators;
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
