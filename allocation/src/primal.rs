//! The primal active-set Newton method that gives `realtime` its start (see the crate docs,
//! "the real-time solver"): feasible iterates, one mode per group, Newton steps on the
//! problem restricted to the modes, with the arcs as curved constraints.
//!
//! Modes and their variables: free (`y_i`, 2), on the arc (arc length `s` along the tangent,
//! 1; `y_i = r (y_i + s tau_i) / |y_i + s tau_i|`), on an edge's line (`t`, 1;
//! `y_i = t d_e`), at a corner (`y_i = r d_e`, 0) or at the apex (`y_i = 0`, 0). With `v` the
//! variables and `J` their 2 x k Jacobian per group, the Newton system is
//! `(B^T W B + lambda J^T J + diag(mu_arc)) dv = -J^T grad F` with `B = A J`, where
//! `mu_i = -(y_i . grad_i F) / r_i^2` is the arc's multiplier: the curvature of the circle
//! enters the Hessian exactly through it (Riemannian Newton on the arcs).

use crate::linalg::{Mat6, Vec6, ldl_in_place, ldl_padded, ldl_padded_solve, ldl_solve_in_place};

/// Variables up to which the Newton system lives on the stack in a fixed-size array (six
/// free groups); larger vehicles use the heap buffers sized at construction.
const KFIX: usize = 12;

/// The reduced gradient a solved restricted problem leaves, relative to the gradient's
/// largest component: a tenth of the tests' KKT tolerance, 1e-6 (Newton's last step takes it
/// from about 1e-6 to the rounding level, so this costs at most one step; measured on 40,000
/// of the bench's saturated wrenches, 1e-8 took 3% more steps: 267,195 against 259,418).
const KKT_REL: f64 = 1e-7;

/// The stall rule: a slow step is an accepted Newton step that decreased F by less than
/// `SLOW_DECREASE` of it while the reduced gradient stayed above `SLOW_REDUCED` of the
/// gradient's scale (the crawl of a near-degenerate optimum, whose arc multipliers are of the
/// order of lambda: Newton's quadratic region shrinks to almost nothing, because the
/// retraction's curvature moves the wrench at second order against a curvature of order
/// lambda). After one slow step the full step gets a second-order correction (see
/// `second_order_correction`); after `SLOW_STEPS` in a row the run hands over to the dual
/// fallback. Measured on 20,000 random calls (forces 10, 40 or 150 N) per vehicle, calls that
/// reached the last fallback (then a log barrier) without the correction -> with it:
/// quadrotor 103 -> 5, eight-group vehicle 41 -> 21 and, with the rate limit, 377 -> 89; the
/// paper's vehicle with the rate limit: most steps 93 -> 30.
const SLOW_STEPS: u32 = 5;
/// A blocking step at most this fraction of the Newton step counts as blocked at once.
const ALPHA_AT_ONCE: f64 = 1e-12;
/// The decrement, relative to F, below which the steepest wrong-sign arc is released before
/// the restricted problem is solved (a group the start clipped onto its arc whose optimum is
/// inside; waiting for the full solution cost about five Newton steps each, measured).
const EARLY_RELEASE: f64 = 1e-2;
const SLOW_DECREASE: f64 = 1e-3;
const SLOW_REDUCED: f64 = 0.1;
/// A crawling step decreases F by under `CRAWL_DEC` of it while the reduced gradient stays
/// above `CRAWL_RATIO` of the gradient's scale and above 0.8 of the previous step's: Newton's
/// full steps come out short (on the traced crawls, about 1/80 of the way: the arc term of
/// the Newton matrix, the multiplier read from the point's gradient, is far above the
/// optimum's curvature, of the order of lambda). After two such steps in a row the next full
/// step is doubled while F falls, up to `FORWARD_MAX` Newton steps (`Primal::forward`).
/// Measured on 24,000,000 random calls (`budget_misses`, twelve seeds): calls left
/// uncertified by the work budget 48 -> 32, more than 1e-6 above Clarabel 14 -> 7, and with
/// the primal steps from the wrench dual's worse point (`Realtime::solve_active`) 48 -> 23 and
/// 14 -> 6; 0.4% more instructions on the bench's saturated calls (callgrind,
/// `saturated_calls 10000`: 263.8M -> 264.9M), whose paths it barely changes (136,746 ->
/// 136,727 iterations on 40,000). Triggered after one crawling step (variant 2 of session 11)
/// it cost more and certified fewer; on the existing slow-step count (`SLOW_DECREASE`), after
/// one or two slow steps, 48 -> 37-38.
const CRAWL_DEC: f64 = 1e-2;
const CRAWL_RATIO: f64 = 0.5;
const FORWARD_MAX: f64 = 64.0;
/// A sweep of block coordinate descent that moves no group by more than this fraction of its
/// radius ends the sweeps (a warm start from the previous step's solution).
const SWEEP_STOP: f64 = 1e-3;
use crate::problem::{GroupSet, ReferenceProblem, SetKind};
use alloc::vec;
use alloc::vec::Vec;
use omav_model::math::sqrt;

/// A group's place in the restricted problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PMode {
    /// Inside: both coordinates free.
    Free,
    /// On the arc `|y_i| = r_i`, inside the wedge.
    Arc,
    /// On the line of an edge (`hi`: the edge at the highest tilt; rays use `true`).
    Line { hi: bool },
    /// At the corner of the arc and an edge.
    Corner { hi: bool },
    /// At the origin.
    Apex,
}

/// The vehicle's precomputed blocks a run reads: `A_i A_i^T` per group (the certificate's
/// Woodbury form) and the Gram blocks of `A^T W A + lambda I` (the Newton system).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Blocks<'a> {
    pub(crate) g_blocks: &'a [Mat6],
    pub(crate) gram: &'a [[f64; 4]],
}

/// How the lean loop ([`Primal::lean`]) ends: the point certified, the cap reached, handed
/// over to the general loop, or its modes changed (the loop goes on at the new variable
/// count). With the point's `F`, residual `W (A y - w)`, and whether an accepted Newton step
/// reached it.
#[derive(Debug, Clone, Copy)]
enum LeanExit {
    Certified,
    Capped,
    Handover {
        f: f64,
        wr: Vec6,
        after_step: bool,
        counters: Counters,
    },
    Remodel {
        f: f64,
        wr: Vec6,
        after_step: bool,
    },
}

/// The general loop's counters of unusual steps (see `SLOW_STEPS` and `CRAWL_DEC`) that an
/// accepted step sets: F's rounding reached, a slow step, a crawling one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Counters {
    stalled: bool,
    slow: u32,
    last_crawled: bool,
}

/// What the lean loop ([`Primal::lean`]) reads besides the point.
#[derive(Debug, Clone, Copy)]
struct LeanRun<'a> {
    w: &'a Vec6,
    limits: Limits,
    g_blocks: &'a [Mat6],
    gram: &'a [[f64; 4]],
}

/// A run's cap on Newton steps and its gap tolerance (`tol_abs + tol_rel F`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    pub(crate) max_it: u32,
    pub(crate) tol_abs: f64,
    pub(crate) tol_rel: f64,
}

/// Result of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PrimalOutcome {
    /// The bound (M2) is below the tolerance at a KKT-tight point, or at one whose last Newton
    /// step moved F at its rounding level only: certified.
    Certified,
    /// The restricted problem is solved and no multiplier is negative: KKT to tolerance.
    Optimal,
    /// As `Optimal`, at a point where the bound (M2) was computed and did not certify (so
    /// the caller need not compute it again).
    Unproven,
    /// The cap was hit (the point is feasible and better than the start).
    Capped,
    /// A factorization failed.
    Numerical,
}

/// The line of an edge mode: direction and outward normal (a ray's normal is that of
/// `t >= 0`).
pub(crate) fn edge_of(set: &GroupSet, hi: bool) -> ([f64; 2], [f64; 2]) {
    match set.kind {
        SetKind::Ray => (set.c, [-set.c[0], -set.c[1]]),
        _ if hi => (set.d_hi, set.n_hi),
        _ => (set.d_lo, set.n_lo),
    }
}

/// True for a half-turn wedge, whose two edges lie on one line.
pub(crate) fn half_plane(set: &GroupSet) -> bool {
    set.kind == SetKind::Wedge
        && (set.n_lo[0] - set.n_hi[0]).abs() + (set.n_lo[1] - set.n_hi[1]).abs() <= 1e-12
}

/// The edge multipliers at a wedge's apex from the group's gradient `g`: `-g = nu_hi n_hi +
/// nu_lo n_lo` by Cramer's rule; returns `(nu_hi, nu_lo, det)` (`det = 0` for a half plane).
pub(crate) fn apex_multipliers(set: &GroupSet, g: [f64; 2]) -> (f64, f64, f64) {
    let (a, b) = (set.n_hi, set.n_lo);
    let det = a[0] * b[1] - a[1] * b[0];
    let q = [-g[0], -g[1]];
    (
        (q[0] * b[1] - q[1] * b[0]) / det,
        (a[0] * q[1] - a[1] * q[0]) / det,
        det,
    )
}

