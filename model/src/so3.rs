//! SO(3) and SE(3) helpers: hat/vee, exponential and logarithm maps, attitude errors and
//! quaternion conversions.
//!
//! Conventions:
//! - A rotation `R_ab` maps coordinates in frame `b` to frame `a`.
//! - `hat(w) v = w x v`; `vee(hat(w)) = w`.
//! - `exp(hat(w))` rotates by `|w|` rad about `w / |w|` (right hand); `log` is its inverse with
//!   the angle in `[0, pi]`.
//! - Attitude errors are expressed in the body frame of the *actual* attitude `R`: with
//!   `R = R_d exp(hat(e))` the error is `+e`, so a controller applies `-K e`.
//! - Quaternions: nalgebra's [`UnitQuaternion`] stores `(i, j, k, w)` but its constructor
//!   [`nalgebra::Quaternion::new`] takes `(w, i, j, k)`. At every boundary of this workspace the
//!   order is named in the function: [`quat_from_xyzw`] / [`quat_to_xyzw`] (ROS, Foxglove, MCAP)
//!   and [`quat_from_wxyz`] / [`quat_to_wxyz`] (Eigen's constructor, most papers).

use crate::ModelError;
use crate::math::{atan2, cos, sin, sin_cos, sqrt};
use nalgebra::{
    Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// Angles below this (rad) use Taylor expansions in `exp`/`log` to avoid `0/0`.
const SMALL_ANGLE_RAD: f64 = 1e-5;
/// Above `pi - this` (rad) the logarithm reads the axis from the symmetric part of `R`.
const NEAR_PI_RAD: f64 = 1e-2;

/// Skew-symmetric matrix of `w`: `hat(w) v = w x v`.
#[must_use]
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Inverse of [`hat`]: reads `w` from the skew part of `m` (`(m - m^T) / 2`).
#[must_use]
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// Exponential map of SO(3) (Rodrigues' formula): rotation by `|w|` rad about `w`.
#[must_use]
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = w.norm_squared();
    let theta = sqrt(theta2);
    let k = hat(w);
    let (a, b) = if theta < SMALL_ANGLE_RAD {
        // sin(t)/t and (1 - cos t)/t^2 to second order.
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        let (s, c) = sin_cos(theta);
        (s / theta, (1.0 - c) / theta2)
    };
    Matrix3::identity() + k * a + k * k * b
}

/// Logarithm map of SO(3): the rotation vector `theta * axis` with `theta` in `[0, pi]`.
///
/// Accurate near the identity (Taylor expansion) and near a half turn, where the skew part
/// of `R` vanishes and the axis is read from the symmetric part instead. At exactly a half turn
/// the sign of the axis is arbitrary (both are valid logarithms). The input is assumed to be a
/// rotation matrix; a matrix far from orthonormal gives a meaningless but finite result.
#[must_use]
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = vee(r); // sin(theta) * axis
    let sin_theta = s.norm();
    let cos_theta = 0.5 * (r.trace() - 1.0);
    let theta = atan2(sin_theta, cos_theta);
    if theta < SMALL_ANGLE_RAD {
        // theta / sin(theta) = 1 + theta^2 / 6 + ...
        return s * (1.0 + theta * theta / 6.0);
    }
    if theta < core::f64::consts::PI - NEAR_PI_RAD {
        return s * (theta / sin_theta);
    }
    // Near a half turn: (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) a a^T.
    let one_minus_c = 1.0 - cos_theta;
    let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * cos_theta;
    let mut k = 0;
    for i in 1..3 {
        if b[(i, i)] > b[(k, k)] {
            k = i;
        }
    }
    let denom = sqrt((one_minus_c * b[(k, k)]).max(f64::MIN_POSITIVE));
    let mut axis = b.column(k) / denom;
    let n = axis.norm();
    if n > 0.0 {
        axis /= n;
    }
    if axis.dot(&s) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

/// Attitude error on SO(3) by the logarithm map: `log(R_d^T R)`, in the body frame of `R`.
///
/// Its norm is the geodesic angle (rad) between the two attitudes, so a controller built on it
/// keeps its full stiffness up to a half turn.
#[must_use]
pub fn attitude_error_log(r_desired: &Matrix3<f64>, r: &Matrix3<f64>) -> Vector3<f64> {
    log_so3(&(r_desired.transpose() * r))
}

