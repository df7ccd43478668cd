"""IPOPT on the design NLP through a compiled design kernel: optimize(..., compiled=True).

The kernel is a design problem's per-sample part: at one sample, every per-sample constraint piece
and every piece of the metric's terms, with their exact gradients and Hessians in the design
parameters (SX, forward mode), compiled into one vectorised C loop over the samples (batch.Batch,
quick) and cached like every batch evaluator: once per problem structure (robot, design
parameters, margins, metric), whatever the trajectories. One call per IPOPT iterate gives all
that IPOPT asks for there. IPOPT runs through its C interface with the NLP's callbacks in C
(design_solve.c, built into the cache like the kernel): no Python between its iterations.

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
import ctypes
import threading
import time
from functools import cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..compute.batch import Batch, compiled_library
from ..compute.cstruct import structure
from ..core import defaults
from ..core.errors import InputError
from ..core.progress import Bar, Progress, resolve
from ..core.tolerances import FEASIBILITY_TOL
from ..core.types import FloatArray
from ..model.energy import ZERO
from .objectives import Energy, scan_status

if TYPE_CHECKING:  # optimize imports this module
    from .optimize import Design, DesignProblem

BoolArray = NDArray[np.bool_]

#: A scan through the values kernel runs this many samples (designs x trajectory samples) a call.
SCAN_CHUNK_SAMPLES = 20000


def check(problem: "DesignProblem") -> None:
    """Refuse a problem the kernel cannot serve: it takes an energy metric along trajectories and
    constraints whose samples are independent (objectives: per_sample)."""
    others = [piece.describe() for piece in problem.constraint_pieces if not piece.per_sample]
    if not isinstance(problem.objective, Energy) or not problem.trajectories or others:
        what = (f"these constraints are not per sample: {'; '.join(others)}" if others else
                f"its metric '{problem.metric}' is not an energy along trajectories")
        raise InputError(f"a compiled design kernel serves energy metrics along trajectories with per-sample "
                         f"constraints (reach, condition number, parallel clearance, torque bound); {what}: "
                         "solve it without compiled=True (--compiled)")


class DesignKernel:
    """The compiled per-sample part of a design problem, evaluated over all its samples; `design`
    is optimize.Design (passed in: optimize imports this module)."""

    def __init__(self, problem: "DesignProblem", design: "type[Design]") -> None:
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
        objective = problem.objective
        assert isinstance(objective, Energy)  # check() refused the others
        pieces = objective.pieces(d)
        #: the row of y that is 0 (ZERO pieces), after the constraints and the non-ZERO pieces
        self.zero_row = len(scales) + sum(piece is not ZERO for term in pieces for piece in term)
        # Per term its pieces' rows in y, padded with its first piece (a max it does not change).
        terms: list[list[int]] = []
        rows = len(scales)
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
        self.batch = Batch(f, shared=("x",), quick=True)
        # y alone, a design per sample: a scan's designs in one call.
        self.values = Batch(ca.Function("rrrt_design_values", [*sample, x], [ca.densify(y)],
                                        ["p", "pd", "pdd", "x"], ["y"]), quick=True)
        self.p, self.pd, self.pdd, self.w = problem.samples
        self.n, self.m = n, self.zero_row + 1
        self.lib, self.ipopt = _native()
        if self.batch.compiled_loop is None:
            raise InputError("the compiled design kernel could not be built (the warning above says why): solve it "
                             "without compiled=True (--compiled)")
        # The kernel's inputs and outputs, which design_solve.c evaluates it on (rrrt_at).
        address, in_stride, out_stride = self.batch.compiled_loop
        N, pairs = len(self.p), len(self.pairs)
        self._x = np.zeros(n)
        self._inputs = [np.ascontiguousarray(a, dtype=float) for a in (self.p, self.pd, self.pdd)]
        self._outputs = [np.empty(N * self.m), np.empty(N * self.m * n), np.empty(N * self.m * pairs)]
        self._in = (ctypes.c_void_p * 4)(*map(_address, self._inputs), _address(self._x))
        self._out = (ctypes.c_void_p * 3)(*map(_address, self._outputs))
        self.design = _Design(kernel=address, inputs=ctypes.addressof(self._in), in_stride=ctypes.addressof(in_stride),
                              outputs=ctypes.addressof(self._out), out_stride=ctypes.addressof(out_stride), N=N,
                              threads=self.batch.threads(N), n=n, m=self.m, pairs=pairs, pieces=self.terms.shape[1],
                              x_in=_address(self._x))
        #: y, jac and hess as at() returns them: views of the kernel's output buffers
        self._views = (self._outputs[0].reshape(N, self.m), self._outputs[1].reshape(N, n, self.m).transpose(0, 2, 1),
                       self._outputs[2].reshape(N, pairs, self.m).transpose(0, 2, 1))

    def at(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(y (N x m), jac (N x m x n), hess (N x m x pairs)) at design x: views of the kernel's buffers,
        which the next call at another design (IPOPT's included) overwrites; one kernel call, none
        if x is the last design."""
        x = np.ascontiguousarray(x, dtype=float).ravel()
        if self.lib.rrrt_at(ctypes.byref(self.design), _address(x)):
            raise RuntimeError(f"the design kernel failed at {x.tolist()}")
        return self._views

    def energies(self, designs: FloatArray, progress: Progress | None = None) -> FloatArray:
        """The exact metric at each of `designs` (rows), +inf where one is infeasible: every constraint
        and every piece finite, every g ≤ FEASIBILITY_TOL (as optimize.evaluate decides); `progress`: a
        core.progress.Progress (default its current())."""
        designs = np.atleast_2d(np.asarray(designs, dtype=float))
        N, c, out = len(self.p), len(self.scales), np.empty(len(designs))
        chunk = max(1, SCAN_CHUNK_SAMPLES // N)
        with resolve(progress).start("scan of the box", len(designs), "design") as bar:
            for start in range(0, len(designs), chunk):
                X = designs[start:start + chunk]
                tiled = [np.tile(a, (len(X), 1)) for a in (self.p, self.pd, self.pdd)]
                y, = self.values(*tiled, np.repeat(X, N, axis=0))
                y = y.reshape(len(X) * N, self.m)
                energy = self.piece_values(y).max(axis=2).sum(axis=1).reshape(len(X), N) @ self.w
                y = y.reshape(len(X), N, self.m)
                feasible = np.all(np.isfinite(y), axis=(1, 2)) & np.all(y[:, :, :c] <= FEASIBILITY_TOL, axis=(1, 2))
                out[start:start + len(X)] = np.where(feasible, energy, np.inf)
                bar.update(len(X), scan_status(out[:start + len(X)]))
        return out

    def piece_values(self, y: FloatArray) -> FloatArray:
        """Every term's pieces at every sample (N x terms x pieces) from y, or with their gradients
        (N x terms x pieces x n) from jac."""
        return y[:, self.terms]


#: IpoptSolve's return codes (IpReturnCodes_inc.h) by the names CasADi reports.
IPOPT_STATUS = {0: "Solve_Succeeded", 1: "Solved_To_Acceptable_Level", 2: "Infeasible_Problem_Detected",
                3: "Search_Direction_Becomes_Too_Small", 4: "Diverging_Iterates", 5: "User_Requested_Stop",
                6: "Feasible_Point_Found", -1: "Maximum_Iterations_Exceeded", -2: "Restoration_Failed",
                -3: "Error_In_Step_Computation", -4: "Maximum_CpuTime_Exceeded", -5: "Maximum_WallTime_Exceeded",
                -10: "Not_Enough_Degrees_Of_Freedom", -11: "Invalid_Problem_Definition", -12: "Invalid_Option",
                -13: "Invalid_Number_Detected", -100: "Unrecoverable_Exception", -101: "NonIpopt_Exception_Thrown",
                -102: "Insufficient_Memory", -199: "Internal_Error"}
SOLVER_NAME = "rrrt_design_solve"


#: design_solve.c, whose struct rrrt_design (the kernel, its buffers and the smaller NLP, for IPOPT's
#: callbacks) _Design mirrors, read from the C.
_SOURCE = resources.files("rrrt_runtime.compute").joinpath("design_solve.c").read_text()
_Design = structure(_SOURCE, "rrrt_design")


@cache
def _native() -> tuple[ctypes.CDLL, ctypes.CDLL]:
    """(design_solve.c built into the cache (a second's compile), IPOPT 3.14's C library as CasADi
    ships it), with their signatures; InputError if either cannot be had."""
    def write_source(folder: Path) -> None:
        (folder / f"{SOLVER_NAME}.c").write_text(_SOURCE)

    path = compiled_library(SOLVER_NAME, (_SOURCE,), write_source)
    version: tuple[int, ...] | None
    try:
        ipopt = ctypes.CDLL(str(Path(ca.__file__).parent / "libipopt.so.3"))
        numbers = [ctypes.c_int() for _ in range(3)]
        ipopt.GetIpoptVersion(*(ctypes.byref(v) for v in numbers))
        version = tuple(v.value for v in numbers)
    except (OSError, AttributeError):
        version = None
    if path is None or version is None or version[:2] != (3, 14):
        raise InputError("a compiled design kernel needs a C compiler and the IPOPT 3.14 library CasADi ships "
                         f"({'no compiler or cache' if path is None else f'IPOPT {version}'}): solve it without "
                         "compiled=True (--compiled)")
    lib = ctypes.CDLL(str(path))
    lib.rrrt_design_size.restype = ctypes.c_long
    if lib.rrrt_design_size() != ctypes.sizeof(_Design):
        raise InputError(f"the compiled design kernel's struct rrrt_design takes {lib.rrrt_design_size()} bytes in C "
                         f"and {ctypes.sizeof(_Design)} in its ctypes mirror (compute/cstruct.py read it wrongly): "
                         "solve it without compiled=True (--compiled)")
    lib.rrrt_set_deadline.argtypes = [ctypes.POINTER(_Design), ctypes.c_double]
    lib.rrrt_at.argtypes = [ctypes.POINTER(_Design), ctypes.c_void_p]
    p = ctypes.c_void_p
    ipopt.CreateIpoptProblem.restype = p
    ipopt.CreateIpoptProblem.argtypes = [ctypes.c_int, p, p, ctypes.c_int, p, p, ctypes.c_int, ctypes.c_int,
                                         ctypes.c_int, p, p, p, p, p]
    ipopt.FreeIpoptProblem.argtypes = [p]
    ipopt.SetIntermediateCallback.argtypes = [p, p]
    for kind, value in (("Str", ctypes.c_char_p), ("Num", ctypes.c_double), ("Int", ctypes.c_int)):
        getattr(ipopt, f"AddIpopt{kind}Option").argtypes = [p, ctypes.c_char_p, value]
        getattr(ipopt, f"AddIpopt{kind}Option").restype = ctypes.c_bool
    ipopt.IpoptSolve.restype = ctypes.c_int
    ipopt.IpoptSolve.argtypes = [p, p, p, p, p, p, p, ctypes.POINTER(_Design)]
    return lib, ipopt


def _address(array: np.ndarray) -> int:
    return array.ctypes.data


#: How often (s) _IterationWatch looks at IPOPT's iteration count.
WATCH_PERIOD = 0.1


class _IterationWatch:
    """While IPOPT runs in C (ctypes lets go of the GIL meanwhile), a thread moves `bar` on by the
    iterations that design_solve.c's intermediate callback counts in `design`, with its objective:
    progress without a call into Python from IPOPT."""

    def __init__(self, design: ctypes.Structure, bar: Bar) -> None:
        self.design, self.bar, self.seen = design, bar, 0
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while not self._done.wait(WATCH_PERIOD):
            self._report()

    def _report(self) -> None:
        count = self.design.iterations
        if count > self.seen:
            self.bar.update(count - self.seen, f"f = {self.design.objective:.6g}")
            self.seen = count

    def stop(self) -> None:
        """The last iterations reported, the thread gone."""
        self._done.set()
        self._thread.join()
        self._report()


class KernelSolve:
    """IPOPT through `kernel` on the smaller NLP, from one start to a verified KKT point of the full one."""

    def __init__(self, problem: "DesignProblem", kernel: DesignKernel, options: dict[str, Any]) -> None:
        self.kernel, self.options = kernel, options
        #: the exact metric at designs (rows), +inf where infeasible: the values kernel, in one call
        self.energies = kernel.energies
        self.lower, self.upper = np.asarray(problem.lower, dtype=float), np.asarray(problem.upper, dtype=float)
        self._callbacks = [ctypes.cast(getattr(kernel.lib, f"rrrt_eval_{f}"), ctypes.c_void_p)
                           for f in ("f", "g", "grad_f", "jac_g", "h")]
        self._intermediate = ctypes.cast(kernel.lib.rrrt_intermediate, ctypes.c_void_p)

    def run(self, x0: FloatArray, deadline: float, bar: Bar) -> tuple[FloatArray, str, bool, int, float]:
        """x0 -> (x, IPOPT's status, success, iterations (all rounds), NLP objective), each iteration a
        step of `bar` (a core.progress.Bar)."""
        kernel, x0 = self.kernel, np.asarray(x0, dtype=float)
        y, jac, _ = kernel.at(x0)
        constraints = self._near_active(y, jac, x0, np.zeros((len(y), len(kernel.scales)), dtype=bool))
        slack = np.zeros((len(y), len(kernel.terms)), dtype=bool)
        x, iterations = x0, 0
        for round_ in range(defaults.KERNEL_MAX_ROUNDS):
            values = kernel.piece_values(kernel.at(x)[0])
            z0 = np.concatenate([x, self._slack_start(values)[slack]])
            z, objective, status, its, stop, crossed = self._round(constraints, slack, z0, round_ > 0, deadline, bar)
            iterations += its
            x = z[:kernel.n]
            if stop == "deadline":
                return x, "Maximum_WallTime_Exceeded", False, iterations, objective
            if stop == "kink":  # the iterates cross kinks: those terms get slacks
                slack = slack | crossed
                continue
            if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
                if slack.any() or time.perf_counter() >= deadline:
                    return x, status, False, iterations, objective
                # The kinks of the terms may have stalled it: again from x0, with slacks for the terms
                # whose largest piece may change in the trust box.
                y, jac, _ = kernel.at(x0)
                x, slack = x0, self._unclear(kernel.piece_values(y), kernel.piece_values(jac))
                continue
            y, jac, _ = kernel.at(x)
            violated = (y[:, :len(kernel.scales)] > FEASIBILITY_TOL) & ~constraints
            if not violated.any():
                return x, status, True, iterations, objective
            constraints = self._near_active(y, jac, x, constraints | violated)
        return x, "design kernel: the NLP's active set kept changing", False, iterations, objective

    def _round(self, constraints: BoolArray, slack: BoolArray, x: FloatArray, warm: bool, deadline: float, bar: Bar
               ) -> tuple[FloatArray, float, str, int, str | None, BoolArray]:
        """IPOPT (its C interface, design_solve.c's callbacks: no Python between its iterations) from
        z = design and slacks x on the NLP with `constraints` (N x c) and the `slack` terms (N x
        terms) (the others as their largest piece), next to the solution if `warm`, until
        `deadline` (time.perf_counter), each iteration a step of `bar`: -> (z, objective, IPOPT's
        status, iterations, why it stopped early (None, "kink" or "deadline"), per term (N x terms)
        whether its largest piece changed KERNEL_FLIPS times)."""
        kernel, d, ipopt = self.kernel, self.kernel.design, self.kernel.ipopt
        ck, cr = np.nonzero(constraints)
        sk, st = np.nonzero(slack)
        pieces = kernel.terms[st]  # slacks x pieces
        earlier = np.tril(np.ones((pieces.shape[1],) * 2, dtype=bool), -1)
        repeated = ((pieces[:, :, None] == pieces[:, None, :]) & earlier).any(axis=2)  # padding: one row
        j, q = np.nonzero((pieces != kernel.zero_row) & ~repeated)
        fk, ft = np.nonzero(~slack)
        arrays = {"f_k": fk, "f_rows": kernel.terms[ft], "fw": kernel.w[fk], "chosen": np.zeros(len(fk), dtype=int),
                  "last_chosen": np.zeros(len(fk), dtype=int), "flips": np.zeros(len(fk), dtype=int),
                  "c_k": ck, "c_r": cr, "e_k": sk[j], "e_r": pieces[j, q], "e_s": j, "sw": kernel.w[sk]}
        self._arrays = {k: np.ascontiguousarray(v, dtype=float if k in ("fw", "sw") else np.int64)
                        for k, v in arrays.items()}
        for name, array in self._arrays.items():
            setattr(d, name, _address(array))
        d.nf, d.nc, d.ne, d.ns, d.stop, d.iterations, d.chosen_valid = len(fk), len(ck), len(j), len(sk), 0, 0, 0
        d.flip_limit = defaults.KERNEL_FLIPS
        n, ns, ng = kernel.n, len(sk), len(ck) + len(j)
        # s ≥ 0 where the term has a ZERO piece (s ≥ max(..., 0)); free otherwise
        bounds = [np.concatenate([self.lower, np.where((pieces == kernel.zero_row).any(axis=1), 0.0, -np.inf)]),
                  np.concatenate([self.upper, np.full(ns, np.inf)]), np.full(ng, -np.inf), np.zeros(ng)]
        problem = ipopt.CreateIpoptProblem(n + ns, *map(_address, bounds[:2]), ng, *map(_address, bounds[2:]),
                                           ng * n + len(j), len(kernel.pairs), 0, *self._callbacks)
        try:
            ipopt.SetIntermediateCallback(problem, self._intermediate)
            options = self.options
            if warm:
                options = {**options, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                           "ipopt.mu_strategy": "monotone"}
            for key, value in options.items():  # CasADi's names: IPOPT's own after "ipopt."
                if key.startswith("ipopt."):
                    kind = "Str" if isinstance(value, str) else "Int" if isinstance(value, int) else "Num"
                    if not getattr(ipopt, f"AddIpopt{kind}Option")(problem, key[6:].encode(),
                                                                   value.encode() if kind == "Str" else value):
                        raise RuntimeError(f"IPOPT refused its option {key[6:]} = {value!r}")
            kernel.lib.rrrt_set_deadline(ctypes.byref(d), deadline - time.perf_counter())
            z, objective = np.ascontiguousarray(x, dtype=float), ctypes.c_double()
            multipliers = [np.zeros(ng), np.zeros(n + ns), np.zeros(n + ns)]
            watch = _IterationWatch(d, bar)
            try:
                status = ipopt.IpoptSolve(problem, _address(z), None, ctypes.addressof(objective),
                                          *map(_address, multipliers), ctypes.byref(d))
            finally:
                watch.stop()
        finally:
            ipopt.FreeIpoptProblem(problem)
        crossed = np.zeros_like(slack)
        crossed[fk, ft] = self._arrays["flips"] >= d.flip_limit
        stop = {0: None, 1: "kink", 2: "deadline"}[d.stop]
        return z, objective.value, IPOPT_STATUS.get(status, f"IPOPT status {status}"), d.iterations, stop, crossed

    def _near_active(self, y: FloatArray, jac: FloatArray, x: FloatArray, constraints: BoolArray) -> BoolArray:
        """`constraints` with, for each constraint, the samples where its linearisation at design x is
        largest at the corners, edge midpoints or centre of the trust box around x, wherever it is
        within NEAR_ACTIVE of its scale of active there (a sample below the largest there holds if
        the largest does; one missed between those points joins when violated)."""
        c = len(self.kernel.scales)
        steps = np.stack(np.meshgrid(*[[-1.0, 0.0, 1.0]] * len(x), indexing="ij"), -1).reshape(-1, len(x))
        box = np.clip(x + steps * defaults.KERNEL_TRUST * (self.upper - self.lower), self.lower, self.upper) - x
        predicted = y[None, :, :c] + np.einsum("bj,kcj->bkc", box, jac[:, :c])  # box points x N x c
        largest = np.argmax(predicted, axis=1)
        highest = np.take_along_axis(predicted, largest[:, None], 1)[:, 0]
        near = highest > -defaults.KERNEL_NEAR_ACTIVE * self.kernel.scales
        added = constraints.copy()
        added[largest[near], np.nonzero(near)[1]] = True
        return added

    @staticmethod
    def _term_scale(values: FloatArray) -> FloatArray:
        """Per term, the largest magnitude of its pieces over the samples (1 if all are zero)."""
        scale = np.max(np.abs(values), axis=(0, 2))
        return np.where(scale > 0, scale, 1.0)

    def _unclear(self, values: FloatArray, gradients: FloatArray) -> BoolArray:
        """Terms whose largest piece another may overtake in the trust box around the design, as their
        linearisations predict, unless the two agree with their gradients too (a drive at rest: P = 0
        in every design); values: N x terms x pieces, gradients: N x terms x pieces x n."""
        top = np.argmax(values, axis=2)[:, :, None]
        gap = np.take_along_axis(values, top, 2) - values  # ≥ 0
        closing = np.abs(np.take_along_axis(gradients, top[..., None], 2) - gradients)
        reach = closing @ (defaults.KERNEL_TRUST * (self.upper - self.lower))
        others = ~((gap == 0) & np.all(closing == 0, axis=-1))
        return np.any(others & (gap <= reach), axis=2)

    def _slack_start(self, values: FloatArray) -> FloatArray:
        """Every term's slack strictly above its pieces (as Energy's start): the largest piece, pushed in."""
        return values.max(axis=2) + defaults.KERNEL_SLACK_PUSH * self._term_scale(values)
