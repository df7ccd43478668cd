"""Dynamic identification (identify.dynamic, rrrt identify) against data no one here wrote: torques
from MuJoCo's inverse dynamics of the exported MJCF along `rrrt excite`'s trajectory, with Gaussian
noise; the number of base parameters against the rank of Pinocchio's joint-torque regressor of the
spanning tree projected through the loop closure; exact recovery from the cut-open Newton–Euler
inverse dynamics (a second derivation beside the regressor's virtual work); the statistics of the
estimates over seeds; the physically consistent fit's constraints; refused input."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from test_cli import assert_user_error, run, run_json

import rrrt_runtime as rrrt
from rrrt_runtime.core import defaults as rrrt_defaults
from rrrt_runtime.core.csvfile import header
from rrrt_runtime.core.errors import InputError
from rrrt_runtime.identify import dynamic
from rrrt_runtime.model.regressor import random_states
from rrrt_runtime.model.trajectory import COLUMNS

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)

ROBOT = rrrt.preset("thesis-dynamics")
#: The torques' measurement noise per joint, N·m: unequal, so that the weighting matters.
SIGMA = np.array([0.05, 0.03, 0.04])
RATE = 500.0  # Hz
#: The filtered fit's cut-off, Hz. The optimised excitation brushes the legs' singularity margin, where the
#: torques are not band-limited at the default 20 Hz: noise-free, the filtered torques of one of the
#: optimiser's paths differed from the torques of the filtered motion by 0.15 N·m rms (1.2 at the
#: nearest pass) at 20 Hz, 0.007 at 40 Hz; higher cut-offs pass more of the differentiated position noise.
FILTERED_CUTOFF = 40.0


@pytest.fixture(scope="module")
def exciting(excitation):
    """The identification trajectory, one period of `rrrt excite`'s optimised motion (of the servo
    robot, the same mechanism within its drives' limits) at RATE, and a held-out one: a
    hand-written Fourier path of 4 s."""
    motion = excitation.motion
    t = np.arange(round(motion.period * RATE)) / RATE
    return (rrrt.Trajectory("excitation", t, *motion(t, np), motion=motion),
            dynamic.fourier_path(2, duration=4.0, rate=RATE))


def mujoco_torques(trajectory, robot=ROBOT):
    """The actuator torques MuJoCo's inverse dynamics gives along the trajectory (test_export_mjcf's
    solve: the tree's mj_inverse = Bᵀ τ + J_eqᵀ λ at the project's joint motion)."""
    pytest.importorskip("mujoco")
    from test_export_mjcf import _dense, _model, _mujoco_tau

    model = _dense(_model(robot=robot))
    import mujoco

    data = mujoco.MjData(model)
    res = rrrt.inverse_dynamics(robot, trajectory)
    return np.array([_mujoco_tau(model, data, res, i) for i in range(len(trajectory.t))])


@pytest.fixture(scope="module")
def mujoco_data(exciting):
    return tuple(mujoco_torques(trajectory) for trajectory in exciting)


@pytest.fixture(scope="module")
def truth():
    """The thesis robot's base parameters (the MJCF's stand-ins change its torques by 1e-12 of them)."""
    base = rrrt.base_parameters(ROBOT)
    return base, base.values(rrrt.dynamic_parameters(ROBOT))


def noisy(tau, rng, sigma=SIGMA):
    return tau + rng.normal(0, 1, tau.shape) * sigma


# --- recovery ------------------------------------------------------------------------------------------

def test_noise_free_newton_euler_torques_give_the_base_parameters_exactly(exciting, truth):
    traj = exciting[0]
    tau = rrrt.inverse_dynamics(ROBOT, traj).tau
    result = dynamic.identify(ROBOT, traj.t, traj.p, tau, traj.pd, traj.pdd)
    base, values = truth
    assert result.base.base_names == base.base_names and result.base.count == 41
    scale = np.abs(values).max()
    assert np.abs(result.values - values).max() < 1e-8 * scale
    assert np.abs(result.residuals()).max() < 1e-9 * np.abs(tau).max()


@pytest.mark.parametrize("derivatives", ["measured", "filtered"])
def test_mujoco_torques_identified_reproduce_a_held_out_trajectory_to_the_noise_level(exciting, mujoco_data, truth,
                                                                                       derivatives):
    """Fit on noisy MuJoCo torques of one exciting path; on another, held out, with its own noise, the
    residual e = τ_measured − Y_b π̂_b of joint k has variance σ_k² + y_b Cov y_bᵀ (noise plus the
    estimate's). T_k = Σ e² / that variance over the N held-out samples is about χ²_N: T_k / N lies
    within 1 ± 5 √(2 / N). Filtered: the velocities and accelerations are not given; positions carry
    1 µm of noise. The noise level σ_k is then the residual the true parameters leave on the filtered
    held-out samples; on that gentle path it is the noises' alone (the torque noise filtered, and the
    torques the position noise moves through the filtered states: within 10 %), so the filtering adds
    no error of its own there; and the fit's estimate of it on its own path is within 10 % of the true
    parameters' residual there."""
    rng = np.random.default_rng(11)
    (fit, held), (tau_fit, tau_held) = exciting, mujoco_data
    base, values = truth

    def true_torques(samples):
        return base.base_regressor(rrrt.regressor(ROBOT, samples.p, samples.pd, samples.pdd)) @ values

    def rms(tau, samples):  # what the true parameters leave of the torques tau at the samples' states
        return np.sqrt(np.mean((tau - true_torques(samples)) ** 2, axis=0))

    if derivatives == "measured":
        result = dynamic.identify(ROBOT, fit.t, fit.p, noisy(tau_fit, rng), fit.pd, fit.pdd)
        s = dynamic.prepare_samples(held.t, held.p, noisy(tau_held, rng), held.pd, held.pdd)
        noise = SIGMA ** 2
    else:
        result = dynamic.identify(ROBOT, fit.t, fit.p + rng.normal(0, 1e-6, fit.p.shape), noisy(tau_fit, rng),
                                  cutoff=FILTERED_CUTOFF)
        assert np.all(np.abs(result.sigma / rms(result.samples.tau, result.samples) - 1) < 0.1)
        position_noise, torque_noise = rng.normal(0, 1e-6, held.p.shape), noisy(np.zeros_like(tau_held), rng)
        s = dynamic.prepare_samples(held.t, held.p + position_noise, tau_held + torque_noise, cutoff=FILTERED_CUTOFF)
        noise = rms(s.tau, s) ** 2
        clean = dynamic.prepare_samples(held.t, held.p, tau_held, cutoff=FILTERED_CUTOFF)
        filtered_noise = dynamic.prepare_samples(held.t, held.p, torque_noise, cutoff=FILTERED_CUTOFF).tau
        noise_alone = rms(true_torques(clean) + filtered_noise, s)
        assert np.all(np.abs(np.sqrt(noise) / noise_alone - 1) < 0.1), (np.sqrt(noise), noise_alone)
    Yb = result.base.base_regressor(rrrt.regressor(ROBOT, s.p, s.pd, s.pdd))
    e = s.tau - Yb @ result.values
    variance = noise + np.einsum("nki,ij,nkj->nk", Yb, result.covariance, Yb)
    T = np.sum(e ** 2 / variance, axis=0)
    n = len(s.t)
    assert np.all(np.abs(T / n - 1) < 5 * math.sqrt(2 / n)), T / n
    if derivatives == "measured":  # the weights: the residual standard deviations of the OLS pass
        assert np.all(np.abs(result.sigma / SIGMA - 1) < 5 / math.sqrt(2 * len(fit.t))), result.sigma


