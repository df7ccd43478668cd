"""The dynamic regressor of the closed chain (spec §13): τ = Y(p, ṗ, p̈) π, linear in the dynamic parameters π.

π: per leg k, the barycentric parameters of links 1..3 (dynamics.inertial_vector: m, h = m c, the
inertia about frame j's origin); the platform mass; the Coulomb and viscous coefficients of the
actuated and of the passive joints (spec §9, as robot files give them; the load-dependent part
F_c = μ ρ |f| is not linear in π and is left out).

The regressor follows from virtual work, not from the cut-open solve the runtime's inverse dynamics
uses, so that the two check each other. With q̇_k = G_k ṗ the joint rates of leg k (5x3) and
θ̇1 = J_a ṗ the actuated ones (J_a's row k is G_k's actuated row), d'Alembert's principle for the
platform (it only translates) and the legs gives

    J_aᵀ τ = Σ_k G_kᵀ (τ_open,k − τ_f,k) + m_p (p̈ − g) − F,

with τ_open,k = Y_open,k π_k the torques of leg k as an open chain moving as it does in the closed
one (no tip wrench), τ_f the joints' friction torques and F the external force on the platform.
Hence Y = J_a⁻ᵀ [G_kᵀ Y_open,k (each leg), p̈ − g, friction columns] and τ_F = −J_a⁻ᵀ F.

grouping_rules() states the parameters that do not change τ, per leg (the null directions of Y),
and proves them: they are the symbolic counterpart of the runtime's numerical base parameters.
"""
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import sympy as sp

from .codegen import FunctionSpec
from .dh import ACTUATED, LEG, LEG_GEOMETRY, L1, L2, L3, a_matrices, close_chain, phi, q, r, rot_z
from .dynamics import (LINK_COUNT, gravity, inertial_vector, jacobian_inverse, newton_euler, qd, qdd, wrench)
from .identities import matrix_vanishes, vanishes
from .kinematics import hooke_local

LEGS = LEG["legs"]
#: The friction coefficients in π, named as the robot's Friction fields (spec §9), and the joints each acts at.
FRICTION = (("actuated_coulomb", "actuated"), ("actuated_viscous", "actuated"),
            ("passive_coulomb", "passive"), ("passive_viscous", "passive"))
PLATFORM_MASS = "m_platform"
smoothing = sp.Symbol("omega_s", positive=True)  # ω_s of τ_f = −(F_c tanh(q̇ / ω_s) + F_v q̇)
pdd = sp.Matrix(sp.symbols("pdd1:4", real=True))
force = sp.Matrix(sp.symbols("F1:4", real=True))


def leg_symbols(k):
    """Leg k's (0-based) joint angles, rates, accelerations and geometry: the generic symbols renamed _k+1."""
    def rename(symbols):
        return sp.Matrix([sp.Symbol(f"{s.name}_{k + 1}", real=True) for s in symbols])
    return rename(q), rename(qd), rename(qdd), rename(LEG_GEOMETRY)


def parameter_names():
    """π's names, in order: legk_<inertial name> (k = 1..3), m_platform, the friction coefficients."""
    inertial = [s.name for s in inertial_vector()]
    return (tuple(f"leg{k}_{name}" for k in range(1, LEGS + 1) for name in inertial)
            + (PLATFORM_MASS,) + tuple(name for name, _ in FRICTION))


def parameter_units():
    """The SI unit of each entry of π (ASCII, as in CSV headers)."""
    unit = {"m": "kg", "h": "kg*m", "I": "kg*m^2"}
    inertial = [unit[s.name[0]] for s in inertial_vector()]
    return tuple(inertial * LEGS) + ("kg",) + tuple("N*m" if name.endswith("coulomb") else "N*m*s/rad"
                                                   for name, _ in FRICTION)


def base_order():
    """The order in which the numerical base parameters keep columns (indices into π): the platform mass
    first, then per link its inertias, first moments and mass, then friction. A column is dependent when
    it lies in the span of the ones before it, so a link's mass and a tip's first moment fold into the
    link before it and into the platform, as the grouping rules do (Khalil's convention)."""
    names = parameter_names()
    inertial = [s.name for s in inertial_vector()]
    per_link = [[n for n in inertial if n.endswith(str(j + 1)) and n.startswith(prefix)]
                for j in range(LINK_COUNT) for prefix in ("I", "h", "m")]
    link_order = [n for group in per_link for n in group]
    order = [names.index(PLATFORM_MASS)]
    order += [names.index(f"leg{k}_{n}") for k in range(1, LEGS + 1) for n in link_order]
    order += [names.index(name) for name, _ in FRICTION]
    assert sorted(order) == list(range(len(names)))
    return tuple(order)


