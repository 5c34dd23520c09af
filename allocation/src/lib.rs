//! # omav-allocation
//!
//! Control allocation for tilt-rotor vehicles: a body wrench to rotor speeds and tilt angles,
//! for the vehicle of Bodie et al. (RSS 2019) and any other that [`omav_model::Vehicle`]
//! describes (any number of groups, tilt axes, tilt ranges, fixed-tilt groups).
//!
//! ## The reference problem
//! Group `i` thrusts `x_i = f_i [sin a_i, cos a_i]` (lateral, vertical, N); the wrench is linear,
//! `w = A x` (`A` is `6 x 2n`, [`omav_model::Vehicle::effectiveness_matrix`], independent of
//! the tilts). Every strategy is measured against
//!
//! ```text
//! minimize   F(x) = 1/2 (A x - w)^T W (A x - w) + 1/2 lambda |x|^2                     (R1)
//! subject to x_i in C_i = { |x_i| <= f_max_i } cut by the wedge of tilts allowed this step (R2)
//! ```
//!
//! `W = diag(allocation.wrench_weights)`, `lambda = allocation.regularization` (default
//! 1e-6, kept: its bias on an attainable wrench is about `lambda |x| / sigma_min(A)^2`, a few
//! micronewtons on the default vehicle, well inside the 1e-4 N the tests demand; a larger
//! value would condition the solvers better but bias the wrench). The wedge of
//! (R2) is the tilt interval `[tilt_min, tilt_max]` intersected, when `dt > 0`, with the rate
//! window `[a_prev - rate dt, a_prev + rate dt]`; it is convex when at most a half turn wide
//! (a ray for a group without a servo). A wider non-full interval is replaced by the half turn
//! inside it around the previous tilt (an inner approximation, documented in
//! [`problem`]); a full turn or more is no constraint. Then `a_i = atan2(lat, vert)` (made
//! continuous from the previous tilt), `f_i = |x_i|`, and each rotor's speed from
//! `f_i = sum_j k_j omega^2`.
//!
//! ## Strategies ([`Strategy`])
//! - [`Pinv`] (`pinv`): the paper's pseudo-inverse, then per-group clipping. Exact only while
//!   nothing saturates.
//! - `Clarabel` (`clarabel`, feature `clarabel`, default): (R1)-(R2) as an SOCP on the exact
//!   cones, data updated in place, tolerances 1e-10: the ground truth.
//! - `Osqp` (`osqp`, feature `osqp`, off by default): a QP on a polygonal inner approximation
//!   of each disc, warm-started.
//! - [`Realtime`] (`realtime`): our exact solver of (R1)-(R2); see below.
//!
//! ## The real-time solver: semismooth Newton on the 6-dimensional dual
//! The Fenchel dual of (R1)-(R2) has one variable per wrench component, whatever the number of
//! groups:
//!
//! ```text
//! minimize_u  phi(u) = u^T w + 1/2 u^T W^-1 u + sum_i h_i(-A_i^T u)                      (D1)
//! h_i(s) = max_{x in C_i} s.x - lambda/2 |x|^2,   grad h_i(s) = Proj_{C_i}(s / lambda)      (D2)
//! x(u)_i = Proj_{C_i}(-A_i^T u / lambda),  grad phi(u) = w + W^-1 u - A x(u)              (D3)
//! ```
//!
//! At the optimum `u* = W (A x* - w)` (the weighted wrench error) and `x* = x(u*)`.
//! Why this method:
//! - **Every iterate is feasible**: `x(u)` is a projection, so stopping early (iteration cap)
//!   still returns an admissible command, and the duality gap certifies its quality:
//!   `F(x(u)) + phi(u) = 1/2 g^T W g` with `g = grad phi(u)` (the inner maximization of (D2)
//!   is exact, so complementarity holds by construction). We stop when
//!   `1/2 g^T W g <= gap_tolerance_abs + gap_tolerance_rel F` (defaults 1e-30, 1e-20, reached
//!   by the quadratic convergence; a stall at the rounding level is accepted at 1e-12
//!   relative). The tests check the KKT conditions independently with
//!   [`ReferenceProblem::kkt_residual`] (relative residual <= 1e-6).
//! - **The Newton system is 6 x 6 for any vehicle**: the generalized Hessian is
//!   `W^-1 + (1/lambda) sum_i A_i J_i A_i^T` with `J_i` the 2 x 2 derivative of the projection
//!   (identity inside; `rho (I - e e^T)` on the arc; `d d^T` on an edge; zero at a vertex).
//!   It is positive definite (`>= W^-1`) always, so a group at zero force, a vertex or a
//!   failed group never makes it singular (the pitfall of Newton on cone multipliers).
//! - **Multipliers are bounded a priori**: `u = W (A x - w)` with `|x_i| <= f_max_i`.
//! - The projections onto disc-and-wedge sets are strongly semismooth, so the Newton steps
//!   converge quadratically near the solution; an Armijo line search on `phi` (strongly convex,
//!   with Lipschitz gradient) makes it globally convergent.
//! - **Fast path**: the unconstrained optimum `x = P w` (one precomputed `2n x 6` product) is
//!   checked first; when every group is inside its set it is the optimum (0 iterations).
//!   Otherwise Newton starts from the better of the previous step's dual and the dual of the
//!   unconstrained optimum, `u = W (A P w - w)`, whose `x(u)` is exactly the clipped
//!   pseudo-inverse: the exact path starts where `pinv` ends.
//!
//! **Fallback: a primal log-barrier method.** With many saturated groups the dual (D1) is
//! nearly non-smooth: each saturated group adds `f_max |A_i^T u|` whose curvature changes by
//! a factor of about `1 / lambda` across the kink `A_i^T u = 0`, and Newton steps cycle across
//! it (measured: on random unattainable wrenches about 60% of the active calls). When a line
//! search has to cut a step below 1/64, or after `max_iterations` (default 30), the solver
//! switches to path following on
//! `t F(y) - sum_i [log(f_max_i^2 - |y_i|^2) + sum_edges log(-n . y_i)]`, whose Newton systems
//! are again 6 x 6 by Woodbury (`(t W)^-1 + A D^-1 A^T`, `D` block-diagonal 2 x 2). It is a
//! self-concordant barrier of parameter `nu <= 3 n`, so path following has the classical
//! proven bound of `O(sqrt(nu) log(nu / (t0 eps)))` Newton steps; ours multiplies `t` by 20
//! per centering and is capped at 150 steps. It stops at a loose bound `nu / t <= 1e-5 F`,
//! then a dual Newton polish from `u = W (A y - w)` finishes on the boundary; if the polish
//! does not certify, the barrier goes on to `nu / t <= 1e-10 F` (a certified objective within
//! 1e-8 relative is accepted). [`AllocationInfo::certificate`] says which certificate holds.
//!
//! **Iteration bound and cost.** Every phase is capped (dual Newton 30, barrier 150 + 150,
//! polish 10 iterations; at most 31 trial points per line search), so the worst case is a
//! fixed, data-independent number of 6 x 6 factorizations. The dual phase's convergence
//! theory (Armijo on a strongly convex function with Lipschitz gradient and uniformly positive
//! definite generalized Hessians) gives only a linear rate whose constant is the condition
//! number of (D1), about 1e8: useless as a bound, which is why the barrier is there.
//!
//! **Honest weaknesses (measured by `omav bench`, see the README table).** The fast path is
//! one `2n x 6` product, `n` projections, `n` `atan2` and square roots (criterion: about
//! 0.15-0.3 us). Active calls that the dual Newton solves take a few 6 x 6 factorizations;
//! those that need the barrier (most calls on far-unattainable wrenches) take 20-60 us:
//! about 3 times faster than Clarabel, not the 50 times we aimed for. A better
//! globalization of the dual Newton, or an exact active-set method on the cone multipliers,
//! is the open work.
//!
//! ## Tilts, idle speed, priorities, faults
//! - Tilts are continuous: `a = a_prev + atan2(sin(a - a_prev), cos(a - a_prev))` never jumps
//!   by 2 pi; below [`problem::FORCE_EPSILON_N`] a group keeps its previous tilt. Limited
//!   servos stay within `[tilt_min, tilt_max]`, and with `dt > 0` consecutive tilts change by at
//!   most `rate dt` (clamped on output too, so rounding cannot break it).
//! - Idle: a running rotor never spins below `speed_min_rad_s`. The convex problem cannot hold
//!   `|x_i| >= f_idle` (an annulus is not convex), so a group whose optimal force is below its
//!   idle thrust (0.2 N on the default vehicle) spins at idle along its tilt; the reported
//!   `achieved_wrench` is what the rotors really make, and `unallocated_wrench` includes that
//!   small excess.
//! - Priorities: the wrench weights of the vehicle (default `[1, 1, 1, 100, 100, 100]`: a
//!   torque error of 0.1 N m costs as much as a force error of 1 N, so attitude is held first
//!   under saturation). [`PriorityMode::TorqueFirst`] multiplies the torque weights by
//!   `torque_priority_factor` (default 1e4): a near-lexicographic torque-then-force order.
//! - Faults: [`Allocator::set_group_failed`] and [`Allocator::set_rotor_failed`] reconfigure at
//!   run time without allocating memory (the unconstrained map is refactorized in place).
//!
//! ## Example
//! ```
//! use omav_allocation::{Allocator, AllocatorSettings, Realtime, Status};
//! use omav_model::Vehicle;
//!
//! let v = Vehicle::bodie2019();
//! let mut alloc = Realtime::new(&v, &AllocatorSettings::default()).unwrap();
//! let mut out = alloc.new_output();
//! let hover = [0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0];
//! let info = alloc.allocate(&hover, &mut out);
//! assert_eq!(info.status, Status::Solved);
//! assert!((info.achieved_wrench[2] - v.weight_n()).abs() < 1e-4);
//! assert!(out.tilt_angles_rad.iter().all(|a| a.abs() < 1e-9));
//! ```
//!
//! ## `no_std`
//! With `default-features = false` the crate builds without `std` (it needs `alloc`, for the
//! buffers sized at construction only). `clarabel` and `osqp` need `std`.

