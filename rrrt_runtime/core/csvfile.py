"""CSV files of samples: the one header convention of every CSV rrrt writes and reads.

Every column is named `name [unit]`, the unit in ASCII (`s`, `m`, `m/s`, `m/s^2`, `rad`, `rad/s`,
`rad/s^2`, `N`, `N*m`, `W`, `1` for a pure number), e.g. `t [s],x [m],...,tau_leg1 [N*m]`. One row
per sample, times strictly increasing. '#' lines before the header are comments.

A reader looks up the columns it needs by name, in any order and among any others (so the CSV of
`rrrt dynamics` is also a trajectory file), and checks each one's unit: a column without a label
is taken to be in the expected unit, one labelled with another unit is refused.
"""
import math
import os
import re

from collections.abc import Mapping, Sequence
from typing import Literal, overload

import numpy as np

from .errors import InputError
from .files import check_input
from .types import FloatArray, StrPath

_LABELLED = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]$")


def label(name: str, unit: str) -> str:
    """The header field of a column: 'x [m]'."""
    return f"{name} [{unit}]"


def header(columns: Sequence[tuple[str, str]]) -> str:
    """The header line (without newline) of (name, unit) columns."""
    return ",".join(label(name, unit) for name, unit in columns)


def split_label(field: str) -> tuple[str, str | None]:
    """(name, unit) of a header field; unit None when the field has no '[unit]'."""
    match = _LABELLED.match(field.strip())
    return (match["name"], match["unit"].strip()) if match else (field.strip(), None)


@overload
def read_columns(path: StrPath, what: str, columns: Sequence[tuple[str, str]], aliases: Mapping[str, str] | None = None,
                 numbered: Literal[False] = False, timed: bool = True, least: int = 2) -> FloatArray: ...
@overload
def read_columns(path: StrPath, what: str, columns: Sequence[tuple[str, str]], aliases: Mapping[str, str] | None,
                 numbered: Literal[True], timed: bool = True, least: int = 2) -> tuple[FloatArray, int]: ...
def read_columns(path: StrPath, what: str, columns: Sequence[tuple[str, str]], aliases: Mapping[str, str] | None = None,
                 numbered: bool = False, timed: bool = True, least: int = 2) -> FloatArray | tuple[FloatArray, int]:
    """The `columns` ((name, unit) pairs) of the CSV file `path`, as an (N, len(columns)) array.

    what: the kind of file, for messages ("trajectory file"); aliases: {other name: name} also
    accepted for a column; numbered: also return the file's line of the first sample (1-based; the
    samples are on consecutive lines), for later checks to name lines; timed: the first column is 't'
    (strictly increasing; a file of samples that are not in time, such as measurements, has
    timed=False); least: the fewest samples. Every error raises InputError naming the file, the line
    and the column.
    """
    expected = header(columns)
    where, lines, n = _header(path, what, expected, least)
    found = [split_label(field) for field in lines[n].split(",")]
    names = [(aliases or {}).get(name, name) for name, _ in found]
    shown = lines[n].strip() if len(lines[n].strip()) <= 200 else lines[n].strip()[:200] + "..."
    index = []
    for name, unit in columns:
        if name not in names:
            raise InputError(f"{where}: line {n + 1}, column '{name}' is missing; expected a {what} with the "
                             f"columns '{expected}' (in any order, among others), found '{shown}'")
        i = names.index(name)
        if found[i][1] not in (None, unit):
            raise InputError(f"{where}: line {n + 1}, column '{name}': the unit is [{found[i][1]}]; expected "
                             f"[{unit}] (convert the column to {unit}, or label it '{label(name, unit)}')")
        index.append(i)
    last = found[-1][0]
    rows: list[list[float]] = []
    for number, line in enumerate(lines[n + 1:], start=n + 2):
        if not line.strip():
            raise InputError(f"{where}: line {number} is blank; expected a sample from column '{found[0][0]}' to "
                             f"column '{last}' (only blank lines at the end of the file are ignored)")
        fields = [field.strip() for field in line.split(",")]
        if len(fields) < len(found):
            raise InputError(f"{where}: line {number}, column '{found[len(fields)][0]}': missing; found "
                             f"{len(fields)} fields, expected {len(found)} as in the header")
        if len(fields) > len(found):
            raise InputError(f"{where}: line {number}: extra field '{fields[len(found)]}' after column '{last}'; "
                             f"found {len(fields)} fields, expected {len(found)} as in the header")
        row = [_number(where, number, name, fields[i]) for (name, _), i in zip(columns, index)]
        if timed and rows and row[0] <= rows[-1][0]:
            raise InputError(f"{where}: line {number}, column 't': t = {row[0]!r} s does not follow the previous "
                             f"t = {rows[-1][0]!r} s; expected strictly increasing times")
        rows.append(row)
    if len(rows) < least:
        raise InputError(f"{where}: line {n + 1}: {len(rows)} sample(s) after the header; a {what} needs at least "
                         f"{least}")
    return (np.array(rows), n + 2) if numbered else np.array(rows)


def _header(path: StrPath, what: str, expected: str, least: int) -> tuple[str, list[str], int]:
    """(the file's name for messages, its lines, the index of its header line); InputError if the
    file cannot be read or has no header."""
    where = os.fspath(check_input(path, what, f"a CSV with the columns '{expected}'"))
    try:
        with open(path, encoding="utf-8-sig") as f:
            lines = [line.rstrip("\r\n") for line in f]
    except FileNotFoundError:
        raise InputError(f"{where}: no such file; expected a {what}: a CSV with the columns '{expected}'") from None
    except UnicodeDecodeError as e:
        raise InputError(f"{where}: not a UTF-8 text file ({e.reason}); expected a {what} (CSV)") from None
    except OSError as e:
        raise InputError(f"{where}: cannot read the file ({e.strerror}); expected a {what} (CSV)") from None
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(f"{where}: the file is empty; expected the header '{expected}' and at least {least} "
                         f"sample{'s' if least > 1 else ''}")
    n = 0  # index of the header line
    while n < len(lines) and (not lines[n].strip() or lines[n].lstrip().startswith("#")):
        n += 1
    if n == len(lines):
        raise InputError(f"{where}: the file has only comments and no header; expected the header '{expected}'")
    return where, lines, n


def column_names(path: StrPath, what: str, columns: Sequence[tuple[str, str]]) -> set[str]:
    """The names of the columns of CSV file `path` (its header's, without units), so that a reader
    can ask read_columns for optional columns that are there; InputError as read_columns (columns:
    the ones it needs, for messages)."""
    _, lines, n = _header(path, what, header(columns), 1)
    return {split_label(field)[0] for field in lines[n].split(",")}


def _number(where: str, line: int, column: str, field: str) -> float:
    try:
        value = float(field)
    except ValueError:
        raise InputError(f"{where}: line {line}, column '{column}': '{field}' is not a number; "
                         "expected a finite decimal number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: line {line}, column '{column}': '{field}' is not finite; "
                         "expected a finite decimal number")
    return value
