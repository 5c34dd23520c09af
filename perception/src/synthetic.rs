//! Seeded synthetic ToF frames of a plane, for tests, benchmarks and simulation.

use nalgebra::Vector3;

use crate::cloud::{PinholeIntrinsics, PointCloud, Real};

/// A small deterministic generator (SplitMix64): the same seed gives the same frame on every
/// platform.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vector(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(self.normal(), self.normal(), self.normal());
            let n = v.norm();
            if n > 1e-6 {
                return v / n;
            }
        }
    }
}

/// What to put in a synthetic frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneScene {
    /// A point of the plane, m (camera frame).
    pub point_m: Vector3<f64>,
    /// The plane normal (any length, any sign).
    pub normal: Vector3<f64>,
    /// Standard deviation of the depth noise along each ray, m.
    pub noise_m: f64,
    /// Fraction of pixels without a return (NaN).
    pub nan_fraction: f64,
    /// Fraction of pixels that return a random depth in `flying_depth_m` (flying pixels).
    pub flying_fraction: f64,
    /// Depth range of the flying pixels, m.
    pub flying_depth_m: (f64, f64),
}

impl Default for PlaneScene {
    fn default() -> Self {
        Self {
            point_m: Vector3::new(0.0, 0.0, 0.6),
            normal: -Vector3::z(),
            noise_m: 0.003,
            nan_fraction: 0.05,
            flying_fraction: 0.0,
            flying_depth_m: (0.1, 4.0),
        }
    }
}

/// An organized frame of `scene` seen by `intrinsics`. Pixels whose ray misses the plane
/// (or meets it behind the camera) are NaN.
#[must_use]
pub fn plane_frame<T: Real>(
    intrinsics: &PinholeIntrinsics,
    scene: &PlaneScene,
    seed: u64,
) -> PointCloud<T> {
    let mut rng = SplitMix64::new(seed);
    let (w, h) = (intrinsics.width_px as usize, intrinsics.height_px as usize);
    let n = scene.normal;
    let mut depth = vec![f64::NAN; w * h];
    for v in 0..h {
        for u in 0..w {
            let r = Vector3::from(intrinsics.ray(u as f64, v as f64));
            let nr = n.dot(&r);
            let mut z = if nr.abs() > 1e-12 {
                n.dot(&scene.point_m) / nr
            } else {
                f64::NAN
            };
            if rng.uniform() < scene.flying_fraction {
                z = rng.range(scene.flying_depth_m.0, scene.flying_depth_m.1);
            } else {
                z += scene.noise_m * rng.normal() / r.norm();
            }
            if rng.uniform() < scene.nan_fraction {
                z = f64::NAN;
            }
            depth[v * w + u] = z;
        }
    }
    match PointCloud::from_depth_image(intrinsics, &depth) {
        Ok(c) => c,
        // The depth buffer has the image size by construction.
        Err(_) => PointCloud::unorganized(Vec::new()),
    }
}
