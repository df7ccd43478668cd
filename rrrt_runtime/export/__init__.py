"""Exports of a robot for use outside Python.

`FORMATS` lists every export format (the CLI's `--format` choices); `export` dispatches to the
format's module, imported on first use. Formats: `c` (rrrt_runtime.export.c: standalone C for
real-time controllers, into a directory), `mjcf` (rrrt_runtime.export.mjcf: the closed chain
for MuJoCo, one file) and `urdf` (rrrt_runtime.export.urdf: the spanning tree for RViz, one file).
"""
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..core.types import StrPath
    from ..model.robot import Robot


@dataclass(frozen=True)
class Format:
    """An export format: what it is for, whether it writes a directory (else one file), and the
    keywords of its own that export() passes on (besides force)."""

    description: str
    directory: bool
    options: tuple[str, ...] = ()


#: Export formats, each a module rrrt_runtime.export.<name> with export_<name>(robot, output, ...).
FORMATS = {"c": Format("standalone C", directory=True, options=("parameters",)),
           "mjcf": Format("MuJoCo", directory=False, options=("pose",)),
           "urdf": Format("RViz, Pinocchio", directory=False)}


def export(robot: "Robot", output: "StrPath", format: str, **options: Any) -> list[Path]:
    """Write `robot` to `output` (c: a directory; mjcf, urdf: a file) in `format` (one of FORMATS);
    returns the written paths.

    `options` are the format's own keywords (c: parameters, force; mjcf: pose, force; urdf: force).
    """
    from ..core.errors import InputError

    if not isinstance(format, str) or format not in FORMATS:
        raise InputError(f"unknown export format {format!r}; expected one of {', '.join(FORMATS)}")
    unknown = [name for name in options if name != "force" and name not in FORMATS[format].options]
    if unknown:
        owners = [name for name, f in FORMATS.items() if unknown[0] in f.options]
        raise InputError(f"option {unknown[0]!r} applies to format {' or '.join(owners) or 'none'} only, got "
                         f"format {format!r}")
    module = importlib.import_module(f"{__name__}.{format}")
    return getattr(module, f"export_{format}")(robot, output, **options)
