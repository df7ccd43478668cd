"""One set of units and one default robot (issue 21, items 3 and 4): every command defaults to the
same SI robot, every number printed and every CSV column names its unit, no table prints -0, every
CSV the CLI writes is read back wherever a CSV of its kind is read, and the analyses that need a
robot's sections, material and stiffness run on the default robot."""
import re

import numpy as np
import pytest

from rrrt_runtime import cli
from rrrt_runtime.cli.common import robot_from_args
from rrrt_runtime.core import defaults
from rrrt_runtime.core.csvfile import split_label
from rrrt_runtime.model.robot import DEFAULT_PRESET, PRESETS, preset
from rrrt_runtime.present.text import fmt, fmt_g, fmt_input
from test_cli import assert_user_error, run, run_json

#: Arguments each command needs besides its robot (none for most).
REQUIRED = {"ik": ["0", "0", "1"], "fk": ["45", "45", "45"], "plan": ["--waypoint", "0", "0", "1", "--waypoint",
                                                                       "0.1", "0", "1", "--duration", "1"],
            "export": ["--format", "urdf", "--output", "robot.urdf"],
            "pareto": ["--objective", "energy", "--objective", "size"], "calibrate": ["--plan", "10"],
            "identify": ["--measurements", "m.csv"]}
#: A negative zero as a number on its own: '-0', '-0.0', '-0.000' (not '-0.5' or '-0e-3').
NEGATIVE_ZERO = re.compile(r"(?<![\w.])-0(\.0*)?(?![\w.])")


def test_every_command_with_a_robot_defaults_to_the_same_one():
    with_robot = []
    for name in cli.COMMANDS:
        parser = cli.build_parser([name])
        args = parser.parse_args([name, *REQUIRED.get(name, [])])
        if any(a.dest == "preset" for a in parser.commands[name]._actions):
            with_robot.append(name)
            assert robot_from_args(args).name == DEFAULT_PRESET, name
    assert len(with_robot) == len(cli.COMMANDS) - 2  # all but demo and cache take a robot
    assert DEFAULT_PRESET == "thesis-dynamics"


@pytest.mark.parametrize("name", PRESETS)
def test_every_shipped_robot_is_si(name):
    """Lengths in m: a robot of about a metre (the thesis's 0.495 m and 2.2 m), gravity in m/s^2."""
    robot = preset(name)
    assert 0.1 < robot.geometry.scale < 10 and robot.gravity == (0.0, 0.0, -9.81)


def test_the_kinematics_preset_is_table_2_2_in_metres():
    g = preset("thesis-kinematics").geometry
    assert (g.L1, g.L2, g.L3, g.R, g.r) == ((0.185,) * 3, (0.185,) * 3, (0.125,) * 3, (0.087,) * 3, (0.087,) * 3)


def test_sections_leave_the_thesis_dynamics_as_it_is():
    """The default robot's sections and material (no density) change none of its masses or inertias:
    they are Table 3-1's slender rods, m L^2 / 12 about the centre."""
    robot = preset("thesis-dynamics")
    assert robot.sections is not None and robot.material.yield_strength and robot.actuated_stiffness
    assert robot.material.density is None and robot.given_inertial is None
    assert robot.inertial.masses == (2.0, 0.5, 2.0) and robot.inertial.platform_mass == 3.0
    assert robot.inertial.com == (None,) * 3 and robot.inertial.inertia == (None,) * 3


@pytest.mark.parametrize("value, text", [(-0.0, "0.0000"), (-4e-7, "0.0000"), (-0.00005, "-0.0001")])
def test_fmt_never_prints_a_negative_zero(value, text):
    assert fmt(value) == text


def test_every_formatter_drops_the_sign_of_zero():
    assert fmt_g(-0.0) == "0" and fmt_g(-1e-300) == "-1e-300"
    assert fmt_input([-0.0, 0.0, -1.5]) == "(0, 0, -1.5)"


@pytest.mark.parametrize("command", ["loads", "stiffness", "accuracy", "size"])
def test_analyses_run_on_the_default_robot_with_no_arguments(command):
    code, out, err = run(command)
    assert code == 0, err
    assert "Traceback" not in err and "warning" not in err
    assert f"robot {DEFAULT_PRESET}" in out
    assert not NEGATIVE_ZERO.search(out), out


