//! The phase state machine and the per-tick set point (crate docs, "Phases").

use crate::PlannerError;
use crate::config::{AfterContact, PlannerConfig, SlideFrame};
use crate::coverage::CoveragePlan;
use crate::target::{
    EstimateRejection, Frames, SurfaceInWorld, VehicleState, heading_step, surface_in_world,
    surface_target,
};
use crate::trajectory::{AttitudeSegment, AttitudeState, Bounds, Kinematic, LimitStatus, Quintic};
use nalgebra::{Matrix3, Vector3};
use omav_model::Vehicle;
use omav_model::math::{acos, atan2, sin_cos};
use omav_model::so3::{attitude_error_log, log_so3};
use omav_perception::SurfaceEstimate;

/// Phases of a contact task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Holding the last set point (the initial phase and the end of every task).
    Hold,
    /// Flying (level, or keeping the attitude during coverage) toward a commanded point until
    /// the estimates are stable.
    Approach,
    /// Moving to the standoff pose in front of the surface, aligned with its normal.
    Align,
    /// Pushing the tool set point to the configured depth behind the surface.
    Contact,
    /// Moving the set point tangent to the surface (pure pursuit).
    Slide,
    /// Retreating along the surface normal.
    Leave,
}

/// Why the planner aborted a task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AbortReason {
    /// No valid estimate for longer than `abort.estimate_timeout_s` in align, contact or slide.
    EstimateLost {
        /// Time since the last valid estimate, s.
        since_s: f64,
    },
    /// Estimated external force above `abort.force_limit_n`.
    ForceLimit {
        /// Force magnitude, N.
        force_n: f64,
    },
    /// The body set point is too far from the state (`abort.tracking_*`).
    TrackingError {
        /// Position error, m.
        position_m: f64,
        /// Attitude error, rad.
        attitude_rad: f64,
    },
}

/// What the planner did with this tick's estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateUse {
    /// No estimate this tick.
    None,
    /// Accepted; `agreeing` consecutive valid estimates agree so far.
    Accepted {
        /// Length of the current run of agreeing estimates.
        agreeing: u32,
    },
    /// Rejected by the gate.
    Rejected(EstimateRejection),
}

/// A full-state pose set point of one frame (tool or body), world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSetPoint {
    /// Origin of the frame, m.
    pub position_w_m: Vector3<f64>,
    /// Velocity of the origin, m/s.
    pub velocity_w_m_s: Vector3<f64>,
    /// Acceleration of the origin, m/s^2.
    pub acceleration_w_m_s2: Vector3<f64>,
    /// Attitude `R_Wx`.
    pub rotation_w: Matrix3<f64>,
    /// Angular velocity, world coordinates, rad/s (the same for tool and body).
    pub angular_velocity_w_rad_s: Vector3<f64>,
    /// Angular acceleration, world coordinates, rad/s^2.
    pub angular_acceleration_w_rad_s2: Vector3<f64>,
}

impl PoseSetPoint {
    /// Angular velocity in the frame's own coordinates (`R^T w`), rad/s.
    #[must_use]
    pub fn angular_velocity_local_rad_s(&self) -> Vector3<f64> {
        self.rotation_w.transpose() * self.angular_velocity_w_rad_s
    }

    /// Angular acceleration in the frame's own coordinates, rad/s^2.
    #[must_use]
    pub fn angular_acceleration_local_rad_s2(&self) -> Vector3<f64> {
        self.rotation_w.transpose() * self.angular_acceleration_w_rad_s2
    }

    /// Linear velocity in the frame's own coordinates (`R^T v`), m/s.
    #[must_use]
    pub fn velocity_local_m_s(&self) -> Vector3<f64> {
        self.rotation_w.transpose() * self.velocity_w_m_s
    }
}

/// The planner's output for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetPoint {
    /// Time of the tick, s.
    pub time_s: f64,
    /// Current phase.
    pub phase: Phase,
    /// The tool is commanded into the surface (contact, slide, or holding in contact): the
    /// contact intervals of a task.
    pub in_contact: bool,
    /// Tool tip set point (frame `t`).
    pub tool: PoseSetPoint,
    /// Body set point (frame `b`, origin at the centre of mass), eq. (P6): what the impedance
    /// controller of eq. (4)-(6) tracks.
    pub body: PoseSetPoint,
    /// The abort of the last task, if any (cleared by the next approach or coverage command).
    pub abort: Option<AbortReason>,
    /// Worst limit status of the current segments.
    pub limits: LimitStatus,
    /// A replan is waiting because it cannot meet the bounds from the current set point yet
    /// (the current segments go on meanwhile).
    pub replan_pending: bool,
    /// What happened to this tick's estimate.
    pub estimate: EstimateUse,
    /// Index of the coverage item being worked on, if a coverage run is active.
    pub coverage_index: Option<usize>,
}

