"""Tests of the `rrrt` command line (rrrt_runtime/cli/) and the demo report (rrrt_runtime/report.py).

The CLI runs in-process through main(argv), with stdout and stderr captured; one test runs the
installed console script. Expected IK values come from the NumPy twin of the spec's closed form
(conftest `np_model`), never from the runtime's IK.
"""
import contextlib
import io
import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from rrrt_runtime import cli
from rrrt_runtime.cli import common

#: The thesis's kinematics robot, written again from spec section 5 (mm).
SPEC_GEOMETRY = types.SimpleNamespace(L1=185.0, L2=185.0, L3=(125.0, 125.0, 125.0), R=87.0, r=87.0)
ANGLE_TOL = 1e-9  # deg: the runtime and the twin evaluate the same closed form
#: The preset of that robot, in m: the tests give it the spec's poses (mm) converted by metres(), and
#: compare with the closed form in mm (angles do not depend on the length unit).
KIN = ("--preset", "thesis-kinematics")
VALID_ROBOT = """\
[geometry]
L1 = 0.185
L2 = 0.185
L3 = 0.125
R = 0.087
r = 0.087
"""


def metres(p_mm):
    """A position of the spec (mm) in m, as the CLI takes it for the preset."""
    return [v / 1000 for v in p_mm]


def run(*argv):
    """main(argv) in-process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def run_json(*argv):
    code, out, err = run(*argv, "--json")
    assert code == 0, err
    return strict_json(out), err


def strict_json(text):
    """Parse exactly one JSON document; NaN and Infinity are refused."""
    def refuse(name):
        raise AssertionError(f"non-finite number {name} in JSON output")
    return json.loads(text, parse_constant=refuse)


def assert_user_error(code, out, err, *fragments):
    assert code == 2
    assert out == ""
    assert "Traceback" not in err
    assert "rrrt: error: " in err
    for fragment in fragments:
        assert fragment in err, err


def expected_ik(np_model, p, elbow, wrist=1):
    """(3, 5) joint angles in degrees from the spec's closed form, NaN where a leg cannot reach p."""
    q = [np_model.leg_ik(np.asarray(p, float), np_model.leg_vector(SPEC_GEOMETRY, k), elbow, wrist)[0]
         for k in range(3)]
    return np.degrees(np.array(q))


# --- ik -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("p", [(60, 60, 300), (-60, 80, 350), (10, -20, 380)])
def test_ik_json_matches_the_spec_closed_form(np_model, p):
    data, _ = run_json("ik", *metres(p), *KIN)
    assert data["p"] == metres(p)
    assert data["robot"]["name"] == "thesis-kinematics" and data["singular"] is False
    assert [leg["leg"] for leg in data["legs"]] == [1, 2, 3]
    plus, minus = expected_ik(np_model, p, +1), expected_ik(np_model, p, -1)
    assert np.isfinite(plus).all() and np.isfinite(minus).all()
    for k, leg in enumerate(data["legs"]):
        assert leg["branches"] == [{"elbow": "+", "wrist": "+"}, {"elbow": "-", "wrist": "+"}]
        assert leg["singular"] is False
        np.testing.assert_allclose(leg["joints_deg"], [plus[k], minus[k]], rtol=0, atol=ANGLE_TOL)
        assert leg["theta1_deg"] == [leg["joints_deg"][0][0], leg["joints_deg"][1][0]]
        assert all(-180 < a <= 180 for q in leg["joints_deg"] for a in q)


def test_ik_agrees_with_the_thesis_where_the_thesis_is_right():
    # legs 2 and 3 at (60, 60, 300): the thesis prints 20.60, 151.03 and 33.54, 177.03 (2 decimals)
    data, _ = run_json("ik", *metres((60, 60, 300)), *KIN)
    np.testing.assert_allclose(data["legs"][1]["theta1_deg"], [20.60, 151.03], rtol=0, atol=0.005)
    np.testing.assert_allclose(data["legs"][2]["theta1_deg"], [33.54, 177.03], rtol=0, atol=0.005)


