"""Closed-chain inverse dynamics of the 3-RRRT robot, assembled in CasADi from the generated legs.

Each leg is cut at its Hooke joint (spec §6). The platform's wrench on leg k there is a force f_k
and a moment μ_k u_k along u_k = z4 × z5 (the cross carries no moment about its own axes): 12
unknowns, fixed by zero torque at the passive joints 2 and 3 of each leg (joints 4 and 5 are
torque-free by the choice of u_k) and the platform's Newton and Euler equations (it only
translates, so Euler's equation is a moment balance about its centre).

The system is solved by its structure rather than as a dense 12x12: u_k is perpendicular to z2
(= z5) and z3 (= z4), so μ_k does not enter the passive torques, which are affine in f_k:
A_k f_k = β_k (2x3). Hence f_k = f_k⁰ + s_k d_k with the minimum-norm f_k⁰ and d_k = a_k1 × a_k2
spanning the null space; Newton's equation Σ f_k = known gives s (3x3), then Euler's gives μ (3x3).
"""
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..core.types import FloatArray, Symbolic

from rrrt_runtime._generated.layout import BRANCH_SHAPE, GEOMETRY, INERTIAL, JOINT_COUNT, LEG_ANGLE, LEGS, LINK_COUNT

from ..compute.batch import Batch
from ..core.defaults import FRICTION_MAX_ITER
from ..core.errors import InputError, RRRTWarning, describe, finite_array, instance
from ..core.tolerances import FRICTION_TOL
from .assembly import leg_function, leg_geometry
from .drives import MotorOutputs, motor_outputs
from .energy import energies, integration_errors, trapezoid_weights
from .feasibility import require_clear_of_parallel, require_regular
from .kinematics import as_branch, commanded_theta1, inverse_kinematics, inverse_kinematics_batch
from .robot import (Drive, Friction, Inertial, Robot, beam_inertial, leg_slice, link_lengths, section_slices_of,
                    section_vector)
from .trajectory import Trajectory

#: The layout of the dynamics' `params` input, block by block: (block, names of its entries).
#: Per leg k, link j = 1..3 (frame j): the barycentric parameters of the generated leg_newton_euler
#: (mass, first moment h = m c, inertia about frame j's origin), legk_ + its names.
PARAMETER_BLOCKS = (
    ("geom", GEOMETRY),
    ("platform", ("m_platform",)),
    ("gravity", ("gravity_x", "gravity_y", "gravity_z")),
    ("force", ("platform_force_x", "platform_force_y", "platform_force_z")),
) + tuple((f"leg{k}", tuple(f"leg{k}_{name}" for name in INERTIAL)) for k in range(1, LEGS + 1))
#: The name of every entry of `params`, in order: the index of a parameter is PARAMETER_NAMES.index(name).
PARAMETER_NAMES = tuple(name for _, names in PARAMETER_BLOCKS for name in names)
N_GEOM, N_LEG_INERTIAL, N_PARAMS = len(PARAMETER_BLOCKS[0][1]), len(PARAMETER_BLOCKS[-1][1]), len(PARAMETER_NAMES)
DEFAULT_BRANCH = np.ones(BRANCH_SHAPE)  # elbow +, cos θ3 ≥ 0 on every leg


@overload
def parameter_vector(robot: Robot, geom: Symbolic, dims: ArrayLike | None = None) -> Symbolic: ...
@overload
def parameter_vector(robot: Robot, geom: ArrayLike | None, dims: Symbolic) -> Symbolic: ...
@overload
def parameter_vector(robot: Robot, geom: ArrayLike | None = None, dims: ArrayLike | None = None) -> FloatArray: ...
def parameter_vector(robot: Robot, geom: ArrayLike | None = None, dims: ArrayLike | None = None
                     ) -> FloatArray | ca.SX | ca.MX:
    """The `params` input of the dynamics functions: NumPy for numeric `geom` and `dims`, else CasADi.

    Parameters
    ----------
    robot : Robot
        A robot with inertial data.
    geom : array_like or casadi.SX or casadi.MX, shape (len(GEOMETRY),), optional
        The lengths (default the robot's); the slender-rod defaults of the COMs and inertias follow
        them, so the optimiser can differentiate through them.
    dims : array_like or casadi.SX or casadi.MX, optional
        The sections (robot.section_vector of its sections; default the robot's), from which the
        inertial data of a robot with `given_inertial` follow (robot.beam_inertial) together with
        the lengths.

    Returns
    -------
    ndarray or casadi.SX or casadi.MX, shape (len(PARAMETER_NAMES),)
        The parameter vector, in the order of PARAMETER_NAMES; CasADi if `geom` or `dims` is.

    Raises
    ------
    InputError
        If the robot has no inertial data, or `geom` or `dims` is malformed.
    """
    return _parameters(robot, geom, dims, "params")


