//! A counting global allocator proves that `allocate` (and run-time fault reconfiguration)
//! makes no heap allocation for `pinv` and `realtime`, on the fast path and the exact path,
//! with and without the rate limit.
//!
//! The counting allocator needs `unsafe impl GlobalAlloc` (there is no safe way to replace the
//! global allocator); it only forwards to the system allocator and counts, and lives in this
//! test alone.
#![allow(unsafe_code)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use omav_allocation::{Allocator, Strategy};
use omav_model::Vehicle;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to `System`, which upholds the contract.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same layout, forwarded.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the pointer came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            for (k, w) in wrenches.iter().enumerate() {
                if k == 200 {
                    a.set_group_failed(3, true).unwrap();
                    a.set_rotor_failed(1, 0, true).unwrap();
                }
                let info = a.allocate(w, &mut out);
                active += usize::from(info.active);
            }
            let bad = a.allocate(&[f64::NAN; 6], &mut out);
            let after = ALLOCATIONS.load(Ordering::SeqCst);
            assert_eq!(
                after - before,
                0,
                "{} dt {dt}: {} heap allocations",
                s.name(),
                after - before
            );
            assert!(
                active > 50,
                "the exact path must be exercised ({active} active calls)"
            );
            let _ = bad;
        }
    }
}