def test_the_errors_lie_within_their_standard_errors_as_often_as_statistics_says(exciting, mujoco_data, truth):
    """60 noisy copies of the MuJoCo torques: the standardised errors z = (π̂_b − π_b) / se fall within
    ±1 as often as P(|t| < 1) (binomial band of 4 standard deviations; one parameter per seed, in
    turn, so that the counts are independent); χ²/dof averages 1, and the Mahalanobis distance of the
    whole error vector d² / 41 follows F(41, dof)."""
    seeds, (traj, _), (tau, _), (_, values) = 60, exciting, mujoco_data, truth
    rng = np.random.default_rng(2017)
    inside, variances, mahalanobis = 0, [], []
    for seed in range(seeds):
        result = dynamic.identify(ROBOT, traj.t, traj.p, noisy(tau, rng), traj.pd, traj.pdd)
        error = result.values - values
        i = seed % len(values)
        inside += abs(error[i] / result.std_error[i]) < 1
        variances.append(result.residual_variance)
        mahalanobis.append(error @ np.linalg.solve(result.covariance, error) / len(values))
    dof = result.dof
    expected = stats.t.cdf(1, dof) - stats.t.cdf(-1, dof)
    assert abs(inside - seeds * expected) < 4 * math.sqrt(seeds * expected * (1 - expected)), inside
    assert abs(np.mean(variances) - 1) < 4 * math.sqrt(2 / dof / seeds), np.mean(variances)
    f = stats.f(len(values), dof)
    assert abs(np.mean(mahalanobis) - f.mean()) < 4 * f.std() / math.sqrt(seeds), np.mean(mahalanobis)


