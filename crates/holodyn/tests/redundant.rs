//! The constraint-space model of arms whose joint count differs from the task
//! dimension: coordinate selection (J_c = P J_φ J_a) and null-space rows
//! (J_ext = [J_c; Z]). On the Franka Panda (n = 7) on a plane, sphere and
//! cylinder (k = 6, one null row) and on a plane with the yaw free (k = 5, two
//! null rows), a planar 4-link arm on a line and a circle (k = 2 or 3), the
//! 5-joint SO-100 on a plane with one tilt free (k = n = 5), and a random
//! 9-joint chain (three null rows): [P1]–[P3], (12) for the selected rows,
//! (25), J̇_ext and the velocities against finite differences, Z against the
//! generalised cross product, smoothness of Z along a long path, rank loss
//! reported as singular, and bad selections.
//!
//! The Panda and the SO-100 come from example-robot-data (skipped with a note
//! when it is not installed; `pip install ".[test]"` installs it).

use std::sync::Arc;

use holodyn::constraint::{
    e_f, wrap_angle, ConstraintSpace, Cylinder, FnSurface, IkOptions, NullSpaceOptions, PlanarCircle, PlanarLine,
    Plane, SpaceOptions, Sphere, Surface,
};
use holodyn::kinematics::forward_kinematics;
use holodyn::prng::SplitMix64;
use holodyn::robots::{planar, puma560, PlanarLink};
use holodyn::{Data, Error, Model, TaskSpace};
use nalgebra::{DMatrix, DVector};

mod common;

const H: f64 = 1e-6;

struct Case {
    label: String,
    model: Model,
    surface: Arc<dyn Surface>,
    options: SpaceOptions,
    /// A configuration on the surface.
    q: Vec<f64>,
}

impl Case {
    /// Projects `q0` onto the surface; with two or more null rows the
    /// reference posture is fixed at the result, so that evaluations at nearby
    /// states (finite differences) share one Z(q).
    fn new(label: &str, model: Model, surface: Arc<dyn Surface>, controlled: Option<Vec<usize>>, q0: &[f64]) -> Case {
        let mut options = SpaceOptions {
            controlled,
            ..Default::default()
        };
        let mut cs = ConstraintSpace::with_options(&model, surface.clone(), &options)
            .unwrap_or_else(|e| panic!("{label}: with_options: {e}"));
        let mut data = Data::new(&model);
        let q = cs
            .project(&model, &mut data, q0, IkOptions::default())
            .unwrap_or_else(|e| panic!("{label}: projection onto the surface: {e}"))
            .q;
        if cs.null_dim() >= 2 {
            options.null_space = NullSpaceOptions {
                reference: Some(q.clone()),
            };
        }
        Case {
            label: label.into(),
            model,
            surface,
            options,
            q,
        }
    }

    fn space(&self) -> ConstraintSpace {
        ConstraintSpace::with_options(&self.model, self.surface.clone(), &self.options).unwrap()
    }

    fn evaluated(&self, q: &[f64], qd: &[f64]) -> ConstraintSpace {
        let mut cs = self.space();
        let mut data = Data::new(&self.model);
        cs.update(&self.model, &mut data, q, qd)
            .unwrap_or_else(|e| panic!("{}: update failed: {e}", self.label));
        cs
    }

    /// A random state near the case's configuration.
    fn state(&self, rng: &mut SplitMix64) -> (Vec<f64>, Vec<f64>) {
        let n = self.model.n();
        let q = self.q.iter().map(|v| v + rng.uniform(-0.02, 0.02)).collect();
        let qd = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
        (q, qd)
    }
}

fn ee(model: &Model, q: &[f64]) -> [f64; 3] {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    data.ee.pos.into()
}

fn off(a: [f64; 3], d: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]]
}

fn planar_links() -> [PlanarLink; 4] {
    [
        PlanarLink::rod(0.8, 2.0),
        PlanarLink::rod(0.6, 1.5),
        PlanarLink::rod(0.5, 1.0),
        PlanarLink::rod(0.4, 0.6),
    ]
}

fn planar4() -> Model {
    planar(&planar_links(), None).unwrap()
}

const PLANAR4_Q: [f64; 4] = [0.3, 0.6, -0.4, 0.5];
/// The Panda with the tool pointing down in front of it.
const PANDA_Q: [f64; 7] = [0.1, -0.3, 0.1, -2.2, 0.1, 2.0, 0.8];
/// The SO-100 with the tool pointing down, arm along −y.
const SO100_Q: [f64; 5] = [-0.08, 0.81, -0.62, 0.92, -1.47];

