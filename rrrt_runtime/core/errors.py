"""Errors a user can cause, and the validators that raise them. The CLI prints their message and
exits non-zero; nothing else is caught."""
import math
import numbers
import reprlib
from enum import Enum
from collections.abc import Collection
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike

from .types import FloatArray

#: Long values are abbreviated in messages (a million-element list is not echoed).
_REPR = reprlib.Repr()
_REPR.maxlist = _REPR.maxtuple = 8
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlevel = 3

T = TypeVar("T")


class Topic(str, Enum):
    """The kinds of failure a front end may add a hint to (RRRTError.topic); the values are their names."""

    EXISTS = "exists"  # an output file that is there already
    FK_GUESS = "fk-guess"  # FK did not converge from its start
    NO_INERTIAL = "no-inertial"  # the robot has no masses
    SINGULAR = "singular"  # a pose at a singularity of the analysis
    NO_STIFFNESS = "no-stiffness"
    NO_SECTIONS = "no-sections"
    NO_DRIVE = "no-drive"
    CONTROLLER_GEOMETRY = "controller-geometry"  # a controller robot of another geometry
    TORQUE_RANGE = "torque-range"  # given torques that do not span the simulation
    GAINS = "gains"
    NO_GAINS = "no-gains"  # gains for a controller that takes none


class RRRTError(ValueError):
    """Bad input or a request the model cannot satisfy; the message says what and what was expected.

    `topic` (a Topic, or its value) names the kind of failure, so that a front end (the CLI) can add
    its own hint, such as the option that would help, to a message that speaks only of the library.
    """

    def __init__(self, message: str, topic: "Topic | str | None" = None) -> None:
        super().__init__(message)
        self.topic = None if topic is None else Topic(topic)


class InputError(RRRTError):
    """A malformed value, file or option."""


class UnreachableError(RRRTError):
    """A pose (or trajectory sample) that some leg cannot reach."""


class ConvergenceError(RRRTError):
    """An iterative solver (forward kinematics, optimisation) that did not converge."""


class RRRTWarning(UserWarning):
    """A result that is computed but deserves doubt (e.g. an inaccurate integral); the CLI prints it."""


def describe(value: object) -> str:
    """A short repr of a value a user gave, for messages: NumPy scalars as plain numbers, long
    sequences abbreviated."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    return _REPR.repr(value)


def finite_number(where: str, value: object, limit: float | None = None) -> float:
    """`value` as a float; InputError unless it is a finite number (at most `limit` in size)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{where} must be a number, got {describe(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise InputError(f"{where} is too large for a double, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(number) or (limit is not None and abs(number) > limit):
        bound = "" if limit is None else f" and at most {limit:g} in size"
        raise InputError(f"{where} must be finite{bound}, got {describe(value)}")
    return number


def finite_array(where: str, value: ArrayLike, shape: tuple[int | None, ...], limit: float | None = None) -> FloatArray:
    """`value` as a float array of `shape` (None: any length on that axis); InputError unless every
    entry is a finite number (at most `limit` in size). The result is a copy: the caller's array is
    never aliased."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where} must be an array of numbers of shape {_shape(shape)}, got {describe(value)}") from None
    if array.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, array.shape)):
        raise InputError(f"{where} must have shape {_shape(shape)}, got shape {array.shape}: {describe(value)}")
    bad = ~np.isfinite(array) if limit is None else ~(np.abs(array) <= limit)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        bound = "" if limit is None else f" and at most {limit:g} in size"
        raise InputError(f"{where} must be finite{bound}, got {float(array[index])!r} at index {index}")
    return array


def _shape(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if n is None else str(n) for n in shape) + ("," if len(shape) == 1 else "") + ")"


def instance(where: str, value: T, kind: type | tuple[type, ...]) -> T:
    """`value` if it is a `kind` (a class or a tuple of classes), else InputError naming what was expected."""
    if not isinstance(value, kind):
        names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise InputError(f"{where} must be a {names}, got {describe(value)}")
    return value


def count(where: str, value: object, low: int, high: int | None = None, why: str = "") -> int:
    """`value` as an int; InputError unless it is an integer in [low, high] (`why`: the reason for
    `high`, added to the message)."""
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < low
            or (high is not None and value > high)):
        bound = f">= {low}" if high is None else f"from {low} to {high:,}" + (f" ({why})" if why else "")
        raise InputError(f"{where} must be an integer {bound}, got {describe(value)}")
    return int(value)


def flag(where: str, value: object) -> bool:
    """`value` as a bool; InputError unless it is True or False (a string such as "no" is truthy)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{where} must be True or False, got {describe(value)}")
    return bool(value)


def optional_number(where: str, value: object) -> float | None:
    """None, or `value` as a finite float (finite_number)."""
    return None if value is None else finite_number(where, value)


def choice(where: str, value: object, options: Collection[str]) -> str:
    """`value` if it is one of the names `options`, else InputError listing them."""
    if not isinstance(value, str) or value not in options:
        raise InputError(f"unknown {where} {describe(value)}; expected one of {', '.join(options)}")
    return value
