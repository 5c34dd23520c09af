//! The surface target (eqs. (P1)-(P5)): for random planes seen from random vehicle poses, the
//! tool axis `z_t` is anti-parallel to the normal, `y_b` is horizontal and the tool tip lies
//! at the set depth behind the surface; and sweeping the normal over the vertical (the crown
//! of a vault) changes the target attitude continuously, without the half-turn flip that the
//! plain "`y_b` horizontal" rule makes there.

use nalgebra::{Matrix3, Vector3};
use omav_model::Vehicle;
use omav_model::so3::{attitude_error_log, exp_so3};
use omav_perception::SurfaceEstimate;
use omav_planner::{
    EstimateGate, Frames, SurfaceInWorld, TargetConfig, VehicleState, heading_step,
    surface_in_world, surface_target, tool_attitude,
};
use proptest::prelude::*;

fn unit() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 1e-2)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z).normalize())
}

fn vehicle(phi_t_rad: f64) -> Vehicle {
    let mut v = Vehicle::bodie2019();
    v.tool.phi_t_rad = phi_t_rad;
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_planes(
        n in unit(),
        rot in unit(),
        angle in 0.0..1.0f64,
        pos in (-3.0..3.0f64, -3.0..3.0f64, 0.5..3.0f64),
        point in (-0.5..0.5f64, -0.5..0.5f64, 0.5..2.0f64),
        phi_t in prop::sample::select(vec![30f64.to_radians(), 90f64.to_radians()]),
        depth in 0.0..0.3f64,
    ) {
        let cfg = TargetConfig { depth_m: depth, ..TargetConfig::default() };
        let v = vehicle(phi_t);
        let frames = Frames::of(&v);
        let state = VehicleState {
            position_w_m: Vector3::new(pos.0, pos.1, pos.2),
            rotation_wb: exp_so3(&(rot * angle)),
        };
        // The estimate as perception reports it, built independently from the model's frames.
        let r_wc = state.rotation_wb * v.camera_rotation_body();
        let cam_w = state.position_w_m + state.rotation_wb * v.camera_position_body_m();
        let c_c = Vector3::new(point.0, point.1, point.2);
        let z_c = Vector3::z(); // camera aligned with the tool: optical axis along z_t
        let n_c = if n.dot(&z_c) > 0.0 { -n } else { n };
        let est = SurfaceEstimate {
            contact_point_m: c_c,
            normal: n_c,
            distance_m: c_c.z,
            points_used: 100,
            rms_residual_m: 0.001,
            curvature: 0.001,
        };
        prop_assert!(EstimateGate::default().check(&est).is_ok());
        let s = surface_in_world(&est, &frames, &state);
        let c_w = cam_w + r_wc * c_c;
        let n_w = r_wc * n_c;
        prop_assert!((s.point_w_m - c_w).norm() < 1e-9);
        prop_assert!((s.normal_w - n_w).norm() < 1e-9);

        let y_prev = state.rotation_wb.column(1).into_owned();
        let t = surface_target(&s, -depth, &y_prev, &cfg, &frames);
        let r_wt = t.tool_rotation_w;
        // A rotation.
        prop_assert!((r_wt.transpose() * r_wt - Matrix3::identity()).norm() < 1e-9);
        prop_assert!((r_wt.determinant() - 1.0).abs() < 1e-9);
        // z_t anti-parallel to the outward normal.
        prop_assert!((r_wt.column(2) + n_w).norm() < 1e-9);
        // The tip at the set depth behind the surface, on the normal through the contact point.
        prop_assert!((t.tool_position_w_m - (c_w - n_w * depth)).norm() < 1e-9);
        // Body attitude R_Wb = R_Wt R_bt^T: its tool axis is z_t, and y_b = y_t.
        let r_wb = t.body_rotation_w;
        prop_assert!((r_wb * v.tool_axis_body() - r_wt.column(2)).norm() < 1e-9);
        prop_assert!((r_wb.column(1) - r_wt.column(1)).norm() < 1e-9);
        // The body's tool tip is the target tip.
        prop_assert!((t.body_position_w_m + r_wb * v.tool_tip_body_m() - t.tool_position_w_m).norm() < 1e-9);
        // y_b horizontal wherever the rule is defined (tool axis beyond the blend zone).
        let from_vertical = n_w.z.abs().acos().min(std::f64::consts::PI - n_w.z.abs().acos());
        if from_vertical > cfg.vertical_blend_end_rad {
            prop_assert!(r_wb.column(1).z.abs() < 1e-9, "y_b = {:?}", r_wb.column(1));
        }
    }
}

/// Naive "y_b horizontal" heading with a fixed sign convention, as public planners use it.
fn naive(z: &Vector3<f64>) -> Vector3<f64> {
    Vector3::z().cross(z).normalize()
}

/// Sweeps the tool axis along `z(s)`, feeding each target's `y_t` back as the previous
/// heading; returns the largest attitude step over the largest tool-axis step ratio, the
/// largest attitude step (rad), and the smallest `y . y_prev`.
fn sweep(z_of: impl Fn(f64) -> Vector3<f64>, steps: usize) -> (f64, f64, f64) {
    let cfg = TargetConfig::default();
    let mut y = Vector3::y();
    let mut r_prev_y = y;
    let mut r_prev: Option<Matrix3<f64>> = None;
    let mut z_prev = z_of(0.0);
    let (mut worst_ratio, mut worst_step, mut min_dot) = (0.0f64, 0.0f64, 1.0f64);
    for k in 0..=steps {
        let z = z_of(k as f64 / steps as f64);
        let (r, next) = heading_step(&z, &y, &cfg);
        assert!((r.column(2) - z).norm() < 1e-12);
        if let Some(rp) = r_prev {
            let step = attitude_error_log(&rp, &r).norm();
            let dz = z.dot(&z_prev).clamp(-1.0, 1.0).acos();
            worst_step = worst_step.max(step);
            if dz > 0.0 {
                worst_ratio = worst_ratio.max(step / dz);
            }
            min_dot = min_dot.min(r.column(1).dot(&r_prev_y));
        }
        r_prev_y = r.column(1).into_owned();
        y = next;
        r_prev = Some(r);
        z_prev = z;
    }
    (worst_ratio, worst_step, min_dot)
}

