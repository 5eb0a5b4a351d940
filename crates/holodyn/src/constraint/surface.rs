//! Constraint surfaces: the map X_c = Φ(p) = [x_f; x_p] of the paper (10),
//! its Jacobian J_φ = ∂Φ/∂p (11) and the Hessian term
//! J̇_φ = Σ_k (∂J_φ/∂p_k) ṗ_k.
//!
//! Conventions (docs/design.md, "The constraint-space model"):
//! * x_f (m entries) is the signed normal coordinate, **positive into the
//!   environment**, zero on the surface;
//! * x_p (n − m entries) are tangential and orientation coordinates whose
//!   gradients are orthogonal to those of x_f, J_p J_fᵀ = 0 (12), with the
//!   Euclidean inner product of p-space.
//!
//! Spatial surfaces (n = 6, p = [x, y, z, α, β, γ]) keep the ZYX Euler
//! angles as the last three constraint coordinates: x_f depends on the
//! position r = [x, y, z] only, so the two gradient blocks never overlap.
//! Planar surfaces work for p = [x, y] (n = 2) and p = [x, y, φ] (n = 3,
//! with φ as the last constraint coordinate).

use nalgebra::DMatrix;

use crate::error::{check_finite, check_matrix, Error, Result};
use crate::model::TaskSpace;
use crate::spatial::Vec3;

/// Relative tolerance of the orthogonality check (12):
/// |J_p,i · J_f,j| ≤ `ORTHOGONALITY_TOL` · ‖J_p,i‖ · ‖J_f,j‖.
pub const ORTHOGONALITY_TOL: f64 = 1e-9;

/// A constraint surface in task coordinates: X_c = Φ(p) = [x_f; x_p] (10).
///
/// Implementations must not allocate in [`Surface::eval`] and
/// [`Surface::eval_dot`] (the constraint-space workspace calls them in
/// every control step).
pub trait Surface: Send + Sync {
    /// A short human-readable name used in error messages.
    fn name(&self) -> &str;
    /// Task dimension n (length of p and X_c).
    fn dim(&self) -> usize;
    /// Number m of normal (force-controlled) coordinates x_f.
    fn m(&self) -> usize;
    /// Writes X_c = Φ(p) into `x_c` (length n) and J_φ = ∂Φ/∂p into
    /// `j_phi` (n×n).
    fn eval(&self, p: &[f64], x_c: &mut [f64], j_phi: &mut DMatrix<f64>) -> Result<()>;
    /// Writes J̇_φ = Σ_k (∂J_φ/∂p_k) ṗ_k into `j_phi_dot` (n×n).
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_phi_dot: &mut DMatrix<f64>) -> Result<()>;
    /// Whether constraint coordinate `i` is an angle (differences of it are
    /// wrapped to (−π, π] by the inverse kinematics).
    fn is_angle(&self, _i: usize) -> bool {
        false
    }
    /// How many trailing task coordinates Φ passes through unchanged (0 by
    /// default): a promise that, with b = dim − `pass_through()`,
    /// x_c,i = p_i for i ≥ b, J_φ = diag(J_φ,11, I) and
    /// J̇_φ = diag(J̇_φ,11, 0) with b × b leading blocks — the Euler angles of
    /// the spatial surfaces (3) and φ of the planar ones with n = 3 (1). The
    /// constraint space then forms J_c = J_φ J_a and J̇_c (20), (21) from the
    /// leading blocks only (the other rows are those of J_a and J̇_a).
    fn pass_through(&self) -> usize {
        0
    }
    /// Checks the orthogonality condition (12) J_p J_fᵀ = 0 at `p`; returns
    /// the largest relative residual |J_p,i · J_f,j| / (‖J_p,i‖ ‖J_f,j‖), or an
    /// error naming the surface and the residual when it exceeds
    /// [`ORTHOGONALITY_TOL`]. Allocates (a diagnostic, not a control-loop call).
    fn check_orthogonality(&self, p: &[f64]) -> Result<f64> {
        let n = self.dim();
        let mut x = vec![0.0; n];
        let mut j = DMatrix::zeros(n, n);
        self.eval(p, &mut x, &mut j)?;
        let r = orthogonality_residual(&j, self.m());
        check_orthogonality_value(self.name(), p, r)?;
        Ok(r)
    }
}

