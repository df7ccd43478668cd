"""Energy- and time-optimal motion planning (rrrt_runtime/plan.py, `rrrt plan`).

Checked against what does not share the planner's code:
- the inverse dynamics (`rrrt dynamics --trajectory-file`) of the planned CSV gives the plan's
  torques at its samples and its energy to the quadrature error, which shrinks with the intervals;
- the planned continuous motion resampled ten times finer than the optimiser's grid keeps every
  bound (reach, singularities) and its energy converges to the plan's;
- the plan is never worse than the cycloidal moves through the same waypoints in the same time
  (a feasible motion of the same problem); the time-optimal plan is no slower than the cycloidal
  motion slowed down until it meets the torque bound (found by bisection);
- IPOPT's solution satisfies the NLP's first-order optimality conditions (KKT), evaluated from the
  problem's own derivatives.
"""
import ctypes
import dataclasses
import json
import os
import shutil
import threading

import numpy as np
import pytest
from test_cache import (
    GCC,
    VERSION,
    cache,  # noqa: F401 (a fixture)
    calls,
    compiles,
    fake_cc,
    new_run,
    warnings_of,
)
from test_cli import assert_user_error, run

import rrrt_runtime as rrrt
from rrrt_runtime import ConvergenceError, InputError, UnreachableError
from rrrt_runtime.compute import batch
from rrrt_runtime.design.plan import PlanProblem, plan, prepare, reference

WAYPOINTS = np.array([[-0.1, 0.0, 1.0], [0.1, 0.05, 1.02]])
DURATION = 0.4
TORQUE_BOUND = 30.0  # N·m: the cycloidal motion needs more at DURATION


@pytest.fixture(scope="module")
def robot():
    return rrrt.preset("thesis-dynamics")


@pytest.fixture(scope="module")
def plans(robot, once):
    """The same plan on 6 and 12 intervals, with the KKT residuals; once per run."""
    return once("plan-plans", lambda: {n: plan(PlanProblem(robot, WAYPOINTS, DURATION, intervals=n, rest=True),
                                               check_kkt=True) for n in (6, 12)})


def test_the_plan_beats_the_cycloidal_moves(plans):
    for result in plans.values():
        assert result.status == "Solve_Succeeded"
        assert result.reference_energy is not None and result.energy < result.reference_energy
        assert result.duration == DURATION
        tr = result.trajectory
        np.testing.assert_allclose(tr.p[0], WAYPOINTS[0], atol=1e-9)
        np.testing.assert_allclose(tr.p[-1], WAYPOINTS[-1], atol=1e-9)
        assert np.abs(tr.pd[[0, -1]]).max() <= 1e-9 and np.abs(tr.pdd[[0, -1]]).max() <= 1e-9  # --rest


def test_a_smooth_metric_needs_no_slacks_and_beats_the_cycloidal_moves(robot):
    # 8 intervals: on 4 the piecewise-linear acceleration cannot follow the cycloidal law closely
    # enough (it is then not a feasible point of the plan's NLP) and the plan comes out 2 % worse
    result = plan(PlanProblem(robot, WAYPOINTS, DURATION, metric="quadratic", intervals=8, rest=True))
    assert result.status == "Solve_Succeeded" and result.energy < result.reference_energy


def test_kkt_conditions_hold_at_the_solution(plans):
    for result in plans.values():
        assert result.kkt["stationarity"] <= 1e-6
        assert result.kkt["violation"] <= 1e-8
        assert result.kkt["complementarity"] <= 1e-6


