"""Distributed design evaluation (issue 24, item 7): the Pareto benchmark's problem (bench.pareto:
energy (positive) and size with the reach margins on the thesis circle, 201 samples) evaluated as
`rrrt pareto` evaluates a generation (pareto._evaluate: batches of pareto.task_size designs through
the compiled evaluators), serially in this process and on a LocalCluster of 2 worker processes
(evaluator_for(2)), measured in the same run, interleaved, medians; the workers warm (evaluators
loaded) before timing.

Target: the 2 workers >= 1.7 x serial on a population of SCALE x the Pareto benchmark's (a
generation worth sending to a cluster: at its own size, a generation is some 25 ms of work, of the
order of the cluster's round trips). Printed beside: the Pareto benchmark's own population, the
load average (the machine is shared: 2 cores) and whether every way gives the same results bit for
bit (the batches differ: a design's results must not depend on its batch).
"""
import os
import statistics
import time

import numpy as np

from bench import line, one_thread, verdict
from bench.pareto import population, search_state
from rrrt_runtime.design import pareto
from rrrt_runtime.design.distributed import SerialEvaluator, evaluator_for

SCALE = 10
WORKERS = 2
REPEATS = 5
TARGET = 1.7


def _timed(evaluator, search, X, shape):
    start = time.perf_counter()
    F, G = pareto._evaluate(evaluator, search, X, None, shape)
    return time.perf_counter() - start, (F.tobytes(), G.tobytes())


def run():
    with one_thread():
        _run()


def _run():
    search, state = search_state()
    shape = state.algorithm.problem
    small = population(search.problem)
    work = {"small": small, "large": np.concatenate([small] * SCALE)}
    serial = SerialEvaluator()
    _timed(serial, search, small, shape)  # the evaluators compiled or loaded in this process
    cluster = evaluator_for(WORKERS)
    try:
        for _ in range(4):
            _timed(cluster, search, small, shape)  # and on each worker
        times = {(way, size): [] for way in ("serial", "cluster") for size in work}
        results = {}
        for _ in range(REPEATS):
            for size, X in work.items():
                for way, evaluator in (("serial", serial), ("cluster", cluster)):
                    t, results[way, size] = _timed(evaluator, search, X, shape)
                    times[way, size].append(t)
    finally:
        cluster.close()
    t = {key: statistics.median(v) for key, v in times.items()}
    same = all(results["serial", size] == results["cluster", size] for size in work)
    print(f"Design evaluations as a Pareto generation (L1, L3; energy and size, reach, thesis circle, 201 samples), "
          f"medians of {REPEATS}, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores:")
    for size, X in (("large", work["large"]), ("small", work["small"])):
        n = len(X)
        speedup = t["serial", size] / t["cluster", size]
        target = f"; {verdict(speedup >= TARGET)} (target >= {TARGET:g} x)" if size == "large" else ""
        line(f"{n} designs: serial, in this process ({pareto.task_size(n, 1)} a task)",
             f"{t['serial', size] * 1e3:.1f}", "ms", f"{n / t['serial', size]:,.0f} designs/s")
        line(f"{n} designs: {WORKERS} local workers ({pareto.task_size(n, WORKERS)} a task)",
             f"{t['cluster', size] * 1e3:.1f}", "ms", f"{n / t['cluster', size]:,.0f} designs/s, {speedup:.2f} x serial{target}")
    line("the same results, bit for bit", "yes" if same else "NO", "", verdict(same))
