//! The wrench dual (see the crate docs, "the real-time solver"): a semi-smooth Newton method
//! on the Fenchel dual of (R1)-(R2) in the wrench variable `n`, six unknowns whatever the
//! number of groups. `realtime` runs it first on the calls whose wrench is attainable or
//! nearly so while some group saturates: there the optimum rests on `lambda`, the primal
//! method's quadratic region shrinks to almost nothing (its arcs' multipliers are of the order
//! of `lambda`), and the dual, whose scale is `n / lambda`, is well conditioned.
//!
//! With `q_i = -A_i^T n` and `y_i(n) = Proj_{C_i}(q_i / lambda)` (each group's maximizer of
//! `q_i . y - lambda |y|^2 / 2` over its set) the dual function to minimize is
//!
//! ```text
//! Phi(n) = w^T n + 1/2 n^T W^-1 n + sum_i (q_i . y_i(n) - lambda |y_i(n)|^2 / 2)          (D1)
//! grad Phi = w + W^-1 n - A y(n),  Hess Phi = W^-1 + sum_i A_i P_i A_i^T / lambda          (D2)
//! F(y(n)) - F* <= F(y(n)) + Phi(n) = 1/2 grad Phi^T W grad Phi                             (D3)
//! ```
//!
//! `Phi` is convex and continuously differentiable; `P_i` is the derivative of the projection
//! at `q_i / lambda` (the identity inside, `rho t t^T` on the arc, `d d^T` on an edge's line,
//! zero at a vertex). (D3) is weak duality with Fenchel-Young's equality at `y_i(n)`: exact
//! at every iterate, computed without cancellation, and `y(n)` is feasible by construction.

use crate::linalg::{Mat6, Vec6};
use crate::primal::{Limits, PMode, classify, columns_dot, edge_of};
use crate::problem::{Jacobian, ReferenceProblem};
use omav_model::math::sqrt;

/// Backtracking halvings per Newton step (a step that needs more ends the run: measured, 20
/// let the failing runs of calls farther from attainable cost more than they saved).
const LINE_SEARCH_MAX: u32 = 8;
/// Trials at a parabola's minimizer after the halvings failed, in a run after a primal crawl
/// (see [`Start::after_crawl`]).
const PARABOLIC_TRIES: u32 = 4;
/// The reduced gradient a certified point leaves, relative to the gradient's scale (as the
/// primal method's).
const KKT_REL: f64 = 1e-7;

/// The dual at one `n`.
#[derive(Debug, Clone, Copy)]
struct Eval {
    phi: f64,
    /// `grad Phi = w + W^-1 n - A y(n)`.
    grad: Vec6,
    /// `Hess Phi`, lower triangle.
    hess: Mat6,
}

/// Evaluates (D1)-(D2) at `n`, writing `y(n)` into `y`; `None` on a non-finite value.
fn evaluate(
    p: &ReferenceProblem,
    g_blocks: &[Mat6],
    w: &Vec6,
    n: &Vec6,
    y: &mut [f64],
) -> Option<Eval> {
    let inv_lambda = 1.0 / p.lambda;
    let mut hess = Mat6::zero();
    let mut phi = 0.0;
    for k in 0..6 {
        hess.m[k][k] = p.w_inv[k];
        phi += n[k] * (w[k] + 0.5 * p.w_inv[k] * n[k]);
    }
    let mut ay = [0.0; 6];
    for i in 0..p.group_count() {
        let (c0, c1) = (&p.cols[2 * i], &p.cols[2 * i + 1]);
        let a = columns_dot(c0, c1, n);
        let q = [-a[0], -a[1]];
        let (yi, jac) = p.set(i).project([q[0] * inv_lambda, q[1] * inv_lambda]);
        y[2 * i] = yi[0];
        y[2 * i + 1] = yi[1];
        phi += q[0] * yi[0] + q[1] * yi[1] - 0.5 * p.lambda * (yi[0] * yi[0] + yi[1] * yi[1]);
        for k in 0..6 {
            ay[k] += c0[k] * yi[0] + c1[k] * yi[1];
        }
        let mut rank_one = |d: [f64; 2], s: f64| {
            let mut col = [0.0; 6];
            for k in 0..6 {
                col[k] = c0[k] * d[0] + c1[k] * d[1];
            }
            hess.add_outer(&col, s);
        };
        match jac {
            Jacobian::Identity => hess.add_scaled(&g_blocks[i], inv_lambda),
            Jacobian::Arc { rho, e } => rank_one([-e[1], e[0]], rho * inv_lambda),
            Jacobian::Edge { d } => rank_one(d, inv_lambda),
            Jacobian::Zero => {}
        }
    }
    let mut grad = [0.0; 6];
    for k in 0..6 {
        grad[k] = w[k] + p.w_inv[k] * n[k] - ay[k];
    }
    (phi.is_finite() && grad.iter().all(|g| g.is_finite())).then_some(Eval { phi, grad, hess })
}

