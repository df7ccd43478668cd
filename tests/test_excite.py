"""Excitation trajectories (`rrrt.excitation`, `rrrt excite`), each claim against something independent:

- the condition number reported is the one a NumPy SVD gives of the base regressor from
  `rrrt.regressor` at the samples of the written CSV (columns scaled to unit norm);
- it is lower than that of random feasible Fourier paths drawn here, from the series' formula;
- every sample lies in W+ with the margins, by the spec's closed-form IK written in NumPy
  (conftest's np_model), and within the drive's ratings by `rrrt.inverse_dynamics`;
- the Fourier motion's velocity and acceleration are the derivatives of its position (finite
  differences), it is periodic and starts at rest;
- with the exact Hessian IPOPT ends at a KKT point (its residuals from the NLP's own derivatives);
- the CSV is a trajectory file `rrrt dynamics`, `simulate` and `optimize` read;
- bad input is refused with a message.
"""
import contextlib
import io
import json

import casadi as ca
import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime import cli

ROBOT = "thesis-dynamics-servo"
#: The design margins the excitation keeps (design.objectives.Margins' defaults, written again).
MARGIN_COS, MARGIN_Y, MIN_HEIGHT = 0.01, 0.01, 0.01


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def result(excitation):
    return excitation


@pytest.fixture(scope="module")
def robot():
    return rrrt.preset(ROBOT)


def scaled_condition(robot, base, p, pd, pdd):
    """cond of the stacked base regressor, columns scaled to unit norm, by NumPy's SVD."""
    W = base.base_regressor(rrrt.regressor(robot, p, pd, pdd)).reshape(-1, base.count)
    s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    return s[0] / s[-1]


def fourier(t, period, p0, a, b):
    """The series of the docstring, written again: p, ṗ, p̈ (n, 3) of a, b (3, N)."""
    w = 2 * np.pi / period * np.arange(1, a.shape[1] + 1)
    s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    return p0 + (s / w) @ a.T - (c / w) @ b.T, c @ a.T + s @ b.T, -(s * w) @ a.T + (c * w) @ b.T


def within(robot, np_model, p, pd, pdd):
    """Whether the states meet the excitation's limits, checked independently: the spec's IK (margins,
    height) in NumPy and the drive's ratings by rrrt.inverse_dynamics (motor side)."""
    q, c2, s3 = [], [], []
    for k in range(3):
        leg = np_model.leg_vector(robot.geometry, k)
        _, s, c = np_model.leg_ik(p, leg)
        c2.append(c)
        s3.append(np.abs(s) * leg[2])
    c2, y = np.array(c2), np.array(s3)
    L3 = np.array(robot.geometry.L3)[:, None]
    if not (np.all(np.abs(c2) <= 1 - MARGIN_COS) and np.all(y <= L3 - MARGIN_Y) and np.all(p[:, 2] >= MIN_HEIGHT)):
        return False
    t = np.arange(len(p), dtype=float)  # times do not enter the inverse dynamics at a sample
    res = rrrt.inverse_dynamics(robot, rrrt.Trajectory("check", t, p, pd, pdd))
    drive = robot.drive
    return bool(np.abs(res.motor.motor_torque).max() <= drive.peak_torque
                and np.abs(res.motor.motor_speed).max() <= drive.max_speed
                and np.sqrt((res.motor.motor_torque ** 2).mean(axis=0)).max() <= drive.rated_torque
                and np.all(res.closure >= 0.01))


def test_the_reported_condition_number_is_numpys_of_the_written_file(result, robot, tmp_path):
    path = rrrt.to_csv(result.trajectory, tmp_path / "excitation.csv")
    tr = rrrt.from_csv(path)
    assert np.array_equal(tr.p, result.trajectory.p) and np.array_equal(tr.pdd, result.trajectory.pdd)
    assert scaled_condition(robot, result.base, tr.p, tr.pd, tr.pdd) == pytest.approx(result.condition, rel=1e-9)
    # the smooth bound IPOPT minimised lies within the Schatten norm's factor n^(1/16) above it
    assert result.condition <= result.bound <= result.condition * result.base.count ** (1 / 16)


def test_it_beats_random_feasible_fourier_paths(result, robot, np_model):
    rng = np.random.default_rng(3)
    period, t = result.motion.period, result.trajectory.t
    conditions = []
    while len(conditions) < 6:
        p0 = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.6, 1.2)])
        a, b = rng.normal(0, 0.3, (2, 3, 3))
        a -= a.mean(axis=1, keepdims=True)  # at rest at t = 0, as the result
        b -= np.arange(1, 4) * (b @ np.arange(1, 4))[:, None] / 14
        for _ in range(20):
            states = fourier(t, period, p0, a, b)
            if np.isfinite(states[0]).all() and within(robot, np_model, *states):
                conditions.append(scaled_condition(robot, result.base, *states))
                break
            a, b = 0.7 * a, 0.7 * b
    assert result.condition < min(conditions), conditions


def test_every_sample_is_in_the_workspace_and_within_the_ratings(result, robot, np_model):
    tr = result.trajectory
    assert within(robot, np_model, tr.p, tr.pd, tr.pdd)
    assert result.between <= 0  # and so between the samples
    drive = robot.drive
    assert result.limits == {"torque": drive.peak_torque, "speed": drive.max_speed, "rms_torque": drive.rated_torque}


