//! Why robust mode exists, and that it works: flying pixels and multipath returns at wrong
//! depths along the selection cylinder (2-4% of the selection) tip the plain least-squares
//! plane over; the robust estimator (depth gate around the median, trimmed refits) stays
//! within 1 deg of the true plane, and on clean frames it is as accurate as least squares.

use nalgebra::Vector3;
use omav_perception::synthetic::SplitMix64;
use omav_perception::{Axis, Method, PlaneFitConfig, PlaneFitter, PointCloud};

fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// A tilted plane patch in the cylinder around the optical axis at `dist`, 3 mm noise along
/// the view rays, and `junk` outliers at uniform depths 0.1..4 m inside the cylinder.
fn frame(
    rng: &mut SplitMix64,
    tilt: f64,
    dist: f64,
    count: usize,
    junk: f64,
) -> (Vec<[f64; 3]>, Vector3<f64>) {
    let az = rng.range(0.0, std::f64::consts::TAU);
    let n = Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), -tilt.cos());
    let r = 0.06;
    let pts = (0..count)
        .map(|_| {
            let rho = r * rng.uniform().sqrt();
            let phi = rng.range(0.0, std::f64::consts::TAU);
            let (x, y) = (rho * phi.cos(), rho * phi.sin());
            if rng.uniform() < junk {
                return [x, y, rng.range(0.1, 4.0)];
            }
            // On the plane n . (p - dist z) = 0 along the pixel ray through (x, y).
            let z = dist + (-(n.x * x + n.y * y) / n.z);
            let ray = Vector3::new(x, y, z);
            let p = ray + ray.normalize() * (0.003 * rng.normal());
            [p.x, p.y, p.z]
        })
        .collect();
    (pts, n)
}

fn fitter(method: Method) -> PlaneFitter {
    PlaneFitter::new(PlaneFitConfig {
        method,
        ..PlaneFitConfig::default()
    })
    .unwrap()
}

#[test]
fn flying_pixels_tip_least_squares_over_but_not_the_robust_fit() {
    let mut rng = SplitMix64::new(2024);
    let mut plain = fitter(Method::LeastSquares);
    let mut robust = fitter(Method::Robust);
    let (mut worst_robust, mut best_plain, mut sum_plain) = (0.0f64, f64::MAX, 0.0);
    let trials = 100;
    for k in 0..trials {
        let junk = 0.02 + 0.02 * (k as f64 / (trials - 1) as f64);
        let tilt = rng.range(0.0, 50f64.to_radians());
        let dist = rng.range(0.3, 1.5);
        let (pts, n) = frame(&mut rng, tilt, dist, 3000, junk);
        let cloud = PointCloud::unorganized(pts);
        let p = plain.fit(&cloud, &Axis::optical(), None).unwrap();
        let r = robust.fit(&cloud, &Axis::optical(), None).unwrap();
        let (ep, er) = (angle(&p.surface.normal, &n), angle(&r.surface.normal, &n));
        worst_robust = worst_robust.max(er);
        best_plain = best_plain.min(ep);
        sum_plain += ep;
        assert!(r.surface.normal.dot(&Vector3::z()) <= 0.0);
        // The robust contact point lies on the plane (within noise).
        assert!(r.surface.rms_residual_m < 0.005);
    }
    // Plain least squares fails on every frame; robust never leaves 1 deg.
    assert!(
        best_plain > 10f64.to_radians(),
        "plain best {:.1} deg",
        best_plain.to_degrees()
    );
    assert!(
        worst_robust < 1f64.to_radians(),
        "robust worst {:.3} deg",
        worst_robust.to_degrees()
    );
    let mean_plain = sum_plain / trials as f64;
    #[allow(clippy::print_stderr)]
    {
        eprintln!(
            "2-4% flying pixels, {trials} frames: plain LS best {:.1} deg, mean {:.1} deg; robust worst {:.3} deg",
            best_plain.to_degrees(),
            mean_plain.to_degrees(),
            worst_robust.to_degrees()
        );
    }
    assert!(
        mean_plain > 45f64.to_radians(),
        "plain mean {:.1} deg",
        mean_plain.to_degrees()
    );
}

