"""Exports of a robot for use outside Python.

`FORMATS` lists every export format (the CLI's `--format` choices); `export` dispatches to the
format's module, imported on first use. Formats: `c` (rrrt_runtime.export.c: standalone C for
real-time controllers, into a directory), `mjcf` (rrrt_runtime.export.mjcf: the closed chain
for MuJoCo, one file) and `urdf` (rrrt_runtime.export.urdf: the spanning tree for RViz, one file).
"""
import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..core.types import StrPath
    from ..model.robot import Robot

#: Export formats, each a module rrrt_runtime.export.<name> with export_<name>(robot, output, ...).
FORMATS = ("c", "mjcf", "urdf")


def export(robot: "Robot", output: "StrPath", format: str, **options: Any) -> list[Path]:
    """Write `robot` to `output` (c: a directory; mjcf, urdf: a file) in `format` (one of FORMATS);
    returns the written paths.

    `options` are the format's own keywords (c: parameters, force; mjcf: pose, force; urdf: force).
    """
    from ..core.errors import InputError

    if format not in FORMATS:
        raise InputError(f"unknown export format {format!r}; expected one of {', '.join(FORMATS)}")
    module = importlib.import_module(f"{__name__}.{format}")
    return getattr(module, f"export_{format}")(robot, output, **options)
