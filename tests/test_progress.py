"""Progress (core.progress, cli.progress): what the library reports, bars on a terminal, a handful of
lines elsewhere, nothing with --quiet."""
import importlib
import io
import os
import pty
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
from conftest import read_terminal

from rrrt_runtime import preset
from rrrt_runtime.analysis import accuracy
from rrrt_runtime.analysis.forward import simulate
from rrrt_runtime.analysis.workspace import workspace
from rrrt_runtime.cli.progress import TerminalProgress
from rrrt_runtime.model.trajectory import circle

design = importlib.import_module("rrrt_runtime.design.optimize")  # the package exports a function of that name

#: The two-parameter design of issue 21 (about 400 scanned designs and two IPOPT starts), on a 41-sample
#: circle: the phases, the designs scanned and the starts are the default 201 samples' at half the cost.
OPTIMIZE = ("optimize", "--parameter", "L1", "--parameter", "L3", "--lower", "0.2", "--lower", "0.5",
            "--upper", "0.8", "--upper", "1.5", "--samples", "41")
SIMULATE = ("simulate", "--samples", "201")


def run_cli(argv, terminal=False):
    """`python -m rrrt_runtime argv` with stderr on a pseudo-terminal or a pipe: (status, stdout, stderr)."""
    command = [sys.executable, "-m", "rrrt_runtime", *argv]
    if not terminal:
        done = subprocess.run(command, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=300)
        return done.returncode, done.stdout, done.stderr
    master, slave = pty.openpty()
    with tempfile.TemporaryFile("w+") as out:
        child = subprocess.Popen(command, stdout=out, stderr=slave, stdin=subprocess.DEVNULL)
        os.close(slave)
        err = "".join(read_terminal(master))
        os.close(master)
        status = child.wait(timeout=300)
        out.seek(0)
        return status, out.read(), err


# --- the command line -----------------------------------------------------------------------------

def test_optimize_off_a_terminal_prints_a_line_per_phase_not_per_step():
    status, out, err = run_cli(OPTIMIZE)
    assert status == 0, err
    lines = err.splitlines()
    assert 1 <= len(lines) <= 4, err  # was one line per scanned design and per start: about 400
    assert all(line.startswith("rrrt: ") for line in lines)
    scan = next(line for line in lines if "scan of the box" in line)
    assert re.search(r": (\d+)/\1 in [\d.]+ s \(best [\d.]+\)$", scan), scan  # every design scanned
    assert any("IPOPT starts" in line for line in lines), err
    assert "Energy-optimal L1, L3" in out


@pytest.mark.parametrize("argv, bars", [
    (OPTIMIZE, ("rrrt: scan of the box:", "rrrt: IPOPT starts:", "rrrt: IPOPT from start 1:")),
    (SIMULATE, ("rrrt: simulate:",)),
])
def test_a_terminal_gets_progress_bars(argv, bars):
    status, _, err = run_cli(argv, terminal=True)
    assert status == 0, err
    assert "%|" in err  # tqdm's bar
    for bar in bars:
        assert bar in err, err
    if argv is OPTIMIZE:  # IPOPT's iterations: their rate, and the objective as the bar's status
        assert re.search(r"IPOPT from start 1: \d+it \[[^]]*(it/s|s/it), f = [\d.]+\]", err), err
    else:  # the simulated time, in s, of the circle's 2 s
        assert re.search(r"\d\.\d\d/2\.00 \[[^]]*s/s", err), err


@pytest.mark.parametrize("argv", [("--quiet", *OPTIMIZE), (*OPTIMIZE, "--quiet"), (*SIMULATE, "--quiet")])
def test_quiet_prints_nothing_on_stderr_even_on_a_terminal(argv):
    status, out, err = run_cli(argv, terminal=True)
    assert status == 0 and out
    assert err == ""


def test_quiet_keeps_errors():
    status, out, err = run_cli(("--quiet", "simulate", "--rtol", "2"))
    assert status == 2 and out == ""
    assert err.startswith("rrrt: error: integrator tolerances")


