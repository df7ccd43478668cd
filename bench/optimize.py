"""Design optimisation (issue 9): IPOPT against SciPy's bracket and derivative-free searches on the
same exact metric (evaluate()), measured in the same run; medians, warm (built and compiled once).

1. L3 on the thesis circle (201 samples): optimize() against scipy.optimize.minimize_scalar
   (bounded, xatol 1e-9). Target: <= 10 ms and faster than SciPy. Printed beside: the part of
   IPOPT's time spent outside the NLP's functions (its own linear algebra), which no faster
   evaluation can remove.
2. L1 + L3 on the circle and a pick-and-place cycle: optimize() against Nelder-Mead and Powell
   (bounded, xatol 1e-8). Target: <= 100 ms and >= 10 x faster than SciPy's best.
3. `rrrt optimize` as a whole process, warm and on an empty cache. Targets: <= 0.5 s, <= 5 s.
Each also through the compiled design kernel (optimize(compiled=True), --compiled: IPOPT through its
C interface with compiled callbacks), printed beside the default path: its compile is excluded from
the warm figures and included in the empty-cache one.
"""
import importlib
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench import line, median_time, verdict
from rrrt_runtime import SILENT, preset
from rrrt_runtime.core import defaults
from rrrt_runtime.model.trajectory import circle, pick_and_place

design = importlib.import_module("rrrt_runtime.design.optimize")  # the package exports a function of that name
REPEATS = 5
TARGETS = {"L3": 0.010, "L1 + L3": 0.100}
WHOLE_WARM_S, WHOLE_COLD_S = 0.5, 5.0


def _exact(problem):
    """The exact metric of a design, +inf where infeasible: what SciPy minimises."""
    def f(x):
        e = design.evaluate(problem, np.clip(np.atleast_1d(x), problem.lower, problem.upper))
        return e.energy if e.feasible else np.inf
    return f


def _outside_functions(problem, result):
    """Seconds of the last IPOPT start of `result` spent outside the NLP's functions, and its iterations."""
    solver = design._solve(problem, defaults.IPOPT_TOL, defaults.OPTIMIZE_TIME_BUDGET, False, SILENT).solver
    inside = sum(v for k, v in solver.stats().items() if k.startswith("t_wall_nlp_"))
    return result.starts[-1].seconds - inside, result.starts[-1].iterations


def one_parameter():
    from scipy.optimize import minimize_scalar

    problem = design.DesignProblem(preset("thesis-dynamics"), (circle(),))
    design.optimize(problem)  # build and compile once
    t_ipopt, result = median_time(lambda: design.optimize(problem), REPEATS)
    floor, iterations = _outside_functions(problem, result)
    design.optimize(problem, compiled=True)
    t_kernel, kernel = median_time(lambda: design.optimize(problem, compiled=True), REPEATS)
    f = _exact(problem)
    t_scipy, best = median_time(lambda: minimize_scalar(f, bounds=(problem.lower[0], problem.upper[0]),
                                                        method="bounded", options={"xatol": 1e-9}), REPEATS)
    print(f"L3 on the thesis circle, 201 samples, metric positive (medians of {REPEATS}):")
    line("IPOPT (optimize, scan included)", f"{t_ipopt * 1e3:.1f}", "ms",
         f"L3 = {result.x[0]:.9f} m, E = {result.energy:.9f} J, {iterations} iterations; "
         f"{verdict(t_ipopt <= TARGETS['L3'])} (target <= {TARGETS['L3'] * 1e3:g} ms)")
    line("  of one solve, IPOPT outside the NLP functions", f"{floor * 1e3:.1f}", "ms")
    line("IPOPT, compiled design kernel (scan included)", f"{t_kernel * 1e3:.1f}", "ms",
         f"L3 = {kernel.x[0]:.9f} m, E = {kernel.energy:.9f} J, {kernel.iterations} iterations; "
         f"{verdict(t_kernel <= TARGETS['L3'])} (target <= {TARGETS['L3'] * 1e3:g} ms)")
    line("scipy minimize_scalar (bounded, xatol 1e-9)", f"{t_scipy * 1e3:.1f}", "ms",
         f"L3 = {best.x:.9f} m, E = {best.fun:.9f} J, {best.nfev} evaluations; IPOPT / SciPy "
         f"{t_ipopt / t_scipy:.2f} {verdict(t_ipopt < t_scipy)}, compiled kernel / SciPy "
         f"{t_kernel / t_scipy:.2f} {verdict(t_kernel < t_scipy)}")


