"""Motor sizing (spec §9): a drive's ratings against a cycle of trajectories, and the gear ratios
that suit the cycle best (least RMS motor torque, least electrical energy)."""
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import LEGS

from ..core import defaults
from ..core.errors import InputError, finite_array, instance
from ..core.progress import resolve
from ..core.tolerances import GOLDEN_TOL, JOIN_TOL
from ..model.drives import motor_outputs
from ..model.dynamics import inverse_dynamics
from ..model.energy import energies, trapezoid_weights
from ..core.progress import Progress
from ..core.types import FloatArray
from ..model.dynamics import DynamicsResult
from ..model.robot import Drive

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..model.trajectory import Trajectory


@dataclass(frozen=True)
class Check:
    """A rating against what the cycle needs: ok when rating ≥ value; margin = (rating − value) / rating."""

    rating: float
    value: float

    @property
    def margin(self) -> float:
        return (self.rating - self.value) / self.rating

    @property
    def ok(self) -> bool:
        return self.value <= self.rating


@dataclass(frozen=True)
class MotorDuty:
    """What one leg's motor sees over the cycle (motor side, SI)."""

    leg: int  # 1..3
    peak_torque: float  # max |τ_m|, N·m
    rms_torque: float  # N·m
    peak_speed: float  # max |ω_m|, rad/s
    peak_power: float  # max P_el, W
    mean_power: float  # ∫ P_el dt / cycle time (the energy this motor's supply delivers, signed), W
    checks: dict  # rating name -> Check, for the ratings the drive has


@dataclass(frozen=True)
class Sizing:
    """The ratings check of a drive over a cycle, and the gear ratios that suit the cycle best."""

    robot: "Robot"
    cycle_time: float  # s, one cycle (the trajectories one after the other)
    cycles: int
    motors: tuple  # MotorDuty per leg
    energies: dict  # per cycle, every metric (energy.METRICS)
    gear_ratio_min_rms: float | None  # the n minimising the largest RMS motor torque of the legs
    rms_at_min: float | None  # N·m, that RMS torque
    gear_ratio_min_energy: float | None  # the n minimising the electrical energy (metric `electrical`)
    energy_at_min: float | None  # J per cycle
    #: The robot has no [drive]: `robot` is a copy with the ideal direct drive DIRECT_DRIVE, so the
    #: duty is the joint side's (what any drive must deliver) and there is no gear ratio to choose.
    direct: bool = False
    search: tuple = (0.0, math.inf, "")  # (lower, upper) gear ratio searched, and what set the upper end

    def at_limit(self, n: float | None) -> str | None:
        """Where a best gear ratio n lies on an end of the search, what ends it there (the least is
        then beyond it, not found); None inside (and for a direct drive, which has none)."""
        if n is None:
            return None
        lo, hi, why = self.search
        if math.log(n / lo) <= 2 * GOLDEN_TOL:
            return f"the lower end of the search (n ≥ {lo:g}, the gear-ratio range)"
        if math.log(hi / n) <= 2 * GOLDEN_TOL:
            return f"the upper end of the search (n ≤ {hi:.6g}, {why})"
        return None

    @property
    def ok(self) -> bool:
        return all(check.ok for m in self.motors for check in m.checks.values())


#: A lossless 1:1 drive without a rotor: its motor side is the joint side (sizing a robot without a drive).
DIRECT_DRIVE = Drive()


def cycle(robot: "Robot", trajectories: Sequence["Trajectory"]
          ) -> tuple[list[DynamicsResult], FloatArray, FloatArray, FloatArray, FloatArray]:
    """Joint-side τ, θ̇1, θ̈1 and time weights of the trajectories run one after the other."""
    results = [inverse_dynamics(robot, tr) for tr in trajectories]
    stack = lambda f: np.concatenate([f(r) for r in results])  # noqa: E731
    weights = np.concatenate([trapezoid_weights(r.trajectory.t) for r in results])
    return results, stack(lambda r: r.tau), stack(lambda r: r.qd[:, :, 0]), stack(lambda r: r.qdd[:, :, 0]), weights


