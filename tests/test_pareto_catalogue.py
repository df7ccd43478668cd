"""rrrt.pareto and rrrt pareto with catalogue drives (two integer variables beside the continuous ones):
the front against a brute-force grid over L3 for every (motor, gearbox) pair through evaluate of
catalogue_problem (another code path), the exact objectives, the ratings, determinism and resuming,
the exported drive, and bad input refused before any work."""
import tomllib
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json
from test_pareto import hypervolume_2d

from rrrt_runtime import InputError, load_robot, preset
from rrrt_runtime.core.progress import Bar, Progress
from rrrt_runtime.design.catalogue import catalogue_problem
from rrrt_runtime.design.optimize import DesignProblem, evaluate
from rrrt_runtime.design.pareto import non_dominated, pareto
from rrrt_runtime.model.catalogue import load_catalogue
from rrrt_runtime.model.trajectory import circle

RAW = tomllib.loads(resources.files("rrrt_runtime").joinpath("presets", "catalogue-example.toml").read_text())
#: 3 motors x 2 gearboxes of the example: on the thesis circle the cheapest pair (the smallest motor on
#: the 30:1 gearbox) meets its ratings nowhere, the others trade price against electrical energy.
MOTORS, GEARBOXES = RAW["motor"][:3], [RAW["gearbox"][1], RAW["gearbox"][3]]
#: L3's range: the electrical energy grows with L3 from the reach limit on, for every pair.
LOWER, UPPER, SAMPLES = 0.6, 0.9, 21
OBJECTIVES = ["electrical", "cost"]
RUN = {"population": 20, "generations": 10, "seed": 1}


def _toml(entries):
    return "".join(f"[[{kind}]]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in e.items())
                   for kind, e in entries)


@pytest.fixture(scope="session")
def parts_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("catalogue") / "parts.toml"
    path.write_text('currency = "EUR"\n' + _toml([("motor", m) for m in MOTORS] + [("gearbox", g) for g in GEARBOXES]))
    return path


@pytest.fixture(scope="session")
def catalogue(parts_file):
    return load_catalogue(parts_file)


@pytest.fixture(scope="session")
def base(thesis_dynamics):
    return DesignProblem(thesis_dynamics, circle(samples=SAMPLES), ("L3",), (LOWER,), (UPPER,))


@pytest.fixture(scope="session")
def front(base, catalogue):
    return pareto(base, OBJECTIVES, catalogue=catalogue, **RUN)


@pytest.fixture(scope="session")
def brute_force(base, catalogue):
    """Per pair (motor, gearbox): the least electrical energy over a grid of L3 through evaluate (None if
    no grid point is feasible) and the pair's price."""
    best = {}
    for m in range(len(MOTORS)):
        for g in range(len(GEARBOXES)):
            problem = replace(catalogue_problem(base, catalogue, m, g), metric="electrical")
            energies = [e.energy for e in (evaluate(problem, [L3]) for L3 in np.linspace(LOWER, UPPER, 61)) if e.feasible]
            best[m, g] = (min(energies) if energies else None, 3 * (MOTORS[m]["price"] + GEARBOXES[g]["price"]))
    return best


def test_the_front_has_the_brute_force_choices_and_at_least_its_hypervolume(front, brute_force):
    feasible = {pair: f for pair, f in brute_force.items() if f[0] is not None}
    F = np.array(list(feasible.values()))
    grid_front = {pair for pair, keep in zip(feasible, non_dominated(F)) if keep}
    assert len(grid_front) >= 3  # a real trade-off between price and energy
    assert {(p.motor, p.gearbox) for p in front.front} == grid_front
    for p in front.front:  # polished onto the reach limit: no worse than the grid's best of its pair
        assert p.objectives[0] <= brute_force[p.motor, p.gearbox][0] * (1 + 1e-9)
    ours = np.array([p.objectives for p in front.front])
    assert hypervolume_2d(ours, front.reference) >= 0.99 * hypervolume_2d(F[non_dominated(F)], front.reference)
    assert front.polished_hypervolume == pytest.approx(hypervolume_2d(ours, front.reference), rel=1e-12)


def test_each_point_is_evaluate_of_its_pairs_problem_and_the_front_is_non_dominated(front, base, catalogue):
    for p in front.front:
        problem = catalogue_problem(base, catalogue, p.motor, p.gearbox)
        for name, value in zip(OBJECTIVES, p.objectives):
            result = evaluate(replace(problem, metric=name), p.x)
            assert result.feasible and result.energy == pytest.approx(value, rel=1e-12)
        assert p.polished and p.kkt
        assert max(p.constraints.values()) <= 1e-6 and "gearbox output-torque rating" in p.constraints
    F = np.array([p.objectives for p in front.front])
    assert np.all(non_dominated(F))


