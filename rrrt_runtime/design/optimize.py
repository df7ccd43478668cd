"""Energy-optimal design: gradient-based optimisation of link lengths with IPOPT (spec §7).

The objective is an energy metric of the drives, integrated along one or several trajectories by
the trapezoidal rule, as a CasADi expression of the design parameters; derivatives come from
CasADi through the whole model (IK, joint motion, Newton–Euler, closed-chain solve).

Non-smooth metrics are reformulated exactly with epigraph slacks: `positive` minimises Σ w_i s_ik
subject to s_ik ≥ P_ik, s_ik ≥ 0 (so s_ik = max(P_ik, 0) at the optimum); `absolute` uses
s_ik ≥ ±P_ik; `bus` one slack per sample, s_i ≥ Σ_k P_ik, s_i ≥ 0. `net` and `quadratic` are smooth.

Feasibility (every sample reachable by every leg, away from the singular stretched or folded leg
and from |y_k| = L3) is a constraint, never a penalty: per sample and leg
cos²θ2 ≤ (1 − δ)² and y_k² ≤ (L3_k − δ_y)², and the parallel-singularity measures (|det| of the
legs' unit force directions and of the Hooke axes) ≥ a margin; optionally |τ| ≤ τ_max and a bound
on the Frobenius condition number ||J||_F ||J⁻¹||_F (an upper bound of the 2-norm one) of θ̇1 = J ṗ.

The problem is assembled from pieces (objectives.py): one objective, the margins' constraints and
any further ones; the solver here only stacks what they build. With `compiled`, IPOPT runs instead
through the problem's compiled design kernel on a smaller NLP with the same optimum (design_kernel.py).
"""
import dataclasses
import hashlib
import numbers
import pickle
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import cache, cached_property, partial
from types import FrameType
from typing import TYPE_CHECKING, Any, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rrrt_runtime._generated.layout import GEOMETRY, JOINT_COUNT, LEGS, LINKS

from ..analysis.workspace import Box, Cylinder, parse_region
from ..compute.batch import Batch, differentiable
from ..core import defaults
from ..core.errors import (
    ConvergenceError,
    InputError,
    UnreachableError,
    choice,
    describe,
    finite_array,
    finite_number,
    flag,
    instance,
)
from ..core.progress import Bar, Progress, resolve
from ..core.tolerances import ACTIVE_TOL, FEASIBILITY_TOL, FLAT_METRIC_TOL
from ..core.types import FloatArray, Symbolic
from ..model.drives import DRIVE_NAMES, drive_vector, motor_outputs, motor_side
from ..model.dynamics import DEFAULT_BRANCH, inverse_dynamics_function, parameter_vector
from ..model.energy import DEFAULT_METRIC, METRICS, trapezoid_weights
from ..model.kinematics import as_branch
from ..model.robot import (L3_ENTRIES, LENGTHS, SHAPES, Drive, Robot, geometry_fields, leg_slice, section_slices_of,
                           section_vector)
from ..model.trajectory import Trajectory
from .objectives import (
    CONSTRAINTS,
    NEEDS_DRIVE,
    NEEDS_REGION,
    ConstraintPiece,
    OBJECTIVES,
    REGION_METRICS,
    Block,
    Margins,
    ObjectivePiece,
    Ratings,
    RegionCoverage,
    Size,
    TubeWall,
    require_drive,
    scan_status,
)

if TYPE_CHECKING:  # imported where a compiled solve is asked for
    from .design_kernel import KernelSolve

#: Design parameters and the entries of the geometry vector (GEOMETRY) they set: a length by its
#: name (L1, ..., r) sets it on every leg, name_k on leg k only. gear_ratio (the drive's, every
#: leg) sets none: it needs a robot with a [drive]. The legs' angles phi_k are not design parameters.
def _length_parameters() -> dict[str, tuple[int, ...]]:
    out = {}
    for name in LENGTHS:
        out[name] = tuple(range(leg_slice(name).start, leg_slice(name).stop))
        out.update({f"{name}_{k + 1}": (GEOMETRY.index(f"{name}_{k + 1}"),) for k in range(LEGS)})
    return out


PARAMETERS = {**_length_parameters(), "gear_ratio": ()}
#: Section dimensions as design parameters, `{shape}_{dimension}_{link}` (robot.SHAPES; the same
#: section on every leg) -> (link index, shape, index of the dimension): they set no geometry entry
#: but the robot's sections, hence its section-derived inertial data and its stresses.
SECTION_PARAMETERS = {f"{shape}_{dim}_{link}": (link - 1, shape, i) for shape, dims in SHAPES.items()
                      for i, dim in enumerate(dims) for link in (1, 2, 3)}
PARAMETERS.update({name: () for name in SECTION_PARAMETERS})


