"""Dynamic identification (spec §13, docs/identification.md): the base parameters π_b of the
regressor τ = Y_b(p, ṗ, p̈) π_b + τ_F(p) from measured platform motion and actuator torques, and
optionally a physically consistent full π.

Data: times t, positions p and torques τ; velocities and accelerations if measured. When one of
them is not given (or a cut-off is), positions and torques pass through the same zero-phase
Butterworth low-pass (identify.lowpass: scipy.signal's sosfiltfilt in NumPy), "parallel filtering":
Y and τ then see the same filter, so its attenuation and (zero) phase do not bias the fit. ṗ and
p̈ are the central differences of the filtered positions (of the filtered ṗ); three cut-off
periods' samples are trimmed at each end, where filtfilt's start-up transient and the one-sided
differences are. Then
every k-th sample is kept, k = ⌊f_s / (2 f_c)⌋ (decimation, as Gautier's practice has it): the
filtered noise is correlated over about 1 / (2 f_c), and the samples kept are about independent, so
that the standard errors, which assume independent residuals, hold.

Fit: weighted least squares on the stacked base regressor. The weights are 1/σ_k per actuator k,
σ_k² = ‖r_k‖² / (N − b/3) from an ordinary least-squares pass (r_k its residuals of joint k, b the
base parameters: the residual degrees of freedom shared equally among the joints), or given.
Covariance (AᵀA)⁻¹ χ²/(3N − b) of the weighted regressor A (leastsq, column-scaled), so that the
standard errors hold whatever the weights' scale.

Physically consistent fit: π with every link's pseudo-inertia J = [[½ tr(I) E − I, h], [hᵀ, m]]
(I about the frame's origin) positive definite, which is m > 0 and the inertia about the centre of
mass positive definite with the triangle inequality (Wensing, Kim and Slotine 2017), through the
log-Cholesky parameterisation J = U Uᵀ, U upper triangular with diagonal exp(α) (Rucker and Wensing
2022): every value of the variables is a physical body. The platform mass and the friction
coefficients are bounded ≥ 0. CasADi and IPOPT minimise the same weighted χ² (through the SVD of the
weighted regressor, so the problem's size does not grow with N) plus a weak pull of the variables
toward the nominal robot's, which fixes the combinations the torques do not see; IPOPT stops when
χ² has settled (core.tolerances).
"""
import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import LEGS, LINKS

from ..core import defaults
from ..core.csvfile import column_names, read_columns
from ..core.errors import ConvergenceError, InputError, count, finite_array, finite_number, instance
from ..core.tolerances import IDENTIFY_CHI2_CHANGE, IDENTIFY_CHI2_STEADY, IDENTIFY_NUDGE, IDENTIFY_UNIFORM_TOL
from ..core.types import FloatArray, StrPath
from ..model.dynamics import DEFAULT_BRANCH
from ..model.regressor import (DYNAMIC_PARAMETERS, N_DYNAMIC, BaseParameters, base_parameters, dynamic_parameters,
                               force_torques, friction_of, regressor)
from ..model.robot import Friction, Inertial, Robot
from ..model.trajectory import COLUMNS as TRAJECTORY_COLUMNS
from ..model.trajectory import FourierMotion, Trajectory
from .leastsq import covariance, scaled_svd
from .lowpass import butterworth, filtfilt

#: The measured torques' columns: those `rrrt dynamics --csv` writes.
TORQUE_COLUMNS = tuple((f"tau_leg{k + 1}", "N*m") for k in range(LEGS))
#: The columns a measurement file must have: t, x, y, z and the torques.
REQUIRED_COLUMNS = TRAJECTORY_COLUMNS[:4] + TORQUE_COLUMNS
#: The optional columns, in groups of three: the velocities and the accelerations.
VELOCITY_COLUMNS, ACCELERATION_COLUMNS = TRAJECTORY_COLUMNS[4:7], TRAJECTORY_COLUMNS[7:10]
#: Cut-off periods trimmed at each end of filtered data.
EDGE_PERIODS = 3
#: Entries of a link's barycentric parameters (m, h, I about the frame's origin xx yy zz xy xz yz).
_LINK = 10
_LINKS = LEGS * len(LINKS)


