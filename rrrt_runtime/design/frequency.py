"""The platform's lowest natural frequency (spec §12) as a function of the design, for the NLP.

`frequencies(problem, points)` is a CasADi function x -> f (1 x N): the lowest natural frequency,
Hz, at each of the points (N x 3, m) for design x, evaluated by analysis.vibration at the robot of
x (NaN where a point is singular or unreachable, which IPOPT backs off from). Its derivative:

- rigid links (no [sections]): exact, by the eigenvalue's sensitivity. With λ = ω² and v its mode,
  K v = λ M v gives dλ = vᵀ (dK − λ dM) v / vᵀ M v, dK and dM by CasADi from
  vibration.task_space_function (K = k_θ Jᵀ J, M with the rotors) through the design's parameters;
  df = dλ / (8π² f). It is exact where the lowest frequency is simple; where two cross, f has a kink.
- elastic links ([sections]): central finite differences of f (step 1e-6 relative), since K_x comes
  from structure.compliance in NumPy, not CasADi.

The Hessian of the Lagrangian takes the derivative's own derivative by CasADi's finite differences.
"""
from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np

from ..analysis.vibration import frequencies_at, task_space_function
from ..core.errors import RRRTError
from ..model.drives import DRIVE_NAMES

#: Relative step of the central differences of f (elastic links).
FD_STEP = 1e-6
#: Callbacks CasADi calls back into Python: they must outlive every expression that holds them.
_KEPT: list = []


def lowest_at(problem: Any, x: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the lowest frequency at each point (N,), Hz; its unit mode (N, 3)) at numeric design x; NaN
    where the frequencies are not defined (a singular or unreachable point)."""
    try:
        f, V = frequencies_at(problem.robot_at(x), points, problem.branch[0], problem.branch[1])
    except RRRTError:
        return np.full(len(points), np.nan), np.full((len(points), 3), np.nan)
    return f[:, 0], V[:, :, 0]


def _sensitivity(problem: Any, points: np.ndarray) -> ca.Function:
    """(x, V 3xN, λ 1xN) -> (∂/∂x of vᵀ K v − λ vᵀ M v with v, λ held (N x n), vᵀ M v (1 x N))."""
    n, N = len(problem.parameters), len(points)
    x, V, lam = ca.MX.sym("x", n), ca.MX.sym("V", 3, N), ca.MX.sym("lam", 1, N)
    geom = problem.geometry(x)
    params = problem.dynamics_inputs(geom, problem.section_dims(x))[0]
    drive = problem.drive(x)
    rotor = 0.0 if drive is None else drive[DRIVE_NAMES.index("gear_ratio")] ** 2 * drive[DRIVE_NAMES.index("rotor_inertia")]
    K, M, _ = task_space_function().map(N)(points.T, params, problem.branch, problem.robot.actuated_stiffness, rotor)
    quadratic = [(V[:, i].T @ K[:, 3 * i:3 * i + 3] @ V[:, i], V[:, i].T @ M[:, 3 * i:3 * i + 3] @ V[:, i])
                 for i in range(N)]
    form = ca.horzcat(*(k - lam[i] * m for i, (k, m) in enumerate(quadratic)))
    mass = ca.horzcat(*(m for _, m in quadratic))
    return ca.Function("rrrt_frequency_sensitivity", [x, V, lam], [ca.jacobian(form, x), mass],
                       ["x", "V", "lam"], ["dform", "mass"])


class _Jacobian(ca.Callback):
    """(x, f) -> ∂f/∂x (N x n), as the module docstring says; its own derivative by finite differences."""

    def __init__(self, problem: Any, points: np.ndarray) -> None:
        ca.Callback.__init__(self)
        self.problem, self.points = problem, points
        self.n, self.N = len(problem.parameters), len(points)
        self.exact = problem.robot.sections is None  # else K_x is NumPy's: differences
        self.sensitivity = _sensitivity(problem, points) if self.exact else None
        self.construct("rrrt_frequency_jacobian", {"enable_fd": True})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity.dense(1, self.N)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.N, self.n)

    def eval(self, arg: Sequence[ca.DM]) -> list:
        x = np.asarray(arg[0], dtype=float).ravel()
        return [self.jacobian_at(x)]

    def jacobian_at(self, x: np.ndarray) -> np.ndarray:
        """∂f/∂x (N x n) at numeric design x."""
        if not self.exact:
            step = FD_STEP * np.maximum(1.0, np.abs(x))
            columns = [(lowest_at(self.problem, x + e, self.points)[0] - lowest_at(self.problem, x - e, self.points)[0])
                       / (2 * h) for e, h in zip(np.diag(step), step)]
            return np.column_stack(columns)
        assert self.sensitivity is not None  # built for rigid links, which take this path
        f, v = lowest_at(self.problem, x, self.points)
        lam = (2 * np.pi * f) ** 2
        dform, mass = (np.asarray(a) for a in self.sensitivity(x, v.T, lam[None, :]))
        return dform / mass.T / (8 * np.pi ** 2 * f[:, None])


class _Frequencies(ca.Callback):
    """x -> the lowest natural frequency at each point (1 x N), Hz."""

    def __init__(self, problem: Any, points: np.ndarray) -> None:
        ca.Callback.__init__(self)
        self.problem, self.points = problem, points
        self.n, self.N = len(problem.parameters), len(points)
        self.derivative = _Jacobian(problem, points)
        self.construct("rrrt_lowest_frequencies", {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, self.N)

    def eval(self, arg: Sequence[ca.DM]) -> list:
        return [lowest_at(self.problem, np.asarray(arg[0], dtype=float).ravel(), self.points)[0][None, :]]

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name: str, inames: Sequence[str], onames: Sequence[str],
                     opts: Mapping[str, Any]) -> ca.Function:
        x, f = ca.MX.sym("x", self.n), ca.MX.sym("f", 1, self.N)
        return ca.Function(name, [x, f], [self.derivative.call([x, f])[0]], inames, onames, opts)


def frequencies(problem: Any, points: np.ndarray) -> ca.Function:
    """The CasADi function x -> the lowest natural frequency at each of `points` (1 x N), Hz, of design
    x of `problem` (a DesignProblem), with the derivative the module docstring describes."""
    f = _Frequencies(problem, points)
    _KEPT.append(f)
    return f
