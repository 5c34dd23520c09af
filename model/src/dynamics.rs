//! Rigid-body dynamics of eq. (1): `M v' + C(v) v + g(R) = tau_a + tau_e`.
//!
//! # Frame convention
//! The generalized velocity is `v = [v_b; w_b]`: the linear velocity of the body origin (the
//! centre of mass) and the angular velocity, **both in the body frame** `b`. Wrenches
//! `tau = [f_b; t_b]` are in the body frame too, which is what the allocator takes. Then
//!
//! ```text
//! M    = blockdiag(m I3, J)                         (constant, symmetric positive definite)
//! C(v) = [[m hat(w), 0], [0, -hat(J w)]]            (C v = [m w x v_b; w x J w])
//! g(R) = [m g R^T e3; 0]                            (world z up, gravity along -z_W)
//! ```
//!
//! `C(v)` is skew-symmetric, so `M' - 2C` is skew (passivity) as the momentum observer and
//! impedance law assume. The linear part of `M v' + C v` is `m R^T p''` for the world-frame
//! position `p`, so the same equation holds with world-frame translation,
//! `m p'' + m g e3 = R f_b + f_e,W`; see [`RigidBody::linear_momentum_world`].

use crate::Vehicle;
use crate::so3::hat;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// A body-frame wrench: force (N) and torque (N m) about the body origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque about the body origin, N m.
    pub torque: Vector3<f64>,
}

impl Wrench {
    /// A wrench from its parts.
    #[must_use]
    pub fn new(force: Vector3<f64>, torque: Vector3<f64>) -> Self {
        Self { force, torque }
    }

    /// Stacked `[force; torque]`.
    #[must_use]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.force.x,
            self.force.y,
            self.force.z,
            self.torque.x,
            self.torque.y,
            self.torque.z,
        )
    }

    /// From stacked `[force; torque]`.
    #[must_use]
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            force: Vector3::new(v[0], v[1], v[2]),
            torque: Vector3::new(v[3], v[4], v[5]),
        }
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.torque.iter())
            .all(|x| x.is_finite())
    }
}

/// Mass properties of a rigid body and the terms of eq. (1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Inertia about the centre of mass, body frame, kg m^2.
    pub inertia_kg_m2: Matrix3<f64>,
    /// Gravity magnitude, m/s^2, along `-z_W`.
    pub gravity_m_s2: f64,
}

impl RigidBody {
    /// The rigid body of a vehicle.
    #[must_use]
    pub fn of(vehicle: &Vehicle) -> Self {
        Self {
            mass_kg: vehicle.mass_kg,
            inertia_kg_m2: vehicle.inertia(),
            gravity_m_s2: vehicle.gravity_m_s2,
        }
    }