def fourier_path(seed: int = 0, duration: float = 4.0, rate: float = 500.0, fundamental: float = 0.5,
                 harmonics: int = 5, centre: ArrayLike = (0.0, 0.0, 1.0), amplitude: ArrayLike = (0.12, 0.12, 0.08)
                 ) -> Trajectory:
    """A hand-written exciting trajectory: per axis a Fourier series of `harmonics` harmonics with
    random coefficients (falling as 1/h, drawn with `seed`), scaled so that the platform stays within
    `amplitude` of `centre`; exact velocities and accelerations. The defaults keep the thesis robot
    inside its workspace and clear of its singularities. (Not optimised: `rrrt excite` chooses the
    coefficients that condition the regressor best.)

    Parameters
    ----------
    seed : int
        The coefficients' random seed (>= 0).
    duration : float
        Seconds, > 0.
    rate : float
        Samples per second, > 0.
    fundamental : float
        The first harmonic's frequency, Hz, > 0.
    harmonics : int
        Harmonics per axis, >= 1.
    centre, amplitude : array_like, shape (3,)
        The path's centre (m) and its largest excursion per axis (m, >= 0).

    Returns
    -------
    Trajectory
        The path, sampled at `rate`.

    Raises
    ------
    InputError
        If an argument is malformed.
    """
    rng = np.random.default_rng(count("seed", seed, 0))
    duration, rate, f0 = (finite_number(name, value) for name, value in
                          (("duration (s)", duration), ("rate (Hz)", rate), ("fundamental (Hz)", fundamental)))
    if not (duration > 0 and rate > 0 and f0 > 0 and duration * rate >= 2):
        raise InputError(f"duration, rate and fundamental must be > 0 with at least 2 samples, got {duration!r} s, "
                         f"{rate!r} Hz and {f0!r} Hz")
    h = np.arange(1, count("harmonics", harmonics, 1, 1000) + 1)
    c0, size = finite_array("centre (m)", centre, (3,)), finite_array("amplitude (m)", amplitude, (3,))
    if not np.all(size >= 0):
        raise InputError(f"amplitude must be >= 0 on every axis, got {size.tolist()}")
    t = np.arange(int(duration * rate)) / rate
    a = rng.normal(size=(2, len(h), 3)) / h[None, :, None]  # of sin and cos in p, per harmonic and axis
    a *= size / np.sum(np.abs(a), axis=(0, 1))  # Σ|a| bounds the excursion
    w = 2 * np.pi * f0 * h[:, None]
    motion = FourierMotion(1 / f0, c0, (a[0] * w).T, (-a[1] * w).T)  # Swevers' a_l, b_l: ωl times these
    return Trajectory(f"fourier-{seed}", t, *motion(t, np), motion=motion)


@dataclass(frozen=True)
class Measurements:
    """A measurement file's samples: t (N,), s; p (N, 3), m; pd, pdd (N, 3) or None where the file
    has no such columns; tau (N, 3), N·m."""

    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray | None
    pdd: np.ndarray | None
    tau: np.ndarray


