//! The closed-loop runner: planner (or waypoints) -> impedance controller -> allocation ->
//! actuators -> plant, with the momentum estimator reading the *estimated* state, each at its
//! rate, and everything recorded at a fixed log rate.
//!
//! Rates: physics at `physics.rate_hz` (1 kHz by default, sub-stepped in contact); the state
//! estimate at its sensor rate; controller, estimator and allocator at the vehicle's
//! `control_rate_hz` (250 Hz); the ToF camera and the surface planner at the camera rate
//! (5 Hz); the log at `log_rate_hz`.
//!
//! The estimator is fed the wrench the allocator reports as achieved by its commands (the
//! commanded actuator wrench, as on the real vehicle); the plant feels the actuators' actual,
//! lagged output. Faults marked `detected` are reported to the allocator at once (an ideal
//! fault detector), so it reconfigures around them.
//!
//! The surface task (paper V-D) closes the loop through perception only: every ToF frame
//! (rendered from the true pose) becomes an organized `omav_perception::PointCloud`, the
//! robust plane fit on the tool axis gives a [`omav_perception::SurfaceEstimate`] in the camera
//! frame, and the planner receives it at the next control tick together with the *estimated*
//! pose at capture (the on-board estimate with its drift: the world never leaks into the
//! plan). The planner's body set point is the controller's set point and the logged
//! reference (`sp_*`). Extra columns: `planner_phase` (0 hold, 1 approach, 2 align,
//! 3 contact, 4 slide, 5 leave; -1 without a planner), `planner_in_contact`, `fit_count`
//! (valid fits so far), and, held from the latest valid fit, `normal_error_rad` (angle of
//! the estimated normal, rotated by the true camera attitude, to the environment's normal
//! where the true tool axis meets the surface) and `distance_error_m` (estimated minus true
//! distance along the axis).

use std::path::Path;

use nalgebra::{Matrix3, Vector3, Vector6};
use omav_allocation::{
    AllocationOutput, Allocator, AllocatorSettings, AnyAllocator, Status, Strategy,
};
use omav_impedance::{BodyState as CtrlState, ImpedanceController, Setpoint, WrenchEstimator};
use omav_model::{Vehicle, Wrench};

use omav_perception::{Axis, Method, PinholeIntrinsics, PlaneFitConfig, PlaneFitter, PointCloud};
use omav_planner::{
    Command, Phase, Planner, PlannerConfig, PlannerInput, SetPoint, SlideFrame, VehicleState,
};

use crate::actuators::ActuatorFault;
use crate::camera::{TofCamera, TofFrame};
use crate::environment::Environment;
use crate::log::Log;
use crate::plant::BodyState;
use crate::scenario::{Reference, Scenario, Task, WaypointTrajectory, quat_of, rotation_rpy};
use crate::sensors::{ForceSensor, StateEstimate, StateSensor};
use crate::world::World;

/// Errors that stop a run before it starts.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The environment is invalid.
    #[error(transparent)]
    Environment(#[from] crate::environment::EnvironmentError),
    /// The allocator could not be built.
    #[error("allocation: {0}")]
    Allocation(String),
    /// The controller could not be built.
    #[error("controller: {0}")]
    Controller(String),
    /// The task needs a part that is not available.
    #[error("{0}")]
    Unsupported(String),
    /// The surface planner or the perception fit could not be built.
    #[error("planner: {0}")]
    Planner(String),
}

/// Options from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Overrides the scenario's allocation strategy.
    pub strategy: Option<String>,
    /// Overrides the duration (shorter runs for tests), s.
    pub duration_s: Option<f64>,
}

