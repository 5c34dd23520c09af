//! Smooth trajectories: quintic (minimum-jerk) segments in R^3 with certified bounds on the
//! norms of velocity, acceleration and jerk, and attitude segments on SO(3).
//!
//! A segment starts from any `(p0, v0, a0)` and ends at `(p_f, v_f, 0)` after `T` seconds,
//! with `p_f = base + v_f T`: for `v_f = 0` a rest-to-rest move to `base`, for `v_f != 0` a
//! move onto a line followed at constant velocity (the pursuit of the slide phase). After
//! `T` the segment continues at `v_f`. The coefficients are those of eq. (T1) in the crate
//! docs. The duration is the shortest `T >= t_min` (found by doubling and bisection) for
//! which a *certified upper bound* of each derivative's norm is within its limit.
//!
//! The certificate for a polynomial `f` on `[0, T]`: the largest norm over `M + 1` evenly
//! spaced samples plus `K h^2 / 8`, with `h = T / M` and `K` the largest Bernstein control
//! point norm of `f''` (a bound of `|f''|` on the interval by the convex-hull property). On
//! each sample interval `f` differs from its linear interpolant by at most `K h^2 / 8`, and the
//! interpolant's norm is at most the larger end norm (convexity). The result is never more
//! than the Bernstein bound of `f` itself. It is an upper bound, not an estimate.

use crate::so3_ext::{right_jacobian, right_jacobian_inv};
use nalgebra::{Matrix3, Vector3};
use omav_model::so3::{attitude_error_log, exp_so3};

/// Samples per certificate.
const SAMPLES: usize = 32;
/// Shortest segment, s.
const T_FLOOR_S: f64 = 1e-2;
/// Longest segment the search tries, s.
const T_CEIL_S: f64 = 600.0;
/// Bisection steps after the first feasible doubling.
const BISECTIONS: usize = 14;
/// Step of the numerical time derivative of the angular velocity, s.
const DIFF_STEP_S: f64 = 1e-4;

/// Position, velocity and acceleration of one point in time (units of the trajectory: m or
/// rad for a rotation vector).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematic {
    /// Position (m) or rotation vector (rad).
    pub position: Vector3<f64>,
    /// First time derivative.
    pub velocity: Vector3<f64>,
    /// Second time derivative.
    pub acceleration: Vector3<f64>,
}

impl Kinematic {
    /// At rest at `p`.
    #[must_use]
    pub fn at_rest(p: Vector3<f64>) -> Self {
        Self {
            position: p,
            ..Self::default()
        }
    }
}

/// Bounds on the norms of the first three derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Bound of `|f'|`.
    pub velocity: f64,
    /// Bound of `|f''|`.
    pub acceleration: f64,
    /// Bound of `|f'''|`.
    pub jerk: f64,
}

/// Whether a planned segment respects its bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LimitStatus {
    /// Certified within every bound.
    Within,
    /// No duration up to the search limit satisfies the bounds from this start state (it
    /// already moves too fast for the bounds to stop it in time); the least-violating
    /// duration was used and `ratio` is its certified peak over the bound (> 1).
    Exceeded {
        /// Largest certified peak divided by its bound.
        ratio: f64,
    },
}

/// One quintic segment in R^3: `f(t) = sum c_k t^k` on `[0, T]`, then constant velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    c: [Vector3<f64>; 6],
    duration_s: f64,
}

fn binom(n: usize, k: usize) -> f64 {
    let mut r = 1.0;
    for i in 0..k {
        r = r * (n - i) as f64 / (i + 1) as f64;
    }
    r
}

/// Largest Bernstein control point norm of `sum c_k t^k` on `[0, t_end]` (`c.len() <= 6`).
fn bernstein_max(c: &[Vector3<f64>], t_end: f64) -> f64 {
    let n = c.len() - 1;
    let mut a = [Vector3::zeros(); 6];
    let mut tk = 1.0;
    for (k, ck) in c.iter().enumerate() {
        a[k] = ck * tk;
        tk *= t_end;
    }
    let mut best: f64 = 0.0;
    for i in 0..=n {
        let mut b = Vector3::zeros();
        for (k, ak) in a.iter().enumerate().take(i + 1) {
            b += ak * (binom(i, k) / binom(n, k));
        }
        best = best.max(b.norm());
    }
    best
}

