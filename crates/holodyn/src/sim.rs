//! Closed-loop simulation: the [`Plant`] (true Θ) + the [`Controller`]
//! (estimate Θ̂) + a fixed-step RK4 integrator + a preallocated [`SimLog`].
//!
//! * **Continuous mode**: the RK4 state is y = (q, q̇, Θ̂, e_F) and every
//!   stage evaluates controller and plant, the force loop closed exactly
//!   through the plant's affine map f = A T + b. The desired values at the
//!   half steps are linear interpolations between the samples. Sensor noise
//!   and bias (no filter: a filter state would break the exact loop) are
//!   drawn once per step and held over its stages.
//! * **Sampled mode**: a digital controller with zero-order hold. Every
//!   `control_dt` (a whole multiple of `dt`) the sensors are read (force =
//!   the plant's force at that instant under the torque still held, through
//!   bias, noise and the low-pass), T is computed and held, and Θ̂, e_F are
//!   advanced by one explicit Euler step of length `control_dt`, as a real
//!   controller would; the plant (q, q̇) is integrated with RK4 at `dt`.
//!
//! The contact mode (closed/open, unilateral rigid contact) is decided at
//! the start of each step and held over its stages; see [`crate::contact`].
//!
//! With [`ControllerConfig::base`](crate::control::ControllerConfig::base)
//! the Θ̂ part of y is the embedded estimate (β̂ on the independent entries,
//! 0 elsewhere), started from β̂₀ = K Θ̂₀; the log's `theta_hat` is that
//! embedded Θ̂ and `beta_hat` holds β̂ (empty without base parameters).
//!
//! Everything is allocated in [`Simulation::new`] and
//! [`SimLog::with_capacity`]; [`Simulation::run`] does not allocate on its
//! normal path (the only allocation is the message of an error status).
//! Same inputs and seed give a bitwise identical log.

use std::sync::Arc;

use crate::constraint::{ConstraintSpace, Surface};
use crate::contact::{ContactModel, Plant, Sensor, SensorConfig};
use crate::control::{Controller, ControllerConfig, Desired, ForceInput};
use crate::data::Data;
use crate::error::{check_vector, Error, Result};
use crate::model::{Model, PARAMS_PER_BODY};

/// Continuous (exact loop) or sampled (ZOH) control.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    Continuous,
    Sampled,
}

/// Everything a run needs besides the robot, the surface and the trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    pub controller: ControllerConfig,
    pub contact: ContactModel,
    pub mode: Mode,
    /// Integration step (s).
    pub dt: f64,
    /// Control period of the sampled mode (s); `None` = dt.
    pub control_dt: Option<f64>,
    pub sensor: SensorConfig,
    /// Initial Θ̂ (10n); `None` = the plant's Θ. With base parameters the
    /// run starts from β̂₀ = K Θ̂₀.
    pub theta_hat0: Option<Vec<f64>>,
    /// Log every k-th step (the last step is always logged).
    pub log_every: usize,
    /// |q̇|∞ above this counts as divergence (rad/s or m/s).
    pub qd_max: f64,
    /// |x_f| above this (m) counts as leaving the workspace.
    pub max_separation: f64,
    /// Stop the run when a soft/unilateral contact is lost.
    pub stop_on_lost_contact: bool,
}

impl SimConfig {
    /// Defaults: continuous mode, rigid bilateral contact with Baumgarte
    /// (10, 10), dt = 1 ms, ideal sensors, the default gains of
    /// [`ControllerConfig::new`].
    pub fn new(n: usize) -> SimConfig {
        SimConfig {
            controller: ControllerConfig::new(n),
            contact: ContactModel::Rigid {
                alpha: 10.0,
                beta: 10.0,
                unilateral: false,
            },
            mode: Mode::Continuous,
            dt: 1e-3,
            control_dt: None,
            sensor: SensorConfig::default(),
            theta_hat0: None,
            log_every: 1,
            qd_max: 1e3,
            max_separation: 1.0,
            stop_on_lost_contact: false,
        }
    }
}

/// The desired trajectories, sampled at dt, row-major:
/// x_pd, ẋ_pd, ẍ_pd are N×(n−m), f_d is N×m.
#[derive(Clone, Copy, Debug)]
pub struct Trajectory<'a> {
    pub x_pd: &'a [f64],
    pub xd_pd: &'a [f64],
    pub xdd_pd: &'a [f64],
    pub f_d: &'a [f64],
}

