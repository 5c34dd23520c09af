//! Point clouds that keep their organization, and the pinhole model of a ToF camera.

use std::fmt::Debug;

use crate::error::CloudError;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A coordinate type a [`PointCloud`] can store: `f32` (the sensor's own format, half the
/// memory traffic) or `f64` (lossless for files written in double). Estimation always
/// computes in `f64`.
pub trait Real: Copy + Debug + PartialEq + Send + Sync + 'static + sealed::Sealed {
    /// Bytes per value in a binary file.
    const SIZE: usize;
    /// The PLY type name written for this type (`float` or `double`).
    const PLY_NAME: &'static str;
    /// Not a number: a pixel without a return.
    const NAN: Self;
    /// Widens (exactly) to `f64`.
    fn to_f64(self) -> f64;
    /// Rounds from `f64` (to nearest for `f32`).
    fn from_f64(v: f64) -> Self;
    /// Appends the little-endian bytes.
    fn put_le(self, out: &mut Vec<u8>);
    /// Appends the big-endian bytes.
    fn put_be(self, out: &mut Vec<u8>);
    /// The selection test on a block of at most [`BLOCK`] points, in this type's own
    /// arithmetic (see `fit`): bit `i` set when point `i` is selected.
    #[doc(hidden)]
    fn select_mask(
        points: &[[Self; 3]],
        origin: [f64; 3],
        direction: [f64; 3],
        radius2: f64,
        t0: f64,
        t1: f64,
    ) -> u32;
    /// Depth of `p` along the axis, with the same arithmetic as [`Real::select_mask`].
    #[doc(hidden)]
    fn depth(p: &[Self; 3], origin: [f64; 3], direction: [f64; 3]) -> f64;
}

/// Points per block of the selection test.
#[doc(hidden)]
pub const BLOCK: usize = 32;

macro_rules! select_block_impl {
    ($t:ty) => {
        #[inline(always)]
        fn select_mask(
            points: &[[Self; 3]],
            origin: [f64; 3],
            direction: [f64; 3],
            radius2: f64,
            t0: f64,
            t1: f64,
        ) -> u32 {
            let o = origin.map(|v| v as $t);
            let d = direction.map(|v| v as $t);
            let (r2, t0, t1) = (radius2 as $t, t0 as $t, t1 as $t);
            let mut mask = 0u32;
            for (i, p) in points.iter().take(BLOCK).enumerate() {
                let x = p[0] - o[0];
                let y = p[1] - o[1];
                let z = p[2] - o[2];
                let t = x * d[0] + y * d[1] + z * d[2];
                // |v|^2 - t^2: cancels a few digits for far points, harmless at this scale.
                let perp2 = x * x + y * y + z * z - t * t;
                mask |= u32::from((perp2 <= r2) & (t >= t0) & (t <= t1)) << i;
            }
            mask
        }
        #[inline(always)]
        fn depth(p: &[Self; 3], origin: [f64; 3], direction: [f64; 3]) -> f64 {
            let o = origin.map(|v| v as $t);
            let d = direction.map(|v| v as $t);
            f64::from((p[0] - o[0]) * d[0] + (p[1] - o[1]) * d[1] + (p[2] - o[2]) * d[2])
        }
    };
}

impl Real for f32 {
    const SIZE: usize = 4;
    const PLY_NAME: &'static str = "float";
    const NAN: Self = f32::NAN;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn put_be(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_be_bytes());
    }
    select_block_impl!(f32);
}

impl Real for f64 {
    const SIZE: usize = 8;
    const PLY_NAME: &'static str = "double";
    const NAN: Self = f64::NAN;
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn from_f64(v: f64) -> Self {
        v
    }
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn put_be(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_be_bytes());
    }
    select_block_impl!(f64);
}

