//! Axis selection and the plane fit (paper, section IV-D), plain and robust.

use nalgebra::{Matrix3, Vector3};

use crate::cloud::{BLOCK, PinholeIntrinsics, PointCloud, Real};
use crate::eigen::symmetric_eigen3;
use crate::error::ConfigError;
use crate::estimate::SurfaceEstimate;

/// The tool axis `z_t` in the cloud's frame: a point and a unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    origin_m: Vector3<f64>,
    direction: Vector3<f64>,
}

impl Axis {
    /// An axis through `origin_m` (m) along `direction` (normalized here).
    ///
    /// # Errors
    /// [`ConfigError::Axis`] for a non-finite origin or a zero or non-finite direction.
    pub fn new(origin_m: Vector3<f64>, direction: Vector3<f64>) -> Result<Self, ConfigError> {
        if !origin_m.iter().all(|v| v.is_finite()) {
            return Err(ConfigError::Axis("origin is not finite"));
        }
        let norm = direction.norm();
        if !(norm.is_finite() && norm > 1e-12) {
            return Err(ConfigError::Axis("direction is zero or not finite"));
        }
        Ok(Self {
            origin_m,
            direction: direction / norm,
        })
    }

    /// The camera's optical axis: origin at the camera, direction `+z`.
    #[must_use]
    pub fn optical() -> Self {
        Self {
            origin_m: Vector3::zeros(),
            direction: Vector3::z(),
        }
    }

    /// The axis origin, m.
    #[must_use]
    pub fn origin_m(&self) -> Vector3<f64> {
        self.origin_m
    }

    /// The unit direction.
    #[must_use]
    pub fn direction(&self) -> Vector3<f64> {
        self.direction
    }
}

/// Which estimator to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Method {
    /// The paper's least-squares plane through every selected point.
    #[default]
    LeastSquares,
    /// Depth gate around the median depth, then trimmed least-squares refits.
    Robust,
}

/// Settings of the robust estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct RobustConfig {
    /// Half-width of the depth gate in robust standard deviations of the depth along the axis
    /// (`1.4826 MAD`); a tilted patch spreads in depth, and the gate widens with it.
    pub depth_gate_sigmas: f64,
    /// Smallest half-width of the depth gate, m.
    pub depth_gate_min_m: f64,
    /// Points farther from the plane than this many robust standard deviations of the
    /// residuals are dropped from the refit.
    pub trim_sigmas: f64,
    /// The trimming threshold never goes below this, m (a noise-free plane keeps all points).
    pub residual_floor_m: f64,
    /// Refits after the first, at most (they stop when the inlier set no longer changes).
    pub max_refits: usize,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            depth_gate_sigmas: 4.0,
            depth_gate_min_m: 0.02,
            trim_sigmas: 3.0,
            residual_floor_m: 1e-3,
            max_refits: 6,
        }
    }
}

/// Settings of the plane fit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct PlaneFitConfig {
    /// Radius of the selection cylinder around the tool axis, m. Assumption (the paper gives
    /// none): 5 cm, about 1400 points of a 224 x 172 frame at 0.5 m.
    pub radius_m: f64,
    /// The cylinder starts this far along the axis from its origin, m. The organized fast
    /// path profits from a positive value (points near the camera project everywhere).
    pub distance_min_m: f64,
    /// The cylinder ends this far along the axis, m (may be infinite: no fast path then).
    pub distance_max_m: f64,
    /// Fewer selected (robust: kept) points than this give an invalid estimate (at least 3).
    pub min_points: usize,
    /// `l1 / l2` below this is a line, not a plane: invalid.
    pub line_ratio_min: f64,
    /// Plain least squares or robust.
    pub method: Method,
    /// Settings of the robust method.
    pub robust: RobustConfig,
}

impl Default for PlaneFitConfig {
    fn default() -> Self {
        Self {
            radius_m: 0.05,
            distance_min_m: 0.0,
            distance_max_m: 10.0,
            min_points: 10,
            line_ratio_min: 1e-3,
            method: Method::LeastSquares,
            robust: RobustConfig::default(),
        }
    }
}

