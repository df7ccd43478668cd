"""MJCF for MuJoCo: the closed-chain robot as a tree of hinge bodies closed by weld constraints.

`export_mjcf(robot, path, pose=None)` writes one XML file:

- leg k (k = 1, 2, 3): bodies `leg{k}_link1` .. `leg{k}_link5` with hinges `leg{k}_theta1` ..
  `leg{k}_theta5` about their z axes, each body's frame the D-H frame j of spec §2 (Rz(phi_k) A1 ..
  A5 with leg k's own geometry; the constant parts taken from the generated leg_frames at the
  joints' zeros). `leg{k}_theta1` is the commanded angle, as everywhere in rrrt: its zero is the
  encoder's, at the true angle theta1_offset_k. Body 4 is the Hooke cross,
  body 5 the platform-side fork; site `leg{k}_hooke` is at the Hooke centre in frame 5.
- `platform`: three slides `platform_x`, `platform_y`, `platform_z` along the base axes, so
  qpos = p. Slides rather than a free joint because the platform only translates: a free body
  would need a rotational inertia the robot does not define, and its constant orientation would
  hold only as well as the soft constraints do.
- equality `leg{k}_closure`: a weld of site `leg{k}_hooke` to site `platform_leg{k}` (the Hooke
  centre on the platform, oriented as frame 5 is in the assembled robot). One of its three
  rotational rows is redundant (the leg cannot rotate the platform about u_k = z4 x z5; the slides
  already forbid it), so the equality Jacobian has rank 15 of 18.
- motors `leg{k}_motor` on the θ1 joints: the control is the joint torque, N·m (gear 1; a drive's
  gearbox is not modelled).
- gravity from the robot; keyframe `home` at `pose` (default: the thesis circle's start), elbow +,
  cos θ3 ≥ 0 on every leg.
- the simulation settings that make the file track rrrt's motion as written: `<option
  timestep="TIMESTEP" integrator="RK4">` and each weld's `solref` (WELD_TIMECONST, critically
  damped) and `solimp` (WELD_IMPEDANCE); the reasons are at the constants.

Masses, centres of mass and inertias are dynamics.link_parameters' (per leg). MuJoCo refuses a moving
body without mass or with a singular inertia, so every body gets stand-ins: STANDIN_MASS where
the robot's mass is zero (the Hooke cross, the fork, a massless link or platform) and
STANDIN_INERTIA added to every principal moment (the slender rods' zero axial inertia). The fork
(body 5) gets FORK_INERTIA instead: it keeps the platform's orientation, so its rotational
inertia does no work in the closed chain, and a tiny one would make MuJoCo's mass matrix
ill-conditioned (joints 4 and 5 would carry nothing else). Their effect on τ is below 1e-9
relative (tests/test_export_mjcf.py). Friction and an external platform force are not exported:
a robot with either is refused rather than written without them.

Written with ElementTree, not mujoco.MjSpec: the export needs no MuJoCo (a dev dependency only),
and MjSpec.to_xml (MuJoCo 3.3.7) writes 6 significant digits, which opens the keyframe's loops by
3e-6 m (here: 1e-15 m).
"""
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import ACTUATED, JOINT_COUNT, LEGS

from ..analysis.structure import leg_frames
from ..core.errors import InputError, instance
from ..core.files import check_output
from ..core.types import FloatArray, StrPath
from ..model import kinematics as kin
from ..model.dynamics import link_parameters
from ..model.robot import Robot
from ..model.trajectory import circle
from .c import output_path, write_files

#: Mass of a body the robot has massless (the Hooke cross, the fork), kg.
STANDIN_MASS = 1e-12
#: Added to every principal moment of inertia (the rods' axial inertia is zero), kg·m².
STANDIN_INERTIA = 1e-12
#: Rotational inertia of the fork (body 5), kg·m²: it never rotates in the assembled robot.
FORK_INERTIA = 1e-4
#: Links drawn as capsules of this radius, m (visual only: no collisions).
LINK_RADIUS = 0.01
#: Simulation time step, s. It bounds the welds' stiffness (WELD_TIMECONST); at this step RK4's
#: own error is below the welds' (doubling both quadruples the tracking error: the welds set it).
TIMESTEP = 1e-4
#: Weld time constant, s: MuJoCo holds each loop closed by a critically damped spring on its
#: violation, with this time constant. The velocity-dependent part of the closure's acceleration
#: is left to that spring, so the loop opens by about that acceleration times WELD_TIMECONST²;
#: 2 time steps is the stiffest MuJoCo accepts (its refsafe clamps shorter ones).
WELD_TIMECONST = 2 * TIMESTEP
#: Weld impedance (solimp's d0 = dmax): the share of the constraint's reference acceleration
#: MuJoCo enforces, the rest softening it; MuJoCo's largest (mjMAXIMP). Constant, so solimp's
#: width, midpoint and power do not matter.
WELD_IMPEDANCE = 0.9999
#: A link's (mass kg, COM in its frame m, inertia 3x3 about the COM kg·m²).
LinkInertial = tuple[float, FloatArray, FloatArray]


