//! The momentum-based external wrench estimator, eq. (2)-(3).
//!
//! # Frames
//! - **Force: world frame.** The observer runs on the world-frame linear momentum
//!   `p_W = m R v_b`, whose rate is `p_W' = R f_a - m g e3 + f_e,W` (eq. (1)'s translational
//!   rows rotated into `W`: the `m w x v_b` Coriolis term disappears and gravity is a constant).
//!   The per-axis gains `K_I[0..3]` act on world axes.
//! - **Torque: body frame**, with the gyroscopic term: `(J w)' = t_a - w x J w + t_e`, i.e. the
//!   rotational rows of eq. (1) with `C v = w x J w`.
//!
//! The output is the body-frame wrench `[R^T f_e,W; t_e]` the controller and eq. (1) use.
//!
//! # Discretization
//! Between samples `k-1` and `k` (step `dt`), with `u = tau_a - C v - g` the known part of the
//! momentum rate, the momentum change gives the mean external wrench over the step,
//! `y_k = (p_k - p_{k-1} - int u dt) / dt`. The estimate is the exact zero-order-hold solution
//! of eq. (3), `tau_e^' = K_I (tau_e - tau_e^)`, for that input:
//!
//! ```text
//! tau_e^_k = exp(-K_I dt) tau_e^_{k-1} + (1 - exp(-K_I dt)) y_k
//! ```
//!
//! which is eq. (2) with the integral of the residual taken exactly over each step. A constant
//! external wrench from the start is then tracked as `1 - exp(-K_I t_k)` at every step size
//! (forward Euler's pole `1 - K_I dt` is wrong for large `K_I dt` and unstable past 2). The
//! initial momentum is subtracted: the first sample after construction or [`reset`] only sets
//! the baseline `p_0`. `int u dt` assumes `tau_a` constant in the body frame over the step (the
//! previous command, or the allocator's achieved wrench), and takes the trapezoid rule for the
//! attitude-dependent terms (`R f_a`, `w x J w`): exact for a body that does not rotate, a
//! residual of order `dt^2` otherwise (measured: 2e-6 N m in a tumble at up to 3.7 rad/s, 1e-5 N
//! in closed-loop free flight, both at 250 Hz; see `tests/estimator.rs`).
//!
//! [`reset`]: WrenchEstimator::reset

use crate::config::EstimatorConfig;
use crate::error::ImpedanceError;
use nalgebra::{Matrix3, Vector3, Vector6};
use omav_model::math::{exp, exp_m1};
use omav_model::{RigidBody, Vehicle, Wrench};

/// What one estimator step did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorStatus {
    /// The sample set the momentum baseline (first sample after construction, reset or a
    /// rejected sample); the estimate is unchanged (zero after construction or reset).
    Initialized,
    /// The estimate was updated.
    Updated,
    /// An input was NaN or infinite: the sample was ignored, the estimate is held, and the
    /// next finite sample sets a new momentum baseline.
    NonFiniteInput,
    /// The time step was not finite and positive: as for [`EstimatorStatus::NonFiniteInput`].
    InvalidTimeStep,
}

impl EstimatorStatus {
    /// True when the sample was accepted ([`Initialized`](Self::Initialized) or
    /// [`Updated`](Self::Updated)).
    #[must_use]
    pub fn is_ok(self) -> bool {
        matches!(self, Self::Initialized | Self::Updated)
    }
}

/// The result of one estimator step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorOutput {
    /// Estimated external wrench in the body frame (force N, torque N m): the `tau_e^` the
    /// controller takes. Always finite.
    pub wrench: Wrench,
    /// The force estimate in the world frame, N (the observer's own state).
    pub force_world_n: Vector3<f64>,
    /// What the step did.
    pub status: EstimatorStatus,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    attitude: Matrix3<f64>,
    momentum_world: Vector3<f64>,
    angular_momentum_body: Vector3<f64>,
    gyroscopic_body: Vector3<f64>,
}

