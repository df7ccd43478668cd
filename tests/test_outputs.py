"""Output files and streams: checked before any work, written whole or not at all, never through a
link, full disks and interrupts reported cleanly; large dynamics outputs streamed in bounded memory."""
import errno
import io
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_cli import assert_user_error, run, strict_json

from rrrt_runtime import InputError, preset
from rrrt_runtime.cli import build_parser, common
from rrrt_runtime.cli import dynamics as cli_dynamics
from rrrt_runtime.core.csvfile import split_label
from rrrt_runtime.core.files import atomic_write, check_output, make_directories
from rrrt_runtime.model.dynamics import OUTPUT_NAMES, inverse_dynamics
from rrrt_runtime.model.trajectory import circle, from_csv, to_csv

RRRT = [sys.executable, "-m", "rrrt_runtime"]


def leftovers(directory, *expected):
    """Files in `directory` other than `expected` (temporaries left behind, or stray outputs)."""
    return sorted(set(os.listdir(directory)) - {Path(e).name for e in expected})


@pytest.fixture
def unwritable_dir(tmp_path):
    """A directory in which no file can be created, even by root (then a kernel directory)."""
    if os.geteuid() != 0:
        tmp_path.chmod(stat.S_IRUSR | stat.S_IXUSR)
        yield tmp_path
        tmp_path.chmod(stat.S_IRWXU)
        return
    for candidate in (Path("/sys/kernel"), Path("/proc/sys")):
        try:
            os.close(os.open(candidate / "rrrt-probe", os.O_WRONLY | os.O_CREAT | os.O_EXCL))
            os.unlink(candidate / "rrrt-probe")
        except OSError:
            yield candidate
            return
    pytest.skip("no directory refuses new files to root here")


@pytest.fixture
def never_computes(monkeypatch):
    """Make the dynamics fail loudly, to show that a refusal comes before any work."""
    import rrrt_runtime.model.dynamics

    def refuse(*args, **kwargs):
        raise AssertionError("the dynamics ran before the outputs were checked")
    monkeypatch.setattr(rrrt_runtime.model.dynamics, "inverse_dynamics", refuse)


# --- atomic_write and check_output ------------------------------------------------------------------

def test_atomic_write_replaces_only_when_complete(tmp_path):
    path = tmp_path / "out.txt"
    path.write_text("old\n")
    for failure in (KeyboardInterrupt, RuntimeError):
        with pytest.raises(failure):
            with atomic_write(path) as fh:
                fh.write("half of the new")
                raise failure
        assert path.read_text() == "old\n" and leftovers(tmp_path, path) == []
    with atomic_write(path) as fh:
        fh.write("new\n")
    assert path.read_text() == "new\n" and leftovers(tmp_path, path) == []


def test_atomic_write_reports_a_failing_disk_and_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "out.txt"
    path.write_text("old\n")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(InputError, match="No space left on device") as excinfo:
        with atomic_write(path) as fh:
            fh.write("new\n")
    assert str(path) in str(excinfo.value)
    assert path.read_text() == "old\n" and leftovers(tmp_path, path) == []


def test_atomic_write_gives_new_files_the_umask_permissions(tmp_path):
    umask = os.umask(0o027)
    try:
        with atomic_write(tmp_path / "new.txt") as fh:
            fh.write("x")
    finally:
        os.umask(umask)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o666 & ~0o027


def test_check_output_refuses_what_cannot_be_written(tmp_path):
    (tmp_path / "file").write_text("mine")
    with pytest.raises(InputError, match="exists") as excinfo:
        check_output(tmp_path / "file")
    assert excinfo.value.topic == "exists"
    assert check_output(tmp_path / "file", overwrite=True) == tmp_path / "file"
    with pytest.raises(InputError, match="is a directory"):
        check_output(tmp_path, overwrite=True)
    with pytest.raises(InputError, match="not a regular file"):
        check_output("/dev/null", overwrite=True)
    for deep in (tmp_path / "file" / "out.csv", tmp_path / "file" / "deeper" / "out.csv"):
        with pytest.raises(InputError, match="file is in the way and is not a directory"):
            check_output(deep)
    assert leftovers(tmp_path, "file") == []