/// One evaluated assertion.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AssertionResult {
    /// Name: the metric and its bound.
    pub name: String,
    /// The metric's value.
    pub value: f64,
    /// The bound.
    pub limit: f64,
    /// Whether it holds.
    pub passed: bool,
    /// Why the assertion exists.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub note: String,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// `metrics.json` content.
    pub metrics: serde_json::Map<String, serde_json::Value>,
    /// Evaluated assertions.
    pub assertions: Vec<AssertionResult>,
    /// True when every assertion holds.
    pub passed: bool,
    /// The log.
    pub log: Log,
    /// Wall-clock time of the simulation, s.
    pub wall_time_s: f64,
}

/// The planner phase as a log number (see the module docs).
#[must_use]
pub fn phase_number(p: Phase) -> f64 {
    match p {
        Phase::Hold => 0.0,
        Phase::Approach => 1.0,
        Phase::Align => 2.0,
        Phase::Contact => 3.0,
        Phase::Slide => 4.0,
        Phase::Leave => 5.0,
    }
}

/// The reference of the planner's body set point (body-frame rates, as the controller wants).
fn reference_of(sp: &SetPoint) -> Reference {
    let b = &sp.body;
    Reference {
        setpoint: Setpoint {
            position_m: b.position_w_m,
            velocity_m_s: b.velocity_w_m_s,
            acceleration_m_s2: b.acceleration_w_m_s2,
            attitude: b.rotation_w,
            angular_velocity_rad_s: b.angular_velocity_local_rad_s(),
            angular_acceleration_rad_s2: b.angular_acceleration_local_rad_s2(),
        },
        measuring: None,
    }
}

/// The surface task's loop: ToF frame -> robust plane fit -> planner -> body set point.
#[derive(Debug)]
struct SurfaceServo {
    planner: Planner,
    fitter: PlaneFitter,
    axis: Axis,
    /// Tool axis in the body frame: direction `z_t` and the distance of the perception axis
    /// origin (the foot of the camera on the axis) from the body origin along it, m.
    axis_b: (Vector3<f64>, f64),
    r_bc: Matrix3<f64>,
    intrinsics: Option<PinholeIntrinsics>,
    start_s: f64,
    goal_w_m: Vector3<f64>,
    commanded: bool,
    /// A fit waiting for the next control tick, with the estimated pose at capture.
    pending: Option<(omav_perception::SurfaceEstimate, VehicleState)>,
    last: Option<SetPoint>,
    fits: usize,
    normal_error_rad: f64,
    distance_error_m: f64,
    planner_errors: usize,
}

impl SurfaceServo {
    fn new(
        task: &crate::scenario::SurfaceTask,
        vehicle: &Vehicle,
        start_p: &Vector3<f64>,
        start_r: &Matrix3<f64>,
    ) -> Result<Self, RunError> {
        let mut cfg = PlannerConfig::default();
        cfg.target.depth_m = task.push_depth_m;
        cfg.slide.speed_m_s = task.slide_speed_m_s;
        cfg.slide.distance_m = task.slide_speed_m_s * task.slide_duration_s;
        let d = task.slide_direction_tool;
        cfg.slide.direction = [d[0], d[1], 0.0];
        cfg.slide.frame = SlideFrame::Tool;
        cfg.phases.approach_keep_attitude = task.approach_keep_attitude;
        if let Some(v) = task.max_speed_m_s {
            cfg.translation.velocity_max_m_s = v;
        }
        let state = VehicleState {
            position_w_m: *start_p,
            rotation_wb: *start_r,
        };
        let planner = Planner::new(cfg, vehicle, &state, 0.0)
            .map_err(|e| RunError::Planner(e.to_string()))?;
        let (origin_c, direction_c) = planner.frames().tool_axis_in_camera();
        let axis =
            Axis::new(origin_c, direction_c).map_err(|e| RunError::Planner(e.to_string()))?;
        let cam = &vehicle.camera;
        let fit_cfg = PlaneFitConfig {
            method: Method::Robust,
            // The cylinder starts at the camera's shortest range: the organized fast path
            // then reads only the pixels whose rays can enter it.
            distance_min_m: cam.range_min_m,
            distance_max_m: cam.range_max_m,
            ..PlaneFitConfig::default()
        };
        let fitter = PlaneFitter::new(fit_cfg).map_err(|e| RunError::Planner(e.to_string()))?;
        let frames = planner.frames();
        let z_b = frames.r_bt.column(2).into_owned();
        let tip0 = frames.tip_position(start_p, start_r);
        Ok(Self {
            axis_b: (z_b, frames.camera_b_m.dot(&z_b)),
            r_bc: frames.r_bc,
            planner,
            fitter,
            axis,
            intrinsics: None,
            start_s: task.start_s,
            goal_w_m: task.approach_tool_goal_m.map_or(tip0, Vector3::from),
            commanded: false,
            pending: None,
            last: None,
            fits: 0,
            normal_error_rad: f64::NAN,
            distance_error_m: f64::NAN,
            planner_errors: 0,
        })
    }

