//! The environment: surfaces the tool tip can touch and the ToF camera can see, with a penalty
//! contact model and regularized Coulomb friction. Geometry queries use parry3d, except the
//! tool tip's distance from a wall, which is the plane's exact signed distance
//! `s = n . (x - p)` (parry's half-space projection to rounding, and cheaper: the contact
//! query runs at every RK4 stage); a box is skipped without a query when the tip is farther
//! than its radius from the box's bounding sphere.
//!
//! # Contact model
//! The tool tip is a sphere of radius `r` (the vehicle's `tool.tip_radius_m`). For each surface
//! the signed distance `s` of the sphere's centre from the surface gives the penetration
//! `delta = r - s` and the outward normal `n` (into free space). The normal force is a
//! spring-damper that cannot pull (PITFALLS.md: an unclamped damper sucks the body back on
//! separation):
//!
//! ```text
//! f_n = max(0, k delta + c delta'),            delta' = -v_tip . n
//! f_t = -mu f_n tanh(|v_t| / v_s) v_t / |v_t|   (v_t: tip velocity tangent to the surface)
//! ```
//!
//! # Stable step sizes
//! Explicit integration of this contact is stable when the step resolves both the contact
//! oscillation and the friction "damper" `mu f_n / v_s` acting on the effective mass at the tip
//! `m_eff = 1 / (1/m + l^2 / J_min)` (a tool of length `l` makes the tip much lighter than the
//! body). [`Environment::stable_step_s`] returns the largest RK4 step for the present contact
//! state: `min(0.5 / omega_n, 2.0 m_eff / (c + mu f_n / v_s))` with
//! `omega_n = sqrt(k / m_eff)`, about half of RK4's real-axis stability limit (2.78). The
//! simulation sub-steps to it while in contact. For the defaults (k = 5000 N/m,
//! c = 50 N s/m, mu = 0.3, v_s = 0.01 m/s, 10 N push, m_eff about 0.26 kg) that is about
//! 2.5 ms, so the 1 kHz physics step needs no sub-steps below 10 N and a few above.

use std::path::Path;

use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Vector as GVec};
use parry3d_f64::query::{PointQuery, PointQueryWithLocation, Ray, RayCast};
use parry3d_f64::shape::{Cuboid, HalfSpace, TriMesh};
use serde::{Deserialize, Serialize};

/// Errors in an environment description.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvironmentError {
    /// A value is out of its domain.
    #[error("surfaces[{index}] ({name}): {field}: {message}")]
    Invalid {
        /// Surface index.
        index: usize,
        /// Surface name.
        name: String,
        /// Field path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A mesh file could not be read or parsed.
    #[error("surfaces[{index}] ({name}): mesh file {path}: {message}")]
    MeshFile {
        /// Surface index.
        index: usize,
        /// Surface name.
        name: String,
        /// File path.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// Contact parameters of a surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// Penalty stiffness `k`, N/m.
    pub stiffness_n_m: f64,
    /// Penalty damping `c`, N s/m.
    pub damping_n_s_m: f64,
    /// Coulomb friction coefficient `mu`.
    pub friction_coefficient: f64,
    /// Regularization speed `v_s` of the friction law, m/s.
    pub friction_velocity_m_s: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        // A hard surface seen through a slightly compliant tool mount: 5 mm per 25 N.
        Self {
            stiffness_n_m: 5000.0,
            damping_n_s_m: 50.0,
            // Marker on whiteboard or electrode on concrete: about 0.3.
            friction_coefficient: 0.3,
            friction_velocity_m_s: 0.01,
        }
    }
}

