//! The law at one state: errors (26)(27), references (28)(29), the
//! reference motion in joint space (22)(23), the model force (30)/(31), the
//! control force (32), the adaptation (33)(34), the algebraic force loop of
//! continuous mode, saturation and anti-windup, and V, V̇ (36)–(38).
//!
//! [`HybridLaw`] holds no state of the controller (Θ̂ and e_F are inputs):
//! the [`super::Controller`] integrates them between samples, the
//! [`crate::sim::Simulation`] inside its RK4 state. Both call
//! [`HybridLaw::evaluate`], so there is one implementation of the law.

use nalgebra::DMatrix;

use super::adaptation;
use super::config::{Adaptation, ControlLaw, ControllerConfig, Gains, NullSpaceConfig, NullSpaceMode, PdGains};
use super::BaseSelection;
use crate::constraint::{wrap_angle, ConstraintSpace};
use crate::data::Data;
use crate::dynamics::{
    acceleration_after_fk, mass_matrix_after_fk, reference_and_mass_times_after_fk, rnea_reference_after_fk,
};
use crate::error::{config_error, Error, Result};
use crate::kinematics::fk_unchecked;
use crate::linalg::{mat_t_vec, mat_t_vec_add, mat_vec, solve_small_in_place};
use crate::model::{Model, PARAMS_PER_BODY};
use crate::regressor::regressor_transpose_mul_after_motion;
use crate::spatial::{Force, Inertia, Motion};

/// From this many normal coordinates m on, the affine loop's
/// B_q = −s k_F M̂ (J_c⁻¹)[:, :m] is formed from the CRBA's M̂ instead of m
/// pure-acceleration RNEAs M̂ d_j. Instructions (callgrind, baseline kernels,
/// PUMA 560): ~1.9k per M̂ d_j against ~3.0k for the CRBA plus n²m for the
/// product and ~0.7k for the forward pass that then moves the body
/// accelerations to the solved force: even at m = 2, cheaper from m = 3.
const CRBA_MIN_COLUMNS: usize = 3;

/// The desired values at one instant: x_pd, ẋ_pd, ẍ_pd (k − m: the controlled
/// tangential/orientation rows; n − m for a non-redundant arm), f_d (m).
#[derive(Clone, Copy, Debug)]
pub struct Desired<'a> {
    pub x_pd: &'a [f64],
    pub xd_pd: &'a [f64],
    pub xdd_pd: &'a [f64],
    pub f_d: &'a [f64],
}

/// How the law learns the contact force f.
#[derive(Clone, Copy, Debug)]
pub enum ForceInput<'a> {
    /// A measured force: it enters e_f (27) and the force rows of Ẍ_r.
    Measured(&'a [f64]),
    /// A measured force whose low-passed value `filtered` enters Ẍ_r while
    /// `raw` enters e_f (27) and so e_F (`controller.force_filter`).
    Filtered { raw: &'a [f64], filtered: &'a [f64] },
    /// The plant's affine map f = A T + b (continuous mode, closed rigid
    /// contact): the algebraic loop in f is solved exactly.
    Affine { a: &'a DMatrix<f64>, b: &'a [f64] },
}

/// The law's gains and options, resolved for an n-joint arm, and the
/// buffers of one evaluation (all allocated in [`HybridLaw::new`]).
#[derive(Clone, Debug)]
pub struct HybridLaw {
    n: usize,
    m: usize,
    /// Controlled coordinates (m ≤ k ≤ n); rows k..n of X_s are the null space.
    k: usize,
    null_mode: NullSpaceMode,
    /// k_null of ν_r = −k_null Z (q − q_rest).
    k_null: f64,
    /// q_rest (n): configured, or the start posture ([`HybridLaw::set_start_posture`]).
    posture: Vec<f64>,
    posture_fixed: bool,
    /// Z (q − q_rest) (n − k) at the last reference.
    e_null: Vec<f64>,
    law: ControlLaw,
    /// +1 for the consistent signs, −1 for the printed ones.
    sign: f64,
    kp: f64,
    kF: f64,
    kf: f64,
    K: Vec<f64>,
    U: Vec<f64>,
    U_inv: Vec<f64>,
    sigma0: f64,
    theta_bound: f64,
    /// `controller.adaptation` and its per-body gains γ_i (`gains.gamma`).
    adaptation: Adaptation,
    gamma: Vec<f64>,
    pd: PdGains,
    /// `controller.tau_max`, one bound per joint.
    tau_max: Option<Vec<f64>>,
    e_F_max: Option<f64>,
    base: Option<BaseSelection>,
    /// The estimate model: the kinematics of the plant, inertias Θ̂ (written
    /// in place every evaluation).
    est: Model,
    // results of the last evaluation
    tau: Vec<f64>,
    f: Vec<f64>,
    e_f: Vec<f64>,
    theta_dot: Vec<f64>,
    /// g = Ȳ_cᵀ X_s + σΘ̂, the bracket of (33) (zero unless adaptive).
    grad: Vec<f64>,
    /// The rate of the integrated coordinates (Θ̂, or ∇ψ(Θ̂) for log_det).
    state_dot: Vec<f64>,
    e_F_dot: Vec<f64>,
    sigma: f64,
    e_p: Vec<f64>,
    ep_dot: Vec<f64>,
    xd_r: Vec<f64>,
    xdd_r: Vec<f64>,
    x_s: Vec<f64>,
    qd_r: Vec<f64>,
    qdd_r: Vec<f64>,
    force_c: Vec<f64>,
    // scratch
    /// M̂ (n × n when m ≥ [`CRBA_MIN_COLUMNS`], else empty).
    m_hat: DMatrix<f64>,
    b_q: DMatrix<f64>,
    /// a^{d_j}_i (m blocks of n): the body accelerations of column j of
    /// J_c⁻¹ as a joint acceleration (the affine loop's B_q and δq̈_r); with
    /// the CRBA (m ≥ [`CRBA_MIN_COLUMNS`]) block 0 holds those of δq̈_r.
    acc_d: Vec<Motion>,
    /// The body forces I_i a^{d_j}_i of those columns (m blocks of n, scratch).
    force_d: Vec<Force>,
    /// δq̈_r (n).
    col: Vec<f64>,
    loop_mat: DMatrix<f64>,
    loop_rhs: Vec<f64>,
    tmp: Vec<f64>,
}

