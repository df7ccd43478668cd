"""`rrrt export`: the robot's model for use outside Python (C for controllers, MJCF, URDF)."""

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core.errors import InputError
from ..export import FORMATS
if TYPE_CHECKING:
    from ..model.robot import Robot

from .common import Result, Subparsers, add_common_options, file_name, finite_float, robot_from_args, robot_json

#: The formats' own options (export.Format.options), each an option --NAME of the command.
OPTIONS = ("parameters", "pose")
#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "write the model as standalone code (C), MJCF (MuJoCo) or URDF (RViz)"


def add_parser(subparsers: Subparsers) -> None:
    from ..export.c import PARAMETER_MODES

    p = subparsers.add_parser(
        "export", help=HELP,
        description="c: self-contained C (CasADi's code generator; no CasADi at run time) for the robot's "
                    "inverse kinematics, Jacobian, bounded-time forward kinematics and (a robot with masses) "
                    "inverse dynamics into the directory OUTPUT: rrrt.c, rrrt.h (every input and output documented), a "
                    "Makefile building librrrt.a and an example program, and README.md. mjcf: the closed "
                    "chain for MuJoCo in the file OUTPUT (legs as hinge chains welded to the platform, "
                    "motors on the θ1 joints, keyframe home at --pose). urdf: the spanning tree for RViz "
                    "in the file OUTPUT (URDF has no loops; the closure frames are named links). Existing "
                    "files are replaced only with --force.")
    p.add_argument("--format", required=True, choices=tuple(FORMATS),
                   help="what to write: " + ", ".join(f"{name} ({f.description})" for name, f in FORMATS.items()))
    p.add_argument("--output", required=True, metavar="OUTPUT", type=file_name,
                   help="c: directory to write into (created with its missing parents); mjcf, urdf: the "
                        "file to write")
    p.add_argument("--parameters", choices=PARAMETER_MODES, default=None,
                   help="c only. baked (default): the robot's numbers are constants in the code; argument: "
                        "the geometry and the dynamics parameters are inputs of the functions")
    p.add_argument("--pose", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), default=None,
                   help="mjcf only: the platform position of keyframe home, m (default: the thesis circle's "
                        "start, 0.2 0 1), elbow + on every leg")
    p.add_argument("--force", action="store_true", help="replace files that already exist")
    add_common_options(p, robot=True)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..core.files import refuse_inputs
    from ..export.c import FILES

    fmt = FORMATS[args.format]
    for option in OPTIONS:
        if getattr(args, option) is not None and option not in fmt.options:
            owners = " or ".join(name for name, f in FORMATS.items() if option in f.options)
            raise InputError(f"--{option} applies to --format {owners} only, got --format {args.format}")
    robot = robot_from_args(args)
    for path in [args.output / name for name in FILES] if fmt.directory else [args.output]:
        refuse_inputs(path, [args.robot], "--output")  # --force would replace the robot file being read
    data: dict[str, Any] = {"robot": robot_json(args, robot), "format": args.format}
    written, text = WRITERS[args.format](args, robot, data)
    data["files"] = [str(path) for path in written]
    return Result(data, "\n".join(text))


def _write_c(args: argparse.Namespace, robot: "Robot", data: dict[str, Any]) -> tuple[list[Path], list[str]]:
    from ..export import export
    from ..export.c import dynamics_left_out

    parameters = args.parameters or "baked"
    written = export(robot, args.output, "c", parameters=parameters, force=args.force)
    data["parameters"] = parameters
    left_out = dynamics_left_out(robot)
    return written, [f"Exported robot {robot.name} as c (parameters {parameters}) into {args.output}:",
                     *(f"  {path}" for path in written), *([left_out] if left_out else []), "",
                     f"Build with: make -C {args.output}"]


def _write_mjcf(args: argparse.Namespace, robot: "Robot", data: dict[str, Any]) -> tuple[list[Path], list[str]]:
    from ..export import export
    from ..export.mjcf import default_pose

    written = export(robot, args.output, "mjcf", pose=args.pose, force=args.force)
    data["pose"] = [float(x) for x in (default_pose() if args.pose is None else args.pose)]
    return written, [f"Exported robot {robot.name} as mjcf (keyframe home at p = {data['pose']} m) to {written[0]}"]


def _write_urdf(args: argparse.Namespace, robot: "Robot", data: dict[str, Any]) -> tuple[list[Path], list[str]]:
    from ..export import export

    written = export(robot, args.output, "urdf", force=args.force)
    return written, [f"Exported robot {robot.name} as urdf to {written[0]}"]


#: How the command writes each format of export.FORMATS and what it says of it.
WRITERS: dict[str, Callable[[argparse.Namespace, "Robot", dict[str, Any]], tuple[list[Path], list[str]]]] = {
    "c": _write_c, "mjcf": _write_mjcf, "urdf": _write_urdf}
