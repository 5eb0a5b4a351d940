//! Forward kinematics, the end-effector geometric Jacobian J_v (6), its time
//! derivative J̇_v, and the task coordinates p = h(q) of the paper (1)–(5)
//! with the analytic Jacobian J_a = ∂h/∂q = S⁻¹·J_v and J̇_a.
//!
//! Twists are `[linear; angular]` in world-aligned coordinates at the
//! end-effector point (Pinocchio's LOCAL_WORLD_ALIGNED).

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::DMatrix;

use crate::data::Data;
use crate::error::{check_matrix, check_vector, Error, Result};
use crate::model::{JointKind, Model, TaskSpace};
use crate::spatial::{Mat3, Transform, Vec3};

/// Below this |cos β| the ZYX Euler-rate matrix W of (3) counts as singular.
pub const EULER_SINGULAR_COS: f64 = 1e-6;

/// Stamps a thread takes from the shared counter at once (see [`fresh_fk_stamp`]).
const FK_STAMP_BLOCK: u64 = 1 << 20;

/// A number never handed out before in this process (never 0): the stamp of
/// one FK write into a [`Data`] (see the FK stamp in [`Data`]'s docs).
///
/// Each thread takes a block of [`FK_STAMP_BLOCK`] numbers from one shared
/// counter and hands them out from a thread-local cursor. A shared counter
/// bumped on every FK made the batch functions' workers contend for its cache
/// line: on two cores the PUMA's RNEA rows (0.17 µs each) ran at 1.6× instead
/// of 1.9× the serial speed.
pub(crate) fn fresh_fk_stamp() -> u64 {
    static NEXT_BLOCK: AtomicU64 = AtomicU64::new(1);
    thread_local! {
        /// (next stamp, end of this thread's block)
        static CURSOR: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
    }
    CURSOR.with(|c| {
        let (mut next, mut end) = c.get();
        if next == end {
            next = NEXT_BLOCK.fetch_add(1, Ordering::Relaxed) * FK_STAMP_BLOCK;
            end = next + FK_STAMP_BLOCK;
        }
        c.set((next + 1, end));
        next
    })
}

/// Fills `data.x_local`, `data.x_world` and `data.ee` for joint positions `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
    data.check(model)?;
    check_vector("q", q, model.n())?;
    fk_unchecked(model, data, q);
    Ok(())
}

crate::dispatch::avx2_dispatch! {
/// Only the body-to-parent transforms `data.x_local` (all the joint-space
/// dynamics passes need); renews the FK stamp.
pub(crate) fn fk_local_unchecked(model: &Model, data: &mut Data, q: &[f64]) {
    data.fk_stamp = fresh_fk_stamp();
    for (i, b) in model.bodies.iter().enumerate() {
        data.x_local[i] = b.joint_transform(q[i]);
    }
}
}

crate::dispatch::avx2_dispatch! {
/// `data.x_local`, `data.x_world`, `data.ee` at `q`; renews the FK stamp.
pub(crate) fn fk_unchecked(model: &Model, data: &mut Data, q: &[f64]) {
    data.fk_stamp = fresh_fk_stamp();
    let mut parent = Transform::IDENTITY;
    for (i, b) in model.bodies.iter().enumerate() {
        let x = b.joint_transform(q[i]);
        data.x_local[i] = x;
        parent = parent.compose(&x);
        data.x_world[i] = parent;
    }
    data.ee = parent.compose(&model.tool);
}
}

/// End-effector pose in the world.
pub fn ee_pose(model: &Model, data: &mut Data, q: &[f64]) -> Result<Transform> {
    forward_kinematics(model, data, q)?;
    Ok(data.ee)
}

/// Writes the world-aligned geometric Jacobian of the end-effector point,
/// rows `[v; ω]`, into `out` (6×n): v = J_v q̇ (paper (6)).
pub fn jacobian(model: &Model, data: &mut Data, q: &[f64], out: &mut DMatrix<f64>) -> Result<()> {
    forward_kinematics(model, data, q)?;
    check_matrix("jacobian", out.nrows(), out.ncols(), 6, model.n())?;
    jacobian_after_fk(model, data, out);
    Ok(())
}

