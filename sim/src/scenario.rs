//! Scenario files: a simulated experiment described in TOML.
//!
//! A scenario names the vehicle (overrides of the paper's), the controller preset, the state
//! estimation mode, the environment, disturbances, faults, the task (hold a pose, follow
//! waypoints, or servo on an unknown surface with the ToF camera) and the assertions that
//! decide whether the run passes. Every table has `deny_unknown_fields`: a misspelt key is an
//! error naming it. See `examples/` and the built-in scenarios in `scenarios/`.

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use omav_model::Vehicle;
use serde::{Deserialize, Serialize};

use crate::actuators::ActuatorFault;
use crate::camera::TofNoiseConfig;
use crate::disturbance::Disturbances;
use crate::environment::SurfaceConfig;
use crate::sensors::{EstimationMode, ForceSensorConfig, StateSensorConfig};
use crate::world::PhysicsConfig;
pub use omav_impedance::Setpoint;

/// What a scenario is an instance of: selects the kind-specific metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioKind {
    /// Hold a pose while a rope pulls at the tool tip (paper V-B).
    RopePull,
    /// Draw on a wall in and out of contact (paper V-C).
    PushAndSlide,
    /// Servo on an unknown surface with the ToF camera (paper V-D).
    TofServoing,
    /// Contact points on a concrete block (paper V-E).
    ContactNdt,
    /// In and out of contact with a force sensor (paper V-F).
    ForceEval,
    /// A user's test: common metrics only.
    #[default]
    Custom,
}

/// Errors of a scenario file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// TOML syntax, unknown key or wrong type.
    #[error("scenario {file}: {message}")]
    Parse {
        /// File name.
        file: String,
        /// Parser message (names the key and line).
        message: String,
    },
    /// A value out of its domain.
    #[error("scenario {name}: {field}: {message}")]
    Invalid {
        /// Scenario name.
        name: String,
        /// Field path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The vehicle override is invalid.
    #[error("scenario {name}: vehicle: {source}")]
    Vehicle {
        /// Scenario name.
        name: String,
        /// The model's error.
        source: omav_model::ModelError,
    },
}

/// State estimation selection: the mode's defaults, with optional overrides.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimationSection {
    /// External (motion capture) or on-board (VIO with drift).
    pub mode: EstimationMode,
    /// Position white noise, m.
    pub position_noise_m: Option<f64>,
    /// Position random-walk drift, m/sqrt(s).
    pub position_drift_m_sqrt_s: Option<f64>,
    /// Yaw random-walk drift, rad/sqrt(s).
    pub yaw_drift_rad_sqrt_s: Option<f64>,
    /// Latency, s.
    pub latency_s: Option<f64>,
}

impl EstimationSection {
    /// The sensor configuration: the mode's defaults with the overrides applied.
    #[must_use]
    pub fn sensor_config(&self) -> StateSensorConfig {
        let mut c = StateSensorConfig::for_mode(self.mode);
        if let Some(v) = self.position_noise_m {
            c.position_noise_m = v;
        }
        if let Some(v) = self.position_drift_m_sqrt_s {
            c.position_drift_m_sqrt_s = v;
        }
        if let Some(v) = self.yaw_drift_rad_sqrt_s {
            c.yaw_drift_rad_sqrt_s = v;
        }
        if let Some(v) = self.latency_s {
            c.latency_s = v;
        }
        c
    }
}

/// The ToF camera.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSection {
    /// Render frames (at the vehicle's camera rate); the surface task needs it.
    pub enabled: bool,
    /// Noise model.
    pub noise: TofNoiseConfig,
}

/// A fault injected at a time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedFault {
    /// When, s.
    pub time_s: f64,
    /// What fails.
    pub fault: ActuatorFault,
    /// Whether the allocator is told (it reconfigures around a failed rotor or group).
    #[serde(default = "yes")]
    pub detected: bool,
}

fn yes() -> bool {
    true
}

/// Start of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StartSection {
    /// Body origin, world frame, m.
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw (extrinsic x-y-z, i.e. `R = Rz(yaw) Ry(pitch) Rx(roll)`), rad.
    pub rpy_rad: [f64; 3],
}

