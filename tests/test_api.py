"""The Python surface: shapes, errors a user can act on, no panics."""

from __future__ import annotations

import numpy as np
import pytest

import holodyn as hd


def test_planar_two_link_matches_closed_form():
    l1, l2, m1, m2 = 0.9, 0.7, 2.5, 1.5
    arm = hd.robots.planar([l1, l2], [m1, m2], coms=[0.4, 0.3], inertias=[0.21, 0.08])
    q = np.array([0.3, -0.8])
    lc2 = 0.3
    m22 = m2 * lc2**2 + 0.08
    assert arm.mass_matrix(q)[1, 1] == pytest.approx(m22, rel=1e-14)
    assert arm.task_space == "planar_xy"
    np.testing.assert_allclose(arm.ee_pose(q)[:2, 3], [l1 * np.cos(0.3) + l2 * np.cos(-0.5), l1 * np.sin(0.3) + l2 * np.sin(-0.5)], rtol=1e-14)


def test_lists_and_ints_are_accepted():
    arm = hd.robots.puma560()
    a = arm.rnea([0] * 6, [0] * 6, [0] * 6)
    b = arm.rnea(np.zeros(6), np.zeros(6), np.zeros(6))
    assert a.dtype == np.float64 and np.array_equal(a, b)


@pytest.mark.parametrize(
    "args, message",
    [
        (([0] * 5, [0] * 6, [0] * 6), r"q: expected shape \(6,\), got \(5,\)"),
        ((np.zeros((2, 3)), [0] * 6, [0] * 6), r"q: expected shape \(6,\), got \(2, 3\)"),
        (([0] * 6, [0, np.nan, 0, 0, 0, 0], [0] * 6), r"qd: entry 1 is not finite"),
        (([0] * 6, [0] * 6, [0, 0, np.inf, 0, 0, 0]), r"qdd: entry 2 is not finite"),
        ((["a"] * 6, [0] * 6, [0] * 6), r"q: cannot convert"),
    ],
)
def test_bad_input_raises_value_error_naming_it(args, message):
    arm = hd.robots.puma560()
    with pytest.raises(ValueError, match=message):
        arm.rnea(*args)


def test_batch_shape_errors():
    arm = hd.robots.puma560()
    with pytest.raises(ValueError, match=r"expected shape \(N, 6\), got \(4, 5\)"):
        arm.rnea_batch(np.zeros((4, 5)), np.zeros((4, 6)), np.zeros((4, 6)))
    with pytest.raises(ValueError, match=r"expected shape \(4, 6\), got \(3, 6\)"):
        arm.rnea_batch(np.zeros((4, 6)), np.zeros((3, 6)), np.zeros((4, 6)))


def test_urdf_errors():
    with pytest.raises(FileNotFoundError):
        hd.Model.from_urdf("/nonexistent/robot.urdf")


def test_task_space_needs_non_redundant_arm(robots_dir):
    panda = hd.robots.panda()
    assert panda.n == 7 and panda.task_space is None
    with pytest.raises(ValueError, match="non-redundant"):
        panda.task_coordinates(np.zeros(7))


def test_euler_singularity_raises_singular_error():
    arm = hd.robots.puma560()
    # β = −π/2 exactly when the tool z axis ... search on joint 5 as in the Rust test
    qs = np.linspace(-3.1, 3.1, 4001)
    cb = np.array([abs(np.cos(arm.task_coordinates([0, 0, 0, 0, x, 0])[4])) for x in qs])
    q5 = qs[np.argmin(cb)]
    lo, hi = q5 - 0.01, q5 + 0.01
    f = lambda x: abs(np.cos(arm.task_coordinates([0, 0, 0, 0, x, 0])[4]))
    for _ in range(200):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        if f(m1) < f(m2):
            hi = m2
        else:
            lo = m1
    with pytest.raises(hd.SingularError, match="cos\\(beta\\)"):
        arm.analytic_jacobian([0, 0, 0, 0, 0.5 * (lo + hi), 0])


def test_parameters_round_trip_and_payload():
    arm = hd.robots.puma560()
    theta = arm.parameters()
    assert theta.shape == (60,)
    arm2 = arm.with_parameters(theta * 1.5)
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(arm2.mass_matrix(q), 1.5 * arm.mass_matrix(q), rtol=1e-13, atol=1e-15)
    heavy = arm.with_payload(2.0, [0, 0, 0.1])
    assert heavy.total_mass == pytest.approx(arm.total_mass + 2.0)
    with pytest.raises(ValueError, match="theta"):
        arm.with_parameters(np.zeros(59))