fn horner(c: &[Vector3<f64>], t: f64) -> Vector3<f64> {
    let mut r = Vector3::zeros();
    for ck in c.iter().rev() {
        r = r * t + ck;
    }
    r
}

/// Certified upper bound of `|f|` on `[0, t_end]` for `f = sum c_k t^k`, `d2f` its second
/// derivative.
fn certified_peak(c: &[Vector3<f64>], d2f: &[Vector3<f64>], t_end: f64) -> f64 {
    let h = t_end / SAMPLES as f64;
    let mut sampled: f64 = 0.0;
    for i in 0..=SAMPLES {
        sampled = sampled.max(horner(c, h * i as f64).norm());
    }
    let curvature = if d2f.is_empty() {
        0.0
    } else {
        bernstein_max(d2f, t_end)
    };
    (sampled + 0.125 * curvature * h * h).min(bernstein_max(c, t_end))
}

impl Quintic {
    /// A segment that stays at `p`.
    #[must_use]
    pub fn hold(p: Vector3<f64>) -> Self {
        let mut c = [Vector3::zeros(); 6];
        c[0] = p;
        Self { c, duration_s: 0.0 }
    }

    /// The segment of duration `t` (s, > 0) from `start` to `(base + v_f t, v_f, 0)`, eq. (T1).
    #[must_use]
    pub fn with_duration(
        start: &Kinematic,
        base: &Vector3<f64>,
        v_f: &Vector3<f64>,
        t: f64,
    ) -> Self {
        let (p0, v0, a0) = (start.position, start.velocity, start.acceleration);
        let d = base + v_f * t - p0;
        let t2 = t * t;
        let t3 = t2 * t;
        let c3 = (d * 20.0 - (v_f * 8.0 + v0 * 12.0) * t - a0 * (3.0 * t2)) / (2.0 * t3);
        let c4 = (d * -30.0 + (v_f * 14.0 + v0 * 16.0) * t + a0 * (3.0 * t2)) / (2.0 * t3 * t);
        let c5 = (d * 12.0 - (v_f + v0) * (6.0 * t) - a0 * t2) / (2.0 * t3 * t2);
        Self {
            c: [p0, v0, a0 * 0.5, c3, c4, c5],
            duration_s: t,
        }
    }