def test_check_output_creates_the_missing_folders_as_mkdir_p(tmp_path):
    path = tmp_path / "a" / "b" / "out.csv"
    assert check_output(path) == path
    assert path.parent.is_dir() and not path.exists()  # the folders, not the file
    (tmp_path / "a" / "b" / "c").write_text("x")
    with pytest.raises(InputError, match="c is in the way and is not a directory"):
        make_directories(tmp_path / "a" / "b" / "c" / "d")
    assert (tmp_path / "a" / "b" / "c").read_text() == "x"  # the file in the way is kept


@pytest.mark.parametrize("name", ["~", "~user", "$HOME"])
def test_an_unexpanded_shell_name_is_not_created(tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="shell expansion"):
        check_output(Path(name) / "out.csv")
    assert list(tmp_path.iterdir()) == []


def test_make_directories_refuses_what_it_cannot_create(unwritable_dir):
    with pytest.raises(InputError, match="cannot create the directory"):
        make_directories(unwritable_dir / "new" / "deeper")


def test_check_output_tries_the_directory(unwritable_dir):
    with pytest.raises(InputError, match="cannot write in"):
        check_output(unwritable_dir / "out.csv")


# --- symbolic links: a link to nothing is replaced, never written through -------------------------

def test_dangling_link_is_refused_and_replaced_not_followed_with_force(tmp_path):
    link, target = tmp_path / "out.csv", tmp_path / "elsewhere" / "target.csv"
    target.parent.mkdir()
    link.symlink_to(target)
    assert_user_error(*run("dynamics", "--samples", "5", "--csv", link), "symbolic link", "--force")
    assert not target.exists()
    assert run("dynamics", "--samples", "5", "--csv", link, "--force")[0] == 0
    assert not link.is_symlink() and link.is_file() and not target.exists()
    assert len(np.loadtxt(link, delimiter=",", skiprows=1)) == 5


def test_link_to_a_file_is_followed_and_kept(tmp_path):
    (tmp_path / "data").mkdir()
    target, link = tmp_path / "data" / "target.csv", tmp_path / "link.csv"
    target.write_text("precious\n")
    link.symlink_to(target)
    with pytest.raises(InputError, match="symbolic link"):
        to_csv(circle(samples=3), link)
    assert target.read_text() == "precious\n"
    to_csv(circle(samples=3), link, overwrite=True)
    assert link.is_symlink() and from_csv(target).t.size == 3
    assert leftovers(tmp_path, link, "data") == [] and leftovers(tmp_path / "data", target) == []


def test_link_to_a_file_without_a_name_is_refused(tmp_path):
    with open(tmp_path / "gone", "w") as fh:
        os.unlink(tmp_path / "gone")  # /proc/self/fd/N now points to "... (deleted)"
        with pytest.raises(InputError, match="without a name"):
            check_output(f"/proc/self/fd/{fh.fileno()}", overwrite=True)


# --- every output checked before any work --------------------------------------------------------

def test_unwritable_figure_directory_is_refused_before_the_work(unwritable_dir, never_computes):
    assert_user_error(*run("dynamics", "--plot", unwritable_dir, "--force"), "cannot write in")
    assert_user_error(*run("dynamics", "--csv", unwritable_dir / "out.csv"), "cannot write in")
    assert_user_error(*run("demo", "--plot", unwritable_dir, "--force"), "cannot write in")


def test_csv_onto_a_device_is_refused_before_the_work(tmp_path, never_computes):
    assert_user_error(*run("dynamics", "--csv", "/dev/null", "--force"), "not a regular file")
    assert_user_error(*run("dynamics", "--csv", "/dev/zero", "--force"), "not a regular file")


