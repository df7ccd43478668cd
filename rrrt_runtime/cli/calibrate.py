"""`rrrt calibrate`: the per-leg geometry identified from measured platform positions, or the
measurement poses that identify it best (--plan)."""
import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core import defaults
from ..core.errors import InputError
from ..present.text import fmt_g, fmt_input, table
from .common import (
    Result,
    Subparsers,
    add_common_options,
    check_outputs,
    file_name,
    finite_float,
    refuse_overwrite,
    robot_from_args,
    robot_json,
    robot_source,
    unit_of,
)

if TYPE_CHECKING:
    from ..identify.calibration import Calibration, PosePlan
    from ..model.robot import Robot

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "kinematic calibration: the per-leg geometry from measured positions, or the poses to measure (--plan)"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate", help=HELP,
        description="Kinematic calibration (spec §11, §13): identify the per-leg geometry (L1_k, L2_k, L3_k, R_k, "
                    "r_k, phi_k, theta1_offset_k) from platform positions measured at commanded actuated angles, by "
                    "Levenberg-Marquardt with the model's exact Jacobian; report which combinations the "
                    "measurements cannot identify (the SVD of the column-scaled Jacobian) and how they are fixed, "
                    "the standard errors, and the residuals before and after. With --plan N, choose N measurement "
                    "poses in the workspace that maximise the observability index O1 (D-optimal; greedy, then "
                    "Fedorov's exchange). Lengths in the robot's unit (m for an SI robot), angles in rad.")
    add_common_options(p, robot=True)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--measurements", metavar="FILE.csv", type=file_name,
                      help="a CSV with the columns theta1_1, theta1_2, theta1_3 (commanded, rad) and x, y, z "
                           "(measured, the robot's length unit), one row per measurement")
    what.add_argument("--plan", metavar="N", type=int, help="choose N measurement poses instead")
    p.add_argument("--sigma", nargs=3, type=finite_float, metavar=("SX", "SY", "SZ"),
                   help="the measurements' standard deviation per axis, the robot's length unit (default "
                        f"{defaults.CALIBRATION_SIGMA:g} on every axis: 10 µm, a laser tracker's, for an SI robot)")
    p.add_argument("--parameter", action="append", metavar="NAME",
                   help="a parameter to identify, e.g. L1_2, or L1 for every leg's (repeat; default: all 21)")
    p.add_argument("--output", metavar="FILE.toml", type=file_name,
                   help="write the calibrated robot (per-leg [geometry]) as a robot file")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="with --measurements: write the residuals before and after against the measured poses, "
                        "and the identified parameters against the nominal with ±2 standard errors, as PNG files "
                        "(calibration_residuals.png, calibration_parameters.png)")
    p.add_argument("--csv", metavar="FILE.csv", type=file_name,
                   help="with --plan: write the poses and their commanded angles (the measurement file's columns)")
    p.add_argument("--grid", type=int,
                   help=f"with --plan: candidate grid points along the longest side of the box around the workspace "
                        f"(default {defaults.CALIBRATION_GRID})")
    p.add_argument("--max-condition", type=finite_float,
                   help=f"with --plan: the largest condition number κ of a candidate pose (default "
                        f"{defaults.CALIBRATION_MAX_CONDITION:g})")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..identify.calibration import check_parameters, check_sigma

    planning = args.plan is not None
    wrong = ([o for o, v in (("--output", args.output), ("--plot", args.plot)) if v is not None] if planning else
             [o for o, v in (("--csv", args.csv), ("--grid", args.grid), ("--max-condition", args.max_condition))
              if v is not None])
    if wrong:
        raise InputError(f"{' and '.join(wrong)} applies to " + (
            "--measurements (a calibration), not to --plan" if planning else "--plan, not to --measurements"))
    names, sigma = check_parameters(args.parameter), check_sigma(args.sigma)
    robot = robot_from_args(args)
    unit = unit_of(args, robot)
    if planning:
        return _plan(args, robot, names, sigma, unit)
    return _calibrate(args, robot, names, sigma, unit)


def _checked_output(args: argparse.Namespace, path: Path | None) -> Path | None:
    """An output file, checked before any work: not a file being read, not existing unless --force."""
    from ..core.files import refuse_inputs

    if path is None:
        return None
    refuse_inputs(path, [args.robot, args.measurements], "--output" if path is args.output else "--csv")
    return refuse_overwrite(path, args.force)


