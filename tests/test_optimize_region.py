"""Design for a prescribed region (issue 10): the optimum checked at every sample of the region with
plain NumPy written from the spec (conftest's twin, test_workspace's finite-difference Jacobian), IPOPT
against a grid, the gci objective against an independent sampled mean, and bad input refused."""
import json
import math
from dataclasses import replace
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
from test_workspace import fd_jacobian

from rrrt_runtime import InputError, UnreachableError, preset
from rrrt_runtime.analysis.workspace import Box, Cylinder, parse_region
from rrrt_runtime.cli import main
from rrrt_runtime.design.optimize import (
    Design,
    DesignProblem,
    Margins,
    energy_function,
    evaluate,
    grid_search,
    optimize,
)
from rrrt_runtime.model.trajectory import circle

REGION = Cylinder(0.25, 0.9, 1.1)
SPACING = 0.1  # 102 samples (3 levels of 34): small enough for a quick test, with every part of the cylinder sampled
K = 10.0
FREE = dict(parameters=("L1", "L2", "L3"), lower=(0.2, 0.05, 0.5), upper=(0.8, 0.5, 1.5))


@pytest.fixture(scope="module")
def robot():
    return preset("thesis-dynamics")


def region_problem(robot, metric, trajectories=(), **kw):
    return DesignProblem(robot, trajectories, metric=metric, margins=Margins(max_condition=K), region=REGION,
                         region_spacing=SPACING, **kw)


@pytest.fixture(scope="module")
def size_optimum(robot):
    problem = region_problem(robot, "size", **FREE)
    return problem, optimize(problem, starts=[problem.start])  # one IPOPT run: the robot's design is feasible


@pytest.fixture(scope="module")
def energy_problem(robot):
    return region_problem(robot, "positive", (circle(samples=101),))


def design_robot(problem, x):
    return problem.robot_at(x)


def spec_check(np_model, robot, P, margins, max_condition):
    """Every point of P feasible, from the spec alone: the leg reaches with the margins (spec §3), κ
    and the Frobenius κ_F of a finite-difference Jacobian ≤ K, det ∂F/∂p (spec §4, over its rows'
    norms) and det of the Hooke axes (z4 × z5 of spec §2's frames) clear of zero and of one sign."""
    g = robot.geometry
    direct, hooke = [], []
    q = np.stack([np_model.leg_ik(P, np_model.leg_vector(g, k))[0] for k in range(3)], 1)  # N x 3 x 5
    for k in range(3):
        _, s3, c2 = np_model.leg_ik(P, np_model.leg_vector(g, k))
        assert np.all(np.abs(c2) <= 1 - margins.cos_theta2 + 1e-9), k
        assert np.all(np.abs(s3 * g.L3[k]) <= g.L3[k] - margins.y + 1e-9), k
        frames = np_model.leg_frames(q[:, k], np_model.leg_vector(g, k))
        hooke.append(np.cross(frames[3][:, :3, 2], frames[4][:, :3, 2]))
    dF_dp, _ = np_model.robot_fk_jacobians(P, q[:, :, 0], g)
    direct = np.linalg.det(dF_dp) / np.prod(np.linalg.norm(dF_dp, axis=2), axis=1)
    hooke = np.linalg.det(np.stack(hooke, 1))
    for measure in (direct, hooke):
        assert np.all(np.abs(measure) >= margins.closure * (1 - 1e-9))
        assert len(set(np.sign(measure))) == 1
    J = fd_jacobian(robot, P, 1e-6 * g.scale)
    assert np.all(np.isfinite(J))
    frobenius = np.linalg.norm(J, axis=(1, 2)) * np.linalg.norm(np.linalg.inv(J), axis=(1, 2))
    assert np.all(np.linalg.cond(J) <= frobenius * (1 + 1e-9))  # the 2-norm κ is the smaller
    assert np.all(frobenius <= max_condition * (1 + 1e-6))
    return frobenius


