"""`rrrt stiffness`: the platform's Cartesian compliance and stiffness, at a pose, along a trajectory
or over a workspace slice."""

import argparse

import numpy as np

from ..core import defaults
from ..core.errors import InputError
from ..core.types import FloatArray
from ..present.text import fmt_g, fmt_input, table
from .common import (
    Result,
    Subparsers,
    add_common_options,
    add_trajectory_options,
    file_name,
    finite_float,
    note,
    robot_from_args,
    robot_json,
    trajectories_from_args,
    trajectory_options_given,
)

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "stiffness: the platform's compliance from elastic links and actuated joints"


UNIT = {"compliance": "m/N", "stiffness": "N/m", "deflection": "m", "load": "N"}


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "stiffness", help=HELP,
        description="The platform's 3x3 Cartesian compliance (m/N) and stiffness: the links as Euler-Bernoulli "
                    "beams of the robot file's [sections] and [material] (rigid without them), the actuated "
                    "joints' torsional stiffness ([stiffness] actuated), frictionless passive joints, a rigid "
                    "platform, small deflections. At a pose: principal stiffnesses and directions, and the "
                    "deflection under --load; along a trajectory: the quasi-static deflection under the "
                    "platform's inertial load m (g - a) plus the external force; over the workspace: the least "
                    "principal stiffness on a slice. SI units.")
    add_common_options(p, robot=True)
    p.add_argument("--pose", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
                   help="platform position, m (default, without --trajectory or --workspace: "
                        f"{' '.join(f'{v:g}' for v in defaults.POSE)}, the thesis circle's centre)")
    p.add_argument("--workspace", nargs="?", type=finite_float, const=defaults.CIRCLE["height"], metavar="Z",
                   help=f"map the least principal stiffness on the slice at height Z "
                        f"(default {defaults.CIRCLE['height']:g} m)")
    add_trajectory_options(p)
    p.add_argument("--load", nargs=3, type=finite_float, metavar=("FX", "FY", "FZ"),
                   help="force on the platform centre at --pose, N: print its deflection")
    p.add_argument("--extent", type=finite_float,
                   help="half-width of the slice (--workspace, --pose with --plot), m (default: the smallest L3)")
    p.add_argument("--grid", type=int, default=None,
                   help=f"slice points per axis (--workspace, --pose with --plot), 2 to {defaults.STIFFNESS_MAX_GRID} "
                        f"(default {defaults.ACCURACY_GRID})")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write a figure: the slice map (--pose, --workspace) or the deflection against time")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def _mode(args: argparse.Namespace) -> str:
    trajectory = bool(args.trajectory or args.trajectory_file)
    modes = [name for name, given in (("--pose", args.pose is not None), ("--workspace", args.workspace is not None),
                                      ("--trajectory", trajectory)) if given]
    if not modes and not trajectory_options_given(args):
        args.pose, modes = defaults.POSE, ["--pose"]
    if len(modes) != 1:
        raise InputError("give exactly one of --pose, --trajectory (or --trajectory-file) and --workspace"
                         + (f"; got {' and '.join(modes)}" if modes else ""))
    if args.load is not None and modes[0] != "--pose":
        raise InputError("--load applies to --pose (along a trajectory the load is the platform's inertial load)")
    if modes[0] != "--trajectory" and trajectory_options_given(args):
        raise InputError(f"{', '.join(trajectory_options_given(args))} applies to --trajectory, not to {modes[0]}")
    sliced = modes[0] == "--workspace" or (modes[0] == "--pose" and args.plot is not None)
    slice_options = [option for option in ("--grid", "--extent") if getattr(args, option[2:]) is not None]
    if slice_options and not sliced:
        raise InputError(f"{' and '.join(slice_options)} applies to the slice map of --workspace (or of --pose with "
                         f"--plot), not to {modes[0]}" + (" without --plot" if modes[0] == "--pose" else ""))
    return modes[0]


