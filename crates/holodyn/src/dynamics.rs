//! Joint-space dynamics M(q) q̈ + C(q, q̇) q̇ + G(q) = τ (paper (9)):
//! recursive Newton–Euler (RNEA), its Christoffel-consistent "reference"
//! variant M q̈_r + C(q, q̇) q̇_r + G, the composite-rigid-body mass matrix,
//! the Coriolis matrix, gravity, bias and forward dynamics.
//!
//! All passes run in body coordinates (Featherstone, RBDA ch. 5–6).
//!
//! ## Why the reference pass gives the Christoffel C
//!
//! With Christoffel symbols, C(q, q̇)x = ½[Ṁ(q̇)x + Ṁ(x)q̇ − ∇_q(xᵀ M q̇)] is
//! symmetric in (q̇, x), and C(q, q̇)q̇ = c(q, q̇), the Coriolis/centrifugal
//! torque that RNEA computes at q̈ = 0, g = 0. A symmetric bilinear form is
//! fixed by its quadratic form, so C(q, q̇)x is the polarisation
//! ½[c(q̇ + x) − c(q̇) − c(x)]. Polarising RNEA's two quadratic terms gives the
//! pass used here: with v the body velocity from q̇ and w the one from q̇_r,
//!   a_i = X_i a_{i−1} + S_i q̈_r,i + ½(v_i × S_i q̇_r,i + w_i × S_i q̇_i),
//!   f_i = I_i a_i + ½(v_i ×* I_i w_i + w_i ×* I_i v_i),
//! and τ_i = S_iᵀ Σ_{j ≥ i} f_j. It equals RNEA when q̇_r = q̇, and makes
//! Ṁ − 2C skew-symmetric ([P2]).

use nalgebra::DMatrix;

use crate::data::Data;
use crate::error::{check_matrix, check_vector, Error, Result};
use crate::kinematics::fk_local_unchecked;
use crate::linalg;
use crate::model::Body;
use crate::model::Model;
use crate::spatial::{Force, Inertia, Mat3, Motion, Transform, Vec3};

#[inline]
fn base_acceleration(model: &Model, with_gravity: bool) -> Motion {
    if with_gravity {
        // the base accelerates upwards by −g: gravity enters every body at once (RBDA §5.3)
        Motion::new(Vec3::zeros(), -model.gravity)
    } else {
        Motion::ZERO
    }
}

crate::dispatch::avx2_dispatch! {
/// Plain RNEA after FK: τ = M q̈ + c(q, q̇) + [G].
pub(crate) fn rnea_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qdd: &[f64],
    with_gravity: bool,
    tau: &mut [f64],
) {
    let n = model.n();
    let mut v_par = Motion::ZERO;
    let mut a_par = base_acceleration(model, with_gravity);
    for i in 0..n {
        let b = &model.bodies[i];
        let x = &data.x_local[i];
        let s = b.motion_subspace();
        let vj = s.scale(qd[i]);
        let v = x.motion_to_child(&v_par) + vj;
        let a = x.motion_to_child(&a_par) + s.scale(qdd[i]) + v.cross_motion(&vj);
        let iv = b.inertia.mul_motion(&v);
        data.f[i] = b.inertia.mul_motion(&a) + v.cross_force(&iv);
        data.v[i] = v;
        data.a[i] = a;
        v_par = v;
        a_par = a;
    }
    backward_pass(model, data, tau);
}
}

/// One body of the bias pass (RNEA at q̈ = 0): with vj = S_i q̇_i,
/// v_i = X_i v_{i−1} + vj, a_i = X_i a_{i−1} + v_i × vj and
/// f_i = I_i a_i + v_i ×* I_i v_i.
///
/// The same operations as [`rnea_after_fk`] with a zero q̈ less the
/// S_i·0 term: X a + S·0 is X a except that a −0 entry becomes +0, so every
/// result equals the full pass's as a number (`==`) and can differ from it
/// only in the sign of an entry that is zero. One addition fewer on the
/// chain a_{i−1} → a_i.
#[inline(always)]
fn bias_body(b: &Body, x: &Transform, qd: f64, v_par: &Motion, a_par: &Motion) -> (Motion, Motion, Force) {
    let vj = b.motion_subspace().scale(qd);
    let v = x.motion_to_child(v_par) + vj;
    let a = x.motion_to_child(a_par) + v.cross_motion(&vj);
    let iv = b.inertia.mul_motion(&v);
    (v, a, b.inertia.mul_motion(&a) + v.cross_force(&iv))
}

/// The forward half of the bias pass: [`bias_body`] from the base (at rest,
/// accelerating by −g) to the tip, the body forces into `f` (n).
#[inline(always)]
fn bias_forward(model: &Model, x_local: &[Transform], qd: &[f64], f: &mut [Force]) {
    let mut v_par = Motion::ZERO;
    let mut a_par = base_acceleration(model, true);
    for (((b, x), &qdi), fi) in model.bodies.iter().zip(x_local).zip(qd).zip(f.iter_mut()) {
        let (v, a, force) = bias_body(b, x, qdi, &v_par, &a_par);
        *fi = force;
        v_par = v;
        a_par = a;
    }
}

crate::dispatch::avx2_dispatch! {
/// The bias torque c(q, q̇) + G(q) after FK: RNEA at q̈ = 0 without the q̈
/// term ([`bias_body`]; equal to [`rnea_after_fk`] with q̈ = 0 up to the sign
/// of zero entries).
pub(crate) fn bias_after_fk(model: &Model, data: &mut Data, qd: &[f64], tau: &mut [f64]) {
    bias_forward(model, &data.x_local, qd, &mut data.f);
    backward_pass(model, data, tau);
}
}

