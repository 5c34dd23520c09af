//! `omav vehicle [--config FILE] [--json]`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use omav_model::Vehicle;

use crate::capability;

/// Arguments of `omav vehicle`.
#[derive(Debug, clap::Args)]
pub struct VehicleArgs {
    /// Vehicle description in TOML (default: the embedded paper vehicle, bodie2019).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the JSON contract (DESIGN.md) instead of a summary.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &VehicleArgs) -> Result<ExitCode> {
    let v = crate::load_vehicle(args.config.as_ref())?;
    let text = if args.json {
        serde_json::to_string_pretty(&vehicle_json(&v))?
    } else {
        summary(&v)
    };
    #[allow(clippy::print_stdout)]
    {
        println!("{text}");
    }
    Ok(ExitCode::SUCCESS)
}

/// The JSON contract of DESIGN.md. It is the serde form of [`Vehicle`], whose field names are
/// the contract's; the contract's keys are checked by a test so a rename cannot slip through.
pub fn vehicle_json(v: &Vehicle) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

fn summary(v: &Vehicle) -> String {
    let mut s = String::new();
    let w = v.weight_n();
    let _ = writeln!(s, "vehicle {}", v.name);
    let _ = writeln!(
        s,
        "  mass {:.3} kg, weight {:.2} N, inertia diag [{:.4}, {:.4}, {:.4}] kg m^2",
        v.mass_kg, w, v.inertia_kg_m2[0][0], v.inertia_kg_m2[1][1], v.inertia_kg_m2[2][2]
    );
    let _ = writeln!(
        s,
        "  {} rotor groups, {} rotors, control at {} Hz",
        v.group_count(),
        v.rotor_count(),
        v.control_rate_hz
    );
    for (i, a) in v.arms.iter().enumerate() {
        let p = a.position_m;
        let range = if a.is_fixed_tilt() {
            format!("fixed tilt {:.1} deg", a.tilt_min_rad.to_degrees())
        } else if a.is_unlimited_tilt() {
            format!("free tilt, <= {:.2} rad/s", a.tilt_rate_max_rad_s)
        } else {
            format!(
                "tilt [{:.1}, {:.1}] deg, <= {:.2} rad/s",
                a.tilt_min_rad.to_degrees(),
                a.tilt_max_rad.to_degrees(),
                a.tilt_rate_max_rad_s
            )
        };
        let _ = writeln!(
            s,
            "  group {i}: at [{:.3}, {:.3}, {:.3}] m, {} rotors, max thrust {:.2} N, {range}",
            p[0],
            p[1],
            p[2],
            a.rotors.len(),
            a.thrust_max_n()
        );
    }
    let _ = writeln!(
        s,
        "  total max thrust {:.2} N; hover takes {:.1} % of it",
        v.total_thrust_max_n(),
        100.0 * v.hover_thrust_share()
    );
    let _ = writeln!(
        s,
        "  tool: phi_t {:.1} deg, tip {:.3} m from the body origin",
        v.tool.phi_t_rad.to_degrees(),
        v.tool.length_m
    );
    let _ = writeln!(
        s,
        "  largest extra force at level hover (zero torque, holding m g), N:"
    );
    let names = ["+x", "-x", "+y", "-y", "+z", "-z"];
    let dirs = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    let mut line = String::from("   ");
    for (n, d) in names.iter().zip(dirs) {
        let f = capability::max_force_at_hover(v, d);
        let _ = write!(line, " {n} {f:.1}");
    }
    s.push_str(&line);

    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The keys of DESIGN.md's `omav vehicle --json` contract.
    #[test]
    fn json_has_contract_keys() {
        let j = vehicle_json(&Vehicle::bodie2019());
        assert!(j["mass_kg"].is_number());
        assert_eq!(j["inertia_kg_m2"].as_array().unwrap().len(), 3);
        assert_eq!(j["inertia_kg_m2"][0].as_array().unwrap().len(), 3);
        let arms = j["arms"].as_array().unwrap();
        assert_eq!(arms.len(), 6);
        for a in arms {
            for k in ["position_m", "tilt_axis", "thrust_axis_at_zero_tilt"] {
                assert_eq!(a[k].as_array().unwrap().len(), 3, "{k}");
            }
            for k in ["tilt_min_rad", "tilt_max_rad", "tilt_rate_max_rad_s"] {
                assert!(a[k].is_number(), "{k}");
            }
            let rotors = a["rotors"].as_array().unwrap();
            assert_eq!(rotors.len(), 2);
            for r in rotors {
                for k in [
                    "thrust_coefficient",
                    "drag_coefficient",
                    "drag_sign",
                    "speed_min_rad_s",
                    "speed_max_rad_s",
                ] {
                    assert!(r[k].is_number(), "{k}");
                }
            }
        }
        assert_eq!(
            j["allocation"]["wrench_weights"].as_array().unwrap().len(),
            6
        );
        assert!(j["allocation"]["regularization"].is_number());
    }
}
