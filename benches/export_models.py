"""Writes the UR5 and Panda as holodyn imports them (joint kinds, axes,
placements, the 10 inertial parameters per body, the tool frame) to plain text
for benches/pinocchio_cpp/bench.cpp, so the C++ side times the same models.

    python benches/export_models.py OUT_DIR
"""

import sys
from pathlib import Path

import numpy as np

import holodyn as hd


def export(arm: hd.Model, path: Path) -> None:
    # placements and axes are not exposed one by one; recover them from FK at q = 0
    # and at unit joint motions, which is exact for revolute/prismatic joints
    n = arm.n
    theta = arm.parameters().reshape(n, 10)
    poses = arm.body_poses(np.zeros(n))
    lines = []
    for i in range(n):
        parent = np.eye(4) if i == 0 else poses[i - 1]
        placement = np.linalg.solve(parent, poses[i])
        dq = np.zeros(n)
        dq[i] = 1e-3
        moved = np.linalg.solve(poses[i], arm.body_poses(dq)[i])
        if np.linalg.norm(moved[:3, 3]) > 1e-9:  # prismatic: translation along the axis
            kind, axis = "P", moved[:3, 3] / np.linalg.norm(moved[:3, 3])
        else:  # revolute: the rotation axis of R = exp(dq [axis]×)
            w = np.array([moved[2, 1] - moved[1, 2], moved[0, 2] - moved[2, 0], moved[1, 0] - moved[0, 1]])
            kind, axis = "R", w / np.linalg.norm(w)
        axis = np.where(np.abs(axis) < 1e-9, 0.0, axis)
        axis = np.where(np.abs(np.abs(axis) - 1.0) < 1e-9, np.sign(axis), axis)
        vals = [*axis, *placement[:3, :3].ravel(), *placement[:3, 3], *theta[i]]
        lines.append(f"{arm.joint_names[i]} {kind} " + " ".join(f"{v:.17g}" for v in vals))
    tool = np.linalg.solve(poses[-1], arm.ee_pose(np.zeros(n)))
    lines.append("tool " + " ".join(f"{v:.17g}" for v in [*tool[:3, :3].ravel(), *tool[:3, 3]]))
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    export(hd.robots.ur5(), out / "ur5.txt")
    export(hd.robots.panda(), out / "panda.txt")
