"""Input the physics contradicts, and API misuse: each refused or flagged, never used without a word.

Third hostile-input round (see also test_hostile_input.py): inertias no body can have, trajectory
files whose columns disagree, energy integrals from too few samples, and wrong types, shapes and
signs given to the Python API.
"""
import warnings

import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json

import rrrt_runtime as rrrt
from rrrt_runtime import Geometry, Inertial, InputError, Robot
from rrrt_runtime.core.errors import RRRTWarning, describe, finite_array
from rrrt_runtime.export import export

GEOMETRY = Geometry(0.4, 0.1, 0.8, 0.4, 0.1)


# --- inertias ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("inertia", [np.diag([1.0, 1.0, 2.5]), np.diag([0.0, 0.0, 1.0]),
                                     # rotated: the check is on the principal moments, not the diagonal
                                     np.array([[2.0, 1.5, 0], [1.5, 2.0, 0], [0, 0, 0.2]])])
def test_an_inertia_breaking_the_triangle_inequality_is_refused(inertia):
    eig = np.linalg.eigvalsh(inertia)
    assert eig[2] > eig[0] + eig[1]  # the case is what it claims
    with pytest.raises(InputError, match="not a body's.*I1 <= I2 \\+ I3"):
        Inertial((1, 1, 1), 1, inertia=(inertia, None, None))


@pytest.mark.parametrize("inertia", [np.diag([0.0, 1.0, 1.0]),  # a rod: equality
                                     np.diag([1.0, 2.0, 3.0]),  # a lamina: equality
                                     np.diag([1.0, 1.0, 1.0])])
def test_bodies_at_the_triangle_limit_are_accepted(inertia):
    assert Inertial((1, 1, 1), 1, inertia=(inertia, None, None)).inertia[0] == tuple(map(tuple, inertia.tolist()))


def test_the_triangle_check_also_reads_robot_files(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[geometry]\nL1 = 0.4\nL2 = 0.1\nL3 = 0.8\nR = 0.4\nr = 0.1\n[masses]\nlink1 = 2.0\n"
                    "link2 = 0.5\nlink3 = 2.0\nplatform = 3.0\n[inertia]\nlink1 = [0.01, 0.01, 0.05]\n")
    assert_user_error(*run("dynamics", "--robot", path), "bad.toml", "link1", "not a body's")


# --- wrong types, shapes and signs in the Python API ----------------------------------------------------

@pytest.mark.parametrize("kwargs, fragment", [
    (dict(gravity=9.81), "gravity must have shape \\(3,\\)"),
    (dict(gravity=[0, -9.81]), "gravity must have shape \\(3,\\)"),
    (dict(gravity=[0, 0, float("nan")]), "gravity must be finite"),
    (dict(platform_force="abc"), "platform_force must be an array of numbers"),
    (dict(geometry=(0.4, 0.1, 0.8, 0.4, 0.1)), "geometry must be a Geometry"),
    (dict(inertial={"m": 1}), "inertial must be an Inertial"),
])
def test_robot_arguments_are_validated(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        Robot("r", **{"geometry": GEOMETRY, **kwargs})


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(com=([0.2, 0.0], None, None)), "centre of mass of link1 must have shape"),
    (dict(com=([0.2, 0.0, float("inf")], None, None)), "centre of mass of link1 must be finite"),
    (dict(com=(None, None)), "exactly 3 links"),
    (dict(inertia=(5.0, None, None)), "inertia of link1 must have shape \\(3, 3\\)"),
    (dict(masses=(1, 2)), "masses must be 3 numbers"),
    (dict(masses=(1, 2, -3)), "mass of link3 must be a finite number >= 0 kg"),
    (dict(masses=(1, 2, "x")), "mass of link3 must be a number"),
])
def test_inertial_arguments_are_validated(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        Inertial(**{"masses": (1, 1, 1), "platform_mass": 1.0, **kwargs})


def test_inertial_does_not_alias_the_callers_arrays():
    com = np.array([0.2, 0.0, 0.0])
    inertial = Inertial((1, 1, 1), 1, com=(com, None, None))
    com[0] = 99.0
    assert inertial.com[0] == (0.2, 0.0, 0.0)


def test_zero_sample_and_one_sample_trajectories_are_refused():
    for n in (0, 1):
        with pytest.raises(InputError, match="N >= 2 sample times"):
            rrrt.Trajectory("t", np.arange(n, dtype=float), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)))