def test_ik_negative_cos3_adds_branches_after_the_default_ones(np_model):
    # a pose where every leg also reaches with cos theta3 < 0: the mirror above the base of the thesis's
    # second FK point (spec §5), which lies below it
    p = (88.7357, -83.5172, 29.3396)
    data, _ = run_json("ik", *metres(p), "--negative-cos3", *KIN)
    for k, leg in enumerate(data["legs"]):
        assert [(b["elbow"], b["wrist"]) for b in leg["branches"]] == [("+", "+"), ("-", "+"), ("+", "-"),
                                                                        ("-", "-")]
        want = [expected_ik(np_model, p, e, w)[k] for w in (1, -1) for e in (1, -1)]
        diff = np.degrees(np_model.angle_diff(np.radians(leg["joints_deg"]), np.radians(want)))
        assert np.abs(diff).max() <= ANGLE_TOL
        assert all(math.cos(math.radians(q[2])) < 0 for q in leg["joints_deg"][2:])


def test_ik_singular_pose_returns_the_solution_with_a_warning(tmp_path):
    # the robot in mm, as the spec: there the stretched pose is exact (in m round-off leaves the
    # branches 1e-6 deg apart, the square root of a rounding error)
    path = tmp_path / "mm.toml"
    path.write_text("[geometry]\nL1 = 185.0\nL2 = 185.0\nL3 = 125.0\nR = 87.0\nr = 87.0\n", encoding="utf-8")
    code, out, err = run("ik", 0, 0, 495, "--json", "--robot", path)
    assert code == 0
    data = strict_json(out)
    assert data["singular"] is True
    assert all(leg["singular"] for leg in data["legs"])
    for leg in data["legs"]:
        np.testing.assert_allclose(leg["theta1_deg"], [90.0, 90.0], rtol=0, atol=1e-9)  # branches merge
    assert "rrrt: warning: singular pose" in err and "stretched" in err


def test_ik_regular_pose_has_no_warning():
    code, _, err = run("ik", *metres((60, 60, 300)), *KIN)
    assert code == 0 and err == ""


def test_ik_human_output_is_a_table(np_model):
    code, out, _ = run("ik", *metres((60, 60, 300)), *KIN)
    assert code == 0 and "at p = (0.06, 0.06, 0.3) m (angles in deg)" in out
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:3] == ["leg", "elbow", "wrist"])
    rows = [line.split() for line in lines[header + 2:] if line.strip()]
    assert [r[:3] for r in rows] == [["1", "+", "+"], ["1", "-", "+"], ["2", "+", "+"], ["2", "-", "+"],
                                     ["3", "+", "+"], ["3", "-", "+"]]
    assert float(rows[0][3]) == pytest.approx(expected_ik(np_model, (60, 60, 300), 1)[0, 0], abs=5e-5)


def _first_unreachable_leg(np_model, p):
    q = expected_ik(np_model, p, +1)
    return 1 + int(np.flatnonzero(~np.isfinite(q).all(axis=1))[0])


@pytest.mark.parametrize("p, why", [
    ((0, 0, 900), "too far"),           # beyond the stretched legs: every leg, leg 1 is named
    ((-100, -90, 300), "sideways"),     # leg 2's sideways offset |y_2| = 131.6 > L3; legs 1, 3 reach
    ((0, 0, 1), "too close"),
])
def test_ik_unreachable_names_the_leg(np_model, p, why):
    leg = _first_unreachable_leg(np_model, p)
    code, out, err = run("ik", *metres(p), *KIN)
    assert_user_error(code, out, err, f"leg {leg} cannot reach", why)


def test_ik_unreachable_leg_2_only(np_model):
    q = expected_ik(np_model, (-100, -90, 300), +1)
    assert np.isfinite(q[0]).all() and not np.isfinite(q[1]).any() and np.isfinite(q[2]).all()


@pytest.mark.parametrize("argv", [
    ("ik", "nan", 0, 300), ("ik", 0, "inf", 300), ("ik", 0, 0, "-inf"), ("ik", 0, 0, "NaN"),
    ("ik", "x", 0, 300), ("fk", "nan", 90, 90), ("fk", 90, 90, "inf"),
    ("fk", 90, 90, 90, "--guess", 0, "nan", 400),
])
def test_non_finite_or_non_numeric_input_is_refused(argv):
    code, out, err = run(*argv)
    assert_user_error(code, out, err, "expected a")


