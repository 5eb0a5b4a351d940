//! One run, step by step: the start checks, a step (contact changes, the
//! control sample, four RK4 stages), a stage (plant + law), the record of a
//! logged row. See the module docs of [`crate::sim`].

use nalgebra::DMatrix;

use super::config::RK4_STABILITY;
use super::log::{ContactEventKind, RunStatus, SimLog, Status};
use super::trajectory::Trajectory;
use super::Simulation;
use crate::contact::ContactKind;
use crate::control::{estimate_model, sampled_loop_gain, ControlLaw, ForceInput, Mode, SampledLoop};
use crate::error::{check_vector, config_error, Error, Result};
use crate::linalg::det_in_place;

/// |x_f|, |ẋ_f| below this count as "on the surface" at the start.
const ON_SURFACE_TOL: f64 = 1e-6;

impl RunStatus {
    /// A status at step k, time t.
    pub fn at(status: Status, steps: usize, time: f64, message: Option<String>) -> RunStatus {
        RunStatus {
            status,
            steps,
            time,
            message,
        }
    }

    /// The status of a run stopped by an error at step k.
    pub fn from_error(e: &Error, steps: usize, time: f64) -> RunStatus {
        let status = match e {
            Error::Singular { .. } => Status::Singular,
            Error::NonFinite { .. } => Status::Diverged,
            _ => Status::Error,
        };
        RunStatus::at(
            status,
            steps,
            time,
            Some(format!("{e} (step {steps}, t = {time:.6} s)")),
        )
    }
}

impl Simulation {
    /// The checks and the initial state of a run; returns the number of samples.
    pub(super) fn start(&mut self, q0: &[f64], qd0: &[f64], traj: &Trajectory<'_>, log: &mut SimLog) -> Result<usize> {
        let (n, m) = (self.n, self.m);
        check_vector("q0", q0, n)?;
        check_vector("qd0", qd0, n)?;
        let k = self.k_ctrl;
        let samples = traj.samples(k, m)?;
        let r = self.cfg.controller.base.as_ref().map_or(0, |b| b.rank());
        if log.n != n || log.m != m || log.r != r || log.k != k || log.d != self.cs.dim() {
            return Err(Error::Invalid(format!(
                "log: made for n = {}, m = {}, k = {}, r = {}, used for n = {n}, m = {m}, k = {k}, r = {r}",
                log.n, log.m, log.k, log.r
            )));
        }
        let need = SimLog::samples_for(samples - 1, self.cfg.log_every);
        if log.capacity() < need {
            return Err(Error::Invalid(format!(
                "log: room for {} samples, the run needs {need} (use Simulation::make_log)",
                log.capacity()
            )));
        }
        self.warnings.clear();
        self.check_force_sign(traj);
        self.sensor.reset();
        self.plant.close();
        if self.cfg.null_space.reference.is_none() {
            // n − k ≥ 2: Z's reference is each run's start, as in the controller's reset
            self.cs.clear_null_space_reference();
        }
        self.update_state(q0, qd0)?;
        self.place_contact()?;
        self.check_soft_frequency()?;
        self.ctrl.reset(0.0, q0, qd0, Some(&self.theta_hat0), None)?;
        self.check_sampled_loop(q0)?;
        self.det_sign = 0.0;
        self.y.iter_mut().for_each(|x| *x = 0.0);
        let (q, qd, theta, _) = self.layout.split_mut(&mut self.y);
        q.copy_from_slice(q0);
        qd.copy_from_slice(qd0);
        if !theta.is_empty() {
            // Θ̂ or, log_det, its dual ∇ψ(Θ̂)
            self.ctrl.law().state_from_theta(self.ctrl.theta_hat(), theta)?;
            self.theta_stage.copy_from_slice(self.ctrl.theta_hat());
        }
        self.tau_hold.iter_mut().for_each(|x| *x = 0.0);
        if self.cfg.controller.mode == Mode::Sampled {
            self.hold_start_torque(q0, qd0, traj, samples)?;
        }
        self.tau_start.copy_from_slice(&self.tau_hold);
        for v in [&mut self.read.q_off, &mut self.read.qd_off, &mut self.read.f_off] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        log.clear();
        Ok(samples)
    }