impl PlaneFitConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`ConfigError::OutOfRange`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |field, value: f64, expected| {
            Err(ConfigError::OutOfRange {
                field,
                value,
                expected,
            })
        };
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return err("radius_m", self.radius_m, "finite and > 0");
        }
        if !self.distance_min_m.is_finite() {
            return err("distance_min_m", self.distance_min_m, "finite");
        }
        if self.distance_max_m.is_nan() || self.distance_max_m <= self.distance_min_m {
            return err("distance_max_m", self.distance_max_m, "> distance_min_m");
        }
        if self.min_points < 3 {
            return err("min_points", self.min_points as f64, ">= 3");
        }
        if !(0.0..1.0).contains(&self.line_ratio_min) {
            return err("line_ratio_min", self.line_ratio_min, "in [0, 1)");
        }
        let r = &self.robust;
        for (field, value) in [
            ("robust.depth_gate_sigmas", r.depth_gate_sigmas),
            ("robust.depth_gate_min_m", r.depth_gate_min_m),
            ("robust.trim_sigmas", r.trim_sigmas),
            ("robust.residual_floor_m", r.residual_floor_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return err(field, value, "finite and > 0");
            }
        }
        Ok(())
    }
}

/// Why an estimate is not valid.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InvalidReason {
    /// Not enough valid points in the selection (robust: after gating and trimming).
    #[error("too few points: {found} in the selection, at least {required} needed")]
    TooFewPoints {
        /// Points found.
        found: usize,
        /// `min_points`.
        required: usize,
    },
    /// All selected points coincide.
    #[error("the selected points coincide")]
    Coincident,
    /// The points lie on a line (`l1 / l2` below `line_ratio_min`).
    #[error("the selected points lie on a line: l1/l2 = {line_ratio:e} < {limit:e}")]
    Collinear {
        /// `l1 / l2`.
        line_ratio: f64,
        /// `line_ratio_min`.
        limit: f64,
    },
    /// The data overflowed or is otherwise not finite.
    #[error("the fit is not finite (overflowing coordinates)")]
    NonFinite,
}

impl InvalidReason {
    /// A stable snake_case code (for JSON).
    #[must_use]
    pub fn code(&self) -> &'static str {
        match self {
            Self::TooFewPoints { .. } => "too_few_points",
            Self::Coincident => "coincident",
            Self::Collinear { .. } => "collinear",
            Self::NonFinite => "non_finite",
        }
    }
}

/// An invalid estimate: the reason and how many points the selection held.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{reason} ({points_selected} points selected)")]
pub struct Invalid {
    /// Why.
    pub reason: InvalidReason,
    /// Valid points inside the selection cylinder.
    pub points_selected: usize,
}

/// A valid fit: the estimate and its quality figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// The estimate (normal oriented so that `normal . axis_direction <= 0`).
    pub surface: SurfaceEstimate,
    /// Covariance eigenvalues `l0 <= l1 <= l2` of the used points, m^2.
    pub eigenvalues_m2: [f64; 3],
    /// `l1 / l2`: near 0 for a line, near 1 for a round patch.
    pub line_ratio: f64,
    /// Valid points inside the selection cylinder (robust: before gating and trimming).
    pub points_selected: usize,
    /// Whether the normal also faces the cloud's sensor origin,
    /// `normal . (sensor_origin - contact_point) >= 0`. False only for a surface nearly
    /// grazing the axis that passes between the sensor and the axis origin (see the crate
    /// docs): treat such an estimate with suspicion.
    pub faces_viewpoint: bool,
    /// Points the selection looked at (the whole cloud, or the fast path's pixel mask).
    pub points_visited: usize,
}

/// `|n . d|` at or below this means the axis lies in the plane (to rounding): the sensor's
/// side orients the normal, and `n . d` may then be up to this much positive.
pub const GRAZING: f64 = 1e-12;

/// Key of the fast path's cached pixel mask.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MaskKey {
    intrinsics: PinholeIntrinsics,
    axis: Axis,
    radius_m: f64,
    distance_min_m: f64,
    distance_max_m: f64,
}

