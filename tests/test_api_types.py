"""Every public callable, given a wrong type or value for any one argument, raises RRRTError (the
README's promise), never a raw Python exception: each argument of a valid call is replaced in turn
by values of the wrong kind (issue 22)."""
import inspect
import warnings
from pathlib import Path

import numpy as np
import pytest

import rrrt_runtime as rrrt

#: Results and errors: built by the library, not by its users.
OUTPUTS = {"FKSolution", "IKBatch", "IKSolution", "JacobianReport", "DynamicsOutputs", "DynamicsResult",
           "DynamicsState", "MotorOutputs", "Sizing", "Simulation", "Evaluation", "OptimizationResult",
           "RegionOutcome", "PlanResult", "AccuracyMap", "MonteCarlo", "Sensitivity", "ToleranceAnalysis",
           "LinkLoads", "Loads", "Stiffness", "StiffnessMap", "TrajectoryDeflection", "PointMeasures",
           "WorkspaceResult", "ConvergenceError", "InputError", "RRRTError", "RRRTWarning", "UnreachableError",
           "Gci", "Size", "Ratings", "Design", "Modes", "ParetoResult", "FrontPoint", "BaseParameters",
           "Calibration", "PosePlan", "Unidentifiable", "Identification", "Measurements", "PhysicalFit", "Samples",
           "ExcitationResult", "ExcitationStart", "FourierMotion",
           # built by load_catalogue, which checks every entry
           "Catalogue", "Motor", "Gearbox"}
#: Too slow to call some hundred times with arguments that may be accepted; checked by hand.
SLOW = {"optimize", "plan", "region_outcome", "DaskEvaluator", "pareto", "excitation"}
#: Protocols: types to implement, not to call.
PROTOCOLS = {"Evaluator"}
WRONG = ["x", object(), None, -1.0, float("nan"), [1.0, 2.0], True, 0]


