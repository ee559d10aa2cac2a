//! The process's live heap, counted by its allocator, so that a limit can be about memory and
//! not only about numbers of things: the `tal-server` binary installs [`CountingAlloc`], and
//! the service refuses new instances and snapshots while the heap is over `--max-memory-mib`.
//! A process that does not install it (the tests, the agent's embedded server) counts nothing,
//! and the budget is then never reached.

use std::alloc::{GlobalAlloc, Layout};
use std::sync::atomic::{AtomicIsize, Ordering};

/// One shared counter. Measured against the uncounted allocator with `tal-server bench`
/// (BatchStep over 64 instances on two physics threads, three runs each, alternating): medians
/// 1354 and 1352 steps/s, within this machine's noise; a counter per thread was no faster.
static LIVE: AtomicIsize = AtomicIsize::new(0);

fn count(bytes: isize) {
    LIVE.fetch_add(bytes, Ordering::Relaxed);
}

/// A global allocator that counts the bytes the one it wraps has handed out and not taken back.
pub struct CountingAlloc<A>(pub A);

// SAFETY: every call is forwarded unchanged to the wrapped allocator; only a counter is kept.
unsafe impl<A: GlobalAlloc> GlobalAlloc for CountingAlloc<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        let p = unsafe { self.0.alloc(layout) };
        if !p.is_null() {
            count(layout.size() as isize);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        let p = unsafe { self.0.alloc_zeroed(layout) };
        if !p.is_null() {
            count(layout.size() as isize);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded with the caller's guarantees.
        unsafe { self.0.dealloc(ptr, layout) };
        count(-(layout.size() as isize));
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        let p = unsafe { self.0.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            count(new_size as isize - layout.size() as isize);
        }
        p
    }
}

/// Heap bytes live now; `None` when this process's allocator does not count.
pub fn live_heap_bytes() -> Option<usize> {
    let live = LIVE.load(Ordering::Relaxed);
    (live > 0).then_some(live as usize)
}
