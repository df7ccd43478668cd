"""Natural frequencies of the platform (spec §12, issue 24 item 4), against references that share no
code with the runtime:

(a) rigid links: K_x = Jᵀ diag(k) J (spec §12's closed form) with J by central differences of the
    Pinocchio reference's closed-form IK, and M_x = Gᵀ M_q G + n² J_m Jᵀ J from Pinocchio's joint-space
    mass matrix of the tree (CRBA) and G = ∂q/∂p by central differences of the same IK;
(b) elastic links: the 3-D frame FEM of tests/reference/frame_model.py with masses (its docstring);
(c) physical laws: f ∝ √k with rigid links, f ∝ 1/√s when every mass scales by s, and the
    symmetry of the pose on the base axis.
"""
import math
import pickle
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import pinocchio as pin  # noqa: E402
import pinocchio_3rrrt as pin_ref  # noqa: E402
from frame_model import parallel_robot, section_properties  # noqa: E402
from test_cli import assert_user_error, run, run_json  # noqa: E402

import rrrt_runtime as rrrt  # noqa: E402
from rrrt_runtime.model.robot import Drive, Inertial, Material  # noqa: E402

THESIS = rrrt.preset("thesis-dynamics")
RIGID = replace(THESIS, sections=None)
#: The servo preset's drive (n = 30, J_m = 3e-5 kg m²) on the rigid thesis robot: rotors n² J_m = 0.027 kg m².
DRIVE = rrrt.preset("thesis-dynamics-servo").drive
POSES = ([0.2, 0.0, 1.0], [-0.1, 0.15, 0.9], [0.05, -0.2, 1.1])
#: Central-difference step of the references' derivatives, m: truncation ~h² ~ 1e-12, round-off ~1e-16 / h.
H = 1e-6


def reference_modes(K, M):
    """Frequencies (Hz, ascending) and unit directions (columns) of K v = ω² M v, by SciPy."""
    w, V = scipy.linalg.eigh(K, M)
    return np.sqrt(w) / (2 * np.pi), V / np.linalg.norm(V, axis=0)


def same_directions(V, W, tol):
    """Columns of V and W parallel (up to sign) within tol."""
    return np.all(np.abs(np.abs(np.sum(V * W, axis=0)) - 1) < tol)


def central_difference(f, p):
    """∂f/∂p (len(f), 3) at p."""
    return np.column_stack([(f(p + H * e) - f(p - H * e)) / (2 * H) for e in np.eye(3)])


# --- (a) rigid links: the closed form and Pinocchio's kinetic energy ---------------------------------------

def pinocchio_modes(robot, p):
    g = robot.geometry
    params = {"L1": g.L1, "L2": g.L2, "L3": g.L3, "R": g.R, "r": g.r, "phi": g.phi, "m": list(robot.inertial.masses),
              "mp": robot.inertial.platform_mass}
    prep = pin_ref.prepare(params)
    p = np.asarray(p, dtype=float)
    q = pin_ref.inverse_kinematics(prep.geometry, p)
    G = central_difference(lambda x: pin_ref.inverse_kinematics(prep.geometry, x), p)  # q̇ = G ṗ
    Mq = pin.crba(prep.model, prep.data, q)
    Mq = np.triu(Mq) + np.triu(Mq, 1).T  # CRBA fills the upper triangle
    J = prep.S.T @ G  # θ̇1 = J ṗ
    M = G.T @ Mq @ G
    if robot.drive is not None:
        M += robot.drive.gear_ratio ** 2 * robot.drive.rotor_inertia * J.T @ J
    return reference_modes(robot.actuated_stiffness * J.T @ J, M)


@pytest.mark.parametrize("robot", [RIGID, replace(RIGID, drive=DRIVE), RIGID.with_geometry(L3=(0.75, 0.8, 0.86))],
                         ids=["thesis", "with-rotors", "per-leg-L3"])
def test_rigid_links_match_the_closed_form_stiffness_and_pinocchio_mass(robot, random_data, rng):
    for p in [*POSES, *random_data.poses(robot, 3, rng)]:
        result = rrrt.modes(robot, p)
        f, V = pinocchio_modes(robot, p)
        assert np.abs(result.frequencies / f - 1).max() < 1e-7, p
        assert same_directions(result.directions, V, 1e-6), p