fn planar4_cases() -> Vec<Case> {
    let model = planar4();
    let e = ee(&model, &PLANAR4_Q);
    let nrm = [0.3, 1.0];
    let mut out = Vec::new();
    for task in [TaskSpace::PlanarXY, TaskSpace::PlanarXYPhi] {
        let tag = if task == TaskSpace::PlanarXY { "xy" } else { "xy_phi" };
        let line = PlanarLine::new([e[0] + 0.03 * nrm[0], e[1] + 0.03 * nrm[1]], nrm, task).unwrap();
        let circle = PlanarCircle::new([e[0] + 0.33 * 0.8, e[1] - 0.33 * 0.6], 0.3, task).unwrap();
        out.push(Case::new(
            &format!("planar4/line/{tag}"),
            model.clone(),
            Arc::new(line),
            None,
            &PLANAR4_Q,
        ));
        out.push(Case::new(
            &format!("planar4/circle/{tag}"),
            model.clone(),
            Arc::new(circle),
            None,
            &PLANAR4_Q,
        ));
    }
    out
}

fn panda_cases(panda: &Model) -> Vec<Case> {
    let e = ee(panda, &PANDA_Q);
    let plane: Arc<dyn Surface> = Arc::new(Plane::new(off(e, [0.0, 0.0, 1.0], -0.02), [0.0, 0.2, 1.0]).unwrap());
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new(off(e, [0.6, 0.0, -0.8], 0.33), 0.3).unwrap());
    let cylinder: Arc<dyn Surface> =
        Arc::new(Cylinder::new(off(e, [0.0, 0.0, -1.0], 0.23), [0.0, 1.0, 0.1], 0.2).unwrap());
    vec![
        Case::new("panda/plane", panda.clone(), plane.clone(), None, &PANDA_Q),
        Case::new("panda/sphere", panda.clone(), sphere, None, &PANDA_Q),
        Case::new("panda/cylinder", panda.clone(), cylinder, None, &PANDA_Q),
        // yaw α (coordinate 3) free: k = 5, two null rows
        Case::new(
            "panda/plane/yaw-free",
            panda.clone(),
            plane,
            Some(vec![0, 1, 2, 4, 5]),
            &PANDA_Q,
        ),
    ]
}

fn so100_case(so: &Model) -> Case {
    let e = ee(so, &SO100_Q);
    let plane: Arc<dyn Surface> = Arc::new(Plane::new(off(e, [0.0, 0.0, 1.0], -0.01), [0.0, 0.0, 1.0]).unwrap());
    // tool down: the wrist roll turns the yaw α; β (the tilt across the arm's
    // plane, about world y here) is what five joints cannot also hold
    Case::new(
        "so100/plane/beta-free",
        so.clone(),
        plane,
        Some(vec![0, 1, 2, 3, 5]),
        &SO100_Q,
    )
}

const PUMA_Q: [f64; 6] = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];

fn random9_case() -> Case {
    let model = common::random_chain(9, Some(4), 41);
    let q0: Vec<f64> = (0..9).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
    let e = ee(&model, &q0);
    let plane: Arc<dyn Surface> = Arc::new(Plane::new(off(e, [0.0, 0.0, 1.0], -0.01), [0.2, -0.1, 1.0]).unwrap());
    Case::new("random9/plane", model, plane, None, &q0)
}

/// Every case; the ones needing example-robot-data only when it is there.
fn cases() -> Vec<Case> {
    let mut out = planar4_cases();
    out.push(random9_case());
    match (common::panda(), common::so100()) {
        (Some(panda), Some(so)) => {
            out.extend(panda_cases(&panda));
            out.push(so100_case(&so));
        }
        _ => eprintln!("note: example-robot-data not found; Panda and SO-100 cases skipped"),
    }
    out
}

fn along(q: &[f64], qd: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(qd).map(|(a, b)| a + h * b).collect()
}

fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / a.norm().max(b.norm()).max(1e-300)
}

#[test]
fn the_cases_have_the_intended_shapes() {
    for case in cases() {
        let cs = case.evaluated(&case.q, &vec![0.1; case.model.n()]);
        let (n, k) = (case.model.n(), cs.k());
        let expect = match case.label.as_str() {
            "planar4/line/xy" | "planar4/circle/xy" => (2, 2),
            "planar4/line/xy_phi" | "planar4/circle/xy_phi" => (3, 1),
            "random9/plane" => (6, 3),
            "panda/plane" | "panda/sphere" | "panda/cylinder" => (6, 1),
            "panda/plane/yaw-free" => (5, 2),
            "so100/plane/beta-free" => (5, 0),
            other => panic!("unknown case {other}"),
        };
        assert_eq!((k, cs.null_dim()), expect, "{}", case.label);
        assert_eq!(cs.j_c().shape(), (n, n));
        assert_eq!(cs.x_c().len(), k);
        assert_eq!(cs.x_c_dot().len(), n);
        assert_eq!(cs.nu().len(), n - k);
        assert_eq!(cs.x_free().len(), cs.dim() - k);
        assert_eq!(cs.z().shape(), (n - k, n));
        // on the surface after the projection
        assert!(
            cs.x_f().iter().all(|x| x.abs() < 1e-10),
            "{}: x_f {:?}",
            case.label,
            cs.x_f()
        );
    }
}