def read_dynamic_measurements(path: StrPath) -> Measurements:
    """The samples of a measurement file for dynamic identification.

    A CSV (core.csvfile's conventions, columns in any order among others) with the columns
    `t [s]`, `x [m]`, `y [m]`, `z [m]`, `tau_leg1 [N*m]` .. `tau_leg3 [N*m]` (the names
    `rrrt dynamics --csv` writes, so its file is one), and optionally `vx [m/s]` .. `vz` and
    `ax [m/s^2]` .. `az` (each group all three or none), times strictly increasing.

    Parameters
    ----------
    path : str or path-like
        The CSV file.

    Returns
    -------
    Measurements
        The samples.

    Raises
    ------
    InputError
        If the file cannot be read, misses a column (or part of an optional group), or holds a value
        that is not a finite number, or its times do not increase.
    """
    present = column_names(path, "measurement file", REQUIRED_COLUMNS)
    groups = []
    for group in (VELOCITY_COLUMNS, ACCELERATION_COLUMNS):
        found = [name for name, _ in group if name in present]
        if found and len(found) < 3:
            missing = [name for name, _ in group if name not in present]
            raise InputError(f"{path}: the measurement file has column(s) {', '.join(found)} but not "
                             f"{', '.join(missing)}; expected all three of {', '.join(n for n, _ in group)} or none")
        groups.append(bool(found))
    columns = REQUIRED_COLUMNS + VELOCITY_COLUMNS * groups[0] + ACCELERATION_COLUMNS * groups[1]
    data = read_columns(path, "measurement file", columns, least=2)
    pd = data[:, 7:10] if groups[0] else None
    pdd = data[:, 7 + 3 * groups[0]:10 + 3 * groups[0]] if groups[1] else None
    return Measurements(data[:, 0], data[:, 1:4], pd, pdd, data[:, 4:7])


@dataclass(frozen=True)
class Samples:
    """The states and torques the fit uses: after filtering, trimming and decimation when derivatives
    were derived (cutoff: the low-pass cut-off, Hz, None without filtering; trimmed: samples dropped at
    each end; step: every step-th sample kept)."""

    t: np.ndarray
    p: np.ndarray
    pd: np.ndarray
    pdd: np.ndarray
    tau: np.ndarray
    cutoff: float | None
    trimmed: int
    step: int


def _check_times(t: FloatArray) -> None:
    steps = np.diff(t)
    if not np.all(steps > 0):
        i = int(np.argmax(~(steps > 0)))
        raise InputError(f"the sample times must increase strictly; t[{i + 1}] = {t[i + 1]!r} s follows "
                         f"t[{i}] = {t[i]!r} s")


