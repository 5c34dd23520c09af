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
//! ## The real-time solver: a primal active set with Newton steps on the arcs
//! **Fast path.** The unconstrained optimum `y = P w` (one precomputed `2n x 6` product,
//! `P = (A^T W A + lambda I)^-1 A^T W`) is checked first; when every group is inside its set it
//! is the optimum (0 iterations).
//!
//! **Primal method** (`primal.rs`). Every iterate is feasible. Each group has a mode: free
//! (`y_i` inside, 2 variables), on the arc (`|y_i| = f_max_i`, 1 variable: the arc length
//! `s` along the tangent `tau_i`), on a wedge edge's line (`y_i = t d_e`, 1 variable), at a
//! corner (arc and edge, 0) or at the apex (`y_i = 0`, 0). With `J` the basis of the
//! variables and `B = A J`, a Newton step on the problem restricted to the modes solves
//!
//! ```text
//! (B^T W B + lambda J^T J + diag(mu_arc)) dv = -J^T grad F,   mu_i = -(y_i . grad_i F) / r_i^2   (M1)
//! ```
//!
//! where `mu_i` is the arc's multiplier: the circle's curvature enters the Hessian exactly
//! through it (Newton on the arcs as a manifold, with the retraction
//! `y_i <- r_i (y_i + s tau_i) / |y_i + s tau_i|`); if it makes the system indefinite (a
//! wrong-sign multiplier far from the solution) it is clamped at 0. The step stops at the
//! first constraint it would cross (a free group reaching its disc or an edge, an arc reaching
//! an edge, a line reaching its ends), after first trying the whole step projected onto the
//! sets (it may settle several groups at once); groups whose step leaves their piece at once
//! all take their constraint in one step; an Armijo search on `F` keeps the method monotone.
//! When the restricted problem is solved (Newton decrement below the tolerance and reduced
//! gradient below 1e-8 of the gradient's scale, or nearly so), constraints whose multipliers
//! are negative (`mu_i`, or an edge's `nu = -n . grad_i F`) are released and the iteration
//! goes on; from a decrement of 1% of `F`, the steepest wrong-sign arc alone is released
//! early. The start is the better (in `F`) of the clipped pseudo-inverse `Proj(P w)` and the
//! previous step's solution, improved by up to four sweeps of block coordinate descent over
//! the groups (Gauss-Seidel: each group in turn against the others' current forces):
//!
//! ```text
//! y_i <- Proj_{C_i}(y_i - M_i^-1 grad_i F(y)),   M_i = A_i^T W A_i + lambda I            (M0)
//! ```
//!
//! kept only when it decreases `F` (quadratic in `y_i`, so the change `g . d + d^T M_i d / 2`
//! is exact; the Euclidean projection of the group's unconstrained minimizer is not always
//! its constrained one, since `M_i` is not a multiple of `I`). A sweep is 6 cheap 2 x 2
//! steps; it settles which groups saturate and turns their forces toward the optimum, so
//! Newton starts near its quadratic region: on the bench's saturated wrenches, 6.5 Newton
//! steps a call without the sweeps, 3.6 after four. The sweeps stop early when one moves
//! no group by more than 1e-3 of its radius (a warm start). The sweeps are a chain of
//! dependent steps; each group's unconstrained minimizer `y_i - M_i^-1 grad_i F` is kept
//! current and updated after every move (`M_i^-1 H_ij`, precomputed), so a step waits on
//! one multiply-add of the previous one. The system (M1) is formed from
//! the precomputed `H = A^T W A + lambda I` (`J` is the identity on a free group and one
//! unit vector on an arc or a line): as `J^T (H J)` from `H`'s rows for six groups, group
//! pair by group pair from its 2 x 2 blocks otherwise; it is factored at a compiled size per
//! variable count (`L D L^T`, each column expanded at a literal index so that its loops
//! unroll: [`linalg::ldl_padded`]). The loop runs at a compiled group count (fixed loop
//! bounds) for four, six and eight groups, at the run-time count for others. At those
//! counts, while every set is a disc or a wedge and every group free or on its arc (most
//! saturated calls of the paper's vehicle without the rate limit) and the variables are at
//! most 12, the loop runs as a lean copy (`Primal::lean` in `primal.rs`: every array on the
//! stack at a compiled variable count, the groups plus the free ones, without the general
//! loop's per-group buffers and bookkeeping) with the same arithmetic in the same order (its
//! Newton matrix assembled as the general loop's at that group count), so the same path to the
//! bit (tested against the general loop on four, six and eight groups; `budget_misses`'
//! 24,000,000 random calls take the same steps);
//! where the general loop's rarer machinery is needed (a KKT-tight point the certificate
//! does not prove, a wedge's edge within the step, a slow or crawling step, a failed line
//! search) it hands its point over, and the general loop goes on as if it had taken those
//! steps itself.
//! A step that decreases `F` by less than 0.1% while the reduced gradient stays above a tenth
//! of its scale is slow (a near-degenerate optimum, see the weaknesses): after one, full
//! steps get a second-order correction (the retraction's curvature moves the wrench at
//! second order; one more solve with the step's factor, `c = -H^-1 J^T A^T W e`, cancels
//! it), and after five in a row the run hands over to the wrench dual, then the fallbacks.
//!
//! **Certificate, needing no second solver.** With the multipliers of the final modes kept
//! where nonnegative, the Lagrangian `L` is a quadratic with Hessian `Q = H + M`
//! (`H = A^T W A + lambda I`, `M` the arc multipliers), so weak duality gives
//!
//! ```text
//! F(y) - F*  <=  F(y) - min L  =  1/2 v^T Q^-1 v  (+ rounding of the active constraints)   (M2)
//! v^T Q^-1 v = sum_i |v_i|^2 / Lambda_i - |L^-1 sum_i A_i v_i / Lambda_i|^2                 (M3)
//! ```
//!
//! with `v` the Lagrangian's gradient at `y` (the reduced gradient plus any part a
//! wrong-sign multiplier cannot absorb), `Lambda_i = lambda + mu_i` and `L L^T = S =
//! W^-1 + sum_i A_i A_i^T / Lambda_i` (Woodbury: one 6 x 6 Cholesky, whatever the number of
//! groups). The first sum of (M3) alone bounds it too (`Q >= diag(Lambda_i I)`), and at a
//! Newton step's point, where `v` is rounding noise, it often meets the tolerance already:
//! then the factor is skipped (39% of the certificates on the bench's saturated calls; 4% of
//! their instructions, the same path). The call is `Solved`/`Saturated` with
//! [`Certificate::DualGap`] when (M2) is below
//! `gap_tolerance_abs + gap_tolerance_rel F` (defaults 1e-24 and 1e-13: the rounding floor of
//! (M2) is about 1e-14 F). The tests check the KKT conditions independently with
//! [`ReferenceProblem::kkt_residual`] (relative residual <= 1e-6).
//!
//! **The wrench dual first, on attainable wrenches that saturate.** When `F` after the sweeps
//! is below `1e4 lambda sum_i r_i^2 / 2` (an attainable wrench or nearly so, with some group
//! at its limit: the optimum rests on `lambda`, see the weaknesses), a semi-smooth Newton
//! method on the Fenchel dual of (R1)-(R2) in the wrench variable `n` runs first
//! (`wrench_dual.rs`). With `q_i = -A_i^T n` and `y_i(n) = Proj_{C_i}(q_i / lambda)`:
//!
//! ```text
//! Phi(n) = w^T n + 1/2 n^T W^-1 n + sum_i (q_i . y_i(n) - lambda |y_i(n)|^2 / 2)          (D1)
//! grad Phi = w + W^-1 n - A y(n),  Hess Phi = W^-1 + sum_i A_i P_i A_i^T / lambda          (D2)
//! F(y(n)) - F* <= F(y(n)) + Phi(n) = 1/2 grad Phi^T W grad Phi                             (D3)
//! ```
//!
//! (`P_i` the projection's derivative: the identity inside, `rho t t^T` on the arc, `d d^T` on
//! an edge's line, zero at a vertex). Six unknowns whatever the number of groups, one 6 x 6
//! factorization a step, `y(n)` feasible by construction, and (D3), weak duality with
//! Fenchel-Young's equality, exact at every iterate and free of cancellation. Its natural
//! scale is `n / lambda`, so the `lambda`-sized multipliers that stall the primal method do
//! not trouble it; far outside the attainable set a free group's piece is `|q_i| <= lambda
//! r_i`, a sliver Newton keeps jumping across, which is why it is not the main method. It
//! starts from the `n` whose `y(n)` reproduces the sweeps' point best in least squares (its
//! free groups, arc directions and edge positions; declined when that gives fewer than six
//! equations), takes at most 8 steps, and certifies ([`Certificate::DualGap`]) when (D3) is
//! below the gap tolerance and the reduced gradient below 1e-7 of its scale; otherwise the
//! primal method starts from the better of its point and the sweeps'. On a call it did not
//! take first, it also runs when the primal method's stall rule fires (see below), from the
//! primal method's point, before the other fallbacks. On 20,000 random
//! wrenches like the bench's saturated ones it took 518 calls and certified 481 (93%) in 3.7
//! steps on average, where the primal method took 8.2 from the same start; on five geometries
//! with and without the rate limit, 387 of the 419 it attempted
//! (`the_wrench_dual_certifies_attainable_saturating_calls`).
//!
//! **Fallbacks.** When the primal method does not certify within its cap (4 n + 8 steps), an
//! active set on the edges around a projected Newton method on the dual of the disc
//! multipliers takes over from the primal's modes and multipliers (eqs. (M4): the dual of the
//! problem restricted to the modes, `d(mu) = min_y L(y, mu)`, is smooth and concave in
//! `mu >= 0`; its Newton system is `m x m` over the active discs; `max_iterations` steps,
//! default 10, each with at most `line_search_max` trial points; its result is polished by
//! up to 4 primal steps, [`Certificate::DualGap`] if they certify it by (M2), else
//! [`Certificate::ObjectiveBound`] on the dual's gap). If that fails too, a primal-dual
//! interior-point method on the problem as a cone program (each group's disc a second-order
//! cone `(r_i, y_i)`, each wedge edge or ray a linear one; Mehrotra's predictor-corrector with
//! Nesterov-Todd scaling; the constraints are linear in `y`, so only the complementarity is
//! linearized and the primal iterate stays feasible) from the primal's point moved 2% inward:
//! to a gap of 1e-5 of `F`, then a dual polish from its iterate and multipliers, and, if
//! that does not certify, on to 1e-9 ([`Certificate::Barrier`]); one cap of 30 iterations for
//! both runs. Its Newton system `A^T W A + lambda I + G^T W^-2 G` is block diagonal plus the
//! precomputed `A^T W A`, factored dense (12 x 12 for six groups) with one step of iterative
//! refinement: near the cones' boundaries the blocks span up to 1e20, and a 6 x 6 Woodbury
//! form lost the digits the dual residual needs. Its certificate is exact at every iterate:
//! with `mu_i = z_i0 / r_i` and the edge multipliers, the Lagrangian is a quadratic in `y`,
//! so `F(y) - F* <= sum_i mu_i (r_i^2 - |y_i|^2) / 2 + sum_e z_e s_e + 1/2 v^T Q^-1 v` (the
//! form of (M2)-(M3), `v` the Lagrangian's gradient). Past every cap the best feasible
//! point of all phases is returned as `MaxIterations`. [`Realtime::iteration_cap`] is the sum
//! of the caps (98 steps for six groups); every step is one 6 x 6, `k x k` (`k <= 2 n`) or
//! `2n x 2n` factorization.
//!
//! **The work budget.** The caps alone allow more work than a 1 kHz loop can spare (77 us at
//! each phase's measured cost, mostly the interior point's 30 iterations), and no call needs
//! all of them at once. So one call also has a work budget ([`Realtime::work_budget`]: 720
//! units for up to six groups, `150 n - 180` above), in units of a tenth of a primal step.
//! Every run and step of a phase is charged its weight ([`Realtime::work_weights`], its
//! cost relative to a primal step, rounded up over two machine kinds: 11 a wrench-dual step
//! and 32 its start, 10 a primal step, 17 a dual active-set step or mode round, 30 an
//! interior-point iteration), and a phase takes only the steps the work left affords. With
//! `c_p` phase `p`'s measured cost per step, `a_p` its fixed cost per run (`r_p` runs) and
//! `k_p` its cap on steps ([`Realtime::phase_cap`]),
//!
//! ```text
//! T_call <= T_start + sum_p r_p a_p
//!           + max { sum_p u_p c_p / weight_p : sum_p u_p <= B, 0 <= u_p <= k_p weight_p }  (B1)
//! ```
//!
//! whatever the data: the budget's `B` units bought at the costliest phases' price first, none past
//! a phase's cap (the wrench dual's two runs, before the primal method and after its crawl, share
//! its 8 steps and can spend 88 units on them). `omav bench` measures every term (each phase alone,
//! [`Realtime::run_phase`]): 41-43 us on the paper's vehicle on an AMD EPYC VM (sessions 11 to 13,
//! session 13 counting the wrench dual's second run; the weights of session 6, calibrated on
//! another machine kind, read 58-64 us there with every unit at the costliest phase's price).
//! The budget leaves a margin of 1.58 over the hardest call measured there (455 units of `omav
//! bench`'s 120,000 calls, reported as `max_work_used`; 499 before session 12 polished the
//! wrench dual's worse point, 596 before session 11 sent the primal method's crawls to the
//! wrench dual, 680 before the sweeps' arithmetic of session 9; 327 of the certified tests',
//! which assert a quarter in reserve); a call
//! that would need more returns its best feasible point as `MaxIterations` (none in the
//! bench, its `budget_capped_calls`, or the tests; `the_work_budget_bounds_every_call` shows
//! that a small budget binds and stays feasible). Rarer calls do need more. On 12,000,000
//! random calls of the agreement test's distribution (all directions, 5 to 1000 N, random
//! previous tilts, with and without the rate limit; `cargo run --release -p omav-sim
//! --example budget_misses -- 2000000 [budget] [vehicle.toml|-] [seed]`, six seeds), 4
//! used up to 713 units and ended uncertified (8 on a second six seeds, 101 to 606), 5 of
//! the 12 rate-limited (`dt` 50 ms): 1 of the 12 (rate-limited) more than 1e-6 above
//! Clarabel's objective (3.0e-3, of an objective of the regularization's scale; its wrench
//! error 0.27 N, as Clarabel's), the rest at or below it. Session 12's code left 11 and 12
//! (4 and 2 above 1e-6, at most 1.5e-2 and 7.2e-3), session 11's 23 and 25 (8 and 6, at
//! most 5.0e-2 and 1.7e-1), session 10's 145 on the first six seeds (the tests
//! `the_calls_session_10_left_uncertified_are_certified`, `..._session_11_...` and
//! `..._session_12_...` replay fourteen). Session 11 removed five causes: a primal run that
//! crawled to its cap skipped the wrench dual; the wrench dual's search failed on Newton
//! steps far longer than weak duality allows (it now starts inside that room, `Phi + F(best
//! point)`); the wrench dual's uncertified but better point was dropped (now polished by
//! primal steps); certificates asked for gaps below the objective's own rounding
//! ([`ReferenceProblem`]'s tolerance now adds `4 eps sum_k |W r|_k (|w_k| + sum_j |A_kj|
//! f_max_j)`, capped at `1e-9 F`); and the primal method stopped where its bound (M2) could
//! not certify (it now takes one more full step there). Session 12 two more: the primal
//! method's crawls (full Newton steps of 1/80 of the way, the arc multiplier's curvature far
//! above the restricted problem's) now get a forward search after two crawling steps in a
//! row (the full step doubled while `F` falls, up to 64 Newton steps, projected onto the
//! sets); and near the attainable set (`F` below `lambda sum_i r_i^2 / 2`) the wrench dual's
//! worse point is polished too (its groups often sit where the optimum's do while its `1 /
//! lambda` scale throws their forces off), the primal point kept unless the polish beats it.
//! Cost: 0.4% more instructions on the bench's saturated calls, whose paths they barely
//! change; in eight interleaved `omav bench` runs, p50 on active calls 2.52 -> 2.56 us and p99
//! 4.66 -> 4.79 us (with two evaluations saved elsewhere, eight more: median pair ratios 1.008
//! and 1.010), while the hardest bench call needs 455 units instead of 499. Session 13 two
//! more. First, the wrench dual's run after a primal crawl ended at a Newton step whose eight
//! halvings found no decrease (`Phi` curves along the step where the semi-smooth Hessian sees
//! none: traced, a curvature of about 0.84, and the eighth halving still 3.5 times the
//! minimizer); that run now tries the minimizer of the parabola through `Phi(0)`, `Phi'(0)`
//! and the last rejected trial, up to 4 times, before it ends: 23 -> 20 misses, 6 -> 2 above
//! 1e-6 (four certified, one left uncertified that was certified before, below Clarabel's
//! objective). It changes no path of the bench's smooth and aggressive sequences and 6 of
//! its 100,000 saturated calls (37 units more each: a temporary driver summing
//! `Realtime::work_used` per call over the bench's sequences, not shipped; `saturated_calls`
//! shows the saturated ones' iterations, 136,727 -> 136,732 on 40,000); callgrind,
//! `saturated_calls 10000`: 264.42M -> 264.46M instructions (264.41M with the second change
//! below). In the wrench dual's run before the primal method too,
//! 14 misses instead of 20, but that run's failed searches hand the call to the primal method
//! early, and with the trials its runs went on to the cap: p99 on the bench's active calls
//! x1.09, p99.9 x1.13 (six interleaved runs). Second, a call whose wrench dual ran first and
//! stopped short of its steps (its search failed from the sweeps' point) skipped it after
//! the primal method's crawl; it now runs again from the crawl's point with the steps left
//! (the runs share the cap of 8, so (B1) gains only the second run's fixed cost, about 1.1
//! us): 20 -> 12 misses, 2 -> 1 above 1e-6, one bench call changed (25 units more, the same
//! temporary driver). (`..._session_12_...` replays the five calls above 1e-6 the two
//! changes certified.) The
//! one left above 1e-6 (call 656235 of seed 202) crawls, and the wrench dual from the crawl's
//! point ends its 8 steps far off (`F` 73 against the crawl's 3.8e-4, its `1 / lambda` scale
//! throwing forces off before it converges); the others, at or below Clarabel's objective,
//! were not traced (in session 12's traces such calls were crawls whose wrench dual, from the
//! crawl's point, falls a step or two short of its quadratic region within its 8 steps; a cap
//! of 12 steps instead left 13 and 12 with the forward search alone, 11 and 11 with the
//! polish too, against 11 and 12 with 8: not kept, it would raise (B1); session 11's curvature scaling of crawls and parabolic backtracking
//! in the wrench dual each certified more calls than the code of then, at more cost to the
//! bench's tail; the backtracking again in session 12, on top of the changes above: 16
//! instead of 23 misses, but p99 on the bench's active calls x1.09 and p99.9 x1.04 in six
//! interleaved runs, and limited to calls near the attainable set, 22). A budget of 1,000 units
//! leaves 1 of the first 12,000,000 (below Clarabel's objective; the most used, 997; session 12's
//! code), but (B1) would then read about 57 us. On the eight-group vehicle, 1,000,000 calls on each
//! of eight seeds (11590119, 7, 11, 5, 6, 101, 202, 303): 2 misses, 1 above 1e-6 (session 12's code
//! 3 and 1; the most units one call used 886-1019 on the first four); on the quadrotor and the
//! fixed-tilt hexarotor none.
//!
//! **Why this method.** The dual methods we tried first converge slowly or cycle when many
//! groups saturate: the dual of the wrench (one variable per wrench component) is nearly
//! non-smooth with `lambda` small, and Newton on the disc multipliers alone has to travel six
//! decades of `mu` from a cold start. The primal method starts where the pseudo-inverse ends,
//! is feasible at every step (stopping early still returns an admissible command), and
//! reaches Newton's quadratic rate within a few steps on most unattainable wrenches (median 6
//! steps on random ones, 1-2 on a smooth trajectory from the previous step).
//!
//! **Honest weaknesses (measured by `omav bench`, see the README table).** Attainable
//! wrenches that saturate some groups (the solution then rests on the tiny `lambda`, and the
//! arcs' multipliers are of its order) leave the primal method's Newton a quadratic region of
//! almost no size. The wrench dual takes those whose point after the sweeps is close enough to
//! attainable; the others crawl (10 to 40 steps): the second-order correction cures most, the
//! stall rule sends the rest to the fallbacks, which are slower per step (on the test
//! vehicles about 1% of random calls on the eight-group one with the rate limit, a few in ten
//! thousand on the paper's vehicle). Cold starts on independent random wrenches far outside
//! the attainable set take four sweeps (a chain of dependent steps; with the pseudo-inverse and
//! the output, the start is 0.85-0.96 us, 1.04-1.09 us in quiet runs on an AMD EPYC VM) and
//! about 3.4 Newton steps at 0.38-0.40 us each (0.52-0.54 us there: `omav bench`'s phase
//! table), plus the certificate: above the 1.5 us target at p50. The Newton systems are
//! factored as `L D L^T` (no square root on the factor's chain of dependent columns). The
//! wrench dual is
//! not the main method
//! because far outside the attainable set a free group's piece of (D1) is a sliver
//! (`|q_i| <= lambda r_i`); a variant with the free groups' forces as unknowns beside `n`
//! certified 84% of those calls in about 3.4 steps, but
//! its failures and its cost per step made the bench slower (measured, not kept). The worst
//! case is bounded but not small: the hardest call found takes 37 steps in 24-25 us on the
//! AMD EPYC VM (`worst_case_us` of `omav bench`, session 11; 39 steps, 28-29 us before, about
//! 22 us on session 6's VM), and the bound (B1) is 41-43 us there, nearly twice that: the budget must cover a call that runs
//! every fallback, and the interior point's iterations (about 11k instructions each, 1.3-1.4
//! us; 1.7-1.8 us there) are the costliest. On the eight-group vehicle (16 x 16
//! interior-point systems) the bound is about 120 us (98-112 us there). The budget's size
//! and the phases' order were measured on the paper's vehicle and the test geometries: on
//! random vehicles (`tests/random_vehicles.rs`: odd tilt axes, offset servo ranges, wrench
//! weights over six decades) about 3e-4 of calls return [`Status::MaxIterations`] and some
//! end far above Clarabel's objective (the README gives the figures); they stay feasible.
//! Those misses are the budget's: with [`AllocatorSettings::work_budget`] at 3,000 units every
//! call certifies there but those at wrenches of 1e150 N, where `F` is about 1e300 and its
//! rounding (1e-16 of it) hides every decrease the wrench error can make, so no budget
//! certifies them (a test asserts both).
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
mod interior;
pub mod linalg;
#[cfg(feature = "osqp")]
mod osqp_impl;
mod pinv;
mod primal;
pub mod problem;
mod realtime;
#[cfg(test)]
mod test_support;
mod wrench_dual;

