"""Tests of the MJCF export (rrrt_runtime/export/mjcf.py, `rrrt export --format mjcf`) with MuJoCo.

The exported file is loaded by MuJoCo and compared with the project's model: the frames and the
closure at the keyframe, the inverse dynamics along the thesis circle (MuJoCo's tree dynamics
plus the weld Jacobian against rrrt's τ) and a forward simulation driven by rrrt's torques.
"""
from dataclasses import replace

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from conftest import per_leg_robot  # noqa: E402
from rrrt_runtime import cli, preset  # noqa: E402
from rrrt_runtime.analysis.structure import leg_frames  # noqa: E402
from rrrt_runtime.core.errors import InputError, UnreachableError  # noqa: E402
from rrrt_runtime.export import FORMATS, export  # noqa: E402
from rrrt_runtime.export.mjcf import (  # noqa: E402
    STANDIN_INERTIA,
    STANDIN_MASS,
    TIMESTEP,
    WELD_TIMECONST,
    default_pose,
    home_configuration,
    mjcf,
)
from rrrt_runtime.model.dynamics import (  # noqa: E402
    DEFAULT_BRANCH,
    PARAMETER_NAMES,
    inverse_dynamics,
    inverse_dynamics_function,
    parameter_vector,
)
from rrrt_runtime.model.robot import Inertial  # noqa: E402
from rrrt_runtime.model.trajectory import circle  # noqa: E402

ROBOT = preset("thesis-dynamics")
PER_LEG = per_leg_robot()
#: τ relative to the largest |τ| of the sample.
TAU_RTOL = 1e-9
#: Poses for the keyframe: the default and two others inside the workspace.
POSES = (None, [-0.1, 0.15, 0.9], [0.05, -0.2, 1.1])


def _model(pose=None, robot=ROBOT):
    return mujoco.MjModel.from_xml_string(mjcf(robot, pose))


