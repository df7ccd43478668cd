"""Every script in examples/ runs, from a temporary working directory, and prints what it promises."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import rrrt_runtime as rrrt

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def number(label, text):
    """The first number printed after `label`."""
    match = re.search(re.escape(label) + r"\s*([-+0-9.e]+)", text)
    assert match, f"{label!r} not in the output:\n{text}"
    return float(match.group(1))


def kinematics(out):
    assert number("IK/FK round trip error:", out) < 1e-9


def dynamics(out):
    assert number("energy positive:", out) > 0 and abs(number("energy net:", out)) < 1e-3  # a closed cycle


def design(out):
    assert 0.5 <= number("optimal L3:", out) <= 1.5 and number("saved", out) >= 0


def workspace(out):
    assert number("volume:", out) > 0 and "reachable False" in out  # the point 3 m up is out of reach


def drives_and_sizing(out):
    assert "ratings hold:" in out and number("friction heat:", out) > 0


def structure_and_accuracy(out):
    assert number("least safety factor", out) > 1 and "Monte Carlo" in out


def simulation_and_exports(out):
    start, end = map(float, re.search(r"error ([\d.]+) mm at t = 0 s, ([\d.]+) mm", out).groups())
    assert end < start  # computed torque pulls the platform onto the circle
    assert all(f"{fmt}: wrote" in out for fmt in ("c", "mjcf", "urdf"))


def planning(out):
    assert number("planned positive energy", out) <= number("same waypoints:", out)


def pareto(out):
    front = [tuple(map(float, m)) for m in re.findall(r"m: positive energy ([-+0-9.e]+) J, GCI ([-+0-9.e]+)", out)]
    energies, gcis = zip(*front)
    assert len(front) >= 3 and "figures: pareto_front.png" in out
    # A front: ordered by energy, the dexterity rises with it; each objective alone does at least as well.
    assert list(energies) == sorted(energies) and list(gcis) == sorted(gcis)
    least = float(re.search(r"positive alone: .* positive energy ([-+0-9.e]+) J", out).group(1))
    most = float(re.search(r"gci alone: .* GCI ([-+0-9.e]+)", out).group(1))
    assert least <= min(energies) and most >= max(gcis)


def calibration(out):
    assert number("after", out) < number("before", out) / 100 and "R_1 + r_1, R_2 + r_2, R_3 + r_3" in out
    assert number("calibrated robot's FK against the model:", out) < 1e-12 and number("rank", out) == 18
    assert "figures: calibration_residuals.png, calibration_parameters.png" in out


def casadi_functions(out):
    assert "static sweet spot: p =" in out and "inverse_dynamics" in out


def identification(out):
    assert number("Y pi vs inverse_dynamics:", out) < 1e-12  # two derivations of the same torques
    assert "base parameters: 41 of 95" in out and number("fitted base parameters vs base.values(pi):", out) < 1e-9


def identify(out):
    assert abs(number("chi2/dof", out) - 1) < 0.2
    assert number("least pseudo-inertia eigenvalue of the physical fit:", out) > 0
    noise = number("(the filtered noise's", out)  # the held-out residuals: about the noise's, friction's bias aside
    assert number("held-out torque residual RMS (WLS):", out) < 2 * noise
    assert number("held-out torque residual RMS (physical):", out) < 2 * noise



def excitation(out):
    reached, start = number("condition number:", out), number("its random feasible start:", out)
    assert reached < start and number("condition number", out.split("NumPy's SVD")[1]) == reached
    assert number("peak motor torque", out) <= number("rating", out)



CHECKS = [kinematics, dynamics, design, workspace, drives_and_sizing, structure_and_accuracy,
          simulation_and_exports, planning, pareto, calibration, casadi_functions, identification, identify,
          excitation]


def test_every_example_is_checked():
    assert sorted(p.stem for p in EXAMPLES.glob("*.py")) == sorted(check.__name__ for check in CHECKS)


@pytest.mark.parametrize("check", CHECKS, ids=lambda check: check.__name__)
def test_example(check, tmp_path):
    script = EXAMPLES / f"{check.__name__}.py"
    run = subprocess.run([sys.executable, str(script), str(tmp_path)], cwd=tmp_path, capture_output=True, text=True,
                         env=os.environ | {"MPLBACKEND": "Agg"}, timeout=300)
    assert run.returncode == 0, run.stderr
    check(run.stdout)


def test_the_documentations_robot_file_has_what_its_commands_need():
    """docs/links.toml, which the structure and design pages run `rrrt stiffness`, `loads` and `optimize` on."""
    robot = rrrt.load_robot(EXAMPLES.parent / "docs" / "links.toml")
    assert robot.sections is not None and robot.material.yield_strength > 0 and robot.actuated_stiffness > 0
    assert robot.inertial.masses[0] > 0  # from the section and the density
