//! Helpers shared by the integration tests: a tiny deterministic PRNG and
//! finite-difference utilities.
#![allow(dead_code)]

use nalgebra::DMatrix;

/// SplitMix64: deterministic, good enough for test states.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
    pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

pub fn axpy(a: &[f64], s: f64, b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + s * y).collect()
}

/// max |a − b| / max(1, max |b|)
pub fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    (a - b).iter().fold(0.0f64, |m, v| m.max(v.abs())) / scale
}

pub fn rel_err_vec(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / scale
}

// Random physically valid serial chains and random states.

use holodyn::prng::SplitMix64;
use holodyn::spatial::{rot_zyx, Inertia, Mat3, Transform, Vec3};
use holodyn::{Body, JointKind, Model};

/// A random physically valid inertia: positive mass, COM in a box, a PD
/// rotational inertia at the COM satisfying the triangle inequalities
/// (principal moments from random point-mass-like distributions, random rotation).
pub fn random_inertia(rng: &mut SplitMix64) -> Inertia {
    let m = rng.uniform(0.5, 5.0);
    let c = Vec3::new(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2));
    // second moments of mass along principal axes → principal inertias obey the triangle inequality
    let s = [
        rng.uniform(0.001, 0.05),
        rng.uniform(0.001, 0.05),
        rng.uniform(0.001, 0.05),
    ];
    let d = Vec3::new(m * (s[1] + s[2]), m * (s[0] + s[2]), m * (s[0] + s[1]));
    let r = rot_zyx(rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0));
    Inertia::from_com(m, c, r * Mat3::from_diagonal(&d) * r.transpose())
}

/// A random n-body chain: random unit axes, random placements (xyz + rpy),
/// random inertias; joint `prismatic` (if any) is prismatic, the others revolute.
pub fn random_chain(n: usize, prismatic: Option<usize>, seed: u64) -> Model {
    let mut rng = SplitMix64::new(seed);
    let bodies = (0..n)
        .map(|i| {
            let axis = Vec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
            let placement = Transform::from_xyz_rpy(
                [rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4)],
                [rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0)],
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

// Robots from example-robot-data (installed with the `test` extra).

/// example-robot-data's robots directory, if installed (env var
/// `EXAMPLE_ROBOT_DATA_DIR`, else located through Python's pinocchio, once
/// per test binary).
pub fn robots_dir() -> Option<std::path::PathBuf> {
    static DIR: std::sync::OnceLock<Option<std::path::PathBuf>> = std::sync::OnceLock::new();
    DIR.get_or_init(find_robots_dir).clone()
}

fn find_robots_dir() -> Option<std::path::PathBuf> {
    if let Ok(d) = std::env::var("EXAMPLE_ROBOT_DATA_DIR") {
        return Some(d.into());
    }
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import pathlib, pinocchio; print(pathlib.Path(pinocchio.__file__).parents[4] / 'share/example-robot-data/robots')",
        ])
        .output()
        .ok()?;
    let d = std::path::PathBuf::from(String::from_utf8(out.stdout).ok()?.trim());
    (out.status.success() && d.is_dir()).then_some(d)
}

/// example-robot-data's UR5 (end effector `tool0`), if installed.
pub fn ur5() -> Option<Model> {
    use holodyn::urdf::{from_urdf_file, UrdfOptions};
    let path = robots_dir()?.join("ur_description/urdf/ur5_robot.urdf");
    let opts = UrdfOptions {
        end_effector: Some("tool0".into()),
        ..Default::default()
    };
    path.is_file().then(|| from_urdf_file(&path, &opts).unwrap())
}

/// The Franka Panda (fingers locked at 0, end-effector `panda_hand_tcp`), as
/// `holodyn.robots.panda()`.
pub fn panda() -> Option<Model> {
    use holodyn::urdf::{from_urdf_file, UrdfOptions};
    let path = robots_dir()?.join("panda_description/urdf/panda.urdf");
    let opts = UrdfOptions {
        end_effector: Some("panda_hand_tcp".into()),
        locked_joints: vec![("panda_finger_joint1".into(), 0.0), ("panda_finger_joint2".into(), 0.0)],
        ..Default::default()
    };
    Some(from_urdf_file(&path, &opts).unwrap())
}

/// The SO-100 (5 joints, `gripper` locked at 0, the tool of
/// `holodyn.robots.SO100_TOOL`), as `holodyn.robots.so100()`.
pub fn so100() -> Option<Model> {
    use holodyn::urdf::{from_urdf_file, UrdfOptions};
    let path = robots_dir()?.join("so_arm_description/urdf/so100.urdf");
    let opts = UrdfOptions {
        end_effector: Some("gripper".into()),
        locked_joints: vec![("gripper".into(), 0.0)],
        tool: Transform::new(
            Mat3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0),
            Vec3::new(0.0, -0.1, 0.0),
        ),
        ..Default::default()
    };
    Some(from_urdf_file(&path, &opts).unwrap())
}