crate::dispatch::avx2_dispatch! {
pub(crate) fn jacobian_after_fk(model: &Model, data: &Data, out: &mut DMatrix<f64>) {
    let pe = data.ee.pos;
    for (i, b) in model.bodies.iter().enumerate() {
        let xw = &data.x_world[i];
        let z = xw.rot * b.axis;
        let (lin, ang) = match b.kind {
            JointKind::Revolute => (z.cross(&(pe - xw.pos)), z),
            JointKind::Prismatic => (z, Vec3::zeros()),
        };
        set_column(out, i, &lin, &ang);
    }
}
}

/// Column i of a 6 × n Jacobian ← [lin; ang].
#[inline(always)]
fn set_column(out: &mut DMatrix<f64>, i: usize, lin: &Vec3, ang: &Vec3) {
    let col = &mut out.as_mut_slice()[6 * i..6 * i + 6];
    col[..3].copy_from_slice(lin.as_slice());
    col[3..].copy_from_slice(ang.as_slice());
}

/// World angular velocity ω_i, origin velocity ṗ_i and axis z_i of every body, and the
/// end-effector point velocity.
fn body_velocities(model: &Model, data: &mut Data, qd: &[f64]) -> Vec3 {
    let mut omega = Vec3::zeros();
    let mut pdot = Vec3::zeros();
    let mut prev_pos = Vec3::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        let xw = data.x_world[i];
        let z = xw.rot * b.axis;
        pdot += omega.cross(&(xw.pos - prev_pos));
        match b.kind {
            JointKind::Revolute => omega += z * qd[i],
            JointKind::Prismatic => pdot += z * qd[i],
        }
        data.omega[i] = omega;
        data.pdot[i] = pdot;
        data.z[i] = z;
        prev_pos = xw.pos;
    }
    pdot + omega.cross(&(data.ee.pos - prev_pos))
}

/// Writes J̇_v = d/dt J_v(q(t)) along q̇ into `out` (6×n): the classical time
/// derivative of the world-aligned Jacobian, as a full matrix (it multiplies
/// vectors other than q̇ in the constraint-space model).
pub fn jacobian_dot(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], out: &mut DMatrix<f64>) -> Result<()> {
    forward_kinematics(model, data, q)?;
    check_vector("qd", qd, model.n())?;
    check_matrix("jacobian_dot", out.nrows(), out.ncols(), 6, model.n())?;
    jacobian_dot_after_fk(model, data, qd, out);
    Ok(())
}

pub(crate) fn jacobian_dot_after_fk(model: &Model, data: &mut Data, qd: &[f64], out: &mut DMatrix<f64>) {
    let pe_dot = body_velocities(model, data, qd);
    let pe = data.ee.pos;
    for (i, b) in model.bodies.iter().enumerate() {
        let z = data.z[i];
        let zdot = data.omega[i].cross(&z);
        let (lin, ang) = match b.kind {
            JointKind::Revolute => (
                zdot.cross(&(pe - data.x_world[i].pos)) + z.cross(&(pe_dot - data.pdot[i])),
                zdot,
            ),
            JointKind::Prismatic => (zdot, Vec3::zeros()),
        };
        set_column(out, i, &lin, &ang);
    }
}

