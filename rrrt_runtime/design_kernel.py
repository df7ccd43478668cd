"""IPOPT on the design NLP through a compiled design kernel: optimize(..., compiled=True).

The kernel is a design problem's per-sample part: at one sample, every per-sample constraint piece
and every piece of the metric's terms, with their exact gradients and Hessians in the design
parameters (SX, forward mode), compiled into one vectorised C loop over the samples (batch.Batch,
quick) and cached like every batch evaluator: once per problem structure (robot, design
parameters, margins, metric), whatever the trajectories. One call per IPOPT iterate gives all
that IPOPT asks for there.

It also allows a smaller NLP with the same optimum. A term of the metric (the max of its pieces)
enters the objective as its largest piece at each iterate: exact wherever the metric is smooth.
Only a term whose pieces IPOPT's iterates keep crossing (a kink at the optimum) gets an epigraph
slack, in a next round from where the iterates stopped. A constraint enters only at the samples
where its linearisation brings it near active in a trust box around the start. At IPOPT's
solution every constraint left out must hold; otherwise those join and IPOPT goes on from there.
The point returned is so a KKT point of the full epigraph NLP (optimize._nlp): what was left out
is inactive there, with zero multipliers, and a term entering as its largest piece p has the
multiplier w on p's epigraph row and 0 on the others' (a KKT point even where pieces tie).
"""
import time

import casadi as ca
import numpy as np

from . import defaults
from .batch import Batch
from .energy import ZERO
from .errors import InputError
from .objectives import Energy
from .tolerances import FEASIBILITY_TOL

#: A scan through the values kernel runs this many samples (designs x trajectory samples) a call.
SCAN_CHUNK_SAMPLES = 20000


def check(problem):
    """Refuse a problem the kernel cannot serve: it takes an energy metric along trajectories and
    constraints whose samples are independent (objectives: per_sample)."""
    others = [piece.describe() for piece in problem.constraint_pieces if not getattr(piece, "per_sample", False)]
    if not isinstance(problem.objective, Energy) or not problem.trajectories or others:
        what = (f"these constraints are not per sample: {'; '.join(others)}" if others else
                f"its metric '{problem.metric}' is not an energy along trajectories")
        raise InputError(f"a compiled design kernel serves energy metrics along trajectories with per-sample "
                         f"constraints (reach, condition number, parallel clearance, torque bound); {what}: "
                         "solve it without compiled=True (--compiled)")


