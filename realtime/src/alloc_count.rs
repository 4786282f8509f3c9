//! Counting the system allocator's calls per thread: how the no-allocation tests of the
//! real-time code prove that a cycle never reaches `malloc`.
//!
//! A test binary installs [`CountingAllocator`] as its global allocator; every allocation,
//! zeroed allocation and reallocation is then counted for the thread that made it (frees are
//! not: they cannot make a cycle wait for memory). [`count_allocations`] runs a closure and
//! returns what it allocated on the calling thread, [`thread_allocations`] is the running total
//! for code that counts across several calls. Other threads (a test harness, a logger) do not
//! disturb the count.
//!
//! ```
//! use kiste_realtime::alloc_count::{CountingAllocator, count_allocations};
//!
//! #[global_allocator]
//! static GLOBAL: CountingAllocator = CountingAllocator;
//!
//! let (v, n) = count_allocations(|| vec![1u8; 64]);
//! assert_eq!(v.len(), 64);
//! assert_eq!(n, 1);
//! let ((), n) = count_allocations(|| {
//!     let mut sum = 0u64;
//!     for x in &v {
//!         sum += u64::from(*x);
//!     }
//!     assert_eq!(sum, 64);
//! });
//! assert_eq!(n, 0);
//! ```
//!
//! Without the allocator installed the counts stay zero, so every test that relies on them
//! should first check that an allocation is seen, as the example does.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

/// The system allocator, counting per thread (see the module documentation).
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to `System`; counting touches only a
// thread-local `Cell` that does not allocate.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract is `System.alloc`'s.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations the calling thread made so far (0 unless [`CountingAllocator`] is the global
/// allocator).
pub fn thread_allocations() -> u64 {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}

/// Runs `f` and returns its result with the number of allocations it made on this thread.
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = thread_allocations();
    let r = f();
    (r, thread_allocations() - before)
}
