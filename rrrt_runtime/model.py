"""Robot-level CasADi Functions assembled from the generated leg functions, built once per process.

Geometry input `geom` = [L1, L2, L3_1, L3_2, L3_3, R, r] (Geometry.vector()); per-leg outputs are
rows (leg 1, 2, 3).
"""
from functools import cache

import casadi as ca

from rrrt_generated import dynamics, kinematics

from .robot import PHI
from .tolerances import REACH_TOL, SINGULAR_TOL


def leg_geometry(geom, k):
    """[L1, L2, L3_k, R, r, phi_k] from the robot geometry vector, for the generated leg functions."""
    return ca.vertcat(geom[0], geom[1], geom[2 + k], geom[5], geom[6], PHI[k])


@cache
def leg_function(name):
    """A generated leg Function (e.g. 'leg_ik', 'leg_newton_euler'), built on first use."""
    module = dynamics if hasattr(dynamics, name) else kinematics
    return getattr(module, name)()


def geometry_scale(geom):
    """L1 + L2 + max L3 + R + r of a geometry vector (CasADi): Geometry.scale, summed in the same
    order, so that computations in units of the robot's size round alike everywhere."""
    return geom[0] + geom[1] + ca.fmax(ca.fmax(geom[2], geom[3]), geom[4]) + geom[5] + geom[6]


@cache
def robot_ik():
    """(p, geom, branch 2x3: elbow and wrist signs per leg) -> q 3x5 (NaN where unreachable),
    reach 3x2 (sin θ3, cos θ2), status 3x1 per leg: 0 unreachable, 1 reachable, 2 singular.

    Classifying here keeps batch IK one pass over the data; NaN inputs are unreachable since
    every comparison with NaN is false.
    """
    p, geom, branch = ca.SX.sym("p", 3), ca.SX.sym("geom", 7), ca.SX.sym("branch", 2, 3)
    qs, reaches, flags = [], [], []
    for k in range(3):
        q, reach = leg_function("leg_ik")(p, leg_geometry(geom, k), branch[:, k])
        s3, c2 = ca.fabs(reach[0]), ca.fabs(reach[1])
        ok = ca.logic_and(s3 <= 1 + REACH_TOL, c2 <= 1 + REACH_TOL)
        singular = ca.logic_and(ok, ca.logic_or(c2 >= 1 - SINGULAR_TOL, s3 >= 1 - SINGULAR_TOL))
        qs.append(ca.if_else(ok, q, ca.DM.nan(5, 1)))
        reaches.append(reach)
        flags.append(ok + singular)
    return ca.Function("rrrt_robot_ik", [p, geom, branch],
                       [ca.horzcat(*qs).T, ca.horzcat(*reaches).T, ca.vertcat(*flags)],
                       ["p", "geom", "branch"], ["q", "reach", "status"])


@cache
def robot_ik_batch():
    """robot_ik without `reach`: batch IK writes only what it returns."""
    f = robot_ik()
    q, _, status = f.call(f.sx_in())
    return ca.Function("rrrt_robot_ik_batch", f.sx_in(), [q, status], f.name_in(), ["q", "status"])


@cache
def robot_fk_constraint():
    """(p, theta1 (3), geom, wrist (3)) -> (F (3), dF/dp (3x3), dF/dtheta1 (3)): F(p, θ1) = 0 per leg."""
    p, theta1, geom, wrist = ca.SX.sym("p", 3), ca.SX.sym("theta1", 3), ca.SX.sym("geom", 7), ca.SX.sym("wrist", 3)
    rows = [leg_function("leg_fk_constraint")(p, theta1[k], leg_geometry(geom, k), wrist[k]) for k in range(3)]
    F, dF_dp, dF_dt = (ca.vertcat(*(row[i] for row in rows)) for i in range(3))
    return ca.Function("rrrt_robot_fk_constraint", [p, theta1, geom, wrist], [F, dF_dp, dF_dt],
                       ["p", "theta1", "geom", "wrist"], ["F", "dF_dp", "dF_dtheta1"])


@cache
def robot_jacobian():
    """(p, theta1, geom, wrist) -> J (3x3) with θ̇1 = J ṗ, from implicit differentiation of F = 0."""
    p, theta1, geom, wrist = (ca.SX.sym(n, s) for n, s in (("p", 3), ("theta1", 3), ("geom", 7), ("wrist", 3)))
    _, dF_dp, dF_dt = robot_fk_constraint()(p, theta1, geom, wrist)
    J = -ca.diag(1 / dF_dt) @ dF_dp
    return ca.Function("rrrt_robot_jacobian", [p, theta1, geom, wrist], [J],
                       ["p", "theta1", "geom", "wrist"], ["J"])


@cache
def fk_newton(steps):
    """`steps` plain Newton steps on F(p, θ1) = 0 from p0; also returns F at the result."""
    p0, theta1, geom, wrist = (ca.SX.sym(n, s) for n, s in (("p0", 3), ("theta1", 3), ("geom", 7), ("wrist", 3)))
    p = p0
    for _ in range(steps):
        F, dF_dp, _ = robot_fk_constraint()(p, theta1, geom, wrist)
        p = p - ca.solve(dF_dp, F)
    F, _, _ = robot_fk_constraint()(p, theta1, geom, wrist)
    return ca.Function(f"rrrt_fk_newton{steps}", [p0, theta1, geom, wrist], [p, F],
                       ["p0", "theta1", "geom", "wrist"], ["p", "F"])
