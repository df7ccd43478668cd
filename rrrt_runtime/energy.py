"""Energy metrics of the drives over a sampled trajectory (spec §7), trapezoidal rule.

Over a closed frictionless cycle the net work is zero, so it cannot be minimised; `positive`
(drives that cannot regenerate) is the default objective.
"""
import numpy as np

from .errors import InputError

METRICS = {
    "positive": "Σ_k ∫ max(P_k, 0) dt: energy drawn by drives that cannot regenerate",
    "net": "Σ_k ∫ P_k dt: signed work (zero over a closed cycle)",
    "absolute": "Σ_k ∫ |P_k| dt: energy through the drives, both ways",
    "bus": "∫ max(Σ_k P_k, 0) dt: drives sharing a DC bus",
    "quadratic": "Σ_k ∫ τ_k² dt: copper-loss proxy",
}
UNITS = {"positive": "J", "net": "J", "absolute": "J", "bus": "J", "quadratic": "N²·m²·s"}
DEFAULT_METRIC = "positive"


def trapezoid_weights(t):
    """w with Σ_i w_i y_i = the trapezoidal integral of samples y_i at times t_i."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += dt / 2
    w[1:] += dt / 2
    return w


def sample_integrands(tau, power):
    """Per-sample integrand of every metric, from τ (N, 3) and P (N, 3)."""
    return {
        "positive": np.maximum(power, 0).sum(axis=1),
        "net": power.sum(axis=1),
        "absolute": np.abs(power).sum(axis=1),
        "bus": np.maximum(power.sum(axis=1), 0),
        "quadratic": (tau**2).sum(axis=1),
    }


def energies(t, tau, power):
    """Every metric of METRICS over the samples, as {name: value}."""
    w = trapezoid_weights(t)
    with np.errstate(all="ignore"):
        values = {name: float(w @ y) for name, y in sample_integrands(tau, power).items()}
    bad = [name for name, v in values.items() if not np.isfinite(v)]
    if bad:
        raise InputError(f"the {', '.join(bad)} energy overflows double precision; check the magnitudes of "
                         "the trajectory (times, accelerations) and of the robot's masses and gravity")
    return values
