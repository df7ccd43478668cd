"""Closed-chain inverse dynamics along the thesis circle, and at one state."""
import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics")  # SI: masses in kg, lengths in m
circle = rrrt.circle(samples=101)  # radius 0.2 m at z = 1 m, one revolution in 2 s

result = rrrt.inverse_dynamics(robot, circle)
print(f"samples: {result.tau.shape[0]}, peak |tau| per drive: {np.abs(result.tau).max(axis=0).round(3) + 0.0} N·m")
for metric, value in result.energies().items():
    print(f"energy {metric}: {round(value, 4) + 0.0:.4f} {rrrt.UNITS[metric]}")

# The reaction force at joint 1 of leg 1 (base frame) at the first sample, N.
print(f"reaction at leg 1, joint 1: {result.f_base[0, 0, 0].round(3) + 0.0} N")

# One state (p, pd, pdd), as Pinocchio's rnea would take it.
state = rrrt.inverse_dynamics_at(robot, [0.2, 0.0, 1.0], [0.0, 0.6, 0.0], [-2.0, 0.0, 0.0])
print(f"tau at one state: {state.tau.round(4) + 0.0} N·m")

# The pick-and-place cycle, only the torques and powers computed.
cycle = rrrt.inverse_dynamics(robot, rrrt.pick_and_place(samples=101), outputs=("tau", "power"))
print(f"pick-and-place positive energy: {cycle.energies()['positive']:.4f} J")
