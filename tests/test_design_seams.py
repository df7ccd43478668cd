"""The design problem's seams: pieces as Protocols, the design space apart from the problem, several
objectives, solvers cached by content, and problems, robots, trajectories and results that pickle."""
import pickle
from dataclasses import dataclass

import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime import InputError
from rrrt_runtime.design import optimize as design
from rrrt_runtime.design.objectives import Block, ConstraintPiece, Energy, RegionCoverage, Size
from rrrt_runtime.design.optimize import DesignProblem, DesignSpace, content_key, evaluate, optimize
from rrrt_runtime.design.plan import PlanProblem, evaluate_motion, plan, reference
from rrrt_runtime._generated.layout import GEOMETRY
from rrrt_runtime.model.trajectory import circle, pick_and_place

REGION = "cylinder:0.1:0.9:1.1"


@pytest.fixture(scope="module")
def robot():
    return rrrt.preset("thesis-dynamics")


def round_trip(value):
    return pickle.loads(pickle.dumps(value))


def same(a, b):
    """Bitwise equality of two arrays (NaN where NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


# --- pickling: the same numbers after the round trip ------------------------------------------------

@pytest.mark.parametrize("make", [lambda: circle(samples=41), lambda: pick_and_place(samples=41, law="quintic")])
def test_a_trajectory_pickles_with_its_motion(make):
    tr = make()
    back = round_trip(tr)
    t = np.linspace(0.0, tr.duration, 17)
    for before, after in zip(tr.motion(t, np), back.motion(t, np)):
        assert same(before, after)
    for name in ("t", "p", "pd", "pdd"):
        assert same(getattr(tr, name), getattr(back, name))
        assert not getattr(back, name).flags.writeable  # read-only, as before the trip


def test_a_robot_pickles(robot):
    back = round_trip(robot)
    tr = circle(samples=41)
    assert same(rrrt.inverse_dynamics(robot, tr).tau, rrrt.inverse_dynamics(back, tr).tau)


@pytest.mark.parametrize("region", [None, REGION])
def test_a_design_problem_pickles(robot, region):
    problem = DesignProblem(robot, (circle(samples=41), pick_and_place(samples=41)), ("L1", "L3"), (0.2, 0.5),
                            (0.8, 1.5), region=region)
    back = round_trip(problem)
    for x in ([0.5, 1.0], [0.3, 0.6]):
        before, after = evaluate(problem, x), evaluate(back, x)
        assert (before.feasible, before.energy, before.worst_margin) == (after.feasible, after.energy,
                                                                          after.worst_margin)
    assert content_key(back) == content_key(problem)


def test_an_optimization_result_pickles(robot):
    result = optimize(DesignProblem(robot, (circle(samples=41),), ("L3",), (0.5,), (1.5,)))
    back = round_trip(result)
    assert same(back.x, result.x) and back.energy == result.energy and back.active == result.active
    assert evaluate(back.problem, back.x).energy == evaluate(result.problem, result.x).energy == result.energy


def test_a_plan_problem_and_its_result_pickle(robot):
    problem = PlanProblem(robot, np.array([[-0.1, 0.0, 1.0], [0.1, 0.05, 1.02]]), 0.4, intervals=4, rest=True)
    result = plan(problem, compiled=False)
    back_problem, back = round_trip(problem), round_trip(result)
    t = np.linspace(0.0, problem.duration, 33)
    assert same(reference(back_problem, t).pdd, reference(problem, t).pdd)
    assert same(back.resample(33).p, result.resample(33).p)
    assert evaluate_motion(back.problem, back.trajectory) == evaluate_motion(problem, result.trajectory)
    assert back.energy == result.energy and back.motion == result.motion


# --- solvers cached by the problem's content --------------------------------------------------------

def test_equal_problems_share_a_solver_and_different_ones_do_not(robot, recorded):
    def problem(samples=21, upper=1.5):
        return DesignProblem(robot, (circle(samples=samples),), ("L3",), (0.5,), (upper,))

    def solver(p):
        return design._solve(p, 1e-8, 10.0, False, recorded)

    first = problem()
    assert problem() is not first and content_key(problem()) == content_key(first)
    assert solver(problem()) is solver(first)
    assert solver(round_trip(first)) is solver(first)  # equal content, another process's object
    for other in (problem(upper=1.4), problem(samples=22)):
        assert content_key(other) != content_key(first)
        assert solver(other) is not solver(first)


# --- the design space apart from the problem; several objectives ------------------------------------

def test_a_problem_over_a_space_is_the_problem_of_its_fields(robot):
    space = DesignSpace(robot, ("L1", "L3"), (0.2, 0.5), (0.8, 1.5))
    tr = (circle(samples=21),)
    over = DesignProblem.over(space, tr, metric="quadratic")
    direct = DesignProblem(robot, tr, ("L1", "L3"), (0.2, 0.5), (0.8, 1.5), metric="quadratic")
    assert content_key(over) == content_key(direct)
    x = np.array([0.45, 0.9])
    moved = space.robot_at(x)
    assert (moved.geometry.L1, moved.geometry.L3) == ((0.45,) * 3, (0.9,) * 3)
    # the energy of the design, from the robot the space sets, by the dynamics itself
    assert evaluate(over, x).energy == pytest.approx(rrrt.inverse_dynamics(moved, tr[0]).energies()["quadratic"],
                                                     rel=1e-12)


def test_a_space_refuses_what_it_cannot_set(robot):
    with pytest.raises(InputError, match="unknown design parameter 'L4'"):
        DesignSpace(robot, ("L4",), (0.5,), (1.5,))
    with pytest.raises(InputError, match="0 < lower < upper"):
        DesignSpace(robot, ("L3",), (1.5,), (0.5,))
    with pytest.raises(InputError, match="has no drive"):
        DesignSpace(robot, ("gear_ratio",), (1.0,), (2.0,))


def test_several_objectives_are_a_list_of_pieces(robot):
    tr = (circle(samples=21),)
    both = DesignProblem(robot, tr, ("L3",), (0.5,), (1.5,), metric=("positive", "quadratic"))
    assert both.metrics == ("positive", "quadratic")
    assert both.objectives == (Energy("positive"), Energy("quadratic"))
    x = [1.1]
    d = design.Design(both, np.array(x))
    for piece, metric in zip(both.objectives, both.metrics):
        single = DesignProblem(robot, tr, ("L3",), (0.5,), (1.5,), metric=metric)
        assert single.objectives == (single.objective,) and single.metrics == (metric,)
        assert piece.value(d).value == evaluate(single, x).energy
    with pytest.raises(InputError, match="2 objectives"):
        evaluate(both, x)
    with pytest.raises(InputError, match="twice"):
        DesignProblem(robot, tr, metric=("positive", "positive"))
    region = DesignProblem(robot, tr, ("L3",), (0.5,), (1.5,), metric=("positive", "size"), region=REGION)
    assert [type(p) for p in region.objectives] == [Energy, Size]


# --- pieces by their Protocol -----------------------------------------------------------------------

@dataclass(frozen=True)
class ReachSum(ConstraintPiece):
    """A piece of a caller's: L1 + L2 ≤ limit."""

    limit: float
    needs_drives = False

    def blocks(self, d):
        g = d.geom[GEOMETRY.index("L1_1")] + d.geom[GEOMETRY.index("L2_1")] - self.limit
        return [Block("L1 + L2 limit", g if d.symbolic else np.array([[g]]), self.limit)]

    def describe(self):
        return f"L1 + L2 ≤ {self.limit:g}"


