//! The plant: the manipulator with its TRUE parameters Θ in contact with the
//! environment, rigid (the DAE (19)) or soft ((17)). Its configuration is the
//! `[plant]` table of a scenario ([`PlantConfig`]).
//!
//! # Rigid contact, (19) at acceleration level
//!
//! M q̈ + C q̇ + G + J_Ωᵀ f = T with x_f(q) = 0. Differentiating twice,
//! ẍ_f = J_Ω q̈ + J̇_Ω q̇, and instead of ẍ_f = 0 the constraint is imposed
//! with Baumgarte stabilisation
//!
//! ```text
//! ẍ_f = −2α ẋ_f − β² x_f        (α, β > 0; α = β is critically damped)
//! ```
//!
//! so that drift of x_f, ẋ_f (rounding, integration error) decays like
//! e^{−βt} instead of growing. With h = C q̇ + G and q̈ = M⁻¹(T − h − J_Ωᵀ f):
//!
//! ```text
//! J_Ω M⁻¹(T − h) − (J_Ω M⁻¹ J_Ωᵀ) f + J̇_Ω q̇ = −2α ẋ_f − β² x_f
//! ⇒ (J_Ω M⁻¹ J_Ωᵀ) f = J_Ω M⁻¹ (T − h) + J̇_Ω q̇ + 2α ẋ_f + β² x_f
//! ```
//!
//! J_Ω = J_f J_a is the first m rows of J_c, J̇_Ω q̇ the first m rows of
//! J̇_c q̇; f > 0 means the arm presses (x_f is positive into the
//! environment, so a pressing arm would penetrate without f). The solve is
//! the Schur complement S = J_Ω M⁻¹ J_Ωᵀ (m×m, SPD) with a Cholesky factor of
//! M. It is exposed as the affine map **f = A T + b** with
//! A = S⁻¹ (M⁻¹ J_Ωᵀ)ᵀ and b = S⁻¹(−J_Ω M⁻¹ h + J̇_Ω q̇ + 2α ẋ_f + β² x_f),
//! which the continuous controller needs to close its algebraic loop exactly.
//!
//! # Unilateral rigid contact (optional)
//!
//! The contact mode is decided once per integration step (held over the RK4
//! stages, see [`crate::sim`]): a closed contact opens when the solved force
//! has a negative component (the surface would have to pull); the arm then
//! flies freely with f = 0. An open contact closes when every x_f ≥ 0
//! (it reached the surface); at closing, a **plastic impact** removes the
//! normal velocity: q̇⁺ = q̇ − M⁻¹J_Ωᵀ S⁻¹ J_Ω q̇ (the mass-weighted
//! projection, so J_Ω q̇⁺ = 0, no bounce); the small penetration left is
//! pulled back by the Baumgarte term.
//!
//! # Soft contact (17)
//!
//! f = k_s · max(0, x_f) + d · ẋ_f while x_f > 0, clamped at f ≥ 0 (a damper
//! cannot pull), and f = 0 (free flight) otherwise. Here f does not depend on
//! T: A = 0, b = f(q, q̇).

use nalgebra::DMatrix;

use crate::constraint::ConstraintSpace;
use crate::dynamics::factor_mass_matrix;
use crate::error::{check_config_number, config_error, Error, Result};
use crate::linalg::{cholesky_in_place, cholesky_solve_in_place};
use serde::{Deserialize, Serialize};

/// `plant.contact`: the kind of environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactKind {
    /// A rigid surface: the DAE (19) with Baumgarte stabilisation.
    #[default]
    Rigid,
    /// A soft surface (17): f = k_s max(0, x_f) + d ẋ_f.
    Soft,
}

/// `[plant]`: the environment the arm touches.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    pub contact: ContactKind,
    /// k_s of a soft contact (N/m).
    pub stiffness: f64,
    /// d of a soft contact (N·s/m).
    pub damping: f64,
    /// A rigid contact that may open (f ≥ 0) instead of a bilateral one.
    pub unilateral: bool,
    /// Baumgarte gains (α, β) of a rigid contact: ẍ_f = −2α ẋ_f − β² x_f.
    pub baumgarte: [f64; 2],
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            contact: ContactKind::Rigid,
            stiffness: 1e4,
            damping: 0.0,
            unilateral: false,
            baumgarte: [10.0, 10.0],
        }
    }
}

