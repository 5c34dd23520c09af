//! Sliding (eq. (S1), the paper's pure pursuit at 5 Hz and 0.17 m/s): fed exact estimates, the
//! tool set point stays at the set depth behind the surface and moves at the commanded speed,
//! on a plane and inside a barrel vault whose normal sweeps through the vertical (where the
//! heading must not flip).

mod common;

use common::{Sim, wall};
use nalgebra::{Matrix3, Vector3};
use omav_model::so3::exp_so3;
use omav_planner::{ExactSurface, LimitStatus, Phase, PlannerConfig, SlideFrame, VehicleState};

/// Steady-slide statistics: worst depth error (m), worst relative speed error, worst angle
/// between z_t and the true inward direction (rad), smallest y_t . y_t(previous tick).
struct SlideStats {
    depth_err_m: f64,
    speed_err: f64,
    axis_err_rad: f64,
    min_heading_dot: f64,
    samples: usize,
    path_m: f64,
}

fn run_slide(sim: &mut Sim, max_s: f64) -> SlideStats {
    let cfg = sim.planner.config().clone();
    let depth = cfg.target.depth_m;
    let speed = cfg.slide.speed_m_s;
    sim.run_until(max_s, |sp| sp.phase == Phase::Slide);
    let t_slide = sim.time_s();
    let mut st = SlideStats {
        depth_err_m: 0.0,
        speed_err: 0.0,
        axis_err_rad: 0.0,
        min_heading_dot: 1.0,
        samples: 0,
        path_m: 0.0,
    };
    let mut y_prev: Option<Vector3<f64>> = None;
    loop {
        let sp = sim.step();
        assert!(sp.abort.is_none(), "{:?}", sp.abort);
        if sp.phase != Phase::Slide {
            st.path_m = sim.planner.slide_path_m();
            assert!(st.path_m >= cfg.slide.distance_m);
            break;
        }
        assert_eq!(sp.limits, LimitStatus::Within);
        let tip = sp.tool.position_w_m;
        let y = sp.tool.rotation_w.column(1).into_owned();
        if let Some(yp) = y_prev {
            st.min_heading_dot = st.min_heading_dot.min(y.dot(&yp));
        }
        y_prev = Some(y);
        // Skip the speed ramp (jerk-limited at 5 m/s^3: 1.15 s to 0.17 m/s) and the last 0.1 m.
        let remaining = cfg.slide.distance_m - sim.planner.slide_path_m();
        if sim.time_s() - t_slide < 1.5 || remaining < 0.1 {
            continue;
        }
        st.samples += 1;
        st.depth_err_m = st
            .depth_err_m
            .max((sim.surface.signed_distance_m(&tip) + depth).abs());
        let v = sp.tool.velocity_w_m_s.norm();
        st.speed_err = st.speed_err.max((v - speed).abs() / speed);
        // z_t against the true normal at the tool axis' intersection.
        let z_t = sp.tool.rotation_w.column(2).into_owned();
        if let Some((_, n)) = sim.surface.intersect(&sp.body.position_w_m, &z_t) {
            st.axis_err_rad = st.axis_err_rad.max(z_t.dot(&-n).clamp(-1.0, 1.0).acos());
        }
    }
    st
}

#[test]
fn slide_on_a_plane() {
    for frame in [SlideFrame::Tool, SlideFrame::World] {
        let mut cfg = PlannerConfig::default();
        cfg.slide.frame = frame;
        cfg.slide.direction = match frame {
            SlideFrame::Tool => [-1.0, 0.0, 0.0], // paper: C_t^{-x}
            SlideFrame::World => [0.0, 1.0, 0.3], // projected onto the wall
        };
        let start = VehicleState::level_at(Vector3::new(0.0, 0.0, 1.0));
        let mut sim = Sim::new(cfg, wall(), start);
        sim.planner.command(omav_planner::Command::Approach {
            tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0),
        });
        let st = run_slide(&mut sim, 30.0);
        assert!(st.samples > 300, "{}", st.samples);
        assert!(
            st.depth_err_m < 1e-6,
            "{frame:?}: depth error {}",
            st.depth_err_m
        );
        assert!(
            st.speed_err < 0.01,
            "{frame:?}: speed error {}",
            st.speed_err
        );
        assert!(
            st.axis_err_rad < 1e-6,
            "{frame:?}: axis error {}",
            st.axis_err_rad
        );
        assert!(st.min_heading_dot > 0.9999);
        assert!((st.path_m - 0.53).abs() < 0.005, "{}", st.path_m);
    }
}

