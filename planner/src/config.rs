//! Planner settings, loadable from TOML. Every struct has the paper's value (or a named
//! assumption) as its default and rejects unknown keys, so a typo in a file is an error.

use crate::PlannerError;
use serde::{Deserialize, Serialize};

/// The default settings as a commented TOML file (`planner/planner.toml`): a starting point to
/// copy. It equals [`PlannerConfig::default`].
pub const DEFAULT_PLANNER_TOML: &str = include_str!("../planner.toml");

/// All planner settings.
///
/// ```
/// use omav_planner::PlannerConfig;
/// let cfg = PlannerConfig::from_toml_str("[target]\ndepth_m = 0.05\n").unwrap();
/// assert_eq!(cfg.target.depth_m, 0.05);
/// assert_eq!(cfg.slide.speed_m_s, 0.17); // the paper's value, kept by default
/// assert!(PlannerConfig::from_toml_str("[target]\ndepht_m = 0.05\n").is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// Where the tool goes relative to the estimated surface.
    pub target: TargetConfig,
    /// Which perception estimates are accepted, and when an estimate is "stable".
    pub estimate: EstimateGate,
    /// Bounds of the tool-tip translation set point.
    pub translation: TranslationLimits,
    /// Bounds of the attitude set point.
    pub rotation: RotationLimits,
    /// Sliding along the surface (paper, section IV-E).
    pub slide: SlideConfig,
    /// Phase transition conditions.
    pub phases: PhaseConfig,
    /// Abort conditions.
    pub abort: AbortConfig,
    /// Coverage of a surface patch.
    pub coverage: CoverageConfig,
}

/// Placement of the target relative to the surface estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// Depth of the contact set point behind the surface along the normal, m (paper: 0.10).
    pub depth_m: f64,
    /// Distance of the align set point in front of the surface along the normal, m.
    pub standoff_m: f64,
    /// Tool-axis angle from the vertical (rad) below which the heading is taken entirely from
    /// the previous heading projected onto the surface plane.
    pub vertical_blend_start_rad: f64,
    /// Tool-axis angle from the vertical (rad) above which the heading is set entirely by
    /// "`y_b` horizontal"; between the two angles the headings are blended smoothly.
    pub vertical_blend_end_rad: f64,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            depth_m: 0.10,
            // Assumption: 0.3 m keeps the tip clear of the surface while the attitude settles.
            standoff_m: 0.3,
            vertical_blend_start_rad: 5f64.to_radians(),
            vertical_blend_end_rad: 20f64.to_radians(),
        }
    }
}

/// Quality gate on perception estimates and the "stable estimate" rule of the approach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimateGate {
    /// Fewest points the fit must have used.
    pub min_points: usize,
    /// Largest RMS plane residual, m.
    pub max_rms_residual_m: f64,
    /// Largest surface variation (0 plane, 1/3 isotropic).
    pub max_curvature: f64,
    /// Shortest accepted distance of the contact point along the tool axis, m.
    pub min_distance_m: f64,
    /// Longest accepted distance of the contact point along the tool axis, m.
    pub max_distance_m: f64,
    /// Consecutive valid estimates whose normals agree that end the approach (`N`).
    pub agreement_count: u32,
    /// Largest angle between consecutive world-frame normals that still "agree", rad.
    pub normal_agreement_rad: f64,
    /// Largest jump of the contact point's signed distance from the previous plane that
    /// still "agrees", m.
    pub distance_agreement_m: f64,
}

impl Default for EstimateGate {
    fn default() -> Self {
        Self {
            min_points: 30,
            max_rms_residual_m: 0.02,
            max_curvature: 0.05,
            min_distance_m: 0.0,
            max_distance_m: 4.0,
            // Assumption: 3 frames at 5 Hz = 0.6 s of agreement.
            agreement_count: 3,
            normal_agreement_rad: 5f64.to_radians(),
            distance_agreement_m: 0.05,
        }
    }
}

/// Bounds of the tool-tip translation (world frame, Euclidean norms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TranslationLimits {
    /// Speed bound, m/s.
    pub velocity_max_m_s: f64,
    /// Acceleration bound, m/s^2.
    pub acceleration_max_m_s2: f64,
    /// Jerk bound, m/s^3.
    pub jerk_max_m_s3: f64,
}

