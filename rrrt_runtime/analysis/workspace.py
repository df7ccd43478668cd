"""Reachable workspace W+, singularities and dexterity of the 3-RRRT robot (spec §8).

W+ is sampled on a uniform grid of cubic cells (turned by GRID_ANGLE about the base axis) over a
box that contains it; one compiled CasADi Function gives, per point, whether every leg reaches
(the batch IK), κ(J) and the three singularity measures. Cells cut by the boundary are split in
eight, level after level, so that the volume converges; its error estimate is the larger of the
changes made by the last level and by halving the grid's resolution.

Conventions the spec leaves open (see `workspace`): the grid counts W+'s closure (p3 ≥ 0, same
volume); the singularity measures are unit-free and signed; a grid point is singular when its
measure is below NEAR_SINGULAR or changes sign towards a neighbour; the usable cylinder is the one
of largest volume.
"""
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import TypeVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import BRANCH_SHAPE, GEOMETRY, LEG_GEOMETRY, LEGS

from ..compute.batch import Batch
from ..core import defaults
from ..core.errors import InputError, UnreachableError, describe, finite_array, finite_number, instance
from ..core.progress import Progress, resolve
from ..core.tolerances import INVERSE_SINGULAR_TOL, LEG_SPACING_TOL, NEAR_SINGULAR
from ..core.types import FloatArray
from ..model import assembly as model
from ..model.assembly import leg_function, leg_geometry
from ..model.kinematics import as_branch, as_signs
from ..model.robot import PHI, Geometry, Robot, scaled_geometry

#: The singularity kinds of spec §8, in the order of every per-kind array.
KINDS = ("inverse", "direct", "constraint")
#: Bytes held per grid point: the stored fields (a flag, κ, three measures, the singular and
#: usable flags) and the temporaries; peak memory grew by 104 bytes per point from resolution
#: 100 to 200 (the boundary refinement grows more slowly than the grid).
BYTES_PER_POINT = 120
#: Points evaluated per batch call, so that temporaries stay bounded whatever the resolution.
CHUNK = 1 << 20
#: Fewer grid points along the longest side than this cannot resolve W+.
MIN_RESOLUTION = 8
#: Told of each stage's end, with a message.
Report = Callable[[str], None]
_Scalar = TypeVar("_Scalar", bound=np.generic)


# --- per-point evaluation -------------------------------------------------------------------------

def _condition_number(J: ca.SX) -> ca.SX:
    """σmax/σmin of a 3x3 J in closed form: the largest eigenvalue of JᵀJ by the trigonometric
    method, the other two from det(JᵀJ) = det(J)², which keeps the smallest one accurate."""
    J = J / ca.mmax(ca.fabs(J))  # κ is scale-free; this avoids overflow in JᵀJ
    A = J.T @ J
    q = ca.trace(A) / 3
    B = A - q * ca.SX.eye(3)
    p = ca.sqrt(ca.sumsqr(B) / 6)
    r = ca.fmin(ca.fmax(ca.det(B) / (2 * p ** 3), -1), 1)
    lmax = ca.if_else(p > 0, q + 2 * p * ca.cos(ca.acos(r) / 3), q)
    pair_sum, pair_product = 3 * q - lmax, ca.det(J) ** 2 / lmax
    lmid = pair_sum / 2 + ca.sqrt(ca.fmax(pair_sum ** 2 / 4 - pair_product, 0))
    return ca.sqrt(lmax * lmid / pair_product)


def _in_closure(p: ca.SX, status: ca.SX) -> ca.SX:
    """Whether p lies in W+'s closure: every leg reaches (robot_ik's status) and p3 ≥ 0 (the base plane
    itself counted, as the grid's bottom layer is: the same volume; below it lies the mirror assembly)."""
    legs = ca.logic_and(ca.logic_and(status[0] > 0, status[1] > 0), status[2] > 0)
    return ca.logic_and(legs, p[2] >= 0)


@cache
def point_function() -> ca.Function:
    """(p, geom, branch 2x3) -> reachable, kappa, inverse, direct, constraint (one value each).

    reachable: 1 where p lies in W+'s closure (_in_closure), else 0.
    kappa: 2-norm condition number of J (θ̇1 = J ṗ), inf at an inverse singularity, NaN where
    unreachable. Singularity measures, unit-free and signed, zero at the singularity:
    inverse: min over legs of |sin θ2| and |cos θ3|, continued negatively outside the reach
    (sign(m)·sqrt|m(2 − m)| with m = 1 − |cos θ2| or 1 − |sin θ3|); direct: det ∂F/∂p over the
    product of its row norms (in [−1, 1]); constraint: det[u1 u2 u3] of the unit Hooke axes.
    """
    p, geom, branch = ca.SX.sym("p", 3), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("branch", *BRANCH_SHAPE)
    q, reach, status = model.robot_ik()(p, geom, branch)
    reachable = _in_closure(p, status)
    margin = ca.mmin(ca.vertcat(1 - ca.fabs(reach[:, 0]), 1 - ca.fabs(reach[:, 1])))
    inverse = ca.sign(margin) * ca.sqrt(ca.fabs(margin * (2 - margin)))

    _, dF_dp, dF_dt = model.robot_fk_constraint()(p, q[:, 0], geom, branch[1, :].T)
    J = -ca.diag(1 / dF_dt) @ dF_dp
    scale = model.geometry_scale(geom)
    at_inverse = ca.mmin(ca.fabs(dF_dt)) <= INVERSE_SINGULAR_TOL * scale ** 2
    kappa = ca.if_else(reachable, ca.if_else(at_inverse, ca.inf, _condition_number(J)), np.nan)
    rows = [ca.norm_2(dF_dp[k, :]) for k in range(LEGS)]
    direct = ca.det(dF_dp) / (rows[0] * rows[1] * rows[2])

    frames = leg_function("leg_frames")
    # Hooke axis u_k = z4 × z5 (unit: the axes are perpendicular), as in the dynamics' closure.
    axes = []
    for k in range(LEGS):
        T = frames(q[k, :].T, leg_geometry(geom, k))
        axes.append(ca.cross(T[3][:3, 2], T[4][:3, 2]))
    constraint = ca.det(ca.horzcat(*axes))
    return ca.Function("rrrt_workspace_point", [p, geom, branch],
                       [reachable, kappa, inverse, direct, constraint],
                       ["p", "geom", "branch"], ["reachable", "kappa", *KINDS], {"cse": True})


@cache
def reach_function() -> ca.Function:
    """(p, geom, branch) -> 1 where every leg reaches p: the boundary refinement needs no more."""
    f = model.robot_ik()
    _, _, status = f.call(f.sx_in())
    reachable = _in_closure(f.sx_in(0), status)
    return ca.Function("rrrt_workspace_reach", f.sx_in(), [reachable], f.name_in(), ["reachable"])


