"""rrrt_runtime.model.kinematics: IK closes the chain, FK and IK invert each other, the thesis's examples
(spec section 5) with its errata, the Jacobian, and the errors bad input must raise.

References are independent of the runtime: the plain-NumPy D-H product and closed form of
tests/conftest.py (`np_model`), central differences, and the thesis's printed numbers.
"""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rrrt_runtime import ConvergenceError, Geometry, InputError, UnreachableError, load_robot
from rrrt_runtime.model.kinematics import (
    FK_TOL,
    default_guess,
    forward_kinematics,
    forward_kinematics_all,
    forward_kinematics_trajectory,
    inverse_kinematics,
    inverse_kinematics_batch,
    jacobian,
)

ROOT = Path(__file__).resolve().parents[1]
THESIS_FILE = ROOT / "rrrt_runtime" / "presets" / "thesis-examples.toml"
EPS = np.finfo(float).eps
ORIENTATION = np.diag([-1.0, -1.0, 1.0])
#: Chain closure: the IK's round-off is ~1e-15 relative, amplified at most ~20x by the margins of
#: the sampled poses (|sin theta2|, cos theta3 >= 0.05); 1e-9 (the brief's figure) is far from both.
CLOSE = 1e-9
BRANCHES = [(e, w) for w in (1, -1) for e in (1, -1)]  # the order inverse_kinematics lists them in


# --- the thesis's printed numbers (spec section 5) ----------------------------------------------------

#: Spec section 5, restated: {p: theta_k1 (deg) of legs 1..3, two printed values each}.
SPEC_IK = {
    (60.0, 60.0, 300.0): [[-12.21, 169.59], [20.60, 151.03], [33.54, 177.03]],
    (0.0, 0.0, 495.0): [[90.0, 90.0], [90.0, 90.0], [90.0, 90.0]],
    (-60.0, 80.0, 350.0): [[47.98, 151.48], [15.92, 134.41], [47.44, 145.37]],
}
#: The spec's known errata: (p, leg) -> indices (1-based) of the wrong printed values.
SPEC_ERRATA = {((60.0, 60.0, 300.0), 1): (1, 2), ((-60.0, 80.0, 350.0), 2): (2,)}
#: Spec section 5 / thesis Tables 2-4, 2-5: FK inputs (deg) -> printed platform position (mm).
SPEC_FK = [((90.0, 90.0, 90.0), (0.0, 0.0, 495.0)), ((169.58, 20.5, 117.02), (88.7357, -83.5172, -29.3396))]


@pytest.fixture(scope="module")
def thesis():
    """The thesis's printed numbers: from rrrt_runtime/presets/thesis-examples.toml when it exists
    (the report's data file), else the spec's restatement above."""
    if not THESIS_FILE.exists():
        return {"decimals": 2, "ik": {k: v for k, v in SPEC_IK.items()}, "errata": dict(SPEC_ERRATA),
                "fk": [{"theta1_deg": t, "p": p, "start": None} for t, p in SPEC_FK]}
    data = tomllib.loads(THESIS_FILE.read_text(encoding="utf-8"))
    errata = {}
    for ex in data["ik"]["examples"]:
        for e in ex.get("errata", []):
            errata[(tuple(ex["p"]), e["leg"])] = tuple(e["values"])
    return {"decimals": data["ik"]["decimals"],
            "ik": {tuple(ex["p"]): ex["theta1_deg"] for ex in data["ik"]["examples"]},
            "errata": errata,
            "fk": [{"theta1_deg": tuple(ex["theta1_deg"]), "p": tuple(ex["p"]), "start": ex.get("start")}
                   for ex in data["fk"]["examples"]]}


@pytest.mark.skipif(not THESIS_FILE.exists(), reason="no thesis-examples.toml yet")
def test_thesis_examples_file_matches_the_spec(thesis, thesis_kinematics):
    """The data file holds the spec's (i.e. the thesis's) numbers, errata and robot."""
    assert thesis["ik"] == {p: v for p, v in SPEC_IK.items()}
    assert thesis["errata"] == SPEC_ERRATA
    assert [(f["theta1_deg"], f["p"]) for f in thesis["fk"]] == SPEC_FK
    robot = tomllib.loads(THESIS_FILE.read_text(encoding="utf-8"))["robot"]
    g = thesis_kinematics.geometry
    assert (robot["L1"], robot["L2"], robot["L3"], robot["R"], robot["r"]) == (g.L1[0], g.L2[0], g.L3[0], g.R[0], g.r[0])
    assert robot["preset"] == "thesis-kinematics" and not g.per_leg


