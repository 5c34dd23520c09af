//! `realtime`: the exact solver of the reference problem by a globalized semismooth Newton
//! method on its 6-dimensional dual (see the crate docs for the math and the reasons).
//!
//! Per call: the fast path `y = P w` and a membership check; when a set is violated, Newton
//! iterations on `u` (eqs. (D1)-(D3) of the crate docs), each a `2n x 6` product, `n`
//! projections, a 6 x 6 assembly and Cholesky solve, and an Armijo line search. Deterministic
//! (no randomness, no timing), allocation-free, `no_std`.
//!
//! **Weakness**: the work of an active call grows with how far the warm start is from the
//! solution: on independent random wrenches it needs several iterations where a smooth
//! trajectory needs one or two. The iteration cap bounds the time; if it is hit, the output is
//! feasible with a certified gap but flagged [`Status::MaxIterations`].

use crate::linalg::{Mat6, Vec6};
use crate::problem::{Jacobian, ReferenceProblem, SetKind};
use crate::{
    AllocError, AllocationInfo, AllocationOutput, Allocator, AllocatorSettings, Certificate, Status,
};
use alloc::vec;
use alloc::vec::Vec;
use omav_model::Vehicle;

/// Armijo sufficient-decrease constant.
const ARMIJO: f64 = 1e-4;
/// A step cut below this by the line search marks a stall of the dual Newton phase.
const STALL_STEP: f64 = 1.0 / 64.0;

/// The real-time allocator (see the module docs).
#[derive(Debug, Clone)]
pub struct Realtime {
    problem: ReferenceProblem,
    revision: u64,
    /// `(c_lat c_lat^T + c_vert c_vert^T) / lambda` per group (lower triangles).
    g_blocks: Vec<Mat6>,
    y: Vec<f64>,
    y_try: Vec<f64>,
    jac: Vec<Jacobian>,
    jac_try: Vec<Jacobian>,
    u: Vec6,
    have_u: bool,
    /// Barrier method buffers: point, gradient, direction, 2 x 2 inverse blocks.
    yb: Vec<f64>,
    grad: Vec<f64>,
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

/// The dual function and its certificate at one point.
#[derive(Debug, Clone, Copy)]
struct Eval {
    phi: f64,
    primal: f64,
    gap: f64,
    g: Vec6,
}

fn evaluate(p: &ReferenceProblem, u: &Vec6, w: &Vec6, y: &mut [f64], jac: &mut [Jacobian]) -> Eval {
    let inv_l = 1.0 / p.lambda;
    let mut ay = [0.0; 6];
    let mut yy = 0.0;
    for (i, set) in p.sets.iter().enumerate() {
        let c0 = &p.cols[2 * i];
        let c1 = &p.cols[2 * i + 1];
        let mut s0 = 0.0;
        let mut s1 = 0.0;
        for k in 0..6 {
            s0 += c0[k] * u[k];
            s1 += c1[k] * u[k];
        }
        let (x, j) = set.project([-s0 * inv_l, -s1 * inv_l]);
        y[2 * i] = x[0];
        y[2 * i + 1] = x[1];
        jac[i] = j;
        for k in 0..6 {
            ay[k] += c0[k] * x[0] + c1[k] * x[1];
        }
        yy += x[0] * x[0] + x[1] * x[1];
    }
    let mut primal = 0.5 * p.lambda * yy;
    let mut phi = -0.5 * p.lambda * yy;
    let mut gap = 0.0;
    let mut g = [0.0; 6];
    for k in 0..6 {
        let r = ay[k] - w[k];
        primal += 0.5 * p.w[k] * r * r;
        phi += -u[k] * r + 0.5 * p.w_inv[k] * u[k] * u[k];
        g[k] = p.w_inv[k] * u[k] - r;
        gap += 0.5 * p.w[k] * g[k] * g[k];
    }
    Eval {
        phi,
        primal,
        gap,
        g,
    }
}

impl Realtime {
    fn refresh(&mut self) {
        let inv_l = 1.0 / self.problem.lambda;
        for (i, gb) in self.g_blocks.iter_mut().enumerate() {
            *gb = Mat6::zero();
            gb.add_outer(&self.problem.cols[2 * i], inv_l);
            gb.add_outer(&self.problem.cols[2 * i + 1], inv_l);
        }
        self.have_u = false;
        self.revision = self.problem.revision;
    }

    fn converged(&self, e: &Eval) -> bool {
        e.gap <= self.tol_abs + self.tol_rel * e.primal
    }

