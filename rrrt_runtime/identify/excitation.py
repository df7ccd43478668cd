"""Excitation trajectories for dynamic identification (issue #25 item 3): a periodic platform path
whose stacked base regressor is as well conditioned as the robot's limits allow.

The path is a finite Fourier series per axis (model.trajectory.FourierMotion, Swevers' form), period
T, ω = 2π/T, N harmonics:

    p(t) = p0 + Σ_{l=1..N} a_l/(ωl) sin(ωlt) − b_l/(ωl) cos(ωlt)
    ṗ(t) = Σ a_l cos(ωlt) + b_l sin(ωlt),    p̈(t) = Σ −a_l ωl sin(ωlt) + b_l ωl cos(ωlt)

so it is periodic by construction and ṗ, p̈ are exact. With `rest` (the default) it also starts and
ends at rest, ṗ(0) = p̈(0) = 0 (Σ a_l = 0, Σ l b_l = 0 per axis: linear equalities), so the robot
can begin it from standstill and run it period after period. The decision variables are p0, a, b.

The samples t_i = i T / (M − 1), i = 0..M − 1, cover one period with both ends (the period closes,
so the start state appears twice). W stacks the base regressor Y_b (model.regressor: the 41 base
columns of the thesis robot) over them, 3 rows per sample; the objective is the condition number of
W D, D scaling every column to unit norm (so that the number does not depend on the parameters'
units). cond is not smooth where the extreme singular values cross; IPOPT minimises the smooth
Schatten-norm bound of it instead: with A = D Wᵀ W D (trace n, n columns) and p = SCHATTEN,

    f = (log tr Aᵖ + log tr A⁻ᵖ) / (2p),    log cond(W D) ≤ f ≤ log cond(W D) + log(n) / p,

(A⁻¹ scaled by its mean eigenvalue first, against overflow) and the condition number reported is
the exact one of the result (the SVD of W D).

Constraints at every sample and half-way between the samples (a path that meets them at the samples
alone can leave the workspace between them): every leg reaches the pose with the design margins
(|cos θ2| ≤ 1 − δ, |y_k| ≤ L3 − δ_y: design.objectives.sample_margins), clear of the parallel
singularities (the inverse dynamics' closure measures ≥ Margins().closure), above the base
(p3 ≥ EXCITATION_MIN_HEIGHT, W+ of spec §8); the drives' limits, as −1 ≤ τ / limit ≤ 1 (linear in
τ, where the squares would grow with the fourth power of the amplitude): with a drive its ratings on
the motor side (peak torque and speed, and the rated torque as the RMS over the samples), each
replaced by max_torque / max_speed where given; without a drive max_torque / max_speed on the joint
side, none by default. After the solve the limits are checked at BETWEEN points per interval
(ExcitationResult.between; a warning where broken).

IPOPT gets exact first derivatives (CasADi's algorithmic differentiation, the sample functions
compiled with their derivatives: batch.differentiable) and by default a limited-memory
quasi-Newton Hessian: the exact one (`exact_hessian`) takes about 0.55 s per iteration at 101
samples and 5 harmonics against 0.1 s for the rest of an iteration (measured), so its starts would
not fit the time budget. The
quasi-Newton iterates rarely meet IPOPT's tolerance before max_iter (the Coulomb columns
tanh(q̇ / ω_s), nearly sign functions of the joint speeds, make the objective steep where a speed
crosses zero at a sample); every start's iterate of least objective that meets every constraint is
kept (_BestFeasible), and the result says which of these it is (`kkt` None: the best feasible
iterate; else IPOPT's end point and its KKT residuals). Several starts: random Fourier coefficients
(seeded) around random regular poses, shrunk until every limit holds, so each is a random feasible
path; each start stops at its share of the time budget, or where IPOPT would enter its restoration
phase (MAX_RESTORATION); the best is kept and compared with its start.
"""
import math
import time
import warnings
from dataclasses import dataclass
from functools import cache, cached_property
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import JOINT_COUNT, LEGS