@dataclass(frozen=True)
class DesignProblem:
    """A design problem: the design space (the robot, the design parameters with their bounds:
    DesignSpace), the trajectories, the objectives and the constraints (margins and bounds).

    `metric` names the objective (OBJECTIVES), or is a tuple of names for several (a Pareto front's);
    optimize, evaluate and grid_search minimise a problem of one. `DesignProblem.over(space, ...)`
    builds a problem on a given space.
    """

    robot: Robot
    trajectories: tuple[Trajectory, ...]
    parameters: tuple[str, ...] = defaults.DESIGN_PARAMETERS
    lower: tuple[float, ...] = (defaults.DESIGN_LOWER,)
    upper: tuple[float, ...] = (defaults.DESIGN_UPPER,)
    metric: str | tuple[str, ...] = DEFAULT_METRIC
    margins: Margins = field(default_factory=Margins)
    branch: np.ndarray = field(default_factory=lambda: DEFAULT_BRANCH)
    constraints: tuple[ConstraintPiece, ...] = ()  # further constraint pieces (objectives.py) beside the margins' ones
    region: Cylinder | Box | str | None = None  # a workspace.Cylinder or Box every sample of which the design must cover
    region_spacing: float = defaults.REGION_SPACING  # its samples' spacing (Cylinder.samples, Box.samples)
    #: the robot, parameters and bounds as a DesignSpace (set here)
    space: "DesignSpace" = field(init=False, repr=False)

    def __post_init__(self) -> None:
        instance("robot", self.robot, Robot)
        self._normalise()
        self.robot.require_inertial()
        drive, friction = self.robot.drive, self.robot.friction
        if "gear_ratio" in self.parameters or set(self.metrics) & NEEDS_DRIVE:
            require_drive(self.robot)
        if self.margins.ratings:
            Ratings().check(self)
        self.robot.explicit_friction("the design optimisation (its NLP would need the fixed point inside)")
        for metric in self.metrics:
            if metric in NEEDS_REGION and self.region is None:
                raise InputError(f"the metric '{metric}' is a property of a region: give one")
            if not self.trajectories and OBJECTIVES[metric].needs_drives:
                what = "energy metric" if metric in METRICS else "metric"
                raise InputError(f"the {what} '{metric}' is taken along trajectories: it needs at least one trajectory")
        object.__setattr__(self, "space", DesignSpace(self.robot, self.parameters, self.lower, self.upper))
        for piece in self.constraints:  # a piece that needs something of the robot says so up front
            piece.check(self)
        self.objectives  # so does an objective (frequency needs the stiffness, cost a catalogue drive)
        object.__setattr__(self, "branch", as_branch(self.branch))
        # y² ≤ (L3 − δ_y)² is the margin only while L3 > δ_y: every L3 in the box must exceed it.
        smallest = self.robot.geometry.vector()[L3_ENTRIES].copy()
        first, stop = L3_ENTRIES.start, L3_ENTRIES.stop
        for name, lo in zip(self.parameters, self.lower):
            smallest[[i - first for i in PARAMETERS[name] if first <= i < stop]] = lo
        if not np.all(smallest > self.margins.y):
            raise InputError(f"every L3 in the range must exceed the y margin {self.margins.y:g}; "
                             f"the smallest is {smallest.min():g}")
        self.region_coverage  # sampled now: a region below the base or too finely sampled fails here

    def _normalise(self) -> None:
        """Every field of the type it is used as: a lone trajectory, parameter name, bound or piece
        stands for a one-element tuple, a region may be given as parse_region's text."""
        several = partial(_several, self)
        several("trajectories", Trajectory, "a Trajectory")
        _several_parameters(self)
        several("constraints", ConstraintPiece,
                "a constraint piece (" + ", ".join(c.__name__ for c in CONSTRAINTS) + ", or a ConstraintPiece of yours)")
        if not isinstance(self.metric, str):
            several("metric", str, "a metric's name (a str)")
            if not self.metric:
                raise InputError("metric must name at least one objective")
            if len(set(self.metric)) < len(self.metric):
                raise InputError(f"metric names an objective twice: {', '.join(self.metric)}")
        for metric in self.metrics:
            choice("metric", metric, OBJECTIVES)
        instance("margins", self.margins, Margins)
        if isinstance(self.region, str):
            object.__setattr__(self, "region", parse_region(self.region))
        if self.region is not None:
            instance("region", self.region, (Cylinder, Box))
        object.__setattr__(self, "region_spacing", finite_number("region spacing", self.region_spacing))

    @classmethod
    def over(cls, space: "DesignSpace", trajectories: tuple[Trajectory, ...], **problem: Any) -> "DesignProblem":
        """The problem on design space `space` along `trajectories`; `problem`: the other fields (metric,
        margins, constraints, region, ...)."""
        instance("space", space, DesignSpace)
        return cls(space.robot, trajectories, space.parameters, space.lower, space.upper, **problem)

    @property
    def metrics(self) -> tuple[str, ...]:
        """The names of the objectives, in order (one for a single objective)."""
        return (self.metric,) if isinstance(self.metric, str) else self.metric

    @property
    def objectives(self) -> tuple[ObjectivePiece, ...]:
        """The objective pieces (objectives.ObjectivePiece) the metrics name, in order."""
        return tuple(OBJECTIVES[metric].of(metric, self) for metric in self.metrics)

    @property
    def objective(self) -> ObjectivePiece:
        """The one objective piece of a single-objective problem; InputError for several."""
        if len(self.metrics) > 1:
            raise InputError(f"this problem has {len(self.metrics)} objectives ({', '.join(self.metrics)}); "
                             "optimize, evaluate and grid_search minimise one: expected a problem of one metric")
        return self.objectives[0]

    @cached_property
    def region_coverage(self) -> RegionCoverage | None:
        """The region's constraint piece (objectives.RegionCoverage), None without a region."""
        if self.region is None:
            return None
        assert not isinstance(self.region, str)  # parsed by _normalise
        return RegionCoverage(self.region, self.region_spacing, self.margins)

    @property
    def constraint_pieces(self) -> tuple[ConstraintPiece, ...]:
        """Every constraint g ≤ 0 of the problem: the margins' on the trajectories' samples (if any),
        the region's, the sections' and the further ones."""
        region = () if self.region_coverage is None else (self.region_coverage,)
        return (*(self.margins.pieces() if self.trajectories else ()), *region, *self.space.section_pieces,
                *self.constraints)

    def describe_constraints(self) -> str:
        """The constraints in words, for messages."""
        return "; ".join(piece.describe() for piece in self.constraint_pieces)

    @property
    def notes(self) -> tuple[str, ...]:
        """Facts about the problem that a reader of its optimum needs."""
        if {"R", "r"} <= set(self.parameters):
            # The legs see only x_k's offset r − R (spec §3); the Hooke moment μ_k u_k is normal to
            # every joint axis it could load (u_k ⊥ joints 1, 2, 5 and 3, 4), so τ ignores the arms r.
            return ("R and r enter the model only through R − r (kinematics, torques and every constraint), "
                    "so each design with the same R − r is as good: the optimum is a segment of the box, and the "
                    "design reported one point of it",)
        return ()

    def dynamics_inputs(self, geom: Any, dims: Any = None) -> list[Any]:
        """The inputs of torque_function after p, pd, pdd, for design geometry `geom` and sections `dims`
        (section_dims; default the robot's)."""
        return dynamics_inputs(self.robot, parameter_vector(self.robot, geom, dims), self.branch)

    @cached_property
    def samples(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """All trajectories' samples stacked (p, pd, pdd: n x 3), with each trajectory's trapezoid
        weights (n): what every design is evaluated on."""
        t = self.trajectories
        if not t:  # a problem of a region alone
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        return (np.concatenate([tr.p for tr in t]), np.concatenate([tr.pd for tr in t]),
                np.concatenate([tr.pdd for tr in t]), np.concatenate([trapezoid_weights(tr.t) for tr in t]))

    # The space's API, as the problem has always offered it.
    start = property(lambda self: self.space.start, doc="DesignSpace.start")
    section_pieces = property(lambda self: self.space.section_pieces, doc="DesignSpace.section_pieces")

    @overload
    def geometry(self, x: Symbolic) -> Symbolic: ...
    @overload
    def geometry(self, x: ArrayLike) -> FloatArray: ...
    def geometry(self, x: Any) -> Any:
        """DesignSpace.geometry."""
        return self.space.geometry(x)

    @overload
    def section_dims(self, x: Symbolic) -> Symbolic: ...
    @overload
    def section_dims(self, x: ArrayLike) -> FloatArray: ...
    def section_dims(self, x: Any) -> Any:
        """DesignSpace.section_dims."""
        return self.space.section_dims(x)

    @overload
    def drive(self, x: Symbolic) -> Symbolic | None: ...
    @overload
    def drive(self, x: ArrayLike) -> FloatArray | None: ...
    def drive(self, x: Any) -> Any:
        """DesignSpace.drive."""
        return self.space.drive(x)

    def drive_at(self, x: ArrayLike) -> Drive | None:
        """DesignSpace.drive_at."""
        return self.space.drive_at(x)

    def robot_at(self, x: ArrayLike) -> Robot:
        """DesignSpace.robot_at."""
        return self.space.robot_at(x)


def _several(obj: object, name: str, kind: type | tuple[type, ...], what: str) -> None:
    """Field `name` of frozen `obj` as a tuple of `kind`: a lone one stands for a one-element tuple."""
    value = getattr(obj, name)
    if isinstance(value, np.ndarray) and value.ndim == 1:  # e.g. bounds as an array
        value = value.tolist()
    if isinstance(value, kind):
        value = (value,)
    if not isinstance(value, (tuple, list)) or not all(isinstance(v, kind) for v in value):
        raise InputError(f"{name} must be {what} or a tuple of them, got {describe(value)}")
    object.__setattr__(obj, name, tuple(value))


def _several_parameters(obj: "DesignSpace | DesignProblem") -> None:
    """The parameters, lower and upper fields of `obj` (a DesignSpace or DesignProblem) as tuples."""
    _several(obj, "parameters", str, "a design parameter's name (a str)")
    _several(obj, "lower", numbers.Real, "a number")
    _several(obj, "upper", numbers.Real, "a number")


@dataclass(frozen=True)
class DesignSpace:
    """The design space: the design parameters of `robot` (PARAMETERS) with their bounds, and how a
    design x (one value per parameter, numeric or symbolic) sets the robot's geometry, sections and
    drive."""

    robot: Robot
    parameters: tuple[str, ...] = defaults.DESIGN_PARAMETERS
    lower: tuple[float, ...] = (defaults.DESIGN_LOWER,)
    upper: tuple[float, ...] = (defaults.DESIGN_UPPER,)
    #: TubeWall pieces where the bounds allow a tube's inner diameter to reach its outer one (set here)
    section_pieces: tuple[TubeWall, ...] = field(init=False, default=(), repr=False)

    def __post_init__(self) -> None:
        instance("robot", self.robot, Robot)
        _several_parameters(self)
        if "gear_ratio" in self.parameters:
            require_drive(self.robot)
        if not self.parameters:
            raise InputError("at least one design parameter is needed")
        for name in self.parameters:
            if name not in PARAMETERS:
                raise InputError(f"unknown design parameter '{name}'; expected one of {', '.join(PARAMETERS)}")
        used = [i for name in self.parameters for i in PARAMETERS[name]]
        if len(used) != len(set(used)):
            raise InputError(f"design parameters {', '.join(self.parameters)} set the same length twice")
        for name in ("lower", "upper"):
            finite_array(f"{name} bounds", getattr(self, name), (None,))  # numbers, in a sequence
        if not (len(self.lower) == len(self.upper) == len(self.parameters)):
            raise InputError("give one lower and one upper bound per design parameter")
        for name, lo, hi in zip(self.parameters, self.lower, self.upper):
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
                raise InputError(f"bounds of {name} must satisfy 0 < lower < upper, got [{lo}, {hi}]")
        self._check_sections()

    def _check_sections(self) -> None:
        """Section parameters name dimensions the robot's sections have, and some design in the box is a
        valid section (a tube's inner diameter below its outer one; where the bounds also allow others, a
        TubeWall constraint keeps the tube a tube); a per-leg L3 keeps link3's mass."""
        robot = self.robot
        for j, link in enumerate(LINKS):
            derived = robot.given_inertial is not None and robot.given_inertial[j][0] is None
            per_leg = [f"L{j + 1}_{k + 1}" for k in range(LEGS) if f"L{j + 1}_{k + 1}" in self.parameters]
            if derived and per_leg:
                raise InputError(f"robot '{robot.name}': {link}'s mass follows from its section, which needs one "
                                 f"L{j + 1} on every leg, and {per_leg[0]} is one leg's; optimise L{j + 1} (all legs), "
                                 f"or give [masses] {link}")
        ranges = {}
        for name, lo, hi in zip(self.parameters, self.lower, self.upper):
            if name not in SECTION_PARAMETERS:
                continue
            link, shape, i = SECTION_PARAMETERS[name]
            if robot.sections is None:
                raise InputError(f"design parameter {name} is a section dimension, and robot '{robot.name}' has no "
                                 "[sections]", topic="no-sections")
            have = robot.sections[link].shape
            if have != shape:
                names = ", ".join(f"{have}_{d}_{link + 1}" for d in SHAPES[have])
                raise InputError(f"design parameter {name} needs a {shape} link {link + 1}; robot '{robot.name}' "
                                 f"has a {have} there, whose parameters are {names}")
            ranges[(link, i)] = (lo, hi)
        walls = []
        for link, section in enumerate(robot.sections or ()):
            if section.shape == "tube" and ((link, 0) in ranges or (link, 1) in ranges):
                outer = ranges.get((link, 0), (section.dims[0],) * 2)
                inner = ranges.get((link, 1), (section.dims[1],) * 2)
                if not inner[0] < outer[1] * (1 - 2 * defaults.MIN_TUBE_WALL):
                    raise InputError(f"link {link + 1}'s tube: no design in the bounds is a tube (inner diameter "
                                     f"from {inner[0]:g}, outer up to {outer[1]:g}; the wall must be at least "
                                     f"{100 * defaults.MIN_TUBE_WALL:g} % of the outer diameter)")
                if not inner[1] < outer[0] * (1 - 2 * defaults.MIN_TUBE_WALL):
                    walls.append(TubeWall(link))
        object.__setattr__(self, "section_pieces", tuple(walls))

    @property
    def start(self) -> FloatArray:
        """The robot's own design, clipped into the bounds."""
        g = self.robot.geometry.vector()

        def value(name: str) -> float:
            if name == "gear_ratio":
                assert self.robot.drive is not None  # __post_init__ refused a gear ratio without a drive
                return self.robot.drive.gear_ratio
            if name in SECTION_PARAMETERS:
                link, _, i = SECTION_PARAMETERS[name]
                assert self.robot.sections is not None  # _check_sections refused it without sections
                return self.robot.sections[link].dims[i]
            return g[PARAMETERS[name][0]]

        return np.clip([value(n) for n in self.parameters], self.lower, self.upper)

    @overload
    def drive(self, x: Symbolic) -> Symbolic | None: ...
    @overload
    def drive(self, x: ArrayLike) -> FloatArray | None: ...
    def drive(self, x: Any) -> Any:
        """The drive parameters (drives.DRIVE_NAMES) with a gear-ratio design parameter from x
        (numeric or symbolic); None for a robot without a drive."""
        if self.robot.drive is None:
            return None
        entries = list(drive_vector(self.robot.drive))
        if "gear_ratio" in self.parameters:
            entries[DRIVE_NAMES.index("gear_ratio")] = x[self.parameters.index("gear_ratio")]
        return ca.vertcat(*entries) if isinstance(x, (ca.SX, ca.MX)) else np.array(entries, dtype=float)

    @overload
    def section_dims(self, x: Symbolic) -> Symbolic: ...
    @overload
    def section_dims(self, x: ArrayLike) -> FloatArray: ...
    def section_dims(self, x: Any) -> Any:
        """The sections' dimensions (robot.section_vector) with the design's substituted (numeric or
        symbolic); empty for a robot without sections."""
        sections = self.robot.sections
        entries = [] if sections is None else list(section_vector(sections))
        if sections is not None:
            slices = section_slices_of(tuple(s.shape for s in sections))
            for j, name in enumerate(self.parameters):
                if name in SECTION_PARAMETERS:
                    link, _, i = SECTION_PARAMETERS[name]
                    entries[slices[link].start + i] = x[j]
        if isinstance(x, (ca.SX, ca.MX)):
            return ca.vertcat(*entries) if entries else ca.DM.zeros(0)
        return np.array(entries, dtype=float)

    def robot_at(self, x: ArrayLike) -> Robot:
        """The robot of design x (numeric): its lengths, sections and gear ratio."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        g = self.geometry(x)
        robot = self.robot.with_geometry(**geometry_fields(g))
        if robot.sections is not None:
            dims = self.section_dims(x)
            slices = section_slices_of(tuple(s.shape for s in robot.sections))
            robot = robot.with_sections(tuple(replace(s, dims=tuple(dims[sl]))
                                              for s, sl in zip(robot.sections, slices)))
        if robot.drive is not None:
            robot = replace(robot, drive=self.drive_at(x))
        return robot

    def drive_at(self, x: ArrayLike) -> Drive | None:
        """The robot's drive with the gear ratio of numeric design x (None for a robot without one)."""
        drive = self.drive(x)
        if self.robot.drive is None or drive is None:  # one without the other never
            return None
        return replace(self.robot.drive, gear_ratio=float(drive[DRIVE_NAMES.index("gear_ratio")]))

    @overload
    def geometry(self, x: Symbolic) -> Symbolic: ...
    @overload
    def geometry(self, x: ArrayLike) -> FloatArray: ...
    def geometry(self, x: Any) -> Any:
        """Geometry vector with the design parameters x substituted (numeric or symbolic)."""
        entries = list(self.robot.geometry.vector())
        for j, name in enumerate(self.parameters):
            for i in PARAMETERS[name]:
                entries[i] = x[j]
        return ca.vertcat(*entries) if isinstance(x, (ca.SX, ca.MX)) else np.array(entries, dtype=float)


def dynamics_inputs(robot: Robot, params: Any, branch: Any) -> list[Any]:
    """The inputs of torque_function(robot.friction is not None) after p, pd, pdd: params, branch and,
    with friction, its vector and a zero load (a load-dependent part is refused by the callers)."""
    args = [params, branch]
    if robot.friction is not None:
        args += [robot.friction.vector(), np.zeros((LEGS, JOINT_COUNT))]
    return args


@cache
def torque_function(friction: bool = False) -> ca.Function:
    """(p, pd, pdd, params, branch[, friction, load]) -> (tau, power, closure, qd1, qdd1): what energies,
    feasibility and the drives need (qd1, qdd1: the actuated joints' θ̇1, θ̈1)."""
    f = inverse_dynamics_function(friction)
    ins = f.sx_in()
    out = dict(zip(f.name_out(), f.call(ins)))
    values = [out["tau"], out["power"], out["closure"], out["qd"][:, 0], out["qdd"][:, 0]]
    return ca.Function("rrrt_torques_friction" if friction else "rrrt_torques", ins, values, f.name_in(),
                       ["tau", "power", "closure", "qd1", "qdd1"])


@dataclass(frozen=True)
class Evaluation:
    x: np.ndarray
    feasible: bool
    energy: float | None  # exact metric, None where infeasible
    per_trajectory: dict[str, dict[str, float]]  # name -> {metric: value}
    worst_margin: float  # max of the constraints g ≤ 0


@cache
def _torque_batch(friction: bool = False) -> Batch:
    return Batch(torque_function(friction), shared=("params", "branch", "friction", "load"))


def design_vector(problem: "DesignProblem", x: ArrayLike, what: str = "design") -> FloatArray:
    """x as a design of `problem`: one finite value per design parameter (a number for one), or InputError."""
    return finite_array(f"{what} ({', '.join(problem.parameters)})", [x] if np.ndim(x) == 0 else x,  # type: ignore[arg-type]  # a number: one
                        (len(problem.parameters),))


def evaluate(problem: "DesignProblem", x: ArrayLike) -> "Evaluation":
    """The exact metric at design x, or infeasible; numeric, through the compiled functions.

    Parameters
    ----------
    problem : DesignProblem
        The problem, of one objective.
    x : array_like, shape (n,)
        One value per design parameter (a number for one parameter).

    Returns
    -------
    Evaluation
        Whether x meets every constraint on every sample, the exact metric there (None where not)
        and its values per trajectory, and the largest constraint value g (≤ 0 feasible).

    Raises
    ------
    InputError
        If `problem` is not a DesignProblem of one objective, or x not one finite number per parameter.

    Examples
    --------
    >>> import rrrt_runtime as rrrt
    >>> problem = rrrt.DesignProblem(rrrt.preset("thesis-dynamics"), (rrrt.circle(samples=21),))
    >>> rrrt.evaluate(problem, [0.8]).feasible
    True
    """
    instance("problem", problem, DesignProblem)
    evaluation, _ = _evaluate(problem, design_vector(problem, x))
    assert evaluation is not None  # nothing screened
    return evaluation


def _evaluate(problem: "DesignProblem", x: FloatArray, screen: "Screen | None" = None
              ) -> tuple["Evaluation | None", "Screen | None"]:
    """(evaluate(problem, x), per lazy piece that needs the dynamics (by its index in
    problem.constraint_pieces) the samples where its blocks have their largest entries there, one per
    block (None without such pieces, or where they are not all finite)). With `screen` (such samples per
    piece), (None, None) as soon as a piece fails at its samples: those entries are among the full
    check's, so x is infeasible, and the rest is not evaluated (a scan's shortcut)."""
    d = Design(problem, x)
    # The kinematic constraints first: where they fail the dynamics is not defined.
    kinematic = [piece for piece in problem.constraint_pieces if not piece.needs_drives]
    worst = _worst([g for piece in kinematic for _, g, _ in piece.blocks(d)])
    pieces = problem.constraint_pieces
    if screen is not None and worst <= FEASIBILITY_TOL:
        if not _worst([g for i, columns in screen.items() for _, g, _ in pieces[i].blocks_at(d, columns)]
                      ) <= FEASIBILITY_TOL:
            return None, None
    largest = None
    if worst <= FEASIBILITY_TOL and (problem.objective.needs_drives or any(p.needs_drives for p in pieces)):
        # Non-finite dynamics (a parallel singularity on the path) is infeasible, never an energy.
        checks = [np.where(np.isfinite(d.drives["power"]), -1.0, np.inf)]
        blocks = {i: piece.blocks(d) for i, piece in enumerate(pieces) if piece.needs_drives}
        checks += [g for b in blocks.values() for _, g, _ in b]
        worst = max(worst, _worst(checks))
        lazy = {i: [np.asarray(g) for _, g, _ in b] for i, b in blocks.items() if pieces[i].lazy}
        if lazy and all(np.all(np.isfinite(g)) for values in lazy.values() for g in values):
            largest = {i: np.unique([np.unravel_index(np.argmax(g), g.shape)[1] for g in values])
                       for i, values in lazy.items()}
    if not worst <= FEASIBILITY_TOL:
        return Evaluation(x, False, None, {}, worst), largest
    value = problem.objective.value(d)
    return Evaluation(x, True, value.value, value.per_trajectory, worst), largest


#: Samples at which a scan tries lazy pieces first: per piece, by its index in DesignProblem.constraint_pieces.
Screen = dict[int, NDArray[np.intp]]


def _start(problem: "DesignProblem", x: ArrayLike) -> FloatArray:
    """A given start: a design within the problem's bounds, or InputError."""
    x = design_vector(problem, x, "start")
    outside = [f"{name} = {float(v)!r} outside [{float(lo)!r}, {float(hi)!r}]" for name, v, lo, hi in
               zip(problem.parameters, x, problem.lower, problem.upper) if not lo <= v <= hi]
    if outside:
        raise InputError(f"start {x.tolist()}: {'; '.join(outside)}; expected a start within the bounds")
    return x


def _worst(arrays: Sequence[ArrayLike]) -> float:
    """The largest constraint value; +inf if any is not finite (NaN must not pass as feasible)."""
    values = np.concatenate([np.ravel(a) for a in arrays])
    return float(values.max()) if np.all(np.isfinite(values)) else np.inf


@dataclass(frozen=True)
class GridPoint:
    value: float
    energy: float | None
    feasible: bool


def grid_search(problem: "DesignProblem", values: ArrayLike, progress: Progress | None = None) -> "list[GridPoint]":
    """The exact metric at each value of the single design parameter; infeasible points get None.

    Parameters
    ----------
    problem : DesignProblem
        The problem, of one design parameter and one objective.
    values : array_like, shape (m,)
        The parameter's values.
    progress : Progress or None
        Where the search reports (default core.progress.current()).

    Returns
    -------
    list of GridPoint
        Per value: the value, the exact metric (None where infeasible) and whether it is feasible.

    Raises
    ------
    InputError
        If the problem has more than one design parameter, or a value is not a finite number.
    """
    instance("problem", problem, DesignProblem)
    if len(problem.parameters) != 1:
        raise InputError("a grid search varies one design parameter")
    values = finite_array(f"grid values of {problem.parameters[0]}", values, (None,))
    points = []
    with resolve(progress).start(f"grid search of {problem.parameters[0]}", len(values), "design") as bar:
        for v in values:
            e = evaluate(problem, [v])
            points.append(GridPoint(float(v), e.energy, e.feasible))
            bar.update(1, f"{problem.parameters[0]} = {v:.6g}")
    return points


@dataclass(frozen=True)
class StartOutcome:
    """One IPOPT run: where it started and ended, how, and the exact metric where it ended."""

    x0: np.ndarray
    x: np.ndarray
    status: str  # IPOPT's return status
    success: bool  # IPOPT's own verdict: Solve_Succeeded or Solved_To_Acceptable_Level
    iterations: int
    seconds: float
    energy: float | None  # exact metric at x, None where x is infeasible

    @property
    def accepted(self) -> bool:
        """Converged to a feasible design."""
        return self.success and self.energy is not None


@dataclass(frozen=True)
class OptimizationResult:
    problem: DesignProblem
    x: np.ndarray
    energy: float  # exact metric at x
    objective: float  # the NLP's objective at x (equals energy for an exact reformulation)
    iterations: int  # IPOPT iterations of the start that gave x (0 for a scanned design)
    seconds: float
    start: Evaluation
    active: tuple[str, ...]  # names of the active bounds and constraints
    status: str  # IPOPT's status of the start that gave x, or SCANNED
    starts: tuple[StartOutcome, ...] = ()  # StartOutcome of every start run, in order
    unexplored: tuple[FloatArray, ...] = ()  # start designs left untried when the time or start budget ran out
    note: str | None = None  # why x is a scanned design and not an IPOPT optimum

    @property
    def from_scan(self) -> bool:
        return self.status == SCANNED

    @property
    def saved(self) -> float | None:
        """Energy saved against the starting design (None if that design is infeasible)."""
        return None if self.start.energy is None else self.start.energy - self.energy


@dataclass(frozen=True)
class RegionOutcome:
    """A region-covering optimum beside the problem without the region: the region's dexterity
    (RegionCoverage.dexterity), its parts' constraints (RegionCoverage.parts_report) and the links'
    size (L1 + L2 + mean L3, m) at the optimum; for an energy metric also the optimum without the
    region and the energy covering the region costs (None otherwise)."""

    dexterity: dict[str, float | None]
    parts: list[dict[str, Any]]
    size: float
    without: "OptimizationResult | None"
    cost: float | None


def region_outcome(problem: "DesignProblem", result: "OptimizationResult", progress: Progress | None = None,
                   **search: Any) -> RegionOutcome:
    """RegionOutcome of `result`, an optimum of `problem` (which has a region).

    Parameters
    ----------
    problem : DesignProblem
        The problem, with a region.
    result : OptimizationResult
        optimize's result on it.
    progress : Progress or None
        Where the search without the region reports (default core.progress.current()).
    search : Any
        optimize's time_budget and max_starts (keywords), for the search without the region.

    Returns
    -------
    RegionOutcome
        The region's dexterity and its parts' constraints at the optimum, the links' size and, for an
        energy metric, the optimum without the region and what covering the region costs.

    Raises
    ------
    InputError
        If `problem` or `result` is of the wrong type, or the problem has no region.
    """
    instance("problem", problem, DesignProblem)
    instance("result", result, OptimizationResult)
    d = Design(problem, result.x)
    coverage = problem.region_coverage
    if coverage is None:
        raise InputError("region_outcome reports on a problem with a region, and this one has none; expected "
                         "the problem and the result of optimize on it with region=...")
    without = cost = None
    if problem.metric not in REGION_METRICS:
        without = optimize(replace(problem, region=None), progress=progress, **search)
        cost = result.energy - without.energy
    return RegionOutcome(coverage.dexterity(d), coverage.parts_report(d), Size().value(d).value, without, cost)


class Design:
    """A design point and what the pieces (objectives.py) evaluate at it: symbolic (x an MX) for the
    NLP, numeric (x an array) through the compiled functions for checks."""

    def __init__(self, problem: DesignProblem, x: FloatArray | ca.MX | ca.SX, sample: Sequence[ca.SX] | None = None
                 ) -> None:
        # x and what follows from it: NumPy for a numeric design, CasADi for a symbolic one (`symbolic`
        # says which; the pieces read either alike)
        self.x: Any
        self.problem, self.x = problem, x
        self.symbolic = isinstance(x, (ca.MX, ca.SX))
        #: one symbolic sample (p, pd, pdd: 1 x 3 SX, x an SX) in place of the trajectories': the
        #: pieces' per-sample part, which design_kernel compiles
        self.per_sample = sample is not None
        self.geom: Any = problem.geometry(x)
        self.dims: Any = problem.section_dims(x)
        self.p: Any
        self.pd: Any
        self.pdd: Any
        self.weights: Any
        if sample is None:
            self.p, self.pd, self.pdd, w = problem.samples
            self.weights = ca.DM(w).T if self.symbolic else w[None, :]
        else:
            (self.p, self.pd, self.pdd), self.weights = sample, None
        self.n = self.p.shape[0]
        #: the robot's drive with the design's gear ratio (numeric designs; None without a drive)
        self.drive = None if self.symbolic else problem.drive_at(x)
        self._drives: dict[str, Any] | None = None

    @property
    def drives(self) -> dict[str, Any]:
        """tau, power (3 x n), closure (2 x n) along every sample and, for a robot with a drive,
        motor_torque, motor_speed and electrical_power (3 x n); rows legs."""
        if self._drives is None:
            self._drives = self._symbolic_drives() if self.symbolic else self._numeric_drives()
        return self._drives

    def _symbolic_drives(self) -> dict[str, Any]:
        problem = self.problem
        f = torque_function(problem.robot.friction is not None)
        f = f if self.per_sample else differentiable(f).map(self.n)
        tau, power, closure, qd1, qdd1 = f(self.p.T, self.pd.T, self.pdd.T,
                                           *problem.dynamics_inputs(self.geom, self.dims))
        out = {"tau": tau, "power": power, "closure": closure}
        drive = problem.drive(self.x)
        if drive is not None:
            out["motor_torque"], out["motor_speed"], _, out["electrical_power"] = motor_side(tau, qd1, qdd1, drive)
        return out

    def _numeric_drives(self) -> dict[str, FloatArray]:
        problem = self.problem
        tau, power, closure, qd1, qdd1 = _torque_batch(problem.robot.friction is not None)(
            self.p, self.pd, self.pdd, *problem.dynamics_inputs(self.geom, self.dims))
        out = {"tau": tau.T, "power": power.T, "closure": closure.T}
        if self.drive is not None:
            motor = motor_outputs(self.drive, tau, qd1, qdd1)
            out.update(motor_torque=motor.motor_torque.T, motor_speed=motor.motor_speed.T,
                       electrical_power=motor.electrical_power.T)
        return out


def energy_function(problem: "DesignProblem") -> ca.Function:
    """x -> (exact metric, its gradient by CasADi AD through the whole model)."""
    x = ca.MX.sym("x", len(problem.parameters))
    energy = problem.objective.exact(Design(problem, x))
    return ca.Function("rrrt_energy", [x], [energy, ca.gradient(energy, x)], ["x"], ["energy", "gradient"])


#: Where the lazy pieces' blocks enter the NLP: per lazy piece (by its index in
#: DesignProblem.constraint_pieces) a mask of its columns (samples) at which all its blocks enter.
Selection = dict[int, NDArray[np.bool_]]


def _nlp(problem: DesignProblem, selection: Selection | None = None
         ) -> tuple[dict[str, ca.MX], FloatArray, FloatArray, FloatArray, Callable[[FloatArray], FloatArray]]:
    """The NLP in variables z = [x, vec(slacks)]: its dict, bounds of z, constraint upper bounds and
    the slack start (numeric design -> slacks). Every constraint piece's blocks enter in full, but
    those of the pieces `selection` names, which enter at the samples it selects (those alone
    evaluated): the full NLP without it."""
    x = ca.MX.sym("x", len(problem.parameters))
    d = Design(problem, x)
    # The same feasibility as evaluate(): every constraint piece on every sample.
    g = []
    for i, piece in enumerate(problem.constraint_pieces):
        samples = None if selection is None else selection.get(i)
        if samples is None or samples.any():
            blocks = piece.blocks(d) if samples is None else piece.blocks_at(d, np.flatnonzero(samples))
            g += [ca.vec(expr) for _, expr, _ in blocks]
    form = problem.objective.nlp(d)
    g = ca.vertcat(*g, *(ca.vec(c) for c in form.constraints))
    lbz = np.concatenate([problem.lower, np.tile(form.slack_lower, form.slack.shape[1])])
    ubz = np.concatenate([problem.upper, np.full(form.slack.numel(), np.inf)])
    nlp = {"x": ca.vertcat(x, ca.vec(form.slack)), "f": form.objective, "g": g}
    return nlp, lbz, ubz, np.zeros(g.shape[0]), lambda x0: form.slack_start(Design(problem, x0))


def default_starts(problem: DesignProblem, samples: int = defaults.SCAN_SAMPLES, progress: Progress | None = None,
                   per_parameter: int = defaults.SCAN_POINTS_PER_PARAMETER) -> list[FloatArray]:
    """Start designs for IPOPT: the feasible points of a scan of the box, best first.

    One parameter: `samples` evenly spaced values (the thesis's own 0.1 m grid over [0.5, 1.5]
    by default); several: a seeded Latin-hypercube sample of `per_parameter` × n points. Energy
    landscapes here have several local minima (the thesis circle has two) and feasible windows
    a few per cent of the range wide (between parallel singularities), so a local solver needs
    this globalisation. The robot's own design is one of the scanned points.
    """
    return [e.x for e in _scan(problem, _candidates(problem, samples, per_parameter), progress)[0]]


def _candidates(problem: DesignProblem, samples: int = defaults.SCAN_SAMPLES,
                per_parameter: int = defaults.SCAN_POINTS_PER_PARAMETER) -> FloatArray:
    """default_starts' scan of the box (without the robot's own design)."""
    lo, hi = np.asarray(problem.lower), np.asarray(problem.upper)
    n = len(lo)
    if n == 1:
        return np.linspace(lo, hi, samples)
    rng = np.random.default_rng(0)
    m = per_parameter * n
    cells = np.stack([rng.permutation(m) for _ in range(n)], 1)
    return lo + (cells + rng.random((m, n))) / m * (hi - lo)


@dataclass(frozen=True)
class _Scanned:
    """A scanned design and its exact metric."""

    x: np.ndarray
    energy: float


def _energies(problem: DesignProblem, designs: FloatArray, progress: Progress | None = None) -> FloatArray:
    """The exact metric at each of `designs`, +inf where one is infeasible (evaluate, one by one)."""
    out = np.full(len(designs), np.inf)
    # Lazy pieces that need the dynamics are tried first at the samples where they were largest at the
    # first design that reached them: most designs that fail them fail there (the others are
    # evaluated in full).
    screen = None
    with resolve(progress).start("scan of the box", len(designs), "design") as bar:
        for i, x in enumerate(designs):
            e, largest = _evaluate(problem, design_vector(problem, x), screen)
            if e is not None and e.feasible:
                out[i] = e.energy
            screen = largest if screen is None else screen
            bar.update(1, scan_status(out[:i + 1]))
    return out


def _scan(problem: DesignProblem, candidates: FloatArray, progress: Progress | None = None,
          energies: Callable[[FloatArray, Progress | None], FloatArray] | None = None) -> tuple[list[_Scanned], int]:
    """The robot's own design and `candidates` scored by `energies(designs, progress)` (default
    _energies): (the feasible ones (_Scanned), one per valley first (the designs no feasible
    design within SCAN_VALLEY of each range improves on, best first) and then the others, best
    first; the number of valleys)."""
    designs = np.vstack([problem.start[None], candidates])
    energy = (energies or partial(_energies, problem))(designs, progress)
    order = [i for i in np.argsort(energy, kind="stable") if np.isfinite(energy[i])]
    if not order:
        return [], 0
    scored = [_Scanned(designs[i], float(energy[i])) for i in order]
    span = np.asarray(problem.upper) - np.asarray(problem.lower)
    X = designs[order] / span
    # scored is best first: a design is a valley's minimum if no better one lies within SCAN_VALLEY
    near = np.max(np.abs(X[:, None, :] - X[None, :, :]), axis=2) <= defaults.SCAN_VALLEY
    minimum = [not near[i, :i].any() for i in range(len(scored))]
    ordered = [e for e, m in zip(scored, minimum) if m] + [e for e, m in zip(scored, minimum) if not m]
    return ordered, sum(minimum)


#: OptimizationResult.status of a design taken from the scanned starts because IPOPT did not beat it.
SCANNED = "best scanned design"


def optimize(problem: DesignProblem, starts: Sequence[ArrayLike] | None = None, progress: Progress | None = None,
             tol: float = defaults.IPOPT_TOL,
             time_budget: float = defaults.OPTIMIZE_TIME_BUDGET,
             max_starts: int = defaults.OPTIMIZE_MAX_STARTS, compiled: bool = False) -> "OptimizationResult":
    """Minimise the metric over the design parameters with IPOPT, from one or several starts.

    Starts run in turn while fewer than `max_starts` have run and less than `time_budget` seconds
    have passed (the first always runs; each is cut off at the budget); the rest are reported
    as unexplored. The result is never worse than the feasible starts and the robot's own
    design (all evaluated exactly): if no IPOPT start beats the best of them, that design is
    returned with status SCANNED and a note saying why.

    Parameters
    ----------
    problem : DesignProblem
        The problem, of one objective.
    starts : sequence of array_like, or None
        Start designs (default: a coarse scan of the box, one start per valley of it: the best
        scanned design and, with several parameters, the best of a second valley if there is one).
    progress : Progress or None
        Where the scan, the starts and IPOPT's iterations (with the objective) report (default
        core.progress.current()).
    tol : float
        IPOPT's tolerance, > 0.
    time_budget : float
        Seconds after which no further start runs, and a running one stops; > 0.
    max_starts : int
        At most this many IPOPT starts, >= 1.
    compiled : bool
        Solve through the problem's compiled design kernel (design_kernel.py; an energy metric with
        per-sample constraints): the same optimum, several times faster once the kernel is in the
        cache, which costs a compile of seconds to tens of seconds once per problem structure.

    Returns
    -------
    OptimizationResult
        The optimum, its exact metric, the active bounds and constraints, and every start's outcome.

    Raises
    ------
    InputError
        If an argument is malformed, a start lies outside the bounds, or the metric does not depend
        on the design.
    UnreachableError
        If the default scan finds no feasible design and IPOPT finds none either.
    ConvergenceError
        If neither the given starts nor IPOPT's results are feasible.
    """
    instance("problem", problem, DesignProblem)
    time_budget, compiled = finite_number("time budget", time_budget), flag("compiled", compiled)
    whole = isinstance(max_starts, (int, np.integer)) and not isinstance(max_starts, bool)
    if not time_budget > 0 or not whole or not max_starts >= 1:
        raise InputError(f"a search needs a time budget > 0 s and at least one start, got {time_budget} s and "
                         f"{max_starts} start(s)")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 < tol < np.inf:
        raise InputError(f"tol must be a number > 0 (IPOPT's tolerance), got {tol!r}")
    begin = time.perf_counter()
    progress = resolve(progress)
    solve = _solve(problem, tol, time_budget, compiled, progress)
    if starts is None:
        # From a scan: the best start, with several parameters also the best of a second valley if
        # there is one; further starts only if those fail.
        known, valleys = _scan(problem, _candidates(problem), progress, solve.energies)
        designs = [e.x for e in known]
        enough = 1 if len(problem.parameters) == 1 else min(2, max(valleys, 1))
    else:
        designs = [_start(problem, s) for s in starts]
        # feasible: with an energy
        known = [_Scanned(e.x, e.energy) for e in (evaluate(problem, x) for x in [problem.start, *designs])
                 if e.energy is not None]
        enough = None
    _require_dependent(problem, known)
    infeasible_scan = not designs
    if infeasible_scan:  # a feasible window may lie between scan points: let IPOPT look for it
        designs = [(np.asarray(problem.lower) + np.asarray(problem.upper)) / 2]
    outcomes, unexplored, objectives = _run_starts(problem, solve, designs, progress, enough, begin + time_budget,
                                                   max_starts)
    box = ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, lo, hi in zip(problem.parameters, problem.lower, problem.upper))
    best_known = min(known, key=lambda e: e.energy, default=None)
    accepted = [o for o in outcomes if o.accepted]
    best = min(accepted, key=lambda o: np.inf if o.energy is None else o.energy, default=None)
    start_eval = evaluate(problem, problem.start)
    # (an accepted start has its energy)
    if best is not None and best.energy is not None and (best_known is None or best.energy <= best_known.energy):
        return OptimizationResult(problem, best.x, best.energy, objectives[id(best)], best.iterations,
                                  time.perf_counter() - begin, start_eval, _active(problem, best.x),
                                  best.status, tuple(outcomes), tuple(unexplored))
    if best_known is None:
        # Only an empty scan says something of the whole box; given starts speak only for themselves.
        tried = ("no scanned design does" if infeasible_scan else
                 f"neither the robot's own design nor any of the {len(designs)} start designs given does")
        error = UnreachableError if infeasible_scan else ConvergenceError
        raise error(f"no design found with {box} that meets every constraint on every sample "
                    f"({problem.describe_constraints()}): {tried}, and {_summary(outcomes)}"
                    + _explain(problem, [problem.start, *(o.x for o in outcomes)]))
    x, energy = best_known.x, best_known.energy
    note = (f"no IPOPT start improved on the best feasible start ({best_known.energy:.6g}, exact metric): "
            f"{_summary(outcomes)}" + (f"; {len(unexplored)} start(s) left unexplored" if unexplored else ""))
    # With the slacks at their optimum the NLP's objective is the exact metric.
    return OptimizationResult(problem, x, energy, energy, 0, time.perf_counter() - begin,
                              start_eval, _active(problem, x), SCANNED, tuple(outcomes),
                              tuple(unexplored), note)


