"""Platform trajectories of the 3-RRRT robot: sampled position, velocity and acceleration.

SI units throughout (m, s), base frame, z up. A trajectory is a list of samples, not a function:
the dynamics evaluates the model at each sample time.

CSV format (`from_csv` / `to_csv`, the header convention of core.csvfile): optional comment lines
starting with '#', then the header, then one sample per line:

    t [s],x [m],y [m],z [m],vx [m/s],vy [m/s],vz [m/s],ax [m/s^2],ay [m/s^2],az [m/s^2]
    0.0,0.2,0.0,1.0,0.0,0.6283185307179586,0.0,-1.9739208802178716,0.0,0.0

The reader also takes the columns without their units (`t,x,y,...`: then in these units) and
among other columns, in any order.
"""
import math
import numbers
import os
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..core.defaults import CIRCLE, PICK_AND_PLACE, PICK_AND_PLACE_SAMPLES, SAMPLES
from ..core.errors import InputError, RRRTWarning, describe, finite_number, instance
from ..core.csvfile import header, read_columns
from ..core.files import atomic_write, check_output
from ..core.tolerances import MAX_MAGNITUDE, TRAJECTORY_ACCELERATION_TOL, TRAJECTORY_VELOCITY_TOL
from ..core.types import FloatArray, StrPath, Symbolic
from .feasibility import require_above_base

#: The columns of a trajectory file: (name, unit) (core.csvfile's convention).
COLUMNS = (("t", "s"), ("x", "m"), ("y", "m"), ("z", "m"), ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
           ("ax", "m/s^2"), ("ay", "m/s^2"), ("az", "m/s^2"))
HEADER = header(COLUMNS)
LAWS = ("cycloidal", "quintic")