#[cfg(feature = "clarabel")]
pub use clarabel_impl::Clarabel;
pub use error::AllocError;
#[cfg(feature = "osqp")]
pub use osqp_impl::Osqp;
pub use pinv::Pinv;
pub use problem::ReferenceProblem;
pub use realtime::{Phase, Realtime};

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
    /// The primal method's Lagrangian bound (M2), or the wrench dual's gap (D3), below the gap
    /// tolerance, and the reduced gradient below 1e-7 of its scale: optimal in objective and
    /// KKT-tight.
    DualGap,
    /// The dual fallback's gap below the gap tolerance: the objective is certified, but where
    /// the optimum rests on the small `lambda` the KKT residual can stay well above the
    /// rounding level (a tiny objective is insensitive to those directions).
    ObjectiveBound,
    /// The interior-point fallback: the objective within 1e-9 relative of the optimum by its
    /// Lagrangian bound (exact, see the crate docs), but the point is strictly inside the
    /// active cones (KKT not tight).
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
    /// `realtime`: cap on the Newton steps of the dual fallback (the primal method has its own
    /// cap, `4 n + 8`).
    pub max_iterations: u32,
    /// `realtime`: cap on backtracking steps per iteration of the dual fallback.
    pub line_search_max: u32,
    /// `realtime`: a call is certified when its duality gap is below `gap_tolerance_abs +
    /// rel * objective` (dimensionless; the gap's rounding floor is about 1e-14).
    pub gap_tolerance_rel: f64,
    /// `realtime`: absolute part of the gap tolerance (units of the objective, N^2 weighted).
    pub gap_tolerance_abs: f64,
    /// `osqp`: sides of the polygon inscribed in each group's disc.
    pub polygon_sides: u32,
    /// `realtime`: one call's work budget, in work units (a tenth of a primal step's mean
    /// cost, see [`Realtime::work_budget`]); 0 (the default) for `max(720, 150 n - 180)` with
    /// `n` groups (about 42 us on the paper's vehicle). A smaller budget bounds a call's time
    /// tighter and returns [`Status::MaxIterations`] more often; a larger one certifies more
    /// hard calls of vehicles unlike the paper's (on 1,000 random vehicles, 3,000 units
    /// certify every call below wrenches of 1e150 N, `tests/random_vehicles.rs`), up to the
    /// bound the phases' caps set (`omav bench --work-budget N` reports both bounds).
    pub work_budget: u32,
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
            work_budget: 0,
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

