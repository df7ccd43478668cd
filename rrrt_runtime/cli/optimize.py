"""`rrrt optimize`: energy-optimal link lengths (thesis §3.5), by IPOPT, beside a grid search."""
import argparse
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..core import defaults
from ..core.errors import InputError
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
    warn_if_inaccurate,
)

if TYPE_CHECKING:
    from ..core.types import FloatArray
    from ..design.optimize import DesignProblem, GridPoint, OptimizationResult

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "energy-optimal design: link lengths that minimise the drives' energy"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "optimize", help=HELP,
        description="Minimise an energy metric of the drives along the trajectories over design parameters "
                    "(IPOPT, derivatives by CasADi through the whole model), subject to every sample being "
                    "reachable by every leg with a margin from the singular configurations. For one "
                    "parameter, a grid search over the same range is reported beside the optimum.")
    add_common_options(p, robot=True)
    add_trajectory_options(p, multiple=True)
    add_problem_options(p)
    p.add_argument("--grid-step", type=finite_float, default=None,
                   help="step of the grid search reported beside the optimum, m (default: 1/100 of the range)")
    p.add_argument("--time-budget", type=finite_float, default=defaults.OPTIMIZE_TIME_BUDGET,
                   help="seconds after which no further IPOPT start runs, and a running one stops "
                        f"(default {defaults.OPTIMIZE_TIME_BUDGET:g})")
    p.add_argument("--max-starts", type=int, default=defaults.OPTIMIZE_MAX_STARTS,
                   help=f"at most this many IPOPT starts (default {defaults.OPTIMIZE_MAX_STARTS})")
    p.add_argument("--compiled", action="store_true",
                   help="solve through the problem's compiled design kernel: the same optimum, several times "
                        "faster once compiled (seconds to tens of seconds, once per problem structure, cached); "
                        "energy metrics with per-sample constraints only")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the energy against the parameter as a PNG file (L3 on the thesis circle: its figure 3-11)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def add_problem_options(p: argparse.ArgumentParser) -> None:
    """The options of a design problem (problem_from_args): parameters, bounds, metric, region, margins
    and bounds; rrrt optimize and rrrt pareto share them."""
    from ..design.objectives import REGION_METRICS
    from ..design.optimize import PARAMETERS
    from ..model.energy import METRICS

    p.add_argument("--parameter", action="append", choices=tuple(PARAMETERS),
                   help="design parameter (default L3: all three legs; L3_1..L3_3 one leg each; a section dimension "
                        "SHAPE_DIMENSION_LINK, e.g. tube_outer_3, rod_diameter_1, rectangle_height_2, the same on "
                        "every leg); repeat for several")
    p.add_argument("--lower", action="append", type=finite_float,
                   help=f"lower bound, m (default {defaults.DESIGN_LOWER:g}; a gear ratio's {defaults.GEAR_RATIO_RANGE[0]:g}, "
                        f"a section dimension's {defaults.SECTION_RANGE[0]:g}); "
                        "one per --parameter, or one for all")
    p.add_argument("--upper", action="append", type=finite_float,
                   help=f"upper bound, m (default {defaults.DESIGN_UPPER:g}; a gear ratio's {defaults.GEAR_RATIO_RANGE[1]:g}, "
                        f"a section dimension's {defaults.SECTION_RANGE[1]:g}); "
                        "one per --parameter, or one for all")
    p.add_argument("--metric", choices=(*METRICS, *REGION_METRICS), default=defaults.METRIC,
                   help=f"energy metric (default {defaults.METRIC}: {METRICS[defaults.METRIC]}), or with --workspace "
                        + "; ".join(f"{name}: {what}" for name, what in REGION_METRICS.items())
                        + " (these need no trajectory; one given is kept reachable)")
    p.add_argument("--workspace", metavar="REGION",
                   help="a region the design must cover, cylinder:RADIUS:ZMIN:ZMAX (about the base axis) or "
                        "box:X0:X1:Y0:Y1:Z0:Z1, m: every sample reachable with the margins, within --max-condition "
                        "and clear of direct and constraint singularities")
    p.add_argument("--region-spacing", type=finite_float, metavar="M",
                   help=f"largest distance between neighbouring samples of the region, m (default {defaults.REGION_SPACING:g})")
    p.add_argument("--margin-cos", type=finite_float, default=defaults.MARGIN_COS_THETA2,
                   help=f"keep |cos theta2| <= 1 - margin on every sample (default {defaults.MARGIN_COS_THETA2:g})")
    p.add_argument("--margin-y", type=finite_float, default=defaults.MARGIN_Y,
                   help=f"keep |y_k| <= L3 - margin on every sample, m (default {defaults.MARGIN_Y:g})")
    p.add_argument("--ratings", action="store_true",
                   help="keep the motors within the drive's rated RMS torque, peak torque and maximum speed")
    p.add_argument("--margin-parallel", type=finite_float, default=defaults.MARGIN_PARALLEL,
                   help="keep |det| of the legs' unit force directions and Hooke axes >= margin on every sample, "
                        f"away from parallel singularities (default {defaults.MARGIN_PARALLEL:g})")
    p.add_argument("--max-torque", type=finite_float, help="bound on every drive torque, N·m")
    p.add_argument("--max-condition", type=finite_float,
                   help="bound on the Frobenius condition number of the Jacobian theta1dot = J pdot (on the "
                        "trajectories and the region)")
    p.add_argument("--min-safety-factor", type=finite_float, metavar="S",
                   help="keep the von Mises stress <= yield / S in every link at every sample (a robot with "
                        "[sections] and a yield strength; the loads of rrrt loads)")
    p.add_argument("--min-frequency", type=finite_float, metavar="HZ",
                   help="keep the platform's lowest natural frequency >= HZ, Hz, at every sample of the trajectories "
                        "and the region (rrrt modes: a robot with [stiffness]; lumped model); its derivative is "
                        "exact for rigid links, by central differences for links with [sections]")