def test_size_without_a_drive_is_the_joint_side_duty_of_the_dynamics():
    sizing, _ = run_json("size")
    dyn, _ = run_json("dynamics", "--brief")
    tau = np.array(dyn["tau"])
    assert sizing["direct"] is True and sizing["unchecked_ratings"] == ["rated_torque", "peak_torque", "max_speed"]
    for k, motor in enumerate(sizing["motors"]):
        assert motor["peak_torque"] == pytest.approx(np.abs(tau[:, k]).max(), rel=1e-12)
        assert motor["checks"] == {}
    assert sizing["energy"]["electrical"] == pytest.approx(dyn["energy"]["positive"], rel=1e-12)
    assert sizing["best_gear_ratio"]["min_rms_torque"]["gear_ratio"] is None


def test_accuracy_and_stiffness_default_to_the_thesis_circles_centre():
    acc, _ = run_json("accuracy")
    stiff, _ = run_json("stiffness")
    assert acc["pose"] == stiff["pose"] == list(defaults.POSE) and acc["unit"] == "m"
    K = np.array(stiff["stiffness"])
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() > 0 and stiff["elastic_links"] is True


def test_loads_safety_factor_is_the_yield_over_the_largest_stress():
    data, _ = run_json("loads")
    worst = max(link["max_von_mises"] for link in data["links"])
    assert data["min_safety_factor"] == pytest.approx(data["yield"] / worst, rel=1e-12)
    assert data["min_safety_factor"] > 1


@pytest.mark.parametrize("argv", [("ik", "0", "0", "1"), ("fk", "48.489042", "48.489042", "48.489042"),
                                  ("workspace", "--resolution", "12")])
def test_kinematics_output_labels_lengths_in_metres(argv):
    code, out, err = run(*argv)
    assert code == 0, err
    assert " m" in out and "mm" not in out and not NEGATIVE_ZERO.search(out)


def test_designs_are_printed_with_their_units():
    from rrrt_runtime.cli.optimize import _design
    from rrrt_runtime.design.optimize import DesignProblem
    from rrrt_runtime.model.trajectory import circle

    problem = DesignProblem(preset("thesis-dynamics"), (circle(samples=5),), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5))
    assert _design(problem, [0.4, 0.8]) == "L1 = 0.4 m, L3 = 0.8 m"


# --- defaults that do not trip their own warnings -------------------------------------------------

@pytest.mark.parametrize("trajectory", ["circle", "pick-and-place"])
@pytest.mark.parametrize("command", ["dynamics", "size", "loads", "stiffness"])
def test_default_samplings_raise_no_warning(command, trajectory):
    code, _, err = run(command, "--trajectory", trajectory, "--json")
    assert code == 0 and "warning" not in err, err


@pytest.mark.parametrize("law", ["cycloidal", "quintic"])
def test_the_pick_and_place_default_is_fine_enough_for_its_energies(law):
    """At the old default (201 samples) the cycle's own accuracy warning fires; at the new one it does not."""
    assert "warning" in run("dynamics", "--trajectory", "pick-and-place", "--law", law, "--samples", 201, "--json",
                            "--brief")[2]
    assert "warning" not in run("dynamics", "--trajectory", "pick-and-place", "--law", law, "--json", "--brief")[2]


# --- CSV: units in every header, every file read back ---------------------------------------------

def _header(path):
    return path.read_text(encoding="utf-8").splitlines()[0].split(",")