    /// Sampled mode: the torque held at t0 is the controller's torque there,
    /// as on a robot whose driver hands over to the controller after reset
    /// (not zero, under which the first sample would see the arm's weight):
    /// the law at (q0, q̇0, Θ̂(0), e_F(0)) and the desired values at t0, with
    /// the force the plant gives under that torque (on a closed rigid
    /// contact the affine loop f = A T + b solved exactly, as in continuous
    /// mode; otherwise the force of the state). The controller's rate limit
    /// starts from it ([`crate::control::Controller::set_tau`]).
    fn hold_start_torque(&mut self, q0: &[f64], qd0: &[f64], traj: &Trajectory<'_>, samples: usize) -> Result<()> {
        self.des.fill(traj, samples, 0, false, self.cfg.dt);
        let des = self.des.view();
        let theta = self.ctrl.theta_hat().to_vec();
        let e_F = self.ctrl.e_F().to_vec();
        let closed_rigid = self.cfg.plant.contact == ContactKind::Rigid && self.plant.in_contact();
        self.plant.force(&self.tau_hold, &mut self.f_true);
        let (a, b) = self.plant.force_map();
        let input = if closed_rigid {
            ForceInput::Affine { a, b }
        } else {
            ForceInput::Measured(&self.f_true)
        };
        self.ctrl.evaluate_at(q0, qd0, &theta, &e_F, &des, input)?;
        self.tau_hold.copy_from_slice(self.ctrl.law().tau());
        self.ctrl.set_tau(&self.tau_hold)
    }

    /// A contact that cannot pull (soft, unilateral rigid) asked for a
    /// negative force: it will open there (a release); warns.
    fn check_force_sign(&mut self, traj: &Trajectory<'_>) {
        if !self.cfg.plant.can_open() {
            return;
        }
        if let Some((i, v)) = traj.f_d.iter().enumerate().find(|(_, v)| **v < 0.0) {
            let what = if self.cfg.plant.contact == ContactKind::Soft {
                "plant.contact = \"soft\""
            } else {
                "plant.unilateral = true"
            };
            self.warnings.push(format!(
                "f_d: row {} (t = {:.6} s), column {} is {v} < 0, but the contact cannot pull ({what}): it will open there",
                i / self.m,
                (i / self.m) as f64 * self.cfg.dt,
                i % self.m
            ));
        }
    }

    /// A rigid contact starts closed on the surface or, unilateral, open off
    /// it (x_f < 0: the approach).
    fn place_contact(&mut self) -> Result<()> {
        if self.cfg.plant.contact != ContactKind::Rigid {
            return Ok(());
        }
        let m = self.m;
        let x_f = &self.cs.x_c()[..m];
        let xf = x_f.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let xfd = self.cs.x_c_dot()[..m].iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if xf <= ON_SURFACE_TOL && xfd <= ON_SURFACE_TOL {
            return Ok(());
        }
        if self.cfg.plant.unilateral && x_f.iter().all(|x| *x < ON_SURFACE_TOL) && x_f.iter().any(|x| *x < 0.0) {
            self.plant.open();
            return Ok(());
        }
        let off = if self.cfg.plant.unilateral {
            " or, with plant.unilateral = true, off it (x_f < 0)"
        } else {
            ""
        };
        Err(Error::Invalid(format!(
            "q0, qd0: a rigid contact must start on the surface{off} (|x_f| = {xf:.3e} m, |dx_f/dt| = {xfd:.3e} m/s; \
             x_f > 0 is inside the surface); put the arm on it with the constraint space's inverse kinematics"
        )))
    }

