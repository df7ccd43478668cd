"""Design evaluations on dask.distributed (issue 24, items 5 and 6): the same results, to the last
bit, as evaluate() called in this process, on the default LocalCluster and on a cluster started from
the command line (`dask scheduler`, two `dask worker`) whose workers compile into one empty shared
cache and one of which is killed mid-run. Everything listens on 127.0.0.1."""
import os
import signal
import socket
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import psutil
import pytest

from rrrt_runtime import DesignProblem, circle, evaluate, preset
from rrrt_runtime.cli.common import Parser
from rrrt_runtime.cli.distribution import add_distribution_options, evaluator_from_args
from rrrt_runtime.compute import batch
from rrrt_runtime.core.errors import InputError
from rrrt_runtime.core.progress import Bar, Progress, reporting
from rrrt_runtime.design import distributed
from rrrt_runtime.design.distributed import (
    DaskEvaluator,
    SerialEvaluator,
    batches,
    evaluate_batch,
    evaluator_for,
)
from rrrt_runtime.model.catalogue import example_catalogue

LOOPBACK = "tcp://127.0.0.1:"
#: Designs per task: a few tens of milliseconds each, so that a task is still running when a worker dies.
BATCH = 20


@pytest.fixture(scope="module")
def problem():
    """Energy and reach on the thesis circle over L1 and L3: some designs of the box are infeasible."""
    return DesignProblem(preset("thesis-dynamics"), (circle(),), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5))


@pytest.fixture(scope="module")
def designs(problem):
    rng = np.random.default_rng(24)
    lower, upper = np.asarray(problem.lower), np.asarray(problem.upper)
    return lower + rng.random((12 * BATCH, 2)) * (upper - lower)


@pytest.fixture(scope="module")
def reference(problem, designs):
    """evaluate() at each design, in this process."""
    evaluations = [evaluate(problem, x) for x in designs]
    assert 0 < sum(e.feasible for e in evaluations) < len(evaluations), "feasible and infeasible designs both"
    return evaluations


