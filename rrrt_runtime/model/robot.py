"""Immutable, validated description of a 3-RRRT robot, read from TOML presets or a user's file.

File format (every section but [geometry] is optional; units: SI, as in every shipped robot; a
robot for kinematics only may use any one consistent length unit):

    [geometry]          # each length one number for every leg, or a list of three (legs 1..3)
    L1 = 0.4            # link 1 (actuated crank)
    L2 = 0.1            # link 2
    L3 = [0.8, 0.81, 0.79]  # link 3, here per leg
    R = 0.4             # radius of the base joint circle
    r = 0.1             # radius of the platform joint circle
    phi = [0.0, 2.0944, 4.1888]     # optional, rad: the legs' angles about the base z axis (default 0, 2π/3, 4π/3)
    theta1_offset = [0.0, 0.0, 0.0]  # optional, rad: encoder zeros, true θ1 = commanded θ1 + offset (default 0)
    [masses]            # kg; needed for dynamics only
    link1 = 2.0
    link2 = 0.5
    link3 = [2.0, 2.1, 1.9]   # per leg: a list of three (legs 1..3), or a table as below
    platform = 3.0
    [centre_of_mass]    # optional, frame j of link j; default (L_j/2, 0, 0)
    link1 = [0.2, 0.0, 0.0]
    link2 = { leg1 = [0.05, 0.0, 0.0], leg2 = [0.05, 0.01, 0.0], leg3 = [0.05, 0.0, 0.0] }  # per leg
    [inertia]           # optional, kg m^2 about the centre of mass, frame j; a 3x3 list or a
    link1 = [0.0, 0.0267, 0.0267]   # diagonal; default diag(0, m L^2/12, m L^2/12)
    [environment]
    gravity = [0.0, 0.0, -9.81]     # m/s^2, base frame
    platform_force = [0.0, 0.0, 0.0]  # N, external force on the platform at its centre, base frame
    [sections]          # optional: link cross-sections (frame j's y-z plane), m
    link1 = { shape = "tube", outer = 0.03, inner = 0.026 }   # rod: diameter; rectangle: width (y), height (z)
    [material]          # needed with [sections]: E (Pa), nu or G (Pa), density (kg/m^3), yield (Pa)
    E = 2.1e11
    nu = 0.3
    density = 7850
    yield = 2.35e8
    [stiffness]
    actuated = 1e4      # torsional stiffness of every actuated joint, N m/rad

With [sections] and a density, a link's mass, centre of mass and inertia follow from its section
(a uniform beam along x) unless [masses], [centre_of_mass] or [inertia] give them (a given mass
scales the section's inertia); the platform's mass is then [masses] platform, or 0 kg without it.
Any link's entry of [masses], [centre_of_mass] or [inertia] may be a table { leg1, leg2, leg3 }
of per-leg values (except with [sections] and a density, which every leg shares).
Derived data follow the lengths and sections of every copy (Robot.given_inertial: with_geometry,
with_sections) and, as CasADi expressions, of a design (dynamics.parameter_vector).
"""
import math
import numbers
import os
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from dataclasses import fields as dataclass_fields
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from rrrt_runtime._generated.layout import GEOMETRY, LEG_ANGLE, LEG_GEOMETRY, LEGS, LINKS, PHI
from ..core.types import FloatArray, StrPath, Symbolic

from ..core.defaults import GRAVITY, PLATFORM_FORCE
from ..core.errors import InputError, Topic, count, describe, finite_array, finite_number, instance
from ..core.files import check_input
from ..core.tolerances import INERTIA_TOL, MAX_MAGNITUDE, MIN_ROBOT_SIZE

# PHI (the legs' default angular positions about the base z axis, spec §1) and LINKS come from the derivation.

#: Geometry's lengths per leg, by name: LEG_GEOMETRY but the leg angle.
LENGTHS = tuple(name for name in LEG_GEOMETRY if name != LEG_ANGLE)
#: The actuated joint's encoder zero per leg (spec §11, §13): the true angle is the commanded one plus it.
OFFSET = "theta1_offset"


def leg_slice(name: str) -> slice:
    """The entries name_1 .. name_LEGS of LEG_GEOMETRY entry `name` in the geometry vector (GEOMETRY)."""
    return slice(GEOMETRY.index(f"{name}_1"), GEOMETRY.index(f"{name}_{LEGS}") + 1)


#: Per leg, the geometry vector's indices of its LEG_GEOMETRY entries.
LEG_GEOMETRY_INDEX = tuple(tuple(GEOMETRY.index(f"{name}_{k + 1}") for name in LEG_GEOMETRY) for k in range(LEGS))
#: The per-leg L3 entries of the geometry vector.
L3_ENTRIES = leg_slice("L3")


#: Per entry of the geometry vector, whether it is a length (else an angle, phi_k).
LENGTH_ENTRIES = np.array([name.rpartition("_")[0] in LENGTHS for name in GEOMETRY])


def scaled_geometry(geom: Symbolic | FloatArray, s: Any) -> Any:
    """A geometry vector in units of the length `s`: its lengths divided by s, its angles kept
    (NumPy, or CasADi where either is symbolic)."""
    if isinstance(geom, (ca.SX, ca.MX)) or isinstance(s, (ca.SX, ca.MX)):
        return ca.vertcat(*(geom[i] / s if length else geom[i] for i, length in enumerate(LENGTH_ENTRIES)))
    g = np.asarray(geom, dtype=float)
    return np.where(LENGTH_ENTRIES, g / s, g)


def leg_entries(geom: Symbolic | FloatArray, k: int) -> list[Any]:
    """Leg k's LEG_GEOMETRY entries (a list) from a robot geometry vector `geom` (NumPy or CasADi)."""
    return [geom[i] for i in LEG_GEOMETRY_INDEX[k]]


