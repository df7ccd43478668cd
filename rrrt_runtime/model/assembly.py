"""Robot-level CasADi Functions assembled from the generated leg functions, built once per process.

Geometry input `geom` = GEOMETRY, each leg's L1, L2, L3, R, r, phi (Geometry.vector()); per-leg
outputs are rows (leg 1, 2, 3). Angles are the joints' true ones (encoder offsets are the API's).
"""
import operator
from functools import cache, reduce

import casadi as ca
import numpy as np

from rrrt_runtime._generated import dynamics, kinematics
from rrrt_runtime._generated.layout import BRANCH_SHAPE, GEOMETRY, JOINT_COUNT, LEGS

from ..core.tolerances import FK_TOL, REACH_TOL, SINGULAR_TOL
from ..core.types import Symbolic
from .feasibility import above_base
from .robot import LENGTHS, leg_entries, leg_slice


def leg_geometry(geom: Symbolic, k: int) -> Symbolic:
    """[L1, L2, L3_k, R, r, phi_k] from the robot geometry vector, for the generated leg functions."""
    return ca.vertcat(*leg_entries(geom, k))


#: The generated leg builders by name: every leg_* function of the generated modules.
_LEG_BUILDERS = {name: builder for module in (kinematics, dynamics) for name, builder in vars(module).items()
                if name.startswith("leg_")}


@cache
def leg_function(name: str) -> ca.Function:
    """A generated leg Function (e.g. 'leg_ik', 'leg_newton_euler'), built on first use."""
    return _LEG_BUILDERS[name]()


def geometry_scale(geom: Symbolic) -> Symbolic:
    """The sum of each length's largest value over the legs of a geometry vector (CasADi):
    Geometry.scale, summed in the same order, so that computations in units of the robot's size
    round alike everywhere."""
    return reduce(operator.add, [ca.mmax(geom[leg_slice(name)]) for name in LENGTHS])


@cache
def robot_ik() -> ca.Function:
    """(p, geom, branch 2x3: elbow and wrist signs per leg) -> q 3x5 (NaN where unreachable),
    reach 3x2 (sin θ3, cos θ2), status 3x1 per leg (feasibility.LegStatus: 0 unreachable, 1 reachable, 2 singular).

    Classifying here keeps batch IK one pass over the data; NaN inputs are unreachable since
    every comparison with NaN is false.
    """
    p, geom, branch = ca.SX.sym("p", 3), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("branch", *BRANCH_SHAPE)
    qs, reaches, flags = [], [], []
    for k in range(LEGS):
        q, reach = leg_function("leg_ik")(p, leg_geometry(geom, k), branch[:, k])
        s3, c2 = ca.fabs(reach[0]), ca.fabs(reach[1])
        ok = ca.logic_and(s3 <= 1 + REACH_TOL, c2 <= 1 + REACH_TOL)
        singular = ca.logic_and(ok, ca.logic_or(c2 >= 1 - SINGULAR_TOL, s3 >= 1 - SINGULAR_TOL))
        qs.append(q * ca.if_else(ok, 1, float("nan")))  # one select per leg, not per angle: q * 1 is q
        reaches.append(reach)
        flags.append(ok + singular)  # LegStatus: 0, 1 (ok) or 2 (ok and singular)
    return ca.Function("rrrt_robot_ik", [p, geom, branch],
                       [ca.horzcat(*qs).T, ca.horzcat(*reaches).T, ca.vertcat(*flags)],
                       ["p", "geom", "branch"], ["q", "reach", "status"])


@cache
def robot_ik_above_base() -> ca.Function:
    """robot_ik with every leg unreachable (q NaN, status 0) where p3 ≤ 0: below the base is the
    mirror assembly, outside W+ (spec §8). What the batch IK, the public and the exported functions
    give; the workspace grid takes robot_ik itself, to count W+'s closure (p3 ≥ 0)."""
    f = robot_ik()
    p, geom, branch = f.sx_in()
    q, reach, status = f(p, geom, branch)
    above = above_base(p[2])
    q, status = ca.if_else(above, q, np.full((LEGS, JOINT_COUNT), np.nan)), ca.if_else(above, status, ca.DM.zeros(LEGS))
    return ca.Function("rrrt_robot_ik_above_base", [p, geom, branch], [q, reach, status], f.name_in(), f.name_out())


