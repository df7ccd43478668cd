"""Whole `rrrt` processes: start-up of `rrrt ik` against the imports it cannot avoid, and the
largest `rrrt dynamics --json --brief`.

Targets (issue 9): `rrrt ik 0.06 0.06 0.3 --preset thesis-kinematics` (the thesis's first IK pose) at most 1.3x `python -c 'import numpy, casadi'`, both timed
interleaved in the same run (median of RUNS each); `rrrt dynamics --samples 1000000 --json --brief`
(stdout to /dev/null, warm cache) at most 3 s and 400 MiB peak resident memory.

Python's compiled bytecode goes to a temporary directory (PYTHONPYCACHEPREFIX), as a user's
__pycache__ would, so that every run after the first loads it; the start-up ratio is also shown
with PYTHONDONTWRITEBYTECODE=1, where each run compiles rrrt's modules (not NumPy's or CasADi's,
whose bytecode was written when they were installed) from source.
"""
import os
import statistics
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from bench import interleaved_times, line, verdict

IK_RATIO = 1.3
DYNAMICS_S = 3.0
DYNAMICS_MIB = 400
RUNS = 21
DYNAMICS_RUNS = 3


#: Runs argv[1:] and prints its peak resident memory (KiB). A child forked from this (large) bench
#: process would count the parent's pages in its peak; one forked from this small one does not.
_PEAK = ("import os, subprocess, sys; p = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL); "
         "_, status, usage = os.wait4(p.pid, 0); print(usage.ru_maxrss); sys.exit(os.waitstatus_to_exitcode(status))")


def _run(argv, env):
    """Wall seconds of one process, stdout discarded."""
    start = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, env=env, check=True)
    return time.perf_counter() - start


def _peak(argv, env):
    """Peak resident memory of one process, MiB (through _PEAK)."""
    proc = subprocess.run([sys.executable, "-S", "-c", _PEAK, *argv], stdout=subprocess.PIPE, env=env, text=True,
                          check=True)
    return int(proc.stdout) / 1024  # ru_maxrss is in KiB on Linux


def interleaved(commands, env, runs):
    """{label: median wall seconds} of the commands ({label: argv}) run in turn, `runs` rounds after one
    warm-up round (interleaved_times)."""
    return interleaved_times({label: partial(_run, argv, env) for label, argv in commands.items()}, runs)


def run():
    rrrt = str(Path(sys.executable).with_name("rrrt"))
    commands = {"rrrt ik 0.06 0.06 0.3": [rrrt, "ik", "0.06", "0.06", "0.3", "--preset", "thesis-kinematics"],
                "python -c 'import numpy, casadi'": [sys.executable, "-c", "import numpy, casadi"]}
    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory(prefix="rrrt-bench-pycache-") as pycache:
        env = {**base, "PYTHONPYCACHEPREFIX": pycache}
        print(f"Whole processes, start-up (median of {RUNS} interleaved runs, bytecode cached):")
        medians = interleaved(commands, env, RUNS)
        ik, imports = medians.values()
        line("python -c 'import numpy, casadi'", f"{imports * 1e3:.1f}", "ms")
        line("rrrt ik 0.06 0.06 0.3", f"{ik * 1e3:.1f}", "ms", f"ratio {ik / imports:.2f}  "
             f"{verdict(ik <= IK_RATIO * imports)} (target <= {IK_RATIO}x)")
        ik, imports = interleaved(commands, {**base, "PYTHONDONTWRITEBYTECODE": "1"}, RUNS).values()
        line("the same without bytecode (PYTHONDONTWRITEBYTECODE=1)", f"{ik * 1e3:.1f}", "ms",
             f"ratio {ik / imports:.2f} (imports {imports * 1e3:.1f} ms)")

        argv = [rrrt, "dynamics", "--samples", "1000000", "--json", "--brief"]
        _run(argv, env)  # warm: the compiled evaluators and the bytecode are cached
        seconds = statistics.median(_run(argv, env) for _ in range(DYNAMICS_RUNS))
        mib = max(_peak(argv, env) for _ in range(DYNAMICS_RUNS))
        print(f"rrrt dynamics --samples 1000000 --json --brief > /dev/null (median of {DYNAMICS_RUNS}, warm):")
        line("wall time", f"{seconds:.2f}", "s", f"{verdict(seconds <= DYNAMICS_S)} "
             f"(target <= {DYNAMICS_S:g} s)")
        line("peak resident memory", f"{mib:.0f}", "MiB", f"{verdict(mib <= DYNAMICS_MIB)} "
             f"(target <= {DYNAMICS_MIB} MiB)")