def assert_identical(results, reference):
    """Every evaluation the same as the reference's, in order, to the last bit."""
    got = [e for b in results for e in b]
    assert len(got) == len(reference)
    for e, r in zip(got, reference):
        assert e.x.tobytes() == r.x.tobytes() and e.feasible == r.feasible
        assert repr(e.energy) == repr(r.energy) and repr(e.worst_margin) == repr(r.worst_margin)
        assert repr(e.per_trajectory) == repr(r.per_trajectory)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cli_cluster(tmp_path_factory):
    """A scheduler and two workers (no nanny: a killed worker stays dead) started by the `dask`
    command, each worker compiling into the same empty cache: (evaluator, {address: worker
    process}, the cache)."""
    folder = tmp_path_factory.mktemp("cluster")
    cache = folder / "cache"
    dask = str(Path(sys.executable).with_name("dask"))
    env = {**os.environ, "RRRT_CACHE_DIR": str(cache), "RRRT_THREADS": "1"}
    processes = []

    def start(name, *argv):
        with open(folder / f"{name}.log", "w") as log:
            processes.append(subprocess.Popen([dask, *argv], cwd=folder, env=env, stdin=subprocess.DEVNULL,
                                              stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        return processes[-1]

    port = free_port()
    address = f"{LOOPBACK}{port}"
    workers = {}
    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
              "--dashboard-address", "127.0.0.1:0")
        for name in ("a", "b"):
            worker_port = free_port()
            workers[f"{LOOPBACK}{worker_port}"] = start(
                name, "worker", address, "--host", "127.0.0.1", "--worker-port", str(worker_port), "--nthreads", "1",
                "--no-nanny", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                "--local-directory", str(folder / name), "--name", name)
        evaluator = DaskEvaluator.connect(address, timeout=60)
        evaluator.client.wait_for_workers(2, timeout=60)
        yield evaluator, workers, cache
        evaluator.close()
    finally:
        for p in reversed(processes):  # the workers first, while their scheduler is there to leave
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def listening_hosts():
    """The addresses that this process and its children listen on (TCP)."""
    processes = [psutil.Process(), *psutil.Process().children(recursive=True)]
    return {c.laddr.ip for p in processes for c in p.net_connections("tcp") if c.status == psutil.CONN_LISTEN}


class KillOnFirstResult(Progress):
    """A Progress whose bars kill `process` when the first task completes, noting what the
    scheduler had given each worker then."""

    def __init__(self, client, process):
        self.client, self.process, self.processing = client, process, None

    def start(self, label, total=None, unit="it"):
        progress = self

        class KillingBar(Bar):
            def update(self, n=1, postfix=None):
                if progress.processing is None:
                    progress.processing = progress.client.processing()
                    os.killpg(progress.process.pid, signal.SIGKILL)
                    progress.process.wait()

        return KillingBar()


@pytest.mark.parametrize("objectives, catalogue", [(["energy", "size"], None),
                                                    (["electrical", "cost"], example_catalogue())])
def test_a_pareto_front_on_the_cluster_is_the_serial_one_to_the_last_digit(cli_cluster, objectives, catalogue):
    """rrrt.pareto with its generations evaluated by the CLI-started workers gives the front, the
    GA's front and the hypervolume history of the in-process run, bit for bit (with a catalogue: the
    designs of each (motor, gearbox) pair batched apart, and the same parts)."""
    from rrrt_runtime import pareto

    evaluator, _, _ = cli_cluster
    problem = DesignProblem(preset("thesis-dynamics"), circle(samples=21), ("L1", "L3"), (0.2, 0.5), (0.8, 1.5))
    runs = [pareto(problem, objectives, population=12, generations=3, seed=5, evaluator=e, catalogue=catalogue)
            for e in (None, evaluator)]
    serial, spread = runs
    assert serial.hypervolume == spread.hypervolume and serial.evaluations == spread.evaluations
    assert [np.asarray(a).tobytes() for a in serial.ga_front] == [np.asarray(b).tobytes() for b in spread.ga_front]
    assert len(serial.front) == len(spread.front) > 0
    for a, b in zip(serial.front, spread.front):
        assert a.x.tobytes() == b.x.tobytes() and a.objectives.tobytes() == b.objectives.tobytes()
        assert (a.motor, a.gearbox) == (b.motor, b.gearbox)


def test_workers_compiling_into_one_cache_and_one_killed_mid_run_change_no_result(cli_cluster, problem, designs,
                                                                                  reference, monkeypatch):
    evaluator, workers, cache = cli_cluster
    info = evaluator.client.scheduler_info()
    assert info["address"].startswith(LOOPBACK) and sorted(info["workers"]) == sorted(workers)
    assert listening_hosts() == {"127.0.0.1"}
    evaluate_all = partial(evaluate_batch, problem)
    # Both workers build the evaluators into the one empty cache at once: each entry ends whole and signed.
    assert_identical(evaluator.map(evaluate_all, batches(designs, BATCH)), reference)
    monkeypatch.setenv("RRRT_CACHE_DIR", str(cache))
    monkeypatch.setattr(batch, "_process", batch._Process())
    entries = batch.cache_info()
    assert entries["entries"] and all(e["valid"] for e in entries["entries"])
    assert entries["failed"] == [] and entries["builds"] == []
    victim, process = next(iter(workers.items()))
    killer = KillOnFirstResult(evaluator.client, process)
    with reporting(killer):
        results = evaluator.map(evaluate_all, batches(designs, BATCH))
    assert killer.processing.get(victim), "the killed worker had tasks when it died"
    assert victim not in evaluator.client.scheduler_info()["workers"]
    assert_identical(results, reference)


def test_the_default_is_a_local_cluster_of_one_worker_per_core_on_loopback(problem, designs, reference, monkeypatch):
    monkeypatch.setattr(distributed, "cores", lambda: 2)
    evaluator = evaluator_for()
    try:
        assert isinstance(evaluator, DaskEvaluator)
        info = evaluator.client.scheduler_info()
        assert info["address"].startswith(LOOPBACK) and len(info["workers"]) == 2
        for address, worker in info["workers"].items():
            assert address.startswith(LOOPBACK) and worker["nanny"].startswith(LOOPBACK) and worker["nthreads"] == 1
        assert set(evaluator.client.run(os.getenv, "RRRT_THREADS").values()) == {"1"}
        assert listening_hosts() == {"127.0.0.1"}  # the scheduler's and every worker's and nanny's sockets
        results = evaluator.map(partial(evaluate_batch, problem), batches(designs, BATCH))
    finally:
        evaluator.close()
    assert_identical(results, reference)


def test_one_worker_runs_in_this_process(problem, designs, reference):
    evaluator = evaluator_for(1)
    assert isinstance(evaluator, SerialEvaluator)
    assert_identical(evaluator.map(partial(evaluate_batch, problem), batches(designs, 7)), reference)


def test_a_task_error_is_raised_as_it_was(cli_cluster, problem):
    evaluator, _, _ = cli_cluster
    with pytest.raises(InputError, match="designs"):
        evaluator.map(partial(evaluate_batch, problem), [np.ones((2, 3))])


def test_an_unreachable_scheduler_is_an_input_error():
    address = f"{LOOPBACK}{free_port()}"  # nothing listens there
    with pytest.raises(InputError, match=f"no Dask scheduler answers at {address} within 0.5 s"):
        DaskEvaluator.connect(address, timeout=0.5)


def test_a_scheduler_without_workers_is_an_input_error():
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster:
        with pytest.raises(InputError, match="has no worker after 0.5 s; start `dask worker"):
            DaskEvaluator.connect(cluster.scheduler_address, timeout=0.5)


@pytest.mark.parametrize("workers, scheduler, fragment", [
    (0, None, "number of workers must be an integer >= 1, got 0"),
    (-2, None, "number of workers must be an integer >= 1"),
    (1.5, None, "number of workers must be an integer >= 1, got 1.5"),
    (True, None, "number of workers must be an integer >= 1, got True"),
    (None, "127.0.0.1:8786", "must be tcp://HOST:PORT"),
    (None, "tcp://127.0.0.1", "must be tcp://HOST:PORT"),
    (None, "tcp://127.0.0.1:0", "port from 1 to 65535"),
    (None, "tcp://127.0.0.1:65536", "port from 1 to 65535"),
    (None, "tls://127.0.0.1:8786", "must be tcp://HOST:PORT"),
    (None, "tcp://-host:8786", "must be tcp://HOST:PORT"),
    (None, 8786, "must be tcp://HOST:PORT"),
    (2, "tcp://127.0.0.1:8786", "not both"),
])
def test_bad_distribution_values_are_input_errors(workers, scheduler, fragment):
    with pytest.raises(InputError, match=fragment):
        evaluator_for(workers, scheduler)


def test_a_dask_evaluator_needs_a_client():
    with pytest.raises(InputError, match="client must be a Client"):
        DaskEvaluator("tcp://127.0.0.1:8786")


@pytest.mark.parametrize("argv, fragment", [
    (["--workers", "0"], "argument --workers: the number of workers must be an integer >= 1, got 0"),
    (["--workers", "two"], "argument --workers: expected a whole number of worker processes (at least 1), got 'two'"),
    (["--scheduler", "localhost"], "argument --scheduler: scheduler address must be tcp://HOST:PORT"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"], "not allowed with argument --workers"),
])
def test_the_options_refuse_bad_values_with_a_message(argv, fragment, capsys):
    parser = Parser(prog="rrrt test")
    add_distribution_options(parser)
    with pytest.raises(SystemExit) as exit:
        parser.parse_args(argv)
    assert exit.value.code == 2
    assert fragment in capsys.readouterr().err


def test_the_options_give_the_evaluator():
    parser = Parser(prog="rrrt test")
    add_distribution_options(parser)
    args = parser.parse_args(["--workers", "1"])
    assert (args.workers, args.scheduler) == (1, None)
    assert isinstance(evaluator_from_args(args), SerialEvaluator)
    assert parser.parse_args(["--scheduler", "tcp://node-1.example:8786"]).scheduler == "tcp://node-1.example:8786"
    defaults = parser.parse_args([])
    assert (defaults.workers, defaults.scheduler) == (None, None)  # evaluator_for's default: a LocalCluster
