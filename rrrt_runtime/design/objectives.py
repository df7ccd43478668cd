"""The pieces a design problem is made of: one objective and any number of constraints (ARCHITECTURE).

A piece is evaluated at a `Design` (optimize.py): symbolically, with the design parameters an
MX, for IPOPT; numerically, through the compiled functions, for scans, grids, checks and reports.
Both come from the same CasADi function, so the NLP and the exact check cannot drift apart.

The two kinds of piece are declared as Protocols (ConstraintPiece, ObjectivePiece): a solver, a
scan or a report needs nothing of a piece beyond them.

A constraint's `blocks(design)` gives Blocks (label, g, scale) with g ≤ 0 feasible: g is rows x n
(columns are samples, rows legs, or one row for a per-sample quantity), CasADi for a symbolic
design and NumPy for a numeric one; `scale` sets what counts as active (g within ACTIVE_TOL scale
of zero). `needs_drives` says whether it reads the dynamics along the trajectories (evaluated
only where the kinematic constraints hold). `per_sample = True` says that each sample's columns
depend on that sample alone and `blocks` also serves a Design of one symbolic sample (the compiled
design kernel, design_kernel.py, takes only such pieces). `lazy = True` says that its blocks' columns
are the trajectories' samples, each depending on that sample alone, too many to take all into IPOPT's
NLP where a few decide the optimum: `blocks_at(design, columns)` evaluates its blocks at those
columns alone, optimize's default path takes them only where they may be active until the solution
meets all of them, and its scan tries a lazy piece that needs the dynamics first at the samples where
it was largest. `describe()` is the constraint in words,
`explain(design)` where it fails (None: nothing to add), `check(problem)` refuses a problem the piece
cannot serve.

The objective's `nlp(design)` gives its smooth NLP form (NLPForm: objective, slack variables, their
lower bounds, constraints g ≤ 0 on them, a function giving an interior slack start at a numeric
design); `value(design)` its exact value and a breakdown by trajectory (ObjectiveValue);
`exact(design)` the exact value as a CasADi expression. An objective with `per_sample = True` also
gives `sample_rows(design)`, its per-sample quantity at a one-sample symbolic design, and
`reduce(values, weights)`, the objective of each design from those values at every sample
(designs x samples x rows): the Pareto search's batched evaluation (pareto.py) computes it so.
"""
import operator
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache, reduce
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from rrrt_runtime._generated.layout import BRANCH_SHAPE, GEOMETRY, LEGS, LINK_COUNT

from ..analysis import structure
from ..compute.batch import Batch, differentiable
from ..core import defaults
from ..core.defaults import LOAD_STATIONS, MIN_TUBE_WALL
from ..core.errors import (
    InputError,
    Topic,
    choice,
    count,
    finite_array,
    finite_number,
    flag,
    instance,
    optional_number,
)
from ..core.tolerances import ACTIVE_TOL, FEASIBILITY_TOL, PARALLEL_SINGULAR_TOL
from ..model import assembly as model
from ..model.energy import ELECTRICAL, METRICS, energies, epigraph, epigraph_rows, exact_integrand, terms
from ..model.feasibility import require_above_base
from ..model.catalogue import Catalogue
from ..model.robot import L3_ENTRIES, Robot, leg_slice, section_slices_of
from ..core.types import FloatArray

if TYPE_CHECKING:  # optimize imports this module
    from ..analysis.workspace import Box, Cylinder
    from .optimize import Design, DesignProblem


class Block(NamedTuple):
    """A constraint block g ≤ 0 of a piece: rows x n (CasADi for a symbolic design, NumPy for a
    numeric one); g within ACTIVE_TOL `scale` of zero counts as active."""

    label: str
    g: Any
    scale: float


@runtime_checkable
class ConstraintPiece(Protocol):
    """What a design problem needs of a constraint (the module docstring); subclass it for the
    defaults of `per_sample`, `check` and `explain`. A problem takes any such piece beside its own."""

    #: whether it reads the dynamics along the trajectories
    needs_drives: bool
    #: whether each sample's columns depend on that sample alone (the design kernel takes only such pieces)
    per_sample: bool = False
    #: whether its columns are the trajectories' samples, too many to take all into the NLP (the module docstring)
    lazy: bool = False

    def blocks(self, d: "Design") -> list[Block]:
        """Its blocks g ≤ 0 at design d."""
        ...

    def blocks_at(self, d: "Design", columns: NDArray[np.intp]) -> list[Block]:
        """Its blocks at design d at the columns `columns` (indices, ascending) alone; by default those
        columns of all of them (a lazy piece evaluates those alone)."""
        return [Block(label, g[:, columns], scale) for label, g, scale in self.blocks(d)]

    def describe(self) -> str:
        """The constraint in words."""
        ...

    def check(self, problem: "DesignProblem") -> None:
        """Refuse (InputError) a problem this piece cannot serve; by default every one serves."""
        return None

    def explain(self, d: "Design") -> str | None:
        """Where it fails at numeric design d, in words; None: nothing beyond its blocks' labels."""
        return None


class NLPForm(NamedTuple):
    """An objective's smooth NLP form: minimise `objective` over the design and the slack variables
    `slack` (rows x columns MX) with their lower bounds per row `slack_lower`, subject to
    `constraints` g ≤ 0; `slack_start(numeric design)` gives an interior start of the slacks."""

    objective: Any
    slack: Any
    slack_lower: list[float]
    constraints: list[Any]
    slack_start: Callable[["Design"], FloatArray]


class ObjectiveValue(NamedTuple):
    """An objective's exact value at a numeric design, and its breakdown {trajectory name: {metric:
    value}} (empty where it has none)."""

    value: float
    per_trajectory: dict[str, dict[str, float]]


