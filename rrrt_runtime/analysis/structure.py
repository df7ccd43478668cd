"""Stiffness of the platform (spec §10): the links as Euler–Bernoulli beams and the actuated
joints as torsional springs, the passive joints frictionless hinges, the platform rigid.

Method (the serial-chain compliance of each leg with its passive joints released): for a wrench
w = (f, m) at leg k's Hooke-joint centre O (base frame, m about O), the leg without passive motion
deflects by C_e w, C_e = Σ_j A_jᵀ C_j A_j + J_θ J_θᵀ / k_θ, with C_j link j's cantilever compliance
at its far end and A_j the wrench transfer from O to it; the passive joints add motions J_q λ and
carry no torque, J_qᵀ w = 0. The leg's stiffness at O is then the top-left 6x6 block of
[[C_e, J_q], [J_qᵀ, 0]]⁻¹. The platform's stiffness about its centre is Σ_k B_kᵀ K_k B_k (B_k: the
rigid platform's twist at O_k), and its Cartesian compliance the force-to-translation block of the
inverse: the platform may tilt elastically, no moment acts on it. With rigid links the legs admit
no tilt and the compliance is J⁻¹ K_θ⁻¹ J⁻ᵀ (J: the Jacobian, θ̇1 = J ṗ).
"""
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import TypeVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import JOINT_COUNT, LEGS, LINK_COUNT

from ..core.defaults import ACCURACY_GRID, LOAD_MAX_STATION_SAMPLES, LOAD_STATIONS, STIFFNESS_MAX_GRID
from ..core.errors import InputError, RRRTError, Topic, count, describe, finite_array, instance
from ..core.tolerances import MAX_MAGNITUDE, STIFFNESS_SINGULAR_COND
from ..core.types import FloatArray
from ..model import kinematics as kin
from ..model.assembly import leg_function, leg_geometry
from ..model.dynamics import N_PARAMS, split_parameters, inverse_dynamics, inverse_dynamics_function, parameter_vector
from ..model.robot import (
    Inertial,
    Material,
    Robot,
    Section,
    link_lengths,
    rectangle_sides,
    section_area,
    section_outer_fibre,
    section_second_moments,
    section_slices_of,
    section_torsion_constant,
)
from ..model.trajectory import Trajectory
from .accuracy import require_reached, slice_points

#: A load or stress: NumPy for link_loads, CasADi for the design NLP, one kind throughout a call.
Expr = TypeVar("Expr", FloatArray, ca.SX)
#: A section's dimension, of the same kind (the design's are an SX vector, which indexes like a sequence).
Dims = TypeVar("Dims", float, ca.SX)


def _require_stiffness(robot: Robot) -> float:
    instance("robot", robot, Robot)
    if robot.actuated_stiffness is None:
        raise InputError(f"robot '{robot.name}' has no [stiffness] section: the compliance needs the actuated "
                         "joints' torsional stiffness (actuated, N·m/rad)", topic=Topic.NO_STIFFNESS)
    return robot.actuated_stiffness


def _cross(d: FloatArray) -> FloatArray:
    return np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])


def _transfer(d: FloatArray) -> FloatArray:
    """A(d): wrench (f, m about O) to the same wrench about O + d; its transpose maps the twist at
    O + d to the twist at O."""
    A = np.eye(6)
    A[3:, :3] = -_cross(d)
    return A


def cantilever_compliance(section: Section, material: Material, L: float) -> FloatArray:
    """6x6 compliance of a beam clamped at s = 0, at s = L (its x axis along the beam), for a wrench
    (f, m) there: twist (v, ω) = C (f, m), Euler–Bernoulli bending, Saint-Venant torsion."""
    E, G = material.E, material.G
    Iy, Iz = section.second_moments
    C = np.zeros((6, 6))
    C[0, 0] = L / (E * section.area)
    C[3, 3] = L / (G * section.torsion_constant)
    C[1, 1], C[5, 5] = L ** 3 / (3 * E * Iz), L / (E * Iz)
    C[1, 5] = C[5, 1] = L ** 2 / (2 * E * Iz)
    C[2, 2], C[4, 4] = L ** 3 / (3 * E * Iy), L / (E * Iy)
    C[2, 4] = C[4, 2] = -L ** 2 / (2 * E * Iy)  # a force along +z bends the end about −y
    return C


