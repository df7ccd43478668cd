"""Results that used to come out wrong without a word: each case is checked against an independent computation."""
import signal

import numpy as np
import pytest
from conftest import read_terminal
from test_cli import run_json

from rrrt_runtime.core.tolerances import FK_SINGULAR
from rrrt_runtime.model.kinematics import forward_kinematics, inverse_kinematics


def _twin_measures(np_model, robot, p, theta1):
    """The FK measures from the NumPy twin's dF/dp and dF/dθ1 at p with the solution's own θ1."""
    dF_dp, dF_dt = np_model.robot_fk_jacobians(np.asarray(p)[None], np.asarray(theta1)[None], robot.geometry)
    norms = np.linalg.norm(dF_dp[0], axis=1)
    direct = abs(np.linalg.det(dF_dp[0] / norms[:, None]))
    inverse = (np.abs(dF_dt[0]) / (np.asarray(robot.geometry.L1) * norms)).min()
    sv = np.linalg.svd(dF_dp[0], compute_uv=False)
    return direct, inverse, sv[-1] / sv[0]


@pytest.mark.parametrize("theta1_deg, guess, singular", [
    # elbow (-, -, -): dF/dp nearly rank 2 there, which the elbow (+, +, +) check never saw
    ((-21.74444736747931, 52.08098937873674, -21.633711764481255), (-70, 90, -170), True),
    # well conditioned in its own mode; the elbow (+, +, +) Jacobian at that p is not
    ((-23.834411336173513, 0.756159279563155, -35.27077887001976), (26, 115, -260), False),
])
def test_fk_singular_flag_belongs_to_the_solution_itself(np_model, thesis_kinematics, theta1_deg, guess, singular,
                                                        tmp_path):
    theta1 = np.radians(theta1_deg)
    sol = forward_kinematics(thesis_kinematics, theta1, guess=guess)
    direct, inverse, ratio = _twin_measures(np_model, thesis_kinematics, sol.p, theta1)
    assert sol.direct == pytest.approx(direct, rel=1e-6) and sol.inverse == pytest.approx(inverse, rel=1e-6)
    assert sol.singular is singular
    assert bool(ratio < FK_SINGULAR) is singular  # the twin's σ_min / σ_max of dF/dp agrees
    path = tmp_path / "mm.toml"  # the fixture's robot, in mm, as a file
    g = thesis_kinematics.geometry
    path.write_text("[geometry]\n" + "".join(f"{k} = {getattr(g, k)[0]!r}\n"
                                             for k in ("L1", "L2", "L3", "R", "r")), encoding="utf-8")
    data, _ = run_json("fk", *theta1_deg, "--guess", *guess, "--robot", path)
    assert data["singular"] == [singular]
    assert data["singularity_measures"] == [{"direct": sol.direct, "inverse": sol.inverse}]


def test_fk_measures_match_the_twin_in_every_assembly_mode(np_model, random_data, rng):
    """Random robots, poses and elbows: the measures come from the mode's own θ1, not elbow (+, +, +)."""
    for _ in range(8):
        robot = random_data.robot(rng)
        for p in random_data.poses(robot, 3, rng):
            elbow = tuple(int(e) for e in rng.choice([-1, 1], 3))
            theta1 = inverse_kinematics(robot, p).actuated(elbow)
            sol = forward_kinematics(robot, theta1, guess=p)
            direct, inverse, _ = _twin_measures(np_model, robot, sol.p, theta1)
            assert sol.direct == pytest.approx(direct, rel=1e-6, abs=1e-12)
            assert sol.inverse == pytest.approx(inverse, rel=1e-6, abs=1e-12)
            assert sol.singular is not bool(direct > FK_SINGULAR and inverse > FK_SINGULAR)


def test_fk_measures_do_not_depend_on_the_length_unit(thesis_kinematics):
    theta1 = inverse_kinematics(thesis_kinematics, [60, 60, 300]).actuated((1, -1, 1))
    base = forward_kinematics(thesis_kinematics, theta1, guess=[60, 60, 300])
    g = thesis_kinematics.geometry
    for s in (1e-3, 1e3):
        robot = _scaled(thesis_kinematics, s)
        sol = forward_kinematics(robot, theta1, guess=base.p * s)
        assert sol.direct == pytest.approx(base.direct, rel=1e-9)
        assert sol.inverse == pytest.approx(base.inverse, rel=1e-9)


