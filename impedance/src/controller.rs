//! The selective impedance controller, eq. (4)-(6), with the desired-acceleration feed-forward.
//!
//! See the crate docs for the derivation. Per tick:
//!
//! ```text
//! tau_a = [m R^T p_d''; J alpha_d + w x J w] + g(R)                 feed-forward, C v, gravity
//!       + (Lambda_b^-1 - I) tau_e^                                  selective apparent inertia
//!       - K~_b x~ - D~_b v~                                         PD
//! ```
//!
//! with `Lambda_b = R Lambda R^T`, `K~_b = R K~ R^T`, `D~_b = R D~ R^T` and
//! `R = blockdiag(R_bt, R_bt)` (or `I` for body-frame multipliers), all constant and
//! precomputed at construction.

use crate::config::{AttitudeErrorKind, GainConfig, ImpedanceConfig, MultiplierFrame};
use crate::error::ImpedanceError;
use crate::estimator::check_body;
use alloc::format;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use omav_model::math::sqrt;
use omav_model::so3::{attitude_error_log, attitude_error_vee};
use omav_model::{RigidBody, Vehicle, Wrench};

/// The measured (or estimated) state of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position of the body origin in the world frame, m.
    pub position_m: Vector3<f64>,
    /// Attitude `R_Wb` (body to world).
    pub attitude: Matrix3<f64>,
    /// Linear velocity `v_b` of the body origin, body frame, m/s.
    pub velocity_body_m_s: Vector3<f64>,
    /// Angular velocity `w_b`, body frame, rad/s.
    pub angular_velocity_body_rad_s: Vector3<f64>,
}

impl BodyState {
    /// At rest at this pose.
    #[must_use]
    pub fn at_rest(position_m: Vector3<f64>, attitude: Matrix3<f64>) -> Self {
        Self {
            position_m,
            attitude,
            velocity_body_m_s: Vector3::zeros(),
            angular_velocity_body_rad_s: Vector3::zeros(),
        }
    }

    /// The generalized velocity `v = [v_b; w_b]` of eq. (1).
    #[must_use]
    pub fn velocity(&self) -> Vector6<f64> {
        let v = &self.velocity_body_m_s;
        let w = &self.angular_velocity_body_rad_s;
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.position_m
            .iter()
            .chain(self.attitude.iter())
            .chain(self.velocity_body_m_s.iter())
            .chain(self.angular_velocity_body_rad_s.iter())
            .all(|x| x.is_finite())
    }
}

/// The reference the controller tracks: a point of a smooth SE(3) trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Desired position of the body origin, world frame, m.
    pub position_m: Vector3<f64>,
    /// Desired velocity, world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Desired acceleration, world frame, m/s^2 (feed-forward).
    pub acceleration_m_s2: Vector3<f64>,
    /// Desired attitude `R_Wd`.
    pub attitude: Matrix3<f64>,
    /// Desired angular velocity, in the desired body frame `d`, rad/s.
    pub angular_velocity_rad_s: Vector3<f64>,
    /// Desired angular acceleration, in the desired body frame `d`, rad/s^2 (feed-forward).
    pub angular_acceleration_rad_s2: Vector3<f64>,
}

impl Setpoint {
    /// Hold this pose: zero velocities and accelerations.
    #[must_use]
    pub fn hold(position_m: Vector3<f64>, attitude: Matrix3<f64>) -> Self {
        Self {
            position_m,
            velocity_m_s: Vector3::zeros(),
            acceleration_m_s2: Vector3::zeros(),
            attitude,
            angular_velocity_rad_s: Vector3::zeros(),
            angular_acceleration_rad_s2: Vector3::zeros(),
        }
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.position_m
            .iter()
            .chain(self.velocity_m_s.iter())
            .chain(self.acceleration_m_s2.iter())
            .chain(self.attitude.iter())
            .chain(self.angular_velocity_rad_s.iter())
            .chain(self.angular_acceleration_rad_s2.iter())
            .all(|x| x.is_finite())
    }
}

/// What one controller step did, and which safe output it gave if it could not run the law.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlStatus {
    /// The law of eq. (6) with feed-forward ran normally.
    Nominal,
    /// The state was non-finite: the previous wrench is held (the hover wrench `[0, 0, m g]`
    /// before the first good step).
    NonFiniteState,
    /// The setpoint was non-finite: gravity compensation `g(R)` with damping of the body
    /// velocity (`- D~_b v`), which brings the vehicle to rest.
    NonFiniteSetpoint,
    /// The external wrench estimate was non-finite: the law ran with `tau_e^ = 0` (PD plus
    /// feed-forward and gravity compensation).
    NonFiniteEstimate,
    /// The law produced a non-finite wrench (overflow from huge but finite inputs): the
    /// previous wrench is held.
    NonFiniteOutput,
}

