"""The strength design of docs/design.md (issue 24): the lightest link-3 tube that holds a safety
factor of 15 (201 samples x 41 stations x 9 links of stress constraints), against the path it
replaced (every stress entry in IPOPT's NLP, every scanned design evaluated in full), measured in
the same run; medians.

1. `rrrt optimize --robot docs/links.toml --parameter tube_outer_3 --parameter tube_inner_3 ...
   --min-safety-factor 15` as a whole process, warm (bytecode and compiled evaluators cached).
   Target: <= 30 s (it took about 5 minutes).
2. In process, on the circle at 41 samples (at 201 the full NLP's IPOPT alone takes minutes a start):
   one IPOPT start from the scan's best design through optimize's active set against IPOPT on the
   full NLP (every entry) from the same start, each with its NLP's build; and the scan of the box
   (its lazy pieces screened first at their largest samples) against evaluate() design by design.
   The optima and energies are printed beside: they must agree.
"""
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from bench import line, median_time, verdict
from rrrt_runtime import SILENT
from rrrt_runtime.core import defaults
from rrrt_runtime.design.objectives import SafetyFactor
from rrrt_runtime.model.robot import load_robot
from rrrt_runtime.model.trajectory import circle

design = importlib.import_module("rrrt_runtime.design.optimize")  # the package exports a function of that name
ROBOT = Path(__file__).resolve().parent.parent / "docs" / "links.toml"
PARAMETERS, LOWER, UPPER, FACTOR = ("tube_outer_3", "tube_inner_3"), (0.015, 0.002), (0.06, 0.059), 15.0
ARGS = [a for name, lo, hi in zip(PARAMETERS, LOWER, UPPER) for a in ("--parameter", name)] + \
       [a for lo in LOWER for a in ("--lower", str(lo))] + [a for hi in UPPER for a in ("--upper", str(hi))] + \
       ["--min-safety-factor", f"{FACTOR:g}"]
TARGET_S = 30.0
REPEATS = 3
SAMPLES = 41


def whole_process():
    command = [sys.executable, "-m", "rrrt_runtime", "optimize", "--robot", str(ROBOT), *ARGS, "--json"]

    def run(env):
        start = time.perf_counter()
        out = subprocess.run(command, capture_output=True, check=True, env=env, text=True).stdout
        return time.perf_counter() - start, json.loads(out)

    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory(prefix="rrrt-bench-pycache-") as pycache:
        env = {**base, "PYTHONPYCACHEPREFIX": pycache}
        run(env)  # bytecode and compiled evaluators
        runs = [run(env) for _ in range(REPEATS)]
    t, data = statistics.median(r[0] for r in runs), runs[-1][1]
    print(f"rrrt optimize, the strength design of docs/design.md (201 samples), whole process, warm (median of {REPEATS}):")
    line("active set of stress samples, screened scan", f"{t:.1f}", "s",
         f"x = {np.round(data['optimum'], 9).tolist()}, E = {data['energy']:.9f} J, "
         f"{sum(s['iterations'] for s in data['starts'])} iterations in {len(data['starts'])} starts; "
         f"{verdict(t <= TARGET_S)} (target <= {TARGET_S:g} s; about 5 minutes before)")


def in_process():
    problem = design.DesignProblem(load_robot(ROBOT), (circle(samples=SAMPLES),), PARAMETERS, LOWER, UPPER,
                                   constraints=(SafetyFactor(FACTOR),))
    options = design.ipopt_options(defaults.IPOPT_TOL, defaults.OPTIMIZE_TIME_BUDGET)
    candidates = np.vstack([problem.start[None], design._candidates(problem)])

    def scan():
        return design._energies(problem, candidates, SILENT)

    def scan_in_full():
        return np.array([np.inf if e.energy is None else e.energy for e in (design.evaluate(problem, x)
                                                                            for x in candidates)])

    x0 = candidates[int(np.argmin(scan()))]

    def active_set():
        with SILENT.start("IPOPT", None, "it") as bar:
            return design._FullSolve(problem, options).run(x0, np.inf, bar)

    def full():
        nlp, lbz, ubz, g_ub, slack_start = design._nlp(problem)
        solver = ca.nlpsol("rrrt_design_full", "ipopt", nlp, options)
        sol = solver(x0=np.concatenate([x0, slack_start(x0)]), lbx=lbz, ubx=ubz, ubg=g_ub)
        stats = solver.stats()
        return (np.asarray(sol["x"]).ravel()[:len(x0)], stats["return_status"], bool(stats["success"]),
                int(stats["iter_count"]), float(sol["f"]), nlp["g"].numel())

    active_set(), full()  # CasADi's derivatives of the stress function, built once per process
    t_scan, screened = median_time(scan, REPEATS)
    t_scan_full, in_full = median_time(scan_in_full, REPEATS)
    t_active, (x_a, _, ok_a, it_a, f_a) = median_time(active_set, REPEATS)
    t_full, (x_f, _, ok_f, it_f, f_f, rows) = median_time(full, REPEATS)
    print(f"the same design on the circle at {SAMPLES} samples, in process (medians of {REPEATS}):")
    same = np.array_equal(np.isfinite(screened), np.isfinite(in_full)) and np.allclose(
        screened[np.isfinite(screened)], in_full[np.isfinite(in_full)], rtol=1e-12)
    line(f"scan of {len(candidates)} designs, lazy pieces screened", f"{t_scan:.2f}", "s",
         f"{np.isfinite(screened).sum()} feasible; the same energies as design by design: {same}")
    line("scan, every design evaluated in full (before)", f"{t_scan_full:.2f}", "s",
         f"screened / in full {t_scan / t_scan_full:.2f}")
    line("IPOPT start on the active set (NLP builds included)", f"{t_active:.2f}", "s",
         f"x = {np.round(x_a, 9).tolist()}, objective {f_a:.9f}, {it_a} iterations, converged {ok_a}")
    line(f"IPOPT on the full NLP ({rows} constraints) (before)", f"{t_full:.2f}", "s",
         f"x = {np.round(x_f, 9).tolist()}, objective {f_f:.9f}, {it_f} iterations, converged {ok_f}; "
         f"active set / full {t_active / t_full:.2f}, |dx| {np.max(np.abs(x_a - x_f)):.1e}")


def run():
    whole_process()
    in_process()
