//! Regressor benchmarks: the Slotine–Li Y(q, q̇, q̇_r, q̈_r) and the
//! inverse-dynamics (joint-torque) regressor, over many random states.
//!
//! `cargo bench --bench regressor` (release profile; add `-- --quick` for a short run).
//! UR5 and Panda come from example-robot-data (benches/robots.rs); compare with
//! Pinocchio's computeJointTorqueRegressor in benches/compare_pinocchio.py.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use holodyn::prng::SplitMix64;
use holodyn::regressor::{joint_torque_regressor, regressor};

mod robots;
use holodyn::spatial::{rot_zyx, Inertia, Mat3, Transform, Vec3};
use holodyn::{Body, Data, JointKind, Model};
use nalgebra::DMatrix;

/// A random 7-DoF revolute chain (random axes, placements and valid inertias).
fn random_chain7(seed: u64) -> Model {
    let mut rng = SplitMix64::new(seed);
    let mut u = |lo: f64, hi: f64| rng.uniform(lo, hi);
    let bodies = (0..7)
        .map(|i| {
            let axis = Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
            let placement = Transform::from_xyz_rpy(
                [u(-0.3, 0.3), u(-0.3, 0.3), u(-0.3, 0.3)],
                [u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0)],
            );
            let m = u(0.5, 5.0);
            let s = [u(0.001, 0.05), u(0.001, 0.05), u(0.001, 0.05)];
            let d = Vec3::new(m * (s[1] + s[2]), m * (s[0] + s[2]), m * (s[0] + s[1]));
            let r = rot_zyx(u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0));
            let com = Vec3::new(u(-0.2, 0.2), u(-0.2, 0.2), u(-0.2, 0.2));
            Body {
                name: format!("b{i}"),
                joint_name: format!("j{i}"),
                kind: JointKind::Revolute,
                axis,
                placement,
                inertia: Inertia::from_com(m, com, r * Mat3::from_diagonal(&d) * r.transpose()),
                limits: None,
            }
        })
        .collect();
    Model::new(
        "random7",
        bodies,
        Vec3::new(0.0, 0.0, -9.81),
        "tool",
        Transform::IDENTITY,
    )
    .unwrap()
}

const STATES: usize = 256;

fn bench_model(c: &mut Criterion, model: &Model) {
    let n = model.n();
    let mut rng = SplitMix64::new(1);
    let mut draw = |s: f64| -> Vec<Vec<f64>> {
        (0..STATES)
            .map(|_| (0..n).map(|_| rng.uniform(-s, s)).collect())
            .collect()
    };
    let (qs, qds, qd_rs, qdd_rs) = (draw(3.0), draw(2.0), draw(2.0), draw(5.0));
    let mut data = Data::new(model);
    let mut y = DMatrix::zeros(n, 10 * n);
    let mut k = 0;
    c.bench_function(&format!("regressor/{}", model.name), |b| {
        b.iter(|| {
            k = (k + 1) % STATES;
            regressor(model, &mut data, &qs[k], &qds[k], &qd_rs[k], &qdd_rs[k], &mut y).unwrap();
            black_box(&y);
        })
    });
    c.bench_function(&format!("joint_torque_regressor/{}", model.name), |b| {
        b.iter(|| {
            k = (k + 1) % STATES;
            joint_torque_regressor(model, &mut data, &qs[k], &qds[k], &qdd_rs[k], &mut y).unwrap();
            black_box(&y);
        })
    });
}

fn benches(c: &mut Criterion) {
    for (_, model) in robots::bench_robots() {
        bench_model(c, &model);
    }
    bench_model(c, &random_chain7(7));
}

criterion_group!(regressor_benches, benches);
criterion_main!(regressor_benches);