/// Barrel vault: axis along y_W at 3 m, radius 1.5 m. The vehicle starts below it with the
/// tool (phi_t = 90 deg: along x_b) pointing up at 30 deg from the vertical, toward -x, and
/// slides along +x_W over the crown to 20 deg on the other side. Returns the statistics and
/// the final tool axis.
fn run_vault(feedforward: bool, noise: (f64, f64)) -> (SlideStats, Vector3<f64>) {
    let radius = 1.5;
    let vault = ExactSurface::CylinderInside {
        axis_point_w_m: Vector3::new(0.0, 0.0, 3.0),
        axis_w: Vector3::y(),
        radius_m: radius,
    };
    let mut cfg = PlannerConfig::default();
    cfg.phases.approach_keep_attitude = true;
    cfg.slide.frame = SlideFrame::World;
    cfg.slide.direction = [1.0, 0.0, 0.0];
    cfg.slide.distance_m = radius * 50f64.to_radians();
    cfg.slide.attitude_rate_feedforward = feedforward;
    let tilt = 30f64.to_radians();
    // z_t = x_b = (-sin 30, 0, cos 30): pitch the body by -(90 + 30) deg about y.
    let r_wb: Matrix3<f64> = exp_so3(&(Vector3::y() * -(std::f64::consts::FRAC_PI_2 + tilt)));
    assert!((r_wb.column(0) - Vector3::new(-tilt.sin(), 0.0, tilt.cos())).norm() < 1e-12);
    let frames = omav_planner::Frames::of(&omav_model::Vehicle::bodie2019());
    // Tool tip 0.5 m from the vault, on the line through the vault's axis.
    let dir = r_wb.column(0).into_owned();
    let tip = Vector3::new(0.0, 0.0, 3.0) - dir * (radius - 0.5);
    let start = VehicleState {
        position_w_m: tip - r_wb * frames.tip_b_m,
        rotation_wb: r_wb,
    };
    let mut sim = Sim::new(cfg, vault, start);
    sim.noise = noise;
    sim.planner
        .command(omav_planner::Command::Approach { tool_goal_w_m: tip });
    let st = run_slide(&mut sim, 40.0);
    let z_end = sim.step().tool.rotation_w.column(2).into_owned();
    (st, z_end)
}

#[test]
fn slide_over_the_crown_of_a_vault() {
    let (st, z_end) = run_vault(true, (0.0, 0.0));
    assert!(st.samples > 1000, "{}", st.samples);
    // Pursuit on the tangent plane of a 1.5 m vault, re-projected at 5 Hz: measured 0.8 mm.
    assert!(st.depth_err_m < 2e-3, "depth error {}", st.depth_err_m);
    // Measured 0.04 %.
    assert!(st.speed_err < 0.01, "speed error {}", st.speed_err);
    // With the goal turning at the estimated rate: measured 0.21 deg.
    assert!(
        st.axis_err_rad < 0.5f64.to_radians(),
        "axis error {}",
        st.axis_err_rad
    );
    // No flip over the crown.
    assert!(st.min_heading_dot > 0.9999, "{}", st.min_heading_dot);
    // It did cross the crown: the tool axis ended past the vertical, leaning toward +x.
    assert!(z_end.x > 0.2, "{z_end:?}");
}

#[test]
fn without_rate_feedforward_the_attitude_lags_the_vault() {
    // Rest-to-rest attitude goals at 5 Hz while the normal turns at 0.11 rad/s: measured
    // 2.07 deg of lag, ten times the feed-forward's.
    let (st, _) = run_vault(false, (0.0, 0.0));
    assert!(
        st.axis_err_rad > 1f64.to_radians(),
        "axis error {}",
        st.axis_err_rad
    );
    assert!(st.depth_err_m < 2e-3 && st.speed_err < 0.01);
}

#[test]
fn slide_over_the_vault_with_noisy_estimates() {
    // Estimates with 0.5 deg of normal tilt noise (per axis) and 2 mm of contact point noise
    // along the normal: the mission still runs through (no abort), within the bounds, and
    // the set point stays near the surface and at speed. Measured: depth 3.3 mm, speed
    // 0.75 %, axis 2.2 deg with the rate feed-forward (3.1 deg without).
    let noise = (0.5f64.to_radians(), 0.002);
    let (st, z_end) = run_vault(true, noise);
    assert!(st.samples > 1000);
    assert!(st.depth_err_m < 0.01, "depth error {}", st.depth_err_m);
    assert!(st.speed_err < 0.02, "speed error {}", st.speed_err);
    assert!(
        st.axis_err_rad < 3f64.to_radians(),
        "axis error {}",
        st.axis_err_rad
    );
    assert!(st.min_heading_dot > 0.999);
    assert!(z_end.x > 0.2);
    let (off, _) = run_vault(false, noise);
    assert!(off.axis_err_rad > st.axis_err_rad);
}
