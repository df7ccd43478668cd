"""Kinematics of one leg: chain, closed-form IK (proved against the chain), FK constraint, Jacobians.

The identities behind the generated IK and FK are checked here symbolically, on the expressions
that are emitted; `make derive` stops with an error if one fails.
"""
import sympy as sp
from sympy.simplify.fu import TR10i

from .codegen import FunctionSpec, Square, Wrap
from .dh import (L1, L2, L3, LEG_GEOMETRY, R, a_matrices, close_chain, frames_in_leg, orientation_closure, p, phi, q,
                 r, rot_z)
from .identities import matrix_vanishes, vanishes

elbow, wrist = sp.symbols("elbow wrist", real=True)  # branch signs: ±1
theta1 = sp.Symbol("theta1", real=True)


def leg_coordinates(p_vec):
    """(x_k, y_k, z): the platform centre in leg k's plane, offset by the joint circles (spec §3)."""
    x = sp.cos(phi) * p_vec[0] + sp.sin(phi) * p_vec[1] + r - R
    y = -sp.sin(phi) * p_vec[0] + sp.cos(phi) * p_vec[1]
    return x, y, p_vec[2]


def hooke_local(theta):
    """Hooke centre in the leg plane coordinates (x_k, y_k, z) as a function of θ1, θ2, θ3 (spec §3)."""
    b = L2 + L3 * sp.cos(theta[2])
    return sp.Matrix([
        L1 * sp.cos(theta[0]) + b * sp.cos(theta[0] + theta[1]),
        L3 * sp.sin(theta[2]),
        L1 * sp.sin(theta[0]) + b * sp.sin(theta[0] + theta[1]),
    ])


def chain_position(chain):
    """Platform centre in the leg frame, minus the constant R − r: hooke_local(θ1, θ2, θ3).

    Proved on the chain closed by dh.orientation_closure; the compact form keeps the proofs
    that use it cheap.
    """
    pos = chain[:3, 3].subs(orientation_closure())
    local = hooke_local(q[:3])
    if not matrix_vanishes(sp.Matrix([pos[0] - R + r, pos[1], pos[2]]) - local):
        raise AssertionError("hooke_local disagrees with the D-H chain")
    return local


def clamped_sqrt(value, name):
    """√max(0, value): the stretched pose (|cos θ2| = 1) still gives its solution."""
    return sp.sqrt(sp.Max(0, value))


def plain_sqrt(value, name):
    """√value, for derivatives inside the workspace, where the clamp is inactive."""
    return sp.sqrt(value)


def ik_terms(x, y, z, root):
    """Intermediate terms of the closed form (spec §3) in leg coordinates (x_k, y_k, z).

    `root(value, name)` supplies the two square roots, so that the proof can use symbols C3, S2
    with C3² = 1 − sin²θ3 and S2² = 1 − cos²θ2 on exactly the expressions that are emitted.
    θ1 = atan2(Y, X) is atan2(z, x) − atan2(b sin θ2, L1 + b cos θ2) in one atan2.
    """
    s3 = y / L3
    c3 = wrist * root(1 - Square(s3), "C3")  # Square: from s3 itself, one division fewer
    b = L2 + L3 * c3
    c2 = (x**2 + z**2 - L1**2 - b**2) / (2 * L1 * b)
    s2 = elbow * root(1 - Square(c2), "S2")
    u, v = b * s2, L1 + b * c2
    return {"s3": s3, "c3": c3, "b": b, "c2": c2, "s2": s2, "Y": z * v - x * u, "X": x * v + z * u}


def raw_angles(terms):
    """θ1, θ2, θ3 from the terms, each from one atan2 (in [−π, π])."""
    return (sp.atan2(terms["Y"], terms["X"]), sp.atan2(terms["s2"], terms["c2"]),
            sp.atan2(terms["s3"], terms["c3"]))


