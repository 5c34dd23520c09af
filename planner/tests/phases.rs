//! The phase state machine: every transition fires on its condition and not before, including
//! the three aborts (estimate lost, contact force above the limit, set point too far from the
//! state), in closed loop with a perfectly tracking vehicle and exact estimates at 5 Hz.

mod common;

use common::{DT_S, EVERY, Sim, wall};
use nalgebra::Vector3;
use omav_model::Vehicle;
use omav_perception::SurfaceEstimate;
use omav_planner::{
    AbortReason, AfterContact, Command, EstimateRejection, EstimateUse, Phase, Planner,
    PlannerConfig, PlannerError, PlannerInput, VehicleState,
};

fn start() -> VehicleState {
    VehicleState::level_at(Vector3::new(0.0, 0.0, 1.0))
}

fn sim_with(cfg: PlannerConfig) -> Sim {
    let mut sim = Sim::new(cfg, wall(), start());
    sim.planner.command(Command::Approach {
        tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0),
    });
    sim
}

#[test]
fn approach_ends_after_n_agreeing_estimates() {
    let mut sim = sim_with(PlannerConfig::default());
    let n = sim.planner.config().estimate.agreement_count;
    let mut accepted = 0;
    loop {
        let sp = sim.step();
        if let EstimateUse::Accepted { agreeing } = sp.estimate {
            accepted += 1;
            assert_eq!(agreeing, accepted);
        }
        if sp.phase == Phase::Align {
            break;
        }
        assert_eq!(sp.phase, Phase::Approach);
        assert!(sim.time_s() < 5.0);
    }
    // The wall is in view from the start: the N-th estimate ends the approach, no earlier.
    assert_eq!(accepted, n);
}

#[test]
fn disagreeing_or_rejected_estimates_restart_the_count() {
    let v = Vehicle::bodie2019();
    let mut p = Planner::new(PlannerConfig::default(), &v, &start(), 0.0).unwrap();
    p.command(Command::Approach {
        tool_goal_w_m: Vector3::new(0.6, 0.0, 1.0),
    });
    let good = |tilt: f64| SurfaceEstimate {
        contact_point_m: Vector3::new(0.0, 0.0, 1.0),
        normal: Vector3::new(tilt.sin(), 0.0, -tilt.cos()),
        distance_m: 1.0,
        points_used: 200,
        rms_residual_m: 0.001,
        curvature: 0.001,
    };
    let input = |t: f64, e: Option<SurfaceEstimate>| PlannerInput {
        time_s: t,
        state: start(),
        estimate: e,
        estimate_state: None,
        external_force_w_n: Vector3::zeros(),
    };
    // Normals 10 deg apart never agree (threshold 5 deg).
    for k in 0..10 {
        let tilt = if (k as u32).is_multiple_of(2) {
            0.0
        } else {
            10f64.to_radians()
        };
        let sp = p.update(&input(0.2 * k as f64, Some(good(tilt)))).unwrap();
        assert_eq!(sp.estimate, EstimateUse::Accepted { agreeing: 1 });
        assert_eq!(sp.phase, Phase::Approach);
    }
    // Two agreeing, one rejected (too few points), two agreeing: still approaching.
    let mut bad = good(0.0);
    bad.points_used = 3;
    let seq = [
        Some(good(0.0)),
        Some(good(0.01)),
        Some(bad),
        Some(good(0.0)),
        Some(good(0.01)),
    ];
    for (k, e) in seq.into_iter().enumerate() {
        let sp = p.update(&input(2.0 + 0.2 * k as f64, e)).unwrap();
        assert_eq!(sp.phase, Phase::Approach, "k {k}");
        if k == 2 {
            assert_eq!(
                sp.estimate,
                EstimateUse::Rejected(EstimateRejection::TooFewPoints)
            );
        }
    }
    // The third agreeing one ends it.
    let sp = p.update(&input(3.0, Some(good(0.0)))).unwrap();
    assert_eq!(sp.estimate, EstimateUse::Accepted { agreeing: 3 });
    assert_eq!(sp.phase, Phase::Align);
}

