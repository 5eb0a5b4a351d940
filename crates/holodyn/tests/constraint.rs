//! The constraint-space model (paper Sec. 2.2): surfaces, J_c, M_c, C_c, G_c,
//! Ȳ_c, (12), (25), [P1]–[P3], inverse kinematics and singularities, on the
//! PUMA 560 (plane, sphere, cylinder, edge) and planar 2- and 3-link arms
//! (line, circle).

use std::sync::Arc;

use holodyn::constraint::{
    e_f, project_onto_surface, solve_ik, wrap_angle, ConstraintSpace, Cylinder, Edge, FnSurface, IkOptions,
    PlanarCircle, PlanarLine, Plane, Sphere, Surface,
};
use holodyn::kinematics::forward_kinematics;
use holodyn::robots::{planar, puma560, PlanarLink};
use holodyn::{Data, Error, Model, TaskSpace};
use nalgebra::{DMatrix, DVector};

/// A small deterministic generator (xorshift64*), uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn vec(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| scale * self.next()).collect()
    }
}

struct Case {
    label: &'static str,
    model: Model,
    surface: Arc<dyn Surface>,
    /// A configuration on the surface, found by IK from a nominal guess.
    q: Vec<f64>,
}

fn ee_pos(model: &Model, q: &[f64]) -> [f64; 3] {
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    data.ee.pos.into()
}

fn add(a: [f64; 3], b: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

fn planar2() -> Model {
    planar(&[PlanarLink::rod(1.0, 2.0), PlanarLink::rod(0.8, 1.5)], None).unwrap()
}

fn planar3() -> Model {
    planar(
        &[
            PlanarLink::rod(0.8, 2.0),
            PlanarLink::rod(0.6, 1.5),
            PlanarLink::rod(0.4, 1.0),
        ],
        None,
    )
    .unwrap()
}

const PUMA_Q: [f64; 6] = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let puma = puma560();
    let e = ee_pos(&puma, &PUMA_Q);
    let spatial: Vec<(&'static str, Arc<dyn Surface>)> = vec![
        (
            "puma/plane",
            Arc::new(Plane::new(add(e, [0.0, 0.0, 1.0], -0.03), [0.0, 0.3, 1.0]).unwrap()),
        ),
        (
            "puma/sphere",
            Arc::new(Sphere::new(add(e, [0.8, 0.6, 0.0], 0.33), 0.3).unwrap()),
        ),
        (
            "puma/cylinder",
            Arc::new(Cylinder::new(add(e, [0.6, -0.8, 0.0], 0.23), [0.1, 0.0, 1.0], 0.2).unwrap()),
        ),
        (
            "puma/edge",
            Arc::new(Edge::orthogonal(add(e, [0.0, 0.0, 1.0], 0.02), [1.0, 1.0, 0.2], [0.0, 0.0, 1.0]).unwrap()),
        ),
    ];
    for (label, s) in spatial {
        out.push((label, puma.clone(), s, PUMA_Q.to_vec()));
    }
    for (model, q, tag) in [
        (planar2(), vec![0.4, 1.1], TaskSpace::PlanarXY),
        (planar3(), vec![0.3, 0.9, -0.6], TaskSpace::PlanarXYPhi),
    ] {
        let e = ee_pos(&model, &q);
        let e2 = [e[0], e[1]];
        let n = [0.3, 1.0];
        let line = PlanarLine::new([e2[0] + 0.03 * n[0], e2[1] + 0.03 * n[1]], n, tag).unwrap();
        let circle = PlanarCircle::new([e2[0] + 0.33 * 0.8, e2[1] - 0.33 * 0.6], 0.3, tag).unwrap();
        let (l1, l2) = if tag == TaskSpace::PlanarXY {
            ("planar2/line", "planar2/circle")
        } else {
            ("planar3/line", "planar3/circle")
        };
        out.push((l1, model.clone(), Arc::new(line) as Arc<dyn Surface>, q.clone()));
        out.push((l2, model, Arc::new(circle) as Arc<dyn Surface>, q));
    }
    out.into_iter()
        .map(|(label, model, surface, q0)| {
            let sol = project_onto_surface(&model, surface.clone(), &q0, IkOptions::default())
                .unwrap_or_else(|e| panic!("{label}: IK onto the surface failed: {e}"));
            Case {
                label,
                model,
                surface,
                q: sol.q,
            }
        })
        .collect()
}