/// The gap (D3) from the dual's gradient.
#[inline]
fn gap(p: &ReferenceProblem, grad: &Vec6) -> f64 {
    let mut s = 0.0;
    for k in 0..6 {
        s += 0.5 * p.w[k] * grad[k] * grad[k];
    }
    s
}

/// A start from a feasible primal point `y`: the `n = lambda nu` whose `y(n)` reproduces the
/// point's free groups (`A_i^T nu = -y_i`), arc directions (`tau_i . A_i^T nu = 0`) and edge
/// positions (`d . A_i^T nu = -t_i`) best in least squares (the KKT conditions with the
/// point's modes), regularized by `lambda W^-1`. `None` when the modes give fewer than six
/// equations (a group at a vertex of its set gives none: measured on the rate-limited
/// quadrotor, such starts certified 5 calls of 56) or the 6 x 6 system does not factor.
fn start(p: &ReferenceProblem, y: &[f64]) -> Option<Vec6> {
    let mut m = Mat6::zero();
    for k in 0..6 {
        m.m[k][k] = p.lambda * p.w_inv[k];
    }
    let mut rhs = [0.0; 6];
    let mut equations = 0;
    for i in 0..p.group_count() {
        let set = p.set(i);
        let (c0, c1) = (&p.cols[2 * i], &p.cols[2 * i + 1]);
        let yi = [y[2 * i], y[2 * i + 1]];
        let mut line = |d: [f64; 2], target: f64, m: &mut Mat6| {
            let mut col = [0.0; 6];
            for k in 0..6 {
                col[k] = c0[k] * d[0] + c1[k] * d[1];
            }
            m.add_outer(&col, 1.0);
            for k in 0..6 {
                rhs[k] += col[k] * target;
            }
        };
        match classify(set, yi) {
            PMode::Free => {
                line([1.0, 0.0], -yi[0], &mut m);
                line([0.0, 1.0], -yi[1], &mut m);
                equations += 2;
            }
            PMode::Arc => {
                let inv = 1.0 / set.r;
                line([yi[1] * inv, -yi[0] * inv], 0.0, &mut m);
                equations += 1;
            }
            PMode::Line { hi } => {
                let (d, _) = edge_of(set, hi);
                line(d, -(d[0] * yi[0] + d[1] * yi[1]), &mut m);
                equations += 1;
            }
            PMode::Corner { .. } | PMode::Apex => {}
        }
    }
    if equations < 6 {
        return None;
    }
    let nu = m.cholesky()?.solve(&rhs);
    let mut n = [0.0; 6];
    for k in 0..6 {
        n[k] = p.lambda * nu[k];
    }
    Some(n)
}

/// Where a run of the wrench dual starts.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start<'a> {
    /// The primal point (feasible) whose `y(n)` the start `n` reproduces best.
    pub y: &'a [f64],
    /// Its objective `F`.
    pub f: f64,
    /// The run follows a primal crawl: a step whose halvings fail then tries the minimizer
    /// of the parabola through `Phi(0)`, `Phi'(0)` and the last rejected trial (up to
    /// `PARABOLIC_TRIES` times) before the run ends. Traced on call 852088 of `budget_misses`'
    /// seed 7: `Phi` curves along the step where the semi-smooth Hessian sees no curvature
    /// (about 0.84 there), and the eighth halving was still 3.5 times the minimizer. Not in
    /// the run before the primal method, where a failed search hands the call to the primal
    /// method early: with the trials there too (near the attainable set), 100,000 calls of
    /// the bench's smooth sequence took 4,673 more work units (268 changed, most now running
    /// the dual to its cap; a temporary driver summing `Realtime::work_used` over the bench's
    /// sequences, not shipped), and six interleaved `omav bench` runs read p99 on active
    /// calls x1.09 and p99.9 x1.13.
    pub after_crawl: bool,
}