def test_thesis_ik_examples_and_errata(thesis, thesis_kinematics, np_model):
    """Every printed theta_k1 the model reproduces, to the printed rounding; the errata differ by
    more than 1 deg. The model's values are computed here from the spec's closed form (NumPy) and
    must equal the runtime's."""
    g = thesis_kinematics.geometry
    half_unit = 0.5 * 10.0 ** -thesis["decimals"]  # a correctly rounded value is within this
    lines = []
    for p, printed in thesis["ik"].items():
        if p == (0.0, 0.0, 495.0):
            continue  # the singular pose, below
        sol = inverse_kinematics(thesis_kinematics, p)
        for k in range(3):
            leg = np_model.leg_vector(g, k)
            # the thesis prints elbow + (theta2 >= 0) first, then elbow -
            model = [float(np_model.leg_ik(np.array(p), leg, elbow)[0][0]) for elbow in (1, -1)]
            runtime = [b.q[0] for b in sol.legs[k].branches]
            np.testing.assert_allclose(runtime, model, rtol=0, atol=1e-12)
            wrong = thesis["errata"].get((p, k + 1), ())
            for i, (t, m) in enumerate(zip(printed[k], np.degrees(model))):
                lines.append(f"p = {p!s:22} leg {k + 1} value {i + 1}: thesis {t:8.2f}  model {m:10.5f}  "
                             f"diff {m - t:+9.5f}{'  (erratum)' if i + 1 in wrong else ''}")
                if i + 1 in wrong:
                    assert abs(m - t) > 1.0, f"erratum at {p}, leg {k + 1}, value {i + 1} is reproduced"
                else:
                    assert abs(m - t) <= half_unit + 1e-9, f"{p}, leg {k + 1}, value {i + 1}: {m} vs {t}"
    print("\n" + "\n".join(lines))
    assert sum("erratum" in line for line in lines) == 3  # leg 1 twice, leg 2 once


def test_thesis_singular_pose(thesis, thesis_kinematics):
    """(0, 0, 495): every leg fully stretched (L1 + L2 + L3 = 495), both branches at 90 deg."""
    p = (0.0, 0.0, 495.0)
    assert thesis["ik"][p] == [[90.0, 90.0]] * 3
    sol = inverse_kinematics(thesis_kinematics, p)
    assert sol.singular and all(leg.singular for leg in sol.legs)
    # At a branch point theta is a square root of the data: round-off eps in cos theta2 moves it by
    # sqrt(2 eps) ~ 2e-8 rad, so 1e-7 rad; here the arithmetic happens to be exact.
    for leg in sol.legs:
        assert [(b.elbow, b.wrist) for b in leg.branches] == [(1, 1), (-1, 1)]
        np.testing.assert_allclose([b.q[0] for b in leg.branches], [math.pi / 2] * 2, rtol=0, atol=1e-7)
    batch = inverse_kinematics_batch(thesis_kinematics, [p, (60.0, 60.0, 300.0)])
    assert batch.singular.tolist() == [[True] * 3, [False] * 3]
    assert not inverse_kinematics(thesis_kinematics, (60.0, 60.0, 300.0)).singular


def test_thesis_fk_stretched(thesis, thesis_kinematics):
    """(90, 90, 90) deg -> (0, 0, 495), from the thesis's start and from the default guess.

    This pose is also a direct singularity (dF/dp has rank 1: every leg's gradient is along z), so
    F grows only quadratically with the horizontal error u: with c = (L2 + L3)/L3,
    F_k = (e_k.u)^2 + c (n_k.u)^2 + 2(L2 + L3) dz + ..., and for three legs 120 deg apart
    max_k |F_k| >= 0.375 (c - 1) |u|^2. The residual test |F_k| <= FK_TOL s^2 therefore only bounds
    |u| <= s sqrt(FK_TOL / (0.375 (c - 1))) ~ 1.3e-7 s (sqrt(eps)-like), while z is linear:
    |dz| <= FK_TOL s^2 (1 + c / (0.375 (c - 1))) / (2 (L2 + L3)).
    """
    example = thesis["fk"][0]
    assert example["theta1_deg"] == (90.0, 90.0, 90.0) and example["p"] == (0.0, 0.0, 495.0)
    g = thesis_kinematics.geometry
    s, c = g.scale, (g.L2[0] + g.L3[0]) / g.L3[0]
    u_max = 1.1 * s * math.sqrt(FK_TOL / (0.375 * (c - 1)))  # 10 % for the neglected quartic terms
    dz_max = 1.1 * FK_TOL * s**2 * (1 + c / (0.375 * (c - 1))) / (2 * (g.L2[0] + g.L3[0])) + 4 * EPS * 495
    for guess in (example["start"] or (2.0, 2.0, 495.0), None):
        fk = forward_kinematics(thesis_kinematics, np.radians(example["theta1_deg"]), guess=guess)
        assert fk.residual <= FK_TOL
        assert np.hypot(fk.p[0], fk.p[1]) <= u_max, (fk.p, u_max)
        assert abs(fk.p[2] - 495.0) <= dz_max, (fk.p, dz_max)


