"""Tests of the structural models (rrrt_runtime/structure.py, `rrrt stiffness`, `rrrt loads`) and of
the robot file's [sections], [material] and [stiffness].

The stiffness reference is tests/reference/frame_model.py: a direct-stiffness frame model with
hinges as constraints, sharing no code with rrrt_runtime; the joint centres and axes it is given
come from the generated D-H frames.
"""
import math
from dataclasses import replace

import numpy as np
import pytest
from reference.frame_model import parallel_robot_compliance, section_properties
from rrrt_runtime._generated.kinematics import leg_frames
from test_cli import assert_user_error, run, run_json

import rrrt_runtime as rrrt
from rrrt_runtime.analysis import structure
from rrrt_runtime.model.robot import Material, robot_from_dict

BASE = {"geometry": {"L1": 0.4, "L2": 0.1, "L3": 0.8, "R": 0.4, "r": 0.1},
        "masses": {"platform": 3.0},
        "sections": {"link1": {"shape": "tube", "outer": 0.03, "inner": 0.026},
                     "link2": {"shape": "rectangle", "width": 0.02, "height": 0.035},
                     "link3": {"shape": "rod", "diameter": 0.02}},
        "material": {"E": 2.1e11, "nu": 0.3, "density": 7850.0, "yield": 2.35e8},
        "stiffness": {"actuated": 1e4}}
POSES = ([0.2, 0.0, 1.0], [-0.1, 0.15, 0.9], [0.05, -0.2, 1.1])


def robot_with(**sections):
    data = {key: dict(value) for key, value in BASE.items()}
    data.update(sections)
    return robot_from_dict(data, "test", "test")


ROBOT = robot_with()


def frame_model_compliance(robot, p):
    sol = rrrt.inverse_kinematics(robot, p)
    legs = []
    for k in range(3):
        T = [np.asarray(t) for t in leg_frames()(sol.legs[k].branches[0].q, robot.geometry.leg(k))]
        legs.append({"joints": [t[:3, 3] for t in T[:5]], "axes": [t[:3, 2] for t in T[:5]],
                     "y_axes": [t[:3, 1] for t in T[:3]]})
    sections = [section_properties(s.shape, s.dims) for s in robot.sections]
    return parallel_robot_compliance(legs, p, robot.actuated_stiffness, robot.material.E, robot.material.G, sections)


# --- stiffness ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("p", POSES)
def test_compliance_matches_the_frame_model(p):
    C = structure.compliance(ROBOT, p).compliance
    ref = frame_model_compliance(ROBOT, np.array(p))
    assert np.abs(C - ref).max() < 1e-8 * np.abs(ref).max()


def test_compliance_matches_the_frame_model_with_per_leg_L3():
    # link3's mass given: a section-derived one would differ between the legs
    robot = replace(ROBOT, given_inertial=ROBOT.given_inertial[:2] + ((1.0, None, None),)).with_geometry(
        L3=(0.75, 0.8, 0.85))
    C = structure.compliance(robot, POSES[1]).compliance
    ref = frame_model_compliance(robot, np.array(POSES[1]))
    assert np.abs(C - ref).max() < 1e-8 * np.abs(ref).max()


@pytest.mark.parametrize("p", POSES)
def test_rigid_links_give_the_jacobian_formula_and_are_the_stiff_material_limit(p):
    J = rrrt.jacobian(ROBOT, p).J
    expected = np.linalg.inv(J) @ np.linalg.inv(J).T / ROBOT.actuated_stiffness
    rigid = structure.compliance(replace(ROBOT, sections=None), p).compliance
    assert np.allclose(rigid, expected, rtol=1e-12, atol=1e-14 * np.abs(expected).max())
    stiff = replace(ROBOT, material=Material(ROBOT.material.E * 1e6, ROBOT.material.G * 1e6))
    elastic = structure.compliance(stiff, p).compliance
    assert np.abs(elastic - expected).max() < 1e-4 * np.abs(expected).max()
    # Elastic links only add compliance.
    assert np.linalg.eigvalsh(structure.compliance(ROBOT, p).compliance - expected).min() > 0