def prove_closed_form(local, terms=ik_terms):
    """The emitted closed form closes the chain identically, wherever the pose is reachable.

    `local` is chain_position(chain); `terms` the closed form under test (the emitted one).
    With C3, S2 the square roots (C3² = 1 − s3², S2² = 1 − c2², elbow² = wrist² = 1):
    (c3, s3) and (c2, s2) are unit vectors, so atan2 gives angles with exactly these cosines and
    sines; X² + Y² = (x² + z²)² (Lagrange's identity and the cos θ2 equation), so cos θ1 =
    X/(x² + z²) and sin θ1 = Y/(x² + z²). Substituted into the chain's position (closed by
    dh.orientation_closure) they give (x_k, y_k, z) identically. Domain: x² + z² > 0, b ≠ 0 and the
    radicands ≥ 0 (the runtime reports the rest as unreachable).

    Each identity is decided exactly: with B = 1/b, its numerator must lie in the ideal of those
    relations and B b − 1, i.e. reduce to 0 modulo their Gröbner basis.
    """
    x, y, z, C3, S2, B = sp.symbols("x y z C3 S2 B", real=True)
    t = terms(x, y, z, lambda value, name: {"C3": C3, "S2": S2}[name])

    def numerator(expr):
        """Numerator of expr over denominators free of the roots (1/b^k written as B^k)."""
        expr = expr.replace(lambda u: u.is_Pow and u.base == t["b"] and u.exp.is_negative, lambda u: B ** -u.exp)
        return sp.expand(sp.fraction(sp.together(expr))[0])

    rho2 = x**2 + z**2
    checks = {
        "cos²θ3 + sin²θ3 = 1": t["c3"] ** 2 + t["s3"] ** 2 - 1,
        "cos²θ2 + sin²θ2 = 1": t["c2"] ** 2 + t["s2"] ** 2 - 1,
        "X² + Y² = (x² + z²)²": t["X"] ** 2 + t["Y"] ** 2 - rho2**2,
    }
    trig = {sp.cos(q[0]): t["X"] / rho2, sp.sin(q[0]): t["Y"] / rho2, sp.cos(q[1]): t["c2"],
            sp.sin(q[1]): t["s2"], sp.cos(q[2]): t["c3"], sp.sin(q[2]): t["s3"]}
    for axis, coordinate, value in zip("xyz", (x, y, z), sp.expand_trig(local)):
        checks[f"chain {axis} = {axis}_k"] = value.xreplace(trig) - coordinate
    residuals = {what: numerator(residual) for what, residual in checks.items()}
    roots = (S2, B, C3, elbow, wrist)
    relations = [numerator(S2**2 - 1 + t["c2"] ** 2), B * t["b"] - 1, numerator(C3**2 - 1 + t["s3"] ** 2),
                 elbow**2 - 1, wrist**2 - 1]
    others = set().union(*(e.free_symbols for e in [*relations, *residuals.values()])) - set(roots)
    basis = sp.groebner(relations, *roots, order="lex",
                        domain=sp.QQ.frac_field(*sorted(others, key=sp.default_sort_key)))
    for what, residual in residuals.items():
        if basis.reduce(residual)[1] != 0:
            raise AssertionError(f"closed-form IK: {what} does not hold identically")


def closed_form_ik(p_vec):
    """Joint vector θ1..θ5 of the branch (elbow, wrist), and (sin θ3, cos θ2) for reachability.

    The runtime judges reachability from the returned sin θ3 and cos θ2.
    """
    terms = ik_terms(*leg_coordinates(p_vec), clamped_sqrt)
    th1, th2, th3 = raw_angles(terms)
    # The platform joints' angles by wrapping the closure, not by another atan2: the hot loop of batch IK.
    return (sp.Matrix([wrap(a) for a in close_chain((th1, th2, th3))]),
            sp.Matrix([terms["s3"], terms["c2"]]))


def wrap(angle):
    """The angle in (−π, π] (atan2 alone gives [−π, π]), by as many turns as its range needs; `angle`
    must lie in [−3π, π]."""
    low, high = angle_range(angle)
    if not (low >= -3 * sp.pi and high <= sp.pi):
        raise AssertionError(f"wrap: {angle} may lie outside [-3π, π]")
    return Wrap(angle, 1 if low >= -sp.pi else 2)