class DesignKernel:
    """The compiled per-sample part of a design problem, evaluated over all its samples; `design`
    is optimize.Design (passed in: optimize imports this module)."""

    def __init__(self, problem, design, progress=None):
        check(problem)
        n = len(problem.parameters)
        x = ca.SX.sym("x", n)
        sample = [ca.SX.sym(name, 3) for name in ("p", "pd", "pdd")]
        d = design(problem, x, sample=[s.T for s in sample])
        values, scales = [], []
        for piece in problem.constraint_pieces:
            for _, g, scale in piece.blocks(d):
                values.append(ca.vec(g))
                scales += [scale] * g.numel()
        #: rows of y that are constraints g ≤ 0, and what counts as near for each
        self.scales = np.array(scales, dtype=float)
        pieces = problem.objective.pieces(d)
        #: the row of y that is 0 (ZERO pieces), after the constraints and the non-ZERO pieces
        self.zero_row = len(scales) + sum(piece is not ZERO for term in pieces for piece in term)
        # Per term its pieces' rows in y, padded with its first piece (a max it does not change).
        terms, rows = [], len(scales)
        for term in pieces:
            terms.append([])
            for piece in term:
                terms[-1].append(self.zero_row if piece is ZERO else rows)
                if piece is not ZERO:
                    values.append(piece)
                    rows += 1
        longest = max(len(t) for t in terms)
        self.terms = np.array([t + t[:1] * (longest - len(t)) for t in terms])
        y = ca.vertcat(*values, ca.SX(1, 1))
        jac = ca.jacobian(y, x)
        hess = ca.horzcat(*[ca.jacobian(jac[:, i], x[i:]) for i in range(n)])  # pairs (i, j ≥ i)
        #: the Hessian's columns: the (i, j ≥ i) pairs, row by row
        self.pairs = [(i, j) for i in range(n) for j in range(i, n)]
        f = ca.Function("rrrt_design_kernel", [*sample, x], [ca.densify(y), ca.densify(jac), ca.densify(hess)],
                        ["p", "pd", "pdd", "x"], ["y", "jac", "hess"])
        # A build takes seconds to tens of seconds, once per problem structure.
        self.batch = Batch(f, shared=("x",), quick=True, progress=progress)
        # y alone, a design per sample: a scan's designs in one call.
        self.values = Batch(ca.Function("rrrt_design_values", [*sample, x], [ca.densify(y)],
                                        ["p", "pd", "pdd", "x"], ["y"]), quick=True, progress=progress)
        self.p, self.pd, self.pdd, self.w = problem.samples
        self.n, self.m = n, self.zero_row + 1
        self._last = None

    def at(self, x):
        """(y (N x m), jac (N x m x n), hess (N x m x pairs)) at design x, one kernel call (kept for the last x)."""
        x = np.array(x, dtype=float).ravel()
        if self._last is None or self._last[0] != x.tobytes():
            y, jac, hess = self.batch(self.p, self.pd, self.pdd, x)
            N = len(self.p)
            self._last = (x.tobytes(), y.reshape(N, self.m), jac.reshape(N, self.m, self.n),
                          hess.reshape(N, self.m, len(self.pairs)))
        return self._last[1:]

    def energies(self, designs, progress=None):
        """The exact metric at each of `designs` (rows), +inf where one is infeasible: every constraint
        and every piece finite, every g ≤ FEASIBILITY_TOL (as optimize.evaluate decides)."""
        designs = np.atleast_2d(np.asarray(designs, dtype=float))
        N, c, out = len(self.p), len(self.scales), np.empty(len(designs))
        chunk = max(1, SCAN_CHUNK_SAMPLES // N)
        for start in range(0, len(designs), chunk):
            X = designs[start:start + chunk]
            tiled = [np.tile(a, (len(X), 1)) for a in (self.p, self.pd, self.pdd)]
            y, = self.values(*tiled, np.repeat(X, N, axis=0))
            y = y.reshape(len(X) * N, self.m)
            energy = self.piece_values(y).max(axis=2).sum(axis=1).reshape(len(X), N) @ self.w
            y = y.reshape(len(X), N, self.m)
            feasible = np.all(np.isfinite(y), axis=(1, 2)) & np.all(y[:, :, :c] <= FEASIBILITY_TOL, axis=(1, 2))
            out[start:start + len(X)] = np.where(feasible, energy, np.inf)
            if progress:
                progress(start + len(X), len(designs), f"scan {np.round(X[-1], 6).tolist()}")
        return out

    def piece_values(self, y):
        """Every term's pieces at every sample (N x terms x pieces) from y, or with their gradients
        (N x terms x pieces x n) from jac."""
        return y[:, self.terms]


class _Callback(ca.Callback):
    """A CasADi Function whose outputs' nonzeros `fn(*input nonzeros)` writes (NumPy views of CasADi's
    own buffers: no DM on the way), for IPOPT's oracle."""

    def __init__(self, name, sparsity_in, sparsity_out, fn):
        ca.Callback.__init__(self)
        self._in, self._out, self._fn = sparsity_in, sparsity_out, fn
        self.construct(name, {})

    def get_n_in(self):
        return len(self._in)

    def get_n_out(self):
        return len(self._out)

    def get_sparsity_in(self, i):
        return self._in[i]

    def get_sparsity_out(self, i):
        return self._out[i]

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        # A NULL input is all zeros; a NULL output is one the caller does not want.
        outputs = self._fn(*(np.zeros(sp.nnz()) if a is None else np.frombuffer(a, dtype=float)
                             for a, sp in zip(arg, self._in)))
        for buffer, values in zip(res, outputs):
            if buffer is not None:
                np.frombuffer(buffer, dtype=float)[:] = values
        return 0


def _pattern(nrow, ncol, rows, cols):
    """The sparsity with entries (rows, cols), and where each entry goes among its nonzeros."""
    sp = ca.Sparsity.triplet(nrow, ncol, rows.tolist(), cols.tolist())
    return sp, np.searchsorted(np.asarray(sp.find()), rows + cols * nrow)


class _Oracle:
    """IPOPT's view of the smaller NLP with room for `n_constraints` constraints and `n_slacks` slack
    terms. Which fill the slots changes between solves (select), so that one nlpsol (per kind of
    start) serves every round and start that fits: an empty slot is the constraint 0 − 1 ≤ 0 (the
    zero row of y), with a slack fixed at 0. Terms without a slack enter as their largest piece at each
    iterate. Rows of y are taken flat (sample × m + row), so that y, jac and hess share the indices."""

    def __init__(self, kernel, n_constraints, n_slacks):
        self.kernel, self.capacity = kernel, (n_constraints, n_slacks)
        n, pieces = kernel.n, kernel.terms.shape[1]
        self.nz, self.ng = n + n_slacks, n_constraints + n_slacks * pieces
        #: each epigraph row's slot (piece − s ≤ 0, one row per piece of a slack term)
        self.ej = np.repeat(np.arange(n_slacks), pieces)
        rows = np.concatenate([np.repeat(np.arange(self.ng), n), n_constraints + np.arange(len(self.ej))])
        cols = np.concatenate([np.tile(np.arange(n), self.ng), n + self.ej])
        self.jac_sp, self.jac_order = _pattern(self.ng, self.nz, rows, cols)
        self.hess_sp, self.hess_order = _pattern(self.nz, self.nz, *(np.array(a) for a in zip(*kernel.pairs)))
        self._solvers = {}

    def fits(self, constraints, slack):
        return constraints.sum() <= self.capacity[0] and slack.sum() <= self.capacity[1]

    def select(self, constraints, slack, deadline):
        """Fill the slots with `constraints` (N x c) and the `slack` terms (N x terms), for a solve that
        stops at `deadline`: -> the slacks' lower and upper bounds."""
        kernel, (nc, ns), m = self.kernel, self.capacity, self.kernel.m
        ck, cr = np.nonzero(constraints)
        sk, st = np.nonzero(slack)
        c_used, s_used = np.arange(nc) < len(ck), np.arange(ns) < len(sk)
        self.c_index = np.where(c_used, np.pad(ck * m + cr, (0, nc - len(ck))), kernel.zero_row)
        self.sk, self.st = np.pad(sk, (0, ns - len(sk))), np.pad(st, (0, ns - len(sk)))
        pieces = kernel.terms[self.st]  # slots x pieces
        earlier = np.tril(np.ones((pieces.shape[1],) * 2, dtype=bool), -1)
        repeated = ((pieces[:, :, None] == pieces[:, None, :]) & earlier).any(axis=2)
        e_used = (s_used[:, None] & (pieces != kernel.zero_row) & ~repeated).ravel()
        self.e_index = np.where(e_used, (self.sk[:, None] * m + pieces).ravel(), kernel.zero_row)
        self.e_slack = 1.0 * e_used  # the epigraph rows' coefficient of their slack
        self.c_empty, self.e_empty = 1.0 * ~c_used, 1.0 * ~e_used
        self.sw = np.where(s_used, kernel.w[self.sk], 0.0)
        fk, ft = np.nonzero(~slack)
        self.fw, self.f_index = kernel.w[fk], fk[:, None] * m + kernel.terms[ft]
        self._chosen_at = None, None
        #: per entering term (fk, ft), how often its largest piece changed between IPOPT's iterates
        self.fk_ft, self.flips, self._last_chosen = (fk, ft), np.zeros(len(fk), dtype=int), None
        self.deadline, self.stop = deadline, None
        lbs = np.where(s_used & (pieces == kernel.zero_row).any(axis=1), 0.0, -np.inf)  # s ≥ max(..., 0)
        lbs[~s_used] = 0.0
        ubs = np.where(s_used, np.inf, 0.0)
        return lbs, ubs

    def _at(self, z):
        """y, jac, hess at z's design, flat (rows: sample × m + row), and the entering terms' largest
        pieces there (flat rows; kept for the last y)."""
        k = self.kernel
        y, jac, hess = k.at(z[:k.n])
        if self._chosen_at[0] is not y:
            flat = y.reshape(-1)
            largest = np.argmax(flat[self.f_index], axis=1)
            self._chosen_at = y, self.f_index[np.arange(len(largest)), largest]
        return y.reshape(-1), jac.reshape(-1, k.n), hess.reshape(-1, len(k.pairs)), self._chosen_at[1]

    def iterate(self, z):
        """At each IPOPT iterate: stop IPOPT (a nonzero return) past the deadline, or once some term's
        largest piece has changed KERNEL_FLIPS times: its iterates cross a kink."""
        chosen = self._at(z)[3]
        if self._last_chosen is not None:
            self.flips += chosen != self._last_chosen
        self._last_chosen = chosen
        if time.perf_counter() > self.deadline:
            self.stop = "deadline"
        elif self.flips.max(initial=0) >= defaults.KERNEL_FLIPS:
            self.stop = "kink"
        return float(self.stop is not None)

    def objective(self, z):
        y, _, _, chosen = self._at(z)
        return self.fw @ y[chosen] + self.sw @ z[self.kernel.n:]

    def gradient(self, z):
        _, jac, _, chosen = self._at(z)
        return np.concatenate([self.fw @ jac[chosen], self.sw])

    def constraints(self, z):
        y, _, _, _ = self._at(z)
        return np.concatenate([y[self.c_index] - self.c_empty,
                               y[self.e_index] - self.e_slack * z[self.kernel.n + self.ej] - self.e_empty])

    def jacobian(self, z):
        _, jac, _, _ = self._at(z)
        nz = np.empty(self.jac_sp.nnz())
        nz[self.jac_order] = np.concatenate([jac[self.c_index].ravel(), jac[self.e_index].ravel(), -self.e_slack])
        return nz

    def hessian(self, z, lam_f, lam_g):
        _, _, hess, chosen = self._at(z)
        nc = self.capacity[0]
        nz = np.empty(self.hess_sp.nnz())
        nz[self.hess_order] = (lam_f[0] * (self.fw @ hess[chosen]) + lam_g[:nc] @ hess[self.c_index]
                               + lam_g[nc:] @ hess[self.e_index])
        return nz

    def solver(self, options, warm):
        """IPOPT on this NLP with the callbacks as its oracle, built once per kind of start: `warm`
        (next to the solution: no need to climb from μ = 0.1) or not."""
        if warm not in self._solvers:
            if warm:
                options = {**options, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                           "ipopt.mu_strategy": "monotone"}
            dense = ca.Sparsity.dense
            z, p, lf, lg = dense(self.nz, 1), dense(0, 1), dense(1, 1), dense(self.ng, 1)
            outputs = {"x": z, "f": lf, "g": lg, "lam_x": z, "lam_g": lg}
            callbacks = [
                _Callback("rrrt_kernel_f", [z], [lf], lambda z: [self.objective(z)]),
                _Callback("rrrt_kernel_g", [z], [lg], lambda z: [self.constraints(z)]),
                _Callback("rrrt_kernel_grad_f", [z, p], [lf, z], lambda z, _: [self.objective(z), self.gradient(z)]),
                _Callback("rrrt_kernel_jac_g", [z, p], [lg, self.jac_sp],
                          lambda z, _: [self.constraints(z), self.jacobian(z)]),
                _Callback("rrrt_kernel_hess_l", [z, p, lf, lg], [self.hess_sp],
                          lambda z, _, lam_f, lam_g: [self.hessian(z, lam_f, lam_g)]),
                _Callback("rrrt_kernel_iterate", [outputs.get(name, dense(0, 1)) for name in ca.nlpsol_out()], [lf],
                          lambda z, *_: [self.iterate(z)]),
            ]
            f, g, grad_f, jac_g, hess_l, iterate = callbacks
            Z = ca.MX.sym("z", self.nz)
            solver = ca.nlpsol("rrrt_design_kernel", "ipopt", {"x": Z, "f": f(Z), "g": g(Z)},
                               {**options, "grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_l,
                                "iteration_callback": iterate, "calc_lam_p": False, "calc_lam_x": False,
                                "no_nlp_grad": True})
            self._solvers[warm] = solver, callbacks  # the callbacks live as long as the solver
        return self._solvers[warm][0]


class KernelSolve:
    """IPOPT through `kernel` on the smaller NLP, from one start to a verified KKT point of the full one."""

    def __init__(self, problem, kernel, options):
        self.kernel, self.options = kernel, options
        #: the exact metric at designs (rows), +inf where infeasible: the values kernel, in one call
        self.energies = kernel.energies
        self.lower, self.upper = np.asarray(problem.lower, dtype=float), np.asarray(problem.upper, dtype=float)
        self._oracle = None

    def _oracle_for(self, constraints, slack):
        """An oracle with room for `constraints` and `slack`: the last one if it fits, else a larger one."""
        if self._oracle is None or not self._oracle.fits(constraints, slack):
            room = self._oracle.capacity if self._oracle else (0, 0)
            self._oracle = _Oracle(self.kernel, *(max(int(need), 2 * had, defaults.KERNEL_MIN_SLOTS)
                                                  for need, had in ((constraints.sum(), room[0]),
                                                                    (slack.sum(), room[1]))))
        return self._oracle

    def run(self, x0, deadline):
        """x0 -> (x, IPOPT's status, success, iterations (all rounds), NLP objective)."""
        kernel = self.kernel
        y, jac, _ = kernel.at(x0)
        constraints = self._near_active(y, jac, np.zeros((len(y), len(kernel.scales)), dtype=bool))
        start = kernel.piece_values(y), kernel.piece_values(jac)
        slack = np.zeros(start[0].shape[:2], dtype=bool)
        x, iterations = np.asarray(x0, dtype=float), 0
        for round_ in range(defaults.KERNEL_MAX_ROUNDS):
            oracle = self._oracle_for(constraints, slack)
            lbs, ubs = oracle.select(constraints, slack, deadline)
            solver = oracle.solver(self.options, warm=round_ > 0)
            s0 = np.where(ubs == 0, 0.0, self._slack_start(oracle, kernel.piece_values(kernel.at(x)[0])))
            sol = solver(x0=np.concatenate([x, s0]), lbx=np.concatenate([self.lower, lbs]),
                         ubx=np.concatenate([self.upper, ubs]), ubg=0.0)
            stats = solver.stats()
            iterations += int(stats["iter_count"])
            z = np.asarray(sol["x"]).ravel()
            if oracle.stop == "deadline":
                return z[:kernel.n], "Maximum_WallTime_Exceeded", False, iterations, float(sol["f"])
            if oracle.stop == "kink":  # the iterates cross kinks: those terms get slacks
                x = z[:kernel.n]
                slack = slack.copy()
                slack[oracle.fk_ft] |= oracle.flips >= defaults.KERNEL_FLIPS
                continue
            if not stats["success"]:
                if slack.any() or time.perf_counter() >= deadline:
                    return z[:kernel.n], stats["return_status"], False, iterations, float(sol["f"])
                # The kinks of the terms may have stalled it: again from x0, with slacks for the terms
                # whose largest piece may change in the trust box.
                x, slack = np.asarray(x0, dtype=float), self._unclear(*start)
                continue
            x = z[:kernel.n]
            y, jac, _ = kernel.at(x)
            violated = (y[:, :len(kernel.scales)] > FEASIBILITY_TOL) & ~constraints
            if not violated.any():
                return x, stats["return_status"], True, iterations, float(sol["f"])
            constraints = self._near_active(y, jac, constraints | violated)
        return x, "design kernel: the NLP's active set kept changing", False, iterations, float(sol["f"])

    def _near_active(self, y, jac, constraints):
        """`constraints` with every sample's constraint added that its linearisation brings within
        NEAR_ACTIVE of its scale of active somewhere in the trust box around the design, unless
        the same constraint at another sample stays above it there (it holds if that one does)."""
        c, box = len(self.kernel.scales), defaults.KERNEL_TRUST * (self.upper - self.lower)
        g, dg = y[:, :c], jac[:, :c]
        near = g + np.abs(dg) @ box > -defaults.KERNEL_NEAR_ACTIVE * self.kernel.scales
        peak = np.argmax(g, axis=0)[None]
        overtakes = g - np.take_along_axis(g, peak, 0) + np.abs(dg - np.take_along_axis(dg, peak[..., None], 0)) @ box >= 0
        return constraints | (near & overtakes)

    @staticmethod
    def _term_scale(values):
        """Per term, the largest magnitude of its pieces over the samples (1 if all are zero)."""
        scale = np.max(np.abs(values), axis=(0, 2))
        return np.where(scale > 0, scale, 1.0)

    def _unclear(self, values, gradients):
        """Terms whose largest piece another may overtake in the trust box around the design, as their
        linearisations predict, unless the two agree with their gradients too (a drive at rest: P = 0
        in every design); values: N x terms x pieces, gradients: N x terms x pieces x n."""
        top = np.argmax(values, axis=2)[:, :, None]
        gap = np.take_along_axis(values, top, 2) - values  # ≥ 0
        closing = np.abs(np.take_along_axis(gradients, top[..., None], 2) - gradients)
        reach = closing @ (defaults.KERNEL_TRUST * (self.upper - self.lower))
        others = ~((gap == 0) & np.all(closing == 0, axis=-1))
        return np.any(others & (gap <= reach), axis=2)

    def _slack_start(self, oracle, values):
        """The slots' slacks strictly above their pieces (as Energy's start): the largest piece, pushed in."""
        push = defaults.KERNEL_SLACK_PUSH * self._term_scale(values)
        return values.max(axis=2)[oracle.sk, oracle.st] + push[oracle.st]
