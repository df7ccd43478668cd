"""An independent forward kinematics of the 3-RRRT robot with per-leg parameters, for tests: the
modified D-H chain product of spec §2 in NumPy, every leg's chain closed on the platform's pose
(position p, orientation diag(-1, -1, 1)) by damped Gauss–Newton over p and every passive joint angle,
with a finite-difference Jacobian, many robots and poses at once. It shares no code with
rrrt_runtime.

Parameters ξ, leg-major: L1, L2, L3, R, r, phi, theta1_offset per leg (the true actuated angle is
the commanded one plus the offset).
"""
import numpy as np

#: The platform's orientation in the base frame (spec §2's P).
PLATFORM = np.diag([-1.0, -1.0, 1.0])
#: The modified D-H rows of a leg (spec §2): alpha_{j-1}, the name of a_{j-1} (or 0), joint j's index (or None).
ROWS = ((np.pi / 2, "R", 0), (0.0, "L1", 1), (-np.pi / 2, "L2", 2), (0.0, "L3", 3), (np.pi / 2, None, 4),
        (np.pi / 2, "r", None))
NAMES = ("L1", "L2", "L3", "R", "r", "phi", "theta1_offset")
#: The least θ2 of a start, rad (elbow +).
START_ELBOW = 0.1


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    T = np.zeros((len(a), 4, 4))
    T[:, 0, 0] = T[:, 3, 3] = 1
    T[:, 1, 1], T[:, 1, 2], T[:, 2, 1], T[:, 2, 2] = c, -s, s, c
    return T


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    T = np.zeros((len(a), 4, 4))
    T[:, 2, 2] = T[:, 3, 3] = 1
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    return T


def _trans_x(a):
    T = np.tile(np.eye(4), (len(a), 1, 1))
    T[:, 0, 3] = a
    return T


def _fixed(leg):
    """Rot(x, alpha_{j-1}) Trans(a_{j-1}, 0, 0) of each row of one leg, (6, M, 4, 4): they do not move."""
    value = dict(zip(NAMES, leg.T))
    zero = np.zeros(len(leg))
    return [_rot_x(np.full(len(leg), alpha)) @ _trans_x(zero if a is None else value[a]) for alpha, a, _ in ROWS]


def leg_pose(q, leg, fixed=None):
    """Rz(phi) A1 ⋯ A6 Rz(−phi) of one leg, (M, 4, 4): true joint angles q (M, 5), the leg's
    parameters leg (M, 7) in NAMES' order (fixed: its _fixed, if known)."""
    phi = leg[:, NAMES.index("phi")]
    T = _rot_z(phi)
    for C, (_, _, j) in zip(_fixed(leg) if fixed is None else fixed, ROWS):
        T = T @ C if j is None else T @ C @ _rot_z(q[:, j])
    return T @ _rot_z(-phi)


def leg_ik(p, leg, elbow=1.0):
    """Spec §3's closed form with the leg's own parameters (§13), rows of p (M, 3) and leg (M, 7):
    the true (θ1, θ2, θ3), each (M,)."""
    L1, L2, L3, R, r, phi = leg[:, :6].T
    xk = np.cos(phi) * p[:, 0] + np.sin(phi) * p[:, 1] + r - R
    yk = -np.sin(phi) * p[:, 0] + np.cos(phi) * p[:, 1]
    s3 = yk / L3
    c3 = np.sqrt(1 - s3 ** 2)
    b = L2 + L3 * c3
    t2 = elbow * np.arccos(np.clip((xk ** 2 + p[:, 2] ** 2 - L1 ** 2 - b ** 2) / (2 * L1 * b), -1, 1))
    t1 = np.arctan2(p[:, 2], xk) - np.arctan2(b * np.sin(t2), L1 + b * np.cos(t2))
    return t1, t2, np.arctan2(s3, c3)


def _leg_residual(x, k, true, legs, fixed):
    """Leg k's platform pose minus the platform's (position, rotation), (M, 12)."""
    T = leg_pose(np.column_stack([true[:, k], x[:, 3 + 4 * k:7 + 4 * k]]), legs[:, k], fixed[k])
    return np.concatenate([T[:, :3, 3] - x[:, :3], (T[:, :3, :3] - PLATFORM).reshape(len(x), 9)], axis=1)


def _residual(x, true, legs, fixed):
    """Every leg's _leg_residual, (M, 36)."""
    return np.concatenate([_leg_residual(x, k, true, legs, fixed) for k in range(3)], axis=1)


def _jacobian(x, true, legs, fixed, h):
    """∂ residual / ∂x (M, 36, 15): −I for the positions (exact), central differences in each
    leg's own joints (the other legs' residuals do not depend on them)."""
    J = np.zeros((len(x), 36, 15))
    for k in range(3):
        J[:, 12 * k:12 * k + 3, :3] = -np.eye(3)
        for i in range(3 + 4 * k, 7 + 4 * k):
            e = np.zeros(15)
            e[i] = h
            J[:, 12 * k:12 * k + 12, i] = (_leg_residual(x + e, k, true, legs, fixed)
                                           - _leg_residual(x - e, k, true, legs, fixed)) / (2 * h)
    return J


def forward(xi, theta1, p0, iterations=30):
    """Platform positions (M, 3) for commanded angles theta1 (M, 3) of robots ξ (M, 21) (rows
    broadcast together), from starts p0 near them (their passive joints start at the IK of p0)."""
    xi, theta1, p0 = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (xi, theta1, p0))
    m = max(len(xi), len(theta1), len(p0))
    xi, theta1, p0 = (np.broadcast_to(a, (m, a.shape[1])) for a in (xi, theta1, p0))
    legs = xi.reshape(m, 3, 7)
    true = theta1 + legs[:, :, 6]
    x = [p0]
    for k in range(3):
        _, t2, t3 = leg_ik(p0, legs[:, k])
        t2 = np.maximum(t2, START_ELBOW)  # a leg stretched at p0 (θ2 = 0) would let Newton cross to the other elbow
        x.append(np.column_stack([t2, t3, -t3, -np.pi - true[:, k] - t2]))
    x = np.concatenate(x, axis=1)
    scale = np.abs(legs[:, :, :5]).sum(axis=2).max()
    fixed = [_fixed(legs[:, k]) for k in range(3)]
    for _ in range(iterations):
        f = _residual(x, true, legs, fixed)
        if np.max(np.abs(f)) < 1e-13 * scale:
            return x[:, :3]
        J = _jacobian(x, true, legs, fixed, 1e-7)  # the joints are angles: h in rad
        step = np.linalg.solve(np.einsum("mri,mrj->mij", J, J), np.einsum("mri,mr->mi", J, f)[..., None])[..., 0]
        # Each row takes the longest step 2^-j that lowers its residual (a start far from the solution).
        norm, t = np.sum(f ** 2, axis=1), np.ones(len(x))
        for _ in range(30):
            worse = np.sum(_residual(x - t[:, None] * step, true, legs, fixed) ** 2, axis=1) > norm
            if not worse.any():
                break
            t[worse] /= 2
        x = x - t[:, None] * step
    raise RuntimeError(f"the reference chains did not close: residual {np.max(np.abs(f)):.3g}")