/// J̇_v·q̇ by the classical-acceleration route (one O(n) pass with q̈ = 0):
/// `[p̈_ee; ω̇]` of the end-effector when the joints do not accelerate.
pub fn jacobian_dot_times_velocity(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<[f64; 6]> {
    forward_kinematics(model, data, q)?;
    check_vector("qd", qd, model.n())?;
    let mut omega = Vec3::zeros();
    let mut omega_dot = Vec3::zeros();
    let mut pddot = Vec3::zeros();
    let mut prev_pos = Vec3::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        let xw = data.x_world[i];
        let z = xw.rot * b.axis;
        let r = xw.pos - prev_pos;
        pddot += omega_dot.cross(&r) + omega.cross(&omega.cross(&r));
        match b.kind {
            JointKind::Revolute => {
                omega_dot += omega.cross(&z) * qd[i];
                omega += z * qd[i];
            }
            JointKind::Prismatic => pddot += omega.cross(&z) * (2.0 * qd[i]),
        }
        prev_pos = xw.pos;
    }
    let r = data.ee.pos - prev_pos;
    pddot += omega_dot.cross(&r) + omega.cross(&omega.cross(&r));
    Ok([pddot.x, pddot.y, pddot.z, omega_dot.x, omega_dot.y, omega_dot.z])
}

/// ZYX Euler angles `[α, β, γ]` with R = Rz(α)·Ry(β)·Rx(γ) (paper (1)),
/// β ∈ [−π/2, π/2], α, γ ∈ (−π, π].
pub fn euler_zyx(r: &Mat3) -> [f64; 3] {
    let beta = (-r[(2, 0)]).atan2((r[(0, 0)] * r[(0, 0)] + r[(1, 0)] * r[(1, 0)]).sqrt());
    let alpha = r[(1, 0)].atan2(r[(0, 0)]);
    let gamma = r[(2, 1)].atan2(r[(2, 2)]);
    [alpha, beta, gamma]
}

/// W(Ψ) of (3): ω = W(Ψ)·Ψ̇ for ZYX Euler angles Ψ = [α, β, γ].
pub fn euler_rate_matrix(psi: &[f64; 3]) -> Mat3 {
    let (sa, ca) = psi[0].sin_cos();
    let (sb, cb) = psi[1].sin_cos();
    Mat3::new(0.0, -sa, ca * cb, 0.0, ca, sa * cb, 1.0, 0.0, -sb)
}

/// W(Ψ)⁻¹ in closed form, or an error at the Euler singularity cos β = 0.
pub fn euler_rate_matrix_inverse(psi: &[f64; 3]) -> Result<Mat3> {
    let (sa, ca) = psi[0].sin_cos();
    let (sb, cb) = psi[1].sin_cos();
    rate_inverse(&EulerTrig { sa, ca, sb, cb }, || psi[1])
}

/// sin and cos of α and β of the ZYX Euler angles (paper (1)).
#[derive(Clone, Copy, Debug)]
struct EulerTrig {
    sa: f64,
    ca: f64,
    sb: f64,
    cb: f64,
}

impl EulerTrig {
    /// Straight from the rotation matrix, without trigonometry: for
    /// R = Rz(α)·Ry(β)·Rx(γ) the first column is (cα cβ, sα cβ, −sβ), so with
    /// ρ = √(R₀₀² + R₁₀²) (= cos β ≥ 0 on [−π/2, π/2]) and ν = √(ρ² + R₂₀²)
    /// (1 up to rounding) (cβ, sβ) = (ρ, −R₂₀)/ν and (cα, sα) = (R₀₀, R₁₀)/ρ:
    /// the sines and cosines of [`euler_zyx`]'s atan2 angles, with
    /// sβ² + cβ² = 1 kept as theirs is. At ρ = 0 (the singularity, refused by
    /// W⁻¹) α is atan2's 0.
    #[inline]
    fn from_rotation(r: &Mat3) -> EulerTrig {
        let (r00, r10, r20) = (r[(0, 0)], r[(1, 0)], r[(2, 0)]);
        let rho = (r00 * r00 + r10 * r10).sqrt();
        let nu = (rho * rho + r20 * r20).sqrt();
        let (sa, ca) = if rho > 0.0 { (r10 / rho, r00 / rho) } else { (0.0, 1.0) };
        EulerTrig {
            sa,
            ca,
            sb: -r20 / nu,
            cb: rho / nu,
        }
    }
}

