"""`rrrt calibrate` on 100 planned poses of the thesis robot (all 21 parameters, a robot 1 mm / 1 mrad
off, 10 µm noise): Levenberg–Marquardt with the exact Jacobian against SciPy's least_squares
(trust region) on 2-point finite differences of the same model, the baseline, in the same run; both
must reach the same χ². Then the whole `rrrt calibrate --measurements F.csv` process, warm, beside
`python -c 'import numpy, casadi'`, interleaved.

Target (issue 25): the whole process on 100 measurements, all 21 parameters, at most 1 s.
"""
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from rrrt_runtime import calibrate, calibration_poses, preset
from rrrt_runtime.analysis import accuracy as acc
from rrrt_runtime.identify.calibration import poses_csv

from . import line, median_time, verdict
from .startup import interleaved

POSES = 100
REPEATS = 5
SIGMA = 1e-5
TARGET_S = 1.0


def run():
    robot = preset("thesis-dynamics")
    plan = calibration_poses(robot, POSES)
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
    rrrt = str(Path(sys.executable).with_name("rrrt"))
    with tempfile.TemporaryDirectory(prefix="rrrt-bench-calibrate-") as tmp:
        measured = Path(tmp) / "measured.csv"
        measured.write_text(poses_csv(plan.theta1, p))
        commands = {"calibrate": [rrrt, "calibrate", "--measurements", str(measured), "--sigma", *[str(SIGMA)] * 3,
                                  "--json"],
                    "imports": [sys.executable, "-c", "import numpy, casadi"]}
        medians = interleaved(commands, {**os.environ}, REPEATS)
    line(f"rrrt calibrate --measurements ({POSES} rows), whole process, warm", f"{medians['calibrate']:.2f}", "s",
         f"{verdict(medians['calibrate'] <= TARGET_S)} (target <= {TARGET_S:g} s); python -c 'import numpy, "
         f"casadi' {medians['imports']:.2f} s")
