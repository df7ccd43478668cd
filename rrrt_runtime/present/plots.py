"""Figures as PNG files (matplotlib, no screen needed): the thesis's figures 3-4..3-9 and 3-11 (on
the thesis circle only: other motions' figures carry no thesis numbers) and the others."""
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Literal

from rrrt_runtime._generated.layout import LEGS

from ..core.files import atomic_write, check_output_directory
from ..core.types import FloatArray, StrPath

if TYPE_CHECKING:  # matplotlib, NumPy and the layers below are imported on first drawing
    import numpy as np
    from matplotlib.axes import Axes
    from matplotlib.collections import QuadMesh
    from matplotlib.colorbar import Colorbar
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patheffects import AbstractPathEffect
    from numpy.typing import ArrayLike, NDArray

    from ..analysis.forward import Simulation
    from ..analysis.sizing import Sizing
    from ..analysis.structure import LinkLoads, Loads, TrajectoryDeflection
    from ..analysis.workspace import Box, Cylinder, WorkspaceResult
    from ..design.optimize import GridPoint
    from ..design.plan import PlanResult
    from ..model.drives import MotorOutputs
    from ..model.dynamics import DynamicsResult
    from ..model.robot import Drive
    from ..model.trajectory import Trajectory

#: A curve for plot_curves: (x, y, label, matplotlib's line style keywords).
Curve = tuple["ArrayLike", "ArrayLike", str, dict[str, Any]]
#: A platform track for path_figure: (t, p (N, 3) m, label, line style keywords).
Track = tuple[FloatArray, FloatArray, str, dict[str, Any]]
#: Where a figure goes, by its file name (the caller decides about overwriting).
Destination = Callable[[str], StrPath]

#: Thesis figure numbers of the torque and power plots of legs 1..3.
TORQUE_FIGURES = ("3-4", "3-5", "3-6")
POWER_FIGURES = ("3-7", "3-8", "3-9")
ENERGY_FIGURE = "fig3-11_energy.png"
#: The energy figure of any other design problem than the thesis's (L3 on its circle).
PLAIN_ENERGY_FIGURE = "energy.png"


def is_thesis_circle(trajectory: "Trajectory") -> bool:
    """Whether `trajectory` is the thesis's circle of chapter 3 (its figures' motion), at any sampling."""
    import numpy as np

    from ..model.trajectory import circle

    if trajectory.name != "circle":
        return False
    thesis = circle(samples=len(trajectory.t))
    return bool(np.allclose(trajectory.t, thesis.t, rtol=0, atol=1e-12)
                and np.allclose(trajectory.p, thesis.p, rtol=0, atol=1e-12))


def _dynamics_figures(thesis: bool) -> list[tuple[str, str, str, int]]:
    """(file name, title's first words, quantity, leg index) of the six torque and power figures."""
    return [(f"fig{figs[k]}_{quantity}_leg{k + 1}.png" if thesis else f"{quantity}_leg{k + 1}.png",
             f"Fig. {figs[k]}: drive" if thesis else "Drive", quantity, k)
            for k in range(LEGS) for quantity, figs in (("torque", TORQUE_FIGURES), ("power", POWER_FIGURES))]


def dynamics_figure_names(trajectory: "Trajectory | None" = None) -> list[str]:
    """The torque and power figures' file names: the thesis's numbers only for its circle (the default)."""
    return [name for name, *_ in _dynamics_figures(trajectory is None or is_thesis_circle(trajectory))]


def energy_figure_name(trajectories: Sequence["Trajectory"], parameter: str) -> str:
    """ENERGY_FIGURE for the thesis's problem (L3 over its circle alone), else PLAIN_ENERGY_FIGURE."""
    thesis = parameter == "L3" and len(trajectories) == 1 and is_thesis_circle(trajectories[0])
    return ENERGY_FIGURE if thesis else PLAIN_ENERGY_FIGURE


#: Curves closer than this share of their values' range coincide on the figure (less than a line's
#: width apart at the figures' sizes).
COINCIDENT = 1e-3


def plot_curves(ax: "Axes", curves: Sequence[Curve]) -> list["Line2D"]:
    """Draw `curves`, (x, y, label, style) each, on `ax`. One that coincides with an earlier curve
    (within COINCIDENT: legs 2 and 3 on a path symmetric about the x axis, zero loads) would hide
    under it: it is drawn on top dashed (a marker-only one hollow), offset so several copies all
    show, and its label says which curve it equals, e.g. "leg 3 (= leg 2)". Returns the Line2D artists."""
    import numpy as np

    data = [(np.asarray(x, dtype=float), np.asarray(y, dtype=float)) for x, y, _, _ in curves]
    tol = [COINCIDENT * (max(float(np.nanmax(d[a])) for d in data) - min(float(np.nanmin(d[a])) for d in data))
           for a in (0, 1)]

    def same(a: tuple[FloatArray, FloatArray], b: tuple[FloatArray, FloatArray]) -> bool:
        return all(u.shape == v.shape and np.allclose(u, v, rtol=0, atol=e, equal_nan=True)
                   for u, v, e in zip(a, b, tol))

    lines: list["Line2D"] = []
    copies: dict[int, int] = {}  # curve index -> copies of it drawn so far
    for j, ((x, y), (_, _, label, style)) in enumerate(zip(data, curves)):
        root = next((i for i in range(j) if same(data[i], (x, y))), None)
        style = dict(style)
        if root is not None:
            m = copies[root] = copies.get(root, 0) + 1
            if style.get("ls", style.get("linestyle", "-")) in ("", "none", "None"):
                style.update(mfc="none", ms=style.get("ms", 4) + 2 * m)
            else:
                style.pop("linestyle", None)
                style.update(ls=(4 * (m - 1), (4, 4 * m)), zorder=2.5 + m)
            label = f"{label} (= {curves[root][2]})"
        lines.append(ax.plot(x, y, label=label, **style)[0])
    return lines


