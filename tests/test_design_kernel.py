"""The compiled design kernel (design_kernel.py): its values against the numeric pieces and the
exact metric, its derivatives against central differences, its optimum against the full epigraph
NLP's (optimize without compiled), and what it refuses."""
import importlib

import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json

from rrrt_runtime import preset
from rrrt_runtime.analysis.workspace import Cylinder
from rrrt_runtime.core.errors import InputError
from rrrt_runtime.design import design_kernel
from rrrt_runtime.design.design_kernel import DesignKernel, check
from rrrt_runtime.model.trajectory import circle

design = importlib.import_module("rrrt_runtime.design.optimize")  # the package exports a function of that name


@pytest.fixture(scope="module")
def thesis():
    problem = design.DesignProblem(preset("thesis-dynamics"), (circle(),))
    return problem, DesignKernel(problem, design.Design)


def _stacked_blocks(problem, x):
    """The numeric pieces' constraint values at design x, one row per sample (the kernel's layout)."""
    d = design.Design(problem, np.atleast_1d(x))
    return np.hstack([np.asarray(g).T for piece in problem.constraint_pieces for _, g, _ in piece.blocks(d)])


@pytest.mark.parametrize("x", [0.7, 1.0])
def test_values_are_the_pieces_and_the_exact_metric(thesis, x):
    problem, kernel = thesis
    y, _, _ = kernel.at([x])
    expected = _stacked_blocks(problem, x)
    assert y[:, :expected.shape[1]] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    _, _, _, w = problem.samples
    energy = w @ kernel.piece_values(y).max(axis=2).sum(axis=1)
    assert energy == pytest.approx(design.evaluate(problem, [x]).energy, rel=1e-12)


def test_gradients_and_hessians_match_central_differences(thesis):
    _, kernel = thesis
    x, h = 0.7, 1e-5
    def at(x):  # at() returns views of the kernel's buffers, which the next call overwrites
        return [a.copy() for a in kernel.at([x])]

    y, jac, hess = at(x)
    (y_hi, jac_hi, _), (y_lo, jac_lo, _) = at(x + h), at(x - h)
    scale = np.maximum(np.abs(jac[:, :, 0]), 1.0)
    assert np.max(np.abs((y_hi - y_lo) / (2 * h) - jac[:, :, 0]) / scale) < 1e-6
    scale = np.maximum(np.abs(hess[:, :, 0]), 1.0)
    assert np.max(np.abs((jac_hi - jac_lo)[:, :, 0] / (2 * h) - hess[:, :, 0]) / scale) < 1e-5


def test_scan_energies_are_the_exact_metric(thesis):
    # 0.5, 0.6 and 1.5 m break the reach margins on the circle (infeasible), the others do not.
    problem, kernel = thesis
    designs = np.array([[0.5], [0.6], [1.5], [0.64], [0.7], [1.0]])
    expected = [np.inf if e.energy is None else e.energy for e in (design.evaluate(problem, x) for x in designs)]
    assert np.isinf(expected[:3]).all() and np.isfinite(expected[3:]).all()
    assert kernel.energies(designs) == pytest.approx(expected, rel=1e-12)


def _same_optimum(problem, starts=None):
    full = design.optimize(problem, starts=starts)
    compiled = design.optimize(problem, starts=starts, compiled=True)
    assert compiled.status == full.status == "Solve_Succeeded"
    assert compiled.x == pytest.approx(full.x, abs=1e-7)
    assert compiled.energy == pytest.approx(full.energy, rel=1e-9)
    assert compiled.objective == pytest.approx(compiled.energy, rel=1e-8)
    assert compiled.active == full.active
    return full, compiled


def test_optimum_is_the_full_nlps(thesis):
    _same_optimum(thesis[0])


def test_optimum_of_a_metric_without_a_zero_piece_is_the_full_nlps():
    # |P| = max(P, −P): its slacks have no lower bound, and both pieces get epigraph rows at the kink.
    _same_optimum(design.DesignProblem(preset("thesis-dynamics"), (circle(),), metric="absolute"))


