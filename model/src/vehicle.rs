//! The vehicle description: mass properties, rotor groups on tilting arms, the tool, the ToF
//! camera and the allocation weights. Plain data, loaded from TOML by serde and validated.
//!
//! Every struct has `#[serde(deny_unknown_fields)]` so a misspelt key is an error, and defaults
//! for the paper's vehicle (`bodie2019`), so a file only needs the values it changes.
//! Within an arm, `position_m` and `tilt_axis` are required: an arm has no sensible default
//! place.

use crate::ModelError;
use crate::math::{cos, sin, sin_cos, sqrt};
use alloc::format;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

/// Tolerance on the length of a unit vector in a config file.
pub const UNIT_TOLERANCE: f64 = 1e-6;
/// Tolerance on the dot product of axes that must be perpendicular.
pub const PERPENDICULAR_TOLERANCE: f64 = 1e-6;

/// One rotor: thrust and drag torque proportional to the squared speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rotor {
    /// Thrust per squared speed, N/(rad/s)^2: thrust = `thrust_coefficient * speed^2`.
    pub thrust_coefficient: f64,
    /// Drag torque per squared speed, N m/(rad/s)^2.
    pub drag_coefficient: f64,
    /// +1 or -1: drag torque = `drag_sign * drag_coefficient * speed^2 * thrust_axis`.
    pub drag_sign: f64,
    /// Lowest commanded speed (idle), rad/s. A running rotor never goes below it.
    pub speed_min_rad_s: f64,
    /// Highest speed, rad/s.
    pub speed_max_rad_s: f64,
    /// First-order time constant of the motor when speeding up, s.
    pub time_constant_up_s: f64,
    /// First-order time constant of the motor when slowing down, s.
    pub time_constant_down_s: f64,
}

impl Default for Rotor {
    /// A rotor of the paper's vehicle (all values are assumptions: the paper gives only the
    /// 20 N maximum per group of two rotors).
    fn default() -> Self {
        Self {
            // 10 N at 1000 rad/s (9550 rpm), typical of 9-10 inch propellers on a 5 kg craft.
            thrust_coefficient: 1.0e-5,
            // Drag-to-thrust ratio 0.016 m, typical of such propellers.
            drag_coefficient: 1.6e-7,
            drag_sign: 1.0,
            // Idle at 100 rad/s gives 0.1 N: the motor stays synchronized.
            speed_min_rad_s: 100.0,
            speed_max_rad_s: 1000.0,
            // Electronic speed controllers of this class: about 30 ms up, 50 ms down.
            time_constant_up_s: 0.03,
            time_constant_down_s: 0.05,
        }
    }
}

impl Rotor {
    /// Thrust at the maximum speed, N.
    #[must_use]
    pub fn thrust_max_n(&self) -> f64 {
        self.thrust_coefficient * self.speed_max_rad_s * self.speed_max_rad_s
    }

    /// Thrust at the idle speed, N.
    #[must_use]
    pub fn thrust_min_n(&self) -> f64 {
        self.thrust_coefficient * self.speed_min_rad_s * self.speed_min_rad_s
    }
}

