//! Coverage of a surface patch (the paper's future work): a raster of measurement points on
//! the tangent plane of a seed estimate, visited by contact-and-leave at each point or by one
//! slide per row (boustrophedon order), eq. (C1).

use crate::PlannerError;
use crate::config::{CoverageConfig, CoverageMode, PlannerConfig, TargetConfig};
use crate::planner::{Planner, PlannerInput, SetPoint};
use crate::synthetic::ExactSurface;
use crate::target::{SurfaceInWorld, VehicleState, tool_attitude};
use nalgebra::Vector3;
use omav_model::Vehicle;

/// One item of a coverage run: a point to touch (`start == end`) or a row to slide.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoverageItem {
    /// Where contact is made, on the seed plane, m.
    pub start_w_m: Vector3<f64>,
    /// Where the slide ends (equal to `start_w_m` for a touch), m.
    pub end_w_m: Vector3<f64>,
}

/// A raster over a rectangular patch of the seed plane.
#[derive(Debug, Clone, PartialEq)]
pub struct CoveragePlan {
    seed: SurfaceInWorld,
    row_axis_w: Vector3<f64>,
    column_axis_w: Vector3<f64>,
    mode: CoverageMode,
    items: Vec<CoverageItem>,
}

impl CoveragePlan {
    /// The raster centred on `seed.point_w_m`: rows along the target's `y_t` (horizontal on
    /// a wall) for the heading `heading_y`, stacked along `n x y_t`, `spacing_m` apart.
    ///
    /// ```
    /// use nalgebra::Vector3;
    /// use omav_planner::{CoverageConfig, CoverageMode, CoveragePlan, SurfaceInWorld, TargetConfig};
    /// let wall = SurfaceInWorld { point_w_m: Vector3::new(2.0, 0.0, 1.5), normal_w: -Vector3::x() };
    /// let cfg = CoverageConfig { width_m: 0.2, height_m: 0.1, spacing_m: 0.05, ..Default::default() };
    /// let plan = CoveragePlan::new(&wall, &Vector3::y(), &cfg, &TargetConfig::default()).unwrap();
    /// assert_eq!(plan.items().len(), 5 * 3);
    /// let rows = CoveragePlan::new(&wall, &Vector3::y(),
    ///     &CoverageConfig { mode: CoverageMode::SlideRows, ..cfg }, &TargetConfig::default()).unwrap();
    /// assert_eq!(rows.items().len(), 3);
    /// assert!(((rows.items()[0].end_w_m - rows.items()[0].start_w_m).norm() - 0.2).abs() < 1e-12);
    /// ```
    ///
    /// # Errors
    /// [`PlannerError::TooManyCoveragePoints`] above `cfg.max_points`; a bad field of `cfg`.
    pub fn new(
        seed: &SurfaceInWorld,
        heading_y: &Vector3<f64>,
        cfg: &CoverageConfig,
        target: &TargetConfig,
    ) -> Result<Self, PlannerError> {
        let probe = PlannerConfig {
            coverage: *cfg,
            target: *target,
            ..PlannerConfig::default()
        };
        probe.validate()?;
        let r_wt = tool_attitude(&(-seed.normal_w), heading_y, target);
        let a = r_wt.column(1).into_owned();
        let b = seed.normal_w.cross(&a);
        let cols = (cfg.width_m / cfg.spacing_m + 1e-9).floor() as usize + 1;
        let rows = (cfg.height_m / cfg.spacing_m + 1e-9).floor() as usize + 1;
        let needed = match cfg.mode {
            CoverageMode::Touch => cols.saturating_mul(rows),
            CoverageMode::SlideRows => rows,
        };
        if needed > cfg.max_points {
            return Err(PlannerError::TooManyCoveragePoints {
                needed,
                max: cfg.max_points,
            });
        }
        let at = |i: usize, j: usize| {
            seed.point_w_m
                + a * (i as f64 * cfg.spacing_m - 0.5 * (cols - 1) as f64 * cfg.spacing_m)
                + b * (j as f64 * cfg.spacing_m - 0.5 * (rows - 1) as f64 * cfg.spacing_m)
        };
        let mut items = Vec::with_capacity(needed);
        for j in 0..rows {
            let forward = j.is_multiple_of(2);
            match cfg.mode {
                CoverageMode::Touch => {
                    for k in 0..cols {
                        let i = if forward { k } else { cols - 1 - k };
                        let p = at(i, j);
                        items.push(CoverageItem {
                            start_w_m: p,
                            end_w_m: p,
                        });
                    }
                }
                CoverageMode::SlideRows => {
                    let (s, e) = if forward {
                        (0, cols - 1)
                    } else {
                        (cols - 1, 0)
                    };
                    items.push(CoverageItem {
                        start_w_m: at(s, j),
                        end_w_m: at(e, j),
                    });
                }
            }
        }
        Ok(Self {
            seed: *seed,
            row_axis_w: a,
            column_axis_w: b,
            mode: cfg.mode,
            items,
        })
    }