def test_filtered_estimates_are_covered_as_often_and_the_filters_bias_is_small(exciting, mujoco_data, truth):
    """Without measured derivatives (1 µm of position noise), 60 noisy copies: each parameter's
    standardised error falls within ±1 as often as P(|t| < 1) (the binomial band of 4 standard
    deviations, one parameter per seed): the decimation leaves samples whose noise is about
    independent, as the standard errors assume. The filtering and differentiation of noise-free data leave
    a deterministic error below a quarter of a standard error on every parameter (measured: 0.17) —
    summed over all 41 it is what lifts the Mahalanobis distance d² / 41 to about 1.3, so that is not
    asserted here. Both depend on the path at the default 20 Hz: on an optimised path that passed nearer
    a leg's singularity margin (|sin θ2| 0.127, from a reassociated derivation's rounding) the bias was
    2.3 standard errors, and at FILTERED_CUTOFF the coverage 59 of 60."""
    seeds, (traj, _), (tau, _), (_, values) = 60, exciting, mujoco_data, truth
    rng = np.random.default_rng(2018)
    inside = 0
    for seed in range(seeds):
        result = dynamic.identify(ROBOT, traj.t, traj.p + rng.normal(0, 1e-6, traj.p.shape), noisy(tau, rng))
        i = seed % len(values)
        inside += abs((result.values[i] - values[i]) / result.std_error[i]) < 1
    expected = stats.t.cdf(1, result.dof) - stats.t.cdf(-1, result.dof)
    assert abs(inside - seeds * expected) < 4 * math.sqrt(seeds * expected * (1 - expected)), inside
    exact = dynamic.identify(ROBOT, traj.t, traj.p, tau, sigma=result.sigma)
    assert np.abs((exact.values - values) / result.std_error).max() < 0.25


# --- the base parameters' count, independently --------------------------------------------------------

@pytest.mark.parametrize(("order", "cutoff", "rate", "padlen"), [(4, 20.0, 500.0, 75), (1, 10.0, 300.0, 3),
                                                              (2, 5.0, 100.0, 999), (6, 100.0, 1000.0, 200),
                                                              (4, 0.2, 1000.0, 3000), (8, 1.0, 1000.0, 3000),
                                                              (5, 240.0, 500.0, 10)])
def test_the_low_pass_is_scipys_butter_and_sosfiltfilt(order, cutoff, rate, padlen):
    signal = pytest.importorskip("scipy.signal")
    from rrrt_runtime.identify import lowpass

    x = np.random.default_rng(order).normal(size=(5000, 2)).cumsum(axis=0)  # a random walk, of every frequency
    y = lowpass.filtfilt(lowpass.butterworth(order, cutoff, rate), x, padlen)
    y_ref = signal.sosfiltfilt(signal.butter(order, cutoff, fs=rate, output="sos"), x, axis=0, padlen=padlen)
    # Rounding grows as the poles near z = 1, by about (rate / cutoff)²: SciPy filtering these very
    # sections differs from SciPy's own sections by 3e-11 at cutoff / rate = 2e-4
    assert np.abs(y - y_ref).max() < max(1e-13, 1e-16 * (rate / cutoff) ** 2) * np.abs(y_ref).max()