def link_parameters(robot: Robot, geom: ArrayLike | None = None) -> FloatArray:
    """(leg, link, 10): the mass (kg), centre of mass (frame j, m) and inertia about it (xx yy zz xy
    xz yz, kg m²) of every link, from which parameter_vector(robot, geom) makes its barycentric
    entries (barycentric)."""
    return _parameters(robot, geom, None, "links").reshape(LEGS, LINK_COUNT, -1)


def _parameters(robot: Robot, geom: Any, dims: Any, output: str) -> Any:
    instance("robot", robot, Robot)
    derived = None
    if robot.given_inertial is not None:
        assert robot.sections is not None and robot.material is not None  # Robot derives only with both
        derived = (tuple(s.shape for s in robot.sections), robot.material.density, robot.given_inertial)
    f = _parameter_function(robot.require_inertial(), robot.gravity, robot.platform_force, derived)
    if geom is None:
        geom = robot.geometry.vector()
    if dims is not None and not isinstance(dims, (ca.SX, ca.MX, ca.DM)):
        dims = finite_array("dims (the sections' dimensions)", dims, (None,))
    if derived is None:
        dims = np.zeros(0)  # the sections do not enter the inertial data
    elif dims is None:
        dims = section_vector(robot.sections)  # type: ignore[arg-type]  # derived: it has sections
    if isinstance(geom, (ca.SX, ca.MX)) or isinstance(dims, (ca.SX, ca.MX)):
        return f(geom=geom, dims=dims)[output]
    geom = np.asarray(geom, dtype=float).ravel() if isinstance(geom, ca.DM) else geom
    return np.asarray(f(geom=finite_array(f"geom ({', '.join(GEOMETRY)})", geom, (N_GEOM,)),
                        dims=np.asarray(dims, dtype=float))[output]).ravel()


