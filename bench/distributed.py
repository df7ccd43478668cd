"""Distributed design evaluation (issue 24, item 7): the Pareto benchmark's population (bench.pareto:
energy (positive) and size with the reach margins on the thesis circle, 201 samples) evaluated as
`rrrt pareto` evaluates a generation, through the batched evaluators (pareto.evaluate_generation on
(pickled problem, designs) items), serially in this process and on a LocalCluster of 2 worker
processes (evaluator_for(2)), measured in the same run, interleaved, medians; the workers warm
(evaluators loaded) before timing.

Target: the 2 workers >= 1.7 x serial, at pareto.BATCH_DESIGNS designs a task, on a population of
SCALE x the Pareto benchmark's (a generation worth sending to a cluster: at its own size, a
generation is some 25 ms of work, of the order of the cluster's round trips). Printed beside: the
Pareto benchmark's own population, the load average (the machine is shared: 2 cores) and whether
every way gives the same results bit for bit.
"""
import os
import pickle
import statistics
import time

import numpy as np

from bench import line, one_thread, verdict
from bench.pareto import POPULATION, population
from rrrt_runtime import DesignProblem, circle, preset
from rrrt_runtime.design.distributed import SerialEvaluator, batches, evaluator_for
from rrrt_runtime.design.pareto import BATCH_DESIGNS, evaluate_generation

SCALE = 10
WORKERS = 2
REPEATS = 5
TARGET = 1.7


def _timed(evaluator, items):
    start = time.perf_counter()
    results = evaluator.map(evaluate_generation, items)
    return time.perf_counter() - start, results


def _bits(results):
    return [(f.tobytes(), g.tobytes()) for f, g in results]


def run():
    with one_thread():
        _run()


def _run():
    problem = DesignProblem(preset("thesis-dynamics"), (circle(),), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5),
                            metric=("positive", "size"))
    blob = pickle.dumps(problem, protocol=pickle.HIGHEST_PROTOCOL)
    small = population(problem)
    large = np.concatenate([small] * SCALE)
    work = {"small": [(blob, x) for x in batches(small, BATCH_DESIGNS)],
            "large": [(blob, x) for x in batches(large, BATCH_DESIGNS)]}
    serial = SerialEvaluator()
    serial.map(evaluate_generation, work["small"][:1])  # the evaluators compiled or loaded in this process
    cluster = evaluator_for(WORKERS)
    try:
        cluster.map(evaluate_generation, work["small"][:WORKERS] * 4)  # and on each worker
        times = {(way, size): [] for way in ("serial", "cluster") for size in work}
        results = {}
        for _ in range(REPEATS):
            for size, items in work.items():
                for way, evaluator in (("serial", serial), ("cluster", cluster)):
                    t, results[way, size] = _timed(evaluator, items)
                    times[way, size].append(t)
    finally:
        cluster.close()
    t = {key: statistics.median(v) for key, v in times.items()}
    same = all(_bits(results["serial", size]) == _bits(results["cluster", size]) for size in work)
    load = os.getloadavg()[0]
    print(f"Design evaluations as a Pareto generation (L1, L3; energy and size, reach, thesis circle, 201 samples), "
          f"{BATCH_DESIGNS} designs a task, medians of {REPEATS}, load average {load:.1f} on {os.cpu_count()} cores:")
    for size, n in (("large", len(large)), ("small", len(small))):
        speedup = t["serial", size] / t["cluster", size]
        target = f"; {verdict(speedup >= TARGET)} (target >= {TARGET:g} x)" if size == "large" else ""
        line(f"{n} designs: serial, in this process", f"{t['serial', size] * 1e3:.1f}", "ms",
             f"{n / t['serial', size]:,.0f} designs/s")
        line(f"{n} designs: {WORKERS} local workers", f"{t['cluster', size] * 1e3:.1f}", "ms",
             f"{n / t['cluster', size]:,.0f} designs/s, {speedup:.2f} x serial{target}")
    line("the same results, bit for bit", "yes" if same else "NO", "", verdict(same))
