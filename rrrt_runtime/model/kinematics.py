"""Inverse and forward kinematics, Jacobian and singularity measures of the 3-RRRT robot.

Conventions (spec §2-4): joint vector q = (θ1..θ5) per leg, angles in radians in (−π, π];
branch signs per leg: elbow = +1 takes θ2 ≥ 0 (the default), wrist = +1 takes cos θ3 ≥ 0
(the thesis's only choice). The actuated angle θ1 this module takes and returns is the commanded
one, the encoder's reading: the joint's true angle is θ1 + theta1_offset of the leg (spec §13;
Geometry.theta1_offset, 0 by default). θ2..θ5 are true angles; the model's CasADi functions
(assembly) take true angles throughout (true_joints converts).

The kinematics is homogeneous in length: the generated functions see positions and geometry in
units of the robot's size (Geometry.scale), so squared and fourth powers of lengths neither
overflow nor underflow whatever the robot's unit, and results are scaled back.
"""
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import BRANCH_SHAPE, LEGS

from ..compute.batch import Batch
from ..core.types import FloatArray
from ..core.defaults import FK_MAX_ITER
from ..core.errors import ConvergenceError, InputError, Topic, UnreachableError, describe, finite_array, flag, instance
from ..core.tolerances import FK_DISTINCT, FK_SINGULAR, FK_TOL, INVERSE_SINGULAR_TOL, JACOBIAN_SINGULAR_COND
from . import assembly as model
from .feasibility import LegStatus, require_above_base, why_unreachable
from .robot import Robot


@dataclass(frozen=True)
class Branch:
    elbow: int
    wrist: int
    q: np.ndarray  # (5,) θ1..θ5, rad


@dataclass(frozen=True)
class LegSolution:
    leg: int  # 1, 2, 3
    branches: tuple  # of Branch, elbow + first, then wrist + before wrist −
    singular: bool  # two branches merge (stretched or folded leg, or |y_k| = L3)


@dataclass(frozen=True)
class IKSolution:
    p: np.ndarray
    legs: tuple  # of LegSolution

    @property
    def singular(self) -> bool:
        return any(leg.singular for leg in self.legs)

    def actuated(self, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1)) -> FloatArray:
        """θ1 of each leg for one branch combination (one of the 8 solutions of the thesis)."""
        elbow, wrist = as_signs("elbow", elbow), as_signs("wrist", wrist)
        return np.array([_pick(leg, e, w).q[0] for leg, e, w in zip(self.legs, elbow, wrist)])


def _pick(leg: LegSolution, elbow: float, wrist: float) -> Branch:
    for b in leg.branches:
        if b.elbow == elbow and b.wrist == wrist:
            return b
    raise InputError(f"leg {leg.leg} has no reachable branch elbow {int(elbow):+d}, wrist {int(wrist):+d}")


def as_pose(p: ArrayLike, what: str = "pose") -> FloatArray:
    """A position given to the API: three finite numbers (x, y, z), copied."""
    return _three(p, f"{what} must be three finite numbers (x, y, z)")


def _three(value: ArrayLike, expected: str) -> FloatArray:
    try:
        return finite_array("", value, (3,))
    except InputError:
        raise InputError(f"{expected}, got {describe(value)}") from None


def as_signs(what: str, value: ArrayLike) -> FloatArray:
    """Branch signs given to the API: one +1 or -1 per leg."""
    signs = finite_array(what, value, (LEGS,))
    if not set(signs.tolist()) <= {1.0, -1.0}:
        raise InputError(f"{what} must be one sign per leg, each +1 or -1, got {describe(value)}")
    return signs