def test_a_pair_that_cannot_meet_its_ratings_is_never_on_the_front(front, brute_force):
    cheapest = min(brute_force, key=lambda pair: brute_force[pair][1])
    assert brute_force[cheapest][0] is None  # infeasible on the whole grid, yet the cheapest
    assert cheapest not in {(p.motor, p.gearbox) for p in front.front}
    assert all(np.all(np.isfinite(f)) for _, f in front.ga_front)


class _InterruptAt(Progress):
    """Raises KeyboardInterrupt (as Ctrl-C does) when the generations' bar reaches `generation`."""

    def __init__(self, generation):
        self.generation = generation

    def start(self, label, total=None, unit="it"):
        interrupt_at = self.generation if "generations" in label else None

        class Counting(Bar):
            done = 0

            def update(self, n=1, postfix=None):
                self.done += n
                if interrupt_at is not None and self.done >= interrupt_at and postfix is not None:
                    raise KeyboardInterrupt

        return Counting()


def test_the_same_seed_and_a_resumed_run_give_the_same_front(front, base, catalogue, tmp_path):
    checkpoint = tmp_path / "run.ckpt"
    with pytest.raises(KeyboardInterrupt):
        pareto(base, OBJECTIVES, catalogue=catalogue, checkpoint=checkpoint, progress=_InterruptAt(3), **RUN)
    resumed = pareto(base, OBJECTIVES, catalogue=catalogue, resume=checkpoint, checkpoint=checkpoint, **RUN)
    assert resumed.hypervolume == front.hypervolume and resumed.evaluations == front.evaluations
    assert [(p.x.tobytes(), p.objectives.tobytes(), p.motor, p.gearbox) for p in resumed.front] == \
        [(p.x.tobytes(), p.objectives.tobytes(), p.motor, p.gearbox) for p in front.front]
    # The same problem without the catalogue is another run: its checkpoint is refused.
    fixed = catalogue_problem(base, catalogue, 0, 0)
    with pytest.raises(InputError, match="catalogue"):
        pareto(fixed, OBJECTIVES, resume=checkpoint, **RUN)


def test_three_objectives_search_the_parts_with_nsga3(base, catalogue):
    result = pareto(base, ["electrical", "cost", "peak_torque"], catalogue=catalogue, population=10, generations=2)
    F = np.array([p.objectives for p in result.front])
    assert result.algorithm == "NSGA-III" and len(F) and np.all(non_dominated(F))
    for p, f in zip(result.front, F):
        peak = evaluate(replace(catalogue_problem(base, catalogue, p.motor, p.gearbox), metric="peak_torque"), p.x)
        assert peak.energy == pytest.approx(f[2], rel=1e-12)


CLI = ["pareto", "--objective", "electrical", "--objective", "cost", "--parameter", "L3", "--lower", LOWER,
       "--upper", UPPER, "--samples", SAMPLES, "--population", 8, "--generations", 2, "--workers", 1]


def test_the_cli_names_the_parts_and_exports_their_drive(parts_file, catalogue, tmp_path):
    target = tmp_path / "design.toml"
    data, _ = run_json(*CLI, "--catalogue", parts_file, "--export-design", 1, target)
    assert data["units"]["cost"] == "EUR" and data["catalogue"] == str(parts_file)
    point = data["front"][0]
    m, g = catalogue.motor(point["x"]["motor"]), catalogue.gearbox(point["x"]["gearbox"])
    assert point["objectives"]["cost"] == 3 * (m.price + g.price)
    robot = load_robot(target)
    assert robot.drive == catalogue.drive(m.name, g.name) and robot.geometry.L3[0] == point["x"]["L3"]


def test_bad_catalogue_input_is_refused_before_any_work(parts_file, tmp_path, base, catalogue):
    broken = tmp_path / "broken.toml"
    broken.write_text(parts_file.read_text().replace("peak_torque", "peak", 1))
    assert_user_error(*run(*CLI, "--catalogue", broken), str(broken), "[[motor]] entry 1", "peak_torque")
    assert_user_error(*run(*CLI), "--objective cost", "--catalogue")
    with pytest.raises(InputError, match="give a catalogue"):
        pareto(base, OBJECTIVES, population=4, generations=1)
    servo = DesignProblem(preset("thesis-dynamics-servo"), circle(samples=SAMPLES), ("gear_ratio",), (5.0,), (50.0,))
    with pytest.raises(InputError, match="drop the design parameter gear_ratio"):
        pareto(servo, OBJECTIVES, catalogue=catalogue, population=4, generations=1)
    assert_user_error(*run(*CLI, "--catalogue", parts_file, "--parameter", "gear_ratio", "--lower", 5, "--upper", 50),
                      "drop --parameter gear_ratio")