/// W⁻¹ from the sines and cosines; `beta` only names the angle in the error.
#[inline]
fn rate_inverse(t: &EulerTrig, beta: impl FnOnce() -> f64) -> Result<Mat3> {
    let EulerTrig { sa, ca, sb, cb } = *t;
    if cb.abs() < EULER_SINGULAR_COS {
        return Err(Error::Singular {
            what: "Euler-rate matrix W (ZYX)".into(),
            detail: format!(
                "cos(beta) = {cb:.3e} at beta = {:.6} rad; condition number ~ {:.3e}",
                beta(),
                1.0 / cb.abs().max(f64::MIN_POSITIVE)
            ),
        });
    }
    let t = sb / cb;
    Ok(Mat3::new(ca * t, sa * t, 1.0, -sa, ca, 0.0, ca / cb, sa / cb, 0.0))
}

/// dW/dt along Ψ̇.
fn euler_rate_matrix_dot(t: &EulerTrig, psi_dot: &Vec3) -> Mat3 {
    let EulerTrig { sa, ca, sb, cb } = *t;
    let (da, db) = (psi_dot[0], psi_dot[1]);
    Mat3::new(
        0.0,
        -ca * da,
        -sa * cb * da - ca * sb * db,
        0.0,
        -sa * da,
        ca * cb * da - sa * sb * db,
        0.0,
        0.0,
        -cb * db,
    )
}

/// Task coordinates p = h(q) (paper (5)) of the end-effector, after FK.
pub(crate) fn task_coordinates_after_fk(task: TaskSpace, ee: &Transform, out: &mut [f64]) {
    let p = ee.pos;
    match task {
        TaskSpace::PlanarXY => {
            out[0] = p.x;
            out[1] = p.y;
        }
        TaskSpace::PlanarXYPhi => {
            out[0] = p.x;
            out[1] = p.y;
            out[2] = ee.rot[(1, 0)].atan2(ee.rot[(0, 0)]);
        }
        TaskSpace::Spatial => {
            let e = euler_zyx(&ee.rot);
            out[..3].copy_from_slice(p.as_slice());
            out[3..6].copy_from_slice(&e);
        }
    }
}

/// Writes p = h(q) into `out` (length = task dimension = n).
pub fn task_coordinates(model: &Model, data: &mut Data, q: &[f64], out: &mut [f64]) -> Result<()> {
    let task = model.task()?;
    forward_kinematics(model, data, q)?;
    if out.len() != task.dim() {
        return Err(Error::Shape {
            name: "task_coordinates output".into(),
            expected: format!("({},)", task.dim()),
            got: format!("({},)", out.len()),
        });
    }
    task_coordinates_after_fk(task, &data.ee, out);
    Ok(())
}

/// The analytic Jacobian J_a = S⁻¹·J_v (n×n) after FK and `data.jac` are filled.
/// For planar tasks it selects the rows [v_x, v_y] or [v_x, v_y, ω_z].
pub(crate) fn analytic_jacobian_after_jac(task: TaskSpace, data: &Data, out: &mut DMatrix<f64>) -> Result<()> {
    match task {
        TaskSpace::PlanarXY | TaskSpace::PlanarXYPhi => planar_rows(task, &data.jac, out),
        TaskSpace::Spatial => spatial_j_a(&rate_inverse_at_ee(data)?.1, &data.jac, out),
    }
    Ok(())
}

/// J̇_a = S⁻¹ J̇_v − S⁻¹ Ṡ S⁻¹ J_v after FK, `data.jac` and `data.jac_dot` are filled.
pub(crate) fn analytic_jacobian_dot_after_jac(
    task: TaskSpace,
    data: &Data,
    qd: &[f64],
    out: &mut DMatrix<f64>,
) -> Result<()> {
    match task {
        TaskSpace::PlanarXY | TaskSpace::PlanarXYPhi => planar_rows(task, &data.jac_dot, out),
        TaskSpace::Spatial => {
            let (trig, winv) = rate_inverse_at_ee(data)?;
            spatial_j_a_dot(&trig, &winv, data, qd, out);
        }
    }
    Ok(())
}

