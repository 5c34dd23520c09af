//! The primal-dual interior-point fallback of `realtime` (see the crate docs, "the real-time
//! solver"): Mehrotra's predictor-corrector with Nesterov-Todd scaling on the reference
//! problem as a cone program in solver coordinates,
//!
//! ```text
//! minimize F(y)  subject to  s = h - G y in K:  s_i = (r_i, y_i) in the second-order cone
//! Q^3 for each group, and s_e = a_e . y_i >= 0 for each wedge edge (a = -n_e) or ray (a = c).
//! ```
//!
//! The constraints are linear in `y`, so the dual residual `r_d = grad F + G^T z` is linear in
//! `(y, z)` and only the complementarity `s o z = 0` (the cones' Jordan product) is
//! linearized. The primal iterate stays feasible: `s` is a function of `y`, strictly inside
//! its cones. One iteration, with the scaling `W` (`W z = W^-1 s = l`) of each cone,
//!
//! ```text
//! (A^T W A + lambda I + G^T W^-2 G) dy = -r_d - G^T W^-1 (l <> d_s),
//! dz = W^-2 G dy + W^-1 (l <> d_s),   ds = -G dy,
//! ```
//!
//! (`<>` the inverse of the Jordan product by `l`) twice per factorization: the affine step
//! `d_s = -l o l`, then the combined `d_s = -l o l + sigma mu e - (W^-1 ds_a) o (W dz_a)` with
//! Mehrotra's `sigma = (mu_aff / mu)^3`. `G^T W^-2 G` is 2 x 2 per group (the cone's block
//! `eta^-2 (I + 2 w w^T)` of the scaling point `w`, plus `(z_e / s_e) a_e a_e^T` per edge),
//! added to the precomputed `A^T W A + lambda I`, and the matrix is factored dense (at a
//! compiled size: 8 x 8 for up to four groups, 12 x 12 for six, 16 x 16 for eight) with one
//! step of iterative refinement per solve: near the cones' boundaries the blocks span up to
//! 1e20, and the 6 x 6
//! Woodbury form (cheaper) lost the digits the dual residual needs (measured: Newton residuals
//! of 1e-5 up to 1e5 relative on rate-limited calls, and runs that never certified). Steps go
//! 0.95 of the way to the cones' boundaries (0.99 made the complementarity oscillate for 45
//! iterations on a rate-limited quadrotor call).
//!
//! **Certificate.** With the disc multipliers `mu_i = z_i0 / r_i` and edge multipliers `z_e`
//! (all `>= 0`), the Lagrangian `L(y) = F(y) + sum_i mu_i / 2 (|y_i|^2 - r_i^2) - sum_e z_e
//! a_e . y_i` is a quadratic with Hessian `Q = A^T W A + diag((lambda + mu_i) I)`, so by weak
//! duality `F* >= min L = L(y) - 1/2 v^T Q^-1 v` (`v = grad L`): `F(y) - F* <= sum_i mu_i / 2
//! (r_i^2 - |y_i|^2) + sum_e z_e s_e + 1/2 v^T Q^-1 v`, exact at every iterate (`Q^-1` by
//! Woodbury, as in the primal method's bound).

use crate::linalg::{Mat6, Vec6, ldl_in_place, ldl_padded, ldl_padded_solve, ldl_solve_in_place};
use crate::primal::{Blocks, Limits, groups, half_inverse_form};
use crate::problem::{GroupSet, ReferenceProblem, SetKind};
use alloc::vec;
use alloc::vec::Vec;
use omav_model::math::sqrt;

/// Share of the step to the boundary an iteration takes.
const STEP_FRACTION: f64 = 0.95;

/// The linear constraints `a . y >= 0` of a set: their normals `a` and count.
fn linear_constraints(set: &GroupSet) -> ([[f64; 2]; 2], usize) {
    match set.kind {
        SetKind::Wedge => (
            [[-set.n_hi[0], -set.n_hi[1]], [-set.n_lo[0], -set.n_lo[1]]],
            2,
        ),
        SetKind::Ray => ([set.c, [0.0; 2]], 1),
        SetKind::Disc | SetKind::Zero => ([[0.0; 2]; 2], 0),
    }
}

#[inline]
fn dot2(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline]
fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `x^T J x` with `J = diag(1, -1, -1)`.
#[inline]
fn jnorm2(x: [f64; 3]) -> f64 {
    x[0] * x[0] - x[1] * x[1] - x[2] * x[2]
}

/// The Jordan product of the second-order cone, `(x . y, x0 y1 + y0 x1)`.
#[inline]
fn jordan(x: [f64; 3], y: [f64; 3]) -> [f64; 3] {
    [
        dot3(x, y),
        x[0] * y[1] + y[0] * x[1],
        x[0] * y[2] + y[0] * x[2],
    ]
}

