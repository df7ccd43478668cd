"""Tests of the accuracy analysis (rrrt_runtime/accuracy.py, `rrrt accuracy`).

The reference for every sensitivity is the full nonlinear forward kinematics of perturbed robots:
either rrrt.forward_kinematics (parameters shared by the legs) or a per-leg Newton solve written
here on the generated leg constraint F and its ∂F/∂p, which never touches the derivative ∂F/∂ξ that
the library differentiates.
"""
import warnings

import numpy as np
import pytest
from rrrt_runtime._generated.kinematics import leg_fk_constraint
from test_cli import assert_user_error, run, run_json

import rrrt_runtime as rrrt
from rrrt_runtime.analysis import accuracy as acc
from rrrt_runtime.model.robot import PHI

ROBOT = rrrt.preset("thesis-dynamics")
POSES = ([0.2, 0.0, 1.0], [-0.15, 0.1, 0.8])
LEG = leg_fk_constraint()
H = 1e-7  # relative step of the central differences (absolute for angles, in rad)


def fk_per_leg(legs, offsets, theta1, p0):
    """Platform position of a robot with per-leg vectors [L1, L2, L3, R, r, phi] (3, 6) and encoder
    offsets (3,), by Newton on the three leg constraints."""
    p = np.array(p0, dtype=float)
    for _ in range(50):
        rows = [LEG(p, theta1[k] + offsets[k], legs[k], 1.0) for k in range(3)]
        F = np.array([float(r[0]) for r in rows])
        J = np.vstack([np.asarray(r[1]).ravel() for r in rows])
        p = p - np.linalg.solve(J, F)
        if np.abs(F).max() < 1e-15:
            break
    return p


def split(xi):
    xi = np.asarray(xi).reshape(3, len(acc.LEG_PARAMETERS))
    return xi[:, :6], xi[:, 6]


def fk_xi(xi, sens):
    return fk_per_leg(*split(xi), sens.theta1, sens.p)


@pytest.mark.parametrize("pose", POSES)
def test_sensitivity_matches_central_differences_of_per_leg_fk(pose):
    sens = acc.sensitivity(ROBOT, pose)
    xi0 = acc.nominal(ROBOT)
    assert np.allclose(split(xi0)[0][:, 5], PHI)
    fd = np.empty((3, xi0.size))
    for i in range(xi0.size):
        h = H * (abs(xi0[i]) if xi0[i] != 0 else 1.0)
        step = np.zeros_like(xi0)
        step[i] = h
        fd[:, i] = (fk_xi(xi0 + step, sens) - fk_xi(xi0 - step, sens)) / (2 * h)
    assert np.abs(sens.S - fd).max() < 1e-6 * np.abs(fd).max()


@pytest.mark.parametrize("name", ["L1", "L2", "R", "r"])
def test_shared_parameters_match_the_full_fk(name):
    """A parameter shared by the legs moves p by the sum of its per-leg sensitivities."""
    pose = POSES[0]
    sens = acc.sensitivity(ROBOT, pose)
    value = getattr(ROBOT.geometry, name)[0]  # the same on every leg
    h = H * value
    fk = [rrrt.forward_kinematics(ROBOT.with_geometry(**{name: value + s}), sens.theta1, guess=pose).p
          for s in (h, -h)]
    cols = [acc.PARAMETERS.index(f"{name}_{k + 1}") for k in range(3)]
    assert np.allclose(sens.S[:, cols].sum(axis=1), (fk[0] - fk[1]) / (2 * h), rtol=0, atol=1e-6)


def test_per_leg_L3_matches_the_full_fk():
    sens = acc.sensitivity(ROBOT, POSES[1])
    for k in range(3):
        L3 = np.array(ROBOT.geometry.L3)
        h = H * L3[k]
        fk = []
        for s in (h, -h):
            L3s = L3.copy()
            L3s[k] += s
            fk.append(rrrt.forward_kinematics(ROBOT.with_geometry(L3=tuple(L3s)), sens.theta1, guess=POSES[1]).p)
        assert np.allclose(sens.S[:, acc.PARAMETERS.index(f"L3_{k + 1}")], (fk[0] - fk[1]) / (2 * h), atol=1e-6)