impl ControlStatus {
    /// True for [`ControlStatus::Nominal`].
    #[must_use]
    pub fn is_nominal(self) -> bool {
        self == Self::Nominal
    }
}

/// The result of one controller step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// The actuator wrench `tau_a` the allocator must produce, body frame. Always finite.
    pub wrench: Wrench,
    /// What the step did.
    pub status: ControlStatus,
    /// `x~ = [R^T (p - p_d); e_R]`: position error in the body frame (m) and attitude error
    /// (rad). Zero when the law did not run.
    pub pose_error: Vector6<f64>,
    /// `v~ = [v_b - R^T p_d'; w - R^T R_d w_d]`, m/s and rad/s. Zero when the law did not run.
    pub velocity_error: Vector6<f64>,
}

/// The selective impedance controller of eq. (6) with feed-forward. Fixed size,
/// allocation-free per tick.
///
/// ```
/// use omav_impedance::{BodyState, ImpedanceConfig, ImpedanceController, Setpoint};
/// use omav_model::{Vehicle, Wrench};
/// use omav_model::nalgebra::{Matrix3, Vector3};
///
/// let config = ImpedanceConfig::preset("push-and-slide").unwrap();
/// let mut vehicle = Vehicle::bodie2019();
/// config.apply_tool_angle(&mut vehicle);
/// let mut ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
/// // At the set point with no external wrench: exactly the weight.
/// let p = Vector3::new(0.0, 0.0, 1.0);
/// let out = ctrl.update(
///     &BodyState::at_rest(p, Matrix3::identity()),
///     &Setpoint::hold(p, Matrix3::identity()),
///     &Wrench::default(),
/// );
/// assert!(out.status.is_nominal());
/// assert!((out.wrench.force - Vector3::new(0.0, 0.0, vehicle.weight_n())).norm() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct ImpedanceController {
    mass_kg: f64,
    inertia: Matrix3<f64>,
    weight_world: Vector3<f64>,
    attitude_error: AttitudeErrorKind,
    rotation_body_frame: Matrix3<f64>,
    multiplier_force: Matrix3<f64>,
    multiplier_torque: Matrix3<f64>,
    estimate_gain_force: Matrix3<f64>,
    estimate_gain_torque: Matrix3<f64>,
    stiffness_force: Matrix3<f64>,
    stiffness_torque: Matrix3<f64>,
    damping_force: Matrix3<f64>,
    damping_torque: Matrix3<f64>,
    last_wrench: Wrench,
}

impl ImpedanceController {
    /// A controller for this vehicle. `config.phi_t_rad` must equal the vehicle's
    /// `tool.phi_t_rad` (use [`ImpedanceConfig::apply_tool_angle`]).
    ///
    /// # Errors
    /// [`ImpedanceError::Vehicle`] for an invalid vehicle, [`ImpedanceError::ToolAngleMismatch`]
    /// when the two tool angles differ by more than 1e-9 rad, and any error of
    /// [`ImpedanceConfig::validate`].
    pub fn new(vehicle: &Vehicle, config: &ImpedanceConfig) -> Result<Self, ImpedanceError> {
        vehicle.validate()?;
        config.validate()?;
        if (config.phi_t_rad - vehicle.tool.phi_t_rad).abs() > 1e-9 {
            return Err(ImpedanceError::ToolAngleMismatch {
                config_rad: config.phi_t_rad,
                vehicle_rad: vehicle.tool.phi_t_rad,
            });
        }
        let r = match config.multiplier_frame {
            MultiplierFrame::Tool => vehicle.tool_rotation_body(),
            MultiplierFrame::Body => Matrix3::identity(),
        };
        Self::with_frame(&RigidBody::of(vehicle), &r, config)
    }

