//! Configuration of the estimator and the controller: serde types with the paper's defaults,
//! loadable from TOML and overridable key by key over a Table III preset.

use crate::error::ImpedanceError;
use crate::preset::Preset;
use alloc::format;
use omav_model::Vehicle;
use serde::{Deserialize, Serialize};

/// The frame the apparent-inertia multipliers and the gains are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MultiplierFrame {
    /// The tool frame `t`: rotated into the body frame by `R = blockdiag(R_bt, R_bt)`
    /// (section IV-C). Axis order `[x_t, y_t, z_t]`.
    #[default]
    Tool,
    /// The body frame `b` directly (`R = I`). Axis order `[x_b, y_b, z_b]`. The rope-pull
    /// rows of Table III are read in this frame (see the crate docs for why).
    Body,
}

/// The attitude error `x~_R` of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AttitudeErrorKind {
    /// `log(R_d^T R)`: the rotation vector, its norm the geodesic angle; full stiffness up to a
    /// half turn.
    #[default]
    Log,
    /// `vee(R_d^T R - R^T R_d) / 2 = sin(theta) axis`: the same to first order, but its restoring
    /// torque shrinks past 90 deg and vanishes at 180 deg.
    Vee,
}

/// Stiffness and damping per axis `[x, y, z, roll, pitch, yaw]` of the multiplier frame.
///
/// These are the gains `K~_v = M~_v^-1 K_v` and `D~_v = M~_v^-1 D_v` of eq. (6): the
/// free-flight PD, independent of the apparent inertia. The response to an external wrench
/// along an axis with multiplier `lambda` is then `lambda m x'' + lambda d x' + lambda k x =
/// f_e`: the same natural frequency, a static compliance `1 / (lambda k)`.
///
/// By default they come from a natural frequency and a damping ratio:
/// `K~ = W M_f W` and `D~ = S M_f S` with `W = diag(omega_n)`, `S = diag(sqrt(2 zeta omega_n))`
/// and `M_f = R^T M R` the system inertia in the multiplier frame. Along an axis where `M_f` is
/// diagonal (every translational axis; the rotational axes when the frame's axes are principal
/// axes of `J`) that is `k = m omega_n^2`, `d = 2 zeta omega_n m`; with the same `omega_n` and
/// `zeta` on the three rotational axes it is `omega_n^2 J` and `2 zeta omega_n J` exactly, in any
/// frame. `stiffness` and `damping`, when given, replace them by raw diagonal values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GainConfig {
    /// Natural frequency `omega_n` per axis, rad/s.
    pub natural_frequency_rad_s: [f64; 6],
    /// Damping ratio `zeta` per axis (1 = critical), dimensionless.
    pub damping_ratio: [f64; 6],
    /// Raw stiffness per axis: N/m for the first three, N m/rad for the last three. Replaces
    /// `natural_frequency_rad_s` when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<[f64; 6]>,
    /// Raw damping per axis: N s/m for the first three, N m s/rad for the last three. Replaces
    /// `damping_ratio` when given (with raw stiffness and no raw damping, `d = 2 zeta sqrt(k m)`
    /// with `m` the diagonal of `M_f`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<[f64; 6]>,
}

/// Default translational natural frequency, rad/s (an assumption: the paper gives no gains).
///
/// Chosen so that two numbers the paper does report agree: with the contact multiplier 0.25 a
/// set point 0.1 m behind a wall presses with `0.25 m w^2 0.1 m` = 1.9 N (the paper's NDT
/// contact reaches 1.8 N, section V-E); and with the rope-pull-3 multiplier 5 a 25 N pull is
/// held at 0.066 m in steady state, its transient with the unity-gain estimator staying under
/// the paper's 0.3 m (the `rope-pull-3` simulation measures it). At 3 rad/s the transient of
/// that pull reached 0.32 m and the contact force 1.1 N.
pub const DEFAULT_TRANSLATIONAL_NATURAL_FREQUENCY_RAD_S: f64 = 4.0;
/// Default rotational natural frequency, rad/s (an assumption: the paper wants "a stiff
/// response to error in orientation" and gives no gains). 10 rad/s is a third of the rotor
/// lag's bandwidth (30 ms, 33 rad/s). At 6 rad/s the friction torque of the simulated
/// push-and-slide (0.6 N at the 0.6 m tool tip, before the 1/s estimator catches up) tipped
/// the attitude by 0.084 rad, past the paper's 0.07 rad; at 10 rad/s it stays near 0.03 rad.
pub const DEFAULT_ROTATIONAL_NATURAL_FREQUENCY_RAD_S: f64 = 10.0;
/// Default damping ratio on every axis: critical, so the tool does not overshoot into a wall.
pub const DEFAULT_DAMPING_RATIO: f64 = 1.0;

