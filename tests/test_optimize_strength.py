"""Section dimensions as design parameters and the minimum safety factor as a design constraint
(rrrt_runtime/optimize.py SECTION_PARAMETERS, objectives.py SafetyFactor, structure.strength_function).

The references: masses and inertias by hand (ρ A L and the beam formulas), a robot given those by
hand as plain [masses]/[inertia], structure.link_loads (the numeric loads that tests/test_structure.py
checks against the joint reactions and the static parabola), central differences of evaluate(),
and the von Mises stress itself for the smooth constraint form.
"""
import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json

import rrrt_runtime as rrrt
from rrrt_runtime.analysis import structure
from rrrt_runtime.design.objectives import SafetyFactor
from rrrt_runtime.design.optimize import Design, DesignProblem, energy_function, evaluate, optimize
from rrrt_runtime.model.dynamics import inverse_dynamics, parameter_vector
from rrrt_runtime.model.robot import Section, robot_from_dict

RHO, YIELD = 7850.0, 2.35e8
BASE = {"geometry": {"L1": 0.4, "L2": 0.1, "L3": 0.8, "R": 0.4, "r": 0.1},
        "masses": {"platform": 3.0},
        "sections": {"link1": {"shape": "tube", "outer": 0.03, "inner": 0.026},
                     "link2": {"shape": "rectangle", "width": 0.02, "height": 0.035},
                     "link3": {"shape": "rod", "diameter": 0.02}},
        "material": {"E": 2.1e11, "nu": 0.3, "density": RHO, "yield": YIELD}}
ROBOT = robot_from_dict(BASE, "strength", "test")
TRAJ = rrrt.circle(samples=41)
STATIONS = 11  # few stations keep the NLP small; every check below uses the same ones


def tube_by_hand(D, d, L):
    """(m, I_xx, I_yy) of a uniform tube of length L: ρ A L, m (D² + d²)/8, m (L²/12 + (D² + d²)/16)."""
    m = RHO * math.pi * (D ** 2 - d ** 2) / 4 * L
    return m, m * (D ** 2 + d ** 2) / 8, m * (L ** 2 / 12 + (D ** 2 + d ** 2) / 16)


def test_section_masses_follow_lengths_and_sections_by_hand():
    moved = ROBOT.with_geometry(L1=0.45, L3=0.9)
    m1, ixx, iyy = tube_by_hand(0.03, 0.026, 0.45)
    assert moved.inertial.masses[0] == pytest.approx(m1, rel=1e-14)
    assert moved.inertial.masses[2] == pytest.approx(RHO * math.pi * 0.02 ** 2 / 4 * 0.9, rel=1e-14)
    assert moved.inertial.com[2] == pytest.approx((0.45, 0, 0))
    assert np.diag(moved.inertial.inertia[0]) == pytest.approx([ixx, iyy, iyy], rel=1e-14)
    resized = moved.with_sections((Section("tube", (0.03, 0.026)), Section("rectangle", (0.02, 0.035)),
                                   Section("tube", (0.025, 0.02))))
    m3, ixx3, iyy3 = tube_by_hand(0.025, 0.02, 0.9)
    assert resized.inertial.masses[2] == pytest.approx(m3, rel=1e-14)
    assert np.diag(resized.inertial.inertia[2]) == pytest.approx([ixx3, iyy3, iyy3], rel=1e-14)
    # A per-leg L3 would give the legs different link3 masses: refused, as in the robot file.
    with pytest.raises(rrrt.InputError, match="link3's mass cannot follow"):
        ROBOT.with_geometry(L3=(0.8, 0.85, 0.8))


