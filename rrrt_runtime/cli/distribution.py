"""The options that send a command's evaluations to Dask: `--workers N | --scheduler tcp://HOST:PORT`.

A command adds them with `add_distribution_options(parser)` and, before any work, turns them into
an evaluator with `evaluator_from_args(args)` (design.distributed.evaluator_for), closed when done.
The values are checked as they are parsed, by the library's own checks.
"""
import argparse
from collections.abc import Callable
from typing import TYPE_CHECKING

from ..core.errors import InputError

if TYPE_CHECKING:  # the library is imported only when the options are used
    from ..design.distributed import DaskEvaluator, SerialEvaluator


def _checked(check: Callable[[str], object]) -> Callable[[str], object]:
    """An argparse type: `check(text)`, its InputError as argparse's usage error."""
    def parse(text: str) -> object:
        try:
            return check(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse


def _workers(text: str) -> int:
    from ..design.distributed import worker_count

    if not text.strip().isdigit():
        raise InputError(f"expected a whole number of worker processes (at least 1), got {text!r}")
    return worker_count(int(text))


def _scheduler(text: str) -> str:
    from ..design.distributed import scheduler_address

    return scheduler_address(text)


def add_distribution_options(parser: argparse.ArgumentParser) -> None:
    """--workers N | --scheduler tcp://HOST:PORT (mutually exclusive), in a group of their own."""
    group = parser.add_argument_group("distribution (Dask)")
    choice = group.add_mutually_exclusive_group()
    choice.add_argument("--workers", type=_checked(_workers), metavar="N",
                        help="local worker processes, each of one thread, on 127.0.0.1 (a Dask LocalCluster); "
                             "1: in this process (default: one per core)")
    choice.add_argument("--scheduler", type=_checked(_scheduler), metavar="tcp://HOST:PORT",
                        help="the scheduler of a running Dask cluster (`dask scheduler`, and `dask worker "
                             "tcp://HOST:PORT` on each machine that computes); see docs/cluster.md")


def evaluator_from_args(args: argparse.Namespace) -> "SerialEvaluator | DaskEvaluator":
    """The evaluator the options ask for (design.distributed.evaluator_for); close it when done."""
    from ..design.distributed import evaluator_for

    return evaluator_for(args.workers, args.scheduler)
