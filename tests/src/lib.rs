//! Cross-crate tests of omav live in `tests/`; this library holds nothing yet. Tests of the
//! `omav` binary's contracts live in `sim/tests/`, where Cargo provides the binary's path.