def test_design_dynamics_equal_a_robot_given_the_hand_computed_masses():
    """The NLP's parameters (symbolic in the lengths and sections) at a design equal those of a robot
    whose masses and inertias are given explicitly, computed by hand for that design."""
    problem = DesignProblem(ROBOT, (TRAJ,), ("L3", "rod_diameter_3", "tube_outer_1"), (0.6, 0.005, 0.027),
                            (1.2, 0.04, 0.05))
    x = np.array([0.95, 0.013, 0.034])
    m1, ixx1, iyy1 = tube_by_hand(0.034, 0.026, 0.4)
    m3, ixx3, iyy3 = tube_by_hand(0.013, 0.0, 0.95)
    m2 = ROBOT.inertial.masses[1]
    data = {**BASE, "geometry": {**BASE["geometry"], "L3": 0.95},
            "masses": {"link1": m1, "link2": m2, "link3": m3, "platform": 3.0},
            "inertia": {"link1": [ixx1, iyy1, iyy1], "link2": list(np.diag(ROBOT.inertial.inertia[1])),
                        "link3": [ixx3, iyy3, iyy3]}}
    data.pop("sections")
    by_hand = robot_from_dict(data, "by-hand", "test")
    x_sym = ca.MX.sym("x", 3)
    d = Design(problem, x_sym)
    params = ca.Function("p", [x_sym], [parameter_vector(ROBOT, d.geom, d.dims)])(x)
    assert np.allclose(np.asarray(params).ravel(), parameter_vector(by_hand), rtol=1e-13, atol=1e-16)
    ev = evaluate(problem, x)
    assert ev.energy == pytest.approx(inverse_dynamics(by_hand, TRAJ).energies()["positive"], rel=1e-10)


@pytest.mark.parametrize("seed", [0, 1])
def test_symbolic_stress_equals_link_loads_at_random_designs(seed):
    rng = np.random.default_rng(seed)
    names = ("L3", "rod_diameter_3", "tube_outer_1", "tube_inner_1", "rectangle_height_2")
    lower, upper = (0.7, 0.005, 0.028, 0.01, 0.01), (1.0, 0.04, 0.05, 0.027, 0.05)
    problem = DesignProblem(ROBOT, (TRAJ,), names, lower, upper, constraints=(SafetyFactor(2.0, STATIONS),))
    piece = problem.constraints[0]
    x_sym = ca.MX.sym("x", len(names))
    stress = ca.Function("s", [x_sym], [piece.von_mises(Design(problem, x_sym))])
    for _ in range(2):
        x = lower + rng.random(len(names)) * (np.array(upper) - lower)
        loads = structure.link_loads(problem.robot_at(x), TRAJ, STATIONS)
        # (leg, link) x (sample, station), as the piece stacks them
        expected = np.array([link.von_mises.ravel() for link in loads.links])
        symbolic = np.asarray(stress(x))
        numeric = piece.von_mises(Design(problem, x))
        for got in (symbolic, numeric):
            assert np.allclose(got, expected, rtol=1e-10, atol=1e-12 * expected.max())


@pytest.mark.parametrize("shape, dims", [("rod", (0.02,)), ("tube", (0.03, 0.024)), ("rectangle", (0.02, 0.035))])
def test_smooth_margins_hold_exactly_where_the_von_mises_stress_is_allowed(shape, dims):
    rng = np.random.default_rng(3)
    N, T, My, Mz = rng.normal(size=(4, 2000)) * np.array([[2e4], [50], [80], [80]])
    N[:100], My[100:200], Mz[100:200] = 0.0, 0.0, 0.0  # pure bending / no bending: the degenerate cases
    vm = structure.section_von_mises(shape, dims, N, T, My, Mz)
    for ratio in (1 - 1e-6, 1 + 1e-6):  # allowable just below and just above each stress
        g = np.max(structure.stress_margins(shape, dims, N, T, My, Mz, vm * ratio), axis=0)
        assert np.all((g <= 0) == (ratio > 1))