class MotionFunction(Protocol):
    """A planned trajectory's motion as a function of time: motion(t, xp) -> (p, pd, pdd), (N, 3)
    arrays at times t (N,) for xp = numpy, 3x1 expressions of a symbolic t for xp = casadi."""

    @overload
    def __call__(self, t: FloatArray, xp: ModuleType) -> tuple[FloatArray, FloatArray, FloatArray]: ...
    @overload
    def __call__(self, t: Symbolic, xp: ModuleType) -> tuple[Symbolic, Symbolic, Symbolic]: ...


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no truth value; compare with np.array_equal
class Trajectory:
    """Samples of a platform trajectory, validated and read-only.

    Parameters
    ----------
    name : str
        Label used in reports and plots (for a CSV file: its stem).
    t : array_like, shape (N,)
        Sample times in s, strictly increasing, N >= 2.
    p, pd, pdd : array_like, shape (N, 3)
        Platform position (m), velocity (m/s) and acceleration (m/s^2) in the base frame.
    motion : MotionFunction or None
        The motion as a function of time, for a planned trajectory (circle, pick_and_place); None
        for samples alone (a file's).

    Raises
    ------
    InputError
        If a field is malformed: t not strictly increasing, arrays of the wrong shape, or not finite.
    UnreachableError
        If a sample lies on or below the base plane (p3 <= 0).

    Examples
    --------
    >>> tr = Trajectory("still", [0.0, 1.0], [[0, 0, 1]] * 2, [[0, 0, 0]] * 2, [[0, 0, 0]] * 2)
    >>> tr.duration
    1.0
    """

    name: str
    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    #: The motion as a function of time, motion(t, xp) -> (p, pd, pdd), for a planned trajectory
    #: (None for samples from a file): xp = numpy gives (N, 3) arrays at times t (N,), xp = casadi
    #: 3x1 expressions of a symbolic t (the forward dynamics' reference). Planned motions are data
    #: (CircleMotion, PointToPointMotion), so a trajectory pickles.
    motion: MotionFunction | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InputError(f"trajectory name must be a string, got {describe(self.name)}")
        where = f"trajectory '{self.name}'"
        if self.motion is not None and not callable(self.motion):
            raise InputError(f"{where}: motion must be None or a function motion(t, xp) -> (p, pd, pdd), "
                             f"got {describe(self.motion)}")
        t = _float_array(where, "t", self.t)
        if t.ndim != 1 or t.size < 2:
            raise InputError(f"{where}: t must be a 1-D array of N >= 2 sample times, got shape {t.shape}")
        for field in ("t", "p", "pd", "pdd"):
            value = t if field == "t" else _float_array(where, field, getattr(self, field))
            if field != "t" and value.shape != (t.size, 3):
                raise InputError(
                    f"{where}: {field} has shape {value.shape}; expected (N, 3) = ({t.size}, 3) to match t"
                )
            bad = np.argwhere(~np.isfinite(value))
            if bad.size:
                raise InputError(f"{where}: {field} is not finite at index {tuple(bad[0].tolist())}; expected finite numbers")
            value.setflags(write=False)
            object.__setattr__(self, field, value)
        steps = np.flatnonzero(np.diff(t) <= 0)
        if steps.size:
            i = int(steps[0]) + 1
            raise InputError(
                f"{where}: t must be strictly increasing, but t[{i}] = {float(t[i])!r} s follows t[{i - 1}] = {float(t[i - 1])!r} s"
            )
        require_above_base(self.p, where)

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickled: the arrays read-only again (pickle restores them writeable)."""
        for name, value in state.items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return f"Trajectory(name={self.name!r}, samples={self.t.size}, t=[{self.t[0]:g}, {self.t[-1]:g}] s)"

    def part(self, start: int, stop: int) -> "Trajectory":
        """Samples start .. stop - 1 (at least 2) as a Trajectory that shares this one's read-only
        arrays: a run of valid samples is valid, so nothing is copied or checked again."""
        if not 0 <= start <= stop - 2 <= self.t.size - 2:
            raise InputError(f"trajectory '{self.name}': part({start}, {stop}) is not a run of at least 2 of its "
                             f"{self.t.size} samples")
        part = object.__new__(Trajectory)
        for f in fields(self):  # the motion is a function of time: the same for any run of samples
            value = getattr(self, f.name)
            object.__setattr__(part, f.name, value[start:stop] if f.name in ("t", "p", "pd", "pdd") else value)
        return part

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, in s."""
        return float(self.t[-1] - self.t[0])

    def inconsistency(self) -> dict[str, tuple[float, int]]:
        """How far the velocities and accelerations contradict the positions and velocities.

        Returns {"velocity": (relative mismatch, sample i), "acceleration": (..., i)}: the largest
        mismatch between samples i and i + 1, relative to the largest step of the motion. The
        velocity check is the corrected trapezoidal rule p_i+1 − p_i = h (v_i + v_i+1)/2 −
        h² (a_i+1 − a_i)/12, exact to O(h⁵); the acceleration check the plain trapezoidal rule
        v_i+1 − v_i = h (a_i + a_i+1)/2, exact to O(h³). Smooth motion sampled at six or more
        samples per period stays below 1e-3 and 0.1 respectively.
        """
        h = np.diff(self.t)[:, None]
        steps = np.diff(self.p, axis=0), np.diff(self.pd, axis=0)
        residuals = (steps[0] - h * (self.pd[1:] + self.pd[:-1]) / 2 + h ** 2 * (self.pdd[1:] - self.pdd[:-1]) / 12,
                     steps[1] - h * (self.pdd[1:] + self.pdd[:-1]) / 2)
        rates = (h * np.abs(self.pd).max(), h * np.abs(self.pdd).max())
        out: dict[str, tuple[float, int]] = {}
        for name, step, residual, rate in zip(("velocity", "acceleration"), steps, residuals, rates):
            scale = max(np.abs(step).max(), rate.max(), np.finfo(float).tiny)
            worst = np.abs(residual).max(axis=1)
            i = int(np.argmax(worst))
            out[name] = (float(worst[i] / scale), i)
        return out