impl Default for TranslationLimits {
    fn default() -> Self {
        // Assumption: gentle indoor inspection motion.
        Self {
            velocity_max_m_s: 0.5,
            acceleration_max_m_s2: 1.0,
            jerk_max_m_s3: 5.0,
        }
    }
}

/// Bounds of the attitude set point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RotationLimits {
    /// Angular rate bound, rad/s (rigorous: `|w| <= |phi'|`).
    pub rate_max_rad_s: f64,
    /// Bound on the second derivative of the rotation vector, rad/s^2 (the angular
    /// acceleration on a geodesic; see the crate docs).
    pub acceleration_max_rad_s2: f64,
    /// Bound on the third derivative of the rotation vector, rad/s^3.
    pub jerk_max_rad_s3: f64,
}

impl Default for RotationLimits {
    fn default() -> Self {
        Self {
            rate_max_rad_s: 0.8,
            acceleration_max_rad_s2: 2.0,
            jerk_max_rad_s3: 10.0,
        }
    }
}

/// The frame in which [`SlideConfig::direction`] is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlideFrame {
    /// The target tool frame (paper, fig. 4: `-x_t`).
    #[default]
    Tool,
    /// The world frame.
    World,
}

/// Sliding on the surface: pure pursuit of a set point moving tangent to the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlideConfig {
    /// Commanded speed along the surface, m/s (paper: 0.17).
    pub speed_m_s: f64,
    /// Distance to travel along the surface before leaving, m (paper: 0.53).
    pub distance_m: f64,
    /// Commanded direction, projected onto the estimated tangent plane at each replan.
    pub direction: [f64; 3],
    /// Frame of `direction`.
    pub frame: SlideFrame,
    /// Shortest pursuit segment: each replan joins the carrot's line within at least this, s.
    pub horizon_s: f64,
    /// Predict the turning of the surface normal from consecutive estimates and let the
    /// attitude goal turn at that rate between estimates (removes the attitude lag on curved
    /// surfaces; amplifies normal noise by about `gain / period`).
    pub attitude_rate_feedforward: bool,
    /// Exponential filter gain (0, 1] of that rate estimate per estimate.
    pub rate_filter_gain: f64,
}

impl Default for SlideConfig {
    fn default() -> Self {
        Self {
            speed_m_s: 0.17,
            distance_m: 0.53,
            direction: [-1.0, 0.0, 0.0],
            frame: SlideFrame::Tool,
            // Two perception periods at 5 Hz.
            horizon_s: 0.4,
            attitude_rate_feedforward: true,
            rate_filter_gain: 0.5,
        }
    }
}

/// What to do once the contact set point has been reached and held for the dwell time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterContact {
    /// Slide along the surface ([`SlideConfig`]), then leave.
    #[default]
    Slide,
    /// Leave right after the dwell (a point measurement).
    Touch,
    /// Stay in contact.
    Hold,
}

/// Phase transition conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhaseConfig {
    /// Align ends when the tool-tip state is this close to the set point, m.
    pub align_position_tolerance_m: f64,
    /// ... and the attitude state this close, rad.
    pub align_attitude_tolerance_rad: f64,
    /// Time the contact set point is held before the next phase, s.
    pub contact_dwell_s: f64,
    /// What follows contact.
    pub after_contact: AfterContact,
    /// Distance in front of the surface that the leave phase retreats to, m.
    pub leave_distance_m: f64,
    /// Approach keeping the current attitude instead of levelling (the paper levels; keeping
    /// suits a start already facing a ceiling).
    pub approach_keep_attitude: bool,
}

impl Default for PhaseConfig {
    fn default() -> Self {
        Self {
            align_position_tolerance_m: 0.05,
            align_attitude_tolerance_rad: 5f64.to_radians(),
            contact_dwell_s: 1.0,
            after_contact: AfterContact::Slide,
            leave_distance_m: 0.4,
            approach_keep_attitude: false,
        }
    }
}

/// Abort conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AbortConfig {
    /// Longest time without a valid estimate in align, contact or slide, s (5 frames at 5 Hz).
    pub estimate_timeout_s: f64,
    /// Largest accepted estimated external force magnitude, N.
    pub force_limit_n: f64,
    /// Largest accepted distance between the body position set point and the state, m (must
    /// exceed the contact depth: in contact the set point lies that far behind the surface).
    pub tracking_position_limit_m: f64,
    /// Largest accepted attitude error between set point and state, rad.
    pub tracking_attitude_limit_rad: f64,
}