def open_chain_regressor():
    """Y_open (5 x 30): one leg's joint torques as an open chain (no tip wrench), τ_open = Y_open π_leg,
    in the generic symbols q, qd, qdd, the leg geometry and gravity."""
    tau = newton_euler(a_matrices())["tau"].xreplace({w: 0 for w in wrench})
    pi = inertial_vector()
    Y = tau.jacobian(pi)
    if any(sp.diff(e, s) != 0 for e in Y for s in pi) or not matrix_vanishes(sp.expand(Y * pi - tau)):
        raise AssertionError("the open-chain torques are not linear in the inertial parameters")
    return Y


def joint_rates():
    """G (5 x 3): the leg's joint rates per unit platform velocity, q̇ = G ṗ, in θ1..θ3 and φ
    (dynamics.jacobian_inverse, proved there, and the closure's rates)."""
    rows = jacobian_inverse(q[:3, 0]) * rot_z(-phi)[:3, :3]
    return sp.Matrix.hstack(*(sp.Matrix(close_chain(rows[:, i], rates=True)) for i in range(3)))


def closed_chain_regressor():
    """(Y 3 x n_π, τ_F 3) of the closed chain in each leg's symbols (leg_symbols), pdd, gravity, force, ω_s."""
    Y_open, G = open_chain_regressor(), joint_rates()
    columns, friction_terms, actuated_rows = [], {"actuated": [], "passive": []}, []
    for k in range(LEGS):
        q_k, qd_k, qdd_k, leg_k = leg_symbols(k)
        to_leg = {**dict(zip(q, q_k)), **dict(zip(qd, qd_k)), **dict(zip(qdd, qdd_k)), **dict(zip(LEG_GEOMETRY, leg_k))}
        G_k = G.xreplace(to_leg)
        columns.append(G_k.T * Y_open.xreplace(to_leg))
        actuated_rows.append(G_k[ACTUATED, :])
        for j in range(len(q)):
            kind = "actuated" if j == ACTUATED else "passive"
            friction_terms[kind].append((G_k[j, :].T, qd_k[j]))
    # J_aᵀ⁻¹ = adj / det of a 3x3 of placeholders, then the entries: CSE shares them.
    placeholders = sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"a{i}{j}"))
    inverse = (placeholders.adjugate() / placeholders.det()).xreplace(
        dict(zip(placeholders, sp.Matrix.vstack(*actuated_rows).T)))
    blocks = [inverse * c for c in columns] + [inverse * (pdd - gravity)]
    for name, kind in FRICTION:
        law = (lambda v: sp.tanh(v / smoothing)) if name.endswith("coulomb") else (lambda v: v)
        if kind == "actuated":  # J_a⁻ᵀ Σ_k G_k[actuated]ᵀ x_k = J_a⁻ᵀ J_aᵀ x = x: leg k's own term
            blocks.append(sp.Matrix([law(rate) for _, rate in friction_terms[kind]]))
        else:
            blocks.append(inverse * sum((row * law(rate) for row, rate in friction_terms[kind]), sp.zeros(3, 1)))
    return sp.Matrix.hstack(*blocks), -inverse * force


# --- grouping rules: the parameters that leave τ unchanged -------------------------------------------------

def _direction(entries):
    """A vector over one leg's inertial parameters (and the platform mass, last) from {name: coefficient}."""
    names = [s.name for s in inertial_vector()] + [PLATFORM_MASS]
    unknown = set(entries) - set(names)
    assert not unknown, unknown
    return sp.Matrix([entries.get(n, 0) for n in names])


