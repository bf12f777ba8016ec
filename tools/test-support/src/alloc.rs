//! A counting global allocator, armed per thread: it counts the allocations of the
//! threads that asked for it (tests run in parallel threads, and helper threads such as
//! ROS's allocate freely), and forwards every call to the system allocator.
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;
//!
//! let ((), n) = test_support::alloc::count(|| hot_loop());
//! assert_eq!(n, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The allocator to install with `#[global_allocator]`.
pub struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    if ARMED.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: forwards to the system allocator; counting has no effect on the memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Runs `f` with counting armed on this thread; its result and the allocations it made
/// on this thread.
///
/// # Panics
/// If [`Counting`] is not the global allocator (a counter that sees nothing would prove
/// nothing): checked with one allocation first.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let armed = |on: bool| ARMED.with(|a| a.set(on));
    let now = || ALLOCATIONS.with(Cell::get);
    armed(true);
    let before = now();
    drop(std::hint::black_box(Box::new(0u64)));
    assert!(
        now() > before,
        "install test_support::alloc::Counting as the #[global_allocator]"
    );
    let before = now();
    let result = f();
    let n = now() - before;
    armed(false);
    (result, n)
}

/// An allocator that tracks the most bytes live at once on a thread that arms it (a
/// reader's bound on what a hostile file makes it allocate); other threads pass through.
///
/// ```ignore
/// #[global_allocator]
/// static GLOBAL: test_support::alloc::Peak = test_support::alloc::Peak;
///
/// let (recording, bytes) = test_support::alloc::peak(|| read(&file));
/// assert!(bytes < 4 * file.len());
/// ```
pub struct Peak;

thread_local! {
    static PEAK_ARMED: Cell<bool> = const { Cell::new(false) };
    static LIVE: Cell<usize> = const { Cell::new(0) };
    static MOST: Cell<usize> = const { Cell::new(0) };
}

fn grow(n: usize) {
    if PEAK_ARMED.try_with(Cell::get).unwrap_or(false) {
        let _ = LIVE.try_with(|l| {
            l.set(l.get() + n);
            let _ = MOST.try_with(|p| p.set(p.get().max(l.get())));
        });
    }
}

fn shrink(n: usize) {
    if PEAK_ARMED.try_with(Cell::get).unwrap_or(false) {
        let _ = LIVE.try_with(|l| l.set(l.get().saturating_sub(n)));
    }
}

// SAFETY: forwards to the system allocator; the counts do not touch the memory.
unsafe impl GlobalAlloc for Peak {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grow(layout.size());
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        grow(layout.size());
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        shrink(layout.size());
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        grow(new_size);
        shrink(layout.size());
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// `f`'s result and the most bytes it had allocated at once on this thread (disarmed
/// again if it panics: a fuzzer catches panics on this thread).
///
/// # Panics
/// If [`Peak`] is not the global allocator (checked with one allocation first).
pub fn peak<R>(f: impl FnOnce() -> R) -> (R, usize) {
    struct Disarm;
    impl Drop for Disarm {
        fn drop(&mut self) {
            PEAK_ARMED.with(|a| a.set(false));
        }
    }
    LIVE.with(|l| l.set(0));
    MOST.with(|p| p.set(0));
    PEAK_ARMED.with(|a| a.set(true));
    let _disarm = Disarm;
    drop(std::hint::black_box(Box::new(0u64)));
    assert!(
        MOST.with(Cell::get) > 0,
        "install test_support::alloc::Peak as the #[global_allocator]"
    );
    LIVE.with(|l| l.set(0));
    MOST.with(|p| p.set(0));
    let r = f();
    (r, MOST.with(Cell::get))
}