/// One body of the reference pass's forward half (module docs): v_i, w_i
/// and the polarised reference acceleration a_i from the parent's.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn reference_body(
    b: &Body,
    x: &Transform,
    qd: f64,
    qd_r: f64,
    qdd_r: f64,
    v_par: &Motion,
    w_par: &Motion,
    a_par: &Motion,
) -> (Motion, Motion, Motion) {
    let s = b.motion_subspace();
    let vj = s.scale(qd);
    let wj = s.scale(qd_r);
    let v = x.motion_to_child(v_par) + vj;
    let w = x.motion_to_child(w_par) + wj;
    let cross = b.motion_cross_subspace(&v).scale(qd_r) + b.motion_cross_subspace(&w).scale(qd);
    let a = x.motion_to_child(a_par) + s.scale(qdd_r) + cross.scale(0.5);
    (v, w, a)
}

/// The reference pass's body force f_i = I_i a_i + ½(v_i ×* I_i w_i + w_i ×* I_i v_i).
#[inline(always)]
fn reference_force(b: &Body, v: &Motion, w: &Motion, a: &Motion) -> Force {
    let iv = b.inertia.mul_motion(v);
    let iw = b.inertia.mul_motion(w);
    b.inertia.mul_motion(a) + (v.cross_force(&iw) + w.cross_force(&iv)).scale(0.5)
}

crate::dispatch::avx2_dispatch! {
/// The forward half of the reference pass after FK: body velocities v (from
/// q̇) and w (from q̇_r) and the polarised reference acceleration a into
/// `data.v`, `data.w`, `data.a` (module docs). Shared by the reference pass and
/// the regressor.
pub(crate) fn reference_motion_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    with_gravity: bool,
) {
    let mut v_par = Motion::ZERO;
    let mut w_par = Motion::ZERO;
    let mut a_par = base_acceleration(model, with_gravity);
    for (i, b) in model.bodies.iter().enumerate() {
        let (v, w, a) = reference_body(b, &data.x_local[i], qd[i], qd_r[i], qdd_r[i], &v_par, &w_par, &a_par);
        data.v[i] = v;
        data.w[i] = w;
        data.a[i] = a;
        v_par = v;
        w_par = w;
        a_par = a;
    }
}
}

crate::dispatch::avx2_dispatch! {
/// The reference pass after FK: τ = M q̈_r + C(q, q̇) q̇_r + [G], with the
/// Christoffel-consistent C (module docs). Leaves v, w, a in `data` as
/// [`reference_motion_after_fk`] does.
pub(crate) fn rnea_reference_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    with_gravity: bool,
    tau: &mut [f64],
) {
    let mut v_par = Motion::ZERO;
    let mut w_par = Motion::ZERO;
    let mut a_par = base_acceleration(model, with_gravity);
    for (i, b) in model.bodies.iter().enumerate() {
        let (v, w, a) = reference_body(b, &data.x_local[i], qd[i], qd_r[i], qdd_r[i], &v_par, &w_par, &a_par);
        data.f[i] = reference_force(b, &v, &w, &a);
        data.v[i] = v;
        data.w[i] = w;
        data.a[i] = a;
        v_par = v;
        w_par = w;
        a_par = a;
    }
    backward_pass(model, data, tau);
}
}

crate::dispatch::avx2_dispatch! {
/// [`rnea_reference_after_fk`] into `tau` and, side by side, M d_j for the
/// m = `out.len() / n` joint accelerations d_j (`d`, n × m column-major) by
/// [`mass_times_after_fk`]: column j into `out[j n..(j + 1) n]`, its body
/// accelerations into `acc[j n..(j + 1) n]`, its body forces into `fd`
/// (n m, scratch). The passes share every X_i load, and their recursions —
/// the reference a_i, w_i, v_i, each a_i^{d_j} forwards; the m + 1 force
/// sets backwards ([`backward_passes`]) — are independent chains that the
/// core overlaps where the separate calls run them one after another. Every
/// operation is the separate passes', in their order: the results are
/// bitwise theirs. The affine force loop's M̂ d_j of
/// [`crate::control::HybridLaw`]; m = 1, 2 interleaved, any other m by the
/// separate passes.
#[allow(clippy::too_many_arguments)]
pub(crate) fn reference_and_mass_times_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    with_gravity: bool,
    d: &[f64],
    acc: &mut [Motion],
    fd: &mut [Force],
    tau: &mut [f64],
    out: &mut [f64],
) {
    let n = model.n();
    let m = out.len().checked_div(n).unwrap_or(0);
    let args = (qd, qd_r, qdd_r, with_gravity);
    match m {
        1 => reference_and_columns::<1, 2>(model, data, args, d, acc, fd, tau, out),
        2 => reference_and_columns::<2, 3>(model, data, args, d, acc, fd, tau, out),
        _ => {
            rnea_reference_after_fk(model, data, qd, qd_r, qdd_r, with_gravity, tau);
            for j in 0..m {
                let r = j * n..(j + 1) * n;
                mass_times_after_fk(model, data, &d[r.clone()], &mut acc[r.clone()], &mut out[r]);
            }
        }
    }
}
}