def _point_mass(link, c):
    """The barycentric parameters of a unit point mass at c (frame `link`, 1-based) of that link."""
    xx, yy, zz = (c.dot(c) - c[i] ** 2 for i in range(3))
    xy, xz, yz = -c[0] * c[1], -c[0] * c[2], -c[1] * c[2]
    values = (1, *c, xx, yy, zz, xy, xz, yz)
    names = ("m", "hx", "hy", "hz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
    return {f"{n}{link}": v for n, v in zip(names, values) if v != 0}


def _minus(a, b):
    return {n: a.get(n, 0) - b.get(n, 0) for n in set(a) | set(b) if a.get(n, 0) - b.get(n, 0) != 0}


def grouping_rules():
    """[(name, direction)]: per leg, directions d of (its 30 inertial parameters, m_platform) along which
    the actuator torques do not change, in the geometry symbols L1, L2, L3 of that leg.

    Link 1 turns about a fixed axis z1 ⟂ g, link 2 about z2 ∥ z1: of their parameters only Izz, hx, hy
    act. A point mass at joint j + 1 is the same whether it belongs to link j or j + 1; one at link 3's
    tip, the Hooke centre, moves with the platform. Link 3 turns about z3 = y2 relative to link 2: a
    first moment along z3 and an inertia symmetric about z3 (Ixx3 = Iyy3, Izz3 = 0) move with link 2.
    """
    rules = [(f"link1's {n} unseen (fixed axis z1)", _direction({f"{n}1": 1}))
             for n in ("m", "hz", "Ixx", "Iyy", "Ixy", "Ixz", "Iyz")]
    rules += [(f"link2's {n} unseen (axis z2 parallel to z1)", _direction({f"{n}2": 1}))
              for n in ("hz", "Ixx", "Iyy", "Ixy", "Ixz", "Iyz")]
    origin = sp.zeros(3, 1)
    rules.append(("a mass at joint 2: link2's or link1's",
                  _direction(_minus(_point_mass(2, origin), _point_mass(1, sp.Matrix([L1, 0, 0]))))))
    rules.append(("a mass at joint 3: link3's or link2's",
                  _direction(_minus(_point_mass(3, origin), _point_mass(2, sp.Matrix([L2, 0, 0]))))))
    # d/dε of a mass at ε z3 (frame 3) = ε y2 + (L2, 0, 0) (frame 2), at ε = 0, per unit mass
    eps = sp.Symbol("epsilon")
    on_axis = _minus(_point_mass(3, sp.Matrix([0, 0, eps])), _point_mass(2, sp.Matrix([L2, eps, 0])))
    rules.append(("a first moment along z3: link3's or link2's",
                  _direction({n: sp.diff(v, eps).subs(eps, 0) for n, v in on_axis.items()})))
    rules.append(("an inertia symmetric about z3: link3's or link2's",  # diag(1, 1, 0) in frame 3 = diag(1, 0, 1) in 2
                  _direction({"Ixx3": 1, "Iyy3": 1, "Ixx2": -1, "Izz2": -1})))
    rules.append(("a mass at link3's tip (the Hooke centre): the leg's or the platform's",
                  _direction({**_point_mass(3, sp.Matrix([L3, 0, 0])), PLATFORM_MASS: -1})))
    return rules


def prove_grouping_rules(rules=None):
    """Each rule (default grouping_rules()) leaves the closed chain's torques unchanged; checked on the open-chain torques of one leg.

    For a direction d = (d_leg, d_platform): Y_open d_leg = 0, or, for the tip, Y_open d_leg = J_hᵀ (a − g)
    with J_h = ∂h/∂θ of the Hooke centre h (kinematics.hooke_local), a = J_h θ̈ + J̇_h θ̇ its acceleration and g
    in the leg frame: the torques a unit mass riding on the Hooke centre needs. Since the Hooke centre
    moves with the platform, G_kᵀ J_hᵀ (a − g) = p̈ − g, which is m_platform's column before J_a⁻ᵀ.
    """
    Y = open_chain_regressor()
    closure = dict(zip(q[3:, 0], close_chain(q[:3, 0])[3:]))
    t, td, tdd = q[:3, 0], qd[:3, 0], qdd[:3, 0]
    J = hooke_local(t).jacobian(t)
    g_leg = rot_z(-phi)[:3, :3] * gravity
    accel = J * tdd + (J * td).jacobian(t) * td
    tip = (J.T * (accel - g_leg)).col_join(sp.zeros(len(q) - 3, 1))
    rules = grouping_rules() if rules is None else rules
    for name, d in rules:
        expected = tip * -d[-1] if d[-1] != 0 else sp.zeros(len(q), 1)
        if not matrix_vanishes((Y * d[:-1, 0] - expected).xreplace(closure)):
            raise AssertionError(f"grouping rule '{name}' changes the torques")
    # the rules are independent: their count is the leg's share of the dependent parameters
    numeric = np.array(sp.Matrix.hstack(*(d for _, d in rules)).subs({L1: 0.3, L2: 0.2, L3: 0.7}), dtype=float)
    if np.linalg.matrix_rank(numeric) != len(rules):
        raise AssertionError("the grouping rules are not independent")


def derive():
    prove_grouping_rules()
    Y, tau_force = closed_chain_regressor()
    per_leg = [leg_symbols(k) for k in range(LEGS)]
    stacked = [sp.Matrix.vstack(*(s[i] for s in per_leg)) for i in range(4)]
    return [
        FunctionSpec(
            "regressor",
            "The closed chain's dynamic regressor: actuator torques tau = Y pi + tau_force (3), Y (3 x n_pi) in "
            "the order of parameters.DYNAMIC_PARAMETERS, tau_force the torques balancing the external force on "
            "the platform. Inputs per leg k (leg-major): q, qd, qdd (5 each), legs (the leg geometry, 6 each).",
            (("q", stacked[0]), ("qd", stacked[1]), ("qdd", stacked[2]), ("legs", stacked[3]), ("pdd", pdd),
             ("gravity", gravity), ("force", force), ("smoothing", sp.Matrix([smoothing]))),
            (("Y", Y), ("tau_force", tau_force)),
        ),
    ]


# --- the emitted function against an independent inverse dynamics -------------------------------------------

def _load(out):
    """The generated package just written into `out`, imported without writing bytecode there."""
    name = "_rrrt_fresh_generated"
    spec = importlib.util.spec_from_file_location(name, Path(out) / "__init__.py",
                                                  submodule_search_locations=[str(out)])
    package = importlib.util.module_from_spec(spec)
    sys.modules[name] = package
    dont_write, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        spec.loader.exec_module(package)
        return (importlib.import_module(f"{name}.dynamics"), importlib.import_module(f"{name}.regressor"))
    finally:
        sys.dont_write_bytecode = dont_write
        for module in [m for m in sys.modules if m.split(".")[0] == name]:
            del sys.modules[module]


def _cut_chain_torques(dyn, motion, legs, pi, pdd_, g, F, omega_s):
    """Actuator torques from the emitted leg_newton_euler: each leg cut at its Hooke joint with an unknown
    wrench (6), the passive joints' torques equal to their friction, the platform's Newton and Euler
    equations (about its centre): 18 equations, solved densely (not as the runtime does)."""
    ne = dyn.leg_newton_euler()
    n_inertial = len(inertial_vector())
    coulomb_a, viscous_a, coulomb_p, viscous_p = pi[-4:]
    m_p = pi[-5]
    rows, rhs, pieces = [], [], []
    for k, ((q_k, qd_k, qdd_k), leg) in enumerate(zip(motion, legs)):
        inertial = pi[k * n_inertial:(k + 1) * n_inertial]
        base = np.array(ne(q_k, qd_k, qdd_k, leg, inertial, g, np.zeros(6))[0]).ravel()
        unit = np.column_stack([np.array(ne(q_k, qd_k, qdd_k, leg, inertial, g, e)[0]).ravel() - base
                                for e in np.eye(6)])
        coulomb = np.where(np.arange(len(q)) == ACTUATED, coulomb_a, coulomb_p)
        viscous = np.where(np.arange(len(q)) == ACTUATED, viscous_a, viscous_p)
        tau_f = -(coulomb * np.tanh(qd_k / omega_s) + viscous * qd_k)
        for j in range(len(q)):
            if j != ACTUATED:
                row = np.zeros(6 * LEGS)
                row[6 * k:6 * k + 6] = unit[j]
                rows.append(row)
                rhs.append(tau_f[j] - base[j])
        pieces.append((base, unit, tau_f))
    for axis in range(3):  # Newton: Σ f_k = F + m_p (g − p̈)
        row = np.zeros(6 * LEGS)
        row[axis::6] = 1
        rows.append(row)
        rhs.append(F[axis] + m_p * (g[axis] - pdd_[axis]))
    euler = np.zeros((3, 6 * LEGS))  # Σ_k arm_k × f_k + n_k = 0, arm_k = Hooke centre − p
    for k, leg in enumerate(legs):
        r_k, phi_k = leg[LEG_GEOMETRY.index(r)], leg[LEG_GEOMETRY.index(phi)]
        arm = r_k * np.array([math.cos(phi_k), math.sin(phi_k), 0.0])
        euler[:, 6 * k:6 * k + 3] = _cross_matrix(arm)
        euler[:, 6 * k + 3:6 * k + 6] = np.eye(3)
    rows.extend(euler)
    rhs.extend(np.zeros(3))
    w = np.linalg.solve(np.array(rows), np.array(rhs))
    return np.array([base[ACTUATED] + unit[ACTUATED] @ w[6 * k:6 * k + 6] - tau_f[ACTUATED]
                     for k, (base, unit, tau_f) in enumerate(pieces)])


def _cross_matrix(a):
    """[a]×: [a]× b = a × b."""
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def check_emitted(out, states=20, seed=0):
    """Y π + τ_F of the emitted regressor against the cut-chain inverse dynamics of the emitted leg
    functions at random states, random per-leg geometries and random π; returns the largest error
    relative to the largest torque, and raises AssertionError above 1e-9."""
    dyn, reg = _load(out)
    motion_f, regressor_f = dyn.leg_joint_motion(), reg.regressor()
    rng = np.random.default_rng(seed)
    n_pi, worst, done = len(parameter_names()), 0.0, 0
    while done < states:
        # about the thesis's dynamics robot (spec §6), each leg perturbed on its own
        legs = [np.array([0.4, 0.1, 0.8, 0.4, 0.1, 2 * math.pi * k / LEGS]) * rng.uniform(0.9, 1.1, 6)
                for k in range(LEGS)]
        p, pd = rng.uniform([-0.3, -0.3, 0.7], [0.3, 0.3, 1.1]), rng.normal(0, 1, 3)
        pdd_, g, F = rng.normal(0, 3, 3), rng.normal(0, 10, 3), rng.normal(0, 10, 3)
        motion = [tuple(np.array(v).ravel() for v in motion_f(p, pd, pdd_, leg, [1, 1])) for leg in legs]
        if not all(np.isfinite(np.concatenate(m)).all() for m in motion):
            continue  # unreachable
        pi, omega_s = rng.uniform(0.1, 2.0, n_pi), rng.uniform(0.01, 1.0)
        Y, tau_F = (np.array(v) for v in regressor_f(
            np.concatenate([m[0] for m in motion]), np.concatenate([m[1] for m in motion]),
            np.concatenate([m[2] for m in motion]), np.concatenate(legs), pdd_, g, F, omega_s))
        reference = _cut_chain_torques(dyn, motion, legs, pi, pdd_, g, F, omega_s)
        worst = max(worst, np.abs(Y @ pi + tau_F.ravel() - reference).max() / np.abs(reference).max())
        done += 1
    if worst > 1e-9:
        raise AssertionError(f"the emitted regressor differs from the cut-chain inverse dynamics by {worst:.3g}")
    return worst


PARAMETERS_DOC = "The dynamic parameters pi of the regressor (tau = Y pi): names, units, the base parameters' column order."


def parameter_constants():
    """(name, value, comment) of every constant of generated/parameters.py, in order."""
    names = parameter_names()
    return (
        ("DYNAMIC_PARAMETERS", names, "the dynamic parameters pi, in the order of the regressor's columns"),
        ("DYNAMIC_UNITS", parameter_units(), "the SI unit of each entry of pi"),
        ("LEG_PARAMETER_COUNT", len(inertial_vector()), "leg k's entries of pi: legk_<name> at (k - 1) times this on"),
        ("PLATFORM_MASS", PLATFORM_MASS, "the platform mass's name in pi"),
        ("FRICTION_PARAMETERS", tuple(name for name, _ in FRICTION),
         "the friction coefficients in pi, named as the robot's Friction fields"),
        ("BASE_ORDER", base_order(), "the order in which the base parameters keep independent columns (indices "
                                     "into pi): a column that lies in the span of the ones before it folds into them"),
    )
