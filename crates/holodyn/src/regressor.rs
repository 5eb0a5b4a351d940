//! The Slotine–Li regressor Y(q, q̇, q̇_r, q̈_r) with
//! Y Θ = M(q) q̈_r + C(q, q̇) q̇_r + G(q) (the paper's \[P3\], with x = q̇_r and
//! z = q̈_r), computed recursively in O(n²) without touching the heap.
//!
//! ## The recursion
//!
//! The reference pass of [`crate::dynamics`] gives, per body i in body
//! coordinates (internal `(ang, lin)` order),
//!   a_i = X_i a_{i−1} + S_i q̈_r,i + ½(v_i × S_i q̇_r,i + w_i × S_i q̇_i),
//!   f_i = I_i a_i + ½(v_i ×* I_i w_i + w_i ×* I_i v_i),
//! with v from q̇, w from q̇_r and gravity as a base acceleration. f_i is
//! linear in θ_i = (m, h, Ī): f_i = A_i(a_i, v_i, w_i) θ_i with, writing
//! ℓ = a_lin + ½(v_ang × w_lin + w_ang × v_lin) and α = a_ang,
//!
//! ```text
//!            m     h = m·c                                   Ī (6 entries)
//! ang rows [ 0    −[ℓ×]                        E(α) + ½([v_ang×] E(w_ang) + [w_ang×] E(v_ang)) ]
//! lin rows [ ℓ    [α×] + ½(w vᵀ + v wᵀ) − (v·w) 1   (angular parts)      0                     ]
//! ```
//!
//! where E(x) is the 3×6 matrix with Ī x = E(x) [Ixx, Ixy, Iyy, Ixz, Iyz, Izz]ᵀ
//! (see [`body_regressor`]). The torque τ_k = S_kᵀ Σ_{i ≥ k} (X_{k→i})ᵀ f_i, so
//! Y[k, block i] = (S_k expressed in frame i)ᵀ A_i for k ≤ i and 0 for k > i.
//! S_k is carried outwards with one motion transform per pair (k, i).
//!
//! The same identity gives Yᵀ u in O(n) without forming Y: block i is
//! A_iᵀ U_i with U_i = X_i U_{i−1} + S_i u_i ([`regressor_transpose_mul`];
//! the adaptive law's Ȳ_cᵀ X_s = Yᵀ J_c⁻¹ X_s, (30), (33)).
//!
//! ## Parameter order
//!
//! Columns 0..10n: body by body, `[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`
//! about the body-frame origin in body coordinates ([`Model::parameters`]).
//! With [`RegressorOptions`], extra per-joint columns follow, in blocks of n:
//! first viscous friction F_v (column value q̇_k), then Coulomb friction F_c
//! (sign q̇_k, with sign 0 = 0), then armature (rotor) inertia I_a (q̈_r,k);
//! only the enabled blocks are present, in that order.

use nalgebra::DMatrix;

use crate::data::Data;
use crate::error::{check_matrix, check_vector, Error, Result};
use crate::model::{Model, PARAMS_PER_BODY};
use crate::spatial::{skew, Mat3, Motion, Vec3};

pub use crate::data::BodyRegressor;

/// Optional per-joint columns appended after the 10n inertial columns
/// (module docs give the order). All off by default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RegressorOptions {
    /// Viscous friction: τ_k += F_v,k q̇_k.
    pub viscous: bool,
    /// Coulomb friction: τ_k += F_c,k sign(q̇_k).
    pub coulomb: bool,
    /// Armature (reflected rotor) inertia: τ_k += I_a,k q̈_r,k.
    pub armature: bool,
}

impl RegressorOptions {
    /// All extra columns enabled.
    pub const ALL: RegressorOptions = RegressorOptions {
        viscous: true,
        coulomb: true,
        armature: true,
    };

    /// Number of enabled extra blocks (each has n columns).
    pub fn blocks(&self) -> usize {
        self.viscous as usize + self.coulomb as usize + self.armature as usize
    }

    /// Total number of regressor columns for n joints: 10n + blocks·n.
    pub fn columns(&self, n: usize) -> usize {
        (PARAMS_PER_BODY + self.blocks()) * n
    }
}

