//! The hybrid law's O(n) evaluation (one reference forward pass shared by
//! Y Θ̂, B_q and Ȳ_cᵀ X_s; M̂ d by a pure-acceleration RNEA; Yᵀ u without Y)
//! against the explicit computation it replaced: the Slotine–Li regressor Y
//! formed in full, Y Θ̂, the CRBA's M̂ for B_q = −k_F M̂ (J_c⁻¹)[:, :m], the
//! force loop solved from them, and Yᵀ J_c⁻¹ X_s from Y at the final q̈_r
//! ((30) Ȳ_c = J_c⁻ᵀ Y, (33)). On random states of the PUMA 560 on a sphere
//! (m = 1), the UR5 on a sphere and the Panda on a plane with one null-space
//! row (n = 7, k = 6), and the PUMA with its tool point held (m = 3: B_q from
//! the CRBA branch), with the affine force loop and measured / filtered
//! forces, the Euclidean law (with σ switched on, base parameters, a torque
//! bound that saturates) and the log-det law: every output agrees to 1e-12
//! relative.

#![allow(non_snake_case)] // e_F, the paper's ∫e_f dt

mod common;

use std::sync::Arc;

use common::random_vec;
use holodyn::constraint::{FnSurface, Plane, Sphere, Surface};
use holodyn::control::{
    Adaptation, BaseSelection, ControlLaw, Controller, ControllerConfig, Desired, Diag, ForceInput, Gains,
    NullSpaceConfig, TaskConfig,
};
use holodyn::dynamics::mass_matrix;
use holodyn::prng::SplitMix64;
use holodyn::regressor::regressor;
use holodyn::spatial::Inertia;
use holodyn::{Data, Model};
use nalgebra::{DMatrix, DVector};

const TOL: f64 = 1e-12;

