//! [P3]: Y(q, q̇, q̇_r, q̈_r) Θ = M q̈_r + C(q, q̇) q̇_r + G, checked against the
//! independent mass-matrix / Coriolis-matrix / gravity routines.

mod common;

use common::{max_abs, random_chain, random_vec};
use holodyn::dynamics::{coriolis_matrix, gravity, mass_matrix, rnea, rnea_reference};
use holodyn::prng::SplitMix64;
use holodyn::regressor::{
    joint_torque_regressor, joint_torque_regressor_batch, parameters_with_extras, regressor, regressor_batch,
    regressor_transpose_mul, regressor_with_options, RegressorOptions,
};
use holodyn::robots::{planar, puma560, PlanarLink};
use holodyn::{Data, Model};
use nalgebra::{DMatrix, DVector};

fn models() -> Vec<Model> {
    vec![
        planar(&[PlanarLink::rod(0.7, 2.0), PlanarLink::rod(0.5, 1.3)], None).unwrap(),
        puma560(),
        random_chain(7, Some(3), 11),
    ]
}

fn y_times(y: &DMatrix<f64>, theta: &[f64]) -> Vec<f64> {
    (y * DVector::from_column_slice(theta)).as_slice().to_vec()
}

#[test]
fn regressor_equals_mass_coriolis_gravity() {
    let mut rng = SplitMix64::new(1);
    for model in models() {
        let n = model.n();
        let mut data = Data::new(&model);
        let theta = model.parameters();
        let mut y = DMatrix::zeros(n, 10 * n);
        let (mut m, mut c) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        let mut g = vec![0.0; n];
        for _ in 0..20 {
            let q = random_vec(&mut rng, n, 3.0);
            let qd = random_vec(&mut rng, n, 2.0);
            let qd_r = random_vec(&mut rng, n, 2.0);
            let qdd_r = random_vec(&mut rng, n, 3.0);
            regressor(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut y).unwrap();
            mass_matrix(&model, &mut data, &q, &mut m).unwrap();
            coriolis_matrix(&model, &mut data, &q, &qd, &mut c).unwrap();
            gravity(&model, &mut data, &q, &mut g).unwrap();
            let want = &m * DVector::from_column_slice(&qdd_r)
                + &c * DVector::from_column_slice(&qd_r)
                + DVector::from_column_slice(&g);
            let got = y_times(&y, &theta);
            let scale = 1.0 + max_abs(want.as_slice());
            for i in 0..n {
                assert!(
                    (got[i] - want[i]).abs() < 1e-10 * scale,
                    "{}: row {i}: Y Θ = {} vs M q̈_r + C q̇_r + G = {}",
                    model.name,
                    got[i],
                    want[i]
                );
            }
            // the companion reference pass gives the same torque
            let mut tau = vec![0.0; n];
            rnea_reference(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut tau).unwrap();
            for i in 0..n {
                assert!(
                    (got[i] - tau[i]).abs() < 1e-10 * scale,
                    "{}: rnea_reference row {i}",
                    model.name
                );
            }
        }
    }
}

#[test]
fn joint_torque_regressor_equals_rnea() {
    let mut rng = SplitMix64::new(2);
    for model in models() {
        let n = model.n();
        let mut data = Data::new(&model);
        let theta = model.parameters();
        let mut y = DMatrix::zeros(n, 10 * n);
        let mut tau = vec![0.0; n];
        for _ in 0..20 {
            let q = random_vec(&mut rng, n, 3.0);
            let qd = random_vec(&mut rng, n, 2.0);
            let qdd = random_vec(&mut rng, n, 3.0);
            joint_torque_regressor(&model, &mut data, &q, &qd, &qdd, &mut y).unwrap();
            rnea(&model, &mut data, &q, &qd, &qdd, &mut tau).unwrap();
            let got = y_times(&y, &theta);
            let scale = 1.0 + max_abs(&tau);
            for i in 0..n {
                assert!((got[i] - tau[i]).abs() < 1e-10 * scale, "{}: row {i}", model.name);
            }
            // upper block-triangular: joint k feels no parameter of bodies before k
            for k in 0..n {
                for c in 0..10 * k {
                    assert_eq!(y[(k, c)], 0.0);
                }
            }
        }
    }
}

