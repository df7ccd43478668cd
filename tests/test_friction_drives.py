"""Joint friction and drives (spec §9, rrrt_runtime/dynamics.py friction variant, drives.py, energy.py).

Checked against what does not share their code:
- neutral parameters reproduce the frictionless, ideal-drive outputs exactly;
- viscous friction on the actuated joints changes τ by exactly F_v θ̇1;
- the power balance with friction at every sample (drive power = d(KE + PE)/dt of the
  virtual-work reference + the friction's heat) and over a closed cycle (net drive work = heat);
- passive friction through the closed chain against the principle of virtual work: τ = τ0 −
  J_θ^-T J_q^T τ_f, with τ0 from the virtual-work reference and the joint Jacobians by central
  differences of the spec's closed-form IK written in NumPy (conftest), τ_f from the spec's formula;
- the load-dependent fixed point satisfies F_c = F_c0 + μ ρ |f| at its own reactions;
- the motor side against the spec's closed forms through the gear, in both power-flow directions.
"""
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_user_error, run, strict_json

import rrrt_runtime as rrrt
from rrrt_runtime import InputError
from rrrt_runtime.core.errors import RRRTWarning
from rrrt_runtime.core.tolerances import GOLDEN_TOL
from rrrt_runtime.model import dynamics
from rrrt_runtime.model.energy import trapezoid_weights
from rrrt_runtime.model.robot import Drive, Friction

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import virtual_work as vw_ref  # noqa: E402

#: Table 3-1 as the virtual-work reference's own parameters (slender rods are its default).
VW_PARAMS = {"L1": 0.4, "L2": 0.1, "L3": 0.8, "R": 0.4, "r": 0.1, "m": [2.0, 0.5, 2.0], "mp": 3.0}
FRICTION = Friction(actuated_coulomb=0.08, actuated_viscous=0.03, passive_coulomb=0.04, passive_viscous=0.01,
                    smoothing=0.05)
#: Two independent double-precision computations (see test_dynamics.py): ~1e-13 expected.
REL = 1e-9


def with_(robot, **changes):
    return dataclasses.replace(robot, **changes)


def spec_friction(qd, friction, coulomb_extra=0.0):
    """Spec §9, written again: τ_f = −(F_c tanh(q̇ / ω_s) + F_v q̇), actuated joint first."""
    fc = np.array([friction.actuated_coulomb] + [friction.passive_coulomb] * 4) + coulomb_extra
    fv = np.array([friction.actuated_viscous] + [friction.passive_viscous] * 4)
    return -(fc * np.tanh(qd / friction.smoothing) + fv * qd)


# --- neutral parameters and the simplest closed forms ---------------------------------------------

def test_neutral_friction_and_drive_change_nothing(thesis_dynamics):
    tr = rrrt.pick_and_place()
    ideal = rrrt.inverse_dynamics(thesis_dynamics, tr)
    neutral = rrrt.inverse_dynamics(with_(thesis_dynamics, friction=Friction(), drive=Drive()), tr)
    for name in dynamics.OUTPUT_NAMES:
        np.testing.assert_array_equal(getattr(neutral, name), getattr(ideal, name), err_msg=name)
    e, n = ideal.energies(), neutral.energies()
    assert all(n[name] == e[name] for name in e)
    # an ideal drive: the motor's electrical energies are the mechanical ones
    assert n["electrical"] == pytest.approx(e["positive"], rel=1e-13)
    assert n["electrical_bus"] == pytest.approx(e["bus"], rel=1e-13)
    np.testing.assert_array_equal(neutral.motor.motor_torque, ideal.tau)


def test_actuated_viscous_friction_adds_exactly_fv_theta1dot(thesis_dynamics):
    tr = rrrt.circle()
    ideal = rrrt.inverse_dynamics(thesis_dynamics, tr)
    fv = 0.37
    viscous = rrrt.inverse_dynamics(with_(thesis_dynamics, friction=Friction(actuated_viscous=fv)), tr)
    scale = np.abs(ideal.tau).max()
    assert np.abs(viscous.tau - ideal.tau - fv * ideal.qd[:, :, 0]).max() <= 1e-14 * scale
    np.testing.assert_array_equal(viscous.f, ideal.f)  # the chain's loads are the same


# --- energy ---------------------------------------------------------------------------------------------