const PARAM_NAMES: [&str; PARAMS_PER_BODY] = crate::model::PARAMETER_NAMES;

/// Names of the regressor columns, e.g. `"link2.mcx"`, `"joint1.Fv"`,
/// `"joint1.Fc"`, `"joint1.Ia"`, in column order.
pub fn parameter_names(model: &Model, options: &RegressorOptions) -> Vec<String> {
    let mut names = Vec::with_capacity(options.columns(model.n()));
    for b in &model.bodies {
        for p in PARAM_NAMES {
            names.push(format!("{}.{}", b.name, p));
        }
    }
    for (on, tag) in [
        (options.viscous, "Fv"),
        (options.coulomb, "Fc"),
        (options.armature, "Ia"),
    ] {
        if on {
            for b in &model.bodies {
                names.push(format!("{}.{}", b.joint_name, tag));
            }
        }
    }
    names
}

/// The full parameter vector for `options`: Θ from the model followed by the
/// given friction/armature values (each slice length n, used only when the
/// block is enabled).
pub fn parameters_with_extras(
    model: &Model,
    options: &RegressorOptions,
    viscous: &[f64],
    coulomb: &[f64],
    armature: &[f64],
) -> Result<Vec<f64>> {
    let mut p = model.parameters();
    for (on, name, x) in [
        (options.viscous, "viscous", viscous),
        (options.coulomb, "coulomb", coulomb),
        (options.armature, "armature", armature),
    ] {
        if on {
            check_vector(name, x, model.n())?;
            p.extend_from_slice(x);
        }
    }
    Ok(p)
}

/// Where a kernel writes Y: abstracts column-major `DMatrix` and row-major slices.
pub(crate) trait Sink {
    fn set(&mut self, r: usize, c: usize, v: f64);
}

impl Sink for DMatrix<f64> {
    #[inline(always)]
    fn set(&mut self, r: usize, c: usize, v: f64) {
        self[(r, c)] = v;
    }
}

/// A row-major block of rows `row0..row0+n` in a matrix with `ncols` columns.
pub(crate) struct RowMajor<'a> {
    pub buf: &'a mut [f64],
    pub ncols: usize,
    pub row0: usize,
}

impl Sink for RowMajor<'_> {
    #[inline(always)]
    fn set(&mut self, r: usize, c: usize, v: f64) {
        self.buf[(self.row0 + r) * self.ncols + c] = v;
    }
}

/// Ī x for the symmetric basis matrix of parameter p (0 = Ixx, 1 = Ixy, 2 = Iyy,
/// 3 = Ixz, 4 = Iyz, 5 = Izz): column p of E(x).
#[inline(always)]
fn basis_mul(p: usize, x: &Vec3) -> Vec3 {
    match p {
        0 => Vec3::new(x.x, 0.0, 0.0),
        1 => Vec3::new(x.y, x.x, 0.0),
        2 => Vec3::new(0.0, x.y, 0.0),
        3 => Vec3::new(x.z, 0.0, x.x),
        4 => Vec3::new(0.0, x.z, x.y),
        _ => Vec3::new(0.0, 0.0, x.z),
    }
}

/// The body regressor A(a, v, w) with f = A θ for the polarised body force
/// f = I a + ½(v ×* I w + w ×* I v) (module docs), rows `(ang, lin)`.
/// With w = v it is the inverse-dynamics body regressor of I a + v ×* I v.
#[inline(always)]
pub fn body_regressor(a: &Motion, v: &Motion, w: &Motion) -> BodyRegressor {
    let mut out = [[0.0; PARAMS_PER_BODY]; 6];
    let alpha = a.ang;
    let ell = a.lin + (v.ang.cross(&w.lin) + w.ang.cross(&v.lin)) * 0.5;
    // mass column: lin rows only
    for r in 0..3 {
        out[3 + r][0] = ell[r];
    }
    // first moments h: ang rows −[ℓ×], lin rows [α×] + ½(w vᵀ + v wᵀ) − (v·w)1
    let neg_ell = -skew(&ell);
    let hl: Mat3 = skew(&alpha) + (w.ang * v.ang.transpose() + v.ang * w.ang.transpose()) * 0.5
        - Mat3::identity() * v.ang.dot(&w.ang);
    for r in 0..3 {
        for c in 0..3 {
            out[r][1 + c] = neg_ell[(r, c)];
            out[3 + r][1 + c] = hl[(r, c)];
        }
    }
    // rotational inertia about the origin: ang rows only
    for p in 0..6 {
        let col =
            basis_mul(p, &alpha) + (v.ang.cross(&basis_mul(p, &w.ang)) + w.ang.cross(&basis_mul(p, &v.ang))) * 0.5;
        for r in 0..3 {
            out[r][4 + p] = col[r];
        }
    }
    out
}