def tolerances(scale):
    """Different tolerances on every parameter: lengths relative to the robot, angles in rad."""
    t = np.array([scale * (1 + 0.1 * i) for i in range(len(acc.PARAMETERS))])
    return acc.Tolerances(tuple(t), clearance=scale)


def test_worst_case_is_attained_at_the_corner_the_signs_pick():
    sens = acc.sensitivity(ROBOT, POSES[1])
    tol = tolerances(1e-7)
    analysis = acc.tolerance_analysis(sens, tol)
    t = np.array(tol.values)
    for a in range(3):
        corner = acc.nominal(ROBOT) + np.sign(sens.S[a]) * t
        reached = fk_xi(corner, sens)[a] - sens.p[a]
        assert reached == pytest.approx(analysis.worst_case[a], rel=1e-4)


def test_monte_carlo_agrees_with_the_covariance_and_stays_inside_the_bound():
    sens = acc.sensitivity(ROBOT, POSES[0])
    tol = tolerances(1e-6)
    analysis = acc.tolerance_analysis(sens, tol)
    mc = acc.monte_carlo(ROBOT, sens, tol, samples=2000, seed=1)
    # Standard error of a sample std: at most std / sqrt(2 (n - 1)) for sums of uniforms (kurtosis < 3).
    assert np.all(np.abs(mc.std - analysis.std) < 4 * analysis.std / np.sqrt(2 * (mc.samples - 1)))
    assert np.all(mc.max <= analysis.worst_case * (1 + 1e-3))
    # The full covariance too, not only its diagonal.
    cov = np.cov(mc.errors.T)
    scale = np.sqrt(np.outer(analysis.std, analysis.std))
    assert np.abs(cov - analysis.covariance).max() < 4 * scale.max() ** 2 * np.sqrt(2 / mc.samples)


def test_clearance_bound_is_the_worst_displacement_through_the_nonlinear_closure():
    """Leg k's closure with its joint centre displaced by δ is F_k(p − δ) = 0; the worst δ on the
    ball |δ| <= c, for axis a, is along row a of ∂p/∂δ_k, and moves p_a by c times its norm."""
    sens = acc.sensitivity(ROBOT, POSES[1])
    c = 1e-7
    legs, offsets = split(acc.nominal(ROBOT))
    total = np.zeros(3)
    for k in range(3):
        for a in range(3):
            row = sens.clearance[k, a]
            delta = c * row / np.linalg.norm(row)
            p = np.array(sens.p)
            for _ in range(20):
                rows = [LEG(p - (delta if j == k else 0), sens.theta1[j], legs[j], 1.0) for j in range(3)]
                F = np.array([float(r[0]) for r in rows])
                p = p - np.linalg.solve(np.vstack([np.asarray(r[1]).ravel() for r in rows]), F)
            assert p[a] - sens.p[a] == pytest.approx(c * np.linalg.norm(row), rel=1e-4)
            total[a] += acc.PASSIVE_JOINTS * c * np.linalg.norm(row)
    analysis = acc.tolerance_analysis(sens, acc.Tolerances((0.0,) * len(acc.PARAMETERS), clearance=c))
    assert np.allclose(analysis.clearance_worst_case, total, rtol=1e-12)