def _count(what: str, value: object, least: int) -> int:
    """A whole number >= least given to the API."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise InputError(f"{what} must be a whole number >= {least}, got {describe(value)}")
    return int(value)


def _unit(robot: Robot) -> tuple[float, FloatArray]:
    """(s, geometry vector / s): the robot's size (Geometry ensures it is >= MIN_ROBOT_SIZE) and its
    geometry in units of it."""
    return robot.geometry.scaled()


def _wrap(angle: FloatArray) -> FloatArray:
    """Angles into (−π, π], as the IK gives them (an angle there is returned unchanged)."""
    return angle - 2 * np.pi * np.ceil((angle - np.pi) / (2 * np.pi))


def commanded_theta1(robot: Robot, theta1: FloatArray) -> FloatArray:
    """The commanded actuated angles (in (−π, π]) of true ones θ1 (..., 3): θ1 − theta1_offset."""
    offset = np.asarray(robot.geometry.theta1_offset)
    return _wrap(theta1 - offset) if offset.any() else theta1


def true_theta1(robot: Robot, theta1: FloatArray) -> FloatArray:
    """The true actuated angles of commanded ones θ1 (..., 3): θ1 + theta1_offset."""
    return theta1 + np.asarray(robot.geometry.theta1_offset)


def true_joints(robot: Robot, q: FloatArray) -> FloatArray:
    """Joint angles q (..., 3, 5) of the API (θ1 commanded) as the model's: θ1 true (a copy)."""
    q = np.array(q, dtype=float)
    q[..., 0] = true_theta1(robot, q[..., 0])
    return q


@cache
def _ik() -> Batch:
    return Batch(model.robot_ik(), shared=("geom", "branch"))


@cache
def _ik_batch() -> Batch:
    return Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"))


def inverse_kinematics(robot: Robot, p: ArrayLike, negative_cos3: bool = False, below_base: bool = False
                       ) -> "IKSolution":
    """Every branch of every leg at platform position p.

    Parameters
    ----------
    robot : Robot
        The robot.
    p : array_like, shape (3,)
        The platform position, in the robot's length unit.
    negative_cos3 : bool
        Also return the branches with cos θ3 < 0, which the thesis excludes.
    below_base : bool
        Also solve where p3 ≤ 0, the mirror assembly outside W+ (refused otherwise), as the
        thesis's own Table 2-6 does.

    Returns
    -------
    IKSolution
        Every reachable branch of every leg, and whether the pose is singular.

    Raises
    ------
    UnreachableError
        If some leg cannot reach p (naming the leg and why), or p is below the base.
    InputError
        If `robot` or `p` is malformed.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> sol = inverse_kinematics(preset("thesis-kinematics"), [0, 0, 0.495])  # every leg stretched
    >>> sol.singular, round(float(np.degrees(sol.actuated()[0])), 4)
    (True, 90.0)
    """
    instance("robot", robot, Robot)
    p = as_pose(p)
    if not flag("below_base", below_base):
        require_above_base(p)
    wrists = (1, -1) if flag("negative_cos3", negative_cos3) else (1,)
    combos = [(e, w) for w in wrists for e in (1, -1)]
    branch = np.array([[[e] * LEGS, [w] * LEGS] for e, w in combos])  # (n, 2, legs)
    s, geom = _unit(robot)
    solved = [[out[0] for out in _ik()(p[None] / s, geom, b)] for b in branch]  # (q, reach, status)
    legs = []
    for k in range(LEGS):
        branches, singular, reasons = [], False, []
        for (e, w), (q, reach, status) in zip(combos, solved):
            if status[k] >= LegStatus.REACHABLE:
                qk = q[k].copy()
                qk[0] = commanded_theta1(robot, q[:, 0])[k]
                branches.append(Branch(e, w, qk))
                singular |= bool(status[k] >= LegStatus.SINGULAR)
            elif e == 1:
                reasons.append(why_unreachable(robot, p, k, reach[k, 0], reach[k, 1], w))
        if not branches:
            raise UnreachableError("; ".join(reasons))
        legs.append(LegSolution(k + 1, tuple(branches), singular))
    return IKSolution(p, tuple(legs))


