"""The dynamic regressor (issue 25): Y along the thesis circle beside the inverse dynamics' torques.

Both through the public functions with their checks (reach, singularities), on the same samples,
in the same run, on RRRT_THREADS threads (default every CPU): `regressor` (3 x 95 values per sample)
and `inverse_dynamics(..., outputs="tau")` (the torques of one parameter vector), at 10^4 and at
10^6 samples (Y alone is 2.3 GB there). Target: Y within 3 x the torques' time per sample at 10^6.
Then the base parameters of the thesis robot (95 random states, the QR and the combinations).
"""
import os

from bench import line, median_time, verdict
from rrrt_runtime import base_parameters, circle, inverse_dynamics, preset, regressor

SIZES = ((10**4, 7), (10**6, 3))  # samples, repeats
TARGET = 3.0


def run():
    robot = preset("thesis-dynamics")
    small = circle(samples=10)
    regressor(robot, small.p, small.pd, small.pdd)  # load (and, once, compile)
    inverse_dynamics(robot, small, outputs="tau")
    print(f"dynamic regressor along the thesis circle; medians (load average {os.getloadavg()[0]:.2f})")
    for samples, repeats in SIZES:
        trajectory = circle(samples=samples)

        def y():  # Y is not kept: a second 2.3 GB array at 10^6 would time the page faults of fresh memory
            regressor(robot, trajectory.p, trajectory.pd, trajectory.pdd)

        t_y, _ = median_time(y, repeats)
        t_tau, _ = median_time(lambda: inverse_dynamics(robot, trajectory, outputs="tau"), repeats)
        ratio = t_y / t_tau
        line(f"{samples:.0e} samples: regressor Y (3 x 95)", f"{t_y / samples * 1e6:.2f}", "µs/sample")
        line(f"{samples:.0e} samples: baseline, inverse_dynamics torques", f"{t_tau / samples * 1e6:.2f}", "µs/sample",
             f"Y costs {ratio:.2f}x the torques"
             + (f"; {verdict(ratio <= TARGET)} (target <= {TARGET:g} x)" if samples == SIZES[-1][0] else ""))
    t_base, base = median_time(lambda: base_parameters(robot), 3)
    line("base_parameters (95 random states)", f"{t_base:.3f}", "s", f"{base.count} base parameters")