@cache
def _point_batch() -> Batch:
    return Batch(point_function(), shared=("geom", "branch"))


@cache
def _reach_batch() -> Batch:
    return Batch(reach_function(), shared=("geom", "branch"))


@dataclass(frozen=True, eq=False)
class PointMeasures:
    """What point_function gives at N points, (N,) arrays (see point_function)."""

    reachable: np.ndarray  # bool
    kappa: np.ndarray
    inverse: np.ndarray
    direct: np.ndarray
    constraint: np.ndarray

    def measure(self, kind: str) -> FloatArray:
        return getattr(self, kind)


def _branch(wrist: int, elbow: ArrayLike) -> FloatArray:
    if isinstance(wrist, (bool, np.bool_)) or wrist not in (1, -1):
        raise InputError(f"wrist must be +1 (cos θ3 ≥ 0) or -1 (cos θ3 < 0), got {describe(wrist)}")
    return as_branch([as_signs("elbow (one sign per leg)", elbow), [wrist] * 3])  # type: ignore[arg-type]  # 2x3


def measures(robot: Robot, P: ArrayLike, wrist: int = 1, elbow: ArrayLike = (1, 1, 1), threads: int | None = None
             ) -> PointMeasures:
    """Reachability, κ and the singularity measures at the points P (N, 3), robot length unit.

    Parameters
    ----------
    robot : Robot
        The robot.
    P : array_like, shape (N, 3)
        The points, in the robot's length unit.
    wrist : int
        +1 (cos θ3 ≥ 0, the thesis's) or -1, on every leg.
    elbow : array_like, shape (3,)
        The elbow sign of each leg: +1 or -1.
    threads : int, optional
        Threads to use (default RRRT_THREADS, else every CPU).

    Returns
    -------
    PointMeasures
        (N,) arrays: reachable, κ and the inverse, direct and constraint measures (point_function).

    Raises
    ------
    InputError
        If an argument is malformed.
    """
    instance("robot", robot, Robot)
    P = finite_array("points", P, (None, 3))
    branch, geom = _branch(wrist, elbow), robot.geometry.vector()
    out = [np.empty(len(P)) for _ in range(5)]
    for start in range(0, len(P), CHUNK):
        chunk = _point_batch()(P[start:start + CHUNK], geom, branch, threads=threads)
        for o, c in zip(out, chunk):
            o[start:start + CHUNK] = c
    reachable = out[0] > 0
    kappa = np.where(reachable & ~np.isfinite(out[1]), np.inf, out[1])  # |y_k| = L3 exactly: J unbounded
    return PointMeasures(reachable, kappa, *out[2:])


def _reachable(robot: Robot, P: FloatArray, wrist: int, threads: int | None = None) -> NDArray[np.bool_]:
    branch, geom = _branch(wrist, (1, 1, 1)), robot.geometry.vector()
    out = np.empty(len(P), dtype=bool)
    for start in range(0, len(P), CHUNK):
        out[start:start + CHUNK] = _reach_batch()(P[start:start + CHUNK], geom, branch, threads=threads)[0] > 0
    return out


# --- the grid and its refinement ------------------------------------------------------------------

