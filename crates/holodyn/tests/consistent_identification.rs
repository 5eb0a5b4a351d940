//! Physically consistent identification (identification::consistent): the
//! cone formulation on problems with closed-form answers, then simulated logs
//! of the UR5 and the PUMA 560 where plain least squares returns bodies no
//! rigid body can have and the constrained solve does not, predicting
//! held-out torques at least as well.

use holodyn::base_parameters::{base_parameters, BaseParameterOptions, BaseParameters};
use holodyn::dynamics::rnea;
use holodyn::identification::consistent::{
    consistent_least_squares, identify_consistent, svec4, svec_pseudo_inertia_map, ConsistentEstimate,
    ConsistentOptions, ParameterLayout, SolveStatus,
};
use holodyn::identification::{
    exciting_trajectory, identify_base, identify_full, predict_base, stacked_regressor, LeastSquaresOptions,
};
use holodyn::physical::{check_parameters, parameters_from_pseudo_inertia, pseudo_inertia};
use holodyn::prng::SplitMix64;
use holodyn::regressor::{parameters_with_extras, RegressorOptions};
use holodyn::{Data, Error, Model};
use nalgebra::{DMatrix, DVector, Matrix4, Vector4};

mod common;

// ------------------------------------------------------------------ closed forms

/// min ‖J(Θ) − J_t‖_F s.t. J(Θ) ⪰ ε1 is the eigenvalue clipping of J_t: with
/// A = the svec map (‖svec X‖ = ‖X‖_F) the solver must return it. A wrong
/// triangle order or √2 scaling gives another matrix.
#[test]
fn projection_onto_the_lmi_is_eigenvalue_clipping() {
    let map = svec_pseudo_inertia_map();
    let a = DMatrix::from_fn(10, 10, |r, c| map[r][c]);
    let m = Matrix4::new(
        0.3, -1.2, 0.5, 0.7, 1.1, 0.2, -0.4, 0.9, -0.6, 0.8, 1.3, 0.1, 0.2, 0.4, -0.9, 1.5,
    );
    let v = m.qr().q();
    let lam: Vector4<f64> = Vector4::new(-0.3, 0.1, 0.5, 2.0);
    let target = v * Matrix4::from_diagonal(&lam) * v.transpose();
    for eps in [0.0f64, 0.05, 0.2] {
        let want = v * Matrix4::from_diagonal(&lam.map(|x: f64| x.max(eps))) * v.transpose();
        let opts = ConsistentOptions {
            regularization: Some(0.0),
            epsilon: eps,
            ..Default::default()
        };
        let layout = ParameterLayout {
            bodies: 1,
            nonnegative: vec![],
        };
        let est = consistent_least_squares(&a, &svec4(&target), &layout, None, &opts).unwrap();
        let got = pseudo_inertia(&est.theta);
        assert!(
            (got - want).norm() < 1e-9,
            "eps {eps}: {got} vs {want} ({:?})",
            est.status
        );
        let expected = parameters_from_pseudo_inertia(&want);
        for k in 0..10 {
            assert!((est.theta[k] - expected[k]).abs() < 1e-9);
        }
        // the clipped eigenvalues sit at ε: the body is active, its margin 0
        assert_eq!(est.active_bodies, vec![0]);
        assert!(est.margins[0].abs() < 1e-9, "{:?}", est.margins);
        assert!(matches!(est.status, SolveStatus::Solved | SolveStatus::AlmostSolved));
    }
}

/// One body plus two sign-constrained columns, all decoupled: the body is
/// clipped, the negative column goes to 0 (active), the positive one stays.
#[test]
fn sign_constraints_and_an_untouched_feasible_body() {
    let map = svec_pseudo_inertia_map();
    let mut a = DMatrix::zeros(12, 12);
    for r in 0..10 {
        for c in 0..10 {
            a[(r, c)] = map[r][c];
        }
    }
    a[(10, 10)] = 1.0;
    a[(11, 11)] = 2.0;
    // a real body: J = diag(0.02, 0.01, 0.03, 1.5) plus a first moment
    let mut j = Matrix4::from_diagonal(&Vector4::new(0.02, 0.01, 0.03, 1.5));
    j[(0, 3)] = 0.05;
    j[(3, 0)] = 0.05;
    let mut b = svec4(&j).to_vec();
    b.extend([-1.0, 3.0]);
    let layout = ParameterLayout {
        bodies: 1,
        nonnegative: vec![10, 11],
    };
    let opts = ConsistentOptions {
        regularization: Some(0.0),
        ..Default::default()
    };
    let est = consistent_least_squares(&a, &b, &layout, None, &opts).unwrap();
    let want = parameters_from_pseudo_inertia(&j);
    for k in 0..10 {
        assert!(
            (est.theta[k] - want[k]).abs() < 1e-9,
            "{k}: {} vs {}",
            est.theta[k],
            want[k]
        );
    }
    assert_eq!(est.theta[10], 0.0);
    assert!((est.theta[11] - 1.5).abs() < 1e-9);
    assert_eq!(est.active_parameters, vec![10]);
    assert!(est.active_bodies.is_empty());
    // the same problem without the infeasible column is solved by least squares alone
    b[10] = 1.0;
    let est = consistent_least_squares(&a, &b, &layout, None, &opts).unwrap();
    assert_eq!(est.status, SolveStatus::UnconstrainedOptimal);
    assert_eq!(est.iterations, 0);
    assert!((est.theta[10] - 1.0).abs() < 1e-12);
}

