"""Kinematic calibration (spec §11, §13): the per-leg geometry ξ from platform positions measured at
commanded actuated angles, and the measurement poses that determine it best.

Model: p(θ1; ξ) closes F(p, θ1; ξ) = 0 (analysis.accuracy's closure, the true actuated angle of leg
k being θ1_k + theta1_offset_k). The objective is Σ_i ‖(p_i,measured − p(θ1_i; ξ)) / σ‖², σ per axis;
its Jacobian is exact, by implicit differentiation: ∂p/∂ξ = −(∂F/∂p)⁻¹ ∂F/∂ξ.

Scaling and identifiability: the σ-weighted Jacobian J (3N × k, k parameters asked) is used with its
columns scaled to unit norm, J D (D = diag(1/‖J_j‖)), so that its singular values compare
parameters of different units. Directions whose singular value is below IDENTIFIABLE_RCOND of the
largest do not change the positions (to rounding): R_k and r_k moving together is one on every leg
(only r_k − R_k enters the kinematics). The Levenberg–Marquardt step is the minimum-norm one in the
column-scaled parameters D⁻¹ξ, taken in the identifiable subspace only, so each unidentifiable
combination of the scaled parameters keeps its starting (nominal) value: for R_k and r_k, whose
columns are opposite and so scaled alike, R_k + r_k is held and r_k − R_k identified.

Standard errors: Cov = s² D V_r Σ_r⁻² V_rᵀ D (the pseudo-inverse of (J D)ᵀ(J D) on the identifiable
subspace), s² = χ² / (3N − rank): (Jᵀ W J)⁻¹ scaled by the residual variance. Those of R_k and r_k
alone hold with R_k + r_k fixed; that of r_k − R_k does not depend on the choice.

Pose planning: the observability index O1 of Sun and Hollerbach (2008; Borm and Menq's),
(σ_1 ⋯ σ_r)^(1/r) / √n over the r identifiable singular values of the scaled Jacobian of n poses,
maximised (D-optimality: it maximises det JᵀWJ on the identifiable subspace, whatever the column
scaling) over a grid of candidate poses in W+ by a greedy choice and then Fedorov's exchange
algorithm (swap a chosen pose for a candidate while that raises the determinant).
"""
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import LEGS

from ..analysis import accuracy as acc
from ..analysis.workspace import box_points, measures
from ..core import defaults
from ..core.errors import ConvergenceError, InputError, RRRTError, Topic, count, finite_array, finite_number, instance
from ..core.tolerances import (CALIBRATION_DAMPING, CALIBRATION_FLOOR, CALIBRATION_MAX_DAMPING, CALIBRATION_TOL,
                               IDENTIFIABLE_RCOND, PLAN_GAIN_TOL, PLAN_RIDGE)
from ..core.csvfile import header, read_columns
from ..core.types import FloatArray, StrPath
from ..model import kinematics as kin
from ..model.robot import Robot
from .leastsq import covariance, scaled_svd

#: The parameters ξ, leg-major (analysis.accuracy's names): L1_1, L2_1, ..., theta1_offset_3.
PARAMETERS = acc.PARAMETERS


def is_angle(name: str) -> bool:
    """Whether parameter `name` (of PARAMETERS) is an angle, in rad (phi_k, theta1_offset_k), not a length."""
    return name.startswith(("phi_", "theta1_offset_"))


def check_parameters(parameters: Sequence[str] | None) -> tuple[str, ...]:
    """The parameter names to identify, in PARAMETERS' order (None: every one); a leg parameter's
    name without its leg (L1, phi, ...) names it on every leg. InputError for an unknown or
    repeated name, or none."""
    if parameters is None:
        return PARAMETERS
    if isinstance(parameters, str) or not isinstance(parameters, Sequence):
        raise InputError(f"parameters must be a list of names ({', '.join(PARAMETERS)}), got {parameters!r}")
    names: list[str] = []
    for name in parameters:
        legs = [f"{name}_{k + 1}" for k in range(LEGS)] if name in acc.LEG_PARAMETERS else [name]
        for leg in legs:
            if leg not in PARAMETERS:
                raise InputError(f"unknown parameter {name!r}; expected one of {', '.join(PARAMETERS)}, or one of "
                                 f"{', '.join(acc.LEG_PARAMETERS)} for every leg's")
            if leg in names:
                raise InputError(f"parameter {leg!r} is named twice; name each parameter once")
            names.append(leg)
    if not names:
        raise InputError("no parameters to identify; name at least one, or none for all of them")
    return tuple(name for name in PARAMETERS if name in names)