@cache
def robot_ik_batch() -> ca.Function:
    """robot_ik_above_base for batch IK: p in the robot's unit with its size `scale` (p / scale is what
    it sees, divided here rather than in a pass of its own over the poses), and without `reach`:
    batch IK writes only what it returns."""
    f = robot_ik_above_base()
    p, scale, geom, branch = (ca.SX.sym("p", 3), ca.SX.sym("scale"), ca.SX.sym("geom", len(GEOMETRY)),
                              ca.SX.sym("branch", *BRANCH_SHAPE))
    q, _, status = f(p / scale, geom, branch)
    return ca.Function("rrrt_robot_ik_batch", [p, scale, geom, branch], [q, status],
                       ["p", "scale", "geom", "branch"], ["q", "status"])


@cache
def robot_fk_constraint() -> ca.Function:
    """(p, theta1 (3), geom, wrist (3)) -> (F (3), dF/dp (3x3), dF/dtheta1 (3)): F(p, θ1) = 0 per leg."""
    p, theta1, geom, wrist = ca.SX.sym("p", 3), ca.SX.sym("theta1", LEGS), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("wrist", LEGS)
    rows = [leg_function("leg_fk_constraint")(p, theta1[k], leg_geometry(geom, k), wrist[k]) for k in range(LEGS)]
    F, dF_dp, dF_dt = (ca.vertcat(*(row[i] for row in rows)) for i in range(3))
    return ca.Function("rrrt_robot_fk_constraint", [p, theta1, geom, wrist], [F, dF_dp, dF_dt],
                       ["p", "theta1", "geom", "wrist"], ["F", "dF_dp", "dF_dtheta1"])


@cache
def robot_fk_residual() -> ca.Function:
    """(p, cs (6): cos θ1, sin θ1 of legs 1..3, geom, wrist (3)) -> (F (3), dF/dp (3x3)): the FK
    constraint with θ1's cosines and sines given, so that Newton in p computes them once."""
    p, cs, geom, wrist = ca.SX.sym("p", 3), ca.SX.sym("cs", 2 * LEGS), ca.SX.sym("geom", len(GEOMETRY)), ca.SX.sym("wrist", LEGS)
    rows = [leg_function("leg_fk_residual")(p, cs[2 * k:2 * k + 2], leg_geometry(geom, k), wrist[k]) for k in range(LEGS)]
    F, dF_dp = (ca.vertcat(*(row[i] for row in rows)) for i in range(2))
    return ca.Function("rrrt_robot_fk_residual", [p, cs, geom, wrist], [F, dF_dp], ["p", "cs", "geom", "wrist"],
                       ["F", "dF_dp"])


def cos_sin(theta1: Symbolic) -> Symbolic:
    """robot_fk_residual's cs of θ1 (3)."""
    return ca.vertcat(*(e for k in range(LEGS) for e in (ca.cos(theta1[k]), ca.sin(theta1[k]))))


@cache
def robot_jacobian() -> ca.Function:
    """(p, theta1, geom, wrist) -> J (3x3) with θ̇1 = J ṗ, from implicit differentiation of F = 0."""
    p, theta1, geom, wrist = (ca.SX.sym(n, s) for n, s in (("p", 3), ("theta1", LEGS), ("geom", len(GEOMETRY)), ("wrist", LEGS)))
    _, dF_dp, dF_dt = robot_fk_constraint()(p, theta1, geom, wrist)
    J = -ca.diag(1 / dF_dt) @ dF_dp
    return ca.Function("rrrt_robot_jacobian", [p, theta1, geom, wrist], [J],
                       ["p", "theta1", "geom", "wrist"], ["J"])


@cache
def fk_newton(steps: int) -> ca.Function:
    """`steps` plain Newton steps on F(p, θ1) = 0 from p0; also returns F at the result."""
    p0, theta1, geom, wrist = (ca.SX.sym(n, s) for n, s in (("p0", 3), ("theta1", LEGS), ("geom", len(GEOMETRY)), ("wrist", LEGS)))
    p = p0
    for _ in range(steps):
        F, dF_dp, _ = robot_fk_constraint()(p, theta1, geom, wrist)
        p = p - ca.solve(dF_dp, F)
    F, _, _ = robot_fk_constraint()(p, theta1, geom, wrist)
    return ca.Function(f"rrrt_fk_newton{steps}", [p0, theta1, geom, wrist], [p, F],
                       ["p0", "theta1", "geom", "wrist"], ["p", "F"])


