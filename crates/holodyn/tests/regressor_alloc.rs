//! The regressor calls allocate nothing after `Data::new` (a counting global
//! allocator; this file is its own test crate with a single test, so no other
//! thread allocates while we count).

use holodyn::regressor::{
    joint_torque_regressor, joint_torque_regressor_batch, regressor, regressor_batch_with_options,
    regressor_with_options, RegressorOptions,
};
use holodyn::robots::puma560;
use holodyn::Data;
use nalgebra::DMatrix;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::*;

#[test]
fn regressor_calls_do_not_allocate() {
    let model = puma560();
    let n = model.n();
    let counted = allocs();
    let mut data = Data::new(&model);
    assert!(allocs() > counted, "the counting allocator must see Data::new");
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

    let before = allocs();
    for _ in 0..10 {
        regressor(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut y).unwrap();
        joint_torque_regressor(&model, &mut data, &q, &qd, &qdd_r, &mut y).unwrap();
        regressor_with_options(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &opts, &mut y_ext).unwrap();
        regressor_batch_with_options(&model, &mut data, &states, &states, &states, &states, &opts, &mut batch).unwrap();
        joint_torque_regressor_batch(&model, &mut data, &states, &states, &states, &mut batch_id).unwrap();
    }
    let after = allocs();
    assert_eq!(after - before, 0, "regressor calls allocated {} times", after - before);
    assert!(y.iter().all(|v| v.is_finite()));
}
