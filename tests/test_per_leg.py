"""Per-leg geometry (spec §11, §13): every leg its own L1, L2, L3, R, r, phi and encoder offset.

The reference is written here from the spec in plain NumPy and shares no code with rrrt_runtime
(nor with conftest's twin): leg k's platform pose is the product of the modified D-H matrices of
spec §2, P = Rz(phi_k) A1 ⋯ A6 Rz(−phi_k), with the leg's own lengths, at the true actuated angle
(commanded + offset); the closed-form IK of spec §13 gives θ1 for the Jacobian's central
differences. Dynamics are checked against Pinocchio (tests/reference/pinocchio_3rrrt.py, which
takes per-leg geometry), the exports against MuJoCo, Pinocchio's URDF parser and the chain.
"""
import dataclasses
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime import Geometry, Inertial, InputError, Robot
from rrrt_runtime.analysis import accuracy
from rrrt_runtime.analysis.workspace import GRID_ANGLE
from rrrt_runtime.export import c as c_export
from rrrt_runtime.export.robot_file import design_robot_file
from rrrt_runtime.model.robot import robot_from_dict

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)

#: Spec §1: the legs' nominal angles.
PHI = np.radians([0.0, 120.0, 240.0])
#: The platform's constant orientation (spec §2's P).
PLATFORM = np.diag([-1.0, -1.0, 1.0])
#: Poses of the thesis's dynamics robot (m) that its perturbed copies still reach.
POSES = np.array([[0.2, 0.0, 1.0], [-0.1, 0.15, 0.9], [0.05, -0.2, 1.1], [0.0, 0.1, 0.95]])
SEEDS = (1, 2, 3)


# --- the reference: spec §2 and §13 in NumPy ----------------------------------------------------------

def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans_x(a):
    T = np.eye(4)
    T[0, 3] = a
    return T


def chain_frames(q, leg):
    """Leg k's frames 1..6 in the base frame, Rz(phi) A1 ⋯ Aj, at its true joint angles q (5), spec §2's
    table: A_j = Rot(x, alpha_{j-1}) Trans(a_{j-1}, 0, 0) Rot(z, theta_j), every d_j = 0."""
    L1, L2, L3, R, r, phi = leg
    rows = ((math.pi / 2, R, q[0]), (0.0, L1, q[1]), (-math.pi / 2, L2, q[2]), (0.0, L3, q[3]),
            (math.pi / 2, 0.0, q[4]), (math.pi / 2, r, 0.0))
    T, frames = _rot_z(phi), []
    for alpha, a, theta in rows:
        T = T @ _rot_x(alpha) @ _trans_x(a) @ _rot_z(theta)
        frames.append(T)
    return frames


def chain(q, leg):
    """Leg k's platform pose Rz(phi) A1 ⋯ A6 Rz(−phi) at its true joint angles q (5)."""
    return chain_frames(q, leg)[-1] @ _rot_z(-leg[5])


def spec_theta1(p, leg):
    """Leg k's true θ1 at p (3,) or (N, 3) (elbow +, cos θ3 ≥ 0), spec §13 and §3; NaN where it cannot
    reach."""
    L1, L2, L3, R, r, phi = leg
    p = np.asarray(p, dtype=float)
    x = math.cos(phi) * p[..., 0] + math.sin(phi) * p[..., 1] + r - R
    y = -math.sin(phi) * p[..., 0] + math.cos(phi) * p[..., 1]
    z = p[..., 2]
    with np.errstate(invalid="ignore"):
        b = L2 + np.sqrt(L3 ** 2 - y ** 2)  # NaN where |y| > L3
        c2 = (x ** 2 + z ** 2 - L1 ** 2 - b ** 2) / (2 * L1 * b)
        t2 = np.arccos(c2)  # NaN where |cos θ2| > 1
    return np.arctan2(z, x) - np.arctan2(b * np.sin(t2), L1 + b * np.cos(t2))


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def legs_of(geometry):
    """Each leg's (L1, L2, L3, R, r, phi), read from the geometry's fields."""
    return [tuple(getattr(geometry, name)[k] for name in ("L1", "L2", "L3", "R", "r", "phi")) for k in range(3)]


