"""`rrrt size`: the drives' ratings against a cycle, and the gear ratios that suit it best."""

import argparse
from typing import TYPE_CHECKING

from ..present.text import fmt, table
from .common import (
    Result,
    Subparsers,
    add_common_options,
    add_trajectory_options,
    file_name,
    robot_from_args,
    robot_json,
    trajectories_from_args,
)

if TYPE_CHECKING:
    from ..analysis.sizing import Sizing
    from ..model.robot import Drive

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "motor sizing: peak and RMS motor torque, speed and power against the drive's ratings"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "size", help=HELP,
        description="Run the trajectories one after the other as a cycle (repeated --cycles times) through the "
                    "inverse dynamics and the robot's drive (its [drive] section: gear and motor), and report per "
                    "motor the peak and RMS torque and the peak speed (motor side) against the rated torque, "
                    "peak torque and maximum speed, with the margins; the peak and mean electrical power; and the "
                    "gear ratios that minimise the RMS motor torque and the electrical energy for this motor. "
                    "A robot without a [drive] (the default robot) gets the joint side's duty instead: what any "
                    "drive must deliver, to choose a motor and gear by (nothing to check, no gear ratio).")
    add_common_options(p, robot=True)
    add_trajectory_options(p, multiple=True)
    p.add_argument("--cycles", type=int, default=1, help="repetitions of the cycle (energies of the run; default 1)")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the motors' operating points on the torque-speed plane as a PNG file")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


UNITS = {"rated_torque": "N·m", "peak_torque": "N·m", "max_speed": "rad/s"}
NEEDS = {"rated_torque": "RMS torque", "peak_torque": "peak torque", "max_speed": "peak speed"}


def run(args: argparse.Namespace) -> Result:
    from ..analysis.sizing import size
    from ..core.errors import InputError
    from ..model.drives import motor_outputs
    from ..present.plots import MOTOR_FIGURE, figure_paths, motor_figure

    robot = robot_from_args(args)
    trajectories = trajectories_from_args(args)
    if robot.drive is not None and not robot.drive.ratings:
        raise InputError(f"robot '{robot.name}': its [drive] has no ratings (rated_torque, peak_torque, max_speed) "
                         "to check the cycle against")
    figure = None if args.plot is None else figure_paths(args.plot, [MOTOR_FIGURE], args.force)[MOTOR_FIGURE]
    sizing = size(robot, trajectories, args.cycles)
    drive: Drive = sizing.robot.drive  # type: ignore[assignment]  # the ideal direct drive for a robot without one
    written = []
    if figure is not None:
        from ..analysis.sizing import cycle as cycle_samples  # `cycle` names the text below

        _, tau, qd1, qdd1, _ = cycle_samples(sizing.robot, trajectories)
        written.append(motor_figure(sizing, motor_outputs(drive, tau, qd1, qdd1), figure))
    motors = [{"leg": m.leg, "peak_torque": m.peak_torque, "rms_torque": m.rms_torque, "peak_speed": m.peak_speed,
               "peak_power": m.peak_power, "mean_power": m.mean_power,
               "checks": {name: {"rating": c.rating, "value": c.value, "margin_percent": 100 * c.margin, "ok": c.ok}
                          for name, c in m.checks.items()}} for m in sizing.motors]
    missing = [name for name in UNITS if name not in drive.ratings]
    data = {"robot": robot_json(args, robot), "trajectories": [t.name for t in trajectories], "direct": sizing.direct,
            "cycles": sizing.cycles, "cycle_time": sizing.cycle_time, "gear_ratio": drive.gear_ratio,
            "motors": motors, "ok": sizing.ok, "unchecked_ratings": missing,
            "energy": sizing.energies, "energy_run": {k: v * sizing.cycles for k, v in sizing.energies.items()},
            "best_gear_ratio": {"min_rms_torque": {"gear_ratio": sizing.gear_ratio_min_rms,
                                                   "rms_torque": sizing.rms_at_min,
                                                   "at_limit": sizing.at_limit(sizing.gear_ratio_min_rms)},
                                "min_electrical_energy": {"gear_ratio": sizing.gear_ratio_min_energy,
                                                          "energy": sizing.energy_at_min,
                                                          "at_limit": sizing.at_limit(sizing.gear_ratio_min_energy)}},
            "gear_ratio_searched": None if sizing.direct else list(sizing.search[:2]),
            "files": [str(p) for p in written]}
    rows = []
    for m in sizing.motors:
        for name, c in m.checks.items():
            rows.append([m.leg, NEEDS[name], f"{fmt(c.value, 4)} {UNITS[name]}", f"{fmt(c.rating, 4)} {UNITS[name]}",
                         f"{100 * c.margin:+.1f} %", "ok" if c.ok else "EXCEEDED"])
    cycle = (f"over the cycle {' + '.join(repr(t.name) for t in trajectories)} ({sizing.cycle_time:g} s, "
             f"{sizing.cycles} cycle(s))")
    if sizing.direct:
        lines = [f"Joint-side duty of robot {robot.name}'s actuated joints {cycle}: the robot has no [drive], so this "
                 "is what any drive must deliver at the joint", "",
                 table(["leg", "peak torque", "RMS torque", "peak speed", "peak power", "mean power"],
                       [[m.leg, f"{fmt(m.peak_torque)} N·m", f"{fmt(m.rms_torque)} N·m", f"{fmt(m.peak_speed)} rad/s",
                         f"{fmt(m.peak_power)} W", f"{fmt(m.mean_power)} W"] for m in sizing.motors]), "",
                 f"Energy drawn per cycle (drives that cannot regenerate): {sizing.energies['electrical']:.6g} J.", "",
                 "To check a motor's ratings and find the gear ratios that suit this cycle, give a robot with a "
                 "[drive] (gear and motor), e.g. --preset thesis-dynamics-servo."]
    else:
        lines = [f"Sizing of robot {robot.name}'s drives (gear {drive.gear_ratio:g}:1) {cycle}; motor side", "",
                 table(["leg", "needs", "value", "rating", "margin", ""], rows, "lllrrl") if rows else "  (no ratings)",
                 ""]
        lines += [f"  leg {m.leg}: peak electrical power {m.peak_power:.4g} W, mean {m.mean_power:.4g} W"
                  for m in sizing.motors]
        if missing:
            lines += ["", f"Not checked (no rating in the drive): {', '.join(missing)}."]
        lines += ["", f"Verdict: {'every rating covers the cycle' if sizing.ok else 'a rating is EXCEEDED'}.", "",
                  f"Gear ratio of least RMS motor torque: {sizing.gear_ratio_min_rms:.4g} "
                  f"(worst leg's RMS {sizing.rms_at_min:.4g} N·m){_limit(sizing, sizing.gear_ratio_min_rms)}",
                  f"Gear ratio of least electrical energy: {sizing.gear_ratio_min_energy:.4g} "
                  f"({sizing.energy_at_min:.6g} J per cycle, against {sizing.energies['electrical']:.6g} J now)"
                  f"{_limit(sizing, sizing.gear_ratio_min_energy)}"]
    if written:
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))


def _limit(sizing: "Sizing", n: float | None) -> str:
    where = sizing.at_limit(n)
    return "" if where is None else f": at {where}, so no least within the search; it lies beyond, or there is none"