impl Default for StartSection {
    fn default() -> Self {
        Self {
            position_m: [0.0, 0.0, 1.0],
            rpy_rad: [0.0; 3],
        }
    }
}

/// Rotation of roll, pitch, yaw (rad): `Rz(yaw) Ry(pitch) Rx(roll)`.
#[must_use]
pub fn rotation_rpy(rpy: &[f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).into_inner()
}

/// Which point the waypoints place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaypointFrame {
    /// The body origin.
    #[default]
    Body,
    /// The tool tip.
    Tool,
}

/// A pose at a time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// When the pose is reached, s.
    pub time_s: f64,
    /// Position (body origin or tool tip, see `frame`), world frame, m.
    pub position_m: [f64; 3],
    /// Body attitude as roll, pitch, yaw, rad.
    #[serde(default)]
    pub rpy_rad: [f64; 3],
    /// Marks a measurement or contact window for the metrics (e.g. an NDT point).
    #[serde(default)]
    pub measure: bool,
}

/// The surface-servoing task (paper V-D): approach the surface seen by the ToF camera, align,
/// contact, slide, leave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceTask {
    /// Time to start the approach, s.
    pub start_s: f64,
    /// How long to slide, s.
    pub slide_duration_s: f64,
    /// Slide speed, m/s.
    pub slide_speed_m_s: f64,
    /// Slide direction in the tool frame (x_t, y_t), unit.
    pub slide_direction_tool: [f64; 2],
    /// Depth of the set point behind the surface, m.
    pub push_depth_m: f64,
    /// Tool-tip goal of the approach, world frame, m: a point in front of the surface that
    /// the start pose faces. `None`: the start tool tip (wait there for stable estimates).
    pub approach_tool_goal_m: Option<[f64; 3]>,
    /// Approach keeping the start attitude instead of levelling (the planner's
    /// `phases.approach_keep_attitude`): a start that already faces a ceiling keeps the camera
    /// on it; levelling would turn the 30 deg tool toward the floor.
    pub approach_keep_attitude: bool,
    /// Speed bound of the planner's tool-tip trajectories (approach, align, contact push,
    /// leave), m/s; must exceed the slide speed. `None`: the planner's default (0.5 m/s).
    /// The contact push is planned to a point behind the surface, so the tool meets the
    /// surface near this speed.
    pub max_speed_m_s: Option<f64>,
}

impl Default for SurfaceTask {
    fn default() -> Self {
        Self {
            start_s: 1.0,
            slide_duration_s: 3.2,
            slide_speed_m_s: 0.17,
            slide_direction_tool: [1.0, 0.0],
            push_depth_m: 0.1,
            approach_tool_goal_m: None,
            approach_keep_attitude: false,
            max_speed_m_s: None,
        }
    }
}

/// The task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Task {
    /// Hold the start pose.
    Hold,
    /// Follow waypoints with minimum-jerk segments (stopping at each).
    Waypoints {
        /// Which point the waypoints place.
        #[serde(default)]
        frame: WaypointFrame,
        /// The waypoints, in time order; the first is held before its time.
        points: Vec<Waypoint>,
    },
    /// Servo on the surface seen by the ToF camera.
    Surface(SurfaceTask),
}

/// A limit on a metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AssertionConfig {
    /// A numeric metric of `metrics.json` (e.g. `max_contact_force_n`).
    pub metric: String,
    /// The metric must be at most this.
    #[serde(default)]
    pub max: Option<f64>,
    /// The metric must be at least this.
    #[serde(default)]
    pub min: Option<f64>,
    /// Why (shown in reports).
    #[serde(default)]
    pub note: String,
}

