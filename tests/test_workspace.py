"""Workspace, singularities and dexterity (spec §8) against plain NumPy written here from spec §3.

The NumPy IK below shares no code with the runtime (nor with conftest's twin): Monte Carlo
estimates of the volume and of the GCI, and finite-difference Jacobians, are built on it alone.
"""
import json
import math

import numpy as np
import pytest

from rrrt_runtime import (
    Geometry,
    InputError,
    Robot,
    UnreachableError,
    forward_kinematics,
    inverse_dynamics_at,
    inverse_kinematics,
    jacobian,
    preset,
)
from rrrt_runtime.analysis.workspace import cylinder_samples, measures, singular_mask, workspace
from rrrt_runtime.cli import main

PHI = np.radians([0.0, 120.0, 240.0])
SEED = 20161208


def numpy_theta1(robot, P):
    """True θ1 of every leg (elbow +, wrist +) at points P (N, 3) from spec §3 and §13 (each leg its own
    parameters); NaN where unreachable."""
    g = robot.geometry
    out = np.full((len(P), 3), np.nan)
    with np.errstate(invalid="ignore"):
        for k in range(3):
            L1, L2, L3, R, r = g.L1[k], g.L2[k], g.L3[k], g.R[k], g.r[k]
            c, s = np.cos(g.phi[k]), np.sin(g.phi[k])
            x = c * P[:, 0] + s * P[:, 1] + r - R
            y = -s * P[:, 0] + c * P[:, 1]
            z = P[:, 2]
            s3 = y / L3
            b = L2 + L3 * np.sqrt(1 - s3 ** 2)
            c2 = (x ** 2 + z ** 2 - L1 ** 2 - b ** 2) / (2 * L1 * b)
            ok = (np.abs(s3) <= 1) & (np.abs(c2) <= 1)
            s2 = np.sqrt(1 - c2 ** 2)
            theta1 = np.arctan2(z, x) - np.arctan2(b * s2, L1 + b * c2)
            out[:, k] = np.where(ok, theta1, np.nan)
    return out


def numpy_reachable(robot, P):
    return np.isfinite(numpy_theta1(robot, P)).all(axis=1) & (P[:, 2] > 0)


def fd_jacobian(robot, P, step):
    """Central differences of θ1(p): (N, 3, 3), NaN where a stencil point is unreachable."""
    J = np.empty((len(P), 3, 3))
    for i in range(3):
        d = np.zeros(3)
        d[i] = step
        diff = numpy_theta1(robot, P + d) - numpy_theta1(robot, P - d)
        J[:, :, i] = (diff + np.pi) % (2 * np.pi) - np.pi  # θ1 may wrap at ±π
    return J / (2 * step)


def box_of(robot):
    """A box around W+ (from spec §3: |y_k| ≤ L3 and the leg's reach), for Monte Carlo."""
    g = robot.geometry
    half = 2 * max(g.L3) / math.sqrt(3)
    return np.array([-half, -half, 0.0]), np.array([half, half, max(np.add(np.add(g.L1, g.L2), g.L3))])


def monte_carlo(robot, n, rng):
    lo, hi = box_of(robot)
    return lo + (hi - lo) * rng.random((n, 3)), float(np.prod(hi - lo))


@pytest.fixture(scope="module")
def kin():
    return preset("thesis-kinematics")


@pytest.fixture(scope="module")
def coarse(kin):
    return workspace(kin, resolution=40)


@pytest.fixture(scope="module")
def fine(kin):
    return workspace(kin, resolution=60)


@pytest.fixture(scope="module")
def mc_sample(kin):
    P, box = monte_carlo(kin, 3_000_000, np.random.default_rng(SEED))
    return P, box, numpy_reachable(kin, P)


def test_volume_converges_within_its_error_estimate(coarse, fine, mc_sample):
    P, box, inside = mc_sample
    f = inside.mean()
    v_mc, sigma = box * f, box * math.sqrt(f * (1 - f) / len(P))
    assert abs(coarse.volume - fine.volume) <= coarse.volume_error + fine.volume_error
    for w in (coarse, fine):
        assert abs(w.volume - v_mc) <= w.volume_error + 4 * sigma, (w.resolution, w.volume, w.volume_error, v_mc)
    # an estimate that is honest but not vacuous
    assert max(coarse.volume_error, fine.volume_error) < 0.01 * coarse.volume


