"""Figures of a kinematic calibration (identify.calibration.Calibration), as PNG files: the position
residuals before and after against the measured poses, and the identified parameters against the
nominal (and a known truth) with ±2 standard errors."""
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.errors import instance
from ..core.types import FloatArray
from ..model.robot import Robot
from .plots import pyplot, save_figure

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from ..identify.calibration import Calibration

#: The figure files `calibration_figures` writes, in order.
FIGURES = ("calibration_residuals.png", "calibration_parameters.png")
AXES = "xyz"


@dataclass(frozen=True)
class CalibrationPlot:
    """What the calibration figures show, in the result's units (the robot's length unit, rad).

    p (N, 3): the measured positions; before, after (N, 3): the residuals, measured − model, of the
    starting and the calibrated model; sigma (3): the measurements' standard deviation per axis.
    names: the parameter panel's entries, the identified parameters then each leg's r_k − R_k (when
    both were identified); change: identified − nominal of each; std_error: its standard error;
    truth: truth − nominal (None without a truth robot); angle: whether it is an angle (rad);
    gauge: whether its value depends on how the unidentifiable combinations were held; held: those
    combinations, as text.
    """

    p: FloatArray
    before: FloatArray
    after: FloatArray
    sigma: FloatArray
    names: tuple[str, ...]
    change: FloatArray
    std_error: FloatArray
    truth: FloatArray | None
    angle: "NDArray[np.bool_]"
    gauge: "NDArray[np.bool_]"
    held: tuple[str, ...]


def calibration_plot(result: "Calibration", truth: Robot | None = None) -> CalibrationPlot:
    """The numbers the calibration figures draw.

    Parameters
    ----------
    result : identify.calibration.Calibration
        A calibration's result.
    truth : Robot, optional
        The robot the measurements were simulated from.

    Returns
    -------
    CalibrationPlot
        The residuals and the parameter panel's entries (the identified parameters, then each leg's
        r_k − R_k), with their standard errors and, given `truth`, its values.

    Raises
    ------
    InputError
        If `truth` is not a Robot.
    """
    from ..analysis.accuracy import PARAMETERS, nominal
    from ..identify.calibration import is_angle

    if truth is not None:
        instance("truth", truth, Robot)
    rows = {name: {name: 1.0} for name in result.parameters} | result.differences()
    held = {name for u in result.unidentifiable for name in u.held}
    estimates = np.array([result.estimate_of(c) for c in rows.values()]).reshape(-1, 2)

    def values(xi: FloatArray) -> FloatArray:
        return np.array([sum(k * float(xi[PARAMETERS.index(name)]) for name, k in c.items()) for c in rows.values()])

    start = values(result.start)
    return CalibrationPlot(
        result.p_measured, result.residuals(False), result.residuals(), result.sigma, tuple(rows),
        estimates[:, 0] - start, estimates[:, 1], None if truth is None else values(nominal(truth)) - start,
        np.array([is_angle(name) for name in rows]),
        np.array([len(c) == 1 and name in held for name, c in rows.items()]),
        tuple(u.describe() for u in result.unidentifiable))


#: The label of a length in a unit other than m (the title names the unit).
OTHER_UNIT = "length unit"


def _scales(unit: str) -> tuple[tuple[float, str], tuple[float, str]]:
    """(factor, label) of a robot length in large (mm) and small (µm) figures: m is rescaled, any other
    unit is shown as it is, labelled OTHER_UNIT."""
    return ((1e3, "mm"), (1e6, "µm")) if unit == "m" else ((1.0, OTHER_UNIT), (1.0, OTHER_UNIT))


def _title(text: str, unit: str) -> str:
    """A figure's title; for a unit other than m, a line naming it, wrapped to the figure's width."""
    import textwrap

    return text if unit == "m" else text + "\n" + textwrap.fill(f"({OTHER_UNIT}: {unit})", 130)


def _symmetric(ax: Any, values: FloatArray) -> None:
    """y limits symmetric about 0 (so that twin axes share their zero), with a margin."""
    top = 1.15 * float(np.max(np.abs(values))) if np.size(values) and np.max(np.abs(values)) > 0 else 1.0
    ax.set_ylim(-top, top)


def _residual_figure(data: CalibrationPlot, unit: str, title: str) -> Any:
    """3 × 3 panels: residual component (row) against pose coordinate (column), before on the left
    axes (grey, large unit), after on twin right axes (blue, small unit) with the ±2σ band; a row's
    panels have the same limits (the same values), so that they compare."""
    plt = pyplot()
    (big, big_unit), (small, small_unit) = _scales(unit)
    fig, axes = plt.subplots(3, 3, figsize=(11.0, 8.4), dpi=110, sharex="col", layout="constrained")
    twins = [[ax.twinx() for ax in row] for row in axes]
    for a in range(3):
        for j in range(3):
            ax, twin = axes[a, j], twins[a][j]
            x = data.p[:, j]
            twin.axhspan(-2 * small * data.sigma[a], 2 * small * data.sigma[a], color="C0", alpha=0.12, lw=0,
                         label=f"±2σ of the measurements (σ per axis, {small_unit}, right axis)")
            ax.plot(x, big * data.before[:, a], "o", mfc="none", color="0.45", ms=5,
                    label=f"before calibration ({big_unit}, left axis)")
            twin.plot(x, small * data.after[:, a], "o", color="C0", ms=4,
                      label=f"after calibration ({small_unit}, right axis)")
            ax.axhline(0, color="0.7", lw=0.8, zorder=0)
            _symmetric(ax, big * data.before[:, a])
            _symmetric(twin, small * np.concatenate([data.after[:, a], 2 * data.sigma[a:a + 1]]))
            ax.set_zorder(twin.get_zorder() + 1)  # the hollow before-markers above the band
            ax.patch.set_visible(False)
            ax.tick_params(axis="y", colors="0.35", labelleft=j == 0)
            twin.tick_params(axis="y", colors="C0", labelright=j == 2)
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel(f"e{AXES[a]} before ({big_unit})", color="0.35")
            if j == 2:
                twin.set_ylabel(f"e{AXES[a]} after ({small_unit})", color="C0")
            if a == 2:
                ax.set_xlabel(f"measured platform {AXES[j]} ({'m' if unit == 'm' else OTHER_UNIT})")
    handles = [h for ax in (axes[0, 0], twins[0][0]) for h in ax.get_legend_handles_labels()[0]]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle(_title(title, unit), fontsize=10)
    return fig