def test_lightest_link_that_holds_meets_the_safety_factor_exactly():
    S = 4.0
    free = DesignProblem(ROBOT, (TRAJ,), ("rod_diameter_3",), (0.003,), (0.03,))
    light = optimize(free, starts=[[0.02]])
    # Without the constraint the lightest rod wins and breaks: the constraint has something to do.
    assert light.x[0] == pytest.approx(0.003)
    weakest = structure.link_loads(free.robot_at(light.x), TRAJ, STATIONS).min_safety_factor
    assert weakest < S
    # A factor the lightest rod meets leaves the optimum where it was, the stress constraint inactive.
    loose = optimize(replace(free, constraints=(SafetyFactor(weakest * 0.9, STATIONS),)), starts=[[0.02]])
    assert loose.x[0] == pytest.approx(0.003) and not any(a.startswith("safety factor") for a in loose.active)
    problem = replace(free, constraints=(SafetyFactor(S, STATIONS),))
    result = optimize(problem, starts=[[0.02]])
    assert not result.from_scan
    loads = structure.link_loads(problem.robot_at(result.x), TRAJ, STATIONS)
    assert loads.min_safety_factor >= S * (1 - 1e-7)
    assert loads.min_safety_factor == pytest.approx(S, rel=1e-5)  # the thinnest rod that holds
    assert any(a.startswith("safety factor of leg") for a in result.active)
    assert evaluate(problem, result.x * 0.99).feasible is False  # a thinner rod does not hold
    assert result.energy < evaluate(problem, [0.02]).energy


def test_active_set_optimum_is_a_kkt_point_of_the_full_nlp():
    """The default path takes a safety factor's stress entries into IPOPT's NLP on an active set of samples
    (optimize._FullSolve). Its optimum must meet every entry (every sample, leg, link, station), be a KKT
    point of the full NLP (all of them; multipliers by non-negative least squares on the active ones and
    the bounds), and be the optimum IPOPT reaches on the full NLP itself from the same start."""
    from scipy.optimize import nnls

    from rrrt_runtime import SILENT
    from rrrt_runtime.core import defaults
    from rrrt_runtime.core.tolerances import FEASIBILITY_TOL
    from rrrt_runtime.design.optimize import _nlp, _solve, ipopt_options

    problem = DesignProblem(ROBOT, (TRAJ,), ("L3", "rod_diameter_3"), (0.7, 0.003), (1.0, 0.03), metric="quadratic",
                            constraints=(SafetyFactor(4.0, STATIONS),))
    result = optimize(problem, starts=[[0.8, 0.02]])
    assert not result.from_scan and any(a.startswith("safety factor of leg") for a in result.active)
    nlp, lbz, ubz, g_ub, _ = _nlp(problem)
    z = nlp["x"]
    assert z.numel() == 2  # the quadratic metric has no slacks: the KKT conditions are in x alone
    full = ca.Function("full", [z], [nlp["f"], ca.gradient(nlp["f"], z), nlp["g"], ca.jacobian(nlp["g"], z)])
    f, grad, g, J = (np.asarray(v) for v in full(result.x))
    grad, g = grad.ravel(), g.ravel()
    assert g.max() <= FEASIBILITY_TOL and evaluate(problem, result.x).feasible
    # The active set's NLP took the stress at fewer than half the samples: what the test is about.
    solve = _solve(problem, defaults.IPOPT_TOL, defaults.OPTIMIZE_TIME_BUDGET, False, SILENT)
    others = sum(np.size(b.g) for piece in problem.constraint_pieces if not piece.lazy
                 for b in piece.blocks(Design(problem, result.x)))
    assert solve.solver.size1_out("g") - others < (len(g) - others) / 2
    active = g > -1e-7
    bounds = [-np.eye(2)[j] for j in range(2) if result.x[j] - lbz[j] <= 1e-9] + \
             [np.eye(2)[j] for j in range(2) if ubz[j] - result.x[j] <= 1e-9]
    M = np.column_stack([J[active].T, *bounds]) if bounds else J[active].T
    multipliers, residual = nnls(M, -grad)
    assert residual <= 1e-7 * np.linalg.norm(grad)
    assert multipliers[:active.sum()].max() > 0  # a stress entry holds the optimum
    # IPOPT on the full NLP from the same start reaches the same optimum.
    solver = ca.nlpsol("full", "ipopt", nlp, ipopt_options(defaults.IPOPT_TOL, defaults.OPTIMIZE_TIME_BUDGET))
    reference = solver(x0=[0.8, 0.02], lbx=lbz, ubx=ubz, ubg=g_ub)
    assert solver.stats()["success"]
    assert np.allclose(result.x, np.asarray(reference["x"]).ravel(), rtol=0, atol=1e-7)
    assert result.energy == pytest.approx(float(reference["f"]), rel=1e-9)


