//! `holodyn.Simulation`: conversion of the keyword arguments into
//! `holodyn::sim::SimConfig`, of the trajectories into slices and of the
//! `SimLog` into a dict of NumPy arrays. No maths here.

use holodyn::base_parameters::{base_parameters as compute_base_parameters, BaseParameterOptions};
use holodyn::contact::{ContactModel, SensorConfig};
use holodyn::control::{BaseSelection, ControlLaw, ControllerConfig, PdGains};
use holodyn::model::Model;
use holodyn::model::PARAMS_PER_BODY;
use holodyn::sim::{Mode, SimConfig, SimLog, Simulation, Status, Trajectory};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyDictMethods};

use crate::constraint::PySurface;
use crate::convert::{array2_rows, matrix, vector, IntoPy};
use crate::model::PyModel;
use crate::regressor::PyBaseParameters;

/// `base_parameters=`: False/None (adapt Θ), True (computed from the plant
/// with the default options) or a `BaseParameters` object.
fn base_selection(obj: Option<&Bound<'_, PyAny>>, model: &Model) -> PyResult<Option<BaseSelection>> {
    let Some(obj) = obj else { return Ok(None) };
    if obj.is_none() {
        return Ok(None);
    }
    if let Ok(bp) = obj.cast::<PyBaseParameters>() {
        return Ok(Some(BaseSelection::from_base_parameters(&bp.get().inner).py()?));
    }
    match obj.extract::<bool>() {
        Ok(false) => Ok(None),
        Ok(true) => {
            let bp = compute_base_parameters(model, &BaseParameterOptions::default()).py()?;
            Ok(Some(BaseSelection::from_base_parameters(&bp).py()?))
        }
        Err(_) => Err(PyValueError::new_err(format!(
            "base_parameters: expected False, True or a BaseParameters object, got {}",
            obj.get_type().name()?
        ))),
    }
}

/// A float or a length-`len` vector (a diagonal gain).
fn diag(obj: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(vec![x; len]);
    }
    Ok(vector(obj, name, Some(len))?.as_slice().to_vec())
}

fn pd_gains(obj: Option<&Bound<'_, PyAny>>) -> PyResult<PdGains> {
    let mut g = PdGains::default();
    let Some(obj) = obj else { return Ok(g) };
    if obj.is_none() {
        return Ok(g);
    }
    let d = obj.cast::<PyDict>().map_err(|_| {
        PyValueError::new_err("pd_gains: expected a dict with keys kp_motion, kd_motion, kp_force, ki_force")
    })?;
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        let val: f64 = v
            .extract()
            .map_err(|_| PyValueError::new_err(format!("pd_gains['{key}']: expected a float")))?;
        match key.as_str() {
            "kp_motion" => g.kp_motion = val,
            "kd_motion" => g.kd_motion = val,
            "kp_force" => g.kp_force = val,
            "ki_force" => g.ki_force = val,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "pd_gains: unknown key '{key}' (expected kp_motion, kd_motion, kp_force, ki_force)"
                )))
            }
        }
    }
    Ok(g)
}

