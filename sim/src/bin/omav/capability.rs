//! Force capability for the `omav vehicle` summary: the largest extra force along a body axis
//! the vehicle can add while hovering level with zero torque.
//!
//! A wrench is attainable when the exact allocator (`clarabel`, the reference problem's
//! ground truth, or `realtime` in a build without it) leaves less than 1e-3 N of it
//! unallocated with independent calls (no tilt-rate limit); the largest force is found by
//! bisection to about 0.01 N. Tilt ranges are the allocator's: a range between a half and a
//! full turn is approximated by a half turn around the previous tilt (see `omav-allocation`).

use omav_allocation::{Allocator, AllocatorSettings, AnyAllocator, Strategy};
use omav_model::Vehicle;

const RESIDUAL_TOLERANCE_N: f64 = 1e-3;
const BISECTION_STEPS: usize = 14;

fn allocator(v: &Vehicle) -> Option<AnyAllocator> {
    let strategy = if Strategy::Clarabel.available() {
        Strategy::Clarabel
    } else {
        Strategy::Realtime
    };
    strategy.build(v, &AllocatorSettings::default()).ok()
}

/// Largest `s` (N) such that the body wrench `[m g e_z + s d; 0]` is attainable.
pub fn max_force_at_hover(v: &Vehicle, direction: [f64; 3]) -> f64 {
    let Some(mut alloc) = allocator(v) else {
        return f64::NAN;
    };
    let mut out = alloc.new_output();
    let mut attainable = |s: f64| {
        let w = [
            s * direction[0],
            s * direction[1],
            v.weight_n() + s * direction[2],
            0.0,
            0.0,
            0.0,
        ];
        let info = alloc.allocate(&w, &mut out);
        info.unallocated_wrench
            .iter()
            .all(|e| e.abs() < RESIDUAL_TOLERANCE_N)
    };
    if !attainable(0.0) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, v.total_thrust_max_n() + v.weight_n());
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if attainable(mid) {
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
