"""A trade-off, not one optimum: the drives' energy on the thesis circle against the dexterity (GCI)
over a cylinder the robot must cover, as a Pareto front over L1 and L3 (NSGA-II, then IPOPT), beside
each objective's optimum alone. `rrrt demo` runs the same search in its Pareto section."""
import sys
from dataclasses import replace
from pathlib import Path

import rrrt_runtime as rrrt
from rrrt_runtime.present.pareto_plots import FIGURES, pareto_figures

robot = rrrt.preset("thesis-dynamics")
problem = rrrt.DesignProblem(robot, rrrt.circle(samples=41), parameters=("L1", "L3"), lower=(0.2, 0.5),
                             upper=(0.8, 1.5), region="cylinder:0.1:0.9:1.1", region_spacing=0.05)
# A search of a few seconds; the validation (tests/test_pareto.py) runs population 40 and 25 generations.
result = rrrt.pareto(problem, ["energy", "gci"], population=16, generations=12, seed=3, progress=rrrt.SILENT)
print(f"{result.algorithm}: {result.evaluations} designs evaluated, {len(result.front)} on the front")
for point in result.front:
    L1, L3 = point.x
    energy, gci = point.objectives  # as minimised: the second is -GCI
    print(f"  L1 = {L1:.4f} m, L3 = {L3:.4f} m: positive energy {energy:.3f} J, GCI {-gci:.4f}"
          f"{'' if point.polished else f' (not polished: {point.reason})'}")
print(f"hypervolume per generation: {', '.join(f'{h:.4g}' for h in result.hypervolume)} J; "
      f"polished front: {result.polished_hypervolume:.4g} J")

# Each objective alone (rrrt optimize): the ends the front reaches towards.
optima = {}
for name in result.objectives:
    alone = rrrt.optimize(replace(problem, metric=name), progress=rrrt.SILENT)
    optima[name] = [rrrt.evaluate(replace(problem, metric=other), alone.x).energy for other in result.objectives]
    print(f"{name} alone: L1 = {alone.x[0]:.4f} m, L3 = {alone.x[1]:.4f} m, "
          f"positive energy {optima[name][0]:.3f} J, GCI {-optima[name][1]:.4f}")

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
written = pareto_figures(result, {name: out / name for name in FIGURES}, optima)
print("figures:", ", ".join(p.name for p in written))
