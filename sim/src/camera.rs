//! The simulated time-of-flight camera.
//!
//! A pinhole camera (`width_px x height_px`, fields of view from the vehicle's `camera`
//! section) on the tool frame casts one ray per pixel against the environment. Its output is
//! an organized cloud in the camera frame (`z_c` forward, `x_c` right, `y_c` down), row-major,
//! with NaN for invalid pixels, as PCL and ToF drivers write it. Sensor junk is modelled on
//! purpose, because the perception crate must survive it:
//!
//! - **range noise**: Gaussian along the ray, `sigma = range_noise_m + range_noise_rel * d`;
//! - **invalid pixels**: NaN with probability `invalid_probability`, and wherever the ray
//!   misses or the range is outside `[range_min_m, range_max_m]`;
//! - **flying pixels**: at depth edges (a 4-neighbour more than `edge_threshold_m` farther or
//!   nearer), with probability `flying_probability` the pixel takes a depth between the two
//!   sides, as real ToF pixels do when they integrate both.

use nalgebra::{Matrix3, Vector3};
use omav_model::Vehicle;
use serde::{Deserialize, Serialize};

use crate::environment::Environment;
use crate::rng::Rng;

/// Noise settings of the ToF camera (geometry comes from the vehicle's `camera` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TofNoiseConfig {
    /// Constant part of the range noise, m (1 sigma).
    pub range_noise_m: f64,
    /// Range noise per metre of range.
    pub range_noise_rel: f64,
    /// Probability that a pixel is invalid (NaN).
    pub invalid_probability: f64,
    /// Probability that an edge pixel becomes a flying pixel.
    pub flying_probability: f64,
    /// Depth jump that makes an edge, m.
    pub edge_threshold_m: f64,
}

impl Default for TofNoiseConfig {
    fn default() -> Self {
        // pmd pico flexx class: about 1 % of range, a few percent dropouts.
        Self {
            range_noise_m: 0.002,
            range_noise_rel: 0.005,
            invalid_probability: 0.02,
            flying_probability: 0.5,
            edge_threshold_m: 0.05,
        }
    }
}

/// One frame of the ToF camera.
#[derive(Debug, Clone, PartialEq)]
pub struct TofFrame {
    /// Time of the frame, s.
    pub time_s: f64,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Points in the camera frame, row-major, m; NaN for invalid pixels.
    pub points_m: Vec<[f32; 3]>,
    /// Pinhole focal lengths `(fx, fy)` and principal point `(cx, cy)`, pixels.
    pub intrinsics: [f64; 4],
}

impl TofFrame {
    /// Number of valid (finite) points.
    #[must_use]
    pub fn valid_count(&self) -> usize {
        self.points_m
            .iter()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .count()
    }
}

/// The camera with its precomputed pixel rays.
#[derive(Debug, Clone)]
pub struct TofCamera {
    width: usize,
    height: usize,
    rays_c: Vec<Vector3<f64>>,
    intrinsics: [f64; 4],
    range_min_m: f64,
    range_max_m: f64,
    /// Rotation `R_bc`.
    r_bc: Matrix3<f64>,
    /// Camera origin in the body frame relative to the body origin, m.
    p_bc: Vector3<f64>,
    noise: TofNoiseConfig,
    rng: Rng,
    depth: Vec<f64>,
    /// Frame period, s.
    pub period_s: f64,
}