/// The largest relative residual of (12) for a J_φ whose first `m` rows are J_f.
/// A zero gradient row counts as a failure (J_f and J_p must have full row rank).
pub fn orthogonality_residual(j_phi: &DMatrix<f64>, m: usize) -> f64 {
    orthogonality_residual_leading(j_phi, m, j_phi.nrows())
}

/// [`orthogonality_residual`] of a J_φ = diag(J_φ,11, I) with a b × b leading
/// block (what [`Surface::pass_through`] promises, b > m): the pairs of rows
/// within the block, over its b columns. The other pairs are exactly
/// orthogonal (each row is zero where the other is not), and the columns
/// left out add only exact zeros to the sums, so the result is the full
/// one's, bit for bit.
pub(crate) fn orthogonality_residual_leading(j_phi: &DMatrix<f64>, m: usize, b: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..m {
        for k in m..b {
            let r = pair_residual_cols(j_phi, i, k, b);
            if !(r <= worst) {
                worst = r;
            }
        }
    }
    worst
}

/// |∇x_i · ∇x_k| / (‖∇x_i‖ ‖∇x_k‖) for rows i, k of J_φ: the residual of (12)
/// between one normal and one tangential coordinate; infinite for a zero row.
pub(crate) fn pair_residual(j_phi: &DMatrix<f64>, i: usize, k: usize) -> f64 {
    pair_residual_cols(j_phi, i, k, j_phi.ncols())
}

/// [`pair_residual`] over the first `cols` columns.
fn pair_residual_cols(j_phi: &DMatrix<f64>, i: usize, k: usize, cols: usize) -> f64 {
    let (mut dot, mut ni, mut nk) = (0.0, 0.0, 0.0);
    for c in 0..cols {
        let (a, b) = (j_phi[(i, c)], j_phi[(k, c)]);
        dot += a * b;
        ni += a * a;
        nk += b * b;
    }
    let denom = (ni * nk).sqrt();
    if denom > 0.0 {
        dot.abs() / denom
    } else {
        f64::INFINITY
    }
}

pub(crate) fn check_orthogonality_value(name: &str, p: &[f64], residual: f64) -> Result<()> {
    if residual <= ORTHOGONALITY_TOL {
        Ok(())
    } else {
        Err(Error::Invalid(format!(
            "surface '{name}' violates the orthogonality condition (12) J_p J_f^T = 0 at p = {p:?}: \
             relative residual {residual:.3e} > {ORTHOGONALITY_TOL:.0e} (or a zero gradient row)"
        )))
    }
}

fn check_args(s: &dyn Surface, p: &[f64], out_len: usize, j: &DMatrix<f64>) -> Result<()> {
    let n = s.dim();
    if p.len() != n || out_len != n {
        return Err(Error::Shape {
            name: format!("surface '{}' input/output", s.name()),
            expected: format!("({n},)"),
            got: format!("p ({},), out ({},)", p.len(), out_len),
        });
    }
    check_matrix("surface Jacobian buffer", j.nrows(), j.ncols(), n, n)?;
    check_finite("p", p)
}

fn vec3(name: &str, v: [f64; 3]) -> Result<Vec3> {
    check_finite(name, &v)?;
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn unit3(name: &str, v: [f64; 3]) -> Result<Vec3> {
    let v = vec3(name, v)?;
    let norm = v.norm();
    if !(norm > 1e-12) {
        return Err(Error::Invalid(format!("{name} {:?} has zero length", v.as_slice())));
    }
    Ok(v / norm)
}

fn positive(name: &str, r: f64) -> Result<f64> {
    if !(r > 0.0) || !r.is_finite() {
        return Err(Error::Invalid(format!("{name} must be finite and > 0, got {r}")));
    }
    Ok(r)
}

/// A unit vector perpendicular to the unit vector `n`: world x projected onto
/// the plane ⟂ n, or world y when n is nearly along x.
fn perpendicular(n: &Vec3) -> Vec3 {
    let a = if n.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
    (a - n * a.dot(n)).normalize()
}

/// Zeroes `j` through its contiguous storage: nalgebra's `DMatrix::fill`
/// walks the entries one at a time with their strides (~270 instructions for
/// a 6 × 6, callgrind), the slice's fill is a memset.
#[inline]
fn zero(j: &mut DMatrix<f64>) {
    j.as_mut_slice().fill(0.0);
}

/// Zeroes `j` and writes the identity on the Euler-angle block (rows/cols 3..6).
#[inline]
fn spatial_orientation(p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) {
    zero(j);
    for k in 3..6 {
        x_c[k] = p[k];
        j[(k, k)] = 1.0;
    }
}

#[inline]
fn set_row3(j: &mut DMatrix<f64>, row: usize, v: &Vec3) {
    for c in 0..3 {
        j[(row, c)] = v[c];
    }
}

#[inline]
fn pos3(p: &[f64]) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}

