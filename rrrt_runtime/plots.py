"""Figures as PNG files (matplotlib, no screen needed): the thesis's figures 3-4..3-9 and 3-11."""
from pathlib import Path

from .errors import InputError

#: Thesis figure numbers of the torque and power plots of legs 1..3.
TORQUE_FIGURES = ("3-4", "3-5", "3-6")
POWER_FIGURES = ("3-7", "3-8", "3-9")
ENERGY_FIGURE = "fig3-11_energy.png"


def dynamics_figure_names():
    return [f"fig{figs[k]}_{quantity}_leg{k + 1}.png" for k in range(3)
            for quantity, figs in (("torque", TORQUE_FIGURES), ("power", POWER_FIGURES))]


def figure_paths(directory, names, force):
    """Paths for `names` in --plot DIR, checked before anything is drawn: DIR is created if
    missing, and an existing file is replaced only with --force."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise InputError(f"figure directory {directory} exists and is not a directory; expected a directory")
    paths = [directory / name for name in names]
    blocked = [str(p) for p in paths if p.is_dir()]
    if blocked:
        raise InputError(f"{', '.join(blocked)} is a directory; expected a figure file name there")
    existing = [str(p) for p in paths if p.exists() or p.is_symlink()]
    if existing and not force:
        raise InputError(f"{', '.join(existing)} exist(s); not overwriting", topic="exists")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the figure directory {directory}: {exc.strerror}") from None
    return dict(zip(names, paths))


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
            path = Path(directory(f"fig{figs[k]}_{quantity}_leg{k + 1}.png"))
            fig.savefig(path)
            plt.close(fig)
            paths.append(path)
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
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


MOTOR_FIGURE = "motor_operating_points.png"


def motor_figure(sizing, motor_samples, path):
    """The motors' operating points over the cycle on the torque–speed plane, with the drive's
    continuous (rated torque) and peak limits up to its maximum speed; one colour per leg.

    motor_samples: MotorOutputs of the cycle (motor_torque, motor_speed: (N, 3))."""
    plt = _pyplot()
    drive = sizing.robot.drive
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
    # legs 2 and 3 often share their duty by symmetry: distinct markers keep both visible
    for k, (marker, size) in enumerate(((".", 3), ("o", 5), ("x", 4))):
        ax.plot(motor_samples.motor_speed[:, k], motor_samples.motor_torque[:, k], marker, ms=size, color=f"C{k}",
                mfc="none" if marker == "o" else f"C{k}", mew=0.8, alpha=0.8,
                label=f"leg {k + 1} (RMS {sizing.motors[k].rms_torque:.3g} N·m)")
    speed = drive.max_speed or float(abs(motor_samples.motor_speed).max())
    for name, style in (("rated_torque", "--"), ("peak_torque", "-")):
        value = getattr(drive, name)
        if value is not None:
            label = f"{name.replace('_', ' ')} ±{value:g} N·m"
            ax.plot([-speed, speed, speed, -speed, -speed], [value, value, -value, -value, value], style,
                    color="0.3", lw=1, label=label + (f", up to {speed:g} rad/s" if drive.max_speed else ""))
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set_xlabel("motor speed ω_m (rad/s)")
    ax.set_ylabel("motor torque τ_m (N·m)")
    ax.set_title(f"Motor operating points over the cycle, gear ratio {drive.gear_ratio:g}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


PLAN_FIGURES = ("plan_path.png", "plan_profiles.png")


def plan_figures(result, paths):
    """The planned platform path in 3-D against the cycloidal reference's, and the velocity and drive
    torque profiles of both; `paths` maps PLAN_FIGURES names to files. Returns the paths written."""
    import numpy as np

    from .dynamics import inverse_dynamics
    from .plan import reference

    plt = _pyplot()
    planned = result.resample(400)
    ref = reference(result.problem, planned.t)
    W = result.problem.waypoints
    fig = plt.figure(figsize=(6.4, 5.2), dpi=120)
    ax = fig.add_subplot(projection="3d")
    for tr, label, style in ((ref, "cycloidal reference", "--"), (planned, "planned", "-")):
        ax.plot(*(1000 * tr.p.T), style, label=label)
    ax.plot(*(1000 * W.T), "o", color="C3", label="waypoints")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.set_title(f"Planned platform path ({result.problem.metric} energy, {result.duration:.4g} s)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(paths[PLAN_FIGURES[0]])
    plt.close(fig)

    robot = result.problem.robot
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 6.0), dpi=120, sharex=True)
    for tr, label, style in ((ref, "cycloidal", "--"), (planned, "planned", "-")):
        top.plot(tr.t, np.linalg.norm(tr.pd, axis=1), style, label=f"{label}")
        tau = inverse_dynamics(robot, tr).tau
        for k in range(3):
            bottom.plot(tr.t, tau[:, k], style, color=f"C{k}", label=f"leg {k + 1}, {label}")
    top.set_ylabel("platform speed |ṗ| (m/s)")
    top.legend(fontsize=8)
    top.grid(True, alpha=0.3)
    bottom.set_xlabel("time t (s)")
    bottom.set_ylabel("drive torque τ (N·m)")
    bottom.legend(fontsize=7, ncol=2)
    bottom.grid(True, alpha=0.3)
    top.set_title("Planned motion against the cycloidal law")
    fig.tight_layout()
    fig.savefig(paths[PLAN_FIGURES[1]])
    plt.close(fig)
    return [Path(paths[name]) for name in PLAN_FIGURES]


ACCURACY_FIGURE = "accuracy_slice.png"


def slice_figure(x, y, values, z, unit, quantity, title, path, pose=None):
    """A scalar map on the horizontal slice at height z: colour for `values` (ny, nx; NaN blank,
    outside the workspace or singular), labelled `quantity`, the pose marked if given."""
    import numpy as np

    plt = _pyplot()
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
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


STIFFNESS_FIGURE = "stiffness_slice.png"
DEFLECTION_FIGURE = "deflection.png"


def deflection_figure(result, name, path):
    """Quasi-static platform deflection (components and magnitude, µm) against time."""
    import numpy as np

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=120)
    for a, axis in enumerate("xyz"):
        ax.plot(result.t, 1e6 * result.deflection[:, a], label=f"δ{axis}")
    ax.plot(result.t, 1e6 * np.linalg.norm(result.deflection, axis=1), "k--", label="|δ|")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("platform deflection (µm)")
    ax.set_title(f"Quasi-static deflection under the platform's inertial load — {name}", fontsize=10)
    ax.legend(fontsize=8, ncol=4)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


STRESS_FIGURE = "link_stress.png"
DIAGRAM_FIGURE = "critical_link_diagrams.png"


def stress_figure(loads, name, path):
    """The largest von Mises stress along each link against time, one panel per leg, yield marked."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.0), dpi=120, sharex=True)
    for link in loads.links:
        ax = axes[link.leg - 1]
        ax.plot(loads.t, link.von_mises.max(axis=1) / 1e6, label=f"link {link.link}")
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"leg {k + 1}: σ_vm (MPa)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time t (s)")
    axes[0].set_title(f"Largest von Mises stress along each link — {name}\n(yield {loads.yield_strength / 1e6:.4g} MPa)",
                      fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def diagram_figure(link, sample, t, path):
    """Internal forces and moments along a link at one sample (frame j)."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.6), dpi=120, sharex=True)
    values = link.loads[sample]
    for i, label in enumerate(("axial N", "shear V_y", "shear V_z")):
        top.plot(link.s, values[:, i], label=label)
    for i, label in enumerate(("torsion T", "bending M_y", "bending M_z")):
        bottom.plot(link.s, values[:, 3 + i], label=label)
    top.set_ylabel("force (N)")
    bottom.set_ylabel("moment (N·m)")
    bottom.set_xlabel(f"position s along link {link.link} (m, from joint {link.link})")
    for ax in (top, bottom):
        ax.axhline(0, color="0.6", lw=0.8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    top.set_title(f"Internal loads of leg {link.leg}, link {link.link} at t = {t:.4g} s (its worst instant)",
                  fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
