//! # omav-impedance
//!
//! Momentum-based external wrench estimator (eq. (2)-(3)) and selective impedance controller
//! (eq. (4)-(6)). **Not implemented yet**: this crate is a placeholder that the impedance issue
//! fills. It exports nothing.

#![no_std]