def prepare_samples(t: ArrayLike, p: ArrayLike, tau: ArrayLike, pd: ArrayLike | None = None,
                    pdd: ArrayLike | None = None, cutoff: float | None = None) -> Samples:
    """The states and torques for the fit: as given when pd and pdd are and no cut-off is; else
    positions, torques (and given derivatives) low-passed in parallel (module docstring), the missing
    derivatives by central differences, three cut-off periods trimmed at each end, then decimated.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s, strictly increasing (uniform when filtering).
    p, tau : array_like, shape (N, 3)
        Platform positions (m) and actuator torques (N·m).
    pd, pdd : array_like, shape (N, 3), optional
        Measured velocities (m/s) and accelerations (m/s²).
    cutoff : float, optional
        The low-pass cut-off, Hz (default IDENTIFY_CUTOFF when filtering), below the Nyquist frequency.

    Returns
    -------
    Samples
        The states and torques, and how they were processed.

    Raises
    ------
    InputError
        If an argument is malformed, times do not increase, the sampling is not uniform or too slow
        for the cut-off, or too few samples remain after trimming.
    """
    times = finite_array("t (sample times, s)", t, (None,))
    n = len(times)
    if n < 2:
        raise InputError(f"{n} sample(s); expected at least 2 (and more than the base parameters / 3)")
    _check_times(times)
    P, TAU = finite_array("p (positions, m)", p, (n, 3)), finite_array("tau (torques, N·m)", tau, (n, 3))
    PD, PDD = (finite_array(name, value, (n, 3)) if value is not None else None
               for name, value in (("pd (velocities, m/s)", pd), ("pdd (accelerations, m/s²)", pdd)))
    if PD is not None and PDD is not None and cutoff is None:
        return Samples(times, P, PD, PDD, TAU, None, 0, 1)
    fc = defaults.IDENTIFY_CUTOFF if cutoff is None else finite_number("cutoff (Hz)", cutoff)
    steps = np.diff(times)
    dt = float(np.mean(steps))
    if np.max(np.abs(steps - dt)) > IDENTIFY_UNIFORM_TOL * dt:
        raise InputError(f"filtering needs uniformly sampled data, but the time steps range from {steps.min():.6g} "
                         f"to {steps.max():.6g} s; expected steps equal to {100 * IDENTIFY_UNIFORM_TOL:g} % (resample "
                         "the data), or give the velocities and accelerations")
    nyquist = 0.5 / dt
    if not 0 < fc < nyquist:
        raise InputError(f"the cut-off must be > 0 and below the Nyquist frequency {nyquist:.6g} Hz of the "
                         f"{1 / dt:.6g} Hz sampling, got {fc!r} Hz")
    sos = butterworth(defaults.IDENTIFY_FILTER_ORDER, fc, 1 / dt)
    # Three cut-off periods: where filtfilt's start-up transient (and the one-sided differences) has decayed
    # below a thousandth of the signal's second derivative (measured on a Fourier path).
    trim = math.ceil(EDGE_PERIODS / (fc * dt))
    step = max(1, math.floor(0.5 / (fc * dt)))
    if n - 2 * trim < 2 * step:
        raise InputError(f"{n} samples at {1 / dt:.6g} Hz leave fewer than 2 after trimming {trim} at each end "
                         f"({EDGE_PERIODS} periods of the {fc:g} Hz cut-off) and keeping every {step}th; expected a "
                         "longer record or a higher cut-off")

    def low(x: FloatArray) -> FloatArray:
        return filtfilt(sos, x, min(trim, n - 1))

    Pf = low(P)
    PDf = low(PD) if PD is not None else np.gradient(Pf, times, axis=0)
    PDDf = low(PDD) if PDD is not None else np.gradient(PDf, times, axis=0)
    keep = slice(trim, n - trim, step)
    return Samples(times[keep], Pf[keep], PDf[keep], PDDf[keep], low(TAU)[keep], fc, trim, step)


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no truth value
class PhysicalFit:
    """The physically consistent fit: pi (N_DYNAMIC) its full parameters, values (b) their base
    parameters, tau_model (N, 3) its torques, chi2 (the same weights as the WLS fit's),
    least_eigenvalue (LEGS, 3) the smallest eigenvalue of each link's pseudo-inertia (> 0),
    iterations of IPOPT."""

    pi: np.ndarray
    values: np.ndarray
    tau_model: np.ndarray
    chi2: float
    least_eigenvalue: np.ndarray
    iterations: int


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of identify.

    base: the base parameters (names, combinations); values, std_error (b) and covariance (b, b) of
    the WLS estimate; nominal (b): the robot's own base parameters (None without inertial data);
    sigma (3): the torque standard deviation per joint the weights used, sigma_given whether they
    were given; samples: the states and torques fitted; tau_model (N, 3): Y_b π̂_b + τ_F; chi2
    (weighted), dof (3N − b); condition: of the stacked weighted base regressor with its columns
    scaled to unit norm (comparing parameters of different units), condition_raw without scaling;
    physical: the physically consistent fit, or None.
    """

    base: BaseParameters
    values: np.ndarray
    std_error: np.ndarray
    covariance: np.ndarray
    nominal: np.ndarray | None
    sigma: np.ndarray
    sigma_given: bool
    samples: Samples
    tau_model: np.ndarray
    chi2: float
    dof: int
    condition: float
    condition_raw: float
    physical: PhysicalFit | None

    @property
    def names(self) -> tuple[str, ...]:
        """The base parameters' names."""
        return self.base.base_names

    @property
    def relative_std_error(self) -> FloatArray:
        """std_error / |value| (inf for a value of zero)."""
        with np.errstate(divide="ignore"):
            return np.asarray(self.std_error / np.abs(self.values))

    @property
    def residual_variance(self) -> float:
        """χ² / dof: about 1 when the weights are the torques' standard deviations."""
        return self.chi2 / self.dof

    def residuals(self, physical: bool = False) -> FloatArray:
        """Measured minus modelled torques (N, 3), N·m, of the WLS fit (or the physical one)."""
        model = self.tau_model if not physical else self._physical().tau_model
        return np.asarray(self.samples.tau - model)

    def rms(self, physical: bool = False) -> FloatArray:
        """Per joint the RMS of the torque residuals (3,), N·m."""
        return np.sqrt(np.mean(self.residuals(physical) ** 2, axis=0))

    def max(self, physical: bool = False) -> FloatArray:
        """Per joint the largest |torque residual| (3,), N·m."""
        return np.max(np.abs(self.residuals(physical)), axis=0)

    def _physical(self) -> PhysicalFit:
        if self.physical is None:
            raise InputError("no physically consistent fit: identify with physical=True")
        return self.physical

    def robot(self, robot: Robot) -> Robot:
        """`robot` with the physically consistent fit's masses, centres of mass, inertias and friction
        (the WLS fit determines the base parameters only, not a full π: identify with physical=True)."""
        instance("robot", robot, Robot)
        return robot_with_parameters(robot, self._physical().pi)