#[test]
fn p1_extended_mass_matrix_is_symmetric_positive_definite() {
    let mut rng = SplitMix64::new(13);
    for case in cases() {
        for _ in 0..4 {
            let (q, qd) = case.state(&mut rng);
            let cs = case.evaluated(&q, &qd);
            let mc = cs.m_c();
            assert_eq!(mc, &mc.transpose(), "{}: M_ext not symmetric", case.label);
            let eig = mc.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "{}: M_ext eigenvalues {eig}", case.label);
            // the congruence of M: J_extᵀ M_ext J_ext = M
            let back = cs.j_c().transpose() * mc * cs.j_c();
            assert!(rel_err(&back, cs.joint_mass_matrix()) < 1e-10, "{}", case.label);
        }
    }
}

#[test]
fn p2_m_ext_dot_minus_2c_ext_is_skew_symmetric() {
    let mut rng = SplitMix64::new(17);
    for case in cases() {
        for _ in 0..3 {
            let (q, qd) = case.state(&mut rng);
            let cs = case.evaluated(&q, &qd);
            let mp = case.evaluated(&along(&q, &qd, H), &qd).m_c().clone();
            let mm = case.evaluated(&along(&q, &qd, -H), &qd).m_c().clone();
            let mc_dot = (mp - mm) / (2.0 * H);
            let nmat = &mc_dot - cs.c_c() * 2.0;
            let sym = (&nmat + nmat.transpose()).norm();
            let scale = mc_dot.norm().max(cs.c_c().norm());
            assert!(
                sym < 1e-6 * scale,
                "{}: |N + N^T| = {sym:.3e}, scale {scale:.3e}",
                case.label
            );
        }
    }
}

#[test]
fn p3_extended_regressor_matches_model_side_and_inverse_dynamics() {
    let mut rng = SplitMix64::new(19);
    for case in cases() {
        let n = case.model.n();
        let theta = DVector::from_vec(case.model.parameters());
        for _ in 0..2 {
            let (q, qd) = case.state(&mut rng);
            let mut cs = case.space();
            let mut data = Data::new(&case.model);
            cs.update(&case.model, &mut data, &q, &qd).unwrap();
            let xd_r: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let xdd_r: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            cs.update_regressor(&case.model, &mut data, &xd_r, &xdd_r).unwrap();
            let lhs = cs.y_c() * &theta;
            let mut rhs = vec![0.0; n];
            cs.reference_force(&xd_r, &xdd_r, &mut rhs).unwrap();
            let rhs = DVector::from_vec(rhs);
            let err = (&lhs - &rhs).norm() / rhs.norm().max(1.0);
            assert!(
                err < 1e-9,
                "{}: Y_ext Theta vs M_ext Xdd + C_ext Xd + G_ext: {err:.3e}",
                case.label
            );

            // along the actual motion, [Ẋ_c; ν] and its derivative J_ext q̈ + J̇_ext q̇:
            // Ȳ_ext Θ = J_ext⁻ᵀ τ with τ from the joint-space inverse dynamics (RNEA)
            let qdd: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let xd = cs.x_c_dot().to_vec();
            let xdd = cs.j_c() * DVector::from_column_slice(&qdd) + cs.j_c_dot() * DVector::from_column_slice(&qd);
            cs.update_regressor(&case.model, &mut data, &xd, xdd.as_slice())
                .unwrap();
            for i in 0..n {
                assert!(
                    (cs.qd_r()[i] - qd[i]).abs() < 1e-9 * (1.0 + qd[i].abs()),
                    "{}: qd_r",
                    case.label
                );
                assert!(
                    (cs.qdd_r()[i] - qdd[i]).abs() < 1e-8 * (1.0 + qdd[i].abs()),
                    "{}: qdd_r",
                    case.label
                );
            }
            let tau = case.model.rnea(&q, &qd, &qdd).unwrap();
            let f = cs.force_from_torque_vec(&tau).unwrap();
            let y = cs.y_c() * &theta;
            let err = (&y - DVector::from_vec(f.clone())).norm() / DVector::from_vec(f).norm().max(1.0);
            assert!(err < 1e-9, "{}: Y_ext Theta vs J_ext^-T tau: {err:.3e}", case.label);
        }
    }
}

