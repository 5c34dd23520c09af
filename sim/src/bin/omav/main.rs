//! The `omav` command-line program. Subcommands follow the contract in DESIGN.md.

mod alloc_cmd;
mod bench_cmd;
mod capability;
mod fit_plane;
mod run_cmd;
mod vehicle_cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use omav_model::Vehicle;

/// Omnidirectional aerial manipulation: allocation, perception and simulated contact tests.
#[derive(Debug, Parser)]
#[command(name = "omav", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Prints the vehicle: a readable summary, or the JSON contract with --json.
    Vehicle(vehicle_cmd::VehicleArgs),
    /// Allocation: JSON-line wrenches on stdin to rotor speeds and tilts.
    Alloc(alloc_cmd::AllocArgs),
    /// Surface normal and distance from a PCD or PLY file (JSON on stdout).
    FitPlane(fit_plane::FitPlaneArgs),
    /// Runs a simulated experiment: a built-in scenario, `all`, or a scenario file.
    Run(run_cmd::RunArgs),
    /// Lists the built-in scenarios.
    List(run_cmd::ListArgs),
    /// Allocation strategies head to head on seeded wrench sequences.
    Bench(bench_cmd::BenchArgs),
}

/// Loads the vehicle from `--config`, or the embedded paper vehicle.
pub(crate) fn load_vehicle(config: Option<&PathBuf>) -> Result<Vehicle> {
    match config {
        None => Ok(Vehicle::bodie2019()),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read vehicle config {}", path.display()))?;
            Vehicle::from_toml_str(&text)
                .with_context(|| format!("invalid vehicle config {}", path.display()))
        }
    }
}

/// The error and each of its causes once: the libraries' errors name their cause in their own
/// message (so that each reads whole alone) and also return it as `source()`, which anyhow's
/// chain (`{:#}`) would print a second time.
fn report(e: &anyhow::Error) -> String {
    let mut message = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !message.contains(&cause) {
            message.push_str(": ");
            message.push_str(&cause);
        }
    }
    message
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Vehicle(args) => vehicle_cmd::run(&args),
        Command::Alloc(args) => alloc_cmd::run(&args),
        Command::FitPlane(args) => fit_plane::run(&args),
        Command::Run(args) => run_cmd::run_cmd(&args),
        Command::List(args) => run_cmd::list(&args),
        Command::Bench(args) => bench_cmd::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            #[allow(clippy::print_stderr)]
            {
                eprintln!("omav: {}", report(&e));
            }
            ExitCode::from(2)
        }
    }
}
