//! `omav bench [--json]`: every allocation strategy through the `Allocator` trait on the same
//! seeded wrench sequences (smooth hover/trajectory with the tilt-rate limit, aggressive random,
//! saturated/infeasible), timed per call; optimality measured against Clarabel on the same
//! problem (same previous tilts).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use omav_allocation::{Allocator, AllocatorSettings, Phase, Realtime, Status, Strategy};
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
    /// `realtime`'s work budget per call, units (`AllocatorSettings::work_budget`; 0, the
    /// default, for the allocator's own, `max(720, 150 n - 180)` for `n` groups): a larger
    /// budget certifies more hard calls of other vehicles and raises the bound on one call's
    /// time, which this run reports (`worst_case_bound_us`).
    #[arg(long, default_value_t = 0)]
    work_budget: u32,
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
    /// Clarabel's `p50_active_us` over this strategy's, both measured in this run (how many
    /// times faster on the calls where a cone is active; 1 for clarabel itself; null when
    /// clarabel is not run or either has no active call).
    clarabel_ratio_p50_active: Option<f64>,
    worst_objective_gap: f64,
    max_constraint_violation_n: f64,
    /// The hardest calls replayed: the slowest median time, us, over `REPLAY_CALLS` calls with
    /// the most iterations, each rerun `REPLAY_RUNS` times from the same previous tilts (a
    /// robust worst case: `max_us` also catches the scheduler).
    worst_case_us: f64,
    /// The iterations of that replayed call.
    worst_case_iterations: u32,
    /// `realtime` only (else null): the bound on one call's time, us: the smaller of
    /// `caps_bound_us` and `budget_bound_us`.
    worst_case_bound_us: Option<f64>,
    /// `realtime` only: the start's time plus, per phase, its runs' fixed cost and its cap
    /// times its measured cost per step (see `phases`).
    caps_bound_us: Option<f64>,
    /// `realtime` only: the start's time, every phase's runs' fixed cost, and the work budget
    /// times the largest measured cost of a work unit (a phase's cost per step over its
    /// weight).
    budget_bound_us: Option<f64>,
    /// `realtime` only: one call's work budget, units (`Realtime::work_budget`).
    work_budget: Option<u32>,
    /// `realtime` only: the most work units one call used over the sequences
    /// (`Realtime::work_used`), the budget's measured margin.
    max_work_used: Option<u32>,
    /// `realtime` only: calls over the sequences that the budget stopped
    /// (`Status::MaxIterations`).
    budget_capped_calls: Option<usize>,
    /// `realtime` only (else empty): each phase run alone at its full cap, with its cap and
    /// its cost per step.
    phases: Vec<PhaseCost>,
}

/// One phase of `realtime` run alone (`Realtime::run_phase`): its cap and cost per step.
#[derive(Debug, Serialize)]
pub struct PhaseCost {
    name: &'static str,
    /// Steps one call can take at most (`Realtime::phase_cap`).
    cap: u32,
    /// Work units a step is charged (`Realtime::work_weights`).
    weight: u32,
    /// Runs one call can make (each pays `us_per_run`).
    runs: u32,
    /// The fixed cost of a run, us (fitted with `us_per_step`: `t = us_per_run + steps
    /// us_per_step`; for `start`, its time per call).
    us_per_run: f64,
    /// Time per step, us: from the phase's time less the start's on each call where it took
    /// steps (of the saturated wrenches without and with the tilt-rate limit, the setting
    /// with the larger cost at the cap, where the phase took steps on enough calls).
    us_per_step: f64,
    /// Steps per call, on average over the saturated wrenches (of the setting kept).
    mean_steps: f64,
}

/// Saturated wrenches per phase measurement, its rounds, the calls that warm up, the share of
/// the slowest calls dropped (the scheduler's), and the calls with steps a cost needs.
const PHASE_CALLS: usize = 2_000;
const PHASE_ROUNDS: usize = 3;
const PHASE_WARM_UP: usize = 200;
const PHASE_TRIM: f64 = 0.01;
const PHASE_MIN_SAMPLES: usize = 100;

