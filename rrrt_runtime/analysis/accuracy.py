"""Accuracy of the platform position (spec §11): sensitivity to every leg's geometry, tolerance
analysis (worst case, statistical, Monte Carlo) and the effect of joint clearance.

Parameters ξ, leg-major: L1_k, L2_k, L3_k, R_k, r_k, phi_k, theta1_offset_k (k = 1, 2, 3); lengths
in the robot's unit, angles in rad. The actuated angles are held at their commanded values; the
true actuated angle of leg k is θ1_k + theta1_offset_k.

Clearance convention: a clearance c at a passive joint (R2, R3 or the Hooke joint's centre) lets
the joint's centre, and with it every later link of the leg, move by a displacement δ, |δ| ≤ c,
without rotating. The platform joint then sits at δ plus what the undisturbed chain reaches, so
leg k's closure becomes F_k(p − δ, θ1) = 0 whichever of its passive joints moved, and
∂p/∂δ = (∂F/∂p)⁻¹ e_k ∂F_k/∂p (a rank-1 3x3 matrix per leg). Its worst case on axis a over the
ball |δ| ≤ c is c ‖row a‖; the bound adds that over the three passive joints of every leg.
"""
import os
import tomllib
import warnings
from dataclasses import dataclass
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import LEGS

from ..compute.batch import Batch
from ..core.defaults import ACCURACY_GRID, ACCURACY_MAX_GRID, ACCURACY_MAX_SAMPLES, ACCURACY_SAMPLES, FK_MAX_ITER
from ..core.errors import (
    ConvergenceError,
    InputError,
    RRRTError,
    RRRTWarning,
    Topic,
    UnreachableError,
    count,
    describe,
    finite_number,
    instance,
)
from ..core.files import check_input
from ..core.progress import Bar, Progress, resolve
from ..core.tolerances import FK_TOL, JACOBIAN_SINGULAR_COND
from ..core.types import FloatArray, StrPath
from ..model import kinematics as kin
from ..model.assembly import leg_function
from ..model.feasibility import require_above_base
from ..model.robot import Robot


def check_grid(grid: object) -> int:
    """Points per axis of an accuracy map as an int: from 2 to ACCURACY_MAX_GRID."""
    return count("grid (points per axis of the slice)", grid, 2, ACCURACY_MAX_GRID,
                 "an accuracy map needs about 0.75 KB a point, 1.7 GB at the limit")


