//! Proof that the workspace calls never touch the heap after `Data::new`:
//! a counting global allocator around the calls. One test function, so no
//! other test thread allocates while we count.

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::*;

#[test]
fn workspace_calls_do_not_allocate() {
    use holodyn::dynamics::*;
    use holodyn::kinematics::*;
    use nalgebra::DMatrix;
    for model in [
        holodyn::robots::puma560(),
        holodyn::robots::planar(&[holodyn::robots::PlanarLink::rod(1.0, 1.0); 3], None).unwrap(),
    ] {
        let n = model.n();
        let seen = allocs();
        let mut data = holodyn::Data::new(&model);
        assert!(allocs() > seen, "the counting allocator must see Data::new");
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let qd: Vec<f64> = (0..n).map(|i| -0.5 + 0.2 * i as f64).collect();
        let qdd = qd.clone();
        let mut out = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        let mut j = DMatrix::zeros(6, n);
        let mut ja = DMatrix::zeros(n, n);
        let mut p = vec![0.0; n];
        let before = allocs();
        for _ in 0..10 {
            rnea(&model, &mut data, &q, &qd, &qdd, &mut out).unwrap();
            rnea_reference(&model, &mut data, &q, &qd, &qdd, &qd, &mut out).unwrap();
            gravity(&model, &mut data, &q, &mut out).unwrap();
            bias(&model, &mut data, &q, &qd, &mut out).unwrap();
            mass_matrix(&model, &mut data, &q, &mut m).unwrap();
            coriolis_matrix(&model, &mut data, &q, &qd, &mut m).unwrap();
            forward_dynamics(&model, &mut data, &q, &qd, &qdd, &mut out).unwrap();
            jacobian(&model, &mut data, &q, &mut j).unwrap();
            jacobian_dot(&model, &mut data, &q, &qd, &mut j).unwrap();
            jacobian_dot_times_velocity(&model, &mut data, &q, &qd).unwrap();
            task_coordinates(&model, &mut data, &q, &mut p).unwrap();
            analytic_jacobian(&model, &mut data, &q, &mut ja).unwrap();
            analytic_jacobian_dot(&model, &mut data, &q, &qd, &mut ja).unwrap();
        }
        let after = allocs();
        assert_eq!(
            after - before,
            0,
            "{}: {} heap allocations in workspace calls",
            model.name,
            after - before
        );
    }
}
