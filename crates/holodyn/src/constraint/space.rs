//! The constraint-space model of the paper, Sec. 2.2, (20)–(25) and [P1]–[P3]:
//!
//! * Ẋ_c = J_c q̇ (20) with **J_c = J_φ J_a** (docs/design.md: J_a = S⁻¹ J_v, not
//!   the paper's J_φ J_v, since p holds Euler angles);
//! * J̇_c = J̇_φ J_a + J_φ J̇_a (21), a full matrix;
//! * J_Ω = J_f J_a (16), the first m rows of J_c;
//! * M_c = J_c⁻ᵀ M J_c⁻¹, C_c = J_c⁻ᵀ (C − M J_c⁻¹ J̇_c) J_c⁻¹ (using
//!   d/dt J_c⁻¹ = −J_c⁻¹ J̇_c J_c⁻¹), G_c = J_c⁻ᵀ G, F = J_c⁻ᵀ T (24);
//! * J_c⁻ᵀ J_Ωᵀ = Ē_f = [I_m; 0] (25);
//! * the constraint-space regressor Ȳ_c(q, q̇, Ẋ_r, Ẍ_r) = J_c⁻ᵀ Y(q, q̇, q̇_r, q̈_r)
//!   with q̇_r = J_c⁻¹ Ẋ_r, q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r), so that
//!   Ȳ_c Θ = M_c Ẍ_r + C_c Ẋ_r + G_c ([P3], the paper's Y_c).
//!
//! **Any serial arm.** The task space comes from the surface (dimension d: 6
//! spatial, 2 or 3 planar), not from the joint count n. Of the d surface
//! coordinates, k are controlled ([`selection`](super::selection): all m
//! normal ones and a chosen subset of the others; J_c = P J_φ J_a). When
//! n > k the k × n J_c is completed to the square J_ext = [J_c; Z(q)] with
//! n − k null-space velocities ν = Z q̇ ([`null_space`](super::null_space)),
//! and everything above holds with J_ext in place of J_c: M_ext =
//! J_ext⁻ᵀ M J_ext⁻¹, C_ext = J_ext⁻ᵀ (C − M J_ext⁻¹ J̇_ext) J_ext⁻¹, G_ext,
//! Ȳ_ext, and J_ext⁻ᵀ J_Ωᵀ = Ē_f = [I_m; 0] since J_Ω is still the first m
//! rows. The accessors keep their names: `j_c()`, `j_c_inv()`, `j_c_dot()`,
//! `m_c()`, … are the n × n extended matrices, `x_c_dot()` the n velocities
//! [Ẋ_c; ν]. When k = n = d with every coordinate controlled (the
//! non-redundant case) the evaluation is exactly the square one.

use std::sync::Arc;

use nalgebra::{DMatrix, DMatrixView};

use super::null_space::{NullSpace, NullSpaceOptions, ZFailure};
use super::selection::{orthogonality_residual_rows, task_for_surface, Selection};
use super::surface::{check_orthogonality_value, orthogonality_residual_leading, Surface};
use crate::data::Data;
use crate::dynamics::{coriolis_matrix_after_fk, mass_matrix_and_bias_after_fk, rnea_after_fk};
use crate::error::{check_vector, Error, Result};
use crate::kinematics::{
    analytic_jacobian_after_jac, analytic_jacobians_after_jac, fill_jacobians_after_fk, fk_unchecked,
    jacobian_after_fk, task_coordinates_after_fk,
};
use crate::linalg::cholesky_in_place;
use crate::linalg::{
    block_identity_product, gemm, gemm_into_rows, gemm_tn, inverse_fixed, lower_frobenius_and_inverse, lower_t_mul,
    lu_in_place, lu_inverse, lu_solve, mat_t_vec, mat_vec, norm1, select_rows, symmetrize,
};
use crate::model::{Model, TaskSpace, PARAMS_PER_BODY};

/// Above this 1-norm condition number ‖J_c‖₁ ‖J_c⁻¹‖₁ the constraint Jacobian
/// (J_ext when extended) counts as singular ([`Error::Singular`]): about six
/// of the sixteen digits would remain in M_c, C_c and the maps. Below it,
/// [`ConstraintSpace::update_plant`] also refuses a pose whose M_c is not
/// positive definite to working precision (its Cholesky factorisation fails)
/// although M is, so every M_c of a physical model is symmetric positive definite; walking the PUMA and
/// the Panda into a singularity this happens from cond ≈ 1e9 on
/// (tests/mass_matrix_near_singular.rs).
pub const JC_COND_MAX: f64 = 1e10;

/// The bound on κ₂(Lᵀ J_c⁻¹) below which the Cholesky check of M_c is known
/// to pass without forming M_c ([`ConstraintSpace::m_c_cholesky_certain`]).
const M_C_CERTAIN_KAPPA: f64 = 1e6;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Stage {
    Empty,
    Kinematics,
    Motion,
    Plant,
    Dynamics,
}

/// How a [`ConstraintSpace`] uses the surface's coordinates.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpaceOptions {
    /// Surface-coordinate indices of the controlled rows, increasing: all m
    /// normal ones 0..m and any of the others, at most n in all. `None`: all
    /// d coordinates (an error when the arm has fewer joints than d).
    pub controlled: Option<Vec<usize>>,
    /// The null-space rows when n > k.
    pub null_space: NullSpaceOptions,
}

/// Workspace of the constraint-space model for one model and one surface:
/// every buffer is made in [`ConstraintSpace::new`] / [`ConstraintSpace::with_options`];
/// [`ConstraintSpace::update`], [`ConstraintSpace::update_kinematics`] and the
/// maps never allocate.
#[derive(Clone)]
pub struct ConstraintSpace {
    surface: Arc<dyn Surface>,
    task: TaskSpace,
    /// joints (rows of J_ext)
    n: usize,
    m: usize,
    /// surface (task) dimension
    d: usize,
    /// controlled rows
    k: usize,
    /// k = n = d, every coordinate controlled: the square, unselected evaluation
    square: bool,
    /// b = d − [`Surface::pass_through`]: the size of J_φ's leading block
    lead: usize,
    controlled: Vec<usize>,
    free: Vec<usize>,
    stage: Stage,
    /// The FK stamp `data` got from this workspace's last update (its FK at
    /// `q`), 0 for none, and the model it was made with ([`model_key`]).
    fk_stamp: u64,
    fk_model: (usize, usize),
    q: Vec<f64>,
    qd: Vec<f64>,
    p: Vec<f64>,
    p_dot: Vec<f64>,
    /// Φ(p), all d surface coordinates
    x_surf: Vec<f64>,
    /// the k controlled ones (unused when square)
    x_sel: Vec<f64>,
    x_free: Vec<f64>,
    x_free_dot: Vec<f64>,
    x_c_dot: Vec<f64>,
    j_a: DMatrix<f64>,
    j_a_dot: DMatrix<f64>,
    j_phi: DMatrix<f64>,
    j_phi_dot: DMatrix<f64>,
    /// J_φ J_a and its derivative, all d rows (0 × 0 when square)
    j_full: DMatrix<f64>,
    j_full_dot: DMatrix<f64>,
    j_c: DMatrix<f64>,
    j_c_dot: DMatrix<f64>,
    lu: DMatrix<f64>,
    piv: Vec<usize>,
    j_c_inv: DMatrix<f64>,
    cond: f64,
    /// sign of det(J_c) from the elimination that inverted it (`None` when J_c
    /// was not inverted by Gauss–Jordan: J_ext, n = 1 or n > 7, a failure)
    det_sign: Option<f64>,
    null: Option<NullSpace>,
    m_joint: DMatrix<f64>,
    /// L of M = L Lᵀ from the last `update_plant` (lower triangle), when M
    /// was positive definite (`m_chol_ok`)
    m_chol: DMatrix<f64>,
    m_chol_ok: bool,
    /// whether the last plant-level update formed M_c
    m_c_formed: bool,
    c_joint: DMatrix<f64>,
    g_joint: Vec<f64>,
    h_joint: Vec<f64>,
    m_c: DMatrix<f64>,
    c_c: DMatrix<f64>,
    g_c: Vec<f64>,
    tmp_a: DMatrix<f64>,
    tmp_b: DMatrix<f64>,
    tmp_v: Vec<f64>,
    zeros: Vec<f64>,
    qd_r: Vec<f64>,
    qdd_r: Vec<f64>,
    y_c: DMatrix<f64>,
}