impl Default for GainConfig {
    fn default() -> Self {
        let t = DEFAULT_TRANSLATIONAL_NATURAL_FREQUENCY_RAD_S;
        let r = DEFAULT_ROTATIONAL_NATURAL_FREQUENCY_RAD_S;
        Self {
            natural_frequency_rad_s: [t, t, t, r, r, r],
            damping_ratio: [DEFAULT_DAMPING_RATIO; 6],
            stiffness: None,
            damping: None,
        }
    }
}

/// Settings of the momentum-based wrench estimator, eq. (2)-(3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Diagonal of the observer gain `K_I`, 1/s, for `[f_x, f_y, f_z, t_x, t_y, t_z]`: the
    /// estimate follows a step with time constant `1 / K_I`. The force axes are world axes,
    /// the torque axes body axes (see the crate docs). The paper uses unity on every axis.
    pub gain_per_s: [f64; 6],
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            gain_per_s: [1.0; 6],
        }
    }
}

impl EstimatorConfig {
    /// Checks every gain is finite and positive.
    ///
    /// # Errors
    /// [`ImpedanceError::NonFinite`] or [`ImpedanceError::NonPositive`] naming
    /// `estimator.gain_per_s[i]`.
    pub fn validate(&self) -> Result<(), ImpedanceError> {
        for (i, &k) in self.gain_per_s.iter().enumerate() {
            positive(k, || format!("estimator.gain_per_s[{i}]"))?;
        }
        Ok(())
    }
}

/// Configuration of the selective impedance controller (and its estimator), one row of
/// Table III plus gains.
///
/// `ImpedanceConfig::default()` is the paper's contact setting (push-and-slide, contact NDT,
/// force eval 1: `phi_t` 90 deg, multipliers 5 everywhere except 0.25 along `z_t`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImpedanceConfig {
    /// Tool declination `phi_t` from `-z_b`, rad. Must equal the vehicle's `tool.phi_t_rad`.
    pub phi_t_rad: f64,
    /// Frame of the multipliers and the gains.
    pub multiplier_frame: MultiplierFrame,
    /// Apparent mass multipliers `[m_x*, m_y*, m_z*]` (Table III): `M~_v` translational
    /// diagonal, dimensionless multiples of the system mass.
    pub mass_multipliers: [f64; 3],
    /// Apparent inertia multipliers `[I_xx*, I_yy*, I_zz*]` (Table III), dimensionless
    /// multiples of the system inertia.
    pub inertia_multipliers: [f64; 3],
    /// Stiffness and damping.
    pub gains: GainConfig,
    /// Which attitude error the controller uses.
    pub attitude_error: AttitudeErrorKind,
    /// The wrench estimator's settings.
    pub estimator: EstimatorConfig,
}

impl Default for ImpedanceConfig {
    fn default() -> Self {
        Preset::PushAndSlide.config()
    }
}

impl ImpedanceConfig {
    /// The Table III preset of this name (`rope-pull-1` ... `force-eval-2`).
    ///
    /// # Errors
    /// [`ImpedanceError::UnknownPreset`] naming the bad name and listing the known ones.
    pub fn preset(name: &str) -> Result<Self, ImpedanceError> {
        Ok(Preset::from_name(name)?.config())
    }

