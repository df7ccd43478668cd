"""`rrrt identify` as a whole process on 3,000 samples (a 6 s Fourier path at 500 Hz of the thesis
robot, torques from its inverse dynamics with 0.05 N·m of noise): with the velocities and
accelerations in the file (every sample fitted) and without (filtered and decimated), beside the
baseline `rrrt dynamics` on the same samples (the same regressor-sized work: the inverse dynamics
of every sample), timed interleaved in the same run, warm.

Target (issue 25): `rrrt identify --measurements F.csv` at most 2 s, with the derivatives given and
without them (filtered).
"""
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from rrrt_runtime import fourier_path, inverse_dynamics, preset
from rrrt_runtime.core.csvfile import header
from rrrt_runtime.identify.dynamic import TORQUE_COLUMNS
from rrrt_runtime.model.trajectory import COLUMNS, to_csv

from . import line, verdict
from .startup import interleaved

SAMPLES = 3000
TARGET_S = 2.0
RUNS = 5


def run():
    robot = preset("thesis-dynamics")
    path = fourier_path(1, duration=SAMPLES / 500.0, rate=500.0)
    tau = inverse_dynamics(robot, path).tau + np.random.default_rng(3).normal(0, 0.05, (SAMPLES, 3))
    rrrt = str(Path(sys.executable).with_name("rrrt"))
    with tempfile.TemporaryDirectory(prefix="rrrt-bench-identify-") as tmp:
        measured, positions, trajectory = (Path(tmp) / name for name in ("m.csv", "p.csv", "t.csv"))
        for file, columns, blocks in ((measured, COLUMNS, [path.pd, path.pdd]), (positions, COLUMNS[:4], [])):
            np.savetxt(file, np.hstack([path.t[:, None], path.p, *blocks, tau]), delimiter=",", comments="",
                       header=header(list(columns) + list(TORQUE_COLUMNS)), fmt="%.17g")
        to_csv(path, trajectory)
        commands = {"identify": [rrrt, "identify", "--measurements", str(measured), "--json"],
                    "identify, filtered": [rrrt, "identify", "--measurements", str(positions), "--json"],
                    "dynamics": [rrrt, "dynamics", "--trajectory-file", str(trajectory), "--json", "--brief"]}
        medians = interleaved(commands, {**os.environ}, RUNS)
    print(f"rrrt identify, {SAMPLES} samples, whole process (median of {RUNS} interleaved runs, warm):")
    line("rrrt dynamics --trajectory-file (baseline)", f"{medians['dynamics']:.2f}", "s")
    for key, label in (("identify", "velocities and accelerations given"), ("identify, filtered",
                                                                           "filtered and differentiated")):
        line(f"rrrt identify, {label}", f"{medians[key]:.2f}", "s",
             f"ratio {medians[key] / medians['dynamics']:.2f}  {verdict(medians[key] <= TARGET_S)} "
             f"(target <= {TARGET_S:g} s)")