/// A point cloud, in metres, in the frame of the sensor that took it (the camera frame `c`).
///
/// Points are stored row-major. An *organized* cloud (`height > 1`, PCL's convention) is an
/// image: the point of pixel `(u, v)` (column `u`, row `v`) is `points[v * width + u]`, and a
/// pixel without a return holds NaN coordinates, kept in place. An unorganized cloud has
/// `height == 1` and `width == len` (Open3D writes its clouds this way, NaN points included).
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud<T: Real = f32> {
    points: Vec<[T; 3]>,
    width: usize,
    height: usize,
    sensor_origin_m: [f64; 3],
}

impl<T: Real> PointCloud<T> {
    /// An unorganized cloud (`height == 1`).
    #[must_use]
    pub fn unorganized(points: Vec<[T; 3]>) -> Self {
        Self {
            width: points.len(),
            height: 1,
            points,
            sensor_origin_m: [0.0; 3],
        }
    }

    /// An organized cloud of `width x height` pixels, row-major.
    ///
    /// # Errors
    /// [`CloudError::SizeMismatch`] when `points.len() != width * height`.
    pub fn organized(width: usize, height: usize, points: Vec<[T; 3]>) -> Result<Self, CloudError> {
        if width.checked_mul(height) != Some(points.len()) {
            return Err(CloudError::SizeMismatch {
                width,
                height,
                points: points.len(),
            });
        }
        Ok(Self {
            points,
            width,
            height,
            sensor_origin_m: [0.0; 3],
        })
    }

    /// The organized cloud of a depth image: pixel `(u, v)` with depth `z` (along the optical
    /// axis, m) becomes `z [(u - c_x)/f_x, (v - c_y)/f_y, 1]`. A depth that is not finite
    /// and positive becomes a NaN point. This is how the simulated ToF camera makes frames.
    ///
    /// # Errors
    /// [`CloudError::SizeMismatch`] when `depth_m.len()` is not the image size.
    pub fn from_depth_image(
        intrinsics: &PinholeIntrinsics,
        depth_m: &[f64],
    ) -> Result<Self, CloudError> {
        let (w, h) = (intrinsics.width_px as usize, intrinsics.height_px as usize);
        if w.checked_mul(h) != Some(depth_m.len()) {
            return Err(CloudError::SizeMismatch {
                width: w,
                height: h,
                points: depth_m.len(),
            });
        }
        let mut points = Vec::with_capacity(depth_m.len());
        for v in 0..h {
            for u in 0..w {
                let z = depth_m[v * w + u];
                if z.is_finite() && z > 0.0 {
                    let r = intrinsics.ray(u as f64, v as f64);
                    points.push([T::from_f64(z * r[0]), T::from_f64(z * r[1]), T::from_f64(z)]);
                } else {
                    points.push([T::NAN; 3]);
                }
            }
        }
        Self::organized(w, h, points)
    }

    /// Sets the sensor origin (PCD `VIEWPOINT` translation), m, in the cloud's frame.
    #[must_use]
    pub fn with_sensor_origin_m(mut self, origin_m: [f64; 3]) -> Self {
        self.sensor_origin_m = origin_m;
        self
    }

    /// The points, row-major.
    #[must_use]
    pub fn points(&self) -> &[[T; 3]] {
        &self.points
    }

    /// The points, mutable (the organization cannot change through this).
    pub fn points_mut(&mut self) -> &mut [[T; 3]] {
        &mut self.points
    }

    /// Gives the points back.
    #[must_use]
    pub fn into_points(self) -> Vec<[T; 3]> {
        self.points
    }

    /// Columns (the point count for an unorganized cloud).
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows (1 for an unorganized cloud).
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of points, NaN points included.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there are no points at all.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// True for an image-like cloud (`height > 1`).
    #[must_use]
    pub fn is_organized(&self) -> bool {
        self.height > 1
    }

    /// The point of pixel `(u, v)`, if inside the image.
    #[must_use]
    pub fn get(&self, u: usize, v: usize) -> Option<[T; 3]> {
        if u < self.width && v < self.height {
            self.points.get(v * self.width + u).copied()
        } else {
            None
        }
    }