def test_gradients_in_a_section_parameter_match_central_differences():
    problem = DesignProblem(ROBOT, (TRAJ,), ("tube_outer_1", "rod_diameter_3"), (0.027, 0.005), (0.05, 0.04),
                            metric="quadratic", constraints=(SafetyFactor(2.0, STATIONS),))
    x, h = np.array([0.036, 0.017]), 1e-6
    value, gradient = energy_function(problem)(x)
    assert float(value) == pytest.approx(evaluate(problem, x).energy, rel=1e-12)
    piece = problem.constraints[0]
    x_sym = ca.MX.sym("x", 2)
    stress = piece.von_mises(Design(problem, x_sym))
    dstress = ca.Function("ds", [x_sym], [ca.jacobian(ca.vec(stress), x_sym)])(x)
    for i in range(2):
        e = np.eye(2)[i] * h
        fd = (evaluate(problem, x + e).energy - evaluate(problem, x - e).energy) / (2 * h)
        assert float(gradient[i]) == pytest.approx(fd, rel=1e-6)
        fd_stress = (piece.von_mises(Design(problem, x + e)) - piece.von_mises(Design(problem, x - e))) / (2 * h)
        assert np.allclose(np.asarray(dstress[:, i]).ravel(), fd_stress.ravel(order="F"), rtol=1e-5,
                           atol=1e-6 * np.abs(fd_stress).max())


@pytest.mark.parametrize("robot, parameters, lower, upper, fragment", [
    (rrrt.preset("thesis-dynamics-servo"), ("tube_outer_3",), (0.01,), (0.05,), "has no [sections]"),
    (ROBOT, ("tube_outer_3",), (0.01,), (0.05,), "has a rod there, whose parameters are rod_diameter_3"),
    (ROBOT, ("tube_inner_1",), (0.0297,), (0.031,), "no design in the bounds is a tube (inner diameter from 0.0297"),
    (ROBOT, ("tube_outer_1", "tube_inner_1"), (0.01, 0.03), (0.029, 0.04), "outer up to 0.029"),
    (ROBOT, ("L3_1",), (0.6,), (1.0,), "needs one L3 on every leg"),
])
def test_bad_section_parameters_are_clear_errors(robot, parameters, lower, upper, fragment):
    with pytest.raises(rrrt.InputError) as exc:
        DesignProblem(robot, (TRAJ,), parameters, lower, upper)
    assert fragment in str(exc.value)


def test_safety_factor_needs_a_positive_factor_and_a_robot_with_sections():
    with pytest.raises(rrrt.InputError, match="must be > 0"):
        SafetyFactor(0.0)
    with pytest.raises(rrrt.InputError, match="has no \\[sections\\]"):
        DesignProblem(rrrt.preset("thesis-dynamics-servo"), (TRAJ,), constraints=(SafetyFactor(2.0),))
    no_yield = replace(ROBOT, material=replace(ROBOT.material, yield_strength=None))
    with pytest.raises(rrrt.InputError, match="no yield strength"):
        DesignProblem(no_yield, (TRAJ,), constraints=(SafetyFactor(2.0),))
    # rrrt loads's memory limit (stations x samples) holds for the NLP's stress rows too
    with pytest.raises(rrrt.InputError, match="3,000 stations along 201 trajectory samples"):
        DesignProblem(ROBOT, (rrrt.circle(samples=201),), constraints=(SafetyFactor(2.0, stations=3000),))


def test_cli_bad_section_parameter_and_safety_factor():
    assert_user_error(*run("optimize", "--preset", "thesis-dynamics-servo", "--parameter", "tube_outer_3",
                           "--samples", "21"), "has no [sections]")
    assert_user_error(*run("optimize", "--preset", "thesis-dynamics-servo", "--min-safety-factor", "2",
                           "--samples", "21"), "has no [sections]")


