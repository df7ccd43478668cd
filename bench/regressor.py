"""The dynamic regressor (issue 25): Y along the thesis circle beside the inverse dynamics' torques.

Both through the public functions with their checks (reach, singularities), on the same samples,
in the same run, on RRRT_THREADS threads (default every CPU): `regressor` (3 x 95 values per sample)
and `inverse_dynamics(..., outputs="tau")` (the torques of one parameter vector), at 10^4 and at
10^6 samples (Y alone is 2.3 GB there), timed in turn after an untimed round (interleaved_times).
Y twice: into a new array each call, and into one array reused (out=, as the chunks of a long
record would be). Target: Y within 3 x the torques' time per sample at 10^6, Y reused: the
torques' outputs are 24 MB, Y's 2.3 GB, and on these virtual machines memory left free for
about two seconds goes back to the host, so that a new 2.3 GB array takes 0.3 to 2.5 s more to
touch first (the same page faults in /proc/vmstat either way; virtio-balloon's free page reporting):
that is the machine's, not the regressor's. The new-array line shows it, and so does NumPy's
np.ones of the same size, timed in the same rounds.
Then the base parameters of the thesis robot (95 random states, the QR and the combinations).
"""
import os

import numpy as np

from bench import interleaved_times, line, median_time, verdict
from rrrt_runtime import base_parameters, circle, inverse_dynamics, preset, regressor
from rrrt_runtime.model.regressor import OUT_VALUES

SIZES = ((10**4, 7), (10**6, 5))  # samples, repeats
TARGET = 3.0


def run():
    robot = preset("thesis-dynamics")
    small = circle(samples=10)
    regressor(robot, small.p, small.pd, small.pdd)  # load (and, once, compile)
    inverse_dynamics(robot, small, outputs="tau")
    print(f"dynamic regressor along the thesis circle; medians (load average {os.getloadavg()[0]:.2f})")
    for samples, repeats in SIZES:
        trajectory = circle(samples=samples)

        buffer = np.empty(samples * OUT_VALUES)
        times = interleaved_times({
            "new": lambda: regressor(robot, trajectory.p, trajectory.pd, trajectory.pdd),  # not kept, so freed
            "reused": lambda: regressor(robot, trajectory.p, trajectory.pd, trajectory.pdd, out=buffer),
            "tau": lambda: inverse_dynamics(robot, trajectory, outputs="tau"),
            "memory": lambda: np.ones(samples * OUT_VALUES)}, repeats)  # Y's new memory alone, not kept
        del buffer
        per_sample = {way: f"{t / samples * 1e6:.2f}" for way, t in times.items()}
        new, reused = (times[way] / times["tau"] for way in ("new", "reused"))
        line(f"{samples:.0e} samples: regressor Y (3 x 95), a new array", per_sample["new"], "µs/sample",
             f"{new:.2f}x the torques")
        line(f"{samples:.0e} samples: regressor Y (3 x 95), out= reused", per_sample["reused"], "µs/sample",
             f"{reused:.2f}x the torques"
             + (f"; {verdict(reused <= TARGET)} (target <= {TARGET:g} x)" if samples == SIZES[-1][0] else ""))
        line(f"{samples:.0e} samples: baseline, inverse_dynamics torques", per_sample["tau"], "µs/sample")
        line(f"{samples:.0e} samples: new memory of Y's size, np.ones alone", per_sample["memory"], "µs/sample")
    t_base, base = median_time(lambda: base_parameters(robot), 3)
    line("base_parameters (95 random states)", f"{t_base:.3f}", "s", f"{base.count} base parameters")