def figure_paths(directory: StrPath, names: Sequence[str], force: bool) -> dict[str, Path]:
    """Paths for `names` in the figure directory, checked before anything is drawn
    (files.check_output_directory: created with its missing parents; an existing file is replaced
    only with `force`)."""
    paths = check_output_directory(directory, names, force)
    return dict(zip(names, paths))


def save_figure(fig: "Figure", path: StrPath) -> Path:
    """Draw `fig` into `path` whole or not at all (files.atomic_write), then free it."""
    plt = pyplot()
    try:
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, format="png")
    finally:
        plt.close(fig)
    return Path(path)


def pyplot() -> ModuleType:
    """matplotlib.pyplot on the Agg backend (files only: no display is needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def dynamics_figures(result: "DynamicsResult", directory: Destination) -> list[Path]:
    """Torque and power of each leg against time (names: dynamics_figure_names); returns the paths.

    `directory` is a callable name -> Path (so the caller decides about overwriting).
    """
    plt = pyplot()
    t = result.trajectory.t
    paths = []
    for name, heading, quantity, k in _dynamics_figures(is_thesis_circle(result.trajectory)):
        unit, values, symbol = (("N·m", result.values["tau"], "τ") if quantity == "torque"
                                else ("W", result.values["power"], "P"))
        fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
        ax.plot(t, values[:, k], color="C0")
        ax.axhline(0, color="0.6", lw=0.8, zorder=1)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(f"{quantity} {symbol}{k + 1} ({unit})")
        ax.set_title(f"{heading} {quantity} of leg {k + 1} — {result.trajectory.name}")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        paths.append(save_figure(fig, directory(name)))
    return paths


def energy_figure(grid: Sequence["GridPoint"], optimum: tuple[float, float], parameter: str, metric: str, unit: str,
                  path: StrPath, thesis_claim: float | None = None) -> Path:
    """Energy against the design parameter, infeasible ranges shaded, optimum marked; with the
    thesis's claimed optimum `thesis_claim` (its problem: energy_figure_name) it is the thesis's Fig. 3-11."""
    ratio = parameter == "gear_ratio"  # the only design parameter that is not a length
    import numpy as np

    plt = pyplot()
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
    ax.plot([optimum[0]], [optimum[1]], "o", color="C3", label=f"optimum {parameter} = {optimum[0]:.4f}{'' if ratio else ' m'}")
    if thesis_claim is not None:
        ax.axvline(thesis_claim, color="C2", ls="--", lw=1, label=f"thesis's claim {thesis_claim} m")
    ax.set_xlabel("gear ratio (motor turns per joint turn)" if ratio else f"{parameter} (m)")
    ax.set_ylabel(f"{metric} energy over the trajectory ({unit})")
    ax.set_title(f"Energy against {parameter}" if thesis_claim is None else f"Fig. 3-11: energy against {parameter}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


MOTOR_FIGURE = "motor_operating_points.png"


def motor_envelope(drive: "Drive", motor_samples: "MotorOutputs") -> tuple[float, float]:
    """(speed, torque) half-widths of the drive's envelope: its peak (else rated) torque up to its
    maximum speed; a rating the drive lacks is replaced by the samples' extreme."""
    import numpy as np

    torque = drive.peak_torque or drive.rated_torque or float(np.abs(motor_samples.motor_torque).max())
    return drive.max_speed or float(np.abs(motor_samples.motor_speed).max()), torque


