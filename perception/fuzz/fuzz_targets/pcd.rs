//! The PCD reader on arbitrary bytes: it may return an error, never panic, and never hold
//! more points than the bytes can encode; whatever it reads goes through both estimators.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = omav_perception::read_pcd::<f32>(data) {
        assert!(c.len() <= data.len().saturating_mul(8));
        assert_eq!(c.len(), c.width() * c.height());
        for method in [
            omav_perception::Method::LeastSquares,
            omav_perception::Method::Robust,
        ] {
            let cfg = omav_perception::PlaneFitConfig {
                method,
                min_points: 3,
                ..Default::default()
            };
            if let Ok(mut f) = omav_perception::PlaneFitter::new(cfg) {
                if let Ok(fit) = f.fit(&c, &omav_perception::Axis::optical(), None) {
                    assert!(fit.surface.normal.iter().all(|v| v.is_finite()));
                }
            }
        }
    }
    let _ = omav_perception::read_cloud::<f64>(data);
});