def _require_dependent(problem: DesignProblem, scanned: Sequence[_Scanned]) -> None:
    """InputError where the metric is the same at every feasible scanned design: it then does not
    depend on the design, every design is optimal and none is an optimum to report."""
    values = [e.energy for e in scanned]
    distinct = len({tuple(np.asarray(e.x, dtype=float)) for e in scanned})
    if distinct > 1 and max(values) - min(values) <= FLAT_METRIC_TOL * max(abs(v) for v in values):
        box = ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, lo, hi in zip(problem.parameters, problem.lower, problem.upper))
        raise InputError(f"the '{problem.metric}' metric is {values[0]:.6g} at every one of the {distinct} feasible "
                         f"designs tried ({box}): it does not depend on the design, so every design is optimal and "
                         "none is an optimum; expected a robot with masses and a trajectory that moves")


#: The last few solves built in this process, by content_key(problem), the path and the solver's
#: options: building them costs more than a warm solve.
_SOLVERS: "dict[tuple[str, bool, str], _FullSolve | KernelSolve]" = {}
_SOLVERS_KEPT = 8


def content_key(value: object) -> str:
    """A digest of `value`'s content: equal for equal problems (or robots, trajectories, pieces), however
    distinct the objects, and different where any field, number or sample differs. Dataclasses by
    their type and init fields (the others are derived from those), arrays by dtype, shape and bytes."""
    digest = hashlib.sha256()

    def feed(v: object) -> None:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            digest.update(f"<{type(v).__module__}.{type(v).__qualname__}".encode())
            for f in dataclasses.fields(v):
                if f.init:
                    digest.update(f"{f.name}=".encode())
                    feed(getattr(v, f.name))
            digest.update(b">")
        elif isinstance(v, np.ndarray):
            digest.update(f"<array {v.dtype.str} {v.shape}>".encode())
            digest.update(np.ascontiguousarray(v).tobytes())
        elif isinstance(v, (tuple, list)):
            digest.update(f"<{type(v).__name__} {len(v)}>".encode())
            for item in v:
                feed(item)
        elif isinstance(v, dict):
            digest.update(f"<dict {len(v)}>".encode())
            for k in sorted(v, key=repr):
                feed(k)
                feed(v[k])
        elif v is None or isinstance(v, (bool, int, float, str, np.generic)):
            digest.update(f"<{type(v).__name__} {v!r}>".encode())  # repr: a float's every bit
        else:  # anything else by its pickle (a difference there at worst costs a second build)
            digest.update(pickle.dumps(v))

    feed(value)
    return digest.hexdigest()