/// The step `a >= 0` at which `y + a dy` reaches the line of a wedge's edge, if it moves
/// toward it (0 when already on or, by rounding, past it).
fn edge_crossing(set: &GroupSet, y: [f64; 2], dy: [f64; 2], hi: bool) -> Option<f64> {
    if set.kind != SetKind::Wedge {
        return None;
    }
    let (_, n) = edge_of(set, hi);
    let s = dot(n, dy);
    (s > 0.0).then(|| (-dot(n, y) / s).max(0.0))
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The group count: `NG` when compiled for it, else the problem's.
#[inline(always)]
pub(crate) fn groups<const NG: usize>(p: &ReferenceProblem) -> usize {
    if NG > 0 { NG } else { p.group_count() }
}

/// `t` scaled onto the circle of radius `r` (unchanged at the origin): the arcs' retraction.
/// The scale `r / |t|` is formed as `(r / |t|^2) |t|`: the square root and the division both
/// start from `|t|^2` and run side by side, where `r / sqrt` chains them (the sweeps are a
/// chain of dependent block moves; one more rounding, far below the sets' tolerances).
#[inline]
fn onto_circle(t: [f64; 2], r: f64) -> [f64; 2] {
    let q = dot(t, t);
    if q > 0.0 {
        let s = (r / q) * sqrt(q);
        [t[0] * s, t[1] * s]
    } else {
        t
    }
}

/// `A_i^T v` for a group's two columns `c0`, `c1` and a 6-vector `v`.
#[inline]
pub(crate) fn columns_dot(c0: &Vec6, c1: &Vec6, v: &Vec6) -> [f64; 2] {
    let mut h = [0.0; 2];
    for k in 0..6 {
        h[0] += c0[k] * v[k];
        h[1] += c1[k] * v[k];
    }
    h
}

/// The largest `|x|` of a slice (plain comparisons: the values are finite here, and
/// `f64::max`'s NaN rule costs several instructions per element in these hot loops).
#[inline]
fn max_abs(xs: &[f64]) -> f64 {
    let mut m = 0.0;
    for x in xs {
        let a = x.abs();
        if a > m {
            m = a;
        }
    }
    m
}

/// `1/2 v^T Q^-1 v` for `Q = A^T W A + diag(Lambda_i I)` (the form (M3) of both the primal
/// method's and the interior point's certificates), with `(v_i, Lambda_i)` per group from
/// `each(i)`, `Lambda_i > 0`: by Woodbury, `sum_i |v_i|^2 / Lambda_i - |L^-1 sum_i A_i v_i /
/// Lambda_i|^2` with `L L^T = W^-1 + sum_i A_i A_i^T / Lambda_i`. The first sum alone is a
/// bound too (`Q >= diag(Lambda)`): it is returned when its half is at most `enough` (the
/// certificate holds without the 6 x 6 factor: at a Newton step's point `v` is rounding
/// noise) or when that factor fails.
#[inline]
pub(crate) fn half_inverse_form(
    p: &ReferenceProblem,
    g_blocks: &[Mat6],
    n: usize,
    enough: f64,
    mut each: impl FnMut(usize) -> ([f64; 2], f64),
) -> f64 {
    // Up to this many groups the inverses are kept and `S` assembled only when needed.
    const LAZY: usize = 16;
    let lazy = n <= LAZY;
    let mut invs = [0.0; LAZY];
    let mut s = Mat6::zero();
    for k in 0..6 {
        s.m[k][k] = p.w_inv[k];
    }
    let mut first = 0.0;
    let mut av = [0.0; 6];
    for i in 0..n {
        let (v, l) = each(i);
        // One division per group: the products by its inverse cost a few ulps of the
        // bound's terms, far below the certificate's tolerance.
        let inv = 1.0 / l;
        if lazy {
            invs[i] = inv;
        } else {
            s.add_scaled(&g_blocks[i], inv);
        }
        first += dot(v, v) * inv;
        let (c0, c1) = (&p.cols[2 * i], &p.cols[2 * i + 1]);
        let u = [v[0] * inv, v[1] * inv];
        for k in 0..6 {
            av[k] += c0[k] * u[0] + c1[k] * u[1];
        }
    }
    if 0.5 * first <= enough {
        return 0.5 * first;
    }
    if lazy {
        for i in 0..n {
            s.add_scaled(&g_blocks[i], invs[i]);
        }
    }
    let Some(chol) = s.cholesky() else {
        return 0.5 * first;
    };
    let z = chol.forward(&av);
    let second: f64 = z.iter().map(|x| x * x).sum();
    0.5 * (first - second).max(0.0)
}

/// The mode of a feasible point (boundary pieces within `1e-12 r`).
pub(crate) fn classify(set: &GroupSet, y: [f64; 2]) -> PMode {
    let tol = 1e-12 * set.r;
    let n2 = dot(y, y);
    let on_arc = set.r > 0.0 && n2 >= (set.r - tol) * (set.r - tol);
    match set.kind {
        SetKind::Zero => PMode::Apex,
        SetKind::Disc => {
            if on_arc {
                PMode::Arc
            } else {
                PMode::Free
            }
        }
        SetKind::Ray => {
            if n2 <= tol * tol {
                PMode::Apex
            } else if on_arc {
                PMode::Corner { hi: true }
            } else {
                PMode::Line { hi: true }
            }
        }
        SetKind::Wedge => {
            if n2 <= tol * tol && !half_plane(set) {
                return PMode::Apex;
            }
            let on_hi = dot(y, set.n_hi) >= -tol;
            if half_plane(set) {
                // One line: the end a corner lies at is the sign of t along d_hi.
                return match (on_hi, on_arc) {
                    (false, false) => PMode::Free,
                    (false, true) => PMode::Arc,
                    (true, false) => PMode::Line { hi: true },
                    (true, true) => PMode::Corner {
                        hi: dot(y, set.d_hi) >= 0.0,
                    },
                };
            }
            let on_lo = dot(y, set.n_lo) >= -tol;
            match (on_arc, on_hi, on_lo) {
                (_, true, true) => PMode::Apex,
                (true, true, false) => PMode::Corner { hi: true },
                (true, false, true) => PMode::Corner { hi: false },
                (true, false, false) => PMode::Arc,
                (false, true, false) => PMode::Line { hi: true },
                (false, false, true) => PMode::Line { hi: false },
                (false, false, false) => PMode::Free,
            }
        }
    }
}

/// Buffers of the primal method, sized once.
#[derive(Debug, Clone)]
pub(crate) struct Primal {
    pub(crate) mode: Vec<PMode>,
    pub(crate) y: Vec<f64>,
    /// Arc multipliers `mu_i` at the last point (0 off the arc).
    pub(crate) mu: Vec<f64>,
    /// The arc multipliers the certificate reads from the point (see `gap_bound`).
    cert_mu: Vec<f64>,
    /// Anti-cycling: a group released since the last accepted step, and a group that a
    /// release sent straight back into its constraint (degenerate: its multiplier says leave,
    /// the joint Newton step says stay), which is not released again in this call.
    released: Vec<bool>,
    pinned: Vec<bool>,
    /// Early releases (see `release_steepest_arc`) are off for the rest of the call once one
    /// was sent straight back by the next step (`early` marks the arc released early since
    /// the last accepted step).
    no_early: bool,
    early: Vec<bool>,
    y_try: Vec<f64>,
    pub(crate) grad: Vec<[f64; 2]>,
    /// Variables per group: count (0, 1 or 2), their `J` columns (2-vectors) and the index of
    /// the first in the restricted problem.
    var_count: Vec<usize>,
    var_dirs: Vec<[[f64; 2]; 2]>,
    var_offset: Vec<usize>,
    step: Vec<f64>,
    mat: Vec<f64>,
    rhs: Vec<f64>,
    /// Step per group in `y` coordinates (free: the 2-vector; arc: `s tau`; line: `dt d`).
    dy: Vec<[f64; 2]>,
    /// Per group, the step at which the Newton step first leaves its piece, and the mode there.
    group_block: Vec<(f64, PMode)>,
    /// The second-order correction's step (restricted variables) and point; the point is also
    /// the forward search's best trial ([`Self::forward`]).
    soc_step: Vec<f64>,
    soc_y: Vec<f64>,
    /// `A^T W A + lambda I` as 12 x 12 rows for six groups (set by [`Self::set_hessian`]).
    h12: [[f64; 12]; 12],
    /// For the sweeps (six groups): row `2 j + a` holds the columns `M_i^-1 H_ij e_a` of the
    /// other groups `i` side by side (zero in group `j`'s own entries), so that group `j`'s
    /// move `d` updates every block minimizer as `v -= rz[2 j] d_0 + rz[2 j + 1] d_1`.
    rz: [[f64; 12]; 12],
    /// `rz` for other group counts, row-major `2 n x 2 n` (empty for six groups).
    rz_n: Vec<f64>,
    /// The block minimizers of [`Self::sweep`] for other group counts (`2 n`).
    v_sweep: Vec<f64>,
    /// Each group's two columns interleaved, `[c0[k], c1[k]]` for `k < 6` (set by
    /// [`Self::set_hessian`]): the gradient's two components then share one vector lane each,
    /// in the same order of summation.
    cols2: Vec<[[f64; 2]; 6]>,
    /// Per group: its diagonal block of the Hessian with that block's inverse (the sweeps'
    /// data).
    block: Vec<Block2>,
    /// For six groups: a point, its `F` and `W (A y - w)`, computed by
    /// [`Self::objective_here`] or given to [`Self::remember`]; the six-group sweeps and a
    /// run starting at that very point reuse them (taken once). Other group counts keep none
    /// and evaluate as before.
    known: Option<([f64; 12], f64, Vec6)>,
    /// The lean loop ([`Self::lean`]) off, in the tests that compare the two loops (a test
    /// knob: builds outside the tests always run it where it applies).
    #[cfg(test)]
    pub(crate) lean_on: bool,
    /// Steps the lean loop took (a test's evidence that it ran).
    #[cfg(test)]
    pub(crate) lean_steps: u64,
}

/// A group's diagonal block `M_i = A_i^T W A_i + lambda I` of the Hessian (symmetric,
/// `[a, b, c]` for `[[a, b], [b, c]]`) and its inverse.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Block2 {
    m: [f64; 3],
    inv: [f64; 3],
}

impl Block2 {
    /// From a row-major 2 x 2 Gram block (positive definite: `lambda > 0`).
    fn new(g: [f64; 4]) -> Self {
        let det = g[0] * g[3] - g[1] * g[2];
        Self {
            m: [g[0], g[1], g[3]],
            inv: [g[3] / det, -g[1] / det, g[0] / det],
        }
    }

    /// The group's unconstrained minimizer `y - M^-1 g` with the others fixed.
    fn minimizer(&self, y: [f64; 2], g: [f64; 2]) -> [f64; 2] {
        let m = &self.inv;
        [
            y[0] - (m[0] * g[0] + m[1] * g[1]),
            y[1] - (m[1] * g[0] + m[2] * g[1]),
        ]
    }

    /// Column `a` of `M^-1 G` for a row-major 2 x 2 block `G`.
    fn inv_times_column(&self, g: [f64; 4], a: usize) -> [f64; 2] {
        let m = &self.inv;
        [m[0] * g[a] + m[1] * g[2 + a], m[1] * g[a] + m[2] * g[2 + a]]
    }
}

/// One group's move of block coordinate descent, from the group's unconstrained minimizer
/// of `F` with the others fixed, `v = y_i - M_i^-1 g` (`g` its gradient; the sweeps keep `v`
/// current): `v` projected onto its set, as the change `d`, with the change of `F` it makes.
/// `F` is quadratic in `y_i`, so that change is exactly `g . d + d^T M_i d / 2 = d^T M_i (y_i -
/// v + d / 2)`; the projection is Euclidean and `M_i` is not a multiple of `I`, so a projected
/// point can be worse, and then the caller keeps the group where it is (the sweeps never
/// increase `F`). The caller tests the change with a branch, not a select: a select put the
/// test on the sweep's chain of dependent steps (measured: the start's p50 1.05-1.11 us with
/// it, 0.85-0.96 us without, interleaved runs of `saturated_calls 40000 start` pinned to one
/// core, same path).
#[inline]
fn block_move(set: &GroupSet, b: &Block2, y: [f64; 2], v: [f64; 2]) -> ([f64; 2], f64) {
    // A disc's projection without the derivative `GroupSet::project` also returns.
    let t = if set.kind == SetKind::Ray {
        // `GroupSet::project`'s ray arm called here, so that the sweeps' code for rays does
        // not depend on the wedge arm's size (callgrind: 6% more instructions on the fixed-tilt
        // hexarotor's saturated calls when that arm grew by a comparison).
        set.edge(set.c, dot(v, set.c)).0
    } else if set.kind != SetKind::Disc {
        set.project(v).0
    } else if dot(v, v) <= set.r * set.r {
        v
    } else {
        onto_circle(v, set.r)
    };
    let d = [t[0] - y[0], t[1] - y[1]];
    let m = &b.m;
    let e = [y[0] - v[0] + 0.5 * d[0], y[1] - v[1] + 0.5 * d[1]];
    let change = d[0] * (m[0] * e[0] + m[1] * e[1]) + d[1] * (m[1] * e[0] + m[2] * e[1]);
    (d, change)
}

/// The step `a >= 0` at which a free group's `y + a dy` reaches its circle `|.| = r` (0 when
/// on or, by rounding, beyond it and moving out); `None` for no step. Both primal loops block
/// with it (the same bits).
#[inline]
fn circle_crossing(y: [f64; 2], dy: [f64; 2], r: f64) -> Option<f64> {
    let qa = dot(dy, dy);
    if !(qa > 0.0) {
        return None;
    }
    let qb = dot(y, dy);
    let qc = dot(y, y) - r * r;
    let disc = (qb * qb - qa * qc).max(0.0);
    Some(if qc >= 0.0 && qb >= 0.0 {
        0.0
    } else {
        ((-qb + sqrt(disc)) / qa).max(0.0)
    })
}

/// An arc's multiplier `mu = -(y . g) / r^2` from the point and its gradient (0 for a zero
/// radius). Both primal loops read it (the same bits).
#[inline]
fn arc_multiplier(y: [f64; 2], g: [f64; 2], r: f64) -> f64 {
    if r > 0.0 { -dot(y, g) / (r * r) } else { 0.0 }
}

