"""Forward dynamics of the closed chain and its simulation, from the same generated model as the
inverse dynamics (no second model).

The drive torques of the inverse dynamics are affine in the platform acceleration,
τ = A(p) p̈ + b(p, ṗ), with A = ∂τ/∂p̈ (CasADi's jacobian of inverse_dynamics_function's τ) and
b = τ(p, ṗ, 0). With θ̇1 = J ṗ (J = ∂θ̇1/∂ṗ of the same model), the drives' power τᵀ θ̇1 = ṗᵀ Jᵀ τ
gives the equations of motion in platform coordinates

    M(p) p̈ + h(p, ṗ) = Jᵀ τ,    M = Jᵀ A,  h = Jᵀ b,

with M the (symmetric, positive definite away from singularities) mass matrix. Joint friction
that depends on the joint speeds only keeps τ affine in p̈ and enters b; a load-dependent Coulomb
part does not (its torque depends on p̈ through the joint loads) and is refused.

The simulation integrates x = (p, ṗ) with CasADi's integrators, in chunks between the output
times; after each chunk it checks that every leg still reaches the platform away from a singular
configuration, and stops with a message naming the time and the leg otherwise.

Controllers (torque laws, e = p_ref − p, gains kp in 1/s², kd in 1/s; "the controller's model" is
`controller_robot`, by default the plant itself):
- feedforward: τ = τ_ID(p_ref, ṗ_ref, p̈_ref), the inverse dynamics of the reference at the
  integrator's own times, open loop;
- computed-torque: τ = τ_ID(p, ṗ, p̈_ref + kd ė + kp e) at the measured state: with an exact model
  the error obeys ë + kd ė + kp e = 0;
- pd: τ = τ_ID(p_ref, ṗ_ref, p̈_ref) + A(p_ref) (kp e + kd ė), the feedforward plus a platform PD
  whose acceleration command is mapped to torques by the reference's A = J⁻ᵀ M (a gain schedule
  along the reference: no model evaluation at the measured state);
- none: τ = 0 (the robot falls under gravity, or coasts);
- given torques (t, τ) samples: linear interpolation in t.
The reference is the trajectory's own motion as a CasADi expression of t (circle, pick-and-place)
or, for samples from a file, the C² quintic Hermite interpolant of their (p, ṗ, p̈).

τ is the torque at the actuated joint: a robot's [drive] (gearbox, rotor inertia) is not part of
the plant.
"""
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from types import ModuleType
from typing import NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import JOINT_COUNT, LEGS

from ..core.csvfile import read_columns
from ..core.defaults import SIM_ATOL, SIM_KD, SIM_KP, SIM_METHOD, SIM_RTOL, SIM_TORQUE_LIMIT
from ..core.errors import InputError, Topic, UnreachableError, describe, finite_array, finite_number, flag, instance
from ..core.progress import Progress, resolve
from ..core.tolerances import MASS_MATRIX_TOL, PARALLEL_SINGULAR_TOL
from ..core.types import FloatArray, StrPath
from ..model.assembly import robot_ik
from ..model.dynamics import DEFAULT_BRANCH, N_FRICTION, N_PARAMS, inverse_dynamics_function, parameter_vector
from ..model.energy import energies
from ..model.kinematics import as_branch, commanded_theta1
from ..model.feasibility import LegStatus, inverse_measures, leg_fault, parallel_singularity, require_above_base
from ..model.robot import Robot
from ..model.trajectory import Trajectory

METHODS = ("cvodes", "idas")
#: Integrator steps per output interval at most: a smooth motion needs tens; thousands mean the
#: motion runs into a singular configuration, where accelerations grow without bound.
MAX_STEPS = 2000
#: Halvings of an output interval where the integrator fails, to locate the failure (to 1/64).
BISECTIONS = 6
#: A motion of time, motion(t, xp) -> (p, pd, pdd), in the namespace xp (casadi).
Motion = Callable[[ca.SX, ModuleType], tuple[ca.SX, ca.SX, ca.SX]]


def _symbols(friction: bool) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, list[ca.SX]]:
    p, pd = ca.SX.sym("p", 3), ca.SX.sym("pd", 3)
    params, branch = ca.SX.sym("params", N_PARAMS), ca.SX.sym("branch", 2, 3)
    extra = [ca.SX.sym("friction", N_FRICTION)] if friction else []
    return p, pd, params, branch, extra


