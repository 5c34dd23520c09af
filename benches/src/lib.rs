//! Criterion benchmarks of the omav hot paths live in `benches/`; run them with
//! `cargo bench -p omav-benches`. This library is empty.