impl PlantConfig {
    /// Checks the fields.
    pub fn validate(&self) -> Result<()> {
        check_config_number("plant.stiffness", self.stiffness, true)?;
        check_config_number("plant.damping", self.damping, false)?;
        check_config_number("plant.baumgarte[0]", self.baumgarte[0], false)?;
        check_config_number("plant.baumgarte[1]", self.baumgarte[1], false)?;
        if self.unilateral && self.contact == ContactKind::Soft {
            return Err(config_error(
                "plant.unilateral",
                "only for plant.contact = \"rigid\" (a soft contact is unilateral by nature)",
            ));
        }
        Ok(())
    }

    /// The model the [`Plant`] uses.
    pub fn model(&self) -> ContactModel {
        match self.contact {
            ContactKind::Rigid => ContactModel::Rigid {
                alpha: self.baumgarte[0],
                beta: self.baumgarte[1],
                unilateral: self.unilateral,
            },
            ContactKind::Soft => ContactModel::Soft {
                stiffness: self.stiffness,
                damping: self.damping,
            },
        }
    }

    /// Whether the contact can open (soft, or rigid unilateral).
    pub fn can_open(&self) -> bool {
        self.contact == ContactKind::Soft || self.unilateral
    }
}

/// The environment model of a [`Plant`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactModel {
    /// Rigid surface: the DAE (19) with Baumgarte gains (α, β).
    Rigid {
        alpha: f64,
        beta: f64,
        /// Allow the contact to open (f ≥ 0) instead of a bilateral constraint.
        unilateral: bool,
    },
    /// Soft surface (17): f = k_s max(0, x_f) + d ẋ_f, clamped ≥ 0.
    Soft { stiffness: f64, damping: f64 },
}

impl ContactModel {
    /// Whether this is a rigid model.
    pub fn is_rigid(&self) -> bool {
        matches!(self, ContactModel::Rigid { .. })
    }
}

/// The plant workspace: everything for the force and acceleration at one
/// state, allocated in [`Plant::new`]; the per-step calls do not allocate.
#[derive(Clone, Debug)]
pub struct Plant {
    contact: ContactModel,
    n: usize,
    m: usize,
    in_contact: bool,
    /// Cholesky factor of M (lower triangle).
    chol: DMatrix<f64>,
    /// h = C q̇ + G.
    h: Vec<f64>,
    /// W = M⁻¹ J_Ωᵀ (n×m).
    w: DMatrix<f64>,
    /// S = J_Ω M⁻¹ J_Ωᵀ, then its Cholesky factor (m×m).
    s: DMatrix<f64>,
    /// f = A T + b.
    a: DMatrix<f64>,
    b: Vec<f64>,
    tmp_m: Vec<f64>,
}

impl Plant {
    /// Workspace for an n-joint arm on a surface with m normal coordinates.
    pub fn new(n: usize, m: usize, cfg: &PlantConfig) -> Result<Plant> {
        cfg.validate()?;
        Ok(Plant {
            contact: cfg.model(),
            n,
            m,
            in_contact: true,
            chol: DMatrix::zeros(n, n),
            h: vec![0.0; n],
            w: DMatrix::zeros(n, m),
            s: DMatrix::zeros(m, m),
            a: DMatrix::zeros(m, n),
            b: vec![0.0; m],
            tmp_m: vec![0.0; m],
        })
    }

    /// The environment model.
    pub fn contact(&self) -> ContactModel {
        self.contact
    }

    /// Whether the contact is closed (rigid) / penetrating (soft) at the last
    /// [`Plant::update`].
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Marks the contact closed; call [`Plant::update`] again to form the map.
    pub fn close(&mut self) {
        self.in_contact = true;
    }

    /// Opens a rigid contact: free flight, f = 0 (the map becomes zero).
    pub fn open(&mut self) {
        self.in_contact = false;
        self.a.fill(0.0);
        self.b.fill(0.0);
    }