def _inverse(friction: bool, p: ca.SX, pd: ca.SX, pdd: ca.SX, params: ca.SX | FloatArray, branch: ca.SX | FloatArray,
             extra: Sequence[ca.SX | FloatArray]) -> dict[str, ca.SX]:
    """Every output of the inverse dynamics as expressions ({name: SX}); no load-dependent friction."""
    args: dict[str, ca.SX | ca.DM | FloatArray] = dict(p=p, pd=pd, pdd=pdd, params=params, branch=branch)
    if friction:
        args.update(friction=extra[0], load=ca.DM.zeros(LEGS, JOINT_COUNT))
    return inverse_dynamics_function(friction).call(args)


def mass_matrix_function(friction: bool = False) -> ca.Function:
    """(p, pd, params, branch 2x3[, friction]) -> M, h, A, b, J, closure: M p̈ + h = Jᵀ τ with
    M = Jᵀ A, h = Jᵀ b, τ = A p̈ + b the inverse dynamics' torques and θ̇1 = J ṗ; closure as in
    the inverse dynamics (zero at a parallel singularity). Every parameter is symbolic.

    Parameters
    ----------
    friction : bool
        Take the friction coefficients as a last input (joint-speed friction only).

    Returns
    -------
    casadi.Function
        rrrt_mass_matrix (rrrt_mass_matrix_friction with friction), built once.

    Raises
    ------
    InputError
        If `friction` is not a bool.
    """
    return _mass_matrix_function(flag("friction", friction))


@cache
def _mass_matrix_function(friction: bool) -> ca.Function:
    p, pd, params, branch, extra = _symbols(friction)
    pdd = ca.SX.sym("pdd", 3)
    out = _inverse(friction, p, pd, pdd, params, branch, extra)
    A = ca.jacobian(out["tau"], pdd)
    b = ca.substitute(out["tau"], pdd, ca.DM.zeros(3))
    J = ca.jacobian(out["qd"][:, 0], pd)  # θ̇1 is linear in ṗ
    values = [J.T @ A, J.T @ b, A, b, J, out["closure"]]
    names = ["p", "pd", "params", "branch"] + (["friction"] if friction else [])
    return ca.Function("rrrt_mass_matrix_friction" if friction else "rrrt_mass_matrix",
                       [p, pd, params, branch, *extra], values, names, ["M", "h", "A", "b", "J", "closure"])


def forward_dynamics_function(friction: bool = False) -> ca.Function:
    """(p, pd, tau, params, branch 2x3[, friction]) -> pdd = M⁻¹ (Jᵀ τ − h), differentiable.

    Parameters
    ----------
    friction : bool
        Take the friction coefficients as a last input (joint-speed friction only).

    Returns
    -------
    casadi.Function
        rrrt_forward_dynamics (rrrt_forward_dynamics_friction with friction), built once.

    Raises
    ------
    InputError
        If `friction` is not a bool.
    """
    return _forward_dynamics_function(flag("friction", friction))


@cache
def _forward_dynamics_function(friction: bool) -> ca.Function:
    p, pd, params, branch, extra = _symbols(friction)
    tau = ca.SX.sym("tau", 3)
    M, h, _, _, J, _ = mass_matrix_function(friction)(p, pd, params, branch, *extra)
    names = ["p", "pd", "tau", "params", "branch"] + (["friction"] if friction else [])
    return ca.Function("rrrt_forward_dynamics_friction" if friction else "rrrt_forward_dynamics",
                       [p, pd, tau, params, branch, *extra], [ca.solve(M, J.T @ tau - h)], names, ["pdd"])


def model_inputs(robot: Robot) -> tuple[FloatArray, list[FloatArray]]:
    """(params, [friction vector]) of a robot for the functions above; refuses load-dependent friction."""
    instance("robot", robot, Robot)
    friction = robot.explicit_friction("the forward dynamics (it needs the torques affine in the acceleration)")
    return parameter_vector(robot), ([] if friction is None else [friction.vector()])


