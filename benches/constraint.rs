//! Constraint-space evaluation on a sphere (UR5, PUMA 560, and the 7-joint
//! Panda with its null-space row, J_ext = [J_c; Z]):
//! `update_motion` (X_c, Ẋ_c, J_c and its LU, J̇_c), `update` (plus M, C, G and
//! M_c, C_c, G_c), `update_regressor` (Ȳ_c), and the per-step cost of the
//! adaptive hybrid law, `update_motion + update_regressor`.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use holodyn::constraint::{ConstraintSpace, IkOptions, SpaceOptions, Sphere, Surface};
use holodyn::Data;

mod robots;

fn bench(c: &mut Criterion) {
    // HOLODYN_NO_AVX2=1: the baseline kernels, for callgrind (as in closed_loop.rs)
    if std::env::var_os("HOLODYN_NO_AVX2").is_some() {
        holodyn::dispatch::set_avx2(false);
    }
    for (name, model) in robots::bench_robots() {
        bench_robot(c, name, &model);
    }
}

fn bench_robot(c: &mut Criterion, name: &str, model: &holodyn::Model) {
    let model = model.clone();
    // a well-conditioned pose of each arm, away from the workspace boundary
    let q0: Vec<f64> = match name {
        "ur5" => vec![0.3, -1.2, 1.5, -1.9, -1.4, 0.2],
        "panda" => vec![0.1, -0.3, 0.1, -2.2, 0.1, 2.0, 0.8],
        _ => vec![0.3, -0.6, 0.4, 0.5, 0.8, -0.3],
    };
    let n = model.n();
    let mut data = Data::new(&model);
    holodyn::kinematics::forward_kinematics(&model, &mut data, &q0).unwrap();
    let e = data.ee.pos;
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new([e.x + 0.264, e.y + 0.198, e.z], 0.3).unwrap());
    // all six sphere coordinates controlled; the Panda gets one null-space row
    let mut cs = ConstraintSpace::with_options(&model, sphere, &SpaceOptions::default()).unwrap();
    let q = cs.project(&model, &mut data, &q0, IkOptions::default()).unwrap().q;
    let qd = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2, -0.1][..n].to_vec();
    let xd_r = [0.0, 0.1, -0.1, 0.05, 0.0, 0.02, 0.03][..n].to_vec();
    let xdd_r = [0.5, -0.2, 0.1, 0.0, 0.3, -0.1, 0.2][..n].to_vec();
    cs.update(&model, &mut data, &q, &qd).unwrap();

    let mut g = c.benchmark_group(format!("constraint/{name}-sphere"));
    g.bench_function("update_motion", |b| {
        b.iter(|| {
            cs.update_motion(&model, &mut data, black_box(&q), black_box(&qd))
                .unwrap()
        })
    });
    g.bench_function("update_motion+regressor (adaptive law)", |b| {
        b.iter(|| {
            cs.update_motion(&model, &mut data, black_box(&q), black_box(&qd))
                .unwrap();
            cs.update_regressor(&model, &mut data, black_box(&xd_r), black_box(&xdd_r))
                .unwrap()
        })
    });
    g.bench_function("update", |b| {
        b.iter(|| cs.update(&model, &mut data, black_box(&q), black_box(&qd)).unwrap())
    });
    g.bench_function("update_regressor", |b| {
        b.iter(|| {
            cs.update_regressor(&model, &mut data, black_box(&xd_r), black_box(&xdd_r))
                .unwrap()
        })
    });
    g.bench_function("update+regressor", |b| {
        b.iter(|| {
            cs.update(&model, &mut data, black_box(&q), black_box(&qd)).unwrap();
            cs.update_regressor(&model, &mut data, black_box(&xd_r), black_box(&xdd_r))
                .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