/// Ȳ_c entry by entry against J_c⁻ᵀ Y with Y the joint-space regressor formed
/// explicitly (Ȳ_c is computed row by row without Y): a check of every
/// column, not only of Ȳ_c Θ as [P3] is.
#[test]
fn the_constraint_regressor_is_jc_inv_transpose_times_the_joint_regressor() {
    let mut rng = SplitMix64::new(29);
    // besides the redundant arms: the non-redundant PUMA, planar arms of n = 2
    // and 3, random chains of n = 6 (a prismatic joint) and 8, so that every
    // size path of the kernel runs
    let mut all = cases();
    let puma = puma560();
    let e = ee(&puma, &PUMA_Q);
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new(off(e, [0.8, 0.6, 0.0], 0.33), 0.3).unwrap());
    all.push(Case::new("puma/sphere", puma, sphere, None, &PUMA_Q));
    for links in [2, 3] {
        let model = planar(&planar_links()[..links], None).unwrap();
        let q0 = &PLANAR4_Q[..links];
        let e = ee(&model, q0);
        let line = PlanarLine::new([e[0] + 0.03 * 0.3, e[1] + 0.03], [0.3, 1.0], TaskSpace::PlanarXY).unwrap();
        all.push(Case::new("planar/line/xy", model, Arc::new(line), None, q0));
    }
    for (n, prismatic, seed) in [(6, Some(2), 47), (8, None, 53)] {
        let model = common::random_chain(n, prismatic, seed);
        let q0: Vec<f64> = (0..n).map(|i| 0.7 + 0.4 * ((i as f64) * 1.3).sin()).collect();
        let e = ee(&model, &q0);
        let plane: Arc<dyn Surface> = Arc::new(Plane::new(off(e, [0.0, 0.0, 1.0], -0.01), [0.1, 0.2, 1.0]).unwrap());
        all.push(Case::new("random/plane", model, plane, None, &q0));
    }
    for case in all {
        let n = case.model.n();
        for _ in 0..3 {
            let (q, qd) = case.state(&mut rng);
            let mut cs = case.space();
            let mut data = Data::new(&case.model);
            cs.update_motion(&case.model, &mut data, &q, &qd).unwrap();
            let xd_r: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let xdd_r: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            cs.update_regressor(&case.model, &mut data, &xd_r, &xdd_r).unwrap();
            let mut y = DMatrix::zeros(n, 10 * n);
            let mut fresh = Data::new(&case.model);
            holodyn::regressor::regressor(&case.model, &mut fresh, &q, &qd, cs.qd_r(), cs.qdd_r(), &mut y).unwrap();
            let want = cs.j_c_inv().transpose() * &y;
            let err = rel_err(cs.y_c(), &want);
            assert!(err < 1e-13, "{}: Y_c vs J_c^-T Y: {err:.3e}", case.label);
            // and per column, so that a small column cannot hide in the norm
            for c in 0..10 * n {
                let (got, exp) = (cs.y_c().column(c), want.column(c));
                let scale = want.norm() / (10.0 * n as f64).sqrt();
                assert!(
                    (got - exp).norm() <= 1e-13 * scale.max(exp.norm()),
                    "{}: column {c}",
                    case.label
                );
            }
        }
    }
}

#[test]
fn orthogonality_12_is_required_of_the_selected_rows_only() {
    let mut rng = SplitMix64::new(11);
    for case in cases() {
        let (q, qd) = case.state(&mut rng);
        let cs = case.evaluated(&q, &qd);
        let j = cs.j_phi();
        for i in 0..cs.m() {
            for &r in &cs.controlled()[cs.m()..] {
                let dot: f64 = (0..cs.dim()).map(|c| j[(i, c)] * j[(r, c)]).sum();
                let scale = j.row(i).norm() * j.row(r).norm();
                assert!(
                    dot.abs() <= 1e-12 * scale,
                    "{}: (12) rows {i}, {r}: {dot:.3e}",
                    case.label
                );
            }
        }
    }
    // a planar [x, y, φ] wall whose angle coordinate leans into the normal:
    // fine while φ is free, an error once it is controlled
    let leaning = || -> Arc<dyn Surface> {
        Arc::new(
            FnSurface::new(
                "leaning phi",
                3,
                1,
                Box::new(|p, x| {
                    x[0] = p[1] - 2.0;
                    x[1] = p[0];
                    x[2] = p[2] + 0.1 * p[1];
                    Ok(())
                }),
                Box::new(|_, j| {
                    j.fill(0.0);
                    j[(0, 1)] = 1.0;
                    j[(1, 0)] = 1.0;
                    j[(2, 2)] = 1.0;
                    j[(2, 1)] = 0.1;
                    Ok(())
                }),
                Box::new(|_, _, jd| {
                    jd.fill(0.0);
                    Ok(())
                }),
            )
            .unwrap()
            .with_angles(&[2])
            .unwrap(),
        )
    };
    let model = planar4();
    let mut data = Data::new(&model);
    let free_phi = SpaceOptions {
        controlled: Some(vec![0, 1]),
        ..Default::default()
    };
    let mut cs = ConstraintSpace::with_options(&model, leaning(), &free_phi).unwrap();
    cs.update(&model, &mut data, &PLANAR4_Q, &[0.1; 4]).unwrap();
    assert_eq!(cs.free(), &[2]);
    let mut cs = ConstraintSpace::with_options(&model, leaning(), &SpaceOptions::default()).unwrap();
    match cs.update(&model, &mut data, &PLANAR4_Q, &[0.1; 4]) {
        Err(Error::Invalid(msg)) => assert!(msg.contains("leaning phi") && msg.contains("(12)"), "{msg}"),
        other => panic!("expected the (12) error, got {other:?}"),
    }
}