def forward_dynamics_at(robot: Robot, p: ArrayLike, pd: ArrayLike, tau: ArrayLike, branch: ArrayLike = DEFAULT_BRANCH
                        ) -> FloatArray:
    """The platform acceleration p̈ (3,) under drive torques tau (3,) at the state (p, pd).

    Parameters
    ----------
    robot : Robot
        The robot (no load-dependent friction).
    p, pd : array_like, shape (3,)
        The platform position (m) and velocity (m/s).
    tau : array_like, shape (3,)
        The torques at the actuated joints, N·m.
    branch : array_like, shape (2, 3)
        The elbow and wrist sign of each leg.

    Returns
    -------
    ndarray, shape (3,)
        p̈, m/s².

    Raises
    ------
    UnreachableError
        If p is below the base, or a leg cannot reach it or is singular there.
    InputError
        If an argument is malformed, the friction is load-dependent, or the mass matrix at p is not
        positive definite.

    Examples
    --------
    >>> from rrrt_runtime import preset, inverse_dynamics_at
    >>> robot = preset("thesis-dynamics")
    >>> tau = inverse_dynamics_at(robot, [0.2, 0, 1], [0, 0.6, 0], [-2, 0, 0]).tau
    >>> bool(np.abs(forward_dynamics_at(robot, [0.2, 0, 1], [0, 0.6, 0], tau) - [-2, 0, 0]).max() < 1e-12)
    True
    """
    params, extra = model_inputs(robot)
    p, pd, tau = (finite_array(name, v, (3,)) for name, v in (("p", p), ("pd", pd), ("tau", tau)))
    _check_state(robot, p, as_branch(branch), "the state")
    return np.asarray(forward_dynamics_function(bool(extra))(p, pd, tau, params, as_branch(branch), *extra)).ravel()


def _check_state(robot: Robot, p: FloatArray, branch: FloatArray, where: str) -> None:
    """UnreachableError where p is outside W+ or singular; InputError where the mass matrix there is
    not positive definite (M p̈ = Jᵀ τ − h then gives no p̈)."""
    require_above_base(p, where)
    _, _, status = robot_ik()(p, robot.geometry.vector(), branch)
    fault = leg_fault(status)
    if fault is not None:
        k, what = fault
        raise UnreachableError(f"{where}: leg {k + 1} {what} at p = {np.round(p, 9).tolist()} m")
    params, extra = model_inputs(robot)
    M = np.asarray(mass_matrix_function(bool(extra))(p, np.zeros(3), params, branch, *extra)[0])
    require_positive_definite(robot, M, where, "M p̈ = Jᵀ τ − h then determines no acceleration; the forward dynamics")


def require_positive_definite(robot: Robot, M: FloatArray, where: str, consequence: str) -> None:
    """InputError unless the mass matrix M (3x3, kg) is positive definite; `consequence` says what
    fails without it and what needs it (the message adds: "needs masses > 0")."""
    eig = np.linalg.eigvalsh((M + M.T) / 2)
    if not eig[0] > MASS_MATRIX_TOL * eig[-1]:
        raise InputError(f"robot '{robot.name}': the mass matrix at {where} is not positive definite (eigenvalues "
                         f"{np.round(eig, 12).tolist()} kg): {consequence} needs masses > 0 ([masses]: the "
                         "platform's or the links')")


# --- the reference and the torque laws -------------------------------------------------------------

def hermite_motion(trajectory: Trajectory) -> Motion:
    """motion(t, casadi) of a sampled trajectory: per interval the quintic matching p, ṗ, p̈ at both
    ends, so p, ṗ and p̈ are continuous (C²) and the samples are reproduced exactly."""
    t, P, V, A = (np.asarray(getattr(trajectory, f)) for f in ("t", "p", "pd", "pdd"))
    h = np.diff(t)[:, None]
    dp = P[1:] - P[:-1]
    v0, v1, a0, a1 = h * V[:-1], h * V[1:], h * h * A[:-1], h * h * A[1:]
    coeffs = [P[:-1], v0, a0 / 2, 10 * dp - 6 * v0 - 4 * v1 - (3 * a0 - a1) / 2,
              -15 * dp + 8 * v0 + 7 * v1 + (3 * a0 - 2 * a1) / 2, 6 * dp - 3 * (v0 + v1) - (a0 - a1) / 2]

    def motion(time: ca.SX, xp: ModuleType) -> tuple[ca.SX, ca.SX, ca.SX]:
        def lookup(values: FloatArray) -> ca.SX:  # the interval's value, piecewise constant in time
            return xp.pw_const(time, xp.DM(t[1:-1]), xp.DM(values))

        step = lookup(h[:, 0])
        s = (time - lookup(t[:-1])) / step
        c = [xp.vertcat(*(lookup(cj[:, i]) for i in range(3))) for cj in coeffs]
        p = sum(c[j] * s**j for j in range(6))
        pd = sum(j * c[j] * s**(j - 1) for j in range(1, 6)) / step
        pdd = sum(j * (j - 1) * c[j] * s**(j - 2) for j in range(2, 6)) / step**2
        return p, pd, pdd

    return motion