# --- TerminalProgress off a terminal --------------------------------------------------------------

def test_off_a_terminal_each_outermost_phase_is_one_line_at_its_end():
    stream = io.StringIO()
    progress = TerminalProgress(stream)
    with progress.start("outer", 3, "design") as outer:
        for i in range(3):
            with progress.start("inner", None, "it") as inner:
                inner.update(5, "f = 1")
            outer.update(1, f"best {i}")
        assert stream.getvalue() == ""  # nothing while it runs
    with progress.start("simulate", 2.0, "s") as time:
        time.update(0.5)
        time.update(1.5)
    progress.note("compiling")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3, lines
    assert re.fullmatch(r"rrrt: outer: 3/3 in \d+\.\d s \(best 2\)", lines[0]), lines[0]
    assert re.fullmatch(r"rrrt: simulate: 2/2 s in \d+\.\d s", lines[1]), lines[1]
    assert lines[2] == "rrrt: compiling"


def test_a_phase_that_fails_prints_no_line_and_quiet_prints_nothing():
    stream = io.StringIO()
    with pytest.raises(ValueError):
        with TerminalProgress(stream).start("failing", 3) as bar:
            bar.update(1)
            raise ValueError("the error says what happened")
    quiet = TerminalProgress(stream, quiet=True)
    with quiet.start("phase", 2) as bar:
        bar.update(2)
    quiet.note("compiling")
    assert stream.getvalue() == ""


# --- what the library reports ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def thesis():
    return design.DesignProblem(preset("thesis-dynamics"), (circle(),))


@pytest.mark.parametrize("compiled", [False, True])
def test_optimize_reports_the_scan_the_starts_and_every_ipopt_iteration(thesis, recorded, compiled, monkeypatch):
    monkeypatch.setattr(design, "_SOLVERS", {})  # whatever ran before in this process, the set-up is reported
    result = design.optimize(thesis, compiled=compiled)
    assert all(bar.closed for bar in recorded.bars)
    # the solver's set-up (first for this problem and path), compiles into the cache within it
    assert recorded.bars[0].label.startswith("setting up IPOPT") and recorded.bars[0].unit is None
    stepped = [bar for bar in recorded.bars if bar.unit is not None]
    assert [bar.label for bar in stepped[:2]] == ["scan of the box", "IPOPT starts"]
    scan, starts, *runs = stepped
    assert sum(n for n, _ in scan.updates) == scan.total == len(design._candidates(thesis)) + 1
    assert [bar.label for bar in runs] == [f"IPOPT from start {i + 1}" for i in range(len(result.starts))]
    for bar, outcome in zip(runs, result.starts):
        assert sum(n for n, _ in bar.updates) == outcome.iterations > 0
        assert re.fullmatch(r"f = \S+", bar.updates[-1][1])
    assert sum(n for n, _ in starts.updates) == len(result.starts)
    assert starts.updates[-1][1] == f"best {result.energy:.6g}"


def test_simulate_reports_the_simulated_time(recorded):
    sim = simulate(preset("thesis-dynamics"), circle(samples=11), duration=0.2)
    (bar,) = recorded.bars
    assert (bar.label, bar.unit, bar.total) == ("simulate", "s", pytest.approx(0.2))
    assert len(bar.updates) == 10 and sum(n for n, _ in bar.updates) == pytest.approx(sim.t[-1] - sim.t[0])
    assert bar.updates[-1][1] == f"{sim.integrator['steps']} integrator steps"


def test_workspace_reports_every_stage(recorded):
    workspace(preset("thesis-kinematics"), resolution=16, levels=1)
    (bar,) = recorded.bars
    assert bar.closed and sum(n for n, _ in bar.updates) == bar.total == len(bar.updates)
    assert bar.updates[-1][1] == "usable cylinder"