/// max |a − b| ≤ TOL · max |b| (b not all zero).
fn assert_close(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(scale > 0.0, "{what}: the reference is zero");
    assert!(
        err <= TOL * scale,
        "{what}: |new − explicit| = {err:.3e} > {TOL:.0e} · {scale:.3e}\n new {a:?}\n explicit {b:?}"
    );
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Input {
    Affine,
    Measured,
    Filtered,
}

#[derive(Clone, Copy, Debug)]
struct Case {
    adaptation: Adaptation,
    law: ControlLaw,
    input: Input,
    /// σ₀ > 0 with Θ₀ = 1e-6 < ‖Θ̂‖: the σ-modification on
    sigma: bool,
    base: bool,
    /// a torque bound below the law's torques
    saturate: bool,
}

fn cases() -> Vec<Case> {
    let mut v = vec![];
    let plain = Case {
        adaptation: Adaptation::Euclidean,
        law: ControlLaw::Adaptive,
        input: Input::Affine,
        sigma: false,
        base: false,
        saturate: false,
    };
    for input in [Input::Affine, Input::Measured, Input::Filtered] {
        for adaptation in [Adaptation::Euclidean, Adaptation::LogDet] {
            v.push(Case {
                adaptation,
                input,
                ..plain
            });
        }
        v.push(Case {
            sigma: true,
            base: true,
            input,
            ..plain
        });
        v.push(Case {
            law: ControlLaw::Fixed,
            input,
            ..plain
        });
    }
    v.push(Case {
        saturate: true,
        sigma: true,
        ..plain
    });
    v
}

/// The explicit evaluation: T, f, q̈_r, Ẍ_r's force rows, g = Ȳ_cᵀ X_s + σΘ̂.
struct Explicit {
    tau: Vec<f64>,
    f: Vec<f64>,
    qdd_r: Vec<f64>,
    grad: Vec<f64>,
}

#[allow(clippy::too_many_arguments)]
fn explicit(
    model: &Model,
    ctrl: &mut Controller,
    case: &Case,
    gains: &Gains,
    tau_max: f64,
    q: &[f64],
    qd: &[f64],
    theta_hat: &[f64],
    e_F: &[f64],
    des: &Desired<'_>,
    f_meas: &[f64],
    f_raw: &[f64],
    (a, b): (&DMatrix<f64>, &[f64]),
) -> Explicit {
    let n = model.n();
    let m = ctrl.m();
    let mut data = Data::new(model);
    // the references at f = 0 (affine: the loop's F₀) or at the measured force
    let f0 = vec![0.0; m];
    let input = match case.input {
        Input::Affine => ForceInput::Measured(&f0),
        Input::Measured => ForceInput::Measured(f_meas),
        Input::Filtered => ForceInput::Filtered {
            raw: f_raw,
            filtered: f_meas,
        },
    };
    ctrl.evaluate_at(q, qd, theta_hat, e_F, des, input).unwrap();
    let law = ctrl.law();
    let (qd_r, qdd_r0, x_s) = (law.qd_r().to_vec(), law.qdd_r().to_vec(), law.x_s().to_vec());
    let cs = ctrl.constraint_space();
    let (jc, jci) = (cs.j_c().clone(), cs.j_c_inv().clone());
    let th = DVector::from_column_slice(theta_hat);
    let K = gains.K.expand(n);
    // F's feedback part (32): −K X_s + Ē_f (f_d − k_f e_F)
    let mut fc = DVector::from_iterator(n, (0..n).map(|i| -K[i] * x_s[i]));
    for j in 0..m {
        fc[j] += des.f_d[j] - gains.kf * e_F[j];
    }
    let mut y = DMatrix::zeros(n, 10 * n);
    regressor(model, &mut data, q, qd, &qd_r, &qdd_r0, &mut y).unwrap();
    let model_term = if case.law == ControlLaw::HybridPd {
        DVector::zeros(n)
    } else {
        &y * &th
    };
    let mut tau = model_term + jc.transpose() * &fc;
    let mut qdd_r = DVector::from_column_slice(&qdd_r0);
    let mut f = DVector::from_column_slice(if case.input == Input::Filtered { f_raw } else { f_meas });
    if case.input == Input::Affine {
        // B_q = −k_F M̂ (J_c⁻¹)[:, :m] with M̂ by the CRBA of the estimate model
        let mut est = model.clone();
        for (i, body) in est.bodies.iter_mut().enumerate() {
            body.inertia = Inertia::from_parameters(&theta_hat[10 * i..10 * (i + 1)]);
        }
        let mut m_hat = DMatrix::zeros(n, n);
        mass_matrix(&est, &mut data, q, &mut m_hat).unwrap();
        let jci_f = jci.columns(0, m).into_owned();
        let b_q = (&m_hat * &jci_f) * (-gains.kF);
        let lhs = DMatrix::identity(m, m) - a * &b_q;
        let rhs = a * &tau + DVector::from_column_slice(b);
        f = lhs.lu().solve(&rhs).unwrap();
        tau += &b_q * &f;
        qdd_r += (&jci_f * &f) * (-gains.kF);
        let mut hit = false;
        for t in tau.iter_mut() {
            let c = t.clamp(-tau_max, tau_max);
            hit |= c != *t;
            *t = c;
        }
        if hit {
            f = a * &tau + DVector::from_column_slice(b);
        }
    }
    // (33): g = Yᵀ J_c⁻¹ X_s + σΘ̂ with Y at the final q̈_r
    let mut grad = vec![0.0; 10 * n];
    if case.law == ControlLaw::Adaptive {
        regressor(model, &mut data, q, qd, &qd_r, qdd_r.as_slice(), &mut y).unwrap();
        let u = &jci * DVector::from_column_slice(&x_s);
        let g = y.transpose() * u;
        let sigma = if case.sigma { gains.sigma0 } else { 0.0 };
        for c in 0..10 * n {
            grad[c] = g[c] + sigma * theta_hat[c];
        }
        if case.base {
            for (c, x) in grad.iter_mut().enumerate() {
                if c % 3 != 0 {
                    *x = 0.0;
                }
            }
        }
    }
    Explicit {
        tau: tau.as_slice().to_vec(),
        f: f.as_slice().to_vec(),
        qdd_r: qdd_r.as_slice().to_vec(),
        grad,
    }
}

/// The robot, its surface, the start posture and (for the Panda) the table plane.
fn check_robot(name: &str, model: &Model, surface: Arc<dyn Surface>, q0: &[f64], seed: u64) {
    let n = model.n();
    let mut rng = SplitMix64::new(seed);
    let theta = model.parameters();
    for case in cases() {
        let gains = Gains {
            K: Diag::PerEntry((0..n).map(|i| if i < 3 { 20.0 } else { 0.05 }).collect()),
            sigma0: 0.3,
            theta_bound: if case.sigma { 1e-6 } else { f64::INFINITY },
            U: Diag::PerEntry((0..10 * n).map(|c| 0.5 + (c % 7) as f64).collect()),
            ..Gains::default()
        };
        let tau_max = if case.saturate { 1.0 } else { f64::INFINITY };
        let cfg = ControllerConfig {
            law: case.law,
            adaptation: case.adaptation,
            tau_max: case.saturate.then(|| Diag::Uniform(tau_max)),
            base: case.base.then(|| {
                let independent: Vec<usize> = (0..10 * n).step_by(3).collect();
                let mut k = DMatrix::zeros(independent.len(), 10 * n);
                for (j, &c) in independent.iter().enumerate() {
                    k[(j, c)] = 1.0;
                    if c + 1 < 10 * n {
                        k[(j, c + 1)] = 0.25;
                    }
                }
                BaseSelection { independent, k }
            }),
            ..ControllerConfig::default()
        };
        let mut ctrl = Controller::with_task(
            model,
            surface.clone(),
            &gains,
            &cfg,
            &TaskConfig::default(),
            &NullSpaceConfig::default(),
        )
        .unwrap();
        let (m, k) = (ctrl.m(), ctrl.constraint_space().k());
        for _ in 0..6 {
            let q: Vec<f64> = q0
                .iter()
                .zip(random_vec(&mut rng, n, 0.05))
                .map(|(a, b)| a + b)
                .collect();
            let qd = random_vec(&mut rng, n, 0.8);
            // Θ̂: each body's true parameters scaled by a factor in [0.5, 1.5]
            // (strictly consistent, for log_det), plus noise for the Euclidean law
            let mut theta_hat = theta.clone();
            for i in 0..n {
                let s = rng.uniform(0.5, 1.5);
                for c in 0..10 {
                    theta_hat[10 * i + c] *= s;
                    if case.adaptation == Adaptation::Euclidean {
                        theta_hat[10 * i + c] += 0.01 * rng.uniform(-1.0, 1.0);
                    }
                }
            }
            let e_F = random_vec(&mut rng, m, 0.5);
            let x_pd = random_vec(&mut rng, k - m, 0.01);
            let xd_pd = random_vec(&mut rng, k - m, 0.05);
            let xdd_pd = random_vec(&mut rng, k - m, 0.2);
            let f_d: Vec<f64> = (0..m).map(|_| rng.uniform(5.0, 20.0)).collect();
            let f_meas: Vec<f64> = f_d.iter().map(|f| f + rng.uniform(-2.0, 2.0)).collect();
            let f_raw: Vec<f64> = f_d.iter().map(|f| f + rng.uniform(-3.0, 3.0)).collect();
            let a = DMatrix::from_fn(m, n, |_, _| rng.uniform(-0.5, 0.5));
            let b = random_vec(&mut rng, m, 10.0);
            // x_pd rows: around the current tangential coordinates
            ctrl.evaluate_at(
                &q,
                &qd,
                &theta_hat,
                &e_F,
                &zero_des(&f_d, k - m),
                ForceInput::Measured(&f_d),
            )
            .unwrap();
            let x_p: Vec<f64> = ctrl.constraint_space().x_p()[..k - m]
                .iter()
                .zip(&x_pd)
                .map(|(x, d)| x + d)
                .collect();
            let des = Desired {
                x_pd: &x_p,
                xd_pd: &xd_pd,
                xdd_pd: &xdd_pd,
                f_d: &f_d,
            };
            let want = explicit(
                model,
                &mut ctrl,
                &case,
                &gains,
                tau_max,
                &q,
                &qd,
                &theta_hat,
                &e_F,
                &des,
                &f_meas,
                &f_raw,
                (&a, &b),
            );
            let input = match case.input {
                Input::Affine => ForceInput::Affine { a: &a, b: &b },
                Input::Measured => ForceInput::Measured(&f_meas),
                Input::Filtered => ForceInput::Filtered {
                    raw: &f_raw,
                    filtered: &f_meas,
                },
            };
            ctrl.evaluate_at(&q, &qd, &theta_hat, &e_F, &des, input).unwrap();
            let law = ctrl.law();
            let what = |s: &str| format!("{name} {case:?}: {s}");
            assert_close(&what("tau"), law.tau(), &want.tau);
            assert_close(&what("qdd_r"), law.qdd_r(), &want.qdd_r);
            let f_used = &want.f;
            assert_close(&what("force"), law.force(), f_used);
            let e_f: Vec<f64> = f_used.iter().zip(&f_d).map(|(f, d)| f - d).collect();
            assert_close(&what("e_f"), law.e_f(), &e_f);
            let xdd_f: Vec<f64> = if case.input == Input::Measured || case.input == Input::Affine {
                want.f.iter().zip(&f_d).map(|(f, d)| -gains.kF * (f - d)).collect()
            } else {
                f_meas.iter().zip(&f_d).map(|(f, d)| -gains.kF * (f - d)).collect()
            };
            if !case.saturate {
                // (a saturated affine loop keeps Ẍ_r at the solved, not the saturated, force)
                assert_close(&what("xdd_r force rows"), &law.xdd_r()[..m], &xdd_f);
            }
            if case.law != ControlLaw::Adaptive {
                assert!(
                    law.grad().iter().chain(law.theta_dot()).all(|x| *x == 0.0),
                    "{}",
                    what("rates")
                );
                continue;
            }
            assert_close(&what("grad"), law.grad(), &want.grad);
            match case.adaptation {
                Adaptation::Euclidean => {
                    let u = gains.U.expand(10 * n);
                    let rate: Vec<f64> = want.grad.iter().zip(&u).map(|(g, u)| -g / u).collect();
                    assert_close(&what("theta_dot"), law.theta_dot(), &rate);
                    assert_close(&what("state_dot"), law.state_dot(), &rate);
                }
                Adaptation::LogDet => {
                    let g = gains.gamma.expand(n);
                    let rate: Vec<f64> = want.grad.iter().enumerate().map(|(c, x)| -g[c / 10] * x).collect();
                    assert_close(&what("state_dot"), law.state_dot(), &rate);
                    let mut nat = vec![0.0; 10 * n];
                    for i in 0..n {
                        let r = 10 * i..10 * (i + 1);
                        holodyn::control::adaptation::natural_rate(
                            &theta_hat[r.clone()],
                            &want.grad[r.clone()],
                            g[i],
                            &mut nat[r],
                        );
                    }
                    assert_close(&what("theta_dot"), law.theta_dot(), &nat);
                }
            }
        }
    }
}

fn zero_des(f_d: &[f64], rows: usize) -> Desired<'_> {
    const Z: [f64; 8] = [0.0; 8];
    Desired {
        x_pd: &Z[..rows],
        xd_pd: &Z[..rows],
        xdd_pd: &Z[..rows],
        f_d,
    }
}