def test_messages_abbreviate_long_values_and_hide_numpy_types():
    with pytest.raises(InputError) as err:
        finite_array("p", list(range(10 ** 6)), (3,))
    assert len(str(err.value)) < 200 and "..." in str(err.value)
    assert describe(np.float64(0.0)) == "0.0" and "np." not in describe(np.array([1.0, 2.0]))
    with pytest.raises(InputError) as err:
        Geometry(np.float64(-1.0), 0.1, 0.8, 0.4, 0.1)
    assert "np.float64" not in str(err.value) and "-1.0" in str(err.value)


def test_deeply_nested_toml_is_refused_clearly(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("[geometry]\nL1 = " + "[" * 50_000 + "]" * 50_000 + "\n")
    assert_user_error(*run("ik", "0", "0", "1", "--robot", path), "deep.toml", "nested too deeply")


# --- trajectory files whose columns disagree ------------------------------------------------------------

def _csv(tmp_path, tr, name="motion.csv"):
    path = tmp_path / name
    rrrt.to_csv(tr, path)
    return path


@pytest.mark.parametrize("change, which", [
    (lambda tr: (tr.p, 2 * tr.pd, tr.pdd), "velocities and the positions"),        # velocities in the wrong unit
    (lambda tr: (tr.p, np.zeros_like(tr.pd), tr.pdd), "velocities and the positions"),
    (lambda tr: (tr.p, tr.pd, np.zeros_like(tr.pdd)), "accelerations and the velocities"),
    (lambda tr: (tr.p, tr.pd[:, [1, 0, 2]], tr.pdd), "velocities and the positions"),  # columns swapped
])
def test_a_file_whose_columns_contradict_each_other_is_flagged(tmp_path, change, which):
    tr = rrrt.circle()
    path = _csv(tmp_path, rrrt.Trajectory("bad", tr.t, *change(tr)))
    with pytest.warns(RRRTWarning, match=which):
        rrrt.from_csv(path)
    code, _, err = run("dynamics", "--trajectory-file", path, "--brief", "--json")
    assert code == 0 and f"rrrt: warning: {path}: the {which}" in err


@pytest.mark.parametrize("make", [lambda: rrrt.circle(samples=11), lambda: rrrt.circle(),
                                  lambda: rrrt.pick_and_place(), lambda: rrrt.pick_and_place(law="quintic")])
def test_consistent_files_are_not_flagged(tmp_path, make):
    path = _csv(tmp_path, make())
    with warnings.catch_warnings():
        warnings.simplefilter("error", RRRTWarning)
        rrrt.from_csv(path)


def test_inconsistency_measures_against_a_closed_form():
    """A circle at radius a, rate w, sampled at step h: the corrected trapezoidal rule misses the chord
    by a h^5 w^5 / 720 to leading order, the plain one the velocity step by a h^3 w^3 / 12."""
    a, w, n = 0.2, np.pi, 401
    tr = rrrt.circle(radius=a, omega=w, samples=n)
    h = tr.t[1]
    (velocity, _), (acceleration, _) = tr.inconsistency()["velocity"], tr.inconsistency()["acceleration"]
    step = 2 * a * np.sin(w * h / 2)  # the chord, the largest step of the motion
    assert velocity == pytest.approx(a * (h * w) ** 5 / 720 / step, rel=0.05)
    assert acceleration == pytest.approx(a * w * (h * w) ** 3 / 12 / (a * w * 2 * np.sin(w * h / 2)), rel=0.05)


# --- energy integrals from too few samples --------------------------------------------------------------

def test_energy_error_estimate_bounds_the_real_error(thesis_dynamics):
    """The estimate from halving the samples is at least the real error against a fine reference."""
    fine = rrrt.inverse_dynamics(thesis_dynamics, rrrt.circle(samples=20001))
    exact, exact_error = fine.energies(), fine.energy_errors()
    for n in (5, 11, 21, 51):
        res = rrrt.inverse_dynamics(thesis_dynamics, rrrt.circle(samples=n))
        values, errors = res.energies(), res.energy_errors()
        for name in ("positive", "absolute", "quadratic"):
            assert abs(values[name] - exact[name]) <= errors[name] + exact_error[name], (n, name)
    two = rrrt.inverse_dynamics(thesis_dynamics, rrrt.circle(samples=2))
    assert two.energy_errors()["positive"] == np.inf


@pytest.mark.parametrize("samples", ["2", "5"])
def test_too_few_samples_for_the_energy_warn(samples):
    code, _, err = run("dynamics", "--samples", samples, "--brief", "--json")
    assert code == 0 and "rrrt: warning:" in err and "integration error" in err and "--samples" in err


@pytest.mark.parametrize("command", [("dynamics", "--brief"), ("optimize",)])
@pytest.mark.parametrize("name", ["short.csv", "circle.csv"])  # a file named like a built-in is still a file
def test_too_few_rows_in_a_file_warn_with_advice_that_applies(tmp_path, command, name):
    path = tmp_path / name
    rrrt.to_csv(rrrt.circle(samples=5), path)
    code, _, err = run(*command, "--trajectory-file", path, "--json")
    assert code == 0 and "integration error" in err and "more rows" in err
    assert "--samples" not in err  # refused for a file: its samples are its rows


def test_messages_number_samples_from_1_as_the_file_rows(tmp_path):
    """The file's 2nd row leaves the workspace: the consistency warning and the error both call it sample 2."""
    from rrrt_runtime.model.trajectory import Trajectory

    still = np.zeros((2, 3))
    path = tmp_path / "out.csv"
    rrrt.to_csv(Trajectory("out", np.array([0.0, 1.0]), np.array([[0.2, 0, 1], [0, 0.2, 5.0]]), still, still), path)
    code, _, err = run("dynamics", "--trajectory-file", path)
    assert code == 2 and "(samples 1 and 2 of 2)" in err and "at sample 2 of 2 (t = 1 s" in err


def test_too_few_samples_for_the_metric_warn_in_optimize():
    """0 J from 2 samples of the circle (both at its start) is no optimum: said, as in dynamics."""
    code, _, err = run("optimize", "--samples", "2", "--max-starts", "1", "--json")
    assert code == 0 and "rrrt: warning: trajectory 'circle': with 2 samples" in err
    assert "'positive' energy cannot be estimated" in err and "--samples" in err
    code, _, err = run("optimize", "--samples", "101", "--max-starts", "1", "--grid-step", "0.1", "--json")
    assert code == 0 and "integration error" not in err


def test_enough_samples_do_not_warn():
    data, err = run_json("dynamics", "--brief")
    assert "integration error" not in err
    assert data["energy_error"]["positive"] < 0.01 * data["energy"]["positive"]


def _problem(robot):
    return rrrt.DesignProblem(robot, (rrrt.circle(samples=5),))


@pytest.mark.parametrize("call, fragment", [
    (lambda rb: rrrt.inverse_dynamics(rb, rrrt.circle(samples=5), threads="2"), "threads must be a whole number"),
    (lambda rb: rrrt.inverse_dynamics(rb, rrrt.circle(samples=5), threads=0), "threads must be a whole number"),
    (lambda rb: rrrt.inverse_dynamics(rb, rrrt.circle(samples=5), threads=True), "threads must be a whole number"),
    (lambda rb: rrrt.inverse_dynamics("robot", rrrt.circle()), "robot must be a Robot"),
    (lambda rb: rrrt.inverse_dynamics(rb, "circle"), "trajectory must be a Trajectory"),
    (lambda rb: rrrt.inverse_dynamics_at(rb, [0.2, 0, 1], "x", [0, 0, 0]), "pd must be an array of numbers"),
    (lambda rb: rrrt.inverse_dynamics_at(rb, [0.2, 0, 1], [0, 0], [0, 0, 0]), "pd must have shape \\(3,\\)"),
    (lambda rb: rrrt.energies([0, 1], [[1, 2, 3]], [[1, 2, 3]]), "tau must have shape \\(2, 3\\)"),
    (lambda rb: rb.with_geometry(L4=1.0), "unknown geometry 'L4'"),
    (lambda rb: rrrt.load_robot(5), "robot file must be a str or PathLike"),
    (lambda rb: rrrt.load_robot(""), "the robot file name is empty"),
    (lambda rb: rrrt.size(rrrt.preset("thesis-dynamics-servo"), "circle"), "trajectories must be a list or tuple"),
    (lambda rb: rrrt.size(rrrt.preset("thesis-dynamics-servo"), ["circle"]), "each trajectory must be a Trajectory"),
    (lambda rb: rrrt.size(rrrt.preset("thesis-dynamics-servo"), [rrrt.circle()], cycles=1.5), "cycles must be an integer"),
    (lambda rb: rrrt.functions("robot"), "robot must be a Robot"),
    (lambda rb: rrrt.workspace(None), "robot must be a Robot"),
    (lambda rb: rrrt.measures(None, [[0.2, 0, 1]]), "robot must be a Robot"),
    (lambda rb: rrrt.parameter_vector(None), "robot must be a Robot"),
    (lambda rb: rrrt.DesignProblem(None, (rrrt.circle(samples=5),)), "robot must be a Robot"),
    (lambda rb: rrrt.PlanProblem(None, [[0, 0, 1], [0.1, 0, 1]]), "robot must be a Robot"),
    (lambda rb: rrrt.compliance(None, [0.2, 0, 1]), "robot must be a Robot"),
    (lambda rb: rrrt.link_loads(None, rrrt.circle(samples=5)), "robot must be a Robot"),
    (lambda rb: rrrt.trajectory_deflection(None, rrrt.circle(samples=5)), "robot must be a Robot"),
    (lambda rb: rrrt.trajectory_deflection(rb, None), "trajectory must be a Trajectory"),
    (lambda rb: export(None, "out", "c"), "robot must be a Robot"),
    (lambda rb: export(rb, None, "urdf"), "output must be a str or PathLike"),
    (lambda rb: rrrt.circle(omega=1e160), "omega must be finite and at most 1e\\+100"),
    (lambda rb: rrrt.DesignProblem(rb, (rrrt.circle(samples=5),), lower="0.5"), "lower must be a number or a tuple"),
    (lambda rb: rrrt.evaluate(_problem(rb), [0.6, 0.7]), "design \\(L3\\) must have shape \\(1,\\)"),
    (lambda rb: rrrt.evaluate(_problem(rb), [np.nan]), "design \\(L3\\) must be finite"),
    (lambda rb: rrrt.evaluate(_problem(rb), ["a"]), "design \\(L3\\) must be an array of numbers"),
    (lambda rb: rrrt.grid_search(_problem(rb), [0.7, np.nan]), "grid values of L3 must be finite"),
    (lambda rb: rrrt.optimize(_problem(rb), starts=[[0.6, 0.7]]), "start \\(L3\\) must have shape \\(1,\\)"),
    (lambda rb: rrrt.optimize(_problem(rb), starts=[[5.0]]), "L3 = 5.0 outside \\[0.5, 1.5\\]"),
    (lambda rb: rrrt.optimize(_problem(rb), tol=-1), "tol must be a number > 0"),
])
def test_the_python_api_refuses_wrong_types_and_shapes(thesis_dynamics, call, fragment):
    with pytest.raises(InputError, match=fragment):
        call(thesis_dynamics)


def test_singular_messages_state_what_is_true_of_the_pose():
    """A nearly stretched leg (θ2 ≈ 0.002°, θ3 = 0) is called stretched, not |y_k| = L3."""
    _, _, err = run("ik", "0", "0", "0.4949999999", "--preset", "thesis-kinematics")
    assert "fully stretched (theta2 = 0.00238" in err and "|y_k| = L3" not in err
    _, _, err = run("ik", "0", "0.125", "0.2", "--preset", "thesis-kinematics")
    assert "leg(s) 1 with |y_k| = L3 (theta3 = 90 deg)" in err


@pytest.mark.parametrize("call, fragment", [
    (lambda rk: rrrt.forward_kinematics(rk, [1, 1, 1], wrist="abc"), "wrist must be an array of numbers"),
    (lambda rk: rrrt.forward_kinematics(rk, [1, 1, 1], wrist=(2, 1, 1)), "wrist must be one sign per leg"),
    (lambda rk: rrrt.forward_kinematics(rk, [1, 1, 1], max_iter=-1), "max_iter must be a whole number >= 1"),
    (lambda rk: rrrt.inverse_kinematics_batch(rk, [[60, 60, 300]], elbow=(1, 1)), "elbow must have shape \\(3,\\)"),
    (lambda rk: rrrt.inverse_kinematics_batch(rk, "abc"), "poses must be an \\(N, 3\\) array of numbers"),
    (lambda rk: rrrt.inverse_kinematics(rk, "abc"), "pose must be three finite numbers \\(x, y, z\\), got 'abc'"),
    (lambda rk: rrrt.inverse_kinematics("robot", [1, 2, 3]), "robot must be a Robot"),
    (lambda rk: rrrt.jacobian(rk, [60, 60, 300], elbow=(0, 1, 1)), "elbow must be one sign per leg"),
    (lambda rk: rrrt.forward_kinematics_all(rk, [1, 1, 1], starts_per_axis="x"), "starts_per_axis must be a whole"),
    (lambda rk: rrrt.forward_kinematics_trajectory(rk, [[1, 1, 1]], [0, 0, 400], steps=0), "steps must be a whole"),
    (lambda rk: rrrt.inverse_kinematics(rk, [60, 60, 300]).actuated(elbow=(1,)), "elbow must have shape \\(3,\\)"),
])
def test_the_kinematics_api_refuses_wrong_types_shapes_and_signs(thesis_kinematics, call, fragment):
    with pytest.raises(InputError, match=fragment):
        call(thesis_kinematics)


def test_unreachable_messages_print_enough_digits(thesis_kinematics):
    """cos θ2 just past −1 prints as a value past −1, not as −1."""
    with pytest.raises(rrrt.UnreachableError) as err:
        rrrt.inverse_kinematics(thesis_kinematics, [0, 0, 124.99999])  # folded, just out of reach
    import re
    value = float(re.search(r"cos θ2 = (-?[0-9.e+-]+)", str(err.value)).group(1))
    assert -1.0001 < value < -1  # past -1 by 2e-8, and printed so


def test_grid_step_is_the_step_given():
    """--grid-step 0.3 over [0.5, 1.5] steps by 0.3 (the upper bound closes the grid), not by 0.333."""
    data, _ = run_json("optimize", "--grid-step", "0.3")
    values = [g["value"] for g in data["grid"]]
    np.testing.assert_allclose(np.diff(values[:-1]), 0.3, rtol=1e-12)
    assert values[0] == 0.5 and values[-1] == 1.5 and len(values) == 5
