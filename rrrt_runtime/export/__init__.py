"""Exports of a robot for use outside Python.

`FORMATS` lists every export format (the CLI's `--format` choices); `export` dispatches to the
format's module, imported on first use. Formats: `c` (rrrt_runtime.export.c: standalone C for
real-time controllers).
"""
import importlib

#: Export formats, each a module rrrt_runtime.export.<name> with export_<name>(robot, directory, ...).
FORMATS = ("c",)


def export(robot, directory, format, **options):
    """Write `robot` into `directory` in `format` (one of FORMATS); returns the written paths.

    `options` are the format's own keywords (for `c`: parameters, force).
    """
    from ..errors import InputError

    if format not in FORMATS:
        raise InputError(f"unknown export format {format!r}; expected one of {', '.join(FORMATS)}")
    module = importlib.import_module(f"{__name__}.{format}")
    return getattr(module, f"export_{format}")(robot, directory, **options)
