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
from functools import cache, reduce

import casadi as ca
import numpy as np

from . import defaults
from .errors import InputError

METRICS = {
    "positive": "Σ_k ∫ max(P_k, 0) dt: energy drawn by drives that cannot regenerate",
    "net": "Σ_k ∫ P_k dt: signed work (zero over a closed cycle)",
    "absolute": "Σ_k ∫ |P_k| dt: energy through the drives, both ways",
    "bus": "∫ max(Σ_k P_k, 0) dt: drives sharing a DC bus",
    "quadratic": "Σ_k ∫ τ_k² dt: copper-loss proxy",
}
UNITS = {"positive": "J", "net": "J", "absolute": "J", "bus": "J", "quadratic": "N²·m²·s"}
DEFAULT_METRIC = defaults.METRIC
#: A piece that is identically zero: in the epigraph form it becomes the bound s ≥ 0.
ZERO = 0.0


def terms(metric, tau, power):
    """The integrand of `metric` as a list of terms, each a tuple of pieces whose maximum it is.

    tau, power: 3 x n (rows: drives), CasADi or NumPy; pieces are 1 x n rows or ZERO.
    """
    P = [power[k, :] for k in range(3)]
    if metric == "positive":
        return [(p, ZERO) for p in P]
    if metric == "net":
        return [(P[0] + P[1] + P[2],)]
    if metric == "absolute":
        return [(p, -p) for p in P]
    if metric == "bus":
        return [(P[0] + P[1] + P[2], ZERO)]
    if metric == "quadratic":
        return [(tau[k, :] * tau[k, :],) for k in range(3)]
    raise InputError(f"unknown metric '{metric}'; expected one of {', '.join(METRICS)}")


def exact_integrand(metric, tau, power):
    """Σ over the terms of the max of their pieces (1 x n), with CasADi's fmax: the exact metric."""
    return sum(reduce(ca.fmax, pieces) for pieces in terms(metric, tau, power))


@cache
def integrand_function():
    """(tau (3), power (3)) -> the integrand of every metric of METRICS, one sample."""
    tau, power = ca.SX.sym("tau", 3), ca.SX.sym("power", 3)
    values = [exact_integrand(m, tau, power) for m in METRICS]
    return ca.Function("rrrt_energy_integrands", [tau, power], [ca.vertcat(*values)], ["tau", "power"],
                       ["integrand"])


@cache
def _integrand_batch():
    from .batch import Batch

    return Batch(integrand_function())


def trapezoid_weights(t):
    """w with Σ_i w_i y_i = the trapezoidal integral of samples y_i at times t_i."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w


def _integrals(t, tau, power, magnitude=False):
    """Every metric's trapezoidal integral over the samples, {name: value}; with `magnitude`, the
    integral of the integrand's absolute value instead (the scale of its round-off)."""
    (integrand,) = _integrand_batch()(tau, power)
    with np.errstate(all="ignore"):
        values = trapezoid_weights(t) @ (np.abs(integrand) if magnitude else integrand)
    return dict(zip(METRICS, (float(v) for v in values)))


def integration_errors(t, tau, power):
    """An estimate of each metric's integration error: the change when every other sample is dropped.

    For a smooth integrand the trapezoidal rule's error is a third of that change (Richardson);
    max(P, 0) and |P| have kinks, so the whole change is taken, plus the sum's round-off (N ulp of
    the integral of the absolute integrand: a periodic smooth integrand is integrated exactly by
    both rules). Fewer than 3 samples leave nothing to compare: the estimate is then inf.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        return dict.fromkeys(METRICS, math.inf)
    keep = np.unique(np.r_[np.arange(0, len(t), 2), len(t) - 1])
    fine, coarse = _integrals(t, tau, power), _integrals(t[keep], np.asarray(tau)[keep], np.asarray(power)[keep])
    rounding = _integrals(t, tau, power, magnitude=True)
    eps = np.finfo(float).eps * len(t)
    return {name: abs(fine[name] - coarse[name]) + eps * rounding[name] for name in METRICS}


def energies(t, tau, power):
    """Every metric of METRICS over the samples, from τ (N, 3) and P (N, 3), as {name: value}."""
    values = _integrals(t, tau, power)
    bad = [name for name, v in values.items() if not np.isfinite(v)]
    if bad:
        raise InputError(f"the {', '.join(bad)} energy overflows double precision; check the magnitudes of "
                         "the trajectory (times, accelerations) and of the robot's masses and gravity")
    return values
