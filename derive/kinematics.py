"""Kinematics of one leg: chain, closed-form IK (proved against the chain), FK constraint, Jacobians.

Every identity used by the generated code is checked here symbolically; `make derive` stops with
an error if one fails.
"""
import sympy as sp

from .codegen import FunctionSpec, Wrap
from .dh import L1, L2, L3, LEG_GEOMETRY, R, a_matrices, frames_in_leg, p, phi, platform_pose, q, r, rot_z

elbow, wrist = sp.symbols("elbow wrist", real=True)  # branch signs: ±1
theta1 = sp.Symbol("theta1", real=True)


def leg_coordinates(p_vec):
    """(x_k, y_k, z): the platform centre in leg k's plane, offset by the joint circles (spec §3)."""
    x = sp.cos(phi) * p_vec[0] + sp.sin(phi) * p_vec[1] + r - R
    y = -sp.sin(phi) * p_vec[0] + sp.cos(phi) * p_vec[1]
    return x, y, p_vec[2]


def closed_form_orientation():
    """θ4 and θ5 that keep the platform orientation constant."""
    return {q[3]: -q[2], q[4]: -sp.pi - q[0] - q[1]}


def prove_orientation(chain):
    """A1⋯A6 with θ4 = −θ3, θ5 = −π − θ1 − θ2 has the platform's rotation diag(−1, −1, 1)."""
    rot = sp.simplify(chain[:3, :3].subs(closed_form_orientation()))
    expected = platform_pose(p)[:3, :3]
    if sp.simplify(rot - expected) != sp.zeros(3, 3):
        raise AssertionError(f"orientation of the closed form is {rot}, expected {expected}")


def chain_position(chain):
    """Platform centre in the leg frame, minus the constant R − r, as a function of θ1, θ2, θ3."""
    pos = sp.simplify(chain[:3, 3].subs(closed_form_orientation()))
    return sp.Matrix([pos[0] - R + r, pos[1], pos[2]])


def prove_position(local):
    """The closed form closes the chain: local position == (x_k, y_k, z) identically.

    θ1 = atan2(z v − x u, x v + z u) with u = b sin θ2, v = L1 + b cos θ2 (the difference
    atan2(z, x) − atan2(u, v) in one atan2), so cos θ1 = (x v + z u)/(ρ σ) and
    sin θ1 = (z v − x u)/(ρ σ) with ρ² = x² + z², σ² = u² + v². The cos θ2 equation makes σ = ρ.
    """
    x, z, b, rho = sp.symbols("x z b rho", real=True)
    S = sp.Symbol("S", real=True)  # |sin θ2|
    c2 = (x**2 + z**2 - L1**2 - b**2) / (2 * L1 * b)
    s2 = elbow * S
    u, v = b * s2, L1 + b * c2
    relations = {S**2: 1 - c2**2, elbow**2: 1}

    def reduce(expr):
        expr = sp.expand(expr)
        for _ in range(4):  # powers of S and elbow up to 4 appear
            expr = sp.expand(expr.subs({S**4: (1 - c2**2) ** 2, elbow**4: 1}).subs(relations))
        return sp.simplify(expr)

    if reduce(u**2 + v**2 - (x**2 + z**2)) != 0:
        raise AssertionError("sigma != rho: the cos θ2 equation is wrong")
    c1 = (x * v + z * u) / rho**2
    s1 = (z * v - x * u) / rho**2
    c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2
    th2, th3 = sp.symbols("theta2 theta3", real=True)
    bsym = L2 + L3 * sp.cos(th3)
    expected = (x, z)
    got = (local[0], local[2])
    for g, e in zip(got, expected):
        g = g.subs({sp.cos(q[0] + q[1]): c12, sp.sin(q[0] + q[1]): s12})
        g = sp.expand_trig(g).subs({sp.cos(q[0]): c1, sp.sin(q[0]): c1 * 0 + s1})
        g = g.subs(bsym.subs(th3, q[2]), b).subs(sp.cos(q[2]), (b - L2) / L3)
        residual = reduce(sp.expand(g - e) * rho**2)
        residual = sp.simplify(sp.expand(residual).subs(rho**2, x**2 + z**2))
        if residual != 0:
            raise AssertionError(f"closed-form IK does not close the chain: residual {residual}")
    # y: L3 sin θ3 = y_k is the definition of θ3.
    if sp.simplify(local[1] - L3 * sp.sin(q[2])) != 0:
        raise AssertionError("chain y is not L3 sin θ3")