def predict(robot: Robot, values: ArrayLike, base: BaseParameters, p: ArrayLike, pd: ArrayLike, pdd: ArrayLike,
            branch: ArrayLike = DEFAULT_BRANCH) -> FloatArray:
    """The torques (N, 3), N·m, that base parameter values give at the states: Y_b π_b + τ_F.

    Parameters
    ----------
    robot : Robot
        The robot whose geometry, gravity and load the identification used.
    values : array_like, shape (b,)
        Base parameter values (Identification.values).
    base : BaseParameters
        Their definition (Identification.base).
    p, pd, pdd : array_like, shape (N, 3)
        Platform positions (m), velocities (m/s) and accelerations (m/s²).
    branch : array_like, shape (2, 3)
        The elbow and wrist sign of each leg.

    Returns
    -------
    ndarray, shape (N, 3)
        The actuator torques.

    Raises
    ------
    InputError
        If an argument is malformed.
    UnreachableError
        If a state is unreachable or singular.
    """
    instance("base", base, BaseParameters)
    v = finite_array("values (base parameters)", values, (base.count,))
    return np.asarray(base.base_regressor(regressor(robot, p, pd, pdd, branch)) @ v + force_torques(robot, p, branch))


def identify(robot: Robot, t: ArrayLike, p: ArrayLike, tau: ArrayLike, pd: ArrayLike | None = None,
             pdd: ArrayLike | None = None, sigma: ArrayLike | None = None, cutoff: float | None = None,
             physical: bool = False, branch: ArrayLike = DEFAULT_BRANCH) -> Identification:
    """Identify the base parameters from measured motion and torques by weighted least squares,
    optionally with a physically consistent full π (module docstring).

    Parameters
    ----------
    robot : Robot
        The robot: its geometry, gravity, platform force and friction smoothing define the regressor;
        its inertial data (if any) are the nominal values reported and the physical fit's start.
    t : array_like, shape (N,)
        Sample times, s.
    p : array_like, shape (N, 3)
        Platform positions, m.
    tau : array_like, shape (N, 3)
        Measured actuator torques, N·m.
    pd, pdd : array_like, shape (N, 3), optional
        Measured velocities (m/s) and accelerations (m/s²); without them they are derived from the
        filtered positions (prepare_samples).
    sigma : array_like, shape (3,), optional
        The torques' standard deviation per joint, N·m (default: from an ordinary least-squares pass).
    cutoff : float, optional
        The low-pass cut-off, Hz (filtering also when pd and pdd are given).
    physical : bool
        Also fit a physically consistent π (needs the robot's inertial data as the start).
    branch : array_like, shape (2, 3)
        The elbow and wrist sign of each leg.

    Returns
    -------
    Identification
        The estimates, their standard errors, the residuals and the condition number.

    Raises
    ------
    InputError
        If an argument is malformed, there are too few samples for the parameters, or the motion
        does not excite every base parameter.
    UnreachableError
        If a sample is unreachable or singular.
    ConvergenceError
        If IPOPT does not solve the physically consistent fit.

    Examples
    --------
    >>> import rrrt_runtime as rrrt
    >>> robot = rrrt.preset("thesis-dynamics")
    >>> from rrrt_runtime.model.regressor import random_states
    >>> P, PD, PDD = random_states(robot, 40)  # exciting states; torques without noise
    >>> tau = rrrt.regressor(robot, P, PD, PDD) @ rrrt.dynamic_parameters(robot)
    >>> result = rrrt.identify(robot, np.arange(40.0), P, tau, PD, PDD)
    >>> result.base.count, bool(np.allclose(result.values, result.nominal, rtol=1e-8, atol=1e-10))
    (41, True)
    """
    instance("robot", robot, Robot)
    if not isinstance(physical, bool):
        raise InputError(f"physical must be True or False, got {physical!r}")
    samples = prepare_samples(t, p, tau, pd, pdd, cutoff)
    base = base_parameters(robot, branch=branch)
    n, b = len(samples.t), base.count
    if 3 * n <= b:
        raise InputError(f"{n} samples give {3 * n} torques, too few for {b} base parameters: expected more "
                         f"torques than parameters (at least {b // 3 + 1} samples, many more in practice)")
    sigma_given = sigma is not None
    if sigma is not None:
        s = finite_array("sigma (torque standard deviation per joint, N·m)", sigma, (3,))
        if not np.all(s > 0):
            raise InputError(f"sigma must be > 0 for every joint (a standard deviation), got {s.tolist()}")
    Yb = base.base_regressor(regressor(robot, samples.p, samples.pd, samples.pdd, branch))  # (N, 3, b)
    y = samples.tau - force_torques(robot, samples.p, branch)
    D, U, sv, Vt, rank = scaled_svd(Yb.reshape(-1, b))
    if rank < b:
        raise InputError(f"the motion does not excite every base parameter: the stacked regressor has rank {rank} "
                         f"of {b} (column-scaled singular values down to {sv[-1] / sv[0]:.2g} of the largest); "
                         "expected an exciting trajectory (rich in velocity and acceleration, over the workspace)")
    if sigma is None:
        r = y - Yb @ _solve(D, U, sv, Vt, y.ravel())
        s = np.sqrt(np.sum(r ** 2, axis=0) / (n - b / 3))
        s = np.where(s > 0, s, s.max() if s.max() > 0 else 1.0)  # a joint fitted exactly: any weight fits it
    A = (Yb / s[None, :, None]).reshape(-1, b)
    w = (y / s).ravel()
    D, U, sv, Vt, rank = scaled_svd(A)
    values = _solve(D, U, sv, Vt, w)
    residual = w - A @ values
    chi2, dof = float(residual @ residual), 3 * n - b
    cov = covariance(D, sv, Vt, rank, chi2 / dof)
    singular = np.linalg.svd(sv[:, None] * Vt / D[None, :], compute_uv=False)  # A's: A = U diag(s) Vᵀ D⁻¹
    tau_model = samples.tau - residual.reshape(n, 3) * s
    nominal = base.values(dynamic_parameters(robot)) if robot.inertial is not None else None
    fit = _physical_fit(robot, base, A, w, (D, U, sv, Vt), chi2, dof, samples, y, Yb) if physical else None
    return Identification(base, values, np.sqrt(np.diag(cov)), cov, nominal, s, sigma_given, samples, tau_model,
                          chi2, dof, float(sv[0] / sv[-1]), float(singular[0] / singular[-1]), fit)