def test_reachable_set_is_symmetric_under_120_degree_rotations(kin, coarse):
    P = coarse.points()
    m = measures(kin, P)
    clear = np.abs(m.inverse) > 1e-9  # exactly on the boundary round-off decides
    for turns in (1, 2):
        a = turns * 2 * np.pi / 3
        Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        mr = measures(kin, P @ Rz.T)
        assert np.array_equal(mr.reachable[clear], m.reachable[clear])
        both = m.reachable & mr.reachable & np.isfinite(m.kappa)
        np.testing.assert_allclose(mr.kappa[both], m.kappa[both], rtol=1e-9)


def test_known_points_on_the_axis_and_outside_the_bounds(kin, coarse):
    g = kin.geometry
    assert g.R == g.r and not g.per_leg
    L1, L2, L3 = g.L1[0], g.L2[0], g.L3[0]
    # With R = r the legs stand upright on the axis: W+ spans z from L2 + L3 - L1 to L1 + L2 + L3.
    np.testing.assert_allclose(coarse.z_axis, [L2 + L3 - L1, L1 + L2 + L3], rtol=1e-9)
    assert coarse.bounds[1, 2] <= coarse.z_axis[1] * (1 + 1e-12)
    top, eps = coarse.z_axis[1], 1e-6 * g.scale
    inverse_kinematics(kin, [0, 0, top - eps])
    with pytest.raises(UnreachableError):
        inverse_kinematics(kin, [0, 0, top + eps])
    # points on the faces of the bounding box, pushed outwards by the finest cell (the bounds'
    # resolution), are unreachable
    lo, hi = coarse.bounds
    eps = 2 * coarse.step / 2 ** coarse.levels
    rng = np.random.default_rng(SEED)
    faces = []
    for axis in range(3):
        for side, value in ((0, lo[axis] - eps), (1, hi[axis] + eps)):
            if axis == 2 and side == 0:
                continue  # the base plane: W+ reaches it
            Q = lo + (hi - lo) * rng.random((2000, 3))
            Q[:, axis] = value
            faces.append(Q)
    faces = np.concatenate(faces)
    assert not numpy_reachable(kin, faces).any()
    assert not measures(kin, faces).reachable.any()


def test_every_point_of_the_usable_cylinder_passes_ik_fk_and_the_condition_bound(kin, fine):
    cyl = fine.cylinder
    assert cyl is not None and cyl.radius > 0 and cyl.z_max > cyl.z_min
    assert cyl.volume == pytest.approx(math.pi * cyl.radius ** 2 * (cyl.z_max - cyl.z_min))
    rng = np.random.default_rng(SEED)
    P = cylinder_samples(cyl, n_radial=3, n_angle=8, n_z=5)
    r = cyl.radius * np.sqrt(rng.random(40))
    a = 2 * np.pi * rng.random(40)
    P = np.concatenate([P, np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(cyl.z_min, cyl.z_max, 40)])])
    scale = kin.geometry.scale
    for p in P:
        theta1 = inverse_kinematics(kin, p).actuated()
        fk = forward_kinematics(kin, theta1, guess=p + 0.01 * scale * rng.standard_normal(3))
        np.testing.assert_allclose(fk.p, p, atol=1e-9 * scale)
        assert jacobian(kin, p).cond <= fine.max_condition
    # the cylinder is the largest: a slightly wider one leaves the usable set somewhere
    wider = type(cyl)(cyl.radius + 3 * fine.step, cyl.z_min, cyl.z_max)
    m = measures(kin, cylinder_samples(wider))
    assert not (m.reachable & (m.kappa <= fine.max_condition)).all()


def test_kappa_against_finite_differences_of_the_closed_form_ik(kin, coarse):
    rng = np.random.default_rng(SEED)
    candidates = coarse.points(coarse.inside & (coarse.inverse > 0.05))
    P = candidates[rng.choice(len(candidates), 200, replace=False)]
    J = fd_jacobian(kin, P, 1e-6 * kin.geometry.scale)  # κ up to ~1e3 amplifies truncation errors
    np.testing.assert_allclose(measures(kin, P).kappa, np.linalg.cond(J), rtol=1e-5)