def test_thesis_fk_second_example(thesis, thesis_kinematics, np_model):
    """(169.58, 20.5, 117.02) deg: one assembly mode lies close to the thesis's printed point."""
    example = thesis["fk"][1]
    theta1 = np.radians(example["theta1_deg"])
    found = forward_kinematics_all(thesis_kinematics, theta1)
    distances = [float(np.linalg.norm(f.p - example["p"])) for f in found]
    best = found[int(np.argmin(distances))]
    print(f"\nthesis FK point {example['p']} mm; nearest solution {best.p.round(4).tolist()} mm "
          f"at {min(distances):.4f} mm ({len(found)} assembly modes found)")
    assert min(distances) <= 0.5
    # the solution is exact for the rounded inputs: it lies below the base, where the IK refuses
    # (outside W+), so its mirror p3 -> -p3 is solved instead, whose branches have θ1 -> -θ1
    assert best.p[2] < 0
    with pytest.raises(UnreachableError, match="below the base"):
        inverse_kinematics(thesis_kinematics, best.p)
    sol = inverse_kinematics(thesis_kinematics, best.p * [1, 1, -1])
    for k, leg in enumerate(sol.legs):
        assert min(abs(np_model.angle_diff(-b.q[0], theta1[k])) for b in leg.branches) <= \
            theta1_bound(thesis_kinematics, best.p, theta1, np_model)[k]


# --- IK closes the chain --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cases(thesis_kinematics, random_data):
    """(robot, poses): the thesis robot and 8 random geometries, 150 reachable poses each (1350)."""
    rng = np.random.default_rng(3)
    robots = [thesis_kinematics] + [random_data.robot(rng, unequal_L3=i % 2 == 0) for i in range(8)]
    return [(robot, random_data.poses(robot, 150, rng)) for robot in robots]


def test_ik_closes_every_chain(cases, np_model):
    total, wrist_minus = 0, 0
    for robot, P in cases:
        g = robot.geometry
        for elbow, wrist in BRANCHES:
            batch = inverse_kinematics_batch(robot, P, (elbow,) * 3, (wrist,) * 3)
            if wrist == 1:
                assert batch.reachable.all()  # the poses were drawn reachable on elbow +, wrist +
            else:
                wrist_minus += int(batch.reachable.sum())
            q = batch.q
            assert np.isnan(q[~batch.reachable]).all()
            for k in range(3):
                ok = batch.reachable[:, k]
                qk = q[ok, k]
                assert np.all((qk > -np.pi) & (qk <= np.pi)), "angles must lie in (-pi, pi]"
                T = np_model.leg_platform_pose(qk, np_model.leg_vector(g, k))
                pos_err = np.abs(T[:, :3, 3] - P[ok]).max(initial=0) / g.scale
                rot_err = np.abs(T[:, :3, :3] - ORIENTATION).max(initial=0)
                assert pos_err <= CLOSE and rot_err <= CLOSE, (robot.geometry, elbow, wrist, k, pos_err, rot_err)
                # the branch is the one asked for: sign of theta2 and of cos theta3
                s2 = np.sin(qk[:, 1])
                assert np.all(np.sign(s2[np.abs(s2) > 1e-9]) == elbow)
                c3 = np.cos(qk[:, 2])
                assert np.all(np.sign(c3[np.abs(c3) > 1e-9]) == wrist)
                # theta4 = -theta3, theta5 = -pi - theta1 - theta2 (mod 2 pi)
                np.testing.assert_allclose(np_model.angle_diff(qk[:, 3], -qk[:, 2]), 0, atol=1e-12)
                np.testing.assert_allclose(np_model.angle_diff(qk[:, 4], -np.pi - qk[:, 0] - qk[:, 1]), 0,
                                           atol=1e-12)
                # and the runtime's closed form is the spec's, written in NumPy
                ref = np_model.leg_ik(P[ok], np_model.leg_vector(g, k), elbow, wrist)[0]
                np.testing.assert_allclose(np_model.angle_diff(qk, ref), 0, atol=1e-11)
            total += len(P)
    assert total // len(BRANCHES) >= 1000
    assert wrist_minus >= 500, "too few wrist - branches to test"


def test_batch_branches_per_leg(cases):
    """A mixed branch (elbow, wrist per leg) picks each leg's own branch, not a neighbour's."""
    robot, P = cases[1]
    uniform = {(e, w): inverse_kinematics_batch(robot, P, (e,) * 3, (w,) * 3).q for e, w in BRANCHES}
    elbow, wrist = (1, -1, 1), (1, 1, -1)
    mixed = inverse_kinematics_batch(robot, P, elbow, wrist)
    for k in range(3):
        np.testing.assert_array_equal(mixed.q[:, k], uniform[(elbow[k], wrist[k])][:, k])