#[test]
fn regressor_is_linear_in_parameters_for_other_models() {
    // Y depends on kinematics only: Y Θ' must equal the model side for any Θ' (here random)
    let mut rng = SplitMix64::new(3);
    let model = random_chain(7, Some(3), 11);
    let n = model.n();
    let theta2 = random_vec(&mut rng, 10 * n, 1.0);
    let other = model.with_parameters_unchecked(&theta2).unwrap(); // any Θ, realisable or not
    let mut data = Data::new(&model);
    let mut y = DMatrix::zeros(n, 10 * n);
    let mut tau = vec![0.0; n];
    let (q, qd, qd_r, qdd_r) = (
        random_vec(&mut rng, n, 3.0),
        random_vec(&mut rng, n, 2.0),
        random_vec(&mut rng, n, 2.0),
        random_vec(&mut rng, n, 3.0),
    );
    regressor(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut y).unwrap();
    rnea_reference(&other, &mut data, &q, &qd, &qd_r, &qdd_r, &mut tau).unwrap();
    let got = y_times(&y, &theta2);
    for i in 0..n {
        assert!((got[i] - tau[i]).abs() < 1e-10 * (1.0 + max_abs(&tau)));
    }
}

#[test]
fn batch_matches_single_calls_row_major() {
    let mut rng = SplitMix64::new(4);
    let model = puma560();
    let n = model.n();
    let big_n = 5;
    let mut data = Data::new(&model);
    let qs = random_vec(&mut rng, big_n * n, 3.0);
    let qds = random_vec(&mut rng, big_n * n, 2.0);
    let qd_rs = random_vec(&mut rng, big_n * n, 2.0);
    let qdd_rs = random_vec(&mut rng, big_n * n, 3.0);
    let mut out = vec![f64::NAN; big_n * n * 10 * n];
    regressor_batch(&model, &mut data, &qs, &qds, &qd_rs, &qdd_rs, &mut out).unwrap();
    let mut out_id = vec![f64::NAN; big_n * n * 10 * n];
    joint_torque_regressor_batch(&model, &mut data, &qs, &qds, &qdd_rs, &mut out_id).unwrap();
    let mut y = DMatrix::zeros(n, 10 * n);
    for s in 0..big_n {
        let r = s * n..(s + 1) * n;
        regressor(
            &model,
            &mut data,
            &qs[r.clone()],
            &qds[r.clone()],
            &qd_rs[r.clone()],
            &qdd_rs[r.clone()],
            &mut y,
        )
        .unwrap();
        for k in 0..n {
            for c in 0..10 * n {
                assert_eq!(out[(s * n + k) * 10 * n + c], y[(k, c)]);
            }
        }
        joint_torque_regressor(&model, &mut data, &qs[r.clone()], &qds[r.clone()], &qdd_rs[r], &mut y).unwrap();
        for k in 0..n {
            for c in 0..10 * n {
                assert_eq!(out_id[(s * n + k) * 10 * n + c], y[(k, c)]);
            }
        }
    }
    // shape errors are reported, not panics
    assert!(regressor_batch(&model, &mut data, &qs[..n + 1], &qds, &qd_rs, &qdd_rs, &mut out).is_err());
    assert!(regressor_batch(&model, &mut data, &qs, &qds, &qd_rs, &qdd_rs, &mut out[1..]).is_err());
}

#[test]
fn friction_and_armature_columns() {
    let mut rng = SplitMix64::new(5);
    let model = random_chain(4, Some(1), 7);
    let n = model.n();
    let opts = RegressorOptions::ALL;
    assert_eq!(opts.columns(n), 13 * n);
    let fv = random_vec(&mut rng, n, 1.0);
    let fc = random_vec(&mut rng, n, 1.0);
    let ia = random_vec(&mut rng, n, 1.0);
    let theta = parameters_with_extras(&model, &opts, &fv, &fc, &ia).unwrap();
    let mut data = Data::new(&model);
    let mut y = DMatrix::zeros(n, opts.columns(n));
    let (q, mut qd, qd_r, qdd_r) = (
        random_vec(&mut rng, n, 3.0),
        random_vec(&mut rng, n, 2.0),
        random_vec(&mut rng, n, 2.0),
        random_vec(&mut rng, n, 3.0),
    );
    qd[2] = 0.0; // sign(0) = 0
    regressor_with_options(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &opts, &mut y).unwrap();
    let mut tau = vec![0.0; n];
    rnea_reference(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut tau).unwrap();
    let got = y_times(&y, &theta);
    for i in 0..n {
        let sign = if qd[i] > 0.0 {
            1.0
        } else if qd[i] < 0.0 {
            -1.0
        } else {
            0.0
        };
        let want = tau[i] + fv[i] * qd[i] + fc[i] * sign + ia[i] * qdd_r[i];
        assert!((got[i] - want).abs() < 1e-10 * (1.0 + want.abs()));
    }
    // only the viscous block: 11n columns
    let only_v = RegressorOptions {
        viscous: true,
        ..Default::default()
    };
    let mut yv = DMatrix::zeros(n, 11 * n);
    regressor_with_options(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &only_v, &mut yv).unwrap();
    for k in 0..n {
        assert_eq!(yv[(k, 10 * n + k)], qd[k]);
    }
    // wrong output shape is an error
    assert!(regressor_with_options(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &opts, &mut yv).is_err());
}