def _calibrate(args: argparse.Namespace, robot: "Robot", names: tuple[str, ...], sigma: np.ndarray,
               unit: str) -> Result:
    from ..core.files import atomic_write
    from ..export.robot_file import design_robot_file
    from ..identify.calibration import calibrate, read_measurements
    from ..present.calibration_plots import FIGURES, calibration_figures

    output = _checked_output(args, args.output)
    _, figures, _ = check_outputs(args, FIGURES)
    if output is not None and figures is not None and output.resolve() in {f.resolve() for f in figures.values()}:
        raise InputError(f"--output {output} is also the name of a --plot figure; choose another file")
    theta1, p = read_measurements(args.measurements)
    result = calibrate(robot, theta1, p, sigma, names)
    data = {"robot": robot_json(args, robot), "unit": unit, **_calibration_json(result)}
    lines = _calibration_text(robot, result, args.measurements, unit)
    written = []
    if output is not None:
        calibrated = result.robot(robot)
        header = (f"Calibrated by rrrt calibrate from robot {robot.name} and {len(p)} measurements in "
                  f"{args.measurements}: {len(result.parameters)} parameters identified; position error RMS "
                  f"{result.rms(False):.6g} before, {result.rms():.6g} after ({unit}).")
        with atomic_write(output) as fh:
            fh.write(design_robot_file(robot_source(args), calibrated, header))
        written.append(output)
    if figures is not None:
        written += calibration_figures(result, figures, unit)
    if written:
        data["files"] = [str(path) for path in written]
        lines += ["", "Files written:", *(f"  {path}" for path in written)]
    return Result(data, "\n".join(lines))


def _differences(result: "Calibration") -> dict[str, tuple[float, float]]:
    """{'r_k - R_k': (value, standard error)} of Calibration.differences."""
    return {name: result.estimate_of(c) for name, c in result.differences().items()}


def _calibration_json(result: "Calibration") -> dict[str, Any]:
    start = dict(zip(result.parameters, result.start[[_index(n) for n in result.parameters]]))
    return {"measurements": len(result.p_measured), "sigma": result.sigma, "parameters": list(result.parameters),
            "start": start, "identified": result.estimates,
            "std_error": dict(zip(result.parameters, result.std_error)), "covariance": result.covariance,
            "singular_values": result.singular_values, "rank": result.rank,
            "unidentifiable": [{"held": u.describe(), "held_coefficients": u.held, "direction": u.direction,
                                "relative_singular_value": u.singular_value} for u in result.unidentifiable],
            "fixed_by": "minimum-norm step in the column-scaled parameters: each unidentifiable combination keeps "
                        "its starting value",
            "differences": {name: {"value": v, "std_error": e} for name, (v, e) in _differences(result).items()},
            "chi2": result.chi2, "dof": result.dof, "residual_variance": result.residual_variance,
            "iterations": result.iterations,
            "rms_before": result.rms(False), "rms_after": result.rms(), "max_before": result.max(False),
            "max_after": result.max(), "residuals_after": result.residuals()}


def _index(name: str) -> int:
    from ..identify.calibration import PARAMETERS

    return PARAMETERS.index(name)


def _unit_of(name: str, unit: str) -> str:
    from ..identify.calibration import is_angle

    return "rad" if is_angle(name) else unit


