"""The `holodyn` command line.

    holodyn info ROBOT        model summary (ROBOT: puma560, planar2, planar3, ur5, panda or a URDF path)
"""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional

import numpy as np

from . import robots
from ._holodyn import HolodynError, Model


def load_robot(spec: str, end_effector: Optional[str] = None) -> Model:
    """A built-in robot by name, or a URDF file by path."""
    builtin = {
        "puma560": robots.puma560,
        "planar2": lambda: robots.planar([1.0, 0.8], [2.0, 1.2]),
        "planar3": lambda: robots.planar([1.0, 0.8, 0.3], [2.0, 1.2, 0.4]),
        "ur5": robots.ur5,
        "panda": robots.panda,
    }
    if spec in builtin:
        return builtin[spec]()
    if spec.endswith(".urdf") or "/" in spec:
        return Model.from_urdf(spec, end_effector)
    raise ValueError(f"unknown robot '{spec}': use one of {', '.join(builtin)} or a path to a .urdf file")


def _cmd_info(args: argparse.Namespace) -> int:
    arm = load_robot(args.robot, args.end_effector)
    print(arm.summary(), end="")
    q = np.zeros(arm.n) if args.q is None else np.array(args.q, dtype=float)
    np.set_printoptions(precision=5, suppress=True, linewidth=120)
    print(f"\nat q = {q}:")
    print("end-effector pose (4x4):")
    print(arm.ee_pose(q))
    print("mass matrix M(q):")
    print(arm.mass_matrix(q))
    print("gravity torque G(q):", arm.gravity(q))
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="holodyn", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("info", help="model summary, end-effector pose and mass matrix at a pose")
    p.add_argument("robot", help="puma560, planar2, planar3, ur5, panda, or a URDF path")
    p.add_argument("--end-effector", "--ee", default=None, help="end-effector link of a URDF")
    p.add_argument("--q", type=float, nargs="+", default=None, help="joint positions (default: zeros)")
    p.set_defaults(func=_cmd_info)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (HolodynError, ValueError, FileNotFoundError) as e:
        print(f"holodyn: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
