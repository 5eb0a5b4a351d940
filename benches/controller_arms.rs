//! One step of the standalone controller (its own constraint-space update at
//! (q, q̇), the law by the estimate model's RNEA, the regressor for dΘ̂/dt: what
//! a robot loop pays per sample) on a sphere, UR5 (n = k = 6) next to the
//! Panda (n = 7, k = 6: one null-space row, ν_r from the posture term), the
//! same task and gains. Issue 11's goal: Panda ≤ 1.3× UR5.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use holodyn::constraint::{ConstraintSpace, IkOptions, SpaceOptions, Sphere, Surface};
use holodyn::control::{Controller, ControllerConfig, Desired, Diag, Gains, NullSpaceConfig, TaskConfig};
use holodyn::Data;

mod robots;

fn bench(c: &mut Criterion) {
    // HOLODYN_NO_AVX2=1: the baseline kernels, for callgrind (as in closed_loop.rs)
    if std::env::var_os("HOLODYN_NO_AVX2").is_some() {
        holodyn::dispatch::set_avx2(false);
    }
    for (name, model) in robots::bench_robots() {
        if name == "ur5" || name == "panda" {
            bench_robot(c, name, &model);
        }
    }
}

fn bench_robot(c: &mut Criterion, name: &str, model: &holodyn::Model) {
    let q0: Vec<f64> = match name {
        "ur5" => vec![0.3, -1.2, 1.5, -1.9, -1.4, 0.2],
        _ => vec![0.1, -0.3, 0.1, -2.2, 0.1, 2.0, 0.8],
    };
    let n = model.n();
    let mut data = Data::new(model);
    holodyn::kinematics::forward_kinematics(model, &mut data, &q0).unwrap();
    let e = data.ee.pos;
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new([e.x + 0.264, e.y + 0.198, e.z], 0.3).unwrap());
    let mut cs = ConstraintSpace::with_options(model, sphere.clone(), &SpaceOptions::default()).unwrap();
    let q = cs.project(model, &mut data, &q0, IkOptions::default()).unwrap().q;
    let qd = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2, -0.1][..n].to_vec();
    cs.update(model, &mut data, &q, &qd).unwrap();
    let x_p: Vec<f64> = cs.x_c()[1..].to_vec();
    let (xd, xdd, f_d) = ([0.01; 5], [0.0; 5], [20.0]);
    let des = Desired {
        x_pd: &x_p,
        xd_pd: &xd,
        xdd_pd: &xdd,
        f_d: &f_d,
    };
    let gains = Gains {
        K: Diag::Uniform(5.0),
        ..Gains::default()
    };
    let theta: Vec<f64> = model.parameters().iter().map(|x| 1.5 * x).collect();
    let mut ctrl = Controller::with_task(
        model,
        sphere,
        &gains,
        &ControllerConfig::default(),
        &TaskConfig::default(),
        &NullSpaceConfig::default(),
    )
    .unwrap();
    ctrl.reset(0.0, &q, &qd, Some(&theta), None).unwrap();
    let mut t = 0.0;
    let mut g = c.benchmark_group(format!("controller/{name}-sphere"));
    g.bench_function("controller_step", |b| {
        b.iter(|| {
            t += 1e-3;
            ctrl.step(t, black_box(&q), &qd, &[19.5], &des).unwrap()[0]
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