def valid_calls(tmp):
    robot = rrrt.preset("thesis-dynamics")
    circle = rrrt.circle(samples=21)
    pose = [0.2, 0.0, 1.0]
    theta1 = rrrt.inverse_kinematics(robot, pose).actuated()
    sens = rrrt.sensitivity(robot, pose)
    tol = rrrt.Tolerances.from_mapping({"L1": 1e-4})
    problem = rrrt.DesignProblem(robot, (circle,))
    ring = [[0.3 * np.cos(a), 0.3 * np.sin(a), z] for a in (0.0, 2.0, 4.0) for z in (0.8, 1.0)] + [pose, [0.0, 0.1, 0.9]]
    path = rrrt.fourier_path(rate=100.0)
    torques = rrrt.inverse_dynamics(robot, path).tau
    catalogue = rrrt.load_catalogue(Path(rrrt.__file__).parent / "presets" / "catalogue-example.toml")
    return {
        "Drive": ((), {}), "Friction": ((), {}), "Geometry": ((0.4, 0.1, 0.8, 0.4, 0.1), {}),
        "Inertial": (((2.0, 0.5, 2.0), 3.0), {}), "Material": ((2.1e11, 8e10), {}),
        "Robot": (("r", robot.geometry), {}), "Section": (("rod", (0.02,)), {}),
        "load_robot": ((str(tmp / "none.toml"),), {}), "preset": (("thesis-dynamics",), {}),
        "forward_kinematics": ((robot, theta1), {}), "forward_kinematics_all": ((robot, theta1), {}),
        "forward_kinematics_trajectory": ((robot, np.tile(theta1, (2, 1)), pose), {}),
        "inverse_kinematics": ((robot, pose), {}), "inverse_kinematics_batch": ((robot, [pose]), {}),
        "jacobian": ((robot, pose), {}),
        "Trajectory": (("t", circle.t, circle.p, circle.pd, circle.pdd), {}), "circle": ((), {}),
        "from_csv": ((str(tmp / "none.csv"),), {}), "pick_and_place": ((), {}),
        "to_csv": ((circle, str(tmp / "out.csv")), {"overwrite": True}),
        "inverse_dynamics": ((robot, circle), {}), "inverse_dynamics_at": ((robot, pose, [0, 0, 0], [0, 0, 0]), {}),
        "parameter_vector": ((robot,), {}), "energies": ((circle.t, np.zeros((21, 3)), np.zeros((21, 3))), {}),
        "size": ((rrrt.preset("thesis-dynamics-servo"), [circle]), {}),
        "forward_dynamics_at": ((robot, pose, [0, 0, 0], [0, 0, 0]), {}),
        "forward_dynamics_function": ((), {}), "mass_matrix_function": ((), {}), "functions": ((robot,), {}),
        "simulate": ((robot, circle), {"duration": 0.05}),
        "DesignProblem": ((robot, (circle,)), {}), "DesignSpace": ((robot, ("L3",), (0.5,), (1.5,)), {}),
        "Margins": ((), {}),
        "evaluate": ((problem, [0.8]), {}), "grid_search": ((problem, [0.8]), {}),
        "Condition": ((10.0,), {}), "Energy": (("positive",), {}), "ParallelClearance": ((0.01,), {}),
        "Reach": ((0.01, 0.01), {}), "SafetyFactor": ((2.0,), {}), "TorqueBound": ((30.0,), {}),
        "TubeWall": ((0,), {}), "RegionCoverage": ((rrrt.Cylinder(0.1, 0.9, 1.0), 0.05, rrrt.Margins()), {}),
        "PlanProblem": ((robot, [pose, [-0.1, 0.1, 0.95]]), {"duration": 1.0}),
        "Tolerances": (((0.0,) * 21,), {}), "accuracy_map": ((robot, tol, 1.0), {"grid": 5}),
        "load_tolerances": ((str(tmp / "none.toml"),), {}), "monte_carlo": ((robot, sens, tol), {"samples": 10}),
        "sensitivity": ((robot, pose), {}), "tolerance_analysis": ((sens, tol), {}),
        "compliance": ((robot, pose), {}), "link_loads": ((robot, circle), {}),
        "stiffness_map": ((robot, 1.0), {"grid": 5}), "trajectory_deflection": ((robot, circle), {}),
        "modes": ((robot, pose), {}), "lowest_frequency": ((robot, [pose]), {}),
        "Box": ((-0.1, 0.1, -0.1, 0.1, 0.9, 1.0), {}), "Cylinder": ((0.1, 0.9, 1.0), {}),
        "measures": ((robot, [pose]), {}), "parse_region": (("cylinder:0.1:0.9:1",), {}),
        "workspace": ((robot,), {"resolution": 10}),
        "Progress": ((), {}), "Bar": ((), {}), "reporting": ((rrrt.SILENT,), {}),
        "SerialEvaluator": ((), {}), "evaluator_for": ((1, None), {}), "evaluate_batch": ((problem, [[0.8]]), {}),
        "frequencies_at": ((robot, [pose]), {}), "load_catalogue": ((str(tmp / "none.toml"),), {}),
        "MinFrequency": ((5.0,), {}), "Frequency": (([pose],), {}), "Cost": ((100.0,), {}),
        "CatalogueDrive": ((catalogue, 0, 1), {}), "catalogue_robot": ((robot, catalogue, 0, 1), {}),
        "catalogue_problem": ((problem, catalogue, 0, 1), {}),
        "Mass": ((), {}), "PeakTorque": ((), {}),
        "regressor": ((robot, pose, [0, 0, 0], [0, 0, 0]), {}), "force_torques": ((robot, pose), {}),
        "dynamic_parameters": ((robot,), {}), "base_parameters": ((robot,), {"states": 40}),
        "calibrate": ((robot, rrrt.inverse_kinematics_batch(robot, ring).q[:, :, 0], ring), {}),
        "calibration_poses": ((robot, 8), {"grid": 8}), "read_measurements": ((str(tmp / "none.csv"),), {}),
        "fourier_path": ((), {"duration": 0.5}), "prepare_samples": ((path.t, path.p, torques), {}),
        "identify": ((robot, path.t, path.p, torques, path.pd, path.pdd), {}),
        "predict": ((robot, np.zeros(41), rrrt.base_parameters(robot), [pose], [[0, 0, 0]], [[0, 0, 0]]), {}),
        "pseudo_inertia": ((np.arange(10.0),), {}), "read_dynamic_measurements": ((str(tmp / "none.csv"),), {}),
        "robot_with_parameters": ((robot, rrrt.dynamic_parameters(robot)), {}),
    }


@pytest.fixture(scope="module")
def calls(tmp_path_factory):
    return valid_calls(tmp_path_factory.mktemp("api"))


def test_every_public_callable_is_covered(calls):
    public = {name for name in rrrt.__all__ if callable(getattr(rrrt, name))}
    assert public - OUTPUTS - SLOW - PROTOCOLS - set(calls) == set()