def ipopt_options(tol: float, time_budget: float) -> dict[str, Any]:
    """nlpsol's options for a design NLP: IPOPT quiet, to `tol`, within the bounds exactly, cut off
    after `time_budget` seconds."""
    return {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": tol,
        "ipopt.constr_viol_tol": FEASIBILITY_TOL, "ipopt.max_iter": defaults.IPOPT_MAX_ITER,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.bound_relax_factor": 0.0,  # the design stays inside the user's bounds exactly
        "ipopt.max_wall_time": float(time_budget),
        # IPOPT backs off from trial points where the model is undefined; that is not news.
        "show_eval_warnings": False,
    }


def _solve(problem: DesignProblem, tol: float, time_budget: float, compiled: bool, progress: Progress
           ) -> "_FullSolve | KernelSolve":
    """The IPOPT solve of `problem` (_FullSolve, or design_kernel.KernelSolve if `compiled`), built once
    per problem, path and set of options (a phase of `progress`: seconds for a large NLP)."""
    options = ipopt_options(tol, time_budget)
    content = content_key(problem)
    key = (content, compiled, repr(sorted(options.items())))
    kept = _SOLVERS.get(key)
    if kept is not None:
        return kept
    with progress.start("setting up IPOPT: the NLP and its derivatives", unit=None):
        if compiled:
            from .design_kernel import DesignKernel, KernelSolve

            # Other options (a time budget, a tolerance) need no kernel of their own.
            kernel = next((b.kernel for (c, *_), b in _SOLVERS.items() if c == content and isinstance(b, KernelSolve)),
                          None)
            if kernel is None:
                kernel = DesignKernel(problem, Design)
            built: _FullSolve | KernelSolve = KernelSolve(problem, kernel, options)
        else:
            built = _FullSolve(problem, options)
    _SOLVERS[key] = built
    while len(_SOLVERS) > _SOLVERS_KEPT:
        del _SOLVERS[next(iter(_SOLVERS))]
    return built


