//! `omav run SCENARIO|FILE.toml [--out DIR] [--strategy S] [--duration S]` and `omav list`.
//!
//! Exit status: 0 when every assertion holds, 1 when one fails, 2 on a usage or config error.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use omav_sim::builtin::{BUILTIN, COMPARISONS, builtin};
use omav_sim::runner::{RunOptions, RunResult, run};
use omav_sim::scenario::Scenario;

/// Arguments of `omav run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// A built-in scenario (see `omav list`), `all`, or a scenario file (`.toml`).
    scenario: String,
    /// Output directory (default `results/<scenario>/`; with `all`, `DIR/<scenario>/` under
    /// `results/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Allocation strategy for every run (`pinv`, `clarabel`, `osqp`, `realtime`).
    #[arg(long)]
    strategy: Option<String>,
    /// Shortens every run to at most this many simulated seconds (for quick checks; the
    /// paper's assertions are meant for the full duration).
    #[arg(long)]
    duration: Option<f64>,
}

/// Arguments of `omav list`.
#[derive(Debug, clap::Args)]
pub struct ListArgs {}

#[allow(clippy::print_stdout)]
pub fn list(_: &ListArgs) -> Result<ExitCode> {
    for (name, _) in BUILTIN {
        let s = builtin(name)?;
        println!("{name:16} {}", s.description);
    }
    Ok(ExitCode::SUCCESS)
}

fn load(arg: &str) -> Result<(Scenario, PathBuf)> {
    if arg.ends_with(".toml") || Path::new(arg).is_file() {
        let path = PathBuf::from(arg);
        let s = Scenario::from_file(&path)?;
        let base = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Ok((s, base))
    } else {
        Ok((builtin(arg)?, PathBuf::from(".")))
    }
}

fn write_outputs(dir: &Path, r: &RunResult) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    std::fs::write(
        dir.join("metrics.json"),
        serde_json::to_string_pretty(&serde_json::Value::Object(r.metrics.clone()))?,
    )?;
    r.log.write_csv(&dir.join("log.csv"))?;
    #[cfg(feature = "mcap")]
    r.log
        .write_mcap(&dir.join("log.mcap"))
        .map_err(|e| anyhow::anyhow!("log.mcap: {e}"))?;
    #[cfg(feature = "plots")]
    omav_sim::figures::draw_all(&r.log, dir).map_err(|e| anyhow::anyhow!("plots: {e}"))?;
    Ok(())
}

fn bar(done: usize, total: usize) -> String {
    let width = 20;
    let filled = done * width / total.max(1);
    format!("[{}{}]", "#".repeat(filled), ".".repeat(width - filled))
}

#[allow(clippy::print_stdout, clippy::print_stderr)]
pub fn run_cmd(args: &RunArgs) -> Result<ExitCode> {
    let opts = RunOptions {
        strategy: args.strategy.clone(),
        duration_s: args.duration,
    };
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        anyhow::bail!("--duration must be > 0, got {d}");
    }
    let names: Vec<String> = if args.scenario == "all" {
        BUILTIN.iter().map(|(n, _)| (*n).to_string()).collect()
    } else {
        vec![args.scenario.clone()]
    };
    // Load everything first: a bad file is a usage error before any run starts.
    let scenarios: Vec<(Scenario, PathBuf)> =
        names.iter().map(|n| load(n)).collect::<Result<_>>()?;
    let all = args.scenario == "all";
    let root = args.out.clone().unwrap_or_else(|| PathBuf::from("results"));
    let mut results = Vec::new();
    let total = scenarios.len();
    for (k, (s, base)) in scenarios.iter().enumerate() {
        eprintln!("{} {}/{} {} ...", bar(k, total), k + 1, total, s.name);
        let r = run(s, base, &opts).with_context(|| format!("scenario {}", s.name))?;
        let dir = if all || args.out.is_none() {
            root.join(&s.name)
        } else {
            root.clone()
        };
        write_outputs(&dir, &r)?;
        eprintln!(
            "{} {}/{} {} {} ({:.1} s simulated in {:.2} s, {})",
            bar(k + 1, total),
            k + 1,
            total,
            s.name,
            if r.passed { "passed" } else { "FAILED" },
            r.metrics
                .get("duration_s")
                .and_then(serde_json::Value::as_f64)
                .unwrap_or(0.0),
            r.wall_time_s,
            dir.display()
        );
        results.push((s.name.clone(), r));
    }
    let mut table = String::new();
    let _ = writeln!(
        table,
        "{:16} {:7} {:>9} assertions",
        "scenario", "result", "wall s"
    );
    for (name, r) in &results {
        let failed: Vec<&str> = r
            .assertions
            .iter()
            .filter(|a| !a.passed)
            .map(|a| a.name.as_str())
            .collect();
        let _ = writeln!(
            table,
            "{:16} {:7} {:>9.2} {}/{} hold{}",
            name,
            if r.passed { "passed" } else { "FAILED" },
            r.wall_time_s,
            r.assertions.len() - failed.len(),
            r.assertions.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!("; failed: {}", failed.join(", "))
            }
        );
    }
    let mut all_passed = results.iter().all(|(_, r)| r.passed);
    if all {
        let metric = |scenario: &str, key: &str| {
            results
                .iter()
                .find(|(n, _)| n == scenario)
                .and_then(|(_, r)| r.metrics.get(key))
                .and_then(serde_json::Value::as_f64)
                .unwrap_or(f64::NAN)
        };
        let mut comparisons = Vec::new();
        for (desc, a, ma, b, mb) in COMPARISONS {
            let (va, vb) = (metric(a, ma), metric(b, mb));
            let ok = va > vb;
            all_passed &= ok;
            let _ = writeln!(
                table,
                "{:7} {desc}: {va:.3} vs {vb:.3}",
                if ok { "passed" } else { "FAILED" }
            );
            comparisons.push(serde_json::json!({
                "name": desc, "left": va, "right": vb, "passed": ok,
            }));
        }
        let summary = serde_json::json!({
            "passed": all_passed,
            "scenarios": results.iter().map(|(n, r)| serde_json::json!({
                "scenario": n, "passed": r.passed, "wall_time_s": r.wall_time_s,
            })).collect::<Vec<_>>(),
            "comparisons": comparisons,
        });
        std::fs::create_dir_all(&root)?;
        std::fs::write(
            root.join("summary.json"),
            serde_json::to_string_pretty(&summary)?,
        )?;
    }
    print!("{table}");
    Ok(if all_passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