/// A random state near the case's configuration on the surface.
fn state(case: &Case, rng: &mut Rng) -> (Vec<f64>, Vec<f64>) {
    let n = case.model.n();
    let q: Vec<f64> = case.q.iter().zip(rng.vec(n, 0.02)).map(|(a, b)| a + b).collect();
    (q, rng.vec(n, 1.0))
}

fn evaluated(case: &Case, q: &[f64], qd: &[f64]) -> ConstraintSpace {
    let mut cs = ConstraintSpace::new(&case.model, case.surface.clone()).unwrap();
    let mut data = Data::new(&case.model);
    cs.update(&case.model, &mut data, q, qd)
        .unwrap_or_else(|e| panic!("{}: update failed: {e}", case.label));
    cs
}

fn along(q: &[f64], qd: &[f64], h: f64) -> Vec<f64> {
    q.iter().zip(qd).map(|(a, b)| a + h * b).collect()
}

fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / a.norm().max(b.norm()).max(1e-300)
}

const H: f64 = 1e-6;
const STATES: usize = 5;

#[test]
fn surface_jacobians_match_finite_differences() {
    let mut rng = Rng(7);
    for case in cases() {
        let s = &case.surface;
        let n = s.dim();
        for _ in 0..STATES {
            let (q, qd) = state(&case, &mut rng);
            let cs = evaluated(&case, &q, &qd);
            let p = cs.p().to_vec();
            let pd = rng.vec(n, 1.0);
            let (mut xp, mut xm) = (vec![0.0; n], vec![0.0; n]);
            let (mut jp, mut jm) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
            let mut j = DMatrix::zeros(n, n);
            let mut jd = DMatrix::zeros(n, n);
            s.eval(&p, &mut xp, &mut j).unwrap();
            s.eval_dot(&p, &pd, &mut jd).unwrap();
            // J_φ column by column
            let mut j_fd = DMatrix::zeros(n, n);
            for k in 0..n {
                let (mut pp, mut pm) = (p.clone(), p.clone());
                pp[k] += H;
                pm[k] -= H;
                s.eval(&pp, &mut xp, &mut jp).unwrap();
                s.eval(&pm, &mut xm, &mut jm).unwrap();
                for i in 0..n {
                    j_fd[(i, k)] = (xp[i] - xm[i]) / (2.0 * H);
                }
            }
            assert!(
                rel_err(&j, &j_fd) < 1e-7,
                "{}: J_phi vs FD {}",
                case.label,
                rel_err(&j, &j_fd)
            );
            // J̇_φ along ṗ
            s.eval(&along(&p, &pd, H), &mut xp, &mut jp).unwrap();
            s.eval(&along(&p, &pd, -H), &mut xm, &mut jm).unwrap();
            let jd_fd = (&jp - &jm) / (2.0 * H);
            let err = (&jd - &jd_fd).norm() / (1.0 + jd.norm());
            assert!(err < 1e-7, "{}: J_phi_dot vs FD {err}", case.label);
        }
    }
}