def motor_figure(sizing: "Sizing", motor_samples: "MotorOutputs", path: StrPath) -> Path:
    """The motors' operating points over the cycle on the torque–speed plane, one colour per leg,
    within the drive's continuous (rated torque) and peak limits up to its maximum speed: on the left
    the whole envelope, on the right the points framed by themselves with the limits they come near.

    motor_samples: MotorOutputs of the cycle (motor_torque, motor_speed: (N, 3))."""
    import numpy as np

    plt = pyplot()
    drive: Drive = sizing.robot.drive  # type: ignore[assignment]  # a Sizing's robot has one (DIRECT_DRIVE if not)
    speed, torque = motor_envelope(drive, motor_samples)
    fig, (whole, zoom) = plt.subplots(1, 2, figsize=(12, 5.2), dpi=120, layout="constrained")
    w, tau = motor_samples.motor_speed, motor_samples.motor_torque
    span = np.array([[w.min(), w.max()], [tau.min(), tau.max()]])
    pad = 0.08 * np.maximum(span[:, 1] - span[:, 0], 1e-3 * np.array([speed, torque]))
    for ax in (whole, zoom):
        # legs 2 and 3 often share their duty by symmetry: distinct markers keep both visible
        plot_curves(ax, [(w[:, k], tau[:, k], f"leg {k + 1}",
                          {"marker": marker, "ls": "", "ms": size, "color": f"C{k}", "mew": 0.8, "alpha": 0.8,
                           "mfc": "none" if marker == "o" else f"C{k}"})
                         for k, (marker, size) in enumerate(((".", 3), ("o", 5), ("x", 4)))])
        for name, style in (("rated_torque", "--"), ("peak_torque", "-")):
            value = getattr(drive, name)
            if value is not None:
                label = f"{name.replace('_', ' ')} ±{value:g} N·m" + (f" up to {speed:g} rad/s" if drive.max_speed else "")
                ax.plot([-speed, speed, speed, -speed, -speed], [value, value, -value, -value, value], style,
                        color="0.3", lw=1, label=label)
        ax.axhline(0, color="0.7", lw=0.6, zorder=1)
        ax.axvline(0, color="0.7", lw=0.6, zorder=1)
        ax.set_xlabel("motor speed ω_m (rad/s)")
        ax.set_ylabel("motor torque τ_m (N·m)")
        ax.grid(True, alpha=0.3)
    whole.set_xlim(-1.1 * speed, 1.1 * speed)
    whole.set_ylim(-1.15 * torque, 1.15 * torque)
    lo, hi = span[:, 0] - pad, span[:, 1] + pad
    zoom.set_xlim(lo[0], hi[0])
    zoom.set_ylim(lo[1], hi[1])
    whole.add_patch(plt.Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False, ec="C3", lw=1,
                                  label="right: the operating points' frame"))
    whole.set_title("the drive's envelope", fontsize=9)
    rms = ", ".join(f"{m.rms_torque:.3g}" for m in sizing.motors)
    zoom.set_title(f"the operating points (RMS torque of legs 1, 2, 3: {rms} N·m)", fontsize=9)
    fig.legend(handles=whole.get_legend_handles_labels()[0], loc="outside lower center", ncol=3, fontsize=8,
               frameon=False)
    fig.suptitle(f"Motor operating points over the cycle, gear ratio {drive.gear_ratio:g}", fontsize=10)
    return save_figure(fig, path)


PLAN_FIGURES = ("plan_path.png", "plan_profiles.png")
#: The demo's planning figures: PLAN_FIGURES of the energy- and of the time-optimal pick-and-place.
DEMO_PLAN_FIGURES = {goal: {name: f"pick_and_place_{goal}_{name}" for name in PLAN_FIGURES}
                     for goal in ("energy", "time")}


def path_figure(tracks: Sequence[Track], title: str, path: StrPath, marks: "ArrayLike | None" = None,
                marks_label: str = "waypoints") -> Path:
    """A platform path seen from above (x, y at one scale) and its height z against time, beside each
    other: a move in a plane with a small lift, flat in any 3-D view, reads on both. `tracks`:
    (t, p (N, 3) in m, label, style) each; the points `marks` (M, 3), if given, are marked on the top view."""
    import numpy as np

    plt = pyplot()
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.6), dpi=120, layout="constrained",
                                    gridspec_kw={"width_ratios": (1, 1.3)})
    plot_curves(top, [(p[:, 0], p[:, 1], label, style) for _, p, label, style in tracks])
    plot_curves(side, [(t, p[:, 2], label, style) for t, p, label, style in tracks])
    if marks is not None:
        W = np.asarray(marks)
        top.plot(W[:, 0], W[:, 1], "o", color="C3", mfc="none", ms=7, mew=1.5, label=marks_label)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title("top view (one scale on x and y)", fontsize=9)
    side.set_xlabel("time t (s)")
    side.set_ylabel("height z (m)")
    side.set_title("height against time", fontsize=9)
    for ax in (top, side):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def plan_figures(result: "PlanResult", paths: Mapping[str, StrPath]) -> list[Path]:
    """The planned platform path against the cycloidal reference's (path_figure), and the speed and
    drive torque profiles of both; `paths` maps PLAN_FIGURES names to files. Returns the paths written."""
    import numpy as np

    from ..design.plan import reference
    from ..model.dynamics import inverse_dynamics

    plt = pyplot()
    planned = result.resample(400)
    ref = reference(result.problem, planned.t)
    goal = "time-optimal" if result.problem.time_optimal else f"least {result.problem.metric} energy"
    heading = f"planned motion ({goal}, {result.duration:.4g} s) against cycloidal moves through the same waypoints"
    path_figure([(ref.t, ref.p, "cycloidal reference", {"ls": "--", "color": "0.5"}),
                 (planned.t, planned.p, "planned", {"color": "k"})],
                f"Platform path: {heading}", paths[PLAN_FIGURES[0]], result.problem.waypoints)

    robot = result.problem.robot
    fig, (speed, *torques) = plt.subplots(3, 1, figsize=(7.2, 8.4), dpi=120, sharex=True, layout="constrained")
    bound = result.problem.max_torque
    for ax, tr, label, style in ((torques[0], planned, "planned", {"color": "k"}),
                                 (torques[1], ref, "cycloidal", {"ls": "--", "color": "0.5"})):
        speed.plot(tr.t, np.linalg.norm(tr.pd, axis=1), label=label, **style)
        tau = inverse_dynamics(robot, tr).values["tau"]
        plot_curves(ax, [(tr.t, tau[:, k], f"leg {k + 1}", {"color": f"C{k}"}) for k in range(LEGS)])
        if bound is not None and robot.drive is None:  # with a drive it bounds the motor's torque, not τ
            for sign in (1, -1):
                ax.axhline(sign * bound, color="k", lw=0.8, ls=":", label=f"bound ±{bound:g} N·m" if sign > 0 else None)
        ax.set_ylabel(f"{label}: drive torque τ (N·m)")
    speed.set_ylabel("platform speed |ṗ| (m/s)")
    torques[1].set_xlabel("time t (s)")
    for ax in (speed, *torques):
        ax.legend(fontsize=8, ncol=2)
        ax.grid(True, alpha=0.3)
    fig.suptitle(heading[0].upper() + heading[1:], fontsize=10)
    save_figure(fig, paths[PLAN_FIGURES[1]])
    return [Path(paths[name]) for name in PLAN_FIGURES]