impl std::fmt::Debug for ConstraintSpace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstraintSpace")
            .field("surface", &self.surface.name())
            .field("n", &self.n)
            .field("m", &self.m)
            .field("controlled", &self.controlled)
            .field("x_c", &self.x_c())
            .field("cond", &self.cond)
            .finish_non_exhaustive()
    }
}

fn not_ready(what: &str) -> Error {
    Error::Invalid(format!(
        "constraint space: {what} needs a successful update() first (the last update failed or none was made)"
    ))
}

impl ConstraintSpace {
    /// The square constraint space of a non-redundant arm: every surface
    /// coordinate controlled and n equal to the surface's task dimension d,
    /// with 1 ≤ m < n. A redundant arm (n > d) or a coordinate selection needs
    /// [`ConstraintSpace::with_options`].
    pub fn new(model: &Model, surface: Arc<dyn Surface>) -> Result<ConstraintSpace> {
        let (n, d) = (model.n(), surface.dim());
        if n != d {
            return Err(Error::Invalid(format!(
                "model '{}' has n = {n} joints but surface '{}' has {d} coordinates: the square constraint space \
                 needs a non-redundant arm (n = 2 or 3 planar, n = 6 spatial); for a redundant arm or a selection \
                 of controlled coordinates use ConstraintSpace::with_options",
                model.name,
                surface.name()
            )));
        }
        ConstraintSpace::with_options(model, surface, &SpaceOptions::default())
    }

    /// The constraint space of any serial arm: the task space from the
    /// surface (planar surfaces need a planar arm, spatial ones a non-planar
    /// arm), the controlled coordinates of `options.controlled` (k ≤ n of the
    /// d, all m normal ones among them), and n − k null-space rows when n > k
    /// (see [`super::null_space`]). Errors name the option at fault.
    pub fn with_options(model: &Model, surface: Arc<dyn Surface>, options: &SpaceOptions) -> Result<ConstraintSpace> {
        let task = task_for_surface(model, surface.as_ref())?;
        let sel = Selection::new(model, surface.as_ref(), options.controlled.as_deref())?;
        let (n, m, d, k) = (model.n(), surface.m(), surface.dim(), sel.k());
        let square = k == n && n == d && sel.is_all();
        let null = (n > k).then(|| NullSpace::new(n, k));
        // J_φ's leading block; a promise that would leave no tangential row
        // in it (b ≤ m) is not used
        let lead = match d.checked_sub(surface.pass_through()) {
            Some(b) if b > m => b,
            _ => d,
        };
        if options.null_space.reference.is_some() && null.is_none() {
            return Err(Error::Invalid(format!(
                "null_space.reference: model '{}' has no null space on surface '{}' (n = {n} joints, k = {k} \
                 controlled coordinates)",
                model.name,
                surface.name()
            )));
        }
        let sq = || DMatrix::zeros(n, n);
        let (full_rows, full_cols) = if square { (0, 0) } else { (d, n) };
        let mut cs = ConstraintSpace {
            surface,
            task,
            n,
            m,
            d,
            k,
            square,
            lead,
            controlled: sel.controlled,
            free: sel.free,
            stage: Stage::Empty,
            fk_stamp: 0,
            fk_model: (0, 0),
            q: vec![0.0; n],
            qd: vec![0.0; n],
            p: vec![0.0; d],
            p_dot: vec![0.0; d],
            x_surf: vec![0.0; d],
            x_sel: vec![0.0; k],
            x_free: vec![0.0; d - k],
            x_free_dot: vec![0.0; d - k],
            x_c_dot: vec![0.0; n],
            j_a: DMatrix::zeros(d, n),
            j_a_dot: DMatrix::zeros(d, n),
            j_phi: DMatrix::zeros(d, d),
            j_phi_dot: DMatrix::zeros(d, d),
            j_full: DMatrix::zeros(full_rows, full_cols),
            j_full_dot: DMatrix::zeros(full_rows, full_cols),
            j_c: sq(),
            j_c_dot: sq(),
            lu: sq(),
            piv: vec![0; n],
            j_c_inv: sq(),
            cond: f64::INFINITY,
            det_sign: None,
            null,
            m_joint: sq(),
            m_chol: sq(),
            m_chol_ok: false,
            m_c_formed: false,
            c_joint: sq(),
            g_joint: vec![0.0; n],
            h_joint: vec![0.0; n],
            m_c: sq(),
            c_c: sq(),
            g_c: vec![0.0; n],
            tmp_a: sq(),
            tmp_b: sq(),
            tmp_v: vec![0.0; n],
            zeros: vec![0.0; n],
            qd_r: vec![0.0; n],
            qdd_r: vec![0.0; n],
            y_c: DMatrix::zeros(n, PARAMS_PER_BODY * n),
        };
        if let Some(q_ref) = &options.null_space.reference {
            check_vector("null_space.reference", q_ref, n)?;
            let mut data = Data::new(model);
            cs.set_null_space_reference(model, &mut data, q_ref)?;
        }
        Ok(cs)
    }

    /// Position level only: p = h(q), X_c = Φ(p) (10), J_φ, J_a, J_c = P J_φ J_a
    /// (with the null rows Z when n > k), the inverse and the condition number.
    /// Checks (12) and the conditioning. Allocation-free. Leaves dynamics stale.
    pub fn update_kinematics(&mut self, model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
        self.stage = Stage::Empty;
        self.check_model(model, data)?;
        check_vector("q", q, self.n)?;
        self.q.copy_from_slice(q);
        self.fk_at_q(model, data);
        let mut jac = std::mem::replace(&mut data.jac, DMatrix::zeros(0, 0));
        jacobian_after_fk(model, data, &mut jac);
        data.jac = jac;
        analytic_jacobian_after_jac(self.task, data, &mut self.j_a)?;
        self.position_level(data)?;
        self.stage = Stage::Kinematics;
        Ok(())
    }