def angle_range(angle):
    """Bounds (low, high) of a sum of multiples of π and of atan2 terms (each in [−π, π])."""
    low = high = sp.Integer(0)
    for term in sp.Add.make_args(angle):
        factor, rest = term.as_coeff_Mul()
        if rest == sp.pi or rest == 1:
            low, high = low + term, high + term
        elif isinstance(rest, sp.atan2):
            low, high = low - abs(factor) * sp.pi, high + abs(factor) * sp.pi
        else:
            raise AssertionError(f"wrap: cannot bound {term}")
    return low, high


def fk_constraint(local):
    """F(p, θ1) = 0 of the thesis: derived by eliminating θ2 from the chain position.

    (x − L1 cos θ1)² + (z − L1 sin θ1)² = (L2 + L3 cos θ3)² holds identically on the chain; with
    L3 cos θ3 = wrist·sqrt(L3² − y²) it becomes an equation in p and θ1 alone.
    """
    lhs = (local[0] - L1 * sp.cos(q[0])) ** 2 + (local[2] - L1 * sp.sin(q[0])) ** 2
    if not vanishes(lhs - (L2 + L3 * sp.cos(q[2])) ** 2):
        raise AssertionError("eliminating θ2 failed")
    x, y, z = leg_coordinates(p)
    return (x - L1 * sp.cos(theta1)) ** 2 + (z - L1 * sp.sin(theta1)) ** 2 - (
        L2 + wrist * sp.sqrt(L3**2 - y**2)
    ) ** 2


def folded(mat):
    """mat with sin a cos b ± cos a sin b folded into sin(a ± b) (fu's TR10i), proved equal to mat.

    Frames 1..6 cost 155 operations as a plain product and 131 folded, the platform pose 114 and
    92 (sp.simplify: 131 and 93, in ~16 s instead of a fraction of a second).
    """
    out = mat.applyfunc(TR10i)
    if not matrix_vanishes(out - mat):
        raise AssertionError("folding sums of angles changed the matrix")
    return out


def derive():
    """Run the proofs and return the FunctionSpecs of the kinematics module."""
    a_mats = a_matrices()
    frames = frames_in_leg(a_mats)
    chain = frames[-1]
    local = chain_position(chain)
    prove_closed_form(local)

    leg = sp.Matrix(LEG_GEOMETRY)
    base = rot_z(phi)
    frames_base = [base * T for T in frames]
    platform = base * chain * rot_z(-phi)

    q_ik, reach = closed_form_ik(p)
    F = fk_constraint(local)
    dF_dp = sp.Matrix([[sp.diff(F, pi) for pi in p]])
    dF_dtheta1 = sp.Matrix([sp.diff(F, theta1)])
    branch = sp.Matrix([elbow, wrist])
    # The same F and dF/dp of cos θ1 and sin θ1 given: Newton iterates in p with θ1 fixed.
    c1, s1 = sp.symbols("c1 s1", real=True)
    trig = {sp.cos(theta1): c1, sp.sin(theta1): s1}
    F_cs, dF_dp_cs = F.xreplace(trig), dF_dp.xreplace(trig)
    if (F_cs.has(theta1) or dF_dp_cs.has(theta1)
            or not vanishes(F_cs.xreplace({c1: sp.cos(theta1), s1: sp.sin(theta1)}) - F)):
        raise AssertionError("F is not a function of cos θ1 and sin θ1")
    return [
        FunctionSpec(
            "leg_frames",
            "Poses of D-H frames 1..6 of one leg in the base frame (4x4 each), frame 6 at the platform centre.",
            (("q", q), ("leg", leg)),
            tuple((f"T{j + 1}", folded(T)) for j, T in enumerate(frames_base)),
        ),
        FunctionSpec(
            "leg_platform_pose",
            "Platform pose Rz(phi) A1..A6 Rz(-phi) reached through one leg (4x4).",
            (("q", q), ("leg", leg)),
            (("P", folded(platform)),),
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
        FunctionSpec(
            "leg_fk_residual",
            "FK constraint F and dF/dp (1x3) of one leg at cos theta1, sin theta1 (cs), for Newton in p.",
            (("p", p), ("cs", sp.Matrix([c1, s1])), ("leg", leg), ("wrist", sp.Matrix([wrist]))),
            (("F", sp.Matrix([F_cs])), ("dF_dp", dF_dp_cs)),
        ),
    ]
