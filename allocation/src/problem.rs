//! The reference problem shared by every strategy: effectiveness columns in solver
//! coordinates, the per-step feasible set of each group (disc, wedge, ray or the origin), the
//! projection onto it, the objective, and the conversion of a solution into tilts and rotor
//! speeds.
//!
//! # Solver coordinates
//! Each group has a 2-vector `y_i`. For a group with a servo `y_i = x_i = [lateral, vertical]`.
//! For a group without a servo (fixed tilt `a0`) `y_i` is `x_i` rotated so that the thrust ray
//! is `[0, 1]` and the column of the other coordinate is zeroed: the unconstrained optimum then
//! lies on the ray's line exactly, and the common case (ray not active) keeps the fast path.
//! A failed group has both columns zeroed and the set `{0}`.

use crate::fastmath::angle_between_pair;
use crate::linalg::{Mat6, Vec6};
use crate::{
    AllocError, AllocationInfo, AllocationOutput, AllocatorSettings, PriorityMode, Status,
};
use alloc::vec;
use alloc::vec::Vec;
use core::f64::consts::{FRAC_PI_2, PI, TAU};
use omav_model::Vehicle;
use omav_model::math::{sin_cos, sqrt};
use wide::f64x2;

/// Force below which a group's direction is treated as undefined: its tilt stays put, N.
pub const FORCE_EPSILON_N: f64 = 1e-6;

/// Units in the last place of a certificate's rounding allowance (see
/// [`ReferenceProblem::tolerance`]).
const ROUNDING_ULPS: f64 = 4.0;
/// The rounding allowance's cap, relative to the objective.
const ROUNDING_CAP: f64 = 1e-9;

/// Shape of a group's feasible set in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetKind {
    /// The disc `|y| <= r`.
    Disc,
    /// The disc cut by a wedge of at most a half turn.
    Wedge,
    /// A segment `t c`, `0 <= t <= r` (a group without a servo).
    Ray,
    /// The origin only (failed group).
    Zero,
}

/// The feasible set of one group in one step, in solver coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupSet {
    /// Shape.
    pub kind: SetKind,
    /// Radius `f_max`, N.
    pub r: f64,
    /// Centre direction of a wedge, or the direction of a ray.
    pub c: [f64; 2],
    /// Unit direction of the wedge edge at the lowest tilt.
    pub d_lo: [f64; 2],
    /// Unit direction of the wedge edge at the highest tilt.
    pub d_hi: [f64; 2],
    /// Outward normal of the lowest edge.
    pub n_lo: [f64; 2],
    /// Outward normal of the highest edge.
    pub n_hi: [f64; 2],
}

/// The derivative of the projection onto a [`GroupSet`] at a point (symmetric, PSD).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Jacobian {
    /// Inside: the identity.
    Identity,
    /// Projected radially onto the arc: `rho (I - e e^T)`, `rho = r / |v|`.
    Arc {
        /// `r / |v|`.
        rho: f64,
        /// Unit direction `e = v / |v|`.
        e: [f64; 2],
    },
    /// Projected onto the open part of an edge or ray: `d d^T`.
    Edge {
        /// Unit edge direction.
        d: [f64; 2],
    },
    /// Projected onto a vertex (origin or a corner): zero.
    Zero,
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Unit direction of tilt `a`: `[sin a, cos a]` (lateral, vertical).
#[inline]
fn dir(a: f64) -> [f64; 2] {
    let (s, c) = sin_cos(a);
    [s, c]
}

/// Rotates a direction by `+delta` given `(cos delta, sin delta)`.
#[inline]
fn rotate(d: [f64; 2], cs: (f64, f64)) -> [f64; 2] {
    let (c, s) = cs;
    [d[0] * c + d[1] * s, d[1] * c - d[0] * s]
}

impl GroupSet {
    /// The origin only.
    #[must_use]
    pub const fn zero() -> Self {
        Self {
            kind: SetKind::Zero,
            r: 0.0,
            c: [0.0, 1.0],
            d_lo: [0.0, 1.0],
            d_hi: [0.0, 1.0],
            n_lo: [0.0, 0.0],
            n_hi: [0.0, 0.0],
        }
    }

    fn disc(r: f64) -> Self {
        Self {
            kind: SetKind::Disc,
            r,
            ..Self::zero()
        }
    }

    fn ray(r: f64, c: [f64; 2]) -> Self {
        Self {
            kind: SetKind::Ray,
            r,
            c,
            d_lo: c,
            d_hi: c,
            ..Self::zero()
        }
    }

    /// Wedge from edge directions; `c` is the bisector. The angle from `d_lo` to `d_hi` must be
    /// in `(0, pi]`.
    fn wedge(r: f64, c: [f64; 2], d_lo: [f64; 2], d_hi: [f64; 2]) -> Self {
        Self {
            kind: SetKind::Wedge,
            r,
            c,
            d_lo,
            d_hi,
            // n_hi = d(hi + pi/2), n_lo = d(lo - pi/2).
            n_hi: [d_hi[1], -d_hi[0]],
            n_lo: [-d_lo[1], d_lo[0]],
        }
    }

    /// True when `y` lies in the set (exact comparison, no tolerance).
    #[inline]
    #[must_use]
    pub fn contains(&self, y: [f64; 2]) -> bool {
        let n2 = dot(y, y);
        match self.kind {
            SetKind::Disc => n2 <= self.r * self.r,
            SetKind::Wedge => {
                n2 <= self.r * self.r
                    && dot(y, self.n_hi) <= 0.0
                    && dot(y, self.n_lo) <= 0.0
                    && dot(y, self.c) >= 0.0
            }
            SetKind::Ray => {
                // Solver coordinates put the ray on [0, 1] exactly.
                let t = dot(y, self.c);
                let off = y[0] * self.c[1] - y[1] * self.c[0];
                off == 0.0 && t >= 0.0 && t <= self.r
            }
            SetKind::Zero => y[0] == 0.0 && y[1] == 0.0,
        }
    }

    #[inline]
    fn radial(&self, v: [f64; 2]) -> ([f64; 2], Jacobian) {
        let n2 = dot(v, v);
        if n2 <= self.r * self.r {
            (v, Jacobian::Identity)
        } else {
            let n = sqrt(n2);
            let rho = self.r / n;
            (
                [v[0] * rho, v[1] * rho],
                Jacobian::Arc {
                    rho,
                    e: [v[0] / n, v[1] / n],
                },
            )
        }
    }

    /// The point `t d` clamped to the segment `[0, r] d` (a ray or a wedge edge), with the
    /// projection's derivative there.
    #[inline]
    pub(crate) fn edge(&self, d: [f64; 2], t: f64) -> ([f64; 2], Jacobian) {
        if t <= 0.0 {
            ([0.0, 0.0], Jacobian::Zero)
        } else if t < self.r {
            ([d[0] * t, d[1] * t], Jacobian::Edge { d })
        } else {
            ([d[0] * self.r, d[1] * self.r], Jacobian::Zero)
        }
    }

    /// Euclidean projection of `v` onto the set and the derivative of the projection there.
    #[inline]
    #[must_use]
    pub fn project(&self, v: [f64; 2]) -> ([f64; 2], Jacobian) {
        match self.kind {
            SetKind::Disc => self.radial(v),
            SetKind::Ray => self.edge(self.c, dot(v, self.c)),
            SetKind::Zero => ([0.0, 0.0], Jacobian::Zero),
            SetKind::Wedge => {
                let ph = dot(v, self.n_hi);
                let pl = dot(v, self.n_lo);
                if ph <= 0.0 && pl <= 0.0 && dot(v, self.c) >= 0.0 {
                    self.radial(v)
                } else {
                    // Past an edge and along it: onto that edge. Neither (the polar cone in
                    // exact arithmetic, both `t <= 0`): the apex, which `edge` gives for
                    // `t <= 0`, from the edge the point lies further along. That choice also
                    // keeps a point on an edge's line whose inside test failed by rounding on
                    // that edge: a half-turn wedge (a servo range wider than a half turn) has
                    // both edges on one line, so `n . v <= 0` and `c . v < 0` can both hold for
                    // a point on it, and the apex moved such a point by its whole length
                    // (measured: 6 N on a random vehicle). One `edge` per side: the sweeps
                    // inline this, and a third `edge` for the fallback (or a call) cost the
                    // paper's vehicle's saturated calls 3.6% more instructions, this form 0.6%
                    // (callgrind `saturated_calls 10000`).
                    let th = dot(v, self.d_hi);
                    let tl = dot(v, self.d_lo);
                    let hi = if ph > 0.0 && th > 0.0 {
                        true
                    } else if pl > 0.0 && tl > 0.0 {
                        false
                    } else {
                        th >= tl
                    };
                    if hi {
                        self.edge(self.d_hi, th)
                    } else {
                        self.edge(self.d_lo, tl)
                    }
                }
            }
        }
    }

