"""Figures of a Pareto front (design.pareto.ParetoResult): the front, the designs' parallel
coordinates and the hypervolume history, as PNG files."""
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .plots import pyplot, save_figure

#: The figure files `pareto_figures` writes, in order.
FIGURES = ("pareto_front.png", "pareto_designs.png", "pareto_hypervolume.png")


def _short(name: str) -> str:
    """An objective in a few words: what is best of it (the GCI is maximised, the rest minimised)."""
    from ..model.energy import METRICS

    return ("GCI (the largest)" if name == "gci" else f"{name} energy (the least)" if name in METRICS
            else f"{name.replace('_', ' ')} (the {'largest' if name == 'frequency' else 'least'})")


def _label(result: Any, i: int) -> str:
    from ..design.pareto import objective_unit

    from ..model.energy import METRICS

    name = result.objectives[i]
    what = "−GCI" if name == "gci" else f"energy, {name} metric" if name in METRICS else name.replace("_", " ")
    currency = "" if result.catalogue is None else result.catalogue.currency
    return f"{what} ({objective_unit(name, currency)})"


def _front_axes(result: Any, ax: Any, i: int, j: int, optima: Mapping[str, ArrayLike] | None) -> None:
    """Objective j against objective i: the GA's last front, the polished front, the robot's own
    design and, for each objective, its optimum alone (`optima`, by name: every objective there) or
    else the front's least value of it."""
    ga = np.array([f for _, f in result.ga_front]).reshape(-1, len(result.objectives))
    front = np.array([p.objectives for p in result.front]).reshape(-1, len(result.objectives))
    ax.plot(ga[:, i], ga[:, j], "o", mfc="none", color="0.55", label="GA front (last generation)")
    order = np.argsort(front[:, i])
    ax.plot(front[order, i], front[order, j], "o-", color="C0", ms=4, label="polished front (IPOPT)")
    for k, (name, marker) in enumerate(zip(result.objectives, "s^vD")):
        if optima is not None:
            best, label = np.asarray(optima[name], dtype=float), f"single-objective optimum (IPOPT): {_short(name)}"
        elif len(front):
            best, label = front[np.argmin(front[:, k])], f"best {_short(name)} on the front"
        else:
            continue
        ax.plot(best[i], best[j], marker, color=f"C{k + 1}", ms=9, mfc="none", mew=2, label=label)
    if result.start is not None:
        ax.plot(result.start[i], result.start[j], "*", color="C3", ms=14, label="the robot's own design")
    ax.set_xlabel(_label(result, i))
    ax.set_ylabel(_label(result, j))
    ax.grid(True, alpha=0.3)


def pareto_figures(result: Any, paths: Mapping[str, Path], optima: Mapping[str, ArrayLike] | None = None
                   ) -> list[Path]:
    """The figures FIGURES names at `paths` (present.plots.figure_paths, checked); returns the paths written.

    Parameters
    ----------
    result : design.pareto.ParetoResult
        A Pareto search's result.
    paths : mapping
        The path of each of FIGURES.
    optima : mapping, optional
        For each objective (by name) every objective's value at its optimum alone (e.g. rrrt.optimize's),
        marked on the front in place of the front's least value of it.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    InputError
        If a file cannot be written.
    """
    plt = pyplot()
    k = len(result.objectives)
    names = result.problem.parameters
    # The front: one panel for two objectives, every pair (the projections) for three or four.
    pairs = [(i, j) for i in range(k) for j in range(i + 1, k)]
    cols = min(len(pairs), 3)
    rows = -(-len(pairs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 4.8 * rows), squeeze=False)
    for ax, (i, j) in zip(axes.flat, pairs):
        _front_axes(result, ax, i, j, optima)
    for ax in list(axes.flat)[len(pairs):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"Pareto front of robot {result.problem.robot.name} ({result.algorithm}, "
                 f"{len(result.front)} points)")
    fig.tight_layout()
    save_figure(fig, paths[FIGURES[0]])

    # Parallel coordinates: each design's parameters within their bounds (a catalogue's parts by their index
    # among the catalogue's), then its objectives within the front's range.
    front, catalogue = result.front, result.catalogue
    parts = [] if catalogue is None else [("motor", len(catalogue.motors)), ("gearbox", len(catalogue.gearboxes))]
    fig, ax = plt.subplots(figsize=(1.6 * (len(names) + len(parts) + k) + 2, 4.8))
    if front:
        X = np.array([[*p.x, *((p.motor, p.gearbox) if parts else ())] for p in front], dtype=float)
        F = np.array([p.objectives for p in front])
        lo = np.array([*result.problem.lower, *(0 for _ in parts)], dtype=float)
        hi = np.array([*result.problem.upper, *(max(n - 1, 1) for _, n in parts)], dtype=float)
        span = np.where(F.max(0) > F.min(0), F.max(0) - F.min(0), 1.0)
        values = np.hstack([(X - lo) / (hi - lo), (F - F.min(0)) / span])
        colour = plt.get_cmap("viridis")((F[:, 0] - F[:, 0].min()) / span[0])
        for row, c in zip(values, colour):
            ax.plot(range(values.shape[1]), row, "-o", color=c, ms=3, lw=1)
        sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(F[:, 0].min(), F[:, 0].max()))
        fig.colorbar(sm, ax=ax, label=_label(result, 0))
    labels = [f"{n} (m)\n[{lo:g}, {hi:g}]" if n != "gear_ratio" else f"{n} (1)\n[{lo:g}, {hi:g}]"
              for n, lo, hi in zip(names, result.problem.lower, result.problem.upper)]
    labels += [f"{part} (catalogue index)\n[0, {n - 1}]" for part, n in parts]
    labels += [f"{_label(result, i)}\nfront's range" for i in range(k)]
    ax.set_xticks(range(len(labels)), labels, fontsize=8)
    ax.set_ylabel("position within the range (1)")
    ax.set_ylim(-0.05, 1.05)
    ax.plot([], [], "-o", color="C0", ms=3, label="a polished front design (colour: its first objective)")
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Front designs: parameters within their bounds, objectives within the front's range", fontsize=10)
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, paths[FIGURES[1]])

    fig, ax = plt.subplots()
    generations = np.arange(1, len(result.hypervolume) + 1)
    ax.plot(generations, result.hypervolume, "o-", ms=3, label="GA front of each generation")
    ax.axhline(result.polished_hypervolume, color="C1", ls="--", label="polished front")
    units = " · ".join(f"{u}" for u in (_label(result, i).split(" (", 1)[1].rstrip(")") for i in range(k)))
    ax.set_xlabel("generation")
    ax.set_ylabel(f"hypervolume ({units})")
    ax.set_title("Hypervolume (reference: the first feasible nadir + 10 %)", fontsize=10)
    ax.legend()
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, paths[FIGURES[2]])
    return [paths[name] for name in FIGURES]