#[test]
fn bad_input_is_named() {
    let a = DMatrix::from_fn(12, 10, |r, c| ((r * 7 + c * 3) % 5) as f64 - 2.0);
    let b = vec![1.0; 12];
    let layout = ParameterLayout {
        bodies: 1,
        nonnegative: vec![],
    };
    let msg = |o: ConsistentOptions, prior: Option<&[f64]>| match consistent_least_squares(&a, &b, &layout, prior, &o) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    };
    let w = |w: Vec<f64>| ConsistentOptions {
        weights: Some(w),
        ..Default::default()
    };
    assert!(msg(w(vec![1.0; 11]), None).contains("weights: expected shape (12,)"));
    assert!(msg(w([vec![1.0; 11], vec![-1.0]].concat()), None).contains("weights: entry 11"));
    assert!(msg(Default::default(), Some(&[0.0; 9])).contains("prior: expected shape (10,)"));
    let e = |epsilon| ConsistentOptions {
        epsilon,
        ..Default::default()
    };
    assert!(msg(e(-1.0), None).contains("epsilon"));
    assert!(msg(e(f64::NAN), None).contains("epsilon"));
    let l = |l| ConsistentOptions {
        regularization: Some(l),
        ..Default::default()
    };
    assert!(msg(l(-1e-3), None).contains("regularization"));
    let d = ConsistentOptions {
        prior_weights: Some(vec![-1.0; 10]),
        ..Default::default()
    };
    assert!(msg(d, None).contains("prior_weights: entry 0"));
    // rank-deficient data (a zero column) and no regularisation: not unique
    let mut a0 = a.clone();
    a0.column_mut(3).fill(0.0);
    match consistent_least_squares(&a0, &b, &layout, None, &l(0.0)) {
        Err(Error::Singular { detail, .. }) => assert!(detail.contains("regularization > 0"), "{detail}"),
        other => panic!("{other:?}"),
    }
    let wide = ParameterLayout {
        bodies: 2,
        nonnegative: vec![],
    };
    assert!(consistent_least_squares(&a, &b, &wide, None, &Default::default()).is_err());
}

// ------------------------------------------------------------------ robots

fn robots() -> Vec<Model> {
    let mut out = vec![holodyn::robots::puma560()];
    match common::ur5() {
        Some(m) => out.push(m),
        None => eprintln!("note: example-robot-data not found; the UR5 cases are skipped"),
    }
    out
}

fn times(count: usize, t_end: f64) -> Vec<f64> {
    (0..count).map(|k| t_end * k as f64 / count as f64).collect()
}

fn simulate(model: &Model, qs: &[f64], qds: &[f64], qdds: &[f64]) -> Vec<f64> {
    let n = model.n();
    let mut data = Data::new(model);
    let mut tau = vec![0.0; qs.len()];
    for s in 0..qs.len() / n {
        let r = s * n..(s + 1) * n;
        rnea(
            model,
            &mut data,
            &qs[r.clone()],
            &qds[r.clone()],
            &qdds[r.clone()],
            &mut tau[r],
        )
        .unwrap();
    }
    tau
}

type Log = (Vec<f64>, Vec<f64>, Vec<f64>);

fn log(model: &Model, count: usize, seed: u64) -> Log {
    exciting_trajectory(model.n(), 5, 0.1, 1.0, None, None, seed, &times(count, 10.0)).unwrap()
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / a.len() as f64).sqrt()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    num / b.iter().map(|y| y * y).sum::<f64>().sqrt()
}

/// Every body realisable, with J ⪰ ε1 up to rounding (the polished optimum
/// sits on λ_min = ε within 1e-12 × the largest tr J: at least 0.99 ε here).
fn assert_consistent(model: &Model, est: &ConsistentEstimate, what: &str) {
    let eps = ConsistentOptions::default().epsilon;
    for r in &est.bodies {
        assert!(
            r.consistent && est.margins[r.body] >= -0.01 * eps,
            "{what}: constrained body {} is not realisable: {} (margin {:e})",
            model.bodies[r.body].name,
            r.violation(),
            est.margins[r.body]
        );
    }
}

