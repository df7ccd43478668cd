"""Pareto fronts of a design problem: pymoo explores, IPOPT polishes (issue 24).

Two to four objectives (objectives.OBJECTIVES; "energy" stands for the problem's energy metric)
are minimised together under every constraint piece of the problem. NSGA-II (two objectives) or
NSGA-III (three or four, on Das–Dennis reference directions) explores the box; each constraint
block is one pymoo inequality, its worst value over the samples over its scale. Then IPOPT
polishes every point of the last front in the continuous variables: an ε-constraint solve from
the point, minimising the first objective subject to the others at most their values there and to
every constraint, with exact derivatives of the pieces' NLP forms (NLPForm). A polished point
that does not weakly dominate its GA point (within POLISH_RTOL) is reported as not polished, with
the reason; the front is the non-dominated set of the points so obtained.

A generation's designs are evaluated through an Evaluator (distributed.py) in batches (task_size:
BATCH_DESIGNS at the least, a few per worker): `evaluate_generation` on (the pickled problem,
designs), which any process can run.
Along trajectories, the per-sample pieces and objectives come from one compiled function of
(sample, design), a design per row (compute.batch.Batch): a generation is a few C calls.

With a catalogue (model.catalogue) the motor and the gearbox, the same on every leg, are two more
variables, integers (indices into the catalogue's motors and gearboxes) beside the continuous
parameters: pymoo's mixed-variable sampling and mating (Integer and Real variables) inside
NSGA-II/III's survival. Each pair (motor, gearbox) is its own design problem
(catalogue.catalogue_problem: the pair's drive, its ratings as the CatalogueDrive constraint, its
price as the `cost` objective); a generation's designs are evaluated grouped by their pair, each
group in batches, and IPOPT polishes a front point in the continuous variables with its pair fixed.

The hypervolume of each generation's feasible front is taken against a reference point fixed for
the run: the nadir of the first generation with feasible designs (their worst value of each
objective) plus REFERENCE_MARGIN of their range in each objective. Objectives are reported as
minimised: the gci objective is −GCI (the mean of 3/κ_F over the region's samples).
"""
import hashlib
import math
import pickle
import random
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..compute.batch import Batch
from ..core.errors import InputError, choice, count, describe, flag, instance
from ..core.files import atomic_write, check_input, check_output
from ..core.progress import Progress, resolve
from ..core.tolerances import FEASIBILITY_TOL
from ..core.types import FloatArray, StrPath
from ..model.energy import DEFAULT_METRIC, METRICS
from ..model.catalogue import Catalogue
from .catalogue import catalogue_problem
from .distributed import Evaluator, SerialEvaluator
from .objectives import OBJECTIVES, CatalogueDrive, Cost
from .optimize import Design, DesignProblem, content_key, interrupts_raised, ipopt_options

#: The name that stands for the problem's energy metric (its `metric`, or DEFAULT_METRIC).
ENERGY = "energy"
#: Designs per item an Evaluator maps, at the least (a batch's compiled calls amortise over them);
#: and items per worker, at the most: a task's round trip on a cluster costs as much as tens of
#: designs, so a large generation goes in fewer, larger tasks (a few per worker, for the balance).
BATCH_DESIGNS = 64
TASKS_PER_WORKER = 4


def task_size(designs: int, workers: int) -> int:
    """Designs per item for `designs` designs on `workers` workers (evaluate_generation's items).
    The results do not depend on it: a design's are the same bits in any batch."""
    return max(BATCH_DESIGNS, math.ceil(designs / (TASKS_PER_WORKER * workers)))
#: The pymoo inequality of a constraint that is not defined at a design (NaN: an unreachable sample).
UNDEFINED = 1.0
#: A polished point counts as dominating its GA point if each objective is at most the GA's plus
#: this share of its magnitude (IPOPT meets the ε bounds to its constraint tolerance, not exactly).
POLISH_RTOL = 1e-7
#: The reference point lies this share of the first feasible generation's range beyond its nadir.
REFERENCE_MARGIN = 0.1
DEFAULT_POPULATION = 40
DEFAULT_GENERATIONS = 30
#: IPOPT's tolerance and seconds per polishing solve.
POLISH_TOL = 1e-8
POLISH_TIME_BUDGET = 60.0
CHECKPOINT_FORMAT = "rrrt-pareto-checkpoint-1"
#: The settings a resumed run must share with the checkpoint's.
_SETTINGS = ("problem", "catalogue", "objectives", "population", "generations", "seed")
#: The names of a catalogue search's discrete variables: indices into its motors and gearboxes.
DRIVE_VARIABLES = ("motor", "gearbox")
#: A catalogue choice: (motor index, gearbox index), 0-based; None for a search without a catalogue.
Pair = tuple[int, int] | None


#: The units of the objectives other than the energy metrics' (model.energy.UNITS), as minimised.
UNITS = {"gci": "1", "size": "m", "mass": "kg", "peak_torque": "N·m"}