def _reference(trajectory: Trajectory, t: ca.SX) -> tuple[tuple[ca.SX, ca.SX, ca.SX], str]:
    """(p_ref, pd_ref, pdd_ref) as expressions of t, and whether they are the trajectory's own."""
    if callable(trajectory.motion):  # a Trajectory's motion is None or a function
        return trajectory.motion(t, ca), "exact"
    return hermite_motion(trajectory)(t, ca), "quintic Hermite interpolation of the samples (C²)"


class LawInputs(NamedTuple):
    """What a controller's torque law may read: the controller's model, the branch, the reference
    (p, ṗ, p̈ as expressions of t), the time t, the state x = (p, ṗ), the gains and given torques."""

    robot: Robot
    branch: np.ndarray
    reference: tuple
    t: ca.SX
    x: ca.SX
    kp: float
    kd: float
    torques: tuple | None


def _given_torques(c: LawInputs) -> ca.SX:
    samples_t, samples_tau = c.torques  # type: ignore[misc]  # this law is chosen with torques
    return ca.vertcat(*(ca.interpolant(f"tau{k + 1}", "linear", [samples_t], samples_tau[:, k])(c.t)
                        for k in range(LEGS)))


def _no_torques(c: LawInputs) -> ca.SX:
    return ca.SX.zeros(LEGS)


def _feedforward(c: LawInputs) -> ca.SX:
    params, extra = model_inputs(c.robot)
    pr, pdr, pddr = c.reference
    return _inverse(bool(extra), pr, pdr, pddr, params, c.branch, extra)["tau"]


def _computed_torque(c: LawInputs) -> ca.SX:
    params, extra = model_inputs(c.robot)
    (pr, pdr, pddr), p, pd = c.reference, c.x[:3], c.x[3:]
    return _inverse(bool(extra), p, pd, pddr + c.kd * (pdr - pd) + c.kp * (pr - p), params, c.branch, extra)["tau"]


def _pd(c: LawInputs) -> ca.SX:
    params, extra = model_inputs(c.robot)
    (pr, pdr, _), p, pd = c.reference, c.x[:3], c.x[3:]
    A = mass_matrix_function(bool(extra))(pr, pdr, params, c.branch, *extra)[2]
    return _feedforward(c) + A @ (c.kp * (pr - p) + c.kd * (pdr - pd))


@dataclass(frozen=True)
class Controller:
    """A torque law (the module docstring): τ as an expression of LawInputs, whether it feeds back
    the state through the gains kp, kd, and whether it evaluates the controller's model."""

    law: Callable[[LawInputs], ca.SX]
    feedback: bool
    uses_model: bool


#: Every controller by name, "torques" (given torques, interpolated) last: not a choice of its own.
CONTROLLER_LAWS = {"feedforward": Controller(_feedforward, feedback=False, uses_model=True),
                   "computed-torque": Controller(_computed_torque, feedback=True, uses_model=True),
                   "pd": Controller(_pd, feedback=True, uses_model=True),
                   "none": Controller(_no_torques, feedback=False, uses_model=False),
                   "torques": Controller(_given_torques, feedback=False, uses_model=False)}
CONTROLLERS = tuple(name for name in CONTROLLER_LAWS if name != "torques")


