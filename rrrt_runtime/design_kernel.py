"""IPOPT on the design NLP through a compiled design kernel: optimize(..., compiled=True).

The kernel is a design problem's per-sample part: at one sample, every per-sample constraint piece
and every piece of the metric's terms, with their exact gradients and Hessians in the design
parameters (SX, forward mode), compiled into one vectorised C loop over the samples (batch.Batch,
quick) and cached like every batch evaluator: once per problem structure (robot, design
parameters, margins, metric), whatever the trajectories. One call per IPOPT iterate gives all
that IPOPT asks for there.

It also allows a smaller NLP with the same optimum. A term of the metric (the max of its pieces)
whose largest piece is clear at the start enters the objective as that piece; only the others get
an epigraph slack. A constraint enters only at the samples where it is near active. At IPOPT's
solution every constraint left out must hold and every term's piece must still be its largest;
otherwise those join and IPOPT goes on from there. The point returned is so a KKT point of the
full epigraph NLP (optimize._nlp): what was left out is inactive there, with zero multipliers.
"""
import time

import casadi as ca
import numpy as np

from . import defaults
from .batch import Batch
from .energy import ZERO
from .errors import InputError
from .objectives import Energy
from .tolerances import FEASIBILITY_TOL, TERM_TIE_TOL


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
        rows = len(scales)
        # Per term its pieces' rows in y (-1: ZERO), padded with -2 to the longest term.
        terms = []
        for pieces in problem.objective.pieces(d):
            term = []
            for piece in pieces:
                term.append(-1 if piece is ZERO else rows)
                if piece is not ZERO:
                    values.append(piece)
                    rows += 1
            terms.append(term)
        longest = max(len(t) for t in terms)
        self.terms = np.array([t + [-2] * (longest - len(t)) for t in terms])
        y = ca.vertcat(*values)
        jac = ca.jacobian(y, x)
        hess = ca.horzcat(*[ca.jacobian(jac[:, i], x[i:]) for i in range(n)])  # pairs (i, j ≥ i)
        #: the Hessian's columns: the (i, j ≥ i) pairs, row by row
        self.pairs = [(i, j) for i in range(n) for j in range(i, n)]
        f = ca.Function("rrrt_design_kernel", [*sample, x], [y, ca.densify(jac), ca.densify(hess)],
                        ["p", "pd", "pdd", "x"], ["y", "jac", "hess"])
        # A build takes seconds to tens of seconds, once per problem structure.
        self.batch = Batch(f, shared=("x",), quick=True, progress=progress)
        self.p, self.pd, self.pdd, self.w = problem.samples
        self.n, self.m = n, rows
        self._last = None

    def at(self, x):
        """(y (N x m), jac (N x m x n), hess (N x m x pairs)) at design x, one kernel call (kept for the last x)."""
        x = np.array(x, dtype=float).ravel()
        if self._last is None or not np.array_equal(self._last[0], x):
            y, jac, hess = self.batch(self.p, self.pd, self.pdd, x)
            N = len(self.p)
            self._last = (x, y.reshape(N, self.m), jac.reshape(N, self.m, self.n),
                          hess.reshape(N, self.m, len(self.pairs)))
        return self._last[1:]

    def piece_values(self, y):
        """Every term's pieces at every sample (N x terms x pieces) from y, or with their gradients
        (N x terms x pieces x n) from jac: ZERO as 0, padding as -inf."""
        index = self.terms.reshape(self.terms.shape + (1,) * (y.ndim - 2))
        values = np.where(index >= 0, y[:, np.maximum(self.terms, 0)], 0.0)
        return np.where(index == -2, -np.inf, values)


class _Callback(ca.Callback):
    """A CasADi Function computed by `fn(*numpy arrays) -> list of DM`, for IPOPT's oracle."""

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

    def eval(self, args):
        return self._fn(*(np.asarray(a, dtype=float).ravel() for a in args))


def _pattern(nrow, ncol, rows, cols):
    """The sparsity with entries (rows, cols), and where each entry goes among its nonzeros."""
    sp = ca.Sparsity.triplet(nrow, ncol, rows.tolist(), cols.tolist())
    return sp, np.searchsorted(np.asarray(sp.find()), rows + cols * nrow)


