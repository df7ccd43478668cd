"""Closed-chain inverse dynamics of the 3-RRRT robot, assembled in CasADi from the generated legs.

Each leg is cut at its Hooke joint (spec §6). The platform's wrench on leg k there is a force f_k
and a moment μ_k u_k along u_k = z4 × z5 (the cross carries no moment about its own axes): 12
unknowns. Twelve equations fix them: zero torque at each leg's passive joints 2 and 3 (joints 4
and 5 are torque-free by the choice of u_k) and the platform's Newton and Euler equations
(it only translates, so Euler's equation is a moment balance about its centre). The actuator
torques and every joint's reaction then follow from the legs' Newton–Euler recursions.
"""
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from rrrt_generated import dynamics as gen

from .batch import Batch
from .errors import UnreachableError
from .kinematics import inverse_kinematics_batch, SINGULAR_TOL
from .model import leg_geometry
from .robot import PHI

#: params = [geom (7), m1, m2, m3, m_platform, gravity (3), platform force (3), then per leg:
#:           COM of links 1..3 (3 each, frame j), inertia of links 1..3 (xx yy zz xy xz yz)].
N_GEOM, N_LEG_INERTIAL = 7, 27
N_PARAMS = N_GEOM + 4 + 3 + 3 + 3 * N_LEG_INERTIAL
DEFAULT_BRANCH = np.array([[1.0] * 3, [1.0] * 3])  # elbow +, cos θ3 ≥ 0 on every leg


@cache
def _leg(name):
    return getattr(gen, name)()


def parameter_vector(robot, geom=None):
    """The `params` input of the dynamics functions, as a CasADi column.

    `geom` (7, numeric or symbolic; default the robot's) sets the lengths; the slender-rod defaults
    of the COMs and inertias follow it, so the optimiser can differentiate through them.
    """
    inertial = robot.require_inertial()
    geom = ca.DM(robot.geometry.vector()) if geom is None else geom
    m = inertial.masses
    parts = [geom, ca.DM([*m, inertial.platform_mass]), ca.DM(robot.gravity), ca.DM(robot.platform_force)]
    for k in range(3):
        lengths = (geom[0], geom[1], geom[2 + k])
        coms, inertias = [], []
        for j in range(3):
            com = inertial.com[j]
            coms.append(ca.vertcat(lengths[j] / 2, 0, 0) if com is None else ca.DM(com))
            I = inertial.inertia[j]
            rod = m[j] * lengths[j] ** 2 / 12
            inertias.append(ca.vertcat(0, rod, rod, 0, 0, 0) if I is None else
                            ca.DM([I[0][0], I[1][1], I[2][2], I[0][1], I[0][2], I[1][2]]))
        parts += coms + inertias
    return ca.vertcat(*parts)


def _split(params):
    geom = params[:N_GEOM]
    masses = params[N_GEOM:N_GEOM + 4]
    gravity = params[N_GEOM + 4:N_GEOM + 7]
    force = params[N_GEOM + 7:N_GEOM + 10]
    legs = [params[N_GEOM + 10 + k * N_LEG_INERTIAL:N_GEOM + 10 + (k + 1) * N_LEG_INERTIAL] for k in range(3)]
    return geom, masses, gravity, force, legs


OUTPUTS = (
    # name, rows x cols per sample, meaning
    ("tau", "actuator torques τ_k (3), N·m"),
    ("power", "drive powers P_k = τ_k θ̇_k1 (3), W"),
    ("q", "joint angles (leg x joint, 3x5), rad"),
    ("qd", "joint velocities (3x5), rad/s"),
    ("qdd", "joint accelerations (3x5), rad/s²"),
    ("tau_joint", "torque about every joint axis (3x5), N·m; joints 2-5 are passive and carry zero"),
    ("f", "force on body i from body i-1 at joint i, frame i ((leg·5 + joint) x 3), N"),
    ("n", "moment on body i from body i-1 at joint i, about its origin, frame i (15x3), N·m"),
    ("f_base", "the same forces in the base frame (15x3), N"),
    ("n_base", "the same moments in the base frame (15x3), N·m"),
    ("F_inertial", "inertial force m v̇_c of links 1-3, frame j ((leg·3 + link) x 3), N"),
    ("N_inertial", "inertial moment I ω̇ + ω × I ω of links 1-3, frame j (9x3), N·m"),
    ("F_inertial_base", "inertial forces in the base frame (9x3), N"),
    ("N_inertial_base", "inertial moments in the base frame (9x3), N·m"),
    ("wrench", "force and moment the platform exerts on leg k at its Hooke centre, base frame (3x6)"),
)


