//! Inverse kinematics in constraint coordinates: find q with X_c(q) = target,
//! e.g. x_f = 0 (on the surface) at a chosen tangential position x_p. Used to
//! put start states on the surface (docs/design.md, "The plant").
//!
//! Levenberg–Marquardt on r(q) = X_c(q) − target with the Jacobian J_c:
//! (J_cᵀ J_c + λ μ I) δ = −J_cᵀ r, μ = tr(J_cᵀ J_c)/n, a step is kept only if
//! it lowers ‖r‖ (then λ ← λ/3, otherwise λ ← 4λ and retry). Small λ is
//! Newton's method, so convergence is quadratic near a regular solution.
//! Differences of angle coordinates ([`Surface::is_angle`]) are wrapped to
//! (−π, π].
//!
//! Only the k controlled coordinates are targets (a selection leaves the free
//! ones to fall where they may). For a redundant arm (n > k) the step is the
//! same damped least-squares step in its k × k form, δ = −J_cᵀ (J_c J_cᵀ + λμ I)⁻¹ r,
//! which moves the joints the least (no null-space motion is added).

use std::sync::Arc;

use nalgebra::DMatrix;

use super::space::ConstraintSpace;
use super::surface::Surface;
use crate::data::Data;
use crate::error::{check_vector, Error, Result};
use crate::linalg::{lu_in_place, lu_solve};
use crate::model::Model;

/// Options of [`solve_ik`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkOptions {
    /// Maximum number of Levenberg–Marquardt iterations (accepted or rejected steps).
    pub max_iter: usize,
    /// Convergence when ‖X_c(q) − target‖₂ ≤ tol (angle differences wrapped).
    pub tol: f64,
    /// Initial relative damping λ.
    pub damping: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iter: 200,
            tol: 1e-12,
            damping: 1e-6,
        }
    }
}

/// The result of a converged [`solve_ik`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// Joint positions with X_c(q) = target.
    pub q: Vec<f64>,
    /// Iterations used.
    pub iterations: usize,
    /// Final ‖X_c(q) − target‖₂.
    pub residual: f64,
}

/// Wraps an angle difference to (−π, π]. A difference already in the range
/// (the case at every control step) is returned as it is, without the
/// rounding of a round trip through x + π (and without the `fmod`).
pub fn wrap_angle(x: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if x > -PI && x <= PI {
        return x;
    }
    let y = (x + PI).rem_euclid(TAU) - PI;
    if y <= -PI {
        y + TAU
    } else {
        y
    }
}

const LAMBDA_MAX: f64 = 1e12;

/// Solves X_c(q) = `target` from the guess `q0`. Errors: the evaluation
/// errors of [`ConstraintSpace::update_kinematics`] at `q0`, and
/// [`Error::NoConvergence`] with the final residual when the target is
/// unreachable or the iteration stalls.
pub fn solve_ik(
    model: &Model,
    surface: Arc<dyn Surface>,
    target: &[f64],
    q0: &[f64],
    opts: IkOptions,
) -> Result<IkSolution> {
    let mut cs = ConstraintSpace::new(model, surface)?;
    let mut data = Data::new(model);
    cs.solve_ik(model, &mut data, target, q0, opts)
}

/// Puts the end-effector on the surface: solves x_f = 0 while keeping the
/// tangential coordinates x_p of the guess `q0` (a non-redundant arm, every
/// coordinate controlled; see [`ConstraintSpace::project`] otherwise).
pub fn project_onto_surface(
    model: &Model,
    surface: Arc<dyn Surface>,
    q0: &[f64],
    opts: IkOptions,
) -> Result<IkSolution> {
    let mut cs = ConstraintSpace::new(model, surface)?;
    let mut data = Data::new(model);
    cs.project(model, &mut data, q0, opts)
}

impl ConstraintSpace {
    /// [`project_onto_surface`] with this workspace's selection: x_f = 0, the
    /// other controlled coordinates kept at their values at `q0`.
    pub fn project(&mut self, model: &Model, data: &mut Data, q0: &[f64], opts: IkOptions) -> Result<IkSolution> {
        self.ik_eval(model, data, q0)?;
        let mut target = self.x_c().to_vec();
        target[..self.m()].iter_mut().for_each(|x| *x = 0.0);
        self.solve_ik(model, data, &target, q0, opts)
    }