def run(args: argparse.Namespace) -> Result:
    from ..analysis import structure
    from ..present.plots import DEFLECTION_FIGURE, STIFFNESS_FIGURE, deflection_figure, figure_paths, slice_figure

    mode = _mode(args)
    if args.grid is not None:
        structure.check_grid(args.grid)  # before any work
    robot = robot_from_args(args)
    figure_name = DEFLECTION_FIGURE if mode == "--trajectory" else STIFFNESS_FIGURE
    figure = None if args.plot is None else figure_paths(args.plot, [figure_name], args.force)[figure_name]
    data = {"robot": robot_json(args, robot), "unit": UNIT, "elastic_links": robot.sections is not None,
            "actuated_stiffness": robot.actuated_stiffness}
    links = "elastic links" if robot.sections is not None else "rigid links"
    lines = []
    if mode == "--pose":
        result = structure.require_regular(structure.compliance(robot, args.pose))
        values, vectors = result.principal
        data.update(pose=result.p, compliance=result.compliance, stiffness=result.stiffness,
                    principal={"stiffness": values, "directions": vectors.T})
        lines += [f"Stiffness of robot {robot.name} at p = {fmt_input(result.p)} m ({links}, actuated joints "
                  f"{fmt_g(robot.actuated_stiffness, 4)} N·m/rad)", "",
                  "Compliance (m/N):", _matrix(result.compliance), "", "Stiffness (N/m):", _matrix(result.stiffness),
                  "", table(["principal stiffness (N/m)", "direction"],
                            [[fmt_g(v, 6), fmt_input(np.round(d, 6))] for v, d in zip(values, vectors.T)])]
        if args.load is not None:
            d = result.deflection(args.load)
            data["deflection"] = d
            lines += ["", f"Deflection under {fmt_input(args.load)} N: {fmt_input(np.round(d, 12))} m "
                          f"(|δ| = {fmt_g(np.linalg.norm(d), 4)} m)"]
    elif mode == "--trajectory":
        traj = trajectories_from_args(args)[0]
        note(f"stiffness: compliance at {len(traj.t)} samples of {traj.name}")
        deflected = structure.trajectory_deflection(robot, traj)
        norm = np.linalg.norm(deflected.deflection, axis=1)
        i = int(np.argmax(norm))
        data.update(trajectory=traj.name, t=deflected.t, load=deflected.load, deflection=deflected.deflection,
                    least_stiffness=deflected.least_stiffness,
                    max_deflection={"value": norm[i], "t": deflected.t[i], "vector": deflected.deflection[i]})
        lines += [f"Quasi-static deflection of robot {robot.name} along {traj.name} ({links}), load m (g - a) + F:",
                  f"  largest |δ| = {fmt_g(norm[i], 4)} m at t = {deflected.t[i]:.4g} s, δ = "
                  f"{fmt_input(np.round(deflected.deflection[i], 12))} m",
                  f"  least principal stiffness along the path {fmt_g(deflected.least_stiffness.min(), 4)} N/m"]
        if figure is not None:
            deflection_figure(deflected, traj.name, figure)
    if mode == "--workspace" or (mode == "--pose" and figure is not None):
        z = args.workspace if mode == "--workspace" else args.pose[2]
        note(f"stiffness: least principal stiffness on the slice z = {z:g} m")
        grid = defaults.ACCURACY_GRID if args.grid is None else args.grid
        smap = structure.stiffness_map(robot, z, args.extent, grid)
        if mode == "--workspace":
            data.update(slice={"z": z, "x": smap.x, "y": smap.y, "least_stiffness": smap.least_stiffness,
                               "reachable": smap.reachable, "singular": smap.singular})
            lines += [f"Least principal stiffness of robot {robot.name} on the slice z = {z:g} m ({links}), "
                      f"{grid} x {grid} points:",
                      f"  reachable {int(smap.reachable.sum())}, singular {int(smap.singular.sum())} (unbounded "
                      "compliance, left out)"]
            if np.isfinite(smap.least_stiffness).any():
                lines.append(f"  from {fmt_g(np.nanmin(smap.least_stiffness), 4)} to "
                             f"{fmt_g(np.nanmax(smap.least_stiffness), 4)} N/m")
        if figure is not None:
            slice_figure(smap.x, smap.y, smap.least_stiffness, z, "m", "least principal stiffness (N/m)",
                         f"Least principal stiffness of robot {robot.name}", figure,
                         None if mode == "--workspace" else args.pose)
    if figure is not None:
        data["files"] = [str(figure)]
        lines += ["", "Files written:", f"  {figure}"]
    return Result(data, "\n".join(lines))


def _matrix(M: FloatArray) -> str:
    return "\n".join("  " + "  ".join(f"{fmt_g(v, 6):>13}" for v in row) for row in M)