/// [`reference_and_mass_times_after_fk`] for M columns (K = M + 1 force sets).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn reference_and_columns<const M: usize, const K: usize>(
    model: &Model,
    data: &mut Data,
    (qd, qd_r, qdd_r, with_gravity): (&[f64], &[f64], &[f64], bool),
    d: &[f64],
    acc: &mut [Motion],
    fd: &mut [Force],
    tau: &mut [f64],
    out: &mut [f64],
) {
    debug_assert_eq!(K, M + 1);
    let n = model.n();
    let (d, acc, fd, out) = (&d[..M * n], &mut acc[..M * n], &mut fd[..M * n], &mut out[..M * n]);
    let mut v_par = Motion::ZERO;
    let mut w_par = Motion::ZERO;
    let mut a_par = base_acceleration(model, with_gravity);
    let mut ad_par = [Motion::ZERO; M];
    for (i, b) in model.bodies.iter().enumerate() {
        let x = &data.x_local[i];
        let (v, w, a) = reference_body(b, x, qd[i], qd_r[i], qdd_r[i], &v_par, &w_par, &a_par);
        // the forward half of mass_times_after_fk for each d_j
        for (j, ad) in ad_par.iter_mut().enumerate() {
            *ad = x.motion_to_child(ad) + b.motion_subspace().scale(d[j * n + i]);
            acc[j * n + i] = *ad;
            fd[j * n + i] = b.inertia.mul_motion(ad);
        }
        data.f[i] = reference_force(b, &v, &w, &a);
        data.v[i] = v;
        data.w[i] = w;
        data.a[i] = a;
        v_par = v;
        w_par = w;
        a_par = a;
    }
    let fd: &[Force] = fd;
    let f: [&[Force]; K] = std::array::from_fn(|k| if k == 0 { &data.f[..n] } else { &fd[(k - 1) * n..k * n] });
    let mut outs = std::iter::once(tau).chain(out.chunks_exact_mut(n));
    let taus: [&mut [f64]; K] = std::array::from_fn(|_| outs.next().unwrap());
    backward_passes(model, &data.x_local, f, taus);
}

/// τ_i = S_i · f_i with f_{i−1} += X_iᵀ f_i, from the tip down (the body
/// forces in `data.f` are left as they were).
#[inline(always)]
fn backward_pass(model: &Model, data: &Data, tau: &mut [f64]) {
    backward_passes(model, &data.x_local, [&data.f[..]], [tau]);
}

/// [`backward_pass`] for K force sets `f[k]` (n each) into `tau[k]`, side
/// by side: the K chains f_{i−1} + X_iᵀ f_i are independent, so the core
/// overlaps their latencies, and X_i is loaded once for all. The running
/// sum is carried in registers (no store and reload of f_{i−1} on the
/// chain); every set gets the single pass's operations in its order, so
/// the results are bitwise those of K separate passes.
#[inline(always)]
fn backward_passes<const K: usize>(model: &Model, x_local: &[Transform], f: [&[Force]; K], tau: [&mut [f64]; K]) {
    let n = model.n();
    if n == 0 {
        return;
    }
    let mut acc: [Force; K] = std::array::from_fn(|k| f[k][n - 1]);
    for i in (0..n).rev() {
        let s = model.bodies[i].motion_subspace();
        for k in 0..K {
            tau[k][i] = s.dot(&acc[k]);
        }
        if i > 0 {
            let x = &x_local[i];
            for k in 0..K {
                acc[k] = f[k][i - 1] + x.force_to_parent(&acc[k]);
            }
        }
    }
}

/// The input checks of every dynamics call: the workspace, each argument's
/// length and finiteness, the output's length. The common case (all good) is
/// one inlined pass — x·0 is ±0 for finite x and NaN for ±∞ or NaN, so a sum
/// of them is zero exactly when every entry is finite — and only a failing
/// call takes [`check_state_slow`] to name the culprit.
#[inline(always)]
fn check_state(model: &Model, data: &Data, args: &[(&str, &[f64])], out_len: usize) -> Result<()> {
    let n = model.n();
    let finite = |x: &[f64]| x.iter().fold(0.0f64, |a, v| a + v * 0.0) == 0.0;
    if data.n == n && out_len == n && args.iter().all(|(_, x)| x.len() == n && finite(x)) {
        return Ok(());
    }
    check_state_slow(model, data, args, out_len)
}

#[cold]
#[inline(never)]
fn check_state_slow(model: &Model, data: &Data, args: &[(&str, &[f64])], out_len: usize) -> Result<()> {
    data.check(model)?;
    let n = model.n();
    for (name, x) in args {
        check_vector(name, x, n)?;
    }
    if out_len != n {
        return Err(Error::Shape {
            name: "output".into(),
            expected: format!("({n},)"),
            got: format!("({out_len},)"),
        });
    }
    Ok(())
}

/// Inverse dynamics by RNEA: τ = M(q) q̈ + C(q, q̇) q̇ + G(q).
pub fn rnea(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64], tau: &mut [f64]) -> Result<()> {
    check_state(model, data, &[("q", q), ("qd", qd), ("qdd", qdd)], tau.len())?;
    fk_local_unchecked(model, data, q);
    rnea_after_fk(model, data, qd, qdd, true, tau);
    Ok(())
}

