"""Catalogue drives (model.catalogue, design.catalogue), the cost objective, and the natural-frequency
objective and constraint (design.frequency): each against what shares none of its code (the file
read by tomllib, spec §9's motor law in NumPy, analysis.vibration, finite differences)."""
import re
import tomllib
from dataclasses import replace
from importlib import resources

import casadi as ca
import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json

from rrrt_runtime import InputError, circle, inverse_dynamics, load_robot, lowest_frequency, preset
from rrrt_runtime.design.catalogue import catalogue_problem, catalogue_robot
from rrrt_runtime.design.objectives import CatalogueDrive, MinFrequency, Ratings
from rrrt_runtime.design.optimize import Design, DesignProblem, evaluate
from rrrt_runtime.model.catalogue import example_catalogue, load_catalogue

RAW = tomllib.loads(resources.files("rrrt_runtime").joinpath("presets", "catalogue-example.toml").read_text())
#: Few samples: enough to check the pieces, cheap to evaluate.
SAMPLES = 11


@pytest.fixture(scope="session")
def rigid_robot(thesis_dynamics):
    """thesis-dynamics with rigid links (no [sections]): the frequencies' exact-derivative case."""
    return replace(thesis_dynamics, sections=None, material=None)


def test_example_catalogue_drive_is_its_entries():
    c = example_catalogue()
    for i, m in enumerate(RAW["motor"]):
        for j, g in enumerate(RAW["gearbox"]):
            d = c.drive(i, j)
            assert (d.gear_ratio, d.gear_efficiency, d.torque_constant, d.resistance) == (
                g["gear_ratio"], g["gear_efficiency"], m["torque_constant"], m["resistance"])
            assert (d.rated_torque, d.peak_torque, d.max_speed) == (m["rated_torque"], m["peak_torque"], m["max_speed"])
            assert d.rotor_inertia == pytest.approx(m["rotor_inertia"] + g["inertia"], rel=1e-15)
            assert c.cost(m["name"], g["name"]) == pytest.approx(3 * (m["price"] + g["price"]), rel=1e-15)
            assert c.mass(i, j) == pytest.approx(3 * (m["mass"] + g["mass"]), rel=1e-15)


def test_every_example_entry_says_it_is_illustrative():
    names = [e["name"] for e in RAW["motor"] + RAW["gearbox"]]
    assert names and all(n.startswith("illustrative-") for n in names)


def _write(tmp_path, motor_changes=None, gearbox_changes=None, twice=False):
    """The example catalogue's first motor and gearbox as a file, with changes (None: remove the key)."""
    def entry(table, changes):
        e = dict(table)
        for key, value in (changes or {}).items():
            if value is None:
                del e[key]
            else:
                e[key] = value
        return "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in e.items())

    motors = [entry(RAW["motor"][0], motor_changes)] * (2 if twice else 1)
    text = "".join(f"[[motor]]\n{m}" for m in motors) + f"[[gearbox]]\n{entry(RAW['gearbox'][0], gearbox_changes)}"
    path = tmp_path / "parts.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("motor, gearbox, twice, fragments", [
    ({"peak_torque": None}, None, False, ["[[motor]] entry 1", "missing key(s) peak_torque"]),
    ({"rated_torque": 0.0}, None, False, ["[[motor]] entry 1", "rated_torque must be > 0"]),
    (None, {"max_torque": -5.0}, False, ["[[gearbox]] entry 1", "max_torque must be > 0"]),
    (None, {"gear_efficiency": 1.5}, False, ["gear_efficiency must be in (0, 1]"]),
    ({"mass": "heavy"}, None, False, ["mass must be a number", "'heavy'"]),
    ({"torque": 1.0}, None, False, ["unknown key(s) torque"]),
    ({"name": ""}, None, False, ["'name' must be a non-empty string"]),
    (None, None, True, ["two [[motor]] entries are named"]),
    ({"peak_torque": 0.1}, None, False, ["peak_torque", "must be at least rated_torque"]),
])
def test_bad_catalogues_are_refused_naming_file_entry_and_key(tmp_path, motor, gearbox, twice, fragments):
    path = _write(tmp_path, motor, gearbox, twice)
    with pytest.raises(InputError) as info:
        load_catalogue(path)
    for fragment in [str(path), *fragments]:
        assert fragment in str(info.value)


