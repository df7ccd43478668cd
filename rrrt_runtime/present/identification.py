"""Figures of a dynamic identification (rrrt identify --plot): the base parameters identified
against the nominal ones with error bars, and the torque residuals over time per joint."""
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from rrrt_runtime._generated.layout import LEGS

from .plots import pyplot, save_figure

if TYPE_CHECKING:
    from ..identify.dynamic import Identification


def identification_figures(result: "Identification", paths: Mapping[str, Path]) -> list[Path]:
    """Draw identify_parameters.png and identify_residuals.png into `paths` (name -> checked Path).

    Parameters
    ----------
    result : Identification
        The identification.
    paths : mapping of str to Path
        Where each figure goes (rrrt_runtime.cli.identify.FIGURES' names).

    Returns
    -------
    list of Path
        The files written.
    """
    import numpy as np

    plt = pyplot()
    index = np.arange(result.base.count)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 7), dpi=120, sharex=True,
                                      gridspec_kw={"height_ratios": (3, 2)})
    top.errorbar(index, result.values, yerr=2 * result.std_error, fmt="o", ms=4, capsize=2, color="C0",
                 label="identified (WLS) ± 2 standard errors")
    if result.physical is not None:
        top.plot(index + 0.2, result.physical.values, "s", ms=3, color="C2", label="physically consistent fit")
    reference = result.nominal
    if reference is not None:
        top.plot(index, reference, "x", ms=6, color="C3", label="nominal (the robot given)")
    scale = float(np.min(np.abs(result.values)[np.abs(result.values) > 0], initial=1.0))
    linthresh = max(scale, 1e-6)
    top.set_yscale("symlog", linthresh=linthresh)
    top.set_ylim(*top.get_ylim())  # the ticks below must not move the limits
    # ±linthresh stand too close to 0 to be labelled beside it
    top.set_yticks([t for t in top.get_yticks() if t == 0 or abs(t) > 1.5 * linthresh])
    top.set_ylabel("value (kg, kg·m, kg·m², N·m, N·m·s/rad)")
    top.set_title(f"Base parameters from {len(result.samples.t)} samples", pad=24)
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    if reference is not None:
        bottom.errorbar(index, (result.values - reference) / result.std_error, yerr=2, fmt="o", ms=4, capsize=2,
                        color="C0", label="(identified − nominal) / standard error, ± 2")
        bottom.axhline(0, color="0.5", lw=0.8)
        bottom.set_ylabel("error / standard error (1)")
        bottom.legend(fontsize=8)
    else:
        bottom.bar(index, 100 * result.relative_std_error, color="C0", label="relative standard error")
        bottom.set_ylabel("relative standard error (%)")
        bottom.legend(fontsize=8)
    bottom.grid(True, alpha=0.3)
    bottom.set_xticks(index, result.names, rotation=90, fontsize=7)
    bottom.set_xlabel("base parameter")
    fig.tight_layout()
    written = [save_figure(fig, paths["identify_parameters.png"])]

    t = result.samples.t
    fig, axes = plt.subplots(LEGS, 1, figsize=(9, 7), dpi=120, sharex=True)
    for k, ax in enumerate(axes):
        ax.plot(t, result.residuals()[:, k], lw=0.7, color="C0", label="WLS fit")
        if result.physical is not None:
            ax.plot(t, result.residuals(True)[:, k], lw=0.7, color="C2", alpha=0.7, label="physically consistent fit")
        for sign in (1, -1):
            ax.axhline(2 * sign * result.sigma[k], color="C3", ls="--", lw=0.8,
                       label="± 2σ (the weights' standard deviation)" if sign > 0 else None)
        ax.set_ylabel(f"τ{k + 1} residual (N·m)")
        ax.grid(True, alpha=0.3)
    axes[0].set_title("Measured minus identified torques", pad=24)
    axes[0].legend(fontsize=8, ncol=3, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    axes[-1].set_xlabel("time t (s)")
    fig.tight_layout()
    written.append(save_figure(fig, paths["identify_residuals.png"]))
    return written
