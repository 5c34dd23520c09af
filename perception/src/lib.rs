//! # omav-perception
//!
//! Surface normal and distance from time-of-flight point clouds, section IV-D of Bodie et al.,
//! *An Omnidirectional Aerial Manipulation Platform for Contact-Based Inspection* (RSS 2019),
//! with readers and writers for the files ToF users have (PCD, PLY). Depends on nalgebra and
//! thiserror only, so any robot can import it.
//!
//! ## The method (IV-D)
//! The contact point `C_t^0` is where the tool axis `z_t` meets the surface. With the axis
//! through `o` along the unit `d` (camera frame), the selection `A_t^0` is the set of valid
//! points `p` in the cylinder of radius `R` around the axis:
//! ```text
//! t(p) = (p - o) . d,   |(p - o) - t(p) d| <= R,   t_min <= t(p) <= t_max        (IV-D.1)
//! c    = (1/N) sum_{p in A} p                          contact point             (IV-D.2)
//! S    = (1/N) sum_{p in A} (p - c)(p - c)^T = sum_k l_k v_k v_k^T, l0 <= l1 <= l2 (IV-D.3)
//! n    = v0, flipped when n . d > 0                    normal toward the sensor  (IV-D.4)
//! dist = (c - o) . d                                   distance along the axis   (IV-D.5)
//! ```
//! `n` minimizes `sum ((p - c) . n)^2` (the least-squares plane), so the RMS residual is
//! `sqrt(l0)`; the surface variation `l0 / (l0 + l1 + l2)` and the line ratio `l1 / l2`
//! (near 0 when the points lie on a line) are reported with it. `S` is computed in `f64` in
//! two passes (mean, then centred products): the single-pass `E[p p^T] - c c^T`, above all in
//! `f32`, cancels the millimetre-level variance against the metre-level mean and gives wrong
//! normals. The 3x3 eigenproblem is solved by Jacobi rotations ([`eigen`]), accurate when
//! `l1 ~ l2` (a round patch), where closed forms lose the vectors. Too few points, coincident
//! or collinear points, and overflow give an [`Invalid`] estimate with its [`InvalidReason`],
//! never NaN.
//!
//! **Orientation.** The paper flips `n` when `n . z_t > 0`; when `n . d` is exactly zero the
//! side of the cloud's sensor origin `s` decides. Both rules agree unless the surface passes
//! between the sensor and the axis origin at a grazing angle (`|n . d| t < n . (o - s)`, e.g.
//! within 3.4 deg of the axis for a sensor 3 cm off the axis and a surface 0.5 m away);
//! [`Fit::faces_viewpoint`] reports that case.
//!
//! ## Robust mode
//! Flying pixels and multipath returns sit at wrong depths along the cylinder. Their depth
//! spread is metres against the patch's centimetres, so 2-4% of them tip the least-squares
//! plane over (tests/robust.rs, 100 frames with 2-4% junk at 0.1-4 m: least squares off by
//! 73 deg on average and never better than 42 deg). [`Method::Robust`]:
//! 1. depth gate: keep `|t(p) - median(t)| <= max(k_g 1.4826 MAD(t), g_min)`;
//! 2. least-squares plane on the kept points;
//! 3. trim: keep the selected points with `|(p - c) . n| <= max(k_t 1.4826 median|r|, r_min)`,
//!    refit, until the kept set no longer changes (at most `max_refits` times).
//!
//! It is deterministic (no sampling) and, on clean data, drops only the Gaussian tails beyond
//! `3 sigma`, so it is as accurate as least squares (tested: RMS normal error 0.319 deg
//! against 0.317 deg on clean frames; worst 0.51 deg with the junk above).
//!
//! ## Fast path for organized frames
//! With [`PinholeIntrinsics`] and a finite cylinder, only pixels whose ray can enter the
//! cylinder segment are read (a per-row mask computed once per axis), instead of the whole
//! frame: for a cold 224 x 172 frame most of the cost is memory traffic. The mask is
//! conservative by `ray_tolerance_px`; the per-point test is the same on both paths, so they
//! select the same points (tested). Building the mask takes about 4 ms: it is kept until
//! the axis, radius, depth range or intrinsics change (a tool axis is rigid on the camera).
//! The mask only pays when the cylinder starts away from the camera (`distance_min_m`):
//! near the camera a 5 cm cylinder covers most of the image.
//!
//! ## Stream filter
//! [`SurfaceFilter`] gates 5 Hz estimates on normal and distance jumps and smooths the
//! accepted ones with an exactly discretized first-order filter (see [`filter`]).
//!
//! ## Example
//! ```
//! use nalgebra::Vector3;
//! use omav_perception::{Axis, Method, PlaneFitConfig, PlaneFitter, PointCloud};
//!
//! // A wall 0.5 m ahead, tilted 20 deg about y, sampled on a grid, plus 3% flying pixels.
//! let tilt = 20f64.to_radians();
//! let mut pts = Vec::new();
//! for i in -30..=30 {
//!     for j in -30..=30 {
//!         let (x, y) = (i as f64 * 0.002, j as f64 * 0.002);
//!         pts.push([x, y, 0.5 + x * tilt.tan()]);
//!     }
//! }
//! for k in 0..110 {
//!     pts[k * 31] = [0.0, 0.0, 1.0 + 0.02 * k as f64];
//! }
//! let cloud = PointCloud::unorganized(pts);
//! let truth = Vector3::new(tilt.sin(), 0.0, -tilt.cos());
//! let mut robust = PlaneFitter::new(PlaneFitConfig { method: Method::Robust, ..Default::default() }).unwrap();
//! let fit = robust.fit(&cloud, &Axis::optical(), None).unwrap();
//! assert!(fit.surface.normal.angle(&truth) < 1e-6);
//! assert!((fit.surface.distance_m - 0.5).abs() < 1e-3);
//! // Plain least squares is thrown by the same junk.
//! let mut plain = PlaneFitter::new(PlaneFitConfig::default()).unwrap();
//! let bad = plain.fit(&cloud, &Axis::optical(), None).unwrap();
//! assert!(bad.surface.normal.angle(&truth) > 10f64.to_radians());
//! ```
//!
//! ## Limits
//! - One plane per frame: on an edge or a strongly curved patch the least-squares plane
//!   averages the faces; `curvature` and `rms_residual_m` show it, nothing splits them.
//! - Robust mode needs a majority of the selection on the surface (the median is its
//!   anchor): half the cylinder on a nearer object is not recovered.
//! - The fast path assumes points lie on their pinhole pixel rays within
//!   `ray_tolerance_px` (a cloud back-projected from the depth image, as PCL and the sensor
//!   SDKs make them); for a distorted cloud widen it or pass no intrinsics.
//! - Readers take `x y z` only (colours, normals, intensity are skipped), little-endian PCD
//!   binary (PCL writes host order, little-endian on every platform it supports).

