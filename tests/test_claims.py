"""No answer that claims more than it knows (issue 22): poses outside the workspace W+ and physics the
input contradicts are refused, each by one check with one message, on every path.

Checked against what does not share the checks' code: the spec's definition of W+ (p3 > 0), the mirror
symmetry of the IK (p3 enters it through p3² and atan2(p3, x_k), so (x, y, -z) reaches exactly where
(x, y, z) does), the mass matrix of a massless robot (zero), the runtime's own fixed-point friction.
"""
import dataclasses
import json
import re

import numpy as np
import pytest
from test_cli import assert_user_error, run
from test_structure import write_robot

import rrrt_runtime as rrrt
from rrrt_runtime import InputError, UnreachableError
from rrrt_runtime.analysis.forward import simulate
from rrrt_runtime.analysis.sizing import size
from rrrt_runtime.export import c as c_export
from rrrt_runtime.model.feasibility import BELOW_BASE

BELOW = "lies " + BELOW_BASE


@pytest.fixture(scope="module")
def robot():
    return rrrt.preset("thesis-dynamics")


# --- poses outside the workspace --------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["ik", 0, 0, -1],
    ["ik", 0, 0, 0],
    ["ik", 0.2, 0, -1, "--negative-cos3"],
    ["accuracy", "--pose", 0, 0, -1],
    ["accuracy", "--slice", -1],
    ["export", "--format", "mjcf", "--pose", 0, 0, -1],
    ["optimize", "--height", -1],
    ["dynamics", "--height", -1],
    ["loads", "--height", -1],
    ["simulate", "--height", -1],
    ["simulate", "--initial-offset", 0, 0, -1.5],
    ["size", "--height", -1],
    ["plan", "--waypoint", 0.2, 0, -1, "--waypoint", 0, 0.2, -1, "--duration", 1],
])
def test_every_command_refuses_a_pose_below_the_base_with_one_message(argv, tmp_path):
    if argv[0] == "export":
        argv = [*argv, "--output", tmp_path / "robot.xml"]
    assert_user_error(*run(*argv), BELOW)


def test_stiffness_refuses_a_pose_and_a_slice_below_the_base(tmp_path):
    path = write_robot(tmp_path)
    for argv in (["--pose", 0, 0, -1], ["--workspace", -1]):
        assert_user_error(*run("stiffness", "--robot", path, *argv), BELOW)


def test_a_trajectory_file_with_a_sample_below_the_base_names_it(tmp_path, robot):
    t = np.linspace(0, 1, 5)
    p = np.column_stack([np.full(5, 0.2), np.zeros(5), [1.0, 0.5, 0.0, 0.5, 1.0]])
    path = tmp_path / "dip.csv"
    path.write_text("t,x,y,z,vx,vy,vz,ax,ay,az\n" + "\n".join(
        ",".join(str(v) for v in (ti, *pi, 0, 0, 0, 0, 0, 0)) for ti, pi in zip(t, p)) + "\n")
    assert_user_error(*run("dynamics", "--trajectory-file", path), "sample 3 of 5", BELOW)


def test_the_batch_ik_and_the_public_ik_mark_poses_below_the_base_unreachable(robot):
    """The mirror (x, y, -z) of a reachable pose reaches on every leg by the IK's symmetry; below the base it is
    not part of W+, so it is unreachable, q NaN, status 0: in the batch IK, functions()['ik'] and the C export."""
    above = np.array([[0.2, 0.0, 1.0], [0.0, 0.1, 0.8], [0.1, -0.1, 1.1]])
    mirror = above * [1, 1, -1]
    batch = rrrt.inverse_kinematics_batch(robot, np.vstack([above, mirror, above * [1, 1, 0]]))
    assert batch.ok.tolist() == [True] * 3 + [False] * 6
    assert np.isnan(batch.q[3:]).all() and np.isfinite(batch.q[:3]).all()
    ik = rrrt.functions(robot)["ik"]
    exported = c_export._ik()
    for p in mirror:
        assert np.asarray(ik(p=p, branch=rrrt.DEFAULT_BRANCH)["status"]).ravel().tolist() == [0, 0, 0]
        theta1, status = (np.asarray(v).ravel() for v in exported(p, robot.geometry.vector(), robot.geometry.theta1_offset))
        assert status.tolist() == [0, 0, 0] and np.isnan(theta1).all()
    for p in above:
        assert np.asarray(exported(p, robot.geometry.vector(), robot.geometry.theta1_offset)[1]).ravel().tolist() == [1, 1, 1]
    from rrrt_runtime.analysis.workspace import measures

    assert measures(robot, np.vstack([above, mirror])).reachable.tolist() == [True] * 3 + [False] * 3


