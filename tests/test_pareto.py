"""rrrt.pareto and rrrt pareto: the batched evaluation against optimize.evaluate and the dynamics, the
polished front against a brute-force grid of evaluate (a hypervolume of our own), NSGA-III's front,
determinism, checkpoints resumed after an interrupt, bad input, and the exported design."""
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from dataclasses import replace

import numpy as np
import pytest
from test_cli import assert_user_error, run

import rrrt_runtime as rrrt
from rrrt_runtime import InputError
from rrrt_runtime.design.optimize import DesignProblem, evaluate
from rrrt_runtime.design.pareto import BatchEvaluation, pareto
from rrrt_runtime.model.robot import load_robot
from rrrt_runtime.model.trajectory import circle

REGION = "cylinder:0.1:0.9:1.1"
BOX = {"parameters": ("L1", "L3"), "lower": (0.2, 0.5), "upper": (0.8, 1.5)}
#: The validation problem's command line (energy against dexterity over a region the robot must cover).
CLI = ["pareto", "--objective", "energy", "--objective", "gci", "--parameter", "L1", "--parameter", "L3",
       "--lower", "0.2", "--lower", "0.5", "--upper", "0.8", "--upper", "1.5", "--workspace", REGION,
       "--region-spacing", "0.05", "--samples", "41", "--workers", "1"]  # in process: test_distributed spreads


@pytest.fixture(scope="module")
def robot():
    return rrrt.preset("thesis-dynamics")


@pytest.fixture(scope="module")
def problem(robot):
    """Energy against dexterity (GCI) over a region the robot must cover, along the thesis circle."""
    return DesignProblem(robot, circle(samples=41), **BOX, region=REGION, region_spacing=0.05)


@pytest.fixture(scope="module")
def front(problem, once):
    """Once per run (the module's slowest step; its tests may run on both workers)."""
    return once("pareto-front", lambda: pareto(problem, ["energy", "gci"], population=40, generations=25, seed=3))


def hypervolume_2d(F, reference):
    """The area dominated by the points F (minimised, 2 objectives) below `reference`: a staircase."""
    F = np.asarray([f for f in F if np.all(f < reference)])
    if not len(F):
        return 0.0
    F = F[np.argsort(F[:, 0])]
    area, best = 0.0, reference[1]
    for i, (a, b) in enumerate(F):
        if b < best:
            right = reference[0]
            area += (right - a) * (best - b)
            best = b
    return area


def dominated_by(F, f, tol):
    """Whether a row of F dominates f by more than tol in every objective."""
    return bool(np.any(np.all(F <= f - tol, axis=1)))


@pytest.fixture(scope="module")
def grid(problem, once):
    """The brute-force grid through evaluate, one single-metric problem per objective: its
    non-dominated set (with a non-dominated filter of its own); once per run."""

    def produce():
        energy, gci = replace(problem, metric="positive"), replace(problem, metric="gci")
        points = []
        for L1 in np.linspace(0.2, 0.8, 31):
            for L3 in np.linspace(0.5, 1.5, 41):
                e = evaluate(energy, [L1, L3])
                if e.feasible:
                    points.append((L1, L3, e.energy, evaluate(gci, [L1, L3]).energy))
        P = np.array(points)
        F = P[:, 2:]
        keep = [not np.any(np.all(F <= f, axis=1) & np.any(F < f, axis=1)) for f in F]
        return P[keep]

    return once("pareto-grid", produce)


def test_the_polished_front_matches_a_brute_force_grid(problem, front, grid):
    reference = front.reference
    ours = np.array([p.objectives for p in front.front])
    assert len(grid) > 20  # a real trade-off, not a degenerate one
    assert hypervolume_2d(ours, reference) >= 0.99 * hypervolume_2d(grid[:, 2:], reference)
    for p in front.front:
        assert not dominated_by(grid[:, 2:], p.objectives, 1e-6 * np.abs(p.objectives))
    # The objectives reported are evaluate's at the design (another code path), and the front is non-dominated.
    for p in front.front:
        assert evaluate(replace(problem, metric="positive"), p.x).energy == pytest.approx(p.objectives[0], rel=1e-12)
        assert evaluate(replace(problem, metric="gci"), p.x).energy == pytest.approx(p.objectives[1], rel=1e-12)
        assert not dominated_by(np.delete(ours, list(ours[:, 0]).index(p.objectives[0]), axis=0), p.objectives, 0)
    assert sum(p.polished and p.kkt for p in front.front) >= 0.9 * len(front.front)
    # Our hypervolume of our front equals pymoo's.
    assert front.polished_hypervolume == pytest.approx(hypervolume_2d(ours, reference), rel=1e-12)


