"""`rrrt simulate`: forward dynamics of the closed chain under a controller, along a reference."""
import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rrrt_runtime._generated.layout import LEGS

from ..core import defaults
from ..core.csvfile import header
from ..core.files import atomic_write
from ..present.text import fmt
from .common import (
    Result,
    Subparsers,
    add_common_options,
    add_trajectory_options,
    check_outputs,
    file_name,
    finite_float,
    note,
    robot_from_args,
    robot_json,
    trajectories_from_args,
)

if TYPE_CHECKING:
    from ..analysis.forward import Simulation

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "forward dynamics: simulate the robot under a controller along a reference"


def add_parser(subparsers: Subparsers) -> None:
    from ..analysis.forward import CONTROLLERS, METHODS

    p = subparsers.add_parser(
        "simulate", help=HELP,
        description="Integrates the closed-chain equations of motion M(p) p'' + h(p, p') = J^T tau (from the "
                    "same model as 'rrrt dynamics') with a CasADi integrator. Controllers: feedforward (the "
                    "inverse-dynamics torques of the reference, open loop), computed-torque (tau = ID(p, p', "
                    "p''_ref + kd e' + kp e) at the measured state), pd (the feedforward plus A(p_ref) (kp e + "
                    "kd e'), A = d tau / d p''), none (zero torque). A planned reference is evaluated exactly; a "
                    "--trajectory-file is interpolated by C2 quintic Hermite pieces; --torques are interpolated "
                    "linearly. SI units.")
    add_common_options(p, robot=True)
    add_trajectory_options(p)
    for action in p._actions:  # the circle's --duration is also the simulated time
        if action.dest == "duration":
            action.help = ("simulated time, s (default: the trajectory's); for the circle also its duration "
                           f"(default {defaults.CIRCLE['duration']:g})")
    group = p.add_argument_group("simulation")
    group.add_argument("--controller", choices=CONTROLLERS, default=None,
                       help="torque law (default feedforward; none with --torques)")
    group.add_argument("--kp", type=finite_float, default=None,
                       help=f"position gain of computed-torque and pd, 1/s² (default {defaults.SIM_KP:g})")
    group.add_argument("--kd", type=finite_float, default=None,
                       help=f"velocity gain of computed-torque and pd, 1/s (default {defaults.SIM_KD:g})")
    group.add_argument("--initial-offset", nargs=3, type=finite_float, metavar=("DX", "DY", "DZ"),
                       default=(0.0, 0.0, 0.0), help="start the plant this far from the reference, m")
    group.add_argument("--controller-robot", metavar="FILE.toml", type=file_name,
                       help="the controller's model (same geometry; other masses, gravity or friction)")
    group.add_argument("--torques", metavar="CSV", type=file_name,
                       help="apply these torques instead of a controller: the columns 't [s]', 'tau_leg1 [N*m]' .. "
                            "'tau_leg3 [N*m]' (the CSV of rrrt dynamics or simulate), interpolated linearly")
    group.add_argument("--method", choices=METHODS, default=defaults.SIM_METHOD,
                       help=f"CasADi integrator (default {defaults.SIM_METHOD})")
    group.add_argument("--rtol", type=finite_float, default=defaults.SIM_RTOL,
                       help=f"integrator relative tolerance (default {defaults.SIM_RTOL:g})")
    group.add_argument("--atol", type=finite_float, default=defaults.SIM_ATOL,
                       help=f"integrator absolute tolerance, m and m/s (default {defaults.SIM_ATOL:g})")
    p.add_argument("--csv", metavar="FILE", type=file_name, help="write the simulated samples to a CSV file")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the tracking error, the torques and the 3-D path as PNG files")
    p.add_argument("--animate", metavar="FILE.gif", type=file_name, help="write a stick-model animation (GIF)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..analysis.forward import read_torques, simulate
    from ..model.robot import load_robot
    from ..present.plots import SIMULATION_FIGURES, simulation_figures

    robot = robot_from_args(args)
    duration = args.duration
    if args.trajectory not in (None, ["circle"]) or args.trajectory_file:
        args.duration = None  # not a circle: --duration is the simulated time only
    else:
        duration = None  # the circle's own duration
    (traj,) = trajectories_from_args(args)
    csv, figures, gif = check_outputs(args, SIMULATION_FIGURES)
    controller_robot = None if args.controller_robot is None else load_robot(args.controller_robot)
    torques = None if args.torques is None else read_torques(args.torques)
    sim = simulate(robot, traj, controller=args.controller, kp=args.kp, kd=args.kd,
                   initial_offset=args.initial_offset, controller_robot=controller_robot, torques=torques,
                   duration=duration, method=args.method, rtol=args.rtol, atol=args.atol)
    energies = sim.energies()
    written = []
    if csv is not None:
        written.append(write_csv(sim, csv))
    if figures is not None:
        note(f"simulate: writing figures into {args.plot}")
        written += simulation_figures(sim, figures)
    if gif is not None:
        from ..present.animate import animate

        written.append(animate(robot, sim.t, sim.p, gif, reference=sim.p_ref,
                               title=f"{sim.controller} on '{traj.name}'"))
    data = {
        "robot": robot_json(args, robot),
        "trajectory": traj.name,
        "controller": sim.controller,
        "reference": sim.reference,
        "t": sim.t, "p": sim.p, "pd": sim.pd, "p_ref": sim.p_ref,
        "error": sim.error, "max_error": sim.max_error, "rms_error": sim.rms_error,
        "tau": sim.tau, "theta1": sim.theta1,
        "energy": energies,
        "integrator": sim.integrator,
        "files": [str(p) for p in written],
    }
    lines = [f"Simulation of robot {robot.name}, controller {sim.controller}, reference '{traj.name}' "
             f"({sim.reference}), {sim.t[0]:g}..{sim.t[-1]:g} s",
             f"  integrator {sim.integrator['method']} (rtol {sim.integrator['rtol']:g}, atol "
             f"{sim.integrator['atol']:g}): {sim.integrator['steps']} steps",
             f"  tracking error over the {len(sim.t)} output samples: max {sim.max_error:.6g} m, rms "
             f"{sim.rms_error:.6g} m, final {sim.error[-1]:.6g} m"]
    for k in range(LEGS):
        lines.append(f"  leg {k + 1}: torque {fmt(sim.tau[:, k].min()):>9} .. {fmt(sim.tau[:, k].max()):>9} N·m")
    lines.append(f"  positive energy {energies['positive']:.6g} J, net {energies['net']:.6g} J")
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


#: The columns of the CSV (core.csvfile's convention): the platform, the reference, the torques as
#: `rrrt simulate --torques` reads them, the actuated angles.
CSV_COLUMNS = ([("t", "s")] + [(a, "m") for a in ("x", "y", "z")] + [(f"v{a}", "m/s") for a in "xyz"]
               + [(f"{a}_ref", "m") for a in "xyz"] + [("error", "m")]
               + [(f"tau_leg{k}", "N*m") for k in (1, 2, 3)] + [(f"theta1_leg{k}", "rad") for k in (1, 2, 3)])


def write_csv(sim: "Simulation", path: Path) -> Path:
    """One row per output time, SI units; written whole or not at all."""
    table = np.column_stack([sim.t, sim.p, sim.pd, sim.p_ref, sim.error, sim.tau, sim.theta1])
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(header(CSV_COLUMNS) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.17g")
    return path