def barycentric(m: Symbolic, com: Symbolic, inertia: Symbolic) -> Symbolic:
    """A link's (mass, centre of mass c, 3x3 inertia about it) as its barycentric parameters (10):
    m, h = m c and the inertia about the frame origin, I_C + m (c·c E − c cᵀ), xx yy zz xy xz yz."""
    I = inertia + m * (ca.dot(com, com) * ca.DM.eye(3) - com @ com.T)
    return ca.vertcat(m, m * com, I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


@cache
def _parameter_function(inertial: Inertial, gravity: tuple[float, ...], platform_force: tuple[float, ...],
                        derived: tuple[tuple[str, ...], float, tuple[Any, ...]] | None = None) -> ca.Function:
    """derived: (shapes, density, given) of a robot whose links' inertial data follow their sections
    (Robot.given_inertial), else None. Outputs params, and links: (mass, COM, inertia about it) per
    leg and link, 10 each."""
    geom = ca.SX.sym("geom", N_GEOM)
    shapes = () if derived is None else derived[0]
    slices = section_slices_of(shapes)
    dims = ca.SX.sym("dims", slices[-1].stop if slices else 0)
    legs = [inertial.leg(k) for k in range(LEGS)]  # per-leg values; the same on every leg with sections (Robot)
    m = [list(leg.masses) for leg in legs]
    com_of, inertia_of = [list(leg.com) for leg in legs], [list(leg.inertia) for leg in legs]
    beams = {}
    if derived is not None:
        _, density, given = derived
        for j, shape in enumerate(shapes):
            beams[j] = (shape, dims[slices[j]])
            L = link_lengths(geom, 0)[j]  # the legs share the link's mass: one length (Robot checks)
            mass = beam_inertial(shape, beams[j][1], density, L, given[j][0])[0]  # type: ignore[arg-type]  # an SX vector indexes like a sequence
            for k in range(LEGS):
                m[k][j], com_of[k][j], inertia_of[k][j] = mass, given[j][1], given[j][2]
    parts = [geom, ca.DM(inertial.platform_mass), ca.DM(gravity), ca.DM(platform_force)]
    links = []
    for k in range(LEGS):
        lengths = link_lengths(geom, k)
        for j in range(LINK_COUNT):
            com = com_of[k][j]
            com = ca.vertcat(lengths[j] / 2, 0, 0) if com is None else ca.DM(com)
            I = inertia_of[k][j]
            if I is not None:
                I = ca.DM(I)
            elif j in beams:
                I = ca.diag(ca.vertcat(*beam_inertial(*beams[j], density, lengths[j], m[k][j])[1]))  # type: ignore[arg-type]  # an SX vector indexes like a sequence
            else:
                rod = m[k][j] * lengths[j] ** 2 / 12
                I = ca.diag(ca.vertcat(0, rod, rod))
            links.append(ca.vertcat(m[k][j], com, I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))
            parts.append(barycentric(m[k][j], com, I))
    return ca.Function("rrrt_parameters", [geom, dims], [ca.vertcat(*parts), ca.vertcat(*links)], ["geom", "dims"],  # type: ignore[call-overload]
                       ["params", "links"])


def split_parameters(params: Symbolic) -> tuple[Symbolic, Symbolic, Symbolic, Symbolic, list[Symbolic]]:
    """The blocks of PARAMETER_BLOCKS: geom, platform mass, gravity, force, [leg 1, leg 2, leg 3]."""
    blocks, start = {}, 0
    for block, names in PARAMETER_BLOCKS:
        blocks[block] = params[start:start + len(names)]
        start += len(names)
    legs = [blocks[f"leg{k}"] for k in (1, 2, 3)]
    return blocks["geom"], blocks["platform"], blocks["gravity"], blocks["force"], legs


OUTPUTS = (
    # name, rows x cols per sample, meaning
    ("tau", "actuator torques τ_k (3), N·m"),
    ("power", "drive powers P_k = τ_k θ̇_k1 (3), W"),
    ("q", "joint angles (leg x joint, 3x5), rad; θ1 the commanded angle (true θ1 − theta1_offset)"),
    ("qd", "joint velocities (3x5), rad/s"),
    ("qdd", "joint accelerations (3x5), rad/s²"),
    ("tau_joint", "torque about every joint axis (3x5), N·m; joints 2-5 are passive: zero, or their friction"),
    ("tau_friction", "friction torque at every joint (3x5), N·m, opposing its motion (zero without friction)"),
    ("f", "force on body i from body i-1 at joint i, frame i ((leg·5 + joint) x 3), N"),
    ("n", "moment on body i from body i-1 at joint i, about its origin, frame i (15x3), N·m"),
    ("f_base", "the same forces in the base frame (15x3), N"),
    ("n_base", "the same moments in the base frame (15x3), N·m"),
    ("F_inertial", "inertial force m v̇_c of links 1-3, frame j ((leg·3 + link) x 3), N"),
    ("N_inertial", "inertial moment I ω̇ + ω × I ω of links 1-3 about their centres of mass, frame j (9x3), N·m"),
    ("F_inertial_base", "inertial forces in the base frame (9x3), N"),
    ("N_inertial_base", "inertial moments in the base frame (9x3), N·m"),
    ("wrench", "force and moment the platform exerts on leg k at its Hooke centre, base frame (3x6)"),
    ("closure", "|det| of the unit force directions d_k (actuation) and of the Hooke axes u_k "
                "(constraint) (2): zero at a parallel singularity"),
)
OUTPUT_NAMES = tuple(name for name, _ in OUTPUTS)
#: The unit of each output (ASCII, as in CSV headers, core.csvfile); the wrench's per component.
OUTPUT_UNITS = {"tau": "N*m", "power": "W", "q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "tau_joint": "N*m",
                "tau_friction": "N*m", "f": "N", "n": "N*m", "f_base": "N", "n_base": "N*m", "F_inertial": "N",
                "N_inertial": "N*m", "F_inertial_base": "N", "N_inertial_base": "N*m",
                "wrench": ("N",) * 3 + ("N*m",) * 3, "closure": "1"}


@cache
def inverse_dynamics_function(friction: bool = False) -> ca.Function:
    """(p, pd, pdd, params, branch 2x3) -> the OUTPUTS, one differentiable CasADi Function.

    With `friction`, two more inputs: `friction` (Friction.vector(): F_c0 and F_v of the actuated
    and the passive joints, ω_s, μ ρ) and `load` (3x5: the reaction-force magnitude |f| at each
    joint that the load-dependent Coulomb part uses; the caller iterates it to a fixed point).
    """
    p, pd, pdd = (ca.SX.sym(n, 3) for n in ("p", "pd", "pdd"))
    params, branch = ca.SX.sym("params", N_PARAMS), ca.SX.sym("branch", *BRANCH_SHAPE)
    friction_in, load = ca.SX.sym("friction", N_FRICTION), ca.SX.sym("load", LEGS, JOINT_COUNT)
    geom, m_platform, gravity, force, leg_inertial = split_parameters(params)
    motion, newton_euler = leg_function("leg_joint_motion"), leg_function("leg_newton_euler")

    f_sym, mu_sym = ca.SX.sym("f", 3, 3), ca.SX.sym("mu", 3)  # column k: leg k's unknowns
    m_sym = ca.SX.sym("m", 3)
    legs, particular, null = [], [], []
    for k in range(LEGS):
        leg = leg_geometry(geom, k)
        q, qd, qdd = motion(p, pd, pdd, leg, branch[:, k])
        inertial = leg_inertial[k]
        tau_f = _friction_torques(qd, friction_in, load[k, :].T) if friction else ca.SX.zeros(JOINT_COUNT)
        # The Hooke axis depends on q only: this call's other outputs are unused and pruned.
        axis = newton_euler(q, qd, qdd, leg, inertial, gravity, ca.SX.zeros(6))[-1]
        hooke_moment = _hooke_friction_moment(newton_euler, q, qd, qdd, leg, inertial, gravity, tau_f, m_sym) \
            if friction else ca.SX.zeros(3)
        wrench = ca.vertcat(f_sym[:, k], hooke_moment + mu_sym[k] * axis)
        out = dict(zip(newton_euler.name_out(), newton_euler(q, qd, qdd, leg, inertial, gravity, wrench)))
        out["N"], out["N_base"] = _about_centres(out, inertial)
        passive = out["tau"][1:3] - tau_f[1:3]
        A = ca.jacobian(passive, f_sym[:, k])  # the torques are affine in f_k
        beta = -ca.substitute(passive, ca.vertcat(f_sym[:, k], mu_sym[k]), ca.SX.zeros(4))
        particular.append(A.T @ ca.solve(A @ A.T, beta))
        null.append(ca.cross(A[0, :].T, A[1, :].T))
        legs.append((q, qd, qdd, axis, out, tau_f, hooke_moment))
    r, phi = geom[leg_slice("r")], geom[leg_slice(LEG_ANGLE)]
    arms = [ca.vertcat(r[k] * ca.cos(phi[k]), r[k] * ca.sin(phi[k]), 0) for k in range(LEGS)]  # Hooke centre − p
    axes = [leg[3] for leg in legs]  # unit vectors already
    closure = ca.fabs(ca.vertcat(
        ca.dot(null[0], ca.cross(null[1], null[2])) / (ca.norm_2(null[0]) * ca.norm_2(null[1]) * ca.norm_2(null[2])),
        ca.dot(axes[0], ca.cross(axes[1], axes[2]))))
    # Newton: Σ_k f_k = F_ext + m_p g − m_p p̈ (f_k acts on the leg, −f_k on the platform).
    s = ca.solve(ca.horzcat(*null), force + m_platform * (gravity - pdd) - sum(particular))
    f = [particular[k] + s[k] * null[k] for k in range(LEGS)]
    # Euler about the platform centre: Σ_k arm_k × f_k + m_k + μ_k u_k = 0 (m_k: the Hooke joint's friction).
    mu = ca.solve(ca.horzcat(*axes), -sum(ca.cross(a, fk) + leg[6] for a, fk, leg in zip(arms, f, legs)))

    def stack(key: str) -> ca.SX:
        # per leg 3 x cols blocks -> ((leg·cols + i) x 3)
        return ca.vertcat(*(leg[4][key].T for leg in legs))

    tau_joint = ca.horzcat(*(leg[4]["tau"] for leg in legs)).T
    tau_friction = ca.horzcat(*(leg[5] for leg in legs)).T
    # The drive supplies what the joint needs less what friction already contributes (spec §9).
    tau = tau_joint[:, 0] - tau_friction[:, 0]
    outputs = {
        "tau": tau,
        "power": tau * ca.vertcat(*(leg[1][0] for leg in legs)),
        "q": ca.horzcat(*(leg[0] for leg in legs)).T,
        "qd": ca.horzcat(*(leg[1] for leg in legs)).T,
        "qdd": ca.horzcat(*(leg[2] for leg in legs)).T,
        "tau_joint": tau_joint,
        "tau_friction": tau_friction,
        "f": stack("f"), "n": stack("n"), "f_base": stack("f_base"), "n_base": stack("n_base"),
        "F_inertial": stack("F"), "N_inertial": stack("N"),
        "F_inertial_base": stack("F_base"), "N_inertial_base": stack("N_base"),
        "wrench": ca.horzcat(*(ca.vertcat(fk, leg[6] + mu[k] * leg[3]) for k, (fk, leg) in enumerate(zip(f, legs)))).T,
        "closure": closure,
    }
    names = list(OUTPUT_NAMES)
    values = ca.substitute([outputs[n] for n in names], [ca.vec(f_sym), mu_sym],
                           [ca.vertcat(*f), mu])
    inputs, input_names = [p, pd, pdd, params, branch], ["p", "pd", "pdd", "params", "branch"]
    if friction:
        inputs, input_names = inputs + [friction_in, load], input_names + ["friction", "load"]
    return ca.Function("rrrt_inverse_dynamics_friction" if friction else "rrrt_inverse_dynamics", inputs, values,
                       input_names, names)


#: Entries of the friction input (Friction.vector()).
N_FRICTION = 6


def _friction_torques(qd: ca.SX, friction: ca.SX, load: ca.SX) -> ca.SX:
    """τ_f = −(F_c tanh(q̇ / ω_s) + F_v q̇) at joints 1..5 of a leg (spec §9), F_c = F_c0 + μ ρ |f|."""
    coulomb0 = ca.vertcat(friction[0], *([friction[2]] * 4))
    viscous = ca.vertcat(friction[1], *([friction[3]] * 4))
    coulomb = coulomb0 + friction[5] * load
    return -(coulomb * ca.tanh(qd / friction[4]) + viscous * qd)


def _about_centres(out: dict[str, ca.SX], inertial: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The links' inertial moments about their centres of mass c = h / m, N_C = N_O − c × F (frame j and
    base), from the recursion's moments about the frame origins (barycentric, hence linear in the
    parameters); a massless link (h = 0, F = 0) keeps N_O."""
    moments, moments_base = [], []
    for j in range(LINK_COUNT):
        m = inertial[INERTIAL.index(f"m{j + 1}")]
        h = ca.vertcat(*(inertial[INERTIAL.index(f"h{axis}{j + 1}")] for axis in "xyz"))
        per_mass = ca.if_else(m > 0, 1 / m, 0)  # if_else gives exactly 0 where m = 0, not 0 · inf
        moments.append(out["N"][:, j] - ca.cross(per_mass * h, out["F"][:, j]))
        moments_base.append(out["N_base"][:, j] - ca.cross(per_mass * out["h_base"][:, j], out["F_base"][:, j]))
    return ca.horzcat(*moments), ca.horzcat(*moments_base)


def _hooke_friction_moment(newton_euler: ca.Function, q: ca.SX, qd: ca.SX, qdd: ca.SX, leg: ca.SX, inertial: ca.SX,
                           gravity: ca.SX, tau_f: ca.SX, m: ca.SX) -> ca.SX:
    """The moment the Hooke joint's friction adds to the platform's wrench: the minimum-norm m
    (perpendicular to the free axis u = z4 × z5) whose torques about joints 4 and 5 are τ_f4, τ_f5.

    The cross is massless and the force acts at its centre, so those torques depend on the moment
    only, linearly."""
    tau45 = newton_euler(q, qd, qdd, leg, inertial, gravity, ca.vertcat(ca.SX.zeros(3), m))[0][3:5]
    B = ca.jacobian(tau45, m)
    rest = ca.substitute(tau45, m, ca.SX.zeros(3))
    return B.T @ ca.solve(B @ B.T, tau_f[3:5] - rest)


def output_subset(outputs: Sequence[str]) -> tuple[str, ...]:
    """The output names in `outputs`, in the order of OUTPUTS, with closure added (every result is
    checked against it); InputError for a name that is not an output."""
    unknown = [name for name in outputs if name not in OUTPUT_NAMES]
    if unknown:
        raise InputError(f"unknown dynamics outputs {unknown}; expected names among {', '.join(OUTPUT_NAMES)}")
    return tuple(name for name in OUTPUT_NAMES if name in outputs or name == "closure")


@cache
def inverse_dynamics_subset_function(names: tuple[str, ...], friction: bool = False) -> ca.Function:
    """inverse_dynamics_function(friction) with only the outputs `names` (from output_subset): what
    they do not need is not computed."""
    full = inverse_dynamics_function(friction)
    if names == OUTPUT_NAMES:
        return full
    inputs = full.sx_in()
    values = dict(zip(OUTPUT_NAMES, full.call(inputs)))
    return ca.Function(f"{full.name()}_{'_'.join(names)}", inputs, [values[n] for n in names],
                       full.name_in(), list(names))


@cache
def _batch(names: tuple[str, ...] = OUTPUT_NAMES, friction: bool = False) -> Batch:
    return Batch(inverse_dynamics_subset_function(names, friction), shared=("params", "branch", "friction"))


def _check_finite(values: Mapping[str, FloatArray], where: Callable[[int], str]) -> None:
    """Raise InputError at the first sample whose outputs overflowed (absurd input magnitudes)."""
    n = len(values["closure"])  # the one output always computed
    bad = np.zeros(n, dtype=bool)
    for value in values.values():
        if not np.isfinite(value).all():  # the common case costs one pass and no per-sample work
            bad |= ~np.isfinite(value.reshape(n, -1)).all(axis=1)
    if bad.any():
        raise InputError(f"{where(int(np.argmax(bad)))}: the dynamics overflows double precision; check the "
                         "magnitudes of the motion and of the robot's masses, inertias and gravity")


def _solve(robot: Robot, P: FloatArray, PD: FloatArray, PDD: FloatArray, branch: ArrayLike, where: Callable[[int], str],
           threads: int | None = None, outputs: Sequence[str] = OUTPUT_NAMES) -> tuple[dict[str, FloatArray], int]:
    """The outputs named (output_subset) at the samples (rows of P, PD, PDD), checked: {name: (N, ...)
    array}, and the fixed-point iterations of a load-dependent friction (0 without)."""
    names = output_subset(outputs)
    params = parameter_vector(robot)
    branch = as_branch(branch)
    require_regular(inverse_kinematics_batch(robot, P, elbow=branch[0], wrist=branch[1]), P, where,
                    lambda p: inverse_kinematics(robot, p))
    if robot.friction is None:
        values, iterations = _outputs(names, _batch(names)(P, PD, PDD, params, branch, threads=threads)), 0
    else:
        values, iterations = _solve_with_friction(robot.friction, names, P, PD, PDD, params, branch, where, threads)
    require_clear_of_parallel(values["closure"], where)
    _check_finite(values, where)
    if "q" in values:  # the API's θ1 is the commanded angle (kinematics), the model's the true one
        values["q"][..., 0] = commanded_theta1(robot, values["q"][..., 0])
    return values, iterations


def _outputs(names: Sequence[str], outs: Sequence[FloatArray]) -> dict[str, FloatArray]:
    values = {}
    for name, value in zip(names, outs):
        if value.ndim == 3 and value.shape[1] in (9, 15):  # stacked per-leg rows -> (N, leg, i, xyz)
            value = value.reshape(value.shape[0], 3, -1, 3)
        values[name] = value
    return values


def _solve_with_friction(friction: Friction, names: tuple[str, ...], P: FloatArray, PD: FloatArray, PDD: FloatArray,
                         params: FloatArray, branch: FloatArray, where: Callable[[int], str], threads: int | None
                         ) -> tuple[dict[str, FloatArray], int]:
    """The dynamics with joint friction; a load-dependent Coulomb part makes it implicit: iterate the
    reaction magnitudes |f| it depends on to a fixed point (a contraction: the friction moments
    are small against the loads that cause them)."""
    if friction.load_dependent:
        names = output_subset((*names, "f"))  # the iteration reads the reactions
    batch, vector = _batch(names, True), friction.vector()
    load = np.zeros((len(P), LEGS, JOINT_COUNT))
    for iteration in range(1, (FRICTION_MAX_ITER if friction.load_dependent else 1) + 1):
        values = _outputs(names, batch(P, PD, PDD, params, branch, vector, load, threads=threads))
        if not friction.load_dependent:
            return values, 0
        new = np.linalg.norm(values["f"], axis=-1)
        change = np.abs(new - load).max(axis=(1, 2))
        load = new
        if np.all(change <= FRICTION_TOL * (1 + new.max(axis=(1, 2)))):
            return values, iteration
    i = int(np.argmax(change))
    warnings.warn(f"{where(i)}: the load-dependent friction did not converge in {FRICTION_MAX_ITER} iterations "
                  f"(the joint loads still change by {change[i]:.3g} N); its torques there are approximate",
                  RRRTWarning, stacklevel=4)
    return values, FRICTION_MAX_ITER


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no truth value
class DynamicsOutputs:
    """The inverse dynamics' outputs (OUTPUTS says what each is, with its unit), read-only arrays.

    Along a trajectory every array has the samples first; at one state (DynamicsState) it has not.
    Per-joint arrays are (leg, joint, xyz), per-link arrays (leg, link, xyz). An output that was
    not asked for (`outputs=` of inverse_dynamics) is None.
    """

    tau: np.ndarray | None = None
    power: np.ndarray | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    tau_joint: np.ndarray | None = None
    tau_friction: np.ndarray | None = None
    f: np.ndarray | None = None
    n: np.ndarray | None = None
    f_base: np.ndarray | None = None
    n_base: np.ndarray | None = None
    F_inertial: np.ndarray | None = None
    N_inertial: np.ndarray | None = None
    F_inertial_base: np.ndarray | None = None
    N_inertial_base: np.ndarray | None = None
    wrench: np.ndarray | None = None
    closure: np.ndarray | None = None

    def __post_init__(self) -> None:
        for value in self.values.values():
            value.setflags(write=False)

    @property
    def values(self) -> dict[str, np.ndarray]:
        """{output name: array} of the outputs computed, in the order of OUTPUTS."""
        return {name: getattr(self, name) for name in OUTPUT_NAMES if getattr(self, name) is not None}


@dataclass(frozen=True, eq=False, kw_only=True)
class DynamicsResult(DynamicsOutputs):
    """The inverse dynamics at every sample of a trajectory."""

    robot: Robot
    trajectory: Trajectory
    friction_iterations: int = 0  # fixed-point iterations of a load-dependent friction
    motor: MotorOutputs | None = None  # the motor side, for a robot with a drive

    def _drive(self) -> tuple[Drive, FloatArray] | None:
        return None if self.motor is None else (self.robot.drive, self.motor.electrical_power)  # type: ignore[return-value]  # a motor: a drive

    def energies(self) -> dict[str, float]:
        """Every energy metric of energy.METRICS over the trajectory, {name: value} (the electrical
        ones for a robot with a drive)."""
        return energies(self.trajectory.t, self.tau, self.power, self._drive())  # type: ignore[arg-type]  # None: InputError

    def energy_errors(self) -> dict[str, float]:
        """An estimate of each metric's integration error, {name: value} (energy.integration_errors)."""
        return integration_errors(self.trajectory.t, self.tau, self.power, self._drive())  # type: ignore[arg-type]

    def friction_dissipation(self) -> dict[str, float]:
        """Energy the joints' friction turns into heat over the trajectory, J: {total, actuated,
        passive}; never negative, since friction opposes the motion (−τ_f q̇ ≥ 0)."""
        if self.tau_friction is None or self.qd is None:
            raise InputError("the friction's heat needs the outputs tau_friction and qd; compute them "
                             "(inverse_dynamics(..., outputs=...))")
        return dissipated(self.trajectory.t, friction_heat(self.tau_friction, self.qd))


