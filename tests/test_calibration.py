"""Kinematic calibration (identify.calibration, rrrt calibrate) against an independent forward model:
truth robots with random per-leg errors, measured through a NumPy D-H chain product (tests/reference/
dh_chain.py) with Gaussian noise; the solver against SciPy's least_squares; the Jacobian against
finite differences of the reference; the pose plan against random and swapped designs."""
import contextlib
import io
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import least_squares
from test_figures import _overhang

import rrrt_runtime as rrrt
from rrrt_runtime import cli
from rrrt_runtime.analysis import accuracy as acc
from rrrt_runtime.identify import calibration as cal
from rrrt_runtime.present import calibration_plots

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import dh_chain  # noqa: E402

ROBOT = rrrt.preset("thesis-dynamics")
NOMINAL = acc.nominal(ROBOT)
#: Measurement poses (m): three rings of seven inside the workspace, away from its singular boundary.
POSES = np.array([[r * math.cos(a + z), r * math.sin(a + z), z] for z, r in ((0.7, 0.35), (0.9, 0.4), (1.05, 0.3))
                  for a in np.linspace(0, 2 * math.pi, 7, endpoint=False)])
THETA1 = rrrt.inverse_kinematics_batch(ROBOT, POSES).q[:, :, 0]  # commanded to the nominal robot
#: Measurement noise per axis, m: unequal, so that the weighting matters.
SIGMA = np.array([1e-5, 2e-5, 1.5e-5])
#: The truth's errors: 1 mm on lengths, 1 mrad on angles (standard deviations).
ERRORS = 1e-3
#: The structural null space (spec §13): R_k and r_k only enter as r_k − R_k.
GAUGE = [f"{name}_{k}" for k in (1, 2, 3) for name in ("R", "r")]
#: What the positions determine: every parameter but R_k, r_k, and r_k − R_k.
IDENTIFIABLE = [name for name in acc.PARAMETERS if name not in GAUGE]


def truth(rng):
    return NOMINAL + rng.normal(0, ERRORS, NOMINAL.size)


def measured(xi, rng, theta1=THETA1, p0=POSES):
    """The reference's positions of robot ξ at the commanded angles, with Gaussian noise SIGMA."""
    return dh_chain.forward(xi, theta1, p0) + rng.normal(0, 1, (len(theta1), 3)) * SIGMA


def identified_errors(result, xi):
    """(estimate − truth, standard error) of the identifiable parameters and of r_k − R_k."""
    errors, se = [], []
    for name in IDENTIFIABLE:
        value, e = result.estimate_of({name: 1.0})
        errors.append(value - xi[acc.PARAMETERS.index(name)])
        se.append(e)
    for k in (1, 2, 3):
        value, e = result.estimate_of({f"r_{k}": 1.0, f"R_{k}": -1.0})
        errors.append(value - (xi[acc.PARAMETERS.index(f"r_{k}")] - xi[acc.PARAMETERS.index(f"R_{k}")]))
        se.append(e)
    return np.array(errors), np.array(se)


# --- the reference and the model ----------------------------------------------------------------------

def test_the_reference_closes_on_the_closed_form_ik(rng):
    """Positions from the reference's chain product at the angles of spec §3's closed form with per-leg
    parameters (§13): the two halves of the reference agree with each other."""
    xi = truth(rng)
    legs = xi.reshape(3, 7)
    true = np.column_stack([dh_chain.leg_ik(POSES, np.tile(legs[k], (len(POSES), 1)))[0] for k in range(3)])
    start = POSES + rng.normal(0, 0.01, POSES.shape)
    assert np.allclose(dh_chain.forward(xi, true - legs[:, 6], start), POSES, rtol=0, atol=1e-12)


def test_the_model_matches_the_reference(rng):
    for _ in range(5):
        xi = truth(rng)
        p, closed = acc.closure_fk(ROBOT, THETA1, xi, POSES)
        assert closed.all()
        assert np.allclose(p, dh_chain.forward(xi, THETA1, POSES), rtol=0, atol=1e-12)


