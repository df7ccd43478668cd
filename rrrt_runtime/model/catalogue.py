"""Catalogues of motors and gearboxes: the discrete choices of a drive (spec §9).

A catalogue is a TOML file of `[[motor]]` and `[[gearbox]]` entries, SI units, its keys those of a
robot file's `[drive]` wherever the meaning is the same (spec §9), plus each part's mass and price:

```toml
currency = "EUR"            # optional: the unit of every price
[[motor]]
name = "servo-400W"
rated_torque = 1.27         # N·m, continuous (RMS), motor side
peak_torque = 3.8           # N·m
max_speed = 523.6           # rad/s
torque_constant = 0.5       # N·m/A
resistance = 1.5            # ohm
rotor_inertia = 3.0e-5      # kg m²
mass = 1.2                  # kg
price = 400.0               # in `currency`
[[gearbox]]
name = "planetary-30"
gear_ratio = 30.0           # motor turns per joint turn
gear_efficiency = 0.94
inertia = 1.0e-5            # kg m², referred to the input (motor) side
max_torque = 120.0          # N·m, output (joint) side
mass = 1.5                  # kg
price = 300.0
```

A motor and a gearbox make one Drive, the same on every leg: the gearbox's inertia adds to the
rotor's (both turn at the motor speed), the ratings are the motor's. The gearbox's output torque
limit has no Drive field: it bounds the joint torque (design.catalogue makes it a TorqueBound).
"""
import os
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..core.errors import InputError, describe, instance
from ..core.files import check_input
from ..core.tolerances import MAX_MAGNITUDE
from ..core.types import StrPath
from .robot import Drive

#: A catalogue's drives are on all three legs: its cost and mass count each part this many times.
LEGS_PER_ROBOT = 3

#: Keys of a [[motor]] entry beside `name` and the rule each value obeys.
MOTOR_KEYS = {"rated_torque": "> 0", "peak_torque": "> 0", "max_speed": "> 0", "torque_constant": "> 0",
              "resistance": ">= 0", "rotor_inertia": ">= 0", "mass": ">= 0", "price": ">= 0"}
#: Keys of a [[gearbox]] entry beside `name` and the rule each value obeys.
GEARBOX_KEYS = {"gear_ratio": "> 0", "gear_efficiency": "in (0, 1]", "inertia": ">= 0", "max_torque": "> 0",
                "mass": ">= 0", "price": ">= 0"}
_RULES = {"> 0": lambda v: v > 0, ">= 0": lambda v: v >= 0, "in (0, 1]": lambda v: 0 < v <= 1}


@dataclass(frozen=True)
class Motor:
    """A catalogue motor (SI; price in the catalogue's currency)."""

    name: str
    rated_torque: float  # N·m, continuous (RMS), motor side
    peak_torque: float  # N·m
    max_speed: float  # rad/s
    torque_constant: float  # N·m/A
    resistance: float  # ohm
    rotor_inertia: float  # kg m²
    mass: float  # kg
    price: float


@dataclass(frozen=True)
class Gearbox:
    """A catalogue gearbox (SI; price in the catalogue's currency)."""

    name: str
    gear_ratio: float  # motor turns per joint turn
    gear_efficiency: float  # in (0, 1]
    inertia: float  # kg m², input (motor) side
    max_torque: float  # N·m, output (joint) side
    mass: float  # kg
    price: float


@dataclass(frozen=True)
class Catalogue:
    """Motors and gearboxes to choose a drive from (the module docstring); `origin` names the file."""

    motors: tuple[Motor, ...]
    gearboxes: tuple[Gearbox, ...]
    currency: str = ""
    origin: str = "catalogue"

    def motor(self, which: int | str) -> Motor:
        """The motor of index `which` (0-based) or name `which`."""
        return _pick(self.origin, "motor", self.motors, which)

    def gearbox(self, which: int | str) -> Gearbox:
        """The gearbox of index `which` (0-based) or name `which`."""
        return _pick(self.origin, "gearbox", self.gearboxes, which)

    def drive(self, motor: int | str, gearbox: int | str, base: Drive | None = None) -> Drive:
        """The drive of every leg made of `motor` and `gearbox` (index or name).

        Parameters
        ----------
        motor, gearbox : int or str
            An entry's index (0-based, in file order) or its name.
        base : Drive, optional
            Where the electrical set-up comes from (regeneration, shared_bus), which no catalogue
            part decides; default Drive()'s.

        Returns
        -------
        Drive
            The motor's constants and ratings, the gearbox's ratio and efficiency, and as rotor
            inertia the motor's plus the gearbox's (both referred to the motor side).

        Examples
        --------
        >>> c = example_catalogue()
        >>> c.drive(0, 0).gear_ratio == c.gearboxes[0].gear_ratio
        True
        """
        m, g = self.motor(motor), self.gearbox(gearbox)
        base = Drive() if base is None else instance("base drive", base, Drive)
        return replace(base, gear_ratio=g.gear_ratio, gear_efficiency=g.gear_efficiency,
                       rotor_inertia=m.rotor_inertia + g.inertia, torque_constant=m.torque_constant,
                       resistance=m.resistance, rated_torque=m.rated_torque, peak_torque=m.peak_torque,
                       max_speed=m.max_speed)

    def cost(self, motor: int | str, gearbox: int | str) -> float:
        """The price of the robot's drives: motor and gearbox, on each of the three legs (nothing
        else: no amplifiers, cabling or assembly), in the catalogue's currency."""
        return LEGS_PER_ROBOT * (self.motor(motor).price + self.gearbox(gearbox).price)

    def mass(self, motor: int | str, gearbox: int | str) -> float:
        """The mass of the robot's drives, kg: motor and gearbox on each of the three legs (they sit on
        the base, so none of it moves with the platform)."""
        return LEGS_PER_ROBOT * (self.motor(motor).mass + self.gearbox(gearbox).mass)


