"""The pieces a design problem is made of: one objective and any number of constraints (ARCHITECTURE).

A piece is evaluated at a `Design` (optimize.py): symbolically, with the design parameters an
MX, for IPOPT; numerically, through the compiled functions, for scans, grids, checks and reports.
Both come from the same CasADi function, so the NLP and the exact check cannot drift apart.

A constraint's `blocks(design)` gives (label, g, scale) with g ≤ 0 feasible: g is rows x n
(columns are samples, rows legs, or one row for a per-sample quantity), CasADi for a symbolic
design and NumPy for a numeric one; `scale` sets what counts as active (g within ACTIVE_TOL scale
of zero). `needs_drives` says whether it reads the dynamics along the trajectories (evaluated
only where the kinematic constraints hold). `describe()` is the constraint in words.

The objective's `nlp(design)` gives its smooth NLP form (objective, slack variables, their lower
bounds, constraints g ≤ 0 on them, a function giving an interior slack start at a numeric
design); `value(design)` its exact value and a breakdown by trajectory; `exact(design)` the exact
value as a CasADi expression.
"""
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from . import model, structure
from .batch import Batch
from .defaults import LOAD_STATIONS, MIN_TUBE_WALL
from .errors import InputError, finite_number
from .robot import section_slices_of
from .energy import ELECTRICAL, METRICS, energies, epigraph, epigraph_rows, exact_integrand, terms


@cache
def sample_margins():
    """(p, geom, branch, [δ, δ_y]) -> 3x2 margins per leg, feasible where ≤ 0."""
    p, geom, branch, delta = ca.SX.sym("p", 3), ca.SX.sym("geom", 7), ca.SX.sym("branch", 2, 3), ca.SX.sym("delta", 2)
    _, reach, _ = model.robot_ik()(p, geom, branch)
    L3 = geom[2:5]
    cos2 = reach[:, 1] ** 2 - (1 - delta[0]) ** 2
    y = (reach[:, 0] * L3) ** 2 - (L3 - delta[1]) ** 2
    return ca.Function("rrrt_sample_margins", [p, geom, branch, delta], [ca.horzcat(cos2, y)],
                       ["p", "geom", "branch", "delta"], ["g"])


@cache
def condition_function():
    """(p, geom, branch) -> squared Frobenius condition number of θ̇1 = J ṗ."""
    p, geom, branch = ca.SX.sym("p", 3), ca.SX.sym("geom", 7), ca.SX.sym("branch", 2, 3)
    q, _, _ = model.robot_ik()(p, geom, branch)
    J = model.robot_jacobian()(p, q[:, 0], geom, branch[1, :].T)
    return ca.Function("rrrt_condition2", [p, geom, branch], [ca.sumsqr(J) * ca.sumsqr(ca.inv(J))],
                       ["p", "geom", "branch"], ["kappa2"])


@cache
def _margin_batch():
    return Batch(sample_margins(), shared=("geom", "branch", "delta"))


@cache
def _condition_batch():
    return Batch(condition_function(), shared=("geom", "branch"))


@dataclass(frozen=True)
class Reach:
    """Every sample reachable by every leg, clear of the stretched or folded leg and of |y_k| = L3:
    cos²θ2 ≤ (1 − δ)², y_k² ≤ (L3_k − δ_y)²."""

    cos_theta2: float
    y: float
    needs_drives = False

    def blocks(self, d):
        delta = [self.cos_theta2, self.y]
        if d.symbolic:
            g = sample_margins().map(d.n)(d.p.T, d.geom, d.problem.branch, delta)  # 3 x 2n
            cos2, y = g[:, 0::2], g[:, 1::2]
        else:
            g = _margin_batch()(d.p, d.geom, d.problem.branch, delta)[0]  # n x 3 x 2
            cos2, y = g[:, :, 0].T, g[:, :, 1].T
        return [("|cos θ2| margin", cos2, 1.0), ("|y| margin", y, max(d.problem.robot.geometry.L3) ** 2)]

    def describe(self):
        return f"reachable with |cos θ2| ≤ {1 - self.cos_theta2:g} and |y_k| ≤ L3 − {self.y:g}"


