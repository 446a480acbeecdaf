//! A counting global allocator for the no-allocation tests: a test binary installs it with
//! `#[global_allocator] static GLOBAL: Counting = Counting;` and measures with [`count`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The system allocator, counting the allocations of the measuring thread.
pub struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);
/// Count the allocations of every thread ([`count_all_threads`]).
static ALL_THREADS: AtomicBool = AtomicBool::new(false);

thread_local! {
    // Only allocations of the measuring thread count (the harness's own threads may allocate).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    ALL_THREADS.load(Ordering::Relaxed) || COUNTING.try_with(Cell::get).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made by `f` on this thread (meaningful only where [`Counting`] is the
/// binary's global allocator).
pub fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCS.load(Ordering::SeqCst))
}

/// Allocations made by every thread of the process while `f` runs (for work spread over
/// worker threads; the binary must not run other tests meanwhile).
#[allow(dead_code)]
pub fn count_all_threads<R>(f: impl FnOnce() -> R) -> (R, usize) {
    ALLOCS.store(0, Ordering::SeqCst);
    ALL_THREADS.store(true, Ordering::SeqCst);
    let r = f();
    ALL_THREADS.store(false, Ordering::SeqCst);
    (r, ALLOCS.load(Ordering::SeqCst))
}