def test_the_csv_through_rrrt_dynamics_gives_the_plans_torques_and_energy(plans, robot, tmp_path):
    errors = []
    for n, result in plans.items():
        path = tmp_path / f"plan{n}.csv"
        rrrt.to_csv(result.trajectory, path)
        code, out, err = run("dynamics", "--trajectory-file", path, "--brief", "--json")
        assert code == 0 and "disagree" not in err, err  # the collocation is exact: the columns agree
        data = json.loads(out)
        own = rrrt.inverse_dynamics(robot, result.trajectory)
        np.testing.assert_allclose(data["tau"], own.tau, rtol=1e-12, atol=1e-12)
        errors.append(abs(data["energy"]["positive"] - result.quadrature_energy))
    assert errors[1] < errors[0]  # trapezoid against Simpson on the same samples: shrinks with N


def dense(result, per_interval):
    """The planned motion at per_interval samples per interval, written here again from its knots:
    the acceleration linear between them (the jerk constant)."""
    tr = result.trajectory
    t, p, v, a = tr.t[::2], tr.p[::2], tr.pd[::2], tr.pdd[::2]
    h = t[1] - t[0]
    s = np.arange(per_interval) * h / per_interval
    i = np.repeat(np.arange(len(t) - 1), per_interval)
    s = np.tile(s, len(t) - 1)[:, None]
    j = (a[i + 1] - a[i]) / h
    P = p[i] + v[i] * s + a[i] * s ** 2 / 2 + j * s ** 3 / 6
    V = v[i] + a[i] * s + j * s ** 2 / 2
    A = a[i] + j * s
    T = np.append(t[i] + s[:, 0], t[-1])
    return rrrt.Trajectory("dense", T, np.vstack([P, p[-1]]), np.vstack([V, v[-1]]), np.vstack([A, a[-1]]))


def simpson(t, f):
    w = np.ones(len(t))
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return (t[2] - t[0]) / 6 * w @ f


def test_the_continuous_motion_keeps_the_bounds_and_its_energy_is_the_motions(plans, robot):
    for n, result in plans.items():
        fine = dense(result, 64)
        ik = rrrt.inverse_kinematics_batch(robot, fine.p)
        assert ik.ok.all() and not ik.singular.any()
        res = rrrt.inverse_dynamics(robot, fine)  # raises at a parallel singularity
        exact = simpson(fine.t, np.maximum(res.power, 0).sum(axis=1))
        # the reported energy is the motion's within its stated error, not the optimiser's quadrature
        assert abs(result.energy - exact) <= result.motion.energy_error
        assert abs(result.quadrature_energy - exact) > result.motion.energy_error
        assert result.motion.peak_torque == pytest.approx(np.abs(res.tau).max(), rel=1e-3)
        assert result.motion.peak_speed == pytest.approx(np.abs(res.qd[:, :, 0]).max(), rel=1e-3)
        assert result.motion.peak_platform_speed == pytest.approx(np.linalg.norm(fine.pd, axis=1).max(), rel=1e-3)
        # like with like: the cycloidal moves from rest to rest, evaluated as densely
        ref = rrrt.inverse_dynamics(robot, reference(result.problem, fine.t))
        ref_exact = simpson(fine.t, np.maximum(ref.power, 0).sum(axis=1))
        assert abs(result.reference_energy - ref_exact) <= max(result.reference_motion.energy_error, 1e-9 * ref_exact)


def test_reference_is_the_cycloidal_law_through_the_waypoints(robot):
    problem = PlanProblem(robot, np.array([[0, 0, 1.0], [0.1, 0, 1.0], [0.1, 0.1, 1.05]]), 0.5, intervals=9)
    n = problem.segment_intervals()
    assert n.sum() == 9 and np.all(n >= 1)
    ref = reference(problem, np.linspace(0, 0.5, 1001))
    t_mid = 0.5 * n[0] / 9
    i = int(np.argmin(np.abs(ref.t - t_mid)))
    np.testing.assert_allclose(ref.p[i], [0.1, 0, 1.0], atol=1e-4)  # at the second waypoint, at rest
    assert np.abs(ref.pd[i]).max() < 1e-2