from ..compute.batch import differentiable
from ..core import defaults
from ..core.errors import ConvergenceError, InputError, RRRTWarning, count, finite_number, flag, instance, optional_number
from ..core.progress import Progress, resolve
from ..core.tolerances import FEASIBILITY_TOL
from ..core.types import FloatArray
from ..design.objectives import Margins, sample_margins
from ..design.optimize import IterationReport, torque_function
from ..design.plan import NLP, kkt_residuals
from ..model.dynamics import DEFAULT_BRANCH, N_GEOM, N_PARAMS, parameter_vector
from ..model.drives import DRIVE_NAMES, drive_vector, motor_side
from ..model.regressor import (N_DYNAMIC, BaseParameters, base_parameters, random_states, regressor_function,
                               regressor_inputs)
from ..model.robot import Robot
from ..model.trajectory import FourierMotion, Trajectory, fourier_basis

#: The Schatten norm's order p of the objective (the module docstring): cond within n^(1/p).
SCHATTEN = 16
#: A start's coefficients are shrunk by this factor until the path meets every limit, at most
#: START_SHRINKS times.
SHRINK, START_SHRINKS = 0.7, 30
#: IPOPT's restoration iterations in a row before it gives up a start (its best feasible iterate counts),
#: and the status it then gets. None at all: the restoration phase calls no iteration callback, so the
#: time budget cannot stop it, and with the quasi-Newton Hessian its iterations took 1 to 5 s each here
#: (nearly all in IPOPT's augmented-system solves) without coming back from the quasi-Newton iterates'
#: excursions out of the limits (measured: 43 of them, 60 s).
MAX_RESTORATION, RESTORATION_STOP = 0, "Restoration_Phase_Not_Entered"
#: The largest condition number of a start's scaled regressor (the objective inverts its square).
START_MAX_CONDITION = 1e6
#: Points per interval between the samples at which the result's limits are checked once more.
BETWEEN = 8
#: Harmonics and samples accepted (each harmonic adds 6 variables, each sample a regressor evaluation).
MAX_HARMONICS, MAX_SAMPLES, MAX_STARTS = 50, 5000, 100


@dataclass(frozen=True)
class ExcitationStart:
    """One IPOPT start: the condition number of its random feasible path and of what it reached (IPOPT's
    end point, or its best feasible iterate where the end point breaks a limit; None where no iterate
    was feasible), its status and iterations."""

    start_condition: float
    condition: float | None
    status: str
    iterations: int


@dataclass(frozen=True, eq=False)
class ExcitationResult:
    """An excitation trajectory and how well it conditions the base regressor."""

    robot: Robot
    trajectory: Trajectory  # one period's samples (both ends), with the Fourier motion as its motion
    motion: FourierMotion
    condition: float  # cond of the column-scaled stacked base regressor at the trajectory's samples
    start_condition: float  # the same of the random feasible path this solution started from
    bound: float  # exp(f): the smooth bound IPOPT minimised, ≥ condition
    starts: tuple[ExcitationStart, ...]
    base: BaseParameters
    limits: dict[str, float]  # {"torque", "speed", "rms_torque"}: those imposed (N·m, rad/s)
    side: str  # "motor" (a robot with a drive: the limits act on the motor side) or "joint"
    peaks: dict[str, float]  # the largest |torque|, |speed| (on `side`) at the samples and midpoints; the RMS
    # torque over the samples
    between: float  # the largest scaled limit g (≤ 0: met) at BETWEEN points per interval (_between_samples)
    status: str
    iterations: int
    seconds: float
    kkt: dict[str, float] | None  # plan.kkt_residuals at IPOPT's end point; None where that broke a limit
    # and the result is the best feasible iterate instead


@dataclass(frozen=True)
class _NLP(NLP):
    """The NLP in x = vec(X) (_transcribe), no parameters (p empty); `evaluate` (x) -> (g of the
    sample limits, W D), numerically."""

    evaluate: ca.Function
    torques: ca.Function  # x -> (torque, speed) (samples x 3) on the limits' side