def test_map_matches_pointwise_analysis_and_blanks_unreachable_points():
    tol = tolerances(1e-5)
    amap = acc.accuracy_map(ROBOT, tol, 1.0, extent=0.9, grid=7)
    assert amap.reachable.any() and not amap.reachable.all()
    assert np.isnan(amap.worst_case[~amap.reachable]).all()
    j, i = np.argwhere(amap.reachable & ~amap.singular)[0]
    analysis = acc.tolerance_analysis(acc.sensitivity(ROBOT, [amap.x[i], amap.y[j], 1.0]), tol)
    assert amap.worst_case[j, i] == pytest.approx(np.linalg.norm(analysis.worst_case + analysis.clearance_worst_case))
    assert amap.second_order[j, i] == pytest.approx(
        np.linalg.norm(analysis.second_order + analysis.clearance_worst_case))
    assert np.isnan(amap.second_order[~amap.reachable]).all()


def test_direct_singularity_is_an_error_not_a_number():
    # Platform joints level with joint 2 on every leg: the three constraint gradients are horizontal.
    robot = ROBOT.with_geometry(L3=0.2)
    with pytest.raises(rrrt.RRRTError, match="direct singularity"):
        acc.sensitivity(robot, [0, 0, 0.4])


def test_tolerance_mapping_per_leg_overrides_every_leg():
    tol = acc.Tolerances.from_mapping({"L1_2": 3e-4, "L1": 1e-4, "clearance": 2e-5})
    values = dict(zip(acc.PARAMETERS, tol.values))
    assert (values["L1_1"], values["L1_2"], values["L1_3"], values["L2_1"]) == (1e-4, 3e-4, 1e-4, 0.0)
    assert tol.clearance == 2e-5


@pytest.mark.parametrize("table, fragment", [({"L1": -1e-4}, ">= 0"), ({"clearance": -1.0}, ">= 0"),
                                             ({"L4": 1e-4}, "unknown tolerance"), ({"L1": "x"}, "number")])
def test_bad_tolerances(table, fragment):
    with pytest.raises(rrrt.InputError, match=fragment):
        acc.Tolerances.from_mapping(table)


def test_cli_json_at_a_pose(tmp_path):
    file = tmp_path / "tol.toml"
    file.write_text("[tolerances]\nL1 = 1e-4\nphi = 1e-4\ntheta1_offset = 2e-4\nclearance = 1e-5\n")
    data, _ = run_json("accuracy", "--pose", 0.2, 0, 1, "--tolerances", file, "--tolerance", "L3_1=5e-4",
                       "--samples", 200)
    assert data["parameters"] == list(acc.PARAMETERS)
    S = np.array(data["sensitivity"])
    assert S.shape == (3, 21)
    t = np.array([data["tolerances"][n] for n in acc.PARAMETERS])
    assert t[acc.PARAMETERS.index("L3_1")] == 5e-4 and t[acc.PARAMETERS.index("L3_2")] == 0
    assert np.allclose(data["worst_case"], np.abs(S) @ t)
    assert data["monte_carlo"]["samples"] == 200 and len(data["clearance"]["worst_case"]) == 3


def test_cli_slice_and_figure(tmp_path):
    data, _ = run_json("accuracy", "--slice", 1.0, "--grid", 5, "--tolerance", "R=1e-4", "--plot", tmp_path)
    assert (tmp_path / "accuracy_slice.png").stat().st_size > 0
    assert np.array(data["slice"]["reachable"]).shape == (5, 5)


@pytest.mark.parametrize("argv, fragment", [
    (["--pose", 0, 0, 9], "cannot reach"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1=-1"], ">= 0"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1"], "NAME=VALUE"),
    (["--pose", 0, 0, 0.4, "--robot", "SINGULAR"], "direct singularity"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1=1e-4", "--seed", -1], "random seed must be an integer >= 0, got -1"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1=1e-4", "--samples", 10_000_000], "from 2 to 1,000,000"),
    (["--slice", 1, "--grid", 3000], "from 2 to 1,500"),
    (["--slice", 5, "--tolerance", "L1=1e-4"], "the slice is empty: no point of the 41 x 41 grid at z = 5"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1=0.5"], "L1_1 is 0.5, at least its nominal value 0.4"),
    (["--slice", 1, "--tolerance", "L1=1e-4", "--samples", 100], "--samples applies to the Monte Carlo of --pose"),
    (["--slice", 1, "--tolerance", "L1=1e-4", "--seed", 3], "--seed applies to the Monte Carlo of --pose"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1=1e-4", "--grid", 5], "--grid applies to the slice map"),
    (["--pose", 0.2, 0, 1, "--tolerance", "L1=1e-4", "--extent", 0.3], "--extent applies to the slice map"),
])
def test_cli_bad_input(argv, fragment, tmp_path):
    robot = tmp_path / "singular.toml"
    robot.write_text("[geometry]\nL1 = 0.4\nL2 = 0.1\nL3 = 0.2\nR = 0.4\nr = 0.1\n")
    code, out, err = run("accuracy", *[robot if a == "SINGULAR" else a for a in argv])
    assert_user_error(code, out, err, fragment)
    assert fragment in err


