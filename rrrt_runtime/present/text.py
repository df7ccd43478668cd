"""Plain-text formatting shared by the report and the command line: numbers, vectors and tables."""
import math
import textwrap
from collections.abc import Iterable, Sequence
from typing import SupportsFloat

import numpy as np
from numpy.typing import ArrayLike

from ..core.types import FloatArray


def unsigned_zero(text: str) -> str:
    """A formatted number without the sign of a zero: '-0.0000' and '-0' become '0.0000' and '0'.
    Every formatter here ends with it, so that no table prints -0."""
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def fmt(x: SupportsFloat | None, digits: int = 4) -> str:
    """A number for a table: fixed decimals, no '-0.0000', 'inf'/'nan' spelt out.

    >>> fmt(-0.00001), fmt(float("inf")), fmt(None)
    ('0.0000', 'inf', '-')
    """
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return "inf" if x > 0 else "-inf" if x < 0 else "nan"
    return unsigned_zero(f"{x:.{digits}f}")


def fmt_vec(v: Iterable[SupportsFloat | None], digits: int = 4) -> str:
    """A vector as '(x, y, z)' with fixed decimals."""
    return "(" + ", ".join(fmt(x, digits) for x in v) + ")"


def fmt_g(x: SupportsFloat | None, digits: int = 4) -> str:
    """A number of any magnitude (determinants, residuals); '-' for None, as fmt.

    >>> fmt_g(-0.0), fmt_g(-1.5e-20)
    ('0', '-1.5e-20')
    """
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return fmt(x)
    return unsigned_zero(f"{x:.{digits}g}")


def fmt_input(values: Iterable[SupportsFloat]) -> str:
    """Numbers a user gave, as they would type them: (60, 60, 300)."""
    return "(" + ", ".join(unsigned_zero(f"{float(v):.10g}") for v in values) + ")"


def table(headers: Sequence[object], rows: Iterable[Iterable[object]], align: str | None = None) -> str:
    """A plain aligned text table; `align` is a string of 'l'/'r' per column (default: 'l' then 'r').

    >>> print(table(["a", "b"], [[1, 22]]))
    a   b
    -  --
    1  22
    """
    shown = [[str(c) for c in row] for row in rows]
    n = len(headers)
    align = align or "l" + "r" * (n - 1)
    widths = [max(len(str(headers[j])), *(len(r[j]) for r in shown)) if shown else len(str(headers[j]))
              for j in range(n)]

    def line(cells: list[str]) -> str:
        out = [c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(cells, widths, align)]
        return "  ".join(out).rstrip()

    return "\n".join([line([str(h) for h in headers]), line(["-" * w for w in widths])]
                     + [line(r) for r in shown])


def wrap_deg(a: ArrayLike) -> FloatArray:
    """Angles in degrees mapped to (-180, 180] (for differences of angles)."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + 180.0, 360.0) - 180.0
    return np.where(w == -180.0, 180.0, w)


def finite_or_none(x: SupportsFloat) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def para(text: str, n: int = 3, width: int = 100) -> str:
    """A paragraph wrapped to `width`, indented by n spaces."""
    return textwrap.fill(text, width, initial_indent=" " * n, subsequent_indent=" " * n)


def indent(text: str, n: int) -> str:
    return "\n".join(" " * n + line if line else line for line in text.splitlines())