def objective_unit(name: str, currency: str = "") -> str:
    """The unit objective `name` is reported in; `cost` is in the catalogue's `currency` (if it names one)."""
    from ..model.energy import UNITS as ENERGY_UNITS

    if name == "cost":
        return currency or "price units"
    return ENERGY_UNITS.get(name, UNITS.get(name, "1"))


def objective_names(metric: str | tuple, objectives: Sequence[str]) -> tuple[str, ...]:
    """The objectives' names as a problem's metrics: ENERGY resolved to `metric` (a problem's) if that is an
    energy metric, else to DEFAULT_METRIC; each known, two to four, none twice."""
    if isinstance(objectives, str) or not isinstance(objectives, (tuple, list)):
        raise InputError(f"objectives must be a list of 2 to 4 names, got {describe(objectives)}")
    known = (ENERGY, *OBJECTIVES)
    energy = metric if isinstance(metric, str) and metric in METRICS else DEFAULT_METRIC
    names = tuple(energy if choice("objective", name, known) == ENERGY else name for name in objectives)
    if not 2 <= len(names) <= 4:
        raise InputError(f"a Pareto front needs 2 to 4 objectives, got {len(names)} ({', '.join(names) or 'none'})")
    if len(set(names)) < len(names):
        raise InputError(f"an objective is named twice: {', '.join(names)} (energy stands for '{energy}')")
    return names


# --- evaluation of batches of designs --------------------------------------------------------------

class BatchEvaluation:
    """A problem's objectives (F, designs x objectives) and constraint margins (designs x blocks: the
    worst g over each block's samples over its scale, feasible ≤ 0) at many designs at once."""

    def __init__(self, problem: DesignProblem) -> None:
        self.problem = problem
        along = bool(problem.trajectories)
        self.pieces = problem.constraint_pieces
        self.objectives = problem.objectives
        self.sample_pieces = [p for p in self.pieces if along and p.per_sample]
        self.sample_objectives = [o for o in self.objectives if along and o.per_sample]
        # The labels and scales of the blocks of the other pieces, in order, from the robot's own design.
        start = Design(problem, np.asarray(problem.start, dtype=float))
        self._other_blocks = [[(label, scale) for label, _, scale in piece.blocks(start)]
                              for piece in self.pieces if piece not in self.sample_pieces]
        compiled: tuple[Batch | None, list, list] = self._compile() if along else (None, [], [])
        self._batch, self._sample_blocks, self._objective_rows = compiled
        blocks = [(label, scale) for label, _, scale in self._sample_blocks]
        blocks += [b for piece in self._other_blocks for b in piece]
        #: per constraint column its label (unique) and scale; the last column: "objectives defined"
        self.labels = tuple(_unique([label for label, _ in blocks]) + ["objectives defined"])
        self.scales = np.array([scale for _, scale in blocks] + [1.0])

    def _compile(self) -> tuple[Batch, list, list]:
        problem = self.problem
        x = ca.SX.sym("x", len(problem.parameters))
        sample = [ca.SX.sym(name, 3) for name in ("p", "pd", "pdd")]
        d = Design(problem, x, sample=[s.T for s in sample])
        rows, blocks, objective_rows, start = [], [], [], 0
        for piece in self.sample_pieces:
            for label, g, scale in piece.blocks(d):
                blocks.append((label, range(start, start + g.numel()), scale))
                rows.append(ca.vec(g))
                start += g.numel()
        for objective in self.sample_objectives:
            value = ca.vec(objective.sample_rows(d))
            objective_rows.append(range(start, start + value.numel()))
            rows.append(value)
            start += value.numel()
        f = ca.Function("rrrt_pareto_sample", [*sample, x], [ca.densify(ca.vertcat(*rows))], ["p", "pd", "pdd", "x"],
                        ["y"])
        return Batch(f, quick=True), blocks, objective_rows

    def __call__(self, X: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(F, margins) at the designs X (rows); F is +inf where a design is infeasible."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        B, problem = len(X), self.problem
        F = np.full((B, len(self.objectives)), np.nan)
        margins = np.full((B, len(self.labels)), np.nan)
        column = 0
        if self._batch is not None:
            p, pd, pdd, w = problem.samples
            n = len(p)
            y, = self._batch(*(np.tile(a, (B, 1)) for a in (p, pd, pdd)), np.repeat(X, n, axis=0))
            y = y.reshape(B, n, -1)
            for label, rows, scale in self._sample_blocks:
                margins[:, column] = _worst(y[:, :, rows.start:rows.stop]) / scale
                column += 1
            for objective, rows in zip(self.sample_objectives, self._objective_rows):
                with np.errstate(invalid="ignore"):
                    F[:, self.objectives.index(objective)] = objective.reduce(y[:, :, rows.start:rows.stop], w)
        others = [p for p in self.pieces if p not in self.sample_pieces]
        rest = [o for o in self.objectives if o not in self.sample_objectives]
        if others or rest:
            for i, x in enumerate(X):
                d, c = Design(problem, x), column
                for piece, blocks in zip(others, self._other_blocks):
                    for (_, g, scale), _ in zip(piece.blocks(d), blocks):
                        margins[i, c] = _worst(np.asarray(g, dtype=float)[None])[0] / scale
                        c += 1
                for objective in rest:
                    F[i, self.objectives.index(objective)] = objective.value(d).value
        margins[:, -1] = np.where(np.all(np.isfinite(F), axis=1), 0.0, np.nan)
        feasible = np.all(margins <= FEASIBILITY_TOL / self.scales, axis=1)
        F[~feasible] = np.inf
        return F, margins

    def inequalities(self, margins: FloatArray) -> FloatArray:
        """pymoo's inequalities G ≤ 0 from the margins: the same feasibility as optimize.evaluate (every g
        ≤ FEASIBILITY_TOL), UNDEFINED where a margin is not defined."""
        G = margins - FEASIBILITY_TOL / self.scales
        return np.where(np.isfinite(G), G, UNDEFINED)


def _unique(labels: list[str]) -> list[str]:
    """The labels, a repeated one numbered."""
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label} ({seen[label]})")
    return out