def test_the_jacobian_matches_finite_differences_of_the_reference(rng):
    xi = truth(rng)
    rows = slice(0, 7)
    p = dh_chain.forward(xi, THETA1[rows], POSES[rows])
    S = acc.parameter_sensitivity(p, THETA1[rows], xi)[0]
    h = 1e-6
    for i in range(xi.size):
        e = np.zeros_like(xi)
        e[i] = h
        fd = (dh_chain.forward(xi + e, THETA1[rows], p) - dh_chain.forward(xi - e, THETA1[rows], p)) / (2 * h)
        assert np.allclose(S[:, :, i], fd, rtol=1e-6, atol=1e-8), acc.PARAMETERS[i]


# --- statistics over seeds ----------------------------------------------------------------------------

def test_the_errors_lie_within_their_standard_errors_as_often_as_statistics_says():
    """120 truth robots, each measured once with noise. The standardised errors z of the identifiable
    quantities (estimated s², so Student's t with 3N − 18 degrees of freedom) fall within ±1 as
    often as P(|t| < 1), within a binomial band of 4 standard deviations; one quantity per seed, in
    turn, so that the counts are independent. χ²/dof averages 1 (its mean over seeds has std
    √(2/dof/seeds)), and the whole error vector's Mahalanobis distance d² / 18 follows F(18, dof)."""
    seeds = 120
    rng = np.random.default_rng(2016)
    xis = NOMINAL + rng.normal(0, ERRORS, (seeds, NOMINAL.size))
    p_true = dh_chain.forward(np.repeat(xis, len(POSES), axis=0), np.tile(THETA1, (seeds, 1)),
                              np.tile(POSES, (seeds, 1))).reshape(seeds, len(POSES), 3)
    inside, variances, mahalanobis = 0, [], []
    quantities = len(IDENTIFIABLE) + 3
    for s in range(seeds):
        result = cal.calibrate(ROBOT, THETA1, p_true[s] + rng.normal(0, 1, POSES.shape) * SIGMA, SIGMA)
        assert result.rank == 18
        errors, se = identified_errors(result, xis[s])
        inside += abs(errors[s % quantities] / se[s % quantities]) < 1
        variances.append(result.residual_variance)
        mahalanobis.append(errors @ np.linalg.solve(_covariance(result), errors) / quantities)
    dof = result.dof
    expected = stats.t.cdf(1, dof) - stats.t.cdf(-1, dof)
    band = 4 * math.sqrt(seeds * expected * (1 - expected))
    assert abs(inside - seeds * expected) < band, (inside, seeds * expected, band)
    assert abs(np.mean(variances) - 1) < 4 * math.sqrt(2 / dof / seeds), np.mean(variances)
    f = stats.f(quantities, dof)
    assert abs(np.mean(mahalanobis) - f.mean()) < 4 * f.std() / math.sqrt(seeds), (np.mean(mahalanobis), f.mean())


def _coefficients(a):
    """The identifiable quantity a (identified_errors' order) as {name: coefficient}."""
    if a < len(IDENTIFIABLE):
        return {IDENTIFIABLE[a]: 1.0}
    k = a - len(IDENTIFIABLE) + 1
    return {f"r_{k}": 1.0, f"R_{k}": -1.0}


def _covariance(result):
    """The covariance of identified_errors' quantities, from the result's."""
    quantities = len(IDENTIFIABLE) + 3
    A = np.array([[_coefficients(a).get(name, 0.0) for name in result.parameters] for a in range(quantities)])
    return A @ result.covariance @ A.T


# --- the solver ------------------------------------------------------------------------------------------

