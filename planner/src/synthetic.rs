//! Exact surface estimates of known surfaces, for tests, previews and simulation without a
//! camera model: the tool axis (a ray from the body origin along `z_t`) is intersected with a
//! plane or a cylinder and the result is expressed as perception would report it.

use crate::target::{Frames, VehicleState};
use nalgebra::Vector3;
use omav_model::math::sqrt;
use omav_perception::SurfaceEstimate;

/// A known surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExactSurface {
    /// A plane through `point_w_m` with unit `normal_w` pointing toward the free side.
    Plane {
        /// A point of the plane, m.
        point_w_m: Vector3<f64>,
        /// Unit normal toward the vehicle's side.
        normal_w: Vector3<f64>,
    },
    /// The inside of a circular cylinder (a barrel vault seen from below): the vehicle flies
    /// inside, the normal points toward the axis.
    CylinderInside {
        /// A point on the axis, m.
        axis_point_w_m: Vector3<f64>,
        /// Unit axis direction.
        axis_w: Vector3<f64>,
        /// Radius, m.
        radius_m: f64,
    },
}

impl ExactSurface {
    /// Where the ray `origin + s dir` (`s > 0`, `dir` unit) first meets the surface, with
    /// the surface normal (toward the ray's origin side) there.
    #[must_use]
    pub fn intersect(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match *self {
            Self::Plane {
                point_w_m,
                normal_w,
            } => {
                let den = dir.dot(&normal_w);
                if den >= -1e-9 {
                    return None;
                }
                let s = (point_w_m - origin).dot(&normal_w) / den;
                (s > 0.0).then(|| (origin + dir * s, normal_w))
            }
            Self::CylinderInside {
                axis_point_w_m,
                axis_w,
                radius_m,
            } => {
                let w = origin - axis_point_w_m;
                let w_p = w - axis_w * w.dot(&axis_w);
                let d_p = dir - axis_w * dir.dot(&axis_w);
                let a = d_p.norm_squared();
                if a < 1e-12 {
                    return None;
                }
                let b = 2.0 * w_p.dot(&d_p);
                let c = w_p.norm_squared() - radius_m * radius_m;
                let disc = b * b - 4.0 * a * c;
                if disc < 0.0 {
                    return None;
                }
                let s = (-b + sqrt(disc)) / (2.0 * a);
                if s <= 0.0 {
                    return None;
                }
                let p = origin + dir * s;
                let radial = (p - axis_point_w_m) - axis_w * (p - axis_point_w_m).dot(&axis_w);
                Some((p, -radial / radial.norm()))
            }
        }
    }

    /// Signed distance of `p` from the surface, m: positive on the free side, negative
    /// behind the surface.
    #[must_use]
    pub fn signed_distance_m(&self, p: &Vector3<f64>) -> f64 {
        match *self {
            Self::Plane {
                point_w_m,
                normal_w,
            } => (p - point_w_m).dot(&normal_w),
            Self::CylinderInside {
                axis_point_w_m,
                axis_w,
                radius_m,
            } => {
                let w = p - axis_point_w_m;
                radius_m - (w - axis_w * w.dot(&axis_w)).norm()
            }
        }
    }

    /// The estimate a perfect perception would report at `state`: the tool axis' intersection
    /// with the surface and the normal there, in the camera frame; `None` if the axis misses.
    #[must_use]
    pub fn estimate(&self, frames: &Frames, state: &VehicleState) -> Option<SurfaceEstimate> {
        let r_wb = state.rotation_wb;
        let z_t = r_wb * frames.r_bt.column(2);
        let (p, n) = self.intersect(&state.position_w_m, &z_t)?;
        let r_wc = r_wb * frames.r_bc;
        let cam = state.position_w_m + r_wb * frames.camera_b_m;
        Some(SurfaceEstimate {
            contact_point_m: r_wc.transpose() * (p - cam),
            normal: r_wc.transpose() * n,
            distance_m: (p - cam).dot(&z_t),
            points_used: 500,
            rms_residual_m: 0.0,
            curvature: 0.0,
        })
    }
}
