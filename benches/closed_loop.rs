//! Closed-loop cost on the PUMA 560 pressed on a sphere: one evaluation of
//! the law (continuous mode with the exact force loop, and with a measured
//! force; the constraint-space update excluded), one step of the standalone
//! controller (its own constraint-space update included: what a real-robot
//! loop pays per sample; with the Euclidean and the log-det adaptation), one plant evaluation (constraint-space update at
//! the true state, the Schur-complement force and q̈), and a 10 s run at
//! 1 kHz with RK4; the six logged pseudo-inertia margins of a row alone
//! (one body after the other and batched, at Θ̂ = 1.5 Θ and at the end of
//! the run).

#![allow(non_snake_case)] // e_F, the paper's ∫e_f dt

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use holodyn::constraint::{project_onto_surface, ConstraintSpace, IkOptions, Sphere, Surface};
use holodyn::contact::{Plant, PlantConfig};
use holodyn::control::{Controller, ControllerConfig, Desired, Diag, ForceInput, Gains, HybridLaw};
use holodyn::robots::puma560;
use holodyn::sim::{SimConfig, Simulation, Trajectory};
use holodyn::Data;

fn bench(c: &mut Criterion) {
    // HOLODYN_NO_AVX2=1: the baseline kernels, for callgrind (valgrind 3.19 does
    // not decode every AVX2 instruction LLVM emits), e.g.
    // HOLODYN_NO_AVX2=1 valgrind --tool=callgrind <bench binary> --bench run_10s --profile-time 1
    if std::env::var_os("HOLODYN_NO_AVX2").is_some() {
        holodyn::dispatch::set_avx2(false);
    }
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
    let e_F = [0.01];
    let mut plant = Plant::new(6, 1, &PlantConfig::default()).unwrap();
    plant.update(&cs, &qd).unwrap();
    let gains = Gains {
        K: Diag::PerEntry(vec![20.0, 10.0, 10.0, 0.005, 0.005, 0.005]),
        ..Gains::default()
    };
    let cfg = ControllerConfig::default();
    let mut law = HybridLaw::new(&model, 1, &gains, &cfg).unwrap();
    let (mut f, mut qdd) = ([0.0], [0.0; 6]);

    let mut g = c.benchmark_group("closed_loop/puma560-sphere");
    g.bench_function("controller_continuous", |b| {
        b.iter(|| {
            let (a, bb) = plant.force_map();
            law.evaluate(
                &model,
                &mut data,
                &cs,
                &q,
                &qd,
                black_box(&theta),
                &e_F,
                &des,
                ForceInput::Affine { a, b: bb },
            )
            .unwrap()
        })
    });
    g.bench_function("controller_sampled", |b| {
        b.iter(|| {
            law.evaluate(
                &model,
                &mut data,
                &cs,
                &q,
                &qd,
                black_box(&theta),
                &e_F,
                &des,
                ForceInput::Measured(&[19.5]),
            )
            .unwrap()
        })
    });
    // the standalone component: its own J_c, J̇_c at (q, q̇), the law, the discrete update
    let mut ctrl = Controller::new(&model, sphere.clone(), &gains, &cfg).unwrap();
    ctrl.reset(0.0, &q, &qd, Some(&theta), None).unwrap();
    // at a fixed state with f ≠ f_d, e_F and with it the gradient grow without
    // end, and Θ̂ drifts (the log-det step would eventually overflow after
    // millions of steps): Θ̂ and e_F are put back every 1000 steps, for both laws alike
    let mut t = 0.0;
    let mut k = 0u32;
    g.bench_function("controller_step", |b| {
        b.iter(|| {
            t += 1e-3;
            k += 1;
            if k % 1000 == 0 {
                ctrl.set_theta_hat(&theta).unwrap();
                ctrl.set_e_F(&[0.0]).unwrap();
            }
            ctrl.step(t, black_box(&q), &qd, &[19.5], &des).unwrap()[0]
        })
    });
    // the same with the log-det adaptation (natural-gradient rate + mirror step per body)
    let cfg_ld = ControllerConfig {
        adaptation: holodyn::control::Adaptation::LogDet,
        ..ControllerConfig::default()
    };
    // γ = 0.01 (the natural gradient scales with Ĵ², and link 2 has 26 kg); the
    // cost does not depend on γ
    let gains_ld = Gains {
        gamma: Diag::Uniform(0.01),
        ..gains.clone()
    };
    let mut ctrl_ld = Controller::new(&model, sphere.clone(), &gains_ld, &cfg_ld).unwrap();
    ctrl_ld.reset(0.0, &q, &qd, Some(&theta), None).unwrap();
    let mut t_ld = 0.0;
    let mut k_ld = 0u32;
    g.bench_function("controller_step_log_det", |b| {
        b.iter(|| {
            t_ld += 1e-3;
            k_ld += 1;
            if k_ld % 1000 == 0 {
                ctrl_ld.set_theta_hat(&theta).unwrap();
                ctrl_ld.set_e_F(&[0.0]).unwrap();
            }
            ctrl_ld.step(t_ld, black_box(&q), &qd, &[19.5], &des).unwrap()[0]
        })
    });
    // one body's sampled update alone: the mirror step and the geodesic fallback
    let body: Vec<f64> = theta[10..20].to_vec();
    let (g_pos, g_neg) = ([1.0; 10], [-50.0; 10]);
    let mut tb = body.clone();
    assert_eq!(
        holodyn::control::adaptation::mirror_step(&mut tb, &g_neg, 1.0, 1e-3),
        Some(holodyn::control::adaptation::StepKind::Geodesic)
    );
    for (name, gv) in [("mirror_step_body", g_pos), ("geodesic_step_body", g_neg)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut tb = [0.0; 10];
                tb.copy_from_slice(&body);
                holodyn::control::adaptation::mirror_step(black_box(&mut tb), &gv, 1.0, 1e-3).unwrap();
                tb[0]
            })
        });
    }
    // the six logged pseudo-inertia margins of one row (`pseudo_inertia_min_eig`)
    // at Θ̂ = 1.5 Θ, one body after the other
    let mats: Vec<[[f64; 4]; 4]> = theta
        .chunks_exact(10)
        .map(|p| holodyn::physical::pseudo_inertia(p).into())
        .collect();
    g.bench_function("pseudo_inertia_min_eig_6_single", |b| {
        b.iter(|| {
            let mut out = [0.0; 6];
            for (o, a) in out.iter_mut().zip(black_box(&mats)) {
                *o = holodyn::linalg::sym4_min_eigenvalue(a);
            }
            out
        })
    });
    // the same six in one batched call, side by side in lockstep (bit for bit the same)
    g.bench_function("pseudo_inertia_min_eig_6_batched", |b| {
        b.iter(|| {
            let mut out = [0.0; 6];
            holodyn::linalg::sym4_min_eigenvalues(black_box(&mats), &mut out);
            out
        })
    });
    let tau = law.tau().to_vec();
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
    let mut scfg = SimConfig::new();
    scfg.gains = gains.clone();
    scfg.gains.U = Diag::Uniform(10.0);
    scfg.theta_hat0 = Some(theta.clone());
    let mut sim = Simulation::new(&model, sphere, scfg).unwrap();
    let mut log = sim.make_log(steps + 1).unwrap();
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("run_10s_1kHz_rk4", |b| {
        b.iter(|| {
            sim.run(&q, &qd, &traj, &mut log, None).unwrap();
            assert_eq!(log.status.status, holodyn::sim::Status::Ok);
            log.len()
        })
    });
    // the six margins again on Θ̂ at the end of that run (the matrices the
    // log sees: more rotations per body than at 1.5 Θ), single and batched
    // (run here when the filter skipped the benchmark above; not otherwise, so
    // that a callgrind count of `run_10s` stays one run)
    if log.len() == 0 {
        sim.run(&q, &qd, &traj, &mut log, None).unwrap();
    }
    let n_theta = theta.len();
    let theta_end = &log.theta_hat[log.theta_hat.len() - n_theta..];
    let mats_end: Vec<[[f64; 4]; 4]> = theta_end
        .chunks_exact(10)
        .map(|p| holodyn::physical::pseudo_inertia(p).into())
        .collect();
    g.sample_size(100);
    g.measurement_time(Duration::from_secs(5));
    g.bench_function("pseudo_inertia_min_eig_6_single_run_end", |b| {
        b.iter(|| {
            let mut out = [0.0; 6];
            for (o, a) in out.iter_mut().zip(black_box(&mats_end)) {
                *o = holodyn::linalg::sym4_min_eigenvalue(a);
            }
            out
        })
    });
    g.bench_function("pseudo_inertia_min_eig_6_batched_run_end", |b| {
        b.iter(|| {
            let mut out = [0.0; 6];
            holodyn::linalg::sym4_min_eigenvalues(black_box(&mats_end), &mut out);
            out
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
