//! # omav-test-support
//!
//! What several crates' tests share, kept out of the crates themselves (a dev-dependency
//! only, never published): a counting global allocator for the tests that prove a hot path
//! allocation-free.
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: omav_test_support::CountingAllocator = omav_test_support::CountingAllocator;
//!
//! let n = omav_test_support::count_allocations(|| hot_path());
//! assert_eq!(n, 0);
//! ```
//!
//! Only the thread running [`count_allocations`] counts: the test harness's own thread
//! allocates at moments that depend on scheduling (its channel's waker list), which made a
//! count over all threads flaky on a loaded machine.

// The workspace's only `unsafe`: replacing the global allocator needs `unsafe impl
// GlobalAlloc` (there is no safe way). Each method forwards unchanged to `System`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting allocations and reallocations.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Const-initialized and without a destructor: reading it never allocates.
    static MEASURING: Cell<bool> = const { Cell::new(false) };
}

fn counting_here() -> bool {
    MEASURING.try_with(Cell::get).unwrap_or(false)
}

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counter is a relaxed atomic that never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting_here() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same layout, forwarded.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the pointer came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting_here() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns the allocations and reallocations it made on this thread.
pub fn count_allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let _ = MEASURING.try_with(|m| m.set(true));
    f();
    let _ = MEASURING.try_with(|m| m.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_this_threads_allocations_only() {
        let none = count_allocations(|| {
            let x = std::hint::black_box([1.0_f64; 16]);
            std::hint::black_box(x.iter().sum::<f64>());
        });
        assert_eq!(none, 0);
        let one = count_allocations(|| {
            std::hint::black_box(vec![1.0_f64; 16]);
        });
        assert!(one >= 1, "a Vec counted {one} times");
        let elsewhere = count_allocations(|| {
            std::thread::scope(|t| {
                t.spawn(|| std::hint::black_box(vec![1.0_f64; 16]));
            });
        });
        // Spawning allocates on this thread; the Vec on the other thread is not counted.
        let spawn_only = count_allocations(|| {
            std::thread::scope(|t| {
                t.spawn(|| ());
            });
        });
        assert_eq!(elsewhere, spawn_only);
    }
}