#: Figures of `rrrt workspace --plot`.
WORKSPACE_FIGURES = ("workspace_slices_z.png", "workspace_slice_xz.png", "workspace_3d.png",
                     "workspace_dexterity.png")
#: Grid points per side of a workspace slice.
SLICE_POINTS = 241
#: Marker colour and label of each singularity kind on the slices.
SINGULAR_STYLE = {"inverse": ("k", "inverse (leg stretched/folded, |y_k| = L3)"),
                  "direct": ("C3", "direct (det dF/dp = 0)"),
                  "constraint": ("C0", "constraint (Hooke axes coplanar)")}


def workspace_figure_names() -> list[str]:
    return list(WORKSPACE_FIGURES)


def _slice(result: "WorkspaceResult", U: FloatArray, V: FloatArray, plane: float | Literal["xz"]
           ) -> tuple["NDArray[np.bool_]", FloatArray, dict[str, "NDArray[np.bool_]"]]:
    """Measures on a plane grid (U, V in the plane's coordinates): (inside, kappa, singular masks)."""
    import numpy as np

    from ..analysis.workspace import KINDS, measures, singular_mask

    zeros = np.zeros_like(U)
    P = np.stack([U, zeros, V] if plane == "xz" else [U, V, zeros + plane], axis=-1).reshape(-1, 3)
    m = measures(result.robot, P, result.wrist, result.elbow)
    inside = (m.reachable & (P[:, 2] >= 0)).reshape(U.shape)
    kappa = np.where(inside, m.kappa.reshape(U.shape), np.nan)
    singular = {kind: singular_mask(inside, m.measure(kind).reshape(U.shape)) for kind in KINDS}
    return inside, kappa, singular


#: The line of κ = K (the bound of the usable workspace): white, outlined so it shows on any colour.
BOUND_STYLE: dict[str, Any] = {"color": "w", "lw": 1.3}


def _outlined() -> list["AbstractPathEffect"]:
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=2.6, foreground="k")]


def _kappa_handles(bound: float) -> list["Line2D"]:
    """Legend entries of the κ slices: the singular points by kind, the bound's contour."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], marker="o", ls="", color=SINGULAR_STYLE[k][0], label=SINGULAR_STYLE[k][1])
               for k in SINGULAR_STYLE]
    return handles + [Line2D([], [], **BOUND_STYLE, path_effects=_outlined(), label=f"κ = K = {bound:g} (the bound)")]


def _kappa_colorbar(fig: "Figure", mesh: "QuadMesh", bound: float, **where: Any) -> "Colorbar":
    """The κ colour bar with the bound K marked as on the slices."""
    bar = fig.colorbar(mesh, **where, label=f"condition number κ of J (log scale); line: K = {bound:g}", extend="max")
    bar.ax.axhline(bound, **BOUND_STYLE, path_effects=_outlined())
    return bar


def _heights(lo: FloatArray, hi: FloatArray) -> FloatArray:
    """The heights of a vertical slice: W+'s z range and a margin, not below the base plane."""
    import numpy as np

    margin = 0.05 * (hi[2] - lo[2])
    return np.linspace(max(0.0, lo[2] - margin), hi[2] + margin, SLICE_POINTS)


def _kappa_panel(ax: "Axes", U: FloatArray, V: FloatArray, kappa: FloatArray,
                 singular: Mapping[str, "NDArray[np.bool_]"], norm: "Normalize", label_u: str, label_v: str, title: str,
                 bound: float) -> "QuadMesh":
    """A slice coloured by κ, the singular points by kind, and the contour κ = bound."""
    import numpy as np

    values = np.ma.masked_invalid(kappa)
    mesh = ax.pcolormesh(U, V, values, norm=norm, cmap="viridis", shading="auto")
    if values.count() and values.min() < bound < values.max():
        ax.contour(U, V, values, levels=[bound], colors=BOUND_STYLE["color"], linewidths=BOUND_STYLE["lw"]).set(
            path_effects=_outlined())
    for kind, mask in singular.items():
        colour, label = SINGULAR_STYLE[kind]
        ax.scatter(U[mask], V[mask], s=1.5, color=colour, lw=0, label=label)
    ax.set_xlabel(label_u)
    ax.set_ylabel(label_v)
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    return mesh