def test_single_ik_lists_every_branch(cases, np_model):
    """inverse_kinematics(..., negative_cos3=True) on a subset: the same branches as the batch, in
    its documented order, each closing the chain; only the reachable ones are listed."""
    listed_minus = 0
    for robot, P in cases:
        g = robot.geometry
        batches = {(e, w): inverse_kinematics_batch(robot, P[:10], (e,) * 3, (w,) * 3) for e, w in BRANCHES}
        for i, p in enumerate(P[:10]):
            sol = inverse_kinematics(robot, p, negative_cos3=True)
            default = inverse_kinematics(robot, p)
            for k, leg in enumerate(sol.legs):
                expected = [(e, w) for e, w in BRANCHES if batches[(e, w)].reachable[i, k]]
                assert [(b.elbow, b.wrist) for b in leg.branches] == expected
                assert [(b.elbow, b.wrist) for b in default.legs[k].branches] == [(1, 1), (-1, 1)]
                for b in leg.branches:
                    np.testing.assert_allclose(b.q, batches[(b.elbow, b.wrist)].q[i, k], rtol=0, atol=1e-15)
                    T = np_model.leg_platform_pose(b.q, np_model.leg_vector(g, k))
                    assert np.abs(T[:3, 3] - p).max() <= CLOSE * g.scale
                    assert np.abs(T[:3, :3] - ORIENTATION).max() <= CLOSE
                    listed_minus += b.wrist < 0
            # actuated() picks theta1 of the branch asked for on each leg
            expected = [batches[(1, 1)].q[i, 0, 0], batches[(-1, 1)].q[i, 1, 0], batches[(1, 1)].q[i, 2, 0]]
            np.testing.assert_array_equal(sol.actuated((1, -1, 1)), expected)
    assert listed_minus >= 20


# --- FK and IK invert each other ---------------------------------------------------------------

def fk_bound(robot, p, theta1, np_model, wrist=(1, 1, 1)):
    """How far an FK answer may be from p: |dp| <= |F| / sigma_min(dF/dp) (x2 for linearisation),
    with |F|_2 <= sqrt(3) FK_TOL s^2 accepted by the solver, plus theta1's own round-off."""
    g = robot.geometry
    dF_dp, dF_dt = np_model.robot_fk_jacobians(np.atleast_2d(p), np.atleast_2d(theta1), g, wrist)
    sigma_min = np.linalg.svd(dF_dp, compute_uv=False)[:, -1]
    F = math.sqrt(3) * FK_TOL * g.scale**2 + 8 * EPS * np.pi * np.abs(dF_dt).max(axis=1)
    return 2 * F / sigma_min + 8 * EPS * g.scale


def theta1_bound(robot, p, theta1, np_model):
    """How far theta1 of an exact IK at an FK answer p may be from the FK's input theta1, per leg:
    F_k(p, theta1_k) <= FK_TOL s^2 while F_k(p, IK) = 0, so |dtheta1_k| <= FK_TOL s^2 / |dF_k/dtheta1|
    (x2 for linearisation), plus the IK's own round-off."""
    _, dF_dt = np_model.robot_fk_jacobians(np.atleast_2d(p), np.atleast_2d(theta1), robot.geometry)
    return 2 * FK_TOL * robot.geometry.scale**2 / np.abs(dF_dt[0]) + 1e-13


def test_fk_ik_round_trip(cases, np_model):
    rng = np.random.default_rng(5)
    for robot, P in cases:
        s = robot.geometry.scale
        for p in P[:5]:
            # a random elbow combination whose assembly mode is away from direct singularities
            # (the sampled poses are checked for elbow + only)
            for _ in range(20):
                elbow = tuple(rng.choice([-1, 1], 3))
                theta1 = inverse_kinematics(robot, p).actuated(elbow)
                sv = np.linalg.svd(np_model.robot_fk_jacobians(p[None], theta1[None], robot.geometry)[0][0],
                                   compute_uv=False)
                if sv[-1] >= 0.02 * sv[0]:
                    break
            # a guess ~0.1 % of the robot's size away, inside the domain |y_k| < L3 where F is defined
            # (forward_kinematics cannot start outside it)
            while True:
                guess = p + 1e-3 * s * rng.standard_normal(3) / math.sqrt(3)
                y = [np_model.leg_coordinates(guess, np_model.leg_vector(robot.geometry, k))[1] for k in range(3)]
                if all(abs(y[k]) < robot.geometry.L3[k] for k in range(3)):
                    break
            fk = forward_kinematics(robot, theta1, guess=guess)
            assert fk.residual <= FK_TOL
            bound = fk_bound(robot, p, theta1, np_model)[0]
            assert np.linalg.norm(fk.p - p) <= bound, (robot.geometry, p, fk, bound)
            # IK of the FK answer gives theta1 back, within what |dp| allows (|J| |dp|)
            J = jacobian(robot, fk.p, elbow).J
            back = inverse_kinematics(robot, fk.p).actuated(elbow)
            assert np.abs(np_model.angle_diff(back, theta1)).max() <= np.abs(J).sum(axis=1).max() * bound + 1e-13


def test_fk_all_contains_the_pose(cases, np_model):
    for robot, P in cases[:5]:
        for p in P[:4]:
            theta1 = inverse_kinematics(robot, p).actuated()
            found = forward_kinematics_all(robot, theta1)
            assert found, "no assembly mode found"
            nearest = min(np.linalg.norm(f.p - p) for f in found)
            assert nearest <= fk_bound(robot, p, theta1, np_model)[0], (robot.geometry, p)
            # every mode found is genuine: some branch of its IK gives the same theta1
            for f in found:
                sol = inverse_kinematics(robot, f.p, below_base=True)  # modes below the base too
                bound = theta1_bound(robot, f.p, theta1, np_model)
                for k in range(3):
                    assert min(abs(np_model.angle_diff(b.q[0], theta1[k])) for b in sol.legs[k].branches) <= bound[k]
            # highest platform first, distinct
            z = [f.p[2] for f in found]
            assert z == sorted(z, reverse=True)