class IterationReport(ca.Callback):
    """IPOPT's intermediate callback (nlpsol's `iteration_callback`, which CasADi calls with the
    iterate as nlpsol's outputs x, f, g, lam_x, lam_g, lam_p): each iteration advances the bar that
    `report_to` set for the solve with the objective f as its status (the start point, iteration 0,
    shows only f), and past the deadline it set, stops IPOPT (User_Requested_Stop)."""

    def __init__(self, name: str, nx: int, ng: int, np_: int = 0) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"x": nx, "f": 1, "g": ng, "lam_x": nx, "lam_g": ng, "lam_p": np_}
        self.report_to(None)
        self.construct(name, {})

    def report_to(self, bar: Bar | None, deadline: float = np.inf) -> None:
        """Report the next solve's iterations to `bar` (a core.progress.Bar; None: nowhere) and stop it
        after `deadline` (time.perf_counter; default never)."""
        self.bar, self.calls, self.deadline = bar, 0, deadline

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        if self.bar is not None:
            self.bar.update(1 if self.calls else 0, f"f = {float(arg[1]):.6g}")
        self.calls += 1
        return [int(time.perf_counter() > self.deadline)]  # 0: go on


class _NLPSolve:
    """IPOPT on one NLP of a problem (_nlp with `selection`), each start cut off at the options' wall time."""

    def __init__(self, problem: DesignProblem, options: dict[str, Any], selection: Selection | None = None) -> None:
        self.n = len(problem.parameters)
        nlp, self.lbz, self.ubz, self.g_ub, self.slack_start = _nlp(problem, selection)
        self.iterations = IterationReport("rrrt_design_iterations", nlp["x"].numel(), nlp["g"].numel())
        self.solver = ca.nlpsol("rrrt_design", "ipopt", nlp, {**options, "iteration_callback": self.iterations})

    def run(self, x0: FloatArray, bar: Bar, deadline: float = np.inf) -> tuple[FloatArray, str, bool, int, float]:
        """x0 -> (x, IPOPT's status, success, iterations, NLP objective), each iteration a step of `bar`
        (a core.progress.Bar), stopped after `deadline` (as well as at the options' wall time)."""
        with np.errstate(all="ignore"):
            s0 = self.slack_start(x0)
        if not np.all(np.isfinite(s0)):
            s0 = np.zeros(len(self.lbz) - self.n)
        self.iterations.report_to(bar, deadline)
        try:
            sol = self.solver(x0=np.concatenate([x0, s0]), lbx=self.lbz, ubx=self.ubz, ubg=self.g_ub)
        finally:
            self.iterations.report_to(None)
        stats = self.solver.stats()
        status = "Maximum_WallTime_Exceeded" if stats["return_status"] == "User_Requested_Stop" else stats["return_status"]
        return np.asarray(sol["x"]).ravel()[:self.n], status, bool(stats["success"]), int(stats["iter_count"]), float(sol["f"])


