"""`rrrt export`: the robot's model as code for use outside Python (standalone C for controllers)."""
from pathlib import Path

from ..export import FORMATS
from .common import Result, add_common_options, robot_from_args, robot_json


#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "write the model as standalone code (C for real-time controllers)"


def add_parser(subparsers):
    from ..export.c import PARAMETER_MODES

    p = subparsers.add_parser(
        "export", help=HELP,
        description="Write self-contained C (CasADi's code generator; no CasADi at run time) for the "
                    "robot's inverse kinematics, Jacobian, bounded-time forward kinematics and inverse "
                    "dynamics into DIR: rrrt.c, rrrt.h (every input and output documented), a Makefile "
                    "building librrrt.a and an example program, and README.md. Existing files are "
                    "replaced only with --force.")
    p.add_argument("--format", required=True, choices=FORMATS, help="what to write: c (standalone C)")
    p.add_argument("--output", required=True, metavar="DIR", type=Path,
                   help="directory to write into (created if missing)")
    p.add_argument("--parameters", choices=PARAMETER_MODES, default="baked",
                   help="baked (default): the robot's numbers are constants in the code; argument: the "
                        "geometry and the dynamics parameters are inputs of the functions")
    p.add_argument("--force", action="store_true", help="replace files that already exist in DIR")
    add_common_options(p, default_preset="thesis-dynamics")
    p.set_defaults(handler=run)


def run(args):
    from ..export import export

    robot = robot_from_args(args)
    written = export(robot, args.output, args.format, parameters=args.parameters, force=args.force)
    text = "\n".join([f"Exported robot {robot.name} as {args.format} (parameters {args.parameters}) into "
                      f"{args.output}:", *(f"  {path}" for path in written), "",
                      f"Build with: make -C {args.output}"])
    return Result({"robot": robot_json(args, robot), "format": args.format, "parameters": args.parameters,
                   "files": [str(path) for path in written]}, text)