/// A rotor group on an arm, tilted about the arm's tilt axis by one servo.
///
/// The group's thrust axis at tilt `a` is `d(a) = cos(a) z + sin(a) (e x z)`, with `z` the
/// thrust axis at zero tilt and `e` the tilt axis: a right-handed rotation of `z` about `e`.
/// All rotors of a group spin at one speed (they share the same airflow and the allocator
/// commands them together).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// Centre of the rotor group in the body frame, m.
    pub position_m: [f64; 3],
    /// Unit tilt axis `e` in the body frame.
    pub tilt_axis: [f64; 3],
    /// Unit thrust axis `z` at zero tilt in the body frame, perpendicular to `tilt_axis`.
    #[serde(default = "default_thrust_axis")]
    pub thrust_axis_at_zero_tilt: [f64; 3],
    /// Lowest tilt angle, rad. Equal to `tilt_max_rad` for a group without a servo.
    #[serde(default = "default_tilt_min")]
    pub tilt_min_rad: f64,
    /// Highest tilt angle, rad. A range of a full turn or more means the servo turns freely.
    #[serde(default = "default_tilt_max")]
    pub tilt_max_rad: f64,
    /// Largest tilt rate of the servo, rad/s.
    #[serde(default = "default_tilt_rate")]
    pub tilt_rate_max_rad_s: f64,
    /// First-order time constant of the servo's position loop, s.
    #[serde(default = "default_servo_tau")]
    pub servo_time_constant_s: f64,
    /// The rotors of the group.
    #[serde(default = "default_rotors")]
    pub rotors: Vec<Rotor>,
}

fn default_thrust_axis() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_tilt_min() -> f64 {
    // Assumption: the paper's servos turn the groups without an end stop (the earlier Voliro
    // design tilts continuously); a full turn of range means no tilt-range constraint.
    -core::f64::consts::PI
}
fn default_tilt_max() -> f64 {
    core::f64::consts::PI
}
fn default_tilt_rate() -> f64 {
    // Assumption: smart servos of this class (Dynamixel X series) reach about 5 rad/s loaded.
    5.0
}
fn default_servo_tau() -> f64 {
    // Assumption: 20 ms position-loop time constant.
    0.02
}
fn default_rotors() -> Vec<Rotor> {
    // Two counter-rotating rotors per group (paper, section III): their drag torques cancel.
    vec![
        Rotor::default(),
        Rotor {
            drag_sign: -1.0,
            ..Rotor::default()
        },
    ]
}

impl Arm {
    /// Position of the group as a vector, m.
    #[must_use]
    pub fn position(&self) -> Vector3<f64> {
        Vector3::from(self.position_m)
    }

    /// Tilt axis `e` as a vector.
    #[must_use]
    pub fn tilt_axis(&self) -> Vector3<f64> {
        Vector3::from(self.tilt_axis)
    }

    /// Thrust axis at zero tilt `z` as a vector.
    #[must_use]
    pub fn vertical_axis(&self) -> Vector3<f64> {
        Vector3::from(self.thrust_axis_at_zero_tilt)
    }

    /// The lateral axis `e x z`: the direction the thrust axis moves toward for positive tilt.
    #[must_use]
    pub fn lateral_axis(&self) -> Vector3<f64> {
        self.tilt_axis().cross(&self.vertical_axis())
    }

    /// Thrust axis `d(a) = cos(a) z + sin(a) (e x z)` at tilt `a` (rad), body frame.
    #[must_use]
    pub fn thrust_axis(&self, tilt_rad: f64) -> Vector3<f64> {
        let (s, c) = sin_cos(tilt_rad);
        self.vertical_axis() * c + self.lateral_axis() * s
    }

    /// Largest thrust of the group (all rotors at full speed), N.
    #[must_use]
    pub fn thrust_max_n(&self) -> f64 {
        self.rotors.iter().map(Rotor::thrust_max_n).sum()
    }

    /// Thrust of the group with all rotors at idle, N.
    #[must_use]
    pub fn thrust_min_n(&self) -> f64 {
        self.rotors.iter().map(Rotor::thrust_min_n).sum()
    }

    /// Sum of the rotors' thrust coefficients, N/(rad/s)^2.
    #[must_use]
    pub fn thrust_coefficient_sum(&self) -> f64 {
        self.rotors.iter().map(|r| r.thrust_coefficient).sum()
    }

    /// Net drag torque per newton of group thrust when all rotors spin at one speed, m:
    /// `kappa = sum(s_j c_j) / sum(k_j)`; the group's drag torque is `kappa * f * d(a)`.
    /// Zero for a counter-rotating pair.
    #[must_use]
    pub fn drag_ratio_m(&self) -> f64 {
        let k = self.thrust_coefficient_sum();
        if k > 0.0 {
            self.rotors
                .iter()
                .map(|r| r.drag_sign * r.drag_coefficient)
                .sum::<f64>()
                / k
        } else {
            0.0
        }
    }

