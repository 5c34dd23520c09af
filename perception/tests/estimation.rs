//! The plane fit of section IV-D against geometry with a known answer: exact planes at random
//! poses (normal to 1e-9 rad), 3 mm noise against the statistical expectation of the
//! least-squares normal, invariance under rigid motions, the orientation rule with an
//! off-axis sensor, shifted and tilted axes, degenerate selections, and the organized fast
//! path selecting exactly what the full scan selects.

use nalgebra::{Rotation3, Vector3};
use omav_perception::synthetic::{PlaneScene, SplitMix64, plane_frame};
use omav_perception::{
    Axis, InvalidReason, PinholeIntrinsics, PlaneFitConfig, PlaneFitter, PointCloud,
};
use proptest::prelude::*;

/// Points of the plane through `center` with unit normal `n`, in a disk of radius `r`
/// (uniform), with Gaussian noise `sigma` along `n`.
fn disk(
    rng: &mut SplitMix64,
    center: Vector3<f64>,
    n: Vector3<f64>,
    r: f64,
    count: usize,
    sigma: f64,
) -> Vec<[f64; 3]> {
    let a = n
        .cross(&if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        })
        .normalize();
    let b = n.cross(&a);
    (0..count)
        .map(|_| {
            let rho = r * rng.uniform().sqrt();
            let phi = rng.range(0.0, std::f64::consts::TAU);
            let p =
                center + a * (rho * phi.cos()) + b * (rho * phi.sin()) + n * (sigma * rng.normal());
            [p.x, p.y, p.z]
        })
        .collect()
}

fn fitter(radius_m: f64) -> PlaneFitter {
    PlaneFitter::new(PlaneFitConfig {
        radius_m,
        distance_min_m: -10.0,
        ..PlaneFitConfig::default()
    })
    .unwrap()
}

/// Angle between lines (sign-free) and between oriented vectors.
fn angle(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Noise-free planes at random poses, seen along random axes that meet them: the normal is
    /// exact to 1e-9 rad, the contact point lies on the plane and the axis, the distance is the
    /// ray-plane intersection.
    #[test]
    fn exact_planes_at_random_poses(seed in any::<u64>()) {
        let mut rng = SplitMix64::new(seed);
        let n_true = rng.unit_vector();
        let origin = Vector3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
        // An axis within 60 deg of the plane normal, pointing at the plane.
        let mut d = (-n_true + rng.unit_vector() * 0.8).normalize();
        if angle(&d, &-n_true) > 60f64.to_radians() { d = -n_true; }
        let dist = rng.range(0.2, 3.0);
        let hit = origin + d * dist;
        // 4000 points: the 5 cm selection cylinder then holds about 110 of them at normal
        // incidence (800 left about 22 on average, and fewer than the 10 a fit needs about
        // once in a thousand cases: a seed that failed is kept in the regressions file).
        let pts = disk(&mut rng, hit, n_true, 0.3, 4000, 0.0);
        let axis = Axis::new(origin, d).unwrap();
        let fit = fitter(0.05).fit(&PointCloud::unorganized(pts), &axis, None).unwrap();
        let s = fit.surface;
        prop_assert!(angle(&s.normal, &-n_true.scale(n_true.dot(&d).signum())) < 1e-9,
            "normal {} vs {}", s.normal, n_true);
        prop_assert!(s.normal.dot(&d) <= 0.0);
        prop_assert!((s.contact_point_m - hit).dot(&n_true).abs() < 1e-12);
        // The mean of a disk cut by a cylinder lies on the axis only on average: check the
        // distance of the mean to the plane, and that the axis distance is that of the mean.
        prop_assert!((s.distance_m - (s.contact_point_m - origin).dot(&d)).abs() < 1e-12);
        prop_assert!(s.rms_residual_m < 1e-12 && s.curvature < 1e-20, "rms {} curv {}", s.rms_residual_m, s.curvature);
        prop_assert!(s.points_used >= 10);
    }

    /// Moving cloud, axis and sensor by the same rigid motion moves the estimate with them.
    #[test]
    fn rigid_motion_invariance(seed in any::<u64>()) {
        let mut rng = SplitMix64::new(seed);
        let n_true = Vector3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), -1.0).normalize();
        let pts = disk(&mut rng, Vector3::new(0.0, 0.0, 0.7), n_true, 0.1, 1500, 0.003);
        let rot = Rotation3::new(rng.unit_vector() * rng.range(0.0, 3.0));
        let shift = Vector3::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0), rng.range(-5.0, 5.0));
        let moved: Vec<[f64; 3]> = pts.iter().map(|p| { let q = rot * Vector3::from(*p) + shift; [q.x, q.y, q.z] }).collect();
        let a0 = Axis::optical();
        let a1 = Axis::new(shift, rot * Vector3::z()).unwrap();
        let f0 = fitter(0.05).fit(&PointCloud::unorganized(pts), &a0, None).unwrap().surface;
        let f1 = fitter(0.05).fit(&PointCloud::unorganized(moved).with_sensor_origin_m(shift.into()), &a1, None).unwrap().surface;
        prop_assert_eq!(f0.points_used, f1.points_used);
        prop_assert!(angle(&(rot * f0.normal), &f1.normal) < 1e-9);
        prop_assert!((rot * f0.contact_point_m + shift - f1.contact_point_m).norm() < 1e-9);
        prop_assert!((f0.distance_m - f1.distance_m).abs() < 1e-9);
        prop_assert!((f0.rms_residual_m - f1.rms_residual_m).abs() < 1e-9);
    }
}