const NOISE: f64 = 0.5; // N·m: a cheap sensor, and a short log of 40 samples

/// Short noisy logs: the ridge-regularised full least squares (the prior
/// being the true Θ, so the unidentifiable parts are exact) still has bodies
/// with an indefinite pseudo-inertia, and its base parameters β̂ are not the
/// β of any realisable robot; the constrained solve has none, and predicts
/// the torques of a long held-out trajectory at least as well.
#[test]
fn short_noisy_logs_least_squares_gives_impossible_bodies_constrained_does_not() {
    for model in robots() {
        let theta_true = model.parameters();
        let bp = base_parameters(&model, &BaseParameterOptions::default()).unwrap();
        let ro = RegressorOptions::default();
        let (q2, qd2, qdd2) = log(&model, 400, 1000);
        let tau2 = simulate(&model, &q2, &qd2, &qdd2);
        let y2 = stacked_regressor(&model, &q2, &qd2, &qdd2, &ro).unwrap();
        for seed in [0u64, 1, 3] {
            let (q, qd, qdd) = log(&model, 40, seed);
            let tau = simulate(&model, &q, &qd, &qdd);
            let mut rng = SplitMix64::new(seed + 77);
            let noisy: Vec<f64> = tau.iter().map(|t| t + NOISE * rng.normal()).collect();
            let what = format!("{} seed {seed}", model.name);

            let base = identify_base(&model, &bp, &q, &qd, &qdd, &noisy, &LeastSquaresOptions::default()).unwrap();
            let ridge = LeastSquaresOptions {
                weights: None,
                ridge: 1e-6,
            };
            let full = identify_full(&model, &ro, &q, &qd, &qdd, &noisy, &theta_true, &ridge).unwrap();
            let impossible: Vec<String> = check_parameters(&full.params)
                .unwrap()
                .iter()
                .filter(|r| !r.consistent)
                .map(|r| format!("{}: {}", model.bodies[r.body].name, r.violation()))
                .collect();
            println!("{what}: least squares gives {} impossible bodies", impossible.len());
            for s in &impossible {
                println!("    {s}");
            }
            assert!(
                !impossible.is_empty(),
                "{what}: least squares happened to be consistent"
            );
            let realisable = nearest_realisable(&bp, &base.params);
            println!("{what}: β̂ of least squares is {realisable:.3e} (relative) from every realisable β");
            assert!(realisable > 1e-3, "{what}: {realisable}");

            let est = identify_consistent(
                &model,
                &ro,
                Some(&bp),
                &q,
                &qd,
                &qdd,
                &noisy,
                None,
                &ConsistentOptions::default(),
            )
            .unwrap();
            assert_consistent(&model, &est, &what);
            assert!(!est.active_bodies.is_empty());
            let pred_c: Vec<f64> = (&y2 * DVector::from_column_slice(&est.theta)).iter().copied().collect();
            let pred_b = predict_base(&model, &bp, &base.params, &q2, &qd2, &qdd2).unwrap();
            let pred_f: Vec<f64> = (&y2 * DVector::from_column_slice(&full.params))
                .iter()
                .copied()
                .collect();
            let (ec, eb, ef) = (rms(&pred_c, &tau2), rms(&pred_b, &tau2), rms(&pred_f, &tau2));
            println!(
                "{what}: held-out torque rms error: least squares {eb:.4} (full {ef:.4}), constrained {ec:.4} N m \
                 ({:?}, {} iterations, polished {}, active bodies {:?})",
                est.status, est.iterations, est.polished, est.active_bodies
            );
            assert!(
                ec <= eb && ec <= ef,
                "{what}: constrained {ec} vs least squares {eb} / {ef}"
            );
            // β̂ = K Θ̂ is the β the constrained Θ̂ predicts with
            let pred_beta = predict_base(&model, &bp, &est.beta, &q2, &qd2, &qdd2).unwrap();
            assert!(rms(&pred_beta, &pred_c) < 1e-9);
        }
    }
}

/// Distance of β̂ to the set of realisable β = K Θ (J(Θ_i) ⪰ 0), relative
/// to |β̂|: the constrained solve with A = K, b = β̂ and ε = 0.
fn nearest_realisable(bp: &BaseParameters, beta: &[f64]) -> f64 {
    let opts = ConsistentOptions {
        epsilon: 0.0,
        ..Default::default()
    };
    let layout = ParameterLayout {
        bodies: bp.num_params / 10,
        nonnegative: vec![],
    };
    let est = consistent_least_squares(&bp.k, beta, &layout, None, &opts).unwrap();
    let kt = bp.beta(&est.theta).unwrap();
    rel(&kt, beta)
}

