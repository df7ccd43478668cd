"""The robot's dimensions and names as plain constants, for generated/layout.py.

Everything comes from derive/leg.toml and the derivation's own symbols, so the runtime sizes its
arrays from the same source as the generated functions.
"""
import math

from . import dh, dynamics, kinematics
from .codegen import banner

DOC = "The robot's dimensions and names: legs, joints, parameter layouts, branch shape."


def constants():
    """(name, value, comment) of every constant of generated/layout.py, in order."""
    legs = dh.LEG["legs"]
    geometry = tuple(s.name for s in dh.LEG_GEOMETRY)
    robot_geometry = tuple(name_k for name in geometry
                           for name_k in ([f"{name}_{k + 1}" for k in range(legs)]
                                          if name in dh.LEG["per_leg"] else [name]))
    branch = (kinematics.elbow.name, kinematics.wrist.name)
    return (
        ("LEGS", legs, "identical legs about the base z axis"),
        ("JOINTS", tuple(s.name for s in dh.q), "a leg's joints, in the order of the joint vector q"),
        ("JOINT_COUNT", len(dh.q), "joints per leg"),
        ("ACTUATED", dh.ACTUATED, "index of the actuated joint in q"),
        ("PLATFORM_JOINTS", dh.PLATFORM, "indices of the platform (Hooke) joint's angles in q"),
        ("LINKS", dh.LINKS, "the massive links, bodies 1.. of the chain"),
        ("LINK_COUNT", len(dh.LINKS), "massive links per leg"),
        ("LEG_GEOMETRY", geometry, "the generated leg functions' `leg` input"),
        ("LEG_ANGLE", dh.phi.name, "the leg's angle about the base axis, in LEG_GEOMETRY"),
        ("GEOMETRY", robot_geometry, "the robot's geometry vector (Geometry.vector(), `geom`)"),
        ("INERTIAL", tuple(s.name for s in dynamics.inertial_vector()), "a leg's inertial parameters (`inertial`)"),
        ("BRANCH", branch, "rows of the branch array: a sign per leg each"),
        ("BRANCH_SHAPE", (len(branch), legs), "shape of the robot's branch array"),
        ("PHI", tuple(2.0 * math.pi * k / legs for k in range(legs)), "leg angles phi_k (rad), the default"),
    )


def emit():
    """Text of generated/layout.py."""
    return emit_constants("derive/layout.py", DOC, constants())


def emit_constants(source, doc, entries):
    """A generated module of plain constants, each with its comment: (name, value, comment) entries."""
    lines = [banner(source) + f'"""{doc}"""\n']
    for name, value, comment in entries:
        lines.append(f"#: {comment[0].upper()}{comment[1:]}.\n{name} = {value!r}")
    return "\n".join(lines) + "\n"