/// Geometry of a surface, world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeConfig {
    /// An infinite plane; free space is on the side `normal` points to.
    Wall {
        /// A point of the plane, m.
        point_m: [f64; 3],
        /// Unit normal pointing into free space.
        normal: [f64; 3],
    },
    /// A solid box (whiteboard, concrete block).
    Box {
        /// Centre, m.
        center_m: [f64; 3],
        /// Half extents along the box's own axes, m.
        half_extents_m: [f64; 3],
        /// Orientation in the world, quaternion `[x, y, z, w]`.
        #[serde(default = "identity_xyzw")]
        orientation_xyzw: [f64; 4],
    },
    /// The inside of a cylinder section (a barrel vault seen from below): free space is inside
    /// the cylinder. Tessellated into a mesh.
    Vault {
        /// A point of the cylinder's axis (the middle of the section), m.
        axis_point_m: [f64; 3],
        /// Unit direction of the axis.
        axis_direction: [f64; 3],
        /// Radius, m.
        radius_m: f64,
        /// Length along the axis, m.
        length_m: f64,
        /// Half of the angular span of the section about the upward direction, rad.
        half_angle_rad: f64,
        /// Angular facets (0: one per 0.5 deg).
        #[serde(default)]
        segments: usize,
    },
    /// A triangle mesh; triangle normals (counter-clockwise winding) point into free space.
    Mesh {
        /// Vertices, m.
        vertices_m: Vec<[f64; 3]>,
        /// Triangles as vertex indices.
        triangles: Vec<[u32; 3]>,
    },
    /// A triangle mesh from a Wavefront OBJ file (`v` and `f` lines; path relative to the
    /// scenario file).
    MeshFile {
        /// Path of the OBJ file.
        path: String,
    },
}

fn identity_xyzw() -> [f64; 4] {
    [0.0, 0.0, 0.0, 1.0]
}

/// A surface: geometry, contact parameters, and whether a force sensor measures its contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceConfig {
    /// A name for logs.
    #[serde(default)]
    pub name: String,
    /// Geometry.
    pub shape: ShapeConfig,
    /// Contact parameters.
    #[serde(default)]
    pub contact: ContactParams,
    /// True when a wall-mounted force sensor reports this surface's contact force.
    #[serde(default)]
    pub force_sensor: bool,
}

#[derive(Debug, Clone)]
enum Geometry {
    /// A plane: parry's half-space (for ray casts) and, for the analytic signed distance, a
    /// point of the plane and its unit outward normal, world frame.
    HalfSpace {
        shape: HalfSpace,
        pose: Pose,
        point: Vector3<f64>,
        normal: Vector3<f64>,
    },
    Cuboid(Cuboid, Pose),
    Mesh(Box<TriMesh>),
}

/// A built surface.
#[derive(Debug, Clone)]
pub struct Surface {
    /// Its description.
    pub config: SurfaceConfig,
    geometry: Geometry,
    /// Centre and radius (m) of a sphere that holds the whole solid, for shapes whose
    /// outside is free space (boxes): a tool tip farther from it than its own radius cannot
    /// touch, and is rejected before the parry query.
    bound: Option<(Vector3<f64>, f64)>,
}

/// The contact of the tool tip with one surface at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSample {
    /// Simulated time, s.
    pub time_s: f64,
    /// Index of the surface.
    pub surface: usize,
    /// Contact point on the surface, world frame, m.
    pub point_m: Vector3<f64>,
    /// Unit normal into free space, world frame.
    pub normal: Vector3<f64>,
    /// Penetration depth, m.
    pub penetration_m: f64,
    /// Normal force magnitude (never negative), N.
    pub normal_force_n: f64,
    /// Friction force on the tool, world frame, N.
    pub friction_force_n: Vector3<f64>,
}

impl ContactSample {
    /// Total force the surface applies to the tool, world frame, N.
    #[must_use]
    pub fn force_on_tool_n(&self) -> Vector3<f64> {
        self.normal * self.normal_force_n + self.friction_force_n
    }
}

/// A ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Distance along the (unit) ray, m.
    pub distance_m: f64,
    /// Surface normal at the hit, world frame.
    pub normal: Vector3<f64>,
    /// Index of the surface hit.
    pub surface: usize,
}

fn g(v: &Vector3<f64>) -> GVec {
    GVec::new(v.x, v.y, v.z)
}

fn n(v: GVec) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn pose(center: &[f64; 3], q: &[f64; 4]) -> Pose {
    let quat = parry3d_f64::glamx::DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize();
    Pose::from_parts(GVec::new(center[0], center[1], center[2]), quat)
}

/// The set of surfaces.
#[derive(Debug, Clone, Default)]
pub struct Environment {
    /// The surfaces, in the order of the configuration.
    pub surfaces: Vec<Surface>,
}

