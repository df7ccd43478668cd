"""Barycentric inertial parameters and per-leg link data (issue 23, item 3).

References, none sharing code with derive/ or the runtime's conversion:
- the thesis's eq. 3-17 in its centre-of-mass form (F = m v̇_c, N = I_C ω̇ + ω × I_C ω, n_i with
  c × F), written here in NumPy on conftest's NumPy D-H frames, from the robot's own masses, COMs
  and inertias about the COM: the generated recursion (barycentric input) must give its τ, f, n;
- Pinocchio's RNEA on the closed chain (tests/reference/pinocchio_3rrrt.py) with per-leg bodies;
- linearity itself: τ = Y π, so τ(π1 + π2) = τ(π1) + τ(π2) and τ(3 π) = 3 τ(π).
"""
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import PER_LEG_TOML, leg_frames, per_leg_robot
from rrrt_runtime._generated import dynamics as gen_dynamics

from rrrt_runtime import PRESETS, InputError, preset
from rrrt_runtime.model.dynamics import (
    DEFAULT_BRANCH,
    PARAMETER_NAMES,
    inverse_dynamics,
    inverse_dynamics_function,
    parameter_vector,
)
from rrrt_runtime.model.robot import robot_from_dict
from rrrt_runtime.model.trajectory import circle

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import pinocchio_3rrrt as pin_ref  # noqa: E402

#: Two double-precision evaluations of the same recursion in different association.
REL = 1e-12
DYNAMICS_PRESETS = [name for name in PRESETS if preset(name).inertial is not None]


def com_form_leg(q, qd, qdd, leg, links, gravity, wrench):
    """Thesis eq. 3-17 on one leg in its COM form (Craig's recursion): links[j] = (m, c, I_C) in
    frame j; wrench: the platform's (force, moment at the Hooke centre) on the leg, base frame.
    Returns tau (5), f, n (5, 3), each joint i's force and moment on body i in frame i."""
    frames = [np.eye(4)] + leg_frames(q, leg)[:5]
    base = np.eye(3)
    base[:2, :2] = [[np.cos(leg[5]), -np.sin(leg[5])], [np.sin(leg[5]), np.cos(leg[5])]]
    frames[0][:3, :3] = base
    rel = [np.linalg.solve(frames[i], frames[i + 1]) for i in range(5)]  # A_{i+1}: frame i+1 in frame i
    z = np.array([0.0, 0.0, 1.0])
    w, dw, a = np.zeros(3), np.zeros(3), -base.T @ gravity
    F, N = [], []
    for i in range(5):
        R, P = rel[i][:3, :3], rel[i][:3, 3]
        a = R.T @ (np.cross(dw, P) + np.cross(w, np.cross(w, P)) + a)
        dw = R.T @ dw + np.cross(R.T @ w, qd[i] * z) + qdd[i] * z
        w = R.T @ w + qd[i] * z
        if i < 3:
            m, c, I = links[i]
            F.append(m * (np.cross(dw, c) + np.cross(w, np.cross(w, c)) + a))
            N.append(I @ dw + np.cross(w, I @ w))
    f_next, n_next = -frames[5][:3, :3].T @ wrench[:3], -frames[5][:3, :3].T @ wrench[3:]
    R_next, P_next = np.eye(3), np.zeros(3)
    f, n = [None] * 5, [None] * 5
    for i in reversed(range(5)):
        Fi, Ni, ci = (F[i], N[i], links[i][1]) if i < 3 else (np.zeros(3),) * 3
        f[i] = R_next @ f_next + Fi
        n[i] = Ni + R_next @ n_next + np.cross(ci, Fi) + np.cross(P_next, R_next @ f_next)
        f_next, n_next, R_next, P_next = f[i], n[i], rel[i][:3, :3], rel[i][:3, 3]
    return np.array([ni[2] for ni in n]), np.array(f), np.array(n)


def robot_links(robot, k):
    """Leg k's (m, c, I_C) per link from the robot's Inertial, with spec §6's slender-rod defaults."""
    inertial, lengths = robot.inertial.leg(k), robot.geometry.leg(k)[:3]
    out = []
    for m, c, I, L in zip(inertial.masses, inertial.com, inertial.inertia, lengths):
        out.append((m, np.array([L / 2, 0, 0]) if c is None else np.array(c),
                    np.diag([0, m * L ** 2 / 12, m * L ** 2 / 12]) if I is None else np.array(I)))
    return out