@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder about the base z axis: radius and z range in the robot's length unit."""

    radius: float
    z_min: float
    z_max: float

    def __post_init__(self) -> None:
        _check_extent("cylinder", [("radius", 0.0, self.radius), ("z", self.z_min, self.z_max)])

    @property
    def volume(self) -> float:
        return math.pi * self.radius ** 2 * (self.z_max - self.z_min)

    def samples(self, spacing: float) -> tuple[FloatArray, NDArray[np.str_]]:
        """Points filling the cylinder and covering its faces, at most `spacing` apart along z, radially
        and along every ring: (M, 3) and the part each lies on (PARTS order: faces before the inside)."""
        spacing = _check_spacing(spacing)
        zs = np.linspace(self.z_min, self.z_max, _intervals(self.z_max - self.z_min, spacing) + 1)
        n_rings = _intervals(self.radius, spacing)
        rings = [(j * self.radius / n_rings, max(1, _intervals(2 * math.pi * j * self.radius / n_rings, spacing)))
                 for j in range(n_rings + 1)]
        _check_count(len(zs) * sum(n for _, n in rings), spacing)
        disc = np.concatenate([rho * np.column_stack([np.cos(a), np.sin(a)])
                               for rho, n in rings for a in [2 * np.pi * np.arange(n) / n]])
        on_side = np.concatenate([np.full(n, j == n_rings) for j, (_, n) in enumerate(rings)])
        P = np.column_stack([np.tile(disc, (len(zs), 1)), np.repeat(zs, len(disc))])
        level = np.repeat(np.arange(len(zs)), len(disc))
        parts = np.where(level == 0, f"bottom face z = {self.z_min:g}",
                         np.where(level == len(zs) - 1, f"top face z = {self.z_max:g}",
                                  np.where(np.tile(on_side, len(zs)), f"side r = {self.radius:g}", "inside")))
        return P, parts

    def describe(self) -> str:
        return (f"the cylinder r ≤ {self.radius:g}, {self.z_min:g} ≤ z ≤ {self.z_max:g} about the base axis "
                "(the robot's length unit)")


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in the base frame, robot length unit."""

    x0: float
    x1: float
    y0: float
    y1: float
    z0: float
    z1: float

    def __post_init__(self) -> None:
        _check_extent("box", [("x", self.x0, self.x1), ("y", self.y0, self.y1), ("z", self.z0, self.z1)])

    @property
    def volume(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0) * (self.z1 - self.z0)

    def samples(self, spacing: float) -> tuple[FloatArray, NDArray[np.str_]]:
        """The lattice of the box with both ends of every side, at most `spacing` apart along each axis:
        (M, 3) and the part each point lies on (a face, first of x0, x1, y0, y1, z0, z1, or the inside)."""
        spacing = _check_spacing(spacing)
        ends = [(self.x0, self.x1), (self.y0, self.y1), (self.z0, self.z1)]
        axes = [np.linspace(a, b, _intervals(b - a, spacing) + 1) for a, b in ends]
        _check_count(math.prod(len(a) for a in axes), spacing)
        idx = np.stack(np.meshgrid(*(np.arange(len(a)) for a in axes), indexing="ij"), -1).reshape(-1, 3)
        P = np.column_stack([axes[i][idx[:, i]] for i in range(3)])
        parts = np.full(len(P), "inside", dtype=object)
        for i in reversed(range(3)):  # reversed: the first face named wins at edges
            for end, value in ((len(axes[i]) - 1, ends[i][1]), (0, ends[i][0])):
                parts[idx[:, i] == end] = f"face {'xyz'[i]} = {value:g}"
        return P, parts.astype(str)

    def describe(self) -> str:
        return (f"the box {self.x0:g} ≤ x ≤ {self.x1:g}, {self.y0:g} ≤ y ≤ {self.y1:g}, "
                f"{self.z0:g} ≤ z ≤ {self.z1:g} (the robot's length unit)")


#: A region's sampling may not exceed this many points (each adds nine constraints to a design NLP).
MAX_REGION_SAMPLES = 20_000
#: The smallest refined cell's volume: smaller leaves double precision's normal range (2.2e-308).
MIN_CELL_VOLUME = 1e-300
#: Slack, in spacings, for a region's side that is a whole number of spacings up to rounding.
REGION_ROUNDING = 1e-9


def _check_extent(kind: str, extents: Sequence[tuple[str, float, float]]) -> None:
    for name, lo, hi in extents:
        lo, hi = (finite_number(f"{kind}: {name}", v) for v in (lo, hi))
        if math.isfinite(lo) and math.isfinite(hi) and lo < hi:
            continue
        if name == "radius":
            raise InputError(f"degenerate {kind}: expected a finite radius > 0, got {hi!r}")
        raise InputError(f"degenerate {kind}: expected finite {name} min < {name} max, got {lo!r} and {hi!r}")


def _check_spacing(spacing: object) -> float:
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float, np.floating, np.integer)) \
            or not (math.isfinite(spacing) and spacing > 0):
        raise InputError(f"the region's sample spacing must be a finite number > 0, got {spacing!r}")
    return float(spacing)


def _intervals(length: float, spacing: float) -> int:
    """The fewest intervals of at most `spacing` that cover `length`: ⌈length/spacing⌉, where a
    quotient within 1e-9 above a whole number is that number (0.2 / 0.05 = 4.000000000000001 is 4)."""
    return math.ceil(length / spacing - REGION_ROUNDING)


def _check_count(count: int, spacing: float) -> None:
    if count > MAX_REGION_SAMPLES:
        raise InputError(f"sampling the region every {spacing:g} needs {count:,} points, more than "
                         f"{MAX_REGION_SAMPLES:,}; expected a larger spacing")


def parse_region(text: str) -> Cylinder | Box:
    """A region from `cylinder:RADIUS:ZMIN:ZMAX` or `box:X0:X1:Y0:Y1:Z0:Z1` (robot length unit).

    Parameters
    ----------
    text : str
        The region, in one of the two forms.

    Returns
    -------
    Cylinder or Box
        The region.

    Raises
    ------
    InputError
        If the form is unknown, a number is missing or malformed, or the region is degenerate.

    Examples
    --------
    >>> parse_region("cylinder:0.1:0.8:1.0").volume  # doctest: +ELLIPSIS
    0.00628...
    """
    kind, _, rest = str(text).partition(":")
    kinds: dict[str, tuple[type[Cylinder] | type[Box], str]] = {
        "cylinder": (Cylinder, "cylinder:RADIUS:ZMIN:ZMAX"), "box": (Box, "box:X0:X1:Y0:Y1:Z0:Z1")}
    if kind not in kinds:
        raise InputError(f"unknown region {text!r}; expected {' or '.join(form for _, form in kinds.values())}")
    cls, form = kinds[kind]
    fields = rest.split(":") if rest else []
    try:
        values = [float(f) for f in fields]
    except ValueError:
        values = None
    if values is None or len(values) != len(cls.__dataclass_fields__):
        raise InputError(f"region {text!r}: expected {form} with numbers")
    return cls(*values)


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no truth value
class WorkspaceResult:
    """W+ on the grid, its volume, singularities and dexterity (see `workspace`); read-only arrays.

    Grid fields are (nu, nv, nz) over the axes u, v, z (step `step`; u, v are x, y turned by
    GRID_ANGLE about the base axis, `points` gives the base frame); kappa, direct and constraint
    are NaN outside W+, inverse is negative there. `singular` is (3, nx, ny, nz) in KINDS order.
    """

    robot: Robot
    wrist: int
    elbow: tuple
    resolution: int
    max_condition: float
    levels: int
    u: np.ndarray
    v: np.ndarray
    z: np.ndarray
    step: float
    inside: np.ndarray
    kappa: np.ndarray
    inverse: np.ndarray
    direct: np.ndarray
    constraint: np.ndarray
    singular: np.ndarray
    usable: np.ndarray
    volume: float
    volume_error: float
    bounds: np.ndarray  # [[xmin, ymin, zmin], [xmax, ymax, zmax]], each attained by a point of W+
    bounds_error: np.ndarray  # (2, 3): how far W+ may reach beyond each face (see _refine_bounds)
    z_axis: np.ndarray  # [zmin, zmax] of W+ on x = y = 0; NaN if W+ misses the axis
    gci: float
    gci_error: float  # |GCI − the same on the half-resolution grid| (the GCI if that grid misses W+)
    condition: np.ndarray  # min, median, max of κ over the grid points of W+
    cylinder: Cylinder | None  # the usable cylinder; None if there is none
    cylinder_error: float | None  # estimate of the error of its volume (see _usable_cylinder)
    boundary: np.ndarray  # (M, 3) points on the boundary of W+ (centres of the finest cut cells)

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def singular_counts(self) -> dict[str, int]:
        """{kind: number of singular grid points of W+}."""
        return {kind: int(self.singular[i].sum()) for i, kind in enumerate(KINDS)}

    def points(self, mask: ArrayLike | None = None) -> FloatArray:
        """Base-frame coordinates of the grid points (where `mask`, e.g. self.inside), (M, 3)."""
        P = _grid_points(self.u, self.v, self.z)
        return P if mask is None else P[np.asarray(mask).ravel()]


def _strips_extent(g: Geometry) -> float:
    """The largest |(p1, p2)| where every leg's |y_k| ≤ L3_k (inf if the strips are parallel): at a
    vertex of their polygon, where two legs' bounds meet within the third's; a radius, so that it
    bounds the turned grid's u and v too."""
    normals = np.array([[-math.sin(phi), math.cos(phi)] for phi in g.phi])  # y_k = n_k · (p1, p2)
    L3 = np.array(g.L3)
    extent = 0.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        A = normals[[i, j]]
        if abs(np.linalg.det(A)) <= LEG_SPACING_TOL:
            continue
        for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            vertex = np.linalg.solve(A, [si * L3[i], sj * L3[j]])
            if np.all(np.abs(normals @ vertex) <= L3 * (1 + LEG_SPACING_TOL)):
                extent = max(extent, float(np.linalg.norm(vertex)))
    return extent if extent > 0 else math.inf