/// A scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name (file and directory names use it).
    pub name: String,
    /// What the scenario reproduces or tests.
    #[serde(default)]
    pub description: String,
    /// Kind: selects extra metrics.
    #[serde(default)]
    pub kind: ScenarioKind,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seed of every random process.
    #[serde(default)]
    pub seed: u64,
    /// Allocation strategy (`pinv`, `clarabel`, `osqp`, `realtime`).
    #[serde(default = "default_strategy")]
    pub strategy: String,
    /// Log rate, Hz.
    #[serde(default = "default_log_rate")]
    pub log_rate_hz: f64,
    /// Vehicle: overrides of the paper's vehicle (same keys as a vehicle file).
    #[serde(default)]
    pub vehicle: Vehicle,
    /// Physics settings and model errors.
    #[serde(default)]
    pub physics: PhysicsConfig,
    /// Controller: an `omav-impedance` configuration table, `preset = "name"` (Table III)
    /// plus any keys it overrides (e.g. `[controller.gains]`). The preset's tool angle
    /// `phi_t` is applied to the vehicle.
    #[serde(default)]
    pub controller: toml::Table,
    /// State estimation.
    #[serde(default)]
    pub estimation: EstimationSection,
    /// ToF camera.
    #[serde(default)]
    pub camera: CameraSection,
    /// Force sensor on the surfaces marked `force_sensor`.
    #[serde(default)]
    pub force_sensor: ForceSensorConfig,
    /// Environment.
    #[serde(default)]
    pub surfaces: Vec<SurfaceConfig>,
    /// Disturbances.
    #[serde(default)]
    pub disturbances: Disturbances,
    /// Faults.
    #[serde(default)]
    pub faults: Vec<TimedFault>,
    /// Start pose.
    #[serde(default)]
    pub start: StartSection,
    /// Task.
    pub task: Task,
    /// Assertions.
    #[serde(default)]
    pub assertions: Vec<AssertionConfig>,
}

fn default_strategy() -> String {
    "realtime".into()
}

fn default_log_rate() -> f64 {
    100.0
}

/// The most rows a run's log may hold: `duration_s` times the log rate (at most the physics
/// rate). A million rows of the runner's 64 columns are about 0.5 GB, held in memory until
/// the run writes them; a longer run must log more sparsely.
pub const MAX_LOG_ROWS: f64 = 1e6;

