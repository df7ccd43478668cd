"""The export formats are one registry (export.FORMATS): the library, the CLI's choices, options and
writers all follow it."""
import inspect

import pytest

import rrrt_runtime as rrrt
from rrrt_runtime.cli import export as cli_export
from rrrt_runtime.core.errors import InputError
from rrrt_runtime.export import FORMATS, export


def test_every_format_has_its_module_writer_and_cli_writer():
    import importlib

    assert set(cli_export.WRITERS) == set(FORMATS)
    for name, fmt in FORMATS.items():
        writer = getattr(importlib.import_module(f"rrrt_runtime.export.{name}"), f"export_{name}")
        keywords = set(list(inspect.signature(writer).parameters)[2:]) - {"force"}  # after (robot, output)
        assert keywords == set(fmt.options), name  # the registry names the writer's own keywords
        assert set(fmt.options) <= set(cli_export.OPTIONS)


@pytest.mark.parametrize("format, option", [("urdf", "pose"), ("mjcf", "parameters"), ("c", "pose")])
def test_an_option_of_another_format_is_refused_naming_its_format(tmp_path, format, option):
    owner = next(name for name, f in FORMATS.items() if option in f.options)
    with pytest.raises(InputError, match=f"{option!r} applies to format {owner} only"):
        export(rrrt.preset("thesis-dynamics"), tmp_path / "out", format, **{option: None})
    assert not (tmp_path / "out").exists()


def test_an_unknown_format_is_refused():
    with pytest.raises(InputError, match="unknown export format 'sdf'; expected one of c, mjcf, urdf"):
        export(rrrt.preset("thesis-dynamics"), "out", "sdf")