def leg_frames(robot: Robot, q: FloatArray, k: int) -> FloatArray:
    """Poses (6, 4, 4) of D-H frames 1..6 of leg k (0-based) in the base frame at joint angles q (5,)."""
    frames = leg_function("leg_frames")(q, robot.geometry.leg(k))
    return np.array([np.asarray(T) for T in frames])


def _leg_stiffness(robot: Robot, frames: FloatArray, k: int) -> FloatArray:
    """6x6 stiffness of leg k at its Hooke-joint centre (frame 4's origin), base frame."""
    o, z = frames[:, :3, 3], frames[:, :3, 2]
    O = o[3]
    twist = [np.concatenate([np.cross(z[j], O - o[j]), z[j]]) for j in range(JOINT_COUNT)]  # unit rotation about joint j
    C = np.outer(twist[0], twist[0]) / _require_stiffness(robot)
    g = robot.geometry
    for j, (section, L) in enumerate(zip(robot.sections, link_lengths(g.vector(), k))):  # type: ignore[arg-type]  # called with them
        Rb = np.kron(np.eye(2), frames[j, :3, :3])
        A = _transfer(o[j + 1] - O)
        C += A.T @ Rb @ cantilever_compliance(section, robot.material, L) @ Rb.T @ A  # type: ignore[arg-type]  # sections need one
    Jq = np.column_stack(twist[1:])
    kkt = np.block([[C, Jq], [Jq.T, np.zeros((4, 4))]])
    return np.linalg.inv(kkt)[:6, :6]


@dataclass(frozen=True)
class Stiffness:
    p: np.ndarray  # (3,)
    compliance: np.ndarray  # (3, 3), m/N; NaN if singular
    singular: bool  # a singularity: the compliance is unbounded

    @property
    def stiffness(self) -> FloatArray:
        return np.full((3, 3), np.nan) if self.singular else np.linalg.inv(self.compliance)

    @property
    def principal(self) -> tuple[FloatArray, FloatArray]:
        """(stiffnesses (3,) ascending, N/m; directions (3, 3) as columns, unit)."""
        if self.singular:
            return np.full(3, np.nan), np.full((3, 3), np.nan)
        values, vectors = np.linalg.eigh(self.stiffness)
        return values, vectors

    def deflection(self, load: ArrayLike) -> FloatArray:
        """Platform displacement (3,) under a force (3,) at its centre (at most MAX_MAGNITUDE N), m."""
        with np.errstate(over="ignore"):  # an overflow is refused below
            d = self.compliance @ finite_array("load", load, (3,), MAX_MAGNITUDE)
        if not np.isfinite(d).all():
            raise InputError(f"the deflection under the load {describe(load)} N overflows a double; expected a "
                             "smaller load")
        return d


def compliance(robot: Robot, p: ArrayLike, elbow: ArrayLike = (1, 1, 1), wrist: ArrayLike = (1, 1, 1)) -> Stiffness:
    """The platform's Cartesian compliance at position p (SI) for the given branches.

    Parameters
    ----------
    robot : Robot
        The robot, with a [stiffness] section; with [sections] the links are beams, else rigid.
    p : array_like, shape (3,)
        The platform position, m.
    elbow, wrist : array_like, shape (3,)
        The branch of each leg: +1 or -1.

    Returns
    -------
    Stiffness
        The 3x3 compliance, m/N (NaN, and `singular`, at a singularity).

    Raises
    ------
    InputError
        If the robot has no [stiffness] section, or an argument is malformed.
    UnreachableError
        If some leg cannot reach p.
    """
    instance("robot", robot, Robot)
    k_theta = _require_stiffness(robot)
    p, elbow, wrist = kin.as_pose(p), kin.as_signs("elbow", elbow), kin.as_signs("wrist", wrist)
    jac = kin.jacobian(robot, p, elbow, wrist)
    if jac.singular:
        return Stiffness(p, np.full((3, 3), np.nan), True)
    if robot.sections is None:
        Jinv = np.linalg.inv(jac.J)
        return Stiffness(p, Jinv @ Jinv.T / k_theta, False)
    sol = kin.inverse_kinematics(robot, p, negative_cos3=any(w < 0 for w in wrist))
    K = np.zeros((6, 6))
    q = kin.true_joints(robot, np.array([kin._pick(leg, e, w).q for leg, e, w in zip(sol.legs, elbow, wrist)]))
    for k in range(LEGS):
        frames = leg_frames(robot, q[k], k)
        B = _transfer(p - frames[3, :3, 3]).T  # twist of the platform at its centre -> at O_k
        K += B.T @ _leg_stiffness(robot, frames, k) @ B
    # Singular relative to the matrix's own scale: K mixes N/m, N and N·m/rad, and stiff links
    # against soft joints spread its diagonal without making it singular (Jacobi equilibration).
    scale = np.sqrt(np.abs(np.diag(K)))
    if not (scale > 0).all() or np.linalg.cond(K / np.outer(scale, scale)) > STIFFNESS_SINGULAR_COND:
        return Stiffness(p, np.full((3, 3), np.nan), True)
    C = np.linalg.inv(K)[:3, :3]
    return Stiffness(p, (C + C.T) / 2, False)


