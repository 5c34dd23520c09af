//! `omav fit-plane FILE [--radius M] [--axis-origin X,Y,Z] [--axis-direction X,Y,Z] [--robust]`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use nalgebra::Vector3;
use omav_perception::{Axis, Method, PlaneFitConfig, PlaneFitter, read_file};
use serde_json::json;

/// Arguments of `omav fit-plane`.
#[derive(Debug, clap::Args)]
pub struct FitPlaneArgs {
    /// Point cloud: PCD (ascii, binary, binary_compressed) or PLY (ascii, binary).
    file: PathBuf,
    /// Radius of the selection cylinder around the axis, m (a negative value is read as one,
    /// and refused with its own message, not as an unknown flag).
    #[arg(long, allow_negative_numbers = true, default_value_t = PlaneFitConfig::default().radius_m)]
    radius: f64,
    /// A point of the tool axis in the file's frame, m.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,0,0")]
    axis_origin: Vector3<f64>,
    /// Direction of the tool axis in the file's frame (normalized).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,0,1")]
    axis_direction: Vector3<f64>,
    /// Robust fit: depth gate around the median, then trimmed refits.
    #[arg(long)]
    robust: bool,
}

fn parse_vec3(s: &str) -> Result<Vector3<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("{t:?} is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(*x, *y, *z)),
        _ => Err(format!("expected three finite numbers X,Y,Z, got {s:?}")),
    }
}

pub fn run(args: &FitPlaneArgs) -> Result<ExitCode> {
    let config = PlaneFitConfig {
        radius_m: args.radius,
        method: if args.robust {
            Method::Robust
        } else {
            Method::LeastSquares
        },
        ..PlaneFitConfig::default()
    };
    let mut fitter = PlaneFitter::new(config).context("invalid --radius")?;
    let axis = Axis::new(args.axis_origin, args.axis_direction).context("invalid axis")?;
    let cloud = read_file::<f64>(&args.file)?;
    let out = match fitter.fit(&cloud, &axis, None) {
        Ok(fit) => {
            let s = fit.surface;
            json!({
                "valid": true,
                "contact_point_m": [s.contact_point_m.x, s.contact_point_m.y, s.contact_point_m.z],
                "normal": [s.normal.x, s.normal.y, s.normal.z],
                "distance_m": s.distance_m,
                "points_used": s.points_used,
                "rms_residual_m": s.rms_residual_m,
                "curvature": s.curvature,
                "line_ratio": fit.line_ratio,
                "points_selected": fit.points_selected,
                "faces_viewpoint": fit.faces_viewpoint,
                "method": if args.robust { "robust" } else { "least_squares" },
            })
        }
        Err(invalid) => json!({
            "valid": false,
            "reason": invalid.reason.to_string(),
            "reason_code": invalid.reason.code(),
            "points_selected": invalid.points_selected,
        }),
    };
    #[allow(clippy::print_stdout)]
    {
        println!("{out}");
    }
    Ok(ExitCode::SUCCESS)
}
