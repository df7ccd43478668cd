"""The demo's Pareto section (report.pareto_section), from `rrrt demo --json`: its front, optima and
thesis design against rrrt.evaluate at each design, a brute-force grid of evaluate and a
hypervolume and non-dominated filter of the tests' own (test_pareto's)."""
import re
from dataclasses import replace

import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime.core.tolerances import FEASIBILITY_TOL
from rrrt_runtime.design.optimize import DesignProblem, evaluate
from rrrt_runtime.model.trajectory import circle
from test_cli import demo  # noqa: F401  (the demo's one run per test run, shared through `once`)
from test_pareto import dominated_by, hypervolume_2d


@pytest.fixture(scope="module")
def section(demo):  # noqa: F811
    return next(s for s in demo.data["sections"] if s["name"] == "pareto")


@pytest.fixture(scope="module")
def data(section):
    return section["data"]


@pytest.fixture(scope="module")
def problems(data):
    """The section's problem rebuilt from its JSON, one single-metric problem per objective (evaluate's)."""
    problem = DesignProblem(rrrt.preset(data["robot"]), circle(samples=data["samples"]), tuple(data["parameters"]),
                            tuple(data["lower"]), tuple(data["upper"]), region=data["region"]["spec"],
                            region_spacing=data["region"]["spacing"])
    assert len(problem.region_coverage.points) == data["region"]["samples"]
    return {name: replace(problem, metric=name) for name in data["objectives"]}


def objectives(entry, data):
    return np.array([entry["objectives"][name] for name in data["objectives"]])


def grid_of(problems, data, n1, n3):
    """A brute-force n1 x n3 grid of evaluate over the box: its feasible designs' objectives."""
    (lo1, lo3), (hi1, hi3) = data["lower"], data["upper"]
    energy, gci = (problems[name] for name in data["objectives"])
    F = []
    for L1 in np.linspace(lo1, hi1, n1):
        for L3 in np.linspace(lo3, hi3, n3):
            e = evaluate(energy, [L1, L3])
            if e.feasible:
                F.append((e.energy, evaluate(gci, [L1, L3]).energy))
    return np.array(F)


def non_dominated(F):
    return F[[not np.any(np.all(F <= f, axis=1) & np.any(F < f, axis=1)) for f in F]]


@pytest.fixture(scope="module")
def grid(problems, data):
    """test_pareto's 31 x 41 grid."""
    return grid_of(problems, data, 31, 41)


def test_the_front_is_feasible_non_dominated_and_evaluate_agrees(data, problems):
    assert data["objectives"] == ["positive", "gci"] and data["units"] == {"positive": "J", "gci": "1"}
    front = data["front"]
    F = np.array([objectives(p, data) for p in front])
    assert len(front) >= 5
    for i, p in enumerate(front):
        x = [p["x"][n] for n in data["parameters"]]
        assert np.all(np.array(data["lower"]) <= x) and np.all(x <= np.array(data["upper"]))
        for name, problem in problems.items():
            single = evaluate(problem, x)
            assert single.feasible  # every constraint (the circle's reach, the cylinder's) at every sample
            assert single.energy == pytest.approx(p["objectives"][name], rel=1e-12)
        assert max(p["constraints"].values()) <= FEASIBILITY_TOL  # the margins reported (worst g over its scale)
        assert not dominated_by(np.delete(F, i, axis=0), F[i], 0)
    assert np.all(np.diff(F[:, 0]) > 0) and np.all(np.diff(F[:, 1]) < 0)  # a front: more energy, more GCI
    assert sum(p["polished"] and p["kkt"] for p in front) >= 0.9 * len(front)


