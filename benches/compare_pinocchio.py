"""Side-by-side timing of holodyn's Python API against Pinocchio (`pin`) on the
same random states, in one run (these machines drift; compare ratios).

    python benches/compare_pinocchio.py [--robots ur5 panda] [--repeat 7] [--json out.json]

Per-call times are the minimum over `repeat` rounds of the mean over 64
states × `number` loops. Batch rows compare one holodyn batch call over N
states with a Python loop of N `pin` calls.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import pinocchio as pin

import holodyn as hd

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def per_call(fn, states, number, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            for s in states:
                fn(*s)
        best = min(best, (time.perf_counter() - t0) / (number * len(states)))
    return best


def load(name, robots_dir):
    if name == "ur5":
        pm = pin.buildModelFromUrdf(str(robots_dir / "ur_description/urdf/ur5_robot.urdf"))
        return hd.robots.ur5(), pm, pm.getFrameId("tool0")
    full = pin.buildModelFromUrdf(str(robots_dir / "panda_description/urdf/panda.urdf"))
    lock = [full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")]
    pm = pin.buildReducedModel(full, lock, pin.neutral(full))
    return hd.robots.panda(), pm, pm.getFrameId("panda_hand_tcp")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=200)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    robots_dir = hd.robots.example_robot_data_dir()
    rng = np.random.default_rng(0)
    results = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
               "pinocchio": pin.__version__, "holodyn": hd.__version__, "rows": []}
    print(f"pinocchio {pin.__version__}, holodyn {hd.__version__}, python {platform.python_version()}")
    print(f"{'robot':6} {'algorithm':44} {'holodyn µs':>11} {'pin µs':>9} {'pin/holodyn':>12}")
    for name in args.robots:
        arm, pm, fid = load(name, robots_dir)
        pd = pm.createData()
        n = arm.n
        S = [(rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n)) for _ in range(64)]
        taus = [pin.rnea(pm, pd, q, v, a).copy() for q, v, a in S]
        S3 = [(q, v, t) for (q, v, _), t in zip(S, taus)]

        def pin_jac(q):
            return pin.computeFrameJacobian(pm, pd, q, fid, LWA)

        def pin_reg(q, v, a):
            return pin.computeJointTorqueRegressor(pm, pd, q, v, a)

        rows = [
            ("rnea", arm.rnea, lambda q, v, a: pin.rnea(pm, pd, q, v, a), S),
            ("mass_matrix", lambda q, v, a: arm.mass_matrix(q), lambda q, v, a: pin.crba(pm, pd, q), S),
            ("coriolis_matrix", lambda q, v, a: arm.coriolis_matrix(q, v), lambda q, v, a: pin.computeCoriolisMatrix(pm, pd, q, v), S),
            ("gravity", lambda q, v, a: arm.gravity(q), lambda q, v, a: pin.computeGeneralizedGravity(pm, pd, q), S),
            ("forward_dynamics (aba)", arm.forward_dynamics, lambda q, v, t: pin.aba(pm, pd, q, v, t), S3),
            ("ee jacobian (LWA)", lambda q, v, a: arm.jacobian(q), lambda q, v, a: pin_jac(q), S),
        ]
        rows.append(("joint_torque_regressor", arm.joint_torque_regressor, pin_reg, S))
        # the Slotine–Li form (q̇_r ≠ q̇), which Pinocchio lacks, against its plain regressor
        rows.append(("regressor (Slotine-Li)", lambda q, v, a: arm.regressor(q, v, a, v), pin_reg, S))
        for label, ours, theirs, states in rows:
            t_h = per_call(ours, states, args.number, args.repeat)
            t_p = per_call(theirs, states, args.number, args.repeat)
            print(f"{name:6} {label:44} {t_h*1e6:11.3f} {t_p*1e6:9.3f} {t_p/t_h:12.2f}")
            results["rows"].append({"robot": name, "algorithm": label, "holodyn_us": t_h * 1e6, "pin_us": t_p * 1e6})
        # batch forms against a Python loop of pin calls
        N = args.batch
        Q = rng.uniform(-np.pi, np.pi, (N, n))
        V = rng.normal(size=(N, n))
        A = rng.normal(size=(N, n))
        T = arm.rnea_batch(Q, V, A)
        for label, ours, theirs in [
            ("rnea_batch", lambda: arm.rnea_batch(Q, V, A), lambda: [pin.rnea(pm, pd, Q[k], V[k], A[k]) for k in range(N)]),
            ("forward_dynamics_batch", lambda: arm.forward_dynamics_batch(Q, V, T), lambda: [pin.aba(pm, pd, Q[k], V[k], T[k]) for k in range(N)]),
            ("joint_torque_regressor_batch", lambda: arm.joint_torque_regressor_batch(Q, V, A),
             lambda: [pin.computeJointTorqueRegressor(pm, pd, Q[k], V[k], A[k]) for k in range(N)]),
        ]:
            t_h = per_call(ours, [()], 3, args.repeat) / N
            t_p = per_call(theirs, [()], 3, args.repeat) / N
            print(f"{name:6} {label + f' (N={N}, per state)':44} {t_h*1e6:11.3f} {t_p*1e6:9.3f} {t_p/t_h:12.2f}")
            results["rows"].append({"robot": name, "algorithm": label, "holodyn_us": t_h * 1e6, "pin_us": t_p * 1e6})
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