def require_regular(result: Stiffness) -> Stiffness:
    """The result, or RRRTError if it is at a singularity."""
    if result.singular:
        raise RRRTError(f"p = {result.p.tolist()} is a singular pose: the platform's compliance is unbounded there",
                        topic=Topic.SINGULAR)
    return result


@dataclass(frozen=True)
class TrajectoryDeflection:
    t: np.ndarray  # (N,)
    load: np.ndarray  # (N, 3) force on the platform, N: m_p (g − p̈) + the external force
    deflection: np.ndarray  # (N, 3), m
    least_stiffness: np.ndarray  # (N,) least principal stiffness, N/m


def trajectory_deflection(robot: Robot, trajectory: Trajectory) -> TrajectoryDeflection:
    """Quasi-static deflection of the platform along a trajectory under its own inertial load.

    Parameters
    ----------
    robot : Robot
        The robot, with [stiffness] and inertial data.
    trajectory : Trajectory
        The motion, SI.

    Returns
    -------
    TrajectoryDeflection
        Per sample: the platform's load m_p (g − p̈) plus the external force, its deflection and
        the least principal stiffness.

    Raises
    ------
    InputError
        If the robot has no [stiffness] section or inertial data, or an argument is malformed.
    RRRTError
        If a sample is at a singular pose.
    """
    instance("robot", robot, Robot)
    instance("trajectory", trajectory, Trajectory)
    m = robot.require_inertial().platform_mass
    load = m * (np.asarray(robot.gravity) - trajectory.pdd) + np.asarray(robot.platform_force)
    results = [require_regular(compliance(robot, p)) for p in trajectory.p]
    return TrajectoryDeflection(trajectory.t, load, np.array([r.compliance @ f for r, f in zip(results, load)]),
                                np.array([r.principal[0][0] for r in results]))


@dataclass(frozen=True)
class StiffnessMap:
    x: np.ndarray
    y: np.ndarray
    z: float
    least_stiffness: np.ndarray  # (ny, nx) N/m; NaN outside the workspace or singular
    reachable: np.ndarray  # (ny, nx) bool
    singular: np.ndarray  # (ny, nx) bool


def check_grid(grid: object) -> int:
    """Points per axis of a stiffness map as an int: from 2 to STIFFNESS_MAX_GRID."""
    return count("grid (points per axis of the slice)", grid, 2, STIFFNESS_MAX_GRID,
                 "a stiffness map takes about 0.6 ms a reachable point, 55 s at the limit")


def stiffness_map(robot: Robot, z: float, extent: float | None = None, grid: int = ACCURACY_GRID) -> StiffnessMap:
    """The least principal stiffness on a horizontal slice.

    Parameters
    ----------
    robot : Robot
        The robot, with a [stiffness] section.
    z : float
        The slice's height, m, > 0.
    extent : float, optional
        The slice covers |x|, |y| <= extent (default: the smallest L3).
    grid : int
        Points per axis, from 2 to STIFFNESS_MAX_GRID.

    Returns
    -------
    StiffnessMap
        The least principal stiffness on the grid, N/m (NaN outside or singular), and where it is
        reached and singular.

    Raises
    ------
    UnreachableError
        If no point of the slice is reached.
    InputError
        If the robot has no [stiffness] section, or an argument is malformed.
    """
    _require_stiffness(robot)
    x, y, P = slice_points(robot, z, extent, grid, check_grid)
    ok = kin.inverse_kinematics_batch(robot, P).ok
    require_reached(ok, x, z)
    least = np.full(len(P), np.nan)
    singular = np.zeros(len(P), dtype=bool)
    for i in np.flatnonzero(ok):
        r = compliance(robot, P[i])
        singular[i] = r.singular
        least[i] = r.principal[0][0]
    return StiffnessMap(x, y, z, least.reshape(len(y), len(x)), ok.reshape(len(y), len(x)),
                        singular.reshape(len(y), len(x)))