    /// A soft contact's natural frequency must be resolved by RK4 at dt:
    /// the roots of s² + d μ s + k_s μ, μ = λ_max(J_Ω M⁻¹ J_Ωᵀ) at q0.
    fn check_soft_frequency(&self) -> Result<()> {
        if self.cfg.plant.contact != ContactKind::Soft {
            return Ok(());
        }
        let m = self.m;
        let Some(chol) = self.cs.joint_mass_matrix().clone().cholesky() else {
            return Err(Error::Singular {
                what: "mass matrix at q0".into(),
                detail: "not positive definite".into(),
            });
        };
        let j_om = self.cs.j_c().rows(0, m).into_owned();
        let s: DMatrix<f64> = &j_om * chol.solve(&j_om.transpose());
        let mu = s.symmetric_eigenvalues().iter().fold(0.0f64, |a, x| a.max(*x));
        let (k, d) = (self.cfg.plant.stiffness, self.cfg.plant.damping);
        let disc = (d * mu).powi(2) - 4.0 * k * mu;
        let lam = if disc >= 0.0 {
            0.5 * (d * mu + disc.sqrt())
        } else {
            (k * mu).sqrt()
        };
        let dt = self.cfg.dt;
        if lam * dt > RK4_STABILITY {
            return Err(config_error(
                "plant.stiffness",
                format!(
                    "{k} N/m (damping {d} N·s/m) against the effective mass 1/μ = {:.4} kg along the normal at q0 gives the contact \
                     a root of magnitude {lam:.4} 1/s; with dt = {dt} the product |λ|·dt = {:.3} exceeds RK4's stability limit \
                     {RK4_STABILITY}: use dt < {:.3e} or a softer contact",
                    1.0 / mu,
                    lam * dt,
                    RK4_STABILITY / lam
                ),
            ));
        }
        Ok(())
    }

    /// The sampled force loop on a rigid contact must be stable at the start
    /// (with the true plant and the start estimate; refused otherwise), and
    /// for the adaptive law it should stay stable as Θ̂ adapts: warns if it
    /// is not at Θ̂ = Θ, nor at Θ̂(0) scaled to `gains.theta_bound` (M̂ is
    /// linear in Θ̂). See [`crate::control::sampled_loop_gain`].
    fn check_sampled_loop(&mut self, q0: &[f64]) -> Result<()> {
        let c = &self.cfg.controller;
        if c.mode != Mode::Sampled || self.cfg.plant.contact != ContactKind::Rigid || c.law == ControlLaw::HybridPd {
            return Ok(());
        }
        let h = self.ratio as f64 * self.cfg.dt;
        let mut setup = SampledLoop::new(&self.cfg.gains, c, self.m, h);
        setup.sensor_filter = Some(self.cfg.sensor.force_filter_tau).filter(|t| *t > 0.0);
        let theta0 = self.ctrl.theta_hat().to_vec();
        let m_hat = estimate_model(&self.model, &theta0).mass_matrix(q0)?;
        let m_true = self.cs.joint_mass_matrix().clone();
        let g = sampled_loop_gain(&m_true, &m_hat, &self.cs, &setup)?;
        if !g.stable() {
            let advice = g.advice("at the start, with the plant's true mass matrix and the start estimate");
            if !self.cfg.limits.allow_unstable_force_loop {
                return Err(config_error("gains.kF", advice));
            }
            self.warnings.push(format!(
                "{advice} (run anyway: limits.allow_unstable_force_loop = true)"
            ));
            return Ok(());
        }
        if c.law != ControlLaw::Adaptive {
            return Ok(());
        }
        let at_truth = sampled_loop_gain(&m_true, &m_true, &self.cs, &setup)?;
        if !at_truth.stable() {
            self.warnings.push(format!(
                "the sampled force loop is stable at the start but not once Θ̂ = Θ: {}",
                at_truth.advice("at the start posture, with the plant's true mass matrix, once Θ̂ = Θ")
            ));
            return Ok(());
        }
        let bound = self.cfg.gains.theta_bound;
        let norm = theta0.iter().map(|x| x * x).sum::<f64>().sqrt();
        if bound.is_finite() && norm > 0.0 && bound > norm && !g.stable_up_to_mass_scale(bound / norm) {
            let at = g.at_mass_scale(bound / norm)?;
            self.warnings.push(format!(
                "the sampled force loop is stable at the start but may not be as Θ̂ adapts: {}",
                at.advice(&format!(
                    "with Θ̂(0) scaled by {:.3} to ‖Θ̂‖ = gains.theta_bound = {bound}, where the σ-modification acts",
                    bound / norm
                ))
            ));
        }
        Ok(())
    }

