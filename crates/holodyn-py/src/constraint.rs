//! PLACEHOLDER for `holodyn._holodyn.Surface` (the real bindings are written
//! in parallel in another branch): just enough to build a Simulation.

use std::sync::Arc;

use holodyn::constraint::{PlanarLine, Plane, Sphere, Surface};
use holodyn::TaskSpace;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::convert::IntoPy;

/// A constraint surface (placeholder).
#[pyclass(name = "Surface", module = "holodyn._holodyn", frozen)]
pub struct PySurface {
    pub inner: Arc<dyn Surface>,
}

#[pymethods]
impl PySurface {
    #[staticmethod]
    fn plane(point: [f64; 3], normal: [f64; 3]) -> PyResult<PySurface> {
        Ok(PySurface { inner: Arc::new(Plane::new(point, normal).py()?) })
    }

    #[staticmethod]
    fn sphere(center: [f64; 3], radius: f64) -> PyResult<PySurface> {
        Ok(PySurface { inner: Arc::new(Sphere::new(center, radius).py()?) })
    }

    #[staticmethod]
    #[pyo3(signature = (point, normal, task = "planar_xy"))]
    fn line(point: [f64; 2], normal: [f64; 2], task: &str) -> PyResult<PySurface> {
        let t = match task {
            "planar_xy" => TaskSpace::PlanarXY,
            "planar_xy_phi" => TaskSpace::PlanarXYPhi,
            _ => return Err(PyValueError::new_err(format!("task: expected 'planar_xy' or 'planar_xy_phi', got '{task}'"))),
        };
        Ok(PySurface { inner: Arc::new(PlanarLine::new(point, normal, t).py()?) })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }
    #[getter]
    fn m(&self) -> usize {
        self.inner.m()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }
}