def test_wrong_arguments_are_rrrt_errors(calls, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a wrong file name such as "x" may well be written
    raw = []
    for name, (args, kwargs) in calls.items():
        function = getattr(rrrt, name)
        signature = inspect.signature(function)
        given = signature.bind_partial(*args, **kwargs).arguments
        for parameter in signature.parameters.values():
            if parameter.kind in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD):
                continue
            for wrong in WRONG:
                if wrong is None and parameter.default is None:
                    continue
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        function(**{**given, parameter.name: wrong})
                except rrrt.RRRTError as exc:
                    assert str(exc), (name, parameter.name, wrong)
                except Exception as exc:  # noqa: BLE001 (the point of the test)
                    raw.append(f"{name}({parameter.name}={wrong!r}): {type(exc).__name__}: {exc}")
    assert not raw, "\n".join(raw)


def test_slow_callables_check_their_problem():
    for function in (rrrt.optimize, rrrt.plan, rrrt.evaluate, rrrt.pareto):
        with pytest.raises(rrrt.InputError, match="problem must be a"):
            function("problem", *({rrrt.evaluate: [[0.8]], rrrt.pareto: [["energy", "size"]]}.get(function, [])))


@pytest.mark.parametrize("build, fragment", [
    (lambda r, c: rrrt.DesignProblem(r, c).trajectories == (c,), None),
    (lambda r, c: rrrt.DesignProblem(r, (c,), constraints=rrrt.TorqueBound(30)).constraints == (rrrt.TorqueBound(30),),
     None),
    (lambda r, c: rrrt.DesignProblem(r, (c,), parameters="L3").parameters == ("L3",), None),
    (lambda r, c: rrrt.DesignProblem(r, (c,), parameters="L3", lower=0.6, upper=1.2).lower == (0.6,), None),
    (lambda r, c: rrrt.DesignProblem(r, (c,), metric="size", region="cylinder:0.1:0.9:1").region
     == rrrt.Cylinder(0.1, 0.9, 1.0), None),
    (lambda r, c: rrrt.DesignProblem(r, (c,), constraints=("foo",)), "constraints must be a constraint piece"),
    (lambda r, c: rrrt.DesignProblem(r, (c,), constraints=(rrrt.Energy("positive"),)), "constraint piece"),
    (lambda r, c: rrrt.DesignProblem(r, (c,), region="cylinder:0.1"), "expected cylinder:RADIUS:ZMIN:ZMAX"),
    (lambda r, c: rrrt.Margins(cos_theta2="0.01"), "cos θ2 margin must be a number, got '0.01'"),
    (lambda r, c: rrrt.Margins(ratings="yes"), "ratings must be True or False"),
    (lambda r, c: rrrt.PlanProblem(r, [[0.2, 0, 1], [-0.1, 0.1, 0.95]], "1"), "duration must be a number, got '1'"),
    (lambda r, c: rrrt.PlanProblem(r, [[0.2, 0, 1], [-0.1, 0.1, 0.95]], 1.0, rest="no"), "rest must be True or False"),
    (lambda r, c: rrrt.TorqueBound(-1), "torque bound must be > 0 N·m, got -1.0"),
    (lambda r, c: rrrt.Condition(2), "condition-number bound must be >= 3"),
    (lambda r, c: rrrt.ParallelClearance(1.5), r"must lie in \[0, 1\)"),
    (lambda r, c: rrrt.Margins(parallel=-0.1), r"parallel-singularity margin must lie in \[0, 1\)"),
    (lambda r, c: rrrt.Energy("joules"), "unknown energy metric 'joules'"),
    (lambda r, c: rrrt.TubeWall(5), "link .* from 0 to 2"),
])
def test_design_and_plan_inputs(build, fragment):
    """Issue 22's cases: a lone trajectory, piece, parameter name, bound or region text is what it
    says; anything else names what was expected."""
    robot, circle = rrrt.preset("thesis-dynamics"), rrrt.circle(samples=21)
    if fragment is None:
        assert build(robot, circle) is True
    else:
        with pytest.raises(rrrt.InputError, match=fragment):
            build(robot, circle)


def test_margins_without_a_parallel_margin_keep_the_solvable_minimum():
    """Margins(parallel=0) is no margin, but the closed-chain solve still needs |det| above its
    singular tolerance: the constraint says which it keeps."""
    margins = rrrt.Margins(parallel=0)
    assert margins.closure > 0 and f"|det| ≥ {margins.closure:g}" in margins.describe()
