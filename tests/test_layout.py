"""generated/layout.py against an independent reading: derive/leg.toml parsed here, the generated
functions' own inputs and outputs, and the robot's geometry by attribute."""
import ast
import inspect
import math
import tomllib
from pathlib import Path

import pytest
from rrrt_runtime._generated import dynamics, kinematics, layout

import rrrt_runtime as rrrt
from rrrt_runtime.model import assembly

LEG = tomllib.loads((Path(__file__).resolve().parents[1] / "derive" / "leg.toml").read_text())


def _unpacked(builder, input_name):
    """The names a generated builder unpacks its input `input_name` into (`a, b = ca.vertsplit(x)`)."""
    for node in ast.walk(ast.parse(inspect.getsource(builder))):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
                and [a.id for a in node.value.args if isinstance(a, ast.Name)] == [input_name]
                and getattr(node.value.func, "attr", None) == "vertsplit"):
            return tuple(e.id for e in node.targets[0].elts)
    raise AssertionError(f"{builder.__name__} does not unpack {input_name}")


def test_layout_is_the_leg_file():
    joints = [row["joint"] for row in LEG["frames"] if "joint" in row]
    assert layout.LEGS == LEG["legs"]
    assert layout.JOINTS == tuple(joints) and layout.JOINT_COUNT == len(joints)
    assert layout.ACTUATED == joints.index(LEG["actuated"])
    assert layout.PLATFORM_JOINTS == tuple(joints.index(j) for j in LEG["platform"])
    assert layout.LINKS == tuple(row["link"] for row in LEG["frames"] if "link" in row)
    assert layout.LINK_COUNT == len(layout.LINKS)
    assert layout.LEG_GEOMETRY == tuple(LEG["geometry"]) and layout.LEG_ANGLE == LEG["leg_angle"]
    assert layout.BRANCH_SHAPE == (len(layout.BRANCH), LEG["legs"])
    for k, phi in enumerate(layout.PHI):
        assert math.isclose(phi, 2 * math.pi * k / LEG["legs"], rel_tol=1e-15, abs_tol=0)


def test_layout_names_the_generated_functions_inputs_and_outputs():
    assert _unpacked(kinematics.leg_frames, "q") == layout.JOINTS
    assert _unpacked(kinematics.leg_frames, "leg") == layout.LEG_GEOMETRY
    assert _unpacked(kinematics.leg_ik, "branch") == layout.BRANCH
    assert _unpacked(dynamics.leg_newton_euler, "inertial") == layout.INERTIAL
    ik = kinematics.leg_ik()
    assert ik.size_out("q") == (layout.JOINT_COUNT, 1)
    ne = dynamics.leg_newton_euler()
    assert ne.size_out("tau") == (layout.JOINT_COUNT, 1)
    assert ne.size_out("F") == (3, layout.LINK_COUNT)  # 3: x, y, z
    robot_ik = assembly.robot_ik()
    assert robot_ik.size_in("geom") == (len(layout.GEOMETRY), 1)
    assert robot_ik.size_in("branch") == layout.BRANCH_SHAPE
    assert robot_ik.size_out("q") == (layout.LEGS, layout.JOINT_COUNT)


@pytest.mark.parametrize("name", ["thesis-kinematics", "thesis-dynamics"])
def test_geometry_vector_follows_the_layout(name):
    g = rrrt.preset(name).geometry
    entries = {}  # the geometry vector by the leg file: the leg's geometry, the per-leg entries once per leg
    for n in LEG["geometry"]:
        if n in LEG["per_leg"]:
            entries.update({f"{n}_{k + 1}": getattr(g, n)[k] for k in range(LEG["legs"])})
        else:
            entries[n] = getattr(g, n)
    assert set(LEG["per_leg"]) == set(LEG["geometry"])  # spec §13: every parameter per leg
    assert layout.GEOMETRY == tuple(entries)
    assert g.vector().tolist() == list(entries.values())
    assert g.phi == layout.PHI
    for k in range(layout.LEGS):
        leg = dict(zip(layout.LEG_GEOMETRY, g.leg(k).tolist()))
        assert leg == {"L1": g.L1[k], "L2": g.L2[k], "L3": g.L3[k], "R": g.R[k], "r": g.r[k], "phi": layout.PHI[k]}
