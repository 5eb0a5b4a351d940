//! The controller as a component (`holodyn::control::Controller`): the same
//! torques as the Simulation's sampled mode, bit for bit; its discrete update
//! and its guards; no allocation per step; the sampled force loop's gain as
//! predicted, and the simulation refusing an unstable one.

#![allow(non_snake_case)]
use std::sync::Arc;

use holodyn::constraint::{solve_ik, ConstraintSpace, IkOptions, PlanarLine, Surface};
use holodyn::control::{
    sampled_loop_gain, Controller, ControllerConfig, Desired, Gains, Mode, SampledLoop, StepStatus,
};
use holodyn::robots::{planar, PlanarLink};
use holodyn::sim::{SimConfig, Simulation, Status, Trajectory};
use holodyn::{Data, Model, TaskSpace};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::*;

fn planar2() -> Model {
    planar(&[PlanarLink::rod(1.0, 2.0), PlanarLink::rod(0.8, 1.2)], None).unwrap()
}

fn wall() -> Arc<dyn Surface> {
    Arc::new(PlanarLine::new([1.2, 0.0], [-1.0, 0.0], TaskSpace::PlanarXY).unwrap())
}

/// The start on the wall at t = −0.4 and a sliding, pressing task sampled at dt.
fn task(dt: f64, duration: f64) -> (Vec<f64>, [Vec<f64>; 4]) {
    let q0 = solve_ik(&planar2(), wall(), &[0.0, -0.4], &[0.6, -1.0], IkOptions::default())
        .unwrap()
        .q;
    let steps = (duration / dt).round() as usize;
    let (mut x, mut xd, mut xdd, mut f) = (vec![], vec![], vec![], vec![]);
    for k in 0..=steps {
        let t = k as f64 * dt;
        x.push(-0.4 + 0.1 * (1.0 - (1.5 * t).cos()));
        xd.push(0.15 * (1.5 * t).sin());
        xdd.push(0.225 * (1.5 * t).cos());
        f.push(10.0 + 2.0 * (2.0 * t).sin());
    }
    (q0, [x, xd, xdd, f])
}

fn traj(d: &[Vec<f64>; 4]) -> Trajectory<'_> {
    Trajectory {
        x_pd: &d[0],
        xd_pd: &d[1],
        xdd_pd: &d[2],
        f_d: &d[3],
    }
}

fn scaled(theta: &[f64], s: f64) -> Vec<f64> {
    theta.iter().map(|x| x * s).collect()
}

/// The Simulation's sampled mode and a standalone Controller fed the same
/// readings (q, q̇ and the measured force of each sample) give the same
/// torques, bit for bit: there is one implementation of the law.
#[test]
fn simulation_and_standalone_controller_give_identical_torques() {
    let model = planar2();
    let dt = 1e-3;
    let (q0, d) = task(dt, 1.0);
    let mut cfg = SimConfig::new();
    cfg.controller.mode = Mode::Sampled;
    cfg.controller.control_rate = Some(250.0); // 4 integration steps per sample
    cfg.controller.tau_rate_max = Some(2e3);
    cfg.controller.tau_max = Some(holodyn::control::Diag::Uniform(60.0));
    cfg.controller.e_F_max = Some(0.5);
    cfg.controller.force_filter = Some(2e-3);
    cfg.theta_hat0 = Some(scaled(&model.parameters(), 0.6));
    let mut sim = Simulation::new(&model, wall(), cfg.clone()).unwrap();
    let mut log = sim.make_log(d[3].len()).unwrap();
    sim.run(&q0, &[0.0, 0.0], &traj(&d), &mut log, None).unwrap();
    assert_eq!(log.status.status, Status::Ok, "{:?}", log.status);

    let mut ctrl = Controller::new(&model, wall(), &cfg.gains, &cfg.controller).unwrap();
    ctrl.reset(0.0, &q0, &[0.0, 0.0], cfg.theta_hat0.as_deref(), None)
        .unwrap();
    // the Simulation hands over from the controller's torque at t0
    assert!(sim.start_torque().iter().any(|x| *x != 0.0));
    ctrl.set_tau(sim.start_torque()).unwrap();
    let ratio = 4;
    let mut checked = 0;
    for k in (0..log.len() - 1).step_by(ratio) {
        let t = k as f64 * dt;
        let des = Desired {
            x_pd: &d[0][k..k + 1],
            xd_pd: &d[1][k..k + 1],
            xdd_pd: &d[2][k..k + 1],
            f_d: &d[3][k..k + 1],
        };
        let (q, qd) = (&log.q[2 * k..2 * k + 2], &log.qd[2 * k..2 * k + 2]);
        let tau = ctrl.step(t, q, qd, &log.f_meas[k..k + 1], &des).unwrap();
        assert_eq!(tau, &log.tau[2 * k..2 * k + 2], "step {k}");
        assert_eq!(ctrl.theta_hat(), &log.theta_hat[20 * k..20 * (k + 1)], "Θ̂ at step {k}");
        assert_eq!(ctrl.e_F(), &log.e_F[k..k + 1], "e_F at step {k}");
        checked += 1;
    }
    assert!(checked > 200);
    // the simulation's controller ends in the same state
    assert_eq!(sim.controller().theta_hat(), ctrl.theta_hat());
}