/// The radius ρ of (a, b) = (ρ cos θ, ρ sin θ), checked away from the axis;
/// its methods give what a surface needs of the polar coordinates (ρ, θ), each
/// only when asked: θ, the gradients with respect to (a, b), and their time
/// derivatives along (ȧ, ḃ).
struct Polar {
    a: f64,
    b: f64,
    /// ρ² = a² + b²
    r2: f64,
    rho: f64,
}

fn polar(name: &str, a: f64, b: f64) -> Result<Polar> {
    let r2 = a * a + b * b;
    let rho = r2.sqrt();
    if !(rho > 1e-12) {
        return Err(Error::Singular {
            what: format!("surface '{name}' coordinates"),
            detail: format!("the angle coordinate is undefined on the axis (radial distance {rho:.3e})"),
        });
    }
    Ok(Polar { a, b, r2, rho })
}

impl Polar {
    /// θ = atan2(b, a) ∈ (−π, π].
    fn theta(&self) -> f64 {
        self.b.atan2(self.a)
    }
    /// ∇ρ = (a, b)/ρ.
    fn g_rho(&self) -> [f64; 2] {
        [self.a / self.rho, self.b / self.rho]
    }
    /// ∇θ = (−b, a)/ρ².
    fn g_theta(&self) -> [f64; 2] {
        [-self.b / self.r2, self.a / self.r2]
    }
    /// ρ ρ̇ = a ȧ + b ḃ.
    fn rho_rho_dot(&self, da: f64, db: f64) -> f64 {
        self.a * da + self.b * db
    }
    /// d/dt ∇ρ along (ȧ, ḃ).
    fn dg_rho(&self, da: f64, db: f64) -> [f64; 2] {
        let (a, b, rho, r2) = (self.a, self.b, self.rho, self.r2);
        let rd = self.rho_rho_dot(da, db);
        [da / rho - a * rd / (rho * r2), db / rho - b * rd / (rho * r2)]
    }
    /// d/dt ∇θ along (ȧ, ḃ).
    fn dg_theta(&self, da: f64, db: f64) -> [f64; 2] {
        let (a, b, r2) = (self.a, self.b, self.r2);
        let rd = self.rho_rho_dot(da, db);
        [-db / r2 + 2.0 * b * rd / (r2 * r2), da / r2 - 2.0 * a * rd / (r2 * r2)]
    }
}

// ---------------------------------------------------------------- spatial

/// A plane (n = 6, m = 1).
///
/// X_c = [x_f, t₁, t₂, α, β, γ] with d = r − r₀:
/// x_f = −n·d (n the unit outward normal, pointing out of the environment,
/// so x_f > 0 inside the material), t₁ = u·d, t₂ = w·d for the right-handed
/// orthonormal frame (u, w, n).
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    point: Vec3,
    normal: Vec3,
    u: Vec3,
    w: Vec3,
}

impl Plane {
    /// A plane through `point` with outward `normal`; u is world x projected
    /// onto the plane (world y if the normal is nearly along x), w = n × u.
    pub fn new(point: [f64; 3], normal: [f64; 3]) -> Result<Plane> {
        let n = unit3("plane normal", normal)?;
        Self::build(point, n, perpendicular(&n))
    }
    /// As [`Plane::new`] with the first tangent direction u given (its
    /// component along the normal is removed).
    pub fn with_tangent(point: [f64; 3], normal: [f64; 3], tangent: [f64; 3]) -> Result<Plane> {
        let n = unit3("plane normal", normal)?;
        let t = vec3("plane tangent", tangent)?;
        let u = t - n * t.dot(&n);
        if !(u.norm() > 1e-9 * t.norm().max(1e-300)) {
            return Err(Error::Invalid("plane tangent is parallel to the normal".into()));
        }
        Self::build(point, n, u.normalize())
    }
    fn build(point: [f64; 3], normal: Vec3, u: Vec3) -> Result<Plane> {
        Ok(Plane {
            point: vec3("plane point", point)?,
            normal,
            u,
            w: normal.cross(&u),
        })
    }
    /// The unit outward normal n.
    pub fn normal(&self) -> [f64; 3] {
        self.normal.into()
    }
    /// The tangent directions (u, w) of t₁ and t₂.
    pub fn tangents(&self) -> ([f64; 3], [f64; 3]) {
        (self.u.into(), self.w.into())
    }
}