/// J_a and J̇_a together (what [`analytic_jacobian_after_jac`] and
/// [`analytic_jacobian_dot_after_jac`] give, bit for bit), with S⁻¹ = W⁻¹ of
/// (3) formed once.
pub(crate) fn analytic_jacobians_after_jac(
    task: TaskSpace,
    data: &Data,
    qd: &[f64],
    j_a: &mut DMatrix<f64>,
    j_a_dot: &mut DMatrix<f64>,
) -> Result<()> {
    match task {
        TaskSpace::PlanarXY | TaskSpace::PlanarXYPhi => {
            planar_rows(task, &data.jac, j_a);
            planar_rows(task, &data.jac_dot, j_a_dot);
        }
        TaskSpace::Spatial => {
            let (trig, winv) = rate_inverse_at_ee(data)?;
            spatial_j_a(&winv, &data.jac, j_a);
            spatial_j_a_dot(&trig, &winv, data, qd, j_a_dot);
        }
    }
    Ok(())
}

/// The planar task's rows of a 6 × n Jacobian (or its derivative):
/// [v_x, v_y] or [v_x, v_y, ω_z].
fn planar_rows(task: TaskSpace, src: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let rows: &[usize] = if task == TaskSpace::PlanarXY {
        &[0, 1]
    } else {
        &[0, 1, 5]
    };
    for (r, &from) in rows.iter().enumerate() {
        for c in 0..src.ncols() {
            out[(r, c)] = src[(from, c)];
        }
    }
}

/// The sines and cosines of α, β at the end-effector's rotation and W⁻¹ of
/// (3) from them, or the Euler singularity's error.
fn rate_inverse_at_ee(data: &Data) -> Result<(EulerTrig, Mat3)> {
    let trig = EulerTrig::from_rotation(&data.ee.rot);
    let winv = rate_inverse(&trig, || euler_zyx(&data.ee.rot)[1])?;
    Ok((trig, winv))
}

/// J_a = S⁻¹ J_v with S⁻¹ = diag(I, W⁻¹): the linear rows copied, the angular
/// ones through W⁻¹.
fn spatial_j_a(winv: &Mat3, jv: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    for (o, j) in out
        .as_mut_slice()
        .chunks_exact_mut(6)
        .zip(jv.as_slice().chunks_exact(6))
    {
        let e = winv * Vec3::new(j[3], j[4], j[5]);
        o[..3].copy_from_slice(&j[..3]);
        o[3..].copy_from_slice(e.as_slice());
    }
}

/// J̇_a = S⁻¹ J̇_v − S⁻¹ Ṡ S⁻¹ J_v: the angular rows W⁻¹ ω̇_j − (W⁻¹ Ẇ W⁻¹) ω_j
/// with Ẇ along Ψ̇ = W⁻¹ ω, ω = J_ω q̇.
fn spatial_j_a_dot(trig: &EulerTrig, winv: &Mat3, data: &Data, qd: &[f64], out: &mut DMatrix<f64>) {
    let (jv, jd) = (&data.jac, &data.jac_dot);
    let mut omega = Vec3::zeros();
    for (j, &v) in jv.as_slice().chunks_exact(6).zip(qd) {
        omega += Vec3::new(j[3], j[4], j[5]) * v;
    }
    let psi_dot = winv * omega;
    let wdot = euler_rate_matrix_dot(trig, &psi_dot);
    let k = winv * wdot * winv;
    let cols = jv.as_slice().chunks_exact(6).zip(jd.as_slice().chunks_exact(6));
    for (o, (j, d)) in out.as_mut_slice().chunks_exact_mut(6).zip(cols) {
        let w = Vec3::new(j[3], j[4], j[5]);
        let wd = Vec3::new(d[3], d[4], d[5]);
        let e = winv * wd - k * w;
        o[..3].copy_from_slice(&d[..3]);
        o[3..].copy_from_slice(e.as_slice());
    }
}