fn ready() -> (Controller, Vec<f64>) {
    let model = planar2();
    let (q0, _) = task(1e-3, 0.1);
    let cfg = ControllerConfig {
        control_rate: Some(1e3),
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(&model, wall(), &Gains::default(), &cfg).unwrap();
    c.reset(0.0, &q0, &[0.0, 0.0], None, None).unwrap();
    (c, q0)
}

const DES: Desired<'static> = Desired {
    x_pd: &[-0.4],
    xd_pd: &[0.0],
    xdd_pd: &[0.0],
    f_d: &[10.0],
};

#[test]
fn the_discrete_update_integrates_over_the_elapsed_time() {
    let (mut c, q0) = ready();
    let qd = [0.01, -0.02];
    c.step(0.0, &q0, &qd, &[8.0], &DES).unwrap();
    assert_eq!(c.status(), StepStatus::Ok);
    let (th0, e0) = (c.theta_hat().to_vec(), c.e_F().to_vec());
    // the rates of that step, from the law
    let (thd, efd) = (c.law().theta_dot().to_vec(), c.law().e_F_dot().to_vec());
    assert_eq!(efd, vec![8.0 - 10.0]);
    let h = 2e-3;
    c.step(h, &q0, &qd, &[9.0], &DES).unwrap();
    for i in 0..th0.len() {
        assert_eq!(c.theta_hat()[i], th0[i] + h * thd[i]);
    }
    assert_eq!(c.e_F()[0], e0[0] + h * efd[0]);
    // a repeated call integrates nothing
    let th1 = c.theta_hat().to_vec();
    c.step(h, &q0, &qd, &[9.0], &DES).unwrap();
    assert_eq!(c.status(), StepStatus::Repeated);
    assert_eq!(c.theta_hat(), &th1[..]);
    // a late sample is integrated over max_step only
    let e1 = c.e_F()[0];
    let rate = c.law().e_F_dot()[0];
    c.step(h + 1.0, &q0, &qd, &[9.0], &DES).unwrap();
    assert_eq!(c.status(), StepStatus::Late);
    assert_eq!(c.e_F()[0], e1 + c.max_step() * rate);
    assert!((c.max_step() - 5e-3).abs() < 1e-15, "5 control periods");
}

