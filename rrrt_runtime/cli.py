"""The `rrrt` command line: `rrrt ik`, `rrrt fk`, `rrrt demo`, and the commands other modules add.

Conventions every command follows:
- angles at the command line are in degrees, in (-180, 180]; lengths in the robot's unit;
- `--json` prints exactly one JSON document on stdout (non-finite numbers become null, with a
  flag saying why); the text output is for people and may change;
- a user error (any RRRTError) prints `rrrt: error: <what was wrong and what was expected>` on
  stderr and exits with status 2, stdout stays empty; warnings and progress go to stderr;
- output files are never overwritten unless `--force` is given (`refuse_overwrite`).

Adding a command (e.g. `dynamics`, `optimize`): write a module `rrrt_runtime/cli_<name>.py` with

    def add_parser(subparsers):
        p = subparsers.add_parser("dynamics", help="...", description="...")
        add_common_options(p, default_preset="thesis-dynamics")   # --preset | --robot, --json
        p.add_argument(...)                                       # angle_deg, finite_float, ...
        p.set_defaults(handler=run)

    def run(args):                    # -> Result(data, text); raise RRRTError for user errors
        robot = robot_from_args(args)
        ...
        return Result({"robot": robot_json(args, robot), ...}, text)

`main` finds every `cli_*` module of the package (sorted by name) and calls its `add_parser`; no
edit here is needed. `add_parser` must be cheap: import heavy modules inside `run`.
"""
import argparse
import importlib
import json
import math
import pkgutil
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConvergenceError, InputError, RRRTError

PROG = "rrrt"


@dataclass
class Result:
    """What a command produced: `data` for --json (a JSON-ready dict), `text` for people."""

    data: dict
    text: str


# --- output helpers -------------------------------------------------------------------------------

def warn(message):
    print(f"{PROG}: warning: {message}", file=sys.stderr, flush=True)


