//! `realtime`: the exact solver of the reference problem (see the crate docs, "the real-time
//! solver", for the math and the reasons).
//!
//! Per call: the fast path `y = P w` and a membership check; when a set is violated, the
//! primal active-set Newton method of `primal.rs` from the better of the clipped
//! pseudo-inverse and the previous solution, certified by the Lagrangian bound (M2)-(M3). If
//! it does not certify within its cap, the fallbacks of this file: an active set on the wedge
//! edges around a projected Newton method on the dual of the disc multipliers (each
//! evaluation one 6 x 6 assembly, Cholesky and solve; each Newton step an `m x m` system over
//! the active discs), then the primal log-barrier method and a polish. Deterministic (no
//! randomness, no timing), allocation-free, `no_std`.
//!
//! **Weakness**: the work of an active call grows with how far the start is from the
//! solution; independent random wrenches far outside the attainable set take about six
//! Newton steps from a cold start. Every phase is capped; past the caps the output is feasible
//! with the best point found and flagged [`Status::MaxIterations`].

use crate::linalg::{Chol6, Mat6, Vec6, cholesky_in_place, cholesky_solve_in_place};
use crate::primal::{Blocks, PMode, Primal, PrimalOutcome, apex_multipliers, edge_of, half_plane};
use crate::problem::{GroupSet, ReferenceProblem, SetKind};
use crate::{
    AllocError, AllocationInfo, AllocationOutput, Allocator, AllocatorSettings, Certificate, Status,
};
use alloc::vec;
use alloc::vec::Vec;
use omav_model::Vehicle;
use omav_model::math::sqrt;

/// Primal steps that polish a point the dual fallback certified.
const PRIMAL_POLISH: u32 = 4;
/// Armijo sufficient-increase constant.
const ARMIJO: f64 = 1e-4;
/// A stall at the rounding level is accepted when the gap is below this share of `F`.
const LOOSE_GAP_REL: f64 = 1e-12;
/// Mode changes per call before the fallback takes over (times the group count, plus 2).
const MODE_ROUNDS_PER_GROUP: u32 = 2;
/// Largest change of `log Lambda_i` in one multiplicative step (a factor of about 1100).
const LOG_STEP_MAX: f64 = 7.0;
/// Backtracking steps tried on a multiplicative step before the plain step.
const MULTIPLICATIVE_TRIES: u32 = 4;
/// An edge counts as violated beyond this share of the group's radius.
const EDGE_TOL_REL: f64 = 1e-10;

/// Where a group's force lies in the problem restricted by the active set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// In the plane: both coordinates free (only the disc may bind).
    Free,
    /// On the line of one wedge edge (`hi` or not), or on the line of a ray.
    Edge {
        /// The edge at the highest tilt (`false`: the lowest; rays use `true`).
        hi: bool,
    },
    /// At the origin.
    Apex,
}

/// The dual function at one multiplier vector.
#[derive(Debug, Clone, Copy)]
struct Eval {
    /// Dual value `d(mu)` of the restricted problem (a lower bound on its optimum).
    d: f64,
    /// Cholesky factor of `S = W^-1 + sum_i A_i Q_i Q_i^T A_i^T / Lambda_i`.
    chol: Chol6,
    /// `u = S^-1 w = W (w - A y)`, the weighted wrench error.
    u: Vec6,
}

/// How a Newton run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// Gap below the tolerance.
    Converged,
    /// No step was accepted (rounding level or a hard case).
    Stalled,
    /// The iteration cap.
    Capped,
    /// A factorization failed.
    Numerical,
}

/// The real-time allocator (see the module docs).
#[derive(Debug, Clone)]
pub struct Realtime {
    problem: ReferenceProblem,
    revision: u64,
    /// `A_i A_i^T` per group (lower triangles), for free groups.
    g_blocks: Vec<Mat6>,
    /// The Hessian `A^T W A + lambda I` in 2 x 2 blocks, `gram[i n + j] = A_i^T W A_j`
    /// (row-major, `lambda I` added on the diagonal), for the primal method.
    gram: Vec<[f64; 4]>,
    /// This step's restriction per group: mode, the line's direction and its column `A_i d`,
    /// and `G_i = A_i Q_i Q_i^T A_i^T`.
    mode: Vec<Mode>,
    line_dir: Vec<[f64; 2]>,
    line_col: Vec<Vec6>,
    g_step: Vec<Mat6>,
    /// Disc multipliers (current, trial).
    mu: Vec<f64>,
    mu_try: Vec<f64>,
    /// The primal method and the previous step's solution (its warm start).
    primal: Primal,
    primal_iterations: u32,
    y_prev: Vec<f64>,
    have_prev: bool,
    /// `Lambda_i = lambda + mu_i` per group (current, trial).
    lam: Vec<f64>,
    lam_try: Vec<f64>,
    /// Primal `y(mu)` (current, trial) and its projection onto the sets.
    y: Vec<f64>,
    y_try: Vec<f64>,
    y_proj: Vec<f64>,
    /// Dual gradient per group: `1/2 (|y_i|^2 - r_i^2)`.
    grad: Vec<f64>,
    /// Newton system over the free multipliers: their groups, `L^-1 A_i y_i / Lambda_i`,
    /// the matrix, the right-hand side and the step.
    free: Vec<usize>,
    zcols: Vec<Vec6>,
    mat: Vec<f64>,
    rhs: Vec<f64>,
    step: Vec<f64>,
    /// Barrier method buffers: point, gradient, direction, 2 x 2 inverse blocks.
    yb: Vec<f64>,
    bgrad: Vec<f64>,
    dir: Vec<f64>,
    dinv: Vec<[f64; 3]>,
    max_iterations: u32,
    polish_iterations: u32,
    barrier_iterations: u32,
    barrier_tolerance: f64,
    barrier_tolerance_loose: f64,
    barrier_t: f64,
    barrier_tolerance_accept: f64,
    line_search_max: u32,
    tol_rel: f64,
    tol_abs: f64,
}

