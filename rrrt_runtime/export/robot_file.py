"""A robot file (TOML, docs/robot-files.md) for a design or a calibrated robot: the file it came
from with the robot's per-leg geometry, sections and gear ratio in place, so that every command
reads it as that robot."""
import json
from collections.abc import Mapping
from typing import Any

from rrrt_runtime._generated.layout import LEGS, LINKS

from ..core.errors import InputError
from ..model.robot import LEG_ANGLE, LENGTHS, OFFSET, PHI, SHAPES, Robot


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a TOML basic string is a JSON string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(item) for item in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_value(item)}" for k, item in v.items()) + " }"
    raise InputError(f"a robot file holds numbers, strings, booleans, lists and tables, got {type(v).__name__}")


def geometry_table(robot: Robot) -> dict[str, Any]:
    """The [geometry] table of `robot`, per leg (spec §13): a length or offset the legs share as one
    number, else a list of one per leg; phi only where it is not the default, the offsets only where
    one is not zero. The file reads back as the same Geometry (floats round-trip through repr)."""
    g = robot.geometry
    table: dict[str, Any] = {name: getattr(g, name)[0] if len(set(getattr(g, name))) == 1 else list(getattr(g, name))
                             for name in LENGTHS}
    if g.phi != PHI:
        table[LEG_ANGLE] = list(g.phi)
    if any(g.theta1_offset):
        table[OFFSET] = g.theta1_offset[0] if len(set(g.theta1_offset)) == 1 else list(g.theta1_offset)
    return table


def design_robot_file(source: Mapping[str, Any], robot: Robot, header: str) -> str:
    """The TOML text of robot file `source` (a parsed robot file) with the geometry, sections and
    drive gear ratio of `robot` (the design), opened by `header` (comment lines, without '#')."""
    data = {section: dict(body) for section, body in source.items()}
    data["geometry"] = geometry_table(robot)
    if robot.sections is not None:
        data["sections"] = {name: {"shape": s.shape, **dict(zip(SHAPES[s.shape], s.dims))}
                            for name, s in zip(LINKS, robot.sections, strict=True)}
    if robot.drive is not None and "drive" in data:
        data["drive"]["gear_ratio"] = robot.drive.gear_ratio
    lines = [f"# {line}" for line in header.splitlines()]
    for section, body in data.items():
        lines += ["", f"[{section}]"] + [f"{key} = {_value(value)}" for key, value in body.items()]
    return "\n".join(lines) + "\n"


def identified_robot_file(source: Mapping[str, Any], robot: Robot, header: str) -> str:
    """The TOML text of robot file `source` with the inertial data and friction coefficients of
    `robot` (an identified one), every link's per leg; a [material]'s density is left out, since the
    links' data no longer follow their sections (which every leg shares), and the friction's
    smoothing and load-dependent part are kept as they were."""
    inertial = robot.require_inertial()
    data = {section: dict(body) for section, body in source.items()}
    legs = [inertial.leg(k) for k in range(LEGS)]
    data["masses"] = {**{name: [leg.masses[j] for leg in legs] for j, name in enumerate(LINKS)},
                      "platform": inertial.platform_mass}
    data["centre_of_mass"] = {name: {f"leg{k + 1}": list(leg.com[j]) for k, leg in enumerate(legs)}
                              for j, name in enumerate(LINKS)}
    data["inertia"] = {name: {f"leg{k + 1}": [list(row) for row in leg.inertia[j]] for k, leg in enumerate(legs)}
                       for j, name in enumerate(LINKS)}
    if robot.friction is not None:
        f = robot.friction
        data["friction"] = {**data.get("friction", {}),
                            "actuated": {"coulomb": f.actuated_coulomb, "viscous": f.actuated_viscous},
                            "passive": {"coulomb": f.passive_coulomb, "viscous": f.passive_viscous}}
    if "density" in data.get("material", {}):
        del data["material"]["density"]
    return design_robot_file(data, robot, header)