class _Reduced:
    """The smaller NLP for one choice of what enters: constraints (sample ck, row cr), fixed terms'
    pieces (sample fk, row fr: ZERO pieces add nothing) and slack terms (sample sk, term st)."""

    def __init__(self, kernel, ck, cr, fk, fr, sk, st):
        self.kernel, self.ck, self.cr, self.fk, self.fr, self.sk, self.st = kernel, ck, cr, fk, fr, sk, st
        n, w = kernel.n, kernel.w
        self.fw, self.sw = w[fk], w[sk]
        # Epigraph rows piece − s ≤ 0: one per non-ZERO piece of a slack term.
        pieces = kernel.terms[st]  # slacks x pieces
        j, p = np.nonzero(pieces >= 0)
        self.ek, self.er, self.ej = sk[j], pieces[j, p], j
        #: a slack's lower bound: 0 if its term has a ZERO piece (s ≥ max(..., 0)), else none
        self.slack_lb = np.where((pieces == -1).any(axis=1), 0.0, -np.inf)
        self.nz, self.ng = n + len(sk), len(ck) + len(self.ek)
        rows = np.concatenate([np.repeat(np.arange(self.ng), n), len(ck) + np.arange(len(self.ek))])
        cols = np.concatenate([np.tile(np.arange(n), self.ng), n + self.ej])
        self.jac_sp, self.jac_order = _pattern(self.ng, self.nz, rows, cols)
        self.hess_sp, self.hess_order = _pattern(self.nz, self.nz, *(np.array(a) for a in zip(*kernel.pairs)))

    def objective(self, z):
        y, _, _ = self.kernel.at(z[:self.kernel.n])
        return self.fw @ y[self.fk, self.fr] + self.sw @ z[self.kernel.n:]

    def gradient(self, z):
        _, jac, _ = self.kernel.at(z[:self.kernel.n])
        return np.concatenate([self.fw @ jac[self.fk, self.fr], self.sw])

    def constraints(self, z):
        y, _, _ = self.kernel.at(z[:self.kernel.n])
        return np.concatenate([y[self.ck, self.cr], y[self.ek, self.er] - z[self.kernel.n + self.ej]])

    def jacobian(self, z):
        _, jac, _ = self.kernel.at(z[:self.kernel.n])
        values = np.concatenate([jac[self.ck, self.cr].ravel(), jac[self.ek, self.er].ravel(),
                                 -np.ones(len(self.ek))])
        nz = np.empty(len(values))
        nz[self.jac_order] = values
        return ca.DM(self.jac_sp, nz)

    def hessian(self, z, lam_f, lam_g):
        _, _, hess = self.kernel.at(z[:self.kernel.n])
        nc = len(self.ck)
        h = (lam_f[0] * (self.fw @ hess[self.fk, self.fr]) + lam_g[:nc] @ hess[self.ck, self.cr]
             + lam_g[nc:] @ hess[self.ek, self.er])
        nz = np.empty(len(h))
        nz[self.hess_order] = h
        return ca.DM(self.hess_sp, nz)

    def solver(self, options):
        """IPOPT on this NLP with the callbacks as its oracle (kept alive on self)."""
        dense = ca.Sparsity.dense
        z, p, lf, lg = dense(self.nz, 1), dense(0, 1), dense(1, 1), dense(self.ng, 1)
        self.callbacks = [
            _Callback("rrrt_kernel_f", [z], [dense(1, 1)], lambda z: [self.objective(z)]),
            _Callback("rrrt_kernel_g", [z], [dense(self.ng, 1)], lambda z: [self.constraints(z)]),
            _Callback("rrrt_kernel_grad_f", [z, p], [dense(1, 1), z],
                      lambda z, _: [self.objective(z), self.gradient(z)]),
            _Callback("rrrt_kernel_jac_g", [z, p], [dense(self.ng, 1), self.jac_sp],
                      lambda z, _: [self.constraints(z), self.jacobian(z)]),
            _Callback("rrrt_kernel_hess_l", [z, p, lf, lg], [self.hess_sp],
                      lambda z, _, lam_f, lam_g: [self.hessian(z, lam_f, lam_g)]),
        ]
        f, g, grad_f, jac_g, hess_l = self.callbacks
        Z = ca.MX.sym("z", self.nz)
        return ca.nlpsol("rrrt_design_kernel", "ipopt", {"x": Z, "f": f(Z), "g": g(Z)},
                         {**options, "grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_l,
                          "calc_lam_p": False, "calc_lam_x": False, "no_nlp_grad": True})