def test_fk_trajectory_tracks_a_smooth_path(cases, np_model):
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 2 * np.pi, 1500)
    for robot, P in cases[:3]:
        s = robot.geometry.scale
        for centre in P:  # a small Lissajous figure around a sampled pose, kept if it stays regular
            path = centre + 0.03 * s * np.column_stack([np.sin(t), np.sin(2 * t + 0.3), 0.5 * np.cos(3 * t)])
            batch = inverse_kinematics_batch(robot, path)
            if not batch.ok.all() or batch.singular.any():
                continue
            theta1 = batch.q[..., 0]
            sv = np.linalg.svd(np_model.robot_fk_jacobians(path, theta1, robot.geometry)[0], compute_uv=False)
            if (sv[:, -1] >= 0.02 * sv[:, 0]).all():  # away from direct singularities all along
                break
        else:
            pytest.fail("no regular path found")
        bound = fk_bound(robot, path, theta1, np_model)
        warm = path[0] + 1e-4 * s * rng.standard_normal(3)
        got = forward_kinematics_trajectory(robot, theta1, warm)
        err = np.linalg.norm(got - path, axis=1)
        assert (err <= bound).all(), (robot.geometry, err.max(), bound[np.argmax(err - bound)])


# --- Jacobian ----------------------------------------------------------------------------------------

def test_jacobian_matches_finite_differences_of_the_ik(cases):
    """theta1_dot = J p_dot: J against central differences of the batch IK's theta1 (rel 1e-6).

    h = 1e-6 s: truncation h^2 |theta1'''| / 6 ~ 1e-13 of |J| at these margins, round-off
    eps pi / h ~ 1e-9 of |J|."""
    rng = np.random.default_rng(7)
    checked = 0
    for robot, P in cases:
        h = 1e-6 * robot.geometry.scale
        for p in P[:6]:
            elbow, wrist = tuple(rng.choice([-1, 1], 3)), tuple(rng.choice([-1, 1], 3))
            steps = np.concatenate([p + h * np.eye(3), p - h * np.eye(3)])
            batch = inverse_kinematics_batch(robot, np.vstack([p, steps]), elbow, wrist)
            if not batch.ok.all() or (np.abs(np.sin(batch.q[0, :, 1])) < 0.05).any():
                elbow, wrist = elbow, (1, 1, 1)  # that wrist - branch is unreachable or near-singular here
                batch = inverse_kinematics_batch(robot, np.vstack([p, steps]), elbow, wrist)
            th = batch.q[1:, :, 0]
            fd = (th[:3] - th[3:]).T / (2 * h)  # fd[k, i] = d theta1_k / d p_i
            report = jacobian(robot, p, elbow, wrist)
            assert not report.singular
            assert np.abs(report.J - fd).max() <= 1e-6 * np.abs(report.J).max(), (robot.geometry, p, elbow, wrist)
            checked += 1
    assert checked == 6 * len(cases)


def test_jacobian_flags_the_singular_pose(thesis_kinematics):
    report = jacobian(thesis_kinematics, (0.0, 0.0, 495.0))
    assert report.singular and not np.isfinite(report.cond)
    # at (0, 0, 495) every dF_k/dtheta1 vanishes and dF/dp has rank 1
    assert abs(report.det_inverse) <= 1e-9 * thesis_kinematics.geometry.scale ** 6
    assert abs(report.det_direct) <= 1e-9 * thesis_kinematics.geometry.scale ** 3
    regular = jacobian(thesis_kinematics, (60.0, 60.0, 300.0))
    assert not regular.singular and np.isfinite(regular.J).all() and regular.cond < 100


# --- bad input ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("p", [(math.nan, 0.0, 300.0), (0.0, math.inf, 300.0), (0.0, 0.0, -math.inf),
                               (1.0, 2.0), ((1.0, 2.0, 3.0),)])
def test_non_finite_or_malformed_poses(thesis_kinematics, p):
    with pytest.raises(InputError, match="three finite numbers"):
        inverse_kinematics(thesis_kinematics, p)
    with pytest.raises(InputError, match="three finite numbers"):
        jacobian(thesis_kinematics, p)
    with pytest.raises(InputError, match="three finite numbers"):
        forward_kinematics(thesis_kinematics, np.radians([90, 90, 90]), guess=p)


def test_non_finite_angles(thesis_kinematics):
    with pytest.raises(InputError, match="actuated angles"):
        forward_kinematics(thesis_kinematics, [0.1, math.nan, 0.2])
    with pytest.raises(InputError, match="actuated angles"):
        forward_kinematics_all(thesis_kinematics, [0.1, 0.2])
    with pytest.raises(InputError, match="actuated-angle samples"):
        forward_kinematics_trajectory(thesis_kinematics, [[0.1, 0.2, math.inf]], (0.0, 0.0, 400.0))


