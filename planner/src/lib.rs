//! # omav-planner
//!
//! Surface-relative 6-DoF set points. **Not implemented yet**: this crate is a placeholder that
//! the planner issue fills. It exports nothing.
