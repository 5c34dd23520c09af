//! `realtime`: the exact solver of the reference problem (see the crate docs, "the real-time
//! solver", for the math and the reasons).
//!
//! Per call: the fast path `y = P w` and a membership check; when a set is violated, the
//! primal active-set Newton method of `primal.rs` from the better of the clipped
//! pseudo-inverse and the previous solution, certified by the Lagrangian bound (M2)-(M3). If
//! it does not certify within its cap, the fallbacks: an active set on the wedge edges around
//! a projected Newton method on the dual of the disc multipliers (this file; each evaluation
//! one 6 x 6 assembly, Cholesky and solve; each Newton step an `m x m` system over the active
//! discs), then the primal-dual interior-point method of `interior.rs` and a polish.
//! Deterministic (no randomness, no timing), allocation-free, `no_std`.
//!
//! **Weakness**: the work of an active call grows with how far the start is from the
//! solution; independent random wrenches far outside the attainable set take about six
//! Newton steps from a cold start. Every phase is capped, and one call's phases share a work
//! budget (the crate docs, eq. (B1)); past them the output is feasible with the best point
//! found and flagged [`Status::MaxIterations`].

use crate::interior::Interior;
use crate::linalg::{Chol6, Mat6, Vec6, cholesky_in_place, cholesky_solve_in_place};
use crate::primal::{
    Blocks, Limits, PMode, Primal, PrimalOutcome, apex_multipliers, edge_of, half_plane,
};
use crate::problem::{GroupSet, ReferenceProblem, SetKind};
use crate::wrench_dual;
use crate::{
    AllocError, AllocationInfo, AllocationOutput, Allocator, AllocatorSettings, Certificate, Status,
};
use alloc::vec;
use alloc::vec::Vec;
use omav_model::Vehicle;
use omav_model::math::sqrt;

/// Primal steps that polish a point the dual fallback certified, or that certify the wrench
/// dual's uncertified point (each at most once a call).
const PRIMAL_POLISH: u32 = 4;

/// Block coordinate descent sweeps over the groups before the primal method, from its start
/// (see the crate docs). Measured on 10,000 of the bench's saturated wrenches, mean Newton
/// steps after 0, 2, 3, 4, 6 and 8 sweeps: 6.5, 4.3, 3.9, 3.6, 3.1, 2.8; a sweep costs about a
/// third of a step (its groups wait on each other), and `omav bench`'s p50 over active calls
/// was lowest from 3 to 4.
const START_SWEEPS: u32 = 4;
/// The wrench dual runs first when `F` after the sweeps is below this multiple of `lambda
/// sum_i r_i^2 / 2` (the regularization's largest value: an attainable wrench or nearly so).
const WRENCH_DUAL_TRIGGER: f64 = 1e4;
/// The wrench dual's cap on Newton steps in one call (its runs share it).
const WRENCH_DUAL_ITERATIONS: u32 = 8;
/// The work budget of one call, `max(WORK_MIN, WORK_PER_GROUP n - WORK_LESS)` units for `n`
/// groups (a unit is a tenth of a primal step: 72 primal steps' worth for up to six groups).
/// Each phase's run and each of its steps is charged at its weight: its cost relative to a
/// primal step, measured by `omav bench`'s phase table on the paper's vehicle and rounded up
/// over two VMs (relative to a primal step, on session 6's VM and on an AMD EPYC VM: a
/// wrench-dual step about 1.0 and 1.08-1.12, a dual active-set step 1.8-1.9 and 1.6-1.85, an
/// interior-point iteration 3.1 and 2.9-3.3; the weights 8, 15 and 25 of session 6, fitted on
/// the first alone, made (B1) read 58-64 us on the second, 44-51 us with these). A phase takes
/// only the steps the work left affords (the wrench dual, the dual active set and the
/// interior point none at all when it affords none), so one call's work is bounded by the
/// budget whatever the data; past it the best feasible point is returned as
/// [`Status::MaxIterations`]. The budget leaves a margin of 1.58 over the hardest call
/// measured on the paper's vehicle (455 units in `omav bench`'s 120,000 calls, its
/// `max_work_used`; 499 before session 12's polish of the wrench dual's worse point, 596
/// before session 11, 680 before session 9 moved that call's path by
/// rounding; 327 in the certified tests, which assert a quarter in reserve).
const WORK_MIN: u32 = 720;
const WORK_PER_GROUP: u32 = 150;
const WORK_LESS: u32 = 180;
/// A phase's weights in work units: per run and per step.
#[derive(Debug, Clone, Copy)]
struct Weight {
    run: u32,
    step: u32,
}
const WRENCH_DUAL_WORK: Weight = Weight { run: 32, step: 11 };
const PRIMAL_WORK: Weight = Weight { run: 1, step: 10 };
const DUAL_WORK: Weight = Weight { run: 0, step: 17 };
const INTERIOR_WORK: Weight = Weight { run: 0, step: 30 };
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
    /// The interior-point fallback.
    interior: Interior,
    max_iterations: u32,
    polish_iterations: u32,
    interior_iterations: u32,
    interior_tolerance: f64,
    interior_tolerance_loose: f64,
    line_search_max: u32,
    tol_rel: f64,
    tol_abs: f64,
    /// The work budget of a call, the work left in this call, and the work the last call
    /// used, units.
    work_budget: u32,
    work_left: u32,
    /// The wrench dual's steps left in this call (its runs share `WRENCH_DUAL_ITERATIONS`).
    wd_steps_left: u32,
    work_used: u32,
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

/// One phase of [`Realtime`]'s path, run alone by [`Realtime::run_phase`] to measure its cost
/// per step (`omav bench`'s bound from the caps).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// What every active call does besides its steps: the pseudo-inverse and the membership
    /// check, the start's projection and sweeps, and the output (rotor speeds and tilts).
    Start,
    /// The wrench dual (eqs. (D1)-(D3)) from the sweeps' point.
    WrenchDual,
    /// The primal active-set Newton method from the sweeps' point.
    Primal,
    /// The dual active set on the disc multipliers (the first fallback and the polish), from
    /// every group free and zero multipliers.
    DualActiveSet,
    /// The primal-dual interior point from the clipped pseudo-inverse (a cold start), to the
    /// tight gap.
    InteriorPoint,
}

impl Phase {
    /// Every phase, [`Phase::Start`] first.
    pub const ALL: [Phase; 5] = [
        Phase::Start,
        Phase::WrenchDual,
        Phase::Primal,
        Phase::DualActiveSet,
        Phase::InteriorPoint,
    ];

