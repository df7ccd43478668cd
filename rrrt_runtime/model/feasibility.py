"""Where the model holds: the one place for the tests of a platform position against the base plane
(spec §8), of the legs' reach and of the singularities, and for the words every message uses.

Below the base (p3 ≤ 0) every leg may still reach, but that is the mirror assembly, another robot:
every path that takes a pose or a trajectory refuses it here, with this one message.
"""
from enum import IntEnum
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.errors import UnreachableError
from ..core.types import FloatArray, Symbolic
from ..core.tolerances import PARALLEL_SINGULAR_TOL, REACH_TOL

if TYPE_CHECKING:
    from .robot import Robot


class IKFlags(Protocol):
    """What the checks read of a batch IK (kinematics.IKBatch, which imports this module)."""

    @property
    def reachable(self) -> NDArray[np.bool_]: ...  # (N, legs)

    @property
    def singular(self) -> NDArray[np.bool_]: ...  # (N, legs)

    @property
    def ok(self) -> NDArray[np.bool_]: ...


#: What is wrong with such a position, for every message that reports one.
BELOW_BASE = "below the base (p3 ≤ 0): that is the mirror assembly, outside the workspace W+ (spec §8)"
#: What a leg at an inverse singularity looks like (its two elbow branches merge).
INVERSE_SINGULARITY = "fully stretched or folded, or |y_k| = L3"
#: The parallel singularities, in the order of the closure measures (the dynamics' `closure` columns).
PARALLEL_KINDS = ("actuation", "constraint")
#: What each means for the robot.
PARALLEL_MEANINGS = ("the drives cannot resist some platform force", "the legs cannot stop the platform rotating")


class LegStatus(IntEnum):
    """A leg's state at a pose, as the IK (assembly.robot_ik) flags it: 0, 1 or 2."""

    UNREACHABLE = 0
    REACHABLE = 1
    SINGULAR = 2  # reachable, its branches merged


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


def why_unreachable(robot: "Robot", p: FloatArray, k: int, s3: float, c2: float, wrist: float) -> str:
    """Why leg k (from 0) cannot reach p, from its IK's sin θ3 = s3 and cos θ2 = c2 on wrist `wrist`."""
    g = robot.geometry
    y = s3 * g.L3[k]
    if abs(s3) > 1 + REACH_TOL:
        return (f"leg {k + 1} cannot reach p = {p.tolist()}: its sideways offset |y| = {float(abs(y))!r} "
                f"exceeds L3 = {g.L3[k]!r}")
    side = "too far from" if c2 > 1 else "too close to"
    return (f"leg {k + 1} cannot reach p = {p.tolist()} (wrist {'+' if wrist > 0 else '-'}): the platform "
            f"joint is {side} the base joint (cos θ2 = {float(c2)!r}, outside [-1, 1])")


def inverse_measures(q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """|sin θ2| and |cos θ3| of the joint angles q (..., 5): 0 at an inverse singularity of the leg
    (the det of its chain Jacobian is −L1 b L3 sin θ2 cos θ3)."""
    return np.abs(np.sin(q[..., 1])), np.abs(np.cos(q[..., 2]))


def leg_fault(status: ArrayLike) -> tuple[int, str] | None:
    """(leg index, what is wrong with it) for the first leg whose status (per leg, LegStatus values) is
    not REACHABLE, or None if every leg is."""
    status = np.asarray(status).ravel()
    bad = np.flatnonzero(status != LegStatus.REACHABLE)
    if not bad.size:
        return None
    k = int(bad[0])
    return k, ("cannot reach the platform" if status[k] == LegStatus.UNREACHABLE else
               f"is singular ({INVERSE_SINGULARITY})")


def regular(ik: IKFlags) -> NDArray[np.bool_]:
    """(N,) True where every leg of an IK batch (kinematics.IKBatch) reaches the pose, none singularly."""
    return ik.ok & ~ik.singular.any(axis=1)


def require_regular(ik: IKFlags, P: FloatArray, where: Callable[[int], str], solve: Callable[[FloatArray], Any]
                    ) -> None:
    """UnreachableError at the first of the poses P (N, 3) that some leg cannot reach on the branches of
    their batch IK `ik` (kinematics.IKBatch), or reaches only singularly; `where(i)` names sample i,
    `solve(p)` (kinematics.inverse_kinematics, which imports this module) says why a leg cannot reach."""
    bad = ~ik.reachable | ik.singular
    if bad.any():
        i, k = np.argwhere(bad)[0]
        if ik.reachable[i, k]:
            raise UnreachableError(f"{where(i)}: leg {k + 1} is singular ({INVERSE_SINGULARITY}); the dynamics is "
                                   "undefined there")
        try:
            solve(P[i])
        except UnreachableError as exc:
            raise UnreachableError(f"{where(i)} leaves the workspace: {exc}") from None
        raise UnreachableError(f"{where(i)} leaves the workspace of the chosen branch of leg {k + 1}")


def parallel_singularity(kind: int) -> str:
    """The parallel singularity of closure column `kind` in words: which it is and what it means."""
    return f"parallel {PARALLEL_KINDS[kind]} singularity: {PARALLEL_MEANINGS[kind]}"


def require_clear_of_parallel(closure: FloatArray, where: Callable[[int], str]) -> None:
    """UnreachableError at the first sample of the closure measures (N, 2) near a parallel singularity;
    `where(i)` names sample i."""
    bad = ~(closure >= PARALLEL_SINGULAR_TOL)
    if bad.any():
        i, kind = np.argwhere(bad)[0]
        raise UnreachableError(f"{where(i)} is at a {parallel_singularity(kind)} (|det| = {closure[i, kind]:.3g} < "
                               f"{PARALLEL_SINGULAR_TOL:g}); torques are unbounded there")