    /// The two edge rows `n . y <= 0` a conic or polygonal solver imposes for this set
    /// (`n_hi`, `n_lo`; a ray's pair of opposite normals pins it to its line), or `None`
    /// when no edge binds (a disc, the origin).
    #[must_use]
    pub fn edge_rows(&self) -> Option<([f64; 2], [f64; 2])> {
        match self.kind {
            SetKind::Wedge => Some((self.n_hi, self.n_lo)),
            SetKind::Ray => {
                let n = [self.c[1], -self.c[0]];
                Some((n, [-n[0], -n[1]]))
            }
            SetKind::Disc | SetKind::Zero => None,
        }
    }

    /// Distance from `y` to the set, N.
    #[must_use]
    pub fn distance(&self, y: [f64; 2]) -> f64 {
        let (p, _) = self.project(y);
        let d = [y[0] - p[0], y[1] - p[1]];
        sqrt(dot(d, d))
    }
}

/// Projection of `q` onto the tangent cone of `set` at `y` (boundary pieces within
/// `1e-9 r`).
fn tangent_projection(set: &GroupSet, y: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    let tol = 1e-9 * set.r;
    let ny = sqrt(dot(y, y));
    // Active half-planes {d : d . a <= 0} with their outward normals a.
    let mut normals = [[0.0; 2]; 3];
    let mut count = 0;
    let at_origin = ny <= tol;
    match set.kind {
        SetKind::Zero => return [0.0, 0.0],
        SetKind::Ray => {
            // Solver coordinates keep the ray on c; the tangent cone is a line or a ray.
            let t = dot(y, set.c);
            let along = dot(q, set.c);
            let keep = if t >= set.r - tol {
                along.min(0.0)
            } else if t <= tol {
                along.max(0.0)
            } else {
                along
            };
            return [set.c[0] * keep, set.c[1] * keep];
        }
        SetKind::Disc | SetKind::Wedge => {
            if !at_origin && ny >= set.r - tol {
                normals[count] = [y[0] / ny, y[1] / ny];
                count += 1;
            }
            if set.kind == SetKind::Wedge {
                if at_origin {
                    // The tangent cone at the apex is the wedge itself.
                    let cone = GroupSet {
                        r: f64::INFINITY,
                        ..*set
                    };
                    return cone.project(q).0;
                }
                if dot(y, set.n_hi) >= -tol {
                    normals[count] = set.n_hi;
                    count += 1;
                }
                if dot(y, set.n_lo) >= -tol {
                    normals[count] = set.n_lo;
                    count += 1;
                }
            }
        }
    }
    // Projection onto the intersection of `count` half-planes through 0 (2D): q itself if
    // inside, else the best of the projections onto each boundary line that lie inside, else 0.
    let inside = |d: [f64; 2]| {
        normals[..count]
            .iter()
            .all(|a| dot(d, *a) <= 1e-15 * (1.0 + dot(d, d)))
    };
    if inside(q) {
        return q;
    }
    let mut best = [0.0, 0.0];
    let mut best_d = dot(q, q);
    for a in &normals[..count] {
        let s = dot(q, *a);
        let p = [q[0] - s * a[0], q[1] - s * a[1]];
        let d = [q[0] - p[0], q[1] - p[1]];
        if inside(p) && dot(d, d) < best_d {
            best = p;
            best_d = dot(d, d);
        }
    }
    best
}

/// How a group's tilt may move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TiltKind {
    /// No servo: `tilt_min_rad == tilt_max_rad`.
    Fixed,
    /// A full turn or more of range: the servo turns freely, angles are continuous, unbounded.
    Free,
    /// End stops at `tilt_min_rad` and `tilt_max_rad`.
    Limited,
}

/// Static and run-time data of one rotor group.
#[derive(Debug, Clone)]
struct Group {
    position: [f64; 3],
    lateral: [f64; 3],
    vertical: [f64; 3],
    tilt: TiltKind,
    tilt_min: f64,
    tilt_max: f64,
    rate: f64,
    /// `(cos h, sin h)` of the step's rate half-width `h = rate dt` (when `h <= pi/2`).
    rate_cs: (f64, f64),
    /// Direction of the fixed tilt (fixed groups), physical coordinates.
    fixed_dir: [f64; 2],
    /// First rotor index in the flat rotor arrays, and the count.
    rotor_start: usize,
    rotor_count: usize,
    failed: bool,
    /// Derived on reconfiguration: sum of alive thrust coefficients, N/(rad/s)^2.
    k_alive: f64,
    /// Derived: `1 / k_alive` (0 for a dead group), (rad/s)^2/N.
    inv_k_alive: f64,
    /// Derived: alive with every rotor alive, so one speed serves all its rotors.
    intact: bool,
    /// The rotors' common speed limits `(min, max)`, rad/s, when they all have the same.
    uniform_speeds: Option<(f64, f64)>,
    /// Derived: largest force of the alive rotors, N.
    r: f64,
}

impl Group {
    /// The interval of tilts the group may take this step from tilt `prev`, rad: its range
    /// cut by the rate window (free servos have an unbounded range).
    #[inline]
    fn step_interval(&self, prev: f64, dt: f64) -> (f64, f64) {
        let (mut lo, mut hi) = match self.tilt {
            TiltKind::Free => (f64::NEG_INFINITY, f64::INFINITY),
            _ => (self.tilt_min, self.tilt_max),
        };
        if dt > 0.0 {
            // (Comparisons, not f64::max/min: the values are finite, no NaN rule needed.)
            let h = self.rate * dt;
            if prev - h > lo {
                lo = prev - h;
            }
            if prev + h < hi {
                hi = prev + h;
            }
        }
        (lo, hi)
    }
}

/// `sum_k c_k w_k` for six columns `c_k` of `M` entries, added in the order of the row sums
/// `c_0 w_0 + c_1 w_1 + ...` (the same bits), a column at a time (two lanes wide).
#[inline]
fn columns_times<const M: usize>(c: &[[f64; M]; 6], w: &Vec6) -> [f64; M] {
    let mut acc = [0.0; M];
    for j in 0..M {
        acc[j] = c[0][j] * w[0];
    }
    for k in 1..6 {
        for j in 0..M {
            acc[j] += c[k][j] * w[k];
        }
    }
    acc
}