#![cfg_attr(not(any(test, feature = "std")), no_std)]
// Index loops mirror the matrix formulas over fixed 6-vectors; `!(x > 0.0)` deliberately
// treats NaN as failure.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "clarabel")]
mod clarabel_impl;
mod error;
mod fastmath;
pub mod linalg;
#[cfg(feature = "osqp")]
mod osqp_impl;
mod pinv;
mod primal;
pub mod problem;
mod realtime;

#[cfg(feature = "clarabel")]
pub use clarabel_impl::Clarabel;
pub use error::AllocError;
#[cfg(feature = "osqp")]
pub use osqp_impl::Osqp;
pub use pinv::Pinv;
pub use problem::ReferenceProblem;
pub use realtime::Realtime;

use alloc::vec::Vec;
use omav_model::Vehicle;
use serde::{Deserialize, Serialize};

/// Outcome of one allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// The optimum of the reference problem, and the wrench is reproduced.
    Solved,
    /// The optimum of the reference problem, but the wrench is not attainable: a part of it is
    /// left unallocated (beyond `saturation_tolerance`).
    Saturated,
    /// The solver hit its iteration cap; the output is feasible but not certified optimal.
    MaxIterations,
    /// The solver failed numerically; the output is the clipped pseudo-inverse (feasible).
    Numerical,
    /// The input was not finite or the output has the wrong size; the output is untouched.
    InvalidInput,
}

