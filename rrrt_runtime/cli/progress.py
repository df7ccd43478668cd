"""The command line's Progress (core.progress): bars on stderr when it is a terminal, a line per
outermost phase (and per long phase without steps) otherwise, nothing with --quiet."""
import os
import sys
import threading
import time
from typing import TYPE_CHECKING, TextIO

from ..core.progress import Bar, Progress
from .common import PROG, to_stderr

if TYPE_CHECKING:  # drawn only on a terminal: imported there
    from tqdm import tqdm


#: Seconds between two drawings of the open bars when nothing reports.
TICK = 1.0
#: Seconds from which a phase without steps is worth a line off a terminal.
LONG = 1.0


class TerminalProgress(Progress):
    """tqdm bars on `stream` (stderr) if it is a terminal, a nested phase's bar under its parent's
    and gone when it ends; elsewhere (a log, a pipe) a line as each outermost phase ends (_LineBar).
    Notes are a line either way. `quiet`: nothing at all."""

    open: list["tqdm"]
    _ticker: threading.Thread | None

    def __init__(self, stream: TextIO | None = None, quiet: bool = False) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        try:
            self.tty = self.stream is not None and self.stream.isatty()
        except (AttributeError, ValueError):  # no isatty, or a closed stream
            self.tty = False
        #: bars open now: a bar started while others are, nests under them
        self.depth = 0
        #: the tqdm bars open now, the thread that draws them again (_tick) and the lock that keeps it
        #: from drawing a bar as it closes
        self.open, self._ticker, self.lock = [], None, threading.Lock()
        #: tqdm follows the terminal's size; one that says it has none (a new pseudo-terminal) gets 80 x
        # 24, where tqdm would draw nothing
        self.size = {"dynamic_ncols": True} if self.tty and _columns(self.stream) else {"ncols": 80, "nrows": 24}

    def start(self, label: str, total: float | None = None, unit: str | None = "it") -> Bar:
        if self.quiet or self.stream is None:
            return Bar()
        if not self.tty:
            return _LineBar(self, label, total, unit)
        if self._ticker is None:
            self._ticker = threading.Thread(target=self._tick, daemon=True)
            self._ticker.start()
        return _TerminalBar(self, label, total, unit)

    def _tick(self) -> None:
        """Draw the open bars again every TICK s: a step that takes minutes (IPOPT's first iteration on a
        large NLP) still shows its time going on. CasADi and IPOPT let go of the GIL while they compute."""
        while True:
            time.sleep(TICK)
            with self.lock:
                for bar in self.open:
                    bar.refresh()

    def note(self, message: str) -> None:
        if not self.quiet:
            to_stderr(f"{PROG}: {message}", self.stream)


def _columns(stream: TextIO) -> int:
    """The width of the terminal `stream` is on (0 if it does not say)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (OSError, ValueError, AttributeError):
        return 0


class _TerminalBar(Bar):
    def __init__(self, owner: TerminalProgress, label: str, total: float | None, unit: str | None) -> None:
        from tqdm import tqdm

        self.owner = owner
        # A phase without steps shows its time alone, and only while it lasts; a float total (seconds)
        # reads as 0.52/1.00 s (unit_scale), not with every digit of a float.
        shape = {"bar_format": "{desc} [{elapsed}]"} if unit is None else {"unit": unit}
        self.bar = tqdm(total=total, desc=f"{PROG}: {label}", file=owner.stream,
                        leave=owner.depth == 0 and unit is not None, unit_scale=isinstance(total, float),
                        mininterval=0.1, **shape, **owner.size)
        owner.depth += 1
        with owner.lock:
            owner.open.append(self.bar)

    def update(self, n: float = 1, postfix: str | None = None) -> None:
        if self.bar is None:
            return
        if postfix is not None:  # a status alone (n = 0) is drawn at once; tqdm's update(0) would not
            self.bar.set_postfix_str(postfix, refresh=n == 0)
        self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            with self.owner.lock:
                self.owner.open.remove(self.bar)
                self.bar.close()
            self.bar = None
            self.owner.depth -= 1


class _LineBar(Bar):
    """A phase without a terminal: one line when an outermost one ends, none for nested phases, none
    when it ends in an error (the error says what happened). A phase without steps (a compile, the
    set-up of a large NLP) is a line when it ends if it took LONG s or more, nested or not."""

    n: float
    postfix: str | None

    def __init__(self, owner: TerminalProgress, label: str, total: float | None, unit: str | None) -> None:
        self.owner, self.label, self.total, self.unit = owner, label, total, unit
        self.outermost = owner.depth == 0
        self.n, self.postfix, self.begin, self.open = 0, None, time.perf_counter(), True
        owner.depth += 1

    def update(self, n: float = 1, postfix: str | None = None) -> None:
        self.n += n
        if postfix is not None:
            self.postfix = postfix

    def __exit__(self, kind: object = None, *rest: object) -> None:
        self.close(line=kind is None)

    def close(self, line: bool = True) -> None:
        if not self.open:
            return
        self.open = False
        self.owner.depth -= 1
        seconds = time.perf_counter() - self.begin
        if line and self.unit is None and seconds >= LONG:
            to_stderr(f"{PROG}: {self.label}: {seconds:.1f} s", self.owner.stream)
        elif line and self.unit is not None and self.outermost:
            count = f"{self.n:.6g}" + ("" if self.total is None else f"/{self.total:.6g}")
            if isinstance(self.total, float):  # a quantity (seconds simulated), not a count of the label's things
                count += f" {self.unit}"
            to_stderr(f"{PROG}: {self.label}: {count} in {seconds:.1f} s"
                      + (f" ({self.postfix})" if self.postfix else ""), self.owner.stream)
