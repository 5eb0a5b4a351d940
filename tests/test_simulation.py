"""holodyn.Simulation from Python: the contract of docs/python_api_contract.md
(keyword arguments, ValueError naming the argument, the log dict, progress)
on the planar 2-link arm against a wall."""

import numpy as np
import pytest

import holodyn as hd

try:  # the real factory (holodyn.surfaces), else the placeholder pyclass method
    from holodyn.surfaces import Line
except ImportError:  # pragma: no cover
    def Line(point, normal, task="planar_xy"):
        return hd._holodyn.Surface.line(point, normal, task)


@pytest.fixture(scope="module")
def setup():
    arm = hd.robots.planar([1.0, 0.8], [2.0, 1.2])
    wall = Line([1.2, 0.0], [-1.0, 0.0])
    # analytic IK: tip at (1.2, 0.4) on the wall
    x, y, l1, l2 = 1.2, 0.4, 1.0, 0.8
    q2 = -np.arccos((x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    dt, T = 1e-3, 2.0
    t = np.arange(int(round(T / dt)) + 1) * dt
    w, a = 1.5, 0.15
    traj = dict(
        x_pd=(-0.4 + a * (1 - np.cos(w * t)))[:, None],
        xd_pd=(a * w * np.sin(w * t))[:, None],
        xdd_pd=(a * w * w * np.cos(w * t))[:, None],
        f_d=(10 + 2 * np.sin(2 * t))[:, None],
    )
    return arm, wall, np.array([q1, q2]), traj


def test_run_returns_the_log_dict(setup):
    arm, wall, q0, traj = setup
    calls = []
    sim = hd.Simulation(arm, wall, theta_hat0=1.5 * arm.parameters())
    log = sim.run(q0, np.zeros(2), **traj, progress=calls.append)
    N = traj["f_d"].shape[0]
    shapes = dict(t=(N,), q=(N, 2), qd=(N, 2), tau=(N, 2), x_c=(N, 2), x_pd=(N, 1), e_p=(N, 1),
                  f=(N, 1), f_d=(N, 1), e_F=(N, 1), theta_hat=(N, 20), V=(N,), V_dot_pred=(N,),
                  constraint_violation=(N,), in_contact=(N,))
    for k, s in shapes.items():
        assert log[k].shape == s, k
    assert log["in_contact"].dtype == bool and log["in_contact"].all()
    assert log["status"] == "ok" and log["steps"] == N - 1
    assert log["status_time"] == pytest.approx((N - 1) * 1e-3)
    assert 95 <= len(calls) <= 110 and calls[-1] == 1.0
    # the theorem: V non-increasing, errors small at the end
    assert np.diff(log["V"]).max() <= 1e-12 * log["V"][0]
    assert np.abs(log["e_p"][-200:]).max() < 5e-3
    assert np.abs(log["f"][-200:] - log["f_d"][-200:]).max() < 0.2


@pytest.mark.parametrize("kw, name", [
    (dict(controller="pid"), "controller"),
    (dict(mode="fast"), "mode"),
    (dict(contact="foam"), "contact"),
    (dict(dt=0.0), "dt"),
    (dict(K=[1.0, 2.0, 3.0]), "K"),
    (dict(U=-1.0), "U"),
    (dict(theta_hat0=np.zeros(3)), "theta_hat0"),
    (dict(force_filter_tau=0.01), "force_filter_tau"),
    (dict(mode="sampled", control_dt=1.5e-3), "control_dt"),
    (dict(controller="hybrid_pd", pd_gains={"kq": 1.0}), "pd_gains"),
    (dict(log_every=0), "log_every"),
])
def test_invalid_arguments_are_value_errors_naming_them(setup, kw, name):
    arm, wall, _, _ = setup
    with pytest.raises(ValueError, match=name):
        hd.Simulation(arm, wall, **kw)


def test_run_validates_its_arrays(setup):
    arm, wall, q0, traj = setup
    sim = hd.Simulation(arm, wall)
    with pytest.raises(ValueError, match="f_d"):
        sim.run(q0, np.zeros(2), **{**traj, "f_d": traj["f_d"][:-1]})
    with pytest.raises(ValueError, match="q0"):
        sim.run(q0 + 0.1, np.zeros(2), **traj)  # not on the surface


def test_modes_and_determinism(setup):
    arm, wall, q0, traj = setup
    kw = dict(mode="sampled", force_noise=0.2, force_filter_tau=0.005, joint_noise=1e-5, seed=4)
    a = hd.Simulation(arm, wall, **kw).run(q0, np.zeros(2), **traj)
    b = hd.Simulation(arm, wall, **kw).run(q0, np.zeros(2), **traj)
    assert a["status"] == "ok"
    for k, v in a.items():
        if isinstance(v, np.ndarray):
            assert np.array_equal(v, b[k]), k
    soft = hd.Simulation(arm, wall, contact="soft", stiffness=5e4, damping=300.0).run(q0, np.zeros(2), **traj)
    assert soft["status"] == "ok" and soft["in_contact"][-1]
    pd = hd.Simulation(arm, wall, controller="hybrid_pd").run(q0, np.zeros(2), **traj)
    assert pd["status"] == "ok"


def test_progress_errors_propagate(setup):
    arm, wall, q0, traj = setup

    def boom(_):
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        hd.Simulation(arm, wall).run(q0, np.zeros(2), **traj, progress=boom)


def test_base_parameter_adaptation(setup):
    arm, wall, q0, traj = setup
    theta0 = 1.5 * arm.parameters()
    bp = arm.base_parameters()
    r = len(bp.independent)
    for option in (True, bp):
        log = hd.Simulation(arm, wall, theta_hat0=theta0, base_parameters=option).run(q0, np.zeros(2), **traj)
        assert log["status"] == "ok"
        assert log["beta_hat"].shape == (traj["f_d"].shape[0], r)
        assert np.diff(log["V"]).max() <= 1e-12 * log["V"][0]
        # the embedded estimate: β̂ on the independent entries, 0 on the others
        th = log["theta_hat"]
        assert np.array_equal(th[:, bp.independent], log["beta_hat"])
        assert not th[:, bp.dependent].any()
        assert np.allclose(log["beta_hat"][0], bp.beta(theta0), rtol=0, atol=1e-12)
        assert np.abs(log["e_p"][-200:]).max() < 5e-3
    full = hd.Simulation(arm, wall, theta_hat0=theta0, base_parameters=False).run(q0, np.zeros(2), **traj)
    assert "beta_hat" not in full
    # same start torques: Y_b K Θ̂0 = Y Θ̂0
    assert np.allclose(full["tau"][0], log["tau"][0], rtol=1e-9)
    with pytest.raises(ValueError, match="base_parameters"):
        hd.Simulation(arm, wall, base_parameters="yes")
    with pytest.raises(ValueError, match="base_parameters"):
        hd.Simulation(arm, wall, base_parameters=arm.base_parameters(viscous=True))