impl Scenario {
    /// Parses and validates a scenario; `file` names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the key or field.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let s: Self = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.into(),
            message: e.to_string(),
        })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads a scenario file.
    ///
    /// # Errors
    /// [`ScenarioError::Parse`] for an unreadable file, or any validation error.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Parse {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    fn invalid(&self, field: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            name: self.name.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// The controller configuration of the `[controller]` table.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] with the impedance crate's message.
    pub fn impedance_config(&self) -> Result<omav_impedance::ImpedanceConfig, ScenarioError> {
        omav_impedance::ImpedanceConfig::from_toml_str(&self.controller.to_string())
            .map_err(|e| self.invalid("controller", e.to_string()))
    }

    /// The vehicle of the run: the `[vehicle]` overrides with the controller's tool angle.
    ///
    /// # Errors
    /// As [`Scenario::impedance_config`].
    pub fn run_vehicle(&self) -> Result<Vehicle, ScenarioError> {
        let mut v = self.vehicle.clone();
        self.impedance_config()?.apply_tool_angle(&mut v);
        Ok(v)
    }

    /// Checks values that serde cannot.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.trim().is_empty()
            || self
                .name
                .chars()
                .any(|c| !(c.is_ascii_alphanumeric() || c == '-' || c == '_'))
        {
            return Err(self.invalid("name", "use letters, digits, '-' and '_' only"));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(self.invalid("duration_s", "must be > 0 and finite"));
        }
        if !(self.log_rate_hz.is_finite() && self.log_rate_hz > 0.0) {
            return Err(self.invalid("log_rate_hz", "must be > 0 and finite"));
        }
        self.impedance_config()?;
        self.vehicle
            .validate()
            .map_err(|source| ScenarioError::Vehicle {
                name: self.name.clone(),
                source,
            })?;
        let p = &self.physics;
        if !(p.rate_hz.is_finite() && p.rate_hz >= self.vehicle.control_rate_hz) {
            return Err(self.invalid(
                "physics.rate_hz",
                format!(
                    "must be finite and at least the control rate ({} Hz)",
                    self.vehicle.control_rate_hz
                ),
            ));
        }
        let rows = self.duration_s * self.log_rate_hz.min(p.rate_hz);
        if rows > MAX_LOG_ROWS {
            return Err(self.invalid(
                "duration_s",
                format!(
                    "{} s logged at {} Hz is {rows:.3e} log rows, more than the {MAX_LOG_ROWS:.0} \
                     a run holds: shorten duration_s or lower log_rate_hz",
                    self.duration_s,
                    self.log_rate_hz.min(p.rate_hz)
                ),
            ));
        }
        if !(p.mass_error.is_finite() && p.mass_error > -0.5 && p.mass_error < 1.0) {
            return Err(self.invalid("physics.mass_error", "must lie in (-0.5, 1.0)"));
        }
        if p.com_offset_body_m.iter().any(|x| !x.is_finite()) {
            return Err(self.invalid("physics.com_offset_body_m", "must be finite"));
        }
        for (k, f) in self.faults.iter().enumerate() {
            if !(f.time_s.is_finite() && f.time_s >= 0.0) {
                return Err(self.invalid(&format!("faults[{k}].time_s"), "must be >= 0"));
            }
            let n = self.vehicle.group_count();
            let arm = match f.fault {
                ActuatorFault::RotorFailed { arm, rotor } => {
                    if arm < n && rotor >= self.vehicle.arms[arm].rotors.len() {
                        return Err(self.invalid(
                            &format!("faults[{k}].fault.rotor"),
                            format!(
                                "arm {arm} has {} rotors",
                                self.vehicle.arms[arm].rotors.len()
                            ),
                        ));
                    }
                    arm
                }
                ActuatorFault::GroupFailed { arm } | ActuatorFault::ServoStuck { arm } => arm,
            };
            if arm >= n {
                return Err(self.invalid(
                    &format!("faults[{k}].fault.arm"),
                    format!("the vehicle has {n} arms"),
                ));
            }
        }
        for (k, pull) in self.disturbances.pulls.iter().enumerate() {
            if !(pull.start_s.is_finite() && pull.end_s.is_finite() && pull.end_s > pull.start_s) {
                return Err(self.invalid(
                    &format!("disturbances.pulls[{k}]"),
                    "end_s must be after start_s",
                ));
            }
            if pull.force_n.iter().any(|x| !x.is_finite()) {
                return Err(self.invalid(
                    &format!("disturbances.pulls[{k}].force_n"),
                    "must be finite",
                ));
            }
        }
        match &self.task {
            Task::Hold => {}
            Task::Waypoints { points, .. } => {
                if points.is_empty() {
                    return Err(self.invalid("task.points", "needs at least one waypoint"));
                }
                let mut last = f64::NEG_INFINITY;
                for (k, w) in points.iter().enumerate() {
                    if !w.time_s.is_finite() || w.time_s <= last {
                        return Err(self.invalid(
                            &format!("task.points[{k}].time_s"),
                            "waypoint times must increase",
                        ));
                    }
                    last = w.time_s;
                    if w.position_m
                        .iter()
                        .chain(&w.rpy_rad)
                        .any(|x| !x.is_finite())
                    {
                        return Err(self.invalid(&format!("task.points[{k}]"), "must be finite"));
                    }
                }
            }
            Task::Surface(s) => {
                if !self.camera.enabled {
                    return Err(
                        self.invalid("camera.enabled", "the surface task needs the ToF camera")
                    );
                }
                let d = s.slide_direction_tool;
                if d[0].hypot(d[1]) <= 1e-6 || !d[0].is_finite() || !d[1].is_finite() {
                    return Err(self.invalid("task.slide_direction_tool", "must be non-zero"));
                }
                if let Some(v) = s.max_speed_m_s
                    && !(v.is_finite() && v > s.slide_speed_m_s)
                {
                    return Err(self.invalid(
                        "task.max_speed_m_s",
                        format!("must be finite and above slide_speed_m_s, got {v}"),
                    ));
                }
                if s.approach_tool_goal_m
                    .is_some_and(|g| g.iter().any(|x| !x.is_finite()))
                {
                    return Err(self.invalid("task.approach_tool_goal_m", "must be finite"));
                }
                for (f, v) in [
                    ("task.start_s", s.start_s),
                    ("task.slide_speed_m_s", s.slide_speed_m_s),
                    ("task.slide_duration_s", s.slide_duration_s),
                    ("task.push_depth_m", s.push_depth_m),
                ] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(self.invalid(f, "must be >= 0 and finite"));
                    }
                }
            }
        }
        for (k, a) in self.assertions.iter().enumerate() {
            if a.max.is_none() && a.min.is_none() {
                return Err(self.invalid(&format!("assertions[{k}]"), "give max, min or both"));
            }
        }
        Ok(())
    }
}