@pytest.mark.parametrize("name", DYNAMICS_PRESETS + ["per-leg"])
def test_generated_recursion_gives_the_com_form_torques_and_reactions(name):
    """At random (not necessarily assembled) joint states, gravities and tip wrenches, the
    generated leg_newton_euler fed parameter_vector's barycentric entries gives eq. 3-17's τ, f, n
    computed from the robot's masses, COMs and inertias about the COM."""
    robot = per_leg_robot() if name == "per-leg" else preset(name)
    rng = np.random.default_rng(23)
    params = dict(zip(PARAMETER_NAMES, parameter_vector(robot)))
    ne = gen_dynamics.leg_newton_euler()
    for k in range(3):
        leg = np.array([*robot.geometry.leg(k)])
        pi = [params[n] for n in PARAMETER_NAMES if n.startswith(f"leg{k + 1}_")]
        for _ in range(5):
            q, qd, qdd = rng.uniform(-np.pi, np.pi, 5), rng.normal(size=5), rng.normal(scale=5, size=5)
            gravity, wrench = rng.normal(scale=10, size=3), rng.normal(scale=20, size=6)
            out = ne(q=q, qd=qd, qdd=qdd, leg=leg, inertial=pi, gravity=gravity, wrench=wrench)
            tau, f, n = com_form_leg(q, qd, qdd, leg, robot_links(robot, k), gravity, wrench)
            scale = np.abs(n).max() + robot.geometry.scale * np.abs(f).max()
            assert np.abs(np.asarray(out["tau"]).ravel() - tau).max() <= REL * scale
            assert np.abs(np.asarray(out["f"]).T - f).max() <= REL * np.abs(f).max()
            assert np.abs(np.asarray(out["n"]).T - n).max() <= REL * scale


def test_torques_and_reactions_are_linear_in_the_inertial_parameters(thesis_dynamics):
    """With no external platform force, τ = Y(p, ṗ, p̈) π over the links' barycentric entries and the
    platform mass: random π1, π2 (physical or not) give τ(π1 + π2) = τ(π1) + τ(π2), τ(3 π1) = 3 τ(π1)
    and τ(0) = 0, and so for every joint's reaction."""
    rng = np.random.default_rng(25)
    base = parameter_vector(thesis_dynamics)
    inertial = np.array([n.startswith("leg") or n == "m_platform" for n in PARAMETER_NAMES])
    f = inverse_dynamics_function()

    def outputs(p, pd, pdd, pi):
        params = base.copy()
        params[inertial] = pi
        out = f(p=p, pd=pd, pdd=pdd, params=params, branch=DEFAULT_BRANCH)
        return {key: np.asarray(out[key]) for key in ("tau", "f", "n")}

    for p, pd, pdd in [([0.2, 0.0, 1.0], [0.0, 0.6, 0.0], [-2.0, 0.0, 0.0]),
                       ([0.05, -0.1, 0.9], [0.6, -0.3, 0.7], [-3.0, 4.0, 2.0])]:
        pi1, pi2 = rng.normal(size=(2, inertial.sum()))
        y1, y2, y12, y3, y0 = (outputs(p, pd, pdd, pi) for pi in (pi1, pi2, pi1 + pi2, 3 * pi1, 0 * pi1))
        for key in y1:
            scale = np.abs(y1[key]).max() + np.abs(y2[key]).max()
            assert scale > 1.0
            assert np.abs(y12[key] - y1[key] - y2[key]).max() <= REL * scale, key
            assert np.abs(y3[key] - 3 * y1[key]).max() <= REL * 3 * np.abs(y1[key]).max(), key
            assert np.abs(y0[key]).max() == 0, key


# --- per-leg values -----------------------------------------------------------------------------------

def pinocchio_params(robot):
    """pin_ref's per-leg params of a robot, its links resolved as robot_links does."""
    g = robot.geometry
    links = [robot_links(robot, k) for k in range(3)]
    return {"L1": g.L1, "L2": g.L2, "L3": g.L3, "R": g.R, "r": g.r, "phi": g.phi, "per_leg": True,
            "m": [[m for m, _, _ in leg] for leg in links], "com": [[c for _, c, _ in leg] for leg in links],
            "inertia": [[I for _, _, I in leg] for leg in links], "mp": robot.inertial.platform_mass,
            "gravity": list(robot.gravity), "F_ext": list(robot.platform_force)}


