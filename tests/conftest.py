"""Shared fixtures: presets, a seeded random generator, random geometries and reachable poses, and a
plain-NumPy twin of the kinematics written from the spec (docs: /work/shared/spec/3RRRT-model.md
sections 2-4), independent of derive/, generated/ and rrrt_runtime's own arithmetic.

The NumPy twin is reached through the `np_model` fixture (pytest discourages importing conftest).
"""
import codecs
import fcntl
import math
import os
import pickle
import tempfile
import tomllib
import types
from pathlib import Path

# Before anything compiles: the suite never writes into the user's cache, yet stays warm across runs.
os.environ["RRRT_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), f"rrrt-test-cache-{os.getuid()}")
# Before NumPy (and CasADi's IPOPT) load OpenBLAS, here and in every command a test starts: pytest-xdist
# runs a worker per core already, and OpenBLAS's own threads would only spin against the other worker
# (about a tenth of the CPU time of the NumPy-heavy modules). A thread count given outside is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest

from rrrt_runtime import Geometry, Robot, preset
from rrrt_runtime import excitation as rrrt_excitation
from rrrt_runtime.core.progress import Bar, Progress, reporting
from rrrt_runtime.model.kinematics import inverse_kinematics_batch
from rrrt_runtime.model.robot import robot_from_dict

ROOT = Path(__file__).resolve().parents[1]
#: Leg angles about the base z axis, written again from spec section 1 (not imported).
PHI = np.radians([0.0, 120.0, 240.0])
SEED = 20160301


# --- plain NumPy model, from the spec ------------------------------------------------------------

def wrap(angle):
    """Angles into (-pi, pi]."""
    angle = np.asarray(angle, dtype=float)
    return angle - 2 * np.pi * np.ceil((angle - np.pi) / (2 * np.pi))


def angle_diff(a, b):
    """a - b as the shortest signed angle, so that pi and -pi compare equal."""
    return wrap(np.asarray(a) - np.asarray(b))


def rot_x(alpha):
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(theta):
    """Rot(z, theta) for a scalar or an array of angles (..., 4, 4)."""
    theta = np.asarray(theta, dtype=float)
    c, s, o, i = np.cos(theta), np.sin(theta), np.zeros_like(theta), np.ones_like(theta)
    return np.stack([np.stack([c, -s, o, o], -1), np.stack([s, c, o, o], -1),
                     np.stack([o, o, i, o], -1), np.stack([o, o, o, i], -1)], -2)


def trans(x, y, z):
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


def dh_matrix(alpha_prev, a_prev, theta, d):
    """Craig's A_j = Rot(x, alpha_{j-1}) Trans(a_{j-1}, 0, 0) Rot(z, theta_j) Trans(0, 0, d_j)."""
    return rot_x(alpha_prev) @ trans(a_prev, 0, 0) @ rot_z(theta) @ trans(0, 0, d)


def dh_rows(q, leg):
    """The spec's D-H table (theta_j, alpha_{j-1}, a_{j-1}, d_j), j = 1..6; q (..., 5), leg 6 values."""
    L1, L2, L3, R, r, _ = leg
    q = np.asarray(q, dtype=float)
    h = np.pi / 2
    return ((q[..., 0], h, R, 0.0), (q[..., 1], 0.0, L1, 0.0), (q[..., 2], -h, L2, 0.0),
            (q[..., 3], 0.0, L3, 0.0), (q[..., 4], h, 0.0, 0.0), (np.zeros(q.shape[:-1]), h, r, 0.0))


def leg_frames(q, leg):
    """Frames 1..6 of one leg in the base frame, Rz(phi) A1 ... Aj: list of (..., 4, 4)."""
    T = rot_z(np.full(np.shape(q)[:-1], leg[5]))
    out = []
    for theta, alpha, a, d in dh_rows(q, leg):
        T = T @ dh_matrix(alpha, a, theta, d)
        out.append(T)
    return out


def leg_platform_pose(q, leg):
    """Rz(phi) A1 ... A6 Rz(-phi): the platform pose reached through one leg, (..., 4, 4)."""
    return leg_frames(q, leg)[-1] @ rot_z(-leg[5])


def leg_coordinates(p, leg):
    """(x_k, y_k, z) of spec section 3 for platform positions p (..., 3)."""
    _, _, _, R, r, ph = leg
    p = np.asarray(p, dtype=float)
    x = np.cos(ph) * p[..., 0] + np.sin(ph) * p[..., 1] + r - R
    y = -np.sin(ph) * p[..., 0] + np.cos(ph) * p[..., 1]
    return x, y, p[..., 2]


def leg_ik(p, leg, elbow=1, wrist=1):
    """Spec section 3, literally: full joint vector (..., 5) and (sin theta3, cos theta2).

    NaN where the leg cannot reach p. theta4 = -theta3, theta5 = -pi - theta1 - theta2 (spec section 2).
    """
    L1, L2, L3 = leg[:3]
    x, y, z = leg_coordinates(p, leg)
    with np.errstate(invalid="ignore"):
        s3 = y / L3
        c3 = wrist * np.sqrt(1 - s3**2)
        b = L2 + L3 * c3
        c2 = (x**2 + z**2 - L1**2 - b**2) / (2 * L1 * b)
        th2 = elbow * np.arccos(c2)
        th1 = np.arctan2(z, x) - np.arctan2(b * np.sin(th2), L1 + b * np.cos(th2))
        th3 = np.arctan2(s3, c3)
    q = np.stack([wrap(th1), wrap(th2), wrap(th3), wrap(-th3), wrap(-np.pi - th1 - th2)], -1)
    return q, s3, c2


def robot_ik(p, geometry, elbow=(1, 1, 1), wrist=(1, 1, 1)):
    """(N, 3, 5) joint vectors of the three legs; NaN where unreachable."""
    return np.stack([leg_ik(p, leg_vector(geometry, k), elbow[k], wrist[k])[0] for k in range(3)], -2)


def leg_vector(geometry, k):
    """[L1_k, L2_k, L3_k, R_k, r_k, phi_k] for leg k = 0, 1, 2 of a geometry whose entries are per leg
    (a robot's) or one number for every leg; phi the geometry's, else the spec's PHI."""
    def of_leg(value):
        return value[k] if isinstance(value, (tuple, list, np.ndarray)) else value

    return np.array([of_leg(getattr(geometry, name)) for name in ("L1", "L2", "L3", "R", "r")]
                    + [of_leg(getattr(geometry, "phi", PHI))])


def fk_constraint(p, theta1, leg, wrist=1):
    """Spec section 4: F(p, theta1) and its analytic derivatives dF/dp (..., 3), dF/dtheta1."""
    L1, L2, L3, _, _, ph = leg
    x, y, z = leg_coordinates(p, leg)
    c1, s1 = np.cos(theta1), np.sin(theta1)
    S = np.sqrt(L3**2 - y**2)
    ex, ey = np.array([np.cos(ph), np.sin(ph), 0.0]), np.array([-np.sin(ph), np.cos(ph), 0.0])
    F = (x - L1 * c1) ** 2 + (z - L1 * s1) ** 2 - (L2 + wrist * S) ** 2
    dF_dp = (2 * (x - L1 * c1))[..., None] * ex + (2 * (z - L1 * s1))[..., None] * np.array([0, 0, 1.0]) \
        + (2 * (L2 + wrist * S) * wrist * y / S)[..., None] * ey
    dF_dtheta1 = 2 * L1 * (x * s1 - z * c1)
    return F, dF_dp, dF_dtheta1


def robot_fk_jacobians(p, theta1, geometry, wrist=(1, 1, 1)):
    """dF/dp (N, 3, 3) and dF/dtheta1 (N, 3) of the robot, rows per leg."""
    rows = [fk_constraint(p, theta1[..., k], leg_vector(geometry, k), wrist[k]) for k in range(3)]
    return np.stack([r[1] for r in rows], -2), np.stack([r[2] for r in rows], -1)


@pytest.fixture(scope="session")
def np_model():
    """The plain-NumPy twin of the model (functions above)."""
    return types.SimpleNamespace(
        PHI=PHI, wrap=wrap, angle_diff=angle_diff, rot_x=rot_x, rot_z=rot_z, trans=trans,
        dh_matrix=dh_matrix, dh_rows=dh_rows, leg_frames=leg_frames, leg_platform_pose=leg_platform_pose,
        leg_coordinates=leg_coordinates, leg_ik=leg_ik, robot_ik=robot_ik, leg_vector=leg_vector,
        fk_constraint=fk_constraint, robot_fk_jacobians=robot_fk_jacobians,
    )


# --- expensive fixtures, once per run -----------------------------------------------------------

@pytest.fixture(scope="session")
def once(tmp_path_factory):
    """once(name, produce): produce() computed once per test run and shared by pytest-xdist's workers
    (the first computes and pickles it under a lock, the others wait and load it), so a module whose
    tests are spread over the workers does not repeat its expensive fixture on each."""
    base = tmp_path_factory.getbasetemp()
    # Under xdist each worker's base is a folder of the run's own; without it the base is the run's.
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base

    def run(name, produce):
        path = root / f"once-{name}.pickle"
        with open(root / f"once-{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if path.exists():
                return pickle.loads(path.read_bytes())
            value = produce()
            path.write_bytes(pickle.dumps(value))
            return value

    return run



@pytest.fixture(scope="session")
def excitation(once):
    """An optimised excitation trajectory of the servo robot (rrrt.excitation, small: 3 harmonics,
    61 samples, one start): test_excite checks it, test_identify measures along it. No time budget to
    speak of: it stops at max_iter or where IPOPT would restore, so that it does not depend on the
    machine's speed. It does depend on rounding (another vector width, BLAS thread count or derivation
    can take IPOPT to another local optimum), and the tests that use it should hold on any such path."""
    return once("excitation", lambda: rrrt_excitation(preset("thesis-dynamics-servo"), harmonics=3, samples=61,
                                                      starts=1, time_budget=1e6))

# --- presets and random data ---------------------------------------------------------------------

#: mm per m: the thesis prints its kinematics example in mm, the preset is in m.
MM_PER_M = 1000.0


@pytest.fixture(scope="session")
def thesis_kinematics():
    """The thesis's kinematics example in mm, the spec's (§5) and the thesis's printed unit, so that
    its numbers are checked as printed: the preset thesis-kinematics (m) scaled by 1000 (the
    kinematics takes any one length unit; test_kinematics checks the preset against the spec):
    L1 = L2 = 185, L3 = 125, R = r = 87."""
    g = preset("thesis-kinematics").geometry
    return preset("thesis-kinematics").with_geometry(
        **{name: tuple(MM_PER_M * v for v in getattr(g, name)) for name in ("L1", "L2", "L3", "R", "r")})


@pytest.fixture(scope="session")
def thesis_dynamics():
    """The thesis's dynamics example (SI, Table 3-1)."""
    return preset("thesis-dynamics")


#: Table 3-1's robot with per-leg link data, in each of the robot file's per-leg forms.
PER_LEG_TOML = """\
[geometry]
L1 = 0.4
L2 = 0.1
L3 = 0.8
R = 0.4
r = 0.1
[masses]
link1 = [2.0, 2.6, 1.5]
link2 = { leg1 = 0.5, leg2 = 0.4, leg3 = 0.7 }
link3 = 2.0
platform = 3.0
[centre_of_mass]
link1 = { leg1 = [0.2, 0.0, 0.0], leg2 = [0.23, 0.02, -0.01], leg3 = [0.15, -0.01, 0.02] }
link3 = [0.35, 0.01, 0.0]
[inertia.link1]
leg1 = [0.0, 0.0267, 0.0267]
leg2 = [[0.002, 0.0003, 0.0], [0.0003, 0.035, 0.0], [0.0, 0.0, 0.034]]
leg3 = [0.001, 0.02, 0.021]
"""


def per_leg_robot():
    """The robot of PER_LEG_TOML."""
    return robot_from_dict(tomllib.loads(PER_LEG_TOML), "per-leg", "PER_LEG_TOML")


class RecordedBar(Bar):
    """A bar's label, total and unit, its updates [(n, postfix)] and whether it was closed."""

    def __init__(self, label, total, unit):
        self.label, self.total, self.unit, self.updates, self.closed = label, total, unit, [], False

    def update(self, n=1, postfix=None):
        assert not self.closed, f"bar {self.label!r} updated after its close"
        self.updates.append((n, postfix))

    def close(self):
        self.closed = True


def read_terminal(master):
    """What a child writes to the pseudo-terminal `master`, decoded as it comes, until the child has
    gone (then reading the terminal's other end fails with EIO, or gives nothing)."""
    decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")  # a bar's characters may straddle reads
    while True:
        try:
            data = os.read(master, 1 << 16)
        except OSError:
            return
        if not data:
            return
        yield decoder.decode(data)


class RecordingProgress(Progress):
    """Every note and every bar (RecordedBar) reported to it, in order."""

    def __init__(self):
        self.notes, self.bars = [], []

    def start(self, label, total=None, unit="it"):
        self.bars.append(RecordedBar(label, total, unit))
        return self.bars[-1]

    def note(self, message):
        self.notes.append(message)


@pytest.fixture
def recorded():
    """A RecordingProgress, core.progress.current() during the test."""
    with reporting(RecordingProgress()) as progress:
        yield progress


@pytest.fixture
def rng():
    """A fresh generator with a fixed seed per test, so every test is reproducible on its own."""
    return np.random.default_rng(SEED)


def random_geometry(rng, unequal_L3=None):
    """Lengths in a sensible range, in a random unit (0.1 .. 1000), L3 per leg half of the time.

    Relative to the unit: L1 in [0.6, 1.4], L2 in [0.3, 1.4], L3 in [0.3, 1.2] (per-leg values within
    +-15 %), R in [0.2, 1.0], r in [0.05, 0.8].
    """
    unit = 10.0 ** rng.uniform(-1, 3)
    L3 = rng.uniform(0.3, 1.2)
    if unequal_L3 if unequal_L3 is not None else rng.random() < 0.5:
        L3s = tuple(L3 * rng.uniform(0.85, 1.15, 3) * unit)
    else:
        L3s = (L3 * unit,) * 3
    return Geometry(rng.uniform(0.6, 1.4) * unit, rng.uniform(0.3, 1.4) * unit, L3s,
                    rng.uniform(0.2, 1.0) * unit, rng.uniform(0.05, 0.8) * unit)


def random_robot(rng, unequal_L3=None):
    return Robot("random", random_geometry(rng, unequal_L3))


def reachable_poses(robot, n, rng, inverse_margin=0.05, direct_margin=0.02, max_rounds=200):
    """n platform positions that the batch IK (elbow +, wrist +) reports reachable on every leg.

    Kept only away from singularities: |sin theta2| and cos theta3 >= inverse_margin on every leg
    (both elbow branches share them), and the dF/dp of the elbow + assembly with
    sigma_min / sigma_max >= direct_margin (away from direct, FK singularities). The margins are
    judged with the NumPy twin, not the runtime.
    """
    g = robot.geometry
    reach = max(np.add(np.add(g.L1, g.L2), g.L3))
    # every |y_k| <= L3_k lies in the hexagon of circumradius 2 L3 / sqrt(3)
    a = 2 * max(g.L3) / math.sqrt(3)
    found = []
    count = 0
    for _ in range(max_rounds):
        P = np.column_stack([rng.uniform(-a, a, (4 * n, 2)), rng.uniform(-reach, reach, 4 * n)])
        batch = inverse_kinematics_batch(robot, P)
        keep = batch.ok & ~batch.singular.any(axis=1)
        q = batch.q
        with np.errstate(invalid="ignore"):
            keep &= (np.abs(np.sin(q[..., 1])) >= inverse_margin).all(axis=1)
            keep &= (np.cos(q[..., 2]) >= inverse_margin).all(axis=1)
        P, q = P[keep], q[keep]
        if len(P):
            dF_dp, _ = robot_fk_jacobians(P, q[..., 0], g)
            sv = np.linalg.svd(dF_dp, compute_uv=False)
            good = sv[:, -1] >= direct_margin * sv[:, 0]
            found.append(P[good])
            count += int(good.sum())
        if count >= n:
            return np.concatenate(found)[:n]
    raise AssertionError(f"only {count} of {n} reachable non-singular poses found for {g}")


@pytest.fixture(scope="session")
def random_data():
    """Helpers to draw random geometries, robots and reachable poses (functions above)."""
    return types.SimpleNamespace(geometry=random_geometry, robot=random_robot, poses=reachable_poses)


# --- scheduling ----------------------------------------------------------------------------------

#: Modules that take longest (their expensive fixtures: the demo, the C builds, the derivation),
#: collected first: taken last, a long one would leave the other worker idle at the end.
SLOW_FIRST = ("test_cli.py", "test_export_c.py", "test_cache.py", "test_forward.py", "test_generated.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
