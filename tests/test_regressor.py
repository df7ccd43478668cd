"""The dynamic regressor τ = Y π and the base parameters (spec §13).

- Y π (+ the torques of the platform force) equals the inverse dynamics: the public
  `inverse_dynamics` on the presets and on a robot with random per-leg links, and the dynamics
  Function itself at random parameter vectors (masses, first moments, inertias, friction, gravity,
  force) and random geometries. Y comes from virtual work (derive/regressor.py), the inverse
  dynamics from the legs cut open at their Hooke joints: two derivations, one answer.
- The base parameters reproduce Y π for random π at states other than those they were computed
  from; their count is the rank of Y by an SVD at another random set, and equals π's size less the
  rank of the symbolic grouping rules of derive/regressor.py, which span Y's null space.
- Bad input is an InputError or UnreachableError that says what was wrong.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime._generated import parameters, regressor as generated_regressor
from rrrt_runtime._generated.layout import GEOMETRY, INERTIAL, JOINT_COUNT, LEG_GEOMETRY
from rrrt_runtime.model.dynamics import PARAMETER_NAMES, inverse_dynamics_function
from rrrt_runtime.model.regressor import N_DYNAMIC, OUT_VALUES, _batch, random_states
from rrrt_runtime.model.robot import leg_entries, robot_from_dict

from derive import regressor as derivation

#: Two derivations of the same torques agree to round-off: the presets' torques to about 1e-15
#: relative; 1e-12 leaves margin for the closed-chain solves' conditioning, a wrong term shows at O(1).
AGREE = 1e-12
DYNAMICS_PRESETS = ("thesis-dynamics", "thesis-dynamics-servo")


def _torques_of(Y, pi):
    return np.einsum("nij,j->ni", Y, pi)


@pytest.mark.parametrize("name", DYNAMICS_PRESETS)
@pytest.mark.parametrize("branch", [rrrt.DEFAULT_BRANCH, [[1, -1, 1], [1, 1, 1]]], ids=["default", "elbow2-"])
def test_regressor_times_parameters_is_the_inverse_dynamics_on_the_presets(name, branch):
    robot, trajectory = rrrt.preset(name), rrrt.circle(samples=41)
    tau = rrrt.inverse_dynamics(robot, trajectory, branch=branch).tau
    Y = rrrt.regressor(robot, trajectory.p, trajectory.pd, trajectory.pdd, branch=branch)
    assert Y.shape == (41, 3, N_DYNAMIC)
    got = _torques_of(Y, rrrt.dynamic_parameters(robot)) + rrrt.force_torques(robot, trajectory.p, branch=branch)
    assert np.abs(got - tau).max() <= AGREE * np.abs(tau).max()
    # one state is the trajectory's sample
    np.testing.assert_array_equal(rrrt.regressor(robot, trajectory.p[7], trajectory.pd[7], trajectory.pdd[7], branch), Y[7])


def _random_inertia(rng, mass):
    """A physical inertia about the centre of mass: a box's, turned by a random rotation."""
    a, b, c = rng.uniform(0.01, 0.1, 3)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return rotation @ np.diag(mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])) @ rotation.T


def test_regressor_on_a_robot_with_random_per_leg_links(rng):
    """The public inverse dynamics of a robot file with a mass, centre of mass and inertia of its own
    for every link of every leg, per-leg L3, friction, a tilted gravity and a platform force."""
    masses = rng.uniform(0.3, 3.0, (3, 3))  # link, leg
    data = {
        "geometry": {"L1": 0.4, "L2": 0.1, "L3": [0.8, 0.83, 0.78], "R": 0.4, "r": 0.1},
        "masses": {f"link{j + 1}": masses[j].tolist() for j in range(3)} | {"platform": 2.5},
        "centre_of_mass": {f"link{j + 1}": {f"leg{k + 1}": rng.uniform(-0.1, 0.3, 3).tolist() for k in range(3)}
                           for j in range(3)},
        "inertia": {f"link{j + 1}": {f"leg{k + 1}": _random_inertia(rng, masses[j, k]).tolist() for k in range(3)}
                    for j in range(3)},
        "environment": {"gravity": [0.5, -0.3, -9.7], "platform_force": [3.0, -2.0, 5.0]},
        "friction": {"actuated": {"coulomb": 0.3, "viscous": 0.02}, "passive": {"coulomb": 0.05, "viscous": 0.004},
                     "smoothing": 0.2},
    }
    robot = robot_from_dict(data, "random links", "the test")
    trajectory = rrrt.circle(samples=31)
    tau = rrrt.inverse_dynamics(robot, trajectory).tau
    Y = rrrt.regressor(robot, trajectory.p, trajectory.pd, trajectory.pdd)
    pi = rrrt.dynamic_parameters(robot)
    tau_force = rrrt.force_torques(robot, trajectory.p)
    assert np.abs(_torques_of(Y, pi) + tau_force - tau).max() <= AGREE * np.abs(tau).max()
    # the force's share is not nothing, nor is any block of π's (so the check covers each)
    assert np.abs(tau_force).max() > 1e-3 * np.abs(tau).max()
    for block in (slice(0, 30), slice(30, 60), slice(60, 90), slice(90, 91), slice(91, 95)):
        part = pi.copy()
        part[np.setdiff1d(np.arange(N_DYNAMIC), np.arange(N_DYNAMIC)[block])] = 0
        assert np.abs(_torques_of(Y, part)).max() > 1e-3 * np.abs(tau).max(), block