class ObjectivePiece(Protocol):
    """What a design problem needs of an objective (the module docstring)."""

    needs_drives: bool

    def nlp(self, d: "Design") -> NLPForm:
        """Its smooth NLP form at symbolic design d."""
        ...

    def exact(self, d: "Design") -> ca.MX:
        """Its exact value as a CasADi expression of symbolic design d."""
        ...

    def value(self, d: "Design") -> ObjectiveValue:
        """Its exact value at numeric design d."""
        ...

    def describe(self) -> str:
        """What it minimises, in words."""
        ...

    #: Whether its value is a reduction (`reduce`) of rows it has at each sample (`sample_rows`), so
    #: that a Pareto search evaluates it batched with the per-sample constraints.
    per_sample: bool = False

    def sample_rows(self, d: Any) -> Any:
        """Its rows at a one-sample symbolic design (a per_sample piece)."""
        raise NotImplementedError(f"{type(self).__name__} has no per-sample rows")

    @staticmethod
    def reduce(values: FloatArray, weights: FloatArray) -> FloatArray:
        """The value of each design from its rows at the samples, designs x samples x rows -> designs (a
        per_sample piece)."""
        raise NotImplementedError("a piece without per-sample rows has no reduction")


def require_drive(robot: Robot) -> None:
    """InputError unless `robot` has a drive (what a gear ratio, an electrical energy and the ratings need)."""
    if robot.drive is None:
        raise InputError(f"robot '{robot.name}' has no drive: the gear ratio, the electrical energies and "
                         "the motor ratings need one", topic="no-drive")


def _number(piece: object, name: str, where: str) -> float:
    """Field `name` of a frozen piece as a float, set back on it; InputError unless a finite number."""
    value = finite_number(where, getattr(piece, name))
    object.__setattr__(piece, name, value)
    return value


def scan_status(energies: FloatArray) -> str:
    """The progress status of a scan of designs (optimize's and the design kernel's): the best of the
    exact metrics so far (+inf: infeasible)."""
    best = np.min(energies)
    return f"best {best:.6g}" if np.isfinite(best) else "none feasible yet"


@cache
def sample_margins() -> ca.Function:
    """(p, geom, branch, [δ, δ_y]) -> 3x2 margins per leg, feasible where ≤ 0."""
    p, geom, branch, delta = ca.SX.sym("p", 3), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("branch", *BRANCH_SHAPE), ca.SX.sym("delta", 2)
    _, reach, _ = model.robot_ik()(p, geom, branch)
    L3 = geom[L3_ENTRIES]
    cos2 = reach[:, 1] ** 2 - (1 - delta[0]) ** 2
    y = (reach[:, 0] * L3) ** 2 - (L3 - delta[1]) ** 2
    return ca.Function("rrrt_sample_margins", [p, geom, branch, delta], [ca.horzcat(cos2, y)],
                       ["p", "geom", "branch", "delta"], ["g"])


@cache
def condition_function() -> ca.Function:
    """(p, geom, branch) -> squared Frobenius condition number of θ̇1 = J ṗ."""
    p, geom, branch = ca.SX.sym("p", 3), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("branch", *BRANCH_SHAPE)
    q, _, _ = model.robot_ik()(p, geom, branch)
    J = model.robot_jacobian()(p, q[:, 0], geom, branch[1, :].T)
    return ca.Function("rrrt_condition2", [p, geom, branch], [ca.sumsqr(J) * ca.sumsqr(ca.inv(J))],
                       ["p", "geom", "branch"], ["kappa2"])


@cache
def _margin_batch() -> Batch:
    return Batch(sample_margins(), shared=("geom", "branch", "delta"))


@cache
def _condition_batch() -> Batch:
    return Batch(condition_function(), shared=("geom", "branch"))


def _at_points(d: "Design", points: Any, function: ca.Function, batch: Batch, *shared: Any) -> list[Any]:
    """function(p, *shared) at every point (n x 3) for design d, symbolic (mapped) or numeric (the
    compiled batch): one rows x n matrix per column of its first output."""
    (rows, cols), n = function.size_out(0), points.shape[0]
    if d.symbolic:
        f = function if d.per_sample else differentiable(function).map(n)
        out = f(points.T, *shared)  # rows x (cols n), point by point
        return [out[:, j::cols] for j in range(cols)]
    out = np.reshape(batch(points, *shared)[0], (n, rows, cols))
    return [out[:, :, j].T for j in range(cols)]


@dataclass(frozen=True)
class Reach(ConstraintPiece):
    """Every sample reachable by every leg, clear of the stretched or folded leg and of |y_k| = L3:
    cos²θ2 ≤ (1 − δ)², y_k² ≤ (L3_k − δ_y)²."""

    cos_theta2: float
    y: float
    needs_drives = False
    per_sample = True

    def __post_init__(self) -> None:
        if not 0 <= _number(self, "cos_theta2", "cos θ2 margin") < 1:
            raise InputError(f"cos θ2 margin must lie in [0, 1), got {self.cos_theta2}")
        if not _number(self, "y", "y margin") >= 0:
            raise InputError(f"y margin must be >= 0 (a length), got {self.y}")

    def blocks(self, d: "Design") -> list[Block]:
        cos2, y = _at_points(d, d.p, sample_margins(), _margin_batch(), d.geom, d.problem.branch,
                             [self.cos_theta2, self.y])
        return [Block("|cos θ2| margin", cos2, 1.0), Block("|y| margin", y, max(d.problem.robot.geometry.L3) ** 2)]

    def describe(self) -> str:
        return f"reachable with |cos θ2| ≤ {1 - self.cos_theta2:g} and |y_k| ≤ L3 − {self.y:g}"


@dataclass(frozen=True)
class Condition(ConstraintPiece):
    """The Frobenius condition number ||J||_F ||J⁻¹||_F of θ̇1 = J ṗ ≤ bound at every sample."""

    bound: float
    needs_drives = False
    per_sample = True

    def __post_init__(self) -> None:
        # ||J||_F ||J⁻¹||_F ≥ 3 for every 3x3 J (Cauchy–Schwarz on the singular values).
        if not _number(self, "bound", "condition-number bound") >= 3:
            raise InputError(f"condition-number bound must be >= 3 (the Frobenius bound's minimum), got {self.bound}")

    def blocks(self, d: "Design") -> list[Block]:
        kappa2, = _at_points(d, d.p, condition_function(), _condition_batch(), d.geom, d.problem.branch)
        return [Block("condition-number bound", kappa2 - self.bound ** 2, self.bound ** 2)]

    def describe(self) -> str:
        return f"Frobenius condition number ≤ {self.bound:g}"