def _solve(D: FloatArray, U: FloatArray, s: FloatArray, Vt: FloatArray, w: FloatArray) -> FloatArray:
    """The least-squares solution of A x = w from scaled_svd(A)'s factors (full rank)."""
    return np.asarray(D * (Vt.T @ ((U.T @ w) / s)))


def pseudo_inertia(link: ArrayLike) -> FloatArray:
    """The 4 × 4 pseudo-inertia [[½ tr(I) E − I, h], [hᵀ, m]] of a link's barycentric parameters
    (m, hx, hy, hz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz; I about the frame's origin): positive definite
    exactly when the link is a physical body with a positive mass (Wensing, Kim and Slotine 2017).

    Parameters
    ----------
    link : array_like, shape (10,)
        The barycentric parameters (kg, kg·m, kg·m²).

    Returns
    -------
    ndarray, shape (4, 4)
        The pseudo-inertia, kg·m² (its last entry kg).

    Raises
    ------
    InputError
        If link is not 10 finite numbers.
    """
    m, hx, hy, hz, xx, yy, zz, xy, xz, yz = finite_array("link (barycentric parameters)", link, (_LINK,))
    I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def _link_from_cholesky(u: ca.SX) -> ca.SX:
    """A link's barycentric parameters (10) from the 10 entries of the upper-triangular U, J = U Uᵀ."""
    U = ca.SX.zeros(4, 4)
    k = 0
    for i in range(4):
        for j in range(i, 4):
            U[i, j] = u[k]
            k += 1
    J = U @ U.T
    S, h, m = J[:3, :3], J[:3, 3], J[3, 3]
    I = ca.trace(S) * ca.SX.eye(3) - S  # Σ = ½ tr(I) E − I inverted
    return ca.vertcat(m, h, I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


#: Where the diagonal of U sits among its 10 entries (row-major upper triangle).
_DIAGONAL = (0, 4, 7, 9)


def _physical_fit(robot: Robot, base: BaseParameters, A: FloatArray, w: FloatArray,
                  svd: tuple[FloatArray, FloatArray, FloatArray, FloatArray], chi2: float, dof: int, samples: Samples,
                  y: FloatArray, Yb: FloatArray) -> PhysicalFit:
    robot.require_inertial()
    pi0 = dynamic_parameters(robot)
    links0 = pi0[:_LINKS * _LINK].reshape(_LINKS, _LINK)
    mass = float(np.mean(links0[:, 0]))
    if not mass > 0:
        raise InputError(f"robot '{robot.name}' has massless links: the physically consistent fit starts from "
                         "the robot's masses and needs them > 0")
    length = robot.geometry.scale
    # The start and the pull's target: each nominal link's, its pseudo-inertia nudged to definite (a slender rod's
    # is not).
    nudge = np.diag([mass * length ** 2] * 3 + [mass]) * IDENTIFY_NUDGE ** 2
    # Log-Cholesky variables (Rucker and Wensing 2022): U's entries in units of the nominal scales (of
    # order one), the diagonal's as logarithms, so that every value is a physical body and IPOPT meets
    # no bound; U's row i scales as the root of J_ii.
    root = np.sqrt(np.array([mass * length ** 2] * 3 + [mass]))
    unit = root[np.triu_indices(4)[0]]
    diagonal = np.isin(np.arange(_LINK), _DIAGONAL)
    x0: list[float] = []
    for link in links0:
        L = np.linalg.cholesky(np.flip(pseudo_inertia(link) + nudge))  # flip: U upper with J = U Uᵀ
        v = np.flip(L)[np.triu_indices(4)] / unit
        x0.extend(np.where(diagonal, np.log(np.where(diagonal, v, 1.0)), v))
    x = ca.SX.sym("x", N_DYNAMIC)
    links = []
    for i in range(_LINKS):
        v = x[i * _LINK:(i + 1) * _LINK]
        links.append(_link_from_cholesky(ca.vertcat(*(ca.exp(v[j]) if diagonal[j] else v[j]
                                                      for j in range(_LINK))) * ca.DM(unit)))
    pi = ca.vertcat(*links, x[_LINKS * _LINK:])  # then the platform mass and the friction, as themselves
    # ‖A π_b − w‖² = ‖diag(s) Vᵀ D⁻¹ π_b − Uᵀ w‖² + χ² of the WLS fit (A D = U diag(s) Vᵀ): b rows, not 3N
    D, U, sv, Vt = svd
    e = ca.mtimes(ca.DM((sv[:, None] * Vt / D[None, :]) @ base.combination), pi) - ca.DM(U.T @ w)
    pull = x[:_LINKS * _LINK] - ca.DM(x0)
    objective = (chi2 + ca.dot(e, e) + defaults.IDENTIFY_REGULARISATION * dof * ca.dot(pull, pull)) / dof
    lower = np.full(N_DYNAMIC, -np.inf)
    lower[_LINKS * _LINK:] = 0.0  # m_platform ≥ 0 and friction ≥ 0
    solver = ca.nlpsol("rrrt_physical_identification", "ipopt", {"x": x, "f": objective},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.max_iter": defaults.IDENTIFY_MAX_ITER, "ipopt.tol": 1e-10,
                        # the objective is χ²/dof: it stops when χ² changes by less than IDENTIFY_CHI2_CHANGE
                        # a step for IDENTIFY_CHI2_STEADY steps running
                        "ipopt.acceptable_tol": 1.0, "ipopt.acceptable_iter": IDENTIFY_CHI2_STEADY,
                        "ipopt.acceptable_obj_change_tol": IDENTIFY_CHI2_CHANGE / max(chi2, 1.0)})
    out = solver(x0=np.concatenate([x0, pi0[_LINKS * _LINK:]]), lbx=lower, ubx=np.inf)
    stats = solver.stats()
    if not stats["success"]:
        raise ConvergenceError(f"IPOPT did not solve the physically consistent fit ({stats['return_status']}, "
                               f"{stats['iter_count']} iterations); the data may not fit the robot's model")
    pi_hat = np.asarray(ca.Function("pi", [x], [pi])(out["x"])).ravel()
    values = base.combination @ pi_hat
    least = np.array([np.linalg.eigvalsh(pseudo_inertia(link))[0]
                      for link in pi_hat[:_LINKS * _LINK].reshape(_LINKS, _LINK)]).reshape(LEGS, len(LINKS))
    weighted = w - A @ values
    return PhysicalFit(pi_hat, values, samples.tau - (y - Yb @ values), float(weighted @ weighted), least,
                       int(stats["iter_count"]))


