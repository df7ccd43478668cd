"""The one test of a platform position against the base plane: W+ lies above it (spec §8).

Below the base (p3 ≤ 0) every leg may still reach, but that is the mirror assembly, another robot:
every path that takes a pose or a trajectory refuses it here, with this one message.
"""
from typing import overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import UnreachableError
from ..core.types import FloatArray, Symbolic


#: What is wrong with such a position, for every message that reports one.
BELOW_BASE = "below the base (p3 ≤ 0): that is the mirror assembly, outside the workspace W+ (spec §8)"


@overload
def above_base(z: FloatArray) -> NDArray[np.bool_]: ...
@overload
def above_base(z: Symbolic) -> Symbolic: ...
def above_base(z: FloatArray | ca.SX | ca.MX) -> NDArray[np.bool_] | ca.SX | ca.MX:
    """True where the height z (NumPy array or CasADi expression) is above the base plane."""
    return z > 0


def require_above_base(P: ArrayLike, what: str = "the pose") -> None:
    """UnreachableError naming `what` and the first of the positions P ((3,) or (N, 3)) with p3 ≤ 0."""
    P = np.atleast_2d(np.asarray(P, dtype=float))
    below = np.flatnonzero(~above_base(P[:, 2]))
    if below.size:
        i = int(below[0])
        at = f" (sample {i + 1} of {len(P)})" if len(P) > 1 else ""
        raise UnreachableError(f"{what}{at} p = {np.round(P[i], 9).tolist()} lies {BELOW_BASE}; "
                               "expected p3 > 0")