@dataclass(frozen=True)
class IKBatch:
    q: np.ndarray  # (N, 3, 5), NaN where unreachable
    reachable: np.ndarray  # (N, 3) bool
    singular: np.ndarray  # (N, 3) bool

    @property
    def ok(self) -> NDArray[np.bool_]:
        """(N,) True where every leg reaches the pose."""
        return self.reachable.all(axis=1)  # type: ignore[return-value]  # of a 2-D array: an array


def as_branch(branch: ArrayLike) -> FloatArray:
    """A 2x3 array of branch signs (elbow row, wrist row), each +1 or -1."""
    b = finite_array("branch (elbow and wrist sign of each leg)", branch, BRANCH_SHAPE)
    if not np.all(np.abs(b) == 1):
        raise InputError(f"branch must be 2x3 signs (elbow and wrist of each leg), each +1 or -1, got {b.tolist()}")
    return b


def inverse_kinematics_batch(robot: Robot, P: ArrayLike, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1),
                             threads: int | None = None, out: FloatArray | None = None) -> "IKBatch":
    """One branch of the IK for N poses; unreachable poses are marked, not fatal.

    Parameters
    ----------
    robot : Robot
        The robot.
    P : array_like, shape (N, 3)
        The platform positions, in the robot's length unit; NaN rows are unreachable.
    elbow, wrist : array_like, shape (3,)
        The branch of each leg: +1 or -1.
    threads : int, optional
        Threads to use (default RRRT_THREADS, else every CPU).
    out : ndarray, optional
        A C-contiguous float64 array of at least 18 values per pose (15 of q, 3 of the flags) to
        compute into instead of new memory, like a NumPy ufunc's out= (a buffer reused for the
        chunks of a long run saves the first touch of 144 bytes a pose); q is then a view of it,
        overwritten when it is used again. Not the poses' memory.

    Returns
    -------
    IKBatch
        q (N, 3, 5), NaN where unreachable, and per pose and leg whether it is reachable and singular.

    Raises
    ------
    InputError
        If the poses, the branch signs, `threads` or `out` are malformed.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> b = inverse_kinematics_batch(preset("thesis-kinematics"), [[0.06, 0.06, 0.3], [0, 0, 0.9]])
    >>> b.ok.tolist()
    [True, False]
    """
    try:
        P = np.asarray(P, dtype=float)  # no copy of a large array; NaN rows are marked unreachable
    except (TypeError, ValueError):
        raise InputError(f"poses must be an (N, 3) array of numbers, got {describe(P)}") from None
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"poses must be an (N, 3) array, got shape {P.shape}")
    instance("robot", robot, Robot)
    branch = np.array([as_signs("elbow", elbow), as_signs("wrist", wrist)])
    s, geom = _unit(robot)
    q, status = _ik_batch()(P, s, geom, branch, threads=threads, out=out)
    if any(robot.geometry.theta1_offset):
        q[..., 0] = commanded_theta1(robot, q[..., 0])
    return IKBatch(q, status >= LegStatus.REACHABLE, status >= LegStatus.SINGULAR)


@cache
def _fk_constraint() -> Batch:
    return Batch(model.robot_fk_constraint(), shared=("geom", "wrist"))


@dataclass(frozen=True)
class FKSolution:
    """One assembly mode, with unit-free singularity measures of that mode itself (its own θ1).

    direct: |det| of dF/dp with unit rows, in [0, 1]; 0 at a direct (FK) singularity, where the
    legs' constraint gradients are coplanar. inverse: min over legs of |dF_k/dθ1_k| / (L1 |dF_k/dp|)
    = |sin θ2 cos θ3|, in [0, 1]; 0 at an inverse singularity (a leg stretched or folded, or
    |y_k| = L3), where θ̇1 = J ṗ has no finite J.
    """

    p: np.ndarray  # (3,)
    residual: float  # max |F_k| / scale², at p
    iterations: int
    direct: float
    inverse: float

    @property
    def singular(self) -> bool:
        return not (self.direct > FK_SINGULAR and self.inverse > FK_SINGULAR)