def evenly_spaced(t0: float, t1: float, samples: int) -> FloatArray:
    """Sample times from t0 to t1, both included.

    Parameters
    ----------
    t0, t1 : float
        First and last time in s, t1 > t0.
    samples : int
        Number of samples, >= 2.

    Returns
    -------
    numpy.ndarray, shape (samples,)

    Example
    -------
    >>> evenly_spaced(0.0, 1.0, 3).tolist()
    [0.0, 0.5, 1.0]
    """
    t0, t1 = finite_number("t0", t0), finite_number("t1", t1)
    if t1 <= t0:
        raise InputError(f"the end time t1 = {t1!r} s must be greater than the start time t0 = {t0!r} s")
    return np.linspace(t0, t1, _samples(samples))


def circle(radius: float = CIRCLE["radius"], height: float = CIRCLE["height"], omega: float = CIRCLE["omega"],
           duration: float = CIRCLE["duration"], samples: int = SAMPLES, centre: tuple[float, float] = (0.0, 0.0)
           ) -> "Trajectory":
    """The thesis circle (spec §6): x = cx + radius cos(omega t), y = cy + radius sin(omega t), z = height.

    The defaults are the thesis example: one revolution of radius 0.2 m at z = 1 m in 2 s.

    Parameters
    ----------
    radius : float
        Circle radius in m, >= 0.
    height : float
        Constant z of the platform in m.
    omega : float
        Angular rate in rad/s (negative: clockwise seen from above).
    duration : float
        Length of the trajectory in s, > 0.
    samples : int
        Number of samples, evenly spaced over [0, duration], both ends included; >= 2.
    centre : (float, float)
        (cx, cy) of the circle in m.

    Returns
    -------
    Trajectory
        Named "circle", with the exact velocity and acceleration.

    Raises
    ------
    InputError
        If a parameter is not a finite number in its range, or `samples` not an integer >= 2.
    UnreachableError
        If the circle reaches down to the base plane (height <= 0).

    Examples
    --------
    >>> tr = circle()
    >>> tr.p.shape, tr.duration
    ((201, 3), 2.0)
    """
    radius = finite_number("radius", radius, MAX_MAGNITUDE)
    if radius < 0:
        raise InputError(f"radius must be >= 0 m, got {radius!r}")
    height, omega = finite_number("height", height, MAX_MAGNITUDE), finite_number("omega", omega, MAX_MAGNITUDE)
    duration = _positive("duration", duration)
    cx, cy = _centre(centre)
    t = evenly_spaced(0.0, duration, samples)
    t.setflags(write=False)  # computed here: handed over, not copied
    return _planned("circle", t, CircleMotion(radius, height, omega, cx, cy))


@dataclass(frozen=True)
class CircleMotion:
    """circle's motion: x = cx + radius cos(omega t), y = cy + radius sin(omega t), z = height (m, rad/s)."""

    radius: float
    height: float
    omega: float
    cx: float
    cy: float

    @overload
    def __call__(self, t: FloatArray, xp: ModuleType) -> tuple[FloatArray, FloatArray, FloatArray]: ...
    @overload
    def __call__(self, t: Symbolic, xp: ModuleType) -> tuple[Symbolic, Symbolic, Symbolic]: ...
    def __call__(self, t: FloatArray | ca.SX | ca.MX, xp: ModuleType) -> tuple[Any, Any, Any]:
        """(p, pd, pdd) at times t: (N, 3) arrays for xp = numpy, 3x1 expressions for xp = casadi."""
        radius, omega = self.radius, self.omega
        c, s = xp.cos(omega * t), xp.sin(omega * t)
        zero = 0.0 * t
        return (_stack(xp, self.cx + radius * c, self.cy + radius * s, self.height + zero),
                _stack(xp, -radius * omega * s, radius * omega * c, zero),
                _stack(xp, -radius * omega**2 * c, -radius * omega**2 * s, zero))


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no truth value
class FourierMotion:
    """A finite Fourier series per axis (Swevers' form), period T, ω = 2π/T, N harmonics:

        p(t) = p0 + Σ_{l=1..N} a_l/(ωl) sin(ωlt) − b_l/(ωl) cos(ωlt)
        ṗ(t) = Σ a_l cos(ωlt) + b_l sin(ωlt),    p̈(t) = Σ −a_l ωl sin(ωlt) + b_l ωl cos(ωlt)

    p0 (3,) m, a and b (3, N) m/s (held read-only); periodic by construction, ṗ and p̈ exact."""

    period: float  # s
    p0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        for name in ("p0", "a", "b"):
            value = np.array(getattr(self, name), dtype=float)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def harmonics(self) -> int:
        return int(self.a.shape[1])

    @overload
    def __call__(self, t: FloatArray, xp: ModuleType) -> tuple[FloatArray, FloatArray, FloatArray]: ...
    @overload
    def __call__(self, t: Symbolic, xp: ModuleType) -> tuple[Symbolic, Symbolic, Symbolic]: ...
    def __call__(self, t: Any, xp: ModuleType) -> tuple[Any, Any, Any]:
        """(p, ṗ, p̈) at times t: (n, 3) arrays for xp = numpy, 3x1 expressions of a scalar t for xp = casadi."""
        X = np.vstack([self.p0, self.a.T, self.b.T])  # (2N + 1, 3): the decision variables, axis by axis
        if xp is np:
            return tuple(B @ X for B in fourier_basis(np.asarray(t, dtype=float), self.period, self.harmonics))
        return tuple(ca.mtimes(B, ca.DM(X)).T for B in fourier_basis(t, self.period, self.harmonics, ca))


