"""Self-checks of the Pinocchio reference (tests/reference/pinocchio_3rrrt.py).

The constraint tests check the IK and the constraint solves against the kinematics they claim
to satisfy; the power tests check the torques against energies computed by other Pinocchio
routines (centre of mass, per-body kinetic energy, Coriolis matrix) than the RNEA it uses.
"""

import numpy as np
import pinocchio as pin
import pytest
from pinocchio_3rrrt import LEGS, LWA, PHI, inverse_dynamics_prepared, inverse_kinematics, prepare

TABLE_3_1 = {"L1": 0.4, "L2": 0.1, "L3": [0.8, 0.8, 0.8], "R": 0.4, "r": 0.1,
             "m": [2.0, 0.5, 2.0], "mp": 3.0}
# Unequal legs, full inertia tensors, off-axis centres of mass, tilted gravity, a load.
GENERAL = {"L1": 0.4, "L2": 0.1, "L3": [0.78, 0.8, 0.83], "R": 0.4, "r": 0.1,
           "m": [2.0, 0.5, 2.0], "mp": 3.0,
           "com": [[0.2, 0.01, -0.02], [0.05, -0.01, 0.015], [0.4, 0.02, 0.01]],
           "inertia": [[[0.003, 1e-4, 2e-4], [1e-4, 0.03, 3e-4], [2e-4, 3e-4, 0.028]],
                       [[5e-4, 0.0, 1e-5], [0.0, 6e-4, 0.0], [1e-5, 0.0, 7e-4]],
                       [[0.004, -2e-4, 0.0], [-2e-4, 0.1, 1e-3], [0.0, 1e-3, 0.11]]],
           "gravity": [0.3, -0.2, -9.81], "F_ext": [4.0, -3.0, 10.0]}
PARAMS = pytest.mark.parametrize("params", [TABLE_3_1, GENERAL], ids=["table3-1", "general"])


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        w = rng.uniform(0, 2 * np.pi)
        p = np.array([0.2 * np.cos(w), 0.2 * np.sin(w), 1.0]) + rng.normal(scale=0.03, size=3)
        yield p, rng.normal(scale=0.6, size=3), rng.normal(scale=3.0, size=3)


def rel(a, b):
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


@PARAMS
def test_constraints_hold(params):
    prep = prepare(params)
    model, data, fr = prep.model, prep.data, prep.frames
    platform_R = np.diag([-1.0, -1.0, 1.0])
    for p, pd, pdd in random_states(5):
        out = inverse_dynamics_prepared(prep, p, pd, pdd)
        q, qd, qdd = (out[key].ravel() for key in ("q", "qd", "qdd"))
        pin.forwardKinematics(model, data, q, qd, qdd)
        pin.updateFramePlacements(model, data)
        for k in LEGS:
            # Pose: leg k's frame 6 is the platform frame * Rz(phi_k), at p.
            M = data.oMf[fr[k]]
            assert np.allclose(M.translation, p, atol=1e-13)
            assert np.allclose(M.rotation, platform_R @ pin.rpy.rpyToMatrix(0, 0, PHI[k]),
                               atol=1e-13)
            v = pin.getFrameVelocity(model, data, fr[k], LWA)
            a = pin.getFrameClassicalAcceleration(model, data, fr[k], LWA)
            assert np.allclose(v.linear, pd, atol=1e-12) and np.allclose(v.angular, 0, atol=1e-12)
            assert np.allclose(a.linear, pdd, atol=1e-11) and np.allclose(a.angular, 0, atol=1e-11)


@PARAMS
def test_joint_rates_match_ik_derivatives(params):
    """qd, qdd against central differences of the closed-form IK along p(t)."""
    prep = prepare(params)
    h = 1e-4
    for p, pd, pdd in random_states(3, seed=1):
        out = inverse_dynamics_prepared(prep, p, pd, pdd)
        q_t = [inverse_kinematics(prep.geometry, p + pd * t + 0.5 * pdd * t * t)
               for t in (-h, 0.0, h)]
        qd_fd = (q_t[2] - q_t[0]) / (2 * h)
        qdd_fd = (q_t[2] - 2 * q_t[1] + q_t[0]) / h**2
        assert np.allclose(out["qd"].ravel(), qd_fd, rtol=0, atol=1e-6)
        assert np.allclose(out["qdd"].ravel(), qdd_fd, rtol=0, atol=1e-5)


def drive_power(out):
    return float(out["tau"] @ out["qd"][:, 0])


@PARAMS
def test_static_virtual_power_equals_gravity_power(params):
    """At rest, for any virtual platform velocity: sum tau_k t1dot_k = d(PE)/dt - F_ext . pd."""
    prep = prepare(params)
    model, data = prep.model, prep.data
    g = model.gravity.linear
    for p, pd, _ in random_states(5, seed=2):
        tau = inverse_dynamics_prepared(prep, p, np.zeros(3), np.zeros(3))["tau"]
        virtual = inverse_dynamics_prepared(prep, p, pd, np.zeros(3))  # its qd only
        pin.centerOfMass(model, data, virtual["q"].ravel(), virtual["qd"].ravel())
        dpe = -data.mass[0] * g @ data.vcom[0]
        power = float(tau @ virtual["qd"][:, 0])
        assert rel(power, dpe - prep.F_ext @ pd) < 1e-9