@cache
def _fk_solver(budget: int) -> Batch:
    # About 10 µs a start: a second thread pays off from a few dozen starts.
    return Batch(model.fk_solve(budget), shared=("geom", "wrist", "max_iter"), samples_per_thread=32)


def _newton(robot: Robot, theta1: FloatArray, P0: ArrayLike, wrist: ArrayLike, max_iter: int
            ) -> tuple[FloatArray, FloatArray, NDArray[np.int_], FloatArray, FloatArray]:
    """Damped Newton on F(p, θ1) = 0 for M starts at once (rows of P0, θ1 (M, 3)), compiled
    (model.fk_solve: one call for every start and iteration).

    Returns (p, scaled residual, iterations, direct, inverse): the solutions and the unit-free
    singularity measures there (FKSolution). Each iteration takes the longest step 2^-k
    (k = 0..30) that lowers max |F|, so a start need not be close to converge; starts where F
    is undefined are first pulled towards the z axis. Works in units of the robot's size, where
    |F| is the scaled residual.
    """
    s, geom = _unit(robot)
    budget = model.FK_FOLD
    while budget < max_iter:
        budget *= model.FK_FOLD
    P, res, iters, direct, inverse = _fk_solver(max(budget, FK_MAX_ITER))(
        np.asarray(P0, dtype=float) / s, theta1, geom, np.asarray(wrist, dtype=float), float(max_iter))
    return P * s, res, iters.astype(int), direct, inverse


def as_angles(theta1: ArrayLike) -> FloatArray:
    """Actuated angles given to the API: three finite numbers (rad), copied."""
    return _three(theta1, "actuated angles must be three finite numbers")


def default_guess(robot: Robot) -> FloatArray:
    """The platform above the base, legs half folded: the assembly mode a user usually means."""
    g = robot.geometry
    return np.array([0.0, 0.0, 0.75 * min(a + b + c for a, b, c in zip(g.L1, g.L2, g.L3))])


def forward_kinematics(robot: Robot, theta1: ArrayLike, guess: ArrayLike | None = None, wrist: ArrayLike = (1, 1, 1),
                       max_iter: int = FK_MAX_ITER) -> "FKSolution":
    """Platform position for actuated angles θ1 (3,) rad, by Newton iteration from `guess`.

    Parameters
    ----------
    robot : Robot
        The robot.
    theta1 : array_like, shape (3,)
        The actuated angles, rad.
    guess : array_like, shape (3,), optional
        The start (default: default_guess, the platform above the base, legs half folded).
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.
    max_iter : int
        The most Newton iterations.

    Returns
    -------
    FKSolution
        The platform position, its residual, the iterations and the singularity measures.

    Raises
    ------
    ConvergenceError
        If Newton does not reach the residual tolerance from `guess`.
    InputError
        If an argument is malformed.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> robot = preset("thesis-kinematics")
    >>> theta1 = inverse_kinematics(robot, [0.06, 0.06, 0.3]).actuated()
    >>> np.round(forward_kinematics(robot, theta1, guess=[0.05, 0.05, 0.32]).p, 12).tolist()
    [0.06, 0.06, 0.3]
    """
    instance("robot", robot, Robot)
    theta1, wrist = as_angles(theta1), as_signs("wrist", wrist)
    guess = default_guess(robot) if guess is None else as_pose(guess, "guess")
    P, res, iters, direct, inverse = _newton(robot, true_theta1(robot, theta1)[None], guess[None], wrist,
                                             _count("max_iter", max_iter, 1))
    if not res[0] <= FK_TOL:
        raise ConvergenceError(
            f"forward kinematics did not converge from guess {guess.tolist()} for θ1 = "
            f"{np.degrees(theta1).round(6).tolist()} deg (scaled residual {res[0]:.3g} after {iters[0]} "
            "iterations): the angles may place no platform; try another guess, or search every "
            "assembly mode (forward_kinematics_all)", topic=Topic.FK_GUESS)
    return FKSolution(P[0], float(res[0]), int(iters[0]), float(direct[0]), float(inverse[0]))


