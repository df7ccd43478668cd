"""Tests of the forward dynamics and the simulation (rrrt_runtime/forward.py, rrrt simulate, --animate).

- ID -> FD round trip on random states of random robots (tests/test_dynamics.py's random_case);
- the mass matrix against the independent virtual-work reference: 1/2 ṗᵀ M ṗ is its kinetic energy,
  and M is symmetric positive definite;
- energy conservation of simulated free motion (τ = 0), measured by the reference's KE and PE;
- tracking: feedforward on the thesis circle, computed torque from an offset, a heavier controller
  model, the interpolated reference of a trajectory file;
- the animation's drawn joints against the conftest NumPy D-H twin;
- bad input, library and command line.

Tolerances: the round trip compares two evaluations of one model (rounding only, amplified by the
condition of M, ~1e2 away from singularities): 1e-10 relative. Simulated quantities are bounded by
the integrator's tolerance times the motion's scale, with the margins stated at each test.
"""
import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_user_error, run, run_json
from test_dynamics import random_case, reachable_states, reference_params

from rrrt_runtime import Friction, inverse_dynamics_at, preset
from rrrt_runtime.analysis.forward import (
    forward_dynamics_at,
    forward_dynamics_function,
    hermite_motion,
    mass_matrix_function,
    model_inputs,
    read_torques,
    simulate,
)
from rrrt_runtime.core.errors import InputError, UnreachableError
from rrrt_runtime.model.dynamics import DEFAULT_BRANCH, inverse_dynamics, parameter_vector
from rrrt_runtime.model.trajectory import Trajectory, circle, pick_and_place

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import virtual_work as vw_ref  # noqa: E402

TIGHT = {"rtol": 1e-10, "atol": 1e-12}


@pytest.fixture(scope="module")
def robots_with_states(np_model):
    rng = np.random.default_rng(20160310)
    cases = [(preset("thesis-dynamics"), reference_params(preset("thesis-dynamics")))]
    cases += [random_case(rng, general=i < 2) for i in range(3)]
    return [(robot, params, reachable_states(robot, rng, 5, np_model)) for robot, params in cases]


def test_inverse_then_forward_dynamics_recovers_the_acceleration(robots_with_states):
    worst = 0.0
    for robot, _, (P, PD, PDD) in robots_with_states:
        for p, pd, pdd in zip(P, PD, PDD):
            tau = inverse_dynamics_at(robot, p, pd, pdd).tau
            back = forward_dynamics_at(robot, p, pd, tau)
            err = np.abs(back - pdd).max() / np.abs(pdd).max()
            worst = max(worst, err)
            assert err <= 1e-10, (robot.name, p, pd, pdd, back)
    print(f"max relative round-trip error of p̈: {worst:.2e}")


def test_round_trip_with_speed_dependent_friction(robots_with_states):
    robot, _, (P, PD, PDD) = robots_with_states[0]
    robot = dataclasses.replace(robot, friction=Friction(0.3, 0.2, 0.05, 0.02, smoothing=0.05))
    for p, pd, pdd in zip(P, PD, PDD):
        state = inverse_dynamics_at(robot, p, pd, pdd)
        assert np.abs(state.tau_friction).max() > 1e-3  # friction does act
        back = forward_dynamics_at(robot, p, pd, state.tau)
        assert np.abs(back - pdd).max() <= 1e-10 * np.abs(pdd).max()


def test_load_dependent_friction_is_refused(thesis_dynamics):
    robot = dataclasses.replace(thesis_dynamics, friction=Friction(mu=0.1, pin_radius=0.01))
    with pytest.raises(InputError, match="load-dependent friction"):
        model_inputs(robot)
    with pytest.raises(InputError, match="load-dependent friction"):
        simulate(robot, circle(samples=5))