/// A closed-loop simulation of the plant (true parameters) on a surface
/// under the hybrid adaptive law or a baseline, integrated in Rust.
#[pyclass(name = "Simulation", module = "holodyn._holodyn")]
pub struct PySimulation {
    sim: Simulation,
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (
        plant, surface, *, controller = "adaptive", mode = "continuous", dt = 1e-3, control_dt = None,
        contact = "rigid", stiffness = 1e4, damping = 0.0, unilateral = false, baumgarte = (10.0, 10.0),
        kp = 5.0, kF = 1.0, kf = 5.0, K = None, U = None, sigma0 = 0.0, theta_bound = f64::INFINITY,
        theta_hat0 = None, pd_gains = None, force_noise = 0.0, force_bias = 0.0, force_filter_tau = 0.0,
        joint_noise = 0.0, seed = 0, tau_max = None, tau_rate_max = None, e_F_max = None, log_every = 1,
        base_parameters = None
    ))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        plant: PyRef<'_, PyModel>,
        surface: PyRef<'_, PySurface>,
        controller: &str,
        mode: &str,
        dt: f64,
        control_dt: Option<f64>,
        contact: &str,
        stiffness: f64,
        damping: f64,
        unilateral: bool,
        baumgarte: (f64, f64),
        kp: f64,
        kF: f64,
        kf: f64,
        K: Option<&Bound<'_, PyAny>>,
        U: Option<&Bound<'_, PyAny>>,
        sigma0: f64,
        theta_bound: f64,
        theta_hat0: Option<&Bound<'_, PyAny>>,
        pd_gains: Option<&Bound<'_, PyAny>>,
        force_noise: f64,
        force_bias: f64,
        force_filter_tau: f64,
        joint_noise: f64,
        seed: u64,
        tau_max: Option<f64>,
        tau_rate_max: Option<f64>,
        e_F_max: Option<f64>,
        log_every: usize,
        base_parameters: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySimulation> {
        let model = &*plant.model;
        let n = model.n();
        let law = match controller {
            "adaptive" => ControlLaw::Adaptive,
            "fixed" => ControlLaw::Fixed,
            "hybrid_pd" => ControlLaw::HybridPd(self::pd_gains(pd_gains)?),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "controller: expected 'adaptive', 'fixed' or 'hybrid_pd', got '{controller}'"
                )))
            }
        };
        let mode = match mode {
            "continuous" => Mode::Continuous,
            "sampled" => Mode::Sampled,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "mode: expected 'continuous' or 'sampled', got '{mode}'"
                )))
            }
        };
        let contact = match contact {
            "rigid" => ContactModel::Rigid {
                alpha: baumgarte.0,
                beta: baumgarte.1,
                unilateral,
            },
            "soft" => {
                if unilateral {
                    return Err(PyValueError::new_err(
                        "unilateral: only for contact='rigid' (a soft contact is unilateral by nature)",
                    ));
                }
                ContactModel::Soft { stiffness, damping }
            }
            _ => {
                return Err(PyValueError::new_err(format!(
                    "contact: expected 'rigid' or 'soft', got '{contact}'"
                )))
            }
        };
        let mut cc = ControllerConfig::new(n);
        cc.law = law;
        cc.kp = kp;
        cc.k_force_int = kF;
        cc.kf = kf;
        if let Some(k) = K {
            cc.k_diag = diag(k, "K", n)?;
        }
        if let Some(u) = U {
            cc.u_diag = diag(u, "U", PARAMS_PER_BODY * n)?;
        }
        cc.sigma0 = sigma0;
        cc.theta_bound = theta_bound;
        cc.tau_max = tau_max;
        cc.tau_rate_max = tau_rate_max;
        cc.e_f_max = e_F_max;
        cc.base = base_selection(base_parameters, model)?;
        let mut cfg = SimConfig::new(n);
        cfg.controller = cc;
        cfg.contact = contact;
        cfg.mode = mode;
        cfg.dt = dt;
        cfg.control_dt = control_dt;
        cfg.sensor = SensorConfig {
            force_noise,
            force_bias,
            force_filter_tau,
            joint_noise,
            seed,
        };
        cfg.theta_hat0 = match theta_hat0 {
            Some(t) if !t.is_none() => Some(vector(t, "theta_hat0", Some(PARAMS_PER_BODY * n))?.as_slice().to_vec()),
            _ => None,
        };
        cfg.log_every = log_every;
        let sim = Simulation::new(model, surface.inner.clone(), cfg).py()?;
        Ok(PySimulation { sim })
    }

    /// Runs from (q0, qd0) along the desired trajectories sampled at dt
    /// (x_pd, xd_pd, xdd_pd: (N, n−m); f_d: (N, m)); returns the log dict.
    #[pyo3(signature = (q0, qd0, x_pd, xd_pd, xdd_pd, f_d, progress = None))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        q0: &Bound<'py, PyAny>,
        qd0: &Bound<'py, PyAny>,
        x_pd: &Bound<'py, PyAny>,
        xd_pd: &Bound<'py, PyAny>,
        xdd_pd: &Bound<'py, PyAny>,
        f_d: &Bound<'py, PyAny>,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (n, m) = (self.sim.n(), self.sim.m());
        let p = n - m;
        let q0 = vector(q0, "q0", Some(n))?;
        let qd0 = vector(qd0, "qd0", Some(n))?;
        let x = matrix(x_pd, "x_pd", None, p)?;
        let rows = x.rows();
        let xd = matrix(xd_pd, "xd_pd", Some(rows), p)?;
        let xdd = matrix(xdd_pd, "xdd_pd", Some(rows), p)?;
        let fd = matrix(f_d, "f_d", Some(rows), m)?;
        let traj = Trajectory {
            x_pd: x.as_slice(),
            xd_pd: xd.as_slice(),
            xdd_pd: xdd.as_slice(),
            f_d: fd.as_slice(),
        };
        let mut log = self.sim.make_log(rows);
        let mut cb_err: Option<PyErr> = None;
        let mut cb = |frac: f64| {
            if cb_err.is_none() {
                if let Some(f) = progress.as_ref() {
                    if let Err(e) = f.call1((frac,)) {
                        cb_err = Some(e);
                    }
                }
            }
        };
        let has_cb = progress.is_some();
        let res = if has_cb {
            self.sim
                .run(q0.as_slice(), qd0.as_slice(), &traj, &mut log, Some(&mut cb))
        } else {
            self.sim.run(q0.as_slice(), qd0.as_slice(), &traj, &mut log, None)
        };
        res.py()?;
        if let Some(e) = cb_err {
            return Err(e);
        }
        log_to_dict(py, log, n, m)
    }

    #[getter]
    fn n(&self) -> usize {
        self.sim.n()
    }
    #[getter]
    fn m(&self) -> usize {
        self.sim.m()
    }
    fn __repr__(&self) -> String {
        let c = self.sim.config();
        format!(
            "Simulation(n={}, m={}, controller={:?}, mode={:?}, contact={:?}, dt={})",
            self.sim.n(),
            self.sim.m(),
            c.controller.law,
            c.mode,
            c.contact,
            c.dt
        )
    }
}