/// The `u` with `l o u = d`, for `l` inside the cone.
#[inline]
fn jordan_solve(l: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    let u0 = (l[0] * d[0] - l[1] * d[1] - l[2] * d[2]) / jnorm2(l);
    [u0, (d[1] - u0 * l[1]) / l[0], (d[2] - u0 * l[2]) / l[0]]
}

/// The largest `alpha >= 0` with `x + alpha d` in the second-order cone, for `x` inside
/// (`inf` when the ray stays inside): the first positive root of `(x + alpha d)^T J (x +
/// alpha d)`, in the form without cancellation.
fn cone_step(x: [f64; 3], d: [f64; 3]) -> f64 {
    let a = jnorm2(d);
    let b = x[0] * d[0] - x[1] * d[1] - x[2] * d[2];
    let c = jnorm2(x);
    let disc = b * b - a * c;
    if a > 0.0 && (b >= 0.0 || disc < 0.0) {
        return f64::INFINITY;
    }
    let den = -b + sqrt(disc.max(0.0));
    if den > 0.0 { c / den } else { f64::INFINITY }
}

/// The smaller of `a` and `b` by one comparison (`f64::min`'s NaN rule costs several
/// instructions; a NaN `b` is ignored here, and the caller checks the final step).
#[inline]
fn lower(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// The largest `alpha >= 0` with `x + alpha dx >= 0` for `x > 0`.
#[inline]
fn linear_step(x: f64, dx: f64) -> f64 {
    if dx < 0.0 { -x / dx } else { f64::INFINITY }
}

/// The Nesterov-Todd scaling of one second-order cone at `(s, z)`, both inside: the point
/// `w` (`w^T J w = 1`) with `P(w) z / |z|_J = s / |s|_J` (`P(w) = 2 w w^T - J`), its square
/// root `v = (w + e) / sqrt(2 (w0 + 1))` (`v o v = w`), and `W = eta P(v)`, `eta = (|s|_J /
/// |z|_J)^(1/2)`, so that `W^2 z = s` and `l = W z = W^-1 s`.
#[derive(Debug, Clone, Copy, Default)]
struct ConeScaling {
    w: [f64; 3],
    v: [f64; 3],
    eta: f64,
    l: [f64; 3],
}

impl ConeScaling {
    fn new(s: [f64; 3], z: [f64; 3]) -> Option<Self> {
        let (ss, zz) = (jnorm2(s), jnorm2(z));
        if !(ss > 0.0 && zz > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
            return None;
        }
        let (ns, nz) = (sqrt(ss), sqrt(zz));
        let sb = [s[0] / ns, s[1] / ns, s[2] / ns];
        let zb = [z[0] / nz, z[1] / nz, z[2] / nz];
        let gamma = sqrt(0.5 * (1.0 + dot3(sb, zb)));
        let w = [
            (sb[0] + zb[0]) / (2.0 * gamma),
            (sb[1] - zb[1]) / (2.0 * gamma),
            (sb[2] - zb[2]) / (2.0 * gamma),
        ];
        let k = 1.0 / sqrt(2.0 * (w[0] + 1.0));
        let v = [(w[0] + 1.0) * k, w[1] * k, w[2] * k];
        let mut sc = Self {
            w,
            v,
            eta: sqrt(ns / nz),
            l: [0.0; 3],
        };
        sc.l = sc.apply(z);
        Some(sc)
    }

    /// `W x = eta (2 v (v . x) - J x)`.
    fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let v = self.v;
        let t = 2.0 * dot3(v, x);
        let e = self.eta;
        [
            e * (t * v[0] - x[0]),
            e * (t * v[1] + x[1]),
            e * (t * v[2] + x[2]),
        ]
    }

    /// `W^-1 x = (2 J v (J v . x) - J x) / eta`.
    fn apply_inv(&self, x: [f64; 3]) -> [f64; 3] {
        let v = [self.v[0], -self.v[1], -self.v[2]];
        let t = 2.0 * dot3(v, x);
        let e = 1.0 / self.eta;
        [
            e * (t * v[0] - x[0]),
            e * (t * v[1] + x[1]),
            e * (t * v[2] + x[2]),
        ]
    }
}

/// One group's cones: the second-order cone of its disc, then up to two linear ones.
#[derive(Debug, Clone, Copy, Default)]
struct GroupCones {
    /// The disc's scaling.
    cone: ConeScaling,
    /// The linear cones' `l_e = sqrt(s_e z_e)` and `W_e = sqrt(s_e / z_e)`.
    l_lin: [f64; 2],
    w_lin: [f64; 2],
}