def link_lengths(geom: Symbolic | FloatArray, k: int) -> tuple[Any, ...]:
    """Leg k's link lengths L1_k, L2_k, L3_k, link j's along frame j's x axis (NumPy or CasADi entries)."""
    entries = dict(zip(LEG_GEOMETRY, leg_entries(geom, k)))
    return tuple(entries[f"L{j + 1}"] for j in range(len(LINKS)))


def geometry_fields(geom: ArrayLike) -> dict[str, Any]:
    """Geometry's fields of a geometry vector (GEOMETRY), per leg: the inverse of Geometry.vector()
    (the encoder offsets, which are not in it, excepted)."""
    g = np.asarray(geom, dtype=float)
    return {name: tuple(float(v) for v in g[leg_slice(name)]) for name in LEG_GEOMETRY}

PRESETS = ("thesis-kinematics", "thesis-dynamics", "thesis-dynamics-servo")
#: The robot of every command that is given none (the CLI's --preset default).
DEFAULT_PRESET = "thesis-dynamics"

_SCHEMA = {
    "geometry": LENGTHS + (LEG_ANGLE, OFFSET),
    "masses": LINKS + ("platform",),
    "centre_of_mass": LINKS,
    "inertia": LINKS,
    "environment": ("gravity", "platform_force"),
    "friction": ("actuated", "passive", "smoothing", "load_dependent"),
    "sections": LINKS,
    "material": ("E", "nu", "G", "density", "yield"),
    "stiffness": ("actuated",),
    "drive": ("gear_ratio", "gear_efficiency", "rotor_inertia", "torque_constant", "resistance", "regeneration",
              "shared_bus", "rated_torque", "peak_torque", "max_speed"),
}
#: Keys of the tables inside [friction].
#: Dimensions of each section shape, m.
SHAPES = {"rod": ("diameter",), "tube": ("outer", "inner"), "rectangle": ("width", "height")}
_FRICTION_TABLES = {"actuated": ("coulomb", "viscous"), "passive": ("coulomb", "viscous"),
                    "load_dependent": ("mu", "pin_radius")}


@dataclass(frozen=True)
class Geometry:
    """Per leg (legs 1..3, spec §11 and §13): link lengths L1, L2, L3, joint-circle radii R, r, the
    leg's angle phi about the base z axis (rad) and the actuated joint's encoder offset (rad: the
    true θ1 is the commanded one plus it). A length or offset given as one number is every leg's;
    phi defaults to PHI (0, 2π/3, 4π/3), the offsets to 0. Every field is kept as a tuple of 3."""

    L1: Any
    L2: Any
    L3: Any
    R: Any
    r: Any
    phi: Any = PHI
    theta1_offset: Any = (0.0,) * LEGS

    def __post_init__(self) -> None:
        for name in LENGTHS:
            values = _legs_of(name, getattr(self, name), scalar=True)
            object.__setattr__(self, name, tuple(
                _require_positive(name if len(set(values)) == 1 else f"{name} of leg {k + 1}", v)
                for k, v in enumerate(values)))
        for name, what in ((LEG_ANGLE, "angle"), (OFFSET, "offset")):
            values = _legs_of(name, getattr(self, name), scalar=name == OFFSET)
            object.__setattr__(self, name, tuple(finite_number(f"{name} of leg {k + 1} ({what}, rad)", v, MAX_MAGNITUDE)
                                                 for k, v in enumerate(values)))
        if self.scale < MIN_ROBOT_SIZE:
            raise InputError(f"the robot's size max L1 + max L2 + max L3 + max R + max r = {self.scale:g} is below "
                             f"{MIN_ROBOT_SIZE:g}: the squares of its lengths underflow double precision; expected "
                             "lengths in a larger unit")

    def vector(self) -> FloatArray:
        """The geometry input `geom` of the robot's functions: GEOMETRY (L1_1, L1_2, L1_3, L2_1, ..., phi_3)."""
        return self._vector.copy()

    def scaled(self) -> tuple[float, FloatArray]:
        """(scale, the geometry vector in units of it), read-only: the kinematics' unit-free inputs."""
        return self.scale, self._scaled

    def __getstate__(self) -> dict[str, Any]:
        # The fields alone: the cached values below are rebuilt (and read-only) after unpickling.
        return {f.name: getattr(self, f.name) for f in dataclass_fields(self)}

    # Built once per Geometry (fields are frozen): a single FK or IK call costs about 70 µs, and
    # building these from the fields took a quarter of it.
    @cached_property
    def _vector(self) -> FloatArray:
        v = np.array([self._entry(name) for name in GEOMETRY])
        v.flags.writeable = False
        return v

    @cached_property
    def _scaled(self) -> FloatArray:
        v = scaled_geometry(self._vector, self.scale)
        v.flags.writeable = False
        return v

    def _entry(self, name: str) -> float:
        """The geometry vector's entry `name` (GEOMETRY): leg k's value of the field, name_k."""
        attribute, _, leg = name.rpartition("_")
        return float(getattr(self, attribute)[int(leg) - 1])

    def leg(self, k: int) -> FloatArray:
        """The leg input of the generated leg functions: [L1_k, L2_k, L3_k, R_k, r_k, phi_k] (k = 0, 1, 2)."""
        k = count("leg index k (0-based)", k, 0, LEGS - 1)
        return np.array(leg_entries(self.vector(), k))

    @property
    def per_leg(self) -> bool:
        """Whether the legs differ from the thesis's identical ones at PHI without offsets."""
        return (any(len(set(getattr(self, name))) > 1 for name in LENGTHS) or self.phi != PHI
                or any(self.theta1_offset))

    @cached_property
    def scale(self) -> float:
        """A length of the robot's size, for tolerances that must not depend on the unit: the sum
        of each length's largest value over the legs (L1 + L2 + L3 + R + r for identical legs)."""
        return max(self.L1) + max(self.L2) + max(self.L3) + max(self.R) + max(self.r)

    @property
    def reach(self) -> float:
        """The longest leg's L1 + L2 + L3: the platform is at most this far from a base joint."""
        return max(a + b + c for a, b, c in zip(self.L1, self.L2, self.L3))