/// The reference problem of one vehicle, with its per-step sets and tilt state.
///
/// Built once by every strategy; the per-step parts are overwritten in place.
#[derive(Debug, Clone)]
pub struct ReferenceProblem {
    n: usize,
    groups: Vec<Group>,
    rotor_k: Vec<f64>,
    rotor_drag: Vec<f64>,
    rotor_min: Vec<f64>,
    rotor_max: Vec<f64>,
    rotor_failed: Vec<bool>,
    /// Physical columns `A[:, j]` (rotor faults accounted, failed groups zero), 2n.
    pub(crate) cols_phys: Vec<Vec6>,
    /// Solver-coordinate columns, 2n.
    pub(crate) cols: Vec<Vec6>,
    /// Unconstrained solution map `P = A^T (A A^T + lambda W^-1)^-1`, rows of 6, 2n.
    pub(crate) p_rows: Vec<Vec6>,
    /// `P`'s six columns for a six-group vehicle (zero otherwise): `P w` as a sum of columns
    /// runs two lanes wide (the same products and sums, in the same order, as by rows).
    p_cols6: [[f64; 12]; 6],
    /// Columns of `A P` (6 x 6): the wrench of the unconstrained optimum is `A P w`.
    ap_cols: [Vec6; 6],
    /// Diagonal of W.
    pub(crate) w: Vec6,
    /// Diagonal of W^-1.
    pub(crate) w_inv: Vec6,
    /// lambda.
    pub(crate) lambda: f64,
    dt: f64,
    saturation_tolerance: f64,
    /// This step's sets, solver coordinates.
    pub(crate) sets: Vec<GroupSet>,
    prev_tilt: Vec<f64>,
    prev_dir: Vec<[f64; 2]>,
    /// `reach_k = sum_j |A_kj| f_max(j)`, N or N m: the largest magnitude `(A y)_k` can take
    /// over the sets, the scale of the residual's rounding (see [`Self::tolerance`]).
    reach: Vec6,
    /// Bumped on every reconfiguration, so strategies refresh their factorizations.
    pub(crate) revision: u64,
    /// The revision `sets` were computed for when `dt = 0` (they depend on the configuration
    /// only then, not on the previous tilts); `u64::MAX` when they must be recomputed.
    sets_revision: u64,
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn check_setting(field: &'static str, v: f64, positive: bool) -> Result<(), AllocError> {
    if !v.is_finite() {
        return Err(AllocError::InvalidSetting {
            field,
            reason: "must be finite",
            value: v,
        });
    }
    if v < 0.0 || (positive && v == 0.0) {
        return Err(AllocError::InvalidSetting {
            field,
            reason: if positive {
                "must be > 0"
            } else {
                "must be >= 0"
            },
            value: v,
        });
    }
    Ok(())
}

/// The read-out's lanes for a pair of groups (lane `l` for group `l` of the pair).
#[derive(Debug, Clone, Copy, Default)]
struct PairReadout {
    /// The forces, N.
    x: [[f64; 2]; 2],
    /// The tilt steps from the previous directions, rad.
    delta: [f64; 2],
    /// The magnitudes `f = |x|`, N.
    f: [f64; 2],
    /// `1 / f`, 1/N.
    inv_f: [f64; 2],
    /// One rotor's speed `sqrt(f / k)`, rad/s (`k` the alive rotors' summed coefficients).
    omega: [f64; 2],
}

/// [`PairReadout`] from two groups' forces `x`, previous unit directions `p` and `1 / k`,
/// two lanes at once: the steps by [`angle_between_pair`] when `steps` (else zero: neither
/// group tilts, or the pair is past the last group); `f`, `1 / f` and the speeds by the same
/// correctly rounded operations, so the same bits, as one group at a time.
#[inline]
fn readout_pair(x: [[f64; 2]; 2], p: [[f64; 2]; 2], inv_k: [f64; 2], steps: bool) -> PairReadout {
    // Lanes: component 0 of both forces in one vector, component 1 in the other.
    let [x0, x1] = f64x2::transpose([f64x2::new(x[0]), f64x2::new(x[1])]);
    let [p0, p1] = f64x2::transpose([f64x2::new(p[0]), f64x2::new(p[1])]);
    let f = (x0 * x0 + x1 * x1).sqrt();
    let delta = if steps {
        angle_between_pair(x0 * p1 - x1 * p0, x0 * p0 + x1 * p1, f)
    } else {
        f64x2::ZERO
    };
    PairReadout {
        x,
        delta: delta.to_array(),
        f: f.to_array(),
        inv_f: (f64x2::ONE / f).to_array(),
        omega: (f * f64x2::new(inv_k)).sqrt().to_array(),
    }
}

impl ReferenceProblem {
    /// Validates the vehicle and settings and builds the problem.
    ///
    /// # Errors
    /// [`AllocError::Vehicle`] for an invalid vehicle, [`AllocError::InvalidSetting`] for a bad
    /// setting, [`AllocError::RankDeficient`] when `lambda = 0` and `A` has rank below 6.
    pub fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError> {
        vehicle.validate()?;
        check_setting("dt_s", settings.dt_s, false)?;
        check_setting("saturation_tolerance", settings.saturation_tolerance, true)?;
        check_setting(
            "torque_priority_factor",
            settings.torque_priority_factor,
            true,
        )?;
        let n = vehicle.group_count();
        let mut groups = Vec::with_capacity(n);
        let (mut rotor_k, mut rotor_drag, mut rotor_min, mut rotor_max) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for arm in &vehicle.arms {
            let tilt = if arm.is_fixed_tilt() {
                TiltKind::Fixed
            } else if arm.is_unlimited_tilt() {
                TiltKind::Free
            } else {
                TiltKind::Limited
            };
            let h = arm.tilt_rate_max_rad_s * settings.dt_s;
            let (s, c) = sin_cos(h.min(FRAC_PI_2));
            let e = arm.tilt_axis();
            let z = arm.vertical_axis();
            let l = e.cross(&z);
            groups.push(Group {
                position: arm.position_m,
                lateral: [l.x, l.y, l.z],
                vertical: [z.x, z.y, z.z],
                tilt,
                tilt_min: arm.tilt_min_rad,
                tilt_max: arm.tilt_max_rad,
                rate: arm.tilt_rate_max_rad_s,
                rate_cs: (c, s),
                fixed_dir: dir(arm.tilt_min_rad),
                rotor_start: rotor_k.len(),
                rotor_count: arm.rotors.len(),
                failed: false,
                k_alive: 0.0,
                inv_k_alive: 0.0,
                intact: false,
                uniform_speeds: arm.rotors.first().and_then(|a| {
                    let lim = (a.speed_min_rad_s, a.speed_max_rad_s);
                    arm.rotors
                        .iter()
                        .all(|b| (b.speed_min_rad_s, b.speed_max_rad_s) == lim)
                        .then_some(lim)
                }),
                r: 0.0,
            });
            for rot in &arm.rotors {
                rotor_k.push(rot.thrust_coefficient);
                rotor_drag.push(rot.drag_sign * rot.drag_coefficient);
                rotor_min.push(rot.speed_min_rad_s);
                rotor_max.push(rot.speed_max_rad_s);
            }
        }
        let mut w = [0.0; 6];
        for (k, wk) in w.iter_mut().enumerate() {
            *wk = vehicle.allocation.wrench_weights[k];
            if k >= 3 && settings.priority == PriorityMode::TorqueFirst {
                *wk *= settings.torque_priority_factor;
            }
        }
        let w_inv = w.map(|x| 1.0 / x);
        let rotors = rotor_k.len();
        let mut p = Self {
            n,
            groups,
            rotor_failed: vec![false; rotors],
            rotor_k,
            rotor_drag,
            rotor_min,
            rotor_max,
            cols_phys: vec![[0.0; 6]; 2 * n],
            cols: vec![[0.0; 6]; 2 * n],
            p_rows: vec![[0.0; 6]; 2 * n],
            p_cols6: [[0.0; 12]; 6],
            ap_cols: [[0.0; 6]; 6],
            w,
            w_inv,
            lambda: vehicle.allocation.regularization,
            dt: settings.dt_s,
            saturation_tolerance: settings.saturation_tolerance,
            sets: vec![GroupSet::zero(); n],
            prev_tilt: vec![0.0; n],
            prev_dir: vec![[0.0, 1.0]; n],
            reach: [0.0; 6],
            revision: 0,
            sets_revision: u64::MAX,
        };
        for i in 0..n {
            let g = &p.groups[i];
            let a0 = 0.0_f64.clamp(g.tilt_min, g.tilt_max);
            p.prev_tilt[i] = a0;
            p.prev_dir[i] = dir(a0);
        }
        p.refresh()?;
        Ok(p)
    }

