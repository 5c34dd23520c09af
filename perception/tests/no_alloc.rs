//! After warm-up, a fit (plain or robust, full scan or organized fast path) and a filter
//! update make no heap allocation: a counting global allocator proves it.

use omav_perception::synthetic::{PlaneScene, plane_frame};
use omav_perception::{
    Axis, FilterConfig, Method, PinholeIntrinsics, PlaneFitConfig, PlaneFitter, SurfaceFilter,
};
use omav_test_support::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn fits_and_filter_updates_do_not_allocate_after_warm_up() {
    let k = PinholeIntrinsics::default();
    let frames: Vec<_> = (0..8u64)
        .map(|s| {
            let scene = PlaneScene {
                flying_fraction: 0.03,
                ..PlaneScene::default()
            };
            plane_frame::<f32>(&k, &scene, s)
        })
        .collect();
    let axis = Axis::optical();
    let cfg = PlaneFitConfig {
        distance_min_m: 0.3,
        ..PlaneFitConfig::default()
    };
    let mut plain = PlaneFitter::new(cfg).unwrap();
    let mut robust = PlaneFitter::new(PlaneFitConfig {
        method: Method::Robust,
        ..cfg
    })
    .unwrap();
    let mut filter = SurfaceFilter::new(FilterConfig::default()).unwrap();
    let mut run = |t0: f64| {
        let mut n = 0usize;
        for (i, f) in frames.iter().enumerate() {
            for intr in [None, Some(&k)] {
                n += plain
                    .fit(f, &axis, intr)
                    .map(|r| r.surface.points_used)
                    .unwrap_or(0);
                let r = robust.fit(f, &axis, intr).ok();
                n += r.map(|r| r.surface.points_used).unwrap_or(0);
                filter.update(
                    t0 + 0.1 * i as f64 + if intr.is_some() { 0.05 } else { 0.0 },
                    r.as_ref().map(|r| &r.surface),
                );
            }
        }
        n
    };
    let warm = run(0.0);
    let mut hot = 0;
    let allocations = count_allocations(|| hot = run(10.0));
    assert_eq!(warm, hot);
    assert!(hot > 0);
    assert_eq!(allocations, 0, "heap allocations after warm-up");
}