/// Generalized-momentum external wrench observer, eq. (2)-(3). Fixed size, allocation-free.
///
/// ```
/// use omav_impedance::{EstimatorConfig, EstimatorStatus, WrenchEstimator};
/// use omav_model::{RigidBody, Vehicle, Wrench};
/// use omav_model::nalgebra::{Matrix3, Vector3, Vector6};
///
/// let vehicle = Vehicle::bodie2019();
/// let body = RigidBody::of(&vehicle);
/// let mut est = WrenchEstimator::new(&body, &EstimatorConfig::default()).unwrap();
/// // Hovering still with exactly the weight as actuator wrench: no external wrench.
/// let hover = Wrench::new(Vector3::new(0.0, 0.0, vehicle.weight_n()), Vector3::zeros());
/// let out = est.update(0.004, &Matrix3::identity(), &Vector6::zeros(), &hover);
/// assert_eq!(out.status, EstimatorStatus::Initialized);
/// let out = est.update(0.004, &Matrix3::identity(), &Vector6::zeros(), &hover);
/// assert_eq!(out.status, EstimatorStatus::Updated);
/// assert!(out.wrench.to_vector().norm() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct WrenchEstimator {
    mass_kg: f64,
    inertia: Matrix3<f64>,
    weight_world: Vector3<f64>,
    gain_per_s: [f64; 6],
    cached_dt_s: f64,
    decay: [f64; 6],
    blend: [f64; 6],
    previous: Option<Sample>,
    force_world: Vector3<f64>,
    torque_body: Vector3<f64>,
    attitude: Matrix3<f64>,
}

impl WrenchEstimator {
    /// An estimator for this rigid body.
    ///
    /// # Errors
    /// Any error of [`EstimatorConfig::validate`]; [`ImpedanceError::NonPositive`] or
    /// [`ImpedanceError::NonFinite`] for a bad mass, inertia diagonal or gravity.
    pub fn new(body: &RigidBody, config: &EstimatorConfig) -> Result<Self, ImpedanceError> {
        config.validate()?;
        check_body(body)?;
        Ok(Self {
            mass_kg: body.mass_kg,
            inertia: body.inertia_kg_m2,
            weight_world: Vector3::new(0.0, 0.0, body.mass_kg * body.gravity_m_s2),
            gain_per_s: config.gain_per_s,
            cached_dt_s: f64::NAN,
            decay: [1.0; 6],
            blend: [0.0; 6],
            previous: None,
            force_world: Vector3::zeros(),
            torque_body: Vector3::zeros(),
            attitude: Matrix3::identity(),
        })
    }

    /// An estimator for a vehicle's rigid body.
    ///
    /// # Errors
    /// [`ImpedanceError::Vehicle`] if the vehicle fails validation, and as [`Self::new`].
    pub fn from_vehicle(
        vehicle: &Vehicle,
        config: &EstimatorConfig,
    ) -> Result<Self, ImpedanceError> {
        vehicle.validate()?;
        Self::new(&RigidBody::of(vehicle), config)
    }

    /// Forgets the momentum baseline and zeroes the estimate: the next [`update`](Self::update)
    /// sets the new baseline (the initial momentum is subtracted).
    pub fn reset(&mut self) {
        self.previous = None;
        self.force_world = Vector3::zeros();
        self.torque_body = Vector3::zeros();
    }

    /// Zeroes the estimate and takes this state as the momentum baseline now.
    ///
    /// Returns [`EstimatorStatus::NonFiniteInput`] (and leaves the baseline unset, so the
    /// next finite update sets it) for a non-finite state.
    pub fn reset_at(
        &mut self,
        attitude: &Matrix3<f64>,
        velocity: &Vector6<f64>,
    ) -> EstimatorStatus {
        self.reset();
        if !finite_state(attitude, velocity) {
            return EstimatorStatus::NonFiniteInput;
        }
        self.previous = Some(self.sample(attitude, velocity));
        self.attitude = *attitude;
        EstimatorStatus::Initialized
    }