impl Environment {
    /// Builds the environment. `base_dir` resolves relative mesh file paths.
    ///
    /// # Errors
    /// [`EnvironmentError`] naming the surface and field.
    pub fn new(configs: &[SurfaceConfig], base_dir: &Path) -> Result<Self, EnvironmentError> {
        let surfaces = configs
            .iter()
            .enumerate()
            .map(|(i, c)| build_surface(i, c, base_dir))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { surfaces })
    }

    /// Contacts of a sphere (centre `center_m`, radius `radius_m`, velocity `velocity_m_s` of
    /// its centre) with every surface it penetrates, written into `out` (cleared first).
    pub fn tip_contacts(
        &self,
        time_s: f64,
        center_m: &Vector3<f64>,
        velocity_m_s: &Vector3<f64>,
        radius_m: f64,
        out: &mut Vec<ContactSample>,
    ) {
        out.clear();
        for (i, s) in self.surfaces.iter().enumerate() {
            if let Some((c, r)) = &s.bound {
                let reach = r + radius_m;
                if (center_m - c).norm_squared() > reach * reach {
                    continue;
                }
            }
            let Some((signed, point, normal)) = s.signed_distance(center_m) else {
                continue;
            };
            let delta = radius_m - signed;
            if delta <= 0.0 {
                continue;
            }
            let p = &s.config.contact;
            let delta_rate = -velocity_m_s.dot(&normal);
            let fn_ = (p.stiffness_n_m * delta + p.damping_n_s_m * delta_rate).max(0.0);
            let vt = velocity_m_s - normal * velocity_m_s.dot(&normal);
            let speed = vt.norm();
            let friction = if speed > 1e-12 && fn_ > 0.0 {
                -vt / speed
                    * (p.friction_coefficient * fn_ * (speed / p.friction_velocity_m_s).tanh())
            } else {
                Vector3::zeros()
            };
            out.push(ContactSample {
                time_s,
                surface: i,
                point_m: point,
                normal,
                penetration_m: delta,
                normal_force_n: fn_,
                friction_force_n: friction,
            });
        }
    }

    /// Largest stable RK4 step (s) for the contacts in `contacts` on a body whose tip has the
    /// effective mass `tip_mass_kg`; `f64::INFINITY` without contact.
    #[must_use]
    pub fn stable_step_s(&self, contacts: &[ContactSample], tip_mass_kg: f64) -> f64 {
        let mut dt = f64::INFINITY;
        for c in contacts {
            let p = &self.surfaces[c.surface].config.contact;
            let omega = (p.stiffness_n_m / tip_mass_kg).sqrt();
            let damping = p.damping_n_s_m
                + p.friction_coefficient * c.normal_force_n / p.friction_velocity_m_s;
            dt = dt
                .min(0.5 / omega)
                .min(2.0 * tip_mass_kg / damping.max(1e-12));
        }
        dt
    }

    /// Nearest hit of the ray from `origin_m` along the unit `direction` within `max_m`.
    #[must_use]
    pub fn cast_ray(
        &self,
        origin_m: &Vector3<f64>,
        direction: &Vector3<f64>,
        max_m: f64,
    ) -> Option<RayHit> {
        let ray = Ray::new(g(origin_m), g(direction));
        let mut best: Option<RayHit> = None;
        let mut max = max_m;
        for (i, s) in self.surfaces.iter().enumerate() {
            let hit = match &s.geometry {
                Geometry::HalfSpace {
                    shape: h, pose: p, ..
                } => h.cast_ray_and_get_normal(p, &ray, max, true),
                Geometry::Cuboid(c, p) => c.cast_ray_and_get_normal(p, &ray, max, true),
                Geometry::Mesh(m) => m.cast_local_ray_and_get_normal(&ray, max, true),
            };
            if let Some(h) = hit
                && h.time_of_impact <= max
            {
                max = h.time_of_impact;
                let mut normal = n(h.normal);
                // A one-sided surface seen from behind still reflects toward the ray.
                if normal.dot(direction) > 0.0 {
                    normal = -normal;
                }
                best = Some(RayHit {
                    distance_m: h.time_of_impact,
                    normal,
                    surface: i,
                });
            }
        }
        best
    }
}

impl Surface {
    /// Signed distance of `x` from the surface (positive in free space), the nearest surface
    /// point and the outward normal there. `None` for a non-finite point.
    ///
    /// A wall is evaluated analytically, `s = n . (x - p)`, nearest point `x - s n`, normal
    /// `n` (equal to parry's half-space projection to rounding; a test checks it); the other
    /// shapes go through parry3d.
    #[must_use]
    pub fn signed_distance(&self, x: &Vector3<f64>) -> Option<(f64, Vector3<f64>, Vector3<f64>)> {
        if !x.iter().all(|c| c.is_finite()) {
            return None;
        }
        if let Geometry::HalfSpace { point, normal, .. } = &self.geometry {
            let s = normal.dot(&(x - point));
            return Some((s, x - normal * s, *normal));
        }
        self.signed_distance_parry(x)
    }