def test_regressor_at_random_parameter_vectors_and_geometries(rng, random_data):
    """Y π + τ_F against the dynamics Function at random π (not necessarily physical: the torques are
    linear in it all the same), gravity, force and ω_s, random geometries in random units."""
    dynamics = inverse_dynamics_function(friction=True)
    for _ in range(4):
        robot = random_data.robot(rng)
        size = robot.geometry.scale
        P = random_data.poses(robot, 10, rng)
        PD, PDD = rng.normal(0, size, P.shape), rng.normal(0, 5 * size, P.shape)
        gravity, force, omega_s = rng.normal(0, 10, 3), rng.normal(0, 10, 3), rng.uniform(0.01, 2)
        robot = dataclasses.replace(robot, gravity=tuple(gravity), platform_force=tuple(force),
                                    friction=rrrt.Friction(smoothing=omega_s))
        pi = rng.uniform(-1, 1, N_DYNAMIC) * np.array([size ** {"kg": 0, "kg*m": 1, "kg*m^2": 2}.get(u, 0)
                                                       for u in rrrt.DYNAMIC_UNITS])
        named = dict(zip(rrrt.DYNAMIC_PARAMETERS, pi)) | dict(zip(GEOMETRY, robot.geometry.vector())) \
            | dict(zip(("gravity_x", "gravity_y", "gravity_z"), gravity)) \
            | dict(zip(("platform_force_x", "platform_force_y", "platform_force_z"), force))
        params = np.array([named[name] for name in PARAMETER_NAMES])
        friction = np.array([named[n] for n in ("actuated_coulomb", "actuated_viscous", "passive_coulomb",
                                                "passive_viscous")] + [omega_s, 0.0])
        Y = rrrt.regressor(robot, P, PD, PDD)
        tau_force = rrrt.force_torques(robot, P)
        for i in range(len(P)):
            tau = np.array(dynamics(p=P[i], pd=PD[i], pdd=PDD[i], params=params, branch=np.ones((2, 3)),
                                    friction=friction, load=np.zeros((3, 5)))["tau"]).ravel()
            # 6e-13 at worst over 200 such states: the random robots come closer to their singularities
            assert np.abs(Y[i] @ pi + tau_force[i] - tau).max() <= 1e-11 * np.abs(tau).max(), (robot.geometry, P[i])


def test_parameter_layout_is_the_generated_functions():
    """generated/parameters.py against the generated regressor's own shapes and the robot's Friction."""
    function = generated_regressor.regressor()
    assert function.size_out("Y") == (3, N_DYNAMIC) == (3, len(rrrt.DYNAMIC_PARAMETERS))
    assert function.size_in("legs") == (3 * len(LEG_GEOMETRY), 1) and function.size_in("q") == (3 * JOINT_COUNT, 1)
    assert parameters.LEG_PARAMETER_COUNT == len(INERTIAL)
    assert rrrt.DYNAMIC_PARAMETERS[:90] == tuple(f"leg{k}_{n}" for k in (1, 2, 3) for n in INERTIAL)
    assert rrrt.DYNAMIC_PARAMETERS[90:] == (parameters.PLATFORM_MASS, *parameters.FRICTION_PARAMETERS)
    assert set(parameters.FRICTION_PARAMETERS) <= {f.name for f in dataclasses.fields(rrrt.Friction)}
    assert sorted(parameters.BASE_ORDER) == list(range(N_DYNAMIC))
    assert parameters.PLATFORM_MASS in PARAMETER_NAMES  # the dynamics' own name for it