def test_the_base_parameter_count_is_the_rank_of_pinocchios_projected_tree_regressor():
    """Pinocchio's joint-torque regressor of the spanning tree (tests/reference/pinocchio_3rrrt.py:
    three 5-joint legs, the platform on leg 1's last body) at the closed chain's joint motion,
    projected onto the actuators through the loop closure: with q̇ = W ṗ, Wᵀ(Y_tree φ + τ_f) = Wᵀ S τ,
    so τ = (Wᵀ S)⁻¹ Wᵀ [Y_tree, friction columns]. Its columns: links 1–3 of every leg, the mass of
    leg 1's last body (the platform's: that body only translates), and the four friction
    coefficients of spec §9 written here from the joint rates. Stacked over 60 states its rank is 41
    with a gap of 13 orders; and with the robot's own parameters it gives the reference's torques."""
    pin = pytest.importorskip("pinocchio")
    import pinocchio_3rrrt as reference

    table = {"L1": 0.4, "L2": 0.1, "L3": [0.8] * 3, "R": 0.4, "r": 0.1, "m": [2.0, 0.5, 2.0], "mp": 3.0}
    prep = reference.prepare(table)
    actuated = np.zeros(15, bool)
    actuated[[0, 5, 10]] = True
    S = np.zeros((15, 3))
    S[[0, 5, 10], [0, 1, 2]] = 1
    smoothing = rrrt.Friction().smoothing
    phi = np.concatenate([*(prep.model.inertias[5 * k + j + 1].toDynamicParameters() for k in range(3)
                            for j in range(3)), prep.model.inertias[5].toDynamicParameters()[:1], [0.0] * 4])
    P, PD, PDD = random_states(ROBOT, 60, seed=5)
    rows = []
    for p, pd, pdd in zip(P, PD, PDD):
        solution = reference.inverse_dynamics_prepared(prep, p, pd, pdd)
        q, qd, qdd = (solution[key].ravel() for key in ("q", "qd", "qdd"))
        W = np.column_stack([reference.inverse_dynamics_prepared(prep, p, e, np.zeros(3))["qd"].ravel()
                             for e in np.eye(3)])
        Y = pin.computeJointTorqueRegressor(prep.model, prep.data, q, qd, qdd)
        blocks = [Y[:, 10 * (5 * k + j):10 * (5 * k + j + 1)] for k in range(3) for j in range(3)] + [Y[:, 40:41]]
        friction = np.column_stack([np.where(actuated, np.tanh(qd / smoothing), 0), np.where(actuated, qd, 0),
                                    np.where(~actuated, np.tanh(qd / smoothing), 0), np.where(~actuated, qd, 0)])
        closed = np.linalg.solve(W.T @ S, W.T @ np.hstack(blocks + [friction]))
        assert np.allclose(closed @ phi, solution["tau"], rtol=0, atol=1e-9 * np.abs(solution["tau"]).max())
        rows.append(closed)
    A = np.vstack(rows)
    norms = np.linalg.norm(A, axis=0)
    acting = norms > 1e-12 * norms.max()
    s = np.linalg.svd(A[:, acting] / norms[acting], compute_uv=False)
    rank = int(np.sum(s > 1e-8 * s[0]))
    assert rank == rrrt.base_parameters(ROBOT).count == 41
    assert s[rank - 1] / s[0] > 1e-4 and s[rank] / s[0] < 1e-13


# --- the physically consistent fit ---------------------------------------------------------------------

def solid_robot():
    """A robot whose links are solid bodies (each inertia about its centre of mass strictly inside
    the triangle inequality), centres of mass off the link axes, and friction: every link's
    pseudo-inertia is positive definite, so the consistent fit need not sit on a boundary."""
    masses, lengths = (2.0, 0.5, 2.0), (0.4, 0.1, 0.8)
    com = tuple((L / 2, 0.01, -0.005) for L in lengths)
    inertia = tuple(np.diag([m * 0.02 ** 2, m * L ** 2 / 12 + m * 0.01 ** 2, m * L ** 2 / 12 + 2 * m * 0.01 ** 2])
                    .tolist() for m, L in zip(masses, lengths))
    return rrrt.Robot("solid", ROBOT.geometry, rrrt.Inertial(masses, 3.0, com, inertia),
                      friction=rrrt.Friction(0.2, 0.05, 0.02, 0.01))


def test_the_physical_fit_keeps_its_constraints_and_agrees_with_wls_on_a_consistent_robot(exciting):
    robot = solid_robot()
    traj = exciting[0]
    rng = np.random.default_rng(5)
    tau = noisy(rrrt.inverse_dynamics(robot, traj).tau, rng)
    start = dynamic.robot_with_parameters(robot, rrrt.dynamic_parameters(robot) * 1.2)  # 20 % off: the start
    result = dynamic.identify(start, traj.t, traj.p, tau, traj.pd, traj.pdd, physical=True)
    fit = result.physical
    assert np.all(fit.least_eigenvalue > 0)
    for link in fit.pi[:90].reshape(9, 10):  # each link: m > 0, the inertia about the CoM PD, the triangle inequality
        m, c = link[0], link[1:4] / link[0]
        xx, yy, zz, xy, xz, yz = link[4:]
        I_C = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) - m * (c @ c * np.eye(3) - np.outer(c, c))
        eig = np.linalg.eigvalsh(I_C)
        assert m > 0 and eig[0] > 0 and eig[2] <= eig[0] + eig[1]
    assert np.all(fit.pi[90:] >= 0)
    # The noise puts the WLS estimate of the weakly excited combinations outside the physical set (their
    # relative standard errors reach 1000 %): the fit moves them back by about one standard error, at a χ²
    # cost far below χ²'s own spread √(2 dof).
    z = (fit.values - result.values) / result.std_error
    assert np.abs(z).max() < 3, z
    assert result.chi2 <= fit.chi2 < result.chi2 + math.sqrt(2 * result.dof)
    truth = result.base.values(rrrt.dynamic_parameters(robot))
    assert np.abs((fit.values - truth) / result.std_error).max() < 5


