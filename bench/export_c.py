"""Standalone C export: per-call times of the exported IK, FK and inverse dynamics, measured in C.

The thesis-dynamics robot is exported (parameters baked) into a temporary directory and built by
its Makefile (-O2); a small C program calls each function N times through CasADi's calling
convention with work arrays sized once (as a controller would), cycling over the samples of the
thesis circle, and reports the median over repeats of clock_gettime(CLOCK_MONOTONIC) per call.
Baselines, timed in the same run: the same computation per call through rrrt_runtime's Python API
(inverse_kinematics, forward_kinematics from the previous sample, inverse_dynamics_at), and the
same CasADi Function evaluated by CasADi's virtual machine from Python. The C results are checked
against rrrt_runtime on every sample. No target: the export's point is no Python and no CasADi.
"""
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from functools import partial
from pathlib import Path

import casadi
import numpy as np

from bench import line as _line
from rrrt_runtime import forward_kinematics, inverse_dynamics_at, inverse_kinematics, preset
from rrrt_runtime.export.c import FK_STEPS, export_c, functions
from rrrt_runtime.model.trajectory import circle

SAMPLES = 200
CALLS = {"ik": 200_000, "fk": 20_000, "id": 50_000}
PYTHON_CALLS = 200
REPEATS = 7
WIDTH = 56
line = partial(_line, width=WIDTH)

TIMER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "rrrt.h"