    /// Recomputes the columns, limits and the unconstrained map after a fault change.
    /// Allocation-free.
    fn refresh(&mut self) -> Result<(), AllocError> {
        for i in 0..self.n {
            let g = &mut self.groups[i];
            let range = g.rotor_start..g.rotor_start + g.rotor_count;
            let mut k = 0.0;
            let mut drag = 0.0;
            let mut fmax = 0.0;
            for j in range {
                if !self.rotor_failed[j] {
                    k += self.rotor_k[j];
                    drag += self.rotor_drag[j];
                    fmax += self.rotor_k[j] * self.rotor_max[j] * self.rotor_max[j];
                }
            }
            let dead = g.failed || k == 0.0;
            g.k_alive = if dead { 0.0 } else { k };
            g.inv_k_alive = if dead { 0.0 } else { 1.0 / k };
            g.intact = !dead
                && self.rotor_failed[g.rotor_start..g.rotor_start + g.rotor_count]
                    .iter()
                    .all(|&f| !f);
            g.r = if dead { 0.0 } else { fmax };
            let kappa = if dead { 0.0 } else { drag / k };
            let col = |u: [f64; 3]| {
                if dead {
                    return [0.0; 6];
                }
                let t = cross3(g.position, u);
                [
                    u[0],
                    u[1],
                    u[2],
                    t[0] + kappa * u[0],
                    t[1] + kappa * u[1],
                    t[2] + kappa * u[2],
                ]
            };
            let lat = col(g.lateral);
            let vert = col(g.vertical);
            self.cols_phys[2 * i] = lat;
            self.cols_phys[2 * i + 1] = vert;
            if g.tilt == TiltKind::Fixed {
                // y = [s, t] with x = t d + s d_perp; only t has a column.
                let d = g.fixed_dir;
                let mut c = [0.0; 6];
                for k in 0..6 {
                    c[k] = lat[k] * d[0] + vert[k] * d[1];
                }
                self.cols[2 * i] = [0.0; 6];
                self.cols[2 * i + 1] = c;
            } else {
                self.cols[2 * i] = lat;
                self.cols[2 * i + 1] = vert;
            }
        }
        self.reach = [0.0; 6];
        for (g, pair) in self.groups.iter().zip(self.cols.chunks_exact(2)) {
            for c in pair {
                for k in 0..6 {
                    self.reach[k] += c[k].abs() * g.r;
                }
            }
        }
        // S = A A^T + lambda W^-1; P = A^T S^-1.
        let mut s = Mat6::zero();
        for c in &self.cols {
            s.add_outer(c, 1.0);
        }
        for k in 0..6 {
            s.m[k][k] += self.lambda * self.w_inv[k];
        }
        let chol = s.cholesky().ok_or(AllocError::RankDeficient)?;
        for (row, c) in self.p_rows.iter_mut().zip(&self.cols) {
            *row = chol.solve(c);
        }
        self.p_cols6 = [[0.0; 12]; 6];
        if self.n == 6 {
            for (j, row) in self.p_rows.iter().enumerate() {
                for k in 0..6 {
                    self.p_cols6[k][j] = row[k];
                }
            }
        }
        self.ap_cols = [[0.0; 6]; 6];
        for (c, row) in self.cols.iter().zip(&self.p_rows) {
            for k in 0..6 {
                for l in 0..6 {
                    self.ap_cols[l][k] += c[k] * row[l];
                }
            }
        }
        self.revision += 1;
        Ok(())
    }

    /// Number of rotor groups.
    #[must_use]
    pub fn group_count(&self) -> usize {
        self.n
    }

    /// Number of rotors.
    #[must_use]
    pub fn rotor_count(&self) -> usize {
        self.rotor_k.len()
    }

    /// The tilt-rate step `dt`, s (0: no rate limit).
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        self.dt
    }

    /// Marks group `index` failed (or repaired): its force becomes zero, its rotors stop.
    ///
    /// # Errors
    /// [`AllocError::GroupOutOfRange`]; [`AllocError::RankDeficient`] if `lambda = 0` and the
    /// remaining groups lose rank (the previous configuration is then kept).
    pub fn set_group_failed(&mut self, index: usize, failed: bool) -> Result<(), AllocError> {
        let count = self.n;
        let g = self
            .groups
            .get_mut(index)
            .ok_or(AllocError::GroupOutOfRange { index, count })?;
        let old = g.failed;
        g.failed = failed;
        if let Err(e) = self.refresh() {
            self.groups[index].failed = old;
            self.refresh()?;
            return Err(e);
        }
        Ok(())
    }

    /// Marks rotor `rotor` of group `group` failed (or repaired): the group's limit and drag
    /// torque follow its remaining rotors.
    ///
    /// # Errors
    /// [`AllocError::GroupOutOfRange`], [`AllocError::RotorOutOfRange`],
    /// [`AllocError::RankDeficient`] as for [`Self::set_group_failed`].
    pub fn set_rotor_failed(
        &mut self,
        group: usize,
        rotor: usize,
        failed: bool,
    ) -> Result<(), AllocError> {
        let count = self.n;
        let g = self.groups.get(group).ok_or(AllocError::GroupOutOfRange {
            index: group,
            count,
        })?;
        if rotor >= g.rotor_count {
            return Err(AllocError::RotorOutOfRange {
                group,
                rotor,
                count: g.rotor_count,
            });
        }
        let j = g.rotor_start + rotor;
        let old = self.rotor_failed[j];
        self.rotor_failed[j] = failed;
        if let Err(e) = self.refresh() {
            self.rotor_failed[j] = old;
            self.refresh()?;
            return Err(e);
        }
        Ok(())
    }

    /// Sets the previous tilts (the servo positions), rad.
    ///
    /// # Errors
    /// [`AllocError::LengthMismatch`], [`AllocError::TiltOutOfRange`].
    pub fn reset(&mut self, tilts_rad: &[f64]) -> Result<(), AllocError> {
        if tilts_rad.len() != self.n {
            return Err(AllocError::LengthMismatch {
                field: "tilts_rad",
                expected: self.n,
                got: tilts_rad.len(),
            });
        }
        for (i, &a) in tilts_rad.iter().enumerate() {
            let g = &self.groups[i];
            let ok =
                a.is_finite() && (g.tilt == TiltKind::Free || (a >= g.tilt_min && a <= g.tilt_max));
            if !ok {
                return Err(AllocError::TiltOutOfRange {
                    group: i,
                    value: a,
                    min: g.tilt_min,
                    max: g.tilt_max,
                });
            }
        }
        for (i, &a) in tilts_rad.iter().enumerate() {
            self.prev_tilt[i] = a;
            self.prev_dir[i] = dir(a);
        }
        Ok(())
    }

    /// The tilts of the last step (servo positions), rad.
    #[must_use]
    pub fn tilts_rad(&self) -> &[f64] {
        &self.prev_tilt
    }

    /// The interval of tilts a group may take this step, rad: its range cut by the rate
    /// window around the previous tilt (free servos have an unbounded range).
    fn step_interval(&self, i: usize) -> (f64, f64) {
        self.groups[i].step_interval(self.prev_tilt[i], self.dt)
    }

    /// Computes this step's sets from the previous tilts. Allocation-free; trigonometry only
    /// where a range end bounds the wedge.
    /// The start every strategy shares: rejects a non-finite wrench or a wrongly sized output
    /// (`Err` with the info to return, the output untouched), prepares this step's sets and
    /// writes the unconstrained optimum `P w` into `y`; `Ok(active)` tells whether it leaves
    /// some group's set (some constraint is active at the optimum).
    pub(crate) fn begin(
        &mut self,
        wrench: &Vec6,
        out: &AllocationOutput,
        y: &mut [f64],
    ) -> Result<bool, AllocationInfo> {
        if !wrench.iter().all(|w| w.is_finite()) || !self.output_fits(out) {
            return Err(AllocationInfo::invalid());
        }
        self.prepare_step();
        self.unconstrained(wrench, y);
        Ok(!self.feasible(y))
    }

    pub(crate) fn prepare_step(&mut self) {
        if self.dt == 0.0 && self.sets_revision == self.revision {
            // Without the rate limit the sets depend on the configuration only.
            return;
        }
        self.sets_revision = if self.dt == 0.0 {
            self.revision
        } else {
            u64::MAX
        };
        for i in 0..self.n {
            let g = &self.groups[i];
            self.sets[i] = if g.r == 0.0 {
                GroupSet::zero()
            } else if g.tilt == TiltKind::Fixed {
                GroupSet::ray(g.r, [0.0, 1.0])
            } else if g.tilt == TiltKind::Free && self.dt > 0.0 && g.rate * self.dt <= FRAC_PI_2 {
                // A free servo's rate window (the common case): the symmetric wedge below,
                // without its interval arithmetic.
                let d = self.prev_dir[i];
                let (c, s) = g.rate_cs;
                GroupSet::wedge(g.r, d, rotate(d, (c, -s)), rotate(d, (c, s)))
            } else {
                let (lo, hi) = self.step_interval(i);
                let h = g.rate * self.dt;
                let width = hi - lo;
                if width >= TAU {
                    GroupSet::disc(g.r)
                } else if self.dt > 0.0 && h <= FRAC_PI_2 && width >= 2.0 * h * (1.0 - 1e-12) {
                    // (The tolerance: (a + h) - (a - h) rounds below 2 h; without it a third of
                    // the steps took the trigonometric branch below, measured.)
                    // Symmetric rate window, not cut by a range end: rotate the previous
                    // direction, no trigonometry.
                    let d = self.prev_dir[i];
                    let (c, s) = g.rate_cs;
                    GroupSet::wedge(g.r, d, rotate(d, (c, -s)), rotate(d, (c, s)))
                } else {
                    let (lo, hi) = if width > PI {
                        // Not convex: the half-turn inside the interval around the previous
                        // tilt (an inner approximation; exact when the interval is <= pi).
                        let centre = if self.dt > 0.0 {
                            self.prev_tilt[i].clamp(lo + FRAC_PI_2, hi - FRAC_PI_2)
                        } else {
                            0.5 * (lo + hi)
                        };
                        (centre - FRAC_PI_2, centre + FRAC_PI_2)
                    } else {
                        (lo, hi)
                    };
                    if hi - lo <= 0.0 {
                        GroupSet::ray(g.r, dir(lo))
                    } else {
                        GroupSet::wedge(g.r, dir(0.5 * (lo + hi)), dir(lo), dir(hi))
                    }
                }
            };
        }
    }