def fourier_basis(t: Any, period: float, harmonics: int, xp: ModuleType = np) -> tuple[Any, Any, Any]:
    """The matrices (n x 2N + 1) that give p, ṗ, p̈ (n x 3) from X = [p0; a_1..a_N; b_1..b_N]
    (2N + 1 x 3, one column per axis): P = Bp X, Ṗ = Bv X, P̈ = Ba X; NumPy, or CasADi rows of a
    symbolic scalar t."""
    omega = 2 * math.pi / period
    wl = omega * np.arange(1, harmonics + 1)
    if xp is np:
        s, c = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))
        one, zero = np.ones((len(t), 1)), np.zeros((len(t), 1))
        return np.hstack([one, s / wl, -c / wl]), np.hstack([zero, c, s]), np.hstack([zero, -s * wl, c * wl])
    s, c = ca.sin(t * ca.DM(wl).T), ca.cos(t * ca.DM(wl).T)
    inv = ca.DM(1 / wl).T
    return (ca.horzcat(1, s * inv, -c * inv), ca.horzcat(0, c, s), ca.horzcat(0, -s * ca.DM(wl).T, c * ca.DM(wl).T))

def _planned(name: str, t: FloatArray, motion: MotionFunction) -> Trajectory:
    """The Trajectory of motion(t, np): the samples, computed here, are frozen and handed over rather
    than copied (a million samples are 72 MB)."""
    samples = motion(t, np)
    for value in samples:
        value.setflags(write=False)
    return Trajectory(name, t, *samples, motion=motion)


def _stack(xp: ModuleType, *components: FloatArray | ca.SX | ca.MX) -> FloatArray | ca.SX | ca.MX:
    """Components (N,) as columns of an (N, 3) array (NumPy), or scalar expressions as a 3x1 (CasADi)."""
    return np.column_stack(components) if xp is np else xp.vertcat(*components)


