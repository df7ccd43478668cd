"""Figures as PNG files (matplotlib, no screen needed): the thesis's figures 3-4..3-9 and 3-11."""
from pathlib import Path

from .errors import InputError
from .files import atomic_write, check_output

#: Thesis figure numbers of the torque and power plots of legs 1..3.
TORQUE_FIGURES = ("3-4", "3-5", "3-6")
POWER_FIGURES = ("3-7", "3-8", "3-9")
ENERGY_FIGURE = "fig3-11_energy.png"


def dynamics_figure_names():
    return [f"fig{figs[k]}_{quantity}_leg{k + 1}.png" for k in range(3)
            for quantity, figs in (("torque", TORQUE_FIGURES), ("power", POWER_FIGURES))]


def figure_paths(directory, names, force):
    """Paths for `names` in the figure directory, checked before anything is drawn
    (files.check_output): the directory is created if missing and must be writable, and an
    existing file is replaced only with `force`."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise InputError(f"figure directory {directory} exists and is not a directory; expected a directory")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the figure directory {directory}: {exc.strerror}") from None
    return {name: check_output(directory / name, overwrite=force) for name in names}


def _save(fig, path):
    """Draw `fig` into `path` whole or not at all (files.atomic_write), then free it."""
    plt = _pyplot()
    try:
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, format="png")
    finally:
        plt.close(fig)
    return Path(path)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def dynamics_figures(result, directory):
    """Torque and power of each leg against time (names: dynamics_figure_names); returns the paths.

    `directory` is a callable name -> Path (so the caller decides about overwriting).
    """
    plt = _pyplot()
    t = result.trajectory.t
    paths = []
    for k in range(3):
        for quantity, figs, unit, values in (("torque", TORQUE_FIGURES, "N·m", result.tau),
                                             ("power", POWER_FIGURES, "W", result.power)):
            fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
            ax.plot(t, values[:, k], color="C0")
            ax.axhline(0, color="0.6", lw=0.8)
            symbol = "τ" if quantity == "torque" else "P"
            ax.set_xlabel("time t (s)")
            ax.set_ylabel(f"{quantity} {symbol}{k + 1} ({unit})")
            ax.set_title(f"Fig. {figs[k]}: drive {quantity} of leg {k + 1} — {result.trajectory.name}")
            ax.grid(True, alpha=0.3)
            fig.tight_layout()
            paths.append(_save(fig, directory(f"fig{figs[k]}_{quantity}_leg{k + 1}.png")))
    return paths


def energy_figure(grid, optimum, parameter, metric, unit, path, thesis_claim=None):
    """Fig. 3-11: energy against the design parameter, infeasible ranges shaded, optimum marked."""
    import numpy as np

    plt = _pyplot()
    values = np.array([g.value for g in grid])
    energy = np.array([np.nan if g.energy is None else g.energy for g in grid])
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    ax.plot(values, energy, color="C0", label=f"{metric} energy (grid)")
    infeasible = ~np.array([g.feasible for g in grid])
    step = (values[-1] - values[0]) / max(len(values) - 1, 1)
    shaded = False
    for v, bad in zip(values, infeasible):
        if bad:
            ax.axvspan(v - step / 2, v + step / 2, color="0.85", lw=0, label=None if shaded else "infeasible")
            shaded = True
    ax.plot([optimum[0]], [optimum[1]], "o", color="C3", label=f"optimum {parameter} = {optimum[0]:.4f} m")
    if thesis_claim is not None:
        ax.axvline(thesis_claim, color="C2", ls="--", lw=1, label=f"thesis's claim {thesis_claim} m")
    ax.set_xlabel(f"{parameter} (m)")
    ax.set_ylabel(f"{metric} energy over the trajectory ({unit})")
    ax.set_title(f"Fig. 3-11: energy against {parameter}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