    /// One control tick: the body reference.
    fn update(
        &mut self,
        t: f64,
        estimate: &StateEstimate,
        force_w_n: &Vector3<f64>,
        previous: &Reference,
    ) -> Reference {
        if !self.commanded && t >= self.start_s {
            self.planner.command(Command::Approach {
                tool_goal_w_m: self.goal_w_m,
            });
            self.commanded = true;
        }
        let (fit, at_capture) = match self.pending.take() {
            Some((e, s)) => (Some(e), Some(s)),
            None => (None, None),
        };
        let input = PlannerInput {
            time_s: t,
            state: VehicleState {
                position_w_m: estimate.position_m,
                rotation_wb: estimate.attitude.to_rotation_matrix().into_inner(),
            },
            estimate: fit,
            estimate_state: at_capture,
            external_force_w_n: *force_w_n,
        };
        match self.planner.update(&input) {
            Ok(sp) => {
                self.last = Some(sp);
                reference_of(&sp)
            }
            Err(_) => {
                self.planner_errors += 1;
                *previous
            }
        }
    }

    /// A new frame: fit it and keep the estimate for the next tick; record its errors
    /// against the environment (true pose).
    fn on_frame(
        &mut self,
        frame: TofFrame,
        env: &Environment,
        r_wb: &Matrix3<f64>,
        origin_w: &Vector3<f64>,
        estimate: &StateEstimate,
    ) {
        let intr = *self.intrinsics.get_or_insert_with(|| {
            let [fx, fy, cx, cy] = frame.intrinsics;
            // The camera's pixel u looks along (u + 0.5 - cx) / fx; perception's integer
            // pixel coordinates are pixel centres.
            PinholeIntrinsics {
                width_px: frame.width as u32,
                height_px: frame.height as u32,
                fx_px: fx,
                fy_px: fy,
                cx_px: cx - 0.5,
                cy_px: cy - 0.5,
                ray_tolerance_px: 2.0,
            }
        });
        let Ok(cloud) = PointCloud::organized(frame.width, frame.height, frame.points_m) else {
            return;
        };
        let Ok(fit) = self.fitter.fit(&cloud, &self.axis, Some(&intr)) else {
            return;
        };
        self.fits += 1;
        let e = fit.surface;
        let (z_b, foot) = self.axis_b;
        let z_w = r_wb * z_b;
        let foot_w = origin_w + z_w * foot;
        match env.cast_ray(&foot_w, &z_w, 20.0) {
            Some(hit) => {
                let n_w = r_wb * self.r_bc * e.normal;
                self.normal_error_rad = n_w.normalize().dot(&hit.normal).clamp(-1.0, 1.0).acos();
                self.distance_error_m = e.distance_m - hit.distance_m;
            }
            None => {
                self.normal_error_rad = f64::NAN;
                self.distance_error_m = f64::NAN;
            }
        }
        self.pending = Some((
            e,
            VehicleState {
                position_w_m: estimate.position_m,
                rotation_wb: estimate.attitude.to_rotation_matrix().into_inner(),
            },
        ));
    }
}