    /// Step k from t_k: contact changes, the control sample, the first stage
    /// (and the log row at t_k), then the other three unless it is the last
    /// sample. Returns an event, if any.
    pub(super) fn step(
        &mut self,
        traj: &Trajectory<'_>,
        samples: usize,
        k: usize,
        t: f64,
        log: &mut SimLog,
    ) -> Result<Option<Status>> {
        let last = k + 1 == samples;
        let dt = self.cfg.dt;
        self.des.fill(traj, samples, k, false, dt);
        let was_in_contact = self.plant.in_contact();
        if self.cfg.controller.mode == Mode::Continuous {
            self.hold_sensor_offsets();
        }
        let mut updated = false;
        if !self.plant.in_contact() && self.cfg.plant.contact == ContactKind::Rigid {
            // an open unilateral rigid contact: closes with a plastic impact on reaching the surface
            let y = std::mem::take(&mut self.y);
            let (q, qd, _, _) = self.layout.split(&y);
            let r = self.update_state(q, qd);
            self.y = y;
            r?;
            if self.cs.x_f().iter().all(|x| *x >= 0.0) {
                let (_, qd, _, _) = self.layout.split_mut(&mut self.y);
                let impulse = self.plant.impact(&self.cs, qd);
                self.plant.close();
                log.event(ContactEventKind::Closed, t, k, impulse);
            } else {
                updated = true;
            }
        }
        if self.cfg.controller.mode == Mode::Sampled && k % self.ratio == 0 && !last {
            self.sample(t)?;
            updated = true;
        }
        self.stage(0, true, updated)?;
        self.check_crossing(k)?;
        if k % self.cfg.log_every == 0 || last {
            self.push_row(log, t);
        }
        let now = self.plant.in_contact();
        let lost = was_in_contact && !now;
        if lost {
            log.event(ContactEventKind::Lost, t, k, 0.0);
        } else if !was_in_contact && now && self.cfg.plant.contact == ContactKind::Soft {
            log.event(ContactEventKind::Closed, t, k, 0.0);
        }
        let sep = self.cs.x_f().iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if sep > self.cfg.limits.max_separation {
            return Ok(Some(Status::LeftWorkspace));
        }
        if !last {
            self.rk4(traj, samples, k)?;
            let (_, qd, _, _) = self.layout.split(&self.y);
            if self.y.iter().any(|x| !x.is_finite()) || qd.iter().any(|x| x.abs() > self.cfg.limits.qd_max) {
                return Ok(Some(Status::Diverged));
            }
        }
        Ok(if lost { Some(Status::LostContact) } else { None })
    }

    /// A kinematic singularity crossed between two steps: det(J_c) changes
    /// sign (a stretched or folded arm, the elbow flipping) even where no
    /// sample's condition number is large. Stops the run as singular.
    fn check_crossing(&mut self, k: usize) -> Result<()> {
        // the sign the inversion of J_c left, else a determinant of its own
        let sign = match self.cs.det_sign() {
            Some(sign) => sign,
            None => {
                self.det_work.copy_from(self.cs.j_c());
                det_in_place(&mut self.det_work).signum()
            }
        };
        let cond = self.cs.cond();
        if self.det_sign != 0.0 && sign != self.det_sign {
            return Err(Error::Singular {
                what: "constraint Jacobian J_c".into(),
                detail: format!(
                    "det(J_c) changed sign between steps {} and {k}: the arm passed through a kinematic singularity \
                     (cond(J_c) = {:.3e} before, {cond:.3e} after)",
                    k.saturating_sub(1),
                    self.cond_prev
                ),
            });
        }
        if self.det_sign == 0.0 {
            self.cond_start = cond;
        }
        self.det_sign = sign;
        self.cond_prev = cond;
        Ok(())
    }

