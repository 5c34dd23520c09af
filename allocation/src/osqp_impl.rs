//! `osqp` (feature `osqp`): the reference problem with each group's disc replaced by the
//! regular polygon of `polygon_sides` sides inscribed in it (an inner approximation: every
//! point it returns is feasible for the true disc), solved by OSQP (ADMM), warm-started from
//! the previous step, data updated in place.
//!
//! Rows per group: `a_k . y_i <= f_max cos(pi / m)` for the `m` edge normals `a_k`; the wedge
//! rows `n_hi . y_i <= 0`, `n_lo . y_i <= 0` where the group has a wedge; `t >= 0` for a group
//! without a servo. Tolerances 1e-6 with polishing, a fixed `adaptive_rho_interval` so the
//! iteration counts repeat between runs.
//!
//! **Weaknesses**: the polygon loses up to `1 - cos(pi / m)` of each group's force (1.9% at
//! m = 16), so saturated wrenches are allocated slightly worse than on the exact cones (the
//! objective gap to Clarabel is positive there); ADMM needs many iterations on this
//! ill-conditioned problem (condition number about 1e7 with `lambda = 1e-6`) and hits its
//! 4000-iteration cap on some saturated wrenches (then `MaxIterations`, a feasible but poor
//! answer); it is not covered by the allocation-counting test.

use crate::problem::ReferenceProblem;
use crate::{AllocError, AllocationInfo, AllocationOutput, Allocator, AllocatorSettings, Status};
use alloc::borrow::Cow;
use alloc::string::ToString;
use alloc::vec;
use alloc::vec::Vec;
use omav_model::Vehicle;
use omav_model::math::sin_cos;
use osqp::{CscMatrix as OsqpCsc, Problem, Settings};

const INF: f64 = 1e30;

/// The OSQP allocator (see the module docs).
pub struct Osqp {
    problem: ReferenceProblem,
    revision: u64,
    solver: Problem,
    sides: usize,
    cos_half: f64,
    wedge: Vec<bool>,
    fixed: Vec<bool>,
    row_start: Vec<usize>,
    /// Indices into `a_values` of a group's wedge entries `[(hi, lat), (lo, lat), (hi, vert),
    /// (lo, vert)]`.
    wedge_idx: Vec<[usize; 4]>,
    a_indptr: Vec<usize>,
    a_indices: Vec<usize>,
    a_values: Vec<f64>,
    p_indptr: Vec<usize>,
    p_indices: Vec<usize>,
    p_values: Vec<f64>,
    nrows: usize,
    q: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
}

impl core::fmt::Debug for Osqp {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Osqp")
            .field("groups", &self.problem.group_count())
            .field("polygon_sides", &self.sides)
            .finish_non_exhaustive()
    }
}

impl Osqp {
    fn update_step(&mut self, w: &[f64; 6]) {
        let p = &self.problem;
        if self.revision != p.revision {
            p.hessian_upper_values(&mut self.p_values);
            let pm = OsqpCsc {
                nrows: self.y.len(),
                ncols: self.y.len(),
                indptr: Cow::Borrowed(&self.p_indptr),
                indices: Cow::Borrowed(&self.p_indices),
                data: Cow::Borrowed(&self.p_values),
            };
            self.solver.update_P(pm);
            self.revision = p.revision;
        }
        p.linear_cost(w, &mut self.q);
        for i in 0..p.group_count() {
            let set = p.set(i);
            let base = self.row_start[i];
            for k in 0..self.sides {
                self.u[base + k] = set.r * self.cos_half;
            }
            if self.wedge[i] {
                let idx = self.wedge_idx[i];
                let (nh, nl, ub) = match set.edge_rows() {
                    Some((nh, nl)) => (nh, nl, 0.0),
                    None => ([0.0; 2], [0.0; 2], INF),
                };
                self.a_values[idx[0]] = nh[0];
                self.a_values[idx[1]] = nl[0];
                self.a_values[idx[2]] = nh[1];
                self.a_values[idx[3]] = nl[1];
                self.u[base + self.sides] = ub;
                self.u[base + self.sides + 1] = ub;
            }
        }
        self.solver.update_lin_cost(&self.q);
        self.solver.update_bounds(&self.l, &self.u);
        if self.wedge.contains(&true) {
            let am = OsqpCsc {
                nrows: self.nrows,
                ncols: self.y.len(),
                indptr: Cow::Borrowed(&self.a_indptr),
                indices: Cow::Borrowed(&self.a_indices),
                data: Cow::Borrowed(&self.a_values),
            };
            self.solver.update_A(am);
        }
    }
}

