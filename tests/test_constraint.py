"""The constraint-space model through the Python API: (12), (25), [P1], [P3]
on the PUMA 560 on a sphere and a planar 2-link arm on a wall; inverse
kinematics; user surfaces from Python callables; input errors."""

from __future__ import annotations

import numpy as np
import pytest

import holodyn as hd
from holodyn import surfaces

PUMA_Q = np.array([0.3, -0.6, 0.4, 0.5, 0.8, -0.3])
TOL = 1e-9


def puma_on_sphere():
    arm = hd.robots.puma560()
    e = arm.ee_pose(PUMA_Q)[:3, 3]
    sphere = surfaces.Sphere(e + 0.33 * np.array([0.8, 0.6, 0.0]), 0.3)  # the tool 3 cm outside
    return arm, sphere, PUMA_Q


def planar_on_line(task="planar_xy"):
    arm = hd.robots.planar([0.8, 0.6], [2.0, 1.5]) if task == "planar_xy" else hd.robots.planar([0.8, 0.6, 0.4], [2.0, 1.5, 1.0])
    q0 = np.array([0.4, 1.1]) if task == "planar_xy" else np.array([0.3, 0.9, -0.6])
    e = arm.ee_pose(q0)[:2, 3]
    n = np.array([0.3, 1.0])
    return arm, surfaces.Line(e + 0.03 * n, n, task=task), q0


CASES = {
    "puma/sphere": puma_on_sphere,
    "planar2/line": planar_on_line,
    "planar3/line": lambda: planar_on_line("planar_xy_phi"),
}


@pytest.fixture(params=sorted(CASES))
def case(request):
    arm, surface, q0 = CASES[request.param]()
    cs = hd.ConstraintSpace(arm, surface)
    q = cs.project(q0)
    rng = np.random.default_rng(abs(hash(request.param)) % 2**32)
    qd = rng.normal(0.0, 0.7, arm.n)
    cs.update(q, qd)
    return request.param, arm, surface, cs, q, qd


