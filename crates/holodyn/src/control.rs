//! The hybrid adaptive position/force law of the paper, Sec. 3, (26)–(38),
//! with self-consistent signs, and two baselines.
//!
//! # The law (signs of DESIGN.md)
//!
//! ```text
//! e_p = x_p − x_pd (angles wrapped),   e_f = f − f_d,   e_F = ∫ e_f dt                 (26)(27)
//! Ẋ_r = [ −k_F e_F ;  ẋ_pd − k_p e_p ],   Ẍ_r = [ −k_F e_f ; ẍ_pd − k_p ė_p ]
//! X_s = Ẋ_c − Ẋ_r = [ ẋ_f + k_F e_F ;  ė_p + k_p e_p ]
//! F   = Ȳ_c Θ̂ − K X_s + Ē_f (f_d − k_f e_F),      T = J_cᵀ F
//! dΘ̂/dt = −U⁻¹ (Ȳ_cᵀ X_s + σ(Θ̂) Θ̂),   σ = 0 if ‖Θ̂‖ ≤ Θ₀ else σ₀       (33)(34)
//! ```
//!
//! with Ȳ_c Θ = M_c Ẍ_r + C_c Ẋ_r + G_c (\[P3\]).
//!
//! # Why V̇ ≤ 0 (rigid contact)
//!
//! Insert F into (25), M_c Ẍ_c + C_c Ẋ_c + G_c + Ē_f f = F, and subtract
//! Ȳ_c Θ = M_c Ẍ_r + C_c Ẋ_r + G_c (Θ̃ = Θ̂ − Θ):
//!
//! ```text
//! M_c Ẋ_s + C_c X_s = Ȳ_c Θ̃ − K X_s − Ē_f (e_f + k_f e_F)
//! ```
//!
//! With V = ½ X_sᵀ M_c X_s + ½ k_F ‖e_F‖² + ½ Θ̃ᵀ U Θ̃ (true M_c), skew
//! Ṁ_c − 2C_c (\[P2\]) and Ē_fᵀ X_s = x_fs = ẋ_f + k_F e_F:
//!
//! ```text
//! V̇ = X_sᵀ Ȳ_c Θ̃ − X_sᵀ K X_s − (ẋ_f + k_F e_F)ᵀ (e_f + k_f e_F)
//!     + k_F e_Fᵀ e_f − Θ̃ᵀ (Ȳ_cᵀ X_s + σ Θ̂)
//!   = −X_sᵀ K X_s − k_F k_f ‖e_F‖² − σ Θ̃ᵀ Θ̂ − ẋ_fᵀ (e_f + k_f e_F)
//! ```
//!
//! On a rigid surface ẋ_f = 0 and V̇ = −X_sᵀKX_s − k_Fk_f‖e_F‖² − σΘ̃ᵀΘ̂,
//! which is ≤ 0 for σ = 0 and, for the switching σ of (34) with Θ₀ ≥ ‖Θ‖,
//! also for σ > 0 (Θ̃ᵀΘ̂ ≥ ‖Θ̂‖(‖Θ̂‖ − ‖Θ‖) > 0 when ‖Θ̂‖ > Θ₀).
//! [`Controller::lyapunov`] returns V and this predicted V̇ (the ẋ_f term is
//! left out: it vanishes on the rigid surface and is what soft contact adds).
//!
//! # Where the printed signs differ
//!
//! The paper prints ẋ_fr = +k_F e_F in (28), hence x_fs = −k_F e_F in (29),
//! and F = … + Ē_f (f_d + k_f e_F) in (32). With the contact sign of (19)
//! (f > 0 pressing, entering (25) as +Ē_f f) the normal row of the closed
//! loop becomes (k_F M_c,ff + 1) ė_F ≈ +k_f e_F: positive feedback, and the
//! cross terms in V̇ no longer cancel (they give +k_F e_Fᵀ e_f − k_F e_Fᵀ e_f
//! only with the signs above). The printed law is kept as the
//! [`ControllerConfig::literal_paper_signs`] switch, used by one test that
//! shows the divergence; do not use it otherwise.
//!
//! # Baselines
//!
//! * [`ControlLaw::Fixed`]: the same law with adaptation off (Θ̂ constant);
//!   with Θ̂ = Θ it is the exact-model computed-force controller.
//! * [`ControlLaw::HybridPd`]: a non-model hybrid law in constraint space,
//!   F = Ē_p (−k_pm e_p − k_dm ė_p) + Ē_f (f_d − k_pf e_f − k_if e_F),
//!   T = J_cᵀ F — pure PD on the motion and PI on the force with the force
//!   feed-forward f_d, and deliberately no gravity or inertia compensation
//!   (so gravity leaves a steady motion error ∝ 1/k_pm).
//!
//! # The algebraic loop (continuous mode)
//!
//! Ẍ_r contains the measured f, and on a rigid surface the plant's f depends
//! on T: f = A T + b ([`crate::contact::Plant::force_map`]). F is affine in f:
//! F = F₀ + B_c f, with F₀ the value at f = 0 and, for the adaptive law,
//! B_c = −k_F M̂_c Ē_f (Ȳ_c is linear in Ẍ_r through M̂_c). In joint space
//! J_cᵀ M̂_c Ē_f = M̂ J_c⁻¹ Ē_f, so B_q = J_cᵀ B_c = −k_F M̂ (J_c⁻¹)[:, :m],
//! with M̂ the mass matrix of an estimate model whose inertias are overwritten
//! with Θ̂ in place every call. Then T = T₀ + B_q f and
//! (I − A B_q) f = A T₀ + b, an m×m solve.
//!
//! # Evaluation (cost)
//!
//! J_cᵀ Ȳ_c Θ̂ = Y(q, q̇, q̇_r, q̈_r) Θ̂ = M̂ q̈_r + Ĉ q̇_r + Ĝ is computed by the
//! reference RNEA of the estimate model (O(n), no regressor), so the fixed
//! law never forms a regressor; the adaptive law forms the joint-space
//! Y once, at the final q̈_r, for dΘ̂/dt = −U⁻¹(Yᵀ J_c⁻¹ X_s + σΘ̂)
//! (Ȳ_c = J_c⁻ᵀ Y, so Ȳ_cᵀ X_s = Yᵀ J_c⁻¹ X_s).
//!
//! # Adapting the base parameters ([`ControllerConfig::base`])
//!
//! Θ is not identifiable as a whole: only β = K Θ is (r ≤ 10n base
//! parameters, [`crate::base_parameters`]), with Y_b = Y[:, independent] and
//! Y_b β = Y Θ at every state. With a [`BaseSelection`] the law adapts β
//! instead of Θ. The estimate stays a full-length Θ̂ (so the estimate model
//! and its reference RNEA are unchanged) whose dependent entries are 0 and
//! whose independent entries are β̂; then Y Θ̂ = Y_b β̂ exactly, and
//!
//! ```text
//! dβ̂/dt = −U_b⁻¹ (Ȳ_c[:, independent]ᵀ X_s + σ(β̂) β̂),   dΘ̂_dependent/dt = 0
//! V = ½ X_sᵀ M_c X_s + ½ k_F ‖e_F‖² + ½ β̃ᵀ U_b β̃,        β̃ = β̂ − K Θ
//! V̇ = −X_sᵀ K X_s − k_F k_f ‖e_F‖² − σ β̃ᵀ β̂               (rigid contact)
//! ```
//!
//! with U_b = the entries of `u_diag` at the independent indices (the other
//! entries of U are unused). The derivation is the one above with
//! Ȳ_c Θ̃ = Ȳ_c,b β̃ (Ȳ_c Θ = Ȳ_c,b K Θ and Ȳ_c Θ̂ = Ȳ_c,b β̂). Because the
//! dependent entries are 0, ‖Θ̂‖ = ‖β̂‖, so σ of (34) switches on ‖β̂‖ and
//! Θ₀ must bound ‖β‖ (not ‖Θ‖) for the σ > 0 argument. The simulation starts
//! from β̂₀ = K Θ̂₀ ([`BaseSelection::embed`]); the torques at t = 0 then equal
//! those of the full-Θ̂₀ controller.
//!
//! # Practical limits (all off by default)
//!
//! `tau_max` saturates each joint torque; `tau_rate_max` limits |ΔT|/Δt
//! between control samples (sampled mode); `e_f_max` bounds |e_F| (the
//! integrator stops winding up, done by [`crate::sim`]).

