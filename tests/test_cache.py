"""The compiled-evaluator cache and its environment: every bad cache entry, compiler or variable ends
in a correct result (compiled, rebuilt or interpreted) and at most one warning, never a traceback.

Each test has its own cache directory and a fresh per-process state (`batch._Process`), so that
"a later run" is a new `_Process` with the same directory. Fake compilers are shell scripts.
"""
import io
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from rrrt_runtime.compute import batch
from rrrt_runtime.compute.batch import Batch, cache_info, clear_cache, default_threads
from rrrt_runtime.core.errors import InputError

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
GCC = shutil.which("gcc") or "gcc"
VERSION = 'if [ "$1" = --version ]; then echo "fake-cc 1.0"; exit 0; fi\n'
RNG = np.random.default_rng(7)
X, AS = RNG.normal(size=(5, 2)), RNG.normal(size=(5, 2, 3))


def small(sign=1.0):
    """A quick-to-compile Function with a matrix input; `sign` -1 gives another Function of the same shape."""
    x, A = ca.SX.sym("x", 2), ca.SX.sym("A", 2, 3)
    return ca.Function("rrrt_test_small" if sign > 0 else "rrrt_test_other", [x, A],
                       [sign * (A.T @ x), ca.sin(sign * x)], ["x", "A"], ["y", "s"])


@pytest.fixture(scope="module")
def compiled():
    """The outputs of the compiled `small()` (session cache), checked against CasADi sample by sample."""
    b = Batch(small())
    assert b._lib is not None, "the reference must come from a compiled library"
    outs = b(X, AS)
    for i in range(len(X)):
        for o, d in zip(outs, small()(X[i], AS[i])):
            np.testing.assert_allclose(o[i], np.asarray(d).reshape(o[i].shape), rtol=1e-15)
    return outs


def assert_same(b, compiled):
    for o, c in zip(b(X, AS), compiled):
        np.testing.assert_allclose(o, c, rtol=1e-15, atol=0)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """This test's cache directory (created on first use) in a new run with the default compiler."""
    path = tmp_path / "cache"
    monkeypatch.setenv("RRRT_CACHE_DIR", str(path))
    monkeypatch.delenv("CC", raising=False)
    new_run(monkeypatch)
    return path


def new_run(monkeypatch):
    """Forget what this process worked out, as a later run would."""
    monkeypatch.setattr(batch, "_process", batch._Process())


def warnings_of(caplog):
    return [r.getMessage() for r in caplog.records if r.name == "rrrt.batch"]


def fake_cc(tmp_path, monkeypatch, body):
    """A shell script as CC that logs its arguments to tmp_path/calls.log, then runs `body`."""
    path = tmp_path / "fake-cc"
    path.write_text(f'#!/bin/sh\necho "$@" >> "{tmp_path}/calls.log"\n{body}')
    path.chmod(0o755)
    monkeypatch.setenv("CC", str(path))
    return path


def calls(tmp_path):
    log = tmp_path / "calls.log"
    return log.read_text().splitlines() if log.exists() else []


def compiles(tmp_path):
    """How many times the fake compiler was asked to compile."""
    return sum(line != "--version" for line in calls(tmp_path))


def probes(tmp_path):
    """How many times the fake compiler was asked for its version."""
    return calls(tmp_path).count("--version")


def entry(cache, function):
    """The library of `function` in `cache` (there must be exactly one)."""
    (lib,) = [p for p in cache.glob(f"{function.name()}-*.so") if batch.ENTRY.fullmatch(p.name)]
    return lib


@needs_gcc
def test_warm_cache_loads_without_compiling(cache, tmp_path, monkeypatch, compiled):
    fake_cc(tmp_path, monkeypatch, f'exec {GCC} "$@"\n')
    assert_same(Batch(small()), compiled)
    Batch(small())
    assert compiles(tmp_path) == 1 and probes(tmp_path) == 1
    new_run(monkeypatch)
    b = Batch(small())
    assert b._lib is not None and compiles(tmp_path) == 1 and probes(tmp_path) == 2
    assert_same(b, compiled)


@needs_gcc
def test_blank_cc_means_gcc(cache, monkeypatch):
    monkeypatch.setenv("CC", "  ")
    assert batch._compiler()[0] == ("gcc",)


