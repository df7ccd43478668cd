"""Validation of the robot description for dynamics (rrrt_runtime/robot.py) and the `params` vector
the dynamics is evaluated with (rrrt_runtime/dynamics.py: parameter_vector).

Bad inertial data must be refused early, from the constructor and from a TOML file alike, with a
message naming what was wrong and what was expected; a robot without masses cannot run the dynamics;
a trajectory that leaves the workspace is refused at its first bad sample, naming the leg. The
slender-rod defaults of the COMs and inertias follow the lengths (spec section 6).
"""
import re

import casadi as ca
import numpy as np
import pytest

from rrrt_runtime import Geometry, Inertial, InputError, UnreachableError, load_robot
from rrrt_runtime._generated.layout import GEOMETRY
from rrrt_runtime.model.dynamics import PARAMETER_NAMES, inverse_dynamics, link_parameters, parameter_vector
from rrrt_runtime.model.trajectory import Trajectory, circle

# The thesis's Table 3-1 robot, as a TOML file; the tests append sections to it or replace lines.
BASE_TOML = """\
[geometry]
L1 = 0.4
L2 = 0.1
L3 = 0.8
R = 0.4
r = 0.1
[masses]
link1 = 2.0
link2 = 0.5
link3 = 2.0
platform = 3.0
"""
MASSES = (2.0, 0.5, 2.0)
NON_SYMMETRIC = [[0.01, 0.001, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.02]]
# symmetric, eigenvalues 0.03, -0.01 and 0.01: not positive semidefinite
INDEFINITE = [[0.01, 0.02, 0.0], [0.02, 0.01, 0.0], [0.0, 0.0, 0.01]]

#: Components of an inertia entry, as its parameter names spell them.
INERTIA = ("xx", "yy", "zz", "xy", "xz", "yz")


def entries(params, prefix, suffixes):
    """The entries of `params` named prefix + suffix, looked up in PARAMETER_NAMES (no offsets)."""
    params = np.asarray(params, dtype=float).ravel()
    return params[[PARAMETER_NAMES.index(prefix + s) for s in suffixes]]