def test_the_motion_is_a_periodic_fourier_series_from_rest(result):
    m, tr = result.motion, result.trajectory
    p, pd, pdd = fourier(tr.t, m.period, m.p0, m.a, m.b)
    assert np.allclose(p, tr.p, rtol=0, atol=1e-14) and np.allclose(pdd, tr.pdd, rtol=0, atol=1e-12)
    h = 1e-5
    for t in (0.3, 1.7):
        (p1, v1, _), (p2, v2, _) = (m(np.array([t + s]), np) for s in (-h, h))
        _, v, a = m(np.array([t]), np)
        assert np.allclose((p2 - p1) / (2 * h), v, atol=1e-8) and np.allclose((v2 - v1) / (2 * h), a, atol=1e-6)
    assert np.allclose(tr.p[0], tr.p[-1], atol=1e-14) and np.allclose(tr.pd[0], 0, atol=1e-14)
    assert np.allclose(tr.pdd[0], 0, atol=1e-13)
    t = ca.SX.sym("t")
    symbolic = ca.Function("m", [t], list(m(t, ca)))
    assert np.allclose(np.asarray(symbolic(1.7)[2]).ravel(), m(np.array([1.7]), np)[2][0], atol=1e-12)


def test_with_the_exact_hessian_ipopt_ends_at_a_kkt_point(robot):
    result = rrrt.excitation(robot, harmonics=2, samples=21, starts=1, exact_hessian=True, max_iter=300,
                             time_budget=1e6)  # to its KKT point, however slow the machine
    assert result.status == "Solve_Succeeded" and result.starts[0].condition == result.condition
    kkt = result.kkt
    assert kkt["stationarity"] < 1e-8 and kkt["violation"] <= 1e-9 and kkt["complementarity"] < 1e-6, kkt
    assert result.condition < result.start_condition


def test_the_written_file_is_a_trajectory_the_other_commands_read(result, tmp_path):
    path = rrrt.to_csv(result.trajectory, tmp_path / "excitation.csv")
    code, out, err = run("dynamics", "--preset", ROBOT, "--trajectory-file", path, "--json")
    assert code == 0, err
    tau = np.array(json.loads(out)["tau"])
    assert np.allclose(tau, rrrt.inverse_dynamics(rrrt.preset(ROBOT), result.trajectory).tau, rtol=1e-12, atol=1e-12)
    code, out, err = run("simulate", "--preset", ROBOT, "--trajectory-file", path, "--duration", "0.2", "--json")
    assert code == 0, err
    code, out, err = run("optimize", "--preset", ROBOT, "--trajectory-file", path, "--max-starts", "1", "--json")
    assert code == 0, err
    assert 0.5 <= json.loads(out)["optimum"] <= 1.5  # L3, m: within the design range


def test_the_command_writes_what_it_reports_and_refuses_to_overwrite(tmp_path):
    path = tmp_path / "e.csv"
    argv = ("excite", "--preset", ROBOT, "--harmonics", "2", "--samples", "21", "--starts", "1", "--max-iter", "20",
            "--output", path)
    code, out, err = run(*argv, "--json")
    assert code == 0, err
    data = json.loads(out)
    robot, base = rrrt.preset(ROBOT), rrrt.base_parameters(rrrt.preset(ROBOT))
    tr = rrrt.from_csv(path)
    assert scaled_condition(robot, base, tr.p, tr.pd, tr.pdd) == pytest.approx(data["condition"], rel=1e-9)
    assert data["files"] == [str(path)] and len(tr.t) == data["samples"] == 21
    before = path.read_bytes()
    code, out, err = run(*argv)
    assert code == 2 and "exists" in err and "--force" in err and path.read_bytes() == before, err


@pytest.mark.parametrize("options, expected", [
    (["--harmonics", "0"], "harmonics must be"),
    (["--harmonics", "1"], "one harmonic per axis cannot move"),
    (["--period", "0"], "the period must be > 0 s"),
    (["--period", "-2"], "the period must be > 0 s"),
    (["--samples", "5"], "at least 4 per period of the highest harmonic"),
    (["--max-torque", "-1"], "max torque must be > 0"),
    (["--max-torque", "0.01"], "no path meets the limits"),
])
def test_bad_input_is_refused_with_a_message(options, expected):
    code, out, err = run("excite", "--preset", ROBOT, *options)
    assert code == 2 and out == "" and expected in err and "Traceback" not in err, err


def test_a_robot_without_a_drive_has_no_limits_unless_given():
    bare = rrrt.preset("thesis-dynamics")
    with pytest.raises(rrrt.InputError, match="no path meets the limits"):
        rrrt.excitation(bare, harmonics=2, samples=21, starts=1, max_torque=1.0)  # below its weight's torques
    free = rrrt.excitation(bare, harmonics=2, samples=21, starts=1, max_iter=5)
    assert free.limits == {} and free.side == "joint"
    limited = rrrt.excitation(bare, harmonics=2, samples=21, starts=1, max_iter=5, max_torque=80.0, max_speed=3.0)
    assert limited.limits == {"torque": 80.0, "speed": 3.0}
    res = rrrt.inverse_dynamics(bare, limited.trajectory)
    assert np.abs(res.tau).max() <= 80.0 and np.abs(res.qd[:, :, 0]).max() <= 3.0  # joint side