    /// The phase's name in reports.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Start => "start",
            Phase::WrenchDual => "wrench_dual",
            Phase::Primal => "primal",
            Phase::DualActiveSet => "dual_active_set",
            Phase::InteriorPoint => "interior_point",
        }
    }
}

impl Realtime {
    /// How many steps of `phase` one call can take at most: the wrench dual's cap (it runs
    /// once), the primal method's and its two polishes', the dual active set's two runs (the
    /// fallback and the polish) and the interior point's (its loose and tight runs share
    /// one). They sum to [`Realtime::iteration_cap`]; [`Phase::Start`] happens once (0 steps).
    #[must_use]
    pub fn phase_cap(&self, phase: Phase) -> u32 {
        match phase {
            Phase::Start => 0,
            Phase::WrenchDual => WRENCH_DUAL_ITERATIONS,
            Phase::Primal => self.primal_iterations + 2 * PRIMAL_POLISH,
            Phase::DualActiveSet => self.max_iterations + self.polish_iterations,
            Phase::InteriorPoint => self.interior_iterations,
        }
    }

    /// Runs one phase alone on `wrench` at its full cap and writes the output of its point
    /// (for benchmarks: timing these calls over many wrenches, less [`Phase::Start`]'s time,
    /// over the steps gives each phase's cost per step). Returns the steps taken (for the dual
    /// active set, its Newton steps and mode rounds: each is charged a step), 0 on the
    /// fast path (the unconstrained optimum is feasible: no phase runs), `None` for a
    /// non-finite wrench or an output of the wrong size (the output is untouched).
    ///
    /// ```
    /// use omav_allocation::{Allocator, AllocatorSettings, Phase, Realtime};
    /// use omav_model::Vehicle;
    ///
    /// let v = Vehicle::bodie2019();
    /// let mut rt = Realtime::new(&v, &AllocatorSettings::default()).unwrap();
    /// let mut out = rt.new_output();
    /// let far = [80.0, -60.0, 150.0, 6.0, -5.0, 3.0];
    /// let steps = rt.run_phase(Phase::InteriorPoint, &far, &mut out).unwrap();
    /// assert!(steps > 0 && steps <= rt.phase_cap(Phase::InteriorPoint));
    /// assert_eq!(rt.run_phase(Phase::Primal, &[f64::NAN; 6], &mut out), None);
    /// ```
    pub fn run_phase(
        &mut self,
        phase: Phase,
        wrench: &[f64; 6],
        out: &mut AllocationOutput,
    ) -> Option<u32> {
        if self.revision != self.problem.revision {
            self.refresh();
        }
        let active = self.problem.begin(wrench, out, &mut self.y).ok()?;
        if !active {
            self.problem.finish_unconstrained(wrench, &self.y, out);
            return Some(0);
        }
        self.have_prev = false;
        self.work_left = u32::MAX;
        self.wd_steps_left = WRENCH_DUAL_ITERATIONS;
        let w = wrench;
        self.primal.y.copy_from_slice(&self.y);
        self.problem.project_all(&mut self.primal.y);
        let blocks = Blocks {
            g_blocks: &self.g_blocks,
            gram: &self.gram,
        };
        let steps = match phase {
            Phase::Start | Phase::WrenchDual | Phase::Primal => {
                self.primal.sweep(&self.problem, w, START_SWEEPS);
                let steps = match phase {
                    Phase::WrenchDual => {
                        let f = self.problem.objective_solver(&self.primal.y, w);
                        self.wrench_dual_from_primal(w, f, false).1
                    }
                    Phase::Primal => {
                        let limits = self.limits(self.primal_iterations);
                        self.primal.solve(&self.problem, w, limits, blocks).1
                    }
                    _ => 0,
                };
                if phase != Phase::WrenchDual {
                    self.y.copy_from_slice(&self.primal.y);
                }
                steps
            }
            Phase::DualActiveSet => {
                for i in 0..self.problem.group_count() {
                    self.mode[i] = sanitize(self.problem.set(i), Mode::Free);
                    self.mu[i] = 0.0;
                }
                // Its mode rounds too: each is charged a step's weight.
                let (_, steps, rounds) = self.active_set(w, self.max_iterations);
                let steps = steps + rounds;
                self.y.copy_from_slice(&self.y_proj);
                self.problem.project_all(&mut self.y);
                steps
            }
            Phase::InteriorPoint => {
                self.interior.start(&self.problem, w, &self.primal.y);
                let limits = Limits {
                    max_it: self.interior_iterations,
                    tol_abs: self.tol_abs,
                    tol_rel: self.interior_tolerance,
                };
                let (_, steps) = self.interior.solve(&self.problem, w, limits, blocks);
                self.y.copy_from_slice(&self.interior.y);
                steps
            }
        };
        self.problem
            .finish(w, &self.y, out, Status::MaxIterations, steps, true);
        Some(steps)
    }

    /// One call's work budget, in work units (see [`Realtime::work_weights`]):
    /// [`AllocatorSettings::work_budget`], by default `max(720, 150 n - 180)` for `n` groups,
    /// 72 primal steps' worth for up to six. A call's phases run
    /// only the steps the budget left affords, so the budget bounds one call's work whatever
    /// the data, below [`Realtime::iteration_cap`]'s bound where the caps would exceed it.
    #[must_use]
    pub fn work_budget(&self) -> u32 {
        self.work_budget
    }

    /// A phase's weights in work units, `(per run, per step)`: the mean cost of a run's fixed
    /// part and of a step relative to a primal step's 10 units (measured on the paper's
    /// vehicle; a dual active-set step's weight also charges each of its mode rounds).
    /// `(0, 0)` for [`Phase::Start`], which every active call does once, outside the budget.
    #[must_use]
    pub fn work_weights(phase: Phase) -> (u32, u32) {
        let w = match phase {
            Phase::Start => Weight { run: 0, step: 0 },
            Phase::WrenchDual => WRENCH_DUAL_WORK,
            Phase::Primal => PRIMAL_WORK,
            Phase::DualActiveSet => DUAL_WORK,
            Phase::InteriorPoint => INTERIOR_WORK,
        };
        (w.run, w.step)
    }

    /// The work units the last call used of [`Realtime::work_budget`] (0 on the fast path and
    /// for a rejected input).
    #[must_use]
    pub fn work_used(&self) -> u32 {
        self.work_used
    }