/// The lean loop's trial point: `y + alpha dy`, arcs retracted onto their circles (as
/// [`Primal::retract`]).
#[inline(always)]
fn lean_retract<const NG: usize, const NY: usize>(
    y: &[f64; NY],
    dy: &[[f64; 2]; NG],
    arc: &[bool; NG],
    r: &[f64; NG],
    alpha: f64,
) -> [f64; NY] {
    let mut yt = [0.0; NY];
    for i in 0..NG.min(NY / 2) {
        let mut q = [y[2 * i] + alpha * dy[i][0], y[2 * i + 1] + alpha * dy[i][1]];
        if arc[i] {
            q = onto_circle(q, r[i]);
        }
        (yt[2 * i], yt[2 * i + 1]) = (q[0], q[1]);
    }
    yt
}

/// The lower triangle of the restricted Hessian `J^T (A^T W A + lambda I) J + diag(mu_arc)`
/// into `m` (row-major, leading dimension `ld`), group pair by group pair from the Gram
/// blocks `gram[i n + j] = A_i^T W A_j (+ lambda I on the diagonal)` (row-major 2 x 2), for
/// the `n = count.len()` groups: group `i` has `count[i]` variables from `offset[i]` (a free
/// group two, the unit vectors; an arc or a line one, along `dir(i)`; none at a corner or
/// the apex), and `curv(i)` is an arc's multiplier `mu_i` (the Riemannian Hessian's term;
/// `None` off the arcs), clamped at 0 when `clamp` (the fallback when it makes the system
/// indefinite). The general loop ([`Primal::assemble`]) and the lean loop for four and eight
/// groups both assemble with it, which their equal steps rest on.
#[inline(always)]
fn assemble_pairs(
    gram: &[[f64; 4]],
    (count, offset): (&[usize], &[usize]),
    dir: impl Fn(usize) -> [f64; 2],
    curv: impl Fn(usize) -> Option<f64>,
    (m, ld): (&mut [f64], usize),
    clamp: bool,
) {
    let n = count.len().min(offset.len());
    for i in 0..n {
        let (mi, oi) = (count[i], offset[i]);
        if mi == 0 {
            continue;
        }
        let di = dir(i);
        let Some(row_blocks) = gram.get(i * n..i * n + i + 1) else {
            return;
        };
        for (j, g) in row_blocks.iter().enumerate() {
            let (mj, oj) = (count[j], offset[j]);
            // Straight-line per shape: a free group's columns are the unit vectors, so its
            // entries are the block's own.
            match (mi, mj) {
                (1, 1) => {
                    let dj = dir(j);
                    let u = [di[0] * g[0] + di[1] * g[2], di[0] * g[1] + di[1] * g[3]];
                    m[oi * ld + oj] = u[0] * dj[0] + u[1] * dj[1];
                }
                (1, 2) => {
                    m[oi * ld + oj] = di[0] * g[0] + di[1] * g[2];
                    m[oi * ld + oj + 1] = di[0] * g[1] + di[1] * g[3];
                }
                (2, 1) => {
                    let dj = dir(j);
                    m[oi * ld + oj] = g[0] * dj[0] + g[1] * dj[1];
                    m[(oi + 1) * ld + oj] = g[2] * dj[0] + g[3] * dj[1];
                }
                (2, 2) => {
                    m[oi * ld + oj] = g[0];
                    m[(oi + 1) * ld + oj] = g[2];
                    if j != i {
                        m[oi * ld + oj + 1] = g[1];
                    }
                    m[(oi + 1) * ld + oj + 1] = g[3];
                }
                _ => {}
            }
        }
        if let Some(mu) = curv(i) {
            m[oi * ld + oi] += if clamp { mu.max(0.0) } else { mu };
        }
    }
}

/// `[c0 . v, c1 . v]` from interleaved columns.
#[inline]
fn columns_dot2(c: &[[f64; 2]; 6], v: &Vec6) -> [f64; 2] {
    let mut h = [0.0; 2];
    for k in 0..6 {
        h[0] += c[k][0] * v[k];
        h[1] += c[k][1] * v[k];
    }
    h
}

impl Primal {
    pub(crate) fn new(n: usize) -> Self {
        let k = 2 * n;
        Self {
            mode: vec![PMode::Free; n],
            y: vec![0.0; 2 * n],
            mu: vec![0.0; n],
            cert_mu: vec![0.0; n],
            released: vec![false; n],
            pinned: vec![false; n],
            no_early: false,
            early: vec![false; n],
            y_try: vec![0.0; 2 * n],
            grad: vec![[0.0; 2]; n],
            var_count: vec![0; n],
            var_dirs: vec![[[0.0; 2]; 2]; n],
            var_offset: vec![0; n],
            step: vec![0.0; k],
            mat: vec![0.0; k * k],
            rhs: vec![0.0; k],
            dy: vec![[0.0; 2]; n],
            group_block: vec![(f64::INFINITY, PMode::Free); n],
            soc_step: vec![0.0; k],
            soc_y: vec![0.0; 2 * n],
            #[cfg(test)]
            lean_on: true,
            #[cfg(test)]
            lean_steps: 0,
            h12: [[0.0; 12]; 12],
            rz: [[0.0; 12]; 12],
            rz_n: if n == 6 { Vec::new() } else { vec![0.0; k * k] },
            v_sweep: vec![0.0; k],
            cols2: vec![[[0.0; 2]; 6]; n],
            block: vec![Block2::default(); n],
            known: None,
        }
    }

    /// `F` at `self.y`, remembered with the point (six groups) so that a run starting there
    /// does not evaluate it again.
    pub(crate) fn objective_here(&mut self, p: &ReferenceProblem, w: &Vec6) -> f64 {
        let (f, wr) = p.objective_and_residual(&self.y, w);
        self.remember(f, wr);
        f
    }

    /// Remembers `F` and `W (A y - w)` at `self.y` (six groups), computed by the caller.
    pub(crate) fn remember(&mut self, f: f64, wr: Vec6) {
        self.known = <[f64; 12]>::try_from(&self.y[..]).ok().map(|y| (y, f, wr));
    }

    /// What [`Self::remember`] kept, if it is for this very point `y` (taken: it is used once).
    fn known_at(known: &mut Option<([f64; 12], f64, Vec6)>, y: &[f64]) -> Option<(f64, Vec6)> {
        match known.take() {
            Some((k, f, wr)) if y == &k[..] => Some((f, wr)),
            _ => None,
        }
    }

    /// Block coordinate descent from `self.y` (feasible, stays feasible): up to `sweeps`
    /// passes over the groups, each group's [`block_move`] against the others' current forces;
    /// stops after a pass that moved no group by more than `SWEEP_STOP` of its radius. The
    /// block minimizers are kept current (see [`Self::sweep6`]; measured on the other test
    /// vehicles against updating the residual, interleaved pinned pairs of their saturated
    /// calls, `saturated_calls 20000 - allocation/tests/vehicles/<name>.toml`: p50 ratio 0.965
    /// on the eight-group vehicle, 0.959 on the quadrotor).
    pub(crate) fn sweep(&mut self, p: &ReferenceProblem, w: &Vec6, sweeps: u32) {
        match p.group_count() {
            6 if self.y.len() == 12 => self.sweep6(p, w, sweeps),
            4 => self.sweep_n::<4>(p, w, sweeps),
            8 => self.sweep_n::<8>(p, w, sweeps),
            _ => self.sweep_n::<0>(p, w, sweeps),
        }
    }

    /// [`Self::sweep`] for other group counts than six, at a compiled count `NG` (fixed loop
    /// bounds; 0: the run-time count, which the tests compare the compiled ones with).
    pub(crate) fn sweep_n<const NG: usize>(&mut self, p: &ReferenceProblem, w: &Vec6, sweeps: u32) {
        let n = groups::<NG>(p);
        let m = 2 * n;
        if self.rz_n.len() != m * m || self.v_sweep.len() != m || self.y.len() != m {
            return;
        }
        let (_, wr) = p.objective_and_residual(&self.y, w);
        // The block minimizers, kept current as in `sweep6`.
        let (y, v) = (&mut self.y[..m], &mut self.v_sweep[..m]);
        for i in 0..n {
            let h = columns_dot2(&self.cols2[i], &wr);
            let yi = [y[2 * i], y[2 * i + 1]];
            let g = [h[0] + p.lambda * yi[0], h[1] + p.lambda * yi[1]];
            [v[2 * i], v[2 * i + 1]] = self.block[i].minimizer(yi, g);
        }
        for _ in 0..sweeps {
            let mut moved = false;
            for i in 0..n {
                let yi = [y[2 * i], y[2 * i + 1]];
                let vi = [v[2 * i], v[2 * i + 1]];
                let set = p.set(i);
                let (d, change) = block_move(set, &self.block[i], yi, vi);
                if !(change < 0.0) {
                    continue;
                }
                moved |= dot(d, d) > SWEEP_STOP * SWEEP_STOP * set.r * set.r;
                y[2 * i] = yi[0] + d[0];
                y[2 * i + 1] = yi[1] + d[1];
                let (r0, r1) = self.rz_n[2 * i * m..(2 * i + 2) * m].split_at(m);
                for ((vc, a), b) in v.iter_mut().zip(r0).zip(r1) {
                    *vc -= a * d[0] + b * d[1];
                }
            }
            if !moved {
                break;
            }
        }
    }

    /// [`Self::sweep`] for six groups on the stack. The sweep is a chain of dependent steps,
    /// so its time is the chain's latency: the groups' block minimizers `v_i = y_i - M_i^-1
    /// g_i` are kept whole and updated after group `j`'s move `d` as `v_i -= M_i^-1 H_ij d`
    /// (the precomputed `rz`; `v_j` itself does not change), so that a group's step waits on
    /// one multiply-add of the previous one's move: neither a residual's dot products nor a
    /// 2 x 2 product after the gradient's update (measured against that, interleaved pinned
    /// pairs of `saturated_calls 40000`: the start phase's p50 ratio 0.875, the whole call's
    /// 0.956, the same path up to rounding).
    fn sweep6(&mut self, p: &ReferenceProblem, w: &Vec6, sweeps: u32) {
        let mut y = [0.0; 12];
        y.copy_from_slice(&self.y[..12]);
        let wr = match Self::known_at(&mut self.known, &y) {
            Some((_, wr)) => wr,
            None => p.objective_and_residual_n::<6>(&y, w).1,
        };
        let mut v = [0.0; 12];
        for i in 0..6 {
            let h = columns_dot2(&self.cols2[i], &wr);
            let yi = [y[2 * i], y[2 * i + 1]];
            let g = [h[0] + p.lambda * yi[0], h[1] + p.lambda * yi[1]];
            [v[2 * i], v[2 * i + 1]] = self.block[i].minimizer(yi, g);
        }
        // A move counts when it exceeds SWEEP_STOP of the radius: a comparison with the
        // squared threshold per group instead of a division per move.
        let mut far = [0.0; 6];
        for (f, set) in far.iter_mut().zip(&p.sets) {
            *f = SWEEP_STOP * SWEEP_STOP * set.r * set.r;
        }
        for _ in 0..sweeps {
            let mut moved = false;
            for i in 0..6 {
                let set = &p.sets[i];
                let yi = [y[2 * i], y[2 * i + 1]];
                let vi = [v[2 * i], v[2 * i + 1]];
                let (d, change) = block_move(set, &self.block[i], yi, vi);
                if !(change < 0.0) {
                    continue;
                }
                moved |= dot(d, d) > far[i];
                y[2 * i] = yi[0] + d[0];
                y[2 * i + 1] = yi[1] + d[1];
                let (r0, r1) = (&self.rz[2 * i], &self.rz[2 * i + 1]);
                for c in 0..12 {
                    v[c] -= r0[c] * d[0] + r1[c] * d[1];
                }
            }
            if !moved {
                break;
            }
        }
        self.y[..12].copy_from_slice(&y);
    }