/// A mode valid for the set (a warm start from a step with other sets is sanitized).
fn sanitize(set: &GroupSet, m: Mode) -> Mode {
    match (set.kind, m) {
        (SetKind::Zero, _) => Mode::Apex,
        (SetKind::Disc, _) => Mode::Free,
        (SetKind::Ray, Mode::Apex) => Mode::Apex,
        (SetKind::Ray, _) => Mode::Edge { hi: true },
        (SetKind::Wedge, Mode::Apex) if half_plane(set) => Mode::Edge { hi: true },
        (SetKind::Wedge, m) => m,
    }
}

/// Evaluates the restricted dual at `mu` (eqs. (M2)-(M3)): writes `Lambda` and `y(mu)`.
#[allow(clippy::too_many_arguments)]
fn evaluate(
    p: &ReferenceProblem,
    g_step: &[Mat6],
    mode: &[Mode],
    line_dir: &[[f64; 2]],
    line_col: &[Vec6],
    mu: &[f64],
    w: &Vec6,
    y: &mut [f64],
    lam: &mut [f64],
) -> Option<Eval> {
    let n = p.group_count();
    let mut s = Mat6::zero();
    for k in 0..6 {
        s.m[k][k] = p.w_inv[k];
    }
    for i in 0..n {
        let l = p.lambda + mu[i];
        lam[i] = l;
        if mode[i] != Mode::Apex {
            s.add_scaled(&g_step[i], 1.0 / l);
        }
    }
    let chol = s.cholesky()?;
    let u = chol.solve(w);
    // y_i = Q_i Q_i^T A_i^T u / Lambda_i, and d = L(y, mu) evaluated at it: with the
    // rounding error e of y this is off by e^T (H + M) e / 2 only (second order), where the
    // closed form 1/2 u^T W^-1 u + ... would be off to first order (measured: 5e-10
    // relative when the disc-free groups do not span the wrench space).
    let mut ay = [0.0; 6];
    let mut d = 0.0;
    for i in 0..n {
        let inv = 1.0 / lam[i];
        let yi = match mode[i] {
            Mode::Apex => [0.0, 0.0],
            Mode::Free => {
                let c0 = &p.cols[2 * i];
                let c1 = &p.cols[2 * i + 1];
                let mut s0 = 0.0;
                let mut s1 = 0.0;
                for k in 0..6 {
                    s0 += c0[k] * u[k];
                    s1 += c1[k] * u[k];
                }
                [s0 * inv, s1 * inv]
            }
            Mode::Edge { .. } => {
                let a = &line_col[i];
                let mut t = 0.0;
                for k in 0..6 {
                    t += a[k] * u[k];
                }
                t *= inv;
                [t * line_dir[i][0], t * line_dir[i][1]]
            }
        };
        y[2 * i] = yi[0];
        y[2 * i + 1] = yi[1];
        let c0 = &p.cols[2 * i];
        let c1 = &p.cols[2 * i + 1];
        for k in 0..6 {
            ay[k] += c0[k] * yi[0] + c1[k] * yi[1];
        }
        let r = p.set(i).r;
        d += 0.5 * (lam[i] * (yi[0] * yi[0] + yi[1] * yi[1]) - mu[i] * r * r);
    }
    for k in 0..6 {
        let e = ay[k] - w[k];
        d += 0.5 * p.w[k] * e * e;
    }
    if !d.is_finite() {
        return None;
    }
    Some(Eval { d, chol, u })
}

impl Realtime {
    /// The most iterations one call can take (every phase capped): primal Newton steps,
    /// dual Newton steps of the fallback, barrier steps and the polishes, `4 n + 8 +
    /// max_iterations + 2 * 60 + 10 + 4` for `n` groups. [`AllocationInfo::iterations`] never
    /// exceeds it.
    #[must_use]
    pub fn iteration_cap(&self) -> u32 {
        self.primal_iterations
            + self.max_iterations
            + 2 * self.barrier_iterations
            + self.polish_iterations
            + PRIMAL_POLISH
    }

