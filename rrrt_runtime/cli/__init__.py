"""The `rrrt` command line: one module per command in this package, shared options in `common`.

The CLI imports the library; no module of the library imports the CLI.

Adding a command: write a module `rrrt_runtime/cli/<name>.py` with

    def add_parser(subparsers: Subparsers) -> None:
        p = subparsers.add_parser("name", help="...", description="...")
        add_common_options(p, robot=True)   # --preset | --robot, --json, --quiet
        p.add_argument(...)                                       # angle_deg, finite_float, ...
        p.set_defaults(handler=run)

    def run(args: argparse.Namespace) -> Result:   # Result(data, text); raise RRRTError for user errors
        robot = robot_from_args(args)
        ...
        return Result({"robot": robot_json(args, robot), ...}, text)

and add its name to COMMANDS (annotated throughout: mypy checks every function). `add_parser`
must be cheap: import heavy modules inside `run`.
"""
import atexit
import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from types import FrameType
from typing import NoReturn, TextIO

import numpy as np

from .._version import __version__
from ..core.errors import RRRTError, RRRTWarning, Topic
from ..core.progress import reporting
from .common import PROG, Parser, Result, add_quiet_option, to_stderr, warn, write_json
from .progress import TerminalProgress

#: The commands, in the order of `rrrt --help`.
COMMANDS = ("ik", "fk", "workspace", "dynamics", "simulate", "optimize", "pareto", "size", "plan", "accuracy", "calibrate",
            "identify", "excite", "stiffness", "modes", "loads", "export", "demo", "cache")
#: What the command line adds to a library error of each topic (RRRTError.topic): one for every Topic.
HINTS: dict[Topic | None, str] = {
    Topic.EXISTS: "use --force to replace it",
    Topic.FK_GUESS: "give --guess X Y Z near the pose you expect, or --all for every assembly mode",
    Topic.NO_INERTIAL: "use --preset thesis-dynamics, or a --robot file with a [masses] section",
    Topic.SINGULAR: "choose a pose away from the singularity (see rrrt ik / the Jacobian's condition number)",
    Topic.NO_STIFFNESS: "use --preset thesis-dynamics (the default robot), or a --robot file with a [stiffness] "
                        "section (actuated = k, N·m/rad)",
    Topic.NO_SECTIONS: "use --preset thesis-dynamics (the default robot), or a --robot file with [sections] and a "
                       "[material] with yield",
    Topic.NO_DRIVE: "use --preset thesis-dynamics-servo, or a --robot file with a [drive] section",
    Topic.CONTROLLER_GEOMETRY: "give --controller-robot a copy of the plant's file with only [masses], gravity or "
                               "[friction] changed",
    Topic.TORQUE_RANGE: "extend the --torques file, or shorten the simulation with --duration",
    Topic.GAINS: "give --kp and --kd > 0",
    Topic.NO_GAINS: "drop --kp and --kd, or choose --controller computed-torque or pd",
}


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:
    """Warnings as `rrrt: warning: ...` lines, without the source location."""
    warn(str(message))


class _StderrLog(logging.Handler):
    """The library's log records (the evaluator cache's warnings) as to_stderr lines: above the
    progress bars on a terminal, where logging's own last resort would write into a bar's line."""

    def emit(self, record: logging.LogRecord) -> None:
        to_stderr(self.format(record))


@contextlib.contextmanager
def _logged_as_ours() -> Iterator[None]:
    """The `rrrt` loggers' records through _StderrLog while a command runs."""
    logger, handler = logging.getLogger("rrrt"), _StderrLog()
    logger.addHandler(handler)
    try:
        yield
    finally:
        logger.removeHandler(handler)


