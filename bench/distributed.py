"""Distributed design evaluation (issue 24, item 7): one population of designs evaluated serially
in this process and on a LocalCluster of 2 worker processes (evaluator_for(2)), measured in the same
run, interleaved, medians; the workers warm (evaluators loaded) before timing.

The population: POPULATION designs of L1 and L3 in the box of `rrrt optimize`'s example, energy
(positive) and reach margins on the thesis circle (201 samples), through evaluate_batch. Target: the
2 workers >= 1.7 x serial at BATCH designs a task. Printed beside: the same at SMALL_BATCH designs a
task, where each task's transfer and scheduling (milliseconds) is no longer amortised, the load
average (the machine is shared: 2 cores) and whether both give the same results bit for bit.
"""
import os
import statistics
import time
from functools import partial

import numpy as np

from bench import line, verdict
from rrrt_runtime import DesignProblem, circle, preset
from rrrt_runtime.design.distributed import SerialEvaluator, batches, evaluate_batch, evaluator_for

POPULATION = 1000
BATCH = 125
SMALL_BATCH = 5
WORKERS = 2
REPEATS = 3
TARGET = 1.7


def _timed(evaluator, function, items):
    start = time.perf_counter()
    results = evaluator.map(function, items)
    return time.perf_counter() - start, results


def _bits(results):
    return [(e.feasible, repr(e.energy), repr(e.worst_margin)) for batch in results for e in batch]


def run():
    problem = DesignProblem(preset("thesis-dynamics"), (circle(),), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5))
    lower, upper = np.asarray(problem.lower), np.asarray(problem.upper)
    designs = lower + np.random.default_rng(0).random((POPULATION, 2)) * (upper - lower)
    function = partial(evaluate_batch, problem)
    serial = SerialEvaluator()
    large, small = batches(designs, BATCH), batches(designs, SMALL_BATCH)
    serial.map(function, large[:1])  # the evaluators compiled or loaded in this process
    cluster = evaluator_for(WORKERS)
    try:
        cluster.map(function, large[:WORKERS])  # and on each worker
        times = {"serial": [], "large": [], "small": []}
        for _ in range(REPEATS):
            t, reference = _timed(serial, function, large)
            times["serial"].append(t)
            t, distributed = _timed(cluster, function, large)
            times["large"].append(t)
            t, fine = _timed(cluster, function, small)
            times["small"].append(t)
    finally:
        cluster.close()
    t_serial, t_large, t_small = (statistics.median(times[k]) for k in ("serial", "large", "small"))
    same = _bits(reference) == _bits(distributed) == _bits(fine)
    load = os.getloadavg()[0]
    print(f"{POPULATION} design evaluations (L1, L3; energy and reach, thesis circle, 201 samples), medians of "
          f"{REPEATS}, load average {load:.1f} on {os.cpu_count()} cores:")
    line("serial, in this process", f"{t_serial * 1e3:.0f}", "ms", f"{POPULATION / t_serial:.0f} designs/s")
    speedup = t_serial / t_large
    line(f"{WORKERS} local workers, {BATCH} designs a task", f"{t_large * 1e3:.0f}", "ms",
         f"{POPULATION / t_large:.0f} designs/s, {speedup:.2f} x serial; {verdict(speedup >= TARGET)} "
         f"(target >= {TARGET:g} x)")
    line(f"{WORKERS} local workers, {SMALL_BATCH} designs a task", f"{t_small * 1e3:.0f}", "ms",
         f"{t_serial / t_small:.2f} x serial: {(t_small - t_large) / (len(small) - len(large)) * 1e3:.2f} ms more "
         "per task")
    line("the same results, bit for bit", "yes" if same else "NO", "", verdict(same))