def test_projection_lands_on_the_surface(case):
    name, arm, surface, cs, q, qd = case
    assert np.max(np.abs(cs.x_f)) < 1e-10
    assert cs.x_c.shape == (arm.n,) and cs.x_f.shape == (surface.m,) and cs.x_p.shape == (arm.n - surface.m,)
    # x_c is Φ(h(q)) evaluated by the surface itself
    x, j = surface.eval(arm.task_coordinates(q))
    np.testing.assert_allclose(cs.x_c, x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(cs.j_phi, j, rtol=0, atol=1e-14)


def test_orthogonality_12(case):
    name, arm, surface, cs, q, qd = case
    m = surface.m
    jp = cs.j_phi
    assert np.max(np.abs(jp[:m] @ jp[m:].T)) < 1e-12 * np.max(np.abs(jp)) ** 2
    assert surface.check_orthogonality(cs.p) <= 1e-9


def test_25_force_directions(case):
    """J_c⁻ᵀ J_Ωᵀ = Ē_f, with J_Ω = J_f J_a."""
    name, arm, surface, cs, q, qd = case
    m = surface.m
    np.testing.assert_allclose(cs.j_omega, cs.j_phi[:m] @ arm.analytic_jacobian(q), atol=1e-12)
    lhs = np.linalg.solve(cs.j_c.T, cs.j_omega.T)
    e_f = np.eye(arm.n)[:, :m]
    np.testing.assert_allclose(lhs, e_f, rtol=0, atol=TOL)
    np.testing.assert_array_equal(cs.e_f, e_f)


def test_p1_mass_matrix_spd(case):
    name, arm, surface, cs, q, qd = case
    mc = cs.m_c
    assert np.max(np.abs(mc - mc.T)) < 1e-12 * np.max(np.abs(mc))
    assert np.min(np.linalg.eigvalsh(0.5 * (mc + mc.T))) > 0
    jinv = np.linalg.inv(cs.j_c)
    np.testing.assert_allclose(mc, jinv.T @ arm.mass_matrix(q) @ jinv, rtol=1e-9, atol=1e-9 * np.max(np.abs(mc)))
    np.testing.assert_allclose(cs.g_c, jinv.T @ arm.gravity(q), rtol=1e-9, atol=1e-9 * max(1, np.max(np.abs(cs.g_c))))


def test_j_c_dot_is_the_time_derivative(case):
    name, arm, surface, cs, q, qd = case
    h = 1e-6
    other = hd.ConstraintSpace(arm, surface)
    other.update(q + h * qd, qd)
    jp = other.j_c
    other.update(q - h * qd, qd)
    fd = (jp - other.j_c) / (2 * h)
    np.testing.assert_allclose(cs.j_c_dot, fd, atol=1e-6 * max(1.0, np.max(np.abs(fd))))
    np.testing.assert_allclose(cs.x_c_dot, cs.j_c @ qd, atol=1e-12)


def test_p3_regressor(case):
    """Ȳ_c Θ = M_c Ẍ_r + C_c Ẋ_r + G_c, with C_c from the joint-space C."""
    name, arm, surface, cs, q, qd = case
    rng = np.random.default_rng(7)
    theta = arm.parameters()
    jinv = np.linalg.inv(cs.j_c)
    c_c = jinv.T @ (arm.coriolis_matrix(q, qd) - arm.mass_matrix(q) @ jinv @ cs.j_c_dot) @ jinv
    for _ in range(10):
        xd_r, xdd_r = rng.normal(0, 0.5, arm.n), rng.normal(0, 1.0, arm.n)
        y_c = cs.regressor(q, qd, xd_r, xdd_r)
        assert y_c.shape == (arm.n, 10 * arm.n)
        model_side = cs.m_c @ xdd_r + cs.c_c @ xd_r + cs.g_c
        scale = max(1.0, np.max(np.abs(model_side)))
        assert np.max(np.abs(y_c @ theta - model_side)) < TOL * scale
        np.testing.assert_allclose(cs.reference_force(xd_r, xdd_r), model_side, atol=1e-12 * scale)
    np.testing.assert_allclose(cs.c_c, c_c, atol=1e-9 * max(1.0, np.max(np.abs(c_c))))


def test_force_torque_maps(case):
    name, arm, surface, cs, q, qd = case
    tau = np.linspace(-1.0, 1.0, arm.n)
    f = cs.force_from_torque(tau)
    np.testing.assert_allclose(cs.j_c.T @ f, tau, atol=1e-12)
    np.testing.assert_allclose(cs.torque_from_force(f), tau, atol=1e-12)
    np.testing.assert_allclose(cs.joint_velocity(cs.x_c_dot), qd, atol=1e-10)


def test_ik_lands_on_the_surface_at_the_target():
    arm, sphere, q0 = puma_on_sphere()
    cs = hd.ConstraintSpace(arm, sphere)
    cs.update(q0, np.zeros(6))
    target = cs.x_c.copy()
    target[0] = 0.0
    target[1] += 0.05  # move along the sphere as well
    target[2] -= 0.03
    q = cs.solve_ik(target, q0)
    assert not cs.ready
    cs.update(q, np.zeros(6))
    assert abs(cs.x_f[0]) < 1e-10
    np.testing.assert_allclose(cs.x_c, target, atol=1e-10)


def test_unreachable_target_raises_convergence_error():
    arm = hd.robots.puma560()
    far = surfaces.Sphere([10.0, 3.0, 0.5], 0.5)
    cs = hd.ConstraintSpace(arm, far)
    cs.update(PUMA_Q, np.zeros(6))
    target = cs.x_c.copy()
    target[0] = 0.0
    with pytest.raises(hd.ConvergenceError, match="converge"):
        cs.solve_ik(target, PUMA_Q)
    with pytest.raises(hd.ConvergenceError):
        cs.project(PUMA_Q)
    assert issubclass(hd.ConvergenceError, ValueError)


# ------------------------------------------------------------ user surfaces


def circle_callables(center, radius, calls):
    c = np.asarray(center, float)

    def phi(p):
        calls["phi"] += 1
        d = p[:2] - c
        return np.array([radius - np.hypot(*d), np.arctan2(d[1], d[0])])

    def jac(p):
        calls["jac"] += 1
        d = p[:2] - c
        r2 = d @ d
        r = np.sqrt(r2)
        return np.array([[-d[0] / r, -d[1] / r], [-d[1] / r2, d[0] / r2]])

    def jac_dot(p, pd):
        calls["jac_dot"] += 1
        d, dd = p[:2] - c, pd[:2]
        r2 = d @ d
        r = np.sqrt(r2)
        s = d @ dd
        return np.array(
            [
                [-(dd[0] / r - d[0] * s / r**3), -(dd[1] / r - d[1] * s / r**3)],
                [-dd[1] / r2 + 2 * d[1] * s / r2**2, dd[0] / r2 - 2 * d[0] * s / r2**2],
            ]
        )

    return phi, jac, jac_dot


def test_custom_surface_reproduces_the_builtin_circle():
    arm = hd.robots.planar([0.8, 0.6], [2.0, 1.5])
    q0 = np.array([0.4, 1.1])
    e = arm.ee_pose(q0)[:2, 3]
    center, radius = e + 0.33 * np.array([0.8, -0.6]), 0.3
    calls = {"phi": 0, "jac": 0, "jac_dot": 0}
    custom = surfaces.Custom(2, 1, *circle_callables(center, radius, calls), name="my circle", angles=(1,))
    builtin = surfaces.Circle(center, radius)
    assert (custom.name, custom.dim, custom.m, custom.is_angle(1), custom.is_angle(0)) == ("my circle", 2, 1, True, False)
    a, b = hd.ConstraintSpace(arm, custom), hd.ConstraintSpace(arm, builtin)
    qa, qb = a.project(q0), b.project(q0)
    np.testing.assert_allclose(qa, qb, atol=1e-10)
    qd = np.array([0.7, -0.4])
    xd_r, xdd_r = np.array([0.1, -0.3]), np.array([0.5, 0.2])
    ya, yb = a.regressor(qa, qd, xd_r, xdd_r), b.regressor(qa, qd, xd_r, xdd_r)
    assert calls["phi"] > 0 and calls["jac"] > 0 and calls["jac_dot"] > 0
    for prop in ["x_c", "x_c_dot", "j_phi", "j_phi_dot", "j_c", "j_c_dot", "j_omega", "m_c", "c_c", "g_c"]:
        np.testing.assert_allclose(getattr(a, prop), getattr(b, prop), rtol=1e-12, atol=1e-12, err_msg=prop)
    np.testing.assert_allclose(ya, yb, rtol=1e-12, atol=1e-12)
    p, pd = arm.task_coordinates(qa), a.p_dot
    np.testing.assert_allclose(custom.eval_dot(p, pd), builtin.eval_dot(p, pd), atol=1e-12)


def test_custom_surface_exceptions_become_python_errors():
    arm = hd.robots.planar([0.8, 0.6], [2.0, 1.5])
    calls = {"phi": 0, "jac": 0, "jac_dot": 0}
    phi, jac, jac_dot = circle_callables([1.0, 0.5], 0.3, calls)

    def broken(p):
        raise RuntimeError("the user's phi is broken")

    cs = hd.ConstraintSpace(arm, surfaces.Custom(2, 1, broken, jac, jac_dot, name="bad"))
    with pytest.raises(hd.HolodynError, match="the user's phi is broken") as info:
        cs.update([0.4, 1.1], [0.0, 0.0])
    assert isinstance(info.value.__cause__, RuntimeError)
    assert "bad" in str(info.value)
    with pytest.raises(hd.HolodynError, match="not ready|update"):
        cs.m_c
    # wrong shapes and non-numbers from a callable
    wrong = surfaces.Custom(2, 1, lambda p: np.zeros(3), jac, jac_dot)
    with pytest.raises(ValueError, match=r"phi\(p\): expected shape \(2,\), got \(3,\)"):
        wrong.eval([1.5, 0.5])
    wrong_j = surfaces.Custom(2, 1, phi, lambda p: np.eye(3), jac_dot)
    with pytest.raises(ValueError, match=r"jacobian\(p\): expected shape \(2, 2\), got \(3, 3\)"):
        hd.ConstraintSpace(arm, wrong_j).update([0.4, 1.1], [0.0, 0.0])
    nan_jd = surfaces.Custom(2, 1, phi, jac, lambda p, pd: np.full((2, 2), np.nan))
    with pytest.raises(ValueError, match="not finite"):
        nan_jd.eval_dot([1.5, 0.5], [0.1, 0.0])
    with pytest.raises(ValueError, match="callable"):
        surfaces.Custom(2, 1, phi, jac, "not a function")
    # a surface violating (12) is refused with a clear message
    skew = surfaces.Custom(2, 1, lambda p: p.copy(), lambda p: np.array([[1.0, 0.0], [1.0, 1.0]]), lambda p, pd: np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"orthogonality condition \(12\)"):
        skew.check_orthogonality([0.0, 0.0])
    # the surface still works after all this
    good = surfaces.Custom(2, 1, phi, jac, jac_dot)
    x, j = good.eval([1.5, 0.5])
    assert x.shape == (2,) and j.shape == (2, 2)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: surfaces.Plane([0, 0, 0], [0, 0, 0]), "zero length"),
        (lambda: surfaces.Plane([0, 0, 0], [0, 0, 1], tangent=[0, 0, 2]), "parallel"),
        (lambda: surfaces.Plane([0, 0], [0, 0, 1]), r"point: expected shape \(3,\)"),
        (lambda: surfaces.Sphere([0, 0, 0], -1.0), "radius"),
        (lambda: surfaces.Sphere([0, np.nan, 0], 1.0), "center: entry 1 is not finite"),
        (lambda: surfaces.Cylinder([0, 0, 0], [0, 0, 1], 0.0), "radius"),
        (lambda: surfaces.Edge([0, 0, 0], [1, 0, 0], [1, 0, 0]), "parallel"),
        (lambda: surfaces.Line([0, 0], [0, 0]), "zero length"),
        (lambda: surfaces.Line([0, 0], [0, 1], task="spatial"), "task"),
        (lambda: surfaces.Circle([0, 0], -0.5), "radius"),
        (lambda: surfaces.Custom(2, 2, np.sin, np.sin, np.sin), "1 <= m < n"),
    ],
)
def test_bad_surface_input_raises_value_error(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_built_in_surfaces_and_model_mismatch():
    for s, dim, m in [
        (surfaces.Plane([0, 0, 0], [0, 0, 1]), 6, 1),
        (surfaces.Cylinder([0, 0, 0], [0, 0, 1], 0.2), 6, 1),
        (surfaces.Edge([0, 0, 0], [1, 0, 0], [0, 0, 1]), 6, 2),
        (surfaces.Edge([0, 0, 0], [1, 0, 0], [0, 0, 1], [0, 1, 1]), 6, 2),
        (surfaces.Circle([0, 0], 0.5, task="planar_xy_phi"), 3, 1),
    ]:
        assert (s.dim, s.m) == (dim, m) and isinstance(s, hd.Surface)
        assert repr(s).startswith("<holodyn.Surface")
    with pytest.raises(ValueError, match="task dimension"):
        hd.ConstraintSpace(hd.robots.puma560(), surfaces.Line([0, 0], [0, 1]))
    cs = hd.ConstraintSpace(hd.robots.puma560(), surfaces.Plane([0, 0, 0], [0, 0, 1]))
    assert not cs.ready and cs.n == 6 and cs.m == 1 and cs.surface.name
    with pytest.raises(hd.HolodynError, match="update"):
        cs.x_c
    with pytest.raises(ValueError, match=r"q: expected shape \(6,\)"):
        cs.update([0.0] * 5, [0.0] * 6)