    /// Plans the shortest certified segment of at least `t_min_s` from `start` to the line
    /// `base + v_f t` (a point when `v_f = 0`); `|v_f|` must be below `bounds.velocity`.
    #[must_use]
    pub fn plan(
        start: &Kinematic,
        base: &Vector3<f64>,
        v_f: &Vector3<f64>,
        bounds: &Bounds,
        t_min_s: f64,
    ) -> (Self, LimitStatus) {
        let ratio = |t: f64| Self::with_duration(start, base, v_f, t).peak_ratio(bounds);
        let mut t = t_min_s.max(T_FLOOR_S);
        let mut best = (f64::INFINITY, t);
        let mut lo: Option<f64> = None;
        let mut feasible: Option<f64> = None;
        while t <= T_CEIL_S {
            let r = ratio(t);
            if r < best.0 {
                best = (r, t);
            }
            if r <= 1.0 {
                feasible = Some(t);
                break;
            }
            lo = Some(t);
            t *= 2.0;
        }
        match feasible {
            Some(mut hi) => {
                if let Some(mut lo) = lo {
                    for _ in 0..BISECTIONS {
                        let mid = 0.5 * (lo + hi);
                        if ratio(mid) <= 1.0 {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                }
                (
                    Self::with_duration(start, base, v_f, hi),
                    LimitStatus::Within,
                )
            }
            None => (
                Self::with_duration(start, base, v_f, best.1),
                LimitStatus::Exceeded { ratio: best.0 },
            ),
        }
    }

    /// Largest certified peak of velocity, acceleration and jerk over its bound (the constant
    /// velocity tail after `T` included).
    #[must_use]
    pub fn peak_ratio(&self, b: &Bounds) -> f64 {
        let (v, a, j) = self.certified_peaks();
        (v / b.velocity).max(a / b.acceleration).max(j / b.jerk)
    }

    /// Certified upper bounds of `|v|`, `|a|`, `|j|` over the segment and its tail.
    #[must_use]
    pub fn certified_peaks(&self) -> (f64, f64, f64) {
        let c = &self.c;
        let t = self.duration_s;
        let tail_v = c[1].norm().max(self.state(t).velocity.norm());
        if t <= 0.0 {
            return (tail_v, 0.0, 0.0);
        }
        let v = [c[1], c[2] * 2.0, c[3] * 3.0, c[4] * 4.0, c[5] * 5.0];
        let a = [c[2] * 2.0, c[3] * 6.0, c[4] * 12.0, c[5] * 20.0];
        let j = [c[3] * 6.0, c[4] * 24.0, c[5] * 60.0];
        let s = [c[4] * 24.0, c[5] * 120.0];
        let k = [c[5] * 120.0];
        (
            certified_peak(&v, &j, t).max(tail_v),
            certified_peak(&a, &s, t),
            certified_peak(&j, &k, t),
        )
    }

    /// Duration `T`, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Position, velocity and acceleration at `t` s after the start (`t < 0` reads the start,
    /// `t > T` the constant-velocity tail).
    #[must_use]
    pub fn state(&self, t: f64) -> Kinematic {
        let c = &self.c;
        let t_end = self.duration_s;
        if t <= 0.0 {
            return Kinematic {
                position: c[0],
                velocity: c[1],
                acceleration: c[2] * 2.0,
            };
        }
        if t >= t_end {
            let end = self.raw(t_end);
            return Kinematic {
                position: end.position + end.velocity * (t - t_end),
                velocity: end.velocity,
                acceleration: Vector3::zeros(),
            };
        }
        self.raw(t)
    }

    /// Jerk at `t` (zero outside `[0, T]`).
    #[must_use]
    pub fn jerk(&self, t: f64) -> Vector3<f64> {
        if t < 0.0 || t > self.duration_s {
            return Vector3::zeros();
        }
        let c = &self.c;
        c[3] * 6.0 + c[4] * (24.0 * t) + c[5] * (60.0 * t * t)
    }

    fn raw(&self, t: f64) -> Kinematic {
        let c = &self.c;
        Kinematic {
            position: horner(c, t),
            velocity: horner(&[c[1], c[2] * 2.0, c[3] * 3.0, c[4] * 4.0, c[5] * 5.0], t),
            acceleration: horner(&[c[2] * 2.0, c[3] * 6.0, c[4] * 12.0, c[5] * 20.0], t),
        }
    }
}

/// Attitude, angular velocity and angular acceleration (both in world coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeState {
    /// Rotation `R_Wx` of the frame in the world.
    pub rotation: Matrix3<f64>,
    /// Angular velocity in world coordinates, rad/s.
    pub angular_velocity_w: Vector3<f64>,
    /// Angular acceleration in world coordinates, rad/s^2.
    pub angular_acceleration_w: Vector3<f64>,
}

impl AttitudeState {
    /// At rest at `r`.
    #[must_use]
    pub fn at_rest(r: Matrix3<f64>) -> Self {
        Self {
            rotation: r,
            angular_velocity_w: Vector3::zeros(),
            angular_acceleration_w: Vector3::zeros(),
        }
    }
}

/// An attitude segment `R(t) = R_g(t) exp(hat(phi(t)))`, `R_g(t) = R_g exp(hat(w_g t))`,
/// `phi` a quintic from `log(R_g^T R_0)` to 0, eq. (T2). The goal turns at the constant rate
/// `w_g` (its own frame; zero for a fixed goal, the slide's prediction of the turning surface
/// otherwise) and after `T` the segment follows it. For a fixed goal and a start at rest it is
/// the SO(3) geodesic from `R_0` to `R_g` (a minimum-jerk time scaling of a one-parameter
/// subgroup); from a rotating start it bends away from the geodesic only as much as the
/// initial rate requires, keeping `w` and `w'` continuous. The rate in the moving frame is
/// `w = exp(-hat(phi)) w_g + J_r(phi) phi'`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSegment {
    goal: Matrix3<f64>,
    goal_rate: Vector3<f64>,
    phi: Quintic,
}