/// With 3 mm noise the least-squares normal of N points spread with in-plane variances
/// `l1, l2` has error variance `sigma^2 / N (1/l1 + 1/l2)` (first order). The mean squared
/// error over many frames must match that within its sampling error.
#[test]
fn noisy_normal_error_matches_the_statistical_expectation() {
    let mut rng = SplitMix64::new(42);
    let sigma = 0.003;
    let r = 0.05;
    let (mut sum_sq, mut expect, trials) = (0.0, 0.0, 400);
    for _ in 0..trials {
        let pts = disk(
            &mut rng,
            Vector3::new(0.0, 0.0, 0.8),
            -Vector3::z(),
            0.2,
            20_000,
            sigma,
        );
        let fit = fitter(r)
            .fit(&PointCloud::unorganized(pts), &Axis::optical(), None)
            .unwrap();
        let e = angle(&fit.surface.normal, &-Vector3::z());
        sum_sq += e * e;
        let [_, l1, l2] = fit.eigenvalues_m2;
        expect += sigma * sigma / fit.surface.points_used as f64 * (1.0 / l1 + 1.0 / l2);
        // The RMS residual estimates the noise.
        assert!((fit.surface.rms_residual_m / sigma - 1.0).abs() < 0.15);
    }
    let ratio = sum_sq / expect;
    // e^2 is chi-square with 2 degrees of freedom (scaled): the mean of 400 has a relative
    // standard deviation of 1/sqrt(400) = 5%; allow 4 of them.
    assert!(
        (ratio - 1.0).abs() < 0.2,
        "mean squared error / expectation = {ratio}"
    );
}

/// The sensor sits 3 cm off the tool axis (the default camera mount). For surfaces the
/// axis meets in front of it, the paper's rule (`n . d <= 0`) and "toward the sensor" agree;
/// when the axis lies exactly in the plane the sensor decides; a grazing surface passing
/// between sensor and axis origin is flagged.
#[test]
fn orientation_rule_with_an_off_axis_sensor() {
    let mut rng = SplitMix64::new(7);
    let sensor = [0.0, 0.0, 0.0];
    let origin = Vector3::new(0.03, 0.0, 0.0);
    let axis = Axis::new(origin, Vector3::z()).unwrap();
    for _ in 0..300 {
        // Tilts up to 75 deg, normals of either sign given to the generator.
        let tilt = rng.range(0.0, 75f64.to_radians());
        let az = rng.range(0.0, std::f64::consts::TAU);
        let mut n = Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), -tilt.cos());
        if rng.uniform() < 0.5 {
            n = -n;
        }
        let hit = origin + Vector3::z() * rng.range(0.3, 2.0);
        let pts = disk(&mut rng, hit, n, 0.4, 3000, 0.001);
        let fit = fitter(0.05)
            .fit(
                &PointCloud::unorganized(pts).with_sensor_origin_m(sensor),
                &axis,
                None,
            )
            .unwrap();
        assert!(fit.surface.normal.dot(&Vector3::z()) < 0.0);
        assert!(fit.faces_viewpoint, "tilt {tilt}");
    }
    // The axis lies in the plane x = 0.04: n . d = 0 (to rounding), the sensor's side decides.
    for (sensor_x, expect_x) in [(0.0, -1.0), (0.1, 1.0)] {
        let pts: Vec<[f64; 3]> = (0..400)
            .map(|k| {
                [
                    0.04,
                    -0.02 + 0.0001 * k as f64,
                    0.5 + 0.001 * (k % 40) as f64,
                ]
            })
            .collect();
        let fit = fitter(0.05)
            .fit(
                &PointCloud::unorganized(pts).with_sensor_origin_m([sensor_x, 0.0, 0.0]),
                &axis,
                None,
            )
            .unwrap();
        assert!((fit.surface.normal - Vector3::new(expect_x, 0.0, 0.0)).norm() < 1e-12);
        assert!(fit.faces_viewpoint);
    }
    // A surface 2 deg off the axis through the axis point at 0.5 m: it passes between the
    // sensor (x = 0) and the axis origin (x = 0.03) (tan 2 deg < 0.03 / 0.5): the
    // paper's rule keeps n . d <= 0 and the estimate says it does not face the sensor.
    let g = 2f64.to_radians();
    let n = Vector3::new(g.cos(), 0.0, -g.sin());
    let c = Vector3::new(0.03, 0.0, 0.5);
    let pts = disk(&mut rng, c, n, 0.4, 5000, 0.0);
    let fit = fitter(0.05)
        .fit(
            &PointCloud::unorganized(pts).with_sensor_origin_m(sensor),
            &axis,
            None,
        )
        .unwrap();
    assert!(fit.surface.normal.dot(&Vector3::z()) <= 0.0);
    assert!(angle(&fit.surface.normal, &n) < 1e-9);
    assert!(!fit.faces_viewpoint);
}