def test_gci_against_monte_carlo(kin, fine, mc_sample):
    P, _, inside = mc_sample
    P = P[inside][:200_000]
    J = fd_jacobian(kin, P, 1e-5 * kin.geometry.scale)
    ok = np.isfinite(J).all(axis=(1, 2))
    dexterity = np.zeros(len(P))
    dexterity[ok] = 1 / np.linalg.cond(J[ok])  # 1/κ → 0 at the boundary, where stencils leave W+
    mean, se = dexterity.mean(), dexterity.std() / math.sqrt(len(P))
    assert abs(fine.gci - mean) <= 4 * se, (fine.gci, mean, se)
    assert 0 < fine.gci < 1


def test_singularity_measures_agree_with_the_dynamics_closure():
    robot = preset("thesis-dynamics")
    rng = np.random.default_rng(SEED)
    P = np.column_stack([rng.uniform(-0.3, 0.3, 400), rng.uniform(-0.3, 0.3, 400), rng.uniform(0.5, 1.2, 400)])
    m = measures(robot, P)
    P = P[m.reachable & (m.inverse > 1e-3)][:20]
    assert len(P) >= 10
    m = measures(robot, P)
    closure = np.array([inverse_dynamics_at(robot, p, np.zeros(3), np.zeros(3)).closure for p in P])
    np.testing.assert_allclose(np.abs(m.direct), closure[:, 0], rtol=1e-9)
    np.testing.assert_allclose(np.abs(m.constraint), closure[:, 1], rtol=1e-9)


def test_elbow_changes_the_jacobian_but_not_reachability(kin, coarse):
    P = coarse.points()[::7]
    plus, mixed = measures(kin, P), measures(kin, P, elbow=(-1, 1, 1))
    assert np.array_equal(plus.reachable, mixed.reachable)
    both = plus.reachable & (plus.inverse > 0.05)
    assert np.abs(mixed.kappa[both] / plus.kappa[both] - 1).max() > 0.1
    some = np.flatnonzero(both)[::50]
    np.testing.assert_allclose(mixed.kappa[some], [jacobian(kin, p, elbow=(-1, 1, 1)).cond for p in P[some]],
                               rtol=1e-6)


def test_singular_mask_marks_both_sides_of_a_sign_change_and_small_values():
    measure = np.array([0.5, 0.2, -0.3, -0.4, -1e-4, -0.6, np.nan, 0.5])
    inside = np.array([True] * 6 + [False, True])
    np.testing.assert_array_equal(singular_mask(inside, measure),
                                  [False, True, True, False, True, False, False, False])


def test_result_is_read_only_and_counts_singular_points(coarse):
    with pytest.raises(ValueError):
        coarse.kappa[0, 0, 0] = 1.0
    counts = coarse.singular_counts
    assert set(counts) == {"inverse", "direct", "constraint"}
    # the boundary of W+ (but the base plane) is an inverse singularity: every cut cell holds one
    assert counts["inverse"] > 0
    assert not coarse.usable[coarse.singular.any(axis=0)].any()
    assert (coarse.kappa[coarse.usable] <= coarse.max_condition).all()


def test_bad_input_is_refused(kin):
    with pytest.raises(InputError, match="GB of memory"):
        workspace(kin, resolution=100_000)
    with pytest.raises(InputError, match=">= 1"):
        workspace(kin, resolution=20, max_condition=0.5)
    with pytest.raises(InputError, match="elbow"):
        workspace(kin, resolution=20, elbow=(1, 0, 1))
    with pytest.raises(InputError, match="resolution"):
        workspace(kin, resolution=2)
    apart = Robot("apart", Geometry(L1=1.0, L2=1.0, L3=0.1, R=100.0, r=1.0))
    with pytest.raises(UnreachableError, match="empty"):
        workspace(apart, resolution=20)