impl Surface for Plane {
    fn name(&self) -> &str {
        "plane"
    }
    fn dim(&self) -> usize {
        6
    }
    fn m(&self) -> usize {
        1
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        spatial_orientation(p, x_c, j);
        let d = pos3(p) - self.point;
        x_c[0] = -self.normal.dot(&d);
        x_c[1] = self.u.dot(&d);
        x_c[2] = self.w.dot(&d);
        set_row3(j, 0, &(-self.normal));
        set_row3(j, 1, &self.u);
        set_row3(j, 2, &self.w);
        Ok(())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        zero(j_dot);
        Ok(())
    }
    fn is_angle(&self, i: usize) -> bool {
        i >= 3
    }
    /// α, β, γ (spatial_orientation).
    fn pass_through(&self) -> usize {
        3
    }
}

/// A sphere touched from outside (n = 6, m = 1).
///
/// X_c = [x_f, θ, ψ, α, β, γ] with d = r − c, s = √(d_x² + d_y²):
/// x_f = R − ‖d‖ (> 0 inside the ball), azimuth θ = atan2(d_y, d_x) ∈ (−π, π],
/// elevation ψ = atan2(d_z, s) ∈ [−π/2, π/2]. ∇θ and ∇ψ are tangent to the
/// sphere through r, hence orthogonal to ∇x_f (12). Undefined at the poles
/// (s = 0), which gives [`Error::Singular`].
#[derive(Clone, Debug, PartialEq)]
pub struct Sphere {
    centre: Vec3,
    radius: f64,
}

impl Sphere {
    pub fn new(centre: [f64; 3], radius: f64) -> Result<Sphere> {
        Ok(Sphere {
            centre: vec3("sphere centre", centre)?,
            radius: positive("sphere radius", radius)?,
        })
    }
    pub fn centre(&self) -> [f64; 3] {
        self.centre.into()
    }
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// The point of the sphere with azimuth θ and elevation ψ.
    pub fn point(&self, theta: f64, psi: f64) -> [f64; 3] {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = psi.sin_cos();
        (self.centre + Vec3::new(cp * ct, cp * st, sp) * self.radius).into()
    }
    /// d = r − c, the polar coordinates of (d_x, d_y) (s = √(d_x² + d_y²) and
    /// the azimuth θ) and ρ = ‖d‖: what eval and eval_dot share.
    fn parts(&self, p: &[f64]) -> Result<(Vec3, Polar, f64)> {
        let d = pos3(p) - self.centre;
        let az = polar("sphere", d.x, d.y)?;
        Ok((d, az, d.norm()))
    }
}

impl Surface for Sphere {
    fn name(&self) -> &str {
        "sphere"
    }
    fn dim(&self) -> usize {
        6
    }
    fn m(&self) -> usize {
        1
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        spatial_orientation(p, x_c, j);
        let (d, az, rho) = self.parts(p)?;
        let s = az.rho;
        let r2 = rho * rho;
        let g_theta = az.g_theta();
        x_c[0] = self.radius - rho;
        x_c[1] = az.theta();
        x_c[2] = d.z.atan2(s);
        set_row3(j, 0, &(-d / rho));
        set_row3(j, 1, &Vec3::new(g_theta[0], g_theta[1], 0.0));
        set_row3(j, 2, &(Vec3::new(-d.z * d.x / s, -d.z * d.y / s, s) / r2));
        Ok(())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        zero(j_dot);
        let v = pos3(p_dot);
        let (d, az, rho) = self.parts(p)?;
        let s = az.rho;
        let r2 = rho * rho;
        let dd = d.dot(&v);
        let dg_theta = az.dg_theta(v.x, v.y);
        // d/dt (−d/ρ)
        set_row3(j_dot, 0, &(-v / rho + d * (dd / (rho * r2))));
        set_row3(j_dot, 1, &Vec3::new(dg_theta[0], dg_theta[1], 0.0));
        // ∇ψ = b/ρ² with b = (−d_z d_x/s, −d_z d_y/s, s)
        let sd = (d.x * v.x + d.y * v.y) / s;
        let b = Vec3::new(-d.z * d.x / s, -d.z * d.y / s, s);
        let bd = Vec3::new(
            -(v.z * d.x + d.z * v.x) / s + d.z * d.x * sd / (s * s),
            -(v.z * d.y + d.z * v.y) / s + d.z * d.y * sd / (s * s),
            sd,
        );
        set_row3(j_dot, 2, &(bd / r2 - b * (2.0 * dd / (r2 * r2))));
        Ok(())
    }
    fn is_angle(&self, i: usize) -> bool {
        i >= 1
    }
    /// α, β, γ (spatial_orientation).
    fn pass_through(&self) -> usize {
        3
    }
}