impl Trajectory<'_> {
    /// The number N of samples; checks shapes and finiteness.
    pub fn samples(&self, n: usize, m: usize) -> Result<usize> {
        let p = n - m;
        if self.x_pd.len() % p != 0 || self.x_pd.is_empty() {
            return Err(Error::Shape {
                name: "x_pd".into(),
                expected: format!("(N, {p})"),
                got: format!("({} values)", self.x_pd.len()),
            });
        }
        let big_n = self.x_pd.len() / p;
        if big_n < 2 {
            return Err(Error::Invalid(format!(
                "x_pd: need at least 2 samples (one step), got {big_n}"
            )));
        }
        for (name, x, w) in [
            ("x_pd", self.x_pd, p),
            ("xd_pd", self.xd_pd, p),
            ("xdd_pd", self.xdd_pd, p),
            ("f_d", self.f_d, m),
        ] {
            check_vector(name, x, big_n * w).map_err(|e| match e {
                Error::Shape { name, .. } => Error::Shape {
                    name,
                    expected: format!("({big_n}, {w})"),
                    got: format!("({} values)", x.len()),
                },
                e => e,
            })?;
        }
        Ok(big_n)
    }
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Ok,
    /// Non-finite state or |q̇| beyond `qd_max`.
    Diverged,
    /// J_c or the Euler-angle map singular (the message says which).
    Singular,
    /// A soft or unilateral contact opened (the run continues unless
    /// `stop_on_lost_contact`).
    LostContact,
    /// |x_f| beyond `max_separation`.
    LeftWorkspace,
    /// Any other error (the message says which).
    Error,
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::Singular => "singular",
            Status::LostContact => "lost_contact",
            Status::LeftWorkspace => "left_workspace",
            Status::Error => "error",
        }
    }
}

/// The status with the step and time of the event (or of the end).
#[derive(Clone, Debug, PartialEq)]
pub struct RunStatus {
    pub status: Status,
    /// Steps done.
    pub steps: usize,
    /// Time of the event, or the end time.
    pub time: f64,
    /// Details for Singular / Error / Diverged.
    pub message: Option<String>,
}

/// The log of a run, one row per logged sample, row-major flat vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct SimLog {
    pub n: usize,
    pub m: usize,
    /// Number of base parameters adapted (width of `beta_hat`); 0 = full Θ.
    pub r: usize,
    pub t: Vec<f64>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub tau: Vec<f64>,
    pub x_c: Vec<f64>,
    pub x_pd: Vec<f64>,
    pub e_p: Vec<f64>,
    pub f: Vec<f64>,
    pub f_d: Vec<f64>,
    pub e_int: Vec<f64>,
    /// The estimate Θ̂ (10n). With base parameters: the embedded Θ̂ (β̂ on
    /// the independent entries, 0 on the dependent ones).
    pub theta_hat: Vec<f64>,
    /// β̂ (r per row; empty when r = 0).
    pub beta_hat: Vec<f64>,
    pub v: Vec<f64>,
    pub v_dot_pred: Vec<f64>,
    /// |x_f|∞ (rigid) or the penetration max(0, x_f)∞ (soft).
    pub constraint_violation: Vec<f64>,
    pub in_contact: Vec<bool>,
    pub status: RunStatus,
}

impl SimLog {
    /// Samples logged by a run of `steps` steps logging every `log_every`.
    pub fn samples_for(steps: usize, log_every: usize) -> usize {
        steps / log_every.max(1) + 2
    }

    /// An empty log with room for `samples` rows (full-Θ adaptation).
    pub fn with_capacity(samples: usize, n: usize, m: usize) -> SimLog {
        SimLog::with_capacity_base(samples, n, m, 0)
    }

    /// An empty log with room for `samples` rows and r base parameters.
    pub fn with_capacity_base(samples: usize, n: usize, m: usize, r: usize) -> SimLog {
        let v = |w: usize| Vec::with_capacity(samples * w);
        SimLog {
            n,
            m,
            r,
            t: v(1),
            q: v(n),
            qd: v(n),
            tau: v(n),
            x_c: v(n),
            x_pd: v(n - m),
            e_p: v(n - m),
            f: v(m),
            f_d: v(m),
            e_int: v(m),
            theta_hat: v(PARAMS_PER_BODY * n),
            beta_hat: v(r),
            v: v(1),
            v_dot_pred: v(1),
            constraint_violation: v(1),
            in_contact: Vec::with_capacity(samples),
            status: RunStatus {
                status: Status::Ok,
                steps: 0,
                time: 0.0,
                message: None,
            },
        }
    }

