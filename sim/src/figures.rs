//! The figures of a run, like the paper's: pose tracking against the set point, estimated
//! against true external wrench, and the contact force, with contact intervals shaded.

use std::path::Path;

use crate::log::Log;
use crate::plots::{Panel, Series, draw};

fn xyz(prefix_a: &str, prefix_b: &str, suffix: &str, unit: &str, what: &str) -> Vec<Panel> {
    ["x", "y", "z"]
        .iter()
        .map(|a| Panel {
            y_label: format!("{what} {a} [{unit}]"),
            series: vec![
                Series::solid(&format!("{prefix_a}{a}{suffix}"), &format!("{prefix_a}{a}")),
                Series::dashed(&format!("{prefix_b}{a}{suffix}"), &format!("{prefix_b}{a}")),
            ],
        })
        .collect()
}

/// Writes `pose.png`, `wrench.png` and `contact.png` into `dir`.
///
/// # Errors
/// Drawing errors, as text.
pub fn draw_all(log: &Log, dir: &Path) -> Result<(), String> {
    let mut pose = xyz("true_", "sp_", "_m", "m", "position");
    for a in ["roll", "pitch", "yaw"] {
        pose.push(Panel {
            y_label: format!("{a} [rad]"),
            series: vec![
                Series::solid(&format!("true_{a}_rad"), &format!("true {a}")),
                Series::dashed(&format!("sp_{a}_rad"), &format!("set point {a}")),
            ],
        });
    }
    draw(
        log,
        &dir.join("pose.png"),
        "pose tracking (true vs set point; grey: contact)",
        &pose,
        Some("in_contact"),
    )?;
    let mut wrench = Vec::new();
    for a in ["x", "y", "z"] {
        wrench.push(Panel {
            y_label: format!("f{a} [N]"),
            series: vec![
                Series::solid(&format!("est_f{a}_n"), &format!("estimated f{a}")),
                Series::dashed(&format!("ext_f{a}_n"), &format!("true f{a}")),
            ],
        });
    }
    for a in ["x", "y", "z"] {
        wrench.push(Panel {
            y_label: format!("t{a} [N m]"),
            series: vec![
                Series::solid(&format!("est_t{a}_nm"), &format!("estimated t{a}")),
                Series::dashed(&format!("ext_t{a}_nm"), &format!("true t{a}")),
            ],
        });
    }
    draw(
        log,
        &dir.join("wrench.png"),
        "external wrench, body frame (momentum estimate vs truth)",
        &wrench,
        Some("in_contact"),
    )?;
    let mut contact = vec![Panel {
        y_label: "normal force [N]".into(),
        series: vec![Series::solid("contact_force_n", "contact normal force")],
    }];
    let has_sensor = ["sensor_fx_n", "sensor_fy_n", "sensor_fz_n"]
        .iter()
        .any(|c| log.column(c).is_some_and(|v| v.iter().any(|x| *x != 0.0)));
    if has_sensor {
        contact.push(Panel {
            y_label: "force sensor [N]".into(),
            series: vec![
                Series::solid("sensor_fx_n", "sensor fx"),
                Series::solid("sensor_fy_n", "sensor fy"),
                Series::solid("sensor_fz_n", "sensor fz"),
            ],
        });
    }
    draw(
        log,
        &dir.join("contact.png"),
        "contact force (grey: contact)",
        &contact,
        Some("in_contact"),
    )?;
    Ok(())
}
