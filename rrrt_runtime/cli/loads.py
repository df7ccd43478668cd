"""`rrrt loads`: internal loads and stresses of every link along a trajectory, and safety factors."""

import argparse

from ..core.defaults import LOAD_MAX_STATION_SAMPLES, LOAD_STATIONS
from ..present.text import fmt_g, table
from .common import (
    Result,
    Subparsers,
    add_common_options,
    add_trajectory_options,
    file_name,
    note,
    robot_from_args,
    robot_json,
    trajectories_from_args,
)

#: The one-line help of the command (rrrt --help lists it without importing the command's library).
HELP = "link loads: internal forces, moments and von Mises stress of every link, safety factors"


def add_parser(subparsers: Subparsers) -> None:
    p = subparsers.add_parser(
        "loads", help=HELP,
        description="Each link as a straight beam along its D-H x axis: at every sample of the trajectory the "
                    "axial force, two shears, torsion and two bending moments along it (frame j), from the "
                    "joint reactions of the inverse dynamics and the link's own weight and inertia; the von "
                    "Mises stress at the outer fibre of its [sections] entry, its maximum with where and when, "
                    "the safety factor against the [material] yield, and the largest bending deflection. SI.")
    add_common_options(p, robot=True)
    add_trajectory_options(p)
    p.add_argument("--stations", type=int, default=LOAD_STATIONS,
                   help=f"points along each link, both ends included (default {LOAD_STATIONS}); stations times "
                        f"trajectory samples at most {LOAD_MAX_STATION_SAMPLES:,}")
    p.add_argument("--full", action="store_true", help="JSON: add the load diagrams of every link at its worst instant")
    p.add_argument("--plot", metavar="DIR", type=file_name,
                   help="write the stress against time and the critical link's load diagrams as PNG files")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> Result:
    from ..analysis.structure import LOAD_NAMES, check_stations, link_loads
    from ..present.plots import DIAGRAM_FIGURE, STRESS_FIGURE, diagram_figure, figure_paths, stress_figure

    robot = robot_from_args(args)
    traj = trajectories_from_args(args)[0]
    check_stations(args.stations, len(traj.t))
    figures = None if args.plot is None else figure_paths(args.plot, [STRESS_FIGURE, DIAGRAM_FIGURE], args.force)
    note(f"loads: {len(traj.t)} samples of {traj.name}, {args.stations} stations per link")
    loads = link_loads(robot, traj, args.stations)
    links, rows = [], []
    for link in loads.links:
        i, j = link.worst()
        entry = {"leg": link.leg, "link": link.link, "max_von_mises": link.von_mises[i, j],
                 "at": {"t": loads.t[i], "s": link.s[j]}, "safety_factor": loads.safety_factor(link),
                 "max_deflection": link.deflection.max()}
        if args.full:
            entry["diagram"] = {"t": loads.t[i], "s": link.s,
                                **{name: link.loads[i, :, c] for c, name in enumerate(LOAD_NAMES)},
                                "von_mises": link.von_mises[i]}
        links.append(entry)
        rows.append([link.leg, link.link, fmt_g(entry["max_von_mises"] / 1e6, 4), f"{loads.t[i]:.4g}",
                     f"{link.s[j]:.4g}", fmt_g(entry["safety_factor"], 4), fmt_g(entry["max_deflection"], 3)])
    critical = loads.critical
    data = {"robot": robot_json(args, robot), "trajectory": traj.name,
            "unit": {"stress": "Pa", "force": "N", "moment": "N·m", "length": "m", "time": "s"},
            "yield": loads.yield_strength, "links": links,
            "min_safety_factor": min(entry["safety_factor"] for entry in links),
            "critical": {"leg": critical.leg, "link": critical.link}}
    lines = [f"Link loads of robot {robot.name} along {traj.name} (yield {loads.yield_strength / 1e6:.4g} MPa); "
             f"maxima over {len(traj.t)} samples x {args.stations} stations per link (finer ones may find more)", "",
             table(["leg", "link", "max σ_vm (MPa)", "at t (s)", "at s (m)", "safety factor", "max deflection (m)"],
                   rows),
             "", f"Least safety factor {data['min_safety_factor']:.4g}: leg {critical.leg}, link {critical.link}."]
    if figures is not None:
        i, _ = critical.worst()
        written = [stress_figure(loads, traj.name, figures[STRESS_FIGURE]),
                   diagram_figure(critical, i, loads.t[i], figures[DIAGRAM_FIGURE])]
        data["files"] = [str(p) for p in written]
        lines += ["", "Files written:"] + [f"  {p}" for p in written]
    return Result(data, "\n".join(lines))