def write(tmp_path, text, name="robot.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def toml_matrix(rows):
    return "[" + ", ".join("[" + ", ".join(repr(v) for v in row) + "]" for row in rows) + "]"


def still(p):
    """A trajectory of platform positions p (N, 3) at rest, 0.01 s apart."""
    p = np.asarray(p, dtype=float)
    return Trajectory("line", np.arange(len(p)) * 0.01, p, np.zeros_like(p), np.zeros_like(p))


# --- masses ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("link, index", [("link2", 1), ("platform", 3)])
def test_negative_mass_is_refused_by_the_constructor(link, index):
    masses = [*MASSES, 3.0]
    masses[index] = -0.5
    with pytest.raises(InputError, match=rf"mass of {link} must be a finite number >= 0 kg, got -0\.5"):
        Inertial(tuple(masses[:3]), masses[3])


def test_negative_mass_is_refused_from_a_file(tmp_path):
    path = write(tmp_path, BASE_TOML.replace("link2 = 0.5", "link2 = -0.5"))
    with pytest.raises(InputError, match=r"mass of link2 must be a finite number >= 0 kg, got -0\.5"):
        load_robot(path)


def test_non_finite_mass_is_refused():
    with pytest.raises(InputError, match="mass of link1"):
        Inertial((float("nan"), 0.5, 2.0), 3.0)


# --- inertia tensors -------------------------------------------------------------------------------

def test_non_symmetric_inertia_is_refused_by_the_constructor():
    with pytest.raises(InputError, match=r"inertia of link1 must be symmetric, got \[\[0\.01, 0\.001"):
        Inertial(MASSES, 3.0, inertia=(NON_SYMMETRIC, None, None))


def test_non_symmetric_inertia_is_refused_from_a_file(tmp_path):
    path = write(tmp_path, BASE_TOML + f"[inertia]\nlink1 = {toml_matrix(NON_SYMMETRIC)}\n")
    with pytest.raises(InputError, match="inertia of link1 must be symmetric"):
        load_robot(path)


def test_indefinite_inertia_is_refused_by_the_constructor():
    with pytest.raises(InputError, match=r"inertia of link3 must be positive semidefinite, got eigenvalues") as info:
        Inertial(MASSES, 3.0, inertia=(None, None, INDEFINITE))
    # the message shows the offending eigenvalue
    eigenvalues = [float(v) for v in re.findall(r"-?\d+\.\d+(?:e-?\d+)?", str(info.value).split("eigenvalues")[1])]
    assert min(eigenvalues) == pytest.approx(-0.01)


@pytest.mark.parametrize("value", [toml_matrix(INDEFINITE), "[-0.001, 0.02, 0.02]"], ids=["3x3", "diagonal"])
def test_indefinite_inertia_is_refused_from_a_file(tmp_path, value):
    path = write(tmp_path, BASE_TOML + f"[inertia]\nlink2 = {value}\n")
    with pytest.raises(InputError, match="inertia of link2 must be positive semidefinite"):
        load_robot(path)


def test_valid_inertia_from_a_file_reaches_the_params(tmp_path):
    """A full 3x3 tensor and a diagonal, as the file documents, land in params as xx yy zz xy xz yz."""
    full = [[0.003, 1e-4, 2e-4], [1e-4, 0.03, 3e-4], [2e-4, 3e-4, 0.028]]
    path = write(tmp_path, BASE_TOML + f"[inertia]\nlink1 = {toml_matrix(full)}\nlink3 = [0.001, 0.1, 0.1005]\n"
                 "[centre_of_mass]\nlink2 = [0.05, -0.01, 0.015]\n")
    robot = load_robot(path)
    for coms, inertias in _blocks(robot):
        np.testing.assert_array_equal(coms[1], [0.05, -0.01, 0.015])
        np.testing.assert_array_equal(inertias[0], [0.003, 0.03, 0.028, 1e-4, 2e-4, 3e-4])
        np.testing.assert_array_equal(inertias[2], [0.001, 0.1, 0.1005, 0.0, 0.0, 0.0])
    assert_barycentric(robot)


# --- robots and trajectories the dynamics cannot use -----------------------------------------------

def test_dynamics_of_a_robot_without_masses_says_masses_are_needed(thesis_kinematics):
    with pytest.raises(InputError, match=r"no \[masses\] section: dynamics needs the link and platform masses"):
        inverse_dynamics(thesis_kinematics, circle(samples=5))
    with pytest.raises(InputError, match="masses"):
        parameter_vector(thesis_kinematics)


def test_trajectory_leaving_the_workspace_names_the_first_sample_and_the_leg(thesis_dynamics, np_model):
    """Sideways along +y at z = 1 m: leg 3 runs out of reach first (the conftest NumPy twin of the IK,
    independent of the runtime, says at which sample), then leg 1."""
    y = np.linspace(0.0, 0.8, 81)
    P = np.column_stack([np.zeros_like(y), y, np.ones_like(y)])
    first = {}
    for k in range(3):
        q, _, _ = np_model.leg_ik(P, np_model.leg_vector(thesis_dynamics.geometry, k))
        bad = np.flatnonzero(np.isnan(q).any(axis=1))
        if bad.size:
            first[k + 1] = int(bad[0])
    leg = min(first, key=first.get)
    sample = first[leg]
    assert leg == 3 and 0 < sample < first[1]  # a single leg fails first, well inside the trajectory
    with pytest.raises(UnreachableError) as info:
        inverse_dynamics(thesis_dynamics, still(P))
    message = str(info.value)
    assert f"at sample {sample + 1} of 81 " in message and "leaves the workspace" in message, message  # from 1
    assert f"leg {leg} " in message and "leg 1 " not in message, message
    assert f"t = {sample * 0.01:.6g} s" in message, message


def test_trajectory_through_a_singular_pose_is_refused(thesis_dynamics):
    """Straight up to the fully stretched pose (every leg singular at once): refused at that sample."""
    # on the axis x_k = r - R for every leg; stretched when x_k^2 + z^2 = (L1 + L2 + L3)^2
    z = np.sqrt(1.3**2 - 0.3**2)
    P = np.column_stack([np.zeros(5), np.zeros(5), np.linspace(1.0, z, 5)])
    with pytest.raises(UnreachableError, match=r"at sample 5 of 5 .*leg 1 is singular"):
        inverse_dynamics(thesis_dynamics, still(P))


# --- slender-rod defaults in the parameter vector --------------------------------------------------

def _blocks(robot, geom=None):
    """Per leg: COMs (3, 3) and inertias about them (3, 6: xx yy zz xy xz yz) of links 1..3."""
    links = link_parameters(robot, geom)
    return [(links[k, :, 1:4], links[k, :, 4:]) for k in range(3)]


def assert_barycentric(robot, geom=None):
    """params holds, per leg and link, m, m c and the inertia about the frame origin, by the
    parallel-axis theorem I_O = I_C + m (|c|^2 E - c c^T) from link_parameters' m, c, I_C."""
    params = parameter_vector(robot, geom)
    for k in (1, 2, 3):
        for j, (m, *rest) in enumerate(link_parameters(robot, geom)[k - 1], start=1):
            c, (xx, yy, zz, xy, xz, yz) = np.array(rest[:3]), rest[3:]
            I_O = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]) + m * (c @ c * np.eye(3) - np.outer(c, c))
            names = ["m", "hx", "hy", "hz"] + ["I" + n for n in INERTIA]
            np.testing.assert_allclose(entries(params, f"leg{k}_", [n + str(j) for n in names]),
                                       [m, *(m * c), *I_O[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]],
                                       rtol=1e-15, atol=1e-17)