@pytest.mark.parametrize("p", POSES)
def test_compliance_is_symmetric_positive_definite(p):
    result = structure.compliance(ROBOT, p)
    C = result.compliance
    assert np.allclose(C, C.T, atol=1e-12 * np.abs(C).max())
    assert np.linalg.eigvalsh(C).min() > 0
    values, vectors = result.principal
    assert np.allclose(result.stiffness @ vectors, vectors * values)


def test_rigid_link_deflection_through_the_statics_and_the_nonlinear_fk():
    """A small force on the platform loads the actuated joints (static inverse dynamics), whose springs
    turn by τ / k_θ; the FK of the turned angles moves the platform by C F."""
    robot = replace(ROBOT, sections=None)
    p = np.array(POSES[1])
    zero = np.zeros(3)
    theta = rrrt.inverse_kinematics(robot, p).actuated()
    tau0 = rrrt.inverse_dynamics_at(robot, p, zero, zero).tau
    C = structure.compliance(robot, p).compliance
    for F in (np.array([1e-3, 0, 0]), np.array([0, -2e-3, 1e-3])):
        loaded = replace(robot, platform_force=tuple(F))
        dtau = rrrt.inverse_dynamics_at(loaded, p, zero, zero).tau - tau0
        # The drive torque balances the load: the spring turns against it by −Δτ / k_θ.
        moved = rrrt.forward_kinematics(robot, theta - dtau / robot.actuated_stiffness, guess=p).p - p
        assert np.allclose(moved, C @ F, rtol=0, atol=1e-5 * np.linalg.norm(C @ F))


def test_singular_pose_is_flagged_not_a_number():
    robot = replace(ROBOT, sections=None).with_geometry(L3=0.2)
    result = structure.compliance(robot, [0, 0, 0.4])  # a direct singularity (every leg level)
    assert result.singular
    with pytest.raises(rrrt.RRRTError, match="singular"):
        structure.require_regular(result)


def test_trajectory_deflection_is_the_compliance_times_the_inertial_load():
    traj = rrrt.circle(samples=9)
    result = structure.trajectory_deflection(ROBOT, traj)
    i = 3
    load = 3.0 * (np.array(ROBOT.gravity) - traj.pdd[i])
    assert np.allclose(result.load[i], load)
    assert np.allclose(result.deflection[i], structure.compliance(ROBOT, traj.p[i]).compliance @ load)


def test_stiffness_map_marks_unreachable_points():
    smap = structure.stiffness_map(ROBOT, 1.0, extent=0.9, grid=5)
    assert smap.reachable.any() and not smap.reachable.all()
    assert np.isnan(smap.least_stiffness[~smap.reachable]).all()
    j, i = np.argwhere(smap.reachable)[0]
    assert smap.least_stiffness[j, i] == pytest.approx(
        structure.compliance(ROBOT, [smap.x[i], smap.y[j], 1.0]).principal[0][0])


# --- robot file --------------------------------------------------------------------------------------

def test_sections_give_the_masses_and_inertias_of_uniform_beams():
    inertial = ROBOT.inertial
    D, d = 0.03, 0.026
    A, L, rho = math.pi * (D ** 2 - d ** 2) / 4, 0.4, 7850.0
    m = rho * A * L
    I = math.pi * (D ** 4 - d ** 4) / 64
    assert inertial.masses[0] == pytest.approx(m)
    assert inertial.com[0] == pytest.approx((0.2, 0.0, 0.0))
    assert np.allclose(inertial.inertia[0], np.diag([2 * rho * L * I, m * L ** 2 / 12 + rho * L * I,
                                                     m * L ** 2 / 12 + rho * L * I]))
    b, h = 0.02, 0.035  # rectangle: width along y, height along z
    m2 = rho * b * h * 0.1
    assert np.allclose(np.diag(inertial.inertia[1])[1:], [m2 * 0.01 / 12 + rho * 0.1 * b * h ** 3 / 12,
                                                          m2 * 0.01 / 12 + rho * 0.1 * h * b ** 3 / 12])
    assert inertial.platform_mass == 3.0


def test_given_masses_win_over_sections():
    robot = robot_with(masses={"platform": 3.0, "link1": 2.0})
    assert robot.inertial.masses[0] == 2.0
    assert robot.inertial.masses[1] == pytest.approx(ROBOT.inertial.masses[1])