#[rustfmt::skip]
const LOG_COLUMNS: &[&str] = &[
    "time_s", "true_x_m", "true_y_m", "true_z_m", "true_roll_rad", "true_pitch_rad",
    "true_yaw_rad", "true_qx", "true_qy", "true_qz", "true_qw", "est_x_m", "est_y_m", "est_z_m",
    "est_roll_rad", "est_pitch_rad", "est_yaw_rad", "sp_x_m", "sp_y_m", "sp_z_m", "sp_roll_rad",
    "sp_pitch_rad", "sp_yaw_rad", "sp_qx", "sp_qy", "sp_qz", "sp_qw", "attitude_error_rad",
    "tip_x_m", "tip_y_m", "tip_z_m", "ext_fx_n", "ext_fy_n", "ext_fz_n", "ext_tx_nm",
    "ext_ty_nm", "ext_tz_nm", "est_fx_n", "est_fy_n", "est_fz_n", "est_tx_nm", "est_ty_nm",
    "est_tz_nm", "contact_force_n", "in_contact", "sensor_fx_n", "sensor_fy_n", "sensor_fz_n",
    "cmd_fx_n", "cmd_fy_n", "cmd_fz_n", "cmd_tx_nm", "cmd_ty_nm", "cmd_tz_nm",
    "max_group_thrust_n", "max_tilt_rate_rad_s", "saturated", "measuring", "rope_force_n",
    "planner_phase", "planner_in_contact", "fit_count", "normal_error_rad", "distance_error_m",
];

/// The value of `x` plus a multiple of 2 pi that lies nearest `reference`.
fn near(reference: f64, x: f64) -> f64 {
    x + std::f64::consts::TAU * ((reference - x) / std::f64::consts::TAU).round()
}

/// Roll, pitch and yaw of the log made continuous (no 2 pi jumps in logs and plots, e.g. when
/// the vehicle flies inverted and roll crosses +-pi): the true angles across samples, the
/// estimate and the set point onto the true ones. Metrics compare angles through
/// `wrap_angle`, so they are unaffected.
#[derive(Debug, Default)]
struct Unwrap {
    last: Option<(f64, f64, f64)>,
}

impl Unwrap {
    fn truth(&mut self, a: (f64, f64, f64)) -> (f64, f64, f64) {
        let out = match self.last {
            Some(p) => (near(p.0, a.0), near(p.1, a.1), near(p.2, a.2)),
            None => a,
        };
        self.last = Some(out);
        out
    }

    fn onto_truth(&self, a: (f64, f64, f64)) -> (f64, f64, f64) {
        match self.last {
            Some(p) => (near(p.0, a.0), near(p.1, a.1), near(p.2, a.2)),
            None => a,
        }
    }
}

fn rpy(r: &Matrix3<f64>) -> (f64, f64, f64) {
    nalgebra::Rotation3::from_matrix_unchecked(*r).euler_angles()
}

