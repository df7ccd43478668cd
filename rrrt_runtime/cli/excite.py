"""`rrrt excite`: an excitation trajectory for dynamic identification, the periodic Fourier path
whose stacked base regressor is best conditioned within the workspace and the drives' limits."""
import argparse
from typing import Any

from ..core import defaults
from ..core.errors import InputError
from ..present.text import fmt_g, table
from .common import Result, Subparsers, add_common_options, file_name, finite_float, refuse_overwrite, robot_from_args, robot_json

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "excitation trajectory for dynamic identification: a Fourier path that conditions the base regressor best"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "excite", help=HELP,
        description="A periodic platform path for identifying the dynamic parameters (docs/excitation.md): "
                    "a finite Fourier series per axis (period --period, --harmonics), whose coefficients IPOPT "
                    "chooses (CasADi, exact first derivatives) to minimise the condition number of the base "
                    "regressor stacked over --samples samples of one period, columns scaled to unit norm. Every "
                    "sample stays in W+ with the design margins and clear of singularities, and within the "
                    "drives' limits: a robot's drive ratings (motor side), or --max-torque / --max-speed. The "
                    "path starts and ends at rest unless --no-rest. Several starts from random feasible paths "
                    "(--starts, --seed). SI units.")
    add_common_options(p, robot=True)
    p.add_argument("--period", type=finite_float, default=defaults.EXCITATION_PERIOD,
                   help=f"the period T, s (default {defaults.EXCITATION_PERIOD:g})")
    p.add_argument("--harmonics", type=int, default=defaults.EXCITATION_HARMONICS,
                   help=f"harmonics N per axis (default {defaults.EXCITATION_HARMONICS})")
    p.add_argument("--samples", type=int, default=defaults.EXCITATION_SAMPLES,
                   help=f"samples over one period, both ends included (default {defaults.EXCITATION_SAMPLES})")
    p.add_argument("--starts", type=int, default=defaults.EXCITATION_STARTS,
                   help=f"IPOPT starts from random feasible paths (default {defaults.EXCITATION_STARTS})")
    p.add_argument("--seed", type=int, default=0, help="the random starts' seed (default 0)")
    p.add_argument("--max-torque", type=finite_float,
                   help="limit on every drive torque, N·m (motor side for a robot with a [drive], replacing its "
                        "peak_torque; joint side without one: no limit unless given)")
    p.add_argument("--max-speed", type=finite_float,
                   help="limit on every drive speed, rad/s (motor side with a [drive], replacing its max_speed)")
    p.add_argument("--no-rest", action="store_true", help="do not start and end at rest (free ṗ(0), p̈(0))")
    p.add_argument("--max-iter", type=int, default=defaults.EXCITATION_MAX_ITER,
                   help=f"IPOPT iterations per start (default {defaults.EXCITATION_MAX_ITER})")
    p.add_argument("--time-budget", type=finite_float, default=defaults.EXCITATION_TIME_BUDGET,
                   help=f"seconds for all the IPOPT starts together; each stops at its share and its best feasible "
                        f"iterate counts (default {defaults.EXCITATION_TIME_BUDGET:g})")
    p.add_argument("--exact-hessian", action="store_true",
                   help="IPOPT with the exact Hessian (converges to KKT points; about five times slower per iteration)")
    p.add_argument("--output", metavar="FILE.csv", type=file_name,
                   help="write the trajectory's samples (one period, both ends) as a trajectory file, which "
                        "--trajectory-file of rrrt dynamics, simulate and optimize reads")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the path, the torques with their limits and the condition number per start as PNG files")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..core.files import refuse_inputs
    from ..identify.excitation import RESTORATION_STOP, excitation
    from ..model.trajectory import to_csv
    from ..present.excitation_plots import EXCITATION_FIGURES, excitation_figures
    from ..present.plots import figure_paths

    # IPOPT's statuses that need words here
    statuses = {"User_Requested_Stop": "stopped at its share of the time budget",
                RESTORATION_STOP: "stopped where it would enter its restoration phase"}
    robot = robot_from_args(args)
    output = None
    if args.output is not None:
        refuse_inputs(args.output, [args.robot], "--output")
        if args.plot is not None and args.output.resolve() in [(args.plot / n).resolve() for n in EXCITATION_FIGURES]:
            raise InputError(f"--output {args.output} is also the name of a figure of --plot; choose another file")
        output = refuse_overwrite(args.output, args.force)
    figures = None if args.plot is None else figure_paths(args.plot, EXCITATION_FIGURES, args.force)
    result = excitation(robot, args.period, args.harmonics, args.samples, args.starts, args.seed, args.max_torque,
                        args.max_speed, not args.no_rest, args.max_iter, args.exact_hessian,
                        args.time_budget)
    written = []
    if output is not None:
        written.append(to_csv(result.trajectory, output, overwrite=True))  # checked above, before the work
    if figures is not None:
        written += excitation_figures(result, robot.name, figures)
    motion, tr = result.motion, result.trajectory
    data: dict[str, Any] = {
        "robot": robot_json(args, robot), "period": motion.period, "harmonics": motion.harmonics,
        "samples": len(tr.t), "rest": not args.no_rest, "condition": result.condition,
        "start_condition": result.start_condition, "bound": result.bound,
        "starts": [{"start_condition": r.start_condition, "condition": r.condition, "status": r.status,
                    "iterations": r.iterations} for r in result.starts],
        "status": result.status, "iterations": result.iterations, "seconds": result.seconds, "kkt": result.kkt,
        "limits": result.limits, "side": result.side, "peaks": result.peaks,
        "base_parameters": list(result.base.base_names),
        "coefficients": {"p0": motion.p0, "a": motion.a, "b": motion.b},
        "trajectory": {"t": tr.t, "p": tr.p, "pd": tr.pd, "pdd": tr.pdd}, "files": [str(p) for p in written]}
    unit = {"torque": "N·m", "speed": "rad/s", "rms_torque": "N·m"}
    rows = [[name.replace("_", " "), fmt_g(result.peaks[name], 5), fmt_g(result.limits[name], 5) if name in
             result.limits else "none", unit[name]] for name in ("torque", "speed", "rms_torque")]
    lines = [f"Excitation trajectory of robot {robot.name}: {motion.harmonics} harmonics per axis, period "
             f"{motion.period:g} s, {len(tr.t)} samples, {'from rest to rest' if not args.no_rest else 'free ends'}",
             "",
             f"  condition number of the scaled base regressor ({result.base.count} columns): {result.condition:.6g} "
             f"(its random feasible start: {result.start_condition:.6g}; the smooth bound minimised: "
             f"{result.bound:.6g})",
             f"  IPOPT: {statuses.get(result.status, result.status)}, {result.iterations} iterations; {len(result.starts)} starts, "
             f"{result.seconds:.1f} s" + ("" if result.kkt is not None else
                                         "; the result is the best feasible iterate, not IPOPT's end point"),
             "  per start (random start -> reached): " + ", ".join(
                 f"{r.start_condition:.4g} -> {'none feasible' if r.condition is None else f'{r.condition:.4g}'}"
                 for r in result.starts), "",
             table([f"peak ({result.side} side)", "value", "limit", "unit"], rows, align="lrrl")]
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))