def _columns(path):
    """{name: column} of a CSV the CLI wrote, every column labelled with a unit."""
    header = [split_label(field) for field in _header(path)]
    assert all(unit for _, unit in header), header
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: rows[:, i] for i, (name, _) in enumerate(header)}, dict(header)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The CSVs of `rrrt dynamics --csv` and `rrrt simulate --csv` on the default circle."""
    folder = tmp_path_factory.mktemp("csv")
    for command in ("dynamics", "simulate"):
        code, _, err = run(command, "--csv", folder / f"{command}.csv")
        assert code == 0, err
    return folder


def test_csv_headers_name_their_units(written):
    _, units = _columns(written / "dynamics.csv")
    assert units["t"] == "s" and units["x"] == "m" and units["vx"] == "m/s" and units["az"] == "m/s^2"
    assert units["tau_leg1"] == "N*m" and units["power_leg2"] == "W" and units["q_leg1_joint2"] == "rad"
    assert units["wrench_leg1_fx"] == "N" and units["wrench_leg1_nz"] == "N*m" and units["closure_actuation"] == "1"
    _, units = _columns(written / "simulate.csv")
    assert units["tau_leg3"] == "N*m" and units["error"] == "m" and units["theta1_leg1"] == "rad"


@pytest.mark.parametrize("source", ["dynamics", "simulate"])
def test_torques_written_by_the_cli_drive_simulate(written, source):
    """simulate --torques replays the torques of the file: they are the ones it reports applying."""
    columns, _ = _columns(written / f"{source}.csv")
    data, err = run_json("simulate", "--torques", written / f"{source}.csv")
    for k in range(3):
        np.testing.assert_allclose(np.array(data["tau"])[:, k], columns[f"tau_leg{k + 1}"], rtol=1e-12, atol=1e-12)


def test_a_dynamics_csv_is_a_trajectory_file(written):
    """Its samples are the trajectory's: rrrt dynamics on the file gives the same torques."""
    columns, _ = _columns(written / "dynamics.csv")
    data, _ = run_json("dynamics", "--trajectory-file", written / "dynamics.csv", "--brief")
    np.testing.assert_array_equal(data["t"], columns["t"])
    for k in range(3):
        np.testing.assert_allclose(np.array(data["tau"])[:, k], columns[f"tau_leg{k + 1}"], rtol=1e-13, atol=1e-12)


def test_a_simulate_csv_is_not_a_trajectory_file(written):
    """It has no accelerations: refused, naming the missing column."""
    assert_user_error(*run("dynamics", "--trajectory-file", written / "simulate.csv"), "column 'ax' is missing")


def test_a_plan_csv_is_a_trajectory_file(tmp_path):
    path = tmp_path / "plan.csv"
    plan, err = run_json("plan", "--waypoint", 0, 0, 1, "--waypoint", 0.1, 0, 1, "--duration", 1, "--intervals", 6,
                         "--csv", path)
    assert _header(path)[:2] == ["t [s]", "x [m]"]
    data, _ = run_json("dynamics", "--trajectory-file", path, "--brief")
    columns = _columns(path)[0]
    np.testing.assert_array_equal(data["t"], columns["t"])
    # the file holds the motion at PLAN_DENSE_SAMPLES per interval: every (PLAN_DENSE_SAMPLES/2)-th
    # sample is a knot or a midpoint of the plan's own (its JSON trajectory)
    step = defaults.PLAN_DENSE_SAMPLES // 2
    np.testing.assert_allclose(columns["t"][::step], plan["trajectory"]["t"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(columns["az"][::step], np.array(plan["trajectory"]["pdd"])[:, 2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(columns["x"][::step], np.array(plan["trajectory"]["p"])[:, 0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("source, column, wrong", [
    ("dynamics", "x [m]", "x [mm]"), ("dynamics", "t [s]", "t [ms]"), ("simulate", "tau_leg2 [N*m]", "tau_leg2 [N*mm]"),
])
def test_a_column_in_the_wrong_unit_is_refused(written, tmp_path, source, column, wrong):
    path = tmp_path / "wrong.csv"
    text = (written / f"{source}.csv").read_text(encoding="utf-8")
    path.write_text(text.replace(column, wrong, 1), encoding="utf-8")
    name = column.split()[0]
    expected = column.split()[1]
    reader = ("simulate", "--torques", path) if name.startswith("tau") else ("dynamics", "--trajectory-file", path)
    assert_user_error(*run(*reader), f"column '{name}': the unit is {wrong.split()[1]}; expected {expected}")


def test_unlabelled_columns_are_read_in_the_expected_units(tmp_path):
    """Files written by hand without units (the format before the labels) still read, as SI."""
    labelled = tmp_path / "labelled.csv"
    assert run("plan", "--waypoint", 0, 0, 1, "--waypoint", 0.1, 0, 1, "--duration", 1, "--intervals", 4,
               "--csv", labelled)[0] == 0
    lines = labelled.read_text(encoding="utf-8").splitlines()
    bare = tmp_path / "bare.csv"
    bare.write_text("\n".join([",".join(split_label(f)[0] for f in lines[0].split(","))] + lines[1:]) + "\n")
    assert run_json("dynamics", "--trajectory-file", bare, "--brief")[0]["tau"] == \
        run_json("dynamics", "--trajectory-file", labelled, "--brief")[0]["tau"]
