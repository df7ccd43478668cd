"""`rrrt excite` with its defaults (the default robot, 5 harmonics, 81 samples, 2 starts) as a whole
process, beside baselines measured in the same run: `rrrt dynamics` on the trajectory it wrote (a
whole process too: start-up, the robot, one inverse dynamics) and one evaluation of the regressor
at the trajectory's samples (the objective's inner work).

Target (issue 25 item 3): the whole `rrrt excite` process at most 60 s. Its CPU time is printed
beside (what a busy machine does not inflate); the condition numbers show what the time bought.
"""
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rrrt_runtime import base_parameters, from_csv, preset, regressor

from . import line, median_time, verdict

TARGET_S = 60.0


def _process(*argv):
    """(wall s, CPU s, stdout) of one `rrrt` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "rrrt_runtime", *argv], check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, out.stdout


def run():
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "excitation.csv"
        wall, cpu, out = _process("excite", "--output", str(path), "--json", "--quiet")
        data = json.loads(out)
        d_wall, d_cpu, _ = _process("dynamics", "--trajectory-file", str(path), "--quiet")
        tr = from_csv(path)
    robot = preset("thesis-dynamics")
    base_parameters(robot)  # its compile and first call outside the timing
    t_regressor, _ = median_time(lambda: regressor(robot, tr.p, tr.pd, tr.pdd), 5)
    print(f"rrrt excite with its defaults ({data['harmonics']} harmonics, {data['samples']} samples, "
          f"{len(data['starts'])} starts, robot {data['robot']['name']}):")
    line("whole `rrrt excite` process, wall", f"{wall:.2f}", "s", f"{verdict(wall <= TARGET_S)} (target <= {TARGET_S:g} s)")
    line("whole `rrrt excite` process, CPU (user + system)", f"{cpu:.2f}", "s")
    line("condition number reached (its random start's)", f"{data['condition']:.4g}", "",
         f"start {data['start_condition']:.4g}; IPOPT {data['status']}, {data['iterations']} iterations")
    line("whole `rrrt dynamics` process on its file (baseline)", f"{d_wall:.2f}", "s",
         f"CPU {d_cpu:.2f} s; ratio {wall / d_wall:.0f} x")
    line("rrrt.regressor at its samples (baseline), median of 5", f"{t_regressor * 1e3:.2f}", "ms",
         f"ratio {wall / t_regressor:.0f} x")