def test_time_optimal_plan_is_no_slower_than_the_slowed_cycloidal_motion(robot):
    result = plan(PlanProblem(robot, WAYPOINTS, time_optimal=True, max_torque=TORQUE_BOUND, intervals=6, rest=True))
    assert "torque bound" in result.active
    # the cycloidal moves at duration T meet the bound from some T on (bisection on T)
    problem = PlanProblem(robot, WAYPOINTS, 1.0, intervals=6, rest=True)

    def peak(T):
        return np.abs(rrrt.inverse_dynamics(robot, reference(problem, np.linspace(0, T, 13))).tau).max()

    lo, hi = 0.05, 2.0
    assert peak(hi) <= TORQUE_BOUND < peak(lo)
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if peak(mid) <= TORQUE_BOUND else (mid, hi)
    assert result.duration <= hi
    assert np.abs(rrrt.inverse_dynamics(robot, result.trajectory).tau).max() <= TORQUE_BOUND * (1 + 1e-6)


def test_the_compiled_nlp_is_the_interpreted_one_and_serves_every_plan_of_its_structure(robot, recorded):
    """One compiled NLP per structure: other waypoints, duration, bound value and robot parameters
    reuse it (no second build), and it finds what CasADi's interpreter finds on the same NLP; each
    IPOPT iteration is a step of the plan's progress bar, with the objective."""
    first = PlanProblem(robot, WAYPOINTS, DURATION, max_torque=60.0, intervals=4, rest=True)
    plan(first, compiled=True)
    heavier = dataclasses.replace(robot, inertial=dataclasses.replace(robot.inertial,
                                                                      platform_mass=2 * robot.inertial.platform_mass))
    other = PlanProblem(heavier, WAYPOINTS[::-1] + [0.01, 0, 0], 0.5, max_torque=80.0, intervals=4, rest=True)
    recorded.bars.clear()
    compiled = plan(other, compiled=True)
    assert [bar.label for bar in recorded.bars if bar.unit is None] == [  # no compile
        "the NLP: collocation on 4 intervals", "setting up IPOPT: the NLP's derivatives"]
    (bar,) = [bar for bar in recorded.bars if bar.unit is not None]
    assert bar.closed and "IPOPT on 4 intervals" in bar.label
    assert sum(n for n, _ in bar.updates) == compiled.iterations
    assert bar.updates[-1] == (1, f"f = {compiled.quadrature_energy:.6g}")  # the objective: the NLP's energy
    interpreted = plan(other, compiled=False)
    assert compiled.status == interpreted.status == "Solve_Succeeded"
    assert compiled.iterations == interpreted.iterations
    np.testing.assert_allclose(compiled.energy, interpreted.energy, rtol=1e-12)
    np.testing.assert_allclose(compiled.trajectory.p, interpreted.trajectory.p, atol=1e-12)


def test_a_plan_built_ahead_on_another_thread_is_loaded_not_built_again(robot, recorded):
    """prepare() builds what plan(compiled=True) loads; on its own thread it reports to that thread's
    current progress (SILENT), not to the caller's."""
    problem = PlanProblem(robot, WAYPOINTS, DURATION, intervals=4, rest=True)
    built = []
    worker = threading.Thread(target=lambda: built.append(prepare(problem, compiled=True)))
    worker.start()
    worker.join()
    assert built[0] is not None and built[0].is_file()
    assert recorded.bars == []
    result = plan(problem, compiled=True)
    assert result.status == "Solve_Succeeded"
    assert not [bar.label for bar in recorded.bars if bar.label.startswith("compiling")]


def _write_twice(folder):
    (folder / "rrrt_test_lib.c").write_text("double rrrt_twice(double x) { return 2 * x; }\n")


