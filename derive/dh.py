"""Modified Denavit–Hartenberg chain of one 3-RRRT leg (spec section 2), in SymPy.

Frame j of leg k sits on joint j; its pose in the base frame is Rz(phi_k) · A1 ⋯ Aj, and
Rz(phi_k) · A1 ⋯ A6 · Rz(−phi_k) is the platform pose P = [diag(−1, −1, 1), p].
"""
import sympy as sp

# Symbols shared by every derivation: one vocabulary, as in the runtime.
L1, L2, L3, R, r, phi = sp.symbols("L1 L2 L3 R r phi", real=True)
q = sp.Matrix(sp.symbols("theta1:6", real=True))  # θ1..θ5 of one leg
p = sp.Matrix(sp.symbols("p1:4", real=True))  # platform centre in the base frame
LEG_GEOMETRY = (L1, L2, L3, R, r, phi)


def rot_x(alpha):
    c, s = sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def rot_z(theta):
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def trans(x, y, z):
    return sp.Matrix([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def dh_matrix(alpha_prev, a_prev, theta, d):
    """Craig's A_j = Rot(x, α_{j−1}) · Trans(a_{j−1}, 0, 0) · Rot(z, θ_j) · Trans(0, 0, d_j)."""
    return rot_x(alpha_prev) * trans(a_prev, 0, 0) * rot_z(theta) * trans(0, 0, d)


def dh_table():
    """Rows (θ_j, α_{j−1}, a_{j−1}, d_j) for j = 1..6; frame 6 is the platform centre."""
    h = sp.pi / 2
    return (
        (q[0], h, R, 0),
        (q[1], 0, L1, 0),
        (q[2], -h, L2, 0),
        (q[3], 0, L3, 0),
        (q[4], h, 0, 0),
        (0, h, r, 0),
    )


def a_matrices():
    """A1..A6 of the table, in the order of the chain."""
    return [dh_matrix(alpha, a, theta, d) for theta, alpha, a, d in dh_table()]


def frames_in_leg(a_mats):
    """Poses of frames 1..6 in the leg's own base frame: A1, A1·A2, …, A1⋯A6."""
    out, T = [], sp.eye(4)
    for A in a_mats:
        T = T * A
        out.append(T)
    return out


def platform_pose(p_vec):
    """P of the spec: the platform keeps the orientation diag(−1, −1, 1)."""
    return sp.Matrix([[-1, 0, 0, p_vec[0]], [0, -1, 0, p_vec[1]], [0, 0, 1, p_vec[2]], [0, 0, 0, 1]])