def _interrupted_while(args, running, sig):
    """(exit status, stdout, stderr) of `rrrt args`, its stderr on a pseudo-terminal, sent `sig` half a
    second after the progress bars show `running` (IPOPT under way), as a person watching them would."""
    import os
    import pty
    import subprocess
    import sys
    import time

    master, slave = pty.openpty()
    # A shell without job control starts background jobs with SIGINT ignored: give rrrt the default.
    proc = subprocess.Popen([sys.executable, "-m", "rrrt_runtime", *args], stdout=subprocess.PIPE, stderr=slave,
                            stdin=subprocess.DEVNULL, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(slave)
    err, sent = "", False
    for text in read_terminal(master):
        err += text
        if not sent and running in err:
            time.sleep(0.5)
            proc.send_signal(sig)
            sent = True
    os.close(master)
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, out, err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_optimize_with_status_130(sig):
    """Ctrl-C or kill (as a hang-up) while IPOPT runs ends the command (CasADi would turn it into a failed
    start and go on). 1001 samples: an IPOPT start takes about 30 iterations of 0.1-0.3 s here, so the
    signal arrives while it runs (its bar of starts never completes); a 3-point grid is enough to start it.
    (4001 samples tripled the set-up's cost before IPOPT and checked nothing more.)"""
    code, out, err = _interrupted_while(["optimize", "--samples", "1001", "--grid-step", "0.5"],
                                        "IPOPT from start 1", sig)
    assert code == 130, err
    assert err.rstrip().endswith("rrrt: interrupted") and "no start converged" not in err
    assert "IPOPT from start 2" not in err and "starts: 100%" not in err and out == ""


def test_a_signal_stops_plan_with_status_130(sig=signal.SIGTERM):
    """SIGTERM (as SIGINT and SIGHUP) while IPOPT runs: 'interrupted', not 'no feasible motion found
    (NonIpopt_Exception_Thrown)'."""
    code, out, err = _interrupted_while(["plan", "--waypoint", "0.2", "0", "1", "--waypoint", "-0.1", "0.1", "1.05",
                                         "--waypoint", "0.1", "0.1", "0.95", "--duration", "1", "--rest",
                                         "--intervals", "400"], "IPOPT on 400 intervals", sig)
    assert code == 130, err
    assert err.rstrip().endswith("rrrt: interrupted") and "no feasible motion" not in err and out == ""


# --- optimisation: never worse than what is already known ------------------------------------------

from rrrt_runtime import preset  # noqa: E402
from rrrt_runtime.core import defaults
from rrrt_runtime.design.optimize import SCANNED, DesignProblem, Margins, evaluate, optimize  # noqa: E402
from rrrt_runtime.model.trajectory import circle  # noqa: E402


@pytest.fixture(scope="module")
def base_radii():
    """R and r on a coarse circle: the case that returned a design worse than its start."""
    return DesignProblem(preset("thesis-dynamics"), (circle(samples=41),), ("R", "r"), (0.1, 0.05), (1.0, 0.5))


def test_base_radii_optimum_against_an_independent_grid(base_radii):
    result = optimize(base_radii)
    # 41 x 41: its step in R − r (which is all the model sees of R and r) is finer than the feasible windows
    grid = [evaluate(base_radii, [R, r]) for R in np.linspace(0.1, 1.0, 41) for r in np.linspace(0.05, 0.5, 41)]
    best = min((e for e in grid if e.feasible), key=lambda e: e.energy)
    assert evaluate(base_radii, result.x).energy == pytest.approx(result.energy, rel=1e-12)
    assert result.energy <= best.energy + 1e-6 * best.energy
    assert result.energy <= result.start.energy
    assert all(o.status for o in result.starts) and result.starts
    assert not result.from_scan and result.starts[0].accepted


def test_failed_starts_fall_back_to_the_best_scanned_design(base_radii, monkeypatch):
    monkeypatch.setattr(defaults, "IPOPT_MAX_ITER", 1)  # no start can converge
    result = optimize(base_radii, starts=[[0.3, 0.1], [0.4, 0.1], [0.6, 0.2]])
    known = [evaluate(base_radii, x) for x in ([0.3, 0.1], [0.4, 0.1], [0.6, 0.2], base_radii.start)]
    best = min((e for e in known if e.feasible), key=lambda e: e.energy)
    assert result.status == SCANNED and result.from_scan
    np.testing.assert_array_equal(result.x, best.x)
    assert result.energy == best.energy <= result.start.energy
    assert [o.status for o in result.starts] == ["Maximum_Iterations_Exceeded"] * len(result.starts)
    assert "Maximum_Iterations_Exceeded" in result.note and "no IPOPT start improved" in result.note


def test_a_converged_local_optimum_worse_than_the_start_is_not_returned(base_radii):
    """The reported case in small: IPOPT succeeds at a local optimum above the robot's own design."""
    result = optimize(base_radii, starts=[[0.8, 0.3]])
    (run,) = result.starts
    assert run.accepted and run.energy > result.start.energy  # the trap is there
    np.testing.assert_array_equal(result.x, base_radii.start)
    assert result.from_scan and result.energy == result.start.energy and result.saved == 0
    assert "Solve_Succeeded" in result.note and f"{run.energy:.6g}" in result.note


def test_time_budget_leaves_starts_unexplored_and_says_so(base_radii):
    starts = [[0.3, 0.1], [0.4, 0.1], [0.6, 0.2]]
    result = optimize(base_radii, starts=starts, time_budget=1e-3)
    assert len(result.starts) == 1  # the first always runs
    assert [np.asarray(x).tolist() for x in result.unexplored] == starts[1:]
    assert result.energy <= min(evaluate(base_radii, x).energy for x in starts)
    result = optimize(base_radii, starts=starts, max_starts=2)
    assert len(result.starts) + len(result.unexplored) == 3 and len(result.starts) <= 2
    for budget in ({"time_budget": 0.0}, {"max_starts": 0}):
        with pytest.raises(InputError, match="time budget > 0 s and at least one start"):
            optimize(base_radii, starts=starts, **budget)


def test_designs_beside_a_parallel_singularity_are_not_designs(base_radii):
    # The independent grid's cheapest design at |det| ≈ 5e-4: accepted only without the margin.
    x = [0.1225, 0.5]
    loose = DesignProblem(base_radii.robot, base_radii.trajectories, ("R", "r"), base_radii.lower,
                          base_radii.upper, margins=Margins(parallel=0.0))
    assert evaluate(loose, x).feasible and not evaluate(base_radii, x).feasible
    with pytest.raises(ValueError, match="parallel-singularity margin"):
        Margins(parallel=1.0)


def test_cli_reports_every_start_and_the_budget():
    data, _ = run_json("optimize", "--parameter", "R", "--parameter", "r", "--lower", "0.1", "--lower", "0.05",
                       "--upper", "1.0", "--upper", "0.5", "--samples", "41", "--max-starts", "1")
    assert len(data["starts"]) == 1 and data["starts"][0]["status"] == data["status"]
    assert data["starts"][0]["converged"] and data["note"] is None
    assert data["energy"] <= data["start"]["energy"]


# --- kinematics of robots of any size ----------------------------------------------------------------

from rrrt_runtime import InputError  # noqa: E402
from rrrt_runtime.model.kinematics import (  # noqa: E402
    forward_kinematics_all,
    forward_kinematics_trajectory,
    inverse_kinematics_batch,
    jacobian,
)


def _scaled(robot, s):
    g = robot.geometry
    return robot.with_geometry(**{name: tuple(np.multiply(getattr(g, name), s)) for name in ("L1", "L2", "L3", "R", "r")})


@pytest.mark.parametrize("exponent", [-150, -120, -90, -60, -30, -3, 3, 30, 60, 90])
def test_kinematics_is_the_same_at_every_scale(thesis_kinematics, exponent):
    """The kinematics is homogeneous in length: angles equal, positions scaled, J scaled by 1/s."""
    s = 10.0 ** exponent
    robot = _scaled(thesis_kinematics, s)
    poses = np.array([[60.0, 60.0, 300.0], [-60.0, 80.0, 350.0], [0.0, 0.0, 495.0]])  # the last singular
    for p in poses:
        ref, got = inverse_kinematics(thesis_kinematics, p), inverse_kinematics(robot, p * s)
        assert got.singular == ref.singular
        for a, b in zip(ref.legs, got.legs):
            assert a.singular == b.singular and len(a.branches) == len(b.branches)
            # at a singular leg an ulp of rounding in p / s moves θ2 by √ulp ~ 1e-8, at any scale
            atol = 1e-7 if a.singular else 1e-12
            for x, y in zip(a.branches, b.branches):
                np.testing.assert_allclose(y.q, x.q, rtol=0, atol=atol)
        Jr, Jg = jacobian(thesis_kinematics, p), jacobian(robot, p * s)
        assert Jg.singular == Jr.singular
        if np.isfinite(Jr.J).all():
            np.testing.assert_allclose(Jg.J * s, Jr.J, rtol=1e-12, atol=0)
            assert Jg.cond == pytest.approx(Jr.cond, rel=1e-10)
    batch_ref, batch = inverse_kinematics_batch(thesis_kinematics, poses), inverse_kinematics_batch(robot, poses * s)
    np.testing.assert_allclose(batch.q[:2], batch_ref.q[:2], rtol=0, atol=1e-12)
    assert (batch.singular == batch_ref.singular).all()
    for elbow in [(1, 1, 1), (-1, 1, -1)]:
        theta1 = inverse_kinematics(thesis_kinematics, poses[0]).actuated(elbow)
        ref = forward_kinematics(thesis_kinematics, theta1, guess=poses[0] + 5)
        got = forward_kinematics(robot, theta1, guess=(poses[0] + 5) * s)
        np.testing.assert_allclose(got.p / s, ref.p, rtol=1e-12, atol=0)
        assert got.singular == ref.singular and got.direct == pytest.approx(ref.direct, rel=1e-9)
    theta1 = inverse_kinematics(thesis_kinematics, poses[0]).actuated()
    modes_ref, modes = forward_kinematics_all(thesis_kinematics, theta1), forward_kinematics_all(robot, theta1)
    assert len(modes) == len(modes_ref)
    for a, b in zip(modes_ref, modes):
        np.testing.assert_allclose(b.p / s, a.p, rtol=0, atol=1e-12 * thesis_kinematics.geometry.scale)
        assert a.singular == b.singular
    path = poses[0] + np.linspace(0, 1, 5)[:, None] * [5.0, -5.0, 10.0]
    angles = inverse_kinematics_batch(thesis_kinematics, path).q[:, :, 0]
    np.testing.assert_allclose(forward_kinematics_trajectory(robot, angles, path[0] * s) / s,
                               forward_kinematics_trajectory(thesis_kinematics, angles, path[0]), rtol=1e-12)


@pytest.mark.parametrize("s", [1e-160, 1e-300, 1e-320])
def test_a_robot_too_small_for_doubles_is_refused(thesis_kinematics, s):
    """The squares of its lengths would underflow: FK found 1 assembly mode of 2 at 1e-300."""
    with pytest.raises(InputError, match="size max L1 \\+ max L2 \\+ max L3 \\+ max R \\+ max r = .* is below 1e-150"):
        _scaled(thesis_kinematics, s)


def test_the_workspace_is_the_same_at_every_scale_it_can_be_computed(thesis_kinematics):
    """Volume scaled by s³, GCI unchanged (a robot of size 7e-98); a size whose refined
    cells' volume underflows is refused, not reported as an empty workspace with GCI NaN."""
    from rrrt_runtime.analysis.workspace import workspace

    ref = workspace(thesis_kinematics, resolution=20, levels=1)
    s = 1e-100
    got = workspace(_scaled(thesis_kinematics, s), resolution=20, levels=1)
    assert got.volume / s**3 == pytest.approx(ref.volume, rel=1e-10)
    assert got.gci == pytest.approx(ref.gci, rel=1e-10)
    with pytest.raises(InputError, match="refined cells' volume .* underflow double precision"):
        workspace(_scaled(thesis_kinematics, 1e-120), resolution=20)


# --- further cases of the class, found by hunting --------------------------------------------------

def test_failing_given_starts_do_not_claim_the_box_is_infeasible():
    """IPOPT failing from infeasible starts proves nothing of the box: the message says what was tried."""
    from rrrt_runtime import ConvergenceError

    problem = DesignProblem(preset("thesis-dynamics"), (circle(samples=41),), ("R", "r"), (0.1, 0.05), (1.0, 0.5))
    box = DesignProblem(problem.robot, problem.trajectories, ("R", "r"), (0.95, 0.05), (1.0, 0.1))
    starts = [[0.97, 0.06]]
    assert not evaluate(box, starts[0]).feasible and not evaluate(box, box.start).feasible
    with pytest.raises(ConvergenceError, match="start designs given does") as caught:
        optimize(box, starts=starts)  # IPOPT cannot even evaluate the model there
    assert "no scanned design" not in str(caught.value) and "1 IPOPT start(s) ended 1 × " in str(caught.value)


def test_base_radii_enter_only_as_their_difference(random_data, rng):
    """The note on R and r is a fact of the model: random robots, designs shifted along R − r."""
    base = preset("thesis-dynamics")
    for _ in range(3):
        g = random_data.geometry(rng)
        scale = (base.geometry.L1[0] + base.geometry.L2[0]) / (g.L1[0] + g.L2[0])  # SI lengths near the preset's
        robot = base.with_geometry(L1=g.L1[0] * scale, L2=g.L2[0] * scale, L3=base.geometry.L3)
        problem = DesignProblem(robot, (circle(samples=21),), ("R", "r"), (0.1, 0.05), (1.0, 0.9),
                                margins=Margins(parallel=0.0))
        assert problem.notes and "R − r" in problem.notes[0]
        for R, r in rng.uniform([0.2, 0.1], [0.5, 0.4], (6, 2)):
            a, b = evaluate(problem, [R, r]), evaluate(problem, [R + 0.3, r + 0.3])
            assert a.feasible == b.feasible and a.worst_margin == pytest.approx(b.worst_margin, rel=1e-9, abs=1e-12)
            if a.feasible:
                assert b.energy == pytest.approx(a.energy, rel=1e-9)
    assert not DesignProblem(base, (circle(samples=21),), ("R",), (0.1,), (1.0,)).notes