    /// Velocity level at (q, q̇): everything of
    /// [`ConstraintSpace::update_kinematics`], plus ṗ = J_a q̇, Ẋ_c = J_c q̇ (20)
    /// (and ν = Z q̇), J̇_φ and J̇_c = J̇_φ J_a + J_φ J̇_a (and Ż) — all the
    /// adaptive law needs before [`ConstraintSpace::update_regressor`].
    /// M_c, C_c, G_c are left stale. Allocation-free.
    pub fn update_motion(&mut self, model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<()> {
        self.stage = Stage::Empty;
        self.check_model(model, data)?;
        check_vector("q", q, self.n)?;
        check_vector("qd", qd, self.n)?;
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
        let n = self.n;

        // kinematics: J_a, J̇_a (analytic, Euler-rate aware)
        self.fk_at_q(model, data);
        fill_jacobians_after_fk(model, data, qd);
        analytic_jacobians_after_jac(self.task, data, qd, &mut self.j_a, &mut self.j_a_dot)?;
        self.position_level(data)?;

        if self.square {
            // velocities: ṗ = J_a q̇, Ẋ_c = J_c q̇
            mat_vec(&self.j_a, qd, &mut self.p_dot);
            mat_vec(&self.j_c, qd, &mut self.x_c_dot);
            // J̇_c = J̇_φ J_a + J_φ J̇_a, from the leading blocks when the
            // surface passes coordinates through
            self.surface.eval_dot(&self.p, &self.p_dot, &mut self.j_phi_dot)?;
            debug_assert!(is_block_identity(&self.j_phi_dot, self.lead, false));
            let rate = Some((&self.j_phi_dot, &self.j_a_dot));
            if block_identity_product(&mut self.j_c_dot, self.lead, &self.j_phi, &self.j_a, rate).is_none() {
                gemm(&mut self.j_c_dot, 1.0, &self.j_phi_dot, &self.j_a, 0.0);
                gemm(&mut self.j_c_dot, 1.0, &self.j_phi, &self.j_a_dot, 1.0);
            }
        } else {
            // ṗ = J_a q̇ (d), [Ẋ_c; ν] = J_ext q̇ (n)
            mat_vec(&self.j_a, qd, &mut self.p_dot);
            mat_vec(&self.j_c, qd, &mut self.x_c_dot);
            for (f, &row) in self.free.iter().enumerate() {
                self.x_free_dot[f] = (0..n).map(|c| self.j_full[(row, c)] * qd[c]).sum();
            }
            // J̇_φ J_a + J_φ J̇_a (the selected rows), then Ż
            self.surface.eval_dot(&self.p, &self.p_dot, &mut self.j_phi_dot)?;
            debug_assert!(is_block_identity(&self.j_phi_dot, self.lead, false));
            let rate = Some((&self.j_phi_dot, &self.j_a_dot));
            let direct = self.free.is_empty()
                && (block_identity_product(&mut self.j_c_dot, self.lead, &self.j_phi, &self.j_a, rate).is_some()
                    || gemm_into_rows(
                        &mut self.j_c_dot,
                        &self.j_phi_dot,
                        &self.j_a,
                        Some((&self.j_phi, &self.j_a_dot)),
                    )
                    .is_some());
            if !direct {
                gemm(&mut self.j_full_dot, 1.0, &self.j_phi_dot, &self.j_a, 0.0);
                gemm(&mut self.j_full_dot, 1.0, &self.j_phi, &self.j_a_dot, 1.0);
                select_rows(&mut self.j_c_dot, &self.j_full_dot, &self.controlled);
            }
            if let Some(null) = self.null.as_mut() {
                null.fill_z_dot(&self.j_c, &self.j_c_inv, &mut self.j_c_dot);
            }
        }
        self.stage = Stage::Motion;
        Ok(())
    }

    /// What a simulated plant needs at (q, q̇): [`ConstraintSpace::update_motion`]
    /// plus the joint-space M (CRBA), the bias h = C q̇ + G (one RNEA pass, no
    /// Coriolis matrix) and M_c = J_c⁻ᵀ M J_c⁻¹ (24). C, G, C_c, G_c are left
    /// stale. Allocation-free.
    pub fn update_plant(&mut self, model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<()> {
        self.plant_level(model, data, q, qd, true)
    }

    /// [`ConstraintSpace::update_plant`] for a simulation stage that logs
    /// nothing (RK4 stages 2–4): everything but M_c, which is formed — and
    /// checked — only when [`ConstraintSpace::m_c_cholesky_certain`] cannot
    /// prove that its Cholesky check passes, so a pose refused by
    /// `update_plant` is refused here too, with the same error. `m_c()` is
    /// then stale (the stage needs M, h, J_c, J̇_c only). Allocation-free.
    pub(crate) fn update_plant_without_m_c(
        &mut self,
        model: &Model,
        data: &mut Data,
        q: &[f64],
        qd: &[f64],
    ) -> Result<()> {
        self.plant_level(model, data, q, qd, false)
    }

    fn plant_level(&mut self, model: &Model, data: &mut Data, q: &[f64], qd: &[f64], m_c: bool) -> Result<()> {
        self.update_motion(model, data, q, qd)?;
        self.stage = Stage::Empty;
        mass_matrix_and_bias_after_fk(model, data, qd, &mut self.m_joint, &mut self.h_joint);
        self.m_chol.copy_from(&self.m_joint);
        let m_pd = cholesky_in_place(&mut self.m_chol).is_ok();
        self.m_chol_ok = m_pd;
        // without M positive definite there is no check to keep
        if !m_c && (!m_pd || self.m_c_cholesky_certain()) {
            self.m_c_formed = false;
            self.stage = Stage::Plant;
            return Ok(());
        }
        self.m_c_formed = true;
        // M_c = J_c⁻ᵀ M J_c⁻¹ as the Gram matrix Bᵀ B with B = Lᵀ J_c⁻¹ and
        // M = L Lᵀ: symmetric and positive semidefinite as computed (the
        // two-sided product J_c⁻ᵀ (M J_c⁻¹) is not, once cond(J_c) passes
        // ~1e8), then checked positive definite to working precision by its own
        // Cholesky factorisation: what is returned is what is documented. A
        // model whose M is itself indefinite (an estimate Θ̂ with impossible
        // inertias) gets the plain product, as indefinite as its M.
        if m_pd {
            lower_t_mul(&mut self.tmp_a, &self.m_chol, &self.j_c_inv);
            gemm_tn(&mut self.m_c, &self.tmp_a, &self.tmp_a);
        } else {
            gemm(&mut self.tmp_a, 1.0, &self.m_joint, &self.j_c_inv, 0.0);
            gemm_tn(&mut self.m_c, &self.j_c_inv, &self.tmp_a);
        }
        symmetrize(&mut self.m_c);
        if m_pd {
            self.tmp_b.copy_from(&self.m_c);
            if let Err((c, _)) = cholesky_in_place(&mut self.tmp_b) {
                let name = if self.null.is_some() { "J_ext" } else { "J_c" };
                return Err(self.singular(format!(
                    "cond_1({name}) = {:.3e}: M_c = {name}⁻ᵀ M {name}⁻¹ is not positive definite to working precision \
                     (Cholesky pivot {c})",
                    self.cond
                )));
            }
        }
        self.stage = Stage::Plant;
        Ok(())
    }

    /// Whether the Cholesky check of M_c = Bᵀ B (B = Lᵀ J_c⁻¹, as formed in
    /// [`ConstraintSpace::update_plant`]) provably passes, from the factor L
    /// of M and cond_1(J_c) alone, without forming M_c. Demmel's condition
    /// (J. Demmel, 1989, as stated in N. J. Higham, *Accuracy and Stability of
    /// Numerical Algorithms*, 2nd ed., ch. 10; recalled, not checked against
    /// the text here): Cholesky succeeds on a symmetric A whose diagonally scaled
    /// H = D⁻¹ A D⁻¹ has λ_min(H) > n γ_{n+1}/(1 − γ_{n+1}) (≈ 6e-15 at
    /// n = 7). For the computed Gram matrix λ_min(H) ≥ 1/κ₂(B)² − O(n γ_n), and
    /// κ₂(B) ≤ κ₂(L) κ₂(J_c⁻¹) ≤ ‖L‖_F ‖L⁻¹‖_F · 2n cond_1(J_c) (‖A‖₂ ≤ √n ‖A‖₁;
    /// the factor 2 covers the computed inverse's residual, below 1e-6 at these
    /// condition numbers, and the rounding of B). The bound is asked to stay
    /// below 1e6, i.e. λ_min(H) ≳ 1e-12, some 50 times the threshold: a typical
    /// pose (bound ~1e3–1e4) is certified; near a singularity M_c is formed and
    /// checked. Needs the factor of this update (M positive definite).
    pub(crate) fn m_c_cholesky_certain(&self) -> bool {
        let (l_fro, l_inv_fro) = lower_frobenius_and_inverse(&self.m_chol);
        2.0 * self.n as f64 * self.cond * l_fro * l_inv_fro <= M_C_CERTAIN_KAPPA
    }

    /// The full evaluation at (q, q̇): [`ConstraintSpace::update_plant`] plus
    /// the Christoffel C, G, and C_c, G_c of (24)/(25).
    /// Allocation-free. On error (Euler singularity cos β ≈ 0, J_c near a
    /// kinematic singularity, a surface failing (12)) nothing is left valid.
    pub fn update(&mut self, model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<()> {
        self.update_plant(model, data, q, qd)?;
        self.stage = Stage::Empty;

        // joint-space C (Christoffel) and G
        coriolis_matrix_after_fk(model, data, qd, &mut self.c_joint);
        rnea_after_fk(model, data, &self.zeros, &self.zeros, true, &mut self.g_joint);

        // C_c = J_c⁻ᵀ (C − M J_c⁻¹ J̇_c) J_c⁻¹
        gemm(&mut self.tmp_a, 1.0, &self.j_c_inv, &self.j_c_dot, 0.0);
        self.tmp_b.copy_from(&self.c_joint);
        gemm(&mut self.tmp_b, -1.0, &self.m_joint, &self.tmp_a, 1.0);
        gemm(&mut self.tmp_a, 1.0, &self.tmp_b, &self.j_c_inv, 0.0);
        gemm_tn(&mut self.c_c, &self.j_c_inv, &self.tmp_a);
        // G_c = J_c⁻ᵀ G
        mat_t_vec(&self.j_c_inv, &self.g_joint, &mut self.g_c);

        self.stage = Stage::Dynamics;
        Ok(())
    }

    /// The constraint-space regressor Ȳ_c = J_c⁻ᵀ Y(q, q̇, q̇_r, q̈_r) (n × 10n)
    /// at the state of the last [`ConstraintSpace::update`] (or
    /// `update_motion`), with q̇_r = J_c⁻¹ Ẋ_r and q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r),
    /// so that Ȳ_c Θ = M_c Ẍ_r + C_c Ẋ_r + G_c ([P3]). Ẋ_r and Ẍ_r have n
    /// entries: the k controlled rows, then the n − k null-space rows (ν_r, ν̇_r).
    /// Read it with [`ConstraintSpace::y_c`]. A separate call from `update` so
    /// that the regressor is paid for only when the adaptive law needs it.
    /// FK at q is redone only if `data` no longer holds the update's own FK
    /// of this `model` (the FK stamp, see [`Data`]): `data` may be used for
    /// other states and models in between.
    pub fn update_regressor(&mut self, model: &Model, data: &mut Data, xd_r: &[f64], xdd_r: &[f64]) -> Result<()> {
        if self.stage < Stage::Motion {
            return Err(not_ready("update_regressor"));
        }
        self.check_model(model, data)?;
        check_vector("xd_r", xd_r, self.n)?;
        check_vector("xdd_r", xdd_r, self.n)?;
        self.reference_joint_motion(xd_r, xdd_r);
        // data may have been used for another state (or model) since the
        // update: FK again at q unless data still holds this update's FK
        if !self.fk_current(model, data) {
            self.fk_at_q(model, data);
        }
        // Ȳ_c = J_c⁻ᵀ Y with the explicit inverse of the last update, all rows
        // at once from the reference forward pass (Y itself is never formed)
        crate::dynamics::reference_motion_after_fk(model, data, &self.qd, &self.qd_r, &self.qdd_r, true);
        crate::regressor::constraint_regressor_after_motion(model, data, &self.j_c_inv, &mut self.y_c);
        Ok(())
    }

    /// [`ConstraintSpace::joint_reference`] into the workspace's q̇_r, q̈_r
    /// (the buffers are lent out for the call: `mem::take` of a `Vec` does not
    /// allocate).
    fn reference_joint_motion(&mut self, xd_r: &[f64], xdd_r: &[f64]) {
        let (mut qd_r, mut qdd_r, mut tmp) = (
            std::mem::take(&mut self.qd_r),
            std::mem::take(&mut self.qdd_r),
            std::mem::take(&mut self.tmp_v),
        );
        self.joint_reference(xd_r, xdd_r, &mut qd_r, &mut qdd_r, &mut tmp);
        (self.qd_r, self.qdd_r, self.tmp_v) = (qd_r, qdd_r, tmp);
    }

    /// (22), (23) for a reference motion: q̇_r = J_c⁻¹ Ẋ_r and
    /// q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r), at the state of the last update (at
    /// least [`ConstraintSpace::update_motion`]); with null-space rows J_ext in
    /// place of J_c and Ẋ_r = [Ẋ_r; ν_r], Ẍ_r = [Ẍ_r; ν̇_r] (n entries each).
    /// `tmp` (n) is scratch. Allocation-free.
    pub fn joint_reference(&self, xd_r: &[f64], xdd_r: &[f64], qd_r: &mut [f64], qdd_r: &mut [f64], tmp: &mut [f64]) {
        mat_vec(&self.j_c_inv, xd_r, qd_r);
        mat_vec(&self.j_c_dot, qd_r, tmp);
        for (t, x) in tmp.iter_mut().zip(xdd_r) {
            *t = x - *t;
        }
        mat_vec(&self.j_c_inv, tmp, qdd_r);
    }

    /// The model side of [P3] without the regressor: writes
    /// M_c Ẍ_r + C_c Ẋ_r + G_c into `out`. Allocation-free.
    pub fn reference_force(&self, xd_r: &[f64], xdd_r: &[f64], out: &mut [f64]) -> Result<()> {
        if self.stage < Stage::Dynamics {
            return Err(not_ready("reference_force"));
        }
        check_vector("xd_r", xd_r, self.n)?;
        check_vector("xdd_r", xdd_r, self.n)?;
        check_len("reference_force output", out, self.n)?;
        for i in 0..self.n {
            let mut s = self.g_c[i];
            for k in 0..self.n {
                s += self.m_c[(i, k)] * xdd_r[k] + self.c_c[(i, k)] * xd_r[k];
            }
            out[i] = s;
        }
        Ok(())
    }

    /// F = J_c⁻ᵀ T (24): the constraint-space generalised force of joint torques.
    pub fn force_from_torque(&self, tau: &[f64], f: &mut [f64]) -> Result<()> {
        if self.stage < Stage::Kinematics {
            return Err(not_ready("force_from_torque"));
        }
        check_vector("tau", tau, self.n)?;
        check_len("force output", f, self.n)?;
        mat_t_vec(&self.j_c_inv, tau, f);
        Ok(())
    }

    /// T = J_cᵀ F: the joint torques that realise the constraint-space force F.
    pub fn torque_from_force(&self, f: &[f64], tau: &mut [f64]) -> Result<()> {
        if self.stage < Stage::Kinematics {
            return Err(not_ready("torque_from_force"));
        }
        check_vector("F", f, self.n)?;
        check_len("torque output", tau, self.n)?;
        mat_t_vec(&self.j_c, f, tau);
        Ok(())
    }

    /// q̇ = J_c⁻¹ Ẋ_c (22).
    pub fn joint_velocity(&self, xd: &[f64], qd: &mut [f64]) -> Result<()> {
        if self.stage < Stage::Kinematics {
            return Err(not_ready("joint_velocity"));
        }
        check_vector("xd", xd, self.n)?;
        check_len("joint velocity output", qd, self.n)?;
        mat_vec(&self.j_c_inv, xd, qd);
        Ok(())
    }

    /// Allocating [`ConstraintSpace::force_from_torque`].
    pub fn force_from_torque_vec(&self, tau: &[f64]) -> Result<Vec<f64>> {
        let mut f = vec![0.0; self.n];
        self.force_from_torque(tau, &mut f)?;
        Ok(f)
    }

    /// Allocating [`ConstraintSpace::torque_from_force`].
    pub fn torque_from_force_vec(&self, f: &[f64]) -> Result<Vec<f64>> {
        let mut tau = vec![0.0; self.n];
        self.torque_from_force(f, &mut tau)?;
        Ok(tau)
    }

    /// Allocating [`ConstraintSpace::update_regressor`]: returns a copy of Ȳ_c.
    pub fn regressor(&mut self, model: &Model, data: &mut Data, xd_r: &[f64], xdd_r: &[f64]) -> Result<DMatrix<f64>> {
        self.update_regressor(model, data, xd_r, xdd_r)?;
        Ok(self.y_c.clone())
    }

    /// Fixes the reference posture of the null-space rows (used when
    /// n − k ≥ 2; see [`super::null_space`]): N₀ = an orthonormal basis of
    /// ker J_c(q_ref). An error when J_c is (nearly) singular at `q_ref` or the
    /// arm has no null space. Leaves the workspace needing an update.
    /// Allocation-free.
    pub fn set_null_space_reference(&mut self, model: &Model, data: &mut Data, q_ref: &[f64]) -> Result<()> {
        self.stage = Stage::Empty;
        if self.null.is_none() {
            return Err(Error::Invalid(format!(
                "null_space.reference: no null space (n = {} joints, k = {} controlled coordinates)",
                self.n, self.k
            )));
        }
        self.controlled_kinematics(model, data, q_ref)
            .map_err(|e| Error::Invalid(format!("null_space.reference: cannot evaluate J_c there: {e}")))?;
        let null = self.null.as_mut().expect("checked");
        let res = null.set_reference(&self.j_c, q_ref);
        let ratio = null.rank_ratio();
        if res.is_err() || !(ratio > 1e-8) {
            return Err(Error::Invalid(format!(
                "null_space.reference: J_c is (nearly) singular at q = {q_ref:?} (QR diagonal ratio {ratio:.3e}); \
                 pick a reference posture away from kinematic singularities"
            )));
        }
        Ok(())
    }

    /// Forgets the null-space reference posture: the next evaluation fixes it
    /// at its configuration (n − k ≥ 2).
    pub fn clear_null_space_reference(&mut self) {
        if let Some(null) = self.null.as_mut() {
            null.clear_reference();
        }
    }

    /// FK of `model` at `self.q` into `data`, remembering the stamp it left.
    fn fk_at_q(&mut self, model: &Model, data: &mut Data) {
        fk_unchecked(model, data, &self.q);
        self.fk_stamp = data.fk_stamp;
        self.fk_model = model_key(model);
    }

    /// Whether `data` still holds the forward kinematics this workspace's
    /// last update computed: `model` (the same object, by address) at
    /// [`ConstraintSpace::q`]. True from a successful update (kinematics,
    /// motion, plant, full) until anything writes FK into `data` again
    /// (another q, another model of the same n, the dynamics or regressor
    /// passes that start with their own FK) or the next update of this
    /// workspace starts; a clone of `data` made in between also qualifies (it
    /// holds the same transforms). Then `data.x_local`, `x_world` and `ee` can
    /// be used without a new FK at `self.q()`. A model edited in place
    /// between the update and the use is not detected (nor is it by the rest
    /// of the workspace: J_c would be stale too).
    pub(crate) fn fk_current(&self, model: &Model, data: &Data) -> bool {
        self.stage >= Stage::Kinematics
            && self.fk_stamp != 0
            && data.fk_stamp == self.fk_stamp
            && model_key(model) == self.fk_model
    }

    fn check_model(&self, model: &Model, data: &Data) -> Result<()> {
        data.check(model)?;
        if model.n() != self.n {
            return Err(Error::Invalid(format!(
                "constraint space made for n = {} ({}) used with model '{}' (n = {})",
                self.n,
                self.task.name(),
                model.name,
                model.n()
            )));
        }
        Ok(())
    }

    /// p, Φ(p), J_φ, (12) for the selected rows, and the k controlled rows of
    /// J_c (into rows 0..k of `j_c`) and X_c, after FK and J_a. No inverse.
    fn controlled_level(&mut self, data: &Data) -> Result<()> {
        task_coordinates_after_fk(self.task, &data.ee, &mut self.p);
        self.surface.eval(&self.p, &mut self.x_surf, &mut self.j_phi)?;
        // over the leading block when every coordinate is controlled (square,
        // or a redundant arm with all d rows; the controlled rows are then
        // 0..d in order): the pairs with a passed-through row are exactly
        // orthogonal, so the same residual
        let r = if self.free.is_empty() {
            orthogonality_residual_leading(&self.j_phi, self.m, self.lead)
        } else {
            orthogonality_residual_rows(&self.j_phi, self.m, &self.controlled)
        };
        check_orthogonality_value(self.surface.name(), &self.p, r)?;
        if self.square {
            // J_c = J_φ J_a (20), from the leading block when the surface
            // passes coordinates through
            debug_assert!(is_block_identity(&self.j_phi, self.lead, true));
            if block_identity_product(&mut self.j_c, self.lead, &self.j_phi, &self.j_a, None).is_none() {
                gemm(&mut self.j_c, 1.0, &self.j_phi, &self.j_a, 0.0);
            }
        } else {
            // every coordinate controlled: the rows of J_φ J_a straight into
            // J_ext, from the leading block when the surface passes
            // coordinates through
            debug_assert!(is_block_identity(&self.j_phi, self.lead, true));
            let direct = self.free.is_empty()
                && (block_identity_product(&mut self.j_c, self.lead, &self.j_phi, &self.j_a, None).is_some()
                    || gemm_into_rows(&mut self.j_c, &self.j_phi, &self.j_a, None).is_some());
            if !direct {
                gemm(&mut self.j_full, 1.0, &self.j_phi, &self.j_a, 0.0);
                select_rows(&mut self.j_c, &self.j_full, &self.controlled);
            }
            for (r, &row) in self.controlled.iter().enumerate() {
                self.x_sel[r] = self.x_surf[row];
            }
            for (f, &row) in self.free.iter().enumerate() {
                self.x_free[f] = self.x_surf[row];
            }
        }
        Ok(())
    }

    /// After FK and J_a: the controlled rows, Z, J_c⁻¹ (J_ext⁻¹) and cond.
    fn position_level(&mut self, data: &Data) -> Result<()> {
        self.det_sign = None;
        self.controlled_level(data)?;
        if let Some(null) = self.null.as_mut() {
            if let Err(fail) = null.fill_z_and_inverse(&mut self.j_c, &mut self.j_c_inv, &self.q) {
                self.cond = f64::INFINITY;
                return Err(self.singular(match fail {
                    ZFailure::RankDeficient => {
                        "cond_1(J_ext) = inf: J_c has rank < k (zero pivot in the QR of J_c^T)".to_string()
                    }
                    ZFailure::ReferenceLost { row, norm } => format!(
                        "cond_1(J_ext) = inf: null-space row {row} lost its reference direction (|P n0| = \
                         {norm:.3e}); the posture is too far from the null-space reference, set \
                         null_space.reference nearer"
                    ),
                    ZFailure::ReferenceDependent => "cond_1(J_ext) = inf: the null-space reference directions, \
                                                     projected on ker J_c, became dependent; set \
                                                     null_space.reference nearer"
                        .to_string(),
                }));
            }
            return self.check_condition();
        }
        self.invert()
    }

    /// FK, J_a and the controlled rows at `q` only (for IK and the null-space
    /// reference): no Z, no inverse; leaves the stage empty.
    fn controlled_kinematics(&mut self, model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
        self.stage = Stage::Empty;
        self.check_model(model, data)?;
        check_vector("q", q, self.n)?;
        self.q.copy_from_slice(q);
        fk_unchecked(model, data, q);
        let mut jac = std::mem::replace(&mut data.jac, DMatrix::zeros(0, 0));
        jacobian_after_fk(model, data, &mut jac);
        data.jac = jac;
        analytic_jacobian_after_jac(self.task, data, &mut self.j_a)?;
        self.controlled_level(data)
    }

    fn invert(&mut self) -> Result<()> {
        // J_c⁻¹ explicitly (every later solve is a product with it): fixed-size
        // Gauss–Jordan for sizes 2–7 (which also gives det(J_c)'s sign), our
        // in-place LU otherwise (J_ext, with null-space rows, is inverted from
        // its QR in `NullSpace`)
        let pre = if self.null.is_some() {
            "cond_1(J_ext) = inf: "
        } else {
            ""
        };
        match inverse_fixed(&self.j_c, &mut self.j_c_inv) {
            Some(sign) if sign != 0.0 => self.det_sign = Some(sign),
            Some(_) => {
                self.cond = f64::INFINITY;
                return Err(self.singular(format!("{pre}exactly singular (zero pivot)")));
            }
            None => {
                self.lu.copy_from(&self.j_c);
                if let Err(k) = lu_in_place(&mut self.lu, &mut self.piv) {
                    self.cond = f64::INFINITY;
                    return Err(self.singular(format!("{pre}zero pivot in column {k} of the LU factorisation")));
                }
                lu_inverse(&self.lu, &self.piv, &mut self.j_c_inv);
            }
        }
        self.check_condition()
    }

    /// cond_1 of J_c (J_ext) from the inverse; Error::Singular above [`JC_COND_MAX`].
    fn check_condition(&mut self) -> Result<()> {
        self.cond = norm1(&self.j_c) * norm1(&self.j_c_inv);
        if !(self.cond <= JC_COND_MAX) {
            let name = if self.null.is_some() { "J_ext" } else { "J_c" };
            return Err(self.singular(format!("cond_1({name}) = {:.3e} > {JC_COND_MAX:.0e}", self.cond)));
        }
        Ok(())
    }

    fn singular(&self, detail: String) -> Error {
        let what = if self.null.is_some() {
            format!(
                "extended constraint Jacobian J_ext = [J_c; Z] (surface '{}', k = {} controlled rows, null-space \
                 dimension {})",
                self.surface.name(),
                self.k,
                self.n - self.k
            )
        } else {
            format!(
                "constraint Jacobian J_c = J_phi J_a (surface '{}')",
                self.surface.name()
            )
        };
        Error::Singular {
            what,
            detail: format!("near a kinematic singularity: {detail} at q = {:?}", self.q),
        }
    }

    // ------------------------------------------------------------ getters

    /// The surface.
    pub fn surface(&self) -> &Arc<dyn Surface> {
        &self.surface
    }
    /// The task space (from the surface's dimension).
    pub fn task(&self) -> TaskSpace {
        self.task
    }
    /// Joint count n: the size of J_c (J_ext), M_c, C_c, G_c, Ẋ_c (with ν).
    pub fn n(&self) -> usize {
        self.n
    }
    /// Number m of normal coordinates x_f.
    pub fn m(&self) -> usize {
        self.m
    }
    /// Number k of controlled coordinates (m ≤ k ≤ n).
    pub fn k(&self) -> usize {
        self.k
    }
    /// Dimension d of the surface's coordinates and task space p.
    pub fn dim(&self) -> usize {
        self.d
    }
    /// Null-space dimension n − k (rows of Z).
    pub fn null_dim(&self) -> usize {
        self.n - self.k
    }
    /// Surface-coordinate indices of the k controlled rows (increasing, 0..m first).
    pub fn controlled(&self) -> &[usize] {
        &self.controlled
    }
    /// Surface-coordinate indices of the d − k free coordinates.
    pub fn free(&self) -> &[usize] {
        &self.free
    }
    /// Whether controlled row `row` (0..k) is an angle coordinate of the surface.
    pub fn row_is_angle(&self, row: usize) -> bool {
        self.surface.is_angle(self.controlled[row])
    }
    /// The null-space reference posture, once fixed (n − k ≥ 2; `None` otherwise).
    pub fn null_space_reference(&self) -> Option<&[f64]> {
        self.null.as_ref().and_then(|z| z.reference())
    }
    /// The joint positions q of the last update.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// The joint velocities q̇ of the last velocity-level update.
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }
    /// Task coordinates p = h(q) (5), length d.
    pub fn p(&self) -> &[f64] {
        &self.p
    }
    /// ṗ = J_a q̇, length d.
    pub fn p_dot(&self) -> &[f64] {
        &self.p_dot
    }
    /// The controlled coordinates X_c = P Φ(p) = [x_f; x_p] (10), length k.
    pub fn x_c(&self) -> &[f64] {
        if self.square {
            &self.x_surf
        } else {
            &self.x_sel
        }
    }
    /// All d surface coordinates Φ(p), controlled and free.
    pub fn x_surface(&self) -> &[f64] {
        &self.x_surf
    }
    /// x_f, the first m entries of X_c.
    pub fn x_f(&self) -> &[f64] {
        &self.x_c()[..self.m]
    }
    /// x_p, the controlled tangential/orientation coordinates (k − m).
    pub fn x_p(&self) -> &[f64] {
        &self.x_c()[self.m..]
    }
    /// The free (not controlled) coordinates, d − k of them.
    pub fn x_free(&self) -> &[f64] {
        &self.x_free
    }
    /// Their rates (from [`ConstraintSpace::update_motion`] on).
    pub fn x_free_dot(&self) -> &[f64] {
        &self.x_free_dot
    }
    /// [Ẋ_c; ν] = J_c q̇ (20): the k controlled rates, then the n − k
    /// null-space velocities ν = Z q̇.
    pub fn x_c_dot(&self) -> &[f64] {
        &self.x_c_dot
    }
    /// ν = Z q̇, the null-space velocities (n − k).
    pub fn nu(&self) -> &[f64] {
        &self.x_c_dot[self.k..]
    }
    /// Analytic Jacobian J_a = S⁻¹ J_v (d × n).
    pub fn j_a(&self) -> &DMatrix<f64> {
        &self.j_a
    }
    /// J̇_a (d × n).
    pub fn j_a_dot(&self) -> &DMatrix<f64> {
        &self.j_a_dot
    }
    /// J_φ = ∂Φ/∂p (11), d × d.
    pub fn j_phi(&self) -> &DMatrix<f64> {
        &self.j_phi
    }
    /// J̇_φ = Σ_k (∂J_φ/∂p_k) ṗ_k.
    pub fn j_phi_dot(&self) -> &DMatrix<f64> {
        &self.j_phi_dot
    }
    /// J_c = P J_φ J_a (20), completed to the square J_ext = [J_c; Z] (n × n)
    /// when n > k.
    pub fn j_c(&self) -> &DMatrix<f64> {
        &self.j_c
    }
    /// J̇_c = J̇_φ J_a + J_φ J̇_a (21) (rows of P), with Ż below when n > k (n × n).
    pub fn j_c_dot(&self) -> &DMatrix<f64> {
        &self.j_c_dot
    }
    /// J_c⁻¹ (22) (J_ext⁻¹ when n > k; its first k columns are J_c⁺).
    pub fn j_c_inv(&self) -> &DMatrix<f64> {
        &self.j_c_inv
    }
    /// The null-space rows Z ((n − k) × n, unit rows, Z J_c⁺ = 0): rows k..n of `j_c`.
    pub fn z(&self) -> DMatrixView<'_, f64> {
        self.j_c.rows(self.k, self.n - self.k)
    }
    /// Ż ((n − k) × n): rows k..n of `j_c_dot`.
    pub fn z_dot(&self) -> DMatrixView<'_, f64> {
        self.j_c_dot.rows(self.k, self.n - self.k)
    }
    /// J_Ω = J_f J_a (16): the first m rows of J_c (a view, no copy).
    pub fn j_omega(&self) -> DMatrixView<'_, f64> {
        self.j_c.rows(0, self.m)
    }
    /// ‖J_c‖₁ ‖J_c⁻¹‖₁ (of J_ext when n > k) at the last update.
    pub fn cond(&self) -> f64 {
        self.cond
    }
    /// The sign (±1) of det(J_c) at the last update, a by-product of its
    /// inversion for n = k = 2–7; `None` otherwise (J_ext, other sizes, or the
    /// update failed).
    pub fn det_sign(&self) -> Option<f64> {
        self.det_sign
    }
    /// M_c = J_c⁻ᵀ M J_c⁻¹ (24), [P1], of the last
    /// [`ConstraintSpace::update_plant`] or [`ConstraintSpace::update`] (a
    /// simulation's unlogged RK4 stages do not form it).
    pub fn m_c(&self) -> &DMatrix<f64> {
        &self.m_c
    }
    /// C_c = J_c⁻ᵀ (C − M J_c⁻¹ J̇_c) J_c⁻¹ (24), [P2].
    pub fn c_c(&self) -> &DMatrix<f64> {
        &self.c_c
    }
    /// G_c = J_c⁻ᵀ G (24).
    pub fn g_c(&self) -> &[f64] {
        &self.g_c
    }
    /// Joint-space M(q) at the last update.
    pub fn joint_mass_matrix(&self) -> &DMatrix<f64> {
        &self.m_joint
    }
    /// The Cholesky factor L of M = L Lᵀ (lower triangle; the strict upper
    /// one holds M's) that the last [`ConstraintSpace::update_plant`] (or
    /// `update`) made for M_c, when M was positive definite: the plant's own
    /// factorisation of M, which it copies instead of redoing. `None` before
    /// such an update or when M was not positive definite.
    pub(crate) fn joint_mass_cholesky(&self) -> Option<&DMatrix<f64>> {
        (self.stage >= Stage::Plant && self.m_chol_ok).then_some(&self.m_chol)
    }
    /// Joint-space Christoffel C(q, q̇) at the last update.
    pub fn joint_coriolis_matrix(&self) -> &DMatrix<f64> {
        &self.c_joint
    }
    /// Joint-space G(q) at the last update.
    pub fn joint_gravity(&self) -> &[f64] {
        &self.g_joint
    }
    /// The joint-space bias h = C(q, q̇) q̇ + G(q) of the last
    /// [`ConstraintSpace::update_plant`] or [`ConstraintSpace::update`].
    pub fn joint_bias(&self) -> &[f64] {
        &self.h_joint
    }
    /// Ȳ_c (n × 10n), the paper's Y_c of [P3], from the last
    /// [`ConstraintSpace::update_regressor`].
    pub fn y_c(&self) -> &DMatrix<f64> {
        &self.y_c
    }
    /// q̇_r = J_c⁻¹ Ẋ_r from the last regressor call.
    pub fn qd_r(&self) -> &[f64] {
        &self.qd_r
    }
    /// q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r) from the last regressor call.
    pub fn qdd_r(&self) -> &[f64] {
        &self.qdd_r
    }
    /// Ē_f = [I_m; 0] (n × m) of (25). Allocates.
    pub fn e_f(&self) -> DMatrix<f64> {
        e_f(self.n, self.m)
    }
}