    /// Rows logged.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    fn capacity(&self) -> usize {
        self.t.capacity()
    }
    fn clear(&mut self) {
        for v in [
            &mut self.t,
            &mut self.q,
            &mut self.qd,
            &mut self.tau,
            &mut self.x_c,
            &mut self.x_pd,
            &mut self.e_p,
            &mut self.f,
            &mut self.f_d,
            &mut self.e_int,
            &mut self.theta_hat,
            &mut self.beta_hat,
            &mut self.v,
            &mut self.v_dot_pred,
            &mut self.constraint_violation,
        ] {
            v.clear();
        }
        self.in_contact.clear();
    }
}

/// Values recorded at the first stage of a step (the logged state).
#[derive(Clone, Debug)]
struct Record {
    tau: Vec<f64>,
    f: Vec<f64>,
    x_c: Vec<f64>,
    e_p: Vec<f64>,
    v: f64,
    v_dot: f64,
    violation: f64,
    in_contact: bool,
}

/// Everything but the RK4 buffers, so a stage can borrow y and ẏ apart.
#[derive(Clone, Debug)]
struct Work {
    model: Model,
    n: usize,
    m: usize,
    mode: Mode,
    contact: ContactModel,
    theta_true: Vec<f64>,
    data: Data,
    cs: ConstraintSpace,
    cs_meas: Option<ConstraintSpace>,
    plant: Plant,
    ctrl: Controller,
    sensor: Sensor,
    e_f_max: Option<f64>,
    // desired values at the current stage
    x_pd: Vec<f64>,
    xd_pd: Vec<f64>,
    xdd_pd: Vec<f64>,
    f_d: Vec<f64>,
    // sensors
    q_true: Vec<f64>,
    qd_true: Vec<f64>,
    q_meas: Vec<f64>,
    qd_meas: Vec<f64>,
    q_off: Vec<f64>,
    qd_off: Vec<f64>,
    f_off: Vec<f64>,
    f_meas: Vec<f64>,
    b_meas: Vec<f64>,
    // plant outputs
    f_true: Vec<f64>,
    qdd: Vec<f64>,
    tau_hold: Vec<f64>,
    tau_prev: Vec<f64>,
    tau_used: Vec<f64>,
    rec: Record,
}

impl Work {
    fn desired(&mut self, traj: &Trajectory<'_>, k: usize, frac: f64) {
        let (p, m) = (self.n - self.m, self.m);
        let last = traj.f_d.len() / m - 1;
        let k1 = (k + 1).min(last);
        let lerp = |src: &[f64], w: usize, dst: &mut [f64]| {
            for i in 0..w {
                let a = src[k * w + i];
                let b = src[k1 * w + i];
                dst[i] = if frac == 0.0 { a } else { a + frac * (b - a) };
            }
        };
        lerp(traj.x_pd, p, &mut self.x_pd);
        lerp(traj.xd_pd, p, &mut self.xd_pd);
        lerp(traj.xdd_pd, p, &mut self.xdd_pd);
        lerp(traj.f_d, m, &mut self.f_d);
    }

    /// The plant-level constraint space at the true state, the plant's map,
    /// and (with joint noise) the measured constraint space at velocity level.
    fn update_state(&mut self, q: &[f64], qd: &[f64]) -> Result<()> {
        self.q_true.copy_from_slice(q);
        self.qd_true.copy_from_slice(qd);
        self.cs.update_plant(&self.model, &mut self.data, q, qd)?;
        self.plant.update(&self.cs, qd)?;
        if let Some(csm) = self.cs_meas.as_mut() {
            for i in 0..self.n {
                self.q_meas[i] = q[i] + self.q_off[i];
                self.qd_meas[i] = qd[i] + self.qd_off[i];
            }
            csm.update_motion(&self.model, &mut self.data, &self.q_meas, &self.qd_meas)?;
        }
        Ok(())
    }