def _unit(parameter: str) -> str:
    """The unit a design parameter is printed with (lengths in m; the gear ratio has none)."""
    return "" if parameter == "gear_ratio" else " m"


def _design(problem: "DesignProblem", x: ArrayLike) -> str:
    """A design's parameters with their units: 'L1 = 0.4 m, L3 = 0.8 m'."""
    return ", ".join(f"{name} = {v:.6g}{_unit(name)}" for name, v in zip(problem.parameters, np.asarray(x, float)))


def _bounds(values: list[float] | None, defaults_: Sequence[float], name: str) -> tuple[float, ...]:
    """One bound per parameter: as given (one for all, or one each), else each parameter's default."""
    n = len(defaults_)
    if not values:
        return tuple(defaults_)
    if len(values) == 1:
        return tuple(values * n)
    if len(values) != n:
        raise InputError(f"give one --{name} per --parameter ({n}), or one for all; got {len(values)}")
    return tuple(values)


def _default_range(name: str) -> tuple[float, float]:
    from ..design.optimize import SECTION_PARAMETERS

    # lengths in [0.5, 1.5] m by default, a gear ratio over the sizing's range
    if name == "gear_ratio":
        return defaults.GEAR_RATIO_RANGE
    return defaults.SECTION_RANGE if name in SECTION_PARAMETERS else (defaults.DESIGN_LOWER, defaults.DESIGN_UPPER)


def problem_from_args(args: argparse.Namespace, metric: "str | tuple[str, ...] | None" = None,
                      along: bool | None = None) -> "DesignProblem":
    """The DesignProblem of the options: of `metric` (default --metric; a tuple for several objectives),
    along the trajectories given or, if `along` (default: unless the metric is a region's), the default one."""
    from ..analysis.workspace import parse_region
    from ..design.objectives import REGION_METRICS, ConstraintPiece, MinFrequency, SafetyFactor
    from ..design.optimize import DesignProblem, Margins

    metric = args.metric if metric is None else metric
    parameters = tuple(args.parameter or defaults.DESIGN_PARAMETERS)
    lower, upper = zip(*(_default_range(name) for name in parameters))
    constraints: tuple[ConstraintPiece, ...] = () if args.min_safety_factor is None else (
        SafetyFactor(args.min_safety_factor),)
    if args.min_frequency is not None:
        constraints += (MinFrequency(args.min_frequency),)
    if isinstance(metric, str) and metric in REGION_METRICS and args.workspace is None:
        raise InputError(f"--metric {metric} is a property of a region: give one with --workspace")
    if args.region_spacing is not None and args.workspace is None:
        raise InputError("--region-spacing applies to the region of --workspace, which is not given")
    # A region's own metrics need no trajectory: only those given are kept.
    given = args.trajectory or args.trajectory_file or (metric not in REGION_METRICS if along is None else along)
    return DesignProblem(
        robot_from_args(args), tuple(trajectories_from_args(args)) if given else (), parameters,
        _bounds(args.lower, lower, "lower"), _bounds(args.upper, upper, "upper"),
        metric, Margins(args.margin_cos, args.margin_y, args.max_torque, args.max_condition,
                             args.margin_parallel, args.ratings),
        region=None if args.workspace is None else parse_region(args.workspace), region_spacing=defaults.REGION_SPACING if args.region_spacing is None else args.region_spacing,
        constraints=constraints)


