"""An independent 3-D frame model of a parallel robot, for tests: the direct stiffness method with
12-DOF Euler–Bernoulli beam elements (Przemieniecki, "Theory of Matrix Structural Analysis", §5),
hinges and a rigid platform as linear constraints on the nodal displacements (Lagrange
multipliers). It shares no code with rrrt_runtime.

Nodal unknowns: (u, θ), 6 per node, global axes. A beam joins two nodes; its local x axis runs
from the first to the second, its local y and z axes are given (the section's axes).
"""
import numpy as np


def beam_stiffness_local(L, E, G, A, Iy, Iz, J):
    """12x12 stiffness of a beam in its local axes, DOFs (u, v, w, θx, θy, θz) at each end;
    Iy = ∫z² dA bends in the x-z plane, Iz = ∫y² dA in the x-y plane."""
    k = np.zeros((12, 12))
    def put(i, j, value):
        k[i, j] = k[j, i] = value
    put(0, 0, E * A / L), put(6, 6, E * A / L), put(0, 6, -E * A / L)
    put(3, 3, G * J / L), put(9, 9, G * J / L), put(3, 9, -G * J / L)
    # x-y plane: v and θz
    a, b, c, d = 12 * E * Iz / L ** 3, 6 * E * Iz / L ** 2, 4 * E * Iz / L, 2 * E * Iz / L
    put(1, 1, a), put(7, 7, a), put(1, 7, -a)
    put(1, 5, b), put(1, 11, b), put(5, 7, -b), put(7, 11, -b)
    put(5, 5, c), put(11, 11, c), put(5, 11, d)
    # x-z plane: w and θy (a positive θy turns +x towards −z)
    a, b, c, d = 12 * E * Iy / L ** 3, 6 * E * Iy / L ** 2, 4 * E * Iy / L, 2 * E * Iy / L
    put(2, 2, a), put(8, 8, a), put(2, 8, -a)
    put(2, 4, -b), put(2, 10, -b), put(4, 8, b), put(8, 10, b)
    put(4, 4, c), put(10, 10, c), put(4, 10, d)
    return k


class Frame:
    """Nodes, beams, springs and constraints; solve() for nodal loads."""

    def __init__(self):
        self.nodes = []
        self.beams = []  # (i, j, local axes 3x3 rows x, y, z, E, G, A, Iy, Iz, J)
        self.springs = []  # (node, axis, rotational stiffness): to the ground
        self.rows = []  # constraint rows: list of {dof index: coefficient}

    def node(self, x):
        self.nodes.append(np.asarray(x, dtype=float))
        return len(self.nodes) - 1

    def beam(self, i, j, y_axis, E, G, A, Iy, Iz, J):
        x = self.nodes[j] - self.nodes[i]
        x = x / np.linalg.norm(x)
        y = np.asarray(y_axis, dtype=float) - np.dot(y_axis, x) * x
        y /= np.linalg.norm(y)
        self.beams.append((i, j, np.vstack([x, y, np.cross(x, y)]), E, G, A, Iy, Iz, J))

    def fix(self, i, dofs=range(6)):
        for d in dofs:
            self.rows.append({6 * i + d: 1.0})

    def fix_rotation_about(self, i, direction):
        """θ_i · direction = 0."""
        self.rows.append({6 * i + 3 + a: float(direction[a]) for a in range(3)})

    def spring(self, i, axis, k):
        self.springs.append((i, np.asarray(axis, dtype=float) / np.linalg.norm(axis), k))

    def hinge(self, i, j, axis):
        """Same translation; the rotations differ only about `axis`."""
        axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        for a in range(3):
            self.rows.append({6 * i + a: 1.0, 6 * j + a: -1.0})
        for n in _perpendicular(axis):
            self.rows.append({**{6 * i + 3 + a: n[a] for a in range(3)},
                              **{6 * j + 3 + a: -n[a] for a in range(3)}})

    def rigid_hooke(self, i, body, axes):
        """Node i on a rigid body whose reference node is `body`: u_i = u_b + θ_b × (x_i − x_b); the
        rotations differ only about the two axes of a Hooke joint."""
        d = self.nodes[i] - self.nodes[body]
        for a in range(3):
            row = {6 * i + a: 1.0, 6 * body + a: -1.0}
            # (θ × d)_a = Σ_b ε_abc θ_b d_c
            for b in range(3):
                coeff = sum(_eps(a, b, c) * d[c] for c in range(3))
                if coeff:
                    row[6 * body + 3 + b] = row.get(6 * body + 3 + b, 0.0) - coeff
            self.rows.append(row)
        n = np.cross(axes[0], axes[1])
        n /= np.linalg.norm(n)
        self.rows.append({**{6 * i + 3 + a: n[a] for a in range(3)}, **{6 * body + 3 + a: -n[a] for a in range(3)}})

    def stiffness(self):
        n = 6 * len(self.nodes)
        K = np.zeros((n, n))
        for i, j, axes, E, G, A, Iy, Iz, J in self.beams:
            L = np.linalg.norm(self.nodes[j] - self.nodes[i])
            T = np.kron(np.eye(4), axes)  # global to local
            k = T.T @ beam_stiffness_local(L, E, G, A, Iy, Iz, J) @ T
            idx = np.r_[6 * i:6 * i + 6, 6 * j:6 * j + 6]
            K[np.ix_(idx, idx)] += k
        for i, axis, k in self.springs:
            K[6 * i + 3:6 * i + 6, 6 * i + 3:6 * i + 6] += k * np.outer(axis, axis)
        return K

    def solve(self, loads):
        """Nodal displacements (nodes, 6) under loads {node: (f, m)}."""
        K = self.stiffness()
        n = K.shape[0]
        G = np.zeros((len(self.rows), n))
        for r, row in enumerate(self.rows):
            for dof, value in row.items():
                G[r, dof] += value
        f = np.zeros(n)
        for i, load in loads.items():
            f[6 * i:6 * i + 6] = load
        kkt = np.block([[K, G.T], [G, np.zeros((len(G), len(G)))]])
        sol = np.linalg.solve(kkt, np.concatenate([f, np.zeros(len(G))]))
        return sol[:n].reshape(-1, 6)


