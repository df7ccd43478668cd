"""`rrrt identify`: the base dynamic parameters identified from measured motion and torques, by
weighted least squares, and (--physical) a physically consistent full set."""
import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core import defaults
from ..core.errors import InputError
from ..present.text import fmt_g, table
from .common import (
    Result,
    Subparsers,
    add_common_options,
    file_name,
    finite_float,
    refuse_overwrite,
    robot_from_args,
    robot_json,
    robot_source,
)

if TYPE_CHECKING:
    from ..identify.dynamic import Identification
    from ..model.robot import Robot

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "dynamic identification: the base inertial and friction parameters from measured motion and torques"
#: The figures of --plot.
FIGURES = ("identify_parameters.png", "identify_residuals.png")


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "identify", help=HELP,
        description="Dynamic identification (spec §13, docs/identification.md): fit the 41 base parameters of the "
                    "regressor tau = Y_b(p, pd, pdd) pi_b to measured platform motion and actuator torques by weighted "
                    "least squares (weights per joint from an ordinary least-squares pass, or --sigma); report the "
                    "standard errors, the residuals per joint and the condition number of the stacked regressor. "
                    "Without measured velocities and accelerations, positions and torques are low-passed by the same "
                    "zero-phase Butterworth filter and differentiated. With --physical, also fit every dynamic "
                    "parameter with physically consistent links (CasADi and IPOPT). SI units.")
    add_common_options(p, robot=True)
    p.add_argument("--measurements", metavar="FILE.csv", type=file_name, required=True,
                   help="a CSV with the columns t [s], x, y, z [m], tau_leg1..tau_leg3 [N*m] (the names rrrt dynamics "
                        "--csv writes), and optionally vx, vy, vz [m/s] and ax, ay, az [m/s^2]")
    p.add_argument("--sigma", nargs=3, type=finite_float, metavar=("S1", "S2", "S3"),
                   help="the torques' standard deviation per joint, N*m (default: from an ordinary least-squares pass)")
    p.add_argument("--cutoff", type=finite_float, metavar="HZ",
                   help=f"the low-pass cut-off, Hz (default {defaults.IDENTIFY_CUTOFF:g} when velocities or "
                        "accelerations are derived; given, the filter also runs on measured ones)")
    p.add_argument("--physical", action="store_true",
                   help="also fit all 95 dynamic parameters with every link a physical body (pseudo-inertia positive "
                        "definite: mass > 0, inertia about the centre of mass positive definite with the triangle "
                        "inequality) and friction >= 0")
    p.add_argument("--output", metavar="FILE.toml", type=file_name,
                   help="with --physical: write the robot with the physically consistent parameters as a robot file")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help=f"write the figures {', '.join(FIGURES)} into DIR")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..core.files import atomic_write, refuse_inputs
    from ..export.robot_file import identified_robot_file
    from ..identify.dynamic import identify, read_dynamic_measurements
    from ..present.plots import figure_paths

    if args.output is not None and not args.physical:
        raise InputError("--output needs --physical: least squares determines the 41 base combinations only, not "
                         "every parameter a robot file holds; --physical fits them all with physical links")
    output = None
    if args.output is not None:
        refuse_inputs(args.output, [args.robot, args.measurements], "--output")
        output = refuse_overwrite(args.output, args.force)
    figures = None if args.plot is None else figure_paths(args.plot, FIGURES, args.force)
    robot = robot_from_args(args)
    data = read_dynamic_measurements(args.measurements)
    result = identify(robot, data.t, data.p, data.tau, data.pd, data.pdd, args.sigma, args.cutoff, args.physical)
    out = {"robot": robot_json(args, robot), **identification_json(result)}
    lines = _text(robot, result, args.measurements)
    written = []
    if output is not None:
        header = (f"Identified by rrrt identify --physical from robot {robot.name} and {len(data.t)} samples in "
                  f"{args.measurements}: torque residual RMS {', '.join(fmt_g(v, 4) for v in result.rms(True))} N*m "
                  "(joints 1..3).")
        with atomic_write(output) as fh:
            fh.write(identified_robot_file(robot_source(args), result.robot(robot), header))
        written.append(output)
    if figures is not None:
        from ..present.identification import identification_figures

        written += identification_figures(result, figures)
    if written:
        out["files"] = [str(path) for path in written]
        lines += ["", "Files written:", *(f"  {path}" for path in written)]
    return Result(out, "\n".join(lines))