def _worst(g: FloatArray) -> FloatArray:
    """The largest value of each design's block (designs x ...), NaN where any is not finite."""
    flat = g.reshape(len(g), -1)
    with np.errstate(invalid="ignore"):
        return np.where(np.all(np.isfinite(flat), axis=1), flat.max(axis=1, initial=-np.inf), np.nan)


#: BatchEvaluations of the problems last seen by this process, by the digest of their pickle.
_EVALUATIONS: dict[str, BatchEvaluation] = {}
_EVALUATIONS_KEPT = 64  # a catalogue search has one problem per (motor, gearbox) pair


def evaluation_of(blob: bytes) -> BatchEvaluation:
    """The BatchEvaluation of the pickled problem `blob`, built once per process."""
    key = hashlib.sha256(blob).hexdigest()
    if key not in _EVALUATIONS:
        _EVALUATIONS[key] = BatchEvaluation(pickle.loads(blob))
        while len(_EVALUATIONS) > _EVALUATIONS_KEPT:
            del _EVALUATIONS[next(iter(_EVALUATIONS))]
    return _EVALUATIONS[key]


def evaluate_generation(item: tuple[bytes, FloatArray]) -> tuple[FloatArray, FloatArray]:
    """(F, pymoo's inequalities G) of the designs of item = (pickled problem, designs), in the worker: what
    an Evaluator maps over a generation; each problem (a catalogue pair's) scales its own constraints."""
    blob, X = item
    evaluation = evaluation_of(blob)
    F, margins = evaluation(X)
    return F, evaluation.inequalities(margins)


class _Search:
    """The problems a search evaluates: `problem` itself, or with a catalogue one per (motor, gearbox)
    pair (catalogue_problem of `problem`, which is pair (0, 0)'s), each built, pickled and compiled when
    first needed."""

    def __init__(self, problem: DesignProblem, catalogue: Catalogue | None) -> None:
        self.problem, self.catalogue = problem, catalogue
        self._problems: dict[Pair, DesignProblem] = {None: problem, **({(0, 0): problem} if catalogue else {})}
        self._blobs: dict[Pair, bytes] = {}
        self._evaluations: dict[Pair, BatchEvaluation] = {}

    def of(self, pair: Pair) -> DesignProblem:
        """The design problem of catalogue choice `pair` (None: the problem itself)."""
        if pair not in self._problems:
            assert self.catalogue is not None and pair is not None
            self._problems[pair] = catalogue_problem(self.problem, self.catalogue, *pair)
        return self._problems[pair]

    def blob(self, pair: Pair) -> bytes:
        """The pickle of pair's problem, which the workers evaluate."""
        if pair not in self._blobs:
            self._blobs[pair] = pickle.dumps(self.of(pair), protocol=pickle.HIGHEST_PROTOCOL)
        return self._blobs[pair]

    def evaluation(self, pair: Pair) -> BatchEvaluation:
        """The BatchEvaluation of pair's problem in this process (polishing and the exact checks)."""
        if pair not in self._evaluations:
            self._evaluations[pair] = BatchEvaluation(self.of(pair))
        return self._evaluations[pair]

    def variables(self) -> dict[str, Any]:
        """pymoo's variables of a catalogue search: a Real per design parameter, an Integer per part."""
        from pymoo.core.variable import Integer, Real

        assert self.catalogue is not None
        problem = self.problem
        reals = {name: Real(bounds=(lo, hi)) for name, lo, hi in zip(problem.parameters, problem.lower, problem.upper)}
        parts = (len(self.catalogue.motors), len(self.catalogue.gearboxes))
        return {**reals, **{name: Integer(bounds=(0, n - 1)) for name, n in zip(DRIVE_VARIABLES, parts)}}

    def split(self, X: Any) -> tuple[FloatArray, np.ndarray | None]:
        """pymoo's designs X as (the continuous variables, designs x parameters; the pairs, designs x 2 or
        None without a catalogue)."""
        n = len(self.problem.parameters)
        if self.catalogue is None:
            return np.asarray(X, dtype=float).reshape(len(X), n), None
        continuous = np.array([[x[name] for name in self.problem.parameters] for x in X], dtype=float)
        pairs = np.array([[x[name] for name in DRIVE_VARIABLES] for x in X], dtype=int)
        return continuous.reshape(len(X), n), pairs.reshape(len(X), 2)

    def groups(self, pairs: np.ndarray | None, size: int) -> list[tuple[Pair, np.ndarray]]:
        """The designs' rows grouped by their pair, in the pairs' order (all rows for no catalogue)."""
        if pairs is None:
            return [(None, np.arange(size))]
        return [((int(m), int(g)), np.flatnonzero(np.all(pairs == (m, g), axis=1))) for m, g in np.unique(pairs, axis=0)]