@pytest.mark.parametrize("name", ["L1_1", "L2_3", "L3_2", "R_1", "r_2"])
def test_a_tolerance_that_lets_a_length_reach_zero_is_refused(name):
    """Every robot of the analysis has its lengths in [nominal − t, nominal + t], and lengths are > 0."""
    value = acc.nominal(ROBOT)[acc.PARAMETERS.index(name)]
    below = acc.Tolerances.from_mapping({name: value * (1 - 1e-9)})
    assert acc.check_tolerances(ROBOT, below) is below
    for t in (value, 2 * value):
        with pytest.raises(rrrt.InputError, match=f"{name} is {t:g}, at least its nominal value {value:g}"):
            acc.monte_carlo(ROBOT, acc.sensitivity(ROBOT, POSES[0]), acc.Tolerances.from_mapping({name: t}), 10)


def test_angles_may_have_any_tolerance():
    tol = acc.Tolerances.from_mapping({"phi": 10.0, "theta1_offset": 10.0})
    assert acc.check_tolerances(ROBOT, tol) is tol


def test_lengths_are_labelled_in_the_robots_unit():
    """As `rrrt workspace` labels them (m: every preset is SI); --unit overrides."""
    for preset, pose in (("thesis-kinematics", (0.06, 0.06, 0.3)), ("thesis-dynamics", POSES[0])):
        unit = run_json("workspace", "--preset", preset, "--resolution", 8)[0]["unit"]
        assert unit == "m"
        argv = ("accuracy", "--preset", preset, "--pose", *pose, "--tolerance", "L1=1e-6", "--samples", 10)
        assert run_json(*argv)[0]["unit"] == unit
        code, out, _ = run(*argv)
        assert code == 0 and f"p = ({', '.join(f'{v:g}' for v in pose)}) {unit}," in out
    assert run_json(*argv, "--unit", "furlong")[0]["unit"] == "furlong"