def random_robot(seed, masses=True):
    """Table 3-1's robot with every geometric parameter of every leg perturbed, and encoder offsets."""
    rng = np.random.default_rng(seed)

    def spread(nominal, width=0.08):
        return tuple(float(v) for v in nominal * (1 + rng.uniform(-width, width, 3)))

    geometry = Geometry(L1=spread(0.4), L2=spread(0.1), L3=spread(0.8), R=spread(0.4), r=spread(0.1),
                        phi=tuple(float(v) for v in PHI + rng.uniform(-0.1, 0.1, 3)),
                        theta1_offset=tuple(float(v) for v in rng.uniform(-0.3, 0.3, 3)))
    assert geometry.per_leg and len(set(geometry.L1)) == 3
    return Robot(f"per-leg-{seed}", geometry, Inertial((2.0, 0.5, 2.0), 3.0) if masses else None)


# --- kinematics ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_ik_angles_close_every_legs_own_chain_at_the_platform(seed):
    robot = random_robot(seed)
    g, scale = robot.geometry, robot.geometry.scale
    for p in POSES:
        sol = rrrt.inverse_kinematics(robot, p, negative_cos3=True)
        for k, (leg, values) in enumerate(zip(sol.legs, legs_of(g))):
            assert len(leg.branches) >= 2
            for branch in leg.branches:
                q = branch.q.copy()
                q[0] += g.theta1_offset[k]  # commanded -> true
                T = chain(q, values)
                np.testing.assert_allclose(T[:3, 3], p, rtol=0, atol=1e-12 * scale)
                np.testing.assert_allclose(T[:3, :3], PLATFORM, rtol=0, atol=1e-12)
            # the commanded angle is the true one less the offset, in (−π, π]
            elbow_plus = next(b for b in leg.branches if b.elbow == 1 and b.wrist == 1).q[0]
            assert -np.pi < elbow_plus <= np.pi
            assert abs(wrap(elbow_plus - (spec_theta1(p, values) - g.theta1_offset[k]))) < 1e-12


@pytest.mark.parametrize("seed", SEEDS)
def test_batch_ik_and_fk_round_trip_on_per_leg_robots(seed):
    robot = random_robot(seed)
    batch = rrrt.inverse_kinematics_batch(robot, POSES)
    assert batch.ok.all()
    for i, p in enumerate(POSES):
        theta1 = rrrt.inverse_kinematics(robot, p).actuated()
        np.testing.assert_allclose(batch.q[i, :, 0], theta1, rtol=0, atol=1e-13)
        fk = rrrt.forward_kinematics(robot, theta1, guess=p + [0.02, -0.01, 0.03])
        np.testing.assert_allclose(fk.p, p, rtol=0, atol=1e-11)
        modes = rrrt.forward_kinematics_all(robot, theta1)
        assert min(np.linalg.norm(m.p - p) for m in modes) < 1e-11
    # along a path, each sample started from the last
    theta1 = batch.q[:, :, 0]
    track = rrrt.forward_kinematics_trajectory(robot, theta1, POSES[0] + 0.01)
    np.testing.assert_allclose(track, POSES, rtol=0, atol=1e-10)


@pytest.mark.parametrize("seed", SEEDS)
def test_jacobian_is_the_derivative_of_the_spec_ik(seed):
    robot = random_robot(seed)
    legs, h = legs_of(robot.geometry), 1e-6
    for p in POSES:
        fd = np.empty((3, 3))
        for j in range(3):
            step = np.zeros(3)
            step[j] = h
            fd[:, j] = [(spec_theta1(p + step, leg) - spec_theta1(p - step, leg)) / (2 * h) for leg in legs]
        np.testing.assert_allclose(rrrt.jacobian(robot, p).J, fd, rtol=1e-7, atol=1e-7 * np.abs(fd).max())


