"""Tests of the closed-chain inverse dynamics (rrrt_runtime/dynamics.py, generated/dynamics.py) and the
energy metrics (rrrt_runtime/energy.py).

Three kinds of check (STYLE.md):
- against two independent references in tests/reference/: the principle of virtual work with exact
  AD derivatives of the closed-form IK (virtual_work.py) and Pinocchio's RNEA on a tree closed by
  loop-closure multipliers (pinocchio_3rrrt.py). Neither shares code with derive/ or generated/;
- physical properties: energy balance, statics (the base carries the whole weight), the
  120-degree symmetry of the legs on the thesis circle, zero torque at the passive joints;
- internal consistency of the recursion's outputs: frame-i and base-frame values are rotations of
  each other, and every body obeys Newton's and Euler's laws with the reported joint reactions.

Tolerances. Every quantity compared here is computed in double precision by two different chains of
arithmetic, so the expected difference is a few ulp times the condition of the problem. The states
are kept away from singularities (|sin theta2| >= 0.15, cos theta3 >= 0.3, direct-kinematics
sigma_min / sigma_max >= 0.05), which bounds that condition by ~1e2..1e3, i.e. errors below
~1e-13; those observed are <= 6e-15 relative. REL = 1e-9 therefore leaves a margin of >= 1e4 for a
model that is right, while the modelling errors it is meant to catch (a wrong sign, a missing term,
swapped inertia products, a dropped load) change the results at the 1e-3..1 level. Where a quantity is exact up to rounding by construction
(passive torques solved to zero, trapezoid identities), the tolerance is set from eps instead.
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from rrrt_runtime._generated import kinematics as gen_kinematics

from rrrt_runtime import Geometry, Inertial, Robot
from rrrt_runtime.model.dynamics import (
    DEFAULT_BRANCH,
    OUTPUTS,
    inverse_dynamics,
    inverse_dynamics_function,
    parameter_vector,
)
from rrrt_runtime.model.energy import energies
from rrrt_runtime.model.kinematics import inverse_kinematics_batch
from rrrt_runtime.model.trajectory import Trajectory, circle, pick_and_place

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import pinocchio_3rrrt as pin_ref  # noqa: E402
import virtual_work as vw_ref  # noqa: E402

EPS = np.finfo(float).eps
#: Agreement of two independent computations (see the module docstring).
REL = 1e-9
G = 9.81
TABLE_3_1 = dict(L1=0.4, L2=0.1, L3=0.8, R=0.4, r=0.1, m=(2.0, 0.5, 2.0), mp=3.0)
#: 301 samples over the thesis's 2 s (omega = pi, period 2 s): a third of the period is 100 steps.
OMEGA, CIRCLE_SAMPLES, THIRD = math.pi, 301, 100


# --- random robots, their reference parameters, and reachable states ------------------------------

def random_spd(rng, scale):
    """A random inertia tensor a rigid body can have, with principal moments in [0.2, 1] * scale:
    from second moments s in [0.1, 0.5] * scale, I = (s2 + s3, s1 + s3, s1 + s2) (so each moment is
    at most the sum of the other two), rotated and exactly symmetric (Q diag Q^T, symmetrised)."""
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = rng.uniform(0.1, 0.5, 3) * scale
    I = Q @ np.diag([s[1] + s[2], s[0] + s[2], s[0] + s[1]]) @ Q.T
    return (I + I.T) / 2


def random_case(rng, general=True, unequal_L3=None):
    """A random robot around Table 3-1 and the same robot as a reference params dict.

    general: random off-axis COMs and full inertia tensors (the same on every leg, as both the
    runtime and the references define them); otherwise the slender-rod defaults, which follow
    each leg's own L3. Masses, gravity (tilted up to 0.3 rad) and platform force are always random.
    """
    L1 = 0.4 * rng.uniform(0.85, 1.15)
    L2 = 0.1 * rng.uniform(0.8, 1.2)
    L3 = 0.8 * rng.uniform(0.85, 1.15)
    unequal = rng.random() < 0.5 if unequal_L3 is None else unequal_L3
    L3s = tuple(L3 * rng.uniform(0.92, 1.08, 3)) if unequal else (L3,) * 3
    R, r = 0.4 * rng.uniform(0.85, 1.15), 0.1 * rng.uniform(0.8, 1.2)
    m = tuple(np.array(TABLE_3_1["m"]) * rng.uniform(0.5, 1.5, 3))
    mp = TABLE_3_1["mp"] * rng.uniform(0.5, 1.5)
    tilt, azimuth = rng.uniform(0, 0.3), rng.uniform(0, 2 * np.pi)
    gravity = G * np.array([math.sin(tilt) * math.cos(azimuth), math.sin(tilt) * math.sin(azimuth),
                            -math.cos(tilt)])
    force = rng.normal(scale=10.0, size=3)
    params = {"L1": L1, "L2": L2, "L3": list(L3s), "R": R, "r": r, "m": list(m), "mp": mp,
              "gravity": gravity.tolist(), "F_ext": force.tolist()}
    com = inertia = (None, None, None)
    if general:
        lengths = (L1, L2, L3)
        com = tuple(tuple(np.array([Lj * rng.uniform(0.3, 0.7), 0, 0]) + rng.normal(scale=0.05 * Lj, size=3))
                    for Lj in lengths)
        inertia = tuple(random_spd(rng, mj * Lj**2 / 12) for mj, Lj in zip(m, lengths))
        params["com"] = [list(c) for c in com]
        params["inertia"] = [I.tolist() for I in inertia]
        inertia = tuple(tuple(map(tuple, I)) for I in inertia)
    robot = Robot("random", Geometry(L1, L2, L3s, R, r), Inertial(m, mp, com, inertia),
                  tuple(gravity), tuple(force))
    return robot, params


def reference_params(robot):
    """The references' params dict of a runtime Robot with default COMs and inertias (legs that differ
    in L3 at most: the virtual-work reference takes one L1, L2, R, r)."""
    g = robot.geometry
    assert len({*g.L1}) == len({*g.L2}) == len({*g.R}) == len({*g.r}) == 1 and g.phi == Geometry(1, 1, 1, 1, 1).phi
    return {"L1": g.L1[0], "L2": g.L2[0], "L3": list(g.L3), "R": g.R[0], "r": g.r[0],
            "m": list(robot.inertial.masses), "mp": robot.inertial.platform_mass,
            "gravity": list(robot.gravity), "F_ext": list(robot.platform_force)}


def reachable_states(robot, rng, n, np_model):
    """n states (p, pd, pdd) with p around the thesis circle, scaled to the robot's height, that the
    runtime's batch IK reports reachable and non-singular on every leg, kept away from singularities
    (|sin theta2| >= 0.15, cos theta3 >= 0.3, and sigma_min/sigma_max >= 0.05 of the direct
    kinematics' dF/dp, judged by the conftest NumPy twin). |pd| ~ 1 m/s, |pdd| ~ 5 m/s^2."""
    g = robot.geometry
    height = g.L1[0] + g.L2[0] + min(g.L3)
    found = []
    for _ in range(100):
        m = 8 * n
        w, rho = rng.uniform(0, 2 * np.pi, m), rng.uniform(0, 0.25, m)
        P = np.column_stack([rho * np.cos(w), rho * np.sin(w), rng.uniform(0.55, 0.9, m) * height])
        ik = inverse_kinematics_batch(robot, P)
        keep = ik.ok & ~ik.singular.any(axis=1)
        with np.errstate(invalid="ignore"):
            keep &= (np.abs(np.sin(ik.q[..., 1])) >= 0.15).all(axis=1)
            keep &= (np.cos(ik.q[..., 2]) >= 0.3).all(axis=1)
        P, q = P[keep], ik.q[keep]
        if len(P):
            sv = np.linalg.svd(np_model.robot_fk_jacobians(P, q[..., 0], g)[0], compute_uv=False)
            found.extend(P[sv[:, -1] >= 0.05 * sv[:, 0]])
        if len(found) >= n:
            break
    assert len(found) >= n, f"only {len(found)} of {n} well-conditioned reachable poses for {g}"
    P = np.array(found[:n])

    def directions(scale):
        d = rng.normal(size=(n, 3))
        return d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(0.5, 1.5, (n, 1)) * scale

    return P, directions(1.0), directions(5.0)


def as_trajectory(P, PD, PDD, name="states"):
    """Independent states as a Trajectory (the dynamics does not need them to be consistent)."""
    return Trajectory(name, np.arange(len(P), dtype=float), P, PD, PDD)


def runtime_state(robot, p, pd, pdd):
    """Every output of inverse_dynamics_function() at one state, as NumPy arrays."""
    out = inverse_dynamics_function()(p=p, pd=pd, pdd=pdd, params=parameter_vector(robot),
                                      branch=DEFAULT_BRANCH)
    return {name: np.asarray(value) for name, value in out.items()}


@pytest.fixture(scope="module")
def random_cases():
    """Six random robots: four general, two with the slender-rod defaults; unequal L3 on some."""
    rng = np.random.default_rng(20160302)
    cases = []
    for i in range(6):
        robot, params = random_case(rng, general=i < 4, unequal_L3=True if i in (1, 4) else None)
        cases.append((robot, params))
    return cases


@pytest.fixture(scope="module")
def random_cases_with_states(random_cases, np_model):
    rng = np.random.default_rng(20160303)
    return [(robot, params, reachable_states(robot, rng, 6, np_model)) for robot, params in random_cases]


@pytest.fixture(scope="module")
def thesis_circle(thesis_dynamics):
    tr = circle(samples=CIRCLE_SAMPLES)  # the defaults are the thesis's: omega = pi, 2 s
    return tr, inverse_dynamics(thesis_dynamics, tr)


def rel_err(a, b):
    """max |a - b| / max |b|."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / np.abs(b).max())


# --- 1. virtual work -------------------------------------------------------------------------------

def test_torques_match_virtual_work_on_random_robots(random_cases_with_states):
    worst = 0.0
    for robot, params, (P, PD, PDD) in random_cases_with_states:
        res = inverse_dynamics(robot, as_trajectory(P, PD, PDD))
        for i in range(len(P)):
            ref = vw_ref.inverse_dynamics(params, P[i], PD[i], PDD[i])
            err = rel_err(res.tau[i], ref["tau"])
            worst = max(worst, err)
            assert err <= REL, (robot, P[i], PD[i], PDD[i], res.tau[i], ref["tau"])
            # the drive rates of the power output are the IK's, as the reference's d(t1)/dt
            assert rel_err(res.qd[i, :, 0], ref["t1dot"]) <= REL
            np.testing.assert_array_equal(res.power[i], res.tau[i] * res.qd[i, :, 0])
    print(f"max relative torque error vs virtual work: {worst:.2e}")


def test_table_3_1_robot_matches_virtual_work_at_rest_and_moving(thesis_dynamics):
    """The preset itself (slender rods, plain gravity) against the reference; includes p at rest."""
    params = reference_params(thesis_dynamics)
    for p, pd, pdd in [((0.2, 0.0, 1.0), (0, 0, 0), (0, 0, 0)),
                       ((0.05, -0.1, 0.9), (0.6, -0.3, 0.7), (-3.0, 4.0, 2.0))]:
        out = runtime_state(thesis_dynamics, p, pd, pdd)
        ref = vw_ref.inverse_dynamics(params, p, pd, pdd)
        assert rel_err(out["tau"].ravel(), ref["tau"]) <= REL


def test_batch_path_equals_the_function(random_cases_with_states):
    """inverse_dynamics (compiled batch) and inverse_dynamics_function() give the same outputs."""
    robot, _, (P, PD, PDD) = random_cases_with_states[0]
    res = inverse_dynamics(robot, as_trajectory(P, PD, PDD))
    for i in (0, len(P) - 1):
        out = runtime_state(robot, P[i], PD[i], PDD[i])
        for name, _ in OUTPUTS:
            value = res.values[name][i]
            assert np.abs(value.reshape(out[name].shape) - out[name]).max() <= 1e-12 * max(
                np.abs(out[name]).max(), 1.0), name


# --- 2. Pinocchio ----------------------------------------------------------------------------------

def test_matches_pinocchio_torques_joint_motion_and_platform_wrenches(random_cases_with_states, np_model):
    worst = dict(tau=0.0, q=0.0, qd=0.0, qdd=0.0, force=0.0, moment=0.0)
    for robot, params, (P, PD, PDD) in random_cases_with_states:
        prep = pin_ref.prepare(params)
        arm = robot.geometry.r[0]
        for i in range(len(P)):
            out = runtime_state(robot, P[i], PD[i], PDD[i])
            ref = pin_ref.inverse_dynamics_prepared(prep, P[i], PD[i], PDD[i])
            errs = dict(
                tau=rel_err(out["tau"].ravel(), ref["tau"]),
                # both evaluate the closed-form IK: round-off of O(1) angles only
                q=float(np.abs(np_model.angle_diff(out["q"], ref["q"])).max()),
                qd=rel_err(out["qd"], ref["qd"]),
                qdd=rel_err(out["qdd"], ref["qdd"]),
                force=0.0, moment=0.0,
            )
            for k in (2, 3):
                f, n = ref["wrench"][k]
                w = out["wrench"][k - 1]
                size = np.linalg.norm(f)
                errs["force"] = max(errs["force"], np.linalg.norm(w[:3] - f) / size)
                # a moment about a point is as accurate as |f| times the lever arms involved (r)
                errs["moment"] = max(errs["moment"],
                                     np.linalg.norm(w[3:] - n) / (np.linalg.norm(n) + arm * size))
            for key, err in errs.items():
                worst[key] = max(worst[key], err)
                tol = 1e-12 if key == "q" else REL
                assert err <= tol, (key, err, robot, P[i], PD[i], PDD[i])
    print("max errors vs Pinocchio:", {k: f"{v:.1e}" for k, v in worst.items()})


# --- 3. energy balance -----------------------------------------------------------------------------

def energy_balance_error(power, ref):
    """|sum_k P_k + P_ext - dKE/dt - dPE/dt| relative to the size of the terms."""
    lhs = np.sum(power) + ref["P_ext"]
    scale = np.abs(power).sum() + abs(ref["P_ext"]) + abs(ref["dKE"]) + abs(ref["dPE"])
    return abs(lhs - ref["dKE"] - ref["dPE"]) / scale


def test_energy_balance_at_random_states_with_platform_force(random_cases_with_states):
    worst = 0.0
    for robot, params, (P, PD, PDD) in random_cases_with_states:
        assert np.any(robot.platform_force)
        res = inverse_dynamics(robot, as_trajectory(P, PD, PDD))
        for i in range(len(P)):
            ref = vw_ref.inverse_dynamics(params, P[i], PD[i], PDD[i])
            err = energy_balance_error(res.power[i], ref)
            worst = max(worst, err)
            assert err <= REL, (robot, P[i], PD[i], PDD[i])
    print(f"max relative energy-balance error, random states: {worst:.2e}")


def test_energy_balance_along_the_thesis_circle(thesis_dynamics, thesis_circle):
    tr, res = thesis_circle
    params = reference_params(thesis_dynamics)
    errs = []
    for i in range(0, len(tr.t), 10):
        ref = vw_ref.inverse_dynamics(params, tr.p[i], tr.pd[i], tr.pdd[i])
        assert ref["P_ext"] == 0.0
        errs.append(energy_balance_error(res.power[i], ref))
    assert max(errs) <= REL, max(errs)
    print(f"max relative energy-balance error, circle: {max(errs):.2e}")


# --- 4. statics ------------------------------------------------------------------------------------

STATIC_POSES = [(0.0, 0.0, 1.0), (0.2, 0.0, 1.0), (-0.1, 0.17, 0.95), (0.05, -0.2, 0.8), (0.15, 0.1, 1.1)]


def test_base_joints_carry_the_whole_weight_at_rest(thesis_dynamics):
    m, mp = thesis_dynamics.inertial.masses, thesis_dynamics.inertial.platform_mass
    weight = (3 * sum(m) + mp) * G
    P = np.array(STATIC_POSES)
    zero = np.zeros_like(P)
    res = inverse_dynamics(thesis_dynamics, as_trajectory(P, zero, zero, "rest"))
    base = res.f_base[:, :, 0, :]  # (pose, leg, xyz): force of the base on link 1 of each leg
    total = base.sum(axis=1)
    # the sum's rounding error is at most a few ulp of the largest base reaction
    tol = 1e-12 * np.abs(base).sum(axis=1).max()
    assert np.abs(total[:, 2] - weight).max() <= tol, (total, weight)
    assert np.abs(total[:, :2]).max() <= tol, total
    # and not trivially: each leg carries a share, not the whole
    assert (base[:, :, 2] > 0).all() and (base[:, :, 2] < weight).all()


def test_base_reactions_balance_tilted_gravity_and_platform_force(random_cases, np_model):
    """At rest the base's forces on the three links 1 balance M g + F_ext, whatever the direction."""
    rng = np.random.default_rng(5)
    for robot, _ in random_cases:
        P, _, _ = reachable_states(robot, rng, 4, np_model)
        zero = np.zeros_like(P)
        res = inverse_dynamics(robot, as_trajectory(P, zero, zero, "rest"))
        total_mass = 3 * sum(robot.inertial.masses) + robot.inertial.platform_mass
        expected = -(total_mass * np.array(robot.gravity) + np.array(robot.platform_force))
        base = res.f_base[:, :, 0, :]
        tol = 1e-12 * np.abs(base).sum(axis=(1, 2)).max()
        assert np.abs(base.sum(axis=1) - expected).max() <= tol


# --- 5. symmetry of the legs on the thesis circle ------------------------------------------------

def test_leg_torques_on_the_circle_are_copies_shifted_by_a_third_of_the_period(thesis_circle):
    """Leg k is leg 1 turned by 120(k-1) degrees, and the platform takes T/3 to turn 120 degrees
    counter-clockwise, so leg 2 lags leg 1 by T/3: tau_2(t) = tau_1(t - T/3), tau_3(t) = tau_1(t - 2T/3)."""
    tr, res = thesis_circle
    period = 2 * math.pi / OMEGA
    assert tr.t[THIRD] == pytest.approx(period / 3) and tr.t[-1] == pytest.approx(period)
    for name in ("tau", "power"):
        v = res.values[name][:-1]  # one period; sample 300 repeats sample 0
        scale = np.abs(v).max()
        lag = [np.roll(v[:, 0], k * THIRD) for k in range(3)]  # lag[k][i] = v_1 at t_i - k T/3
        lead = [np.roll(v[:, 0], -k * THIRD) for k in range(3)]
        for k in (1, 2):
            assert np.abs(v[:, k] - lag[k]).max() <= REL * scale, name
            # the other direction is wrong by far more than any tolerance: the test fixes the sign
            assert np.abs(v[:, k] - lead[k]).max() > 0.1 * scale, name
        # the curves are closed: the last sample equals the first
        assert np.abs(res.values[name][-1] - res.values[name][0]).max() <= REL * scale


# --- 6. passive joints -----------------------------------------------------------------------------

@pytest.mark.parametrize("make", [lambda: circle(samples=CIRCLE_SAMPLES),
                                  lambda: pick_and_place(samples=201),
                                  lambda: pick_and_place(law="quintic", direction_deg=40.0, samples=201)],
                         ids=["circle", "pick_and_place", "pick_and_place-quintic-40deg"])
def test_passive_joints_carry_no_torque(thesis_dynamics, make):
    tr = make()
    res = inverse_dynamics(thesis_dynamics, tr)
    scale = np.abs(res.tau).max()
    assert scale > 1.0  # the drives do work
    # tau_joint[:, :, 1:] is set to zero by a linear solve; what remains is round-off of the joint
    # moments, which are of the size of the actuator torques
    assert np.abs(res.tau_joint[:, :, 1:]).max() <= 1e-10 * scale
    # The drive torque is the base's moment on link 1 about the actuated axis, which by the D-H table
    # (alpha_0 = 90 deg) is Rz(phi_k) (0, -1, 0) = (sin phi_k, -cos phi_k, 0) in the base frame.
    axes = np.array([[math.sin(phi), -math.cos(phi), 0.0] for phi in (0, 2 * math.pi / 3, 4 * math.pi / 3)])
    about_axis = np.einsum("nkc,kc->nk", res.n_base[:, :, 0], axes)
    assert np.abs(about_axis - res.tau).max() <= 1e-12 * scale


# --- 7. internal consistency of the recursion ------------------------------------------------------

@pytest.fixture(scope="module")
def recursion_states(random_cases_with_states):
    """For the four general robots: per state, the outputs and each leg's D-H frames (rotations and
    origins, from generated/kinematics leg_frames at the runtime's joint angles)."""
    frames_fn = gen_kinematics.leg_frames()
    cases = []
    for robot, params, (P, PD, PDD) in random_cases_with_states[:4]:
        res = inverse_dynamics(robot, as_trajectory(P, PD, PDD))
        states = []
        for i in range(len(P)):
            v = {name: res.values[name][i] for name, _ in OUTPUTS}
            frames = []
            for k in range(3):
                T = [np.asarray(Tj) for Tj in frames_fn(v["q"][k], robot.geometry.leg(k))]
                frames.append(([Tj[:3, :3] for Tj in T], [Tj[:3, 3] for Tj in T]))
            # force scale, and moment scale (moments about different points differ by arm x force)
            f_scale = np.abs(v["f_base"]).max()
            n_scale = np.abs(v["n_base"]).max() + robot.geometry.scale * f_scale
            states.append((P[i], PD[i], PDD[i], v, frames, f_scale, n_scale))
        cases.append((robot, params, states))
    return cases


def test_base_frame_reactions_are_the_frame_i_values_rotated(recursion_states):
    for robot, _, states in recursion_states:
        for p, pd, pdd, v, frames, f_scale, n_scale in states:
            for k, (Rm, _) in enumerate(frames):
                for j in range(5):  # joint j + 1, frame j + 1
                    assert np.abs(Rm[j] @ v["f"][k, j] - v["f_base"][k, j]).max() <= REL * f_scale
                    assert np.abs(Rm[j] @ v["n"][k, j] - v["n_base"][k, j]).max() <= REL * n_scale
                    # the joint torque is the moment about the joint's own axis, z of frame j + 1
                    assert abs(v["n"][k, j, 2] - v["tau_joint"][k, j]) <= REL * n_scale
                for j in range(3):  # link j + 1, frame j + 1
                    assert np.abs(Rm[j] @ v["F_inertial"][k, j] - v["F_inertial_base"][k, j]).max() <= REL * f_scale
                    assert np.abs(Rm[j] @ v["N_inertial"][k, j] - v["N_inertial_base"][k, j]).max() <= REL * n_scale


def test_every_link_obeys_newton_with_the_reported_reactions(recursion_states):
    """f_{j}_base - f_{j+1}_base + m_j g = F_inertial_base_j = m_j a_cj for links j = 1, 2, 3, where
    f_j is the force on link j from link j - 1 at joint j; for link 3, f_4 is the force from link 3
    onto the Hooke cross."""
    for robot, _, states in recursion_states:
        m, g = np.array(robot.inertial.masses), np.array(robot.gravity)
        for p, pd, pdd, v, frames, f_scale, n_scale in states:
            for k in range(3):
                fb = v["f_base"][k]
                for j in range(3):
                    lhs = fb[j] - fb[j + 1] + m[j] * g
                    F = v["F_inertial_base"][k, j]
                    assert np.abs(lhs - F).max() <= REL * f_scale, (
                        f"leg {k + 1} link {j + 1}: f_j - f_j+1 + m g = {lhs}, F_inertial_base = {F}, "
                        f"F_inertial_base + m g = {F + m[j] * g}")


def test_every_link_obeys_euler_with_the_reported_reactions(recursion_states):
    """About link j's centre of mass c_j: n_j + (o_j - c_j) x f_j - n_{j+1} - (o_{j+1} - c_j) x f_{j+1}
    = N_inertial_base_j (gravity acts at c_j and has no moment about it)."""
    for robot, _, states in recursion_states:
        com = [np.array(c) for c in robot.inertial.com]
        for p, pd, pdd, v, frames, f_scale, n_scale in states:
            for k, (Rm, o) in enumerate(frames):
                fb, nb = v["f_base"][k], v["n_base"][k]
                for j in range(3):
                    c = o[j] + Rm[j] @ com[j]
                    moment = nb[j] + np.cross(o[j] - c, fb[j]) - nb[j + 1] - np.cross(o[j + 1] - c, fb[j + 1])
                    assert np.abs(moment - v["N_inertial_base"][k, j]).max() <= REL * n_scale, (k, j)


def test_inertial_forces_and_moments_match_the_reference_body_motion(recursion_states):
    """F_inertial_base = m a_c and N_inertial_base = I alpha + omega x I omega (base frame, I about the
    COM), with a_c, omega, alpha the exact AD derivatives of the virtual-work reference's body
    kinematics: an independent check of the recursion's forward pass."""
    import casadi as ca

    for robot, params, states in recursion_states:
        kin = vw_ref._functions(params)[1]  # (p, pd) -> COM positions x, velocities v, omega (3x10)
        p, pd, pdd = ca.SX.sym("p", 3), ca.SX.sym("pd", 3), ca.SX.sym("pdd", 3)
        _, vel, omega = kin(p, pd)
        accel = [ca.jacobian(ca.vec(y), p) @ pd + ca.jacobian(ca.vec(y), pd) @ pdd for y in (vel, omega)]
        motion = ca.Function("body_motion", [p, pd, pdd], [ca.vec(omega), *accel])
        m = robot.inertial.masses
        for p_i, pd_i, pdd_i, v, frames, f_scale, n_scale in states:
            w, a, alpha = (np.asarray(x).reshape(10, 3) for x in motion(p_i, pd_i, pdd_i))
            for k, (Rm, _) in enumerate(frames):
                for j in range(3):
                    b = 3 * k + j
                    I = Rm[j] @ np.array(robot.inertial.inertia[j]) @ Rm[j].T
                    N = I @ alpha[b] + np.cross(w[b], I @ w[b])
                    assert np.abs(v["N_inertial_base"][k, j] - N).max() <= REL * n_scale, (k, j)
            for k in range(3):
                for j in range(3):
                    b = 3 * k + j
                    F = v["F_inertial_base"][k, j]
                    assert np.abs(F - m[j] * a[b]).max() <= REL * f_scale, (
                        f"leg {k + 1} link {j + 1}: F_inertial_base = {F}, m a_c = {m[j] * a[b]}, "
                        f"m (a_c - g) = {m[j] * (a[b] - np.array(robot.gravity))}")


def test_massless_bodies_and_the_platform_balance(recursion_states):
    """The Hooke cross (body 4) and body 5 are massless: they pass the platform's wrench through, and
    the wrench has no moment about the Hooke axes z4 and z5; the platform obeys Newton's law with the
    legs' reactions and does not rotate (no net moment about its centre)."""
    for robot, _, states in recursion_states:
        mp, g, F_ext = robot.inertial.platform_mass, np.array(robot.gravity), np.array(robot.platform_force)
        for p, pd, pdd, v, frames, f_scale, n_scale in states:
            force, moment = mp * g + F_ext, np.zeros(3)
            for k, (Rm, o) in enumerate(frames):
                fb, nb, w = v["f_base"][k], v["n_base"][k], v["wrench"][k]
                phi = 2 * math.pi * k / 3
                hooke = p + robot.geometry.r[k] * np.array([math.cos(phi), math.sin(phi), 0.0])
                # frames 4 and 5 share their origin, the Hooke centre p + Rz(phi_k)(r, 0, 0)
                assert np.abs(o[3] - hooke).max() <= 1e-12 * robot.geometry.scale
                assert np.abs(o[4] - hooke).max() <= 1e-12 * robot.geometry.scale
                assert np.abs(fb[3] - fb[4]).max() <= REL * f_scale
                assert np.abs(nb[3] - nb[4]).max() <= REL * n_scale
                # body 5 receives f_5 from the cross and the wrench from the platform
                assert np.abs(fb[4] + w[:3]).max() <= REL * f_scale
                assert np.abs(nb[4] + w[3:]).max() <= REL * n_scale
                assert abs(w[3:] @ Rm[3][:, 2]) <= REL * n_scale
                assert abs(w[3:] @ Rm[4][:, 2]) <= REL * n_scale
                force = force - w[:3]
                moment = moment + np.cross(hooke - p, -w[:3]) - w[3:]
            assert np.abs(force - mp * pdd).max() <= REL * f_scale
            assert np.abs(moment).max() <= REL * n_scale


def test_inertial_force_of_a_link_at_rest_is_zero(thesis_dynamics):
    """At rest no link accelerates, so its inertial force m a_c is zero (gravity is carried by the
    joint reactions, not by the inertial force). A minimal reproducer for the Newton tests above."""
    zero = np.zeros(3)
    out = runtime_state(thesis_dynamics, np.array([0.1, 0.05, 1.0]), zero, zero)
    assert np.abs(out["N_inertial_base"]).max() <= 1e-12
    assert np.abs(out["F_inertial_base"]).max() <= 1e-12, out["F_inertial_base"]


# --- 8. energy metrics -----------------------------------------------------------------------------

def test_energies_over_the_closed_circle(thesis_circle):
    tr, res = thesis_circle
    e = res.energies()
    assert e == energies(tr.t, res.tau, res.power)
    n = len(tr.t)
    # over one period sum_k P_k = d(KE + PE)/dt integrates to zero; the trapezoid rule is exact up to
    # an exponentially small error for a smooth periodic integrand, so only round-off remains
    assert e["absolute"] > 10.0
    assert abs(e["net"]) < REL * e["absolute"]
    # max(P, 0) = (|P| + P) / 2 sample by sample: the identity holds for the weighted sums up to the
    # rounding of sums of n terms (<= n eps of the sum of magnitudes)
    assert abs(e["positive"] - (e["absolute"] + e["net"]) / 2) <= 4 * n * EPS * e["absolute"]
    # max(sum_k P_k, 0) <= sum_k max(P_k, 0) at every sample
    assert 0.0 <= e["bus"] <= e["positive"]
    # the trapezoid sums themselves, recomputed with NumPy
    trap = lambda y: float(np.sum((y[1:] + y[:-1]) / 2 * np.diff(tr.t)))  # noqa: E731
    P = res.power
    for name, y in [("positive", np.maximum(P, 0).sum(1)), ("net", P.sum(1)), ("absolute", np.abs(P).sum(1)),
                    ("bus", np.maximum(P.sum(1), 0)), ("quadratic", (res.tau**2).sum(1))]:
        assert e[name] == pytest.approx(trap(y), rel=4 * n * EPS, abs=4 * n * EPS * e["absolute"]), name
