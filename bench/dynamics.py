"""Inverse dynamics (issue 9): the compiled batch on one thread, beside Pinocchio in the same run.

Samples of the thesis circle, 10^4 and 10^6 of them, one thread:
- torques and powers only (the `tau`, `power` subset: a compiled function of its own that computes
  nothing else), target <= 0.4 µs/sample;
- every output, target <= 1.0 µs/sample; 10^6 samples of all 374 values are 3 GB, so they run in
  chunks of 10^4 written into one reused buffer (Batch's `out=`), as a streaming consumer would.
Baselines: one pinocchio.rnea call on the 15-joint spanning tree (tests/reference/pinocchio_3rrrt.py;
the closed-chain solve should cost less than one RNEA of its tree), and the whole closed-chain
solve per sample with Pinocchio (RNEA, loop-closure Jacobians, linear solves), which also checks
the torques. inverse_dynamics() with its checks (reachability, closure, finiteness) is timed too.
"""
import os
import sys
from pathlib import Path

import numpy as np

from bench import line, median_time, verdict
from rrrt_runtime import preset
from rrrt_runtime.model.dynamics import (
    DEFAULT_BRANCH,
    OUTPUT_NAMES,
    _batch,
    inverse_dynamics,
    output_subset,
    parameter_vector,
)
from rrrt_runtime.model.trajectory import circle

SIZES = (10**4, 10**6)
CHUNK = 10**4
TARGET_TAU_US = 0.4
TARGET_ALL_US = 1.0
BASELINE_SAMPLES = 1000
REPEATS = 7


def run():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "reference"))
    import pinocchio as pin
    import pinocchio_3rrrt as ref

    robot = preset("thesis-dynamics")
    params = parameter_vector(robot)
    # output_subset adds `closure`, the singularity measures every result is checked against.
    subsets = {"torques and powers": output_subset(("tau", "power")), "all outputs": OUTPUT_NAMES}
    print(f"inverse dynamics of the thesis circle, compiled batch on 1 thread; medians (load average "
          f"{os.getloadavg()[0]:.2f})")
    big = circle(samples=max(SIZES))
    for label, names in subsets.items():
        batch = _batch(names)
        target = TARGET_TAU_US if label.startswith("torques") else TARGET_ALL_US
        batch(big.p[:10], big.pd[:10], big.pdd[:10], params, DEFAULT_BRANCH)  # load (and, once, compile)
        for n in SIZES:
            args = (big.p[:n], big.pd[:n], big.pdd[:n], params, DEFAULT_BRANCH)
            buffer = np.empty(CHUNK * batch.out_size)

            def chunked():
                for i in range(0, n, CHUNK):
                    batch(*(a[i:i + CHUNK] for a in args[:3]), params, DEFAULT_BRANCH, threads=1, out=buffer)

            runs = [("reused buffer" if n == CHUNK else f"chunks of {CHUNK:.0e}, reused buffer", chunked)]
            if n * batch.out_size <= 10**8:  # whole, into new arrays (what inverse_dynamics does)
                runs.insert(0, ("new arrays", lambda: batch(*args, threads=1)))
            for how, fn in runs:
                t, _ = median_time(fn, REPEATS if n <= CHUNK else 3)
                us = t / n * 1e6
                line(f"{label}, {n:.0e} samples, {how}", f"{us:.3f}", "µs/sample",
                     f"{verdict(us <= target)} (target <= {target})", width=60)

    traj = circle(samples=SIZES[0])
    t_api, result = median_time(lambda: inverse_dynamics(robot, traj, threads=1, outputs=("tau", "power")), REPEATS)
    line(f"inverse_dynamics(outputs=tau, power) incl. checks, {SIZES[0]:.0e}", f"{t_api / SIZES[0] * 1e6:.3f}",
         "µs/sample", width=60)

    g, m = robot.geometry, robot.inertial
    prepared = ref.prepare({"L1": g.L1, "L2": g.L2, "L3": list(g.L3), "R": g.R, "r": g.r,
                            "m": list(m.masses), "mp": m.platform_mass, "gravity": list(robot.gravity)})
    idx = np.linspace(0, SIZES[0] - 1, BASELINE_SAMPLES).astype(int)
    states = [ref.inverse_dynamics_prepared(prepared, traj.p[i], traj.pd[i], traj.pdd[i]) for i in idx]
    joint = [(s["q"].ravel(), s["qd"].ravel(), s["qdd"].ravel()) for s in states]

    def rnea():
        for q, qd, qdd in joint:
            pin.rnea(prepared.model, prepared.data, q, qd, qdd)

    t_rnea, _ = median_time(rnea, REPEATS)
    t_pin, _ = median_time(lambda: [ref.inverse_dynamics_prepared(prepared, traj.p[i], traj.pd[i], traj.pdd[i])
                                    for i in idx], 3)
    line(f"baseline: pinocchio.rnea, {prepared.model.nv}-joint tree, one call", f"{t_rnea / len(idx) * 1e6:.3f}",
         "µs/call", width=60)
    line("baseline: Pinocchio closed-chain solve per sample", f"{t_pin / len(idx) * 1e6:.3f}", "µs/sample", width=60)
    tau_ref = np.array([s["tau"] for s in states])
    agree = float(np.max(np.abs(result.tau[idx] - tau_ref)) / np.max(np.abs(tau_ref)))
    line("max |τ − τ_Pinocchio| / max |τ|", f"{agree:.2e}", width=60)