/// A circular cylinder touched from outside (n = 6, m = 1).
///
/// X_c = [x_f, θ, h, α, β, γ] with d = r − r₀, h = a·d, (d_u, d_w) = (u·d, w·d):
/// x_f = R − √(d_u² + d_w²) (> 0 inside), θ = atan2(d_w, d_u) the angle about
/// the axis a measured from u, h the height along a; (u, w, a) is a
/// right-handed orthonormal frame, u chosen as for [`Plane::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct Cylinder {
    point: Vec3,
    axis: Vec3,
    u: Vec3,
    w: Vec3,
    radius: f64,
}

impl Cylinder {
    pub fn new(point: [f64; 3], axis: [f64; 3], radius: f64) -> Result<Cylinder> {
        let a = unit3("cylinder axis", axis)?;
        let u = perpendicular(&a);
        Ok(Cylinder {
            point: vec3("cylinder point", point)?,
            axis: a,
            u,
            w: a.cross(&u),
            radius: positive("cylinder radius", radius)?,
        })
    }
    pub fn radius(&self) -> f64 {
        self.radius
    }
    /// The point of the cylinder at angle θ and height h.
    pub fn point(&self, theta: f64, h: f64) -> [f64; 3] {
        let (s, c) = theta.sin_cos();
        (self.point + (self.u * c + self.w * s) * self.radius + self.axis * h).into()
    }
    /// d = r − r₀ and the polar coordinates of (u·d, w·d).
    fn polar(&self, p: &[f64]) -> Result<(Vec3, Polar)> {
        let d = pos3(p) - self.point;
        let pol = polar("cylinder", self.u.dot(&d), self.w.dot(&d))?;
        Ok((d, pol))
    }
}

impl Surface for Cylinder {
    fn name(&self) -> &str {
        "cylinder"
    }
    fn dim(&self) -> usize {
        6
    }
    fn m(&self) -> usize {
        1
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        spatial_orientation(p, x_c, j);
        let (d, pol) = self.polar(p)?;
        let (g_rho, g_theta) = (pol.g_rho(), pol.g_theta());
        x_c[0] = self.radius - pol.rho;
        x_c[1] = pol.theta();
        x_c[2] = self.axis.dot(&d);
        set_row3(j, 0, &(-(self.u * g_rho[0] + self.w * g_rho[1])));
        set_row3(j, 1, &(self.u * g_theta[0] + self.w * g_theta[1]));
        set_row3(j, 2, &self.axis);
        Ok(())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        zero(j_dot);
        let (_, pol) = self.polar(p)?;
        let v = pos3(p_dot);
        let (du, dw) = (self.u.dot(&v), self.w.dot(&v));
        let (dg_rho, dg_theta) = (pol.dg_rho(du, dw), pol.dg_theta(du, dw));
        set_row3(j_dot, 0, &(-(self.u * dg_rho[0] + self.w * dg_rho[1])));
        set_row3(j_dot, 1, &(self.u * dg_theta[0] + self.w * dg_theta[1]));
        Ok(())
    }
    fn is_angle(&self, i: usize) -> bool {
        i == 1 || i >= 3
    }
    /// α, β, γ (spatial_orientation).
    fn pass_through(&self) -> usize {
        3
    }
}

/// A straight edge or rail: the end-effector point held on a line (n = 6, m = 2).
///
/// X_c = [x_f1, x_f2, s, α, β, γ] with d = r − r₀:
/// x_fi = −n_i·d for the two outward face normals n₁, n₂ (both
/// perpendicular to the edge direction e), s = e·d the position along the
/// edge. n₁ and n₂ need not be orthogonal to each other (only to e, (12)).
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    point: Vec3,
    dir: Vec3,
    n1: Vec3,
    n2: Vec3,
}