def size(robot: "Robot", trajectories: "Trajectory | Sequence[Trajectory]", cycles: int = 1,
         gear_range: ArrayLike | None = None, progress: Progress | None = None) -> Sizing:
    """Check the robot's drive against the cycle formed by `trajectories`, repeated `cycles` times.

    The RMS and peak values of a repeated cycle are those of one cycle; energies are per cycle
    (multiply by `cycles` for the run). The gear ratio of least RMS torque has the closed form
    n⁴ = mean(a²) / mean(b²) per leg for τ_m = a / n + b n (a: the load through the gear, b = J_m θ̈1:
    the rotor's inertia), taken for the worst leg by a bounded scalar search; the one of least
    electrical energy is found by a golden-section search over log n. Both searches stay within
    `gear_range` (default defaults.GEAR_RATIO_RANGE) and below the ratio at which the motor would
    exceed its maximum speed. A robot without a [drive] gets DIRECT_DRIVE: the joint side's duty,
    no ratings to check, no gear ratios (Sizing.direct).

    Parameters
    ----------
    robot : Robot
        A robot with inertial data, with or without a drive.
    trajectories : Trajectory or sequence of Trajectory
        The cycle: each trajectory starts where the one before it ends.
    cycles : int
        How often the cycle repeats (then the last trajectory must end where the first starts).
    gear_range : array_like, shape (2,), optional
        The (lower, upper) gear ratios searched (default defaults.GEAR_RATIO_RANGE).
    progress : Progress, optional
        Where the searches report (default core.progress.current()).

    Returns
    -------
    Sizing
        Each motor's duty and ratings checks, the cycle's energies and the best gear ratios.

    Raises
    ------
    InputError
        If an argument is malformed, the trajectories do not join, or no gear ratio in the range
        keeps the motor within its maximum speed.
    UnreachableError
        If the robot cannot follow a trajectory.
    """
    from ..model.robot import Robot
    from ..model.trajectory import Trajectory

    instance("robot", robot, Robot)
    trajectories = (trajectories,) if isinstance(trajectories, Trajectory) else trajectories
    trajectories = tuple(instance("trajectories", trajectories, (list, tuple)))
    if not trajectories:
        raise InputError("sizing needs at least one trajectory")
    for tr in trajectories:
        instance("each trajectory", tr, Trajectory)
    direct = robot.drive is None
    if direct:
        robot = replace(robot, drive=DIRECT_DRIVE)
    drive: Drive = robot.drive  # type: ignore[assignment]  # DIRECT_DRIVE where it had none
    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 1:
        raise InputError(f"the number of cycles must be an integer >= 1, got {cycles}")
    _require_joined(robot, trajectories, cycles)
    gear_range = defaults.GEAR_RATIO_RANGE if gear_range is None else gear_range
    lo, hi = finite_array("gear-ratio range (lower, upper)", gear_range, (2,))
    if not 0 < lo < hi:
        raise InputError(f"the gear-ratio range must satisfy 0 < lower < upper, got [{lo}, {hi}]")
    results, tau, qd1, qdd1, w = cycle(robot, trajectories)
    peak_joint_speed = float(np.abs(qd1).max())
    why = "the gear-ratio range"
    # a faster gear would overspeed the motor; at rest (no joint speed) none does
    if drive.max_speed is not None and peak_joint_speed > 0 and drive.max_speed / peak_joint_speed < hi:
        hi, why = drive.max_speed / peak_joint_speed, "the motor's maximum speed"
        if not hi > lo:
            raise InputError(f"no gear ratio of at least {lo:g} keeps the motor within its maximum speed "
                             f"{drive.max_speed:g} rad/s on this cycle (joint speed up to "
                             f"{peak_joint_speed:.4g} rad/s)")
    cycle_time = float(w.sum())
    m = motor_outputs(drive, tau, qd1, qdd1)
    motors = []
    for k in range(LEGS):
        rms = math.sqrt(float(w @ m.motor_torque[:, k] ** 2) / cycle_time)
        duty = dict(peak_torque=float(np.abs(m.motor_torque[:, k]).max()), rms_torque=rms,
                    peak_speed=float(np.abs(m.motor_speed[:, k]).max()))
        ratings = {"rated_torque": "rms_torque", "peak_torque": "peak_torque", "max_speed": "peak_speed"}
        checks = {name: Check(value, duty[ratings[name]]) for name, value in drive.ratings.items()}
        motors.append(MotorDuty(k + 1, peak_power=float(m.electrical_power[:, k].max()),
                                mean_power=float(w @ m.electrical_power[:, k]) / cycle_time, checks=checks, **duty))
    total = _cycle_energies(drive, results, tau, qd1, qdd1)
    progress = resolve(progress)
    if direct:
        return Sizing(robot, cycle_time, cycles, tuple(motors), total, None, None, None, None, direct=True)
    progress.note("sizing: the gear ratio of least RMS torque")
    n_rms, rms = _least_rms_ratio(drive, tau, qd1, qdd1, w, lo, hi)
    progress.note("sizing: the gear ratio of least electrical energy")
    n_energy, energy = _golden_log(lambda n: _cycle_energies(replace(drive, gear_ratio=n), results, tau, qd1,
                                                             qdd1)["electrical"], lo, hi)
    return Sizing(robot, cycle_time, cycles, tuple(motors), total, n_rms, rms, n_energy, energy, search=(lo, hi, why))