def identification_json(result: "Identification") -> dict[str, Any]:
    """The JSON fields of an identification."""
    s = result.samples
    data: dict[str, Any] = {
        "samples": len(s.t), "filter": None if s.cutoff is None else {
            "kind": f"zero-phase Butterworth low-pass, order {defaults.IDENTIFY_FILTER_ORDER} (filtfilt)",
            "cutoff": s.cutoff, "trimmed_each_end": s.trimmed, "decimation": s.step},
        "base_parameters": list(result.names), "expressions": list(result.base.expressions),
        "identified": dict(zip(result.names, result.values)), "std_error": dict(zip(result.names, result.std_error)),
        "relative_std_error": dict(zip(result.names, result.relative_std_error)), "covariance": result.covariance,
        "nominal": None if result.nominal is None else dict(zip(result.names, result.nominal)),
        "sigma": result.sigma, "sigma_from": "given" if result.sigma_given else "ordinary least-squares residuals",
        "chi2": result.chi2, "dof": result.dof, "residual_variance": result.residual_variance,
        "condition": result.condition, "condition_unscaled": result.condition_raw,
        "rms": result.rms(), "max": result.max(), "t": s.t, "residuals": result.residuals()}
    if result.physical is not None:
        from ..model.regressor import DYNAMIC_PARAMETERS

        f = result.physical
        data["physical"] = {"identified": dict(zip(result.names, f.values)), "pi": dict(zip(DYNAMIC_PARAMETERS, f.pi)),
                            "chi2": f.chi2, "rms": result.rms(True), "max": result.max(True),
                            "least_pseudo_inertia_eigenvalue": f.least_eigenvalue, "iterations": f.iterations}
    return data


def _text(robot: "Robot", result: "Identification", source: Path) -> list[str]:
    s, b = result.samples, result.base.count
    how = ("as measured (velocities and accelerations given, no filter)" if s.cutoff is None else
           f"low-passed at {s.cutoff:g} Hz (zero-phase Butterworth, order {defaults.IDENTIFY_FILTER_ORDER}, on "
           f"positions and torques alike), {s.trimmed} samples trimmed at each end, every {s.step}th kept")
    lines = [f"Dynamic identification of robot {robot.name} from {source}: {len(s.t)} samples {how}",
             f"Weighted least squares on {b} base parameters: weights 1/σ per joint, σ = "
             f"{', '.join(fmt_g(v, 4) for v in result.sigma)} N·m "
             f"({'given' if result.sigma_given else 'from an ordinary least-squares pass'}); "
             f"χ²/dof = {result.residual_variance:.4g} (dof {result.dof})",
             f"Condition number of the stacked weighted base regressor: {result.condition:.4g} with its columns scaled "
             f"to unit norm ({result.condition_raw:.4g} unscaled)", ""]
    header = ["torque residual (N·m)", "joint 1", "joint 2", "joint 3"]
    rows = [["RMS (WLS)", *(fmt_g(v, 4) for v in result.rms())], ["max (WLS)", *(fmt_g(v, 4) for v in result.max())]]
    if result.physical is not None:
        rows += [["RMS (physical)", *(fmt_g(v, 4) for v in result.rms(True))],
                 ["max (physical)", *(fmt_g(v, 4) for v in result.max(True))]]
    lines += [table(header, rows, align="lrrr"), ""]
    if result.physical is not None:
        f = result.physical
        lines += [f"Physically consistent fit (IPOPT, {f.iterations} iterations): χ² = {f.chi2:.6g} against "
                  f"{result.chi2:.6g} unconstrained; least pseudo-inertia eigenvalue {f.least_eigenvalue.min():.3g} "
                  "(every link a physical body)", ""]
    lines.append("Base parameters (SI: kg, kg·m, kg·m², N·m, N·m·s/rad; standard errors scaled by the residual "
                 "variance):")
    columns = ["base parameter", "identified", "std error", "relative"]
    columns += ["nominal"] * (result.nominal is not None) + ["physical"] * (result.physical is not None)
    rows = []
    for i, name in enumerate(result.names):
        row = [name, fmt_g(result.values[i], 6), fmt_g(result.std_error[i], 3),
               f"{100 * result.relative_std_error[i]:.3g} %"]
        if result.nominal is not None:
            row.append(fmt_g(result.nominal[i], 6))
        if result.physical is not None:
            row.append(fmt_g(result.physical.values[i], 6))
        rows.append(row)
    lines.append(table(columns, rows, align="l" + "r" * (len(columns) - 1)))
    lines += ["", "Each base parameter's combination of the dynamic parameters: rrrt identify --json (expressions), "
                  "or docs/identification.md"]
    return lines