    /// True for a group whose tilt cannot change (`tilt_min_rad == tilt_max_rad`).
    #[must_use]
    pub fn is_fixed_tilt(&self) -> bool {
        self.tilt_min_rad == self.tilt_max_rad
    }

    /// True when the tilt range spans a full turn or more (no range constraint).
    #[must_use]
    pub fn is_unlimited_tilt(&self) -> bool {
        self.tilt_max_rad - self.tilt_min_rad >= core::f64::consts::TAU
    }

    /// Speed of every rotor of the group that produces `thrust_n` (N) in total, rad/s,
    /// before clamping to the speed limits.
    #[must_use]
    pub fn speed_for_thrust(&self, thrust_n: f64) -> f64 {
        let k = self.thrust_coefficient_sum();
        if k > 0.0 && thrust_n > 0.0 {
            sqrt(thrust_n / k)
        } else {
            0.0
        }
    }
}

/// The rigidly mounted tool (paper, section III and fig. 2).
///
/// The tool axis `z_t` passes through the body origin, lies in the `x_b`-`z_b` plane and is
/// declined by `phi_t` from `-z_b` toward `+x_b`: `z_t = [sin(phi_t), 0, -cos(phi_t)]` in the
/// body frame. The tool frame has `y_t = y_b` and `x_t = y_t x z_t`; its origin is the tool tip,
/// `length_m` from the body origin along `z_t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tool {
    /// Declination `phi_t` of the tool axis from `-z_b`, rad (paper: 30 deg or 90 deg).
    pub phi_t_rad: f64,
    /// Distance from the body origin to the tool tip along `z_t`, m.
    pub length_m: f64,
    /// Radius of the spherical tool tip, m.
    pub tip_radius_m: f64,
}

impl Default for Tool {
    fn default() -> Self {
        Self {
            phi_t_rad: core::f64::consts::FRAC_PI_2,
            // Assumption: rotor groups at 0.3 m with about 0.115 m propeller radius reach
            // 0.415 m (the paper's 0.83 m diameter); the tip must reach well past them.
            length_m: 0.6,
            // Assumption: a marker or NDT electrode tip of 1 cm radius.
            tip_radius_m: 0.01,
        }
    }
}

/// The most pixels a camera frame may have (2048 x 2048): a simulated frame holds a ray per
/// pixel, so the limit keeps a mistyped resolution from exhausting memory; real time-of-flight
/// sensors have at most about one megapixel.
pub const MAX_CAMERA_PIXELS: u32 = 1 << 22;

/// The ToF camera: pose on the tool frame and a pinhole image model.
///
/// The camera frame `c` has `z_c` along the optical axis, `x_c` to the right of the image and
/// `y_c` down, and by default is aligned with the tool frame (paper, section III).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Camera {
    /// Origin of the camera frame in the tool frame, m.
    pub position_in_tool_m: [f64; 3],
    /// Orientation `R_tc` of the camera in the tool frame, quaternion in `[x, y, z, w]` order.
    pub orientation_in_tool_xyzw: [f64; 4],
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Horizontal field of view, rad.
    pub fov_horizontal_rad: f64,
    /// Vertical field of view, rad.
    pub fov_vertical_rad: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Shortest measurable range, m.
    pub range_min_m: f64,
    /// Longest measurable range, m.
    pub range_max_m: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            // Assumption: mounted near the base of the arm (paper, fig. 2), 0.45 m behind the
            // tip along z_t and 3 cm off the axis so the tool does not hide the contact point.
            position_in_tool_m: [0.03, 0.0, -0.45],
            orientation_in_tool_xyzw: [0.0, 0.0, 0.0, 1.0],
            // The class of sensor used (pmd pico flexx): 224 x 172 pixels, 62 x 45 deg, 5 Hz.
            width_px: 224,
            height_px: 172,
            fov_horizontal_rad: 62.0_f64.to_radians(),
            fov_vertical_rad: 45.0_f64.to_radians(),
            rate_hz: 5.0,
            range_min_m: 0.1,
            range_max_m: 4.0,
        }
    }
}