    /// Stages 2–4 of RK4 from the first stage's slope, and the combination.
    fn rk4(&mut self, traj: &Trajectory<'_>, samples: usize, k: usize) -> Result<()> {
        let h = self.cfg.dt;
        self.y0.copy_from_slice(&self.y);
        for s in 1..4 {
            let ch = (if s < 3 { 0.5 } else { 1.0 }) * h;
            // zipped slices: no per-entry bounds checks or reloads through `self`
            for ((y, y0), k) in self.y.iter_mut().zip(&self.y0).zip(&self.k[s - 1]) {
                *y = y0 + ch * k;
            }
            if s == 1 {
                // the midpoint t_k + h/2, for stages 2 and 3 (the buffer is only read in between)
                self.des.fill(traj, samples, k, true, h);
            } else if s == 3 {
                self.des.fill(traj, samples, k + 1, false, h);
            }
            self.stage(s, false, false)?;
        }
        let [k0, k1, k2, k3] = &self.k;
        let h6 = h / 6.0;
        for ((((y, y0), a), (b, c)), d) in self.y.iter_mut().zip(&self.y0).zip(k0).zip(k1.iter().zip(k2)).zip(k3) {
            *y = y0 + h6 * (a + 2.0 * b + 2.0 * c + d);
        }
        let (_, _, _, e_F) = self.layout.split_mut(&mut self.y);
        self.ctrl.law().clamp_e_F(e_F);
        Ok(())
    }

    /// Continuous mode: the sensor offsets (bias, noise) held over this step.
    fn hold_sensor_offsets(&mut self) {
        self.sensor.force_offset(&mut self.read.f_off);
        if self.sensor.config().has_joint_noise() {
            let (q, qd, _, _) = self.layout.split(&self.y);
            self.sensor.measure_joints(q, qd, &mut self.read.q, &mut self.read.qd);
            for i in 0..self.n {
                self.read.q_off[i] = self.read.q[i] - q[i];
                self.read.qd_off[i] = self.read.qd[i] - qd[i];
            }
        }
    }

    /// Sampled mode: read the sensors at the current state (the force under
    /// the torque still held) and step the controller; T is held.
    fn sample(&mut self, t: f64) -> Result<()> {
        let y = std::mem::take(&mut self.y);
        let (q, qd, _, _) = self.layout.split(&y);
        self.sensor.measure_joints(q, qd, &mut self.read.q, &mut self.read.qd);
        let r = self.update_state(q, qd);
        self.y = y;
        r?;
        self.plant.force(&self.tau_hold, &mut self.f_true);
        let h = self.ratio as f64 * self.cfg.dt;
        self.sensor.measure_force(&self.f_true, h, &mut self.read.f);
        let des = self.des.view();
        let tau = self.ctrl.step(t, &self.read.q, &self.read.qd, &self.read.f, &des)?;
        self.tau_hold.copy_from_slice(tau);
        self.rec.f_meas.copy_from_slice(&self.read.f);
        Ok(())
    }

    /// The plant's constraint space at the true state and its force map.
    fn update_state(&mut self, q: &[f64], qd: &[f64]) -> Result<()> {
        self.cs.update_plant(&self.model, &mut self.data, q, qd)?;
        self.plant.update(&self.cs, qd)
    }

    /// [`Simulation::update_state`] for RK4 stages 2–4, which log nothing:
    /// M_c (read only by the logged row's V) is not formed where its
    /// positive-definiteness check provably passes; where it may not, it is
    /// formed and checked, so a run is refused at the same stage as before.
    fn update_stage_state(&mut self, q: &[f64], qd: &[f64]) -> Result<()> {
        self.cs.update_plant_without_m_c(&self.model, &mut self.data, q, qd)?;
        self.plant.update(&self.cs, qd)
    }

    /// ẏ at the stage state `self.y` into `self.k[s]`.
    fn stage(&mut self, s: usize, first: bool, skip_update: bool) -> Result<()> {
        let y = std::mem::take(&mut self.y);
        let mut dy = std::mem::take(&mut self.k[s]);
        let r = self.derivative(&y, &mut dy, first, skip_update);
        self.y = y;
        self.k[s] = dy;
        r
    }