    fn refresh(&mut self) {
        for (i, gb) in self.g_blocks.iter_mut().enumerate() {
            *gb = Mat6::zero();
            gb.add_outer(&self.problem.cols[2 * i], 1.0);
            gb.add_outer(&self.problem.cols[2 * i + 1], 1.0);
        }
        let p = &self.problem;
        let n = p.group_count();
        for i in 0..n {
            for j in 0..n {
                let mut g = [0.0; 4];
                for (r, c) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let (ci, cj) = (&p.cols[2 * i + r], &p.cols[2 * j + c]);
                    let mut h = 0.0;
                    for k in 0..6 {
                        h += ci[k] * p.w[k] * cj[k];
                    }
                    if i == j && r == c {
                        h += p.lambda;
                    }
                    g[2 * r + c] = h;
                }
                self.gram[i * n + j] = g;
            }
        }
        self.have_prev = false;
        self.revision = self.problem.revision;
    }

    /// The restriction's data from the modes: line directions, columns and `G_i`.
    fn setup_modes(&mut self) {
        let p = &self.problem;
        for i in 0..p.group_count() {
            match self.mode[i] {
                Mode::Apex => self.mu[i] = 0.0,
                Mode::Free => self.g_step[i] = self.g_blocks[i],
                Mode::Edge { hi } => {
                    let (d, _) = edge_of(p.set(i), hi);
                    let c0 = &p.cols[2 * i];
                    let c1 = &p.cols[2 * i + 1];
                    let mut a = [0.0; 6];
                    for k in 0..6 {
                        a[k] = c0[k] * d[0] + c1[k] * d[1];
                    }
                    self.line_dir[i] = d;
                    self.line_col[i] = a;
                    let mut g = Mat6::zero();
                    g.add_outer(&a, 1.0);
                    self.g_step[i] = g;
                }
            }
        }
    }

    /// Checks the modes at a solution of the restricted problem (its `u`): adds a violated
    /// edge, drops an edge whose multiplier is negative, leaves the apex toward the edge whose
    /// multiplier is negative, goes to the apex when a ray's force turns negative. Returns
    /// true when some mode changed.
    fn update_modes(&mut self, u: &Vec6) -> bool {
        let p = &self.problem;
        let mut changed = false;
        for i in 0..p.group_count() {
            let set = p.set(i);
            if matches!(set.kind, SetKind::Zero | SetKind::Disc) {
                continue;
            }
            let yi = [self.y[2 * i], self.y[2 * i + 1]];
            let tol = EDGE_TOL_REL * set.r;
            // g = A_i^T u = -grad_i F + lambda y_i: the force the objective pulls toward.
            let c0 = &p.cols[2 * i];
            let c1 = &p.cols[2 * i + 1];
            let mut g = [0.0; 2];
            for k in 0..6 {
                g[0] += c0[k] * u[k];
                g[1] += c1[k] * u[k];
            }
            let gtol = EDGE_TOL_REL * (sqrt(g[0] * g[0] + g[1] * g[1]) + p.lambda * set.r);
            let new = match self.mode[i] {
                Mode::Free => {
                    let ph = yi[0] * set.n_hi[0] + yi[1] * set.n_hi[1];
                    let pl = yi[0] * set.n_lo[0] + yi[1] * set.n_lo[1];
                    if ph.max(pl) > tol {
                        Mode::Edge { hi: ph >= pl }
                    } else {
                        Mode::Free
                    }
                }
                Mode::Edge { hi } => {
                    let (d, nrm) = edge_of(set, hi);
                    let t = yi[0] * d[0] + yi[1] * d[1];
                    if set.kind == SetKind::Ray {
                        if t < -tol {
                            Mode::Apex
                        } else {
                            Mode::Edge { hi }
                        }
                    } else if t < -tol && !half_plane(set) {
                        Mode::Apex
                    } else {
                        // Edge multiplier nu = n . A_i^T u (n . y_i = 0 on the line).
                        let nu = nrm[0] * g[0] + nrm[1] * g[1];
                        if nu < -gtol {
                            Mode::Free
                        } else {
                            Mode::Edge { hi }
                        }
                    }
                }
                Mode::Apex => {
                    if set.kind == SetKind::Ray {
                        // g = nu (-c): nu < 0 when the objective pulls along +c.
                        if g[0] * set.c[0] + g[1] * set.c[1] > gtol {
                            Mode::Edge { hi: true }
                        } else {
                            Mode::Apex
                        }
                    } else {
                        // g = -grad_i F here (y_i = 0) = nu_hi n_hi + nu_lo n_lo.
                        let (nu_hi, nu_lo, det) = apex_multipliers(set, [-g[0], -g[1]]);
                        let scale = gtol * (1.0 + 1.0 / det.abs());
                        if nu_hi.min(nu_lo) >= -scale || !det.is_finite() || det == 0.0 {
                            Mode::Apex
                        } else {
                            // Release the edge with the more negative multiplier.
                            Mode::Edge { hi: nu_hi >= nu_lo }
                        }
                    }
                }
            };
            if new != self.mode[i] {
                self.mode[i] = new;
                changed = true;
            }
        }
        changed
    }

    /// Evaluates the dual at `mu` into `y`, `lam` (or at `mu_try` into the trial buffers).
    fn eval_at(&mut self, w: &Vec6, trial: bool) -> Option<Eval> {
        let (mu, y, lam) = if trial {
            (&self.mu_try, &mut self.y_try, &mut self.lam_try)
        } else {
            (&self.mu, &mut self.y, &mut self.lam)
        };
        evaluate(
            &self.problem,
            &self.g_step,
            &self.mode,
            &self.line_dir,
            &self.line_col,
            mu,
            w,
            y,
            lam,
        )
    }

    fn eval_current(&mut self, w: &Vec6) -> Option<Eval> {
        self.eval_at(w, false)
    }

    fn eval_trial(&mut self, w: &Vec6) -> Option<Eval> {
        self.eval_at(w, true)
    }

    fn accept_trial(&mut self) {
        core::mem::swap(&mut self.mu, &mut self.mu_try);
        core::mem::swap(&mut self.y, &mut self.y_try);
        core::mem::swap(&mut self.lam, &mut self.lam_try);
    }

    /// Projects `y(mu)` onto the restricted sets (each group's disc: `y(mu)` already lies on
    /// its mode's line or at the apex) into `y_proj`; returns its objective `F`.
    fn certify(&mut self, w: &Vec6) -> f64 {
        for i in 0..self.problem.group_count() {
            let (a, b) = (self.y[2 * i], self.y[2 * i + 1]);
            let r = self.problem.set(i).r;
            let n2 = a * a + b * b;
            let s = if n2 > r * r { r / sqrt(n2) } else { 1.0 };
            self.y_proj[2 * i] = a * s;
            self.y_proj[2 * i + 1] = b * s;
        }
        self.problem.objective_solver(&self.y_proj, w)
    }

    fn gap_met(&self, f: f64, d: f64) -> bool {
        f - d <= self.tol_abs + self.tol_rel * f.abs()
    }

    fn gap_met_loose(&self, f: f64, d: f64) -> bool {
        f - d <= self.tol_abs + LOOSE_GAP_REL * f.abs()
    }

    /// Projected Newton on the disc multipliers of the restricted problem from `self.mu`
    /// (evaluated in `e`), at most `max_it` steps. Leaves `y_proj` certified against `e`.
    /// Returns the outcome, the steps taken, and the final evaluation.
    fn newton(&mut self, w: &Vec6, mut e: Eval, max_it: u32) -> (Outcome, u32, Eval) {
        let n = self.problem.group_count();
        let mut iterations = 0;
        loop {
            let f = self.certify(w);
            if self.gap_met(f, e.d) {
                return (Outcome::Converged, iterations, e);
            }
            if iterations >= max_it {
                return (Outcome::Capped, iterations, e);
            }
            iterations += 1;
            // Gradient (M4) and the free set: a multiplier at zero whose disc is not
            // exceeded stays there (binding); the others move.
            self.free.clear();
            for i in 0..n {
                if self.mode[i] == Mode::Apex {
                    continue;
                }
                let yi = [self.y[2 * i], self.y[2 * i + 1]];
                let r = self.problem.set(i).r;
                let g = 0.5 * ((yi[0] * yi[0] + yi[1] * yi[1]) - r * r);
                self.grad[i] = g;
                if self.mu[i] <= 0.0 && g <= 0.0 {
                    self.mu[i] = 0.0;
                } else {
                    self.free.push(i);
                }
            }
            let m = self.free.len();
            if m == 0 {
                return (Outcome::Stalled, iterations, e);
            }
            // Newton matrix D - Z^T Z over the free multipliers (M4).
            for a in 0..m {
                let i = self.free[a];
                let inv = 1.0 / self.lam[i];
                let c0 = &self.problem.cols[2 * i];
                let c1 = &self.problem.cols[2 * i + 1];
                let (y0, y1) = (self.y[2 * i], self.y[2 * i + 1]);
                let mut v = [0.0; 6];
                for k in 0..6 {
                    v[k] = (c0[k] * y0 + c1[k] * y1) * inv;
                }
                self.zcols[a] = e.chol.forward(&v);
            }
            for a in 0..m {
                let i = self.free[a];
                for b in 0..=a {
                    let mut v = 0.0;
                    if b == a {
                        let (y0, y1) = (self.y[2 * i], self.y[2 * i + 1]);
                        v = (y0 * y0 + y1 * y1) / self.lam[i];
                    }
                    let (za, zb) = (&self.zcols[a], &self.zcols[b]);
                    for k in 0..6 {
                        v -= za[k] * zb[k];
                    }
                    self.mat[a * m + b] = v;
                }
            }
            // A relative shift keeps a numerically singular system factorable; the line
            // search keeps the step honest.
            let mut trace = 0.0;
            for a in 0..m {
                trace += self.mat[a * m + a].abs();
            }
            for a in 0..m {
                self.mat[a * m + a] += 1e-13 * trace / m as f64;
            }
            if !cholesky_in_place(&mut self.mat[..m * m], m) {
                return (Outcome::Numerical, iterations, e);
            }
            // First a Newton step on log |y_i| = log r_i in the variables log Lambda_i (the
            // multiplicative step: scale-free, so it suits both the saturated regime, where
            // |y_i| ~ 1 / Lambda_i, and the attainable one, where only ratios of the Lambda
            // matter); if the line search rejects it, the plain Newton step on the gradient.
            let mut accepted = false;
            for multiplicative in [true, false] {
                for a in 0..m {
                    let i = self.free[a];
                    self.rhs[a] = self.grad[i];
                    if multiplicative {
                        let (y0, y1) = (self.y[2 * i], self.y[2 * i + 1]);
                        let n2 = y0 * y0 + y1 * y1;
                        let r = self.problem.set(i).r;
                        self.rhs[a] = if n2 > 0.0 {
                            0.5 * n2 * libm::log(n2 / (r * r))
                        } else {
                            -LOG_STEP_MAX * self.lam[i]
                        };
                    }
                }
                self.step[..m].copy_from_slice(&self.rhs[..m]);
                cholesky_solve_in_place(&self.mat[..m * m], m, &mut self.step[..m]);
                // The multiplicative step moves Lambda by about `step` to first order: it
                // must be an ascent direction of d (the plain step always is).
                let slope: f64 = (0..m).map(|a| self.grad[self.free[a]] * self.step[a]).sum();
                if multiplicative && !(slope > 0.0) {
                    continue;
                }
                if self.line_search(w, &mut e, m, multiplicative) {
                    accepted = true;
                    break;
                }
            }
            if !accepted {
                let f = self.certify(w);
                let outcome = if self.gap_met_loose(f, e.d) {
                    Outcome::Converged
                } else {
                    Outcome::Stalled
                };
                return (outcome, iterations, e);
            }
        }
    }

    /// Backtracking along the projected Newton path; on success the trial becomes current.
    fn line_search(&mut self, w: &Vec6, e: &mut Eval, m: usize, multiplicative: bool) -> bool {
        let mut t = 1.0;
        let lambda = self.problem.lambda;
        // The multiplicative step gets a short search: the plain step follows if it fails.
        let tries = if multiplicative {
            self.line_search_max.min(MULTIPLICATIVE_TRIES)
        } else {
            self.line_search_max
        };
        for _ in 0..=tries {
            self.mu_try.copy_from_slice(&self.mu);
            let mut pred = 0.0;
            for a in 0..m {
                let i = self.free[a];
                let v = if multiplicative {
                    let l = self.lam[i];
                    let s = (self.step[a] / l).clamp(-LOG_STEP_MAX, LOG_STEP_MAX);
                    (l * libm::exp(t * s) - lambda).max(0.0)
                } else {
                    (self.mu[i] + t * self.step[a]).max(0.0)
                };
                pred += self.grad[i] * (v - self.mu[i]);
                self.mu_try[i] = v;
            }
            if let Some(et) = self.eval_trial(w) {
                let noise = 8.0 * f64::EPSILON * (e.d.abs() + et.d.abs());
                if pred >= 0.0 && et.d - e.d >= ARMIJO * pred - noise {
                    self.accept_trial();
                    *e = et;
                    return true;
                }
            }
            t *= 0.5;
        }
        false
    }

    /// Active set on the modes around the Newton solves, from the current modes and `mu`.
    /// Returns (certified, Newton steps).
    fn active_set(&mut self, w: &Vec6, max_newton: u32) -> (bool, u32) {
        let rounds = MODE_ROUNDS_PER_GROUP * self.problem.group_count() as u32 + 2;
        let mut iterations = 0;
        for _ in 0..rounds {
            self.setup_modes();
            let Some(e) = self.eval_current(w) else {
                return (false, iterations);
            };
            let budget = max_newton.saturating_sub(iterations);
            let (outcome, it, e) = self.newton(w, e, budget);
            iterations += it;
            if outcome != Outcome::Converged {
                return (false, iterations);
            }
            if !self.update_modes(&e.u) {
                return (true, iterations);
            }
        }
        (false, iterations)
    }

    /// Exact path: the active set from the previous step's modes and multipliers (or the
    /// modes of the clipped pseudo-inverse); if it does not certify, the barrier method, then
    /// the active set again from the barrier's point. Leaves the solution in `self.y`;
    /// returns the status, the Newton and barrier steps of all phases, and the certificate.
    fn solve_active(&mut self, w: &Vec6) -> (Status, u32, Certificate) {
        let n = self.problem.group_count();
        // Start of the primal method: the better of the clipped pseudo-inverse and the
        // previous solution (both feasible after projection onto this step's sets).
        let p = &self.problem;
        // `begin` left P w in self.y.
        self.primal.y.copy_from_slice(&self.y);
        p.project_all(&mut self.primal.y);
        if self.have_prev {
            self.y_try.copy_from_slice(&self.y_prev);
            p.project_all(&mut self.y_try);
            if p.objective_solver(&self.y_try, w) < p.objective_solver(&self.primal.y, w) {
                self.primal.y.copy_from_slice(&self.y_try);
            }
        }
        let (outcome, mut iterations) = self.primal.solve(
            &self.problem,
            w,
            self.primal_iterations,
            self.tol_abs,
            self.tol_rel,
            Blocks {
                g_blocks: &self.g_blocks,
                gram: &self.gram,
            },
        );
        if self.primal_certified(outcome, w) {
            self.y.copy_from_slice(&self.primal.y);
            self.y_prev.copy_from_slice(&self.y);
            self.have_prev = true;
            return (Status::Solved, iterations, Certificate::DualGap);
        }
        // Hand over to the dual active set: it certifies the primal's point with one
        // evaluation, or finishes from it.
        for i in 0..n {
            let (mode, mu) = match self.primal.mode[i] {
                PMode::Free => (Mode::Free, 0.0),
                PMode::Arc => (Mode::Free, self.primal.mu[i]),
                PMode::Line { hi } => (Mode::Edge { hi }, 0.0),
                PMode::Corner { hi } => (Mode::Edge { hi }, self.primal.mu[i]),
                PMode::Apex => (Mode::Apex, 0.0),
            };
            self.mode[i] = sanitize(self.problem.set(i), mode);
            self.mu[i] = if mu.is_finite() { mu.max(0.0) } else { 0.0 };
        }
        let (ok, it) = self.active_set(w, self.max_iterations);
        iterations += it;
        if ok {
            return self.done(w, iterations);
        }
        // Fallback with a proven iteration bound: the barrier method, to a loose gap first.
        let (_, b_it) = self.barrier(w, self.barrier_tolerance_loose, false);
        iterations += b_it;
        // Polish: the barrier's point and multipliers put the active set in its quadratic
        // region.
        self.barrier_start();
        let (ok, pol_it) = self.active_set(w, self.polish_iterations);
        iterations += pol_it;
        if ok {
            return self.done(w, iterations);
        }
        // Rare: the polish did not certify; run the barrier to the tight gap and keep the
        // best feasible point of all phases: the primal method's, the polish's (projected
        // onto the full sets) and the barrier's.
        let (b_ok, b_it2) = self.barrier(w, self.barrier_tolerance, true);
        iterations += b_it2;
        self.have_prev = false;
        self.certify(w);
        let p = &self.problem;
        self.y_try.copy_from_slice(&self.y_proj);
        p.project_all(&mut self.y_try);
        let candidates = [&self.primal.y, &self.y_try, &self.yb];
        let mut best = 0;
        let mut f_best = f64::INFINITY;
        for (k, c) in candidates.iter().enumerate() {
            let f = p.objective_solver(c, w);
            if f < f_best {
                f_best = f;
                best = k;
            }
        }
        let chosen: &[f64] = candidates[best];
        self.y.copy_from_slice(chosen);
        if b_ok {
            (Status::Solved, iterations, Certificate::Barrier)
        } else {
            (Status::MaxIterations, iterations, Certificate::None)
        }
    }

    /// A certified solution: `y_proj` becomes the answer, the modes and `mu` the next warm
    /// start.
    fn done(&mut self, w: &Vec6, mut iterations: u32) -> (Status, u32, Certificate) {
        // The modes are consistent, so this moves a point by rounding only.
        self.y.copy_from_slice(&self.y_proj);
        self.problem.project_all(&mut self.y);
        // The dual's gap bounds the objective; a few primal steps from its point tighten the
        // KKT conditions to the primal's standard (reduced gradient at the rounding level),
        // and the primal's bound (M2) then certifies the point returned.
        self.primal.y.copy_from_slice(&self.y);
        let (outcome, it) = self.primal.solve(
            &self.problem,
            w,
            PRIMAL_POLISH,
            self.tol_abs,
            self.tol_rel,
            Blocks {
                g_blocks: &self.g_blocks,
                gram: &self.gram,
            },
        );
        iterations += it;
        let mut certificate = Certificate::ObjectiveBound;
        let f_dual = self.problem.objective_solver(&self.y, w);
        if self.primal_certified(outcome, w)
            && self.problem.objective_solver(&self.primal.y, w) <= f_dual
        {
            self.y.copy_from_slice(&self.primal.y);
            certificate = Certificate::DualGap;
        }
        self.y_prev.copy_from_slice(&self.y);
        self.have_prev = true;
        (Status::Solved, iterations, certificate)
    }

    /// True when the primal method's point is certified: by the method itself, or by the
    /// bound (M2) after a solved run.
    fn primal_certified(&mut self, outcome: PrimalOutcome, w: &Vec6) -> bool {
        match outcome {
            PrimalOutcome::Certified => true,
            PrimalOutcome::Optimal => {
                let f = self.problem.objective_solver(&self.primal.y, w);
                let gap = self.primal.gap_bound(&self.problem, &self.g_blocks);
                gap <= self.tol_abs + self.tol_rel * f.abs()
            }
            PrimalOutcome::Capped | PrimalOutcome::Numerical => false,
        }
    }

    /// Modes and disc multipliers from the barrier's point `yb` at parameter `t`: an edge
    /// within 1e-4 of the radius counts as active, and the barrier's stationarity
    /// `t grad F + 2 y_i / q_i + ... = 0` is the Lagrangian's with `mu_i = 2 / (t q_i)`.
    fn barrier_start(&mut self) {
        let t = self.barrier_t;
        let p = &self.problem;
        for i in 0..p.group_count() {
            let set = p.set(i);
            let yi = [self.yb[2 * i], self.yb[2 * i + 1]];
            let q = set.r * set.r - (yi[0] * yi[0] + yi[1] * yi[1]);
            self.mu[i] = if q > 0.0 && t > 0.0 {
                2.0 / (t * q)
            } else {
                0.0
            };
            if !self.mu[i].is_finite() {
                self.mu[i] = 0.0;
            }
            let near = 1e-4 * set.r;
            self.mode[i] = match set.kind {
                SetKind::Zero => Mode::Apex,
                SetKind::Disc => Mode::Free,
                SetKind::Ray => {
                    if yi[0] * set.c[0] + yi[1] * set.c[1] < near {
                        Mode::Apex
                    } else {
                        Mode::Edge { hi: true }
                    }
                }
                SetKind::Wedge => {
                    let sh = -(yi[0] * set.n_hi[0] + yi[1] * set.n_hi[1]);
                    let sl = -(yi[0] * set.n_lo[0] + yi[1] * set.n_lo[1]);
                    match (sh < near, sl < near && !half_plane(set)) {
                        (true, true) => Mode::Apex,
                        (true, false) => Mode::Edge { hi: true },
                        (false, true) => Mode::Edge { hi: false },
                        (false, false) => Mode::Free,
                    }
                }
            };
        }
    }

    /// Primal log-barrier method on (R1)-(R2) in solver coordinates:
    /// `minimize t F(y) - sum_i [log(r_i^2 - |y_i|^2) + sum_edges log(-n . y_i)]`, Newton steps
    /// by Woodbury on the 6 x 6 matrix `(t W)^-1 + A D^-1 A^T`, `t` times 10 per centering.
    /// A self-concordant barrier of parameter `nu <= 3 n`: path following needs
    /// `O(sqrt(nu) log(nu / (t0 eps)))` Newton steps (the proven bound); capped at
    /// `barrier_iterations`. Leaves its point in `self.yb`; returns (gap bound met, steps).
    fn barrier(&mut self, w: &Vec6, tolerance: f64, resume: bool) -> (bool, u32) {
        let p = &self.problem;
        let n = p.group_count();
        // Strictly feasible start: the primal method's last point (feasible, and on the
        // near-degenerate problems that reach the barrier within a fraction of a percent of
        // the optimum) moved 2% toward each set's centre, with the barrier parameter of a 10%
        // suboptimal point (measured on the hardest calls of 20,000 random ones: 107 -> 92
        // steps; the cold start, the clipped pseudo-inverse moved 20% with `t = nu / F`,
        // spent them re-approaching the optimum from the sets' centres).
        if !resume {
            self.yb.copy_from_slice(&self.primal.y);
            p.project_all(&mut self.yb);
        }
        let mut nu = 0.0;
        for i in 0..n {
            let s = p.set(i);
            let (c, k) = match s.kind {
                SetKind::Disc => ([0.0, 0.0], 1.0),
                SetKind::Wedge => (s.c, 3.0),
                SetKind::Ray => (s.c, 2.0),
                SetKind::Zero => ([0.0, 0.0], 0.0),
            };
            nu += k;
            if resume {
                continue;
            }
            for j in 0..2 {
                self.yb[2 * i + j] = 0.98 * self.yb[2 * i + j] + 0.01 * s.r * c[j];
            }
            if s.kind == SetKind::Ray {
                // Solver coordinates: the ray is [0, 1] (fixed-tilt groups).
                self.yb[2 * i] = 0.0;
            }
        }
        let f0 = p.objective_solver(&self.yb, w);
        let mut t = if resume {
            self.barrier_t * 20.0
        } else {
            (nu / (0.1 * f0.max(1e-12))).clamp(1e-3, 1e12)
        };
        let mut steps = 0;
        let mut inner = 0;
        // Relative suboptimality bound nu / (t F) of the last well-centred point.
        let mut certified = f64::INFINITY;
        let accept = self.barrier_tolerance_accept;
        let met = move |c: f64| c <= accept;
        loop {
            if steps >= self.barrier_iterations {
                self.barrier_t = t;
                return (met(certified), steps);
            }
            let Some(dec2) = self.barrier_newton(w, t) else {
                self.barrier_t = t;
                return (met(certified), steps);
            };
            steps += 1;
            inner += 1;
            // Step: stay strictly inside, then Armijo on the barrier function.
            let b0 = self.barrier_value(&self.yb, w, t);
            let mut alpha = 1.0;
            let mut moved = false;
            for _ in 0..60 {
                for j in 0..2 * n {
                    self.y_try[j] = self.yb[j] + alpha * self.dir[j];
                }
                let bt = self.barrier_value(&self.y_try, w, t);
                if bt.is_finite() && bt <= b0 - 0.25 * alpha * dec2 {
                    moved = true;
                    break;
                }
                alpha *= 0.5;
            }
            if moved {
                core::mem::swap(&mut self.yb, &mut self.y_try);
            }
            if !moved || dec2 <= 1e-3 || inner >= 8 {
                let f = self.problem.objective_solver(&self.yb, w);
                if dec2 <= 1e-3 {
                    // Near the central path: F - F* <= nu / t (to first order in dec).
                    certified = certified.min(nu / (t * f.max(1e-12)));
                }
                if nu / t <= tolerance * f.max(1e-12) {
                    self.barrier_t = t;
                    return (true, steps);
                }
                t *= 20.0;
                inner = 0;
            }
        }
    }

    /// The barrier function at `y`, `+inf` outside the sets' interiors.
    fn barrier_value(&self, y: &[f64], w: &Vec6, t: f64) -> f64 {
        let p = &self.problem;
        let mut b = t * p.objective_solver(y, w);
        // The slacks' logarithms as the logarithm of their product, rescaled before it could
        // leave the floating-point range: one `log` per evaluation instead of one per slack
        // (measured: the logs were most of a barrier step).
        let mut prod = 1.0_f64;
        let mut take = |q: f64, b: &mut f64| {
            prod *= q;
            if !(1e-150..=1e150).contains(&prod) {
                *b -= libm::log(prod);
                prod = 1.0;
            }
        };
        for i in 0..p.group_count() {
            let s = p.set(i);
            let yi = [y[2 * i], y[2 * i + 1]];
            let q = match s.kind {
                SetKind::Zero => continue,
                _ => s.r * s.r - yi[0] * yi[0] - yi[1] * yi[1],
            };
            if !(q > 0.0) {
                return f64::INFINITY;
            }
            take(q, &mut b);
            match s.kind {
                SetKind::Wedge => {
                    let qh = -(s.n_hi[0] * yi[0] + s.n_hi[1] * yi[1]);
                    let ql = -(s.n_lo[0] * yi[0] + s.n_lo[1] * yi[1]);
                    if !(qh > 0.0 && ql > 0.0) {
                        return f64::INFINITY;
                    }
                    take(qh, &mut b);
                    take(ql, &mut b);
                }
                SetKind::Ray => {
                    let qr = s.c[0] * yi[0] + s.c[1] * yi[1];
                    if !(qr > 0.0) {
                        return f64::INFINITY;
                    }
                    take(qr, &mut b);
                }
                _ => {}
            }
        }
        b - libm::log(prod)
    }

    /// One Newton direction of the barrier problem at `self.yb` into `self.dir` (gradient in
    /// `self.bgrad`); returns the squared Newton decrement.
    fn barrier_newton(&mut self, w: &Vec6, t: f64) -> Option<f64> {
        let p = &self.problem;
        let n = p.group_count();
        let ay = p.wrench_of(&self.yb);
        let mut wr = [0.0; 6];
        for k in 0..6 {
            wr[k] = p.w[k] * (ay[k] - w[k]);
        }
        let mut s6 = Mat6::zero();
        for k in 0..6 {
            s6.m[k][k] = p.w_inv[k] / t;
        }
        for i in 0..n {
            let set = p.set(i);
            let yi = [self.yb[2 * i], self.yb[2 * i + 1]];
            let c0 = &p.cols[2 * i];
            let c1 = &p.cols[2 * i + 1];
            if set.kind == SetKind::Zero {
                self.bgrad[2 * i] = 0.0;
                self.bgrad[2 * i + 1] = 0.0;
                self.dinv[i] = [0.0; 3];
                continue;
            }
            // Gradient of t F.
            let mut g = [t * p.lambda * yi[0], t * p.lambda * yi[1]];
            for k in 0..6 {
                g[0] += t * c0[k] * wr[k];
                g[1] += t * c1[k] * wr[k];
            }
            // Barrier gradient and Hessian (2 x 2, [h00, h01, h11]).
            let q = set.r * set.r - yi[0] * yi[0] - yi[1] * yi[1];
            let mut h = [
                t * p.lambda + 2.0 / q + 4.0 * yi[0] * yi[0] / (q * q),
                4.0 * yi[0] * yi[1] / (q * q),
                t * p.lambda + 2.0 / q + 4.0 * yi[1] * yi[1] / (q * q),
            ];
            g[0] += 2.0 * yi[0] / q;
            g[1] += 2.0 * yi[1] / q;
            let edge = |nv: [f64; 2], qv: f64, g: &mut [f64; 2], h: &mut [f64; 3]| {
                // -log(qv), qv = a . y with d qv / dy = -nv.
                g[0] += nv[0] / qv;
                g[1] += nv[1] / qv;
                let q2 = qv * qv;
                h[0] += nv[0] * nv[0] / q2;
                h[1] += nv[0] * nv[1] / q2;
                h[2] += nv[1] * nv[1] / q2;
            };
            match set.kind {
                SetKind::Wedge => {
                    let qh = -(set.n_hi[0] * yi[0] + set.n_hi[1] * yi[1]);
                    let ql = -(set.n_lo[0] * yi[0] + set.n_lo[1] * yi[1]);
                    edge(set.n_hi, qh, &mut g, &mut h);
                    edge(set.n_lo, ql, &mut g, &mut h);
                }
                SetKind::Ray => {
                    let qr = set.c[0] * yi[0] + set.c[1] * yi[1];
                    edge([-set.c[0], -set.c[1]], qr, &mut g, &mut h);
                }
                _ => {}
            }
            self.bgrad[2 * i] = g[0];
            self.bgrad[2 * i + 1] = g[1];
            // Near a corner the rank-one terms dominate and the determinant cancels: floor it
            // (a slightly damped direction; the line search keeps the method monotone).
            let det = (h[0] * h[2] - h[1] * h[1]).max(1e-13 * h[0] * h[2]);
            if !(det > 0.0) || !det.is_finite() {
                return None;
            }
            let di = [h[2] / det, -h[1] / det, h[0] / det];
            self.dinv[i] = di;
            // S += A_i D_i^-1 A_i^T.
            let mut m0 = [0.0; 6];
            let mut m1 = [0.0; 6];
            for k in 0..6 {
                m0[k] = c0[k] * di[0] + c1[k] * di[1];
                m1[k] = c0[k] * di[1] + c1[k] * di[2];
            }
            for a in 0..6 {
                for b in 0..=a {
                    s6.m[a][b] += m0[a] * c0[b] + m1[a] * c1[b];
                }
            }
        }
        let chol = s6.cholesky()?;
        // z = -D^-1 g; dir = z - D^-1 A^T S^-1 A z.
        let mut az = [0.0; 6];
        for i in 0..n {
            let di = self.dinv[i];
            let (g0, g1) = (self.bgrad[2 * i], self.bgrad[2 * i + 1]);
            let z = [-(di[0] * g0 + di[1] * g1), -(di[1] * g0 + di[2] * g1)];
            self.dir[2 * i] = z[0];
            self.dir[2 * i + 1] = z[1];
            for k in 0..6 {
                az[k] += p.cols[2 * i][k] * z[0] + p.cols[2 * i + 1][k] * z[1];
            }
        }
        let v = chol.solve(&az);
        let mut dec2 = 0.0;
        for i in 0..n {
            let di = self.dinv[i];
            let a0: f64 = (0..6).map(|k| p.cols[2 * i][k] * v[k]).sum();
            let a1: f64 = (0..6).map(|k| p.cols[2 * i + 1][k] * v[k]).sum();
            self.dir[2 * i] -= di[0] * a0 + di[1] * a1;
            self.dir[2 * i + 1] -= di[1] * a0 + di[2] * a1;
            dec2 -=
                self.bgrad[2 * i] * self.dir[2 * i] + self.bgrad[2 * i + 1] * self.dir[2 * i + 1];
        }
        if !dec2.is_finite() {
            return None;
        }
        Some(dec2)
    }
}