def test_compiled_library_is_built_once_signed_and_rebuilt_when_foreign(cache, tmp_path, monkeypatch, recorded):
    fake_cc(tmp_path, monkeypatch, f'exec {GCC} "$@"\n')
    path = batch.compiled_library("rrrt_test_lib", ("twice",), _write_twice)
    twice = ctypes.CDLL(str(path)).rrrt_twice
    twice.restype, twice.argtypes = ctypes.c_double, [ctypes.c_double]
    (build,) = recorded.bars  # the build is a phase without steps of the current progress
    assert twice(1.5) == 3.0 and compiles(tmp_path) == 1 and build.label.startswith("compiling rrrt_test_lib")
    assert build.unit is None and build.closed
    new_run(monkeypatch)  # a later run loads it
    assert batch.compiled_library("rrrt_test_lib", ("twice",), _write_twice) == path and compiles(tmp_path) == 1
    assert len(recorded.bars) == 1  # no build, no phase
    assert {e["name"] for e in batch.cache_info()["entries"]} == {path.name}  # `rrrt cache` lists it
    # another source is another entry; made foreign (another entry's library, its .sum intact), it is rebuilt.
    # Replaced, not rewritten: a loaded library must not change under the process
    other = batch.compiled_library("rrrt_test_lib", ("other source",), _write_twice)
    assert other != path and compiles(tmp_path) == 2
    shutil.copy(path, tmp_path / "foreign.so")
    os.replace(tmp_path / "foreign.so", other)
    shutil.copy(path.with_suffix(".sum"), other.with_suffix(".sum"))
    os.utime(other, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns))
    new_run(monkeypatch)
    assert batch.compiled_library("rrrt_test_lib", ("other source",), _write_twice) == other and compiles(tmp_path) == 3
    assert other.stem.split("-")[1].encode() in other.read_bytes()  # signed with its own key again


def test_a_plan_whose_nlp_does_not_compile_is_solved_by_the_interpreter(robot, cache, tmp_path, monkeypatch, caplog):
    fake_cc(tmp_path, monkeypatch, VERSION + "exit 1\n")
    problem = PlanProblem(robot, WAYPOINTS, DURATION, intervals=4, rest=True)
    result = plan(problem, compiled=True)
    (message,) = warnings_of(caplog)  # one warning per run, whichever compile fails first
    assert "failed" in message and "interpreter" in message and len(list(cache.glob("rrrt_plan-*.failed"))) == 1
    assert result.energy == plan(problem, compiled=False).energy

    def nlp_compiles():
        return sum("rrrt_plan.c" in line for line in calls(tmp_path))

    assert nlp_compiles() == 1
    new_run(monkeypatch)
    plan(problem, compiled=True)
    assert nlp_compiles() == 1  # the .failed marker keeps later runs from retrying


# --- bad input -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, error, fragment", [
    (dict(waypoints=[[0, 0, 1.0]], duration=1.0), InputError, "at least 2 waypoints"),
    (dict(waypoints=[[0, 0, 1.0], [0, 0, 1.0]], duration=1.0), InputError, "consecutive waypoints must differ"),
    (dict(waypoints=[[0, 0, 1.0], [0, 0, 5.0]], duration=1.0), UnreachableError, "waypoint 2 \\[0.0, 0.0, 5.0\\]"),
    (dict(waypoints=WAYPOINTS, duration=-1.0), InputError, "duration must be > 0"),
    (dict(waypoints=WAYPOINTS, duration=1.0, time_optimal=True), InputError, "either a duration or"),
    (dict(waypoints=WAYPOINTS, time_optimal=True, rest=True), InputError, "needs a torque bound"),
    (dict(waypoints=WAYPOINTS, time_optimal=True, rest=True, max_speed=5.0), InputError, "needs a torque bound"),
    (dict(waypoints=WAYPOINTS, time_optimal=True, max_torque=75.0), InputError, "needs rest.*no fastest motion"),
    (dict(waypoints=[[0, 0, 1.0], [0.1, 0, -1.0]], duration=1.0), UnreachableError, "sample 2 of 2.*below the base"),
    (dict(waypoints=WAYPOINTS, duration=1.0, metric="net"), InputError, "net work cannot be minimised"),
    (dict(waypoints=WAYPOINTS, duration=1.0, metric="electrical"), InputError, "needs the robot's drive"),
    (dict(waypoints=WAYPOINTS, duration=1.0, intervals=0), InputError, "intervals must be an integer"),
])
def test_bad_plans_are_refused(robot, kwargs, error, fragment):
    with pytest.raises(error, match=fragment):
        PlanProblem(robot, **kwargs)


