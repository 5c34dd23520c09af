//! The plant: eq. (1) as a 6-DoF rigid body with quaternion attitude, integrated by RK4.
//!
//! State: centre-of-mass position `p` and velocity `v` in the world frame (m, m/s), attitude
//! `q = R_Wb`, angular velocity `w` in the body frame (rad/s). With the total non-gravity force
//! `f_W` (world frame) and torque `t_b` about the centre of mass (body frame):
//!
//! ```text
//! p' = v,   m v' = f_W - m g e3,   q' = 1/2 q (0, w),   J w' = t_b - w x J w
//! ```
//!
//! This is eq. (1) with the translational part written in the world frame (the body-frame form
//! of `omav_model::RigidBody` is the same equation rotated by `R^T`). The quaternion is
//! renormalized after every step.
//!
//! Model errors the paper reports (section V-C, V-E) are part of the plant: `mass_error` scales
//! the true mass against the vehicle file's, and the centre of mass may sit `com_offset_body_m`
//! away from the body origin the actuator model and sensors refer to.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use omav_model::Vehicle;

/// Kinematic state of the rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Centre-of-mass position in the world frame, m.
    pub position_m: Vector3<f64>,
    /// Centre-of-mass velocity in the world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Attitude `R_Wb`.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity in the body frame, rad/s.
    pub angular_velocity_rad_s: Vector3<f64>,
}

impl BodyState {
    /// At rest at `position_m`, level.
    #[must_use]
    pub fn at_rest(position_m: Vector3<f64>) -> Self {
        Self {
            position_m,
            velocity_m_s: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            angular_velocity_rad_s: Vector3::zeros(),
        }
    }

    /// Rotation matrix `R_Wb`.
    #[must_use]
    pub fn rotation(&self) -> Matrix3<f64> {
        self.attitude.to_rotation_matrix().into_inner()
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.position_m.iter().all(|x| x.is_finite())
            && self.velocity_m_s.iter().all(|x| x.is_finite())
            && self.attitude.coords.iter().all(|x| x.is_finite())
            && self.angular_velocity_rad_s.iter().all(|x| x.is_finite())
    }

    /// World position of a point fixed to the body at `r_b` from the centre of mass, m.
    #[must_use]
    pub fn point_world(&self, r_b: &Vector3<f64>) -> Vector3<f64> {
        self.position_m + self.attitude * r_b
    }

    /// World velocity of a point fixed to the body at `r_b` from the centre of mass, m/s.
    #[must_use]
    pub fn point_velocity_world(&self, r_b: &Vector3<f64>) -> Vector3<f64> {
        self.velocity_m_s + self.attitude * self.angular_velocity_rad_s.cross(r_b)
    }
}

/// Forces acting on the body for one evaluation of the dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AppliedWrench {
    /// Total force except gravity, world frame, N.
    pub force_world_n: Vector3<f64>,
    /// Total torque about the centre of mass, body frame, N m.
    pub torque_body_nm: Vector3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Derivative {
    dp: Vector3<f64>,
    dv: Vector3<f64>,
    dq: Quaternion<f64>,
    dw: Vector3<f64>,
}

/// True mass properties of the simulated body.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// True mass, kg.
    pub mass_kg: f64,
    /// True inertia about the centre of mass, body frame, kg m^2.
    pub inertia_kg_m2: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    /// Gravity magnitude along `-z_W`, m/s^2.
    pub gravity_m_s2: f64,
    /// Centre of mass relative to the body origin of the vehicle model, body frame, m.
    pub com_offset_body_m: Vector3<f64>,
}

impl Plant {
    /// The plant of a vehicle with a relative mass error (`0.02` = 2 % heavier than the file
    /// says) and a centre-of-mass offset (m, body frame).
    #[must_use]
    pub fn new(vehicle: &Vehicle, mass_error: f64, com_offset_body_m: Vector3<f64>) -> Self {
        let scale = 1.0 + mass_error;
        let inertia = vehicle.inertia() * scale;
        Self {
            mass_kg: vehicle.mass_kg * scale,
            inertia_kg_m2: inertia,
            inertia_inv: inertia.try_inverse().unwrap_or_else(Matrix3::identity),
            gravity_m_s2: vehicle.gravity_m_s2,
            com_offset_body_m,
        }
    }

    /// Total mechanical energy (kinetic plus potential), J.
    #[must_use]
    pub fn energy_j(&self, s: &BodyState) -> f64 {
        let w = s.angular_velocity_rad_s;
        0.5 * self.mass_kg * s.velocity_m_s.norm_squared()
            + 0.5 * w.dot(&(self.inertia_kg_m2 * w))
            + self.mass_kg * self.gravity_m_s2 * s.position_m.z
    }