def test_power_balance_with_friction_at_every_sample(thesis_dynamics):
    robot = with_(thesis_dynamics, friction=FRICTION)
    tr = rrrt.pick_and_place(samples=41)
    res = rrrt.inverse_dynamics(robot, tr)
    heat = -(res.tau_friction * res.qd).sum(axis=(1, 2))
    assert np.all(heat >= 0)
    for i in range(0, 41, 4):
        ref = vw_ref.inverse_dynamics(VW_PARAMS, tr.p[i], tr.pd[i], tr.pdd[i])
        drive = res.power[i].sum()
        scale = np.abs(res.power[i]).sum() + abs(ref["dKE"]) + abs(ref["dPE"]) + heat[i]
        assert abs(drive - ref["dKE"] - ref["dPE"] - heat[i]) <= REL * scale, i


def test_over_a_closed_cycle_the_drives_work_equals_the_heat(thesis_dynamics):
    res = rrrt.inverse_dynamics(with_(thesis_dynamics, friction=FRICTION), rrrt.circle())
    heat = res.friction_dissipation()
    assert heat["actuated"] > 0 and heat["passive"] > 0
    assert heat["total"] == pytest.approx(heat["actuated"] + heat["passive"], rel=1e-15)
    # the trapezoidal rule integrates both sides of the balance with the same weights
    assert res.energies()["net"] == pytest.approx(heat["total"], rel=1e-9)


# --- passive friction through the closed chain, against virtual work -------------------------------------

def joint_jacobians(np_model, geometry, p, h=1e-6):
    """∂q/∂p (3 legs, 5 joints, 3) by central differences of the NumPy closed-form IK."""
    cols = []
    for a in range(3):
        step = np.zeros(3)
        step[a] = h
        plus, minus = np_model.robot_ik(p + step, geometry)[0], np_model.robot_ik(p - step, geometry)[0]
        cols.append(np_model.angle_diff(plus, minus) / (2 * h))
    return np.stack(cols, -1)


def test_passive_friction_against_virtual_work(thesis_dynamics, np_model):
    robot = with_(thesis_dynamics, friction=FRICTION)
    rng = np.random.default_rng(11)
    for _ in range(6):
        p = np.array([0.1, -0.05, 1.0]) + rng.uniform(-0.1, 0.1, 3)
        pd, pdd = rng.normal(size=3), rng.normal(size=3)
        state = rrrt.inverse_dynamics_at(robot, p, pd, pdd)
        Jq = joint_jacobians(np_model, robot.geometry, p[None])  # (3, 5, 3)
        qd = Jq @ pd
        tau_f = np.array([spec_friction(qd[k], FRICTION) for k in range(3)])
        np.testing.assert_allclose(state.tau_friction, tau_f, rtol=1e-6, atol=1e-9)
        # virtual power: Σ_k τ_k δθ1_k + Σ_joints τ_f δq = (that of the frictionless drive torques τ0)
        tau0 = vw_ref.inverse_dynamics(VW_PARAMS, p, pd, pdd)["tau"]
        J_theta = Jq[:, 0, :]
        expected = tau0 - np.linalg.solve(J_theta.T, np.einsum("kja,kj->a", Jq, tau_f))
        change = np.abs(expected - tau0).max()
        assert change > 0.01  # friction matters here
        assert np.abs(state.tau - expected).max() <= 1e-6 * change + REL * np.abs(tau0).max()


def test_load_dependent_friction_is_a_fixed_point(thesis_dynamics):
    friction = dataclasses.replace(FRICTION, mu=0.15, pin_radius=0.01)
    res = rrrt.inverse_dynamics(with_(thesis_dynamics, friction=friction), rrrt.circle(samples=51))
    assert 1 < res.friction_iterations < 20
    load = np.linalg.norm(res.f, axis=-1)  # |f| at every joint (N, 3, 5)
    expected = np.array([[spec_friction(res.qd[i, k], friction, friction.mu * friction.pin_radius * load[i, k])
                          for k in range(3)] for i in range(len(load))])
    assert np.abs(res.tau_friction - expected).max() <= 1e-12 * np.abs(expected).max()
    plain = rrrt.inverse_dynamics(with_(thesis_dynamics, friction=FRICTION), rrrt.circle(samples=51))
    assert np.abs(res.tau - plain.tau).max() > 1e-3  # the load term is felt