def closed_form_ik(p_vec):
    """Joint vector θ1..θ5 of the branch (elbow, wrist), and (sin θ3, cos θ2) for reachability.

    Square roots are clamped at zero so the singular, stretched pose (|cos θ2| = 1) gives its
    solution; the runtime judges reachability from the returned sin θ3 and cos θ2.
    """
    x, y, z = leg_coordinates(p_vec)
    s3 = y / L3
    c3 = wrist * sp.sqrt(sp.Max(0, 1 - s3**2))
    b = L2 + L3 * c3
    c2 = (x**2 + z**2 - L1**2 - b**2) / (2 * L1 * b)
    s2 = elbow * sp.sqrt(sp.Max(0, 1 - c2**2))
    u, v = b * s2, L1 + b * c2
    Y, X = z * v - x * u, x * v + z * u  # ρ² (sin θ1, cos θ1)
    th1, th2, th3 = sp.atan2(Y, X), sp.atan2(s2, c2), sp.atan2(s3, c3)
    # θ5 = −π − θ1 − θ2 by wrapping, not by another atan2: this is the hot loop of batch IK.
    return sp.Matrix([wrap(a) for a in (th1, th2, th3, -th3, -sp.pi - th1 - th2)]), sp.Matrix([s3, c2])


def wrap(angle):
    """The angle in (−π, π] (atan2 alone gives [−π, π])."""
    return Wrap(angle)


def fk_constraint(chain):
    """F(p, θ1) = 0 of the thesis: derived by eliminating θ2 from the chain position.

    (x − L1 cos θ1)² + (z − L1 sin θ1)² = (L2 + L3 cos θ3)² holds identically on the chain; with
    L3 cos θ3 = wrist·sqrt(L3² − y²) it becomes an equation in p and θ1 alone.
    """
    local = chain_position(chain)
    lhs = (local[0] - L1 * sp.cos(q[0])) ** 2 + (local[2] - L1 * sp.sin(q[0])) ** 2
    if sp.simplify(lhs - (L2 + L3 * sp.cos(q[2])) ** 2) != 0:
        raise AssertionError("eliminating θ2 failed")
    x, y, z = leg_coordinates(p)
    return (x - L1 * sp.cos(theta1)) ** 2 + (z - L1 * sp.sin(theta1)) ** 2 - (
        L2 + wrist * sp.sqrt(L3**2 - y**2)
    ) ** 2


def derive():
    """Run the proofs and return the FunctionSpecs of the kinematics module."""
    a_mats = a_matrices()
    frames = frames_in_leg(a_mats)
    chain = frames[-1]
    prove_orientation(chain)
    prove_position(chain_position(chain))

    leg = sp.Matrix(LEG_GEOMETRY)
    base = rot_z(phi)
    frames_base = [base * T for T in frames]
    platform = base * chain * rot_z(-phi)

    q_ik, reach = closed_form_ik(p)
    F = fk_constraint(chain)
    dF_dp = sp.Matrix([[sp.diff(F, pi) for pi in p]])
    dF_dtheta1 = sp.Matrix([sp.diff(F, theta1)])
    branch = sp.Matrix([elbow, wrist])
    return [
        FunctionSpec(
            "leg_frames",
            "Poses of D-H frames 1..6 of one leg in the base frame (4x4 each), frame 6 at the platform centre.",
            (("q", q), ("leg", leg)),
            tuple((f"T{j + 1}", sp.simplify(T)) for j, T in enumerate(frames_base)),
        ),
        FunctionSpec(
            "leg_platform_pose",
            "Platform pose Rz(phi) A1..A6 Rz(-phi) reached through one leg (4x4).",
            (("q", q), ("leg", leg)),
            (("P", sp.simplify(platform)),),
        ),
        FunctionSpec(
            "leg_ik",
            "Closed-form IK of one leg: q = theta1..theta5 of branch (elbow, wrist), reach = (sin theta3, cos theta2).",
            (("p", p), ("leg", leg), ("branch", branch)),
            (("q", q_ik), ("reach", reach)),
        ),
        FunctionSpec(
            "leg_fk_constraint",
            "FK constraint F(p, theta1) of one leg and its derivatives dF/dp (1x3), dF/dtheta1.",
            (("p", p), ("theta1", sp.Matrix([theta1])), ("leg", leg), ("wrist", sp.Matrix([wrist]))),
            (("F", sp.Matrix([F])), ("dF_dp", dF_dp), ("dF_dtheta1", dF_dtheta1)),
        ),
    ]