    /// Number of points with three finite coordinates.
    #[must_use]
    pub fn finite_count(&self) -> usize {
        self.points
            .iter()
            .filter(|p| p.iter().all(|c| c.to_f64().is_finite()))
            .count()
    }

    /// Where the sensor was, m, in the cloud's frame (PCD `VIEWPOINT`; zero by default, the
    /// camera frame's origin). The estimator uses it to orient grazing normals.
    #[must_use]
    pub fn sensor_origin_m(&self) -> [f64; 3] {
        self.sensor_origin_m
    }
}

/// Pinhole intrinsics of a depth camera, for the organized-frame fast path and for
/// [`PointCloud::from_depth_image`].
///
/// Pixel `(u, v)` (column, row; integer values are pixel centres) looks along the ray
/// `[(u - c_x)/f_x, (v - c_y)/f_y, 1]` in the camera frame (`z` forward, `x` right, `y` down).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct PinholeIntrinsics {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Focal length along `x`, pixels.
    pub fx_px: f64,
    /// Focal length along `y`, pixels.
    pub fy_px: f64,
    /// Principal point, column, pixels.
    pub cx_px: f64,
    /// Principal point, row, pixels.
    pub cy_px: f64,
    /// How far (in pixels) a point may lie off its pixel's pinhole ray (lens distortion left
    /// in the cloud, rounding): the fast path widens its pixel mask by this much, so it never
    /// skips a point the full scan would select unless the cloud is off by more.
    pub ray_tolerance_px: f64,
}

impl Default for PinholeIntrinsics {
    /// The paper's class of ToF sensor (pmd pico flexx): 224 x 172 pixels, 62 x 45 deg.
    fn default() -> Self {
        Self::from_fov(224, 172, 62.0_f64.to_radians(), 45.0_f64.to_radians())
    }
}

impl PinholeIntrinsics {
    /// Intrinsics from the image size and the full fields of view (rad), principal point at
    /// the image centre.
    #[must_use]
    pub fn from_fov(
        width_px: u32,
        height_px: u32,
        fov_horizontal_rad: f64,
        fov_vertical_rad: f64,
    ) -> Self {
        let w = f64::from(width_px);
        let h = f64::from(height_px);
        Self {
            width_px,
            height_px,
            fx_px: 0.5 * w / (0.5 * fov_horizontal_rad).tan(),
            fy_px: 0.5 * h / (0.5 * fov_vertical_rad).tan(),
            cx_px: 0.5 * (w - 1.0),
            cy_px: 0.5 * (h - 1.0),
            ray_tolerance_px: 2.0,
        }
    }

    /// The ray of pixel `(u, v)`, with unit `z` component.
    #[must_use]
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [
            (u - self.cx_px) / self.fx_px,
            (v - self.cy_px) / self.fy_px,
            1.0,
        ]
    }

    /// Checks the values are usable (positive finite focal lengths, finite centre, tolerance
    /// finite and non-negative).
    ///
    /// # Errors
    /// [`CloudError::BadIntrinsics`] naming the field.
    pub fn validate(&self) -> Result<(), CloudError> {
        let bad = |field: &'static str, value: f64| Err(CloudError::BadIntrinsics { field, value });
        if !(self.fx_px.is_finite() && self.fx_px > 0.0) {
            return bad("fx_px", self.fx_px);
        }
        if !(self.fy_px.is_finite() && self.fy_px > 0.0) {
            return bad("fy_px", self.fy_px);
        }
        if !self.cx_px.is_finite() {
            return bad("cx_px", self.cx_px);
        }
        if !self.cy_px.is_finite() {
            return bad("cy_px", self.cy_px);
        }
        if !(self.ray_tolerance_px.is_finite() && self.ray_tolerance_px >= 0.0) {
            return bad("ray_tolerance_px", self.ray_tolerance_px);
        }
        Ok(())
    }
}