def _parameter_figure(data: CalibrationPlot, unit: str, title: str) -> Any:
    """Identified − nominal of each entry with ±2 standard errors, truth − nominal beside it; with a
    truth, a second row: identified − truth with ±2 standard errors (lengths left, angles right)."""
    plt = pyplot()
    (big, big_unit), (small, small_unit) = _scales(unit)
    groups = [(~data.angle, big, big_unit, small, small_unit, "lengths"),
              (data.angle, 1e3, "mrad", 1e6, "µrad", "angles")]
    groups = [g for g in groups if g[0].any()]
    rows = 1 if data.truth is None else 2
    fig, axes = plt.subplots(rows, len(groups), figsize=(11.0, 4.2 * rows + 0.6), dpi=110, squeeze=False,
                             width_ratios=[max(int(g[0].sum()), 3) for g in groups], layout="constrained")
    for col, (chosen, top_scale, top_unit, low_scale, low_unit, what) in enumerate(groups):
        index = np.flatnonzero(chosen)
        x = np.arange(len(index))
        gauge = data.gauge[index]
        panels = [(axes[0, col], top_scale, top_unit, data.change[index], "identified − nominal")]
        if data.truth is not None:
            panels.append((axes[1, col], low_scale, low_unit, data.change[index] - data.truth[index],
                           "identified − truth"))
        for row, (ax, scale, shown, values, quantity) in enumerate(panels):
            for i in x[gauge]:
                ax.axvspan(i - 0.45, i + 0.45, color="0.88", lw=0, zorder=0,
                           label=None if i != x[gauge][0] else
                           f"gauge-dependent: {', '.join(data.held)} held at the start (only r_k − R_k is "
                           "identifiable)")
            # a gauge-dependent value estimates no truth: only its change from the start is drawn
            shown_at = x if row == 0 else x[~gauge]
            ax.errorbar(shown_at, scale * values[shown_at], 2 * scale * data.std_error[index][shown_at], fmt="o",
                        color="C0", ms=5, capsize=3, elinewidth=1.2, label="identified, ±2 standard errors")
            if row == 1:
                for i in x[gauge]:
                    ax.text(i, 0, "not identifiable", rotation=90, ha="center", va="center", fontsize=7,
                            color="0.35")
            if row == 0 and data.truth is not None:
                ax.plot(x, scale * data.truth[index], "x", color="C3", ms=8, mew=2, label="truth − nominal")
            ax.axhline(0, color="0.5", lw=0.8, zorder=1)
            ax.set_xticks(x, [data.names[i].replace(" - ", " − ") for i in index], rotation=60, fontsize=8)
            ax.set_xlim(-0.6, len(index) - 0.4)
            ax.set_ylabel(f"{what}: {quantity} ({shown})")
            ax.grid(True, axis="y", alpha=0.3)
    seen: dict[str, Any] = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, h)
    fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncol=2, fontsize=8)
    fig.suptitle(_title(title, unit), fontsize=10)
    return fig


def calibration_figures(result: "Calibration", paths: Mapping[str, Path], unit: str = "m",
                        truth: Robot | None = None) -> list[Path]:
    """The figures FIGURES names at `paths` (present.plots.figure_paths, checked); returns the paths written.

    Parameters
    ----------
    result : identify.calibration.Calibration
        A calibration's result.
    paths : mapping
        The path of each of FIGURES.
    unit : str
        The robot's length unit: "m" is drawn in mm and µm, any other as it is (named in the titles).
    truth : Robot, optional
        The robot the measurements were simulated from: its parameters are drawn beside the
        identified ones, and the identified ones' errors against it.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InputError
        If `truth` is not a Robot or a file cannot be written.
    """
    data = calibration_plot(result, truth)
    (big, big_unit), (small, small_unit) = _scales(unit)
    rms = f"RMS |e| {big * result.rms(False):.4g} {big_unit} before, {small * result.rms():.4g} {small_unit} after"
    save_figure(_residual_figure(data, unit, f"Position residuals (measured − model) at the {len(data.p)} measured "
                                             f"poses, per axis, against the pose\n{rms}"), paths[FIGURES[0]])
    save_figure(_parameter_figure(data, unit, f"{len(result.parameters)} parameters identified (rank "
                                              f"{result.rank}), χ²/dof = {result.residual_variance:.3g}: the "
                                              "change from the nominal" + ("" if truth is None else
                                                                           ", and the error against the truth")),
                paths[FIGURES[1]])
    return [paths[name] for name in FIGURES]
