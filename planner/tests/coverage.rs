//! Coverage of a patch (eq. (C1)): the raster has the configured spacing on the surface, and
//! a run visits every item in order with the contact intervals marked: one contact interval
//! per point (touch) or per row (slide rows), each at the right place on the surface.

use nalgebra::Vector3;
use omav_model::Vehicle;
use omav_planner::coverage::{PreviewSettings, preview};
use omav_planner::{
    CoverageConfig, CoverageMode, CoveragePlan, ExactSurface, PlannerConfig, PlannerError,
    SetPoint, SurfaceInWorld, VehicleState,
};

fn wall_seed() -> (ExactSurface, SurfaceInWorld) {
    let n = -Vector3::x();
    let p = Vector3::new(1.5, 0.0, 1.0);
    (
        ExactSurface::Plane {
            point_w_m: p,
            normal_w: n,
        },
        SurfaceInWorld {
            point_w_m: p,
            normal_w: n,
        },
    )
}

/// Contact intervals: (first, last) set point of each run of `in_contact`.
fn intervals(sps: &[SetPoint]) -> Vec<(SetPoint, SetPoint)> {
    let mut out = vec![];
    let mut open: Option<SetPoint> = None;
    let mut prev: Option<SetPoint> = None;
    for sp in sps {
        match (open, sp.in_contact) {
            (None, true) => open = Some(*sp),
            (Some(first), false) => {
                out.push((first, prev.unwrap()));
                open = None;
            }
            _ => {}
        }
        prev = Some(*sp);
    }
    out
}

fn start() -> VehicleState {
    // Level, tool tip 0.3 m in front of the patch centre.
    VehicleState::level_at(Vector3::new(0.6, 0.0, 1.0))
}

#[test]
fn raster_spacing_and_order() {
    let (_, seed) = wall_seed();
    let cfg = CoverageConfig {
        width_m: 0.2,
        height_m: 0.1,
        spacing_m: 0.05,
        ..CoverageConfig::default()
    };
    let plan = CoveragePlan::new(&seed, &Vector3::y(), &cfg, &Default::default()).unwrap();
    let items = plan.items();
    assert_eq!(items.len(), 15);
    for w in items.windows(2) {
        // Boustrophedon: consecutive points are neighbours on the raster.
        let d = (w[1].start_w_m - w[0].start_w_m).norm();
        assert!((d - 0.05).abs() < 1e-12, "{d}");
    }
    for it in items {
        assert!(seed.signed_distance_m(&it.start_w_m).abs() < 1e-12);
    }
    // Rows are horizontal on a wall.
    assert!((items[1].start_w_m - items[0].start_w_m).z.abs() < 1e-12);
    let too_many = CoverageConfig {
        max_points: 10,
        ..cfg
    };
    assert!(matches!(
        CoveragePlan::new(&seed, &Vector3::y(), &too_many, &Default::default()),
        Err(PlannerError::TooManyCoveragePoints {
            needed: 15,
            max: 10
        })
    ));
}

#[test]
fn touch_run_marks_one_contact_per_point() {
    let (surface, seed) = wall_seed();
    let cfg = PlannerConfig::default();
    let ccfg = CoverageConfig {
        width_m: 0.1,
        height_m: 0.05,
        spacing_m: 0.05,
        mode: CoverageMode::Touch,
        ..CoverageConfig::default()
    };
    let plan = CoveragePlan::new(&seed, &Vector3::y(), &ccfg, &cfg.target).unwrap();
    let sps = preview(
        &cfg,
        &Vehicle::bodie2019(),
        &plan,
        &surface,
        &start(),
        &PreviewSettings::default(),
    )
    .unwrap();
    let last = sps.last().unwrap();
    assert!(last.coverage_index.is_none() && last.abort.is_none());
    let iv = intervals(&sps);
    assert_eq!(iv.len(), plan.items().len());
    for (k, (first, end)) in iv.iter().enumerate() {
        assert_eq!(first.coverage_index, Some(k));
        // At the end of the interval the tip is 0.10 m behind the wall, on the raster point's
        // normal line.
        let tip = end.tool.position_w_m;
        let on_wall = seed.project(&tip);
        assert!((seed.signed_distance_m(&tip) + cfg.target.depth_m).abs() < 1e-3);
        assert!(
            (on_wall - plan.items()[k].start_w_m).norm() < 1e-3,
            "point {k}: {on_wall:?}"
        );
    }
}

#[test]
fn slide_rows_run_marks_one_contact_per_row() {
    let (surface, seed) = wall_seed();
    let cfg = PlannerConfig::default();
    let ccfg = CoverageConfig {
        width_m: 0.2,
        height_m: 0.1,
        spacing_m: 0.05,
        mode: CoverageMode::SlideRows,
        ..CoverageConfig::default()
    };
    let plan = CoveragePlan::new(&seed, &Vector3::y(), &ccfg, &cfg.target).unwrap();
    let sps = preview(
        &cfg,
        &Vehicle::bodie2019(),
        &plan,
        &surface,
        &start(),
        &PreviewSettings::default(),
    )
    .unwrap();
    let iv = intervals(&sps);
    assert_eq!(iv.len(), 3);
    for (k, (first, end)) in iv.iter().enumerate() {
        assert_eq!(first.coverage_index, Some(k));
        let item = plan.items()[k];
        // The slide ran along the row: it ends past the row's end along the row direction, by
        // less than the braking distance, and stays on the row's line.
        let row = (item.end_w_m - item.start_w_m).normalize();
        let end_on_wall = seed.project(&end.tool.position_w_m);
        let along = (end_on_wall - item.start_w_m).dot(&row);
        let across = (end_on_wall - item.start_w_m - row * along).norm();
        assert!(along > 0.2 - 1e-3 && along < 0.25, "row {k}: along {along}");
        assert!(across < 1e-3, "row {k}: across {across}");
    }
}