/// A(a, v, w)ᵀ u for the body regressor of [`body_regressor`] without
/// forming it: u · f(θ) with f = I a + ½(v ×* I w + w ×* I v) and
/// (v ×* F) · u = −F · (v × u) is
/// u·(I a) − ½ (v × u)·(I w) − ½ (w × u)·(I v), a sum of three bilinear
/// forms yᵀ I(θ) x whose θ-gradients are closed forms: with
/// I x = (Ī x_ang + h × x_lin, m x_lin − h × x_ang) (rows `(ang, lin)`),
/// ∂/∂m = x_lin · y_lin, ∂/∂h = x_lin × y_ang − x_ang × y_lin and
/// ∂/∂Ī = the symmetric y_ang x_angᵀ over [Ixx, Ixy, Iyy, Ixz, Iyz, Izz].
#[inline(always)]
pub fn body_regressor_transpose_mul(a: &Motion, v: &Motion, w: &Motion, u: &Motion) -> [f64; PARAMS_PER_BODY] {
    // the pairs (x, y): (a, u), (−½ w, v × u), (−½ v, w × u)
    let (vu, wu) = (v.cross_motion(u), w.cross_motion(u));
    let (w2, v2) = (w.scale(-0.5), v.scale(-0.5));
    let pairs = [(a, u), (&w2, &vu), (&v2, &wu)];
    let mut mass = 0.0;
    let mut h = Vec3::zeros();
    let mut rot = [0.0; 6];
    for (x, y) in pairs {
        let (xa, xl, ya, yl) = (&x.ang, &x.lin, &y.ang, &y.lin);
        mass += xl.dot(yl);
        h += xl.cross(ya) - xa.cross(yl);
        rot[0] += ya.x * xa.x;
        rot[1] += ya.x * xa.y + ya.y * xa.x;
        rot[2] += ya.y * xa.y;
        rot[3] += ya.x * xa.z + ya.z * xa.x;
        rot[4] += ya.y * xa.z + ya.z * xa.y;
        rot[5] += ya.z * xa.z;
    }
    [mass, h.x, h.y, h.z, rot[0], rot[1], rot[2], rot[3], rot[4], rot[5]]
}

crate::dispatch::avx2_dispatch! {
/// Yᵀ u (10n) without forming Y, after the reference forward pass
/// ([`crate::dynamics::reference_motion_after_fk`]: `data.v`, `data.w`,
/// `data.a` at q̇, q̇_r, q̈_r; FK in `data`). Since
/// Y[k, block i] = (S_k expressed in frame i)ᵀ A_i for k ≤ i (module docs),
/// block i of Yᵀ u is Σ_{k ≤ i} u_k A_iᵀ X_{k→i} S_k = A_iᵀ U_i with
/// U_i = X_i U_{i−1} + S_i u_i: the body velocity the joint rates u produce,
/// one motion transform per body. O(n) where Yᵀ u from Y is O(n²).
/// The adaptation law's Ȳ_cᵀ X_s = Yᵀ J_c⁻¹ X_s ((30), (33)).
pub(crate) fn regressor_transpose_mul_after_motion(model: &Model, data: &Data, u: &[f64], out: &mut [f64]) {
    let mut u_par = Motion::ZERO;
    let motion = data.a.iter().zip(data.v.iter().zip(&data.w));
    let per_body = model.bodies.iter().zip(&data.x_local).zip(u).zip(motion);
    for ((((b, x), &uj), (a, (v, w))), o) in per_body.zip(out.chunks_exact_mut(PARAMS_PER_BODY)) {
        let ui = x.motion_to_child(&u_par) + b.motion_subspace().scale(uj);
        o.copy_from_slice(&body_regressor_transpose_mul(a, v, w, &ui));
        u_par = ui;
    }
}
}