#[test]
fn align_waits_for_the_state_then_contact_dwell_then_slide_leave_hold() {
    let mut sim = sim_with(PlannerConfig::default());
    sim.run_until(10.0, |sp| sp.phase == Phase::Align);
    // A tracking offset of 8 cm (above the 5 cm tolerance, below the abort limit) holds align.
    sim.state_offset_m = Vector3::new(0.0, 0.08, 0.0);
    let t_align = sim.time_s();
    sim.run_until(10.0, |sp| {
        assert_eq!(sp.phase, Phase::Align);
        sp.tool.velocity_w_m_s.norm() == 0.0 && sp.time_s > t_align + 6.0
    });
    sim.state_offset_m = Vector3::zeros();
    let sp = sim.run_until(1.0, |sp| sp.phase == Phase::Contact);
    assert!(sp.in_contact);
    // Contact: the set point goes 0.10 m behind the wall, held for the 1 s dwell.
    let t_contact = sim.time_s();
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Contact);
    assert_eq!(sp.phase, Phase::Slide);
    let settle = sim.time_s() - t_contact;
    assert!(
        settle >= sim.planner.config().phases.contact_dwell_s,
        "{settle}"
    );
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Slide);
    assert_eq!(sp.phase, Phase::Leave);
    assert!(sim.planner.slide_path_m() >= sim.planner.config().slide.distance_m);
    assert!(!sp.in_contact);
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Leave);
    assert_eq!(sp.phase, Phase::Hold);
    // Left to the leave distance in front of the wall, and stopped.
    let d = sim.surface.signed_distance_m(&sp.tool.position_w_m);
    assert!(
        (d - sim.planner.config().phases.leave_distance_m).abs() < 1e-6,
        "{d}"
    );
    assert!(sp.tool.velocity_w_m_s.norm() < 1e-9);
    assert!(sp.abort.is_none());
}

#[test]
fn touch_and_hold_after_contact() {
    let mut cfg = PlannerConfig::default();
    cfg.phases.after_contact = AfterContact::Touch;
    let mut sim = sim_with(cfg.clone());
    sim.run_until(20.0, |sp| sp.phase == Phase::Contact);
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Contact);
    assert_eq!(sp.phase, Phase::Leave);

    cfg.phases.after_contact = AfterContact::Hold;
    let mut sim = sim_with(cfg);
    sim.run_until(20.0, |sp| sp.phase == Phase::Contact);
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Contact);
    assert_eq!(sp.phase, Phase::Hold);
    assert!(sp.in_contact);
    // Holding in contact for 5 s: the tool stays 0.10 m behind the wall.
    for _ in 0..1250 {
        let sp = sim.step();
        assert_eq!(sp.phase, Phase::Hold);
        let d = sim.surface.signed_distance_m(&sp.tool.position_w_m);
        assert!((d + 0.10).abs() < 1e-9);
    }
    // A leave command ends it.
    sim.planner.command(Command::Leave);
    assert_eq!(sim.step().phase, Phase::Leave);
}

#[test]
fn abort_when_the_estimate_is_lost() {
    let mut sim = sim_with(PlannerConfig::default());
    sim.run_until(20.0, |sp| sp.phase == Phase::Contact);
    // The last estimate was at the last multiple of EVERY ticks.
    let last_estimate_s = ((sim.k - 1) / EVERY * EVERY) as f64 * DT_S;
    sim.perceive = false;
    let timeout = sim.planner.config().abort.estimate_timeout_s;
    let sp = sim.run_until(5.0, |sp| sp.phase != Phase::Contact);
    assert_eq!(sp.phase, Phase::Leave);
    let Some(AbortReason::EstimateLost { since_s }) = sp.abort else {
        panic!("{:?}", sp.abort)
    };
    assert!(
        since_s > timeout && since_s <= timeout + DT_S + 1e-9,
        "{since_s}"
    );
    assert!((sp.time_s - last_estimate_s - since_s).abs() < 1e-9);
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Leave);
    assert_eq!(sp.phase, Phase::Hold);
    assert!(sp.abort.is_some());

    // Without estimates the approach just waits: no abort.
    let mut sim = sim_with(PlannerConfig::default());
    sim.perceive = false;
    for _ in 0..2000 {
        let sp = sim.step();
        assert_eq!(sp.phase, Phase::Approach);
        assert!(sp.abort.is_none());
    }
}

#[test]
fn abort_on_contact_force() {
    let mut sim = sim_with(PlannerConfig::default());
    sim.run_until(30.0, |sp| sp.phase == Phase::Slide);
    let limit = sim.planner.config().abort.force_limit_n;
    // Just below the limit: sliding goes on.
    sim.force_w_n = Vector3::new(limit * 0.99, 0.0, 0.0);
    for _ in 0..10 {
        assert_eq!(sim.step().phase, Phase::Slide);
    }
    sim.force_w_n = Vector3::new(limit * 0.8, limit * 0.7, 0.0);
    let sp = sim.step();
    assert_eq!(sp.phase, Phase::Leave);
    assert!(matches!(sp.abort, Some(AbortReason::ForceLimit { force_n }) if force_n > limit));
    // The set point stays continuous through the abort (it retreats from where it was).
    let before = sim.planner.surface().copied().unwrap();
    let sp2 = sim.step();
    assert!((sp2.tool.position_w_m - sp.tool.position_w_m).norm() < 0.01 * DT_S);
    assert!(before.signed_distance_m(&sp2.tool.position_w_m) < 0.0);
    // A large force while holding free of the surface does not abort.
    let mut sim = Sim::new(PlannerConfig::default(), wall(), start());
    sim.force_w_n = Vector3::new(0.0, 0.0, 100.0);
    for _ in 0..10 {
        let sp = sim.step();
        assert_eq!(sp.phase, Phase::Hold);
        assert!(sp.abort.is_none());
    }
}

