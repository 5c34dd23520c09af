//! The surface target: a perception estimate (camera frame) to a tool and body pose in the
//! world frame (crate docs, eqs. (P1)-(P5)).

use crate::config::{EstimateGate, TargetConfig};
use nalgebra::{Matrix3, Vector3};
use omav_model::Vehicle;
use omav_model::math::{acos, atan2, sin_cos, sqrt};
use omav_perception::SurfaceEstimate;

/// The fixed frames of the vehicle the planner needs, read once from a [`Vehicle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frames {
    /// `R_bt`: tool frame in the body frame (columns `x_t, y_t, z_t`).
    pub r_bt: Matrix3<f64>,
    /// Tool tip in the body frame, m.
    pub tip_b_m: Vector3<f64>,
    /// `R_bc`: camera frame in the body frame.
    pub r_bc: Matrix3<f64>,
    /// Camera origin in the body frame, m.
    pub camera_b_m: Vector3<f64>,
}

impl Frames {
    /// The frames of `vehicle`.
    #[must_use]
    pub fn of(vehicle: &Vehicle) -> Self {
        Self {
            r_bt: vehicle.tool_rotation_body(),
            tip_b_m: vehicle.tool_tip_body_m(),
            r_bc: vehicle.camera_rotation_body(),
            camera_b_m: vehicle.camera_position_body_m(),
        }
    }

    /// The tool axis in the camera frame, as perception's axis selection wants it: the origin
    /// is the point of the axis closest to the camera origin (so `distance_m` is the depth of
    /// the contact point along the axis, seen from the camera's station), the direction is
    /// `z_t`. Returns `(origin_c_m, direction_c)`.
    ///
    /// ```
    /// use omav_planner::Frames;
    /// let f = Frames::of(&omav_model::Vehicle::bodie2019());
    /// let (o, d) = f.tool_axis_in_camera();
    /// // The default camera is aligned with the tool, 3 cm off the axis.
    /// assert!((d - nalgebra::Vector3::z()).norm() < 1e-12);
    /// assert!((o - nalgebra::Vector3::new(-0.03, 0.0, 0.0)).norm() < 1e-12);
    /// ```
    #[must_use]
    pub fn tool_axis_in_camera(&self) -> (Vector3<f64>, Vector3<f64>) {
        let z_b = self.r_bt.column(2).into_owned();
        // Foot of the camera origin on the axis through the body origin along z_t.
        let foot_b = z_b * self.camera_b_m.dot(&z_b);
        let r_cb = self.r_bc.transpose();
        (r_cb * (foot_b - self.camera_b_m), r_cb * z_b)
    }

    /// Body attitude for a tool attitude: `R_Wb = R_Wt R_bt^T`, eq. (P4).
    #[must_use]
    pub fn body_rotation(&self, r_wt: &Matrix3<f64>) -> Matrix3<f64> {
        r_wt * self.r_bt.transpose()
    }

    /// Tool attitude for a body attitude: `R_Wt = R_Wb R_bt`.
    #[must_use]
    pub fn tool_rotation(&self, r_wb: &Matrix3<f64>) -> Matrix3<f64> {
        r_wb * self.r_bt
    }

    /// Body origin for a tool tip position and tool attitude: `p_b = p_t - R_Wb tip_b`, eq. (P5).
    #[must_use]
    pub fn body_position(&self, tip_w: &Vector3<f64>, r_wt: &Matrix3<f64>) -> Vector3<f64> {
        tip_w - self.body_rotation(r_wt) * self.tip_b_m
    }

    /// Tool tip in the world for a body pose.
    #[must_use]
    pub fn tip_position(&self, body_w: &Vector3<f64>, r_wb: &Matrix3<f64>) -> Vector3<f64> {
        body_w + r_wb * self.tip_b_m
    }
}

/// The vehicle state the planner reads: the estimated body pose in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Body origin (centre of mass) in the world, m.
    pub position_w_m: Vector3<f64>,
    /// `R_Wb`.
    pub rotation_wb: Matrix3<f64>,
}

impl VehicleState {
    /// Level at `p`.
    #[must_use]
    pub fn level_at(p: Vector3<f64>) -> Self {
        Self {
            position_w_m: p,
            rotation_wb: Matrix3::identity(),
        }
    }
}

/// A local plane of the surface in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceInWorld {
    /// Contact point, m.
    pub point_w_m: Vector3<f64>,
    /// Unit normal pointing out of the surface, toward the vehicle.
    pub normal_w: Vector3<f64>,
}