/// Noise-free long logs: least squares and the constrained solve both return
/// the true β to 1e-6, with the model's own Θ as prior (then the unconstrained
/// optimum is already consistent) and with a prior that is not the truth
/// (1.3 × Θ, a consistent but wrong robot), where the cone program runs.
#[test]
fn noise_free_long_logs_recover_the_true_base_parameters() {
    for model in robots() {
        let theta_true = model.parameters();
        let bp = base_parameters(&model, &BaseParameterOptions::default()).unwrap();
        let beta_true = bp.beta(&theta_true).unwrap();
        let (q, qd, qdd) = log(&model, 300, 5);
        let tau = simulate(&model, &q, &qd, &qdd);
        let ro = RegressorOptions::default();
        let ls = identify_base(&model, &bp, &q, &qd, &qdd, &tau, &LeastSquaresOptions::default()).unwrap();
        let e = rel(&ls.params, &beta_true);
        println!("{}: least squares β relative error {e:.2e}", model.name);
        assert!(e < 1e-6);
        let wrong: Vec<f64> = theta_true.iter().map(|t| 1.3 * t).collect();
        for (name, prior) in [("model", None), ("1.3 x model", Some(&wrong[..]))] {
            let est = identify_consistent(
                &model,
                &ro,
                Some(&bp),
                &q,
                &qd,
                &qdd,
                &tau,
                prior,
                &ConsistentOptions::default(),
            )
            .unwrap();
            let e = rel(&est.beta, &beta_true);
            println!(
                "{} prior {name}: constrained β relative error {e:.2e} ({:?}, polished {}, active {:?})",
                model.name, est.status, est.polished, est.active_bodies
            );
            assert!(e < 1e-6, "{} prior {name}: {e}", model.name);
            assert_consistent(&model, &est, name);
            if prior.is_none() {
                assert_eq!(est.status, SolveStatus::UnconstrainedOptimal);
                assert!(rel(&est.theta, &theta_true) < 1e-9);
            }
        }
    }
}

/// Friction columns: with the joints' true Coulomb friction zero and viscous
/// friction small, noisy least squares estimates some negative friction; the
/// constrained estimate keeps every friction ≥ 0 with those at 0 reported
/// active.
#[test]
fn friction_stays_non_negative() {
    let model = holodyn::robots::puma560();
    let n = model.n();
    let ro = RegressorOptions {
        viscous: true,
        coulomb: true,
        armature: false,
    };
    let fv = [0.02, 0.0, 0.01, 0.0, 0.005, 0.0];
    let theta_true = parameters_with_extras(&model, &ro, &fv, &[0.0; 6], &[0.0; 6]).unwrap();
    let (q, qd, qdd) = log(&model, 60, 3);
    let a = stacked_regressor(&model, &q, &qd, &qdd, &ro).unwrap();
    let tau: Vec<f64> = (&a * DVector::from_column_slice(&theta_true)).iter().copied().collect();
    let mut rng = SplitMix64::new(11);
    let noisy: Vec<f64> = tau.iter().map(|t| t + 0.2 * rng.normal()).collect();
    let ridge = LeastSquaresOptions {
        weights: None,
        ridge: 1e-6,
    };
    let full = identify_full(&model, &ro, &q, &qd, &qdd, &noisy, &theta_true, &ridge).unwrap();
    let negative: Vec<usize> = (10 * n..12 * n).filter(|&k| full.params[k] < 0.0).collect();
    println!("least squares: negative friction at {negative:?}");
    assert!(!negative.is_empty());
    let est = identify_consistent(
        &model,
        &ro,
        None,
        &q,
        &qd,
        &qdd,
        &noisy,
        None,
        &ConsistentOptions::default(),
    )
    .unwrap();
    assert_consistent(&model, &est, "friction");
    assert!((10 * n..12 * n).all(|k| est.theta[k] >= 0.0));
    assert!(!est.active_parameters.is_empty());
    let at_zero: Vec<f64> = est.active_parameters.iter().map(|&k| est.theta[k]).collect();
    println!(
        "constrained: {:?}, polished {}, at zero {:?}: {at_zero:?}",
        est.status, est.polished, est.active_parameters
    );
    // active: at 0 exactly when polished, else within the active tolerance
    let scale = (10 * n..12 * n).map(|k| est.theta[k]).fold(1.0, f64::max);
    assert!(est.active_parameters.iter().all(|&k| k >= 10 * n));
    assert!(at_zero.iter().all(|&v| (0.0..=1e-6 * scale).contains(&v)));
    if est.polished {
        assert!(at_zero.iter().all(|&v| v == 0.0));
    }
}