/// τ = M(q) q̈_r + C(q, q̇) q̇_r + G(q) with the Christoffel-consistent C: the
/// model side of the Slotine–Li regressor ([P3]), evaluated without forming Y.
pub fn rnea_reference(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    tau: &mut [f64],
) -> Result<()> {
    check_state(
        model,
        data,
        &[("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)],
        tau.len(),
    )?;
    fk_local_unchecked(model, data, q);
    rnea_reference_after_fk(model, data, qd, qd_r, qdd_r, true, tau);
    Ok(())
}

/// Gravity torque G(q).
pub fn gravity(model: &Model, data: &mut Data, q: &[f64], g: &mut [f64]) -> Result<()> {
    check_state(model, data, &[("q", q)], g.len())?;
    fk_local_unchecked(model, data, q);
    gravity_after_fk(model, data, g);
    Ok(())
}

crate::dispatch::avx2_dispatch! {
/// RNEA at q̇ = q̈ = 0 without the velocity terms: a_i = X_i a_{i−1} from the
/// base acceleration −g, f_i = I_i a_i, then the backward pass.
pub(crate) fn gravity_after_fk(model: &Model, data: &mut Data, g: &mut [f64]) {
    let mut a = base_acceleration(model, true);
    for (i, b) in model.bodies.iter().enumerate() {
        a = data.x_local[i].motion_to_child(&a);
        data.f[i] = b.inertia.mul_motion(&a);
    }
    backward_pass(model, data, g);
}
}

crate::dispatch::avx2_dispatch! {
/// The body accelerations of a joint acceleration d alone (no velocity, no
/// gravity): a_i = X_i a_{i−1} + S_i d_i into `acc` (n), the forward half of
/// [`mass_times_after_fk`].
pub(crate) fn acceleration_after_fk(model: &Model, data: &Data, d: &[f64], acc: &mut [Motion]) {
    let mut a = Motion::ZERO;
    for (i, b) in model.bodies.iter().enumerate() {
        a = data.x_local[i].motion_to_child(&a) + b.motion_subspace().scale(d[i]);
        acc[i] = a;
    }
}
}

crate::dispatch::avx2_dispatch! {
/// M(q) d by RNEA without velocity or gravity: a_i = X_i a_{i−1} + S_i d_i,
/// f_i = I_i a_i, then the backward pass into `out`. The body accelerations
/// a_i are kept in `acc` (n): the part of a reference pass's accelerations
/// that a joint acceleration d adds (the recursion is linear in q̈).
/// O(n): for a few columns of M d cheaper than the CRBA.
pub(crate) fn mass_times_after_fk(model: &Model, data: &mut Data, d: &[f64], acc: &mut [Motion], out: &mut [f64]) {
    acceleration_after_fk(model, data, d, acc);
    for ((f, b), a) in data.f.iter_mut().zip(&model.bodies).zip(acc.iter()) {
        *f = b.inertia.mul_motion(a);
    }
    backward_pass(model, data, out);
}
}

/// Bias torque C(q, q̇) q̇ + G(q) (RNEA at q̈ = 0).
pub fn bias(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], b: &mut [f64]) -> Result<()> {
    check_state(model, data, &[("q", q), ("qd", qd)], b.len())?;
    fk_local_unchecked(model, data, q);
    bias_after_fk(model, data, qd, b);
    Ok(())
}

/// Mass matrix M(q) by the composite-rigid-body algorithm (RBDA §6.2), full
/// symmetric n×n.
pub fn mass_matrix(model: &Model, data: &mut Data, q: &[f64], m: &mut DMatrix<f64>) -> Result<()> {
    check_state(model, data, &[("q", q)], model.n())?;
    if m.shape() != (model.n(), model.n()) {
        check_matrix("mass_matrix output", m.nrows(), m.ncols(), model.n(), model.n())?;
    }
    fk_local_unchecked(model, data, q);
    mass_matrix_after_fk(model, data, m);
    Ok(())
}

/// A spatial force as three (moment, force) pairs `[n_k, f_k]`, k = x, y, z:
/// the layout in which a rotation acts on both halves at once (two lanes).
type ForcePairs = [[f64; 2]; 3];

/// Xᵀ f for X = (R, p) given R and p_c = Rᵀ p: since p × (R f) = R (p_c × f),
/// Xᵀ (n, f) = (R (n + p_c × f), R f): one cross product in the child frame,
/// then the same 3×3 rotation on both halves.
#[inline(always)]
fn force_pairs_to_parent(r: &Mat3, pc: &Vec3, f: &ForcePairs) -> ForcePairs {
    let (n, l) = ([f[0][0], f[1][0], f[2][0]], [f[0][1], f[1][1], f[2][1]]);
    let t = [
        n[0] + (pc.y * l[2] - pc.z * l[1]),
        n[1] + (pc.z * l[0] - pc.x * l[2]),
        n[2] + (pc.x * l[1] - pc.y * l[0]),
    ];
    let g = [[t[0], l[0]], [t[1], l[1]], [t[2], l[2]]];
    let mut out = [[0.0; 2]; 3];
    for (k, o) in out.iter_mut().enumerate() {
        for lane in 0..2 {
            o[lane] = r[(k, 0)] * g[0][lane] + r[(k, 1)] * g[1][lane] + r[(k, 2)] * g[2][lane];
        }
    }
    out
}

crate::dispatch::avx2_dispatch! {
/// CRBA in body coordinates (RBDA §6.2), one backward sweep from the tip: the
/// composite inertia I^c_i = I_i + X_{i+1}ᵀ I^c_{i+1} X_{i+1} (one inertia
/// transform per joint, on the six distinct entries of the symmetric 3×3
/// part), its column F = I^c_i S_i (skipping the zero half of S) and the
/// entries M_ji = S_j · F as F is carried towards the base, one force
/// transform per pair j < i in the two-lane form of [`force_pairs_to_parent`].
/// The sweep goes level by level (as Pinocchio's LOCAL-convention CRBA does
/// with its block of columns): at joint i all columns F_k, k ≥ i, cross X_i
/// together, independent transforms that share one X_i.
/// M is written in full (both triangles).
///
/// (The world-frame variant — every I_i and S_i in the world, composites as
/// plain sums, M_ji = S_j · F_i — trades the n(n−1)/2 force transforms for n
/// compositions, n world inertias and denser products; under callgrind it ran
/// 14% more instructions than this on the UR5 and 9% more on the Panda.)
pub(crate) fn mass_matrix_after_fk(model: &Model, data: &mut Data, m: &mut DMatrix<f64>) {
    crba_sweep::<false>(model, data, m, &mut []);
}
}

crate::dispatch::avx2_dispatch! {
/// M(q) by [`mass_matrix_after_fk`] and the bias c(q, q̇) + G(q) by
/// [`bias_after_fk`] (into `h`), the bias's backward pass inside the CRBA's
/// sweep: both go from the tip to the base, and the bias chain
/// f_{i−1} + X_iᵀ f_i is independent of the composite-inertia chain, so the
/// core overlaps them, with one load of X_i. Bitwise the two separate calls.
/// The plant's M and h of every simulation stage.
pub(crate) fn mass_matrix_and_bias_after_fk(model: &Model, data: &mut Data, qd: &[f64], m: &mut DMatrix<f64>, h: &mut [f64]) {
    bias_forward(model, &data.x_local, qd, &mut data.f);
    crba_sweep::<true>(model, data, m, h);
}
}

/// The CRBA sweep of [`mass_matrix_after_fk`]; with `BIAS`, also the
/// backward pass of the body forces in `data.f` into `tau` (n), step i of
/// it beside step i of the sweep.
#[inline(always)]
fn crba_sweep<const BIAS: bool>(model: &Model, data: &mut Data, m: &mut DMatrix<f64>, tau: &mut [f64]) {
    let n = model.n();
    if n == 0 {
        return;
    }
    let mm = m.as_mut_slice(); // column-major, n × n
    let (bodies, xl) = (&model.bodies[..n], &data.x_local[..n]);
    let cols = &mut data.crb_cols[..n];
    let mut child = Inertia::ZERO; // X_{i+1}ᵀ I^c_{i+1} X_{i+1} in frame i
    let f = &data.f[..n];
    let mut fsum = f[n - 1]; // the bias pass's Σ_{j ≥ i} force, in frame i
    for i in (0..n).rev() {
        let b = &bodies[i];
        if BIAS {
            // backward_passes' step, for the one force set
            tau[i] = b.motion_subspace().dot(&fsum);
            if i > 0 {
                fsum = f[i - 1] + xl[i].force_to_parent(&fsum);
            }
        }
        let ic = b.inertia + child;
        let f = b.inertia_times_subspace(&ic);
        cols[i] = [[f.ang.x, f.lin.x], [f.ang.y, f.lin.y], [f.ang.z, f.lin.z]];
        // row i: M_ik = S_i · F_k for k ≥ i, every F_k now in frame i (row 0
        // has only its diagonal left: the rest was done at i = 1)
        let last = if i == 0 { 1 } else { n };
        // S_i as a local axis and lane (moment or force half): read once, not
        // per entry (the stores into M could alias the model for all LLVM knows)
        let (a, lane) = (b.axis, (b.kind == crate::model::JointKind::Prismatic) as usize);
        for (k, f) in cols[..last].iter().enumerate().skip(i) {
            let v = a.x * f[0][lane] + a.y * f[1][lane] + a.z * f[2][lane];
            mm[k * n + i] = v;
            mm[i * n + k] = v;
        }
        let x = match i {
            0 => continue,
            _ => &xl[i],
        };
        if i > 1 {
            // carry the columns F_i … F_{n−1} to frame i − 1: independent
            // transforms by the same X_i (loaded once for all of them)
            let pc = x.rot.tr_mul(&x.pos);
            for f in cols[i..].iter_mut() {
                *f = force_pairs_to_parent(&x.rot, &pc, f);
            }
        } else {
            // the last crossing feeds only row 0: S_0 · X_1ᵀ F = (X_1 S_0) · F,
            // one motion transform instead of n − 1 force transforms
            let s0 = x.motion_to_child(&bodies[0].motion_subspace());
            for (k, f) in cols.iter().enumerate().skip(1) {
                let v = s0.ang.x * f[0][0]
                    + s0.ang.y * f[1][0]
                    + s0.ang.z * f[2][0]
                    + (s0.lin.x * f[0][1] + s0.lin.y * f[1][1] + s0.lin.z * f[2][1]);
                mm[k * n] = v;
                mm[k] = v;
            }
        }
        child = x.inertia_to_parent(&ic);
    }
}

/// The Christoffel-consistent Coriolis matrix C(q, q̇), so that Ṁ − 2C is
/// skew-symmetric ([P2]) and C q̇ + G = RNEA(q, q̇, 0). Column k is the
/// reference pass with q̇_r = e_k, q̈_r = 0, g = 0 (module docs), which is
/// zero on the bodies before k.
pub fn coriolis_matrix(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], c: &mut DMatrix<f64>) -> Result<()> {
    check_state(model, data, &[("q", q), ("qd", qd)], model.n())?;
    if c.shape() != (model.n(), model.n()) {
        check_matrix("coriolis_matrix output", c.nrows(), c.ncols(), model.n(), model.n())?;
    }
    fk_local_unchecked(model, data, q);
    coriolis_matrix_after_fk(model, data, qd, c);
    Ok(())
}

