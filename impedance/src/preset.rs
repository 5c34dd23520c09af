//! The rows of the paper's Table III ("Tool and impedance parameters for experiments") by name.
//!
//! `phi_t` and the six multipliers are exactly the table's. The gains are not in the paper;
//! every preset uses [`GainConfig::default`] (translation 4 rad/s, rotation 10 rad/s, critically
//! damped), since nothing in the paper implies different gains between experiments, and the
//! paper's unity estimator gain.
//!
//! **Frame of the multipliers.** Section IV-C expresses the selective impedance in the tool
//! frame, and the contact experiments (push-and-slide, ToF servoing, contact NDT, force
//! evaluation) say "compliant along `z_t`" with their low value in the `m_z*` column: those rows
//! are read in the tool frame ([`MultiplierFrame::Tool`]). The rope-pull rows are read in the
//! **body** frame ([`MultiplierFrame::Body`]): section V-B names the axes `x_b`, `y_b`, `z_b`
//! throughout (tests 1-3: the pull is along `-x_b`, "apparent mass values in `x_b` and `y_b` are
//! lower"; tests 4-5: the torque is about `z_b` and the low `I_zz*` of test 4 gives yaw
//! compliance). Read in the tool frame at `phi_t` = 90 deg (`z_t = x_b`, `x_t = -z_b`), row 1
//! would put the unit multiplier on the pull direction and row 4 the low inertia on roll,
//! contradicting the text and figs. 5-6 (a compliant pull along `z_t`, compliance in yaw).

use crate::config::{
    AttitudeErrorKind, EstimatorConfig, GainConfig, ImpedanceConfig, MultiplierFrame,
};
use crate::error::ImpedanceError;
use core::str::FromStr;

/// One row of Table III.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Preset {
    /// Rope pull 1: compliant in `x_b`, `y_b` (0.25).
    RopePull1,
    /// Rope pull 2: more compliant in `x_b`, `y_b` (0.1).
    RopePull2,
    /// Rope pull 3: rejecting in `x_b`, `y_b` (5).
    RopePull3,
    /// Rope pull 4: high everywhere except yaw (`I_zz*` 0.25).
    RopePull4,
    /// Rope pull 5: high everywhere (5).
    RopePull5,
    /// Push and slide on a whiteboard: compliant along `z_t` (0.25).
    PushAndSlide,
    /// ToF servoing with the tool at 30 deg: compliant along `z_t` (0.5).
    TofServoing,
    /// Contact NDT on concrete: compliant along `z_t` (0.25).
    ContactNdt,
    /// Force evaluation 1: compliant along `z_t` (0.25).
    ForceEval1,
    /// Force evaluation 2: stiffer along `z_t` (2).
    ForceEval2,
}

impl Preset {
    /// Every preset in Table III order.
    pub const ALL: [Preset; 10] = [
        Preset::RopePull1,
        Preset::RopePull2,
        Preset::RopePull3,
        Preset::RopePull4,
        Preset::RopePull5,
        Preset::PushAndSlide,
        Preset::TofServoing,
        Preset::ContactNdt,
        Preset::ForceEval1,
        Preset::ForceEval2,
    ];

    /// The preset's name (`rope-pull-1` ... `force-eval-2`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Preset::RopePull1 => "rope-pull-1",
            Preset::RopePull2 => "rope-pull-2",
            Preset::RopePull3 => "rope-pull-3",
            Preset::RopePull4 => "rope-pull-4",
            Preset::RopePull5 => "rope-pull-5",
            Preset::PushAndSlide => "push-and-slide",
            Preset::TofServoing => "tof-servoing",
            Preset::ContactNdt => "contact-ndt",
            Preset::ForceEval1 => "force-eval-1",
            Preset::ForceEval2 => "force-eval-2",
        }
    }

    /// The preset of this name.
    ///
    /// # Errors
    /// [`ImpedanceError::UnknownPreset`] naming the bad name and listing the known ones.
    pub fn from_name(name: &str) -> Result<Self, ImpedanceError> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| ImpedanceError::UnknownPreset { name: name.into() })
    }

    /// `phi_t` of Table III, deg.
    #[must_use]
    pub fn phi_t_deg(self) -> f64 {
        match self {
            Preset::TofServoing => 30.0,
            _ => 90.0,
        }
    }

    /// `phi_t` of Table III, rad (`pi / 2` or `pi / 6`, the same constants the vehicle uses).
    #[must_use]
    pub fn phi_t_rad(self) -> f64 {
        match self {
            Preset::TofServoing => core::f64::consts::FRAC_PI_6,
            _ => core::f64::consts::FRAC_PI_2,
        }
    }

    /// `[m_x*, m_y*, m_z*, I_xx*, I_yy*, I_zz*]` of Table III.
    #[must_use]
    pub fn multipliers(self) -> [f64; 6] {
        match self {
            Preset::RopePull1 => [0.25, 0.25, 1.0, 1.0, 1.0, 1.0],
            Preset::RopePull2 => [0.1, 0.1, 1.0, 1.0, 1.0, 1.0],
            Preset::RopePull3 => [5.0, 5.0, 1.0, 1.0, 1.0, 1.0],
            Preset::RopePull4 => [5.0, 5.0, 5.0, 5.0, 5.0, 0.25],
            Preset::RopePull5 => [5.0, 5.0, 5.0, 5.0, 5.0, 5.0],
            Preset::PushAndSlide | Preset::ContactNdt | Preset::ForceEval1 => {
                [5.0, 5.0, 0.25, 5.0, 5.0, 5.0]
            }
            Preset::TofServoing => [5.0, 5.0, 0.5, 5.0, 5.0, 5.0],
            Preset::ForceEval2 => [5.0, 5.0, 2.0, 5.0, 5.0, 5.0],
        }
    }

    /// The frame the multipliers are read in (see the module docs).
    #[must_use]
    pub fn frame(self) -> MultiplierFrame {
        match self {
            Preset::RopePull1
            | Preset::RopePull2
            | Preset::RopePull3
            | Preset::RopePull4
            | Preset::RopePull5 => MultiplierFrame::Body,
            _ => MultiplierFrame::Tool,
        }
    }

    /// The full configuration: Table III's row with the default gains and estimator.
    #[must_use]
    pub fn config(self) -> ImpedanceConfig {
        let m = self.multipliers();
        ImpedanceConfig {
            phi_t_rad: self.phi_t_rad(),
            multiplier_frame: self.frame(),
            mass_multipliers: [m[0], m[1], m[2]],
            inertia_multipliers: [m[3], m[4], m[5]],
            gains: GainConfig::default(),
            attitude_error: AttitudeErrorKind::default(),
            estimator: EstimatorConfig::default(),
        }
    }
}

impl FromStr for Preset {
    type Err = ImpedanceError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s)
    }
}

impl core::fmt::Display for Preset {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}
