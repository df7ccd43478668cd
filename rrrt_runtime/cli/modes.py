"""`rrrt modes`: the platform's natural frequencies and mode directions at a pose."""
import argparse

from ..core import defaults
from ..present.text import fmt_g, fmt_input, table
from .common import Result, add_common_options, finite_float, robot_from_args, robot_json

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "modes: the platform's natural frequencies and mode directions at a pose"

UNIT = {"frequencies": "Hz", "directions": "1", "stiffness": "N/m", "mass_matrix": "kg"}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "modes", help=HELP,
        description="The platform's natural frequencies (Hz, lowest first) and unit mode directions (base frame) "
                    "at a pose: K v = w^2 M v, with K the task-space stiffness of `rrrt stiffness` (links as "
                    "Euler-Bernoulli beams of [sections] and [material], rigid without them; the actuated joints' "
                    "[stiffness]) and M the closed chain's task-space mass matrix (links, platform, and the rotors "
                    "through the gear of a [drive]). A lumped model: the links' distributed mass enters only "
                    "through their rigid motion. SI units.")
    add_common_options(p, robot=True)
    p.add_argument("--pose", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), default=defaults.POSE,
                   help=f"platform position, m (default {' '.join(f'{v:g}' for v in defaults.POSE)}, the thesis "
                        "circle's centre)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..analysis.vibration import LUMPED_NOTE, modes

    robot = robot_from_args(args)
    result = modes(robot, args.pose)
    links = "elastic links" if robot.sections is not None else "rigid links"
    rotors = "" if robot.drive is None else (f", rotors n² J_m = "
                                             f"{fmt_g(robot.drive.gear_ratio ** 2 * robot.drive.rotor_inertia, 4)} kg m²")
    data = {"robot": robot_json(args, robot), "unit": UNIT, "pose": result.p, "frequencies": result.frequencies,
            "directions": result.directions.T, "stiffness": result.stiffness, "mass_matrix": result.mass_matrix,
            "elastic_links": robot.sections is not None, "actuated_stiffness": robot.actuated_stiffness,
            "note": LUMPED_NOTE}
    lines = [f"Natural frequencies of robot {robot.name} at p = {fmt_input(result.p)} m ({links}, actuated joints "
             f"{fmt_g(robot.actuated_stiffness, 4)} N·m/rad{rotors}):", "",
             table(["mode", "frequency (Hz)", "direction (base frame)"],
                   [[i + 1, fmt_g(f, 6), fmt_input(d.round(6))]
                    for i, (f, d) in enumerate(zip(result.frequencies, result.directions.T))], align="lrl"),
             "", f"Note: {LUMPED_NOTE}."]
    return Result(data, "\n".join(lines))
