"""Friction, gear and motor: the motor side of the dynamics, and a ratings check of the drive."""
import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics-servo")  # the thesis robot with a 400 W servo and a 30:1 gear
drive = robot.drive
print(f"drive: gear {drive.gear_ratio}:1, rated {drive.rated_torque} N·m, peak {drive.peak_torque} N·m (motor side)")

result = rrrt.inverse_dynamics(robot, rrrt.circle(samples=101))
motor = result.motor
print(f"peak motor torque {np.abs(motor.motor_torque).max():.3f} N·m, peak speed {np.abs(motor.motor_speed).max():.1f} rad/s")
print(f"peak current {np.abs(motor.current).max():.2f} A")
energies = result.energies()
print(f"mechanical positive energy {energies['positive']:.3f} J, electrical {energies['electrical']:.3f} J")
print(f"friction heat: {result.friction_dissipation()['total']:.4f} J")

# The drive against a cycle of two pick-and-place moves, 25 mm then 50 mm high, repeated: each starts at rest
# at the pick point where the one before it ends (trajectories that do not join are refused).
cycle = [rrrt.pick_and_place(samples=101), rrrt.pick_and_place(lift=0.05, samples=101)]
sizing = rrrt.size(robot, cycle, cycles=10)
for m in sizing.motors:
    checks = ", ".join(f"{name} margin {c.margin:+.0%}" for name, c in m.checks.items())
    print(f"motor {m.leg}: RMS {m.rms_torque:.3f} N·m, peak {m.peak_torque:.3f} N·m; {checks}")
print(f"ratings hold: {sizing.ok}")
print(f"gear ratio of least RMS torque: {sizing.gear_ratio_min_rms:.1f}, "
      f"of least electrical energy: {sizing.gear_ratio_min_energy:.1f} ({sizing.energy_at_min:.3f} J per cycle)")