def test_the_front_is_near_a_brute_force_grid(data, problems, grid):
    """The GA's designs and IPOPT's polish against brute force: a grid of as many designs, and a grid of
    1271 designs of evaluate."""
    reference = objectives({"objectives": data["reference_point"]}, data)
    F = np.array([objectives(p, data) for p in data["front"]])
    fine = non_dominated(grid)
    assert len(fine) > 20  # a real trade-off: many non-dominated grid designs, not 2 or 3
    for p, f in zip(data["front"], F):  # IPOPT's points: no grid design better in both (beyond round-off)
        if p["kkt"]:
            assert not dominated_by(grid, f, 1e-6 * np.abs(f))
    ours = hypervolume_2d(F, reference)
    # n points on a straight front, evenly spread from end to end, cover 1 - 1/(n - 1) of its hypervolume.
    assert ours >= (1 - 1 / (len(F) - 1)) * hypervolume_2d(fine, reference)
    # A grid of the designs the search evaluated (the GA's and one per polished point) covers less.
    side = int(np.sqrt(data["evaluations"] + len(F)))
    assert ours > hypervolume_2d(non_dominated(grid_of(problems, data, side, side)), reference)
    assert data["polished_hypervolume"] == pytest.approx(ours, rel=1e-12)
    assert len(data["hypervolume"]) == data["generations"] and data["evaluations"] == data["population"] * data["generations"]


def test_each_optimum_alone_bounds_the_front_and_the_grid(data, problems, grid):
    F = np.array([objectives(p, data) for p in data["front"]])
    for k, name in enumerate(data["objectives"]):
        optimum = data["optima"][name]
        x = [optimum["x"][n] for n in data["parameters"]]
        for other, problem in problems.items():
            assert evaluate(problem, x).energy == pytest.approx(optimum["objectives"][other], rel=1e-12)
        best = optimum["objectives"][name]
        tol = 1e-7 * abs(best)
        assert best <= F[:, k].min() + tol and best <= grid[:, k].min() + tol
    # The front reaches towards both: its ends within a few per cent of each objective's range.
    span = np.ptp(grid, axis=0)
    for k, end in ((0, F[0]), (1, F[-1])):
        assert end[k] - data["optima"][data["objectives"][k]]["objectives"][data["objectives"][k]] <= 0.05 * span[k]


def test_the_thesis_design_is_placed_against_the_front(data, problems, section):
    start = data["start"]
    x = [start["x"][n] for n in data["parameters"]]
    robot = rrrt.preset(data["robot"])
    assert x == [robot.geometry.L1[0], robot.geometry.L3[0]]
    for name, problem in problems.items():
        assert evaluate(problem, x).energy == pytest.approx(start["objectives"][name], rel=1e-12)
    s, F = objectives(start, data), np.array([objectives(p, data) for p in data["front"]])
    dominating = [k + 1 for k, f in enumerate(F) if np.all(f <= s) and np.any(f < s)]
    assert start["dominated_by"] == dominating
    assert ("no front point dominates it" in " ".join(section["text"].split())) == (not dominating)


def test_the_text_prints_the_front_the_hypervolume_and_the_optima(data, section):
    text = section["text"]
    rows = [line.split() for line in text.splitlines() if re.match(r"\s*\d+(\s+\d+\.\d+){4}\s+(yes|no)", line)]
    assert [int(row[0]) for row in rows] == list(range(1, len(data["front"]) + 1))
    for row, p in zip(rows, data["front"]):
        assert [float(v) for v in row[1:5]] == pytest.approx(
            [p["x"]["L1"], p["x"]["L3"], p["objectives"]["positive"], -p["objectives"]["gci"]], abs=5e-4)
    assert f"{data['polished_hypervolume']:.4f} polished" in text
    # The generations where the GA's hypervolume falls, as the history shows them (none: no sentence).
    falls = [k + 1 for k in np.flatnonzero(np.diff(data["hypervolume"]) < 0) + 1]
    said = re.search(r"It falls at generation ([\d, ]+):", " ".join(text.split()))
    assert ([int(g) for g in said.group(1).split(", ")] if said else []) == falls
    for name in data["objectives"]:
        assert f"positive energy {data['optima'][name]['objectives']['positive']:.3f} J" in text