def test_polishing_improves_the_ga_and_reports_why_not(front):
    for p in front.front:
        if p.polished:
            assert np.all(p.objectives <= p.ga_objectives + 1e-7 * np.maximum(np.abs(p.ga_objectives), 1))
        else:
            assert p.reason and np.array_equal(p.x, p.ga_x)


def test_the_hypervolume_history_is_of_the_ga_fronts_and_the_counts_add_up(front):
    hv = np.array(front.hypervolume)
    ga = np.array([f for _, f in front.ga_front])
    assert len(hv) == 25 and hv[-1] == pytest.approx(hypervolume_2d(ga, front.reference), rel=1e-12)
    assert hv[-1] > hv[0] > 0
    assert front.evaluations == 25 * 40


@pytest.mark.parametrize("preset", ["thesis-dynamics", "thesis-dynamics-servo"])
def test_batched_objectives_match_evaluate_and_the_dynamics(preset):
    robot = rrrt.preset(preset)
    trajectory = circle(samples=31)
    metrics = ("positive", "size", "mass") + (("peak_torque", "electrical") if robot.drive else ())
    problem = DesignProblem(robot, trajectory, **BOX, metric=metrics)
    X = np.random.default_rng(5).uniform(BOX["lower"], BOX["upper"], (40, 2))
    F, margins = BatchEvaluation(problem)(X)
    for x, f, m in zip(X, F, margins):
        single = evaluate(replace(problem, metric="positive"), x)
        assert single.feasible == np.all(np.isfinite(f))
        if not single.feasible:
            continue
        assert f[0] == pytest.approx(single.energy, rel=1e-12)
        assert np.max(m[:-1]) <= 0
        designed = problem.robot_at(x)
        g = designed.geometry
        assert f[1] == pytest.approx(np.mean(g.L1) + np.mean(g.L2) + np.mean(g.L3), rel=1e-14)
        assert f[2] == pytest.approx(3 * sum(designed.require_inertial().masses) +
                                     designed.require_inertial().platform_mass, rel=1e-12)
        if robot.drive:
            motor = rrrt.inverse_dynamics(designed, trajectory).motor
            assert f[3] == pytest.approx(np.max(np.abs(motor.motor_torque)), rel=1e-9)
            assert f[4] == pytest.approx(evaluate(replace(problem, metric="electrical"), x).energy, rel=1e-12)


def test_three_objectives_run_nsga3_to_a_non_dominated_front(problem):
    result = pareto(problem, ["energy", "size", "gci"], population=12, generations=3, seed=1)
    F = np.array([p.objectives for p in result.front])
    assert result.algorithm == "NSGA-III" and len(F) >= 3
    for i, f in enumerate(F):
        assert not dominated_by(np.delete(F, i, axis=0), f, 0)


def test_the_same_seed_gives_the_same_front_and_leaves_the_global_rng_alone(robot):
    problem = DesignProblem(robot, (), **BOX, metric="size", region=REGION, region_spacing=0.05)
    np.random.seed(11)
    before = np.random.get_state()[1].copy()
    a = pareto(problem, ["size", "gci"], population=8, generations=3, seed=7)
    assert np.array_equal(np.random.get_state()[1], before)
    b = pareto(problem, ["size", "gci"], population=8, generations=3, seed=7)
    assert [p.x.tobytes() for p in a.front] == [p.x.tobytes() for p in b.front]
    assert a.hypervolume == b.hypervolume


def _cli(*args, **kwargs):
    env = {**os.environ, "RRRT_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "rrrt_runtime", *args], capture_output=True, text=True, env=env,
                          **kwargs)