#[test]
fn identity_25_the_force_enters_only_the_normal_rows() {
    let mut rng = SplitMix64::new(23);
    for case in cases() {
        for _ in 0..3 {
            let (q, qd) = case.state(&mut rng);
            let cs = case.evaluated(&q, &qd);
            let m = cs.m();
            // J_Ω = J_f J_a from the surface's own rows, not from J_c
            let j_omega = cs.j_phi().rows(0, m) * cs.j_a();
            assert!(rel_err(&j_omega, &cs.j_omega().clone_owned()) < 1e-14, "{}", case.label);
            let lhs = cs.j_c_inv().transpose() * j_omega.transpose();
            let err = (&lhs - e_f(cs.n(), m)).amax();
            assert!(err < 1e-10, "{}: (25) error {err:.3e}", case.label);
        }
    }
}

#[test]
fn velocities_and_j_ext_dot_match_finite_differences() {
    let mut rng = SplitMix64::new(29);
    for case in cases() {
        for _ in 0..3 {
            let (q, qd) = case.state(&mut rng);
            let cs = case.evaluated(&q, &qd);
            let plus = case.evaluated(&along(&q, &qd, H), &qd);
            let minus = case.evaluated(&along(&q, &qd, -H), &qd);
            // controlled and free coordinate rates
            for (r, &c) in cs.controlled().iter().enumerate() {
                let mut d = plus.x_c()[r] - minus.x_c()[r];
                if case.surface.is_angle(c) {
                    d = wrap_angle(d);
                }
                let (fd, v) = (d / (2.0 * H), cs.x_c_dot()[r]);
                assert!(
                    (fd - v).abs() < 1e-7 * (1.0 + v.abs()),
                    "{}: Xdot_c[{r}] {v} vs FD {fd}",
                    case.label
                );
            }
            for (f, &c) in cs.free().iter().enumerate() {
                let mut d = plus.x_free()[f] - minus.x_free()[f];
                if case.surface.is_angle(c) {
                    d = wrap_angle(d);
                }
                let (fd, v) = (d / (2.0 * H), cs.x_free_dot()[f]);
                assert!(
                    (fd - v).abs() < 1e-7 * (1.0 + v.abs()),
                    "{}: free rate {v} vs FD {fd}",
                    case.label
                );
            }
            // ν = Z q̇
            let nu = cs.z() * DVector::from_column_slice(&qd);
            for (a, b) in nu.iter().zip(cs.nu()) {
                assert!((a - b).abs() < 1e-14 * (1.0 + a.abs()), "{}: nu", case.label);
            }
            // J̇_ext = [J̇_c; Ż] is the time derivative of J_ext
            let jd_fd = (plus.j_c() - minus.j_c()) / (2.0 * H);
            let err = (cs.j_c_dot() - &jd_fd).norm() / (1.0 + cs.j_c_dot().norm());
            assert!(err < 1e-6, "{}: J_ext_dot vs FD {err:.3e}", case.label);
            if cs.null_dim() > 0 {
                let zd_fd = (plus.z() - minus.z()) / (2.0 * H);
                let err = (cs.z_dot() - &zd_fd).norm() / (1.0 + cs.z_dot().norm());
                assert!(err < 1e-6, "{}: Z_dot vs FD {err:.3e}", case.label);
            }
        }
    }
}

/// det of the k × k matrix `a` without column `skip`.
fn minor(a: &DMatrix<f64>, skip: usize) -> f64 {
    let (k, n) = a.shape();
    let cols: Vec<usize> = (0..n).filter(|&c| c != skip).collect();
    DMatrix::from_fn(k, k, |i, j| a[(i, cols[j])]).determinant()
}

#[test]
fn null_rows_are_the_generalised_cross_product_or_the_projected_reference() {
    let mut rng = SplitMix64::new(31);
    for case in cases() {
        let (q, qd) = case.state(&mut rng);
        let cs = case.evaluated(&q, &qd);
        let (n, k, r) = (cs.n(), cs.k(), cs.null_dim());
        if r == 0 {
            continue;
        }
        let jc = cs.j_c().rows(0, k).clone_owned();
        let z = cs.z().clone_owned();
        // unit rows in ker J_c
        for j in 0..r {
            assert!((z.row(j).norm() - 1.0).abs() < 1e-14, "{}: |z_{j}|", case.label);
        }
        assert!(
            (&jc * z.transpose()).amax() < 1e-12 * jc.amax(),
            "{}: J_c Z^T",
            case.label
        );
        // the first k columns of J_ext⁻¹ are the pseudo-inverse J_c⁺
        let pinv = jc.clone().pseudo_inverse(1e-14).unwrap();
        let x = cs.j_c_inv().columns(0, k).clone_owned();
        assert!(rel_err(&x, &pinv) < 1e-9, "{}: J_ext^-1[:, :k] vs J_c^+", case.label);
        if r == 1 {
            // N_i = (−1)^{n+i} det(J_c without column i) (1-based), det [J_c; N] = |N|² > 0
            let cross = DVector::from_fn(n, |i, _| {
                let sign = if (n + i + 1) % 2 == 0 { 1.0 } else { -1.0 };
                sign * minor(&jc, i)
            });
            let unit = &cross / cross.norm();
            let err = (z.row(0).transpose() - &unit).amax();
            assert!(
                err < 1e-10,
                "{}: Z vs the generalised cross product: {err:.3e}",
                case.label
            );
            let det = cs.j_c().determinant();
            assert!(
                (det - cross.norm()).abs() < 1e-9 * cross.norm(),
                "{}: det J_ext {det} vs |N|",
                case.label
            );
        } else {
            // at the reference posture Z is an orthonormal basis of ker J_c
            let at_ref = case.evaluated(&case.q, &qd);
            let zr = at_ref.z().clone_owned();
            let gram = &zr * zr.transpose();
            assert!(
                (gram - DMatrix::<f64>::identity(r, r)).amax() < 1e-12,
                "{}: Z Z^T at q_ref",
                case.label
            );
            assert_eq!(at_ref.null_space_reference().unwrap(), &case.q[..]);
        }
    }
}