def test_bounds_no_motion_can_meet_fail_clearly(robot):
    with pytest.raises(ConvergenceError, match="no feasible motion found.*\\|τ\\| ≤ 1 N·m"):
        plan(PlanProblem(robot, WAYPOINTS, 0.4, max_torque=1.0, intervals=4, rest=True))


def test_cli_refuses_both_duration_and_time_optimal_and_too_few_waypoints():
    code, out, err = run("plan", "--waypoint", "0", "0", "1", "--waypoint", "0.1", "0", "1", "--duration", "1",
                         "--time-optimal")
    assert code == 2 and out == "" and "not allowed with argument" in err
    assert_user_error(*run("plan", "--waypoint", "0", "0", "1", "--duration", "1"), "at least 2 waypoints")
    assert_user_error(*run("plan", "--waypoint", "0", "0", "1", "--waypoint", "0", "0", "9", "--duration", "1"),
                      "waypoint 2", "outside the workspace")


@pytest.mark.parametrize("options, message", [
    # 2 ms: the start meets every constraint (no bound given), IPOPT fails on the scaling alone (4 ms,
    # on that edge, converged once the geometry's angles became parameters: round-off moved IPOPT's path)
    (["--duration", "0.002"], "a numerical failure, not a bound that is too tight"),
    (["--duration", "1", "--max-torque", "0.01"], "no feasible motion found"),
])
def test_a_failing_plan_prints_no_raw_casadi_warnings(options, message):
    """NaNs at IPOPT's trial points are IPOPT's to handle: the user sees the error only, and it
    blames a bound only where the start breaks one."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "rrrt_runtime", "plan", "--intervals", "2", "--waypoint", "0.2", "0",
                           "1", "--waypoint", "0", "0.2", "1", *options], capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr
    assert "CasADi" not in done.stdout + done.stderr and "WARNING" not in done.stdout + done.stderr


def test_a_start_outside_the_workspace_is_refused_before_ipopt(monkeypatch):
    """Every waypoint reachable but the straight start between two is not (it cuts under W+'s
    curved floor): refused up front, naming the segment, instead of IPOPT's Invalid_Number_Detected."""
    robot = rrrt.preset("thesis-dynamics")
    waypoints = [[0.2, 0, 1], [0.3, 0, 0.51], [0, 0, 0.41]]
    for p in waypoints:
        rrrt.inverse_kinematics(robot, p)  # each waypoint is reachable
    line = np.linspace(waypoints[1], waypoints[2], 101)
    assert not rrrt.inverse_kinematics_batch(robot, line).ok.all()  # the segment between them is not
    import sys

    monkeypatch.setattr(sys.modules["rrrt_runtime.design.plan"], "_solver", lambda *a: pytest.fail("IPOPT was set up"))
    with pytest.raises(UnreachableError, match="straight path from waypoint 2 to waypoint 3.* leaves the workspace"):
        plan(PlanProblem(robot, np.array(waypoints, float), 1.0, intervals=8))


# --- no answer that claims more than it knows (issue 22) -------------------------------------------------

@pytest.fixture(scope="module")
def fastest(robot, once):
    """Time-optimal under a torque and a speed bound, the speed bound just below the torque-bound plan's
    peak speed, so that both bind; once per run."""

    def produce():
        free = plan(PlanProblem(robot, WAYPOINTS, time_optimal=True, max_torque=TORQUE_BOUND, intervals=6, rest=True))
        speed = 0.95 * free.motion.peak_speed
        both = plan(PlanProblem(robot, WAYPOINTS, time_optimal=True, max_torque=TORQUE_BOUND, max_speed=speed,
                                intervals=6, rest=True), check_kkt=True)
        return free, both

    return once("plan-fastest", produce)


