"""The demo's region design (issue 24): L1, L2, L3 energy-optimal on the thesis circle while covering
a cylinder (present.report.region_problem), warm, in process; medians. Beside it, in the same run,
the same problem without the cylinder (the demo solves it too, for the comparison).

No target: the issue asks what it takes. Printed: the whole optimize (the scan of the box and the
IPOPT starts), each start's iterations and seconds, and where an IPOPT iteration's time goes
(IPOPT's own timers for its last start: the Lagrangian's Hessian, the constraints' Jacobian, the
rest IPOPT's linear algebra).
"""
import importlib
import os
from dataclasses import replace

from bench import line, median_time
from rrrt_runtime.present.report import region_problem

design = importlib.import_module("rrrt_runtime.design.optimize")  # the package exports a function of that name
REPEATS = 3


def _last_stats():
    """IPOPT's statistics of the design solver that ran last (nlpsol's stats())."""
    solve = list(design._SOLVERS.values())[-1]
    return solve.solver.stats()


def _report(label, problem):
    design.optimize(problem)  # warm: its NLP built, its evaluators compiled
    seconds, result = median_time(lambda: design.optimize(problem), REPEATS)
    stats = _last_stats()
    starts = result.starts
    line(label, f"{seconds:.2f}", "s", f"x = {[round(float(v), 6) for v in result.x]}, E = {result.energy:.6f} J")
    line("  IPOPT starts", f"{len(starts)}", "", ", ".join(f"{s.iterations} iterations in {s.seconds:.2f} s"
                                                          for s in starts))
    line("  the scan of the box and the checks", f"{seconds - sum(s.seconds for s in starts):.2f}", "s")
    total = stats["t_wall_total"] if "t_wall_total" in stats else sum(s.seconds for s in starts[-1:])
    iterations = max(stats["iter_count"], 1)
    for key, what in (("t_wall_nlp_hess_l", "the Lagrangian's Hessian"), ("t_wall_nlp_jac_g", "the constraints' Jacobian"),
                      ("t_wall_nlp_g", "the constraints")):
        line(f"  per iteration: {what}", f"{stats.get(key, 0.0) / iterations * 1e3:.1f}", "ms",
             f"{100 * stats.get(key, 0.0) / total:.0f} % of the last start")
    return seconds


def run():
    problem = region_problem()
    print(f"the demo's region design (L1, L2, L3; the thesis circle, 201 samples; {len(problem.region_coverage.points)} "
          f"samples of the cylinder), warm, medians of {REPEATS}, load average {os.getloadavg()[0]:.1f}:")
    with_region = _report("optimize, covering the cylinder", problem)
    without = _report("optimize, without the cylinder (baseline)", replace(problem, region=None))
    line("ratio with / without the cylinder", f"{with_region / without:.1f}", "x")
    line("both, as the demo's region section solves them", f"{with_region + without:.2f}", "s")