    /// At the state of the last `cs.update_plant(model_true, data, q, qd)` (or `update`):
    /// factorises M, forms h = C q̇ + G and the affine force map f = A T + b
    /// (zero map when the contact is open). For the soft model this also
    /// decides `in_contact` (x_f > 0). Allocation-free.
    pub fn update(&mut self, cs: &ConstraintSpace, qd: &[f64]) -> Result<()> {
        self.schur_complement(cs)?;
        let x_f = &cs.x_c()[..self.m];
        let xd_f = &cs.x_c_dot()[..self.m];
        match self.contact {
            ContactModel::Rigid { alpha, beta, .. } => self.rigid_map(cs, qd, alpha, beta, self.m == 1)?,
            ContactModel::Soft { stiffness, damping } => {
                self.a.fill(0.0);
                let mut any = false;
                for j in 0..self.m {
                    self.b[j] = if x_f[j] > 0.0 {
                        any = true;
                        (stiffness * x_f[j] + damping * xd_f[j]).max(0.0)
                    } else {
                        0.0
                    };
                }
                self.in_contact = any;
            }
        }
        Ok(())
    }

    /// The factor of M, h, W = M⁻¹ J_Ωᵀ and S = J_Ω W (needed for rigid
    /// contact and for impacts) at the state of `cs`.
    fn schur_complement(&mut self, cs: &ConstraintSpace) -> Result<()> {
        let (n, m) = (self.n, self.m);
        // the constraint space factorised M for M_c already (the same
        // factorisation, so the same factor); otherwise factorise it here
        // (n × n both: plain slice copies, one memcpy each)
        match cs.joint_mass_cholesky() {
            Some(l) => self.chol.as_mut_slice().copy_from_slice(l.as_slice()),
            None => {
                self.chol
                    .as_mut_slice()
                    .copy_from_slice(cs.joint_mass_matrix().as_slice());
                factor_mass_matrix(&mut self.chol)?;
            }
        }
        self.h.copy_from_slice(cs.joint_bias());
        let jc = cs.j_c();
        // J_Ω[j, k] = jc[k * rows + j] (column-major); column j of W
        // (contiguous) is solved in place
        let (rows, jc) = (jc.nrows(), jc.as_slice());
        for (j, col) in self.w.as_mut_slice().chunks_exact_mut(n).enumerate() {
            for (c, jck) in col.iter_mut().zip(jc[j..].iter().step_by(rows)) {
                *c = *jck;
            }
            cholesky_solve_in_place(&self.chol, col);
        }
        for (c, wc) in self.w.as_slice().chunks_exact(n).enumerate() {
            for r in 0..m {
                let mut s = 0.0;
                for (jrk, wkc) in jc[r..].iter().step_by(rows).zip(wc) {
                    s += jrk * wkc;
                }
                self.s[(r, c)] = s;
            }
        }
        Ok(())
    }

    /// The rigid contact's map: S's Cholesky factor, then A = S⁻¹ Wᵀ and
    /// b = S⁻¹(−Wᵀ h + J̇_Ω q̇ + 2α ẋ_f + β² x_f). `scalar` (m = 1, one
    /// normal direction): S = [s] with factor [√s], and each S⁻¹ solve
    /// through [`cholesky_solve_in_place`] is x·(1/√s)·(1/√s); here that
    /// reciprocal is formed once for all n + 1 solves, with the same bits as
    /// the general loop (`scalar = false`), which dispatches every one.
    fn rigid_map(&mut self, cs: &ConstraintSpace, qd: &[f64], alpha: f64, beta: f64, scalar: bool) -> Result<()> {
        let (n, m) = (self.n, self.m);
        let singular = || Error::Singular {
            what: "contact Schur complement J_Ω M⁻¹ J_Ωᵀ".into(),
            detail: "not positive definite (J_Ω rank deficient)".into(),
        };
        let recip = if scalar {
            // cholesky_in_place's test and root for a 1×1 matrix
            let d = self.s[(0, 0)];
            if !(d > 0.0) || !d.is_finite() {
                return Err(singular());
            }
            self.s[(0, 0)] = d.sqrt();
            1.0 / self.s[(0, 0)]
        } else {
            cholesky_in_place(&mut self.s).map_err(|_| singular())?;
            0.0
        };
        if !self.in_contact {
            self.a.fill(0.0);
            self.b.fill(0.0);
            return Ok(());
        }
        // A[:, i] = S⁻¹ W[i, :]ᵀ: column i of A (contiguous) solved in place
        if scalar {
            for (a, w) in self.a.as_mut_slice().iter_mut().zip(self.w.as_slice()) {
                *a = w * recip * recip;
            }
        } else {
            for (i, col) in self.a.as_mut_slice().chunks_exact_mut(m).enumerate() {
                for (j, c) in col.iter_mut().enumerate() {
                    *c = self.w[(i, j)];
                }
                cholesky_solve_in_place(&self.s, col);
            }
        }
        let x_f = &cs.x_c()[..m];
        let xd_f = &cs.x_c_dot()[..m];
        let jcd = cs.j_c_dot();
        let (rows, jcd) = (jcd.nrows(), jcd.as_slice());
        for (j, wj) in self.w.as_slice().chunks_exact(n).enumerate() {
            let mut s = 2.0 * alpha * xd_f[j] + beta * beta * x_f[j];
            for ((jdk, qk), (wk, hk)) in jcd[j..].iter().step_by(rows).zip(qd).zip(wj.iter().zip(&self.h)) {
                s += jdk * qk - wk * hk;
            }
            self.b[j] = s;
        }
        if scalar {
            self.b[0] = self.b[0] * recip * recip;
        } else {
            cholesky_solve_in_place(&self.s, &mut self.b);
        }
        Ok(())
    }

