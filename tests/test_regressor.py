"""The regressor layer from Python: Pinocchio's joint-torque regressor as the
oracle, [P3] identities against the joint-space model, base parameters and
identification round trips."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import holodyn as hd
from conftest import random_states, rel

TOL = 1e-9


def test_joint_torque_regressor_is_pinocchios(pair):
    name, arm, pm, _ = pair
    pd = pm.createData()
    Q, QD, QDD = random_states(arm.n, seed=11)
    assert len(Q) >= 100
    for q, qd, qdd in zip(Q, QD, QDD):
        y_pin = pin.computeJointTorqueRegressor(pm, pd, q, qd, qdd)
        y = arm.joint_torque_regressor(q, qd, qdd)
        assert y.shape == y_pin.shape == (arm.n, 10 * arm.n)
        assert rel(y, y_pin) < TOL, name


def test_batch_forms_equal_the_single_calls(pair):
    name, arm, _, _ = pair
    n = arm.n
    Q, QD, QDD = random_states(n, count=7, seed=12)
    QDR = np.roll(QD, 1, axis=1)
    Yb = arm.joint_torque_regressor_batch(Q, QD, QDD)
    Ys = arm.regressor_batch(Q, QD, QDR, QDD)
    assert Yb.shape == Ys.shape == (7 * n, 10 * n)
    for s in range(7):
        np.testing.assert_array_equal(Yb[s * n:(s + 1) * n], arm.joint_torque_regressor(Q[s], QD[s], QDD[s]))
        np.testing.assert_array_equal(Ys[s * n:(s + 1) * n], arm.regressor(Q[s], QD[s], QDR[s], QDD[s]))


@pytest.mark.parametrize("robot", ["puma", "ur5"])
def test_regressor_times_theta_is_the_model(robot):
    arm = hd.robots.puma560() if robot == "puma" else hd.robots.ur5()
    theta = arm.parameters()
    Q, QD, QDD = random_states(arm.n, count=50, seed=13)
    rng = np.random.default_rng(14)
    for q, qd, qdd in zip(Q, QD, QDD):
        # q̇_r = q̇: the inverse-dynamics regressor, Y Θ = RNEA
        assert rel(arm.regressor(q, qd, qd, qdd) @ theta, arm.rnea(q, qd, qdd)) < TOL
        # Slotine–Li with q̇_r ≠ q̇: Y Θ = M q̈_r + C(q, q̇) q̇_r + G  ([P3])
        qd_r, qdd_r = rng.normal(0, 1.5, arm.n), rng.normal(0, 3, arm.n)
        model_side = arm.mass_matrix(q) @ qdd_r + arm.coriolis_matrix(q, qd) @ qd_r + arm.gravity(q)
        assert rel(arm.regressor(q, qd, qd_r, qdd_r) @ theta, model_side) < TOL
        # and the check can fail: Cᵀ q̇_r is a different vector (while
        # C(q, q̇_r) q̇ = C(q, q̇) q̇_r, the Christoffel symbols being symmetric)
        wrong = arm.mass_matrix(q) @ qdd_r + arm.coriolis_matrix(q, qd).T @ qd_r + arm.gravity(q)
        assert rel(wrong, model_side) > 1e-6


def test_friction_and_armature_columns():
    arm = hd.robots.puma560()
    n = arm.n
    q, qd, qdd = (x[0] for x in random_states(n, count=1, seed=15))
    qd[2] = 0.0
    y = arm.regressor(q, qd, qd, qdd, viscous=True, coulomb=True, armature=True)
    assert y.shape == (n, 13 * n)
    np.testing.assert_array_equal(y[:, :10 * n], arm.joint_torque_regressor(q, qd, qdd))
    np.testing.assert_array_equal(y[:, 10 * n:11 * n], np.diag(qd))
    np.testing.assert_array_equal(y[:, 11 * n:12 * n], np.diag(np.sign(qd)))
    np.testing.assert_array_equal(y[:, 12 * n:], np.diag(qdd))
    names = arm.parameter_names(viscous=True, armature=True)
    assert len(names) == 12 * n and names[0].endswith(".m") and names[9].endswith(".Izz")
    assert names[10 * n].endswith(".Fv") and names[11 * n].endswith(".Ia")
    assert arm.joint_torque_regressor(q, qd, qdd, coulomb=True).shape == (n, 11 * n)


def test_base_regressor_reproduces_the_full_one(pair):
    name, arm, _, _ = pair
    base = arm.base_parameters()
    theta = arm.parameters()
    beta = base.beta(theta)
    assert beta.shape == (base.rank,) and base.k.shape == (base.rank, 10 * arm.n)
    np.testing.assert_allclose(base.k @ theta, beta, rtol=0, atol=1e-12)
    Q, QD, QDD = random_states(arm.n, count=30, seed=16)
    Y = arm.joint_torque_regressor_batch(Q, QD, QDD)
    Yb = base.base_regressor(Y)
    assert Yb.shape == (30 * arm.n, base.rank)
    np.testing.assert_array_equal(Yb, Y[:, base.independent])
    assert rel(Yb @ beta, Y @ theta) < TOL
    # the rank is the numerical rank of Pinocchio's stacked regressor
    pm, pd = pair[2], pair[2].createData()
    W = np.vstack([pin.computeJointTorqueRegressor(pm, pd, q, qd, qdd) for q, qd, qdd in zip(Q, QD, QDD)])
    assert np.linalg.matrix_rank(W, tol=1e-8 * np.linalg.norm(W, 2)) == base.rank
    assert "base parameters out of" in base.summary()
    assert len(base.names) == 10 * arm.n and len(base.base_names) == base.rank


def test_planar_two_link_has_six_base_parameters():
    # Planar 2R arm, joints about z, gravity in the plane. Only these combinations
    # reach the torques: body 1 rotates about its own origin, so only Izz1 and
    # the in-plane first moments m1cx1, m1cy1 matter, and body 2's mass acts at
    # distance l1 from joint 1, regrouping into body 1's parameters:
    #   Izz1 + m2·l1²,  m1cx1 + m2·l1,  m1cy1,  m2cx2,  m2cy2,  Izz2  →  6.
    # (m1 alone only loads the fixed base; out-of-plane moments and the
    # products of inertia Ixx, Ixy, … do not enter a planar z-axis motion.)
    arm = hd.robots.planar([0.9, 0.7], [2.5, 1.5])
    base = arm.base_parameters()
    assert base.rank == 6
    names = arm.parameter_names()
    assert {names[i] for i in base.independent} >= {names[9], names[19]}  # Izz1, Izz2 columns
    kinds = {k for _, k, _ in base.unidentifiable}
    assert kinds == {"no_effect", "regrouped"}
    no_effect = {nm for nm, k, _ in base.unidentifiable if k == "no_effect"}
    assert names[0] in no_effect  # m1
    # without gravity the first moments of body 1 vanish from the torques: 6 → 4
    # (m1cx1 + m2·l1 and m1cy1 only ever met g)
    assert hd.robots.planar([0.9, 0.7], [2.5, 1.5], gravity=[0, 0, 0]).base_parameters().rank == 4


def test_ur5_base_count_is_stable_across_seeds():
    arm = hd.robots.ur5()
    ranks = {arm.base_parameters(seed=s).rank for s in (1, 2, 3)}
    assert len(ranks) == 1
    r = ranks.pop()
    assert 0 < r < 60
    assert arm.base_parameters(samples=60, seed=7).rank == r


def _log(arm, count, seed, harmonics=5):
    t = np.linspace(0.0, 10.0, count)
    return hd.exciting_trajectory(arm.n, t, harmonics=harmonics, base_frequency=0.1, amplitude=1.0, seed=seed)


def test_identification_round_trip():
    arm = hd.robots.ur5()
    base = arm.base_parameters()
    beta_true = base.beta(arm.parameters())
    q, qd, qdd = _log(arm, 600, seed=3)
    sigma = 0.05
    rng = np.random.default_rng(4)
    tau = arm.rnea_batch(q, qd, qdd) + rng.normal(0.0, sigma, q.shape)
    est = arm.identify(q, qd, qdd, tau, base=base)
    assert set(est) == {"params", "residual_rms", "condition_number", "std_dev", "sigma2", "dof"}
    assert est["dof"] == q.size - base.rank
    assert est["sigma2"] == pytest.approx(sigma**2, rel=0.15)
    err = np.abs(est["params"] - beta_true)
    assert np.all(err <= 4.0 * est["std_dev"] + 1e-9), np.max(err / est["std_dev"])
    # fresh torques on another exciting trajectory are predicted to the noise level
    q2, qd2, qdd2 = _log(arm, 200, seed=9)
    pred = arm.predict(q2, qd2, qdd2, base, est["params"])
    true2 = arm.rnea_batch(q2, qd2, qdd2)
    assert np.sqrt(np.mean((pred - true2) ** 2)) < 2 * sigma
    # the ridge-regularised full Θ predicts as well, and stays at the prior
    # in the directions the torques do not see
    full = arm.identify(q, qd, qdd, tau, ridge=1e-6)
    assert full["params"].shape == (10 * arm.n,)
    Yf = arm.joint_torque_regressor_batch(q2, qd2, qdd2)
    assert np.sqrt(np.mean((Yf @ full["params"] - true2.ravel()) ** 2)) < 2 * sigma
    m1 = arm.parameter_names().index(arm.body_names[0] + ".m")
    assert full["params"][m1] == pytest.approx(arm.parameters()[m1], rel=1e-6)
    with pytest.raises(ValueError, match="ridge"):
        arm.identify(q, qd, qdd, tau)


def test_weights_and_prior_are_checked():
    arm = hd.robots.planar([0.9, 0.7], [2.5, 1.5])
    base = arm.base_parameters()
    q, qd, qdd = _log(arm, 100, seed=1)
    tau = arm.rnea_batch(q, qd, qdd)
    est = arm.identify(q, qd, qdd, tau, base=base, weights=np.ones_like(q))
    np.testing.assert_allclose(est["params"], base.beta(arm.parameters()), rtol=1e-8, atol=1e-10)
    with pytest.raises(ValueError, match=r"weights: expected shape \(100, 2\)"):
        arm.identify(q, qd, qdd, tau, base=base, weights=np.ones(100))
    with pytest.raises(ValueError, match="prior"):
        arm.identify(q, qd, qdd, tau, base=base, prior=arm.parameters())
    with pytest.raises(ValueError, match=r"tau: expected shape \(100, 2\), got \(99, 2\)"):
        arm.identify(q, qd, qdd, tau[:99], base=base)


def test_exciting_trajectory():
    t = np.linspace(0.0, 10.0, 2001)
    q, qd, qdd = hd.exciting_trajectory(3, t, harmonics=4, amplitude=0.7, q0=[0.1, 0.2, 0.3], seed=5)
    assert q.shape == qd.shape == qdd.shape == (2001, 3)
    assert np.max(np.abs(q - [0.1, 0.2, 0.3])) <= 0.7 + 1e-12
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(q, dt, axis=0)[5:-5], qd[5:-5], atol=1e-3)
    np.testing.assert_allclose(np.gradient(qd, dt, axis=0)[5:-5], qdd[5:-5], atol=1e-3)
    np.testing.assert_allclose(q[0], q[-1], atol=1e-12)  # period 1/base_frequency = 10 s
    lim = np.array([[-0.2, 0.2], [0.0, 1.0], [-1.0, 1.0]])
    ql, _, _ = hd.exciting_trajectory(3, t, amplitude=2.0, limits=lim, seed=5)
    assert np.all(ql >= lim[:, 0] - 1e-12) and np.all(ql <= lim[:, 1] + 1e-12)
    with pytest.raises(ValueError, match=r"limits: expected shape \(3, 2\)"):
        hd.exciting_trajectory(3, t, limits=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="harmonics"):
        hd.exciting_trajectory(3, t, harmonics=0)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda a: a.regressor([0] * 5, [0] * 6, [0] * 6, [0] * 6), r"q: expected shape \(6,\), got \(5,\)"),
        (lambda a: a.regressor([0] * 6, [0] * 6, [0] * 6, [0, 0, np.nan, 0, 0, 0]), r"qdd_r: entry 2 is not finite"),
        (lambda a: a.regressor([0] * 6, [0] * 6, np.zeros((6, 1)), [0] * 6), r"qd_r: expected shape \(6,\)"),
        (lambda a: a.joint_torque_regressor([0] * 6, [np.inf] + [0] * 5, [0] * 6), r"qd: entry 0 is not finite"),
        (lambda a: a.joint_torque_regressor_batch(np.zeros((4, 6)), np.zeros((3, 6)), np.zeros((4, 6))), r"qd: expected shape \(4, 6\), got \(3, 6\)"),
        (lambda a: a.regressor_batch(np.zeros((4, 6)), np.zeros((4, 6)), np.zeros((4, 5)), np.zeros((4, 6))), r"qd_r: expected shape \(4, 6\), got \(4, 5\)"),
        (lambda a: a.base_parameters().beta(np.zeros(59)), r"theta: expected shape \(60,\)"),
        (lambda a: a.base_parameters().base_regressor(np.zeros((6, 59))), r"Y: expected shape \(N, 60\)"),
    ],
)
def test_shape_and_nan_errors_name_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call(hd.robots.puma560())