# --- loads and stress (spec §10) -------------------------------------------------------------------

#: Internal loads along a link, in frame j: axial force, shears, torsion, bending moments.
LOAD_NAMES = ("N", "Vy", "Vz", "T", "My", "Mz")


def _torsion_stress_factor(shape: str, dims: Sequence[Dims]) -> Dims:
    """τ_max / T, 1/m³: c / J for round sections; (3a + 1.8b) / (a² b²) for a rectangle with sides
    a >= b (Roark, within 4 %)."""
    if shape != "rectangle":
        return dims[0] / 2 / section_torsion_constant(shape, dims)
    a, b = rectangle_sides(dims)
    return (3 * a + 1.8 * b) / (a ** 2 * b ** 2)


def _stress_parts(shape: str, dims: Sequence[Dims], N: Expr, T: Expr, My: Expr, Mz: Expr
                  ) -> tuple[Expr, Expr, Expr, Expr]:
    """(axial stress, the bending stresses from M_y and M_z at the outer fibre, the torsional shear
    there), NumPy or CasADi alike."""
    Iy, Iz = section_second_moments(shape, dims)
    cy, cz = section_outer_fibre(shape, dims)
    return N / section_area(shape, dims), My * cz / Iy, Mz * cy / Iz, T * _torsion_stress_factor(shape, dims)


def section_von_mises(shape: str, dims: Sequence[Dims], N: Expr, T: Expr, My: Expr, Mz: Expr) -> Expr:
    """Von Mises stress (Pa) at the outer fibre: the largest axial-plus-bending stress there (at a
    corner of a rectangle), with the torsional shear at the outer fibre (the transverse shear vanishes
    at the outer fibre and is left out). NumPy or CasADi loads and dimensions."""
    a, by, bz, tau = _stress_parts(shape, dims, N, T, My, Mz)
    bending = abs(by) + abs(bz) if shape == "rectangle" else (by ** 2 + bz ** 2) ** 0.5
    return ((abs(a) + bending) ** 2 + 3 * tau ** 2) ** 0.5


def stress_margins(shape: str, dims: Sequence[Dims], N: Expr, T: Expr, My: Expr, Mz: Expr,
                   allowable: Expr) -> list[Expr]:
    """Smooth constraints g ≤ 0 (no |.|, no sqrt: polynomial in the loads), all of them holding exactly
    when section_von_mises ≤ allowable, in units of allowable².

    A rectangle: (a ± b_y ± b_z)² + 3τ² ≤ σ² at its four corners. A round section, where the stress is
    (|a| + b)² + 3τ² with b² = b_y² + b_z²: with D = σ² − a² − b² − 3τ², it is ≤ σ² iff 2|a| b ≤ D,
    i.e. D ≥ 0 and 4 a² b² ≤ D².
    """
    a, by, bz, tau = _stress_parts(shape, dims, N, T, My, Mz)
    s2, t = allowable ** 2, 3 * tau ** 2
    if shape == "rectangle":
        return [((a + ey * by + ez * bz) ** 2 + t) / s2 - 1 for ey, ez in ((1, 1), (1, -1), (-1, 1), (-1, -1))]
    a2, b2 = a ** 2, by ** 2 + bz ** 2
    D = s2 - a2 - b2 - t
    return [-D / s2, (4 * a2 * b2 - D ** 2) / s2 ** 2]


def margin_count(shape: str) -> int:
    """The number of stress_margins of a section shape."""
    return 4 if shape == "rectangle" else 2


def von_mises(section: Section, loads: FloatArray) -> FloatArray:
    """Von Mises stress (Pa) of a Section under internal loads (..., 6) (LOAD_NAMES)."""
    return section_von_mises(section.shape, section.dims, loads[..., 0], loads[..., 3], loads[..., 4], loads[..., 5])


