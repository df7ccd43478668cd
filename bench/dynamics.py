"""Inverse dynamics of a 10,000-sample trajectory: compiled batch vs Pinocchio per sample.

Target (issue 3): at most 2 µs per sample. The baseline does the same work per sample with
Pinocchio (tests/reference/pinocchio_3rrrt.py: each leg's chain from the D-H table, RNEA, the
loop-closure Jacobians and a linear solve), timed in the same run.
"""
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rrrt_runtime import preset
from rrrt_runtime.dynamics import DEFAULT_BRANCH, _batch, inverse_dynamics, inverse_dynamics_function, parameter_vector
from rrrt_runtime.trajectory import circle

TARGET_US = 2.0
SAMPLES = 10_000
BASELINE_SAMPLES = 1000
REPEATS = 7


def _median_seconds(fn, repeats=REPEATS):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def run():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "reference"))
    import pinocchio_3rrrt as ref

    robot = preset("thesis-dynamics")
    traj = circle(samples=SAMPLES)
    params = parameter_vector(robot)
    batch = _batch()
    batch(traj.p, traj.pd, traj.pdd, params, DEFAULT_BRANCH)  # load (and, once, compile)
    kernel = _median_seconds(lambda: batch(traj.p, traj.pd, traj.pdd, params, DEFAULT_BRANCH))
    full = _median_seconds(lambda: inverse_dynamics(robot, traj))

    g = robot.geometry
    m = robot.inertial
    prepared = ref.prepare({"L1": g.L1, "L2": g.L2, "L3": list(g.L3), "R": g.R, "r": g.r,
                            "m": list(m.masses), "mp": m.platform_mass, "gravity": list(robot.gravity)})
    idx = np.linspace(0, SAMPLES - 1, BASELINE_SAMPLES).astype(int)

    def baseline():
        return [ref.inverse_dynamics_prepared(prepared, traj.p[i], traj.pd[i], traj.pdd[i])["tau"] for i in idx]

    tau_ref = np.array(baseline())
    pin = _median_seconds(baseline, repeats=3) / BASELINE_SAMPLES
    tau = inverse_dynamics(robot, traj).tau[idx]
    agree = float(np.max(np.abs(tau - tau_ref)) / np.max(np.abs(tau_ref)))

    per_kernel, per_full, per_pin = kernel / SAMPLES * 1e6, full / SAMPLES * 1e6, pin * 1e6
    print(f"inverse dynamics, {SAMPLES} samples of the thesis circle (median of {REPEATS}); the assembled "
          f"closed-chain function has {inverse_dynamics_function().n_instructions()} CasADi instructions:")
    print(f"  compiled batch (all outputs)      {per_kernel:9.3f} µs/sample   "
          f"{'PASS' if per_kernel <= TARGET_US else 'FAIL'} (target ≤ {TARGET_US} µs)")
    print(f"  inverse_dynamics() incl. checks  {per_full:9.3f} µs/sample")
    print(f"  Pinocchio per sample (baseline)   {per_pin:9.3f} µs/sample   ({BASELINE_SAMPLES} samples)")
    print(f"  ratio Pinocchio / compiled         {per_pin / per_kernel:9.1f} x")
    print(f"  max |τ − τ_Pinocchio| / max|τ|     {agree:9.2e}")