/// Runs a scenario.
///
/// # Errors
/// [`RunError`] when the scenario cannot start; a run that starts always finishes (non-finite
/// states are recorded in the `non_finite` metric and stop the integration early).
#[allow(clippy::too_many_lines)]
pub fn run(scenario: &Scenario, base_dir: &Path, opts: &RunOptions) -> Result<RunResult, RunError> {
    let started = std::time::Instant::now();
    let vehicle: Vehicle = scenario.run_vehicle()?;
    let impedance = scenario.impedance_config()?;
    let duration = opts
        .duration_s
        .unwrap_or(scenario.duration_s)
        .min(scenario.duration_s);
    let strategy_name = opts
        .strategy
        .clone()
        .unwrap_or_else(|| scenario.strategy.clone());
    let strategy =
        Strategy::from_name(&strategy_name).map_err(|e| RunError::Allocation(e.to_string()))?;
    let control_dt = vehicle.control_period_s();
    let settings = AllocatorSettings {
        dt_s: control_dt,
        ..AllocatorSettings::default()
    };
    let mut allocator: AnyAllocator = strategy
        .build(&vehicle, &settings)
        .map_err(|e| RunError::Allocation(e.to_string()))?;
    let mut controller = ImpedanceController::new(&vehicle, &impedance)
        .map_err(|e| RunError::Controller(e.to_string()))?;
    let mut estimator = WrenchEstimator::from_vehicle(&vehicle, &impedance.estimator)
        .map_err(|e| RunError::Controller(e.to_string()))?;

    let environment = Environment::new(&scenario.surfaces, base_dir)?;
    let start_r = rotation_rpy(&scenario.start.rpy_rad);
    let start_p = Vector3::from(scenario.start.position_m);
    let com = Vector3::from(scenario.physics.com_offset_body_m);
    let mut body = BodyState::at_rest(start_p + start_r * com);
    body.attitude = quat_of(&start_r);
    let mut world = World::new(
        vehicle.clone(),
        &scenario.physics,
        environment,
        scenario.disturbances.clone(),
        body,
        scenario.seed,
    );

    let mut servo = match &scenario.task {
        Task::Surface(task) => Some(SurfaceServo::new(task, &vehicle, &start_p, &start_r)?),
        _ => None,
    };
    let trajectory = match &scenario.task {
        Task::Hold | Task::Surface(_) => WaypointTrajectory::new(
            crate::scenario::WaypointFrame::Body,
            Vec::new(),
            vehicle.tool_tip_body_m(),
            start_p,
            start_r,
        ),
        Task::Waypoints { frame, points } => WaypointTrajectory::new(
            *frame,
            points.clone(),
            vehicle.tool_tip_body_m(),
            start_p,
            start_r,
        ),
    };

    // Start at hover: the allocation of the weight, converged over a few calls.
    let mut alloc_out: AllocationOutput = allocator.new_output();
    let hover = start_r.transpose() * Vector3::new(0.0, 0.0, vehicle.weight_n());
    let hover_w = [hover.x, hover.y, hover.z, 0.0, 0.0, 0.0];
    // The servos start where hover at the start attitude puts them (the vehicle was flown
    // there): a tilt-rate-limited allocator started from zero tilts cannot reach an inverted
    // hover (its steps stay in the local minimum of minimum thrust), so the tilts come from
    // an allocation without the rate window.
    let free_settings = AllocatorSettings {
        dt_s: 0.0,
        ..settings.clone()
    };
    if let Ok(mut free) = strategy.build(&vehicle, &free_settings) {
        let mut out = free.new_output();
        for _ in 0..20 {
            free.allocate(&hover_w, &mut out);
        }
        // A failure leaves the zero tilts: the level start of every other scenario.
        let _ = allocator.reset(&out.tilt_angles_rad);
    }
    for _ in 0..200 {
        allocator.allocate(&hover_w, &mut alloc_out);
    }
    world
        .actuators
        .set_state(&alloc_out.rotor_speeds_rad_s, &alloc_out.tilt_angles_rad);
    let mut last_tau = Wrench::new(hover, Vector3::zeros());
    estimator.reset_at(&start_r, &Vector6::zeros());

    let mut sensor = StateSensor::new(scenario.estimation.sensor_config(), scenario.seed ^ 0x5E);
    let sensed_surface = scenario.surfaces.iter().position(|s| s.force_sensor);
    let mut force_sensor = ForceSensor::new(scenario.force_sensor.clone(), scenario.seed ^ 0xF0);
    let mut sensor_reading = Vector3::<f64>::zeros();
    let mut next_force_sample = 0.0;

    let mut camera = scenario.camera.enabled.then(|| {
        TofCamera::new(
            &vehicle,
            scenario.camera.noise.clone(),
            scenario.seed ^ 0xCA,
        )
    });
    let mut next_frame_s = 0.0;
    let mut frames = 0usize;
    let mut valid_pixels = 0usize;
    let mut frame_pixels = 1usize;

    let physics_dt = world.dt_s;
    let steps = (duration / physics_dt).round() as usize;
    let control_every = ((control_dt / physics_dt).round() as usize).max(1);
    let log_every = ((1.0 / scenario.log_rate_hz / physics_dt).round() as usize).max(1);

    let mut log = Log::new(LOG_COLUMNS.iter().map(|s| (*s).to_string()).collect());
    log.reserve(steps / log_every + 1);
    let mut faults: Vec<_> = scenario.faults.clone();
    faults.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    let mut next_fault = 0;

    let mut reference = trajectory.at(0.0);
    let mut est_out = estimator.estimate();
    let mut cmd = last_tau;
    let mut saturated_count = 0usize;
    let mut control_count = 0usize;
    let mut max_group_thrust: f64 = 0.0;
    let mut max_tilt_rate: f64 = 0.0;
    let mut max_contact: f64 = 0.0;
    let mut non_finite = false;
    let mut saturated_now = false;

    let mut thrusts = vec![0.0; vehicle.group_count()];
    let mut unwrapped = Unwrap::default();
    for step in 0..steps {
        let t = world.time_s;
        while next_fault < faults.len() && faults[next_fault].time_s <= t {
            let f = &faults[next_fault];
            world.inject(f.fault);
            if f.detected {
                let r = match f.fault {
                    ActuatorFault::GroupFailed { arm } => allocator.set_group_failed(arm, true),
                    ActuatorFault::RotorFailed { arm, rotor } => {
                        allocator.set_rotor_failed(arm, rotor, true)
                    }
                    ActuatorFault::ServoStuck { .. } => Ok(()),
                };
                if let Err(e) = r {
                    return Err(RunError::Allocation(e.to_string()));
                }
            }
            next_fault += 1;
        }
        let truth = StateEstimate {
            time_s: t,
            position_m: world.origin_position_m(),
            velocity_m_s: world.origin_velocity_m_s(),
            attitude: world.state.attitude,
            angular_velocity_rad_s: world.state.angular_velocity_rad_s,
        };
        let estimate = sensor.update(truth);
        if step % control_every == 0 {
            let r_est = estimate.attitude.to_rotation_matrix().into_inner();
            let state = CtrlState {
                position_m: estimate.position_m,
                attitude: r_est,
                velocity_body_m_s: r_est.transpose() * estimate.velocity_m_s,
                angular_velocity_body_rad_s: estimate.angular_velocity_rad_s,
            };
            est_out = estimator
                .update(control_dt, &r_est, &state.velocity(), &last_tau)
                .wrench;
            reference = match servo.as_mut() {
                Some(sv) => sv.update(t, &estimate, &(r_est * est_out.force), &reference),
                None => trajectory.at(t),
            };
            let out = controller.update(&state, &reference.setpoint, &est_out);
            cmd = out.wrench;
            let w = cmd.to_vector();
            let info = allocator.allocate(&[w[0], w[1], w[2], w[3], w[4], w[5]], &mut alloc_out);
            if info.status != Status::InvalidInput {
                let a = info.achieved_wrench;
                last_tau = Wrench::new(
                    Vector3::new(a[0], a[1], a[2]),
                    Vector3::new(a[3], a[4], a[5]),
                );
            }
            saturated_now = info.status == Status::Saturated;
            saturated_count += usize::from(saturated_now);
            control_count += 1;
        }
        if let Some(cam) = camera.as_mut()
            && t >= next_frame_s
        {
            next_frame_s += cam.period_s;
            let frame = cam.render(
                &world.environment,
                t,
                &world.state.rotation(),
                &world.origin_position_m(),
            );
            frames += 1;
            valid_pixels += frame.valid_count();
            frame_pixels = frame.width * frame.height;
            if let Some(sv) = servo.as_mut() {
                sv.on_frame(
                    frame,
                    &world.environment,
                    &world.state.rotation(),
                    &world.origin_position_m(),
                    &estimate,
                );
            }
        }
        world.step(&alloc_out.rotor_speeds_rad_s, &alloc_out.tilt_angles_rad);
        if !world.state.is_finite() {
            non_finite = true;
            break;
        }
        world.actuators.group_thrusts_into(&vehicle, &mut thrusts);
        let g_max = thrusts.iter().copied().fold(0.0, f64::max);
        let r_max = world
            .actuators
            .tilt_rates_rad_s
            .iter()
            .map(|r| r.abs())
            .fold(0.0, f64::max);
        max_group_thrust = max_group_thrust.max(g_max);
        max_tilt_rate = max_tilt_rate.max(r_max);
        let contact_n: f64 = world.contacts.iter().map(|c| c.normal_force_n).sum();
        max_contact = max_contact.max(contact_n);
        if let Some(si) = sensed_surface
            && world.time_s >= next_force_sample
        {
            next_force_sample += force_sensor.period_s();
            let f: Vector3<f64> = world
                .contacts
                .iter()
                .filter(|c| c.surface == si)
                .map(|c| -c.force_on_tool_n())
                .sum();
            sensor_reading = force_sensor.read(&f);
        }
        if step % log_every == 0 {
            let rt = world.state.rotation();
            let (tr, tp, ty) = unwrapped.truth(rpy(&rt));
            let re = estimate.attitude.to_rotation_matrix().into_inner();
            let (er, ep, ey) = unwrapped.onto_truth(rpy(&re));
            let (sr, sp, sy) = unwrapped.onto_truth(rpy(&reference.setpoint.attitude));
            let qt = world.state.attitude;
            let qs = quat_of(&reference.setpoint.attitude);
            let att_err =
                omav_model::so3::attitude_error_log(&reference.setpoint.attitude, &rt).norm();
            let o = world.origin_position_m();
            let tip = world.tip_position_m();
            let ext = world.external_wrench_body().to_vector();
            let e = est_out.to_vector();
            let c = cmd.to_vector();
            let planner_sp = servo.as_ref().and_then(|sv| sv.last);
            #[rustfmt::skip]
            let row = [
                world.time_s, o.x, o.y, o.z, tr, tp, ty, qt.i, qt.j, qt.k, qt.w,
                estimate.position_m.x, estimate.position_m.y, estimate.position_m.z, er, ep, ey,
                reference.setpoint.position_m.x, reference.setpoint.position_m.y, reference.setpoint.position_m.z, sr, sp, sy,
                qs.i, qs.j, qs.k, qs.w, att_err, tip.x, tip.y, tip.z, ext[0], ext[1], ext[2],
                ext[3], ext[4], ext[5], e[0], e[1], e[2], e[3], e[4], e[5], contact_n,
                f64::from(u8::from(contact_n > 0.0)), sensor_reading.x, sensor_reading.y,
                sensor_reading.z, c[0], c[1], c[2], c[3], c[4], c[5], g_max, r_max,
                f64::from(u8::from(saturated_now)),
                reference.measuring.map_or(-1.0, |k| k as f64),
                world.disturbances.rope_force_n(world.time_s).norm(),
                planner_sp.map_or(-1.0, |sp| phase_number(sp.phase)),
                planner_sp.map_or(0.0, |sp| f64::from(u8::from(sp.in_contact))),
                servo.as_ref().map_or(0.0, |sv| sv.fits as f64),
                servo.as_ref().map_or(f64::NAN, |sv| sv.normal_error_rad),
                servo.as_ref().map_or(f64::NAN, |sv| sv.distance_error_m),
            ];
            log.push(&row);
        }
    }

    let mut m = serde_json::Map::new();
    let thrust_limit = vehicle
        .arms
        .iter()
        .map(omav_model::Arm::thrust_max_n)
        .fold(f64::INFINITY, f64::min);
    let tilt_rate_limit = vehicle
        .arms
        .iter()
        .map(|a| a.tilt_rate_max_rad_s)
        .fold(f64::INFINITY, f64::min);
    m.insert("scenario".into(), scenario.name.clone().into());
    m.insert("strategy".into(), strategy_name.clone().into());
    m.insert("duration_s".into(), world.time_s.into());
    m.insert("max_group_thrust_n".into(), max_group_thrust.into());
    m.insert("thrust_limit_n".into(), thrust_limit.into());
    m.insert("max_tilt_rate_rad_s".into(), max_tilt_rate.into());
    m.insert("tilt_rate_limit_rad_s".into(), tilt_rate_limit.into());
    m.insert("max_contact_force_n".into(), max_contact.into());
    m.insert("non_finite".into(), non_finite.into());
    m.insert(
        "saturated_share".into(),
        (saturated_count as f64 / control_count.max(1) as f64).into(),
    );
    m.insert(
        "max_substeps".into(),
        (world.max_substeps_taken as f64).into(),
    );
    if camera.is_some() {
        m.insert("camera_frames".into(), (frames as f64).into());
        let pixels = frame_pixels * frames.max(1);
        m.insert(
            "camera_valid_share".into(),
            (valid_pixels as f64 / pixels as f64).into(),
        );
    }
    if let Some(sv) = &servo {
        m.insert("normal_fits".into(), (sv.fits as f64).into());
        m.insert(
            "planner_slide_path_m".into(),
            sv.planner.slide_path_m().into(),
        );
        m.insert("planner_errors".into(), (sv.planner_errors as f64).into());
        if let Some(sp) = &sv.last {
            m.insert(
                "planner_final_phase".into(),
                serde_json::to_value(sp.phase).unwrap_or_default(),
            );
            m.insert(
                "planner_abort".into(),
                sp.abort.map_or(String::new(), |a| format!("{a:?}")).into(),
            );
        }
    }
    crate::metrics::kind_metrics(scenario, &vehicle, &log, &mut m);

    // Assertions: the built-in invariants, then the scenario's own.
    let mut assertions = vec![
        AssertionResult {
            name: "max_group_thrust_n <= thrust_limit_n".into(),
            value: max_group_thrust,
            limit: thrust_limit * (1.0 + 1e-9),
            passed: max_group_thrust <= thrust_limit * (1.0 + 1e-9),
            note: "group thrust within its limit".into(),
        },
        AssertionResult {
            name: "max_tilt_rate_rad_s <= tilt_rate_limit_rad_s".into(),
            value: max_tilt_rate,
            limit: tilt_rate_limit * (1.0 + 1e-9),
            passed: max_tilt_rate <= tilt_rate_limit * (1.0 + 1e-9),
            note: "tilt rates within their limit".into(),
        },
        AssertionResult {
            name: "non_finite == false".into(),
            value: f64::from(u8::from(non_finite)),
            limit: 0.0,
            passed: !non_finite,
            note: "no NaN or infinity anywhere".into(),
        },
    ];
    for a in &scenario.assertions {
        let value = m
            .get(&a.metric)
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(f64::NAN);
        if let Some(max) = a.max {
            assertions.push(AssertionResult {
                name: format!("{} <= {max}", a.metric),
                value,
                limit: max,
                passed: value <= max,
                note: a.note.clone(),
            });
        }
        if let Some(min) = a.min {
            assertions.push(AssertionResult {
                name: format!("{} >= {min}", a.metric),
                value,
                limit: min,
                passed: value >= min,
                note: a.note.clone(),
            });
        }
    }
    let passed = assertions.iter().all(|a| a.passed);
    m.insert("passed".into(), passed.into());
    m.insert(
        "assertions".into(),
        serde_json::to_value(&assertions).unwrap_or_default(),
    );
    Ok(RunResult {
        metrics: m,
        assertions,
        passed,
        log,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