    /// The low-level constructor: a rigid body and the rotation `R_bf` of the multiplier frame
    /// in the body frame (`R_bt`, or the identity). `config.phi_t_rad` and
    /// `config.multiplier_frame` are not read.
    ///
    /// # Errors
    /// As [`Self::new`], and [`ImpedanceError::NonFinite`] for a non-finite rotation.
    pub fn with_frame(
        body: &RigidBody,
        rotation_body_frame: &Matrix3<f64>,
        config: &ImpedanceConfig,
    ) -> Result<Self, ImpedanceError> {
        config.validate()?;
        check_body(body)?;
        if let Some(v) = rotation_body_frame.iter().find(|x| !x.is_finite()) {
            return Err(ImpedanceError::NonFinite {
                field: "rotation_body_frame".into(),
                value: *v,
            });
        }
        let r = rotation_body_frame;
        let rt = r.transpose();
        let m = config.mass_multipliers;
        let i = config.inertia_multipliers;
        let rotate = |d: Matrix3<f64>| r * d * rt;
        let diag = |a: f64, b: f64, c: f64| Matrix3::from_diagonal(&Vector3::new(a, b, c));
        let (stiffness_force, damping_force, stiffness_torque, damping_torque) =
            frame_gains(&config.gains, body.mass_kg, &(rt * body.inertia_kg_m2 * r));
        let ctrl = Self {
            mass_kg: body.mass_kg,
            inertia: body.inertia_kg_m2,
            weight_world: Vector3::new(0.0, 0.0, body.mass_kg * body.gravity_m_s2),
            attitude_error: config.attitude_error,
            rotation_body_frame: *r,
            multiplier_force: rotate(diag(m[0], m[1], m[2])),
            multiplier_torque: rotate(diag(i[0], i[1], i[2])),
            // Built from 1/lambda - 1 so that unit multipliers give exactly zero.
            estimate_gain_force: rotate(diag(1.0 / m[0] - 1.0, 1.0 / m[1] - 1.0, 1.0 / m[2] - 1.0)),
            estimate_gain_torque: rotate(diag(
                1.0 / i[0] - 1.0,
                1.0 / i[1] - 1.0,
                1.0 / i[2] - 1.0,
            )),
            stiffness_force: symmetric(rotate(stiffness_force)),
            stiffness_torque: symmetric(rotate(stiffness_torque)),
            damping_force: symmetric(rotate(damping_force)),
            damping_torque: symmetric(rotate(damping_torque)),
            last_wrench: Wrench::new(
                Vector3::new(0.0, 0.0, body.mass_kg * body.gravity_m_s2),
                Vector3::zeros(),
            ),
        };
        for (name, m) in [
            ("stiffness (force block)", &ctrl.stiffness_force),
            ("stiffness (torque block)", &ctrl.stiffness_torque),
            ("damping (force block)", &ctrl.damping_force),
            ("damping (torque block)", &ctrl.damping_torque),
        ] {
            if m.cholesky().is_none() || !m.iter().all(|x| x.is_finite()) {
                return Err(ImpedanceError::NotPositiveDefinite {
                    field: format!("gains: {name}"),
                });
            }
        }
        Ok(ctrl)
    }

    /// One controller step: the actuator wrench `tau_a` (body frame) for this state, set
    /// point and external wrench estimate `tau_e^` (body frame, e.g.
    /// [`crate::EstimatorOutput::wrench`]).
    ///
    /// Never panics, never allocates, never returns a non-finite wrench; see
    /// [`ControlStatus`] for the safe outputs.
    pub fn update(
        &mut self,
        state: &BodyState,
        setpoint: &Setpoint,
        external_wrench: &Wrench,
    ) -> ControlOutput {
        let fallback = |wrench: Wrench, status: ControlStatus| ControlOutput {
            wrench,
            status,
            pose_error: Vector6::zeros(),
            velocity_error: Vector6::zeros(),
        };
        if !state.is_finite() {
            return fallback(self.last_wrench, ControlStatus::NonFiniteState);
        }
        let r = &state.attitude;
        let rt = r.transpose();
        let v_b = &state.velocity_body_m_s;
        let w_b = &state.angular_velocity_body_rad_s;
        if !setpoint.is_finite() {
            let wrench = Wrench::new(
                rt * self.weight_world - self.damping_force * v_b,
                -(self.damping_torque * w_b),
            );
            return self.finish(fallback(wrench, ControlStatus::NonFiniteSetpoint));
        }
        let (tau_e, status) = if external_wrench.is_finite() {
            (*external_wrench, ControlStatus::Nominal)
        } else {
            (Wrench::default(), ControlStatus::NonFiniteEstimate)
        };

        // Errors in the body frame of the actual attitude.
        let e_p = rt * (state.position_m - setpoint.position_m);
        let e_v = v_b - rt * setpoint.velocity_m_s;
        let e_r = match self.attitude_error {
            AttitudeErrorKind::Log => attitude_error_log(&setpoint.attitude, r),
            AttitudeErrorKind::Vee => attitude_error_vee(&setpoint.attitude, r),
        };
        let r_bd = rt * setpoint.attitude;
        let w_d_b = r_bd * setpoint.angular_velocity_rad_s;
        let e_w = w_b - w_d_b;
        // Desired angular acceleration in the body frame: d/dt (R^T R_d w_d).
        let alpha_d = r_bd * setpoint.angular_acceleration_rad_s2 - w_b.cross(&w_d_b);
        let j_w = self.inertia * w_b;

        let force = rt * (setpoint.acceleration_m_s2 * self.mass_kg + self.weight_world)
            + self.estimate_gain_force * tau_e.force
            - self.stiffness_force * e_p
            - self.damping_force * e_v;
        let torque =
            self.inertia * alpha_d + w_b.cross(&j_w) + self.estimate_gain_torque * tau_e.torque
                - self.stiffness_torque * e_r
                - self.damping_torque * e_w;
        let out = ControlOutput {
            wrench: Wrench::new(force, torque),
            status,
            pose_error: Vector6::new(e_p.x, e_p.y, e_p.z, e_r.x, e_r.y, e_r.z),
            velocity_error: Vector6::new(e_v.x, e_v.y, e_v.z, e_w.x, e_w.y, e_w.z),
        };
        self.finish(out)
    }

