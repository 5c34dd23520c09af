//! `clarabel`: the reference problem as a second-order cone program, solved by Clarabel with
//! tolerances of 1e-10, data updated in place: the ground truth the other strategies are
//! measured against.
//!
//! Variables `y` (solver coordinates, see [`crate::problem`]); cost
//! `1/2 y^T (A^T W A + lambda I) y - (A^T W w)^T y`; per group the cone
//! `[f_max; y_i] in SOC(3)` (rows `[0; -I2]`, `b = [f_max, 0, 0]`), and, where the group has a
//! wedge, two rows `n_hi . y_i <= 0`, `n_lo . y_i <= 0` (non-negative cone), rewritten every
//! step (unused wedge rows become `0 <= 1`); a group without a servo has one row
//! `-t <= 0` (its other coordinate has no column, so the optimum has it at zero).
//!
//! A call whose solve does not reach those tolerances (Clarabel's `InsufficientProgress`, a
//! numerical error or its iteration cap) is solved again by a second solver holding the same
//! problem without Clarabel's equilibration, whose solution is taken when it solves (else the
//! first solve's result stands): on an eight-group vehicle with an offset servo range
//! (`tests/vehicles/octo_offset_range.toml`) a rate-limited call stopped at
//! `InsufficientProgress` after 169 iterations with equilibration and solved in 12 without
//! it, to `realtime`'s objective within 1e-11. A solve that meets only Clarabel's reduced
//! tolerances (`AlmostSolved`, a gap of 5e-5 relative to the objective above, which omits the
//! constant `w^T W w / 2` and so can dwarf the reference objective where the wrench is
//! attainable) is retried too: the retry's point is taken when it solves to the full
//! tolerances, or, both at reduced accuracy, when its projected point has the lower reference
//! objective. On a random vehicle's hover (`tests/vehicles/random_783.toml`) the first solve
//! stopped 29% above the optimum `realtime` certifies and the retry ends 1.5e-5 above it.
//!
//! **Weaknesses**: an interior-point method: 10-20 iterations of a sparse LDL factorization
//! per call, tens of microseconds, and it allocates once per solve (inside Clarabel). Its
//! stopping rule can leave active cones about 1e-3 N inside their limit, so an exact method
//! may beat its objective by about 1e-4 relative; and its gap tolerance is relative to the
//! shifted objective, so where the reference objective rests on the regularization an exact
//! method can beat it by far more (on 1,000 random vehicles, by up to 0.67 of Clarabel's
//! objective). The output is projected onto the sets to remove the last rounding-level
//! infeasibility. Carrying the objective's constant on a variable fixed at 1 would make the
//! tolerance relative to F itself (on `tests/vehicles/random_783.toml`'s hover: 4.2e-7 of the
//! certified optimum, against 1.5e-5; on the random vehicles at most 0.43), but it costs
//! Clarabel 13% more iterations on the bench's saturated calls (9.44 -> 10.64 a call), a
//! slower reference for every ratio measured against it; not done.

use crate::problem::ReferenceProblem;
use crate::{AllocError, AllocationInfo, AllocationOutput, Allocator, AllocatorSettings, Status};
use alloc::string::ToString;
use alloc::vec;
use alloc::vec::Vec;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use omav_model::Vehicle;

/// Constraint rows of one group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rows {
    Soc,
    SocWedge,
    SocRay,
}

/// The Clarabel allocator (see the module docs).
pub struct Clarabel {
    problem: ReferenceProblem,
    revision: u64,
    solver: DefaultSolver<f64>,
    /// The same problem without Clarabel's equilibration, solved only when the first solver
    /// does not reach its tolerances (see the module docs).
    retry: DefaultSolver<f64>,
    rows: Vec<Rows>,
    /// First constraint row of each group.
    row_start: Vec<usize>,
    /// Indices into `a_values` of a group's four wedge entries
    /// `[(hi, lat), (lo, lat), (hi, vert), (lo, vert)]`.
    wedge_idx: Vec<[usize; 4]>,
    p_values: Vec<f64>,
    q: Vec<f64>,
    a_values: Vec<f64>,
    b: Vec<f64>,
    y: Vec<f64>,
    /// The retry's point, projected, when both solves stop at reduced accuracy.
    y_retry: Vec<f64>,
}

impl core::fmt::Debug for Clarabel {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Clarabel")
            .field("groups", &self.problem.group_count())
            .field("rows", &self.rows)
            .finish_non_exhaustive()
    }
}

