"""`rrrt fk`: platform position for three actuated angles, one assembly mode or all of them."""
import argparse

import numpy as np

from ..core.errors import ConvergenceError
from ..core.tolerances import FK_SINGULAR
from ..present.text import fmt, fmt_g, fmt_input, table
from .common import Result, Subparsers, add_common_options, angle_deg, finite_float, note, robot_from_args, robot_json, unit_of, warn

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "forward kinematics: platform position for three actuated angles"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "fk", help=HELP,
        description="Platform position for actuated angles T1 T2 T3 (degrees, in (-180, 180]), by Newton "
                    "iteration from --guess (default: the platform above the base, legs half folded), or "
                    "every assembly mode with --all. cos theta3 >= 0 on every leg. The angles are the "
                    "commanded ones (encoder readings): the true angle is theta1 + the leg's theta1_offset.")
    for name in ("T1", "T2", "T3"):
        p.add_argument(name, type=angle_deg, help=f"theta1 of leg {name[1]}, deg")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--guess", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                     help="start point of the Newton iteration, m (the robot's length unit)")
    how.add_argument("--all", action="store_true",
                     help="every assembly mode found from a grid of start points, highest platform first")
    add_common_options(p, robot=True)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..model import kinematics as kin
    from ..model.feasibility import BELOW_BASE, INVERSE_SINGULARITY, above_base

    robot = robot_from_args(args)
    theta_deg = [args.T1, args.T2, args.T3]
    theta = np.radians(theta_deg)
    if args.all:
        note("fk: searching every assembly mode from a grid of start points")
        solutions = kin.forward_kinematics_all(robot, theta)
        if not solutions:
            raise ConvergenceError(
                f"no assembly mode found for theta1 = {theta_deg} deg: Newton converged from none of the "
                "start points, so these angles most likely place no platform (check the angles and the robot)")
        guess = None
    else:
        guess = kin.default_guess(robot) if args.guess is None else np.array(args.guess)
        solutions = [kin.forward_kinematics(robot, theta, guess=guess)]
    singular = [s.singular for s in solutions]
    direct = [str(i + 1) for i, s in enumerate(solutions) if not s.direct > FK_SINGULAR]
    inverse = [str(i + 1) for i, s in enumerate(solutions) if not s.inverse > FK_SINGULAR]
    if direct:
        warn(f"solution(s) {', '.join(direct)} lie at a singular pose, a direct singularity (the legs' "
             "constraints are degenerate there): the FK is ill-conditioned and the position accurate only to about the square "
             "root of the solver's tolerance")
    below = [str(i + 1) for i, s in enumerate(solutions) if not above_base(s.p[2])]
    if below:
        warn(f"solution(s) {', '.join(below)} lie {BELOW_BASE}")
    if inverse:
        warn(f"solution(s) {', '.join(inverse)} lie at a singular pose, an inverse singularity (a leg "
             f"{INVERSE_SINGULARITY}): the actuated angles do not determine the platform's velocity there")
    rows = [[i + 1, *(fmt(x) for x in s.p), fmt_g(s.residual, 2), s.iterations]
            for i, s in enumerate(solutions)]
    unit = unit_of(args, robot)
    start = "every assembly mode (--all)" if guess is None else f"Newton from {fmt_input(guess)} {unit}"
    text = "\n".join([
        f"FK of robot {robot.name} for theta1 = {fmt_input(theta_deg)} deg, {start}",
        "",
        table(["solution", f"x ({unit})", f"y ({unit})", f"z ({unit})", "residual", "iterations"], rows),
        "",
        "residual: max |F_k| / (robot size)^2, unit-free (F: the legs' closure equations).",
    ])
    data = {"theta1_deg": theta_deg, "robot": robot_json(args, robot),
            "mode": "all" if args.all else "newton",
            "guess": None if guess is None else guess.tolist(),
            "solutions": [s.p.tolist() for s in solutions],
            "residuals": [s.residual for s in solutions],
            "singular": singular,
            "above_base": [bool(above_base(s.p[2])) for s in solutions],
            "singularity_measures": [{"direct": s.direct, "inverse": s.inverse} for s in solutions],
            "iterations": [s.iterations for s in solutions]}
    return Result(data, text)

