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
from ._version import __version__
from .accuracy import (AccuracyMap, MonteCarlo, Sensitivity, ToleranceAnalysis, Tolerances, accuracy_map,
                       load_tolerances, monte_carlo, sensitivity, tolerance_analysis)
from .drives import MotorOutputs
from .dynamics import (DEFAULT_BRANCH, OUTPUTS, PARAMETER_NAMES, DynamicsOutputs, DynamicsResult, DynamicsState,
                       inverse_dynamics, inverse_dynamics_at, parameter_vector)
from .energy import METRICS, UNITS, energies
from .errors import ConvergenceError, InputError, RRRTError, UnreachableError
from .kinematics import (FKSolution, IKBatch, IKSolution, JacobianReport, forward_kinematics,
                         forward_kinematics_all, forward_kinematics_trajectory, inverse_kinematics,
                         inverse_kinematics_batch, jacobian)
from .optimize import (PARAMETERS, DesignProblem, Evaluation, Margins, OptimizationResult, evaluate,
                       grid_search, optimize)
from .forward import (Simulation, forward_dynamics_at, forward_dynamics_function, mass_matrix_function,
                      simulate)
from .functions import functions
from .robot import PRESETS, Drive, Friction, Geometry, Inertial, Material, Robot, Section, load_robot, preset
from .structure import (LinkLoads, Loads, Stiffness, StiffnessMap, TrajectoryDeflection, compliance, link_loads,
                        stiffness_map, trajectory_deflection)
from .sizing import Sizing, size
from .trajectory import Trajectory, circle, from_csv, pick_and_place, to_csv

__all__ = [
    "__version__",
    # robots
    "PRESETS", "Drive", "Friction", "Geometry", "Inertial", "Material", "Robot", "Section", "load_robot", "preset",
    # kinematics
    "FKSolution", "IKBatch", "IKSolution", "JacobianReport", "forward_kinematics", "forward_kinematics_all",
    "forward_kinematics_trajectory", "inverse_kinematics", "inverse_kinematics_batch", "jacobian",
    # trajectories
    "Trajectory", "circle", "from_csv", "pick_and_place", "to_csv",
    # dynamics and energy
    "DEFAULT_BRANCH", "OUTPUTS", "PARAMETER_NAMES", "DynamicsOutputs", "DynamicsResult", "DynamicsState",
    "inverse_dynamics", "inverse_dynamics_at", "parameter_vector", "METRICS", "UNITS", "energies",
    # forward dynamics and simulation
    "Simulation", "forward_dynamics_at", "forward_dynamics_function", "mass_matrix_function", "simulate",
    # accuracy
    "AccuracyMap", "MonteCarlo", "Sensitivity", "ToleranceAnalysis", "Tolerances", "accuracy_map",
    "load_tolerances", "monte_carlo", "sensitivity", "tolerance_analysis",
    # stiffness
    "Stiffness", "StiffnessMap", "TrajectoryDeflection", "compliance", "stiffness_map", "trajectory_deflection",
    # link loads and stress
    "LinkLoads", "Loads", "link_loads",
    # drives
    "MotorOutputs", "Sizing", "size",
    # the model's CasADi functions
    "functions",
    # design
    "PARAMETERS", "DesignProblem", "Evaluation", "Margins", "OptimizationResult", "evaluate", "grid_search",
    "optimize",
    # errors
    "RRRTError", "InputError", "UnreachableError", "ConvergenceError",
]