#[test]
fn a_multipath_cluster_near_the_surface_is_trimmed() {
    // 4% of the returns 8 cm behind the surface (a multipath ghost), inside the depth gate.
    let mut rng = SplitMix64::new(9);
    let mut robust = fitter(Method::Robust);
    let mut plain = fitter(Method::LeastSquares);
    let (mut worst, mut worst_plain) = (0.0f64, 0.0f64);
    for _ in 0..50 {
        let tilt = rng.range(0.0, 0.6);
        let (mut pts, n) = frame(&mut rng, tilt, 0.6, 3000, 0.0);
        for p in pts.iter_mut().step_by(25) {
            if p[0] > 0.0 {
                p[2] += 0.08;
            }
        }
        let cloud = PointCloud::unorganized(pts);
        worst = worst.max(angle(
            &robust
                .fit(&cloud, &Axis::optical(), None)
                .unwrap()
                .surface
                .normal,
            &n,
        ));
        worst_plain = worst_plain.max(angle(
            &plain
                .fit(&cloud, &Axis::optical(), None)
                .unwrap()
                .surface
                .normal,
            &n,
        ));
    }
    assert!(
        worst < 1f64.to_radians(),
        "robust worst {:.3} deg",
        worst.to_degrees()
    );
    assert!(worst_plain > worst, "plain {worst_plain} robust {worst}");
}

#[test]
fn on_clean_frames_robust_is_as_accurate_as_least_squares() {
    let mut rng = SplitMix64::new(77);
    let mut plain = fitter(Method::LeastSquares);
    let mut robust = fitter(Method::Robust);
    let (mut sp, mut sr, mut dp, mut dr) = (0.0, 0.0, 0.0, 0.0);
    let trials = 300;
    for _ in 0..trials {
        let dist = rng.range(0.3, 1.5);
        let tilt = rng.range(0.0, 60f64.to_radians());
        let (pts, n) = frame(&mut rng, tilt, dist, 1500, 0.0);
        let cloud = PointCloud::unorganized(pts);
        let p = plain.fit(&cloud, &Axis::optical(), None).unwrap().surface;
        let r = robust.fit(&cloud, &Axis::optical(), None).unwrap().surface;
        sp += angle(&p.normal, &n).powi(2);
        sr += angle(&r.normal, &n).powi(2);
        dp += (p.distance_m - dist).powi(2);
        dr += (r.distance_m - dist).powi(2);
    }
    let (rms_p, rms_r) = ((sp / trials as f64).sqrt(), (sr / trials as f64).sqrt());
    #[allow(clippy::print_stderr)]
    {
        eprintln!(
            "clean frames: RMS normal error plain {:.4} deg, robust {:.4} deg",
            rms_p.to_degrees(),
            rms_r.to_degrees()
        );
    }
    // Trimming the Gaussian tails beyond 3 sigma costs well under 5% of accuracy.
    assert!(rms_r < 1.05 * rms_p, "robust {rms_r} vs plain {rms_p} rad");
    assert!(
        dr.sqrt() < 1.05 * dp.sqrt() + 1e-5,
        "distance robust {dr} vs plain {dp}"
    );
}

#[test]
fn robust_mode_is_deterministic_and_exact_on_noise_free_planes() {
    let mut rng = SplitMix64::new(1);
    let n = Vector3::new(0.3, -0.2, -1.0).normalize();
    let mut pts = Vec::new();
    for i in -40..=40 {
        for j in -40..=40 {
            let (x, y) = (i as f64 * 0.0015, j as f64 * 0.0015);
            pts.push([x, y, 0.7 - (n.x * x + n.y * y) / n.z]);
        }
    }
    for p in pts.iter_mut().step_by(29) {
        p[2] = rng.range(0.1, 4.0);
    }
    let cloud = PointCloud::unorganized(pts);
    let mut a = fitter(Method::Robust);
    let first = a.fit(&cloud, &Axis::optical(), None).unwrap();
    assert!(angle(&first.surface.normal, &n) < 1e-9);
    for _ in 0..3 {
        assert_eq!(a.fit(&cloud, &Axis::optical(), None).unwrap(), first);
        assert_eq!(
            fitter(Method::Robust)
                .fit(&cloud, &Axis::optical(), None)
                .unwrap(),
            first
        );
    }
}