def _grid_minima(grid: Sequence["GridPoint"]) -> list["GridPoint"]:
    """The grid's local minima among its feasible points (no feasible neighbour lower), best first:
    one start per valley (the thesis circle has two), not two neighbours of the same minimum."""
    def energy(i: int) -> float:
        return grid[i].energy if 0 <= i < len(grid) and grid[i].feasible else np.inf  # type: ignore[return-value]  # feasible: an energy

    minima = [g for i, g in enumerate(grid) if g.feasible and energy(i) <= min(energy(i - 1), energy(i + 1))]
    return sorted(minima, key=lambda g: g.energy)  # type: ignore[arg-type, return-value]  # feasible: an energy


def _warn_if_coarse(problem: "DesignProblem") -> None:
    """The dynamics command's warning for a sampling too coarse for the metric, at the robot's own
    design (where the model is defined there): an energy of 0 J from 2 samples is no optimum."""
    from ..design.optimize import Design
    from ..model.energy import UNITS, energies, integration_errors

    if problem.metric not in UNITS or not problem.trajectories:
        return
    d = Design(problem, np.asarray(problem.start, dtype=float))
    start = 0
    for traj in problem.trajectories:
        part = slice(start, start + len(traj.t))
        start = part.stop
        tau, power = d.drives["tau"][:, part].T, d.drives["power"][:, part].T
        drive = None if d.drive is None else (d.drive, d.drives["electrical_power"][:, part].T)
        if np.isfinite(tau).all() and np.isfinite(power).all():
            warn_if_inaccurate(traj, energies(traj.t, tau, power, drive), integration_errors(traj.t, tau, power, drive),
                               [problem.metric])