def test_csv_onto_an_input_file_is_refused_even_with_force(tmp_path, never_computes):
    path = to_csv(circle(samples=5), tmp_path / "input.csv")
    before = path.read_bytes()
    assert_user_error(*run("dynamics", "--trajectory-file", path, "--csv", path, "--force"), "reads")
    (tmp_path / "link.csv").symlink_to(path)
    assert_user_error(*run("dynamics", "--trajectory-file", tmp_path / "link.csv", "--csv", path, "--force"), "reads")
    robot = tmp_path / "robot.toml"
    robot.write_text((Path(__file__).parents[1] / "rrrt_runtime" / "presets" / "thesis-dynamics.toml").read_text())
    assert_user_error(*run("dynamics", "--robot", robot, "--csv", robot, "--force"), "reads")
    assert path.read_bytes() == before


def test_outputs_in_missing_folders_are_written_there(tmp_path):
    to_csv(circle(samples=3), tmp_path / "missing" / "out.csv")
    assert from_csv(tmp_path / "missing" / "out.csv").t.size == 3
    assert run("dynamics", "--samples", "5", "--csv", tmp_path / "x" / "y" / "out.csv")[0] == 0
    assert len(np.loadtxt(tmp_path / "x" / "y" / "out.csv", delimiter=",", skiprows=1)) == 5
    (tmp_path / "blocker").write_text("mine")
    assert_user_error(*run("dynamics", "--csv", tmp_path / "blocker" / "sub" / "out.csv"), "blocker")
    assert (tmp_path / "blocker").read_text() == "mine"


# --- interrupted or failing writes leave the old files ------------------------------------------------

def _failing_writes(monkeypatch, failure, after=1):
    """Make the CSV writer fail on its chunk number `after` + 1 (earlier chunks are written)."""
    calls = []
    savetxt = np.savetxt

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) > after:
            raise failure
        return savetxt(*args, **kwargs)
    monkeypatch.setattr(np, "savetxt", failing)
    monkeypatch.setattr(cli_dynamics, "CSV_CHUNK_VALUES", 2000)  # several chunks for a few samples


@pytest.mark.parametrize("failure, code, message", [
    (KeyboardInterrupt(), 130, "rrrt: interrupted"),
    (OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), 2, "No space left on device"),
])
def test_failed_csv_leaves_the_previous_file(tmp_path, monkeypatch, failure, code, message):
    csv = tmp_path / "out.csv"
    assert run("dynamics", "--samples", "21", "--csv", csv)[0] == 0
    before = csv.read_bytes()
    _failing_writes(monkeypatch, failure)
    got, out, err = run("dynamics", "--samples", "41", "--csv", csv, "--force")
    assert got == code and message in err and "Traceback" not in err
    assert csv.read_bytes() == before and leftovers(tmp_path, csv) == []
    # and a rerun without --force still refuses the (intact) file
    assert_user_error(*run("dynamics", "--samples", "41", "--csv", csv), "exists", "--force")