def test_a_constraint_piece_of_ones_own_joins_the_problem(robot):
    # feasible exactly where L1 + L2 ≤ 1.2 (the robot's L2 is 0.75 m): L1 ≤ 0.45
    problem = DesignProblem(robot, (circle(samples=21),), ("L1",), (0.3,), (0.6,), constraints=ReachSum(1.2))
    L2 = robot.geometry.L2[0]
    for L1 in (0.40, 0.44, 0.46, 0.5):
        assert evaluate(problem, [L1]).feasible == (L1 + L2 <= 1.2)
    assert "L1 + L2 ≤ 1.2" in problem.describe_constraints()


def test_every_piece_follows_the_protocol(robot):
    problem = DesignProblem(robot, (circle(samples=21),), region=REGION,
                            margins=rrrt.Margins(max_torque=100.0, max_condition=50.0))
    d = design.Design(problem, problem.start)
    for piece in problem.constraint_pieces:
        assert isinstance(piece, ConstraintPiece)
        for block in piece.blocks(d):
            assert isinstance(block, Block) and np.ndim(block.g) == 2
    coverage = problem.region_coverage
    assert isinstance(coverage, RegionCoverage)
    rows = coverage.rows(d)
    assert [np.shape(r) for r in rows] == [(3, len(coverage.points))] * 2 + [(1, len(coverage.points))] * 3
    # the named condition row is the Frobenius condition number of the kinematics' own Jacobian, squared
    for i in (0, coverage.reference, len(coverage.points) - 1):
        J = rrrt.jacobian(robot, coverage.points[i]).J
        assert rows.kappa2[0, i] == pytest.approx(np.sum(J ** 2) * np.sum(np.linalg.inv(J) ** 2), rel=1e-9)


