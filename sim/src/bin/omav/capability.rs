//! Force capability for the `omav vehicle` summary: the largest extra force along a body axis
//! the vehicle can add while hovering level with zero torque.
//!
//! Feasibility of a wrench `w` is `min over x in X of |A x - w| = 0`, with `X` the product of
//! each group's disc of radius `f_max` (cut to its tilt sector when the range is at most a half
//! turn, a ray for a fixed tilt); it is decided by accelerated projected gradient (FISTA) and the
//! largest force by bisection. The figure is approximate (to about 0.1 N): it is a summary, not
//! an allocator.

use nalgebra::{DMatrix, DVector, Vector3};
use omav_model::Vehicle;

const ITERATIONS: usize = 4000;
const RESIDUAL_TOLERANCE_N: f64 = 1e-3;
const BISECTION_STEPS: usize = 14;

/// One group's feasible set for the force split `[lateral, vertical]`.
#[derive(Debug, Clone, Copy)]
struct GroupSet {
    f_max: f64,
    /// `Some((a_min, a_max))` when the tilt range is at most a half turn.
    sector: Option<(f64, f64)>,
}

impl GroupSet {
    fn project(&self, lat: f64, vert: f64) -> (f64, f64) {
        match self.sector {
            None => clip_disc(lat, vert, self.f_max),
            Some((lo, hi)) => {
                let a = lat.atan2(vert);
                if a >= lo && a <= hi {
                    clip_disc(lat, vert, self.f_max)
                } else {
                    // Nearest of the two boundary segments from the origin.
                    let p1 = onto_ray(lat, vert, lo, self.f_max);
                    let p2 = onto_ray(lat, vert, hi, self.f_max);
                    let d1 = (p1.0 - lat).powi(2) + (p1.1 - vert).powi(2);
                    let d2 = (p2.0 - lat).powi(2) + (p2.1 - vert).powi(2);
                    if d1 <= d2 { p1 } else { p2 }
                }
            }
        }
    }
}

fn clip_disc(lat: f64, vert: f64, r: f64) -> (f64, f64) {
    let n = lat.hypot(vert);
    if n <= r {
        (lat, vert)
    } else {
        (lat * r / n, vert * r / n)
    }
}

fn onto_ray(lat: f64, vert: f64, angle: f64, r: f64) -> (f64, f64) {
    let (s, c) = angle.sin_cos();
    let t = (lat * s + vert * c).clamp(0.0, r);
    (t * s, t * c)
}

fn group_sets(v: &Vehicle) -> Vec<GroupSet> {
    v.arms
        .iter()
        .map(|a| GroupSet {
            f_max: a.thrust_max_n(),
            sector: (a.tilt_max_rad - a.tilt_min_rad <= std::f64::consts::PI)
                .then_some((a.tilt_min_rad, a.tilt_max_rad)),
        })
        .collect()
}

/// A note for the summary when the capability ignores a limit.
pub fn limits_note(v: &Vehicle) -> Option<String> {
    let wide = v.arms.iter().any(|a| {
        let r = a.tilt_max_rad - a.tilt_min_rad;
        r > std::f64::consts::PI && r < std::f64::consts::TAU
    });
    wide.then(|| {
        "tilt ranges between a half and a full turn are treated as unlimited here".to_string()
    })
}

/// Smallest residual `|A x - w|` over the feasible set, N (or N m).
fn residual(a: &DMatrix<f64>, lipschitz: f64, sets: &[GroupSet], w: &DVector<f64>) -> f64 {
    let n = a.ncols();
    let mut x = DVector::zeros(n);
    let mut y = x.clone();
    let mut t = 1.0_f64;
    for _ in 0..ITERATIONS {
        let grad = a.transpose() * (a * &y - w);
        let mut x_new = &y - grad / lipschitz;
        for (i, s) in sets.iter().enumerate() {
            let (l, h) = s.project(x_new[2 * i], x_new[2 * i + 1]);
            x_new[2 * i] = l;
            x_new[2 * i + 1] = h;
        }
        let t_new = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
        y = &x_new + (&x_new - &x) * ((t - 1.0) / t_new);
        x = x_new;
        t = t_new;
        if (a * &x - w).norm() < RESIDUAL_TOLERANCE_N * 0.1 {
            break;
        }
    }
    (a * &x - w).norm()
}

/// Largest `s` (N) such that the body wrench `[m g e_z + s d; 0]` is feasible.
pub fn max_force_at_hover(v: &Vehicle, direction: [f64; 3]) -> f64 {
    let a_static = v.effectiveness_matrix();
    let a = DMatrix::from_iterator(6, a_static.ncols(), a_static.iter().copied());
    let lipschitz = (&a * a.transpose())
        .symmetric_eigenvalues()
        .max()
        .max(1e-12);
    let sets = group_sets(v);
    let d = Vector3::from(direction);
    let wrench = |s: f64| {
        let f = Vector3::z() * v.weight_n() + d * s;
        DVector::from_row_slice(&[f.x, f.y, f.z, 0.0, 0.0, 0.0])
    };
    if residual(&a, lipschitz, &sets, &wrench(0.0)) > RESIDUAL_TOLERANCE_N {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, v.total_thrust_max_n() + v.weight_n());
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if residual(&a, lipschitz, &sets, &wrench(mid)) <= RESIDUAL_TOLERANCE_N {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upward_capability_is_total_thrust_minus_weight() {
        let v = Vehicle::bodie2019();
        let up = max_force_at_hover(&v, [0.0, 0.0, 1.0]);
        let expected = v.total_thrust_max_n() - v.weight_n();
        assert!((up - expected).abs() < 0.2, "up {up} expected {expected}");
    }

    #[test]
    fn lateral_capability_is_symmetric_and_large() {
        let v = Vehicle::bodie2019();
        let px = max_force_at_hover(&v, [1.0, 0.0, 0.0]);
        let mx = max_force_at_hover(&v, [-1.0, 0.0, 0.0]);
        assert!((px - mx).abs() < 0.2);
        // Fully actuated: a lateral force well above a third of the weight.
        assert!(px > 20.0, "lateral capability {px}");
    }

    #[test]
    fn fixed_tilt_hexarotor_cannot_push_sideways() {
        let mut v = Vehicle::bodie2019();
        for a in &mut v.arms {
            a.tilt_min_rad = 0.0;
            a.tilt_max_rad = 0.0;
        }
        assert!(max_force_at_hover(&v, [1.0, 0.0, 0.0]) < 0.2);
    }
}