impl Default for AbortConfig {
    fn default() -> Self {
        Self {
            estimate_timeout_s: 1.0,
            // Assumption: about half the vehicle's weight (46.6 N).
            force_limit_n: 25.0,
            tracking_position_limit_m: 0.35,
            tracking_attitude_limit_rad: 0.6,
        }
    }
}

/// How a patch is covered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoverageMode {
    /// Contact and leave at every raster point.
    #[default]
    Touch,
    /// One slide per raster row.
    SlideRows,
}

/// Coverage of a rectangular patch of the surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoverageConfig {
    /// Patch extent along the row direction, m.
    pub width_m: f64,
    /// Patch extent across the rows, m.
    pub height_m: f64,
    /// Raster spacing, m (5 cm for NDT).
    pub spacing_m: f64,
    /// Touch every point or slide every row.
    pub mode: CoverageMode,
    /// Capacity of the raster (memory is sized once).
    pub max_points: usize,
}

impl Default for CoverageConfig {
    fn default() -> Self {
        Self {
            width_m: 0.2,
            height_m: 0.1,
            spacing_m: 0.05,
            mode: CoverageMode::Touch,
            max_points: 1024,
        }
    }
}

fn finite(field: &'static str, v: f64) -> Result<(), PlannerError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(PlannerError::NonFinite { field })
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), PlannerError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(PlannerError::NotPositive { field, value: v })
    }
}

fn range(field: &'static str, v: f64, min: f64, max: f64) -> Result<(), PlannerError> {
    finite(field, v)?;
    if (min..=max).contains(&v) {
        Ok(())
    } else {
        Err(PlannerError::OutOfRange {
            field,
            value: v,
            min,
            max,
        })
    }
}