def _box(robot: Robot, resolution: int) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Grid axes over a box that contains W+: |y_k| ≤ L3_k bounds p1, p2 by the polygon those strips
    leave (the hexagon of circumradius 2 max L3/√3 where the legs are 120° apart); since leg k's platform
    joint is within L1 + L2 + L3 of its base joint, also |(p1, p2)| ≤ sqrt((|R_k − r_k| + L1 + L2 + L3)² +
    L3²) for every k; and p3 ≤ Geometry.reach. Widened so that no face touches W+."""
    g = robot.geometry
    bounds = [math.hypot(abs(R - r) + a + b + c, c) for a, b, c, R, r in zip(g.L1, g.L2, g.L3, g.R, g.r)]
    spacing = np.angle(np.exp(1j * (np.array(g.phi) - g.phi[0] - np.array(PHI))))  # 0 for legs 120° apart
    bounds.append(2 * max(g.L3) / math.sqrt(3) if np.all(np.abs(spacing) <= LEG_SPACING_TOL) else _strips_extent(g))
    half = min(bounds) * (1 + BOX_MARGIN)
    top = g.reach * (1 + BOX_MARGIN)
    h = max(2 * half, top) / (resolution - 1)
    n_half = math.ceil(half / h)
    uv = (np.arange(2 * n_half + 1, dtype=float) - n_half) * h  # odd count: the axis x = y = 0 is on the grid
    z = np.arange(math.ceil(top / h) + 1, dtype=float) * h
    return uv, uv.copy(), z, h


def box_points(robot: Robot, resolution: int) -> FloatArray:
    """The points of the workspace grid (`resolution` points along the box's longest side) over the
    box that contains W+, base frame, (M, 3); those at p3 = 0 included."""
    u, v, z, _ = _box(robot, resolution)
    return _grid_points(u, v, z)


#: Relative widening of the box beyond the bounds of W+.
BOX_MARGIN = 0.01
#: Boundary points kept for figures (an even subsample of the finest cut cells).
BOUNDARY_POINTS = 40_000


def _check_resolution(robot: Robot, resolution: object) -> None:
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < MIN_RESOLUTION:
        raise InputError(f"resolution must be an integer of at least {MIN_RESOLUTION} grid points along the "
                         f"longest side of the box, got {resolution!r}")
    u, v, z, _ = _box(robot, int(resolution))
    points = len(u) * len(v) * len(z)
    need = points * BYTES_PER_POINT
    available = _available_memory()
    if available is not None and need > available:
        largest = int(resolution * (available / need) ** (1 / 3))
        raise InputError(f"resolution {resolution} needs a grid of {len(u)} x {len(v)} x {len(z)} = {points:,} "
                         f"points, about {need / 1e9:.3g} GB of memory ({BYTES_PER_POINT} bytes per point), "
                         f"more than the {available / 1e9:.3g} GB available; expected a resolution of at most "
                         f"about {largest}")


def _available_memory() -> int | None:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # not every platform reports it
        return None


def _check_condition(max_condition: object) -> float:
    if isinstance(max_condition, bool) or not isinstance(max_condition, (int, float, np.floating, np.integer)) \
            or not math.isfinite(max_condition) or max_condition < 1:
        raise InputError(f"the condition-number bound K must be a finite number >= 1 (κ = σmax/σmin is never "
                         f"below 1), got {max_condition!r}")
    return float(max_condition)


#: The grid is turned by this about the base axis (rad): the faces |y_k| = L3 of W+ are planes,
#: and a plane parallel to the grid planes biases a lattice count to first order in the step.
GRID_ANGLE = math.radians(10.0)


def to_base(Q: FloatArray) -> FloatArray:
    """Grid coordinates (u, v, z) of points (M, 3) to the base frame (x, y, z)."""
    c, s = math.cos(GRID_ANGLE), math.sin(GRID_ANGLE)
    P = np.empty(Q.shape)  # elementwise: a (M, 3) x (3, 3) BLAS product is slower here
    P[:, 0] = c * Q[:, 0] - s * Q[:, 1]
    P[:, 1] = s * Q[:, 0] + c * Q[:, 1]
    P[:, 2] = Q[:, 2]
    return P


def _grid_points(u: FloatArray, v: FloatArray, z: FloatArray) -> FloatArray:
    """The grid points in the base frame, (u, v, z) order flattened, (M, 3)."""
    U, V, Z = np.meshgrid(u, v, z, indexing="ij")
    return to_base(np.column_stack([U.ravel(), V.ravel(), Z.ravel()]))


def _evaluate_grid(robot: Robot, u: FloatArray, v: FloatArray, z: FloatArray, wrist: int, elbow: ArrayLike,
                   threads: int | None, report: Report) -> tuple[NDArray[np.bool_], dict[str, FloatArray]]:
    """point_function on every grid point, a few z layers at a time; {field: (nu, nv, nz)}."""
    shape = (len(u), len(v), len(z))
    fields = {name: np.empty(shape) for name in ("kappa", *KINDS)}
    inside = np.empty(shape, dtype=bool)
    layers = max(1, CHUNK // (shape[0] * shape[1]))
    for k0 in range(0, shape[2], layers):
        k1 = min(k0 + layers, shape[2])
        m = measures(robot, _grid_points(u, v, z[k0:k1]), wrist, elbow, threads)
        inside[:, :, k0:k1] = m.reachable.reshape(shape[0], shape[1], -1)
        for name, value in fields.items():
            value[:, :, k0:k1] = m.measure(name).reshape(shape[0], shape[1], -1)
        report(f"grid: z layers {k1}/{shape[2]}")
    return inside, fields


def _corners(a: NDArray[_Scalar]) -> dict[tuple[int, int, int], NDArray[_Scalar]]:
    """The 8 corner views of the cells of an n-d grid field, keyed by (dx, dy, dz)."""
    n = a.shape
    return {(i, j, k): a[i:n[0] - 1 + i, j:n[1] - 1 + j, k:n[2] - 1 + k]
            for i in (0, 1) for j in (0, 1) for k in (0, 1)}


#: Sub-grid offsets of a split cell that are not corners of the parent (19 of 27).
_NEW = np.array([(a, b, c) for a in range(3) for b in range(3) for c in range(3)
                 if a % 2 or b % 2 or c % 2])


def _refine(robot: Robot, wrist: int, origin: FloatArray, h: float, inside: NDArray[np.bool_], levels: int,
            threads: int | None, report: Report) -> tuple[list[float], FloatArray, FloatArray, FloatArray]:
    """Split the cells cut by the boundary of W+ in eight, `levels` times.

    Returns (volumes after each level 0..levels, inside volume per level-0 cell (flat), points
    whose box is that of the inside corners of the finest cut cells (base frame), centres of the
    finest cut cells). A cell's volume
    estimate is its share of inside corners, so each level's total is a lattice count of W+ that is
    exact away from the boundary.
    """
    # builtins.sum of arrays is an array (the stubs: or 0)
    counts: NDArray[np.uint8] = sum(c.astype(np.uint8) for c in _corners(inside).values())  # type: ignore[assignment]
    cell_shape = counts.shape
    per_cell = np.where(counts == 8, h ** 3, 0.0).ravel()
    full = float(per_cell.sum())
    volumes = [float(counts.sum()) / 8 * h ** 3]
    idx = np.argwhere((counts > 0) & (counts < 8))
    roots: NDArray[np.intp] = np.ravel_multi_index(idx.T, cell_shape)  # type: ignore[assignment]  # of an array
    corners = np.stack([inside[idx[:, 0] + i, idx[:, 1] + j, idx[:, 2] + k] for i, j, k in _OFFSETS],
                       axis=1).reshape(-1, 2, 2, 2).astype(np.uint8)
    step = h
    for level in range(1, levels + 1):
        step /= 2
        if not len(idx):  # no cell is cut: the count is already exact
            volumes.append(volumes[-1])
            report(f"boundary refinement: level {level}/{levels}, no cut cells")
            continue
        next_idx, next_roots, next_corners = [], [], []
        for start in range(0, len(idx), REFINE_CHUNK):
            c_idx, c_roots = idx[start:start + REFINE_CHUNK], roots[start:start + REFINE_CHUNK]
            G = np.empty((len(c_idx), 3, 3, 3), dtype=np.uint8)  # the parent's 3x3x3 sub-grid
            G[:, ::2, ::2, ::2] = corners[start:start + REFINE_CHUNK]
            sub = 2 * c_idx[:, None, :] + _NEW[None]  # (M, 19, 3) in units of the new step
            status = _reachable(robot, to_base(origin + sub.reshape(-1, 3) * step), wrist, threads)
            G[:, _NEW[:, 0], _NEW[:, 1], _NEW[:, 2]] = status.reshape(len(c_idx), -1)
            child: NDArray[np.uint8] = sum(  # type: ignore[assignment]
                G[:, i:i + 2, j:j + 2, k:k + 2] for i, j, k in _OFFSETS)  # (M, 2, 2, 2) counts
            per_cell += np.bincount(c_roots, (child == 8).sum(axis=(1, 2, 3)) * step ** 3, len(per_cell))
            m, a, b, c = np.nonzero((child > 0) & (child < 8))
            next_idx.append(2 * c_idx[m] + np.column_stack([a, b, c]))
            next_roots.append(c_roots[m])
            next_corners.append(np.stack([G[m, a + i, b + j, c + k] for i, j, k in _OFFSETS],
                                         axis=1).reshape(-1, 2, 2, 2))
        full = float(per_cell.sum())
        idx, roots = np.concatenate(next_idx), np.concatenate(next_roots)
        corners = np.concatenate(next_corners)
        volumes.append(full + float(corners.sum()) / 8 * step ** 3)
        report(f"boundary refinement: level {level}/{levels}, {len(idx):,} cut cells")
    per_cell += np.bincount(roots, corners.sum(axis=(1, 2, 3)) / 8 * step ** 3, len(per_cell))
    flat = corners.reshape(len(idx), 8).astype(bool)
    extremes = []  # per corner offset, the extreme inside corners: no array of all of them
    for n, offset in enumerate(_OFFSETS):
        if flat[:, n].any():
            P = to_base(origin + (idx[flat[:, n]] + offset) * step)
            extremes += [P.min(axis=0), P.max(axis=0)]
    keep = idx[:: max(1, len(idx) // BOUNDARY_POINTS)]
    return volumes, per_cell, np.array(extremes).reshape(-1, 3), to_base(origin + (keep + 0.5) * step)


#: Corner offsets of a cell, in the order of the flattened (2, 2, 2) corner arrays.
_OFFSETS = np.array([(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)])
#: Cut cells split per batch call in the refinement (19 new points each).
REFINE_CHUNK = 50_000


def singular_mask(inside: NDArray[np.bool_], measure: FloatArray) -> NDArray[np.bool_]:
    """Grid points of W+ where `measure` is below NEAR_SINGULAR or has the opposite sign at a
    neighbour along some axis (the zero lies between them); any number of dimensions."""
    mask = inside & (np.abs(measure) < NEAR_SINGULAR)
    for axis in range(measure.ndim):
        a = [slice(None)] * measure.ndim
        b = list(a)
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        flip = measure[tuple(a)] * measure[tuple(b)] < 0  # False where either is NaN
        mask[tuple(a)] |= flip
        mask[tuple(b)] |= flip
    return mask & inside


def _gci(inside: NDArray[np.bool_], kappa: FloatArray, per_cell: FloatArray, volume: float) -> float:
    """∫(1/κ)dV / V with the corner average of 1/κ over the inside corners of each cell, weighted
    by the cell's inside volume (per_cell, flat)."""
    dexterity = np.where(inside, 1 / kappa, 0.0)  # 1/inf = 0 at inverse singularities
    inside_corners: NDArray[np.uint8] = sum(  # type: ignore[assignment]
        c.astype(np.uint8) for c in _corners(inside).values())
    corner_sum: FloatArray = sum(_corners(dexterity).values())  # type: ignore[assignment]
    with np.errstate(invalid="ignore", divide="ignore"):
        cell_dexterity = np.where(inside_corners > 0, corner_sum / inside_corners, 0.0).ravel()
    return float(per_cell @ cell_dexterity / volume)


def _axis_range(robot: Robot, wrist: int, top: float) -> FloatArray:
    """[zmin, zmax] of W+ on the base axis: a fine scan, then bisection of each transition."""
    z = np.linspace(0.0, top, AXIS_SAMPLES)
    line = lambda zs: _reachable(robot, np.column_stack([np.zeros_like(zs), np.zeros_like(zs), zs]), wrist)  # noqa: E731
    ok = line(z)
    if not ok.any():
        return np.full(2, np.nan)
    first, last = np.argmax(ok), len(ok) - 1 - np.argmax(ok[::-1])
    # Each end lies between an outside sample (or the base plane) and an inside one.
    ends = []
    for inner, outer in ((first, first - 1), (last, last + 1)):
        if outer < 0 or outer >= len(z):
            ends.append(z[inner])
            continue
        a, b = z[inner], z[outer]
        for _ in range(AXIS_BISECTIONS):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if line(np.array([mid]))[0] else (a, mid)
        ends.append(a)
    return np.array(ends)


#: Samples of the base axis before bisection, and bisection steps (2^-50 of a sample spacing).
AXIS_SAMPLES = 4097
AXIS_BISECTIONS = 50


@cache
def _extreme_solver(wrist: int) -> tuple[ca.Function, dict[str, list[float]]]:
    """IPOPT on: maximise d·p over W+ (p3 ≥ 0), in units of the robot's size. Leg k reaches p when
    cos θ3 = c_k with y_k² + L3² c_k² = L3² (c_k of the wrist's sign) and, with b = L2 + L3 c_k, the
    distance of the platform joint from the actuated axis lies in [|L1 − b|, L1 + b] (|cos θ2| ≤ 1):
    polynomial constraints, defined everywhere (no square root to leave the reach)."""
    # x = (p, c); prm = (geom in units of the robot's size, d)
    x, prm = ca.SX.sym("x", 3 + LEGS), ca.SX.sym("prm", len(GEOMETRY) + 3)
    p, c, geom, d = x[:3], x[3:], prm[:len(GEOMETRY)], prm[len(GEOMETRY):]
    g = []
    for k in range(LEGS):
        L1, L2, L3, R, r, phi = (leg_geometry(geom, k)[LEG_GEOMETRY.index(name)] for name in ("L1", "L2", "L3", "R", "r", "phi"))
        xk = ca.cos(phi) * p[0] + ca.sin(phi) * p[1] + r - R
        yk = -ca.sin(phi) * p[0] + ca.cos(phi) * p[1]
        b = L2 + L3 * c[k]
        g += [yk ** 2 + (L3 * c[k]) ** 2 - L3 ** 2, xk ** 2 + p[2] ** 2 - (L1 + b) ** 2,
              (L1 - b) ** 2 - xk ** 2 - p[2] ** 2]
    c_lo, c_hi = (0.0, 1.0) if wrist > 0 else (-1.0, 0.0)
    solver = ca.nlpsol("rrrt_workspace_extreme", "ipopt", {"x": x, "p": prm, "f": -ca.dot(d, p), "g": ca.vertcat(*g)},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
                        "ipopt.max_iter": 200})
    bounds = {"lbx": [-ca.inf, -ca.inf, 0.0] + [c_lo] * 3, "ubx": [ca.inf] * 3 + [c_hi] * 3,
              "lbg": [0.0, -ca.inf, -ca.inf] * 3, "ubg": [0.0] * 9}
    return solver, bounds