def progress(message):
    print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def jsonable(obj):
    """A copy of obj that json.dumps accepts: NumPy values converted, nan/inf replaced by None.

    Producers should add a flag beside a value that can be non-finite (e.g. "cond_infinite");
    this is the last line of defence so that no NaN ever reaches stdout.
    """
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f" and np.all(np.isfinite(obj)):
            return obj.tolist()  # the common case, without a Python-level walk
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def refuse_overwrite(path, force):
    """Raise InputError if `path` exists and --force was not given (for commands that write files)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path} is a directory; expected a file name")
    if path.exists() and not force:
        raise InputError(f"{path} exists; not overwriting it (use --force to replace it)")
    return path


# --- argument types -------------------------------------------------------------------------------

def finite_float(text):
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def angle_deg(text):
    """argparse type: an angle in degrees in (-180, 180]."""
    value = finite_float(text)
    if not -180.0 < value <= 180.0:
        wrapped = math.remainder(value, 360.0)
        wrapped = 180.0 if wrapped == -180.0 else wrapped
        raise argparse.ArgumentTypeError(
            f"expected an angle in degrees in (-180, 180], got {text!r} (the same angle is {wrapped:g})")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse with 'rrrt: error: ...' messages, and numbers like -1e3 or -inf read as values."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse only recognises -5 and -.5 as negative numbers; -1e3, -inf and -nan would be taken
        # for options. (Private attribute; harmless if a future argparse drops it.)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"{PROG}: error: {message} (see '{self.prog} --help')\n")


# --- robot options, shared by every command that takes a robot ------------------------------------

def add_common_options(parser, default_preset=None):
    """--preset NAME | --robot FILE.toml (mutually exclusive) and --json.

    default_preset: the preset used when neither is given; None for a command that takes no robot
    (then only --json is added).
    """
    if default_preset is not None:
        from .robot import PRESETS

        group = parser.add_mutually_exclusive_group()
        group.add_argument("--preset", metavar="NAME",
                           help=f"a robot shipped with rrrt: {', '.join(PRESETS)} (default: {default_preset})")
        group.add_argument("--robot", metavar="FILE.toml", type=Path,
                           help="a robot description file (format: README.md, 'Robot files')")
        parser.set_defaults(default_preset=default_preset)
    parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")


def robot_from_args(args):
    """The Robot chosen by --preset / --robot (or the command's default preset)."""
    from .robot import load_robot, preset

    if getattr(args, "robot", None) is not None:
        return load_robot(args.robot)
    return preset(args.preset or args.default_preset)


def robot_json(args, robot):
    """How the robot is named in JSON output: its name, where it came from and its geometry."""
    g = robot.geometry
    source = ({"file": str(args.robot)} if getattr(args, "robot", None) is not None
              else {"preset": robot.name})
    return {"name": robot.name, **source,
            "geometry": {"L1": g.L1, "L2": g.L2, "L3": list(g.L3), "R": g.R, "r": g.r}}


# --- ik ---------------------------------------------------------------------------------------------

def _add_ik(subparsers):
    p = subparsers.add_parser(
        "ik", help="inverse kinematics: actuated and passive joint angles for a platform position",
        description="Every branch of every leg at platform position (X, Y, Z), in the robot's length "
                    "unit. Angles are printed in degrees in (-180, 180]. The elbow + branch (theta2 >= 0) "
                    "comes first; the thesis's branches have cos theta3 >= 0.")
    for name in ("X", "Y", "Z"):
        p.add_argument(name, type=finite_float, help=f"platform centre {name.lower()} (robot length unit)")
    p.add_argument("--negative-cos3", action="store_true",
                   help="also list the cos theta3 < 0 branches (the thesis excludes them), after the others")
    add_common_options(p, default_preset="thesis-kinematics")
    p.set_defaults(handler=run_ik)


def fmt_input(values):
    """Numbers a user gave, as they would type them: (60, 60, 300)."""
    return "(" + ", ".join(f"{float(v):.10g}" for v in values) + ")"


def _why_singular(leg):
    """Which singularity a singular LegSolution is at, from its first branch's joint angles."""
    q = np.degrees(leg.branches[0].q)
    if abs(q[1]) < 1e-3:
        return "fully stretched (theta2 = 0)"
    if abs(abs(q[1]) - 180.0) < 1e-3:
        return "fully folded (theta2 = 180)"
    return "with |y_k| = L3 (theta3 = +-90)"


def run_ik(args):
    from .kinematics import inverse_kinematics
    from .report import fmt, table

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
        reasons = {}
        for leg in sol.legs:
            if leg.singular:
                reasons.setdefault(_why_singular(leg), []).append(str(leg.leg))
        warn("singular pose: " + "; ".join(f"leg(s) {', '.join(which)} {why}" for why, which in reasons.items())
             + ". The solution is returned, but branches merge and the Jacobian is unbounded here")
    lines = [f"IK of robot {robot.name} at p = {fmt_input(p)} (angles in deg"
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


# --- fk ---------------------------------------------------------------------------------------------

def _add_fk(subparsers):
    p = subparsers.add_parser(
        "fk", help="forward kinematics: platform position for three actuated angles",
        description="Platform position for actuated angles T1 T2 T3 (degrees, in (-180, 180]), by Newton "
                    "iteration from --guess (default: the platform above the base, legs half folded), or "
                    "every assembly mode with --all. cos theta3 >= 0 on every leg.")
    for name in ("T1", "T2", "T3"):
        p.add_argument(name, type=angle_deg, help=f"theta1 of leg {name[1]}, deg")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--guess", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                     help="start point of the Newton iteration (robot length unit)")
    how.add_argument("--all", action="store_true",
                     help="every assembly mode found from a grid of start points, highest platform first")
    add_common_options(p, default_preset="thesis-kinematics")
    p.set_defaults(handler=run_fk)


def run_fk(args):
    from . import kinematics as kin
    from .report import fmt, fmt_g, table

    robot = robot_from_args(args)
    theta_deg = [args.T1, args.T2, args.T3]
    theta = np.radians(theta_deg)
    if args.all:
        progress("fk: searching every assembly mode from a grid of start points")
        solutions = kin.forward_kinematics_all(robot, theta)
        if not solutions:
            raise ConvergenceError(
                f"no assembly mode found for theta1 = {theta_deg} deg: Newton converged from none of the "
                "start points, so these angles most likely place no platform (check the angles and the robot)")
        guess = None
    else:
        guess = kin.default_guess(robot) if args.guess is None else np.array(args.guess)
        solutions = [kin.forward_kinematics(robot, theta, guess=guess)]
    singular = [_fk_singular(robot, s.p) for s in solutions]
    if any(singular):
        warn("solution(s) " + ", ".join(str(i + 1) for i, s in enumerate(singular) if s)
             + " lie at a singular pose: the FK is ill-conditioned there and the position accurate only to "
               "about the square root of the solver's tolerance")
    rows = [[i + 1, *(fmt(x) for x in s.p), fmt_g(s.residual, 2), s.iterations]
            for i, s in enumerate(solutions)]
    start = "every assembly mode (--all)" if args.all else f"Newton from {fmt_input(guess)}"
    text = "\n".join([
        f"FK of robot {robot.name} for theta1 = {fmt_input(theta_deg)} deg, {start}",
        "",
        table(["solution", "x", "y", "z", "residual", "iterations"], rows),
    ])
    data = {"theta1_deg": theta_deg, "robot": robot_json(args, robot),
            "mode": "all" if args.all else "newton",
            "guess": None if guess is None else guess.tolist(),
            "solutions": [s.p.tolist() for s in solutions],
            "residuals": [s.residual for s in solutions],
            "singular": singular,
            "iterations": [s.iterations for s in solutions]}
    return Result(data, text)


def _fk_singular(robot, p):
    """Whether an FK solution is a singular pose of the thesis's branches (IK or Jacobian)."""
    from . import kinematics as kin

    try:
        return bool(kin.inverse_kinematics(robot, p).singular or kin.jacobian(robot, p).singular)
    except RRRTError:  # another branch combination reaches it; the Jacobian check does not apply
        return False


# --- demo -------------------------------------------------------------------------------------------

def _add_demo(subparsers):
    p = subparsers.add_parser(
        "demo", help="the thesis's examples recomputed from the model, beside the thesis's numbers",
        description="Print the report: each section recomputes the thesis's examples and compares them "
                    "with the thesis's printed numbers, naming its errata. With --plot DIR, sections that "
                    "draw figures write them into DIR (created if needed); figures already there are "
                    "replaced only with --force.")
    p.add_argument("--plot", metavar="DIR", type=Path, help="directory for the figures")
    p.add_argument("--force", action="store_true", help="replace figures that already exist in DIR")
    add_common_options(p)
    p.set_defaults(handler=run_demo)


def run_demo(args):
    from .report import build_report, render_text

    report = build_report(plot_dir=args.plot, progress=lambda m: progress(f"demo: {m}"), force=args.force)
    text = render_text(report)
    if report.figures:
        text += "\nFigures written:\n" + "\n".join(f"  {p}" for p in report.figures) + "\n"
    return Result(report.data(), text.rstrip("\n"))


# --- main -------------------------------------------------------------------------------------------

#: Commands defined in this module, in the order of `rrrt --help`.
BUILTIN = (_add_ik, _add_fk, _add_demo)


def command_modules():
    """The `cli_*` modules of the package that contribute commands (sorted by name)."""
    from . import __path__ as package_path

    names = sorted(m.name for m in pkgutil.iter_modules(package_path) if m.name.startswith("cli_"))
    return [importlib.import_module(f"{__package__}.{name}") for name in names]


def build_parser():
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("rrrt")
    except PackageNotFoundError:
        ver = "unknown"
    parser = _Parser(prog=PROG, description="Kinematics, dynamics and energy-optimal design of the 3-RRRT "
                                            "translational parallel robot.")
    parser.add_argument("--version", action="version", version=f"{PROG} {ver}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    for add in BUILTIN:
        add(sub)
    for module in command_modules():
        module.add_parser(sub)
    return parser


def main(argv=None):
    """Run the CLI; returns the exit status (0, or 2 for a user error)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else 2
    try:
        # Overflow and invalid operations are caught by explicit checks on every output, with a
        # message; NumPy's own warnings would only add noise.
        with np.errstate(all="ignore"):
            result = args.handler(args)
    except RRRTError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr, flush=True)
        return 2
    except OverflowError:  # a value beyond double precision that no check caught earlier
        print(f"{PROG}: error: a number is too large to compute with in double precision; use smaller "
              "inputs (lengths, times and rates well below 1e100)", file=sys.stderr, flush=True)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr, flush=True)
        return 130
    out = json.dumps(jsonable(result.data), indent=2, allow_nan=False) if args.json else result.text
    try:
        print(out, flush=True)
    except BrokenPipeError:  # e.g. `rrrt demo | head`: the reader has gone; not an error of ours
        sys.stdout = None
    return 0


if __name__ == "__main__":
    sys.exit(main())