def test_dynamic_parameters_are_the_dynamics_parameters():
    robot = rrrt.preset("thesis-dynamics-servo")
    pi, params = rrrt.dynamic_parameters(robot), rrrt.parameter_vector(robot)
    for k in range(1, 4):
        for name in INERTIAL:
            assert pi[rrrt.DYNAMIC_PARAMETERS.index(f"leg{k}_{name}")] == params[PARAMETER_NAMES.index(f"leg{k}_{name}")]
    assert pi[rrrt.DYNAMIC_PARAMETERS.index("m_platform")] == robot.inertial.platform_mass == 3.0
    assert pi[-4:].tolist() == [0.05, 0.0, 0.01, 0.001]  # the preset file's friction
    # link 3 of leg 2, a slender rod of 2 kg and 0.8 m: h = m L / 2, Izz about its end m L² / 3
    assert pi[rrrt.DYNAMIC_PARAMETERS.index("leg2_hx3")] == pytest.approx(0.8, rel=1e-15)
    assert pi[rrrt.DYNAMIC_PARAMETERS.index("leg2_Izz3")] == pytest.approx(2 * 0.64 / 3, rel=1e-15)
    assert len(rrrt.DYNAMIC_UNITS) == N_DYNAMIC


def test_load_dependent_friction_is_not_in_pi():
    robot = rrrt.preset("thesis-dynamics-servo")
    loaded = dataclasses.replace(robot, friction=dataclasses.replace(robot.friction, mu=0.1, pin_radius=0.01))
    with pytest.warns(rrrt.RRRTWarning, match="load-dependent .* not linear"):
        pi = rrrt.dynamic_parameters(loaded)
    np.testing.assert_array_equal(pi, rrrt.dynamic_parameters(robot))


# --- base parameters -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def base(once):
    return once("base-thesis-dynamics", lambda: rrrt.base_parameters(rrrt.preset("thesis-dynamics")))


def test_base_regressor_reproduces_the_torques_at_other_states(base, rng):
    robot = rrrt.preset("thesis-dynamics")
    P, PD, PDD = random_states(robot, 30, seed=11)
    Y = rrrt.regressor(robot, P, PD, PDD)
    Y_b = base.base_regressor(Y)
    assert Y_b.shape == (30, 3, base.count)
    for pi in [rrrt.dynamic_parameters(robot), *rng.uniform(-1, 1, (5, N_DYNAMIC))]:
        tau = _torques_of(Y, pi)
        assert np.abs(_torques_of(Y_b, base.values(pi)) - tau).max() <= AGREE * np.abs(tau).max()


def _rank(W, tol=1e-9):
    """Rank of W with unit-norm nonzero columns: singular values above tol times the largest."""
    norms = np.linalg.norm(W, axis=0)
    W = W[:, norms > 1e-12 * norms.max()] / norms[norms > 1e-12 * norms.max()]
    s = np.linalg.svd(W, compute_uv=False)
    return int((s > tol * s[0]).sum()), s


def test_base_parameter_count_is_the_rank_of_y_at_other_states(base):
    robot = rrrt.preset("thesis-dynamics")
    W = rrrt.regressor(robot, *random_states(robot, 60, seed=5)).reshape(-1, N_DYNAMIC)
    rank, s = _rank(W)
    assert rank == base.count == 41
    assert s[rank - 1] > 1e3 * 1e-9 * s[0] and (rank == len(s) or s[rank] < 1e-12 * s[0])  # a clear gap
    assert base.margin[0] > 1e6 * base.margin[1]  # QR's too


def _rule_vectors(robot):
    """The grouping rules of derive/regressor.py for every leg, at the robot's geometry: (N_DYNAMIC, rules)."""
    columns = []
    for k in range(3):
        leg = dict(zip(LEG_GEOMETRY, leg_entries(robot.geometry.vector(), k)))
        values = {derivation.L1: leg["L1"], derivation.L2: leg["L2"], derivation.L3: leg["L3"]}
        for _, direction in derivation.grouping_rules():
            d = np.array(direction.subs(values), dtype=float).ravel()
            v = np.zeros(N_DYNAMIC)
            v[30 * k:30 * k + 30], v[rrrt.DYNAMIC_PARAMETERS.index("m_platform")] = d[:30], d[30]
            columns.append(v)
    return np.column_stack(columns)