crate::dispatch::avx2_dispatch! {
pub(crate) fn coriolis_matrix_after_fk(model: &Model, data: &mut Data, qd: &[f64], c: &mut DMatrix<f64>) {
    let n = model.n();
    // body velocities from q̇ and their momenta I v
    let mut v_par = Motion::ZERO;
    for i in 0..n {
        let b = &model.bodies[i];
        let v = data.x_local[i].motion_to_child(&v_par) + b.motion_subspace().scale(qd[i]);
        data.v[i] = v;
        data.iv[i] = b.inertia.mul_motion(&v);
        v_par = v;
    }
    for k in 0..n {
        // forward pass from body k with w = S_k carried outwards
        let mut w = Motion::ZERO;
        let mut a = Motion::ZERO;
        for i in k..n {
            let b = &model.bodies[i];
            let x = &data.x_local[i];
            let s = b.motion_subspace();
            let v = data.v[i];
            if i == k {
                w = s;
                a = b.motion_cross_subspace(&v).scale(0.5);
            } else {
                w = x.motion_to_child(&w);
                a = x.motion_to_child(&a) + b.motion_cross_subspace(&w).scale(0.5 * qd[i]);
            }
            let iw = b.inertia.mul_motion(&w);
            data.f[i] = b.inertia.mul_motion(&a) + (v.cross_force(&iw) + w.cross_force(&data.iv[i])).scale(0.5);
        }
        let mut acc = Force::ZERO;
        for i in (0..n).rev() {
            if i >= k {
                acc += data.f[i];
            }
            c[(i, k)] = model.bodies[i].motion_subspace().dot(&acc);
            if i > 0 {
                acc = data.x_local[i].force_to_parent(&acc);
            }
        }
    }
}
}

