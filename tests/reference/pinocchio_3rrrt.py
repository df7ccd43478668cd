"""Independent Pinocchio reference for the inverse dynamics of the closed-chain 3-RRRT robot.

The robot is modelled as a kinematic tree (three 5-joint legs from the base, the platform mass
carried by leg 1's last body) closed by two 6-D welds: leg k's frame 6 (k = 2, 3) is rigidly
fixed to the platform. Conventions: /tmp/conventions.md (the spec's sections 1-4 and 6).

Given the platform state (p, pd, pdd), the joint state follows from the closed-form IK and the
velocity/acceleration constraints; then

    rnea(q, qd, qdd, fext) = S tau + Jc^T lambda      (S: joint 1 of each leg)

is solved for the three actuator torques tau and the 12 weld multipliers lambda. With Jc built
from LOCAL_WORLD_ALIGNED Jacobians as J_leg_k - J_platform, lambda_k is the wrench applied to leg
k (force at the platform centre and moment about it, base frame); the platform receives -lambda_k.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

LEGS = (1, 2, 3)
PHI = {k: 2.0 * np.pi * (k - 1) / 3.0 for k in LEGS}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _dh_fixed(alpha, a):
    """Rot(x, alpha) Trans(a, 0, 0): the constant part of a modified D-H transform."""
    return pin.SE3(_rot_x(alpha), np.array([a, 0.0, 0.0]))


def _legs(value):
    """A geometry entry as one float per leg: a list of three, or one number for every leg."""
    values = list(value) if isinstance(value, (list, tuple, np.ndarray)) else [value] * len(LEGS)
    assert len(values) == len(LEGS), values
    return [float(v) for v in values]


def _resolve(params):
    """Fill the optional parameters with the conventions' defaults; per-leg lists of bodies.

    L1, L2, L3, R, r and phi (default PHI) are one number for every leg or a list of one per leg.
    m, com and inertia are per link (the same on every leg) or, with "per_leg": true, per leg
    (legs 1..3) of per link."""
    L1, L2, L3, R, r = (_legs(params[key]) for key in ("L1", "L2", "L3", "R", "r"))
    phi = _legs(params.get("phi", [PHI[k] for k in LEGS]))
    per_leg = params.get("per_leg", False)

    def of_leg(key, k):
        return params[key][k - 1] if per_leg else params[key]

    m = {k: [float(x) for x in of_leg("m", k)] for k in LEGS}
    res = {"L1": L1, "L2": L2, "L3": L3, "R": R, "r": r, "phi": phi,
           "m": m, "mp": float(params["mp"]),
           "gravity": np.asarray(params.get("gravity", [0.0, 0.0, -9.81]), dtype=float),
           "F_ext": np.asarray(params.get("F_ext", [0.0, 0.0, 0.0]), dtype=float)}
    com, inertia = {}, {}
    for k in LEGS:
        lengths = (L1[k - 1], L2[k - 1], L3[k - 1])
        com[k] = [np.asarray(of_leg("com", k)[j], dtype=float) if "com" in params
                  else np.array([lengths[j] / 2.0, 0.0, 0.0]) for j in range(3)]
        inertia[k] = [np.asarray(of_leg("inertia", k)[j], dtype=float) if "inertia" in params
                      else np.diag([0.0, 1.0, 1.0]) * m[k][j] * lengths[j] ** 2 / 12.0
                      for j in range(3)]
    res["com"], res["inertia"] = com, inertia
    return res


def build_model(params):
    """Tree model of the robot.

    Returns (model, data, frames): frames[k] is the id of leg k's frame 6 (frame 5 * A6, at the
    platform centre); frames[1] is the platform frame. Joints are named "leg{k}_joint{j}" and
    leg k joint j has q/v index 5 (k - 1) + (j - 1).
    """
    P = _resolve(params)
    model = pin.Model()
    model.gravity = pin.Motion(P["gravity"], np.zeros(3))
    frames = {}
    for k in LEGS:
        dh = [(np.pi / 2, P["R"][k - 1]), (0.0, P["L1"][k - 1]), (-np.pi / 2, P["L2"][k - 1]),
              (0.0, P["L3"][k - 1]), (np.pi / 2, 0.0)]
        parent = 0
        for j, (alpha, a) in enumerate(dh, start=1):
            placement = _dh_fixed(alpha, a)
            if j == 1:
                placement = pin.SE3(_rot_z(P["phi"][k - 1]), np.zeros(3)) * placement
            parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"leg{k}_joint{j}")
            assert model.joints[parent].idx_q == 5 * (k - 1) + (j - 1)
            # Bodies 4 and 5 are massless: addJoint already gives them a zero inertia.
            if j <= 3:
                model.appendBodyToJoint(parent, pin.Inertia(
                    P["m"][k][j - 1], P["com"][k][j - 1], P["inertia"][k][j - 1]), pin.SE3.Identity())
        a6 = _dh_fixed(np.pi / 2, P["r"][k - 1])
        if k == 1:
            model.appendBodyToJoint(parent, pin.Inertia(P["mp"], np.zeros(3), np.zeros((3, 3))), a6)
        frames[k] = model.addFrame(pin.Frame(f"leg{k}_frame6", parent, a6, pin.FrameType.OP_FRAME))
    return model, model.createData(), frames


@dataclass
class Prepared:
    model: pin.Model
    data: pin.Data
    frames: dict
    geometry: dict        # L1, L2, L3, R, r, phi: lists per leg
    F_ext: np.ndarray
    platform_joint: int   # leg 1's joint 5, which carries the platform
    S: np.ndarray         # (15, 3) selection of the actuated joints (joint 1 of each leg)
    fext: object          # per-joint external forces (reused buffer), None without a load


def prepare(params):
    """Everything that does not depend on the sample: model, data, frames, geometry, S."""
    model, data, frames = build_model(params)
    P = _resolve(params)
    S = np.zeros((model.nv, 3))
    for k in LEGS:
        S[5 * (k - 1), k - 1] = 1.0
    fext = None
    if np.any(P["F_ext"]):
        fext = pin.StdVec_Force()
        fext.extend(pin.Force.Zero() for _ in range(model.njoints))
    return Prepared(model, data, frames,
                    {key: P[key] for key in ("L1", "L2", "L3", "R", "r", "phi")}, P["F_ext"],
                    model.getJointId("leg1_joint5"), S, fext)


def inverse_kinematics(geometry, p):
    """Closed-form IK, elbow "+" and cos t3 >= 0 on every leg; q (15,) in model order."""
    q = np.empty(15)
    for k in LEGS:
        L1, L2, L3, R, r, phi = (geometry[key][k - 1] for key in ("L1", "L2", "L3", "R", "r", "phi"))
        c, s = np.cos(phi), np.sin(phi)
        x = c * p[0] + s * p[1] + r - R
        y = -s * p[0] + c * p[1]
        z = p[2]
        s3 = y / L3
        if abs(s3) > 1.0:
            raise ValueError(f"leg {k}: |y_k| > L3, pose unreachable")
        t3 = np.arcsin(s3)
        b = L2 + L3 * np.cos(t3)
        c2 = (x * x + z * z - L1 * L1 - b * b) / (2.0 * L1 * b)
        if abs(c2) > 1.0:
            raise ValueError(f"leg {k}: |cos t2| > 1, pose unreachable")
        t2 = np.arccos(c2)
        t1 = np.arctan2(z, x) - np.arctan2(b * np.sin(t2), L1 + b * np.cos(t2))
        q[5 * (k - 1):5 * k] = (t1, t2, t3, -t3, -np.pi - t1 - t2)
    return q


def inverse_dynamics_prepared(prep, p, pd, pdd):
    """Per-sample work: IK, velocity and acceleration constraints, RNEA, multiplier solve."""
    model, data, fr = prep.model, prep.data, prep.frames
    p, pd, pdd = (np.asarray(x, dtype=float) for x in (p, pd, pdd))
    q = inverse_kinematics(prep.geometry, p)

    pin.computeJointJacobians(model, data, q)
    J = {k: pin.getFrameJacobian(model, data, fr[k], LWA) for k in LEGS}
    # Both welded frames sit at the platform centre, so LOCAL_WORLD_ALIGNED twists compare
    # directly (same point, same axes) although the frames' orientations differ by Rz(phi_k).
    Jc = np.vstack([J[2] - J[1], J[3] - J[1]])
    A = np.vstack([Jc, J[1][:3]])
    qd = np.linalg.solve(A, np.concatenate([np.zeros(12), pd]))

    # Drift: d/dt of the LWA frame twist at qdd = 0, i.e. the *classical* acceleration of the
    # origin and the angular acceleration. The spatial acceleration differs by omega x v, which
    # happens to vanish here (these frames do not rotate), but classical is the right one.
    pin.forwardKinematics(model, data, q, qd, np.zeros(model.nv))
    drift = {k: pin.getFrameClassicalAcceleration(model, data, fr[k], LWA).vector for k in LEGS}
    rhs = np.concatenate([drift[1] - drift[2], drift[1] - drift[3], pdd - drift[1][:3]])
    qdd = np.linalg.solve(A, rhs)

    if prep.fext is not None:
        # fext is expressed in each joint's local frame, moment about the joint origin. The
        # load acts at the platform centre p: its moment about the base origin is p x F.
        f_world = pin.Force(prep.F_ext, np.cross(p, prep.F_ext))
        prep.fext[prep.platform_joint] = data.oMi[prep.platform_joint].actInv(f_world)
        tau_full = pin.rnea(model, data, q, qd, qdd, prep.fext)
    else:
        tau_full = pin.rnea(model, data, q, qd, qdd)

    x = np.linalg.solve(np.hstack([prep.S, Jc.T]), tau_full)
    wrench = {}
    for i, k in enumerate((2, 3)):
        f, n_centre = x[3 + 6 * i:6 + 6 * i], x[6 + 6 * i:9 + 6 * i]
        # Moment about the Hooke centre h = c + Rz(phi_k)(r, 0, 0): n_h = n_c + (c - h) x f.
        arm = _rot_z(prep.geometry["phi"][k - 1]) @ np.array([prep.geometry["r"][k - 1], 0.0, 0.0])
        wrench[k] = (f.copy(), n_centre - np.cross(arm, f))
    return {"tau": x[:3].copy(), "q": q.reshape(3, 5), "qd": qd.reshape(3, 5),
            "qdd": qdd.reshape(3, 5), "wrench": wrench}


def inverse_dynamics(params, p, pd, pdd):
    """Actuator torques (3,), joint q/qd/qdd (3, 5) and platform-joint wrenches of legs 2, 3.

    wrench[k] = (f, n): force and moment (about leg k's Hooke centre) that the platform exerts
    on leg k, base frame, SI units.
    """
    return inverse_dynamics_prepared(prepare(params), p, pd, pdd)
