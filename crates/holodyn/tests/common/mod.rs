//! Shared test helpers: a random physically valid serial chain and random states.
#![allow(dead_code)]

use holodyn::prng::SplitMix64;
use holodyn::spatial::{rot_zyx, Inertia, Mat3, Transform, Vec3};
use holodyn::{Body, JointKind, Model};

/// A random physically valid inertia: positive mass, COM in a box, a PD
/// rotational inertia at the COM satisfying the triangle inequalities
/// (principal moments from random point-mass-like distributions, random rotation).
pub fn random_inertia(rng: &mut SplitMix64) -> Inertia {
    let m = rng.uniform(0.5, 5.0);
    let c = Vec3::new(
        rng.uniform(-0.2, 0.2),
        rng.uniform(-0.2, 0.2),
        rng.uniform(-0.2, 0.2),
    );
    // second moments of mass along principal axes → principal inertias obey the triangle inequality
    let s = [
        rng.uniform(0.001, 0.05),
        rng.uniform(0.001, 0.05),
        rng.uniform(0.001, 0.05),
    ];
    let d = Vec3::new(m * (s[1] + s[2]), m * (s[0] + s[2]), m * (s[0] + s[1]));
    let r = rot_zyx(
        rng.uniform(-3.0, 3.0),
        rng.uniform(-1.5, 1.5),
        rng.uniform(-3.0, 3.0),
    );
    Inertia::from_com(m, c, r * Mat3::from_diagonal(&d) * r.transpose())
}

/// A random n-body chain: random unit axes, random placements (xyz + rpy),
/// random inertias; joint `prismatic` (if any) is prismatic, the others revolute.
pub fn random_chain(n: usize, prismatic: Option<usize>, seed: u64) -> Model {
    let mut rng = SplitMix64::new(seed);
    let bodies = (0..n)
        .map(|i| {
            let axis = Vec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let placement = Transform::from_xyz_rpy(
                [
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.4, 0.4),
                ],
                [
                    rng.uniform(-3.0, 3.0),
                    rng.uniform(-1.5, 1.5),
                    rng.uniform(-3.0, 3.0),
                ],
            );
            Body {
                name: format!("b{i}"),
                joint_name: format!("j{i}"),
                kind: if prismatic == Some(i) {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                axis,
                placement,
                inertia: random_inertia(&mut rng),
                limits: None,
            }
        })
        .collect();
    Model::new(
        format!("random{n}"),
        bodies,
        Vec3::new(0.0, 0.0, -9.81),
        "tool",
        Transform::IDENTITY,
    )
    .unwrap()
}

pub fn random_vec(rng: &mut SplitMix64, n: usize, scale: f64) -> Vec<f64> {
    (0..n).map(|_| rng.uniform(-scale, scale)).collect()
}

pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |a, b| a.max(b.abs()))
}