def test_interrupted_figures_leave_no_partial_file(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    drawn = []
    savefig = Figure.savefig

    def interrupted(self, *args, **kwargs):
        if len(drawn) == 2:
            raise KeyboardInterrupt
        drawn.append(1)
        return savefig(self, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", interrupted)
    code, _, err = run("dynamics", "--samples", "5", "--plot", tmp_path)
    assert code == 130 and "interrupted" in err
    assert len(leftovers(tmp_path)) == 2 and all(name.endswith(".png") for name in leftovers(tmp_path))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_during_a_large_csv_keeps_the_old_file(tmp_path, sig):
    csv = tmp_path / "big.csv"
    assert run("dynamics", "--samples", "5", "--csv", csv)[0] == 0
    before = csv.read_bytes()
    # Ctrl-C as at a terminal: a background job of a shell would start with SIGINT ignored.
    proc = subprocess.Popen(RRRT + ["dynamics", "--samples", "200000", "--csv", str(csv), "--force"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    while not any(name.endswith(".part") for name in os.listdir(tmp_path)):  # writing has begun
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.05)
    proc.send_signal(sig)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130 and "rrrt: interrupted" in err and "Traceback" not in err
    assert csv.read_bytes() == before and leftovers(tmp_path, csv) == []


def test_ignored_hangups_stay_ignored(monkeypatch):
    import rrrt_runtime.model.dynamics

    seen = []

    def record(*args, **kwargs):
        seen.append((signal.getsignal(signal.SIGHUP), signal.getsignal(signal.SIGTERM)))
        raise InputError("stop here")
    monkeypatch.setattr(rrrt_runtime.model.dynamics, "inverse_dynamics", record)
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        assert_user_error(*run("dynamics", "--samples", "5"), "stop here")
    finally:
        signal.signal(signal.SIGHUP, previous)
    (hangup, terminate), = seen
    assert hangup is signal.SIG_IGN and callable(terminate)


# --- stdout: full disks, closed pipes ----------------------------------------------------------------

@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
@pytest.mark.parametrize("argv", [["ik", "0", "0", "1"], ["dynamics", "--samples", "101", "--json"]])
def test_output_to_a_full_disk_is_a_clean_error(argv):
    with open("/dev/full", "w") as full:
        done = subprocess.run(RRRT + argv, stdout=full, stderr=subprocess.PIPE, text=True, timeout=300)
    assert done.returncode == 2
    assert done.stderr == "rrrt: error: cannot write the output: No space left on device\n"


def test_closed_pipe_stays_silent():
    proc = subprocess.Popen(RRRT + ["dynamics", "--samples", "20001", "--json", "--brief"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.read(10).startswith(b"{")
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0 and err == ""


def test_failing_stdout_in_process(monkeypatch):
    class Full(io.StringIO):
        def write(self, text):
            raise OSError(errno.EIO, os.strerror(errno.EIO))
    from rrrt_runtime import cli

    err = io.StringIO()
    monkeypatch.setattr(sys, "stdout", Full())
    monkeypatch.setattr(sys, "stderr", err)
    assert cli.main(["ik", "0", "0", "1"]) == 2
    assert err.getvalue() == f"rrrt: error: cannot write the output: {os.strerror(errno.EIO)}\n"


@pytest.mark.parametrize("stderr", ["closed", "full"])
def test_a_stderr_that_cannot_be_written_changes_neither_stdout_nor_the_status(monkeypatch, stderr):
    from rrrt_runtime import cli

    class Full(io.StringIO):
        def write(self, text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(sys, "stderr", None if stderr == "closed" else Full())
    out = io.StringIO()
    monkeypatch.setattr(sys, "stdout", out)
    # a singular pose (every leg stretched): a warning on stderr
    assert cli.main(["ik", "0", "0", "0.495", "--preset", "thesis-kinematics", "--json"]) == 0
    assert strict_json(out.getvalue())["singular"] is True
    assert cli.main(["ik", "0", "0", "900"]) == 2


# --- streamed JSON -----------------------------------------------------------------------------------

def _data(*argv):
    argv = [str(a) for a in argv]
    args = build_parser(argv).parse_args(argv)
    return args.handler(args).data


@pytest.mark.parametrize("brief", [[], ["--brief"]])
def test_streamed_json_is_the_whole_document(brief):
    argv = ["dynamics", "--samples", "7", "--json", *brief]
    code, out, _ = run(*argv)
    assert code == 0
    whole = json.dumps(common.jsonable(_data(*argv)), indent=2, allow_nan=False)  # the document as built before
    assert strict_json(out) == json.loads(whole)


def test_streamed_json_is_strict_and_bounded():
    rows = 5 * common.JSON_CHUNK_VALUES
    data = {"x": np.linspace(0, 1, rows).reshape(-1, 5), "bad": np.array([[np.nan, 1.0], [np.inf, -np.inf]]),
            "nested": {"n": [np.float64(np.nan), np.arange(3)], "empty": np.zeros((0, 3)), "s": "a\nb"}}

    class Sizes(io.StringIO):
        largest = 0

        def write(self, text):
            Sizes.largest = max(Sizes.largest, len(text))
            return super().write(text)
    out = Sizes()
    common.write_json(data, out)
    assert strict_json(out.getvalue()) == json.loads(json.dumps(common.jsonable(data), allow_nan=False))
    assert Sizes.largest < 2 * common.JSON_CHUNK_VALUES * 25  # a chunk of numbers at a time, not the whole


def test_streamed_numbers_read_back_as_the_same_doubles_with_repr_digits():
    bits = np.random.default_rng(5).integers(0, 2**64, size=20000, dtype=np.uint64)
    values = bits.view(np.float64)  # every exponent, subnormals included
    values = np.r_[values[np.isfinite(values)], 0.0, -0.0, 5e-324, 1e-5, 1e16, np.finfo(float).max]
    out = io.StringIO()
    common.write_json(values.reshape(-1, 1), out)
    back = np.array(strict_json(out.getvalue()), dtype=float).ravel()
    assert np.array_equal(back.view(np.uint64), values.view(np.uint64))  # bit for bit, the sign of zero too

    def digits(text):  # significant digits of a decimal
        return len(text.lower().split("e")[0].lstrip("-").replace(".", "").strip("0")) or 1
    printed = out.getvalue().replace("[", " ").replace("]", " ").replace(",", " ").split()
    assert [digits(t) for t in printed] == [digits(repr(v)) for v in values.tolist()]  # as few as repr's


def test_json_sizes_per_sample_are_the_real_ones():
    sizes = {}
    for kind, extra in (("full", []), ("brief", ["--brief"])):
        small, large = (len(run("dynamics", "--samples", n, "--json", *extra)[1]) for n in (101, 301))
        sizes[kind] = (large - small) / 200
    for kind, measured in sizes.items():
        assert measured == pytest.approx(cli_dynamics.JSON_BYTES_PER_SAMPLE[kind], rel=0.1), (kind, measured)


def test_too_large_json_is_refused_up_front_with_its_cost(never_computes):
    samples = int(2 * cli_dynamics.MAX_JSON_BYTES / cli_dynamics.JSON_BYTES_PER_SAMPLE["full"])
    code, out, err = run("dynamics", "--samples", samples, "--json")
    assert_user_error(code, out, err, "GB", "--brief", "--csv")
    assert f"{samples * cli_dynamics.JSON_BYTES_PER_SAMPLE['full'] / 1e9:.1f} GB" in err


# --- outputs computed on demand ----------------------------------------------------------------------

def test_a_subset_of_outputs_equals_the_same_outputs_of_the_whole():
    robot, traj = preset("thesis-dynamics"), circle(samples=9)
    whole = inverse_dynamics(robot, traj)
    some = inverse_dynamics(robot, traj, outputs=("power", "f_base"))
    assert set(some.values) == {"power", "f_base", "closure"} and some.tau is None
    for name in some.values:
        np.testing.assert_array_equal(some.values[name], whole.values[name])
    assert set(whole.values) == set(OUTPUT_NAMES)
    with pytest.raises(InputError, match="unknown dynamics outputs"):
        inverse_dynamics(robot, traj, outputs=("torque",))


# --- the CSV's columns -------------------------------------------------------------------------------

def test_csv_columns_name_what_they_hold(tmp_path):
    csv = tmp_path / "out.csv"
    assert run("dynamics", "--samples", "9", "--csv", csv)[0] == 0
    header = [split_label(field)[0] for field in csv.read_text().splitlines()[0].split(",")]
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    result = inverse_dynamics(preset("thesis-dynamics"), circle(samples=9))
    assert len(header) == len(set(header)) == rows.shape[1] == len(cli_dynamics.csv_columns(result))
    assert not any(name.startswith("closure_leg") for name in header)
    for k, kind in enumerate(("actuation", "constraint")):
        np.testing.assert_array_equal(rows[:, header.index(f"closure_{kind}")], result.closure[:, k])
    # every per-leg column holds that leg's value
    np.testing.assert_array_equal(rows[:, header.index("tau_leg3")], result.tau[:, 2])
    np.testing.assert_array_equal(rows[:, header.index("f_base_leg2_joint4_z")], result.f_base[:, 1, 3, 2])
    np.testing.assert_array_equal(rows[:, header.index("wrench_leg1_nz")], result.wrench[:, 0, 5])


# --- chunked evaluation: the same outputs, the same sample numbers ------------------------------------

def _still_file(path, special, at):
    """A CSV trajectory of 20 still samples at height 1 m, but at height `special` at sample `at` (from 0)."""
    from rrrt_runtime.model.trajectory import Trajectory

    p = np.tile([0.0, 0.0, 1.0], (20, 1))
    p[at, 2] = special
    return to_csv(Trajectory("still", np.arange(20.0), p, np.zeros((20, 3)), np.zeros((20, 3))), path)


def test_chunks_give_the_whole_trajectory_outputs(tmp_path, monkeypatch):
    whole = run("dynamics", "--samples", "41", "--csv", tmp_path / "whole.csv", "--json", "--brief")
    text = run("dynamics", "--samples", "41")[1]
    monkeypatch.setattr(cli_dynamics, "CHUNK_SAMPLES", 8)  # 41 = 5 x 8 + 1: the last sample joins a chunk
    chunked = run("dynamics", "--samples", "41", "--csv", tmp_path / "chunked.csv", "--json", "--brief")
    assert (tmp_path / "whole.csv").read_bytes() == (tmp_path / "chunked.csv").read_bytes()
    assert strict_json(whole[1]) | {"files": None} == strict_json(chunked[1]) | {"files": None}
    assert run("dynamics", "--samples", "41")[1] == text


@pytest.mark.parametrize("name", ["thesis-dynamics", "thesis-dynamics-servo"])  # the servo robot has friction
def test_the_full_document_streamed_in_chunks_holds_every_sample(monkeypatch, name):
    monkeypatch.setattr(cli_dynamics, "CHUNK_SAMPLES", 8)  # 41 = 5 x 8 + 1: the last sample joins a chunk
    code, out, _ = run("dynamics", "--preset", name, "--samples", "41", "--json")
    assert code == 0
    data = strict_json(out)
    whole = inverse_dynamics(preset(name), circle(samples=41)).values  # the library, in one piece
    groups = {"joints": ("q", "qd", "qdd"), "reactions": ("f", "n", "f_base", "n_base"),
              "inertial": ("F_inertial", "N_inertial", "F_inertial_base", "N_inertial_base")}
    got = {key: data[group][key] for group, keys in groups.items() for key in keys}
    got.update(tau=data["tau"], power=data["power"], wrench=data["wrench"], closure=data["closure"])
    if name == "thesis-dynamics-servo":
        got["tau_friction"] = data["friction"]["torque"]
    for key, value in got.items():
        np.testing.assert_array_equal(np.array(value), whole[key], err_msg=key)  # JSON floats round-trip


def test_an_array_file_gives_back_what_was_appended_in_any_chunks(monkeypatch):
    from rrrt_runtime.core.errors import RRRTError

    values = np.random.default_rng(3).normal(size=(23, 3, 5))
    stored = common.ArrayFile("q")
    for start in range(0, 23, 10):
        stored.append(values[start:start + 10])
    assert stored.rows == 23 and stored.shape == (3, 5)
    np.testing.assert_array_equal(stored.read(), values)
    np.testing.assert_array_equal(np.concatenate(list(stored.chunks(4))), values)
    out = io.StringIO()
    common.write_json({"q": stored}, out)
    assert strict_json(out.getvalue()) == {"q": values.tolist()}
    assert common.ArrayFile("empty").read().shape == (0,)

    class Full:
        def write(self, data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(stored, "_file", Full())
    with pytest.raises(RRRTError, match="cannot keep the q output in a temporary file .*No space left"):
        stored.append(values)


def test_chunks_name_samples_of_the_whole_trajectory(tmp_path, monkeypatch):
    import math

    monkeypatch.setattr(cli_dynamics, "CHUNK_SAMPLES", 4)
    assert_user_error(*run("dynamics", "--trajectory-file", _still_file(tmp_path / "far.csv", 5.0, 13)),
                      "at sample 14 of 20 ")  # messages count from 1
    near = math.sqrt(1.3**2 - 0.3**2) - 1e-7  # 0.1 µm below the stretched pose of the Table 3-1 robot
    code, _, err = run("dynamics", "--trajectory-file", _still_file(tmp_path / "near.csv", near, 13))
    assert code == 0 and "close to a singular configuration" in err and "at sample 14 of 20 " in err