def slice_points(robot: Robot, z: float, extent: float | None = None, grid: int = ACCURACY_GRID,
                 check: Callable[[object], int] = check_grid) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The grid of a horizontal slice for the maps: (x, y, P (grid², 3)) over |x|, |y| <= extent
    at height z (default extent: the smallest L3), validated (the grid by `check`)."""
    z = finite_number("slice height z", z)
    extent = min(robot.geometry.L3) if extent is None else finite_number("slice extent", extent)
    if not extent > 0:
        raise InputError(f"slice extent must be > 0, got {extent!r}")
    x = y = np.linspace(-extent, extent, check(grid))
    X, Y = np.meshgrid(x, y)
    P = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
    require_above_base(P, "the slice")
    return x, y, P


def require_reached(reachable: ArrayLike, x: FloatArray, z: float) -> None:
    """UnreachableError if no point of a slice map (axis values x, height z) is reached: the map
    would hold nothing but its grid."""
    if not np.any(reachable):
        raise UnreachableError(
            f"the slice is empty: no point of the {len(x)} x {len(x)} grid at z = {z:g}, |x|, |y| <= {x[-1]:g} is "
            "reached by every leg; expected a height and extent inside the workspace (rrrt workspace gives its "
            "bounds)")

#: Parameters of one leg, in the order of the leg vector of the generated functions, then the offset.
LEG_PARAMETERS = ("L1", "L2", "L3", "R", "r", "phi", "theta1_offset")
#: Every parameter, leg-major.
PARAMETERS = tuple(f"{name}_{k + 1}" for k in range(LEGS) for name in LEG_PARAMETERS)
#: Passive joints with a centre of their own per leg: R2, R3 and the Hooke joint (R4 R5).
PASSIVE_JOINTS = 3
_N = len(LEG_PARAMETERS)


def nominal(robot: Robot) -> FloatArray:
    """ξ of the robot as described (its per-leg geometry and encoder offsets), (21,)."""
    g = robot.geometry
    return np.concatenate([[*g.leg(k), g.theta1_offset[k]] for k in range(LEGS)])


@cache
def _constraint() -> ca.Function:
    """(p, theta1, xi, wrist) -> F (3), dF/dp (3x3), dF/dxi (3x21)."""
    p, theta1, xi, wrist = (ca.SX.sym(n, s) for n, s in (("p", 3), ("theta1", 3), ("xi", 3 * _N), ("wrist", 3)))
    F = ca.vertcat(*(leg_function("leg_fk_constraint")(p, theta1[k] + xi[_N * k + _N - 1],
                                                       xi[_N * k:_N * k + _N - 1], wrist[k])[0] for k in range(LEGS)))
    return ca.Function("rrrt_accuracy_constraint", [p, theta1, xi, wrist],
                       [F, ca.densify(ca.jacobian(F, p)), ca.densify(ca.jacobian(F, xi))],  # Batch writes dense
                       ["p", "theta1", "xi", "wrist"], ["F", "dF_dp", "dF_dxi"])


@cache
def _batch() -> Batch:
    return Batch(_constraint(), shared=("wrist",))


@cache
def _curvature_batch() -> Batch:
    return Batch(_curvature(), shared=("wrist",))


@cache
def _curvature() -> ca.Function:
    """(p, theta1, xi, wrist) -> the Hessians of F_1, F_2, F_3 in z = (p, ξ), stacked (72 x 24)."""
    p, theta1, xi, wrist = (ca.SX.sym(n, s) for n, s in (("p", 3), ("theta1", 3), ("xi", 3 * _N), ("wrist", 3)))
    F = _constraint()(p, theta1, xi, wrist)[0]
    z = ca.vertcat(p, xi)
    return ca.Function("rrrt_accuracy_curvature", [p, theta1, xi, wrist],
                       [ca.densify(ca.vertcat(*(ca.hessian(F[k], z)[0] for k in range(LEGS))))],
                       ["p", "theta1", "xi", "wrist"], ["d2F_dz2"])


@dataclass(frozen=True)
class Tolerances:
    """Half-widths t_i of the parameters' error intervals (21, same units as ξ) and the clearance c
    of every passive joint (length unit)."""

    values: tuple
    clearance: float = 0.0

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=float) if isinstance(self.values, (tuple, list, np.ndarray)) else None
        if values is None or values.shape != (len(PARAMETERS),):
            raise InputError(f"tolerances must be {len(PARAMETERS)} numbers ({', '.join(PARAMETERS)}), "
                             f"got {describe(self.values)}")
        checked = [finite_number(f"tolerance of {name}", v) for name, v in zip(PARAMETERS, values)]
        for name, v in zip(PARAMETERS + ("clearance",), checked + [finite_number("clearance", self.clearance)]):
            if v < 0:
                raise InputError(f"tolerance of {name} must be >= 0 (a half-width of the error interval), got {v!r}")
        object.__setattr__(self, "values", tuple(checked))
        object.__setattr__(self, "clearance", float(self.clearance))

    @classmethod
    def from_mapping(cls, table: dict[str, Any], where: str = "tolerances") -> "Tolerances":
        """From {name: value}: a name of LEG_PARAMETERS sets it on every leg, name_k on leg k only
        (overriding the former), `clearance` the passive joints' clearance; missing names are 0."""
        instance(where, table, dict)
        values = dict.fromkeys(PARAMETERS, 0.0)
        for key in sorted(table, key=lambda k: k in PARAMETERS):  # per-leg names last: they override
            if key in LEG_PARAMETERS:
                for k in range(LEGS):
                    values[f"{key}_{k + 1}"] = finite_number(f"{where}: {key}", table[key])
            elif key in PARAMETERS:
                values[key] = finite_number(f"{where}: {key}", table[key])
            elif key != "clearance":
                raise InputError(f"{where}: unknown tolerance '{key}'; expected clearance, one of "
                                 f"{', '.join(LEG_PARAMETERS)} (every leg) or such a name with _1, _2, _3 (one leg)")
        return cls(tuple(values.values()), finite_number(f"{where}: clearance", table.get("clearance", 0.0)))


