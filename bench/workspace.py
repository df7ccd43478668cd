"""Workspace benchmark: κ and the singularity measures at 10^6 grid points, against a baseline
measured in the same run.

1. The grid stage of rrrt_runtime.analysis.workspace: 10^6 points of a grid over the box around W+ through
   the compiled point function (batch IK, Jacobian, κ in closed form, three singularity
   measures), against plain NumPy for the same points: the closed-form IK (spec §3), J from the
   analytic derivatives of F (spec §4) and np.linalg.cond, for κ alone. Target <= 2 s.
2. One whole `workspace` call at the default resolution (grid, refinement, axis, cylinder).

Medians of several repeats, first-call build and compile times excluded (one warm-up call).
Targets missed print FAIL, and the run exits 1.
"""
import os

import numpy as np

from bench import line, median_time, verdict
from rrrt_runtime import preset
from rrrt_runtime.analysis.workspace import measures, workspace
from rrrt_runtime.compute.batch import default_threads
from rrrt_runtime.core import defaults

POINTS_PER_SIDE = 100  # 10^6 grid points
TARGET_S = 2.0
REPEATS = 5
WHOLE_REPEATS = 3
PHI = np.radians([0.0, 120.0, 240.0])




def numpy_kappa(P, g):
    """κ(J) with J = −(∂F/∂θ1)⁻¹ ∂F/∂p (elbow +, wrist +) in plain NumPy; NaN where unreachable."""
    J = np.empty((len(P), 3, 3))
    ok = np.ones(len(P), dtype=bool)
    z = P[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in range(3):
            c, s = np.cos(PHI[k]), np.sin(PHI[k])
            L1, L2, L3, R, r = g.L1[k], g.L2[k], g.L3[k], g.R[k], g.r[k]
            x = c * P[:, 0] + s * P[:, 1] + r - R
            y = -s * P[:, 0] + c * P[:, 1]
            root = np.sqrt(L3 * L3 - y * y)
            b = L2 + root
            c2 = (x * x + z * z - L1 ** 2 - b * b) / (2 * L1 * b)
            ok &= (np.abs(y) <= L3) & (np.abs(c2) <= 1)
            s2 = np.sqrt(1 - c2 * c2)
            t1 = np.arctan2(z, x) - np.arctan2(b * s2, L1 + b * c2)
            ex, ez = x - L1 * np.cos(t1), z - L1 * np.sin(t1)
            dF_dt = 2 * ex * L1 * np.sin(t1) - 2 * ez * L1 * np.cos(t1)
            dy = 2 * b * y / root
            J[:, k, 0] = -(2 * ex * c - dy * s) / dF_dt
            J[:, k, 1] = -(2 * ex * s + dy * c) / dF_dt
            J[:, k, 2] = -(2 * ez) / dF_dt
    kappa = np.full(len(P), np.nan)
    kappa[ok] = np.linalg.cond(J[ok])
    return kappa


def run():
    robot = preset("thesis-kinematics")
    g = robot.geometry
    half = 2 * max(g.L3) / np.sqrt(3)
    axes = [np.linspace(-half, half, POINTS_PER_SIDE), np.linspace(-half, half, POINTS_PER_SIDE),
            np.linspace(0.0, g.reach, POINTS_PER_SIDE)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    threads = default_threads()
    print(f"workspace benchmark ({robot.name}; {os.cpu_count()} CPUs, RRRT_THREADS="
          f"{os.environ.get('RRRT_THREADS', 'unset')}, load average {os.getloadavg()[0]:.1f})")
    measures(robot, P[:10])  # warm up: build and compile
    t_rt, m = median_time(lambda: measures(robot, P))
    t_rt1, _ = median_time(lambda: measures(robot, P, threads=1))
    t_np, kappa_np = median_time(lambda: numpy_kappa(P, g))
    both = m.reachable & np.isfinite(kappa_np) & (kappa_np < 1e6)
    diff = np.abs(m.kappa[both] / kappa_np[both] - 1).max()
    print(f"kappa and singularity measures at {len(P):,} grid points ({m.reachable.mean():.1%} in W+); "
          f"median of {REPEATS}")
    line(f"rrrt workspace.measures ({threads} thread{'s' if threads > 1 else ''})", f"{t_rt:.3f}", "s",
         "kappa + 3 measures")
    line("rrrt workspace.measures (1 thread)", f"{t_rt1:.3f}", "s")
    line("NumPy IK + analytic J + np.linalg.cond (1 thread)", f"{t_np:.3f}", "s", "kappa only")
    line(f"ratio NumPy / rrrt ({threads} threads)", f"{t_np / t_rt:.2f}")
    line("ratio NumPy / rrrt (1 thread)", f"{t_np / t_rt1:.2f}")
    line("max relative |kappa_rrrt / kappa_numpy - 1| (kappa < 1e6)", f"{diff:.1e}")
    line(f"target <= {TARGET_S:g} s for 10^6 points", verdict(t_rt <= TARGET_S))
    if diff > 1e-6:
        raise AssertionError(f"runtime and NumPy kappa disagree by {diff:.3g}: the benchmark is not honest")
    t_ws, w = median_time(lambda: workspace(robot), WHOLE_REPEATS)
    print(f"whole workspace() at resolution {defaults.WORKSPACE_RESOLUTION} ({w.inside.size:,} grid points, "
          f"{w.levels} refinements, half-resolution check); median of {WHOLE_REPEATS}")
    line("rrrt workspace()", f"{t_ws:.2f}", "s", f"volume {w.volume:.6g} ± {w.volume_error:.2g}")