def xml_numbers(values: ArrayLike) -> str:
    """Numbers as MJCF and URDF attributes take them: space-separated, each with every digit (repr)."""
    return " ".join(repr(float(v)) for v in np.ravel(values))


def default_pose() -> FloatArray:
    """The thesis circle's start, p = (0.2, 0, 1) m."""
    return circle(samples=2).p[0].copy()


def home_configuration(robot: Robot, pose: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """(q 3x5, p): the joint angles at `pose` (default default_pose()), elbow +, cos θ3 ≥ 0 per leg."""
    p = default_pose() if pose is None else kin.as_pose(pose)
    solution = kin.inverse_kinematics(robot, p)  # raises UnreachableError naming the leg and why
    return np.array([kin._pick(leg, 1, 1).q for leg in solution.legs]), p


def joint_offsets(robot: Robot, k: int) -> list[FloatArray]:
    """Frames 1..6 of leg k (0-based) relative to their parents at the joints' zeros: Rz(phi_k)
    A1(theta1_offset_k), A2(0), .., A6. θ1's zero is the encoder's, so that the exported joint
    angle is the commanded one, as the runtime's (true θ1 = commanded + offset)."""
    zero = np.zeros(JOINT_COUNT)
    zero[ACTUATED] = robot.geometry.theta1_offset[k]
    T = leg_frames(robot, zero, k)
    return [T[0]] + [np.linalg.solve(T[j - 1], T[j]) for j in range(1, 6)]


def link_inertials(robot: Robot, k: int) -> list[LinkInertial]:
    """Leg k's (0-based) links 1..3: (mass kg, COM in frame j m, inertia 3x3 about the COM kg·m²)."""
    out = []
    for m, *com, xx, yy, zz, xy, xz, yz in link_parameters(robot)[k]:
        out.append((m, np.array(com), np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])))
    return out


def _require_exportable(robot: Robot) -> None:
    robot.require_inertial()
    if robot.friction is not None:
        raise InputError(f"robot '{robot.name}' has joint friction, which the MJCF export does not model; "
                         "expected a frictionless robot")
    if any(robot.platform_force):
        raise InputError(f"robot '{robot.name}' has a platform force {list(robot.platform_force)} N, which MJCF "
                         "cannot hold; expected none (apply it through MuJoCo's data.xfrc_applied)")


def _frame(element: ET.Element, T: FloatArray) -> None:
    element.set("pos", xml_numbers(T[:3, 3]))
    element.set("xyaxes", xml_numbers(T[:3, :2].T))


def _inertial(body: ET.Element, mass: float, com: ArrayLike, inertia: ArrayLike,
              standin_inertia: float = STANDIN_INERTIA) -> None:
    I = np.asarray(inertia) + standin_inertia * np.eye(3)
    ET.SubElement(body, "inertial", pos=xml_numbers(com), mass=repr(float(mass) if mass > 0 else STANDIN_MASS),
                  fullinertia=xml_numbers([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]))


def _leg(parent: ET.Element, robot: Robot, k: int) -> None:
    offsets, links = joint_offsets(robot, k), link_inertials(robot, k)
    lengths = robot.geometry.leg(k)[:3]
    body = parent
    for j in range(JOINT_COUNT):
        body = ET.SubElement(body, "body", name=f"leg{k + 1}_link{j + 1}")
        _frame(body, offsets[j])
        ET.SubElement(body, "joint", name=f"leg{k + 1}_theta{j + 1}", type="hinge", axis="0 0 1")
        if j < 3:
            _inertial(body, *links[j])
            ET.SubElement(body, "geom", type="capsule", size=repr(LINK_RADIUS),
                          fromto=xml_numbers([0, 0, 0, lengths[j], 0, 0]))
        elif j == 3:  # the Hooke cross: massless in the robot
            _inertial(body, 0.0, np.zeros(3), np.zeros((3, 3)))
            ET.SubElement(body, "geom", type="sphere", size=repr(1.5 * LINK_RADIUS))
        else:  # the fork: fixed to the platform in the assembled robot
            _inertial(body, 0.0, np.zeros(3), np.zeros((3, 3)), standin_inertia=FORK_INERTIA)
            ET.SubElement(body, "site", name=f"leg{k + 1}_hooke")