typedef int (*eval_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
typedef int (*work_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int compare(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* Median over `repeats` of the time per call of `calls` calls, inputs cycling over the samples:
 * in[j] of sample i at data[j] + i * stride[j]. Work arrays are sized and checked out once. */
static double bench(eval_fn f, work_fn work, int n_in, const double **data, const int *stride, int n_out,
                    double **out, long samples, long calls, int repeats) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real **arg = calloc(sz_arg + 1, sizeof *arg);
  casadi_real **res = calloc(sz_res + 1, sizeof *res);
  casadi_int *iw = calloc(sz_iw + 1, sizeof *iw);
  casadi_real *w = calloc(sz_w + 1, sizeof *w);
  double *times = calloc(repeats, sizeof *times);
  for (int j = 0; j < n_out; ++j) res[j] = out[j];
  for (int r = 0; r < repeats; ++r) {
    double start = now();
    for (long c = 0; c < calls; ++c) {
      long i = c % samples;
      for (int j = 0; j < n_in; ++j) arg[j] = data[j] + i * stride[j];
      f(arg, res, iw, w, 0);
    }
    times[r] = (now() - start) / calls;
  }
  qsort(times, repeats, sizeof *times, compare);
  double median = times[repeats / 2];
  /* one pass over every sample for the agreement check: out[0][0..2] and the status (last output) */
  for (long i = 0; i < samples; ++i) {
    for (int j = 0; j < n_in; ++j) arg[j] = data[j] + i * stride[j];
    f(arg, res, iw, w, 0);
    printf("%.17g %.17g %.17g %.17g\n", out[0][0], out[0][1], out[0][2], out[n_out - 1][0]);
  }
  free(arg); free(res); free(iw); free(w); free(times);
  return median;
}

int main(int argc, char **argv) {
  long samples = atol(argv[1]), calls_ik = atol(argv[2]), calls_fk = atol(argv[3]), calls_id = atol(argv[4]);
  int repeats = atoi(argv[5]);
  /* stdin: per sample p, pd, pdd, theta1 (12 numbers), then the FK starts (3 per sample) */
  double *p = malloc(sizeof(double) * 3 * samples), *pd = malloc(sizeof(double) * 3 * samples),
         *pdd = malloc(sizeof(double) * 3 * samples), *theta = malloc(sizeof(double) * 3 * samples),
         *start = malloc(sizeof(double) * 3 * samples);
  for (long i = 0; i < samples; ++i)
    for (int j = 0; j < 12; ++j)
      if (scanf("%lf", &(j < 3 ? p : j < 6 ? pd : j < 9 ? pdd : theta)[3 * i + j % 3]) != 1) return 3;
  for (long i = 0; i < 3 * samples; ++i)
    if (scanf("%lf", &start[i]) != 1) return 3;
  double theta1[6], status[3], fk_p[3], residual[1], fk_status[1], tau[3], id_status[1];
  const int stride3[] = {3, 3, 3};
  const double *ik_in[] = {p}, *fk_in[] = {start, theta}, *id_in[] = {p, pd, pdd};
  double *ik_out[] = {theta1, status}, *fk_out[] = {fk_p, residual, fk_status}, *id_out[] = {tau, id_status};
  printf("ik %.6g\n", bench(rrrt_ik, rrrt_ik_work, 1, ik_in, stride3, 2, ik_out, samples, calls_ik, repeats));
  printf("fk %.6g\n", bench(rrrt_fk, rrrt_fk_work, 2, fk_in, stride3, 3, fk_out, samples, calls_fk, repeats));
  printf("id %.6g\n", bench(rrrt_inverse_dynamics, rrrt_inverse_dynamics_work, 3, id_in, stride3, 2, id_out,
                            samples, calls_id, repeats));
  return 0;
}
"""



def per_call(fn, items, repeats=REPEATS):
    """Median over repeats of the time per item of fn(item) over `items`, s."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for item in items:
            fn(item)
        times.append((time.perf_counter() - start) / len(items))
    return statistics.median(times)


def run_c(directory, stdin):
    """{name: median s per call} and {name: rows of outputs per sample} from the timing program."""
    proc = subprocess.run([str(directory / "timer"), str(SAMPLES), *(str(CALLS[n]) for n in ("ik", "fk", "id")),
                           str(REPEATS)], input=stdin, capture_output=True, text=True, check=True)
    times, rows, current = {}, {}, []
    for text in proc.stdout.splitlines():
        name, *values = text.split()
        if name in CALLS:
            times[name], rows[name], current = float(values[0]), current, []
        else:
            current.append([float(v) for v in text.split()])
    return times, rows


def run():
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None or shutil.which("make") is None:
        print(f"C export benchmark skipped: needs a C compiler ('{compiler}') and make")
        return
    robot = preset("thesis-dynamics")
    traj = circle(samples=SAMPLES)
    theta1 = np.array([inverse_kinematics(robot, p).actuated() for p in traj.p])
    starts = np.roll(traj.p, 1, axis=0)  # FK warm-started from the previous sample, as in a control loop
    stdin = "\n".join(" ".join(repr(float(v)) for v in np.concatenate(row))
                      for row in zip(traj.p, traj.pd, traj.pdd, theta1)) + "\n"
    stdin += "\n".join(" ".join(repr(float(v)) for v in s) for s in starts) + "\n"
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        export_c(robot, directory)
        subprocess.run(["make", "-C", tmp, f"CC={compiler}", "CFLAGS=-std=c99 -O2 -Wall", "librrrt.a"],
                       capture_output=True, check=True)
        (directory / "timer.c").write_text(TIMER)
        subprocess.run([compiler, "-std=c99", "-O2", "-o", str(directory / "timer"), str(directory / "timer.c"),
                        str(directory / "librrrt.a"), "-lm"], capture_output=True, check=True)
        c_times, rows = run_c(directory, stdin)

    # rows per sample: ik [theta1 of leg 1 (elbow +, -), of leg 2 (elbow +), status of leg 1],
    # fk [p, status], id [tau, status]
    rows = {name: np.array(value) for name, value in rows.items()}
    ik_err = np.abs(rows["ik"][:, 0] - theta1[:, 0]).max()
    tau = np.array([inverse_dynamics_at(robot, p, pd, pdd).tau
                    for p, pd, pdd in zip(traj.p, traj.pd, traj.pdd)])
    id_err = np.abs(rows["id"][:, :3] - tau).max() / np.abs(tau).max()
    fk_err = np.abs(rows["fk"][:, :3] - traj.p).max()
    converged = (rows["fk"][:, 3] == 1).all() and (rows["id"][:, 3] == 1).all() and (rows["ik"][:, 3] == 1).all()

    idx = np.linspace(0, SAMPLES - 1, PYTHON_CALLS).astype(int)
    py = {"ik": per_call(lambda i: inverse_kinematics(robot, traj.p[i]), idx),
          "fk": per_call(lambda i: forward_kinematics(robot, theta1[i], guess=starts[i]), idx),
          "id": per_call(lambda i: inverse_dynamics_at(robot, traj.p[i], traj.pd[i], traj.pdd[i]), idx)}
    f = functions(robot)
    vm = {"ik": per_call(lambda i: f["rrrt_ik"](traj.p[i]), idx),
          "fk": per_call(lambda i: f["rrrt_fk"](starts[i], theta1[i]), idx),
          "id": per_call(lambda i: f["rrrt_inverse_dynamics"](traj.p[i], traj.pd[i], traj.pdd[i]), idx)}

    print(f"C export ({robot.name}, parameters baked, {compiler} -O2; {SAMPLES} samples of the thesis circle; "
          f"median of {REPEATS}; casadi {casadi.__version__})")
    labels = {"ik": "IK, both elbows of every leg (rrrt_ik)",
              "fk": f"FK from the previous sample, {FK_STEPS} damped Newton steps (rrrt_fk)",
              "id": "inverse dynamics, torques (rrrt_inverse_dynamics)"}
    python = {"ik": "inverse_kinematics", "fk": "forward_kinematics", "id": "inverse_dynamics_at"}
    for name in ("ik", "fk", "id"):
        print(f"{labels[name]}:")
        line(f"C, {CALLS[name]} calls", f"{c_times[name] * 1e9:.0f}", "ns/call")
        line(f"Python rrrt_runtime.{python[name]}", f"{py[name] * 1e6:.1f}", "us/call")
        line("the same Function in CasADi's VM, from Python", f"{vm[name] * 1e6:.1f}", "us/call")
        line("ratio Python / C", f"{py[name] / c_times[name]:.0f}")
        line("ratio CasADi VM / C", f"{vm[name] / c_times[name]:.0f}")
    line("max |theta1_C - theta1_Python| (leg 1, elbow +)", f"{ik_err:.1e}", "rad")
    line("max |p_C - p_path| after FK", f"{fk_err:.1e}", "m")
    line("every sample reachable (IK, dynamics) and FK converged", "yes" if converged else "NO")
    line("max |tau_C - tau_Python| / max |tau|", f"{id_err:.1e}")
    if ik_err > 1e-12 or id_err > 1e-12 or fk_err > 1e-12 or not converged:
        raise AssertionError("the C export disagrees with rrrt_runtime: the benchmark is not honest")