impl TofCamera {
    /// The camera of `vehicle`, with its noise model and a seed.
    #[must_use]
    pub fn new(vehicle: &Vehicle, noise: TofNoiseConfig, seed: u64) -> Self {
        let c = &vehicle.camera;
        let (w, h) = (c.width_px as usize, c.height_px as usize);
        let fx = 0.5 * w as f64 / (0.5 * c.fov_horizontal_rad).tan();
        let fy = 0.5 * h as f64 / (0.5 * c.fov_vertical_rad).tan();
        let (cx, cy) = (0.5 * w as f64, 0.5 * h as f64);
        let mut rays_c = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let x = (u as f64 + 0.5 - cx) / fx;
                let y = (v as f64 + 0.5 - cy) / fy;
                rays_c.push(Vector3::new(x, y, 1.0).normalize());
            }
        }
        Self {
            width: w,
            height: h,
            rays_c,
            intrinsics: [fx, fy, cx, cy],
            range_min_m: c.range_min_m,
            range_max_m: c.range_max_m,
            r_bc: vehicle.camera_rotation_body(),
            p_bc: vehicle.camera_position_body_m(),
            noise,
            rng: Rng::new(seed),
            depth: vec![f64::NAN; w * h],
            period_s: 1.0 / c.rate_hz,
        }
    }

    /// Camera pose in the world from the body origin's pose: `(R_Wc, p_Wc)`.
    #[must_use]
    pub fn pose_world(
        &self,
        r_wb: &Matrix3<f64>,
        origin_w: &Vector3<f64>,
    ) -> (Matrix3<f64>, Vector3<f64>) {
        (r_wb * self.r_bc, origin_w + r_wb * self.p_bc)
    }

    /// Renders a frame with the body origin at `origin_w` and attitude `r_wb`.
    pub fn render(
        &mut self,
        env: &Environment,
        time_s: f64,
        r_wb: &Matrix3<f64>,
        origin_w: &Vector3<f64>,
    ) -> TofFrame {
        let (r_wc, p_wc) = self.pose_world(r_wb, origin_w);
        // Ray casting is deterministic and independent per pixel: split it over two threads.
        // The noise pass below stays sequential, so a seeded frame is the same either way.
        let (range_min, range_max) = (self.range_min_m, self.range_max_m);
        let cast = |rays: &[Vector3<f64>], depth: &mut [f64]| {
            for (ray, d) in rays.iter().zip(depth.iter_mut()) {
                let dir_w = r_wc * ray;
                *d = match env.cast_ray(&p_wc, &dir_w, range_max) {
                    Some(hit) if hit.distance_m >= range_min => hit.distance_m,
                    _ => f64::NAN,
                };
            }
        };
        let half = self.rays_c.len() / 2;
        let (rays_a, rays_b) = self.rays_c.split_at(half);
        let (depth_a, depth_b) = self.depth.split_at_mut(half);
        std::thread::scope(|s| {
            s.spawn(|| cast(rays_b, depth_b));
            cast(rays_a, depth_a);
        });
        let (w, h) = (self.width, self.height);
        let mut points = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let k = v * w + u;
                let mut d = self.depth[k];
                if d.is_finite() && self.noise.flying_probability > 0.0 {
                    // Largest depth jump to a 4-neighbour.
                    let mut other = f64::NAN;
                    let mut jump = 0.0;
                    for (du, dv) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                        let (uu, vv) = (u as i64 + du, v as i64 + dv);
                        if uu < 0 || vv < 0 || uu >= w as i64 || vv >= h as i64 {
                            continue;
                        }
                        let dn = self.depth[vv as usize * w + uu as usize];
                        let j = if dn.is_finite() { (dn - d).abs() } else { 0.0 };
                        if j > jump {
                            jump = j;
                            other = dn;
                        }
                    }
                    if jump > self.noise.edge_threshold_m
                        && self.rng.chance(self.noise.flying_probability)
                    {
                        d += (other - d) * self.rng.uniform();
                    }
                }
                if d.is_finite() {
                    d += (self.noise.range_noise_m + self.noise.range_noise_rel * d)
                        * self.rng.normal();
                }
                if self.rng.chance(self.noise.invalid_probability) {
                    d = f64::NAN;
                }
                let p = if d.is_finite() {
                    let r = self.rays_c[k] * d;
                    [r.x as f32, r.y as f32, r.z as f32]
                } else {
                    [f32::NAN; 3]
                };
                points.push(p);
            }
        }
        TofFrame {
            time_s,
            width: w,
            height: h,
            points_m: points,
            intrinsics: self.intrinsics,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::{ContactParams, ShapeConfig, SurfaceConfig};
    use std::path::Path;

    fn wall_env(x: f64) -> Environment {
        Environment::new(
            &[SurfaceConfig {
                name: "wall".into(),
                shape: ShapeConfig::Wall {
                    point_m: [x, 0.0, 0.0],
                    normal: [-1.0, 0.0, 0.0],
                },
                contact: ContactParams::default(),
                force_sensor: false,
            }],
            Path::new("."),
        )
        .unwrap()
    }

    #[test]
    fn clean_frame_of_a_wall_lies_on_the_wall() {
        let v = Vehicle::bodie2019();
        let noise = TofNoiseConfig {
            range_noise_m: 0.0,
            range_noise_rel: 0.0,
            invalid_probability: 0.0,
            flying_probability: 0.0,
            edge_threshold_m: 0.05,
        };
        let mut cam = TofCamera::new(&v, noise, 1);
        let env = wall_env(2.0);
        let r = Matrix3::identity();
        let o = Vector3::new(0.0, 0.0, 1.0);
        let f = cam.render(&env, 0.0, &r, &o);
        assert_eq!(f.points_m.len(), 224 * 172);
        assert_eq!(f.valid_count(), 224 * 172);
        let (r_wc, p_wc) = cam.pose_world(&r, &o);
        for p in f.points_m.iter().step_by(97) {
            let pc = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let pw = r_wc * pc + p_wc;
            assert!((pw.x - 2.0).abs() < 1e-5, "point off the wall: {pw:?}");
        }
    }

    #[test]
    fn invalid_pixels_appear_at_the_configured_rate() {
        let v = Vehicle::bodie2019();
        let noise = TofNoiseConfig {
            invalid_probability: 0.05,
            flying_probability: 0.0,
            ..TofNoiseConfig::default()
        };
        let mut cam = TofCamera::new(&v, noise, 3);
        let f = cam.render(
            &wall_env(2.0),
            0.0,
            &Matrix3::identity(),
            &Vector3::new(0.0, 0.0, 1.0),
        );
        let share = 1.0 - f.valid_count() as f64 / f.points_m.len() as f64;
        // 38 528 Bernoulli trials: standard error 0.0011.
        assert!((share - 0.05).abs() < 0.005, "invalid share {share}");
    }

    #[test]
    fn flying_pixels_appear_at_depth_edges() {
        let v = Vehicle::bodie2019();
        // A box in front of a far wall makes a depth edge.
        let env = Environment::new(
            &[
                SurfaceConfig {
                    name: "far".into(),
                    shape: ShapeConfig::Wall {
                        point_m: [3.0, 0.0, 0.0],
                        normal: [-1.0, 0.0, 0.0],
                    },
                    contact: ContactParams::default(),
                    force_sensor: false,
                },
                SurfaceConfig {
                    name: "box".into(),
                    shape: ShapeConfig::Box {
                        center_m: [1.5, 0.5, 1.0],
                        half_extents_m: [0.05, 0.5, 2.0],
                        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
                    },
                    contact: ContactParams::default(),
                    force_sensor: false,
                },
            ],
            Path::new("."),
        )
        .unwrap();
        let clean = TofNoiseConfig {
            range_noise_m: 0.0,
            range_noise_rel: 0.0,
            invalid_probability: 0.0,
            flying_probability: 1.0,
            edge_threshold_m: 0.05,
        };
        let mut cam = TofCamera::new(&v, clean, 4);
        let f = cam.render(
            &env,
            0.0,
            &Matrix3::identity(),
            &Vector3::new(0.0, 0.0, 1.0),
        );
        let (r_wc, p_wc) = cam.pose_world(&Matrix3::identity(), &Vector3::new(0.0, 0.0, 1.0));
        // Points neither on the box face (x = 1.45) nor on the far wall (x = 3).
        let flying = f
            .points_m
            .iter()
            .filter(|p| {
                let pw = r_wc * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) + p_wc;
                (pw.x - 1.45).abs() > 0.01 && (pw.x - 3.0).abs() > 0.01
            })
            .count();
        // The edge (world y = 0) is an image row: one line of 224 pixels on each side of it, all
        // flying at probability 1, none elsewhere.
        assert!(flying > 400 && flying <= 2 * 224, "{flying} flying pixels");
    }
}
