//! criterion: every joint-space algorithm on UR5, Panda and PUMA 560, over 64
//! random states per iteration batch (per-call time = reported time / 1).
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use holodyn::{dynamics, kinematics, Data};
use nalgebra::DMatrix;
use std::hint::black_box;

mod robots;

fn bench(c: &mut Criterion) {
    for (name, model) in robots::bench_robots() {
        let n = model.n();
        let mut data = Data::new(&model);
        let qs = robots::states(n, 64, 1);
        let vs = robots::states(n, 64, 2);
        let as_ = robots::states(n, 64, 3);
        let mut out = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        let mut j = DMatrix::zeros(6, n);
        let mut g = c.benchmark_group(name);
        let mut k = 0usize;
        let mut step = || {
            k = (k + 1) % 64;
            k
        };
        g.bench_function(BenchmarkId::new("rnea", n), |b| {
            b.iter(|| {
                let i = step();
                dynamics::rnea(&model, &mut data, &qs[i], &vs[i], &as_[i], &mut out).unwrap();
                black_box(&out);
            })
        });
        g.bench_function(BenchmarkId::new("mass_matrix", n), |b| {
            b.iter(|| {
                let i = step();
                dynamics::mass_matrix(&model, &mut data, &qs[i], &mut m).unwrap();
                black_box(&m);
            })
        });
        g.bench_function(BenchmarkId::new("coriolis_matrix", n), |b| {
            b.iter(|| {
                let i = step();
                dynamics::coriolis_matrix(&model, &mut data, &qs[i], &vs[i], &mut m).unwrap();
                black_box(&m);
            })
        });
        g.bench_function(BenchmarkId::new("gravity", n), |b| {
            b.iter(|| {
                let i = step();
                dynamics::gravity(&model, &mut data, &qs[i], &mut out).unwrap();
                black_box(&out);
            })
        });
        g.bench_function(BenchmarkId::new("forward_dynamics", n), |b| {
            b.iter(|| {
                let i = step();
                dynamics::forward_dynamics(&model, &mut data, &qs[i], &vs[i], &as_[i], &mut out).unwrap();
                black_box(&out);
            })
        });
        g.bench_function(BenchmarkId::new("jacobian", n), |b| {
            b.iter(|| {
                let i = step();
                kinematics::jacobian(&model, &mut data, &qs[i], &mut j).unwrap();
                black_box(&j);
            })
        });
        g.bench_function(BenchmarkId::new("jacobian_dot", n), |b| {
            b.iter(|| {
                let i = step();
                kinematics::jacobian_dot(&model, &mut data, &qs[i], &vs[i], &mut j).unwrap();
                black_box(&j);
            })
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