@dataclass(frozen=True)
class ParallelClearance(ConstraintPiece):
    """|det| of the legs' unit force directions and of the Hooke axes ≥ margin at every sample."""

    margin: float
    needs_drives = True
    per_sample = True

    def __post_init__(self) -> None:
        # |det| of three unit vectors is at most 1.
        if not 0 <= _number(self, "margin", "parallel-singularity margin") < 1:
            raise InputError(f"parallel-singularity margin must lie in [0, 1), got {self.margin}")

    def blocks(self, d: "Design") -> list[Block]:
        return [Block("parallel-singularity margin", self.margin - d.drives["closure"], 1.0)]

    def describe(self) -> str:
        return (f"|det| ≥ {self.margin:g} of the legs' unit force directions and Hooke axes "
                "(clear of parallel singularities)")


@dataclass(frozen=True)
class TorqueBound(ConstraintPiece):
    """|τ_k| ≤ bound, N·m, at every sample and drive."""

    bound: float
    needs_drives = True
    per_sample = True

    def __post_init__(self) -> None:
        if not _number(self, "bound", "torque bound") > 0:
            raise InputError(f"torque bound must be > 0 N·m, got {self.bound}")

    def blocks(self, d: "Design") -> list[Block]:
        return [Block("torque bound", d.drives["tau"] ** 2 - self.bound ** 2, self.bound ** 2)]

    def describe(self) -> str:
        return f"|τ| ≤ {self.bound:g} N·m"


@dataclass(frozen=True)
class Ratings(ConstraintPiece):
    """The motors within the drive's ratings: peak torque and speed at every sample, the RMS torque of
    each motor over all the trajectories."""

    needs_drives = True

    def check(self, problem: "DesignProblem") -> None:
        require_drive(problem.robot)
        if not problem.robot.drive.ratings:  # type: ignore[union-attr]  # a drive: just required
            raise InputError(f"robot '{problem.robot.name}': its drive has no ratings (rated_torque, peak_torque, "
                             "max_speed) to keep the motors within")

    def blocks(self, d: "Design") -> list[Block]:
        drive, torque, speed, w = d.problem.robot.drive, d.drives["motor_torque"], d.drives["motor_speed"], d.weights
        assert drive is not None  # check() refused a robot without
        blocks = []
        if drive.peak_torque is not None:
            blocks.append(Block("motor peak-torque rating", torque ** 2 - drive.peak_torque ** 2, drive.peak_torque ** 2))
        if drive.max_speed is not None:
            blocks.append(Block("motor speed rating", speed ** 2 - drive.max_speed ** 2, drive.max_speed ** 2))
        if drive.rated_torque is not None:
            mean_square = (torque ** 2 @ w.T) / float(np.sum(np.asarray(w)))
            blocks.append(Block("motor RMS-torque rating", mean_square - drive.rated_torque ** 2, drive.rated_torque ** 2))
        return blocks

    def describe(self) -> str:
        return "the motors within their rated RMS torque, peak torque and maximum speed"