def check_sigma(sigma: ArrayLike | None) -> FloatArray:
    """The measurement standard deviations per axis (3,), > 0 (None: CALIBRATION_SIGMA on every axis)."""
    if sigma is None:
        return np.full(3, defaults.CALIBRATION_SIGMA)
    s = finite_array("sigma (measurement standard deviation per axis x, y, z)", sigma, (3,))
    if not np.all(s > 0):
        raise InputError(f"sigma must be > 0 on every axis (a standard deviation of the measurements), got "
                         f"{s.tolist()}")
    return s


def _check_measurements(theta1: ArrayLike, p_measured: ArrayLike, unknowns: int) -> tuple[FloatArray, FloatArray]:
    theta = finite_array("commanded actuated angles theta1 (N, 3), rad", theta1, (None, 3))
    p = finite_array("measured positions p (N, 3)", p_measured, (None, 3))
    if len(theta) != len(p):
        raise InputError(f"{len(theta)} rows of commanded angles but {len(p)} measured positions; expected one "
                         "position per row of angles")
    wide = np.flatnonzero(np.any(np.abs(theta) > 2 * np.pi, axis=1))
    if wide.size:  # no actuated angle needs more than a turn: these are degrees
        raise InputError(f"the commanded angles of measurement(s) {_rows(wide)} exceed 2π in magnitude (up to "
                         f"{np.abs(theta[wide]).max():.6g}): expected radians, not degrees (multiply degrees by "
                         "π/180)")
    if 3 * len(p) <= unknowns:
        raise InputError(f"{len(p)} measurement(s) give {3 * len(p)} coordinates, too few for {unknowns} parameters: "
                         f"expected more coordinates than parameters (at least {unknowns // 3 + 1} measurements), so "
                         "that the residual variance and the standard errors are defined")
    return theta, p


#: The columns of a measurement file and of a pose plan: the commanded angles, the platform position.
COLUMNS = (("theta1_1", "rad"), ("theta1_2", "rad"), ("theta1_3", "rad"), ("x", "m"), ("y", "m"), ("z", "m"))


def read_measurements(path: StrPath) -> tuple[FloatArray, FloatArray]:
    """(theta1 (N, 3), p (N, 3)) of a measurement file: a CSV with the columns COLUMNS (in any
    order, among others; core.csvfile's conventions), the angles commanded (rad), the positions
    measured (the robot's length unit, m for an SI robot).

    Parameters
    ----------
    path : str or path-like
        The CSV file.

    Returns
    -------
    theta1, p : ndarray, shape (N, 3)
        The commanded angles and the measured positions.

    Raises
    ------
    InputError
        If the file cannot be read, misses a column, or holds a value that is not a finite number.
    """
    data = read_columns(path, "measurement file", COLUMNS, timed=False, least=1)
    return data[:, :3], data[:, 3:]


def poses_csv(theta1: ArrayLike, p: ArrayLike, comment: str = "") -> str:
    """The text of a CSV with the columns COLUMNS (read_measurements reads it), '#' comment lines first."""
    rows = np.column_stack([np.asarray(theta1, dtype=float), np.asarray(p, dtype=float)])
    lines = [f"# {line}" for line in comment.splitlines()] + [header(COLUMNS)]
    return "\n".join(lines + [",".join(repr(float(v)) for v in row) for row in rows]) + "\n"


@dataclass(frozen=True)
class Unidentifiable:
    """A combination of the parameters that the measurements cannot determine.

    direction: {name: coefficient} of a change of ξ that leaves every modelled position unchanged
    (to IDENTIFIABLE_RCOND), its largest coefficient 1; held: {name: coefficient} of the linear
    function of ξ that keeps its starting value (the LM step has no component along the direction
    in the column-scaled parameters); singular_value: its scaled singular value relative to the largest.
    """

    direction: dict[str, float]
    held: dict[str, float]
    singular_value: float

    def describe(self) -> str:
        """The combination held, as text: 'R_1 + r_1'."""
        return combination(self.held)


def combination(coefficients: dict[str, float]) -> str:
    """{name: c} as 'a + 0.5 b − c' (coefficients 1 and −1 shown by their sign alone)."""
    text = ""
    for name, c in coefficients.items():
        size = "" if np.isclose(abs(c), 1.0) else f"{abs(c):.4g} "
        text += (("−" if c < 0 else "") if not text else (" − " if c < 0 else " + ")) + size + name
    return text


