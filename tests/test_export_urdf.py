"""Tests of the URDF export (rrrt_runtime/export/urdf.py, `rrrt export --format urdf`) with Pinocchio's
URDF parser: its forward kinematics at the IK joint angles against rrrt's generated leg_frames."""
import dataclasses

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from conftest import per_leg_robot  # noqa: E402
from rrrt_runtime import cli, preset  # noqa: E402
from rrrt_runtime.analysis.structure import leg_frames  # noqa: E402
from rrrt_runtime.core.errors import InputError  # noqa: E402
from rrrt_runtime.export import FORMATS, export  # noqa: E402
from rrrt_runtime.export.mjcf import home_configuration  # noqa: E402
from rrrt_runtime.export.urdf import urdf  # noqa: E402
from rrrt_runtime.model.dynamics import PARAMETER_NAMES, parameter_vector  # noqa: E402
from rrrt_runtime.model.robot import Friction  # noqa: E402

PER_LEG = per_leg_robot()

#: (robot, poses in its unit) away from singularities.
CASES = (("thesis-dynamics", ([0.2, 0.0, 1.0], [-0.1, 0.15, 0.9], [0.05, -0.2, 1.1])),
         ("thesis-kinematics", ([0.06, 0.06, 0.3], [-0.06, 0.08, 0.35])))


def _configuration(model, q, p):
    """Pinocchio's q for the joint angles q (3x5) and the platform position p (continuous joints: cos, sin)."""
    values = {f"leg{k + 1}_theta{j + 1}": q[k, j] for k in range(3) for j in range(5)}
    values.update({f"platform_{c}": x for c, x in zip("xyz", p)})
    config = pin.neutral(model)
    for name, value in values.items():
        joint = model.joints[model.getJointId(name)]
        config[joint.idx_q:joint.idx_q + joint.nq] = [np.cos(value), np.sin(value)] if joint.nq == 2 else [value]
    return config


@pytest.mark.parametrize("name, poses", CASES)
def test_pinocchio_forward_kinematics_matches_the_model(name, poses):
    robot = preset(name)
    model = pin.buildModelFromXML(urdf(robot))
    data = model.createData()
    assert model.nv == 18
    for pose in poses:
        q, p = home_configuration(robot, pose)
        pin.framesForwardKinematics(model, data, _configuration(model, q, p))
        tol = 1e-12 * robot.geometry.scale
        assert np.allclose(data.oMf[model.getFrameId("platform")].translation, p, rtol=0, atol=tol)
        for k in range(3):
            frames = leg_frames(robot, q[k], k)
            for j, link in enumerate([f"leg{k + 1}_link{i}" for i in range(1, 6)] + [f"leg{k + 1}_hooke"]):
                pose_j = data.oMf[model.getFrameId(link)]
                T = frames[min(j, 4)]  # the Hooke centre is frame 5's origin
                assert np.allclose(pose_j.translation, T[:3, 3], rtol=0, atol=tol), (pose, link)
                assert np.allclose(pose_j.rotation, T[:3, :3], rtol=0, atol=1e-12), (pose, link)
            closure = data.oMf[model.getFrameId(f"platform_leg{k + 1}")]
            assert np.allclose(closure.translation, frames[4][:3, 3], rtol=0, atol=tol)
            assert np.allclose(closure.rotation, frames[4][:3, :3], rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", [preset("thesis-dynamics"), PER_LEG], ids=["thesis-dynamics", "per-leg"])
def test_inertials_are_the_models(robot):
    """Pinocchio's own barycentric parameters of each link (toDynamicParameters: m, m c, inertia
    about the body origin) read from the URDF are the dynamics' params, leg by leg."""
    model = pin.buildModelFromXML(urdf(robot))
    values = dict(zip(PARAMETER_NAMES, parameter_vector(robot)))
    order = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")  # Pinocchio's
    for k in (1, 2, 3):
        for j in (1, 2, 3):
            inertia = model.inertias[model.getJointId(f"leg{k}_theta{j}")]
            expected = [values[f"leg{k}_{name}{j}"] for name in order]
            assert np.allclose(inertia.toDynamicParameters(), expected, rtol=1e-14, atol=1e-16), (k, j)
    assert model.inertias[model.getJointId("platform_z")].mass == values["m_platform"]


def test_friction_is_urdfs_joint_dynamics():
    """Pinocchio reads <dynamics> into model.friction and model.damping, per velocity index; the
    frictionless robot has neither."""
    robot = preset("thesis-dynamics-servo")
    f = robot.friction
    model = pin.buildModelFromXML(urdf(robot))
    for k in (1, 2, 3):
        for j in range(1, 6):
            joint = model.joints[model.getJointId(f"leg{k}_theta{j}")]
            coulomb, viscous = ((f.actuated_coulomb, f.actuated_viscous) if j == 1
                                else (f.passive_coulomb, f.passive_viscous))
            assert model.friction[joint.idx_v] == coulomb and model.damping[joint.idx_v] == viscous
    assert max(f.actuated_coulomb, f.passive_coulomb, f.passive_viscous) > 0  # the check above sees something
    frictionless = pin.buildModelFromXML(urdf(preset("thesis-dynamics")))
    assert not frictionless.friction.any() and not frictionless.damping.any()


def test_load_dependent_friction_is_refused():
    robot = dataclasses.replace(preset("thesis-dynamics"), friction=Friction(mu=0.1, pin_radius=0.01))
    with pytest.raises(InputError, match="load-dependent friction .* and URDF cannot"):
        urdf(robot)


def test_kinematics_only_robot_has_no_masses():
    model = pin.buildModelFromXML(urdf(preset("thesis-kinematics")))
    assert all(inertia.mass == 0 for inertia in model.inertias)


def test_existing_output_needs_force_and_cli(tmp_path, capsys):
    path = tmp_path / "robot.urdf"
    assert "urdf" in FORMATS
    assert cli.main(["export", "--format", "urdf", "--output", str(path)]) == 0
    assert pin.buildModelFromUrdf(str(path)).nq == 33  # 15 continuous joints (cos, sin) + 3 prismatic
    with pytest.raises(InputError, match="not overwriting"):
        export(preset("thesis-dynamics"), path, "urdf")
    assert cli.main(["export", "--format", "urdf", "--output", str(path), "--force"]) == 0
    assert str(path) in capsys.readouterr().out