@dataclass(frozen=True)
class Energy(ObjectivePiece):
    """An energy metric of the drives (energy.METRICS) summed over the trajectories (trapezoidal rule).

    Its NLP form is the epigraph of the metric's terms (energy.epigraph): exact at the optimum and
    smooth, where the metric itself has kinks (max(P, 0), |P|).
    """

    metric: str
    needs_drives = True

    def __post_init__(self) -> None:
        choice("energy metric", self.metric, METRICS)

    @classmethod
    def of(cls, metric: str, problem: "DesignProblem") -> "Energy":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem`."""
        return cls(metric)

    def _args(self, d: "Design") -> tuple[Any, ...]:
        """The arguments of energy.terms and energy.exact_integrand at design d."""
        drives, drive = d.drives, d.problem.robot.drive
        if drive is None:
            return self.metric, drives["tau"], drives["power"]
        return (self.metric, drives["tau"], drives["power"], drives["electrical_power"], drive.regeneration,
                drive.shared_bus)

    def pieces(self, d: "Design") -> list[tuple[Any, ...]]:
        """The metric's terms at design d, each a tuple of pieces whose maximum it is (energy.terms)."""
        return terms(*self._args(d))

    def nlp(self, d: "Design") -> NLPForm:
        """The epigraph form (NLPForm) of the metric's terms at symbolic design d."""
        pieces_of = self.pieces(d)
        slack = ca.MX.sym("s", epigraph_rows(pieces_of), d.n)
        objective, pieces_below, nonnegative = epigraph(pieces_of, d.weights, slack)
        return NLPForm(objective, slack, [0.0 if nn else -np.inf for nn in nonnegative], list(pieces_below),
                       self._slack_start)

    def _slack_start(self, d: "Design") -> FloatArray:
        """Slacks strictly inside their epigraph at numeric design d (the max of each term's pieces,
        pushed in): an interior start saves IPOPT most of its iterations."""
        drives = d.drives
        power = drives["electrical_power"] if self.metric in ELECTRICAL else drives["power"]
        push = 0.05 * np.max(np.abs(power))
        rows = [np.max([np.broadcast_to(np.asarray(p, dtype=float), (d.n,)) for p in pieces], axis=0)
                for pieces in self.pieces(d) if len(pieces) > 1]
        return (np.vstack(rows) + push).ravel(order="F") if rows else np.zeros(0)

    def exact(self, d: "Design") -> ca.MX:
        """The exact metric as a CasADi expression of a symbolic design."""
        return ca.sum2(d.weights * exact_integrand(*self._args(d)))

    def value(self, d: "Design") -> ObjectiveValue:
        """The exact metric and its values per trajectory (ObjectiveValue) at a numeric design."""
        drives, trajectories = d.drives, d.problem.trajectories
        per: dict[str, dict[str, float]] = {}
        total, start = 0.0, 0
        for i, tr in enumerate(trajectories):
            end = start + len(tr.t)
            window = slice(start, end)
            e = energies(tr.t, drives["tau"][:, window].T, drives["power"][:, window].T,
                         None if d.drive is None else (d.drive, drives["electrical_power"][:, window].T))
            per[f"{tr.name} #{i + 1}" if sum(t.name == tr.name for t in trajectories) > 1 else tr.name] = e
            total += e[self.metric]
            start = end
        return ObjectiveValue(total, per)

    per_sample = True

    def sample_rows(self, d: Any) -> Any:
        """The metric's integrand at a one-sample symbolic design (1 x 1)."""
        return exact_integrand(*self._args(d))

    @staticmethod
    def reduce(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The metric of each design from its integrand at the samples (designs x samples x 1 -> designs)."""
        return values[:, :, 0] @ weights

    def describe(self) -> str:
        return METRICS[self.metric]


# --- strength (spec §10) ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SafetyFactor(ConstraintPiece):
    """Von Mises stress ≤ yield / factor in every link of every leg, at every sample and at `stations`
    evenly spaced stations along each link (those of structure.link_loads), from the beam loads of
    the inverse dynamics' reactions and the links' own weight and inertia (structure.strength_function,
    in its smooth squared form)."""

    factor: float
    stations: int = LOAD_STATIONS
    needs_drives = True
    # 984 rows per sample at 41 stations: 200 000 entries on 201 samples, which IPOPT's linear algebra
    # takes minutes over, where a few hundred of them decide the optimum
    lazy = True

    def __post_init__(self) -> None:
        factor = finite_number("safety factor", self.factor)
        if not factor > 0:
            raise InputError(f"the minimum safety factor must be > 0, got {factor!r}")
        object.__setattr__(self, "factor", factor)
        object.__setattr__(self, "stations", structure.check_stations(self.stations))

    def check(self, problem: "DesignProblem") -> None:
        structure.require_structure(problem.robot)
        if not problem.trajectories:
            raise InputError("the safety factor is kept along the trajectories: give at least one")
        structure.check_stations(self.stations, sum(len(t.t) for t in problem.trajectories))  # as rrrt loads

    def _function(self, robot: Robot) -> ca.Function:
        # Interpreted: its derivatives' C (6-18 MB for 11-41 stations) takes a minute to compile, for no gain.
        assert robot.sections is not None  # check() refused a robot without
        return structure.strength_function(tuple(s.shape for s in robot.sections), self.stations,
                                           robot.friction is not None)

    def _args(self, d: "Design") -> tuple[Any, ...]:
        robot = d.problem.robot
        assert robot.material is not None and robot.material.yield_strength is not None  # check() refused it
        return (*d.problem.dynamics_inputs(d.geom, d.dims), d.dims, robot.material.yield_strength / self.factor)

    def blocks(self, d: "Design") -> list[Block]:
        return self.blocks_at(d, np.arange(d.n))

    def blocks_at(self, d: "Design", columns: NDArray[np.intp]) -> list[Block]:
        robot = d.problem.robot
        assert robot.sections is not None  # check() refused a robot without
        p, pd, pdd = (a[columns].T for a in (d.p, d.pd, d.pdd))
        g = self._function(robot).map(len(columns))(p, pd, pdd, *self._args(d))[0]
        g = g if d.symbolic else np.asarray(g)
        blocks, start = [], 0
        for k in range(LEGS):  # one block per leg and link, rows its stations' margins (leg, link, margin, station)
            for j, section in enumerate(robot.sections):
                rows = structure.margin_count(section.shape) * self.stations
                blocks.append(Block(f"safety factor of leg {k + 1} link {j + 1}", g[start:start + rows, :], 1.0))
                start += rows
        return blocks

    def von_mises(self, d: "Design") -> FloatArray | ca.MX:
        """The links' von Mises stresses (9 x stations per sample, stacked: 9 x stations n), Pa, at design d."""
        f = self._function(d.problem.robot).map(d.n)
        out = f(d.p.T, d.pd.T, d.pdd.T, *self._args(d))[1]
        return out if d.symbolic else np.asarray(out)

    def describe(self) -> str:
        return f"von Mises stress ≤ yield / {self.factor:g} along every link"


@dataclass(frozen=True)
class TubeWall(ConstraintPiece):
    """Link `link` (0-based)'s tube keeps a wall of at least `share` of its outer diameter:
    inner ≤ (1 − 2 share) outer; the design problem adds it where the bounds allow thinner tubes."""

    link: int
    share: float = MIN_TUBE_WALL
    needs_drives = False

    def __post_init__(self) -> None:
        count("tube wall's link (0-based)", self.link, 0, 2)
        if not 0 < _number(self, "share", "tube wall share") < 0.5:
            raise InputError(f"tube wall share must lie in (0, 0.5) of the outer diameter, got {self.share}")

    def blocks(self, d: "Design") -> list[Block]:
        sections = d.problem.robot.sections
        assert sections is not None  # a DesignSpace adds it for a tube's bounds
        start = section_slices_of(tuple(s.shape for s in sections))[self.link].start
        outer, inner = d.dims[start], d.dims[start + 1]
        g = inner - (1 - 2 * self.share) * outer
        return [Block(f"tube wall of link {self.link + 1}", g if d.symbolic else np.array([[g]]),
                      sections[self.link].dims[0])]

    def describe(self) -> str:
        return f"link {self.link + 1}'s tube wall ≥ {100 * self.share:g} % of its outer diameter"


@dataclass(frozen=True)
class Margins:
    """Distance kept from the singular and unreachable configurations, and optional bounds."""

    cos_theta2: float = defaults.MARGIN_COS_THETA2  # |cos θ2| ≤ 1 − δ
    y: float = defaults.MARGIN_Y  # |y_k| ≤ L3 − δ_y, in the robot's length unit
    max_torque: float | None = None  # N·m, per drive and sample
    max_condition: float | None = None  # Frobenius condition number of θ̇1 = J ṗ
    parallel: float = defaults.MARGIN_PARALLEL  # |det| of unit force directions and Hooke axes ≥ this
    ratings: bool = False  # keep the motors within the drive's ratings (peak and RMS torque, speed)

    def pieces(self) -> list[ConstraintPiece]:
        """The constraints these margins and bounds stand for (objectives.py)."""
        pieces: list[ConstraintPiece] = [Reach(self.cos_theta2, self.y)]
        if self.max_torque is not None:
            pieces.append(TorqueBound(self.max_torque))
        if self.max_condition is not None:
            pieces.append(Condition(self.max_condition))
        if self.ratings:
            pieces.append(Ratings())
        return pieces + [ParallelClearance(self.closure)]

    def describe(self) -> str:
        """The constraints in words, for messages."""
        return "; ".join(piece.describe() for piece in self.pieces())

    @property
    def closure(self) -> float:
        """The least |det| accepted: the margin, never below where the closed-chain solve is singular."""
        return max(self.parallel, PARALLEL_SINGULAR_TOL)

    def __post_init__(self) -> None:
        for name, where in (("cos_theta2", "cos θ2 margin"), ("y", "y margin"),
                            ("parallel", "parallel-singularity margin")):
            object.__setattr__(self, name, finite_number(where, getattr(self, name)))
        for name, where in (("max_torque", "torque bound"), ("max_condition", "condition-number bound")):
            object.__setattr__(self, name, optional_number(where, getattr(self, name)))
        object.__setattr__(self, "ratings", flag("ratings", self.ratings))
        ParallelClearance(self.parallel)
        self.pieces()  # each piece checks its own value


#: The constraint pieces a DesignProblem's `constraints` may hold (RegionCoverage below too).
CONSTRAINT_PIECES = (Reach, Condition, ParallelClearance, TorqueBound, Ratings, SafetyFactor, TubeWall)


# --- a prescribed region (spec §8) -----------------------------------------------------------------

#: The objectives of a region, beside the energy metrics: their names and what they maximise or minimise.
REGION_METRICS = {"gci": "maximise the mean of 3/κ_F over the region's samples (κ_F: the Frobenius condition number)",
                  "size": "minimise L1 + L2 + L3 (the mean of the three L3) for the region"}


class RegionRows(NamedTuple):
    """What decides a point of a region (region_function's rows, stacked in this order), each rows x
    samples: the margins of sample_margins (cos²θ2 − (1 − δ)² and y² − (L3 − δ_y)², a row per leg),
    the squared Frobenius condition number, and the signed direct and constraint singularity
    measures of workspace.point_function (det ∂F/∂p over its rows' norms, det of the unit Hooke axes)."""

    cos_theta2: Any
    y: Any
    kappa2: Any
    direct: Any
    constraint: Any


@cache
def _region() -> tuple[ca.Function, list[int]]:
    """region_function and the number of rows of each RegionRows entry in its output."""
    from ..analysis.workspace import point_function

    p, geom, branch, delta = ca.SX.sym("p", 3), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("branch", *BRANCH_SHAPE), ca.SX.sym("delta", 2)
    margins = sample_margins()(p, geom, branch, delta)
    measures = point_function()(p, geom, branch)
    rows = RegionRows(margins[:, 0], margins[:, 1], condition_function()(p, geom, branch), measures[3], measures[4])
    f = ca.Function("rrrt_region_point", [p, geom, branch, delta], [ca.vertcat(*rows)], ["p", "geom", "branch", "delta"],
                    ["g"])
    return f, [r.shape[0] for r in rows]


def region_function() -> ca.Function:
    """(p, geom, branch, [δ, δ_y]) -> g at one point: the RegionRows stacked, everything a point decides."""
    return _region()[0]


@cache
def _region_batch() -> Batch:
    return Batch(region_function(), shared=("geom", "branch", "delta"))


def _dexterity_at(d: "Design", points: FloatArray) -> dict[str, float | None]:
    """RegionCoverage.dexterity's means and maxima at numeric design d over `points`."""
    from ..analysis.workspace import measures

    branch, g = d.problem.branch, d.geom
    frobenius = np.sqrt(_condition_batch()(points, g, branch)[0])
    out = {"gci_frobenius": float(np.mean(3 / frobenius)), "max_condition_frobenius": float(frobenius.max()),
           "gci": None, "max_condition": None}
    if len(set(branch[1])) == 1:
        robot = d.problem.robot_at(d.x)
        kappa = measures(robot, points, int(branch[1, 0]), tuple(int(e) for e in branch[0])).kappa
        out.update(gci=float(np.mean(np.where(np.isfinite(kappa), 1 / kappa, 0.0))),
                   max_condition=float(np.max(np.where(np.isnan(kappa), np.inf, kappa))))
    return out


@dataclass(frozen=True, eq=False)
class RegionCoverage(ConstraintPiece):
    """Every sample of a region (workspace.Cylinder or Box, sampled every `spacing`) reachable by
    every leg with the margins of `margins` (a Margins), its Frobenius condition number
    ≤ margins.max_condition (if set), and clear of the direct and constraint singularities: both
    measures at least margins.closure in size, with the sign they have at the sample nearest the
    region's centre (a sign change between samples is a singular surface crossing the region)."""

    region: "Cylinder | Box"
    spacing: float
    margins: Margins
    needs_drives = False
    #: the region's samples (M x 3), the part of the region each lies in (M,), the sample nearest its
    #: centre (set here)
    points: FloatArray = field(init=False, repr=False)
    parts: NDArray[np.object_] = field(init=False, repr=False)
    reference: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from ..analysis.workspace import Box, Cylinder

        instance("region", self.region, (Cylinder, Box))
        instance("margins", self.margins, Margins)
        points, parts = self.region.samples(self.spacing)
        require_above_base(points, self.region.describe())
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "parts", parts)
        centre = points.mean(axis=0)
        object.__setattr__(self, "reference", int(np.argmin(np.sum((points - centre) ** 2, axis=1))))

    def rows(self, d: "Design") -> RegionRows:
        """region_function at every sample, as RegionRows (each rows x M), CasADi for a symbolic design,
        NumPy for a numeric one."""
        delta = [self.margins.cos_theta2, self.margins.y]
        g = _at_points(d, self.points, region_function(), _region_batch(), d.geom, d.problem.branch, delta)[0]
        sizes = _region()[1]
        return RegionRows(*(g[end - n:end, :] for n, end in zip(sizes, np.cumsum(sizes).tolist())))

    # Not lazy: on an active set of its samples IPOPT took twice the iterations on the demo's cylinder
    # (a third cheaper each), for the same optimum.

    def blocks(self, d: "Design") -> list[Block]:
        rows, m = self.rows(d), self.margins
        blocks = [Block("region |cos θ2| margin", rows.cos_theta2, 1.0),
                  Block("region |y| margin", rows.y, max(d.problem.robot.geometry.L3) ** 2)]
        if m.max_condition is not None:
            blocks.append(Block("region condition-number bound", rows.kappa2 - m.max_condition ** 2,
                                m.max_condition ** 2))
        sign = ca.sign if d.symbolic else np.sign
        for measure, kind in ((rows.direct, "direct"), (rows.constraint, "constraint")):
            blocks.append(Block(f"region {kind}-singularity margin",
                                m.closure - sign(measure[0, self.reference]) * measure, 1.0))
        return blocks

    def parts_report(self, d: "Design", tol: float = ACTIVE_TOL) -> list[dict[str, Any]]:
        """Per part of the region (faces, inside) at numeric design d: its sample count, how many of
        them no leg configuration reaches (the constraints undefined there), and per constraint the
        worst g/scale over the others and where (None if none), how many of them fail it (g > FEASIBILITY_TOL)
        and how many hold it with equality (g within tol scale of zero)."""
        blocks = [(label, g.max(axis=0), scale) for label, g, scale in self.blocks(d)]
        undefined = ~np.all([np.isfinite(worst) for _, worst, _ in blocks], axis=0)
        report = []
        for part in dict.fromkeys(self.parts):
            mask = self.parts == part
            constraints = {}
            for label, worst, scale in blocks:
                kept = np.flatnonzero(mask & ~undefined)
                w = worst[kept]
                constraints[label] = {"worst": float(w.max() / scale) if len(w) else None,
                                      "worst_point": self.points[kept[np.argmax(w)]].tolist() if len(w) else None,
                                      "failing": int(np.sum(w > FEASIBILITY_TOL)),
                                      "active": int(np.sum(w > -tol * scale))}
            report.append({"part": str(part), "samples": int(mask.sum()), "unreachable": int(undefined[mask].sum()),
                           "constraints": constraints})
        return report

    def dexterity(self, d: "Design") -> dict[str, float | None]:
        """At numeric design d, over the samples: the spec's GCI (mean of 1/κ, 2-norm κ, zero where
        singular), its Frobenius twin (mean of 3/κ_F, the gci objective) and the largest κ and κ_F;
        the 2-norm values are None where the legs' wrist signs differ (workspace.measures takes one).
        Each mean over the region carries its sampling error estimate (`gci_error`,
        `gci_frobenius_error`): its change on the region sampled at half the spacing."""
        out = _dexterity_at(d, self.points)
        fine = _dexterity_at(d, self.region.samples(self.spacing / 2)[0])
        for name in ("gci", "gci_frobenius"):
            value, finer = out[name], fine[name]  # None for both or neither: the same wrists
            out[f"{name}_error"] = None if value is None or finer is None else abs(finer - value)
        return out

    def explain(self, d: "Design") -> str | None:
        """Which parts of the region fail at numeric design d, in words (None if none)."""
        failing = []
        for entry in self.parts_report(d):
            n = entry["samples"]
            bad = [f"{entry['unreachable']} of {n} samples unreachable"] if entry["unreachable"] else []
            bad += [f"{label} fails at {c['failing']} of {n} samples" for label, c in entry["constraints"].items()
                    if c["failing"]]
            if bad:
                failing.append(f"{entry['part']} ({', '.join(bad)})")
        return f"{self.region.describe()} fails on " + "; ".join(failing) if failing else None

    def describe(self) -> str:
        m = self.margins
        return (f"every sample of {self.region.describe()} (spacing {self.spacing:g} in the robot's length unit, {len(self.points)} samples) "
                f"reachable with |cos θ2| ≤ {1 - m.cos_theta2:g} and |y_k| ≤ L3 − {m.y:g}"
                + (f", Frobenius condition number ≤ {m.max_condition:g}" if m.max_condition is not None else "")
                + f", |direct| and |constraint| singularity measures ≥ {m.closure:g} without a change of sign")


def _first_sample(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """A design quantity that every sample repeats: its value at the first (designs x samples x 1 -> designs)."""
    return values[:, 0, 0]


def _no_slack(objective: ca.MX) -> NLPForm:
    """The NLP form of an objective without slack variables."""
    return NLPForm(objective, ca.MX.sym("s", 0, 1), [], [], lambda design: np.zeros(0))


@dataclass(frozen=True, eq=False)
class Gci(ObjectivePiece):
    """The region's global conditioning index, maximised (its negative minimised): the mean over
    the region's samples of 3/κ_F, κ_F = ||J||_F ||J⁻¹||_F. 3/κ_F is smooth where J is regular and
    lies in [1/κ, 3/κ] ∩ (0, 1] for the spec's 2-norm κ (1 exactly at isotropy, as 1/κ), while 1/κ
    has kinks where the two largest singular values meet, which is where isotropy lies."""

    coverage: RegionCoverage
    needs_drives = False
    per_sample = False

    @classmethod
    def of(cls, metric: str, problem: "DesignProblem") -> "Gci":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem` (which has a region)."""
        assert problem.region_coverage is not None  # the problem refused a region metric without a region
        return cls(problem.region_coverage)

    def _dexterity(self, d: "Design") -> Any:
        kappa2, = _at_points(d, self.coverage.points, condition_function(), _condition_batch(), d.geom, d.problem.branch)
        return 3 / (ca.sqrt(kappa2) if d.symbolic else np.sqrt(kappa2))

    def exact(self, d: "Design") -> ca.MX:
        return -ca.sum2(self._dexterity(d)) / len(self.coverage.points)

    def nlp(self, d: "Design") -> NLPForm:
        return _no_slack(self.exact(d))

    def value(self, d: "Design") -> ObjectiveValue:
        return ObjectiveValue(-float(np.mean(self._dexterity(d))), {})

    def describe(self) -> str:
        return REGION_METRICS["gci"]


@dataclass(frozen=True)
class Size(ObjectivePiece):
    """The legs' mean L1 + L2 + L3 (each length's mean over the legs, summed), minimised."""

    needs_drives = False

    @classmethod
    def of(cls, metric: str, problem: "DesignProblem") -> "Size":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem`."""
        return cls()

    def exact(self, d: "Design") -> ca.MX:
        g = d.geom

        def mean(name: str) -> Any:
            return reduce(operator.add, [g[i] for i in range(leg_slice(name).start, leg_slice(name).stop)]) / LEGS

        return mean("L1") + mean("L2") + mean("L3")

    def nlp(self, d: "Design") -> NLPForm:
        return _no_slack(self.exact(d))

    def value(self, d: "Design") -> ObjectiveValue:
        return ObjectiveValue(float(self.exact(d)), {})

    per_sample = True

    def sample_rows(self, d: Any) -> Any:
        """Its value at a one-sample symbolic design (the same at every sample)."""
        return self.exact(d)

    reduce = staticmethod(_first_sample)

    def describe(self) -> str:
        return REGION_METRICS["size"]