    /// [`Surface::signed_distance`] through parry3d's point projection for every shape (a
    /// wall's half-space too: the reference of the analytic path).
    fn signed_distance_parry(&self, x: &Vector3<f64>) -> Option<(f64, Vector3<f64>, Vector3<f64>)> {
        if !x.iter().all(|c| c.is_finite()) {
            return None;
        }
        let pt = g(x);
        let (proj_point, inside, face_normal) = match &self.geometry {
            Geometry::HalfSpace {
                shape: h, pose: p, ..
            } => {
                // Not solid: a centre behind the plane projects onto it (a solid projection
                // would return the point itself and cap the penetration at the radius).
                let pr = h.project_point(p, pt, false);
                (n(pr.point), pr.is_inside, Some(n(p.rotation * h.normal)))
            }
            Geometry::Cuboid(c, p) => {
                let pr = c.project_point(p, pt, false);
                let inside = c.contains_point(p, pt);
                (n(pr.point), inside, None)
            }
            Geometry::Mesh(m) => {
                let (pr, (tri, _)) = m.project_local_point_and_get_location(pt, false);
                let nrm = m.triangle(tri).normal().map(n);
                let to_x = x - n(pr.point);
                let inside = nrm.is_some_and(|nv| to_x.dot(&nv) < 0.0);
                (n(pr.point), inside, nrm)
            }
        };
        let d = x - proj_point;
        let dist = d.norm();
        let normal = if dist > 1e-12 {
            if inside { -d / dist } else { d / dist }
        } else {
            face_normal.unwrap_or_else(Vector3::z)
        };
        Some((if inside { -dist } else { dist }, proj_point, normal))
    }
}

fn invalid(
    i: usize,
    c: &SurfaceConfig,
    field: &str,
    message: impl Into<String>,
) -> EnvironmentError {
    EnvironmentError::Invalid {
        index: i,
        name: c.name.clone(),
        field: field.into(),
        message: message.into(),
    }
}

fn unit(
    i: usize,
    c: &SurfaceConfig,
    field: &str,
    v: &[f64; 3],
) -> Result<Vector3<f64>, EnvironmentError> {
    let x = Vector3::from(*v);
    if !x.iter().all(|e| e.is_finite()) || x.norm() < 1e-9 {
        return Err(invalid(i, c, field, "must be a finite non-zero vector"));
    }
    Ok(x.normalize())
}

