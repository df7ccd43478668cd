"""Energy- and time-optimal motion between waypoints (direct collocation, CasADi + IPOPT).

The platform's motion is discretised at N + 1 knots t_i = i h, h = T / N, with position p_i,
velocity v_i and acceleration a_i at each. Between knots the acceleration is linear (the jerk is
piecewise constant), so the collocation constraints

    v_i+1 = v_i + h (a_i + a_i+1) / 2,    p_i+1 = p_i + h (v_i + v_i+1) / 2 − h² (a_i+1 − a_i) / 12

hold exactly for that continuous motion (`PlanResult.resample` evaluates it anywhere). The
inverse dynamics, the reach margins, the singularity margin and the drive bounds are imposed at
the knots and at the interval midpoints, and the energy metric is Simpson's rule over them, in its
epigraph form (energy.py): with the knots alone, a non-smooth metric such as max(P, 0) would be
minimised by motions that spend their energy between the knots, where nothing looks.

Waypoints are passed at knots, each segment getting a number of intervals proportional to its time
in the reference motion: cycloidal moves from rest to rest whose durations are proportional to the
square root of their lengths (equal peak acceleration on every move), scaled to the duration.
That reference is also the comparison and the start: the planned motion is never worse.

Every sample (knot or midpoint) has its own variables p, ṗ, p̈, the midpoints tied to their knots
by linear equations, so each nonlinear function sees one sample and the Lagrangian's Hessian is
block diagonal. The waypoints, the duration, the robot's parameters and the bounds' values are
parameters of the NLP, so one NLP serves every plan of the same structure (intervals, waypoint
count, metric, which bounds, friction, drive): its functions and their derivatives are compiled
once into the cache (batch.compiled_library) and loaded by later runs.
"""
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from rrrt_runtime._generated.layout import JOINT_COUNT, LEGS

from ..compute.batch import compiled_library
from ..core import defaults
from ..core.errors import (
    ConvergenceError,
    InputError,
    UnreachableError,
    choice,
    finite_array,
    flag,
    instance,
    optional_number,
)
from ..core.progress import Progress, resolve
from ..core.tolerances import PARALLEL_SINGULAR_TOL
from ..core.types import FloatArray
from ..model import assembly as model
from ..model.drives import DRIVE_NAMES, drive_vector, motor_side
from ..model.dynamics import DEFAULT_BRANCH, N_GEOM, inverse_dynamics, parameter_vector
from ..model.energy import ELECTRICAL, METRICS, MINIMISABLE, ZERO, energies, epigraph, epigraph_rows, terms
from ..model.kinematics import inverse_kinematics_batch
from ..model.feasibility import regular, require_above_base
from ..model.robot import L3_ENTRIES, Robot
from ..model.trajectory import Trajectory, point_to_point
from .optimize import IterationReport, interrupts_raised, torque_function

#: The compiled NLP's name in the cache (`rrrt cache` lists its entries).
SOLVER_NAME = "rrrt_plan"