def workspace_figures(result: "WorkspaceResult", directory: Destination, unit: str) -> list[Path]:
    """Slices coloured by κ with the singular points and the usable cylinder, a 3-D view of the
    boundary of W+, and a histogram of 1/κ (names: workspace_figure_names); returns the paths.

    `directory` is a callable name -> Path (so the caller decides about overwriting).
    """
    import numpy as np
    from matplotlib.colors import LogNorm
    from matplotlib.lines import Line2D

    plt = pyplot()
    lo, hi = result.bounds
    half = max(np.abs(lo[:2]).max(), np.abs(hi[:2]).max()) * 1.05
    u = np.linspace(-half, half, SLICE_POINTS)
    kappa_all = result.kappa[result.inside]
    finite = kappa_all[np.isfinite(kappa_all)]
    # κ beyond 10 K is near a singularity: one colour there keeps the usable range readable.
    norm = LogNorm(vmin=max(1.0, finite.min()), vmax=10 * result.max_condition)
    cyl = result.cylinder
    cyl_label = (f"usable cylinder (κ ≤ {result.max_condition:g})" if cyl else None)
    paths = []

    # horizontal slices
    zs = lo[2] + (hi[2] - lo[2]) * np.array([0.2, 0.4, 0.6, 0.8])
    fig, axes = plt.subplots(2, 2, figsize=(9.5, 9.4), dpi=120, layout="constrained")
    U, V = np.meshgrid(u, u, indexing="ij")
    K = result.max_condition
    for ax, z in zip(axes.ravel(), zs):
        inside, kappa, singular = _slice(result, U, V, float(z))
        mesh = _kappa_panel(ax, U, V, kappa, singular, norm, f"x ({unit})", f"y ({unit})", f"z = {z:.4g} {unit}", K)
        if cyl and cyl.z_min <= z <= cyl.z_max:
            t = np.linspace(0, 2 * np.pi, 200)
            ax.plot(cyl.radius * np.cos(t), cyl.radius * np.sin(t), "--", color="C1", lw=1.5)
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
    handles = _kappa_handles(K)
    if cyl:
        handles.append(Line2D([], [], ls="--", color="C1", label=cyl_label))
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    _kappa_colorbar(fig, mesh, K, ax=axes, shrink=0.8)
    fig.suptitle(f"W+ of {result.robot.name}: horizontal slices coloured by κ; singular points by kind")
    path = Path(directory(WORKSPACE_FIGURES[0]))
    save_figure(fig, path)
    paths.append(path)

    # vertical slice through the axis, plane y = 0
    w = _heights(lo, hi)
    U, W = np.meshgrid(u, w, indexing="ij")
    inside, kappa, singular = _slice(result, U, W, "xz")
    fig, ax = plt.subplots(figsize=(8, 6.2), dpi=120, layout="constrained")
    mesh = _kappa_panel(ax, U, W, kappa, singular, norm, f"x ({unit})", f"z ({unit})",
                        "vertical slice y = 0 through the base axis, coloured by κ", K)
    handles = _kappa_handles(K)
    if cyl:
        ax.add_patch(plt.Rectangle((-cyl.radius, cyl.z_min), 2 * cyl.radius, cyl.z_max - cyl.z_min, fill=False,
                                   ls="--", ec="C1", lw=1.5))
        handles.append(Line2D([], [], ls="--", color="C1", label=cyl_label))
    _kappa_colorbar(fig, mesh, K, ax=ax, shrink=0.8)
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"W+ of {result.robot.name}")
    path = Path(directory(WORKSPACE_FIGURES[1]))
    save_figure(fig, path)
    paths.append(path)

    # 3-D view of the boundary surface, whole and cut open at y = 0
    path = Path(directory(WORKSPACE_FIGURES[2]))
    _surface_figure(result, unit, cyl, cyl_label, path)
    paths.append(path)

    # histogram of the local dexterity
    dexterity = np.where(np.isfinite(kappa_all), 1 / kappa_all, 0.0)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    ax.hist(dexterity, bins=60, range=(0, 1), color="C0", label="grid points of W+")
    ax.axvline(result.gci, color="C3", lw=1.5, label=f"GCI = {result.gci:.4f}")
    ax.axvline(1 / result.max_condition, color="C1", ls="--", lw=1.5, label=f"1/K = {1 / result.max_condition:.3g}")
    ax.set_xlabel("local dexterity 1/κ (unit-free)")
    ax.set_ylabel("grid points")
    ax.set_title(f"Dexterity over W+ of {result.robot.name}")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    path = Path(directory(WORKSPACE_FIGURES[3]))
    save_figure(fig, path)
    paths.append(path)
    return paths


#: The six tetrahedra of a cube around its diagonal from corner 0 to corner 7 (corner 4i + 2j + k):
#: neighbouring cubes split their shared face alike, so the surface has no cracks.
_TETRAHEDRA = ((0, 1, 3, 7), (0, 3, 2, 7), (0, 2, 6, 7), (0, 6, 4, 7), (0, 4, 5, 7), (0, 5, 1, 7))


