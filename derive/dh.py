"""Modified Denavit–Hartenberg chain of one 3-RRRT leg (spec section 2), in SymPy, from derive/leg.toml.

Frame j of leg k sits on joint j; its pose in the base frame is Rz(phi_k) · A1 ⋯ Aj, and
Rz(phi_k) · A1 ⋯ A6 · Rz(−phi_k) is the platform pose P = [diag(−1, −1, 1), p].
"""
import tomllib
from functools import cache
from pathlib import Path

import sympy as sp
from sympy.simplify.fu import TR10i

from .identities import matrix_vanishes

#: The leg as data: its D-H table, joints, geometry and massive links.
LEG = tomllib.loads((Path(__file__).with_name("leg.toml")).read_text())
JOINTS = tuple(row["joint"] for row in LEG["frames"] if "joint" in row)
if any(row["type"] != "revolute" for row in LEG["frames"] if "joint" in row):
    raise NotImplementedError("derive/leg.toml: only revolute joints are derived")
LINKS = tuple(row["link"] for row in LEG["frames"] if "link" in row)
if [row.get("link") for row in LEG["frames"][:len(LINKS)]] != list(LINKS):
    raise NotImplementedError("derive/leg.toml: the massive links must be the first bodies of the chain")

# Symbols shared by every derivation: one vocabulary, as in the runtime.
LEG_GEOMETRY = tuple(sp.Symbol(name, real=True) for name in LEG["geometry"])
_GEOMETRY = {s.name: s for s in LEG_GEOMETRY}
L1, L2, L3, R, r = (_GEOMETRY[name] for name in ("L1", "L2", "L3", "R", "r"))  # the names spec §3's formulas use
phi = _GEOMETRY[LEG["leg_angle"]]
q = sp.Matrix([sp.Symbol(name, real=True) for name in JOINTS])  # θ1..θ5 of one leg
p = sp.Matrix(sp.symbols("p1:4", real=True))  # platform centre in the base frame
ACTUATED = JOINTS.index(LEG["actuated"])
PLATFORM = tuple(JOINTS.index(name) for name in LEG["platform"])


def rot_x(alpha):
    c, s = sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_z(theta):
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def trans(x, y, z):
    return sp.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def dh_matrix(alpha_prev, a_prev, theta, d):
    """Craig's A_j = Rot(x, α_{j−1}) · Trans(a_{j−1}, 0, 0) · Rot(z, θ_j) · Trans(0, 0, d_j)."""
    return rot_x(alpha_prev) * trans(a_prev, 0, 0) * rot_z(theta) * trans(0, 0, d)


def _entry(value):
    """A D-H entry of derive/leg.toml as a SymPy expression in pi, the joint angles and the geometry."""
    known = {**_GEOMETRY, **{s.name: s for s in q}}
    expr = sp.sympify(value, locals=known)
    unknown = expr.free_symbols - set(known.values())
    if unknown:
        raise ValueError(f"derive/leg.toml: {value!r} uses {sorted(map(str, unknown))}, which are neither joints "
                         f"nor geometry ({sorted(known)})")
    return expr


def dh_table():
    """Rows (θ_j, α_{j−1}, a_{j−1}, d_j) for j = 1..6 of derive/leg.toml; frame 6 is the platform centre."""
    return tuple(tuple(_entry(row[key]) for key in ("theta", "alpha", "a", "d")) for row in LEG["frames"])


def a_matrices():
    """A1..A6 of the table, in the order of the chain."""
    return [dh_matrix(alpha, a, theta, d) for theta, alpha, a, d in dh_table()]


def frames_in_leg(a_mats):
    """Poses of frames 1..6 in the leg's own base frame: A1, A1·A2, …, A1⋯A6."""
    out, T = [], sp.eye(4)
    for A in a_mats:
        T = T * A
        out.append(T)
    return out


def platform_pose(p_vec):
    """P of the spec: the platform keeps the orientation diag(−1, −1, 1)."""
    return sp.Matrix([[-1, 0, 0, p_vec[0]], [0, -1, 0, p_vec[1]], [0, 0, 1, p_vec[2]], [0, 0, 0, 1]])