def test_cli_json_and_figures(tmp_path, capsys):
    assert main(["workspace", "--resolution", "24", "--json", "--plot", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("volume", "volume_error", "bounds", "z_axis", "gci", "condition", "usable_cylinder",
                "singular_points", "resolution", "unit"):
        assert key in data
    assert set(data["condition"]) == {"min", "median", "max"}
    assert set(data["usable_cylinder"]) == {"radius", "z_min", "z_max", "volume", "volume_error"}
    assert data["resolution"] == 24 and data["unit"] == "m"
    pngs = sorted(p.name for p in tmp_path.iterdir())
    assert pngs and all(name.endswith(".png") for name in pngs)
    # figures are not overwritten without --force, checked before any work
    assert main(["workspace", "--resolution", "24", "--plot", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["workspace", "--elbow", "+", "x", "+"]) == 2
    assert main(["workspace", "--max-condition", "0.5"]) == 2
    assert "K" in capsys.readouterr().err


def numpy_usable(robot, P, max_condition):
    """Reachable with κ ≤ K, κ from the NumPy IK's finite-difference Jacobian."""
    J = fd_jacobian(robot, P, 1e-7 * robot.geometry.scale)
    ok = np.isfinite(J).all(axis=(1, 2)) & numpy_reachable(robot, P)
    kappa = np.full(len(P), np.inf)
    kappa[ok] = np.linalg.cond(J[ok])
    return kappa <= max_condition


#: The kinematics example in units of its L3 (scale-free: any unit gives the same W+ in L3's).
UNIT_KIN = Robot("unit-kinematics", Geometry(L1=1.48, L2=1.48, L3=1.0, R=0.696, r=0.696))


def test_bounding_box_is_that_of_w_plus_not_of_its_grid_points():
    """Issue 22: with R = r the faces are |x| = L3/sin 60° (the hexagon |y_k| ≤ L3), |y| = L3 and
    z = L1 + L2 + L3 (legs stretched on the axis); the grid's own extremes fall short by ~0.5 %."""
    w = workspace(UNIT_KIN, resolution=40)
    g = UNIT_KIN.geometry
    exact = np.array([[-g.L3[0] / math.sin(math.pi / 3), -g.L3[0], 0.0],
                      [g.L3[0] / math.sin(math.pi / 3), g.L3[0], g.L1[0] + g.L2[0] + g.L3[0]]])
    assert np.all(np.abs(w.bounds - exact) <= w.bounds_error + 1e-9 * g.scale), (w.bounds, w.bounds_error)
    assert w.bounds_error.max() < 1e-5 * g.scale
    # W+ reaches each face: IK at the x face, at its vertex y = 0, any z of W+ there
    inverse_kinematics(UNIT_KIN, [w.bounds[1, 0] * (1 - 1e-9), 0.0, 1.5])


def test_bounds_of_an_offset_robot_have_nothing_of_w_plus_beyond_them():
    """R ≠ r: no closed form; no point beyond a face (by its error) is reachable in NumPy's IK, and a
    point of W+ lies within that distance inside each face (a fine scan of the face's layer)."""
    robot = preset("thesis-dynamics")
    w = workspace(robot, resolution=30)
    lo, hi = w.bounds
    rng = np.random.default_rng(SEED)
    eps = 1e-7 * robot.geometry.scale
    for axis in range(3):
        for side, sign in ((0, -1), (1, 1)):
            if axis == 2 and side == 0:
                continue
            face = w.bounds[side, axis]
            Q = lo + (hi - lo) * rng.random((200_000, 3))
            Q[:, axis] = face + sign * (w.bounds_error[side, axis] + eps)
            assert not numpy_reachable(robot, Q).any()
            # inside: a thin slab below the face holds points of W+
            Q[:, axis] = face - sign * rng.random(len(Q)) * 0.02 * robot.geometry.scale
            assert numpy_reachable(robot, Q).any()


def test_gci_error_estimate_covers_a_thin_workspace():
    """Issue 22: with L3 = 0.01 m (W+ a few cells wide) the GCI was 15 % off the Monte Carlo and
    said nothing; its error estimate now covers the Monte Carlo."""
    base = preset("thesis-dynamics").geometry
    thin = Robot("thin", Geometry(L1=base.L1, L2=base.L2, L3=0.01, R=base.R, r=base.r))
    w = workspace(thin)
    P, _ = monte_carlo(thin, 600_000, np.random.default_rng(SEED))
    P = P[numpy_reachable(thin, P)]
    J = fd_jacobian(thin, P, 1e-7 * thin.geometry.scale)
    ok = np.isfinite(J).all(axis=(1, 2))
    dexterity = np.zeros(len(P))
    dexterity[ok] = 1 / np.linalg.cond(J[ok])
    mean, se = dexterity.mean(), dexterity.std() / math.sqrt(len(P))
    assert abs(w.gci - mean) > 0.05 * mean  # the case: the grid is too coarse for this W+
    assert abs(w.gci - mean) <= w.gci_error + 4 * se, (w.gci, w.gci_error, mean, se)


def test_gci_error_is_honest_and_small_on_a_resolved_workspace(fine, mc_sample, kin):
    P, _, inside = mc_sample
    P = P[inside][:200_000]
    J = fd_jacobian(kin, P, 1e-5 * kin.geometry.scale)
    ok = np.isfinite(J).all(axis=(1, 2))
    dexterity = np.zeros(len(P))
    dexterity[ok] = 1 / np.linalg.cond(J[ok])
    mean, se = dexterity.mean(), dexterity.std() / math.sqrt(len(P))
    assert abs(fine.gci - mean) <= fine.gci_error + 4 * se
    assert fine.gci_error < 0.01 * fine.gci


def brute_force_cylinder(robot, max_condition, z_lo, z_hi, rho_max, n_z, n_rho, n_angle):
    """The largest-volume usable cylinder on a lattice of heights and radii: per height the largest
    lattice radius whose discs, sampled on rings, are all usable, then the best run of heights.

    The rings are tried outwards, each only at the heights whose smaller rings were all usable: the
    first unusable ring is all a height's radius depends on (the points are judged one by one)."""
    zs, rhos = np.linspace(z_lo, z_hi, n_z), np.linspace(0, rho_max, n_rho)
    a = 2 * np.pi * np.arange(n_angle) / n_angle
    first_bad = np.full(n_z, n_rho)  # the index of each height's first unusable ring (the axis is ring 0)
    for j, rho in enumerate(rhos):
        live = np.flatnonzero(first_bad == n_rho)
        if not len(live):
            break
        if j == 0:
            P = np.column_stack([0 * zs, 0 * zs, zs])
        else:
            Z, A = np.meshgrid(zs[live], a, indexing="ij")
            P = np.column_stack([(rho * np.cos(A)).ravel(), (rho * np.sin(A)).ravel(), Z.ravel()])
        ok = numpy_usable(robot, P, max_condition).reshape(len(live), -1).all(axis=1)
        first_bad[live[~ok]] = j
    radius = np.where(first_bad > 0, rhos[np.maximum(first_bad - 1, 0)], -1.0)
    best = 0.0
    for i in range(n_z):
        r = np.minimum.accumulate(radius[i:])
        best = max(best, float(np.max(np.pi * np.maximum(r, 0) ** 2 * (zs[i:] - zs[i]))))
    return best


def test_usable_cylinder_is_the_largest_within_its_error():
    """Issue 22: the grid's cylinder was ~15 % below the largest (r 86.8 against 93 of 125 in L3's
    units); now its volume is within its error of a brute-force search on a fine lattice."""
    w = workspace(UNIT_KIN, resolution=60)
    cyl = w.cylinder
    L3 = UNIT_KIN.geometry.L3[0]
    n_z, n_rho, z_lo, z_hi, rho_max = 89, 121, 0.9 * L3, 2.9 * L3, 0.84 * L3
    brute = brute_force_cylinder(UNIT_KIN, w.max_condition, z_lo, z_hi, rho_max, n_z, n_rho, 120)
    # the lattice's own shortfall: a radius step on the side, a height step at each end
    dz, drho = (z_hi - z_lo) / (n_z - 1), rho_max / (n_rho - 1)
    lattice = 2 * math.pi * cyl.radius * drho * (cyl.z_max - cyl.z_min) + 2 * math.pi * cyl.radius ** 2 * dz
    assert brute - w.cylinder_error <= cyl.volume <= brute + lattice + w.cylinder_error, \
        (cyl, cyl.volume, w.cylinder_error, brute, lattice)
    assert w.cylinder_error < 0.06 * cyl.volume
    # and it is usable: its samples pass NumPy's κ, densely
    assert numpy_usable(UNIT_KIN, cylinder_samples(cyl, n_radial=5, n_angle=240, n_z=121), w.max_condition).all()