def _equality_rows(model, data):
    rows = data.efc_type[:data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    return np.asarray(data.efc_J[:data.nefc * model.nv]).reshape(data.nefc, model.nv)[rows], \
        data.efc_pos[:data.nefc][rows]


def _dense(model):
    model.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    return model


@pytest.mark.parametrize("pose", POSES)
def test_home_keyframe_is_assembled_at_the_pose(pose):
    model = _dense(_model(pose))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    q, p = home_configuration(ROBOT, pose)
    J, residual = _equality_rows(model, data)
    assert len(residual) == 18 and np.abs(residual).max() < 1e-9
    assert np.linalg.matrix_rank(J) == 15  # one redundant rotation row per weld (the slides forbid it)
    assert np.allclose(data.body("platform").xpos, p, rtol=0, atol=1e-12)
    for k in range(3):
        frames = leg_frames(ROBOT, q[k], k)
        for j in range(5):  # each body's frame is the model's D-H frame j
            body = data.body(f"leg{k + 1}_link{j + 1}")
            assert np.allclose(body.xpos, frames[j][:3, 3], rtol=0, atol=1e-12)
            assert np.allclose(body.xmat.reshape(3, 3), frames[j][:3, :3], rtol=0, atol=1e-12)
        assert np.allclose(data.site(f"leg{k + 1}_hooke").xpos, data.site(f"platform_leg{k + 1}").xpos,
                           rtol=0, atol=1e-12)


def test_default_pose_is_the_circle_start():
    assert np.array_equal(home_configuration(ROBOT)[1], circle().p[0])
    assert np.array_equal(default_pose(), [0.2, 0.0, 1.0])


def _joint_state(res, i, key):
    legs = getattr(res, key)[i].ravel()
    platform = {"q": res.trajectory.p, "qd": res.trajectory.pd, "qdd": res.trajectory.pdd}[key][i]
    return np.concatenate([legs, platform])


def _mujoco_tau(model, data, res, i):
    """τ from MuJoCo: tree inverse dynamics = Bᵀ τ + J_eqᵀ λ with the passive joints' torques zero."""
    data.qpos[:], data.qvel[:], data.qacc[:] = (_joint_state(res, i, key) for key in ("q", "qd", "qdd"))
    mujoco.mj_forward(model, data)
    J, residual = _equality_rows(model, data)
    assert np.abs(residual).max() < 1e-9  # the project's joint motion is assembled
    flags = model.opt.disableflags
    model.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT  # the tree's forces alone
    data.qacc[:] = _joint_state(res, i, "qdd")
    mujoco.mj_inverse(model, data)
    model.opt.disableflags = flags
    B = np.zeros((3, model.nv))
    B[range(3), [model.joint(f"leg{k}_theta1").dofadr[0] for k in (1, 2, 3)]] = 1
    A = np.hstack([B.T, J.T])  # J has rank 15 of 18 (the welds' redundant rotation rows): least squares
    x, *_ = np.linalg.lstsq(A, data.qfrc_inverse, rcond=None)
    assert np.abs(A @ x - data.qfrc_inverse).max() < 1e-9 * np.abs(data.qfrc_inverse).max()
    assert np.linalg.matrix_rank(A) == model.nv  # τ is unique although λ is not
    return x[:3]


@pytest.mark.parametrize("robot", [ROBOT, PER_LEG], ids=["thesis-dynamics", "per-leg"])
def test_mujoco_inverse_dynamics_gives_the_projects_tau_on_the_circle(robot):
    res = inverse_dynamics(robot, circle(samples=9))
    model = _dense(_model(robot=robot))
    data = mujoco.MjData(model)
    for i in range(len(res.tau) - 1):  # the last sample repeats the first
        tau = _mujoco_tau(model, data, res, i)
        assert np.abs(tau - res.tau[i]).max() < TAU_RTOL * np.abs(res.tau[i]).max(), (i, tau, res.tau[i])


def test_standins_change_the_projects_tau_by_less_than_1e_9():
    """The stand-ins added to the project's own model. On the assembled robot the Hooke centres
    translate with the platform (the stand-in masses of bodies 4 and 5 add to its mass), the cross
    turns with link 2 (its isotropic inertia adds to link 2's) and the fork does not turn (its
    inertia does no work); STANDIN_INERTIA is added to every link's principal moments."""
    names = list(PARAMETER_NAMES)
    params = parameter_vector(ROBOT)
    standin = params.copy()
    standin[names.index("m_platform")] += 3 * 2 * STANDIN_MASS
    for k in (1, 2, 3):
        for j in (1, 2, 3):
            for axis in ("xx", "yy", "zz"):
                standin[names.index(f"leg{k}_I{axis}{j}")] += STANDIN_INERTIA * (2 if j == 2 else 1)
    traj = circle(samples=21)
    f = inverse_dynamics_function()
    for i in range(len(traj.t)):
        tau, tau_standin = (np.asarray(f(traj.p[i], traj.pd[i], traj.pdd[i], v, DEFAULT_BRANCH)[0]).ravel()
                            for v in (params, standin))
        assert 0 < np.abs(tau_standin - tau).max() < 1e-9 * np.abs(tau).max()


def _simulate(model, duration=0.5):
    """Max platform error and max loop opening (m) of a run of `model` at its own time step, fed
    rrrt's torques along the circle open loop."""
    n = int(round(duration / model.opt.timestep))
    res = inverse_dynamics(ROBOT, circle(duration=duration, samples=n + 1))
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = _joint_state(res, 0, "q"), _joint_state(res, 0, "qd")
    error = gap = 0.0
    for i in range(n):
        data.ctrl[:] = (res.tau[i] + res.tau[i + 1]) / 2  # the step's mean torque (trapezoid)
        mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)  # the sites at the new qpos (mj_step leaves the last stage's)
        error = max(error, np.linalg.norm(data.qpos[-3:] - res.trajectory.p[i + 1]))
        gap = max(gap, *(np.linalg.norm(data.site(f"leg{k}_hooke").xpos - data.site(f"platform_leg{k}").xpos)
                         for k in (1, 2, 3)))
    return error, gap