def _legs_of(name: str, value: Any, scalar: bool) -> tuple[Any, ...]:
    """Geometry entry `name` as LEGS values: a list of LEGS, or (where `scalar`) one for every leg."""
    if isinstance(value, (tuple, list, np.ndarray)):
        values = tuple(value.tolist() if isinstance(value, np.ndarray) else value)  # an entry of a list fails its check
        if len(values) != LEGS:
            raise InputError(f"{name} must be {'one number or ' if scalar else ''}a list of {LEGS} (one per leg, "
                             f"legs 1..{LEGS}), got {describe(value)}")
        return values
    if not scalar:
        raise InputError(f"{name} must be a list of {LEGS} values (rad, one per leg), got {describe(value)}")
    return (value,) * LEGS


@dataclass(frozen=True)
class Inertial:
    """Masses (kg), centres of mass and inertias per link; None means the slender-rod default.

    Each link's entry is one value for every leg, or a tuple of three (legs 1..3): masses
    (2.0, (0.5, 0.55, 0.5), 2.0) give link2 a mass per leg; com and inertia likewise, a per-leg
    tuple holding a value (or None) per leg. `leg(k)` is leg k's values, one per link.
    """

    masses: tuple  # (m1, m2, m3)
    platform_mass: float
    com: tuple = (None, None, None)  # per link: (3,) in frame j, or None for (L_j/2, 0, 0)
    inertia: tuple = (None, None, None)  # per link: (3, 3) about the COM in frame j, or None

    def __post_init__(self) -> None:
        # Tuples throughout: the description is immutable and hashable (it keys cached Functions).
        if not isinstance(self.masses, (tuple, list, np.ndarray)) or len(self.masses) != 3:
            raise InputError(f"masses must be 3 numbers (link1, link2, link3), got {describe(self.masses)}")
        platform = finite_number("mass of platform", self.platform_mass, MAX_MAGNITUDE)
        if not platform >= 0:
            raise InputError(f"mass of platform must be a finite number >= 0 kg, got {platform!r}")
        com, inertia = (tuple(value) if isinstance(value, (tuple, list)) else value for value in (self.com, self.inertia))
        if not (isinstance(com, tuple) and len(com) == 3 and isinstance(inertia, tuple) and len(inertia) == 3):
            raise InputError("centres of mass and inertias are needed for exactly 3 links (None for a default), "
                             f"got {describe(self.com)} and {describe(self.inertia)}")
        object.__setattr__(self, "masses", tuple(_per_leg(m, 0, _checked_mass, f"mass of {name}")
                                                 for name, m in zip(LINKS, self.masses)))
        object.__setattr__(self, "platform_mass", platform)
        object.__setattr__(self, "com", tuple(_per_leg(c, 1, _checked_com, f"centre of mass of {name}")
                                              for name, c in zip(LINKS, com)))
        object.__setattr__(self, "inertia", tuple(_per_leg(I, 2, _checked_inertia, f"inertia of {name}")
                                                  for name, I in zip(LINKS, inertia)))

    @property
    def per_leg(self) -> bool:
        """Whether some link's values are given per leg."""
        return any(self.leg(k) != self.leg(0) for k in (1, 2))

    def leg(self, k: int) -> "Inertial":
        """Leg k's (0-based) values: every link's entry a single value."""
        k = count("leg index k (0-based)", k, 0, 2)
        pick = [tuple(value[k] if isinstance(value, PerLeg) else value for value in values)
                for values in (self.masses, self.com, self.inertia)]
        return Inertial(pick[0], self.platform_mass, pick[1], pick[2])


class PerLeg(tuple):
    """A link's value per leg (legs 1..3), as Inertial holds it."""


def _per_leg(value: Any, ndim: int, check: Callable[[str, Any], Any], where: str) -> Any:
    """`value` checked by check(where, value) (None passes), or, where it is 3 values of `ndim`
    dimensions (or None), a PerLeg of them, each checked."""
    if isinstance(value, (tuple, list, np.ndarray)) and len(value) == 3 and (
            ndim == 0 or any(v is None or _depth(v) == ndim for v in value)):
        return PerLeg(None if v is None else check(f"{where} on leg {k + 1}", v) for k, v in enumerate(value))
    return None if value is None else check(where, value)


def _depth(value: Any) -> int:
    """How deep lists nest in `value` (0 for a number), along the first entries."""
    return 1 + _depth(value[0]) if isinstance(value, (tuple, list, np.ndarray)) and len(value) else int(
        isinstance(value, (tuple, list, np.ndarray)))


def _checked_mass(where: str, m: Any) -> float:
    m = finite_number(where, m, MAX_MAGNITUDE)
    if not m >= 0:
        raise InputError(f"{where} must be a finite number >= 0 kg, got {m!r}")
    return float(m)


def _checked_com(where: str, c: Any) -> tuple[float, ...]:
    return tuple(finite_array(where, c, (3,), MAX_MAGNITUDE).tolist())