def test_optimum_through_the_fallback_round_is_the_full_nlps(thesis, monkeypatch):
    # The thesis optimum is at a kink (a drive's power crosses zero there). Without the stop on
    # crossings the first round cannot converge; the fallback round (slacks for every term whose
    # piece may change in the trust box) must still end at the full NLP's optimum.
    monkeypatch.setattr(design_kernel.defaults, "KERNEL_FLIPS", 10 ** 9)
    monkeypatch.setattr(design_kernel.defaults, "IPOPT_MAX_ITER", 40)
    problem = design.DesignProblem(preset("thesis-dynamics"), (circle(),))
    full, compiled = _same_optimum(problem)
    assert compiled.starts[0].iterations > 40


def test_deadline_stops_the_kernel_solve(thesis):
    problem, _ = thesis
    result = design.optimize(problem, compiled=True, time_budget=1e-4)
    assert result.starts[0].status == "Maximum_WallTime_Exceeded" and not result.starts[0].success
    scanned = [design.evaluate(problem, x) for x in [problem.start, *np.linspace(0.5, 1.5, 11)[:, None]]]
    assert result.status == design.SCANNED
    assert result.energy == pytest.approx(min(e.energy for e in scanned if e.feasible), rel=1e-12)


def test_optimum_on_an_active_torque_bound_is_the_full_nlps():
    # A bound 3 % below the peak torque of the unconstrained optimum, started from that optimum: the
    # bound becomes active there, so the kernel's smaller NLP must bring in the samples where it binds.
    robot = preset("thesis-dynamics")
    free = design.optimize(design.DesignProblem(robot, (circle(),), metric="absolute"))
    d = design.Design(free.problem, free.x)
    bound = 0.97 * float(np.max(np.abs(d.drives["tau"])))
    problem = design.DesignProblem(robot, (circle(),), metric="absolute", margins=design.Margins(max_torque=bound))
    full, compiled = _same_optimum(problem, starts=[free.x])
    assert any(name.startswith("torque bound") for name in compiled.active)
    assert compiled.energy > free.energy


def test_problems_it_cannot_serve_are_refused():
    robot = preset("thesis-dynamics")
    region = design.DesignProblem(robot, (circle(),), parameters=("L1", "L2", "L3"), lower=(0.2, 0.2, 0.5),
                                  upper=(0.8, 0.8, 1.5), region=Cylinder(0.25, 0.9, 1.1))
    with pytest.raises(InputError, match="not per sample"):
        check(region)
    with pytest.raises(InputError, match="not per sample"):
        design.optimize(region, compiled=True)


def test_without_a_compiled_kernel_or_solver_it_says_so(thesis, monkeypatch):
    problem, _ = thesis
    monkeypatch.setattr(design_kernel.Batch, "compiled_loop", property(lambda self: None))
    with pytest.raises(InputError, match="could not be built.*without compiled=True"):
        DesignKernel(problem, design.Design)
    monkeypatch.undo()
    design_kernel._native.cache_clear()
    monkeypatch.setattr(design_kernel, "compiled_library", lambda *args, **kwargs: None)
    try:
        with pytest.raises(InputError, match="needs a C compiler.*without compiled=True"):
            DesignKernel(problem, design.Design)
    finally:
        design_kernel._native.cache_clear()  # the real one again for the other tests


def test_cli_refuses_compiled_region_design():
    code, out, err = run("optimize", "--compiled", "--workspace", "cylinder:0.25:0.9:1.1")
    assert_user_error(code, out, err, "compiled design kernel", "not per sample")


def test_cli_compiled_is_the_default_paths_optimum_and_ipopt_prints_nothing(thesis, capfd):
    # IPOPT runs through its C interface: anything it printed would land on the process's stdout.
    data, _ = run_json("optimize", "--compiled")
    assert capfd.readouterr().out == ""
    full = design.optimize(thesis[0])
    assert data["status"] == "Solve_Succeeded"
    assert data["optimum"] == pytest.approx(full.x[0], abs=1e-7)
    assert data["energy"] == pytest.approx(full.energy, rel=1e-9)