def _lowest_priority_interruptible():
    """For the child: the lowest priority, so that on a loaded machine this test sees the first
    checkpoint (and interrupts) long before the run could end; and SIGINT's default action, which a
    shell without job control takes from its background jobs (`make test &`), and rrrt then ignores."""
    os.nice(19)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_an_interrupted_run_resumed_from_its_checkpoint_gives_the_uninterrupted_front(tmp_path):
    # No trajectory (size against dexterity): generations of milliseconds, so that many run.
    args = [*CLI[:2], "size", *CLI[3:], "--generations", "150", "--population", "8", "--seed", "2", "--json"]
    args = [a for a in args if a != "--samples" and a != "41"]
    whole = _cli(*args)
    assert whole.returncode == 0, whole.stderr
    checkpoint = tmp_path / "run.ckpt"
    env = {**os.environ, "RRRT_THREADS": "1"}
    run = subprocess.Popen([sys.executable, "-m", "rrrt_runtime", *args, "--checkpoint", str(checkpoint)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                           preexec_fn=_lowest_priority_interruptible)
    # The signal waits for the first checkpoint however long the niced run takes to it under load (an
    # interrupt before it would test nothing); the deadline only bounds a hang.
    deadline = time.monotonic() + 600
    while not checkpoint.exists() and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    if not checkpoint.exists():
        run.kill()
        pytest.fail(f"no checkpoint before the run ended or 600 s passed: {run.communicate()[1]}")
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130, err
    resumed = _cli(*args, "--resume", str(checkpoint), "--checkpoint", str(checkpoint))
    assert resumed.returncode == 0, resumed.stderr
    a, b = json.loads(whole.stdout), json.loads(resumed.stdout)
    assert a["front"] == b["front"] and a["hypervolume"] == b["hypervolume"] and a["evaluations"] == b["evaluations"]
    # A checkpoint of another run is refused, before any work.
    other = _cli(*[a if a != "2" else "3" for a in args], "--resume", str(checkpoint))
    assert other.returncode == 2 and "seed" in other.stderr and "Traceback" not in other.stderr


@pytest.mark.parametrize("objectives, match", [
    (["energy"], "2 to 4 objectives"),
    (["energy", "size", "gci", "mass", "positive"], "2 to 4 objectives"),
    (["energy", "positive"], "named twice"),
    (["energy", "speed"], "unknown objective .speed.; expected one of"),
    (["energy", "peak_torque"], "no drive"),
])
def test_bad_objectives_are_refused_before_any_work(robot, objectives, match):
    problem = DesignProblem(robot, circle(samples=11), **BOX)
    with pytest.raises(InputError, match=match):
        pareto(problem, objectives, population=4, generations=1)


def test_bad_counts_and_gci_without_a_region_are_refused(robot, tmp_path):
    problem = DesignProblem(robot, circle(samples=11), **BOX)
    with pytest.raises(InputError, match="property of a region"):
        pareto(problem, ["energy", "gci"])
    with pytest.raises(InputError, match="population"):
        pareto(problem, ["energy", "size"], population=2)
    existing = tmp_path / "exists.ckpt"
    existing.write_text("mine")
    with pytest.raises(InputError, match="exists"):
        pareto(problem, ["energy", "size"], checkpoint=existing)
    assert existing.read_text() == "mine"
    with pytest.raises(InputError, match="cannot be read|not a checkpoint"):
        pareto(problem, ["energy", "size"], resume=existing)


@pytest.mark.parametrize("extra, match", [
    (["--workers", "0"], "the number of workers"),
    (["--export-design", "0", "x.toml"], "K must be a whole number"),
    (["--population", "1"], "population"),
])
def test_the_cli_refuses_bad_options_with_a_message(tmp_path, monkeypatch, extra, match):
    monkeypatch.chdir(tmp_path)  # in process: refused before any work, no command of its own needed
    assert_user_error(*run(*CLI, "--population", "4", "--generations", "1", *extra), match)
    assert not list(tmp_path.iterdir())


def test_an_exported_design_is_a_robot_file_of_that_design(tmp_path, problem):
    out = _cli(*CLI, "--population", "8", "--generations", "2", "--json", "--export-design", "2",
               str(tmp_path / "design.toml"))
    assert out.returncode == 0, out.stderr
    point = json.loads(out.stdout)["front"][1]
    robot = load_robot(tmp_path / "design.toml")
    x = [point["x"]["L1"], point["x"]["L3"]]
    assert (robot.geometry.L1, robot.geometry.L3) == ((x[0],) * 3, (x[1],) * 3)
    assert robot.geometry == problem.robot_at(x).geometry and robot.sections == problem.robot.sections
    tomllib.loads((tmp_path / "design.toml").read_text())  # plain TOML
    modes = _cli("modes", "--robot", str(tmp_path / "design.toml"), "--json")  # masses, sections, stiffness
    assert modes.returncode == 0, modes.stderr