def _evaluate(evaluator: Evaluator, search: _Search, X: FloatArray, pairs: np.ndarray | None,
              shape: Any) -> tuple[FloatArray, FloatArray]:
    """(F, G) of the designs X (their pairs `pairs`): each pair's designs in batches (task_size), all
    batches in one map; `shape` is pymoo's problem (its numbers of objectives and constraints)."""
    items, rows, workers = [], [], evaluator.workers
    for pair, index in search.groups(pairs, len(X)):
        blob, size = search.blob(pair), task_size(len(index), workers)
        for i in range(0, len(index), size):
            rows.append(index[i:i + size])
            items.append((blob, X[rows[-1]]))
    results = evaluator.map(evaluate_generation, items)
    F, G = np.empty((len(X), shape.n_obj)), np.empty((len(X), shape.n_ieq_constr))
    for index, (f, g) in zip(rows, results):
        F[index], G[index] = f, g
    return F, G


# --- results ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FrontPoint:
    """A point of the front: the design, its objectives (as minimised) and constraint margins
    (label -> worst g over scale, ≤ 0 feasible), whether IPOPT polished it (and converged: kkt),
    why not (None if it did), and the GA point it came from; with a catalogue, the indices of its motor
    and gearbox (the same for the GA point: polishing keeps them)."""

    x: FloatArray
    objectives: FloatArray
    constraints: dict
    polished: bool
    kkt: bool
    reason: str | None
    ga_x: FloatArray
    ga_objectives: FloatArray
    motor: int | None = None
    gearbox: int | None = None


@dataclass(frozen=True)
class ParetoResult:
    """rrrt.pareto's result: the polished front (sorted by the first objective), the GA's last front
    (its continuous variables and objectives), the hypervolume per generation and of the polished front
    (against `reference`), and the run's settings and counts; `catalogue` the parts searched, if any."""

    problem: DesignProblem
    objectives: tuple
    front: tuple
    ga_front: tuple
    hypervolume: tuple
    polished_hypervolume: float
    reference: FloatArray | None
    #: the objectives at the robot's own design (DesignSpace.start), None if it is infeasible or the
    #: drive is a catalogue's choice (the robot's own is none of them)
    start: FloatArray | None
    seed: int
    population: int
    generations: int
    evaluations: int
    algorithm: str
    seconds: float
    catalogue: Catalogue | None = None

    def parts(self, point: FrontPoint) -> dict[str, str]:
        """The names of front point `point`'s motor and gearbox ({} without a catalogue)."""
        if self.catalogue is None:
            return {}
        assert point.motor is not None and point.gearbox is not None  # a catalogue search's point
        return {"motor": self.catalogue.motor(point.motor).name, "gearbox": self.catalogue.gearbox(point.gearbox).name}

    def data(self) -> dict[str, Any]:
        """The result as JSON-ready data (rrrt pareto --json and the demo's section; docs/pareto.md, Output)."""
        names, parameters = list(self.objectives), list(self.problem.parameters)
        currency = "" if self.catalogue is None else self.catalogue.currency

        def named(values: FloatArray) -> dict[str, float]:
            return dict(zip(names, np.asarray(values, dtype=float).tolist()))

        return {
            "trajectories": [t.name for t in self.problem.trajectories],
            "parameters": parameters,
            "objectives": names,
            "units": {name: objective_unit(name, currency) for name in names},
            "algorithm": self.algorithm,
            "front": [{"x": {**dict(zip(parameters, p.x.tolist())), **self.parts(p)}, "objectives": named(p.objectives),
                       "constraints": p.constraints, "kkt": p.kkt, "polished": p.polished, "reason": p.reason,
                       "ga_objectives": named(p.ga_objectives)} for p in self.front],
            "hypervolume": list(self.hypervolume),
            "polished_hypervolume": self.polished_hypervolume,
            "start": {"x": dict(zip(parameters, np.asarray(self.problem.start, dtype=float).tolist())),
                      "objectives": None if self.start is None else named(self.start)},
            "reference_point": None if self.reference is None else named(self.reference),
            "seed": self.seed,
            "population": self.population,
            "generations": self.generations,
            "evaluations": self.evaluations,
            "seconds": self.seconds,
        }