def test_sections_of_links_with_given_masses_change_the_stress_only():
    # No density: nothing follows from the sections (a given mass alone would still scale their inertia).
    material = {k: v for k, v in BASE["material"].items() if k != "density"}
    given = robot_from_dict({**BASE, "material": material,
                             "masses": {"link1": 0.5, "link2": 0.5, "link3": 2.0, "platform": 3.0}}, "given", "test")
    problem = DesignProblem(given, (TRAJ,), ("rod_diameter_3",), (0.005,), (0.04,),
                            constraints=(SafetyFactor(2.0, STATIONS),))
    thin, thick = evaluate(problem, [0.01]), evaluate(problem, [0.03])
    assert thin.energy == thick.energy  # the masses are the file's, whatever the section
    piece = problem.constraints[0]
    for x in (0.01, 0.03):
        loads = structure.link_loads(problem.robot_at([x]), TRAJ, STATIONS)
        expected = [link.von_mises.ravel() for link in loads.links]
        assert np.allclose(piece.von_mises(Design(problem, np.array([x]))), expected, rtol=1e-10)


def test_cli_lightest_tube_meets_the_safety_factor(tmp_path):
    robot = tmp_path / "links.toml"
    robot.write_text('[geometry]\nL1 = 0.4\nL2 = 0.1\nL3 = 0.8\nR = 0.4\nr = 0.1\n[masses]\nplatform = 3.0\n'
                     '[sections]\nlink1 = { shape = "tube", outer = 0.03, inner = 0.026 }\n'
                     'link2 = { shape = "rectangle", width = 0.02, height = 0.035 }\n'
                     'link3 = { shape = "tube", outer = 0.02, inner = 0.016 }\n'
                     '[material]\nE = 2.1e11\nnu = 0.3\ndensity = 7850\nyield = 2.35e8\n')
    data, _ = run_json("optimize", "--robot", robot, "--trajectory", "circle", "--samples", "11", "--parameter",
                       "tube_inner_3", "--lower", "0.002", "--upper", "0.0195", "--min-safety-factor", "15",
                       "--max-starts", "1", "--grid-step", "0.005")
    # The JSON's safety factor is rrrt loads's at the optimum (41 stations, those of the constraint).
    assert data["strength"]["min_safety_factor"] >= 15 * (1 - 1e-7)
    assert data["strength"]["min_safety_factor"] == pytest.approx(15, rel=1e-6)
    assert data["optimum"] < 0.0195 and any(a.startswith("safety factor") for a in data["active_constraints"])
    D, d = 0.02, data["optimum"]
    assert data["strength"]["link_masses"][2] == pytest.approx(7850 * math.pi * (D ** 2 - d ** 2) / 4 * 0.8, rel=1e-12)


def test_tube_bounds_that_allow_no_tube_get_a_wall_constraint():
    """Overlapping bounds of a tube's diameters: the designs whose wall is below 1 % of the outer diameter
    are infeasible, and the lightest tube without a strength constraint has exactly that wall."""
    problem = DesignProblem(ROBOT, (TRAJ,), ("tube_outer_1", "tube_inner_1"), (0.02, 0.01), (0.04, 0.039))
    assert [piece.link for piece in problem.section_pieces] == [0]
    assert not evaluate(problem, [0.03, 0.0295]).feasible  # a valid tube, but its wall is below 1 %
    assert evaluate(problem, [0.03, 0.029]).feasible
    result = optimize(problem, starts=[[0.03, 0.026]])
    outer, inner = result.x
    assert inner == pytest.approx(0.98 * outer, rel=1e-6) and "tube wall of link 1" in result.active
    problem.robot_at(result.x)  # a valid robot
    assert DesignProblem(ROBOT, (TRAJ,), ("tube_outer_1",), (0.03,), (0.04,)).section_pieces == ()


def test_safety_factor_needs_a_trajectory():
    with pytest.raises(rrrt.InputError, match="give at least one"):
        DesignProblem(ROBOT, (), metric="size", region=rrrt.Cylinder(0.1, 0.9, 1.0),
                      constraints=(SafetyFactor(2.0),))