    /// One observer step.
    ///
    /// - `dt_s`: time since the previous sample, s.
    /// - `attitude`: `R_Wb` now.
    /// - `velocity`: `v = [v_b; w_b]` now, body frame (m/s, rad/s).
    /// - `actuator_wrench`: the body-frame actuator wrench `tau_a` that acted over the step just
    ///   ended (the previous tick's command, or the allocator's achieved wrench).
    ///
    /// Never panics, never allocates, never returns a non-finite estimate: a non-finite input
    /// or time step holds the estimate (see [`EstimatorStatus`]).
    pub fn update(
        &mut self,
        dt_s: f64,
        attitude: &Matrix3<f64>,
        velocity: &Vector6<f64>,
        actuator_wrench: &Wrench,
    ) -> EstimatorOutput {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            self.previous = None;
            return self.output(EstimatorStatus::InvalidTimeStep);
        }
        if !finite_state(attitude, velocity) || !actuator_wrench.is_finite() {
            self.previous = None;
            return self.output(EstimatorStatus::NonFiniteInput);
        }
        let now = self.sample(attitude, velocity);
        let Some(prev) = self.previous.replace(now) else {
            self.attitude = *attitude;
            return self.output(EstimatorStatus::Initialized);
        };
        if dt_s.to_bits() != self.cached_dt_s.to_bits() {
            for i in 0..6 {
                let kdt = self.gain_per_s[i] * dt_s;
                self.decay[i] = exp(-kdt);
                // 1 - exp(-K dt), accurate for small K dt.
                self.blend[i] = -exp_m1(-kdt);
            }
            self.cached_dt_s = dt_s;
        }
        // Mean external wrench over the step from the momentum balance.
        let thrust_world = (prev.attitude + attitude) * (actuator_wrench.force * (0.5 * dt_s));
        let y_force =
            (now.momentum_world - prev.momentum_world - thrust_world) / dt_s + self.weight_world;
        let y_torque = (now.angular_momentum_body - prev.angular_momentum_body) / dt_s
            - actuator_wrench.torque
            + (prev.gyroscopic_body + now.gyroscopic_body) * 0.5;
        let mut force = self.force_world;
        let mut torque = self.torque_body;
        for i in 0..3 {
            force[i] = self.decay[i] * force[i] + self.blend[i] * y_force[i];
            torque[i] = self.decay[i + 3] * torque[i] + self.blend[i + 3] * y_torque[i];
        }
        if !(force.iter().chain(torque.iter()).all(|x| x.is_finite())) {
            // Overflow from huge but finite inputs: hold, and re-seed on the next sample.
            self.previous = None;
            return self.output(EstimatorStatus::NonFiniteInput);
        }
        self.force_world = force;
        self.torque_body = torque;
        self.attitude = *attitude;
        self.output(EstimatorStatus::Updated)
    }

    /// The current estimate in the body frame of the last accepted attitude.
    #[must_use]
    pub fn estimate(&self) -> Wrench {
        Wrench::new(
            self.attitude.transpose() * self.force_world,
            self.torque_body,
        )
    }

    /// The current force estimate in the world frame, N.
    #[must_use]
    pub fn force_world_n(&self) -> Vector3<f64> {
        self.force_world
    }

    /// The observer gain `K_I`, 1/s.
    #[must_use]
    pub fn gain_per_s(&self) -> [f64; 6] {
        self.gain_per_s
    }

    fn output(&self, status: EstimatorStatus) -> EstimatorOutput {
        EstimatorOutput {
            wrench: self.estimate(),
            force_world_n: self.force_world,
            status,
        }
    }

    fn sample(&self, attitude: &Matrix3<f64>, velocity: &Vector6<f64>) -> Sample {
        let v_b = Vector3::new(velocity[0], velocity[1], velocity[2]);
        let w_b = Vector3::new(velocity[3], velocity[4], velocity[5]);
        let l_b = self.inertia * w_b;
        Sample {
            attitude: *attitude,
            momentum_world: attitude * v_b * self.mass_kg,
            angular_momentum_body: l_b,
            gyroscopic_body: w_b.cross(&l_b),
        }
    }
}

fn finite_state(attitude: &Matrix3<f64>, velocity: &Vector6<f64>) -> bool {
    attitude
        .iter()
        .chain(velocity.iter())
        .all(|x| x.is_finite())
}

pub(crate) fn check_body(body: &RigidBody) -> Result<(), ImpedanceError> {
    let check = |value: f64, field: &str| -> Result<(), ImpedanceError> {
        if !value.is_finite() {
            Err(ImpedanceError::NonFinite {
                field: field.into(),
                value,
            })
        } else if value <= 0.0 {
            Err(ImpedanceError::NonPositive {
                field: field.into(),
                value,
            })
        } else {
            Ok(())
        }
    };
    check(body.mass_kg, "mass_kg")?;
    if !body.gravity_m_s2.is_finite() {
        return Err(ImpedanceError::NonFinite {
            field: "gravity_m_s2".into(),
            value: body.gravity_m_s2,
        });
    }
    for v in body.inertia_kg_m2.iter() {
        if !v.is_finite() {
            return Err(ImpedanceError::NonFinite {
                field: "inertia_kg_m2".into(),
                value: *v,
            });
        }
    }
    if body.inertia_kg_m2.cholesky().is_none() {
        return Err(ImpedanceError::NotPositiveDefinite {
            field: "inertia_kg_m2".into(),
        });
    }
    Ok(())
}
