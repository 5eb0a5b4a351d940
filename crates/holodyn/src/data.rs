//! The workspace made once per model: every buffer an algorithm needs, so
//! that no call after construction touches the heap (the Model/Data split of
//! Pinocchio and RigidBodyDynamics.jl).

use nalgebra::DMatrix;

use crate::model::{Model, PARAMS_PER_BODY};
use crate::spatial::{Force, Motion, Transform, Vec3};

/// The 6×10 body regressor A_i (the spatial force of body i is A_i θ_i) in
/// internal `(ang, lin)` row order; columns follow the 10-parameter order.
/// It lives with the buffers that hold it, as Pinocchio keeps its regressor
/// types on `Data`.
pub type BodyRegressor = [[f64; PARAMS_PER_BODY]; 6];

/// Buffers for one model. Not tied to the model by lifetime; every algorithm
/// checks that the sizes agree.
///
/// **FK stamp.** Every forward-kinematics write into `x_local` / `x_world` /
/// `ee` by the crate (full or body-to-parent only, any model, any q) gives the
/// workspace a fresh `fk_stamp`, unique process-wide (a global counter), so a
/// holder of an older stamp can tell that its FK is no longer the one held
/// (see `ConstraintSpace::fk_current`). A clone keeps the stamp with the
/// transforms it copies. Writing those public fields by hand does not renew
/// the stamp: call [`Data::invalidate_fk`] after doing so.
#[derive(Clone, Debug)]
pub struct Data {
    pub(crate) n: usize,
    /// Which FK the transforms hold: 0 for none yet, else a fresh number of
    /// [`crate::kinematics`]'s counter at each FK write.
    pub(crate) fk_stamp: u64,
    /// Body i in body i−1 (world for i = 0) at the last q.
    pub x_local: Vec<Transform>,
    /// Body i in the world at the last q.
    pub x_world: Vec<Transform>,
    /// End-effector frame in the world at the last q.
    pub ee: Transform,
    pub(crate) v: Vec<Motion>,
    pub(crate) w: Vec<Motion>,
    pub(crate) a: Vec<Motion>,
    pub(crate) f: Vec<Force>,
    pub(crate) iv: Vec<Force>,
    /// The columns F_k = I^c_k S_k of the CRBA sweep, as (moment, force) pairs.
    pub(crate) crb_cols: Vec<[[f64; 2]; 3]>,
    /// Body regressors A_i (6×10, rows `(ang, lin)`) of the regressor pass.
    pub(crate) reg_a: Vec<BodyRegressor>,
    /// World angular velocity, origin velocity and axis of each body (J̇ pass).
    pub(crate) omega: Vec<Vec3>,
    pub(crate) pdot: Vec<Vec3>,
    pub(crate) z: Vec<Vec3>,
    /// Geometric Jacobian J_v and its derivative J̇_v (6×n), scratch of the task-space layer.
    pub(crate) jac: DMatrix<f64>,
    pub(crate) jac_dot: DMatrix<f64>,
    pub(crate) mat_a: DMatrix<f64>,
}

impl Data {
    pub fn new(model: &Model) -> Data {
        let n = model.n();
        Data {
            n,
            fk_stamp: 0,
            x_local: vec![Transform::IDENTITY; n],
            x_world: vec![Transform::IDENTITY; n],
            ee: Transform::IDENTITY,
            v: vec![Motion::ZERO; n],
            w: vec![Motion::ZERO; n],
            a: vec![Motion::ZERO; n],
            f: vec![Force::ZERO; n],
            iv: vec![Force::ZERO; n],
            crb_cols: vec![[[0.0; 2]; 3]; n],
            reg_a: vec![[[0.0; PARAMS_PER_BODY]; 6]; n],
            omega: vec![Vec3::zeros(); n],
            pdot: vec![Vec3::zeros(); n],
            z: vec![Vec3::zeros(); n],
            jac: DMatrix::zeros(6, n),
            jac_dot: DMatrix::zeros(6, n),
            mat_a: DMatrix::zeros(n, n),
        }
    }

    /// Marks the transforms as changed (a fresh FK stamp): for code that
    /// writes `x_local`, `x_world` or `ee` itself, so that no evaluation that
    /// reuses an earlier FK of this workspace takes them for its own.
    pub fn invalidate_fk(&mut self) {
        self.fk_stamp = crate::kinematics::fresh_fk_stamp();
    }

    /// Number of joints this workspace was made for.
    pub fn n(&self) -> usize {
        self.n
    }

    pub(crate) fn check(&self, model: &Model) -> crate::Result<()> {
        if self.n != model.n() {
            return Err(crate::Error::Invalid(format!(
                "workspace made for n = {} used with a model of n = {}",
                self.n,
                model.n()
            )));
        }
        Ok(())
    }
}