impl Edge {
    /// An edge through `point` along `direction` with outward face normals
    /// `n1`, `n2`. Their components along the direction are removed; they must
    /// stay independent (an error otherwise).
    pub fn new(point: [f64; 3], direction: [f64; 3], n1: [f64; 3], n2: [f64; 3]) -> Result<Edge> {
        let e = unit3("edge direction", direction)?;
        let mut ns = [Vec3::zeros(); 2];
        for (k, n) in [n1, n2].into_iter().enumerate() {
            let n = unit3("edge normal", n)?;
            let t = n - e * n.dot(&e);
            if !(t.norm() > 1e-6) {
                return Err(Error::Invalid(format!(
                    "edge normal n{} is parallel to the edge direction",
                    k + 1
                )));
            }
            ns[k] = t.normalize();
        }
        if !(ns[0].cross(&ns[1]).norm() > 1e-6) {
            return Err(Error::Invalid("edge normals n1 and n2 are parallel".into()));
        }
        Ok(Edge {
            point: vec3("edge point", point)?,
            dir: e,
            n1: ns[0],
            n2: ns[1],
        })
    }
    /// An edge with orthogonal faces: n₂ = e × n₁.
    pub fn orthogonal(point: [f64; 3], direction: [f64; 3], n1: [f64; 3]) -> Result<Edge> {
        let e = unit3("edge direction", direction)?;
        let n = unit3("edge normal", n1)?;
        Self::new(point, direction, n1, e.cross(&n).into())
    }
}

impl Surface for Edge {
    fn name(&self) -> &str {
        "edge"
    }
    fn dim(&self) -> usize {
        6
    }
    fn m(&self) -> usize {
        2
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        spatial_orientation(p, x_c, j);
        let d = pos3(p) - self.point;
        x_c[0] = -self.n1.dot(&d);
        x_c[1] = -self.n2.dot(&d);
        x_c[2] = self.dir.dot(&d);
        set_row3(j, 0, &(-self.n1));
        set_row3(j, 1, &(-self.n2));
        set_row3(j, 2, &self.dir);
        Ok(())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        zero(j_dot);
        Ok(())
    }
    fn is_angle(&self, i: usize) -> bool {
        i >= 3
    }
    /// α, β, γ (spatial_orientation).
    fn pass_through(&self) -> usize {
        3
    }
}

// ---------------------------------------------------------------- planar

fn planar_dim(task: TaskSpace, what: &str) -> Result<usize> {
    match task {
        TaskSpace::PlanarXY => Ok(2),
        TaskSpace::PlanarXYPhi => Ok(3),
        TaskSpace::Spatial => Err(Error::Invalid(format!(
            "{what} is a planar surface; use a spatial surface (Plane, Sphere, Cylinder, Edge) for n = 6"
        ))),
    }
}

#[inline]
fn planar_orientation(dim: usize, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) {
    zero(j);
    if dim == 3 {
        x_c[2] = p[2];
        j[(2, 2)] = 1.0;
    }
}

fn vec2(name: &str, v: [f64; 2]) -> Result<[f64; 2]> {
    check_finite(name, &v)?;
    Ok(v)
}

/// A straight wall in the plane (n = 2 or 3, m = 1).
///
/// X_c = [x_f, t] or [x_f, t, φ] with d = r − r₀: x_f = −n·d (n the unit
/// outward normal), t = τ·d along τ = (−n_y, n_x) (n turned by +90°).
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarLine {
    dim: usize,
    point: [f64; 2],
    normal: [f64; 2],
}

impl PlanarLine {
    pub fn new(point: [f64; 2], normal: [f64; 2], task: TaskSpace) -> Result<PlanarLine> {
        let dim = planar_dim(task, "PlanarLine")?;
        let point = vec2("line point", point)?;
        let n = vec2("line normal", normal)?;
        let len = n[0].hypot(n[1]);
        if !(len > 1e-12) {
            return Err(Error::Invalid(format!("line normal {n:?} has zero length")));
        }
        Ok(PlanarLine {
            dim,
            point,
            normal: [n[0] / len, n[1] / len],
        })
    }
}