def _link_motion(frames: Sequence[ca.SX], qd: ca.SX, qdd: ca.SX) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
    """Angular velocity ω, acceleration α of links 1..3 and the acceleration of their origins, base
    frame, from the D-H frames (6 4x4) and the joint rates (5); CasADi. The dynamics outputs give
    each link's centre-of-mass acceleration only; the distributed inertia needs the acceleration
    along the whole link."""
    z, o = [T[:3, 2] for T in frames], [T[:3, 3] for T in frames]
    w, dw, a = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3)  # the base: at rest; joint 1 fixed to it
    out = []
    for j in range(LINK_COUNT):
        if j > 0:
            r = o[j] - o[j - 1]
            a = a + ca.cross(dw, r) + ca.cross(w, ca.cross(w, r))
        dw = dw + z[j] * qdd[j] + ca.cross(w, z[j] * qd[j])
        w = w + z[j] * qd[j]
        out.append((w, dw, a))
    return out


@cache
def sample_loads_function(stations: int = LOAD_STATIONS) -> ca.Function:
    """(q, qd, qdd (3x5), f_base, n_base (15x3), params) -> loads (54 x stations): the internal loads
    (LOAD_NAMES, frame j) of every link, rows leg-major then link then LOAD_NAMES, at `stations`
    evenly spaced stations s ∈ [0, L_j] (spec §10; link_loads says how)."""
    q, qd, qdd = (ca.SX.sym(name, LEGS, JOINT_COUNT) for name in ("q", "qd", "qdd"))
    f_base, n_base = (ca.SX.sym(name, LEGS * JOINT_COUNT, 3) for name in ("f_base", "n_base"))
    params = ca.SX.sym("params", N_PARAMS)
    geom, _, g, _, legs = split_parameters(params)
    fraction = ca.DM(np.linspace(0.0, 1.0, stations)).T
    ones = ca.DM.ones(1, stations)
    rows = []
    for k in range(LEGS):
        leg = leg_geometry(geom, k)
        frames = leg_function("leg_frames")(q[k, :].T, leg)
        motion = _link_motion(frames, qd[k, :].T, qdd[k, :].T)  # type: ignore[arg-type]  # every output (the stubs: one)
        for j in range(LINK_COUNT):
            omega, alpha, acc = motion[j]
            R, L, m = frames[j][:3, :3], leg[j], legs[k][10 * j]
            x = R[:, 0]
            mu = m / L
            b = ca.cross(alpha, x) + ca.cross(omega, ca.cross(omega, x))
            I6 = legs[k][10 * j + 4:10 * j + 10]  # about the origin: xx, yy, zz, xy, xz, yz
            I = ca.vertcat(ca.horzcat(I6[0], I6[3], I6[4]), ca.horzcat(I6[3], I6[1], I6[5]),
                           ca.horzcat(I6[4], I6[5], I6[2]))
            # the line of mass's inertia about the origin (the COM is at L/2: require_structure)
            rod = ca.diag(ca.vertcat(0, m * L ** 2 / 3, m * L ** 2 / 3))
            dI_base = R @ (I - rod) @ R.T
            rotary = -(dI_base @ alpha + ca.cross(omega, dI_base @ omega)) / L
            f, nm = f_base[5 * k + j, :].T, n_base[5 * k + j, :].T
            S = L * fraction
            q0 = mu * (g - acc)  # line load at s = 0; it falls by μ b per unit length
            F = -f @ ones - (q0 @ S - mu * b @ S ** 2 / 2)
            line = -q0 @ S ** 2 / 2 + mu * b @ S ** 3 / 6
            M = -nm @ ones + ca.cross(x, f) @ S - ca.skew(x) @ line - rotary @ S
            rows += [R.T @ F, R.T @ M]
    return ca.Function("rrrt_link_loads", [q, qd, qdd, f_base, n_base, params], [ca.vertcat(*rows)],
                       ["q", "qd", "qdd", "f_base", "n_base", "params"], ["loads"])