/// Factorises the joint-space mass matrix in place ([`linalg::cholesky_in_place`]),
/// naming the failing pivot when M is not positive definite.
pub(crate) fn factor_mass_matrix(m: &mut DMatrix<f64>) -> Result<()> {
    linalg::cholesky_in_place(m).map_err(|(j, d)| Error::Singular {
        what: "mass matrix".into(),
        detail: format!("not positive definite (pivot {j} = {d:.3e})"),
    })
}

/// Forward dynamics q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − G(q)), by the CRBA with the
/// bias pass in its sweep ([`mass_matrix_and_bias_after_fk`]) and a Cholesky
/// solve.
pub fn forward_dynamics(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
    qdd: &mut [f64],
) -> Result<()> {
    check_state(model, data, &[("q", q), ("qd", qd), ("tau", tau)], qdd.len())?;
    fk_local_unchecked(model, data, q);
    forward_dynamics_after_fk(model, data, qd, tau, qdd)
}

pub(crate) fn forward_dynamics_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    tau: &[f64],
    qdd: &mut [f64],
) -> Result<()> {
    let mut m = std::mem::replace(&mut data.mat_a, DMatrix::zeros(0, 0));
    mass_matrix_and_bias_after_fk(model, data, qd, &mut m, qdd);
    for i in 0..qdd.len() {
        qdd[i] = tau[i] - qdd[i];
    }
    let r = factor_mass_matrix(&mut m);
    if r.is_ok() {
        linalg::cholesky_solve_in_place(&m, qdd);
    }
    data.mat_a = m;
    r
}

