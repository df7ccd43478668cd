"""`rrrt plan`: energy- or time-optimal platform motion through waypoints."""

import argparse

import numpy as np

from ..core import defaults
from .common import (
    Result,
    Subparsers,
    add_common_options,
    check_outputs,
    file_name,
    finite_float,
    robot_from_args,
    robot_json,
)

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "optimal motion: the platform path and timing through waypoints of least energy or time"


def add_parser(subparsers: Subparsers) -> None:
    from ..model.energy import MINIMISABLE

    p = subparsers.add_parser(
        "plan", help=HELP,
        description="Direct collocation (casadi.Opti + IPOPT, exact derivatives) of the platform's motion through "
                    "the waypoints, in order: with --duration the motion of least energy (--metric), with "
                    "--time-optimal the fastest one under --max-torque / --max-speed (motor side for a robot "
                    "with a [drive]). Every knot stays reachable with the optimiser's margins and clear of "
                    "singularities. The result is compared with cycloidal moves through the same waypoints in "
                    "the same time. SI units.")
    add_common_options(p, robot=True)
    p.add_argument("--waypoint", nargs=3, type=finite_float, action="append", metavar=("X", "Y", "Z"), required=True,
                   help="a point the platform passes, m (repeat: at least 2, in order)")
    how = p.add_mutually_exclusive_group(required=True)
    how.add_argument("--duration", type=finite_float, help="duration of the motion, s (minimise the energy)")
    how.add_argument("--time-optimal", action="store_true", help="minimise the duration under the bounds")
    p.add_argument("--metric", choices=MINIMISABLE, default=defaults.METRIC,
                   help=f"energy metric to minimise (default {defaults.METRIC})")
    p.add_argument("--max-torque", type=finite_float, help="bound on every drive torque, N·m")
    p.add_argument("--max-speed", type=finite_float, help="bound on every drive speed, rad/s")
    p.add_argument("--intervals", type=int, default=defaults.PLAN_INTERVALS,
                   help=f"collocation intervals (default {defaults.PLAN_INTERVALS})")
    p.add_argument("--rest", action="store_true", help="start and end at rest (zero velocity and acceleration)")
    p.add_argument("--csv", metavar="FILE", type=file_name,
                   help="write the planned motion, sampled as densely as its energy is evaluated (PLAN_DENSE_SAMPLES per "
                        "interval), in the format of --trajectory-file (rrrt dynamics reads it)")
    p.add_argument("--plot", metavar="DIR", type=file_name, help="write the path and the profiles as PNG files")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..design.plan import PlanProblem, plan
    from ..model.trajectory import to_csv
    from ..present.plots import PLAN_FIGURES, plan_figures

    robot = robot_from_args(args)
    csv, figures, _ = check_outputs(args, list(PLAN_FIGURES))
    problem = PlanProblem(robot, np.array(args.waypoint), args.duration, args.time_optimal, args.metric,
                          args.max_torque, args.max_speed, args.intervals, args.rest)
    result = plan(problem)
    written = []
    if csv is not None:
        # the motion itself, as densely as its energy was evaluated: the knots alone are too coarse for it
        dense = defaults.PLAN_DENSE_SAMPLES * problem.intervals + 1
        written.append(to_csv(result.resample(dense), csv, overwrite=True))
    if figures is not None:
        written += plan_figures(result, figures)
    tr, motion = result.trajectory, result.motion
    saving = (None if result.reference_energy is None or result.reference_energy == 0
              else 1 - result.energy / result.reference_energy)
    side = "motor side" if robot.drive is not None else "joint side"
    ends = ("at rest at both ends" if problem.rest else
            f"free end velocities: {np.linalg.norm(tr.pd[0]):.3g} m/s at the start, {np.linalg.norm(tr.pd[-1]):.3g} "
            "m/s at the end")
    data = {"robot": robot_json(args, robot), "waypoints": problem.waypoints.tolist(), "metric": problem.metric,
            "energy": result.energy, "energy_error": motion.energy_error,
            "quadrature_energy": result.quadrature_energy, "duration": result.duration,
            "iterations": result.iterations, "seconds": result.seconds, "status": result.status,
            "active_bounds": list(result.active), "intervals": problem.intervals, "rest": problem.rest,
            "peaks": {"torque": motion.peak_torque, "speed": motion.peak_speed,
                      "platform_speed": motion.peak_platform_speed, "side": side},
            "bound_excess": motion.excess,
            "cycloidal": {"energy": result.reference_energy, "compared": result.reference_energy is not None,
                          "comparison": result.comparison,
                          "peaks": None if result.reference_motion is None else
                          {"torque": result.reference_motion.peak_torque, "speed": result.reference_motion.peak_speed,
                           "platform_speed": result.reference_motion.peak_platform_speed}},
            "saving": saving,
            "trajectory": {"t": tr.t, "p": tr.p, "pd": tr.pd, "pdd": tr.pdd},
            "files": [str(p) for p in written]}
    goal = "time-optimal" if problem.time_optimal else f"least '{problem.metric}' energy"
    excess = [f"{name} bound by {100 * v:.2g} %" for name, v in motion.excess.items() if v > 0]
    lines = [f"Motion plan of robot {robot.name} through {len(problem.waypoints)} waypoints, {goal} "
             f"({problem.intervals} intervals, {ends})", "",
             f"  duration {result.duration:.6g} s, {problem.metric} energy {result.energy:.6g} "
             f"± {motion.energy_error:.2g} J of the planned motion (the optimiser's quadrature: "
             f"{result.quadrature_energy:.6g} J; {result.iterations} IPOPT iterations, {result.seconds:.2f} s, "
             f"{result.status})",
             f"  peaks: drive torque {motion.peak_torque:.4g} N·m, drive speed {motion.peak_speed:.4g} rad/s "
             f"({side}), platform speed {motion.peak_platform_speed:.4g} m/s",
             "  cycloidal moves: " + (
                 f"{result.reference_energy:.6g} J, peaks {result.reference_motion.peak_torque:.4g} N·m, "
                 f"{result.reference_motion.peak_speed:.4g} rad/s ({result.comparison})"
                 + (f"; the plan saves {100 * saving:.1f} %" if saving is not None else "")
                 if result.reference_motion is not None else result.comparison),  # with its energy, or neither
             "  active bounds: " + (", ".join(result.active) if result.active else "none")]
    if excess:
        lines.append("  between the knots the motion exceeds the " + ", the ".join(excess))
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))