crate::dispatch::avx2_dispatch! {
/// Ȳ_c = J_c⁻ᵀ Y (n × 10n, paper (30)) without forming Y, after the
/// reference forward pass ([`crate::dynamics::reference_motion_after_fk`];
/// FK in `data`), with `jc_inv` = J_c⁻¹ (n × n); `out` is n × 10n.
///
/// Row r of Ȳ_c is Yᵀ d_r for the column d_r of J_c⁻¹, so (as in
/// [`regressor_transpose_mul_after_motion`]) its block i is A_iᵀ U_i^r with
/// U_i^r = X_i U_{i−1}^r + S_i d_r,i, the body velocity of the joint rates
/// d_r, and A_i body i's regressor (formed once, its zero blocks skipped).
/// All n rows go together: U_i is a 6 × n array whose rows are the six
/// components over r, so the transform by X_i and the contraction with A_i
/// are axpys of length n (SIMD-friendly) and block i of Ȳ_c is written
/// column by column. The multiplications are about those of forming Y and
/// multiplying it by J_c⁻ᵀ (n² (row, body) pairs of ~65 against n(n+1)/2
/// pairs for Y plus 5n²(n+1) for the product), without Y written and read
/// back; n = 1..=7 run with the array on the stack, larger n row by row.
pub(crate) fn constraint_regressor_after_motion(model: &Model, data: &mut Data, jc_inv: &DMatrix<f64>, out: &mut DMatrix<f64>) {
    let n = model.n();
    for i in 0..n {
        data.reg_a[i] = body_regressor(&data.a[i], &data.v[i], &data.w[i]);
    }
    let (d, y) = (jc_inv.as_slice(), out.as_mut_slice());
    match n {
        6 => constraint_regressor_fixed::<6>(model, data, d, y),
        7 => constraint_regressor_fixed::<7>(model, data, d, y),
        5 => constraint_regressor_fixed::<5>(model, data, d, y),
        4 => constraint_regressor_fixed::<4>(model, data, d, y),
        3 => constraint_regressor_fixed::<3>(model, data, d, y),
        2 => constraint_regressor_fixed::<2>(model, data, d, y),
        1 => constraint_regressor_fixed::<1>(model, data, d, y),
        _ => constraint_regressor_by_rows(model, data, d, y),
    }
}
}

/// The rows of body i's regressor A_i (rows `(ang, lin)`) that can be nonzero
/// in parameter column c: the mass column has no angular rows, the
/// rotational-inertia columns no linear rows.
#[inline(always)]
fn body_regressor_rows(c: usize) -> std::ops::Range<usize> {
    match c {
        0 => 3..6,
        1..=3 => 0..6,
        _ => 0..3,
    }
}