/// The per-tick input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerInput {
    /// Time, s (non-decreasing).
    pub time_s: f64,
    /// The estimated vehicle state.
    pub state: VehicleState,
    /// A new perception estimate (camera frame) if one arrived since the last tick.
    pub estimate: Option<SurfaceEstimate>,
    /// The vehicle state when the estimate's point cloud was captured, to compensate the
    /// perception latency; `None` uses `state`.
    pub estimate_state: Option<VehicleState>,
    /// Estimated external force on the vehicle, world frame, N (from the wrench estimator of
    /// eq. (2)-(3)).
    pub external_force_w_n: Vector3<f64>,
}

/// A command, applied at the next [`Planner::update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Approach level toward this tool tip position (world, m), then align, contact and the
    /// configured `phases.after_contact`.
    Approach {
        /// Tool tip goal of the approach, m.
        tool_goal_w_m: Vector3<f64>,
    },
    /// Leave the surface now.
    Leave,
    /// Stop smoothly and hold.
    Hold,
}

/// Progress of a coverage run.
#[derive(Debug, Clone)]
struct CoverageRun {
    plan: CoveragePlan,
    index: usize,
}

/// The surface-relative planner. Construct once, call [`Planner::update`] every control tick.
#[derive(Debug, Clone)]
pub struct Planner {
    cfg: PlannerConfig,
    frames: Frames,
    t_bounds: Bounds,
    r_bounds: Bounds,
    phase: Phase,
    abort: Option<AbortReason>,
    pos: Quintic,
    pos_t0: f64,
    pos_status: LimitStatus,
    rot: AttitudeSegment,
    rot_t0: f64,
    rot_status: LimitStatus,
    surface: Option<SurfaceInWorld>,
    agree_ref: Option<SurfaceInWorld>,
    agree: u32,
    last_valid_s: f64,
    heading_y: Vector3<f64>,
    anchor_w: Vector3<f64>,
    settled_s: Option<f64>,
    slide_path_m: f64,
    slide_dir_w: Vector3<f64>,
    /// The slide's carrot: it is at `.0 + .1 (t - .2)` (m, m/s, s).
    slide_carrot: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// The previous slide attitude goal and its time.
    slide_goal_prev: Option<(Matrix3<f64>, f64)>,
    /// Filtered turning rate of the slide's attitude goal (its own frame), rad/s.
    slide_goal_rate: Option<Vector3<f64>>,
    hold_in_contact: bool,
    approach_keep_attitude: bool,
    approach_wait_done: bool,
    last_time_s: f64,
    pending: Option<Command>,
    pending_replan: Option<Replan>,
    pending_coverage: Option<CoveragePlan>,
    coverage: Option<CoverageRun>,
}