/// An axis origin away from the camera, and an axis tilted off the optical axis: the
/// selection follows the axis, and the distance is measured from its origin along it.
#[test]
fn shifted_origin_and_tilted_axis() {
    let mut rng = SplitMix64::new(3);
    let n_true = Vector3::new(0.2, -0.1, -1.0).normalize();
    let p0 = Vector3::new(0.0, 0.0, 1.0);
    let pts = disk(&mut rng, p0, n_true, 1.0, 400_000, 0.0);
    let cloud = PointCloud::unorganized(pts);
    for (origin, dir) in [
        (Vector3::new(0.1, -0.05, 0.2), Vector3::z()),
        (Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.3, 0.2, 1.0)),
        (Vector3::new(-0.2, 0.1, -0.3), Vector3::new(-0.2, 0.4, 1.0)),
    ] {
        let axis = Axis::new(origin, dir).unwrap();
        let d = axis.direction();
        // Ray-plane intersection.
        let t_hit = n_true.dot(&(p0 - origin)) / n_true.dot(&d);
        let hit = origin + d * t_hit;
        let fit = fitter(0.05).fit(&cloud, &axis, None).unwrap().surface;
        assert!(angle(&fit.normal, &n_true) < 1e-9);
        // The selected patch is the ellipse the cylinder cuts; its centroid is the axis hit
        // up to the sampling of 400k points over a 1 m disk (about 1000 in the patch, so the
        // centroid scatters by about 1 mm per coordinate).
        assert!(
            (fit.contact_point_m - hit).norm() < 5e-3,
            "{} vs {hit}",
            fit.contact_point_m
        );
        assert!((fit.distance_m - t_hit).abs() < 5e-3);
        assert!(fit.points_used > 700, "{}", fit.points_used);
    }
}

#[test]
fn degenerate_selections_are_invalid_with_their_reason() {
    let mut f = PlaneFitter::new(PlaneFitConfig {
        min_points: 3,
        ..PlaneFitConfig::default()
    })
    .unwrap();
    let axis = Axis::optical();
    let few =
        |k: usize| PointCloud::unorganized((0..k).map(|i| [0.001 * i as f64, 0.0, 1.0]).collect());
    for k in 0..3 {
        let e = f.fit(&few(k), &axis, None).unwrap_err();
        assert_eq!(
            e.reason,
            InvalidReason::TooFewPoints {
                found: k,
                required: 3
            }
        );
        assert_eq!(e.points_selected, k);
    }
    // Collinear points (a wire across the view).
    let line = PointCloud::unorganized(
        (0..50)
            .map(|i| [0.001 * i as f64 - 0.02, 0.0005 * i as f64, 1.0])
            .collect(),
    );
    assert!(
        matches!(f.fit(&line, &axis, None).unwrap_err().reason, InvalidReason::Collinear { line_ratio, .. } if line_ratio < 1e-20)
    );
    // Coincident points.
    let same = PointCloud::unorganized(vec![[0.01, 0.01, 1.0]; 20]);
    assert_eq!(
        f.fit(&same, &axis, None).unwrap_err().reason,
        InvalidReason::Coincident
    );
    // An all-NaN frame, and points off the axis only.
    let nan = PointCloud::<f32>::organized(4, 3, vec![[f32::NAN; 3]; 12]).unwrap();
    assert_eq!(
        f.fit(&nan, &axis, None).unwrap_err().reason,
        InvalidReason::TooFewPoints {
            found: 0,
            required: 3
        }
    );
    let inf = PointCloud::unorganized(vec![
        [f64::INFINITY, 0.0, 1.0],
        [0.0, f64::NEG_INFINITY, 1.0],
        [0.0, 0.0, f64::NAN],
    ]);
    assert_eq!(
        f.fit(&inf, &axis, None).unwrap_err().reason,
        InvalidReason::TooFewPoints {
            found: 0,
            required: 3
        }
    );
    // Overflowing coordinates on the axis.
    // (Points whose squared norm overflows, beyond 1e154 m, are never selected at all.)
    let huge = PointCloud::unorganized(vec![
        [0.0, 0.0, 1e154],
        [0.0, 0.01, -1e154],
        [0.01, 0.0, 1e154],
    ]);
    let mut wide = PlaneFitter::new(PlaneFitConfig {
        min_points: 3,
        distance_min_m: -f64::MAX,
        distance_max_m: f64::INFINITY,
        ..PlaneFitConfig::default()
    })
    .unwrap();
    assert_eq!(
        wide.fit(&huge, &axis, None).unwrap_err().reason,
        InvalidReason::NonFinite
    );
    // Three points make a plane.
    let tri = PointCloud::unorganized(vec![[0.0, 0.0, 1.0], [0.01, 0.0, 1.0], [0.0, 0.01, 1.0]]);
    let fit = f.fit(&tri, &axis, None).unwrap();
    assert_eq!(fit.surface.normal, -Vector3::z());
}