def test_rotors_lower_every_frequency_as_their_inertia_grows():
    """The rotors only add kinetic energy (n² J_m θ̇1²/2 ≥ 0): no frequency rises, and a heavier rotor
    lowers them further."""
    light = rrrt.modes(replace(RIGID, drive=DRIVE), POSES[1]).frequencies
    heavy = rrrt.modes(replace(RIGID, drive=replace(DRIVE, rotor_inertia=4 * DRIVE.rotor_inertia)), POSES[1]).frequencies
    assert np.all(heavy < light) and np.all(light < rrrt.modes(RIGID, POSES[1]).frequencies)


# --- (b) elastic links: the frame FEM with masses ----------------------------------------------------------

def legs_at(np_model, robot, p):
    """The legs' joint centres and axes and the links' section y axes at p, from the NumPy twin."""
    legs = []
    for k in range(3):
        leg = np_model.leg_vector(robot.geometry, k)
        T = np_model.leg_frames(np_model.leg_ik(np.asarray(p, dtype=float), leg)[0], leg)
        legs.append({"joints": [t[:3, 3] for t in T[:5]], "axes": [t[:3, 2] for t in T[:5]],
                     "y_axes": [t[:3, 1] for t in T[:3]]})
    return legs


def fem(np_model, robot, p, link_masses=True, elements=1, kind="rigid"):
    """(Frame, platform node) of the robot at p."""
    sections = [section_properties(s.shape, s.dims) for s in robot.sections]
    return parallel_robot(legs_at(np_model, robot, p), np.asarray(p, dtype=float), robot.actuated_stiffness,
                          robot.material.E, robot.material.G, sections,
                          robot.inertial.masses if link_masses else None, robot.inertial.platform_mass, elements, kind)


def fem_modes(np_model, robot, p, **options):
    """The FEM's three lowest frequencies (Hz) and the platform's unit directions in them (columns)."""
    frame, centre = fem(np_model, robot, p, **options)
    f, shapes = frame.modes(3)
    V = shapes[:, centre, :3].T
    return f, V / np.linalg.norm(V, axis=0)


@pytest.mark.parametrize("p", POSES)
def test_platform_mass_alone_matches_the_fem_exactly(np_model, p):
    """With massless links both models have the same K_x (the FEM's static condensation, exact) and
    M = m_p I: the frequencies agree to round-off."""
    robot = replace(THESIS, inertial=Inertial((0.0, 0.0, 0.0), 3.0))
    result = rrrt.modes(robot, p)
    f, V = fem_modes(np_model, robot, p, link_masses=False)
    assert np.abs(result.frequencies / f - 1).max() < 1e-8
    assert same_directions(result.directions, V, 1e-8)


@pytest.mark.parametrize("p", POSES[:2])
def test_stiff_links_with_masses_match_the_fem(np_model, p):
    """Links 1e6 times stiffer than the tubes: the FEM's links carry their mass rigidly, as the lumped
    model assumes, and the frequencies agree to the links' residual compliance (~1e-6); the runtime's
    rigid-link model is the limit."""
    robot = replace(THESIS, material=Material.from_nu(THESIS.material.E * 1e6, 0.33))
    f, V = fem_modes(np_model, robot, p)
    for model in (robot, RIGID):
        result = rrrt.modes(model, p)
        assert np.abs(result.frequencies / f - 1).max() < 1e-5
        assert same_directions(result.directions, V, 1e-5)