def _require_joined(robot: "Robot", trajectories: Sequence["Trajectory"], cycles: int) -> None:
    """InputError where one trajectory of the cycle does not start where the one before it ends
    (position and velocity, to JOIN_TOL of the robot's size and of the cycle's top speed), the last
    back to the first too when the cycle repeats: the platform would have to jump there."""
    n = len(trajectories)
    pairs = [(i, i + 1) for i in range(n - 1)] + ([(n - 1, 0)] if cycles > 1 else [])
    speed = max(float(np.linalg.norm(tr.pd, axis=1).max()) for tr in trajectories)
    for i, j in pairs:
        a, b = trajectories[i], trajectories[j]
        gap, jump = float(np.linalg.norm(b.p[0] - a.p[-1])), float(np.linalg.norm(b.pd[0] - a.pd[-1]))
        if gap > JOIN_TOL * robot.geometry.scale or jump > JOIN_TOL * speed:
            again = " (the cycle repeats)" if j == 0 else ""
            raise InputError(f"the cycle's trajectories do not join: trajectory {j + 1} '{b.name}' starts at "
                             f"p = {np.round(b.p[0], 9).tolist()} m, ṗ = {np.round(b.pd[0], 9).tolist()} m/s, but "
                             f"trajectory {i + 1} '{a.name}' before it{again} ends at p = "
                             f"{np.round(a.p[-1], 9).tolist()} m, ṗ = {np.round(a.pd[-1], 9).tolist()} m/s: "
                             f"{gap:.6g} m and {jump:.6g} m/s apart, a jump no drive makes; expected each to start "
                             "where the one before it ends")


def _cycle_energies(drive: Drive, results: Sequence[DynamicsResult], tau: FloatArray, qd1: FloatArray,
                    qdd1: FloatArray) -> dict[str, float]:
    """Every metric over the cycle for `drive` (each trajectory's samples integrated on their own)."""
    electrical = motor_outputs(drive, tau, qd1, qdd1).electrical_power
    total: dict[str, float]
    total, start = {}, 0
    for r in results:
        end = start + len(r.trajectory.t)
        part = energies(r.trajectory.t, tau[start:end], r.power, (drive, electrical[start:end]))  # type: ignore[arg-type]
        total = {name: total.get(name, 0.0) + value for name, value in part.items()}
        start = end
    return total


def _least_rms_ratio(drive: Drive, tau: FloatArray, qd1: FloatArray, qdd1: FloatArray, w: FloatArray, lo: float,
                     hi: float) -> tuple[float, float]:
    """The n in [lo, hi] minimising the largest leg's RMS motor torque, and that RMS (N·m)."""
    def worst_rms(n: float) -> float:
        torque = motor_outputs(replace(drive, gear_ratio=n), tau, qd1, qdd1).motor_torque
        return math.sqrt(float((w @ torque ** 2).max()) / float(w.sum()))

    # Each leg's RMS² = A / n² + 2 C + B n² is convex in n² with its minimum at n⁴ = A / B; the
    # worst leg's is a maximum of such, unimodal in log n: a golden-section search finds it.
    return _golden_log(worst_rms, lo, hi)


def _golden_log(f: Callable[[float], float], lo: float, hi: float, rel: float = GOLDEN_TOL) -> tuple[float, float]:
    """(x, f(x)) minimising a unimodal f over [lo, hi] by golden-section search on log x."""
    a, b = math.log(lo), math.log(hi)
    ratio = (math.sqrt(5) - 1) / 2
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = f(math.exp(c)), f(math.exp(d))
    while b - a > rel:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = f(math.exp(c))
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = f(math.exp(d))
    x = math.exp((a + b) / 2)
    return x, f(x)