def non_dominated(F: FloatArray) -> FloatArray:
    """Mask of the rows of F (minimised) that no other row dominates (a duplicate keeps its first)."""
    F = np.asarray(F, dtype=float)
    below, under = F[:, None, :] <= F[None, :, :], F[:, None, :] < F[None, :, :]  # [j, i]: row j against row i
    dominates = np.all(below, axis=2) & np.any(under, axis=2)
    earlier_twin = np.all(F[:, None, :] == F[None, :, :], axis=2) & np.tri(len(F), k=-1, dtype=bool).T
    return ~np.any(dominates | earlier_twin, axis=0)


def hypervolume(F: FloatArray, reference: FloatArray | None) -> float:
    """pymoo's hypervolume of the points F (minimised) dominated by `reference`; 0 for none."""
    from pymoo.indicators.hv import HV

    F = np.asarray(F, dtype=float).reshape(-1, 0 if reference is None else len(reference))
    if reference is None or not len(F):
        return 0.0
    inside = F[np.all(F < reference, axis=1)]
    return float(HV(ref_point=reference)(inside)) if len(inside) else 0.0


def reference_point(F: FloatArray) -> FloatArray:
    """The run's reference point from the feasible designs F of its first generation with any."""
    nadir, ideal = F.max(axis=0), F.min(axis=0)
    span = np.where(nadir > ideal, nadir - ideal, np.maximum(np.abs(nadir), 1.0))
    return nadir + REFERENCE_MARGIN * span


# --- the search ------------------------------------------------------------------------------------

@dataclass
class _State:
    """What a checkpoint holds: the algorithm (population included), the generations done, the RNG
    states pymoo draws from (NumPy's and Python's global ones), the hypervolume history, the
    evaluation count and the reference point; `settings` identify the run."""

    settings: dict
    algorithm: Any
    generation: int
    rng: tuple
    hypervolume: list
    evaluations: int
    reference: FloatArray | None


@contextmanager
def _rng(state: _State) -> Iterator[None]:
    """pymoo draws from the global RNGs: the run's own states inside, the caller's kept outside."""
    outside = np.random.get_state(), random.getstate()
    np.random.set_state(state.rng[0])
    random.setstate(state.rng[1])
    try:
        yield
    finally:
        state.rng = np.random.get_state(), random.getstate()
        np.random.set_state(outside[0])
        random.setstate(outside[1])


def _algorithm(n_objectives: int, population: int, mixed: bool) -> Any:
    """NSGA-II or NSGA-III; `mixed`: with pymoo's mixed-variable sampling, mating (SBX and polynomial
    mutation, rounded for the integers) and duplicate elimination, under the algorithm's own selection
    and survival."""
    from pymoo.algorithms.moo.nsga2 import NSGA2, binary_tournament
    from pymoo.algorithms.moo.nsga3 import NSGA3, comp_by_cv_then_random
    from pymoo.core.mixed import MixedVariableDuplicateElimination, MixedVariableMating, MixedVariableSampling
    from pymoo.operators.selection.tournament import TournamentSelection
    from pymoo.util.ref_dirs import get_reference_directions

    def operators(compare: Any) -> dict[str, Any]:
        if not mixed:
            return {}
        selection = TournamentSelection(func_comp=compare)
        return {"sampling": MixedVariableSampling(), "eliminate_duplicates": MixedVariableDuplicateElimination(),
                "mating": MixedVariableMating(selection=selection,
                                              eliminate_duplicates=MixedVariableDuplicateElimination())}

    if n_objectives == 2:
        return NSGA2(pop_size=population, **operators(binary_tournament))
    # As many Das–Dennis directions as the population holds.
    partitions = max(p for p in range(1, population + 1) if math.comb(p + n_objectives - 1, n_objectives - 1) <= population)
    return NSGA3(get_reference_directions("das-dennis", n_objectives, n_partitions=partitions), pop_size=population,
                 **operators(comp_by_cv_then_random))


def _new_state(settings: dict, search: _Search, evaluation: BatchEvaluation) -> _State:
    from pymoo.core.problem import Problem

    problem, mixed = search.problem, search.catalogue is not None
    algorithm = _algorithm(len(settings["objectives"]), settings["population"], mixed)
    outside = np.random.get_state(), random.getstate()
    n_obj, n_ieq_constr = len(settings["objectives"]), len(evaluation.labels)
    if mixed:
        shape = Problem(vars=search.variables(), n_obj=n_obj, n_ieq_constr=n_ieq_constr)
    else:
        shape = Problem(n_var=len(problem.parameters), n_obj=n_obj, n_ieq_constr=n_ieq_constr,
                        xl=np.asarray(problem.lower, dtype=float), xu=np.asarray(problem.upper, dtype=float))
    algorithm.setup(shape, termination=("n_gen", settings["generations"]), seed=settings["seed"], verbose=False)
    state = _State(settings, algorithm, 0, (np.random.get_state(), random.getstate()), [], 0, None)
    np.random.set_state(outside[0])
    random.setstate(outside[1])
    return state