def _extreme(robot: Robot, wrist: int, start: FloatArray, axis: int, sign: int) -> tuple[FloatArray, float | None]:
    """The largest sign·p[axis] over W+ near `start` (a point of W+): the optimum of _extreme_solver,
    drawn back towards `start` by bisection until the runtime's own reach test accepts it.
    Returns (a point of W+, how far the optimum lay beyond it along the axis, or None if IPOPT did
    not converge: at a face through a singular point, such as the stretched legs' top of W+, the
    constraints are degenerate)."""
    g, scale = robot.geometry, robot.geometry.scale
    solver, bounds = _extreme_solver(wrist)
    d = np.zeros(3)
    d[axis] = sign
    for x0 in (start, start + EXTREME_NUDGE * scale):  # a start on a symmetry axis can stall IPOPT
        c0 = [wrist * math.sqrt(max(0.0, 1 - ((-math.sin(phi) * x0[0] + math.cos(phi) * x0[1]) / L3) ** 2))
              for phi, L3 in zip(g.phi, g.L3)]
        sol = solver(x0=[*(x0 / scale), *c0], p=[*scaled_geometry(g.vector(), scale), *d], **bounds)
        optimum = np.asarray(sol["x"]).ravel()[:3] * scale
        if solver.stats()["success"] and np.all(np.isfinite(optimum)):
            break
    else:
        return start, None
    inner, outer = start, optimum
    if _reachable(robot, optimum[None], wrist)[0]:
        inner = optimum
    else:
        for _ in range(AXIS_BISECTIONS):
            mid = 0.5 * (inner + outer)
            inner, outer = (mid, outer) if _reachable(robot, mid[None], wrist)[0] else (inner, mid)
    if sign * inner[axis] < sign * start[axis]:  # another, lesser local optimum
        return start, None
    return inner, abs(optimum[axis] - inner[axis])