/// Each phase of `realtime` alone on the saturated wrenches (the last sequence), without and
/// with the tilt-rate limit: per call, the phase's time less the start's on the same wrench,
/// over its steps (the calls where it took steps; the slowest 1% dropped); per phase the
/// setting with the larger cost at the cap among those with enough samples; and the bounds
/// from the caps and from the work budget.
fn phase_costs(
    v: &Vehicle,
    base: &AllocatorSettings,
    seqs: &[Sequence],
) -> Result<(Bounds, Vec<PhaseCost>)> {
    let wrenches = &seqs.last().context("no sequences")?.wrenches;
    let calls = wrenches.len().min(PHASE_CALLS);
    // Per phase: the kept row and whether it had enough samples.
    let mut costs: Vec<(PhaseCost, bool)> = Vec::new();
    for dt in [0.0, v.control_period_s()] {
        let settings = AllocatorSettings {
            dt_s: dt,
            ..base.clone()
        };
        let mut rts = Phase::ALL
            .iter()
            .map(|_| Realtime::new(v, &settings))
            .collect::<Result<Vec<_>, _>>()?;
        let mut out = rts[0].new_output();
        for (rt, phase) in rts.iter_mut().zip(Phase::ALL) {
            for w in wrenches.iter().take(PHASE_WARM_UP) {
                rt.run_phase(phase, w, &mut out).context("phase run")?;
            }
        }
        // Per phase: (time less the start's, us; steps) of each call with steps.
        let mut samples: Vec<Vec<(f64, u32)>> = vec![Vec::new(); Phase::ALL.len()];
        let mut start_us = Vec::with_capacity(calls * PHASE_ROUNDS);
        for _ in 0..PHASE_ROUNDS {
            for w in &wrenches[..calls] {
                let mut t_start = 0.0;
                for (k, (rt, phase)) in rts.iter_mut().zip(Phase::ALL).enumerate() {
                    let t0 = Instant::now();
                    let steps = rt.run_phase(phase, w, &mut out).context("phase run")?;
                    let t = t0.elapsed().as_secs_f64() * 1e6;
                    if phase == Phase::Start {
                        t_start = t;
                        start_us.push(t);
                    } else if steps > 0 || phase == Phase::Primal {
                        // A primal run without a step still checks its certificate: its fixed
                        // cost, which the fit separates from the steps'.
                        samples[k].push((t - t_start, steps));
                    }
                }
            }
        }
        for (k, phase) in Phase::ALL.into_iter().enumerate() {
            let (fit, mean_steps, valid) = if phase == Phase::Start {
                start_us.sort_by(f64::total_cmp);
                let keep = trimmed(start_us.len());
                let t: f64 = start_us[..keep].iter().sum();
                ((t / keep.max(1) as f64, 0.0), 0.0, true)
            } else {
                let s = &mut samples[k];
                s.sort_by(|a, b| {
                    (a.0 / f64::from(a.1.max(1))).total_cmp(&(b.0 / f64::from(b.1.max(1))))
                });
                let keep = trimmed(s.len());
                let all: u32 = s.iter().map(|x| x.1).sum();
                (
                    fit_run_cost(&s[..keep]),
                    f64::from(all) / (calls * PHASE_ROUNDS) as f64,
                    s.len() >= PHASE_MIN_SAMPLES,
                )
            };
            let row = PhaseCost {
                name: phase.name(),
                cap: rts[k].phase_cap(phase),
                weight: Realtime::work_weights(phase).1,
                runs: phase_runs(phase),
                us_per_run: fit.0,
                us_per_step: fit.1,
                mean_steps,
            };
            let cost =
                |c: &PhaseCost| f64::from(c.runs) * c.us_per_run + f64::from(c.cap) * c.us_per_step;
            match costs.get_mut(k) {
                None => costs.push((row, valid)),
                Some((c, c_valid)) if valid && (!*c_valid || cost(&row) > cost(c)) => {
                    *c = row;
                    *c_valid = true;
                }
                Some(_) => {}
            }
        }
    }
    let costs: Vec<PhaseCost> = costs.into_iter().map(|(c, _)| c).collect();
    let caps = costs
        .iter()
        .map(|c| f64::from(c.runs) * c.us_per_run + f64::from(c.cap) * c.us_per_step)
        .sum();
    let fixed: f64 = costs.iter().map(|c| f64::from(c.runs) * c.us_per_run).sum();
    let budget = Realtime::new(v, base)?.work_budget();
    let bounds = Bounds {
        caps,
        budget: fixed + budget_spent(&costs, budget),
        work_budget: budget,
    };
    Ok((bounds, costs))
}

/// The most time `budget` work units can buy, us (the last term of (B1)): units go to the
/// phases' steps at their cost per unit (`us_per_step / weight`), costliest first, and a phase
/// takes at most its cap's units (`cap * weight`: the wrench dual's runs share 8 steps,
/// so it cannot spend the whole budget at its price).
fn budget_spent(costs: &[PhaseCost], budget: u32) -> f64 {
    let mut phases: Vec<(f64, f64)> = costs
        .iter()
        .filter(|c| c.weight > 0)
        .map(|c| {
            let weight = f64::from(c.weight);
            (c.us_per_step / weight, f64::from(c.cap) * weight)
        })
        .collect();
    phases.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut left = f64::from(budget);
    let mut spent = 0.0;
    for (unit, units) in phases {
        let take = left.min(units);
        spent += take * unit;
        left -= take;
    }
    spent
}