def test_accuracy_sensitivity_starts_from_the_robots_own_legs():
    """∂p/∂ξ by the accuracy module at a per-leg robot against central differences of the FK of
    perturbed robots (L1 of leg 2, phi of leg 3, the offset of leg 1: one of each kind)."""
    robot, p = random_robot(1), POSES[1]
    sens = rrrt.sensitivity(robot, p)
    h = 1e-6
    for name, k in (("L1", 1), ("phi", 2), ("theta1_offset", 0)):
        def moved(s):
            values = list(getattr(robot.geometry, name))
            values[k] += s
            return rrrt.forward_kinematics(robot.with_geometry(**{name: tuple(values)}), sens.theta1, guess=p).p
        fd = (moved(h) - moved(-h)) / (2 * h)
        column = accuracy.PARAMETERS.index(f"{name}_{k + 1}")
        np.testing.assert_allclose(sens.S[:, column], fd, rtol=1e-6, atol=1e-8)


def test_the_offset_shifts_only_the_commanded_angle():
    robot = random_robot(2)
    plain = robot.with_geometry(theta1_offset=0.0)
    offset = np.array(robot.geometry.theta1_offset)
    for p in POSES:
        a, b = rrrt.inverse_kinematics(robot, p), rrrt.inverse_kinematics(plain, p)
        np.testing.assert_allclose(wrap(a.actuated() + offset - b.actuated()), 0, atol=1e-13)
        for la, lb in zip(a.legs, b.legs):
            for ba, bb in zip(la.branches, lb.branches):
                np.testing.assert_array_equal(ba.q[1:], bb.q[1:])  # the passive joints have no encoder
        np.testing.assert_allclose(rrrt.jacobian(robot, p).J, rrrt.jacobian(plain, p).J, rtol=1e-12)
    # the dynamics act on the true joints: the torques do not see the encoder; its q is commanded
    tr = rrrt.circle(samples=31)
    with_offset, without = rrrt.inverse_dynamics(robot, tr), rrrt.inverse_dynamics(plain, tr)
    np.testing.assert_array_equal(with_offset.tau, without.tau)
    np.testing.assert_allclose(wrap(with_offset.q[:, :, 0] + offset - without.q[:, :, 0]), 0, atol=1e-13)
    np.testing.assert_array_equal(with_offset.q[:, :, 1:], without.q[:, :, 1:])


# --- dynamics, workspace ------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", SEEDS)
def test_torques_of_per_leg_geometry_match_pinocchio(seed):
    pytest.importorskip("pinocchio")
    import pinocchio_3rrrt as pin_ref

    robot = random_robot(seed)
    g = robot.geometry
    prep = pin_ref.prepare({"L1": g.L1, "L2": g.L2, "L3": g.L3, "R": g.R, "r": g.r, "phi": g.phi,
                            "m": [2.0, 0.5, 2.0], "mp": 3.0})
    rng = np.random.default_rng(seed)
    for p in POSES:
        pd, pdd = rng.uniform(-0.5, 0.5, 3), rng.uniform(-2.0, 2.0, 3)
        ref = pin_ref.inverse_dynamics_prepared(prep, p, pd, pdd)
        out = rrrt.inverse_dynamics_at(robot, p, pd, pdd)
        np.testing.assert_allclose(out.tau, ref["tau"], rtol=1e-9, atol=1e-9 * np.abs(ref["tau"]).max())
        true_q = out.q.copy()
        true_q[:, 0] += g.theta1_offset
        np.testing.assert_allclose(wrap(true_q - ref["q"]), 0, atol=1e-12)
        # the platform's wrench on legs 2 and 3 at their Hooke centres: its moments balance the
        # platform about its centre through each leg's own arm r_k (spec §2), which τ does not see
        for k in (2, 3):
            f, n = ref["wrench"][k]
            scale = np.linalg.norm(f)
            np.testing.assert_allclose(out.wrench[k - 1, :3], f, rtol=0, atol=1e-9 * scale)
            np.testing.assert_allclose(out.wrench[k - 1, 3:], n, rtol=0, atol=1e-9 * (np.linalg.norm(n) + scale))