/// The estimator, with its scratch memory: after the first frames (warm-up) a fit allocates
/// nothing on the heap.
#[derive(Debug, Clone)]
pub struct PlaneFitter {
    config: PlaneFitConfig,
    pts: Vec<[f64; 3]>,
    depth: Vec<f64>,
    work: Vec<f64>,
    inlier: Vec<bool>,
    mask_key: Option<MaskKey>,
    /// Per image row, the half-open range of point indices that can be selected.
    mask: Vec<(usize, usize)>,
    mask_len: usize,
    /// Keeps the touch-ahead loads of the fast path alive.
    sink: u64,
}

/// Plane moments: point count, mean and covariance (normalized by the count).
#[derive(Debug, Clone, Copy)]
struct Moments {
    n: usize,
    mean: Vector3<f64>,
    cov: Matrix3<f64>,
}

/// Two passes in f64: the mean, then the covariance of the centred points, so the
/// noise-level variance never cancels against the squared distance from the origin.
fn moments(pts: &[[f64; 3]], keep: Option<&[bool]>) -> Moments {
    let kept = |i: usize| keep.is_none_or(|k| k[i]);
    let mut n = 0usize;
    let mut s = [0.0f64; 3];
    for (i, p) in pts.iter().enumerate() {
        if kept(i) {
            n += 1;
            s[0] += p[0];
            s[1] += p[1];
            s[2] += p[2];
        }
    }
    let inv = 1.0 / n.max(1) as f64;
    let m = [s[0] * inv, s[1] * inv, s[2] * inv];
    let mut c = [0.0f64; 6];
    for (i, p) in pts.iter().enumerate() {
        if kept(i) {
            let (x, y, z) = (p[0] - m[0], p[1] - m[1], p[2] - m[2]);
            c[0] += x * x;
            c[1] += x * y;
            c[2] += x * z;
            c[3] += y * y;
            c[4] += y * z;
            c[5] += z * z;
        }
    }
    let c = c.map(|v| v * inv);
    Moments {
        n,
        mean: Vector3::from(m),
        cov: Matrix3::new(c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5]),
    }
}