#[test]
fn orthogonality_condition_12_holds_and_violations_are_reported() {
    let mut rng = Rng(11);
    for case in cases() {
        for _ in 0..STATES {
            let (q, qd) = state(&case, &mut rng);
            let cs = evaluated(&case, &q, &qd);
            let r = case.surface.check_orthogonality(cs.p()).unwrap();
            assert!(r < 1e-12, "{}: (12) residual {r}", case.label);
        }
    }
    // a user surface whose tangential gradient leans into the normal
    let bad = FnSurface::new(
        "leaning wall",
        2,
        1,
        Box::new(|p, x| {
            x[0] = p[1];
            x[1] = p[0] + 0.1 * p[1];
            Ok(())
        }),
        Box::new(|_, j| {
            j.copy_from_slice(&[0.0, 1.0, 1.0, 0.1]);
            Ok(())
        }),
        Box::new(|_, _, jd| {
            jd.fill(0.0);
            Ok(())
        }),
    )
    .unwrap();
    let err = bad.check_orthogonality(&[0.5, 0.5]).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("leaning wall") && msg.contains("(12)"), "{msg}");
    let model = planar2();
    let mut cs = ConstraintSpace::new(&model, Arc::new(bad)).unwrap();
    let mut data = Data::new(&model);
    assert!(matches!(
        cs.update(&model, &mut data, &[0.4, 1.1], &[0.0, 0.0]),
        Err(Error::Invalid(_))
    ));
}

#[test]
fn p1_constraint_mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Rng(13);
    for case in cases() {
        for _ in 0..STATES {
            let (q, qd) = state(&case, &mut rng);
            let cs = evaluated(&case, &q, &qd);
            let mc = cs.m_c();
            assert_eq!(mc, &mc.transpose(), "{}: M_c not symmetric", case.label);
            let eig = mc.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "{}: M_c eigenvalues {eig}", case.label);
            // and it is the congruence of M: J_cᵀ M_c J_c = M
            let back = cs.j_c().transpose() * mc * cs.j_c();
            assert!(rel_err(&back, cs.joint_mass_matrix()) < 1e-10, "{}", case.label);
        }
    }
}

