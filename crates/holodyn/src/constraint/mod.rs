//! The constraint layer of the paper, Sec. 2.2: surfaces X_c = Φ(p) (10)–(14),
//! the constraint-space model M_c, C_c, G_c, Ȳ_c of (20)–(25) with [P1]–[P3],
//! and inverse kinematics in constraint coordinates.
//!
//! * [`surface`]: the [`Surface`] trait and the built-in surfaces;
//! * [`space`]: the allocation-free [`ConstraintSpace`] workspace;
//! * [`ik`]: [`solve_ik`] (Levenberg–Marquardt on X_c(q) − target).

mod dense;

pub mod ik;
pub mod space;
pub mod surface;

pub use ik::{project_onto_surface, solve_ik, wrap_angle, IkOptions, IkSolution};
pub use space::{e_f, ConstraintSpace, JC_COND_MAX};
pub use surface::{
    orthogonality_residual, Cylinder, Edge, FnSurface, JacDotFn, JacFn, PhiFn, PlanarCircle, PlanarLine, Plane, Sphere,
    Surface, ORTHOGONALITY_TOL,
};