def rod(m, L):
    """Spec section 6: COM (L/2, 0, 0) and inertia diag(0, m L^2/12, m L^2/12) in frame j."""
    return np.array([L / 2, 0.0, 0.0]), np.array([0.0, m * L**2 / 12, m * L**2 / 12, 0.0, 0.0, 0.0])


def test_default_coms_and_inertias_follow_the_lengths(thesis_dynamics):
    robot = thesis_dynamics.with_geometry(L3=0.9)
    params = np.asarray(parameter_vector(robot)).ravel()
    np.testing.assert_array_equal(entries(params, "", [f"{name}_{k}" for name in ("L1", "L2", "L3", "R", "r", "phi")
                                                       for k in (1, 2, 3)]),
                                  [0.4] * 3 + [0.1] * 3 + [0.9] * 3 + [0.4] * 3 + [0.1] * 3 + list(robot.geometry.phi))
    for k in (1, 2, 3):
        np.testing.assert_array_equal(entries(params, f"leg{k}_", ("m1", "m2", "m3")), [2.0, 0.5, 2.0])
    np.testing.assert_array_equal(entries(params, "", ("m_platform",)), [3.0])
    np.testing.assert_array_equal(entries(params, "gravity_", "xyz"), [0, 0, -9.81])
    np.testing.assert_array_equal(entries(params, "platform_force_", "xyz"), [0, 0, 0])
    assert_barycentric(robot)
    for coms, inertias in _blocks(robot):
        for j, L in enumerate((0.4, 0.1, 0.9)):
            com, inertia = rod(MASSES[j], L)
            np.testing.assert_allclose(coms[j], com, rtol=1e-15, atol=0)
            np.testing.assert_allclose(inertias[j], inertia, rtol=1e-15, atol=0)
    # link 3: COM at 0.45 m, inertia 2 kg * 0.81 m^2 / 12 = 0.135 kg m^2
    assert _blocks(robot)[0][0][2, 0] == pytest.approx(0.45, rel=1e-15)
    assert _blocks(robot)[0][1][2, 1] == pytest.approx(0.135, rel=1e-15)


def test_default_coms_and_inertias_follow_each_legs_own_L3(thesis_dynamics):
    robot = thesis_dynamics.with_geometry(L3=(0.7, 0.8, 0.9))
    assert_barycentric(robot)
    for k, (coms, inertias) in enumerate(_blocks(robot)):
        com, inertia = rod(MASSES[2], (0.7, 0.8, 0.9)[k])
        np.testing.assert_allclose(coms[2], com, rtol=1e-15, atol=0)
        np.testing.assert_allclose(inertias[2], inertia, rtol=1e-15, atol=0)