#[test]
fn vault_sweep_through_the_vertical_is_continuous() {
    // z_t from 40 deg on one side of the vertical to 40 deg on the other, in the x-z plane:
    // the crown of a barrel vault, 0.05 deg per step.
    let a = 40f64.to_radians();
    let z_of = |s: f64| {
        let th = -a + 2.0 * a * s;
        Vector3::new(th.sin(), 0.0, th.cos())
    };
    let (ratio, step, min_dot) = sweep(z_of, 1600);
    // Rotating about y only: the attitude turns exactly as much as the axis.
    assert!(ratio < 1.0 + 1e-6, "ratio {ratio}");
    assert!(step < 0.06f64.to_radians(), "step {step}");
    assert!(min_dot > 0.9999, "heading flipped: {min_dot}");
    // The naive rule flips y by a half turn at the crown.
    let before = naive(&z_of(0.49));
    let after = naive(&z_of(0.51));
    assert!(before.dot(&after) < -0.999);
}

#[test]
fn sweep_passing_near_the_vertical_does_not_flip() {
    // The tool axis passes the vertical at an offset (2 deg: inside the blend start, 10 deg:
    // inside the blend zone, 30 deg: outside), crossing the y-z plane, 0.02 deg per step.
    for offset_deg in [2.0f64, 3.54, 10.0, 30.0] {
        let off = offset_deg.to_radians();
        let a = 40f64.to_radians();
        let z_of = |s: f64| {
            let th = -a + 2.0 * a * s;
            exp_so3(&(Vector3::x() * off)) * Vector3::new(th.sin(), 0.0, th.cos())
        };
        let (_, step, min_dot) = sweep(z_of, 4000);
        // Largest target step 1 deg per 0.02 deg of axis motion (measured: 0.8 deg at the
        // 3.54 deg offset, where the axis' azimuth swings by 90 deg inside the blend start and
        // the heading catches up on the way out), no half turn; through the vertical the naive
        // rule flips (see the vault test).
        assert!(
            step < 1f64.to_radians(),
            "offset {offset_deg}: step {} deg",
            step.to_degrees()
        );
        assert!(min_dot > 0.999, "offset {offset_deg}: {min_dot}");
    }
}

#[test]
fn inside_the_blend_start_the_previous_heading_is_kept() {
    let cfg = TargetConfig::default();
    let z = exp_so3(&(Vector3::new(0.3, 1.0, 0.0).normalize() * 0.03)) * Vector3::z();
    let y_prev = Vector3::new(0.2, 1.0, 0.1).normalize();
    let r = tool_attitude(&z, &y_prev, &cfg);
    let proj = (y_prev - z * y_prev.dot(&z)).normalize();
    assert!((r.column(1) - proj).norm() < 1e-12);
    // Straight down (a floor) works as well.
    let r = tool_attitude(&-Vector3::z(), &Vector3::y(), &cfg);
    assert!((r.column(1) - Vector3::y()).norm() < 1e-12);
}

#[test]
fn normal_is_oriented_toward_the_sensor() {
    let v = Vehicle::bodie2019();
    let frames = Frames::of(&v);
    let state = VehicleState::level_at(Vector3::zeros());
    // A normal reported pointing away from the camera (along z_c) is flipped back.
    let est = SurfaceEstimate {
        contact_point_m: Vector3::new(0.0, 0.0, 1.0),
        normal: Vector3::z(),
        distance_m: 1.0,
        points_used: 100,
        rms_residual_m: 0.0,
        curvature: 0.0,
    };
    let s: SurfaceInWorld = surface_in_world(&est, &frames, &state);
    let z_t = frames.r_bt.column(2);
    assert!(s.normal_w.dot(&z_t) < -0.999);
}

#[test]
fn tool_axis_in_camera_matches_the_contact_point_of_exact_estimates() {
    // For the paper's tool angles, an exact estimate's contact point lies on the axis that
    // `Frames::tool_axis_in_camera` gives, at `distance_m` from its origin.
    for phi in [30f64.to_radians(), 90f64.to_radians()] {
        let frames = Frames::of(&vehicle(phi));
        let (o, d) = frames.tool_axis_in_camera();
        let state = VehicleState {
            position_w_m: Vector3::new(0.2, -0.1, 1.0),
            rotation_wb: exp_so3(&Vector3::new(0.1, -0.2, 0.3)),
        };
        let z_t = state.rotation_wb * frames.r_bt.column(2);
        let plane = omav_planner::ExactSurface::Plane {
            point_w_m: state.position_w_m + z_t * 1.5,
            normal_w: -(z_t + Vector3::new(0.1, 0.2, 0.0)).normalize(),
        };
        let e = plane.estimate(&frames, &state).unwrap();
        let c = e.contact_point_m;
        assert!((c - o).cross(&d).norm() < 1e-12);
        assert!(((c - o).dot(&d) - e.distance_m).abs() < 1e-12);
    }
}
