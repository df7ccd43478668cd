"""`rrrt accuracy`: sensitivity of the platform position to the legs' geometry, and tolerance analysis."""
import argparse
from typing import TYPE_CHECKING

import numpy as np

from ..core import defaults
from ..core.errors import InputError
from ..present.text import fmt_g, fmt_input, table
from .common import Result, Subparsers, add_common_options, file_name, finite_float, note, robot_from_args, robot_json, unit_of

if TYPE_CHECKING:
    from ..analysis.accuracy import Tolerances

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "accuracy: sensitivity of the platform position to every leg's geometry, tolerances"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "accuracy", help=HELP,
        description="Sensitivity of the platform position to the 21 geometric parameters (L1_k, L2_k, L3_k, R_k, "
                    "r_k, phi_k, theta1_offset_k of legs k = 1..3) at fixed actuated angles, and with tolerances "
                    "the worst-case bounds (linear, and second-order from the curvature of p in the parameters) "
                    "and the statistical (uniform errors, linear) error, checked by Monte Carlo through the full "
                    "forward kinematics (a warning when a sample exceeds a bound), and the worst-case effect of a "
                    "clearance at every passive joint. Lengths in the robot's unit, angles in rad.")
    add_common_options(p, robot=True)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pose", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                       help="platform position to analyse (default, without --slice: "
                            f"{' '.join(f'{v:g}' for v in defaults.POSE)}, the thesis circle's centre)")
    where.add_argument("--slice", type=finite_float, metavar="Z",
                       help="map the worst-case error bound on the horizontal slice at height Z")
    p.add_argument("--tolerances", metavar="FILE.toml", type=file_name,
                   help="tolerances in a [tolerances] table (format: docs/structure.md, 'What is computed')")
    p.add_argument("--tolerance", action="append", metavar="NAME=VALUE", default=[],
                   help="a tolerance (half-width): L1 (every leg) or L1_2 (leg 2), ..., theta1_offset; "
                        "overrides --tolerances; repeat")
    p.add_argument("--clearance", type=finite_float, help="clearance of every passive joint (length)")
    p.add_argument("--samples", type=int,
                   help=f"Monte Carlo samples, 2 to {defaults.ACCURACY_MAX_SAMPLES:,} (default "
                        f"{defaults.ACCURACY_SAMPLES})")
    p.add_argument("--seed", type=int, help="Monte Carlo random seed, an integer >= 0 (default 0)")
    p.add_argument("--extent", type=finite_float, help="half-width of the slice (default: the smallest L3)")
    p.add_argument("--grid", type=int,
                   help=f"slice points per axis, 2 to {defaults.ACCURACY_MAX_GRID} (default {defaults.ACCURACY_GRID})")
    p.add_argument("--unit", help="name of the robot's length unit, for labels (default: the preset's, m for a "
                                  "robot file with masses, else 'length unit of FILE')")
    p.add_argument("--plot", metavar="DIR", type=file_name, help="write the slice's error-bound map as a PNG file")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def tolerances_from_args(args: argparse.Namespace) -> "Tolerances":
    from ..analysis.accuracy import PARAMETERS, Tolerances, load_tolerances

    table_ = {}
    if args.tolerances is not None:
        base = load_tolerances(args.tolerances)
        table_ = dict(zip(PARAMETERS, base.values), clearance=base.clearance)
    for item in args.tolerance:
        name, sep, value = item.partition("=")
        if not sep:
            raise InputError(f"--tolerance expects NAME=VALUE, got {item!r}")
        try:
            number = finite_float(value)
        except argparse.ArgumentTypeError:
            raise InputError(f"--tolerance {name}: expected a finite number, got {value!r}") from None
        table_[name.strip()] = number
    if args.clearance is not None:
        table_["clearance"] = args.clearance
    return Tolerances.from_mapping(table_, "tolerances")