/// [`constraint_regressor_after_motion`] for n = N with U_i (6 × N) on the
/// stack; `d` = J_c⁻¹ and `y` = Ȳ_c column-major.
#[inline(always)]
fn constraint_regressor_fixed<const N: usize>(model: &Model, data: &Data, d: &[f64], y: &mut [f64]) {
    let mut u = [[0.0f64; N]; 6];
    for (i, ((b, x), ai)) in model.bodies.iter().zip(&data.x_local).zip(&data.reg_a).enumerate() {
        if i > 0 {
            // U ← X_i U: ang ← Rᵀ ang, lin ← Rᵀ (lin − p × ang)
            let (r, p) = (&x.rot, &x.pos);
            let mut t = [[0.0f64; N]; 3];
            for c in 0..N {
                let (a0, a1, a2) = (u[0][c], u[1][c], u[2][c]);
                t[0][c] = u[3][c] - (p.y * a2 - p.z * a1);
                t[1][c] = u[4][c] - (p.z * a0 - p.x * a2);
                t[2][c] = u[5][c] - (p.x * a1 - p.y * a0);
            }
            let mut next = [[0.0f64; N]; 6];
            for j in 0..3 {
                let (r0, r1, r2) = (r[(0, j)], r[(1, j)], r[(2, j)]);
                for c in 0..N {
                    next[j][c] = r0 * u[0][c] + r1 * u[1][c] + r2 * u[2][c];
                    next[3 + j][c] = r0 * t[0][c] + r1 * t[1][c] + r2 * t[2][c];
                }
            }
            u = next;
        }
        // + S_i d_r,i for every r: row i of J_c⁻¹
        let s = b.motion_subspace();
        let sv = [s.ang.x, s.ang.y, s.ang.z, s.lin.x, s.lin.y, s.lin.z];
        for (uk, &sk) in u.iter_mut().zip(&sv) {
            if sk != 0.0 {
                for (c, ukc) in uk.iter_mut().enumerate() {
                    *ukc += sk * d[c * N + i];
                }
            }
        }
        // block i of Ȳ_c: column 10i + c is Σ_k A_i[k][c] U[k] over the rows
        // k of body_regressor_rows(c), each column group with its own
        // constant row range (so that the loops unroll)
        let block = &mut y[PARAMS_PER_BODY * i * N..PARAMS_PER_BODY * (i + 1) * N];
        let (mass, rest) = block.split_at_mut(N);
        let (first, rot) = rest.split_at_mut(3 * N);
        combine_rows(mass, &u, ai, 0, 3..6);
        for (c, col) in first.chunks_exact_mut(N).enumerate() {
            combine_rows(col, &u, ai, 1 + c, 0..6);
        }
        for (c, col) in rot.chunks_exact_mut(N).enumerate() {
            combine_rows(col, &u, ai, 4 + c, 0..3);
        }
    }
}

/// col = Σ_{k ∈ rows} A[k][c] U[k] (a column of [`constraint_regressor_fixed`]'s block).
#[inline(always)]
fn combine_rows<const N: usize>(
    col: &mut [f64],
    u: &[[f64; N]; 6],
    a: &BodyRegressor,
    c: usize,
    rows: std::ops::Range<usize>,
) {
    let mut acc = [0.0f64; N];
    for k in rows {
        let a = a[k][c];
        for (acc_r, ukr) in acc.iter_mut().zip(&u[k]) {
            *acc_r += a * ukr;
        }
    }
    col.copy_from_slice(&acc);
}

/// [`constraint_regressor_after_motion`] for any n, one row r of Ȳ_c at a time.
fn constraint_regressor_by_rows(model: &Model, data: &Data, d: &[f64], y: &mut [f64]) {
    let n = model.n();
    for r in 0..n {
        let d_r = &d[r * n..(r + 1) * n];
        let mut u_par = Motion::ZERO;
        for (i, ((b, x), ai)) in model.bodies.iter().zip(&data.x_local).zip(&data.reg_a).enumerate() {
            let u = x.motion_to_child(&u_par) + b.motion_subspace().scale(d_r[i]);
            let sv = [u.ang.x, u.ang.y, u.ang.z, u.lin.x, u.lin.y, u.lin.z];
            for c in 0..PARAMS_PER_BODY {
                y[(PARAMS_PER_BODY * i + c) * n + r] = body_regressor_rows(c).map(|k| sv[k] * ai[k][c]).sum();
            }
            u_par = u;
        }
    }
}