def test_every_sample_of_the_region_is_feasible_at_the_optimum(np_model, size_optimum):
    problem, result = size_optimum
    P = problem.region_coverage.points
    assert len(P) == 102 and {"inside", "side r = 0.25", "top face z = 1.1", "bottom face z = 0.9"} == set(
        problem.region_coverage.parts)
    frobenius = spec_check(np_model, design_robot(problem, result.x), P, problem.margins, K)
    # The smallest robot is stopped by the condition bound somewhere: the check there is tight.
    assert frobenius.max() == pytest.approx(K, rel=1e-5)
    assert any("region condition-number bound" in a for a in result.active)
    # Every constraint is needed: shrinking each link a little leaves some sample infeasible.
    for j in range(3):
        if result.x[j] - 1e-3 >= problem.lower[j]:
            assert not evaluate(problem, result.x - 1e-3 * np.eye(3)[j]).feasible


def test_energy_optimum_covering_the_region_against_a_grid(np_model, energy_problem):
    result = optimize(energy_problem)
    step = 1e-2
    grid = grid_search(energy_problem, np.arange(0.5, 1.5 + step / 2, step))
    best = min((g for g in grid if g.feasible), key=lambda g: g.energy)
    assert result.energy <= best.energy + 1e-9
    assert abs(result.x[0] - best.value) <= step
    # The region binds: without it the grid finds less energy, at designs that do not cover it.
    free = min((g for g in grid_search(replace(energy_problem, region=None), [g.value for g in grid]) if g.feasible),
               key=lambda g: g.energy)
    assert free.energy < result.energy and not evaluate(energy_problem, [free.value]).feasible
    assert not evaluate(energy_problem, result.x - 1e-4).feasible
    spec_check(np_model, design_robot(energy_problem, result.x), energy_problem.region_coverage.points,
               energy_problem.margins, K)


def test_gci_objective_against_an_independent_sampled_mean_and_a_grid(robot):
    problem = region_problem(robot, "gci")
    result = optimize(problem)
    coverage = problem.region_coverage
    P = coverage.points
    J = fd_jacobian(design_robot(problem, result.x), P, 1e-6)
    frobenius = np.linalg.norm(J, axis=(1, 2)) * np.linalg.norm(np.linalg.inv(J), axis=(1, 2))
    assert -result.energy == pytest.approx(np.mean(3 / frobenius), rel=1e-7)
    # The 2-norm GCI reported beside it, from the same Jacobians.
    dexterity = coverage.dexterity(Design(problem, result.x))
    assert dexterity["gci"] == pytest.approx(np.mean(1 / np.linalg.cond(J)), rel=1e-7)
    assert dexterity["gci"] <= dexterity["gci_frobenius"] <= 3 * dexterity["gci"]
    grid = grid_search(problem, np.linspace(0.5, 1.5, 101))
    best = min((g for g in grid if g.feasible), key=lambda g: g.energy)
    assert result.energy <= best.energy + 1e-12 and abs(result.x[0] - best.value) <= 0.01


def test_the_region_gci_carries_its_sampling_error(robot):
    """The GCI over the region's samples ± its change at half the spacing: an independent finer
    sampling (a quarter of the spacing, central-difference Jacobians) lies within twice the
    estimate, as a convergent mean's does (its error falls with the spacing)."""
    problem = region_problem(robot, "size", **FREE)
    x = problem.start
    dexterity = problem.region_coverage.dexterity(Design(problem, x))
    assert dexterity["gci_error"] > 0 and dexterity["gci_frobenius_error"] > 0
    fine = REGION.samples(SPACING / 4)[0]
    J = fd_jacobian(design_robot(problem, x), fine, 1e-6)
    assert abs(np.mean(1 / np.linalg.cond(J)) - dexterity["gci"]) <= 2 * dexterity["gci_error"]


def test_exact_gradients_of_the_region_objectives(robot):
    for metric in ("gci", "size"):
        problem = region_problem(robot, metric, **FREE)
        x0 = np.array([0.4, 0.1, 0.8])
        grad = np.asarray(energy_function(problem)(x0)[1]).ravel()
        h = 1e-6
        fd = [(evaluate(problem, x0 + h * e).energy - evaluate(problem, x0 - h * e).energy) / (2 * h)
              for e in np.eye(3)]
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-9)


