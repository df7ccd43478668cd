"""`rrrt pareto`: the trade-off between 2 to 4 design objectives, explored by pymoo and polished by IPOPT."""
import argparse
import dataclasses
from typing import Any

import numpy as np

from ..core.errors import InputError
from .common import (
    Result,
    Subparsers,
    add_common_options,
    add_trajectory_options,
    file_name,
    robot_json,
    robot_source,
)
from .optimize import add_problem_options, problem_from_args
from .distribution import add_distribution_options, evaluator_from_args

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "Pareto fronts: the trade-off between 2 to 4 design objectives (NSGA-II/III, polished by IPOPT)"


def add_parser(subparsers: Subparsers) -> None:
    from ..design.objectives import OBJECTIVES
    from ..design.pareto import DEFAULT_GENERATIONS, DEFAULT_POPULATION, ENERGY

    p = subparsers.add_parser(
        "pareto", help=HELP,
        description="The Pareto front of 2 to 4 objectives over the design parameters, under every constraint "
                    "of rrrt optimize: NSGA-II (2 objectives) or NSGA-III (3-4) explores the box, then IPOPT "
                    "polishes each front point (an epsilon-constraint solve: the first objective minimised with "
                    "the others at most their values there, exact derivatives). Objectives are minimised; gci "
                    "is reported as -GCI. With --catalogue the motor and the gearbox (the same on every leg) "
                    "are two discrete variables beside the parameters: the chosen parts' ratings are "
                    "constraints, cost an objective. SI units.")
    add_common_options(p, robot=True)
    add_trajectory_options(p, multiple=True)
    p.add_argument("--objective", action="append", choices=(ENERGY, *OBJECTIVES), required=True,
                   help="an objective (repeat, 2 to 4): energy (the --metric), an energy metric by name, size "
                        "(L1 + L2 + L3, m), gci (with --workspace), mass (moving mass, kg), peak_torque (motor "
                        "side, N·m, a robot with a [drive] or --catalogue), frequency (the lowest natural "
                        "frequency, maximised: reported negated, Hz), cost (the drives' catalogue price, "
                        "with --catalogue)")
    add_problem_options(p)
    p.add_argument("--catalogue", metavar="FILE", type=file_name,
                   help="a TOML catalogue of [[motor]] and [[gearbox]] entries (docs/catalogue.md): choose the "
                        "drive from it, the parts' ratings (motor RMS and peak torque, speed; gearbox output "
                        "torque) kept as constraints (--ratings is then implied); no gear_ratio parameter")
    p.add_argument("--population", type=int, default=DEFAULT_POPULATION,
                   help=f"designs per generation (default {DEFAULT_POPULATION})")
    p.add_argument("--generations", type=int, default=DEFAULT_GENERATIONS,
                   help=f"generations (default {DEFAULT_GENERATIONS})")
    p.add_argument("--seed", type=int, default=0, help="seed of the genetic search: the same seed, the same front "
                                                       "(default 0)")
    p.add_argument("--checkpoint", metavar="FILE", type=file_name,
                   help="write the search's state to FILE after each generation (atomically)")
    p.add_argument("--resume", metavar="FILE", type=file_name,
                   help="go on from a checkpoint of the same run (the same options)")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the front, the designs' parallel coordinates and the hypervolume history as PNG files")
    p.add_argument("--export-design", nargs=2, metavar=("K", "FILE.toml"),
                   help="write front point K (1 = the first of the front, by the first objective) as a robot "
                        "file (with --catalogue, its [drive] that of the point's motor and gearbox)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    add_distribution_options(p)
    p.set_defaults(handler=run)


def _export_target(args: argparse.Namespace) -> tuple[int, Any] | None:
    """(K, the checked path) of --export-design, None without it."""
    from ..core.files import check_output

    if args.export_design is None:
        return None
    k, path = args.export_design
    if not k.isdigit() or int(k) < 1:
        raise InputError(f"--export-design K must be a whole number >= 1 (a front point), got {k!r}")
    return int(k), check_output(path, args.force)


def run(args: argparse.Namespace) -> Result:
    from ..design.objectives import OBJECTIVES
    from ..design.pareto import ENERGY, objective_names, pareto
    from ..model.catalogue import load_catalogue
    from ..model.energy import DEFAULT_METRIC
    from ..present.pareto_plots import FIGURES, pareto_figures
    from ..present.plots import figure_paths

    named = [name for name in args.objective if name != ENERGY]
    # A catalogue's ratings are kept along the trajectories.
    along = (bool(args.trajectory or args.trajectory_file) or ENERGY in args.objective or args.catalogue is not None
             or any(OBJECTIVES[name].needs_drives for name in named))
    if "gci" in args.objective and args.workspace is None:
        raise InputError("--objective gci is a property of a region: give one with --workspace")
    if "cost" in args.objective and args.catalogue is None:
        raise InputError("--objective cost is the catalogue price of the drives: give --catalogue FILE")
    if args.catalogue is not None and "gear_ratio" in (args.parameter or ()):
        raise InputError("a --catalogue gearbox fixes the gear ratio: drop --parameter gear_ratio")
    names = objective_names(args.metric, args.objective)
    catalogue = None if args.catalogue is None else load_catalogue(args.catalogue)
    if catalogue is None:
        problem = problem_from_args(args, metric=names, along=along)  # refuses what the objectives need and lack
    else:
        # The catalogue gives the drive and its ratings; rrrt.pareto checks the objectives on its pairs'
        # problems (the mechanical energy, which any robot along a trajectory serves, in the meantime).
        problem = problem_from_args(argparse.Namespace(**{**vars(args), "ratings": False}), metric=DEFAULT_METRIC,
                                    along=along)
    export = _export_target(args)
    figures = None if args.plot is None else figure_paths(args.plot, FIGURES, args.force)
    evaluator = evaluator_from_args(args)  # an unreachable scheduler is refused here, before any work
    try:
        result = pareto(problem, names, population=args.population, generations=args.generations, seed=args.seed,
                        evaluator=evaluator, checkpoint=args.checkpoint, resume=args.resume, overwrite=args.force,
                        catalogue=catalogue)
    finally:
        evaluator.close()
    front = result.front
    written = []
    if export is not None:
        k, path = export
        if k > len(front):
            raise InputError(f"--export-design {k}: the front has {len(front)} point(s)")
        written.append(_export(args, result, front[k - 1], path))
    if figures is not None:
        written += pareto_figures(result, figures)
    data = {"robot": robot_json(args, problem.robot), **result.data(), "catalogue": args.catalogue,
            "files": [str(p) for p in written]}
    units = data["units"]
    shown = [f"{name} ({units[name]})" for name in names]
    parts = [] if catalogue is None else ["motor", "gearbox"]
    lines = [f"Pareto front of {', '.join(names)} over {', '.join(problem.parameters)} of robot {problem.robot.name}"
             + (f" along {', '.join(repr(t.name) for t in problem.trajectories)}" if problem.trajectories else "")
             + (f", covering {problem.region_coverage.region.describe()}" if problem.region_coverage is not None else ""),
             f"  {result.algorithm}, population {result.population}, {result.generations} generations, seed "
             f"{result.seed}: {result.evaluations} designs evaluated in {result.seconds:.1f} s",
             f"  hypervolume {result.hypervolume[-1]:.6g} after the last generation, {result.polished_hypervolume:.6g} "
             "polished (reference point: the first feasible generation's nadir + 10 % of its range)"
             if result.hypervolume else "  no generation ran", "",
             "  " + "  ".join(f"{n:>12s}" for n in (*problem.parameters, *parts)) + "  "
             + "  ".join(f"{s:>16s}" for s in shown) + "  polished"]
    for p in front:
        lines.append("  " + "  ".join([f"{v:12.6f}" for v in p.x] + [f"{v:>12s}" for v in result.parts(p).values()])
                     + "  " + "  ".join(f"{v:16.6g}" for v in p.objectives)
                     + ("  yes" if p.polished else f"  no: {p.reason}"))
    if not front:
        lines.append("  no feasible design found")
    lines.append("  (design parameters in m, a gear ratio unit-free; objectives minimised"
                 + (", gci as −GCI)" if "gci" in names else ")"))
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


def _export(args: argparse.Namespace, result: Any, point: Any, path: Any) -> Any:
    """Write front point `point` of `result` as a robot file at `path` (checked); its path."""
    from ..core.files import atomic_write
    from ..design.catalogue import catalogue_robot
    from ..export.robot_file import design_robot_file

    problem, source = result.problem, robot_source(args)
    robot = problem.robot_at(np.asarray(point.x))
    values = ", ".join(f"{n} = {v:.6g}" for n, v in zip(result.objectives, point.objectives))
    design = ", ".join([f"{n} = {v:.9g}" for n, v in zip(problem.parameters, point.x)]
                       + [f"{kind} {name!r}" for kind, name in result.parts(point).items()])
    if result.catalogue is not None:
        robot = catalogue_robot(robot, result.catalogue, point.motor, point.gearbox)
        drive = dataclasses.asdict(result.catalogue.drive(point.motor, point.gearbox, problem.robot.drive))
        # The parts' drive (spec §9's keys) replaces the file's [drive] whole.
        source = {**source, "drive": {k: v for k, v in drive.items() if v is not None}}
        design += f" (from {result.catalogue.origin})"
    header = (f"A design of rrrt pareto from robot {problem.robot.name}: {design}.\n"
              f"Its objectives (minimised): {values}.")
    with atomic_write(path) as fh:
        fh.write(design_robot_file(source, robot, header))
    return path