@dataclass(frozen=True)
class PlanProblem:
    """What to plan: through `waypoints` (W, 3) m in `duration` s, or as fast as the bounds allow."""

    robot: Robot
    waypoints: np.ndarray
    duration: float | None = None  # s; None with time_optimal
    time_optimal: bool = False
    metric: str = defaults.METRIC
    max_torque: float | None = None  # N·m per drive (motor side for a robot with a drive)
    max_speed: float | None = None  # rad/s per drive (motor side for a robot with a drive)
    intervals: int = defaults.PLAN_INTERVALS
    rest: bool = False  # at rest (v = a = 0) at the first and last waypoint

    def __post_init__(self) -> None:
        instance("robot", self.robot, Robot)
        for name in ("duration", "max_torque", "max_speed"):
            object.__setattr__(self, name, optional_number(name.replace("_", " "), getattr(self, name)))
        for name in ("time_optimal", "rest"):
            object.__setattr__(self, name, flag(name.replace("_", "-"), getattr(self, name)))
        choice("metric", self.metric, METRICS)
        self.robot.require_inertial()
        W = finite_array("waypoints", self.waypoints, (None, 3))
        if len(W) < 2:
            raise InputError(f"a plan needs at least 2 waypoints, got {len(W)}")
        if np.any(np.linalg.norm(np.diff(W, axis=0), axis=1) == 0):
            raise InputError("consecutive waypoints must differ")
        object.__setattr__(self, "waypoints", W)
        if self.time_optimal == (self.duration is not None):
            raise InputError("give either a duration or time-optimal planning, not both and not neither")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0):
            raise InputError(f"the duration must be > 0 s, got {self.duration!r}")
        if self.time_optimal and self.max_torque is None:
            raise InputError("time-optimal planning needs a torque bound: without one the accelerations are "
                             "unbounded and the motion can be made ever faster (no fastest motion exists)")
        if self.time_optimal and not self.rest:
            raise InputError("time-optimal planning needs rest at the first and last waypoint (rest=True, "
                             "--rest): with free end velocities the motion can start and end ever faster, so no "
                             "fastest motion exists")
        for name in ("max_torque", "max_speed"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InputError(f"{name.replace('_', ' ')} must be > 0, got {value!r}")
        if self.metric not in MINIMISABLE:
            raise InputError(f"the {self.metric} work cannot be minimised (it is the change of potential energy "
                             f"plus losses); choose {', '.join(MINIMISABLE[:-1])} or {MINIMISABLE[-1]}")
        self.robot.explicit_friction("motion planning (its NLP would need the fixed point inside)")
        if self.metric in ELECTRICAL and self.robot.drive is None:
            raise InputError(f"the {self.metric} energy needs the robot's drive; robot '{self.robot.name}' has "
                             "none", topic="no-drive")
        if not (isinstance(self.intervals, (int, np.integer)) and len(W) - 1 <= self.intervals <= defaults.PLAN_MAX_INTERVALS):
            raise InputError(f"intervals must be an integer from {len(W) - 1} (one per segment) to "
                             f"{defaults.PLAN_MAX_INTERVALS}, got {self.intervals!r}")
        require_above_base(W, "the waypoints")
        ik = inverse_kinematics_batch(self.robot, W, elbow=DEFAULT_BRANCH[0], wrist=DEFAULT_BRANCH[1])
        bad = np.flatnonzero(~regular(ik))
        if bad.size:
            i = int(bad[0])
            raise UnreachableError(f"waypoint {i + 1} {W[i].tolist()} is outside the workspace (or singular) "
                                   "of the robot's default branches")
        # The reach margins hold at every sample of the plan, the waypoints too: no duration or bound helps.
        L3 = np.array(self.robot.geometry.L3)
        cos2, y = np.abs(np.cos(ik.q[:, :, 1])), np.abs(L3 * np.sin(ik.q[:, :, 2]))
        close = np.flatnonzero(((cos2 > 1 - defaults.MARGIN_COS_THETA2) | (y > L3 - defaults.MARGIN_Y)).any(axis=1))
        if close.size:
            i = int(close[0])
            raise UnreachableError(f"waypoint {i + 1} {W[i].tolist()} is within the plan's reach margins of a singular "
                                   f"configuration (|cos θ2| = {cos2[i].max():.6g}, at most "
                                   f"{1 - defaults.MARGIN_COS_THETA2:g}; |y_k| = {y[i].max():.6g} m, at most L3 − "
                                   f"{defaults.MARGIN_Y:g} m); expected a waypoint further inside the workspace")

    def segment_intervals(self) -> NDArray[np.int_]:
        """Intervals per segment: proportional to the reference's time on it, at least one each."""
        weights = np.sqrt(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1))
        n = np.maximum(1, np.floor(weights / weights.sum() * self.intervals)).astype(int)
        while n.sum() < self.intervals:  # the largest remainders get the rest
            n[np.argmax(weights / weights.sum() * self.intervals - n)] += 1
        while n.sum() > self.intervals:
            n[np.argmax(n)] -= 1
        return n


@dataclass(frozen=True)
class PlanResult:
    problem: PlanProblem
    trajectory: Trajectory  # the knots and the interval midpoints (t, p, pd, pdd), h/2 apart
    energy: float  # the metric of the planned motion itself (Motion.energy: dense, not the NLP's quadrature)
    duration: float  # s
    iterations: int
    seconds: float
    active: tuple[str, ...]  # the bounds that hold with equality somewhere (by IPOPT's multipliers)
    status: str
    reference: Trajectory  # the cycloidal motion through the same waypoints, at the same knots
    reference_energy: float | None  # None where no like-for-like comparison exists (comparison says why)
    motion: "Motion"  # the planned motion evaluated densely: energy, its error, peaks, bound excess
    reference_motion: "Motion | None"  # the same for the reference (None where it is not compared)
    comparison: str  # why the reference is or is not compared
    quadrature_energy: float  # the NLP's objective: Simpson's rule over the knots and midpoints
    kkt: dict[str, float] | None = None  # first-order optimality residuals, with plan(..., check_kkt=True)

    def resample(self, samples: int) -> Trajectory:
        """The planned continuous motion (linear acceleration between knots) at `samples` times."""
        return _resample(self.trajectory, samples)