def fk_residual(F: Symbolic) -> Symbolic:
    """max |F_k|, +inf where F is undefined (|y_k| > L3): C's fmax would ignore a NaN, so an
    undefined F is caught first (NaN < inf is false)."""
    defined = ca.fabs(F[0]) + ca.fabs(F[1]) + ca.fabs(F[2]) < ca.inf
    return ca.if_else(defined, ca.mmax(ca.fabs(F)), ca.inf)


def _newton_direction(p: ca.SX, cs: ca.SX, geom: ca.SX, wrist: ca.SX) -> ca.SX:
    """The Newton step -dF/dp⁻¹ F at p. Where dF/dp is exactly singular or not finite, non-finite
    entries count as 0 (NaN) or ±DBL_MAX and 1e-12 is added to its diagonal, so that it exists."""
    F, J = robot_fk_residual()(p, cs, geom, wrist)
    big = float(np.finfo(float).max)
    finite = ca.logic_and(J == J, ca.fabs(J) < ca.inf)
    J_finite = ca.if_else(finite, J, ca.if_else(J == J, ca.sign(J) * big, 0))
    all_finite = finite[0]
    for e in range(1, 9):
        all_finite = ca.logic_and(all_finite, finite[e])
    bad = ca.logic_or(ca.logic_not(all_finite), ca.det(J_finite) == 0)
    return -ca.solve(J_finite + ca.if_else(bad, 1e-12, 0) * ca.SX.eye(3), ca.if_else(F == F, F, 0))


#: fk_step tries its step lengths 2^-k in groups of k starting at these, each only where the longer
#: ones all failed (measured: 10 % faster over forward_kinematics_all's starts than (1, 4)).
FK_STEP_GROUPS = (1, 4, 8, 16)


#: Size of c in fk_step: cos θ1, sin θ1 of each leg, geom, wrist (one per leg), max_iter.
_FK_C = 2 * LEGS + len(GEOMETRY) + LEGS + 1


def _fk_symbols() -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """x = (p, r, iterations, more) and c = (cs, geom, wrist, max_iter) of an FK step, with c's parts."""
    x, cs, geom, wrist, max_iter = (ca.SX.sym(n, k) for n, k in (("x", 6), ("cs", 2 * LEGS), ("geom", len(GEOMETRY)),
                                                                  ("wrist", LEGS), ("max_iter", 1)))
    return x, ca.vertcat(cs, geom, wrist, max_iter), cs, geom, wrist, max_iter


@cache
def _fk_direction() -> ca.Function:
    x, c, cs, geom, wrist, _ = _fk_symbols()
    return ca.Function("rrrt_fk_direction", [x, c], [_newton_direction(x[:3], cs, geom, wrist)])


@cache
def _fk_lengths(first: int, end: int) -> ca.Function:
    """(x, c, Newton step) -> (some length lowered r, the state after the longest that did): the
    lengths 2^-k, k = first .. end - 1; one more iteration; `more` while the step moved, r > FK_TOL
    and iterations < max_iter."""
    x, c, cs, geom, wrist, max_iter = _fk_symbols()
    step = ca.SX.sym("step", 3)
    p, r, iters = x[:3], x[3], x[4] + 1
    constraint = robot_fk_residual()
    best, best_r, moved = p, r, ca.SX(0)
    for k in range(first, end)[::-1]:  # shortest first, so the longest better one wins
        trial = p + 0.5 ** k * step
        trial_r = fk_residual(constraint(trial, cs, geom, wrist)[0])
        better = trial_r < r
        best, best_r = ca.if_else(better, trial, best), ca.if_else(better, trial_r, best_r)
        moved = ca.logic_or(moved, better)
    more = ca.logic_and(ca.logic_and(moved, best_r > FK_TOL), iters < max_iter)
    outs = ca.cse([moved, ca.vertcat(best, best_r, iters, more)])  # the trials share the geometry terms
    return ca.Function(f"rrrt_fk_lengths{first}_{end - 1}", [x, c, step], outs)