def friction_heat(tau_friction: FloatArray, qd: FloatArray) -> FloatArray:
    """The friction's heat power at each sample, W: (N, 2) for the actuated and the passive joints."""
    heat = -tau_friction * qd  # (N, leg, joint)
    return np.stack([heat[:, :, 0].sum(axis=1), heat[:, :, 1:].sum(axis=(1, 2))], axis=1)


def dissipated(t: FloatArray, heat: FloatArray) -> dict[str, float]:
    """{total, actuated, passive} J: friction_heat integrated over the sample times t (trapezoidal rule)."""
    actuated, passive = (float(v) for v in trapezoid_weights(t) @ heat)
    return {"total": actuated + passive, "actuated": actuated, "passive": passive}


@dataclass(frozen=True, eq=False, kw_only=True)
class DynamicsState(DynamicsOutputs):
    """The inverse dynamics at one state (p, pd, pdd) of the platform."""

    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    friction_iterations: int = 0


def inverse_dynamics(robot: Robot, trajectory: Trajectory, branch: ArrayLike = DEFAULT_BRANCH,
                     threads: int | None = None, outputs: str | Sequence[str] = OUTPUT_NAMES) -> "DynamicsResult":
    """Actuator torques, powers, joint motion and every joint's reaction along a trajectory.

    Parameters
    ----------
    robot : Robot
        A robot with inertial data (SI).
    trajectory : Trajectory
        The platform's motion.
    branch : array_like, shape (2, 3)
        The elbow (row 0) and wrist (row 1) sign of each leg.
    threads : int, optional
        Threads to use (default RRRT_THREADS, else every CPU).
    outputs : str or sequence of str
        The names of OUTPUTS to compute (default all; closure is always computed, the others are
        None in the result, which saves time and memory).

    Returns
    -------
    DynamicsResult
        The outputs at every sample, with the motor side for a robot with a drive.

    Raises
    ------
    UnreachableError
        Naming the first sample and leg that cannot reach, or that is singular.
    InputError
        If the robot has no inertial data, an argument is malformed or the dynamics overflows.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> from rrrt_runtime.model.trajectory import circle
    >>> res = inverse_dynamics(preset("thesis-dynamics"), circle(samples=5))
    >>> res.tau.shape
    (5, 3)
    """
    instance("robot", robot, Robot)
    instance("trajectory", trajectory, Trajectory)
    outputs = (outputs,) if isinstance(outputs, str) else outputs
    if not isinstance(outputs, (tuple, list)) or not all(isinstance(name, str) for name in outputs):
        raise InputError(f"outputs must be names among {', '.join(OUTPUT_NAMES)}, got {describe(outputs)}")

    def where(i: int) -> str:
        return (f"trajectory '{trajectory.name}' at sample {i + 1} of {len(trajectory.t)} "
                f"(t = {trajectory.t[i]:.6g} s, "
                f"p = {np.round(trajectory.p[i], 9).tolist()} m)")

    if robot.drive is not None:  # the motor side needs the drive torque and the actuated joint's motion
        outputs = (*outputs, "tau", "qd", "qdd")
    values, iterations = _solve(robot, trajectory.p, trajectory.pd, trajectory.pdd, branch, where, threads, outputs)
    motor = None if robot.drive is None else motor_outputs(robot.drive, values["tau"], values["qd"][:, :, 0],
                                                           values["qdd"][:, :, 0])
    return DynamicsResult(**values, robot=robot, trajectory=trajectory, friction_iterations=iterations, motor=motor)


