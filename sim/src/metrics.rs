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

/// Mean and standard deviation; NaN for an empty set.
fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / v.len() as f64;
    (mean, var.sqrt())
}

/// Three log columns `{prefix}x{suffix}`, `..y..`, `..z..` looked up once, read as vectors.
struct Xyz<'a>([&'a [f64]; 3]);

impl<'a> Xyz<'a> {
    fn new(log: &'a Log, prefix: &str, suffix: &str) -> Self {
        let c = |a: &str| col(log, &format!("{prefix}{a}{suffix}"));
        Self([c("x"), c("y"), c("z")])
    }

    /// Row `k` (NaN where a column is missing).
    fn at(&self, k: usize) -> Vector3<f64> {
        let v = |c: &[f64]| c.get(k).copied().unwrap_or(f64::NAN);
        Vector3::new(v(self.0[0]), v(self.0[1]), v(self.0[2]))
    }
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
        col(log, "attitude_error_rad")
            .iter()
            .copied()
            .fold(0.0, f64::max)
            .into(),
    );
    m.insert("contact_time_s".into(), contact_time.into());
    let true_m = Xyz::new(log, "true_", "_m");
    let sp_m = Xyz::new(log, "sp_", "_m");
    let tip_m = Xyz::new(log, "tip_", "_m");
    let pos_err = (0..n)
        .map(|k| (true_m.at(k) - sp_m.at(k)).norm())
        .fold(0.0, f64::max);
    m.insert("max_position_error_m".into(), pos_err.into());
    match s.kind {
        ScenarioKind::RopePull => {
            let p0 = Vector3::from(s.start.position_m);
            let yaw0 = s.start.rpy_rad[2];
            let mut dev: f64 = 0.0;
            let mut yaw_dev: f64 = 0.0;
            let mut torque: f64 = 0.0;
            let true_yaw = col(log, "true_yaw_rad");
            let ext_t = Xyz::new(log, "ext_t", "_nm");
            for (k, yaw) in true_yaw.iter().enumerate().take(n) {
                dev = dev.max((true_m.at(k) - p0).norm());
                yaw_dev = yaw_dev.max(wrap(yaw - yaw0).abs());
                torque = torque.max(ext_t.at(k).norm());
            }
            m.insert("max_position_deviation_m".into(), dev.into());
            m.insert("max_yaw_deviation_rad".into(), yaw_dev.into());
            m.insert(
                "peak_pull_force_n".into(),
                col(log, "rope_force_n")
                    .iter()
                    .copied()
                    .fold(0.0, f64::max)
                    .into(),
            );
            m.insert("peak_pull_torque_nm".into(), torque.into());
        }
        ScenarioKind::PushAndSlide => {
            let nrm = work_plane_normal(s).unwrap_or(-Vector3::x());
            let tip_b = v.tool_tip_body_m();
            let mut errs = Vec::new();
            let [qw, qx, qy, qz] = ["sp_qw", "sp_qx", "sp_qy", "sp_qz"].map(|c| col(log, c));
            for &k in &contact_rows {
                let tip = tip_m.at(k);
                let sp = sp_m.at(k);
                let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    qw[k], qx[k], qy[k], qz[k],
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
            // Consistency of the force while drawing: the spread of the normal force once
            // the impact of each touchdown has settled (2 s after the contact begins).
            let time = col(log, "time_s");
            let mut onset = f64::NEG_INFINITY;
            let mut settled = Vec::new();
            for k in 0..n {
                if contact[k] > 0.5 {
                    if k == 0 || contact[k - 1] <= 0.5 {
                        onset = time[k];
                    }
                    if time[k] - onset >= 2.0 {
                        settled.push(force[k]);
                    }
                }
            }
            let (mean_s, std_s) = mean_std(&settled);
            m.insert("settled_contact_force_mean_n".into(), mean_s.into());
            m.insert("settled_contact_force_std_n".into(), std_s.into());
            m.insert(
                "settled_contact_force_cv".into(),
                if mean_s > 0.0 {
                    std_s / mean_s
                } else {
                    f64::NAN
                }
                .into(),
            );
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
                        let d = tip_m.at(k) - target;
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
            let (est_f, ext_f) = (Xyz::new(log, "est_f", "_n"), Xyz::new(log, "ext_f", "_n"));
            for k in 0..n {
                for (a, e) in fe.iter_mut().enumerate() {
                    e.push(est_f.0[a][k] - ext_f.0[a][k]);
                }
            }
            let f_rmse: Vec<f64> = fe.iter().map(|e| rms(e)).collect();
            m.insert("force_rmse_n".into(), json!(f_rmse));
            m.insert(
                "max_force_rmse_n".into(),
                f_rmse.iter().copied().fold(0.0, f64::max).into(),
            );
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
        ScenarioKind::TofServoing => tof_servoing_metrics(log, dt, m),
        ScenarioKind::Custom => {}
    }
}

/// Phase numbers of the runner's `planner_phase` column.
const PHASE_SLIDE: f64 = 4.0;
const PHASE_LEAVE: f64 = 5.0;

/// Metrics of the ToF servoing experiment (paper V-D), from the log columns `tip_*_m`,
/// `in_contact` (the true contact force is positive), `planner_phase`, `fit_count` and
/// `normal_error_rad`; `dt` is the log period, s.
///
/// - `surface_path_length_m`: length of the true tool-tip path over consecutive rows in
///   contact;
/// - `mean_surface_speed_m_s`: path length in contact during the slide phase over the time
///   in contact during the slide;
/// - `contact_lost_s`: time out of contact between the first contact and the start of the
///   leave phase after it (the end of the log if there is none); NaN without contact;
/// - `normal_error_rad` RMS and max over the valid fits (one sample per fit, `fit_count`
///   increments), the error being the angle between the estimated and the true normal where
///   the true tool axis meets the surface.
pub fn tof_servoing_metrics(log: &Log, dt: f64, m: &mut Map<String, Value>) {
    let n = log.len();
    let contact = col(log, "in_contact");
    let phase = col(log, "planner_phase");
    let in_c = |k: usize| contact.get(k).is_some_and(|c| *c > 0.5);
    let is_slide = |k: usize| phase.get(k).is_some_and(|p| *p == PHASE_SLIDE);
    let tip_m = Xyz::new(log, "tip_", "_m");
    let mut path = 0.0;
    let mut slide_path = 0.0;
    let mut slide_contact_s = 0.0;
    for k in 0..n {
        if in_c(k) && is_slide(k) {
            slide_contact_s += dt;
        }
        if k > 0 && in_c(k) && in_c(k - 1) {
            let step = (tip_m.at(k) - tip_m.at(k - 1)).norm();
            path += step;
            if is_slide(k) && is_slide(k - 1) {
                slide_path += step;
            }
        }
    }
    m.insert("surface_path_length_m".into(), path.into());
    m.insert("slide_path_length_m".into(), slide_path.into());
    m.insert("slide_contact_time_s".into(), slide_contact_s.into());
    let speed = if slide_contact_s > 0.0 {
        slide_path / slide_contact_s
    } else {
        0.0
    };
    m.insert("mean_surface_speed_m_s".into(), speed.into());
    let lost = match (0..n).find(|&k| in_c(k)) {
        Some(k0) => {
            let k1 = (k0..n)
                .find(|&k| phase.get(k).is_some_and(|p| *p == PHASE_LEAVE))
                .unwrap_or(n);
            let drift =
                (Xyz::new(log, "est_", "_m").at(k0) - Xyz::new(log, "true_", "_m").at(k0)).norm();
            m.insert("estimate_error_at_first_contact_m".into(), drift.into());
            (k0..k1).filter(|&k| !in_c(k)).count() as f64 * dt
        }
        None => f64::NAN,
    };
    m.insert("contact_lost_s".into(), lost.into());
    let fits = col(log, "fit_count");
    let err = col(log, "normal_error_rad");
    let mut samples = Vec::new();
    let mut last = 0.0;
    for k in 0..n.min(fits.len()).min(err.len()) {
        if fits[k] > last {
            last = fits[k];
            if err[k].is_finite() {
                samples.push(err[k]);
            }
        }
    }
    m.insert("normal_error_rms_rad".into(), rms(&samples).into());
    m.insert(
        "max_normal_error_rad".into(),
        samples.iter().copied().fold(f64::NAN, f64::max).into(),
    );
    m.insert("normal_error_samples".into(), (samples.len() as f64).into());
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made log: approach (rows 0-99), contact push with a 5-row bounce (100-149),
    /// slide at 0.15 m/s (150-349), leave touching for 10 rows (350-399); a fit every 20
    /// rows with errors alternating 0.01 and 0.03 rad, one of them without a true normal.
    #[test]
    fn tof_servoing_metrics_follow_their_definitions() {
        #[rustfmt::skip]
        let names = [
            "time_s", "tip_x_m", "tip_y_m", "tip_z_m", "in_contact", "planner_phase", "fit_count",
            "normal_error_rad", "est_x_m", "est_y_m", "est_z_m", "true_x_m", "true_y_m",
            "true_z_m",
        ];
        let mut log = Log::new(names.iter().map(|s| (*s).to_string()).collect());
        let dt = 0.01;
        for k in 0..400usize {
            let phase = match k {
                0..100 => 1.0,
                100..150 => 3.0,
                150..350 => 4.0,
                _ => 5.0,
            };
            let contact = (100..360).contains(&k) && !(105..110).contains(&k);
            let x = 1.0 + 0.15 * dt * (k.clamp(150, 349) - 150) as f64;
            let fit = (k / 20 + 1) as f64;
            let err = match k / 20 {
                3 => f64::NAN,
                j if j % 2 == 0 => 0.01,
                _ => 0.03,
            };
            #[rustfmt::skip]
            log.push(&[
                k as f64 * dt, x, 0.0, 4.0, f64::from(u8::from(contact)), phase, fit, err,
                0.03, 0.04, 2.0, 0.0, 0.0, 2.0,
            ]);
        }
        let mut m = Map::new();
        tof_servoing_metrics(&log, dt, &mut m);
        let get = |k: &str| m[k].as_f64().unwrap();
        // 199 moving steps of 1.5 mm, all in contact and in the slide.
        assert!((get("surface_path_length_m") - 199.0 * 0.0015).abs() < 1e-12);
        assert!((get("slide_path_length_m") - 199.0 * 0.0015).abs() < 1e-12);
        assert!((get("slide_contact_time_s") - 2.0).abs() < 1e-9);
        assert!((get("mean_surface_speed_m_s") - 199.0 * 0.0015 / 2.0).abs() < 1e-12);
        // The bounce: 5 rows out of contact after the first contact, before the leave.
        assert!((get("contact_lost_s") - 0.05).abs() < 1e-9);
        assert!((get("estimate_error_at_first_contact_m") - 0.05).abs() < 1e-12);
        // 20 fits, one without a true normal: 10 of 0.01 and 9 of 0.03 rad.
        assert_eq!(get("normal_error_samples"), 19.0);
        let rms = ((10.0 * 0.01f64.powi(2) + 9.0 * 0.03f64.powi(2)) / 19.0).sqrt();
        assert!((get("normal_error_rms_rad") - rms).abs() < 1e-12);
        assert!((get("max_normal_error_rad") - 0.03).abs() < 1e-12);

        // No contact at all: contact_lost_s is null, so a bound on it fails.
        let mut quiet = Log::new(names.iter().map(|s| (*s).to_string()).collect());
        quiet.push(&[0.0; 14]);
        let mut m = Map::new();
        tof_servoing_metrics(&quiet, dt, &mut m);
        assert!(m["contact_lost_s"].is_null());
        assert_eq!(m["surface_path_length_m"].as_f64(), Some(0.0));
    }
}
