//! Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations.
//!
//! Closed-form (trigonometric) solutions lose the eigenvectors when two eigenvalues are
//! close, which is exactly the case of a round planar patch (`l1 ~ l2`). Jacobi sweeps are
//! slower (a few hundred flops) but accurate to a few ulps of the largest eigenvalue for any
//! spectrum, return exactly orthonormal vectors up to rounding, and always terminate.

use nalgebra::{Matrix3, Vector3};

/// Eigenvalues in ascending order and the matching unit eigenvectors (columns).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymmetricEigen3 {
    /// `l0 <= l1 <= l2`.
    pub values: [f64; 3],
    /// Column `k` is the eigenvector of `values[k]`.
    pub vectors: Matrix3<f64>,
}

impl SymmetricEigen3 {
    /// Eigenvector of the smallest eigenvalue.
    #[must_use]
    pub fn smallest_vector(&self) -> Vector3<f64> {
        self.vectors.column(0).into_owned()
    }
}

/// Decomposes the symmetric matrix `a` (only its upper triangle is read). Non-finite input
/// gives non-finite output; the caller checks.
///
/// # Example
/// ```
/// use nalgebra::Matrix3;
/// use omav_perception::eigen::symmetric_eigen3;
///
/// let a = Matrix3::new(2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0);
/// let e = symmetric_eigen3(&a);
/// assert!((e.values[0] - 1.0).abs() < 1e-14 && (e.values[2] - 5.0).abs() < 1e-14);
/// let v = e.smallest_vector();
/// assert!((a * v - v * e.values[0]).norm() < 1e-14);
/// ```
#[must_use]
pub fn symmetric_eigen3(a: &Matrix3<f64>) -> SymmetricEigen3 {
    let mut m = [[0.0f64; 3]; 3];
    for i in 0..3 {
        for j in i..3 {
            m[i][j] = a[(i, j)];
            m[j][i] = a[(i, j)];
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for sweep in 0..32 {
        let off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
        if off.is_nan() || off <= 0.0 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            let apq = m[p][q];
            if apq == 0.0 {
                continue;
            }
            // After a few sweeps, drop an element that no longer changes either diagonal entry
            // (Numerical Recipes' rule): this is what makes the iteration terminate.
            let g = 100.0 * apq.abs();
            if sweep > 3 && m[p][p].abs() + g == m[p][p].abs() && m[q][q].abs() + g == m[q][q].abs()
            {
                m[p][q] = 0.0;
                m[q][p] = 0.0;
                continue;
            }
            let h = m[q][q] - m[p][p];
            // t = tan(theta) of the rotation that zeroes m[p][q], the smaller root.
            let t = if h.abs() + g == h.abs() {
                apq / h
            } else {
                let theta = 0.5 * h / apq;
                let t = 1.0 / (theta.abs() + (1.0 + theta * theta).sqrt());
                if theta < 0.0 { -t } else { t }
            };
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = t * c;
            let tau = s / (1.0 + c);
            m[p][p] -= t * apq;
            m[q][q] += t * apq;
            m[p][q] = 0.0;
            m[q][p] = 0.0;
            let r = 3 - p - q;
            let (arp, arq) = (m[r][p], m[r][q]);
            m[r][p] = arp - s * (arq + tau * arp);
            m[p][r] = m[r][p];
            m[r][q] = arq + s * (arp - tau * arq);
            m[q][r] = m[r][q];
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = vp - s * (vq + tau * vp);
                row[q] = vq + s * (vp - tau * vq);
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    let d = [m[0][0], m[1][1], m[2][2]];
    idx.sort_by(|&i, &j| d[i].total_cmp(&d[j]));
    let mut vectors = Matrix3::zeros();
    for (k, &i) in idx.iter().enumerate() {
        for row in 0..3 {
            vectors[(row, k)] = v[row][i];
        }
    }
    SymmetricEigen3 {
        values: [d[idx[0]], d[idx[1]], d[idx[2]]],
        vectors,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn check(a: &Matrix3<f64>, tol: f64) -> SymmetricEigen3 {
        let e = symmetric_eigen3(a);
        let scale = a.norm().max(f64::MIN_POSITIVE);
        assert!(e.values[0] <= e.values[1] && e.values[1] <= e.values[2]);
        for k in 0..3 {
            let v = e.vectors.column(k);
            assert!(
                (a * v - v * e.values[k]).norm() <= tol * scale,
                "residual {k} for {a}"
            );
        }
        assert!((e.vectors.transpose() * e.vectors - Matrix3::identity()).norm() < 1e-14);
        e
    }

    #[test]
    fn diagonal_and_zero_matrices() {
        let e = check(
            &Matrix3::from_diagonal(&Vector3::new(3.0, -1.0, 2.0)),
            1e-15,
        );
        assert_eq!(e.values, [-1.0, 2.0, 3.0]);
        let e = check(&Matrix3::zeros(), 0.0);
        assert_eq!(e.values, [0.0; 3]);
    }

    #[test]
    fn near_degenerate_spectra_keep_the_smallest_vector() {
        // A rotated spectrum with two (nearly) equal large eigenvalues and a tiny one: the
        // round plane patch case. The smallest eigenvector must come out to full accuracy.
        for (k, spec) in [
            [1e-12, 1.0, 1.0],
            [1e-12, 1.0, 1.0 + 1e-15],
            [1e-9, 1.0 - 1e-12, 1.0],
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [1.0, 1.0 + 1e-14, 1.0 + 2e-14],
            [1e-30, 1e-6, 1e-6],
        ]
        .into_iter()
        .enumerate()
        {
            let r = Rotation3::from_euler_angles(0.3 + k as f64, -1.1, 2.0 - 0.5 * k as f64)
                .into_inner();
            let a = r * Matrix3::from_diagonal(&Vector3::from(spec)) * r.transpose();
            let e = check(&a, 1e-14);
            for (x, y) in e.values.iter().zip(spec) {
                assert!(
                    (x - y).abs() <= 1e-14 * spec[2],
                    "{spec:?} -> {:?}",
                    e.values
                );
            }
            if spec[1] - spec[0] > 1e-7 * spec[2] {
                let n = e.smallest_vector();
                let truth = r.column(0);
                let angle = n.cross(&truth).norm().asin();
                assert!(
                    angle < 1e-14 * spec[2] / (spec[1] - spec[0]) + 1e-15,
                    "{spec:?}: {angle}"
                );
            }
        }
    }

    #[test]
    fn random_symmetric_matrices() {
        let mut x = 7u64;
        let mut rnd = || {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let mut a = Matrix3::zeros();
            for i in 0..3 {
                for j in i..3 {
                    let v = rnd() * 10f64.powf(3.0 * rnd());
                    a[(i, j)] = v;
                    a[(j, i)] = v;
                }
            }
            check(&a, 1e-14);
        }
    }
}