def marching_tetrahedra(values: "ArrayLike", origin: "ArrayLike", step: float, level: float = 0.5) -> FloatArray:
    """The closed surface values = level of a field sampled on the grid origin + step (i, j, k).

    values: (nx, ny, nz), above `level` inside; points beyond the grid count as outside. Every cube
    is split in six tetrahedra, each cut where its edges join an inside and an outside corner (by
    linear interpolation) by one or two triangles, turned to face outwards. Returns (T, 3, 3):
    triangles, vertices, xyz, counter-clockwise seen from outside (enclosed_volume needs that).
    """
    import numpy as np

    f = np.asarray(values, dtype=float) - level
    f = np.pad(f, 1, constant_values=min(f.min(), 0.0) - 1.0)
    origin = np.asarray(origin, dtype=float) - step
    corners = np.array([(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    n = np.array(f.shape) - 1
    values = np.stack([f[i:n[0] + i, j:n[1] + j, k:n[2] + k] for i, j, k in corners])
    cells = np.argwhere(values.min(axis=0) != values.max(axis=0))  # only cut cubes
    triangles = []
    for tetrahedron in _TETRAHEDRA:
        index = cells[:, None, :] + corners[list(tetrahedron)]  # (C, 4, 3)
        value = f[index[..., 0], index[..., 1], index[..., 2]]
        count = (value > 0).sum(axis=1)
        for inner in (1, 2, 3):
            chosen = count == inner
            if not chosen.any():
                continue
            order = np.argsort(value[chosen] <= 0, axis=1, kind="stable")  # inside corners first
            v = np.take_along_axis(value[chosen], order, 1)
            q = origin + step * np.take_along_axis(index[chosen], order[..., None], 1)

            def cut(a: int, b: int) -> FloatArray:
                w = (v[:, a] / (v[:, a] - v[:, b]))[:, None]
                return q[:, a] + w * (q[:, b] - q[:, a])

            if inner == 1:
                parts = [(cut(0, 1), cut(0, 2), cut(0, 3))]
            elif inner == 3:
                parts = [(cut(0, 3), cut(1, 3), cut(2, 3))]
            else:  # the quadrilateral between the two inside and the two outside corners
                parts = [(cut(0, 2), cut(0, 3), cut(1, 3)), (cut(0, 2), cut(1, 3), cut(1, 2))]
            outwards = q[:, inner:].mean(axis=1) - q[:, :inner].mean(axis=1)
            for part in parts:
                t = np.stack(part, axis=1)
                flip = np.einsum("ij,ij->i", np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), outwards) < 0
                t[flip] = t[flip][:, ::-1]
                triangles.append(t)
    return np.concatenate(triangles) if triangles else np.empty((0, 3, 3))


def enclosed_volume(triangles: "ArrayLike") -> float:
    """The volume a closed, outward-facing triangle surface encloses (divergence theorem)."""
    import numpy as np

    t = np.asarray(triangles)
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6)


def workspace_surface(result: "WorkspaceResult", stride: int = 1) -> FloatArray:
    """The boundary surface of W+ in the base frame, cut at the base plane z = 0 as W+ is: (T, 3, 3)
    triangles, by marching_tetrahedra on every `stride`-th grid point's inside flag, smoothed by a
    binomial filter [1, 2, 1]/4 along each axis (a surface through the edges' midpoints is a
    staircase of cells)."""
    import numpy as np

    from ..analysis.workspace import to_base

    step = stride * result.step
    field = result.inside[::stride, ::stride, ::stride].astype(float)
    field = np.pad(field, ((0, 0), (0, 0), (2, 0)), mode="edge")  # W+ goes on below z = 0: cut there below
    field = np.pad(field, 2)
    for axis in range(3):
        ends = [(1, 1) if a == axis else (0, 0) for a in range(3)]
        padded = np.pad(field, ends, mode="edge")
        field = (np.take(padded, range(0, field.shape[axis]), axis) + 2 * field
                 + np.take(padded, range(2, field.shape[axis] + 2), axis)) / 4
    origin = np.array([result.u[0], result.v[0], result.z[0]]) - step * np.array([2, 2, 4])
    T = marching_tetrahedra(field, origin, step)
    T = to_base(T.reshape(-1, 3)).reshape(T.shape)
    T[..., 2] = T[..., 2].clip(min=0.0)  # flattened onto the base plane: W+ holds only z ≥ 0
    return T


#: Triangles drawn at most in the 3-D view (matplotlib draws ~20 k per second): coarser grids beyond.
SURFACE_TRIANGLES = 60_000


def _surface_figure(result: "WorkspaceResult", unit: str, cyl: "Cylinder | None", cyl_label: str | None,
                    path: StrPath) -> Path:
    """W+ as its boundary surface, shaded, seen whole and cut open along the plane y = 0."""
    import numpy as np
    from matplotlib.colors import LightSource
    from matplotlib.ticker import MaxNLocator
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    plt = pyplot()
    stride = 1
    while True:
        T = workspace_surface(result, stride)
        if len(T) <= SURFACE_TRIANGLES or min(result.inside.shape) // (stride + 1) < 8:
            break
        stride += 1
    normals = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    shade = LightSource(azdeg=315, altdeg=45).shade_normals(normals, fraction=1.0)
    cmap = plt.get_cmap("plasma")
    z = T[..., 2].mean(axis=1)
    colours = cmap(0.15 + 0.7 * z / max(z.max(), 1e-300))
    colours[:, :3] *= (0.35 + 0.65 * shade)[:, None]
    lo, hi = T.reshape(-1, 3).min(axis=0), T.reshape(-1, 3).max(axis=0)
    fig = plt.figure(figsize=(12, 6), dpi=120)
    for n, (cut, title) in enumerate(((False, "whole"), (True, "cut open at y = 0 (the half y ≥ 0 drawn)"))):
        ax = fig.add_subplot(1, 2, n + 1, projection="3d", computed_zorder=False)
        keep = T[..., 1].mean(axis=1) >= 0 if cut else slice(None)
        # edges in the faces' colours: no seams between triangles
        ax.add_collection3d(Poly3DCollection(T[keep], facecolors=colours[keep], edgecolors=colours[keep],
                                             linewidths=0.3, zorder=1))
        if cyl:  # drawn over the surface that hides it
            t = np.linspace(0, np.pi if cut else 2 * np.pi, 60)
            for zc in (cyl.z_min, cyl.z_max):
                ax.plot(cyl.radius * np.cos(t), cyl.radius * np.sin(t), zc, color="C2", lw=1.5, zorder=5)
            for a in (np.linspace(0, np.pi, 5) if cut else np.linspace(0, 2 * np.pi, 8, endpoint=False)):
                ax.plot([cyl.radius * np.cos(a)] * 2, [cyl.radius * np.sin(a)] * 2, [cyl.z_min, cyl.z_max],
                        color="C2", lw=1, zorder=5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(0, hi[2])
        ax.set_box_aspect(hi - np.array([lo[0], lo[1], 0.0]))
        ax.view_init(elev=25 if not cut else 12, azim=-60 if not cut else -75)
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
        ax.set_zlabel(f"z ({unit})")
        ax.set_title(title, fontsize=9)
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(MaxNLocator(5))
    handles = [plt.Line2D([], [], color="C2", label=f"{cyl_label}, seen through the surface")] if cyl else []
    handles.append(plt.Rectangle((0, 0), 1, 1, color=cmap(0.6),
                                 label=f"boundary of W+ (volume {result.volume:.4g} {unit}³), shaded; colour: height z, dark low, light high"))
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"W+ of {result.robot.name}: its boundary surface (marching tetrahedra on the grid of W+)", fontsize=10)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.08, top=0.92, wspace=0.05)
    return save_figure(fig, path)