    /// [`solve_ik`] reusing this workspace: `target` holds the k controlled
    /// coordinates. Afterwards the workspace holds the kinematics at the
    /// returned q when n = k (the controlled coordinates and rows only when
    /// n > k: update before reading anything else), undefined on error.
    pub fn solve_ik(
        &mut self,
        model: &Model,
        data: &mut Data,
        target: &[f64],
        q0: &[f64],
        opts: IkOptions,
    ) -> Result<IkSolution> {
        let (n, k) = (self.n(), self.k());
        if k < n {
            return self.solve_ik_wide(model, data, target, q0, opts);
        }
        check_vector("target", target, n)?;
        check_vector("q0", q0, n)?;
        if !(opts.tol > 0.0) || !(opts.damping >= 0.0) || opts.max_iter == 0 {
            return Err(Error::Invalid(format!(
                "IK options need tol > 0, damping >= 0, max_iter > 0 (got {opts:?})"
            )));
        }
        let surface = self.surface().clone();
        let residual = |cs: &ConstraintSpace, e: &mut [f64]| -> f64 {
            for i in 0..n {
                let d = cs.x_c()[i] - target[i];
                e[i] = if cs.row_is_angle(i) { wrap_angle(d) } else { d };
            }
            e.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let mut q = q0.to_vec();
        let mut q_try = vec![0.0; n];
        let mut e = vec![0.0; n];
        let mut e_try = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut jac = DMatrix::zeros(n, n);
        let mut a = DMatrix::zeros(n, n);
        let mut piv = vec![0; n];

        self.update_kinematics(model, data, &q)?;
        jac.copy_from(self.j_c());
        let mut r = residual(self, &mut e);
        let mut lambda = opts.damping;
        let mut it = 0;
        while it < opts.max_iter {
            if r <= opts.tol {
                break;
            }
            it += 1;
            // (JᵀJ + λ μ I) δ = −Jᵀ e
            a.gemm_tr(1.0, &jac, &jac, 0.0);
            let mu = (0..n).map(|i| a[(i, i)]).sum::<f64>() / n as f64;
            for i in 0..n {
                a[(i, i)] += lambda * mu.max(f64::MIN_POSITIVE);
                let mut s = 0.0;
                for k in 0..n {
                    s -= jac[(k, i)] * e[k];
                }
                step[i] = s;
            }
            let solved = lu_in_place(&mut a, &mut piv).is_ok();
            if solved {
                lu_solve(&a, &piv, &mut step);
            }
            let mut accepted = false;
            if solved && step.iter().all(|v| v.is_finite()) {
                for i in 0..n {
                    q_try[i] = q[i] + step[i];
                }
                if self.update_kinematics(model, data, &q_try).is_ok() {
                    let r_try = residual(self, &mut e_try);
                    if r_try < r {
                        accepted = true;
                        q.copy_from_slice(&q_try);
                        e.copy_from_slice(&e_try);
                        jac.copy_from(self.j_c());
                        r = r_try;
                        lambda = (lambda / 3.0).max(1e-15);
                    }
                }
            }
            if !accepted && rejected(&mut lambda, &step, &q, solved) {
                break;
            }
        }
        // leave the workspace at the final q
        self.update_kinematics(model, data, &q)?;
        let r = residual(self, &mut e);
        self.ik_result(surface.name(), q, it, r, target, opts)
    }

    /// Levenberg–Marquardt for k < n controlled coordinates (see the module docs).
    fn solve_ik_wide(
        &mut self,
        model: &Model,
        data: &mut Data,
        target: &[f64],
        q0: &[f64],
        opts: IkOptions,
    ) -> Result<IkSolution> {
        let (n, k) = (self.n(), self.k());
        check_vector("target", target, k)?;
        check_vector("q0", q0, n)?;
        if !(opts.tol > 0.0) || !(opts.damping >= 0.0) || opts.max_iter == 0 {
            return Err(Error::Invalid(format!(
                "IK options need tol > 0, damping >= 0, max_iter > 0 (got {opts:?})"
            )));
        }
        let residual = |cs: &ConstraintSpace, e: &mut [f64]| -> f64 {
            for i in 0..k {
                let d = cs.x_c()[i] - target[i];
                e[i] = if cs.row_is_angle(i) { wrap_angle(d) } else { d };
            }
            e.iter().map(|v| v * v).sum::<f64>().sqrt()
        };
        let mut q = q0.to_vec();
        let mut q_try = vec![0.0; n];
        let (mut e, mut e_try) = (vec![0.0; k], vec![0.0; k]);
        let mut step = vec![0.0; n];
        self.ik_eval(model, data, &q)?;
        let mut jac = self.j_c().rows(0, k).clone_owned();
        let mut r = residual(self, &mut e);
        let mut lambda = opts.damping;
        let mut it = 0;
        while it < opts.max_iter {
            if r <= opts.tol {
                break;
            }
            it += 1;
            let solved = ConstraintSpace::ik_step_wide(&jac, &e, lambda, &mut step);
            let mut accepted = false;
            if solved && step.iter().all(|v| v.is_finite()) {
                for i in 0..n {
                    q_try[i] = q[i] + step[i];
                }
                if self.ik_eval(model, data, &q_try).is_ok() {
                    let r_try = residual(self, &mut e_try);
                    if r_try < r {
                        accepted = true;
                        q.copy_from_slice(&q_try);
                        e.copy_from_slice(&e_try);
                        jac.copy_from(&self.j_c().rows(0, k));
                        r = r_try;
                        lambda = (lambda / 3.0).max(1e-15);
                    }
                }
            }
            if !accepted && rejected(&mut lambda, &step, &q, solved) {
                break;
            }
        }
        self.ik_eval(model, data, &q)?;
        let r = residual(self, &mut e);
        let name = self.surface().name().to_string();
        self.ik_result(&name, q, it, r, target, opts)
    }

    fn ik_result(
        &self,
        surface: &str,
        q: Vec<f64>,
        it: usize,
        r: f64,
        target: &[f64],
        opts: IkOptions,
    ) -> Result<IkSolution> {
        if r <= opts.tol {
            Ok(IkSolution {
                q,
                iterations: it,
                residual: r,
            })
        } else {
            Err(Error::NoConvergence(format!(
                "inverse kinematics on surface '{surface}' stopped after {it} iterations with \
                 |X_c - target| = {r:.3e} > tol {:.1e} (target unreachable or poor initial guess); \
                 X_c = {:?}, target = {target:?}",
                opts.tol,
                self.x_c()
            )))
        }
    }
}

/// The damping after a rejected Levenberg–Marquardt step: λ grows (from 1e-9
/// when it was 0); `true` when the iteration should stop — λ beyond
/// [`LAMBDA_MAX`], or a solved step too small to move q.
fn rejected(lambda: &mut f64, step: &[f64], q: &[f64], solved: bool) -> bool {
    *lambda = if *lambda > 0.0 { *lambda * 4.0 } else { 1e-9 };
    let tiny = norm(step) <= 1e-15 * (1.0 + norm(q));
    *lambda > LAMBDA_MAX || (solved && tiny)
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::wrap_angle;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn wrap_angle_keeps_angles_in_range_exactly_and_wraps_the_others() {
        for x in [0.0, 1e-300, -1e-20, 1.0, -3.0, PI, -PI + 1e-15, 3.14159] {
            assert_eq!(wrap_angle(x).to_bits(), x.to_bits(), "{x}");
        }
        // −π is outside (−π, π]: it maps to π
        assert_eq!(wrap_angle(-PI), PI);
        for (x, want) in [
            (TAU + 0.5, 0.5),
            (-TAU - 0.5, -0.5),
            (3.0 * PI, PI),
            (7.0, 7.0 - TAU),
            (-4.0, TAU - 4.0),
        ] {
            let y = wrap_angle(x);
            assert!(y > -PI && y <= PI && (y - want).abs() < 1e-14, "{x}: {y} vs {want}");
        }
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
    }
}