def pick_and_place(lift: float = PICK_AND_PLACE["lift"], span: float = PICK_AND_PLACE["span"],
                   height: float = PICK_AND_PLACE["height"], cycle_time: float = PICK_AND_PLACE["cycle_time"],
                   samples: int = PICK_AND_PLACE_SAMPLES, law: str = PICK_AND_PLACE["law"], direction_deg: float = 0.0,
                   centre: tuple[float, float] = (0.0, 0.0), vertical_share: float = 0.25) -> Trajectory:
    """The classic pick-and-place cycle: up `lift`, across `span`, down; then up, back, down.

    The path lies in the vertical plane through `centre` at angle `direction_deg` about z. It starts
    at the pick point centre - span/2 u (u = (cos d, sin d, 0)) at z = `height`, rises to
    z = height + lift, moves across to centre + span/2 u, descends to the place point, and returns
    the same way, ending where it started. The six moves follow one after the other without dwell;
    each is a point-to-point motion law with zero velocity and acceleration at both ends, so p, pd
    and pdd are continuous over the cycle and periodic (jerk is not continuous).

    Timing: each half cycle (cycle_time / 2) spends `vertical_share` of its time on its two
    vertical moves together (each gets vertical_share * cycle_time / 4) and the rest on the
    horizontal move ((1 - vertical_share) * cycle_time / 2).

    Parameters
    ----------
    lift : float
        Height of the vertical moves in m, >= 0 (default 25 mm).
    span : float
        Length of the horizontal move in m, >= 0 (default 305 mm).
    height : float
        z of the pick and place points in m.
    cycle_time : float
        Duration of the whole closed cycle in s, > 0.
    samples : int
        Number of samples, evenly spaced over [0, cycle_time], both ends included; >= 2.
    law : {"cycloidal", "quintic"}
        Motion law of each move, s(tau) for tau in [0, 1]: cycloidal tau - sin(2 pi tau) / (2 pi),
        or quintic 10 tau^3 - 15 tau^4 + 6 tau^5.
    direction_deg : float
        Direction of the horizontal move, degrees about z from the base x axis.
    centre : (float, float)
        (x, y) of the middle of the horizontal move in m.
    vertical_share : float
        Fraction of each half cycle spent on its two vertical moves, 0 < vertical_share < 1.

    Returns
    -------
    Trajectory
        Named "pick_and_place", with the exact velocity and acceleration.

    Raises
    ------
    InputError
        If a parameter is not a finite number in its range, `law` not one of LAWS, or `samples` not an
        integer >= 2.
    UnreachableError
        If the path reaches down to the base plane (height <= 0).

    Examples
    --------
    >>> tr = pick_and_place(law="quintic")
    >>> round(float(tr.p[:, 2].max() - tr.p[:, 2].min()), 12), round(float(tr.p[:, 0].max() - tr.p[:, 0].min()), 12)
    (0.025, 0.305)
    """
    lift, span = finite_number("lift", lift, MAX_MAGNITUDE), finite_number("span", span, MAX_MAGNITUDE)
    if lift < 0 or span < 0:
        raise InputError(f"lift and span must be >= 0 m, got lift = {lift!r}, span = {span!r}")
    height = finite_number("height", height, MAX_MAGNITUDE)
    cycle_time = _positive("cycle_time", cycle_time)
    if law not in LAWS:
        raise InputError(f"law must be one of {', '.join(LAWS)}; got {describe(law)}")
    share = finite_number("vertical_share", vertical_share)
    if not 0 < share < 1:
        raise InputError(f"vertical_share must lie strictly between 0 and 1, got {share!r}")
    waypoints = pick_and_place_waypoints(lift, span, height, direction_deg, centre)
    tv, th = share * cycle_time / 4.0, (1.0 - share) * cycle_time / 2.0
    return point_to_point(waypoints, [tv, th, tv, tv, th, tv], evenly_spaced(0.0, cycle_time, samples), law,
                          "pick_and_place")


def pick_and_place_waypoints(lift: float = PICK_AND_PLACE["lift"], span: float = PICK_AND_PLACE["span"],
                             height: float = PICK_AND_PLACE["height"], direction_deg: float = 0.0,
                             centre: tuple[float, float] = (0.0, 0.0)) -> FloatArray:
    """The 7 corners (7, 3) of pick_and_place's path, in order: pick, up, across, down, up, back, down."""
    angle = math.radians(finite_number("direction_deg", direction_deg))
    cx, cy = _centre(centre)
    u = np.array([math.cos(angle), math.sin(angle), 0.0])
    up = np.array([0.0, 0.0, lift])
    pick = np.array([cx, cy, height]) - 0.5 * span * u
    place = np.array([cx, cy, height]) + 0.5 * span * u
    return np.array([pick, pick + up, place + up, place, place + up, pick + up, pick])


