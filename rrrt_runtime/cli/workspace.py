"""`rrrt workspace`: the reachable workspace W+, its singularities and dexterity (spec §8)."""
import argparse
import math

from ..core import defaults
from ..core.errors import InputError
from ..present.text import fmt, fmt_g
from .common import Result, Subparsers, add_common_options, file_name, finite_float, note, robot_from_args, robot_json, unit_of

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "reachable workspace, singularities and dexterity (volume, GCI, usable cylinder)"


SIGNS = {"+": 1, "-": -1}


def sign(text: str) -> int:
    """argparse type: '+' or '-'."""
    if text not in SIGNS:
        raise argparse.ArgumentTypeError(f"expected + or -, got {text!r}")
    return SIGNS[text]


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "workspace", help=HELP,
        description="The reachable workspace W+ of the platform centre (p3 > 0, every leg reaches with the "
                    "chosen wrist) on a grid refined at its boundary: volume with an error estimate, bounding "
                    "box, z range on the base axis; inverse, direct and constraint singular points; the "
                    "condition number kappa of the Jacobian, the global conditioning index GCI, and the usable "
                    "workspace: the upright cylinder about the base axis of largest volume inside W+ with "
                    "kappa <= K and no singularity. Lengths in the robot's unit.")
    add_common_options(p, robot=True)
    p.add_argument("--wrist", type=sign, default=1, metavar="{+,-}",
                   help="wrist branch of every leg: + (cos theta3 >= 0, the thesis's; default) or -")
    p.add_argument("--elbow", type=sign, nargs=3, default=[1, 1, 1], metavar="S",
                   help="elbow branch of legs 1 2 3 for the Jacobian, each + (theta2 >= 0) or - (default + + +); "
                        "reachability does not depend on it")
    p.add_argument("--resolution", type=int, default=defaults.WORKSPACE_RESOLUTION, metavar="N",
                   help=f"grid points along the longest side of the box around W+ (default "
                        f"{defaults.WORKSPACE_RESOLUTION}; the grid has at most N^3 points)")
    p.add_argument("--max-condition", type=finite_float, default=defaults.MAX_CONDITION, metavar="K",
                   help=f"largest kappa in the usable cylinder, >= 1 (default {defaults.MAX_CONDITION:g})")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write slices coloured by kappa, a 3-D view of W+ and a histogram of 1/kappa (PNG)")
    p.add_argument("--force", action="store_true", help="overwrite existing figures")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..analysis.workspace import KINDS, workspace
    from ..present.plots import figure_paths, workspace_figure_names, workspace_figures

    robot = robot_from_args(args)
    if args.max_condition < 1:
        raise InputError(f"--max-condition must be >= 1 (kappa = sigma_max/sigma_min is never below 1), "
                         f"got {args.max_condition:g}")
    figures = None if args.plot is None else figure_paths(args.plot, workspace_figure_names(), args.force)
    result = workspace(robot, wrist=args.wrist, elbow=tuple(args.elbow), resolution=args.resolution,
                       max_condition=args.max_condition)
    written = []
    unit = unit_of(args, robot)
    if figures is not None:
        note(f"workspace: writing figures into {args.plot}")
        written = workspace_figures(result, figures.__getitem__, unit)
    cyl = result.cylinder
    kmin, kmed, kmax = (float(v) for v in result.condition)
    signs = {1: "+", -1: "-"}
    data = {
        "robot": robot_json(args, robot),
        "wrist": signs[result.wrist],
        "elbow": [signs[e] for e in result.elbow],
        "volume": result.volume,
        "volume_error": result.volume_error,
        "bounds": result.bounds,
        "bounds_error": result.bounds_error,
        "z_axis": result.z_axis,
        "gci": result.gci,
        "gci_error": result.gci_error,
        "condition": {"min": kmin, "median": kmed, "max": kmax},
        "condition_max_infinite": kmax == float("inf"),
        "max_condition": result.max_condition,
        "usable_cylinder": None if cyl is None else {"radius": cyl.radius, "z_min": cyl.z_min,
                                                     "z_max": cyl.z_max, "volume": cyl.volume,
                                                     "volume_error": result.cylinder_error},
        "singular_points": result.singular_counts,
        "resolution": result.resolution,
        "grid_step": result.step,
        "unit": unit,
        "files": [str(p) for p in written],
    }
    lo, hi = result.bounds
    lines = [f"Workspace W+ of robot {robot.name} (wrist {signs[result.wrist]}, elbow "
             f"{' '.join(signs[e] for e in result.elbow)}; lengths in {unit})", "",
             f"  volume        {fmt_g(result.volume, 6)} ± {fmt_g(result.volume_error, 2)} {unit}^3 "
             f"(grid of {result.inside.size:,} points, step {fmt_g(result.step)} {unit}, {result.levels} boundary "
             "refinements)",
             f"  bounds        x [{fmt_g(lo[0])}, {fmt_g(hi[0])}], y [{fmt_g(lo[1])}, {fmt_g(hi[1])}], "
             f"z [{fmt_g(lo[2])}, {fmt_g(hi[2])}] {unit} (W+ reaches each face"
             + (")" if not result.bounds_error.any() else
                f", and may reach up to {fmt_g(result.bounds_error.max(), 2)} {unit} beyond one)"),
             "  on the axis   " + ("W+ misses the base axis" if math.isnan(result.z_axis[0]) else
                                  f"z [{fmt_g(result.z_axis[0], 8)}, {fmt_g(result.z_axis[1], 8)}] {unit}"),
             f"  kappa         min {fmt_g(kmin)}, median {fmt_g(kmed)}, max {fmt_g(kmax)} (grid points of W+; unit-free)",
             f"  GCI           {fmt(result.gci)} ± {fmt_g(result.gci_error, 2)} (unit-free)",
             "  singular grid points: " + ", ".join(f"{kind} {result.singular_counts[kind]}" for kind in KINDS)]
    if cyl is None:
        lines.append(f"  usable cylinder: none (no disc about the axis with kappa <= {result.max_condition:g} "
                     "and no singularity)")
    else:
        lines.append(f"  usable cylinder (largest volume, kappa <= {result.max_condition:g}, no singularity): "
                     f"radius {fmt_g(cyl.radius)} {unit}, z [{fmt_g(cyl.z_min)}, {fmt_g(cyl.z_max)}] {unit}, volume "
                     f"{fmt_g(cyl.volume)} ± {fmt_g(result.cylinder_error, 2)} {unit}^3")
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))