impl AnyAllocator {
    /// The work units the last call used of `realtime`'s budget
    /// ([`Realtime::work_used`]); `None` for the other strategies, which have none.
    ///
    /// ```
    /// use omav_allocation::{Allocator, AllocatorSettings, Strategy};
    /// use omav_model::Vehicle;
    ///
    /// let (v, s) = (Vehicle::bodie2019(), AllocatorSettings::default());
    /// let far = [80.0, -60.0, 150.0, 6.0, -5.0, 3.0];
    /// let mut rt = Strategy::Realtime.build(&v, &s).unwrap();
    /// let mut out = rt.new_output();
    /// rt.allocate(&far, &mut out);
    /// assert!(rt.work_used().is_some_and(|u| u > 0 && u <= 720));
    /// let mut pinv = Strategy::Pinv.build(&v, &s).unwrap();
    /// pinv.allocate(&far, &mut out);
    /// assert_eq!(pinv.work_used(), None);
    /// ```
    #[must_use]
    pub fn work_used(&self) -> Option<u32> {
        match self {
            AnyAllocator::Realtime(r) => Some(r.work_used()),
            _ => None,
        }
    }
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
    fn set_group_failed(&mut self, group: usize, failed: bool) -> Result<(), AllocError> {
        each!(self, a => a.set_group_failed(group, failed))
    }
    fn set_rotor_failed(
        &mut self,
        group: usize,
        rotor: usize,
        failed: bool,
    ) -> Result<(), AllocError> {
        each!(self, a => a.set_rotor_failed(group, rotor, failed))
    }
    fn reset(&mut self, tilts_rad: &[f64]) -> Result<(), AllocError> {
        each!(self, a => a.reset(tilts_rad))
    }
}
