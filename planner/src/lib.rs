//! # omav-planner
//!
//! Surface-relative 6-DoF set points for contact inspection with an omnidirectional aerial
//! vehicle: section IV-E of Bodie et al., *An Omnidirectional Aerial Manipulation Platform for
//! Contact-Based Inspection* (RSS 2019), and beyond it (continuity through a vertical normal,
//! bounded trajectories, aborts, coverage of a patch).
//!
//! ## Frames
//! World `W` (`z` up), body `b` (centre of mass), tool `t` and camera `c`, all as in
//! `omav_model`. `R_ab` maps coordinates in `b` to `a`. The tool axis `z_t` passes through the
//! body origin, `y_t = y_b`, and `z_t` is declined `phi_t` from `-z_b` toward `+x_b`
//! ([`omav_model::Vehicle::tool_rotation_body`] gives `R_bt`). Perception reports the plane in
//! the camera frame with the normal pointing back toward the sensor (out of the surface).
//!
//! ## The surface target
//! ```text
//! c_W = p + R_Wb (p_bc + R_bc c_c),   n_W = R_Wb R_bc n_c                          (P1)
//! z_t = -n_W,   y_h = +-(e_z x z_t) / |e_z x z_t|   (sign: the one closer to y_prev) (P2)
//! y_t = Rot(z_t, w beta) y_p,  y_p = normalize(y_prev - (y_prev . z_t) z_t),
//!       beta = angle from y_p to y_h about z_t (|beta| <= 90 deg),
//!       w = smoothstep((angle(z_t, vertical) - a_0) / (a_1 - a_0)),  x_t = y_t x z_t   (P3)
//! R_Wb = R_Wt R_bt^T                 (so y_b = R_Wb e_y = y_t: y_b is horizontal)      (P4)
//! p_t = c_W - depth n_W  (contact),  c_W + standoff n_W (align);  p_b = p_t - R_Wb t_b  (P5)
//! ```
//! with `t_b` the tool tip in the body frame and `y_prev` the heading of the previous target
//! ([`heading_step`]). The paper fixes the rotation about `z_t` by
//! "`y_b` in the ground plane", (P2). When the normal is vertical (the crown of a vault, a
//! floor) `e_z x z_t` vanishes and that rule fixes nothing; near it `y_h` turns fast with small
//! changes of the normal. (P3) therefore blends, as the tool axis comes within
//! `vertical_blend_end_rad` (20 deg) of the vertical, toward the previous heading projected
//! onto the new tangent plane, and uses it alone within `vertical_blend_start_rad` (5 deg). The
//! sign in (P2) is chosen by continuity, not by a fixed convention: sliding over the crown of a
//! vault, `e_z x z_t` changes sign, and a fixed sign would flip the vehicle by a half turn about
//! `z_t`; with the continuity rule the vehicle keeps pitching the same way. From a level start
//! facing a wall the continuity rule gives the upright attitude. Inside the blend zone the
//! heading relaxes toward horizontal by the fraction `w` per update, so each update turns it by
//! at most `w * 90 deg` beyond the motion of the axis; within `a_0` of the vertical `y_b` is not
//! horizontal, beyond `a_1` it is exactly. (No rule can be horizontal outside a zone around the
//! vertical and a continuous function of the axis' path for every path: the horizontal field
//! winds around the vertical. What the planner guarantees is no half-turn flip of the target,
//! and a continuous set point always, since the trajectory layer rate-limits every change.)
//!
//! ## Which set point the controller gets
//! Trajectories are planned for the **tool tip** (position, and the tool attitude `R_Wt`):
//! the contact geometry and the slide speed are properties of the tip. Every [`SetPoint`]
//! carries both the tool set point and the rigidly attached **body** set point,
//! ```text
//! r = R_Wb t_b,  p_b = p_t - r,  v_b = v_t - w x r,  a_b = a_t - w' x r - w x (w x r)   (P6)
//! ```
//! (`w`, `w'` in world coordinates, equal for both frames). The impedance controller of
//! eq. (4)-(6) regulates the body pose `xi = {p, p', p'', R, w, w'}` (paper, fig. 3), so it
//! takes [`SetPoint::body`]; its selective stiffness is rotated by `R_bt`, which is why the tool
//! attitude matters. Body-frame rates are [`PoseSetPoint::angular_velocity_local_rad_s`].
//!
//! ## Trajectories
//! Translation: quintic segments from the current set point `(p0, v0, a0)` to
//! `(p_f, v_f, 0)` in `T` s, `p_f = base + v_f T` (a rest point, or a line followed at `v_f`):
//! ```text
//! p(t) = p0 + v0 t + a0 t^2/2 + c3 t^3 + c4 t^4 + c5 t^5,  D = p_f - p0,
//! c3 = (20 D - (8 v_f + 12 v0) T - 3 a0 T^2) / (2 T^3)
//! c4 = (-30 D + (14 v_f + 16 v0) T + 3 a0 T^2) / (2 T^4)
//! c5 = (12 D - 6 (v_f + v0) T - a0 T^2) / (2 T^5)                                    (T1)
//! ```
//! `T` is the shortest duration for which certified upper bounds of `|v|`, `|a|`, `|j|` (sampled
//! maxima plus `K h^2 / 8`, `K` the Bernstein hull bound of the second derivative; see
//! [`trajectory`]; within 1 % of the true peaks) are within [`TranslationLimits`]. Attitude:
//! ```text
//! R(t) = R_g exp(hat(w_g t)) exp(hat(phi(t))),  phi(0) = log(R_g^T R_0),  phi(T) = phi'(T) = 0,
//! w_b = exp(-hat(phi)) w_g + J_r(phi) phi'                                             (T2)
//! ```
//! with `phi` a quintic as (T1) and `w_g` the goal's turning rate (zero except in the slide,
//! where it is the filtered rate of consecutive attitude goals: the surface turning under the
//! tool). For a fixed goal from rest this is exactly the SO(3) geodesic with a minimum-jerk time
//! scaling. The singular values of `J_r` are at most 1, so `|w| <= |w_g| + |phi'|` and the
//! rate bound is rigorous. Every replan starts from the current set point's `p, v, a` and
//! `R, w, w'`, so the set point never jumps (only an abort on a tracking error re-anchors it to
//! the state, deliberately). A replan that cannot meet the bounds from the current set point
//! (the state moves too fast toward the wrong side) is not taken: the current, certified
//! segments go on and the replan is retried every tick ([`SetPoint::replan_pending`]) until it
//! is feasible or they have ended.
//!
//! ## Phases
//! ```text
//! Hold --Approach cmd--> Approach --N agreeing estimates--> Align --set point near goal,
//! state near set point--> Contact --set point near goal + dwell--> Slide --path >= distance-->
//! Leave --done--> Hold
//!                    (or Touch: Contact -> Leave; or Hold in contact)
//! aborts: |f_ext| > force_limit (approach, align, in contact) -> Leave;
//!         no valid estimate for > timeout (align, contact, slide, hold in contact) -> Leave;
//!         |p_b,set - p| or |log(R_set^T R)| above the tracking limits (any phase) -> Hold at
//!         the state.
//! ```
//! "Near goal": the set point within `phases.align_*_tolerance` of the current segments' goal
//! (not "segments finished": with noisy estimates each estimate moves the goal a little and the
//! segments need not end between two estimates). "Agreeing": consecutive valid estimates (passing [`EstimateGate`]) whose world normals differ
//! by at most `normal_agreement_rad` and whose contact points lie within
//! `distance_agreement_m` of the previous plane. Align and contact aim at an anchor (the contact
//! point at the start of align) projected onto each new plane, so the target does not wander
//! as the tool axis sweeps the surface while the attitude turns. Slide is the paper's pure
//! pursuit at the perception rate:
//! ```text
//! u = normalize(d - (d . n) n),  q_k = proj_plane_k(q_{k-1} + v_{k-1} (t_k - t_{k-1})) - depth n,
//! v_k = speed u,  segment from the set point to the line q_k + v_k (t - t_k),  T >= horizon  (S1)
//! ```
//! with `d` the commanded direction (tool frame, paper: `-x_t`, or world) and `q_0` the set point
//! when the slide starts. The carrot `q` moves at the commanded speed and is re-projected onto
//! each new plane; the set point joins its line within the horizon. Between estimates the
//! segment's tail continues at `v_k`, so the set point keeps moving at the commanded speed.
//!
//! ## Coverage
//! [`CoveragePlan`]: a raster on the tangent plane of a seed estimate, rows along `y_t`,
//! spacing `s`, boustrophedon order, `p_ij = c + (i s - W/2) y_t + (j s - H/2) (n x y_t)` (C1).
//! [`Planner::start_coverage`] visits every item (transit at standoff keeping the attitude,
//! align on fresh estimates, contact, touch or slide the row, leave); [`coverage::preview`]
//! returns the set-point sequence of a run on a known surface, contact intervals marked.
//!
//! ## Use
//! ```
//! use nalgebra::Vector3;
//! use omav_model::Vehicle;
//! use omav_planner::{Command, ExactSurface, Phase, Planner, PlannerConfig, PlannerInput, VehicleState};
//!
//! let vehicle = Vehicle::bodie2019();
//! let start = VehicleState::level_at(Vector3::new(0.0, 0.0, 1.0));
//! let mut planner = Planner::new(PlannerConfig::default(), &vehicle, &start, 0.0).unwrap();
//! let wall = ExactSurface::Plane { point_w_m: Vector3::new(1.5, 0.0, 0.0), normal_w: -Vector3::x() };
//! planner.command(Command::Approach { tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0) });
//! let mut state = start;
//! let mut phases = vec![];
//! for k in 0..6000 {
//!     let t = k as f64 * 0.004; // 250 Hz control, 5 Hz perception
//!     let estimate = if k % 50 == 0 { wall.estimate(planner.frames(), &state) } else { None };
//!     let sp = planner
//!         .update(&PlannerInput { time_s: t, state, estimate, estimate_state: None, external_force_w_n: Vector3::zeros() })
//!         .unwrap();
//!     // A perfectly tracking vehicle whose tool stops on the wall.
//!     state = omav_planner::coverage::blocked_state(&sp, &wall);
//!     if phases.last() != Some(&sp.phase) { phases.push(sp.phase); }
//! }
//! use Phase::*;
//! assert_eq!(phases, [Approach, Align, Contact, Slide, Leave, Hold]);
//! // The slide covered the paper's 0.53 m.
//! assert!((planner.slide_path_m() - 0.53).abs() < 0.01);
//! ```
//!
//! ## Limits (honest)
//! - Perception latency is compensated only if the caller passes the capture pose
//!   ([`PlannerInput::estimate_state`]); otherwise the state of the arrival tick is used (a
//!   50 ms latency at 0.17 m/s is 8.5 mm along the surface).
//! - Bounds hold on the tool tip. The body's velocity adds `|w| |t_b|` (0.8 rad/s x 0.6 m =
//!   0.48 m/s at the defaults); plan with that in mind.
//! - The bound on the attitude's second and third derivatives is on `phi''`, `phi'''`; the true
//!   angular acceleration adds terms that vanish on a geodesic from rest and with `w_g = 0`,
//!   and are second order in the rates otherwise. The angular acceleration output is a central
//!   difference (step 0.1 ms) of the analytic rate.
//! - Aggressive goal changes can make a replan wait (tests: about 15 % of replans to random
//!   goals at 5 Hz wait, 33 ms on average). A segment that ends on the slide's line at constant
//!   velocity may leave no feasible turn; the plan is then taken anyway and
//!   [`SetPoint::limits`] reports [`LimitStatus::Exceeded`] with its certified ratio.
//! - The slide's rate feed-forward differentiates consecutive normals: with noisy estimates it
//!   amplifies the normal noise by about `rate_filter_gain / period` (it is capped at half the
//!   rate bound). Turn it off (`slide.attitude_rate_feedforward = false`) for noisy perception;
//!   the attitude then lags a turning surface (2.1 deg on the tests' 1.5 m vault at 0.17 m/s,
//!   against 0.2 deg with it).
//! - The force abort compares the magnitude of the whole estimated external force with its
//!   limit: it must exceed the intended push force (impedance stiffness times the depth).
//! - A new approach command is obeyed from wherever the vehicle is, even in contact: leave
//!   first.
//! - Attitude goals a half turn away are ambiguous (the logarithm's axis flips at `pi`).
//! - On a curved surface the slide follows the tangent plane of the latest estimate between
//!   estimates; the depth error grows with `(speed period)^2 / (2 radius)` (0.8 mm on a 1.5 m
//!   vault at the defaults; measured in the tests).
//! - `in_contact` marks the contact phase from its start (the push from standoff), the slide,
//!   and holding in contact: the intervals in which the tool is *commanded* into the surface.
//! - Coverage rasters lie on the seed's tangent plane; on a curved patch each point is
//!   re-projected onto the local estimate, so spacing is measured on the tangent plane, not
//!   along the surface.
//! - Abort "estimate lost" is a time-out, not a quality trend: a slowly degrading estimate that
//!   still passes the gate is used.

#![warn(missing_docs)]

pub mod config;
pub mod coverage;
mod error;
pub mod planner;
pub mod so3_ext;
pub mod synthetic;
pub mod target;
pub mod trajectory;

pub use config::{
    AbortConfig, AfterContact, CoverageConfig, CoverageMode, DEFAULT_PLANNER_TOML, EstimateGate,
    PhaseConfig, PlannerConfig, RotationLimits, SlideConfig, SlideFrame, TargetConfig,
    TranslationLimits,
};
pub use coverage::{CoverageItem, CoveragePlan};
pub use error::PlannerError;
pub use planner::{
    AbortReason, Command, EstimateUse, Phase, Planner, PlannerInput, PoseSetPoint, SetPoint,
    body_from_tool,
};
pub use synthetic::ExactSurface;
pub use target::{
    EstimateRejection, Frames, SurfaceInWorld, TargetPose, VehicleState, heading_step,
    surface_in_world, surface_target, tool_attitude,
};
pub use trajectory::{AttitudeSegment, AttitudeState, Bounds, Kinematic, LimitStatus, Quintic};