def truncate(lib):
    data = lib.read_bytes()
    lib.unlink()  # a new file: the loaded library's pages must stay intact
    lib.write_bytes(data[:len(data) // 2])


def garbage(lib):
    size = lib.stat().st_size
    lib.unlink()
    lib.write_bytes(os.urandom(size))  # same size: caught by the SHA-256, as the mtime changed


def appended(lib):
    """Still loadable and signed, same mtime: only the size in the .sum tells."""
    data, mtime = lib.read_bytes(), lib.stat().st_mtime_ns
    lib.unlink()
    lib.write_bytes(data + bytes(64))
    os.utime(lib, ns=(mtime, mtime))


def patched(lib):
    """Still loadable and signed, same size: only the SHA-256 in the .sum tells."""
    data = lib.read_bytes()
    assert b"GCC: (" in data
    lib.unlink()
    lib.write_bytes(data.replace(b"GCC: (", b"XCC: (", 1))


def foreign(lib):
    """Another Function's valid library and .sum under this name, with their mtime: only the signature tells."""
    other = Batch(small(-1.0))
    assert other._lib is not None
    for suffix in (".so", ".sum"):
        source = entry(lib.parent, small(-1.0)).with_suffix(suffix)
        lib.with_suffix(suffix).unlink()
        shutil.copy2(source, lib.with_suffix(suffix))


@needs_gcc
@pytest.mark.parametrize("damage", [truncate, garbage, appended, patched, foreign])
def test_bad_entry_is_rebuilt_once(cache, tmp_path, monkeypatch, caplog, compiled, damage):
    fake_cc(tmp_path, monkeypatch, f'exec {GCC} "$@"\n')
    Batch(small())
    damage(entry(cache, small()))
    built = compiles(tmp_path)
    new_run(monkeypatch)
    b = Batch(small())
    assert b._lib is not None and compiles(tmp_path) == built + 1
    assert_same(b, compiled)
    assert [e["valid"] for e in cache_info()["entries"] if e["name"].startswith("rrrt_test_small")] == [True]
    assert warnings_of(caplog) == []


@needs_gcc
def test_bad_entry_and_a_compiler_broken_since_fall_back_with_one_warning(cache, tmp_path, monkeypatch, caplog,
                                                                         compiled):
    broken = tmp_path / "broken"
    fake_cc(tmp_path, monkeypatch, f'[ "$1" != --version ] && [ -e "{broken}" ] && '
                                   f'{{ echo "cc1: internal compiler error" >&2; exit 1; }}\nexec {GCC} "$@"\n')
    Batch(small())
    garbage(entry(cache, small()))
    broken.touch()
    new_run(monkeypatch)
    b = Batch(small())
    assert b._lib is None
    assert_same(b, compiled)
    (message,) = warnings_of(caplog)
    assert "compiling rrrt_test_small with" in message and "internal compiler error" in message
    (marker,) = cache.glob("*.failed")
    assert str(marker) in message and marker.read_text().count("internal compiler error") == 3  # summary, 2 outputs
    assert not list(cache.glob("*.so"))
    built = compiles(tmp_path)
    new_run(monkeypatch)
    assert Batch(small())._lib is None and compiles(tmp_path) == built
    assert "failed to compile on an earlier run" in warnings_of(caplog)[-1]


def test_compiler_exiting_0_without_a_library_is_remembered(cache, tmp_path, monkeypatch, caplog, compiled):
    fake_cc(tmp_path, monkeypatch, VERSION + "exit 0\n")
    b = Batch(small())
    assert b._lib is None and compiles(tmp_path) == 2  # with and without -fopenmp
    assert_same(b, compiled)
    Batch(small(-1.0))  # fails too, without a second warning
    (message,) = warnings_of(caplog)
    assert "wrote no library" in message and "interpreter" in message
    new_run(monkeypatch)
    assert Batch(small())._lib is None and compiles(tmp_path) == 4  # the marker is enough
    assert len(warnings_of(caplog)) == 2


@needs_gcc
def test_compiler_without_openmp_builds_a_single_threaded_library(cache, tmp_path, monkeypatch, caplog, compiled):
    fake_cc(tmp_path, monkeypatch, 'case " $* " in *" -fopenmp "*) echo "error: unsupported option -fopenmp" >&2; '
                                   f'exit 1;; esac\nexec {GCC} "$@"\n')
    b = Batch(small())
    assert b._lib is not None and compiles(tmp_path) == 2
    assert_same(b, compiled)
    (message,) = warnings_of(caplog)
    assert "-fopenmp" in message and "single-threaded" in message
    new_run(monkeypatch)
    assert Batch(small())._lib is not None and compiles(tmp_path) == 2


def test_hanging_compiler_is_stopped_and_remembered(cache, tmp_path, monkeypatch, caplog, compiled):
    monkeypatch.setattr(batch, "COMPILE_TIMEOUT", 0.3)
    pid_file = tmp_path / "pid"
    fake_cc(tmp_path, monkeypatch, VERSION + f'sleep 60 & echo $! > "{pid_file}"\nwait\n')
    start = time.monotonic()
    b = Batch(small())
    assert time.monotonic() - start < 10
    assert b._lib is None and compiles(tmp_path) == 1  # not tried again without -fopenmp
    assert_same(b, compiled)
    (message,) = warnings_of(caplog)
    assert "did not finish within 0.3 s" in message
    stat = Path(f"/proc/{pid_file.read_text().strip()}/stat")
    assert not stat.exists() or stat.read_text().split()[2] == "Z", "the compiler's children must be killed"
    new_run(monkeypatch)
    assert Batch(small())._lib is None and compiles(tmp_path) == 1


def test_compiler_hanging_on_version_is_not_used(cache, tmp_path, monkeypatch, caplog, compiled):
    monkeypatch.setattr(batch, "VERSION_TIMEOUT", 0.3)
    fake_cc(tmp_path, monkeypatch, "sleep 60\n")
    start = time.monotonic()
    b = Batch(small())
    Batch(small(-1.0))
    assert time.monotonic() - start < 10
    assert b._lib is None
    assert_same(b, compiled)
    (message,) = warnings_of(caplog)
    assert "--version` did not finish within 0.3 s" in message and "CC=" in message


@pytest.mark.parametrize("cc, expected", [
    ("ls", "it exited with status"),  # answers --version, cannot compile
    ("/nonexistent/cc", "cannot be run"),
    ("gcc '-O2", "cannot be split"),
])
def test_cc_that_is_not_a_compiler_falls_back_with_one_warning(cache, monkeypatch, caplog, compiled, cc, expected):
    monkeypatch.setenv("CC", cc)
    b = Batch(small())
    Batch(small(-1.0))
    assert b._lib is None
    assert_same(b, compiled)
    (message,) = warnings_of(caplog)
    assert expected in message and "interpreter" in message


def read_only_dir(tmp_path):
    if os.geteuid() == 0:
        return "/proc"  # root writes through any permission bits
    path = tmp_path / "read-only"
    path.mkdir(mode=0o555)
    return str(path)


@needs_gcc
@pytest.mark.parametrize("kind", ["read-only", "not creatable", "file", "under a file", "empty", "relative"])
def test_unusable_cache_location_falls_back_to_a_private_cache(cache, tmp_path, monkeypatch, caplog, compiled, kind):
    (tmp_path / "file").write_text("not a cache")
    value = {"read-only": read_only_dir(tmp_path), "not creatable": "/proc/rrrt-cache",
             "file": str(tmp_path / "file"), "under a file": str(tmp_path / "file" / "cache"), "empty": "",
             "relative": "rel-cache"}[kind]
    monkeypatch.setenv("RRRT_CACHE_DIR", value)
    monkeypatch.chdir(tmp_path)
    b = Batch(small())
    assert b._lib is not None
    assert_same(b, compiled)
    Batch(small(-1.0))
    (message,) = warnings_of(caplog)
    info = cache_info()
    assert info["fallback"] and info["location"] in message and "RRRT_CACHE_DIR" in message
    assert "expected an absolute path to a writable directory" in message
    private = Path(info["location"])
    assert private.parent == Path(tempfile.gettempdir()) and len(info["entries"]) == 2
    assert (tmp_path / "file").read_text() == "not a cache" and not (tmp_path / "rel-cache").exists()
    monkeypatch.setenv("RRRT_CACHE_DIR", str(tmp_path / "file"))
    assert batch.cache_dir() == private, "one private cache per process"


def test_unusable_default_location_names_it(tmp_path, monkeypatch, caplog):
    new_run(monkeypatch)
    monkeypatch.delenv("RRRT_CACHE_DIR")
    (tmp_path / "home").write_text("")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    location = batch.cache_dir()
    (message,) = warnings_of(caplog)
    assert "default cache directory" in message and f"is under the file {tmp_path / 'home'}" in message
    assert location.parent == Path(tempfile.gettempdir())


@needs_gcc
def test_stale_build_folders_are_removed(cache, compiled):
    cache.mkdir()
    old, fresh, other = cache / "rrrt-build-killed", cache / "rrrt-build-running", cache / "someone-elses"
    for path in (old, fresh, other):
        path.mkdir()
        (path / "x.c").write_text("")
    hour_ago = time.time() - 3600
    for path in (old, other):
        os.utime(path, (hour_ago, hour_ago))
    assert_same(Batch(small()), compiled)
    assert not old.exists() and fresh.exists() and other.exists()


@needs_gcc
def test_concurrent_builders_share_one_entry(cache, compiled):
    script = textwrap.dedent(f"""
        import sys
        import numpy as np
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_cache import small, X, AS
        from rrrt_runtime.compute.batch import Batch
        f = small()
        sys.stdout.buffer.write(b"ready\\n")
        sys.stdout.flush()
        sys.stdin.readline()  # all three past their imports, then building at once
        b = Batch(f)
        assert b._lib is not None
        np.save(sys.stdout.buffer, np.concatenate([o.ravel() for o in b(X, AS)]))
    """)
    procs = [subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, env={**os.environ, "RRRT_CACHE_DIR": str(cache)})
             for _ in range(3)]
    for p in procs:
        assert p.stdout.readline() == b"ready\n", p.stderr.read().decode()
    for p in procs:
        p.stdin.write(b"go\n")
        p.stdin.flush()
    results = [p.communicate(timeout=120) for p in procs]
    expected = np.concatenate([o.ravel() for o in compiled])
    for p, (out, err) in zip(procs, results):
        assert p.returncode == 0 and err == b"", err.decode()
        np.testing.assert_allclose(np.load(io.BytesIO(out)), expected, rtol=1e-15, atol=0)
    info = cache_info()
    assert [e["valid"] for e in info["entries"]] == [True] and info["failed"] == [] and info["builds"] == []


@pytest.mark.parametrize("value", ["abc", "0", "-1", "1.5", "", " ", "1e3", "١", str(batch.MAX_THREADS + 1),
                                   str(10**30)])
def test_bad_rrrt_threads_is_an_input_error(monkeypatch, value):
    monkeypatch.setenv("RRRT_THREADS", value)
    with pytest.raises(InputError) as exc:
        Batch(small())(X, AS)
    assert "RRRT_THREADS" in str(exc.value) and repr(value) in str(exc.value) and "whole number" in str(exc.value)


def test_rrrt_threads_values(monkeypatch):
    monkeypatch.setenv("RRRT_THREADS", " 3 ")
    assert default_threads() == 3
    monkeypatch.delenv("RRRT_THREADS")
    assert default_threads() == os.cpu_count()


@needs_gcc
def test_key_includes_compiler_version_and_platform(cache, tmp_path, monkeypatch):
    for version in ("gcc 1", "gcc 2"):
        fake_cc(tmp_path, monkeypatch, f'[ "$1" = --version ] && {{ echo "{version}"; exit 0; }}\nexec {GCC} "$@"\n')
        new_run(monkeypatch)
        Batch(small())
    monkeypatch.setattr(platform, "machine", lambda: "another-machine")
    Batch(small())
    assert len(list(cache.glob("rrrt_test_small-*.so"))) == 3 and compiles(tmp_path) == 3


@needs_gcc
def test_cache_info_and_clear_cache_touch_only_rrrt_files(cache, tmp_path, monkeypatch):
    Batch(small())
    fake_cc(tmp_path, monkeypatch, VERSION + "exit 0\n")
    Batch(small(-1.0))
    (cache / "rrrt-build-left").mkdir()
    (cache / "rrrt-build-left" / "x.c").write_text("int x;")
    others = [cache / "notes.txt", cache / "mylib.so", cache / "rrrt_test_small-1234.so", cache / "keep"]
    for path in others[:3]:
        path.write_text("not rrrt's")
    others[3].mkdir()
    info = cache_info()
    assert info["location"] == str(cache) and not info["fallback"]
    assert [(e["name"], e["valid"]) for e in info["entries"]] == [(entry(cache, small()).name, True)]
    assert [f["name"] for f in info["failed"]] == [p.name for p in cache.glob("rrrt_test_other-*.failed")]
    assert "wrote no library" in info["failed"][0]["reason"]
    assert [b["name"] for b in info["builds"]] == ["rrrt-build-left"]
    own = [p for p in cache.iterdir() if p not in others]
    assert info["total_size"] == sum(p.stat().st_size for p in own if p.is_file()) + 6
    lib = entry(cache, small())
    renamed = lib.with_name(f"rrrt_test_small-{'0' * 20}.so")  # intact, but signed for another key
    shutil.copy2(lib, renamed)
    shutil.copy2(lib.with_suffix(".sum"), renamed.with_suffix(".sum"))
    garbage(lib)
    assert [e["valid"] for e in cache_info()["entries"]] == [False, False]
    assert clear_cache() == len(own) + 2 == 6  # 2 libraries and their .sum, .failed, build folder
    assert sorted(cache.iterdir()) == sorted(others)
    assert cache_info()["entries"] == [] and cache_info()["total_size"] == 0


def test_fallback_warning_is_one_line_on_stderr(tmp_path):
    script = ("import numpy as np\nfrom test_cache import small, X, AS\nfrom rrrt_runtime.compute.batch import Batch\n"
              "Batch(small())(X, AS)\nBatch(small(-1.0))(X, AS)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=Path(__file__).parent,
                          env={**os.environ, "CC": str(tmp_path / "no-cc"), "RRRT_CACHE_DIR": str(tmp_path)})
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stderr.splitlines()
    assert line.startswith("rrrt: warning: C compiler CC=") and "interpreter" in line


def test_the_suite_caches_in_a_temporary_directory():
    assert Path(os.environ["RRRT_CACHE_DIR"]).parent == Path(tempfile.gettempdir())


def test_rrrt_cache_command_lists_and_clears_only_its_own_files(tmp_path, monkeypatch):
    from test_cli import run, run_json

    monkeypatch.setenv("RRRT_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 2)
    Batch(ca.Function("rrrt_cache_cli", [x], [ca.sumsqr(x)]))
    (tmp_path / "notes.txt").write_text("mine\n")
    data, _ = run_json("cache")
    assert data["location"] == str(tmp_path) and data["fallback"] is False and data["removed"] is None
    names = [e["name"] for e in data["entries"]]
    assert len(names) == 1 and names[0].startswith("rrrt_cache_cli-") and data["entries"][0]["valid"] is True
    code, out, _ = run("cache")
    assert code == 0 and names[0] in out and "yes" in out
    data, _ = run_json("cache", "--clear")
    assert data["removed"] == 2 and data["entries"] == []  # the library and its .sum
    assert (tmp_path / "notes.txt").read_text() == "mine\n"


# --- compiled twins with derivatives, for NLPs (batch.differentiable) --------------------------------

def _derivatives(f, x, A, w):
    """f's outputs at (x, A), the Jacobian of output 0 in x, and the Hessian in x of w · output 0, all
    by CasADi's MX AD through a call of f (which, for a compiled twin, calls its compiled derivatives)."""
    xs, As = ca.MX.sym("x", 2), ca.MX.sym("A", 2, 3)
    y, s = f(xs, As)
    g = ca.Function("g", [xs, As], [y, s, ca.jacobian(y, xs), ca.hessian(ca.dot(w, ca.sin(y)), xs)[0]])
    return [np.asarray(v) for v in g(x, A)]


@needs_gcc
def test_differentiable_twin_has_the_functions_derivatives(cache):
    w = RNG.normal(size=3)
    f = small()
    twin = batch.differentiable(f)
    assert twin.is_a("External") and batch.differentiable(f) is twin  # compiled, once per process
    assert any(p.name.startswith("rrrt_test_small_derivatives-") for p in cache.iterdir())
    for i in range(len(X)):
        for got, want in zip(_derivatives(twin, X[i], AS[i], w), _derivatives(small(), X[i], AS[i], w)):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14)


def test_differentiable_without_a_compiler_is_the_function_itself(tmp_path, cache, monkeypatch, caplog):
    monkeypatch.setenv("CC", str(fake_cc(tmp_path, monkeypatch, VERSION + "exit 1\n")))
    f = small()
    assert batch.differentiable(f) is f
    assert len(warnings_of(caplog)) == 1 and "interpreter" in warnings_of(caplog)[0]
