//! Cross-crate tests of omav live in `tests/` (the paper's experiments through the whole
//! stack, the closed loop with every allocation strategy); this library is empty. Tests of the
//! `omav` binary's contracts live in `sim/tests/`, where Cargo provides the binary's path.