@pytest.mark.parametrize("angle", ["270", "-180", "180.5", "-1e3"])
def test_fk_angles_outside_the_range_are_refused(angle):
    code, out, err = run("fk", angle, 90, 90)
    assert_user_error(code, out, err, "(-180, 180]")


def test_negative_numbers_in_exponent_form_are_values():
    code, out, err = run("ik", "-6e-2", "8e-2", "3.5e-1", "--json", *KIN)
    assert code == 0, err
    assert strict_json(out)["p"] == [-0.06, 0.08, 0.35]


# --- robot files and presets ----------------------------------------------------------------------

@pytest.mark.parametrize("text, fragment", [
    ("[geometry]\nL1 = 0.185\n", "missing"),
    (VALID_ROBOT.replace("L1 = 0.185", "L1 = -0.185"), "L1 must be"),
    (VALID_ROBOT.replace("L1 = 0.185", 'L1 = "long"'), "must be a number"),
    (VALID_ROBOT + "colour = 3\n", "unknown key"),
    ("[geometry\nL1 = 1", "not valid TOML"),
])
def test_malformed_robot_file_is_a_clear_error(tmp_path, text, fragment):
    path = tmp_path / "robot.toml"
    path.write_text(text, encoding="utf-8")
    code, out, err = run("ik", 0.06, 0.06, 0.3, "--robot", path)
    assert_user_error(code, out, err, fragment)


def test_missing_robot_file_and_unknown_preset(tmp_path):
    assert_user_error(*run("ik", 0.06, 0.06, 0.3, "--robot", tmp_path / "none.toml"), "cannot read robot file")
    assert_user_error(*run("ik", 0.06, 0.06, 0.3, "--preset", "thesis-examples"), "unknown preset")


