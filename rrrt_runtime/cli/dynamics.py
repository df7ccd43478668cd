"""`rrrt dynamics`: inverse dynamics along a trajectory (thesis §3.4)."""

import argparse
from collections.abc import Callable, Mapping, Sequence
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from rrrt_runtime._generated.layout import LEGS

from ..core.csvfile import header as csv_header
from ..core.errors import InputError
from ..core.files import atomic_write
from ..core.tolerances import NEAR_SINGULAR
from ..model.feasibility import PARALLEL_KINDS, inverse_measures
from ..present.text import fmt
from .common import (
    ArrayFile,
    Result,
    Subparsers,
    add_common_options,
    add_trajectory_options,
    check_outputs,
    file_name,
    note,
    robot_from_args,
    robot_json,
    trajectories_from_args,
    warn,
    warn_if_inaccurate,
)

if TYPE_CHECKING:
    from ..core.types import FloatArray
    from ..model.dynamics import DynamicsResult
    from ..model.robot import Robot
    from ..model.trajectory import Trajectory

    #: What receives each chunk's result (_dynamics).
    Sink = Callable[[DynamicsResult], None]
    #: {measure: (smallest value, its sample, where)}.
    Nearest = dict[str, tuple[float, np.integer, str]]

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "inverse dynamics: drive torques, powers, joint reactions along a trajectory"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "dynamics", help=HELP,
        description="Newton-Euler inverse dynamics of the closed chain (spec section 6) at every sample of "
                    "a trajectory: actuator torques, drive powers, passive joint motion, the reaction force "
                    "and moment at every joint, inertial forces, and the energies of every metric "
                    "(trapezoidal rule). SI units.")
    add_common_options(p, robot=True)
    add_trajectory_options(p)
    p.add_argument("--brief", action="store_true",
                   help="JSON whose per-sample outputs are t, tau and power only (and the motor side with a drive), beside "
                        "the energies and summaries (the full document is ~7 kB per sample)")
    p.add_argument("--csv", metavar="FILE", type=file_name, help="write every output per sample to a CSV file")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the torque and power of each leg as PNG files (on the thesis circle: its figures "
                        "3-4..3-9)")
    p.add_argument("--animate", metavar="FILE.gif", type=file_name, help="write a stick-model animation of the motion (GIF)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


#: What the text, --brief and --plot outputs need (closure is always computed).
BRIEF_OUTPUTS = ("tau", "power", "q", "tau_joint")
#: What the friction's report needs beside them.
FRICTION_OUTPUTS = ("tau_friction", "qd")
#: Samples computed at a time: bounded memory.
CHUNK_SAMPLES = 1 << 15
#: The full JSON document's outputs beyond tau, power and closure (kept in memory for every sample):
#: each goes to a temporary file (ArrayFile) a chunk at a time and is streamed from there.
STREAMED = ("tau_friction", "q", "qd", "qdd", "f", "n", "f_base", "n_base", "F_inertial", "N_inertial",
            "F_inertial_base", "N_inertial_base", "wrench")
#: Bytes a sample adds to the JSON document, measured on the thesis circle (numbers print at most
#: 24 characters, so other trajectories differ little).
JSON_BYTES_PER_SAMPLE = {"full": 6860, "brief": 152}
#: The largest JSON document printed: more is beyond what a JSON reader loads in memory comfortably.
MAX_JSON_BYTES = 1_000_000_000


def run(args: argparse.Namespace) -> Result:
    from ..model.dynamics import OUTPUT_NAMES, OUTPUTS, dissipated
    from ..model.energy import METRICS, UNITS
    from ..present.animate import animate
    from ..present.plots import dynamics_figure_names, dynamics_figures

    robot = robot_from_args(args)
    (traj,) = trajectories_from_args(args)
    full_json = args.json and not args.brief
    if full_json:
        _refuse_huge_json(len(traj.t))
    # Every output file is checked before any work, so a refusal leaves nothing half-written.
    csv, figures, gif = check_outputs(args, dynamics_figure_names(traj))
    outputs = OUTPUT_NAMES if full_json or csv is not None else BRIEF_OUTPUTS + FRICTION_OUTPUTS * (robot.friction is not None)
    stored = {name: ArrayFile(name) for name in STREAMED if name != "tau_friction" or robot.friction is not None} \
        if full_json else {}
    sinks = [_storer(stored)] if stored else []
    written = []
    if csv is None:
        result, passive, heat = _dynamics(robot, traj, outputs, sinks)
    else:
        with atomic_write(csv, "w", encoding="utf-8") as fh:
            result, passive, heat = _dynamics(robot, traj, outputs, [_csv_writer(fh), *sinks])
        written.append(csv)
    energies = result.energies()
    if figures is not None:
        note(f"dynamics: writing figures into {args.plot}")
        written += dynamics_figures(result, figures.__getitem__)
    if gif is not None:
        written.append(animate(robot, traj.t, traj.p, gif, title=f"'{traj.name}'"))
    v = result.values
    errors = warn_if_inaccurate(traj, energies, result.energy_errors())
    data: dict[str, Any] = {  # a JSON document
        "robot": robot_json(args, robot),
        "trajectory": traj.name,
        "t": traj.t,
        "tau": v["tau"], "power": v["power"],
        "energy": energies,
        "energy_error": errors,
        "energy_units": UNITS,
        "max_passive_torque": passive,
        "files": [str(p) for p in written],
    }
    if heat is not None:
        data["friction"] = {"dissipated": dissipated(traj.t, heat), "iterations": result.friction_iterations}
        if full_json:
            data["friction"]["torque"] = stored["tau_friction"]
    if result.motor is not None:
        m = result.motor
        data["motor"] = {"torque": m.motor_torque, "speed": m.motor_speed, "current": m.current,
                         "power": m.electrical_power}
    if full_json:
        data.update({
            "joints": {k: stored[k] for k in ("q", "qd", "qdd")},
            "reactions": {k: stored[k] for k in ("f", "n", "f_base", "n_base")},
            "inertial": {k: stored[k] for k in ("F_inertial", "N_inertial", "F_inertial_base", "N_inertial_base")},
            "wrench": stored["wrench"],
            "closure": v["closure"],
            "descriptions": dict(OUTPUTS),
        })
    lines = [f"Inverse dynamics of robot {robot.name} along '{traj.name}' ({len(traj.t)} samples, "
             f"{traj.t[0]:g}..{traj.t[-1]:g} s)", ""]
    for k in range(LEGS):
        lines.append(f"  leg {k + 1}: torque {fmt(v['tau'][:, k].min()):>9} .. {fmt(v['tau'][:, k].max()):>9} N·m, "
                     f"power {fmt(v['power'][:, k].min()):>9} .. {fmt(v['power'][:, k].max()):>9} W")
    lines += ["", "Energies over the trajectory (trapezoidal rule):"]
    lines += [f"  {name:14s} {energies[name]:14.6g} {UNITS[name]:9s} {METRICS[name]}" for name in energies]
    if heat is None:
        relative = passive / max(float(np.max(np.abs(v["tau"]))), 1e-300)
        lines += ["", f"Largest passive-joint torque: {passive:.3g} N·m ("
                  + ("zero up to round-off)" if relative <= 1e-9 else f"NOT zero: {relative:.2g} of the largest drive torque)")]
    else:
        d = data["friction"]["dissipated"]
        lines += ["", f"Friction: {d['total']:.6g} J dissipated ({d['actuated']:.6g} J at the actuated joints, "
                  f"{d['passive']:.6g} J at the passive ones); largest passive-joint torque {passive:.3g} N·m"]
    if result.motor is not None:
        m = result.motor
        lines += [f"Motors: peak torque {np.abs(m.motor_torque).max():.4g} N·m, peak speed "
                  f"{np.abs(m.motor_speed).max():.4g} rad/s, peak electrical power {m.electrical_power.max():.4g} W"]
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


def _dynamics(robot: "Robot", traj: "Trajectory", outputs: Sequence[str], sinks: Sequence["Sink"] = ()
              ) -> tuple["DynamicsResult", float, "FloatArray | None"]:
    """inverse_dynamics(robot, traj, outputs=outputs), CHUNK_SAMPLES samples at a time, so that memory
    stays bounded: (result, largest passive-joint torque), warning near singular samples.

    With more than one chunk the result holds only tau, power and closure, for every sample (what
    the energies, the text and the figures need). Each of `sinks` receives each chunk's result.
    """
    from ..core.errors import RRRTError
    from ..model.drives import MOTOR_OUTPUTS, MotorOutputs
    from ..model.dynamics import DynamicsResult, friction_heat, inverse_dynamics

    n = len(traj.t)
    edges = list(range(0, n, CHUNK_SAMPLES)) + [n]
    if len(edges) > 2 and edges[-1] - edges[-2] < 2:  # a trajectory has at least 2 samples
        del edges[-2]
    kept: dict[str, FloatArray | None] = {name: None for name in ("tau", "power", "closure")}
    motor = {name: np.empty((n, 3)) for name in MOTOR_OUTPUTS} if robot.drive is not None else None
    heat = np.empty((n, 2)) if robot.friction is not None else None
    passive = 0.0
    nearest: Nearest = {}
    for start, stop in zip(edges[:-1], edges[1:]):
        part = traj if stop - start == n else traj.part(start, stop)
        try:
            result = inverse_dynamics(robot, part, outputs=outputs)
        except RRRTError:
            if start:  # the chunk's message counts samples from its start: the whole one names the sample
                inverse_dynamics(robot, traj, outputs=outputs)
            raise
        for sink in sinks:
            sink(result)
        for name in kept:
            if kept[name] is None:
                kept[name] = np.empty((n, *result.values[name].shape[1:]))
            kept[name][start:stop] = result.values[name]  # type: ignore[index]  # allocated above
        if motor is not None:
            for name in motor:
                motor[name][start:stop] = getattr(result.motor, name)
        if heat is not None:
            heat[start:stop] = friction_heat(result.tau_friction, result.qd)  # type: ignore[arg-type]  # asked for with friction
        passive = max(passive, float(np.max(np.abs(result.tau_joint[:, :, 1:]))))  # type: ignore[index]  # always asked for
        for name, (value, i, where) in _nearest_singularities(result).items():
            if name not in nearest or value < nearest[name][0]:
                nearest[name] = (value, start + i, where)
    _warn_if_near_singular(traj, nearest)
    if len(edges) > 2:
        result = DynamicsResult(**kept, robot=robot, trajectory=traj,  # type: ignore[arg-type]  # arrays, every one filled
                                motor=None if motor is None else MotorOutputs(**motor))
    return result, passive, heat


def _storer(files: Mapping[str, ArrayFile]) -> "Sink":
    """A sink for _dynamics that appends each chunk's outputs to their ArrayFile in `files`."""
    def store(result: "DynamicsResult") -> None:
        for name, file in files.items():
            file.append(result.values[name])
    return store


def _refuse_huge_json(samples: int) -> None:
    """InputError, before any work, when the full JSON document would be larger than MAX_JSON_BYTES."""
    size = samples * JSON_BYTES_PER_SAMPLE["full"]
    if size > MAX_JSON_BYTES:
        raise InputError(
            f"the full JSON document of {samples} samples would be about {size / 1e9:.1f} GB "
            f"({JSON_BYTES_PER_SAMPLE['full'] / 1e3:.1f} kB a sample), more than the {MAX_JSON_BYTES / 1e9:g} GB "
            f"printed at most; use --brief (about {JSON_BYTES_PER_SAMPLE['brief']} bytes a sample) or --csv FILE")


def _nearest_singularities(result: "DynamicsResult") -> "Nearest":
    """{measure: (smallest value, its sample, where)} of the measures of closeness to a singularity."""
    sin2, cos3 = inverse_measures(result.q)  # type: ignore[arg-type]  # always asked for
    measures: dict[str, FloatArray] = {"|sin θ2|": sin2, "|cos θ3|": cos3, "parallel |det|": result.closure}  # type: ignore[dict-item]  # always computed
    nearest: Nearest = {}
    for name, values in measures.items():
        i, k = np.unravel_index(np.argmin(values), values.shape)
        nearest[name] = (values[i, k], i, f"leg {k + 1}" if name != "parallel |det|" else PARALLEL_KINDS[k])
    return nearest


def _warn_if_near_singular(traj: "Trajectory", nearest: "Nearest") -> None:
    """Warn when a sample is close to (not at) a singular configuration: torques grow without bound."""
    for name, (value, i, where) in nearest.items():
        if value < NEAR_SINGULAR:
            warn(f"trajectory '{traj.name}' comes close to a singular configuration: {name} = "
                 f"{value:.2g} ({where}) at sample {i + 1} of {len(traj.t)} (t = {traj.t[i]:.6g} s); torques there are "
                 "ill-conditioned and may be very large")


def _label(name: str, idx: tuple[int, ...]) -> str:
    """Column suffix for entry idx of an output: leg, then joint or link, then component."""
    if name == "closure":  # not per leg: the actuation and the constraint singularity measures
        return PARALLEL_KINDS[idx[0]]
    parts = [f"leg{idx[0] + 1}"]
    if len(idx) > 1:
        if name == "wrench":
            parts.append(("fx", "fy", "fz", "nx", "ny", "nz")[idx[1]])
        else:
            parts.append(f"{'link' if name.startswith(('F_', 'N_')) else 'joint'}{idx[1] + 1}")
    if len(idx) > 2:
        parts.append("xyz"[idx[2]])
    return "_".join(parts)


#: Values of the CSV table formatted at a time.
CSV_CHUNK_VALUES = 1 << 18


def csv_columns(result: "DynamicsResult") -> list[tuple[str, str]]:
    """The CSV header's (name, unit) columns: the trajectory's, then each output's entries (see _label)."""
    from ..model.dynamics import OUTPUT_UNITS
    from ..model.trajectory import COLUMNS

    cols = list(COLUMNS)
    for name, value in result.values.items():
        for idx in np.ndindex(*value.shape[1:]):
            unit: str = OUTPUT_UNITS[name] if name != "wrench" else OUTPUT_UNITS[name][idx[1]]  # type: ignore[assignment]  # one str, but the wrench's
            cols.append((f"{name}_{_label(name, idx)}", unit))
    return cols


def _csv_writer(fh: IO[str]) -> "Sink":
    """A function that writes each chunk's DynamicsResult as CSV rows to `fh`, the header first.

    Every output per sample, one row per sample, SI units named in the header (core.csvfile).
    """
    header: list[tuple[str, str]] = []

    def rows(result: "DynamicsResult") -> None:
        traj, n = result.trajectory, len(result.trajectory.t)
        if not header:
            header[:] = csv_columns(result)
            fh.write(csv_header(header) + "\n")
        blocks = [traj.t[:, None], traj.p, traj.pd, traj.pdd] + [v.reshape(n, -1) for v in result.values.values()]
        step = max(1, CSV_CHUNK_VALUES // sum(b.shape[1] for b in blocks))
        for start in range(0, n, step):
            np.savetxt(fh, np.hstack([b[start:start + step] for b in blocks]), delimiter=",", fmt="%.17g")
    return rows