#![warn(missing_docs)]

pub mod cloud;
pub mod eigen;
pub mod error;
mod estimate;
pub mod filter;
pub mod fit;
mod lzf;
pub mod pcd;
pub mod ply;
pub mod synthetic;

use std::path::Path;

pub use cloud::{PinholeIntrinsics, PointCloud, Real};
pub use error::{CloudError, ConfigError, LzfError, PcdError, PlyError, ReadError};
pub use estimate::SurfaceEstimate;
pub use filter::{FilterConfig, FilterStatus, SurfaceFilter};
pub use fit::{
    Axis, Fit, FitError, Invalid, InvalidReason, Method, PlaneFitConfig, PlaneFitter, RobustConfig,
    fit_plane,
};
pub use pcd::{PcdEncoding, read_pcd, write_pcd};
pub use ply::{PlyEncoding, read_ply, write_ply};

/// Reads a PCD or PLY cloud from its bytes, telling them apart by content (`ply` magic line;
/// a PCD header starts with `#`, `VERSION`, `FIELDS` or, in v0.5, `COLUMNS`).
///
/// # Errors
/// [`ReadError::UnknownFormat`], or the format's error.
pub fn read_cloud<T: Real>(bytes: &[u8]) -> Result<PointCloud<T>, ReadError> {
    let start = bytes.trim_ascii_start();
    if start.starts_with(b"ply") {
        return Ok(read_ply(bytes)?);
    }
    let upper: Vec<u8> = start.iter().take(8).map(u8::to_ascii_uppercase).collect();
    let pcd_keys: [&[u8]; 3] = [b"VERSION", b"FIELDS", b"COLUMNS"];
    if start.starts_with(b"#") || pcd_keys.iter().any(|k| upper.starts_with(k)) {
        return Ok(read_pcd(bytes)?);
    }
    Err(ReadError::UnknownFormat {
        start: String::from_utf8_lossy(&bytes[..bytes.len().min(16)]).into_owned(),
    })
}

/// Reads a PCD or PLY file ([`read_cloud`] on its contents).
///
/// # Errors
/// [`ReadError::Io`] when the file cannot be read, else as [`read_cloud`].
pub fn read_file<T: Real>(path: impl AsRef<Path>) -> Result<PointCloud<T>, ReadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_cloud(&bytes)
}