fn backend(e: impl ToString) -> AllocError {
    AllocError::Backend {
        backend: "clarabel",
        message: e.to_string(),
    }
}

impl Clarabel {
    /// Gives the retry solver this step's data (all of it: it runs seldom).
    fn retry_data(&mut self) -> Result<(), AllocError> {
        self.retry.update_P(&self.p_values).map_err(backend)?;
        self.retry.update_q(&self.q).map_err(backend)?;
        self.retry.update_b(&self.b).map_err(backend)?;
        self.retry.update_A(&self.a_values).map_err(backend)?;
        Ok(())
    }

    fn update_step(&mut self, w: &[f64; 6]) -> Result<(), AllocError> {
        let p = &self.problem;
        if self.revision != p.revision {
            p.hessian_upper_values(&mut self.p_values);
            self.solver.update_P(&self.p_values).map_err(backend)?;
            self.revision = p.revision;
        }
        p.linear_cost(w, &mut self.q);
        for i in 0..p.group_count() {
            let set = p.set(i);
            let base = self.row_start[i];
            // A failed group has no columns: keep its cone open, its optimum is zero.
            self.b[base] = if set.r > 0.0 { set.r } else { 1.0 };
            if self.rows[i] == Rows::SocWedge {
                let idx = self.wedge_idx[i];
                let (nh, nl, bb) = match set.edge_rows() {
                    Some((nh, nl)) => (nh, nl, 0.0),
                    None => ([0.0; 2], [0.0; 2], 1.0),
                };
                self.a_values[idx[0]] = nh[0];
                self.a_values[idx[1]] = nl[0];
                self.a_values[idx[2]] = nh[1];
                self.a_values[idx[3]] = nl[1];
                self.b[base + 3] = bb;
                self.b[base + 4] = bb;
            }
        }
        self.solver.update_q(&self.q).map_err(backend)?;
        self.solver.update_b(&self.b).map_err(backend)?;
        if self.rows.contains(&Rows::SocWedge) {
            self.solver.update_A(&self.a_values).map_err(backend)?;
        }
        Ok(())
    }

    /// Both solves stopped at reduced accuracy: whether the retry's point, projected onto the
    /// sets, has the lower reference objective than the first's (both finite).
    fn retry_is_better(&mut self, wrench: &[f64; 6]) -> bool {
        let (first, retry) = (&self.solver.solution.x, &self.retry.solution.x);
        if first.len() != self.y.len() || retry.len() != self.y_retry.len() {
            return false;
        }
        self.y.copy_from_slice(first);
        self.y_retry.copy_from_slice(retry);
        self.problem.project_all(&mut self.y);
        self.problem.project_all(&mut self.y_retry);
        let f_first = self.problem.objective_solver(&self.y, wrench);
        let f_retry = self.problem.objective_solver(&self.y_retry, wrench);
        f_retry < f_first || (f_retry.is_finite() && !f_first.is_finite())
    }
}