def _load(resume: StrPath, settings: dict) -> _State:
    """The state of checkpoint `resume`, refused unless it is one of this very run."""
    path = check_input(resume, "checkpoint", "a checkpoint written by rrrt pareto --checkpoint")
    try:
        with open(path, "rb") as fh:
            state = pickle.load(fh)
    except FileNotFoundError:
        raise InputError(f"checkpoint {path} does not exist; expected a file written by --checkpoint") from None
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as exc:
        raise InputError(f"checkpoint {path} cannot be read ({exc}); expected a file written by --checkpoint") from None
    if not (isinstance(state, dict) and state.get("format") == CHECKPOINT_FORMAT):
        raise InputError(f"{path} is not a checkpoint of rrrt pareto (format {CHECKPOINT_FORMAT})")
    state = state["state"]
    differ = [name for name in _SETTINGS if state.settings[name] != settings[name]]
    if differ:
        raise InputError(f"checkpoint {path} is of another run: its {', '.join(differ)} differ; resume with the "
                         "problem, catalogue, objectives, population, generations and seed it was written with")
    return state


def _save(path: Path, state: _State) -> None:
    with atomic_write(path, "wb") as fh:
        pickle.dump({"format": CHECKPOINT_FORMAT, "state": state}, fh, protocol=pickle.HIGHEST_PROTOCOL)


def pareto(problem: DesignProblem, objectives: Sequence[str], population: int = DEFAULT_POPULATION,
           generations: int = DEFAULT_GENERATIONS, seed: int = 0, evaluator: Evaluator | None = None,
           checkpoint: StrPath | None = None, resume: StrPath | None = None, progress: Progress | None = None,
           overwrite: bool = False, catalogue: Catalogue | None = None) -> ParetoResult:
    """The Pareto front of `objectives` over the design problem's box, under all its constraints.

    Parameters
    ----------
    problem : DesignProblem
        The design space, trajectories, region and constraint pieces; its metric names the energy
        metric that "energy" stands for.
    objectives : sequence of str
        2 to 4 names of objectives.OBJECTIVES (or "energy"), all minimised (gci as −GCI).
    population, generations : int
        NSGA-II's (2 objectives) or NSGA-III's (3-4) population and number of generations.
    seed : int
        The seed (≥ 0) of pymoo's random draws: the same seed gives the same front.
    evaluator : Evaluator, optional
        Where the generations' batches are evaluated (default: a SerialEvaluator, in this process).
    checkpoint : path, optional
        A file the run's state is written to, atomically, after each generation.
    resume : path, optional
        A checkpoint of the same run (problem, objectives, population, generations, seed) to go on from.
    progress : core.progress.Progress, optional
        Reports each generation (the hypervolume as its status) and each polishing solve.
    overwrite : bool
        Whether an existing `checkpoint` (other than `resume`) may be replaced.
    catalogue : Catalogue, optional
        Motors and gearboxes (model.catalogue.load_catalogue) to choose from: the motor and the gearbox,
        the same on every leg, become two integer variables beside the continuous ones, the chosen
        parts' ratings constraints (CatalogueDrive) and `cost` an objective one may name. The problem
        must not take gear_ratio as a design parameter (the gearbox fixes it); its robot's drive, if
        any, gives only the electrical set-up (regeneration, shared bus).

    Returns
    -------
    ParetoResult

    Raises
    ------
    InputError
        Before any work, for an unknown objective, fewer than 2 or more than 4, an objective the
        problem cannot serve (a drive's or a region's without one, cost without a catalogue), a
        gear_ratio parameter with a catalogue, a bad count or seed, or a checkpoint that exists or
        is of another run.

    Examples
    --------
    >>> import rrrt_runtime as rrrt
    >>> from rrrt_runtime.model.trajectory import circle
    >>> problem = rrrt.DesignProblem(rrrt.preset("thesis-dynamics"), circle(samples=21), ("L1", "L3"),
    ...                              (0.3, 0.6), (0.6, 1.2))
    >>> result = rrrt.pareto(problem, ["energy", "size"], population=8, generations=2)  # doctest: +SKIP
    >>> from rrrt_runtime.model.catalogue import example_catalogue
    >>> result = rrrt.pareto(problem, ["energy", "cost"], catalogue=example_catalogue())  # doctest: +SKIP
    >>> [(p.motor, p.gearbox) for p in result.front]  # doctest: +SKIP
    """
    begin = time.perf_counter()
    instance("problem", problem, DesignProblem)
    names = objective_names(problem.metric, objectives)
    if catalogue is not None:
        # The problem of the first pair stands for all: its checks are every pair's (the same pieces).
        problem = catalogue_problem(problem, instance("catalogue", catalogue, Catalogue), 0, 0)
    elif "cost" in names and not any(isinstance(c, CatalogueDrive) for c in problem.constraints):
        raise InputError("the cost objective is the catalogue price of the drives: give a catalogue "
                         "(rrrt pareto --catalogue FILE)")
    problem = replace(problem, metric=names)
    population = count("population", population, 4, 100_000)
    generations = count("generations", generations, 1, 100_000)
    seed = count("seed", seed, 0, 2 ** 32 - 1)
    overwrite = flag("overwrite", overwrite)
    if evaluator is not None and not isinstance(evaluator, Evaluator):
        raise InputError(f"evaluator must have map(function, items) and close(), got {describe(evaluator)}")
    target = None
    if checkpoint is not None:
        same = resume is not None and Path(resume).exists() and Path(checkpoint).exists() and \
            Path(checkpoint).samefile(resume)
        target = check_output(checkpoint, overwrite or same, "give --force to replace it, or --resume it")
    settings = {"problem": content_key(problem), "catalogue": None if catalogue is None else content_key(catalogue),
                "objectives": names, "population": population, "generations": generations, "seed": seed}
    loaded = None if resume is None else _load(resume, settings)
    progress = resolve(progress)
    search = _Search(problem, catalogue)
    evaluation = search.evaluation(None)
    state = loaded or _new_state(settings, search, evaluation)
    own = evaluator is None
    evaluator = SerialEvaluator() if evaluator is None else evaluator
    kind = "NSGA-II" if len(names) == 2 else "NSGA-III"
    try:
        with progress.start(f"{kind} generations", generations, "generation") as bar:
            bar.update(state.generation, f"resumed at generation {state.generation}" if loaded else None)
            while state.generation < generations:
                size = _generation(state, search, evaluator)
                if target is not None:
                    _save(target, state)
                bar.update(1, f"hypervolume {state.hypervolume[-1]:.6g}, {size} on the front")
        X, pairs, F = _ga_front(state, search)
        front = _polish(search, X, pairs, F, progress)
    finally:
        if own:
            evaluator.close()
    reference = state.reference
    start = None
    if catalogue is None:
        (start,), _ = evaluation(np.asarray(problem.start, dtype=float)[None])
    return ParetoResult(problem, names, tuple(front), tuple(zip(X, F)), tuple(state.hypervolume),
                        hypervolume(np.array([p.objectives for p in front]), reference), reference,
                        start if start is not None and np.all(np.isfinite(start)) else None, seed, population,
                        generations, state.evaluations, kind, time.perf_counter() - begin, catalogue)


