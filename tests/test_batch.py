"""The compiled batch evaluator against CasADi's own evaluation, and its interpreter fallback."""
import casadi as ca
import numpy as np

from rrrt_runtime import model, preset
from rrrt_runtime.batch import Batch
from rrrt_runtime.dynamics import DEFAULT_BRANCH, inverse_dynamics_function, parameter_vector
from rrrt_runtime.trajectory import circle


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
    P = np.array([[60.0, 60.0, 300.0], [0.0, 0.0, 900.0], [np.nan, 0.0, 300.0]])
    batch = Batch(model.robot_ik_batch(), shared=("scale", "geom", "branch"))
    q1, s1 = batch(P, 1.0, robot.geometry.vector(), DEFAULT_BRANCH)
    batch._lib = None
    q2, s2 = batch(P, 1.0, robot.geometry.vector(), DEFAULT_BRANCH)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_allclose(q1, q2, rtol=1e-15, equal_nan=True)
    assert s1.tolist() == [[1, 1, 1], [0, 0, 0], [0, 0, 0]]