def test_default_coms_and_inertias_follow_a_given_or_symbolic_geometry(thesis_dynamics):
    """parameter_vector(robot, geom): the defaults follow geom (the optimiser differentiates them)."""
    geom = ca.DM(Geometry((0.5, 0.52, 0.47), 0.2, (1.0, 1.1, 1.2), 0.4, 0.1).vector())  # L1 and L3 per leg
    assert_barycentric(thesis_dynamics, geom)
    for k, (coms, inertias) in enumerate(_blocks(thesis_dynamics, geom)):
        for j, L in enumerate(((0.5, 0.52, 0.47)[k], 0.2, (1.0, 1.1, 1.2)[k])):
            com, inertia = rod(MASSES[j], L)
            np.testing.assert_allclose(coms[j], com, rtol=1e-15, atol=0)
            np.testing.assert_allclose(inertias[j], inertia, rtol=1e-15, atol=0)
    sym = ca.SX.sym("geom", len(GEOMETRY))
    params = parameter_vector(thesis_dynamics, sym)
    d = ca.Function("d", [sym], [ca.jacobian(params, sym)])(ca.DM(thesis_dynamics.geometry.vector()))
    d = np.asarray(d)
    row, L3 = PARAMETER_NAMES.index("leg2_Iyy3"), [PARAMETER_NAMES.index(f"L3_{k}") for k in (1, 2, 3)]
    # about the origin, m L^2/12 + m (L/2)^2 = m L^2/3: d/dL3_2 = 2 m L3_2 / 3
    assert d[row, L3[1]] == pytest.approx(2 * MASSES[2] * 0.8 / 3, rel=1e-15)
    assert d[row, L3[0]] == 0.0 and d[row, L3[2]] == 0.0  # not the other legs' L3


def test_given_coms_and_inertias_do_not_follow_the_lengths(thesis_dynamics):
    I1 = ((0.003, 1e-4, 0.0), (1e-4, 0.03, 0.0), (0.0, 0.0, 0.028))
    robot = type(thesis_dynamics)(
        "given", thesis_dynamics.geometry, Inertial(MASSES, 3.0, com=((0.1, 0.01, 0.0), None, None),
                                                    inertia=(I1, None, None)))
    for geom in (None, ca.DM(Geometry(0.5, 0.2, 1.0, 0.4, 0.1).vector())):
        assert_barycentric(robot, geom)
        for coms, inertias in _blocks(robot, geom):
            np.testing.assert_array_equal(coms[0], [0.1, 0.01, 0.0])
            np.testing.assert_array_equal(inertias[0], [0.003, 0.03, 0.028, 1e-4, 0.0, 0.0])


def test_a_robot_built_from_lists_or_arrays_gives_the_same_params(thesis_dynamics):
    """The constructors accept lists and arrays (they validate them as such); the dynamics must too,
    and give the same params as for the tuples a TOML file produces."""
    from rrrt_runtime import Robot

    expected = np.asarray(parameter_vector(type(thesis_dynamics)(
        "tuples", thesis_dynamics.geometry,
        Inertial(MASSES, 3.0, com=((0.2, 0.01, 0.0), None, None),
                 inertia=(((0.01, 0, 0), (0, 0.02, 0), (0, 0, 0.02)), None, None)),
        (0.0, 0.0, -9.81), (1.0, 0.0, 0.0)))).ravel()
    robot = Robot("lists", thesis_dynamics.geometry,
                  Inertial(list(MASSES), 3.0, com=[np.array([0.2, 0.01, 0.0]), None, None],
                           inertia=[np.diag([0.01, 0.02, 0.02]), None, None]),
                  [0.0, 0.0, -9.81], np.array([1.0, 0.0, 0.0]))
    np.testing.assert_array_equal(np.asarray(parameter_vector(robot)).ravel(), expected)