/// A sphere of radius 0.33 m through the end effector at q0, centred beside it.
fn sphere_at(model: &Model, q0: &[f64]) -> Arc<dyn Surface> {
    let mut data = Data::new(model);
    holodyn::kinematics::forward_kinematics(model, &mut data, q0).unwrap();
    let e = data.ee.pos;
    Arc::new(Sphere::new([e.x + 0.264, e.y + 0.198, e.z], 0.33).unwrap())
}

#[test]
fn puma_on_a_sphere_matches_the_explicit_law() {
    let model = holodyn::robots::puma560();
    let q0 = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    check_robot("PUMA 560", &model, sphere_at(&model, &q0), &q0, 1);
}

#[test]
fn ur5_on_a_sphere_matches_the_explicit_law() {
    let Some(model) = common::ur5() else {
        eprintln!("note: example-robot-data not found, UR5 skipped");
        return;
    };
    let q0 = [0.2, -1.2, 1.4, -1.6, -1.5, 0.3];
    check_robot("UR5", &model, sphere_at(&model, &q0), &q0, 2);
}

#[test]
fn panda_with_a_null_space_row_matches_the_explicit_law() {
    let Some(model) = common::panda() else {
        eprintln!("note: example-robot-data not found, Panda skipped");
        return;
    };
    let q0 = [0.1, -0.3, 0.1, -2.2, 0.1, 2.0, 0.8];
    let mut data = Data::new(&model);
    holodyn::kinematics::forward_kinematics(&model, &mut data, &q0).unwrap();
    let e = data.ee.pos;
    let plane: Arc<dyn Surface> = Arc::new(Plane::new([e.x, e.y, e.z], [0.0, 0.0, 1.0]).unwrap());
    check_robot("Panda", &model, plane, &q0, 3);
}