    /// This step's feasible set of group `i` (solver coordinates).
    #[must_use]
    pub fn set(&self, i: usize) -> &GroupSet {
        &self.sets[i]
    }

    /// Unconstrained optimum `y = P w` (solver coordinates) into `y`; for six groups by `P`'s
    /// columns, two lanes wide (the row sums' exact bits, tested).
    #[inline]
    pub(crate) fn unconstrained(&self, w: &Vec6, y: &mut [f64]) {
        if self.n == 6
            && let Ok(y) = <&mut [f64; 12]>::try_from(&mut *y)
        {
            *y = columns_times(&self.p_cols6, w);
            return;
        }
        for (yj, p) in y.iter_mut().zip(&self.p_rows) {
            *yj = p[0] * w[0] + p[1] * w[1] + p[2] * w[2] + p[3] * w[3] + p[4] * w[4] + p[5] * w[5];
        }
    }

    /// True when every group of `y` (solver coordinates) is in its set.
    #[inline]
    pub(crate) fn feasible(&self, y: &[f64]) -> bool {
        self.sets
            .iter()
            .enumerate()
            .all(|(i, s)| s.contains([y[2 * i], y[2 * i + 1]]))
    }

    /// Projects every group of `y` onto its set in place.
    pub(crate) fn project_all(&self, y: &mut [f64]) {
        for (i, s) in self.sets.iter().enumerate() {
            let (p, _) = s.project([y[2 * i], y[2 * i + 1]]);
            y[2 * i] = p[0];
            y[2 * i + 1] = p[1];
        }
    }

    /// `A y` in solver coordinates.
    #[inline]
    pub(crate) fn wrench_of(&self, y: &[f64]) -> Vec6 {
        let mut a = [0.0; 6];
        for (c, &yj) in self.cols.iter().zip(y) {
            for k in 0..6 {
                a[k] += c[k] * yj;
            }
        }
        a
    }

    /// The reference objective `1/2 (A y - w)^T W (A y - w) + 1/2 lambda |y|^2` in solver
    /// coordinates (equal in physical ones: the change of coordinates is a rotation).
    #[must_use]
    pub fn objective_solver(&self, y: &[f64], w: &Vec6) -> f64 {
        self.objective_and_residual(y, w).0
    }

    /// The gap a certificate must reach at a point with objective `f` and weighted residual
    /// `wr = W (A y - w)`: `tol_abs + tol_rel |f|` plus the rounding of `F` itself there. The
    /// residual `A y - w` is rounded to about `eps (|w_k| + reach_k)` in each component and `F`
    /// moves by `wr . dr`, so no evaluation of a gap is exact below
    /// `eps sum_k |wr_k| (|w_k| + reach_k)`; the allowance is 4 of those, capped at `1e-9 |f|`,
    /// so a certificate bounds `F - F*` by `tol_abs + (tol_rel + 1e-9) |f|` whatever it reads.
    /// (A gap tolerance below `F`'s own rounding let calls whose points were optimal to the
    /// last digits spend the whole work budget without certifying them.)
    #[inline]
    pub(crate) fn tolerance(&self, tol_abs: f64, tol_rel: f64, f: f64, wr: &Vec6, w: &Vec6) -> f64 {
        let mut s = 0.0;
        for k in 0..6 {
            s += wr[k].abs() * (w[k].abs() + self.reach[k]);
        }
        let rounding = (ROUNDING_ULPS * f64::EPSILON * s).min(ROUNDING_CAP * f.abs());
        tol_abs + tol_rel * f.abs() + rounding
    }

    /// [`Self::objective_solver`] and the weighted residual `W (A y - w)` (the gradients'
    /// common factor).
    #[inline]
    pub(crate) fn objective_and_residual(&self, y: &[f64], w: &Vec6) -> (f64, Vec6) {
        // Four, six and eight groups at a compiled count (the same arithmetic, unrolled).
        match (self.n, y.len()) {
            (4, 8) => self.objective_and_residual_n::<4>(y, w),
            (6, 12) => self.objective_and_residual_n::<6>(y, w),
            (8, 16) => self.objective_and_residual_n::<8>(y, w),
            _ => self.objective_and_residual_n::<0>(y, w),
        }
    }

    /// [`Self::objective_and_residual`] for `NG` groups at a compiled count (`0`: any), the
    /// same arithmetic in the same order.
    #[inline]
    pub(crate) fn objective_and_residual_n<const NG: usize>(
        &self,
        y: &[f64],
        w: &Vec6,
    ) -> (f64, Vec6) {
        let m = if NG > 0 {
            2 * NG
        } else {
            y.len().min(self.cols.len())
        };
        let (cols, y) = (&self.cols[..m], &y[..m]);
        let mut ay = [0.0; 6];
        for j in 0..m {
            for k in 0..6 {
                ay[k] += cols[j][k] * y[j];
            }
        }
        let mut f = 0.0;
        let mut wr = [0.0; 6];
        for k in 0..6 {
            let r = ay[k] - w[k];
            wr[k] = self.w[k] * r;
            f += 0.5 * wr[k] * r;
        }
        let mut yy = 0.0;
        for v in y {
            yy += v * v;
        }
        (f + 0.5 * self.lambda * yy, wr)
    }

    /// Upper triangle of the objective's Hessian `A^T W A + lambda I` (solver coordinates),
    /// column by column: what the QP and SOCP strategies hand their solvers.
    #[cfg(any(feature = "clarabel", feature = "osqp"))]
    pub(crate) fn hessian_upper_values(&self, out: &mut [f64]) {
        let m = self.cols.len();
        let mut k = 0;
        for j in 0..m {
            for i in 0..=j {
                let mut h = 0.0;
                for r in 0..6 {
                    h += self.cols[i][r] * self.w[r] * self.cols[j][r];
                }
                if i == j {
                    h += self.lambda;
                }
                out[k] = h;
                k += 1;
            }
        }
    }

    /// The objective's linear term `-A^T W w` (solver coordinates) into `q`.
    #[cfg(any(feature = "clarabel", feature = "osqp"))]
    pub(crate) fn linear_cost(&self, w: &Vec6, q: &mut [f64]) {
        for (qj, c) in q.iter_mut().zip(&self.cols) {
            *qj = -(0..6).map(|r| c[r] * self.w[r] * w[r]).sum::<f64>();
        }
    }

    /// Physical `x` (lateral, vertical per group) to solver coordinates.
    fn to_solver(&self, i: usize, x: [f64; 2]) -> [f64; 2] {
        if self.groups[i].tilt == TiltKind::Fixed {
            let d = self.groups[i].fixed_dir;
            // y = [s, t]: t = x . d, s = x . d_perp with d_perp = [d1, -d0].
            [x[0] * d[1] - x[1] * d[0], x[0] * d[0] + x[1] * d[1]]
        } else {
            x
        }
    }

    /// The reference objective of a physical solution `x` (`2n` values, lateral and vertical
    /// per group) for the wrench `w` (`[fx, fy, fz, tx, ty, tz]`, N and N m).
    #[must_use]
    pub fn objective(&self, x: &[f64], w: &[f64; 6]) -> f64 {
        let mut f = 0.0;
        let mut ax = [0.0; 6];
        for (c, &xj) in self.cols_phys.iter().zip(x) {
            for k in 0..6 {
                ax[k] += c[k] * xj;
            }
        }
        for k in 0..6 {
            let r = ax[k] - w[k];
            f += 0.5 * self.w[k] * r * r;
        }
        f + 0.5 * self.lambda * x.iter().map(|v| v * v).sum::<f64>()
    }

    /// Largest distance of a group of physical `x` from this step's feasible set, N.
    /// A failed group must be at zero.
    #[must_use]
    pub fn constraint_violation(&self, x: &[f64]) -> f64 {
        let mut worst = 0.0_f64;
        for i in 0..self.n {
            let y = self.to_solver(i, [x[2 * i], x[2 * i + 1]]);
            worst = worst.max(self.sets[i].distance(y));
        }
        worst
    }