@pytest.mark.parametrize("robot", [random_robot(3, masses=False),
                                   # legs at 45°, 135°, 225° with a short L3: the strips |y_k| ≤ L3 leave a
                                   # square on its corner, wider along x and y than the hexagon that bounds
                                   # legs 120° apart
                                   Robot("square", Geometry(1.0, 1.0, 0.3, 0.5, 0.5,
                                                            phi=(math.pi / 4, 3 * math.pi / 4, 5 * math.pi / 4)))],
                         ids=["perturbed", "square"])
def test_workspace_grid_is_the_spec_ik_reach_on_legs_not_120_degrees_apart(robot):
    w = rrrt.workspace(robot, resolution=18)
    P = w.points()
    legs = legs_of(robot.geometry)
    # W+'s closure, as the grid counts it: the base plane's layer too (p3 ≥ 0)
    reach = np.all([np.isfinite(spec_theta1(P, leg)) for leg in legs], axis=0) & (P[:, 2] >= 0)
    assert reach.any()
    assert np.array_equal(w.inside.ravel(), reach)
    # the grid's box contains W+: no point of a face is inside, and every point the spec's IK reaches,
    # sampled at random, lies within the box (in the grid's axes, turned by GRID_ANGLE about z)
    inside = w.inside
    for face in (inside[0], inside[-1], inside[:, 0], inside[:, -1], inside[:, :, -1]):
        assert not face.any()
    rng = np.random.default_rng(4)
    reach = max(np.add(np.add(robot.geometry.L1, robot.geometry.L2), robot.geometry.L3))
    P = rng.uniform([-reach, -reach, 0.0], [reach, reach, reach], (200_000, 3))
    P = P[np.all([np.isfinite(spec_theta1(P, leg)) for leg in legs], axis=0)]
    assert len(P) > 100
    c, s = math.cos(GRID_ANGLE), math.sin(GRID_ANGLE)
    u, v = c * P[:, 0] + s * P[:, 1], -s * P[:, 0] + c * P[:, 1]
    assert np.abs(u).max() < w.u[-1] and np.abs(v).max() < w.v[-1] and P[:, 2].max() < w.z[-1]


# --- robot files, bad input, design parameters ----------------------------------------------------------

PER_LEG_FILE = """\
[geometry]
L1 = [0.4, 0.41, 0.39]
L2 = 0.1
L3 = [0.8, 0.82, 0.79]
R = [0.4, 0.4, 0.41]
r = [0.1, 0.11, 0.1]
phi = [0.01, 2.1, 4.18]
theta1_offset = [0.01, -0.02, 0.0]
[masses]
link1 = 2.0
link2 = 0.5
link3 = 2.0
platform = 3.0
"""


def test_a_per_leg_robot_file_reads_back_identically(tmp_path):
    robot = robot_from_dict(tomllib.loads(PER_LEG_FILE), "calibrated", "PER_LEG_FILE")
    g = robot.geometry
    assert g.L1 == (0.4, 0.41, 0.39) and g.L2 == (0.1,) * 3 and g.phi == (0.01, 2.1, 4.18)
    assert g.theta1_offset == (0.01, -0.02, 0.0)
    for source in (robot, random_robot(1)):
        text = design_robot_file(tomllib.loads(PER_LEG_FILE), source, "a calibrated robot")
        path = tmp_path / "calibrated.toml"
        path.write_text(text)
        assert rrrt.load_robot(path).geometry == source.geometry
    # identical legs are written as one number each, as before, and the defaults are left out
    table = tomllib.loads(design_robot_file({}, rrrt.preset("thesis-dynamics"), "preset"))["geometry"]
    assert table == {"L1": 0.4, "L2": 0.1, "L3": 0.8, "R": 0.4, "r": 0.1}