/// What one allocation did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllocationInfo {
    /// Outcome.
    pub status: Status,
    /// The wrench the commanded rotor speeds and tilts make, `[fx, fy, fz, tx, ty, tz]`,
    /// N and N m (idle speeds included).
    pub achieved_wrench: [f64; 6],
    /// Requested minus achieved wrench, N and N m.
    pub unallocated_wrench: [f64; 6],
    /// Solver iterations (0 on the fast path).
    pub iterations: u32,
    /// True when the unconstrained optimum violated some group's set this step (some
    /// constraint is active at the optimum).
    pub active: bool,
    /// Reference objective (R1) of the solution.
    pub objective: f64,
    /// What certifies the solution's optimality (set by `realtime`; `None` elsewhere).
    pub certificate: Certificate,
}

/// How a solution's optimality is certified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Certificate {
    /// The unconstrained optimum is feasible: exact.
    Unconstrained,
    /// The dual Newton iterate: duality gap `1/2 g^T W g` below the gap tolerance; the KKT
    /// conditions hold at the level of that gap.
    DualGap,
    /// The barrier fallback: objective within `nu / (t F)` (at most 1e-8 relative) of the
    /// optimum, but the point may be strictly inside active cones (KKT not tight).
    Barrier,
    /// No certificate from this strategy (or the iteration cap was hit).
    None,
}

impl AllocationInfo {
    /// The info of a rejected input.
    #[must_use]
    pub const fn invalid() -> Self {
        Self {
            status: Status::InvalidInput,
            achieved_wrench: [0.0; 6],
            unallocated_wrench: [0.0; 6],
            iterations: 0,
            active: false,
            objective: f64::NAN,
            certificate: Certificate::None,
        }
    }
}

/// The caller-owned output, sized once by [`Allocator::new_output`].
#[derive(Debug, Clone, PartialEq)]
pub struct AllocationOutput {
    /// Rotor speeds, rad/s, arm by arm, rotor by rotor.
    pub rotor_speeds_rad_s: Vec<f64>,
    /// Tilt angles, rad, one per group (continuous between steps).
    pub tilt_angles_rad: Vec<f64>,
    /// Group forces `x` of the solution, `[lat_0, vert_0, lat_1, ...]`, N.
    pub group_forces_n: Vec<f64>,
}

