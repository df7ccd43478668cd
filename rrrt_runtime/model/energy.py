"""Energy metrics of the drives over a sampled trajectory (spec §7), each defined once.

A metric's integrand is a sum of terms, each the maximum of a few affine pieces of the drive
torques τ_k and powers P_k (a term of one piece is that piece). That single definition serves
every use:
- sampled evaluation (`energies`): the integrand as a compiled CasADi Function, trapezoidal rule;
- the exact metric as a CasADi expression of the design (`exact_integrand`);
- the NLP's smooth epigraph form (optimize.py): one slack per term and sample, s ≥ every piece.

Over a closed frictionless cycle the net work is zero, so it cannot be minimised; `positive`
(drives that cannot regenerate) is the default objective.
"""
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache, reduce
from typing import TYPE_CHECKING, TypeVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import LEGS

from ..core import defaults
from ..core.errors import InputError, Topic, describe, finite_array
from ..core.types import FloatArray, Symbolic

if TYPE_CHECKING:
    from ..compute.batch import Batch
    from .robot import Drive

#: Rows of power, torque or a piece: NumPy or CasADi alike, one kind throughout a call.
Rows = TypeVar("Rows", FloatArray, ca.SX, ca.MX)

#: A piece that is identically zero: in the epigraph form it becomes the bound s ≥ 0.
ZERO = 0.0


@dataclass(frozen=True)
class Metric:
    """An energy metric: what it integrates, its unit, and its integrand's terms, `terms(tau, P, E, back,
    shared_bus)` with P and E the drives' mechanical and electrical power rows (E None for a
    mechanical metric) and back(e) what braking power e returns (see `terms`)."""

    description: str
    unit: str
    terms: Callable
    electrical: bool = False  # of the motors' electrical power: defined only for a robot with a drive
    minimisable: bool = True  # False where no motion minimises it (the net work: potential energy plus losses)


def _sum(rows: Sequence[Rows]) -> Rows:
    return reduce(lambda a, b: a + b, rows)


#: Every energy metric by name: the one definition its description, unit and integrand come from.
ENERGY_METRICS = {
    "positive": Metric("Σ_k ∫ max(P_k, 0) dt: energy drawn by drives that cannot regenerate", "J",
                       lambda tau, P, E, back, bus: [(p, ZERO) for p in P]),
    "net": Metric("Σ_k ∫ P_k dt: signed work (zero over a closed cycle)", "J",
                  lambda tau, P, E, back, bus: [(_sum(P),)], minimisable=False),
    "absolute": Metric("Σ_k ∫ |P_k| dt: energy through the drives, both ways", "J",
                       lambda tau, P, E, back, bus: [(p, -p) for p in P]),
    "bus": Metric("∫ max(Σ_k P_k, 0) dt: drives sharing a DC bus", "J",
                  lambda tau, P, E, back, bus: [(_sum(P), ZERO)]),
    "quadratic": Metric("Σ_k ∫ τ_k² dt: copper-loss proxy", "N²·m²·s",
                        lambda tau, P, E, back, bus: [(tau[k, :] * tau[k, :],) for k in range(LEGS)]),
    "electrical": Metric("what the supply delivers to the motors, Σ_k ∫ max(P_el,k, η_r P_el,k) dt "
                         "(or the bus form if the drives share a DC bus): needs a [drive]", "J",
                         lambda tau, P, E, back, bus: [(_sum(E), back(_sum(E)))] if bus else [(e, back(e)) for e in E],
                         electrical=True),
    "electrical_bus": Metric("∫ max(Σ_k P_el,k, η_r Σ_k P_el,k) dt: motors sharing a DC bus; needs a [drive]", "J",
                             lambda tau, P, E, back, bus: [(_sum(E), back(_sum(E)))], electrical=True),
}
METRICS = {name: m.description for name, m in ENERGY_METRICS.items()}
UNITS = {name: m.unit for name, m in ENERGY_METRICS.items()}
#: Metrics of the motors' electrical power, defined only for a robot with a drive.
ELECTRICAL = tuple(name for name, m in ENERGY_METRICS.items() if m.electrical)
MECHANICAL = tuple(m for m in METRICS if m not in ELECTRICAL)
#: The metrics a motion can be planned to minimise.
MINIMISABLE = tuple(name for name, m in ENERGY_METRICS.items() if m.minimisable)
DEFAULT_METRIC = defaults.METRIC