/// A smooth joint path q(t) = q₀ + Σ a sin(ω t + φ) with its rate.
fn path(q0: &[f64], t: f64, seed: u64, amp: f64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = SplitMix64::new(seed);
    let n = q0.len();
    let (mut q, mut qd) = (q0.to_vec(), vec![0.0; n]);
    for i in 0..n {
        for _ in 0..3 {
            let (a, w, ph) = (rng.uniform(-amp, amp), rng.uniform(0.2, 1.5), rng.uniform(0.0, 6.3));
            q[i] += a * (w * t + ph).sin() - a * ph.sin();
            qd[i] += a * w * (w * t + ph).cos();
        }
    }
    (q, qd)
}

#[test]
fn z_is_smooth_along_a_long_path() {
    // 2000 samples of 5 ms: consecutive Z differ by O(dt) and agree with the
    // trapezoidal integral of Ż to O(dt³); no row ever flips sign
    let dt = 5e-3;
    for case in cases().into_iter().filter(|c| c.label != "so100/plane/beta-free") {
        let mut cs = case.space();
        let mut data = Data::new(&case.model);
        let (mut z_prev, mut zd_prev): (Option<DMatrix<f64>>, Option<DMatrix<f64>>) = (None, None);
        let (mut worst_step, mut worst_trap) = (0.0f64, 0.0f64);
        for i in 0..2000 {
            let (q, qd) = path(&case.q, i as f64 * dt, 99, 0.12);
            cs.update_motion(&case.model, &mut data, &q, &qd)
                .unwrap_or_else(|e| panic!("{} at sample {i}: {e}", case.label));
            let (z, zd) = (cs.z().clone_owned(), cs.z_dot().clone_owned());
            if let (Some(zp), Some(zdp)) = (&z_prev, &zd_prev) {
                let step = (&z - zp).amax();
                let bound = 2.0 * dt * zd.amax().max(zdp.amax()) + 1e-12;
                assert!(
                    step <= bound,
                    "{} at sample {i}: |dZ| = {step:.3e} > {bound:.3e}",
                    case.label
                );
                let trap = (&z - zp - (zd.clone() + zdp) * (0.5 * dt)).amax();
                worst_step = worst_step.max(step);
                worst_trap = worst_trap.max(trap);
                for j in 0..cs.null_dim() {
                    assert!(
                        z.row(j).dot(&zp.row(j)) > 0.99,
                        "{} at sample {i}: row {j} flipped",
                        case.label
                    );
                }
            }
            z_prev = Some(z);
            zd_prev = Some(zd);
        }
        assert!(
            worst_trap < 1e-6,
            "{}: trapezoid residual {worst_trap:.3e} (step {worst_step:.3e})",
            case.label
        );
    }
}

#[test]
fn rank_loss_is_reported_as_singular_with_the_condition_number() {
    // planar 4-link on a wall, straightening to a fully stretched arm: every
    // update until the end is finite or an Error::Singular naming cond(J_ext)
    let model = planar4();
    let wall: Arc<dyn Surface> = Arc::new(PlanarLine::new([2.3, 0.0], [-1.0, 0.0], TaskSpace::PlanarXY).unwrap());
    let mut panda_case = common::panda().map(|p| {
        let e = ee(&p, &PANDA_Q);
        let plane: Arc<dyn Surface> = Arc::new(Plane::new(e, [0.0, 0.0, 1.0]).unwrap());
        (p, plane)
    });
    let mut runs: Vec<(Model, Arc<dyn Surface>, Vec<f64>, Vec<f64>)> =
        vec![(model, wall, vec![0.2, 0.5, -0.4, 0.6], vec![0.2, 0.0, 0.0, 0.0])];
    if let Some((p, plane)) = panda_case.take() {
        // to q = 0: the axes of joints 1, 3 and 5 on one vertical line (J_c of rank 5)
        runs.push((p, plane, PANDA_Q.to_vec(), vec![0.0; 7]));
    }
    for (model, surface, start, end) in runs {
        let n = model.n();
        let mut cs = ConstraintSpace::with_options(&model, surface, &SpaceOptions::default()).unwrap();
        let mut data = Data::new(&model);
        let mut errors = 0;
        for s in 0..=100 {
            let a = s as f64 / 100.0;
            let q: Vec<f64> = start.iter().zip(&end).map(|(x, y)| x + a * (y - x)).collect();
            match cs.update(&model, &mut data, &q, &vec![0.1; n]) {
                Ok(()) => {
                    assert!(
                        cs.m_c().iter().all(|v| v.is_finite()),
                        "{}: non-finite M_ext",
                        model.name
                    );
                    assert!(cs.cond() <= 1e10);
                }
                Err(Error::Singular { what, detail }) => {
                    errors += 1;
                    assert!(what.contains("J_ext"), "{what}");
                    assert!(detail.contains("cond_1(J_ext) = "), "{detail}");
                    assert!(cs.force_from_torque_vec(&vec![0.0; n]).is_err());
                }
                Err(other) => panic!("{}: expected Error::Singular, got {other}", model.name),
            }
        }
        assert!(errors >= 1, "{}: the stretched end must be singular", model.name);
        // and the last step (exactly stretched) is one of them
        let q_end = end.clone();
        assert!(matches!(
            cs.update(&model, &mut data, &q_end, &vec![0.0; n]),
            Err(Error::Singular { .. })
        ));
    }
}