impl Allocator for Realtime {
    fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError> {
        let problem = ReferenceProblem::new(vehicle, settings)?;
        if !(problem.lambda > 0.0) {
            return Err(AllocError::NeedsRegularization {
                strategy: "realtime",
                value: problem.lambda,
            });
        }
        for (field, v) in [
            ("gap_tolerance_rel", settings.gap_tolerance_rel),
            ("gap_tolerance_abs", settings.gap_tolerance_abs),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(AllocError::InvalidSetting {
                    field,
                    reason: "must be finite and >= 0",
                    value: v,
                });
            }
        }
        let n = problem.group_count();
        let mut s = Self {
            problem,
            revision: 0,
            g_blocks: vec![Mat6::zero(); n],
            gram: vec![[0.0; 4]; n * n],
            mode: vec![Mode::Free; n],
            line_dir: vec![[0.0; 2]; n],
            line_col: vec![[0.0; 6]; n],
            g_step: vec![Mat6::zero(); n],
            mu: vec![0.0; n],
            mu_try: vec![0.0; n],
            primal: Primal::new(n),
            primal_iterations: 4 * n as u32 + 8,
            y_prev: vec![0.0; 2 * n],
            have_prev: false,
            lam: vec![0.0; n],
            lam_try: vec![0.0; n],
            y: vec![0.0; 2 * n],
            y_try: vec![0.0; 2 * n],
            y_proj: vec![0.0; 2 * n],
            grad: vec![0.0; n],
            free: Vec::with_capacity(n),
            zcols: vec![[0.0; 6]; n],
            mat: vec![0.0; n * n],
            rhs: vec![0.0; n],
            step: vec![0.0; n],
            yb: vec![0.0; 2 * n],
            bgrad: vec![0.0; 2 * n],
            dir: vec![0.0; 2 * n],
            dinv: vec![[0.0; 3]; n],
            max_iterations: settings.max_iterations,
            polish_iterations: 10,
            barrier_iterations: 60,
            barrier_tolerance: 1e-9,
            barrier_tolerance_loose: 1e-5,
            barrier_t: 1.0,
            barrier_tolerance_accept: 1e-8,
            line_search_max: settings.line_search_max,
            tol_rel: settings.gap_tolerance_rel,
            tol_abs: settings.gap_tolerance_abs,
        };
        s.refresh();
        Ok(s)
    }

    fn name(&self) -> &'static str {
        "realtime"
    }

    fn allocate(&mut self, wrench: &[f64; 6], out: &mut AllocationOutput) -> AllocationInfo {
        if self.revision != self.problem.revision {
            self.refresh();
        }
        let active = match self.problem.begin(wrench, out, &mut self.y) {
            Ok(active) => active,
            Err(info) => return info,
        };
        if !active {
            // Fast path: the unconstrained optimum is feasible, hence optimal.
            let mut info = self.problem.finish_unconstrained(wrench, &self.y, out);
            info.certificate = Certificate::Unconstrained;
            return info;
        }
        let (status, iterations, certificate) = self.solve_active(wrench);
        if status == Status::Numerical || !self.y.iter().all(|v| v.is_finite()) {
            self.have_prev = false;
            self.problem.unconstrained(wrench, &mut self.y);
            self.problem.project_all(&mut self.y);
            return self
                .problem
                .finish(wrench, &self.y, out, Status::Numerical, iterations, true);
        }
        let mut info = self
            .problem
            .finish(wrench, &self.y, out, status, iterations, true);
        info.certificate = certificate;
        info
    }

    fn problem(&self) -> &ReferenceProblem {
        &self.problem
    }

    fn problem_mut(&mut self) -> &mut ReferenceProblem {
        &mut self.problem
    }

    /// Sets the servo positions and forgets the warm start: the next call starts cold, as the
    /// first one does.
    fn reset(&mut self, tilts_rad: &[f64]) -> Result<(), AllocError> {
        self.problem.reset(tilts_rad)?;
        self.have_prev = false;
        Ok(())
    }
}