/// Attitude error as the vee of the skew part: `vee(R_d^T R - R^T R_d) / 2`.
///
/// This equals `sin(theta) * axis`: it agrees with [`attitude_error_log`] to first order but
/// loses stiffness past 90 deg and vanishes at a half turn. Offered because many published
/// controllers (and the geometric controllers on SE(3)) use it.
#[must_use]
pub fn attitude_error_vee(r_desired: &Matrix3<f64>, r: &Matrix3<f64>) -> Vector3<f64> {
    let e = r_desired.transpose() * r;
    vee(&(e - e.transpose())) * 0.5
}

/// Quaternion from components in `[x, y, z, w]` order (ROS, Foxglove, MCAP). Normalized.
///
/// # Errors
/// [`ModelError::NonFinite`] for a non-finite component, [`ModelError::ZeroVector`] for a
/// zero quaternion.
pub fn quat_from_xyzw(q: [f64; 4]) -> Result<UnitQuaternion<f64>, ModelError> {
    quat_checked(Quaternion::new(q[3], q[0], q[1], q[2]))
}

/// Quaternion from components in `[w, x, y, z]` order. Normalized.
///
/// # Errors
/// As [`quat_from_xyzw`].
pub fn quat_from_wxyz(q: [f64; 4]) -> Result<UnitQuaternion<f64>, ModelError> {
    quat_checked(Quaternion::new(q[0], q[1], q[2], q[3]))
}

fn quat_checked(q: Quaternion<f64>) -> Result<UnitQuaternion<f64>, ModelError> {
    if !q.coords.iter().all(|c| c.is_finite()) {
        return Err(ModelError::NonFinite {
            field: "quaternion".into(),
        });
    }
    let n = q.norm();
    if n < 1e-12 {
        return Err(ModelError::ZeroVector {
            field: "quaternion".into(),
        });
    }
    Ok(UnitQuaternion::new_unchecked(q / n))
}

/// Components of `q` in `[x, y, z, w]` order (ROS, Foxglove, MCAP).
#[must_use]
pub fn quat_to_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// Components of `q` in `[w, x, y, z]` order.
#[must_use]
pub fn quat_to_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Rotation matrix of a unit quaternion.
#[must_use]
pub fn quat_to_matrix(q: &UnitQuaternion<f64>) -> Matrix3<f64> {
    q.to_rotation_matrix().into_inner()
}

/// Unit quaternion of a rotation matrix (the matrix is re-orthonormalized first).
#[must_use]
pub fn matrix_to_quat(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(r))
}

/// The `V` matrix of SE(3): `V = I + (1 - cos t)/t^2 K + (t - sin t)/t^3 K^2`, `K = hat(w)`.
fn se3_v(w: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = w.norm_squared();
    let t = sqrt(t2);
    let k = hat(w);
    let (b, c) = if t < SMALL_ANGLE_RAD {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        ((1.0 - cos(t)) / t2, (t - sin(t)) / (t2 * t))
    };
    Matrix3::identity() + k * b + k * k * c
}

/// Exponential map of SE(3) for the twist `xi = [rho; w]` (translation part first, m; then
/// rotation vector, rad).
#[must_use]
pub fn exp_se3(xi: &Vector6<f64>) -> Isometry3<f64> {
    let rho = xi.fixed_rows::<3>(0).into_owned();
    let w = xi.fixed_rows::<3>(3).into_owned();
    let r = exp_so3(&w);
    let p = se3_v(&w) * rho;
    Isometry3::from_parts(Translation3::from(p), matrix_to_quat(&r))
}