    /// Per configuration: each group's interleaved columns, and for six groups (the compiled
    /// count of [`Self::solve`]) `A^T W A + lambda I` as rows from its 2 x 2 blocks `gram[i n +
    /// j]`.
    pub(crate) fn set_hessian(&mut self, p: &ReferenceProblem, gram: &[[f64; 4]]) {
        let n = p.group_count();
        for (i, c) in self.cols2.iter_mut().enumerate().take(n) {
            for k in 0..6 {
                c[k] = [p.cols[2 * i][k], p.cols[2 * i + 1][k]];
            }
            self.block[i] = Block2::new(gram[i * n + i]);
        }
        let m = 2 * n;
        for j in 0..n {
            for i in (0..n).filter(|&i| i != j) {
                for a in 0..2 {
                    let c = self.block[i].inv_times_column(gram[i * n + j], a);
                    let row = 2 * j + a;
                    if n == 6 {
                        self.rz[row][2 * i..2 * i + 2].copy_from_slice(&c);
                    } else if let Some(r) = self.rz_n.get_mut(row * m + 2 * i..row * m + 2 * i + 2)
                    {
                        r.copy_from_slice(&c);
                    }
                }
            }
        }
        if n != 6 {
            return;
        }
        for (r, row) in self.h12.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = gram[(r / 2) * n + c / 2][2 * (r % 2) + c % 2];
            }
        }
    }

    /// `F(y)` and `W (A y - w)`.
    #[inline]
    fn objective<const NG: usize>(p: &ReferenceProblem, y: &[f64], w: &Vec6) -> (f64, Vec6) {
        p.objective_and_residual_n::<NG>(y, w)
    }

    /// Gradients per group and the arc multipliers at `self.y`; returns the gradient's largest
    /// component.
    fn gradients<const NG: usize>(&mut self, p: &ReferenceProblem, wr: &Vec6) -> f64 {
        // Slices of exact length let the compiler drop the bounds checks in the loop.
        let n = groups::<NG>(p);
        let (cols2, sets, y) = (&self.cols2[..n], &p.sets[..n], &self.y[..2 * n]);
        let (grad, mu, mode) = (&mut self.grad[..n], &mut self.mu[..n], &self.mode[..n]);
        let mut scale = 0.0;
        for i in 0..n {
            let yi = [y[2 * i], y[2 * i + 1]];
            let h = columns_dot2(&cols2[i], wr);
            let g = [h[0] + p.lambda * yi[0], h[1] + p.lambda * yi[1]];
            grad[i] = g;
            for x in g {
                if x.abs() > scale {
                    scale = x.abs();
                }
            }
            let r = sets[i].r;
            mu[i] = match mode[i] {
                PMode::Arc | PMode::Corner { .. } => arc_multiplier(yi, g, r),
                _ => 0.0,
            };
        }
        scale
    }

    /// Releases the constraints whose multipliers are negative beyond tolerance (at a
    /// solution of the restricted problem), except on pinned groups. Returns true when some
    /// mode changed.
    fn release<const NG: usize>(&mut self, p: &ReferenceProblem) -> bool {
        let mut changed = false;
        for i in 0..groups::<NG>(p) {
            // A free group, or an arc whose multiplier is not negative, stays (the tolerance
            // below is positive): the common case, without its square root and division.
            match self.mode[i] {
                PMode::Free => continue,
                PMode::Arc if self.mu[i] >= 0.0 => continue,
                _ => {}
            }
            let set = p.set(i);
            let g = self.grad[i];
            let tol = 1e-9 * (sqrt(dot(g, g)) + p.lambda * set.r) + 1e-300;
            let mu_tol = tol / set.r.max(1e-300);
            let new = match self.mode[i] {
                PMode::Free => PMode::Free,
                PMode::Arc => {
                    if self.mu[i] < -mu_tol {
                        PMode::Free
                    } else {
                        PMode::Arc
                    }
                }
                PMode::Line { hi } => {
                    if set.kind == SetKind::Ray {
                        PMode::Line { hi }
                    } else {
                        let (_, n) = edge_of(set, hi);
                        if -dot(n, g) < -tol {
                            PMode::Free
                        } else {
                            PMode::Line { hi }
                        }
                    }
                }
                PMode::Corner { hi } => {
                    let (_, n) = edge_of(set, hi);
                    let nu = -dot(n, g);
                    let mu_bad = self.mu[i] < -mu_tol;
                    let nu_bad = set.kind != SetKind::Ray && nu < -tol;
                    match (mu_bad, nu_bad) {
                        (false, false) => PMode::Corner { hi },
                        (true, false) => PMode::Line { hi },
                        (false, true) => PMode::Arc,
                        (true, true) => PMode::Free,
                    }
                }
                PMode::Apex => match set.kind {
                    SetKind::Zero => PMode::Apex,
                    SetKind::Ray => {
                        // -grad F = nu (-c).
                        if dot(g, set.c) < -tol {
                            PMode::Line { hi: true }
                        } else {
                            PMode::Apex
                        }
                    }
                    _ => {
                        let (nu_hi, nu_lo, det) = apex_multipliers(set, g);
                        let t = tol * (1.0 + 1.0 / det.abs());
                        if !(det.abs() > 1e-12) || nu_hi.min(nu_lo) >= -t {
                            PMode::Apex
                        } else if nu_hi < -t && nu_lo < -t {
                            PMode::Free
                        } else if nu_hi < -t {
                            PMode::Line { hi: false }
                        } else {
                            PMode::Line { hi: true }
                        }
                    }
                },
            };
            if new != self.mode[i] && !self.pinned[i] {
                self.mode[i] = new;
                self.released[i] = true;
                changed = true;
            }
        }
        changed
    }

    /// Releases the one arc whose multiplier is the most negative (the steepest descent into
    /// its disc), except a pinned one. Returns true when it released one.
    fn release_steepest_arc<const NG: usize>(&mut self, p: &ReferenceProblem) -> bool {
        if self.no_early {
            return false;
        }
        let mut best: Option<(usize, f64)> = None;
        for i in 0..groups::<NG>(p) {
            if self.mode[i] != PMode::Arc || self.pinned[i] {
                continue;
            }
            let set = p.set(i);
            // -mu r: the decrease rate of F per unit of radius inward (none unless positive:
            // the tolerance is).
            let pull = -self.mu[i] * set.r;
            if !(pull > 0.0) {
                continue;
            }
            let g = self.grad[i];
            let tol = 1e-9 * (sqrt(dot(g, g)) + p.lambda * set.r) + 1e-300;
            if pull > tol && best.is_none_or(|(_, b)| pull > b) {
                best = Some((i, pull));
            }
        }
        if let Some((i, _)) = best {
            self.mode[i] = PMode::Free;
            self.released[i] = true;
            self.early[i] = true;
            true
        } else {
            false
        }
    }

    /// Runs from `self.y` (feasible) with modes from [`classify`]; at most `limits.max_it`
    /// Newton steps. Returns the outcome and the steps taken.
    pub(crate) fn solve(
        &mut self,
        p: &ReferenceProblem,
        w: &Vec6,
        limits: Limits,
        blocks: Blocks<'_>,
    ) -> (PrimalOutcome, u32) {
        // Six groups (the paper's vehicle and other hexarotors) at a compiled count: fixed
        // loop bounds, no bounds checks in the per-group loops (measured with the assembly
        // below: 11% fewer instructions on the bench's saturated wrenches). Four and eight
        // groups too, with the sweeps', the interior point's and the objective's counts
        // (session 17, callgrind on `saturated_calls 5000` for those vehicles, less the
        // setup: the quadrotor's 61.0M -> 51.5M instructions, the eight-group vehicle's
        // 174.5M -> 157.3M, the same steps).
        match p.group_count() {
            4 => self.solve_n::<4>(p, w, limits, blocks),
            6 => self.solve_n::<6>(p, w, limits, blocks),
            8 => self.solve_n::<8>(p, w, limits, blocks),
            _ => self.solve_n::<0>(p, w, limits, blocks),
        }
    }

    /// [`Self::solve`] at a compiled group count `NG` (0: the run-time count, which the tests
    /// compare the compiled ones with).
    pub(crate) fn solve_n<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        w: &Vec6,
        limits: Limits,
        blocks: Blocks<'_>,
    ) -> (PrimalOutcome, u32) {
        let Limits {
            max_it,
            tol_abs,
            tol_rel,
        } = limits;
        let Blocks { g_blocks, gram } = blocks;
        let n = groups::<NG>(p);
        for i in 0..n {
            self.mode[i] = classify(p.set(i), [self.y[2 * i], self.y[2 * i + 1]]);
            self.released[i] = false;
            self.pinned[i] = false;
            self.early[i] = false;
        }
        self.no_early = false;
        let (mut f, mut wr) = Self::known_at(&mut self.known, &self.y)
            .unwrap_or_else(|| Self::objective::<NG>(p, &self.y, w));
        let mut iterations = 0;
        let mut stalled = false;
        // Consecutive accepted steps that decreased F by less than SLOW_DECREASE of it while the
        // reduced gradient stayed above SLOW_REDUCED of the gradient's scale.
        let mut slow = 0u32;
        // An early release was made since the last accepted step (one per step: a released
        // arc sent straight back by its own step would otherwise be followed by the next
        // steepest, each costing a factorization; measured, six in a row).
        let mut early_tried = false;
        let mut ratio;
        // The one step past a solved restricted problem was taken (see `polish` below).
        let mut polished = false;
        // The last two accepted steps crawled / the last one did, and its reduced gradient's
        // ratio (see `CRAWL_DEC`).
        let mut crawling = false;
        let mut last_crawled = false;
        let mut prev_ratio = f64::INFINITY;
        // The current point was reached by an accepted Newton step.
        let mut after_step = false;
        // The lean loop first while its conditions hold (four, six or eight groups on discs or
        // wedges, free or on their arcs); a change of modes it makes itself re-enters it at
        // the new count.
        while matches!(NG, 4 | 6 | 8)
            && self.lean_enabled()
            && let Some(k) = self.lean_size::<NG>(p)
        {
            let run = LeanRun {
                w,
                limits,
                g_blocks,
                gram,
            };
            let state = (&mut iterations, &mut prev_ratio, &mut early_tried);
            let at = (f, wr);
            // One compiled variable count per shape (the group count plus the free groups).
            let exit = match (NG, k) {
                (4, 4) => self.lean::<4, 4, 8>(p, run, state, at, after_step),
                (4, 5) => self.lean::<5, 4, 8>(p, run, state, at, after_step),
                (4, 6) => self.lean::<6, 4, 8>(p, run, state, at, after_step),
                (4, 7) => self.lean::<7, 4, 8>(p, run, state, at, after_step),
                (4, _) => self.lean::<8, 4, 8>(p, run, state, at, after_step),
                (6, 6) => self.lean::<6, 6, 12>(p, run, state, at, after_step),
                (6, 7) => self.lean::<7, 6, 12>(p, run, state, at, after_step),
                (6, 8) => self.lean::<8, 6, 12>(p, run, state, at, after_step),
                (6, 9) => self.lean::<9, 6, 12>(p, run, state, at, after_step),
                (6, 10) => self.lean::<10, 6, 12>(p, run, state, at, after_step),
                (6, 11) => self.lean::<11, 6, 12>(p, run, state, at, after_step),
                (6, _) => self.lean::<12, 6, 12>(p, run, state, at, after_step),
                (_, 8) => self.lean::<8, 8, 16>(p, run, state, at, after_step),
                (_, 9) => self.lean::<9, 8, 16>(p, run, state, at, after_step),
                (_, 10) => self.lean::<10, 8, 16>(p, run, state, at, after_step),
                (_, 11) => self.lean::<11, 8, 16>(p, run, state, at, after_step),
                (_, _) => self.lean::<12, 8, 16>(p, run, state, at, after_step),
            };
            match exit {
                LeanExit::Certified => return (PrimalOutcome::Certified, iterations),
                LeanExit::Capped => return (PrimalOutcome::Capped, iterations),
                LeanExit::Handover {
                    f: f1,
                    wr: wr1,
                    after_step: a,
                    counters: c,
                } => {
                    (f, wr, after_step) = (f1, wr1, a);
                    (stalled, slow, last_crawled) = (c.stalled, c.slow, c.last_crawled);
                    break;
                }
                LeanExit::Remodel {
                    f: f1,
                    wr: wr1,
                    after_step: a,
                } => (f, wr, after_step) = (f1, wr1, a),
            }
        }
        loop {
            let scale = self.gradients::<NG>(p, &wr);
            // Variables per group (their J columns) and the reduced gradient `-J^T grad F`.
            // The reduced gradient comes first: at a KKT-tight point reached by a Newton step
            // the certificate is tried before another factorization (its bound includes any
            // wrong-sign multiplier, so it holds only when no release is due).
            let mut k = 0;
            {
                let (sets, y, grad) = (&p.sets[..n], &self.y[..2 * n], &self.grad[..n]);
                let (mode, count) = (&self.mode[..n], &mut self.var_count[..n]);
                let (dirs, offset) = (&mut self.var_dirs[..n], &mut self.var_offset[..n]);
                let rhs = &mut self.rhs[..2 * n];
                for i in 0..n {
                    let set = &sets[i];
                    let g = grad[i];
                    offset[i] = k;
                    match mode[i] {
                        PMode::Free => {
                            count[i] = 2;
                            dirs[i] = [[1.0, 0.0], [0.0, 1.0]];
                            rhs[k] = -g[0];
                            rhs[k + 1] = -g[1];
                            k += 2;
                        }
                        PMode::Arc | PMode::Line { .. } => {
                            let d = if let PMode::Line { hi } = mode[i] {
                                edge_of(set, hi).0
                            } else {
                                let inv = 1.0 / set.r;
                                [y[2 * i + 1] * inv, -y[2 * i] * inv]
                            };
                            count[i] = 1;
                            dirs[i] = [d, [0.0; 2]];
                            rhs[k] = -dot(d, g);
                            k += 1;
                        }
                        PMode::Corner { .. } | PMode::Apex => count[i] = 0,
                    }
                }
            }
            let reduced = max_abs(&self.rhs[..k]);
            let kkt_tight = reduced <= KKT_REL * scale;
            // The rounding allowance only matters where a certificate is checked: at a
            // KKT-tight point, or after a stall (see `polish`).
            let tol = if kkt_tight || stalled {
                p.tolerance(tol_abs, tol_rel, f, &wr, w)
            } else {
                tol_abs + tol_rel * f.abs()
            };
            ratio = reduced / scale.max(1e-300);
            let mut bound_failed = false;
            if kkt_tight && after_step {
                if self.gap_bound_n::<NG>(p, g_blocks, tol) <= tol {
                    return (PrimalOutcome::Certified, iterations);
                }
                bound_failed = true;
            }
            after_step = false;
            let mut dec = 0.0;
            if k > 0 {
                // One compiled size per variable count: fixed bounds, no padding work.
                let solved = match k {
                    1 => self.newton_fixed::<1, NG>(n, gram, k, slow >= 1),
                    2 => self.newton_fixed::<2, NG>(n, gram, k, slow >= 1),
                    3 => self.newton_fixed::<3, NG>(n, gram, k, slow >= 1),
                    4 => self.newton_fixed::<4, NG>(n, gram, k, slow >= 1),
                    5 => self.newton_fixed::<5, NG>(n, gram, k, slow >= 1),
                    6 => self.newton_fixed::<6, NG>(n, gram, k, slow >= 1),
                    7 => self.newton_fixed::<7, NG>(n, gram, k, slow >= 1),
                    8 => self.newton_fixed::<8, NG>(n, gram, k, slow >= 1),
                    9 => self.newton_fixed::<9, NG>(n, gram, k, slow >= 1),
                    10 => self.newton_fixed::<10, NG>(n, gram, k, slow >= 1),
                    11 => self.newton_fixed::<11, NG>(n, gram, k, slow >= 1),
                    12 => self.newton_fixed::<KFIX, NG>(n, gram, k, slow >= 1),
                    _ => None,
                };
                if let Some(ok) = solved {
                    if !ok {
                        return (PrimalOutcome::Numerical, iterations);
                    }
                } else {
                    let mut mat = core::mem::take(&mut self.mat);
                    self.assemble::<NG>(n, gram, &mut mat[..k * k], k, false);
                    let mut ok = ldl_in_place(&mut mat[..k * k], k);
                    if !ok {
                        self.assemble::<NG>(n, gram, &mut mat[..k * k], k, true);
                        ok = ldl_in_place(&mut mat[..k * k], k);
                    }
                    if ok {
                        self.step[..k].copy_from_slice(&self.rhs[..k]);
                        ldl_solve_in_place(&mat[..k * k], k, &mut self.step[..k]);
                    }
                    self.mat = mat;
                    if !ok {
                        return (PrimalOutcome::Numerical, iterations);
                    }
                }
                // The decrement: -grad . dv = rhs . dv.
                for v in 0..k {
                    dec += self.rhs[v] * self.step[v];
                }
            }
            // Solved (the decrement, twice the restricted gap, below the tolerance and the
            // reduced gradient below 1e-10 of the gradient's scale, so the KKT conditions hold
            // tightly too; or the last step decreased F at its rounding level only):
            // release or stop. Nearly solved (the multipliers' signs are settled): release
            // early, since a wrong-sign arc slows Newton to a linear rate.
            let solved = k == 0 || (dec <= 1e-2 * tol && kkt_tight) || stalled;
            stalled = false;
            // Release every wrong-sign constraint when solved or nearly so; from a decrement of
            // EARLY_RELEASE of F the steepest wrong-sign arc only (measured on 20,000 random
            // saturated wrenches: mean steps 7.1 -> 6.85, the 97th percentile 13 -> 12).
            let released = if solved || dec <= 1e-4 * f.abs() {
                self.release::<NG>(p)
            } else if dec <= EARLY_RELEASE * f.abs() && !early_tried {
                early_tried = true;
                self.release_steepest_arc::<NG>(p)
            } else {
                false
            };
            if released {
                if iterations >= max_it {
                    return (PrimalOutcome::Capped, iterations);
                }
                iterations += 1;
                continue;
            }
            // Solved, but the bound (M2) does not certify the point: (M2) divides the reduced
            // gradient's part outside the wrench map's range by lambda, and a decrement below
            // F's rounding (which the line search cannot judge) leaves enough of it. One full
            // Newton step more, taken if F does not rise beyond its rounding, brings it to the
            // rounding level (session 11, temporary counters on `budget_misses`' first 2,000,000
            // calls: those that needed a fallback after the primal method 5,728 -> 1,236;
            // call 1480658 of the certified test is one).
            let polish = solved
                && !polished
                && k > 0
                && (bound_failed || {
                    if self.gap_bound_n::<NG>(p, g_blocks, tol) <= tol {
                        return (PrimalOutcome::Certified, iterations);
                    }
                    true
                });
            if solved && !polish {
                let outcome = if bound_failed {
                    PrimalOutcome::Unproven
                } else {
                    PrimalOutcome::Optimal
                };
                return (outcome, iterations);
            }
            polished |= polish;
            if iterations >= max_it {
                return (PrimalOutcome::Capped, iterations);
            }
            iterations += 1;
            // Step per group, and the largest step before a new constraint blocks it.
            {
                let (count, dirs) = (&self.var_count[..n], &self.var_dirs[..n]);
                let (offset, dy, step) = (&self.var_offset[..n], &mut self.dy[..n], &self.step);
                for i in 0..n {
                    let o = offset[i];
                    dy[i] = match count[i] {
                        2 => [step[o], step[o + 1]],
                        1 => [dirs[i][0][0] * step[o], dirs[i][0][1] * step[o]],
                        _ => [0.0; 2],
                    };
                }
            }
            let mut alpha_max = 1.0;
            let mut block: Option<(usize, PMode)> = None;
            for i in 0..n {
                let set = p.set(i);
                let y = [self.y[2 * i], self.y[2 * i + 1]];
                let dy = self.dy[i];
                let own = &mut self.group_block[i];
                *own = (f64::INFINITY, self.mode[i]);
                let mut consider = |a: f64, m: PMode, alpha_max: &mut f64| {
                    if a >= 0.0 && a < own.0 {
                        *own = (a, m);
                    }
                    if a >= 0.0 && a < *alpha_max {
                        *alpha_max = a;
                        block = Some((i, m));
                    }
                };
                match self.mode[i] {
                    PMode::Free => {
                        if let Some(a) = circle_crossing(y, dy, set.r) {
                            consider(a, PMode::Arc, &mut alpha_max);
                        }
                        for hi in [true, false] {
                            if let Some(a) = edge_crossing(set, y, dy, hi) {
                                consider(a, PMode::Line { hi }, &mut alpha_max);
                            }
                        }
                    }
                    PMode::Arc => {
                        // The retraction keeps the sign of n . (y + a dy).
                        for hi in [true, false] {
                            if let Some(a) = edge_crossing(set, y, dy, hi) {
                                consider(a, PMode::Corner { hi }, &mut alpha_max);
                            }
                        }
                    }
                    PMode::Line { hi } => {
                        let (d, _) = edge_of(set, hi);
                        let t = dot(y, d);
                        let dt = dot(dy, d);
                        // Clamped at 0: a point past an end by rounding blocks at once.
                        if dt > 0.0 {
                            let a = ((set.r - t) / dt).max(0.0);
                            consider(a, PMode::Corner { hi }, &mut alpha_max);
                        } else if dt < 0.0 {
                            if half_plane(set) {
                                let a = ((-set.r - t) / dt).max(0.0);
                                consider(a, PMode::Corner { hi: !hi }, &mut alpha_max);
                            } else {
                                consider((-t / dt).max(0.0), PMode::Apex, &mut alpha_max);
                            }
                        }
                    }
                    PMode::Corner { .. } | PMode::Apex => {}
                }
            }
            // Blocked at once (a group on a boundary moving out, or a rounding hair from it:
            // a step of 1e-17 of the Newton step was measured, whose line search then found
            // no decrease and stopped the run short of optimal): take the constraint.
            if alpha_max <= ALPHA_AT_ONCE && block.is_some() {
                // Every group blocked at once takes its constraint in this one step (one by
                // one, each cost a factorization: measured, seven in a row on the eight-group
                // vehicle after a release of several groups).
                for i in 0..n {
                    let (a, m) = self.group_block[i];
                    if a <= ALPHA_AT_ONCE {
                        if self.released[i] {
                            self.pinned[i] = true;
                        }
                        // An early release sent straight back: on near-degenerate calls the
                        // next arc's was too, after every accepted step (measured: eight in a
                        // row, each a wasted factorization).
                        if self.early[i] {
                            self.no_early = true;
                        }
                        self.mode[i] = m;
                        self.snap(p, i);
                    }
                }
                (f, wr) = Self::objective::<NG>(p, &self.y, w);
                continue;
            }
            // A constraint blocks the step: first try the whole step projected onto the sets
            // (it may settle several groups at once); it must decrease F like a Newton step.
            if polish && alpha_max < 1.0 {
                return (PrimalOutcome::Unproven, iterations);
            }
            if alpha_max < 1.0 {
                self.retract::<NG>(p, 1.0);
                p.project_all(&mut self.y_try);
                let (ft, wt) = Self::objective::<NG>(p, &self.y_try, w);
                if ft <= f - 1e-4 * dec {
                    core::mem::swap(&mut self.y, &mut self.y_try);
                    f = ft;
                    wr = wt;
                    for i in 0..n {
                        self.mode[i] = classify(p.set(i), [self.y[2 * i], self.y[2 * i + 1]]);
                    }
                    // F decreased: the point a pin guarded against returning to is left.
                    early_tried = false;
                    self.released[..n].fill(false);
                    self.early[..n].fill(false);
                    self.pinned[..n].fill(false);
                    continue;
                }
            }
            // Armijo backtracking on F from alpha_max.
            let mut alpha = alpha_max;
            let mut accepted = false;
            for _ in 0..30 {
                self.retract::<NG>(p, alpha);
                let (mut ft, mut wt) = Self::objective::<NG>(p, &self.y_try, w);
                // After a slow step (the crawl of a near-degenerate optimum): the full step
                // with a second-order correction of the retraction's curvature.
                if alpha == 1.0
                    && k > 0
                    && slow >= 1
                    && let Some((fs, ws)) =
                        self.second_order_correction::<NG>(p, w, k, &wr, &wt, ft)
                {
                    ft = fs;
                    wt = ws;
                }
                if ft <= f - 1e-4 * alpha * dec
                    || (polish && ft <= f + 16.0 * f64::EPSILON * f.abs())
                {
                    after_step = true;
                    // A decrease at the rounding level of F: Newton has reached the floor.
                    stalled = f - ft <= 16.0 * f64::EPSILON * f.abs();
                    if f - ft < SLOW_DECREASE * f.abs() && ratio > SLOW_REDUCED {
                        slow += 1;
                    } else {
                        slow = 0;
                    }
                    if alpha == 1.0 && crawling && !polish {
                        (ft, wt) = self.forward::<NG>(p, w, (ft, wt));
                    }
                    // A crawl: little decrease while the reduced gradient does not fall.
                    let crawl_step = f - ft < CRAWL_DEC * f.abs()
                        && ratio > CRAWL_RATIO
                        && ratio > 0.8 * prev_ratio;
                    prev_ratio = ratio;
                    crawling = crawl_step && last_crawled;
                    last_crawled = crawl_step;
                    if slow >= SLOW_STEPS {
                        // Newton crawls: a near-degenerate optimum (arc multipliers of the
                        // order of lambda) shrinks its quadratic region to almost nothing, and
                        // the dual of the disc multipliers, well conditioned there, finishes
                        // in a few steps (measured: 30 primal steps at 0.1% of F each before).
                        core::mem::swap(&mut self.y, &mut self.y_try);
                        return (PrimalOutcome::Capped, iterations);
                    }
                    core::mem::swap(&mut self.y, &mut self.y_try);
                    f = ft;
                    wr = wt;
                    accepted = true;
                    early_tried = false;
                    self.released[..n].fill(false);
                    self.early[..n].fill(false);
                    self.pinned[..n].fill(false);
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                // No decrease at all: the restricted problem is solved to rounding.
                if !self.release::<NG>(p) {
                    let outcome = if polish {
                        PrimalOutcome::Unproven
                    } else {
                        PrimalOutcome::Optimal
                    };
                    return (outcome, iterations);
                }
                continue;
            }
            if alpha == alpha_max
                && alpha_max < 1.0
                && let Some((i, m)) = block
            {
                (f, wr) = self.settle::<NG>(p, w, i, m);
            }
        }
    }

    /// A second-order correction of the full step in `y_try`: the retraction's curvature moves
    /// the wrench by `e = A y_try - (A y + A dy)`; the correction `c = -H^-1 J^T A^T W e` (the
    /// step's own factorization) cancels it in the restricted variables. On success (a better
    /// point) writes it into `y_try` and returns its `F` and `W (A y - w)`.
    fn second_order_correction<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        w: &Vec6,
        k: usize,
        wr: &Vec6,
        wt: &Vec6,
        ft: f64,
    ) -> Option<(f64, Vec6)> {
        let n = groups::<NG>(p);
        let ad = p.wrench_of(self.dy[..n].as_flattened());
        let mut we = [0.0; 6];
        for j in 0..6 {
            // A y_try - A y = (wt - wr) / W.
            let e = (wt[j] - wr[j]) * p.w_inv[j] - ad[j];
            we[j] = p.w[j] * e;
        }
        let c = &mut self.soc_step[..k];
        for i in 0..n {
            let m = self.var_count[i];
            if m == 0 {
                continue;
            }
            let h = columns_dot(&p.cols[2 * i], &p.cols[2 * i + 1], &we);
            let o = self.var_offset[i];
            for a in 0..m {
                c[o + a] = -dot(self.var_dirs[i][a], h);
            }
        }
        ldl_solve_in_place(&self.mat[..k * k], k, c);
        let (sets, mode) = (&p.sets[..n], &self.mode[..n]);
        let y2 = &mut self.soc_y[..2 * n];
        y2.copy_from_slice(&self.y_try[..2 * n]);
        for i in 0..n {
            let o = self.var_offset[i];
            for a in 0..self.var_count[i] {
                let d = self.var_dirs[i][a];
                y2[2 * i] += d[0] * c[o + a];
                y2[2 * i + 1] += d[1] * c[o + a];
            }
            if mode[i] == PMode::Arc {
                let t = onto_circle([y2[2 * i], y2[2 * i + 1]], sets[i].r);
                y2[2 * i] = t[0];
                y2[2 * i + 1] = t[1];
            }
        }
        p.project_all(y2);
        let (fs, ws) = Self::objective::<NG>(p, y2, w);
        if fs < ft {
            self.y_try[..2 * n].copy_from_slice(&self.soc_y[..2 * n]);
            Some((fs, ws))
        } else {
            None
        }
    }

    /// The Lagrangian's gradient `v_i` per group at the current point (the reduced gradient,
    /// plus any part that a multiplier of the wrong sign cannot absorb), written into `dy`,
    /// and the rounding of the active constraints in `L(y) - F(y)`.
    fn lagrangian_gradient<const NG: usize>(&mut self, p: &ReferenceProblem) -> f64 {
        let mut rounding = 0.0;
        for i in 0..groups::<NG>(p) {
            let set = p.set(i);
            let g = self.grad[i];
            let y = [self.y[2 * i], self.y[2 * i + 1]];
            let r = set.r;
            // The certificate reads the point alone: the constraints active there (not the
            // solver's modes), and the arc multiplier they imply.
            let mode = classify(set, y);
            let mu = match mode {
                PMode::Arc | PMode::Corner { .. } => arc_multiplier(y, g, r).max(0.0),
                _ => 0.0,
            };
            self.cert_mu[i] = mu;
            // The part of g along a, and along b only where its multiplier would be < 0.
            let part = |a: [f64; 2], b: [f64; 2], b_absorbed_if_nonpositive: bool| {
                let ga = dot(g, a);
                let gb = dot(g, b);
                let vb = if b_absorbed_if_nonpositive && gb <= 0.0 {
                    0.0
                } else {
                    gb
                };
                [ga * a[0] + vb * b[0], ga * a[1] + vb * b[1]]
            };
            let v = match mode {
                PMode::Free => g,
                PMode::Arc => {
                    // mu = -g.e / r >= 0 absorbs the radial part when g.e <= 0.
                    let e = [y[0] / r, y[1] / r];
                    part([e[1], -e[0]], e, true)
                }
                PMode::Line { hi } => {
                    let (d, n) = edge_of(set, hi);
                    if set.kind == SetKind::Ray {
                        let gd = dot(g, d);
                        [gd * d[0], gd * d[1]]
                    } else {
                        // nu = -g.n >= 0 absorbs the normal part when g.n <= 0.
                        part(d, n, true)
                    }
                }
                PMode::Corner { hi } => {
                    let (d, n) = edge_of(set, hi);
                    let gd = dot(g, d);
                    let gn = dot(g, n);
                    let vd = if gd <= 0.0 { 0.0 } else { gd };
                    let vn = if set.kind == SetKind::Ray || gn <= 0.0 {
                        0.0
                    } else {
                        gn
                    };
                    [vd * d[0] + vn * n[0], vd * d[1] + vn * n[1]]
                }
                PMode::Apex => match set.kind {
                    SetKind::Zero => [0.0, 0.0],
                    SetKind::Ray => {
                        let gc = dot(g, set.c);
                        if gc < 0.0 {
                            [gc * set.c[0], gc * set.c[1]]
                        } else {
                            [0.0, 0.0]
                        }
                    }
                    _ => {
                        let (nu_hi, nu_lo, _) = apex_multipliers(set, g);
                        if nu_hi >= 0.0 && nu_lo >= 0.0 {
                            [0.0, 0.0]
                        } else {
                            g
                        }
                    }
                },
            };
            self.dy[i] = v;
            if matches!(mode, PMode::Arc | PMode::Corner { .. }) {
                rounding += 0.5 * mu * (dot(y, y) - r * r).abs();
            }
            // An active edge's rounding (a ray's edge `t >= 0` is not active on its line or
            // at its far end; the ray's own line is exact in solver coordinates: measured, this
            // term read |g . c| t there and no ray vehicle's call was certified by it).
            if let PMode::Line { hi } | PMode::Corner { hi } = mode
                && set.kind != SetKind::Ray
            {
                let (_, n) = edge_of(set, hi);
                rounding += (dot(g, n) * dot(n, y)).abs();
            }
        }
        rounding
    }

    /// An upper bound on `F(y) - F*` at the current point, needing no second solver: with the
    /// multipliers of the modes (arc `mu_i`, edge `nu_e = -n_e . grad_i F`, kept where
    /// nonnegative) the Lagrangian `L` is a quadratic with Hessian `Q = H + M`, so by weak
    /// duality `F* >= min L = L(y) - 1/2 v^T Q^-1 v` with `v` its gradient at `y`; `L(y) = F(y)`
    /// up to the rounding of the active constraints, which is added. `Q^-1` by Woodbury:
    /// `v^T Q^-1 v = sum_i |v_i|^2 / Lambda_i - |L^-1 sum_i A_i v_i / Lambda_i|^2` with
    /// `S = W^-1 + sum_i A_i A_i^T / Lambda_i = L L^T`. Clobbers `dy`.
    /// The factor is skipped when the bound without it is at most `enough` already.
    pub(crate) fn gap_bound(
        &mut self,
        p: &ReferenceProblem,
        g_blocks: &[Mat6],
        enough: f64,
    ) -> f64 {
        match p.group_count() {
            4 => self.gap_bound_n::<4>(p, g_blocks, enough),
            6 => self.gap_bound_n::<6>(p, g_blocks, enough),
            8 => self.gap_bound_n::<8>(p, g_blocks, enough),
            _ => self.gap_bound_n::<0>(p, g_blocks, enough),
        }
    }

    fn gap_bound_n<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        g_blocks: &[Mat6],
        enough: f64,
    ) -> f64 {
        let rounding = self.lagrangian_gradient::<NG>(p);
        let (dy, mu) = (&self.dy, &self.cert_mu);
        let half = half_inverse_form(p, g_blocks, groups::<NG>(p), enough - rounding, |i| {
            (dy[i], p.lambda + mu[i])
        });
        half + rounding
    }

    /// Writes the lower triangle of the restricted Hessian into `m` (row-major, leading
    /// dimension `ld`) for the current modes: [`assemble_pairs`] with this run's variables.
    fn assemble<const NG: usize>(
        &self,
        n: usize,
        gram: &[[f64; 4]],
        m: &mut [f64],
        ld: usize,
        clamp: bool,
    ) {
        let n = if NG > 0 { NG } else { n };
        let (dirs, mode, mu) = (&self.var_dirs[..n], &self.mode[..n], &self.mu[..n]);
        assemble_pairs(
            gram,
            (&self.var_count[..n], &self.var_offset[..n]),
            |i| dirs[i][0],
            |i| (mode[i] == PMode::Arc).then_some(mu[i]),
            (m, ld),
            clamp,
        );
    }

    /// The Newton step into `step` for exactly `N = k` variables (a compiled size each); the
    /// arc curvature with the true multipliers, clamped if that is indefinite. `Some(false)`
    /// when neither factors, `None` when `k != N`.
    fn newton_fixed<const N: usize, const NG: usize>(
        &mut self,
        n: usize,
        gram: &[[f64; 4]],
        k: usize,
        keep_factor: bool,
    ) -> Option<bool> {
        if k != N {
            return None;
        }
        let mut m = [[0.0; N]; N];
        // Six groups: `T = H J` (a row of 12 per variable, one axpy of its group's two rows of
        // `H`), then `M = J^T T`; at a compiled size this is about a third of the
        // instructions of the block-pair assembly, whose shapes branch per pair.
        let mut vg = [0usize; N];
        let mut vd = [[0.0; 2]; N];
        let mut curv = [0.0; N];
        if NG == 6 {
            for i in 0..6 {
                let o = self.var_offset[i];
                match self.var_count[i] {
                    2 if o + 1 < N => {
                        (vg[o], vd[o]) = (i, [1.0, 0.0]);
                        (vg[o + 1], vd[o + 1]) = (i, [0.0, 1.0]);
                    }
                    1 if o < N => {
                        (vg[o], vd[o]) = (i, self.var_dirs[i][0]);
                        if self.mode[i] == PMode::Arc {
                            curv[o] = self.mu[i];
                        }
                    }
                    _ => {}
                }
            }
        }
        // Built row by row, each element written once.
        let t: [[f64; 12]; N] = core::array::from_fn(|v| {
            if NG != 6 {
                return [0.0; 12];
            }
            let g = vg[v].min(5);
            let (r0, r1, d) = (&self.h12[2 * g], &self.h12[2 * g + 1], vd[v]);
            core::array::from_fn(|c| d[0] * r0[c] + d[1] * r1[c])
        });
        for clamp in [false, true] {
            if NG == 6 {
                for u in 0..N {
                    let g = vg[u].min(5);
                    let d = vd[u];
                    for v in 0..u + 1 {
                        m[u][v] = d[0] * t[v][2 * g] + d[1] * t[v][2 * g + 1];
                    }
                    m[u][u] += if clamp && curv[u] < 0.0 { 0.0 } else { curv[u] };
                }
            } else {
                self.assemble::<NG>(n, gram, m.as_flattened_mut(), N, clamp);
            }
            if ldl_padded(&mut m) {
                let mut x = [0.0; N];
                x.copy_from_slice(&self.rhs[..N]);
                ldl_padded_solve(&m, &mut x);
                self.step[..N].copy_from_slice(&x);
                if keep_factor {
                    // The factor, kept for a second-order correction of this step.
                    self.mat[..N * N].copy_from_slice(m.as_flattened());
                }
                return Some(true);
            }
        }
        Some(false)
    }

    /// Whether the lean loop may run (always, outside the tests that compare the loops).
    #[inline]
    fn lean_enabled(&self) -> bool {
        #[cfg(test)]
        return self.lean_on;
        #[cfg(not(test))]
        true
    }

    /// The lean loop's variable count (the `NG` groups plus the free ones) when it applies:
    /// a compiled group count (4, 6 or 8), every set a disc or a wedge, every group free or on
    /// its arc, and at most 12 variables (the general loop's largest compiled Newton size,
    /// whose arithmetic the lean loop repeats; eight groups with more than four free take
    /// the general loop).
    fn lean_size<const NG: usize>(&self, p: &ReferenceProblem) -> Option<usize> {
        if p.group_count() != NG {
            return None;
        }
        let mut k = NG;
        for i in 0..NG {
            if !matches!(p.sets.get(i)?.kind, SetKind::Disc | SetKind::Wedge) {
                return None;
            }
            match self.mode.get(i)? {
                PMode::Arc => {}
                PMode::Free => k += 1,
                _ => return None,
            }
        }
        (k <= KFIX).then_some(k)
    }

    /// The primal method's loop for four, six or eight groups (`NG`, with `NY = 2 NG`
    /// coordinates) whose sets are discs or wedges, each group free or on its arc, at a
    /// compiled variable count `N` (the groups plus the free ones), every array on the
    /// stack. It takes the general loop's steps with the same arithmetic in the
    /// same order (the same bits, so the same path to the step): Newton steps with the arcs'
    /// multipliers (clamped if indefinite), the releases before the restricted problem is
    /// solved (every wrong-sign arc from a decrement of 1e-4 of F, the steepest one early),
    /// the whole step projected when a free group's disc blocks it, Armijo's search, the
    /// blocking group settled on its arc; a change of modes returns `Remodel` and the caller
    /// re-enters at the new count. It returns `Handover` where the general loop's rarer
    /// machinery is needed (a KKT-tight point the certificate does not prove, a wedge's edge
    /// within the step, a group blocked at once, a failed factorization or line search), and
    /// after a slow, crawling or stalled step with the counters that step set; the general
    /// loop goes on from `self.y` as if it had taken those steps itself (a step declined
    /// there is computed again). `Certified` and `Capped` leave the point's gradients and
    /// multipliers where the general loop leaves them.
    fn lean<const N: usize, const NG: usize, const NY: usize>(
        &mut self,
        p: &ReferenceProblem,
        run: LeanRun<'_>,
        state: (&mut u32, &mut f64, &mut bool),
        (mut f, mut wr): (f64, Vec6),
        mut after_step: bool,
    ) -> LeanExit {
        let LeanRun {
            w,
            limits,
            g_blocks,
            gram,
        } = run;
        let (iterations, prev_ratio, early_tried) = state;
        // Anti-cycling flags a release set, cleared by the next accepted step.
        let mut flagged = self.released[..NG]
            .iter()
            .chain(&self.early[..NG])
            .chain(&self.pinned[..NG])
            .any(|&b| b);
        let mut y: [f64; NY] = core::array::from_fn(|j| self.y[j]);
        // Per variable: its group, and which of a free group's two components (arcs: 0).
        let mut vg = [0usize; N];
        let mut comp = [0usize; N];
        let mut arc = [false; NG];
        // Per group: its first variable (the group-pair assembly's offsets).
        let mut first = [0usize; NG];
        let mut o = 0;
        for i in 0..NG {
            first[i] = o;
            arc[i] = self.mode[i] == PMode::Arc;
            let count = if arc[i] { 1 } else { 2 };
            for c in 0..count {
                if o < N {
                    (vg[o], comp[o]) = (i, c);
                }
                o += 1;
            }
        }
        // (`lean_size` counted the same modes, so `o == N`; a mismatch hands over rather than
        // index variables wrongly.)
        if o != N {
            return LeanExit::Handover {
                f,
                wr,
                after_step,
                counters: Counters::default(),
            };
        }
        let r: [f64; NG] = core::array::from_fn(|i| p.sets[i].r);
        let inv_r: [f64; NG] = core::array::from_fn(|i| 1.0 / r[i]);
        loop {
            // The gradients and their largest component (`gradients`).
            let mut g = [[0.0; 2]; NG];
            let mut scale = 0.0;
            let mut mu = [0.0; NG];
            for i in 0..NG {
                let yi = [y[2 * i], y[2 * i + 1]];
                let h = columns_dot2(&self.cols2[i], &wr);
                g[i] = [h[0] + p.lambda * yi[0], h[1] + p.lambda * yi[1]];
                for x in g[i] {
                    if x.abs() > scale {
                        scale = x.abs();
                    }
                }
                if arc[i] {
                    mu[i] = arc_multiplier(yi, g[i], r[i]);
                }
            }
            // Directions and the reduced gradient.
            let mut vd = [[0.0; 2]; N];
            let mut rhs = [0.0; N];
            for v in 0..N {
                let i = vg[v].min(NG - 1);
                if arc[i] {
                    let inv = inv_r[i];
                    vd[v] = [y[2 * i + 1] * inv, -y[2 * i] * inv];
                    rhs[v] = -dot(vd[v], g[i]);
                } else {
                    let c = comp[v].min(1);
                    vd[v][c] = 1.0;
                    rhs[v] = -g[i][c];
                }
            }
            let wrong_sign = mu.iter().any(|&m| m < 0.0);
            let reduced = max_abs(&rhs);
            let ratio = reduced / scale.max(1e-300);
            if reduced <= KKT_REL * scale {
                if after_step {
                    self.y[..NY].copy_from_slice(&y);
                    self.grad[..NG].copy_from_slice(&g);
                    let tol = p.tolerance(limits.tol_abs, limits.tol_rel, f, &wr, w);
                    if self.gap_bound_n::<NG>(p, g_blocks, tol) <= tol {
                        // The multipliers at the point, as the general loop leaves them.
                        self.mu[..NG].copy_from_slice(&mu);
                        return LeanExit::Certified;
                    }
                }
                return self.lean_handover(&y, f, wr, after_step);
            }
            // The Newton system `J^T H J + diag(mu)`, assembled as `newton_fixed` does at this
            // group count, in the same order, the lower triangle's entries only: for six
            // groups `T = H J`, then `J^T T`; for four and eight the group-pair blocks of
            // `assemble`. A wrong-sign multiplier enters as it is, clamped at 0 if that is
            // indefinite.
            let mut m = [[0.0; N]; N];
            let mut factored = false;
            for clamp in [false, true] {
                if clamp && !wrong_sign {
                    break;
                }
                if NG == 6 {
                    for u in 0..N {
                        let i = vg[u].min(5);
                        let d = vd[u];
                        for v in 0..u + 1 {
                            let j = vg[v].min(5);
                            let e = vd[v];
                            let (r0, r1) = (&self.h12[2 * j], &self.h12[2 * j + 1]);
                            let t0 = e[0] * r0[2 * i] + e[1] * r1[2 * i];
                            let t1 = e[0] * r0[2 * i + 1] + e[1] * r1[2 * i + 1];
                            m[u][v] = d[0] * t0 + d[1] * t1;
                        }
                        let curv = if arc[i] { mu[i] } else { 0.0 };
                        m[u][u] += if clamp && curv < 0.0 { 0.0 } else { curv };
                    }
                } else {
                    let count: [usize; NG] = core::array::from_fn(|i| if arc[i] { 1 } else { 2 });
                    assemble_pairs(
                        gram,
                        (&count, &first),
                        |i| vd[first[i].min(N - 1)],
                        |i| arc[i].then_some(mu[i]),
                        (m.as_flattened_mut(), N),
                        clamp,
                    );
                }
                if ldl_padded(&mut m) {
                    factored = true;
                    break;
                }
            }
            if !factored {
                return self.lean_handover(&y, f, wr, after_step);
            }
            let mut x = rhs;
            ldl_padded_solve(&m, &mut x);
            let mut dec = 0.0;
            for v in 0..N {
                dec += rhs[v] * x[v];
            }
            // The general loop's releases before the restricted problem is solved (`solved`
            // is false here: the point is not KKT-tight): every wrong-sign arc from a
            // decrement of 1e-4 of F, the steepest one early from EARLY_RELEASE.
            let released = if dec <= 1e-4 * f.abs() {
                wrong_sign && self.lean_release(p, &mu, &g, false)
            } else if dec <= EARLY_RELEASE * f.abs() && !*early_tried {
                *early_tried = true;
                wrong_sign && self.lean_release(p, &mu, &g, true)
            } else {
                false
            };
            if released {
                if *iterations >= limits.max_it {
                    return self.lean_capped(&y, &mu, &g);
                }
                *iterations += 1;
                return self.lean_remodel(&y, f, wr, false);
            }
            if *iterations >= limits.max_it {
                return self.lean_capped(&y, &mu, &g);
            }
            // The step per group, and the first free group whose full step leaves its disc
            // (`consider`'s order: the smallest crossing, the first group at a tie).
            let mut dy = [[0.0; 2]; NG];
            for v in 0..N {
                let i = vg[v].min(NG - 1);
                if arc[i] {
                    dy[i] = [vd[v][0] * x[v], vd[v][1] * x[v]];
                } else {
                    dy[i][comp[v].min(1)] = x[v];
                }
            }
            let mut alpha_max = 1.0;
            let mut block = None;
            for i in 0..NG {
                // A wedge's edge within the step: the general loop's case.
                let set = &p.sets[i];
                for hi in [true, false] {
                    if let Some(a) = edge_crossing(set, [y[2 * i], y[2 * i + 1]], dy[i], hi)
                        && a < 1.0
                    {
                        return self.lean_handover(&y, f, wr, after_step);
                    }
                }
                if arc[i] {
                    continue;
                }
                if let Some(a) = circle_crossing([y[2 * i], y[2 * i + 1]], dy[i], r[i])
                    && a < alpha_max
                {
                    alpha_max = a;
                    block = Some(i);
                }
            }
            if block.is_some() {
                // Blocked at once: the general loop's case (rare).
                if alpha_max <= ALPHA_AT_ONCE {
                    return self.lean_handover(&y, f, wr, after_step);
                }
                // The whole step projected onto the sets first (it counts as an iteration).
                let mut yt = lean_retract(&y, &dy, &arc, &r, 1.0);
                p.project_all(&mut yt);
                let (ft, wt) = Self::objective::<NG>(p, &yt, w);
                *iterations += 1;
                if ft <= f - 1e-4 * dec {
                    for i in 0..NG {
                        self.mode[i] = classify(p.set(i), [yt[2 * i], yt[2 * i + 1]]);
                    }
                    if flagged {
                        self.clear_release_flags();
                    }
                    *early_tried = false;
                    return self.lean_remodel(&yt, ft, wt, false);
                }
                *iterations -= 1;
            }
            // Armijo backtracking from the largest step (`retract`).
            let mut alpha = alpha_max;
            let mut accepted = None;
            for _ in 0..30 {
                let yt = lean_retract(&y, &dy, &arc, &r, alpha);
                let (ft, wt) = Self::objective::<NG>(p, &yt, w);
                if ft <= f - 1e-4 * alpha * dec {
                    accepted = Some((yt, ft, wt));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((yt, ft, wt)) = accepted else {
                return self.lean_handover(&y, f, wr, after_step);
            };
            // The general loop's counters after this step (all clear before it): a step that
            // sets one hands the point over with them.
            let counters = Counters {
                stalled: f - ft <= 16.0 * f64::EPSILON * f.abs(),
                slow: u32::from(f - ft < SLOW_DECREASE * f.abs() && ratio > SLOW_REDUCED),
                last_crawled: f - ft < CRAWL_DEC * f.abs()
                    && ratio > CRAWL_RATIO
                    && ratio > 0.8 * *prev_ratio,
            };
            *prev_ratio = ratio;
            *iterations += 1;
            #[cfg(test)]
            {
                self.lean_steps += 1;
            }
            (y, f, wr) = (yt, ft, wt);
            after_step = true;
            if flagged {
                self.clear_release_flags();
                flagged = false;
            }
            *early_tried = false;
            let plain = counters == Counters::default();
            if alpha == alpha_max
                && let Some(i) = block
            {
                // The blocking group settles on its arc (`settle`).
                self.y[..NY].copy_from_slice(&y);
                (f, wr) = self.settle::<NG>(p, w, i, PMode::Arc);
                // (`self.y` holds the settled point now.)
                return if plain {
                    LeanExit::Remodel { f, wr, after_step }
                } else {
                    LeanExit::Handover {
                        f,
                        wr,
                        after_step,
                        counters,
                    }
                };
            }
            if !plain {
                self.y[..NY].copy_from_slice(&y);
                return LeanExit::Handover {
                    f,
                    wr,
                    after_step,
                    counters,
                };
            }
        }
    }

    /// The lean loop's release (`release`, or `release_steepest_arc` when `early`) with its
    /// multipliers and gradients written where those read them; true when a mode changed.
    fn lean_release<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        mu: &[f64; NG],
        g: &[[f64; 2]; NG],
        early: bool,
    ) -> bool {
        self.mu[..NG].copy_from_slice(mu);
        self.grad[..NG].copy_from_slice(g);
        if early {
            self.release_steepest_arc::<NG>(p)
        } else {
            self.release::<NG>(p)
        }
    }

    /// Clears the anti-cycling flags, as an accepted step does in the general loop.
    fn clear_release_flags(&mut self) {
        self.released.fill(false);
        self.early.fill(false);
        self.pinned.fill(false);
    }

    /// The lean loop's exit at its cap, leaving the point's gradients and multipliers where
    /// the general loop leaves them (the dual fallback starts from the multipliers).
    fn lean_capped(&mut self, y: &[f64], mu: &[f64], g: &[[f64; 2]]) -> LeanExit {
        self.y[..y.len()].copy_from_slice(y);
        self.mu[..mu.len()].copy_from_slice(mu);
        self.grad[..g.len()].copy_from_slice(g);
        LeanExit::Capped
    }

    /// The lean loop's re-entry at new modes (set in `self.mode`) from the point `y`.
    fn lean_remodel(&mut self, y: &[f64], f: f64, wr: Vec6, after_step: bool) -> LeanExit {
        self.y[..y.len()].copy_from_slice(y);
        LeanExit::Remodel { f, wr, after_step }
    }

    /// The lean loop's exit to the general loop from the point `y`.
    fn lean_handover(&mut self, y: &[f64], f: f64, wr: Vec6, after_step: bool) -> LeanExit {
        self.y[..y.len()].copy_from_slice(y);
        LeanExit::Handover {
            f,
            wr,
            after_step,
            counters: Counters::default(),
        }
    }

    /// The forward search after two crawling steps: from the full step in `y_try` (its `F` and
    /// residual in `at_one`), the step doubled, projected onto the sets, while `F` decreases,
    /// up to `FORWARD_MAX` Newton steps. Leaves the best point in `y_try` and returns its `F`
    /// and residual. Cold: crawls are rare, and its code stays out of the Newton loop.
    #[cold]
    #[inline(never)]
    fn forward<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        w: &Vec6,
        at_one: (f64, Vec6),
    ) -> (f64, Vec6) {
        let m = 2 * groups::<NG>(p);
        let mut best = at_one;
        self.soc_y[..m].copy_from_slice(&self.y_try[..m]);
        let mut a = 2.0;
        while a <= FORWARD_MAX {
            self.retract::<NG>(p, a);
            p.project_all(&mut self.y_try[..m]);
            let trial = Self::objective::<NG>(p, &self.y_try, w);
            if trial.0 >= best.0 {
                break;
            }
            best = trial;
            self.soc_y[..m].copy_from_slice(&self.y_try[..m]);
            a *= 2.0;
        }
        self.y_try[..m].copy_from_slice(&self.soc_y[..m]);
        if a > 2.0 {
            // The projection may have put groups on new boundaries.
            for i in 0..m / 2 {
                self.mode[i] = classify(p.set(i), [self.y_try[2 * i], self.y_try[2 * i + 1]]);
            }
        }
        best
    }

    /// `y_try = retraction of y + alpha dy` per mode.
    fn retract<const NG: usize>(&mut self, p: &ReferenceProblem, alpha: f64) {
        let n = groups::<NG>(p);
        let (sets, y, dy) = (&p.sets[..n], &self.y[..2 * n], &self.dy[..n]);
        let (mode, out) = (&self.mode[..n], &mut self.y_try[..2 * n]);
        for i in 0..n {
            let mut t = [y[2 * i] + alpha * dy[i][0], y[2 * i + 1] + alpha * dy[i][1]];
            if mode[i] == PMode::Arc {
                t = onto_circle(t, sets[i].r);
            }
            out[2 * i] = t[0];
            out[2 * i + 1] = t[1];
        }
    }

    /// Gives group `i` the mode of the constraint that blocked it, puts it exactly there, and
    /// returns the new `F` and `W (A y - w)`.
    fn settle<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        w: &Vec6,
        i: usize,
        m: PMode,
    ) -> (f64, Vec6) {
        self.mode[i] = m;
        self.snap(p, i);
        Self::objective::<NG>(p, &self.y, w)
    }

    /// Puts group `i` exactly on its (new) mode's piece.
    fn snap(&mut self, p: &ReferenceProblem, i: usize) {
        let set = p.set(i);
        let y = [self.y[2 * i], self.y[2 * i + 1]];
        let s = match self.mode[i] {
            PMode::Free => y,
            PMode::Arc => onto_circle(y, set.r),
            PMode::Line { hi } => {
                let (d, _) = edge_of(set, hi);
                let t = dot(y, d).clamp(if half_plane(set) { -set.r } else { 0.0 }, set.r);
                [t * d[0], t * d[1]]
            }
            PMode::Corner { hi } => {
                let (d, _) = edge_of(set, hi);
                [set.r * d[0], set.r * d[1]]
            }
            PMode::Apex => [0.0, 0.0],
        };
        self.y[2 * i] = s[0];
        self.y[2 * i + 1] = s[1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AllocatorSettings;
    use crate::linalg::{cholesky_in_place, cholesky_solve_in_place};
    use crate::test_support::{g_blocks, uniform, vehicles};

    /// `half_inverse_form` against the dense `1/2 v^T Q^-1 v`: by Woodbury when the bound
    /// without the factor is not enough, and the bound without it (never below the dense
    /// value) when it is, on five geometries with random `v` and `Lambda` over six decades.
    #[test]
    fn the_inverse_form_is_the_dense_one_or_a_bound_above_it() {
        let mut sym = uniform(0x1f0_u64);
        for (name, v) in vehicles() {
            let p = ReferenceProblem::new(&v, &AllocatorSettings::default()).unwrap();
            let n = p.group_count();
            let m = 2 * n;
            let g_blocks = g_blocks(&p);
            for _ in 0..20 {
                let vs: Vec<[f64; 2]> = (0..n).map(|_| [10.0 * sym(), 10.0 * sym()]).collect();
                let ls: Vec<f64> = (0..n).map(|_| 10f64.powf(3.0 * sym() - 3.0)).collect();
                // Q = A^T W A + diag(Lambda_i I), dense, and 1/2 v^T Q^-1 v.
                let mut q = vec![0.0; m * m];
                for r in 0..m {
                    for c in 0..m {
                        q[r * m + c] = (0..6).map(|k| p.cols[r][k] * p.w[k] * p.cols[c][k]).sum();
                    }
                    q[r * m + r] += ls[r / 2];
                }
                assert!(cholesky_in_place(&mut q, m), "{name}");
                let flat: Vec<f64> = vs.iter().flatten().copied().collect();
                let mut x = flat.clone();
                cholesky_solve_in_place(&q, m, &mut x);
                let dense = 0.5 * flat.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>();
                let each = |i: usize| (vs[i], ls[i]);
                let woodbury = half_inverse_form(&p, &g_blocks, n, f64::NEG_INFINITY, each);
                assert!(
                    (woodbury - dense).abs() <= 1e-8 * dense,
                    "{name}: {woodbury} vs {dense}"
                );
                let first: f64 = (0..n).map(|i| 0.5 * dot(vs[i], vs[i]) / ls[i]).sum();
                let cheap = half_inverse_form(&p, &g_blocks, n, f64::INFINITY, each);
                assert!(
                    (cheap - first).abs() <= 1e-14 * first,
                    "{name}: {cheap} vs {first}"
                );
                assert!(cheap >= dense * (1.0 - 1e-12), "{name}: {cheap} < {dense}");
            }
        }
    }
}