impl SurfaceInWorld {
    /// Signed distance of `p` in front of the plane, m (negative behind it).
    #[must_use]
    pub fn signed_distance_m(&self, p: &Vector3<f64>) -> f64 {
        (p - self.point_w_m).dot(&self.normal_w)
    }

    /// Foot of `p` on the plane.
    #[must_use]
    pub fn project(&self, p: &Vector3<f64>) -> Vector3<f64> {
        p - self.normal_w * self.signed_distance_m(p)
    }
}

/// Why an estimate was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateRejection {
    /// A field is NaN or infinite.
    NonFinite,
    /// The normal is not a unit vector.
    NormalNotUnit,
    /// Fewer points than `estimate.min_points`.
    TooFewPoints,
    /// RMS residual above `estimate.max_rms_residual_m`.
    ResidualTooLarge,
    /// Surface variation above `estimate.max_curvature`.
    CurvatureTooLarge,
    /// Distance outside `[estimate.min_distance_m, estimate.max_distance_m]`.
    DistanceOutOfRange,
}

impl EstimateGate {
    /// Checks one estimate against the gate.
    ///
    /// # Errors
    /// The first failed check.
    pub fn check(&self, e: &SurfaceEstimate) -> Result<(), EstimateRejection> {
        let finite = e.contact_point_m.iter().all(|v| v.is_finite())
            && e.normal.iter().all(|v| v.is_finite())
            && e.distance_m.is_finite()
            && e.rms_residual_m.is_finite()
            && e.curvature.is_finite();
        if !finite {
            return Err(EstimateRejection::NonFinite);
        }
        if (e.normal.norm() - 1.0).abs() > 1e-3 {
            return Err(EstimateRejection::NormalNotUnit);
        }
        if e.points_used < self.min_points {
            return Err(EstimateRejection::TooFewPoints);
        }
        if e.rms_residual_m > self.max_rms_residual_m {
            return Err(EstimateRejection::ResidualTooLarge);
        }
        if e.curvature > self.max_curvature {
            return Err(EstimateRejection::CurvatureTooLarge);
        }
        if e.distance_m < self.min_distance_m || e.distance_m > self.max_distance_m {
            return Err(EstimateRejection::DistanceOutOfRange);
        }
        Ok(())
    }
}

/// The estimate in the world frame, eq. (P1): `c_W = p + R_Wb (p_bc + R_bc c_c)`,
/// `n_W = R_Wb R_bc n_c`. The normal is renormalized and oriented against the tool axis
/// (toward the sensor), as perception promises.
#[must_use]
pub fn surface_in_world(
    e: &SurfaceEstimate,
    frames: &Frames,
    state: &VehicleState,
) -> SurfaceInWorld {
    let r_wc = state.rotation_wb * frames.r_bc;
    let point =
        state.position_w_m + state.rotation_wb * frames.camera_b_m + r_wc * e.contact_point_m;
    let mut n = r_wc * e.normal;
    let norm = n.norm();
    if norm > 0.0 {
        n /= norm;
    }
    let z_t = state.rotation_wb * frames.r_bt.column(2);
    if n.dot(&z_t) > 0.0 {
        n = -n;
    }
    SurfaceInWorld {
        point_w_m: point,
        normal_w: n,
    }
}

/// Smooth step on `[0, 1]`: `3 x^2 - 2 x^3`, clamped.
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Any unit vector orthogonal to `z`.
fn any_orthogonal(z: &Vector3<f64>) -> Vector3<f64> {
    let a = if z.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let v = a - z * a.dot(z);
    v / v.norm()
}

/// Tool attitude `R_Wt` with `z_t` = `z_t_w` and `y_t` (= `y_b`) horizontal, eqs. (P2)-(P3);
/// the first element of [`heading_step`].
#[must_use]
pub fn tool_attitude(
    z_t_w: &Vector3<f64>,
    y_prev: &Vector3<f64>,
    cfg: &TargetConfig,
) -> Matrix3<f64> {
    heading_step(z_t_w, y_prev, cfg).0
}

