"""Kinematics benchmarks (issue 9), each figure beside a baseline measured in the same run.

1. Batch IK (three legs, elbow +, wrist +, full joint vectors (N, 3, 5)) of 10^4 poses (in cache)
   and 10^6 poses with inverse_kinematics_batch, against a plain vectorised NumPy version of the
   same closed form (spec section 3). Targets: <= 60 ns/pose at 10^6 on one thread, and >= 4x
   faster than NumPy at both sizes. Also printed: the runtime writing into a reused out= buffer
   (no new memory to fault in; NumPy still allocates), a variant beside the figures, not instead.
2. FK of one pose from the default guess ("cold"), forward_kinematics, against
   scipy.optimize.fsolve with the analytic Jacobian (spec section 4 in NumPy) from the same
   guess. Targets: <= 40 us and >= 4x faster.
3. forward_kinematics_all (every assembly mode from a grid of starts) against fsolve from the
   same starts. Target <= 1 ms.
4. FK along a 20 000-sample trajectory from a warm start, forward_kinematics_trajectory, against
   fsolve per sample started from the previous solution (on a subset). Target <= 1.5 us/pose.

Figures are medians of several repeats, after one warm-up call each (builds and compiles excluded).
NumPy's elementwise ufuncs run on one thread; the runtime's batch uses RRRT_THREADS threads
(default: all CPUs), so it is timed on one thread too. Targets missed print FAIL, and the run exits 1.
"""
import os

import casadi
import numpy as np
from scipy.optimize import fsolve

from bench import line, median_time, verdict
from rrrt_runtime import preset
from rrrt_runtime.compute.batch import default_threads
from rrrt_runtime.model.kinematics import (
    default_guess,
    fk_starts,
    forward_kinematics,
    forward_kinematics_all,
    forward_kinematics_trajectory,
    inverse_kinematics_batch,
)

IK_SIZES = (10**4, 10**6)
IK_TARGET_NS = 60.0
IK_OUT_PER_POSE = 18  # values of inverse_kinematics_batch's out= per pose (its docstring)
SPEEDUP_TARGET = 4.0
FK_COLD_TARGET_US = 40.0
FK_ALL_TARGET_MS = 1.0
FK_SAMPLES = 20_000
FK_SUBSET = 400
FK_TRAJ_TARGET_US = 1.5
REPEATS = 7
PHI = np.radians([0.0, 120.0, 240.0])


def numpy_ik(P, geometry):
    """Spec section 3 in vectorised NumPy: (N, 3, 5) joint vectors (elbow +, wrist +), NaN where
    unreachable; the same closed form, branch and angle range (-pi, pi] as the runtime."""
    assert not geometry.per_leg  # the benchmarked presets' legs are identical
    L1, L2, R, r = geometry.L1[0], geometry.L2[0], geometry.R[0], geometry.r[0]
    p1, p2, z = P[:, 0], P[:, 1], P[:, 2]
    out = np.empty((len(P), 3, 5))
    two_pi = 2 * np.pi
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in range(3):
            L3, c, s = geometry.L3[k], np.cos(PHI[k]), np.sin(PHI[k])
            x = c * p1 + s * p2 + (r - R)
            s3 = (c * p2 - s * p1) / L3
            c3 = np.sqrt(1 - s3 * s3)
            b = L2 + L3 * c3
            c2 = (x * x + z * z - L1 * L1 - b * b) / (2 * L1 * b)
            s2 = np.sqrt(1 - c2 * c2)
            u, v = b * s2, L1 + b * c2
            th1 = np.arctan2(z * v - x * u, x * v + z * u)  # atan2(z, x) - atan2(u, v) in one
            th2 = np.arctan2(s2, c2)
            th3 = np.arctan2(s3, c3)
            th5 = -np.pi - th1 - th2
            th5 -= two_pi * np.ceil((th5 - np.pi) / two_pi)
            q = out[:, k]
            q[:, 0] = np.where(th1 <= -np.pi, th1 + two_pi, th1)
            q[:, 1] = th2
            q[:, 2] = th3
            q[:, 3] = -th3
            q[:, 4] = th5
    return out