use nalgebra::DMatrix;

use crate::base_parameters::BaseParameters;
use crate::constraint::{wrap_angle, ConstraintSpace};
use crate::data::Data;
use crate::dynamics::{mass_matrix_after_fk, rnea_reference_after_fk};
use crate::error::{Error, Result};
use crate::kinematics::fk_unchecked;
use crate::model::{Model, PARAMS_PER_BODY};
use crate::regressor::regressor_after_fk;
use crate::spatial::Inertia;

/// Gains of the non-model hybrid PD/PI baseline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdGains {
    pub kp_motion: f64,
    pub kd_motion: f64,
    pub kp_force: f64,
    pub ki_force: f64,
}

impl Default for PdGains {
    fn default() -> Self {
        PdGains {
            kp_motion: 400.0,
            kd_motion: 40.0,
            kp_force: 0.5,
            ki_force: 10.0,
        }
    }
}

/// Which control law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControlLaw {
    /// The hybrid adaptive law (Θ̂ adapted).
    Adaptive,
    /// The same law with adaptation off (Θ̂ fixed).
    Fixed,
    /// The non-model PD/PI baseline.
    HybridPd(PdGains),
}

/// Which parameters the adaptive law adapts when not the full Θ: the
/// independent columns of the regressor and K (r × 10n) with β = K Θ
/// (module docs, "Adapting the base parameters").
#[derive(Clone, Debug, PartialEq)]
pub struct BaseSelection {
    /// Indices of the independent columns of Y, strictly ascending (r of them).
    pub independent: Vec<usize>,
    /// K (r × 10n), β = K Θ; row j belongs to column `independent[j]`.
    pub k: DMatrix<f64>,
}