/// `realtime`'s bounds on one call's time, us, and its work budget, units.
struct Bounds {
    caps: f64,
    budget: f64,
    work_budget: u32,
}

/// How many times a phase can run in one call: the start once, the wrench dual before the
/// primal method and after its crawl (the two runs share its cap of steps), the primal method
/// and its polish, the dual active set's fallback and polish, the interior point's loose and
/// tight runs.
fn phase_runs(phase: Phase) -> u32 {
    match phase {
        Phase::Start => 1,
        Phase::WrenchDual | Phase::Primal | Phase::DualActiveSet | Phase::InteriorPoint => 2,
    }
}

/// The cost of a run, `t = a + b steps` (us), fitted in least squares to the calls' (time,
/// steps); where the steps hardly vary (a spread under one step), `a = 0` and `b` the mean
/// time per step, which overstates nothing: a fixed cost spread over the steps.
fn fit_run_cost(samples: &[(f64, u32)]) -> (f64, f64) {
    let n = samples.len().max(1) as f64;
    let ms = samples.iter().map(|x| f64::from(x.1)).sum::<f64>() / n;
    let mt = samples.iter().map(|x| x.0).sum::<f64>() / n;
    let sss = samples
        .iter()
        .map(|x| (f64::from(x.1) - ms).powi(2))
        .sum::<f64>()
        / n;
    let sst = samples
        .iter()
        .map(|x| (f64::from(x.1) - ms) * (x.0 - mt))
        .sum::<f64>()
        / n;
    if sss >= 1.0 {
        let b = sst / sss;
        let a = mt - b * ms;
        if a >= 0.0 && b > 0.0 {
            return (a, b);
        }
    }
    (0.0, mt.max(0.0) / ms.max(1.0))
}

/// How many of `n` sorted samples are kept once the slowest `PHASE_TRIM` are dropped.
fn trimmed(n: usize) -> usize {
    n - (n as f64 * PHASE_TRIM) as usize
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
    base: &AllocatorSettings,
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
    // `realtime` only: the most work units one call used and the calls the budget stopped.
    let mut work: Option<(u32, usize)> = None;
    for seq in seqs {
        let settings = AllocatorSettings {
            dt_s: seq.dt_s,
            ..base.clone()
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
            // The work budget's margin, from the timed calls themselves (read after the clock).
            if let Some(units) = alloc.work_used() {
                let (most, capped) = work.get_or_insert((0, 0));
                *most = (*most).max(units);
                *capped += usize::from(info.status == Status::MaxIterations);
            }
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
    let (worst_case_us, worst_case_iterations) = replay(v, strategy, base, &hardest)?;
    let (bounds, phases) = if strategy == Strategy::Realtime {
        let (b, p) = phase_costs(v, base, seqs)?;
        (Some(b), p)
    } else {
        (None, Vec::new())
    };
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
        // Filled in by `run` once every strategy is measured.
        clarabel_ratio_p50_active: None,
        p99_active_us: percentile(&active_times, 0.99),
        worst_objective_gap: worst_gap,
        max_constraint_violation_n: worst_violation,
        worst_case_us,
        worst_case_iterations,
        worst_case_bound_us: bounds.as_ref().map(|b| b.caps.min(b.budget)),
        caps_bound_us: bounds.as_ref().map(|b| b.caps),
        budget_bound_us: bounds.as_ref().map(|b| b.budget),
        work_budget: bounds.as_ref().map(|b| b.work_budget),
        max_work_used: work.map(|w| w.0),
        budget_capped_calls: work.map(|w| w.1),
        phases,
    })
}