/// Logarithm map of SE(3): the twist `[rho; w]` with `exp_se3(log_se3(T)) = T`.
#[must_use]
pub fn log_se3(t: &Isometry3<f64>) -> Vector6<f64> {
    let r = quat_to_matrix(&t.rotation);
    let w = log_so3(&r);
    // V is invertible for |w| < 2 pi; log_so3 keeps |w| <= pi.
    let v = se3_v(&w);
    let rho = v
        .try_inverse()
        .map(|vi| vi * t.translation.vector)
        .unwrap_or(t.translation.vector);
    Vector6::new(rho.x, rho.y, rho.z, w.x, w.y, w.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;
    use proptest::prelude::*;

    fn v3() -> impl Strategy<Value = Vector3<f64>> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    #[test]
    fn hat_is_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.4, 0.9);
        assert!((hat(&a) * b - a.cross(&b)).norm() < 1e-15);
        assert_eq!(vee(&hat(&a)), a);
    }

    proptest! {
        #[test]
        fn exp_log_round_trip(dir in v3(), angle in 0.0..PI) {
            prop_assume!(dir.norm() > 1e-3);
            let w = dir.normalize() * angle;
            let r = exp_so3(&w);
            // A rotation matrix.
            prop_assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
            let back = log_so3(&r);
            // At exactly pi both signs are valid; away from it the vector is unique.
            if angle < PI - 1e-6 {
                prop_assert!((back - w).norm() < 1e-9, "w {w:?} back {back:?}");
            }
            prop_assert!((exp_so3(&back) - r).norm() < 1e-9);
        }

        #[test]
        fn se3_round_trip(rho in v3(), dir in v3(), angle in 0.0..3.0f64) {
            prop_assume!(dir.norm() > 1e-3);
            let w = dir.normalize() * angle;
            let xi = Vector6::new(rho.x, rho.y, rho.z, w.x, w.y, w.z);
            let t = exp_se3(&xi);
            let back = log_se3(&t);
            prop_assert!((back - xi).norm() < 1e-9);
        }

        #[test]
        fn log_agrees_with_nalgebra(dir in v3(), angle in 0.0..PI) {
            prop_assume!(dir.norm() > 1e-3);
            let axis = nalgebra::Unit::new_normalize(dir);
            let r = Rotation3::from_axis_angle(&axis, angle).into_inner();
            prop_assert!((exp_so3(&(axis.into_inner() * angle)) - r).norm() < 1e-12);
        }
    }

    #[test]
    fn log_near_identity_and_zero() {
        assert_eq!(log_so3(&Matrix3::identity()), Vector3::zeros());
        let w = Vector3::new(1e-9, -2e-9, 3e-9);
        assert!((log_so3(&exp_so3(&w)) - w).norm() < 1e-20);
    }

    #[test]
    fn log_near_pi_keeps_axis_and_angle() {
        let axis = Vector3::new(1.0, 2.0, -0.5).normalize();
        for eps in [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 5e-3, 2e-2] {
            let w = axis * (PI - eps);
            let r = exp_so3(&w);
            let back = log_so3(&r);
            assert!(
                (back.norm() - (PI - eps)).abs() < 1e-9,
                "eps {eps}: angle {}",
                back.norm()
            );
            // Unique sign except at exactly pi.
            if eps > 0.0 {
                assert!((back - w).norm() < 1e-7, "eps {eps}: {back:?} vs {w:?}");
            } else {
                assert!((back.normalize().dot(&axis)).abs() > 1.0 - 1e-12);
            }
        }
    }

    #[test]
    fn attitude_error_sign_convention() {
        let rd = exp_so3(&Vector3::new(0.2, -0.4, 1.0));
        // Actual attitude rotated by +0.3 rad about its own body z relative to the desired.
        let r = rd * exp_so3(&Vector3::new(0.0, 0.0, 0.3));
        let e = attitude_error_log(&rd, &r);
        assert!((e - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
        let ev = attitude_error_vee(&rd, &r);
        assert!((ev - Vector3::new(0.0, 0.0, libm::sin(0.3))).norm() < 1e-12);
        // Swapping the two flips the sign.
        assert!((attitude_error_log(&r, &rd) + e).norm() < 1e-12);
    }

    #[test]
    fn vee_error_loses_stiffness_past_ninety_degrees() {
        let rd = Matrix3::identity();
        let small = attitude_error_vee(&rd, &exp_so3(&Vector3::new(2.0, 0.0, 0.0))).norm();
        let large = attitude_error_vee(&rd, &exp_so3(&Vector3::new(3.0, 0.0, 0.0))).norm();
        assert!(large < small, "vee error must shrink past 90 deg");
        let log_large = attitude_error_log(&rd, &exp_so3(&Vector3::new(3.0, 0.0, 0.0))).norm();
        assert!((log_large - 3.0).abs() < 1e-12);
    }

    #[test]
    fn quaternion_orders() {
        // 90 deg about z: (x, y, z, w) = (0, 0, sin 45, cos 45).
        let s = core::f64::consts::FRAC_1_SQRT_2;
        let q = quat_from_xyzw([0.0, 0.0, s, s]).unwrap();
        let q2 = quat_from_wxyz([s, 0.0, 0.0, s]).unwrap();
        assert!(q.angle_to(&q2) < 1e-12);
        let r = quat_to_matrix(&q);
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
        let xyzw = quat_to_xyzw(&q);
        let wxyz = quat_to_wxyz(&q);
        assert!((xyzw[2] - s).abs() < 1e-15 && (xyzw[3] - s).abs() < 1e-15);
        assert!((wxyz[0] - s).abs() < 1e-15 && (wxyz[3] - s).abs() < 1e-15);
        assert!((matrix_to_quat(&r).angle_to(&q)) < 1e-12);
        assert!(quat_from_xyzw([0.0; 4]).is_err());
        assert!(quat_from_wxyz([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }
}