def _resample(knots: Trajectory, samples: int) -> Trajectory:
    """The motion of linear acceleration between the knots of `knots` (every other sample: the
    others are the midpoints) at `samples` evenly spaced times."""
    tr = Trajectory(knots.name, knots.t[::2], knots.p[::2], knots.pd[::2], knots.pdd[::2])
    t = np.linspace(0.0, tr.t[-1], samples)
    i = np.clip(np.searchsorted(tr.t, t, side="right") - 1, 0, len(tr.t) - 2)
    h = (tr.t[1] - tr.t[0])
    s = (t - tr.t[i])[:, None]
    a0, a1 = tr.pdd[i], tr.pdd[i + 1]
    jerk = (a1 - a0) / h
    pdd = a0 + jerk * s
    pd = tr.pd[i] + a0 * s + jerk * s ** 2 / 2
    p = tr.p[i] + tr.pd[i] * s + a0 * s ** 2 / 2 + jerk * s ** 3 / 6
    return Trajectory(f"{tr.name} (resampled)", t, p, pd, pdd)


@dataclass(frozen=True)
class Motion:
    """A motion evaluated densely (PLAN_DENSE_SAMPLES per interval) by the inverse dynamics: its
    metric (Simpson's rule) and that rule's error estimate (the change from half the samples), the
    peaks of the drive torque and speed (on the side the bounds apply to) and of the platform speed,
    and by how much (relative, > 0 only where broken) the torque and speed bounds are exceeded."""

    energy: float
    energy_error: float
    peak_torque: float  # N·m
    peak_speed: float  # rad/s
    peak_platform_speed: float  # m/s
    excess: dict[str, float]  # {"torque": ..., "speed": ...} for the bounds given