    /// The controller in continuous mode at the state of the last update.
    fn control_continuous(&mut self, theta: &[f64], e_int: &[f64]) -> Result<()> {
        let des = Desired {
            x_pd: &self.x_pd,
            xd_pd: &self.xd_pd,
            xdd_pd: &self.xdd_pd,
            f_d: &self.f_d,
        };
        let (cs, q, qd) = match self.cs_meas.as_mut() {
            Some(c) => (c, &self.q_meas, &self.qd_meas),
            None => (&mut self.cs, &self.q_true, &self.qd_true),
        };
        let (a, b) = self.plant.force_map();
        let closed_rigid = self.contact.is_rigid() && self.plant.in_contact();
        // a closed rigid contact: the loop in f is solved exactly through the plant's
        // affine map (with the sensor offset on b); otherwise the measured force
        let input = if closed_rigid {
            for j in 0..self.m {
                self.b_meas[j] = b[j] + self.f_off[j];
            }
            ForceInput::Affine { a, b: &self.b_meas }
        } else {
            for j in 0..self.m {
                self.f_meas[j] = b[j] + self.f_off[j];
            }
            ForceInput::Measured(&self.f_meas)
        };
        self.ctrl
            .compute(&self.model, &mut self.data, cs, q, qd, theta, e_int, &des, input)
    }

    /// ẏ at y for the current desired values; `first` = the first stage of a
    /// step (decides the contact mode and fills the record).
    fn derivative(&mut self, y: &[f64], dy: &mut [f64], first: bool, skip_update: bool) -> Result<()> {
        let (n, m) = (self.n, self.m);
        let p = PARAMS_PER_BODY * n;
        let (q, rest) = y.split_at(n);
        let (qd, rest) = rest.split_at(n);
        let (theta, e_int) = rest.split_at(p);
        if !skip_update {
            self.update_state(q, qd)?;
        }
        match self.mode {
            Mode::Continuous => {
                self.control_continuous(theta, e_int)?;
                if first {
                    if let ContactModel::Rigid { unilateral: true, .. } = self.contact {
                        if self.plant.in_contact() {
                            self.plant.force(self.ctrl.tau(), &mut self.f_true);
                            if self.f_true.iter().any(|f| *f < 0.0) {
                                self.plant.open();
                                self.control_continuous(theta, e_int)?;
                            }
                        }
                    }
                }
                self.tau_used.copy_from_slice(self.ctrl.tau());
            }
            Mode::Sampled => {
                if first {
                    if let ContactModel::Rigid { unilateral: true, .. } = self.contact {
                        if self.plant.in_contact() {
                            self.plant.force(&self.tau_hold, &mut self.f_true);
                            if self.f_true.iter().any(|f| *f < 0.0) {
                                self.plant.open();
                            }
                        }
                    }
                }
                self.tau_used.copy_from_slice(&self.tau_hold);
            }
        }
        let tau = &self.tau_used;
        self.plant.force(tau, &mut self.f_true);
        self.plant.acceleration(&self.cs, tau, &self.f_true, &mut self.qdd);
        dy[..n].copy_from_slice(qd);
        dy[n..2 * n].copy_from_slice(&self.qdd);
        match self.mode {
            Mode::Continuous => {
                dy[2 * n..2 * n + p].copy_from_slice(self.ctrl.theta_dot());
                for j in 0..m {
                    let mut r = self.ctrl.e_f()[j];
                    if let Some(b) = self.e_f_max {
                        if e_int[j].abs() >= b && r * e_int[j] > 0.0 {
                            r = 0.0;
                        }
                    }
                    dy[2 * n + p + j] = r;
                }
            }
            Mode::Sampled => dy[2 * n..].iter_mut().for_each(|x| *x = 0.0),
        }
        if first {
            if self.mode == Mode::Sampled {
                let des = Desired {
                    x_pd: &self.x_pd,
                    xd_pd: &self.xd_pd,
                    xdd_pd: &self.xdd_pd,
                    f_d: &self.f_d,
                };
                let cs = self.cs_meas.as_ref().unwrap_or(&self.cs);
                self.ctrl.reference(cs, e_int, &des);
            }
            let (v, vd) = self.ctrl.lyapunov(self.cs.m_c(), theta, &self.theta_true, e_int);
            let r = &mut self.rec;
            r.v = v;
            r.v_dot = vd;
            r.tau.copy_from_slice(&self.tau_used);
            r.f.copy_from_slice(&self.f_true);
            r.x_c.copy_from_slice(self.cs.x_c());
            r.e_p.copy_from_slice(self.ctrl.e_p());
            r.in_contact = self.plant.in_contact();
            let x_f = &self.cs.x_c()[..m];
            r.violation = if self.contact.is_rigid() {
                x_f.iter().fold(0.0f64, |a, x| a.max(x.abs()))
            } else {
                x_f.iter().fold(0.0f64, |a, x| a.max(*x))
            };
        }
        Ok(())
    }

