//! Heap tracking for the tests that bound what one reader call may allocate
//! (`tests/robustness.rs`, `tests/fuzz_mutations.rs`): a counting global
//! allocator that, on a thread that asked for it, keeps the live bytes and
//! their peak and refuses (returns null for) any single request above
//! `REFUSE_ABOVE` bytes, which the process could never satisfy (it would
//! abort with "memory allocation of N bytes failed": a failure, not a
//! measurement). Each test crate declares it as its allocator:
//!
//! ```ignore
//! #[path = "common/heap.rs"]
//! mod heap;
//! #[global_allocator]
//! static ALLOC: heap::Counting<{ 1 << 30 }> = heap::Counting;
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The counting allocator; requests above `REFUSE_ABOVE` bytes are refused
/// on tracked threads.
pub struct Counting<const REFUSE_ABOVE: usize>;

thread_local! {
    static TRACK: Cell<bool> = const { Cell::new(false) };
    static CURRENT: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn note_alloc(size: usize, refuse_above: usize) -> bool {
    TRACK
        .try_with(|t| {
            if !t.get() {
                return true;
            }
            let cur = CURRENT.with(|c| {
                let v = c.get().saturating_add(size);
                c.set(v);
                v
            });
            PEAK.with(|p| p.set(p.get().max(cur)));
            size <= refuse_above
        })
        .unwrap_or(true)
}

fn note_free(size: usize) {
    let _ = TRACK.try_with(|t| {
        if t.get() {
            CURRENT.with(|c| c.set(c.get().saturating_sub(size)));
        }
    });
}

unsafe impl<const REFUSE_ABOVE: usize> GlobalAlloc for Counting<REFUSE_ABOVE> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !note_alloc(layout.size(), REFUSE_ABOVE) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note_free(layout.size());
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if !note_alloc(layout.size(), REFUSE_ABOVE) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            if !note_alloc(new_size - layout.size(), REFUSE_ABOVE) {
                return std::ptr::null_mut();
            }
        } else {
            note_free(layout.size() - new_size);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` with heap tracking on this thread; returns its value and the
/// peak of the bytes it held live.
pub fn tracked<T>(f: impl FnOnce() -> T) -> (T, usize) {
    CURRENT.with(|c| c.set(0));
    PEAK.with(|c| c.set(0));
    TRACK.with(|t| t.set(true));
    let r = f();
    TRACK.with(|t| t.set(false));
    (r, PEAK.with(|c| c.get()))
}
