"""`rrrt ik`: every inverse-kinematics branch of every leg at a platform position."""
import argparse
import math
from typing import TYPE_CHECKING

import numpy as np

from ..core.tolerances import SINGULAR_TOL
from ..present.text import fmt, fmt_input, table
from .common import Result, Subparsers, add_common_options, finite_float, robot_from_args, robot_json, unit_of, warn

if TYPE_CHECKING:
    from ..model.kinematics import LegSolution

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "inverse kinematics: actuated and passive joint angles for a platform position"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "ik", help=HELP,
        description="Every branch of every leg at platform position (X, Y, Z), in the robot's length "
                    "unit. Angles are printed in degrees in (-180, 180]. The elbow + branch (theta2 >= 0) "
                    "comes first; the thesis's branches have cos theta3 >= 0. theta1 is the commanded angle "
                    "(the encoder's reading): the true one less the leg's theta1_offset.")
    for name in ("X", "Y", "Z"):
        p.add_argument(name, type=finite_float, help=f"platform centre {name.lower()}, m (the robot's length unit)")
    p.add_argument("--negative-cos3", action="store_true",
                   help="also list the cos theta3 < 0 branches (the thesis excludes them), after the others")
    add_common_options(p, robot=True)
    p.set_defaults(handler=run)


def _why_singular(leg: "LegSolution") -> str:
    """Which singularity a singular LegSolution is at: the test the IK flags it by (model.robot_ik:
    cos θ2 or sin θ3 within SINGULAR_TOL of ±1), on its first branch, with the angle it found."""
    q = leg.branches[0].q
    c2 = math.cos(q[1])
    if abs(c2) >= 1 - SINGULAR_TOL:
        state = "fully stretched" if c2 > 0 else "fully folded"
        return f"{state} (theta2 = {math.degrees(q[1]):.6g} deg)"
    return f"with |y_k| = L3 (theta3 = {math.degrees(q[2]):.6g} deg)"


def run(args: argparse.Namespace) -> Result:
    from ..model.kinematics import inverse_kinematics

    robot = robot_from_args(args)
    p = np.array([args.X, args.Y, args.Z])
    sol = inverse_kinematics(robot, p, negative_cos3=args.negative_cos3)
    sign = {1: "+", -1: "-"}
    legs, rows = [], []
    for leg in sol.legs:
        joints = [np.degrees(b.q) for b in leg.branches]  # q is in (-π, π] already
        legs.append({"leg": leg.leg,
                     "theta1_deg": [float(q[0]) for q in joints],
                     "joints_deg": [q.tolist() for q in joints],
                     "branches": [{"elbow": sign[b.elbow], "wrist": sign[b.wrist]} for b in leg.branches],
                     "singular": bool(leg.singular)})
        for b, q in zip(leg.branches, joints):
            rows.append([leg.leg, sign[b.elbow], sign[b.wrist], *(fmt(x) for x in q),
                         "singular" if leg.singular else ""])
    if sol.singular:
        reasons: dict[str, list[str]] = {}
        for leg in sol.legs:
            if leg.singular:
                reasons.setdefault(_why_singular(leg), []).append(str(leg.leg))
        warn("singular pose: " + "; ".join(f"leg(s) {', '.join(which)} {why}" for why, which in reasons.items())
             + ". The solution is returned, but branches merge and the Jacobian is unbounded here")
    lines = [f"IK of robot {robot.name} at p = {fmt_input(p)} {unit_of(args, robot)} (angles in deg"
             + ("; with the cos theta3 < 0 branches" if args.negative_cos3 else "") + ")",
             "",
             table(["leg", "elbow", "wrist", "theta1", "theta2", "theta3", "theta4", "theta5", ""], rows,
                   "rll" + "r" * 5 + "l")]
    if args.negative_cos3:
        missing = [str(leg.leg) for leg in sol.legs if all(b.wrist > 0 for b in leg.branches)]
        if missing:
            lines += ["", f"No cos theta3 < 0 branch of leg(s) {', '.join(missing)} reaches this pose."]
    text = "\n".join(lines)
    data = {"p": p.tolist(), "robot": robot_json(args, robot), "singular": bool(sol.singular), "legs": legs}
    return Result(data, text)