@dataclass(frozen=True)
class Friction:
    """Friction at every joint (spec §9): τ_f = −(F_c tanh(q̇ / ω_s) + F_v q̇), opposing the motion,
    with F_c = F_c0 + μ ρ |f| when load-dependent (f: the joint's reaction force). The actuated
    joints (θ1) and the passive ones (θ2..θ5) have their own F_c0 and F_v. SI units."""

    actuated_coulomb: float = 0.0  # F_c0 of the actuated joints, N·m
    actuated_viscous: float = 0.0  # F_v of the actuated joints, N·m·s/rad
    passive_coulomb: float = 0.0  # F_c0 of the passive joints, N·m
    passive_viscous: float = 0.0  # F_v of the passive joints, N·m·s/rad
    smoothing: float = 0.01  # ω_s, rad/s: tanh replaces sign(q̇) below about this speed
    mu: float = 0.0  # coefficient of the load-dependent Coulomb part
    pin_radius: float = 0.0  # ρ, m

    def __post_init__(self) -> None:
        for name in ("actuated_coulomb", "actuated_viscous", "passive_coulomb", "passive_viscous", "mu",
                     "pin_radius"):
            value = finite_number(f"friction {name}", getattr(self, name), MAX_MAGNITUDE)
            if value < 0:
                raise InputError(f"friction {name} must be >= 0 (friction opposes the motion), got {value!r}")
            object.__setattr__(self, name, value)
        smoothing = finite_number("friction smoothing", self.smoothing, MAX_MAGNITUDE)
        if not smoothing > 0:
            raise InputError(f"friction smoothing must be a speed > 0 rad/s, got {smoothing!r}")
        object.__setattr__(self, "smoothing", smoothing)

    @property
    def load_dependent(self) -> bool:
        """Whether the Coulomb part grows with the joint load (the dynamics is then implicit)."""
        return self.mu * self.pin_radius > 0

    def vector(self) -> FloatArray:
        """[F_c0 actuated, F_v actuated, F_c0 passive, F_v passive, ω_s, μ ρ]: the dynamics' friction input."""
        return np.array([self.actuated_coulomb, self.actuated_viscous, self.passive_coulomb,
                         self.passive_viscous, self.smoothing, self.mu * self.pin_radius])


@dataclass(frozen=True)
class Drive:
    """The drive of each leg (spec §9): gearbox, motor, and optionally its ratings. SI units; the
    same drive on every leg."""

    gear_ratio: float = 1.0  # n, motor turns per joint turn
    gear_efficiency: float = 1.0  # η_g in (0, 1]
    rotor_inertia: float = 0.0  # J_m, kg m², motor side
    torque_constant: float = 1.0  # k_t, N·m/A
    resistance: float = 0.0  # R_w, ohm (winding)
    regeneration: float = 0.0  # η_r in [0, 1]: share of braking energy returned (0: braking resistor)
    shared_bus: bool = False  # the drives share a DC bus (braking of one feeds the others)
    rated_torque: float | None = None  # N·m, motor side, continuous (RMS)
    peak_torque: float | None = None  # N·m, motor side
    max_speed: float | None = None  # rad/s, motor side

    def __post_init__(self) -> None:
        checks = {"gear_ratio": "> 0", "gear_efficiency": "in (0, 1]", "rotor_inertia": ">= 0",
                  "torque_constant": "> 0", "resistance": ">= 0", "regeneration": "in [0, 1]"}
        for name, rule in checks.items():
            value = finite_number(f"drive {name}", getattr(self, name), MAX_MAGNITUDE)
            ok = {"> 0": value > 0, ">= 0": value >= 0, "in (0, 1]": 0 < value <= 1,
                  "in [0, 1]": 0 <= value <= 1}[rule]
            if not ok:
                raise InputError(f"drive {name} must be {rule}, got {value!r}")
            object.__setattr__(self, name, value)
        if not isinstance(self.shared_bus, (bool, np.bool_)):
            raise InputError(f"drive shared_bus must be true or false, got {describe(self.shared_bus)}")
        object.__setattr__(self, "shared_bus", bool(self.shared_bus))
        for name in ("rated_torque", "peak_torque", "max_speed"):
            value = getattr(self, name)
            if value is not None:
                value = finite_number(f"drive {name}", value, MAX_MAGNITUDE)
                if not value > 0:
                    raise InputError(f"drive {name} must be > 0, got {value!r}")
                object.__setattr__(self, name, value)
        if self.peak_torque is not None and self.rated_torque is not None and self.peak_torque < self.rated_torque:
            raise InputError(f"drive peak_torque ({self.peak_torque!r} N·m) must be at least rated_torque "
                             f"({self.rated_torque!r} N·m): the peak is what the motor gives for short times, the "
                             "rating what it gives continuously")

    @property
    def ratings(self) -> dict[str, float]:
        """{name: value} of the ratings given (rated_torque, peak_torque, max_speed)."""
        return {name: getattr(self, name) for name in ("rated_torque", "peak_torque", "max_speed")
                if getattr(self, name) is not None}


@dataclass(frozen=True)
class Section:
    """A link's cross-section in frame j's y-z plane (spec §10), SI: `rod` (diameter), `tube`
    (outer, inner diameters) or `rectangle` (width along y, height along z)."""

    shape: str
    dims: tuple  # the dimensions SHAPES names for the shape, m

    def __post_init__(self) -> None:
        if not isinstance(self.shape, str) or self.shape not in SHAPES:
            raise InputError(f"section shape must be one of {', '.join(SHAPES)}, got {describe(self.shape)}")
        names = SHAPES[self.shape]
        if not isinstance(self.dims, (tuple, list)) or len(self.dims) != len(names):
            raise InputError(f"a {self.shape} section needs {', '.join(names)}, got {describe(self.dims)}")
        dims = tuple(_require_positive(f"{self.shape} {n}", v) for n, v in zip(names, self.dims))
        if self.shape == "tube" and not dims[1] < dims[0]:
            raise InputError(f"a tube's inner diameter must be smaller than its outer one, got inner {dims[1]!r} "
                             f">= outer {dims[0]!r}")
        object.__setattr__(self, "dims", dims)

    @property
    def area(self) -> float:
        return section_area(self.shape, self.dims)

    @property
    def second_moments(self) -> tuple[float, float]:
        """(I_y, I_z) = (∫z² dA, ∫y² dA), m⁴: bending about frame j's y and z axes."""
        return section_second_moments(self.shape, self.dims)

    @property
    def torsion_constant(self) -> float:
        return section_torsion_constant(self.shape, self.dims)

    @property
    def outer_fibre(self) -> tuple[float, float]:
        """(c_y, c_z): the largest |y| and |z| of the section, m."""
        return section_outer_fibre(self.shape, self.dims)


# The section formulas take NumPy or CasADi dimensions alike: the design NLP differentiates them.
#: A dimension: a number, or a CasADi expression in the design parameters.
Dimension = TypeVar("Dimension", float, ca.SX, ca.MX)

def _symbolic(*values: object) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX)) for v in values)