def test_exact_jacobian_of_the_region_constraints(robot):
    problem = region_problem(robot, "size", **FREE)
    coverage = problem.region_coverage
    x = ca.MX.sym("x", 3)
    g = ca.vertcat(*(ca.vec(block) for _, block, _ in coverage.blocks(Design(problem, x))))
    jacobian = ca.Function("region_jacobian", [x], [ca.jacobian(g, x)])

    def numeric(x0):  # the compiled batch path, which shares no derivative code with CasADi's AD
        return np.concatenate([np.ravel(block, order="F") for _, block, _ in coverage.blocks(Design(problem, x0))])

    x0, h = np.array([0.4, 0.1, 0.8]), 1e-6
    fd = np.column_stack([(numeric(x0 + h * e) - numeric(x0 - h * e)) / (2 * h) for e in np.eye(3)])
    exact = np.asarray(jacobian(x0))
    np.testing.assert_allclose(exact, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())


def test_samples_fill_the_region_within_the_spacing():
    rng = np.random.default_rng(7)
    for region in (REGION, Box(-0.1, 0.2, -0.3, 0.05, 0.8, 1.0)):
        P, parts = region.samples(0.04)
        if isinstance(region, Cylinder):
            rho, a = region.radius * np.sqrt(rng.random(2000)), 2 * np.pi * rng.random(2000)
            Q = np.column_stack([rho * np.cos(a), rho * np.sin(a), rng.uniform(region.z_min, region.z_max, 2000)])
            assert np.all(np.hypot(P[:, 0], P[:, 1]) <= region.radius * (1 + 1e-12))
            assert np.allclose(np.hypot(*P[parts == "side r = 0.25"][:, :2].T), region.radius)
        else:
            lo, hi = np.array([region.x0, region.y0, region.z0]), np.array([region.x1, region.y1, region.z1])
            Q = lo + (hi - lo) * rng.random((2000, 3))
            assert np.all((P >= lo - 1e-12) & (P <= hi + 1e-12))
            assert np.allclose(P[parts == "face x = 0.2"][:, 0], 0.2)
        nearest = np.sqrt(((Q[:, None, :] - P[None]) ** 2).sum(-1)).min(axis=1)
        assert nearest.max() <= 0.04


@pytest.mark.parametrize("region, spacing", [(Cylinder(0.25, 0.9, 1.1), 0.05), (Box(-0.1, 0.1, -0.1, 0.1, 0.95, 1.05), 0.05),
                                             (Box(0.0, 0.3, 0.0, 0.3, 0.9, 1.2), 0.1), (Cylinder(0.2, 0.9, 1.03), 0.05)])
def test_a_side_that_is_a_whole_number_of_spacings_gets_no_extra_level(region, spacing):
    """The documented counts, ⌈side/h⌉ + 1 values along a side, in exact decimal arithmetic: 0.2 m at
    0.05 m is 5 levels, though (1.1 - 0.9) / 0.05 is 4.000000000000001 in binary."""
    def count(lo, hi):
        return math.ceil((Fraction(str(hi)) - Fraction(str(lo))) / Fraction(str(spacing))) + 1

    P, _ = region.samples(spacing)
    if isinstance(region, Cylinder):
        assert len(np.unique(P[:, 2])) == count(region.z_min, region.z_max)
        assert len(np.unique(np.round(np.hypot(P[:, 0], P[:, 1]), 12))) == count(0, region.radius)
    else:
        for axis, (lo, hi) in enumerate(((region.x0, region.x1), (region.y0, region.y1), (region.z0, region.z1))):
            assert len(np.unique(P[:, axis])) == count(lo, hi)