def test_the_exported_dynamics_status_is_zero_below_the_base(robot):
    f = c_export.functions(robot)["rrrt_inverse_dynamics"]
    for z, want in ((1.0, 1), (-1.0, 0)):
        status = f(p=[0.2, 0, z], pd=[0, 0, 0], pdd=[0, 0, 0])["status"]
        assert int(status) == want


def test_a_simulation_that_falls_through_the_base_stops_there(robot):
    """A robot whose W+ reaches down to the base plane (short L3) falls with zero torque from rest at
    z = 0.1 m: it stops at the first sample below the base, and up to the sample before it, it ran."""
    low = dataclasses.replace(robot, geometry=dataclasses.replace(robot.geometry, L3=(0.3, 0.3, 0.3)))
    t = np.linspace(0, 1.0, 101)
    still = rrrt.Trajectory("still", t, np.tile([0, 0, 0.1], (101, 1)), np.zeros((101, 3)), np.zeros((101, 3)))
    with pytest.raises(UnreachableError, match="the simulation stopped at t = ([0-9.]+) s: the platform p = .*"
                       + re.escape(BELOW)) as err:
        simulate(low, still, controller="none")
    stop = float(str(err.value).split("t = ")[1].split(" s")[0])
    i = int(np.argmin(np.abs(t - stop)))
    before = simulate(low, still.part(0, i), controller="none")
    assert before.p[:, 2].min() > 0 and before.p[-1, 2] < 0.1


def test_the_thesis_table_2_6_is_solved_below_the_base_only_when_asked(robot):
    p = np.array([88.7357, -83.5172, -29.3396]) * 1e-3  # m: the thesis prints mm
    kin = rrrt.preset("thesis-kinematics")
    with pytest.raises(UnreachableError, match=re.escape(BELOW)):
        rrrt.inverse_kinematics(kin, p)
    below = rrrt.inverse_kinematics(kin, p, below_base=True).actuated()
    mirror = rrrt.inverse_kinematics(kin, p * [1, 1, -1]).actuated(elbow=(-1, -1, -1))
    np.testing.assert_allclose(below, -mirror, atol=1e-12)  # θ1 -> -θ1 with the elbow swapped


def test_fk_says_when_its_solution_lies_below_the_base():
    code, out, err = run("fk", 90, 90, 90, "--preset", "thesis-kinematics", "--guess", 0, 0, -0.4, "--json")
    data = json.loads(out)
    assert code == 0 and data["solutions"][0][2] < 0 and data["above_base"] == [False]
    assert BELOW_BASE in err


# --- physics the input contradicts ------------------------------------------------------------------

def test_a_massless_robot_does_not_simulate(robot, tmp_path):
    massless = dataclasses.replace(robot, inertial=dataclasses.replace(robot.inertial, masses=(0.0, 0.0, 0.0),
                                                                      platform_mass=0.0))
    with pytest.raises(InputError, match="mass matrix .* not positive definite .*masses > 0"):
        simulate(massless, rrrt.circle(samples=11))
    with pytest.raises(InputError, match="mass matrix .* not positive definite"):
        rrrt.forward_dynamics_at(massless, [0.2, 0, 1], [0, 0, 0], [0, 0, 0])
    # the same robot's inverse dynamics is zero torque everywhere: the closed form of no mass
    assert np.abs(rrrt.inverse_dynamics(massless, rrrt.circle(samples=11)).tau).max() == 0


def test_sizing_refuses_trajectories_that_do_not_join():
    servo = rrrt.preset("thesis-dynamics-servo")
    circle, pnp = rrrt.circle(), rrrt.pick_and_place()
    gap = float(np.linalg.norm(pnp.p[0] - circle.p[-1]))
    assert gap > 0.3
    with pytest.raises(InputError, match=f"trajectory 2 'pick_and_place' starts .*{gap:.6g} m and "):
        size(servo, [circle, pnp])
    # a cycle that does not close is refused only when it repeats
    half = rrrt.circle(duration=1.0)
    assert float(np.linalg.norm(half.p[-1] - half.p[0])) > 0.3
    size(servo, [half])
    with pytest.raises(InputError, match="trajectory 1 'circle' starts .*before it \\(the cycle repeats\\)"):
        size(servo, [half], cycles=2)
    size(servo, [circle, circle], cycles=3)  # joins and closes
    assert_user_error(*run("size", "--trajectory", "circle", "--trajectory", "pick-and-place"), "do not join")