def section_area(shape: str, dims: Sequence[Dimension]) -> Dimension:
    if shape == "rectangle":
        return dims[0] * dims[1]
    D, d = dims[0], dims[1] if shape == "tube" else 0.0
    return math.pi * (D ** 2 - d ** 2) / 4


def section_second_moments(shape: str, dims: Sequence[Dimension]) -> tuple[Dimension, Dimension]:
    """(I_y, I_z) = (∫z² dA, ∫y² dA), m⁴."""
    if shape == "rectangle":
        b, h = dims[0], dims[1]
        return b * h ** 3 / 12, h * b ** 3 / 12
    D, d = dims[0], dims[1] if shape == "tube" else 0.0
    I = math.pi * (D ** 4 - d ** 4) / 64
    return I, I


def section_torsion_constant(shape: str, dims: Sequence[Dimension]) -> Dimension:
    """Saint-Venant's J, m⁴: the polar moment for round sections; for a rectangle with sides
    a >= b, a b³ (1/3 − 0.21 (b/a)(1 − (b/a)⁴/12)) (Roark, within 0.5 %)."""
    if shape != "rectangle":
        return sum(section_second_moments(shape, dims))  # type: ignore[return-value]  # 0 + I_y + I_z
    a, b = rectangle_sides(dims)
    return a * b ** 3 * (1 / 3 - 0.21 * (b / a) * (1 - (b / a) ** 4 / 12))


def rectangle_sides(dims: Sequence[Dimension]) -> tuple[Dimension, Dimension]:
    """A rectangle's (longer, shorter) side."""
    if _symbolic(dims[0], dims[1]):
        return ca.fmax(dims[0], dims[1]), ca.fmin(dims[0], dims[1])
    return max(dims[0], dims[1]), min(dims[0], dims[1])


def section_outer_fibre(shape: str, dims: Sequence[Dimension]) -> tuple[Dimension, Dimension]:
    """(c_y, c_z): the largest |y| and |z| of the section, m."""
    if shape == "rectangle":
        return dims[0] / 2, dims[1] / 2
    return dims[0] / 2, dims[0] / 2


def section_vector(sections: Iterable["Section"]) -> FloatArray:
    """The dimensions of the three links' sections, concatenated (the design's section input)."""
    return np.array([v for s in sections for v in s.dims])


def section_slices_of(shapes: Iterable[str]) -> list[slice]:
    """Per link of the given section shapes, the slice of section_vector holding its dimensions."""
    out, start = [], 0
    for shape in shapes:
        out.append(slice(start, start + len(SHAPES[shape])))
        start += len(SHAPES[shape])
    return out


def beam_inertial(shape: str, dims: Sequence[Dimension], density: float, L: Dimension,
                  mass: Dimension | None = None) -> tuple[Dimension, tuple[Dimension, Dimension, Dimension]]:
    """(m, (I_xx, I_yy, I_zz)) of a uniform beam along x of length L: m = ρ A L (unless given),
    inertia m ((I_y + I_z) / A, L²/12 + I_y / A, L²/12 + I_z / A) about its centre; NumPy or CasADi."""
    A = section_area(shape, dims)
    Iy, Iz = section_second_moments(shape, dims)
    m = density * A * L if mass is None else mass
    return m, (m * (Iy + Iz) / A, m * (L ** 2 / 12 + Iy / A), m * (L ** 2 / 12 + Iz / A))


@dataclass(frozen=True)
class Material:
    """Elastic and strength data of the links (spec §10), SI. G = E / (2 (1 + ν)) unless given."""

    E: float  # Young's modulus, Pa
    G: float  # shear modulus, Pa
    density: float | None = None  # kg/m³: needed for masses from sections
    yield_strength: float | None = None  # Pa: needed for safety factors

    def __post_init__(self) -> None:
        for name in ("E", "G", "density", "yield_strength"):
            value = getattr(self, name)
            if value is None and name in ("density", "yield_strength"):
                continue
            value = finite_number(f"material {name}", value, MAX_MAGNITUDE)
            if not value > 0:
                raise InputError(f"material {name.replace('_strength', '')} must be > 0, got {value!r}")
            object.__setattr__(self, name, value)

    @classmethod
    def from_nu(cls, E: float, nu: float, density: float | None = None, yield_strength: float | None = None
                ) -> "Material":
        nu = finite_number("material nu", nu)
        if not -1 < nu <= 0.5:
            raise InputError(f"material nu (Poisson's ratio) must be in (-1, 0.5], got {nu!r}")
        return cls(E, finite_number("material E", E, MAX_MAGNITUDE) / (2 * (1 + nu)), density, yield_strength)


def section_inertial(sections: Sequence[Section], density: float, lengths: Sequence[float], platform_mass: float,
                     given: Sequence[tuple[Any, Any, Any]] | None = None) -> Inertial:
    """Inertial data of uniform beams along x with the given sections (beam_inertial), centre of mass
    at L/2. `given`: per link (mass, com, inertia) whose non-None entries win; a given mass scales the
    section's inertia (the same beam, of another density)."""
    masses, com, inertia = [], [], []
    for j, (section, L) in enumerate(zip(sections, lengths)):
        mass, centre, I = (None, None, None) if given is None else given[j]
        m, diagonal = beam_inertial(section.shape, section.dims, density, L, mass)
        masses.append(m)
        com.append((L / 2, 0.0, 0.0) if centre is None else centre)
        inertia.append(np.diag(diagonal).tolist() if I is None else I)
    return Inertial(tuple(masses), platform_mass, tuple(com), tuple(inertia))