@cache
def fk_step(halvings: int) -> ca.Function:
    """One damped Newton step on F(p, θ1) = 0 in units of the robot's size (geom / its scale), as
    an MX Function of x = (p, r, iterations, more) and c = (cs, geom, wrist, max_iter), r =
    fk_residual at p: the longest of 1, 1/2, ..., 2^-(halvings - 1) times the Newton step that
    lowers r, none if no length does; one more iteration; `more` while the step moved, r > FK_TOL
    and iterations < max_iter. The lengths are tried by groups (FK_STEP_GROUPS: 1, then 1/2 to
    1/8, ...), a group only where the longer ones all failed (Function.conditional)."""
    bounds = [b for b in FK_STEP_GROUPS if b < halvings]
    groups = [_fk_lengths(a, b) for a, b in zip([0, *bounds], [*bounds, halvings])]
    xm, cm, sm, after = ca.MX.sym("x", 6), ca.MX.sym("c", _FK_C), ca.MX.sym("step", 3), ca.MX.sym("after", 6)
    take = ca.Function("rrrt_fk_take", [xm, cm, sm, after], [after])
    rest = ca.Function("rrrt_fk_rest", [xm, cm, sm, after], [groups[-1](xm, cm, sm)[1]])
    for g in groups[-2::-1]:  # from the shortest lengths back to the full step
        ok, after_g = g(xm, cm, sm)
        choose = ca.Function.conditional(f"{g.name()}_or_shorter", [rest], take)
        rest = ca.Function(f"{g.name()}_first", [xm, cm, sm, after], [choose(ok, xm, cm, sm, after_g)])
    return ca.Function(f"rrrt_fk_step{halvings}", [xm, cm], [rest(xm, cm, _fk_direction()(xm, cm), xm)],
                       ["x", "c"], ["x_next"])


@cache
def fk_step_unrolled(halvings: int) -> ca.Function:
    """fk_step as one SX Function, every length evaluated (no branch; for code that must be straight:
    the C export unrolls it), and x unchanged where its `more` is not set."""
    x, c, *_ = _fk_symbols()
    _, after = _fk_lengths(0, halvings)(x, c, _fk_direction()(x, c))
    return ca.Function(f"rrrt_fk_step{halvings}_unrolled", [x, c], [ca.if_else(x[5], after, x)], ["x", "c"],
                       ["x_next"])


def fk_state(p0: ca.SX, theta1: ca.SX, geom: ca.SX, wrist: ca.SX | ca.DM, max_iter: ca.SX | int, pull: bool = True
             ) -> tuple[ca.SX, ca.SX]:
    """(x, c) of fk_step at a start p0 (SX), pulled in as _fk_start does (unless not `pull`: then a
    start where F is undefined has r = inf and is not moved)."""
    cs = cos_sin(theta1)
    if pull:
        p, r = _fk_start(p0, cs, geom, wrist)
    else:
        p, r = p0, fk_residual(robot_fk_residual()(p0, cs, geom, wrist)[0])
    return ca.vertcat(p, r, 0, ca.logic_and(r > FK_TOL, max_iter >= 1)), ca.vertcat(cs, geom, wrist, max_iter)


def fk_iterate(step: ca.Function, budget: int) -> ca.Function:
    """`step` (fk_step) repeated up to `budget` times while x's `more` is set: nested folds of FK_FOLD,
    a finished inner fold skipped whole, so that after convergence at most 2 FK_FOLD branches are left."""
    x = ca.MX.sym("x", 6)
    idle = ca.Function("rrrt_fk_idle", [x, ca.MX.sym("c", _FK_C)], [x])
    loop, size = step, 1
    while size < budget:
        xm, cm = ca.MX.sym("x", 6), ca.MX.sym("c", _FK_C)
        choose = ca.Function.conditional(f"rrrt_fk_if{size}", [idle], loop)
        folded = ca.Function(f"rrrt_fk_choose{size}", [xm, cm], [choose(xm[5], xm, cm)]).fold(FK_FOLD)
        loop = ca.Function(f"rrrt_fk_loop{size}", [xm, cm], [folded(xm, ca.repmat(cm, 1, FK_FOLD))])
        size *= FK_FOLD
    return loop


