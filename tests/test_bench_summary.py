"""`make bench` ends with one summary line and exits 1 when a target is missed."""
import sys
import types
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1]))
import bench  # noqa: E402
from bench import __main__ as bench_main  # noqa: E402


@pytest.mark.parametrize("outcomes, status", [((True, True), 0), ((True, False, True), 1)])
def test_the_run_counts_targets_and_fails_on_a_miss(monkeypatch, capsys, outcomes, status):
    def run():
        for ok in outcomes:
            bench.line("figure", "1", "s", f"{bench.verdict(ok)} (target)")

    bench_main.VERDICTS.clear()
    monkeypatch.setattr(bench_main, "MODULES", ("fake",))
    monkeypatch.setitem(sys.modules, "bench.fake", types.SimpleNamespace(run=run))
    assert bench_main.main(["bench"]) == status
    lines = capsys.readouterr().out.strip().splitlines()
    failed = outcomes.count(False)
    assert lines[-1] == f"bench: {len(outcomes)} targets, {len(outcomes) - failed} passed, {failed} failed"
    assert sum("FAIL" in line for line in lines[:-1]) == failed


def test_a_crash_fails_the_run(monkeypatch, capsys):
    def run():
        raise RuntimeError("broken")

    bench_main.VERDICTS.clear()
    monkeypatch.setattr(bench_main, "MODULES", ("fake",))
    monkeypatch.setitem(sys.modules, "bench.fake", types.SimpleNamespace(run=run))
    assert bench_main.main(["bench"]) == 1
    assert capsys.readouterr().out.strip().splitlines()[-1].endswith("0 failed, 1 crashed")