impl Allocator for Clarabel {
    fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError> {
        let mut problem = ReferenceProblem::new(vehicle, settings)?;
        problem.prepare_step();
        let n = problem.group_count();
        let m = 2 * n;
        let dt = settings.dt_s;
        let rows: Vec<Rows> = vehicle
            .arms
            .iter()
            .map(|a| {
                if a.is_fixed_tilt() {
                    Rows::SocRay
                } else if !a.is_unlimited_tilt()
                    || (dt > 0.0 && a.tilt_rate_max_rad_s * dt < core::f64::consts::PI)
                {
                    Rows::SocWedge
                } else {
                    Rows::Soc
                }
            })
            .collect();
        let mut row_start = Vec::with_capacity(n);
        let mut cones = Vec::new();
        let mut nrows = 0;
        for r in &rows {
            row_start.push(nrows);
            cones.push(SupportedConeT::SecondOrderConeT(3));
            nrows += 3;
            match r {
                Rows::Soc => {}
                Rows::SocWedge => {
                    cones.push(SupportedConeT::NonnegativeConeT(2));
                    nrows += 2;
                }
                Rows::SocRay => {
                    cones.push(SupportedConeT::NonnegativeConeT(1));
                    nrows += 1;
                }
            }
        }
        // A in CSC, column by column (each column touches its own group's rows only).
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut a_values = Vec::new();
        let mut wedge_idx = vec![[0usize; 4]; n];
        for i in 0..n {
            let base = row_start[i];
            for k in 0..2 {
                rowval.push(base + 1 + k);
                a_values.push(-1.0);
                match rows[i] {
                    Rows::Soc => {}
                    Rows::SocWedge => {
                        wedge_idx[i][2 * k] = a_values.len();
                        rowval.push(base + 3);
                        a_values.push(0.0);
                        wedge_idx[i][2 * k + 1] = a_values.len();
                        rowval.push(base + 4);
                        a_values.push(0.0);
                    }
                    Rows::SocRay => {
                        if k == 1 {
                            rowval.push(base + 3);
                            a_values.push(-1.0);
                        }
                    }
                }
                colptr.push(rowval.len());
            }
        }
        let a = CscMatrix::new(nrows, m, colptr, rowval, a_values.clone());
        // Dense upper triangle of P.
        let mut p_colptr = vec![0];
        let mut p_rowval = Vec::new();
        for j in 0..m {
            for i in 0..=j {
                p_rowval.push(i);
            }
            p_colptr.push(p_rowval.len());
        }
        let mut p_values = vec![0.0; p_rowval.len()];
        problem.hessian_upper_values(&mut p_values);
        let pm = CscMatrix::new(m, m, p_colptr, p_rowval, p_values.clone());
        let mut b = vec![0.0; nrows];
        for i in 0..n {
            b[row_start[i]] = 1.0;
            if rows[i] == Rows::SocWedge {
                b[row_start[i] + 3] = 1.0;
                b[row_start[i] + 4] = 1.0;
            }
        }
        let q = vec![0.0; m];
        let settings = |equilibrate: bool| {
            DefaultSettingsBuilder::default()
                .verbose(false)
                .presolve_enable(false)
                .input_sparse_dropzeros(false)
                .tol_gap_abs(1e-10)
                .tol_gap_rel(1e-10)
                .tol_feas(1e-10)
                .tol_ktratio(1e-8)
                .max_iter(200)
                .equilibrate_enable(equilibrate)
                .build()
                .map_err(backend)
        };
        let solver =
            DefaultSolver::new(&pm, &q, &a, &b, &cones, settings(true)?).map_err(backend)?;
        let retry =
            DefaultSolver::new(&pm, &q, &a, &b, &cones, settings(false)?).map_err(backend)?;
        Ok(Self {
            revision: problem.revision,
            problem,
            solver,
            retry,
            rows,
            row_start,
            wedge_idx,
            p_values,
            q,
            a_values,
            b,
            y: vec![0.0; m],
            y_retry: vec![0.0; m],
        })
    }

    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn allocate(&mut self, wrench: &[f64; 6], out: &mut AllocationOutput) -> AllocationInfo {
        let active = match self.problem.begin(wrench, out, &mut self.y) {
            Ok(active) => active,
            Err(info) => return info,
        };
        let status_of = |s: SolverStatus| match s {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Status::Solved,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => Status::MaxIterations,
            _ => Status::Numerical,
        };
        let mut status = match self.update_step(wrench) {
            Ok(()) => {
                self.solver.solve();
                status_of(self.solver.solution.status)
            }
            Err(_) => Status::Numerical,
        };
        let mut iterations = self.solver.solution.iterations;
        let mut used_retry = false;
        // Clarabel's `AlmostSolved` met only its reduced tolerances (5e-5 relative): retried too.
        let reduced = self.solver.solution.status == SolverStatus::AlmostSolved;
        if (status != Status::Solved || reduced) && self.retry_data().is_ok() {
            self.retry.solve();
            iterations += self.retry.solution.iterations;
            // Taken when it solves to the full tolerances, or solves where the first did not,
            // or, both at reduced accuracy, when its point (projected) has the lower
            // objective; otherwise the first solve's status and point stand (an iterate at its
            // cap is still the better start of the projection below).
            let retry = self.retry.solution.status;
            used_retry = match status_of(retry) {
                Status::Solved if retry == SolverStatus::Solved || status != Status::Solved => true,
                Status::Solved => self.retry_is_better(wrench),
                _ => false,
            };
            if used_retry {
                status = Status::Solved;
            }
        }
        if status != Status::Numerical {
            let x = if used_retry {
                &self.retry.solution.x
            } else {
                &self.solver.solution.x
            };
            self.y.copy_from_slice(x);
            if !self.y.iter().all(|v| v.is_finite()) {
                status = Status::Numerical;
            }
        }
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