#[test]
fn a_near_degenerate_strip_is_still_a_plane() {
    // A strip 1 mm wide and 10 cm long: l1/l2 = (1/100)^2 = 1e-4 (times 12/12) is below the default line
    // limit, above a lowered one, and its normal is still exact.
    let pts: Vec<[f64; 3]> = (0..2000)
        .map(|k| {
            [
                -0.05 + 0.00005 * k as f64,
                if k % 2 == 0 { 0.0005 } else { -0.0005 },
                0.5,
            ]
        })
        .collect();
    let cloud = PointCloud::unorganized(pts);
    let mut strict = fitter(0.06);
    assert!(matches!(
        strict
            .fit(&cloud, &Axis::optical(), None)
            .unwrap_err()
            .reason,
        InvalidReason::Collinear { .. }
    ));
    let mut lax = PlaneFitter::new(PlaneFitConfig {
        radius_m: 0.06,
        line_ratio_min: 1e-5,
        ..PlaneFitConfig::default()
    })
    .unwrap();
    let fit = lax.fit(&cloud, &Axis::optical(), None).unwrap();
    assert!(angle(&fit.surface.normal, &-Vector3::z()) < 1e-12);
}

#[test]
fn single_pass_f32_moments_would_be_wrong_two_pass_f64_is_right() {
    // Far from the origin, 3 mm noise: E[pp^T] - cc^T in f32 cancels the variance away.
    let mut rng = SplitMix64::new(11);
    let n_true = Vector3::new(0.3, 0.0, -1.0).normalize();
    let pts = disk(
        &mut rng,
        Vector3::new(4.0, 3.0, 6.0),
        n_true,
        0.05,
        2000,
        0.001,
    );
    let mut s = [0f32; 3];
    let mut ss = [[0f32; 3]; 3];
    for p in &pts {
        for i in 0..3 {
            s[i] += p[i] as f32;
            for j in 0..3 {
                ss[i][j] += p[i] as f32 * p[j] as f32;
            }
        }
    }
    let n = pts.len() as f32;
    let naive = nalgebra::Matrix3::from_fn(|i, j| f64::from(ss[i][j] / n - s[i] / n * s[j] / n));
    let e = omav_perception::eigen::symmetric_eigen3(&naive);
    let naive_err = angle(&e.smallest_vector(), &n_true).min(angle(&-e.smallest_vector(), &n_true));
    let axis = Axis::new(Vector3::new(4.0, 3.0, 0.0), Vector3::z()).unwrap();
    let cloud = PointCloud::<f32>::unorganized(pts.iter().map(|p| p.map(|c| c as f32)).collect());
    let fit = fitter(0.06).fit(&cloud, &axis, None).unwrap();
    let err = angle(&fit.surface.normal, &n_true);
    assert!(err < 1f64.to_radians(), "two-pass error {err}");
    assert!(
        naive_err > 2f64.to_radians() && naive_err > 10.0 * err,
        "naive f32 error {naive_err} vs {err}"
    );
}