impl AttitudeSegment {
    /// A segment that stays at `r`.
    #[must_use]
    pub fn hold(r: Matrix3<f64>) -> Self {
        Self {
            goal: r,
            goal_rate: Vector3::zeros(),
            phi: Quintic::hold(Vector3::zeros()),
        }
    }

    /// Body rate for rotation vector `phi` and its rate `dphi`.
    fn rate(&self, phi: &Vector3<f64>, dphi: &Vector3<f64>) -> Vector3<f64> {
        let own = right_jacobian(phi) * dphi;
        if self.goal_rate == Vector3::zeros() {
            own
        } else {
            exp_so3(phi).transpose() * self.goal_rate + own
        }
    }

    /// Rotation vector and its rate at `t`, reading the polynomial directly.
    fn phi_at(&self, t: f64) -> Kinematic {
        if t > self.duration_s() {
            Kinematic::default()
        } else {
            self.phi.raw(t)
        }
    }

    /// Rate in the moving frame at `t`.
    fn rate_at(&self, t: f64) -> Vector3<f64> {
        let k = self.phi_at(t);
        self.rate(&k.position, &k.velocity)
    }

    /// The rotation-vector start state of `start` relative to the goal.
    fn phi_start(&self, start: &AttitudeState) -> Kinematic {
        let phi0 = attitude_error_log(&self.goal, &start.rotation);
        let rt = start.rotation.transpose();
        let w_b = rt * start.angular_velocity_w;
        let dw_b = rt * start.angular_acceleration_w;
        let jinv = right_jacobian_inv(&phi0);
        let dphi0 = jinv * (w_b - exp_so3(&phi0).transpose() * self.goal_rate);
        // w' = d/dt[rate(phi, phi')] = D + J_r phi'', D the change of the rate with phi along
        // phi' at fixed phi' (central difference).
        let h = DIFF_STEP_S;
        let d = (self.rate(&(phi0 + dphi0 * h), &dphi0) - self.rate(&(phi0 - dphi0 * h), &dphi0))
            / (2.0 * h);
        Kinematic {
            position: phi0,
            velocity: dphi0,
            acceleration: jinv * (dw_b - d),
        }
    }

    /// Plans the shortest certified segment of at least `t_min_s` from `start` to `goal`;
    /// `bounds` apply to the first three derivatives of `phi` (`|w| <= |phi'|` always).
    #[must_use]
    pub fn plan(
        start: &AttitudeState,
        goal: &Matrix3<f64>,
        bounds: &Bounds,
        t_min_s: f64,
    ) -> (Self, LimitStatus) {
        Self::plan_moving(start, goal, &Vector3::zeros(), bounds, t_min_s)
    }

    /// As [`AttitudeSegment::plan`] toward a goal turning at `goal_rate` (rad/s, in the goal's
    /// own frame). The rate bound then applies to `phi'` less `|goal_rate|`, so that
    /// `|w| <= |goal_rate| + |phi'| <= bounds.velocity`; `|goal_rate|` must be below it.
    #[must_use]
    pub fn plan_moving(
        start: &AttitudeState,
        goal: &Matrix3<f64>,
        goal_rate: &Vector3<f64>,
        bounds: &Bounds,
        t_min_s: f64,
    ) -> (Self, LimitStatus) {
        let this = Self {
            goal: *goal,
            goal_rate: *goal_rate,
            phi: Quintic::hold(Vector3::zeros()),
        };
        let k = this.phi_start(start);
        let b = Bounds {
            velocity: (bounds.velocity - goal_rate.norm()).max(1e-9),
            ..*bounds
        };
        let (phi, status) = Quintic::plan(&k, &Vector3::zeros(), &Vector3::zeros(), &b, t_min_s);
        (Self { phi, ..this }, status)
    }