def run(args: argparse.Namespace) -> Result:
    from ..analysis import accuracy as acc
    from ..present.plots import ACCURACY_FIGURE, figure_paths, slice_figure

    if args.pose is None and args.slice is None:
        args.pose = defaults.POSE
    # Options of the other analysis are refused, not ignored; every count is checked before any work.
    given = [option for option in ("--samples", "--seed", "--grid", "--extent") if getattr(args, option[2:]) is not None]
    monte_carlo, sliced = args.pose is not None, args.slice is not None or args.plot is not None
    unused = [o for o in given if (o in ("--samples", "--seed") and not monte_carlo)
              or (o in ("--grid", "--extent") and not sliced)]
    if unused:
        raise InputError(f"{' and '.join(unused)} applies to "
                         + ("the Monte Carlo of --pose, not to --slice" if not monte_carlo else
                            "the slice map of --slice (or of --pose with --plot), not to --pose without --plot"))
    args.samples = defaults.ACCURACY_SAMPLES if args.samples is None else args.samples
    args.seed = 0 if args.seed is None else args.seed
    args.grid = defaults.ACCURACY_GRID if args.grid is None else args.grid
    acc.check_samples(args.samples)
    acc.check_seed(args.seed)
    acc.check_grid(args.grid)
    robot = robot_from_args(args)
    tol = acc.check_tolerances(robot, tolerances_from_args(args))
    unit = unit_of(args, robot) if args.unit is None else args.unit
    figure = None if args.plot is None else figure_paths(args.plot, [ACCURACY_FIGURE], args.force)[ACCURACY_FIGURE]
    data = {"robot": robot_json(args, robot), "unit": unit, "parameters": list(acc.PARAMETERS),
            "tolerances": dict(zip(acc.PARAMETERS, tol.values)), "clearance_value": tol.clearance}
    lines = []
    tolerated = any(tol.values) or tol.clearance > 0
    if args.pose is not None:
        sens = acc.sensitivity(robot, args.pose)
        analysis = acc.tolerance_analysis(sens, tol)
        data.update(pose=sens.p, theta1=sens.theta1, sensitivity=sens.S, worst_case=analysis.worst_case,
                    second_order=analysis.second_order, std=analysis.std, covariance=analysis.covariance,
                    monte_carlo=None)
        if any(tol.values):
            mc = acc.monte_carlo(robot, sens, tol, args.samples, args.seed)
            data["monte_carlo"] = {"samples": mc.samples, "max": mc.max, "std": mc.std, "std_error": mc.std_error}
        if tol.clearance > 0:
            data["clearance"] = {"value": tol.clearance, "worst_case": analysis.clearance_worst_case}
        rows = [[name, *(fmt_g(v, 4) for v in sens.S[:, i]), fmt_g(t, 3)]
                for i, (name, t) in enumerate(zip(acc.PARAMETERS, tol.values))]
        lines += [f"Accuracy of robot {robot.name} at p = {fmt_input(sens.p)} {unit}, actuated angles held at "
                  f"{fmt_input(np.degrees(sens.theta1).round(6))} deg", "",
                  f"Sensitivity dp/dxi ({unit} per {unit}; {unit} per rad for phi and theta1_offset):", "",
                  table(["parameter", "dx", "dy", "dz", f"tolerance ({unit} or rad)"], rows), ""]
        if tolerated:
            lines += [f"Position error bounds ({unit}):", ""]
            lines.append(table(["axis", "worst case (linear)", "2nd-order bound", "std (uniform, linear)", "MC max",
                                "MC std", "clearance worst case (linear)"],
                               [[axis, fmt_g(analysis.worst_case[a], 4), fmt_g(analysis.second_order[a], 4),
                                 fmt_g(analysis.std[a], 4),
                                 *((fmt_g(mc.max[a], 4), f"{fmt_g(mc.std[a], 4)} ± {fmt_g(mc.std_error[a], 2)}")
                                   if data["monte_carlo"] else ("-", "-")),
                                 fmt_g(analysis.clearance_worst_case[a], 4)] for a, axis in enumerate("xyz")]))
        else:
            lines.append("No tolerances given (--tolerances, --tolerance, --clearance): sensitivities only.")
    z = args.pose[2] if args.pose is not None else args.slice
    if args.slice is not None or figure is not None:
        note(f"accuracy: worst-case bound on the slice z = {z:g}")
        amap = acc.accuracy_map(robot, tol, z, args.extent, args.grid)
        if args.slice is not None:
            inside = amap.reachable & ~amap.singular
            data.update(slice={"z": z, "x": amap.x, "y": amap.y, "worst_case_norm": amap.worst_case,
                               "second_order_norm": amap.second_order,
                               "reachable": amap.reachable, "singular": amap.singular})
            lines += [f"Linear worst-case error bound (norm over x, y, z) of robot {robot.name} on the slice z = {z:g} "
                      f"{unit}, {args.grid} x {args.grid} points:",
                      f"  reachable points {int(amap.reachable.sum())}, direct singularities "
                      f"{int(amap.singular.sum())} (unbounded, left out)"]
            if inside.any() and tolerated:
                lines.append(f"  bound from {np.nanmin(amap.worst_case):.4g} to {np.nanmax(amap.worst_case):.4g} "
                             f"{unit}; second-order bound from {np.nanmin(amap.second_order):.4g} to "
                             f"{np.nanmax(amap.second_order):.4g} {unit}")
            elif not tolerated:
                lines.append("  no tolerances given: the bound is zero everywhere")
        if figure is not None:
            slice_figure(amap.x, amap.y, amap.worst_case, z, unit, f"worst-case error bound |e| ({unit})",
                         f"Position error bound of robot {robot.name}", figure,
                         None if args.pose is None else args.pose)
            data["files"] = [str(figure)]
            lines += ["", "Files written:", f"  {figure}"]
    return Result(data, "\n".join(lines))