# --- simulation -------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated motion: samples at the output times t (N,), SI units."""

    robot: Robot
    trajectory: Trajectory  # the reference
    controller: str
    reference: str  # how the reference is evaluated: exactly, or interpolated from samples
    t: np.ndarray
    p: np.ndarray  # (N, 3) m
    pd: np.ndarray  # (N, 3) m/s
    p_ref: np.ndarray  # (N, 3) m
    tau: np.ndarray  # (N, 3) N·m, the torques applied
    theta1: np.ndarray  # (N, 3) rad, commanded (the true angle less theta1_offset)
    theta1d: np.ndarray  # (N, 3) rad/s
    integrator: dict  # method, rtol, atol, steps

    @property
    def error(self) -> FloatArray:
        """‖p − p_ref‖ per sample, m."""
        return np.linalg.norm(self.p - self.p_ref, axis=1)

    @property
    def max_error(self) -> float:
        return float(self.error.max())

    @property
    def rms_error(self) -> float:
        """The root mean square of the error over the samples, m."""
        return float(np.sqrt(np.mean(self.error ** 2)))

    @property
    def power(self) -> FloatArray:
        return self.tau * self.theta1d

    def energies(self) -> dict[str, float]:
        """Every mechanical energy metric of the applied torques (energy.energies, trapezoidal rule)."""
        return energies(self.t, self.tau, self.power)


#: The columns of a torque file (core.csvfile's convention): those of `rrrt dynamics --csv` and
#: `rrrt simulate --csv`; tau1..tau3 are the older names of the torques.
TORQUE_COLUMNS = (("t", "s"),) + tuple((f"tau_leg{k}", "N*m") for k in (1, 2, 3))
TORQUE_ALIASES = {f"tau{k}": f"tau_leg{k}" for k in (1, 2, 3)}


def read_torques(path: StrPath) -> "TorqueFile":
    """(t (N,), tau (N, 3)) from a CSV file with the columns t, tau_leg1..3 (s, N·m) among any others,
    as a TorqueFile: the checks of simulate name the file's lines."""
    data, first = read_columns(path, "torque file", TORQUE_COLUMNS, TORQUE_ALIASES, numbered=True)
    return TorqueFile(data[:, 0], data[:, 1:], os.fspath(path), first)


class TorqueFile(tuple[FloatArray, FloatArray]):
    """(t, tau) read from a file, which also knows the file and the line of its first sample, so that
    the checks of simulate name the file's lines (1-based, counting the header and comments)."""

    path: str
    first_line: int

    def __new__(cls, t: FloatArray, tau: FloatArray, path: str, first_line: int) -> "TorqueFile":
        self = super().__new__(cls, (t, tau))
        self.path, self.first_line = path, first_line
        return self

    def where(self, i: int) -> str:
        return f"{self.path}: line {self.first_line + i}"


def _checked_torques(torques: object, t0: float, t1: float) -> tuple[FloatArray, FloatArray]:
    if not (isinstance(torques, (tuple, list)) and len(torques) == 2):
        raise InputError(f"torques must be a pair (t (M,), tau (M, 3)), got {describe(torques)}")
    where = torques.where if isinstance(torques, TorqueFile) else (lambda i: f"torque sample {i + 1}")
    t = finite_array("torque sample times", torques[0], (None,))
    tau = finite_array("torques", torques[1], (len(t), 3))
    if len(t) < 2:
        raise InputError(f"given torques need at least 2 samples, got {len(t)}")
    bad: NDArray[np.intp] = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(f"{where(i)}: t = {t[i]!r} s does not follow the previous t = {t[i - 1]!r} s; expected "
                         "strictly increasing times")
    bad = np.argwhere(~(np.abs(tau) <= SIM_TORQUE_LIMIT))
    if bad.size:
        i, k = (int(v) for v in bad[0])
        raise InputError(f"{where(i)}: tau_leg{k + 1} = {tau[i, k]:g} N·m is beyond {SIM_TORQUE_LIMIT:g} N·m; "
                         "expected a drive torque")
    if t[0] > t0 or t[-1] < t1:
        origin = f"{torques.path}: " if isinstance(torques, TorqueFile) else ""
        raise InputError(f"{origin}the torques cover t = {t[0]:g}..{t[-1]:g} s, but the simulation runs over "
                         f"{t0:g}..{t1:g} s; give torques over the whole duration", topic=Topic.TORQUE_RANGE)
    return t, tau