def test_the_physical_fit_of_slender_rods_stays_physical_at_a_small_cost(exciting, mujoco_data):
    """The thesis robot's links are rods (zero inertia about their axes): on the boundary of the
    feasible set, so with noise the WLS estimate is not physical and the constrained fit costs χ²."""
    traj, tau = exciting[0], mujoco_data[0]
    result = dynamic.identify(ROBOT, traj.t, traj.p, noisy(tau, np.random.default_rng(6)), traj.pd, traj.pdd,
                              physical=True)
    assert np.all(result.physical.least_eigenvalue > 0)
    assert result.chi2 <= result.physical.chi2 < result.chi2 + 3 * math.sqrt(2 * result.dof)
    assert np.all(result.rms(True) < 1.1 * result.rms())


# --- the command --------------------------------------------------------------------------------------

def write_measurements(path, traj, tau, derivatives=True):
    columns = list(COLUMNS if derivatives else COLUMNS[:4]) + list(dynamic.TORQUE_COLUMNS)
    values = [traj.t[:, None], traj.p] + ([traj.pd, traj.pdd] if derivatives else []) + [tau]
    np.savetxt(path, np.hstack(values), delimiter=",", header=header(columns), comments="", fmt="%.17g")
    return path


@pytest.fixture(scope="module")
def measurement_file(tmp_path_factory, exciting, mujoco_data):
    path = tmp_path_factory.mktemp("identify") / "measured.csv"
    return write_measurements(path, exciting[0], noisy(mujoco_data[0], np.random.default_rng(8)), derivatives=False)


def test_cli_reports_the_fit_and_writes_a_robot_file_every_command_reads(measurement_file, tmp_path, truth):
    out = tmp_path / "identified.toml"
    data, _ = run_json("identify", "--measurements", measurement_file, "--physical", "--output", out,
                       "--plot", tmp_path / "figures")
    base, values = truth
    assert data["base_parameters"] == list(base.base_names) and data["samples"] == len(data["t"])
    assert data["filter"]["cutoff"] == rrrt_defaults.IDENTIFY_CUTOFF
    z = (np.array(list(data["identified"].values())) - values) / np.array(list(data["std_error"].values()))
    assert np.abs(z).max() < 5
    identified = rrrt.load_robot(out)
    pi = np.array(list(data["physical"]["pi"].values()))
    assert np.allclose(rrrt.dynamic_parameters(identified), pi, rtol=1e-12, atol=1e-15)
    code, text, err = run("dynamics", "--robot", out, "--trajectory", "circle", "--samples", "21")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == ["identify_parameters.png",
                                                                       "identify_residuals.png"]
    code, _, err = run("identify", "--measurements", measurement_file, "--physical", "--output", out)
    assert_user_error(code, "", err, "exists")


def test_cli_text_names_the_numbers(measurement_file):
    code, out, err = run("identify", "--measurements", measurement_file)
    assert code == 0, err
    assert "Weighted least squares on 41 base parameters" in out and "Condition number" in out
    assert "m_platform" in out and f"low-passed at {rrrt_defaults.IDENTIFY_CUTOFF:g} Hz" in out


# --- refused input ------------------------------------------------------------------------------------

def _csv(path, columns, rows):
    path.write_text(",".join(columns) + "\n" + "\n".join(",".join(str(v) for v in row) for row in rows) + "\n")
    return path


FULL = ["t [s]", "x [m]", "y [m]", "z [m]", "tau_leg1 [N*m]", "tau_leg2 [N*m]", "tau_leg3 [N*m]"]