def test_monte_carlo_reports_the_robots_converged(recorded):
    robot = preset("thesis-kinematics")
    sens = accuracy.sensitivity(robot, [0.0, 0.0, 0.3])
    tol = accuracy.Tolerances(tuple(np.full(len(accuracy.PARAMETERS), 1e-5)))
    accuracy.monte_carlo(robot, sens, tol, samples=50)
    (bar,) = recorded.bars
    assert bar.total == 50 and sum(n for n, _ in bar.updates) == 50
    assert [p for _, p in bar.updates] == [f"Newton step {i + 1}" for i in range(len(bar.updates))]


def test_a_long_phase_without_steps_is_a_line_as_it_ends_off_a_terminal(monkeypatch):
    stream = io.StringIO()
    progress = TerminalProgress(stream)
    with progress.start("optimize", 2, "start") as outer:
        with progress.start("quick set-up", unit=None):
            pass
        assert stream.getvalue() == ""  # not worth a line
        monkeypatch.setattr("rrrt_runtime.cli.progress.LONG", 0.0)
        with progress.start("compiling rrrt_x into /cache (once)", unit=None):
            pass
        assert re.fullmatch(r"rrrt: compiling rrrt_x into /cache \(once\): 0\.0 s\n", stream.getvalue())  # nested
        outer.update(2)
    assert len(stream.getvalue().splitlines()) == 2


def test_on_a_terminal_open_bars_are_drawn_again_while_nothing_reports(monkeypatch):
    monkeypatch.setattr("rrrt_runtime.cli.progress.TICK", 0.05)
    master, slave = pty.openpty()
    with os.fdopen(slave, "w") as terminal:
        progress = TerminalProgress(terminal)
        assert progress.tty
        with progress.start("compiling rrrt_x (once)", unit=None):
            time.sleep(0.5)  # a compile, an IPOPT iteration of minutes: no update meanwhile
        os.set_blocking(master, False)
        drawn = os.read(master, 1 << 16).decode()
    os.close(master)
    # the first drawing and at least a few more by the ticker, each the label and the time so far
    assert drawn.count("\rrrrt: compiling rrrt_x (once) [00:00]") >= 3, drawn
    assert "it/s" not in drawn and "%|" not in drawn  # a phase without steps shows its time alone


def test_the_librarys_log_records_are_written_as_the_clis_lines(monkeypatch):
    """Through to_stderr, which writes above the bars on a terminal (logging's last resort would not)."""
    import logging

    from rrrt_runtime import cli

    lines = []
    monkeypatch.setattr(cli, "to_stderr", lines.append)
    with cli._logged_as_ours():
        logging.getLogger("rrrt.batch").warning("rrrt: warning: %s", "no compiler")
    logging.getLogger("rrrt.batch").warning("rrrt: warning: after the command")  # not ours any more
    assert lines == ["rrrt: warning: no compiler"]


def test_the_demo_reports_its_sections_and_what_each_is_doing(recorded):
    from rrrt_runtime.present.report import build_report

    build_report(only=["kinematics"])
    (bar,) = recorded.bars
    assert (bar.label, bar.total, bar.unit) == ("demo", 1, "section") and bar.closed
    assert sum(n for n, _ in bar.updates) == 1
    statuses = [p for _, p in bar.updates]
    assert statuses[0] == "kinematics" and "kinematics: inverse kinematics table" in statuses
    assert statuses[-1] == "kinematics done"


def test_the_gif_writer_reports_its_frames(recorded, tmp_path):
    from rrrt_runtime.present.animate import animate

    robot = preset("thesis-dynamics")
    motion = circle(samples=7)
    path = animate(robot, motion.t, motion.p, tmp_path / "a.gif")
    (bar,) = recorded.bars
    assert bar.label == "animation a.gif" and bar.total == 7 and bar.unit == "frame"
    assert sum(n for n, _ in bar.updates) == 7 and path.stat().st_size > 0


def test_reporting_takes_a_progress_or_none():
    from rrrt_runtime import SILENT, InputError, reporting
    from rrrt_runtime.core.progress import current

    with reporting(None):
        assert current() is SILENT
    with pytest.raises(InputError, match="progress must be a Progress"):
        with reporting(print):  # the old callback style
            pass