    /// The items in visiting order.
    #[must_use]
    pub fn items(&self) -> &[CoverageItem] {
        &self.items
    }

    /// The seed plane.
    #[must_use]
    pub fn seed(&self) -> &SurfaceInWorld {
        &self.seed
    }

    /// Touch or slide rows.
    #[must_use]
    pub fn mode(&self) -> CoverageMode {
        self.mode
    }

    /// Unit direction of the rows (world).
    #[must_use]
    pub fn row_axis_w(&self) -> &Vector3<f64> {
        &self.row_axis_w
    }

    /// Unit direction across the rows (world).
    #[must_use]
    pub fn column_axis_w(&self) -> &Vector3<f64> {
        &self.column_axis_w
    }
}

/// Settings of [`preview`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewSettings {
    /// Control period, s.
    pub dt_s: f64,
    /// Perception period, s.
    pub estimate_period_s: f64,
    /// Stop after this long even if the run has not finished, s.
    pub max_duration_s: f64,
}

impl Default for PreviewSettings {
    fn default() -> Self {
        Self {
            dt_s: 0.004,
            estimate_period_s: 0.2,
            max_duration_s: 600.0,
        }
    }
}

/// The set-point sequence of a coverage run on a known surface, with the contact intervals
/// marked (`SetPoint::in_contact`): the planner is run in closed loop with a vehicle that
/// follows the body set point exactly, except that the tool cannot enter the surface (it
/// stops on it along `z_t`), and with exact estimates at the perception rate. The run starts
/// from `start` (which should face the patch) and ends when the planner holds.
///
/// # Errors
/// A bad configuration, as [`Planner::new`].
pub fn preview(
    cfg: &PlannerConfig,
    vehicle: &Vehicle,
    plan: &CoveragePlan,
    surface: &ExactSurface,
    start: &VehicleState,
    settings: &PreviewSettings,
) -> Result<Vec<SetPoint>, PlannerError> {
    let mut planner = Planner::new(cfg.clone(), vehicle, start, 0.0)?;
    let frames = *planner.frames();
    planner.start_coverage(plan.clone());
    let steps = (settings.max_duration_s / settings.dt_s).ceil() as usize;
    let every = (settings.estimate_period_s / settings.dt_s)
        .round()
        .max(1.0) as usize;
    let mut out = Vec::with_capacity(steps.min(1 << 20));
    let mut state = *start;
    for k in 0..=steps {
        let estimate = if k.is_multiple_of(every) {
            surface.estimate(&frames, &state)
        } else {
            None
        };
        let sp = planner.update(&PlannerInput {
            time_s: k as f64 * settings.dt_s,
            state,
            estimate,
            estimate_state: None,
            external_force_w_n: Vector3::zeros(),
        })?;
        state = blocked_state(&sp, surface);
        let finished = k > 0 && sp.coverage_index.is_none();
        out.push(sp);
        if finished {
            break;
        }
    }
    Ok(out)
}

/// The body pose of `sp`, pulled back along `z_t` so that the tool tip does not pass
/// `surface` (a rigid surface with a perfectly tracking vehicle).
#[must_use]
pub fn blocked_state(sp: &SetPoint, surface: &ExactSurface) -> VehicleState {
    let z_t = sp.tool.rotation_w.column(2).into_owned();
    let tip = sp.tool.position_w_m;
    let mut body = sp.body.position_w_m;
    if surface.signed_distance_m(&tip) < 0.0
        && let Some((hit, _)) = surface.intersect(&body, &z_t)
    {
        body += hit - tip;
    }
    VehicleState {
        position_w_m: body,
        rotation_wb: sp.body.rotation_w,
    }
}
