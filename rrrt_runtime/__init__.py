"""rrrt: kinematics, dynamics and energy-optimal design of the 3-RRRT translational parallel robot.

The runtime evaluates CasADi functions derived by SymPy (`make derive`, see generated/); it never
imports SymPy.
"""
from .errors import ConvergenceError, InputError, RRRTError, UnreachableError
from .robot import Geometry, Inertial, Robot, load_robot, preset

__all__ = [
    "ConvergenceError", "InputError", "RRRTError", "UnreachableError",
    "Geometry", "Inertial", "Robot", "load_robot", "preset",
]