    /// Duration, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.phi.duration_s()
    }

    /// The goal attitude at the start of the segment.
    #[must_use]
    pub fn goal(&self) -> &Matrix3<f64> {
        &self.goal
    }

    /// Attitude and rate in the moving frame at `t`, reading the polynomial directly.
    fn body_rate(&self, t: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let k = self.phi_at(t);
        let g = if self.goal_rate == Vector3::zeros() {
            self.goal
        } else {
            self.goal * exp_so3(&(self.goal_rate * t))
        };
        (
            g * exp_so3(&k.position),
            self.rate(&k.position, &k.velocity),
        )
    }

    /// Attitude, angular velocity and acceleration (world coordinates) at `t`.
    #[must_use]
    pub fn state(&self, t: f64) -> AttitudeState {
        let t = t.max(0.0);
        let (r, w_b) = self.body_rate(t);
        let fixed = self.goal_rate == Vector3::zeros();
        if fixed && (t > self.duration_s() || self.duration_s() <= 0.0) {
            return AttitudeState::at_rest(r);
        }
        let h = DIFF_STEP_S;
        let w_plus = self.rate_at(t + h);
        // Below 0 the polynomial continues smoothly: read it directly for the difference.
        let w_minus = self.rate_at(t - h);
        let dw_b = (w_plus - w_minus) / (2.0 * h);
        AttitudeState {
            rotation: r,
            angular_velocity_w: r * w_b,
            angular_acceleration_w: r * dw_b,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoint_conditions_hold() {
        let s = Kinematic {
            position: Vector3::new(1.0, -2.0, 0.5),
            velocity: Vector3::new(0.3, 0.1, -0.2),
            acceleration: Vector3::new(-0.5, 0.2, 0.1),
        };
        let base = Vector3::new(2.0, 1.0, 0.0);
        let vf = Vector3::new(0.1, 0.0, 0.05);
        let q = Quintic::with_duration(&s, &base, &vf, 2.5);
        let a = q.raw(0.0);
        assert!((a.position - s.position).norm() < 1e-12);
        assert!((a.velocity - s.velocity).norm() < 1e-12);
        assert!((a.acceleration - s.acceleration).norm() < 1e-12);
        let b = q.raw(2.5);
        assert!((b.position - (base + vf * 2.5)).norm() < 1e-9);
        assert!((b.velocity - vf).norm() < 1e-9);
        assert!(b.acceleration.norm() < 1e-9);
    }

    #[test]
    fn bernstein_bound_is_exact_at_the_ends_of_a_line() {
        let c = [Vector3::new(1.0, 0.0, 0.0), Vector3::new(-3.0, 0.0, 0.0)];
        assert!((bernstein_max(&c, 1.0) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn certificate_bounds_the_true_peak() {
        // v(t) for a rest-to-rest unit move in 1 s peaks at 1.875 (t = 0.5); the certificate
        // is an upper bound and, at 32 samples, within 1 % of the true peaks.
        let q =
            Quintic::with_duration(&Kinematic::default(), &Vector3::x(), &Vector3::zeros(), 1.0);
        let (v, a, j) = q.certified_peaks();
        assert!((1.875..1.875 * 1.01).contains(&v), "{v}");
        // a peaks at 10/sqrt(3) = 5.7735, j at 60 (t = 0, 1).
        assert!((5.7735..5.7735 * 1.01).contains(&a), "{a}");
        assert!((60.0..60.0 * 1.01).contains(&j), "{j}");
    }
}
