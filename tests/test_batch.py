"""The compiled batch evaluator against CasADi's own evaluation, and its interpreter fallback; the
vectorised loop (kernel.py) against CasADi's per-sample C; output buffers and scans."""
import casadi as ca
import numpy as np
import pytest

from rrrt_runtime import preset
from rrrt_runtime.compute import kernel
from rrrt_runtime.compute.batch import Batch
from rrrt_runtime.model import assembly as model
from rrrt_runtime.model.dynamics import (
    DEFAULT_BRANCH,
    OUTPUT_NAMES,
    inverse_dynamics_function,
    inverse_dynamics_subset_function,
    output_subset,
    parameter_vector,
)
from rrrt_runtime.model.trajectory import circle


def test_matrix_inputs_and_outputs_keep_their_layout():
    x, A = ca.SX.sym("x", 2), ca.SX.sym("A", 2, 3)
    f = ca.Function("layout", [x, A], [A.T @ x, ca.sumsqr(x)], ["x", "A"], ["y", "s"])
    rng = np.random.default_rng(1)
    X, As = rng.normal(size=(5, 2)), rng.normal(size=(5, 2, 3))
    batch = Batch(f)
    for compiled in (True, False):
        if not compiled:
            batch._lib = None  # what a machine without a C compiler gets
        y, s = batch(X, As)
        np.testing.assert_allclose(y, np.einsum("nij,ni->nj", As, X), rtol=1e-15)
        np.testing.assert_allclose(s, (X**2).sum(axis=1), rtol=1e-15)


def test_compiled_dynamics_equal_casadi_evaluation():
    robot = preset("thesis-dynamics")
    traj = circle(samples=7)
    f = inverse_dynamics_function()
    params = parameter_vector(robot)
    compiled = Batch(f, shared=("params", "branch"))(traj.p, traj.pd, traj.pdd, params, DEFAULT_BRANCH)
    for i in range(len(traj.t)):
        direct = f(traj.p[i], traj.pd[i], traj.pdd[i], params, DEFAULT_BRANCH)
        for c, d in zip(compiled, direct):
            np.testing.assert_allclose(c[i], np.asarray(d).reshape(c[i].shape), rtol=1e-13, atol=1e-13)


def test_interpreter_fallback_gives_the_same_ik():
    robot = preset("thesis-kinematics")
    P = np.array([[0.06, 0.06, 0.3], [0.0, 0.0, 0.9], [np.nan, 0.0, 0.3]])
    batch = Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"))
    q1, s1 = batch(P, 1.0, robot.geometry.vector(), DEFAULT_BRANCH)
    batch._lib = None
    q2, s2 = batch(P, 1.0, robot.geometry.vector(), DEFAULT_BRANCH)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_allclose(q1, q2, rtol=1e-15, equal_nan=True)
    assert s1.tolist() == [[1, 1, 1], [0, 0, 0], [0, 0, 0]]


# --- the vectorised loop (kernel.py) against CasADi's per-sample code -----------------------------

def _edge_poses(robot, rng, n):
    """Poses across the workspace and beyond it: reachable, unreachable, near the reach and
    singularity thresholds (stretched legs, |y_k| = L3), and non-finite rows."""
    g = robot.geometry
    assert len({*g.L1}) == len({*g.L2}) == len({*g.R}) == len({*g.r}) == 1  # the legs differ in L3 at most
    s, R, r = g.L1[0] + g.L2[0] + max(g.L3), g.R[0], g.r[0]
    P = rng.uniform(-1, 1, (n, 3)) * [g.L3[0] * 1.2, g.L3[0] * 1.2, s * 1.1]
    m = n // 4
    P[:m, 2] = np.abs(P[:m, 2])
    P[m:2 * m] = [0.0, 0.0, s - R + r] * rng.uniform(0.999999, 1.000001, (m, 1))  # stretched
    z = 0.6 * s  # a height every leg reaches
    P[2 * m:2 * m + 5] = [[np.nan, 0, z], [0, np.inf, z], [0, 0, -np.inf], [0, g.L3[0], z],
                             [-g.L3[1] * np.sin(2 * np.pi / 3), g.L3[1] * np.cos(2 * np.pi / 3), z]]
    return P


def test_vectorised_ik_keeps_flags_and_angles_of_casadis_code():
    robot = preset("thesis-kinematics")
    s, geom = robot.geometry.scale, robot.geometry.vector() / robot.geometry.scale
    P = _edge_poses(robot, np.random.default_rng(3), 4000)
    for branch in ([[1] * 3, [1] * 3], [[-1, 1, -1], [1, -1, 1]]):
        args = (P, s, geom, np.array(branch, dtype=float))
        vectorised = Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"))
        per_sample = Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"), sequential=True)
        assert kernel.source(vectorised.function, vectorised.shared, "x") is not None
        (q1, s1), (q2, s2) = vectorised(*args), per_sample(*args)
        np.testing.assert_array_equal(s1, s2)  # every flag, bit for bit
        assert 0 < (s1 == 2).sum() and 0 < (s1 == 0).sum() and 0 < (s1 == 1).sum()
        np.testing.assert_array_equal(np.isnan(q1), np.isnan(q2))
        np.testing.assert_allclose(q1, q2, rtol=0, atol=1e-12, equal_nan=True)