@pytest.mark.parametrize("line, fragment", [
    ("L1 = [0.4, 0.41]", "[geometry] L1 must be a list of 3 numbers, got [0.4, 0.41]"),
    ("L2 = [0.1, 0.1, 0.1, 0.1]", "[geometry] L2 must be a list of 3 numbers"),
    ("R = [0.4, -0.4, 0.4]", "R of leg 2 must be a finite length > 0"),
    ("r = [0.1, 0.0, 0.1]", "r of leg 2 must be a finite length > 0"),
    ("L3 = [0.8, nan, 0.8]", "[geometry] L3[1] must be finite"),
    ("L1 = inf", "[geometry] L1 must be finite"),
    ("phi = 0.0", "[geometry] phi must be a list of 3 numbers, got 0.0"),
    ("phi = [0.0, 2.1]", "[geometry] phi must be a list of 3 numbers"),
    ("phi = [0.0, 2.1, inf]", "[geometry] phi[2] must be finite"),
    ("theta1_offset = [0.0, 0.1]", "[geometry] theta1_offset must be a list of 3 numbers"),
    ("theta1_offset = [0.0, nan, 0.0]", "[geometry] theta1_offset[1] must be finite"),
    ("L1 = [0.4, \"a\", 0.4]", "[geometry] L1[1] must be a number"),
])
def test_bad_per_leg_geometry_is_refused_with_a_clear_message(line, fragment):
    key = line.split(" =")[0]
    lines = [row for row in PER_LEG_FILE.splitlines() if not row.startswith(f"{key} =")]
    text = "\n".join(lines[:1] + [line] + lines[1:]) + "\n"
    with pytest.raises(InputError) as info:
        robot_from_dict(tomllib.loads(text), "bad", "PER_LEG_FILE")
    assert str(info.value).startswith("PER_LEG_FILE: ") and fragment in str(info.value), str(info.value)


def test_geometry_refuses_malformed_per_leg_values():
    with pytest.raises(InputError, match="phi must be a list of 3 values"):
        Geometry(0.4, 0.1, 0.8, 0.4, 0.1, phi=0.0)
    with pytest.raises(InputError, match="theta1_offset must be one number or a list of 3"):
        Geometry(0.4, 0.1, 0.8, 0.4, 0.1, theta1_offset=(0.0, 0.1))
    with pytest.raises(InputError, match="L1 of leg 3 must be a finite length > 0"):
        Geometry((0.4, 0.4, -1.0), 0.1, 0.8, 0.4, 0.1)


def test_design_parameters_set_every_leg_or_one():
    robot = rrrt.preset("thesis-dynamics").with_geometry(L1=(0.4, 0.41, 0.39))
    space = rrrt.DesignSpace(robot, ("L1", "r_2", "L3_3"), (0.3, 0.05, 0.5), (0.5, 0.2, 1.0))
    moved = space.robot_at([0.45, 0.12, 0.9]).geometry
    assert moved.L1 == (0.45,) * 3 and moved.r == (0.1, 0.12, 0.1) and moved.L3 == (0.8, 0.8, 0.9)
    assert moved.phi == robot.geometry.phi
    assert {f"{name}_{k}" for name in ("L1", "L2", "L3", "R", "r") for k in (1, 2, 3)} <= set(rrrt.PARAMETERS)


# --- exports ------------------------------------------------------------------------------------------

def test_c_functions_take_commanded_angles_of_the_per_leg_robot():
    """The exported CasADi Functions (what export_c compiles), baked and argument, against the chain."""
    robot = random_robot(1)
    g = robot.geometry
    baked, argument = c_export.functions(robot), c_export.functions(robot, parameters="argument")
    for p in POSES:
        theta1, status = (np.asarray(v).ravel() for v in baked["rrrt_ik"](p))
        theta1_arg = np.asarray(argument["rrrt_ik"](p, g.vector(), g.theta1_offset)[0]).ravel()
        np.testing.assert_array_equal(theta1, theta1_arg)
        assert status.tolist() == [1, 1, 1]
        for k, leg in enumerate(legs_of(g)):
            assert abs(wrap(theta1[2 * k] + g.theta1_offset[k] - spec_theta1(p, leg))) < 1e-12
        commanded = theta1[::2]
        J = np.asarray(baked["rrrt_jacobian"](p, commanded)[0]).reshape(3, 3)
        np.testing.assert_allclose(J, rrrt.jacobian(robot, p).J, rtol=1e-12)
        fk = np.asarray(baked["rrrt_fk"](p + [0.01, -0.01, 0.02], commanded)[0]).ravel()
        np.testing.assert_allclose(fk, p, rtol=0, atol=1e-12)


