//! Perception hot paths on the paper's sensor size (224 x 172 = 38,528 points, 5% NaN,
//! 3 mm noise): selection plus plane fit, plain and robust, with the organized fast path
//! and with a full scan, on frames that are not in cache, and the pieces (3x3 eigen solve,
//! PCD decoding) for scale.
//!
//! "Cold": 256 distinct frames (118 MB of f32 points) are visited in turn, and before each
//! timed fit an untimed step reads 2 MiB of a 512 MiB buffer, so between two visits of a
//! frame at least 512 MiB pass through the caches (this machine reports a 480 MiB L3). Each
//! fit is timed alone (`iter_custom`), so the eviction does not count.
//!
//! Run: `cargo bench -p omav-benches --bench perception -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector3};
use omav_perception::synthetic::{PlaneScene, SplitMix64, plane_frame};
use omav_perception::{
    Axis, Method, PcdEncoding, PinholeIntrinsics, PlaneFitConfig, PlaneFitter, PointCloud,
    read_pcd, write_pcd,
};

const FRAMES: usize = 256;
const EVICT_BYTES: usize = 512 << 20;
const EVICT_STEP_BYTES: usize = 2 << 20;

struct Evictor {
    buf: Vec<u64>,
    at: usize,
}

impl Evictor {
    fn new() -> Self {
        // Written, not just allocated: untouched pages all map to one zero page.
        let buf: Vec<u64> = (0..EVICT_BYTES / 8).map(|i| i as u64).collect();
        Self { buf, at: 0 }
    }
    fn step(&mut self) {
        let n = EVICT_STEP_BYTES / 8;
        if self.at + n > self.buf.len() {
            self.at = 0;
        }
        // One read per cache line is enough to pull the line in.
        let s: u64 = self.buf[self.at..self.at + n]
            .iter()
            .step_by(8)
            .copied()
            .fold(0, u64::wrapping_add);
        black_box(s);
        self.at += n;
    }
}

fn frames(k: &PinholeIntrinsics, flying_fraction: f64) -> Vec<PointCloud<f32>> {
    let mut rng = SplitMix64::new(99);
    (0..FRAMES as u64)
        .map(|seed| {
            let tilt = rng.range(0.0, 0.6);
            let az = rng.range(0.0, std::f64::consts::TAU);
            let scene = PlaneScene {
                point_m: Vector3::new(0.0, 0.0, rng.range(0.4, 1.2)),
                normal: Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), -tilt.cos()),
                flying_fraction,
                ..PlaneScene::default()
            };
            plane_frame::<f32>(k, &scene, seed)
        })
        .collect()
}

fn cold<F: FnMut(&PointCloud<f32>) -> usize>(
    c: &mut Criterion,
    name: &str,
    frames: &[PointCloud<f32>],
    ev: &mut Evictor,
    mut f: F,
) {
    let mut i = 0usize;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                ev.step();
                let frame = &frames[i % frames.len()];
                i += 1;
                let t = Instant::now();
                black_box(f(black_box(frame)));
                total += t.elapsed();
            }
            total
        })
    });
}

fn selection_and_fit(c: &mut Criterion) {
    let k = PinholeIntrinsics::default();
    let clean = frames(&k, 0.0);
    let junk = frames(&k, 0.03);
    let mut ev = Evictor::new();
    let axis = Axis::optical();
    // The tool approaches from at least 0.3 m: the cylinder starts there.
    let cfg = PlaneFitConfig {
        distance_min_m: 0.3,
        distance_max_m: 4.0,
        ..PlaneFitConfig::default()
    };
    let mut plain = PlaneFitter::new(cfg).unwrap();
    let mut robust = PlaneFitter::new(PlaneFitConfig {
        method: Method::Robust,
        ..cfg
    })
    .unwrap();
    let mut wide = PlaneFitter::new(PlaneFitConfig::default()).unwrap();
    let used = |r: Result<omav_perception::Fit, omav_perception::Invalid>| {
        r.map(|f| f.surface.points_used).unwrap_or(0)
    };

    cold(
        c,
        "perception/fit_plain_fast_path_cold",
        &clean,
        &mut ev,
        |f| used(plain.fit(f, &axis, Some(&k))),
    );
    cold(
        c,
        "perception/fit_robust_fast_path_cold_3pct_flying",
        &junk,
        &mut ev,
        |f| used(robust.fit(f, &axis, Some(&k))),
    );
    cold(
        c,
        "perception/fit_plain_full_scan_cold",
        &clean,
        &mut ev,
        |f| used(plain.fit(f, &axis, None)),
    );
    cold(
        c,
        "perception/fit_robust_full_scan_cold_3pct_flying",
        &junk,
        &mut ev,
        |f| used(robust.fit(f, &axis, None)),
    );
    // The default cylinder starts at the camera: points near it project anywhere, so the
    // mask is most of the frame.
    cold(
        c,
        "perception/fit_plain_fast_path_cold_cylinder_from_0m",
        &clean,
        &mut ev,
        |f| used(wide.fit(f, &axis, Some(&k))),
    );

    let hot = &clean[0];
    c.bench_function("perception/fit_plain_fast_path_hot", |b| {
        b.iter(|| used(plain.fit(black_box(hot), &axis, Some(&k))))
    });
    c.bench_function("perception/fit_plain_full_scan_hot", |b| {
        b.iter(|| used(plain.fit(black_box(hot), &axis, None)))
    });
}

fn pieces(c: &mut Criterion) {
    // A new axis (or radius, or intrinsics) rebuilds the fast path's pixel mask once.
    let k = PinholeIntrinsics::default();
    let frame = plane_frame::<f32>(&k, &PlaneScene::default(), 2);
    let cfg = PlaneFitConfig {
        distance_min_m: 0.3,
        distance_max_m: 4.0,
        ..PlaneFitConfig::default()
    };
    let mut fitter = PlaneFitter::new(cfg).unwrap();
    let axes = [
        Axis::optical(),
        Axis::new(Vector3::new(0.01, 0.0, 0.0), Vector3::z()).unwrap(),
    ];
    let mut i = 0usize;
    c.bench_function("perception/fit_with_mask_rebuild", |b| {
        b.iter(|| {
            i += 1;
            fitter
                .fit(black_box(&frame), &axes[i % 2], Some(&k))
                .map(|f| f.surface.points_used)
        })
    });

    let a = Matrix3::new(2.5e-4, 1e-6, 3e-6, 1e-6, 2.4e-4, -2e-6, 3e-6, -2e-6, 9e-6);
    c.bench_function("perception/eigen3_jacobi", |b| {
        b.iter(|| omav_perception::eigen::symmetric_eigen3(black_box(&a)))
    });
    let k = PinholeIntrinsics::default();
    let frame = plane_frame::<f32>(&k, &PlaneScene::default(), 1);
    for (name, enc) in [
        ("binary", PcdEncoding::Binary),
        ("binary_compressed", PcdEncoding::BinaryCompressed),
    ] {
        let mut bytes = Vec::new();
        write_pcd(&frame, enc, &mut bytes).unwrap();
        c.bench_function(&format!("perception/read_pcd_{name}_frame"), |b| {
            b.iter(|| read_pcd::<f32>(black_box(&bytes)).map(|c| c.len()))
        });
    }
}

criterion_group!(benches, selection_and_fit, pieces);
criterion_main!(benches);
