//! # omav-perception
//!
//! Surface normal and distance from time-of-flight point clouds (paper, section IV-D).
//! **Work in progress**: only the estimate type exists so far; readers and estimation are
//! being written by the perception issue.

#![warn(missing_docs)]

mod estimate;

pub use estimate::SurfaceEstimate;