def two_parameters():
    from scipy.optimize import minimize

    problem = design.DesignProblem(preset("thesis-dynamics"), (circle(), pick_and_place()), ("L1", "L3"),
                                   (0.2, 0.5), (0.8, 1.5))
    design.optimize(problem)
    t_ipopt, result = median_time(lambda: design.optimize(problem), 3)
    design.optimize(problem, compiled=True)
    t_kernel, kernel = median_time(lambda: design.optimize(problem, compiled=True), 3)
    print("L1 + L3 on the circle and a pick-and-place cycle (medians of 3):")
    for label, t, r in (("IPOPT (optimize, scan included)", t_ipopt, result),
                        ("IPOPT, compiled design kernel (scan included)", t_kernel, kernel)):
        line(label, f"{t * 1e3:.0f}", "ms", f"x = {np.round(r.x, 9).tolist()}, E = {r.energy:.9f} J; "
             f"{verdict(t <= TARGETS['L1 + L3'])} (target <= {TARGETS['L1 + L3'] * 1e3:g} ms)")
    f, bounds = _exact(problem), list(zip(problem.lower, problem.upper))
    best = None
    for method in ("Nelder-Mead", "Powell"):
        options = {"xatol": 1e-8, "fatol": 1e-10} if method == "Nelder-Mead" else {"xtol": 1e-8, "ftol": 1e-12}
        t, r = median_time(lambda: minimize(f, problem.start, method=method, bounds=bounds, options=options), 3)
        line(f"scipy {method} from the robot's design", f"{t * 1e3:.0f}", "ms",
             f"x = {np.round(r.x, 9).tolist()}, E = {r.fun:.9f} J, {r.nfev} evaluations")
        best = t if best is None else min(best, t)
    for label, t in (("IPOPT", t_ipopt), ("compiled kernel", t_kernel)):
        line(f"SciPy's best / {label}", f"{best / t:.1f}", "x", f"{verdict(best >= 10 * t)} (target >= 10 x)")


def whole_process():
    rrrt = [sys.executable, "-m", "rrrt_runtime", "optimize"]

    def run(env, *extra):
        start = time.perf_counter()
        subprocess.run([*rrrt, *extra], capture_output=True, check=True, env=env)
        return time.perf_counter() - start

    def imports(env):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import numpy, casadi"], check=True, env=env)
        return time.perf_counter() - start

    # Bytecode cached, as a user's __pycache__ would be (as bench/startup.py measures).
    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory(prefix="rrrt-bench-pycache-") as pycache:
        env = {**base, "PYTHONPYCACHEPREFIX": pycache}
        run(env)
        run(env, "--compiled")
        warm = statistics.median(run(env) for _ in range(REPEATS))
        warm_kernel = statistics.median(run(env, "--compiled") for _ in range(REPEATS))
        baseline = statistics.median(imports(env) for _ in range(REPEATS))
        with tempfile.TemporaryDirectory() as empty:
            cold = run({**env, "RRRT_CACHE_DIR": empty})
        with tempfile.TemporaryDirectory() as empty:
            cold_kernel = run({**env, "RRRT_CACHE_DIR": empty}, "--compiled")
    print("rrrt optimize (L3 on the thesis circle with its grid search), whole process, bytecode cached:")
    line("warm", f"{warm:.2f}", "s", f"{verdict(warm <= WHOLE_WARM_S)} (target <= {WHOLE_WARM_S:g} s); "
                                      f"python -c 'import numpy, casadi' {baseline:.2f} s")
    line("warm, --compiled", f"{warm_kernel:.2f}", "s", f"{verdict(warm_kernel <= WHOLE_WARM_S)}")
    line("empty cache (every compile)", f"{cold:.2f}", "s",
         f"{verdict(cold <= WHOLE_COLD_S)} (target <= {WHOLE_COLD_S:g} s)")
    line("empty cache, --compiled (the design kernel's compile too)", f"{cold_kernel:.2f}", "s")


def run():
    one_parameter()
    two_parameters()
    whole_process()