#[test]
fn abort_when_the_set_point_is_too_far_from_the_state() {
    let mut sim = sim_with(PlannerConfig::default());
    sim.run_until(20.0, |sp| sp.phase == Phase::Align);
    let limit = sim.planner.config().abort.tracking_position_limit_m;
    sim.state_offset_m = Vector3::new(0.0, 0.0, -(limit + 0.01));
    let sp = sim.run_until(1.0, |sp| sp.phase != Phase::Align);
    assert_eq!(sp.phase, Phase::Hold);
    let Some(AbortReason::TrackingError { position_m, .. }) = sp.abort else {
        panic!("{:?}", sp.abort)
    };
    assert!(position_m > limit);
    // Re-anchored at the state, at rest.
    assert!((sp.body.position_w_m - sim.state.position_w_m + sim.state_offset_m).norm() < 1e-9);
    assert_eq!(sp.body.velocity_w_m_s, Vector3::zeros());

    // An attitude error does it too.
    let v = Vehicle::bodie2019();
    let mut p = Planner::new(PlannerConfig::default(), &v, &start(), 0.0).unwrap();
    let tilted = VehicleState {
        position_w_m: start().position_w_m,
        rotation_wb: omav_model::so3::exp_so3(&Vector3::new(0.7, 0.0, 0.0)),
    };
    let sp = p.update(&PlannerInput::at(0.004, tilted)).unwrap();
    assert!(
        matches!(sp.abort, Some(AbortReason::TrackingError { attitude_rad, .. }) if attitude_rad > 0.6)
    );
    assert!((sp.body.rotation_w - tilted.rotation_wb).norm() < 1e-9);
}

#[test]
fn hold_command_stops_smoothly_and_bad_inputs_are_errors() {
    let mut sim = sim_with(PlannerConfig::default());
    let sp0 = sim.run_until(5.0, |sp| sp.tool.velocity_w_m_s.norm() > 0.2);
    sim.planner.command(Command::Hold);
    let sp = sim.step();
    assert_eq!(sp.phase, Phase::Hold);
    // No jump in position or velocity.
    assert!((sp.tool.velocity_w_m_s - sp0.tool.velocity_w_m_s).norm() < 0.05);
    let sp = sim.run_until(10.0, |sp| sp.tool.velocity_w_m_s.norm() < 1e-12);
    assert_eq!(sp.phase, Phase::Hold);

    let v = Vehicle::bodie2019();
    let mut p = Planner::new(PlannerConfig::default(), &v, &start(), 1.0).unwrap();
    let mut input = PlannerInput::at(0.5, start());
    assert!(matches!(
        p.update(&input),
        Err(PlannerError::TimeWentBackwards { .. })
    ));
    input.time_s = f64::NAN;
    assert!(matches!(
        p.update(&input),
        Err(PlannerError::NonFiniteInput { field: "time_s" })
    ));
    input.time_s = 2.0;
    input.external_force_w_n.x = f64::INFINITY;
    assert!(p.update(&input).is_err());
    let mut bad = PlannerConfig::default();
    bad.abort.tracking_position_limit_m = 0.05; // below the contact depth
    assert!(Planner::new(bad, &v, &start(), 0.0).is_err());
}

#[test]
fn estimate_state_compensates_latency() {
    // The cloud was captured 0.1 m further back than the current state: with the capture
    // pose the contact point lands on the wall, with the current pose it would not.
    let v = Vehicle::bodie2019();
    let now = start();
    let mut then = now;
    then.position_w_m.x -= 0.1;
    let frames = omav_planner::Frames::of(&v);
    let est = wall().estimate(&frames, &then).unwrap();
    for (capture, on_wall) in [(Some(then), true), (None, false)] {
        let mut p = Planner::new(PlannerConfig::default(), &v, &now, 0.0).unwrap();
        let mut input = PlannerInput::at(0.004, now);
        input.estimate = Some(est);
        input.estimate_state = capture;
        p.update(&input).unwrap();
        let d = wall().signed_distance_m(&p.surface().unwrap().point_w_m);
        assert_eq!(d.abs() < 1e-12, on_wall, "{d}");
    }
}