    fn derivative(&self, s: &BodyState, f: &AppliedWrench) -> Derivative {
        let w = s.angular_velocity_rad_s;
        let dv = f.force_world_n / self.mass_kg - Vector3::z() * self.gravity_m_s2;
        let dw = self.inertia_inv * (f.torque_body_nm - w.cross(&(self.inertia_kg_m2 * w)));
        let dq = s.attitude.into_inner() * Quaternion::new(0.0, w.x, w.y, w.z) * 0.5;
        Derivative {
            dp: s.velocity_m_s,
            dv,
            dq,
            dw,
        }
    }

    fn advance(s: &BodyState, d: &Derivative, h: f64) -> BodyState {
        BodyState {
            position_m: s.position_m + d.dp * h,
            velocity_m_s: s.velocity_m_s + d.dv * h,
            // Stages use the unnormalized sum; the final result is renormalized.
            attitude: UnitQuaternion::new_unchecked(s.attitude.into_inner() + d.dq * h),
            angular_velocity_rad_s: s.angular_velocity_rad_s + d.dw * h,
        }
    }

    /// One RK4 step of `dt` seconds. `wrench(state)` gives the applied wrench at each stage, so
    /// state-dependent forces (contact, friction) are integrated to fourth order too.
    pub fn step<F>(&self, s: &BodyState, dt: f64, mut wrench: F) -> BodyState
    where
        F: FnMut(&BodyState) -> AppliedWrench,
    {
        let k1 = self.derivative(s, &wrench(s));
        let s2 = Self::advance(s, &k1, 0.5 * dt);
        let k2 = self.derivative(&s2, &wrench(&s2));
        let s3 = Self::advance(s, &k2, 0.5 * dt);
        let k3 = self.derivative(&s3, &wrench(&s3));
        let s4 = Self::advance(s, &k3, dt);
        let k4 = self.derivative(&s4, &wrench(&s4));
        let sum = |a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>, d: Vector3<f64>| {
            (a + (b + c) * 2.0 + d) * (dt / 6.0)
        };
        let q = s.attitude.into_inner() + (k1.dq + (k2.dq + k3.dq) * 2.0 + k4.dq) * (dt / 6.0);
        BodyState {
            position_m: s.position_m + sum(k1.dp, k2.dp, k3.dp, k4.dp),
            velocity_m_s: s.velocity_m_s + sum(k1.dv, k2.dv, k3.dv, k4.dv),
            attitude: UnitQuaternion::from_quaternion(q),
            angular_velocity_rad_s: s.angular_velocity_rad_s + sum(k1.dw, k2.dw, k3.dw, k4.dw),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_fall_accelerates_at_g() {
        let v = Vehicle::bodie2019();
        let plant = Plant::new(&v, 0.0, Vector3::zeros());
        let mut s = BodyState::at_rest(Vector3::new(0.0, 0.0, 10.0));
        let dt = 1e-3;
        for _ in 0..1000 {
            s = plant.step(&s, dt, |_| AppliedWrench::default());
        }
        // z = 10 - g t^2 / 2 at t = 1 s; RK4 is exact for this quadratic.
        assert!((s.position_m.z - (10.0 - 0.5 * 9.81)).abs() < 1e-9);
        assert!((s.velocity_m_s.z + 9.81).abs() < 1e-9);
    }

    #[test]
    fn torque_free_tumble_conserves_energy_and_momentum() {
        let mut v = Vehicle::bodie2019();
        v.inertia_kg_m2 = [[0.10, 0.01, 0.0], [0.01, 0.12, 0.0], [0.0, 0.0, 0.18]];
        let plant = Plant::new(&v, 0.0, Vector3::zeros());
        let mut s = BodyState::at_rest(Vector3::zeros());
        // Spin about a non-principal axis: the body tumbles.
        s.angular_velocity_rad_s = Vector3::new(3.0, 0.5, 2.0);
        let h0 = s.attitude * (plant.inertia_kg_m2 * s.angular_velocity_rad_s);
        let weightless = |_: &BodyState| AppliedWrench {
            // Cancel gravity to isolate the rotational dynamics.
            force_world_n: Vector3::z() * plant.mass_kg * plant.gravity_m_s2,
            torque_body_nm: Vector3::zeros(),
        };
        let e0 = plant.energy_j(&s);
        for _ in 0..10_000 {
            s = plant.step(&s, 1e-3, weightless);
        }
        let e1 = plant.energy_j(&s);
        let h1 = s.attitude * (plant.inertia_kg_m2 * s.angular_velocity_rad_s);
        assert!(
            ((e1 - e0) / e0).abs() < 1e-8,
            "energy drift {}",
            (e1 - e0) / e0
        );
        assert!((h1 - h0).norm() / h0.norm() < 1e-8);
        assert!((s.attitude.norm() - 1.0).abs() < 1e-12);
    }
}
