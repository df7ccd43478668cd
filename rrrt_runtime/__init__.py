"""rrrt: kinematics, dynamics and energy-optimal design of the 3-RRRT translational parallel robot.

The whole public API, from one place (`import rrrt_runtime as rrrt`):

>>> import rrrt_runtime as rrrt
>>> robot = rrrt.preset("thesis-dynamics")
>>> ik = rrrt.inverse_kinematics(robot, [0.2, 0.0, 1.0])
>>> result = rrrt.inverse_dynamics(robot, rrrt.circle())
>>> round(result.energies()["positive"], 3)
31.821

The runtime evaluates CasADi functions derived by SymPy (`make derive`, see generated/); it never
imports SymPy. Units: SI in dynamics, any consistent length unit in kinematics, radians inside.
"""
import importlib
from typing import Any

#: Where each public name lives, module by module (a layer's subpackage, then the module). `import rrrt_runtime` stays cheap: a module is
#: imported the first time one of its names is used (PEP 562).
_EXPORTS = {
    "model.robot": ("PRESETS", "Drive", "Friction", "Geometry", "Inertial", "Material", "Robot", "Section", "load_robot",
              "preset",),
    "model.kinematics": ("FKSolution", "IKBatch", "IKSolution", "JacobianReport", "forward_kinematics",
                   "forward_kinematics_all", "forward_kinematics_trajectory", "inverse_kinematics",
                   "inverse_kinematics_batch", "jacobian",),
    "model.trajectory": ("FourierMotion", "Trajectory", "circle", "from_csv", "pick_and_place", "to_csv",),
    "model.dynamics": ("DEFAULT_BRANCH", "OUTPUTS", "PARAMETER_NAMES", "DynamicsOutputs", "DynamicsResult", "DynamicsState",
                 "inverse_dynamics", "inverse_dynamics_at", "parameter_vector",),
    "model.regressor": ("DYNAMIC_PARAMETERS", "DYNAMIC_UNITS", "BaseParameters", "base_parameters", "dynamic_parameters",
                  "force_torques", "regressor",),
    "model.energy": ("METRICS", "UNITS", "energies",),
    "model.drives": ("MotorOutputs",),
    "model.catalogue": ("Catalogue", "Gearbox", "Motor", "load_catalogue",),
    "analysis.sizing": ("Sizing", "size",),
    "analysis.forward": ("Simulation", "forward_dynamics_at", "forward_dynamics_function", "mass_matrix_function", "simulate",),
    "model.functions": ("functions",),
    "design.optimize": ("PARAMETERS", "SECTION_PARAMETERS", "Design", "DesignProblem", "DesignSpace", "Evaluation", "Margins",
                 "OptimizationResult", "RegionOutcome", "evaluate", "grid_search", "optimize", "region_outcome",),
    "design.objectives": ("CatalogueDrive", "Condition", "Cost", "Energy", "Frequency", "Gci", "Mass", "MinFrequency",
                   "ParallelClearance", "PeakTorque", "Ratings", "Reach", "RegionCoverage", "SafetyFactor", "Size",
                   "TorqueBound", "TubeWall",),
    "design.catalogue": ("catalogue_problem", "catalogue_robot",),
    "design.plan": ("PlanProblem", "PlanResult", "plan",),
    "design.pareto": ("FrontPoint", "ParetoResult", "pareto",),
    "design.distributed": ("DaskEvaluator", "Evaluator", "SerialEvaluator", "evaluate_batch", "evaluator_for",),
    "analysis.accuracy": ("AccuracyMap", "MonteCarlo", "Sensitivity", "ToleranceAnalysis", "Tolerances", "accuracy_map",
                 "load_tolerances", "monte_carlo", "sensitivity", "tolerance_analysis",),
    "identify.calibration": ("Calibration", "PosePlan", "Unidentifiable", "calibrate", "calibration_poses",
                             "read_measurements",),
    "identify.dynamic": ("Identification", "Measurements", "PhysicalFit", "Samples", "fourier_path", "identify",
                         "predict", "prepare_samples", "pseudo_inertia", "read_dynamic_measurements",
                         "robot_with_parameters",),
    "identify.excitation": ("ExcitationResult", "ExcitationStart", "excitation",),
    "analysis.structure": ("LinkLoads", "Loads", "Stiffness", "StiffnessMap", "TrajectoryDeflection", "compliance", "link_loads",
                  "stiffness_map", "trajectory_deflection",),
    "analysis.vibration": ("Modes", "frequencies_at", "lowest_frequency", "modes",),
    "analysis.workspace": ("Box", "Cylinder", "PointMeasures", "WorkspaceResult", "measures", "parse_region", "workspace",),
    "core.errors": ("ConvergenceError", "InputError", "RRRTError", "RRRTWarning", "UnreachableError",),
    "core.progress": ("Bar", "Progress", "SILENT", "reporting",),
}
_MODULE = {name: module for module, names in _EXPORTS.items() for name in names}

from ._version import __version__  # noqa: E402  (cheap, and pyproject reads it)
from . import identify as _identify_layer  # noqa: E402,F401  (a docstring: cheap)

# Importing a subpackage binds its name here, and the layer `identify` shares its name with the function
# rrrt.identify: the layer is imported first, once, and its binding dropped, so that the name is the
# function's (from __getattr__); `rrrt_runtime.identify.x` modules are still imported by their dotted names.
del globals()["identify"]

__all__ = ["__version__", *_MODULE]


def __getattr__(name: str) -> Any:
    module = _MODULE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

