//! # omav-allocation
//!
//! Control allocation for tilt-rotor vehicles: a desired body wrench to rotor speeds and tilt
//! angles. **Not implemented yet**: this crate is a placeholder that the allocation issue
//! fills. It exports nothing.

#![no_std]
