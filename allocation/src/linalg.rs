//! Fixed-size 6 x 6 symmetric algebra on the stack: just what the allocators need, unrolled by
//! the compiler (nalgebra's generic code is no faster at this size and this keeps the hot path
//! free of trait machinery).

use omav_model::math::sqrt;

/// A 6-vector.
pub type Vec6 = [f64; 6];

/// A dense 6 x 6 matrix; symmetric users fill and read the lower triangle only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mat6 {
    /// Rows.
    pub m: [[f64; 6]; 6],
}

/// The Cholesky factor `L` (lower triangular, `S = L L^T`) with inverted diagonal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chol6 {
    l: [[f64; 6]; 6],
    inv_diag: [f64; 6],
}

impl Mat6 {
    /// The zero matrix.
    #[must_use]
    pub const fn zero() -> Self {
        Self { m: [[0.0; 6]; 6] }
    }

    /// Lower triangle `+= s a a^T`.
    #[inline]
    pub fn add_outer(&mut self, a: &Vec6, s: f64) {
        for i in 0..6 {
            let ai = s * a[i];
            for j in 0..i + 1 {
                self.m[i][j] += ai * a[j];
            }
        }
    }

    /// Lower triangle `+= s B` for another lower triangle.
    #[inline]
    pub fn add_scaled(&mut self, b: &Mat6, s: f64) {
        for i in 0..6 {
            for j in 0..i + 1 {
                self.m[i][j] += s * b.m[i][j];
            }
        }
    }

    /// Cholesky factorization of the symmetric matrix stored in the lower triangle; `None`
    /// when a pivot is not positive (or not finite).
    #[inline]
    #[must_use]
    pub fn cholesky(&self) -> Option<Chol6> {
        let mut l = [[0.0; 6]; 6];
        let mut inv_diag = [0.0; 6];
        for j in 0..6 {
            let mut d = self.m[j][j];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            // Written so NaN fails too.
            if !(d > 0.0 && d <= f64::MAX) {
                return None;
            }
            let ljj = sqrt(d);
            l[j][j] = ljj;
            let inv = 1.0 / ljj;
            inv_diag[j] = inv;
            for i in j + 1..6 {
                let mut s = self.m[i][j];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s * inv;
            }
        }
        Some(Chol6 { l, inv_diag })
    }
}

impl Chol6 {
    /// The forward half of a solve: `L^-1 b` (so `b^T S^-1 c = (L^-1 b) . (L^-1 c)`).
    #[inline]
    #[must_use]
    pub fn forward(&self, b: &Vec6) -> Vec6 {
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut s = b[i];
            for k in 0..i {
                s -= self.l[i][k] * y[k];
            }
            y[i] = s * self.inv_diag[i];
        }
        y
    }

    /// Solves `S x = b`.
    #[inline]
    #[must_use]
    pub fn solve(&self, b: &Vec6) -> Vec6 {
        let y = self.forward(b);
        let mut x = [0.0; 6];
        for i in (0..6).rev() {
            let mut s = y[i];
            for k in i + 1..6 {
                s -= self.l[k][i] * x[k];
            }
            x[i] = s * self.inv_diag[i];
        }
        x
    }
}

/// In-place Cholesky factorization of the `m x m` symmetric matrix `a` (row-major, lower
/// triangle read, `L` written there, the strict upper triangle untouched). Returns false when
/// a pivot is not positive or not finite.
#[must_use]
pub fn cholesky_in_place(a: &mut [f64], m: usize) -> bool {
    if a.len() < m * m {
        return false;
    }
    for j in 0..m {
        let (head, tail) = a.split_at_mut((j + 1) * m);
        let rj = &mut head[j * m..j * m + j + 1];
        let (left, diag) = rj.split_at_mut(j);
        let d = diag[0] - left.iter().map(|x| x * x).sum::<f64>();
        // Written so NaN fails too.
        if !(d > 0.0 && d <= f64::MAX) {
            return false;
        }
        let ljj = sqrt(d);
        diag[0] = ljj;
        let inv = 1.0 / ljj;
        let left = &*left;
        for ri in tail[..(m - j - 1) * m].chunks_exact_mut(m) {
            let (ri_left, ri_rest) = ri.split_at_mut(j);
            let s = ri_rest[0] - ri_left.iter().zip(left).map(|(x, y)| x * y).sum::<f64>();
            ri_rest[0] = s * inv;
        }
    }
    true
}