    /// Keeps the last finite wrench; replaces a non-finite one by it.
    fn finish(&mut self, out: ControlOutput) -> ControlOutput {
        if out.wrench.is_finite() {
            self.last_wrench = out.wrench;
            out
        } else {
            ControlOutput {
                wrench: self.last_wrench,
                status: ControlStatus::NonFiniteOutput,
                pose_error: Vector6::zeros(),
                velocity_error: Vector6::zeros(),
            }
        }
    }

    /// Forgets the held wrench (back to the level hover wrench).
    pub fn reset(&mut self) {
        self.last_wrench = Wrench::new(self.weight_world, Vector3::zeros());
    }

    /// The last wrench output (the one a non-finite state holds).
    #[must_use]
    pub fn last_wrench(&self) -> Wrench {
        self.last_wrench
    }

    /// `R_bf`: the multiplier frame in the body frame.
    #[must_use]
    pub fn rotation_body_frame(&self) -> Matrix3<f64> {
        self.rotation_body_frame
    }

    /// `Lambda_b = R M~_v R^T`, the body-frame multiplier matrix (dimensionless).
    #[must_use]
    pub fn multiplier_body(&self) -> Matrix6<f64> {
        block_diag(&self.multiplier_force, &self.multiplier_torque)
    }

    /// `Lambda_b^-1 - I`: the gain on `tau_e^` in eq. (6).
    #[must_use]
    pub fn estimate_gain_body(&self) -> Matrix6<f64> {
        block_diag(&self.estimate_gain_force, &self.estimate_gain_torque)
    }

    /// `K~_b`, body frame: N/m and N m/rad blocks.
    #[must_use]
    pub fn stiffness_body(&self) -> Matrix6<f64> {
        block_diag(&self.stiffness_force, &self.stiffness_torque)
    }

    /// `D~_b`, body frame: N s/m and N m s/rad blocks.
    #[must_use]
    pub fn damping_body(&self) -> Matrix6<f64> {
        block_diag(&self.damping_force, &self.damping_torque)
    }

    /// The apparent inertia the closed loop realizes, `M_v = Lambda_b M` (kg, kg m^2 blocks):
    /// the closed loop is `M_v (a - a_d) + Lambda_b D~_b v~ + Lambda_b K~_b x~ = tau_e`.
    #[must_use]
    pub fn apparent_inertia_body(&self) -> Matrix6<f64> {
        block_diag(
            &(self.multiplier_force * self.mass_kg),
            &(self.multiplier_torque * self.inertia),
        )
    }
}

fn block_diag(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(b);
    m
}

fn symmetric(m: Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

/// Stiffness and damping blocks in the multiplier frame (see [`GainConfig`]):
/// `(K_force, D_force, K_torque, D_torque)`, with `inertia_frame = R^T J R`.
fn frame_gains(
    gains: &GainConfig,
    mass_kg: f64,
    inertia_frame: &Matrix3<f64>,
) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let mass_frame = Matrix3::identity() * mass_kg;
    let block = |m: &Matrix3<f64>, off: usize| {
        let wn = Vector3::from_fn(|i, _| gains.natural_frequency_rad_s[off + i]);
        let zeta = Vector3::from_fn(|i, _| gains.damping_ratio[off + i]);
        let k = match &gains.stiffness {
            Some(k) => Matrix3::from_diagonal(&Vector3::from_fn(|i, _| k[off + i])),
            None => {
                let w = Matrix3::from_diagonal(&wn);
                w * m * w
            }
        };
        let d = match (&gains.damping, &gains.stiffness) {
            (Some(d), _) => Matrix3::from_diagonal(&Vector3::from_fn(|i, _| d[off + i])),
            (None, Some(_)) => Matrix3::from_diagonal(&Vector3::from_fn(|i, _| {
                2.0 * zeta[i] * sqrt(k[(i, i)] * m[(i, i)])
            })),
            (None, None) => {
                let s =
                    Matrix3::from_diagonal(&Vector3::from_fn(|i, _| sqrt(2.0 * zeta[i] * wn[i])));
                s * m * s
            }
        };
        (k, d)
    };
    let (kf, df) = block(&mass_frame, 0);
    let (kt, dt) = block(inertia_frame, 3);
    (kf, df, kt, dt)
}