class _BestFeasible(IterationReport):
    """IterationReport that also keeps the iterate of least objective that meets every constraint (to
    FEASIBILITY_TOL): at the iteration limit IPOPT's last iterate may break a limit by a little."""

    def __init__(self, nlp: _NLP) -> None:
        super().__init__("rrrt_excitation_iterations", nlp.x.numel(), nlp.g.numel())
        self.nlp = nlp
        self.best: tuple[float, FloatArray] | None = None

    def report_to(self, bar: Any, deadline: float = np.inf) -> None:
        super().report_to(bar, deadline)
        self.best = None

    def feasible(self, x: FloatArray) -> bool:
        """Whether x meets every constraint of the NLP to FEASIBILITY_TOL."""
        return self._within(np.asarray(self._g(x)).ravel())

    @cached_property
    def _g(self) -> ca.Function:
        return ca.Function("rrrt_excitation_g", [self.nlp.x], [self.nlp.g])

    def _within(self, g: FloatArray) -> bool:
        return bool(np.all(g >= self.nlp.lbg - FEASIBILITY_TOL) and np.all(g <= self.nlp.ubg + FEASIBILITY_TOL))

    def eval(self, arg: Any) -> list[int]:
        f, g = float(arg[1]), np.asarray(arg[2]).ravel()
        if self._within(g) and (self.best is None or f < self.best[0]):
            self.best = (f, np.asarray(arg[0]).ravel().copy())
        return super().eval(arg)


def _limits(robot: Robot, max_torque: float | None, max_speed: float | None) -> dict[str, float]:
    """The limits imposed (the module docstring), by name."""
    drive = robot.drive
    given = {"torque": max_torque, "speed": max_speed}
    ratings = {} if drive is None else {"torque": drive.peak_torque, "speed": drive.max_speed,
                                        "rms_torque": drive.rated_torque}
    limits = {name: value for name, value in {**ratings, **{k: v for k, v in given.items() if v is not None}}.items()
              if value is not None}
    return limits


#: θ's last entries (_theta): the margins, the least height, the robot's size and largest L3, and 1 / limit
#: of the torque and the speed (0: no limit).
_CONSTANTS = ("cos_theta2", "y", "closure", "min_height", "scale", "L3", "torque", "speed")


def _theta(robot: Robot, limits: dict[str, float]) -> FloatArray:
    """The numbers the sample function takes (its θ): parameter_vector, the friction and drive vectors (those the robot has), then _CONSTANTS."""
    margins, friction = Margins(), robot.friction
    constants = {"cos_theta2": margins.cos_theta2, "y": margins.y, "closure": margins.closure,
                 "min_height": defaults.EXCITATION_MIN_HEIGHT, "scale": robot.geometry.scale,
                 "L3": max(robot.geometry.L3), **{name: 1 / limits[name] if name in limits else 0.0
                                                  for name in ("torque", "speed")}}
    return np.concatenate([parameter_vector(robot), friction.vector() if friction is not None else [],
                           drive_vector(robot.drive) if robot.drive is not None else [],
                           [constants[name] for name in _CONSTANTS]])


@cache
def _sample_function(friction: bool, drive: bool) -> ca.Function:
    """One sample z = (p, ṗ, p̈), θ (_theta) -> (its limits g ≤ 0, scaled; torque and speed (3 each)
    on the limits' side): one Function per structure (friction, drive), so that
    its compiled derivatives (batch.differentiable) serve every robot of it."""
    z = ca.SX.sym("z", 9)
    p, pd, pdd = z[0:3], z[3:6], z[6:9]
    theta = ca.SX.sym("theta", N_PARAMS + 6 * friction + len(DRIVE_NAMES) * drive + len(_CONSTANTS))
    params = theta[:N_PARAMS]
    rest = theta[N_PARAMS:]
    friction_in, rest = rest[:6 * friction], rest[6 * friction:]
    drive_in, rest = rest[:len(DRIVE_NAMES) * drive], rest[len(DRIVE_NAMES) * drive:]
    c = dict(zip(_CONSTANTS, (rest[i] for i in range(len(_CONSTANTS)))))
    geom = params[:N_GEOM]
    extra: list[Any] = [friction_in, ca.DM.zeros(LEGS, JOINT_COUNT)] if friction else []
    tau, _, closure, qd1, qdd1 = torque_function(friction)(p, pd, pdd, params, DEFAULT_BRANCH, *extra)
    torque, speed = (motor_side(tau, qd1, qdd1, drive_in)[:2]) if drive else (tau, qd1)
    reach = sample_margins()(p, geom, DEFAULT_BRANCH, ca.vertcat(c["cos_theta2"], c["y"]))
    g = ca.vertcat(reach[:, 0], reach[:, 1] / c["L3"] ** 2, c["closure"] - closure,
                   (c["min_height"] - p[2]) / c["scale"], torque * c["torque"] - 1, -torque * c["torque"] - 1,
                   speed * c["speed"] - 1, -speed * c["speed"] - 1)
    # θ is data: no derivatives with respect to it
    return ca.Function("rrrt_excitation_sample", [z, theta], [g, torque, speed], ["z", "theta"],
                       ["g", "torque", "speed"], {"is_diff_in": [True, False]})


