"""Energy-optimal design: gradients, agreement with a fine grid, feasibility, failures."""
import json

import numpy as np
import pytest

from rrrt_runtime import UnreachableError, preset
from rrrt_runtime.cli import main
from rrrt_runtime.design.optimize import DesignProblem, Margins, energy_function, evaluate, grid_search, optimize
from rrrt_runtime.model.trajectory import circle, pick_and_place
from rrrt_runtime.model.robot import L3_ENTRIES


@pytest.fixture(scope="module")
def robot():
    return preset("thesis-dynamics")


@pytest.fixture(scope="module")
def thesis_problem(robot):
    return DesignProblem(robot, (circle(),))


@pytest.fixture(scope="module")
def thesis_optimum(thesis_problem):
    return optimize(thesis_problem)


@pytest.mark.parametrize("metric", ["positive", "absolute", "bus", "quadratic"])
def test_gradient_matches_central_differences_of_the_exact_metric(robot, metric):
    # All five lengths at once, on two trajectories; the exact metric is evaluated by the compiled
    # batch path, which shares no derivative code with CasADi's AD.
    params = ("L1", "L2", "L3", "R", "r")
    problem = DesignProblem(robot, (circle(samples=101), pick_and_place(samples=101)), params,
                            (0.3, 0.05, 0.6, 0.3, 0.05), (0.5, 0.2, 1.2, 0.5, 0.2), metric)
    x0 = np.array([0.4, 0.1, 0.8, 0.4, 0.1])
    _, grad = energy_function(problem)(x0)
    grad = np.asarray(grad).ravel()
    h = 1e-6  # m: truncation error ~h² E''' and round-off ~eps E / h are both far below the tolerance
    for j, name in enumerate(params):
        e = np.eye(len(params))[j] * h
        fd = (evaluate(problem, x0 + e).energy - evaluate(problem, x0 - e).energy) / (2 * h)
        assert grad[j] == pytest.approx(fd, rel=1e-6, abs=1e-9 * max(1.0, abs(grad).max())), name


def test_optimum_agrees_with_a_fine_grid(thesis_problem, thesis_optimum):
    values = np.linspace(0.5, 1.5, 1001)  # 1 mm
    grid = grid_search(thesis_problem, values)
    best = min((g for g in grid if g.feasible), key=lambda g: g.energy)
    assert abs(thesis_optimum.x[0] - best.value) <= 1e-3
    # The optimiser is at least as good as every grid point, and the grid's best is within the
    # energy change over one step of the optimum.
    assert thesis_optimum.energy <= best.energy + 1e-9
    neighbours = [evaluate(thesis_problem, [thesis_optimum.x[0] + d]).energy for d in (-1e-3, 1e-3)]
    assert best.energy - thesis_optimum.energy <= max(neighbours) - thesis_optimum.energy + 1e-12


def test_exact_reformulation_agrees_with_the_exact_metric_at_the_optimum(robot):
    for metric in ("positive", "absolute", "bus"):
        result = optimize(DesignProblem(robot, (circle(),), metric=metric))
        assert result.objective == pytest.approx(result.energy, rel=1e-8, abs=1e-8), metric


def _cos_theta2_bound(problem, L3):
    """max over samples and legs of |cos θ2|, from the spec's closed form in plain NumPy."""
    g = problem.robot.geometry
    L1, L2, R, r = g.L1[0], g.L2[0], g.R[0], g.r[0]  # the same on every leg
    worst, worst_y = 0.0, 0.0
    for phi in (0.0, 2 * np.pi / 3, 4 * np.pi / 3):
        p = problem.trajectories[0].p
        x = np.cos(phi) * p[:, 0] + np.sin(phi) * p[:, 1] + r - R
        y = -np.sin(phi) * p[:, 0] + np.cos(phi) * p[:, 1]
        b = L2 + np.sqrt(np.maximum(L3**2 - y**2, 0))
        c2 = (x**2 + p[:, 2] ** 2 - L1**2 - b**2) / (2 * L1 * b)
        worst, worst_y = max(worst, np.abs(c2).max()), max(worst_y, np.abs(y).max())
    return worst, worst_y