    /// A control sample of the sampled mode at y (θ̂, e_F advanced in y).
    fn sample(&mut self, y: &mut [f64], period: f64) -> Result<()> {
        let (n, m) = (self.n, self.m);
        let p = PARAMS_PER_BODY * n;
        {
            let (q, qd) = (&y[..n], &y[n..2 * n]);
            self.sensor.measure_joints(q, qd, &mut self.q_meas, &mut self.qd_meas);
            for i in 0..n {
                self.q_off[i] = self.q_meas[i] - q[i];
                self.qd_off[i] = self.qd_meas[i] - qd[i];
            }
        }
        let (q, rest) = y.split_at_mut(n);
        let (qd, rest) = rest.split_at_mut(n);
        let (theta, e_int) = rest.split_at_mut(p);
        self.update_state(q, qd)?;
        self.plant.force(&self.tau_hold, &mut self.f_true);
        self.sensor.measure_force(&self.f_true, period, &mut self.f_meas);
        let des = Desired {
            x_pd: &self.x_pd,
            xd_pd: &self.xd_pd,
            xdd_pd: &self.xdd_pd,
            f_d: &self.f_d,
        };
        let (cs, qc, qdc) = match self.cs_meas.as_mut() {
            Some(c) => (c, &self.q_meas, &self.qd_meas),
            None => (&mut self.cs, &self.q_true, &self.qd_true),
        };
        self.ctrl.compute(
            &self.model,
            &mut self.data,
            cs,
            qc,
            qdc,
            theta,
            e_int,
            &des,
            ForceInput::Measured(&self.f_meas),
        )?;
        self.tau_prev.copy_from_slice(&self.tau_hold);
        self.ctrl.limit_rate(&self.tau_prev, period);
        self.tau_hold.copy_from_slice(self.ctrl.tau());
        for (t, d) in theta.iter_mut().zip(self.ctrl.theta_dot()) {
            *t += period * d;
        }
        for j in 0..m {
            e_int[j] += period * self.ctrl.e_f()[j];
            if let Some(b) = self.e_f_max {
                e_int[j] = e_int[j].clamp(-b, b);
            }
        }
        Ok(())
    }
}

/// A closed-loop simulation (see the module docs).
#[derive(Clone, Debug)]
pub struct Simulation {
    cfg: SimConfig,
    ratio: usize,
    w: Work,
    y: Vec<f64>,
    y0: Vec<f64>,
    k: [Vec<f64>; 4],
    /// β scratch (r) for the start β̂₀ = K Θ̂₀.
    beta: Vec<f64>,
}