#[test]
fn whole_mission_set_point_is_continuous_and_bounded() {
    // Approach, align, contact, slide, leave, hold: per tick, the tool set point's velocity,
    // acceleration and jerk (finite differences: mean values over a tick) and its angular
    // rate stay within the configured bounds, so nothing jumps at any transition.
    let cfg = PlannerConfig::default();
    let (l, r) = (cfg.translation, cfg.rotation);
    let mut sim = sim_with(cfg);
    let mut prev = sim.step();
    let tol = 1.0 + 1e-6;
    let mut phases = vec![prev.phase];
    for _ in 0..10_000 {
        let sp = sim.step();
        let dp = (sp.tool.position_w_m - prev.tool.position_w_m).norm() / DT_S;
        let dv = (sp.tool.velocity_w_m_s - prev.tool.velocity_w_m_s).norm() / DT_S;
        let da = (sp.tool.acceleration_w_m_s2 - prev.tool.acceleration_w_m_s2).norm() / DT_S;
        assert!(
            dp <= l.velocity_max_m_s * tol,
            "t {}: mean speed {dp}",
            sp.time_s
        );
        assert!(
            dv <= l.acceleration_max_m_s2 * tol,
            "t {}: mean accel {dv}",
            sp.time_s
        );
        assert!(
            da <= l.jerk_max_m_s3 * tol,
            "t {}: mean jerk {da}",
            sp.time_s
        );
        assert!(sp.tool.angular_velocity_w_rad_s.norm() <= r.rate_max_rad_s * tol);
        let dr = omav_model::so3::attitude_error_log(&prev.tool.rotation_w, &sp.tool.rotation_w)
            .norm()
            / DT_S;
        assert!(
            dr <= r.rate_max_rad_s * tol,
            "t {}: mean rate {dr}",
            sp.time_s
        );
        assert_eq!(sp.limits, omav_planner::LimitStatus::Within);
        if phases.last() != Some(&sp.phase) {
            phases.push(sp.phase);
        }
        prev = sp;
    }
    use Phase::*;
    assert_eq!(phases, [Approach, Align, Contact, Slide, Leave, Hold]);
}

#[test]
fn leave_never_moves_toward_the_surface() {
    // A force abort during the approach, 1.1 m from the wall (surface known): the leave goal
    // is where the set point already is (it is farther than the leave distance), not 0.4 m
    // in front of the wall.
    let mut sim = sim_with(PlannerConfig::default());
    sim.run_until(1.0, |sp| {
        sp.estimate != EstimateUse::None && sp.time_s > 0.1
    });
    sim.force_w_n = Vector3::new(0.0, 0.0, 100.0);
    let sp = sim.step();
    assert_eq!(sp.phase, Phase::Leave);
    sim.force_w_n = Vector3::zeros();
    let sp = sim.run_until(10.0, |sp| sp.phase == Phase::Hold);
    let d = sim.surface.signed_distance_m(&sp.tool.position_w_m);
    assert!(d > 0.5, "ended {d} m from the wall");
}

#[test]
fn hold_command_in_contact_keeps_the_contact_marking() {
    let mut sim = sim_with(PlannerConfig::default());
    sim.run_until(30.0, |sp| sp.phase == Phase::Slide);
    sim.planner.command(Command::Hold);
    let sp = sim.step();
    assert_eq!(sp.phase, Phase::Hold);
    assert!(sp.in_contact);
    // ... and so the estimate-lost abort still guards it.
    sim.perceive = false;
    let sp = sim.run_until(2.0, |sp| sp.phase != Phase::Hold);
    assert_eq!(sp.phase, Phase::Leave);
    assert!(matches!(sp.abort, Some(AbortReason::EstimateLost { .. })));
}

#[test]
fn slide_along_the_normal_leaves_at_once() {
    let mut cfg = PlannerConfig::default();
    cfg.slide.direction = [0.0, 0.0, 1.0]; // z_t: into the surface, no tangent part
    let mut sim = sim_with(cfg);
    sim.run_until(30.0, |sp| sp.phase == Phase::Contact);
    let sp = sim.run_until(10.0, |sp| sp.phase != Phase::Contact);
    assert_eq!(sp.phase, Phase::Leave);
}

#[test]
fn non_finite_approach_goal_is_an_error() {
    let v = Vehicle::bodie2019();
    let mut p = Planner::new(PlannerConfig::default(), &v, &start(), 0.0).unwrap();
    p.command(Command::Approach {
        tool_goal_w_m: Vector3::new(f64::NAN, 0.0, 0.0),
    });
    assert!(matches!(
        p.update(&PlannerInput::at(0.004, start())),
        Err(PlannerError::NonFiniteInput { .. })
    ));
    // Dropped: the next tick holds.
    assert_eq!(
        p.update(&PlannerInput::at(0.008, start())).unwrap().phase,
        Phase::Hold
    );
}