@dataclass(frozen=True)
class Calibration:
    """The result of calibrate (lengths in the robot's unit, angles in rad).

    parameters: the names identified; start, xi: ξ (21) before and after (every parameter, those not
    identified at their start); std_error (k) and covariance (k, k) of the identified ones;
    singular_values (k) of the column-scaled, σ-weighted identification Jacobian at the optimum,
    rank of it and the unidentifiable combinations; sigma (3); theta1, p_measured, p_before (the
    starting robot's positions), p_after (the calibrated model's) (N, 3); chi2 (at the optimum), dof
    (3N − rank), iterations (LM steps accepted).
    """

    parameters: tuple[str, ...]
    start: np.ndarray
    xi: np.ndarray
    std_error: np.ndarray
    covariance: np.ndarray
    singular_values: np.ndarray
    rank: int
    unidentifiable: tuple[Unidentifiable, ...]
    sigma: np.ndarray
    theta1: np.ndarray
    p_measured: np.ndarray
    p_before: np.ndarray
    p_after: np.ndarray
    chi2: float
    dof: int
    iterations: int

    @property
    def estimates(self) -> dict[str, float]:
        """{name: identified value} of the parameters identified."""
        return {name: float(self.xi[PARAMETERS.index(name)]) for name in self.parameters}

    @property
    def residual_variance(self) -> float:
        """χ² / dof: about 1 when the model fits to the stated σ."""
        return self.chi2 / self.dof

    def residuals(self, after: bool = True) -> FloatArray:
        """p_measured − the model's positions (N, 3), after calibration or (after=False) before."""
        return self.p_measured - (self.p_after if after else self.p_before)

    def rms(self, after: bool = True) -> float:
        """Root mean square of the position errors' norms."""
        return float(np.sqrt(np.mean(np.sum(self.residuals(after) ** 2, axis=1))))

    def max(self, after: bool = True) -> float:
        """The largest position error's norm."""
        return float(np.max(np.linalg.norm(self.residuals(after), axis=1)))

    def estimate_of(self, coefficients: dict[str, float]) -> tuple[float, float]:
        """(value, standard error) of a linear combination {name: c} of the identified parameters,
        such as {"r_1": 1, "R_1": -1}."""
        unknown = set(coefficients) - set(self.parameters)
        if unknown:
            raise InputError(f"{sorted(unknown)[0]} was not identified; expected names of {', '.join(self.parameters)}")
        c = np.array([coefficients.get(name, 0.0) for name in self.parameters])
        return float(c @ self.xi[[PARAMETERS.index(name) for name in self.parameters]]), \
            float(np.sqrt(c @ self.covariance @ c))

    def differences(self) -> dict[str, dict[str, float]]:
        """{'r_k - R_k': {name: coefficient}} of every leg whose R_k and r_k were both identified: the
        combination that enters the kinematics (spec §13), identifiable whatever the gauge."""
        return {f"r_{k} - R_{k}": {f"r_{k}": 1.0, f"R_{k}": -1.0} for k in range(1, LEGS + 1)
                if {f"r_{k}", f"R_{k}"} <= set(self.parameters)}

    def robot(self, robot: Robot) -> Robot:
        """`robot` with the calibrated per-leg geometry and encoder offsets."""
        instance("robot", robot, Robot)
        xi = self.xi.reshape(-1, len(acc.LEG_PARAMETERS))
        return robot.with_geometry(**{name: tuple(float(v) for v in xi[:, i])
                                      for i, name in enumerate(acc.LEG_PARAMETERS)})