def _transcribe(robot: Robot, base: BaseParameters, limits: dict[str, float], t: FloatArray, period: float,
                harmonics: int, rest: bool) -> _NLP:
    """The NLP (the module docstring) in x = vec(X), the coefficients: every sample's z = (p, ṗ, p̈)
    (9 x n) is linear in them (fourier_basis). In x alone, not lifted to per-sample variables, the exact
    Hessian takes 3 (2N + 1) directions (the objective's, dense in the samples, would take 9 n)."""
    n, k = len(t), 2 * harmonics + 1
    x = ca.MX.sym("x", 3 * k)
    X = ca.reshape(x, k, 3)
    Z = _states(X, t, period, harmonics)
    # the limits also half-way between the samples: a path that meets them at the samples alone can leave
    # the workspace between them
    checked = np.linspace(0.0, period, 2 * n - 1)
    sample = differentiable(_sample_function(robot.friction is not None, robot.drive is not None))
    g_samples, torque, speed = sample.map(len(checked))(_states(X, checked, period, harmonics), _theta(robot, limits))
    # the regressor apart: the constraints' Jacobian need not differentiate it, nor the objective's gradient them
    Y = differentiable(regressor_function()).map(n)(Z[0:3, :], Z[3:6, :], Z[6:9, :],
                                                     *regressor_inputs(robot, DEFAULT_BRANCH))[0]
    columns = list(base.independent)
    W = ca.vertcat(*(Y[:, i * N_DYNAMIC:(i + 1) * N_DYNAMIC][:, columns] for i in range(n)))  # 3n x count
    A = ca.mtimes(W.T, W)
    d = 1 / ca.sqrt(ca.diag(A))
    A = A * ca.mtimes(d, d.T)  # unit-norm columns: trace n
    inverse = ca.inv(A)
    mean = ca.trace(inverse) / base.count
    f = (_log_trace_power(A) + _log_trace_power(inverse / mean) + SCHATTEN * ca.log(mean)) / (2 * SCHATTEN)
    equalities = []
    if rest:  # ṗ(0) = p̈(0) = 0: Σ a_l = 0, Σ l b_l = 0 per axis
        l = ca.DM(np.arange(1, harmonics + 1)).T
        equalities += [ca.sum1(X[1:harmonics + 1, :]).T, ca.mtimes(l, X[harmonics + 1:, :]).T]
    inequalities = [ca.vec(g_samples)]
    if "rms_torque" in limits:
        # over the samples alone (the checked points' even ones): the RMS of the file's torques
        inequalities.append(ca.sum2(torque[:, ::2] ** 2) / n / limits["rms_torque"] ** 2 - 1)
    eq, ineq = ca.vertcat(*equalities) if equalities else ca.MX(0, 1), ca.vertcat(*inequalities)
    g = ca.vertcat(eq, ineq)
    lbg = np.concatenate([np.zeros(eq.numel()), np.full(ineq.numel(), -np.inf)])
    evaluate = ca.Function("rrrt_excitation_evaluate", [x], [ineq, W * ca.repmat(d.T, W.shape[0], 1)], ["x"], ["g", "WD"])
    torques = ca.Function("rrrt_excitation_torques", [x], [torque.T, speed.T], ["x"], ["torque", "speed"])
    return _NLP(x, ca.MX.sym("p", 0), f, g, np.full(x.numel(), -np.inf), np.full(x.numel(), np.inf), lbg,
                np.zeros(g.numel()), evaluate, torques)