/// Weights of the allocation reference problem (DESIGN.md):
/// minimize `1/2 (A x - w)^T W (A x - w) + 1/2 lambda |x|^2` subject to the group constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AllocationConfig {
    /// Diagonal of `W`: `[fx, fy, fz, tx, ty, tz]`, 1/N^2 for forces and 1/(N m)^2 for torques.
    /// The default weighs torque 100 times force, per unit: under saturation a torque error of
    /// 0.1 N m costs as much as a force error of 1 N, so the attitude is held first.
    pub wrench_weights: [f64; 6],
    /// `lambda`, 1/N^2: the regularization that picks the least-effort solution among the many
    /// that make the same wrench. Small enough that its bias on the wrench stays below 1e-4 N.
    pub regularization: f64,
}

impl Default for AllocationConfig {
    fn default() -> Self {
        Self {
            wrench_weights: [1.0, 1.0, 1.0, 100.0, 100.0, 100.0],
            regularization: 1e-6,
        }
    }
}

/// A vehicle: rigid body, rotor groups, tool, camera, allocation weights.
///
/// `Vehicle::default()` is the paper's vehicle, [`Vehicle::bodie2019`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vehicle {
    /// A name for reports.
    pub name: String,
    /// Total mass, kg.
    pub mass_kg: f64,
    /// Inertia about the centre of mass in the body frame, kg m^2 (rows).
    pub inertia_kg_m2: [[f64; 3]; 3],
    /// Magnitude of gravity, m/s^2, acting along `-z_W`.
    pub gravity_m_s2: f64,
    /// Rate of the control loop (controller and allocator), Hz.
    pub control_rate_hz: f64,
    /// The rotor groups, in allocation order.
    pub arms: Vec<Arm>,
    /// The tool.
    pub tool: Tool,
    /// The ToF camera.
    pub camera: Camera,
    /// Weights of the allocation problem.
    pub allocation: AllocationConfig,
}

impl Default for Vehicle {
    fn default() -> Self {
        Self::bodie2019()
    }
}

/// The paper's vehicle as TOML text, with every assumption explained in a comment.
pub const BODIE2019_TOML: &str = include_str!("../vehicles/bodie2019.toml");

impl Vehicle {
    /// The vehicle of Bodie et al. (RSS 2019), Table I: 4.75 kg, 0.83 m diameter, six arms at
    /// 60 deg spacing with double rotor groups 0.3 m from the body origin, 20 N per group.
    ///
    /// Arms sit at 30 deg + 60 deg i from `x_b`, so the tool along `x_b` points between two
    /// groups; each tilt axis is the arm's radial direction, and zero tilt thrusts along `z_b`.
    /// Values the paper does not give are assumptions documented at each field's default and
    /// in [`BODIE2019_TOML`].
    #[must_use]
    pub fn bodie2019() -> Self {
        let arms = (0..6)
            .map(|i| {
                let psi = (30.0 + 60.0 * f64::from(i)).to_radians();
                let (s, c) = (sin(psi), cos(psi));
                Arm {
                    position_m: [0.3 * c, 0.3 * s, 0.0],
                    tilt_axis: [c, s, 0.0],
                    thrust_axis_at_zero_tilt: default_thrust_axis(),
                    tilt_min_rad: default_tilt_min(),
                    tilt_max_rad: default_tilt_max(),
                    tilt_rate_max_rad_s: default_tilt_rate(),
                    servo_time_constant_s: default_servo_tau(),
                    rotors: default_rotors(),
                }
            })
            .collect();
        Self {
            name: "bodie2019".into(),
            mass_kg: 4.75,
            // Assumption, from the mass distribution: six groups of 0.3 kg at 0.3 m
            // (Izz 0.162, Ixx = Iyy 0.081), a 2.95 kg core (batteries, computer) as a cylinder
            // of 0.1 m radius and 0.2 m height (Izz 0.015, Ixx = Iyy 0.017), and the tool arm.
            inertia_kg_m2: [[0.10, 0.0, 0.0], [0.0, 0.10, 0.0], [0.0, 0.0, 0.18]],
            gravity_m_s2: 9.81,
            // Assumption: the controller runs at the IMU rate of 250 Hz (paper, section V-A).
            control_rate_hz: 250.0,
            arms,
            tool: Tool::default(),
            camera: Camera::default(),
            allocation: AllocationConfig::default(),
        }
    }

