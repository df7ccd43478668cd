"""Optimal motion: the least-energy path through waypoints in a given time, against cycloidal moves."""
import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics")
waypoints = [[0.2, 0.0, 0.9], [0.2, 0.0, 1.1], [-0.2, 0.0, 1.1], [-0.2, 0.0, 0.9]]  # m

# 12 intervals keep the NLP small and interpreted (from 20 on it is compiled to C once, then cached).
problem = rrrt.PlanProblem(robot, waypoints, duration=1.0, metric="positive", intervals=12, rest=True)
result = rrrt.plan(problem)
print(f"{result.status}: {result.iterations} iterations, {result.seconds:.2f} s")
print(f"planned positive energy {result.energy:.3f} J over {result.duration} s")
if result.reference_energy is not None:
    print(f"cycloidal moves through the same waypoints: {result.reference_energy:.3f} J")
print(f"active bounds: {', '.join(result.active) or 'none'}")

# The plan as a trajectory: check it with the inverse dynamics on a finer sampling.
motion = result.resample(101)
check = rrrt.inverse_dynamics(robot, motion, outputs=("tau", "power"))
print(f"peak |tau| along the plan: {np.abs(check.tau).max():.3f} N·m")
print(f"positive energy, 101 samples: {check.energies()['positive']:.3f} J")

# As fast as |tau| <= 60 N·m allows.
fastest = rrrt.plan(rrrt.PlanProblem(robot, waypoints, time_optimal=True, max_torque=60.0, intervals=12, rest=True))
print(f"time-optimal under |tau| <= 60 N·m: {fastest.duration:.3f} s ({fastest.status})")
