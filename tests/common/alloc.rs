//! A counting global allocator for the no-allocation proofs, shared by the runtime's tests
//! (`tests/no_alloc.rs`, `tests/retarget_no_alloc.rs`, through `tests/common/mod.rs`) and the
//! C ABI's (`ffi/tests/no_alloc.rs`, by `#[path]`).
//!
//! A test crate installs it with
//! `#[global_allocator] static GLOBAL: Counting = Counting;`
//! and wraps the code under test in [`counted`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Forwards to the system allocator and counts the allocations (`alloc`, `alloc_zeroed`,
/// `realloc`) a thread makes while it runs [`counted`], and the bytes they ask for. Flag and count are per thread: the
/// test harness's own threads (its timeout watcher allocates when a test runs past 60 s) and
/// tests running in parallel on other threads do not count.
pub struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
    static BYTES: Cell<usize> = const { Cell::new(0) };
}

fn count(bytes: usize) {
    // `try_with`: never panic inside the allocator (e.g. during thread teardown).
    let _ = COUNTING.try_with(|c| {
        if c.get() {
            let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
            let _ = BYTES.try_with(|a| a.set(a.get() + bytes));
        }
    });
}

// SAFETY: forwards every call unchanged to the system allocator; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr was allocated by System with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size.saturating_sub(layout.size()));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Run `f` and return its result with the number of allocations the calling thread made in it.
pub fn counted<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let (r, n, _) = counted_bytes(f);
    (r, n)
}

/// [`counted`], with the bytes those allocations asked for (a `realloc` counts its growth).
pub fn counted_bytes<R>(f: impl FnOnce() -> R) -> (R, usize, usize) {
    ALLOCS.with(|a| a.set(0));
    BYTES.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCS.with(|a| a.get()), BYTES.with(|a| a.get()))
}
