"""`rrrt plan` for the demo's pick-and-place (7 corners, 1 s, 50 intervals, --rest): compiled NLP vs
CasADi's interpreter on the same NLP.

Target (issue 14): the whole `rrrt plan` process at most 2 s warm (the compiled NLP in the cache).
Measured in the same run: the process's wall and CPU time (CPU time is what a busy machine does
not inflate), plan() alone with the compiled NLP, and plan() with the interpreted NLP (the
baseline, and the same local optimum).
"""
import resource
import subprocess
import sys
import time

from rrrt_runtime import preset
from rrrt_runtime.core import defaults
from rrrt_runtime.design.plan import PlanProblem, plan
from rrrt_runtime.model.trajectory import pick_and_place_waypoints

from . import line, median_time, verdict

TARGET_S = 2.0
REPEATS = 5


def _process():
    """Wall and CPU seconds of one `rrrt plan` process."""
    argv = [sys.executable, "-m", "rrrt_runtime", "plan", "--duration", str(defaults.PICK_AND_PLACE["cycle_time"]),
            "--intervals", str(defaults.PLAN_INTERVALS), "--rest"]
    for w in pick_and_place_waypoints():
        argv += ["--waypoint", *(repr(float(c)) for c in w)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def run():
    problem = PlanProblem(preset("thesis-dynamics"), pick_and_place_waypoints(), defaults.PICK_AND_PLACE["cycle_time"],
                          intervals=defaults.PLAN_INTERVALS, rest=True)
    start = time.perf_counter()
    plan(problem, compiled=True)  # builds the compiled NLP into the cache if it is not there
    cold = time.perf_counter() - start
    t_compiled, compiled = median_time(lambda: plan(problem, compiled=True), REPEATS)
    t_interpreted, interpreted = median_time(lambda: plan(problem, compiled=False), 3)
    runs = sorted(_process() for _ in range(REPEATS))
    wall, cpu = runs[REPEATS // 2][0], sorted(r[1] for r in runs)[REPEATS // 2]
    print(f"rrrt plan, pick-and-place (7 corners, {problem.duration:g} s, {problem.intervals} intervals, --rest), "
          f"medians of {REPEATS} (interpreted: of 3):")
    line("first plan() in this run (compiles if the cache is cold)", f"{cold:.3f}", "s")
    line("plan(), compiled NLP", f"{t_compiled:.3f}", "s",
         f"{compiled.iterations} iterations, E = {compiled.energy:.9f} J")
    line("plan(), interpreted NLP (baseline)", f"{t_interpreted:.3f}", "s",
         f"{interpreted.iterations} iterations, E = {interpreted.energy:.9f} J; "
         f"ratio {t_interpreted / t_compiled:.1f} x")
    line("whole `rrrt plan` process, wall", f"{wall:.3f}", "s",
         f"{verdict(wall <= TARGET_S)} (target <= {TARGET_S} s)")
    line("whole `rrrt plan` process, CPU (user + system)", f"{cpu:.3f}", "s",
         f"{verdict(cpu <= TARGET_S)} (the wall time on an idle core)")