def run(args: argparse.Namespace) -> Result:
    from ..design.objectives import REGION_METRICS
    from ..design.optimize import grid_search, optimize
    from ..model.energy import UNITS
    from ..present.plots import ENERGY_FIGURE, energy_figure_name, figure_paths
    from ..present.thesis import thesis_examples

    problem = problem_from_args(args)
    assert isinstance(problem.metric, str)  # --metric names one
    # Checked here too so that a bad budget fails before the grid search, in the options' words.
    if not args.time_budget > 0:
        raise InputError(f"--time-budget must be > 0 s, got {args.time_budget:g}")
    if not args.max_starts >= 1:
        raise InputError(f"--max-starts must be at least 1, got {args.max_starts}")
    if args.compiled:
        from ..design.design_kernel import check

        check(problem)
    _warn_if_coarse(problem)
    single = len(problem.parameters) == 1
    if args.plot is not None and not single:
        raise InputError("--plot draws energy against one parameter; give a single --parameter")
    if args.plot is not None and problem.metric not in UNITS:
        raise InputError(f"--plot draws an energy against the parameter; --metric {problem.metric} is none")
    values = _grid_values(problem, args.grid_step) if single else None
    step = None if values is None else (args.grid_step or values[1] - values[0])
    figure_name = energy_figure_name(problem.trajectories, problem.parameters[0])
    figure = None if args.plot is None else figure_paths(args.plot, [figure_name], args.force)[figure_name]

    grid, grid_seconds, starts = [], None, None
    if values is not None:  # a single parameter
        # The grid comes first: its best feasible point also starts IPOPT (a global start in 1-D).
        begin = time.perf_counter()
        grid = grid_search(problem, values)
        grid_seconds = time.perf_counter() - begin
        starts = [[g.value] for g in _grid_minima(grid)[:2]] or None
    result = optimize(problem, starts=starts, time_budget=args.time_budget,
                      max_starts=args.max_starts, compiled=args.compiled)
    written = []
    if figure is not None:
        from ..present.plots import energy_figure

        claim = thesis_examples()["optimisation"]["L3"] if figure_name == ENERGY_FIGURE else None
        written.append(energy_figure(grid, (result.x[0], result.energy), problem.parameters[0], problem.metric,
                                     UNITS[problem.metric], figure, claim))
    unit = UNITS.get(problem.metric, REGION_UNITS.get(problem.metric))
    feasible = [g for g in grid if g.feasible]
    best = min(feasible, key=lambda g: np.inf if g.energy is None else g.energy) if feasible else None  # feasible: an energy
    data = {
        "robot": robot_json(args, problem.robot),
        "trajectories": [t.name for t in problem.trajectories],
        "parameter": problem.parameters[0] if single else list(problem.parameters),
        "optimum": float(result.x[0]) if single else result.x.tolist(),
        "energy": result.energy,
        "energy_unit": unit,
        "objective": result.objective,
        "metric": problem.metric,
        "per_trajectory": evaluate_per_trajectory(problem, result.x),
        "active_constraints": list(result.active),
        "start": {"value": problem.start.tolist(), "energy": result.start.energy,
                  "feasible": result.start.feasible},
        "saved": result.saved,
        "grid": [{"value": g.value, "energy": g.energy, "feasible": g.feasible} for g in grid],
        "grid_seconds": grid_seconds,
        "iterations": result.iterations,
        "seconds": result.seconds,
        "status": result.status,
        "note": result.note,
        "notes": list(problem.notes),
        "starts": [{"start": o.x0.tolist(), "end": o.x.tolist(), "status": o.status, "converged": o.accepted,
                    "iterations": o.iterations, "seconds": o.seconds, "energy": o.energy} for o in result.starts],
        "unexplored": [np.asarray(x).tolist() for x in result.unexplored],
        "files": [str(p) for p in written],
    }
    region_lines: list[str] = []
    if problem.region is not None:
        data["value"], data["region"], region_lines = _region_report(problem, result, args)
    strength = _strength(problem, result.x) if args.min_safety_factor is not None else None
    if strength is not None:
        data["strength"] = strength
    frequency = _lowest_frequency(problem, result.x) if args.min_frequency is not None else None
    data["lowest_frequency"] = frequency
    names = ", ".join(problem.parameters)
    quantity = {"gci": "−GCI", "size": "L1 + L2 + L3"}.get(problem.metric, "energy")  # what the metric measures
    shown = unit or "(unit-free)"
    lines = [f"Energy-optimal {names} of robot {problem.robot.name} along "
             f"{', '.join(repr(t.name) for t in problem.trajectories)}, metric '{problem.metric}'", ""]
    if problem.metric in REGION_METRICS:
        lines = [f"{names} of robot {problem.robot.name} for {problem.region.describe()}, metric '{problem.metric}' "  # type: ignore[union-attr]  # a region's metric: a region
                 f"({REGION_METRICS[problem.metric]}; minimised: {quantity})"
                 + (f", trajectories {', '.join(repr(t.name) for t in problem.trajectories)} kept reachable"
                    if problem.trajectories else ""), ""]
    for name, lo, hi, x in zip(problem.parameters, problem.lower, problem.upper, result.x):
        lines.append(f"  {name:5s} = {x:.6f}{_unit(name)}   (range [{lo:g}, {hi:g}]{_unit(name)})")
    if result.from_scan:
        lines += [f"  {quantity} = {result.energy:.6f} {shown} (exact; {result.seconds:.2f} s)",
                  f"  this is the best scanned design, not an IPOPT optimum: {result.note}"]
    else:
        lines += [f"  {quantity} = {result.energy:.6f} {shown} (NLP objective {result.objective:.6f} {shown}; "
                  f"{result.iterations} IPOPT iterations, {result.status}; {result.seconds:.2f} s)"]
    if result.start.feasible and problem.metric in REGION_METRICS:
        lines.append(f"  starting design {_design(problem, problem.start)}: {result.start.energy:.6f} {shown}")
    elif result.start.feasible and result.saved is not None:  # feasible: an energy saved
        lines.append(f"  starting design {_design(problem, problem.start)}: {result.start.energy:.6f} {shown}; "
                     f"saved {result.saved:.6f} {shown} ({100 * result.saved / result.start.energy:.1f} %)"
                     if result.start.energy else f"  starting design: {result.start.energy:.6g} {shown}")
    else:
        lines.append(f"  starting design {_design(problem, problem.start)} is infeasible")
    if strength is not None:
        lines.append(f"  least safety factor {strength['min_safety_factor']:.6g} (at least {args.min_safety_factor:g}), "
                     f"leg {strength['leg']} link {strength['link']}; link masses "
                     + ", ".join(f"{m:.4g}" for m in strength["link_masses"]) + " kg")
    if frequency is not None:
        from ..analysis.vibration import LUMPED_NOTE

        lines.append(f"  lowest natural frequency {frequency:.6g} Hz (at least {args.min_frequency:g} Hz) over the "
                     f"samples; {LUMPED_NOTE}")
    lines.append("  active constraints: " + ("; ".join(result.active) if result.active else "none (interior optimum)"))
    lines += ["", f"IPOPT starts ({len(result.starts)} run, {len(result.unexplored)} left unexplored by the budget):"]
    for i, o in enumerate(result.starts, 1):
        end = "infeasible" if o.energy is None else f"{o.energy:.6f} {shown}"
        lines.append(f"  {i}. {_design(problem, o.x0)} -> {_design(problem, o.x)}: {o.status}, "
                     f"{o.iterations} iterations, {o.seconds:.2f} s, {end}")
    if result.unexplored:
        listed = result.unexplored[:SHOWN_UNEXPLORED]
        more = len(result.unexplored) - len(listed)
        lines.append("  unexplored: " + "; ".join(_design(problem, x) for x in listed)
                     + (f" and {more} more (all in the JSON output)" if more else ""))
    if single:
        u = _unit(problem.parameters[0])
        lines += ["", f"Grid search, step {step:g}{u} ({len(grid)} values, {grid_seconds:.2f} s): "
                  + (f"best {best.value:.6f}{u} with {best.energy:.6f} {shown}; "
                     f"{len(grid) - len(feasible)} infeasible values" if best else "no feasible value")]
        if problem.parameters[0] == "L3" and problem.metric not in REGION_METRICS:
            lines.append(f"The thesis claims L3 = {thesis_examples()['optimisation']['L3']} m, from a program with placeholder torques (spec §7).")
    lines += region_lines
    lines += [f"  note: {note}" for note in problem.notes]
    if problem.metric == "net":
        lines += ["", "Note: the net work over a closed cycle is zero for every design (no friction), so this "
                  "metric cannot rank designs on closed trajectories; its optimum is round-off."]
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