def _scipy(xi0, columns, p):
    """SciPy's least_squares (trust region, 2-point finite differences) on the same objective."""
    def residual(x):
        xi = xi0.copy()
        xi[columns] = x
        q, closed = acc.closure_fk(ROBOT, THETA1, xi, p)
        assert closed.all()
        return ((p - q) / SIGMA).ravel()
    sol = least_squares(residual, xi0[columns], jac="2-point", x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return sol


def test_the_optimum_is_scipys(rng):
    """With every parameter identifiable (R_k left out), the same optimum to a thousandth of a standard
    error; with all 21, the same χ² and the same identifiable quantities (SciPy stops somewhere on
    the unidentifiable directions)."""
    xi = truth(rng)
    p = measured(xi, rng)
    names = [name for name in acc.PARAMETERS if not name.startswith("R_")]
    columns = [acc.PARAMETERS.index(name) for name in names]
    ours = cal.calibrate(ROBOT, THETA1, p, SIGMA, names)
    theirs = _scipy(NOMINAL, columns, p)
    assert ours.rank == len(names) and not ours.unidentifiable
    assert np.all(np.abs(theirs.x - ours.xi[columns]) < 1e-3 * ours.std_error)
    assert math.isclose(2 * theirs.cost, ours.chi2, rel_tol=1e-9)
    full = cal.calibrate(ROBOT, THETA1, p, SIGMA)
    theirs = _scipy(NOMINAL, list(range(21)), p)
    assert math.isclose(2 * theirs.cost, full.chi2, rel_tol=1e-9)
    assert math.isclose(full.chi2, ours.chi2, rel_tol=1e-9)
    fitted = NOMINAL.copy()
    fitted[:] = theirs.x
    for a in range(len(IDENTIFIABLE) + 3):
        c = _coefficients(a)
        value = sum(v * fitted[acc.PARAMETERS.index(n)] for n, v in c.items())
        ours_value, se = full.estimate_of(c)
        assert abs(value - ours_value) < 1e-3 * se, c


def test_the_unidentifiable_combinations_are_named_and_held(rng):
    xi = truth(rng)
    result = cal.calibrate(ROBOT, THETA1, measured(xi, rng), SIGMA)
    assert result.rank == 18
    assert sorted(u.describe() for u in result.unidentifiable) == ["R_1 + r_1", "R_2 + r_2", "R_3 + r_3"]
    for u in result.unidentifiable:
        assert u.singular_value < 1e-12 and set(u.direction) == set(u.held)
        assert np.allclose(list(u.direction.values()), 1.0)  # R_k and r_k move together
        i, j = (acc.PARAMETERS.index(name) for name in u.held)
        assert math.isclose(result.xi[i] + result.xi[j], NOMINAL[i] + NOMINAL[j], rel_tol=1e-14)
    # The direction does leave the reference's positions unchanged.
    moved = xi.copy()
    moved[[acc.PARAMETERS.index("R_2"), acc.PARAMETERS.index("r_2")]] += 0.01
    assert np.allclose(dh_chain.forward(moved, THETA1, POSES), dh_chain.forward(xi, THETA1, POSES), rtol=0, atol=1e-12)
    # Without r_k every parameter is identifiable.
    subset = cal.calibrate(ROBOT, THETA1, measured(xi, rng), SIGMA, [n for n in acc.PARAMETERS if not n.startswith("r_")])
    assert subset.rank == 18 and not subset.unidentifiable


def test_noise_free_measurements_give_the_truth(rng):
    xi = truth(rng)
    result = cal.calibrate(ROBOT, THETA1, dh_chain.forward(xi, THETA1, POSES), SIGMA)
    errors, _ = identified_errors(result, xi)
    assert np.max(np.abs(errors)) < 1e-10
    assert result.rms() < 1e-12 and result.rms(False) > 1e-3


def test_parameters_not_asked_keep_their_values(rng):
    xi = truth(rng)
    result = cal.calibrate(ROBOT, THETA1, measured(xi, rng), SIGMA, ["L3_2", "theta1_offset_1"])
    others = [i for i, name in enumerate(acc.PARAMETERS) if name not in ("L3_2", "theta1_offset_1")]
    assert np.array_equal(result.xi[others], NOMINAL[others]) and result.std_error.shape == (2,)
    assert cal.check_parameters(["phi", "L1_2"]) == ("phi_1", "L1_2", "phi_2", "phi_3")  # leg-major; phi: every leg's


# --- pose planning ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def plan():
    return cal.calibration_poses(ROBOT, 12, grid=15)


def _design_logdet(poses, theta1, D, V):
    """log det of the information of the poses on the identifiable subspace (the plan's measure,
    recomputed here from the sensitivities)."""
    S = acc.parameter_sensitivity(poses, theta1, NOMINAL)[0] / (cal.check_sigma(None)[None, :, None])
    G = (S.reshape(-1, 21) * D) @ V
    return np.linalg.slogdet(G.T @ G)[1]


def test_the_plan_beats_random_designs_and_no_swap_improves_it(plan):
    """O1 against 200 random designs of the same size from the same candidates, and local optimality:
    no exchange of one chosen pose for another candidate raises det (brute force)."""
    P = dh_chain_candidates(plan)
    theta1 = rrrt.inverse_kinematics_batch(ROBOT, P).q[:, :, 0]
    S = acc.parameter_sensitivity(P, theta1, NOMINAL)[0] / cal.check_sigma(None)[None, :, None]
    J = S.reshape(-1, 21)
    D = 1 / np.linalg.norm(J, axis=0)
    V = np.linalg.svd(J * D, full_matrices=False)[2][:plan.rank].T
    chosen = _design_logdet(plan.p, plan.theta1, D, V)
    rng = np.random.default_rng(1)
    for _ in range(200):
        pick = rng.choice(len(P), len(plan.p), replace=False)
        assert _design_logdet(P[pick], theta1[pick], D, V) < chosen
    index = [int(np.flatnonzero(np.all(np.isclose(P, p, rtol=0, atol=1e-12), axis=1))[0]) for p in plan.p]
    for slot in range(len(index)):
        for c in rng.choice(len(P), 40, replace=False):
            if c in index:
                continue
            swapped = index.copy()
            swapped[slot] = c
            assert _design_logdet(P[swapped], theta1[swapped], D, V) <= chosen + 1e-9
    assert math.isclose(plan.o1, math.exp(chosen / (2 * plan.rank)) / math.sqrt(len(plan.p)), rel_tol=1e-9)


def dh_chain_candidates(plan):
    """The plan's candidates, rebuilt as calibration_poses documents them: the workspace grid's points
    above the base where every leg reaches with κ <= the largest condition number."""
    from rrrt_runtime.analysis.workspace import box_points, measures
    P = box_points(ROBOT, 15)
    P = P[P[:, 2] > 0]
    m = measures(ROBOT, P)
    P = P[m.reachable & (m.kappa <= rrrt.core.defaults.CALIBRATION_MAX_CONDITION)]
    assert len(P) == plan.candidates
    return P


def test_the_planned_poses_are_what_the_csv_says_and_the_robot_reaches(plan, tmp_path):
    path = tmp_path / "poses.csv"
    path.write_text(cal.poses_csv(plan.theta1, plan.p))
    theta1, p = cal.read_measurements(path)
    assert np.array_equal(theta1, plan.theta1) and np.array_equal(p, plan.p)
    assert np.all(p[:, 2] > 0)
    assert np.allclose(dh_chain.forward(NOMINAL, theta1, p + 0.01), p, rtol=0, atol=1e-12)


# --- the command line ----------------------------------------------------------------------------------------

def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def test_the_output_robot_reproduces_the_calibrated_model(rng, tmp_path):
    xi = truth(rng)
    p = measured(xi, rng)
    path = tmp_path / "measurements.csv"
    path.write_text(cal.poses_csv(THETA1, p))
    output = tmp_path / "calibrated.toml"
    code, out, err = run("calibrate", "--measurements", path, "--sigma", *SIGMA, "--output", output, "--json")
    assert code == 0, err
    data = json.loads(out)
    result = cal.calibrate(ROBOT, THETA1, p, SIGMA)
    assert data["identified"] == pytest.approx(result.estimates, rel=1e-12, abs=1e-15)
    assert data["rank"] == 18 and len(data["unidentifiable"]) == 3 and data["files"] == [str(output)]
    robot = rrrt.load_robot(output)
    assert np.allclose(acc.nominal(robot), result.xi, rtol=1e-15, atol=1e-17)
    for theta1, expected in zip(THETA1, result.p_after):
        assert np.allclose(rrrt.forward_kinematics(robot, theta1, guess=expected).p, expected, rtol=0, atol=1e-12)
    assert robot.inertial == ROBOT.inertial  # the rest of the file is the preset's
    code, _, err = run("calibrate", "--measurements", path, "--output", output)
    assert code == 2 and "exists" in err and "--force" in err
    assert run("calibrate", "--measurements", path, "--output", output, "--force")[0] == 0


def test_the_plan_command_writes_a_measurement_file(tmp_path):
    csv = tmp_path / "poses.csv"
    code, out, err = run("calibrate", "--plan", 10, "--grid", 12, "--csv", csv, "--parameter", "L1_1",
                         "--parameter", "L3_3", "--parameter", "theta1_offset_2")
    assert code == 0, err
    assert "O1" in out and csv.exists()
    theta1, p = cal.read_measurements(csv)
    assert theta1.shape == p.shape == (10, 3)
    code, out, err = run("calibrate", "--measurements", csv, "--parameter", "L1_1", "--json")
    assert code == 0, err
    assert json.loads(out)["rms_after"] < 1e-12  # the nominal robot's own positions


@pytest.mark.parametrize("content, expected", [
    ("theta1_1,theta1_2,theta1_3,x,y\n0,0,0,0,0\n", "column 'z' is missing"),
    ("theta1_1,theta1_2,theta1_3,x,y,z\n0.1,0.2,nan,0,0,1\n", "is not finite"),
    ("theta1_1 [deg],theta1_2,theta1_3,x,y,z\n0.1,0.2,0.3,0,0,1\n", "the unit is [deg]"),
    ("theta1_1,theta1_2,theta1_3,x,y,z\n0.5,0.5,0.5,0,0,1\n", "too few for 21 parameters"),
    ("theta1_1,theta1_2,theta1_3,x,y,z\n", "0 sample(s)"),
    (cal.poses_csv(np.degrees(THETA1), POSES), f"up to {np.degrees(np.abs(THETA1)).max():.6g}): expected radians"),
])
def test_bad_measurement_files_are_refused_with_a_message(tmp_path, content, expected):
    path = tmp_path / "m.csv"
    path.write_text(content)
    code, out, err = run("calibrate", "--measurements", path)
    assert code == 2 and expected in err and "Traceback" not in err, err


@pytest.mark.parametrize("argv, expected", [
    (["--parameter", "L4_1"], "unknown parameter 'L4_1'"),
    (["--parameter", "L1_1", "--parameter", "L1_1"], "named twice"),
    (["--parameter", "L1", "--parameter", "L1_2"], "'L1_2' is named twice"),
    (["--sigma", "1e-5", "0", "1e-5"], "sigma must be > 0"),
    (["--grid", "10"], "--grid applies to --plan"),
])
def test_bad_options_are_refused_with_a_message(tmp_path, argv, expected):
    path = tmp_path / "m.csv"
    path.write_text(cal.poses_csv(THETA1, POSES))
    code, out, err = run("calibrate", "--measurements", path, *argv)
    assert code == 2 and expected in err, err


def test_measurements_of_another_robot_are_refused(tmp_path):
    """Positions in mm for a robot in m: no platform of the robot is near them."""
    path = tmp_path / "m.csv"
    path.write_text(cal.poses_csv(THETA1, POSES * 1000))
    code, _, err = run("calibrate", "--measurements", path)
    assert code == 2 and "places no platform near measurement(s) 1, 2, 3, 4, 5 and 16 more" in err, err


def test_angles_in_degrees_are_refused_by_the_library_too():
    with pytest.raises(rrrt.InputError, match=r"measurement\(s\) 1, 2, 3, 4, 5 and 16 more exceed 2π .* expected "
                                             "radians, not degrees"):
        cal.calibrate(ROBOT, np.degrees(THETA1), POSES)


# --- the figures ---------------------------------------------------------------------------------------------

def _robot_of(xi):
    """The preset with per-leg parameters ξ (written here from the leg-major order, not Calibration.robot)."""
    legs = xi.reshape(3, len(dh_chain.NAMES))
    return ROBOT.with_geometry(**{name: tuple(legs[:, i]) for i, name in enumerate(dh_chain.NAMES)})


@pytest.fixture
def kept(monkeypatch):
    """The figures calibration_figures saves, kept open (and unsaved) to be inspected."""
    figures = []
    monkeypatch.setattr(calibration_plots, "save_figure", lambda fig, path: figures.append(fig) or path)
    yield figures
    for fig in figures:
        calibration_plots.pyplot().close(fig)


def test_the_figures_draw_the_residuals_and_parameters_of_the_result(rng, kept):
    """What the figures receive and draw: the residuals against the reference's positions of the
    nominal and the identified ξ, the changes from the nominal against ξ, the truth's parameters
    read from its robot, the standard errors of the identifiable quantities, R_k and r_k marked."""
    xi = truth(rng)
    p = measured(xi, rng)
    result = cal.calibrate(ROBOT, THETA1, p, SIGMA)
    data = calibration_plots.calibration_plot(result, _robot_of(xi))
    assert np.array_equal(data.p, p) and np.array_equal(data.sigma, SIGMA)
    np.testing.assert_allclose(data.before, p - dh_chain.forward(NOMINAL, THETA1, POSES), rtol=0, atol=1e-12)
    np.testing.assert_allclose(data.after, p - dh_chain.forward(result.xi, THETA1, POSES), rtol=0, atol=1e-12)
    differences = [f"r_{k} - R_{k}" for k in (1, 2, 3)]
    assert data.names == (*acc.PARAMETERS, *differences)
    i, j = ([acc.PARAMETERS.index(f"{n}_{k}") for k in (1, 2, 3)] for n in ("r", "R"))
    np.testing.assert_allclose(data.change, np.concatenate([result.xi - NOMINAL, (result.xi[i] - result.xi[j])
                                                            - (NOMINAL[i] - NOMINAL[j])]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(data.truth, np.concatenate([xi - NOMINAL, (xi[i] - xi[j]) - (NOMINAL[i] - NOMINAL[j])]),
                               rtol=0, atol=1e-15)
    _, se = identified_errors(result, xi)
    shown = [data.names.index(name) for name in IDENTIFIABLE + differences]
    np.testing.assert_allclose(data.std_error[shown], se, rtol=1e-12)
    assert [name for name, g in zip(data.names, data.gauge) if g] == sorted(GAUGE, key=acc.PARAMETERS.index)
    assert [name for name, a in zip(data.names, data.angle) if a] == [n for n in acc.PARAMETERS
                                                                      if n[:3] in ("phi", "the")]
    assert data.held == ("R_1 + r_1", "R_2 + r_2", "R_3 + r_3")

    written = calibration_plots.calibration_figures(result, {name: name for name in calibration_plots.FIGURES},
                                                    truth=_robot_of(xi))
    assert written == list(calibration_plots.FIGURES) and len(kept) == 2
    residuals, parameters = kept
    assert all(max(_overhang(fig)) <= 0.01 for fig in kept)  # no text clipped at the edges
    main, twins = residuals.axes[:9], residuals.axes[9:]
    for a in range(3):
        for c in range(3):
            before, after = main[3 * a + c].lines[0], twins[3 * a + c].lines[0]
            assert np.array_equal(before.get_xdata(), p[:, c]) and np.array_equal(after.get_xdata(), p[:, c])
            np.testing.assert_allclose(before.get_ydata(), 1e3 * data.before[:, a], rtol=1e-15)  # mm
            np.testing.assert_allclose(after.get_ydata(), 1e6 * data.after[:, a], rtol=1e-15)  # µm
    lengths, angles, length_errors, angle_errors = parameters.axes[:4]
    is_length = ~data.angle
    np.testing.assert_allclose(lengths.containers[0].lines[0].get_ydata(), 1e3 * data.change[is_length])
    np.testing.assert_allclose(angles.containers[0].lines[0].get_ydata(), 1e3 * data.change[data.angle])  # mrad
    identifiable = is_length & ~data.gauge  # the gauge-dependent R_k, r_k estimate no truth: not drawn
    np.testing.assert_allclose(length_errors.containers[0].lines[0].get_ydata(),
                               1e6 * (data.change - data.truth)[identifiable])  # µm
    np.testing.assert_allclose(angle_errors.containers[0].lines[0].get_ydata(),
                               1e6 * (data.change - data.truth)[data.angle])  # µrad


def test_the_figures_of_a_subset_without_truth(rng, kept):
    result = cal.calibrate(ROBOT, THETA1, measured(truth(rng), rng), SIGMA, ["L3", "phi_2"])
    data = calibration_plots.calibration_plot(result)
    assert data.names == ("L3_1", "L3_2", "phi_2", "L3_3")  # leg-major; no r_k − R_k without R_k and r_k
    assert data.truth is None and not data.gauge.any()
    calibration_plots.calibration_figures(result, {name: name for name in calibration_plots.FIGURES})
    assert len(kept[1].axes) == 2  # lengths and angles, no error against a truth
    # A robot file's own length unit: drawn as it is, its long name in the titles only, nothing clipped.
    unit = "length unit of " + "/a/long/directory" * 8 + "/robot.toml"
    calibration_plots.calibration_figures(result, {name: name for name in calibration_plots.FIGURES}, unit)
    residuals = kept[2]
    np.testing.assert_allclose(residuals.axes[0].lines[0].get_ydata(), data.before[:, 0], rtol=1e-15)
    assert residuals.axes[6].get_xlabel() == "measured platform x (length unit)"
    assert all(max(_overhang(fig)) <= 0.01 for fig in kept[2:])
    with pytest.raises(rrrt.InputError, match="truth must be a Robot"):
        calibration_plots.calibration_plot(result, "truth")


def test_the_command_writes_the_figures(rng, tmp_path):
    path = tmp_path / "measurements.csv"
    path.write_text(cal.poses_csv(THETA1, measured(truth(rng), rng)))
    figures = tmp_path / "new" / "figures"
    code, out, err = run("calibrate", "--measurements", path, "--plot", figures, "--json")
    assert code == 0, err
    expected = [figures / name for name in calibration_plots.FIGURES]
    assert json.loads(out)["files"] == [str(p) for p in expected]
    for png in expected:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    code, _, err = run("calibrate", "--measurements", path, "--plot", figures)
    assert code == 2 and "exists" in err and "--force" in err
    code, _, err = run("calibrate", "--measurements", path, "--plot", figures, "--force", "--output",
                       figures / calibration_plots.FIGURES[1])
    assert code == 2 and "also the name of a --plot figure" in err, err
    code, _, err = run("calibrate", "--plan", 8, "--plot", figures)
    assert code == 2 and "--plot applies to --measurements" in err


def test_the_demo_section_identifies_the_robot_it_built(tmp_path):
    """`rrrt demo`'s calibration section (the documentation's figures): its measurements are the built
    robot's positions in the reference model with noise of the stated σ, its residuals the reference's,
    and the identifiable parameters within 4 standard errors of the built robot's."""
    from rrrt_runtime.present.report import build_report

    report = build_report(plot_dir=tmp_path, only=["calibration"])
    data = report.sections[0][1].data
    assert report.figures == [tmp_path / name for name in calibration_plots.FIGURES]
    theta1, p = np.array(data["theta1"]), np.array(data["p_measured"])
    built, identified = (np.array([data[key][name] for name in acc.PARAMETERS]) for key in ("truth", "identified"))
    noise = (p - dh_chain.forward(built, theta1, p)) / data["noise"]
    assert abs(np.std(noise) - 1) < 4 / math.sqrt(2 * noise.size) and abs(np.mean(noise)) < 4 / math.sqrt(noise.size)
    for xi, rms in ((NOMINAL, data["rms_before"]), (identified, data["rms_after"])):
        e = p - dh_chain.forward(xi, theta1, p)
        assert math.isclose(math.sqrt(np.mean(np.sum(e ** 2, axis=1))), rms, rel_tol=1e-6)
    singles = [name for name in acc.PARAMETERS if name not in GAUGE]
    z = [(data["identified"][n] - data["truth"][n]) / data["std_error"][n] for n in singles]
    np.testing.assert_allclose([data["standardised_errors"][n] for n in singles], z, rtol=1e-9)
    assert max(abs(v) for v in data["standardised_errors"].values()) < 4 and data["rank"] == 18