    /// The affine map f = A T + b of the last update (A is m×n).
    pub fn force_map(&self) -> (&DMatrix<f64>, &[f64]) {
        (&self.a, &self.b)
    }

    /// Whether a closed unilateral rigid contact must open under the torque
    /// `tau` (the surface would have to pull: some f < 0); `f` receives the
    /// force. False for every other contact.
    pub fn opens_under(&self, tau: &[f64], f: &mut [f64]) -> bool {
        if !matches!(self.contact, ContactModel::Rigid { unilateral: true, .. }) || !self.in_contact {
            return false;
        }
        self.force(tau, f);
        f.iter().any(|x| *x < 0.0)
    }

    /// f = A T + b.
    pub fn force(&self, tau: &[f64], f: &mut [f64]) {
        for j in 0..self.m {
            let mut s = self.b[j];
            for k in 0..self.n {
                s += self.a[(j, k)] * tau[k];
            }
            f[j] = s;
        }
    }

    /// q̈ = M⁻¹ (T − h − J_Ωᵀ f) at the state of the last update.
    pub fn acceleration(&self, cs: &ConstraintSpace, tau: &[f64], f: &[f64], qdd: &mut [f64]) {
        let jc = cs.j_c();
        // column i of J_c holds J_Ω[.., i] in its first m entries
        for (((q, t), h), col) in qdd
            .iter_mut()
            .zip(tau)
            .zip(&self.h)
            .zip(jc.as_slice().chunks_exact(jc.nrows()))
        {
            let mut s = t - h;
            for (jji, fj) in col[..self.m].iter().zip(f) {
                s -= jji * fj;
            }
            *q = s;
        }
        cholesky_solve_in_place(&self.chol, qdd);
    }

    /// Plastic impact at closing: q̇ ← q̇ − M⁻¹J_Ωᵀ λ with the normal impulse
    /// λ = S⁻¹ J_Ω q̇ (the M-weighted projection onto the constraint's
    /// tangent space, so J_Ω q̇ = 0 after). Returns ‖λ‖ (N·s). Needs a rigid
    /// model and the factors of the last update at this state.
    pub fn impact(&mut self, cs: &ConstraintSpace, qd: &mut [f64]) -> f64 {
        let jc = cs.j_c();
        for j in 0..self.m {
            let mut s = 0.0;
            for k in 0..self.n {
                s += jc[(j, k)] * qd[k];
            }
            self.tmp_m[j] = s;
        }
        cholesky_solve_in_place(&self.s, &mut self.tmp_m);
        for i in 0..self.n {
            let mut s = 0.0;
            for j in 0..self.m {
                s += self.w[(i, j)] * self.tmp_m[j];
            }
            qd[i] -= s;
        }
        self.tmp_m.iter().map(|x| x * x).sum::<f64>().sqrt()
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::constraint::{Sphere, Surface};
    use crate::data::Data;
    use crate::kinematics::forward_kinematics;
    use crate::robots::puma560;

    /// The PUMA at q, pressed on a sphere through its end effector, moving
    /// with qd (so J̇_Ω q̇ and ẋ_f are not zero).
    fn puma_on_sphere(q: &[f64], qd: &[f64]) -> ConstraintSpace {
        let model = puma560();
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, q).unwrap();
        let e = data.ee.pos;
        let sphere: Arc<dyn Surface> =
            Arc::new(Sphere::new([e.x + 0.2, e.y - 0.1, e.z + 0.05], 0.15f64.hypot(0.2)).unwrap());
        let mut cs = ConstraintSpace::new(&model, sphere).unwrap();
        cs.update_plant(&model, &mut data, q, qd).unwrap();
        cs
    }