    /// Checks every number: finite, multipliers and gains strictly positive.
    ///
    /// # Errors
    /// [`ImpedanceError::NonFinite`] or [`ImpedanceError::NonPositive`] naming the field.
    pub fn validate(&self) -> Result<(), ImpedanceError> {
        if !self.phi_t_rad.is_finite() {
            return Err(ImpedanceError::NonFinite {
                field: "phi_t_rad".into(),
                value: self.phi_t_rad,
            });
        }
        for (i, &m) in self.mass_multipliers.iter().enumerate() {
            positive(m, || format!("mass_multipliers[{i}]"))?;
        }
        for (i, &m) in self.inertia_multipliers.iter().enumerate() {
            positive(m, || format!("inertia_multipliers[{i}]"))?;
        }
        let g = &self.gains;
        for i in 0..6 {
            positive(g.natural_frequency_rad_s[i], || {
                format!("gains.natural_frequency_rad_s[{i}]")
            })?;
            positive(g.damping_ratio[i], || format!("gains.damping_ratio[{i}]"))?;
            if let Some(k) = &g.stiffness {
                positive(k[i], || format!("gains.stiffness[{i}]"))?;
            }
            if let Some(d) = &g.damping {
                positive(d[i], || format!("gains.damping[{i}]"))?;
            }
        }
        self.estimator.validate()
    }

    /// Sets the vehicle's tool angle to this configuration's `phi_t` (Table III gives the
    /// angle with each experiment), so that [`crate::ImpedanceController::new`] accepts the
    /// pair.
    pub fn apply_tool_angle(&self, vehicle: &mut Vehicle) {
        vehicle.tool.phi_t_rad = self.phi_t_rad;
    }

    /// Parses a configuration from TOML and validates it.
    ///
    /// An optional top-level key `preset = "name"` picks the Table III preset every other key
    /// overrides (tables merge key by key, so `[gains] damping_ratio = [...]` keeps the
    /// preset's other gain keys); without it the base is [`ImpedanceConfig::default`].
    ///
    /// ```
    /// use omav_impedance::ImpedanceConfig;
    /// let c = ImpedanceConfig::from_toml_str(
    ///     "preset = \"rope-pull-2\"\nmass_multipliers = [0.2, 0.2, 1.0]",
    /// )
    /// .unwrap();
    /// assert_eq!(c.mass_multipliers, [0.2, 0.2, 1.0]);
    /// assert_eq!(c.multiplier_frame, ImpedanceConfig::preset("rope-pull-2").unwrap().multiplier_frame);
    /// assert!(ImpedanceConfig::from_toml_str("mass_multiplier = [1, 1, 1]").is_err());
    /// ```
    ///
    /// # Errors
    /// [`ImpedanceError::Parse`] for bad TOML (unknown key, wrong type; the message names the
    /// key), [`ImpedanceError::UnknownPreset`] for an unknown preset, and any error of
    /// [`ImpedanceConfig::validate`].
    #[cfg(feature = "std")]
    pub fn from_toml_str(text: &str) -> Result<Self, ImpedanceError> {
        use std::string::ToString;
        let parse = |e: &dyn core::fmt::Display| ImpedanceError::Parse {
            message: e.to_string(),
        };
        let mut user: toml::Table = toml::from_str(text).map_err(|e| parse(&e))?;
        let base = match user.remove("preset") {
            None => Self::default(),
            Some(toml::Value::String(name)) => Self::preset(&name)?,
            Some(other) => {
                return Err(ImpedanceError::Parse {
                    message: format!("preset: expected a string, got {other}"),
                });
            }
        };
        let mut merged = toml::Table::try_from(&base).map_err(|e| parse(&e))?;
        merge_tables(&mut merged, user);
        let config: Self = toml::Value::Table(merged)
            .try_into()
            .map_err(|e: toml::de::Error| parse(&e))?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML text; [`ImpedanceConfig::from_toml_str`] reads it back.
    ///
    /// # Errors
    /// [`ImpedanceError::Parse`] if a value cannot be represented in TOML (a non-finite
    /// number).
    #[cfg(feature = "std")]
    pub fn to_toml_string(&self) -> Result<std::string::String, ImpedanceError> {
        toml::to_string_pretty(self).map_err(|e| ImpedanceError::Parse {
            message: std::string::ToString::to_string(&e),
        })
    }
}

/// Overwrites `base` with `over`, descending into tables present in both.
#[cfg(feature = "std")]
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

fn positive(
    value: f64,
    field: impl FnOnce() -> alloc::string::String,
) -> Result<(), ImpedanceError> {
    if !value.is_finite() {
        Err(ImpedanceError::NonFinite {
            field: field(),
            value,
        })
    } else if value <= 0.0 {
        Err(ImpedanceError::NonPositive {
            field: field(),
            value,
        })
    } else {
        Ok(())
    }
}