def test_unreachable_pose_names_the_leg(thesis_kinematics):
    g = thesis_kinematics.geometry
    # sideways: along leg 2's y axis n_2 = (-sin 120, cos 120), |y_2| = 1.05 L3 while legs 1, 3 have
    # |y| = 0.525 L3 and reach the pose
    n2 = np.array([-math.sin(2 * math.pi / 3), math.cos(2 * math.pi / 3)])
    p = (*(1.05 * g.L3[1] * n2), 300.0)
    with pytest.raises(UnreachableError, match=r"leg 2 cannot reach") as info:
        inverse_kinematics(thesis_kinematics, p)
    assert "leg 1" not in str(info.value) and "leg 3" not in str(info.value)
    assert "exceeds L3" in str(info.value)
    with pytest.raises(UnreachableError, match=r"leg 1 cannot reach .* too far from"):
        inverse_kinematics(thesis_kinematics, (0.0, 0.0, 496.0))  # beyond the stretched 495
    with pytest.raises(UnreachableError, match=r"leg 1 cannot reach .* too close to"):
        inverse_kinematics(thesis_kinematics, (0.0, 0.0, 100.0))  # nearer than L2 + L3 - L1 = 125: folded
    with pytest.raises(UnreachableError):
        jacobian(thesis_kinematics, (0.0, 0.0, 496.0))
    # and a pose an epsilon inside is reachable
    assert inverse_kinematics(thesis_kinematics, (0.0, 0.0, 495.0 - 1e-9))


@pytest.mark.parametrize("changes, message", [
    ({"L1": -185.0}, "L1 must be a finite length > 0"),
    ({"L2": 0.0}, "L2 must be a finite length > 0"),
    ({"R": math.nan}, "R must be a finite length > 0"),
    ({"r": -1e-9}, "r must be a finite length > 0"),
    ({"r": math.inf}, "r must be a finite length > 0"),
    ({"L3": (125.0, -125.0, 125.0)}, "L3 of leg 2 must be a finite length > 0"),
    ({"L3": (125.0, 125.0)}, "list of 3"),
    ({"L1": True}, "L1 must be a finite length > 0"),
])
def test_geometry_rejects_bad_lengths(changes, message):
    values = dict(L1=185.0, L2=185.0, L3=(125.0,) * 3, R=87.0, r=87.0)
    Geometry(**values)  # the baseline is valid
    with pytest.raises(InputError, match=message):
        Geometry(**{**values, **changes})


def test_geometry_accepts_numpy_scalars():
    g = Geometry(np.float32(185.0), np.int64(185), (125.0,) * 3, 87.0, 87.0)
    assert g.L1 == (185.0,) * 3 and g.L2 == (185.0,) * 3


def test_geometry_scalar_L3_means_the_same_on_every_leg():
    assert Geometry(185.0, 185.0, 125.0, 87.0, 87.0).L3 == (125.0, 125.0, 125.0)
    with pytest.raises(InputError, match="list of 3"):
        Geometry(185.0, 185.0, (125.0, 125.0), 87.0, 87.0)


VALID_TOML = """\
[geometry]
L1 = 185.0
L2 = 185.0
L3 = [120.0, 125.0, 130.0]
R = 87.0
r = 87.0
"""


def test_load_robot_reads_a_valid_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(VALID_TOML)
    robot = load_robot(path)
    assert robot.name == "mine" and robot.inertial is None
    assert robot.geometry == Geometry(185.0, 185.0, (120.0, 125.0, 130.0), 87.0, 87.0)
    path.write_text(VALID_TOML.replace("[120.0, 125.0, 130.0]", "125"))
    assert load_robot(path).geometry.L3 == (125.0,) * 3


@pytest.mark.parametrize("text, message", [
    ("[masses]\nlink1 = 1.0\nlink2 = 1.0\nlink3 = 1.0\nplatform = 1.0\n", r"missing section \[geometry\]"),
    (VALID_TOML.replace("r = 87.0\n", ""), r"\[geometry\] is missing r"),
    (VALID_TOML + "L4 = 1.0\n", r"unknown key 'L4' in \[geometry\]"),
    (VALID_TOML + "[geometri]\nL1 = 1.0\n", r"unknown section \[geometri\]"),
    ("geometry = 5\n", r"'geometry' must be a \[section\] table"),
    (VALID_TOML.replace("L1 = 185.0", 'L1 = "185"'), r"\[geometry\] L1 must be a number"),
    (VALID_TOML.replace("L1 = 185.0", "L1 = true"), r"\[geometry\] L1 must be a number"),
    (VALID_TOML.replace("[120.0, 125.0, 130.0]", '[120.0, "x", 130.0]'), r"L3\[1\] must be a number"),
    (VALID_TOML.replace("[120.0, 125.0, 130.0]", "[120.0, 125.0]"), r"L3 must be a list of 3 numbers"),
    (VALID_TOML.replace("L1 = 185.0", "L1 = 0.0"), r"L1 must be a finite length > 0"),
    (VALID_TOML.replace("L1 = 185.0", "L1 = -185.0"), r"L1 must be a finite length > 0"),
    (VALID_TOML.replace("L1 = 185.0", "L1 = nan"), r"L1 must be finite"),
    (VALID_TOML.replace("[120.0, 125.0, 130.0]", "[120.0, -125.0, 130.0]"), r"L3 of leg 2 must be a finite length > 0"),
    (VALID_TOML + "[environment]\ngravity = [0.0, -9.81]\n", r"gravity must be a list of 3"),
    ("[geometry\nL1 = 1\n", r"not valid TOML"),
])
def test_load_robot_rejects_malformed_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as info:
        load_robot(path)
    assert str(info.value).startswith(str(path)), "the message must name the file"