@dataclass(frozen=True)
class Mass(ObjectivePiece):
    """The moving mass, kg, minimised: the three legs' links and the platform (the base's motors
    stay on the base). It follows the lengths and sections where the robot's links take their
    masses from their sections and a density; otherwise it is the constant the robot file gives."""

    needs_drives = False
    per_sample = True

    @classmethod
    def of(cls, metric: str, problem: Any) -> "Mass":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem`."""
        return cls()

    def exact(self, d: Any) -> Any:
        from ..model.dynamics import PARAMETER_NAMES, parameter_vector

        params = parameter_vector(d.problem.robot, d.geom, d.dims)
        names = ["m_platform", *(f"leg{k + 1}_m{j + 1}" for k in range(LEGS) for j in range(LINK_COUNT))]
        return sum(params[PARAMETER_NAMES.index(name)] for name in names)

    def nlp(self, d: Any) -> NLPForm:
        return _no_slack(self.exact(d))

    def value(self, d: Any) -> ObjectiveValue:
        return ObjectiveValue(float(self.exact(d)), {})

    def sample_rows(self, d: Any) -> Any:
        """Its value at a one-sample symbolic design (the same at every sample)."""
        return self.exact(d)

    reduce = staticmethod(_first_sample)

    def describe(self) -> str:
        return DESIGN_METRICS["mass"]


@dataclass(frozen=True)
class PeakTorque(ObjectivePiece):
    """The largest motor-side torque |τ_m|, N·m, over every sample and leg (spec §9), minimised; it
    needs a drive. Its NLP form is the epigraph of the max: minimise s subject to ±τ_m ≤ s."""

    needs_drives = True
    per_sample = True

    @classmethod
    def of(cls, metric: str, problem: Any) -> "PeakTorque":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem` (which has a drive)."""
        return cls()

    def exact(self, d: Any) -> Any:
        return ca.mmax(ca.fabs(d.drives["motor_torque"]))

    def nlp(self, d: Any) -> NLPForm:
        slack, torque = ca.MX.sym("s", 1, 1), d.drives["motor_torque"]
        return NLPForm(slack, slack, [0.0], [torque - slack, -torque - slack],
                       lambda design: np.array([1.05 * np.max(np.abs(design.drives["motor_torque"]))]))

    def value(self, d: Any) -> ObjectiveValue:
        return ObjectiveValue(float(np.max(np.abs(d.drives["motor_torque"]))), {})

    def sample_rows(self, d: Any) -> Any:
        """The motor torques at a one-sample symbolic design (a row per leg)."""
        return d.drives["motor_torque"]

    @staticmethod
    def reduce(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The largest |τ_m| of each design (designs x samples x legs -> designs)."""
        return np.max(np.abs(values), axis=(1, 2))

    def describe(self) -> str:
        return DESIGN_METRICS["peak_torque"]