def test_mass_matrix_is_the_references_kinetic_energy_and_symmetric_positive_definite(robots_with_states):
    for robot, params, (P, PD, _) in robots_with_states:
        args = model_inputs(robot)
        for p, pd in zip(P, PD):
            M, h, A, b, J, _ = (np.asarray(v) for v in mass_matrix_function()(p, pd, args[0], DEFAULT_BRANCH))
            assert np.abs(M - M.T).max() <= 1e-10 * np.abs(M).max()
            assert np.linalg.eigvalsh((M + M.T) / 2).min() > 0
            ke = vw_ref.inverse_dynamics(params, p, pd, np.zeros(3))["KE"]
            assert 0.5 * pd @ M @ pd == pytest.approx(ke, rel=1e-10)
            # b is τ at zero acceleration, A its slope: an independent evaluation at some p̈
            pdd = np.array([1.0, -2.0, 3.0])
            np.testing.assert_allclose(A @ pdd + b.ravel(), inverse_dynamics_at(robot, p, pd, pdd).tau,
                                       rtol=1e-10, atol=1e-10 * np.abs(b).max())


def test_forward_dynamics_function_is_differentiable_in_every_parameter(thesis_dynamics):
    import casadi as ca

    f = forward_dynamics_function()
    params = ca.MX.sym("params", f.size1_in("params"))
    pdd = f(ca.DM([0.2, 0, 1]), ca.DM([0, 0.6, 0]), ca.DM([1, 2, 3]), params, DEFAULT_BRANCH)
    jac = ca.Function("j", [params], [ca.jacobian(pdd, params)])(parameter_vector(thesis_dynamics))
    assert np.isfinite(np.asarray(jac)).all()
    assert np.abs(np.asarray(jac)[:, :7]).max() > 0  # the geometry enters


def _energy(params, sim):
    out = [vw_ref.inverse_dynamics(params, p, pd, np.zeros(3)) for p, pd in zip(sim.p, sim.pd)]
    return np.array([o["KE"] for o in out]), np.array([o["PE"] for o in out])


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, 0.0, -9.81)])
def test_free_motion_conserves_energy(thesis_dynamics, gravity):
    robot = dataclasses.replace(thesis_dynamics, gravity=gravity)
    sim = simulate(robot, circle(samples=41), controller="none", duration=0.2, **TIGHT)
    assert np.abs(sim.tau).max() == 0
    ke, pe = _energy(dict(reference_params(robot)), sim)
    total = ke + pe
    drift = np.abs(total - total[0]).max() / (np.abs(ke).max() + np.abs(pe - pe[0]).max())
    print(f"energy drift with gravity {gravity}: {drift:.2e} relative")
    assert drift <= 1e-7  # rtol 1e-10 per step, a few thousand steps
    if gravity[2] != 0:
        assert pe[-1] < pe[0] - 1e-3  # it does fall


def test_feedforward_tracks_the_thesis_circle(thesis_dynamics):
    sim = simulate(thesis_dynamics, circle(), controller="feedforward", **TIGHT)
    print(f"feedforward error on the thesis circle: max {sim.max_error:.2e} m, rms {sim.rms_error:.2e} m, "
          f"{sim.integrator['steps']} steps")
    assert sim.t[-1] == 2.0 and sim.max_error <= 1e-6
    # the applied torques are the inverse dynamics of the reference
    ref = inverse_dynamics(thesis_dynamics, circle())
    np.testing.assert_allclose(sim.tau, ref.tau, rtol=0, atol=1e-9 * np.abs(ref.tau).max())
    # the plant's θ̇1 differ from the reference's by the tracking error (~1e-7 relative)
    assert sim.energies()["positive"] == pytest.approx(ref.energies()["positive"], rel=1e-6)


def test_computed_torque_removes_an_initial_offset(thesis_dynamics):
    sim = simulate(thesis_dynamics, circle(), controller="computed-torque", initial_offset=(0.01, 0, 0))
    assert sim.error[0] == pytest.approx(0.01, rel=1e-12)
    late = sim.error[sim.t >= 1.0].max()
    print(f"computed-torque error after 1 s: {late:.2e} m")
    assert late <= 1e-6