impl Allocator for Osqp {
    fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError> {
        let mut problem = ReferenceProblem::new(vehicle, settings)?;
        problem.prepare_step();
        if settings.polygon_sides < 3 {
            return Err(AllocError::InvalidSetting {
                field: "polygon_sides",
                reason: "must be >= 3",
                value: f64::from(settings.polygon_sides),
            });
        }
        let sides = settings.polygon_sides as usize;
        let n = problem.group_count();
        let m = 2 * n;
        let dt = settings.dt_s;
        let fixed: Vec<bool> = vehicle.arms.iter().map(|a| a.is_fixed_tilt()).collect();
        let wedge: Vec<bool> = vehicle
            .arms
            .iter()
            .map(|a| {
                !a.is_fixed_tilt()
                    && (!a.is_unlimited_tilt()
                        || (dt > 0.0 && a.tilt_rate_max_rad_s * dt < core::f64::consts::PI))
            })
            .collect();
        let mut row_start = Vec::with_capacity(n);
        let mut nrows = 0;
        for i in 0..n {
            row_start.push(nrows);
            nrows += sides + if wedge[i] { 2 } else { 0 } + usize::from(fixed[i]);
        }
        let half = core::f64::consts::PI / sides as f64;
        let normals: Vec<[f64; 2]> = (0..sides)
            .map(|k| {
                let (s, c) = sin_cos((2 * k + 1) as f64 * half);
                [s, c]
            })
            .collect();
        let mut a_indptr = vec![0];
        let mut a_indices = Vec::new();
        let mut a_values = Vec::new();
        let mut wedge_idx = vec![[0usize; 4]; n];
        for i in 0..n {
            let base = row_start[i];
            for c in 0..2 {
                for (k, nk) in normals.iter().enumerate() {
                    a_indices.push(base + k);
                    a_values.push(nk[c]);
                }
                if wedge[i] {
                    wedge_idx[i][2 * c] = a_values.len();
                    a_indices.push(base + sides);
                    a_values.push(0.0);
                    wedge_idx[i][2 * c + 1] = a_values.len();
                    a_indices.push(base + sides + 1);
                    a_values.push(0.0);
                }
                if fixed[i] && c == 1 {
                    a_indices.push(base + sides);
                    a_values.push(1.0);
                }
                a_indptr.push(a_indices.len());
            }
        }
        let mut p_indptr = vec![0];
        let mut p_indices = Vec::new();
        for j in 0..m {
            for i in 0..=j {
                p_indices.push(i);
            }
            p_indptr.push(p_indices.len());
        }
        let mut p_values = vec![0.0; p_indices.len()];
        problem.hessian_upper_values(&mut p_values);
        let mut l = vec![-INF; nrows];
        let mut u = vec![INF; nrows];
        for i in 0..n {
            let base = row_start[i];
            for k in 0..sides {
                u[base + k] = problem.set(i).r * half.cos();
            }
            if fixed[i] {
                l[base + sides] = 0.0;
            }
        }
        let q = vec![0.0; m];
        let pm = OsqpCsc {
            nrows: m,
            ncols: m,
            indptr: Cow::Borrowed(&p_indptr),
            indices: Cow::Borrowed(&p_indices),
            data: Cow::Borrowed(&p_values),
        };
        let am = OsqpCsc {
            nrows,
            ncols: m,
            indptr: Cow::Borrowed(&a_indptr),
            indices: Cow::Borrowed(&a_indices),
            data: Cow::Borrowed(&a_values),
        };
        let os = Settings::default()
            .verbose(false)
            .eps_abs(1e-6)
            .eps_rel(1e-6)
            .polish(true)
            .max_iter(4000)
            .adaptive_rho_interval(Some(25))
            .warm_start(true);
        let solver = Problem::new(pm, &q, am, &l, &u, &os).map_err(|e| AllocError::Backend {
            backend: "osqp",
            message: e.to_string(),
        })?;
        Ok(Self {
            revision: problem.revision,
            problem,
            solver,
            sides,
            cos_half: half.cos(),
            wedge,
            fixed,
            row_start,
            wedge_idx,
            a_indptr,
            a_indices,
            a_values,
            p_indptr,
            p_indices,
            p_values,
            nrows,
            q,
            l,
            u,
            y: vec![0.0; m],
        })
    }

    fn name(&self) -> &'static str {
        "osqp"
    }

    fn allocate(&mut self, wrench: &[f64; 6], out: &mut AllocationOutput) -> AllocationInfo {
        let active = match self.problem.begin(wrench, out, &mut self.y) {
            Ok(active) => active,
            Err(info) => return info,
        };
        self.update_step(wrench);
        let (status, iterations) = {
            let result = self.solver.solve();
            let iterations = result.iter();
            let (status, x) = match &result {
                osqp::Status::Solved(s) => (Status::Solved, Some(s.x())),
                osqp::Status::SolvedInaccurate(s) | osqp::Status::MaxIterationsReached(s) => {
                    (Status::MaxIterations, Some(s.x()))
                }
                _ => (Status::Numerical, None),
            };
            match x {
                Some(x) if x.iter().all(|v| v.is_finite()) => {
                    self.y.copy_from_slice(x);
                    (status, iterations)
                }
                _ => (Status::Numerical, iterations),
            }
        };
        let _ = &self.fixed;
        if status == Status::Numerical {
            self.problem.unconstrained(wrench, &mut self.y);
        }
        self.problem.project_all(&mut self.y);
        self.problem
            .finish(wrench, &self.y, out, status, iterations, active)
    }

    fn problem(&self) -> &ReferenceProblem {
        &self.problem
    }

    fn problem_mut(&mut self) -> &mut ReferenceProblem {
        &mut self.problem
    }
}