def test_preset_and_robot_are_mutually_exclusive(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_text(VALID_ROBOT, encoding="utf-8")
    assert_user_error(*run("ik", 0.06, 0.06, 0.3, "--robot", path, *KIN),
                      "not allowed with")


def test_robot_file_gives_the_same_answer_as_the_preset(tmp_path):
    path = tmp_path / "my-robot.toml"
    path.write_text(VALID_ROBOT, encoding="utf-8")
    from_file, _ = run_json("ik", 0.06, 0.06, 0.3, "--robot", path)
    from_preset, _ = run_json("ik", 0.06, 0.06, 0.3, *KIN)
    assert from_file["robot"]["name"] == "my-robot" and from_file["robot"]["file"] == str(path)
    assert from_file["legs"] == from_preset["legs"]


def test_binary_robot_file_is_a_clear_error(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_bytes(b"\xff\xfe\x00binary")
    assert_user_error(*run("ik", 0.06, 0.06, 0.3, "--robot", path), "robot.toml")


# --- fk -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("p", [(60, 60, 300), (-60, 80, 350), (10, -20, 380)])
def test_fk_round_trip_with_ik(p):
    ik, _ = run_json("ik", *metres(p), *KIN)
    theta = [leg["theta1_deg"][0] for leg in ik["legs"]]  # elbow + on every leg
    guess = np.array(metres(p)) + [0.003, -0.002, 0.004]
    fk, _ = run_json("fk", *theta, "--guess", *guess, *KIN)
    assert fk["theta1_deg"] == theta and fk["mode"] == "newton" and fk["guess"] == guess.tolist()
    assert len(fk["solutions"]) == len(fk["residuals"]) == 1
    np.testing.assert_allclose(fk["solutions"][0], metres(p), rtol=0, atol=1e-9)
    assert 0 <= fk["residuals"][0] <= 1e-14


@pytest.mark.parametrize("p", [(60, 60, 300), (-60, 80, 350)])
def test_fk_all_contains_the_ik_pose(p):
    ik, _ = run_json("ik", *metres(p), *KIN)
    theta = [leg["theta1_deg"][0] for leg in ik["legs"]]
    code, out, err = run("fk", *theta, "--all", "--json", *KIN)
    assert code == 0
    data = strict_json(out)
    assert data["mode"] == "all" and data["guess"] is None
    distances = np.linalg.norm(np.array(data["solutions"]) - metres(p), axis=1)
    assert distances.min() <= 1e-9
    assert "rrrt: " in err  # progress on stderr


def test_fk_thesis_example_from_its_start():
    data, _ = run_json("fk", 90, 90, 90, "--guess", *metres((2, 2, 495)), *KIN)
    # a singular pose: Newton converges linearly, to about 1e-4 mm
    np.testing.assert_allclose(data["solutions"][0], metres((0, 0, 495)), rtol=0, atol=1e-7)


def test_fk_all_with_no_assembly_mode_is_an_error():
    # angles that place no platform: forward_kinematics_all finds no assembly mode for them
    code, out, err = run("fk", -90, 180, 0, "--all", *KIN)
    assert_user_error(code, out, err, "no assembly mode found")


def test_fk_guess_and_all_are_mutually_exclusive():
    assert_user_error(*run("fk", 90, 90, 90, "--all", "--guess", 0, 0, 400), "not allowed with")


def test_fk_default_guess_and_human_output():
    code, out, err = run("fk", 90, 90, 90, *KIN)
    assert code == 0 and "singular pose" in err  # (0, 0, 495): every leg stretched
    assert "x (m)" in out and "Newton from" in out and ") m" in out
    row = next(line.split() for line in out.splitlines() if line.startswith("1 "))
    np.testing.assert_allclose([float(v) for v in row[1:4]], metres((0, 0, 495)), atol=1e-4)


# --- demo -----------------------------------------------------------------------------------------

FIGURES = sorted([f"fig3-{n}_{q}_leg{k}.png" for q, ns in (("torque", (4, 5, 6)), ("power", (7, 8, 9)))
                  for k, n in zip((1, 2, 3), ns)] + ["fig3-11_energy.png", "region_design_slices.png"]
                 + [f"pick_and_place_{goal}_plan_{kind}.png" for goal in ("energy", "time")
                    for kind in ("path", "profiles")]
                 + [f"pareto_{kind}.png" for kind in ("front", "designs", "hypervolume")]
                 + ["calibration_residuals.png", "calibration_parameters.png"])


@pytest.fixture(scope="module")
def demo(tmp_path_factory, once):
    """One run of `rrrt demo --plot DIR --json` per test run (the demo is the slowest command): its
    JSON document, stderr, the figure directory and the report's text as `rrrt demo` prints it."""
    from rrrt_runtime.present.report import Report, Section, render_text

    def produce():
        target = tmp_path_factory.mktemp("demo") / "figures"
        data, err = run_json("demo", "--plot", target)
        report = Report([(s["name"], Section(s["title"], s["text"], s["data"])) for s in data["sections"]], [])
        return types.SimpleNamespace(data=data, err=err, figures=target, text=render_text(report))

    return once("demo", produce)


def _row(text, first, leg):
    """The IK-table row for pose label `first` (or '' for a continuation row) and leg number."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(first))
    for line in lines[start:]:
        cells = line.split()
        if line.startswith(first) and cells[len(first.split())] == str(leg):
            return line
        if not line.startswith(first) and cells and cells[0] == str(leg):
            return line
    raise AssertionError(f"no row for {first} leg {leg}")


def test_demo_warns_of_nothing(demo):
    """The demo runs on its own presets and defaults: any warning (its own, or a library's such as
    matplotlib's) is a defect of the demo."""
    assert "warning" not in demo.err.lower(), demo.err


def test_demo_prints_the_errata_beside_the_thesis_values(demo):
    out = demo.text
    assert "Traceback" not in demo.err
    assert "Kinematics (thesis chapter 2)\n=============================" in out
    row = _row(out, "(60, 60, 300)", 1)
    assert "-12.21" in row and "169.59" in row and "9.9259" in row
    assert "erratum, values 1 and 2: not what the thesis's own model gives" in row
    row = _row(out, "(-60, 80, 350)", 2)
    assert "134.41" in row and "132.4113" in row and "erratum, value 2: a misprint" in row
    for first, leg in [("(60, 60, 300)", 2), ("(60, 60, 300)", 3), ("(-60, 80, 350)", 1)]:
        assert "agrees" in _row(out, first, leg)


def test_demo_reports_the_fk_examples_and_jacobians(demo):
    out = demo.text
    assert "nearest the thesis's result" in out
    assert "another assembly mode" in out  # Newton from the thesis's start (60, 60, 300)
    assert "Table 2-6" in out and "cond(J)" in out
    assert "singular" in out


def test_demo_json_is_strict_and_flags_the_errata(demo):
    data = demo.data
    kin = next(s for s in data["sections"] if s["name"] == "kinematics")["data"]
    wrong = {(tuple(r["p"]), r["leg"]) for r in kin["ik"] if not r["agrees"]}
    assert wrong == {((60.0, 60.0, 300.0), 1), ((-60.0, 80.0, 350.0), 2)}
    nearest = kin["fk"][1]["nearest"]
    assert 0 < nearest["distance"] < 1.0  # close to, not on, the thesis's point
    jac = {tuple(j["p"]): j for j in kin["jacobian"]}
    assert jac[(0.0, 0.0, 495.0)]["singular"] is True  # cond huge or infinite: round-off of the stretch in m
    assert jac[(60.0, 60.0, 300.0)]["cond"] > 1


def test_demo_writes_the_thesis_figures_as_png(demo):
    assert sorted(p.name for p in demo.figures.iterdir()) == FIGURES
    assert sorted(demo.data["figures"]) == sorted(str(demo.figures / name) for name in FIGURES)
    for p in demo.figures.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_plans_are_the_motions_they_report(demo):
    """The planning section's numbers against the runtime's inverse dynamics of its own trajectories,
    Simpson's rule written here again, and the cycloidal moves' peak torque at the durations it names."""
    import rrrt_runtime as rrrt
    from rrrt_runtime.design.plan import PlanProblem, reference

    data = next(s for s in demo.data["sections"] if s["name"] == "planning")["data"]
    robot = rrrt.preset(data["robot"])
    problem = PlanProblem(robot, np.array(data["waypoints"]), data["duration"], intervals=data["intervals"], rest=True)

    def replay(entry):
        tr = entry["trajectory"]
        trajectory = rrrt.Trajectory("plan", *(np.array(tr[k]) for k in ("t", "p", "pd", "pdd")))
        res = rrrt.inverse_dynamics(robot, trajectory)
        simpson = np.ones(len(trajectory.t))
        simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
        h = trajectory.t[2] - trajectory.t[0]
        energy = h / 6 * simpson @ np.maximum(res.power, 0).sum(axis=1)
        np.testing.assert_allclose(trajectory.t[-1], entry["duration"], rtol=1e-12)
        assert np.abs(trajectory.pd[[0, -1]]).max() <= 1e-9  # --rest
        return energy, np.abs(res.tau).max()

    assert data["metric"] == "positive"
    least, _ = replay(data["least_energy"])
    np.testing.assert_allclose(least, data["least_energy"]["quadrature_energy"], rtol=1e-9)
    energy = data["least_energy"]["energy"]  # the motion's, between the knots too
    assert abs(energy - least) <= 0.05 * energy and data["least_energy"]["energy_error"] <= 1e-3 * energy
    assert energy < data["cycloidal_energy"] and data["saving"] == pytest.approx(1 - energy / data["cycloidal_energy"])
    fast = data["time_optimal"]
    _, peak = replay(fast)
    bound = fast["max_torque"]
    assert fast["active_bounds"] == ["torque bound"] and peak == pytest.approx(bound, rel=1e-6)
    # between the knots the motion peaks higher than at them, and says by how much
    assert fast["peak_torque"] >= peak and fast["peak_torque"] == pytest.approx(bound * (1 + fast["bound_excess"]["torque"]))

    def cycloidal_peak(duration):
        return np.abs(rrrt.inverse_dynamics(robot, reference(problem, np.linspace(0, duration, 1001))).tau).max()

    # the bound binds the cycloidal moves between the 1-s cycle and the plan: meaningful, and the plan is faster
    assert cycloidal_peak(data["duration"]) == pytest.approx(fast["cycloidal_peak_torque_at_duration"], rel=1e-9)
    assert cycloidal_peak(data["duration"]) < bound < cycloidal_peak(fast["duration"])
    assert cycloidal_peak(fast["cycloidal_duration"]) == pytest.approx(bound, rel=1e-9)
    assert fast["duration"] < fast["cycloidal_duration"] < data["duration"]


def test_demo_without_plot_writes_no_figure():
    from rrrt_runtime.present.report import build_report

    assert build_report(only=("kinematics",)).figures == []


def test_demo_plot_must_be_a_directory(tmp_path):
    path = tmp_path / "a-file"
    path.write_text("mine\n")
    assert_user_error(*run("demo", "--plot", path), "not a directory")
    assert path.read_text() == "mine\n"


# --- the command registry, help, the console script -----------------------------------------------

def test_command_modules_add_their_own_subcommands(monkeypatch):
    def add_parser(subparsers):
        p = subparsers.add_parser("hello")
        common.add_common_options(p, robot=True)
        p.set_defaults(handler=lambda args: common.Result({"robot": common.robot_from_args(args).name}, "hi"))

    monkeypatch.setitem(sys.modules, "rrrt_runtime.cli.hello", types.SimpleNamespace(add_parser=add_parser))
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "hello"))
    data, _ = run_json("hello")
    assert data == {"robot": "thesis-dynamics"}


@pytest.mark.parametrize("argv", [("--help",), ("ik", "--help"), ("fk", "--help"), ("demo", "--help")])
def test_help_exits_zero(argv):
    code, out, _ = run(*argv)
    assert code == 0 and "usage: rrrt" in out


def test_no_command_is_a_usage_error():
    code, out, err = run()
    assert code == 2 and out == "" and "rrrt: error:" in err


def test_console_script():
    script = Path(sys.executable).with_name("rrrt")
    assert script.exists(), f"{script} missing: run `make venv` (pip install -e .)"
    done = subprocess.run([script, "ik", "0.06", "0.06", "0.3", *KIN, "--json"], capture_output=True, text=True,
                          timeout=60, cwd="/")
    assert done.returncode == 0, done.stderr
    assert strict_json(done.stdout) == run_json("ik", 0.06, 0.06, 0.3, *KIN)[0]
    done = subprocess.run([script, "ik", "0", "0", "9"], capture_output=True, text=True, timeout=60, cwd="/")
    assert_user_error(done.returncode, done.stdout, done.stderr, "leg 1 cannot reach")


def test_console_script_runs_the_exit_functions_and_flushes_before_it_ends(tmp_path):
    """The console script ends the process without the interpreter's teardown: what atexit would do
    (here: remove the private cache an unusable RRRT_CACHE_DIR falls back to) and the flush of a
    large stdout still happen."""
    script = Path(sys.executable).with_name("rrrt")
    env = {**os.environ, "RRRT_CACHE_DIR": "", "TMPDIR": str(tmp_path)}
    done = subprocess.run([script, "dynamics", "--samples", "3000", "--json", "--brief"], capture_output=True,
                          text=True, timeout=300, cwd="/", env=env)
    assert done.returncode == 0, done.stderr
    assert len(strict_json(done.stdout)["t"]) == 3000 and "private temporary cache" in done.stderr
    assert not list(tmp_path.glob("rrrt-cache-*"))


@pytest.mark.parametrize("argv, usage", [(("ik", 1, 2, 3, 4), "usage: rrrt ik "),
                                         (("optimize", "--lower", 0.5, 0.6), "usage: rrrt optimize ")])
def test_an_extra_argument_points_to_the_commands_help(argv, usage):
    code, out, err = run(*argv)
    assert_user_error(code, out, err, "unrecognized arguments: ", f"(see 'rrrt {argv[0]} --help')", usage)


def test_every_preset_is_labelled_in_metres():
    from rrrt_runtime.model.robot import PRESETS

    for name in PRESETS:
        data, _ = run_json("workspace", "--preset", name, "--resolution", 12)
        assert data["unit"] == "m"


@pytest.mark.parametrize("argv", [("ik", "--robot", "", 1, 2, 3), ("dynamics", "--csv", "")])
def test_an_empty_file_name_is_refused_not_read_as_the_working_directory(argv):
    assert_user_error(*run(*argv), "expected a file or directory name, got an empty one")