@dataclass(frozen=True)
class Condition:
    """The Frobenius condition number ||J||_F ||J⁻¹||_F of θ̇1 = J ṗ ≤ bound at every sample."""

    bound: float
    needs_drives = False

    def blocks(self, d):
        if d.symbolic:
            kappa2 = condition_function().map(d.n)(d.p.T, d.geom, d.problem.branch)
        else:
            kappa2 = _condition_batch()(d.p, d.geom, d.problem.branch)[0][None, :]
        return [("condition-number bound", kappa2 - self.bound ** 2, self.bound ** 2)]

    def describe(self):
        return f"Frobenius condition number ≤ {self.bound:g}"


@dataclass(frozen=True)
class ParallelClearance:
    """|det| of the legs' unit force directions and of the Hooke axes ≥ margin at every sample."""

    margin: float
    needs_drives = True

    def blocks(self, d):
        return [("parallel-singularity margin", self.margin - d.drives["closure"], 1.0)]

    def describe(self):
        return (f"|det| ≥ {self.margin:g} of the legs' unit force directions and Hooke axes "
                "(clear of parallel singularities)")


@dataclass(frozen=True)
class TorqueBound:
    """|τ_k| ≤ bound, N·m, at every sample and drive."""

    bound: float
    needs_drives = True

    def blocks(self, d):
        return [("torque bound", d.drives["tau"] ** 2 - self.bound ** 2, self.bound ** 2)]

    def describe(self):
        return f"|τ| ≤ {self.bound:g} N·m"


@dataclass(frozen=True)
class Ratings:
    """The motors within the drive's ratings: peak torque and speed at every sample, the RMS torque of
    each motor over all the trajectories."""

    needs_drives = True

    def blocks(self, d):
        drive, torque, speed, w = d.problem.robot.drive, d.drives["motor_torque"], d.drives["motor_speed"], d.weights
        blocks = []
        if drive.peak_torque is not None:
            blocks.append(("motor peak-torque rating", torque ** 2 - drive.peak_torque ** 2, drive.peak_torque ** 2))
        if drive.max_speed is not None:
            blocks.append(("motor speed rating", speed ** 2 - drive.max_speed ** 2, drive.max_speed ** 2))
        if drive.rated_torque is not None:
            mean_square = (torque ** 2 @ w.T) / float(np.sum(np.asarray(w)))
            blocks.append(("motor RMS-torque rating", mean_square - drive.rated_torque ** 2, drive.rated_torque ** 2))
        return blocks

    def describe(self):
        return "the motors within their rated RMS torque, peak torque and maximum speed"


@dataclass(frozen=True)
class Energy:
    """An energy metric of the drives (energy.METRICS) summed over the trajectories (trapezoidal rule).

    Its NLP form is the epigraph of the metric's terms (energy.epigraph): exact at the optimum and
    smooth, where the metric itself has kinks (max(P, 0), |P|).
    """

    metric: str
    needs_drives = True

    def _args(self, d):
        """The arguments of energy.terms and energy.exact_integrand at design d."""
        drives, drive = d.drives, d.problem.robot.drive
        if drive is None:
            return self.metric, drives["tau"], drives["power"]
        return (self.metric, drives["tau"], drives["power"], drives["electrical_power"], drive.regeneration,
                drive.shared_bus)

    def nlp(self, d):
        """(objective, slack MX, slack lower bound per row, [g ≤ 0], start(numeric design) -> slacks)."""
        pieces_of = terms(*self._args(d))
        slack = ca.MX.sym("s", epigraph_rows(pieces_of), d.n)
        objective, pieces_below, nonnegative = epigraph(pieces_of, d.weights, slack)
        return objective, slack, [0.0 if nn else -np.inf for nn in nonnegative], list(pieces_below), self._slack_start

    def _slack_start(self, d):
        """Slacks strictly inside their epigraph at numeric design d (the max of each term's pieces,
        pushed in): an interior start saves IPOPT most of its iterations."""
        drives = d.drives
        power = drives["electrical_power"] if self.metric in ELECTRICAL else drives["power"]
        push = 0.05 * np.max(np.abs(power))
        rows = [np.max([np.broadcast_to(np.asarray(p, dtype=float), (d.n,)) for p in pieces], axis=0)
                for pieces in terms(*self._args(d)) if len(pieces) > 1]
        return (np.vstack(rows) + push).ravel(order="F") if rows else np.zeros(0)

    def exact(self, d):
        """The exact metric as a CasADi expression of a symbolic design."""
        return ca.sum2(d.weights * exact_integrand(*self._args(d)))

    def value(self, d):
        """(exact metric, {trajectory name: {metric: value}}) at a numeric design."""
        drives, trajectories = d.drives, d.problem.trajectories
        per, total, start = {}, 0.0, 0
        for i, tr in enumerate(trajectories):
            end = start + len(tr.t)
            window = slice(start, end)
            e = energies(tr.t, drives["tau"][:, window].T, drives["power"][:, window].T,
                         None if d.drive is None else (d.drive, drives["electrical_power"][:, window].T))
            per[f"{tr.name} #{i + 1}" if sum(t.name == tr.name for t in trajectories) > 1 else tr.name] = e
            total += e[self.metric]
            start = end
        return total, per

    def describe(self):
        return METRICS[self.metric]


