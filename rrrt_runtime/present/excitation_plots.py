"""Figures of `rrrt excite --plot`: the excitation path against time, its drive torques with the
limits, and the condition number each IPOPT start reached against its random start's."""
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rrrt_runtime._generated.layout import LEGS

from ..core.types import StrPath
from .plots import plot_curves, pyplot, save_figure

if TYPE_CHECKING:
    from ..identify.excitation import ExcitationResult

#: The figures, in the order they are written.
EXCITATION_FIGURES = ("excitation_path.png", "excitation_torques.png", "excitation_condition.png")
#: Samples per period of the dense curves (the optimisation's samples are marked on them).
DENSE = 801


def excitation_figures(result: "ExcitationResult", robot_name: str, paths: Mapping[str, StrPath]) -> list[Path]:
    """Draw EXCITATION_FIGURES of `result` into `paths` (name -> file); returns the files written."""
    from ..model.dynamics import inverse_dynamics
    from ..model.trajectory import Trajectory

    plt = pyplot()
    motion, samples = result.motion, result.trajectory
    t = np.linspace(0.0, motion.period, DENSE)
    dense = Trajectory("excitation", t, *motion(t, np), motion=motion)
    heading = (f"Excitation of robot {robot_name}: {motion.harmonics} harmonics, period {motion.period:g} s, "
               f"condition number {result.condition:.4g}")

    fig, ax = plt.subplots(figsize=(8, 4.4), dpi=120, layout="constrained")
    for j, axis in enumerate("xyz"):
        ax.plot(t, dense.p[:, j], color=f"C{j}", label=f"{axis}")
        ax.plot(samples.t, samples.p[:, j], ".", color=f"C{j}", ms=3)
    ax.plot([], [], ".", color="0.4", label="the samples the regressor is stacked over")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("platform position (m)")
    ax.set_title(heading, fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.legend(fontsize=8, ncol=4, loc="outside lower center")
    save_figure(fig, paths[EXCITATION_FIGURES[0]])

    robot_result = inverse_dynamics(result.robot, dense, outputs=("tau",))
    side = "motor" if robot_result.motor is not None else "joint"
    torque = robot_result.motor.motor_torque if robot_result.motor is not None else robot_result.tau
    assert torque is not None  # asked for
    fig, ax = plt.subplots(figsize=(8, 4.4), dpi=120, layout="constrained")
    plot_curves(ax, [(t, torque[:, k], f"leg {k + 1}", {"color": f"C{k}"}) for k in range(LEGS)])
    limit = result.limits.get("torque")
    if limit is not None:
        for sign in (1, -1):
            ax.axhline(sign * limit, color="k", lw=0.8, ls=":", label=f"limit ±{limit:g} N·m" if sign > 0 else None)
    if "rms_torque" in result.limits:
        ax.axhline(result.limits["rms_torque"], color="0.5", lw=0.8, ls="--",
                   label=f"RMS limit {result.limits['rms_torque']:g} N·m")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(f"{side}-side drive torque (N·m)")
    ax.set_title(f"Drive torques along the excitation ({side} side; inverse dynamics, {DENSE} samples)", fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.legend(fontsize=8, ncol=5, loc="outside lower center")  # below: not over the limit lines
    save_figure(fig, paths[EXCITATION_FIGURES[1]])

    fig, ax = plt.subplots(figsize=(7, 4.4), dpi=120, layout="constrained")
    runs = result.starts
    where = np.arange(len(runs))
    ax.bar(where - 0.2, [r.start_condition for r in runs], 0.4, color="0.6", label="random feasible start")
    ax.bar(where + 0.2, [np.nan if r.condition is None else r.condition for r in runs], 0.4, color="C0",
           label="reached by IPOPT")
    ax.set_yscale("log")
    ax.set_xticks(where, [f"start {i + 1}" for i in where])
    ax.set_ylabel("condition number of the scaled base regressor (1)")
    ax.set_title(f"Condition number per start (best {result.condition:.4g})", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, paths[EXCITATION_FIGURES[2]])
    return [Path(paths[name]) for name in EXCITATION_FIGURES]
