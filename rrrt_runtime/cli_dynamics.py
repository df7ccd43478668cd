"""`rrrt dynamics`: inverse dynamics along a trajectory (thesis §3.4), and the trajectory options
that `rrrt optimize` shares."""
import math
from pathlib import Path

import numpy as np

from .cli import Result, add_common_options, finite_float, progress, refuse_overwrite, robot_from_args, robot_json
from .errors import InputError

TRAJECTORIES = ("circle", "pick-and-place")
MAX_SAMPLES = 1_000_000


def add_trajectory_options(parser, multiple=False):
    """--trajectory NAME | --trajectory-file F.csv, the circle's and the pick-and-place cycle's options."""
    group = parser.add_argument_group("trajectory")
    action = "append" if multiple else "store"
    group.add_argument("--trajectory", choices=TRAJECTORIES, action=action,
                       help="a planned trajectory (default: circle, the thesis's)"
                       + ("; repeat to use several" if multiple else ""))
    group.add_argument("--trajectory-file", metavar="F.csv", type=Path, action=action,
                       help="samples t,x,y,z,vx,vy,vz,ax,ay,az (SI) from a CSV file"
                       + ("; repeat to use several" if multiple else ""))
    group.add_argument("--samples", type=int, default=None,
                       help="samples of a planned trajectory, evenly spaced, both ends included (default 201)")
    group.add_argument("--radius", type=finite_float, default=0.2, help="circle radius, m (default 0.2)")
    group.add_argument("--height", type=finite_float, default=1.0,
                       help="circle height z / pick-and-place working height, m (default 1.0)")
    group.add_argument("--omega", type=finite_float, default=math.pi,
                       help="circle angular speed, rad/s (default pi)")
    group.add_argument("--duration", type=finite_float, default=2.0, help="circle duration, s (default 2)")
    group.add_argument("--lift", type=finite_float, default=0.025, help="pick-and-place lift, m (default 0.025)")
    group.add_argument("--span", type=finite_float, default=0.305, help="pick-and-place span, m (default 0.305)")
    group.add_argument("--cycle-time", type=finite_float, default=1.0,
                       help="pick-and-place cycle time, s (default 1)")
    group.add_argument("--law", choices=("cycloidal", "quintic"), default="cycloidal",
                       help="pick-and-place motion law (default cycloidal)")


def trajectories_from_args(args):
    """The trajectories the options name, in the order given (circle if none)."""
    from . import trajectory

    names = args.trajectory if isinstance(args.trajectory, list) else [args.trajectory] if args.trajectory else []
    files = (args.trajectory_file if isinstance(args.trajectory_file, list)
             else [args.trajectory_file] if args.trajectory_file else [])
    if not isinstance(args.trajectory, list) and names and files:
        raise InputError("give either --trajectory or --trajectory-file, not both")
    if files and not names and args.samples is not None:
        raise InputError("--samples applies to planned trajectories; a file's samples are its rows")
    samples = 201 if args.samples is None else args.samples
    if samples > MAX_SAMPLES:
        raise InputError(f"--samples must be at most {MAX_SAMPLES} (about 3 GB of outputs per million), got {samples}")
    if not names and not files:
        names = ["circle"]
    out = []
    for name in names:
        if name == "circle":
            out.append(trajectory.circle(args.radius, args.height, args.omega, args.duration, samples))
        else:
            out.append(trajectory.pick_and_place(args.lift, args.span, args.height, args.cycle_time, samples,
                                                 args.law))
    out += [trajectory.from_csv(f) for f in files]
    return out