/// Organized ToF frames (224 x 172, 5% NaN, 3 mm noise) where 3% of all pixels return a
/// random depth along their own ray, through the fast path. At 0.4-0.8 m (400-1600 points
/// in the cylinder) robust stays within 1 deg; its RMS error matches least squares on the
/// same scenes without flying pixels. (Farther away the 3 mm noise alone moves the normal
/// by 0.5 deg RMS at 1 m, with or without junk.)
#[test]
fn organized_frames_with_flying_pixels_through_the_fast_path() {
    use omav_perception::PinholeIntrinsics;
    use omav_perception::synthetic::{PlaneScene, plane_frame};
    let k = PinholeIntrinsics::default();
    let cfg = PlaneFitConfig {
        distance_min_m: 0.2,
        distance_max_m: 4.0,
        ..PlaneFitConfig::default()
    };
    let mut plain = PlaneFitter::new(cfg).unwrap();
    let mut robust = PlaneFitter::new(PlaneFitConfig {
        method: Method::Robust,
        ..cfg
    })
    .unwrap();
    let mut rng = SplitMix64::new(31);
    let (mut worst, mut plain_sum, mut sq_robust, mut sq_clean) = (0.0f64, 0.0, 0.0, 0.0);
    let frames = 40;
    for seed in 0..frames {
        let tilt = rng.range(0.0, 0.7);
        let n = Vector3::new(tilt.sin(), 0.0, -tilt.cos());
        let scene = PlaneScene {
            point_m: Vector3::new(0.0, 0.0, rng.range(0.4, 0.8)),
            normal: n,
            flying_fraction: 0.03,
            ..PlaneScene::default()
        };
        let cloud = plane_frame::<f32>(&k, &scene, seed);
        let r = robust.fit(&cloud, &Axis::optical(), Some(&k)).unwrap();
        let p = plain.fit(&cloud, &Axis::optical(), Some(&k)).unwrap();
        let clean_frame = plane_frame::<f32>(
            &k,
            &PlaneScene {
                flying_fraction: 0.0,
                ..scene
            },
            seed + 1000,
        );
        let clean = plain.fit(&clean_frame, &Axis::optical(), Some(&k)).unwrap();
        let e = angle(&r.surface.normal, &n);
        worst = worst.max(e);
        sq_robust += e * e;
        sq_clean += angle(&clean.surface.normal, &n).powi(2);
        plain_sum += angle(&p.surface.normal, &n);
        assert!((r.surface.distance_m - scene.point_m.z).abs() < 0.005);
    }
    let (rms_r, rms_c) = (
        (sq_robust / frames as f64).sqrt(),
        (sq_clean / frames as f64).sqrt(),
    );
    #[allow(clippy::print_stderr)]
    {
        eprintln!(
            "organized, 3% flying pixels: plain mean {:.1} deg; robust worst {:.3} deg, RMS {:.3} deg; clean LS RMS {:.3} deg",
            (plain_sum / frames as f64).to_degrees(),
            worst.to_degrees(),
            rms_r.to_degrees(),
            rms_c.to_degrees()
        );
    }
    assert!(
        worst < 1f64.to_radians(),
        "robust worst {:.3} deg",
        worst.to_degrees()
    );
    assert!(
        rms_r < 1.3 * rms_c,
        "robust RMS {rms_r} vs clean least squares {rms_c}"
    );
    assert!(
        plain_sum / frames as f64 > 10f64.to_radians(),
        "plain mean {:.2} deg",
        (plain_sum / frames as f64).to_degrees()
    );
}