#: The second start of _extreme, off the start point, in units of the robot's size.
EXTREME_NUDGE = np.array([6e-4, 4e-4, -1e-3])


def _refine_bounds(robot: Robot, wrist: int, extremes: FloatArray, step: float) -> tuple[FloatArray, FloatArray]:
    """The box of W+: each face moved from the most extreme of the given points of W+ to the
    extreme of W+ near it (_extreme). Returns (bounds 2x3, error 2x3): a face's error is how far
    beyond it the optimum lay, or `step` (the finest cells' size: the extreme lies in a cut cell)
    where the optimisation did not converge."""
    bounds, error = np.empty((2, 3)), np.zeros((2, 3))
    for side, sign in enumerate((-1, 1)):
        for axis in range(3):
            start = extremes[np.argmax(sign * extremes[:, axis])]
            if axis == 2 and side == 0 and start[2] == 0:  # the base plane: W+ ends there
                bounds[side, axis] = 0.0
                continue
            point, gap = _extreme(robot, wrist, start, axis, sign)
            bounds[side, axis], error[side, axis] = point[axis], step if gap is None else gap
    return bounds, error


def _layer_radii(good: NDArray[np.bool_], rho: FloatArray, h: float) -> FloatArray:
    """Per z layer, the largest disc radius about the axis whose grid cells have only good corners:
    the nearest bad point's radius less one cell diagonal."""
    nearest_bad = np.where(good, np.inf, rho[:, :, None]).min(axis=(0, 1))
    return nearest_bad - h * math.sqrt(2)


def _best_cylinder(radii: FloatArray, z: FloatArray) -> Cylinder | None:
    """The largest-volume cylinder over consecutive layers, each no wider than its layer allows."""
    best = None
    for k0 in range(len(z) - 1):
        r = np.minimum.accumulate(radii[k0:])
        volume = np.where(r > 0, np.pi * np.maximum(r, 0) ** 2 * (z[k0:] - z[k0]), 0.0)
        k = int(np.argmax(volume))
        if volume[k] > 0 and (best is None or volume[k] > best[0]):
            best = (volume[k], Cylinder(float(r[k]), float(z[k0]), float(z[k0 + k])))
    return None if best is None else best[1]


def cylinder_samples(cylinder: Cylinder, n_radial: int = 6, n_angle: int = 36, n_z: int = 41) -> FloatArray:
    """Points filling a cylinder and covering its surface, for checking it: (M, 3)."""
    radii = cylinder.radius * np.linspace(0.0, 1.0, n_radial)
    angles = np.linspace(0.0, 2 * np.pi, n_angle, endpoint=False)
    zs = np.linspace(cylinder.z_min, cylinder.z_max, n_z)
    R, A, Z = np.meshgrid(radii, angles, zs, indexing="ij")
    return np.column_stack([(R * np.cos(A)).ravel(), (R * np.sin(A)).ravel(), Z.ravel()])


def _failures(robot: Robot, P: FloatArray, wrist: int, elbow: ArrayLike, max_condition: float,
              reference: FloatArray | None = None) -> NDArray[np.bool_]:
    """Which sample points of a candidate cylinder are not usable: unreachable, κ > K, near a
    singularity, or on the other side of a singular surface than `reference` (a point; default the
    first of P)."""
    m = measures(robot, P if reference is None else np.vstack([reference, P]), wrist, elbow)
    bad = ~m.reachable | ~(m.kappa <= max_condition)
    for kind in KINDS:
        value = m.measure(kind)
        bad |= ~(np.abs(value) >= NEAR_SINGULAR) | (np.sign(value) != np.sign(value[0]))
    return bad if reference is None else bad[1:]