@dataclass(frozen=True)
class Robot:
    """A 3-RRRT robot: geometry, and optionally the inertial data and environment of dynamics."""

    name: str
    geometry: Geometry
    inertial: Inertial | None = None
    gravity: tuple = GRAVITY
    platform_force: tuple = PLATFORM_FORCE
    friction: Friction | None = None  # None: frictionless joints (the thesis's model)
    drive: Drive | None = None  # None: ideal drives (torque at the joint is the motor's)
    sections: tuple | None = None  # (Section,) * 3 per link, the same on every leg; None: rigid links
    material: Material | None = None
    actuated_stiffness: float | None = None  # k_θ of every actuated joint, N·m/rad; None: not given
    #: Per link the (mass, com, inertia) given explicitly, None entries following from the section and
    #: the density; None: the inertial data are as given. With it the links' entries of `inertial` are
    #: derived here, so a copy with other lengths or sections has consistent dynamics.
    given_inertial: tuple | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InputError(f"robot name must be a string, got {describe(self.name)}")
        if not isinstance(self.geometry, Geometry):
            raise InputError(f"geometry must be a Geometry, got {describe(self.geometry)}")
        if self.inertial is not None and not isinstance(self.inertial, Inertial):
            raise InputError(f"inertial must be an Inertial or None, got {describe(self.inertial)}")
        for name, kind in (("friction", Friction), ("drive", Drive)):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), kind):
                raise InputError(f"{name} must be a {kind.__name__} or None, got {describe(getattr(self, name))}")
        for name in ("gravity", "platform_force"):
            value = finite_array(name, getattr(self, name), (3,), MAX_MAGNITUDE)
            object.__setattr__(self, name, tuple(value.tolist()))
        if self.sections is not None:
            if not (isinstance(self.sections, (tuple, list)) and len(self.sections) == len(LINKS)
                    and all(isinstance(s, Section) for s in self.sections)):
                raise InputError(f"sections must be 3 Sections (link1, link2, link3), got {describe(self.sections)}")
            object.__setattr__(self, "sections", tuple(self.sections))
            if self.material is None:
                raise InputError("link sections need a material (E, and nu or G)")
        if self.material is not None and not isinstance(self.material, Material):
            raise InputError(f"material must be a Material or None, got {describe(self.material)}")
        if self.actuated_stiffness is not None:
            k = finite_number("actuated stiffness", self.actuated_stiffness, MAX_MAGNITUDE)
            if not k > 0:
                raise InputError(f"actuated stiffness must be > 0 N·m/rad, got {k!r}")
            object.__setattr__(self, "actuated_stiffness", k)
        if self.given_inertial is not None:
            given = self.given_inertial
            if not (isinstance(given, (tuple, list)) and len(given) == 3
                    and all(isinstance(link, (tuple, list)) and len(link) == 3 for link in given)):
                raise InputError("given_inertial must be 3 (mass, com, inertia) triples (None where the section "
                                 f"decides), got {describe(given)}")
            # Tuples throughout: it keys the cached parameter Function.
            object.__setattr__(self, "given_inertial", tuple(
                (m, None if c is None else tuple(c), None if I is None else tuple(map(tuple, I)))
                for m, c, I in given))
            self._derive_inertial()

    def _derive_inertial(self) -> None:
        if self.sections is None or self.material.density is None:  # type: ignore[union-attr]  # sections need one
            # A copy without sections (rigid links) or without a density keeps the data last derived.
            object.__setattr__(self, "given_inertial", None)
            return
        lengths = link_lengths(self.geometry.vector(), 0)
        for j, link in enumerate(LINKS):
            if len(set(getattr(self.geometry, f"L{j + 1}"))) > 1 and self.given_inertial[j][0] is None:  # type: ignore[index]  # called with it
                raise InputError(f"robot '{self.name}': {link}'s mass cannot follow from its section with a different "
                                 f"L{j + 1} per leg (the legs share their inertial data); give [masses] {link}")
        platform = 0.0 if self.inertial is None else self.inertial.platform_mass
        object.__setattr__(self, "inertial", section_inertial(self.sections, self.material.density,  # type: ignore[union-attr]
                                                              lengths, platform, self.given_inertial))

    def with_sections(self, sections: tuple[Section, ...]) -> "Robot":
        """A copy with other link sections (3 Sections); derived inertial data follow them."""
        return replace(self, sections=sections)

    def with_geometry(self, **changes: Any) -> "Robot":
        """A copy with some geometry replaced, e.g. robot.with_geometry(L3=0.9) (every leg's) or
        robot.with_geometry(L1=(0.4, 0.41, 0.39)) (per leg)."""
        values = {f.name: getattr(self.geometry, f.name) for f in dataclass_fields(Geometry)}
        unknown = [name for name in changes if name not in values]
        if unknown:
            raise InputError(f"unknown geometry '{unknown[0]}'; expected one of {', '.join(values)}")
        values.update(changes)
        return replace(self, geometry=Geometry(**values))

    def require_inertial(self) -> Inertial:
        if self.inertial is None:
            raise InputError(
                f"robot '{self.name}' has no [masses] section: dynamics needs the link and platform "
                "masses (kg) and SI lengths (the preset thesis-dynamics has them)", topic=Topic.NO_INERTIAL)
        return self.inertial

    def explicit_friction(self, what: str) -> Friction | None:
        """self.friction (None without), unless its Coulomb part is load-dependent: that friction's
        torques depend on the joint loads, which depend on the torques, so only the runtime's
        fixed-point iteration (inverse_dynamics) solves it; InputError naming `what` cannot."""
        friction = self.friction
        if friction is not None and friction.load_dependent:
            raise InputError(f"robot '{self.name}' has load-dependent friction (mu * pin_radius > 0): its torques "
                             "depend on the joint loads, which only the runtime's inverse dynamics solves (a "
                             f"fixed-point iteration), and {what} cannot; expected Coulomb and viscous friction only "
                             "(mu = 0 or pin_radius = 0), or use inverse_dynamics")
        return friction


def _require_positive(name: str, value: object) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)) or not (
            math.isfinite(float(value)) and 0 < float(value) <= MAX_MAGNITUDE):
        raise InputError(f"{name} must be a finite length > 0 (and at most {MAX_MAGNITUDE:g}), got {describe(value)}")
    return float(value)