def fk_starts(robot: Robot, starts_per_axis: int) -> FloatArray:
    """forward_kinematics_all's starts (M, 3): a grid filling the prism where every leg's sideways
    offset |y_k| < L3_k (F is defined there), z from -s to s (s = Geometry.reach)."""
    g = robot.geometry
    s = g.reach
    a = 2 * min(g.L3) / np.sqrt(3)
    xy = np.stack(np.meshgrid(*[np.linspace(-a, a, starts_per_axis)] * 2, indexing="ij"), -1).reshape(-1, 2)
    offsets = np.abs(xy @ np.array([[-np.sin(ph), np.cos(ph)] for ph in g.phi]).T)
    xy = xy[(offsets < np.array(g.L3)).all(axis=1)]
    z = np.linspace(-s, s, 2 * starts_per_axis + 1)
    return np.column_stack([np.tile(xy, (len(z), 1)), np.repeat(z, len(xy))])  # xy at each z in turn


def forward_kinematics_all(robot: Robot, theta1: ArrayLike, wrist: ArrayLike = (1, 1, 1), starts_per_axis: int = 6
                           ) -> list["FKSolution"]:
    """Every assembly mode Newton finds from a grid of starts around the robot, each verified.

    Parameters
    ----------
    robot : Robot
        The robot.
    theta1 : array_like, shape (3,)
        The actuated angles, rad.
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.
    starts_per_axis : int
        Starts per axis of the grid (fk_starts), at least 2.

    Returns
    -------
    list of FKSolution
        Highest platform first; empty if the angles reach no pose.

    Raises
    ------
    InputError
        If an argument is malformed.
    """
    instance("robot", robot, Robot)
    theta1, wrist = as_angles(theta1), as_signs("wrist", wrist)
    starts = fk_starts(robot, _count("starts_per_axis", starts_per_axis, 2))
    s = robot.geometry.reach
    P, res, iters, direct, inverse = _newton(robot, np.repeat(true_theta1(robot, theta1)[None], len(starts), 0), starts,
                                             wrist, FK_MAX_ITER)
    ok = res <= FK_TOL
    P, res, iters, direct, inverse = P[ok], res[ok], iters[ok], direct[ok], inverse[ok]
    found: list[FKSolution] = []
    # Highest first; each mode found takes along every later solution within FK_DISTINCT of it.
    left = np.argsort(-P[:, 2], kind="stable")
    while left.size:
        i = left[0]
        found.append(FKSolution(P[i], float(res[i]), int(iters[i]), float(direct[i]), float(inverse[i])))
        left = left[np.linalg.norm(P[left] - P[i], axis=1) > FK_DISTINCT * s]
    return found