class _FullSolve:
    """IPOPT on the full NLP (_nlp), each start cut off at the options' wall time (and at the deadline).

    A problem with lazy pieces (objectives.ConstraintPiece.lazy) is solved on an active set of their
    samples, where all their blocks enter: per block the sample of its largest entry at the start, and
    per row the sample where it is largest, if that entry is within ACTIVE_SET_NEAR of its scale of
    active. Where IPOPT fails, or its solution fails an entry left out, the samples so chosen there
    join and IPOPT starts again from the start (from its solution, where the new entries fail, it can
    wander off for hundreds of iterations). Every entry left out holds at the point returned, so it
    is a KKT point of the full NLP (the left-out ones with zero multipliers), without IPOPT's linear
    algebra over all of them. (All blocks at a sample, since the sample is evaluated anyway: with only
    the rows near active there, IPOPT stalled at the optimum, Search_Direction_Becomes_Too_Small.)
    """

    def __init__(self, problem: DesignProblem, options: dict[str, Any]) -> None:
        self.problem, self.options = problem, options
        #: the lazy pieces, by index in problem.constraint_pieces
        self.lazy = [i for i, piece in enumerate(problem.constraint_pieces) if piece.lazy]
        #: the NLP without lazy pieces; else those of the last few active sets, by their entries
        self._full = None if self.lazy else _NLPSolve(problem, options)
        self._solves: dict[bytes, _NLPSolve] = {}
        #: the exact metric at designs (rows), +inf where infeasible: evaluate, one by one
        self.energies = partial(_energies, problem)

    @property
    def solver(self) -> Any:
        """The nlpsol of the last solve (of the NLP without lazy pieces: the one built)."""
        return (self._full or next(reversed(self._solves.values()))).solver

    def run(self, x0: FloatArray, deadline: float, bar: Bar) -> tuple[FloatArray, str, bool, int, float]:
        """x0 -> (x, IPOPT's status, success, iterations (all rounds), NLP objective), each iteration a step
        of `bar` (a core.progress.Bar), stopped after `deadline` (time.perf_counter)."""
        if self._full is not None:
            return self._full.run(x0, bar)
        selection, _ = self._near_active(x0, None)
        iterations = 0
        for _ in range(defaults.ACTIVE_SET_ROUNDS):
            x, status, success, count, objective = self._solve(selection).run(x0, bar, deadline)
            iterations += count
            grown, holds = self._near_active(x, selection)
            if success and holds:
                return x, status, True, iterations, objective
            if self._key(grown) == self._key(selection) or time.perf_counter() >= deadline:
                return x, status if not success else status + ", failing constraints of its own NLP", False, \
                    iterations, objective
            selection = grown  # failed, or fails entries left out: again with those near active at x
        return x, "the NLP's active set of lazy constraints kept changing", False, iterations, objective

    def _solve(self, selection: Selection) -> _NLPSolve:
        """The NLP of `selection`, built once (a few kept)."""
        key = self._key(selection)
        if key not in self._solves:
            self._solves[key] = _NLPSolve(self.problem, self.options, selection)
            while len(self._solves) > _SOLVERS_KEPT:
                del self._solves[next(iter(self._solves))]
        return self._solves[key]

    def _key(self, selection: Selection) -> bytes:
        return b"".join(np.packbits(selection[i]).tobytes() for i in self.lazy)

    def _near_active(self, x: FloatArray, selection: Selection | None) -> tuple[Selection, bool]:
        """(`selection` (default none) with, per lazy block, the sample of its largest entry at design x
        and per row the sample of its largest entry if that is within ACTIVE_SET_NEAR of its scale of
        active; whether every lazy entry holds at x)."""
        d, holds = Design(self.problem, x), True
        out: Selection = {}
        for i in self.lazy:
            blocks = self.problem.constraint_pieces[i].blocks(d)
            samples = np.zeros(blocks[0].g.shape[1], dtype=bool) if selection is None else selection[i].copy()
            for _, g, scale in blocks:
                g = np.where(np.isfinite(g), g, np.inf)  # a non-finite entry fails, and joins
                holds = holds and bool(np.all(g <= FEASIBILITY_TOL))
                largest = np.argmax(g, axis=1)
                samples[largest[g[np.arange(len(g)), largest] > -defaults.ACTIVE_SET_NEAR * scale]] = True
                samples[np.unravel_index(np.argmax(g), g.shape)[1]] = True
            out[i] = samples
        return out, holds