def _ray_limits(robot: Robot, wrist: int, elbow: ArrayLike, max_condition: float, angle: FloatArray, z: FloatArray,
                lo: FloatArray, hi: FloatArray, reference: FloatArray) -> FloatArray:
    """Along the rays from the axis at heights z in directions `angle` ((n,) each), the radius at which
    each first leaves the usable set: bisection (CYLINDER_BISECTIONS steps) between lo (taken as
    usable) and hi; hi itself where that is usable (the search's limit)."""
    def bad(rho: FloatArray) -> NDArray[np.bool_]:
        P = np.column_stack([rho * np.cos(angle), rho * np.sin(angle), z])
        return _failures(robot, P, wrist, elbow, max_condition, reference)

    edge = bad(hi)
    a, b = lo.copy(), hi.copy()
    for _ in range(CYLINDER_BISECTIONS):
        mid = 0.5 * (a + b)
        out = bad(mid) & edge
        a, b = np.where(out, a, mid), np.where(out, mid, b)
    return np.where(edge, a, hi)


#: Directions of the rays that refine the usable cylinder, and bisection steps along each.
CYLINDER_RAYS = 120
CYLINDER_BISECTIONS = 14


def _checked_cylinder(robot: Robot, wrist: int, elbow: ArrayLike, max_condition: float, radii: FloatArray,
                      z: FloatArray, narrow: Callable[[FloatArray], FloatArray], reference: FloatArray | None = None
                      ) -> Cylinder | None:
    """The largest-volume cylinder within the layer radii (at heights z), checked on samples between
    the layers; the layers of a failing sample p are narrowed to narrow(P) (the failing samples, (M, 3)),
    until every sample passes. None if none does."""
    dz = z[1] - z[0]
    for _ in range(CYLINDER_CHECKS):
        cylinder = _best_cylinder(radii, z)
        if cylinder is None:
            return None
        P = cylinder_samples(cylinder, n_z=2 * int(round((cylinder.z_max - cylinder.z_min) / dz)) + 1)
        bad = _failures(robot, P, wrist, elbow, max_condition, reference)
        if not bad.any():
            return cylinder
        for p, r in zip(P[bad], narrow(P[bad])):
            layer = int(np.floor((p[2] - z[0]) / dz))
            radii[layer:layer + 2] = np.minimum(radii[layer:layer + 2], r)
    return None


def _usable_cylinder(robot: Robot, wrist: int, elbow: ArrayLike, max_condition: float, u: FloatArray, v: FloatArray,
                     z: FloatArray, h: float, good: NDArray[np.bool_]) -> tuple[Cylinder | None, float | None]:
    """The largest-volume usable cylinder and an estimate of its volume's error.

    First on the grid: per layer, the nearest unusable grid point's radius less a cell diagonal, a
    cylinder whose every cell has usable corners, checked on samples between the grid points.
    That margin costs about a cell in radius (15 % of the volume at the default resolution), so the
    layers' radii are then refined on the rays of _layer_limits at half the grid's step in z, from
    that grid radius (usable) to the nearest unusable grid point's radius plus a cell diagonal,
    and the best cylinder over them checked again. Its error estimate is the change of its volume
    from the same search on every other ray and height, plus what its ends' heights, h/2 apart,
    can leave out."""
    U, V = np.meshgrid(u, v, indexing="ij")
    rho = np.hypot(U, V)
    radii = _layer_radii(good, rho, h)
    coarse = _checked_cylinder(robot, wrist, elbow, max_condition, radii.copy(), z,
                               lambda P: np.hypot(P[:, 0], P[:, 1]) - h * math.sqrt(2))
    if coarse is None:
        return None, None
    reference = np.array([0.0, 0.0, 0.5 * (coarse.z_min + coarse.z_max)])
    layer_lo = np.maximum(radii, 0.0)
    layer_hi = np.minimum(radii + h * math.sqrt(2), rho.max()) + h * math.sqrt(2)
    zs = z[0] + 0.5 * h * np.arange(2 * len(z) - 1)
    lo, hi = np.empty(len(zs)), np.empty(len(zs))
    lo[::2], lo[1::2] = layer_lo, np.minimum(layer_lo[:-1], layer_lo[1:])
    hi[::2], hi[1::2] = layer_hi, np.maximum(layer_hi[:-1], layer_hi[1:])
    # Rays only at heights next to a usable disc of the grid: elsewhere the search has no start.
    near = np.flatnonzero(np.convolve(lo > 0, np.ones(3), "same") > 0)
    angles = 2 * np.pi * np.arange(CYLINDER_RAYS) / CYLINDER_RAYS
    limits = np.zeros((len(zs), CYLINDER_RAYS))
    rows, cols = np.repeat(near, CYLINDER_RAYS), np.tile(np.arange(CYLINDER_RAYS), len(near))
    limits[rows, cols] = _ray_limits(robot, wrist, elbow, max_condition, angles[cols], zs[rows], lo[rows], hi[rows],
                                     reference)

    def narrow(P: FloatArray) -> FloatArray:  # a sample between the rays: its own ray's limit, from the axis
        return _ray_limits(robot, wrist, elbow, max_condition, np.arctan2(P[:, 1], P[:, 0]), P[:, 2],
                           np.zeros(len(P)), np.hypot(P[:, 0], P[:, 1]), reference)

    fine = _checked_cylinder(robot, wrist, elbow, max_condition, limits.min(axis=1), zs, narrow, reference)
    half = _checked_cylinder(robot, wrist, elbow, max_condition, limits[::2, ::2].min(axis=1), zs[::2], narrow,
                             reference)
    if fine is None or fine.volume < coarse.volume:  # the grid's cylinder, which errs by about its margin
        return coarse, math.pi * ((coarse.radius + h * math.sqrt(2)) ** 2 - coarse.radius ** 2) \
            * (coarse.z_max - coarse.z_min)
    # Its ends lie on heights h/2 apart: each may be up to that short of the best.
    return fine, abs(fine.volume - (half or coarse).volume) + math.pi * fine.radius ** 2 * h


#: Rounds of checking and narrowing the usable cylinder before giving up on it.
CYLINDER_CHECKS = 20