def forward_kinematics_trajectory(robot: Robot, theta1: ArrayLike, p0: ArrayLike, wrist: ArrayLike = (1, 1, 1),
                                  steps: int = 3) -> FloatArray:
    """Platform positions along actuated-angle samples θ1 (N, 3), each started from the previous one.

    Samples where a few plain Newton steps do not converge are solved again by damped Newton.

    Parameters
    ----------
    robot : Robot
        The robot.
    theta1 : array_like, shape (N, 3)
        The actuated-angle samples, rad.
    p0 : array_like, shape (3,)
        The solution (or a close guess) for the first sample.
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.
    steps : int
        Plain Newton steps per sample, at least 1.

    Returns
    -------
    ndarray, shape (N, 3)
        The platform positions.

    Raises
    ------
    ConvergenceError
        If damped Newton too loses track at some sample.
    InputError
        If an argument is malformed.
    """
    instance("robot", robot, Robot)
    theta1 = finite_array("actuated-angle samples θ1 (rad)", theta1, (None, LEGS))
    wrist, steps = as_signs("wrist", wrist), _count("steps", steps, 1)
    s, geom = _unit(robot)
    true = true_theta1(robot, theta1)
    P, F = _tracker(steps).scan(as_pose(p0, "p0") / s, true, geom, np.asarray(wrist, dtype=float))
    P = P * s
    res = np.abs(F).max(axis=1)  # F in units of the robot's size: the scaled residual
    for i in np.flatnonzero(~(res <= FK_TOL)):
        start = P[i - 1] if i > 0 else as_pose(p0, "p0")
        Pi, ri, *_ = _newton(robot, true[i][None], start[None], wrist, FK_MAX_ITER)
        if not ri[0] <= FK_TOL:
            raise ConvergenceError(f"forward kinematics lost track at sample {i + 1} of {len(theta1)} (θ1 = "
                                   f"{np.degrees(theta1[i]).round(6).tolist()} deg)")
        P[i] = Pi[0]
    return P


@cache
def _tracker(steps: int) -> Batch:
    # Each sample's solution is the next one's start, in one compiled call (Batch.scan).
    return Batch(model.fk_newton(steps), shared=("p0", "geom", "wrist"), sequential=True)


@dataclass(frozen=True)
class JacobianReport:
    J: np.ndarray  # (3, 3): θ̇1 = J ṗ (rad per length unit)
    det_direct: float  # det dF/dp (length³; over- or underflows for robots far from unit size)
    det_inverse: float  # Π dF_k/dθ1_k (length⁶; likewise): zero at an inverse (IK) singularity
    cond: float  # 2-norm condition number of J, inf at an inverse singularity

    @property
    def singular(self) -> bool:
        return not np.isfinite(self.cond) or self.cond > JACOBIAN_SINGULAR_COND


def jacobian(robot: Robot, p: ArrayLike, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1)
             ) -> "JacobianReport":
    """Jacobian from platform velocity to actuated-joint velocity, and singularity measures at p.

    Parameters
    ----------
    robot : Robot
        The robot.
    p : array_like, shape (3,)
        The platform position, in the robot's length unit.
    elbow, wrist : array_like, shape (3,)
        The branch of each leg: +1 or -1.

    Returns
    -------
    JacobianReport
        J (3, 3) with θ̇1 = J ṗ, the direct and inverse determinants and J's condition number.

    Raises
    ------
    UnreachableError
        If some leg cannot reach p.
    InputError
        If an argument is malformed, or the branch is not reachable at p.
    """
    elbow, wrist = as_signs("elbow", elbow), as_signs("wrist", wrist)
    sol = inverse_kinematics(robot, p, negative_cos3=bool(np.any(wrist < 0)))
    theta1 = true_theta1(robot, sol.actuated(elbow, wrist))
    wrist = np.asarray(wrist, dtype=float)
    s, geom = _unit(robot)
    _, dF_dp, dF_dt = _fk_constraint()(sol.p[None] / s, theta1, geom, wrist)
    dF_dp, dF_dt = dF_dp[0], dF_dt[0]  # in units of the robot's size: dF/dp / s, dF/dθ1 / s²
    if np.min(np.abs(dF_dt)) <= INVERSE_SINGULAR_TOL:
        J, cond = np.full((3, 3), np.inf), np.inf
    else:
        J = -dF_dp / dF_dt[:, None] / s
        cond = float(np.linalg.cond(J))
    with np.errstate(over="ignore", under="ignore"):
        s = np.float64(s)  # NumPy under- and overflow, not OverflowError
        return JacobianReport(J, float(np.linalg.det(dF_dp) * s ** 3), float(np.prod(dF_dt) * s ** 6), cond)