fn build_surface(i: usize, c: &SurfaceConfig, base: &Path) -> Result<Surface, EnvironmentError> {
    let p = &c.contact;
    for (field, v, strict) in [
        ("contact.stiffness_n_m", p.stiffness_n_m, true),
        ("contact.damping_n_s_m", p.damping_n_s_m, false),
        (
            "contact.friction_coefficient",
            p.friction_coefficient,
            false,
        ),
        (
            "contact.friction_velocity_m_s",
            p.friction_velocity_m_s,
            true,
        ),
    ] {
        if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
            return Err(invalid(
                i,
                c,
                field,
                format!(
                    "must be {} and finite, got {v}",
                    if strict { "> 0" } else { ">= 0" }
                ),
            ));
        }
    }
    let geometry = match &c.shape {
        ShapeConfig::Wall { point_m, normal } => {
            let nrm = unit(i, c, "shape.normal", normal)?;
            if !point_m.iter().all(|x| x.is_finite()) {
                return Err(invalid(i, c, "shape.point_m", "must be finite"));
            }
            Geometry::HalfSpace {
                shape: HalfSpace::new(g(&nrm)),
                pose: Pose::from_translation(GVec::new(point_m[0], point_m[1], point_m[2])),
                point: Vector3::from(*point_m),
                normal: nrm,
            }
        }
        ShapeConfig::Box {
            center_m,
            half_extents_m,
            orientation_xyzw,
        } => {
            if half_extents_m.iter().any(|h| !h.is_finite() || *h <= 0.0) {
                return Err(invalid(
                    i,
                    c,
                    "shape.half_extents_m",
                    "must be > 0 and finite",
                ));
            }
            let qn: f64 = orientation_xyzw.iter().map(|x| x * x).sum::<f64>().sqrt();
            if !qn.is_finite() || qn < 1e-9 {
                return Err(invalid(
                    i,
                    c,
                    "shape.orientation_xyzw",
                    "must be a non-zero quaternion",
                ));
            }
            Geometry::Cuboid(
                Cuboid::new(GVec::new(
                    half_extents_m[0],
                    half_extents_m[1],
                    half_extents_m[2],
                )),
                pose(center_m, orientation_xyzw),
            )
        }
        ShapeConfig::Vault {
            axis_point_m,
            axis_direction,
            radius_m,
            length_m,
            half_angle_rad,
            segments,
        } => {
            let axis = unit(i, c, "shape.axis_direction", axis_direction)?;
            for (f, v) in [("shape.radius_m", *radius_m), ("shape.length_m", *length_m)] {
                if !v.is_finite() || v <= 0.0 {
                    return Err(invalid(i, c, f, "must be > 0 and finite"));
                }
            }
            if !half_angle_rad.is_finite() || *half_angle_rad <= 0.0 || *half_angle_rad > 3.1 {
                return Err(invalid(
                    i,
                    c,
                    "shape.half_angle_rad",
                    "must lie in (0, 3.1]",
                ));
            }
            let (v, t) = vault_mesh(
                &Vector3::from(*axis_point_m),
                &axis,
                *radius_m,
                *length_m,
                *half_angle_rad,
                *segments,
            );
            mesh(i, c, v, t)?
        }
        ShapeConfig::Mesh {
            vertices_m,
            triangles,
        } => mesh(i, c, vertices_m.clone(), triangles.clone())?,
        ShapeConfig::MeshFile { path } => {
            let full = base.join(path);
            let text = std::fs::read_to_string(&full).map_err(|e| EnvironmentError::MeshFile {
                index: i,
                name: c.name.clone(),
                path: full.display().to_string(),
                message: e.to_string(),
            })?;
            let (v, t) = parse_obj(&text).map_err(|m| EnvironmentError::MeshFile {
                index: i,
                name: c.name.clone(),
                path: full.display().to_string(),
                message: m,
            })?;
            mesh(i, c, v, t)?
        }
    };
    let bound = match (&c.shape, &geometry) {
        (ShapeConfig::Box { half_extents_m, .. }, Geometry::Cuboid(_, p)) => Some((
            Vector3::new(p.translation.x, p.translation.y, p.translation.z),
            // A hair more than the half diagonal: rounding never rejects a touching tip.
            Vector3::from(*half_extents_m).norm() * (1.0 + 1e-9) + 1e-9,
        )),
        _ => None,
    };
    Ok(Surface {
        config: c.clone(),
        geometry,
        bound,
    })
}

fn mesh(
    i: usize,
    c: &SurfaceConfig,
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
) -> Result<Geometry, EnvironmentError> {
    if vertices.iter().flatten().any(|x| !x.is_finite()) {
        return Err(invalid(i, c, "shape.vertices_m", "must be finite"));
    }
    if triangles.is_empty() {
        return Err(invalid(
            i,
            c,
            "shape.triangles",
            "needs at least one triangle",
        ));
    }
    if let Some(t) = triangles
        .iter()
        .find(|t| t.iter().any(|&k| k as usize >= vertices.len()))
    {
        return Err(invalid(
            i,
            c,
            "shape.triangles",
            format!(
                "triangle {t:?} names a vertex beyond the {} given",
                vertices.len()
            ),
        ));
    }
    let verts = vertices
        .iter()
        .map(|v| GVec::new(v[0], v[1], v[2]))
        .collect();
    TriMesh::new(verts, triangles)
        .map(|m| Geometry::Mesh(Box::new(m)))
        .map_err(|e| invalid(i, c, "shape", format!("bad mesh: {e}")))
}