/// How saturation is shared between torque and force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PriorityMode {
    /// The vehicle's wrench weights as they are.
    #[default]
    Weighted,
    /// Torque weights multiplied by `torque_priority_factor`: torque first, then force.
    TorqueFirst,
}

/// Settings of every allocator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AllocatorSettings {
    /// Time between consecutive calls for the tilt-rate limit, s; 0 makes calls independent
    /// (no rate limit). The CLI defaults to the vehicle's control period.
    pub dt_s: f64,
    /// Saturation priority mode.
    pub priority: PriorityMode,
    /// Torque weight multiplier of [`PriorityMode::TorqueFirst`] (dimensionless, > 0).
    pub torque_priority_factor: f64,
    /// Wrench error (N or N m, any component) above which a solution is `Saturated`.
    pub saturation_tolerance: f64,
    /// `realtime`: cap on Newton iterations.
    pub max_iterations: u32,
    /// `realtime`: cap on backtracking steps per iteration.
    pub line_search_max: u32,
    /// `realtime`: stop when the duality gap is below `gap_tolerance_abs + rel * objective`
    /// (dimensionless).
    pub gap_tolerance_rel: f64,
    /// `realtime`: absolute part of the gap tolerance (units of the objective, N^2 weighted).
    pub gap_tolerance_abs: f64,
    /// `osqp`: sides of the polygon inscribed in each group's disc.
    pub polygon_sides: u32,
}

impl Default for AllocatorSettings {
    fn default() -> Self {
        Self {
            dt_s: 0.0,
            priority: PriorityMode::Weighted,
            torque_priority_factor: 1e4,
            saturation_tolerance: 1e-3,
            max_iterations: 10,
            line_search_max: 10,
            gap_tolerance_rel: 1e-13,
            gap_tolerance_abs: 1e-24,
            polygon_sides: 16,
        }
    }
}

/// One allocation strategy. Construction validates and preallocates; [`Allocator::allocate`]
/// never allocates on the heap (for `pinv` and `realtime`, proven by a test) and never panics.
pub trait Allocator: core::fmt::Debug {
    /// Builds the allocator for a vehicle.
    ///
    /// # Errors
    /// [`AllocError`] naming the bad vehicle field or setting.
    fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError>
    where
        Self: Sized;

    /// The strategy's name (`pinv`, `clarabel`, `osqp`, `realtime`).
    fn name(&self) -> &'static str;

    /// Allocates `wrench` (`[fx, fy, fz, tx, ty, tz]`, body frame, N and N m) into `out`.
    /// Consecutive calls are consecutive control steps `dt_s` apart. A non-finite wrench or a
    /// wrongly sized `out` gives [`Status::InvalidInput`] and leaves `out` and the state
    /// untouched.
    fn allocate(&mut self, wrench: &[f64; 6], out: &mut AllocationOutput) -> AllocationInfo;

    /// The reference problem (objective, constraint check, tilt state).
    fn problem(&self) -> &ReferenceProblem;

    /// Mutable access to the reference problem; strategies notice reconfiguration by its
    /// revision counter.
    fn problem_mut(&mut self) -> &mut ReferenceProblem;

    /// An output sized for this vehicle.
    fn new_output(&self) -> AllocationOutput {
        self.problem().new_output()
    }

    /// Marks a rotor group failed or repaired at run time (no memory is allocated).
    ///
    /// # Errors
    /// [`AllocError::GroupOutOfRange`], [`AllocError::RankDeficient`].
    fn set_group_failed(&mut self, group: usize, failed: bool) -> Result<(), AllocError> {
        self.problem_mut().set_group_failed(group, failed)
    }

    /// Marks one rotor failed or repaired at run time (no memory is allocated).
    ///
    /// # Errors
    /// [`AllocError::GroupOutOfRange`], [`AllocError::RotorOutOfRange`],
    /// [`AllocError::RankDeficient`].
    fn set_rotor_failed(
        &mut self,
        group: usize,
        rotor: usize,
        failed: bool,
    ) -> Result<(), AllocError> {
        self.problem_mut().set_rotor_failed(group, rotor, failed)
    }

    /// Sets the servo positions (previous tilts), rad.
    ///
    /// # Errors
    /// [`AllocError::LengthMismatch`], [`AllocError::TiltOutOfRange`].
    fn reset(&mut self, tilts_rad: &[f64]) -> Result<(), AllocError> {
        self.problem_mut().reset(tilts_rad)
    }
}