impl BaseSelection {
    /// The selection of a [`BaseParameters`] result. It must have been
    /// computed without friction/armature columns (the controller's Θ is the
    /// 10n inertial parameters).
    pub fn from_base_parameters(bp: &BaseParameters) -> Result<BaseSelection> {
        if bp.options.blocks() > 0 {
            return Err(Error::Invalid(
                "base_parameters: computed with friction/armature columns; the controller adapts only the 10n inertial parameters (compute them without extras)".into(),
            ));
        }
        Ok(BaseSelection {
            independent: bp.independent.clone(),
            k: bp.k.clone(),
        })
    }

    /// r, the number of base parameters.
    pub fn rank(&self) -> usize {
        self.independent.len()
    }

    /// Writes the embedded estimate of Θ into `theta` in place: β = K Θ on
    /// the independent entries, 0 on the others. `beta` (r) is scratch and
    /// holds β on return. Allocation-free.
    pub fn embed(&self, theta: &mut [f64], beta: &mut [f64]) {
        self.beta_into(theta, beta);
        theta.iter_mut().for_each(|x| *x = 0.0);
        for (j, &c) in self.independent.iter().enumerate() {
            theta[c] = beta[j];
        }
    }

    /// β = K Θ into `beta` (r).
    pub fn beta_into(&self, theta: &[f64], beta: &mut [f64]) {
        for (j, b) in beta.iter_mut().enumerate() {
            *b = (0..self.k.ncols()).map(|c| self.k[(j, c)] * theta[c]).sum();
        }
    }