def _weighted_jacobian(p: FloatArray, theta: FloatArray, xi: FloatArray, wrist: FloatArray, columns: list[int],
                       sigma: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """σ-weighted ∂p/∂ξ of the columns, rows stacked point-major (3N, k), and where it is regular."""
    S, _, _, ok = acc.parameter_sensitivity(p, theta, xi, wrist)
    return (S[:, :, columns] / sigma[None, :, None]).reshape(-1, len(columns)), ok


def _rref(A: FloatArray) -> FloatArray:
    """The reduced row echelon form of A (partial pivoting): a sparse basis of A's row space."""
    A = A.copy()
    row = 0
    for col in range(A.shape[1]):
        if row == len(A):
            break
        pivot = row + int(np.argmax(np.abs(A[row:, col])))
        if abs(A[pivot, col]) <= IDENTIFIABLE_RCOND:
            continue
        A[[row, pivot]] = A[[pivot, row]]
        A[row] /= A[row, col]
        others = np.arange(len(A)) != row
        A[others] -= np.outer(A[others, col], A[row])
        row += 1
    return A


def _named(names: Sequence[str], v: FloatArray) -> dict[str, float]:
    """{name: coefficient} of v scaled to a largest coefficient of 1 (its sign kept), tiny ones dropped."""
    v = v / v[np.argmax(np.abs(v))]
    return {name: float(c) for name, c in zip(names, v) if abs(c) > IDENTIFIABLE_RCOND ** 0.5}


def _unidentifiable(names: Sequence[str], D: FloatArray, s: FloatArray, Vt: FloatArray, rank: int
                    ) -> tuple[Unidentifiable, ...]:
    null = _rref(Vt[rank:])  # a sparse basis of the null space (from positions: R_k + r_k on every leg)
    # ‖J D v‖ / ‖v‖ of each basis vector v, from its coordinates in the singular vectors
    values = np.sqrt(np.sum((null @ Vt[rank:].T) ** 2 * s[rank:] ** 2, axis=1)) / np.linalg.norm(null, axis=1)
    return tuple(Unidentifiable(_named(names, v * D), _named(names, v / D), float(sv / s[0]))
                 for v, sv in zip(null, values))


def calibrate(robot: Robot, theta1: ArrayLike, p_measured: ArrayLike, sigma: ArrayLike | None = None,
              parameters: Sequence[str] | None = None, wrist: ArrayLike = (1, 1, 1),
              max_iter: int = defaults.CALIBRATION_MAX_ITER) -> Calibration:
    """Identify the per-leg geometry ξ (spec §11) from platform positions measured at commanded
    actuated angles, by Levenberg–Marquardt with the model's exact Jacobian.

    Parameters
    ----------
    robot : Robot
        The robot as described (its ξ is the start; every parameter not identified keeps its value).
    theta1 : array_like, shape (N, 3)
        The commanded actuated angles of each measurement, rad.
    p_measured : array_like, shape (N, 3)
        The measured platform positions, in the robot's length unit and base frame.
    sigma : array_like, shape (3,), optional
        The measurements' standard deviation per axis (default CALIBRATION_SIGMA, 10 µm in m, on
        every axis); it weights the axes and sets the scale of χ².
    parameters : sequence of str, optional
        The names of the parameters to identify (PARAMETERS; default all 21).
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.
    max_iter : int
        The most LM iterations.

    Returns
    -------
    Calibration
        The identified values, standard errors, the identification Jacobian's singular values and
        unidentifiable combinations, and the positions before and after.

    Raises
    ------
    InputError
        If an argument is malformed, or there are no more coordinates than parameters.
    ConvergenceError
        If the starting robot places no platform near a measured position, or LM does not converge.
    RRRTError
        If a measurement lies at a direct singularity of the starting robot.

    Examples
    --------
    >>> import rrrt_runtime as rrrt
    >>> robot = rrrt.preset("thesis-dynamics")
    >>> P = np.array([[0.1 * np.cos(a), 0.1 * np.sin(a), z] for a in np.linspace(0, 6, 8) for z in (0.8, 1.0)])
    >>> theta1 = rrrt.inverse_kinematics_batch(robot, P).q[:, :, 0]
    >>> result = rrrt.calibrate(robot, theta1, P, parameters=["L1_1", "L3_2"])
    >>> bool(result.rms() < 1e-12), result.rank
    (True, 2)
    """
    instance("robot", robot, Robot)
    names = check_parameters(parameters)
    theta, p = _check_measurements(theta1, p_measured, len(names))
    sigma_, wrist_ = check_sigma(sigma), kin.as_signs("wrist", wrist)
    max_iter = count("max_iter", max_iter, 1)
    columns = [PARAMETERS.index(name) for name in names]
    start = acc.nominal(robot)
    xi = start.copy()
    model, closed = acc.closure_fk(robot, theta, xi, p, wrist_)
    if not closed.all():
        rows = np.flatnonzero(~closed)
        raise ConvergenceError(f"the robot as described places no platform near measurement(s) {_rows(rows)} (their "
                               "commanded angles, from the measured position): expected measurements of this robot, "
                               "its angles in rad and positions in its length unit and base frame")
    before = model.copy()

    def weighted(q: FloatArray) -> FloatArray:
        return ((p - q) / sigma_).ravel()

    r = weighted(model)
    chi2, lam, nu, accepted = float(r @ r), CALIBRATION_DAMPING, 2.0, 0
    for _ in range(max_iter):
        J, regular = _weighted_jacobian(model, theta, xi, wrist_, columns, sigma_)
        if not regular.all():
            raise RRRTError(f"measurement(s) {_rows(np.flatnonzero(~regular))} lie at a direct singularity of the "
                            "model (∂F/∂p singular): the platform position does not determine the parameters there; "
                            "leave them out", topic=Topic.SINGULAR)
        D, U, s, Vt, rank = scaled_svd(J)
        g = U[:, :rank].T @ r
        while True:
            delta = Vt[:rank].T @ (s[:rank] * g / (s[:rank] ** 2 + lam))
            step = np.zeros_like(xi)
            step[columns] = D * delta
            predicted = float(r @ r - np.sum((r - J @ (D * delta)) ** 2))
            trial, closed = acc.closure_fk(robot, theta, xi + step, model, wrist_)
            r_trial = weighted(trial)
            gain = (chi2 - float(r_trial @ r_trial)) / predicted if closed.all() and predicted > 0 else -1.0
            if gain > 0:
                xi, model, r, chi2 = xi + step, trial, r_trial, float(r_trial @ r_trial)
                lam *= max(1 / 3, 1 - (2 * gain - 1) ** 3)
                nu, accepted = 2.0, accepted + 1
                break
            lam, nu = lam * nu, nu * 2
            if lam > CALIBRATION_MAX_DAMPING:  # no step lowers χ² any more: it is at its minimum to rounding
                predicted = 0.0
                break
        dof = len(r) - rank
        if predicted <= CALIBRATION_TOL * max(chi2 / dof, CALIBRATION_FLOOR):
            break
    else:
        raise ConvergenceError(f"the calibration did not converge in {max_iter} Levenberg–Marquardt iterations "
                               f"(χ² = {chi2:.6g}): the measurements may not fit this robot (check the units, the "
                               "base frame, and that the commanded angles match the positions row by row)")
    J, _ = _weighted_jacobian(model, theta, xi, wrist_, columns, sigma_)
    D, U, s, Vt, rank = scaled_svd(J)
    dof = len(r) - rank
    cov = covariance(D, s, Vt, rank, chi2 / dof)
    return Calibration(names, start, xi, np.sqrt(np.diag(cov)), cov, s, rank,
                       _unidentifiable(names, D, s, Vt, rank), sigma_, theta, p, before, model, chi2, dof, accepted)


def _rows(rows: NDArray[np.intp]) -> str:
    """Row numbers (1-based) for a message, the first few."""
    shown = ", ".join(str(i + 1) for i in rows[:5])
    return shown + (f" and {len(rows) - 5} more" if len(rows) > 5 else "")


@dataclass(frozen=True)
class PosePlan:
    """Measurement poses chosen by calibration_poses.

    p (n, 3) and theta1 (n, 3, commanded, rad) of the poses; parameters identified; o1: Sun and
    Hollerbach's O1 of the poses ((σ_1 ⋯ σ_r)^(1/r) / √n over the identifiable singular values of
    the σ-weighted Jacobian, columns scaled by their norms over the candidates); smallest: σ_r of
    the same (their O3); candidates: the grid's poses in W+ that were considered; exchanges: the
    swaps the exchange algorithm made after the greedy choice.
    """

    p: np.ndarray
    theta1: np.ndarray
    parameters: tuple[str, ...]
    o1: float
    smallest: float
    rank: int
    candidates: int
    exchanges: int


def observability(G: FloatArray, rank: int) -> tuple[float, float]:
    """(O1, σ_r) of a stacked Jacobian G (3n, k) of n poses: Sun and Hollerbach's O1 over its `rank`
    largest singular values, and the smallest of them."""
    s = np.linalg.svd(G, compute_uv=False)[:rank]
    with np.errstate(divide="ignore"):
        return float(np.exp(np.mean(np.log(s))) / np.sqrt(len(G) / 3)), float(s[-1])


def _logdet_gain(G: FloatArray, M: FloatArray) -> FloatArray:
    """log det(M + G_cᵀ G_c) − log det M for every candidate block G_c (C, 3, r): the determinant
    lemma, log det(I + G_c M⁻¹ G_cᵀ)."""
    inner = np.eye(3) + np.einsum("cai,ij,cbj->cab", G, np.linalg.inv(M), G)
    return np.linalg.slogdet(inner)[1]


def calibration_poses(robot: Robot, n: int, parameters: Sequence[str] | None = None, sigma: ArrayLike | None = None,
                      grid: int = defaults.CALIBRATION_GRID, max_condition: float = defaults.CALIBRATION_MAX_CONDITION,
                      elbow: ArrayLike = (1, 1, 1), wrist: int = 1) -> PosePlan:
    """n measurement poses in W+ that maximise the observability index O1 (D-optimality) of the
    parameters, chosen from a grid of candidates by a greedy choice and Fedorov's exchange algorithm.

    Parameters
    ----------
    robot : Robot
        The robot to calibrate (its nominal ξ gives the Jacobians).
    n : int
        Poses to choose; 3n must exceed the number of parameters.
    parameters : sequence of str, optional
        The parameters to identify (default all 21).
    sigma : array_like, shape (3,), optional
        The measurements' standard deviation per axis (weights the axes; default CALIBRATION_SIGMA).
    grid : int
        Points along the longest side of the box around W+ (analysis.workspace's grid).
    max_condition : float
        Candidates have κ(J) at most this (away from singularities, where the model is ill-posed).
    elbow : array_like, shape (3,)
        The elbow branch of each leg: +1 or -1.
    wrist : int
        The wrist branch of every leg: +1 (cos θ3 >= 0) or -1.

    Returns
    -------
    PosePlan
        The poses, their commanded angles and observability.

    Raises
    ------
    InputError
        If an argument is malformed, or the grid has fewer than n candidates.
    """
    instance("robot", robot, Robot)
    names = check_parameters(parameters)
    n = count("poses to plan", n, len(names) // 3 + 1, defaults.CALIBRATION_MAX_POSES,
              f"3 coordinates a pose must exceed the {len(names)} parameters")
    grid = count("grid (points along the longest side of the box around the workspace)", grid, 3,
                 defaults.CALIBRATION_MAX_GRID)
    max_condition = finite_number("max_condition", max_condition)
    if not max_condition >= 1:
        raise InputError(f"max_condition must be >= 1 (a condition number), got {max_condition!r}")
    sigma_, elbow_ = check_sigma(sigma), kin.as_signs("elbow", elbow)
    P = box_points(robot, grid)
    P = P[P[:, 2] > 0]  # W+ is above the base
    m = measures(robot, P, wrist, elbow_)
    P = P[m.reachable & (m.kappa <= max_condition)]
    wrist_ = kin.as_signs("wrist", [wrist] * 3)
    theta = kin.inverse_kinematics_batch(robot, P, elbow_, wrist_).q[:, :, 0]
    columns = [PARAMETERS.index(name) for name in names]
    J, regular = _weighted_jacobian(P, theta, acc.nominal(robot), wrist_, columns, sigma_)
    regular &= np.isfinite(theta).all(axis=1)
    if np.count_nonzero(regular) < n:
        raise InputError(f"the grid has {np.count_nonzero(regular)} candidate poses in W+ with κ <= {max_condition:g}, "
                         f"fewer than the {n} asked; expected a finer grid or a larger max_condition")
    P, theta = P[regular], theta[regular]
    J = J.reshape(len(regular), 3, -1)[regular]
    D, _, _, Vt, rank = scaled_svd(J.reshape(-1, len(columns)))
    G = (J * D) @ Vt[:rank].T  # (C, 3, r): the candidates in the identifiable subspace
    total = np.einsum("cai,caj->ij", G, G)
    ridge = np.eye(rank) * np.trace(total) / rank * PLAN_RIDGE  # lets the first poses be compared
    chosen: list[int] = []
    M = ridge.copy()
    for _ in range(n):
        gain = _logdet_gain(G, M)
        gain[chosen] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        M += G[best].T @ G[best]
    exchanges = 0
    for _ in range(defaults.CALIBRATION_PLAN_PASSES):
        swapped = False
        for slot in range(n):
            i = chosen[slot]
            without = M - G[i].T @ G[i]
            gain = _logdet_gain(G, without)
            gain[chosen] = -np.inf
            best = int(np.argmax(gain))
            if gain[best] > _logdet_gain(G[i:i + 1], without)[0] + PLAN_GAIN_TOL:
                chosen[slot], M, swapped = best, without + G[best].T @ G[best], True
                exchanges += 1
        if not swapped:
            break
    o1, smallest = observability(G[chosen].reshape(-1, rank), rank)
    return PosePlan(P[chosen], theta[chosen], names, o1, smallest, rank, len(P), exchanges)
