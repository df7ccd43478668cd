"""Benchmarks, run by `make bench` (`python -m bench`): each module in bench.__main__.MODULES has a
`run()` that prints its figures as aligned text lines, and `verdict` for each figure that has a
target: `python -m bench` ends with one line counting the targets passed and failed."""
import contextlib
import os
import statistics
import time

#: Every target met (True) or missed (False) in this run, in order.
VERDICTS: list[bool] = []


def verdict(ok):
    """PASS or FAIL for a figure against its target, counted for the run's summary line."""
    VERDICTS.append(bool(ok))
    return "PASS" if ok else "FAIL"


def line(label, value, unit="", note="", width=52):
    """One aligned figure: label, value, unit and a note."""
    print(f"  {label:<{width}} {value:>12} {unit:<8} {note}".rstrip())


def median_time(fn, repeats=5):
    """Median wall time of fn() over `repeats` calls, and the last result."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def interleaved_times(fns, repeats=5):
    """{label: median wall time} of the callables in `fns` ({label: fn}) called in turn, `repeats` rounds
    after one untimed round: each sees the machine as the others do, and none pays a first call's costs."""
    times = {label: [] for label in fns}
    for round in range(repeats + 1):
        for label, fn in fns.items():
            start = time.perf_counter()
            fn()
            if round:
                times[label].append(time.perf_counter() - start)
    return {label: statistics.median(t) for label, t in times.items()}


@contextlib.contextmanager
def one_thread():
    """RRRT_THREADS=1 inside (figures per core, as each worker runs), the caller's setting after."""
    threads = os.environ.get("RRRT_THREADS")
    os.environ["RRRT_THREADS"] = "1"
    try:
        yield
    finally:
        if threads is None:
            del os.environ["RRRT_THREADS"]
        else:
            os.environ["RRRT_THREADS"] = threads