def _angle_candidates(equation, unknown):
    """Values of `unknown` that solve k·cos(A) + c = 0 or k·sin(A) + c = 0, with k, c numbers and A
    linear in `unknown` with a constant slope: both angles of the acos (asin) in one turn. None if
    `equation` is not of that form."""
    trig = [f for f in equation.atoms(sp.sin, sp.cos) if unknown in f.free_symbols]
    if len(trig) != 1:
        return None
    f, u = trig[0], sp.Dummy()
    linear = sp.expand(equation.xreplace({f: u}))
    k, c = linear.coeff(u, 1), linear.coeff(u, 0)
    angle = f.args[0]
    slope = sp.diff(angle, unknown)
    if (sp.expand(linear - k * u - c) != 0 or k.free_symbols or c.free_symbols or k == 0
            or slope.free_symbols or slope == 0 or abs(c / k) > 1):
        return None
    value = -c / k
    roots = (sp.acos(value), -sp.acos(value)) if f.func == sp.cos else (sp.asin(value), sp.pi - sp.asin(value))
    rest = angle.subs(unknown, 0)
    return sorted({sp.expand((root - rest) / slope) for root in roots}, key=sp.default_sort_key)


def _solve_rotation(residual, unknowns, solution):
    """Candidate assignments of `unknowns` (joint indices) that make the rotation `residual` vanish,
    solved one entry at a time: each unknown from the first entry it alone appears in, the entries
    folded into sines and cosines of sums of angles (fu's TR10i) after each step."""
    if not unknowns:
        return [solution]
    current = residual.applyfunc(TR10i)
    for index in unknowns:
        rest = [j for j in unknowns if j != index]
        for equation in current:
            if equation.free_symbols & {q[j] for j in rest}:
                continue
            candidates = _angle_candidates(equation, q[index])
            if candidates is not None:
                return [found for value in candidates
                        for found in _solve_rotation(current.xreplace({q[index]: value}), rest,
                                                     {**solution, q[index]: value})]
    raise ValueError("derive/leg.toml: the platform joints' angles do not follow entry by entry from the "
                     "constant orientation")


@cache
def orientation_closure():
    """{θ4: −θ3, θ5: −π − θ1 − θ2}: the platform (Hooke) joints' angles that keep the platform's
    orientation diag(−1, −1, 1) (spec section 2), derived from the chain and proved on it.

    Of the solutions, equal modulo 2π, each angle takes the one whose constant lies in (−2π, 0]: with
    θ1..θ3 in [−π, π] the angle then lies in [−3π, π], where `wrap` moves it into (−π, π].
    """
    chain = frames_in_leg(a_matrices())[-1]
    residual = chain[:3, :3] - platform_pose(p)[:3, :3]
    solutions = [s for s in _solve_rotation(residual, PLATFORM, {}) if matrix_vanishes(residual.xreplace(s))]
    if not solutions:
        raise ValueError("derive/leg.toml: no angles of the platform joints keep the platform's orientation")

    def offset(angle):
        return angle.as_independent(*q)[0]

    chosen = [s for s in solutions if all(-2 * sp.pi < offset(s[q[j]]) <= 0 for j in PLATFORM)]
    if len(chosen) != 1:
        raise ValueError(f"derive/leg.toml: the constant orientation gives {len(chosen)} closures {chosen}")
    return chosen[0]


def close_chain(values, rates=False):
    """The leg's joint vector (θ1..θ5) from the values of the other joints (θ1..θ3): the platform
    joints from orientation_closure; with rates=True the values are velocities or accelerations,
    and the platform joints' follow linearly."""
    closure = orientation_closure()
    free = [s for s in q if s not in closure]
    given = dict(zip(free, values))
    if rates:
        return [sum(sp.diff(closure[s], f) * given[f] for f in free) if s in closure else given[s] for s in q]
    return [closure[s].xreplace(given) if s in closure else given[s] for s in q]