def mjcf(robot: Robot, pose: ArrayLike | None = None) -> str:
    """The MJCF text of `robot` with keyframe `home` at `pose` (see the module's description)."""
    instance("robot", robot, Robot)
    _require_exportable(robot)
    q, p = home_configuration(robot, pose)
    root = ET.Element("mujoco", model=f"rrrt-{robot.name}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    # RK4: Euler and implicitfast, first order, drift 1e-4 m off the circle in 0.5 s at TIMESTEP.
    ET.SubElement(root, "option", gravity=xml_numbers(robot.gravity), timestep=repr(TIMESTEP), integrator="RK4")
    ET.SubElement(ET.SubElement(root, "default"), "geom", contype="0", conaffinity="0", rgba="0.6 0.6 0.7 1")
    world = ET.SubElement(root, "worldbody")
    for k in range(LEGS):
        _leg(world, robot, k)
    platform = ET.SubElement(world, "body", name="platform")
    for axis, name in zip(np.eye(3), "xyz"):
        ET.SubElement(platform, "joint", name=f"platform_{name}", type="slide", axis=xml_numbers(axis))
    # It only translates: its rotational inertia never matters (spec §6).
    _inertial(platform, robot.require_inertial().platform_mass, np.zeros(3), np.zeros((3, 3)))
    ET.SubElement(platform, "geom", type="cylinder", size=xml_numbers([max(robot.geometry.r), LINK_RADIUS / 2]))
    equality, actuator = ET.SubElement(root, "equality"), ET.SubElement(root, "actuator")
    for k in range(LEGS):
        hooke = leg_frames(robot, kin.true_joints(robot, q)[k], k)[4]  # frame 5 at home, in the base frame
        site = ET.SubElement(platform, "site", name=f"platform_leg{k + 1}")
        _frame(site, np.vstack([np.hstack([hooke[:3, :3], (hooke[:3, 3] - p)[:, None]]), [0, 0, 0, 1]]))
        ET.SubElement(equality, "weld", name=f"leg{k + 1}_closure", site1=f"leg{k + 1}_hooke",
                      site2=f"platform_leg{k + 1}", solref=xml_numbers([WELD_TIMECONST, 1.0]),
                      solimp=xml_numbers([WELD_IMPEDANCE, WELD_IMPEDANCE, 0.001, 0.5, 2]))
        ET.SubElement(actuator, "motor", name=f"leg{k + 1}_motor", joint=f"leg{k + 1}_theta1")
    ET.SubElement(ET.SubElement(root, "keyframe"), "key", name="home", qpos=xml_numbers(np.concatenate([q.ravel(), p])))
    ET.indent(root)
    comment = (f"<!-- rrrt: the 3-RRRT robot '{robot.name}' for MuJoCo (rrrt_runtime.export.mjcf). "
               f"Legs at phi = {', '.join(f'{d:g}' for d in np.degrees(robot.geometry.phi))} deg; SI units; keyframe home at p = {xml_numbers(p)} m. "
               f"Stand-ins: mass {STANDIN_MASS:g} kg where the robot has none, {STANDIN_INERTIA:g} kg m^2 "
               f"added to every principal inertia, fork inertia {FORK_INERTIA:g} kg m^2. Time step "
               f"{TIMESTEP:g} s, RK4 and weld time constant {WELD_TIMECONST:g} s (at least 2 time steps): "
               "a larger step needs softer welds, which open the loops by more. -->\n")
    return comment + ET.tostring(root, encoding="unicode") + "\n"


def export_mjcf(robot: Robot, path: StrPath, pose: ArrayLike | None = None, force: bool = False) -> list[Path]:
    """Write the MJCF of `robot` (with inertial data, SI) to the file `path`; returns [path].

    pose: the platform position of keyframe `home`, m (default the thesis circle's start). An
    existing file is replaced only with `force`; an unreachable pose raises UnreachableError.
    """
    path = check_output(output_path(path), force)
    text = mjcf(robot, pose)
    write_files([path], [text])
    return [path]