#[test]
fn bad_calls_are_errors_not_panics() {
    let model = planar2();
    let (q0, _) = task(1e-3, 0.1);
    let mut c = Controller::new(&model, wall(), &Gains::default(), &ControllerConfig::default()).unwrap();
    let e = c.step(0.0, &q0, &[0.0, 0.0], &[1.0], &DES).unwrap_err().to_string();
    assert!(e.contains("reset()"), "{e}");
    c.reset(1.0, &q0, &[0.0, 0.0], None, None).unwrap();
    let e = c.step(0.5, &q0, &[0.0, 0.0], &[1.0], &DES).unwrap_err().to_string();
    assert!(e.contains("time went backwards"), "{e}");
    let e = c
        .step(1.0, &q0, &[0.0, 0.0], &[f64::NAN], &DES)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("f:"), "{e}");
    let e = c.step(1.0, &q0, &[0.0], &[1.0], &DES).unwrap_err().to_string();
    assert!(e.starts_with("qd:"), "{e}");
    let bad = Desired {
        x_pd: &[0.0, 0.0],
        ..DES
    };
    let e = c.step(1.0, &q0, &[0.0, 0.0], &[1.0], &bad).unwrap_err().to_string();
    assert!(e.starts_with("x_pd:"), "{e}");
    let e = c
        .step(f64::INFINITY, &q0, &[0.0, 0.0], &[1.0], &DES)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("t:"), "{e}");
    // a stretched arm: J_c singular
    let e = c
        .reset(0.0, &[0.0, 0.0], &[0.0, 0.0], None, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("singular"), "{e}");
    assert!(c.set_max_step(0.0).is_err() && c.set_e_F(&[1.0, 2.0]).is_err());
}

#[test]
fn a_step_does_not_allocate() {
    let _guard = window();
    let (mut c, q0) = ready();
    c.step(0.0, &q0, &[0.0, 0.0], &[9.5], &DES).unwrap();
    let (_, n) = count(|| {
        for k in 1..=200 {
            c.step(k as f64 * 1e-3, &q0, &[0.01, 0.0], &[9.5], &DES).unwrap();
        }
    });
    assert_eq!(n, 0, "{n} allocations in 200 steps");
}