@dataclass(frozen=True)
class LinkLoads:
    leg: int  # 1..3
    link: int  # 1..3
    s: np.ndarray  # (S,) stations along the link, m
    loads: np.ndarray  # (N, S, 6) LOAD_NAMES in frame j, N and N·m
    von_mises: np.ndarray  # (N, S) Pa
    deflection: np.ndarray  # (N,) largest bending deflection from the line through the ends, m

    def worst(self) -> tuple[int, int]:
        """(sample index, station index) of the largest von Mises stress."""
        i, j = np.unravel_index(np.argmax(self.von_mises), self.von_mises.shape)
        return int(i), int(j)


@dataclass(frozen=True)
class Loads:
    t: np.ndarray  # (N,)
    links: tuple  # of LinkLoads, leg-major
    yield_strength: float

    def safety_factor(self, link: LinkLoads) -> float:
        return self.yield_strength / link.von_mises.max()

    @property
    def min_safety_factor(self) -> float:
        return self.safety_factor(self.critical)

    @property
    def critical(self) -> LinkLoads:
        """The LinkLoads of least safety factor."""
        return max(self.links, key=lambda link: link.von_mises.max())


def require_structure(robot: Robot) -> Inertial:
    """The robot's inertial data, or InputError if link stresses cannot be computed for it."""
    instance("robot", robot, Robot)
    if robot.sections is None:
        raise InputError(f"robot '{robot.name}' has no [sections]: link stresses need the links' cross-sections",
                         topic=Topic.NO_SECTIONS)
    if robot.material.yield_strength is None:  # type: ignore[union-attr]  # sections need one
        raise InputError(f"robot '{robot.name}': [material] has no yield strength (yield, Pa) for the safety factors")
    inertial = robot.require_inertial()
    if any(c is not None and not np.allclose(c, (L / 2, 0, 0)) for k in range(LEGS) for c, L in
           zip(inertial.leg(k).com, link_lengths(robot.geometry.vector(), k))):
        raise InputError(f"robot '{robot.name}': link loads assume uniform links (centre of mass at (L/2, 0, 0)); "
                         "its [centre_of_mass] places one elsewhere")
    return inertial


def check_stations(stations: object, samples: int | None = None) -> int:
    """Stations along each link as an int, >= 2, and (given the trajectory's samples) at most
    LOAD_MAX_STATION_SAMPLES evaluations in all."""
    stations = count("stations", stations, 2)
    if samples is not None and stations * samples > LOAD_MAX_STATION_SAMPLES:
        raise InputError(f"{stations:,} stations along {samples:,} trajectory samples are {stations * samples:,} load "
                         f"evaluations, more than {LOAD_MAX_STATION_SAMPLES:,} (about 4 KB of memory each, 2 GB at the "
                         "limit); " + (f"expected at most {LOAD_MAX_STATION_SAMPLES // samples:,} stations for these "
                                       "samples" if LOAD_MAX_STATION_SAMPLES // samples >= 2 else
                                       f"expected at most {LOAD_MAX_STATION_SAMPLES // 2:,} samples"))
    return stations