def point_to_point(waypoints: ArrayLike, durations: ArrayLike, t: ArrayLike, law: str = "cycloidal",
                   name: str = "point_to_point") -> Trajectory:
    """Straight moves from waypoint to waypoint, each by a motion law from rest to rest.

    waypoints (M + 1, 3) in m, durations (M,) of the moves in s, sampled at times t (from 0 to
    their sum); law as in pick_and_place.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    durations = np.asarray(durations, dtype=float)
    motion = PointToPointMotion(tuple(map(tuple, waypoints.tolist())), tuple(durations.tolist()), law)
    return _planned(name, np.asarray(t, dtype=float), motion)


@dataclass(frozen=True)
class PointToPointMotion:
    """point_to_point's motion: straight moves between `waypoints` ((M + 1) x 3, m), each taking its
    entry of `durations` (M, s), by the motion `law` (LAWS) from rest to rest."""

    waypoints: tuple[tuple[float, ...], ...]
    durations: tuple[float, ...]
    law: str

    @overload
    def __call__(self, t: FloatArray, xp: ModuleType) -> tuple[FloatArray, FloatArray, FloatArray]: ...
    @overload
    def __call__(self, t: Symbolic, xp: ModuleType) -> tuple[Symbolic, Symbolic, Symbolic]: ...
    def __call__(self, t: Any, xp: ModuleType) -> tuple[Any, Any, Any]:  # t, start, ..: NumPy or CasADi, as xp
        """(p, pd, pdd) at times t: (N, 3) arrays for xp = numpy, 3x1 expressions for xp = casadi."""
        waypoints, durations = np.array(self.waypoints), np.array(self.durations)
        starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        start: Any
        T: Any
        w: Any
        delta: Any
        if xp is np:
            k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(durations) - 1)
            t, start, T = t[:, None], starts[k][:, None], durations[k][:, None]
            w, delta = waypoints[k], waypoints[k + 1] - waypoints[k]
        else:  # the same move lookup as a piecewise-constant expression of t
            def lookup(values: ArrayLike) -> ca.MX:
                values = np.asarray(values, dtype=float).reshape(len(durations), -1)
                return xp.vertcat(*(xp.pw_const(t, xp.DM(starts[1:]), xp.DM(values[:, i]))
                                    for i in range(values.shape[1])))
            start, T, w, delta = lookup(starts), lookup(durations), lookup(waypoints[:-1]), lookup(np.diff(waypoints, axis=0))
        # clip: rounding in the cumulative sum must not push tau past the ends of its segment
        s, sd, sdd = _LAW_FUNCTIONS[self.law](xp.fmin(xp.fmax((t - start) / T, 0.0), 1.0), xp)
        return w + delta * s, delta * (sd / T), delta * (sdd / T**2)


def _cycloidal(tau: Any, xp: ModuleType = np) -> tuple[Any, Any, Any]:
    a = 2.0 * math.pi * tau
    return tau - xp.sin(a) / (2.0 * math.pi), 1.0 - xp.cos(a), 2.0 * math.pi * xp.sin(a)


def _quintic(tau: Any, xp: ModuleType = np) -> tuple[Any, Any, Any]:  # a polynomial: the same arithmetic in either namespace
    return (tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2), 30.0 * tau**2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


_LAW_FUNCTIONS = {"cycloidal": _cycloidal, "quintic": _quintic}


def from_csv(path: StrPath) -> Trajectory:
    """Read a trajectory from a CSV file (format in the module docstring).

    The columns t..az are looked up by name among any others (core.csvfile: the CSV of `rrrt
    dynamics` is a trajectory file too); whitespace around fields, blank lines at the end and '#'
    comment lines before the header are accepted; anything else that is wrong raises InputError
    naming the file, the line and the column.

    Parameters
    ----------
    path : str or os.PathLike
        The CSV file.

    Returns
    -------
    Trajectory
        Named after the file stem.

    Raises
    ------
    InputError
        If the file cannot be read, or a column, a line or a value is wrong (the message names them).
    UnreachableError
        If a sample lies on or below the base plane (p3 <= 0).

    Warns
    -----
    RRRTWarning
        If the velocities or accelerations contradict the positions (wrong columns or units).

    Examples
    --------
    >>> tr = from_csv("circle.csv")  # doctest: +SKIP
    """
    data = read_columns(path, "trajectory file", COLUMNS)
    trajectory = Trajectory(Path(path).stem, data[:, 0], data[:, 1:4], data[:, 4:7], data[:, 7:10])
    _warn_if_inconsistent(os.fspath(path), trajectory)
    return trajectory


def _warn_if_inconsistent(where: str, trajectory: Trajectory) -> None:
    """Warn when a file's velocities or accelerations contradict its positions (wrong columns, units)."""
    limits = {"velocity": TRAJECTORY_VELOCITY_TOL, "acceleration": TRAJECTORY_ACCELERATION_TOL}
    against = {"velocity": ("velocities", "positions"), "acceleration": ("accelerations", "velocities")}
    for name, (mismatch, i) in trajectory.inconsistency().items():
        if mismatch > limits[name]:
            t = trajectory.t
            warnings.warn(
                f"{where}: the {' and the '.join(against[name])} disagree between t = {t[i]:.6g} s and "
                f"{t[i + 1]:.6g} s (samples {i + 1} and {i + 2} of {len(t)}) by {100 * mismatch:.3g} % of the motion "
                f"(trapezoidal rule; well-sampled smooth motion stays below {100 * limits[name]:g} %): the columns "
                "contradict each other (check their order and units: m, m/s, m/s^2), or the samples are too "
                "far apart to resolve the motion", RRRTWarning, stacklevel=3)