/// The kinematic reference of the body at one time: the impedance controller's set point
/// (pose, velocity and acceleration) and whether a measurement window is open.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// The set point of the body origin.
    pub setpoint: Setpoint,
    /// Inside a waypoint marked `measure` (held at that waypoint).
    pub measuring: Option<usize>,
}

/// Minimum-jerk profile `s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5` and its first two derivatives
/// with respect to `tau`.
fn min_jerk(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        t3 * (10.0 - 15.0 * t + 6.0 * t2),
        30.0 * t2 * (1.0 - t) * (1.0 - t),
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    )
}

/// Waypoints interpolated with minimum-jerk segments in position and along the SO(3) geodesic
/// in attitude, stopping at each waypoint.
#[derive(Debug, Clone)]
pub struct WaypointTrajectory {
    points: Vec<Waypoint>,
    start: Setpoint,
    /// Body pose of each waypoint, and the rotation vector from the previous pose (the
    /// start for the first) to it: computed once, read at every control tick.
    targets: Vec<(Vector3<f64>, Matrix3<f64>, Vector3<f64>)>,
}

impl WaypointTrajectory {
    /// A trajectory from the start pose through the points; `tip_body_m` places the tool tip.
    #[must_use]
    pub fn new(
        frame: WaypointFrame,
        points: Vec<Waypoint>,
        tip_body_m: Vector3<f64>,
        start_position_m: Vector3<f64>,
        start_attitude: Matrix3<f64>,
    ) -> Self {
        let start = Setpoint::hold(start_position_m, start_attitude);
        let body_point = |w: &Waypoint| {
            let r = rotation_rpy(&w.rpy_rad);
            let p = Vector3::from(w.position_m);
            match frame {
                WaypointFrame::Body => (p, r),
                WaypointFrame::Tool => (p - r * tip_body_m, r),
            }
        };
        let mut prev = start.attitude;
        let targets = points
            .iter()
            .map(|w| {
                let (p, r) = body_point(w);
                // Rotation along the geodesic in the start frame of the segment.
                let rel = omav_model::so3::log_so3(&(prev.transpose() * r));
                prev = r;
                (p, r, rel)
            })
            .collect();
        Self {
            points,
            start,
            targets,
        }
    }

    /// The reference at time `t` (s).
    #[must_use]
    pub fn at(&self, t: f64) -> Reference {
        let still = |p: Vector3<f64>, r: Matrix3<f64>, measuring| Reference {
            setpoint: Setpoint::hold(p, r),
            measuring,
        };
        // Segment k goes from waypoint k-1 (or the start pose) to waypoint k.
        let mut prev_t = 0.0;
        let mut prev = (self.start.position_m, self.start.attitude);
        for (k, (w, &(tp, tr, rel))) in self.points.iter().zip(&self.targets).enumerate() {
            let target = (tp, tr);
            if t < w.time_s {
                let dur = w.time_s - prev_t;
                let tau = ((t - prev_t) / dur).clamp(0.0, 1.0);
                let (s, ds, dds) = min_jerk(tau);
                let (ds, dds) = (ds / dur, dds / (dur * dur));
                let dp = target.0 - prev.0;
                let r = prev.1 * omav_model::so3::exp_so3(&(rel * s));
                return Reference {
                    setpoint: Setpoint {
                        position_m: prev.0 + dp * s,
                        velocity_m_s: dp * ds,
                        acceleration_m_s2: dp * dds,
                        attitude: r,
                        // exp(rel s) commutes with rel: the body rate is rel * ds.
                        angular_velocity_rad_s: rel * ds,
                        angular_acceleration_rad_s2: rel * dds,
                    },
                    measuring: None,
                };
            }
            prev_t = w.time_s;
            prev = target;
            // A waypoint marked `measure` followed by one at the same place opens a
            // measurement window: the set point holds still until the next waypoint's time.
            if w.measure
                && let Some(next) = self.points.get(k + 1)
                && t < next.time_s
                && self.targets[k + 1].0 == target.0
            {
                return still(target.0, target.1, Some(k));
            }
        }
        still(prev.0, prev.1, None)
    }
}

