"""The dynamic regressor (issue 25): Y along the thesis circle beside the inverse dynamics' torques.

Both through the public functions with their checks (reach, singularities), on the same samples,
in the same run, on RRRT_THREADS threads (default every CPU): `regressor` (3 x 95 values per sample)
and `inverse_dynamics(..., outputs="tau")` (the torques of one parameter vector). Then the base
parameters of the thesis robot (95 random states, the QR and the combinations).
"""
import os

from bench import line, median_time
from rrrt_runtime import base_parameters, circle, inverse_dynamics, preset, regressor

SAMPLES = 10**4
REPEATS = 7


def run():
    robot, trajectory = preset("thesis-dynamics"), circle(samples=SAMPLES)
    args = (trajectory.p, trajectory.pd, trajectory.pdd)
    regressor(robot, *(a[:10] for a in args))  # load (and, once, compile)
    inverse_dynamics(robot, circle(samples=10), outputs="tau")
    print(f"dynamic regressor, {SAMPLES} samples of the thesis circle; medians of {REPEATS} (load average "
          f"{os.getloadavg()[0]:.2f})")
    t_y, _ = median_time(lambda: regressor(robot, *args), REPEATS)
    t_tau, _ = median_time(lambda: inverse_dynamics(robot, trajectory, outputs="tau"), REPEATS)
    line("regressor Y (3 x 95)", f"{t_y / SAMPLES * 1e6:.2f}", "µs/sample")
    line("baseline: inverse_dynamics torques", f"{t_tau / SAMPLES * 1e6:.2f}", "µs/sample",
         f"Y costs {t_y / t_tau:.2f}x the torques")
    t_base, base = median_time(lambda: base_parameters(robot), 3)
    line("base_parameters (95 random states)", f"{t_base:.3f}", "s", f"{base.count} base parameters")
