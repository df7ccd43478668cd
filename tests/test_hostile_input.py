"""Input a careless or hostile user gives: each gets a clear error, never a traceback or a wrong answer."""
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_user_error, run

from rrrt_runtime import InputError, UnreachableError, preset
from rrrt_runtime.design.optimize import DesignProblem, Margins, evaluate
from rrrt_runtime.model.dynamics import inverse_dynamics
from rrrt_runtime.model.trajectory import Trajectory, circle, pick_and_place

PRESETS = Path(__file__).resolve().parents[1] / "rrrt_runtime" / "presets"

VALID = "[geometry]\nL1 = 0.4\nL2 = 0.1\nL3 = 0.8\nR = 0.4\nr = 0.1\n"


def still(p):
    return Trajectory("still", [0.0, 1.0], [p, p], np.zeros((2, 3)), np.zeros((2, 3)))


def test_parallel_singularity_is_refused_not_computed():
    # The three legs' force directions are coplanar here (found by searching det D = 0).
    with pytest.raises(UnreachableError, match="parallel actuation singularity"):
        inverse_dynamics(preset("thesis-dynamics"), still([-0.53422989, -0.5923891, 0.42069547]))


def test_trajectories_with_the_same_name_all_count():
    robot = preset("thesis-dynamics")
    one = evaluate(DesignProblem(robot, (circle(),)), [0.8])
    both = evaluate(DesignProblem(robot, (circle(), circle())), [0.8])
    assert both.energy == pytest.approx(2 * one.energy) and len(both.per_trajectory) == 2
    mixed = evaluate(DesignProblem(robot, (circle(), pick_and_place())), [0.8])
    assert mixed.energy == pytest.approx(sum(e["positive"] for e in mixed.per_trajectory.values()))


def test_y_margin_must_stay_below_every_L3():
    with pytest.raises(InputError, match="y margin"):
        DesignProblem(preset("thesis-dynamics"), (circle(),), margins=Margins(y=0.6))


def test_branch_signs_are_validated():
    with pytest.raises(InputError, match="branch"):
        inverse_dynamics(preset("thesis-dynamics"), circle(samples=3), branch=[[1, 0, 1], [1, 1, 1]])


def test_demo_does_not_overwrite_figures_without_force(tmp_path):
    mine = tmp_path / "fig3-4_torque_leg1.png"
    mine.write_text("my own file\n")
    assert_user_error(*run("demo", "--plot", tmp_path), "--force")
    assert mine.read_text() == "my own file\n"


def test_dynamics_checks_every_output_before_writing(tmp_path):
    (tmp_path / "fig3-7_power_leg1.png").write_text("mine\n")
    csv = tmp_path / "new.csv"
    assert_user_error(*run("dynamics", "--samples", "5", "--plot", tmp_path, "--csv", csv), "--force")
    assert not csv.exists() and not (tmp_path / "fig3-4_torque_leg1.png").exists()


@pytest.mark.parametrize("text, fragment", [
    (VALID.replace("L1 = 0.4", "L1 = " + "9" * 400), "too large"),
    (VALID.replace("L1 = 0.4", "L1 = 1e300"), "at most"),
    (VALID + "[masses]\nlink1 = 2.0\nlink2 = 0.5\nlink3 = 2.0\nplatform = 1e200\n", "at most"),
])
def test_absurd_magnitudes_in_robot_files(tmp_path, text, fragment):
    path = tmp_path / "robot.toml"
    path.write_text(text)
    assert_user_error(*run("ik", 0, 0, 1, "--robot", path), fragment)


def test_files_that_are_not_regular_files(tmp_path):
    assert_user_error(*run("ik", 0, 0, 1, "--robot", "/dev/zero"), "not a regular file")
    assert_user_error(*run("dynamics", "--trajectory-file", tmp_path), "not a regular file")


@pytest.mark.parametrize("argv", [
    ("ik", 0, 0, 1, "--robot", "FIFO"),
    ("dynamics", "--trajectory-file", "FIFO"),
    ("accuracy", "--pose", 0.2, 0, 1, "--tolerances", "FIFO"),
    ("simulate", "--samples", 11, "--torques", "FIFO"),
    ("identify", "--measurements", "FIFO"),
])
def test_named_pipes_are_refused_without_reading(tmp_path, argv):
    """A read of a FIFO waits for a writer: one that opens it and writes nothing stands by, so that a
    command which reads it gets an empty file (another message) instead of hanging the test."""
    import os
    import threading

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: open(fifo, "w").close(), daemon=True)
    writer.start()
    try:
        assert_user_error(*run(*[fifo if a == "FIFO" else a for a in argv]), f"{fifo} is not a regular file")
    finally:
        reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # releases the writer: held open until it has
        writer.join(5)
        os.close(reader)