# --- strength (spec §10) ---------------------------------------------------------------------------

@dataclass(frozen=True)
class SafetyFactor:
    """Von Mises stress ≤ yield / factor in every link of every leg, at every sample and at `stations`
    evenly spaced stations along each link (those of structure.link_loads), from the beam loads of
    the inverse dynamics' reactions and the links' own weight and inertia (structure.strength_function,
    in its smooth squared form)."""

    factor: float
    stations: int = LOAD_STATIONS
    needs_drives = True

    def __post_init__(self):
        factor = finite_number("safety factor", self.factor)
        if not factor > 0:
            raise InputError(f"the minimum safety factor must be > 0, got {factor!r}")
        object.__setattr__(self, "factor", factor)
        object.__setattr__(self, "stations", structure.check_stations(self.stations))

    def check(self, problem):
        structure.require_structure(problem.robot)

    def _function(self, robot):
        return structure.strength_function(tuple(s.shape for s in robot.sections), self.stations,
                                           robot.friction is not None)

    def _args(self, d):
        robot = d.problem.robot
        return (*d.problem.dynamics_inputs(d.geom, d.dims), d.dims, robot.material.yield_strength / self.factor)

    def blocks(self, d):
        robot = d.problem.robot
        g = self._function(robot).map(d.n)(d.p.T, d.pd.T, d.pdd.T, *self._args(d))[0]
        g = g if d.symbolic else np.asarray(g)
        blocks, start = [], 0
        for k in range(3):  # one block per leg and link, rows its stations' margins (leg, link, margin, station)
            for j, section in enumerate(robot.sections):
                rows = structure.margin_count(section.shape) * self.stations
                blocks.append((f"safety factor of leg {k + 1} link {j + 1}", g[start:start + rows, :], 1.0))
                start += rows
        return blocks

    def von_mises(self, d):
        """The links' von Mises stresses (9 x stations per sample, stacked: 9 x stations n), Pa, at design d."""
        f = self._function(d.problem.robot).map(d.n)
        out = f(d.p.T, d.pd.T, d.pdd.T, *self._args(d))[1]
        return out if d.symbolic else np.asarray(out)

    def describe(self):
        return f"von Mises stress ≤ yield / {self.factor:g} along every link"


@dataclass(frozen=True)
class TubeWall:
    """Link `link` (0-based)'s tube keeps a wall of at least `share` of its outer diameter:
    inner ≤ (1 − 2 share) outer; the design problem adds it where the bounds allow thinner tubes."""

    link: int
    share: float = MIN_TUBE_WALL
    needs_drives = False

    def blocks(self, d):
        sections = d.problem.robot.sections
        start = section_slices_of(tuple(s.shape for s in sections))[self.link].start
        outer, inner = d.dims[start], d.dims[start + 1]
        g = inner - (1 - 2 * self.share) * outer
        return [(f"tube wall of link {self.link + 1}", g if d.symbolic else np.array([[g]]),
                 sections[self.link].dims[0])]

    def describe(self):
        return f"link {self.link + 1}'s tube wall ≥ {100 * self.share:g} % of its outer diameter"
