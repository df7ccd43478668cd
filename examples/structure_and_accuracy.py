"""Link stresses, platform stiffness and positioning accuracy of the thesis robot with steel links."""
import dataclasses

import numpy as np

import rrrt_runtime as rrrt

# The preset has rigid links: give it sections, a material and the actuated joints' stiffness.
robot = dataclasses.replace(
    rrrt.preset("thesis-dynamics"),
    sections=(rrrt.Section("tube", (0.03, 0.026)), rrrt.Section("rectangle", (0.02, 0.035)),
              rrrt.Section("tube", (0.02, 0.016))),  # m
    material=rrrt.Material.from_nu(E=2.1e11, nu=0.3, density=7850, yield_strength=2.35e8),  # steel, SI
    actuated_stiffness=1e4)  # N·m/rad
p = [0.2, 0.0, 1.0]

loads = rrrt.link_loads(robot, rrrt.circle(samples=51), stations=11)
worst = loads.critical
print(f"least safety factor {loads.min_safety_factor:.2f} (leg {worst.leg}, link {worst.link}), "
      f"peak von Mises {worst.von_mises.max() / 1e6:.2f} MPa")

stiff = rrrt.compliance(robot, p)
values, _ = stiff.principal
print(f"principal stiffnesses at p: {(values / 1e3).round(2) + 0.0} kN/m")
print(f"deflection under 100 N down: {(stiff.deflection([0, 0, -100]) * 1e6).round(3) + 0.0} µm")

# Sensitivity of p to the 21 geometric parameters, then 0.1 mm / 0.1 mrad tolerances on all of them.
sens = rrrt.sensitivity(robot, p)
tol = rrrt.Tolerances.from_mapping({name: 1e-4 for name in ("L1", "L2", "L3", "R", "r", "phi", "theta1_offset")})
bound = rrrt.tolerance_analysis(sens, tol)
print(f"worst-case error per axis: {(bound.worst_case * 1e3).round(4) + 0.0} mm, std {(bound.std * 1e3).round(4) + 0.0} mm")
mc = rrrt.monte_carlo(robot, sens, tol, samples=200, seed=1)
print(f"Monte Carlo ({mc.samples} robots): max |error| {(mc.max * 1e3).round(4) + 0.0} mm, std {(mc.std * 1e3).round(4) + 0.0} mm")
print(f"largest Monte Carlo error / linear worst case: {np.max(mc.max / bound.worst_case):.2f}")
