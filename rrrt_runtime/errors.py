"""Errors a user can cause. The CLI prints their message and exits non-zero; nothing else is caught."""
import math
import numbers


class RRRTError(ValueError):
    """Bad input or a request the model cannot satisfy; the message says what and what was expected.

    `topic` names the kind of failure, so that a front end (the CLI) can add its own hint, such as
    the option that would help, to a message that speaks only of the library.
    """

    def __init__(self, message: str, topic: str | None = None):
        super().__init__(message)
        self.topic = topic


class InputError(RRRTError):
    """A malformed value, file or option."""


class UnreachableError(RRRTError):
    """A pose (or trajectory sample) that some leg cannot reach."""


class ConvergenceError(RRRTError):
    """An iterative solver (forward kinematics, optimisation) that did not converge."""


def finite_number(where, value, limit=None):
    """`value` as a float; InputError unless it is a finite number (at most `limit` in size)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{where} must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise InputError(f"{where} is too large for a double, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(number) or (limit is not None and abs(number) > limit):
        bound = "" if limit is None else f" and at most {limit:g} in size"
        raise InputError(f"{where} must be finite{bound}, got {value!r}")
    return number