def test_active_bounds_are_those_the_motion_reaches(fastest, robot):
    """A bound is reported active exactly where the densely evaluated motion reaches it (to 1e-4),
    whatever the size of its multiplier; a time-optimal plan always has one."""
    for result in fastest:
        res = rrrt.inverse_dynamics(robot, dense(result, 64))
        peaks = {"torque bound": (np.abs(res.tau).max(), result.problem.max_torque),
                 "speed bound": (np.abs(res.qd[:, :, 0]).max(), result.problem.max_speed)}
        for label, (peak, bound) in peaks.items():
            if bound is not None:
                assert (label in result.active) == (peak >= bound * (1 - 1e-4)), (label, peak, bound, result.active)
        assert result.active
    assert "speed bound" in fastest[1].active and "torque bound" in fastest[1].active


def test_the_largest_violation_between_the_knots_is_reported(fastest, robot):
    for result in fastest:
        res = rrrt.inverse_dynamics(robot, dense(result, 64))
        excess = np.abs(res.tau).max() / result.problem.max_torque - 1
        knots = np.abs(rrrt.inverse_dynamics(robot, result.trajectory).tau).max() / result.problem.max_torque - 1
        assert knots <= 1e-6 < excess  # the optimiser's samples keep the bound, the motion between them does not
        assert result.motion.excess["torque"] == pytest.approx(excess, rel=0.05)
        assert result.motion.peak_torque == pytest.approx(np.abs(res.tau).max(), rel=1e-4)


def test_a_plan_on_the_duration_floor_is_refused(robot, monkeypatch):
    """The shortest duration the planner allows, raised above the true optimum (~0.3 s), binds: that
    is no optimum and is refused."""
    from rrrt_runtime.core import defaults

    monkeypatch.setattr(defaults, "PLAN_MIN_DURATION", 5.0)
    with pytest.raises(ConvergenceError, match="shortest duration the planner allows.*floor and not an optimum"):
        plan(PlanProblem(robot, WAYPOINTS, time_optimal=True, max_torque=TORQUE_BOUND, intervals=6, rest=True))


def test_a_plan_with_free_ends_is_not_compared_with_moves_at_rest(robot):
    result = plan(PlanProblem(robot, np.array([[0, 0, 1.0], [0.2, 0, 1.0]]), 0.5, intervals=6))
    assert result.reference_energy is None and result.reference_motion is None
    assert "start and end at rest" in result.comparison
    fine = dense(result, 64)
    assert result.motion.peak_platform_speed == pytest.approx(np.linalg.norm(fine.pd, axis=1).max(), rel=1e-3)
    assert np.linalg.norm(fine.pd[0]) > 0.1  # it starts moving: free end velocities, as reported


def test_cli_states_the_boundary_conditions_and_the_peaks():
    code, out, err = run("plan", "--waypoint", "0", "0", "1", "--waypoint", "0.2", "0", "1", "--duration", "0.5",
                         "--intervals", "6", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["rest"] is False and data["cycloidal"]["compared"] is False and data["saving"] is None
    assert data["peaks"]["torque"] > 0 and data["peaks"]["platform_speed"] > 0.1
    code, out, err = run("plan", "--waypoint", "0", "0", "1", "--waypoint", "0.2", "0", "1", "--duration", "0.5",
                         "--intervals", "6")
    assert code == 0 and "free end velocities" in out and "not compared" in out and "peaks: drive torque" in out
    assert_user_error(*run("plan", "--waypoint", "0.2", "0", "1", "--waypoint", "-0.1", "0.1", "0.95",
                           "--time-optimal", "--max-torque", "75"), "needs rest", "no fastest motion")