@pytest.mark.parametrize("columns, rows, fragments", [
    (FULL[:-1], [[0, 0, 0, 1, 0, 0]] * 2, ["column 'tau_leg3' is missing"]),
    (FULL, [[0, 0, 0, 1, 0, 0, 0], [1, 0, 0, 1, "nan", 0, 0]], ["line 3, column 'tau_leg1'", "not finite"]),
    (FULL, [[0, 0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0, 0]], ["expected strictly increasing times"]),
    (FULL + ["vx [m/s]"], [[0, 0, 0, 1, 0, 0, 0, 0]] * 1 + [[1, 0, 0, 1, 0, 0, 0, 0]],
     ["has column(s) vx but not vy, vz", "all three of vx, vy, vz or none"]),
    (["t [ms]"] + FULL[1:], [[0, 0, 0, 1, 0, 0, 0], [1, 0, 0, 1, 0, 0, 0]], ["the unit is [ms]; expected [s]"]),
])
def test_malformed_measurement_files_are_refused(tmp_path, columns, rows, fragments):
    path = _csv(tmp_path / "bad.csv", columns, rows)
    assert_user_error(*run("identify", "--measurements", path), *fragments)


def test_too_few_samples_and_unexciting_motion_are_refused(tmp_path, exciting):
    traj = exciting[0]
    few = slice(0, 12)
    tau = rrrt.inverse_dynamics(ROBOT, traj).tau
    with pytest.raises(InputError, match="36 torques, too few for 41 base parameters"):
        dynamic.identify(ROBOT, traj.t[few], traj.p[few], tau[few], traj.pd[few], traj.pdd[few])
    still = rrrt.Trajectory("still", traj.t[:200], np.tile(traj.p[0], (200, 1)), np.zeros((200, 3)), np.zeros((200, 3)))
    path = write_measurements(tmp_path / "still.csv", still, np.tile(tau[0], (200, 1)))
    assert_user_error(*run("identify", "--measurements", path), "does not excite every base parameter")


def test_filter_settings_and_sampling_are_checked(tmp_path, exciting):
    traj = exciting[0]
    tau = rrrt.inverse_dynamics(ROBOT, traj).tau
    path = write_measurements(tmp_path / "m.csv", traj, tau, derivatives=False)
    assert_user_error(*run("identify", "--measurements", path, "--cutoff", "300"),
                      "below the Nyquist frequency 250 Hz")
    jitter = traj.t + np.where(np.arange(len(traj.t)) % 2, 2e-4, 0)
    with pytest.raises(InputError, match="uniformly sampled"):
        dynamic.prepare_samples(jitter, traj.p, tau)
    assert_user_error(*run("identify", "--measurements", path, "--output", tmp_path / "r.toml"),
                      "--output needs --physical")
    assert not (tmp_path / "r.toml").exists()
    assert_user_error(*run("identify", "--measurements", path, "--sigma", "0.1", "0", "0.1"), "sigma must be > 0")


def test_a_dynamics_csv_is_a_measurement_file(tmp_path, exciting, truth):
    """`rrrt dynamics --csv` writes the columns identify reads (positions, derivatives, tau_leg1..3):
    its noise-free torques give the base parameters back, through both commands' files."""
    trajectory, out = tmp_path / "path.csv", tmp_path / "dynamics.csv"
    rrrt.to_csv(exciting[0], trajectory)
    code, _, err = run("dynamics", "--trajectory-file", trajectory, "--csv", out)
    assert code == 0, err
    data, _ = run_json("identify", "--measurements", out)
    assert data["filter"] is None and data["samples"] == len(exciting[0].t)
    _, values = truth
    assert np.abs(np.array(list(data["identified"].values())) - values).max() < 1e-8 * np.abs(values).max()


def test_the_figures_are_labelled_and_not_clipped(measurement_file, tmp_path, monkeypatch):
    from test_figures import _overhang

    from rrrt_runtime.present import identification, plots

    drawn = []
    monkeypatch.setattr(identification, "save_figure", lambda fig, path: drawn.append(fig) or path)
    code, _, err = run("identify", "--measurements", measurement_file, "--physical", "--plot", tmp_path)
    assert code == 0, err
    assert len(drawn) == 2
    for fig in drawn:
        assert max(_overhang(fig)) <= 0.01
        assert all(ax.get_ylabel().endswith(")") for ax in fig.axes)  # every quantity with its unit
        assert fig.axes[-1].get_xlabel() and fig.axes[0].get_legend() is not None
        plots.pyplot().close(fig)