/// Semi-smooth Newton on (D1) from `start`, at most `limits.max_it` steps, each backtracked
/// on `Phi` (a step that moves `Phi` at its rounding level only is taken when it halves the
/// gap). Writes the last `y(n)` into `y` (feasible); returns whether it is certified (gap
/// (D3) below the call's tolerance, [`ReferenceProblem::tolerance`], and the reduced gradient
/// below `KKT_REL` of its scale) and the steps taken.
pub(crate) fn solve(
    p: &ReferenceProblem,
    g_blocks: &[Mat6],
    w: &Vec6,
    start_at: Start<'_>,
    limits: Limits,
    y: &mut [f64],
    y_try: &mut [f64],
) -> (bool, u32) {
    let Start {
        y: y_start,
        f: f_start,
        after_crawl,
    } = start_at;
    let Some(mut n) = start(p, y_start) else {
        return (false, 0);
    };
    let Some(mut e) = evaluate(p, g_blocks, w, &n, y) else {
        return (false, 0);
    };
    let mut iterations = 0;
    // An upper bound on F*: the least objective of the feasible points seen (the start's, then
    // each y(n)).
    let mut f_upper = f_start;
    let trials = if after_crawl {
        LINE_SEARCH_MAX + PARABOLIC_TRIES
    } else {
        LINE_SEARCH_MAX
    };
    loop {
        let g = gap(p, &e.grad);
        let (f, wr) = p.objective_and_residual(y, w);
        f_upper = f_upper.min(f);
        if g <= p.tolerance(limits.tol_abs, limits.tol_rel, f, &wr, w)
            && kkt_tight(p, y, &wr, &e.grad)
        {
            return (true, iterations);
        }
        if iterations >= limits.max_it {
            return (false, iterations);
        }
        iterations += 1;
        let Some(chol) = e.hess.cholesky() else {
            return (false, iterations);
        };
        let step = chol.solve(&e.grad);
        let mut slope = 0.0;
        for k in 0..6 {
            slope -= e.grad[k] * step[k];
        }
        // Weak duality: Phi >= -F* >= -f_upper, so no step lowers Phi by more than
        // `Phi + f_upper`. A Newton step whose first-order decrease is far above that (its
        // Hessian nearly singular where groups sit at a vertex of their sets) starts its
        // search where the decrease fits (session 11, temporary counters on 2,000,000 random
        // calls: searches that failed in 8 halvings 2,674 -> 2,545; without it `budget_misses`
        // read 59 misses instead of 24 on six seeds).
        let room = e.phi + f_upper;
        let mut alpha = if room > 0.0 && -slope > 2.0 * room {
            2.0 * room / -slope
        } else {
            1.0
        };
        let mut accepted = false;
        // The last rejected trial's step and Phi.
        let mut rejected = None;
        for trial in 0..trials {
            if trial >= LINE_SEARCH_MAX {
                // The halvings failed (see `Start::after_crawl`): the minimizer of the
                // parabola through Phi(0), Phi'(0) and the last rejected trial, at least a
                // hundredth of that trial's step (taken: a trial whose evaluation fails ends
                // the search).
                let Some((a, phi)) = rejected.take() else {
                    break;
                };
                let c = (phi - e.phi - slope * a) / (a * a);
                let a_min: f64 = -slope / (2.0 * c);
                if !(c > 0.0 && a_min < a) {
                    break;
                }
                alpha = a_min.max(0.01 * a);
            }
            let mut nt = n;
            for k in 0..6 {
                nt[k] -= alpha * step[k];
            }
            if let Some(et) = evaluate(p, g_blocks, w, &nt, y_try) {
                let flat = (et.phi - e.phi).abs() <= 1e-15 * e.phi.abs();
                if et.phi <= e.phi + 1e-4 * alpha * slope || (flat && gap(p, &et.grad) < 0.5 * g) {
                    n = nt;
                    e = et;
                    y.copy_from_slice(y_try);
                    accepted = true;
                    break;
                }
                rejected = Some((alpha, et.phi));
            }
            alpha *= 0.5;
        }
        if !accepted {
            return (false, iterations);
        }
    }
}