def add_parser(subparsers):
    p = subparsers.add_parser(
        "dynamics", help="inverse dynamics: drive torques, powers, joint reactions along a trajectory",
        description="Newton-Euler inverse dynamics of the closed chain (spec section 6) at every sample of "
                    "a trajectory: actuator torques, drive powers, passive joint motion, the reaction force "
                    "and moment at every joint, inertial forces, and the energies of every metric "
                    "(trapezoidal rule). SI units.")
    add_common_options(p, default_preset="thesis-dynamics")
    add_trajectory_options(p)
    p.add_argument("--csv", metavar="FILE", type=Path, help="write every output per sample to a CSV file")
    p.add_argument("--plot", metavar="DIR", type=Path,
                   help="write the thesis's figures 3-4..3-9 (torque and power of each leg) as PNG files")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args):
    from .dynamics import OUTPUTS, inverse_dynamics
    from .energy import METRICS, UNITS

    from .plots import dynamics_figure_names, dynamics_figures, figure_paths

    robot = robot_from_args(args)
    (traj,) = trajectories_from_args(args)
    # Every output file is checked before any work, so a refusal leaves nothing half-written.
    csv = None if args.csv is None else refuse_overwrite(args.csv, args.force)
    figures = None if args.plot is None else figure_paths(args.plot, dynamics_figure_names(), args.force)
    result = inverse_dynamics(robot, traj)
    energies = result.energies()
    written = []
    if csv is not None:
        written.append(write_csv(result, csv))
    if figures is not None:
        progress(f"dynamics: writing figures into {args.plot}")
        written += dynamics_figures(result, figures.__getitem__)
    v = result.values
    passive = float(np.max(np.abs(v["tau_joint"][:, :, 1:])))
    data = {
        "robot": robot_json(args, robot),
        "trajectory": traj.name,
        "t": traj.t,
        "tau": v["tau"], "power": v["power"],
        "energy": energies,
        "energy_units": UNITS,
        "max_passive_torque": passive,
        "joints": {"q": v["q"], "qd": v["qd"], "qdd": v["qdd"]},
        "reactions": {k: v[k] for k in ("f", "n", "f_base", "n_base")},
        "inertial": {k: v[k] for k in ("F_inertial", "N_inertial", "F_inertial_base", "N_inertial_base")},
        "wrench": v["wrench"],
        "descriptions": dict(OUTPUTS),
        "files": [str(p) for p in written],
    }
    lines = [f"Inverse dynamics of robot {robot.name} along '{traj.name}' ({len(traj.t)} samples, "
             f"{traj.t[0]:g}..{traj.t[-1]:g} s)", ""]
    for k in range(3):
        lines.append(f"  leg {k + 1}: torque {v['tau'][:, k].min():9.4f} .. {v['tau'][:, k].max():9.4f} N·m, "
                     f"power {v['power'][:, k].min():9.4f} .. {v['power'][:, k].max():9.4f} W")
    lines += ["", "Energies over the trajectory (trapezoidal rule):"]
    lines += [f"  {name:10s} {energies[name]:14.6g} {UNITS[name]:9s} {METRICS[name]}" for name in METRICS]
    relative = passive / max(float(np.max(np.abs(v["tau"]))), 1e-300)
    lines += ["", f"Largest passive-joint torque: {passive:.3g} N·m ("
              + ("zero up to round-off)" if relative <= 1e-9 else f"NOT zero: {relative:.2g} of the largest drive torque)")]
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


def _label(name, idx):
    """Column suffix for entry idx of an output: leg, then joint or link, then component."""
    parts = [f"leg{idx[0] + 1}"]
    if len(idx) > 1:
        if name == "wrench":
            parts.append(("fx", "fy", "fz", "nx", "ny", "nz")[idx[1]])
        else:
            parts.append(f"{'link' if name.startswith(('F_', 'N_')) else 'joint'}{idx[1] + 1}")
    if len(idx) > 2:
        parts.append("xyz"[idx[2]])
    return "_".join(parts)


def write_csv(result, path):
    """Every output per sample, one row per sample, SI units (see OUTPUTS for each column group)."""
    traj, v = result.trajectory, result.values
    cols, blocks = ["t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"], [
        traj.t[:, None], traj.p, traj.pd, traj.pdd]
    for name, value in v.items():
        blocks.append(value.reshape(len(traj.t), -1))
        cols += [f"{name}_{_label(name, idx)}" for idx in np.ndindex(*value.shape[1:])]
    table = np.hstack(blocks)
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(",".join(cols) + "\n")
            np.savetxt(fh, table, delimiter=",", fmt="%.17g")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None
    return path