def test_mjcf_of_a_per_leg_robot_is_assembled_at_home():
    mujoco = pytest.importorskip("mujoco")
    from rrrt_runtime.export.mjcf import mjcf

    robot = random_robot(2)
    p = POSES[1]
    model = mujoco.MjModel.from_xml_string(mjcf(robot, p))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    theta1 = rrrt.inverse_kinematics(robot, p).actuated()
    for k, leg in enumerate(legs_of(robot.geometry)):
        assert data.joint(f"leg{k + 1}_theta1").qpos[0] == pytest.approx(theta1[k], abs=1e-15)  # commanded
        assert np.allclose(data.site(f"leg{k + 1}_hooke").xpos, data.site(f"platform_leg{k + 1}").xpos, atol=1e-12)
        q = rrrt.inverse_kinematics(robot, p).legs[k].branches[0].q.copy()
        q[0] += robot.geometry.theta1_offset[k]
        frames = chain_frames(q, leg)
        for j in range(5):  # each body's frame is the chain's frame j, the Hooke centre frame 5's origin
            body = data.body(f"leg{k + 1}_link{j + 1}")
            np.testing.assert_allclose(body.xpos, frames[j][:3, 3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(body.xmat.reshape(3, 3), frames[j][:3, :3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(data.site(f"leg{k + 1}_hooke").xpos, frames[4][:3, 3], rtol=0, atol=1e-12)


def test_urdf_of_a_per_leg_robot_closes_at_the_ik_angles():
    pin = pytest.importorskip("pinocchio")
    from rrrt_runtime.export.urdf import urdf

    robot = random_robot(3)
    model = pin.buildModelFromXML(urdf(robot))
    data = model.createData()
    p = POSES[2]
    sol = rrrt.inverse_kinematics(robot, p)
    values = {f"leg{k + 1}_theta{j + 1}": leg.branches[0].q[j] for k, leg in enumerate(sol.legs) for j in range(5)}
    values.update({f"platform_{c}": x for c, x in zip("xyz", p)})
    config = pin.neutral(model)
    for name, value in values.items():
        joint = model.joints[model.getJointId(name)]
        config[joint.idx_q:joint.idx_q + joint.nq] = [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    pin.framesForwardKinematics(model, data, config)
    for k in range(3):
        leg_end = data.oMf[model.getFrameId(f"leg{k + 1}_hooke")]
        closure = data.oMf[model.getFrameId(f"platform_leg{k + 1}")]
        np.testing.assert_allclose(leg_end.translation, closure.translation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(leg_end.rotation, closure.rotation, rtol=0, atol=1e-12)


def test_regressor_of_per_leg_geometry_gives_the_inverse_dynamics():
    """τ = Y π + τ_F (the regressor, derived by virtual work apart from the Newton-Euler dynamics) on a
    robot with every geometric parameter per leg, a platform force and a tilted gravity."""
    robot = dataclasses.replace(random_robot(2), gravity=(0.5, -0.3, -9.7), platform_force=(3.0, -2.0, 5.0))
    tr = rrrt.circle(samples=21)
    tau = rrrt.inverse_dynamics(robot, tr).tau
    Y = rrrt.regressor(robot, tr.p, tr.pd, tr.pdd)
    rebuilt = np.einsum("nkj,j->nk", Y, rrrt.dynamic_parameters(robot)) + rrrt.force_torques(robot, tr.p)
    np.testing.assert_allclose(rebuilt, tau, rtol=0, atol=1e-11 * np.abs(tau).max())