def simulate(robot: Robot, trajectory: Trajectory, controller: str | None = None, kp: float | None = None,
             kd: float | None = None, initial_offset: ArrayLike = (0.0, 0.0, 0.0),
             controller_robot: Robot | None = None, torques: tuple[ArrayLike, ArrayLike] | None = None,
             duration: float | None = None, method: str = SIM_METHOD, rtol: float = SIM_RTOL,
             atol: float = SIM_ATOL, branch: ArrayLike = DEFAULT_BRANCH, progress: Progress | None = None
             ) -> Simulation:
    """Simulate the robot tracking `trajectory` (the reference) under a controller (module docstring).

    Parameters
    ----------
    robot : Robot
        The plant (no load-dependent friction); its [drive] is not part of it.
    trajectory : Trajectory
        The reference; output at its sample times (evenly spaced over `duration` if given).
    controller : str, optional
        One of CONTROLLERS (default feedforward), or None with `torques` to apply given torques.
    kp : float, optional
        Position gain, 1/s², > 0 (default SIM_KP); computed-torque and pd only.
    kd : float, optional
        Velocity gain, 1/s, > 0 (default SIM_KD); computed-torque and pd only.
    initial_offset : array_like, shape (3,)
        p(0) − p_ref(0), m; the plant starts at rest relative to the reference: ṗ(0) = ṗ_ref(0).
    controller_robot : Robot, optional
        The controller's model (same geometry; other masses, inertias, gravity or friction);
        default the plant.
    torques : tuple of array_like, optional
        (t (M,), tau (M, 3)) in s and N·m, interpolated linearly; a TorqueFile (read_torques) names
        its file's lines in messages.
    duration : float, optional
        Seconds to simulate (default the trajectory's).
    method : str
        The integrator, one of METHODS.
    rtol, atol : float
        The integrator's tolerances, 0 < rtol < 1, atol > 0.
    branch : array_like, shape (2, 3)
        The elbow and wrist sign of each leg.
    progress : Progress, optional
        Told of the simulated time, in s (default: the current one).

    Returns
    -------
    Simulation
        The state, reference, torques and actuated joint motion at the output times.

    Raises
    ------
    UnreachableError
        Naming the time and the leg if the motion meets a singular configuration, leaves the
        workspace or the integrator cannot continue.
    InputError
        If an argument is malformed or contradicts another (gains without feedback, a controller
        robot of another geometry, torques that do not cover the duration), or the torques become
        unusable.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> from rrrt_runtime.model.trajectory import circle
    >>> sim = simulate(preset("thesis-dynamics"), circle(samples=11), duration=0.2)
    >>> bool(sim.max_error < 1e-6)
    True
    """
    instance("robot", robot, Robot)
    instance("trajectory", trajectory, Trajectory)
    branch = as_branch(branch)
    if method not in METHODS:
        raise InputError(f"integrator method must be one of {', '.join(METHODS)}, got {method!r}")
    rtol, atol = (finite_number(name, v) for name, v in (("rtol", rtol), ("atol", atol)))
    if not (0 < rtol < 1 and atol > 0):
        raise InputError(f"integrator tolerances must satisfy 0 < rtol < 1 and atol > 0, got rtol = {rtol!r}, "
                         f"atol = {atol!r}")
    if controller is None:
        controller = "feedforward" if torques is None else "torques"
    elif torques is not None:
        raise InputError(f"given torques replace the controller; do not also ask for controller '{controller}'")
    if not isinstance(controller, str) or controller not in CONTROLLER_LAWS:
        raise InputError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    law = CONTROLLER_LAWS[controller]
    if not law.feedback and (kp is not None or kd is not None):
        raise InputError(f"controller '{controller}' has no feedback; the gains kp and kd apply to computed-torque "
                         "and pd only", topic=Topic.NO_GAINS)
    kp, kd = (finite_number(name, default if v is None else v)
              for name, v, default in (("kp", kp, SIM_KP), ("kd", kd, SIM_KD)))
    if law.feedback and not (kp > 0 and kd > 0):
        raise InputError(f"the gains must be > 0 (kp in 1/s², kd in 1/s), got kp = {kp!r}, kd = {kd!r}",
                         topic=Topic.GAINS)
    if controller_robot is None:
        controller_robot = robot
    else:
        instance("controller_robot", controller_robot, Robot)
        if not law.uses_model:
            raise InputError(f"controller '{controller}' uses no model; a controller robot makes no difference")
        if controller_robot.geometry != robot.geometry:
            raise InputError(f"the controller robot '{controller_robot.name}' has another geometry than the plant "
                             f"'{robot.name}' ({controller_robot.geometry} vs {robot.geometry}): the controller "
                             "measures the plant's platform and commands its drives, so its joint angles and "
                             "Jacobian would belong to another mechanism; vary masses, inertias, gravity or friction "
                             "only", topic=Topic.CONTROLLER_GEOMETRY)
    offset = finite_array("initial offset", initial_offset, (3,))
    t0 = float(trajectory.t[0])
    if duration is None:
        grid = np.array(trajectory.t, dtype=float)
    else:
        duration = finite_number("duration", duration)
        if not duration > 0:
            raise InputError(f"duration must be > 0 s, got {duration!r}")
        grid = np.linspace(t0, t0 + duration, len(trajectory.t))
    if trajectory.motion is None and grid[-1] > trajectory.t[-1]:
        raise InputError(f"trajectory '{trajectory.name}' has samples up to t = {trajectory.t[-1]:g} s only; "
                         f"the simulation cannot run to {grid[-1]:g} s")
    if torques is not None:
        torques = _checked_torques(torques, grid[0], grid[-1])
    model_inputs(robot)  # refuses load-dependent friction before any work

    t, x = ca.SX.sym("t"), ca.SX.sym("x", 6)
    reference, how = _reference(trajectory, t)
    tau = law.law(LawInputs(controller_robot, branch, reference, t, x, kp, kd, torques))
    params, extra = model_inputs(robot)
    pdd = forward_dynamics_function(bool(extra))(x[:3], x[3:], tau, params, branch, *extra)
    start, step, s = ca.SX.sym("t0"), ca.SX.sym("dt"), ca.SX.sym("s")
    # The chunk [t0, t0 + dt] in the unit time s, so one integrator serves every chunk.
    ode = ca.substitute(step * ca.vertcat(x[3:], pdd), t, start + s * step)
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": MAX_STEPS, "show_eval_warnings": False,
            "disable_internal_warnings": True}
    integrator = ca.integrator("rrrt_simulate", method, {"t": s, "x": x, "p": ca.vertcat(start, step), "ode": ode},
                               0.0, 1.0, opts)
    mm = mass_matrix_function(bool(extra))(x[:3], x[3:], params, branch, *extra)
    ik = robot_ik()(x[:3], robot.geometry.vector(), branch)
    observe = ca.Function("rrrt_observe", [t, x], [tau, ik[0][:, 0], mm[4] @ x[3:], ik[0], ik[2], mm[5],
                                                   ca.vertcat(*reference)])

    def look(ti: float, xi: FloatArray) -> list[FloatArray]:
        return [np.asarray(v) for v in observe(ti, xi)]

    p0 = np.asarray(ca.Function("rrrt_reference", [t], [ca.vertcat(*reference)])(grid[0])).ravel()
    state = np.concatenate([p0[:3] + offset, p0[3:6]])
    _check_state(robot, state[:3], branch, f"the initial state (reference plus offset {offset.tolist()} m)")
    steps = 0

    def advance(ta: float, tb: float, xa: FloatArray, depth: int = BISECTIONS) -> FloatArray:
        """The state at tb from xa at ta; where the integrator fails, halve the interval to locate it."""
        nonlocal steps
        try:
            xb = np.asarray(integrator(x0=xa, p=[ta, tb - ta])["xf"]).ravel()
        except RuntimeError:
            if depth == 0:
                obs = look(ta, xa)
                _check_sample(obs, ta, controller, xa)  # the torques, as at every sample
                raise UnreachableError(f"the simulation stopped at t = {ta:.6g} s: the integrator ({method}) cannot "
                                       f"continue; {_stall_cause(obs, controller, kp, kd)}") from None
            mid = (ta + tb) / 2
            return advance(mid, tb, advance(ta, mid, xa, depth - 1), depth - 1)
        steps += int(integrator.stats()["nsteps"])
        return xb

    states = [state]
    with resolve(progress).start("simulate", float(grid[-1] - grid[0]), "s") as bar:
        for i in range(len(grid) - 1):
            _check_sample(look(grid[i], state), grid[i], controller, state)
            state = advance(grid[i], grid[i + 1], state)
            states.append(state)
            bar.update(float(grid[i + 1] - grid[i]), f"{steps} integrator steps")
    _check_sample(look(grid[-1], state), grid[-1], controller, state)
    X = np.array(states)
    obs = [look(ti, xi) for ti, xi in zip(grid, X)]
    tau_s, theta1, theta1d = (np.array([o[j].ravel() for o in obs]) for j in range(3))
    p_ref = np.array([o[6].ravel()[:3] for o in obs])
    return Simulation(robot, trajectory, controller, how, grid, X[:, :3], X[:, 3:], p_ref, tau_s,
                      commanded_theta1(robot, theta1), theta1d,
                      {"method": method, "rtol": rtol, "atol": atol, "steps": steps})