class KernelSolve:
    """IPOPT through `kernel` on the smaller NLP, from one start to a verified KKT point of the full one."""

    def __init__(self, problem, kernel, options):
        self.kernel, self.options = kernel, options
        self.lower, self.upper = np.asarray(problem.lower, dtype=float), np.asarray(problem.upper, dtype=float)

    def run(self, x0, deadline):
        """x0 -> (x, IPOPT's status, success, iterations (all rounds), NLP objective)."""
        kernel = self.kernel
        y, jac, _ = kernel.at(x0)
        constraints = self._near_active(y, np.zeros((len(y), len(kernel.scales)), dtype=bool))
        values = kernel.piece_values(y)
        chosen = np.argmax(values, axis=2)
        slack = self._unclear(values, kernel.piece_values(jac))
        x, iterations = np.asarray(x0, dtype=float), 0
        for round_ in range(defaults.KERNEL_MAX_ROUNDS):
            reduced = self._reduced(constraints, chosen, slack)
            s0 = self._slack_start(reduced, values)
            options = {**self.options, "ipopt.max_wall_time": max(deadline - time.perf_counter(), 1e-3)}
            if round_:  # later rounds start next to the solution: no need to climb from μ = 0.1
                options.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                                "ipopt.mu_strategy": "monotone"})
            solver = reduced.solver(options)
            sol = solver(x0=np.concatenate([x, s0]), lbx=np.concatenate([self.lower, reduced.slack_lb]),
                         ubx=np.concatenate([self.upper, np.full(reduced.nz - kernel.n, np.inf)]),
                         ubg=np.zeros(reduced.ng))
            stats = solver.stats()
            iterations += int(stats["iter_count"])
            z = np.asarray(sol["x"]).ravel()
            x = z[:kernel.n]
            if not stats["success"]:
                return x, stats["return_status"], False, iterations, float(sol["f"])
            y, _, _ = kernel.at(x)
            values = kernel.piece_values(y)
            g = y[:, :len(kernel.scales)]
            violated = (g > FEASIBILITY_TOL) & ~constraints
            best = values.max(axis=2)
            taken = np.take_along_axis(values, chosen[:, :, None], axis=2)[:, :, 0]
            moved = ~slack & (taken < best - TERM_TIE_TOL * self._term_scale(values))
            if not violated.any() and not moved.any():
                return x, stats["return_status"], True, iterations, float(sol["f"])
            constraints = self._near_active(y, constraints | violated)
            slack = slack | moved
        return x, "design kernel: the NLP's active set kept changing", False, iterations, float(sol["f"])

    def _near_active(self, y, constraints):
        """`constraints` with every sample's constraint within NEAR_ACTIVE of its scale of active added."""
        g = y[:, :len(self.kernel.scales)]
        return constraints | (g > -defaults.KERNEL_NEAR_ACTIVE * self.kernel.scales)

    @staticmethod
    def _term_scale(values):
        """Per term, the largest magnitude of its pieces over the samples (1 if all are zero)."""
        scale = np.max(np.where(np.isfinite(values), np.abs(values), 0.0), axis=(0, 2))
        return np.where(scale > 0, scale, 1.0)

    def _unclear(self, values, gradients):
        """Terms of several pieces whose largest piece is within KERNEL_SLACK_BAND of its term's scale
        of the next, unless the two agree with their gradients (a drive at rest: P = 0 in every
        design); values: N x terms x pieces, gradients: N x terms x pieces x n."""
        if values.shape[2] < 2:
            return np.zeros(values.shape[:2], dtype=bool)
        order = np.argsort(values, axis=2)
        top, next_ = order[:, :, -1:], order[:, :, -2:-1]
        gap = (np.take_along_axis(values, top, 2) - np.take_along_axis(values, next_, 2))[:, :, 0]  # inf: one piece
        g_top, g_next = (np.take_along_axis(gradients, i[..., None], 2)[:, :, 0] for i in (top, next_))
        same = (gap == 0) & np.all(g_top == g_next, axis=-1)
        return (gap <= defaults.KERNEL_SLACK_BAND * self._term_scale(values)) & ~same

    def _reduced(self, constraints, chosen, slack):
        kernel = self.kernel
        ck, cr = np.nonzero(constraints)
        fk, ft = np.nonzero(~slack)
        fr = kernel.terms[ft, chosen[fk, ft]]
        keep = fr >= 0  # a ZERO piece adds nothing
        sk, st = np.nonzero(slack)
        return _Reduced(kernel, ck, cr, fk[keep], fr[keep], sk, st)

    def _slack_start(self, reduced, values):
        """Slacks strictly above their pieces (as Energy's start): the largest piece, pushed in."""
        push = defaults.KERNEL_SLACK_PUSH * self._term_scale(values)
        return values.max(axis=2)[reduced.sk, reduced.st] + push[reduced.st]
