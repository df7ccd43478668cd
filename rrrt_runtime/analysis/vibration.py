"""Natural frequencies of the platform (spec §12): small oscillations about a pose p,

    K_x v = ω² M_x v,    f = ω / 2π (Hz),

with K_x = C⁻¹ the task-space stiffness of structure.compliance (the links as Euler–Bernoulli beams
and the actuated joints as torsional springs, spec §10) and M_x the closed chain's task-space mass
matrix, T = ½ ṗᵀ M_x ṗ. M_x comes from the inverse dynamics' dependence on the platform acceleration
(forward.mass_matrix_function: M = Jᵀ ∂τ/∂p̈, which at ṗ = 0 is the kinetic energy's Hessian, since
the drives' power τᵀ θ̇1 = ṗᵀ Jᵀ τ balances dT/dt), plus the rotors through the gear: a rotor of
inertia J_m turns at n θ̇1, so it adds n² J_m Jᵀ J. Friction, which damps, does not enter the
undamped frequencies. Nor does gravity (spec §12: K_x is the elastic stiffness alone): the curvature
of the links' potential energy, their centres moving non-linearly with p, is tens of N/m on
thesis-dynamics against K_x's 1e4 to 1e5 N/m (at (0.2, 0, 1) it would move the frequencies by < 0.1 %).

The links' distributed mass enters M_x only through their rigid motion (a lumped model): the links'
own bending modes are not part of it (LUMPED_NOTE, wherever the frequencies are reported).
"""
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..core.errors import InputError, RRRTError, Topic, finite_array, instance
from ..core.tolerances import PARALLEL_SINGULAR_TOL
from ..model import kinematics as kin
from ..model.dynamics import N_PARAMS, parameter_vector
from ..model.feasibility import INVERSE_SINGULARITY, parallel_singularity
from ..model.robot import Robot
from ..model.trajectory import Trajectory
from .forward import mass_matrix_function, require_positive_definite
from .structure import compliance, require_regular

#: How the frequencies are to be read, said wherever they are reported (spec §12).
LUMPED_NOTE = ("lumped model: the links' distributed mass enters only through their rigid motion, so the links' "
               "own vibration modes are not included")


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no truth value
class Modes:
    """The platform's natural frequencies at one pose, lowest first (a lumped model: LUMPED_NOTE)."""

    p: np.ndarray  # (3,) m
    frequencies: np.ndarray  # (3,) Hz, ascending
    directions: np.ndarray  # (3, 3) column i: mode i's unit direction in the base frame
    stiffness: np.ndarray  # (3, 3) K_x, N/m
    mass_matrix: np.ndarray  # (3, 3) M_x, kg


@cache
def task_space_function() -> ca.Function:
    """(p, params, branch 2x3, k_theta, rotor) -> K, M, closure at rest: the rigid-link stiffness
    K_x = k_θ Jᵀ J (N/m), the mass matrix M_x (kg) with the rotors' `rotor` = n² J_m (kg m²) through
    Jᵀ J, symmetric, and the closure measures; every input symbolic, so a design's derivatives of K_x
    and M_x come from CasADi."""
    p, params, branch = ca.SX.sym("p", 3), ca.SX.sym("params", N_PARAMS), ca.SX.sym("branch", 2, 3)
    k_theta, rotor = ca.SX.sym("k_theta"), ca.SX.sym("rotor")
    M, _, _, _, J, closure = mass_matrix_function()(p, ca.DM.zeros(3), params, branch)
    M = M + rotor * J.T @ J
    return ca.Function("rrrt_task_space_matrices", [p, params, branch, k_theta, rotor],
                       [k_theta * J.T @ J, (M + M.T) / 2, closure], ["p", "params", "branch", "k_theta", "rotor"],
                       ["K", "M", "closure"])


def rotor_inertia(robot: Robot) -> float:
    """n² J_m of the robot's drive, kg m² (0 without a drive): the rotor's inertia seen at the joint."""
    return 0.0 if robot.drive is None else robot.drive.gear_ratio ** 2 * robot.drive.rotor_inertia