def _summary(outcomes: Sequence[StartOutcome]) -> str:
    """What the IPOPT starts came to, in words."""
    if not outcomes:
        return "no IPOPT start ran"
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.status] = counts.get(o.status, 0) + 1
    text = f"{len(outcomes)} IPOPT start(s) ended " + ", ".join(f"{n} × {status}" for status, n in counts.items())
    worse = [o.energy for o in outcomes if o.accepted and o.energy is not None]  # accepted: with an energy
    failed = sum(o.success and o.energy is None for o in outcomes)
    if worse:
        text += f"; the converged ones reached {', '.join(f'{e:.6g}' for e in sorted(worse))} (local optima, no better)"
    if failed:
        text += f"; {failed} converged to a design the exact check finds infeasible"
    return text


def _explain(problem: DesignProblem, designs: Sequence[ArrayLike]) -> str:
    """Where the constraints fail at the design nearest to feasible of `designs`, as the pieces that
    can say it (ConstraintPiece.explain) put it; empty if none can."""
    nearest = min((evaluate(problem, x) for x in designs), key=lambda e: e.worst_margin)
    d = Design(problem, nearest.x)
    words = [text for piece in problem.constraint_pieces for text in [piece.explain(d)] if text]
    return f"; at {np.round(nearest.x, 6).tolist()}, {'; '.join(words)}" if words else ""