    /// Parses a vehicle from TOML and validates it. Keys left out take the paper's values.
    ///
    /// # Errors
    /// [`ModelError::Parse`] for bad TOML (the message names the key and line), any other
    /// variant for a value that fails [`Vehicle::validate`].
    #[cfg(feature = "std")]
    pub fn from_toml_str(text: &str) -> Result<Self, ModelError> {
        let v: Self = toml::from_str(text).map_err(|e| ModelError::Parse {
            message: std::string::ToString::to_string(&e),
        })?;
        v.validate()?;
        Ok(v)
    }

    /// The vehicle as TOML text; [`Vehicle::from_toml_str`] reads it back unchanged.
    ///
    /// # Errors
    /// [`ModelError::Parse`] if a value cannot be represented in TOML (never for a valid
    /// vehicle).
    #[cfg(feature = "std")]
    pub fn to_toml_string(&self) -> Result<String, ModelError> {
        toml::to_string_pretty(self).map_err(|e| ModelError::Parse {
            message: std::string::ToString::to_string(&e),
        })
    }

    /// Number of rotor groups.
    #[must_use]
    pub fn group_count(&self) -> usize {
        self.arms.len()
    }

    /// Number of rotors over all groups.
    #[must_use]
    pub fn rotor_count(&self) -> usize {
        self.arms.iter().map(|a| a.rotors.len()).sum()
    }

    /// Inertia about the centre of mass as a matrix, kg m^2.
    #[must_use]
    pub fn inertia(&self) -> Matrix3<f64> {
        let i = &self.inertia_kg_m2;
        Matrix3::new(
            i[0][0], i[0][1], i[0][2], i[1][0], i[1][1], i[1][2], i[2][0], i[2][1], i[2][2],
        )
    }

