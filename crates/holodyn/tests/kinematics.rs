//! Task coordinates (1)–(5): the analytic Jacobian J_a = ∂h/∂q and J̇_a
//! against central finite differences.

mod common;
use common::*;

use holodyn::robots::{planar, puma560, PlanarLink};
use holodyn::spatial::rot_zyx;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[test]
fn euler_angles_round_trip() {
    let mut rng = Rng::new(11);
    for _ in 0..100 {
        let (a, b, c) = (rng.uniform(-3.1, 3.1), rng.uniform(-1.5, 1.5), rng.uniform(-3.1, 3.1));
        let e = holodyn::kinematics::euler_zyx(&rot_zyx(a, b, c));
        assert!((e[0] - a).abs() < 1e-12 && (e[1] - b).abs() < 1e-12 && (e[2] - c).abs() < 1e-12);
    }
}

#[test]
fn analytic_jacobian_and_derivative_match_finite_differences() {
    let mut rng = Rng::new(12);
    let models = [
        planar(&[PlanarLink::rod(1.0, 1.0), PlanarLink::rod(0.8, 0.7)], None).unwrap(),
        planar(
            &[
                PlanarLink::rod(1.0, 1.0),
                PlanarLink::rod(0.8, 0.7),
                PlanarLink::rod(0.3, 0.2),
            ],
            None,
        )
        .unwrap(),
        puma560(),
    ];
    for model in models {
        let n = model.n();
        let mut checked = 0;
        while checked < 10 {
            let q = rng.vec(n, -2.5, 2.5);
            let qd = rng.vec(n, -1.0, 1.0);
            let Ok(ja) = model.analytic_jacobian(&q) else {
                continue;
            }; // skip Euler singular draws
            let h = 1e-6;
            for k in 0..n {
                let mut e = vec![0.0; n];
                e[k] = 1.0;
                let pp = model.task_coordinates(&axpy(&q, h, &e)).unwrap();
                let pm = model.task_coordinates(&axpy(&q, -h, &e)).unwrap();
                for r in 0..n {
                    let d = if r >= 3 || (n == 3 && r == 2) {
                        wrap(pp[r] - pm[r])
                    } else {
                        pp[r] - pm[r]
                    };
                    assert!(
                        (d / (2.0 * h) - ja[(r, k)]).abs() < 1e-6 * (1.0 + ja[(r, k)].abs()),
                        "{} J_a[{r},{k}]",
                        model.name
                    );
                }
            }
            let jd = model.analytic_jacobian_dot(&q, &qd).unwrap();
            let jd_fd = (model.analytic_jacobian(&axpy(&q, h, &qd)).unwrap()
                - model.analytic_jacobian(&axpy(&q, -h, &qd)).unwrap())
                / (2.0 * h);
            assert!(
                rel_err(&jd, &jd_fd) < 1e-6,
                "{}: J̇_a err {}",
                model.name,
                rel_err(&jd, &jd_fd)
            );
            checked += 1;
        }
    }
}

#[test]
fn euler_singularity_is_reported_not_nan() {
    // pitch the PUMA tool through β = ±π/2 with joint 5: coarse scan, then ternary search on |cos β|
    let model = puma560();
    let cos_beta = |q5: f64| {
        model.task_coordinates(&[0.0, 0.0, 0.0, 0.0, q5, 0.0]).unwrap()[4]
            .cos()
            .abs()
    };
    let best = (0..400)
        .map(|i| -3.1 + 6.2 * i as f64 / 400.0)
        .fold((f64::INFINITY, 0.0), |b, x| {
            let v = cos_beta(x);
            if v < b.0 {
                (v, x)
            } else {
                b
            }
        });
    let (mut lo, mut hi) = (best.1 - 0.02, best.1 + 0.02);
    for _ in 0..200 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if cos_beta(m1) < cos_beta(m2) {
            hi = m2
        } else {
            lo = m1
        }
    }
    let q = [0.0, 0.0, 0.0, 0.0, 0.5 * (lo + hi), 0.0];
    assert!(cos_beta(q[4]) < 1e-6, "no Euler-singular pose found");
    let err = model.analytic_jacobian(&q).unwrap_err();
    assert!(err.to_string().contains("cos(beta)"), "{err}");
    // a regular pose nearby is fine
    assert!(model.analytic_jacobian(&[0.0, 0.0, 0.0, 0.0, q[4] + 0.3, 0.0]).is_ok());
}