def _states(X: ca.MX, t: FloatArray, period: float, harmonics: int) -> ca.MX:
    """z = (p, ṗ, p̈) (9 x n) at the times t of the symbolic coefficients X (2N + 1 x 3)."""
    n, basis = len(t), np.vstack(fourier_basis(t, period, harmonics))  # 3n x 2N + 1: P, Ṗ, P̈ stacked
    lifted = ca.mtimes(ca.DM(basis), X)
    return ca.vertcat(*(lifted[j * n:(j + 1) * n, :].T for j in range(3)))


def _between_samples(robot: Robot, motion: FourierMotion, limits: dict[str, float], samples: int) -> float:
    """The largest of the per-sample limits g ≤ 0 (scaled as the NLP's: 0 is the limit; NaN, out of
    reach: inf) at BETWEEN samples per interval of the `samples`: > 0 where the path breaks a
    limit between the points the NLP checks (the samples and their midpoints)."""
    t = np.linspace(0.0, motion.period, BETWEEN * (samples - 1) + 1)
    sample = _sample_function(robot.friction is not None, robot.drive is not None)
    g = sample.map(len(t))(np.hstack(motion(t, np)).T, _theta(robot, limits))[0]
    return float(np.nanmax(np.where(np.isnan(np.asarray(g)), np.inf, np.asarray(g))))


def _log_trace_power(M: ca.MX) -> ca.MX:
    """log tr M^SCHATTEN of a symmetric M (SCHATTEN a power of 2: repeated squaring)."""
    for _ in range(int(math.log2(SCHATTEN))):
        M = ca.mtimes(M, M)
    return ca.log(ca.trace(M))