/// The same with `controller.adaptation = "log_det"` (the mirror-descent
/// update of every body's pseudo-inertia), from a Θ̂(0) with volume (the
/// rods thickened: Ī += δ·1 adds δ/2·1 to each Ĵ).
#[test]
fn a_log_det_step_does_not_allocate() {
    let _guard = window();
    let model = planar2();
    let (q0, _) = task(1e-3, 0.1);
    let cfg = ControllerConfig {
        control_rate: Some(1e3),
        adaptation: holodyn::control::Adaptation::LogDet,
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(&model, wall(), &Gains::default(), &cfg).unwrap();
    let mut th = model.parameters();
    let e = c.reset(0.0, &q0, &[0.0, 0.0], Some(&th), None).unwrap_err().to_string();
    assert!(
        e.contains("theta_hat0") && e.contains("body 0"),
        "rods have no volume: {e}"
    );
    for b in 0..2 {
        for k in [4, 6, 9] {
            th[10 * b + k] += 1e-3;
        }
    }
    c.reset(0.0, &q0, &[0.0, 0.0], Some(&th), None).unwrap();
    c.step(0.0, &q0, &[0.0, 0.0], &[9.5], &DES).unwrap();
    let (_, n) = count(|| {
        for k in 1..=200 {
            c.step(k as f64 * 1e-3, &q0, &[0.01, 0.0], &[9.5], &DES).unwrap();
        }
    });
    assert_eq!(n, 0, "{n} allocations in 200 log-det steps");
    assert!(c.theta_hat() != th.as_slice(), "Θ̂ adapted");
}

/// One case of the sampled force loop: k_F, the normal row of K, the force
/// filter τ and the control rate.
#[derive(Clone, Copy, Debug)]
#[allow(non_snake_case)]
struct LoopCase {
    kF: f64,
    K_f: f64,
    tau: Option<f64>,
    rate: f64,
    /// `sensor.force_filter_tau`, if any.
    sensor: Option<f64>,
}

/// A wall through the tool point at the task's start posture whose normal
/// is a principal direction of the arm's Cartesian inertia there: M_c is
/// then diagonal at q0 (checked), so a force change does not accelerate the
/// tool along the wall, and with an exact model the arm stays at rest while
/// the force loop runs — the force iteration is then exactly linear.
fn principal_wall() -> (Arc<dyn Surface>, Vec<f64>) {
    let model = planar2();
    let (q0, _) = task(1e-3, 0.0);
    let p = model.task_coordinates(&q0).unwrap();
    let mut data = Data::new(&model);
    let mut cs = ConstraintSpace::new(&model, wall()).unwrap();
    cs.update_plant(&model, &mut data, &q0, &[0.0, 0.0]).unwrap();
    let eig = cs.m_c().clone().symmetric_eigen();
    let v = eig.eigenvectors.column(0);
    // the old wall's basis: e_f = −n, e_p = (−n_y, n_x), n = (−1, 0)
    let (ef, ep) = ([1.0, 0.0], [0.0, -1.0]);
    let w = [v[0] * ef[0] + v[1] * ep[0], v[0] * ef[1] + v[1] * ep[1]];
    let s = if w[0] > 0.0 { -1.0 } else { 1.0 }; // keep the normal pointing back at the arm, as before
    let surface: Arc<dyn Surface> =
        Arc::new(PlanarLine::new([p[0], p[1]], [s * w[0], s * w[1]], TaskSpace::PlanarXY).unwrap());
    let mut cs = ConstraintSpace::new(&model, surface.clone()).unwrap();
    cs.update_plant(&model, &mut data, &q0, &[0.0, 0.0]).unwrap();
    let mc = cs.m_c();
    assert!(mc[(0, 1)].abs() < 1e-12 * mc[(0, 0)].abs(), "{mc}");
    assert!(cs.x_c().iter().all(|x| x.abs() < 1e-12));
    (surface, q0)
}

/// The rigid sampled Simulation on [`principal_wall`] with an exact model
/// (the fixed law, Θ̂ = Θ): the arm held at its start, f_d = 10 N at t = 0
/// (the start torque gives exactly that force) and 12 N after, two
/// integration steps per sample; `samples` control samples. Returns the
/// force deviation f − 12 N at each sample and the Simulation's warnings.
#[allow(non_snake_case)]
fn still_run(c: LoopCase, samples: usize) -> (SimConfig, Vec<f64>, holodyn::sim::SimLog, Vec<String>) {
    let model = planar2();
    let (surface, q0) = principal_wall();
    let ratio = 2;
    let dt = 1.0 / (c.rate * ratio as f64);
    let steps = samples * ratio;
    let mut f_d = vec![12.0; steps + 1];
    f_d[0] = 10.0;
    let d: [Vec<f64>; 4] = [vec![0.0; steps + 1], vec![0.0; steps + 1], vec![0.0; steps + 1], f_d];
    let mut cfg = SimConfig::new();
    cfg.dt = dt;
    cfg.controller.mode = Mode::Sampled;
    cfg.controller.law = holodyn::control::ControlLaw::Fixed;
    cfg.controller.control_rate = Some(c.rate);
    cfg.controller.force_filter = c.tau;
    cfg.sensor.force_filter_tau = c.sensor.unwrap_or(0.0);
    cfg.gains.kF = c.kF;
    cfg.gains.K = holodyn::control::Diag::PerEntry(vec![c.K_f, 10.0]);
    cfg.limits.allow_unstable_force_loop = true;
    cfg.limits.qd_max = 1e9;
    let mut sim = Simulation::new(&model, surface, cfg.clone()).unwrap();
    let mut log = sim.make_log(steps + 1).unwrap();
    sim.run(&q0, &[0.0, 0.0], &traj(&d), &mut log, None).unwrap();
    assert!(
        (log.f[0] - 10.0).abs() < 1e-9,
        "the start torque holds f_d(0): {}",
        log.f[0]
    );
    let dev: Vec<f64> = (1..samples)
        .take_while(|k| k * ratio < log.len())
        .map(|k| log.f[k * ratio] - 12.0)
        .collect();
    let warnings = sim.warnings().to_vec();
    (cfg, dev, log, warnings)
}

/// The predicted loop of a case at the start of `still_run` (M̂ = M).
#[allow(non_snake_case)]
fn predicted(c: LoopCase, cfg: &SimConfig) -> holodyn::control::LoopGain {
    let model = planar2();
    let (surface, q0) = principal_wall();
    let mut data = Data::new(&model);
    let mut cs = ConstraintSpace::new(&model, surface).unwrap();
    cs.update_plant(&model, &mut data, &q0, &[0.0, 0.0]).unwrap();
    let m = cs.joint_mass_matrix().clone();
    let mut setup = SampledLoop::new(&cfg.gains, &cfg.controller, 1, 1.0 / c.rate);
    setup.sensor_filter = c.sensor;
    sampled_loop_gain(&m, &m, &cs, &setup).unwrap()
}

/// The observed growth (> 1) or decay (< 1) rate per sample of the force
/// deviation d_k over samples k1..k2: a linear iteration with p nonzero
/// eigenvalues makes d obey d_{k+p} = Σ_i c_i d_{k+i}; c by least squares
/// (SVD), and the rate is the largest |root| of z^p − Σ c_i z^i (the
/// companion matrix's eigenvalues, by nalgebra). Exact for a linear
/// iteration whatever the other modes; the arm's small tangential motion is
/// what the plant adds.
fn observed_rate(dev: &[f64], p: usize, k1: usize, k2: usize) -> f64 {
    let rows = k2 - k1;
    let a = nalgebra::DMatrix::from_fn(rows, p, |r, i| dev[k1 + r + i]);
    let b = nalgebra::DVector::from_fn(rows, |r, _| dev[k1 + r + p]);
    let c = a.svd(true, true).solve(&b, 1e-14).unwrap();
    let comp = nalgebra::DMatrix::from_fn(p, p, |r, i| {
        if r == p - 1 {
            c[i]
        } else if i == r + 1 {
            1.0
        } else {
            0.0
        }
    });
    comp.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// The spectral radius of the whole sampled force iteration (filtered force,
/// force, e_F) predicts how fast the force deviation of holodyn's rigid
/// sampled Simulation grows or decays, for several (k_F, K_f, τ, rate) —
/// among them the two configurations the direct-path-only check
/// (|1 − a(1 + ρ(G))| < 1) passed although they oscillate: k_F = 1 with
/// τ = 20 ms at 500 Hz and a large K_f, and k_F = 0.1 with K_f = 8000.
#[test]
#[allow(non_snake_case)]
fn the_sampled_force_loop_radius_is_the_observed_rate() {
    use std::cmp::Ordering::{Equal, Greater, Less};
    // (case, what the direct-path-only check says against the full one:
    // Less = it passes an unstable loop, Greater = it refuses a stable one)
    let cases = [
        // unstable through the direct path (ρ(G) ≈ 1.9): the old check caught it too
        (
            LoopCase {
                kF: 1.0,
                K_f: 10.0,
                tau: None,
                rate: 1000.0,
                sensor: None,
            },
            Equal,
        ),
        // the counter-examples: the direct path is stable, the e_F path is not
        (
            LoopCase {
                kF: 1.0,
                K_f: 790.0,
                tau: Some(0.02),
                rate: 500.0,
                sensor: None,
            },
            Less,
        ),
        (
            LoopCase {
                kF: 0.1,
                K_f: 8000.0,
                tau: None,
                rate: 500.0,
                sensor: None,
            },
            Less,
        ),
        // stable ones, filtered or not; the e_F path also stabilises a direct
        // path with ρ(G) > 1 when g < 1 + ch/2 (k_F = 0.7)
        (
            LoopCase {
                kF: 1.0,
                K_f: 10.0,
                tau: Some(0.005),
                rate: 1000.0,
                sensor: None,
            },
            Equal,
        ),
        (
            LoopCase {
                kF: 0.2,
                K_f: 100.0,
                tau: None,
                rate: 1000.0,
                sensor: None,
            },
            Equal,
        ),
        (
            LoopCase {
                kF: 0.1,
                K_f: 3000.0,
                tau: None,
                rate: 500.0,
                sensor: None,
            },
            Equal,
        ),
        (
            LoopCase {
                kF: 0.7,
                K_f: 1500.0,
                tau: None,
                rate: 500.0,
                sensor: None,
            },
            Greater,
        ),
        (
            LoopCase {
                kF: 1.0,
                K_f: 200.0,
                tau: Some(0.004),
                rate: 500.0,
                sensor: None,
            },
            Equal,
        ),
        (
            LoopCase {
                kF: 1.0,
                K_f: 600.0,
                tau: Some(0.001),
                rate: 1000.0,
                sensor: None,
            },
            Equal,
        ), // the sensor's own low-pass filters both paths (the 4m × 4m iteration): slower,
        // ρ 0.65 → 0.90 for the case above with a 4 ms sensor
        (
            LoopCase {
                kF: 0.1,
                K_f: 3000.0,
                tau: None,
                rate: 500.0,
                sensor: Some(0.004),
            },
            Equal,
        ),
        (
            LoopCase {
                kF: 1.0,
                K_f: 10.0,
                tau: Some(0.005),
                rate: 1000.0,
                sensor: Some(0.002),
            },
            Equal,
        ),
    ];
    for (c, counter_example) in cases {
        let samples = 400;
        let (cfg, dev, log, warnings) = still_run(c, samples);
        let g = predicted(c, &cfg);
        let a = c.tau.map_or(1.0, |t| (1.0 / c.rate) / (t + 1.0 / c.rate));
        let old_check = (1.0 - a * (1.0 + g.gain)).abs();
        // unstable ones while the deviation is still small (linear)
        let (k1, k2) = if g.radius > 1.0 { (0, 15) } else { (0, 60) };
        // the eigenvalues that are not 0: f and e_F, and y and s with the filters
        let p = 2 + c.tau.is_some() as usize + c.sensor.is_some() as usize;
        let obs = observed_rate(&dev, p, k1, k2.min(dev.len() - p));
        eprintln!(
            "{c:?}: predicted ρ {:.5} (ρ(G) {:.3}, ch {:.3}, old check {old_check:.3}), observed {obs:.5}; {:?}",
            g.radius, g.gain, g.ch, log.status.status
        );
        assert!(
            (obs - g.radius).abs() < 1e-6 * g.radius,
            "{c:?}: observed {obs} per sample, predicted {}",
            g.radius
        );
        assert_eq!(g.stable(), obs < 1.0, "{c:?}");
        let old_stable = old_check < 1.0;
        match counter_example {
            Less => assert!(
                old_stable && !g.stable(),
                "{c:?}: passes the direct-path check, fails the full one"
            ),
            Greater => assert!(
                !old_stable && g.stable(),
                "{c:?}: refused by the direct-path check, stable"
            ),
            _ => assert_eq!(old_stable, g.stable(), "{c:?}"),
        }
        // the Simulation warned (it was told to run anyway) exactly for the unstable ones
        assert_eq!(
            !g.stable(),
            warnings.iter().any(|w| w.contains("run anyway")),
            "{warnings:?}"
        );
    }
}

/// k_F = 1 on this rigid wall with Θ̂(0) = 1.5 Θ is unstable when sampled
/// (ρ ≈ 1.3): the simulation refuses it with the numbers; the filter of
/// `controller.force_filter` at twice the stated minimum makes it stable,
/// and it then tracks as the continuous law does.
#[test]
fn an_unstable_sampled_force_loop_is_refused_and_the_filter_fixes_it() {
    let model = planar2();
    let dt = 1e-3;
    let (q0, d) = task(dt, 3.0);
    let mut cfg = SimConfig::new();
    cfg.controller.mode = Mode::Sampled;
    cfg.theta_hat0 = Some(scaled(&model.parameters(), 1.5));
    let mut sim = Simulation::new(&model, wall(), cfg.clone()).unwrap();
    let mut log = sim.make_log(d[3].len()).unwrap();
    let e = sim.run(&q0, &[0.0, 0.0], &traj(&d), &mut log, None).unwrap_err();
    let msg = e.to_string();
    eprintln!("{msg}");
    assert!(
        msg.starts_with("gains.kF: gains.kF = 1: the sampled force loop on a rigid contact has spectral radius ρ = ")
    );
    let tau_min: f64 = msg
        .split("controller.force_filter > ")
        .nth(1)
        .and_then(|r| r.split(" s").next())
        .unwrap()
        .parse()
        .unwrap();
    let kF_max: f64 = msg
        .split("gains.kF < ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(kF_max < 1.0 && tau_min > 0.0, "{msg}");
    cfg.controller.force_filter = Some(2.0 * tau_min);
    let mut sim = Simulation::new(&model, wall(), cfg.clone()).unwrap();
    sim.run(&q0, &[0.0, 0.0], &traj(&d), &mut log, None).unwrap();
    assert_eq!(log.status.status, Status::Ok);
    let tail = |l: &holodyn::sim::SimLog| {
        let from = l.len() / 2;
        let ef = (from..l.len()).map(|k| (l.f[k] - l.f_d[k]).abs()).fold(0.0, f64::max);
        let ep = (from..l.len()).map(|k| l.e_p[k].abs()).fold(0.0, f64::max);
        (ep, ef)
    };
    let filtered = tail(&log);
    cfg.controller.mode = Mode::Continuous;
    cfg.controller.force_filter = None;
    let mut sim = Simulation::new(&model, wall(), cfg).unwrap();
    sim.run(&q0, &[0.0, 0.0], &traj(&d), &mut log, None).unwrap();
    let cont = tail(&log);
    eprintln!("max |e_p|, |e_f| over the second half: filtered sampled {filtered:.3?}, continuous {cont:.3?}");
    assert!(filtered.0 < cont.0 + 2e-3 && filtered.1 < cont.1 + 0.5);
}

/// A controller at 1 kHz (or `rate`) on the wall with these gains and
/// options, reset at the task's start with Θ̂(0) = s Θ: its warnings.
#[allow(non_snake_case)]
fn reset_warnings(gains: &Gains, cfg: ControllerConfig, s: f64) -> (Vec<String>, Controller) {
    let model = planar2();
    let (q0, _) = task(1e-3, 0.0);
    let mut c = Controller::new(&model, wall(), gains, &cfg).unwrap();
    c.reset(0.0, &q0, &[0.0, 0.0], Some(&scaled(&model.parameters(), s)), None)
        .unwrap();
    (c.warnings().to_vec(), c)
}

/// The reset warns, with the numbers and the remedies, exactly when the
/// whole sampled iteration is unstable from the estimate — not whenever a
/// force filter is configured — including the e_F-path counter-example the
/// direct-path check passed; and a stable start whose ρ reaches 1 before M̂
/// has grown to `gains.theta_bound` warns too.
#[test]
#[allow(non_snake_case)]
fn the_controller_warns_at_reset_only_for_an_unstable_loop() {
    let at = |rate: f64, filter: Option<f64>| ControllerConfig {
        control_rate: Some(rate),
        force_filter: filter,
        ..ControllerConfig::default()
    };
    let g1 = Gains::default(); // k_F = 1
                               // unstable through the direct path (Θ̂(0) = 1.5 Θ: ρ(G) ≈ 1.3)
    let (w, mut c) = reset_warnings(&g1, at(1e3, None), 1.5);
    let lg = c.loop_gain().unwrap().unwrap();
    assert!(!lg.stable() && lg.gain > 1.0, "{lg:?}");
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains(&format!("spectral radius ρ = {:.3}", lg.radius))
            && w[0].contains(&format!("gains.kF < {:.3e}", lg.kF_max()))
            && w[0].contains("controller.force_filter > "),
        "{}",
        w[0]
    );
    // a filter that makes it stable: no warning (it used to warn for any filter)
    let tau = 2.0 * lg.force_filter_range().unwrap().0;
    let (w, mut c) = reset_warnings(&g1, at(1e3, Some(tau)), 1.5);
    assert!(c.loop_gain().unwrap().unwrap().stable());
    assert!(w.is_empty(), "{w:?}");
    // the e_F path: k_F = 0.1, K_f = 8000 at 500 Hz
    let g2 = Gains {
        kF: 0.1,
        K: holodyn::control::Diag::PerEntry(vec![8000.0, 10.0]),
        ..Gains::default()
    };
    let (w, mut c) = reset_warnings(&g2, at(500.0, None), 1.0);
    let lg = c.loop_gain().unwrap().unwrap();
    assert!(lg.gain < 1.0 && !lg.stable() && lg.ch > 1.0 + lg.gain, "{lg:?}");
    assert!(w.len() == 1 && w[0].contains("the normal rows of gains.K < "), "{w:?}");
    // stable at Θ̂(0) = 0.5 Θ (direct-path gain 0.8), unstable once M̂ has doubled
    let (_, mut c) = reset_warnings(&g1, at(1e3, None), 0.5);
    let unit = c.loop_gain().unwrap().unwrap().gain;
    let theta_norm = planar2().parameters().iter().map(|x| x * x).sum::<f64>().sqrt();
    let growing = |bound: f64| Gains {
        kF: 0.8 / unit,
        theta_bound: bound,
        ..Gains::default()
    };
    let (w, mut c) = reset_warnings(&growing(theta_norm), at(1e3, None), 0.5);
    let lg = c.loop_gain().unwrap().unwrap();
    assert!(
        lg.stable() && lg.mass_margin() > 1.0 && lg.mass_margin() < 2.0,
        "{lg:?}"
    );
    assert!(lg.at_mass_scale(2.0).unwrap().radius > 1.0);
    assert!(
        w.len() == 1 && w[0].contains("may become unstable as Θ̂ adapts") && w[0].contains("×2.000"),
        "{w:?}"
    );
    // a bound the loop is stable up to, or none (then only Θ̂(0) is checked): no warning
    for bound in [0.5 * theta_norm * 0.9 * lg.mass_margin(), f64::INFINITY] {
        let (w, _) = reset_warnings(&growing(bound), at(1e3, None), 0.5);
        assert!(w.is_empty(), "{bound}: {w:?}");
    }
    // the fixed law does not adapt: no growth warning
    let fixed = ControllerConfig {
        law: holodyn::control::ControlLaw::Fixed,
        ..at(1e3, None)
    };
    assert!(reset_warnings(&growing(theta_norm), fixed, 0.5).0.is_empty());
}

/// `controller.tau_max` per joint: each joint saturates at its own bound; a
/// list of the wrong length is an error naming the key.
#[test]
fn tau_max_per_joint() {
    let model = planar2();
    let (q0, _) = task(1e-3, 0.0);
    let cfg = ControllerConfig {
        control_rate: Some(1e3),
        tau_max: Some(holodyn::control::Diag::PerEntry(vec![3.0, 0.5])),
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(&model, wall(), &Gains::default(), &cfg).unwrap();
    c.reset(0.0, &q0, &[0.0, 0.0], None, None).unwrap();
    let tau = c.step(0.0, &q0, &[0.3, -0.2], &[40.0], &DES).unwrap().to_vec();
    assert_eq!(
        tau.iter().map(|x| x.abs()).collect::<Vec<_>>(),
        vec![3.0, 0.5],
        "{tau:?}"
    );
    let bad = ControllerConfig {
        tau_max: Some(holodyn::control::Diag::PerEntry(vec![3.0, 0.5, 1.0])),
        ..cfg
    };
    let e = Controller::new(&model, wall(), &Gains::default(), &bad)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "controller.tau_max: expected a number or a list of 2 numbers (one per joint), got 3 numbers"
    );
}

/// `set_tau`: the first step's rate limit starts from the torque held at
/// t0, not from zero.
#[test]
fn the_rate_limit_starts_from_the_held_torque() {
    let model = planar2();
    let (q0, _) = task(1e-3, 0.0);
    let cfg = ControllerConfig {
        control_rate: Some(1e3),
        tau_rate_max: Some(100.0), // 0.1 N·m per sample
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(&model, wall(), &Gains::default(), &cfg).unwrap();
    c.reset(0.0, &q0, &[0.0, 0.0], None, None).unwrap();
    let free = {
        let mut u = Controller::new(&model, wall(), &Gains::default(), &ControllerConfig::default()).unwrap();
        u.reset(0.0, &q0, &[0.0, 0.0], None, None).unwrap();
        u.step(0.0, &q0, &[0.0, 0.0], &[10.0], &DES).unwrap().to_vec()
    };
    assert!(free.iter().all(|x| x.abs() > 1.0), "{free:?}");
    // from zero: ramps
    let t = c.step(0.0, &q0, &[0.0, 0.0], &[10.0], &DES).unwrap().to_vec();
    assert!(t.iter().all(|x| x.abs() <= 0.1 + 1e-12), "{t:?}");
    // from the held torque: the law's torque at once
    c.reset(0.0, &q0, &[0.0, 0.0], None, None).unwrap();
    c.set_tau(&free).unwrap();
    assert_eq!(c.step(0.0, &q0, &[0.0, 0.0], &[10.0], &DES).unwrap(), &free[..]);
    assert!(c.set_tau(&[1.0]).unwrap_err().to_string().starts_with("tau:"));
}