/// m = 3 (the tool point held, X_c = p: x, y, z normal, the angles free to
/// move): the law forms B_q from the CRBA's M̂ and moves the body
/// accelerations by one forward pass of δq̈_r.
#[test]
fn puma_with_three_normal_coordinates_matches_the_explicit_law() {
    let model = holodyn::robots::puma560();
    let q0 = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    let point = FnSurface::new(
        "point",
        6,
        3,
        Box::new(|p: &[f64], x: &mut [f64]| {
            x.copy_from_slice(p);
            Ok(())
        }),
        Box::new(|_: &[f64], j: &mut DMatrix<f64>| {
            j.fill_with_identity();
            Ok(())
        }),
        Box::new(|_: &[f64], _: &[f64], j: &mut DMatrix<f64>| {
            j.fill(0.0);
            Ok(())
        }),
    )
    .unwrap()
    .with_angles(&[3, 4, 5])
    .unwrap();
    check_robot("PUMA 560 (m = 3)", &model, Arc::new(point), &q0, 4);
}

/// The law skips its FK when the workspace still holds the constraint
/// space's (same q, same model, nothing written since): whatever else
/// wrote FK into the workspace in between (another q), or a law evaluated
/// at another q than the update's (joint noise), it must give what a fresh
/// workspace gives, bit for bit.
#[test]
fn the_law_never_uses_a_stale_forward_kinematics() {
    use holodyn::constraint::ConstraintSpace;
    use holodyn::control::HybridLaw;
    use holodyn::kinematics::forward_kinematics;
    let model = holodyn::robots::puma560();
    let q1 = [0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
    let q2 = [0.5, -0.2, 0.1, -0.4, 1.1, 0.6];
    let qd = [0.2, -0.1, 0.3, 0.4, -0.2, 0.1];
    let surface = sphere_at(&model, &q1);
    let gains = Gains::default();
    let cfg = ControllerConfig::default();
    let theta: Vec<f64> = model.parameters().iter().map(|p| 1.2 * p).collect();
    let e_F = [0.01];
    let f_d = [10.0];
    let des = zero_des(&f_d, 5);
    let input = ForceInput::Measured(&[9.5]);
    let eval = |q: &[f64], stale: Option<&[f64]>| -> Vec<f64> {
        let mut cs = ConstraintSpace::new(&model, surface.clone()).unwrap();
        let mut data = Data::new(&model);
        cs.update_motion(&model, &mut data, &q1, &qd).unwrap();
        if let Some(q_other) = stale {
            forward_kinematics(&model, &mut data, q_other).unwrap();
        }
        let mut law = HybridLaw::new(&model, 1, &gains, &cfg).unwrap();
        law.evaluate(&model, &mut data, &cs, q, &qd, &theta, &e_F, &des, input)
            .unwrap();
        let mut out = law.tau().to_vec();
        out.extend_from_slice(law.theta_dot());
        out
    };
    // at the update's q: the skip (no write in between) equals a law whose
    // workspace was overwritten at q2 (FK redone at q1)
    let skip = eval(&q1, None);
    let redone = eval(&q1, Some(&q2));
    assert_eq!(skip, redone);
    // the control: at q2 the output differs, so the comparison above can fail
    let at_q2 = eval(&q2, None);
    assert_ne!(skip, at_q2);
    // at another q than the update's, with the update's FK in the workspace:
    // FK is redone at q2, as when the workspace already holds q2's FK
    assert_eq!(at_q2, eval(&q2, Some(&q2)));
}