def test_other_branches_hold_their_own_actuated_angles():
    """Elbow − on every leg: the sensitivity still matches the per-leg FK differences there."""
    pose, elbow = POSES[0], (-1, -1, -1)
    sens = acc.sensitivity(ROBOT, pose, elbow=elbow)
    assert np.allclose(sens.theta1, rrrt.inverse_kinematics(ROBOT, pose).actuated(elbow))
    xi0 = acc.nominal(ROBOT)
    i = acc.PARAMETERS.index("L2_2")
    step = np.zeros_like(xi0)
    step[i] = H * xi0[i]
    fd = (fk_xi(xi0 + step, sens) - fk_xi(xi0 - step, sens)) / (2 * step[i])
    assert np.allclose(sens.S[:, i], fd, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("pair", [("L1_1", "L1_1"), ("L1_1", "L2_2"), ("phi_3", "theta1_offset_1"), ("L3_2", "r_3")])
def test_curvature_matches_second_differences_of_per_leg_fk(pair):
    """∂²p/∂ξi∂ξj against the mixed central second difference of the independent per-leg FK."""
    sens = acc.sensitivity(ROBOT, [0.1, 0.05, 0.95])
    xi0 = acc.nominal(ROBOT)
    i, j = (acc.PARAMETERS.index(n) for n in pair)
    ei, ej = (np.eye(xi0.size)[n] * 1e-4 for n in (i, j))
    fd = (fk_xi(xi0 + ei + ej, sens) - fk_xi(xi0 + ei - ej, sens) - fk_xi(xi0 - ei + ej, sens)
          + fk_xi(xi0 - ei - ej, sens)) / (4e-8)
    assert np.allclose(sens.H[:, i, j], fd, atol=1e-5 * np.abs(fd).max() + 1e-9)
    assert np.allclose(sens.H[:, i, j], sens.H[:, j, i])


@pytest.mark.parametrize("t", [0.02, 0.05])
def test_curvature_dominates_the_linear_bound_and_the_second_order_bound_holds(t):
    """Issue 22: at (0.1, 0.05, 0.95) with L1 = ±t the linear z bound is exceeded by perturbed robots
    (their FK), the second-order bound is not; the Monte Carlo says so in a warning."""
    sens = acc.sensitivity(ROBOT, [0.1, 0.05, 0.95])
    tol = acc.Tolerances.from_mapping({"L1": t})
    analysis = acc.tolerance_analysis(sens, tol)
    corners = acc.nominal(ROBOT) + np.array([[a, 0, 0, 0, 0, 0, 0, b, 0, 0, 0, 0, 0, 0, c, 0, 0, 0, 0, 0, 0]
                                             for a in (-t, t) for b in (-t, t) for c in (-t, t)])
    worst = np.abs([fk_xi(xi, sens) - sens.p for xi in corners]).max(axis=0)
    assert worst[2] > analysis.worst_case[2] * 1.05
    assert np.all(worst <= analysis.second_order)
    with pytest.warns(rrrt.RRRTWarning, match="exceeds the linear worst case .* second-order bound is"):
        mc = acc.monte_carlo(ROBOT, sens, tol, samples=20_000, seed=3)
    assert np.all(mc.max <= analysis.second_order)


def test_cli_labels_the_linear_bounds_and_warns():
    code, out, err = run("accuracy", "--pose", 0.1, 0.05, 0.95, "--tolerance", "L1=0.05")
    assert code == 0 and "worst case (linear)" in out and "2nd-order bound" in out
    assert "warning: the Monte Carlo's largest z error" in err
    data, _ = run_json("accuracy", "--pose", 0.2, 0, 1, "--tolerance", "L1=1e-6", "--samples", 50)
    assert np.all(np.array(data["second_order"]) >= np.array(data["worst_case"]))


def test_monte_carlo_warns_when_its_std_leaves_the_linear_one():
    """At L1 = ±0.2 (half of L1) the curvature widens the distribution beyond the linear std by far
    more than a sample std's error; at ±1e-6 it does not, and nothing is said."""
    sens = acc.sensitivity(ROBOT, [0.1, 0.05, 0.95])
    with pytest.warns(rrrt.RRRTWarning, match="std .* differs from the linear std"):
        acc.monte_carlo(ROBOT, sens, acc.Tolerances.from_mapping({"L1": 0.2}), samples=5000, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        acc.monte_carlo(ROBOT, sens, acc.Tolerances.from_mapping({"L1": 1e-6}), samples=5000, seed=2)


def test_monte_carlo_std_carries_its_standard_error():
    """The spread of the sample std over independent seeds matches its stated standard error."""
    sens = acc.sensitivity(ROBOT, POSES[0])
    tol = tolerances(1e-6)
    runs = [acc.monte_carlo(ROBOT, sens, tol, samples=400, seed=s) for s in range(40)]
    spread = np.std([r.std for r in runs], axis=0, ddof=1)
    stated = np.mean([r.std_error for r in runs], axis=0)
    # the std of 40 values is known to about 1/√(2·39) ≈ 11 %: within 40 % of each other
    assert np.all(np.abs(spread / stated - 1) < 0.4), (spread, stated)
