//! Kind-specific metrics of a run, computed from its log (the names are the `metrics.json`
//! contract of the `omav run` command).

use nalgebra::Vector3;
use omav_model::Vehicle;
use serde_json::{Map, Value, json};

use crate::environment::ShapeConfig;
use crate::log::Log;
use crate::scenario::{Scenario, ScenarioKind, Task, WaypointFrame};

fn col<'a>(log: &'a Log, name: &str) -> &'a [f64] {
    log.column(name).unwrap_or(&[])
}

fn wrap(a: f64) -> f64 {
    omav_model::math::wrap_angle(a)
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

fn vec3(log: &Log, prefix: &str, suffix: &str, k: usize) -> Vector3<f64> {
    let c = |a: &str| col(log, &format!("{prefix}{a}{suffix}")).get(k).copied().unwrap_or(f64::NAN);
    Vector3::new(c("x"), c("y"), c("z"))
}

/// The outward normal of the first wall or box face the scenario's first surface offers
/// (the plane the tool works on).
fn work_plane_normal(s: &Scenario) -> Option<Vector3<f64>> {
    s.surfaces.first().and_then(|sf| match &sf.shape {
        ShapeConfig::Wall { normal, .. } => Some(Vector3::from(*normal).normalize()),
        ShapeConfig::Box { .. } => Some(-Vector3::x()),
        _ => None,
    })
}

/// Adds the metrics of the scenario's kind to `m`.
pub fn kind_metrics(s: &Scenario, v: &Vehicle, log: &Log, m: &mut Map<String, Value>) {
    let n = log.len();
    let dt = if n > 1 {
        col(log, "time_s")[1] - col(log, "time_s")[0]
    } else {
        0.0
    };
    let contact = col(log, "in_contact");
    let force = col(log, "contact_force_n");
    let contact_rows: Vec<usize> = (0..n).filter(|&k| contact[k] > 0.5).collect();
    let contact_time = contact_rows.len() as f64 * dt;
    m.insert(
        "max_attitude_error_rad".into(),
        col(log, "attitude_error_rad").iter().copied().fold(0.0, f64::max).into(),
    );
    m.insert("contact_time_s".into(), contact_time.into());
    match s.kind {
        ScenarioKind::RopePull => {
            let p0 = Vector3::from(s.start.position_m);
            let yaw0 = s.start.rpy_rad[2];
            let mut dev: f64 = 0.0;
            let mut yaw_dev: f64 = 0.0;
            let mut torque: f64 = 0.0;
            for k in 0..n {
                dev = dev.max((vec3(log, "true_", "_m", k) - p0).norm());
                yaw_dev = yaw_dev.max(wrap(col(log, "true_yaw_rad")[k] - yaw0).abs());
                let t = Vector3::new(
                    col(log, "ext_tx_nm")[k],
                    col(log, "ext_ty_nm")[k],
                    col(log, "ext_tz_nm")[k],
                );
                torque = torque.max(t.norm());
            }
            m.insert("max_position_deviation_m".into(), dev.into());
            m.insert("max_yaw_deviation_rad".into(), yaw_dev.into());
            m.insert(
                "peak_pull_force_n".into(),
                col(log, "rope_force_n").iter().copied().fold(0.0, f64::max).into(),
            );
            m.insert("peak_pull_torque_nm".into(), torque.into());
        }
        ScenarioKind::PushAndSlide => {
            let nrm = work_plane_normal(s).unwrap_or(-Vector3::x());
            let tip_b = v.tool_tip_body_m();
            let mut errs = Vec::new();
            for &k in &contact_rows {
                let tip = vec3(log, "tip_", "_m", k);
                let sp = vec3(log, "sp_", "_m", k);
                let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    col(log, "sp_qw")[k],
                    col(log, "sp_qx")[k],
                    col(log, "sp_qy")[k],
                    col(log, "sp_qz")[k],
                ));
                let sp_tip = sp + q * tip_b;
                let e = tip - sp_tip;
                errs.push((e - nrm * e.dot(&nrm)).norm());
            }
            m.insert("in_plane_rmse_m".into(), rms(&errs).into());
            let mean_f = if contact_rows.is_empty() {
                0.0
            } else {
                contact_rows.iter().map(|&k| force[k]).sum::<f64>() / contact_rows.len() as f64
            };
            m.insert("mean_contact_force_n".into(), mean_f.into());
        }
        ScenarioKind::ContactNdt => {
            let measuring = col(log, "measuring");
            let nrm = work_plane_normal(s).unwrap_or(-Vector3::x());
            let targets: Vec<Vector3<f64>> = match &s.task {
                Task::Waypoints {
                    frame: WaypointFrame::Tool,
                    points,
                } => points.iter().map(|p| Vector3::from(p.position_m)).collect(),
                _ => Vec::new(),
            };
            let mut ids: Vec<usize> = measuring
                .iter()
                .filter(|x| **x >= 0.0)
                .map(|x| *x as usize)
                .collect();
            ids.dedup();
            let mut contacts = Vec::new();
            let mut min_f = f64::INFINITY;
            let mut max_e: f64 = 0.0;
            for id in ids {
                let rows: Vec<usize> = (0..n).filter(|&k| measuring[k] == id as f64).collect();
                // The second half of the hold: the contact has settled.
                let settled = &rows[rows.len() / 2..];
                if settled.is_empty() {
                    continue;
                }
                let f = settled.iter().map(|&k| force[k]).sum::<f64>() / settled.len() as f64;
                let target = targets.get(id).copied().unwrap_or_else(Vector3::zeros);
                let e = settled
                    .iter()
                    .map(|&k| {
                        let d = vec3(log, "tip_", "_m", k) - target;
                        (d - nrm * d.dot(&nrm)).norm()
                    })
                    .sum::<f64>()
                    / settled.len() as f64;
                min_f = min_f.min(f);
                max_e = max_e.max(e);
                contacts.push(json!({"force_n": f, "position_error_m": e}));
            }
            m.insert("ndt_contacts".into(), (contacts.len() as f64).into());
            m.insert("contacts".into(), Value::Array(contacts));
            m.insert(
                "min_ndt_contact_force_n".into(),
                if min_f.is_finite() { min_f } else { 0.0 }.into(),
            );
            m.insert("max_ndt_position_error_m".into(), max_e.into());
        }
        ScenarioKind::ForceEval => {
            let mut fe = [Vec::new(), Vec::new(), Vec::new()];
            for k in 0..n {
                for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                    fe[a].push(
                        col(log, &format!("est_f{axis}_n"))[k] - col(log, &format!("ext_f{axis}_n"))[k],
                    );
                }
            }
            let f_rmse: Vec<f64> = fe.iter().map(|e| rms(e)).collect();
            m.insert("force_rmse_n".into(), json!(f_rmse));
            m.insert("max_force_rmse_n".into(), f_rmse.iter().copied().fold(0.0, f64::max).into());
            let mut pose = Map::new();
            for (key, a, b, angle) in [
                ("x_m", "est_x_m", "true_x_m", false),
                ("y_m", "est_y_m", "true_y_m", false),
                ("z_m", "est_z_m", "true_z_m", false),
                ("roll_rad", "est_roll_rad", "true_roll_rad", true),
                ("pitch_rad", "est_pitch_rad", "true_pitch_rad", true),
                ("yaw_rad", "est_yaw_rad", "true_yaw_rad", true),
            ] {
                let e: Vec<f64> = col(log, a)
                    .iter()
                    .zip(col(log, b))
                    .map(|(x, y)| if angle { wrap(x - y) } else { x - y })
                    .collect();
                pose.insert(key.into(), rms(&e).into());
            }
            m.insert("pose_rmse".into(), Value::Object(pose));
            let mean_f = if contact_rows.is_empty() {
                0.0
            } else {
                contact_rows.iter().map(|&k| force[k]).sum::<f64>() / contact_rows.len() as f64
            };
            m.insert("mean_contact_force_n".into(), mean_f.into());
        }
        ScenarioKind::TofServoing | ScenarioKind::Custom => {}
    }
}