def test_a_robot_without_the_new_sections_is_unchanged():
    for name in ("thesis-kinematics", "thesis-dynamics-servo"):
        assert rrrt.preset(name).sections is None and rrrt.preset(name).actuated_stiffness is None


@pytest.mark.parametrize("change, fragment", [
    ({"sections": {**BASE["sections"], "link1": {"shape": "tube", "outer": 0.03, "inner": 0.03}}}, "inner"),
    ({"sections": {**BASE["sections"], "link3": {"shape": "rod", "diameter": -0.01}}}, "diameter"),
    ({"sections": {**BASE["sections"], "link2": {"shape": "rectangle", "width": 0.0, "height": 0.01}}}, "width"),
    ({"sections": {**BASE["sections"], "link2": {"shape": "hexagon"}}}, "shape"),
    ({"sections": {**BASE["sections"], "link3": {"shape": "rod", "outer": 0.01}}}, "unknown key"),
    ({"sections": {"link1": BASE["sections"]["link1"]}}, "missing link2"),
    ({"material": {"E": 2.1e11, "nu": 0.3, "yield": 0.0}}, "yield"),
    ({"material": {"E": -1.0, "nu": 0.3}}, "E must be > 0"),
    ({"material": {"E": 2.1e11, "nu": 0.6}}, "nu"),
    ({"material": {"E": 2.1e11}}, "exactly one of nu and G"),
    ({"stiffness": {"actuated": 0.0}}, "actuated stiffness"),
])
def test_bad_structural_input(change, fragment):
    with pytest.raises(rrrt.InputError, match=fragment):
        robot_with(**change)


def test_sections_need_a_material():
    data = {key: value for key, value in BASE.items() if key != "material"}
    with pytest.raises(rrrt.InputError, match="material"):
        robot_from_dict(data, "test", "test")


# --- CLI -----------------------------------------------------------------------------------------------

def write_robot(tmp_path, data=BASE):
    lines = []
    for section, body in data.items():
        lines.append(f"[{section}]")
        for key, value in body.items():
            if isinstance(value, dict):
                inner = ", ".join(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}" for k, v in value.items())
                lines.append(f"{key} = {{ {inner} }}")
            else:
                lines.append(f"{key} = {value!r}")
    path = tmp_path / "robot.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_stiffness_at_a_pose(tmp_path):
    data, _ = run_json("stiffness", "--robot", write_robot(tmp_path), "--pose", *POSES[0], "--load", 0, 0, -50)
    C = np.array(data["compliance"])
    assert np.allclose(C, structure.compliance(ROBOT, POSES[0]).compliance)
    assert np.allclose(np.array(data["stiffness"]) @ C, np.eye(3), atol=1e-9)
    assert np.allclose(data["deflection"], C @ [0, 0, -50])
    assert len(data["principal"]["stiffness"]) == 3 and data["unit"]["compliance"] == "m/N"


def test_cli_stiffness_trajectory_and_workspace_figures(tmp_path):
    robot = write_robot(tmp_path)
    data, _ = run_json("stiffness", "--robot", robot, "--trajectory", "circle", "--samples", 5, "--plot", tmp_path)
    assert np.array(data["deflection"]).shape == (5, 3) and (tmp_path / "deflection.png").exists()
    data, _ = run_json("stiffness", "--robot", robot, "--workspace", "--grid", 4, "--plot", tmp_path)
    assert np.array(data["slice"]["least_stiffness"], dtype=float).shape == (4, 4)
    assert (tmp_path / "stiffness_slice.png").exists()


