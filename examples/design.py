"""Energy-optimal design: the link length L3 that minimises the drives' positive energy on a circle."""
import numpy as np

import rrrt_runtime as rrrt

robot = rrrt.preset("thesis-dynamics")
circle = rrrt.circle(samples=51)  # fewer samples than the default 201: faster, coarser energies

problem = rrrt.DesignProblem(robot, (circle,), parameters=("L3",), lower=(0.5,), upper=(1.5,), metric="positive")
optimum = rrrt.optimize(problem, max_starts=2)
print(f"optimal L3: {optimum.x[0]:.4f} m, positive energy {optimum.energy:.3f} J ({optimum.status})")
print(f"robot's own L3 = {robot.geometry.L3[0]} m needs {optimum.start.energy:.3f} J: "
      f"saved {optimum.saved:.3f} J")
print(f"active constraints: {', '.join(optimum.active) or 'none'}")

# The same metric on a coarse grid of L3, infeasible designs as None.
for point in rrrt.grid_search(problem, np.linspace(0.5, 1.5, 6)):
    energy = "infeasible" if point.energy is None else f"{point.energy:.3f} J"
    print(f"L3 = {point.value:.2f} m: {energy}")

# Any design can be checked exactly, e.g. the optimum on a finer sampling of the circle.
fine = rrrt.evaluate(rrrt.DesignProblem(robot, (rrrt.circle(),)), optimum.x)
print(f"optimum on 201 samples: {fine.energy:.3f} J, feasible: {fine.feasible}")