/// Inverse kinematics support: the controlled rows only (the null rows play
/// no part in reaching a target).
impl ConstraintSpace {
    /// Evaluates the controlled coordinates and rows of J_c at `q` for the
    /// inverse kinematics: the full position level when n = k (its conditioning
    /// check rejects steps into singularities, as before), the controlled rows
    /// only when n > k.
    pub(crate) fn ik_eval(&mut self, model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
        if self.null.is_none() {
            self.update_kinematics(model, data, q)
        } else {
            self.controlled_kinematics(model, data, q)
        }
    }

    /// One Levenberg–Marquardt step for a k × n Jacobian `jac` (rows of J_c)
    /// with k < n and residual `e`, into `step`: (JᵀJ + λμ I) δ = −Jᵀ e solved
    /// in its k × k form δ = −Jᵀ (J Jᵀ + λμ I)⁻¹ e (the same δ; the n × n form is
    /// singular but for the damping). μ = tr(JᵀJ)/n as in the square case.
    /// Allocates (IK only). `false` when the system is singular.
    pub(crate) fn ik_step_wide(jac: &DMatrix<f64>, e: &[f64], lambda: f64, step: &mut [f64]) -> bool {
        let (k, n) = (jac.nrows(), jac.ncols());
        let mut a = jac * jac.transpose();
        let mu = (0..k).map(|i| a[(i, i)]).sum::<f64>() / n as f64;
        for i in 0..k {
            a[(i, i)] += lambda * mu.max(f64::MIN_POSITIVE);
        }
        let mut y = e.to_vec();
        let mut piv = vec![0; k];
        if lu_in_place(&mut a, &mut piv).is_err() {
            return false;
        }
        lu_solve(&a, &piv, &mut y);
        for (c, s) in step.iter_mut().enumerate() {
            *s = -(0..k).map(|r| jac[(r, c)] * y[r]).sum::<f64>();
        }
        true
    }
}

