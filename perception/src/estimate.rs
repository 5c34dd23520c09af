//! The result of a surface fit, in the frame of the point cloud (the camera frame `c`).

use nalgebra::Vector3;

/// A local plane estimate of the surface where the tool axis meets it.
///
/// All vectors are in the frame of the cloud (the camera frame for a ToF frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceEstimate {
    /// Mean of the selected points: the contact point estimate, m.
    pub contact_point_m: Vector3<f64>,
    /// Unit plane normal, oriented back toward the sensor (`normal . axis_direction <= 0`;
    /// when the axis lies in the plane, `|normal . axis_direction| <= 1e-12`, the side of the
    /// sensor origin decides).
    pub normal: Vector3<f64>,
    /// Distance of the contact point from the axis origin along the axis direction, m.
    pub distance_m: f64,
    /// Number of points the fit used.
    pub points_used: usize,
    /// RMS distance of the used points from the fitted plane, m.
    pub rms_residual_m: f64,
    /// Surface variation `l0 / (l0 + l1 + l2)` of the covariance eigenvalues `l0 <= l1 <= l2`:
    /// 0 for a perfect plane, up to 1/3 for an isotropic blob.
    pub curvature: f64,
}