def prepare(problem: DesignProblem, objectives: Sequence[str]) -> None:
    """Compile into the cache the batched evaluation that `pareto(problem, objectives)` (without a
    catalogue) evaluates its generations with, so that a caller can start the compile early (the demo
    does, on another thread).

    Parameters
    ----------
    problem : DesignProblem
        The problem `pareto` will search.
    objectives : sequence of str
        The objectives it will be given.

    Examples
    --------
    >>> import rrrt_runtime as rrrt
    >>> from rrrt_runtime.design.pareto import prepare
    >>> problem = rrrt.DesignProblem(rrrt.preset("thesis-dynamics"), rrrt.circle(samples=21), ("L1", "L3"),
    ...                              (0.3, 0.6), (0.6, 1.2))
    >>> prepare(problem, ["energy", "size"])  # doctest: +SKIP
    """
    BatchEvaluation(replace(instance("problem", problem, DesignProblem),
                            metric=objective_names(problem.metric, objectives)))


def _generation(state: _State, search: _Search, evaluator: Evaluator) -> int:
    """One generation: pymoo asks, the evaluator evaluates, pymoo tells; the hypervolume noted. Returns
    the size of the front."""
    with _rng(state):
        offspring = state.algorithm.ask()
    X, pairs = search.split(offspring.get("X"))
    F, G = _evaluate(evaluator, search, X, pairs, state.algorithm.problem)
    offspring.set("F", F, "G", G)
    with _rng(state):
        state.algorithm.tell(infills=offspring)
    state.generation += 1
    state.evaluations += len(X)
    feasible = F[np.all(np.isfinite(F), axis=1)]
    if state.reference is None and len(feasible):
        state.reference = reference_point(feasible)
    front = _ga_front(state, search)[2]
    state.hypervolume.append(hypervolume(front, state.reference))
    return len(front)


def _ga_front(state: _State, search: _Search) -> tuple[FloatArray, np.ndarray | None, FloatArray]:
    """The feasible non-dominated designs of the algorithm's population: their continuous variables, their
    pairs (None without a catalogue) and their objectives."""
    opt = state.algorithm.opt
    X, pairs = search.split(opt.get("X") if opt is not None else [])
    F = opt.get("F") if opt is not None and len(opt) else np.zeros((0, state.algorithm.problem.n_obj))
    keep = np.all(np.isfinite(F), axis=1)
    keep[keep] = non_dominated(F[keep])
    return X[keep], None if pairs is None else pairs[keep], F[keep]