    /// ẏ at y for the current desired values; `first` = the first stage of
    /// a step (decides whether a closed unilateral contact opens, and records).
    fn derivative(&mut self, y: &[f64], dy: &mut [f64], first: bool, skip_update: bool) -> Result<()> {
        let (q, qd, theta, e_F) = self.layout.split(y);
        if !skip_update {
            if first {
                self.update_state(q, qd)?;
            } else {
                self.update_stage_state(q, qd)?;
            }
        }
        match self.cfg.controller.mode {
            Mode::Continuous if !first && self.ctrl.law().theta_is_state() => {
                // RK4 stages 2–4 with Θ̂ integrated itself: the law reads it from
                // the stage state (the copy into `theta_stage` is kept for the
                // first stage only, whose Θ̂ the log row records)
                self.control_continuous(q, qd, theta, e_F)?;
                self.tau_used.copy_from_slice(self.ctrl.law().tau());
            }
            Mode::Continuous => {
                let mut theta_hat = std::mem::take(&mut self.theta_stage);
                let r = self.ctrl.law().theta_from_state(theta, &mut theta_hat);
                let r = r.and_then(|_| {
                    self.control_continuous(q, qd, &theta_hat, e_F)?;
                    if first && self.plant.opens_under(self.ctrl.law().tau(), &mut self.f_true) {
                        self.plant.open();
                        self.control_continuous(q, qd, &theta_hat, e_F)?;
                    }
                    Ok(())
                });
                self.theta_stage = theta_hat;
                r?;
                self.tau_used.copy_from_slice(self.ctrl.law().tau());
            }
            Mode::Sampled => {
                if first && self.plant.opens_under(&self.tau_hold, &mut self.f_true) {
                    self.plant.open();
                }
                self.tau_used.copy_from_slice(&self.tau_hold);
            }
        }
        self.plant.force(&self.tau_used, &mut self.f_true);
        self.plant
            .acceleration(&self.cs, &self.tau_used, &self.f_true, &mut self.qdd);
        let (dq, dqd, dtheta, de_F) = self.layout.split_mut(dy);
        dq.copy_from_slice(qd);
        dqd.copy_from_slice(&self.qdd);
        dtheta.copy_from_slice(&self.ctrl.law().state_dot()[..dtheta.len()]);
        de_F.copy_from_slice(&self.ctrl.law().e_F_dot()[..de_F.len()]);
        if first {
            self.record(y);
        }
        Ok(())
    }

    /// Continuous mode: the law at the stage state, the force loop closed
    /// exactly through the plant's map on a closed rigid contact (with the
    /// sensor offset on b), else from the measured force.
    fn control_continuous(&mut self, q: &[f64], qd: &[f64], theta: &[f64], e_F: &[f64]) -> Result<()> {
        let (a, b) = self.plant.force_map();
        let closed_rigid = self.cfg.plant.contact == ContactKind::Rigid && self.plant.in_contact();
        for j in 0..self.m {
            self.read.b[j] = b[j] + self.read.f_off[j];
            self.read.f[j] = self.read.b[j];
        }
        let input = if closed_rigid {
            ForceInput::Affine { a, b: &self.read.b }
        } else {
            ForceInput::Measured(&self.read.f)
        };
        let des = self.des.view();
        if self.sensor.config().has_joint_noise() {
            for i in 0..self.n {
                self.read.q[i] = q[i] + self.read.q_off[i];
                self.read.qd[i] = qd[i] + self.read.qd_off[i];
            }
            self.ctrl
                .evaluate_at(&self.read.q, &self.read.qd, theta, e_F, &des, input)
        } else {
            self.ctrl
                .law_mut()
                .evaluate(&self.model, &mut self.data, &self.cs, q, qd, theta, e_F, &des, input)
        }
    }