def _closest(obs: Sequence[FloatArray]) -> str:
    """Which leg is closest to a singular configuration, for a message."""
    q = obs[3]
    if not np.isfinite(q).all():
        k = int(np.argmax(~np.isfinite(q).all(axis=1)))
        return f"leg {k + 1} cannot reach the platform"
    sin2, cos3 = inverse_measures(q)
    k = int(np.argmin(np.minimum(sin2, cos3)))
    return (f"leg {k + 1} is closest to a singular configuration (|sin θ2| = {sin2[k]:.3g}, "
            f"|cos θ3| = {cos3[k]:.3g}; parallel |det| = {np.asarray(obs[5]).ravel().min():.3g})")


def _stall_cause(obs: Sequence[FloatArray], controller: str, kp: float, kd: float) -> str:
    """Why the integrator may have stopped, for a message: a singular configuration only if the
    state is near one; at a regular one, a closed loop too fast for it (the gains), or else the
    dynamics' own time scale."""
    q = obs[3]
    if not np.isfinite(q).all():
        return _closest(obs)
    (sin2, cos3), closure = (m.min() for m in inverse_measures(q)), np.asarray(obs[5]).min()
    if min(sin2, cos3, closure) < STALL_NEAR_SINGULAR:
        return _closest(obs)
    regular = (f"the configuration is regular there (|sin θ2| ≥ {sin2:.3g}, |cos θ3| ≥ {cos3:.3g}, parallel "
               f"|det| ≥ {closure:.3g})")
    if CONTROLLER_LAWS[controller].feedback:
        scale = min(1 / math.sqrt(kp), 1 / kd)
        return (f"{regular}, but the gains kp = {kp:g} 1/s², kd = {kd:g} 1/s give the closed loop a time scale of "
                f"{scale:.3g} s, too fast to integrate; lower the gains")
    return f"{regular}; the motion is too fast for the integrator (check the robot's masses against its torques)"