def test_load_dependent_friction_that_diverges_warns_with_the_sample(thesis_dynamics):
    friction = dataclasses.replace(FRICTION, mu=5.0, pin_radius=2.0)
    with pytest.warns(RRRTWarning, match=r"sample \d+ .*did not converge in \d+ iterations"):
        rrrt.inverse_dynamics(with_(thesis_dynamics, friction=friction), rrrt.circle(samples=5))


# --- the motor side ----------------------------------------------------------------------------------

DRIVE = Drive(gear_ratio=12.0, gear_efficiency=0.9, rotor_inertia=3e-5, torque_constant=0.5, resistance=1.8,
              regeneration=0.6)


def test_motor_side_against_the_closed_forms(thesis_dynamics):
    res = rrrt.inverse_dynamics(with_(thesis_dynamics, drive=DRIVE), rrrt.circle())
    tau, qd1, qdd1, m = res.tau, res.qd[:, :, 0], res.qdd[:, :, 0], res.motor
    n, eta = DRIVE.gear_ratio, DRIVE.gear_efficiency
    motoring = tau * qd1 >= 0
    assert motoring.any() and (~motoring).any()  # both power-flow directions occur on the circle
    load = m.motor_torque - DRIVE.rotor_inertia * n * qdd1  # the rotor's share removed
    np.testing.assert_allclose(m.motor_speed, n * qd1, rtol=1e-15)
    # motoring: the motor delivers the joint's power plus the gear's loss; braking: the gear takes it
    np.testing.assert_allclose((load * m.motor_speed)[motoring], (tau * qd1)[motoring] / eta, rtol=1e-12)
    np.testing.assert_allclose((load * m.motor_speed)[~motoring], (tau * qd1)[~motoring] * eta, rtol=1e-12)
    np.testing.assert_allclose(m.current, m.motor_torque / DRIVE.torque_constant, rtol=1e-15)
    np.testing.assert_allclose(m.electrical_power, m.motor_torque * m.motor_speed
                               + DRIVE.resistance * m.current ** 2, rtol=1e-12)


def test_electrical_energy_against_its_definition(thesis_dynamics):
    res = rrrt.inverse_dynamics(with_(thesis_dynamics, drive=DRIVE), rrrt.circle())
    P = res.motor.electrical_power
    w = trapezoid_weights(res.trajectory.t)
    per_drive = np.maximum(P, 0) - DRIVE.regeneration * np.maximum(-P, 0)
    bus = P.sum(axis=1)
    e = res.energies()
    assert e["electrical"] == pytest.approx(float(w @ per_drive.sum(axis=1)), rel=1e-12)
    assert e["electrical_bus"] == pytest.approx(float(w @ (np.maximum(bus, 0) - DRIVE.regeneration * np.maximum(-bus, 0))),
                                                rel=1e-12)
    shared = rrrt.inverse_dynamics(with_(thesis_dynamics, drive=dataclasses.replace(DRIVE, shared_bus=True)),
                                   rrrt.circle()).energies()
    assert shared["electrical"] == pytest.approx(e["electrical_bus"], rel=1e-12)