    /// The logged values at the first stage: X_s, e_p at the true state,
    /// V (36) with the true M_c and Θ, its predicted rate, T, f.
    fn record(&mut self, y: &[f64]) {
        let (q, qd, _, e_F_y) = self.layout.split(y);
        let sampled = self.layout.p == 0;
        let m = self.m;
        if sampled {
            self.e_F_now.copy_from_slice(self.ctrl.e_F());
        } else {
            self.e_F_now.copy_from_slice(e_F_y);
        }
        let des = self.des.view();
        let e_F = &self.e_F_now;
        self.ctrl.law_mut().reference(&self.cs, e_F, &des);
        let theta = if sampled {
            self.ctrl.theta_hat()
        } else {
            &self.theta_stage
        };
        let law = self.ctrl.law();
        let (V, mut V_dot) = law.lyapunov(self.cs.m_c(), theta, &self.theta_true, e_F);
        if law.law() != ControlLaw::Adaptive {
            crate::kinematics::fk_unchecked(&self.model, &mut self.data, q);
            law.reference_torque_of(&self.model, &mut self.data, qd, &mut self.y_theta);
            V_dot = law.lyapunov_rate_identity(
                &self.cs,
                &self.tau_used,
                &self.f_true,
                &self.des.f_d,
                &self.y_theta,
                theta,
                &self.theta_true,
                e_F,
            );
        }
        let r = &mut self.rec;
        r.V = V;
        r.V_dot = V_dot;
        r.tau.copy_from_slice(&self.tau_used);
        r.f.copy_from_slice(&self.f_true);
        if !sampled {
            r.f_meas.copy_from_slice(law.force());
        }
        r.x_c.copy_from_slice(self.cs.x_c());
        r.e_p.copy_from_slice(law.e_p());
        r.x_free.copy_from_slice(self.cs.x_free());
        let k = self.k_ctrl;
        r.nu.copy_from_slice(&self.cs.x_c_dot()[k..]);
        r.nu_r.copy_from_slice(&law.xd_r()[k..]);
        r.e_posture.copy_from_slice(law.posture_error());
        r.in_contact = self.plant.in_contact();
        let x_f = &self.cs.x_c()[..m];
        r.violation = if self.cfg.plant.contact == ContactKind::Rigid {
            x_f.iter().fold(0.0f64, |a, x| a.max(x.abs()))
        } else {
            x_f.iter().fold(0.0f64, |a, x| a.max(*x))
        };
    }

    /// Appends the row of t_k to the log (within its capacity: no allocation).
    fn push_row(&self, log: &mut SimLog, t: f64) {
        let (q, qd, _, e_F_y) = self.layout.split(&self.y);
        let (theta, e_F) = if self.layout.p == 0 {
            (self.ctrl.theta_hat(), self.ctrl.e_F())
        } else {
            (&self.theta_stage[..], e_F_y)
        };
        log.t.push(t);
        log.q.extend_from_slice(q);
        log.qd.extend_from_slice(qd);
        log.theta_hat.extend_from_slice(theta);
        // one batched call for all bodies, written in place (within capacity)
        let (start, bodies) = (
            log.pseudo_inertia_min_eig.len(),
            theta.len() / crate::model::PARAMS_PER_BODY,
        );
        log.pseudo_inertia_min_eig.resize(start + bodies, 0.0);
        pseudo_inertia_min_eigs(theta, &mut log.pseudo_inertia_min_eig[start..]);
        if let Some(b) = self.ctrl.law().base() {
            log.beta_hat.extend(b.independent.iter().map(|&c| theta[c]));
        }
        log.e_F.extend_from_slice(e_F);
        log.f_meas.extend_from_slice(&self.rec.f_meas);
        log.tau.extend_from_slice(&self.rec.tau);
        log.x_c.extend_from_slice(&self.rec.x_c);
        log.x_pd.extend_from_slice(&self.des.x_pd);
        log.e_p.extend_from_slice(&self.rec.e_p);
        log.x_free.extend_from_slice(&self.rec.x_free);
        log.nu.extend_from_slice(&self.rec.nu);
        log.nu_r.extend_from_slice(&self.rec.nu_r);
        log.e_posture.extend_from_slice(&self.rec.e_posture);
        log.f.extend_from_slice(&self.rec.f);
        log.f_d.extend_from_slice(&self.des.f_d);
        log.V.push(self.rec.V);
        log.V_dot_pred.push(self.rec.V_dot);
        log.constraint_violation.push(self.rec.violation);
        log.in_contact.push(self.rec.in_contact);
    }
}