/// The organized fast path visits a fraction of the frame and selects exactly the points
/// the full scan selects, for many axes, including tilted and off-centre ones.
#[test]
fn fast_path_selects_exactly_what_the_full_scan_selects() {
    let k = PinholeIntrinsics::default();
    let mut rng = SplitMix64::new(5);
    let mut fast = PlaneFitter::new(PlaneFitConfig {
        distance_min_m: 0.2,
        distance_max_m: 4.0,
        ..PlaneFitConfig::default()
    })
    .unwrap();
    let mut full = fast.clone();
    for seed in 0..40u64 {
        let tilt = rng.range(0.0, 1.0);
        let scene = PlaneScene {
            point_m: Vector3::new(
                rng.range(-0.1, 0.1),
                rng.range(-0.1, 0.1),
                rng.range(0.3, 1.5),
            ),
            normal: Vector3::new(tilt.sin(), rng.range(-0.3, 0.3), -tilt.cos()),
            flying_fraction: 0.03,
            ..PlaneScene::default()
        };
        let cloud = plane_frame::<f32>(&k, &scene, seed);
        let axis = Axis::new(
            Vector3::new(
                rng.range(-0.05, 0.05),
                rng.range(-0.05, 0.05),
                rng.range(-0.1, 0.1),
            ),
            Vector3::new(rng.range(-0.3, 0.3), rng.range(-0.2, 0.2), 1.0),
        )
        .unwrap();
        let a = fast.fit(&cloud, &axis, Some(&k));
        let b = full.fit(&cloud, &axis, None);
        match (a, b) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a.surface, b.surface);
                assert!(
                    a.points_visited <= cloud.len(),
                    "{} visited",
                    a.points_visited
                );
                assert_eq!(b.points_visited, cloud.len());
            }
            (a, b) => assert_eq!(a.map(|f| f.surface), b.map(|f| f.surface)),
        }
    }
}

/// With the optical axis and the cylinder starting 0.3 m out, the fast path reads a small
/// part of the frame.
#[test]
fn fast_path_mask_is_small_for_the_optical_axis() {
    let k = PinholeIntrinsics::default();
    let cloud = plane_frame::<f32>(&k, &PlaneScene::default(), 1);
    let mut fast = PlaneFitter::new(PlaneFitConfig {
        distance_min_m: 0.3,
        distance_max_m: 4.0,
        ..PlaneFitConfig::default()
    })
    .unwrap();
    let fit = fast.fit(&cloud, &Axis::optical(), Some(&k)).unwrap();
    let share = fit.points_visited as f64 / cloud.len() as f64;
    assert!(share < 0.15, "visits {share}");
    assert!(fit.surface.points_used > 500);
}

fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -0.2f64..0.2,
        2 => 0.0f64..3.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => prop_oneof![Just(1e154), Just(-1e200), Just(f64::MIN_POSITIVE), Just(0.0)],
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Arbitrary point sets (NaN, infinities, huge and tiny values, duplicates) never panic,
    /// and a valid estimate is always finite with a unit normal facing back along the axis.
    #[test]
    fn any_point_set_gives_a_finite_estimate_or_a_reason(
        pts in proptest::collection::vec([wild(), wild(), wild()], 0..60),
        robust in any::<bool>(),
        min_points in 3usize..12,
    ) {
        let cfg = PlaneFitConfig {
            min_points,
            distance_min_m: -1e300,
            distance_max_m: f64::INFINITY,
            method: if robust { omav_perception::Method::Robust } else { omav_perception::Method::LeastSquares },
            ..PlaneFitConfig::default()
        };
        let mut f = PlaneFitter::new(cfg).unwrap();
        let d = Vector3::new(0.1, -0.2, 1.0).normalize();
        let axis = Axis::new(Vector3::new(0.01, 0.0, -0.5), d).unwrap();
        for cloud in [PointCloud::unorganized(pts.clone())] {
            match f.fit(&cloud, &axis, None) {
                Ok(fit) => {
                    let s = fit.surface;
                    prop_assert!(s.contact_point_m.iter().all(|v| v.is_finite()));
                    prop_assert!((s.normal.norm() - 1.0).abs() < 1e-12);
                    prop_assert!(s.normal.dot(&d) <= 1e-12);
                    prop_assert!(s.distance_m.is_finite() && s.rms_residual_m.is_finite() && s.curvature.is_finite());
                    prop_assert!(s.points_used >= min_points && s.points_used <= fit.points_selected);
                    prop_assert!((0.0..=1.0).contains(&fit.line_ratio));
                }
                Err(e) => prop_assert!(e.points_selected <= pts.len()),
            }
        }
    }
}