# --- natural frequencies (spec §12) ----------------------------------------------------------------

def frequency_points(problem: "DesignProblem") -> FloatArray:
    """Where a design's natural frequencies count: every sample of the trajectories and of the region
    (m, N x 3); InputError for a problem with neither, or a robot without the stiffness and masses."""
    robot = problem.robot
    if robot.actuated_stiffness is None:
        raise InputError(f"robot '{robot.name}' has no [stiffness] section: the natural frequencies need the "
                         "actuated joints' torsional stiffness (actuated, N·m/rad)", topic=Topic.NO_STIFFNESS)
    robot.require_inertial()
    region = np.zeros((0, 3)) if problem.region_coverage is None else problem.region_coverage.points
    points = np.vstack([problem.samples[0], region])
    if not len(points):
        raise InputError("the natural frequencies are taken over the trajectories' and the region's samples: "
                         "give a trajectory or a region")
    return points


def _lowest_frequencies(d: "Design", points: FloatArray) -> Any:
    """The lowest natural frequency at each of `points` (1 x N, Hz) at design d: the CasADi function of
    design.frequency for a symbolic one, analysis.vibration for a numeric one (NaN where undefined)."""
    from . import frequency

    if d.symbolic:
        return frequency.frequencies(d.problem, points)(d.x)
    return frequency.lowest_at(d.problem, d.x, points)[0][None, :]