@pytest.mark.parametrize("argv, fragment", [
    (["--pose", 0.2, 0, 1, "--preset", "thesis-dynamics-servo"], "[stiffness]"),
    (["--pose", 0, 0, 5], "cannot reach"),
    (["--pose", 0.2, 0, 1, "--workspace"], "exactly one"),
    (["--trajectory", "circle", "--workspace"], "exactly one"),
    (["--workspace", "--load", 1, 0, 0], "--load applies"),
    (["--workspace", 1, "--grid", 3000], "from 2 to 300"),
    (["--workspace", 5, "--grid", 5], "the slice is empty: no point of the 5 x 5 grid at z = 5"),
    (["--pose", 0.2, 0, 1, "--load", 1e300, 0, 0], "at most 1e+100"),
    (["--pose", 0.2, 0, 1, "--samples", 5, "--grid", 5], "--samples applies to --trajectory, not to --pose"),
    (["--workspace", "--radius", 0.3], "--radius applies to --trajectory, not to --workspace"),
    (["--pose", 0.2, 0, 1, "--grid", 5], "--grid applies to the slice map"),
    (["--trajectory", "circle", "--samples", 5, "--extent", 0.5], "--extent applies to the slice map"),
])
def test_cli_stiffness_bad_input(tmp_path, argv, fragment):
    robot = write_robot(tmp_path)
    argv = argv if "--preset" in argv else ["--robot", robot, *argv]
    assert_user_error(*run("stiffness", *argv), fragment)


def test_cli_stiffness_singular_pose_is_an_error(tmp_path):
    data = {**BASE, "geometry": {**BASE["geometry"], "L3": 0.2}}
    data = {k: v for k, v in data.items() if k != "sections"}
    data["material"] = BASE["material"]
    assert_user_error(*run("stiffness", "--robot", write_robot(tmp_path, data), "--pose", 0, 0, 0.4), "singular")


# --- loads and stress ----------------------------------------------------------------------------------

def _frame_rotation(robot, q, k, j):
    return np.asarray(leg_frames()(q, robot.geometry.leg(k))[j])[:3, :3]