def test_pd_controller_converges_and_a_heavier_model_is_robust_under_computed_torque(thesis_dynamics):
    inertial = dataclasses.replace(thesis_dynamics.inertial, platform_mass=thesis_dynamics.inertial.platform_mass + 1)
    heavy = dataclasses.replace(thesis_dynamics, inertial=inertial)
    tr = circle(samples=61)
    pd = simulate(thesis_dynamics, tr, controller="pd", initial_offset=(0, 0.005, 0), duration=1.2)
    assert pd.error[0] == pytest.approx(0.005) and pd.error[pd.t >= 1.0].max() <= 1e-6
    # open loop the heavier model lifts the platform away within a fraction of a second
    wrong_ff = simulate(thesis_dynamics, tr, controller="feedforward", controller_robot=heavy, duration=0.3)
    wrong_ct = simulate(thesis_dynamics, tr, controller="computed-torque", controller_robot=heavy, duration=0.3)
    print(f"+1 kg controller model over 0.3 s: feedforward {wrong_ff.max_error:.2e} m, computed torque "
          f"{wrong_ct.max_error:.2e} m")
    assert wrong_ff.max_error > 1e-2  # the model error matters open loop
    assert wrong_ct.max_error < wrong_ff.max_error / 10  # and is mostly rejected in closed loop


def test_trajectory_file_is_interpolated_c2_and_tracked(thesis_dynamics):
    import casadi as ca

    tr = pick_and_place(samples=101)
    sampled = Trajectory("file", tr.t, tr.p, tr.pd, tr.pdd)  # as read from a file: no motion law
    t = ca.SX.sym("t")
    f = ca.Function("ref", [t], list(hermite_motion(sampled)(t, ca)))
    for i in (0, 37, 100):
        for value, field in zip(f(tr.t[i]), ("p", "pd", "pdd")):
            np.testing.assert_allclose(np.asarray(value).ravel(), getattr(tr, field)[i], rtol=0, atol=1e-12)
    for i in (20, 63):  # continuity of p, ṗ, p̈ across a knot
        left, right = f(tr.t[i] - 1e-9), f(tr.t[i] + 1e-9)
        for a, b, scale in zip(left, right, (1, 1, 10)):
            assert np.abs(np.asarray(a) - np.asarray(b)).max() <= 1e-6 * scale
    sim = simulate(thesis_dynamics, sampled, **TIGHT)
    assert "interpolation" in sim.reference and sim.max_error <= 1e-6


def test_falling_robot_stops_with_the_time_and_the_leg(thesis_dynamics):
    with pytest.raises(UnreachableError, match=r"stopped (at|between) t = [0-9.]+ s.*leg [123]"):
        simulate(thesis_dynamics, circle(samples=51, duration=2.0), controller="none")


def test_bad_simulation_input(thesis_dynamics, tmp_path):
    tr = circle(samples=21)
    with pytest.raises(InputError, match="gains must be > 0"):
        simulate(thesis_dynamics, tr, controller="computed-torque", kp=0)
    with pytest.raises(InputError, match="gains must be > 0"):
        simulate(thesis_dynamics, tr, controller="pd", kd=-1)
    with pytest.raises(UnreachableError, match="initial state"):
        simulate(thesis_dynamics, tr, initial_offset=(0, 0, 2.0))
    with pytest.raises(InputError, match="another geometry"):
        simulate(thesis_dynamics, tr, controller_robot=thesis_dynamics.with_geometry(L3=0.9))
    with pytest.raises(InputError, match="uses no model"):
        simulate(thesis_dynamics, tr, controller="none", controller_robot=thesis_dynamics)
    t = np.linspace(0, 1, 5)
    with pytest.raises(InputError, match="cover t = 0..1 s"):
        simulate(thesis_dynamics, tr, torques=(t, np.zeros((5, 3))))
    with pytest.raises(InputError, match=r"torque sample 1: tau_leg1 = 1e\+09 N·m is beyond 1e\+06 N·m"):
        simulate(thesis_dynamics, tr, torques=(2 * t, np.full((5, 3), 1e9)))
    with pytest.raises(InputError, match="finite"):
        simulate(thesis_dynamics, tr, torques=(2 * t, np.full((5, 3), np.nan)))
    with pytest.raises(InputError, match="not also"):
        simulate(thesis_dynamics, tr, controller="pd", torques=(2 * t, np.zeros((5, 3))))
    path = tmp_path / "tau.csv"
    path.write_text("t,tau1,tau2,tau3\n0,1,2,3\n1,1,2,inf\n")
    with pytest.raises(InputError, match="line 3"):
        read_torques(path)