fn worst(a: LimitStatus, b: LimitStatus) -> LimitStatus {
    match (a, b) {
        (LimitStatus::Exceeded { ratio: x }, LimitStatus::Exceeded { ratio: y }) => {
            LimitStatus::Exceeded { ratio: x.max(y) }
        }
        (LimitStatus::Exceeded { .. }, _) => a,
        _ => b,
    }
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// A level attitude with the heading of `r_wb`: yaw of `x_b` (or of `y_b` when `x_b` is
/// vertical).
fn level_like(r_wb: &Matrix3<f64>) -> Matrix3<f64> {
    let x = r_wb.column(0);
    let yaw = if x.x.hypot(x.y) > 1e-3 {
        atan2(x.y, x.x)
    } else {
        let y = r_wb.column(1);
        atan2(-y.x, y.y)
    };
    let (s, c) = sin_cos(yaw);
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

impl PlannerInput {
    /// An input without estimate and without external force.
    #[must_use]
    pub fn at(time_s: f64, state: VehicleState) -> Self {
        Self {
            time_s,
            state,
            estimate: None,
            estimate_state: None,
            external_force_w_n: Vector3::zeros(),
        }
    }
}

impl Planner {
    /// A planner holding the tool pose of `state`, at `time_s`.
    ///
    /// # Errors
    /// The first invalid field of `cfg`, or a non-finite `state` or `time_s`.
    pub fn new(
        cfg: PlannerConfig,
        vehicle: &Vehicle,
        state: &VehicleState,
        time_s: f64,
    ) -> Result<Self, PlannerError> {
        cfg.validate()?;
        check_state(state)?;
        if !time_s.is_finite() {
            return Err(PlannerError::NonFiniteInput { field: "time_s" });
        }
        let frames = Frames::of(vehicle);
        let tip = frames.tip_position(&state.position_w_m, &state.rotation_wb);
        let r_wt = frames.tool_rotation(&state.rotation_wb);
        let t = &cfg.translation;
        let r = &cfg.rotation;
        Ok(Self {
            t_bounds: Bounds {
                velocity: t.velocity_max_m_s,
                acceleration: t.acceleration_max_m_s2,
                jerk: t.jerk_max_m_s3,
            },
            r_bounds: Bounds {
                velocity: r.rate_max_rad_s,
                acceleration: r.acceleration_max_rad_s2,
                jerk: r.jerk_max_rad_s3,
            },
            frames,
            phase: Phase::Hold,
            abort: None,
            pos: Quintic::hold(tip),
            pos_t0: time_s,
            pos_status: LimitStatus::Within,
            rot: AttitudeSegment::hold(r_wt),
            rot_t0: time_s,
            rot_status: LimitStatus::Within,
            surface: None,
            agree_ref: None,
            agree: 0,
            last_valid_s: f64::NEG_INFINITY,
            heading_y: r_wt.column(1).into_owned(),
            anchor_w: tip,
            settled_s: None,
            slide_path_m: 0.0,
            slide_dir_w: Vector3::zeros(),
            slide_carrot: None,
            slide_goal_prev: None,
            slide_goal_rate: None,
            hold_in_contact: false,
            approach_keep_attitude: false,
            approach_wait_done: false,
            last_time_s: time_s,
            pending: None,
            pending_replan: None,
            pending_coverage: None,
            coverage: None,
            cfg,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PlannerConfig {
        &self.cfg
    }

    /// The vehicle frames in use.
    #[must_use]
    pub fn frames(&self) -> &Frames {
        &self.frames
    }

    /// Current phase.
    #[must_use]
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The latest accepted surface estimate in the world frame.
    #[must_use]
    pub fn surface(&self) -> Option<&SurfaceInWorld> {
        self.surface.as_ref()
    }

    /// Distance travelled along the surface in the current (or last) slide, m.
    #[must_use]
    pub fn slide_path_m(&self) -> f64 {
        self.slide_path_m
    }

    /// Queues a command for the next update (it replaces a queued one).
    pub fn command(&mut self, c: Command) {
        self.pending = Some(c);
    }

    /// Queues a coverage run: each item of `plan` is visited in turn (transit at standoff,
    /// align, contact, touch or slide the row, leave), then the planner holds.
    pub fn start_coverage(&mut self, plan: CoveragePlan) {
        self.pending_coverage = Some(plan);
    }

    /// One control tick: reads the input, steps the state machine, returns the set point.
    ///
    /// Allocation-free. Replanning happens on phase changes and on each accepted estimate
    /// (the perception rate, 5 Hz in the paper); between them the current segments are
    /// evaluated, so every tick costs one evaluation (and a replan costs one search).
    ///
    /// # Errors
    /// [`PlannerError::NonFiniteInput`] or [`PlannerError::TimeWentBackwards`]; the planner
    /// state is unchanged then, except that a queued approach command with a non-finite goal
    /// is dropped.
    pub fn update(&mut self, input: &PlannerInput) -> Result<SetPoint, PlannerError> {
        let t = input.time_s;
        if !t.is_finite() {
            return Err(PlannerError::NonFiniteInput { field: "time_s" });
        }
        if t < self.last_time_s {
            return Err(PlannerError::TimeWentBackwards {
                time_s: t,
                previous_s: self.last_time_s,
            });
        }
        check_state(&input.state)?;
        if let Some(es) = &input.estimate_state {
            check_state(es)?;
        }
        if !finite3(&input.external_force_w_n) {
            return Err(PlannerError::NonFiniteInput {
                field: "external_force_w_n",
            });
        }
        if let Some(Command::Approach { tool_goal_w_m }) = &self.pending
            && !finite3(tool_goal_w_m)
        {
            self.pending = None;
            return Err(PlannerError::NonFiniteInput {
                field: "Command::Approach::tool_goal_w_m",
            });
        }
        let dt = t - self.last_time_s;
        self.last_time_s = t;
        if let Some(req) = self.pending_replan {
            self.try_replan(t, &req);
        }

        // Commands.
        if let Some(plan) = self.pending_coverage.take() {
            self.abort = None;
            self.coverage = Some(CoverageRun { plan, index: 0 });
            self.begin_coverage_item(t);
        }
        if let Some(c) = self.pending.take() {
            match c {
                Command::Approach { tool_goal_w_m } => {
                    self.abort = None;
                    self.coverage = None;
                    self.approach_keep_attitude = self.cfg.phases.approach_keep_attitude;
                    self.approach_wait_done = false;
                    self.enter_approach(t, &tool_goal_w_m);
                }
                Command::Leave => {
                    self.coverage = None;
                    self.enter_leave(t);
                }
                Command::Hold => {
                    self.coverage = None;
                    self.enter_hold(t);
                }
            }
        }

        // Estimate.
        let mut estimate_use = EstimateUse::None;
        let mut fresh = false;
        if let Some(e) = &input.estimate {
            match self.cfg.estimate.check(e) {
                Ok(()) => {
                    let pose = input.estimate_state.as_ref().unwrap_or(&input.state);
                    let s = surface_in_world(e, &self.frames, pose);
                    self.agree = match &self.agree_ref {
                        Some(prev) if self.agrees(prev, &s) => self.agree.saturating_add(1),
                        _ => 1,
                    };
                    self.agree_ref = Some(s);
                    self.surface = Some(s);
                    self.last_valid_s = t;
                    fresh = true;
                    estimate_use = EstimateUse::Accepted {
                        agreeing: self.agree,
                    };
                }
                Err(r) => {
                    self.agree = 0;
                    self.agree_ref = None;
                    estimate_use = EstimateUse::Rejected(r);
                }
            }
        }

        // Aborts: force, then lost estimate (both retreat), then tracking (re-anchor).
        let in_contact = self.in_contact();
        let force_n = input.external_force_w_n.norm();
        let surface_phase = matches!(self.phase, Phase::Align | Phase::Contact | Phase::Slide)
            || (self.phase == Phase::Hold && in_contact);
        if force_n > self.cfg.abort.force_limit_n
            && (matches!(self.phase, Phase::Approach | Phase::Align) || in_contact)
        {
            self.abort = Some(AbortReason::ForceLimit { force_n });
            self.coverage = None;
            self.enter_leave(t);
        } else if surface_phase && t - self.last_valid_s > self.cfg.abort.estimate_timeout_s {
            self.abort = Some(AbortReason::EstimateLost {
                since_s: t - self.last_valid_s,
            });
            self.coverage = None;
            self.enter_leave(t);
        } else {
            let sp = self.tool_now(t);
            let body_p = self.frames.body_position(&sp.position, &sp.rotation);
            let body_r = self.frames.body_rotation(&sp.rotation);
            let e_p = (body_p - input.state.position_w_m).norm();
            let e_r = attitude_error_log(&body_r, &input.state.rotation_wb).norm();
            if e_p > self.cfg.abort.tracking_position_limit_m
                || e_r > self.cfg.abort.tracking_attitude_limit_rad
            {
                self.abort = Some(AbortReason::TrackingError {
                    position_m: e_p,
                    attitude_rad: e_r,
                });
                self.coverage = None;
                self.reanchor(t, &input.state);
            }
        }

        self.step_phase(t, fresh, &input.state);

        let sp = self.output(t, estimate_use);
        if self.phase == Phase::Slide {
            self.slide_path_m += sp.tool.velocity_w_m_s.norm() * dt;
        }
        Ok(sp)
    }

    fn agrees(&self, prev: &SurfaceInWorld, s: &SurfaceInWorld) -> bool {
        let angle = acos(prev.normal_w.dot(&s.normal_w));
        angle <= self.cfg.estimate.normal_agreement_rad
            && prev.signed_distance_m(&s.point_w_m).abs() <= self.cfg.estimate.distance_agreement_m
    }

    fn in_contact(&self) -> bool {
        matches!(self.phase, Phase::Contact | Phase::Slide)
            || (self.phase == Phase::Hold && self.hold_in_contact)
    }

    fn done(&self, t: f64) -> bool {
        t >= self.pos_t0 + self.pos.duration_s() && t >= self.rot_t0 + self.rot.duration_s()
    }

    /// The set point is within the align tolerances of the current segments' goal. With
    /// noisy estimates every estimate moves the goal a little and the segments may never
    /// finish between two estimates; this is the completion test that does not need them to.
    fn near_goal(&self, t: f64) -> bool {
        let now = self.tool_now(t);
        let goal_p = self.pos.state(self.pos.duration_s()).position;
        let tol = &self.cfg.phases;
        (now.position - goal_p).norm() <= tol.align_position_tolerance_m
            && attitude_error_log(self.rot.goal(), &now.rotation).norm()
                <= tol.align_attitude_tolerance_rad
    }

    fn step_phase(&mut self, t: f64, fresh: bool, state: &VehicleState) {
        match self.phase {
            Phase::Hold => {}
            Phase::Approach => {
                let ready = !self.approach_wait_done || self.done(t);
                if self.agree >= self.cfg.estimate.agreement_count && ready {
                    self.enter_align(t);
                }
            }
            Phase::Align => {
                if fresh {
                    self.replan_surface(t, self.cfg.target.standoff_m);
                }
                if self.near_goal(t) {
                    let sp = self.tool_now(t);
                    let tip = self
                        .frames
                        .tip_position(&state.position_w_m, &state.rotation_wb);
                    let r_wt = self.frames.tool_rotation(&state.rotation_wb);
                    let e_p = (tip - sp.position).norm();
                    let e_r = attitude_error_log(&sp.rotation, &r_wt).norm();
                    if e_p <= self.cfg.phases.align_position_tolerance_m
                        && e_r <= self.cfg.phases.align_attitude_tolerance_rad
                    {
                        self.enter_contact(t);
                    }
                }
            }
            Phase::Contact => {
                if fresh {
                    self.replan_surface(t, -self.cfg.target.depth_m);
                }
                if self.settled_s.is_none() && self.near_goal(t) {
                    self.settled_s = Some(t);
                }
                if let Some(s0) = self.settled_s
                    && t - s0 >= self.cfg.phases.contact_dwell_s
                {
                    match self.after_contact() {
                        AfterContact::Slide => self.enter_slide(t),
                        AfterContact::Touch => self.enter_leave(t),
                        AfterContact::Hold => {
                            self.phase = Phase::Hold;
                            self.hold_in_contact = true;
                        }
                    }
                }
            }
            Phase::Slide => {
                if self.slide_path_m >= self.slide_distance_m() {
                    self.enter_leave(t);
                } else if fresh {
                    self.replan_slide(t);
                }
            }
            Phase::Leave => {
                if self.done(t) {
                    if let Some(run) = &mut self.coverage {
                        run.index += 1;
                        self.begin_coverage_item(t);
                    } else {
                        self.phase = Phase::Hold;
                        self.hold_in_contact = false;
                    }
                }
            }
        }
    }

    fn after_contact(&self) -> AfterContact {
        match &self.coverage {
            Some(run) => match run.plan.mode() {
                crate::config::CoverageMode::Touch => AfterContact::Touch,
                crate::config::CoverageMode::SlideRows => AfterContact::Slide,
            },
            None => self.cfg.phases.after_contact,
        }
    }

    fn slide_distance_m(&self) -> f64 {
        match &self.coverage {
            Some(run) => run
                .plan
                .items()
                .get(run.index)
                .map_or(0.0, |it| (it.end_w_m - it.start_w_m).norm()),
            None => self.cfg.slide.distance_m,
        }
    }

    fn begin_coverage_item(&mut self, t: f64) {
        let Some(run) = &self.coverage else { return };
        match run.plan.items().get(run.index) {
            Some(item) => {
                let goal = item.start_w_m + run.plan.seed().normal_w * self.cfg.target.standoff_m;
                self.approach_keep_attitude = true;
                self.approach_wait_done = true;
                self.enter_approach(t, &goal);
            }
            None => {
                self.coverage = None;
                self.enter_hold(t);
            }
        }
    }

    fn tool_now(&self, t: f64) -> ToolNow {
        let k = self.pos.state(t - self.pos_t0);
        let a = self.rot.state(t - self.rot_t0);
        ToolNow {
            position: k.position,
            kin: k,
            rotation: a.rotation,
            att: a,
        }
    }

    /// Replans both segments from the current set point; `sync` stretches the shorter one so
    /// both arrive together. A plan that cannot meet the bounds from the current state is not
    /// taken while the current segments run: it is retried every tick (the current segments
    /// are certified, so following them stays within the bounds) and taken, whatever its
    /// status, once they have ended.
    fn replan(
        &mut self,
        t: f64,
        base: &Vector3<f64>,
        v_f: &Vector3<f64>,
        goal: &Matrix3<f64>,
        t_min: f64,
        sync: bool,
    ) {
        self.pending_replan = None;
        let req = Replan {
            base: *base,
            v_f: *v_f,
            goal: *goal,
            goal_rate: Vector3::zeros(),
            t_min,
            t_min_rot: if sync { t_min } else { 0.0 },
            sync,
        };
        self.try_replan(t, &req);
    }

    fn try_replan(&mut self, t: f64, req: &Replan) {
        let now = self.tool_now(t);
        let (mut p, mut ps) =
            Quintic::plan(&now.kin, &req.base, &req.v_f, &self.t_bounds, req.t_min);
        let t_rot = if req.sync {
            p.duration_s().max(req.t_min)
        } else {
            req.t_min_rot
        };
        let (r, rs) = AttitudeSegment::plan_moving(
            &now.att,
            &req.goal,
            &req.goal_rate,
            &self.r_bounds,
            t_rot,
        );
        if req.sync && r.duration_s() > p.duration_s() + 1e-9 {
            (p, ps) = Quintic::plan(
                &now.kin,
                &req.base,
                &req.v_f,
                &self.t_bounds,
                r.duration_s(),
            );
        }
        let feasible = ps == LimitStatus::Within && rs == LimitStatus::Within;
        if !feasible && !self.done(t) {
            self.pending_replan = Some(*req);
            return;
        }
        self.pending_replan = None;
        self.pos = p;
        self.pos_status = ps;
        self.pos_t0 = t;
        self.rot = r;
        self.rot_status = rs;
        self.rot_t0 = t;
    }

    fn enter_approach(&mut self, t: f64, goal: &Vector3<f64>) {
        self.phase = Phase::Approach;
        self.hold_in_contact = false;
        self.agree = 0;
        self.agree_ref = None;
        let now = self.tool_now(t);
        let r_goal = if self.approach_keep_attitude {
            now.rotation
        } else {
            let r_wb = self.frames.body_rotation(&now.rotation);
            self.frames.tool_rotation(&level_like(&r_wb))
        };
        self.heading_y = r_goal.column(1).into_owned();
        self.replan(t, goal, &Vector3::zeros(), &r_goal, 0.0, true);
    }

    fn enter_align(&mut self, t: f64) {
        self.phase = Phase::Align;
        let Some(s) = self.surface else { return };
        self.anchor_w = match &self.coverage {
            Some(run) => run
                .plan
                .items()
                .get(run.index)
                .map_or(s.point_w_m, |it| it.start_w_m),
            None => s.point_w_m,
        };
        self.heading_y = self.tool_now(t).rotation.column(1).into_owned();
        self.replan_surface(t, self.cfg.target.standoff_m);
    }

    fn enter_contact(&mut self, t: f64) {
        self.phase = Phase::Contact;
        self.settled_s = None;
        self.replan_surface(t, -self.cfg.target.depth_m);
    }

    /// Replans to the anchor projected on the current plane, `offset_m` along its normal.
    fn replan_surface(&mut self, t: f64, offset_m: f64) {
        let Some(s) = self.surface else { return };
        let anchored = SurfaceInWorld {
            point_w_m: s.project(&self.anchor_w),
            normal_w: s.normal_w,
        };
        let target = surface_target(
            &anchored,
            offset_m,
            &self.heading_y,
            &self.cfg.target,
            &self.frames,
        );
        self.heading_y = target.heading_y;
        self.replan(
            t,
            &target.tool_position_w_m,
            &Vector3::zeros(),
            &target.tool_rotation_w,
            0.0,
            true,
        );
    }

    fn enter_slide(&mut self, t: f64) {
        self.phase = Phase::Slide;
        self.slide_path_m = 0.0;
        self.slide_dir_w = Vector3::zeros();
        self.slide_carrot = None;
        self.slide_goal_prev = None;
        self.slide_goal_rate = None;
        self.replan_slide(t);
        if self.slide_dir_w == Vector3::zeros() {
            // The commanded direction is along the normal: there is nothing to slide.
            self.enter_leave(t);
        }
    }

    /// Pure pursuit of a carrot moving at the commanded speed along the commanded direction
    /// projected onto the current plane, re-projected at each estimate, eq. (S1).
    fn replan_slide(&mut self, t: f64) {
        let Some(s) = self.surface else { return };
        let n = s.normal_w;
        let (r_goal, heading) = heading_step(&(-n), &self.heading_y, &self.cfg.target);
        self.heading_y = heading;
        let d = match &self.coverage {
            Some(run) => run
                .plan
                .items()
                .get(run.index)
                .map_or(Vector3::zeros(), |it| it.end_w_m - it.start_w_m),
            None => {
                let d = Vector3::from(self.cfg.slide.direction);
                match self.cfg.slide.frame {
                    SlideFrame::Tool => r_goal * d,
                    SlideFrame::World => d,
                }
            }
        };
        let u = d - n * d.dot(&n);
        if u.norm() > 1e-6 {
            self.slide_dir_w = u.normalize();
        } else if self.slide_dir_w.norm() < 0.5 {
            // The direction is along the normal and there is no previous one: stay put.
            self.slide_dir_w = Vector3::zeros();
        } else {
            let prev = self.slide_dir_w - n * self.slide_dir_w.dot(&n);
            self.slide_dir_w = prev.normalize();
        }
        // The carrot moves at the commanded speed; each estimate re-projects it onto the new
        // plane (at the set depth) and turns its velocity into the new tangent direction.
        let carrot = match self.slide_carrot {
            Some((b, v, t0)) => b + v * (t - t0),
            None => self.tool_now(t).position,
        };
        let base = s.project(&carrot) - n * self.cfg.target.depth_m;
        let v_f = self.slide_dir_w * self.cfg.slide.speed_m_s;
        let first = self.slide_carrot.is_none();
        let now = self.tool_now(t);
        // Never end sooner than the current segment: toward an unchanged line the new segment
        // is then the current one, so the 5 Hz replans do not disturb the speed.
        let remaining = (self.pos_t0 + self.pos.duration_s() - t).max(0.0);
        let mut t_min = self.cfg.slide.horizon_s.max(remaining);
        let mut base = base;
        if first {
            // Start the carrot T/2 behind the set point: a rest-to-speed ramp of duration T
            // covers exactly v T / 2, so the speed rises monotonically without overshoot.
            let (probe, _) = Quintic::plan(&now.kin, &base, &v_f, &self.t_bounds, t_min);
            let t_ramp = probe.duration_s();
            base -= v_f * (0.5 * t_ramp);
            t_min = t_ramp;
        }
        self.slide_carrot = Some((base, v_f, t));
        let goal_rate = self.slide_goal_rate_update(&r_goal, t);
        self.pending_replan = None;
        self.try_replan(
            t,
            &Replan {
                base,
                v_f,
                goal: r_goal,
                goal_rate,
                t_min,
                t_min_rot: 0.0,
                sync: false,
            },
        );
    }

    /// The goal's turning rate from consecutive slide goals, filtered and capped at half the
    /// rate bound (zero without feed-forward).
    fn slide_goal_rate_update(&mut self, r_goal: &Matrix3<f64>, t: f64) -> Vector3<f64> {
        let prev = self.slide_goal_prev.replace((*r_goal, t));
        if !self.cfg.slide.attitude_rate_feedforward {
            return Vector3::zeros();
        }
        if let Some((r_prev, t_prev)) = prev
            && t - t_prev > 1e-6
        {
            let raw = log_so3(&(r_prev.transpose() * r_goal)) / (t - t_prev);
            let g = self.cfg.slide.rate_filter_gain;
            self.slide_goal_rate = Some(match self.slide_goal_rate {
                Some(w) => w * (1.0 - g) + raw * g,
                None => raw,
            });
        }
        let w = self.slide_goal_rate.unwrap_or_else(Vector3::zeros);
        let cap = 0.5 * self.cfg.rotation.rate_max_rad_s;
        if w.norm() > cap {
            w * (cap / w.norm())
        } else {
            w
        }
    }

    fn enter_leave(&mut self, t: f64) {
        self.phase = Phase::Leave;
        self.hold_in_contact = false;
        let now = self.tool_now(t);
        // Retreat along the normal to `leave_distance_m` in front of the surface (never toward
        // it), or back along the tool axis when no surface is known.
        let leave = self.cfg.phases.leave_distance_m;
        let goal = match &self.surface {
            Some(s) => {
                now.position + s.normal_w * (leave - s.signed_distance_m(&now.position)).max(0.0)
            }
            None => now.position - now.rotation.column(2) * leave,
        };
        self.replan(t, &goal, &Vector3::zeros(), &now.rotation, 0.0, true);
    }

    fn enter_hold(&mut self, t: f64) {
        // Holding keeps the contact marking (and its aborts) if the tool is in contact.
        self.hold_in_contact = self.in_contact();
        self.phase = Phase::Hold;
        let now = self.tool_now(t);
        self.replan(
            t,
            &now.position,
            &Vector3::zeros(),
            &now.rotation,
            0.0,
            true,
        );
    }

    /// Abort on a tracking error: the set point jumps to the state (deliberately
    /// discontinuous: the controller could not follow it) and holds there.
    fn reanchor(&mut self, t: f64, state: &VehicleState) {
        self.phase = Phase::Hold;
        self.pending_replan = None;
        self.hold_in_contact = false;
        let tip = self
            .frames
            .tip_position(&state.position_w_m, &state.rotation_wb);
        let r_wt = self.frames.tool_rotation(&state.rotation_wb);
        self.pos = Quintic::hold(tip);
        self.pos_t0 = t;
        self.pos_status = LimitStatus::Within;
        self.rot = AttitudeSegment::hold(r_wt);
        self.rot_t0 = t;
        self.rot_status = LimitStatus::Within;
        self.heading_y = r_wt.column(1).into_owned();
    }

    fn output(&self, t: f64, estimate: EstimateUse) -> SetPoint {
        let now = self.tool_now(t);
        let tool = PoseSetPoint {
            position_w_m: now.kin.position,
            velocity_w_m_s: now.kin.velocity,
            acceleration_w_m_s2: now.kin.acceleration,
            rotation_w: now.rotation,
            angular_velocity_w_rad_s: now.att.angular_velocity_w,
            angular_acceleration_w_rad_s2: now.att.angular_acceleration_w,
        };
        SetPoint {
            time_s: t,
            phase: self.phase,
            in_contact: self.in_contact(),
            body: body_from_tool(&tool, &self.frames),
            tool,
            abort: self.abort,
            limits: worst(self.pos_status, self.rot_status),
            replan_pending: self.pending_replan.is_some(),
            estimate,
            coverage_index: self.coverage.as_ref().map(|r| r.index),
        }
    }
}

/// The body set point of a tool set point, eq. (P6): with `r = R_Wb tip_b`,
/// `p_b = p_t - r`, `v_b = v_t - w x r`, `a_b = a_t - w' x r - w x (w x r)`, `R_Wb = R_Wt R_bt^T`.
#[must_use]
pub fn body_from_tool(tool: &PoseSetPoint, frames: &Frames) -> PoseSetPoint {
    let r_wb = frames.body_rotation(&tool.rotation_w);
    let r = r_wb * frames.tip_b_m;
    let w = tool.angular_velocity_w_rad_s;
    let dw = tool.angular_acceleration_w_rad_s2;
    PoseSetPoint {
        position_w_m: tool.position_w_m - r,
        velocity_w_m_s: tool.velocity_w_m_s - w.cross(&r),
        acceleration_w_m_s2: tool.acceleration_w_m_s2 - dw.cross(&r) - w.cross(&w.cross(&r)),
        rotation_w: r_wb,
        angular_velocity_w_rad_s: w,
        angular_acceleration_w_rad_s2: dw,
    }
}

/// A replan request kept while it is infeasible from the current set point.
#[derive(Debug, Clone, Copy)]
struct Replan {
    base: Vector3<f64>,
    v_f: Vector3<f64>,
    goal: Matrix3<f64>,
    goal_rate: Vector3<f64>,
    t_min: f64,
    t_min_rot: f64,
    sync: bool,
}

#[derive(Debug, Clone, Copy)]
struct ToolNow {
    position: Vector3<f64>,
    kin: Kinematic,
    rotation: Matrix3<f64>,
    att: AttitudeState,
}

fn check_state(s: &VehicleState) -> Result<(), PlannerError> {
    if !finite3(&s.position_w_m) {
        return Err(PlannerError::NonFiniteInput {
            field: "state.position_w_m",
        });
    }
    if !s.rotation_wb.iter().all(|x| x.is_finite()) {
        return Err(PlannerError::NonFiniteInput {
            field: "state.rotation_wb",
        });
    }
    Ok(())
}