def robot_with_parameters(robot: Robot, pi: ArrayLike) -> Robot:
    """`robot` with the inertial data and friction of dynamic parameters π (each link's mass, centre
    of mass and inertia about it, per leg; the platform mass; the friction coefficients, its smoothing
    kept).

    Parameters
    ----------
    robot : Robot
        The robot (its geometry, environment and drive are kept).
    pi : array_like, shape (N_DYNAMIC,)
        Dynamic parameters (DYNAMIC_PARAMETERS' order) of physical bodies: every link's mass > 0.

    Returns
    -------
    Robot
        The robot with those parameters: dynamic_parameters of it gives π back.

    Raises
    ------
    InputError
        If π is malformed or a link is not a physical body.
    """
    instance("robot", robot, Robot)
    values = finite_array("pi (the dynamic parameters)", pi, (N_DYNAMIC,))
    links = values[:_LINKS * _LINK].reshape(LEGS, len(LINKS), _LINK)
    masses, com, inertia = [], [], []
    for j in range(len(LINKS)):
        ms, cs, Is = [], [], []
        for k in range(LEGS):
            m, h, (xx, yy, zz, xy, xz, yz) = links[k, j, 0], links[k, j, 1:4], links[k, j, 4:]
            if not m > 0:
                raise InputError(f"leg {k + 1}'s {LINKS[j]} has mass {m!r} kg; expected > 0 (a physical body)")
            c = h / m
            I_O = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            I_C = I_O - m * (c @ c * np.eye(3) - np.outer(c, c))
            ms.append(float(m))
            cs.append(tuple(c.tolist()))
            Is.append(tuple(map(tuple, I_C.tolist())))
        masses.append(tuple(ms))
        com.append(tuple(cs))
        inertia.append(tuple(Is))
    rest = dict(zip(DYNAMIC_PARAMETERS[_LINKS * _LINK:], values[_LINKS * _LINK:]))
    friction = Friction(rest["actuated_coulomb"], rest["actuated_viscous"], rest["passive_coulomb"],
                        rest["passive_viscous"], friction_of(robot).smoothing)
    return replace(robot, inertial=Inertial(tuple(masses), float(rest["m_platform"]), tuple(com), tuple(inertia)),
                   friction=friction, given_inertial=None)