def test_a_file_loads_as_the_shipped_example(tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(resources.files("rrrt_runtime").joinpath("presets", "catalogue-example.toml").read_text())
    c = load_catalogue(path)
    assert (c.motors, c.gearboxes, c.currency) == (example_catalogue().motors, example_catalogue().gearboxes, "EUR")


def test_indices_out_of_range_are_refused(thesis_dynamics):
    with pytest.raises(InputError, match="motor index"):
        catalogue_robot(thesis_dynamics, example_catalogue(), 9, 0)
    with pytest.raises(InputError, match="no gearbox named"):
        example_catalogue().drive(0, "nonesuch")


def _spec_motor_torque(tau, qd1, qdd1, drive):
    """Spec §9 in NumPy: τ_m = τ/(n η) + J_m n θ̈1 when the drive powers the joint, else τ η / n + J_m n θ̈1."""
    n, eta = drive.gear_ratio, drive.gear_efficiency
    load = np.where(tau * qd1 >= 0, tau / (n * eta), tau * eta / n)
    return load + drive.rotor_inertia * n * qdd1


@pytest.mark.parametrize("motor, gearbox", [(0, 1), (2, 1), (3, 3)])
def test_ratings_of_a_catalogue_drive_are_spec_9s(thesis_dynamics, motor, gearbox):
    c = example_catalogue()
    trajectory = circle(samples=SAMPLES)
    problem = catalogue_problem(DesignProblem(thesis_dynamics, trajectory), c, motor, gearbox)
    d = Design(problem, np.array([thesis_dynamics.geometry.L3[0]]))
    drive = c.drive(motor, gearbox)
    res = inverse_dynamics(catalogue_robot(thesis_dynamics, c, motor, gearbox), trajectory)
    tau_m = _spec_motor_torque(res.tau, res.qd[:, :, 0], res.qdd[:, :, 0], drive)
    speed = drive.gear_ratio * res.qd[:, :, 0]
    w = np.diff(trajectory.t)
    weights = np.r_[w, 0] / 2 + np.r_[0, w] / 2  # the trapezoidal rule
    rms2 = (tau_m ** 2).T @ weights / weights.sum()
    blocks = {b.label: np.asarray(b.g) for b in Ratings().blocks(d)}
    np.testing.assert_allclose(blocks["motor peak-torque rating"], (tau_m ** 2 - drive.peak_torque ** 2).T, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(blocks["motor speed rating"], (speed ** 2 - drive.max_speed ** 2).T, rtol=1e-9)
    np.testing.assert_allclose(blocks["motor RMS-torque rating"].ravel(), rms2 - drive.rated_torque ** 2, rtol=1e-9, atol=1e-12)
    piece = next(p for p in problem.constraints if isinstance(p, CatalogueDrive))
    gear = {b.label: np.asarray(b.g) for b in piece.blocks(d)}["gearbox output-torque rating"]
    np.testing.assert_allclose(gear, (res.tau ** 2 - c.gearboxes[gearbox].max_torque ** 2).T, rtol=1e-9)
    feasible = (np.abs(tau_m).max() <= drive.peak_torque and np.abs(speed).max() <= drive.max_speed
                and rms2.max() <= drive.rated_torque ** 2 and np.abs(res.tau).max() <= c.gearboxes[gearbox].max_torque)
    assert evaluate(problem, d.x).feasible == feasible


def test_cost_is_the_catalogue_price_and_needs_a_catalogue(thesis_dynamics):
    c = example_catalogue()
    with pytest.raises(InputError, match="catalogue_problem"):
        DesignProblem(thesis_dynamics, circle(samples=SAMPLES), metric="cost")
    problem = catalogue_problem(DesignProblem(thesis_dynamics, circle(samples=SAMPLES)), c, 3, 2)
    problem = replace(problem, metric="cost")
    assert evaluate(problem, [0.8]).energy == 3 * (RAW["motor"][3]["price"] + RAW["gearbox"][2]["price"])


def test_a_catalogue_gearbox_fixes_the_gear_ratio():
    servo = preset("thesis-dynamics-servo")
    problem = DesignProblem(servo, circle(samples=SAMPLES), parameters=("gear_ratio",), lower=(5.0,), upper=(50.0,))
    with pytest.raises(InputError, match="drop the design parameter gear_ratio"):
        catalogue_problem(problem, example_catalogue(), 0, 0)


# --- natural frequencies ---------------------------------------------------------------------------

def _gradient(problem, x0):
    x = ca.MX.sym("x", len(x0))
    obj = problem.objective.exact(Design(problem, x))
    value, gradient = ca.Function("f", [x], [obj, ca.gradient(obj, x)])(x0)
    return float(value), np.asarray(gradient).ravel()


@pytest.mark.parametrize("rigid", [True, False])
def test_frequency_objective_is_lowest_frequency_and_its_gradient_a_difference(thesis_dynamics, rigid_robot, rigid):
    robot = rigid_robot if rigid else thesis_dynamics
    problem = DesignProblem(robot, circle(samples=SAMPLES), parameters=("L1", "L3"), lower=(0.3, 0.5),
                            upper=(0.6, 1.5), metric="frequency")
    x0 = np.array([0.42, 0.85])
    points = problem.samples[0]
    value, gradient = _gradient(problem, x0)
    assert value == pytest.approx(-lowest_frequency(problem.robot_at(x0), points), rel=1e-12)
    assert evaluate(problem, x0).energy == pytest.approx(value, rel=1e-12)
    h = 1e-5  # another step than design.frequency's, on the public function
    fd = [(lowest_frequency(problem.robot_at(x0 - h * e), points) - lowest_frequency(problem.robot_at(x0 + h * e), points))
          / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(gradient, fd, rtol=1e-5, atol=1e-6)


def test_min_frequency_blocks_are_each_samples_lowest_frequency(thesis_dynamics):
    trajectory = circle(samples=SAMPLES)
    problem = DesignProblem(thesis_dynamics, trajectory, constraints=MinFrequency(7.5))
    d = Design(problem, np.array([0.8]))
    block, = next(p for p in problem.constraints if isinstance(p, MinFrequency)).blocks(d)
    each = [lowest_frequency(thesis_dynamics, [p]) for p in trajectory.p]
    np.testing.assert_allclose(block.g.ravel(), 7.5 - np.array(each), rtol=1e-12)
    assert evaluate(problem, [0.8]).feasible == (min(each) >= 7.5)


def test_frequency_needs_a_stiffness():
    no_stiffness = replace(preset("thesis-dynamics"), actuated_stiffness=None)
    with pytest.raises(InputError, match=r"\[stiffness\]"):
        DesignProblem(no_stiffness, circle(samples=SAMPLES), constraints=MinFrequency(5.0))
    with pytest.raises(InputError, match="must be > 0 Hz"):
        MinFrequency(0.0)


@pytest.fixture(scope="session")
def rigid_file(tmp_path_factory):
    """thesis-dynamics's robot file without [sections] and [material]: rigid links."""
    text = resources.files("rrrt_runtime").joinpath("presets", "thesis-dynamics.toml").read_text()
    text = re.sub(r"\n\[(sections|material)\][^\[]*", "\n", text)
    path = tmp_path_factory.mktemp("rigid") / "rigid.toml"
    path.write_text(text)
    return path


def test_optimize_min_frequency_lifts_the_optimum_above_the_bound(rigid_file):
    common = ["optimize", "--robot", rigid_file, "--samples", SAMPLES, "--grid-step", 0.1, "--max-starts", 1]
    free, _ = run_json(*common, "--min-frequency", 1.0)
    assert free["lowest_frequency"] < 13.0  # the unconstrained optimum lies below the bound asked next
    bounded, _ = run_json(*common, "--min-frequency", 13.0)
    rigid = load_robot(rigid_file)
    x = bounded["optimum"]
    least = lowest_frequency(rigid.with_geometry(L3=(x, x, x)), circle(samples=SAMPLES))
    assert least >= 13.0 * (1 - 1e-6) and bounded["lowest_frequency"] == pytest.approx(least, rel=1e-9)
    assert bounded["energy"] >= free["energy"]


def test_optimize_min_frequency_refuses_bad_input():
    assert_user_error(*run("optimize", "--samples", SAMPLES, "--min-frequency", -3), "minimum natural frequency")