/// True when the primal KKT residual at `y = y(n)` is below `KKT_REL` of the gradient's
/// scale. `W (A y - w) = n - W grad Phi`, so `-grad_i F` is a normal of `C_i` at `y_i` plus
/// `A_i^T W grad Phi`, and the residual (the tangent-cone part of `-grad F`) is at most
/// `|A_i^T W grad Phi|` per group.
fn kkt_tight(p: &ReferenceProblem, y: &[f64], wr: &Vec6, grad: &Vec6) -> bool {
    let mut wg = [0.0; 6];
    for k in 0..6 {
        wg[k] = p.w[k] * grad[k];
    }
    let (mut worst, mut scale) = (0.0_f64, 0.0_f64);
    for i in 0..p.group_count() {
        let (c0, c1) = (&p.cols[2 * i], &p.cols[2 * i + 1]);
        let r = columns_dot(c0, c1, &wg);
        let a = columns_dot(c0, c1, wr);
        let yi = [y[2 * i], y[2 * i + 1]];
        worst = worst.max(sqrt(r[0] * r[0] + r[1] * r[1]));
        scale = scale
            .max(p.lambda * sqrt(yi[0] * yi[0] + yi[1] * yi[1]) + sqrt(a[0] * a[0] + a[1] * a[1]));
    }
    worst <= KKT_REL * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AllocatorSettings;
    use crate::test_support::{g_blocks, uniform, vehicles, wrench};

    /// (D3) at arbitrary `n`, on five geometries with and without the rate limit (discs,
    /// wedges, rays): `F(y(n)) + Phi(n)`, the difference of the primal and dual values, is
    /// `1/2 grad Phi^T W grad Phi` up to rounding, so the gap the method certifies with is
    /// the weak-duality bound. `y(n)` is feasible.
    #[test]
    fn the_gap_is_the_primal_dual_difference() {
        let mut sym = uniform(0xd3);
        for (name, v) in vehicles() {
            for dt in [0.0, v.control_period_s()] {
                let settings = AllocatorSettings {
                    dt_s: dt,
                    ..AllocatorSettings::default()
                };
                let mut p = ReferenceProblem::new(&v, &settings).unwrap();
                let out = p.new_output();
                let mut y = alloc::vec![0.0; 2 * p.group_count()];
                let g_blocks = g_blocks(&p);
                for k in 0..200 {
                    let s = [10.0, 60.0, 150.0][k % 3];
                    let w = wrench(&v, s, &mut sym);
                    p.begin(&w, &out, &mut y).unwrap();
                    // Dual points at the scales of attainable (lambda nu) and far wrenches.
                    let scale = [p.lambda * 10.0, 1e-3, 10.0][k % 3];
                    let n = [
                        scale * sym(),
                        scale * sym(),
                        scale * sym(),
                        scale * sym(),
                        scale * sym(),
                        scale * sym(),
                    ];
                    let e = evaluate(&p, &g_blocks, &w, &n, &mut y).unwrap();
                    let f = p.objective_solver(&y, &w);
                    let lhs = f + e.phi;
                    let rhs = gap(&p, &e.grad);
                    let mag = f.abs() + e.phi.abs();
                    assert!(
                        (lhs - rhs).abs() <= 1e-12 * mag + 1e-300,
                        "{name} dt {dt} call {k}: F + Phi = {lhs}, (D3) = {rhs}"
                    );
                    for i in 0..p.group_count() {
                        let d = p.set(i).distance([y[2 * i], y[2 * i + 1]]);
                        assert!(d <= 1e-12 * p.set(i).r, "{name} call {k}: {d} N out");
                    }
                }
            }
        }
    }
}