fn log_to_dict<'py>(py: Python<'py>, log: SimLog, n: usize, m: usize) -> PyResult<Bound<'py, PyDict>> {
    let k = log.len();
    let d = PyDict::new(py);
    let p = n - m;
    d.set_item("t", PyArray1::from_vec(py, log.t))?;
    for (name, data, w) in [
        ("q", log.q, n),
        ("qd", log.qd, n),
        ("tau", log.tau, n),
        ("x_c", log.x_c, n),
        ("x_pd", log.x_pd, p),
        ("e_p", log.e_p, p),
        ("f", log.f, m),
        ("f_d", log.f_d, m),
        ("e_F", log.e_int, m),
        ("theta_hat", log.theta_hat, PARAMS_PER_BODY * n),
    ] {
        d.set_item(name, array2_rows(py, data, k, w)?)?;
    }
    if log.r > 0 {
        d.set_item("beta_hat", array2_rows(py, log.beta_hat, k, log.r)?)?;
    }
    d.set_item("V", PyArray1::from_vec(py, log.v))?;
    d.set_item("V_dot_pred", PyArray1::from_vec(py, log.v_dot_pred))?;
    d.set_item("constraint_violation", PyArray1::from_vec(py, log.constraint_violation))?;
    d.set_item("in_contact", PyArray1::from_vec(py, log.in_contact))?;
    let st = &log.status;
    let status = match (st.status, &st.message) {
        (Status::Error, Some(msg)) => format!("error: {msg}"),
        (s, _) => s.as_str().to_string(),
    };
    d.set_item("status", status)?;
    d.set_item("status_time", st.time)?;
    d.set_item("steps", st.steps)?;
    d.set_item("message", st.message.clone())?;
    Ok(d)
}