impl Simulation {
    /// Validates the configuration and allocates every buffer.
    pub fn new(plant: &Model, surface: Arc<dyn Surface>, cfg: SimConfig) -> Result<Simulation> {
        let n = plant.n();
        let cs = ConstraintSpace::new(plant, surface)?;
        let m = cs.m();
        if !(cfg.dt > 0.0 && cfg.dt.is_finite()) {
            return Err(Error::Invalid(format!("dt: must be finite and > 0, got {}", cfg.dt)));
        }
        let cdt = cfg.control_dt.unwrap_or(cfg.dt);
        let ratio = (cdt / cfg.dt).round();
        if !(cdt > 0.0) || ratio < 1.0 || (ratio * cfg.dt - cdt).abs() > 1e-9 * cdt {
            return Err(Error::Invalid(format!(
                "control_dt: must be a positive whole multiple of dt = {}, got {cdt}",
                cfg.dt
            )));
        }
        if cfg.mode == Mode::Continuous {
            if cfg.control_dt.is_some() && ratio != 1.0 {
                return Err(Error::Invalid(
                    "control_dt: only the sampled mode has a control period".into(),
                ));
            }
            if cfg.sensor.force_filter_tau > 0.0 {
                return Err(Error::Invalid(
                    "force_filter_tau: the force filter needs mode='sampled' (the continuous mode closes the force loop exactly)".into(),
                ));
            }
            if cfg.controller.tau_rate_max.is_some() {
                return Err(Error::Invalid(
                    "tau_rate_max: the rate limit needs mode='sampled'".into(),
                ));
            }
        }
        if cfg.log_every == 0 {
            return Err(Error::Invalid("log_every: must be >= 1".into()));
        }
        if !(cfg.qd_max > 0.0) || !(cfg.max_separation > 0.0) {
            return Err(Error::Invalid("qd_max and max_separation must be > 0".into()));
        }
        let theta_true = plant.parameters();
        if let Some(t) = &cfg.theta_hat0 {
            check_vector("theta_hat0", t, PARAMS_PER_BODY * n)?;
        }
        let ctrl = Controller::new(plant, m, cfg.controller.clone())?;
        let r = cfg.controller.base.as_ref().map_or(0, |b| b.rank());
        let dim = 2 * n + PARAMS_PER_BODY * n + m;
        let cs_meas = if cfg.sensor.has_joint_noise() {
            Some(cs.clone())
        } else {
            None
        };
        let w = Work {
            model: plant.clone(),
            n,
            m,
            mode: cfg.mode,
            contact: cfg.contact,
            theta_true,
            data: Data::new(plant),
            cs,
            cs_meas,
            plant: Plant::new(n, m, cfg.contact)?,
            ctrl,
            sensor: Sensor::new(cfg.sensor, m)?,
            e_f_max: cfg.controller.e_f_max,
            x_pd: vec![0.0; n - m],
            xd_pd: vec![0.0; n - m],
            xdd_pd: vec![0.0; n - m],
            f_d: vec![0.0; m],
            q_true: vec![0.0; n],
            qd_true: vec![0.0; n],
            q_meas: vec![0.0; n],
            qd_meas: vec![0.0; n],
            q_off: vec![0.0; n],
            qd_off: vec![0.0; n],
            f_off: vec![0.0; m],
            f_meas: vec![0.0; m],
            b_meas: vec![0.0; m],
            f_true: vec![0.0; m],
            qdd: vec![0.0; n],
            tau_hold: vec![0.0; n],
            tau_prev: vec![0.0; n],
            tau_used: vec![0.0; n],
            rec: Record {
                tau: vec![0.0; n],
                f: vec![0.0; m],
                x_c: vec![0.0; n],
                e_p: vec![0.0; n - m],
                v: 0.0,
                v_dot: 0.0,
                violation: 0.0,
                in_contact: true,
            },
        };
        Ok(Simulation {
            cfg,
            ratio: ratio as usize,
            w,
            y: vec![0.0; dim],
            y0: vec![0.0; dim],
            k: [vec![0.0; dim], vec![0.0; dim], vec![0.0; dim], vec![0.0; dim]],
            beta: vec![0.0; r],
        })
    }

    pub fn n(&self) -> usize {
        self.w.n
    }
    pub fn m(&self) -> usize {
        self.w.m
    }
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// A log large enough for a trajectory of `samples` rows.
    pub fn make_log(&self, samples: usize) -> SimLog {
        SimLog::with_capacity_base(
            SimLog::samples_for(samples.saturating_sub(1), self.cfg.log_every),
            self.w.n,
            self.w.m,
            self.beta.len(),
        )
    }