/// Writes the analytic Jacobian J_a = ∂h/∂q (n×n) into `out`.
pub fn analytic_jacobian(model: &Model, data: &mut Data, q: &[f64], out: &mut DMatrix<f64>) -> Result<()> {
    let task = model.task()?;
    forward_kinematics(model, data, q)?;
    check_matrix("analytic_jacobian", out.nrows(), out.ncols(), task.dim(), model.n())?;
    let mut jac = std::mem::replace(&mut data.jac, DMatrix::zeros(0, 0));
    jacobian_after_fk(model, data, &mut jac);
    data.jac = jac;
    analytic_jacobian_after_jac(task, data, out)
}

/// Writes J̇_a = d/dt J_a along q̇ (n×n) into `out`.
pub fn analytic_jacobian_dot(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    out: &mut DMatrix<f64>,
) -> Result<()> {
    let task = model.task()?;
    forward_kinematics(model, data, q)?;
    check_vector("qd", qd, model.n())?;
    check_matrix("analytic_jacobian_dot", out.nrows(), out.ncols(), task.dim(), model.n())?;
    fill_jacobians_after_fk(model, data, qd);
    analytic_jacobian_dot_after_jac(task, data, qd, out)
}

/// Fills `data.jac` and `data.jac_dot` after FK (no allocation: the buffers are
/// moved out and back).
pub(crate) fn fill_jacobians_after_fk(model: &Model, data: &mut Data, qd: &[f64]) {
    let mut jac = std::mem::replace(&mut data.jac, DMatrix::zeros(0, 0));
    let mut jd = std::mem::replace(&mut data.jac_dot, DMatrix::zeros(0, 0));
    jacobian_after_fk(model, data, &mut jac);
    jacobian_dot_after_fk(model, data, qd, &mut jd);
    data.jac = jac;
    data.jac_dot = jd;
}

/// Allocating conveniences: each makes a fresh [`Data`] and returns its result.
impl Model {
    pub fn ee_pose(&self, q: &[f64]) -> Result<Transform> {
        ee_pose(self, &mut Data::new(self), q)
    }
    pub fn jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        let mut out = DMatrix::zeros(6, self.n());
        jacobian(self, &mut Data::new(self), q, &mut out)?;
        Ok(out)
    }
    pub fn jacobian_dot(&self, q: &[f64], qd: &[f64]) -> Result<DMatrix<f64>> {
        let mut out = DMatrix::zeros(6, self.n());
        jacobian_dot(self, &mut Data::new(self), q, qd, &mut out)?;
        Ok(out)
    }
    pub fn task_coordinates(&self, q: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.task()?.dim()];
        task_coordinates(self, &mut Data::new(self), q, &mut out)?;
        Ok(out)
    }
    pub fn analytic_jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        let d = self.task()?.dim();
        let mut out = DMatrix::zeros(d, self.n());
        analytic_jacobian(self, &mut Data::new(self), q, &mut out)?;
        Ok(out)
    }
    pub fn analytic_jacobian_dot(&self, q: &[f64], qd: &[f64]) -> Result<DMatrix<f64>> {
        let d = self.task()?.dim();
        let mut out = DMatrix::zeros(d, self.n());
        analytic_jacobian_dot(self, &mut Data::new(self), q, qd, &mut out)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fk_stamps_are_never_zero_nor_repeated_across_threads() {
        // each thread runs past the end of its first block, so block refills
        // are exercised too
        let per_thread = (FK_STAMP_BLOCK + 10) as usize;
        let stamps: Vec<Vec<u64>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..3)
                .map(|_| s.spawn(move || (0..per_thread).map(|_| fresh_fk_stamp()).collect::<Vec<_>>()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let mut all: Vec<u64> = stamps.concat();
        assert_eq!(all.len(), 3 * per_thread);
        assert!(all.iter().all(|&s| s != 0));
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), 3 * per_thread, "a stamp was handed out twice");
    }
}