    /// The most iterations one call can take (every phase capped): wrench-dual Newton steps,
    /// primal Newton steps, dual Newton steps of the fallback, interior-point iterations (one
    /// cap for its loose and tight runs together) and the polishes, `8 + 4 n + 8 +
    /// max_iterations + 30 + 10 + 2 * 4` for `n` groups (the start's sweeps are not iterations).
    /// [`AllocationInfo::iterations`] never exceeds it.
    #[must_use]
    pub fn iteration_cap(&self) -> u32 {
        WRENCH_DUAL_ITERATIONS
            + self.primal_iterations
            + self.max_iterations
            + self.interior_iterations
            + self.polish_iterations
            + 2 * PRIMAL_POLISH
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
        self.interior.set_hessian(n, &self.gram);
        self.primal.set_hessian(&self.problem, &self.gram);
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
    fn certify(&mut self, w: &Vec6) -> (f64, Vec6) {
        for i in 0..self.problem.group_count() {
            let (a, b) = (self.y[2 * i], self.y[2 * i + 1]);
            let r = self.problem.set(i).r;
            let n2 = a * a + b * b;
            let s = if n2 > r * r { r / sqrt(n2) } else { 1.0 };
            self.y_proj[2 * i] = a * s;
            self.y_proj[2 * i + 1] = b * s;
        }
        self.problem.objective_and_residual(&self.y_proj, w)
    }

    /// The gap `F - d` is within the call's tolerance at `(F, W (A y - w))`.
    fn gap_met(&self, (f, wr): (f64, Vec6), d: f64, w: &Vec6) -> bool {
        f - d
            <= self
                .problem
                .tolerance(self.tol_abs, self.tol_rel, f, &wr, w)
    }

    fn gap_met_loose(&self, (f, wr): (f64, Vec6), d: f64, w: &Vec6) -> bool {
        f - d
            <= self
                .problem
                .tolerance(self.tol_abs, LOOSE_GAP_REL, f, &wr, w)
    }

    /// Projected Newton on the disc multipliers of the restricted problem from `self.mu`
    /// (evaluated in `e`), at most `max_it` steps. Leaves `y_proj` certified against `e`.
    /// Returns the outcome, the steps taken, and the final evaluation.
    fn newton(&mut self, w: &Vec6, mut e: Eval, max_it: u32) -> (Outcome, u32, Eval) {
        let n = self.problem.group_count();
        let mut iterations = 0;
        loop {
            let f = self.certify(w);
            if self.gap_met(f, e.d, w) {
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
                for b in 0..a + 1 {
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
                let outcome = if self.gap_met_loose(f, e.d, w) {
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
    /// Returns (certified, Newton steps, mode rounds).
    fn active_set(&mut self, w: &Vec6, max_newton: u32) -> (bool, u32, u32) {
        let rounds = MODE_ROUNDS_PER_GROUP * self.problem.group_count() as u32 + 2;
        // Each mode round's evaluation and each Newton step is a unit of the phase's work.
        let work = self.affordable(u32::MAX, DUAL_WORK);
        let mut iterations = 0;
        let mut certified = false;
        let mut round = 0;
        while round < rounds && round + iterations < work {
            round += 1;
            self.setup_modes();
            let Some(e) = self.eval_current(w) else {
                break;
            };
            let budget = max_newton
                .saturating_sub(iterations)
                .min(work - round - iterations);
            let (outcome, it, e) = self.newton(w, e, budget);
            iterations += it;
            if outcome != Outcome::Converged {
                break;
            }
            if !self.update_modes(&e.u) {
                certified = true;
                break;
            }
        }
        self.charge(round + iterations, DUAL_WORK);
        (certified, iterations, round)
    }

    /// How many steps of a phase the work left affords once its run's fixed weight is paid,
    /// at most `cap`; 0 when not even that fits.
    fn affordable(&self, cap: u32, weight: Weight) -> u32 {
        match self.work_left.checked_sub(weight.run) {
            Some(left) => (left / weight.step).min(cap),
            None => 0,
        }
    }

    /// Charges a run of `steps` steps to the work left.
    fn charge(&mut self, steps: u32, weight: Weight) {
        let w = weight.run + steps * weight.step;
        self.work_left = self.work_left.saturating_sub(w);
    }

    /// Exact path: the active set from the previous step's modes and multipliers (or the
    /// modes of the clipped pseudo-inverse); if it does not certify, the interior-point method,
    /// then the active set again from its point. Leaves the solution in `self.y`; returns the
    /// status, the Newton and interior-point iterations of all phases, and the certificate.
    fn solve_active(&mut self, w: &Vec6) -> (Status, u32, Certificate) {
        let n = self.problem.group_count();
        self.work_left = self.work_budget();
        self.wd_steps_left = WRENCH_DUAL_ITERATIONS;
        // Start of the primal method: the better of the clipped pseudo-inverse and the
        // previous solution (both feasible after projection onto this step's sets).
        let p = &self.problem;
        // `begin` left P w in self.y.
        self.primal.y.copy_from_slice(&self.y);
        p.project_all(&mut self.primal.y);
        // Each start's F and residual are remembered for the sweeps, which begin there (the
        // clipped point's only when it is compared: otherwise the sweeps evaluate it).
        if self.have_prev {
            let f_clipped = self.primal.objective_here(p, w);
            self.y_try.copy_from_slice(&self.y_prev);
            p.project_all(&mut self.y_try);
            let (f_prev, wr_prev) = p.objective_and_residual(&self.y_try, w);
            if f_prev < f_clipped {
                self.primal.y.copy_from_slice(&self.y_try);
                self.primal.remember(f_prev, wr_prev);
            }
        }
        self.primal.sweep(&self.problem, w, START_SWEEPS);
        let mut iterations = 0;
        let p = &self.problem;
        let f_start = self.primal.objective_here(p, w);
        let lambda_scale: f64 = 0.5 * p.lambda * p.sets.iter().map(|s| s.r * s.r).sum::<f64>();
        let wd_first_free = f_start >= WRENCH_DUAL_TRIGGER * lambda_scale;
        if !wd_first_free {
            // An attainable wrench or nearly so: the wrench dual first.
            let (ok, it) = self.wrench_dual_from_primal(w, f_start, false);
            iterations += it;
            if ok {
                return (Status::Solved, iterations, Certificate::DualGap);
            }
            if self.problem.objective_solver(&self.y, w) < f_start {
                self.primal.y.copy_from_slice(&self.y);
            }
        }
        let (outcome, it) = self.run_primal(w, self.primal_iterations);
        iterations += it;
        if self.primal_certified(outcome, w) {
            return self.primal_solved(iterations);
        }
        if outcome == PrimalOutcome::Capped && self.wd_steps_left > 0 {
            // The primal method crawled (its stall rule, or its cap: an optimum resting on lambda
            // that the trigger above missed, or one where the wrench dual ran first and stopped
            // short of its steps): the wrench dual from its point, with the steps the call has
            // left, before the other fallbacks (session 13, the second case: traced on call 858151
            // of `budget_misses`' seed 5, the first run's search failed at its first step from the
            // sweeps' point, 6% above the optimum after an 18-step crawl, and the second run from
            // the crawl's point certified in 5 steps; on the twelve seeds 20 -> 12 uncertified;
            // measured on the bench, three runs each way, interleaved: p99.9 18.6-18.9 -> 15.1-15.3
            // us, p99 on active calls 8.1-8.3 -> 7.5-7.7 us, the eight-group vehicle's 20.3-22.5 ->
            // 17.7-18.7 us; handing over after 3 slow steps instead of 5 cut more steps but made
            // the hardest call 22 -> 37 us). After the cap too (session 11, temporary counters on
            // `budget_misses`' first 2,000,000 calls): 128 of the 143 that crawled to the cap
            // certified there, where they had spent the rest of the budget on the other fallbacks;
            // that call count is not reproducible by a shipped command, its outcome is
            // (`budget_misses`, and call 291707 of
            // `certified::the_calls_session_10_left_uncertified_are_certified`).
            let f_primal = self.problem.objective_solver(&self.primal.y, w);
            let (ok, it) = self.wrench_dual_from_primal(w, f_primal, true);
            iterations += it;
            if ok {
                return (Status::Solved, iterations, Certificate::DualGap);
            }
            if it > 0
                && (f_primal < lambda_scale || self.problem.objective_solver(&self.y, w) < f_primal)
            {
                // The wrench dual ended without certifying its point: a few primal steps from
                // there. Where that point is better (its KKT test bounds the residual by the
                // dual's gradient, looser than the primal's; or its cap) they certify it
                // (37-60 calls per 2,000,000 in session 11's temporary counters; calls 541496
                // and 796590 of the certified test are two). Where it is worse but the call is
                // near the attainable set (F at the regularization's scale), the dual's groups
                // often sit where the optimum's do while its 1 / lambda scale throws their
                // forces off (traced, call 313134 of `budget_misses`' seed 404: F 2.3 against
                // the primal's crawl at 7.0e-4, Clarabel's 6.03e-4; four primal steps from the
                // dual's point, 6.40e-4, from where the fallbacks certified it); the
                // primal point is kept unless they beat it. Farther out the dual's worse point
                // is far from the optimum's (traced on the eight-group vehicle: F 1.3 to 3e5
                // times the primal's) and its polish only spent the budget.
                self.y_try.copy_from_slice(&self.primal.y);
                self.primal.y.copy_from_slice(&self.y);
                let (outcome, it) = self.run_primal(w, PRIMAL_POLISH);
                iterations += it;
                if self.primal_certified(outcome, w) {
                    return self.primal_solved(iterations);
                }
                if self.problem.objective_solver(&self.primal.y, w) > f_primal {
                    // The polish's modes stay: the dual active set below starts from them.
                    self.primal.y.copy_from_slice(&self.y_try);
                }
            }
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
        let (ok, it, _) = self.active_set(w, self.max_iterations);
        iterations += it;
        if ok {
            return self.done(w, iterations);
        }
        // Fallback, capped: the interior-point method, to a loose gap first, from the primal
        // method's point (projected: feasible).
        let p = &self.problem;
        self.y_try.copy_from_slice(&self.primal.y);
        p.project_all(&mut self.y_try);
        self.interior.start(p, w, &self.y_try);
        let interior_cap = self.affordable(self.interior_iterations, INTERIOR_WORK);
        let (_, b_it) = self.interior.solve(
            &self.problem,
            w,
            Limits {
                max_it: interior_cap,
                tol_abs: self.tol_abs,
                tol_rel: self.interior_tolerance_loose,
            },
            Blocks {
                g_blocks: &self.g_blocks,
                gram: &self.gram,
            },
        );
        self.charge(b_it, INTERIOR_WORK);
        iterations += b_it;
        // Polish: the interior point's iterate and multipliers put the active set in its
        // quadratic region.
        self.interior_start();
        let (ok, pol_it, _) = self.active_set(w, self.polish_iterations);
        iterations += pol_it;
        if ok {
            return self.done(w, iterations);
        }
        // Rare: the polish did not certify; resume the interior point to the tight gap within
        // what is left of its cap, and keep the best feasible point of all phases: the primal
        // method's, the polish's (projected onto the full sets) and the interior point's.
        let (b_ok, b_it2) = self.interior.solve(
            &self.problem,
            w,
            Limits {
                max_it: self.affordable(self.interior_iterations - b_it, INTERIOR_WORK),
                tol_abs: self.tol_abs,
                tol_rel: self.interior_tolerance,
            },
            Blocks {
                g_blocks: &self.g_blocks,
                gram: &self.gram,
            },
        );
        self.charge(b_it2, INTERIOR_WORK);
        iterations += b_it2;
        self.have_prev = false;
        self.certify(w);
        let p = &self.problem;
        self.y_try.copy_from_slice(&self.y_proj);
        p.project_all(&mut self.y_try);
        let candidates = [&self.primal.y, &self.y_try, &self.interior.y];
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
        let (outcome, it) = self.run_primal(w, PRIMAL_POLISH);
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

    /// The primal method from `self.primal.y`, at most `cap` steps of what the work left
    /// affords, charged. Returns its outcome and steps.
    fn run_primal(&mut self, w: &Vec6, cap: u32) -> (PrimalOutcome, u32) {
        let cap = self.affordable(cap, PRIMAL_WORK);
        let (outcome, it) = self.primal.solve(
            &self.problem,
            w,
            self.limits(cap),
            Blocks {
                g_blocks: &self.g_blocks,
                gram: &self.gram,
            },
        );
        self.charge(it, PRIMAL_WORK);
        (outcome, it)
    }

    /// The primal method's certified point becomes the answer and the next warm start.
    fn primal_solved(&mut self, iterations: u32) -> (Status, u32, Certificate) {
        self.y.copy_from_slice(&self.primal.y);
        self.y_prev.copy_from_slice(&self.y);
        self.have_prev = true;
        (Status::Solved, iterations, Certificate::DualGap)
    }

    /// A run's cap and the call's gap tolerance.
    fn limits(&self, max_it: u32) -> Limits {
        Limits {
            max_it,
            tol_abs: self.tol_abs,
            tol_rel: self.tol_rel,
        }
    }

    /// The wrench dual from the primal method's current point into `self.y` (projected onto
    /// the sets: a rounding move); a certified point becomes the next call's warm start.
    /// Returns whether it certified and its steps. `after_crawl`: the primal method crawled
    /// first ([`wrench_dual::Start::after_crawl`]).
    fn wrench_dual_from_primal(
        &mut self,
        w: &Vec6,
        f_primal: f64,
        after_crawl: bool,
    ) -> (bool, u32) {
        let cap = self.affordable(self.wd_steps_left, WRENCH_DUAL_WORK);
        if cap == 0 {
            return (false, 0);
        }
        let limits = self.limits(cap);
        let (ok, it) = wrench_dual::solve(
            &self.problem,
            &self.g_blocks,
            w,
            wrench_dual::Start {
                y: &self.primal.y,
                f: f_primal,
                after_crawl,
            },
            limits,
            &mut self.y,
            &mut self.y_try,
        );
        self.wd_steps_left = self.wd_steps_left.saturating_sub(it);
        self.charge(it, WRENCH_DUAL_WORK);
        self.problem.project_all(&mut self.y);
        if ok {
            self.y_prev.copy_from_slice(&self.y);
            self.have_prev = true;
        }
        (ok, it)
    }

    /// True when the primal method's point is certified: by the method itself, or by the
    /// bound (M2) after a solved run.
    fn primal_certified(&mut self, outcome: PrimalOutcome, w: &Vec6) -> bool {
        match outcome {
            PrimalOutcome::Certified => true,
            PrimalOutcome::Optimal => {
                let (f, wr) = self.problem.objective_and_residual(&self.primal.y, w);
                let tol = self
                    .problem
                    .tolerance(self.tol_abs, self.tol_rel, f, &wr, w);
                self.primal.gap_bound(&self.problem, &self.g_blocks, tol) <= tol
            }
            PrimalOutcome::Unproven | PrimalOutcome::Capped | PrimalOutcome::Numerical => false,
        }
    }

    /// Modes and disc multipliers from the interior point's iterate and multipliers: an edge
    /// within 1e-4 of the radius counts as active, and the disc's multiplier is the
    /// Lagrangian's `mu_i` (both make `grad F + mu_i y_i + ... = 0`).
    fn interior_start(&mut self) {
        let p = &self.problem;
        for i in 0..p.group_count() {
            let set = p.set(i);
            let yi = [self.interior.y[2 * i], self.interior.y[2 * i + 1]];
            // The cone's multiplier (z0, z1) is (mu r, -mu y) at an active disc.
            let z = self.interior.z[i][0] / set.r;
            self.mu[i] = if z.is_finite() { z.max(0.0) } else { 0.0 };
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
            interior: Interior::new(n),
            max_iterations: settings.max_iterations,
            polish_iterations: 10,
            interior_iterations: 30,
            interior_tolerance: 1e-9,
            interior_tolerance_loose: 1e-5,
            line_search_max: settings.line_search_max,
            tol_rel: settings.gap_tolerance_rel,
            tol_abs: settings.gap_tolerance_abs,
            work_budget: match settings.work_budget {
                0 => WORK_MIN.max((WORK_PER_GROUP * n as u32).saturating_sub(WORK_LESS)),
                units => units,
            },
            work_left: 0,
            wd_steps_left: WRENCH_DUAL_ITERATIONS,
            work_used: 0,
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
        self.work_used = 0;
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
        self.work_used = self.work_budget().saturating_sub(self.work_left);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{uniform, vehicles, wrench};

    /// A `realtime` allocator per test vehicle, without and with the rate limit (its name,
    /// vehicle and `dt`, s).
    fn allocators() -> Vec<(&'static str, Vehicle, f64, Realtime)> {
        let mut all = Vec::new();
        for (name, v) in vehicles() {
            for dt in [0.0, v.control_period_s()] {
                let settings = AllocatorSettings {
                    dt_s: dt,
                    ..AllocatorSettings::default()
                };
                let rt = Realtime::new(&v, &settings).unwrap();
                all.push((name, v.clone(), dt, rt));
            }
        }
        all
    }

    /// The vehicles of the lean loop's tests: the paper's, the quadrotor and the eight-group
    /// vehicle (wedges: the lean loop takes some steps) and those two with full-turn servos
    /// (discs: it takes most of them without the rate limit).
    fn lean_vehicles() -> Vec<(&'static str, Vehicle)> {
        let mut all: Vec<_> = vehicles()
            .into_iter()
            .filter(|(name, _)| matches!(*name, "bodie2019" | "quad_tilt_arms" | "octo_tilt_rotor"))
            .collect();
        let toml = |s: &str| Vehicle::from_toml_str(s).unwrap();
        all.push((
            "quad_full_turn",
            toml(include_str!("../tests/vehicles/quad_full_turn.toml")),
        ));
        all.push((
            "octo_full_turn",
            toml(include_str!("../tests/vehicles/octo_full_turn.toml")),
        ));
        all
    }

    /// The primal method's lean loop (four, six or eight groups whose sets are discs or
    /// wedges, each free or on its arc; `Primal::lean`) takes the general loop's steps to the
    /// bit: on the paper's vehicle, the quadrotor and the eight-group vehicle (and those two with
    /// full-turn servos), two allocators,
    /// one with the lean loop off, given the same random wrenches (hover to far outside the
    /// attainable set, warm-started from each other's identical previous outputs), without
    /// and with the rate limit, return the same statuses, iteration counts, certificates,
    /// forces, tilts and rotor speeds, bit for bit; and the lean loop did take steps (it is
    /// not idle): most of them without the rate limit where the sets are discs.
    #[test]
    fn the_lean_loop_takes_the_general_loops_steps() {
        let mut sym = uniform(0x1ea9_u64);
        for (name, v) in lean_vehicles() {
            let calls = if name == "bodie2019" { 6000 } else { 3000 };
            // Without the rate limit the paper's vehicle's sets are discs; with the control
            // period's a saturated group sits mostly at a corner of its narrow wedge (the lean
            // loop seldom applies); a 0.2 s step widens the wedges enough for it to take some
            // steps with edges near.
            for dt in [0.0, v.control_period_s(), 0.2] {
                let settings = AllocatorSettings {
                    dt_s: dt,
                    ..AllocatorSettings::default()
                };
                let mut lean = Realtime::new(&v, &settings).unwrap();
                let mut general = Realtime::new(&v, &settings).unwrap();
                general.primal.lean_on = false;
                let (mut a, mut b) = (lean.new_output(), general.new_output());
                let mut steps = 0u64;
                for k in 0..calls {
                    let w = wrench(&v, [10.0, 40.0, 150.0][k % 3], &mut sym);
                    let ia = lean.allocate(&w, &mut a);
                    let ib = general.allocate(&w, &mut b);
                    assert_eq!(
                        (ia.status, ia.iterations, ia.certificate),
                        (ib.status, ib.iterations, ib.certificate),
                        "{name} dt {dt} call {k}"
                    );
                    steps += u64::from(ia.iterations);
                    let bits = |o: &AllocationOutput| {
                        [&o.group_forces_n, &o.tilt_angles_rad, &o.rotor_speeds_rad_s]
                            .map(|x| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
                    };
                    assert_eq!(bits(&a), bits(&b), "{name} dt {dt} call {k}");
                }
                assert_eq!(general.primal.lean_steps, 0);
                // Without the rate limit, on discs, most steps are the lean loop's (not all:
                // the wrench dual and the fallbacks take theirs, and the general loop those
                // after a release).
                let took = lean.primal.lean_steps;
                if (name == "bodie2019" || name.ends_with("full_turn")) && dt == 0.0 {
                    assert!(2 * took > steps, "{name} dt {dt}: {took} of {steps} steps");
                } else if dt == 0.0 || dt == 0.2 {
                    assert!(took > 0, "{name} dt {dt}: {took} of {steps} steps");
                }
            }
        }
    }

    /// The lean loop leaves a run's state as the general loop does, at every exit, on the
    /// vehicles of `lean_vehicles`: from the sweeps' point of
    /// random wrenches (hover to far outside the attainable set, without and
    /// with a wide rate limit), primal runs capped at 1, 2, 3, 5 and 40 steps, with the lean
    /// loop on and off, end with the same outcome and steps and the same point, modes,
    /// multipliers and gradients bit for bit (the fallbacks start from the multipliers: a
    /// capped lean run once left stale ones, which 2,000,000 calls exposed and this catches).
    #[test]
    fn a_lean_run_ends_in_the_general_runs_state() {
        let mut sym = uniform(0x5ca1e_u64);
        for (name, v) in lean_vehicles() {
            a_lean_run_ends_in_the_general_runs_state_on(name, &v, &mut sym);
        }
    }

    /// [`a_lean_run_ends_in_the_general_runs_state`] on one vehicle.
    fn a_lean_run_ends_in_the_general_runs_state_on(
        name: &str,
        v: &Vehicle,
        sym: &mut impl FnMut() -> f64,
    ) {
        let (calls, min_capped) = if name == "bodie2019" {
            (1500, 500)
        } else {
            (600, 100)
        };
        for dt in [0.0, 0.2] {
            let settings = AllocatorSettings {
                dt_s: dt,
                ..AllocatorSettings::default()
            };
            let mut rt = Realtime::new(v, &settings).unwrap();
            let out = rt.new_output();
            let mut capped = 0;
            for k in 0..calls {
                let w = wrench(v, [10.0, 40.0, 150.0, 1000.0][k % 4], &mut *sym);
                if !rt.problem.begin(&w, &out, &mut rt.y).unwrap() {
                    continue;
                }
                rt.primal.y.copy_from_slice(&rt.y);
                rt.problem.project_all(&mut rt.primal.y);
                rt.primal.sweep(&rt.problem, &w, START_SWEEPS);
                for cap in [1, 2, 3, 5, 40] {
                    let mut runs = [rt.primal.clone(), rt.primal.clone()];
                    runs[1].lean_on = false;
                    let blocks = Blocks {
                        g_blocks: &rt.g_blocks,
                        gram: &rt.gram,
                    };
                    let [a, b] = runs
                        .each_mut()
                        .map(|r| r.solve(&rt.problem, &w, rt.limits(cap), blocks));
                    assert_eq!(a, b, "{name} dt {dt} call {k} cap {cap}");
                    capped += usize::from(a.0 == PrimalOutcome::Capped);
                    let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    let [ra, rb] = &runs;
                    assert_eq!(
                        bits(&ra.y),
                        bits(&rb.y),
                        "{name} dt {dt} call {k} cap {cap}"
                    );
                    assert_eq!(ra.mode, rb.mode, "{name} dt {dt} call {k} cap {cap}");
                    assert_eq!(
                        bits(&ra.mu),
                        bits(&rb.mu),
                        "{name} dt {dt} call {k} cap {cap}"
                    );
                    let (ga, gb) = (ra.grad.as_flattened(), rb.grad.as_flattened());
                    assert_eq!(bits(ga), bits(gb), "{name} dt {dt} call {k} cap {cap}");
                }
            }
            // The small caps bind (the exit under test).
            assert!(capped > min_capped, "{name} dt {dt}: {capped} capped runs");
        }
    }

    /// The compiled counts of four and eight groups (fixed loop bounds) take the run-time
    /// count's steps to the bit: on the quadrotor and the eight-group vehicle, on random
    /// wrenches (hover to far outside the attainable set, without and with a wide rate
    /// limit), the sweeps end at the same point and, from there, the primal method and the
    /// interior point return the same outcome and steps and the same point, modes and
    /// multipliers, and the objective the same value and residual, at either count (the compiled
    /// counts' primal method runs its lean loop where it applies, the run-time count never:
    /// this compares the two loops as well). (Six groups' compiled primal method has its own
    /// Newton assembly, whose lean loop the tests above compare with its general loop.)
    #[test]
    fn the_compiled_group_counts_take_the_run_time_counts_steps() {
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let mut tried = 0;
        for (name, v) in vehicles() {
            if ![4, 8].contains(&v.arms.len()) {
                continue;
            }
            tried += 1;
            let mut sym = uniform(0xc0de_u64);
            for dt in [0.0, 0.2] {
                let settings = AllocatorSettings {
                    dt_s: dt,
                    ..AllocatorSettings::default()
                };
                let mut rt = Realtime::new(&v, &settings).unwrap();
                let out = rt.new_output();
                let mut steps = [0u32; 2];
                for k in 0..400 {
                    let at = format!("{name} dt {dt} call {k}");
                    let w = wrench(&v, [10.0, 40.0, 150.0, 1000.0][k % 4], &mut sym);
                    if !rt.problem.begin(&w, &out, &mut rt.y).unwrap() {
                        continue;
                    }
                    rt.primal.y.copy_from_slice(&rt.y);
                    rt.problem.project_all(&mut rt.primal.y);
                    let mut run_time = rt.primal.clone();
                    run_time.sweep_n::<0>(&rt.problem, &w, START_SWEEPS);
                    rt.primal.sweep(&rt.problem, &w, START_SWEEPS);
                    assert_eq!(bits(&rt.primal.y), bits(&run_time.y), "{at}");
                    let p = &rt.problem;
                    let (f, wr) = p.objective_and_residual(&rt.primal.y, &w);
                    let (f0, wr0) = p.objective_and_residual_n::<0>(&rt.primal.y, &w);
                    assert_eq!((f.to_bits(), bits(&wr)), (f0.to_bits(), bits(&wr0)), "{at}");
                    let blocks = Blocks {
                        g_blocks: &rt.g_blocks,
                        gram: &rt.gram,
                    };
                    let limits = rt.limits(rt.primal_iterations);
                    let mut runs = [rt.primal.clone(), rt.primal.clone()];
                    let a = runs[0].solve(p, &w, limits, blocks);
                    let b = runs[1].solve_n::<0>(p, &w, limits, blocks);
                    assert_eq!(a, b, "{at}");
                    steps[0] += a.1;
                    let [ra, rb] = &runs;
                    assert_eq!(bits(&ra.y), bits(&rb.y), "{at}");
                    assert_eq!(ra.mode, rb.mode, "{at}");
                    assert_eq!(bits(&ra.mu), bits(&rb.mu), "{at}");
                    let limits = Limits {
                        max_it: rt.interior_iterations,
                        tol_abs: rt.tol_abs,
                        tol_rel: rt.interior_tolerance,
                    };
                    let mut runs = [rt.interior.clone(), rt.interior.clone()];
                    let [a, b] = runs.each_mut().map(|r| {
                        r.start(p, &w, &rt.primal.y);
                        r
                    });
                    let ia = a.solve(p, &w, limits, blocks);
                    let ib = b.solve_n::<0>(p, &w, limits, blocks);
                    assert_eq!(ia, ib, "{at}");
                    steps[1] += ia.1;
                    assert_eq!(bits(&a.y), bits(&b.y), "{at}");
                    assert_eq!(bits(a.z.as_flattened()), bits(b.z.as_flattened()), "{at}");
                }
                // Both methods ran (the comparison is not of idle runs).
                assert!(
                    steps[0] > 400 && steps[1] > 2000,
                    "{name} dt {dt}: {steps:?}"
                );
            }
        }
        assert_eq!(tried, 2);
    }

    /// The work budget bounds every call: with a budget of 150 units on random wrenches far
    /// outside the attainable set (five geometries, with and without the rate limit), no call
    /// takes more steps than 150 units afford at the lightest step weight (10), every output
    /// stays feasible, the budget binds on some calls ([`Status::MaxIterations`]), and the
    /// calls it lets finish agree with the full budget's optimum.
    #[test]
    fn the_work_budget_bounds_every_call() {
        const BUDGET: u32 = 150;
        let lightest = [WRENCH_DUAL_WORK, PRIMAL_WORK, DUAL_WORK, INTERIOR_WORK]
            .map(|w| w.step)
            .into_iter()
            .min()
            .unwrap();
        // (The doc above names it.)
        assert_eq!(lightest, 10);
        let mut sym = uniform(0xb0d9e7_u64);
        for (name, v, dt, mut full) in allocators() {
            let settings = AllocatorSettings {
                dt_s: dt,
                work_budget: BUDGET,
                ..AllocatorSettings::default()
            };
            let mut small = Realtime::new(&v, &settings).unwrap();
            assert_eq!(small.work_budget(), BUDGET);
            let (mut out, mut out_full) = (small.new_output(), full.new_output());
            let (mut bound, mut most) = (0, 0);
            for k in 0..300 {
                let w = wrench(&v, [40.0, 150.0][k % 2], &mut sym);
                let tilts = small.problem().tilts_rad().to_vec();
                full.reset(&tilts).unwrap();
                let info = small.allocate(&w, &mut out);
                let info_full = full.allocate(&w, &mut out_full);
                most = most.max(info_full.iterations);
                // Each step weighs at least `lightest` units; a primal run may start with a
                // unit left.
                assert!(
                    lightest * info.iterations <= BUDGET + 2 * PRIMAL_WORK.run,
                    "{name} dt {dt} call {k}: {} steps",
                    info.iterations
                );
                assert!(small.problem().constraint_violation(&out.group_forces_n) <= 1e-9);
                match info.status {
                    Status::MaxIterations => bound += 1,
                    Status::Solved | Status::Saturated => {
                        let f = small.problem().objective(&out.group_forces_n, &w);
                        let f_full = full.problem().objective(&out_full.group_forces_n, &w);
                        assert!(
                            (f - f_full).abs() <= 1e-9 * f_full.abs() + 1e-18,
                            "{name} dt {dt} call {k}: {f} vs {f_full}"
                        );
                    }
                    s => panic!("{name} dt {dt} call {k}: {s:?}"),
                }
            }
            // Some calls need more than the small budget, and it stopped them.
            if lightest * most > BUDGET + 2 * PRIMAL_WORK.run {
                assert!(bound > 0, "{name} dt {dt}: the budget never bound");
            }
        }
    }

    /// The interior-point fallback alone, cold-started from the clipped pseudo-inverse (a worse
    /// start than the primal method's point it gets in a call) on every active call of random
    /// wrenches, with and without the rate limit on five geometries, certifies the tight gap
    /// within its cap, and its objective agrees with the primal method's certified optimum
    /// (two independent certificates of the same value).
    #[test]
    fn the_interior_point_certifies_from_a_cold_start() {
        let mut sym = uniform(0x1e57_u64);
        for (name, v, dt, mut rt) in allocators() {
            let mut out = rt.new_output();
            let mut active = 0;
            for k in 0..450 {
                let s = [10.0, 40.0, 150.0][k % 3];
                let w = wrench(&v, s, &mut sym);
                if rt.revision != rt.problem.revision {
                    rt.refresh();
                }
                if rt.problem.begin(&w, &out, &mut rt.y).unwrap() {
                    active += 1;
                    rt.y_try.copy_from_slice(&rt.y);
                    rt.problem.project_all(&mut rt.y_try);
                    rt.interior.start(&rt.problem, &w, &rt.y_try);
                    let blocks = Blocks {
                        g_blocks: &rt.g_blocks,
                        gram: &rt.gram,
                    };
                    let limits = Limits {
                        max_it: rt.interior_iterations,
                        tol_abs: 0.0,
                        tol_rel: 1e-9,
                    };
                    let (ok, it) = rt.interior.solve(&rt.problem, &w, limits, blocks);
                    // Measured, the most iterations per vehicle and dt: 14, 22, 18, 17,
                    // 18, 19, 17, 25, 18 and 24 (of the cap of 30).
                    assert!(
                        ok,
                        "{name} dt {dt} call {k}: not certified in {it} iterations"
                    );
                    let f_ipm = rt.problem.objective_solver(&rt.interior.y, &w);
                    // `begin` left `P w` in `y`, where the call's own path starts.
                    let (_, _, cert) = rt.solve_active(&w);
                    let f = rt.problem.objective_solver(&rt.y, &w);
                    assert_ne!(cert, Certificate::None, "{name} dt {dt} call {k}");
                    assert!(f_ipm - f <= 1e-9 * f_ipm + 1e-18, "{name}: {f_ipm} vs {f}");
                    // The call's certificate bounds its value: 1e-13 relative (1e-9 when
                    // its own fallback ended in the interior point).
                    let tol = if cert == Certificate::Barrier {
                        1e-9
                    } else {
                        1e-12
                    };
                    assert!(
                        f - f_ipm <= tol * f + 1e-18,
                        "{name}: {f} vs {f_ipm} {cert:?}"
                    );
                }
                // Advance the tilts as a call does.
                rt.allocate(&w, &mut out);
            }
            assert!(active > 100, "{name} dt {dt}: {active} active calls");
        }
    }

    /// The start's block coordinate descent (M0), on every active call of random wrenches on
    /// five geometries, with and without the rate limit: keeps every group in its set, never
    /// raises `F`, and saves the primal method Newton steps from the clipped pseudo-inverse.
    #[test]
    fn the_sweeps_keep_the_start_feasible_and_save_newton_steps() {
        let mut sym = uniform(0x5eeb_u64);
        for (name, v, dt, mut rt) in allocators() {
            let mut out = rt.new_output();
            let (mut with, mut without) = (0u32, 0u32);
            for k in 0..300 {
                let s = [40.0, 150.0][k % 2];
                let w = wrench(&v, s, &mut sym);
                if rt.problem.begin(&w, &out, &mut rt.y).unwrap() {
                    let limits = rt.limits(rt.primal_iterations);
                    let mut start = rt.y.clone();
                    rt.problem.project_all(&mut start);
                    let f0 = rt.problem.objective_solver(&start, &w);
                    rt.primal.y.copy_from_slice(&start);
                    let blocks = Blocks {
                        g_blocks: &rt.g_blocks,
                        gram: &rt.gram,
                    };
                    without += rt.primal.solve(&rt.problem, &w, limits, blocks).1;
                    rt.primal.y.copy_from_slice(&start);
                    rt.primal.sweep(&rt.problem, &w, START_SWEEPS);
                    let p = &rt.problem;
                    for i in 0..p.group_count() {
                        let yi = [rt.primal.y[2 * i], rt.primal.y[2 * i + 1]];
                        let d = p.set(i).distance(yi);
                        assert!(
                            d <= 1e-12 * p.set(i).r,
                            "{name} dt {dt} call {k}: {d} N out"
                        );
                    }
                    let f = rt.problem.objective_solver(&rt.primal.y, &w);
                    assert!(f <= f0, "{name} dt {dt} call {k}: F {f0} -> {f}");
                    with += rt.primal.solve(&rt.problem, &w, limits, blocks).1;
                }
                rt.allocate(&w, &mut out);
            }
            // Measured, steps without -> with per vehicle and dt: 1055 -> 636, 2353 -> 666,
            // 1476 -> 206, 1389 -> 214, 1741 -> 467, 1138 -> 100, 2749 -> 1605, 3319 ->
            // 645, 2360 -> 1151, 4105 -> 1092 (ratios 0.09 to 0.60).
            assert!(
                f64::from(with) <= 0.7 * f64::from(without),
                "{name} dt {dt}: Newton steps {without} without the sweeps, {with} with"
            );
        }
    }

    /// The wrench dual on the calls `realtime` gives it (the sweeps' point below the trigger:
    /// attainable wrenches that saturate some group, or nearly so), on five geometries with
    /// and without the rate limit: it certifies most within its cap, and its objective agrees
    /// with the primal method's certified optimum from the same start (the certificates (D3)
    /// and (M2) are independent).
    #[test]
    fn the_wrench_dual_certifies_attainable_saturating_calls() {
        let mut sym = uniform(0x0d0a_u64);
        let (mut triggered, mut attempted, mut certified) = (0, 0, 0);
        for (name, v, dt, mut rt) in allocators() {
            let mut out = rt.new_output();
            for k in 0..600 {
                let s = [10.0, 30.0, 60.0][k % 3];
                let w = wrench(&v, s, &mut sym);
                if rt.problem.begin(&w, &out, &mut rt.y).unwrap() {
                    let p = &rt.problem;
                    rt.primal.y.copy_from_slice(&rt.y);
                    p.project_all(&mut rt.primal.y);
                    rt.primal.sweep(p, &w, START_SWEEPS);
                    let f_start = p.objective_solver(&rt.primal.y, &w);
                    let scale: f64 = 0.5 * p.lambda * p.sets.iter().map(|s| s.r * s.r).sum::<f64>();
                    if f_start < WRENCH_DUAL_TRIGGER * scale {
                        triggered += 1;
                        let limits = rt.limits(WRENCH_DUAL_ITERATIONS);
                        let start = rt.primal.y.clone();
                        let (ok, it) = wrench_dual::solve(
                            p,
                            &rt.g_blocks,
                            &w,
                            wrench_dual::Start {
                                y: &start,
                                f: f_start,
                                after_crawl: false,
                            },
                            limits,
                            &mut rt.y,
                            &mut rt.y_try,
                        );
                        let f_dual = p.objective_solver(&rt.y, &w);
                        let blocks = Blocks {
                            g_blocks: &rt.g_blocks,
                            gram: &rt.gram,
                        };
                        let limits = Limits {
                            max_it: 200,
                            ..limits
                        };
                        let (outcome, _) = rt.primal.solve(p, &w, limits, blocks);
                        let f_primal = p.objective_solver(&rt.primal.y, &w);
                        // A start the modes do not determine is declined at once.
                        attempted += usize::from(ok || it > 0);
                        if ok {
                            certified += 1;
                            if outcome == PrimalOutcome::Certified {
                                assert!(
                                    (f_dual - f_primal).abs() <= 1e-12 * f_primal + 1e-18,
                                    "{name} dt {dt} call {k}: {f_dual} vs {f_primal}"
                                );
                            }
                        }
                    }
                }
                rt.allocate(&w, &mut out);
            }
        }
        // Measured, certified of attempted per vehicle and dt: 61 of 68, 85 of 102, none
        // attempted on the fixed-tilt hexarotor (its rays' ends are vertices), 37 of 41 and
        // none, 59 of 59, 34 of 38, 52 of 52, 59 of 59: 387 of 419, of 500 calls given to it
        // (396 with 20 backtracking halvings a step instead of 8).
        assert!(triggered >= attempted);
        assert!(
            attempted > 300,
            "only {attempted} calls for the wrench dual"
        );
        assert!(
            certified as f64 >= 0.9 * attempted as f64,
            "{certified} of {attempted} certified"
        );
    }
}