def _checked_inertia(where: str, I: Any) -> tuple[tuple[float, ...], ...]:
    """A physical inertia tensor about the centre of mass: symmetric, positive semidefinite, and
    with principal moments obeying the triangle inequality (each at most the sum of the other two,
    as for every real body; equality for a rod or a lamina)."""
    I = finite_array(where, I, (3, 3), MAX_MAGNITUDE)
    tol = INERTIA_TOL * max(np.abs(I).max(), 1e-300)
    if np.abs(I - I.T).max() > tol:
        raise InputError(f"{where} must be symmetric, got {I.tolist()}")
    eig = np.linalg.eigvalsh(I)
    if eig.min() < -tol:
        raise InputError(
            f"{where} must be positive semidefinite, got eigenvalues {eig.tolist()} kg m^2"
        )
    if eig[2] > eig[0] + eig[1] + tol:
        raise InputError(
            f"{where} is not a body's: its largest principal moment {eig[2]:.6g} kg m^2 exceeds the sum "
            f"of the other two ({eig[0]:.6g} + {eig[1]:.6g}); a rigid body has I1 <= I2 + I3 for every axis")
    return tuple(map(tuple, I.tolist()))


def _number(where: str, value: object) -> float:
    return finite_number(where, value, MAX_MAGNITUDE)


def _vector(where: str, value: Any, n: int = 3) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise InputError(f"{where} must be a list of {n} numbers, got {describe(value)}")
    return tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(value))


def robot_from_dict(data: Mapping[str, Any], name: str, origin: str) -> "Robot":
    """Validate a parsed TOML document; `origin` names the file in messages."""
    try:
        return _robot_from_dict(data, name, origin)
    except InputError as exc:
        message = str(exc)
        raise InputError(message if message.startswith(origin) else f"{origin}: {message}") from None


def _robot_from_dict(data: Mapping[str, Any], name: str, origin: str) -> "Robot":
    for section, body in data.items():
        if section not in _SCHEMA:
            raise InputError(f"{origin}: unknown section [{section}]; expected one of {', '.join(_SCHEMA)}")
        if not isinstance(body, dict):
            raise InputError(f"{origin}: '{section}' must be a [section] table")
        for key in body:
            if key not in _SCHEMA[section]:
                raise InputError(
                    f"{origin}: unknown key '{key}' in [{section}]; expected {', '.join(_SCHEMA[section])}"
                )
    geo = data.get("geometry")
    if geo is None:
        raise InputError(f"{origin}: missing section [geometry] with keys L1, L2, L3, R, r")
    missing = [k for k in LENGTHS if k not in geo]
    if missing:
        raise InputError(f"{origin}: [geometry] is missing {', '.join(missing)}")
    geometry = Geometry(**{key: _geometry_entry(f"{origin}: [geometry] {key}", geo[key], key != LEG_ANGLE)
                           for key in _SCHEMA["geometry"] if key in geo})
    sections = _sections(origin, data["sections"]) if "sections" in data else None
    material = _material(origin, data["material"]) if "material" in data else None
    if sections is not None and material is None:
        raise InputError(f"{origin}: [sections] needs a [material] section (E, and nu or G)")
    from_sections = sections is not None and material.density is not None  # type: ignore[union-attr]
    inertial = None
    if "masses" in data or from_sections:
        masses = data.get("masses", {})
        needed = ("platform",) if from_sections else _SCHEMA["masses"]
        missing = [k for k in needed if k not in masses]
        if missing:
            raise InputError(f"{origin}: [masses] is missing {', '.join(missing)}")
        com = data.get("centre_of_mass", {})
        inertia = data.get("inertia", {})
        given = [(_legs(f"{origin}: [masses] {k}", masses[k], _number, lists=True) if k in masses else None,
                  _legs(f"{origin}: [centre_of_mass] {k}", com[k], _vector) if k in com else None,
                  _legs(f"{origin}: [inertia] {k}", inertia[k], _inertia_matrix) if k in inertia else None)
                 for k in LINKS]
        platform = _number(f"{origin}: [masses] platform", masses["platform"]) if "platform" in masses else 0.0
        per_leg = [f"{section} {k}" for k, link in zip(LINKS, given)
                   for section, value in zip(("[masses]", "[centre_of_mass]", "[inertia]"), link)
                   if isinstance(value, PerLeg)]
        if from_sections and per_leg:
            raise InputError(f"{origin}: {per_leg[0]} is given per leg, but the links' inertial data follow their "
                             "[sections], which every leg shares; expected one value for every leg with [sections] "
                             "and a density")
        if from_sections:
            inertial = Inertial((0.0,) * 3, platform)  # the links' entries are derived by Robot
        else:
            inertial = Inertial(tuple(g[0] for g in given), platform, tuple(g[1] for g in given),
                                tuple(g[2] for g in given))
    elif "centre_of_mass" in data or "inertia" in data:
        raise InputError(f"{origin}: [centre_of_mass] and [inertia] need a [masses] section")
    stiffness = data.get("stiffness", {})
    env = data.get("environment", {})
    return Robot(
        name,
        geometry,
        inertial,
        _vector(f"{origin}: [environment] gravity", env["gravity"]) if "gravity" in env else GRAVITY,
        _vector(f"{origin}: [environment] platform_force", env["platform_force"])
        if "platform_force" in env else PLATFORM_FORCE,
        _friction(origin, data["friction"]) if "friction" in data else None,
        _drive(origin, data["drive"]) if "drive" in data else None,
        sections,
        material,
        _number(f"{origin}: [stiffness] actuated", stiffness["actuated"]) if "actuated" in stiffness else None,
        tuple(tuple(g) for g in given) if from_sections else None,
    )


def _geometry_entry(where: str, value: Any, scalar: bool) -> float | tuple[float, ...]:
    """A [geometry] entry: a list of one number per leg (legs 1..3), or (where `scalar`) one number
    for every leg."""
    if isinstance(value, list) or not scalar:
        return _vector(where, value, LEGS)
    return _number(where, value)


