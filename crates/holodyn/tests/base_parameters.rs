//! Base parameters: counts derived by hand, Y_b β = Y Θ at fresh states,
//! determinism and stability across seeds.

mod common;

use common::{random_chain, random_vec};
use holodyn::base_parameters::{base_parameters, BaseParameterOptions, Unidentifiability};
use holodyn::prng::SplitMix64;
use holodyn::regressor::{regressor_with_options, RegressorOptions};
use holodyn::robots::{planar, puma560, PlanarLink};
use holodyn::spatial::Vec3;
use holodyn::{Data, Model};
use nalgebra::{DMatrix, DVector};

fn planar2(gravity: Option<Vec3>) -> Model {
    planar(&[PlanarLink::rod(0.7, 2.0), PlanarLink::rod(0.5, 1.3)], gravity).unwrap()
}

/// Y_b β = Y Θ at fresh random states (Slotine–Li form, q̇_r ≠ q̇).
fn check_reduction(model: &Model, opts: &RegressorOptions, seed: u64) {
    let bp = base_parameters(
        model,
        &BaseParameterOptions {
            regressor: *opts,
            ..Default::default()
        },
    )
    .unwrap();
    let n = model.n();
    let p = opts.columns(n);
    let mut rng = SplitMix64::new(seed);
    let theta = random_vec(&mut rng, p, 1.0);
    let beta = bp.beta(&theta).unwrap();
    let mut data = Data::new(model);
    let mut y = DMatrix::zeros(n, p);
    let mut yb = DMatrix::zeros(n, bp.rank);
    for _ in 0..10 {
        let (q, qd, qd_r, qdd_r) = (
            random_vec(&mut rng, n, 3.0),
            random_vec(&mut rng, n, 2.0),
            random_vec(&mut rng, n, 2.0),
            random_vec(&mut rng, n, 5.0),
        );
        regressor_with_options(model, &mut data, &q, &qd, &qd_r, &qdd_r, opts, &mut y).unwrap();
        bp.select_columns(&y, &mut yb).unwrap();
        let full = &y * DVector::from_column_slice(&theta);
        let red = &yb * DVector::from_column_slice(&beta);
        let scale = 1.0 + full.amax();
        assert!(
            (full - red).amax() < 1e-8 * scale,
            "{}: Y_b beta != Y theta",
            model.name
        );
    }
}

#[test]
fn planar_two_link_count_matches_derivation() {
    // robots::planar: both joints revolute about z (parallel), first joint frame at the world
    // origin, bodies with full 3-D inertias, gravity −9.81 y (a vertical plane).
    // Body 1 only rotates about the fixed z axis: τ feels Izz1 (inertia about the axis) and,
    // through gravity in the plane, mcx1, mcy1. m1 (origin fixed), mcz1 (moment arm along z),
    // Ixx1, Ixy1, Iyy1, Ixz1, Iyz1 (no moment about z) do nothing: 7 zero columns.
    // Body 2 rotates about z too: mcx2, mcy2, Izz2 act; mcz2 and the other five inertias
    // do nothing: 6 zero columns. m2 acts like a point mass at the origin of frame 2, which
    // is fixed on link 1 at (l1, 0, 0): it only adds m2·l1² to Izz1 and m2·l1 to mcx1.
    // Base parameters: Izz1 + m2 l1², mcx1 + m2 l1, mcy1, mcx2, mcy2, Izz2 → 6.
    // Without gravity mcx1 and mcy1 (with m2 l1) disappear from τ → 4.
    let bp = base_parameters(&planar2(None), &BaseParameterOptions::default()).unwrap();
    assert_eq!(bp.rank, 6, "{}", bp.summary());
    let zero: Vec<&str> = bp
        .unidentifiable
        .iter()
        .filter(|u| u.kind == Unidentifiability::NoEffect)
        .map(|u| u.name.as_str())
        .collect();
    assert_eq!(
        zero,
        [
            "link1.m",
            "link1.mcz",
            "link1.Ixx",
            "link1.Ixy",
            "link1.Iyy",
            "link1.Ixz",
            "link1.Iyz",
            "link2.mcz",
            "link2.Ixx",
            "link2.Ixy",
            "link2.Iyy",
            "link2.Ixz",
            "link2.Iyz"
        ]
    );
    let regrouped: Vec<&str> = bp
        .unidentifiable
        .iter()
        .filter(|u| u.kind == Unidentifiability::Regrouped)
        .map(|u| u.name.as_str())
        .collect();
    assert_eq!(regrouped.len(), 1, "{}", bp.summary());
    assert!(["link1.Izz", "link1.mcx", "link2.m"].contains(&regrouped[0]));
    // β carries the l1 combinations: the m2 direction (m2 = 1, Izz1 = −l1², mcx1 = −l1) is invisible
    let l1 = 0.7;
    let mut dir = vec![0.0; 20];
    dir[10] = 1.0;
    dir[9] = -l1 * l1;
    dir[1] = -l1;
    assert!(
        bp.beta(&dir).unwrap().iter().all(|b| b.abs() < 1e-9),
        "{}",
        bp.summary()
    );

    let bp0 = base_parameters(&planar2(Some(Vec3::zeros())), &BaseParameterOptions::default()).unwrap();
    assert_eq!(bp0.rank, 4, "{}", bp0.summary());
    check_reduction(&planar2(None), &RegressorOptions::default(), 1);
}

#[test]
fn puma560_count_is_stable_and_reduction_exact() {
    let model = puma560();
    let ranks: Vec<usize> = [1u64, 2, 3]
        .iter()
        .map(|&seed| {
            base_parameters(
                &model,
                &BaseParameterOptions {
                    seed,
                    ..Default::default()
                },
            )
            .unwrap()
            .rank
        })
        .collect();
    assert!(ranks.iter().all(|&r| r == ranks[0]), "ranks {ranks:?}");
    // regression guard on the numerical count (60 parameters, 11 without effect, 13 regrouped)
    assert_eq!(ranks[0], 36);
    // first link: only the inertia about the fixed axis 1 (Izz1) is seen; all else of link 1 is zero
    let bp = base_parameters(&model, &BaseParameterOptions::default()).unwrap();
    println!("{}", bp.summary());
    let zero_link1 = bp
        .unidentifiable
        .iter()
        .filter(|u| u.kind == Unidentifiability::NoEffect && u.name.starts_with("link1."))
        .count();
    assert_eq!(zero_link1, 9, "{}", bp.summary());
    check_reduction(&model, &RegressorOptions::default(), 2);
    check_reduction(&model, &RegressorOptions::ALL, 3);
    // deterministic for a given seed
    assert_eq!(bp, base_parameters(&model, &BaseParameterOptions::default()).unwrap());
}

#[test]
fn random_chain_reduction_with_friction() {
    let model = random_chain(7, Some(3), 11);
    let plain = base_parameters(&model, &BaseParameterOptions::default()).unwrap();
    let all = base_parameters(
        &model,
        &BaseParameterOptions {
            regressor: RegressorOptions::ALL,
            ..Default::default()
        },
    )
    .unwrap();
    println!("random7: rank {} (with friction/armature {})", plain.rank, all.rank);
    // friction columns are never regrouped; joint 1's armature merges with link 1's inertia about axis 1
    assert_eq!(all.rank, plain.rank + 3 * 7 - 1, "{}", all.summary());
    check_reduction(&model, &RegressorOptions::default(), 4);
    check_reduction(&model, &RegressorOptions::ALL, 5);
}
