"""The runnable examples in the runtime's docstrings are tests too (the package root's included)."""
import doctest
import importlib
import pkgutil

import pytest

import rrrt_runtime

#: Every module of the package and its subpackages, but the `python -m` entry point, which runs the CLI.
MODULES = ["rrrt_runtime"] + sorted(m.name for m in pkgutil.walk_packages(rrrt_runtime.__path__, "rrrt_runtime.")
                                    if m.name != "rrrt_runtime.__main__")


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
