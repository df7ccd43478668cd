"""Drives (spec §9): gearbox and motor of each leg, from the joint torque and motion to the motor's
torque, speed, current and electrical power (sizing.py checks them against the motor's ratings).

Everything is a CasADi expression of the drive's parameters, so the optimiser can take the gear
ratio as a design parameter and bound the motor side by its ratings.

Power flow through the gear: when the drive powers the joint (τ θ̇1 ≥ 0) the motor supplies the
gear's losses, τ_m = τ / (n η_g); when the joint drives the motor back (braking) the gear takes
them, τ_m = τ η_g / n. The rotor's own inertia adds J_m n θ̈1 on the motor side either way.
"""
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..compute.batch import Batch
from ..core.types import FloatArray
from .robot import Drive

#: The drive input of the functions below: [n, η_g, J_m, k_t, R_w, η_r].
DRIVE_NAMES = ("gear_ratio", "gear_efficiency", "rotor_inertia", "torque_constant", "resistance", "regeneration")


def drive_vector(drive: Drive) -> FloatArray:
    """The drive parameters in the order of DRIVE_NAMES."""
    return np.array([getattr(drive, name) for name in DRIVE_NAMES], dtype=float)


def motor_side(tau: ca.SX, qd1: ca.SX, qdd1: ca.SX, drive: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Motor torque, speed, current and electrical power (CasADi, elementwise over the legs).

    tau: joint-side drive torque (N·m), qd1, qdd1: θ̇1 (rad/s), θ̈1 (rad/s²); drive: DRIVE_NAMES.
    """
    n, efficiency, rotor, kt, resistance = (drive[i] for i in range(5))
    load = ca.if_else(tau * qd1 >= 0, tau / (n * efficiency), tau * efficiency / n)
    torque = load + rotor * n * qdd1
    speed = n * qd1
    current = torque / kt
    return torque, speed, current, torque * speed + resistance * current ** 2


@cache
def drive_function() -> ca.Function:
    """(tau, qd1, qdd1 (3 each), drive (6)) -> motor_torque, motor_speed, current, electrical_power (3 each)."""
    tau, qd1, qdd1 = (ca.SX.sym(name, 3) for name in ("tau", "qd1", "qdd1"))
    drive = ca.SX.sym("drive", len(DRIVE_NAMES))
    return ca.Function("rrrt_drive", [tau, qd1, qdd1, drive], list(motor_side(tau, qd1, qdd1, drive)),
                       ["tau", "qd1", "qdd1", "drive"], list(MOTOR_OUTPUTS))


#: Motor-side outputs per sample and leg, with their units.
MOTOR_OUTPUTS = {"motor_torque": "N·m", "motor_speed": "rad/s", "current": "A", "electrical_power": "W"}


@cache
def _batch() -> Batch:
    return Batch(drive_function(), shared=("drive",))


@dataclass(frozen=True, eq=False)
class MotorOutputs:
    """The motor side of every drive at every sample ((N, 3) arrays, read-only; MOTOR_OUTPUTS units)."""

    motor_torque: np.ndarray
    motor_speed: np.ndarray
    current: np.ndarray
    electrical_power: np.ndarray

    def __post_init__(self) -> None:
        for name in MOTOR_OUTPUTS:
            getattr(self, name).setflags(write=False)


def motor_outputs(drive: Drive, tau: ArrayLike, qd1: ArrayLike, qdd1: ArrayLike) -> MotorOutputs:
    """The motor side of the drives for joint-side torques τ and motions θ̇1, θ̈1 ((N, 3) each)."""
    return MotorOutputs(*_batch()(tau, qd1, qdd1, drive_vector(drive)))