impl HybridLaw {
    /// The law for `model` (its kinematics; its inertias only seed the
    /// estimate model) on a surface with m normal coordinates. Validates
    /// `gains` and `cfg`.
    pub fn new(model: &Model, m: usize, gains: &Gains, cfg: &ControllerConfig) -> Result<HybridLaw> {
        Self::with_null_space(model, m, model.n(), gains, cfg, &NullSpaceConfig::default())
    }

    /// The law on a constraint space with k controlled coordinates (m of them
    /// normal) and n − k null-space rows, whose reference ν_r follows `null`
    /// (`[null_space]`). With k = n this is [`HybridLaw::new`].
    pub fn with_null_space(
        model: &Model,
        m: usize,
        k: usize,
        gains: &Gains,
        cfg: &ControllerConfig,
        null: &NullSpaceConfig,
    ) -> Result<HybridLaw> {
        let n = model.n();
        let p = PARAMS_PER_BODY * n;
        gains.validate(Some(n))?;
        cfg.validate(Some(n))?;
        null.validate(Some(n))?;
        if !(m <= k && k <= n) {
            return Err(Error::Invalid(format!(
                "law: need m <= k <= n, got m = {m}, k = {k}, n = {n}"
            )));
        }
        let U = gains.U.expand(p);
        Ok(HybridLaw {
            n,
            m,
            k,
            null_mode: null.mode,
            k_null: null.gain,
            posture: null.posture.clone().unwrap_or_else(|| vec![0.0; n]),
            posture_fixed: null.posture.is_some(),
            e_null: vec![0.0; n - k],
            law: cfg.law,
            sign: if cfg.literal_paper_signs { -1.0 } else { 1.0 },
            kp: gains.kp,
            kF: gains.kF,
            kf: gains.kf,
            K: gains.K.expand(n),
            U_inv: U.iter().map(|x| 1.0 / x).collect(),
            U,
            sigma0: gains.sigma0,
            theta_bound: gains.theta_bound,
            adaptation: cfg.adaptation,
            gamma: gains.gamma.expand(n),
            pd: cfg.pd,
            tau_max: cfg.tau_max.as_ref().map(|t| t.expand(n)),
            e_F_max: cfg.e_F_max,
            base: cfg.base.clone(),
            est: model.clone(),
            tau: vec![0.0; n],
            f: vec![0.0; m],
            e_f: vec![0.0; m],
            theta_dot: vec![0.0; p],
            grad: vec![0.0; p],
            state_dot: vec![0.0; p],
            e_F_dot: vec![0.0; m],
            sigma: 0.0,
            e_p: vec![0.0; k - m],
            ep_dot: vec![0.0; k - m],
            xd_r: vec![0.0; n],
            xdd_r: vec![0.0; n],
            x_s: vec![0.0; n],
            qd_r: vec![0.0; n],
            qdd_r: vec![0.0; n],
            force_c: vec![0.0; n],
            m_hat: if m >= CRBA_MIN_COLUMNS {
                DMatrix::zeros(n, n)
            } else {
                DMatrix::zeros(0, 0)
            },
            b_q: DMatrix::zeros(n, m),
            acc_d: vec![Motion::ZERO; n * m],
            force_d: vec![Force::ZERO; n * m],
            col: vec![0.0; n],
            loop_mat: DMatrix::zeros(m, m),
            loop_rhs: vec![0.0; m],
            tmp: vec![0.0; n],
        })
    }

