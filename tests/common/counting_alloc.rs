//! A counting global allocator for tests: the allocations and the peak of live heap bytes of
//! one thread while it runs a closure ([`measure`]). Other threads (the test harness's) are
//! not counted. A test binary installs it with
//! `#[global_allocator] static GLOBAL: Counting = Counting;`.
#![allow(dead_code)] // each test binary uses part of it

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct Counting;

thread_local! {
    // Const-initialised: reading them allocates nothing.
    static COUNTED: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

// SAFETY: every call is passed on unchanged to the system allocator; the counters are
// thread-local cells that never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTED.with(Cell::get) {
            ALLOCS.with(|a| a.set(a.get() + 1));
            let live = LIVE.with(|l| {
                l.set(l.get() + layout.size() as isize);
                l.get()
            });
            PEAK.with(|p| p.set(p.get().max(live)));
        }
        // SAFETY: the caller's layout, as GlobalAlloc::alloc requires.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if COUNTED.with(Cell::get) {
            LIVE.with(|l| l.set(l.get() - layout.size() as isize));
        }
        // SAFETY: `ptr` came from `alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// What [`measure`] saw.
pub struct Measured<T> {
    pub value: T,
    /// Allocations made while the closure ran.
    pub allocations: usize,
    /// The most heap bytes the closure held at once (not counting what it freed of memory
    /// allocated before it started).
    pub peak_bytes: usize,
}

/// Runs `f` on this thread, counting its allocations and its peak of live heap bytes.
pub fn measure<T>(f: impl FnOnce() -> T) -> Measured<T> {
    ALLOCS.with(|a| a.set(0));
    LIVE.with(|l| l.set(0));
    PEAK.with(|p| p.set(0));
    COUNTED.with(|c| c.set(true));
    let value = f();
    COUNTED.with(|c| c.set(false));
    Measured {
        value,
        allocations: ALLOCS.with(Cell::get),
        peak_bytes: PEAK.with(Cell::get).max(0) as usize,
    }
}
