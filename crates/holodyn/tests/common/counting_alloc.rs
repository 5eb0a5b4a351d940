//! A counting global allocator for the zero-allocation tests. Each test file
//! that includes this module (`#[path = "common/counting_alloc.rs"] mod
//! counting_alloc;`) installs it for its own test binary. Allocations are
//! counted per thread ([`allocs`]), so the test harness's own threads (which
//! allocate now and then while a test runs) cannot leak into a counted window;
//! `WINDOW` still serialises the tests of one binary.
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::{Mutex, MutexGuard};

pub struct Counting;

thread_local! {
    // const-initialised, no destructor: safe to touch from inside the allocator
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

#[inline]
fn bump() {
    COUNT.with(|c| c.set(c.get() + 1));
}

/// Allocations and reallocations made by the calling thread so far.
pub fn allocs() -> usize {
    COUNT.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        bump();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, s: usize) -> *mut u8 {
        bump();
        unsafe { System.realloc(p, l, s) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

static WINDOW: Mutex<()> = Mutex::new(());

/// Takes the counting window (a poisoned lock from a failed test is fine).
pub fn window() -> MutexGuard<'static, ()> {
    WINDOW.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `f` and returns its result with the number of heap allocations it made.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = allocs();
    let r = f();
    (r, allocs() - before)
}
