"""An independent 3-D frame model of a parallel robot, for tests: the direct stiffness method with
12-DOF Euler–Bernoulli beam elements (Przemieniecki, "Theory of Matrix Structural Analysis", §5),
hinges and a rigid platform as linear constraints on the nodal displacements (Lagrange
multipliers). It shares no code with rrrt_runtime.

Modal analysis: point masses on nodes and beam masses, either "consistent" (Przemieniecki §11:
linear axial and cubic Hermite bending shape functions, no rotary or torsional inertia: a slender
rod's mass) or "rigid" (the translations interpolated linearly between the ends: exactly a slender
rod's kinetic energy while the element moves rigidly, its bending carrying no inertia of its own);
the constrained eigenproblem K u = ω² M u on the null space of the constraints.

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


def beam_mass_local(L, m, kind):
    """12x12 mass of a beam of mass m in its local axes (DOFs as beam_stiffness_local); kind
    "consistent" or "rigid" (the module docstring says which is which)."""
    M = np.zeros((12, 12))
    bar = m / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
    if kind == "rigid":
        for a in range(3):
            M[np.ix_([a, 6 + a], [a, 6 + a])] = bar
        return M
    M[np.ix_([0, 6], [0, 6])] = bar
    hermite = m / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L ** 2, 13 * L, -3 * L ** 2],
                                  [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L ** 2, -22 * L, 4 * L ** 2]])
    M[np.ix_([1, 5, 7, 11], [1, 5, 7, 11])] = hermite
    flip = np.diag([1.0, -1.0, 1.0, -1.0])  # w' = −θy (a positive θy turns +x towards −z)
    M[np.ix_([2, 4, 8, 10], [2, 4, 8, 10])] = flip @ hermite @ flip
    return M


class Frame:
    """Nodes, beams, springs, masses and constraints; solve() for nodal loads, modes() for vibration."""

    def __init__(self):
        self.nodes = []
        self.beams = []  # (i, j, local axes 3x3 rows x, y, z, E, G, A, Iy, Iz, J)
        self.springs = []  # (node, axis, rotational stiffness): to the ground
        self.rows = []  # constraint rows: list of {dof index: coefficient}
        self.point_masses = []  # (node, mass): on its translations
        self.beam_masses = []  # (index into beams, mass, kind)

    def node(self, x):
        self.nodes.append(np.asarray(x, dtype=float))
        return len(self.nodes) - 1

    def beam(self, i, j, y_axis, E, G, A, Iy, Iz, J):
        x = self.nodes[j] - self.nodes[i]
        x = x / np.linalg.norm(x)
        y = np.asarray(y_axis, dtype=float) - np.dot(y_axis, x) * x
        y /= np.linalg.norm(y)
        self.beams.append((i, j, np.vstack([x, y, np.cross(x, y)]), E, G, A, Iy, Iz, J))

    def beam_mass(self, beam, m, kind):
        self.beam_masses.append((beam, m, kind))

    def point_mass(self, i, m):
        self.point_masses.append((i, m))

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

    def mass(self):
        n = 6 * len(self.nodes)
        M = np.zeros((n, n))
        for beam, m, kind in self.beam_masses:
            i, j, axes = self.beams[beam][:3]
            T = np.kron(np.eye(4), axes)
            idx = np.r_[6 * i:6 * i + 6, 6 * j:6 * j + 6]
            M[np.ix_(idx, idx)] += T.T @ beam_mass_local(np.linalg.norm(self.nodes[j] - self.nodes[i]), m, kind) @ T
        for i, m in self.point_masses:
            M[6 * i:6 * i + 3, 6 * i:6 * i + 3] += m * np.eye(3)
        return M

    def constraints(self):
        G = np.zeros((len(self.rows), 6 * len(self.nodes)))
        for r, row in enumerate(self.rows):
            for dof, value in row.items():
                G[r, dof] += value
        return G

    def modes(self, count):
        """The `count` lowest natural frequencies (Hz) and their mode shapes (count, nodes, 6), from
        M u = μ K u on the constraints' null space (K is positive definite there, M only semi-definite:
        massless DOFs give μ = 0), ω² = 1/μ."""
        _, sv, Vt = np.linalg.svd(self.constraints())
        Z = Vt[np.sum(sv > 1e-12 * sv[0]):].T
        K, M = Z.T @ self.stiffness() @ Z, Z.T @ self.mass() @ Z
        # M v = μ K v through K's Cholesky factor: a standard symmetric eigenproblem.
        L = np.linalg.cholesky((K + K.T) / 2)
        A = np.linalg.solve(L, np.linalg.solve(L, M).T)
        mu, W = np.linalg.eigh((A + A.T) / 2)
        mu, W = mu[::-1][:count], W[:, ::-1][:, :count]
        shapes = Z @ np.linalg.solve(L.T, W)
        return 1 / (2 * np.pi * np.sqrt(mu)), shapes.T.reshape(count, -1, 6)

    def solve(self, loads):
        """Nodal displacements (nodes, 6) under loads {node: (f, m)}."""
        K = self.stiffness()
        n = K.shape[0]
        G = self.constraints()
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


def parallel_robot(legs, platform_centre, k_theta, E, G, sections, link_masses=None, platform_mass=0.0,
                   elements=1, mass_kind="consistent"):
    """(Frame, platform node) of the robot, for legs given as {"joints": (5, 3) joint centres (joint
    4 = joint 5: the Hooke joint), "axes": (5, 3) joint axes, "y_axes": (3, 3) each link's section y
    axis}; sections: (A, Iy, Iz, J) per link. Each link is `elements` beams in a row; with
    link_masses (3, kg) their masses are spread evenly over them (mass_kind, beam_mass_local), and
    the platform is a point mass."""
    frame = Frame()
    centre = frame.node(platform_centre)
    frame.point_mass(centre, platform_mass)
    for leg in legs:
        joints, axes = np.asarray(leg["joints"]), np.asarray(leg["axes"])
        ends = []
        for j in range(3):
            chain = [frame.node(joints[j] + s * (joints[j + 1] - joints[j]))
                     for s in np.linspace(0.0, 1.0, elements + 1)]
            for a, b in zip(chain, chain[1:]):
                frame.beam(a, b, leg["y_axes"][j], E, G, *sections[j])
                if link_masses is not None:
                    frame.beam_mass(len(frame.beams) - 1, link_masses[j] / elements, mass_kind)
            ends.append((chain[0], chain[-1]))
        base = ends[0][0]
        # Actuated joint: the link's start turns only about the joint axis, against the spring.
        frame.fix(base, range(3))
        for n in _perpendicular(axes[0]):
            frame.fix_rotation_about(base, n)
        frame.spring(base, axes[0], k_theta)
        frame.hinge(ends[0][1], ends[1][0], axes[1])
        frame.hinge(ends[1][1], ends[2][0], axes[2])
        frame.rigid_hooke(ends[2][1], centre, (axes[3], axes[4]))
    return frame, centre


def parallel_robot_compliance(legs, platform_centre, k_theta, E, G, sections):
    """3x3 compliance of the platform centre under forces (legs and sections as parallel_robot)."""
    frame, centre = parallel_robot(legs, platform_centre, k_theta, E, G, sections)
    C = np.zeros((3, 3))
    for a in range(3):
        load = np.zeros(6)
        load[a] = 1.0
        C[:, a] = frame.solve({centre: load})[centre, :3]
    return C