/// A Newton matrix of compiled size `N`: `A^T W A + lambda I` padded with the identity, the
/// matrix of the current iteration (full) and its Cholesky factor.
#[derive(Debug, Clone)]
struct Dense<const N: usize> {
    h: [[f64; N]; N],
    mat: [[f64; N]; N],
    fac: [[f64; N]; N],
}

impl<const N: usize> Dense<N> {
    fn new() -> Self {
        Self {
            h: [[0.0; N]; N],
            mat: [[0.0; N]; N],
            fac: [[0.0; N]; N],
        }
    }

    fn set_hessian(&mut self, n: usize, gram: &[[f64; 4]]) {
        self.h = [[0.0; N]; N];
        for (r, row) in self.h.iter_mut().enumerate() {
            if r >= 2 * n {
                row[r] = 1.0;
                continue;
            }
            for c in 0..2 * n {
                let g = gram[(r / 2) * n + c / 2];
                row[c] = g[2 * (r % 2) + c % 2];
            }
        }
    }

    /// `mat = h + blockdiag(blocks)` and its factor; false when it is not positive definite.
    fn factor(&mut self, blocks: &[[f64; 3]]) -> bool {
        self.mat = self.h;
        for (i, d) in blocks.iter().enumerate() {
            self.mat[2 * i][2 * i] += d[0];
            self.mat[2 * i][2 * i + 1] += d[1];
            self.mat[2 * i + 1][2 * i] += d[1];
            self.mat[2 * i + 1][2 * i + 1] += d[2];
        }
        self.fac = self.mat;
        ldl_padded(&mut self.fac)
    }

    /// `x = mat^-1 b`, with one step of iterative refinement when `refine` (`b` and `x` of
    /// the unpadded size).
    fn solve(&self, b: &[f64], out: &mut [f64], refine: bool) {
        let m = b.len();
        let mut x = [0.0; N];
        x[..m].copy_from_slice(b);
        ldl_padded_solve(&self.fac, &mut x);
        if !refine {
            out.copy_from_slice(&x[..m]);
            return;
        }
        let mut r = [0.0; N];
        for i in 0..m {
            let mut h = 0.0;
            for c in 0..N {
                h += self.mat[i][c] * x[c];
            }
            r[i] = b[i] - h;
        }
        ldl_padded_solve(&self.fac, &mut r);
        for i in 0..m {
            out[i] = x[i] + r[i];
        }
    }
}

/// Buffers and state of the interior-point method, sized once.
#[derive(Debug, Clone)]
pub(crate) struct Interior {
    /// The iterate (solver coordinates, strictly inside the sets).
    pub(crate) y: Vec<f64>,
    /// Multipliers per group: the disc's cone (3), then the linear constraints'.
    pub(crate) z: Vec<[f64; 5]>,
    /// Each group's linear constraints (normals and count), for this call's sets.
    lin: Vec<([[f64; 2]; 2], usize)>,
    /// Gradient of `F` at `y`, and the dual residual `grad F + G^T z`.
    g: Vec<f64>,
    rd: Vec<f64>,
    scaling: Vec<GroupCones>,
    /// The Newton matrix `A^T W A + lambda I + G^T W^-2 G` (row-major, `2n x 2n`, lower
    /// triangle) and its Cholesky factor.
    mat: Vec<f64>,
    fac: Vec<f64>,
    /// For up to four, six or eight groups, a compiled size: `A^T W A + lambda I` padded with the
    /// identity (set once per configuration by [`Self::set_hessian`]), the Newton matrix (full)
    /// and its factor.
    d8: Dense<8>,
    d12: Dense<12>,
    d16: Dense<16>,
    /// The refinement's residual.
    res: Vec<f64>,
    /// The blocks of `G^T W^-2 G` (symmetric 2 x 2 as `[d00, d01, d11]`).
    blocks: Vec<[f64; 3]>,
    /// Right-hand side and step.
    b: Vec<f64>,
    dy: Vec<f64>,
    /// Multiplier step, and the affine step's scaled products `(W^-1 ds_a) o (W dz_a)`.
    dz: Vec<[f64; 5]>,
    corr: Vec<[f64; 5]>,
}