@pytest.mark.parametrize("p", POSES)
def test_elastic_links_match_the_fem_as_spec_12_defines_the_mass(np_model, p):
    """What the lumped model is, checked in the FEM, and how far the FEM's own modes are.

    1. The FEM's stiffness condensed to the platform (C⁻¹ from unit loads) and its link and platform
       masses moved as the rigid mechanism moves them (node velocities ∂x/∂p by central differences of
       the NumPy twin's kinematics: spec §12's T = ½ ṗᵀ M_x ṗ) give the runtime's frequencies to 1e-6.
    2. The FEM's own lowest modes (link masses on the link ends, "rigid" kind) are higher, by
       0.4-7.8 % at these poses (measured: at (0.2, 0, 1) 8.311, 10.18, 15.96 Hz against the runtime's
       7.876, 9.709, 15.89): in a platform mode the elastic links bend, and the masses near the base
       move less than the rigid mechanism would move them, so the lumped M_x overestimates the inertia
       and its frequencies err low (on the safe side for a frequency constraint).
    3. The links' distributed mass (4 consistent Euler–Bernoulli elements per link, converged to 1e-5
       against 16) moves them by less than 1 % more (measured at most 0.75 %, the third mode): the
       links' own bending modes lie far above the platform's (about 100 Hz for link 3, pinned-pinned),
       so their distributed inertia barely matters here. That is what the lumped model leaves out.
    """
    result = rrrt.modes(THESIS, p)
    frame, centre = fem(np_model, THESIS, p)
    P = np.asarray(p, dtype=float)

    # ∂(node positions)/∂p: the rigid mechanism's motion, into the nodes' translation DOFs (the
    # rotations carry no mass in the "rigid" kind).
    X = central_difference(lambda x: np.ravel(fem(np_model, THESIS, x)[0].nodes), P)
    T = np.zeros((6 * len(frame.nodes), 3))
    T[(6 * np.arange(len(frame.nodes))[:, None] + np.arange(3)).ravel()] = X
    M_rigid = T.T @ frame.mass() @ T
    C = np.column_stack([frame.solve({centre: np.r_[e, 0, 0, 0]})[centre, :3] for e in np.eye(3)])
    f, V = reference_modes(np.linalg.inv((C + C.T) / 2), M_rigid)
    assert np.abs(result.frequencies / f - 1).max() < 1e-6
    assert same_directions(result.directions, V, 1e-6)

    f_fem, _ = fem_modes(np_model, THESIS, p)
    gap = result.frequencies / f_fem - 1
    assert np.all(gap < 0) and np.all(gap > -0.10), gap
    if p == POSES[0]:  # the distributed FEM is the slowest part: one pose
        f_distributed, _ = fem_modes(np_model, THESIS, p, elements=4, kind="consistent")
        assert np.abs(f_distributed / f_fem - 1).max() < 0.01


# --- (c) physical laws --------------------------------------------------------------------------------------

def test_rigid_link_frequencies_scale_as_the_root_of_the_joint_stiffness():
    base = rrrt.modes(RIGID, POSES[1])
    stiffer = rrrt.modes(replace(RIGID, actuated_stiffness=9 * RIGID.actuated_stiffness), POSES[1])
    assert np.abs(stiffer.frequencies / base.frequencies - 3).max() < 1e-12
    assert same_directions(stiffer.directions, base.directions, 1e-12)


@pytest.mark.parametrize("robot", [THESIS, replace(THESIS, drive=DRIVE)], ids=["elastic", "elastic-with-rotors"])
def test_frequencies_scale_as_one_over_the_root_of_every_mass(robot):
    s = 4.0
    i = robot.inertial
    heavier = replace(robot, inertial=Inertial(tuple(s * m for m in i.masses), s * i.platform_mass),
                      drive=None if robot.drive is None else replace(robot.drive, rotor_inertia=s * robot.drive.rotor_inertia))
    base, scaled = rrrt.modes(robot, POSES[2]), rrrt.modes(heavier, POSES[2])
    assert np.abs(scaled.frequencies * math.sqrt(s) / base.frequencies - 1).max() < 1e-12
    assert same_directions(scaled.directions, base.directions, 1e-10)


@pytest.mark.parametrize("z", [0.9, 1.1])
def test_on_the_base_axis_the_horizontal_modes_coincide_and_the_third_is_vertical(z):
    """The robot's 3-fold symmetry about the z axis makes K_x and M_x isotropic in the x-y plane there."""
    result = rrrt.modes(THESIS, [0.0, 0.0, z])
    f, V = result.frequencies, result.directions
    vertical = int(np.argmax(np.abs(V[2])))
    horizontal = [k for k in range(3) if k != vertical]
    assert abs(f[horizontal[0]] / f[horizontal[1]] - 1) < 1e-10 and abs(abs(V[2, vertical]) - 1) < 1e-10


# --- the result and the batch ------------------------------------------------------------------------------

def test_modes_result_is_consistent_and_pickles():
    result = rrrt.modes(THESIS, POSES[0])
    K, M = result.stiffness, result.mass_matrix
    assert np.allclose(K @ rrrt.compliance(THESIS, POSES[0]).compliance, np.eye(3), atol=1e-9)
    omega2 = (2 * np.pi * result.frequencies) ** 2
    V = result.directions
    assert np.abs(K @ V - M @ V * omega2).max() < 1e-9 * np.abs(K).max()
    assert np.allclose(np.linalg.norm(V, axis=0), 1) and np.all(np.diff(result.frequencies) > 0)
    back = pickle.loads(pickle.dumps(result))
    for name in ("p", "frequencies", "directions", "stiffness", "mass_matrix"):
        assert np.array_equal(getattr(back, name), getattr(result, name))