#: The report's region design: the optimum's workspace slices with the region drawn in.
REGION_FIGURE = "region_design_slices.png"


def region_figure(result: "WorkspaceResult", region: "Cylinder | Box", path: StrPath, unit: str, title: str) -> Path:
    """Two slices of the W+ of `result` (a WorkspaceResult) coloured by κ with the singular points:
    the vertical plane y = 0 and the horizontal plane through the middle of `region` (a
    workspace.Cylinder or Box), with the region's section drawn on both."""
    import numpy as np
    from matplotlib.colors import LogNorm

    from ..analysis.workspace import Cylinder

    plt = pyplot()
    lo, hi = result.bounds
    half = max(np.abs(lo[:2]).max(), np.abs(hi[:2]).max()) * 1.05
    u = np.linspace(-half, half, SLICE_POINTS)
    finite = result.kappa[result.inside & np.isfinite(result.kappa)]
    norm = LogNorm(vmin=max(1.0, finite.min()), vmax=10 * result.max_condition)
    z_lo, z_hi = (region.z_min, region.z_max) if isinstance(region, Cylinder) else (region.z0, region.z1)
    z_mid = 0.5 * (z_lo + z_hi)
    fig, (side, top) = plt.subplots(1, 2, figsize=(12, 5.6), dpi=120, layout="constrained")
    K = result.max_condition
    U, W = np.meshgrid(u, _heights(lo, hi), indexing="ij")
    _, kappa, singular = _slice(result, U, W, "xz")
    mesh = _kappa_panel(side, U, W, kappa, singular, norm, f"x ({unit})", f"z ({unit})",
                        "vertical slice y = 0 through the base axis", K)
    U, V = np.meshgrid(u, u, indexing="ij")
    _, kappa, singular = _slice(result, U, V, z_mid)
    _kappa_panel(top, U, V, kappa, singular, norm, f"x ({unit})", f"y ({unit})", f"horizontal slice z = {z_mid:.4g} {unit}",
                 K)
    style = dict(fill=False, ls="--", ec="C1", lw=2, label="prescribed region")
    if isinstance(region, Cylinder):
        side.add_patch(plt.Rectangle((-region.radius, z_lo), 2 * region.radius, z_hi - z_lo, **style))
        top.add_patch(plt.Circle((0.0, 0.0), region.radius, **style))
    else:
        if region.y0 <= 0 <= region.y1:  # the plane y = 0 cuts the box
            side.add_patch(plt.Rectangle((region.x0, z_lo), region.x1 - region.x0, z_hi - z_lo, **style))
        top.add_patch(plt.Rectangle((region.x0, region.y0), region.x1 - region.x0, region.y1 - region.y0, **style))
    top.set_xlim(-half, half)
    top.set_ylim(-half, half)
    fig.legend(handles=_kappa_handles(K) + [top.patches[-1]], loc="outside lower center", ncol=3, fontsize=8,
               frameon=False)
    fig.suptitle(title, fontsize=10)
    _kappa_colorbar(fig, mesh, K, ax=(side, top), shrink=0.9)
    return save_figure(fig, path)


SIMULATION_FIGURES = ("simulate_error.png", "simulate_torques.png", "simulate_path.png")


