//! `omav alloc [--strategy S] [--config F] [--dt SECONDS]`: JSON-line wrenches on stdin to
//! rotor speeds and tilts on stdout (the contract in DESIGN.md).

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use omav_allocation::{Allocator, AllocatorSettings, Status, Strategy};
use serde::Deserialize;

/// Arguments of `omav alloc`.
#[derive(Debug, clap::Args)]
pub struct AllocArgs {
    /// Allocation strategy: pinv, clarabel, osqp (cargo feature) or realtime.
    #[arg(long, default_value = "realtime")]
    strategy: String,
    /// Vehicle description in TOML (default: the embedded paper vehicle, bodie2019).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Seconds between consecutive lines, for the tilt-rate limit; 0 makes every line
    /// independent (default: the vehicle's control period). A negative value is read as one
    /// (and refused with its own message), not as an unknown flag.
    #[arg(long, allow_negative_numbers = true)]
    dt: Option<f64>,
}

/// One input line: the wrench the actuators must make, body frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WrenchLine {
    force: [f64; 3],
    torque: [f64; 3],
}

pub fn run(args: &AllocArgs) -> Result<ExitCode> {
    let vehicle = crate::load_vehicle(args.config.as_ref())?;
    let dt = args.dt.unwrap_or_else(|| vehicle.control_period_s());
    if !(dt.is_finite() && dt >= 0.0) {
        bail!("--dt must be a finite number of seconds >= 0, got {dt}");
    }
    let strategy = Strategy::from_name(&args.strategy)?;
    let settings = AllocatorSettings {
        dt_s: dt,
        ..AllocatorSettings::default()
    };
    let mut alloc = strategy
        .build(&vehicle, &settings)
        .with_context(|| format!("cannot build strategy {strategy}"))?;
    let mut out = alloc.new_output();
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut sink = stdout.lock();
    // Lines as bytes: a line that is not UTF-8 is a bad line like any other, not the end of
    // the input.
    for (index, bytes) in stdin.lock().split(b'\n').enumerate() {
        let bytes = bytes.context("cannot read stdin")?;
        let number = index + 1;
        let parsed = match std::str::from_utf8(&bytes) {
            Ok(line) if line.trim().is_empty() => continue,
            Ok(line) => {
                serde_json::from_str::<WrenchLine>(line).map_err(|e| parse_error(number, &e))
            }
            Err(_) => Err(format!("input line {number}: not valid UTF-8")),
        };
        let reply = match parsed {
            Err(error) => serde_json::json!({ "error": error }),
            Ok(req) => {
                let w = [
                    req.force[0],
                    req.force[1],
                    req.force[2],
                    req.torque[0],
                    req.torque[1],
                    req.torque[2],
                ];
                let info = alloc.allocate(&w, &mut out);
                if info.status == Status::InvalidInput {
                    let error = format!("input line {number}: the wrench is not finite");
                    serde_json::json!({ "error": error })
                } else {
                    let a = info.achieved_wrench;
                    serde_json::json!({
                        "rotor_speeds_rad_s": out.rotor_speeds_rad_s,
                        "tilt_angles_rad": out.tilt_angles_rad,
                        "achieved_force": [a[0], a[1], a[2]],
                        "achieved_torque": [a[3], a[4], a[5]],
                        "saturated": info.status != Status::Solved,
                    })
                }
            }
        };
        writeln!(sink, "{reply}").context("cannot write stdout")?;
        sink.flush().context("cannot write stdout")?;
    }
    Ok(ExitCode::SUCCESS)
}

/// A parse error naming the input line and the column in it (serde's own position counts
/// lines within the one line it was given, so it always says line 1).
fn parse_error(number: usize, e: &serde_json::Error) -> String {
    let message = e.to_string();
    let position = format!(" at line {} column {}", e.line(), e.column());
    let what = message.strip_suffix(&position).unwrap_or(&message);
    format!(
        "input line {number}, column {}: bad wrench line: {what}",
        e.column()
    )
}