def _calibration_text(robot: "Robot", result: "Calibration", source: Path, unit: str) -> list[str]:
    k, n = len(result.parameters), len(result.p_measured)
    relative = result.singular_values / result.singular_values[0]
    lines = [f"Calibration of robot {robot.name} from {source}: {n} measurements, {k} parameters, "
             f"σ = {fmt_input(result.sigma)} {unit}",
             f"Levenberg-Marquardt: {result.iterations} steps; χ²/dof = {result.residual_variance:.4g} "
             f"(χ² {result.chi2:.6g}, dof {result.dof}; about 1 when the model fits to σ)", "",
             table([f"position error ({unit})", "before", "after"],
                   [["RMS of |e|", fmt_g(result.rms(False), 4), fmt_g(result.rms(), 4)],
                    ["max |e|", fmt_g(result.max(False), 4), fmt_g(result.max(), 4)]]), "",
             f"Identifiability: the column-scaled, σ-weighted Jacobian has rank {result.rank} of {k}; its singular "
             "values relative to the largest:",
             "  " + " ".join(fmt_g(v, 3) for v in relative)]
    if result.unidentifiable:
        lines += [f"Not identifiable ({k - result.rank}): held at their starting values (the step is the minimum-norm "
                  "one in the column-scaled parameters, taken in the identifiable subspace only):"]
        lines += [f"  {u.describe()}: changing {combination_words(u.direction)} leaves every position unchanged "
                  f"(relative singular value {u.singular_value:.2g})" for u in result.unidentifiable]
    lines += ["", f"Identified values ({unit} for lengths, rad for angles; the standard errors are scaled by the "
                  "residual variance):", ""]
    held = {name for u in result.unidentifiable for name in u.held}
    rows = [[name, fmt_g(start, 8), fmt_g(value, 8), fmt_g(value - start, 4), fmt_g(se, 3), _unit_of(name, unit),
             "gauge-dependent" if name in held else ""]
            for name, start, value, se in zip(result.parameters, result.start[[_index(n) for n in result.parameters]],
                                              result.estimates.values(), result.std_error)]
    lines.append(table(["parameter", "start", "identified", "change", "std error", "unit", "note"], rows,
                       align="lrrrrll"))
    differences = _differences(result)
    if differences:
        lines += ["", "What enters the kinematics (spec §13), independent of the gauge:"]
        lines += [f"  {name} = {fmt_g(v, 8)} ± {fmt_g(e, 3)} {unit}" for name, (v, e) in differences.items()]
    return lines


def combination_words(direction: dict[str, float]) -> str:
    """A direction {name: c} in words: 'R_1 and r_1 by the same amount', or the ratios."""
    names, values = list(direction), list(direction.values())
    if len(names) == 2 and np.isclose(values[0], values[1]):
        return f"{names[0]} and {names[1]} by the same amount"
    return ", ".join(f"{name} by {c:.4g}" for name, c in direction.items()) + " (times any amount)"


def _plan(args: argparse.Namespace, robot: "Robot", names: tuple[str, ...], sigma: np.ndarray, unit: str) -> Result:
    from ..core.files import atomic_write
    from ..identify.calibration import calibration_poses, poses_csv

    csv = _checked_output(args, args.csv)
    plan: "PosePlan" = calibration_poses(
        robot, args.plan, names, sigma, defaults.CALIBRATION_GRID if args.grid is None else args.grid,
        defaults.CALIBRATION_MAX_CONDITION if args.max_condition is None else args.max_condition)
    data: dict[str, Any] = {"robot": robot_json(args, robot), "unit": unit, "parameters": list(plan.parameters),
                            "index": "O1", "o1": plan.o1, "smallest_singular_value": plan.smallest,
                            "rank": plan.rank, "candidates": plan.candidates, "exchanges": plan.exchanges,
                            "p": plan.p, "theta1": plan.theta1}
    lines = [f"{len(plan.p)} measurement poses for robot {robot.name}, {len(names)} parameters ({plan.rank} "
             f"identifiable), chosen from {plan.candidates} candidates in W+ (greedy, then {plan.exchanges} exchanges)",
             f"Observability O1 = (σ1⋯σr)^(1/r)/√n = {plan.o1:.4g}, smallest singular value {plan.smallest:.4g} "
             "(σ-weighted Jacobian, columns scaled by their norms over the candidates)", "",
             table([f"x ({unit})", f"y ({unit})", f"z ({unit})", "theta1_1 (rad)", "theta1_2 (rad)", "theta1_3 (rad)"],
                   [[*(fmt_g(v, 6) for v in p), *(fmt_g(v, 6) for v in t)] for p, t in zip(plan.p, plan.theta1)],
                   align="rrrrrr")]
    if csv is not None:
        comment = (f"Measurement poses of rrrt calibrate --plan {len(plan.p)} for robot {robot.name}: command the "
                   f"angles, measure x, y, z ({unit}) and give the file to rrrt calibrate --measurements.")
        with atomic_write(csv, "w", encoding="utf-8") as fh:
            fh.write(poses_csv(plan.theta1, plan.p, comment))
        data["files"] = [str(csv)]
        lines += ["", "Files written:", f"  {csv}"]
    return Result(data, "\n".join(lines))