#[test]
fn swapped_column_breaks_the_identity() {
    // the check above can fail: a regressor with two columns swapped misses YΘ
    let mut rng = SplitMix64::new(6);
    let model = puma560();
    let n = model.n();
    let mut data = Data::new(&model);
    let mut y = DMatrix::zeros(n, 10 * n);
    let (q, qd, qd_r, qdd_r) = (
        random_vec(&mut rng, n, 3.0),
        random_vec(&mut rng, n, 2.0),
        random_vec(&mut rng, n, 2.0),
        random_vec(&mut rng, n, 3.0),
    );
    regressor(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut y).unwrap();
    y.swap_columns(14, 19); // link2.Ixx <-> link2.Izz
    let mut tau = vec![0.0; n];
    rnea_reference(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut tau).unwrap();
    let got = y_times(&y, &model.parameters());
    let err = (0..n).map(|i| (got[i] - tau[i]).abs()).fold(0.0, f64::max);
    assert!(err > 1e-3, "swapped columns went unnoticed (err {err})");
}

/// The O(n) Yᵀ u (block i = A_iᵀ U_i, U_i the body velocity of the joint
/// rates u) equals the explicit regressor's transpose times u, on random
/// states of a planar arm, the PUMA 560, the UR5, the Panda (n = 7) and a
/// random chain with a prismatic joint.
#[test]
fn regressor_transpose_mul_equals_explicit_product() {
    let mut rng = SplitMix64::new(16);
    let mut robots = models();
    for (name, m) in [("UR5", common::ur5()), ("Panda", common::panda())] {
        match m {
            Some(m) => robots.push(m),
            None => eprintln!("note: example-robot-data not found, {name} skipped"),
        }
    }
    for model in robots {
        let n = model.n();
        let mut data = Data::new(&model);
        let mut y = DMatrix::zeros(n, 10 * n);
        let mut fast = vec![0.0; 10 * n];
        for _ in 0..20 {
            let q = random_vec(&mut rng, n, 3.0);
            let qd = random_vec(&mut rng, n, 2.0);
            let qd_r = random_vec(&mut rng, n, 2.0);
            let qdd_r = random_vec(&mut rng, n, 4.0);
            let u = random_vec(&mut rng, n, 1.5);
            regressor(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &mut y).unwrap();
            let explicit = y.transpose() * DVector::from_column_slice(&u);
            regressor_transpose_mul(&model, &mut data, &q, &qd, &qd_r, &qdd_r, &u, &mut fast).unwrap();
            let scale = max_abs(explicit.as_slice());
            let err = fast
                .iter()
                .zip(explicit.iter())
                .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
            assert!(
                err <= 1e-12 * scale,
                "n = {n}: |Yᵀu − fast| = {err:.3e}, |Yᵀu| = {scale:.3e}"
            );
        }
        // shapes are checked, and the output is not read
        let mut short = vec![f64::NAN; 10 * n - 1];
        let q = vec![0.0; n];
        assert!(regressor_transpose_mul(&model, &mut data, &q, &q, &q, &q, &q, &mut short).is_err());
        let mut out = vec![f64::NAN; 10 * n];
        assert!(regressor_transpose_mul(&model, &mut data, &q, &q, &q, &q, &q[..n - 1], &mut out).is_err());
        regressor_transpose_mul(&model, &mut data, &q, &q, &q, &q, &q, &mut out).unwrap();
        assert!(out.iter().all(|x| *x == 0.0), "u = 0 gives Yᵀu = 0");
    }
}