    /// Weight `m g`, N.
    #[must_use]
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_m_s2
    }

    /// Sum of the groups' largest thrusts, N.
    #[must_use]
    pub fn total_thrust_max_n(&self) -> f64 {
        self.arms.iter().map(Arm::thrust_max_n).sum()
    }

    /// Control period `1 / control_rate_hz`, s.
    #[must_use]
    pub fn control_period_s(&self) -> f64 {
        1.0 / self.control_rate_hz
    }

    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// A [`ModelError`] naming the field and what is wrong with it.
    pub fn validate(&self) -> Result<(), ModelError> {
        positive("mass_kg", self.mass_kg)?;
        positive("gravity_m_s2", self.gravity_m_s2)?;
        positive("control_rate_hz", self.control_rate_hz)?;
        validate_inertia("inertia_kg_m2", &self.inertia_kg_m2)?;
        if self.arms.is_empty() {
            return Err(ModelError::NoArms);
        }
        for (i, arm) in self.arms.iter().enumerate() {
            validate_arm(i, arm)?;
        }
        let t = &self.tool;
        in_range("tool.phi_t_rad", t.phi_t_rad, 0.0, core::f64::consts::PI)?;
        positive("tool.length_m", t.length_m)?;
        positive("tool.tip_radius_m", t.tip_radius_m)?;
        let c = &self.camera;
        finite3("camera.position_in_tool_m", &c.position_in_tool_m)?;
        let q = c.orientation_in_tool_xyzw;
        if !q.iter().all(|x| x.is_finite()) {
            return Err(nonfinite("camera.orientation_in_tool_xyzw"));
        }
        let qn = sqrt(q.iter().map(|x| x * x).sum());
        if (qn - 1.0).abs() > UNIT_TOLERANCE {
            return Err(ModelError::NotUnit {
                field: "camera.orientation_in_tool_xyzw".into(),
                norm: qn,
            });
        }
        positive("camera.width_px", f64::from(c.width_px))?;
        positive("camera.height_px", f64::from(c.height_px))?;
        in_range(
            "camera.width_px * camera.height_px",
            f64::from(c.width_px) * f64::from(c.height_px),
            1.0,
            f64::from(MAX_CAMERA_PIXELS),
        )?;
        open_range(
            "camera.fov_horizontal_rad",
            c.fov_horizontal_rad,
            core::f64::consts::PI,
        )?;
        open_range(
            "camera.fov_vertical_rad",
            c.fov_vertical_rad,
            core::f64::consts::PI,
        )?;
        positive("camera.rate_hz", c.rate_hz)?;
        positive("camera.range_min_m", c.range_min_m)?;
        positive("camera.range_max_m", c.range_max_m)?;
        if c.range_min_m > c.range_max_m {
            return Err(ModelError::InvalidRange {
                field: "camera.range_min_m/range_max_m".into(),
                min: c.range_min_m,
                max: c.range_max_m,
            });
        }
        let a = &self.allocation;
        for (k, w) in a.wrench_weights.iter().enumerate() {
            positive(&format!("allocation.wrench_weights[{k}]"), *w)?;
        }
        non_negative("allocation.regularization", a.regularization)?;
        Ok(())
    }
}

fn nonfinite(field: &str) -> ModelError {
    ModelError::NonFinite {
        field: field.into(),
    }
}

fn positive(field: &str, v: f64) -> Result<(), ModelError> {
    if !v.is_finite() {
        return Err(nonfinite(field));
    }
    if v <= 0.0 {
        return Err(ModelError::NonPositive {
            field: field.into(),
            value: v,
        });
    }
    Ok(())
}

fn non_negative(field: &str, v: f64) -> Result<(), ModelError> {
    if !v.is_finite() {
        return Err(nonfinite(field));
    }
    if v < 0.0 {
        return Err(ModelError::Negative {
            field: field.into(),
            value: v,
        });
    }
    Ok(())
}

fn in_range(field: &str, v: f64, min: f64, max: f64) -> Result<(), ModelError> {
    if !v.is_finite() {
        return Err(nonfinite(field));
    }
    if v < min || v > max {
        return Err(ModelError::OutOfRange {
            field: field.into(),
            value: v,
            min,
            max,
        });
    }
    Ok(())
}

fn open_range(field: &str, v: f64, max: f64) -> Result<(), ModelError> {
    positive(field, v)?;
    in_range(field, v, 0.0, max)
}

fn finite3(field: &str, v: &[f64; 3]) -> Result<(), ModelError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(nonfinite(field))
    }
}

fn unit3(field: &str, v: &[f64; 3]) -> Result<Vector3<f64>, ModelError> {
    finite3(field, v)?;
    let n = Vector3::from(*v).norm();
    if n == 0.0 {
        return Err(ModelError::ZeroVector {
            field: field.into(),
        });
    }
    if (n - 1.0).abs() > UNIT_TOLERANCE {
        return Err(ModelError::NotUnit {
            field: field.into(),
            norm: n,
        });
    }
    Ok(Vector3::from(*v))
}

