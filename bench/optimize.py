"""L3 optimisation on the thesis circle (201 samples): IPOPT vs a grid search of the same precision.

Target (issue 4): converge in under 2 s. The grid search's cost is measured at 1 mm and 0.1 mm
steps in the same run; a grid fine enough to match IPOPT's precision (1 µm here, far coarser than
IPOPT's own tolerance) is extrapolated from the measured cost per grid point, and says so.
"""
import statistics
import time

import numpy as np

from rrrt_runtime import preset
from rrrt_runtime.optimize import DesignProblem, grid_search, optimize
from rrrt_runtime.trajectory import circle

TARGET_S = 2.0
REPEATS = 5


def run():
    problem = DesignProblem(preset("thesis-dynamics"), (circle(),))
    optimize(problem)  # load the compiled functions once
    times, result = [], None
    for _ in range(REPEATS):
        start = time.perf_counter()
        result = optimize(problem)
        times.append(time.perf_counter() - start)
    t_opt = statistics.median(times)
    print(f"L3 optimisation, thesis circle, 201 samples, metric positive (median of {REPEATS}):")
    print(f"  IPOPT                 {t_opt:8.3f} s   L3 = {result.x[0]:.9f} m, E = {result.energy:.9f} J, "
          f"{result.iterations} iterations   {'PASS' if t_opt < TARGET_S else 'FAIL'} (target < {TARGET_S} s)")
    per_point = None
    for step in (1e-3, 1e-4):
        values = np.linspace(0.5, 1.5, int(round(1.0 / step)) + 1)
        start = time.perf_counter()
        grid = grid_search(problem, values)
        t_grid = time.perf_counter() - start
        per_point = t_grid / len(values)
        best = min((g for g in grid if g.feasible), key=lambda g: g.energy)
        print(f"  grid, step {step * 1e3:5.1f} mm  {t_grid:8.3f} s   L3 = {best.value:.9f} m, E = {best.energy:.9f} J "
              f"(|ΔL3| = {abs(best.value - result.x[0]):.1e} m)   ratio {t_grid / t_opt:6.1f} x")
    points = 1.0 / 1e-6 + 1
    print(f"  grid, step 0.001 mm  {points * per_point:8.1f} s   extrapolated from {per_point * 1e3:.3f} ms per "
          f"point: ratio {points * per_point / t_opt:.0f} x")
