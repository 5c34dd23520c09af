//! The `omav` command-line program. Subcommands follow the contract in DESIGN.md.

mod capability;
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
    /// Allocation: JSON-line wrenches on stdin to rotor speeds and tilts (not built yet).
    Alloc(PendingArgs),
    /// Surface normal and distance from a PCD or PLY file (not built yet).
    FitPlane(PendingArgs),
    /// Runs a simulated experiment (not built yet).
    Run(PendingArgs),
    /// Lists the built-in scenarios (not built yet).
    List(PendingArgs),
    /// Allocation strategies head to head (not built yet).
    Bench(PendingArgs),
}

/// Arguments of a subcommand that is not built yet (accepted and ignored).
#[derive(Debug, clap::Args)]
struct PendingArgs {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    rest: Vec<String>,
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

fn pending(name: &str) -> ExitCode {
    #[allow(clippy::print_stderr)]
    {
        eprintln!("omav {name}: not implemented yet (see the open issues)");
    }
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Vehicle(args) => vehicle_cmd::run(&args),
        Command::Alloc(_) => return pending("alloc"),
        Command::FitPlane(_) => return pending("fit-plane"),
        Command::Run(_) => return pending("run"),
        Command::List(_) => return pending("list"),
        Command::Bench(_) => return pending("bench"),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            #[allow(clippy::print_stderr)]
            {
                eprintln!("omav: {e:#}");
            }
            ExitCode::from(2)
        }
    }
}
