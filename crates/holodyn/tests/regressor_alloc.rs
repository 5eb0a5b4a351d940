//! The regressor calls allocate nothing after `Data::new` (a counting global
//! allocator; this file is its own test crate with a single test, so no other
//! thread allocates while we count).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use holodyn::regressor::{
    joint_torque_regressor, joint_torque_regressor_batch, regressor, regressor_batch_with_options,
    regressor_with_options, RegressorOptions,
};
use holodyn::robots::puma560;
use holodyn::Data;
use nalgebra::DMatrix;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn regressor_calls_do_not_allocate() {
    let model = puma560();
    let n = model.n();
    let counted = ALLOCS.load(Ordering::SeqCst);
    let mut data = Data::new(&model);
    assert!(
        ALLOCS.load(Ordering::SeqCst) > counted,
        "the counting allocator must see Data::new"
    );
    let opts = RegressorOptions::ALL;
    let mut y = DMatrix::zeros(n, 10 * n);
    let mut y_ext = DMatrix::zeros(n, opts.columns(n));
    let big_n = 4;
    let states: Vec<f64> = (0..big_n * n).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut batch = vec![0.0; big_n * n * opts.columns(n)];
    let mut batch_id = vec![0.0; big_n * n * 10 * n];
    let q = [0.1, -0.4, 0.7, 0.2, -1.1, 0.5];
    let qd = [0.3, 0.2, -0.5, 1.0, 0.1, -0.2];
    let qd_r = [-0.1, 0.6, 0.2, -0.3, 0.4, 0.9];
    let qdd_r = [1.0, -2.0, 0.5, 0.3, -0.7, 0.2];

    let before = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..10 {
        regressor(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut y).unwrap();
        joint_torque_regressor(&model, &mut data, &q, &qd, &qdd_r, &mut y).unwrap();
        regressor_with_options(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &opts, &mut y_ext).unwrap();
        regressor_batch_with_options(&model, &mut data, &states, &states, &states, &states, &opts, &mut batch).unwrap();
        joint_torque_regressor_batch(&model, &mut data, &states, &states, &states, &mut batch_id).unwrap();
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "regressor calls allocated {} times", after - before);
    assert!(y.iter().all(|v| v.is_finite()));
}