def test_load_robot_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read robot file"):
        load_robot(tmp_path / "nowhere.toml")


def test_fk_that_does_not_converge(thesis_kinematics):
    # (90, -90, 90) deg: leg 2's crank points down while legs 1, 3 point up; no platform position
    # fits (forward_kinematics_all finds none either)
    theta1 = np.radians([90.0, -90.0, 90.0])
    with pytest.raises(ConvergenceError, match="did not converge"):
        forward_kinematics(thesis_kinematics, theta1)
    assert forward_kinematics_all(thesis_kinematics, theta1) == []
    # and a solvable case stopped too early
    with pytest.raises(ConvergenceError, match="did not converge"):
        forward_kinematics(thesis_kinematics, np.radians([90.0, 90.0, 90.0]), guess=(50.0, -40.0, 300.0),
                           max_iter=1)


def test_batch_marks_bad_poses_without_failing(thesis_kinematics):
    P = np.array([[60.0, 60.0, 300.0], [0.0, 0.0, 900.0], [math.nan, 0.0, 300.0], [-60.0, 80.0, 350.0],
                  [0.0, math.inf, 300.0], [0.0, 0.0, 100.0]])
    batch = inverse_kinematics_batch(thesis_kinematics, P)
    assert batch.ok.tolist() == [True, False, False, True, False, False]
    assert batch.reachable[2].tolist() == [False] * 3 and not batch.singular[1:3].any()
    assert np.isnan(batch.q[~batch.ok]).all() and np.isfinite(batch.q[batch.ok]).all()
    for i in (0, 3):
        np.testing.assert_allclose(batch.q[i], [b.branches[0].q for b in inverse_kinematics(thesis_kinematics, P[i]).legs],
                                   rtol=0, atol=1e-15)
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        inverse_kinematics_batch(thesis_kinematics, [60.0, 60.0, 300.0])


def test_batch_into_a_callers_buffer(thesis_kinematics):
    """out= gives the same angles and flags as new arrays, bit for bit, in the scalar (< 64 poses)
    and the vector loop, for reachable, unreachable, NaN, infinite and singular poses; q is a view
    of out; 18 values a pose suffice (15 of q, 3 of the flags, as documented) and fewer do not."""
    rng = np.random.default_rng(11)
    special = [[60.0, 60.0, 300.0], [0.0, 0.0, 900.0], [math.nan, 0.0, 300.0], [0.0, math.inf, 300.0],
               [0.0, 0.0, 495.0], [0.0, 0.0, 100.0], [0.0, -0.0, 300.0]]
    P = np.vstack([special, np.column_stack([rng.uniform(-150, 150, 200), rng.uniform(-150, 150, 200),
                                             rng.uniform(100, 600, 200)])])
    for n in (len(special), len(P)):
        fresh = inverse_kinematics_batch(thesis_kinematics, P[:n])
        out = np.full(18 * n, -1.0)
        into = inverse_kinematics_batch(thesis_kinematics, P[:n], out=out)
        assert np.shares_memory(into.q, out)
        np.testing.assert_array_equal(into.q, fresh.q)
        np.testing.assert_array_equal(np.signbit(into.q), np.signbit(fresh.q))
        assert (into.reachable == fresh.reachable).all() and (into.singular == fresh.singular).all()
    assert fresh.singular[4].all() and not fresh.ok[1:4].any() and fresh.ok.any() and not fresh.ok.all()
    # a larger buffer, reused for a shorter chunk
    short = inverse_kinematics_batch(thesis_kinematics, P[10:20], out=out)
    np.testing.assert_array_equal(short.q, inverse_kinematics_batch(thesis_kinematics, P[10:20]).q)
    size = 18 * len(P)
    for bad, why in ((np.empty(size - 1), f"at least {size} values"), (np.empty(size, np.float32), "float32"),
                     (np.empty((size, 2))[:, 0], "not contiguous"), ([0.0] * size, r"got \[0\.0"),
                     (np.frombuffer(bytes(8 * size)), "read-only")):
        with pytest.raises(InputError, match=f"out must be a writeable C-contiguous float64 array.*{why}"):
            inverse_kinematics_batch(thesis_kinematics, P, out=bad)
    shared = np.zeros(size)
    poses = shared[:3 * len(P)].reshape(-1, 3)
    poses[:] = P
    with pytest.raises(InputError, match="must not share memory with the inputs"):
        inverse_kinematics_batch(thesis_kinematics, poses, out=shared)