    /// `M = blockdiag(m I3, J)`.
    #[must_use]
    pub fn mass_matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.mass_kg));
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.inertia_kg_m2);
        m
    }

    /// `C(v) = [[m hat(w), 0], [0, -hat(J w)]]` for `v = [v_b; w_b]`.
    #[must_use]
    pub fn coriolis_matrix(&self, v: &Vector6<f64>) -> Matrix6<f64> {
        let w = Vector3::new(v[3], v[4], v[5]);
        let mut c = Matrix6::zeros();
        c.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(hat(&w) * self.mass_kg));
        c.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(-hat(&(self.inertia_kg_m2 * w))));
        c
    }

    /// `C(v) v = [m w x v_b; w x J w]`, computed without forming `C`.
    #[must_use]
    pub fn coriolis_times_velocity(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let vb = Vector3::new(v[0], v[1], v[2]);
        let w = Vector3::new(v[3], v[4], v[5]);
        let lin = w.cross(&vb) * self.mass_kg;
        let ang = w.cross(&(self.inertia_kg_m2 * w));
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// `g(R) = [m g R^T e3; 0]` for the attitude `R = R_Wb`.
    #[must_use]
    pub fn gravity_vector(&self, r_wb: &Matrix3<f64>) -> Vector6<f64> {
        let f = r_wb.transpose() * Vector3::z() * (self.mass_kg * self.gravity_m_s2);
        Vector6::new(f.x, f.y, f.z, 0.0, 0.0, 0.0)
    }

    /// Generalized momentum `M v`.
    #[must_use]
    pub fn momentum(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let lin = Vector3::new(v[0], v[1], v[2]) * self.mass_kg;
        let ang = self.inertia_kg_m2 * Vector3::new(v[3], v[4], v[5]);
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// Linear momentum in the world frame, `m R v_b`, kg m/s.
    #[must_use]
    pub fn linear_momentum_world(&self, r_wb: &Matrix3<f64>, v: &Vector6<f64>) -> Vector3<f64> {
        r_wb * Vector3::new(v[0], v[1], v[2]) * self.mass_kg
    }

    /// Forward dynamics: `v' = M^-1 (tau - C(v) v - g(R))` for the total body wrench `tau`.
    #[must_use]
    pub fn acceleration(
        &self,
        r_wb: &Matrix3<f64>,
        v: &Vector6<f64>,
        tau: &Vector6<f64>,
    ) -> Vector6<f64> {
        let rhs = tau - self.coriolis_times_velocity(v) - self.gravity_vector(r_wb);
        let lin = Vector3::new(rhs[0], rhs[1], rhs[2]) / self.mass_kg;
        // J is symmetric positive definite (validated); fall back to zero on failure.
        let ang = self
            .inertia_kg_m2
            .cholesky()
            .map(|c| c.solve(&Vector3::new(rhs[3], rhs[4], rhs[5])))
            .unwrap_or_else(Vector3::zeros);
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// Kinetic energy `1/2 v^T M v`, J.
    #[must_use]
    pub fn kinetic_energy(&self, v: &Vector6<f64>) -> f64 {
        0.5 * v.dot(&self.momentum(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::so3::exp_so3;

    fn body() -> RigidBody {
        RigidBody {
            mass_kg: 4.75,
            inertia_kg_m2: Matrix3::new(0.1, 0.01, -0.02, 0.01, 0.12, 0.005, -0.02, 0.005, 0.18),
            gravity_m_s2: 9.81,
        }
    }

    #[test]
    fn coriolis_matrix_is_skew_and_matches_product() {
        let b = body();
        let v = Vector6::new(0.3, -1.0, 2.0, 0.5, -0.7, 1.1);
        let c = b.coriolis_matrix(&v);
        assert!((c + c.transpose()).norm() < 1e-14);
        assert!((c * v - b.coriolis_times_velocity(&v)).norm() < 1e-14);
        // Skew C does no work: v^T C v = 0.
        assert!(v.dot(&(c * v)).abs() < 1e-13);
    }

    #[test]
    fn hover_needs_weight_along_body_z() {
        let b = body();
        let g = b.gravity_vector(&Matrix3::identity());
        assert!((g - Vector6::new(0.0, 0.0, 4.75 * 9.81, 0.0, 0.0, 0.0)).norm() < 1e-12);
        // Tilted body: the same world-frame weight seen in the body frame.
        let r = exp_so3(&Vector3::new(0.4, -0.2, 1.0));
        let gb = b.gravity_vector(&r);
        let gw = r * Vector3::new(gb[0], gb[1], gb[2]);
        assert!((gw - Vector3::new(0.0, 0.0, 4.75 * 9.81)).norm() < 1e-12);
        // Applying exactly g(R) as actuator wrench gives zero acceleration at rest.
        let acc = b.acceleration(&r, &Vector6::zeros(), &gb);
        assert!(acc.norm() < 1e-12);
    }

    #[test]
    fn free_fall_accelerates_at_g_in_world() {
        let b = body();
        let r = exp_so3(&Vector3::new(0.3, 0.2, -0.5));
        let acc = b.acceleration(&r, &Vector6::zeros(), &Vector6::zeros());
        let aw = r * Vector3::new(acc[0], acc[1], acc[2]);
        assert!((aw - Vector3::new(0.0, 0.0, -9.81)).norm() < 1e-12);
    }

    #[test]
    fn wrench_vector_round_trip() {
        let w = Wrench::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(-1.0, -2.0, -3.0));
        assert_eq!(Wrench::from_vector(&w.to_vector()), w);
        assert!(w.is_finite());
        let bad = Wrench::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        assert!(!bad.is_finite());
    }
}