def test_an_uncoverable_region_says_which_part_fails(robot, capsys):
    # No L3 in the box reaches 1.6 m above the base (L1 + L2 + L3 ≤ 2 m, and the legs lean out).
    problem = replace(region_problem(robot, "size"), region=Cylinder(0.6, 1.0, 1.6), region_spacing=0.3)
    with pytest.raises(UnreachableError, match=r"top face z = 1\.6 \(\d+ of \d+ samples unreachable"):
        optimize(problem)
    assert main(["optimize", "--workspace", "cylinder:0.6:1.0:1.6", "--metric", "size", "--region-spacing",
                 "0.3"]) != 0
    assert "samples unreachable" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ("cylinder:0:0.9:1.1", "radius"), ("cylinder:-0.1:0.9:1.1", "radius"), ("cylinder:0.2:1.1:0.9", "z min < z max"),
    ("cylinder:0.2:1:1", "z min < z max"), ("box:0.1:0.1:0:1:0.5:1", "x min < x max"),
    ("box:0:1:0.5:0.2:0.5:1", "y min < y max"), ("cylinder:nan:0.9:1", "radius"), ("cylinder:0.2:0.9", "expected"),
    ("sphere:1:2:3", "unknown region"), ("box:0:1:0:1:0:x", "expected")])
def test_degenerate_regions_are_refused(text, message, capsys):
    with pytest.raises(InputError, match=message):
        parse_region(text)
    assert main(["optimize", "--workspace", text, "--metric", "size"]) != 0
    assert message in capsys.readouterr().err


def test_other_bad_input_is_refused(robot, capsys):
    with pytest.raises(UnreachableError, match="below the base"):
        DesignProblem(robot, (), metric="size", region=Cylinder(0.1, -0.2, 0.5))
    with pytest.raises(InputError, match="spacing"):
        REGION.samples(0.0)
    with pytest.raises(InputError, match="more than"):
        REGION.samples(1e-3)
    with pytest.raises(InputError, match="needs at least one trajectory"):
        DesignProblem(robot, (), region=REGION)
    with pytest.raises(InputError, match="region"):
        DesignProblem(robot, (circle(),), metric="gci")
    for args, message in ((["--max-condition", "0.5"], "condition-number bound"),
                          (["--max-condition", "2"], "condition-number bound"),
                          (["--region-spacing", "-1"], "spacing")):
        assert main(["optimize", "--workspace", "cylinder:0.25:0.9:1.1", "--metric", "size", *args]) != 0
        assert message in capsys.readouterr().err
    for args in (["--metric", "gci"], ["--region-spacing", "0.1"]):
        assert main(["optimize", *args]) != 0
        assert "--workspace" in capsys.readouterr().err


def test_cli_json_reports_the_region_and_its_energy_cost(capsys):
    assert main(["optimize", "--workspace", "cylinder:0.25:0.9:1.1", "--region-spacing", "0.1", "--samples", "101",
                 "--max-condition", "10", "--grid-step", "0.05", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    region = data["region"]
    assert region["kind"] == "cylinder" and region["samples"] == 102
    assert region["energy_cost"] == pytest.approx(data["energy"] - region["without_region"]["energy"], abs=1e-12)
    assert region["energy_cost"] > 0 and region["energy_cost_relative"] == pytest.approx(
        region["energy_cost"] / region["without_region"]["energy"])
    assert sum(p["samples"] for p in region["parts"]) == 102
    active = [label for p in region["parts"] for label, c in p["constraints"].items() if c["active"]]
    assert "region condition-number bound" in active
    assert all(c["failing"] == 0 for p in region["parts"] for c in p["constraints"].values())
    assert region["max_condition"] <= region["max_condition_frobenius"] <= 10 * (1 + 1e-6)
    assert data["value"] is None and math.isfinite(region["gci"])
    assert main(["optimize", "--workspace", "box:-0.1:0.1:-0.1:0.1:0.95:1.05", "--metric", "size",
                 "--region-spacing", "0.1", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["trajectories"] == [] and data["value"] == pytest.approx(data["energy"])
    assert data["value"] == pytest.approx(0.5 + data["optimum"])  # L1 + L2 + L3 with L1, L2 the robot's
