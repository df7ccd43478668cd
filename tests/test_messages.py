"""Messages that name the real cause (issue 22): each case is made to happen, and its message is
checked for the cause, not for the cause a naive reading of the symptom would blame."""
from dataclasses import replace

import numpy as np
import pytest
from test_cli import assert_user_error, run
from test_structure import ROBOT as STRUCTURAL

import rrrt_runtime as rrrt
from rrrt_runtime.analysis import structure


@pytest.mark.parametrize("E", [2.1e15, 2.1e25, 2.1e30])
def test_stiff_links_are_not_a_singular_pose(E):
    """With E → ∞ the links are rigid and C → J⁻¹ K_θ⁻¹ J⁻ᵀ (spec §10): at E = 2.1e25 the 6x6
    stiffness spans 1e13 in its diagonal, which is no singularity."""
    robot = replace(STRUCTURAL, material=rrrt.Material(E, E / 2.6))
    p = [0.1, 0.05, 0.95]
    J = rrrt.jacobian(robot, p).J
    rigid = np.linalg.inv(J) @ np.linalg.inv(J).T / robot.actuated_stiffness
    result = structure.compliance(robot, p)
    assert not result.singular
    # the beams' part of C scales as 1/E: about 1.05 of the rigid part at steel's 2.1e11 Pa
    assert np.abs(result.compliance - rigid).max() <= (2 * 2.1e11 / E + 1e-12) * np.abs(rigid).max()


def test_a_singular_pose_is_still_singular():
    robot = replace(STRUCTURAL, material=rrrt.Material(2.1e25, 2.1e25 / 2.6)).with_geometry(L3=0.2)
    assert structure.compliance(robot, [0.0, 0.0, 0.4]).singular  # a direct singularity (test_accuracy's)


def test_a_stiff_feedback_loop_is_blamed_on_the_gains_not_a_singularity():
    """kp = 1e14 1/s² gives a closed loop of 1e-7 s at a regular pose: the integrator stalls."""
    with pytest.raises(rrrt.UnreachableError, match="regular there .* gains kp = 1e\\+14 .* lower the gains") as info:
        rrrt.simulate(rrrt.preset("thesis-dynamics"), rrrt.circle(samples=11), controller="pd", kp=1e14, kd=1.0,
                      duration=0.2)
    assert "closest to a singular" not in str(info.value)


@pytest.mark.parametrize("body, fragment", [
    ("t,tau1,tau2,tau3\n0,1,2,3\n0.5,1,2,3\n0.5,1,2,3\n3,0,0,0\n", "line 4, column 't': t = 0.5 s does not follow"),
    ("# comment\nt,tau1,tau2,tau3\n0,1,2,3\n1,1,2e7,3\n3,0,0,0\n", "line 4: tau_leg2 = 2e+07 N·m is beyond"),
    ("t [s],tau_leg1 [N*m],tau_leg2 [N*m],tau_leg3 [N*m]\n0,0,0,0\n3,-5e6,0,0\n", "line 3: tau_leg1 = -5e+06 N·m"),
])
def test_torque_file_errors_name_the_file_line(tmp_path, body, fragment):
    """1-based lines of the file, counting the header and comments, as an editor shows them."""
    path = tmp_path / "tau.csv"
    path.write_text(body)
    code, out, err = run("simulate", "--torques", path)
    assert_user_error(code, out, err, f"{path}: {fragment}")


def test_a_duration_far_below_the_physical_range_is_refused_as_such():
    """1 µs for 0.3 m needs ~5e12 N·m even on the cycloidal reference: not a bound to relax."""
    problem = rrrt.PlanProblem(rrrt.preset("thesis-dynamics"), [[0.2, 0, 1], [-0.1, 0.1, 0.95]], 1e-6)
    with pytest.raises(rrrt.InputError, match="outside the physical range.* at least about 0.002"):
        rrrt.plan(problem)
    code, out, err = run("plan", "--waypoint", 0.2, 0, 1, "--waypoint", -0.1, 0.1, 0.95, "--duration", 1e-6)
    assert_user_error(code, out, err, "outside the physical range")
    assert "relax a bound" not in err


def test_a_waypoint_inside_the_margins_is_named_not_a_bound():
    """(0, 0, 1.2649) is reachable, 1e-5 m below the stretched legs: within the reach margin, which
    no duration or bound can change (it was 'relax a bound or give a longer duration')."""
    robot = rrrt.preset("thesis-dynamics")
    margins = r"waypoint 1 .* within the plan's reach margins .*\|cos θ2\| = 0.99996"
    with pytest.raises(rrrt.UnreachableError, match=margins):
        rrrt.PlanProblem(robot, [[0, 0, 1.2649], [0.1, 0, 1]], 1.0)


def test_a_leg_index_is_checked():
    with pytest.raises(rrrt.InputError, match="leg index k"):
        rrrt.preset("thesis-dynamics").geometry.leg(3)


@pytest.mark.parametrize("argv, typed", [
    (["optimize", "--region", "0.1"], "--region"),  # was read as --region-spacing 0.1, without a word
    (["optimize", "--region", "cylinder:0.3:0.8:1.1"], "--region"),  # was "argument --region-spacing: ..."
    (["workspace", "--res", "20"], "--res"),
])
def test_an_abbreviated_option_is_not_taken_for_another(argv, typed):
    code, out, err = run(*argv)
    assert_user_error(code, out, err, f"unrecognized arguments: {typed}")
