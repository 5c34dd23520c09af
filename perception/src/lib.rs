//! # omav-perception
//!
//! Surface normal and distance from time-of-flight point clouds. **Not implemented yet**: this
//! crate is a placeholder that the perception issue fills. It exports nothing.