def test_per_leg_robot_matches_pinocchio_with_per_leg_bodies():
    robot = per_leg_robot()
    assert robot.inertial.per_leg
    prep = pin_ref.prepare(pinocchio_params(robot))
    tr = circle(samples=7)
    res = inverse_dynamics(robot, tr)
    shared = inverse_dynamics(robot_from_dict(_leg1_everywhere(), "leg1", "leg 1's values"), tr)
    for i in range(len(tr.t)):
        ref = pin_ref.inverse_dynamics_prepared(prep, tr.p[i], tr.pd[i], tr.pdd[i])
        assert np.abs(res.tau[i] - ref["tau"]).max() <= 1e-9 * np.abs(ref["tau"]).max()
    # not trivially: leg 1's values on every leg give other torques
    assert np.abs(shared.tau - res.tau).max() > 1e-2 * np.abs(res.tau).max()


def _leg1_everywhere():
    """PER_LEG_TOML's data with leg 1's values on every leg."""
    data = tomllib.loads(PER_LEG_TOML)
    for section in ("masses", "centre_of_mass", "inertia"):
        for key, value in data[section].items():
            data[section][key] = value["leg1"] if isinstance(value, dict) else value[0] if isinstance(
                value, list) and section == "masses" else value
    return data


def test_equal_per_leg_values_give_exactly_the_shared_robots_numbers(thesis_dynamics):
    text = (PER_LEG_TOML.split("[masses]")[0] + "[masses]\nlink1 = [2.0, 2.0, 2.0]\nlink2 = { leg1 = 0.5, leg2 = 0.5, "
            "leg3 = 0.5 }\nlink3 = 2.0\nplatform = 3.0\n[inertia]\nlink3 = { leg1 = [0.0, 0.1067, 0.1067], leg2 = "
            "[0.0, 0.1067, 0.1067], leg3 = [0.0, 0.1067, 0.1067] }\n")
    robot = robot_from_dict(tomllib.loads(text), "equal", "equal per-leg values")
    shared = robot_from_dict(tomllib.loads(text.split("[masses]")[0] + "[masses]\nlink1 = 2.0\nlink2 = 0.5\n"
                                           "link3 = 2.0\nplatform = 3.0\n[inertia]\nlink3 = [0.0, 0.1067, 0.1067]\n"),
                             "shared", "shared values")
    assert not robot.inertial.per_leg
    np.testing.assert_array_equal(parameter_vector(robot), parameter_vector(shared))
    tr = circle(samples=5)
    np.testing.assert_array_equal(inverse_dynamics(robot, tr).tau, inverse_dynamics(shared, tr).tau)


@pytest.mark.parametrize("mass, inertia, message", [
    ("{ leg1 = 2.0, leg2 = 2.0 }", "", r"\[masses\] link1: per-leg values need exactly the keys leg1, leg2, leg3, "
                                       "got leg1, leg2"),
    ("[2.0, 2.0]", "", r"\[masses\] link1 \(a mass, or a list of 3: one per leg\) must be a list of 3"),
    ("[2.0, -1.0, 2.0]", "", "mass of link1 on leg 2 must be a finite number >= 0 kg"),
    ("2.0", "link2 = { leg1 = [0.0, 0.01, 0.01], leg2 = [0.0, 0.01, 0.5], leg3 = [0.0, 0.01, 0.01] }",
     "inertia of link2 on leg 2 is not a body's"),
])
def test_bad_per_leg_values_are_refused_with_what_was_expected(mass, inertia, message):
    text = (PER_LEG_TOML.split("[masses]")[0] + f"[masses]\nlink1 = {mass}\nlink2 = 0.5\nlink3 = 2.0\nplatform = 3.0\n"
            + (f"[inertia]\n{inertia}\n" if inertia else ""))
    with pytest.raises(InputError, match=message):
        robot_from_dict(tomllib.loads(text), "bad", "bad.toml")


def test_per_leg_values_with_section_derived_links_are_refused():
    data = tomllib.loads(PER_LEG_TOML)
    data["sections"] = {f"link{j}": {"shape": "rod", "diameter": 0.02} for j in (1, 2, 3)}
    data["material"] = {"E": 2.1e11, "nu": 0.3, "density": 7850.0, "yield": 2.35e8}
    with pytest.raises(InputError, match=r"\[masses\] link1 is given per leg, but the links' inertial data follow "
                                         r"their \[sections\]"):
        robot_from_dict(data, "sections", "sections.toml")