impl Interior {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            y: vec![0.0; 2 * n],
            z: vec![[0.0; 5]; n],
            lin: vec![([[0.0; 2]; 2], 0); n],
            g: vec![0.0; 2 * n],
            rd: vec![0.0; 2 * n],
            scaling: vec![GroupCones::default(); n],
            mat: vec![0.0; 4 * n * n],
            fac: vec![0.0; 4 * n * n],
            d8: Dense::new(),
            d12: Dense::new(),
            d16: Dense::new(),
            res: vec![0.0; 2 * n],
            blocks: vec![[0.0; 3]; n],
            b: vec![0.0; 2 * n],
            dy: vec![0.0; 2 * n],
            dz: vec![[0.0; 5]; n],
            corr: vec![[0.0; 5]; n],
        }
    }

    /// `A^T W A + lambda I` from its 2 x 2 blocks `gram[i n + j]`, padded with the identity to a
    /// compiled size (vehicles of up to eight groups; larger ones assemble from `gram` per
    /// iteration).
    pub(crate) fn set_hessian(&mut self, n: usize, gram: &[[f64; 4]]) {
        if 2 * n <= 8 {
            self.d8.set_hessian(n, gram);
        } else if 2 * n <= 12 {
            self.d12.set_hessian(n, gram);
        } else if 2 * n <= 16 {
            self.d16.set_hessian(n, gram);
        }
    }

    /// Starts from the feasible point `y0` moved 2% toward each set's centre (strictly inside),
    /// with the centred multipliers `z = mu0 s^-1` of a point 10% suboptimal (`m mu0 = 0.1 F`
    /// over the `m` cones).
    pub(crate) fn start(&mut self, p: &ReferenceProblem, w: &Vec6, y0: &[f64]) {
        let n = p.group_count();
        let mut m = 0usize;
        for i in 0..n {
            let s = p.set(i);
            let c = match s.kind {
                SetKind::Disc | SetKind::Zero => [0.0, 0.0],
                SetKind::Wedge | SetKind::Ray => s.c,
            };
            for j in 0..2 {
                self.y[2 * i + j] = 0.98 * y0[2 * i + j] + 0.01 * s.r * c[j];
            }
            match s.kind {
                // Solver coordinates: the ray is [0, 1] (fixed-tilt groups).
                SetKind::Ray => self.y[2 * i] = 0.0,
                SetKind::Zero => {
                    self.y[2 * i] = 0.0;
                    self.y[2 * i + 1] = 0.0;
                }
                _ => {}
            }
            self.lin[i] = linear_constraints(s);
            if s.kind != SetKind::Zero {
                m += 1 + self.lin[i].1;
            }
        }
        let f = p.objective_solver(&self.y, w);
        let mu0 = 0.1 * f.max(1e-12) / (m.max(1) as f64);
        for i in 0..n {
            let s = p.set(i);
            let yi = [self.y[2 * i], self.y[2 * i + 1]];
            self.z[i] = [0.0; 5];
            if s.kind == SetKind::Zero {
                continue;
            }
            // s^-1 = J s / (s^T J s) for s = (r, y).
            let ss = (s.r * s.r - dot2(yi, yi)).max(1e-300);
            self.z[i][0] = mu0 * s.r / ss;
            self.z[i][1] = -mu0 * yi[0] / ss;
            self.z[i][2] = -mu0 * yi[1] / ss;
            let (a, k) = self.lin[i];
            for e in 0..k {
                self.z[i][3 + e] = mu0 / dot2(a[e], yi).max(1e-300);
            }
        }
    }

    /// Runs from the current state until the bound on `F(y) - F*` is at most `tol_abs +
    /// tol_rel F(y)`, or `max_it` iterations. Returns (bound met, iterations); the state is kept,
    /// so a second call with a tighter tolerance resumes.
    pub(crate) fn solve(
        &mut self,
        p: &ReferenceProblem,
        w: &Vec6,
        limits: Limits,
        blocks: Blocks<'_>,
    ) -> (bool, u32) {
        // Four, six and eight groups at a compiled count: fixed loop bounds, no bounds
        // checks in the per-group loops (as the primal method's).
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
    ) -> (bool, u32) {
        let Limits {
            max_it: cap,
            tol_abs,
            tol_rel,
        } = limits;
        let Blocks { g_blocks, gram } = blocks;
        let n = groups::<NG>(p);
        let mut it = 0;
        loop {
            let (f, wr) = p.objective_and_residual(&self.y, w);
            self.residuals::<NG>(p, &wr);
            let (comp, m) = self.complementarity::<NG>(p);
            let tol = p.tolerance(tol_abs, tol_rel, f, &wr, w);
            if comp <= 0.5 * tol && self.gap_bound(p, g_blocks, tol) <= tol {
                return (true, it);
            }
            if it >= cap || m == 0 {
                return (false, it);
            }
            it += 1;
            let mu = comp / m as f64;
            if !self.factor::<NG>(p, gram) {
                return (false, it);
            }
            // Affine step: d_s = -l o l, so l <> d_s = -l.
            self.combined_rhs::<NG>(p, 0.0, false);
            self.solve_newton(p, false);
            let alpha_aff = self.multiplier_step::<NG>(p);
            let mu_aff = self.trial_complementarity::<NG>(p, alpha_aff) / m as f64;
            let ratio = (mu_aff / mu).clamp(0.0, 1.0);
            let sigma_mu = ratio * ratio * ratio * mu;
            self.corrections::<NG>(p);
            // Combined step: centring and Mehrotra's second-order correction.
            self.combined_rhs::<NG>(p, sigma_mu, true);
            self.solve_newton(p, true);
            let alpha = STEP_FRACTION * self.multiplier_step::<NG>(p);
            if !(alpha.is_finite() && alpha > 0.0) {
                return (false, it);
            }
            for (y, d) in self.y[..2 * n].iter_mut().zip(&self.dy[..2 * n]) {
                *y += alpha * d;
            }
            for (z, d) in self.z[..n].iter_mut().zip(&self.dz[..n]) {
                for j in 0..5 {
                    z[j] += alpha * d[j];
                }
            }
        }
    }

    /// The gradient of `F` and the dual residual at the iterate.
    fn residuals<const NG: usize>(&mut self, p: &ReferenceProblem, wr: &Vec6) {
        let n = groups::<NG>(p);
        // Slices of exact length: no bounds checks in the loop.
        let (cols, y, z, lin) = (
            &p.cols[..2 * n],
            &self.y[..2 * n],
            &self.z[..n],
            &self.lin[..n],
        );
        let (gv, rdv) = (&mut self.g[..2 * n], &mut self.rd[..2 * n]);
        for i in 0..n {
            let (c0, c1) = (&cols[2 * i], &cols[2 * i + 1]);
            let mut g = [p.lambda * y[2 * i], p.lambda * y[2 * i + 1]];
            for k in 0..6 {
                g[0] += c0[k] * wr[k];
                g[1] += c1[k] * wr[k];
            }
            gv[2 * i] = g[0];
            gv[2 * i + 1] = g[1];
            // G^T z: the cone's rows of G are (0, -I), an edge's -a^T.
            let zi = z[i];
            let mut rd = [g[0] - zi[1], g[1] - zi[2]];
            let (a, k) = lin[i];
            for e in 0..k.min(2) {
                rd[0] -= zi[3 + e] * a[e][0];
                rd[1] -= zi[3 + e] * a[e][1];
            }
            rdv[2 * i] = rd[0];
            rdv[2 * i + 1] = rd[1];
        }
    }

    /// `s^T z` at the iterate and the number of cones.
    fn complementarity<const NG: usize>(&self, p: &ReferenceProblem) -> (f64, usize) {
        let n = groups::<NG>(p);
        let (sets, y, z, lin) = (&p.sets[..n], &self.y[..2 * n], &self.z[..n], &self.lin[..n]);
        let mut comp = 0.0;
        let mut m = 0;
        for i in 0..n {
            let s = &sets[i];
            if s.kind == SetKind::Zero {
                continue;
            }
            let yi = [y[2 * i], y[2 * i + 1]];
            let zi = z[i];
            comp += s.r * zi[0] + yi[0] * zi[1] + yi[1] * zi[2];
            let (a, k) = lin[i];
            let k = k.min(2);
            for e in 0..k {
                comp += zi[3 + e] * dot2(a[e], yi);
            }
            m += 1 + k;
        }
        (comp, m)
    }

    /// The scalings, the Newton matrix `A^T W A + lambda I + G^T W^-2 G` (from the Gram blocks
    /// `gram` of `A^T W A + lambda I` and the 2 x 2 blocks of `G^T W^-2 G`) and its Cholesky
    /// factor: a dense factor, because near the cones' boundaries the blocks span up to 1e20
    /// and a Woodbury form of the solve (6 x 6, cheaper) loses the digits the dual residual
    /// needs (measured: Newton residuals of 1e-5 to 1e5 relative on rate-limited calls). False
    /// when a point left its cone's interior (rounding at the boundary) or the factor fails.
    fn factor<const NG: usize>(&mut self, p: &ReferenceProblem, gram: &[[f64; 4]]) -> bool {
        let n = groups::<NG>(p);
        let m = 2 * n;
        for i in 0..n {
            let s = p.set(i);
            let yi = [self.y[2 * i], self.y[2 * i + 1]];
            let zi = self.z[i];
            let mut d = [0.0; 3];
            if s.kind != SetKind::Zero {
                let Some(sc) = ConeScaling::new([s.r, yi[0], yi[1]], [zi[0], zi[1], zi[2]]) else {
                    return false;
                };
                // W^-2 = P(J w) / eta^2: its block is (I + 2 w_12 w_12^T) / eta^2.
                let e = 1.0 / (sc.eta * sc.eta);
                let (w1, w2) = (sc.w[1], sc.w[2]);
                d = [
                    e * (1.0 + 2.0 * w1 * w1),
                    2.0 * e * w1 * w2,
                    e * (1.0 + 2.0 * w2 * w2),
                ];
                let (a, k) = self.lin[i];
                let mut g = GroupCones {
                    cone: sc,
                    ..GroupCones::default()
                };
                for j in 0..k {
                    let (se, ze) = (dot2(a[j], yi), zi[3 + j]);
                    if !(se > 0.0 && ze > 0.0) {
                        return false;
                    }
                    g.l_lin[j] = sqrt(se * ze);
                    g.w_lin[j] = sqrt(se / ze);
                    let q = ze / se;
                    d[0] += q * a[j][0] * a[j][0];
                    d[1] += q * a[j][0] * a[j][1];
                    d[2] += q * a[j][1] * a[j][1];
                }
                self.scaling[i] = g;
            }
            if m <= 16 {
                self.blocks[i] = d;
                continue;
            }
            for j in 0..=i {
                let gb = gram[i * n + j];
                let (r0, r1) = (2 * i * m, (2 * i + 1) * m);
                self.mat[r0 + 2 * j] = gb[0];
                self.mat[r1 + 2 * j] = gb[2];
                self.mat[r1 + 2 * j + 1] = gb[3];
                if j != i {
                    self.mat[r0 + 2 * j + 1] = gb[1];
                }
            }
            let (r0, r1) = (2 * i * m, (2 * i + 1) * m);
            self.mat[r0 + 2 * i] += d[0];
            self.mat[r1 + 2 * i] += d[1];
            self.mat[r1 + 2 * i + 1] += d[2];
        }
        if m <= 8 {
            return self.d8.factor(&self.blocks[..n]);
        }
        if m <= 12 {
            return self.d12.factor(&self.blocks[..n]);
        }
        if m <= 16 {
            return self.d16.factor(&self.blocks[..n]);
        }
        self.fac.copy_from_slice(&self.mat);
        ldl_in_place(&mut self.fac, m)
    }

    /// `l <> d_s` per cone into `dz` (a scratch until [`Self::multiplier_step`]): `-l` for the
    /// affine step; with `combined`, `d_s = -l o l + sigma_mu e - corr`. Then the
    /// right-hand side `-r_d - G^T W^-1 (l <> d_s)` into `b`.
    fn combined_rhs<const NG: usize>(
        &mut self,
        p: &ReferenceProblem,
        sigma_mu: f64,
        combined: bool,
    ) {
        let n = groups::<NG>(p);
        // Slices of exact length: no bounds checks in the loop.
        let (sets, scaling, lin) = (&p.sets[..n], &self.scaling[..n], &self.lin[..n]);
        let (rd, corr) = (&self.rd[..2 * n], &self.corr[..n]);
        let (dz, bv) = (&mut self.dz[..n], &mut self.b[..2 * n]);
        for i in 0..n {
            let s = &sets[i];
            let mut b = [-rd[2 * i], -rd[2 * i + 1]];
            if s.kind != SetKind::Zero {
                let g = &scaling[i];
                let l = g.cone.l;
                let c = corr[i];
                let u = if combined {
                    let ll = jordan(l, l);
                    jordan_solve(l, [-ll[0] + sigma_mu - c[0], -ll[1] - c[1], -ll[2] - c[2]])
                } else {
                    [-l[0], -l[1], -l[2]]
                };
                let wu = g.cone.apply_inv(u);
                // -G^T x for the cone: (x1, x2).
                b[0] += wu[1];
                b[1] += wu[2];
                let dzi = &mut dz[i];
                dzi[..3].copy_from_slice(&u);
                let (a, k) = lin[i];
                for e in 0..k.min(2) {
                    let le = g.l_lin[e];
                    let ue = if combined {
                        (-le * le + sigma_mu - c[3 + e]) / le
                    } else {
                        -le
                    };
                    // -G^T x for an edge: a x.
                    let x = ue / g.w_lin[e];
                    b[0] += a[e][0] * x;
                    b[1] += a[e][1] * x;
                    dzi[3 + e] = ue;
                }
            }
            bv[2 * i] = b[0];
            bv[2 * i + 1] = b[1];
        }
    }

    /// `dy = M^-1 b` with the factor, and one step of iterative refinement against `M` when
    /// `refine` (the combined step's: the affine one only sets the centring and the
    /// correction).
    fn solve_newton(&mut self, p: &ReferenceProblem, refine: bool) {
        let m = 2 * p.group_count();
        if m <= 8 {
            self.d8.solve(&self.b[..m], &mut self.dy[..m], refine);
            return;
        }
        if m <= 12 {
            self.d12.solve(&self.b[..m], &mut self.dy[..m], refine);
            return;
        }
        if m <= 16 {
            self.d16.solve(&self.b[..m], &mut self.dy[..m], refine);
            return;
        }
        self.dy.copy_from_slice(&self.b);
        ldl_solve_in_place(&self.fac, m, &mut self.dy);
        if !refine {
            return;
        }
        // r = b - M dy from the lower triangle.
        for r in 0..m {
            let mut h = 0.0;
            for c in 0..m {
                let a = if c <= r {
                    self.mat[r * m + c]
                } else {
                    self.mat[c * m + r]
                };
                h += a * self.dy[c];
            }
            self.res[r] = self.b[r] - h;
        }
        ldl_solve_in_place(&self.fac, m, &mut self.res);
        for r in 0..m {
            self.dy[r] += self.res[r];
        }
    }

    /// From `dy` and `l <> d_s` (in `dz`): the multiplier step `dz = W^-2 G dy + W^-1 (l <>
    /// d_s)` into `dz`, and the largest step length (at most 1) keeping `s` and `z` in their
    /// cones.
    fn multiplier_step<const NG: usize>(&mut self, p: &ReferenceProblem) -> f64 {
        let n = groups::<NG>(p);
        // Slices of exact length: no bounds checks in the loop.
        let (sets, scaling, lin) = (&p.sets[..n], &self.scaling[..n], &self.lin[..n]);
        let (y, dy, z) = (&self.y[..2 * n], &self.dy[..2 * n], &self.z[..n]);
        let dz = &mut self.dz[..n];
        let mut alpha = 1.0_f64;
        for i in 0..n {
            let s = &sets[i];
            if s.kind == SetKind::Zero {
                dz[i] = [0.0; 5];
                continue;
            }
            let g = &scaling[i];
            let yi = [y[2 * i], y[2 * i + 1]];
            let di = [dy[2 * i], dy[2 * i + 1]];
            let zi = z[i];
            let dzi = &mut dz[i];
            // W dz = W^-1 G dy + u, so dz = W^-1 (W^-1 G dy + u); G dy = (0, -dy) for the cone.
            let u = [dzi[0], dzi[1], dzi[2]];
            let t = g.cone.apply_inv([0.0, -di[0], -di[1]]);
            let dzc = g.cone.apply_inv([t[0] + u[0], t[1] + u[1], t[2] + u[2]]);
            dzi[..3].copy_from_slice(&dzc);
            alpha = lower(alpha, cone_step([s.r, yi[0], yi[1]], [0.0, di[0], di[1]]));
            alpha = lower(alpha, cone_step([zi[0], zi[1], zi[2]], dzc));
            let (a, k) = lin[i];
            for e in 0..k.min(2) {
                let we = g.w_lin[e];
                // G dy = -a . dy; dz = (G dy / W + u) / W.
                let gd = -dot2(a[e], di);
                let dze = (gd / we + dzi[3 + e]) / we;
                dzi[3 + e] = dze;
                alpha = lower(alpha, linear_step(dot2(a[e], yi), -gd));
                alpha = lower(alpha, linear_step(zi[3 + e], dze));
            }
        }
        alpha
    }

    /// `s(y + alpha dy)^T (z + alpha dz)`.
    fn trial_complementarity<const NG: usize>(&self, p: &ReferenceProblem, alpha: f64) -> f64 {
        let n = groups::<NG>(p);
        let (sets, y, dy) = (&p.sets[..n], &self.y[..2 * n], &self.dy[..2 * n]);
        let (z, dzs, lin) = (&self.z[..n], &self.dz[..n], &self.lin[..n]);
        let mut comp = 0.0;
        for i in 0..n {
            let s = &sets[i];
            if s.kind == SetKind::Zero {
                continue;
            }
            let yi = [
                y[2 * i] + alpha * dy[2 * i],
                y[2 * i + 1] + alpha * dy[2 * i + 1],
            ];
            let zi = z[i];
            let dz = dzs[i];
            let zt = |j: usize| zi[j] + alpha * dz[j];
            comp += s.r * zt(0) + yi[0] * zt(1) + yi[1] * zt(2);
            let (a, k) = lin[i];
            for e in 0..k.min(2) {
                comp += dot2(a[e], yi) * zt(3 + e);
            }
        }
        comp
    }

    /// The affine step's scaled products `(W^-1 ds_a) o (W dz_a)` into `corr` (`ds = -G dy`).
    fn corrections<const NG: usize>(&mut self, p: &ReferenceProblem) {
        let n = groups::<NG>(p);
        let (sets, scaling, lin) = (&p.sets[..n], &self.scaling[..n], &self.lin[..n]);
        let (dy, dzs, corr) = (&self.dy[..2 * n], &self.dz[..n], &mut self.corr[..n]);
        for i in 0..n {
            if sets[i].kind == SetKind::Zero {
                continue;
            }
            let g = &scaling[i];
            let di = [dy[2 * i], dy[2 * i + 1]];
            let dz = dzs[i];
            let a_s = g.cone.apply_inv([0.0, di[0], di[1]]);
            let a_z = g.cone.apply([dz[0], dz[1], dz[2]]);
            let c = jordan(a_s, a_z);
            corr[i][..3].copy_from_slice(&c);
            let (a, k) = lin[i];
            for e in 0..k.min(2) {
                let we = g.w_lin[e];
                corr[i][3 + e] = (dot2(a[e], di) / we) * (we * dz[3 + e]);
            }
        }
    }

    /// The certificate's bound on `F(y) - F*` (see the module docs). Needs `g` at the
    /// iterate.
    fn gap_bound(&self, p: &ReferenceProblem, g_blocks: &[Mat6], enough: f64) -> f64 {
        // The complementarity part first, so the form's early return knows its share.
        let mut comp = 0.0;
        for i in 0..p.group_count() {
            let s = p.set(i);
            if s.kind == SetKind::Zero {
                continue;
            }
            let yi = [self.y[2 * i], self.y[2 * i + 1]];
            let zi = self.z[i];
            let mu = (zi[0] / s.r).max(0.0);
            comp += 0.5 * mu * (s.r * s.r - dot2(yi, yi));
            let (a, k) = self.lin[i];
            for e in 0..k {
                comp += zi[3 + e].max(0.0) * dot2(a[e], yi);
            }
        }
        let half = half_inverse_form(p, g_blocks, p.group_count(), enough - comp, |i| {
            let s = p.set(i);
            let yi = [self.y[2 * i], self.y[2 * i + 1]];
            let zi = self.z[i];
            let mut v = [self.g[2 * i], self.g[2 * i + 1]];
            let mut l = p.lambda;
            if s.kind != SetKind::Zero {
                let mu = (zi[0] / s.r).max(0.0);
                v[0] += mu * yi[0];
                v[1] += mu * yi[1];
                l += mu;
                let (a, k) = self.lin[i];
                for e in 0..k {
                    v[0] -= zi[3 + e].max(0.0) * a[e][0];
                    v[1] -= zi[3 + e].max(0.0) * a[e][1];
                }
            }
            (v, l)
        });
        comp + half
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scaling_maps_z_to_s() {
        // W^2 z = s, and l = W z = W^-1 s, for points inside the cone.
        for (s, z) in [
            ([2.0, 0.3, -1.1], [1.5, -0.4, 0.2]),
            ([20.0, 19.9, 0.5], [3.0, -2.9, -0.1]),
            ([1.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ] {
            let sc = ConeScaling::new(s, z).unwrap();
            let w2z = sc.apply(sc.apply(z));
            let winv_s = sc.apply_inv(s);
            for j in 0..3 {
                assert!(
                    (w2z[j] - s[j]).abs() <= 1e-12 * (1.0 + s[0]),
                    "{w2z:?} vs {s:?}"
                );
                assert!((winv_s[j] - sc.l[j]).abs() <= 1e-12 * (1.0 + s[0]));
            }
            // The 2 x 2 block of W^-2 used by the Newton system.
            let e = 1.0 / (sc.eta * sc.eta);
            let q = 2.0 * e;
            for (j, x) in [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].iter().enumerate() {
                let full = sc.apply_inv(sc.apply_inv(*x));
                let blk = [
                    e * x[1] + q * sc.w[1] * (sc.w[1] * x[1] + sc.w[2] * x[2]),
                    e * x[2] + q * sc.w[2] * (sc.w[1] * x[1] + sc.w[2] * x[2]),
                ];
                assert!(
                    (full[1] - blk[0]).abs() <= 1e-10 * (1.0 + full[1].abs()),
                    "{j}"
                );
                assert!(
                    (full[2] - blk[1]).abs() <= 1e-10 * (1.0 + full[2].abs()),
                    "{j}"
                );
            }
        }
    }

    #[test]
    fn jordan_solve_inverts_the_product() {
        let l = [2.0, 0.5, -0.7];
        let u = [0.3, -1.2, 0.8];
        let d = jordan(l, u);
        let back = jordan_solve(l, d);
        for j in 0..3 {
            assert!((back[j] - u[j]).abs() <= 1e-14 * 10.0);
        }
    }

    #[test]
    fn cone_step_reaches_the_boundary() {
        let x = [2.0, 0.5, -0.7];
        for d in [[-1.0, 0.3, 0.2], [0.0, 1.0, 0.0], [0.1, -3.0, 2.0]] {
            let a = cone_step(x, d);
            assert!(a.is_finite() && a > 0.0);
            let p = [x[0] + a * d[0], x[1] + a * d[1], x[2] + a * d[2]];
            assert!(jnorm2(p).abs() <= 1e-12 * p[0] * p[0], "{p:?}");
            assert!(p[0] >= 0.0);
        }
        // A direction into the cone never leaves it.
        assert_eq!(cone_step(x, [1.0, 0.0, 0.0]), f64::INFINITY);
    }
}