#: Step lengths the runtime's FK tries per Newton step: 1, 1/2, ..., 2^-30.
FK_HALVINGS = 31
#: Iterations per fold in fk_solve.
FK_FOLD = 10


def _fk_start(p0: ca.SX, cs: ca.SX, geom: ca.SX, wrist: ca.SX | ca.DM) -> list[ca.SX]:
    """The start, pulled towards the z axis where F is undefined there (|y_k| >= L3): the first of
    the shrink factors 0.9, 0.8, ..., 0 (of x and y) where F is defined, which 0 always is."""
    constraint = robot_fk_residual()
    start = p0 * ca.DM([0.9, 0.9, 1])  # where no factor helps, as kinematics did before
    for shrink in np.linspace(0.9, 0.0, 10)[::-1]:  # last first, so the first defined one wins
        trial = p0 * ca.DM([shrink, shrink, 1])
        start = ca.if_else(fk_residual(constraint(trial, cs, geom, wrist)[0]) < ca.inf, trial, start)
    r0 = fk_residual(constraint(p0, cs, geom, wrist)[0])
    p = ca.if_else(r0 < ca.inf, p0, start)
    return ca.cse([p, fk_residual(constraint(p, cs, geom, wrist)[0])])  # the trials share the geometry terms


def fk_measures(p: ca.SX, theta1: ca.SX, geom: ca.SX, wrist: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(direct, inverse) unit-free singularity measures (kinematics.FKSolution) at a solution p, in
    units of the robot's size; 0 where a gradient is zero or not finite (no direction at all)."""
    _, dF_dp, dF_dt = robot_fk_constraint()(p, theta1, geom, wrist)
    norms = ca.sqrt(ca.sum2(dF_dp ** 2))
    direct = ca.fabs(ca.det(dF_dp / ca.repmat(norms, 1, 3)))
    ratios = ca.fabs(dF_dt) / (geom[leg_slice("L1")] * norms)
    # Any NaN makes the measure 0, as NumPy's min would propagate it (C's fmin would not).
    defined = ca.logic_and(ca.logic_and(ratios[0] == ratios[0], ratios[1] == ratios[1]), ratios[2] == ratios[2])
    inverse = ca.if_else(defined, ca.fmin(ca.fmin(ratios[0], ratios[1]), ratios[2]), 0)
    return ca.if_else(direct == direct, direct, 0), inverse


@cache
def fk_solve(budget: int) -> ca.Function:
    """Damped Newton to convergence, in one compiled call: (p0, theta1, geom, wrist, max_iter) ->
    (p, residual, iterations, direct, inverse), in units of the robot's size.

    From the start (_fk_start), up to min(max_iter, budget) fk_step(FK_HALVINGS) steps while the
    residual is above FK_TOL, stopping early where no step lowers it (stalled); iterations counts
    the steps tried; the measures are fk_measures at the result.
    """
    p0, theta1, geom, wrist, max_iter = (ca.SX.sym(n, k) for n, k in (("p0", 3), ("theta1", LEGS), ("geom", len(GEOMETRY)),
                                                                      ("wrist", LEGS), ("max_iter", 1)))
    start = ca.Function("rrrt_fk_start", [p0, theta1, geom, wrist, max_iter],
                        list(fk_state(p0, theta1, geom, wrist, max_iter)))
    x = ca.SX.sym("x", 6)
    finish = ca.Function("rrrt_fk_finish", [x, theta1, geom, wrist],
                         [x[:3], x[3], x[4], *fk_measures(x[:3], theta1, geom, wrist)])
    inputs = [ca.MX.sym(n, k) for n, k in (("p0", 3), ("theta1", LEGS), ("geom", len(GEOMETRY)), ("wrist", LEGS), ("max_iter", 1))]
    final = fk_iterate(fk_step(FK_HALVINGS), budget)(*start(*inputs))
    return ca.Function(f"rrrt_fk_solve{budget}", inputs, finish(final, *inputs[1:4]),  # type: ignore[call-overload]  # a tuple of outputs (the stubs: one)
                       ["p0", "theta1", "geom", "wrist", "max_iter"],
                       ["p", "residual", "iterations", "direct", "inverse"])
