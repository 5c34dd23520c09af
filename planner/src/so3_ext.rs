//! The right Jacobian of SO(3) and its inverse (not in `omav_model::so3`, which has the maps
//! and attitude errors this crate uses otherwise).
//!
//! With `R(t) = R_g exp(hat(phi(t)))`, the angular velocity in the moving frame is
//! `w = J_r(phi) phi'`, `J_r(phi) = I - (1 - cos t)/t^2 K + (t - sin t)/t^3 K^2`, `K = hat(phi)`,
//! `t = |phi|`. Its singular values are 1 (along `phi`) and `|sin(t/2)| / (t/2) <= 1`, so
//! `|w| <= |phi'|`.

use nalgebra::{Matrix3, Vector3};
use omav_model::math::{cos, sin, sqrt};
use omav_model::so3::hat;

/// Right Jacobian `J_r(phi)` of SO(3).
#[must_use]
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let t = sqrt(t2);
    let k = hat(phi);
    let (b, c) = if t < 1e-4 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        ((1.0 - cos(t)) / t2, (t - sin(t)) / (t2 * t))
    };
    Matrix3::identity() - k * b + k * k * c
}

/// Inverse right Jacobian: `phi' = J_r^-1(phi) w`. Singular at `|phi| = 2 pi`; the planner
/// keeps `|phi| <= pi` (the logarithm's range).
#[must_use]
pub fn right_jacobian_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t2 = phi.norm_squared();
    let t = sqrt(t2);
    let k = hat(phi);
    let c = if t < 1e-4 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        1.0 / t2 - (1.0 + cos(t)) / (2.0 * t * sin(t))
    };
    Matrix3::identity() + k * 0.5 + k * k * c
}

#[cfg(test)]
mod tests {
    use super::*;
    use omav_model::so3::exp_so3;

    #[test]
    fn jacobian_matches_finite_difference_and_inverse() {
        let phi = Vector3::new(0.4, -1.1, 0.7);
        let dphi = Vector3::new(0.2, 0.3, -0.5);
        let h = 1e-6;
        let r0 = exp_so3(&phi);
        let r1 = exp_so3(&(phi + dphi * h));
        let w = omav_model::so3::log_so3(&(r0.transpose() * r1)) / h;
        assert!((w - right_jacobian(&phi) * dphi).norm() < 1e-5);
        let p = right_jacobian(&phi) * right_jacobian_inv(&phi);
        assert!((p - Matrix3::identity()).norm() < 1e-12);
        let small = Vector3::new(1e-6, 2e-6, -1e-6);
        let p = right_jacobian(&small) * right_jacobian_inv(&small);
        assert!((p - Matrix3::identity()).norm() < 1e-12);
    }
}