def _pick(origin: str, kind: str, entries: tuple[Any, ...], which: int | str) -> Any:
    if isinstance(which, str):
        for entry in entries:
            if entry.name == which:
                return entry
        raise InputError(f"{origin}: no {kind} named {which!r}; expected one of "
                         f"{', '.join(repr(e.name) for e in entries)}")
    if isinstance(which, bool) or not isinstance(which, int) or not 0 <= which < len(entries):
        raise InputError(f"{origin}: {kind} index must be an integer from 0 to {len(entries) - 1} (or a name), "
                         f"got {describe(which)}")
    return entries[which]


def _entry(origin: str, kind: str, i: int, table: object, rules: dict[str, str]) -> dict[str, Any]:
    """The values of [[kind]] entry i (0-based), checked: every key present, known, a number obeying its rule."""
    where = f"{origin}: [[{kind}]] entry {i + 1}"
    if not isinstance(table, dict):
        raise InputError(f"{where} must be a table of keys, got {describe(table)}")
    name = table.get("name")
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: 'name' must be a non-empty string, got {describe(name)}")
    where = f"{where} ({name!r})"
    unknown = sorted(set(table) - set(rules) - {"name"})
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}; expected name, {', '.join(rules)}")
    missing = [key for key in rules if key not in table]
    if missing:
        raise InputError(f"{where}: missing key(s) {', '.join(missing)}; a {kind} needs name, {', '.join(rules)}")
    values: dict[str, Any] = {"name": name}
    for key, rule in rules.items():
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where}: {key} must be a number, got {describe(value)}")
        if not (abs(value) <= MAX_MAGNITUDE and _RULES[rule](value)):
            raise InputError(f"{where}: {key} must be {rule} (and finite), got {describe(value)}")
        values[key] = float(value)
    return values


def _entries(origin: str, data: dict[str, Any], kind: str, rules: dict[str, str]) -> list[dict[str, Any]]:
    tables = data.get(kind)
    if not isinstance(tables, list) or not tables:
        raise InputError(f"{origin}: expected at least one [[{kind}]] entry, got {describe(tables)}")
    entries = [_entry(origin, kind, i, t, rules) for i, t in enumerate(tables)]
    seen: set[str] = set()
    for e in entries:
        if e["name"] in seen:
            raise InputError(f"{origin}: two [[{kind}]] entries are named {e['name']!r}; names must be unique")
        seen.add(e["name"])
    return entries


def catalogue_from_dict(data: dict[str, Any], origin: str = "catalogue") -> Catalogue:
    """A Catalogue from a parsed TOML document (load_catalogue's checks; `origin` names it in messages)."""
    unknown = sorted(set(data) - {"motor", "gearbox", "currency"})
    if unknown:
        raise InputError(f"{origin}: unknown top-level key(s) {', '.join(unknown)}; expected [[motor]], "
                         "[[gearbox]] and optionally currency")
    currency = data.get("currency", "")
    if not isinstance(currency, str):
        raise InputError(f"{origin}: currency must be a string (e.g. \"EUR\"), got {describe(currency)}")
    motors = [Motor(**e) for e in _entries(origin, data, "motor", MOTOR_KEYS)]
    for m in motors:
        if m.peak_torque < m.rated_torque:
            raise InputError(f"{origin}: [[motor]] {m.name!r}: peak_torque ({m.peak_torque:g} N·m) must be at least "
                             f"rated_torque ({m.rated_torque:g} N·m)")
    gearboxes = [Gearbox(**e) for e in _entries(origin, data, "gearbox", GEARBOX_KEYS)]
    return Catalogue(tuple(motors), tuple(gearboxes), currency, origin)


def load_catalogue(path: StrPath) -> Catalogue:
    """Read and validate a catalogue TOML file (the module docstring gives its keys).

    Parameters
    ----------
    path : str or os.PathLike
        The catalogue file.

    Returns
    -------
    Catalogue
        Its motors and gearboxes, in file order.

    Raises
    ------
    InputError
        If the file cannot be read or is not TOML, or an entry lacks a key, has an unknown one, a value
        that is not a number or breaks its rule (ratings > 0), or two entries of a kind share a name:
        the message names the file, the entry and the key.

    Examples
    --------
    >>> load_catalogue("catalogue.toml")  # doctest: +SKIP
    """
    if not os.fspath(instance("catalogue file", path, (str, os.PathLike))):
        raise InputError("the catalogue file name is empty; expected a TOML file")
    path = Path(path)
    check_input(path, "catalogue file", "a TOML file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise InputError(f"cannot read catalogue file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (expected UTF-8 TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return catalogue_from_dict(data, str(path))


def example_catalogue() -> Catalogue:
    """The illustrative catalogue shipped with the package (presets/catalogue-example.toml).

    Examples
    --------
    >>> len(example_catalogue().motors) > 0
    True
    """
    from importlib import resources

    text = resources.files("rrrt_runtime").joinpath("presets", "catalogue-example.toml").read_text(encoding="utf-8")
    return catalogue_from_dict(tomllib.loads(text), "catalogue-example")
