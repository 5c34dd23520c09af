//! Runs the closed-loop benchmark scenario once (the `closed_loop_10s_no_camera` case of
//! `benches/benches/sim.rs`: approach, press on a wall, slide along it, `realtime`
//! allocator, no camera), for deterministic profiling with callgrind:
//!
//! ```text
//! cargo build --release -p omav-sim --example bench_scenario
//! valgrind --tool=callgrind target/release/examples/bench_scenario [free|camera]
//! ```
//!
//! With the argument `free` it runs the same motion without the wall (free flight), with
//! `camera` the ToF camera at 5 Hz is on (`closed_loop_10s_camera_5hz`). It prints a few
//! metrics and a fingerprint of the whole log, so a change that alters the physics shows.

// A command-line program: its report goes to stdout.
#![allow(clippy::print_stdout)]

use std::path::Path;

use omav_sim::runner::{RunOptions, run};
use omav_sim::scenario::Scenario;

/// The benchmark's scenario (shared with `benches/benches/sim.rs`).
const BASE: &str = include_str!("bench-wall-slide.toml");

/// The wall of [`BASE`]: removed for free flight.
const WALL: &str = "[[surfaces]]\nshape = { kind = \"wall\", point_m = [1.0, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }\n";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let arg = std::env::args().nth(1).unwrap_or_default();
    let free = arg == "free";
    let text = match arg.as_str() {
        "free" => BASE.replace(WALL, ""),
        "camera" => format!("{BASE}\n[camera]\nenabled = true\n"),
        "" => BASE.to_string(),
        other => return Err(format!("unknown variant {other:?}: free, camera or none").into()),
    };
    let scenario = Scenario::from_toml_str(&text, "bench")?;
    if free && !scenario.surfaces.is_empty() {
        return Err("the free-flight variant still has a surface".into());
    }
    let result = run(&scenario, Path::new("."), &RunOptions::default())?;
    // A fingerprint of the whole log: equal runs print equal numbers, so a change that
    // alters the physics (beyond the last bits) shows.
    let mut fingerprint = 0.0;
    for name in result.log.names() {
        if let Some(c) = result.log.column(name) {
            fingerprint += c.iter().filter(|x| x.is_finite()).sum::<f64>();
        }
    }
    let x = result
        .log
        .column("true_y_m")
        .and_then(|c| c.last().copied());
    println!(
        "max_contact_force_n {} max_substeps {} final_y_m {:?} fingerprint {fingerprint:.16e} wall {:.4} s",
        result.metrics["max_contact_force_n"],
        result.metrics["max_substeps"],
        x,
        result.wall_time_s
    );
    Ok(())
}