def build_parser(argv: Sequence[str] = ()) -> Parser:
    """The parser. When `argv` names a command, only that command's module is imported and its
    full arguments defined (which may import its library); otherwise (--help, --version, no or an
    unknown command) every command gets its one-line help. Start-up stays cheap either way."""
    # the program's own options (--quiet, --version, --help) take no value: the first other word is the command
    first = next((word for word in argv if not word.startswith("-")), None)
    chosen = first if first in COMMANDS else None
    parser = Parser(prog=PROG, description="Kinematics, dynamics and energy-optimal design of the 3-RRRT "
                                            "translational parallel robot.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    add_quiet_option(parser, default=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=Parser)
    for name in (chosen,) if chosen else COMMANDS:
        module = importlib.import_module(f"{__name__}.{name}")
        if name == chosen:
            module.add_parser(sub)
        else:
            sub.add_parser(name, help=module.HELP)
    parser.commands = sub.choices  # name -> its parser, whose usage a misused command prints
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0, 2 for a user error, 130 when interrupted)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    try:
        args, extras = parser.parse_known_args(argv)
        if extras:  # the command's usage and help, not the program's
            parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extras)}")
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else 2
    try:
        with _terminate_as_interrupt():
            # Overflow and invalid operations are caught by explicit checks on every output, with a
            # message; NumPy's own warnings would only add noise. The library's warnings read as ours.
            with np.errstate(all="ignore"), warnings.catch_warnings(), _logged_as_ours(), \
                    reporting(TerminalProgress(quiet=args.quiet)):
                warnings.simplefilter("always", RRRTWarning)
                warnings.showwarning = _show_warning
                result = args.handler(args)
            return _print(result, args.json)
    except RRRTError as exc:
        hint = HINTS.get(exc.topic)
        to_stderr(f"{PROG}: error: {exc}" + (f" ({hint})" if hint else ""))
        return 2
    except OverflowError:  # a value beyond double precision that no check caught earlier
        to_stderr(f"{PROG}: error: a number is too large to compute with in double precision; use smaller "
                  "inputs (lengths, times and rates well below 1e100)")
        return 2
    except KeyboardInterrupt:
        to_stderr(f"{PROG}: interrupted")
        return 130


def console() -> NoReturn:
    """The `rrrt` program (and `python -m rrrt_runtime`): main(), then the exit functions (the private
    cache's removal, logging's flush) and the flush of stdout and stderr, then the end of the process
    without the interpreter's teardown, which frees every module's objects one by one (CasADi's and
    NumPy's too) for nothing: about 25 ms, a sixth of `rrrt ik`."""
    import ctypes

    status = main()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # a reader that has gone, a closed stream: nothing more to say
            pass
    try:
        ctypes.CDLL(None).fflush(None)  # what C code (CasADi, IPOPT) left in the C library's buffers
    except (OSError, AttributeError):
        pass
    os._exit(status)


def _print(result: Result, as_json: bool) -> int:
    """Write the result on stdout (JSON streamed: common.write_json); the exit status."""
    try:
        if as_json:
            write_json(result.data, sys.stdout)
            sys.stdout.write("\n")
        else:
            sys.stdout.write(result.text + "\n")
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `rrrt demo | head`: the reader has gone; not an error of ours
        sys.stdout = None  # nor is the flush at exit
        return 0
    except OSError as exc:  # e.g. a full disk
        to_stderr(f"{PROG}: error: cannot write the output: {exc.strerror or exc}")
        sys.stdout = None
        return 2
    return 0


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Ctrl-C, SIGTERM (kill, timeout) and SIGHUP raise KeyboardInterrupt, again every second until
    it is handled (CasADi's argument conversion swallows exceptions raised while it runs), so that
    partial output files are removed. Signals ignored on entry (nohup, background jobs) stay
    ignored; only the main thread can set handlers, elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    timers = []

    def interrupt(signum: int, frame: FrameType | None) -> NoReturn:
        timers.append(threading.Timer(1.0, os.kill, (os.getpid(), signum)))
        timers[-1].daemon = True
        timers[-1].start()
        raise KeyboardInterrupt

    signals = [s for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP) if signal.getsignal(s) is not signal.SIG_IGN]
    previous = [signal.signal(s, interrupt) for s in signals]
    try:
        yield
    finally:
        for timer in timers:
            timer.cancel()
        for s, handler in zip(signals, previous):
            signal.signal(s, handler)