/// Reruns each hard call `REPLAY_RUNS` times on a fresh allocator reset to its previous
/// tilts; returns the slowest median, us, and that call's iterations.
fn replay(
    v: &Vehicle,
    strategy: Strategy,
    base: &AllocatorSettings,
    hardest: &[Hard],
) -> Result<(f64, u32)> {
    let mut worst = (0.0, 0);
    for h in hardest {
        let settings = AllocatorSettings {
            dt_s: h.dt_s,
            ..base.clone()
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
    let base = AllocatorSettings {
        work_budget: args.work_budget,
        ..AllocatorSettings::default()
    };
    let mut rows = Vec::new();
    for s in Strategy::ALL {
        if !s.available() {
            continue;
        }
        let n = match s {
            Strategy::Clarabel | Strategy::Osqp => args.reference_solves,
            _ => args.solves,
        };
        rows.push(bench_strategy(&v, s, &base, &seqs, n, args.gap_samples)?);
    }
    let reference = rows
        .iter()
        .find(|r| r.name == Strategy::Clarabel.name())
        .map(|r| r.p50_active_us);
    for r in &mut rows {
        r.clarabel_ratio_p50_active = reference
            .map(|c| c / r.p50_active_us)
            .filter(|x| x.is_finite() && *x > 0.0);
    }
    let clock = clock_pair_us();
    let text = if args.json {
        serde_json::to_string(&serde_json::json!({
            "strategies": rows,
            "clock_pair_p50_us": clock,
        }))?
    } else {
        table(&rows, clock)
    };
    #[allow(clippy::print_stdout)]
    {
        println!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Back-to-back reads of the clock around no work, as each timed call is read.
const CLOCK_PAIRS: usize = 20_001;

/// The median time of an empty timed section, us: the share of every timed call's figure
/// that is the clock's own reading (the figures keep it: it is reported, not subtracted).
fn clock_pair_us() -> f64 {
    let mut t: Vec<f64> = (0..CLOCK_PAIRS)
        .map(|_| {
            let t0 = Instant::now();
            t0.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    percentile(&t, 0.5)
}

fn table(rows: &[Row], clock_pair_us: f64) -> String {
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
    let ratios: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            r.clarabel_ratio_p50_active
                .map(|x| format!("{} {x:.1}x", r.name))
        })
        .collect();
    let _ = writeln!(
        s,
        "\neach timed call includes the clock's own reading: an empty timed section takes \
         {clock_pair_us:.3} us (median)"
    );
    if !ratios.is_empty() {
        let _ = writeln!(
            s,
            "\nclarabel's p50 on active calls over each strategy's (this run): {}",
            ratios.join(", ")
        );
    }
    for r in rows {
        let (Some(bound), Some(caps), Some(budget), Some(units)) = (
            r.worst_case_bound_us,
            r.caps_bound_us,
            r.budget_bound_us,
            r.work_budget,
        ) else {
            continue;
        };
        let _ = writeln!(
            s,
            "\n{}: worst-case bound {bound:.1} us: from the caps {caps:.1} us, from the work \
             budget ({units} units) {budget:.1} us (each phase alone on the saturated wrenches)",
            r.name
        );
        if let (Some(most), Some(capped)) = (r.max_work_used, r.budget_capped_calls) {
            let _ = writeln!(
                s,
                "the hardest call used {most} of the {units} units; {capped} calls stopped by \
                 the budget"
            );
        }
        let _ = writeln!(
            s,
            "{:<16} {:>5} {:>6} {:>5} {:>11} {:>12} {:>10} {:>9}",
            "phase", "cap", "weight", "runs", "us_per_run", "us_per_step", "mean_steps", "cap_us"
        );
        for c in &r.phases {
            let _ = writeln!(
                s,
                "{:<16} {:>5} {:>6} {:>5} {:>11.3} {:>12.3} {:>10.2} {:>9.2}",
                c.name,
                c.cap,
                c.weight,
                c.runs,
                c.us_per_run,
                c.us_per_step,
                c.mean_steps,
                f64::from(c.runs) * c.us_per_run + f64::from(c.cap) * c.us_per_step
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn phase(cap: u32, weight: u32, us_per_step: f64) -> PhaseCost {
        PhaseCost {
            name: "p",
            cap,
            weight,
            runs: 1,
            us_per_run: 0.0,
            us_per_step,
            mean_steps: 0.0,
        }
    }

    /// The budget buys the costliest units first, each phase at most its cap's units: a dear
    /// phase with a small cap raises the bound by its own units only.
    #[test]
    fn the_budget_buys_the_costliest_units_within_each_cap() {
        // 0.8 us a step of 10 units (0.08 a unit), 5 steps at most: 50 units; then 0.05 a unit.
        let costs = [phase(5, 10, 0.8), phase(100, 20, 1.0), phase(0, 0, 9.0)];
        let spent = budget_spent(&costs, 300);
        assert!(
            (spent - (50.0 * 0.08 + 250.0 * 0.05)).abs() < 1e-12,
            "{spent}"
        );
        // A budget past every cap's units buys them all (the caps' bound).
        let all = budget_spent(&costs, 10_000);
        assert!((all - (5.0 * 0.8 + 100.0 * 1.0)).abs() < 1e-9, "{all}");
        // No budget, no time.
        assert_eq!(budget_spent(&costs, 0), 0.0);
    }
}
