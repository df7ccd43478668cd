"""Progress of long work, as the library reports it: a small protocol that the caller implements.

The library never prints. A long phase asks `progress.start(label, total, unit)` for a Bar,
advances it (`bar.update(n, postfix)`: n steps, or seconds of simulated time, and a short status)
and closes it (a Bar is a context manager); a phase without steps (a compile into the cache) has
`unit=None`; a one-off event is a `progress.note(message)`. Phases nest: a Bar started while
another is open belongs to it. SILENT reports nothing; the CLI supplies one that draws bars on a
terminal.

A function taking `progress=None` reports to `current()`, which is SILENT unless a caller set
another with `reporting(progress)`: deep steps (a compile of the evaluator cache) need no
parameter threaded through every layer above them. current() belongs to the thread (a context
variable): work on another thread (a build ahead of time) reports nothing unless it sets its own.

>>> with SILENT.start("scan", total=3, unit="design") as bar:
...     bar.update(1, "f = 1.5")
"""
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

from .errors import InputError, describe


class Bar:
    """One phase's progress; this one reports nothing."""

    def update(self, n: float = 1, postfix: str | None = None) -> None:
        """Advance by `n` (steps, or a float quantity such as seconds); `postfix`: a short status."""

    def close(self) -> None:
        """The phase is over."""

    def __enter__(self) -> "Bar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Progress:
    """Where long work reports; this one reports nothing (SILENT)."""

    def start(self, label: str, total: float | None = None, unit: str | None = "it") -> Bar:
        """A Bar for a phase `label` of `total` units (None: not known in advance); `unit` None: a
        phase without steps (a compile), whose time alone can be shown."""
        return Bar()

    def note(self, message: str) -> None:
        """A one-off event worth a line, e.g. which part of a command runs now."""


SILENT = Progress()
_current: ContextVar[Progress] = ContextVar("rrrt_progress", default=SILENT)


def current() -> Progress:
    """The Progress set by the innermost `reporting` of this thread, or SILENT."""
    return _current.get()


def resolve(progress: Progress | None) -> Progress:
    """`progress`, or current() for None: what a function's `progress=None` means; InputError for
    anything without a Progress's start and note."""
    return current() if progress is None else _checked(progress)


def _checked(progress: Any) -> Progress:
    if not all(callable(getattr(progress, name, None)) for name in ("start", "note")):
        raise InputError(f"progress must be a Progress (with start and note methods) or None, got "
                         f"{describe(progress)}")
    return progress


@contextmanager
def reporting(progress: Progress | None) -> Iterator[Progress]:
    """Make `progress` current() for the block.

    Parameters
    ----------
    progress : Progress or None
        Where long work in the block reports; None: SILENT.

    Returns
    -------
    contextlib.AbstractContextManager of Progress
        A context manager whose block sees `progress` as current(); it yields `progress`.

    Raises
    ------
    InputError
        If `progress` is neither None nor a Progress (with start and note methods).
    """
    progress = SILENT if progress is None else _checked(progress)
    token = _current.set(progress)
    try:
        yield progress
    finally:
        _current.reset(token)