/// Yᵀ u for the Slotine–Li regressor Y(q, q̇, q̇_r, q̈_r) of [`regressor`]
/// (10n, the inertial columns), computed in O(n) without forming Y
/// ([`regressor_transpose_mul_after_motion`] gives the identity).
/// Allocation-free.
#[allow(clippy::too_many_arguments)]
pub fn regressor_transpose_mul(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    u: &[f64],
    out: &mut [f64],
) -> Result<()> {
    let n = model.n();
    check_inputs(
        model,
        data,
        &[("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r), ("u", u)],
    )?;
    if out.len() != PARAMS_PER_BODY * n {
        return Err(Error::Shape {
            name: "regressor_transpose_mul output".into(),
            expected: format!("({},)", PARAMS_PER_BODY * n),
            got: format!("({},)", out.len()),
        });
    }
    crate::kinematics::fk_local_unchecked(model, data, q);
    crate::dynamics::reference_motion_after_fk(model, data, qd, qd_r, qdd_r, true);
    regressor_transpose_mul_after_motion(model, data, u, out);
    Ok(())
}

/// The recursive kernel after FK: writes the n × options.columns(n) regressor into `out`.
/// (AVX2-compiled where the CPU has it, as in [`crate::dispatch`].)
pub(crate) fn regressor_kernel<S: Sink>(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    options: &RegressorOptions,
    out: &mut S,
) {
    #[cfg(target_arch = "x86_64")]
    if crate::dispatch::use_avx2() {
        // SAFETY: the CPU has AVX2.
        return unsafe { regressor_kernel_avx2(model, data, qd, qd_r, qdd_r, options, out) };
    }
    regressor_kernel_impl(model, data, qd, qd_r, qdd_r, options, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn regressor_kernel_avx2<S: Sink>(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    options: &RegressorOptions,
    out: &mut S,
) {
    regressor_kernel_impl(model, data, qd, qd_r, qdd_r, options, out)
}

#[inline(always)]
fn regressor_kernel_impl<S: Sink>(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    options: &RegressorOptions,
    out: &mut S,
) {
    let n = model.n();
    // forward pass: v (from q̇), w (from q̇_r), a (reference acceleration with gravity)
    crate::dynamics::reference_motion_after_fk(model, data, qd, qd_r, qdd_r, true);
    for i in 0..n {
        data.reg_a[i] = body_regressor(&data.a[i], &data.v[i], &data.w[i]);
    }
    // rows: Y[k, block i] = (S_k in frame i)ᵀ A_i for i ≥ k, zero before
    for k in 0..n {
        for c in 0..PARAMS_PER_BODY * k {
            out.set(k, c, 0.0);
        }
        let mut s = model.bodies[k].motion_subspace();
        for i in k..n {
            if i > k {
                s = data.x_local[i].motion_to_child(&s);
            }
            let sv = [s.ang.x, s.ang.y, s.ang.z, s.lin.x, s.lin.y, s.lin.z];
            let ai = &data.reg_a[i];
            // A_i's zero blocks: the mass column has no angular rows, the
            // rotational-inertia columns no linear rows
            let c0 = PARAMS_PER_BODY * i;
            out.set(k, c0, sv[3] * ai[3][0] + sv[4] * ai[4][0] + sv[5] * ai[5][0]);
            for c in 1..4 {
                let acc: f64 = (0..6).map(|r| sv[r] * ai[r][c]).sum();
                out.set(k, c0 + c, acc);
            }
            for c in 4..PARAMS_PER_BODY {
                out.set(k, c0 + c, sv[0] * ai[0][c] + sv[1] * ai[1][c] + sv[2] * ai[2][c]);
            }
        }
    }
    // friction / armature blocks: diagonal n×n each
    let mut col0 = PARAMS_PER_BODY * n;
    let blocks: [(bool, u8); 3] = [(options.viscous, 0), (options.coulomb, 1), (options.armature, 2)];
    for (on, kind) in blocks {
        if !on {
            continue;
        }
        for k in 0..n {
            for j in 0..n {
                let val = if j != k {
                    0.0
                } else {
                    match kind {
                        0 => qd[k],
                        1 => {
                            if qd[k] > 0.0 {
                                1.0
                            } else if qd[k] < 0.0 {
                                -1.0
                            } else {
                                0.0
                            }
                        }
                        _ => qdd_r[k],
                    }
                };
                out.set(k, col0 + j, val);
            }
        }
        col0 += n;
    }
}

fn check_inputs(model: &Model, data: &Data, args: &[(&str, &[f64])]) -> Result<()> {
    data.check(model)?;
    for (name, x) in args {
        check_vector(name, x, model.n())?;
    }
    Ok(())
}

/// Writes the Slotine–Li regressor Y (n × 10n, \[P3\]) with
/// Y(q, q̇, q̇_r, q̈_r) Θ = M(q) q̈_r + C(q, q̇) q̇_r + G(q) into `out`, where C
/// is the Christoffel-consistent Coriolis matrix (\[P2\]) and Θ =
/// [`Model::parameters`]. O(n²), allocation-free.
pub fn regressor(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    out: &mut DMatrix<f64>,
) -> Result<()> {
    let n = model.n();
    check_inputs(model, data, &[("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)])?;
    check_matrix("regressor output", out.nrows(), out.ncols(), n, PARAMS_PER_BODY * n)?;
    crate::kinematics::fk_local_unchecked(model, data, q);
    regressor_after_fk(model, data, qd, qd_r, qdd_r, out);
    Ok(())
}

/// [`regressor`] after forward kinematics has filled `data` for q.
pub(crate) fn regressor_after_fk(
    model: &Model,
    data: &mut Data,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    out: &mut DMatrix<f64>,
) {
    regressor_kernel(model, data, qd, qd_r, qdd_r, &RegressorOptions::default(), out);
}

/// [`regressor`] with the optional friction/armature columns of `options`
/// appended (out is n × `options.columns(n)`; module docs give the order).
#[allow(clippy::too_many_arguments)]
pub fn regressor_with_options(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    options: &RegressorOptions,
    out: &mut DMatrix<f64>,
) -> Result<()> {
    let n = model.n();
    check_inputs(model, data, &[("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)])?;
    check_matrix("regressor output", out.nrows(), out.ncols(), n, options.columns(n))?;
    crate::kinematics::fk_local_unchecked(model, data, q);
    regressor_kernel(model, data, qd, qd_r, qdd_r, options, out);
    Ok(())
}

/// The inverse-dynamics regressor: Y(q, q̇, q̈) Θ = M q̈ + C q̇ + G = RNEA(q, q̇, q̈),
/// i.e. [`regressor`] with q̇_r = q̇, q̈_r = q̈. Same layout as Pinocchio's
/// `computeJointTorqueRegressor`.
pub fn joint_torque_regressor(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    out: &mut DMatrix<f64>,
) -> Result<()> {
    regressor(model, data, q, qd, qd, qdd, out)
}

/// [`joint_torque_regressor`] with the extra columns of `options`.
pub fn joint_torque_regressor_with_options(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    options: &RegressorOptions,
    out: &mut DMatrix<f64>,
) -> Result<()> {
    regressor_with_options(model, data, q, qd, qd, qdd, options, out)
}

/// Batch form of [`regressor_with_options`] over N states. Inputs are
/// row-major N × n (state s occupies `[s·n, (s+1)·n)`); `out` is row-major
/// (N·n) × `options.columns(n)`: rows `s·n .. s·n + n` hold Y of state s.
/// Runs on the cores by [`crate::batch::map_rows`] (bitwise the serial
/// result); allocation-free below [`crate::batch::PARALLEL_MIN_ROWS`] states.
#[allow(clippy::too_many_arguments)]
pub fn regressor_batch_with_options(
    model: &Model,
    data: &mut Data,
    qs: &[f64],
    qds: &[f64],
    qd_rs: &[f64],
    qdd_rs: &[f64],
    options: &RegressorOptions,
    out: &mut [f64],
) -> Result<()> {
    data.check(model)?;
    let n = model.n();
    let big_n = crate::batch::rows_of(n, &[("qs", qs), ("qds", qds), ("qd_rs", qd_rs), ("qdd_rs", qdd_rs)])?;
    let ncols = options.columns(n);
    if big_n.checked_mul(n * ncols) != Some(out.len()) {
        return Err(Error::Shape {
            name: "regressor_batch output".into(),
            expected: format!("({} * {ncols},) row-major", big_n * n),
            got: format!("({},)", out.len()),
        });
    }
    let per_state = n * ncols;
    crate::batch::map_rows(
        model,
        data,
        big_n,
        per_state,
        out,
        crate::batch::PARALLEL_MIN_ROWS,
        |m, d, s, o| {
            let r = s * n..(s + 1) * n;
            crate::kinematics::fk_local_unchecked(m, d, &qs[r.clone()]);
            let mut sink = RowMajor { buf: o, ncols, row0: 0 };
            regressor_kernel(m, d, &qds[r.clone()], &qd_rs[r.clone()], &qdd_rs[r], options, &mut sink);
            Ok(())
        },
    )
}

/// Batch form of [`regressor`]: row-major N × n inputs, row-major (N·n) × 10n output.
pub fn regressor_batch(
    model: &Model,
    data: &mut Data,
    qs: &[f64],
    qds: &[f64],
    qd_rs: &[f64],
    qdd_rs: &[f64],
    out: &mut [f64],
) -> Result<()> {
    regressor_batch_with_options(model, data, qs, qds, qd_rs, qdd_rs, &RegressorOptions::default(), out)
}

/// Batch form of [`joint_torque_regressor_with_options`] (layout as in
/// [`regressor_batch_with_options`]).
pub fn joint_torque_regressor_batch_with_options(
    model: &Model,
    data: &mut Data,
    qs: &[f64],
    qds: &[f64],
    qdds: &[f64],
    options: &RegressorOptions,
    out: &mut [f64],
) -> Result<()> {
    regressor_batch_with_options(model, data, qs, qds, qds, qdds, options, out)
}

/// Batch form of [`joint_torque_regressor`]: row-major N × n inputs, row-major (N·n) × 10n output.
pub fn joint_torque_regressor_batch(
    model: &Model,
    data: &mut Data,
    qs: &[f64],
    qds: &[f64],
    qdds: &[f64],
    out: &mut [f64],
) -> Result<()> {
    regressor_batch_with_options(model, data, qs, qds, qds, qdds, &RegressorOptions::default(), out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::Inertia;

    #[test]
    fn body_regressor_matches_polarised_force() {
        let inertia = Inertia::from_com(
            2.3,
            Vec3::new(0.1, -0.2, 0.3),
            Mat3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25),
        );
        let a = Motion::new(Vec3::new(0.3, -1.1, 0.7), Vec3::new(-0.4, 2.0, 9.81));
        let v = Motion::new(Vec3::new(1.2, 0.3, -0.8), Vec3::new(0.5, -0.6, 0.1));
        let w = Motion::new(Vec3::new(-0.2, 0.9, 0.4), Vec3::new(0.7, 0.2, -1.3));
        let iv = inertia.mul_motion(&v);
        let iw = inertia.mul_motion(&w);
        let f = inertia.mul_motion(&a) + (v.cross_force(&iw) + w.cross_force(&iv)).scale(0.5);
        let fv = [f.ang.x, f.ang.y, f.ang.z, f.lin.x, f.lin.y, f.lin.z];
        let th = inertia.to_parameters();
        let ar = body_regressor(&a, &v, &w);
        for r in 0..6 {
            let y: f64 = (0..10).map(|c| ar[r][c] * th[c]).sum();
            assert!((y - fv[r]).abs() < 1e-13, "row {r}: {y} vs {}", fv[r]);
        }
    }

    #[test]
    fn body_regressor_transpose_mul_matches_transpose() {
        let mut rng = crate::prng::SplitMix64::new(7);
        let mut r = || Vec3::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
        for _ in 0..50 {
            let (a, v, w, u) = (
                Motion::new(r(), r()),
                Motion::new(r(), r()),
                Motion::new(r(), r()),
                Motion::new(r(), r()),
            );
            let ar = body_regressor(&a, &v, &w);
            let uv = [u.ang.x, u.ang.y, u.ang.z, u.lin.x, u.lin.y, u.lin.z];
            let fast = body_regressor_transpose_mul(&a, &v, &w, &u);
            for c in 0..PARAMS_PER_BODY {
                let explicit: f64 = (0..6).map(|k| ar[k][c] * uv[k]).sum();
                assert!(
                    (fast[c] - explicit).abs() < 1e-13 * (1.0 + explicit.abs()),
                    "column {c}: {} vs {explicit}",
                    fast[c]
                );
            }
        }
    }
}