    /// One evaluation at the state (q, q̇) of the last `cs` update (at least
    /// [`ConstraintSpace::update_motion`]), with estimate Θ̂ and force
    /// integral e_F. Writes T, the force used, e_f, dΘ̂/dt and de_F/dt.
    /// `kin` is the model whose kinematics `cs` was updated with.
    /// Allocation-free.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &mut self,
        kin: &Model,
        data: &mut Data,
        cs: &ConstraintSpace,
        q: &[f64],
        qd: &[f64],
        theta_hat: &[f64],
        e_F: &[f64],
        des: &Desired<'_>,
        input: ForceInput<'_>,
    ) -> Result<()> {
        self.reference(cs, e_F, des);
        // the force of Ẍ_r / the PI term: measured, or 0 for the F₀ part of the affine loop
        let affine = match input {
            ForceInput::Measured(f) => {
                self.f.copy_from_slice(f);
                self.force_reference(Some(f), des.f_d);
                None
            }
            ForceInput::Filtered { raw, filtered } => {
                self.f.copy_from_slice(raw);
                self.force_reference(Some(filtered), des.f_d);
                None
            }
            ForceInput::Affine { a, b } => {
                self.f.iter_mut().for_each(|x| *x = 0.0);
                self.force_reference(None, des.f_d);
                Some((a, b))
            }
        };
        self.joint_reference(cs);
        match self.law {
            ControlLaw::Adaptive | ControlLaw::Fixed => {
                self.model_based(kin, data, cs, q, qd, theta_hat, e_F, des, affine)?
            }
            ControlLaw::HybridPd => self.hybrid_pd(cs, e_F, des, affine)?,
        }
        if affine.is_some() {
            self.reference_at_solved_force(cs, data);
        }
        self.saturate(affine);
        // (27): e_f = f − f_d, the rate of e_F
        for j in 0..self.m {
            self.e_f[j] = self.f[j] - des.f_d[j];
        }
        self.adaptation(kin, data, cs, theta_hat);
        self.e_F_rate(e_F);
        Ok(())
    }

    /// (26), (28), (29): e_p = x_p − x_pd (angles wrapped), ė_p,
    /// Ẋ_r = [−k_F e_F; ẋ_pd − k_p e_p; ν_r], the motion and null rows of
    /// Ẍ_r = [·; ẍ_pd − k_p ė_p; ν̇_r] and X_s = Ẋ_c − Ẋ_r (all n rows), at
    /// the state of the last `cs` update. Enough for [`HybridLaw::lyapunov`]
    /// between samples.
    ///
    /// The null-space rows (n > k, velocities ν = Z q̇): with the posture term
    /// ν_r = −k_null Z (q − q_rest), the gradient of ½‖q − q_rest‖² mapped by
    /// Z, and its exact rate ν̇_r = −k_null (Ż (q − q_rest) + ν); damping only:
    /// ν_r = ν̇_r = 0.
    pub fn reference(&mut self, cs: &ConstraintSpace, e_F: &[f64], des: &Desired<'_>) {
        let (n, m, k) = (self.n, self.m, self.k);
        let x_c = cs.x_c();
        let xd_c = cs.x_c_dot();
        for i in 0..k - m {
            let d = x_c[m + i] - des.x_pd[i];
            self.e_p[i] = if cs.row_is_angle(m + i) { wrap_angle(d) } else { d };
            self.ep_dot[i] = xd_c[m + i] - des.xd_pd[i];
            self.xd_r[m + i] = des.xd_pd[i] - self.kp * self.e_p[i];
            self.xdd_r[m + i] = des.xdd_pd[i] - self.kp * self.ep_dot[i];
        }
        if k < n {
            let (q, z, zd) = (cs.q(), cs.z(), cs.z_dot());
            for r in 0..n - k {
                let (mut e, mut ed) = (0.0, 0.0);
                for j in 0..n {
                    let dq = q[j] - self.posture[j];
                    e += z[(r, j)] * dq;
                    ed += zd[(r, j)] * dq;
                }
                ed += xd_c[k + r];
                self.e_null[r] = e;
                let (v, vd) = match self.null_mode {
                    NullSpaceMode::Posture => (-self.k_null * e, -self.k_null * ed),
                    NullSpaceMode::Damping => (0.0, 0.0),
                };
                self.xd_r[k + r] = v;
                self.xdd_r[k + r] = vd;
            }
        }
        for j in 0..m {
            self.xd_r[j] = -self.sign * self.kF * e_F[j];
        }
        for i in 0..n {
            self.x_s[i] = xd_c[i] - self.xd_r[i];
        }
    }

    /// The rest posture q_rest of the null-space term: the configured
    /// `null_space.posture`, or else `q` (the start posture). Called by
    /// [`super::Controller::reset`].
    pub fn set_start_posture(&mut self, q: &[f64]) {
        if !self.posture_fixed && q.len() == self.n {
            self.posture.copy_from_slice(q);
        }
    }

    /// The force rows of Ẍ_r (the derivative of ẋ_fr = −k_F e_F (28)):
    /// −k_F (f − f_d); at f = 0 for `None` (the affine loop adds the f part).
    fn force_reference(&mut self, f: Option<&[f64]>, f_d: &[f64]) {
        for j in 0..self.m {
            let fj = f.map_or(0.0, |f| f[j]);
            self.xdd_r[j] = -self.sign * self.kF * (fj - f_d[j]);
        }
    }

    /// (22), (23) for the reference: q̇_r = J_c⁻¹ Ẋ_r, q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r).
    fn joint_reference(&mut self, cs: &ConstraintSpace) {
        cs.joint_reference(&self.xd_r, &self.xdd_r, &mut self.qd_r, &mut self.qdd_r, &mut self.tmp);
    }

    /// (31), (32) in joint space:
    /// T = J_cᵀ F = Y Θ̂ + J_cᵀ (−K X_s + Ē_f (f_d − k_f e_F)), with
    /// J_cᵀ Ȳ_c Θ̂ = Y Θ̂ = M̂ q̈_r + Ĉ q̇_r + Ĝ ((30): Ȳ_c = J_c⁻ᵀ Y) from the
    /// reference RNEA of the estimate model (no regressor). Its forward pass
    /// (v from q̇, w from q̇_r, the reference acceleration a with gravity) is
    /// left in `data` for the adaptation. With the affine map, the loop is
    /// closed: B_q = −s k_F M̂ (J_c⁻¹)[:, :m] column by column, M̂ d_j by a
    /// pure-acceleration RNEA (O(n) per column, no CRBA), or from the CRBA's
    /// M̂ when m ≥ [`CRBA_MIN_COLUMNS`].
    #[allow(clippy::too_many_arguments)]
    fn model_based(
        &mut self,
        kin: &Model,
        data: &mut Data,
        cs: &ConstraintSpace,
        q: &[f64],
        qd: &[f64],
        theta_hat: &[f64],
        e_F: &[f64],
        des: &Desired<'_>,
        affine: Option<(&DMatrix<f64>, &[f64])>,
    ) -> Result<()> {
        let (n, m) = (self.n, self.m);
        for (body, p) in self.est.bodies.iter_mut().zip(theta_hat.chunks_exact(PARAMS_PER_BODY)) {
            body.inertia = Inertia::from_parameters(p);
        }
        // FK at q, unless `data` still holds the one the constraint space's
        // last update computed there with this model (the usual case: the
        // simulation and the controller update `cs` with the same workspace
        // right before; joint noise evaluates the law at another q)
        if !(q == cs.q() && cs.fk_current(kin, data)) {
            fk_unchecked(kin, data, q);
        }
        // the loop's M̂ d_j (m < CRBA_MIN_COLUMNS) ride along with the
        // reference pass, into B_q's columns (scaled below)
        let per_column = affine.is_some() && m < CRBA_MIN_COLUMNS;
        if per_column {
            let jci = cs.j_c_inv();
            debug_assert_eq!(jci.nrows(), n);
            reference_and_mass_times_after_fk(
                &self.est,
                data,
                qd,
                &self.qd_r,
                &self.qdd_r,
                true,
                &jci.as_slice()[..n * m],
                &mut self.acc_d,
                &mut self.force_d,
                &mut self.tau,
                self.b_q.as_mut_slice(),
            );
        } else {
            rnea_reference_after_fk(&self.est, data, qd, &self.qd_r, &self.qdd_r, true, &mut self.tau);
        }
        for i in 0..n {
            self.force_c[i] = -self.K[i] * self.x_s[i];
        }
        for j in 0..m {
            self.force_c[j] += des.f_d[j] - self.sign * self.kf * e_F[j];
        }
        mat_t_vec_add(cs.j_c(), &self.force_c, &mut self.tau);
        if let Some((a, b)) = affine {
            // F is affine in f through Ẍ_r's force rows: T = T₀ + B_q f with
            // B_q = J_cᵀ M̂_c Ē_f (−s k_F) = −s k_F M̂ (J_c⁻¹)[:, :m]; column j
            // is M̂ d_j with d_j = (J_c⁻¹)[:, j] (formed above, with its body
            // accelerations kept for the reference at the solved force)
            let jci = cs.j_c_inv();
            let scale = -self.sign * self.kF;
            if per_column {
                for x in self.b_q.iter_mut() {
                    *x *= scale;
                }
            } else {
                mass_matrix_after_fk(&self.est, data, &mut self.m_hat);
                for j in 0..m {
                    for i in 0..n {
                        let mut acc = 0.0;
                        for k in 0..n {
                            acc += self.m_hat[(i, k)] * jci[(k, j)];
                        }
                        self.b_q[(i, j)] = scale * acc;
                    }
                }
            }
            self.close_loop(a, b)?;
        }
        Ok(())
    }

    /// Ẍ_r's force rows and q̈_r at the force the affine loop solved for
    /// (they were formed at f = 0): Ẍ_r += Ē_f (−s k_F f), q̈_r += δ = J_c⁻¹ of
    /// it. For the adaptation, the body accelerations of the forward pass in
    /// `data` move to the final q̈_r too: the recursion is linear in q̈_r, so
    /// a_i += Σ_j a^{d_j}_i (−s k_F f_j) (no second forward pass), or, after
    /// the CRBA, the body accelerations of δ alone.
    fn reference_at_solved_force(&mut self, cs: &ConstraintSpace, data: &mut Data) {
        let (n, m) = (self.n, self.m);
        let scale = -self.sign * self.kF;
        let jci = cs.j_c_inv();
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..m {
                acc += jci[(i, j)] * self.f[j];
            }
            self.col[i] = scale * acc;
            self.qdd_r[i] += self.col[i];
        }
        for j in 0..m {
            self.xdd_r[j] += scale * self.f[j];
        }
        if self.law == ControlLaw::Adaptive && m >= CRBA_MIN_COLUMNS {
            // the CRBA formed B_q: one forward pass of δq̈_r
            acceleration_after_fk(&self.est, data, &self.col, &mut self.acc_d[..n]);
            for i in 0..n {
                data.a[i] += self.acc_d[i];
            }
        } else if self.law == ControlLaw::Adaptive {
            for i in 0..n {
                let mut da = Motion::ZERO;
                for j in 0..m {
                    da += self.acc_d[j * n + i].scale(scale * self.f[j]);
                }
                data.a[i] += da;
            }
        }
    }

    /// The non-model baseline:
    /// F = Ē_p (−k_pm e_p − k_dm ė_p) + Ē_f (f_d − k_pf e_f − k_if e_F), T = J_cᵀ F.
    fn hybrid_pd(
        &mut self,
        cs: &ConstraintSpace,
        e_F: &[f64],
        des: &Desired<'_>,
        affine: Option<(&DMatrix<f64>, &[f64])>,
    ) -> Result<()> {
        let (n, m) = (self.n, self.m);
        let g = self.pd;
        let k = self.k;
        for i in 0..k - m {
            self.force_c[m + i] = -g.kp_motion * self.e_p[i] - g.kd_motion * self.ep_dot[i];
        }
        // null-space rows: velocity feedback on ν − ν_r
        for i in k..n {
            self.force_c[i] = -g.kd_motion * self.x_s[i];
        }
        for j in 0..m {
            self.force_c[j] = des.f_d[j] - g.kp_force * (self.f[j] - des.f_d[j]) - g.ki_force * e_F[j];
        }
        mat_t_vec(cs.j_c(), &self.force_c, &mut self.tau);
        if let Some((a, b)) = affine {
            // T = T₀ + B_q f with B_q = −k_pf J_Ωᵀ
            let jc = cs.j_c();
            for j in 0..m {
                for i in 0..n {
                    self.b_q[(i, j)] = -g.kp_force * jc[(j, i)];
                }
            }
            self.close_loop(a, b)?;
        }
        Ok(())
    }

    /// With T = T₀ + B_q f (self.tau = T₀) and the plant's f = A T + b:
    /// (I − A B_q) f = A T₀ + b, an m×m solve; then T.
    fn close_loop(&mut self, a: &DMatrix<f64>, b: &[f64]) -> Result<()> {
        let (n, m) = (self.n, self.m);
        for r in 0..m {
            let mut rhs = b[r];
            for k in 0..n {
                rhs += a[(r, k)] * self.tau[k];
            }
            self.loop_rhs[r] = rhs;
            for c in 0..m {
                let mut acc = if r == c { 1.0 } else { 0.0 };
                for k in 0..n {
                    acc -= a[(r, k)] * self.b_q[(k, c)];
                }
                self.loop_mat[(r, c)] = acc;
            }
        }
        solve_small_in_place(&mut self.loop_mat, &mut self.loop_rhs).map_err(|c| Error::Singular {
            what: "force loop I − A B".into(),
            detail: format!("zero pivot in column {c}"),
        })?;
        self.f.copy_from_slice(&self.loop_rhs);
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..m {
                acc += self.b_q[(i, j)] * self.f[j];
            }
            self.tau[i] += acc;
        }
        Ok(())
    }

    /// `controller.tau_max`: |T_i| ≤ τ_max,i; with the affine map, the force
    /// becomes the one the saturated torque really produces.
    fn saturate(&mut self, affine: Option<(&DMatrix<f64>, &[f64])>) {
        let Some(tmax) = &self.tau_max else { return };
        let mut hit = false;
        for (t, b) in self.tau.iter_mut().zip(tmax) {
            let c = t.clamp(-b, *b);
            hit |= c != *t;
            *t = c;
        }
        if let (true, Some((a, b))) = (hit, affine) {
            for j in 0..self.m {
                let mut acc = b[j];
                for k in 0..self.n {
                    acc += a[(j, k)] * self.tau[k];
                }
                self.f[j] = acc;
            }
        }
    }

    /// (33), (34): dΘ̂/dt = −U⁻¹ (Ȳ_cᵀ X_s + σ(Θ̂) Θ̂), with
    /// Ȳ_cᵀ X_s = Yᵀ J_c⁻¹ X_s (Ȳ_c = J_c⁻ᵀ Y, (30)) at the final q̈_r, by
    /// [`regressor_transpose_mul_after_motion`] on the forward pass that
    /// [`Self::model_based`] left in `data` (Y is never formed: O(n)); zero
    /// unless the law is adaptive. With base parameters only the independent
    /// entries move.
    fn adaptation(&mut self, kin: &Model, data: &Data, cs: &ConstraintSpace, theta_hat: &[f64]) {
        if self.law != ControlLaw::Adaptive {
            for v in [&mut self.theta_dot, &mut self.grad, &mut self.state_dot] {
                v.iter_mut().for_each(|x| *x = 0.0);
            }
            self.sigma = 0.0;
            return;
        }
        self.sigma = self.sigma_modification(theta_hat);
        mat_vec(cs.j_c_inv(), &self.x_s, &mut self.tmp);
        let sigma = self.sigma;
        match &self.base {
            None => {
                regressor_transpose_mul_after_motion(kin, data, &self.tmp, &mut self.grad);
                for (g, t) in self.grad.iter_mut().zip(theta_hat) {
                    *g += sigma * t;
                }
            }
            Some(b) => {
                // Yᵀ J_c⁻¹ X_s in full (θ̇'s buffer as scratch), then the independent entries
                regressor_transpose_mul_after_motion(kin, data, &self.tmp, &mut self.theta_dot);
                self.grad.iter_mut().for_each(|x| *x = 0.0);
                for &c in &b.independent {
                    self.grad[c] = self.theta_dot[c] + sigma * theta_hat[c];
                }
            }
        }
        match self.adaptation {
            Adaptation::Euclidean => {
                for ((t, u), g) in self.theta_dot.iter_mut().zip(&self.U_inv).zip(&self.grad) {
                    *t = -u * g;
                }
                self.state_dot.copy_from_slice(&self.theta_dot);
            }
            Adaptation::LogDet => {
                // θ̂̇ = −γ (∇²ψ)⁻¹ g per body; the dual η = ∇ψ(θ̂) moves as η̇ = −γ g
                for (i, &g) in self.gamma.iter().enumerate() {
                    let r = PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1);
                    adaptation::natural_rate(
                        &theta_hat[r.clone()],
                        &self.grad[r.clone()],
                        g,
                        &mut self.theta_dot[r.clone()],
                    );
                    for c in r {
                        self.state_dot[c] = -g * self.grad[c];
                    }
                }
            }
        }
    }

    /// σ of (34): 0 when ‖Θ̂‖ ≤ Θ₀, else σ₀. ‖Θ̂‖ is a serial chain of 10n
    /// additions, so it is skipped where it cannot change σ (the usual
    /// gains): σ₀ = +0 gives σ = 0 either way, and with Θ₀ = ∞ the test
    /// fails only for a NaN norm, i.e. a NaN in Θ̂ (the squares are ≥ 0, so
    /// their sum is never ∞ − ∞). The same σ bit for bit as the plain test.
    fn sigma_modification(&self, theta_hat: &[f64]) -> f64 {
        if self.sigma0.to_bits() == 0.0f64.to_bits() {
            return 0.0;
        }
        if self.theta_bound == f64::INFINITY {
            return if theta_hat.iter().any(|x| x.is_nan()) {
                self.sigma0
            } else {
                0.0
            };
        }
        let norm = theta_hat.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm <= self.theta_bound {
            0.0
        } else {
            self.sigma0
        }
    }

    /// With `controller.adaptation = "log_det"` and the adaptive law: every
    /// body of Θ̂ (`key`, e.g. `theta_hat0`) must have a positive-definite
    /// pseudo-inertia, else an error naming the body. Ok otherwise.
    pub fn check_estimate(&self, key: &str, theta_hat: &[f64]) -> Result<()> {
        if self.adaptation != Adaptation::LogDet || self.law != ControlLaw::Adaptive {
            return Ok(());
        }
        for (i, b) in self.est.bodies.iter().enumerate() {
            let p = &theta_hat[PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1)];
            if adaptation::strictly_consistent(p).is_none() {
                let r = crate::physical::check_body(i, p);
                return Err(config_error(
                    key,
                    format!(
                        "body {i} ('{}') is not strictly physically consistent: controller.adaptation = \"log_det\" needs every \
                         body's pseudo-inertia positive definite at the start (smallest eigenvalue {:.3e}{}{})",
                        b.name,
                        r.pseudo_inertia_min_eig,
                        if r.consistent { "" } else { "; " },
                        r.violation()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The integrated coordinates of Θ̂ (continuous mode's RK4 state): Θ̂
    /// itself (euclidean) or the dual η = ∇ψ(Θ̂) per body (log_det).
    pub fn state_from_theta(&self, theta_hat: &[f64], out: &mut [f64]) -> Result<()> {
        self.per_body(theta_hat, out, adaptation::dual_from_parameters, |i| Error::Singular {
            what: format!("pseudo-inertia of body {i} of Θ̂"),
            detail: "not positive definite (controller.adaptation = \"log_det\")".into(),
        })
    }

    /// Θ̂ from the integrated coordinates ([`HybridLaw::state_from_theta`]).
    /// Allocation-free.
    pub fn theta_from_state(&self, state: &[f64], out: &mut [f64]) -> Result<()> {
        self.per_body(state, out, adaptation::parameters_from_dual, |i| Error::Singular {
            what: format!("dual variable ∇ψ(Θ̂) of body {i}"),
            detail: "its pseudo-inertia inverse is not positive definite: the integration step is too long for the \
                     log-det adaptation (reduce dt or gains.gamma)"
                .into(),
        })
    }

    /// `out = x` (euclidean), or `map` body by body (log_det), `err(i)` when
    /// body i has no image.
    fn per_body(
        &self,
        x: &[f64],
        out: &mut [f64],
        map: fn(&[f64], &mut [f64]) -> Option<()>,
        err: impl Fn(usize) -> Error,
    ) -> Result<()> {
        if !self.log_det() {
            out.copy_from_slice(x);
            return Ok(());
        }
        for i in 0..self.n {
            let r = PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1);
            map(&x[r.clone()], &mut out[r]).ok_or_else(|| err(i))?;
        }
        Ok(())
    }

    /// The sampled mode's update of Θ̂ over h with the bracket `grad` of a
    /// previous evaluation: Θ̂ += h dΘ̂/dt (euclidean; `theta_dot` the rate
    /// of that evaluation) or the mirror-descent step that keeps every
    /// pseudo-inertia positive definite (log_det, [`adaptation::mirror_step`]).
    /// Allocation-free.
    pub fn discrete_update(&self, theta_hat: &mut [f64], theta_dot: &[f64], grad: &[f64], h: f64) -> Result<()> {
        if h == 0.0 {
            return Ok(());
        }
        if !self.log_det() {
            for (x, d) in theta_hat.iter_mut().zip(theta_dot) {
                *x += h * d;
            }
            return Ok(());
        }
        for (i, &g) in self.gamma.iter().enumerate() {
            let r = PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1);
            adaptation::mirror_step(&mut theta_hat[r.clone()], &grad[r], g, h).ok_or_else(|| Error::Singular {
                what: format!("log-det update of body {i} of Θ̂"),
                detail: format!(
                    "its pseudo-inertia is not positive definite, or the step over h = {h:.3e} s overflowed: \
                     gains.gamma = {g} is far too large for this control period (controller.adaptation = \"log_det\"; \
                     the natural-gradient rate grows with the square of the body's pseudo-inertia)"
                ),
            })?;
        }
        Ok(())
    }

    /// Whether [`HybridLaw::theta_from_state`] is a copy (Θ̂ is integrated
    /// itself, not a dual variable).
    pub(crate) fn theta_is_state(&self) -> bool {
        !self.log_det()
    }

    /// Whether Θ̂ moves by the log-det law.
    fn log_det(&self) -> bool {
        self.adaptation == Adaptation::LogDet && self.law == ControlLaw::Adaptive
    }

    /// de_F/dt = e_f (27), stopped while |e_F| is at `controller.e_F_max`
    /// and e_f pushes it further (anti-windup).
    fn e_F_rate(&mut self, e_F: &[f64]) {
        for j in 0..self.m {
            let mut r = self.e_f[j];
            if let Some(b) = self.e_F_max {
                if e_F[j].abs() >= b && r * e_F[j] > 0.0 {
                    r = 0.0;
                }
            }
            self.e_F_dot[j] = r;
        }
    }

    /// Keeps e_F within `controller.e_F_max` after a discrete update.
    pub fn clamp_e_F(&self, e_F: &mut [f64]) {
        if let Some(b) = self.e_F_max {
            for x in e_F.iter_mut() {
                *x = x.clamp(-b, b);
            }
        }
    }

    /// `controller.tau_rate_max`: |T − T_prev| ≤ rate · h, then |T| ≤ τ_max again.
    pub fn limit_rate(&mut self, rate_max: Option<f64>, tau_prev: &[f64], h: f64) {
        if let Some(r) = rate_max {
            let d = r * h;
            for (t, p) in self.tau.iter_mut().zip(tau_prev) {
                *t = t.clamp(p - d, p + d);
            }
        }
        if let Some(tmax) = &self.tau_max {
            for (t, b) in self.tau.iter_mut().zip(tmax) {
                *t = t.clamp(-b, *b);
            }
        }
    }

    /// (36) and (38): V = ½ X_sᵀ M_c X_s + ½ k_F ‖e_F‖² + ½ Θ̃ᵀ U Θ̃ with the
    /// TRUE M_c and Θ̃ = Θ̂ − Θ (with `controller.adaptation = "log_det"` the
    /// last term is Σ D_ψ(Θ_i ‖ Θ̂_i)/γ_i, [`super::adaptation`]; +∞ if a
    /// true body is not strictly consistent), and the theorem's
    /// V̇ = −X_sᵀ K X_s − k_F k_f ‖e_F‖² − σ Θ̃ᵀ Θ̂, at the last evaluation or
    /// [`HybridLaw::reference`]. With base parameters Θ̃ is β̃ = β̂ − K Θ and U
    /// is U_b. The closed form holds for the adaptive law on a rigid surface
    /// (the ẋ_f term that soft contact adds is left out); for the other laws
    /// use [`HybridLaw::lyapunov_rate_identity`].
    pub fn lyapunov(&self, m_c_true: &DMatrix<f64>, theta_hat: &[f64], theta_true: &[f64], e_F: &[f64]) -> (f64, f64) {
        let n = self.n;
        let (mut kin, mut diss) = (0.0, 0.0);
        for i in 0..n {
            let mut acc = 0.0;
            for k in 0..n {
                acc += m_c_true[(i, k)] * self.x_s[k];
            }
            kin += self.x_s[i] * acc;
            diss += self.K[i] * self.x_s[i] * self.x_s[i];
        }
        let ef2: f64 = e_F.iter().map(|x| x * x).sum();
        let (mut par, mut sig) = (0.0, 0.0);
        match &self.base {
            None if self.log_det() => {
                // ½ par = Σ D_ψ(Θ_i ‖ Θ̂_i)/γ_i
                for (i, g) in self.gamma.iter().enumerate() {
                    let r = PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1);
                    par += 2.0 * adaptation::log_det_divergence(&theta_true[r.clone()], &theta_hat[r]) / g;
                }
                for c in 0..theta_hat.len() {
                    sig += (theta_hat[c] - theta_true[c]) * theta_hat[c];
                }
            }
            None => {
                for c in 0..theta_hat.len() {
                    let d = theta_hat[c] - theta_true[c];
                    par += self.U[c] * d * d;
                    sig += d * theta_hat[c];
                }
            }
            Some(b) => {
                for (j, &c) in b.independent.iter().enumerate() {
                    let beta_true: f64 = (0..theta_true.len()).map(|l| b.k[(j, l)] * theta_true[l]).sum();
                    let d = theta_hat[c] - beta_true;
                    par += self.U[c] * d * d;
                    sig += d * theta_hat[c];
                }
            }
        }
        let v = 0.5 * kin + 0.5 * self.kF * ef2 + 0.5 * par;
        let vdot = -diss - self.kF * self.kf * ef2 - self.sigma * sig;
        (v, vdot)
    }

    /// dV/dt from the dynamics (25) alone, for any law: with
    /// M_c Ẋ_s = F − Ē_f f − C_c X_s − Ȳ_c Θ and [P2],
    /// V̇ = X_sᵀ (F − Ē_f f − Ȳ_c Θ) + k_F e_Fᵀ e_f + Θ̃ᵀ U dΘ̂/dt
    ///   = (J_c⁻¹ X_s)ᵀ (T − Y Θ) − x_fsᵀ f + k_F e_Fᵀ e_f + Θ̃ᵀ U dΘ̂/dt,
    /// where T is the applied torque, f the true force and
    /// `y_theta_true` = Y Θ = M q̈_r + C q̇_r + G of the true model at the
    /// last evaluation's q̇_r, q̈_r. Used for the fixed and PD laws, for
    /// which the closed form of [`HybridLaw::lyapunov`] does not hold.
    #[allow(clippy::too_many_arguments)]
    pub fn lyapunov_rate_identity(
        &self,
        cs: &ConstraintSpace,
        tau: &[f64],
        f: &[f64],
        f_d: &[f64],
        y_theta_true: &[f64],
        theta_hat: &[f64],
        theta_true: &[f64],
        e_F: &[f64],
    ) -> f64 {
        let jci = cs.j_c_inv();
        let mut v = 0.0;
        for i in 0..self.n {
            let mut s = 0.0;
            for k in 0..self.n {
                s += jci[(i, k)] * self.x_s[k];
            }
            v += s * (tau[i] - y_theta_true[i]);
        }
        for j in 0..self.m {
            v += -self.x_s[j] * f[j] + self.kF * e_F[j] * (f[j] - f_d[j]);
        }
        // d/dt of the parameter term: Θ̃ᵀ U dΘ̂/dt, or Σ Θ̃_iᵀ η̇_i/γ_i (log_det)
        for c in 0..theta_hat.len() {
            let w = if self.log_det() {
                self.state_dot[c] / self.gamma[c / PARAMS_PER_BODY]
            } else {
                self.U[c] * self.theta_dot[c]
            };
            v += (theta_hat[c] - theta_true[c]) * w;
        }
        v
    }

    /// Writes Y Θ = M q̈_r + C q̇_r + G of `model` (the plant) at the last
    /// evaluation's reference into `out`; FK of `data` must be at q.
    pub fn reference_torque_of(&self, model: &Model, data: &mut Data, qd: &[f64], out: &mut [f64]) {
        rnea_reference_after_fk(model, data, qd, &self.qd_r, &self.qdd_r, true, out);
    }

    // ------------------------------------------------------------ results

    pub fn law(&self) -> ControlLaw {
        self.law
    }
    pub fn n(&self) -> usize {
        self.n
    }
    pub fn m(&self) -> usize {
        self.m
    }
    /// Controlled coordinates k (n − k null-space rows).
    pub fn k(&self) -> usize {
        self.k
    }
    /// How the null-space reference is formed.
    pub fn null_mode(&self) -> NullSpaceMode {
        self.null_mode
    }
    /// The rest posture q_rest of the null-space term.
    pub fn posture(&self) -> &[f64] {
        &self.posture
    }
    /// Z (q − q_rest) (n − k): the posture error the null space can act on.
    pub fn posture_error(&self) -> &[f64] {
        &self.e_null
    }
    /// Joint torques T of the last evaluation.
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }
    /// The force f used (measured, or solved from the loop).
    pub fn force(&self) -> &[f64] {
        &self.f
    }
    /// e_f = f − f_d (27).
    pub fn e_f(&self) -> &[f64] {
        &self.e_f
    }
    /// e_p = x_p − x_pd (26), the k − m controlled tangential rows.
    pub fn e_p(&self) -> &[f64] {
        &self.e_p
    }
    /// X_s = Ẋ_c − Ẋ_r (29), the paper's X_cs; rows k..n are ν − ν_r.
    pub fn x_s(&self) -> &[f64] {
        &self.x_s
    }
    /// Ẋ_r (28), the paper's Ẋ_cr.
    pub fn xd_r(&self) -> &[f64] {
        &self.xd_r
    }
    /// Ẍ_r.
    pub fn xdd_r(&self) -> &[f64] {
        &self.xdd_r
    }
    /// q̇_r = J_c⁻¹ Ẋ_r (22).
    pub fn qd_r(&self) -> &[f64] {
        &self.qd_r
    }
    /// q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r) (23).
    pub fn qdd_r(&self) -> &[f64] {
        &self.qdd_r
    }
    /// F (32) before J_cᵀ, without the model term Ȳ_c Θ̂.
    pub fn feedback_force(&self) -> &[f64] {
        &self.force_c
    }
    /// dΘ̂/dt (33).
    pub fn theta_dot(&self) -> &[f64] {
        &self.theta_dot
    }
    /// g = Ȳ_cᵀ X_s + σΘ̂ of the last evaluation (the bracket of (33)).
    pub fn grad(&self) -> &[f64] {
        &self.grad
    }
    /// The rate of the integrated coordinates ([`HybridLaw::state_from_theta`]):
    /// dΘ̂/dt (euclidean) or d/dt ∇ψ(Θ̂) = −γ g (log_det).
    pub fn state_dot(&self) -> &[f64] {
        &self.state_dot
    }
    /// `controller.adaptation`.
    pub fn adaptation_kind(&self) -> Adaptation {
        self.adaptation
    }
    /// de_F/dt (27) after anti-windup.
    pub fn e_F_dot(&self) -> &[f64] {
        &self.e_F_dot
    }
    /// σ of (34) at the last evaluation.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// The base-parameter selection, if the law adapts β.
    pub fn base(&self) -> Option<&BaseSelection> {
        self.base.as_ref()
    }
    /// k_F of (28).
    pub fn kF(&self) -> f64 {
        self.kF
    }
    /// The estimate model with the Θ̂ of the last evaluation.
    pub fn estimate_model(&self) -> &Model {
        &self.est
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortcuts of [`HybridLaw::sigma_modification`] against the plain
    /// test σ = (‖Θ̂‖ ≤ Θ₀ ? 0 : σ₀), bit for bit.
    #[test]
    fn sigma_shortcuts_are_the_plain_test() {
        let model = crate::robots::puma560();
        let p = PARAMS_PER_BODY * model.n();
        let thetas = [
            vec![0.5; p],
            (0..p).map(|i| (i as f64 - 20.0) * 0.3).collect(),
            vec![0.0; p],
            vec![f64::INFINITY; p],
            (0..p).map(|i| if i == 7 { f64::NAN } else { 1.0 }).collect::<Vec<_>>(),
            (0..p)
                .map(|i| if i == 3 { f64::NEG_INFINITY } else { 1e-3 })
                .collect::<Vec<_>>(),
        ];
        for sigma0 in [0.0, -0.0, 0.3] {
            for theta_bound in [1e-6, 3.0, 1e3, f64::INFINITY] {
                let gains = Gains {
                    sigma0,
                    theta_bound,
                    ..Gains::default()
                };
                let law = HybridLaw::new(&model, 1, &gains, &ControllerConfig::default()).unwrap();
                for theta in &thetas {
                    let norm = theta.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let plain = if norm <= theta_bound { 0.0 } else { sigma0 };
                    let got = law.sigma_modification(theta);
                    assert_eq!(
                        got.to_bits(),
                        plain.to_bits(),
                        "σ₀ = {sigma0}, Θ₀ = {theta_bound}, ‖Θ̂‖ = {norm}"
                    );
                }
            }
        }
    }
}