# --- polishing -------------------------------------------------------------------------------------

class _Polish:
    """IPOPT's ε-constraint NLP: minimise the first objective over [x, slacks] subject to every
    constraint piece, each objective's NLP form, and the others' objectives ≤ ε (a parameter). The
    cost of a catalogue choice is a constant of x: the first other objective is minimised in its
    place, and it bounds nothing."""

    def __init__(self, problem: DesignProblem) -> None:
        self.problem, self.n = problem, len(problem.parameters)
        x = ca.MX.sym("x", self.n)
        d = Design(problem, x)
        forms = [o.nlp(d) for o in problem.objectives]
        varying = [j for j, o in enumerate(problem.objectives) if not isinstance(o, Cost)]
        lead, self.bounded = varying[0], varying[1:]
        eps = ca.MX.sym("eps", len(self.bounded))
        g = [ca.vec(b.g) for piece in problem.constraint_pieces for b in piece.blocks(d)]
        g += [ca.vec(c) for form in forms for c in form.constraints]
        g += [forms[j].objective - eps[i] for i, j in enumerate(self.bounded)]
        self.forms = forms
        self.lbz = np.concatenate([problem.lower, *(np.tile(f.slack_lower, f.slack.shape[1]) for f in forms)])
        self.ubz = np.concatenate([problem.upper, np.full(len(self.lbz) - self.n, np.inf)])
        z = ca.vertcat(x, *(ca.vec(f.slack) for f in forms))
        gg = ca.vertcat(*g)
        self.ng = gg.shape[0]
        self.solver = ca.nlpsol("rrrt_pareto_polish", "ipopt", {"x": z, "f": forms[lead].objective, "g": gg, "p": eps},
                                ipopt_options(POLISH_TOL, POLISH_TIME_BUDGET))

    def run(self, x0: FloatArray, f0: FloatArray) -> tuple[FloatArray, str, bool]:
        """(x, IPOPT's status, success) of the solve from x0 with ε the bounded objectives' values in f0."""
        d = Design(self.problem, x0)
        with np.errstate(all="ignore"):
            starts = [np.asarray(f.slack_start(d), dtype=float).ravel() for f in self.forms]
        s0 = np.concatenate(starts) if starts else np.zeros(0)
        if not np.all(np.isfinite(s0)):
            s0 = np.zeros(len(self.lbz) - self.n)
        with interrupts_raised():
            sol = self.solver(x0=np.concatenate([x0, s0]), lbx=self.lbz, ubx=self.ubz, ubg=np.zeros(self.ng),
                              p=f0[self.bounded])
        stats = self.solver.stats()
        return np.asarray(sol["x"]).ravel()[:self.n], str(stats["return_status"]), bool(stats["success"])


def _polish(search: _Search, X: FloatArray, pairs: np.ndarray | None, F: FloatArray,
             progress: Progress) -> list[FrontPoint]:
    """Every GA point polished in its continuous variables, its pair kept (or not polished, with the
    reason), the non-dominated ones by the first objective."""
    names = search.problem.metrics
    if not len(X):
        return []
    groups = search.groups(pairs, len(X))
    solvers = {}
    with progress.start("setting up IPOPT: the ε-constraint NLP", len(groups), "problem") as bar:
        for pair, _ in groups:
            solvers[pair] = _Polish(search.of(pair))
            bar.update(1)
    points = []
    with progress.start("IPOPT polishing the front", len(X), "point") as bar:
        for pair, index in groups:
            solve, evaluation = solvers[pair], search.evaluation(pair)
            for x0, f0 in zip(X[index], F[index]):
                x, status, success = solve.run(np.asarray(x0, dtype=float), f0)
                (f,), (margins,) = evaluation(x[None])
                worse = [f"worse in {name} ({a:.6g} > {b:.6g})" for name, a, b in zip(names, f, f0)
                         if not a <= b + POLISH_RTOL * max(abs(b), 1.0)]
                reason = (f"IPOPT: {status}" if not success else "infeasible at the exact check"
                          if not np.all(np.isfinite(f)) else "; ".join(worse) if worse else None)
                if reason is not None:
                    x, f = np.asarray(x0, dtype=float), f0
                    (_,), (margins,) = evaluation(x[None])
                points.append(FrontPoint(x, np.asarray(f, dtype=float),
                                         dict(zip(evaluation.labels[:-1], margins[:-1].tolist())), reason is None,
                                         reason is None and success, reason, np.asarray(x0, dtype=float),
                                         np.asarray(f0, dtype=float), *(pair or (None, None))))
                bar.update(1, "polished" if reason is None else reason)
    keep = non_dominated(np.array([p.objectives for p in points]))
    return sorted((p for p, k in zip(points, keep) if k), key=lambda p: tuple(p.objectives))