#: Unexplored starts listed in the text output; the JSON lists every one.
SHOWN_UNEXPLORED = 5
#: A grid search evaluates the whole trajectory per value: beyond this it is the wrong tool.
MAX_GRID_POINTS = 100_001


def _grid_values(problem: "DesignProblem", step: float | None) -> "FloatArray":
    lo, hi = problem.lower[0], problem.upper[0]
    if step is None:
        return np.linspace(lo, hi, defaults.GRID_POINTS)
    if not 0 < step <= hi - lo:
        raise InputError(f"--grid-step must be > 0 and at most the range {hi - lo:g}, got {step:g}")
    # the step as given, from the lower bound; the upper bound closes the grid where the step does
    # not divide the range (a step within 1e-9 of dividing it counts as dividing it)
    k = int(np.floor((hi - lo) / step * (1 + 1e-9)))
    n = k + 1 + (lo + k * step < hi * (1 - 1e-12))
    if n > MAX_GRID_POINTS:
        raise InputError(f"--grid-step {step:g} over [{lo:g}, {hi:g}] needs {n} grid values; at most "
                         f"{MAX_GRID_POINTS} are allowed (IPOPT finds the optimum itself)")
    return np.unique(np.minimum(np.r_[lo + step * np.arange(k + 1), hi], hi))


#: Units of the region metrics' values (GCI is unit-free).
REGION_UNITS = {"gci": "", "size": "m"}