/// Which model an FK was made with: its address and its bodies' (both would
/// have to be reused by another model for two to be confused).
fn model_key(model: &Model) -> (usize, usize) {
    (model as *const Model as usize, model.bodies.as_ptr() as usize)
}

/// Whether the square `a` is diag(A₁₁, I) (`tail_identity`) or diag(A₁₁, 0)
/// with a b × b A₁₁: what [`Surface::pass_through`] promises of J_φ and J̇_φ
/// (checked in debug builds).
fn is_block_identity(a: &DMatrix<f64>, b: usize, tail_identity: bool) -> bool {
    let d = a.nrows();
    (0..d).all(|i| {
        (0..d).all(|j| {
            let v = a[(i, j)];
            if i < b && j < b {
                true
            } else if i == j && tail_identity {
                v == 1.0
            } else {
                v == 0.0
            }
        })
    })
}

/// Ē_f = [I_m; 0] ∈ ℝ^{n×m} of (25).
pub fn e_f(n: usize, m: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, m, |i, j| if i == j { 1.0 } else { 0.0 })
}

fn check_len(name: &str, x: &[f64], n: usize) -> Result<()> {
    if x.len() != n {
        return Err(Error::Shape {
            name: name.into(),
            expected: format!("({n},)"),
            got: format!("({},)", x.len()),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::Sphere;
    use crate::kinematics::forward_kinematics;
    use crate::robots::puma560;

    fn puma_on_sphere() -> (Model, ConstraintSpace, Vec<f64>) {
        let model = puma560();
        let q = vec![0.3, -0.6, 0.4, 0.5, 0.8, -0.3];
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &q).unwrap();
        let e = data.ee.pos;
        // a sphere through the end effector at q: X_c is evaluated, (12) holds
        let r = (0.2f64 * 0.2 + 0.15 * 0.15).sqrt();
        let sphere: Arc<dyn Surface> = Arc::new(Sphere::new([e.x + 0.2, e.y + 0.15, e.z], r).unwrap());
        let cs = ConstraintSpace::new(&model, sphere).unwrap();
        (model, cs, q)
    }

    /// The FK stamp: current right after an update, not after any other FK
    /// into the same workspace (another q, another model of the same n, a
    /// dynamics pass's own FK), nor after a failed update; a clone of the
    /// workspace holds the same FK.
    #[test]
    fn fk_current_tracks_every_fk_write() {
        let (model, mut cs, q) = puma_on_sphere();
        let qd = [0.1; 6];
        let mut data = Data::new(&model);
        assert!(!cs.fk_current(&model, &data), "no update yet");
        cs.update_motion(&model, &mut data, &q, &qd).unwrap();
        assert!(cs.fk_current(&model, &data));
        let copy = data.clone();
        assert!(cs.fk_current(&model, &copy), "a clone holds the same transforms");
        // the same q again, through the public FK: still a new write
        forward_kinematics(&model, &mut data, &q).unwrap();
        assert!(!cs.fk_current(&model, &data));
        assert!(cs.fk_current(&model, &copy), "the clone is untouched");

        cs.update_plant(&model, &mut data, &q, &qd).unwrap();
        assert!(cs.fk_current(&model, &data), "CRBA and the bias RNEA reuse the FK");
        let mut other = model.clone();
        other.bodies[2].placement.pos.x += 0.05;
        assert!(!cs.fk_current(&other, &data), "another model object");
        crate::dynamics::gravity(&other, &mut data, &q, &mut vec![0.0; 6]).unwrap();
        assert!(
            !cs.fk_current(&model, &data),
            "the body-to-parent FK of a dynamics call"
        );

        cs.update(&model, &mut data, &q, &qd).unwrap();
        assert!(cs.fk_current(&model, &data));
        data.invalidate_fk();
        assert!(!cs.fk_current(&model, &data));

        // a failed update: nothing current
        cs.update(&model, &mut data, &q, &qd).unwrap();
        assert!(cs.update_motion(&model, &mut data, &[0.0; 5], &qd).is_err());
        assert!(!cs.fk_current(&model, &data));
    }

    /// The factor of M kept for the plant is the plant's own factorisation
    /// of M, bit for bit, and is offered only after a plant-level update.
    #[test]
    fn joint_mass_cholesky_is_the_factorisation_of_m() {
        let (model, mut cs, q) = puma_on_sphere();
        let mut data = Data::new(&model);
        cs.update_motion(&model, &mut data, &q, &[0.1; 6]).unwrap();
        assert!(cs.joint_mass_cholesky().is_none());
        for update_all in [false, true] {
            if update_all {
                cs.update(&model, &mut data, &q, &[0.1; 6]).unwrap();
            } else {
                cs.update_plant(&model, &mut data, &q, &[0.1; 6]).unwrap();
            }
            let mut want = cs.joint_mass_matrix().clone();
            crate::dynamics::factor_mass_matrix(&mut want).unwrap();
            assert_eq!(cs.joint_mass_cholesky().unwrap().as_slice(), want.as_slice());
        }
    }

    /// The sim's unlogged-stage update leaves everything but M_c as
    /// `update_plant` does, bit for bit, and at a typical pose skips M_c.
    #[test]
    fn update_without_m_c_is_update_plant_but_m_c() {
        let (model, cs0, q0) = puma_on_sphere();
        let mut data = Data::new(&model);
        for s in 0..8 {
            let q: Vec<f64> = q0
                .iter()
                .enumerate()
                .map(|(i, v)| v + 0.05 * ((s * 7 + i * 3) % 5) as f64)
                .collect();
            let qd: Vec<f64> = (0..6).map(|i| 0.3 * ((s + i) % 3) as f64 - 0.2).collect();
            let (mut a, mut b) = (cs0.clone(), cs0.clone());
            a.update_plant(&model, &mut data, &q, &qd).unwrap();
            b.update_plant_without_m_c(&model, &mut data, &q, &qd).unwrap();
            assert!(!b.m_c_formed, "certified at a typical pose (cond {:.3e})", b.cond());
            assert!(a.m_c_formed);
            for (x, y) in [
                (a.j_c(), b.j_c()),
                (a.j_c_inv(), b.j_c_inv()),
                (a.j_c_dot(), b.j_c_dot()),
                (a.joint_mass_matrix(), b.joint_mass_matrix()),
                (a.joint_mass_cholesky().unwrap(), b.joint_mass_cholesky().unwrap()),
            ] {
                assert_eq!(x.as_slice(), y.as_slice());
            }
            assert_eq!(a.joint_bias(), b.joint_bias());
            assert_eq!(a.x_c_dot(), b.x_c_dot());
        }
    }

    /// Toward the PUMA's wrist singularity (q5 → 0) on a log scale: the
    /// unlogged-stage update refuses exactly the poses `update_plant` refuses,
    /// with the same error, skips M_c only where `update_plant`'s check passed,
    /// and the walk reaches poses where M_c is formed and checked, and refused
    /// by that check.
    #[test]
    fn update_without_m_c_refuses_what_update_plant_refuses() {
        let model = puma560();
        let q_s = [0.3, -0.6, 0.4, 0.5, 0.0, -0.3];
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &q_s).unwrap();
        let e = data.ee.pos;
        let c = [e.x - 0.2, e.y + 0.15, e.z - 0.3];
        let r = (0.2f64 * 0.2 + 0.15 * 0.15 + 0.3 * 0.3).sqrt();
        let sphere: Arc<dyn Surface> = Arc::new(Sphere::new(c, r).unwrap());
        let (mut a, mut b) = (
            ConstraintSpace::new(&model, sphere.clone()).unwrap(),
            ConstraintSpace::new(&model, sphere).unwrap(),
        );
        let (mut skipped, mut checked, mut refused_by_m_c) = (0, 0, 0);
        for s in 4..=64 {
            let eps = 10f64.powf(-(s as f64) / 4.0);
            let mut q = q_s;
            q[4] += eps;
            let ra = a.update_plant(&model, &mut data, &q, &[0.1; 6]);
            let rb = b.update_plant_without_m_c(&model, &mut data, &q, &[0.1; 6]);
            match (&ra, &rb) {
                (Ok(()), Ok(())) => {
                    if b.m_c_formed {
                        checked += 1;
                    } else {
                        skipped += 1;
                    }
                }
                (Err(x), Err(y)) => {
                    assert_eq!(x.to_string(), y.to_string());
                    if x.to_string().contains("not positive definite") {
                        refused_by_m_c += 1;
                    }
                }
                _ => panic!("eps = {eps:e}: update_plant {ra:?}, without M_c {rb:?}"),
            }
        }
        eprintln!("skipped {skipped}, formed and passed {checked}, refused by the M_c check {refused_by_m_c}");
        assert!(
            skipped > 0 && checked > 0 && refused_by_m_c > 0,
            "skipped {skipped}, checked {checked}, refused by the M_c check {refused_by_m_c}"
        );
    }

    /// Ȳ_c never comes from stale transforms: after FK at another q or of
    /// another model into the same workspace, the regressor is the one of a
    /// fresh workspace, bit for bit; and when the FK is reused it is too.
    #[test]
    fn regressor_is_never_computed_from_another_fk() {
        let (model, mut cs, q) = puma_on_sphere();
        let qd = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2];
        let (xd_r, xdd_r) = ([0.0, 0.1, -0.1, 0.05, 0.0, 0.02], [0.5, -0.2, 0.1, 0.0, 0.3, -0.1]);
        let want = {
            let mut cs = cs.clone();
            let mut data = Data::new(&model);
            cs.update_motion(&model, &mut data, &q, &qd).unwrap();
            // the pre-stamp behaviour: FK again at q before the regressor
            data.invalidate_fk();
            cs.update_regressor(&model, &mut data, &xd_r, &xdd_r).unwrap();
            cs.y_c().clone()
        };
        let mut data = Data::new(&model);
        cs.update_motion(&model, &mut data, &q, &qd).unwrap();
        cs.update_regressor(&model, &mut data, &xd_r, &xdd_r).unwrap();
        assert_eq!(cs.y_c(), &want, "FK reused");

        let q2 = [1.0, 0.2, -0.4, 0.3, 1.1, 0.6];
        cs.update_motion(&model, &mut data, &q, &qd).unwrap();
        forward_kinematics(&model, &mut data, &q2).unwrap();
        cs.update_regressor(&model, &mut data, &xd_r, &xdd_r).unwrap();
        assert_eq!(cs.y_c(), &want, "FK at another q in between");

        let mut other = model.clone();
        other.bodies[1].placement.pos.z += 0.1;
        cs.update_motion(&model, &mut data, &q, &qd).unwrap();
        forward_kinematics(&other, &mut data, &q).unwrap();
        cs.update_regressor(&model, &mut data, &xd_r, &xdd_r).unwrap();
        assert_eq!(cs.y_c(), &want, "FK of another model at the same q in between");

        // the stale transforms would have given a different Ȳ_c: the checks can fail
        cs.update_motion(&model, &mut data, &q, &qd).unwrap();
        forward_kinematics(&model, &mut data, &q2).unwrap();
        let mut y = DMatrix::zeros(6, PARAMS_PER_BODY * 6);
        let (qd_r, qdd_r) = (cs.qd_r().to_vec(), cs.qdd_r().to_vec());
        crate::regressor::regressor_after_fk(&model, &mut data, &qd, &qd_r, &qdd_r, &mut y);
        let mut stale = DMatrix::zeros(6, PARAMS_PER_BODY * 6);
        gemm_tn(&mut stale, cs.j_c_inv(), &y);
        assert!((&stale - &want).norm() > 1e-3 * want.norm());
    }
}