def condition(WD: ArrayLike) -> float:
    """cond of a matrix by its SVD (the largest singular value over the smallest; inf if rank-deficient)."""
    s = np.linalg.svd(np.asarray(WD, dtype=float), compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def _project_rest(X: FloatArray, harmonics: int) -> FloatArray:
    """X with Σ a_l = 0 and Σ l b_l = 0 per axis (the nearest such coefficients)."""
    X = X.copy()
    l = np.arange(1, harmonics + 1)[:, None]
    X[1:harmonics + 1] -= X[1:harmonics + 1].mean(axis=0)
    X[harmonics + 1:] -= l * (l * X[harmonics + 1:]).sum(axis=0) / (l ** 2).sum()
    return X


def _random_starts(robot: Robot, nlp: _NLP, starts: int, seed: int, period: float, harmonics: int, rest: bool,
                   ) -> list[FloatArray]:
    """Up to `starts` random feasible x (the module docstring) whose scaled regressor's condition number
    is below START_MAX_CONDITION (A = D Wᵀ W D's below its square: invertible in double precision);
    InputError if the robot cannot even stand still within the limits at any of the regular poses
    tried, ConvergenceError if no random path met the limits."""
    rng = np.random.default_rng(seed)
    poses = random_states(robot, 4 * starts + 8, seed)[0]
    omega, scale = 2 * math.pi / period, robot.geometry.scale
    out, still_ok, least = [], 0, math.inf
    for p0 in poses:
        still = np.zeros((2 * harmonics + 1, 3))
        still[0] = p0
        g = float(np.asarray(nlp.evaluate(still.ravel(order="F"))[0]).max())
        least = min(least, g)
        if not g < 0:
            continue
        still_ok += 1
        coefficients = rng.normal(0.0, 0.1 * scale * omega / math.sqrt(harmonics), (2 * harmonics, 3))
        for _ in range(START_SHRINKS):
            X = np.vstack([p0, coefficients])
            x = (_project_rest(X, harmonics) if rest else X).ravel(order="F")
            g_x, WD = nlp.evaluate(x)
            if np.asarray(g_x).max() < 0:
                if condition(WD) < START_MAX_CONDITION:
                    out.append(x)
                break
            coefficients = SHRINK * coefficients
        if len(out) == starts:
            break
    if not still_ok:
        raise InputError(f"no path meets the limits: even standing still at {len(poses)} regular poses of the "
                         f"workspace breaks one (by at least {least:.3g} of it, the limits scaled so that 0 is the "
                         "bound and 1 twice it): expected limits the robot can hold its own weight within (a higher "
                         "torque limit)")
    if not out:
        raise ConvergenceError(f"none of the random Fourier paths about {still_ok} regular poses met the limits with a "
                               f"regressor of condition number below {START_MAX_CONDITION:g}; try another seed, "
                               "a longer period or more samples")
    return out


def excitation(robot: Robot, period: float = defaults.EXCITATION_PERIOD, harmonics: int = defaults.EXCITATION_HARMONICS,
               samples: int = defaults.EXCITATION_SAMPLES, starts: int = defaults.EXCITATION_STARTS, seed: int = 0,
               max_torque: float | None = None, max_speed: float | None = None, rest: bool = True,
               max_iter: int = defaults.EXCITATION_MAX_ITER, exact_hessian: bool = False,
               time_budget: float = defaults.EXCITATION_TIME_BUDGET, progress: Progress | None = None) -> ExcitationResult:
    """An excitation trajectory: the periodic Fourier path within the robot's workspace and limits
    whose stacked, column-scaled base regressor has the least condition number IPOPT finds (module
    docstring).

    Parameters
    ----------
    robot : Robot
        A robot with inertial data (SI); with a drive, its ratings are the limits (motor side).
    period : float
        The period T of the Fourier series, s (> 0).
    harmonics : int
        Harmonics N per axis (>= 1; >= 2 with `rest`).
    samples : int
        Samples over one period, both ends included (the regressor is stacked over them).
    starts : int
        IPOPT starts from random feasible paths.
    seed : int
        The starts' seed (>= 0): the same seed gives the same result.
    max_torque, max_speed : float or None
        Limits on every drive's torque (N·m) and speed (rad/s), at every sample: motor side for a
        robot with a drive (replacing its peak_torque, max_speed rating), joint side without one.
    rest : bool
        Start (and end) at rest: ṗ(0) = p̈(0) = 0.
    max_iter : int
        IPOPT iterations per start.
    exact_hessian : bool
        IPOPT with the exact Hessian of the Lagrangian in place of the quasi-Newton one: it converges
        (to KKT points) where the quasi-Newton iterates stop at max_iter, at about five times the
        cost per iteration (the module docstring).
    time_budget : float
        Seconds for all the IPOPT starts together (> 0): each start stops at its share (a start that
        ends early leaves its rest to the next), and its best feasible iterate counts.
    progress : Progress or None
        Where IPOPT's iterations are reported (None: core.progress.current()).

    Returns
    -------
    ExcitationResult
        The trajectory, its condition number and its start's, the limits and peaks, IPOPT's status
        and the KKT residuals.

    Raises
    ------
    InputError
        If an argument is malformed, or no path meets the limits (the robot cannot stand still within them).
    ConvergenceError
        If no start ends in a feasible solution.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> result = excitation(preset("thesis-dynamics-servo"), harmonics=3, samples=41, starts=1)  # doctest: +SKIP
    >>> result.condition < result.start_condition  # doctest: +SKIP
    True
    """
    instance("robot", robot, Robot)
    robot.require_inertial()
    robot.explicit_friction("an excitation trajectory (its NLP would need the fixed point inside)")
    period = finite_number("period", period)
    if not period > 0:
        raise InputError(f"the period must be > 0 s, got {period!r}")
    rest = flag("rest", rest)
    harmonics = count("harmonics", harmonics, 2 if rest else 1, MAX_HARMONICS,
                      " (at rest at t = 0, one harmonic per axis cannot move)" if rest else "")
    starts = count("starts", starts, 1, MAX_STARTS)
    seed = count("seed", seed, 0)
    max_iter = count("max_iter", max_iter, 1)
    exact_hessian = flag("exact_hessian", exact_hessian)
    time_budget = finite_number("time budget", time_budget)
    if not time_budget > 0:
        raise InputError(f"the time budget must be > 0 s, got {time_budget!r}")
    limits_given = {}
    for name, value in (("max torque", max_torque), ("max speed", max_speed)):
        value = optional_number(name, value)
        if value is not None and not value > 0:
            raise InputError(f"{name} must be > 0, got {value!r}")
        limits_given[name] = value
    progress = resolve(progress)
    base = base_parameters(robot)
    least = max(4 * harmonics + 1, -(-base.count // 3) + 1)
    samples = count("samples", samples, least, MAX_SAMPLES,
                    f" (at least 4 per period of the highest harmonic and {base.count} regressor rows)")
    limits = _limits(robot, limits_given["max torque"], limits_given["max speed"])
    t = np.linspace(0.0, period, samples)
    begin = time.perf_counter()
    nlp = _transcribe(robot, base, limits, t, period, harmonics, rest)
    xs = _random_starts(robot, nlp, starts, seed, period, harmonics, rest)
    report = _BestFeasible(nlp)
    solver = ca.nlpsol("rrrt_excitation", "ipopt", {"x": nlp.x, "f": nlp.f, "g": nlp.g},
                       {"print_time": False, "show_eval_warnings": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                        "ipopt.max_iter": max_iter, "ipopt.tol": defaults.EXCITATION_TOL,
                        "ipopt.hessian_approximation": "exact" if exact_hessian else "limited-memory",
                        "ipopt.max_resto_iter": MAX_RESTORATION, "iteration_callback": report})
    runs: list[ExcitationStart] = []
    best: tuple[float, float, FloatArray, str, int, dict[str, float] | None, float] | None = None
    solving = time.perf_counter()
    for i, x0 in enumerate(xs):
        start_condition = condition(nlp.evaluate(x0)[1])
        with progress.start(f"excitation: IPOPT start {i + 1} of {len(xs)}", max_iter, "it") as bar:
            # each start its share of the budget, what an earlier one left over included
            report.report_to(bar, solving + time_budget * (i + 1) / len(xs))
            sol = solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        status, iterations = solver.stats()["return_status"], int(solver.stats()["iter_count"])
        if status == "Maximum_Iterations_Exceeded" and iterations < max_iter:  # at MAX_RESTORATION
            status = RESTORATION_STOP
        final = np.asarray(sol["x"]).ravel()
        if report.feasible(final):  # IPOPT's end point: its KKT residuals say how near optimal it is
            x, f, kkt = final, float(sol["f"]), kkt_residuals(nlp, final, np.zeros(0), sol)
        elif report.best is not None:  # an infeasible end (iteration limit): the best feasible iterate
            (f, x), kkt = report.best, None
        else:
            runs.append(ExcitationStart(start_condition, None, status, iterations))
            continue
        reached = condition(nlp.evaluate(x)[1])
        runs.append(ExcitationStart(start_condition, reached, status, iterations))
        if best is None or reached < best[0]:
            best = (reached, start_condition, x, status, iterations, kkt, f)
    if best is None:
        raise ConvergenceError(f"none of the {len(xs)} IPOPT starts reached a feasible point ("
                               + ", ".join(r.status for r in runs) + "); try more starts or another seed")
    reached, start_condition, x, status, iterations, kkt, f = best
    X = x.reshape(3, -1).T
    motion = FourierMotion(period, X[0], X[1:harmonics + 1].T, X[harmonics + 1:].T)
    trajectory = Trajectory("excitation", t, *motion(t, np), motion=motion)
    torque, speed = (np.asarray(v) for v in nlp.torques(x))
    peaks = {"torque": float(np.abs(torque).max()), "speed": float(np.abs(speed).max()),
             "rms_torque": float(np.sqrt((torque[::2] ** 2).mean(axis=0)).max())}  # over the samples
    between = _between_samples(robot, motion, limits, samples)
    if between > 0:
        warnings.warn(f"the excitation breaks a limit between its samples (by {between:.3g} of the limit, scaled as "
                      f"the NLP's, at {BETWEEN} points per interval); give more samples", RRRTWarning, stacklevel=2)
    return ExcitationResult(robot, trajectory, motion, reached, start_condition, math.exp(f), tuple(runs), base, limits,
                            "motor" if robot.drive is not None else "joint", peaks, between, status, iterations,
                            time.perf_counter() - begin, kkt)
