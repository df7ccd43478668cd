"""Kinematics benchmarks: batch IK and trajectory FK, each against a baseline measured in the same run.

1. IK of 10^6 poses (three legs, elbow +, wrist +, full joint vectors (N, 3, 5)) with
   inverse_kinematics_batch, against a plain vectorised NumPy version of the same closed form
   (spec section 3). Target <= 200 ns per pose.
2. FK along a 20 000-sample trajectory from a warm start with forward_kinematics_trajectory,
   against per-pose forward_kinematics (damped Newton) started from the previous solution, on a
   subset. Target <= 20 us per pose.

Figures are medians of several repeats, first-call build and compile times excluded (one warm-up
call each). NumPy's elementwise ufuncs run on one thread whatever OPENBLAS_NUM_THREADS says (no BLAS
is involved); the runtime's batch uses RRRT_THREADS threads (default: all CPUs), so it is also timed
on one thread. Targets missed print FAIL but do not change the exit status.
"""
import os

import casadi
import numpy as np

from bench import line, median_time

from rrrt_runtime import preset
from rrrt_runtime.batch import default_threads
from rrrt_runtime.kinematics import (
    forward_kinematics, forward_kinematics_trajectory, inverse_kinematics_batch,
)

IK_POSES = 10**6
IK_TARGET_NS = 200.0
FK_SAMPLES = 20_000
FK_SUBSET = 400
FK_TARGET_US = 20.0
REPEATS = 5
PHI = np.radians([0.0, 120.0, 240.0])




def numpy_ik(P, geometry):
    """Spec section 3 in vectorised NumPy: (N, 3, 5) joint vectors (elbow +, wrist +), NaN where
    unreachable; the same closed form, branch and angle range (-pi, pi] as the runtime."""
    L1, L2, R, r = geometry.L1, geometry.L2, geometry.R, geometry.r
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
    # poses in the thesis robot's working region, all reachable
    P = np.column_stack([rng.uniform(-60, 60, IK_POSES), rng.uniform(-60, 60, IK_POSES),
                         rng.uniform(250, 420, IK_POSES)])
    threads = default_threads()
    inverse_kinematics_batch(robot, P[:10])  # warm up: build and compile
    t_rt, batch = median_time(lambda: inverse_kinematics_batch(robot, P))
    t_rt1, _ = median_time(lambda: inverse_kinematics_batch(robot, P, threads=1))
    t_np, q_np = median_time(lambda: numpy_ik(P, g))
    assert batch.ok.all(), "benchmark poses must be reachable"
    diff = np.abs((batch.q - q_np + np.pi) % (2 * np.pi) - np.pi).max()
    per = lambda t: f"{t / IK_POSES * 1e9:.1f}"  # noqa: E731
    print(f"batch IK: {IK_POSES} poses, 3 legs, elbow +, wrist +, full joint vectors (N, 3, 5); "
          f"median of {REPEATS}")
    line(f"rrrt inverse_kinematics_batch ({threads} thread{'s' if threads > 1 else ''})", per(t_rt), "ns/pose")
    line("rrrt inverse_kinematics_batch (1 thread)", per(t_rt1), "ns/pose")
    line("NumPy closed form (1 thread)", per(t_np), "ns/pose")
    line(f"ratio NumPy / rrrt ({threads} threads)", f"{t_np / t_rt:.2f}")
    line("ratio NumPy / rrrt (1 thread)", f"{t_np / t_rt1:.2f}")
    line("max |q_rrrt - q_numpy| (agreement check)", f"{diff:.2e}", "rad")
    ok = t_rt / IK_POSES * 1e9 <= IK_TARGET_NS
    line(f"target <= {IK_TARGET_NS:.0f} ns/pose", "PASS" if ok else "FAIL")
    if diff > 1e-9:
        raise AssertionError(f"runtime and NumPy IK disagree by {diff:.3g} rad: the benchmark is not honest")


def bench_fk(robot):
    t = np.linspace(0.0, 2 * np.pi, FK_SAMPLES)
    path = np.column_stack([40 * np.cos(t), 40 * np.sin(2 * t), 330 + 30 * np.sin(t)])
    batch = inverse_kinematics_batch(robot, path)
    assert batch.ok.all() and not batch.singular.any()
    theta1 = batch.q[..., 0]
    forward_kinematics_trajectory(robot, theta1, path[0])  # warm up: build the mapaccum
    t_traj, P = median_time(lambda: forward_kinematics_trajectory(robot, theta1, path[0]))

    def per_pose():
        p, out = path[0], np.empty((FK_SUBSET, 3))
        for i in range(FK_SUBSET):
            p = out[i] = forward_kinematics(robot, theta1[i], guess=p).p
        return out

    per_pose()
    t_pp, P_pp = median_time(per_pose)
    us_traj, us_pp = t_traj / FK_SAMPLES * 1e6, t_pp / FK_SUBSET * 1e6
    print(f"FK along a trajectory: {FK_SAMPLES} samples from a warm start (baseline on the first "
          f"{FK_SUBSET}); median of {REPEATS}")
    line("rrrt forward_kinematics_trajectory", f"{us_traj:.2f}", "us/pose")
    line("rrrt forward_kinematics per pose, previous as guess", f"{us_pp:.1f}", "us/pose")
    line("ratio per-pose / trajectory", f"{us_pp / us_traj:.0f}")
    line("max |p_trajectory - p_path| (accuracy check)", f"{np.abs(P - path).max():.2e}", "mm")
    line("max |p_trajectory - p_per_pose|", f"{np.abs(P[:FK_SUBSET] - P_pp).max():.2e}", "mm")
    line(f"target <= {FK_TARGET_US:.0f} us/pose", "PASS" if us_traj <= FK_TARGET_US else "FAIL")


def run():
    robot = preset("thesis-kinematics")
    print(f"kinematics benchmarks ({robot.name}; {os.cpu_count()} CPUs, RRRT_THREADS="
          f"{os.environ.get('RRRT_THREADS', 'unset')}; numpy {np.__version__}, casadi {casadi.__version__})")
    bench_ik(robot, np.random.default_rng(0))
    bench_fk(robot)