/// Tessellates the inside of a cylinder section, normals toward the axis.
fn vault_mesh(
    center: &Vector3<f64>,
    axis: &Vector3<f64>,
    radius: f64,
    length: f64,
    half_angle: f64,
    segments: usize,
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    // "Up" across the axis: world z made perpendicular to the axis (x if the axis is vertical).
    let mut up = Vector3::z() - axis * axis.z;
    if up.norm() < 1e-6 {
        up = Vector3::x() - axis * axis.x;
    }
    let up = up.normalize();
    let side = axis.cross(&up);
    let segs = if segments == 0 {
        ((2.0 * half_angle).to_degrees() * 2.0).ceil().max(2.0) as usize
    } else {
        segments.max(1)
    };
    let mut v = Vec::with_capacity(2 * (segs + 1));
    for k in 0..=segs {
        let th = -half_angle + 2.0 * half_angle * k as f64 / segs as f64;
        let radial = up * th.cos() + side * th.sin();
        for s in [-0.5, 0.5] {
            let p = center + radial * radius + axis * (s * length);
            v.push([p.x, p.y, p.z]);
        }
    }
    let mut t = Vec::with_capacity(2 * segs);
    for k in 0..segs {
        let a = (2 * k) as u32;
        let (b, c, d) = (a + 1, a + 2, a + 3);
        for tri in [[a, b, c], [b, d, c]] {
            let p0 = Vector3::from(v[tri[0] as usize]);
            let p1 = Vector3::from(v[tri[1] as usize]);
            let p2 = Vector3::from(v[tri[2] as usize]);
            let nrm = (p1 - p0).cross(&(p2 - p0));
            // Toward the axis: against the radial direction of the triangle's centroid.
            let centroid = (p0 + p1 + p2) / 3.0;
            let rel = centroid - center;
            let radial = rel - axis * rel.dot(axis);
            t.push(if nrm.dot(&radial) < 0.0 {
                tri
            } else {
                [tri[0], tri[2], tri[1]]
            });
        }
    }
    (v, t)
}