    /// The gap a stall at the rounding level may still accept: relative 1e-12 (absolute
    /// 1e-20), far inside the 1e-6 objective target.
    fn converged_loose(&self, e: &Eval) -> bool {
        e.gap <= 1e-20 + 1e-12 * e.primal
    }

    /// Semismooth Newton on the dual from `u` (with `e` its evaluation, `self.y` its
    /// primal), at most `max_it` iterations. With `give_up_on_stall`, returns early when a
    /// line search has to cut the step below 1/64 (the sign of a nearly non-smooth dual:
    /// many saturated groups). Returns (converged, iterations, numerical failure).
    fn dual_newton(
        &mut self,
        u: &mut Vec6,
        e: &mut Eval,
        w: &Vec6,
        max_it: u32,
        give_up_on_stall: bool,
    ) -> (bool, u32, bool) {
        let inv_l = 1.0 / self.problem.lambda;
        let mut iterations = 0;
        loop {
            if self.converged(e) {
                return (true, iterations, false);
            }
            if iterations >= max_it {
                return (false, iterations, false);
            }
            iterations += 1;
            let p = &self.problem;
            // Generalized Hessian W^-1 + (1/lambda) sum A_i J_i A_i^T.
            let mut h = Mat6::zero();
            for k in 0..6 {
                h.m[k][k] = p.w_inv[k];
            }
            for (i, j) in self.jac.iter().enumerate() {
                match *j {
                    Jacobian::Identity => h.add_scaled(&self.g_blocks[i], 1.0),
                    Jacobian::Arc { rho, e: d } => {
                        h.add_scaled(&self.g_blocks[i], rho);
                        let a = comb(&p.cols[2 * i], &p.cols[2 * i + 1], d);
                        h.add_outer(&a, -rho * inv_l);
                    }
                    Jacobian::Edge { d } => {
                        let b = comb(&p.cols[2 * i], &p.cols[2 * i + 1], d);
                        h.add_outer(&b, inv_l);
                    }
                    Jacobian::Zero => {}
                }
            }
            let Some(chol) = h.cholesky() else {
                return (false, iterations, true);
            };
            let mut step = chol.solve(&e.g);
            let mut slope = 0.0;
            for k in 0..6 {
                step[k] = -step[k];
                slope += e.g[k] * step[k];
            }
            if !(slope < 0.0) {
                // No descent left in floating point: accept a gap at the rounding level.
                return (self.converged_loose(e), iterations, !e.gap.is_finite());
            }
            let mut t: f64 = 1.0;
            let mut accepted = false;
            for _ in 0..=self.line_search_max {
                let mut ut = [0.0; 6];
                for k in 0..6 {
                    ut[k] = u[k] + t * step[k];
                }
                let et = evaluate(&self.problem, &ut, w, &mut self.y_try, &mut self.jac_try);
                if et.phi <= e.phi + ARMIJO * t * slope {
                    *u = ut;
                    *e = et;
                    core::mem::swap(&mut self.y, &mut self.y_try);
                    core::mem::swap(&mut self.jac, &mut self.jac_try);
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                return (self.converged_loose(e), iterations, false);
            }
            if give_up_on_stall && t < STALL_STEP {
                return (self.converged(e), iterations, false);
            }
        }
    }

    /// Exact path: dual Newton from the best warm start; if it stalls, the primal barrier
    /// method, then a dual Newton polish from the barrier's point. Leaves the solution in
    /// `self.y`; returns the status and the number of Newton iterations of all phases.
    fn solve_active(&mut self, w: &Vec6) -> (Status, u32, Certificate) {
        let p = &self.problem;
        // Dual of the unconstrained optimum (its x(u) is the clipped pseudo-inverse).
        let ay = p.wrench_of(&self.y);
        let mut u = [0.0; 6];
        for k in 0..6 {
            u[k] = p.w[k] * (ay[k] - w[k]);
        }
        let mut e = evaluate(p, &u, w, &mut self.y, &mut self.jac);
        if self.have_u {
            let prev = self.u;
            let e_prev = evaluate(p, &prev, w, &mut self.y_try, &mut self.jac_try);
            if e_prev.phi < e.phi {
                u = prev;
                e = e_prev;
                core::mem::swap(&mut self.y, &mut self.y_try);
                core::mem::swap(&mut self.jac, &mut self.jac_try);
            }
        }
        let (ok, mut iterations, bad) =
            self.dual_newton(&mut u, &mut e, w, self.max_iterations, true);
        if ok {
            self.u = u;
            self.have_u = true;
            return (Status::Solved, iterations, Certificate::DualGap);
        }
        let _ = bad;
        // Fallback with a proven iteration bound: the barrier method, to a loose gap first.
        let (_, b_it) = self.barrier(w, self.barrier_tolerance_loose, false);
        iterations += b_it;
        // Polish: from the barrier's dual estimate, Newton is in its quadratic region.
        let p = &self.problem;
        let ay = p.wrench_of(&self.yb);
        for k in 0..6 {
            u[k] = p.w[k] * (ay[k] - w[k]);
        }
        let mut e = evaluate(p, &u, w, &mut self.y, &mut self.jac);
        let (ok, pol_it, _) = self.dual_newton(&mut u, &mut e, w, self.polish_iterations, false);
        iterations += pol_it;
        self.u = u;
        self.have_u = true;
        if ok {
            return (Status::Solved, iterations, Certificate::DualGap);
        }
        // Rare: the polish did not certify; run the barrier to the tight gap.
        let (b_ok, b_it2) = self.barrier(w, self.barrier_tolerance, true);
        iterations += b_it2;
        // Keep the better of the barrier point and the last dual iterate (both feasible).
        let fb = self.problem.objective_solver(&self.yb, w);
        if fb < e.primal {
            self.y.copy_from_slice(&self.yb);
        }
        if b_ok {
            (Status::Solved, iterations, Certificate::Barrier)
        } else {
            (Status::MaxIterations, iterations, Certificate::None)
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
        // Strictly feasible start: shrink the clipped pseudo-inverse toward each set's centre.
        if !resume {
            p.unconstrained(w, &mut self.yb);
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
                self.yb[2 * i + j] = 0.8 * self.yb[2 * i + j] + 0.1 * s.r * c[j];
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
            (nu / f0.max(1e-12)).clamp(1e-3, 1e12)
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
            b -= libm::log(q);
            match s.kind {
                SetKind::Wedge => {
                    let qh = -(s.n_hi[0] * yi[0] + s.n_hi[1] * yi[1]);
                    let ql = -(s.n_lo[0] * yi[0] + s.n_lo[1] * yi[1]);
                    if !(qh > 0.0 && ql > 0.0) {
                        return f64::INFINITY;
                    }
                    b -= libm::log(qh) + libm::log(ql);
                }
                SetKind::Ray => {
                    let qr = s.c[0] * yi[0] + s.c[1] * yi[1];
                    if !(qr > 0.0) {
                        return f64::INFINITY;
                    }
                    b -= libm::log(qr);
                }
                _ => {}
            }
        }
        b
    }

    /// One Newton direction of the barrier problem at `self.yb` into `self.dir` (gradient in
    /// `self.grad`); returns the squared Newton decrement.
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
                self.grad[2 * i] = 0.0;
                self.grad[2 * i + 1] = 0.0;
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
            self.grad[2 * i] = g[0];
            self.grad[2 * i + 1] = g[1];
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
            let (g0, g1) = (self.grad[2 * i], self.grad[2 * i + 1]);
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
            dec2 -= self.grad[2 * i] * self.dir[2 * i] + self.grad[2 * i + 1] * self.dir[2 * i + 1];
        }
        if !dec2.is_finite() {
            return None;
        }
        Some(dec2)
    }
}

#[inline]
fn comb(c0: &Vec6, c1: &Vec6, d: [f64; 2]) -> Vec6 {
    let mut a = [0.0; 6];
    for k in 0..6 {
        a[k] = c0[k] * d[0] + c1[k] * d[1];
    }
    a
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
            y: vec![0.0; 2 * n],
            y_try: vec![0.0; 2 * n],
            jac: vec![Jacobian::Zero; n],
            jac_try: vec![Jacobian::Zero; n],
            u: [0.0; 6],
            have_u: false,
            yb: vec![0.0; 2 * n],
            grad: vec![0.0; 2 * n],
            dir: vec![0.0; 2 * n],
            dinv: vec![[0.0; 3]; n],
            max_iterations: settings.max_iterations,
            polish_iterations: 10,
            barrier_iterations: 150,
            barrier_tolerance: 1e-10,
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
            self.have_u = false;
            let mut info = self
                .problem
                .finish(wrench, &self.y, out, Status::Solved, 0, false);
            info.certificate = Certificate::Unconstrained;
            return info;
        }
        let (status, iterations, certificate) = self.solve_active(wrench);
        if status == Status::Numerical || !self.y.iter().all(|v| v.is_finite()) {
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
}