#[test]
fn bad_selections_and_task_mismatches_are_clear_errors() {
    let model = planar4();
    let line: Arc<dyn Surface> = Arc::new(PlanarLine::new([1.0, 1.0], [0.0, 1.0], TaskSpace::PlanarXYPhi).unwrap());
    let err = |controlled: Vec<usize>| -> String {
        let o = SpaceOptions {
            controlled: Some(controlled),
            ..Default::default()
        };
        match ConstraintSpace::with_options(&model, line.clone(), &o) {
            Err(Error::Invalid(msg)) => msg,
            other => panic!("expected Error::Invalid, got {other:?}"),
        }
    };
    let msg = err(vec![1, 2]);
    assert!(
        msg.starts_with("controlled:") && msg.contains("drops normal coordinate 0"),
        "{msg}"
    );
    let msg = err(vec![0, 1, 1]);
    assert!(msg.starts_with("controlled:") && msg.contains("listed twice"), "{msg}");
    let msg = err(vec![0, 3]);
    assert!(
        msg.starts_with("controlled:") && msg.contains("out of range") && msg.contains("3 coordinates"),
        "{msg}"
    );
    let msg = err(vec![0, 2, 1]);
    assert!(msg.starts_with("controlled:") && msg.contains("increasing"), "{msg}");
    // more rows than joints: a 2-link arm on a planar [x, y, φ] wall
    let two = planar(&[PlanarLink::rod(1.0, 1.0), PlanarLink::rod(1.0, 1.0)], None).unwrap();
    let o = SpaceOptions {
        controlled: Some(vec![0, 1, 2]),
        ..Default::default()
    };
    match ConstraintSpace::with_options(&two, line.clone(), &o) {
        Err(Error::Invalid(msg)) => assert!(msg.contains("only n = 2 joints"), "{msg}"),
        other => panic!("{other:?}"),
    }
    // ... and without a selection
    match ConstraintSpace::with_options(&two, line.clone(), &SpaceOptions::default()) {
        Err(Error::Invalid(msg)) => assert!(msg.contains("fewer than the 3 coordinates"), "{msg}"),
        other => panic!("{other:?}"),
    }
    // the square constructor still refuses a redundant arm, with advice
    match ConstraintSpace::new(&model, line.clone()) {
        Err(Error::Invalid(msg)) => assert!(msg.contains("with_options") && msg.contains("n = 4"), "{msg}"),
        other => panic!("{other:?}"),
    }
    // planar surface on a spatial arm, spatial surface on a planar arm
    let puma_line = ConstraintSpace::with_options(&puma560(), line.clone(), &SpaceOptions::default());
    assert!(
        matches!(&puma_line, Err(Error::Invalid(m)) if m.contains("not a planar arm")),
        "{puma_line:?}"
    );
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new([0.0; 3], 1.0).unwrap());
    let p_sphere = ConstraintSpace::with_options(&model, sphere, &SpaceOptions::default());
    assert!(
        matches!(&p_sphere, Err(Error::Invalid(m)) if m.contains("x-y plane")),
        "{p_sphere:?}"
    );
    // a null-space reference needs a null space, of the right length, away from singularities
    let so = SpaceOptions {
        controlled: Some(vec![0, 1]),
        null_space: NullSpaceOptions {
            reference: Some(vec![0.0; 3]),
        },
    };
    match ConstraintSpace::with_options(&model, line.clone(), &so) {
        Err(Error::Shape { name, .. }) => assert_eq!(name, "null_space.reference"),
        other => panic!("{other:?}"),
    }
    let stretched = SpaceOptions {
        controlled: Some(vec![0, 1]),
        null_space: NullSpaceOptions {
            reference: Some(vec![0.0; 4]),
        },
    };
    match ConstraintSpace::with_options(&model, line.clone(), &stretched) {
        Err(Error::Invalid(msg)) => assert!(
            msg.starts_with("null_space.reference") && msg.contains("singular"),
            "{msg}"
        ),
        other => panic!("{other:?}"),
    }
    let square_ref = SpaceOptions {
        controlled: None,
        null_space: NullSpaceOptions {
            reference: Some(vec![0.1; 6]),
        },
    };
    let e = puma560();
    let plane: Arc<dyn Surface> = Arc::new(Plane::new([0.5, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap());
    match ConstraintSpace::with_options(&e, plane, &square_ref) {
        Err(Error::Invalid(msg)) => assert!(msg.contains("no null space"), "{msg}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_reference_is_fixed_at_the_first_evaluation_and_shared_by_clones() {
    let model = planar4();
    let wall: Arc<dyn Surface> = Arc::new(PlanarLine::new([1.5, 0.0], [-1.0, 0.0], TaskSpace::PlanarXY).unwrap());
    let mut cs = ConstraintSpace::with_options(&model, wall.clone(), &SpaceOptions::default()).unwrap();
    assert!(cs.null_space_reference().is_none());
    let mut data = Data::new(&model);
    let (q1, q2) = ([0.2, 0.5, -0.4, 0.6], [0.25, 0.45, -0.35, 0.65]);
    cs.update(&model, &mut data, &q1, &[0.0; 4]).unwrap();
    assert_eq!(cs.null_space_reference().unwrap(), &q1);
    let mut copy = cs.clone();
    cs.update(&model, &mut data, &q2, &[0.1; 4]).unwrap();
    copy.update(&model, &mut data, &q2, &[0.1; 4]).unwrap();
    assert_eq!(cs.z(), copy.z());
    // an explicit reference at q1 gives the same rows
    let at_q1 = SpaceOptions {
        null_space: NullSpaceOptions {
            reference: Some(q1.to_vec()),
        },
        ..Default::default()
    };
    let mut explicit = ConstraintSpace::with_options(&model, wall, &at_q1).unwrap();
    explicit.update(&model, &mut data, &q2, &[0.1; 4]).unwrap();
    assert!((explicit.z() - cs.z()).amax() < 1e-15);
    // forgetting it re-fixes it at the next evaluation: orthonormal there
    cs.clear_null_space_reference();
    cs.update(&model, &mut data, &q2, &[0.1; 4]).unwrap();
    assert_eq!(cs.null_space_reference().unwrap(), &q2);
    let z = cs.z().clone_owned();
    assert!((&z * z.transpose() - DMatrix::<f64>::identity(2, 2)).amax() < 1e-12);
}

#[test]
fn ik_on_redundant_and_selected_arms_reaches_the_controlled_target() {
    let mut rng = SplitMix64::new(37);
    for case in cases() {
        let mut cs = case.space();
        let mut data = Data::new(&case.model);
        cs.update_kinematics(&case.model, &mut data, &case.q).unwrap();
        let mut target = cs.x_c().to_vec();
        for (r, t) in target.iter_mut().enumerate().skip(cs.m()) {
            *t += 0.03 * rng.uniform(-1.0, 1.0) * if cs.row_is_angle(r) { 1.0 } else { 0.5 };
        }
        let guess: Vec<f64> = case.q.iter().map(|v| v + 0.03 * rng.uniform(-1.0, 1.0)).collect();
        let sol = cs
            .solve_ik(&case.model, &mut data, &target, &guess, IkOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", case.label));
        assert!(sol.iterations < 60, "{}: {} iterations", case.label, sol.iterations);
        let check = case.evaluated(&sol.q, &vec![0.0; case.model.n()]);
        for (r, t) in target.iter().enumerate() {
            let d = wrap_angle(check.x_c()[r] - t);
            assert!(d.abs() < 1e-10, "{}: X_c[{r}] off by {d:.3e}", case.label);
        }
    }
}

#[test]
fn with_options_on_a_square_arm_is_the_square_evaluation_bit_for_bit() {
    let puma = puma560();
    let q = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    let qd = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2];
    let e = ee(&puma, &q);
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new(off(e, [0.8, 0.6, 0.0], 0.33), 0.3).unwrap());
    let mut data = Data::new(&puma);
    let mut a = ConstraintSpace::new(&puma, sphere.clone()).unwrap();
    let all = SpaceOptions {
        controlled: Some((0..6).collect()),
        ..Default::default()
    };
    let mut b = ConstraintSpace::with_options(&puma, sphere, &all).unwrap();
    a.update(&puma, &mut data, &q, &qd).unwrap();
    b.update(&puma, &mut data, &q, &qd).unwrap();
    assert_eq!(a.j_c(), b.j_c());
    assert_eq!(a.j_c_inv(), b.j_c_inv());
    assert_eq!(a.j_c_dot(), b.j_c_dot());
    assert_eq!(a.m_c(), b.m_c());
    assert_eq!(a.c_c(), b.c_c());
    assert_eq!(a.g_c(), b.g_c());
    assert_eq!((b.k(), b.null_dim(), b.free().len()), (6, 0, 0));
}