def _mass_matrices(robot: Robot, P: np.ndarray, branch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M_x (N, 3, 3), kg, and the closure measures (N, 2) at the positions P (N, 3)."""
    n = len(P)
    _, M, closure = (np.asarray(out) for out in task_space_function().map(n)(
        P.T, parameter_vector(robot), branch, 0.0, rotor_inertia(robot)))
    return M.reshape(3, n, 3).transpose(1, 0, 2), closure.T


def _solve(K: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (N, 3) Hz ascending and unit directions (N, 3, 3) as columns of K v = ω² M v, from
    the Cholesky factor of M (K and M symmetric positive definite)."""
    L = np.linalg.cholesky(M)
    A = np.linalg.solve(L, np.linalg.solve(L, K).transpose(0, 2, 1))  # L⁻¹ K L⁻ᵀ
    w, U = np.linalg.eigh((A + A.transpose(0, 2, 1)) / 2)
    V = np.linalg.solve(L.transpose(0, 2, 1), U)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    # One sign per mode: its largest component positive.
    largest = np.take_along_axis(V, np.abs(V).argmax(axis=1)[:, None, :], axis=1)
    return np.sqrt(np.maximum(w, 0.0)) / (2 * np.pi), V * np.sign(largest)


def _analyse(robot: Robot, P: np.ndarray, elbow: ArrayLike, wrist: ArrayLike,
             what: Callable[[int], str]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(frequencies, directions, K, M) at the positions P (N, 3): each checked as `what(i)` says."""
    instance("robot", robot, Robot)
    elbow, wrist = kin.as_signs("elbow", elbow), kin.as_signs("wrist", wrist)
    parameter_vector(robot)  # InputError before any work for a robot without masses
    stiffnesses = []
    for i, p in enumerate(P):
        try:
            stiffnesses.append(require_regular(compliance(robot, p, elbow, wrist)).stiffness)
        except RRRTError as exc:
            if len(P) == 1:
                raise
            raise type(exc)(f"{what(i)}: {exc}", topic=exc.topic) from None
    K = np.array(stiffnesses)
    singular = kin.inverse_kinematics_batch(robot, P, elbow, wrist).singular
    M, closure = _mass_matrices(robot, P, np.array([elbow, wrist]))
    for i in range(len(P)):
        if singular[i].any():
            raise RRRTError(f"{what(i)}: leg {int(np.argmax(singular[i])) + 1} is singular ({INVERSE_SINGULARITY}): "
                            "its joint rates, and so the mass matrix, are unbounded there", topic=Topic.SINGULAR)
        if not (closure[i] >= PARALLEL_SINGULAR_TOL).all():
            kind = int(np.argmin(closure[i]))
            raise RRRTError(f"{what(i)} is at a {parallel_singularity(kind)} (|det| = {closure[i, kind]:.3g} < "
                            f"{PARALLEL_SINGULAR_TOL:g}); the platform's mass matrix is unbounded there",
                            topic=Topic.SINGULAR)
        require_positive_definite(robot, M[i], what(i), "some direction has no inertia, so its frequency is "
                                  "unbounded; the natural frequencies")
    return (*_solve((K + K.transpose(0, 2, 1)) / 2, M), K, M)


def modes(robot: Robot, p: ArrayLike, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1)) -> "Modes":
    """The platform's natural frequencies and unit mode directions at position p: K_x v = ω² M_x v
    (the module docstring says how K_x and M_x are obtained; a lumped model, LUMPED_NOTE).

    Parameters
    ----------
    robot : Robot
        The robot, SI, with [masses] and [stiffness]; with [sections] and [material] its links are
        elastic beams, without them rigid (then K_x = Jᵀ k J).
    p : array_like, shape (3,)
        The platform position, m.
    elbow, wrist : array_like, shape (3,)
        The branch of each leg: +1 or -1.

    Returns
    -------
    Modes
        The frequencies (Hz, lowest first), their unit directions (base frame), K_x and M_x.

    Raises
    ------
    InputError
        If an argument is malformed, or the robot has no masses or no stiffness, or its mass matrix at
        p is not positive definite.
    UnreachableError
        If some leg cannot reach p (or p lies below the base).
    RRRTError
        If p is a singular pose (topic Topic.SINGULAR).

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> m = modes(preset("thesis-dynamics"), [0.2, 0.0, 1.0])
    >>> m.frequencies.shape, bool((np.diff(m.frequencies) >= 0).all())
    ((3,), True)
    """
    pose = kin.as_pose(p)
    f, V, K, M = _analyse(robot, pose[None], elbow, wrist, lambda _: f"p = {pose.tolist()} m")
    return Modes(pose, f[0], V[0], K[0], M[0])


def lowest_frequency(robot: Robot, points: ArrayLike | Trajectory, elbow: ArrayLike = (1, 1, 1),
                     wrist: ArrayLike = (1, 1, 1)) -> float:
    """The least natural frequency of the platform over many positions: what a design's frequency
    objective or constraint takes over a region's samples or along a motion. The mass matrices are
    evaluated in one batch.

    Parameters
    ----------
    robot : Robot
        The robot, as for `modes`.
    points : array_like, shape (N, 3), or Trajectory
        The platform positions, m (a Trajectory: its poses).
    elbow, wrist : array_like, shape (3,)
        The branch of each leg: +1 or -1.

    Returns
    -------
    float
        The least of the lowest frequencies at the points, Hz.

    Raises
    ------
    InputError, UnreachableError, RRRTError
        As `modes`, naming the first point at fault; InputError also for no points.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> robot = preset("thesis-dynamics")
    >>> points = [[0.2, 0.0, 1.0], [0.0, 0.1, 0.9]]
    >>> least = min(modes(robot, p).frequencies[0] for p in points)
    >>> bool(abs(lowest_frequency(robot, points) / least - 1) < 1e-12)
    True
    """
    return float(frequencies_at(robot, points, elbow, wrist)[0][:, 0].min())


def frequencies_at(robot: Robot, points: ArrayLike | Trajectory, elbow: ArrayLike = (1, 1, 1),
                   wrist: ArrayLike = (1, 1, 1)) -> tuple[np.ndarray, np.ndarray]:
    """The natural frequencies and unit mode directions at many positions, in one batch.

    Parameters
    ----------
    robot, points, elbow, wrist
        As for `lowest_frequency`.

    Returns
    -------
    frequencies : ndarray, shape (N, 3)
        Hz, each row ascending.
    directions : ndarray, shape (N, 3, 3)
        Column i of entry n: mode i's unit direction at point n (base frame).

    Raises
    ------
    InputError, UnreachableError, RRRTError
        As `lowest_frequency`.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> f, V = frequencies_at(preset("thesis-dynamics"), [[0.2, 0.0, 1.0]])
    >>> f.shape, V.shape
    ((1, 3), (1, 3, 3))
    """
    if isinstance(points, Trajectory):
        points = points.p
    P = finite_array("points (platform positions, N x 3, m)", points, (None, 3))
    if not len(P):
        raise InputError("points is empty: expected at least one platform position (N x 3, m)")
    f, V, _, _ = _analyse(robot, P, elbow, wrist, lambda i: f"point {i + 1} of {len(P)} (p = {P[i].tolist()} m)")
    return f, V