impl Surface for PlanarLine {
    fn name(&self) -> &str {
        "planar line"
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn m(&self) -> usize {
        1
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        planar_orientation(self.dim, p, x_c, j);
        let [nx, ny] = self.normal;
        let (dx, dy) = (p[0] - self.point[0], p[1] - self.point[1]);
        x_c[0] = -(nx * dx + ny * dy);
        x_c[1] = -ny * dx + nx * dy;
        j[(0, 0)] = -nx;
        j[(0, 1)] = -ny;
        j[(1, 0)] = -ny;
        j[(1, 1)] = nx;
        Ok(())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        zero(j_dot);
        Ok(())
    }
    fn is_angle(&self, i: usize) -> bool {
        i == 2
    }
    /// φ when n = 3 (planar_orientation).
    fn pass_through(&self) -> usize {
        self.dim - 2
    }
}

/// A circle in the plane touched from outside (n = 2 or 3, m = 1).
///
/// X_c = [x_f, θ] or [x_f, θ, φ] with d = r − c: x_f = R − ‖d‖ (> 0 inside
/// the disc), θ = atan2(d_y, d_x) ∈ (−π, π].
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarCircle {
    dim: usize,
    centre: [f64; 2],
    radius: f64,
}

impl PlanarCircle {
    pub fn new(centre: [f64; 2], radius: f64, task: TaskSpace) -> Result<PlanarCircle> {
        Ok(PlanarCircle {
            dim: planar_dim(task, "PlanarCircle")?,
            centre: vec2("circle centre", centre)?,
            radius: positive("circle radius", radius)?,
        })
    }
}

impl Surface for PlanarCircle {
    fn name(&self) -> &str {
        "planar circle"
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn m(&self) -> usize {
        1
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        planar_orientation(self.dim, p, x_c, j);
        let pol = polar("planar circle", p[0] - self.centre[0], p[1] - self.centre[1])?;
        let (g_rho, g_theta) = (pol.g_rho(), pol.g_theta());
        x_c[0] = self.radius - pol.rho;
        x_c[1] = pol.theta();
        for c in 0..2 {
            j[(0, c)] = -g_rho[c];
            j[(1, c)] = g_theta[c];
        }
        Ok(())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        zero(j_dot);
        let pol = polar("planar circle", p[0] - self.centre[0], p[1] - self.centre[1])?;
        let (dg_rho, dg_theta) = (pol.dg_rho(p_dot[0], p_dot[1]), pol.dg_theta(p_dot[0], p_dot[1]));
        for c in 0..2 {
            j_dot[(0, c)] = -dg_rho[c];
            j_dot[(1, c)] = dg_theta[c];
        }
        Ok(())
    }
    fn is_angle(&self, i: usize) -> bool {
        i >= 1
    }
    /// φ when n = 3 (planar_orientation).
    fn pass_through(&self) -> usize {
        self.dim - 2
    }
}

// ---------------------------------------------------------------- user-defined

/// Φ(p) → X_c.
pub type PhiFn = Box<dyn Fn(&[f64], &mut [f64]) -> Result<()> + Send + Sync>;
/// p → J_φ (n×n).
pub type JacFn = Box<dyn Fn(&[f64], &mut DMatrix<f64>) -> Result<()> + Send + Sync>;
/// (p, ṗ) → J̇_φ (n×n).
pub type JacDotFn = Box<dyn Fn(&[f64], &[f64], &mut DMatrix<f64>) -> Result<()> + Send + Sync>;

/// A user surface from closures for Φ, J_φ and J̇_φ (the Python layer wraps
/// callables in these). The first `m` coordinates are x_f. Orthogonality
/// (12) is checked by the constraint-space workspace at every evaluation.
pub struct FnSurface {
    name: String,
    dim: usize,
    m: usize,
    phi: PhiFn,
    jac: JacFn,
    jac_dot: JacDotFn,
    angles: Vec<bool>,
}

impl FnSurface {
    pub fn new(
        name: impl Into<String>,
        dim: usize,
        m: usize,
        phi: PhiFn,
        jac: JacFn,
        jac_dot: JacDotFn,
    ) -> Result<Self> {
        let name = name.into();
        if !(2..=6).contains(&dim) {
            return Err(Error::Invalid(format!(
                "surface '{name}': dim = {dim}, but task coordinates have 2 to 6 components"
            )));
        }
        if !(1..dim).contains(&m) {
            return Err(Error::Invalid(format!(
                "surface '{name}': need 1 <= m < n, got m = {m}, n = {dim}"
            )));
        }
        Ok(FnSurface {
            name,
            dim,
            m,
            phi,
            jac,
            jac_dot,
            angles: vec![false; dim],
        })
    }
    /// Marks the constraint coordinates with these indices as angles.
    pub fn with_angles(mut self, indices: &[usize]) -> Result<Self> {
        for &i in indices {
            if i >= self.dim {
                return Err(Error::Invalid(format!(
                    "surface '{}': angle index {i} out of range (n = {})",
                    self.name, self.dim
                )));
            }
            self.angles[i] = true;
        }
        Ok(self)
    }
}

impl std::fmt::Debug for FnSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnSurface")
            .field("name", &self.name)
            .field("dim", &self.dim)
            .field("m", &self.m)
            .finish_non_exhaustive()
    }
}