    /// Relative KKT residual of a physical `x` for wrench `w`, needing no second solver:
    /// `max_i |Proj_T(q_i)| / max_i (lambda |x_i| + |A_i^T W (A x - w)|)`, where
    /// `q_i = -grad_i F(x)` and `T` is the tangent cone of the group's set at `x_i` (a point
    /// within `1e-9 f_max` of a boundary piece counts as on it). Zero exactly when `-grad F`
    /// lies in the normal cone at every group (first-order optimality of a convex problem);
    /// scale-free, so one tolerance serves hover and saturated wrenches. A solution strictly
    /// inside an active cone (an interior-point stop) scores near 1 on that group.
    #[must_use]
    pub fn kkt_residual(&self, x: &[f64], w: &[f64; 6]) -> f64 {
        let mut ys = [0.0; 2];
        let mut ay = [0.0; 6];
        for i in 0..self.n {
            let yi = self.to_solver(i, [x[2 * i], x[2 * i + 1]]);
            for k in 0..6 {
                ay[k] += self.cols[2 * i][k] * yi[0] + self.cols[2 * i + 1][k] * yi[1];
            }
        }
        let mut wr = [0.0; 6];
        for k in 0..6 {
            wr[k] = self.w[k] * (ay[k] - w[k]);
        }
        let mut worst = 0.0_f64;
        let mut norm = 0.0_f64;
        for i in 0..self.n {
            let set = &self.sets[i];
            if set.kind == SetKind::Zero {
                continue;
            }
            let y = self.to_solver(i, [x[2 * i], x[2 * i + 1]]);
            ys[0] = y[0];
            ys[1] = y[1];
            let mut aw = [0.0; 2];
            for (j, a) in aw.iter_mut().enumerate() {
                let c = &self.cols[2 * i + j];
                *a = (0..6).map(|k| c[k] * wr[k]).sum::<f64>();
            }
            let q = [
                -(self.lambda * ys[0] + aw[0]),
                -(self.lambda * ys[1] + aw[1]),
            ];
            let scale = self.lambda * sqrt(dot(ys, ys)) + sqrt(dot(aw, aw));
            let t = tangent_projection(set, ys, q);
            worst = worst.max(sqrt(dot(t, t)));
            norm = norm.max(scale);
        }
        worst / norm.max(1e-300)
    }

    /// Duality gap certificate of a physical `x` for wrench `w`, needing no second solver:
    /// `F(x) + phi(u)` with `u = W (A x - w)` and the Fenchel dual of (R1)-(R2) in the wrench
    /// variable, `phi(u) = u^T w + 1/2 u^T W^-1 u + sum_i h_i(-A_i^T u)` with
    /// `h_i(s) = max_{x in C_i} s.x - lambda/2 |x|^2` (attained at `Proj_{C_i}(s / lambda)`). By
    /// weak duality `F(x) - F* <= gap` for any feasible `x`; it is zero exactly at the optimum
    /// (then `u` is the optimal dual). Needs `lambda > 0`. Independent of the certificate
    /// `realtime` uses, so tests can cross-check it; with `lambda` small it magnifies the
    /// rounding of `u` by `1 / lambda`, so it is a loose bound near attainable optima.
    #[must_use]
    pub fn duality_gap(&self, x: &[f64], w: &[f64; 6]) -> f64 {
        let mut ay = [0.0; 6];
        let mut yy = 0.0;
        let mut ys = alloc::vec::Vec::with_capacity(2 * self.n);
        for i in 0..self.n {
            let yi = self.to_solver(i, [x[2 * i], x[2 * i + 1]]);
            ys.push(yi[0]);
            ys.push(yi[1]);
        }
        for (c, &yj) in self.cols.iter().zip(&ys) {
            for k in 0..6 {
                ay[k] += c[k] * yj;
            }
            yy += yj * yj;
        }
        let mut u = [0.0; 6];
        let mut primal = 0.5 * self.lambda * yy;
        let mut phi = 0.0;
        for k in 0..6 {
            let r = ay[k] - w[k];
            primal += 0.5 * self.w[k] * r * r;
            u[k] = self.w[k] * r;
            phi += u[k] * w[k] + 0.5 * self.w_inv[k] * u[k] * u[k];
        }
        for i in 0..self.n {
            let c0 = &self.cols[2 * i];
            let c1 = &self.cols[2 * i + 1];
            let s = [
                -(0..6).map(|k| c0[k] * u[k]).sum::<f64>(),
                -(0..6).map(|k| c1[k] * u[k]).sum::<f64>(),
            ];
            let (p, _) = self.sets[i].project([s[0] / self.lambda, s[1] / self.lambda]);
            phi += s[0] * p[0] + s[1] * p[1] - 0.5 * self.lambda * (p[0] * p[0] + p[1] * p[1]);
        }
        primal + phi
    }

    /// Writes the output of solution `y` (solver coordinates): group forces, tilts (continuous,
    /// within their limits and the rate window), rotor speeds (within their limits), and the
    /// info. Updates the tilt state. Allocation-free.
    pub(crate) fn finish(
        &mut self,
        w: &Vec6,
        y: &[f64],
        out: &mut AllocationOutput,
        solver_status: Status,
        iterations: u32,
        active: bool,
    ) -> AllocationInfo {
        let ay = self.wrench_of(y);
        self.finish_with(w, y, &ay, out, solver_status, iterations, active)
    }

    /// `A P w`, the wrench of the unconstrained optimum, by columns (two lanes wide), in the
    /// order of the row sums.
    #[inline]
    fn wrench_of_unconstrained(&self, w: &Vec6) -> Vec6 {
        columns_times(&self.ap_cols, w)
    }

    /// [`Self::finish`] for the unconstrained optimum `y = P w` that [`Self::begin`] wrote
    /// (feasible): its wrench is `(A P) w`, a 6 x 6 product instead of `A y`.
    pub(crate) fn finish_unconstrained(
        &mut self,
        w: &Vec6,
        y: &[f64],
        out: &mut AllocationOutput,
    ) -> AllocationInfo {
        let ay = self.wrench_of_unconstrained(w);
        self.finish_with(w, y, &ay, out, Status::Solved, 0, false)
    }

