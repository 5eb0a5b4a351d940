//! Constraint-space evaluation on the PUMA 560 pressed on a sphere:
//! `update` (X_c, J_c, J̇_c, M_c, C_c, G_c), `update_regressor` (Ȳ_c) and
//! both together, the per-step cost of the adaptive hybrid law (goal < 2 µs
//! once the fast joint-space regressor lands).

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use holodyn::constraint::{project_onto_surface, ConstraintSpace, IkOptions, Sphere, Surface};
use holodyn::robots::puma560;
use holodyn::Data;

fn bench(c: &mut Criterion) {
    let model = puma560();
    let q0 = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    let mut data = Data::new(&model);
    holodyn::kinematics::forward_kinematics(&model, &mut data, &q0).unwrap();
    let e = data.ee.pos;
    let sphere: Arc<dyn Surface> =
        Arc::new(Sphere::new([e.x + 0.264, e.y + 0.198, e.z], 0.3).unwrap());
    let q = project_onto_surface(&model, sphere.clone(), &q0, IkOptions::default())
        .unwrap()
        .q;
    let qd = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2];
    let (xd_r, xdd_r) = (
        [0.0, 0.1, -0.1, 0.05, 0.0, 0.02],
        [0.5, -0.2, 0.1, 0.0, 0.3, -0.1],
    );
    let mut cs = ConstraintSpace::new(&model, sphere).unwrap();
    cs.update(&model, &mut data, &q, &qd).unwrap();

    let mut g = c.benchmark_group("constraint/puma560-sphere");
    g.bench_function("update", |b| {
        b.iter(|| {
            cs.update(&model, &mut data, black_box(&q), black_box(&qd))
                .unwrap()
        })
    });
    g.bench_function("update_regressor", |b| {
        b.iter(|| {
            cs.update_regressor(&model, &mut data, black_box(&xd_r), black_box(&xdd_r))
                .unwrap()
        })
    });
    g.bench_function("update+regressor", |b| {
        b.iter(|| {
            cs.update(&model, &mut data, black_box(&q), black_box(&qd))
                .unwrap();
            cs.update_regressor(&model, &mut data, black_box(&xd_r), black_box(&xdd_r))
                .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