/// The strategies by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    /// [`Pinv`].
    Pinv,
    /// `Clarabel` (feature `clarabel`).
    Clarabel,
    /// `Osqp` (feature `osqp`).
    Osqp,
    /// [`Realtime`].
    Realtime,
}

impl Strategy {
    /// Every strategy, in report order.
    pub const ALL: [Strategy; 4] = [
        Strategy::Pinv,
        Strategy::Clarabel,
        Strategy::Osqp,
        Strategy::Realtime,
    ];

    /// The strategy's name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Strategy::Pinv => "pinv",
            Strategy::Clarabel => "clarabel",
            Strategy::Osqp => "osqp",
            Strategy::Realtime => "realtime",
        }
    }

    /// True when this build has the strategy (its cargo feature is on).
    #[must_use]
    pub const fn available(self) -> bool {
        match self {
            Strategy::Clarabel => cfg!(feature = "clarabel"),
            Strategy::Osqp => cfg!(feature = "osqp"),
            _ => true,
        }
    }

    /// The strategy of a name.
    ///
    /// # Errors
    /// [`AllocError::UnknownStrategy`].
    pub fn from_name(name: &str) -> Result<Self, AllocError> {
        Self::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| AllocError::UnknownStrategy { name: name.into() })
    }

    /// Builds the strategy's allocator.
    ///
    /// # Errors
    /// [`AllocError::FeatureDisabled`] when this build lacks it, or the strategy's own error.
    pub fn build(
        self,
        vehicle: &Vehicle,
        settings: &AllocatorSettings,
    ) -> Result<AnyAllocator, AllocError> {
        Ok(match self {
            Strategy::Pinv => AnyAllocator::Pinv(Pinv::new(vehicle, settings)?),
            Strategy::Realtime => AnyAllocator::Realtime(Realtime::new(vehicle, settings)?),
            #[cfg(feature = "clarabel")]
            Strategy::Clarabel => AnyAllocator::Clarabel(Clarabel::new(vehicle, settings)?),
            #[cfg(not(feature = "clarabel"))]
            Strategy::Clarabel => {
                return Err(AllocError::FeatureDisabled {
                    name: "clarabel",
                    feature: "clarabel",
                });
            }
            #[cfg(feature = "osqp")]
            Strategy::Osqp => AnyAllocator::Osqp(Osqp::new(vehicle, settings)?),
            #[cfg(not(feature = "osqp"))]
            Strategy::Osqp => {
                return Err(AllocError::FeatureDisabled {
                    name: "osqp",
                    feature: "osqp",
                });
            }
        })
    }
}

impl core::str::FromStr for Strategy {
    type Err = AllocError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s)
    }
}

impl core::fmt::Display for Strategy {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Any strategy behind one type, chosen at run time by [`Strategy::build`]; no boxing.
// Built once and kept in place: the size of the largest variant costs nothing per tick.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
#[non_exhaustive]
pub enum AnyAllocator {
    /// [`Pinv`].
    Pinv(Pinv),
    /// `Clarabel`.
    #[cfg(feature = "clarabel")]
    Clarabel(Clarabel),
    /// `Osqp`.
    #[cfg(feature = "osqp")]
    Osqp(Osqp),
    /// [`Realtime`].
    Realtime(Realtime),
}

macro_rules! each {
    ($s:expr, $a:ident => $e:expr) => {
        match $s {
            AnyAllocator::Pinv($a) => $e,
            #[cfg(feature = "clarabel")]
            AnyAllocator::Clarabel($a) => $e,
            #[cfg(feature = "osqp")]
            AnyAllocator::Osqp($a) => $e,
            AnyAllocator::Realtime($a) => $e,
        }
    };
}

impl Allocator for AnyAllocator {
    /// Builds the `realtime` strategy; use [`Strategy::build`] to choose.
    fn new(vehicle: &Vehicle, settings: &AllocatorSettings) -> Result<Self, AllocError> {
        Strategy::Realtime.build(vehicle, settings)
    }
    fn name(&self) -> &'static str {
        each!(self, a => a.name())
    }
    fn allocate(&mut self, wrench: &[f64; 6], out: &mut AllocationOutput) -> AllocationInfo {
        each!(self, a => a.allocate(wrench, out))
    }
    fn problem(&self) -> &ReferenceProblem {
        each!(self, a => a.problem())
    }
    fn problem_mut(&mut self) -> &mut ReferenceProblem {
        each!(self, a => a.problem_mut())
    }
}