def test_batch_of_no_poses(thesis_kinematics):
    batch = inverse_kinematics_batch(thesis_kinematics, np.empty((0, 3)))
    assert batch.q.shape == (0, 3, 5) and batch.ok.shape == (0,)


def test_fk_starts_outside_the_domain_of_F_are_pulled_in(thesis_kinematics):
    # F needs |y_k| < L3 for every leg; a guess beyond that is moved towards the z axis, and the
    # answer is verified by the IK reproducing the actuated angles.
    theta1 = inverse_kinematics(thesis_kinematics, [0.0, 120.0, 300.0]).actuated()
    for guess in ([0.0, 126.0, 300.0], [0.0, 500.0, 300.0], [400.0, -400.0, 0.0]):
        fk = forward_kinematics(thesis_kinematics, theta1, guess=guess)
        sol = inverse_kinematics(thesis_kinematics, fk.p, below_base=True)
        got = [min((b.q[0] for b in leg.branches), key=lambda a: abs(a - t)) for leg, t in zip(sol.legs, theta1)]
        np.testing.assert_allclose(got, theta1, atol=1e-9)


# --- the compiled Newton iteration (model.fk_solve) against its description in NumPy -------------

def numpy_damped_newton(robot, theta1, start, np_model, max_iter):
    """forward_kinematics' iteration as documented, in NumPy on the spec's F (np_model): a start where
    F is undefined is first moved to the first of (0.9, 0.8, ..., 0) x, y where it is defined; each
    step is the longest 2^-k (k = 0..30) times the Newton step that lowers max |F| / scale², and the
    iteration stops when none does, at FK_TOL, or after max_iter steps. Returns (p, residual, steps,
    the residual after each step, the start's first)."""
    g = robot.geometry
    legs = [np_model.leg_vector(g, k) for k in range(3)]

    def F_J(p):
        with np.errstate(invalid="ignore", divide="ignore"):  # outside F's domain (|y_k| >= L3)
            rows = [np_model.fk_constraint(p, theta1[k], legs[k]) for k in range(3)]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])

    def residual(p):
        r = np.abs(F_J(p)[0]).max() / g.scale**2
        return r if np.isfinite(r) else np.inf

    p = np.array(start, dtype=float)
    if residual(p) == np.inf:
        p = next(t for t in (p * [f, f, 1] for f in np.linspace(0.9, 0.0, 10)) if residual(t) < np.inf)
    r, steps = residual(p), 0
    history = [r]
    while steps < max_iter and r > FK_TOL:
        steps += 1
        F, J = F_J(p)
        direction = -np.linalg.solve(J, F)
        trial = next((p + a * direction for a in 0.5 ** np.arange(31) if residual(p + a * direction) < r), None)
        if trial is None:
            break
        p, r = trial, residual(trial)
        history.append(r)
    return p, r, steps, history


def test_compiled_newton_follows_its_description(cases, np_model):
    rng = np.random.default_rng(11)
    compared = 0
    for robot, P in cases[:4]:
        s = robot.geometry.scale
        for p in P[:6]:
            theta1 = inverse_kinematics(robot, p).actuated()
            for guess in (None, p + 0.05 * s * rng.standard_normal(3), p * [4.0, 4.0, 1.0]):
                start = default_guess(robot) if guess is None else guess
                p_ref, r_ref, steps, history = numpy_damped_newton(robot, theta1, start, np_model, 100)
                if r_ref > FK_TOL:
                    with pytest.raises(ConvergenceError):
                        forward_kinematics(robot, theta1, guess=start)
                    continue
                fk = forward_kinematics(robot, theta1, guess=start)
                if fk.iterations != steps:  # only where a residual is within F's round-off (~eps) of FK_TOL
                    assert abs(fk.iterations - steps) == 1
                    assert abs(history[min(fk.iterations, steps)] - FK_TOL) < 16 * EPS
                assert np.linalg.norm(fk.p - p_ref) <= 2 * fk_bound(robot, fk.p, theta1, np_model)[0]
                compared += 1
    assert compared >= 40


def test_fk_iteration_budget_beyond_the_default(thesis_kinematics):
    """max_iter above FK_MAX_ITER compiles a longer loop; the same answer where both converge, and the
    count of steps bounded by max_iter where they do not."""
    robot = thesis_kinematics
    theta1 = inverse_kinematics(robot, [60.0, 60.0, 300.0]).actuated()
    short, long_ = forward_kinematics(robot, theta1), forward_kinematics(robot, theta1, max_iter=250)
    np.testing.assert_array_equal(short.p, long_.p)
    assert short.iterations == long_.iterations
    theta1, guess = np.radians([90.0, 90.0, 90.0]), (50.0, -40.0, 300.0)
    needed = forward_kinematics(robot, theta1, guess=guess).iterations
    for max_iter in range(1, needed):
        with pytest.raises(ConvergenceError, match=f"after {max_iter} iterations"):
            forward_kinematics(robot, theta1, guess=guess, max_iter=max_iter)
    assert forward_kinematics(robot, theta1, guess=guess, max_iter=needed).iterations == needed