/// Median of `v` (the upper one for an even count), reordering it. `v` is not empty.
fn median(v: &mut [f64]) -> f64 {
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

impl PlaneFitter {
    /// A fitter with validated settings.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first bad setting.
    pub fn new(config: PlaneFitConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            pts: Vec::new(),
            depth: Vec::new(),
            work: Vec::new(),
            inlier: Vec::new(),
            mask_key: None,
            mask: Vec::new(),
            mask_len: 0,
            sink: 0,
        })
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &PlaneFitConfig {
        &self.config
    }

    /// Fits the surface where `axis` meets `cloud`.
    ///
    /// With `intrinsics` given for an organized cloud of the same size, only the pixels whose
    /// ray can enter the selection cylinder are visited (the mask is computed once and kept
    /// while the axis, radius and intrinsics stay the same); otherwise every point is. Both
    /// paths apply the same per-point test, so they select the same points.
    ///
    /// # Errors
    /// [`Invalid`] with the reason when no plane can be estimated.
    pub fn fit<T: Real>(
        &mut self,
        cloud: &PointCloud<T>,
        axis: &Axis,
        intrinsics: Option<&PinholeIntrinsics>,
    ) -> Result<Fit, Invalid> {
        let visited = self.select(cloud, axis, intrinsics);
        let selected = self.pts.len();
        let invalid = |reason| Invalid {
            reason,
            points_selected: selected,
        };
        let min = self.config.min_points;
        if selected < min {
            return Err(invalid(InvalidReason::TooFewPoints {
                found: selected,
                required: min,
            }));
        }
        let m = match self.config.method {
            Method::LeastSquares => moments(&self.pts, None),
            Method::Robust => self.robust_moments().map_err(invalid)?,
        };
        self.finish(m, axis, cloud.sensor_origin_m(), selected, visited)
            .map_err(invalid)
    }

    /// Fills `pts`/`depth` with the selected points; returns the points visited.
    fn select<T: Real>(
        &mut self,
        cloud: &PointCloud<T>,
        axis: &Axis,
        intrinsics: Option<&PinholeIntrinsics>,
    ) -> usize {
        self.pts.clear();
        self.depth.clear();
        let c = &self.config;
        let o = [axis.origin_m.x, axis.origin_m.y, axis.origin_m.z];
        let d = [axis.direction.x, axis.direction.y, axis.direction.z];
        let r2 = c.radius_m * c.radius_m;
        let (t0, t1) = (c.distance_min_m, c.distance_max_m);
        let usable = intrinsics.filter(|k| {
            cloud.is_organized()
                && k.width_px as usize == cloud.width()
                && k.height_px as usize == cloud.height()
                && c.distance_max_m.is_finite()
                && k.validate().is_ok()
        });
        let points = cloud.points();
        let Some(k) = usable else {
            select_slice(points, o, d, r2, t0, t1, &mut self.pts, &mut self.depth);
            return points.len();
        };
        let key = MaskKey {
            intrinsics: *k,
            axis: *axis,
            radius_m: c.radius_m,
            distance_min_m: t0,
            distance_max_m: t1,
        };
        if self.mask_key != Some(key) {
            build_mask(&key, &mut self.mask);
            self.mask_len = self.mask.iter().map(|(a, b)| b - a).sum();
            self.mask_key = Some(key);
        }
        // Touch one point per cache line of the row two ahead, so its memory misses overlap
        // with this row's work (a cold frame is latency bound: rows are short streams).
        let mut sink = 0u64;
        for (i, &(a, b)) in self.mask.iter().enumerate() {
            if let Some(&(na, nb)) = self.mask.get(i + 2) {
                for p in points[na..nb].iter().step_by(5) {
                    sink = sink.wrapping_add(p[0].to_f64().to_bits());
                }
            }
            select_slice(
                &points[a..b],
                o,
                d,
                r2,
                t0,
                t1,
                &mut self.pts,
                &mut self.depth,
            );
        }
        self.sink = self.sink.wrapping_add(sink);
        self.mask_len
    }

    fn robust_moments(&mut self) -> Result<Moments, InvalidReason> {
        let rc = self.config.robust;
        let min = self.config.min_points;
        // Depth gate around the median depth along the axis (flying pixels and multipath
        // returns lie at wrong depths along the cylinder).
        self.work.clear();
        self.work.extend_from_slice(&self.depth);
        let med = median(&mut self.work);
        for (w, t) in self.work.iter_mut().zip(&self.depth) {
            *w = (t - med).abs();
        }
        let mad = median(&mut self.work);
        let gate = (rc.depth_gate_sigmas * 1.4826 * mad).max(rc.depth_gate_min_m);
        self.inlier.clear();
        self.inlier
            .extend(self.depth.iter().map(|t| (t - med).abs() <= gate));
        let mut kept = self.inlier.iter().filter(|&&k| k).count();
        if kept < min {
            return Err(InvalidReason::TooFewPoints {
                found: kept,
                required: min,
            });
        }
        let mut m = moments(&self.pts, Some(&self.inlier));
        for _ in 0..rc.max_refits {
            let normal = symmetric_eigen3(&m.cov).smallest_vector();
            if !normal.iter().all(|v| v.is_finite()) {
                return Err(InvalidReason::NonFinite);
            }
            let res = |p: &[f64; 3]| {
                ((p[0] - m.mean.x) * normal.x
                    + (p[1] - m.mean.y) * normal.y
                    + (p[2] - m.mean.z) * normal.z)
                    .abs()
            };
            self.work.clear();
            for (p, &k) in self.pts.iter().zip(&self.inlier) {
                if k {
                    self.work.push(res(p));
                }
            }
            let sigma = 1.4826 * median(&mut self.work);
            let thr = (rc.trim_sigmas * sigma).max(rc.residual_floor_m);
            // Every selected point may come back: the depth gate was only a first guess.
            let mut changed = false;
            kept = 0;
            for (p, k) in self.pts.iter().zip(self.inlier.iter_mut()) {
                let keep = res(p) <= thr;
                changed |= keep != *k;
                *k = keep;
                kept += usize::from(keep);
            }
            if kept < min {
                return Err(InvalidReason::TooFewPoints {
                    found: kept,
                    required: min,
                });
            }
            if !changed {
                break;
            }
            m = moments(&self.pts, Some(&self.inlier));
        }
        Ok(m)
    }

    /// Mean of `((p - c) . n)^2` over the used points.
    fn mean_squared_residual(&self, m: &Moments, n: &Vector3<f64>) -> f64 {
        let robust = self.config.method == Method::Robust;
        let mut s = 0.0;
        for (i, p) in self.pts.iter().enumerate() {
            if !robust || self.inlier[i] {
                let r = (p[0] - m.mean.x) * n.x + (p[1] - m.mean.y) * n.y + (p[2] - m.mean.z) * n.z;
                s += r * r;
            }
        }
        s / m.n.max(1) as f64
    }

    fn finish(
        &self,
        m: Moments,
        axis: &Axis,
        sensor: [f64; 3],
        selected: usize,
        visited: usize,
    ) -> Result<Fit, InvalidReason> {
        if !(m.mean.iter().all(|v| v.is_finite()) && m.cov.iter().all(|v| v.is_finite())) {
            return Err(InvalidReason::NonFinite);
        }
        let e = symmetric_eigen3(&m.cov);
        let [_, l1, l2] = e.values.map(|l| l.max(0.0));
        // Spread below the rounding of the coordinates: all points are one.
        let resolution = 64.0 * f64::EPSILON * m.mean.amax();
        if l2.sqrt() <= resolution {
            return Err(InvalidReason::Coincident);
        }
        let line_ratio = l1 / l2;
        if line_ratio < self.config.line_ratio_min {
            return Err(InvalidReason::Collinear {
                line_ratio,
                limit: self.config.line_ratio_min,
            });
        }
        let mut normal = e.smallest_vector().normalize();
        // l0 as the mean squared residual `n^T S n`, from the points: the Rayleigh quotient of
        // the computed vector is accurate to rounding of the residuals, where the eigenvalue
        // itself is only accurate to `eps l2` (its square root, the RMS, to 1e-10 m).
        let l0 = self.mean_squared_residual(&m, &normal).min(l1);
        let d = axis.direction;
        let c = m.mean;
        let to_sensor = Vector3::from(sensor) - c;
        let nd = normal.dot(&d);
        // The paper's rule: the normal points back along the axis. When the axis lies in the
        // plane (to rounding) that rule is silent and the sensor's side decides.
        let grazing = nd.abs() <= GRAZING;
        if (!grazing && nd > 0.0) || (grazing && normal.dot(&to_sensor) < 0.0) {
            normal = -normal;
        }
        if !normal.iter().all(|v| v.is_finite()) {
            return Err(InvalidReason::NonFinite);
        }
        Ok(Fit {
            surface: SurfaceEstimate {
                contact_point_m: c,
                normal,
                distance_m: (c - axis.origin_m).dot(&d),
                points_used: m.n,
                rms_residual_m: l0.sqrt(),
                curvature: l0 / (l0 + l1 + l2),
            },
            eigenvalues_m2: [l0, l1, l2],
            line_ratio,
            points_selected: selected,
            faces_viewpoint: normal.dot(&to_sensor) >= 0.0,
            points_visited: visited,
        })
    }
}

