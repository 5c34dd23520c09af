//! Real-time factor of the closed-loop simulation: simulated seconds per wall second of the
//! whole stack (impedance, estimator, `realtime` allocation, actuators, RK4 plant, contact),
//! without and with the ToF camera at 5 Hz. Each iteration simulates 10 s: an approach, a
//! press on a wall and a slide along it (friction on), or the same motion in free flight; the
//! real-time factor is 10 s divided by the time criterion reports.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use omav_sim::runner::{RunOptions, run};
use omav_sim::scenario::Scenario;

/// The scenario, shared with `sim/examples/bench_scenario.rs` (its callgrind twin).
const BASE: &str = include_str!("../../sim/examples/bench-wall-slide.toml");

fn closed_loop(c: &mut Criterion) {
    let plain = Scenario::from_toml_str(BASE, "bench").unwrap();
    // The same 10 s without the wall: a free-flight move, no contact queries that hit.
    let free = Scenario::from_toml_str(
        &BASE.replace(
            "[[surfaces]]\nshape = { kind = \"wall\", point_m = [1.0, 0.0, 0.0], normal = [-1.0, 0.0, 0.0] }\n",
            "",
        ),
        "bench",
    )
    .unwrap();
    assert!(free.surfaces.is_empty());
    let with_camera =
        Scenario::from_toml_str(&format!("{BASE}\n[camera]\nenabled = true\n"), "bench").unwrap();
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    g.bench_function("closed_loop_10s_no_camera", |b| {
        b.iter(|| run(&plain, Path::new("."), &RunOptions::default()).unwrap())
    });
    g.bench_function("closed_loop_10s_free_flight", |b| {
        b.iter(|| run(&free, Path::new("."), &RunOptions::default()).unwrap())
    });
    g.bench_function("closed_loop_10s_camera_5hz", |b| {
        b.iter(|| run(&with_camera, Path::new("."), &RunOptions::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
