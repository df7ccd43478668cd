"""`rrrt dynamics`: inverse dynamics along a trajectory (thesis §3.4)."""
from pathlib import Path

import numpy as np

from ..errors import InputError
from .common import (Result, add_common_options, add_trajectory_options, progress, refuse_overwrite, robot_from_args,
                     robot_json, trajectories_from_args, warn)


#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "inverse dynamics: drive torques, powers, joint reactions along a trajectory"


def add_parser(subparsers):
    p = subparsers.add_parser(
        "dynamics", help=HELP,
        description="Newton-Euler inverse dynamics of the closed chain (spec section 6) at every sample of "
                    "a trajectory: actuator torques, drive powers, passive joint motion, the reaction force "
                    "and moment at every joint, inertial forces, and the energies of every metric "
                    "(trapezoidal rule). SI units.")
    add_common_options(p, default_preset="thesis-dynamics")
    add_trajectory_options(p)
    p.add_argument("--brief", action="store_true",
                   help="JSON with t, tau, power and energy only (the full document is ~14 kB per sample)")
    p.add_argument("--csv", metavar="FILE", type=Path, help="write every output per sample to a CSV file")
    p.add_argument("--plot", metavar="DIR", type=Path,
                   help="write the thesis's figures 3-4..3-9 (torque and power of each leg) as PNG files")
    p.add_argument("--animate", metavar="FILE.gif", type=Path, help="write a stick-model animation of the motion (GIF)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args):
    from ..animate import animate
    from ..dynamics import OUTPUTS, inverse_dynamics
    from ..energy import METRICS, UNITS
    from ..plots import dynamics_figure_names, dynamics_figures, figure_paths
    from .simulate import checked_animation_path

    robot = robot_from_args(args)
    (traj,) = trajectories_from_args(args)
    # Every output file is checked before any work, so a refusal leaves nothing half-written.
    csv = None if args.csv is None else refuse_overwrite(args.csv, args.force)
    if csv is not None and args.plot is not None and csv.resolve() in {
            (args.plot / name).resolve() for name in dynamics_figure_names()}:
        raise InputError(f"--csv {csv} is also the name of a figure --plot writes; choose another file")
    figures = None if args.plot is None else figure_paths(args.plot, dynamics_figure_names(), args.force)
    gif = None if args.animate is None else checked_animation_path(args.animate, args.force)
    result = inverse_dynamics(robot, traj)
    energies = result.energies()
    written = []
    if csv is not None:
        written.append(write_csv(result, csv))
    if figures is not None:
        progress(f"dynamics: writing figures into {args.plot}")
        written += dynamics_figures(result, figures.__getitem__)
    if gif is not None:
        written.append(animate(robot, traj.t, traj.p, gif, title=f"'{traj.name}'"))
    v = result.values
    _warn_if_near_singular(traj, v)
    errors = _warn_if_inaccurate(traj, energies, result.energy_errors())
    passive = float(np.max(np.abs(v["tau_joint"][:, :, 1:])))
    data = {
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
    if not args.brief:
        data.update({
            "joints": {"q": v["q"], "qd": v["qd"], "qdd": v["qdd"]},
            "reactions": {k: v[k] for k in ("f", "n", "f_base", "n_base")},
            "inertial": {k: v[k] for k in ("F_inertial", "N_inertial", "F_inertial_base", "N_inertial_base")},
            "wrench": v["wrench"],
            "closure": v["closure"],
            "descriptions": dict(OUTPUTS),
        })
    lines = [f"Inverse dynamics of robot {robot.name} along '{traj.name}' ({len(traj.t)} samples, "
             f"{traj.t[0]:g}..{traj.t[-1]:g} s)", ""]
    for k in range(3):
        lines.append(f"  leg {k + 1}: torque {v['tau'][:, k].min():9.4f} .. {v['tau'][:, k].max():9.4f} N·m, "
                     f"power {v['power'][:, k].min():9.4f} .. {v['power'][:, k].max():9.4f} W")
    lines += ["", "Energies over the trajectory (trapezoidal rule):"]
    lines += [f"  {name:14s} {energies[name]:14.6g} {UNITS[name]:9s} {METRICS[name]}" for name in energies]
    relative = passive / max(float(np.max(np.abs(v["tau"]))), 1e-300)
    lines += ["", f"Largest passive-joint torque: {passive:.3g} N·m ("
              + ("zero up to round-off)" if relative <= 1e-9 else f"NOT zero: {relative:.2g} of the largest drive torque)")]
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


#: Below this the joint motion or the closed-chain solve is ill-conditioned: say so.
NEAR_SINGULAR = 1e-3


def _warn_if_near_singular(traj, v):
    """Warn when a sample is close to (not at) a singular configuration: torques grow without bound."""
    q = v["q"]
    # det of the leg's chain Jacobian is −L1 b L3 sin θ2 cos θ3; closure holds the parallel measures.
    measures = {"|sin θ2|": np.abs(np.sin(q[:, :, 1])), "|cos θ3|": np.abs(np.cos(q[:, :, 2])),
                "parallel |det|": v["closure"]}
    for name, values in measures.items():
        i, k = np.unravel_index(np.argmin(values), values.shape)
        if values[i, k] < NEAR_SINGULAR:
            where = f"leg {k + 1}" if name != "parallel |det|" else ("actuation", "constraint")[k]
            warn(f"trajectory '{traj.name}' comes close to a singular configuration: {name} = "
                 f"{values[i, k]:.2g} ({where}) at sample {i} (t = {traj.t[i]:.6g} s); torques there are "
                 "ill-conditioned and may be very large")


def _warn_if_inaccurate(traj, energies, errors):
    """Warn when the sampling leaves an energy's integration error above ENERGY_ERROR_WARN of it."""
    from ..defaults import ENERGY_ERROR_WARN
    from ..energy import UNITS

    def relative(name):
        # the net work of a closed cycle is near zero: measure it against the energy through the drives
        scale = abs(energies["absolute"]) if UNITS[name] == "J" else abs(energies[name])
        return errors[name] / scale if scale > 0 else (0.0 if errors[name] == 0 else np.inf)

    worst = max(errors, key=relative)
    if relative(worst) > ENERGY_ERROR_WARN:
        size = ("cannot be estimated from fewer than 3 samples" if not np.isfinite(errors[worst]) else
                f"is about {100 * relative(worst):.3g} % (estimated by halving the samples)")
        warn(f"trajectory '{traj.name}': with {len(traj.t)} samples the integration error of the "
             f"'{worst}' energy {size}; use more samples (--samples) for energies accurate to "
             f"{100 * ENERGY_ERROR_WARN:g} %")
    return errors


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