def _eps(a, b, c):
    return {(0, 1, 2): 1, (1, 2, 0): 1, (2, 0, 1): 1, (0, 2, 1): -1, (2, 1, 0): -1, (1, 0, 2): -1}.get((a, b, c), 0)


def _perpendicular(axis):
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    n1 = np.cross(axis, helper)
    n1 /= np.linalg.norm(n1)
    return n1, np.cross(axis, n1)


def section_properties(shape, dims):
    """(A, Iy, Iz, J) of a rod (d), tube (D, d) or rectangle (b along y, h along z), textbook formulas;
    the rectangle's J from Roark (a >= b: a b³ (1/3 − 0.21 (b/a)(1 − (b/a)⁴ / 12)))."""
    if shape == "rectangle":
        b, h = dims
        a, t = max(b, h), min(b, h)
        return b * h, b * h ** 3 / 12, h * b ** 3 / 12, a * t ** 3 * (1 / 3 - 0.21 * (t / a) * (1 - (t / a) ** 4 / 12))
    D = dims[0]
    d = dims[1] if shape == "tube" else 0.0
    I = np.pi * (D ** 4 - d ** 4) / 64
    return np.pi * (D ** 2 - d ** 2) / 4, I, I, 2 * I


def parallel_robot_compliance(legs, platform_centre, k_theta, E, G, sections):
    """3x3 compliance of the platform centre under forces, for legs given as
    {"joints": (5, 3) joint centres (joint 4 = joint 5: the Hooke joint), "axes": (5, 3) joint axes,
    "y_axes": (3, 3) each link's section y axis}; sections: (A, Iy, Iz, J) per link."""
    frame = Frame()
    centre = frame.node(platform_centre)
    for leg in legs:
        joints, axes = np.asarray(leg["joints"]), np.asarray(leg["axes"])
        ends = []
        for j in range(3):
            start, end = frame.node(joints[j]), frame.node(joints[j + 1])
            frame.beam(start, end, leg["y_axes"][j], E, G, *sections[j])
            ends.append((start, end))
        base = ends[0][0]
        # Actuated joint: the link's start turns only about the joint axis, against the spring.
        frame.fix(base, range(3))
        for n in _perpendicular(axes[0]):
            frame.fix_rotation_about(base, n)
        frame.spring(base, axes[0], k_theta)
        frame.hinge(ends[0][1], ends[1][0], axes[1])
        frame.hinge(ends[1][1], ends[2][0], axes[2])
        frame.rigid_hooke(ends[2][1], centre, (axes[3], axes[4]))
    C = np.zeros((3, 3))
    for a in range(3):
        load = np.zeros(6)
        load[a] = 1.0
        C[:, a] = frame.solve({centre: load})[centre, :3]
    return C
