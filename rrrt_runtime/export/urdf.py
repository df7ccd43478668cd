"""URDF of the robot's spanning tree, for RViz (and Pinocchio's URDF parser).

URDF describes trees only, so the three loops stay open and their closure frames are named:

- `base` (the base frame); leg k (k = 1, 2, 3): continuous joints `leg{k}_theta1` .. `leg{k}_theta5`
  about z, links `leg{k}_link1` .. `leg{k}_link5` with the D-H frames of spec §2 and leg k's own
  geometry (the constant parts from the generated leg_frames at the joints' zeros, as in the MJCF
  export: `leg{k}_theta1` is the commanded angle, zero at the true angle theta1_offset_k), and a fixed child link
  `leg{k}_hooke` at the Hooke centre (frame 5);
- the platform: prismatic joints `platform_x`, `platform_y`, `platform_z` along the base axes
  (links `platform_x_link`, `platform_y_link`, then `platform` at p, base-aligned), and a fixed
  child link `platform_leg{k}` at leg k's Hooke centre on the platform, oriented as frame 5 is
  when the robot is assembled. The loops are closed where `leg{k}_hooke` and `platform_leg{k}`
  coincide (their poses agree for the IK joint angles; see tests/test_export_urdf.py).

A robot with inertial data gets URDF <inertial> elements (dynamics.link_parameters' masses,
COMs and inertias, without MuJoCo's stand-ins: URDF takes zero mass and inertia); a robot without
is exported for kinematics only. A robot with joint friction gets URDF <dynamics> on the legs'
joints: `friction` its Coulomb torque F_c (N·m), `damping` its viscous coefficient F_v (N·m·s/rad),
actuated and passive joints each their own (URDF's static friction is a plain Coulomb torque: the
model's tanh smoothing below ω_s is the simulator's business); a load-dependent Coulomb part has
no URDF counterpart and is refused. Lengths are written in the robot's unit; URDF tools expect m.
"""
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import JOINT_COUNT, LEGS

from ..core.errors import instance
from ..core.files import check_output
from ..core.types import FloatArray, StrPath
from ..model.robot import Robot
from .c import output_path, write_files
from .mjcf import LINK_RADIUS, LinkInertial, xml_numbers, joint_offsets, link_inertials

#: Orientation of the spec's platform frame P (§2: P = [-1 0 0 p1; 0 -1 0 p2; 0 0 1 p3]).
PLATFORM_ROTATION = np.diag([-1.0, -1.0, 1.0])


def _rpy(R: FloatArray) -> list[float]:
    """URDF's fixed-axis roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll); the frames here have |pitch| < 90°."""
    return [np.arctan2(R[2, 1], R[2, 2]), np.arctan2(-R[2, 0], np.hypot(R[2, 1], R[2, 2])), np.arctan2(R[1, 0], R[0, 0])]


def _origin(parent: ET.Element, T: FloatArray) -> None:
    ET.SubElement(parent, "origin", xyz=xml_numbers(T[:3, 3]), rpy=xml_numbers(_rpy(T[:3, :3])))


def _joint(root: ET.Element, name: str, kind: str, parent: str, child: str, T: FloatArray = np.eye(4),
           axis: ArrayLike | None = None, friction: tuple[float, float] | None = None) -> None:
    """friction: (Coulomb torque, viscous coefficient) of the joint, or None."""
    joint = ET.SubElement(root, "joint", name=name, type=kind)
    _origin(joint, T)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    if axis is not None:
        ET.SubElement(joint, "axis", xyz=xml_numbers(axis))
    if friction is not None:
        ET.SubElement(joint, "dynamics", damping=repr(float(friction[1])), friction=repr(float(friction[0])))
    if kind == "prismatic":  # URDF requires limits on a prismatic joint; the robot gives none
        ET.SubElement(joint, "limit", lower="-1e3", upper="1e3", effort="0", velocity="0")