def test_internal_loads_equal_the_joint_reactions_at_both_ends():
    """Statics of each beam: at s = 0 the loads are minus joint j's reaction on the link, at s = L the
    reaction of joint j + 1 on the next body (the link pulls it as much as it pulls the link)."""
    traj = rrrt.circle(samples=7)
    loads = structure.link_loads(ROBOT, traj, stations=11)
    dyn = rrrt.inverse_dynamics(ROBOT, traj)
    for link in loads.links:
        k, j = link.leg - 1, link.link - 1
        for i in range(len(traj.t)):
            R = _frame_rotation(ROBOT, dyn.q[i, k], k, j)
            for station, joint in ((0, j), (-1, j + 1)):
                expected = -np.concatenate([R.T @ dyn.f_base[i, k, joint], R.T @ dyn.n_base[i, k, joint]])
                assert np.allclose(link.loads[i, station], expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_static_horizontal_link_carries_the_parabola_of_its_weight():
    """Link 1 of leg 1 horizontal (θ1 = 0) at rest: relative to the chord of its end moments, the bending
    moment is the uniformly loaded beam's w s (L − s) / 2, w = m g / L; the shear falls linearly by w L."""
    L1, L23 = ROBOT.geometry.L1[0], ROBOT.geometry.L2[0] + ROBOT.geometry.L3[0]
    z = 0.8
    x = ROBOT.geometry.R[0] + L1 - ROBOT.geometry.r[0] - math.sqrt(L23 ** 2 - z ** 2)
    p = [[x, 0.0, z]] * 2
    assert abs(rrrt.inverse_kinematics(ROBOT, p[0]).actuated()[0]) < 1e-12
    still = rrrt.Trajectory("still", [0.0, 1.0], p, [[0.0] * 3] * 2, [[0.0] * 3] * 2)
    link = structure.link_loads(ROBOT, still, stations=21).links[0]
    s, L = link.s, L1
    w = ROBOT.inertial.masses[0] * 9.81 / L
    Mz = link.loads[0, :, 5]
    chord = Mz[0] + (Mz[-1] - Mz[0]) * s / L
    assert np.allclose(np.abs(Mz - chord), w * s * (L - s) / 2, rtol=0, atol=1e-12 * np.abs(Mz).max())
    Vy = link.loads[0, :, 1]
    assert np.allclose(np.abs(Vy - Vy[0]), w * s, atol=1e-12 * np.abs(Vy).max())
    # Gravity is in the link's x-y plane: no torsion, no out-of-plane bending from the weight alone.
    assert np.allclose(link.loads[0, :, 3], 0, atol=1e-9) and np.allclose(link.loads[0, :, 4], 0, atol=1e-9)


def test_von_mises_of_simple_load_cases():
    from rrrt_runtime.model.robot import Section

    tube = Section("tube", (0.03, 0.026))
    A = math.pi * (0.03 ** 2 - 0.026 ** 2) / 4
    I = math.pi * (0.03 ** 4 - 0.026 ** 4) / 64
    assert structure.von_mises(tube, np.array([100.0, 0, 0, 0, 0, 0])) == pytest.approx(100 / A)
    assert structure.von_mises(tube, np.array([0, 0, 0, 0, 3.0, 4.0])) == pytest.approx(5 * 0.015 / I)
    assert structure.von_mises(tube, np.array([0, 0, 0, 2.0, 0, 0])) == pytest.approx(
        math.sqrt(3) * 2 * 0.015 / (2 * I))
    box = Section("rectangle", (0.02, 0.04))  # width along y, height along z
    assert structure.von_mises(box, np.array([0, 0, 0, 0, 1.0, 0])) == pytest.approx(1 * 0.02 / (0.02 * 0.04 ** 3 / 12))


def test_bending_deflection_of_a_constant_moment_is_the_circular_arc():
    from rrrt_runtime.model.robot import Section

    rod = Section("rod", (0.02,))
    L, M = 0.5, 10.0
    s = np.linspace(0, L, 401)
    loads = np.zeros((1, len(s), 6))
    loads[..., 5] = M
    EI = ROBOT.material.E * math.pi * 0.02 ** 4 / 64
    assert structure._bending_deflection(rod, ROBOT.material, s, loads)[0] == pytest.approx(M * L ** 2 / (8 * EI),
                                                                                            rel=1e-9)


def test_loads_need_sections_and_yield():
    with pytest.raises(rrrt.InputError, match="sections"):
        structure.link_loads(replace(ROBOT, sections=None), rrrt.circle(samples=3))
    no_yield = replace(ROBOT, material=Material(ROBOT.material.E, ROBOT.material.G, 7850.0))
    with pytest.raises(rrrt.InputError, match="yield"):
        structure.link_loads(no_yield, rrrt.circle(samples=3))


def test_cli_loads_json_and_figures(tmp_path):
    data, _ = run_json("loads", "--robot", write_robot(tmp_path), "--samples", 9, "--stations", 11, "--full",
                       "--plot", tmp_path)
    assert len(data["links"]) == 9
    worst = max(data["links"], key=lambda e: e["max_von_mises"])
    assert data["min_safety_factor"] == pytest.approx(2.35e8 / worst["max_von_mises"])
    assert (worst["leg"], worst["link"]) == (data["critical"]["leg"], data["critical"]["link"])
    assert len(worst["diagram"]["Mz"]) == 11 and max(worst["diagram"]["von_mises"]) == worst["max_von_mises"]
    assert (tmp_path / "link_stress.png").exists() and (tmp_path / "critical_link_diagrams.png").exists()


@pytest.mark.parametrize("argv, fragments", [
    (["--stations", 100_000], ["more than 500,000", "expected at most 2,487 stations for these samples"]),
    (["--samples", 1_000_000], ["more than 500,000", "expected at most 250,000 samples"]),
    (["--stations", 1], ["stations must be an integer >= 2"]),
])
def test_cli_loads_refuses_more_evaluations_than_memory_allows(tmp_path, argv, fragments):
    assert_user_error(*run("loads", "--robot", write_robot(tmp_path), *argv), *fragments)


def test_a_deflection_that_overflows_is_refused():
    huge = structure.Stiffness(np.zeros(3), np.eye(3) * 1e300, False)
    assert np.allclose(huge.deflection([1e-300, 0, 0]), [1, 0, 0])
    with pytest.raises(rrrt.InputError, match="overflows a double"):
        huge.deflection([1e50, 0, 0])


def test_cli_loads_without_sections_is_a_user_error():
    assert_user_error(*run("loads", "--preset", "thesis-dynamics-servo", "--samples", 3), "[sections]")


def test_a_given_mass_scales_the_section_inertia():
    robot = robot_with(masses={"platform": 3.0, "link3": 4.0})
    scale = 4.0 / ROBOT.inertial.masses[2]
    assert np.allclose(robot.inertial.inertia[2], scale * np.array(ROBOT.inertial.inertia[2]))