@pytest.mark.parametrize("per_leg_L3", [False, True])
def test_grouping_rules_span_the_null_space_of_y(per_leg_L3, base):
    """The symbolic rules (unseen parameters, masses at joints, the tip that moves with the platform,
    link 3's axis) are null directions of the numerical Y, and as many as π's size less the count."""
    robot = rrrt.preset("thesis-dynamics")
    if per_leg_L3:
        robot = robot.with_geometry(L3=(0.78, 0.8, 0.84))
        result = rrrt.base_parameters(robot, seed=3)
    else:
        result = base
    N = _rule_vectors(robot)
    assert np.linalg.matrix_rank(N) == N.shape[1] == 3 * 18
    assert N.shape[1] == N_DYNAMIC - result.count
    W = rrrt.regressor(robot, *random_states(robot, 20, seed=9)).reshape(-1, N_DYNAMIC)
    assert np.abs(W @ N).max() <= AGREE * np.abs(W).max() * np.abs(N).max()
    # the combinations annihilate them: every rule is a dependency the base parameters fold away
    assert np.abs(result.combination @ N).max() <= 1e-10 * np.abs(N).max()
    # the parameters that appear in no base parameter are the rules' single entries (links 1 and 2's unseen)
    single = sorted(int(np.flatnonzero(v)[0]) for v in N.T if np.count_nonzero(v) == 1)
    assert list(result.unidentifiable) == single


@pytest.mark.parametrize("per_leg_L3", [False, True])
def test_combinations_are_the_ones_the_grouping_rules_imply(per_leg_L3, base):
    """With the rules' null directions N split into the base rows N_b and the dependent rows N_d,
    K N = 0 and K_b = I give K_d = −N_b N_d⁻¹: the exact coefficients (L1², 1/L3, ...), here at the
    robot's lengths, which the numerical combinations must equal."""
    robot = rrrt.preset("thesis-dynamics")
    result = base
    if per_leg_L3:
        robot = robot.with_geometry(L3=(0.78, 0.8, 0.84))
        result = rrrt.base_parameters(robot, seed=3)
    N = _rule_vectors(robot)
    implied = -N[list(result.independent)] @ np.linalg.inv(N[list(result.dependent)])
    np.testing.assert_allclose(result.combination[:, list(result.dependent)], implied, rtol=0, atol=1e-12)  # 5e-14 seen


def test_base_parameters_fold_as_the_closed_forms_say(base):
    """Closed forms of the thesis robot (L1 = 0.4, L2 = 0.1, L3 = 0.8 m): link 1's Izz takes L1² of link
    2's mass, the platform mass the first moment of each link 3 over L3 (half of a rod's mass)."""
    row = dict(zip(base.base_names, base.combination))
    index = rrrt.DYNAMIC_PARAMETERS.index
    assert row["leg1_Izz1"][index("leg1_m2")] == pytest.approx(0.4**2, rel=1e-9)
    assert row["leg2_hx2"][index("leg2_m3")] == pytest.approx(0.1, rel=1e-9)
    assert [row["m_platform"][index(f"leg{k}_hx3")] for k in (1, 2, 3)] == pytest.approx([1 / 0.8] * 3, rel=1e-9)
    assert base.expressions[base.base_names.index("leg3_hy2")] == "leg3_hy2 + leg3_hz3"
    assert all(name in base.base_names for name in ("actuated_coulomb", "actuated_viscous", "passive_coulomb",
                                                    "passive_viscous"))


def test_base_parameters_are_reproducible(base):
    again = rrrt.base_parameters(rrrt.preset("thesis-dynamics"))
    assert again.independent == base.independent and again.expressions == base.expressions
    np.testing.assert_array_equal(again.combination, base.combination)


# --- derive's proofs can fail -----------------------------------------------------------------------

def test_grouping_rule_proof_rejects_a_wrong_rule():
    wrong = derivation.grouping_rules()[:1] + [("link3's m unseen", derivation._direction({"m3": 1}))]
    with pytest.raises(AssertionError, match="link3's m unseen"):
        derivation.prove_grouping_rules(wrong)


