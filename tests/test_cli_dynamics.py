"""`rrrt dynamics` and its files: the model's torques through the CLI, output files, refused input."""
import sys
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json

sys.path.insert(0, str(Path(__file__).parent / "reference"))
import pinocchio_3rrrt as pinocchio_reference  # noqa: E402

TABLE_3_1 = {"L1": 0.4, "L2": 0.1, "L3": [0.8] * 3, "R": 0.4, "r": 0.1, "m": [2.0, 0.5, 2.0], "mp": 3.0}


@pytest.fixture(scope="module")
def circle_json():
    data, _ = run_json("dynamics", "--preset", "thesis-dynamics", "--trajectory", "circle", "--samples", "201")
    return data


def test_circle_torques_are_the_models(circle_json):
    t = np.array(circle_json["t"])
    assert len(t) == 201 and t[0] == 0 and t[-1] == pytest.approx(2.0)
    w = np.pi
    tau = np.array(circle_json["tau"])
    for i in (0, 37, 100, 163):
        c, s = np.cos(w * t[i]), np.sin(w * t[i])
        p = [0.2 * c, 0.2 * s, 1.0]
        pd = [-0.2 * w * s, 0.2 * w * c, 0.0]
        pdd = [-0.2 * w * w * c, -0.2 * w * w * s, 0.0]
        ref = pinocchio_reference.inverse_dynamics(TABLE_3_1, p, pd, pdd)["tau"]
        np.testing.assert_allclose(tau[i], ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_energies_integrate_the_printed_powers(circle_json):
    t, power = np.array(circle_json["t"]), np.array(circle_json["power"])
    e = circle_json["energy"]
    assert set(e) == {"positive", "net", "absolute", "bus", "quadratic"}
    assert e["positive"] == pytest.approx(np.trapezoid(np.maximum(power, 0).sum(axis=1), t), rel=1e-12)
    assert e["bus"] == pytest.approx(np.trapezoid(np.maximum(power.sum(axis=1), 0), t), rel=1e-12)
    tau = np.array(circle_json["tau"])
    assert e["quadratic"] == pytest.approx(np.trapezoid((tau**2).sum(axis=1), t), rel=1e-12)
    qd1 = np.array(circle_json["joints"]["qd"])[:, :, 0]
    np.testing.assert_allclose(power, tau * qd1, rtol=1e-12, atol=1e-12)


def test_csv_and_figures_are_written_and_never_overwritten(tmp_path):
    csv, plots = tmp_path / "out.csv", tmp_path / "figs"
    code, out, err = run("dynamics", "--samples", "21", "--csv", csv, "--plot", plots)
    assert code == 0, err
    header = csv.read_text().splitlines()[0].split(",")
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (21, len(header)) and header[:4] == ["t [s]", "x [m]", "y [m]", "z [m]"]
    assert len(list(plots.glob("fig3-*_leg*.png"))) == 6
    before = csv.read_bytes()
    assert_user_error(*run("dynamics", "--samples", "21", "--csv", csv), "exists", "--force")
    assert csv.read_bytes() == before
    assert run("dynamics", "--samples", "11", "--csv", csv, "--force")[0] == 0
    assert np.loadtxt(csv, delimiter=",", skiprows=1).shape[0] == 11


def test_refused_input():
    assert_user_error(*run("dynamics", "--preset", "thesis-kinematics"), "masses")
    assert_user_error(*run("dynamics", "--radius", "0.9"), "sample 1 of", "leg")
    assert_user_error(*run("dynamics", "--samples", "1"), "samples")


def test_malformed_trajectory_file_names_line_and_column(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,x,y,z,vx,vy,vz,ax,ay,az\n0,0,0,1,0,0,0,0,0,0\n0.1,0,0,one,0,0,0,0,0,0\n")
    assert_user_error(*run("dynamics", "--trajectory-file", path), "line 3", "'z'")


def test_brief_json_keeps_the_required_keys_only(circle_json):
    from test_cli import run_json

    brief, _ = run_json("dynamics", "--samples", "201", "--brief")
    assert {"t", "tau", "power", "energy"} <= set(brief) and "reactions" not in brief
    assert brief["tau"] == circle_json["tau"] and brief["energy"] == circle_json["energy"]
