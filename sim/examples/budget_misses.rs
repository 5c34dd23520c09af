//! Counts the calls `realtime` does not certify within its work budget, on the random calls of
//! the allocation crate's agreement test (`realtime_matches_clarabel_everywhere`): a wrench
//! direction uniform in the cube, force scale 5, 30, 100 or 1000 N around hover (torques a
//! tenth of it, N m), previous tilts uniform in [-3, 3] rad (clipped to each group's range),
//! and `dt` 0, 4 ms or 50 ms, on the paper's vehicle or one from a file. For each call that
//! ends otherwise than `Solved` or `Saturated` it prints its status, the work it used, its
//! signed objective gap against Clarabel on the same call, its constraint violation and its
//! wrench error beside Clarabel's (the largest component of the unallocated wrench).
//!
//! ```text
//! cargo run --release -p omav-sim --example budget_misses -- 2000000 [budget] [vehicle.toml|-] [seed] [call]
//! ```
//!
//! The first argument is the number of calls (default 200,000), the second a work budget in
//! units (default 0: the allocator's own, `Realtime::work_budget`), the third a vehicle file
//! (default `-`, the paper's vehicle; e.g. `allocation/tests/vehicles/octo_tilt_rotor.toml`),
//! the fourth the random seed (default 11590119, the agreement test's distribution under one
//! fixed seed). Deterministic: the same arguments give the same calls. A fifth argument, a
//! call's index (as the report prints it), solves that call alone and prints its wrench,
//! previous tilts and `dt` (the three inputs a test needs to replay it), its report line
//! whatever its status, and both strategies' group forces (`[lateral, vertical]` per group, N);
//! every call starts from `reset`, so it is the same call as in the whole run.

// A command-line program: its report goes to stdout.
#![allow(clippy::print_stdout)]

use omav_allocation::{Allocator, AllocatorSettings, Status, Strategy};
use omav_model::Vehicle;
use omav_sim::rng::Rng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let calls: usize = args.next().map_or(Ok(200_000), |a| a.parse())?;
    let budget: u32 = args.next().map_or(Ok(0), |a| a.parse())?;
    let v = match args.next().as_deref() {
        Some("-") | None => Vehicle::bodie2019(),
        Some(path) => Vehicle::from_toml_str(&std::fs::read_to_string(path)?)?,
    };
    let seed: u64 = args.next().map_or(Ok(0x00b0_d9e7), |a| a.parse())?;
    let shown: Option<usize> = args.next().map(|a| a.parse()).transpose()?;
    // The weight to 0.1 N, as the agreement test writes the paper's vehicle's (46.6 N).
    let hover_n = (v.weight_n() * 10.0).round() / 10.0;
    let dts = [0.0, 0.004, 0.05];
    let settings = |dt_s: f64, work_budget: u32| AllocatorSettings {
        dt_s,
        work_budget,
        ..AllocatorSettings::default()
    };
    let mut allocators = dts
        .iter()
        .map(|&dt| Strategy::Realtime.build(&v, &settings(dt, budget)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut references = dts
        .iter()
        .map(|&dt| Strategy::Clarabel.build(&v, &settings(dt, 0)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = allocators[0].new_output();
    let mut out_ref = references[0].new_output();
    let mut rng = Rng::new(seed);
    let (mut missed, mut over_gap, mut iterations, mut most_units) = (0usize, 0usize, 0u64, 0u32);
    let mut worst_gap = f64::NEG_INFINITY;
    let mut ran = 0usize;
    for k in 0..calls {
        let dir: Vec<f64> = (0..6).map(|_| rng.uniform_in(-1.0, 1.0)).collect();
        let scale = [5.0, 30.0, 100.0, 1000.0][(rng.next_u64() % 4) as usize];
        let tilts: Vec<f64> = v
            .arms
            .iter()
            .map(|a| {
                rng.uniform_in(-3.0, 3.0)
                    .clamp(a.tilt_min_rad, a.tilt_max_rad)
            })
            .collect();
        let d = (rng.next_u64() % 3) as usize;
        let w = [
            dir[0] * scale,
            dir[1] * scale,
            hover_n + dir[2] * scale,
            0.1 * dir[3] * scale,
            0.1 * dir[4] * scale,
            0.1 * dir[5] * scale,
        ];
        if shown.is_some_and(|c| c != k) {
            continue;
        }
        if shown.is_some() {
            println!(
                "call {k}: wrench {w:?}, previous tilts {tilts:?} rad, dt {} s",
                dts[d]
            );
        }
        ran += 1;
        let rt = &mut allocators[d];
        rt.reset(&tilts)?;
        let info = rt.allocate(&w, &mut out);
        iterations += u64::from(info.iterations);
        let units = rt.work_used().unwrap_or(0);
        most_units = most_units.max(units);
        if shown.is_none() && matches!(info.status, Status::Solved | Status::Saturated) {
            continue;
        }
        let certified = matches!(info.status, Status::Solved | Status::Saturated);
        missed += usize::from(!certified);
        let reference = &mut references[d];
        reference.reset(&tilts)?;
        let info_ref = reference.allocate(&w, &mut out_ref);
        let largest = |u: &[f64; 6]| u.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let (err, err_ref) = (
            largest(&info.unallocated_wrench),
            largest(&info_ref.unallocated_wrench),
        );
        let f = rt.problem().objective(&out.group_forces_n, &w);
        let f_ref = reference.problem().objective(&out_ref.group_forces_n, &w);
        let gap = (f - f_ref) / f_ref;
        if !certified {
            worst_gap = worst_gap.max(gap);
            over_gap += usize::from(gap > 1e-6);
        }
        let violation = rt.problem().constraint_violation(&out.group_forces_n);
        println!(
            "call {k}: {:?} after {} steps, {units} units, dt {} s, gap {gap:.3e}, violation \
             {violation:.1e} N, wrench error {err:.1e} (Clarabel's {err_ref:.1e}) N or N m",
            info.status, info.iterations, dts[d]
        );
        if shown.is_some() {
            println!("realtime forces {:?} N", out.group_forces_n);
            println!("clarabel forces {:?} N", out_ref.group_forces_n);
        }
    }
    println!(
        "{ran} calls: {missed} not certified ({over_gap} of them with a gap over 1e-6, the \
         largest {worst_gap:.3e}); {iterations} steps in all; the most units one call used \
         {most_units}"
    );
    Ok(())
}
