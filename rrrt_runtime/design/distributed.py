"""Evaluators: a function mapped over items (batches of designs), in this process or on dask.distributed.

An Evaluator's `map(function, items)` returns `[function(item) for item in items]`, in order;
`close()` releases what it holds. SerialEvaluator runs in this process; DaskEvaluator sends one
task per item to a Dask cluster: a LocalCluster of worker processes on 127.0.0.1
(`DaskEvaluator.local`), a running cluster by address (`DaskEvaluator.connect`), or a Client of the
caller's. `evaluator_for(workers, scheduler)` picks one as the `--workers` and `--scheduler`
options do.

Tasks are deterministic and free of side effects (`evaluate_batch` over a pickled problem), so a
task lost with a killed worker is run again elsewhere (the scheduler's `allowed-failures`, default
3, bounds how often) with the same result. Nothing is reduced across tasks, and floats travel by
pickle, bit for bit: a cluster's results equal the serial ones to the last digit where every worker
runs the same compiled evaluators (the same compiler and vector instructions: compute/batch.py's
cache key). Each worker compiles into its RRRT_CACHE_DIR, shared or its own: builds are published
by atomic rename, so workers building the same evaluator at once are safe.
"""
import logging
import os
import re
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ..core.errors import InputError, count, describe, finite_array, finite_number, instance
from ..core.progress import current
from .optimize import DesignProblem, Evaluation, evaluate

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

Item = TypeVar("Item")
Out = TypeVar("Out")


@runtime_checkable
class Evaluator(Protocol):
    """Maps a function over items, order kept."""

    def map(self, function: Callable[[Item], Out], items: Sequence[Item]) -> list[Out]:
        """`[function(item) for item in items]`."""
        ...

    @property
    def workers(self) -> int:
        """The processes that compute now (how many items a map may run at once)."""
        ...

    def close(self) -> None:
        """Release the evaluator's resources."""
        ...


class SerialEvaluator:
    """Every item in this process, in turn."""

    def map(self, function: Callable[[Item], Out], items: Sequence[Item]) -> list[Out]:
        """`[function(item) for item in items]`."""
        return [function(item) for item in items]

    @property
    def workers(self) -> int:
        """One: this process."""
        return 1

    def close(self) -> None:
        """Nothing to release."""


#: Seconds to wait for a scheduler given by address, and for its first worker.
CONNECT_TIMEOUT = 10.0
#: Where a LocalCluster listens: this machine only.
LOOPBACK = "127.0.0.1"
#: A scheduler address as `--scheduler` takes it: tcp://HOST:PORT (an IPv6 host in brackets).
ADDRESS = re.compile(r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?):([0-9]{1,5})")
#: What each local worker process sees: one thread per batch (the process is the unit of parallelism).
WORKER_ENV = {"RRRT_THREADS": "1"}
#: The local workers' Dask settings: no statistical profiler (a thread sampling the task's stack every
#: 10 ms for a dashboard nobody opens here: 8 % of a 2-worker generation, measured by bench distributed).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


def scheduler_address(value: object) -> str:
    """`value` as a scheduler address tcp://HOST:PORT (port 1 to 65535), else InputError."""
    match = ADDRESS.fullmatch(value) if isinstance(value, str) else None
    if match is None or not 1 <= int(match[2]) <= 65535:
        raise InputError(f"scheduler address must be tcp://HOST:PORT with a port from 1 to 65535 (e.g. "
                         f"tcp://127.0.0.1:8786, what `dask scheduler` prints), got {describe(value)}")
    return match[0]


def worker_count(value: object) -> int:
    """`value` as a number of worker processes (at least 1), else InputError."""
    return count("the number of workers", value, 1)