impl Surface for FnSurface {
    fn name(&self) -> &str {
        &self.name
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn m(&self) -> usize {
        self.m
    }
    fn eval(&self, p: &[f64], x_c: &mut [f64], j: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, x_c.len(), j)?;
        (self.phi)(p, x_c)?;
        (self.jac)(p, j)?;
        check_finite("user surface X_c", x_c)?;
        check_finite("user surface J_phi", j.as_slice())
    }
    fn eval_dot(&self, p: &[f64], p_dot: &[f64], j_dot: &mut DMatrix<f64>) -> Result<()> {
        check_args(self, p, p_dot.len(), j_dot)?;
        (self.jac_dot)(p, p_dot, j_dot)?;
        check_finite("user surface J_phi_dot", j_dot.as_slice())
    }
    fn is_angle(&self, i: usize) -> bool {
        self.angles.get(i).copied().unwrap_or(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in surfaces keep what `pass_through` promises at random
    /// points and velocities (the trailing coordinates copied, J_φ =
    /// diag(J_φ,11, I), J̇_φ = diag(J̇_φ,11, 0)), and the residual of (12) from
    /// the leading block is the full one, bit for bit.
    #[test]
    fn pass_through_promise_and_leading_residual() {
        let surfaces: Vec<Box<dyn Surface>> = vec![
            Box::new(Plane::new([0.1, 0.2, 0.3], [0.0, 0.3, 1.0]).unwrap()),
            Box::new(Sphere::new([0.2, -0.1, 0.4], 0.3).unwrap()),
            Box::new(Cylinder::new([0.1, 0.0, 0.2], [0.1, 0.0, 1.0], 0.2).unwrap()),
            Box::new(Edge::orthogonal([0.0, 0.1, 0.2], [1.0, 1.0, 0.2], [0.0, 0.0, 1.0]).unwrap()),
            Box::new(PlanarLine::new([2.0, 2.0], [0.3, 1.0], TaskSpace::PlanarXY).unwrap()),
            Box::new(PlanarLine::new([2.0, 2.0], [0.3, 1.0], TaskSpace::PlanarXYPhi).unwrap()),
            Box::new(PlanarCircle::new([3.0, 0.0], 0.3, TaskSpace::PlanarXY).unwrap()),
            Box::new(PlanarCircle::new([3.0, 0.0], 0.3, TaskSpace::PlanarXYPhi).unwrap()),
        ];
        let mut rng = crate::prng::SplitMix64::new(5);
        for s in &surfaces {
            let (d, b) = (s.dim(), s.dim() - s.pass_through());
            assert!(b > s.m() && b <= d, "{}", s.name());
            for _ in 0..50 {
                let p: Vec<f64> = (0..d).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let pd: Vec<f64> = (0..d).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut x, mut j, mut jd) = (vec![0.0; d], DMatrix::zeros(d, d), DMatrix::zeros(d, d));
                s.eval(&p, &mut x, &mut j).unwrap();
                s.eval_dot(&p, &pd, &mut jd).unwrap();
                assert_eq!(&x[b..], &p[b..], "{}", s.name());
                for r in 0..d {
                    for c in 0..d {
                        if r >= b || c >= b {
                            let eye = if r == c { 1.0 } else { 0.0 };
                            assert_eq!(j[(r, c)], eye, "{} J_phi ({r}, {c})", s.name());
                            assert_eq!(jd[(r, c)], 0.0, "{} J_phi_dot ({r}, {c})", s.name());
                        }
                    }
                }
                let (full, lead) = (
                    orthogonality_residual(&j, s.m()),
                    orthogonality_residual_leading(&j, s.m(), b),
                );
                assert_eq!(full.to_bits(), lead.to_bits(), "{}", s.name());
            }
        }
    }
}
