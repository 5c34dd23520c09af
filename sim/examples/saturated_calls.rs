//! Replays `omav bench`'s saturated sequence (random wrenches far outside the attainable set,
//! forces up to 150 N, torques up to 15 N m, independent calls) through the `realtime`
//! allocator on the paper's vehicle, for deterministic profiling with callgrind:
//!
//! ```text
//! cargo build --release -p omav-sim --example saturated_calls
//! valgrind --tool=callgrind target/release/examples/saturated_calls 10000
//! ```
//!
//! The argument is the number of calls (default 40,000, the bench's; with 0 only the
//! sequences are built, whose instructions to subtract). It prints the calls' time
//! percentiles (noisy: use the bench for timing) and their total iterations (deterministic:
//! a change in the solver's path shows), how many calls end with 0, 1, 2, ... groups below
//! their thrust limit (off their discs' arcs) and how many take 0, 1, 2, ... iterations. A
//! second argument, a phase's name (`start`, `wrench_dual`, `primal`, `dual_active_set`,
//! `interior_point`; `-` for whole calls), runs that phase alone instead
//! (`Realtime::run_phase`), to profile it. A third, a vehicle TOML file (e.g.
//! `allocation/tests/vehicles/octo_tilt_rotor.toml`), replays the bench's saturated sequence
//! for that vehicle instead of the paper's.

// A command-line program: its report goes to stdout.
#![allow(clippy::print_stdout)]

use std::time::Instant;

use omav_allocation::{Allocator, AllocatorSettings, Phase, Realtime};
use omav_model::Vehicle;
use omav_sim::bench_sequences::sequences;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let calls: usize = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => 40_000,
    };
    let phase = match std::env::args().nth(2).filter(|name| name != "-") {
        Some(name) => Some(
            Phase::ALL
                .into_iter()
                .find(|p| p.name() == name)
                .ok_or_else(|| format!("unknown phase {name:?}"))?,
        ),
        None => None,
    };
    let v = match std::env::args().nth(3) {
        Some(path) => Vehicle::from_toml_str(&std::fs::read_to_string(path)?)?,
        None => Vehicle::bodie2019(),
    };
    // The bench's sequences at its length, so the saturated one is the same calls.
    let saturated = sequences(&v, 40_000.max(calls)).swap_remove(2);
    let settings = AllocatorSettings {
        dt_s: saturated.dt_s,
        ..AllocatorSettings::default()
    };
    let mut rt = Realtime::new(&v, &settings)?;
    let mut out = rt.new_output();
    let mut times = Vec::with_capacity(calls);
    let mut iterations = 0u64;
    // Calls by how many groups end below their thrust limit (off their discs' arcs).
    // (Squared, less a relative 2e-9: a group on its arc sits at the limit to rounding.)
    let limits: Vec<f64> = v
        .arms
        .iter()
        .map(|a| (a.thrust_max_n() * (1.0 - 1e-9)).powi(2))
        .collect();
    let mut below = vec![0usize; limits.len() + 1];
    // Calls by their iteration count (the last entry: that many or more).
    let mut by_iterations = [0usize; 16];
    for w in saturated.wrenches.iter().take(calls) {
        let t0 = Instant::now();
        let steps = match phase {
            Some(p) => rt.run_phase(p, w, &mut out).ok_or("a rejected wrench")?,
            None => rt.allocate(w, &mut out).iterations,
        };
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        iterations += u64::from(steps);
        by_iterations[(steps as usize).min(by_iterations.len() - 1)] += 1;
        let x = &out.group_forces_n;
        let k = (0..limits.len())
            .filter(|&i| x[2 * i] * x[2 * i] + x[2 * i + 1] * x[2 * i + 1] < limits[i])
            .count();
        below[k] += 1;
    }
    if times.is_empty() {
        println!("0 calls (the sequences' setup alone)");
        return Ok(());
    }
    times.sort_by(f64::total_cmp);
    let q = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
    println!(
        "{calls} calls: p50 {:.3} us, p97 {:.3} us, p99 {:.3} us; {iterations} iterations",
        q(0.5),
        q(0.97),
        q(0.99)
    );
    println!("calls by groups below their thrust limit at the end (0, 1, ...): {below:?}");
    println!("calls by iterations (0, 1, ..., 15 or more): {by_iterations:?}");
    Ok(())
}