def inverse_dynamics_at(robot: Robot, p: ArrayLike, pd: ArrayLike, pdd: ArrayLike, branch: ArrayLike = DEFAULT_BRANCH
                        ) -> "DynamicsState":
    """The inverse dynamics at one state: the analogue of Pinocchio's rnea(model, data, q, v, a).

    Parameters
    ----------
    robot : Robot
        A robot with inertial data (SI).
    p, pd, pdd : array_like, shape (3,)
        The platform's position (m), velocity (m/s) and acceleration (m/s²).
    branch : array_like, shape (2, 3)
        The elbow (row 0) and wrist (row 1) sign of each leg.

    Returns
    -------
    DynamicsState
        τ, powers, joint motion and every reaction, without a sample axis.

    Raises
    ------
    UnreachableError
        If some leg cannot reach p, or reaches it only singularly.
    InputError
        If the robot has no inertial data or an argument is malformed.

    Examples
    --------
    >>> from rrrt_runtime import preset
    >>> state = inverse_dynamics_at(preset("thesis-dynamics"), [0.2, 0, 1], [0, 0.6, 0], [-2, 0, 0])
    >>> state.tau.shape, state.f.shape
    ((3,), (3, 5, 3))
    """
    instance("robot", robot, Robot)
    state = [finite_array(name, v, (3,))[None] for v, name in ((p, "p"), (pd, "pd"), (pdd, "pdd"))]

    def where(_: int) -> str:
        return f"the state p = {state[0][0].tolist()} m"

    values, iterations = _solve(robot, state[0], state[1], state[2], branch, where, threads=1)
    return DynamicsState(**{name: value[0] for name, value in values.items()}, p=state[0][0], pd=state[1][0],
                         pdd=state[2][0], friction_iterations=iterations)
