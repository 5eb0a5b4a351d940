//! Closed-loop cost on the PUMA 560 pressed on a sphere: one controller
//! evaluation (the adaptive law, continuous mode with the exact force loop,
//! and sampled mode with a measured force; goal < 3 µs, the constraint-space
//! update excluded), one plant evaluation (constraint-space update at the
//! true state, the Schur-complement force and q̈), and a 10 s run at 1 kHz
//! with RK4 (goal < 0.2 s).

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use holodyn::constraint::{project_onto_surface, ConstraintSpace, IkOptions, Sphere, Surface};
use holodyn::contact::{ContactModel, Plant};
use holodyn::control::{Controller, ControllerConfig, Desired, ForceInput};
use holodyn::robots::puma560;
use holodyn::sim::{SimConfig, Simulation, Trajectory};
use holodyn::Data;

fn bench(c: &mut Criterion) {
    let model = puma560();
    let q0 = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    let mut data = Data::new(&model);
    holodyn::kinematics::forward_kinematics(&model, &mut data, &q0).unwrap();
    let e = data.ee.pos;
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new([e.x + 0.264, e.y + 0.198, e.z], 0.33).unwrap());
    let q = project_onto_surface(&model, sphere.clone(), &q0, IkOptions::default())
        .unwrap()
        .q;
    let qd = [0.0; 6];
    let mut cs = ConstraintSpace::new(&model, sphere.clone()).unwrap();
    cs.update(&model, &mut data, &q, &qd).unwrap();
    let x_p: Vec<f64> = cs.x_p().to_vec();
    let (xd, xdd, f_d) = ([0.01; 5], [0.0; 5], [20.0]);
    let des = Desired {
        x_pd: &x_p,
        xd_pd: &xd,
        xdd_pd: &xdd,
        f_d: &f_d,
    };
    let theta: Vec<f64> = model.parameters().iter().map(|x| 1.5 * x).collect();
    let e_int = [0.01];
    let rigid = ContactModel::Rigid {
        alpha: 10.0,
        beta: 10.0,
        unilateral: false,
    };
    let mut plant = Plant::new(6, 1, rigid).unwrap();
    plant.update(&cs, &qd).unwrap();
    let mut cfg = ControllerConfig::new(6);
    cfg.k_diag = vec![20.0, 10.0, 10.0, 0.005, 0.005, 0.005];
    let mut ctrl = Controller::new(&model, 1, cfg).unwrap();
    let (mut f, mut qdd) = ([0.0], [0.0; 6]);

    let mut g = c.benchmark_group("closed_loop/puma560-sphere");
    g.bench_function("controller_continuous", |b| {
        b.iter(|| {
            let (a, bb) = plant.force_map();
            ctrl.compute(
                &model,
                &mut data,
                &mut cs,
                &q,
                &qd,
                black_box(&theta),
                &e_int,
                &des,
                ForceInput::Affine { a, b: bb },
            )
            .unwrap()
        })
    });
    g.bench_function("controller_sampled", |b| {
        b.iter(|| {
            ctrl.compute(
                &model,
                &mut data,
                &mut cs,
                &q,
                &qd,
                black_box(&theta),
                &e_int,
                &des,
                ForceInput::Measured(&[19.5]),
            )
            .unwrap()
        })
    });
    let tau = ctrl.tau().to_vec();
    g.bench_function("plant_step", |b| {
        b.iter(|| {
            cs.update(&model, &mut data, black_box(&q), black_box(&qd)).unwrap();
            plant.update(&cs, &qd).unwrap();
            plant.force(black_box(&tau), &mut f);
            plant.acceleration(&cs, &tau, &f, &mut qdd);
            qdd[0]
        })
    });

    // 10 s at 1 kHz, continuous mode, RK4 (4 controller + plant evaluations per step)
    let steps = 10_000;
    let mut x = Vec::new();
    for k in 0..=steps {
        let t = k as f64 * 1e-3;
        for v in &x_p {
            x.push(v + 0.01 * t);
        }
    }
    let xdv = vec![0.01; (steps + 1) * 5];
    let xddv = vec![0.0; (steps + 1) * 5];
    let fdv = vec![20.0; steps + 1];
    let traj = Trajectory {
        x_pd: &x,
        xd_pd: &xdv,
        xdd_pd: &xddv,
        f_d: &fdv,
    };
    let mut scfg = SimConfig::new(6);
    scfg.controller.k_diag = vec![20.0, 10.0, 10.0, 0.005, 0.005, 0.005];
    scfg.controller.u_diag = vec![10.0; 60];
    scfg.theta_hat0 = Some(theta.clone());
    let mut sim = Simulation::new(&model, sphere, scfg).unwrap();
    let mut log = sim.make_log(steps + 1);
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("run_10s_1kHz_rk4", |b| {
        b.iter(|| {
            sim.run(&q, &qd, &traj, &mut log, None).unwrap();
            assert_eq!(log.status.status, holodyn::sim::Status::Ok);
            log.len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