    /// One normal direction (m = 1): the scalar path (one reciprocal 1/√s
    /// for all n + 1 solves) is the general one (a 1×1 Cholesky factor and
    /// n + 1 dispatched solves) bit for bit, and both are the closed form
    /// A = Wᵀ/s, b = (−Wᵀh + J̇_Ω q̇ + 2α ẋ_f + β² x_f)/s to a few ε.
    #[test]
    fn scalar_schur_map_is_the_general_one_bitwise() {
        let cfg = PlantConfig {
            baumgarte: [7.0, 9.0],
            ..PlantConfig::default()
        };
        let (alpha, beta) = (7.0, 9.0);
        for (q, qd) in [
            ([0.3, -0.6, 0.4, 0.5, 0.8, -0.3], [0.1, -0.2, 0.3, 0.05, -0.4, 0.2]),
            ([-0.2, 0.4, -0.9, 1.1, -0.5, 0.7], [0.5, 0.3, -0.1, 0.2, 0.1, -0.6]),
        ] {
            let cs = puma_on_sphere(&q, &qd);
            assert_eq!(cs.j_c().nrows(), 6);
            let mut fast = Plant::new(6, 1, &cfg).unwrap();
            fast.update(&cs, &qd).unwrap();
            let mut general = Plant::new(6, 1, &cfg).unwrap();
            general.schur_complement(&cs).unwrap();
            general.rigid_map(&cs, &qd, alpha, beta, false).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(fast.a.as_slice()), bits(general.a.as_slice()));
            assert_eq!(bits(&fast.b), bits(&general.b));
            assert_eq!(bits(fast.s.as_slice()), bits(general.s.as_slice()));

            // the closed form on the plant's own W (the m = 1 arithmetic only:
            // W = M⁻¹J_Ωᵀ itself is the unchanged n × n solve)
            let (jc, jcd, w) = (cs.j_c(), cs.j_c_dot(), &fast.w);
            let s: f64 = (0..6).map(|k| jc[(0, k)] * w[(k, 0)]).sum();
            let eps = f64::EPSILON;
            for i in 0..6 {
                let want = w[(i, 0)] / s;
                assert!((fast.a[(0, i)] - want).abs() <= 4.0 * eps * want.abs(), "A[{i}]");
            }
            let terms = [2.0 * alpha * cs.x_c_dot()[0], beta * beta * cs.x_c()[0]]
                .into_iter()
                .chain((0..6).map(|k| jcd[(0, k)] * qd[k]))
                .chain((0..6).map(|k| -w[(k, 0)] * fast.h[k]));
            let (sum, abs) = terms.fold((0.0, 0.0), |(s, a), t| (s + t, a + t.abs()));
            assert!(
                (fast.b[0] - sum / s).abs() <= 32.0 * eps * abs / s,
                "b = {}, want {}",
                fast.b[0],
                sum / s
            );
        }
    }

    /// A rank-deficient J_Ω (zero normal row) is refused by the scalar path
    /// with the general path's error.
    #[test]
    fn scalar_schur_map_refuses_a_zero_schur_complement() {
        let cfg = PlantConfig::default();
        let cs = puma_on_sphere(&[0.3, -0.6, 0.4, 0.5, 0.8, -0.3], &[0.0; 6]);
        let mut errs = vec![];
        for scalar in [true, false] {
            let mut p = Plant::new(6, 1, &cfg).unwrap();
            p.schur_complement(&cs).unwrap();
            p.s[(0, 0)] = 0.0;
            errs.push(p.rigid_map(&cs, &[0.0; 6], 10.0, 10.0, scalar).unwrap_err().to_string());
            let mut p = Plant::new(6, 1, &cfg).unwrap();
            p.schur_complement(&cs).unwrap();
            p.s[(0, 0)] = f64::NAN;
            errs.push(p.rigid_map(&cs, &[0.0; 6], 10.0, 10.0, scalar).unwrap_err().to_string());
        }
        assert!(errs[0].contains("contact Schur complement"), "{}", errs[0]);
        assert_eq!(errs[0..2], errs[2..4]);
    }
}
