"""Pareto search (issue 24), serial, one thread (RRRT_THREADS=1: figures per core); warm (compiled once).

1. Design evaluations per second for energy (positive) and size with the reach margins on the thesis
   circle (201 samples), a population of POPULATION designs in batches through the SerialEvaluator
   (pareto.evaluate_generation), against optimize.evaluate design by design in the same run. Target:
   >= 2,000 a second.
2. Overhead per generation: a generation's wall time (pymoo's ask and tell, the hypervolume) beyond
   its evaluations, NSGA-II on that problem. Target: <= 50 ms.
"""
import time
from dataclasses import replace

import numpy as np

from bench import line, median_time, one_thread, verdict
from rrrt_runtime import preset
from rrrt_runtime.design import pareto
from rrrt_runtime.design.distributed import SerialEvaluator
from rrrt_runtime.design.optimize import DesignProblem, evaluate
from rrrt_runtime.model.trajectory import circle

POPULATION = 200
GENERATIONS = 10
TARGET_RATE = 2000.0
TARGET_OVERHEAD_S = 0.050


class _Timed(SerialEvaluator):
    """The serial evaluator, adding up the seconds its maps take."""

    seconds = 0.0

    def map(self, function, items):
        start = time.perf_counter()
        try:
            return super().map(function, items)
        finally:
            self.seconds += time.perf_counter() - start


def run():
    with one_thread():
        _run()


def search_state():
    """The benchmark's search (energy and size, reach margins, the thesis circle) and a fresh state."""
    problem = DesignProblem(preset("thesis-dynamics"), (circle(),), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5),
                            metric=("positive", "size"))
    search = pareto._Search(problem, None)
    settings = {"problem": "bench", "objectives": problem.metrics, "population": POPULATION,
                "generations": GENERATIONS, "seed": 0}
    return search, pareto._new_state(settings, search, search.evaluation(None))


def _run():
    search, state = search_state()
    problem = search.problem
    X = population(problem)
    shape = state.algorithm.problem
    evaluator = SerialEvaluator()
    pareto._evaluate(evaluator, search, X, None, shape)  # compile once
    t_batch, (F, _) = median_time(lambda: pareto._evaluate(evaluator, search, X, None, shape), 5)
    single = replace(problem, metric="positive")
    t_one, energies = median_time(lambda: [evaluate(single, x) for x in X], 3)
    same = all((e.energy is None) == (not np.isfinite(f)) and (e.energy is None or abs(e.energy - f) <= 1e-12 * abs(f))
               for e, f in zip(energies, F[:, 0]))
    rate, baseline = POPULATION / t_batch, POPULATION / t_one
    print(f"Pareto evaluations: energy (positive) + size, reach margins, thesis circle (201 samples), "
          f"{POPULATION} designs, 1 thread:")
    line("batched (pareto's evaluation, serial evaluator)", f"{rate:,.0f}", "designs/s",
         f"{verdict(rate >= TARGET_RATE)} (target >= {TARGET_RATE:,.0f}); the same energies as evaluate: "
         f"{verdict(same)}")
    line("optimize.evaluate, design by design", f"{baseline:,.0f}", "designs/s",
         f"batched / one by one {rate / baseline:.1f} x")

    timed = _Timed()
    start = time.perf_counter()
    for _ in range(GENERATIONS):
        pareto._generation(state, search, timed)
    total = time.perf_counter() - start
    overhead = (total - timed.seconds) / GENERATIONS
    line(f"overhead per generation (NSGA-II, {POPULATION} designs)", f"{overhead * 1e3:.1f}", "ms",
         f"{verdict(overhead <= TARGET_OVERHEAD_S)} (target <= {TARGET_OVERHEAD_S * 1e3:g} ms); a generation "
         f"{total / GENERATIONS * 1e3:.1f} ms in all, hypervolume {state.hypervolume[-1]:.6g} J·m")


def population(problem):
    """POPULATION random designs in the problem's box (the same in bench.distributed)."""
    return np.random.default_rng(1).uniform(problem.lower, problem.upper, (POPULATION, len(problem.parameters)))