/// Allocating conveniences: each makes a fresh [`Data`] and returns its result.
impl Model {
    pub fn rnea(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n()];
        rnea(self, &mut Data::new(self), q, qd, qdd, &mut out)?;
        Ok(out)
    }
    pub fn rnea_reference(&self, q: &[f64], qd: &[f64], qd_r: &[f64], qdd_r: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n()];
        rnea_reference(self, &mut Data::new(self), q, qd, qd_r, qdd_r, &mut out)?;
        Ok(out)
    }
    pub fn mass_matrix(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        let mut out = DMatrix::zeros(self.n(), self.n());
        mass_matrix(self, &mut Data::new(self), q, &mut out)?;
        Ok(out)
    }
    pub fn coriolis_matrix(&self, q: &[f64], qd: &[f64]) -> Result<DMatrix<f64>> {
        let mut out = DMatrix::zeros(self.n(), self.n());
        coriolis_matrix(self, &mut Data::new(self), q, qd, &mut out)?;
        Ok(out)
    }
    pub fn gravity(&self, q: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n()];
        gravity(self, &mut Data::new(self), q, &mut out)?;
        Ok(out)
    }
    pub fn bias(&self, q: &[f64], qd: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n()];
        bias(self, &mut Data::new(self), q, qd, &mut out)?;
        Ok(out)
    }
    pub fn forward_dynamics(&self, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n()];
        forward_dynamics(self, &mut Data::new(self), q, qd, tau, &mut out)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    //! The fused passes against the passes as they were written before
    //! fusing (kept here as oracles: body forces stored, f_{i−1} += X_iᵀ f_i
    //! through memory, one pass per call), bit for bit, on the PUMA 560, the
    //! UR5 and the Panda (when example-robot-data is installed) and random
    //! chains with prismatic joints, with the AVX2 kernels and without.
    use super::*;
    use crate::model::JointKind;
    use crate::prng::SplitMix64;

    fn old_backward_pass(model: &Model, data: &mut Data, tau: &mut [f64]) {
        for i in (0..model.n()).rev() {
            let f = data.f[i];
            tau[i] = model.bodies[i].motion_subspace().dot(&f);
            if i > 0 {
                let fp = data.x_local[i].force_to_parent(&f);
                data.f[i - 1] += fp;
            }
        }
    }

    fn old_rnea(model: &Model, data: &mut Data, qd: &[f64], qdd: &[f64], tau: &mut [f64]) {
        let mut v_par = Motion::ZERO;
        let mut a_par = base_acceleration(model, true);
        for i in 0..model.n() {
            let b = &model.bodies[i];
            let x = &data.x_local[i];
            let s = b.motion_subspace();
            let vj = s.scale(qd[i]);
            let v = x.motion_to_child(&v_par) + vj;
            let a = x.motion_to_child(&a_par) + s.scale(qdd[i]) + v.cross_motion(&vj);
            let iv = b.inertia.mul_motion(&v);
            data.f[i] = b.inertia.mul_motion(&a) + v.cross_force(&iv);
            v_par = v;
            a_par = a;
        }
        old_backward_pass(model, data, tau);
    }

    #[allow(clippy::too_many_arguments)]
    fn old_rnea_reference(model: &Model, data: &mut Data, qd: &[f64], qd_r: &[f64], qdd_r: &[f64], tau: &mut [f64]) {
        reference_motion_after_fk(model, data, qd, qd_r, qdd_r, true);
        for (i, b) in model.bodies.iter().enumerate() {
            let (v, w) = (data.v[i], data.w[i]);
            let iv = b.inertia.mul_motion(&v);
            let iw = b.inertia.mul_motion(&w);
            data.f[i] = b.inertia.mul_motion(&data.a[i]) + (v.cross_force(&iw) + w.cross_force(&iv)).scale(0.5);
        }
        old_backward_pass(model, data, tau);
    }

    fn old_mass_times(model: &Model, data: &mut Data, d: &[f64], acc: &mut [Motion], out: &mut [f64]) {
        acceleration_after_fk(model, data, d, acc);
        for ((f, b), a) in data.f.iter_mut().zip(&model.bodies).zip(acc.iter()) {
            *f = b.inertia.mul_motion(a);
        }
        old_backward_pass(model, data, out);
    }

    fn bits(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    fn motion_bits(x: &[Motion]) -> Vec<u64> {
        x.iter()
            .flat_map(|m| {
                m.ang
                    .iter()
                    .chain(m.lin.iter())
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// A random chain whose joints in `prismatic` are prismatic.
    fn random_chain(n: usize, prismatic: &[usize], seed: u64) -> Model {
        let mut rng = SplitMix64::new(seed);
        let mut u = |lo: f64, hi: f64| rng.uniform(lo, hi);
        let bodies = (0..n)
            .map(|i| {
                let mass = u(0.5, 5.0);
                let c = Vec3::new(u(-0.2, 0.2), u(-0.2, 0.2), u(-0.2, 0.2));
                let d = Mat3::from_diagonal(&Vec3::new(u(0.01, 0.1), u(0.01, 0.1), u(0.01, 0.1)));
                let r = Transform::from_xyz_rpy([0.0; 3], [u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0)]).rot;
                Body {
                    name: format!("b{i}"),
                    joint_name: format!("j{i}"),
                    kind: if prismatic.contains(&i) {
                        JointKind::Prismatic
                    } else {
                        JointKind::Revolute
                    },
                    axis: Vec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)),
                    placement: Transform::from_xyz_rpy(
                        [u(-0.4, 0.4), u(-0.4, 0.4), u(-0.4, 0.4)],
                        [u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0)],
                    ),
                    inertia: Inertia::from_com(mass, c, r * d * r.transpose()),
                    limits: None,
                }
            })
            .collect();
        Model::new(
            format!("random{n}"),
            bodies,
            Vec3::new(0.3, -0.2, -9.81),
            "tool",
            Transform::IDENTITY,
        )
        .unwrap()
    }

    /// example-robot-data's URDF at `rel` (env `EXAMPLE_ROBOT_DATA_DIR`, else
    /// found through Python's pinocchio), if installed.
    fn erd_robot(rel: &str, ee: &str, locked: &[&str]) -> Option<Model> {
        use crate::urdf::{from_urdf_file, UrdfOptions};
        let dir = match std::env::var("EXAMPLE_ROBOT_DATA_DIR") {
            Ok(d) => std::path::PathBuf::from(d),
            Err(_) => {
                let out = std::process::Command::new("python3")
                    .args([
                        "-c",
                        "import pathlib, pinocchio; print(pathlib.Path(pinocchio.__file__).parents[4] / \
                         'share/example-robot-data/robots')",
                    ])
                    .output()
                    .ok()?;
                std::path::PathBuf::from(String::from_utf8(out.stdout).ok()?.trim())
            }
        };
        let path = dir.join(rel);
        let opts = UrdfOptions {
            end_effector: Some(ee.into()),
            locked_joints: locked.iter().map(|j| (j.to_string(), 0.0)).collect(),
            ..Default::default()
        };
        path.is_file().then(|| from_urdf_file(&path, &opts).unwrap())
    }

    fn models() -> Vec<Model> {
        let mut v = vec![
            crate::robots::puma560(),
            random_chain(7, &[2, 5], 11),
            random_chain(6, &[0], 12),
            random_chain(3, &[0, 1, 2], 13),
            random_chain(1, &[], 14),
        ];
        v.extend(erd_robot("ur_description/urdf/ur5_robot.urdf", "tool0", &[]));
        v.extend(erd_robot(
            "panda_description/urdf/panda.urdf",
            "panda_hand_tcp",
            &["panda_finger_joint1", "panda_finger_joint2"],
        ));
        v
    }

    /// Runs `check` at random states of every model, with and without AVX2.
    fn at_random_states(mut check: impl FnMut(&Model, &mut Data, &mut SplitMix64)) {
        let mut rng = SplitMix64::new(3);
        for model in &models() {
            let mut data = Data::new(model);
            for avx2 in [true, false] {
                crate::dispatch::set_avx2(avx2);
                for _ in 0..10 {
                    let q: Vec<f64> = (0..model.n()).map(|_| rng.uniform(-3.0, 3.0)).collect();
                    fk_local_unchecked(model, &mut data, &q);
                    check(model, &mut data, &mut rng);
                }
            }
            crate::dispatch::set_avx2(true);
        }
    }

    fn random_vec(rng: &mut SplitMix64, n: usize) -> Vec<f64> {
        (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect()
    }

    #[test]
    fn reference_and_mass_times_are_the_separate_passes_bitwise() {
        at_random_states(|model, data, rng| {
            let n = model.n();
            let (qd, qd_r, qdd_r) = (random_vec(rng, n), random_vec(rng, n), random_vec(rng, n));
            for m in 0..=3 {
                let d = random_vec(rng, n * m);
                let mut want = vec![0.0; n];
                old_rnea_reference(model, data, &qd, &qd_r, &qdd_r, &mut want);
                let (v, w, a) = (data.v.clone(), data.w.clone(), data.a.clone());
                let (mut want_acc, mut want_out) = (vec![Motion::ZERO; n * m], vec![0.0; n * m]);
                for j in 0..m {
                    let r = j * n..(j + 1) * n;
                    old_mass_times(model, data, &d[r.clone()], &mut want_acc[r.clone()], &mut want_out[r]);
                }
                let (mut tau, mut acc, mut out) = (vec![0.0; n], vec![Motion::ZERO; n * m], vec![0.0; n * m]);
                let mut fd = vec![Force::ZERO; n * m];
                reference_and_mass_times_after_fk(
                    model, data, &qd, &qd_r, &qdd_r, true, &d, &mut acc, &mut fd, &mut tau, &mut out,
                );
                assert_eq!(bits(&tau), bits(&want), "{} m = {m}: reference torque", model.name);
                assert_eq!(bits(&out), bits(&want_out), "{} m = {m}: M d_j", model.name);
                assert_eq!(motion_bits(&acc), motion_bits(&want_acc), "{} m = {m}: a^d", model.name);
                assert_eq!(motion_bits(&data.v), motion_bits(&v), "{}: v", model.name);
                assert_eq!(motion_bits(&data.w), motion_bits(&w), "{}: w", model.name);
                assert_eq!(motion_bits(&data.a), motion_bits(&a), "{}: a", model.name);
                // and the reference pass alone
                let mut alone = vec![0.0; n];
                rnea_reference_after_fk(model, data, &qd, &qd_r, &qdd_r, true, &mut alone);
                assert_eq!(bits(&alone), bits(&want), "{}: rnea_reference_after_fk", model.name);
                for j in 0..m {
                    let r = j * n..(j + 1) * n;
                    let mut one = vec![0.0; n];
                    mass_times_after_fk(model, data, &d[r.clone()], &mut acc[r.clone()], &mut one);
                    assert_eq!(bits(&one), bits(&want_out[r]), "{}: mass_times_after_fk", model.name);
                }
            }
        });
    }

    #[test]
    fn fused_plant_pass_is_the_crba_and_the_bias_bitwise() {
        at_random_states(|model, data, rng| {
            let n = model.n();
            let qd = random_vec(rng, n);
            let (mut want_m, mut got_m) = (DMatrix::zeros(n, n), DMatrix::from_element(n, n, f64::NAN));
            mass_matrix_after_fk(model, data, &mut want_m);
            let (mut want_h, mut got_h) = (vec![0.0; n], vec![f64::NAN; n]);
            bias_after_fk(model, data, &qd, &mut want_h);
            mass_matrix_and_bias_after_fk(model, data, &qd, &mut got_m, &mut got_h);
            assert_eq!(bits(got_m.as_slice()), bits(want_m.as_slice()), "{}: M", model.name);
            assert_eq!(bits(&got_h), bits(&want_h), "{}: h", model.name);
        });
    }

    #[test]
    fn bias_pass_equals_rnea_at_zero_acceleration() {
        at_random_states(|model, data, rng| {
            let n = model.n();
            let zeros = vec![0.0; n];
            // at rest too, where the exact zeros of G (a joint axis along g) show up
            for qd in [random_vec(rng, n), zeros.clone()] {
                let (mut want, mut got) = (vec![0.0; n], vec![f64::NAN; n]);
                old_rnea(model, data, &qd, &zeros, &mut want);
                bias_after_fk(model, data, &qd, &mut got);
                // equal as numbers; bitwise but for the sign of a zero
                for i in 0..n {
                    assert!(got[i] == want[i], "{} joint {i}: {} vs {}", model.name, got[i], want[i]);
                    if want[i] != 0.0 {
                        assert_eq!(got[i].to_bits(), want[i].to_bits(), "{} joint {i}", model.name);
                    }
                }
                let mut full = vec![0.0; n];
                rnea_after_fk(model, data, &qd, &zeros, true, &mut full);
                assert_eq!(bits(&full), bits(&want), "{}: rnea_after_fk", model.name);
            }
        });
    }
}
