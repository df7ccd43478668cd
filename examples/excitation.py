"""An excitation trajectory for dynamic identification on the servo robot: a Fourier path whose
stacked base regressor is well conditioned, within the workspace and the drive's ratings; its
condition number checked by NumPy's SVD of the regressor, its torques by the inverse dynamics."""
import sys
from pathlib import Path

import numpy as np

import rrrt_runtime as rrrt

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
robot = rrrt.preset("thesis-dynamics-servo")
result = rrrt.excitation(robot, harmonics=3, samples=61, starts=1)
print(f"condition number: {result.condition:.4g} (its random feasible start: {result.start_condition:.4g})")
print(f"IPOPT: {result.status}, {result.iterations} iterations, {result.seconds:.1f} s")

# The file every command reads; the condition number again, from the file and the public regressor.
path = rrrt.to_csv(result.trajectory, out / "excitation.csv", overwrite=True)
tr = rrrt.from_csv(path)
W = result.base.base_regressor(rrrt.regressor(robot, tr.p, tr.pd, tr.pdd)).reshape(-1, result.base.count)
s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
print(f"NumPy's SVD of the file's base regressor: condition number {s[0] / s[-1]:.4g}")

# The motor torques by the inverse dynamics, against the drive's peak torque rating.
motor = rrrt.inverse_dynamics(robot, tr).motor
print(f"peak motor torque {np.abs(motor.motor_torque).max():.3f} N·m, rating {robot.drive.peak_torque:g} N·m")
print(f"peak motor speed {np.abs(motor.motor_speed).max():.1f} rad/s, rating {robot.drive.max_speed:g} rad/s")
