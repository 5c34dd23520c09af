//! `omav bench [--json]`: every allocation strategy through the `Allocator` trait on the same
//! seeded wrench sequences (smooth hover/trajectory with the tilt-rate limit, aggressive random,
//! saturated/infeasible), timed per call; optimality measured against Clarabel on the same
//! problem (same previous tilts).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use omav_allocation::{Allocator, AllocatorSettings, Status, Strategy};
use omav_model::Vehicle;
use omav_sim::bench_sequences::{Sequence, sequences};
use serde::Serialize;

/// Arguments of `omav bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Print `{"strategies":[...]}` instead of a table.
    #[arg(long)]
    json: bool,
    /// Solves per fast strategy (pinv, realtime), split over the three sequences.
    #[arg(long, default_value_t = 120_000)]
    solves: usize,
    /// Solves for the slow strategies (clarabel, osqp), split over the three sequences.
    #[arg(long, default_value_t = 6_000)]
    reference_solves: usize,
    /// Calls compared against Clarabel per strategy and sequence (every k-th call).
    #[arg(long, default_value_t = 2_000)]
    gap_samples: usize,
    /// Vehicle description in TOML (default: the embedded paper vehicle).
    #[arg(long)]
    config: Option<PathBuf>,
}

/// One strategy's row of the report (the JSON contract of DESIGN.md, plus `solves`).
#[derive(Debug, Serialize)]
pub struct Row {
    name: &'static str,
    solves: usize,
    p50_us: f64,
    p99_us: f64,
    p999_us: f64,
    max_us: f64,
    mean_iterations: f64,
    max_iterations: u32,
    active_share: f64,
    p50_active_us: f64,
    p99_active_us: f64,
    worst_objective_gap: f64,
    max_constraint_violation_n: f64,
    /// The hardest calls replayed: the slowest median time, us, over `REPLAY_CALLS` calls with
    /// the most iterations, each rerun `REPLAY_RUNS` times from the same previous tilts (a
    /// robust worst case: `max_us` also catches the scheduler).
    worst_case_us: f64,
    /// The iterations of that replayed call.
    worst_case_iterations: u32,
}

/// Calls with the most iterations kept for the worst-case replay, and the reruns of each.
const REPLAY_CALLS: usize = 8;
const REPLAY_RUNS: usize = 41;

