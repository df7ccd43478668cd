"""Errors a user can cause. The CLI prints their message and exits non-zero; nothing else is caught."""


class RRRTError(ValueError):
    """Bad input or a request the model cannot satisfy; the message says what and what was expected."""


class InputError(RRRTError):
    """A malformed value, file or option."""


class UnreachableError(RRRTError):
    """A pose (or trajectory sample) that some leg cannot reach."""


class ConvergenceError(RRRTError):
    """An iterative solver (forward kinematics, optimisation) that did not converge."""