/// The per-point test: depth along the axis within `[t0, t1]`, distance from the axis at
/// most `sqrt(r2)`, in the cloud's own precision (`f32` clouds are tested in `f32`: a
/// decision can differ from an `f64` test only for points within about 1e-6 m of the
/// cylinder's surface). NaN and infinite points fail the comparisons and are skipped for
/// free. Blocks of 32 points are tested without branches into a bit mask, then the kept
/// ones are copied out in `f64` (1.5x faster than a branch per point, measured).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn select_slice<T: Real>(
    points: &[[T; 3]],
    o: [f64; 3],
    d: [f64; 3],
    r2: f64,
    t0: f64,
    t1: f64,
    out: &mut Vec<[f64; 3]>,
    depth: &mut Vec<f64>,
) {
    for chunk in points.chunks(BLOCK) {
        let mut mask = T::select_mask(chunk, o, d, r2, t0, t1);
        while mask != 0 {
            let p = &chunk[mask.trailing_zeros() as usize];
            mask &= mask - 1;
            out.push([p[0].to_f64(), p[1].to_f64(), p[2].to_f64()]);
            depth.push(T::depth(p, o, d));
        }
    }
}

/// Squared distance between segments `p0 + s (p1 - p0)` and `q0 + t (q1 - q0)`,
/// `s, t in [0, 1]` (Ericson, Real-Time Collision Detection, 5.1.9).
fn segment_distance2(
    p0: Vector3<f64>,
    p1: Vector3<f64>,
    q0: Vector3<f64>,
    q1: Vector3<f64>,
) -> f64 {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let eps = 1e-300;
    let (s, t);
    if a <= eps && e <= eps {
        return r.dot(&r);
    }
    if a <= eps {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s0 = if denom > 0.0 {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    let gap = (p0 + d1 * s) - (q0 + d2 * t);
    gap.dot(&gap)
}

/// The pixels whose ray can meet the selection cylinder, as one index range per image row.
///
/// A selected point lies in the cylinder segment, so its depth `z` is within the segment's
/// `z` extent and its pixel ray passes within `radius` of the axis segment, plus the ray
/// tolerance (a point off its ray by `tol` pixels is `z |r| tol / f` metres off it).
fn build_mask(key: &MaskKey, mask: &mut Vec<(usize, usize)>) {
    mask.clear();
    let k = &key.intrinsics;
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let o = key.axis.origin_m;
    let d = key.axis.direction;
    let a0 = o + d * key.distance_min_m;
    let a1 = o + d * key.distance_max_m;
    let lateral = key.radius_m * (1.0 - d.z * d.z).max(0.0).sqrt();
    let z_lo = (a0.z.min(a1.z) - lateral).max(0.0);
    let z_hi = a0.z.max(a1.z) + lateral;
    if z_hi.is_nan() || z_hi <= 0.0 {
        return;
    }
    let angle_tol = k.ray_tolerance_px / k.fx_px.min(k.fy_px);
    // Depth pieces growing by 25%: on each, the tolerance at its far end bounds the
    // tolerance anywhere on it, without inflating near pixels by the far end's margin.
    let mut pieces = [(0.0f64, 0.0f64); 48];
    let mut count = 0usize;
    let mut z = z_lo;
    if z < 0.01 {
        pieces[0] = (z, 0.01f64.min(z_hi));
        count = 1;
        z = 0.01;
    }
    while z < z_hi && count < pieces.len() {
        let next = if count + 1 == pieces.len() {
            z_hi
        } else {
            (z * 1.25).min(z_hi)
        };
        pieces[count] = (z, next);
        count += 1;
        z = next;
    }
    let pieces = &pieces[..count];
    for v in 0..h {
        let (mut first, mut last) = (usize::MAX, 0usize);
        for u in 0..w {
            let r = Vector3::from(k.ray(u as f64, v as f64));
            let slope = r.norm() * angle_tol;
            let hit = pieces.iter().any(|&(za, zb)| {
                let reach = key.radius_m + zb * slope + 1e-9;
                segment_distance2(r * za, r * zb, a0, a1) <= reach * reach
            });
            if hit {
                first = first.min(u);
                last = u;
            }
        }
        if first != usize::MAX {
            mask.push((v * w + first, v * w + last + 1));
        }
    }
}

/// One-shot fit with a fresh [`PlaneFitter`] and no fast path (allocates: keep a fitter
/// for a stream of frames).
///
/// # Errors
/// [`FitError::Config`] for a bad setting, [`FitError::Invalid`] when no plane can be
/// estimated.
pub fn fit_plane<T: Real>(
    cloud: &PointCloud<T>,
    axis: &Axis,
    config: &PlaneFitConfig,
) -> Result<Fit, FitError> {
    let mut f = PlaneFitter::new(*config)?;
    Ok(f.fit(cloud, axis, None)?)
}

/// Error of [`fit_plane`]: a bad setting, or an invalid estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// A setting is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// No plane could be estimated.
    #[error(transparent)]
    Invalid(#[from] Invalid),
}