@cache
def inverse_dynamics_function():
    """(p, pd, pdd, params, branch 2x3) -> the OUTPUTS, one differentiable CasADi Function."""
    p, pd, pdd = (ca.SX.sym(n, 3) for n in ("p", "pd", "pdd"))
    params, branch = ca.SX.sym("params", N_PARAMS), ca.SX.sym("branch", 2, 3)
    geom, masses, gravity, force, leg_inertial = _split(params)
    motion, newton_euler = _leg("leg_joint_motion"), _leg("leg_newton_euler")

    unknowns = ca.SX.sym("x", 12)  # per leg: f_k (3), μ_k
    legs, residual = [], []
    newton = -force - masses[3] * gravity + masses[3] * pdd  # = Σ_k (−f_k): what the legs must supply
    euler = ca.SX.zeros(3)
    for k in range(3):
        leg = leg_geometry(geom, k)
        q, qd, qdd = motion(p, pd, pdd, leg, branch[:, k])
        inertial = ca.vertcat(masses[:3], leg_inertial[k])
        f, mu = unknowns[4 * k:4 * k + 3], unknowns[4 * k + 3]
        axis = newton_euler(q, qd, qdd, leg, inertial, gravity, ca.SX.zeros(6))[-1]
        out = dict(zip(newton_euler.name_out(),
                       newton_euler(q, qd, qdd, leg, inertial, gravity, ca.vertcat(f, mu * axis))))
        residual.append(out["tau"][1:3])
        newton += f
        arm = ca.vertcat(geom[6] * np.cos(PHI[k]), geom[6] * np.sin(PHI[k]), 0)  # Hooke centre − p
        euler += ca.cross(arm, f) + mu * axis
        legs.append((q, qd, qdd, f, mu, axis, out))
    residual = ca.vertcat(*residual, newton, euler)
    M = ca.jacobian(residual, unknowns)  # the equations are affine in the unknowns
    x = ca.solve(M, -ca.substitute(residual, unknowns, ca.SX.zeros(12)))

    def stack(key, rows):
        # per leg (3 x cols) blocks -> ((leg·rows + i) x 3)
        return ca.vertcat(*(leg[6][key].T for leg in legs)) if rows else None

    tau_joint = ca.horzcat(*(leg[6]["tau"] for leg in legs)).T
    outputs = {
        "tau": tau_joint[:, 0],
        "power": tau_joint[:, 0] * ca.vertcat(*(leg[1][0] for leg in legs)),
        "q": ca.horzcat(*(leg[0] for leg in legs)).T,
        "qd": ca.horzcat(*(leg[1] for leg in legs)).T,
        "qdd": ca.horzcat(*(leg[2] for leg in legs)).T,
        "tau_joint": tau_joint,
        "f": stack("f", 5), "n": stack("n", 5), "f_base": stack("f_base", 5), "n_base": stack("n_base", 5),
        "F_inertial": stack("F", 3), "N_inertial": stack("N", 3),
        "F_inertial_base": stack("F_base", 3), "N_inertial_base": stack("N_base", 3),
        "wrench": ca.horzcat(*(ca.vertcat(leg[3], leg[4] * leg[5]) for leg in legs)).T,
    }
    names = [name for name, _ in OUTPUTS]
    values = ca.substitute([outputs[n] for n in names], [unknowns], [x])
    return ca.Function("rrrt_inverse_dynamics", [p, pd, pdd, params, branch], values,
                       ["p", "pd", "pdd", "params", "branch"], names)