def cores() -> int:
    """The cores this process may run on: the default number of local workers."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class DaskEvaluator:
    """Items as tasks of a dask.distributed `client` (one task per item, order kept); `cluster`: a
    cluster this evaluator started and closes with it."""

    def __init__(self, client: "Client", cluster: "LocalCluster | None" = None) -> None:
        from distributed import Client

        self.client = instance("client", client, Client)
        self.cluster = cluster

    @classmethod
    def local(cls, workers: int) -> "DaskEvaluator":
        """A LocalCluster of `workers` processes of one thread each, bound to 127.0.0.1, no dashboard.

        Parameters
        ----------
        workers : int
            Worker processes, at least 1.

        Returns
        -------
        DaskEvaluator
            An evaluator that closes the cluster with it.

        Examples
        --------
        >>> evaluator = DaskEvaluator.local(2)  # doctest: +SKIP
        >>> evaluator.map(abs, [-1, 2])  # doctest: +SKIP
        [1, 2]
        """
        workers = worker_count(workers)
        import dask
        from distributed import Client, LocalCluster

        with (current().start(f"starting a local Dask cluster of {workers} worker processes", unit=None),
              dask.config.set(WORKER_CONFIG)):  # the nannies hand it to their workers
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host=LOOPBACK,
                                   dashboard_address=f"{LOOPBACK}:0", env=WORKER_ENV, silence_logs=logging.ERROR)
            try:
                client = Client(cluster, set_as_default=False)
            except BaseException:
                cluster.close()
                raise
        return cls(client, cluster)

    @classmethod
    def connect(cls, address: str, timeout: float = CONNECT_TIMEOUT) -> "DaskEvaluator":
        """The running cluster whose scheduler listens at `address` (tcp://HOST:PORT).

        Parameters
        ----------
        address : str
            The scheduler's address, as `dask scheduler` prints it.
        timeout : float
            Seconds to wait for the scheduler, and then for at least one worker.

        Returns
        -------
        DaskEvaluator
            An evaluator on that cluster (closing it leaves the cluster running).

        Raises
        ------
        InputError
            If the address is malformed, or no scheduler answers there, or it has no worker, within
            the timeout: before any work.

        Examples
        --------
        >>> evaluator = DaskEvaluator.connect("tcp://127.0.0.1:8786")  # doctest: +SKIP
        """
        address = scheduler_address(address)
        timeout = finite_number("timeout", timeout)
        if not timeout > 0:
            raise InputError(f"timeout must be > 0 s, got {timeout:g}")
        from distributed import Client

        with current().start(f"connecting to the Dask scheduler at {address}", unit=None):
            try:
                client = Client(address, timeout=timeout, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"no Dask scheduler answers at {address} within {timeout:g} s ({exc}); expected "
                                 f"a running `dask scheduler` there (and `dask worker {address}` on the "
                                 "machines that compute)") from None
            try:
                client.wait_for_workers(1, timeout=timeout)
            except (OSError, TimeoutError):
                client.close()
                raise InputError(f"the Dask scheduler at {address} has no worker after {timeout:g} s; start "
                                 f"`dask worker {address}` on the machines that compute") from None
        return cls(client)

    @property
    def workers(self) -> int:
        """The cluster's workers now."""
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def map(self, function: Callable[[Item], Out], items: Sequence[Item]) -> list[Out]:
        """`[function(item) for item in items]`, one task per item, each completed task a step of a
        core.progress.current() bar. An exception of a task is raised here, as it was raised there.

        Parameters
        ----------
        function : callable
            A deterministic function of one item, picklable (a module-level function, or a
            functools.partial of one), importable on the workers.
        items : sequence
            The items, picklable.

        Returns
        -------
        list
            The results, in the order of `items`.
        """
        from distributed import as_completed

        items = list(items)
        if not items:
            return []
        # pure=False: keys are not hashed from the arguments (a whole problem each), and tasks are
        # run again, not looked up, if a worker with their results is lost.
        futures = self.client.map(function, items, pure=False)
        try:
            with current().start(f"{len(items)} tasks on {self.workers} Dask workers", len(items), "task") as bar:
                for _ in as_completed(futures, loop=self.client.loop):
                    bar.update(1)
            return self.client.gather(futures)
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Close the client, and the cluster if this evaluator started it."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def evaluator_for(workers: int | None = None, scheduler: str | None = None) -> "SerialEvaluator | DaskEvaluator":
    """The evaluator the `--workers` and `--scheduler` options ask for.

    Parameters
    ----------
    workers : int or None
        Local worker processes: 1 runs in this process (SerialEvaluator); None, one per core
        (in this process on a machine of one core).
    scheduler : str or None
        A running cluster's scheduler address, tcp://HOST:PORT (DaskEvaluator.connect); not with
        `workers`.

    Returns
    -------
    SerialEvaluator or DaskEvaluator
        The evaluator; close it when done.

    Raises
    ------
    InputError
        A bad number of workers or address, both given, or an unreachable scheduler: before any work.

    Examples
    --------
    >>> evaluator_for(1).map(abs, [-1.5, 2.0])
    [1.5, 2.0]
    """
    if workers is not None:
        workers = worker_count(workers)
    if scheduler is not None:
        scheduler = scheduler_address(scheduler)
        if workers is not None:
            raise InputError(f"give a number of local workers ({workers}) or a scheduler ({scheduler}), not both: "
                             "a running cluster has its own workers")
        return DaskEvaluator.connect(scheduler)
    workers = cores() if workers is None else workers
    return SerialEvaluator() if workers == 1 else DaskEvaluator.local(workers)


def evaluate_batch(problem: DesignProblem, designs: ArrayLike) -> list[Evaluation]:
    """evaluate() at each design (a row of `designs`), in order: one task of a distributed generation.

    Parameters
    ----------
    problem : DesignProblem
        A problem of one objective.
    designs : array_like, shape (N, len(problem.parameters))
        The designs.

    Returns
    -------
    list of Evaluation
        One per design, in order.

    Raises
    ------
    InputError
        If `problem` is not a DesignProblem, or `designs` is not a finite (N, parameters) array; as
        evaluate() for a design outside the bounds.

    Examples
    --------
    >>> import rrrt_runtime as rrrt
    >>> problem = rrrt.DesignProblem(rrrt.preset("thesis-dynamics"), rrrt.circle(samples=21))
    >>> [e.feasible for e in evaluate_batch(problem, [[0.8], [0.9]])]
    [True, True]
    """
    instance("problem", problem, DesignProblem)
    rows = finite_array(f"designs ({', '.join(problem.parameters)})", designs, (None, len(problem.parameters)))
    return [evaluate(problem, x) for x in rows]


def batches(designs: ArrayLike, size: int) -> list[np.ndarray]:
    """The rows of `designs` in consecutive batches of `size` (the last may be smaller), in order.

    >>> [b.tolist() for b in batches([[1.0], [2.0], [3.0]], 2)]
    [[[1.0], [2.0]], [[3.0]]]
    """
    size = count("batch size", size, 1)
    rows = np.asarray(designs, dtype=float)
    return [rows[i:i + size] for i in range(0, len(rows), size)]