def bench_ik(robot, rng):
    g = robot.geometry
    n_max = max(IK_SIZES)
    # poses in the thesis robot's working region, all reachable
    P = np.column_stack([rng.uniform(-0.06, 0.06, n_max), rng.uniform(-0.06, 0.06, n_max),
                         rng.uniform(0.25, 0.42, n_max)])  # m
    threads = default_threads()
    inverse_kinematics_batch(robot, P[:10])  # warm up: build and compile
    print(f"batch IK: 3 legs, elbow +, wrist +, full joint vectors (N, 3, 5); median of {REPEATS}")
    for n in IK_SIZES:
        Q = P[:n]
        repeats = REPEATS if n > 10**5 else 10 * REPEATS
        t_np, q_np = median_time(lambda: numpy_ik(Q, g), repeats)
        t_rt1, batch = median_time(lambda: inverse_kinematics_batch(robot, Q, threads=1), repeats)
        t_rt, _ = median_time(lambda: inverse_kinematics_batch(robot, Q), repeats)
        buffer = np.empty(IK_OUT_PER_POSE * n)
        t_out, reused = median_time(lambda: inverse_kinematics_batch(robot, Q, threads=1, out=buffer), repeats)
        assert batch.ok.all(), "benchmark poses must be reachable"
        if not (np.array_equal(reused.q, batch.q) and np.array_equal(reused.singular, batch.singular)):
            raise AssertionError("inverse_kinematics_batch with out= differs from without")
        diff = np.abs((batch.q - q_np + np.pi) % (2 * np.pi) - np.pi).max()
        if diff > 1e-12:
            raise AssertionError(f"runtime and NumPy IK disagree by {diff:.3g} rad: the benchmark is not honest")
        per = lambda t: f"{t / n * 1e9:.1f}"  # noqa: E731
        line(f"{n:.0e} poses: rrrt, 1 thread", per(t_rt1), "ns/pose")
        line(f"{n:.0e} poses: rrrt, {threads} thread{'s' if threads > 1 else ''}", per(t_rt), "ns/pose")
        line(f"{n:.0e} poses: NumPy closed form (1 thread)", per(t_np), "ns/pose")
        line(f"{n:.0e} poses: ratio NumPy / rrrt (1 thread)", f"{t_np / t_rt1:.2f}", "",
             f"{verdict(t_np / t_rt1 >= SPEEDUP_TARGET)} (target >= {SPEEDUP_TARGET:.0f})")
        line(f"{n:.0e} poses: ratio NumPy / rrrt ({threads} threads)", f"{t_np / t_rt:.2f}")
        line(f"{n:.0e} poses: rrrt, 1 thread, reused out= buffer", per(t_out), "ns/pose")
        line(f"{n:.0e} poses: ratio NumPy (new arrays) / rrrt (out=)", f"{t_np / t_out:.2f}")
        line(f"{n:.0e} poses: max |q_rrrt - q_numpy| (agreement)", f"{diff:.2e}", "rad")
        if n == max(IK_SIZES):
            for label, t in (("", t_rt1), (", out=", t_out)):
                ok = t / n * 1e9 <= IK_TARGET_NS
                line(f"target <= {IK_TARGET_NS:.0f} ns/pose at {n:.0e}, 1 thread{label}", verdict(ok))


def _fk_numpy(robot, theta1):
    """F(p) (3,) and its analytic Jacobian dF/dp (3, 3) for fsolve: spec section 4 in NumPy."""
    g = robot.geometry
    assert not g.per_leg  # the benchmarked presets' legs are identical
    L1, L2, L3, R, r = g.L1[0], g.L2[0], np.asarray(g.L3, dtype=float), g.R[0], g.r[0]
    c, s = np.cos(PHI), np.sin(PHI)
    ex = np.column_stack([c, s, np.zeros(3)])
    ey = np.column_stack([-s, c, np.zeros(3)])
    ez = np.array([0.0, 0.0, 1.0])
    c1, s1 = np.cos(theta1), np.sin(theta1)

    def parts(p):
        x = c * p[0] + s * p[1] + r - R
        y = -s * p[0] + c * p[1]
        return x - L1 * c1, p[2] - L1 * s1, y, np.sqrt(L3**2 - y**2)

    def F(p):
        a, b, _, S = parts(p)
        return a**2 + b**2 - (L2 + S) ** 2

    def J(p):
        a, b, y, S = parts(p)
        return 2 * a[:, None] * ex + 2 * b[:, None] * ez + (2 * (L2 + S) * y / S)[:, None] * ey

    return F, J


def _fsolve(F, J, start):
    return fsolve(F, start, fprime=J, full_output=True)[0]