# --- the animation ----------------------------------------------------------------------------------

def test_animation_draws_the_models_joints_and_bounds_its_frames(thesis_dynamics, np_model, tmp_path):
    from PIL import Image

    from rrrt_runtime.present.animate import StickAnimation

    tr = pick_and_place(samples=30)
    anim = StickAnimation(thesis_dynamics, tr.t, tr.p, reference=tr.p, max_frames=7)
    assert len(anim.frames) == 7 and anim.frames[0] == 0 and anim.frames[-1] == 29
    q = np_model.robot_ik(tr.p, thesis_dynamics.geometry)
    for j in (0, 4):
        anim.draw(j)
        i = anim.frames[j]
        hooke = []
        for k in range(3):
            frames = np_model.leg_frames(q[i, k], np_model.leg_vector(thesis_dynamics.geometry, k))
            expected = np.array([T[:3, 3] for T in frames[:4]])  # joints 1..4
            drawn = np.array(anim.lines[f"leg{k + 1}"].get_data_3d()).T
            np.testing.assert_allclose(drawn, expected, rtol=0, atol=1e-12)
            hooke.append(expected[3])
        np.testing.assert_allclose(np.array(anim.lines["platform"].get_data_3d()).T[:3], hooke, atol=1e-12)
        # the Hooke centres sit at p + Rz(phi_k) (r, 0, 0) (spec section 2)
        r = thesis_dynamics.geometry.r[0]  # the same on every leg
        np.testing.assert_allclose(hooke, tr.p[i] + r * np.column_stack([np.cos(np_model.PHI), np.sin(np_model.PHI),
                                                                        np.zeros(3)]), atol=1e-12)
    path = anim.save(tmp_path / "a.gif")
    assert Image.open(path).n_frames == 7


# --- the command line ---------------------------------------------------------------------------------

def test_simulate_json_reports_the_tracking_and_the_integrator(tmp_path):
    data, _ = run_json("simulate", "--controller", "computed-torque", "--initial-offset", "0.005", "0", "0",
                       "--samples", "41", "--csv", tmp_path / "s.csv", "--plot", tmp_path / "figs")
    assert data["controller"] == "computed-torque" and len(data["t"]) == 41
    error = np.linalg.norm(np.array(data["p"]) - np.array(data["p_ref"]), axis=1)
    np.testing.assert_allclose(data["error"], error, rtol=1e-12)
    assert data["max_error"] == pytest.approx(0.005) and data["rms_error"] < data["max_error"]
    assert data["integrator"]["method"] == "cvodes" and data["integrator"]["steps"] > 0
    assert set(data["energy"]) >= {"positive", "net", "quadratic"}
    assert np.array(data["tau"]).shape == (41, 3) and np.array(data["theta1"]).shape == (41, 3)
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == sorted(
        ["simulate_error.png", "simulate_torques.png", "simulate_path.png"])
    rows = (tmp_path / "s.csv").read_text().splitlines()
    assert rows[0].startswith("t [s],x [m],y [m],z [m]") and len(rows) == 42


def test_simulate_interpolates_a_trajectory_file_over_the_given_duration(tmp_path):
    from rrrt_runtime.model.trajectory import to_csv

    path = to_csv(pick_and_place(samples=101), tmp_path / "pp.csv")
    data, _ = run_json("simulate", "--trajectory-file", path, "--duration", "0.5", "--rtol", "1e-10",
                       "--atol", "1e-12")
    assert data["reference"].startswith("quintic Hermite") and data["t"][-1] == 0.5 and len(data["t"]) == 101
    assert data["max_error"] <= 1e-6
    assert_user_error(*run("simulate", "--trajectory-file", path, "--duration", "1.5"),
                      "samples up to t = 1 s", "cannot run to 1.5 s")


