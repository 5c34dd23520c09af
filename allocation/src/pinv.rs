//! `pinv`: the paper's allocation, the precomputed (weighted, regularized) pseudo-inverse of
//! `A`, then each group's force clipped (projected) onto its feasible set.
//!
//! `y = Proj_C(P w)`, `P = A^T (A A^T + lambda W^-1)^-1` (with `lambda -> 0` this is the
//! `W`-weighted pseudo-inverse). One `2n x 6` product and `n` projections.
//!
//! **Weakness**: exact only while no constraint is active. Under saturation the clipped
//! forces no longer make the best attainable wrench: clipping one group does not let the
//! others take over its share, so torque can be lost even where the vehicle could hold it.

use crate::problem::ReferenceProblem;
use crate::{AllocError, AllocationInfo, AllocationOutput, Allocator, AllocatorSettings, Status};
use alloc::vec;
use alloc::vec::Vec;
use omav_model::Vehicle;

/// The pseudo-inverse-then-clip allocator (see the module docs).
#[derive(Debug, Clone)]
pub struct Pinv {
    problem: ReferenceProblem,
    y: Vec<f64>,
}

impl Allocator for Pinv {
    fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError> {
        let problem = ReferenceProblem::new(vehicle, settings)?;
        let n = problem.group_count();
        Ok(Self {
            problem,
            y: vec![0.0; 2 * n],
        })
    }

    fn name(&self) -> &'static str {
        "pinv"
    }

    fn allocate(&mut self, wrench: &[f64; 6], out: &mut AllocationOutput) -> AllocationInfo {
        let active = match self.problem.begin(wrench, out, &mut self.y) {
            Ok(active) => active,
            Err(info) => return info,
        };
        if !active {
            return self.problem.finish_unconstrained(wrench, &self.y, out);
        }
        self.problem.project_all(&mut self.y);
        self.problem
            .finish(wrench, &self.y, out, Status::Solved, 0, true)
    }

    fn problem(&self) -> &ReferenceProblem {
        &self.problem
    }

    fn problem_mut(&mut self) -> &mut ReferenceProblem {
        &mut self.problem
    }
}