/// Tool attitude `R_Wt` for the tool axis `z_t_w`, and the heading to pass to the next call.
///
/// `y_prev` is the previous heading (`y_t` of the previous target). It is projected onto the
/// plane orthogonal to `z_t` (`y_p`). Away from the vertical, `y_h = e_z x z_t / |e_z x z_t|`,
/// with its sign chosen to agree with `y_p`. The heading is `y = Rot(z_t, w beta) y_p`, `beta`
/// the angle from `y_p` to `y_h` about `z_t` (at most 90 deg), `w` a smooth step of the tool
/// axis' angle from the vertical between `vertical_blend_start_rad` (`w = 0`: `y = y_p`, the
/// previous heading kept) and `vertical_blend_end_rad` (`w = 1`: `y = y_h`, horizontal). In
/// the blend zone the heading relaxes toward horizontal by the fraction `w` per call.
#[must_use]
pub fn heading_step(
    z_t_w: &Vector3<f64>,
    y_prev: &Vector3<f64>,
    cfg: &TargetConfig,
) -> (Matrix3<f64>, Vector3<f64>) {
    let z = z_t_w.normalize();
    let yp_raw = y_prev - z * y_prev.dot(&z);
    let y_p = if yp_raw.norm() > 1e-9 {
        yp_raw.normalize()
    } else {
        any_orthogonal(&z)
    };
    let cross = Vector3::z().cross(&z);
    let s = cross.norm();
    // Angle of the tool axis from the vertical line (either way up), rad.
    let angle = acos(sqrt((1.0 - s * s).max(0.0)));
    let w = smoothstep(
        (angle - cfg.vertical_blend_start_rad)
            / (cfg.vertical_blend_end_rad - cfg.vertical_blend_start_rad),
    );
    let y = if w > 0.0 {
        let mut y_h = cross / s;
        if y_h.dot(&y_p) < 0.0 {
            y_h = -y_h;
        }
        // Turn y_p toward y_h about z by the fraction w of the angle between them.
        let beta = atan2(y_p.cross(&y_h).dot(&z), y_p.dot(&y_h));
        let (sb, cb) = sin_cos(w * beta);
        let m = y_p * cb + z.cross(&y_p) * sb;
        (m - z * m.dot(&z)).normalize()
    } else {
        y_p
    };
    let x = y.cross(&z);
    (Matrix3::from_columns(&[x, y, z]), y)
}

/// A target pose of the tool and the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetPose {
    /// The heading `y_t` to pass to the next target computation ([`heading_step`]).
    pub heading_y: Vector3<f64>,
    /// Tool tip position, m.
    pub tool_position_w_m: Vector3<f64>,
    /// `R_Wt`.
    pub tool_rotation_w: Matrix3<f64>,
    /// Body origin, m.
    pub body_position_w_m: Vector3<f64>,
    /// `R_Wb`.
    pub body_rotation_w: Matrix3<f64>,
}

/// The target for `surface`: tool tip at `point + offset_m n` (negative offset: behind the
/// surface), `z_t = -n`, heading by [`heading_step`] from the previous heading `y_prev`.
///
/// ```
/// use nalgebra::Vector3;
/// use omav_model::Vehicle;
/// use omav_planner::{Frames, SurfaceInWorld, TargetConfig, surface_target};
///
/// let frames = Frames::of(&Vehicle::bodie2019());
/// // A wall 2 m ahead (normal -x_W): tool level along +x_W, 0.10 m behind the wall.
/// let wall = SurfaceInWorld { point_w_m: Vector3::new(2.0, 0.0, 1.0), normal_w: -Vector3::x() };
/// let t = surface_target(&wall, -0.10, &Vector3::y(), &TargetConfig::default(), &frames);
/// assert!((t.tool_position_w_m - Vector3::new(2.1, 0.0, 1.0)).norm() < 1e-12);
/// assert!((t.tool_rotation_w.column(2) - Vector3::x()).norm() < 1e-12);
/// // The paper's tool (phi_t = 90 deg) along x_b: the body is level, 0.6 m behind the tip.
/// assert!((t.body_rotation_w - nalgebra::Matrix3::identity()).norm() < 1e-12);
/// assert!((t.body_position_w_m - Vector3::new(1.5, 0.0, 1.0)).norm() < 1e-12);
/// ```
#[must_use]
pub fn surface_target(
    surface: &SurfaceInWorld,
    offset_m: f64,
    y_prev: &Vector3<f64>,
    cfg: &TargetConfig,
    frames: &Frames,
) -> TargetPose {
    let (r_wt, heading_y) = heading_step(&(-surface.normal_w), y_prev, cfg);
    let tip = surface.point_w_m + surface.normal_w * offset_m;
    TargetPose {
        heading_y,
        tool_position_w_m: tip,
        tool_rotation_w: r_wt,
        body_position_w_m: frames.body_position(&tip, &r_wt),
        body_rotation_w: frames.body_rotation(&r_wt),
    }
}