def evaluate_motion(problem: PlanProblem, trajectory: Trajectory) -> Motion:
    """Motion of `trajectory` (sampled PLAN_DENSE_SAMPLES per interval, an even number of intervals)."""
    res = inverse_dynamics(problem.robot, trajectory)
    assert res.tau is not None and res.power is not None and res.qd is not None  # every output: the default
    torque, speed = res.tau, res.qd[:, :, 0]
    if res.motor is not None:
        torque, speed = res.motor.motor_torque, res.motor.motor_speed
    # (a motor side exactly for a robot with a drive)
    drive = None if res.motor is None or problem.robot.drive is None else (problem.robot.drive,
                                                                           res.motor.electrical_power)
    t = trajectory.t

    def simpson(step: int) -> dict[str, float]:
        T, tau, power = t[::step], res.tau[::step], res.power[::step]  # type: ignore[index]  # asserted above
        d = None if drive is None else (drive[0], drive[1][::step])
        return energies(T, tau, power, d, np.asarray(_simpson_weights((len(T) - 1) // 2, T[2] - T[0])).ravel())

    fine, coarse = simpson(1)[problem.metric], simpson(2)[problem.metric]
    peaks = {"torque": float(np.abs(torque).max()), "speed": float(np.abs(speed).max())}
    bounds = {"torque": problem.max_torque, "speed": problem.max_speed}
    excess = {k: max(peaks[k] / b - 1, 0.0) for k, b in bounds.items() if b is not None}
    return Motion(fine, abs(fine - coarse), peaks["torque"], peaks["speed"],
                  float(np.linalg.norm(trajectory.pd, axis=1).max()), excess)


def reference(problem: PlanProblem, t: FloatArray) -> Trajectory:
    """The cycloidal motion through the waypoints at times t (0..T), rest at every waypoint, each move
    taking the time of its share of intervals."""
    n = problem.segment_intervals()
    return point_to_point(problem.waypoints, n / n.sum() * t[-1], t, "cycloidal", "cycloidal")


def _require_reachable_start(problem: PlanProblem, P: FloatArray) -> None:
    """UnreachableError if the start's path P (2N + 1, 3) leaves the workspace: IPOPT cannot start from
    a point where the model is undefined (it would end in Invalid_Number_Detected)."""
    ik = inverse_kinematics_batch(problem.robot, P, elbow=DEFAULT_BRANCH[0], wrist=DEFAULT_BRANCH[1])
    bad = np.flatnonzero(~ik.ok)
    if bad.size:
        segment = int(np.searchsorted(np.cumsum(problem.segment_intervals()), bad[0] // 2, side="right"))
        raise UnreachableError(f"the straight path from waypoint {segment + 1} to waypoint {segment + 2}, where the "
                               f"plan starts, leaves the workspace at p = {np.round(P[bad[0]], 9).tolist()} m; "
                               "add waypoints that keep it inside the workspace")


def _require_physical_duration(problem: PlanProblem, ref: Trajectory) -> None:
    """InputError if even the reference motion (cycloidal moves, ref) needs torques beyond any drive
    in the duration: the plan would be a numerical exercise (IPOPT fails on accelerations of
    1e10 m/s², and a bound is not what is wrong)."""
    tau = inverse_dynamics(problem.robot, ref, outputs=("tau",)).tau
    assert tau is not None and problem.duration is not None  # asked for; called for a fixed duration only
    peak = float(np.abs(tau).max())
    if not peak <= defaults.SIM_TORQUE_LIMIT:
        # the inertial torques grow as 1/T²: this is about where the reference stays within it
        shortest = problem.duration * math.sqrt(peak / defaults.SIM_TORQUE_LIMIT)
        raise InputError(f"a duration of {problem.duration:g} s is outside the physical range: the cycloidal moves "
                         f"through the waypoints alone need {peak:.3g} N·m in it, beyond any drive "
                         f"({defaults.SIM_TORQUE_LIMIT:g} N·m); expected a duration of at least about "
                         f"{shortest:.2g} s")


def plan(problem: PlanProblem, progress: Progress | None = None, check_kkt: bool = False, compiled: bool | None = None
         ) -> PlanResult:
    """Plan the motion (see the module docstring).

    Parameters
    ----------
    problem : PlanProblem
        What to plan.
    progress : Progress or None
        Where IPOPT's iterations (with the objective) report (default core.progress.current()).
    check_kkt : bool
        Also give the first-order optimality residuals at the solution (the result's `kkt`, see
        kkt_residuals).
    compiled : bool or None
        Evaluate the NLP with its compiled functions (built into the cache on first use, which takes
        seconds), or with CasADi's interpreter (the same NLP, slower); None: compiled from
        defaults.PLAN_COMPILE_INTERVALS intervals on.

    Returns
    -------
    PlanResult
        The planned motion, its energy and duration, the active bounds, and the comparison with
        cycloidal moves through the same waypoints.

    Raises
    ------
    InputError
        If an argument is malformed, or the duration is outside the physical range.
    UnreachableError
        If the straight path between the waypoints, where the plan starts, leaves the workspace.
    ConvergenceError
        If IPOPT finds no feasible motion.
    """
    instance("problem", problem, PlanProblem)
    check_kkt = flag("check_kkt", check_kkt)
    if compiled is not None:
        flag("compiled", compiled)
    begin = time.perf_counter()
    progress = resolve(progress)
    with progress.start(f"the NLP: collocation on {problem.intervals} intervals", unit=None):
        nlp = _transcribe(problem)
    # the start: the cycloidal reference at a duration (for time-optimal planning, PLAN_TIME_GUESS)
    t0 = problem.duration if problem.duration is not None else defaults.PLAN_TIME_GUESS
    N, n = problem.intervals, 2 * problem.intervals + 1
    ref = reference(problem, np.linspace(0.0, t0, N + 1))
    knots = np.vstack([ref.p.T, ref.pd.T, ref.pdd.T])
    Z0 = _interleave(knots, _midpoints(knots, t0 / N))
    x0 = np.concatenate([Z0.ravel(order="F"), np.zeros(nlp.slack_rows * n), [t0] if problem.time_optimal else []])
    _require_reachable_start(problem, Z0[0:3].T)
    if problem.duration is not None:
        _require_physical_duration(problem, ref)
    compiled = _compiles(problem, compiled)
    iterations = IterationReport("rrrt_plan_iterations", nlp.x.numel(), nlp.g.numel(), nlp.p.numel())
    with progress.start("setting up IPOPT: the NLP's derivatives", unit=None):
        solver = _solver(nlp, compiled, iterations)
    p = _parameters(problem)
    what = "time-optimal" if problem.time_optimal else f"{t0:g} s"
    with interrupts_raised(), progress.start(f"IPOPT on {N} intervals ({what})", None, "it") as bar:
        iterations.report_to(bar)
        sol = solver(x0=x0, p=p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    stats = solver.stats()
    if not stats["success"]:
        status = stats.get("return_status", "IPOPT failed")
        g0 = np.asarray(nlp.sample.map(n)(Z0, p[nlp.theta])[0])
        if all(np.max(g0[rows]) <= 0 for _, rows, _ in nlp.bounds):  # the start itself is feasible
            raise ConvergenceError(f"IPOPT did not converge ({status}) although its start, the cycloidal moves through "
                                   "the waypoints, meets every constraint (" + _describe_bounds(problem) + "): a "
                                   "numerical failure, not a bound that is too tight; a duration of a more usual "
                                   "length, or other intervals, may converge")
        raise ConvergenceError(f"no feasible motion found ({status}): the waypoints may not be reachable within the "
                               "bounds (" + _describe_bounds(problem) + "); relax a bound or give a longer duration")
    x = np.asarray(sol["x"]).ravel()
    Z = x[:9 * n].reshape(n, 9)
    duration = float(x[-1]) if problem.duration is None else float(problem.duration)
    t = np.linspace(0.0, duration, n)
    planned = Trajectory("plan", t, Z[:, 0:3], Z[:, 3:6], Z[:, 6:9])
    g, tau, power, electrical = (np.asarray(v) for v in nlp.sample.map(n)(Z.T, p[nlp.theta]))
    drive = None if problem.robot.drive is None else (problem.robot.drive, electrical.T)
    quadrature = energies(t, tau.T, power.T, drive, np.asarray(_simpson_weights(N, duration / N)).ravel())
    if problem.time_optimal and duration <= defaults.PLAN_MIN_DURATION * (1 + defaults.PLAN_TOL):
        raise ConvergenceError(f"the time-optimal plan ended on the shortest duration the planner allows "
                               f"({defaults.PLAN_MIN_DURATION:g} s), a floor and not an optimum: the bounds ("
                               + _describe_bounds(problem) + ") do not limit how fast the motion can be")
    lam = np.asarray(sol["lam_g"]).ravel()[nlp.bound_rows].reshape(n, -1).T
    active = tuple(label for label, rows, scale in nlp.bounds if _active(g[rows] / scale, lam[rows] * scale))
    dense = defaults.PLAN_DENSE_SAMPLES * N + 1
    motion = evaluate_motion(problem, _resample(planned, dense))
    ref_motion, comparison = _compare(problem, reference(problem, np.linspace(0.0, duration, dense)))
    return PlanResult(problem, planned, motion.energy, duration, int(stats["iter_count"]),
                      time.perf_counter() - begin, active, stats["return_status"], reference(problem, t),
                      None if ref_motion is None else ref_motion.energy, motion, ref_motion, comparison,
                      quadrature[problem.metric], kkt_residuals(nlp, x, p, sol) if check_kkt else None)


def _active(g: FloatArray, lam: FloatArray) -> bool:
    """Whether a bound g ≤ 0 (scaled, per sample) holds with equality somewhere: where its scaled
    multiplier exceeds its slack. At IPOPT's solution λ (−g) is about the barrier parameter for every
    row, so an active row has λ ≫ −g and an inactive one −g ≫ λ; a fixed tolerance on g alone
    would call active rows inactive whenever their multiplier is small."""
    return bool(np.any((g >= 0) | (lam > -g)))


@dataclass(frozen=True)
class NLP:
    """An NLP as nlpsol takes it, with its bounds: min f(x, p) subject to lbg ≤ g ≤ ubg, lbx ≤ x ≤ ubx
    (what kkt_residuals reads)."""

    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


@dataclass(frozen=True)
class _NLP(NLP):
    """The transcription: x = [Z (9 x 2N + 1: p, ṗ, p̈ of every sample, column by column), slacks
    (rows x 2N + 1), T (time-optimal)], p = [waypoints, T (fixed duration), θ (robot and bounds)]."""

    sample: ca.Function  # (z, θ) -> (bounds g ≤ 0, τ, P, electrical power), one sample
    bound_rows: slice  # the sample bounds' rows within g (sample after sample)
    theta: slice  # θ within p
    slack_rows: int
    bounds: tuple[tuple[str, slice, float], ...]  # (label, rows of the sample's g, scale) for reporting the active ones


def _transcribe(problem: PlanProblem) -> _NLP:
    """The NLP of `problem`. Every nonlinear function (dynamics, margins, bounds) acts on one sample's
    own variables, so the Lagrangian's Hessian is block diagonal, 9 x 9 per sample (the midpoints are
    variables tied to their knots by linear equations); the energy's epigraph is linear in τ and P."""
    N, n = problem.intervals, 2 * problem.intervals + 1
    sample, bounds = _sample_function(problem)
    Z = ca.MX.sym("z", 9, n)
    W = ca.MX.sym("waypoints", 3, len(problem.waypoints))
    theta = ca.MX.sym("theta", sample.numel_in(1))
    T = ca.MX.sym("T")
    h = T / N
    knots = Z[:, 0::2]
    P, V, A = knots[0:3, :], knots[3:6, :], knots[6:9, :]
    equalities = [V[:, 1:] - V[:, :-1] - h * (A[:, :-1] + A[:, 1:]) / 2,
                  P[:, 1:] - P[:, :-1] - h * (V[:, :-1] + V[:, 1:]) / 2 + h ** 2 * (A[:, 1:] - A[:, :-1]) / 12,
                  Z[:, 1::2] - _midpoints(knots, h)]
    at = np.concatenate([[0], np.cumsum(problem.segment_intervals())])
    equalities.append(ca.horzcat(*(P[:, int(k)] for k in at)) - W)
    if problem.rest:
        equalities += [V[:, 0], V[:, N], A[:, 0], A[:, N]]
    g_bounds, tau, power, electrical = sample.map(n)(Z, theta)
    inequalities = [g_bounds]
    S = ca.MX.sym("slack", 0, n)
    if problem.time_optimal:
        f = T
    else:
        robot = problem.robot
        regeneration = _theta_blocks(problem)["drive"].start + DRIVE_NAMES.index("regeneration")
        drive_terms = (None, ZERO, False) if robot.drive is None else (electrical, theta[regeneration],
                                                                       robot.drive.shared_bus)
        pieces_of = terms(problem.metric, tau, power, *drive_terms)
        S = ca.MX.sym("slack", epigraph_rows(pieces_of), n)
        f, pieces_below, nonnegative = epigraph(pieces_of, _simpson_weights(N, h), S)  # type: ignore[assignment]  # an MX: S enters it
        # s ≥ 0 as constraints, not as bounds on s: bounds change IPOPT's path, to other local optima
        # of this non-convex problem
        inequalities += pieces_below + [-S[i, :] for i, nn in enumerate(nonnegative) if nn]
    equality, inequality = (ca.vertcat(*(ca.vec(e) for e in group)) for group in (equalities, inequalities))
    g = ca.vertcat(equality, inequality)
    lbg = np.concatenate([np.zeros(equality.numel()), np.full(inequality.numel(), -np.inf)])
    if problem.time_optimal:
        x, p = ca.vertcat(ca.vec(Z), ca.vec(S), T), ca.vertcat(ca.vec(W), theta)
        lbx = np.concatenate([np.full(x.numel() - 1, -np.inf), [defaults.PLAN_MIN_DURATION]])
    else:
        x, p = ca.vertcat(ca.vec(Z), ca.vec(S)), ca.vertcat(ca.vec(W), T, theta)
        lbx = np.full(x.numel(), -np.inf)
    bound_rows = slice(equality.numel(), equality.numel() + g_bounds.numel())
    return _NLP(x, p, f, g, lbx, np.full(lbx.shape, np.inf), lbg, np.zeros(g.numel()), sample, bound_rows,
                slice(p.numel() - theta.numel(), p.numel()), S.shape[0], bounds)


def _theta(problem: PlanProblem) -> dict[str, FloatArray]:
    """θ's blocks, in order: the dynamics' params, friction, drive, the torque and speed bounds, each
    empty where the problem has none."""
    robot = problem.robot
    return {"params": parameter_vector(robot),
            "friction": robot.friction.vector() if robot.friction is not None else np.zeros(0),
            "drive": drive_vector(robot.drive) if robot.drive is not None else np.zeros(0),
            "max_torque": np.array([] if problem.max_torque is None else [problem.max_torque]),
            "max_speed": np.array([] if problem.max_speed is None else [problem.max_speed])}


def _theta_blocks(problem: PlanProblem) -> dict[str, slice]:
    """Where each block of _theta lies in θ."""
    ends = np.cumsum([len(v) for v in _theta(problem).values()])
    return {name: slice(int(end - len(v)), int(end)) for (name, v), end in zip(_theta(problem).items(), ends)}


def _parameters(problem: PlanProblem) -> FloatArray:
    """The numeric p of _transcribe's NLP: waypoints, duration (fixed), then θ (_theta)."""
    duration = [] if problem.duration is None else [problem.duration]
    return np.concatenate([problem.waypoints.ravel(), duration, *_theta(problem).values()])


def _sample_function(problem: PlanProblem) -> tuple[ca.Function, tuple[tuple[str, slice, float], ...]]:
    """One sample's nonlinear functions, (z = (p, ṗ, p̈), θ) -> (the bounds g ≤ 0, τ, P, the
    motors' electrical power (0 x 1 without a drive)); the bounds' labels, rows of g and scales."""
    robot = problem.robot
    friction, drive = robot.friction is not None, robot.drive is not None
    z = ca.SX.sym("z", 9)
    blocks = _theta_blocks(problem)
    theta = ca.SX.sym("theta", blocks["max_speed"].stop)
    params, friction_in, drive_in, max_torque, max_speed = (theta[b] for b in blocks.values())
    inputs: list[Any] = [params, DEFAULT_BRANCH] + ([friction_in, ca.DM.zeros(LEGS, JOINT_COUNT)] if friction else [])  # SX, NumPy, DM
    tau, power, closure, qd1, qdd1 = torque_function(friction)(z[0:3], z[3:6], z[6:9], *inputs)
    geom = params[:N_GEOM]
    L3 = geom[L3_ENTRIES]
    _, reach, _ = model.robot_ik()(z[0:3], geom, DEFAULT_BRANCH)
    m = (defaults.MARGIN_COS_THETA2, defaults.MARGIN_Y)  # dynamics robots are SI: δ_y in m
    rows = [("|cos θ2| margin", reach[:, 1] ** 2 - (1 - m[0]) ** 2, 1.0),
            ("|y| margin", (reach[:, 0] * L3) ** 2 - (L3 - m[1]) ** 2, max(robot.geometry.L3) ** 2),
            ("parallel-singularity margin", PARALLEL_SINGULAR_TOL - closure, 1.0)]
    torque, speed, electrical = tau, qd1, ca.SX(0, 1)
    if drive:
        torque, speed, _, electrical = motor_side(tau, qd1, qdd1, drive_in)
    if problem.max_torque is not None:
        rows.append(("torque bound", torque ** 2 - max_torque ** 2, problem.max_torque ** 2))
    if problem.max_speed is not None:
        rows.append(("speed bound", speed ** 2 - max_speed ** 2, problem.max_speed ** 2))
    bounds, start = [], 0
    for label, expr, scale in rows:
        bounds.append((label, slice(start, start + expr.numel()), scale))
        start += expr.numel()
    g = ca.vertcat(*(expr for _, expr, _ in rows))
    # θ is data: no derivatives with respect to it (they would be most of the generated code)
    f = ca.Function("rrrt_plan_sample", [z, theta], [g, tau, power, electrical], ["z", "theta"],
                    ["g", "tau", "power", "electrical"], {"is_diff_in": [True, False]})
    return f, tuple(bounds)


# show_eval_warnings: a NaN at a trial point is IPOPT's to handle (it shortens the step); CasADi
# would print a line for each, by the thousand
_OPTIONS: dict[str, bool | int | float | str] = {"print_time": False, "show_eval_warnings": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.max_iter": defaults.IPOPT_MAX_ITER, "ipopt.tol": defaults.PLAN_TOL}


def prepare(problem: PlanProblem, compiled: bool | None = None) -> Path | None:
    """Build the compiled NLP that `plan(problem, compiled=compiled)` uses into the cache, if it is
    not there, and return its path (None where that plan is interpreted, or without a compiler): a
    caller with other work can build it ahead, on another thread, while the compiler runs on
    another core."""
    return _library(_transcribe(problem)) if _compiles(problem, compiled) else None


def _compiles(problem: PlanProblem, compiled: bool | None) -> bool:
    """Whether `plan(problem, compiled=compiled)` evaluates a compiled NLP (None: from
    defaults.PLAN_COMPILE_INTERVALS intervals on)."""
    return problem.intervals >= defaults.PLAN_COMPILE_INTERVALS if compiled is None else compiled


def _library(nlp: _NLP) -> Path | None:
    """The compiled NLP's library in the cache, built on first use; None without a compiler."""
    def write_source(folder: Path) -> None:
        solver = ca.nlpsol(SOLVER_NAME, "ipopt", _problem(nlp), {**_OPTIONS, "expand": False})
        gen = ca.CodeGenerator(f"{SOLVER_NAME}.c", {"with_header": False})
        for f in (solver.oracle(), *(solver.get_function(name) for name in solver.get_function())):
            gen.add(f)
        gen.generate(f"{folder}{os.sep}")

    source = ca.Function("nlp", [nlp.x, nlp.p], [nlp.f, nlp.g]).serialize()
    return compiled_library(SOLVER_NAME, (source,), write_source)


def _problem(nlp: _NLP) -> dict[str, ca.MX]:
    return {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}


def _solver(nlp: _NLP, compiled: bool, iterations: IterationReport) -> ca.Function:
    """IPOPT on the NLP, its functions from the compiled cache, or CasADi's interpreter without one;
    `iterations`: its iteration callback (optimize.IterationReport)."""
    library = _library(nlp) if compiled else None
    if library is not None:
        return ca.nlpsol(SOLVER_NAME, "ipopt", str(library), {**_OPTIONS, "iteration_callback": iterations})
    # expand=False: expanded to SX, the NLP's Hessian would hold 2N + 1 copies of the sample's
    # derivatives, whose set-up costs more than the faster iterations save
    return ca.nlpsol(SOLVER_NAME, "ipopt", _problem(nlp), {**_OPTIONS, "expand": False, "iteration_callback": iterations})


def kkt_residuals(nlp: NLP, x: FloatArray, p: FloatArray, sol: dict[str, ca.DM]) -> dict[str, float]:
    """First-order optimality at IPOPT's solution: the stationarity ‖∇f + Jᵀλ_g + λ_x‖∞ relative to
    ‖∇f‖∞, the largest violation of a constraint or bound, and the largest |λ_i g_i| of the
    inequalities and bounds (complementarity, g measured from its nearest bound), from the NLP's own
    derivatives."""
    lam = ca.MX.sym("lam_g", nlp.g.numel())
    grad_f = ca.gradient(nlp.f, nlp.x)
    kkt = ca.Function("kkt", [nlp.x, nlp.p, lam], [grad_f + ca.jacobian(nlp.g, nlp.x).T @ lam, grad_f, nlp.g])
    lam_g, lam_x = (np.asarray(sol[k]).ravel() for k in ("lam_g", "lam_x"))
    stationarity, gradient, g = (np.asarray(v).ravel() for v in kkt(x, p, lam_g))
    stationarity = stationarity + lam_x
    residuals = {"violation": 0.0, "complementarity": 0.0}
    for value, lam_v, lower, upper in ((g, lam_g, nlp.lbg, nlp.ubg), (x, lam_x, nlp.lbx, nlp.ubx)):
        residuals["violation"] = max(residuals["violation"],
                                     float(np.maximum(np.maximum(lower - value, value - upper), 0).max(initial=0.0)))
        slack = np.minimum(np.abs(value - lower), np.abs(upper - value))
        bounded = (lower < upper) & np.isfinite(slack)  # the inequalities with a bound
        residuals["complementarity"] = max(residuals["complementarity"],
                                           float(np.max(np.abs(lam_v[bounded] * slack[bounded]), initial=0.0)))
    return {"stationarity": float(np.abs(stationarity).max() / max(np.abs(gradient).max(), 1e-300)), **residuals}


def _midpoints(knots: Any, h: Any) -> Any:  # CasADi or NumPy, as knots
    """p, ṗ, p̈ half-way through each interval (9 x N) of the motion of linear acceleration between
    the knots (9 x N + 1: p, ṗ, p̈); CasADi or NumPy."""
    P, V, A = knots[0:3, :], knots[3:6, :], knots[6:9, :]
    jerk_h = A[:, 1:] - A[:, :-1]  # jerk times h
    Am = (A[:, :-1] + A[:, 1:]) / 2
    Vm = V[:, :-1] + h / 2 * A[:, :-1] + h / 8 * jerk_h
    Pm = P[:, :-1] + h / 2 * V[:, :-1] + h ** 2 / 8 * A[:, :-1] + h ** 2 / 48 * jerk_h
    return ca.vertcat(Pm, Vm, Am) if isinstance(knots, ca.MX) else np.vstack([Pm, Vm, Am])


def _interleave(knots: FloatArray, mids: FloatArray) -> FloatArray:
    """Knots and midpoints in time order (NumPy columns)."""
    out = np.empty((knots.shape[0], knots.shape[1] + mids.shape[1]))
    out[:, 0::2], out[:, 1::2] = knots, mids
    return out


def _simpson_weights(n: int, h: float | ca.MX) -> ca.DM | ca.MX:
    """Simpson's rule over n intervals with their midpoints: h/6 (1, 4, 2, 4, ..., 4, 1)."""
    pattern = np.ones(2 * n + 1)
    pattern[1::2], pattern[2:-1:2] = 4.0, 2.0
    return h / 6 * ca.DM(pattern).T


def _describe_bounds(problem: PlanProblem) -> str:
    side = "motor side" if problem.robot.drive is not None else "joint side"
    parts = ["every knot reachable with the margins", "clear of parallel singularities"]
    if problem.max_torque is not None:
        parts.append(f"|τ| ≤ {problem.max_torque:g} N·m ({side})")
    if problem.max_speed is not None:
        parts.append(f"|ω| ≤ {problem.max_speed:g} rad/s ({side})")
    return "; ".join(parts)


def _compare(problem: PlanProblem, ref: Trajectory) -> tuple[Motion | None, str]:
    """(the reference's Motion on the plan's dense samples, or None where it is no like-for-like
    comparison; a sentence saying which)."""
    if problem.time_optimal:
        return None, "a time-optimal plan has no reference at its duration"
    if not problem.rest:
        return None, ("not compared: the cycloidal moves start and end at rest, the plan's end velocities are "
                      "free (plan with rest, --rest, to compare)")
    try:
        motion = evaluate_motion(problem, ref)
    except (UnreachableError, InputError) as exc:
        return None, f"not compared: the cycloidal moves are not a motion of the robot ({exc})"
    if any(v > 0 for v in motion.excess.values()):
        return None, "not compared: the cycloidal moves break a bound"
    return motion, "cycloidal moves through the same waypoints in the same time, from rest to rest"