def to_csv(trajectory: Trajectory, path: StrPath, overwrite: bool = False) -> Path:
    """Write a trajectory as CSV (format in the module docstring), floats in full precision.

    `from_csv` reads the file back to exactly the same samples (the name becomes the file stem).

    Parameters
    ----------
    trajectory : Trajectory
        The trajectory to write.
    path : str or os.PathLike
        File to write; its missing folders are created (as mkdir -p), and its folder must be
        writable. It is written whole or not at all (files.atomic_write), checked first by
        files.check_output.
    overwrite : bool
        Replace an existing file (a symbolic link is itself replaced, never written through);
        without it an existing file raises InputError.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    InputError
        If `trajectory` is not a Trajectory, the file exists without `overwrite`, or it cannot be
        written there.

    Examples
    --------
    >>> to_csv(circle(), "circle.csv")  # doctest: +SKIP
    """
    instance("trajectory", trajectory, Trajectory)
    path = check_output(path, overwrite, remedy="pass overwrite=True to replace it")
    data = np.column_stack([trajectory.t, trajectory.p, trajectory.pd, trajectory.pdd])
    with atomic_write(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(HEADER + "\n")
        rows = 10_000  # formatted at a time: bounded memory for long trajectories
        for start in range(0, len(data), rows):
            f.write("".join(",".join(repr(float(v)) for v in row) + "\n" for row in data[start:start + rows]))
    return path


def _float_array(where: str, field: str, value: object) -> FloatArray:
    if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.base is None and not value.flags.writeable:
        return value  # frozen already and no view of other memory (a planned trajectory's, see _planned): kept
    try:
        return np.array(value, dtype=float)  # a copy: freezing it must not freeze the caller's array
    except (TypeError, ValueError):
        raise InputError(f"{where}: {field} must be an array of numbers, got {describe(value)}") from None


def _positive(name: str, value: object) -> float:
    value = finite_number(name, value, MAX_MAGNITUDE)
    if value <= 0:
        raise InputError(f"{name} must be > 0 s, got {value!r}")
    return value


def _samples(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 2:
        raise InputError(f"samples must be an integer >= 2, got {describe(value)}")
    return int(value)


def _centre(value: tuple[float, float]) -> tuple[float, float]:
    try:
        cx, cy = value
    except (TypeError, ValueError):
        raise InputError(f"centre must be a pair (x, y) of numbers in m, got {describe(value)}") from None
    return finite_number("centre x", cx, MAX_MAGNITUDE), finite_number("centre y", cy, MAX_MAGNITUDE)