#: Below this (|sin θ2|, |cos θ3| or the parallel |det|) a stalled integrator is blamed on the
#: singularity: the last state it reached lies up to 2^-BISECTIONS of a sample step before the stall.
STALL_NEAR_SINGULAR = 1e-2


def _check_sample(obs: Sequence[FloatArray], t: float, controller: str, state: FloatArray) -> None:
    """Stop at a sample below the base, where a leg cannot reach or is singular, or where the torques
    are unusable."""
    require_above_base(state[:3], f"the simulation stopped at t = {t:.6g} s: the platform")
    status, closure = np.asarray(obs[4]).ravel(), np.asarray(obs[5]).ravel()
    p = np.round(np.asarray(obs[6]).ravel()[:3], 6).tolist()
    fault = leg_fault(status)
    if fault is not None:
        k, what = fault
        left = " (it left the workspace)" if status[k] == LegStatus.UNREACHABLE else ""
        raise UnreachableError(f"the simulation stopped at t = {t:.6g} s: leg {k + 1} {what}{left}")
    if not (closure >= PARALLEL_SINGULAR_TOL).all():
        raise UnreachableError(f"the simulation stopped at t = {t:.6g} s: the robot is at a "
                               f"{parallel_singularity(int(np.argmin(closure)))} (|det| = {closure.min():.3g}; "
                               f"{_closest(obs)})")
    tau = np.asarray(obs[0]).ravel()
    if not (np.abs(tau) <= SIM_TORQUE_LIMIT).all():
        raise InputError(f"the {controller} torques at t = {t:.6g} s are {tau.tolist()} N·m, beyond "
                         f"{SIM_TORQUE_LIMIT:g} N·m or not finite (reference near p = {p} m); check the gains and "
                         "the robot's masses")