def bench_fk_cold(robot):
    p_true = np.array([0.06, 0.06, 0.3])  # m
    theta1 = inverse_kinematics_batch(robot, p_true[None]).q[0, :, 0]
    guess = default_guess(robot)
    F, J = _fk_numpy(robot, theta1)
    forward_kinematics(robot, theta1)  # warm up: build and compile
    t_rt, sol = median_time(lambda: forward_kinematics(robot, theta1), 50 * REPEATS)
    t_fs, p_fs = median_time(lambda: _fsolve(F, J, guess), 50 * REPEATS)
    print(f"FK of one pose from the default guess {guess.tolist()} (cold); median of {50 * REPEATS}")
    line("rrrt forward_kinematics", f"{t_rt * 1e6:.1f}", "us", f"{sol.iterations} iterations")
    line("scipy fsolve + analytic Jacobian", f"{t_fs * 1e6:.1f}", "us")
    line("ratio fsolve / rrrt", f"{t_fs / t_rt:.2f}", "",
         f"{verdict(t_fs / t_rt >= SPEEDUP_TARGET)} (target >= {SPEEDUP_TARGET:.0f})")
    scale2 = robot.geometry.scale ** 2
    line("max |F| / scale^2: rrrt, fsolve", f"{sol.residual:.1e}, {np.abs(F(p_fs)).max() / scale2:.1e}")
    line("|p_rrrt - p|, |p_fsolve - p|", f"{np.abs(sol.p - p_true).max():.1e}, "
         f"{np.abs(p_fs - p_true).max():.1e}", "m")
    line(f"target <= {FK_COLD_TARGET_US:.0f} us", verdict(t_rt * 1e6 <= FK_COLD_TARGET_US))


def bench_fk_all(robot):
    p_true = np.array([0.06, 0.06, 0.3])  # m
    theta1 = inverse_kinematics_batch(robot, p_true[None]).q[0, :, 0]
    forward_kinematics_all(robot, theta1)  # warm up
    t_rt, modes = median_time(lambda: forward_kinematics_all(robot, theta1), 5 * REPEATS)
    F, J = _fk_numpy(robot, theta1)
    starts = fk_starts(robot, 6)  # forward_kinematics_all's default grid
    def baseline():
        with np.errstate(all="ignore"):
            return [_fsolve(F, J, start) for start in starts]

    t_fs, _ = median_time(baseline, REPEATS)
    print(f"forward_kinematics_all: every assembly mode from {len(starts)} starts; median of {5 * REPEATS}")
    line("rrrt forward_kinematics_all", f"{t_rt * 1e3:.2f}", "ms", f"{len(modes)} modes")
    line("scipy fsolve from the same starts", f"{t_fs * 1e3:.2f}", "ms")
    line("ratio fsolve / rrrt", f"{t_fs / t_rt:.1f}")
    line(f"target <= {FK_ALL_TARGET_MS:.0f} ms", verdict(t_rt * 1e3 <= FK_ALL_TARGET_MS))


def bench_fk_trajectory(robot):
    t = np.linspace(0.0, 2 * np.pi, FK_SAMPLES)
    path = np.column_stack([0.04 * np.cos(t), 0.04 * np.sin(2 * t), 0.33 + 0.03 * np.sin(t)])  # m
    batch = inverse_kinematics_batch(robot, path)
    assert batch.ok.all() and not batch.singular.any()
    theta1 = batch.q[..., 0]
    forward_kinematics_trajectory(robot, theta1, path[0])  # warm up: build and compile
    t_traj, P = median_time(lambda: forward_kinematics_trajectory(robot, theta1, path[0]), REPEATS)

    def per_pose():
        p, out = path[0], np.empty((FK_SUBSET, 3))
        for i in range(FK_SUBSET):
            F, J = _fk_numpy(robot, theta1[i])
            p = out[i] = _fsolve(F, J, p)
        return out

    t_fs, P_fs = median_time(per_pose, 3)
    us_traj, us_fs = t_traj / FK_SAMPLES * 1e6, t_fs / FK_SUBSET * 1e6
    print(f"FK along a trajectory: {FK_SAMPLES} samples from a warm start (baseline on the first "
          f"{FK_SUBSET}); median of {REPEATS}")
    line("rrrt forward_kinematics_trajectory", f"{us_traj:.2f}", "us/pose")
    line("scipy fsolve per pose, previous as guess", f"{us_fs:.1f}", "us/pose")
    line("ratio fsolve / rrrt", f"{us_fs / us_traj:.0f}")
    line("max |p_trajectory - p_path| (accuracy check)", f"{np.abs(P - path).max():.2e}", "m")
    line(f"target <= {FK_TRAJ_TARGET_US} us/pose", verdict(us_traj <= FK_TRAJ_TARGET_US))


def run():
    robot = preset("thesis-kinematics")
    print(f"kinematics benchmarks ({robot.name}; {os.cpu_count()} CPUs, RRRT_THREADS="
          f"{os.environ.get('RRRT_THREADS', 'unset')}; numpy {np.__version__}, casadi {casadi.__version__}; "
          f"load average {os.getloadavg()[0]:.2f})")
    bench_ik(robot, np.random.default_rng(0))
    bench_fk_cold(robot)
    bench_fk_all(robot)
    bench_fk_trajectory(robot)