/// One of the hardest calls: iterations, sequence, previous tilts, wrench.
struct Hard {
    iterations: u32,
    dt_s: f64,
    tilts: Vec<f64>,
    wrench: [f64; 6],
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Runs one strategy over the sequences: `solves` calls in all.
pub fn bench_strategy(
    v: &Vehicle,
    strategy: Strategy,
    seqs: &[Sequence],
    solves: usize,
    gap_samples: usize,
) -> Result<Row> {
    let per_seq = (solves / seqs.len()).max(1);
    let mut times = Vec::with_capacity(solves);
    let mut active_times = Vec::new();
    let mut iters_sum = 0u64;
    let mut iters_max = 0u32;
    let mut calls = 0usize;
    let mut worst_gap = f64::NEG_INFINITY;
    let mut worst_violation = 0.0_f64;
    let mut hardest: Vec<Hard> = Vec::with_capacity(REPLAY_CALLS + 1);
    for seq in seqs {
        let settings = AllocatorSettings {
            dt_s: seq.dt_s,
            ..AllocatorSettings::default()
        };
        let mut reference = Strategy::Clarabel.build(v, &settings)?;
        let mut ref_out = reference.new_output();
        let mut prev_tilts = vec![0.0; v.group_count()];
        let every = (per_seq / gap_samples.max(1)).max(1);
        // Warm up caches and branch predictors on a throw-away instance.
        let mut alloc = strategy.build(v, &settings)?;
        let mut out = alloc.new_output();
        for w in seq.wrenches.iter().take(200) {
            alloc.allocate(w, &mut out);
        }
        let mut alloc = strategy.build(v, &settings)?;
        for k in 0..per_seq {
            let w = &seq.wrenches[k % seq.wrenches.len()];
            let sample = k % every == 0;
            prev_tilts.copy_from_slice(alloc.problem().tilts_rad());
            let t0 = Instant::now();
            let info = alloc.allocate(w, &mut out);
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            if hardest.len() < REPLAY_CALLS
                || hardest
                    .last()
                    .is_some_and(|h| info.iterations > h.iterations)
            {
                hardest.push(Hard {
                    iterations: info.iterations,
                    dt_s: seq.dt_s,
                    tilts: prev_tilts.clone(),
                    wrench: *w,
                });
                hardest.sort_by_key(|h| core::cmp::Reverse(h.iterations));
                hardest.truncate(REPLAY_CALLS);
            }
            times.push(dt);
            if info.active {
                active_times.push(dt);
            }
            iters_sum += u64::from(info.iterations);
            iters_max = iters_max.max(info.iterations);
            calls += 1;
            if info.status == Status::InvalidInput {
                anyhow::bail!("{}: rejected a finite wrench", strategy.name());
            }
            worst_violation =
                worst_violation.max(alloc.problem().constraint_violation(&out.group_forces_n));
            if sample {
                // Clarabel on the same problem: same wrench, same previous tilts.
                reference.reset(&prev_tilts).context("reference reset")?;
                reference.allocate(w, &mut ref_out);
                let f_ref = reference.problem().objective(&ref_out.group_forces_n, w);
                let f = alloc.problem().objective(&out.group_forces_n, w);
                let gap = (f - f_ref) / f_ref.abs().max(1e-300);
                worst_gap = worst_gap.max(gap);
            }
        }
    }
    let (worst_case_us, worst_case_iterations) = replay(v, strategy, &hardest)?;
    times.sort_by(f64::total_cmp);
    active_times.sort_by(f64::total_cmp);
    Ok(Row {
        name: strategy.name(),
        solves: calls,
        p50_us: percentile(&times, 0.5),
        p99_us: percentile(&times, 0.99),
        p999_us: percentile(&times, 0.999),
        max_us: times.last().copied().unwrap_or(f64::NAN),
        mean_iterations: iters_sum as f64 / calls.max(1) as f64,
        max_iterations: iters_max,
        active_share: active_times.len() as f64 / calls.max(1) as f64,
        p50_active_us: percentile(&active_times, 0.5),
        p99_active_us: percentile(&active_times, 0.99),
        worst_objective_gap: worst_gap,
        max_constraint_violation_n: worst_violation,
        worst_case_us,
        worst_case_iterations,
    })
}

/// Reruns each hard call `REPLAY_RUNS` times on a fresh allocator reset to its previous
/// tilts; returns the slowest median, us, and that call's iterations.
fn replay(v: &Vehicle, strategy: Strategy, hardest: &[Hard]) -> Result<(f64, u32)> {
    let mut worst = (0.0, 0);
    for h in hardest {
        let settings = AllocatorSettings {
            dt_s: h.dt_s,
            ..AllocatorSettings::default()
        };
        let mut alloc = strategy.build(v, &settings)?;
        let mut out = alloc.new_output();
        let mut times = Vec::with_capacity(REPLAY_RUNS);
        let mut iterations = 0;
        for _ in 0..REPLAY_RUNS {
            alloc.reset(&h.tilts).context("replay reset")?;
            let t0 = Instant::now();
            let info = alloc.allocate(&h.wrench, &mut out);
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            iterations = info.iterations;
        }
        times.sort_by(f64::total_cmp);
        let median = times[REPLAY_RUNS / 2];
        if median > worst.0 {
            worst = (median, iterations);
        }
    }
    Ok(worst)
}

pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    let v = crate::load_vehicle(args.config.as_ref())?;
    let len = (args.solves.max(args.reference_solves) / 3).max(1);
    let seqs = sequences(&v, len);
    let mut rows = Vec::new();
    for s in Strategy::ALL {
        if !s.available() {
            continue;
        }
        let n = match s {
            Strategy::Clarabel | Strategy::Osqp => args.reference_solves,
            _ => args.solves,
        };
        rows.push(bench_strategy(&v, s, &seqs, n, args.gap_samples)?);
    }
    let text = if args.json {
        serde_json::to_string(&serde_json::json!({ "strategies": rows }))?
    } else {
        table(&rows)
    };
    #[allow(clippy::print_stdout)]
    {
        println!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}

fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<9} {:>7} {:>8} {:>8} {:>8} {:>9} {:>6} {:>5} {:>7} {:>9} {:>9} {:>11} {:>9} {:>9} {:>8}",
        "strategy",
        "solves",
        "p50_us",
        "p99_us",
        "p999_us",
        "max_us",
        "it_avg",
        "it_mx",
        "active",
        "p50_act",
        "p99_act",
        "worst_gap",
        "viol_n",
        "worst_us",
        "worst_it"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<9} {:>7} {:>8.3} {:>8.3} {:>8.3} {:>9.3} {:>6.2} {:>5} {:>7.3} {:>9.3} {:>9.3} {:>11.2e} {:>9.1e} {:>9.2} {:>8}",
            r.name,
            r.solves,
            r.p50_us,
            r.p99_us,
            r.p999_us,
            r.max_us,
            r.mean_iterations,
            r.max_iterations,
            r.active_share,
            r.p50_active_us,
            r.p99_active_us,
            r.worst_objective_gap,
            r.max_constraint_violation_n,
            r.worst_case_us,
            r.worst_case_iterations
        );
    }
    s
}
