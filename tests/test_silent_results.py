"""Results that used to come out wrong without a word: each case is checked against an independent computation."""
import numpy as np
import pytest

from rrrt_runtime.kinematics import forward_kinematics, inverse_kinematics
from rrrt_runtime.tolerances import FK_SINGULAR
from test_cli import run_json


def _twin_measures(np_model, robot, p, theta1):
    """The FK measures from the NumPy twin's dF/dp and dF/dθ1 at p with the solution's own θ1."""
    dF_dp, dF_dt = np_model.robot_fk_jacobians(np.asarray(p)[None], np.asarray(theta1)[None], robot.geometry)
    norms = np.linalg.norm(dF_dp[0], axis=1)
    direct = abs(np.linalg.det(dF_dp[0] / norms[:, None]))
    inverse = (np.abs(dF_dt[0]) / (robot.geometry.L1 * norms)).min()
    sv = np.linalg.svd(dF_dp[0], compute_uv=False)
    return direct, inverse, sv[-1] / sv[0]


@pytest.mark.parametrize("theta1_deg, guess, singular", [
    # elbow (-, -, -): dF/dp nearly rank 2 there, which the elbow (+, +, +) check never saw
    ((-21.74444736747931, 52.08098937873674, -21.633711764481255), (-70, 90, -170), True),
    # well conditioned in its own mode; the elbow (+, +, +) Jacobian at that p is not
    ((-23.834411336173513, 0.756159279563155, -35.27077887001976), (26, 115, -260), False),
])
def test_fk_singular_flag_belongs_to_the_solution_itself(np_model, thesis_kinematics, theta1_deg, guess, singular):
    theta1 = np.radians(theta1_deg)
    sol = forward_kinematics(thesis_kinematics, theta1, guess=guess)
    direct, inverse, ratio = _twin_measures(np_model, thesis_kinematics, sol.p, theta1)
    assert sol.direct == pytest.approx(direct, rel=1e-6) and sol.inverse == pytest.approx(inverse, rel=1e-6)
    assert sol.singular is singular
    assert bool(ratio < FK_SINGULAR) is singular  # the twin's σ_min / σ_max of dF/dp agrees
    data, _ = run_json("fk", *theta1_deg, "--guess", *guess)
    assert data["singular"] == [singular]
    assert data["singularity_measures"] == [{"direct": sol.direct, "inverse": sol.inverse}]


def test_fk_measures_match_the_twin_in_every_assembly_mode(np_model, random_data, rng):
    """Random robots, poses and elbows: the measures come from the mode's own θ1, not elbow (+, +, +)."""
    for _ in range(8):
        robot = random_data.robot(rng)
        for p in random_data.poses(robot, 3, rng):
            elbow = tuple(int(e) for e in rng.choice([-1, 1], 3))
            theta1 = inverse_kinematics(robot, p).actuated(elbow)
            sol = forward_kinematics(robot, theta1, guess=p)
            direct, inverse, _ = _twin_measures(np_model, robot, sol.p, theta1)
            assert sol.direct == pytest.approx(direct, rel=1e-6, abs=1e-12)
            assert sol.inverse == pytest.approx(inverse, rel=1e-6, abs=1e-12)
            assert sol.singular is not bool(direct > FK_SINGULAR and inverse > FK_SINGULAR)


def test_fk_measures_do_not_depend_on_the_length_unit(thesis_kinematics):
    theta1 = inverse_kinematics(thesis_kinematics, [60, 60, 300]).actuated((1, -1, 1))
    base = forward_kinematics(thesis_kinematics, theta1, guess=[60, 60, 300])
    g = thesis_kinematics.geometry
    for s in (1e-3, 1e3):
        robot = thesis_kinematics.with_geometry(L1=g.L1 * s, L2=g.L2 * s, L3=tuple(np.multiply(g.L3, s)),
                                                R=g.R * s, r=g.r * s)
        sol = forward_kinematics(robot, theta1, guess=base.p * s)
        assert sol.direct == pytest.approx(base.direct, rel=1e-9)
        assert sol.inverse == pytest.approx(base.inverse, rel=1e-9)