def link_loads(robot: Robot, trajectory: Trajectory, stations: int = LOAD_STATIONS) -> Loads:
    """Internal loads and stresses of every link along a trajectory (spec §10), from the joint
    reactions of the inverse dynamics and each link's own weight and inertia, distributed uniformly.

    At station s of link j (frame j's x axis, from its origin o_j) the loads are those the part
    beyond s exerts on the part before it (N > 0: tension), from the balance of [0, s]: the
    reaction (f_j, n_j) of joint j at s = 0, the line load μ (g − a(s')) (μ = m / L), and a uniform
    rotary-inertia moment for the part of the link's inertia a line of mass lacks.

    Parameters
    ----------
    robot : Robot
        The robot, with [sections], a yield strength and uniform links.
    trajectory : Trajectory
        The motion, SI.
    stations : int
        Stations along each link, >= 2, at most LOAD_MAX_STATION_SAMPLES with the samples.

    Returns
    -------
    Loads
        The loads, von Mises stress and bending deflection of every link (leg-major), and the
        yield strength for the safety factors.

    Raises
    ------
    InputError
        If the robot lacks what the stresses need, or an argument is malformed.
    UnreachableError
        If the trajectory leaves the workspace or meets a singularity.
    """
    require_structure(robot)
    instance("trajectory", trajectory, Trajectory)
    n = len(trajectory.t)
    stations = check_stations(stations, n)
    result = inverse_dynamics(robot, trajectory)

    def columns(a: FloatArray) -> FloatArray:  # (n, r, c) -> the r x (c n) input of a map over the samples
        return a.transpose(1, 0, 2).reshape(a.shape[1], -1)

    loads = np.asarray(sample_loads_function(stations).map(n)(  # every output of inverse_dynamics is there
        columns(kin.true_joints(robot, result.q)), columns(result.qd), columns(result.qdd), columns(result.f_base.reshape(n, 15, 3)),  # type: ignore[arg-type, union-attr]
        columns(result.n_base.reshape(n, 15, 3)), parameter_vector(robot)))  # type: ignore[union-attr]
    loads = loads.reshape(3, 3, 6, n, stations).transpose(0, 1, 3, 4, 2)  # leg, link, sample, station, load
    links = []
    for k in range(LEGS):
        for j, L in enumerate(link_lengths(robot.geometry.vector(), k)):
            section, local, s = robot.sections[j], loads[k, j], np.linspace(0.0, L, stations)  # type: ignore[index]
            links.append(LinkLoads(k + 1, j + 1, s, local, von_mises(section, local),
                                   _bending_deflection(section, robot.material, s, local)))  # type: ignore[arg-type]
    return Loads(trajectory.t, tuple(links), robot.material.yield_strength)  # type: ignore[union-attr, arg-type]


@cache
def strength_function(shapes: tuple[str, ...], stations: int = LOAD_STATIONS, friction: bool = False) -> ca.Function:
    """(p, pd, pdd, params, branch[, friction, load], dims, allowable) -> (g, von_mises) at one sample,
    for links of the given section shapes (dims: robot.section_vector): g (column) ≤ 0 exactly when
    every link of every leg has von Mises stress ≤ allowable at every station (stress_margins), and
    the stresses (9 x stations, leg-major). The loads are sample_loads_function's of the inverse
    dynamics' reactions: one definition for the NLP and for link_loads."""
    f = inverse_dynamics_function(friction)
    ins = f.sx_in()
    out = dict(zip(f.name_out(), f.call(ins)))
    slices = section_slices_of(shapes)
    dims, allowable = ca.SX.sym("dims", slices[-1].stop), ca.SX.sym("allowable")
    loads = sample_loads_function(stations)(out["q"], out["qd"], out["qdd"], out["f_base"], out["n_base"],
                                            ins[f.name_in().index("params")])
    g, stress = [], []
    for k in range(LEGS):
        for j, shape in enumerate(shapes):
            block = loads[6 * (3 * k + j):6 * (3 * k + j) + 6, :]
            components = (shape, dims[slices[j]], block[0, :], block[3, :], block[4, :], block[5, :])
            # an SX vector of dimensions indexes like a sequence
            g += [row.T for row in stress_margins(*components, allowable)]  # type: ignore[arg-type]
            stress.append(section_von_mises(*components))  # type: ignore[arg-type]
    return ca.Function("rrrt_strength", [*ins, dims, allowable], [ca.vertcat(*g), ca.vertcat(*stress)],
                       [*f.name_in(), "dims", "allowable"], ["g", "von_mises"])


def _bending_deflection(section: Section, material: Material, s: FloatArray, loads: FloatArray) -> FloatArray:
    """Largest |w(s)| over the link from v'' = M_z / (E I_z), w'' = −M_y / (E I_y) with zero deflection
    at both ends (deflection relative to the line through the deformed ends), trapezoidal rule."""
    Iy, Iz = section.second_moments
    curvature = np.stack([loads[..., 5] / (material.E * Iz), -loads[..., 4] / (material.E * Iy)], axis=-1)
    h = np.diff(s)[None, :, None]
    slope = np.concatenate([np.zeros_like(curvature[:, :1]),
                            np.cumsum((curvature[:, 1:] + curvature[:, :-1]) / 2 * h, axis=1)], axis=1)
    w = np.concatenate([np.zeros_like(slope[:, :1]), np.cumsum((slope[:, 1:] + slope[:, :-1]) / 2 * h, axis=1)], axis=1)
    w = w - w[:, -1:] * (s / s[-1])[None, :, None]
    return np.linalg.norm(w, axis=2).max(axis=1)