def _region_report(problem: "DesignProblem", result: "OptimizationResult", args: argparse.Namespace
                   ) -> tuple[float | None, dict[str, Any], list[str]]:
    """(the region metric's value or None, the JSON `region` entry, text lines) at the optimum; for an
    energy metric, also the optimum without the region and what covering the region costs."""
    from ..design.objectives import REGION_METRICS
    from ..design.optimize import region_outcome
    from ..model.energy import UNITS
    from ..present.text import fmt_g

    coverage = problem.region_coverage
    assert isinstance(problem.metric, str) and coverage is not None  # one --metric; run reports a region
    if problem.metric not in REGION_METRICS:
        note("optimize: the same problem without the region")
    outcome = region_outcome(problem, result, time_budget=args.time_budget, max_starts=args.max_starts)
    dexterity, size, free, cost = outcome.dexterity, outcome.size, outcome.without, outcome.cost
    value = {"gci": dexterity["gci_frobenius"], "size": size}.get(problem.metric)
    entry: dict[str, Any] = {"kind": type(problem.region).__name__.lower(), "description": coverage.region.describe(),
             "spacing": problem.region_spacing, "samples": len(coverage.points), **dexterity, "size": size,
             "parts": outcome.parts, "without_region": None, "energy_cost": None, "energy_cost_relative": None}
    lines = ["", f"Region: {coverage.region.describe()}, {len(coverage.points)} samples (spacing {problem.region_spacing:g} m)",
             f"  at the optimum: GCI {_plus_minus(dexterity, 'gci')} (mean 1/κ, 2-norm), "
             f"{_plus_minus(dexterity, 'gci_frobenius')} (mean 3/κ_F; ± the change at half the spacing); largest κ {fmt_g(dexterity['max_condition'], 6)}, κ_F {dexterity['max_condition_frobenius']:.6g}; "
             f"L1 + L2 + L3 = {size:.6f} m"]
    for part in outcome.parts:
        active = [f"{label} ({c['active']} sample(s), the worst at {np.round(c['worst_point'], 4).tolist()})"
                  for label, c in part["constraints"].items() if c["active"]]
        lines.append(f"  {part['part']} ({part['samples']} samples): active " + ("; ".join(active) if active else "none"))
    if free is not None:
        assert cost is not None  # it comes with the optimum without the region
        entry.update(without_region={"optimum": free.x.tolist(), "energy": free.energy, "status": free.status,
                                     "active_constraints": list(free.active)},
                     energy_cost=cost, energy_cost_relative=cost / free.energy if free.energy else None)
        unit = UNITS[problem.metric]
        lines.append(f"  without the region: {_design(problem, free.x)}, {free.energy:.6f} {unit} "
                     f"({free.status}); covering the region costs {cost:.6f} {unit}"
                     + (f" ({100 * cost / free.energy:.1f} %)" if free.energy else ""))
    return value, entry, lines


def _plus_minus(values: Mapping[str, float | None], name: str) -> str:
    """`name`'s value ± its `name_error`, for the text ('-' where it is not defined for these wrists)."""
    from ..present.text import fmt_g

    value, error = values[name], values[f"{name}_error"]
    return fmt_g(value, 6) if value is None else f"{fmt_g(value, 6)} ± {fmt_g(error, 2)}"


def _strength(problem: "DesignProblem", x: "FloatArray") -> dict[str, Any]:
    """The link loads of the optimum, by rrrt loads's computation: the least safety factor over the
    trajectories, where, and the links' masses."""
    from ..analysis.structure import link_loads

    robot = problem.robot_at(x)
    worst = min((link_loads(robot, t) for t in problem.trajectories), key=lambda loads: loads.min_safety_factor)
    return {"min_safety_factor": worst.min_safety_factor, "leg": worst.critical.leg, "link": worst.critical.link,
            "link_masses": list(robot.require_inertial().masses)}


def _lowest_frequency(problem: "DesignProblem", x: ArrayLike) -> float:
    """The least natural frequency, Hz, of design x over the samples MinFrequency keeps (rrrt modes's)."""
    from ..analysis.vibration import lowest_frequency
    from ..design.objectives import frequency_points

    return lowest_frequency(problem.robot_at(x), frequency_points(problem), problem.branch[0], problem.branch[1])


def evaluate_per_trajectory(problem: "DesignProblem", x: ArrayLike) -> dict[str, dict[str, float]]:
    from ..design.optimize import evaluate

    return evaluate(problem, x).per_trajectory
