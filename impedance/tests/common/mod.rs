//! Shared test helpers: a fine RK4 integration of eq. (1), analytic step responses, a small
//! deterministic random generator.

#![allow(dead_code)]

use omav_impedance::BodyState;
use omav_model::RigidBody;
use omav_model::nalgebra::{Matrix3, Vector3, Vector6};
use omav_model::so3::hat;

/// The plant: eq. (1) with `v = [v_b; w_b]`, integrated by RK4 in the embedding of SO(3)
/// (re-orthonormalized after each step).
#[derive(Debug, Clone)]
pub struct Plant {
    pub body: RigidBody,
    pub position_m: Vector3<f64>,
    pub attitude: Matrix3<f64>,
    pub velocity: Vector6<f64>,
}

#[derive(Clone, Copy)]
struct Deriv {
    p: Vector3<f64>,
    r: Matrix3<f64>,
    v: Vector6<f64>,
}

impl Plant {
    pub fn at_rest(body: RigidBody, position_m: Vector3<f64>, attitude: Matrix3<f64>) -> Self {
        Self {
            body,
            position_m,
            attitude,
            velocity: Vector6::zeros(),
        }
    }

    pub fn state(&self) -> BodyState {
        state_of(&self.position_m, &self.attitude, &self.velocity)
    }

    /// One RK4 step of length `dt`; `wrench` gives the total body wrench `tau_a + tau_e` for a
    /// (stage) state, so a controller evaluated in it acts in continuous time.
    pub fn step(&mut self, dt: f64, mut wrench: impl FnMut(&BodyState) -> Vector6<f64>) {
        let body = self.body;
        let mut f = |p: &Vector3<f64>, r: &Matrix3<f64>, v: &Vector6<f64>| {
            let tau = wrench(&state_of(p, r, v));
            let w = Vector3::new(v[3], v[4], v[5]);
            Deriv {
                p: r * Vector3::new(v[0], v[1], v[2]),
                r: r * hat(&w),
                v: body.acceleration(r, v, &tau),
            }
        };
        let (p0, r0, v0) = (self.position_m, self.attitude, self.velocity);
        let k1 = f(&p0, &r0, &v0);
        let h = 0.5 * dt;
        let k2 = f(&(p0 + k1.p * h), &(r0 + k1.r * h), &(v0 + k1.v * h));
        let k3 = f(&(p0 + k2.p * h), &(r0 + k2.r * h), &(v0 + k2.v * h));
        let k4 = f(&(p0 + k3.p * dt), &(r0 + k3.r * dt), &(v0 + k3.v * dt));
        let s = dt / 6.0;
        self.position_m = p0 + (k1.p + k2.p * 2.0 + k3.p * 2.0 + k4.p) * s;
        let r = r0 + (k1.r + k2.r * 2.0 + k3.r * 2.0 + k4.r) * s;
        // One Newton step of the polar decomposition keeps R orthonormal.
        self.attitude = r * 1.5 - r * r.transpose() * r * 0.5;
        self.velocity = v0 + (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * s;
    }
}

pub fn state_of(p: &Vector3<f64>, r: &Matrix3<f64>, v: &Vector6<f64>) -> BodyState {
    BodyState {
        position_m: *p,
        attitude: *r,
        velocity_body_m_s: Vector3::new(v[0], v[1], v[2]),
        angular_velocity_body_rad_s: Vector3::new(v[3], v[4], v[5]),
    }
}

/// Unit step response of `x'' + 2 zeta w x' + w^2 x = w^2` from rest (tends to 1).
pub fn unit_step(t: f64, w: f64, zeta: f64) -> f64 {
    if (zeta - 1.0).abs() < 1e-12 {
        1.0 - (-w * t).exp() * (1.0 + w * t)
    } else if zeta < 1.0 {
        let wd = w * (1.0 - zeta * zeta).sqrt();
        1.0 - (-zeta * w * t).exp() * ((wd * t).cos() + zeta * w / wd * (wd * t).sin())
    } else {
        let s = (zeta * zeta - 1.0).sqrt();
        let r1 = -w * (zeta - s);
        let r2 = -w * (zeta + s);
        1.0 + (r2 * (r1 * t).exp() - r1 * (r2 * t).exp()) / (r1 - r2)
    }
}

/// Stacks two 3-vectors.
pub fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// A small deterministic generator (SplitMix64) for reproducible random inputs.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    pub fn vec3(&mut self, scale: f64) -> Vector3<f64> {
        Vector3::new(
            self.uniform(-scale, scale),
            self.uniform(-scale, scale),
            self.uniform(-scale, scale),
        )
    }
}