def simulation_figures(sim: "Simulation", paths: Mapping[str, StrPath]) -> list[Path]:
    """The tracking error against time, the applied drive torques, and the platform path against the
    reference (path_figure); `paths` maps SIMULATION_FIGURES names to files. Returns the paths written."""
    plt = pyplot()
    label = f"{sim.controller} on '{sim.trajectory.name}'"
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    ax.semilogy(sim.t, sim.error, color="C0", label="‖p − p_ref‖")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("tracking error (m)")
    ax.set_title(f"Tracking error, {label} (max {sim.max_error:.3g} m)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, paths[SIMULATION_FIGURES[0]])

    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    plot_curves(ax, [(sim.t, sim.tau[:, k], f"leg {k + 1}", {"color": f"C{k}"}) for k in range(LEGS)])
    ax.axhline(0, color="0.6", lw=0.8, zorder=1)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("drive torque τ (N·m)")
    ax.set_title(f"Applied drive torques, {label}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, paths[SIMULATION_FIGURES[1]])

    path_figure([(sim.t, sim.p_ref, "reference", {"ls": "--", "color": "0.4"}),
                 (sim.t, sim.p, "simulated", {"color": "C0"})],
                f"Platform path, {label}", paths[SIMULATION_FIGURES[2]], sim.p[:1], "start")
    return [Path(paths[name]) for name in SIMULATION_FIGURES]


ACCURACY_FIGURE = "accuracy_slice.png"


def slice_figure(x: "ArrayLike", y: "ArrayLike", values: "ArrayLike", z: float, unit: str, quantity: str, title: str,
                 path: StrPath, pose: FloatArray | None = None) -> Path:
    """A scalar map on the horizontal slice at height z: colour for `values` (ny, nx; NaN blank,
    outside the workspace or singular), labelled `quantity`, the pose marked if given."""
    import numpy as np

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 5.0), dpi=120)
    mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(values), shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=quantity)
    if pose is not None:
        ax.plot(pose[0], pose[1], "r+", ms=12, mew=2, label=f"pose ({pose[0]:.4g}, {pose[1]:.4g})")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel(f"platform x ({unit})")
    ax.set_ylabel(f"platform y ({unit})")
    ax.set_aspect("equal")
    ax.set_title(f"{title}, z = {z:.4g} {unit}\n(blank: outside the workspace or singular)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


STIFFNESS_FIGURE = "stiffness_slice.png"
DEFLECTION_FIGURE = "deflection.png"


def deflection_figure(result: "TrajectoryDeflection", name: str, path: StrPath) -> Path:
    """Quasi-static platform deflection (components and magnitude, µm) against time."""
    import numpy as np

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120, layout="constrained")
    curves = [(result.t, 1e6 * result.deflection[:, a], f"δ{axis}", {"color": f"C{a}"}) for a, axis in enumerate("xyz")]
    plot_curves(ax, curves + [(result.t, 1e6 * np.linalg.norm(result.deflection, axis=1), "|δ|",
                               {"color": "k", "ls": "--"})])
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("platform deflection (µm)")
    ax.set_title(f"Quasi-static deflection under the platform's inertial load — {name}", fontsize=10)
    fig.legend(fontsize=8, ncol=4, loc="outside lower center")
    ax.grid(True, alpha=0.3)
    return save_figure(fig, path)


STRESS_FIGURE = "link_stress.png"
DIAGRAM_FIGURE = "critical_link_diagrams.png"


def stress_figure(loads: "Loads", name: str, path: StrPath) -> Path:
    """The largest von Mises stress along each link against time, one panel per leg, yield marked."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7.6, 7.0), dpi=120, sharex=True, layout="constrained")
    for k, ax in enumerate(axes):
        plot_curves(ax, [(loads.t, link.von_mises.max(axis=1) / 1e6, f"link {link.link}", {"color": f"C{link.link - 1}"})
                         for link in loads.links if link.leg == k + 1])
        ax.set_ylabel(f"leg {k + 1}: σ_vm (MPa)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1))
    axes[-1].set_xlabel("time t (s)")
    fig.suptitle(f"Largest von Mises stress along each link — {name} (yield {loads.yield_strength / 1e6:.4g} MPa)",
                 fontsize=10)
    return save_figure(fig, path)


def diagram_figure(link: "LinkLoads", sample: int, t: float, path: StrPath) -> Path:
    """Internal forces and moments along a link at one sample (frame j)."""
    plt = pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.6), dpi=120, sharex=True)
    values = link.loads[sample]
    for ax, offset, labels in ((top, 0, ("axial N", "shear V_y", "shear V_z")),
                               (bottom, 3, ("torsion T", "bending M_y", "bending M_z"))):
        plot_curves(ax, [(link.s, values[:, offset + i], label, {"color": f"C{i}"}) for i, label in enumerate(labels)])
    top.set_ylabel("force (N)")
    bottom.set_ylabel("moment (N·m)")
    bottom.set_xlabel(f"position s along link {link.link} (m, from joint {link.link})")
    for ax in (top, bottom):
        ax.axhline(0, color="0.6", lw=0.8, zorder=1)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    top.set_title(f"Internal loads of leg {link.leg}, link {link.link} at t = {t:.4g} s (its worst instant)",
                  fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)