    /// Runs from (q0, q̇0) along `traj` (N samples, N − 1 steps) into `log`
    /// (cleared first; it must come from [`Simulation::make_log`] or
    /// [`SimLog::with_capacity`] with enough room). Errors only for invalid
    /// inputs; events during the run end up in `log.status`. `progress` is
    /// called with the completed fraction about every 1 %.
    pub fn run(
        &mut self,
        q0: &[f64],
        qd0: &[f64],
        traj: &Trajectory<'_>,
        log: &mut SimLog,
        mut progress: Option<&mut dyn FnMut(f64)>,
    ) -> Result<()> {
        let (n, m) = (self.w.n, self.w.m);
        let p = PARAMS_PER_BODY * n;
        check_vector("q0", q0, n)?;
        check_vector("qd0", qd0, n)?;
        let big_n = traj.samples(n, m)?;
        let steps = big_n - 1;
        if log.n != n || log.m != m || log.r != self.beta.len() {
            return Err(Error::Invalid(format!(
                "log: made for n = {}, m = {}, r = {}, used for n = {n}, m = {m}, r = {}",
                log.n,
                log.m,
                log.r,
                self.beta.len()
            )));
        }
        if log.capacity() < SimLog::samples_for(steps, self.cfg.log_every) {
            return Err(Error::Invalid(format!(
                "log: room for {} samples, the run needs {}",
                log.capacity(),
                SimLog::samples_for(steps, self.cfg.log_every)
            )));
        }
        // start on the surface (rigid contact)
        self.w.cs.update(&self.w.model, &mut self.w.data, q0, qd0)?;
        if self.cfg.contact.is_rigid() {
            let xf = self.w.cs.x_f().iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let xfd = self.w.cs.x_c_dot()[..m].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if xf > 1e-6 || xfd > 1e-6 {
                return Err(Error::Invalid(format!(
                    "q0, qd0: a rigid contact must start on the surface (|x_f| = {xf:.3e}, |dx_f/dt| = {xfd:.3e}); use ConstraintSpace.project / solve_ik"
                )));
            }
        }
        log.clear();
        self.w.sensor.reset();
        self.w.plant.close();
        self.y[..n].copy_from_slice(q0);
        self.y[n..2 * n].copy_from_slice(qd0);
        match &self.cfg.theta_hat0 {
            Some(t) => self.y[2 * n..2 * n + p].copy_from_slice(t),
            None => {
                let (y, w) = (&mut self.y, &self.w);
                y[2 * n..2 * n + p].copy_from_slice(&w.theta_true);
            }
        }
        if let Some(b) = &self.cfg.controller.base {
            // β̂₀ = K Θ̂₀, embedded (dependent entries 0)
            b.embed(&mut self.y[2 * n..2 * n + p], &mut self.beta);
        }
        self.y[2 * n + p..].iter_mut().for_each(|x| *x = 0.0);
        self.w.tau_hold.iter_mut().for_each(|x| *x = 0.0);
        self.w.q_off.iter_mut().for_each(|x| *x = 0.0);
        self.w.qd_off.iter_mut().for_each(|x| *x = 0.0);
        self.w.f_off.iter_mut().for_each(|x| *x = 0.0);

        let dt = self.cfg.dt;
        let period = dt * self.ratio as f64;
        let every = (steps / 100).max(1);
        let mut lost: Option<(usize, f64)> = None;
        let mut status = RunStatus {
            status: Status::Ok,
            steps,
            time: steps as f64 * dt,
            message: None,
        };
        let mut k = 0usize;
        loop {
            let t = k as f64 * dt;
            let last = k == steps;
            match self.step(traj, k, t, period, last, log) {
                Ok(ev) => {
                    if let Some(ev) = ev {
                        match ev {
                            Status::LostContact => {
                                if lost.is_none() {
                                    lost = Some((k, t));
                                }
                                if self.cfg.stop_on_lost_contact {
                                    status = RunStatus {
                                        status: Status::LostContact,
                                        steps: k,
                                        time: t,
                                        message: None,
                                    };
                                    break;
                                }
                            }
                            s => {
                                // a divergence is found in the state at t_k+1
                                let time = if s == Status::Diverged { t + dt } else { t };
                                status = RunStatus {
                                    status: s,
                                    steps: k,
                                    time,
                                    message: None,
                                };
                                break;
                            }
                        }
                    }
                }
                Err(e) => {
                    let s = match e {
                        Error::Singular { .. } => Status::Singular,
                        Error::NonFinite { .. } => Status::Diverged,
                        _ => Status::Error,
                    };
                    status = RunStatus {
                        status: s,
                        steps: k,
                        time: t,
                        message: Some(e.to_string()),
                    };
                    break;
                }
            }
            if last {
                break;
            }
            k += 1;
            if let Some(cb) = progress.as_mut() {
                if k % every == 0 {
                    cb(k as f64 / steps as f64);
                }
            }
        }
        if status.status == Status::Ok {
            if let Some((k, t)) = lost {
                status = RunStatus {
                    status: Status::LostContact,
                    steps,
                    time: t,
                    message: Some(format!("contact first lost at step {k}")),
                };
            }
        }
        log.status = status;
        if let Some(cb) = progress.as_mut() {
            cb(1.0);
        }
        Ok(())
    }