impl PlannerConfig {
    /// Parses and validates a TOML text; missing keys keep their defaults.
    ///
    /// # Errors
    /// [`PlannerError::Toml`] for a syntax error or an unknown key, otherwise the first error
    /// of [`PlannerConfig::validate`].
    pub fn from_toml_str(text: &str) -> Result<Self, PlannerError> {
        let cfg: Self = toml::from_str(text).map_err(|e| PlannerError::Toml(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration as TOML text.
    ///
    /// # Errors
    /// [`PlannerError::Toml`] if serialization fails (it does not for finite values).
    pub fn to_toml_string(&self) -> Result<String, PlannerError> {
        toml::to_string(self).map_err(|e| PlannerError::Toml(e.to_string()))
    }

    /// Checks every value.
    ///
    /// # Errors
    /// The first bad field, by name.
    pub fn validate(&self) -> Result<(), PlannerError> {
        use core::f64::consts::FRAC_PI_2;
        let t = &self.target;
        range("target.depth_m", t.depth_m, 0.0, 1.0)?;
        range("target.standoff_m", t.standoff_m, 0.0, 5.0)?;
        range(
            "target.vertical_blend_start_rad",
            t.vertical_blend_start_rad,
            0.0,
            FRAC_PI_2,
        )?;
        range(
            "target.vertical_blend_end_rad",
            t.vertical_blend_end_rad,
            0.0,
            FRAC_PI_2,
        )?;
        if t.vertical_blend_end_rad <= t.vertical_blend_start_rad {
            return Err(PlannerError::Inconsistent {
                message: "target.vertical_blend_end_rad must exceed vertical_blend_start_rad",
            });
        }
        let g = &self.estimate;
        range(
            "estimate.max_rms_residual_m",
            g.max_rms_residual_m,
            0.0,
            1.0,
        )?;
        range("estimate.max_curvature", g.max_curvature, 0.0, 1.0)?;
        range("estimate.min_distance_m", g.min_distance_m, 0.0, 100.0)?;
        range("estimate.max_distance_m", g.max_distance_m, 0.0, 100.0)?;
        if g.max_distance_m <= g.min_distance_m {
            return Err(PlannerError::Inconsistent {
                message: "estimate.max_distance_m must exceed estimate.min_distance_m",
            });
        }
        if g.agreement_count == 0 {
            return Err(PlannerError::NotPositive {
                field: "estimate.agreement_count",
                value: 0.0,
            });
        }
        range(
            "estimate.normal_agreement_rad",
            g.normal_agreement_rad,
            0.0,
            core::f64::consts::PI,
        )?;
        positive("estimate.distance_agreement_m", g.distance_agreement_m)?;
        let l = &self.translation;
        positive("translation.velocity_max_m_s", l.velocity_max_m_s)?;
        positive("translation.acceleration_max_m_s2", l.acceleration_max_m_s2)?;
        positive("translation.jerk_max_m_s3", l.jerk_max_m_s3)?;
        let r = &self.rotation;
        positive("rotation.rate_max_rad_s", r.rate_max_rad_s)?;
        positive(
            "rotation.acceleration_max_rad_s2",
            r.acceleration_max_rad_s2,
        )?;
        positive("rotation.jerk_max_rad_s3", r.jerk_max_rad_s3)?;
        let s = &self.slide;
        positive("slide.speed_m_s", s.speed_m_s)?;
        if s.speed_m_s >= l.velocity_max_m_s {
            return Err(PlannerError::Inconsistent {
                message: "slide.speed_m_s must be below translation.velocity_max_m_s",
            });
        }
        range("slide.distance_m", s.distance_m, 0.0, 1e3)?;
        for (i, field) in [
            "slide.direction[0]",
            "slide.direction[1]",
            "slide.direction[2]",
        ]
        .into_iter()
        .enumerate()
        {
            finite(field, s.direction[i])?;
        }
        let d = s.direction;
        if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1e-12 {
            return Err(PlannerError::NotPositive {
                field: "slide.direction (norm)",
                value: 0.0,
            });
        }
        positive("slide.horizon_s", s.horizon_s)?;
        range("slide.rate_filter_gain", s.rate_filter_gain, 1e-6, 1.0)?;
        let p = &self.phases;
        positive(
            "phases.align_position_tolerance_m",
            p.align_position_tolerance_m,
        )?;
        positive(
            "phases.align_attitude_tolerance_rad",
            p.align_attitude_tolerance_rad,
        )?;
        range("phases.contact_dwell_s", p.contact_dwell_s, 0.0, 1e4)?;
        positive("phases.leave_distance_m", p.leave_distance_m)?;
        let a = &self.abort;
        positive("abort.estimate_timeout_s", a.estimate_timeout_s)?;
        positive("abort.force_limit_n", a.force_limit_n)?;
        positive(
            "abort.tracking_position_limit_m",
            a.tracking_position_limit_m,
        )?;
        positive(
            "abort.tracking_attitude_limit_rad",
            a.tracking_attitude_limit_rad,
        )?;
        if a.tracking_position_limit_m <= t.depth_m {
            return Err(PlannerError::Inconsistent {
                message: "abort.tracking_position_limit_m must exceed target.depth_m",
            });
        }
        let c = &self.coverage;
        positive("coverage.width_m", c.width_m)?;
        range("coverage.height_m", c.height_m, 0.0, 1e3)?;
        positive("coverage.spacing_m", c.spacing_m)?;
        if c.max_points == 0 {
            return Err(PlannerError::NotPositive {
                field: "coverage.max_points",
                value: 0.0,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips() {
        let c = PlannerConfig::default();
        c.validate().unwrap();
        let text = c.to_toml_string().unwrap();
        assert_eq!(PlannerConfig::from_toml_str(&text).unwrap(), c);
    }

    #[test]
    fn commented_file_equals_the_default() {
        let c = PlannerConfig::from_toml_str(DEFAULT_PLANNER_TOML).unwrap();
        assert_eq!(c, PlannerConfig::default());
    }

    #[test]
    fn errors_name_the_field() {
        let e = PlannerConfig::from_toml_str("[translation]\nvelocity_max_m_s = -1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("translation.velocity_max_m_s"), "{e}");
        let e = PlannerConfig::from_toml_str("[slide]\nspeed_m_s = 2.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("slide.speed_m_s"), "{e}");
        let e = PlannerConfig::from_toml_str("[abort]\nforce_limit = 3.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("force_limit"), "{e}");
        let e = PlannerConfig::from_toml_str("[slide]\nframe = \"camera\"\n").unwrap_err();
        assert!(matches!(e, PlannerError::Toml(_)));
    }
}