    /// [`Self::finish`] with the wrench `ay = A y` given.
    #[allow(clippy::too_many_arguments)]
    fn finish_with(
        &mut self,
        w: &Vec6,
        y: &[f64],
        ay: &Vec6,
        out: &mut AllocationOutput,
        solver_status: Status,
        iterations: u32,
        active: bool,
    ) -> AllocationInfo {
        let n = self.n;
        // Slices of exact length let the compiler drop the per-index bounds checks.
        let y = &y[..2 * n];
        let mut saturated = false;
        let mut objective = 0.5 * self.lambda * y.iter().map(|v| v * v).sum::<f64>();
        for k in 0..6 {
            let r = ay[k] - w[k];
            objective += 0.5 * self.w[k] * r * r;
            if r.abs() > self.saturation_tolerance {
                saturated = true;
            }
        }
        let dt = self.dt;
        let forces = &mut out.group_forces_n[..2 * n];
        let tilts = &mut out.tilt_angles_rad[..n];
        let groups = &self.groups[..n];
        let prev_tilts = &mut self.prev_tilt[..n];
        let prev_dirs = &mut self.prev_dir[..n];
        // True while every group's rotors make exactly its force: then the achieved wrench is
        // `A y` (up to rounding), already computed.
        let mut exact = true;
        // The group's force in body coordinates (a fixed-tilt group's solver coordinates are
        // along and across its direction).
        let force = |i: usize| {
            let yi = [y[2 * i], y[2 * i + 1]];
            if groups[i].tilt == TiltKind::Fixed {
                let d = groups[i].fixed_dir;
                [yi[1] * d[0] + yi[0] * d[1], yi[1] * d[1] - yi[0] * d[0]]
            } else {
                yi
            }
        };
        // Blocks of up to six groups: their pairs' lanes first (the last group twice for an
        // odd count), independent chains of divisions and square roots that overlap
        // when nothing else comes between them, then each group's output.
        let mut b0 = 0;
        while b0 < n {
            let mut lanes = [PairReadout::default(); 3];
            // (Past the last group a pair repeats it without its steps: an exit there instead
            // made the six-group read-out 2% slower, measured.)
            for (k, lane) in lanes.iter_mut().enumerate() {
                let i = (b0 + 2 * k).min(n - 1);
                let j = (i + 1).min(n - 1);
                let tilting = |g: &Group| g.tilt != TiltKind::Fixed;
                let steps = b0 + 2 * k < n && (tilting(&groups[i]) || tilting(&groups[j]));
                *lane = readout_pair(
                    [force(i), force(j)],
                    [prev_dirs[i], prev_dirs[j]],
                    [groups[i].inv_k_alive, groups[j].inv_k_alive],
                    steps,
                );
            }
            for l in 0..6 {
                let i = b0 + l;
                if i >= n {
                    break;
                }
                let g = &groups[i];
                let (lane, m) = (&lanes[l / 2], l % 2);
                let (x, f) = (lane.x[m], lane.f[m]);
                forces[2 * i] = x[0];
                forces[2 * i + 1] = x[1];
                let prev = prev_tilts[i];
                let mut tilt = prev;
                if g.tilt == TiltKind::Fixed {
                    tilt = g.tilt_min;
                    prev_dirs[i] = g.fixed_dir;
                } else if f > FORCE_EPSILON_N && g.r > 0.0 {
                    // Angle from the previous direction: continuous, no 2 pi jumps.
                    tilt = prev + lane.delta[m];
                    // Past a range end by a turn's worth: the same direction a turn back (only
                    // when that lies in the range; a rounding excess at an end must not send the
                    // tilt to the far end of the window, measured: it left the direction and the
                    // tilt one rate step apart).
                    if g.tilt == TiltKind::Limited {
                        if tilt > g.tilt_max && tilt - TAU >= g.tilt_min {
                            tilt -= TAU;
                        } else if tilt < g.tilt_min && tilt + TAU <= g.tilt_max {
                            tilt += TAU;
                        }
                    }
                    if g.tilt == TiltKind::Limited || dt > 0.0 {
                        let (lo, hi) = g.step_interval(prev, dt);
                        tilt = if tilt < lo {
                            lo
                        } else if tilt > hi {
                            hi
                        } else {
                            tilt
                        };
                    }
                    let inv = lane.inv_f[m];
                    prev_dirs[i] = [x[0] * inv, x[1] * inv];
                } else {
                    // Too little force for a direction: the rotors keep the previous one.
                    exact = false;
                }
                tilts[i] = tilt;
                prev_tilts[i] = tilt;
                // Rotor speeds: one speed per group, clamped to each rotor's limits.
                let omega = lane.omega[m];
                let range = g.rotor_start..g.rotor_start + g.rotor_count;
                let speeds = &mut out.rotor_speeds_rad_s[range.clone()];
                let (smin, smax) = (
                    &self.rotor_min[range.clone()],
                    &self.rotor_max[range.clone()],
                );
                if g.intact
                    && let Some((lo, hi)) = g.uniform_speeds
                {
                    // (Comparisons, not f64::max/min: the speed is finite, no NaN rule needed.)
                    let c = if omega < lo {
                        lo
                    } else if omega > hi {
                        hi
                    } else {
                        omega
                    };
                    exact &= c == omega;
                    // (The common pair written directly: a fill of unknown length is a memset call.)
                    if let [a, b] = speeds {
                        *a = c;
                        *b = c;
                    } else {
                        speeds.fill(c);
                    }
                } else if g.intact {
                    for ((s, &lo), &hi) in speeds.iter_mut().zip(smin).zip(smax) {
                        let c = omega.max(lo).min(hi);
                        exact &= c == omega;
                        *s = c;
                    }
                } else {
                    exact = false;
                    let failed = &self.rotor_failed[range];
                    for (((s, &lo), &hi), &dead) in
                        speeds.iter_mut().zip(smin).zip(smax).zip(failed)
                    {
                        *s = if g.r == 0.0 || dead {
                            0.0
                        } else {
                            omega.max(lo).min(hi)
                        };
                    }
                }
            }
            b0 += 6;
        }
        let achieved = if exact { *ay } else { self.rotor_wrench(out) };
        let mut unallocated = [0.0; 6];
        for k in 0..6 {
            unallocated[k] = w[k] - achieved[k];
        }
        let status = match solver_status {
            Status::Solved if saturated => Status::Saturated,
            s => s,
        };
        AllocationInfo {
            status,
            achieved_wrench: achieved,
            unallocated_wrench: unallocated,
            iterations,
            active,
            objective,
            certificate: crate::Certificate::None,
        }
    }

    /// The wrench the rotor speeds of `out` make along the directions `finish` just stored
    /// (`f_cmd = sum k_j s_j^2` per group along its thrust direction), N and N m.
    fn rotor_wrench(&self, out: &AllocationOutput) -> Vec6 {
        let mut achieved = [0.0; 6];
        for (i, g) in self.groups[..self.n].iter().enumerate() {
            let range = g.rotor_start..g.rotor_start + g.rotor_count;
            let f_cmd: f64 = out.rotor_speeds_rad_s[range.clone()]
                .iter()
                .zip(&self.rotor_k[range])
                .map(|(s, k)| k * s * s)
                .sum();
            let unit = self.prev_dir[i];
            let xc = [unit[0] * f_cmd, unit[1] * f_cmd];
            let (c0, c1) = (&self.cols_phys[2 * i], &self.cols_phys[2 * i + 1]);
            for k in 0..6 {
                achieved[k] += c0[k] * xc[0] + c1[k] * xc[1];
            }
        }
        achieved
    }

    /// True when `out` has the sizes of this vehicle.
    pub(crate) fn output_fits(&self, out: &AllocationOutput) -> bool {
        out.group_forces_n.len() == 2 * self.n
            && out.tilt_angles_rad.len() == self.n
            && out.rotor_speeds_rad_s.len() == self.rotor_k.len()
    }