def workspace(robot: Robot, wrist: int = 1, elbow: ArrayLike = (1, 1, 1), resolution: int = defaults.WORKSPACE_RESOLUTION,
              max_condition: float = defaults.MAX_CONDITION, levels: int = defaults.WORKSPACE_LEVELS,
              progress: Progress | None = None, threads: int | None = None) -> WorkspaceResult:
    """The reachable workspace W+ of the platform centre and its singularities and dexterity.

    Parameters
    ----------
    robot : Robot
        The robot.
    wrist : int
        +1 (cos θ3 ≥ 0, the thesis's) or -1: decides reachability.
    elbow : array_like, shape (3,)
        The sign of each leg's elbow, for the Jacobian.
    resolution : int
        Grid points along the longest side of the box that contains W+ (cubic cells), at least
        MIN_RESOLUTION and within the memory available.
    max_condition : float
        The bound K ≥ 1 on κ for the usable cylinder.
    levels : int
        Boundary refinements (cut cells split in eight each time), >= 1.
    progress : Progress, optional
        Told of the grid's layers and the refinements (default: the current one).
    threads : int, optional
        Threads to use (default RRRT_THREADS, else every CPU).

    Returns
    -------
    WorkspaceResult
        With these fields among others:
        - volume: W+'s volume (robot unit³) after the last refinement; volume_error: the larger of its
          change in the last level, |V_L − V_{L−1}|, and its change from the same count on a grid of
          half the resolution; each bounds the error its refinement leaves when it at least halves it;
        - bounds: the box of W+, each face the extreme of W+ found by IPOPT from the grid's most extreme
          point, drawn back into W+ (the runtime's reach test) by bisection: W+ reaches every face;
          bounds_error: how far W+ may reach beyond each face (see _refine_bounds);
        - z_axis (by bisection along the axis); the grid points of W+ with κ, the measures
          and the singular points of each kind (KINDS; `singular_mask`);
        - gci: ∫(1/κ)dV / ∫dV with corner averages of 1/κ per cell, cut cells weighted by their
          refined inside volume; gci_error: its change from the half-resolution grid (it errs by
          O(step²), so the change bounds the error once the grid resolves W+); condition: min,
          median, max of κ over the grid points of W+;
        - cylinder: the usable workspace, the upright cylinder about the base axis of largest volume
          in W+ with κ ≤ K and no measure below NEAR_SINGULAR or changing sign: every grid cell it
          touches has only such corners, and samples between the grid points are checked (a failing
          one narrows it), then refined along rays from the axis (_usable_cylinder); None if there is
          none; cylinder_error: an estimate of its volume's error.

    Raises
    ------
    UnreachableError
        If no grid point is in W+.
    InputError
        If an argument is malformed, or the grid would not fit in memory or its refined cells
        underflow double precision.
    """
    instance("robot", robot, Robot)
    branch = _branch(wrist, elbow)
    elbow = tuple(int(e) for e in branch[0])
    _check_resolution(robot, resolution)
    max_condition = _check_condition(max_condition)
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 1:
        raise InputError(f"refinement levels must be an integer >= 1, got {levels!r}")
    u, v, z, h = _box(robot, int(resolution))
    if (h / 2 ** levels) ** 3 < MIN_CELL_VOLUME:
        raise InputError(f"the robot's size {robot.geometry.scale:g} makes the refined cells' volume "
                         f"({h / 2 ** levels:g})³ underflow double precision; expected lengths in a larger unit")
    layers = max(1, CHUNK // (len(u) * len(v)))
    with resolve(progress).start("workspace", -(-len(z) // layers) + levels + 3, "stage") as bar:
        return _workspace(robot, wrist, elbow, resolution, max_condition, levels, threads, u, v, z, h,
                          lambda message: bar.update(1, message))


def _workspace(robot: Robot, wrist: int, elbow: tuple[int, ...], resolution: int, max_condition: float, levels: int,
               threads: int | None, u: FloatArray, v: FloatArray, z: FloatArray, h: float, report: Report
               ) -> WorkspaceResult:
    """workspace() on the box's grid u, v, z of step h; `report(message)` after each stage."""
    inside, fields = _evaluate_grid(robot, u, v, z, wrist, elbow, threads, report)
    if not inside.any():
        raise UnreachableError(
            f"the workspace W+ is empty: no point of the {len(u)} x {len(v)} x {len(z)} grid (step {h:.6g}) "
            f"above the base is reached by every leg with wrist {'+' if wrist > 0 else '-'}; expected "
            "link lengths that let the three legs meet")
    origin = np.array([u[0], v[0], z[0]])
    volumes, per_cell, inner, boundary = _refine(robot, wrist, origin, h, inside, levels, threads, report)
    # The same count on a grid of half the resolution: W+ has slivers thinner than a cell (near
    # |y_k| = L3 the folded-leg hole shrinks to nothing) that a grid misses, by O(step²).
    # The GCI's estimate too: with cells that are large against W+'s thickness its corner averages
    # err by O(step²) (a W+ a few cells thick errs by 15 % at the default resolution).
    cu, cv, cz, ch = _box(robot, -(-int(resolution) // 2))
    coarse_inside, coarse_fields = _evaluate_grid(robot, cu, cv, cz, wrist, elbow, threads, lambda message: None)
    coarse_volumes, coarse_per_cell = _refine(robot, wrist, np.array([cu[0], cv[0], cz[0]]), ch, coarse_inside,
                                              levels, threads, lambda message: None)[:2]
    coarse = coarse_volumes[-1]
    coarse_gci = _gci(coarse_inside, coarse_fields["kappa"], coarse_per_cell, coarse) if coarse > 0 else 0.0
    report("volume on the half-resolution grid")
    z_axis = _axis_range(robot, wrist, z[-1])
    report("base axis")
    # The extremes of W+ lie in the finest cut cells, on the base plane, or at the axis's ends.
    axis_ends = np.column_stack([np.zeros(2), np.zeros(2), z_axis])
    extremes = np.concatenate([inner, _grid_points(u, v, z[:1])[inside[:, :, 0].ravel()],
                               axis_ends[np.isfinite(z_axis)]])
    bounds, bounds_error = _refine_bounds(robot, wrist, extremes, h / 2 ** levels * math.sqrt(3))

    kappa = fields["kappa"]
    singular = np.stack([singular_mask(inside, fields[kind]) for kind in KINDS])
    volume = volumes[-1]
    gci = _gci(inside, kappa, per_cell, volume)
    values = kappa[inside]
    condition = np.array([values.min(), np.median(values), values.max()])
    usable = inside & (kappa <= max_condition) & ~singular.any(axis=0)
    cylinder, cylinder_error = _usable_cylinder(robot, wrist, elbow, max_condition, u, v, z, h, usable)
    report("usable cylinder")
    return WorkspaceResult(
        robot=robot, wrist=int(wrist), elbow=elbow, resolution=int(resolution), max_condition=max_condition,
        levels=int(levels), u=u, v=v, z=z, step=h, inside=inside, kappa=kappa, inverse=fields["inverse"],
        direct=fields["direct"], constraint=fields["constraint"], singular=singular, usable=usable,
        volume=volume, volume_error=max(abs(volume - volumes[-2]), abs(volume - coarse)), bounds=bounds,
        bounds_error=bounds_error, z_axis=z_axis, gci=gci,
        gci_error=abs(gci - coarse_gci),
        condition=condition, cylinder=cylinder, cylinder_error=cylinder_error, boundary=boundary)