/// The smallest eigenvalue of each body's 4×4 pseudo-inertia Ĵ_i(Θ̂) (the
/// logged `pseudo_inertia_min_eig`; `theta` 10 per body, `out` one per body)
/// by the fixed-size Jacobi kernel, the bodies side by side
/// ([`crate::linalg::sym4_min_eigenvalues_with`]: bit for bit
/// [`crate::linalg::sym4_min_eigenvalue`] of each, within a few ε‖J‖_F of
/// the exact value), NaN for non-finite parameters.
fn pseudo_inertia_min_eigs(theta: &[f64], out: &mut [f64]) {
    const P: usize = crate::model::PARAMS_PER_BODY;
    debug_assert_eq!(theta.len(), P * out.len());
    crate::linalg::sym4_min_eigenvalues_with(out, |k| {
        crate::physical::pseudo_inertia(&theta[P * k..P * (k + 1)]).into()
    });
}

/// One body's margin by [`pseudo_inertia_min_eigs`].
#[cfg(test)]
fn pseudo_inertia_min_eig(p: &[f64]) -> f64 {
    let mut out = [0.0];
    pseudo_inertia_min_eigs(p, &mut out);
    out[0]
}

#[cfg(test)]
mod tests {
    /// The logged margin against nalgebra's full `SymmetricEigen` on the
    /// bodies of two robots and on perturbed (also non-physical) parameter
    /// sets: within 12 ε‖J‖_F (the kernel's 4 plus nalgebra's own error of up
    /// to 8, see [`crate::linalg::sym4_min_eigenvalue`]); NaN for NaN or
    /// infinite parameters.
    #[test]
    fn min_eig_matches_nalgebras_decomposition() {
        let mut rng = crate::prng::SplitMix64::new(5);
        let mut rnd = || rng.uniform(-0.5, 0.5);
        let mut sets = Vec::new();
        let planar = crate::robots::planar(
            &[
                crate::robots::PlanarLink::rod(0.8, 2.0),
                crate::robots::PlanarLink::rod(0.6, 1.5),
            ],
            None,
        )
        .unwrap();
        for model in [crate::robots::puma560(), planar] {
            let theta = model.parameters();
            for body in theta.chunks_exact(crate::model::PARAMS_PER_BODY) {
                sets.push(body.to_vec());
                for scale in [1e-3, 0.1, 1.0] {
                    for _ in 0..50 {
                        sets.push(body.iter().map(|v| v + scale * rnd() * (1.0 + v.abs())).collect());
                    }
                }
            }
        }
        for p in &sets {
            let j = crate::physical::pseudo_inertia(p);
            let want = nalgebra::SymmetricEigen::new(j).eigenvalues.min();
            let got = super::pseudo_inertia_min_eig(p);
            assert!(
                (got - want).abs() <= 12.0 * f64::EPSILON * j.norm(),
                "{p:?}: {got:e} vs {want:e}"
            );
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for k in 0..crate::model::PARAMS_PER_BODY {
                let mut p = sets[0].clone();
                p[k] = bad;
                assert!(super::pseudo_inertia_min_eig(&p).is_nan(), "{bad} at {k}");
            }
        }
    }

    /// The margins of a whole Θ̂ in one batched call: bit for bit the single
    /// kernel on each body, for 1 to 9 bodies (PUMA and planar bodies, also
    /// perturbed and non-finite ones).
    #[test]
    fn all_bodies_at_once_match_one_at_a_time() {
        let mut rng = crate::prng::SplitMix64::new(7);
        let mut theta = crate::robots::puma560().parameters().to_vec();
        for k in 0..40 {
            theta.push(theta[k] + 0.3 * rng.uniform(-1.0, 1.0) * (1.0 + theta[k].abs()));
        }
        theta[65] = f64::NAN;
        theta[93] = f64::INFINITY;
        let bodies = theta.len() / crate::model::PARAMS_PER_BODY;
        let single: Vec<u64> = theta
            .chunks_exact(crate::model::PARAMS_PER_BODY)
            .map(|p| crate::linalg::sym4_min_eigenvalue(&crate::physical::pseudo_inertia(p).into()).to_bits())
            .collect();
        assert!(single.iter().filter(|&&b| f64::from_bits(b).is_nan()).count() == 2);
        for n in 1..=9.min(bodies) {
            for first in 0..=bodies - n {
                let mut out = vec![0.0; n];
                super::pseudo_inertia_min_eigs(&theta[10 * first..10 * (first + n)], &mut out);
                let got: Vec<u64> = out.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, single[first..first + n], "{n} bodies from {first}");
            }
        }
    }
}
