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
//! Every thread of the test binary counts, so a binary that uses it keeps its measured
//! tests from running beside others (one test function, or the lock
//! [`count_allocations`] takes).

// The workspace's only `unsafe`: replacing the global allocator needs `unsafe impl
// GlobalAlloc` (there is no safe way). Each method forwards unchanged to `System`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting allocations and reallocations.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static MEASURING: Mutex<()> = Mutex::new(());

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counter is a relaxed atomic that never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same layout, forwarded.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the pointer came from `System` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations and reallocations since the program started (all threads), when
/// [`CountingAllocator`] is the global allocator; 0 otherwise.
#[must_use]
pub fn allocations() -> usize {
    ALLOCATIONS.load(Ordering::SeqCst)
}

/// Runs `f` and returns the allocations and reallocations made meanwhile (all threads). Calls
/// are serialized by a lock, so measured closures of one binary do not count each other.
pub fn count_allocations(f: impl FnOnce()) -> usize {
    let _guard = MEASURING
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let before = allocations();
    f();
    allocations() - before
}

#[cfg(test)]
mod tests {
    use super::*;

    #[global_allocator]
    static GLOBAL: CountingAllocator = CountingAllocator;

    #[test]
    fn counts_an_allocation_and_nothing_else() {
        let none = count_allocations(|| {
            let x = std::hint::black_box([1.0_f64; 16]);
            std::hint::black_box(x.iter().sum::<f64>());
        });
        assert_eq!(none, 0);
        let one = count_allocations(|| {
            std::hint::black_box(vec![1.0_f64; 16]);
        });
        assert!(one >= 1, "a Vec counted {one} times");
    }
}
