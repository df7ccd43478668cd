"""The thesis's printed numbers and claims (presets/thesis-examples.toml), kept to compare against."""
import tomllib
from functools import cache
from importlib import resources
from typing import Any

#: The thesis's length unit in m: chapter 2 prints its kinematics in mm (thesis-examples.toml keeps
#: them so), the presets are SI.
THESIS_LENGTH = 1e-3


@cache
def _text() -> str:
    return resources.files("rrrt_runtime").joinpath("presets", "thesis-examples.toml").read_text(encoding="utf-8")


def thesis_examples() -> dict[str, Any]:
    """The thesis's examples and claims as a fresh dict (kinematics of chapter 2, the L3 of §3.5).

    >>> thesis_examples()["optimisation"]["L3"]
    0.8
    """
    return tomllib.loads(_text())
