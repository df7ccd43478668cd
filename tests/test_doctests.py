"""The runnable examples in the runtime's docstrings are tests too."""
import doctest
import importlib
import pkgutil

import pytest

import rrrt_runtime

MODULES = sorted(m.name for m in pkgutil.iter_modules(rrrt_runtime.__path__))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(f"rrrt_runtime.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