    /// Step k from t_k: the first stage (with the log row at t_k), then the
    /// other three unless `last`. Returns an event, if any.
    fn step(
        &mut self,
        traj: &Trajectory<'_>,
        k: usize,
        t: f64,
        period: f64,
        last: bool,
        log: &mut SimLog,
    ) -> Result<Option<Status>> {
        let (n, m) = (self.w.n, self.w.m);
        let p = PARAMS_PER_BODY * n;
        let w = &mut self.w;
        w.desired(traj, k, 0.0);
        let was_in_contact = w.plant.in_contact();
        // per-step held sensor offsets (continuous mode)
        if self.cfg.mode == Mode::Continuous {
            w.sensor.force_offset(&mut w.f_off);
            if w.cs_meas.is_some() {
                let (q, qd) = (&self.y[..n], &self.y[n..2 * n]);
                w.sensor.measure_joints(q, qd, &mut w.q_meas, &mut w.qd_meas);
                for i in 0..n {
                    w.q_off[i] = w.q_meas[i] - q[i];
                    w.qd_off[i] = w.qd_meas[i] - qd[i];
                }
            }
        }
        // closing of an open unilateral rigid contact: plastic impact
        let mut updated = false;
        if let ContactModel::Rigid { unilateral: true, .. } = w.contact {
            if !w.plant.in_contact() {
                let (q, qd) = self.y.split_at_mut(n);
                let qd = &mut qd[..n];
                w.update_state(q, qd)?;
                if w.cs.x_f().iter().all(|x| *x >= 0.0) {
                    w.plant.impact(&w.cs, qd);
                    w.plant.close();
                } else {
                    updated = true;
                }
            }
        }
        if self.cfg.mode == Mode::Sampled && k % self.ratio == 0 && !last {
            w.sample(&mut self.y, period)?;
            updated = true;
        }
        w.derivative(&self.y, &mut self.k[0], true, updated)?;
        if k % self.cfg.log_every == 0 || last {
            push_row(log, t, &self.y, n, m, p, w);
        }
        // events at t_k
        let sep = w.cs.x_f().iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if sep > self.cfg.max_separation {
            return Ok(Some(Status::LeftWorkspace));
        }
        // a loss is a transition from contact to no contact (a soft start at
        // x_f = 0 is "not yet in contact", not a loss)
        let now = w.plant.in_contact();
        let lost = k > 0 && was_in_contact && !now;
        if last {
            return Ok(if lost { Some(Status::LostContact) } else { None });
        }
        // RK4
        let h = self.cfg.dt;
        self.y0.copy_from_slice(&self.y);
        for stage in 1..4 {
            let (c, frac) = if stage < 3 { (0.5, 0.5) } else { (1.0, 1.0) };
            for i in 0..self.y.len() {
                self.y[i] = self.y0[i] + c * h * self.k[stage - 1][i];
            }
            w.desired(traj, k, frac);
            let (_, rest) = self.k.split_at_mut(stage);
            w.derivative(&self.y, &mut rest[0], false, false)?;
        }
        for i in 0..self.y.len() {
            self.y[i] = self.y0[i] + h / 6.0 * (self.k[0][i] + 2.0 * self.k[1][i] + 2.0 * self.k[2][i] + self.k[3][i]);
        }
        if let Some(b) = self.w.e_f_max {
            for x in self.y[2 * n + p..].iter_mut() {
                *x = x.clamp(-b, b);
            }
        }
        if self.y.iter().any(|x| !x.is_finite()) || self.y[n..2 * n].iter().any(|x| x.abs() > self.cfg.qd_max) {
            return Ok(Some(Status::Diverged));
        }
        Ok(if lost { Some(Status::LostContact) } else { None })
    }
}

fn push_row(log: &mut SimLog, t: f64, y: &[f64], n: usize, m: usize, p: usize, w: &Work) {
    log.t.push(t);
    log.q.extend_from_slice(&y[..n]);
    log.qd.extend_from_slice(&y[n..2 * n]);
    log.theta_hat.extend_from_slice(&y[2 * n..2 * n + p]);
    if let Some(b) = &w.ctrl.config().base {
        log.beta_hat.extend(b.independent.iter().map(|&c| y[2 * n + c]));
    }
    log.e_int.extend_from_slice(&y[2 * n + p..2 * n + p + m]);
    log.tau.extend_from_slice(&w.rec.tau);
    log.x_c.extend_from_slice(&w.rec.x_c);
    log.x_pd.extend_from_slice(&w.x_pd);
    log.e_p.extend_from_slice(&w.rec.e_p);
    log.f.extend_from_slice(&w.rec.f);
    log.f_d.extend_from_slice(&w.f_d);
    log.v.push(w.rec.v);
    log.v_dot_pred.push(w.rec.v_dot);
    log.constraint_violation.push(w.rec.violation);
    log.in_contact.push(w.rec.in_contact);
}