@PARAMS
def test_energy_balance(params):
    """sum tau_k t1dot_k + F_ext . pd = dKE/dt + dPE/dt at random states."""
    prep = prepare(params)
    model, data = prep.model, prep.data
    g = model.gravity.linear
    for p, pd, pdd in random_states(5, seed=3):
        out = inverse_dynamics_prepared(prep, p, pd, pdd)
        q, qd, qdd = (out[key].ravel() for key in ("q", "qd", "qdd"))
        pin.forwardKinematics(model, data, q, qd, qdd)
        # KE = sum 0.5 v_i . I_i v_i with constant body-frame I_i and data.a_i = d/dt v_i (body
        # frame), so dKE/dt = sum v_i . I_i a_i exactly.
        ke = sum(0.5 * data.v[i].dot(model.inertias[i] * data.v[i]) for i in range(1, model.njoints))
        assert rel(ke, pin.computeKineticEnergy(model, data, q, qd)) < 1e-12
        dke = sum(data.v[i].dot(model.inertias[i] * data.a[i]) for i in range(1, model.njoints))
        # Same derivative from M and Mdot = C + C^T (Pinocchio's Coriolis matrix).
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, qd)
        assert rel(dke, qd @ M @ qdd + 0.5 * qd @ (C + C.T) @ qd) < 1e-10
        pin.centerOfMass(model, data, q, qd)
        dpe = -data.mass[0] * g @ data.vcom[0]
        assert rel(drive_power(out) + prep.F_ext @ pd, dke + dpe) < 1e-9


@PARAMS
def test_platform_wrench_moments_are_normal_to_hooke_axes(params):
    prep = prepare(params)
    model, data = prep.model, prep.data
    for p, pd, pdd in random_states(5, seed=4):
        out = inverse_dynamics_prepared(prep, p, pd, pdd)
        pin.forwardKinematics(model, data, out["q"].ravel())
        for k in (2, 3):
            f, n = out["wrench"][k]
            scale = np.linalg.norm(n) + np.linalg.norm(f) * prep.geometry["r"][k - 1]
            for j in (4, 5):
                z = data.oMi[model.getJointId(f"leg{k}_joint{j}")].rotation[:, 2]
                assert abs(n @ z) < 1e-12 * scale


@PARAMS
def test_wrench_moves_leg_alone(params):
    """Leg k cut at its Hooke joint: its own RNEA minus the wrench's generalized force leaves
    the actuator torque on joint 1 and zero on the passive joints (checks point and sign)."""
    prep = prepare(params)
    model, data = prep.model, prep.data
    for p, pd, pdd in random_states(3, seed=5):
        out = inverse_dynamics_prepared(prep, p, pd, pdd)
        q, qd, qdd = (out[key].ravel() for key in ("q", "qd", "qdd"))
        tau_tree = pin.rnea(model, data, q, qd, qdd).copy()
        pin.computeJointJacobians(model, data, q)
        for k in (2, 3):
            J5 = pin.getJointJacobian(model, data, model.getJointId(f"leg{k}_joint5"), LWA)
            f, n = out["wrench"][k]
            cols = slice(5 * (k - 1), 5 * k)
            residual = tau_tree[cols] - J5[:, cols].T @ np.concatenate([f, n])
            expected = np.array([out["tau"][k - 1], 0, 0, 0, 0])
            assert np.allclose(residual, expected, rtol=0, atol=1e-10)


def test_external_force_matches_jacobian_transpose():
    """The fext route against the generalized force -J_c^T F of the platform-centre Jacobian
    (a wrong moment in fext is a pure couple on the platform: it leaves tau unchanged and is
    only seen in the wrenches)."""
    unloaded = {key: val for key, val in GENERAL.items() if key != "F_ext"}
    prep, prep0 = prepare(GENERAL), prepare(unloaded)
    model, data, fr = prep.model, prep.data, prep.frames
    for p, pd, pdd in random_states(3, seed=6):
        out, out0 = (inverse_dynamics_prepared(x, p, pd, pdd) for x in (prep, prep0))
        pin.computeJointJacobians(model, data, out["q"].ravel())
        J = {k: pin.getFrameJacobian(model, data, fr[k], LWA) for k in LEGS}
        B = np.hstack([prep.S, (J[2] - J[1]).T, (J[3] - J[1]).T])
        dx = np.linalg.solve(B, -J[1][:3].T @ prep.F_ext)
        assert np.allclose(out["tau"] - out0["tau"], dx[:3], rtol=0, atol=1e-10)
        for i, k in enumerate((2, 3)):
            df = out["wrench"][k][0] - out0["wrench"][k][0]
            dn = out["wrench"][k][1] - out0["wrench"][k][1]
            arm = pin.rpy.rpyToMatrix(0, 0, PHI[k]) @ np.array([prep.geometry["r"][k - 1], 0, 0])
            assert np.allclose(df, dx[3 + 6 * i:6 + 6 * i], rtol=0, atol=1e-10)
            assert np.allclose(dn, dx[6 + 6 * i:9 + 6 * i] - np.cross(arm, df), rtol=0, atol=1e-10)


def test_symmetric_statics_table_3_1():
    prep = prepare(TABLE_3_1)
    out = inverse_dynamics_prepared(prep, [0.0, 0.0, 1.0], np.zeros(3), np.zeros(3))
    assert np.allclose(out["tau"], out["tau"][0], rtol=1e-12, atol=0)
    # The platform's weight is shared equally: it pushes each leg down with mp g / 3.
    for k in (2, 3):
        assert out["wrench"][k][0][2] == pytest.approx(-3.0 * 9.81 / 3, rel=1e-12)