# --- registries instead of string dispatch -----------------------------------------------------------

def test_the_metric_registry_gives_each_metric_its_closed_form(rng):
    from rrrt_runtime.model.energy import ENERGY_METRICS, MECHANICAL, energies

    t = np.sort(rng.uniform(0.0, 2.0, 40))
    tau, power = rng.normal(size=(40, 3)), rng.normal(size=(40, 3))

    def trapezoid(y):
        return float(np.sum((y[1:] + y[:-1]) / 2 * np.diff(t)))

    closed = {"positive": trapezoid(np.maximum(power, 0).sum(axis=1)), "net": trapezoid(power.sum(axis=1)),
              "absolute": trapezoid(np.abs(power).sum(axis=1)), "bus": trapezoid(np.maximum(power.sum(axis=1), 0)),
              "quadratic": trapezoid((tau ** 2).sum(axis=1))}
    assert set(MECHANICAL) == set(closed) and set(ENERGY_METRICS) - set(closed) == {"electrical", "electrical_bus"}
    values = energies(t, tau, power)
    for name, value in closed.items():
        assert values[name] == pytest.approx(value, rel=1e-12, abs=1e-12)


def test_the_command_line_lists_its_choices_from_the_registries():
    import argparse

    from rrrt_runtime.analysis.forward import CONTROLLERS
    from rrrt_runtime.cli import plan as plan_command
    from rrrt_runtime.cli import simulate as simulate_command
    from rrrt_runtime.model.energy import METRICS

    def choices(command, option):
        parser = argparse.ArgumentParser()
        command.add_parser(parser.add_subparsers())
        sub = parser._subparsers._group_actions[0].choices
        (action,) = [a for p in sub.values() for a in p._actions if option in a.option_strings]
        return tuple(action.choices)

    assert choices(plan_command, "--metric") == tuple(m for m in METRICS if m != "net")  # all but the net work
    assert choices(simulate_command, "--controller") == CONTROLLERS == ("feedforward", "computed-torque", "pd", "none")


@pytest.mark.parametrize("controller", ["feedforward", "computed-torque", "pd", "none"])
def test_a_controller_takes_gains_and_a_model_as_its_law_reads_them(robot, controller):
    from rrrt_runtime.analysis.forward import CONTROLLER_LAWS

    law, tr = CONTROLLER_LAWS[controller], circle(samples=5)
    if not law.feedback:
        with pytest.raises(InputError, match="has no feedback"):
            rrrt.simulate(robot, tr, controller=controller, kp=1.0, duration=0.01)
    if not law.uses_model:
        with pytest.raises(InputError, match="uses no model"):
            rrrt.simulate(robot, tr, controller=controller, controller_robot=robot, duration=0.01)
    # with the plant's own model, every law that uses it tracks the reference it starts on
    sim = rrrt.simulate(robot, tr, controller=controller, duration=0.01)
    assert (sim.max_error < 1e-6) == law.uses_model


def test_ratings_and_region_outcome_refuse_what_they_cannot_read(robot):
    # thesis-dynamics has no drive: the ratings as a piece of one's own are refused as the margins' are
    for margins, constraints in ((rrrt.Margins(ratings=True), ()), (rrrt.Margins(), (rrrt.Ratings(),))):
        with pytest.raises(InputError, match="has no drive"):
            DesignProblem(robot, (circle(samples=21),), margins=margins, constraints=constraints)
    problem = DesignProblem(robot, (circle(samples=21),))
    with pytest.raises(InputError, match="a problem with a region"):
        rrrt.region_outcome(problem, optimize(problem, starts=[[0.8]], max_starts=1))