/// The attitude quaternion of a rotation matrix (helper for logs).
#[must_use]
pub fn quat_of(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_segments_reach_waypoints_smoothly() {
        let traj = WaypointTrajectory::new(
            WaypointFrame::Body,
            vec![
                Waypoint {
                    time_s: 2.0,
                    position_m: [1.0, 0.0, 1.0],
                    rpy_rad: [0.0, 0.0, 0.5],
                    measure: false,
                },
                Waypoint {
                    time_s: 4.0,
                    position_m: [1.0, 1.0, 1.0],
                    rpy_rad: [0.0, 0.0, 0.5],
                    measure: false,
                },
            ],
            Vector3::new(0.6, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
            Matrix3::identity(),
        );
        let r = traj.at(2.0).setpoint;
        assert!((r.position_m - Vector3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
        assert!(r.velocity_m_s.norm() < 1e-12);
        let mid = traj.at(1.0).setpoint;
        // Peak speed of a minimum-jerk segment: 1.875 * distance / duration.
        assert!((mid.velocity_m_s.x - 1.875 * 1.0 / 2.0).abs() < 1e-12);
        assert!((mid.angular_velocity_rad_s.z - 1.875 * 0.5 / 2.0).abs() < 1e-12);
        // Velocity is the derivative of position.
        let h = 1e-6;
        let fd = (traj.at(1.3 + h).setpoint.position_m - traj.at(1.3 - h).setpoint.position_m)
            / (2.0 * h);
        assert!((fd - traj.at(1.3).setpoint.velocity_m_s).norm() < 1e-6);
        let end = traj.at(10.0).setpoint;
        assert!((end.position_m - Vector3::new(1.0, 1.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn tool_frame_waypoints_place_the_tip() {
        let tip = Vector3::new(0.6, 0.0, 0.0);
        let traj = WaypointTrajectory::new(
            WaypointFrame::Tool,
            vec![Waypoint {
                time_s: 1.0,
                position_m: [2.0, 0.0, 1.0],
                rpy_rad: [0.0, 0.0, 0.0],
                measure: false,
            }],
            tip,
            Vector3::new(0.0, 0.0, 1.0),
            Matrix3::identity(),
        );
        let r = traj.at(5.0).setpoint;
        assert!((r.position_m + r.attitude * tip - Vector3::new(2.0, 0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_scenarios_name_the_field() {
        let ok = "name = \"t\"\nduration_s = 1.0\n[task]\nkind = \"hold\"\n";
        Scenario::from_toml_str(ok, "t.toml").unwrap();
        let e = Scenario::from_toml_str(&ok.replace("duration_s", "durration_s"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("durration_s"), "{e}");
        let e = Scenario::from_toml_str(&ok.replace("1.0", "-1.0"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_s"), "{e}");
        // A run whose log would not fit in memory is refused before it starts (it aborted
        // allocating 800 TB), and the same length logged sparsely enough is accepted.
        let e = Scenario::from_toml_str(&ok.replace("1.0", "1e12"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration_s") && e.contains("log_rate_hz"), "{e}");
        let long = ok
            .replace("1.0", "20000.0")
            .replace("[task]", "log_rate_hz = 10.0\n[task]");
        Scenario::from_toml_str(&long, "t.toml").unwrap();
        let e = Scenario::from_toml_str(&long.replace("10.0", "100.0"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("2.000e6 log rows"), "{e}");
        let bad_fault = format!(
            "{ok}[[faults]]\ntime_s = 1.0\nfault = {{ kind = \"group_failed\", arm = 9 }}\n"
        );
        let e = Scenario::from_toml_str(&bad_fault, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("faults[0].fault.arm"), "{e}");
        let bad_vehicle = format!("{ok}[vehicle]\nmass_kg = -2.0\n");
        let e = Scenario::from_toml_str(&bad_vehicle, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mass_kg"), "{e}");
        let bad_assert = format!("{ok}[[assertions]]\nmetric = \"max_contact_force_n\"\n");
        let e = Scenario::from_toml_str(&bad_assert, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("assertions[0]"), "{e}");
    }
}