/// Vertices (m) and triangles of a mesh.
pub type MeshData = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Parses the `v` and `f` lines of a Wavefront OBJ file (faces with more than three vertices
/// are fanned into triangles; `f 1/2/3` forms take the vertex index).
///
/// # Errors
/// A message naming the line.
pub fn parse_obj(text: &str) -> Result<MeshData, String> {
    let mut v = Vec::new();
    let mut t = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let xs: Result<Vec<f64>, _> = it.take(3).map(str::parse::<f64>).collect();
                match xs {
                    Ok(x) if x.len() == 3 => v.push([x[0], x[1], x[2]]),
                    _ => return Err(format!("line {}: bad vertex", ln + 1)),
                }
            }
            Some("f") => {
                let idx: Result<Vec<u32>, _> = it
                    .map(|s| {
                        s.split('/')
                            .next()
                            .unwrap_or("")
                            .parse::<i64>()
                            .ok()
                            .filter(|&k| k >= 1)
                            .map(|k| (k - 1) as u32)
                            .ok_or(())
                    })
                    .collect();
                let idx = idx.map_err(|()| format!("line {}: bad face index", ln + 1))?;
                if idx.len() < 3 {
                    return Err(format!("line {}: a face needs three vertices", ln + 1));
                }
                for k in 1..idx.len() - 1 {
                    t.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok((v, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall() -> Environment {
        Environment::new(
            &[SurfaceConfig {
                name: "wall".into(),
                shape: ShapeConfig::Wall {
                    point_m: [2.0, 0.0, 0.0],
                    normal: [-1.0, 0.0, 0.0],
                },
                contact: ContactParams::default(),
                force_sensor: true,
            }],
            Path::new("."),
        )
        .unwrap()
    }

    #[test]
    fn wall_contact_force_and_no_pull() {
        let env = wall();
        let mut out = Vec::new();
        // 2 mm penetration, at rest: f = k delta.
        env.tip_contacts(
            0.0,
            &Vector3::new(1.992, 0.0, 0.0),
            &Vector3::zeros(),
            0.01,
            &mut out,
        );
        assert_eq!(out.len(), 1);
        assert!((out[0].normal_force_n - 5000.0 * 0.002).abs() < 1e-9);
        assert!((out[0].normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        // Leaving fast: the damper would pull; the force is clamped at zero.
        env.tip_contacts(
            0.0,
            &Vector3::new(1.992, 0.0, 0.0),
            &Vector3::new(-1.0, 0.0, 0.0),
            0.01,
            &mut out,
        );
        assert_eq!(out[0].normal_force_n, 0.0);
        // Out of contact.
        env.tip_contacts(
            0.0,
            &Vector3::new(1.5, 0.0, 0.0),
            &Vector3::zeros(),
            0.01,
            &mut out,
        );
        assert!(out.is_empty());
    }

    /// The analytic wall distance equals parry's half-space projection to rounding, for
    /// random walls and random tool positions on both sides (and at the plane).
    #[test]
    fn analytic_wall_distance_matches_parry() {
        let mut rng = crate::rng::Rng::new(42);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let normal = [rng.normal(), rng.normal(), rng.normal()];
            let point_m = [
                rng.uniform_in(-5.0, 5.0),
                rng.uniform_in(-5.0, 5.0),
                rng.uniform_in(-5.0, 5.0),
            ];
            let env = Environment::new(
                &[SurfaceConfig {
                    name: "w".into(),
                    shape: ShapeConfig::Wall { point_m, normal },
                    contact: ContactParams::default(),
                    force_sensor: false,
                }],
                Path::new("."),
            )
            .unwrap();
            let s = &env.surfaces[0];
            let nrm = Vector3::from(normal).normalize();
            for k in 0..50 {
                // Offsets from 1e-9 m to 2 m in front and behind, plus points on the plane.
                let along = if k == 0 {
                    0.0
                } else {
                    let mag = 10f64.powf(rng.uniform_in(-9.0, 0.3));
                    if rng.chance(0.5) { mag } else { -mag }
                };
                let tangent = Vector3::new(rng.normal(), rng.normal(), rng.normal());
                let tangent = tangent - nrm * tangent.dot(&nrm);
                let x = Vector3::from(point_m) + tangent + nrm * along;
                let (d, p, n) = s.signed_distance(&x).unwrap();
                let (dr, pr, nr) = s.signed_distance_parry(&x).unwrap();
                let scale = 1.0 + x.norm();
                let err = [(d - dr).abs(), (p - pr).norm(), (n - nr).norm()];
                // Parry's normal is the normalized difference of the point and its projection:
                // its rounding grows as the point nears the plane (the analytic one is exact).
                let normal_tol = 1e-12 + 1e-14 * scale / along.abs();
                assert!(
                    err[0] <= 1e-13 * scale && err[1] <= 1e-13 * scale && err[2] <= normal_tol,
                    "wall {point_m:?} {normal:?} at {x:?}: analytic ({d}, {p:?}, {n:?}) vs \
                     parry ({dr}, {pr:?}, {nr:?})"
                );
                worst = worst.max(err[0] / scale);
            }
        }
        assert!(worst <= 1e-13, "worst distance error {worst}");
        assert!(
            env_nan_is_none(),
            "a non-finite point has no distance on either path"
        );
    }

    fn env_nan_is_none() -> bool {
        let env = wall();
        let x = Vector3::new(f64::NAN, 0.0, 0.0);
        env.surfaces[0].signed_distance(&x).is_none()
            && env.surfaces[0].signed_distance_parry(&x).is_none()
    }

    /// A tip pushed so deep that its centre lies behind the wall still feels `k delta`
    /// (a solid half-space projection would cap the penetration at the radius).
    #[test]
    fn deep_wall_penetration_is_not_capped_at_the_radius() {
        let env = wall();
        let mut out = Vec::new();
        // Centre 5 mm behind the plane x = 2 with a 10 mm tip: delta = 15 mm.
        env.tip_contacts(
            0.0,
            &Vector3::new(2.005, 0.0, 0.0),
            &Vector3::zeros(),
            0.01,
            &mut out,
        );
        assert_eq!(out.len(), 1);
        assert!((out[0].penetration_m - 0.015).abs() < 1e-12);
        assert!((out[0].normal_force_n - 5000.0 * 0.015).abs() < 1e-9);
        assert!((out[0].point_m - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
    }

    /// The bounding-sphere rejection in front of the box query never drops a contact: for
    /// random rotated boxes and random tip positions (inside, near and far), `tip_contacts`
    /// reports exactly the surfaces whose parry distance is below the tip radius.
    #[test]
    fn box_rejection_keeps_every_contact() {
        let mut rng = crate::rng::Rng::new(7);
        let mut touching = 0;
        for _ in 0..100 {
            let q = [rng.normal(), rng.normal(), rng.normal(), rng.normal()];
            let half = [
                rng.uniform_in(0.01, 1.0),
                rng.uniform_in(0.01, 1.0),
                rng.uniform_in(0.01, 1.0),
            ];
            let center = [rng.normal(), rng.normal(), rng.normal()];
            let env = Environment::new(
                &[SurfaceConfig {
                    name: "b".into(),
                    shape: ShapeConfig::Box {
                        center_m: center,
                        half_extents_m: half,
                        orientation_xyzw: q,
                    },
                    contact: ContactParams::default(),
                    force_sensor: false,
                }],
                Path::new("."),
            )
            .unwrap();
            let reach = Vector3::from(half).norm();
            let mut out = Vec::new();
            for _ in 0..200 {
                let radius = rng.uniform_in(0.001, 0.2);
                let dir = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
                // Around the bounding sphere's surface, where rejection decides, and inside.
                let x = Vector3::from(center) + dir * rng.uniform_in(0.0, 1.2) * (reach + radius);
                env.tip_contacts(0.0, &x, &Vector3::zeros(), radius, &mut out);
                let (d, _, _) = env.surfaces[0].signed_distance_parry(&x).unwrap();
                let expected = usize::from(radius - d > 0.0);
                assert_eq!(
                    out.len(),
                    expected,
                    "box {center:?} {half:?} {q:?} tip {x:?} r {radius}"
                );
                touching += expected;
            }
        }
        assert!(touching > 1000, "the test reaches contacts: {touching}");
    }

    #[test]
    fn sliding_friction_is_mu_times_normal_force() {
        let env = wall();
        let mut out = Vec::new();
        env.tip_contacts(
            0.0,
            &Vector3::new(1.995, 0.0, 0.0),
            &Vector3::new(0.0, 0.5, 0.0),
            0.01,
            &mut out,
        );
        let c = out[0];
        // |v_t| = 0.5 m/s >> v_s: tanh = 1 to 1e-20.
        assert!((c.friction_force_n.norm() - 0.3 * c.normal_force_n).abs() < 1e-9);
        assert!(c.friction_force_n.y < 0.0, "friction opposes sliding");
    }

    #[test]
    fn box_and_vault_signed_distance() {
        let env = Environment::new(
            &[
                SurfaceConfig {
                    name: "block".into(),
                    shape: ShapeConfig::Box {
                        center_m: [3.0, 0.0, 1.0],
                        half_extents_m: [0.1, 0.5, 0.5],
                        orientation_xyzw: identity_xyzw(),
                    },
                    contact: ContactParams::default(),
                    force_sensor: false,
                },
                SurfaceConfig {
                    name: "vault".into(),
                    shape: ShapeConfig::Vault {
                        axis_point_m: [0.0, 0.0, 2.0],
                        axis_direction: [1.0, 0.0, 0.0],
                        radius_m: 2.0,
                        length_m: 4.0,
                        half_angle_rad: 1.2,
                        segments: 0,
                    },
                    contact: ContactParams::default(),
                    force_sensor: false,
                },
            ],
            Path::new("."),
        )
        .unwrap();
        let (d, _, nrm) = env.surfaces[0]
            .signed_distance(&Vector3::new(2.5, 0.0, 1.0))
            .unwrap();
        assert!((d - 0.4).abs() < 1e-12 && (nrm.x + 1.0).abs() < 1e-12);
        let (d, _, _) = env.surfaces[0]
            .signed_distance(&Vector3::new(2.95, 0.0, 1.0))
            .unwrap();
        assert!((d + 0.05).abs() < 1e-12, "inside the box: {d}");
        // Below the crown of the vault: 0.5 m from the surface (4 m up), normal down.
        let (d, _, nrm) = env.surfaces[1]
            .signed_distance(&Vector3::new(0.0, 0.0, 3.5))
            .unwrap();
        assert!((d - 0.5).abs() < 1e-3, "{d}");
        assert!(nrm.z < -0.999);
        // A ray straight up hits the crown at 4 m.
        let hit = env
            .cast_ray(&Vector3::new(0.0, 0.0, 1.0), &Vector3::z(), 10.0)
            .unwrap();
        assert_eq!(hit.surface, 1);
        assert!((hit.distance_m - 3.0).abs() < 1e-3);
        assert!(hit.normal.z < -0.999);
    }

    #[test]
    fn bad_surfaces_are_named() {
        let bad = SurfaceConfig {
            name: "w".into(),
            shape: ShapeConfig::Wall {
                point_m: [0.0; 3],
                normal: [0.0; 3],
            },
            contact: ContactParams::default(),
            force_sensor: false,
        };
        let e = Environment::new(&[bad], Path::new("."))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("surfaces[0]") && e.contains("shape.normal"),
            "{e}"
        );
        let e = parse_obj("v 0 0 0\nv 1 0 0\nf 1 2\n").unwrap_err();
        assert!(e.contains("line 3"));
    }
}