    /// An output sized for this vehicle, holding the current tilts and idle speeds.
    #[must_use]
    pub fn new_output(&self) -> AllocationOutput {
        AllocationOutput {
            rotor_speeds_rad_s: vec![0.0; self.rotor_k.len()],
            tilt_angles_rad: self.prev_tilt.clone(),
            group_forces_n: vec![0.0; 2 * self.n],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{uniform, vehicles, wrench};

    /// The projection onto a wedge keeps a point on an edge's line there: on half-turn wedges
    /// (a servo range wider than a half turn, both edges on one line) whose bisector is at a
    /// random angle, points on the edge line up to a hair either side of it (1e-15 of their
    /// length, the rounding of a projection) move by at most 1e-12 N, never to the apex;
    /// projecting twice moves no further; a point in the polar region (none on a half turn)
    /// still goes to the apex of a narrower wedge. With the apex fallback alone, a point on the line was moved by
    /// its whole length in about 2% of these cases (random vehicles measured a "violation"
    /// of 6 N and `realtime` ended up to 1e8 times worse than Clarabel).
    #[test]
    fn a_point_on_a_wedges_edge_stays_on_it() {
        let mut u = uniform(0xed9e);
        let mut moved_before = 0;
        for _ in 0..20_000 {
            let centre = PI * u();
            let set = GroupSet::wedge(
                20.0,
                dir(centre),
                dir(centre - FRAC_PI_2),
                dir(centre + FRAC_PI_2),
            );
            for edge in [set.d_lo, set.d_hi] {
                let t = 20.0 * (0.5 * u() + 0.5);
                let hair = 1e-15 * t * u();
                let v = [t * edge[0] + hair * set.c[0], t * edge[1] + hair * set.c[1]];
                let (p, _) = set.project(v);
                let moved = sqrt(dot([v[0] - p[0], v[1] - p[1]], [v[0] - p[0], v[1] - p[1]]));
                assert!(moved <= 1e-12, "centre {centre} v {v:?} -> {p:?}");
                let (q, _) = set.project(p);
                assert!((q[0] - p[0]).abs() <= 1e-12 && (q[1] - p[1]).abs() <= 1e-12);
                // What the apex fallback alone gave: the whole point, or a hair.
                let ph = dot(v, set.n_hi);
                let pl = dot(v, set.n_lo);
                let inside = ph <= 0.0 && pl <= 0.0 && dot(v, set.c) >= 0.0;
                let by_tests =
                    (ph > 0.0 && dot(v, set.d_hi) > 0.0) || (pl > 0.0 && dot(v, set.d_lo) > 0.0);
                moved_before += usize::from(!inside && !by_tests);
            }
        }
        // The case under test occurs.
        assert!(moved_before > 300, "{moved_before}");
        // The polar region of a 60-degree wedge still projects to the apex.
        let narrow = GroupSet::wedge(20.0, dir(0.0), dir(-0.5), dir(0.5));
        let (p, _) = narrow.project([0.3, -3.0]);
        assert_eq!(p, [0.0, 0.0]);
    }

    /// The read-out's pair lanes give one group at a time's bits for `f = |x|`, `1 / f` and
    /// the speed `sqrt(f / k)`, and its steps match libm's `atan2` of the same cross and dot
    /// products to 1e-15 rad (100,000 pairs: forces up to 40 N, random previous directions).
    #[test]
    fn the_pair_readout_is_the_one_group_readout() {
        let mut u = uniform(0x9a1e);
        for _ in 0..100_000 {
            let mut x = [[0.0; 2]; 2];
            let mut p = [[0.0; 2]; 2];
            let mut inv_k = [0.0; 2];
            for l in 0..2 {
                // (`u` is uniform on [-1, 1).)
                x[l] = [40.0 * u(), 40.0 * u()];
                let a = 7.0 * u();
                p[l] = [libm::sin(a), libm::cos(a)];
                inv_k[l] = 1e6 * (1.5 + u());
            }
            let r = readout_pair(x, p, inv_k, true);
            for l in 0..2 {
                let f = sqrt(dot(x[l], x[l]));
                assert_eq!(r.x[l], x[l]);
                assert_eq!(r.f[l].to_bits(), f.to_bits());
                assert_eq!(r.inv_f[l].to_bits(), (1.0 / f).to_bits());
                assert_eq!(r.omega[l].to_bits(), sqrt(f * inv_k[l]).to_bits());
                let (c, d) = (
                    x[l][0] * p[l][1] - x[l][1] * p[l][0],
                    x[l][0] * p[l][0] + x[l][1] * p[l][1],
                );
                let want = libm::atan2(c, d);
                assert!(
                    (r.delta[l] - want).abs() <= 1e-15,
                    "{} against {want}",
                    r.delta[l]
                );
            }
        }
    }

    /// The read-out takes groups in pairs, the last one twice for an odd count: on vehicles of
    /// 1 to 7 groups (the eight-group vehicle's arm around a circle), every tilting group's
    /// tilt points along its force and its rotors spin at `sqrt(f / k)` within their limits,
    /// over 300 wrenches each (dt = 0: no window clamps the tilt).
    #[test]
    fn the_pair_readout_serves_any_group_count() {
        use crate::{Allocator, Realtime};
        let base =
            Vehicle::from_toml_str(include_str!("../tests/vehicles/octo_tilt_rotor.toml")).unwrap();
        let mut sym = uniform(0x0dd5);
        for n in 1..=7 {
            let mut v = base.clone();
            let arm = v.arms[0].clone();
            v.arms = (0..n)
                .map(|k| {
                    let a = TAU * (k as f64 + 0.5) / n as f64;
                    let mut m = arm.clone();
                    m.position_m = [0.35 * a.cos(), 0.35 * a.sin(), 0.0];
                    m.tilt_axis = [a.cos(), a.sin(), 0.0];
                    m
                })
                .collect();
            let mut rt = Realtime::new(&v, &AllocatorSettings::default()).unwrap();
            let mut out = rt.new_output();
            for _ in 0..300 {
                let w = wrench(&v, 30.0, &mut sym);
                rt.allocate(&w, &mut out);
                let mut r0 = 0;
                for (i, arm) in v.arms.iter().enumerate() {
                    let x = [out.group_forces_n[2 * i], out.group_forces_n[2 * i + 1]];
                    let f = sqrt(dot(x, x));
                    let t = out.tilt_angles_rad[i];
                    if f > 1e-3 {
                        let (st, ct) = sin_cos(t);
                        assert!(
                            (x[0] - f * st).abs() <= 1e-9 * f && (x[1] - f * ct).abs() <= 1e-9 * f,
                            "{n} groups, group {i}: tilt {t} against force {x:?}"
                        );
                    }
                    let k: f64 = arm.rotors.iter().map(|r| r.thrust_coefficient).sum();
                    for (j, rotor) in arm.rotors.iter().enumerate() {
                        let want = sqrt(f / k).clamp(rotor.speed_min_rad_s, rotor.speed_max_rad_s);
                        let got = out.rotor_speeds_rad_s[r0 + j];
                        assert!(
                            (got - want).abs() <= 1e-12 * want,
                            "{n} groups, group {i}: speed {got} against {want}"
                        );
                    }
                    r0 += arm.rotors.len();
                }
            }
        }
    }

    /// `P w` and `A P w` by columns (six groups) are the row sums' exact bits: the same
    /// products added in the same order, so the change of layout changed no call's path.
    #[test]
    fn the_column_products_are_the_row_sums_bit_for_bit() {
        let mut sym = uniform(0xc015);
        for (name, v) in vehicles() {
            let p = ReferenceProblem::new(&v, &AllocatorSettings::default()).unwrap();
            let m = 2 * p.group_count();
            let mut y = vec![0.0; m];
            for k in 0..300 {
                let w = wrench(&v, [1.0, 30.0, 1000.0][k % 3], &mut sym);
                p.unconstrained(&w, &mut y);
                for (j, row) in p.p_rows.iter().enumerate() {
                    let by_row = row[0] * w[0]
                        + row[1] * w[1]
                        + row[2] * w[2]
                        + row[3] * w[3]
                        + row[4] * w[4]
                        + row[5] * w[5];
                    assert_eq!(y[j].to_bits(), by_row.to_bits(), "{name} call {k}, row {j}");
                }
                let mut ay = [0.0; 6];
                for (c, row) in ay.iter_mut().enumerate() {
                    let r: Vec6 = core::array::from_fn(|l| p.ap_cols[l][c]);
                    *row = r[0] * w[0]
                        + r[1] * w[1]
                        + r[2] * w[2]
                        + r[3] * w[3]
                        + r[4] * w[4]
                        + r[5] * w[5];
                }
                let by_cols = p.wrench_of_unconstrained(&w);
                for c in 0..6 {
                    assert_eq!(
                        by_cols[c].to_bits(),
                        ay[c].to_bits(),
                        "{name} call {k}, A P w {c}"
                    );
                }
            }
        }
    }

    /// The certificates' rounding allowance covers the rounding of `F` itself: `F` summed in
    /// the opposite order over the columns differs from [`ReferenceProblem::objective_solver`]
    /// by less than the allowance (forces of 10 to 1000 N, points on and inside the sets); the
    /// estimate stays strictly below its cap, `1e-9 F`, on all these calls (the cap only
    /// guards far-off data), and it is not loose: its median over the differences is below
    /// 100 (measured: 31, the least 5.3, over 1,333 calls that round differently).
    #[test]
    fn the_rounding_allowance_covers_the_objectives_rounding_within_its_cap() {
        let mut sym = uniform(0x70_1e);
        let mut covered = 0;
        let mut ratios = vec![];
        for (name, v) in vehicles() {
            let mut p = ReferenceProblem::new(&v, &AllocatorSettings::default()).unwrap();
            let out = p.new_output();
            let m = 2 * p.group_count();
            let mut y = vec![0.0; m];
            for k in 0..400 {
                let s = [10.0, 100.0, 1000.0][k % 3];
                let w = wrench(&v, s, &mut sym);
                p.begin(&w, &out, &mut y).unwrap();
                // The unconstrained point projected (on the boundaries), or shrunk inside.
                p.project_all(&mut y);
                if k % 2 == 1 {
                    y.iter_mut().for_each(|x| *x *= 0.5 + 0.5 * sym().abs());
                }
                let (f, wr) = p.objective_and_residual(&y, &w);
                // The same F, summed in the opposite order.
                let mut ay = [0.0; 6];
                for j in (0..m).rev() {
                    for (a, c) in ay.iter_mut().zip(&p.cols[j]) {
                        *a += c * y[j];
                    }
                }
                let mut f2 = 0.5 * p.lambda * y.iter().rev().map(|x| x * x).sum::<f64>();
                for kk in (0..6).rev() {
                    let r = ay[kk] - w[kk];
                    f2 += 0.5 * p.w[kk] * r * r;
                }
                let allowance = p.tolerance(0.0, 0.0, f, &wr, &w);
                assert!(
                    allowance < ROUNDING_CAP * f.abs(),
                    "{name} call {k}: the allowance {allowance} reached its cap (F {f})"
                );
                assert!(
                    (f - f2).abs() <= allowance,
                    "{name} call {k}: F {f} and {f2} differ by more than {allowance}"
                );
                if f != f2 {
                    covered += 1;
                    ratios.push(allowance / (f - f2).abs());
                }
            }
        }
        // The two orders do round differently: the check is not vacuous.
        assert!(covered > 100, "only {covered} calls rounded differently");
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        assert!(
            median < 100.0,
            "the allowance is {median} times the rounding (median)"
        );
    }
}