def _run_starts(problem: DesignProblem, solve: "_FullSolve | KernelSolve", starts: Sequence[FloatArray],
                progress: Progress, enough: int | None, deadline: float, max_starts: int
                ) -> tuple[list[StartOutcome], Sequence[FloatArray], dict[int, float]]:
    """IPOPT (`solve`) from the starts in turn: (StartOutcome per start run, start designs left
    unexplored, {id(outcome): NLP objective} of the accepted ones).

    With `enough`, stop once that many starts have run and one of them is accepted; past the
    deadline or `max_starts` the remaining starts are unexplored.
    """
    outcomes: list[StartOutcome] = []
    objectives: dict[int, float] = {}
    with progress.start("IPOPT starts", min(enough or len(starts), len(starts), max_starts), "start") as bar:
        for i, x0 in enumerate(starts):
            if enough is not None and i >= enough and objectives:
                break
            if i > 0 and (i >= max_starts or time.perf_counter() >= deadline):
                return outcomes, starts[i:], objectives
            t0 = time.perf_counter()
            with interrupts_raised(), progress.start(f"IPOPT from start {i + 1}", None, "it") as iterations:
                x, status, success, count, objective = solve.run(x0, deadline, iterations)
            ev = evaluate(problem, x)
            outcome = StartOutcome(x0, x, status, success, count, time.perf_counter() - t0, ev.energy)
            outcomes.append(outcome)
            if outcome.accepted:
                objectives[id(outcome)] = objective
            best = min((o.energy for o in outcomes if o.accepted and o.energy is not None), default=None)
            bar.update(1, "none converged yet" if best is None else f"best {best:.6g}")
    return outcomes, [], objectives


#: Signals whose Python handler may raise KeyboardInterrupt: SIGINT's default, and the CLI's for
#: all three (cli._terminate_as_interrupt).
INTERRUPTS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextmanager
def interrupts_raised() -> Iterator[None]:
    """Around an IPOPT solve through CasADi: an interrupt (INTERRUPTS, where a Python handler is set)
    during the block is raised again as KeyboardInterrupt when it ends. CasADi catches the one raised
    inside IPOPT's callbacks and ends the solve as NonIpopt_Exception_Thrown, which would otherwise
    read as a failed start (or an infeasible plan) and let the command go on."""
    noted = []
    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.getsignal(s) for s in INTERRUPTS} if main else {}
    handlers: dict[int, Callable[[int, FrameType | None], Any]] = {
        s: h for s, h in previous.items() if callable(h)}  # not ignored, not left to the OS

    def note(signum: int, frame: FrameType | None) -> None:
        noted.append(signum)
        handlers[signum](signum, frame)

    for s in handlers:
        signal.signal(s, note)
    try:
        yield
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
    if noted:
        raise KeyboardInterrupt


def _active(problem: DesignProblem, x: FloatArray, tol: float = ACTIVE_TOL) -> tuple[str, ...]:
    """Bounds and design constraints that hold with equality at feasible design x."""
    names = []
    for j, name in enumerate(problem.parameters):
        span = problem.upper[j] - problem.lower[j]
        if x[j] - problem.lower[j] <= tol * span:
            names.append(f"{name} at its lower bound")
        if problem.upper[j] - x[j] <= tol * span:
            names.append(f"{name} at its upper bound")
    d = Design(problem, x)
    for label, values, scale in (block for piece in problem.constraint_pieces for block in piece.blocks(d)):
        values = np.asarray(values, dtype=float)
        rows, cols = values.shape
        for k in range(rows):
            hit = np.flatnonzero(values[k] > -tol * scale)
            if hit.size:
                who = f" of leg {k + 1}" if rows == 3 else ""
                where = f" at {hit.size} sample(s), first sample {hit[0] + 1} of {cols}" if cols > 1 else ""
                names.append(f"{label}{who}{where}")
    return tuple(names)
