"""`rrrt.calibrate` on 25 planned poses of the thesis robot (all 21 parameters, a robot 1 mm / 1 mrad
off, 10 µm noise): Levenberg–Marquardt with the exact Jacobian against SciPy's least_squares
(trust region) on 2-point finite differences of the same model, the baseline, in the same run.

No target: the figure is the ratio, and both must reach the same χ².
"""
import numpy as np
from scipy.optimize import least_squares

from rrrt_runtime import calibrate, calibration_poses, preset
from rrrt_runtime.analysis import accuracy as acc

from . import line, median_time

REPEATS = 5
SIGMA = 1e-5


def run():
    robot = preset("thesis-dynamics")
    plan = calibration_poses(robot, 25)
    rng = np.random.default_rng(7)
    start = acc.nominal(robot)
    p, _ = acc.closure_fk(robot, plan.theta1, start + rng.normal(0, 1e-3, start.size), plan.p)
    p = p + rng.normal(0, SIGMA, p.shape)

    def residual(xi):
        q, _ = acc.closure_fk(robot, plan.theta1, xi, p)
        return ((p - q) / SIGMA).ravel()

    t_ours, ours = median_time(lambda: calibrate(robot, plan.theta1, p, [SIGMA] * 3), REPEATS)
    t_scipy, theirs = median_time(lambda: least_squares(residual, start, jac="2-point", x_scale="jac"), REPEATS)
    print(f"calibrate, thesis robot, {len(p)} poses, 21 parameters, medians of {REPEATS}:")
    line("rrrt.calibrate (LM, exact Jacobian)", f"{t_ours * 1e3:.1f}", "ms",
         f"{ours.iterations} steps, chi2 = {ours.chi2:.9g}")
    line("SciPy least_squares, 2-point FD (baseline)", f"{t_scipy * 1e3:.1f}", "ms",
         f"{theirs.nfev} evaluations, chi2 = {2 * theirs.cost:.9g}; ratio {t_scipy / t_ours:.1f} x")