def test_infeasible_grid_points_get_no_energy(thesis_problem):
    values = np.linspace(0.5, 1.5, 41)
    grid = grid_search(thesis_problem, values)
    m = thesis_problem.margins
    expected = []
    for v in values:
        c2, y = _cos_theta2_bound(thesis_problem, v)
        expected.append(c2 <= 1 - m.cos_theta2 and y <= v - m.y)
    assert [g.feasible for g in grid] == expected
    assert not all(expected) and any(expected)  # the range has both kinds
    for g in grid:
        assert (g.energy is None) == (not g.feasible)


def test_several_parameters_and_trajectories(robot):
    problem = DesignProblem(robot, (circle(), pick_and_place()), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5))
    result = optimize(problem)
    assert evaluate(problem, result.x).feasible
    assert result.start.feasible and result.energy <= result.start.energy
    assert result.saved == pytest.approx(result.start.energy - result.energy)
    per = evaluate(problem, result.x).per_trajectory
    assert sum(e["positive"] for e in per.values()) == pytest.approx(result.energy)
    # L1 lies on its lower bound here: reported as active.
    assert any("L1" in a for a in result.active) == (result.x[0] - 0.2 < 1e-6)


def test_a_range_that_cannot_reach_the_trajectory_fails_clearly(robot):
    with pytest.raises(UnreachableError, match="meets every constraint"):
        optimize(DesignProblem(robot, (circle(),), lower=(0.5,), upper=(0.55,)))


def test_cli_json_and_infeasible_exit(capsys):
    assert main(["optimize", "--json", "--grid-step", "0.05"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("parameter", "optimum", "energy", "metric", "grid", "iterations", "seconds"):
        assert key in data
    assert data["parameter"] == "L3" and data["metric"] == "positive"
    assert all((g["energy"] is None) == (not g["feasible"]) for g in data["grid"])
    assert main(["optimize", "--lower", "0.5", "--upper", "0.55"]) == 2
    err = capsys.readouterr().err
    assert "meets every constraint" in err and "Traceback" not in err


def test_margins_are_validated():
    with pytest.raises(ValueError, match="cos θ2 margin"):
        Margins(cos_theta2=1.5)


def _peaks(problem, x):
    """Largest |τ| and Frobenius condition number along the trajectory at design x (numeric)."""
    from rrrt_runtime.compute.batch import Batch
    from rrrt_runtime.design.objectives import condition_function
    from rrrt_runtime.model.dynamics import inverse_dynamics

    geom = problem.geometry(np.atleast_1d(x))
    robot = problem.robot.with_geometry(L3=tuple(geom[L3_ENTRIES]))
    traj = problem.trajectories[0]
    tau = inverse_dynamics(robot, traj).tau
    kappa2 = Batch(condition_function(), shared=("geom", "branch"))(traj.p, geom, problem.branch)[0]
    return np.abs(tau).max(), np.sqrt(kappa2.max())


def test_torque_and_condition_bounds_hold_at_the_optimum(robot, thesis_problem, thesis_optimum):
    tau_free, kappa_free = _peaks(thesis_problem, thesis_optimum.x)
    for margins in (Margins(max_torque=0.9 * tau_free), Margins(max_condition=0.9 * kappa_free)):
        problem = DesignProblem(robot, (circle(),), margins=margins)
        result = optimize(problem)
        tau, kappa = _peaks(problem, result.x)
        if margins.max_torque is not None:
            assert tau <= margins.max_torque * (1 + 1e-7)
        else:
            assert kappa <= margins.max_condition * (1 + 1e-7)
        assert result.energy >= thesis_optimum.energy - 1e-9  # a tighter problem cannot do better


def test_bounds_may_be_numpy_arrays():
    robot = preset("thesis-dynamics")
    listed = DesignProblem(robot, (circle(samples=21),), ("L3",), (0.5,), (1.5,))
    arrays = DesignProblem(robot, (circle(samples=21),), ("L3",), np.array([0.5]), np.array([1.5]))
    assert arrays.lower == listed.lower and arrays.upper == listed.upper