def terms(metric: str, tau: Rows, power: Rows, electrical: Rows | None = None, regeneration: float | Rows = ZERO,
          shared_bus: bool = False) -> list[tuple[Rows | float, ...]]:
    """The integrand of `metric` as a list of terms, each a tuple of pieces whose maximum it is.

    tau, power, electrical (the motors' electrical power, for ELECTRICAL metrics): 3 x n (rows:
    drives), CasADi or NumPy; regeneration: η_r; pieces are 1 x n rows or ZERO.
    """
    if not isinstance(metric, str) or metric not in ENERGY_METRICS:
        raise InputError(f"unknown metric '{metric}'; expected one of {', '.join(METRICS)}")
    P, E, back = [power[k, :] for k in range(LEGS)], None, None
    if ENERGY_METRICS[metric].electrical:
        if electrical is None:
            raise InputError(f"the {metric} energy needs the robot's drive (gear and motor); it has none",
                             topic=Topic.NO_DRIVE)
        E = [electrical[k, :] for k in range(LEGS)]
        # Braking power P < 0 comes back scaled by η_r: max(P, η_r P) for η_r in [0, 1].
        back = (lambda e: ZERO) if regeneration is ZERO else (lambda e: regeneration * e)
    return ENERGY_METRICS[metric].terms(tau, P, E, back, shared_bus)


def exact_integrand(metric: str, tau: Symbolic, power: Symbolic, electrical: Symbolic | None = None,
                    regeneration: float | Symbolic = ZERO, shared_bus: bool = False) -> Symbolic:
    """Σ over the terms of the max of their pieces (1 x n), with CasADi's fmax: the exact metric."""
    return sum(reduce(ca.fmax, pieces) for pieces in terms(metric, tau, power, electrical, regeneration, shared_bus))  # type: ignore[return-value, misc]


def epigraph(pieces_of: Sequence[tuple[Symbolic | float, ...]], w: Symbolic, slack: Symbolic
             ) -> tuple[Symbolic | float, list[Symbolic], list[bool]]:
    """The smooth epigraph form of a metric's terms (`terms`): a term that is a max of pieces gets a
    row of slacks s ≥ each piece, and the objective integrates the slacks (and the single pieces).

    slack: the slack variables, one row per term of several pieces (epigraph_rows) and one column per
    sample; w: the quadrature weights (1 x n). Returns the objective, the constraints piece − s ≤ 0
    (1 x n each), and per slack row whether s ≥ 0 holds as its bound (a ZERO piece).
    """
    objective: Symbolic | float = 0
    constraints: list[Symbolic] = []
    nonnegative: list[bool] = []
    for pieces in pieces_of:
        if len(pieces) == 1:
            objective += ca.sum2(w * pieces[0])
            continue
        s = slack[len(nonnegative), :]
        objective += ca.sum2(w * s)
        constraints += [piece - s for piece in pieces if piece is not ZERO]
        nonnegative.append(any(piece is ZERO for piece in pieces))
    return objective, constraints, nonnegative


def epigraph_rows(pieces_of: Sequence[tuple[object, ...]]) -> int:
    """The slack rows `epigraph` needs: one per term of several pieces."""
    return sum(len(pieces) > 1 for pieces in pieces_of)


@cache
def integrand_function(shared_bus: bool | None = None) -> ca.Function:
    """(tau (3), power (3)) -> the integrand of every mechanical metric, one sample; with
    `shared_bus` (True/False: a robot with a drive), also (electrical_power (3), regeneration) ->
    the ELECTRICAL metrics after the mechanical ones."""
    tau, power = ca.SX.sym("tau", LEGS), ca.SX.sym("power", LEGS)
    inputs, names = [tau, power], ["tau", "power"]
    values = [exact_integrand(m, tau, power) for m in MECHANICAL]
    if shared_bus is not None:
        electrical, regeneration = ca.SX.sym("electrical_power", LEGS), ca.SX.sym("regeneration")
        inputs, names = inputs + [electrical, regeneration], names + ["electrical_power", "regeneration"]
        values += [exact_integrand(m, tau, power, electrical, regeneration, shared_bus) for m in ELECTRICAL]
    return ca.Function("rrrt_energy_integrands" if shared_bus is None else
                       f"rrrt_energy_integrands_{'bus' if shared_bus else 'drives'}", inputs,
                       [ca.vertcat(*values)], names, ["integrand"])


@cache
def _integrand_batch(shared_bus: bool | None = None) -> "Batch":
    from ..compute.batch import Batch

    return Batch(integrand_function(shared_bus), shared=("regeneration",))