# --- bad input -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, fragment", [
    (dict(actuated_coulomb=-0.1), "friction actuated_coulomb must be >= 0"),
    (dict(passive_viscous=-1e-3), "friction passive_viscous must be >= 0"),
    (dict(smoothing=0.0), "friction smoothing must be a speed > 0"),
    (dict(mu=float("nan")), "friction mu must be finite"),
])
def test_bad_friction_is_refused(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        Friction(**kwargs)


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(gear_ratio=0.0), "drive gear_ratio must be > 0"),
    (dict(gear_efficiency=1.2), "drive gear_efficiency must be in \\(0, 1\\]"),
    (dict(gear_efficiency=0.0), "drive gear_efficiency must be in \\(0, 1\\]"),
    (dict(regeneration=-0.1), "drive regeneration must be in \\[0, 1\\]"),
    (dict(torque_constant=0.0), "drive torque_constant must be > 0"),
    (dict(resistance=-1.0), "drive resistance must be >= 0"),
    (dict(rated_torque=0.0), "drive rated_torque must be > 0"),
    (dict(shared_bus="yes"), "drive shared_bus must be true or false"),
    (dict(rated_torque=2.0, peak_torque=1.5), "drive peak_torque \\(1.5 N·m\\) must be at least rated_torque"),
])
def test_bad_drive_is_refused(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        Drive(**kwargs)


ROBOT = ("[geometry]\nL1 = 0.4\nL2 = 0.1\nL3 = 0.8\nR = 0.4\nr = 0.1\n"
         "[masses]\nlink1 = 2.0\nlink2 = 0.5\nlink3 = 2.0\nplatform = 3.0\n")


@pytest.mark.parametrize("section, fragment", [
    ("[friction]\nactuated = { coulomb = -1.0 }\n", "actuated.coulomb|actuated_coulomb must be >= 0"),
    ("[friction]\npassive = 0.1\n", "passive must be a table"),
    ("[friction]\npassive = { static = 0.1 }\n", "unknown key 'static' in \\[friction\\] passive"),
    ("[drive]\ngear_efficiency = 1.5\n", "gear_efficiency must be in"),
    ("[drive]\nvoltage = 48\n", "unknown key 'voltage' in \\[drive\\]"),
])
def test_bad_friction_and_drive_files_are_refused(tmp_path, section, fragment):
    path = tmp_path / "robot.toml"
    path.write_text(ROBOT + section)
    code, out, err = run("dynamics", "--robot", path, "--brief", "--json")
    assert_user_error(code, out, err, "robot.toml")
    import re
    assert re.search(fragment, err), err


# --- sizing ----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def servo():
    return rrrt.preset("thesis-dynamics-servo")


@pytest.fixture(scope="module")
def sizing(servo):
    from rrrt_runtime.analysis.sizing import size

    return size(servo, list(CYCLE()))


def CYCLE():
    """Two pick-and-place cycles one after the other, both from rest at the same pick point: they join."""
    return rrrt.pick_and_place(), rrrt.pick_and_place(lift=0.05)


def _cycle_motor(robot, n):
    """Motor torque and electrical energy of the CYCLE at gear ratio n,
    computed again from the drive's closed forms (spec §9) on the inverse dynamics."""
    d = dataclasses.replace(robot.drive, gear_ratio=n)
    torques, energy, time = [], 0.0, 0.0
    for tr in CYCLE():
        res = rrrt.inverse_dynamics(robot, tr)
        tau, qd1, qdd1 = res.tau, res.qd[:, :, 0], res.qdd[:, :, 0]
        eta = np.where(tau * qd1 >= 0, 1 / d.gear_efficiency, d.gear_efficiency)
        tm = tau * eta / n + d.rotor_inertia * n * qdd1
        pe = tm * n * qd1 + d.resistance * (tm / d.torque_constant) ** 2
        w = trapezoid_weights(tr.t)
        bus = pe.sum(axis=1)  # the preset's drives share a bus
        energy += float(w @ (np.maximum(bus, 0) - d.regeneration * np.maximum(-bus, 0)))
        torques.append((w, tm))
        time += tr.duration
    rms = max(math.sqrt(sum(float(w @ tm[:, k] ** 2) for w, tm in torques) / time) for k in range(3))
    return rms, energy


def test_sizing_checks_each_rating_with_its_margin(servo, sizing):
    assert servo.drive.shared_bus and len(sizing.motors) == 3
    for m in sizing.motors:
        assert set(m.checks) == {"rated_torque", "peak_torque", "max_speed"}
        c = m.checks["rated_torque"]
        assert c.value == m.rms_torque and c.margin == pytest.approx((1.27 - m.rms_torque) / 1.27)
        assert c.ok == (m.rms_torque <= 1.27)
    rms, energy = _cycle_motor(servo, servo.drive.gear_ratio)
    assert max(m.rms_torque for m in sizing.motors) == pytest.approx(rms, rel=1e-12)
    assert sizing.energies["electrical"] == pytest.approx(energy, rel=1e-12)


def test_best_gear_ratios_against_a_fine_scan(servo, sizing):
    hi = servo.drive.max_speed / max(np.abs(rrrt.inverse_dynamics(servo, tr).qd[:, :, 0]).max()
                                     for tr in CYCLE())
    ratios = np.geomspace(1.0, min(300.0, hi), 400)
    scan = np.array([_cycle_motor(servo, n) for n in ratios])
    step = ratios[1] / ratios[0]
    for column, found, value in ((0, sizing.gear_ratio_min_rms, sizing.rms_at_min),
                                 (1, sizing.gear_ratio_min_energy, sizing.energy_at_min)):
        best = int(np.argmin(scan[:, column]))
        # no scanned ratio is better, to the search's bracket in log n (|d log f / d log n| <= 2 here)
        assert value <= scan[best, column] * (1 + 2 * GOLDEN_TOL)
        assert ratios[max(best - 1, 0)] / step <= found <= ratios[min(best + 1, len(ratios) - 1)] * step
        assert value == pytest.approx(_cycle_motor(servo, found)[column], rel=1e-12)


def test_size_command_json_and_figure(tmp_path):
    code, out, err = run("size", "--preset", "thesis-dynamics-servo", "--trajectory", "circle", "--trajectory",
                         "circle", "--plot", tmp_path, "--json")
    assert code == 0, err
    import json
    data = json.loads(out)
    assert data["ok"] is True and data["unchecked_ratings"] == [] and len(data["motors"]) == 3
    assert data["motors"][0]["checks"]["peak_torque"]["margin_percent"] > 0
    assert (tmp_path / "motor_operating_points.png").read_bytes()[:4] == b"\x89PNG"


def test_sizing_a_robot_at_rest_is_its_holding_torque(servo, tmp_path):
    """At rest no gear ratio overspeeds the motor, and τ_m = τ / (η n) falls with n: both best ratios are
    the range's upper end, where the RMS torque is the present one scaled by n_now / n_max."""
    from rrrt_runtime.analysis.sizing import size
    from rrrt_runtime.core.defaults import GEAR_RATIO_RANGE

    rest = rrrt.circle(omega=0.0)
    result = size(servo, [rest])
    tau = rrrt.inverse_dynamics(servo, rest).tau
    n, n_max = servo.drive.gear_ratio, GEAR_RATIO_RANGE[1]
    for m in result.motors:
        k = m.leg - 1
        assert m.peak_speed == 0 and m.checks["max_speed"].margin == 1.0
        assert m.rms_torque == pytest.approx(abs(tau[0, k]) / (servo.drive.gear_efficiency * n), rel=1e-9)
    for ratio in (result.gear_ratio_min_rms, result.gear_ratio_min_energy):
        assert ratio == pytest.approx(n_max, rel=2 * GOLDEN_TOL)
    assert result.rms_at_min == pytest.approx(max(m.rms_torque for m in result.motors) * n / result.gear_ratio_min_rms,
                                              rel=1e-9)
    rrrt.to_csv(rest, tmp_path / "still.csv")
    for args in (["--trajectory-file", tmp_path / "still.csv"],
                 ["--trajectory", "pick-and-place", "--span", "0", "--lift", "0"]):
        code, out, err = run("size", *args, "--preset", "thesis-dynamics-servo", "--json")
        assert code == 0, err
        assert strict_json(out)["motors"][0]["checks"]["max_speed"]["margin_percent"] == 100.0


def test_size_needs_a_drive_with_ratings(tmp_path, servo):
    """Without a [drive] it sizes nothing: it reports the joint side (test_units); a drive needs ratings."""
    path = tmp_path / "robot.toml"
    path.write_text(ROBOT + "[drive]\ngear_ratio = 20.0\n")
    assert_user_error(*run("size", "--robot", path), "has no ratings")
    assert_user_error(*run("size", "--cycles", "0"), "cycles must be an integer >= 1")


# --- energy-optimal design with friction and drives ---------------------------------------------------

def test_design_evaluation_with_friction_and_drive_is_the_dynamics(servo):
    """evaluate() of a design equals the energies of inverse_dynamics on the robot with that design."""
    from rrrt_runtime.design.optimize import DesignProblem, evaluate

    problem = DesignProblem(servo, (rrrt.circle(),), ("L3", "gear_ratio"), (0.5, 5.0), (1.5, 100.0), "electrical")
    for x in ([0.8, 30.0], [1.0, 60.0]):
        robot = servo.with_geometry(L3=x[0])
        robot = dataclasses.replace(robot, drive=dataclasses.replace(robot.drive, gear_ratio=x[1]))
        expected = rrrt.inverse_dynamics(robot, rrrt.circle()).energies()
        e = evaluate(problem, x)
        assert e.feasible
        for name in ("positive", "electrical", "electrical_bus", "quadratic"):
            assert e.per_trajectory["circle"][name] == pytest.approx(expected[name], rel=1e-12), name


def test_gear_ratio_of_least_electrical_energy_agrees_with_the_sizing(servo):
    """IPOPT on the NLP (exact derivatives) and the sizing's golden-section search on the dynamics."""
    from rrrt_runtime.analysis.sizing import size
    from rrrt_runtime.design.optimize import DesignProblem, optimize

    result = optimize(DesignProblem(servo, (rrrt.circle(),), ("gear_ratio",), (1.0,), (300.0,), metric="electrical"))
    sizing = size(servo, [rrrt.circle()])
    assert result.x[0] == pytest.approx(sizing.gear_ratio_min_energy, rel=1e-5)
    assert result.energy == pytest.approx(sizing.energy_at_min, rel=1e-9)


def test_ratings_hold_at_the_optimum(servo):
    from rrrt_runtime.design.optimize import DesignProblem, Margins, optimize

    problem = DesignProblem(servo, (rrrt.circle(), rrrt.pick_and_place()), ("gear_ratio",), (5.0,), (300.0,),
                            metric="electrical", margins=Margins(ratings=True))
    result = optimize(problem)
    drive = dataclasses.replace(servo.drive, gear_ratio=float(result.x[0]))
    robot = dataclasses.replace(servo, drive=drive)
    torques, weights = [], []
    for tr in problem.trajectories:
        m = rrrt.inverse_dynamics(robot, tr).motor
        assert np.abs(m.motor_torque).max() <= drive.peak_torque * (1 + 1e-6)
        assert np.abs(m.motor_speed).max() <= drive.max_speed * (1 + 1e-6)
        torques.append(m.motor_torque)
        weights.append(trapezoid_weights(tr.t))
    rms = np.sqrt(np.concatenate(weights) @ np.concatenate(torques) ** 2 / sum(w.sum() for w in weights))
    assert np.all(rms <= drive.rated_torque * (1 + 1e-6))


@pytest.mark.parametrize("robot, kwargs, fragment", [
    ("thesis-dynamics", dict(parameters=("gear_ratio",), lower=(1.0,), upper=(10.0,)), "has no drive"),
    ("thesis-dynamics", dict(metric="electrical"), "has no drive"),
])
def test_design_problems_that_need_a_drive_say_so(robot, kwargs, fragment):
    from rrrt_runtime.design.optimize import DesignProblem

    with pytest.raises(InputError, match=fragment):
        DesignProblem(rrrt.preset(robot), (rrrt.circle(),), **kwargs)


def test_design_with_load_dependent_friction_is_refused(servo):
    from rrrt_runtime.design.optimize import DesignProblem

    robot = dataclasses.replace(servo, friction=dataclasses.replace(servo.friction, mu=0.1, pin_radius=0.01))
    with pytest.raises(InputError, match="load-dependent friction .* and the design optimisation"):
        DesignProblem(robot, (rrrt.circle(),))


# --- rrrt dynamics with friction and a drive ----------------------------------------------------------

def test_rrrt_dynamics_reports_friction_motor_and_electrical_energy(monkeypatch):
    from test_cli import run_json

    from rrrt_runtime.cli import dynamics as cli_dynamics

    data, _ = run_json("dynamics", "--preset", "thesis-dynamics-servo", "--samples", "101")
    heat = data["friction"]["dissipated"]
    assert heat["total"] == pytest.approx(data["energy"]["net"], rel=1e-9)  # closed cycle: the work is heat
    assert heat["actuated"] > 0 and heat["passive"] > 0 and "torque" in data["friction"]
    assert np.shape(data["motor"]["torque"]) == (101, 3) and "electrical" in data["energy"]
    brief, _ = run_json("dynamics", "--preset", "thesis-dynamics-servo", "--samples", "101", "--brief")
    monkeypatch.setattr(cli_dynamics, "CHUNK_SAMPLES", 16)  # the chunked path gives the same report
    chunked, _ = run_json("dynamics", "--preset", "thesis-dynamics-servo", "--samples", "101", "--brief")
    assert chunked["friction"]["dissipated"] == pytest.approx(brief["friction"]["dissipated"], rel=1e-12)
    assert chunked["energy"] == pytest.approx(brief["energy"], rel=1e-12)
    np.testing.assert_allclose(chunked["motor"]["power"], data["motor"]["power"], rtol=1e-12, atol=1e-12)