def _link(root: ET.Element, name: str, length: float | None = None, inertial: LinkInertial | None = None
          ) -> ET.Element:
    link = ET.SubElement(root, "link", name=name)
    if inertial is not None:
        mass, com, I = inertial
        element = ET.SubElement(link, "inertial")
        ET.SubElement(element, "origin", xyz=xml_numbers(com), rpy="0 0 0")
        ET.SubElement(element, "mass", value=repr(float(mass)))
        ET.SubElement(element, "inertia", {f"i{'xyz'[a]}{'xyz'[b]}": repr(float(I[a, b]))
                                           for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))})
    if length is not None:  # a rod along x from the frame's origin (spec §10)
        visual = ET.SubElement(link, "visual")
        ET.SubElement(visual, "origin", xyz=xml_numbers([length / 2, 0, 0]), rpy=xml_numbers([0, np.pi / 2, 0]))
        ET.SubElement(ET.SubElement(visual, "geometry"), "cylinder", radius=repr(LINK_RADIUS), length=repr(float(length)))
    return link


def _rz(angle: float) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def urdf(robot: Robot) -> str:
    """The URDF text of `robot` (see the module's description)."""
    instance("robot", robot, Robot)
    friction = robot.explicit_friction("URDF")
    joint_friction = None if friction is None else ([(friction.actuated_coulomb, friction.actuated_viscous)]
                                                    + [(friction.passive_coulomb, friction.passive_viscous)] * 4)
    root = ET.Element("robot", name=f"rrrt-{robot.name}")
    _link(root, "base")
    lengths = robot.geometry.leg
    for k in range(LEGS):
        offsets = joint_offsets(robot, k)
        inertials = link_inertials(robot, k) if robot.inertial is not None else [None] * 3
        parent = "base"
        for j in range(JOINT_COUNT):
            name = f"leg{k + 1}_link{j + 1}"
            _link(root, name, lengths(k)[j] if j < 3 else None, inertials[j] if j < 3 else None)
            _joint(root, f"leg{k + 1}_theta{j + 1}", "continuous", parent, name, offsets[j], [0, 0, 1],
                   None if joint_friction is None else joint_friction[j])
            parent = name
        _link(root, f"leg{k + 1}_hooke")
        _joint(root, f"leg{k + 1}_hooke_fixed", "fixed", parent, f"leg{k + 1}_hooke")
    parent = "base"
    for axis, name in zip(np.eye(3), "xyz"):
        child = "platform" if name == "z" else f"platform_{name}_link"
        mass = None if robot.inertial is None or name != "z" else robot.inertial.platform_mass
        _link(root, child, inertial=None if mass is None else (mass, np.zeros(3), np.zeros((3, 3))))
        _joint(root, f"platform_{name}", "prismatic", parent, child, axis=axis)
        parent = child
    for k in range(LEGS):
        # Frame 6 of leg k is at p with orientation P Rz(phi_k) (spec §2); frame 5 = frame 6 A6⁻¹.
        frame6 = np.eye(4)
        frame6[:3, :3] = PLATFORM_ROTATION @ _rz(robot.geometry.phi[k])
        _link(root, f"platform_leg{k + 1}")
        _joint(root, f"platform_leg{k + 1}_fixed", "fixed", "platform", f"platform_leg{k + 1}",
               frame6 @ np.linalg.inv(joint_offsets(robot, k)[5]))
    ET.indent(root)
    return (f"<?xml version=\"1.0\"?>\n<!-- rrrt: the spanning tree of the 3-RRRT robot '{robot.name}' "
            "(rrrt_runtime.export.urdf); the loops close where leg{k}_hooke meets platform_leg{k}. -->\n"
            + ET.tostring(root, encoding="unicode") + "\n")


def export_urdf(robot: Robot, path: StrPath, force: bool = False) -> list[Path]:
    """Write the URDF of `robot` to the file `path`; returns [path]. An existing file is replaced only with `force`."""
    path = check_output(output_path(path), force)
    text = urdf(robot)
    write_files([path], [text])
    return [path]
