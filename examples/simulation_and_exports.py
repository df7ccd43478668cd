"""Forward dynamics under a controller, then the robot exported as C, MJCF and URDF.

Usage: python simulation_and_exports.py [DIR]   (default: the current directory)
Writes, replacing earlier runs' files: DIR/reference.csv, DIR/c/ (C sources), DIR/robot.xml, DIR/robot.urdf.
"""
import sys
from pathlib import Path

import rrrt_runtime as rrrt
from rrrt_runtime.export import FORMATS, export

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
robot = rrrt.preset("thesis-dynamics")
reference = rrrt.circle(samples=26)

# Start 1 cm off the circle; computed torque pulls the platform onto it.
sim = rrrt.simulate(robot, reference, controller="computed-torque", initial_offset=(0.01, 0.0, 0.0), duration=0.5)
print(f"{sim.controller}: error {sim.error[0] * 1e3:.2f} mm at t = 0 s, {sim.error[-1] * 1e3:.4f} mm at t = {sim.t[-1]} s")
print(f"integrator: {sim.integrator['method']}, {sim.integrator['steps']} steps")

# Open loop, the inverse dynamics' torques keep the platform on the circle from an exact start.
open_loop = rrrt.simulate(robot, reference, duration=0.5)
print(f"feedforward: max error {open_loop.max_error:.1e} m")

# The reference in the format of `rrrt dynamics --trajectory-file` (t, x, y, z, vx, ..., SI).
rrrt.to_csv(reference, out / "reference.csv", overwrite=True)

print(f"export formats: {', '.join(FORMATS)}")
for fmt, target in (("c", out / "c"), ("mjcf", out / "robot.xml"), ("urdf", out / "robot.urdf")):
    paths = export(robot, target, fmt, force=True)
    print(f"{fmt}: wrote {', '.join(Path(p).name for p in paths)}")