@pytest.fixture(scope="module")
def tracking(tmp_path_factory):
    """_simulate of the exported file as written: no setting changed in code."""
    path = tmp_path_factory.mktemp("mjcf") / "robot.xml"
    export(ROBOT, path, "mjcf")
    return _simulate(mujoco.MjModel.from_xml_path(str(path)))


def test_the_file_as_written_tracks_the_circle_open_loop(tracking):
    """Open loop over 0.5 s (two e-foldings of the circle's instability, about 0.25 s each)."""
    error, gap = tracking
    assert error < 1e-7 and gap < 1e-7


def test_the_welds_not_the_time_step_set_the_tracking_error(tracking):
    """Twice the time step and the weld time constant: 4 times the error (WELD_TIMECONST², the
    welds' softness), where RK4's own error would grow 16 times."""
    model = _model()
    model.opt.timestep = 2 * TIMESTEP
    model.eq_solref[:, 0] = 2 * WELD_TIMECONST
    error, _ = _simulate(model)
    assert 3 < error / tracking[0] < 5


def test_unreachable_pose_is_refused():
    with pytest.raises(UnreachableError):
        mjcf(ROBOT, [0.0, 0.0, 5.0])


def test_robot_without_masses_is_refused():
    with pytest.raises(InputError, match="no \\[masses\\]"):
        mjcf(preset("thesis-kinematics"))


def test_massless_links_get_standins():
    robot = replace(ROBOT, inertial=Inertial((0.0, 0.5, 2.0), 3.0))
    model = _model(robot=robot)
    assert model.body("leg1_link1").mass[0] == STANDIN_MASS


def test_existing_output_needs_force(tmp_path):
    path = tmp_path / "robot.xml"
    assert "mjcf" in FORMATS
    assert export(ROBOT, path, "mjcf") == [path]
    before = path.read_text()
    with pytest.raises(InputError, match="not overwriting"):
        export(ROBOT, path, "mjcf", pose=[-0.1, 0.15, 0.9])
    assert path.read_text() == before
    export(ROBOT, path, "mjcf", pose=[-0.1, 0.15, 0.9], force=True)
    assert path.read_text() != before


def test_cli_writes_the_file_with_the_pose(tmp_path, capsys):
    path = tmp_path / "robot.xml"
    assert cli.main(["export", "--format", "mjcf", "--pose", "-0.1", "0.15", "0.9", "--output", str(path)]) == 0
    model = mujoco.MjModel.from_xml_path(str(path))
    assert np.allclose(model.key("home").qpos[-3:], [-0.1, 0.15, 0.9], rtol=0, atol=0)
    assert cli.main(["export", "--format", "mjcf", "--output", str(path)]) != 0
    assert "not overwriting" in capsys.readouterr().err


def test_cli_refuses_pose_for_another_format(tmp_path, capsys):
    assert cli.main(["export", "--format", "c", "--pose", "0.2", "0", "1", "--output", str(tmp_path / "c")]) == 2
    assert "--pose applies to --format mjcf only, got --format c" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_cli_says_why_a_pose_is_unreachable(tmp_path, capsys):
    path = tmp_path / "robot.xml"
    assert cli.main(["export", "--format", "mjcf", "--pose", "0", "0", "5", "--output", str(path)]) == 2
    assert "reach" in capsys.readouterr().err
    assert not path.exists()


def test_robot_with_friction_or_platform_force_is_refused():
    with pytest.raises(InputError, match="joint friction, which the MJCF export does not model"):
        mjcf(preset("thesis-dynamics-servo"))
    with pytest.raises(InputError, match="platform force \\[0.0, 0.0, -5.0\\] N"):
        mjcf(replace(ROBOT, platform_force=(0.0, 0.0, -5.0)))