def test_lowest_frequency_is_the_least_over_the_points_and_a_trajectory():
    points = [POSES[0], POSES[2], [0.0, 0.0, 1.0]]
    each = [rrrt.modes(THESIS, p).frequencies[0] for p in points]
    assert abs(rrrt.lowest_frequency(THESIS, points) / min(each) - 1) < 1e-12
    traj = rrrt.circle(samples=5)
    along = min(rrrt.modes(THESIS, p).frequencies[0] for p in traj.p)
    assert abs(rrrt.lowest_frequency(THESIS, traj) / along - 1) < 1e-12


STRETCHED = [0.0, 0.0, math.sqrt(1.3 ** 2 - 0.3 ** 2)]  # every leg fully stretched: L1 + L2 + L3 from its base joint


@pytest.mark.parametrize("call, error, fragment", [
    (lambda: rrrt.modes(rrrt.preset("thesis-kinematics"), POSES[0]), rrrt.InputError, "no [masses]"),
    (lambda: rrrt.modes(rrrt.preset("thesis-dynamics-servo"), POSES[0]), rrrt.InputError, "[stiffness]"),
    (lambda: rrrt.modes(THESIS, [0.0, 0.0, 5.0]), rrrt.UnreachableError, "cannot reach"),
    (lambda: rrrt.modes(THESIS, [0.0, 0.0, -1.0]), rrrt.UnreachableError, "below the base"),
    (lambda: rrrt.modes(THESIS, STRETCHED), rrrt.RRRTError, "singular"),
    (lambda: rrrt.modes(THESIS, [0.2, 0.0]), rrrt.InputError, "three finite numbers"),
    (lambda: rrrt.modes("thesis-dynamics", POSES[0]), rrrt.InputError, "robot must be a Robot"),
    (lambda: rrrt.modes(THESIS, POSES[0], elbow=(1, 0, 1)), rrrt.InputError, "each +1 or -1"),
    (lambda: rrrt.modes(replace(THESIS, inertial=Inertial((0.0, 0.0, 0.0), 0.0)), POSES[0]), rrrt.InputError,
     "not positive definite"),
    (lambda: rrrt.lowest_frequency(THESIS, np.zeros((0, 3))), rrrt.InputError, "points is empty"),
    (lambda: rrrt.lowest_frequency(THESIS, [[0.2, 0.0]]), rrrt.InputError, "N x 3"),
    (lambda: rrrt.lowest_frequency(THESIS, [POSES[0], [0.0, 0.0, 5.0]]), rrrt.UnreachableError,
     "point 2 of 2 (p = [0.0, 0.0, 5.0] m): leg 1 cannot reach"),
])
def test_bad_input_is_a_clear_error(call, error, fragment):
    with pytest.raises(error) as info:
        call()
    assert fragment in str(info.value)


# --- CLI -------------------------------------------------------------------------------------------------------

def test_cli_modes_json_and_text():
    data, _ = run_json("modes", "--pose", *POSES[1])
    result = rrrt.modes(THESIS, POSES[1])
    assert np.allclose(data["frequencies"], result.frequencies, rtol=1e-12)
    assert np.allclose(np.array(data["directions"]).T, result.directions, rtol=1e-12)
    assert data["unit"]["frequencies"] == "Hz" and "rigid motion" in data["note"]
    code, out, err = run("modes", "--pose", *POSES[1])
    assert code == 0, err
    assert "frequency (Hz)" in out and "lumped model" in out and "(-0.1, 0.15, 0.9) m" in out


@pytest.mark.parametrize("argv, fragment", [
    (["--preset", "thesis-dynamics-servo"], "[stiffness]"),
    (["--preset", "thesis-kinematics"], "no [masses]"),
    (["--pose", 0, 0, 5], "cannot reach"),
    (["--pose", *STRETCHED], "singular"),
])
def test_cli_modes_bad_input(argv, fragment):
    assert_user_error(*run("modes", *argv), fragment)
