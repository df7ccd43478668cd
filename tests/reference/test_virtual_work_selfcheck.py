"""Self-checks of the virtual-work reference (tests/reference/virtual_work.py).

Energy balance and the static virtual-power balance hold by construction of the method, so they
check the bookkeeping (the J_a^{-T} solve, the AD chain); the finite-difference tests compare
the AD derivatives with the positions and energies they claim to differentiate.
"""

import numpy as np
import pytest
from virtual_work import body_kinematics, inverse_dynamics

TABLE_3_1 = {"L1": 0.4, "L2": 0.1, "L3": [0.8, 0.8, 0.8], "R": 0.4, "r": 0.1,
             "m": [2.0, 0.5, 2.0], "mp": 3.0}
OMEGA = np.pi  # rad/s, the thesis's circle at z = 1 m


def circle(t):
    """Platform centre on the Table 3-1 circle, with its exact first and second derivatives."""
    c, s = np.cos(OMEGA * t), np.sin(OMEGA * t)
    p = np.array([0.2 * c, 0.2 * s, 1.0])
    pd = np.array([-0.2 * OMEGA * s, 0.2 * OMEGA * c, 0.0])
    pdd = np.array([-0.2 * OMEGA**2 * c, -0.2 * OMEGA**2 * s, 0.0])
    return p, pd, pdd


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p = circle(rng.uniform(0, 2))[0] + rng.normal(scale=0.03, size=3)
        pd = rng.normal(size=3)
        pdd = rng.normal(size=3)
        yield p, pd / np.linalg.norm(pd), 5 * pdd / np.linalg.norm(pdd)


def test_energy_balance_random_states():
    for p, pd, pdd in random_states(50):
        out = inverse_dynamics(TABLE_3_1, p, pd, pdd)
        drive = np.dot(out["tau"], out["t1dot"])
        scale = np.sum(np.abs(out["tau"] * out["t1dot"])) + abs(out["dKE"]) + abs(out["dPE"])
        assert drive == pytest.approx(out["dKE"] + out["dPE"], abs=1e-9 * scale)


def test_statics_symmetric_and_balances_gravity():
    p0 = np.array([0.0, 0.0, 1.0])
    tau = inverse_dynamics(TABLE_3_1, p0, np.zeros(3), np.zeros(3))["tau"]
    assert np.all(np.isfinite(tau))
    assert tau == pytest.approx(np.full(3, tau[0]), rel=1e-12)
    # Virtual power: the static torques must do the work of gravity for any virtual pd.
    # t1dot and dPE depend on pd only, so they are read from a call with that pd.
    for _, pd_virtual, _ in random_states(10, seed=1):
        virt = inverse_dynamics(TABLE_3_1, p0, pd_virtual, np.zeros(3))
        assert np.dot(tau, virt["t1dot"]) == pytest.approx(virt["dPE"], rel=1e-10, abs=1e-12)


def test_chain_closes_at_platform():
    for p, pd, _ in random_states(5, seed=2):
        kin = body_kinematics(TABLE_3_1, p, pd)
        assert kin["x"][-1] == pytest.approx(p, abs=1e-12)
        assert kin["v"][-1] == pytest.approx(pd, abs=1e-12)


def test_derivatives_against_central_differences_on_circle():
    # Sanity check only: central differences carry O(h^2) truncation and rounding error,
    # hence the loose tolerance; the AD values themselves are exact.
    h = 1e-5
    for t in np.linspace(0, 2, 9):
        p, pd, pdd = circle(t)
        kin = body_kinematics(TABLE_3_1, p, pd)
        x_fd = (body_kinematics(TABLE_3_1, circle(t + h)[0], pd)["x"]
                - body_kinematics(TABLE_3_1, circle(t - h)[0], pd)["x"]) / (2 * h)
        assert kin["v"] == pytest.approx(x_fd, abs=1e-6)

        # dKE and dPE exercise the accelerations a_b and omega_dot_b.
        out = inverse_dynamics(TABLE_3_1, p, pd, pdd)
        plus, minus = (inverse_dynamics(TABLE_3_1, *circle(t + s)) for s in (h, -h))
        for E in ("KE", "PE"):
            assert out["d" + E] == pytest.approx((plus[E] - minus[E]) / (2 * h), abs=1e-5)