#[test]
fn p2_mc_dot_minus_2cc_is_skew_symmetric() {
    let mut rng = Rng(17);
    for case in cases() {
        for _ in 0..STATES {
            let (q, qd) = state(&case, &mut rng);
            let cs = evaluated(&case, &q, &qd);
            let mp = evaluated(&case, &along(&q, &qd, H), &qd).m_c().clone();
            let mm = evaluated(&case, &along(&q, &qd, -H), &qd).m_c().clone();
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
fn p3_constraint_regressor_matches_model_side() {
    let mut rng = Rng(19);
    for case in cases() {
        let n = case.model.n();
        let theta = DVector::from_vec(case.model.parameters());
        for _ in 0..2 {
            let (q, qd) = state(&case, &mut rng);
            let mut cs = ConstraintSpace::new(&case.model, case.surface.clone()).unwrap();
            let mut data = Data::new(&case.model);
            cs.update(&case.model, &mut data, &q, &qd).unwrap();
            let (xd_r, xdd_r) = (rng.vec(n, 1.0), rng.vec(n, 2.0));
            cs.update_regressor(&case.model, &mut data, &xd_r, &xdd_r).unwrap();
            let lhs = cs.y_c() * &theta;
            let mut rhs = vec![0.0; n];
            cs.reference_force(&xd_r, &xdd_r, &mut rhs).unwrap();
            let rhs = DVector::from_vec(rhs);
            let err = (&lhs - &rhs).norm() / rhs.norm().max(1.0);
            assert!(
                err < 1e-9,
                "{}: Y_c Theta vs M_c Xdd + C_c Xd + G_c: {err:.3e}",
                case.label
            );
            // with Ẋ_r = Ẋ_c the reference joint velocity is q̇
            let xd = cs.x_c_dot().to_vec();
            cs.update_regressor(&case.model, &mut data, &xd, &xdd_r).unwrap();
            for i in 0..n {
                assert!(
                    (cs.qd_r()[i] - qd[i]).abs() < 1e-9 * (1.0 + qd[i].abs()),
                    "{}",
                    case.label
                );
            }
        }
    }
}

#[test]
fn identity_25_jc_inv_t_jomega_t_is_ef() {
    let mut rng = Rng(23);
    for case in cases() {
        for _ in 0..STATES {
            let (q, qd) = state(&case, &mut rng);
            let cs = evaluated(&case, &q, &qd);
            let lhs = cs.j_c_inv().transpose() * cs.j_omega().transpose();
            let ef = e_f(cs.n(), cs.m());
            let err = (&lhs - &ef).amax();
            assert!(err < 1e-10, "{}: (25) error {err:.3e}", case.label);
            // the same through the force map F = J_c⁻ᵀ T, column by column
            for j in 0..cs.m() {
                let t: Vec<f64> = cs.j_omega().row(j).iter().copied().collect();
                let f = cs.force_from_torque_vec(&t).unwrap();
                for i in 0..cs.n() {
                    assert!((f[i] - ef[(i, j)]).abs() < 1e-10, "{}", case.label);
                }
            }
        }
    }
}

#[test]
fn velocities_and_jc_dot_match_finite_differences_along_the_motion() {
    let mut rng = Rng(29);
    for case in cases() {
        let n = case.model.n();
        for _ in 0..STATES {
            let (q, qd) = state(&case, &mut rng);
            let cs = evaluated(&case, &q, &qd);
            let plus = evaluated(&case, &along(&q, &qd, H), &qd);
            let minus = evaluated(&case, &along(&q, &qd, -H), &qd);
            for i in 0..n {
                let mut d = plus.x_c()[i] - minus.x_c()[i];
                if case.surface.is_angle(i) {
                    d = wrap_angle(d);
                }
                let fd = d / (2.0 * H);
                let v = cs.x_c_dot()[i];
                assert!(
                    (fd - v).abs() < 1e-7 * (1.0 + v.abs()),
                    "{}: Xdot_c[{i}] {v} vs FD {fd}",
                    case.label
                );
            }
            let jd_fd = (plus.j_c() - minus.j_c()) / (2.0 * H);
            let err = (cs.j_c_dot() - &jd_fd).norm() / (1.0 + cs.j_c_dot().norm());
            assert!(err < 1e-6, "{}: J_c_dot vs FD {err:.3e}", case.label);
        }
    }
}

#[test]
fn force_and_torque_maps_are_inverse_transposes() {
    let mut rng = Rng(31);
    for case in cases() {
        let n = case.model.n();
        let (q, qd) = state(&case, &mut rng);
        let cs = evaluated(&case, &q, &qd);
        let tau = rng.vec(n, 10.0);
        let f = cs.force_from_torque_vec(&tau).unwrap();
        let back = cs.torque_from_force_vec(&f).unwrap();
        for i in 0..n {
            assert!((back[i] - tau[i]).abs() < 1e-9 * 10.0, "{}", case.label);
        }
        // G_c = J_c⁻ᵀ G
        let gc = cs.force_from_torque_vec(cs.joint_gravity()).unwrap();
        for i in 0..n {
            assert!(
                (gc[i] - cs.g_c()[i]).abs() < 1e-12 * (1.0 + gc[i].abs()),
                "{}",
                case.label
            );
        }
        // q̇ = J_c⁻¹ Ẋ_c (22)
        let mut qd_back = vec![0.0; n];
        cs.joint_velocity(cs.x_c_dot(), &mut qd_back).unwrap();
        for i in 0..n {
            assert!((qd_back[i] - qd[i]).abs() < 1e-10, "{}", case.label);
        }
    }
}

#[test]
fn ik_lands_on_the_surface_and_a_tangential_target() {
    let mut rng = Rng(37);
    for case in cases() {
        let n = case.model.n();
        let m = case.surface.m();
        let base = evaluated(&case, &case.q, &vec![0.0; n]);
        // on the surface already
        for i in 0..m {
            assert!(base.x_c()[i].abs() < 1e-12, "{}: x_f = {}", case.label, base.x_c()[i]);
        }
        // a tangential target a little away, from a perturbed guess
        let mut target = base.x_c().to_vec();
        for (i, t) in target.iter_mut().enumerate().skip(m) {
            *t += 0.05 * rng.next() * if case.surface.is_angle(i) { 1.0 } else { 0.5 };
        }
        let guess: Vec<f64> = case.q.iter().map(|v| v + 0.05 * rng.next()).collect();
        let sol = solve_ik(&case.model, case.surface.clone(), &target, &guess, IkOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", case.label));
        assert!(sol.residual <= 1e-10, "{}: residual {}", case.label, sol.residual);
        let check = evaluated(&case, &sol.q, &vec![0.0; n]);
        for i in 0..n {
            let d = wrap_angle(check.x_c()[i] - target[i]);
            assert!(d.abs() < 1e-10, "{}: X_c[{i}] off by {d:.3e}", case.label);
        }
        assert!(sol.iterations < 50, "{}: {} iterations", case.label, sol.iterations);
    }
}

#[test]
fn ik_fails_cleanly_on_an_unreachable_target() {
    let puma = puma560();
    let far: Arc<dyn Surface> = Arc::new(Sphere::new([10.0, 3.0, 0.5], 0.5).unwrap());
    let mut data = Data::new(&puma);
    let mut cs = ConstraintSpace::new(&puma, far.clone()).unwrap();
    cs.update_kinematics(&puma, &mut data, &PUMA_Q).unwrap();
    let mut target = cs.x_c().to_vec();
    target[0] = 0.0;
    match solve_ik(&puma, far, &target, &PUMA_Q, IkOptions::default()) {
        Err(Error::NoConvergence(msg)) => assert!(
            msg.contains("sphere") && msg.contains("residual") || msg.contains("|X_c - target|"),
            "{msg}"
        ),
        other => panic!("expected NoConvergence, got {other:?}"),
    }
    let model = planar2();
    let circle: Arc<dyn Surface> = Arc::new(PlanarCircle::new([10.0, 0.0], 1.0, TaskSpace::PlanarXY).unwrap());
    let r = solve_ik(&model, circle, &[0.0, 3.0], &[0.4, 1.1], IkOptions::default());
    assert!(matches!(r, Err(Error::NoConvergence(_))), "{r:?}");
}

#[test]
fn singular_configurations_give_error_singular_not_nan() {
    // PUMA with the wrist singular (q5 = 0: joints 4 and 6 aligned)
    let puma = puma560();
    let e = ee_pos(&puma, &PUMA_Q);
    let plane: Arc<dyn Surface> = Arc::new(Plane::new(e, [0.0, 0.0, 1.0]).unwrap());
    let mut cs = ConstraintSpace::new(&puma, plane).unwrap();
    let mut data = Data::new(&puma);
    let q = [0.3, -0.6, 0.4, 0.5, 0.0, -0.3];
    match cs.update(&puma, &mut data, &q, &[0.1; 6]) {
        Err(Error::Singular { what, detail }) => {
            assert!(what.contains("J_c") || what.contains("Euler"), "{what}: {detail}")
        }
        other => panic!("expected Error::Singular, got {other:?}"),
    }
    // maps refuse to run on the failed state
    assert!(cs.force_from_torque_vec(&[0.0; 6]).is_err());
    // planar 2-link fully stretched
    let model = planar2();
    let line: Arc<dyn Surface> = Arc::new(PlanarLine::new([1.8, 0.0], [1.0, 0.0], TaskSpace::PlanarXY).unwrap());
    let mut cs = ConstraintSpace::new(&model, line).unwrap();
    let mut data = Data::new(&model);
    let r = cs.update(&model, &mut data, &[0.3, 0.0], &[0.1, 0.2]);
    match r {
        Err(Error::Singular { what, detail }) => {
            assert!(
                what.contains("J_c") && detail.contains("cond") || detail.contains("pivot"),
                "{detail}"
            )
        }
        other => panic!("expected Error::Singular, got {other:?}"),
    }
}

#[test]
fn constructors_validate_their_input() {
    let t = TaskSpace::PlanarXY;
    assert!(Plane::new([0.0; 3], [0.0; 3]).is_err());
    assert!(Plane::new([0.0, f64::NAN, 0.0], [0.0, 0.0, 1.0]).is_err());
    assert!(Plane::with_tangent([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]).is_err());
    assert!(Sphere::new([0.0; 3], 0.0).is_err());
    assert!(Sphere::new([0.0; 3], -1.0).is_err());
    assert!(Cylinder::new([0.0; 3], [0.0; 3], 1.0).is_err());
    assert!(Cylinder::new([0.0; 3], [0.0, 0.0, 1.0], f64::INFINITY).is_err());
    assert!(Edge::new([0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]).is_err());
    assert!(Edge::new([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]).is_err());
    assert!(PlanarLine::new([0.0; 2], [0.0; 2], t).is_err());
    assert!(PlanarCircle::new([0.0; 2], 0.0, t).is_err());
    assert!(PlanarCircle::new([0.0; 2], 1.0, TaskSpace::Spatial).is_err());
    // a planar surface on a spatial arm, and a spatial one on a planar arm
    let line: Arc<dyn Surface> = Arc::new(PlanarLine::new([0.0; 2], [0.0, 1.0], t).unwrap());
    assert!(ConstraintSpace::new(&puma560(), line).is_err());
    let sphere: Arc<dyn Surface> = Arc::new(Sphere::new([0.0; 3], 1.0).unwrap());
    assert!(ConstraintSpace::new(&planar2(), sphere).is_err());
}

#[test]
fn fn_surface_reproduces_the_builtin_circle() {
    let (cx, cy, r) = (1.2, -0.5, 0.3);
    let user = FnSurface::new(
        "user circle",
        2,
        1,
        Box::new(move |p, x| {
            let (dx, dy) = (p[0] - cx, p[1] - cy);
            x[0] = r - dx.hypot(dy);
            x[1] = dy.atan2(dx);
            Ok(())
        }),
        Box::new(move |p, j| {
            let (dx, dy) = (p[0] - cx, p[1] - cy);
            let (rho, r2) = (dx.hypot(dy), dx * dx + dy * dy);
            j.copy_from_slice(&[-dx / rho, -dy / r2, -dy / rho, dx / r2]);
            Ok(())
        }),
        Box::new(move |p, v, jd| {
            let (dx, dy) = (p[0] - cx, p[1] - cy);
            let (rho, r2) = (dx.hypot(dy), dx * dx + dy * dy);
            let rd = dx * v[0] + dy * v[1];
            jd[(0, 0)] = -(v[0] / rho - dx * rd / (rho * r2));
            jd[(0, 1)] = -(v[1] / rho - dy * rd / (rho * r2));
            jd[(1, 0)] = -v[1] / r2 + 2.0 * dy * rd / (r2 * r2);
            jd[(1, 1)] = v[0] / r2 - 2.0 * dx * rd / (r2 * r2);
            Ok(())
        }),
    )
    .unwrap()
    .with_angles(&[1])
    .unwrap();
    let builtin = PlanarCircle::new([cx, cy], r, TaskSpace::PlanarXY).unwrap();
    let model = planar2();
    let (q, qd) = ([0.4, 1.1], [0.7, -0.4]);
    let mut data = Data::new(&model);
    let mut a = ConstraintSpace::new(&model, Arc::new(user)).unwrap();
    let mut b = ConstraintSpace::new(&model, Arc::new(builtin)).unwrap();
    a.update(&model, &mut data, &q, &qd).unwrap();
    b.update(&model, &mut data, &q, &qd).unwrap();
    assert!(rel_err(a.m_c(), b.m_c()) < 1e-14);
    assert!(rel_err(a.c_c(), b.c_c()) < 1e-12);
    assert!(rel_err(a.j_c_dot(), b.j_c_dot()) < 1e-12);
}