def test_functions_refuse_the_inverse_dynamics_of_a_load_dependent_friction():
    servo = rrrt.preset("thesis-dynamics-servo")
    loaded = dataclasses.replace(servo, friction=dataclasses.replace(servo.friction, mu=0.1, pin_radius=0.01))
    f = rrrt.functions(loaded)
    assert "inverse_dynamics" not in f and "ik" in f  # the kinematics stays available
    with pytest.raises(InputError, match="load-dependent friction .* a CasADi function of the state alone cannot"):
        f["inverse_dynamics"]
    # what a bound function with load = 0 would have silently dropped: the fixed point's share
    state = ([0.2, 0, 1], [0, 0.6, 0], [-2, 0, 0])
    exact = rrrt.inverse_dynamics_at(loaded, *state).tau
    without = rrrt.functions(servo)["inverse_dynamics"](p=state[0], pd=state[1], pdd=state[2],
                                                       branch=rrrt.DEFAULT_BRANCH)["tau"]
    assert np.abs(exact - np.asarray(without).ravel()).max() > 1e-3 * np.abs(exact).max()
    with pytest.raises(InputError, match="no function 'nope'"):
        f["nope"]


# --- a limit reported as a result ---------------------------------------------------------------------

def test_a_best_gear_ratio_on_the_end_of_its_search_says_so():
    """The circle's least RMS motor torque lies beyond the searched range's 300:1 (the worst leg's RMS
    still falls there, by the drive's closed form); the least electrical energy lies inside."""
    import math

    from rrrt_runtime.model.drives import motor_outputs

    servo = rrrt.preset("thesis-dynamics-servo")
    circle = rrrt.circle()
    sizing = size(servo, [circle])
    res = rrrt.inverse_dynamics(servo, circle)
    w = np.gradient(circle.t)

    def worst_rms(n):
        tm = motor_outputs(dataclasses.replace(servo.drive, gear_ratio=n), res.tau, res.qd[:, :, 0],
                           res.qdd[:, :, 0]).motor_torque
        return math.sqrt(float((w @ tm ** 2).max()) / circle.duration)

    assert worst_rms(330.0) < worst_rms(300.0)  # still falling at the range's end
    assert "upper end of the search (n ≤ 300, the gear-ratio range)" in sizing.at_limit(sizing.gear_ratio_min_rms)
    assert sizing.at_limit(sizing.gear_ratio_min_energy) is None
    code, out, err = run("size", "--preset", "thesis-dynamics-servo", "--trajectory", "circle")
    assert code == 0 and "at the upper end of the search" in out


def _massless(robot):
    return dataclasses.replace(robot, inertial=dataclasses.replace(robot.inertial, masses=(0.0, 0.0, 0.0),
                                                                   platform_mass=0.0))


def test_a_metric_that_does_not_depend_on_the_design_has_no_optimum(robot):
    """A massless robot needs no torque (the inverse dynamics' closed form is 0), a still platform no
    power: every design costs the same 0 J and none is an optimum."""
    from rrrt_runtime.design.optimize import DesignProblem, optimize

    for r, trajectory in ((_massless(robot), rrrt.circle(samples=21)), (robot, rrrt.circle(omega=0.0, samples=21))):
        assert rrrt.inverse_dynamics(r, trajectory).energies()["positive"] == 0
        with pytest.raises(InputError, match="'positive' metric is 0 at every one of the .* none is an optimum"):
            optimize(DesignProblem(r, (trajectory,)))
    # the quadratic metric of the still platform (its holding torque) does depend on L3
    result = optimize(DesignProblem(robot, (rrrt.circle(omega=0.0, samples=21),), metric="quadratic"))
    assert result.energy < result.start.energy


def test_a_time_optimal_plan_of_a_massless_robot_ends_on_the_floor_and_is_refused(robot):
    """No mass, no torque: a torque bound limits nothing, and the fastest motion is the planner's floor."""
    from rrrt_runtime import ConvergenceError
    from rrrt_runtime.design.plan import PlanProblem, plan

    problem = PlanProblem(_massless(robot), np.array([[0.2, 0, 1.0], [0, 0.1, 1.0]]), time_optimal=True,
                          max_torque=10.0, intervals=6, rest=True)
    with pytest.raises(ConvergenceError, match="shortest duration the planner allows .* a floor and not an optimum"):
        plan(problem)


@pytest.mark.parametrize("argv, says", [
    (("simulate", "--samples", "21"), "tracking error over the 21 output samples: max"),
    (("loads", "--samples", "21", "--stations", "9"), "maxima over 21 samples x 9 stations per link"),
])
def test_maxima_over_samples_say_which_samples(argv, says):
    """A maximum taken over samples is a lower bound of the motion's own: the text says over which."""
    code, out, err = run(*argv)
    assert code == 0, err
    assert says in out
