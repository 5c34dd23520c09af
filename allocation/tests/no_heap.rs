//! A counting global allocator proves that `allocate` (and run-time fault reconfiguration)
//! makes no heap allocation for `pinv` and `realtime`, on the fast path and the exact path,
//! with and without the rate limit.
//!
//! The counting allocator (`omav-test-support`) counts the measuring thread only.

mod common;

use common::*;
use omav_allocation::{Allocator, Strategy};
use omav_model::Vehicle;

use omav_test_support::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn allocate_never_touches_the_heap() {
    let v = Vehicle::bodie2019();
    let wrenches: Vec<[f64; 6]> = (0..400)
        .map(|k| {
            let s = [2.0, 20.0, 80.0, 400.0][k % 4];
            let p = k as f64 * 0.37;
            [
                s * p.sin(),
                s * (1.3 * p).cos(),
                46.6 + s * (0.7 * p).sin(),
                0.1 * s * p.cos(),
                0.1 * s * (2.1 * p).sin(),
                0.1 * s * (0.3 * p).cos(),
            ]
        })
        .collect();
    for s in [Strategy::Pinv, Strategy::Realtime] {
        for dt in [0.0, 0.004] {
            let mut a = build(&v, s, dt);
            let mut out = a.new_output();
            let mut active = 0;
            let mut bad = None;
            let allocations = count_allocations(|| {
                for (k, w) in wrenches.iter().enumerate() {
                    if k == 200 {
                        a.set_group_failed(3, true).unwrap();
                        a.set_rotor_failed(1, 0, true).unwrap();
                    }
                    let info = a.allocate(w, &mut out);
                    active += usize::from(info.active);
                }
                bad = Some(a.allocate(&[f64::NAN; 6], &mut out));
            });
            assert_eq!(
                allocations,
                0,
                "{} dt {dt}: {allocations} heap allocations",
                s.name()
            );
            assert!(
                active > 50,
                "the exact path must be exercised ({active} active calls)"
            );
            let _ = bad;
        }
    }
}