def test_emitted_check_rejects_a_wrong_regressor(tmp_path):
    """derive's check of the emitted function (run by `make derive`) fails on a regressor whose
    friction columns use twice the smoothing speed."""
    generated = Path(derivation.__file__).resolve().parents[1] / "generated"
    for path in generated.glob("*.py"):
        (tmp_path / path.name).write_text(path.read_text())
    assert derivation.check_emitted(tmp_path, states=5) < 1e-12
    text = (tmp_path / "regressor.py").read_text()
    line = "    omega_s, = ca.vertsplit(smoothing)\n"
    assert line in text
    (tmp_path / "regressor.py").write_text(text.replace(line, line + "    omega_s = 2 * omega_s\n"))
    with pytest.raises(AssertionError, match="differs from the cut-chain"):
        derivation.check_emitted(tmp_path, states=5)


# --- bad input -------------------------------------------------------------------------------------

def test_regressor_into_a_callers_buffer():
    """out= gives Y bit for bit as a new array, in the scalar (< 64 states) and the vector loop, as a
    view of out; OUT_VALUES a state suffice (the batch's own count) and fewer do not."""
    robot = rrrt.preset("thesis-dynamics-servo")
    trajectory = rrrt.circle(samples=200)
    assert _batch().out_size == OUT_VALUES
    out = np.full(OUT_VALUES * 200, -1.0)
    for n in (5, 200, 30):  # the last reuses the larger buffer for a shorter chunk
        states = trajectory.p[:n], trajectory.pd[:n], trajectory.pdd[:n]
        into = rrrt.regressor(robot, *states, out=out)
        assert np.shares_memory(into, out)
        np.testing.assert_array_equal(into, rrrt.regressor(robot, *states))
    with pytest.raises(rrrt.InputError, match=f"out must be .* at least {OUT_VALUES * 200} values"):
        rrrt.regressor(robot, trajectory.p, trajectory.pd, trajectory.pdd, out=np.empty(OUT_VALUES * 200 - 1))


def test_bad_input_is_reported():
    robot = rrrt.preset("thesis-dynamics")
    with pytest.raises(rrrt.InputError, match="p must have shape"):
        rrrt.regressor(robot, [0.2, 0.0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(rrrt.InputError, match="the same number of states"):
        rrrt.regressor(robot, [[0.2, 0, 1], [0.1, 0, 1]], [[0, 0, 0]], [[0, 0, 0]])
    with pytest.raises(rrrt.InputError, match="pd .* finite"):
        rrrt.regressor(robot, [0.2, 0, 1], [np.nan, 0, 0], [0, 0, 0])
    with pytest.raises(rrrt.UnreachableError, match="leaves the workspace"):
        rrrt.regressor(robot, [0.2, 0, 5.0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(rrrt.UnreachableError, match=r"state 2 of 2 \(p = \[0.2, 0.0, 5.0\] m\)"):
        rrrt.regressor(robot, [[0.2, 0, 1], [0.2, 0, 5]], np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(rrrt.InputError, match="no inertial data|masses"):
        rrrt.dynamic_parameters(rrrt.preset("thesis-kinematics"))
    with pytest.raises(rrrt.InputError, match="states must be an integer >= 32, got 10"):
        rrrt.base_parameters(robot, states=10)


def test_base_parameters_results_check_their_input(base):
    with pytest.raises(rrrt.InputError, match=r"pi \(the dynamic parameters\) must have shape \(95,\)"):
        base.values(np.ones(94))
    with pytest.raises(rrrt.InputError, match=r"Y must be a regressor: an array of numbers with 95 columns, got shape \(3, 41\)"):
        base.base_regressor(np.ones((3, 41)))
    with pytest.raises(rrrt.InputError, match="with 95 columns, got 'x'"):
        base.base_regressor("x")
    with pytest.raises(rrrt.InputError, match="Y must be finite"):
        base.base_regressor(np.full((3, 95), np.inf))
    with pytest.raises(rrrt.InputError, match=r"p must be an array of numbers of shape \(N, 3\)"):
        rrrt.force_torques(rrrt.preset("thesis-dynamics"), [[0.2, 0], [1.0]])
    with pytest.raises(ValueError, match="read-only"):
        rrrt.base_parameters(rrrt.preset("thesis-dynamics"), states=40).combination[0, 0] = 2.0
