"""Energy- and time-optimal motion between waypoints (direct collocation, casadi.Opti + IPOPT).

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
"""
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import defaults, model
from .drives import drive_vector, motor_side
from .dynamics import DEFAULT_BRANCH, inverse_dynamics, parameter_vector
from .energy import METRICS, ZERO, energies, epigraph, epigraph_rows, exact_integrand, terms
from .errors import ConvergenceError, InputError, UnreachableError
from .kinematics import inverse_kinematics_batch
from .optimize import dynamics_inputs, torque_function
from .robot import Robot
from .tolerances import ACTIVE_TOL, PARALLEL_SINGULAR_TOL
from .trajectory import Trajectory, point_to_point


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

    def __post_init__(self):
        from .errors import finite_array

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
        if self.time_optimal and self.max_torque is None and self.max_speed is None:
            raise InputError("time-optimal planning needs a torque or speed bound: without one the motion "
                             "can be made arbitrarily fast")
        for name in ("max_torque", "max_speed"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InputError(f"{name.replace('_', ' ')} must be > 0, got {value!r}")
        if self.metric not in METRICS:
            raise InputError(f"unknown metric '{self.metric}'; expected one of {', '.join(METRICS)}")
        if self.metric in ("net",):
            raise InputError("the net work cannot be minimised (it is the change of potential energy plus "
                             "losses); choose positive, absolute, bus, quadratic or electrical")
        if self.robot.friction is not None and self.robot.friction.load_dependent:
            raise InputError("planning with a load-dependent friction is not supported; plan without its "
                             "load-dependent part and check the result with the dynamics")
        if self.metric.startswith("electrical") and self.robot.drive is None:
            raise InputError(f"the {self.metric} energy needs the robot's drive; robot '{self.robot.name}' has "
                             "none", topic="no-drive")
        if not (isinstance(self.intervals, (int, np.integer)) and len(W) - 1 <= self.intervals <= defaults.PLAN_MAX_INTERVALS):
            raise InputError(f"intervals must be an integer from {len(W) - 1} (one per segment) to "
                             f"{defaults.PLAN_MAX_INTERVALS}, got {self.intervals!r}")
        ik = inverse_kinematics_batch(self.robot, W, elbow=DEFAULT_BRANCH[0], wrist=DEFAULT_BRANCH[1])
        bad = np.flatnonzero(~ik.ok | ik.singular.any(axis=1))
        if bad.size:
            i = int(bad[0])
            raise UnreachableError(f"waypoint {i + 1} {W[i].tolist()} is outside the workspace (or singular) "
                                   "of the robot's default branches")

    def segment_intervals(self):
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
    energy: float  # the metric over the plan (Simpson's rule on knots and midpoints)
    duration: float  # s
    iterations: int
    seconds: float
    active: tuple  # the bounds that hold with equality somewhere
    status: str
    reference: Trajectory  # the cycloidal motion through the same waypoints, at the same knots
    reference_energy: float | None  # None where the reference breaks a bound
    kkt: dict | None = None  # first-order optimality residuals, with plan(..., check_kkt=True)

    def resample(self, samples):
        """The planned continuous motion (linear acceleration between knots) at `samples` times."""
        knots = self.trajectory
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


def reference(problem, t):
    """The cycloidal motion through the waypoints at times t (0..T), rest at every waypoint, each move
    taking the time of its share of intervals."""
    n = problem.segment_intervals()
    return point_to_point(problem.waypoints, n / n.sum() * t[-1], t, "cycloidal", "cycloidal")


def plan(problem: PlanProblem, progress=None, check_kkt=False) -> PlanResult:
    """Plan the motion (see the module docstring); raises ConvergenceError if IPOPT finds no feasible motion.

    With `check_kkt`, the result's `kkt` holds the first-order optimality residuals of the NLP at
    the solution, evaluated from the problem's own derivatives and IPOPT's multipliers (see kkt_residuals)."""
    begin = time.perf_counter()
    robot, N, W = problem.robot, problem.intervals, problem.waypoints
    opti = ca.Opti()
    P, V, A = opti.variable(3, N + 1), opti.variable(3, N + 1), opti.variable(3, N + 1)
    T = opti.variable() if problem.duration is None else ca.DM(problem.duration)
    h = T / N
    opti.subject_to(V[:, 1:] == V[:, :-1] + h * (A[:, :-1] + A[:, 1:]) / 2)
    opti.subject_to(P[:, 1:] == P[:, :-1] + h * (V[:, :-1] + V[:, 1:]) / 2 - h ** 2 * (A[:, 1:] - A[:, :-1]) / 12)
    knots = np.concatenate([[0], np.cumsum(problem.segment_intervals())])
    for j, k in enumerate(knots):
        opti.subject_to(P[:, int(k)] == W[j])
    if problem.rest:
        opti.subject_to([V[:, 0] == 0, V[:, N] == 0, A[:, 0] == 0, A[:, N] == 0])
    # the motion at the knots and the interval midpoints (2N + 1 samples, h/2 apart), in time order
    Ps, Vs, As = _with_midpoints(P, V, A, h)
    robot_inputs = dynamics_inputs(robot, parameter_vector(robot), DEFAULT_BRANCH)
    tau, power, closure, qd1, qdd1 = torque_function(robot.friction is not None).map(Ps.shape[1])(
        Ps, Vs, As, *robot_inputs)
    bounds = _bounds(problem, opti, Ps, tau, qd1, qdd1, closure)
    w = _simpson_weights(N, h)
    electrical, regeneration, shared = _electrical(robot, tau, qd1, qdd1)
    drive_terms = (electrical, regeneration, shared)
    energy = ca.sum2(w * exact_integrand(problem.metric, tau, power, *drive_terms))
    if problem.time_optimal:
        opti.subject_to(T >= defaults.PLAN_MIN_DURATION)
        opti.minimize(T)
    else:
        pieces_of = terms(problem.metric, tau, power, *drive_terms)
        slack = opti.variable(epigraph_rows(pieces_of), w.shape[1])
        objective, pieces_below, nonnegative = epigraph(pieces_of, w, slack)
        epigraph_bounds = [c <= 0 for c in pieces_below] + [slack[i, :] >= 0 for i, nn in enumerate(nonnegative) if nn]
        if epigraph_bounds:  # a smooth metric (quadratic) has no slacks
            opti.subject_to(epigraph_bounds)
        opti.minimize(objective)
    # the start: the cycloidal reference at a duration (for time-optimal planning, the longest allowed)
    t0 = problem.duration if problem.duration is not None else defaults.PLAN_TIME_GUESS
    ref = reference(problem, np.linspace(0.0, t0, N + 1))
    opti.set_initial(P, ref.p.T)
    opti.set_initial(V, ref.pd.T)
    opti.set_initial(A, ref.pdd.T)
    if problem.time_optimal:
        opti.set_initial(T, t0)
    # expand=False: the SX expansion's setup (a symbolic Hessian of 2N + 1 copies of the dynamics)
    # costs more than its faster iterations save (twice as fast on 8 intervals, 1.3 times on 50)
    opti.solver("ipopt", {"expand": False, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                          "ipopt.max_iter": defaults.IPOPT_MAX_ITER, "ipopt.tol": defaults.PLAN_TOL})
    if progress:
        progress(f"IPOPT on {N} intervals ({'time-optimal' if problem.time_optimal else f'{t0:g} s'})")
    try:
        sol = opti.solve()
    except RuntimeError:
        stats = opti.stats()
        raise ConvergenceError(f"no feasible motion found ({stats.get('return_status', 'IPOPT failed')}): the "
                               "waypoints may not be reachable within the bounds (" + _describe_bounds(problem)
                               + "); relax a bound or give a longer duration") from None
    stats = opti.stats()
    duration = float(sol.value(T))
    t = np.linspace(0.0, duration, 2 * N + 1)
    planned = Trajectory("plan", t, *(np.asarray(sol.value(X)).T for X in (Ps, Vs, As)))
    energy = float(sol.value(energy))
    active = tuple(label for label, g, scale in bounds if np.max(sol.value(g)) > -ACTIVE_TOL * scale)
    ref = reference(problem, t)  # at the plan's knots and midpoints
    return PlanResult(problem, planned, energy, duration, int(stats["iter_count"]), time.perf_counter() - begin,
                      active, stats["return_status"], ref, _reference_energy(problem, ref),
                      kkt_residuals(opti, sol) if check_kkt else None)


def kkt_residuals(opti, sol):
    """First-order optimality at IPOPT's solution: the stationarity ‖∇f + Jᵀλ‖∞ relative to ‖∇f‖∞,
    the largest constraint violation, and the largest |λ_i g_i| of the inequalities (complementarity,
    g measured from its nearest bound), from the NLP's own derivatives."""
    x, lam = opti.x, opti.lam_g
    grad = ca.Function("kkt", [x, lam], [ca.gradient(opti.f, x) + ca.jacobian(opti.g, x).T @ lam, ca.gradient(opti.f, x),
                                         opti.g])
    xs, ls = sol.value(x), sol.value(lam)
    stationarity, gradient, g = (np.asarray(v).ravel() for v in grad(xs, ls))
    lbg, ubg = (np.asarray(sol.value(b)).ravel() for b in (opti.lbg, opti.ubg))
    violation = np.maximum(np.maximum(lbg - g, g - ubg), 0)
    slack = np.minimum(np.abs(g - lbg), np.abs(ubg - g))
    inequality = lbg < ubg
    return {"stationarity": float(np.abs(stationarity).max() / max(np.abs(gradient).max(), 1e-300)),
            "violation": float(violation.max(initial=0.0)),
            "complementarity": float(np.max(np.abs(ls * slack)[inequality], initial=0.0))}


def _with_midpoints(P, V, A, h):
    """Knots and interval midpoints in time order (3 x 2N + 1): the motion of linear acceleration
    between knots, evaluated half-way."""
    jerk_h = A[:, 1:] - A[:, :-1]  # jerk times h
    Am = (A[:, :-1] + A[:, 1:]) / 2
    Vm = V[:, :-1] + h / 2 * A[:, :-1] + h / 8 * jerk_h
    Pm = P[:, :-1] + h / 2 * V[:, :-1] + h ** 2 / 8 * A[:, :-1] + h ** 2 / 48 * jerk_h
    n = P.shape[1] - 1

    def interleave(knots, mids):
        columns = [knots[:, 0]]
        for i in range(n):
            columns += [mids[:, i], knots[:, i + 1]]
        return ca.horzcat(*columns)

    return interleave(P, Pm), interleave(V, Vm), interleave(A, Am)


def _simpson_weights(n, h):
    """Simpson's rule over n intervals with their midpoints: h/6 (1, 4, 2, 4, ..., 4, 1)."""
    pattern = np.ones(2 * n + 1)
    pattern[1::2], pattern[2:-1:2] = 4.0, 2.0
    return h / 6 * ca.DM(pattern).T


def _electrical(robot, tau, qd1, qdd1):
    if robot.drive is None:
        return None, ZERO, False
    _, _, _, power = motor_side(tau, qd1, qdd1, ca.DM(drive_vector(robot.drive)))
    return power, robot.drive.regeneration, robot.drive.shared_bus


def _bounds(problem, opti, P, tau, qd1, qdd1, closure):
    """Impose the reach, singularity and drive bounds at the knots; (label, g ≤ 0, scale) for reporting."""
    robot, n = problem.robot, P.shape[1]
    g = robot.geometry
    m = (defaults.MARGIN_COS_THETA2, defaults.MARGIN_Y)  # dynamics robots are SI: δ_y in m
    _, reach, _ = model.robot_ik().map(n)(P, g.vector(), DEFAULT_BRANCH)
    L3 = ca.repmat(ca.DM(g.L3), 1, n)
    out = [("|cos θ2| margin", reach[:, 1::2] ** 2 - (1 - m[0]) ** 2, 1.0),
           ("|y| margin", (reach[:, 0::2] * L3) ** 2 - (L3 - m[1]) ** 2, max(g.L3) ** 2),
           ("parallel-singularity margin", PARALLEL_SINGULAR_TOL - closure, 1.0)]
    torque, speed = tau, qd1
    if robot.drive is not None:
        torque, speed, _, _ = motor_side(tau, qd1, qdd1, ca.DM(drive_vector(robot.drive)))
    if problem.max_torque is not None:
        out.append(("torque bound", torque ** 2 - problem.max_torque ** 2, problem.max_torque ** 2))
    if problem.max_speed is not None:
        out.append(("speed bound", speed ** 2 - problem.max_speed ** 2, problem.max_speed ** 2))
    for _, expr, _ in out:
        opti.subject_to(ca.vec(expr) <= 0)
    return out


def _describe_bounds(problem):
    side = "motor side" if problem.robot.drive is not None else "joint side"
    parts = ["every knot reachable with the margins", "clear of parallel singularities"]
    if problem.max_torque is not None:
        parts.append(f"|τ| ≤ {problem.max_torque:g} N·m ({side})")
    if problem.max_speed is not None:
        parts.append(f"|ω| ≤ {problem.max_speed:g} rad/s ({side})")
    return "; ".join(parts)


def _reference_energy(problem, ref):
    """The reference's metric, or None where it breaks a drive bound (then it is no fair comparison)."""
    try:
        res = inverse_dynamics(problem.robot, ref)
    except (UnreachableError, InputError):
        return None
    torque, speed = res.tau, res.qd[:, :, 0]
    if res.motor is not None:
        torque, speed = res.motor.motor_torque, res.motor.motor_speed
    if (problem.max_torque is not None and np.abs(torque).max() > problem.max_torque) or \
            (problem.max_speed is not None and np.abs(speed).max() > problem.max_speed):
        return None
    drive = None if res.motor is None else (problem.robot.drive, res.motor.electrical_power)
    # the plan's own quadrature (Simpson on knots and midpoints), so that the two compare fairly
    weights = np.asarray(_simpson_weights(problem.intervals, ref.t[-1] / problem.intervals)).ravel()
    return energies(ref.t, res.tau, res.power, drive, weights)[problem.metric]