@pytest.mark.parametrize("step", ["0", "-0.1", "5", "1e-9"])
def test_grid_steps_outside_reason_are_refused_before_work(step):
    assert_user_error(*run("optimize", "--grid-step", step), "--grid-step")


def test_samples_are_bounded():
    assert_user_error(*run("dynamics", "--samples", "100000000"), "at most")


def test_overflowing_trajectory_is_an_error():
    assert_user_error(*run("dynamics", "--omega", "1e200", "--samples", "3"))


def test_trajectory_options_are_not_silently_ignored():
    assert_user_error(*run("dynamics", "--trajectory", "pick-and-place", "--radius", "0.3"), "--radius")
    assert_user_error(*run("dynamics", "--trajectory", "circle", "--trajectory", "pick-and-place"), "one")


def test_near_singular_trajectory_is_warned_about(tmp_path):
    import math

    z = math.sqrt(1.3**2 - 0.3**2) - 1e-7  # 0.1 µm below the stretched pose of the Table 3-1 robot
    path = tmp_path / "near.csv"
    path.write_text(f"t,x,y,z,vx,vy,vz,ax,ay,az\n0,0,0,{z!r},0,0,0,0,0,0\n1,0,0,{z!r},0,0,0,0,0,0\n")
    code, out, err = run("dynamics", "--trajectory-file", path)
    assert code == 0 and "close to a singular configuration" in err and "sin θ2" in err
    code, _, err = run("dynamics", "--samples", "11")
    assert code == 0 and "singular" not in err


def test_figure_names_that_are_directories_or_links_and_csv_clashes(tmp_path):
    (tmp_path / "fig3-4_torque_leg1.png").mkdir()
    csv = tmp_path / "out.csv"
    assert_user_error(*run("dynamics", "--plot", tmp_path, "--force", "--csv", csv), "is a directory")
    assert not csv.exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "fig3-11_energy.png").symlink_to(tmp_path / "missing")
    assert_user_error(*run("optimize", "--plot", other), "--force")
    assert_user_error(*run("dynamics", "--plot", tmp_path / "new", "--csv", tmp_path / "new" / "fig3-7_power_leg1.png"),
                      "also the name of another output")


@pytest.mark.parametrize("command", ["dynamics", "simulate"])
def test_csv_and_animation_of_the_same_name_are_refused(tmp_path, command):
    same = tmp_path / "same.gif"
    assert_user_error(*run(command, "--samples", "5", "--csv", same, "--animate", same),
                      "--animate", "also the name of another output")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [["dynamics", "--samples", "5"], ["simulate", "--samples", "5"],
                                     ["plan", "--waypoint", "0.2", "0", "1", "--waypoint", "0", "0.2", "1",
                                      "--duration", "1", "--intervals", "1"]])
def test_csv_naming_the_robot_file_is_refused_even_with_force(tmp_path, command):
    robot = tmp_path / "rob.toml"
    shutil.copy(PRESETS / "thesis-dynamics.toml", robot)
    before = robot.read_text()
    assert_user_error(*run(*command, "--robot", robot, "--csv", robot, "--force"), "is a file this command reads")
    assert robot.read_text() == before


def test_identify_output_naming_its_measurements_is_refused_even_with_force(tmp_path):
    measured = tmp_path / "m.csv"
    measured.write_text("t [s],x [m],y [m],z [m],tau_leg1 [N*m],tau_leg2 [N*m],tau_leg3 [N*m]\n0,0,0,1,0,0,0\n")
    before = measured.read_text()
    assert_user_error(*run("identify", "--measurements", measured, "--physical", "--output", measured, "--force"),
                      "is a file this command reads")
    assert measured.read_text() == before


def test_overflowing_energies_are_errors():
    assert_user_error(*run("dynamics", "--omega", "1e100"), "overflows")


def test_optimum_stays_inside_the_bounds():
    from rrrt_runtime.design.optimize import optimize

    problem = DesignProblem(preset("thesis-dynamics"), (circle(samples=21),), ("r",), (0.01,), (0.5,))
    result = optimize(problem)
    assert 0.01 <= result.x[0] <= 0.5