/// Solves `L L^T x = b` in place in `b` with the factor of [`cholesky_in_place`].
pub fn cholesky_solve_in_place(l: &[f64], m: usize, b: &mut [f64]) {
    if l.len() < m * m || b.len() < m {
        return;
    }
    for i in 0..m {
        let row = &l[i * m..i * m + i + 1];
        let s = b[i]
            - row[..i]
                .iter()
                .zip(&b[..i])
                .map(|(x, y)| x * y)
                .sum::<f64>();
        b[i] = s / row[i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in i + 1..m {
            s -= l[k * m + i] * b[k];
        }
        b[i] = s / l[i * m + i];
    }
}

/// The largest size at which [`ldl_padded`] and [`ldl_padded_solve`] expand each column and
/// row at a literal index (the interior point's 16 coordinates for eight groups); a larger
/// `N` runs the same operations as loops over the columns and rows.
pub const LDL_PADDED_MAX: usize = 16;

/// Expands the macro `$body!(j)` for every literal `j` listed that is below `N`, in the
/// order listed: each `j` a literal, so that the loops of an inlined function called with it
/// have fixed trip counts, which the compiler unrolls (a loop over `j` itself makes the inner
/// trip counts depend on it, and at these sizes LLVM then leaves the loops rolled). The
/// listed indices must cover every size used ([`LDL_PADDED_MAX`]).
macro_rules! each_index {
    ($n:ident, $body:ident, $($j:literal)*) => {
        $( if $j < $n { $body!($j); } )*
    };
}

/// In-place `L D L^T` factorization of a fixed-size symmetric matrix (lower triangle read):
/// the unit lower factor `L` is written below the diagonal and `1 / D` on it (the inverse
/// pivots, which the solves multiply by). No square root: each column's chain of dependent
/// operations is one division, where Cholesky's is a square root and a division. Pad a smaller
/// system with the identity. The compile-time size lets the compiler unroll the loops and drop
/// the bounds checks that dominate a run-time size at these dimensions (measured with
/// Cholesky: a 6- or 7-variable system with run-time bounds cost about 1,500 instructions to
/// factor); each column is expanded at a literal index, so that its loops have fixed trip
/// counts too (the same operations in the same order; callgrind, `saturated_calls 10000` on
/// the paper's vehicle: the triangular loops left rolled cost about 1,100 instructions a call
/// more, and an interior-point iteration 11.8k instructions instead of 9.7k; past
/// [`LDL_PADDED_MAX`], loops over the columns). Returns false when a pivot is not positive or
/// not finite.
#[must_use]
pub fn ldl_padded<const N: usize>(a: &mut [[f64; N]; N]) -> bool {
    if N > LDL_PADDED_MAX {
        let mut d = [0.0; N];
        return (0..N).all(|j| ldl_column(a, &mut d, j));
    }
    // The pivots themselves, for the row products `L_jk D_k`.
    let mut d = [0.0; N];
    macro_rules! column {
        ($j:literal) => {
            if !ldl_column(a, &mut d, $j) {
                return false;
            }
        };
    }
    each_index!(N, column, 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
    true
}

/// Column `j` of [`ldl_padded`]: its pivot from the row products `L_jk D_k`, then the column
/// below it (inlined, so that at a literal `j` every loop has a fixed trip count).
#[inline(always)]
fn ldl_column<const N: usize>(a: &mut [[f64; N]; N], d: &mut [f64; N], j: usize) -> bool {
    let mut v = [0.0; N];
    let mut dj = a[j][j];
    for k in 0..j {
        v[k] = a[j][k] * d[k];
        dj -= a[j][k] * v[k];
    }
    if !(dj > 0.0 && dj <= f64::MAX) {
        return false;
    }
    d[j] = dj;
    let inv = 1.0 / dj;
    a[j][j] = inv;
    for i in j + 1..N {
        let mut s = a[i][j];
        for k in 0..j {
            s -= a[i][k] * v[k];
        }
        a[i][j] = s * inv;
    }
    true
}

/// Solves `L D L^T x = b` in place with the factor of [`ldl_padded`] (each row of the two
/// triangular solves expanded at a literal index, as the factorization's columns).
pub fn ldl_padded_solve<const N: usize>(l: &[[f64; N]; N], b: &mut [f64; N]) {
    if N > LDL_PADDED_MAX {
        (0..N).for_each(|i| forward_row(l, b, i));
        (0..N).for_each(|i| b[i] *= l[i][i]);
        (0..N).rev().for_each(|i| backward_row(l, b, i));
        return;
    }
    macro_rules! forward {
        ($i:literal) => {
            forward_row(l, b, $i);
        };
    }
    each_index!(N, forward, 0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15);
    for i in 0..N {
        b[i] *= l[i][i];
    }
    macro_rules! backward {
        ($i:literal) => {
            backward_row(l, b, $i);
        };
    }
    each_index!(N, backward, 15 14 13 12 11 10 9 8 7 6 5 4 3 2 1 0);
}

/// Row `i` of the forward solve with the unit lower factor (inlined, as [`ldl_column`]).
#[inline(always)]
fn forward_row<const N: usize>(l: &[[f64; N]; N], b: &mut [f64; N], i: usize) {
    let mut s = b[i];
    for k in 0..i {
        s -= l[i][k] * b[k];
    }
    b[i] = s;
}

/// Row `i` of the backward solve with the factor's transpose (inlined, as [`ldl_column`]).
#[inline(always)]
fn backward_row<const N: usize>(l: &[[f64; N]; N], b: &mut [f64; N], i: usize) {
    let mut s = b[i];
    for k in i + 1..N {
        s -= l[k][i] * b[k];
    }
    b[i] = s;
}

/// [`ldl_padded`] at a run-time size: the `m x m` symmetric matrix `a` (row-major, leading
/// dimension `m`, lower triangle read) gets `L` below its diagonal and `1 / D` on it. Returns
/// false when a pivot is not positive or not finite, or `a` is too short.
#[must_use]
pub fn ldl_in_place(a: &mut [f64], m: usize) -> bool {
    if a.len() < m * m {
        return false;
    }
    // The pivots and the current row's products `L_jk D_k` on the stack up to this size; past
    // it (a vehicle of more than 32 groups) a pivot is recovered from its stored inverse.
    const MAX: usize = 64;
    let (mut d, mut v) = ([0.0; MAX], [0.0; MAX]);
    for j in 0..m {
        let mut dj = a[j * m + j];
        for k in 0..j {
            let dk = if k < MAX { d[k] } else { 1.0 / a[k * m + k] };
            let vk = a[j * m + k] * dk;
            if k < MAX {
                v[k] = vk;
            }
            dj -= a[j * m + k] * vk;
        }
        if !(dj > 0.0 && dj <= f64::MAX) {
            return false;
        }
        if j < MAX {
            d[j] = dj;
        }
        let inv = 1.0 / dj;
        a[j * m + j] = inv;
        for i in j + 1..m {
            let mut s = a[i * m + j];
            for k in 0..j {
                let vk = if k < MAX {
                    v[k]
                } else {
                    a[j * m + k] / a[k * m + k]
                };
                s -= a[i * m + k] * vk;
            }
            a[i * m + j] = s * inv;
        }
    }
    true
}

/// Solves `L D L^T x = b` in place in `b` with an `m x m` factor of [`ldl_padded`] stored
/// row-major with leading dimension `m` (the size's own).
pub fn ldl_solve_in_place(l: &[f64], m: usize, b: &mut [f64]) {
    if l.len() < m * m || b.len() < m {
        return;
    }
    for i in 0..m {
        let row = &l[i * m..i * m + i];
        let s = b[i] - row.iter().zip(&b[..i]).map(|(x, y)| x * y).sum::<f64>();
        b[i] = s;
    }
    for i in 0..m {
        b[i] *= l[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in i + 1..m {
            s -= l[k * m + i] * b[k];
        }
        b[i] = s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        let mut s = Mat6::zero();
        let vs = [
            [1.0, 2.0, 0.0, 0.5, -1.0, 0.3],
            [0.0, 1.0, 3.0, -0.5, 0.2, 0.1],
            [2.0, 0.0, 1.0, 0.0, 0.7, -0.4],
        ];
        for v in &vs {
            s.add_outer(v, 1.0);
        }
        for k in 0..6 {
            s.m[k][k] += 0.1;
        }
        let b = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let x = s.cholesky().unwrap().solve(&b);
        for i in 0..6 {
            let mut r = 0.0;
            for j in 0..6 {
                let sij = if j <= i { s.m[i][j] } else { s.m[j][i] };
                r += sij * x[j];
            }
            assert!((r - b[i]).abs() < 1e-12, "row {i}: {r} vs {}", b[i]);
        }
    }

    #[test]
    fn dense_cholesky_matches_the_6x6_one() {
        let mut s = Mat6::zero();
        for v in [
            [1.0, 2.0, 0.0, 0.5, -1.0, 0.3],
            [0.0, 1.0, 3.0, -0.5, 0.2, 0.1],
            [2.0, 0.0, 1.0, 0.0, 0.7, -0.4],
        ] {
            s.add_outer(&v, 1.0);
        }
        for k in 0..6 {
            s.m[k][k] += 0.1;
        }
        let mut a = [0.0; 36];
        for i in 0..6 {
            for j in 0..=i {
                a[i * 6 + j] = s.m[i][j];
            }
        }
        assert!(cholesky_in_place(&mut a, 6));
        let b = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0];
        let mut x = b;
        cholesky_solve_in_place(&a, 6, &mut x);
        let chol = s.cholesky().unwrap();
        let x6 = chol.solve(&b);
        let f = chol.forward(&b);
        // b^T S^-1 b two ways.
        let q1: f64 = f.iter().map(|v| v * v).sum();
        let q2: f64 = b.iter().zip(&x6).map(|(u, v)| u * v).sum();
        assert!((q1 - q2).abs() < 1e-10 * q2.abs());
        for i in 0..6 {
            assert!((x[i] - x6[i]).abs() < 1e-12 * (1.0 + x6[i].abs()), "{i}");
        }
        let mut bad = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut bad, 2));
        // L D L^T, fixed and run-time sizes, on the 6 x 6 system padded to 8 x 8 with the
        // identity.
        let mut g: [[f64; 8]; 8] = core::array::from_fn(|i| {
            core::array::from_fn(|j| match (i < 6, j <= i) {
                (true, true) => s.m[i][j],
                (false, true) => f64::from(u8::from(i == j)),
                _ => 0.0,
            })
        });
        let mut h = [0.0; 64];
        h.copy_from_slice(g.as_flattened());
        assert!(ldl_padded(&mut g));
        let mut xg = [0.0; 8];
        xg[..6].copy_from_slice(&b);
        let mut xh = xg;
        ldl_padded_solve(&g, &mut xg);
        assert!(ldl_in_place(&mut h, 8));
        ldl_solve_in_place(&h, 8, &mut xh);
        for i in 0..6 {
            assert!((xg[i] - x6[i]).abs() < 1e-12 * (1.0 + x6[i].abs()), "{i}");
            assert!((xh[i] - x6[i]).abs() < 1e-12 * (1.0 + x6[i].abs()), "{i}");
        }
        assert_eq!(&xg[6..], &[0.0, 0.0]);
        assert_eq!(&xh[6..], &[0.0, 0.0]);
    }

    /// The fixed-size `L D L^T` and its solve, each column and row expanded at a literal
    /// index, take the operations of the rolled loops in the same order: the same bits as the
    /// run-time factor and as a rolled solve, at sizes up to `LDL_PADDED_MAX` and past it.
    #[test]
    fn the_fixed_size_ldl_takes_the_rolled_loops_bits() {
        fn check<const N: usize>(seed: u64) {
            let mut state = seed;
            let mut rnd = || {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            // S = B B^T + 0.1 I, B of N x 3 random entries: positive definite, far from
            // diagonal.
            let b: [[f64; 3]; N] = core::array::from_fn(|_| core::array::from_fn(|_| rnd()));
            let a: [[f64; N]; N] = core::array::from_fn(|i| {
                core::array::from_fn(|j| {
                    let dot: f64 = (0..3).map(|k| b[i][k] * b[j][k]).sum();
                    dot + if i == j { 0.1 } else { 0.0 }
                })
            });
            let rhs: [f64; N] = core::array::from_fn(|_| rnd());
            let mut fixed = a;
            assert!(ldl_padded(&mut fixed), "size {N}");
            let mut rolled = alloc::vec::Vec::from(a.as_flattened());
            assert!(ldl_in_place(&mut rolled, N), "size {N}");
            for i in 0..N {
                for j in 0..=i {
                    assert_eq!(
                        fixed[i][j].to_bits(),
                        rolled[i * N + j].to_bits(),
                        "{N}: {i} {j}"
                    );
                }
            }
            let mut x = rhs;
            ldl_padded_solve(&fixed, &mut x);
            // The solve as rolled loops, in the same order.
            let mut y = rhs;
            for i in 0..N {
                for k in 0..i {
                    y[i] -= fixed[i][k] * y[k];
                }
            }
            for i in 0..N {
                y[i] *= fixed[i][i];
            }
            for i in (0..N).rev() {
                for k in i + 1..N {
                    y[i] -= fixed[k][i] * y[k];
                }
            }
            for i in 0..N {
                assert_eq!(x[i].to_bits(), y[i].to_bits(), "{N}: {i}");
            }
        }
        // Every size the allocators use, and past the expansion (loops over the columns and
        // rows), each with its own random matrix.
        macro_rules! sizes {
            ($($n:literal)*) => { $( check::<$n>($n); )* };
        }
        sizes!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 24);
        const { assert!(LDL_PADDED_MAX < 17) };
    }

    /// The run-time `L D L^T` past its stack buffers (more than 64 variables, where a pivot is
    /// recovered from its stored inverse) solves a 70 x 70 system as Cholesky does.
    #[test]
    fn ldl_solves_a_system_past_its_stack_size() {
        const M: usize = 70;
        let mut seed = 3u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // S = B B^T + I with B of 70 x 8 random entries.
        let b: alloc::vec::Vec<[f64; 8]> =
            (0..M).map(|_| core::array::from_fn(|_| rnd())).collect();
        let mut a = alloc::vec![0.0; M * M];
        for i in 0..M {
            for j in 0..=i {
                let dot: f64 = b[i].iter().zip(&b[j]).map(|(x, y)| x * y).sum();
                a[i * M + j] = dot + f64::from(u8::from(i == j));
            }
        }
        let mut c = a.clone();
        let rhs: alloc::vec::Vec<f64> = (0..M).map(|_| rnd()).collect();
        let (mut x, mut y) = (rhs.clone(), rhs);
        assert!(ldl_in_place(&mut a, M));
        ldl_solve_in_place(&a, M, &mut x);
        assert!(cholesky_in_place(&mut c, M));
        cholesky_solve_in_place(&c, M, &mut y);
        for i in 0..M {
            assert!(
                (x[i] - y[i]).abs() < 1e-12 * (1.0 + y[i].abs()),
                "{i}: {} {}",
                x[i],
                y[i]
            );
        }
    }

    #[test]
    fn cholesky_rejects_indefinite_and_nan() {
        let mut s = Mat6::zero();
        s.add_outer(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0);
        assert!(s.cholesky().is_none());
        let mut t = Mat6::zero();
        for k in 0..6 {
            t.m[k][k] = 1.0;
        }
        t.m[3][3] = f64::NAN;
        assert!(t.cholesky().is_none());
        // L D L^T rejects the same: a zero pivot, a NaN.
        let mut z = [[0.0; 2]; 2];
        z[0][0] = 1.0;
        assert!(!ldl_padded(&mut z));
        let mut q = [1.0, 0.0, 0.0, f64::NAN];
        assert!(!ldl_in_place(&mut q, 2));
        assert!(!ldl_in_place(&mut [1.0; 3], 2));
    }
}