def test_a_samples_result_does_not_depend_on_its_place_in_the_batch():
    """In batches of a block or more (the vector path) a pose's result is the same wherever it
    stands; smaller batches round bit for bit as CasADi's per-sample code (the C export's)."""
    robot = preset("thesis-kinematics")
    s, geom = robot.geometry.scale, robot.geometry.vector() / robot.geometry.scale
    P = _edge_poses(robot, np.random.default_rng(4), 203)  # blocks and a short last block
    batch = Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"))
    per_sample = Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"), sequential=True)
    q, status = batch(P, s, geom, DEFAULT_BRANCH)
    for i in (0, 1, 63, 64, 150, 202):
        shifted = np.roll(P, 37 - i, axis=0)[:100]  # pose i at place 37 of another batch
        qi, si = batch(shifted, s, geom, DEFAULT_BRANCH)
        np.testing.assert_array_equal(qi[37], q[i])
        np.testing.assert_array_equal(si[37], status[i])
    for n in (1, 5):
        for got, expected in zip(batch(P[:n], s, geom, DEFAULT_BRANCH), per_sample(P[:n], s, geom, DEFAULT_BRANCH)):
            np.testing.assert_array_equal(got, expected)


def test_vectorised_dynamics_agree_with_casadis_code():
    robot = preset("thesis-dynamics")
    traj = circle(samples=301)
    f = inverse_dynamics_function()
    args = (traj.p, traj.pd, traj.pdd, parameter_vector(robot), DEFAULT_BRANCH)
    vectorised = Batch(f, shared=("params", "branch"))(*args)
    per_sample = Batch(f, shared=("params", "branch"), sequential=True)(*args)
    for v, c in zip(vectorised, per_sample):
        scale = max(np.abs(c).max(), 1e-300)
        np.testing.assert_allclose(v, c, rtol=0, atol=1e-13 * scale)


def test_vectorised_operations_keep_c_semantics_on_special_values():
    """fmin/fmax ignore NaN (C99), logic treats NaN as true, selects pass NaN and ±0 through, as in
    CasADi's C; checked on every pair of special values against CasADi's interpreter."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    outs = [ca.fmax(x, y), ca.fmin(x, y), ca.logic_and(x, y), ca.logic_or(x, y), ca.logic_not(x),
            x < y, x <= y, x == y, x != y, ca.if_else(x, y, -y), ca.sign(x), ca.fabs(x), ca.sqrt(x),
            ca.atan2(x, y), ca.sin(x), ca.cos(y), x / y, ca.floor(x), ca.fmod(x, y), ca.copysign(x, y)]
    f = ca.Function("rrrt_test_special", [x, y], [ca.vertcat(*outs)])
    values = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0, -2.5, 1e-310, 3.0]
    X = np.array([[a, b] for a in values for b in values])
    batch = Batch(f)
    assert kernel.source(f, batch.shared, "x") is not None
    (compiled,) = batch(X[:, 0], X[:, 1])
    batch._lib = None
    (interpreted,) = batch(X[:, 0], X[:, 1])
    np.testing.assert_allclose(compiled, interpreted, rtol=1e-15, atol=0, equal_nan=True)
    np.testing.assert_array_equal(np.signbit(compiled), np.signbit(interpreted))


def test_outputs_into_a_reused_buffer():
    x = ca.SX.sym("x", 2)
    f = ca.Function("rrrt_test_buffer", [x], [ca.sin(x), ca.sumsqr(x)], ["x"], ["s", "n"])
    batch = Batch(f)
    X = np.random.default_rng(5).normal(size=(7, 2))
    fresh = batch(X)
    buffer = np.full(10 * batch.out_size, np.nan)
    for o, c in zip(batch(X, out=buffer), fresh):
        np.testing.assert_array_equal(o, c)
        assert np.shares_memory(o, buffer)
    with pytest.raises(ValueError, match="at least 21 values"):
        batch(X, out=np.empty(20))


def test_scan_feeds_each_sample_the_one_before():
    p, a = ca.SX.sym("p", 2), ca.SX.sym("a")
    f = ca.Function("rrrt_test_scan", [p, a], [ca.vertcat(p[0] * a + p[1], ca.cos(p[1])), ca.sumsqr(p)],
                    ["p0", "a"], ["p", "n"])
    A = np.linspace(0.1, 0.9, 9)
    start = np.array([0.3, -0.2])
    expected_p, expected_n, current = [], [], start
    for a_i in A:
        out_p, out_n = (np.asarray(v).ravel() for v in f(current, a_i))
        expected_p.append(out_p)
        expected_n.append(out_n[0])
        current = out_p
    batch = Batch(f, shared=("p0",), sequential=True)
    for compiled in (True, False):
        if not compiled:
            batch._lib = None
        P, N = batch.scan(start, A)
        np.testing.assert_allclose(P, expected_p, rtol=1e-15)
        np.testing.assert_allclose(N, expected_n, rtol=1e-15)


def test_an_output_subset_rounds_as_the_whole_on_both_paths():
    robot = preset("thesis-dynamics")
    names = output_subset(("power", "f_base"))
    for n in (9, 300):  # the scalar and the vector path
        traj = circle(samples=n)
        args = (traj.p, traj.pd, traj.pdd, parameter_vector(robot), DEFAULT_BRANCH)
        whole = dict(zip(OUTPUT_NAMES, Batch(inverse_dynamics_function(), shared=("params", "branch"))(*args)))
        some = Batch(inverse_dynamics_subset_function(names), shared=("params", "branch"))(*args)
        for name, value in zip(names, some):
            np.testing.assert_array_equal(value, whole[name])