def test_simulate_applies_a_torque_file(thesis_dynamics, tmp_path):
    tr = circle(samples=401)
    tau = inverse_dynamics(thesis_dynamics, tr).tau
    path = tmp_path / "tau.csv"
    path.write_text("t,tau1,tau2,tau3\n" + "".join(",".join(repr(float(v)) for v in row) + "\n"
                                                   for row in np.column_stack([tr.t, tau])))
    data, _ = run_json("simulate", "--torques", path, "--samples", "41")
    # at the file's own times the applied torques are the file's; between them the linear
    # interpolation of the feedforward torques leaves the platform close to, not on, the reference
    # (open loop the circle is unstable: an error e-folds in ~0.3 s, so 2 s amplify it ~1000 times)
    np.testing.assert_allclose(data["tau"], tau[::10], rtol=1e-12)
    print(f"linearly interpolated feedforward torques: max error {data['max_error']:.2e} m")
    assert data["controller"] == "torques" and 1e-5 < data["max_error"] < 0.05


@pytest.mark.parametrize("argv, fragments", [
    (["--controller", "pd", "--kp", "0"], ["gains must be > 0", "--kp and --kd > 0"]),
    (["--initial-offset", "0", "0", "3"], ["initial state", "leg"]),
    (["--trajectory", "pick-and-place", "--duration", "0"], ["duration must be > 0"]),
    (["--animate", "x.mp4"], ["ending in .gif"]),
    (["--controller", "feedforward", "--kp", "400"], ["controller 'feedforward' has no feedback", "drop --kp"]),
    (["--kd", "40"], ["controller 'feedforward' has no feedback"]),
    (["--controller", "none", "--kp", "400", "--kd", "40"], ["controller 'none' has no feedback"]),
])
def test_simulate_bad_input_is_a_clear_error(argv, fragments):
    assert_user_error(*run("simulate", "--samples", "11", *argv), *fragments)


def test_simulate_refuses_a_controller_robot_of_another_geometry_and_short_torques(tmp_path):
    other = tmp_path / "other.toml"
    source = Path(__file__).resolve().parents[1] / "rrrt_runtime" / "presets" / "thesis-dynamics.toml"
    other.write_text(source.read_text().replace("L3 = 0.8", "L3 = 0.9"))
    assert "L3 = 0.9" in other.read_text()
    assert_user_error(*run("simulate", "--controller-robot", other, "--samples", "11"),
                      "another geometry", "only [masses]")
    short = tmp_path / "tau.csv"
    short.write_text("t,tau1,tau2,tau3\n0,1,1,1\n1,1,1,1\n")
    assert_user_error(*run("simulate", "--torques", short, "--samples", "11"), "cover t = 0..1 s",
                      "extend the --torques file")
    short.write_text("t,tau1,tau2,tau3\n0,1,1,1\n3,1,1,nan\n")
    assert_user_error(*run("simulate", "--torques", short, "--samples", "11"), "line 3", "finite")


def test_outputs_are_refused_before_any_work_without_force(tmp_path):
    for name in ("s.csv", "a.gif"):
        (tmp_path / name).write_text("keep")
    for option, name in (("--csv", "s.csv"), ("--animate", "a.gif")):
        assert_user_error(*run("simulate", option, tmp_path / name), "exists", "--force")
        assert_user_error(*run("dynamics", option, tmp_path / name), "exists", "--force")
        assert (tmp_path / name).read_text() == "keep"


def test_dynamics_animate_writes_a_bounded_gif(tmp_path):
    from PIL import Image

    from rrrt_runtime.core.defaults import ANIMATION_FRAMES

    code, _, err = run("dynamics", "--samples", "9", "--animate", tmp_path / "d.gif")
    assert code == 0, err
    assert Image.open(tmp_path / "d.gif").n_frames == min(9, ANIMATION_FRAMES)