fn validate_inertia(field: &str, i: &[[f64; 3]; 3]) -> Result<(), ModelError> {
    if !i.iter().flatten().all(|x| x.is_finite()) {
        return Err(nonfinite(field));
    }
    let m = Matrix3::new(
        i[0][0], i[0][1], i[0][2], i[1][0], i[1][1], i[1][2], i[2][0], i[2][1], i[2][2],
    );
    let asym = (m - m.transpose()).abs().max();
    if asym > 1e-9 * m.abs().max().max(1.0) {
        return Err(ModelError::NotSymmetric {
            field: field.into(),
            asymmetry: asym,
        });
    }
    let eig = SymmetricEigen::new(m).eigenvalues;
    let min = eig.min();
    if min <= 0.0 {
        return Err(ModelError::NotPositiveDefinite {
            field: field.into(),
            min_eigenvalue: min,
        });
    }
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    let slack = 1e-9 * (a + b + c);
    if a > b + c + slack || b > a + c + slack || c > a + b + slack {
        return Err(ModelError::NotPhysical {
            field: field.into(),
            moments: [a, b, c],
        });
    }
    Ok(())
}

fn validate_arm(i: usize, arm: &Arm) -> Result<(), ModelError> {
    let p = |name: &str| format!("arms[{i}].{name}");
    finite3(&p("position_m"), &arm.position_m)?;
    let e = unit3(&p("tilt_axis"), &arm.tilt_axis)?;
    let z = unit3(
        &p("thrust_axis_at_zero_tilt"),
        &arm.thrust_axis_at_zero_tilt,
    )?;
    let dot = e.dot(&z);
    if dot.abs() > PERPENDICULAR_TOLERANCE {
        return Err(ModelError::NotPerpendicular {
            field: p("tilt_axis"),
            other: p("thrust_axis_at_zero_tilt"),
            dot,
        });
    }
    if !arm.tilt_min_rad.is_finite() {
        return Err(nonfinite(&p("tilt_min_rad")));
    }
    if !arm.tilt_max_rad.is_finite() {
        return Err(nonfinite(&p("tilt_max_rad")));
    }
    if arm.tilt_min_rad > arm.tilt_max_rad {
        return Err(ModelError::InvalidRange {
            field: p("tilt_min_rad/tilt_max_rad"),
            min: arm.tilt_min_rad,
            max: arm.tilt_max_rad,
        });
    }
    positive(&p("tilt_rate_max_rad_s"), arm.tilt_rate_max_rad_s)?;
    non_negative(&p("servo_time_constant_s"), arm.servo_time_constant_s)?;
    if arm.rotors.is_empty() {
        return Err(ModelError::NoRotors { arm: i });
    }
    for (j, r) in arm.rotors.iter().enumerate() {
        let q = |name: &str| format!("arms[{i}].rotors[{j}].{name}");
        positive(&q("thrust_coefficient"), r.thrust_coefficient)?;
        non_negative(&q("drag_coefficient"), r.drag_coefficient)?;
        if !r.drag_sign.is_finite() {
            return Err(nonfinite(&q("drag_sign")));
        }
        if r.drag_sign != 1.0 && r.drag_sign != -1.0 {
            return Err(ModelError::InvalidSign {
                field: q("drag_sign"),
                value: r.drag_sign,
            });
        }
        non_negative(&q("speed_min_rad_s"), r.speed_min_rad_s)?;
        positive(&q("speed_max_rad_s"), r.speed_max_rad_s)?;
        if r.speed_min_rad_s > r.speed_max_rad_s {
            return Err(ModelError::InvalidRange {
                field: q("speed_min_rad_s/speed_max_rad_s"),
                min: r.speed_min_rad_s,
                max: r.speed_max_rad_s,
            });
        }
        non_negative(&q("time_constant_up_s"), r.time_constant_up_s)?;
        non_negative(&q("time_constant_down_s"), r.time_constant_down_s)?;
    }
    Ok(())
}