def _sections(origin: str, table: Mapping[str, Any]) -> tuple[Section, ...]:
    missing = [k for k in LINKS if k not in table]
    if missing:
        raise InputError(f"{origin}: [sections] is missing {', '.join(missing)} (give every link a section, or none)")
    out = []
    for link in LINKS:
        where = f"{origin}: [sections] {link}"
        sub = table[link]
        if not isinstance(sub, dict) or not isinstance(sub.get("shape"), str) or sub["shape"] not in SHAPES:
            raise InputError(f"{where} must be a table {{ shape = ..., ... }} with shape one of {', '.join(SHAPES)}, "
                             f"got {describe(sub)}")
        names = SHAPES[sub["shape"]]
        wrong = [k for k in sub if k not in ("shape",) + names]
        absent = [k for k in names if k not in sub]
        if wrong or absent:
            raise InputError(f"{where}: a {sub['shape']} takes {', '.join(names)}"
                             + (f"; unknown key '{wrong[0]}'" if wrong else f"; missing {', '.join(absent)}"))
        try:
            out.append(Section(sub["shape"], tuple(_number(f"{where} {k}", sub[k]) for k in names)))
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    return tuple(out)


def _material(origin: str, table: Mapping[str, Any]) -> Material:
    if "E" not in table or ("nu" in table) == ("G" in table):
        raise InputError(f"{origin}: [material] needs E and exactly one of nu and G")
    optional = {"density": "density", "yield": "yield_strength"}
    extra = {field: _number(f"{origin}: [material] {key}", table[key]) for key, field in optional.items()
             if key in table}
    E = _number(f"{origin}: [material] E", table["E"])
    if "nu" in table:
        return Material.from_nu(E, _number(f"{origin}: [material] nu", table["nu"]), **extra)
    return Material(E, _number(f"{origin}: [material] G", table["G"]), **extra)


def _friction(origin: str, table: Mapping[str, Any]) -> Friction:
    values = {}
    for key, fields in _FRICTION_TABLES.items():
        if key not in table:
            continue
        sub = table[key]
        if not isinstance(sub, dict):
            raise InputError(f"{origin}: [friction] {key} must be a table {{ {', '.join(f'{f} = ...' for f in fields)} }}")
        unknown = [k for k in sub if k not in fields]
        if unknown:
            raise InputError(f"{origin}: unknown key '{unknown[0]}' in [friction] {key}; expected {', '.join(fields)}")
        for field in fields:
            if field in sub:
                name = field if key == "load_dependent" else f"{key}_{field}"
                values[name] = _number(f"{origin}: [friction] {key}.{field}", sub[field])
    if "smoothing" in table:
        values["smoothing"] = _number(f"{origin}: [friction] smoothing", table["smoothing"])
    return Friction(**values)


def _drive(origin: str, table: Mapping[str, Any]) -> Drive:
    values: dict[str, Any] = {key: value if key == "shared_bus" else _number(f"{origin}: [drive] {key}", value)
              for key, value in table.items()}
    return Drive(**values)


def _legs(where: str, value: Any, parse: Callable[[str, Any], Any], lists: bool = False) -> Any:
    """A [masses], [centre_of_mass] or [inertia] entry: one value (parse(where, value)) for every
    leg, or a table { leg1 = ..., leg2 = ..., leg3 = ... } of one per leg (for masses also a list
    of three); a PerLeg of them."""
    if lists and isinstance(value, list):
        return PerLeg(_vector(where + " (a mass, or a list of 3: one per leg)", value))
    if not isinstance(value, dict):
        return parse(where, value)
    keys = [f"leg{k + 1}" for k in range(LEGS)]
    if sorted(value) != keys:
        raise InputError(f"{where}: per-leg values need exactly the keys leg1, leg2, leg3, got "
                         f"{', '.join(value) or 'none'}")
    return PerLeg(parse(f"{where}.{key}", value[key]) for key in keys)


def _inertia_matrix(where: str, value: Any) -> tuple[tuple[float, ...], ...]:
    if isinstance(value, list) and len(value) == 3 and all(isinstance(v, list) for v in value):
        return tuple(_vector(f"{where}[{i}]", row) for i, row in enumerate(value))
    diag = _vector(where + " (a 3x3 list or a diagonal of 3)", value)
    return tuple(tuple(diag[i] if i == j else 0.0 for j in range(3)) for i in range(3))


def load_robot(path: StrPath) -> Robot:
    """Read and validate a robot TOML file.

    Parameters
    ----------
    path : str or os.PathLike
        The robot file (robot-files.md describes its sections).

    Returns
    -------
    Robot
        The validated robot, named after the file's stem.

    Raises
    ------
    InputError
        If the file cannot be read, is not TOML, or a section, key or value is not what a robot
        file holds (the message names the file and the key).

    Examples
    --------
    >>> load_robot("robot.toml")  # doctest: +SKIP
    """
    if not os.fspath(instance("robot file", path, (str, os.PathLike))):
        raise InputError("the robot file name is empty; expected a TOML file")  # Path("") would be "."
    path = Path(path)
    check_input(path, "robot file", "a TOML file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"cannot read robot file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (expected UTF-8 TOML)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: values are nested too deeply; a robot file holds numbers and lists of "
                         "at most two levels") from None
    return robot_from_dict(data, path.stem, str(path))


def preset(name: str) -> Robot:
    """One of the robots shipped with the package (PRESETS), every one in SI units.

    Parameters
    ----------
    name : str
        One of PRESETS.

    Returns
    -------
    Robot
        The preset robot.

    Raises
    ------
    InputError
        If `name` is not one of PRESETS.

    Examples
    --------
    >>> preset("thesis-kinematics").geometry.L1  # per leg
    (0.185, 0.185, 0.185)
    """
    if name not in PRESETS:
        raise InputError(f"unknown preset '{name}'; expected one of {', '.join(PRESETS)}")
    text = resources.files("rrrt_runtime").joinpath("presets", f"{name}.toml").read_text(encoding="utf-8")
    return robot_from_dict(tomllib.loads(text), name, f"preset {name}")