def check_tolerances(robot: Robot, tolerances: Tolerances) -> Tolerances:
    """InputError if a length's tolerance lets it reach zero or below: the analysis is over the
    robots with every parameter in [nominal − t, nominal + t], and a robot's lengths are > 0."""
    instance("robot", robot, Robot)
    instance("tolerances", tolerances, Tolerances)
    for name, value, t in zip(PARAMETERS, nominal(robot), tolerances.values):
        if not name.startswith(("phi", "theta1_offset")) and t >= value:
            raise InputError(f"tolerance of {name} is {t:g}, at least its nominal value {value:g}: perturbed robots "
                             f"would have {name} <= 0; expected a tolerance below {value:g}")
    return tolerances


def load_tolerances(path: StrPath) -> Tolerances:
    """The tolerances of a TOML file with a [tolerances] table.

    Parameters
    ----------
    path : str or path-like
        The file; its [tolerances] table is read as Tolerances.from_mapping reads a mapping.

    Returns
    -------
    Tolerances
        The half-widths of the 21 parameters and the clearance.

    Raises
    ------
    InputError
        If the file cannot be read, is not TOML, has sections other than [tolerances], or names an
        unknown or malformed tolerance.
    """
    path = check_input(Path(instance("tolerance file", path, (str, os.PathLike))), "tolerance file",
                       "a TOML file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise InputError(f"cannot read tolerance file {path}: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    extra = [key for key in data if key != "tolerances"]
    if "tolerances" not in data or extra:
        raise InputError(f"{path}: expected exactly one section, [tolerances]"
                         + (f"; found [{extra[0]}]" if extra else ""))
    return Tolerances.from_mapping(data["tolerances"], f"{path}: [tolerances]")


@dataclass(frozen=True)
class Sensitivity:
    p: np.ndarray  # (3,) nominal platform position
    theta1: np.ndarray  # (3,) actuated angles held fixed, rad
    S: np.ndarray  # (3, 21): ∂p/∂ξ
    clearance: np.ndarray  # (3, 3, 3): ∂p/∂δ_k of leg k's joint displacement δ_k
    H: np.ndarray  # (3, 21, 21): ∂²p/∂ξ², the curvature the linear bound leaves out


def parameter_sensitivity(p: ArrayLike, theta1: ArrayLike, xi: ArrayLike, wrist: ArrayLike = (1, 1, 1)
                          ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """∂p/∂ξ at closures F(p, θ1; ξ) = 0, by implicit differentiation: −(∂F/∂p)⁻¹ ∂F/∂ξ.

    Parameters
    ----------
    p : array_like, shape (N, 3)
        Platform positions that close the chains, robot length unit.
    theta1 : array_like, shape (N, 3) or (3,)
        The commanded actuated angles, rad (the true ones are θ1 + theta1_offset_k of ξ).
    xi : array_like, shape (N, 21) or (21,)
        The parameters, PARAMETERS' order.
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.

    Returns
    -------
    S : ndarray, shape (N, 3, 21)
        ∂p/∂ξ; NaN where ∂F/∂p is singular.
    dF_dp : ndarray, shape (N, 3, 3)
        ∂F/∂p; the identity where it is singular.
    dF_dxi : ndarray, shape (N, 3, 21)
        ∂F/∂ξ.
    ok : ndarray of bool, shape (N,)
        Where ∂F/∂p is regular (no direct singularity).
    """
    p = np.atleast_2d(np.asarray(p, dtype=float))
    theta1 = np.broadcast_to(np.asarray(theta1, dtype=float), p.shape)
    xi = np.broadcast_to(np.asarray(xi, dtype=float), (len(p), len(PARAMETERS)))
    _, dF_dp, dF_dxi = _batch()(p, theta1, xi, np.asarray(wrist, dtype=float))
    ok = np.linalg.cond(dF_dp) < JACOBIAN_SINGULAR_COND
    A = np.where(ok[:, None, None], dF_dp, np.eye(3))
    S = -np.linalg.solve(A, dF_dxi)
    S[~ok] = np.nan
    return S, A, dF_dxi, ok  # type: ignore[return-value]  # solve of float64: float64


def _solve(p: FloatArray, theta1: FloatArray, xi: FloatArray, wrist: FloatArray
           ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """S, the clearance matrices and ∂²p/∂ξ² for rows of p, θ1 (N, 3); NaN where ∂F/∂p is singular.

    ∂²p/∂ξ² of the implicit p(ξ) with F(p, ξ) = 0: differentiating F twice along z = (p(ξ), ξ),
    ∂F/∂p ∂²p/∂ξ² + Zᵀ ∇²F_k Z = 0 with Z = ∂z/∂ξ = [S; I]."""
    S, A, _, ok = parameter_sensitivity(p, theta1, xi, wrist)
    xi = np.broadcast_to(xi, (len(p), xi.size))
    inv = np.linalg.inv(A)
    G = np.einsum("nak,nkb->nkab", inv, A)  # (∂F/∂p)⁻¹ e_k ∂F_k/∂p
    n, m = xi.shape
    hessians = _curvature_batch()(p, theta1, xi, wrist)[0].reshape(n, 3, 3 + m, 3 + m)
    Z = np.concatenate([S, np.broadcast_to(np.eye(m), (n, m, m))], axis=1)
    H = -np.einsum("nak,nkij->naij", inv, np.einsum("nzi,nkzy,nyj->nkij", Z, hessians, Z))
    S[~ok], G[~ok], H[~ok] = np.nan, np.nan, np.nan
    return S, G, H, ok


def sensitivity(robot: Robot, p: ArrayLike, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1)
                ) -> Sensitivity:
    """∂p/∂ξ at platform position p, with the actuated angles of the given branches held fixed.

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
    Sensitivity
        ∂p/∂ξ (3, 21), the clearance matrices ∂p/∂δ_k (3, 3, 3) and the curvature ∂²p/∂ξ² (3, 21, 21)
        at p, with the actuated angles held.

    Raises
    ------
    UnreachableError
        Outside the workspace.
    RRRTError
        At a direct singularity (det ∂F/∂p = 0), where the sensitivity is unbounded.
    InputError
        If `p` or the branch signs are malformed.
    """
    p, elbow, wrist = kin.as_pose(p), kin.as_signs("elbow", elbow), kin.as_signs("wrist", wrist)
    theta1 = kin.inverse_kinematics(robot, p, negative_cos3=any(w < 0 for w in wrist)).actuated(elbow, wrist)
    S, G, H, ok = _solve(p[None], theta1[None], nominal(robot), wrist)
    if not ok[0]:
        raise RRRTError(f"p = {p.tolist()} is a direct singularity (∂F/∂p is singular): the platform position "
                        "is not determined by the actuated angles there, and its sensitivity is unbounded",
                        topic=Topic.SINGULAR)
    return Sensitivity(p, theta1, S[0], G[0], H[0])


@dataclass(frozen=True)
class ToleranceAnalysis:
    worst_case: np.ndarray  # (3,) linear: Σ |S_ai| t_i per axis
    std: np.ndarray  # (3,) sqrt of diag(S diag(t²/3) Sᵀ)
    covariance: np.ndarray  # (3, 3)
    clearance_worst_case: np.ndarray  # (3,) linear in the clearance
    second_order: np.ndarray  # (3,) Σ |S_ai| t_i + ½ Σ_ij |H_aij| t_i t_j per axis


def tolerance_analysis(sens: Sensitivity, tolerances: Tolerances) -> ToleranceAnalysis:
    """The error bounds of a Sensitivity under Tolerances: linear (worst case, std, covariance) and
    the bound of the second-order Taylor model over the tolerance box, which holds the linear one's
    place where the curvature is not small against the slope (a parameter whose first-order effect
    nearly vanishes at the pose).

    Parameters
    ----------
    sens : Sensitivity
        The sensitivity at a pose.
    tolerances : Tolerances
        The parameters' half-widths and the passive joints' clearance.

    Returns
    -------
    ToleranceAnalysis
        Per axis: the linear worst case, the std and covariance of uniform errors, the clearance's
        worst case and the second-order bound.

    Raises
    ------
    InputError
        If `sens` or `tolerances` is of the wrong type.
    """
    instance("sensitivity", sens, Sensitivity)
    instance("tolerances", tolerances, Tolerances)
    t = np.asarray(tolerances.values)
    cov = sens.S @ np.diag(t ** 2 / 3) @ sens.S.T
    clearance = PASSIVE_JOINTS * tolerances.clearance * np.linalg.norm(sens.clearance, axis=2).sum(axis=0)
    linear = np.abs(sens.S) @ t
    return ToleranceAnalysis(linear, np.sqrt(np.diag(cov)), cov, clearance,
                             linear + 0.5 * np.einsum("aij,i,j->a", np.abs(sens.H), t, t))


def check_bounds(analysis: ToleranceAnalysis, mc: "MonteCarlo") -> None:
    """RRRTWarning for every axis whose Monte Carlo max exceeds a worst-case bound (each sample is a
    robot inside the tolerances, so an excess is no sampling error but a bound that does not hold),
    or whose sample std differs from the linear std by more than 4 of its standard errors."""
    for a in range(3):
        std, error = analysis.std[a], mc.std_error[a]
        if abs(mc.std[a] - std) > 4 * error + BOUND_SLACK * std:
            warnings.warn(f"the Monte Carlo's {'xyz'[a]} std {mc.std[a]:.4g} differs from the linear std {std:.4g} "
                          f"by {abs(mc.std[a] - std):.3g}, more than 4 standard errors of its {mc.samples} samples "
                          f"({4 * error:.3g}): the linear model misses the curvature at this pose",
                          RRRTWarning, stacklevel=3)
        linear, second, seen = analysis.worst_case[a], analysis.second_order[a], mc.max[a]
        if seen <= linear * (1 + BOUND_SLACK):
            continue
        excess = f"the Monte Carlo's largest {'xyz'[a]} error {seen:.4g} exceeds the linear worst case " \
                 f"{linear:.4g} by {100 * (seen / linear - 1):.3g} %"
        warnings.warn(excess + (f": the second-order term matters here; the second-order bound is {second:.4g}"
                                if seen <= second * (1 + BOUND_SLACK) else
                                f" and the second-order bound {second:.4g}: the tolerances are too large for "
                                "a Taylor model at this pose; trust the Monte Carlo"), RRRTWarning, stacklevel=3)


#: Relative excess of a Monte Carlo max over a bound before it is reported (rounding of the FK).
BOUND_SLACK = 1e-6


def closure_fk(robot: Robot, theta1: ArrayLike, xi: ArrayLike, p0: ArrayLike, wrist: ArrayLike = (1, 1, 1),
               max_iter: int = FK_MAX_ITER, bar: Bar | None = None) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Platform positions closing F(p, θ1; ξ) = 0, by Newton from p0, for rows of θ1, ξ and p0
    broadcast together.

    Parameters
    ----------
    robot : Robot
        Gives the length scale of the residual tolerance (FK_TOL of its size squared).
    theta1 : array_like, shape (N, 3) or (3,)
        The commanded actuated angles, rad.
    xi : array_like, shape (N, 21) or (21,)
        The parameters, PARAMETERS' order.
    p0 : array_like, shape (N, 3) or (3,)
        The starts, robot length unit.
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.
    max_iter : int
        The most Newton steps.
    bar : Bar, optional
        Told of the rows converged, a step at a time.

    Returns
    -------
    p : ndarray, shape (N, 3)
        The positions (the last iterate where a row did not converge).
    converged : ndarray of bool, shape (N,)
        Where the residual met the tolerance.
    """
    theta1, xi, P = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (theta1, xi, p0))
    n = max(len(theta1), len(xi), len(P))
    theta, xi, P = (np.array(np.broadcast_to(a, (n, a.shape[1]))) for a in (theta1, xi, P))
    wrist, scale2 = np.asarray(wrist, dtype=float), robot.geometry.scale ** 2
    converged = 0
    for step in range(max_iter):
        F, dF_dp, _ = _batch()(P, theta, xi, wrist)
        res = np.abs(F).max(axis=1) / scale2
        done: NDArray[np.bool_] = res <= FK_TOL
        if bar is not None:
            bar.update(int(done.sum()) - converged, f"Newton step {step + 1}")
        converged = int(done.sum())
        if converged == n:
            break
        # A sample whose leg no longer reaches has NaN F: it takes no step (and cannot converge).
        lost: NDArray[np.bool_] = ~np.isfinite(F).all(axis=1)  # type: ignore[assignment]  # 2-D in: an array
        with np.errstate(all="ignore"):
            P = P - np.linalg.solve(np.where(lost[:, None, None], np.eye(3), np.nan_to_num(dF_dp)),
                                    np.where(lost[:, None], 0.0, F)[..., None])[..., 0]
    return P, done


def perturbed_fk(robot: Robot, theta1: ArrayLike, xi: ArrayLike, p0: ArrayLike, wrist: ArrayLike = (1, 1, 1),
                 max_iter: int = FK_MAX_ITER, progress: Progress | None = None) -> FloatArray:
    """Platform positions of robots with parameters ξ (N, 21) at actuated angles θ1 (3,), by Newton
    from p0 (3,); ConvergenceError if some sample does not converge. `progress`: a
    core.progress.Progress (default its current()): the robots converged, a Newton step at a time."""
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    with resolve(progress).start("Monte Carlo: forward kinematics of perturbed robots", len(xi), "robot") as bar:
        P, converged = closure_fk(robot, kin.as_angles(theta1), xi, kin.as_pose(p0, "p0"), wrist, max_iter, bar)
    if converged.all():
        return P
    raise ConvergenceError(f"forward kinematics of {int(np.count_nonzero(~converged))} of {len(xi)} perturbed robots "
                           "did not converge: the tolerances are too large for the pose (a perturbed leg may no "
                           "longer reach it)")


@dataclass(frozen=True)
class MonteCarlo:
    samples: int
    max: np.ndarray  # (3,) largest |error| per axis
    std: np.ndarray  # (3,) sample standard deviation per axis
    errors: np.ndarray  # (samples, 3)
    std_error: np.ndarray  # (3,) standard error of std: std √((kurtosis − 1) / 4n), the sample's kurtosis


def check_samples(samples: object) -> int:
    """Monte Carlo samples as an int: from 2 to ACCURACY_MAX_SAMPLES."""
    return count("Monte Carlo samples", samples, 2, ACCURACY_MAX_SAMPLES,
                 "about 1.5 KB each, 1.5 GB at the limit")


def check_seed(seed: object) -> int:
    """A random seed as an int: NumPy's generators take integers >= 0."""
    return count("random seed", seed, 0)


def monte_carlo(robot: Robot, sens: Sensitivity, tolerances: Tolerances, samples: int = ACCURACY_SAMPLES,
                seed: int = 0, wrist: ArrayLike = (1, 1, 1), progress: Progress | None = None) -> MonteCarlo:
    """Errors of the platform position of robots with uniform parameter errors in [−t_i, t_i],
    through the full nonlinear FK at the sensitivity's actuated angles.

    Parameters
    ----------
    robot : Robot
        The nominal robot.
    sens : Sensitivity
        The sensitivity at the pose, whose actuated angles are held.
    tolerances : Tolerances
        The half-widths of the uniform parameter errors.
    samples : int
        Robots to draw, from 2 to ACCURACY_MAX_SAMPLES.
    seed : int
        The seed of NumPy's generator, >= 0.
    wrist : array_like, shape (3,)
        The wrist branch of each leg: +1 or -1.
    progress : Progress, optional
        Told of the robots converged, a Newton step at a time (default: the current one).

    Returns
    -------
    MonteCarlo
        The errors of every sample, their largest magnitude, std and its standard error per axis.

    Raises
    ------
    InputError
        If an argument is malformed, or a length's tolerance reaches its nominal value.
    ConvergenceError
        If the forward kinematics of some perturbed robot does not converge.

    Warns
    -----
    RRRTWarning
        If the samples exceed a worst-case bound, or their std departs from the linear one.
    """
    samples = check_samples(samples)
    check_tolerances(robot, tolerances)
    instance("sensitivity", sens, Sensitivity)
    wrist = kin.as_signs("wrist", wrist)
    t = np.asarray(tolerances.values)
    rng = np.random.default_rng(check_seed(seed))
    xi = nominal(robot) + rng.uniform(-1, 1, (int(samples), t.size)) * t
    errors = perturbed_fk(robot, sens.theta1, xi, sens.p, wrist, progress=progress) - sens.p
    centred = errors - errors.mean(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):  # no spread on an axis: no error either
        kurtosis = np.nan_to_num((centred ** 4).mean(axis=0) / (centred ** 2).mean(axis=0) ** 2, nan=1.0)
    std = errors.std(axis=0, ddof=1)
    mc = MonteCarlo(int(samples), np.abs(errors).max(axis=0), std, errors,
                    std * np.sqrt(np.maximum(kurtosis - 1, 0) / (4 * int(samples))))
    check_bounds(tolerance_analysis(sens, tolerances), mc)
    return mc


@dataclass(frozen=True)
class AccuracyMap:
    x: np.ndarray  # (nx,)
    y: np.ndarray  # (ny,)
    z: float
    worst_case: np.ndarray  # (ny, nx) Euclidean norm of the per-axis linear worst-case bound; NaN outside
    reachable: np.ndarray  # (ny, nx) bool
    singular: np.ndarray  # (ny, nx) bool: direct singularity (unbounded)
    second_order: np.ndarray  # (ny, nx) the same with the second-order bound (tolerance_analysis)


def accuracy_map(robot: Robot, tolerances: Tolerances, z: float, extent: float | None = None,
                 grid: int = ACCURACY_GRID, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1)
                 ) -> AccuracyMap:
    """The worst-case error bounds (parameters and clearance, norm over the axes), linear and
    second-order (tolerance_analysis), on a horizontal slice.

    Parameters
    ----------
    robot : Robot
        The robot.
    tolerances : Tolerances
        The parameters' half-widths and the passive joints' clearance.
    z : float
        The slice's height, > 0.
    extent : float, optional
        The slice covers |x|, |y| <= extent (default: the smallest L3).
    grid : int
        Points per axis, from 2 to ACCURACY_MAX_GRID.
    elbow, wrist : array_like, shape (3,)
        The branch of each leg: +1 or -1.

    Returns
    -------
    AccuracyMap
        The bounds on the grid (NaN where unreachable), and where it is reached and singular.

    Raises
    ------
    UnreachableError
        If no point of the slice is reached.
    InputError
        If an argument is malformed, or a length's tolerance reaches its nominal value.
    """
    check_tolerances(robot, tolerances)
    x, y, P = slice_points(robot, z, extent, grid)
    ik = kin.inverse_kinematics_batch(robot, P, elbow, wrist)
    require_reached(ik.ok, x, z)
    ok = ik.ok & ~ik.singular.any(axis=1)
    bound, second = np.full(len(P), np.nan), np.full(len(P), np.nan)
    singular = np.zeros(len(P), dtype=bool)
    if ok.any():
        S, G, H, fine = _solve(P[ok], ik.q[ok][:, :, 0], nominal(robot), np.asarray(wrist, dtype=float))
        t = np.asarray(tolerances.values)
        per_axis = (np.abs(S) @ t
                    + PASSIVE_JOINTS * tolerances.clearance * np.linalg.norm(G, axis=3).sum(axis=1))
        bound[ok] = np.linalg.norm(per_axis, axis=1)
        second[ok] = np.linalg.norm(per_axis + 0.5 * np.einsum("naij,i,j->na", np.abs(H), t, t), axis=1)
        singular[np.flatnonzero(ok)[~fine]] = True
    shape = (len(y), len(x))
    return AccuracyMap(x, y, z, bound.reshape(shape), ik.ok.reshape(shape), singular.reshape(shape),
                       second.reshape(shape))