    /// Checks the shapes, the order of the indices and K[:, independent] = I
    /// (which Y_b β = Y Θ needs) for p = 10n parameters.
    pub fn validate(&self, p: usize) -> Result<()> {
        let r = self.independent.len();
        if r == 0 || self.k.nrows() != r || self.k.ncols() != p {
            return Err(Error::Invalid(format!(
                "base_parameters: expected K of shape (r, {p}) with r = {r} independent indices ≥ 1, got K {}×{}",
                self.k.nrows(),
                self.k.ncols()
            )));
        }
        if self.independent.windows(2).any(|w| w[0] >= w[1]) || self.independent[r - 1] >= p {
            return Err(Error::Invalid(format!(
                "base_parameters: independent indices must be strictly ascending and < {p}"
            )));
        }
        crate::error::check_finite("base_parameters K", self.k.as_slice())?;
        for (j, &c) in self.independent.iter().enumerate() {
            for (l, &c2) in self.independent.iter().enumerate() {
                let want = if j == l { 1.0 } else { 0.0 };
                if (self.k[(j, c2)] - want).abs() > 1e-12 {
                    return Err(Error::Invalid(format!(
                        "base_parameters: K[:, independent] must be the identity (row {j}, column {c}: K = {})",
                        self.k[(j, c2)]
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Gains and options of the controller.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerConfig {
    pub law: ControlLaw,
    /// k_p of Ẋ_r (1/s).
    pub kp: f64,
    /// k_F of Ẋ_r (force integral gain, m/(N·s)).
    pub k_force_int: f64,
    /// k_f of F (force error integral feedback, 1/s).
    pub kf: f64,
    /// K diagonal (n entries).
    pub k_diag: Vec<f64>,
    /// U diagonal (10n entries): dΘ̂/dt = −U⁻¹(…).
    pub u_diag: Vec<f64>,
    /// σ₀ of (34).
    pub sigma0: f64,
    /// Θ₀ of (34).
    pub theta_bound: f64,
    /// The law exactly as printed in (28), (29), (32): unstable, test-only.
    pub literal_paper_signs: bool,
    /// Per-joint |T| bound.
    pub tau_max: Option<f64>,
    /// Per-joint |dT/dt| bound (sampled mode).
    pub tau_rate_max: Option<f64>,
    /// Anti-windup bound on |e_F|.
    pub e_f_max: Option<f64>,
    /// `Some`: adapt the base parameters β = K Θ instead of Θ (module docs).
    pub base: Option<BaseSelection>,
}

impl ControllerConfig {
    /// The DESIGN.md defaults for an n-joint arm: k_p = 5, k_F = 1, k_f = 5,
    /// K = 10 I, U = I, no σ-modification, no limits.
    pub fn new(n: usize) -> ControllerConfig {
        ControllerConfig {
            law: ControlLaw::Adaptive,
            kp: 5.0,
            k_force_int: 1.0,
            kf: 5.0,
            k_diag: vec![10.0; n],
            u_diag: vec![1.0; PARAMS_PER_BODY * n],
            sigma0: 0.0,
            theta_bound: f64::INFINITY,
            literal_paper_signs: false,
            tau_max: None,
            tau_rate_max: None,
            e_f_max: None,
            base: None,
        }
    }

    /// Checks sizes and signs.
    pub fn validate(&self, n: usize) -> Result<()> {
        let pos = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(Error::Invalid(format!("{name}: must be finite and > 0, got {v}")))
            }
        };
        pos("kp", self.kp)?;
        pos("kF", self.k_force_int)?;
        pos("kf", self.kf)?;
        if self.k_diag.len() != n {
            return Err(Error::Invalid(format!(
                "K: expected a float or {n} entries, got {}",
                self.k_diag.len()
            )));
        }
        for &k in &self.k_diag {
            pos("K", k)?;
        }
        if self.u_diag.len() != PARAMS_PER_BODY * n {
            return Err(Error::Invalid(format!(
                "U: expected a float or {} entries, got {}",
                PARAMS_PER_BODY * n,
                self.u_diag.len()
            )));
        }
        for &u in &self.u_diag {
            pos("U", u)?;
        }
        if !(self.sigma0 >= 0.0 && self.sigma0.is_finite()) {
            return Err(Error::Invalid(format!(
                "sigma0: must be finite and >= 0, got {}",
                self.sigma0
            )));
        }
        if !(self.theta_bound > 0.0) {
            return Err(Error::Invalid(format!(
                "theta_bound: must be > 0, got {}",
                self.theta_bound
            )));
        }
        for (name, v) in [
            ("tau_max", self.tau_max),
            ("tau_rate_max", self.tau_rate_max),
            ("e_F_max", self.e_f_max),
        ] {
            if let Some(v) = v {
                pos(name, v)?;
            }
        }
        if let Some(b) = &self.base {
            b.validate(PARAMS_PER_BODY * n)?;
        }
        if let ControlLaw::HybridPd(g) = self.law {
            for (name, v) in [
                ("pd_gains['kp_motion']", g.kp_motion),
                ("pd_gains['kd_motion']", g.kd_motion),
                ("pd_gains['kp_force']", g.kp_force),
                ("pd_gains['ki_force']", g.ki_force),
            ] {
                if !(v >= 0.0 && v.is_finite()) {
                    return Err(Error::Invalid(format!("{name}: must be finite and >= 0, got {v}")));
                }
            }
        }
        Ok(())
    }
}

/// The desired values at one instant: x_pd, ẋ_pd, ẍ_pd (n − m), f_d (m).
#[derive(Clone, Copy, Debug)]
pub struct Desired<'a> {
    pub x_pd: &'a [f64],
    pub xd_pd: &'a [f64],
    pub xdd_pd: &'a [f64],
    pub f_d: &'a [f64],
}

/// How the controller learns the contact force.
#[derive(Clone, Copy, Debug)]
pub enum ForceInput<'a> {
    /// A measured value (sampled mode, or the soft plant in continuous mode).
    Measured(&'a [f64]),
    /// The plant's affine map f = A T + b: the loop is closed exactly.
    Affine { a: &'a DMatrix<f64>, b: &'a [f64] },
}

/// The controller workspace (allocated once in [`Controller::new`]).
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    n: usize,
    m: usize,
    u_inv: Vec<f64>,
    est: Model,
    m_hat: DMatrix<f64>,
    b_q: DMatrix<f64>,
    loop_mat: DMatrix<f64>,
    loop_rhs: Vec<f64>,
    xd_r: Vec<f64>,
    xdd_r: Vec<f64>,
    x_s: Vec<f64>,
    e_p: Vec<f64>,
    ep_dot: Vec<f64>,
    f: Vec<f64>,
    e_f: Vec<f64>,
    force_c: Vec<f64>,
    tau: Vec<f64>,
    qd_r: Vec<f64>,
    qdd_r: Vec<f64>,
    tmp: Vec<f64>,
    y: DMatrix<f64>,
    theta_dot: Vec<f64>,
    sigma: f64,
}

impl Controller {
    /// A controller for `model` (its kinematics; its inertias are only a
    /// scratch estimate model) on a surface with m normal coordinates.
    pub fn new(model: &Model, m: usize, cfg: ControllerConfig) -> Result<Controller> {
        let n = model.n();
        cfg.validate(n)?;
        let u_inv = cfg.u_diag.iter().map(|u| 1.0 / u).collect();
        Ok(Controller {
            cfg,
            n,
            m,
            u_inv,
            est: model.clone(),
            m_hat: DMatrix::zeros(n, n),
            b_q: DMatrix::zeros(n, m),
            loop_mat: DMatrix::zeros(m, m),
            loop_rhs: vec![0.0; m],
            xd_r: vec![0.0; n],
            xdd_r: vec![0.0; n],
            x_s: vec![0.0; n],
            e_p: vec![0.0; n - m],
            ep_dot: vec![0.0; n - m],
            f: vec![0.0; m],
            e_f: vec![0.0; m],
            force_c: vec![0.0; n],
            tau: vec![0.0; n],
            qd_r: vec![0.0; n],
            qdd_r: vec![0.0; n],
            tmp: vec![0.0; n],
            y: DMatrix::zeros(n, PARAMS_PER_BODY * n),
            theta_dot: vec![0.0; PARAMS_PER_BODY * n],
            sigma: 0.0,
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// ±1: +1 for the consistent signs, −1 for the printed ones.
    fn sign(&self) -> f64 {
        if self.cfg.literal_paper_signs {
            -1.0
        } else {
            1.0
        }
    }

    /// The part of the law that does not need the force: e_p, ė_p, Ẋ_r, the
    /// motion rows of Ẍ_r and X_s = Ẋ_c − Ẋ_r, at the state of the last
    /// `cs.update`. Enough for [`Controller::lyapunov`] between samples.
    pub fn reference(&mut self, cs: &ConstraintSpace, e_int: &[f64], des: &Desired<'_>) {
        let (n, m) = (self.n, self.m);
        let s = self.sign();
        let kp = self.cfg.kp;
        let x_c = cs.x_c();
        let xd_c = cs.x_c_dot();
        for i in 0..n - m {
            let d = x_c[m + i] - des.x_pd[i];
            // angle coordinates (azimuths, Euler angles): the error wrapped to (−π, π]
            self.e_p[i] = if cs.surface().is_angle(m + i) { wrap_angle(d) } else { d };
            self.ep_dot[i] = xd_c[m + i] - des.xd_pd[i];
            self.xd_r[m + i] = des.xd_pd[i] - kp * self.e_p[i];
            self.xdd_r[m + i] = des.xdd_pd[i] - kp * self.ep_dot[i];
        }
        for j in 0..m {
            self.xd_r[j] = -s * self.cfg.k_force_int * e_int[j];
        }
        for i in 0..n {
            self.x_s[i] = xd_c[i] - self.xd_r[i];
        }
    }

    /// One evaluation of the law at the state of the last `cs.update` (at
    /// the measured q, q̇, passed again), with estimate Θ̂, force integral e_F and the desired
    /// values. Writes T, the force f it used, e_f and dΘ̂/dt. Allocation-free.
    #[allow(clippy::too_many_arguments)]
    pub fn compute(
        &mut self,
        model: &Model,
        data: &mut Data,
        cs: &mut ConstraintSpace,
        q: &[f64],
        qd: &[f64],
        theta_hat: &[f64],
        e_int: &[f64],
        des: &Desired<'_>,
        input: ForceInput<'_>,
    ) -> Result<()> {
        let (n, m) = (self.n, self.m);
        let s = self.sign();
        let k_fi = self.cfg.k_force_int;
        self.reference(cs, e_int, des);
        // the force used in Ẍ_r / the PI term: measured, or 0 for F₀ of the affine loop
        let affine = match input {
            ForceInput::Measured(f) => {
                self.f.copy_from_slice(f);
                None
            }
            ForceInput::Affine { a, b } => {
                self.f.iter_mut().for_each(|x| *x = 0.0);
                Some((a, b))
            }
        };
        match self.cfg.law {
            ControlLaw::Adaptive | ControlLaw::Fixed => {
                // the estimate model: Θ̂ written into its inertias in place
                for (i, body) in self.est.bodies.iter_mut().enumerate() {
                    body.inertia = Inertia::from_parameters(&theta_hat[PARAMS_PER_BODY * i..PARAMS_PER_BODY * (i + 1)]);
                }
                fk_unchecked(model, data, q);
                self.reference_joint(cs, des);
                // J_cᵀ Ȳ_c Θ̂ = Y Θ̂ = M̂ q̈_r + Ĉ q̇_r + Ĝ (the reference RNEA of the estimate model)
                rnea_reference_after_fk(&self.est, data, qd, &self.qd_r, &self.qdd_r, true, &mut self.tau);
                // + J_cᵀ (−K X_s + Ē_f (f_d − s k_f e_F))
                for i in 0..n {
                    self.force_c[i] = -self.cfg.k_diag[i] * self.x_s[i];
                }
                for j in 0..m {
                    self.force_c[j] += des.f_d[j] - s * self.cfg.kf * e_int[j];
                }
                add_torque_from(cs, &self.force_c, &mut self.tau);
                if let Some((a, b)) = affine {
                    // B_q = −s k_F M̂ (J_c⁻¹)[:, :m]
                    mass_matrix_after_fk(&self.est, data, &mut self.m_hat);
                    let jci = cs.j_c_inv();
                    for j in 0..m {
                        for i in 0..n {
                            let mut acc = 0.0;
                            for k in 0..n {
                                acc += self.m_hat[(i, k)] * jci[(k, j)];
                            }
                            self.b_q[(i, j)] = -s * k_fi * acc;
                        }
                    }
                    self.close_loop(a, b)?;
                    // q̈_r at the solved force: Ẍ_r gains Ē_f (−s k_F f)
                    for i in 0..n {
                        let mut acc = 0.0;
                        for j in 0..m {
                            acc += jci[(i, j)] * self.f[j];
                        }
                        self.qdd_r[i] -= s * k_fi * acc;
                    }
                    for j in 0..m {
                        self.xdd_r[j] -= s * k_fi * self.f[j];
                    }
                }
                if self.cfg.law == ControlLaw::Adaptive {
                    regressor_after_fk(model, data, qd, &self.qd_r, &self.qdd_r, &mut self.y);
                }
                self.adaptation(cs, theta_hat);
            }
            ControlLaw::HybridPd(g) => {
                for i in 0..n - m {
                    self.force_c[m + i] = -g.kp_motion * self.e_p[i] - g.kd_motion * self.ep_dot[i];
                }
                for j in 0..m {
                    self.force_c[j] = des.f_d[j] - g.kp_force * (self.f[j] - des.f_d[j]) - g.ki_force * e_int[j];
                }
                torque_from(cs, &self.force_c, &mut self.tau);
                if let Some((a, b)) = affine {
                    let jc = cs.j_c();
                    for j in 0..m {
                        for i in 0..n {
                            self.b_q[(i, j)] = -g.kp_force * jc[(j, i)];
                        }
                    }
                    self.close_loop(a, b)?;
                }
                self.theta_dot.iter_mut().for_each(|x| *x = 0.0);
                self.sigma = 0.0;
            }
        }
        if let Some(tmax) = self.cfg.tau_max {
            let mut hit = false;
            for t in self.tau.iter_mut() {
                let c = t.clamp(-tmax, tmax);
                hit |= c != *t;
                *t = c;
            }
            // the force the saturated torque really produces (rigid loop)
            if let (true, Some((a, b))) = (hit, affine) {
                for j in 0..m {
                    let mut acc = b[j];
                    for k in 0..n {
                        acc += a[(j, k)] * self.tau[k];
                    }
                    self.f[j] = acc;
                }
            }
        }
        for j in 0..m {
            self.e_f[j] = self.f[j] - des.f_d[j];
        }
        Ok(())
    }

    /// Ẍ_r's force rows from self.f, then q̇_r = J_c⁻¹ Ẋ_r and
    /// q̈_r = J_c⁻¹ (Ẍ_r − J̇_c q̇_r).
    fn reference_joint(&mut self, cs: &ConstraintSpace, des: &Desired<'_>) {
        let (n, m) = (self.n, self.m);
        let s = self.sign();
        for j in 0..m {
            self.xdd_r[j] = -s * self.cfg.k_force_int * (self.f[j] - des.f_d[j]);
        }
        let jci = cs.j_c_inv();
        let jcd = cs.j_c_dot();
        for i in 0..n {
            let mut acc = 0.0;
            for k in 0..n {
                acc += jci[(i, k)] * self.xd_r[k];
            }
            self.qd_r[i] = acc;
        }
        for i in 0..n {
            let mut acc = self.xdd_r[i];
            for k in 0..n {
                acc -= jcd[(i, k)] * self.qd_r[k];
            }
            self.tmp[i] = acc;
        }
        for i in 0..n {
            let mut acc = 0.0;
            for k in 0..n {
                acc += jci[(i, k)] * self.tmp[k];
            }
            self.qdd_r[i] = acc;
        }
    }

    /// With T = T₀ + B_q f (self.tau = T₀): (I − A B_q) f = A T₀ + b; then T.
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
        solve_small(&mut self.loop_mat, &mut self.loop_rhs)?;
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

    /// dΘ̂/dt = −U⁻¹ (Ȳ_cᵀ X_s + σ Θ̂) (33)(34), zero for the fixed law.
    fn adaptation(&mut self, cs: &ConstraintSpace, theta_hat: &[f64]) {
        if self.cfg.law != ControlLaw::Adaptive {
            self.theta_dot.iter_mut().for_each(|x| *x = 0.0);
            self.sigma = 0.0;
            return;
        }
        let norm = theta_hat.iter().map(|x| x * x).sum::<f64>().sqrt();
        self.sigma = if norm <= self.cfg.theta_bound {
            0.0
        } else {
            self.cfg.sigma0
        };
        // Ȳ_cᵀ X_s = Yᵀ J_c⁻¹ X_s (Ȳ_c = J_c⁻ᵀ Y)
        let jci = cs.j_c_inv();
        for i in 0..self.n {
            let mut acc = 0.0;
            for k in 0..self.n {
                acc += jci[(i, k)] * self.x_s[k];
            }
            self.tmp[i] = acc;
        }
        let n = self.n;
        let (y, tmp, u_inv, sigma) = (&self.y, &self.tmp, &self.u_inv, self.sigma);
        let rate = |c: usize| {
            let col = &y.as_slice()[c * n..(c + 1) * n];
            let mut acc = sigma * theta_hat[c];
            for i in 0..n {
                acc += col[i] * tmp[i];
            }
            -u_inv[c] * acc
        };
        match &self.cfg.base {
            None => {
                for c in 0..self.theta_dot.len() {
                    self.theta_dot[c] = rate(c);
                }
            }
            // dβ̂/dt = −U_b⁻¹ (Ȳ_c,bᵀ X_s + σ β̂) on the independent entries; the dependent ones stay 0
            Some(b) => {
                self.theta_dot.iter_mut().for_each(|x| *x = 0.0);
                for &c in &b.independent {
                    self.theta_dot[c] = rate(c);
                }
            }
        }
    }

    /// Limits |T − T_prev| ≤ tau_rate_max · period, then re-saturates.
    pub fn limit_rate(&mut self, tau_prev: &[f64], period: f64) {
        if let Some(r) = self.cfg.tau_rate_max {
            let d = r * period;
            for (t, p) in self.tau.iter_mut().zip(tau_prev) {
                *t = t.clamp(p - d, p + d);
            }
        }
        if let Some(tmax) = self.cfg.tau_max {
            for t in self.tau.iter_mut() {
                *t = t.clamp(-tmax, tmax);
            }
        }
    }

    /// V = ½ X_sᵀ M_c X_s + ½ k_F ‖e_F‖² + ½ Θ̃ᵀ U Θ̃ with the TRUE M_c (from
    /// the plant's constraint space) and Θ̃ = Θ̂ − Θ, and the predicted
    /// V̇ = −X_sᵀ K X_s − k_F k_f ‖e_F‖² − σ Θ̃ᵀ Θ̂, at the last compute.
    /// With [`ControllerConfig::base`], Θ̃ is replaced by β̃ = β̂ − K Θ
    /// (β̂ = the independent entries of the embedded Θ̂) and U by U_b.
    pub fn lyapunov(
        &self,
        m_c_true: &DMatrix<f64>,
        theta_hat: &[f64],
        theta_true: &[f64],
        e_int: &[f64],
    ) -> (f64, f64) {
        let n = self.n;
        let mut kin = 0.0;
        let mut diss = 0.0;
        for i in 0..n {
            let mut acc = 0.0;
            for k in 0..n {
                acc += m_c_true[(i, k)] * self.x_s[k];
            }
            kin += self.x_s[i] * acc;
            diss += self.cfg.k_diag[i] * self.x_s[i] * self.x_s[i];
        }
        let ef2: f64 = e_int.iter().map(|x| x * x).sum();
        let (mut par, mut sig) = (0.0, 0.0);
        match &self.cfg.base {
            None => {
                for c in 0..theta_hat.len() {
                    let d = theta_hat[c] - theta_true[c];
                    par += self.cfg.u_diag[c] * d * d;
                    sig += d * theta_hat[c];
                }
            }
            Some(b) => {
                for (j, &c) in b.independent.iter().enumerate() {
                    let beta_true: f64 = (0..theta_true.len()).map(|l| b.k[(j, l)] * theta_true[l]).sum();
                    let d = theta_hat[c] - beta_true;
                    par += self.cfg.u_diag[c] * d * d;
                    sig += d * theta_hat[c];
                }
            }
        }
        let v = 0.5 * kin + 0.5 * self.cfg.k_force_int * ef2 + 0.5 * par;
        let vdot = -diss - self.cfg.k_force_int * self.cfg.kf * ef2 - self.sigma * sig;
        (v, vdot)
    }

    /// Joint torques T of the last compute.
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }
    /// The force f used (measured, or solved from the loop).
    pub fn force(&self) -> &[f64] {
        &self.f
    }
    /// e_f = f − f_d (the rate of e_F).
    pub fn e_f(&self) -> &[f64] {
        &self.e_f
    }
    /// e_p = x_p − x_pd.
    pub fn e_p(&self) -> &[f64] {
        &self.e_p
    }
    /// X_s = Ẋ_c − Ẋ_r.
    pub fn x_s(&self) -> &[f64] {
        &self.x_s
    }
    /// dΘ̂/dt.
    pub fn theta_dot(&self) -> &[f64] {
        &self.theta_dot
    }
    /// σ of (34) at the last compute.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
}

/// T += J_cᵀ F.
fn add_torque_from(cs: &ConstraintSpace, f: &[f64], tau: &mut [f64]) {
    let jc = cs.j_c();
    let n = tau.len();
    for c in 0..n {
        let mut s = 0.0;
        for r in 0..n {
            s += jc[(r, c)] * f[r];
        }
        tau[c] += s;
    }
}

/// T = J_cᵀ F.
fn torque_from(cs: &ConstraintSpace, f: &[f64], tau: &mut [f64]) {
    let jc = cs.j_c();
    let n = tau.len();
    for c in 0..n {
        let mut s = 0.0;
        for r in 0..n {
            s += jc[(r, c)] * f[r];
        }
        tau[c] = s;
    }
}

/// Gaussian elimination with partial pivoting for the small m×m loop system.
fn solve_small(a: &mut DMatrix<f64>, x: &mut [f64]) -> Result<()> {
    let m = x.len();
    for c in 0..m {
        let mut p = c;
        for r in c + 1..m {
            if a[(r, c)].abs() > a[(p, c)].abs() {
                p = r;
            }
        }
        if !(a[(p, c)].abs() > 1e-300) {
            return Err(Error::Singular {
                what: "force loop I − A B".into(),
                detail: format!("zero pivot in column {c}"),
            });
        }
        if p != c {
            a.swap_rows(p, c);
            x.swap(p, c);
        }
        for r in c + 1..m {
            let l = a[(r, c)] / a[(c, c)];
            for k in c..m {
                a[(r, k)] -= l * a[(c, k)];
            }
            x[r] -= l * x[c];
        }
    }
    for c in (0..m).rev() {
        let mut s = x[c];
        for k in c + 1..m {
            s -= a[(c, k)] * x[k];
        }
        x[c] = s / a[(c, c)];
    }
    Ok(())
}