def trapezoid_weights(t: ArrayLike) -> FloatArray:
    """w with Σ_i w_i y_i = the trapezoidal integral of samples y_i at times t_i."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w


def _integrand(tau: FloatArray, power: FloatArray, drive: "tuple[Drive, FloatArray] | None" = None
               ) -> tuple[tuple[str, ...], FloatArray]:
    """(metric names, every metric's integrand at each sample (N, metrics)); the ELECTRICAL metrics
    only with `drive` = (Drive, electrical power (N, 3))."""
    if drive is None:
        return MECHANICAL, _integrand_batch()(tau, power)[0]
    spec, electrical = drive
    return MECHANICAL + ELECTRICAL, _integrand_batch(spec.shared_bus)(tau, power, electrical, spec.regeneration)[0]


def _integrals(names: Sequence[str], integrand: FloatArray, w: FloatArray) -> dict[str, float]:
    """{name: the integral of its integrand column} with quadrature weights w."""
    with np.errstate(all="ignore"):
        values = w @ integrand
    return dict(zip(names, (float(v) for v in values)))


def integration_errors(t: ArrayLike, tau: FloatArray, power: FloatArray, drive: "tuple[Drive, FloatArray] | None" = None
                       ) -> dict[str, float]:
    """An estimate of each metric's integration error: the change when every other sample is dropped.

    For a smooth integrand the trapezoidal rule's error is a third of that change (Richardson);
    max(P, 0) and |P| have kinks, so the whole change is taken, plus the sum's round-off (N ulp of
    the integral of the absolute integrand: a periodic smooth integrand is integrated exactly by
    both rules). Fewer than 3 samples leave nothing to compare: the estimate is then inf.
    """
    t = np.asarray(t, dtype=float)
    names = MECHANICAL + (ELECTRICAL if drive is not None else ())
    if len(t) < 3:
        return dict.fromkeys(names, math.inf)
    keep = np.arange(0, len(t), 2)
    if keep[-1] != len(t) - 1:
        keep = np.r_[keep, len(t) - 1]
    # The integrand is per sample: the coarse rule's is the fine one's at the kept samples.
    names, integrand = _integrand(tau, power, drive)
    w = trapezoid_weights(t)
    fine, coarse = _integrals(names, integrand, w), _integrals(names, integrand[keep], trapezoid_weights(t[keep]))
    rounding = _integrals(names, np.abs(integrand, out=integrand), w)  # in place: a million samples are 40 MB
    eps = np.finfo(float).eps * len(t)
    return {name: abs(fine[name] - coarse[name]) + eps * rounding[name] for name in names}


def energies(t: ArrayLike, tau: ArrayLike, power: ArrayLike, drive: "tuple[Drive, ArrayLike] | None" = None,
             weights: ArrayLike | None = None) -> dict[str, float]:
    """Every metric of METRICS over the samples, by the trapezoidal rule on t unless `weights` are given.

    Parameters
    ----------
    t : array_like, shape (N,)
        The sample times, s.
    tau, power : array_like, shape (N, 3)
        The drive torques (N·m) and powers (W).
    drive : (Drive, array_like of shape (N, 3)), optional
        The drive and the motors' electrical power (W): adds the ELECTRICAL metrics.
    weights : array_like, shape (N,), optional
        Quadrature weights in place of the trapezoidal rule's.

    Returns
    -------
    dict of str to float
        {metric name: value}, in the units of UNITS.

    Raises
    ------
    InputError
        If an argument is malformed, or a metric overflows double precision.
    """
    t = finite_array("t", t, (None,))
    tau, power = (finite_array(name, v, (len(t), LEGS)) for name, v in (("tau", tau), ("power", power)))
    w = trapezoid_weights(t) if weights is None else finite_array("quadrature weights", weights, (len(t),))
    if drive is not None:
        from .robot import Drive

        if not (isinstance(drive, tuple) and len(drive) == 2 and isinstance(drive[0], Drive)):
            raise InputError(f"drive must be None or (Drive, electrical power (N, 3)), got {describe(drive)}")
        drive = (drive[0], finite_array("electrical power", drive[1], (len(t), LEGS)))
    names, integrand = _integrand(tau, power, drive)
    values = _integrals(names, integrand, w)
    bad = [name for name, v in values.items() if not np.isfinite(v)]
    if bad:
        raise InputError(f"the {', '.join(bad)} energy overflows double precision; check the magnitudes of "
                         "the trajectory (times, accelerations) and of the robot's masses and gravity")
    return values