@dataclass(frozen=True)
class MinFrequency(ConstraintPiece):
    """The platform's lowest natural frequency ≥ `hz`, Hz, at every sample of the trajectories and of
    the region (spec §12; a lumped model: vibration.LUMPED_NOTE). Derivatives: design.frequency
    (exact for rigid links, central differences for elastic ones)."""

    hz: float
    needs_drives = True  # evaluated only where the kinematic constraints hold, as the dynamics

    def __post_init__(self) -> None:
        if not _number(self, "hz", "minimum natural frequency") > 0:
            raise InputError(f"the minimum natural frequency must be > 0 Hz, got {self.hz}")

    def check(self, problem: "DesignProblem") -> None:
        frequency_points(problem)

    def blocks(self, d: "Design") -> list[Block]:
        f = _lowest_frequencies(d, frequency_points(d.problem))
        return [Block("minimum natural frequency", self.hz - f, self.hz)]

    def describe(self) -> str:
        return f"lowest natural frequency ≥ {self.hz:g} Hz on every sample (lumped model)"


@dataclass(frozen=True, eq=False)
class Frequency(ObjectivePiece):
    """The least of the platform's lowest natural frequencies over the samples of the trajectories and
    the region, maximised (its negative, Hz, minimised). Its NLP form is the epigraph: minimise −s
    subject to s ≤ f_i at every sample i, smooth where each f_i is."""

    points: np.ndarray
    needs_drives = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", finite_array("frequency points (N x 3, m)", self.points, (None, 3)))

    @classmethod
    def of(cls, metric: str, problem: "DesignProblem") -> "Frequency":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem`."""
        return cls(frequency_points(problem))

    def exact(self, d: "Design") -> ca.MX:
        return -ca.mmin(_lowest_frequencies(d, self.points))

    def nlp(self, d: "Design") -> NLPForm:
        s = ca.MX.sym("s", 1, 1)
        return NLPForm(-s, s, [-np.inf], [s - _lowest_frequencies(d, self.points)], self._slack_start)

    def _slack_start(self, d: "Design") -> FloatArray:
        # Inside the epigraph: a little below the least frequency.
        return np.array([0.99 * np.min(_lowest_frequencies(d, self.points))])

    def value(self, d: "Design") -> ObjectiveValue:
        return ObjectiveValue(-float(np.min(_lowest_frequencies(d, self.points))), {})

    def describe(self) -> str:
        return DESIGN_METRICS["frequency"]


# --- catalogue drives -------------------------------------------------------------------------------

@dataclass(frozen=True)
class CatalogueDrive(ConstraintPiece):
    """The robot's drive is motor `motor` with gearbox `gearbox` of `catalogue` (model.catalogue; 0-based
    indices), kept within the parts' ratings: the motor's (Ratings: RMS and peak torque, speed) and the
    gearbox's output torque, |τ| ≤ max_torque at every sample. The cost objective reads its price."""

    catalogue: Catalogue
    motor: int
    gearbox: int
    needs_drives = True

    def __post_init__(self) -> None:
        instance("catalogue", self.catalogue, Catalogue)
        count("motor index", self.motor, 0, len(self.catalogue.motors) - 1)
        count("gearbox index", self.gearbox, 0, len(self.catalogue.gearboxes) - 1)

    def check(self, problem: "DesignProblem") -> None:
        if "gear_ratio" in problem.parameters:
            raise InputError("a catalogue gearbox fixes the gear ratio: drop the design parameter gear_ratio")
        if problem.robot.drive != self.catalogue.drive(self.motor, self.gearbox, problem.robot.drive):
            raise InputError(f"robot '{problem.robot.name}' does not have the drive of {self.names}: build the problem "
                             "with design.catalogue.catalogue_problem")

    @property
    def names(self) -> str:
        """The chosen motor and gearbox, in words."""
        return (f"motor {self.catalogue.motor(self.motor).name!r} with gearbox "
                f"{self.catalogue.gearbox(self.gearbox).name!r} ({self.catalogue.origin})")

    def blocks(self, d: "Design") -> list[Block]:
        limit = self.catalogue.gearbox(self.gearbox).max_torque
        return Ratings().blocks(d) + [b._replace(label="gearbox output-torque rating")
                                      for b in TorqueBound(limit).blocks(d)]

    def describe(self) -> str:
        limit = self.catalogue.gearbox(self.gearbox).max_torque
        return f"{self.names} within the motor's ratings and the gearbox's |τ| ≤ {limit:g} N·m"


@dataclass(frozen=True)
class Cost(ObjectivePiece):
    """The catalogue price of the drives (Catalogue.cost: motor and gearbox, times the three legs, nothing
    else), minimised: a constant of the continuous design, set by the discrete choice of CatalogueDrive."""

    price: float
    needs_drives = False

    def __post_init__(self) -> None:
        if not _number(self, "price", "drive price") >= 0:
            raise InputError(f"the drive price must be >= 0, got {self.price}")

    @classmethod
    def of(cls, metric: str, problem: "DesignProblem") -> "Cost":
        """The objective `metric` (OBJECTIVES) names, of design problem `problem` (with a CatalogueDrive)."""
        choice_ = next((c for c in problem.constraints if isinstance(c, CatalogueDrive)), None)
        if choice_ is None:
            raise InputError("the cost objective is the price of catalogue drives: build the problem with "
                             "design.catalogue.catalogue_problem (a CatalogueDrive constraint)")
        return cls(choice_.catalogue.cost(choice_.motor, choice_.gearbox))

    def exact(self, d: "Design") -> ca.MX:
        return ca.MX(self.price)

    def nlp(self, d: "Design") -> NLPForm:
        return _no_slack(self.exact(d))

    def value(self, d: "Design") -> ObjectiveValue:
        return ObjectiveValue(self.price, {})

    def describe(self) -> str:
        return DESIGN_METRICS["cost"]


CONSTRAINTS = (*CONSTRAINT_PIECES, RegionCoverage, MinFrequency, CatalogueDrive)

#: The objectives beside the energy metrics and the region's: their names and what they minimise or maximise.
DESIGN_METRICS = {"mass": "minimise the moving mass (the legs' links and the platform), kg",
                  "peak_torque": "minimise the largest motor-side torque |τ_m| over every sample and leg, N·m",
                  "frequency": "maximise the least lowest natural frequency (Hz) over the samples of the "
                               "trajectories and the region",
                  "cost": "minimise the catalogue price of the drives (motor and gearbox, three legs)"}
#: The objectives that need a region (a design problem refuses them without one) and a drive.
NEEDS_REGION = {"gci"}
NEEDS_DRIVE = {*ELECTRICAL, "peak_torque"}

#: Every objective a design problem's metric may name -> its piece's class, whose `of(metric,
#: problem)` builds it: the energy metrics, the region's, then the others. A new objective joins
#: here (and NEEDS_REGION, NEEDS_DRIVE where it needs them); rrrt pareto and optimize then offer it.
OBJECTIVES: dict[str, Any] = {**dict.fromkeys(METRICS, Energy), "gci": Gci, "size": Size, "mass": Mass,
                              "peak_torque": PeakTorque, "frequency": Frequency, "cost": Cost}
