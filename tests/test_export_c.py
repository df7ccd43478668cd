"""Tests of the standalone C export (rrrt_runtime/export/c.py, `rrrt export --format c`).

Each parameter mode is exported once into a temporary directory and built by its own Makefile
with -std=c99 -Wall -Werror; the example program and a generic driver (below: it reads a
function's inputs from stdin, sized by the function's own _sparsity_in, and prints its outputs)
are compared with the Python runtime on the thesis-dynamics robot, and the kinematics-only
export of thesis-kinematics (no masses) likewise. Skipped only without a C
compiler.
"""
import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime import cli
from rrrt_runtime.core.errors import InputError
from rrrt_runtime.core.tolerances import FK_TOL
from rrrt_runtime.export import export
from rrrt_runtime.export.c import FILES, KINEMATICS, export_c, friction_vector, functions
from rrrt_runtime.model.dynamics import OUTPUT_NAMES, inverse_dynamics_at, parameter_vector

CFLAGS = "-std=c99 -O1 -Wall -Werror"  # -O1: a fraction of -O2's compile time, and -Wall still sees the data flow
#: The export with the parameters as an argument differs from the baked one only in where they come
#: from: -O0 (half -O1's compile time) for it, the baked build has the data-flow warnings checked.
CFLAGS_BY_PARAMETERS = {"baked": CFLAGS, "argument": CFLAGS.replace("-O1", "-O0")}
#: C and Python evaluate the same CasADi expressions in IEEE double; only the order of a few
#: operations may differ. Relative to the largest entry of each output, so exact zeros compare.
RTOL = 1e-12
#: Reachable poses of thesis-dynamics (m), away from singularities.
POSES = ([0.2, 0.0, 1.0], [-0.1, 0.15, 0.9], [0.05, -0.2, 1.1], [0.3, 0.1, 0.7])
#: Platform states (p, pd, pdd), SI.
STATES = (([0.2, 0.0, 1.0], [0.0, 0.6, 0.0], [-2.0, 0.0, 0.0]),
          ([-0.1, 0.15, 0.9], [0.3, -0.2, 0.5], [1.0, 2.0, -3.0]),
          ([0.05, -0.2, 1.1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]))
#: Far above the base: no leg reaches.
UNREACHABLE = [0.0, 0.0, 5.0]
#: Leg 1 reaches, legs 2 and 3 do not (checked against Python in the test).
PARTLY_REACHABLE = [0.9, 0.0, 0.3]
#: Every leg fully stretched: sqrt(x_k^2 + z^2) = L1 + L2 + L3 with x_k = r - R, y_k = 0.
STRETCHED = [0.0, 0.0, float(np.sqrt(1.3 ** 2 - 0.3 ** 2))]
#: FK starts: the pose plus these offsets, m.
FK_OFFSETS = ([0.03, -0.02, 0.05], [-0.1, 0.1, -0.15])
#: Reachable poses of thesis-kinematics (m), away from singularities.
KINEMATICS_POSES = ([0.0, 0.0, 0.25], [0.05, 0.0, 0.3], [-0.04, 0.06, 0.28], [0.03, -0.05, 0.2])
#: FK starts for thesis-kinematics: the pose plus these offsets, m (FK_OFFSETS in its scale).
KINEMATICS_FK_OFFSETS = ([0.01, -0.008, 0.015], [-0.03, 0.03, -0.045])
#: What the C export of a robot without masses says about its dynamics.
LEFT_OUT = "no inertial data (no [masses] section), so the dynamics (rrrt_inverse_dynamics, " \
           "rrrt_inverse_dynamics_reactions) are left out"

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "rrrt.h"

typedef struct {
  const char *name;
  int (*eval)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
  int (*work)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);
  casadi_int (*n_in)(void), (*n_out)(void);
  const casadi_int *(*sparsity_in)(casadi_int), *(*sparsity_out)(casadi_int);
  int (*checkout)(void);
  void (*release)(int);
} entry;
#define ENTRY(f) {#f, f, f##_work, f##_n_in, f##_n_out, f##_sparsity_in, f##_sparsity_out, f##_checkout, f##_release}
static const entry table[] = {@ENTRIES@};

/* Elements of a dense column vector, -1 otherwise (the header promises dense vectors). CasADi's
 * compact sparsity of a dense matrix is {rows, cols, 1}; a sparse one has colind[0] = 0 there. */
static casadi_int numel(const casadi_int *sp) {
  return sp[1] == 1 && sp[2] == 1 ? sp[0] : -1;
}

int main(int argc, char **argv) {
  const entry *f = NULL;
  for (size_t i = 0; argc == 2 && i < sizeof table / sizeof table[0]; ++i)
    if (strcmp(argv[1], table[i].name) == 0) f = &table[i];
  if (!f) { fprintf(stderr, "usage: driver FUNCTION < inputs\n"); return 2; }
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  f->work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real **arg = calloc(sz_arg + 1, sizeof *arg);
  casadi_real **res = calloc(sz_res + 1, sizeof *res);
  casadi_int *iw = calloc(sz_iw + 1, sizeof *iw);
  casadi_real *w = calloc(sz_w + 1, sizeof *w);
  for (casadi_int i = 0; i < f->n_in(); ++i) {
    casadi_int n = numel(f->sparsity_in(i));
    if (n < 0) { fprintf(stderr, "input %lld is not a dense vector\n", (long long)i); return 3; }
    casadi_real *x = calloc(n + 1, sizeof *x);
    for (casadi_int j = 0; j < n; ++j)
      if (scanf("%lf", &x[j]) != 1) { fprintf(stderr, "input %lld: too few numbers\n", (long long)i); return 3; }
    arg[i] = x;
  }
  double extra;
  if (scanf("%lf", &extra) == 1) { fprintf(stderr, "more numbers than the inputs take\n"); return 3; }
  for (casadi_int i = 0; i < f->n_out(); ++i) {
    casadi_int n = numel(f->sparsity_out(i));
    if (n < 0) { fprintf(stderr, "output %lld is not a dense vector\n", (long long)i); return 3; }
    res[i] = calloc(n + 1, sizeof *res[i]);
  }
  int mem = f->checkout();
  if (f->eval(arg, res, iw, w, mem)) { fprintf(stderr, "evaluation failed\n"); return 1; }
  f->release(mem);
  for (casadi_int i = 0; i < f->n_out(); ++i) {
    casadi_int n = numel(f->sparsity_out(i));
    for (casadi_int j = 0; j < n; ++j) printf(j ? " %.17g" : "%.17g", res[i][j]);
    printf("\n");
  }
  return 0;
}
"""


@pytest.fixture(scope="module")
def compiler():
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler '{cc}' found (set CC to one)")
    return cc


class Build:
    """An exported, built directory: the example and the driver, with Python-side input helpers."""

    def __init__(self, directory, robot, parameters):
        self.directory, self.robot, self.parameters = directory, robot, parameters

    def example(self, *args):
        return subprocess.run([str(self.directory / "example"), *map(str, args)], capture_output=True, text=True)

    def example_json(self, *args):
        proc = self.example(*args)
        assert proc.returncode == 0 and proc.stderr == "", proc.stderr
        return json.loads(proc.stdout)

    def call(self, name, *inputs, robot=None):
        """Outputs of C function `name` (flat arrays); in argument mode `robot`'s numbers (default
        the exported robot's) are appended as its last input."""
        robot = robot or self.robot
        if self.parameters == "argument":
            dynamics = name.startswith("rrrt_inverse_dynamics")
            inputs += ((parameter_vector(robot), friction_vector(robot)) if dynamics
                       else (robot.geometry.vector(),))
            if not name == "rrrt_inverse_dynamics":  # every function but the torques' gives or takes θ1
                inputs += (robot.geometry.theta1_offset,)
        text = " ".join(repr(float(v)) for x in inputs for v in np.ravel(x))
        proc = subprocess.run([str(self.directory / "driver"), name], input=text, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        return [np.array([float(v) for v in line.split()]) for line in proc.stdout.splitlines()]


def _build(robot, parameters, compiler, tmp_path_factory):
    """Export `robot`, build it with its Makefile and the driver over the functions rrrt.h declares.

    The build's products are kept in the test cache (conftest's RRRT_CACHE_DIR, a temporary folder) under
    a hash of every source, the flags and the compiler's version: a later run whose export writes the
    same bytes copies what the same compiler made of them, instead of compiling again (about 14 s)."""
    directory = tmp_path_factory.mktemp(f"export-{robot.name}-{parameters}")
    export_c(robot, directory, parameters=parameters)
    flags = CFLAGS_BY_PARAMETERS[parameters]
    names = [*KINEMATICS, *(("rrrt_inverse_dynamics", "rrrt_inverse_dynamics_reactions") if robot.inertial else ())]
    (directory / "driver.c").write_text(DRIVER.replace("@ENTRIES@", ", ".join(f"ENTRY({n})" for n in names)))
    sources = sorted(directory.iterdir())
    version = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True).stdout
    key = hashlib.sha256(repr([(p.name, p.read_bytes()) for p in sources] + [flags, compiler, version]).encode())
    cached = Path(os.environ["RRRT_CACHE_DIR"]) / "test-export-c" / key.hexdigest()[:20]
    if cached.is_dir():
        shutil.copytree(cached, directory, dirs_exist_ok=True)
        return Build(directory, robot, parameters)
    make = subprocess.run(["make", "-C", str(directory), f"CC={compiler}", f"CFLAGS={flags}"],
                          capture_output=True, text=True)
    assert make.returncode == 0, make.stdout + make.stderr
    cc = subprocess.run([compiler, *flags.split(), "-o", str(directory / "driver"), str(directory / "driver.c"),
                         str(directory / "librrrt.a"), "-lm"], capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr
    cached.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=cached.parent))  # complete or absent: filled, then renamed into place
    for product in set(directory.iterdir()) - set(sources):
        shutil.copy2(product, staging)
    try:
        os.replace(staging, cached)
    except OSError:  # another run has put it there meanwhile
        shutil.rmtree(staging)
    return Build(directory, robot, parameters)


@pytest.fixture(scope="module", params=["baked", "argument"])
def build(request, compiler, tmp_path_factory, once):
    return once(f"export-c-{request.param}",
                lambda: _build(rrrt.preset("thesis-dynamics"), request.param, compiler, tmp_path_factory))


@pytest.fixture(scope="module", params=["baked", "argument"])
def kinematics_build(request, compiler, tmp_path_factory, once):
    """The export of thesis-kinematics: no masses, so the kinematics only."""
    return once(f"export-c-kinematics-{request.param}",
                lambda: _build(rrrt.preset("thesis-kinematics"), request.param, compiler, tmp_path_factory))


def assert_close(actual, expected, what):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape}, expected {expected.shape}"
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * np.max(np.abs(expected)), err_msg=what)


def python_theta1(robot, p):
    """[[elbow +, elbow -] per leg] (wrist +) from the runtime's IK."""
    legs = rrrt.inverse_kinematics(robot, p).legs
    return [[next(b.q[0] for b in leg.branches if b.elbow == e and b.wrist == 1) for e in (1, -1)] for leg in legs]


def python_status(robot, p):
    batch = rrrt.inverse_kinematics_batch(robot, [p])
    return (batch.reachable[0].astype(int) + batch.singular[0]).tolist()


# --- inverse kinematics ---------------------------------------------------------------------------

def check_ik(build, p):
    out = build.example_json("ik", *p)
    assert out["status"] == python_status(build.robot, p)
    assert_close(out["theta1"], python_theta1(build.robot, p), f"theta1 at {p}")
    theta1, status = build.call("rrrt_ik", p)
    assert status.tolist() == out["status"]
    assert_close(theta1.reshape(3, 2), python_theta1(build.robot, p), f"rrrt_ik at {p}")


@pytest.mark.parametrize("p", POSES + (STRETCHED,))
def test_example_ik_matches_python(build, p):
    check_ik(build, p)


def test_stretched_pose_is_singular(build):
    assert build.example_json("ik", *STRETCHED)["status"] == [2, 2, 2]


def test_unreachable_pose_has_status_0_and_no_angles(build):
    assert python_status(build.robot, UNREACHABLE) == [0, 0, 0]
    with pytest.raises(rrrt.UnreachableError):
        rrrt.inverse_kinematics(build.robot, UNREACHABLE)
    assert build.example_json("ik", *UNREACHABLE) == {"theta1": [[None, None]] * 3, "status": [0, 0, 0]}


def test_status_is_per_leg(build):
    expected = python_status(build.robot, PARTLY_REACHABLE)
    assert expected == [1, 0, 0]
    theta1, status = build.call("rrrt_ik", PARTLY_REACHABLE)
    assert status.tolist() == expected
    assert np.isfinite(theta1[:2]).all() and np.isnan(theta1[2:]).all()


# --- Jacobian -------------------------------------------------------------------------------------

ELBOWS = ((1, 1, 1), (-1, 1, -1))


def check_jacobian(build, p, elbow):
    theta1 = rrrt.inverse_kinematics(build.robot, p).actuated(elbow)
    J, det_direct, det_inverse = build.call("rrrt_jacobian", p, theta1)
    expected = rrrt.jacobian(build.robot, p, elbow=elbow)
    assert_close(J.reshape(3, 3), expected.J, "J")
    assert_close(det_direct, [expected.det_direct], "det dF/dp")
    assert_close(det_inverse, [expected.det_inverse], "prod dF_k/dtheta1_k")


@pytest.mark.parametrize("elbow", ELBOWS)
@pytest.mark.parametrize("p", POSES)
def test_jacobian_matches_python(build, p, elbow):
    check_jacobian(build, p, elbow)


# --- forward kinematics ---------------------------------------------------------------------------

def check_fk(build, p, offset):
    theta1 = rrrt.inverse_kinematics(build.robot, p).actuated()
    start = np.add(p, offset)
    pc, residual, status = build.call("rrrt_fk", start, theta1)
    assert status.tolist() == [1] and residual[0] <= FK_TOL
    assert_close(pc, rrrt.forward_kinematics(build.robot, theta1, guess=start).p, f"FK from {start.tolist()}")


@pytest.mark.parametrize("offset", FK_OFFSETS)
@pytest.mark.parametrize("p", POSES)
def test_fk_matches_python(build, p, offset):
    check_fk(build, p, offset)


def test_fk_from_outside_its_domain_does_not_move(build):
    theta1 = rrrt.inverse_kinematics(build.robot, POSES[0]).actuated()
    start = [0.0, 2.0, 1.0]  # |y_k| > L3 for every leg: F is undefined there
    pc, residual, status = build.call("rrrt_fk", start, theta1)
    assert status.tolist() == [0] and residual.tolist() == [np.inf]
    assert pc.tolist() == start


# --- inverse dynamics -----------------------------------------------------------------------------

@pytest.mark.parametrize("state", STATES)
def test_example_id_matches_python(build, state):
    out = build.example_json("id", *np.concatenate(state))
    assert out["status"] == 1
    assert_close(out["tau"], inverse_dynamics_at(build.robot, *state).tau, f"tau at {state}")


@pytest.mark.parametrize("state", STATES)
def test_reactions_match_python(build, state):
    *outputs, status = build.call("rrrt_inverse_dynamics_reactions", *state)
    expected = inverse_dynamics_at(build.robot, *state).values
    assert status.tolist() == [1]
    assert len(outputs) == len(OUTPUT_NAMES)
    for name, value in zip(OUTPUT_NAMES, outputs):
        assert_close(value, expected[name].reshape(-1), name)  # row-major, as documented


@pytest.mark.parametrize("p, status", [(UNREACHABLE, 0), (PARTLY_REACHABLE, 0), (STRETCHED, 2)])
def test_id_status_where_python_refuses(build, p, status):
    with pytest.raises(rrrt.UnreachableError):
        inverse_dynamics_at(build.robot, p, [0, 0, 0], [0, 0, 0])
    assert build.example_json("id", *p, 0, 0, 0, 0, 0, 0)["status"] == status


# --- argument mode: the numbers really are inputs ----------------------------------------------------

@pytest.mark.parametrize("build", ["argument"], indirect=True)  # geometry and parameters are inputs there only
def test_argument_mode_takes_another_robot(build):
    # every geometric parameter per leg (spec §13), encoder offsets too
    geometry = rrrt.Geometry(L1=(0.45, 0.43, 0.47), L2=(0.12, 0.11, 0.13), L3=(0.8, 0.85, 0.9), R=(0.38, 0.4, 0.37),
                             r=(0.11, 0.1, 0.12), phi=(0.02, 2.1, 4.15), theta1_offset=(0.05, -0.03, 0.1))
    other = rrrt.Robot("other", geometry,
                       rrrt.Inertial((2.5, 0.4, 1.8), 4.0, com=(None, (0.05, 0.01, 0.0), None),
                                     inertia=(None, None, ((0.1, 0.0, 0.01), (0.0, 0.12, 0.0), (0.01, 0.0, 0.05)))),
                       gravity=(0.5, 0.0, -9.7), platform_force=(1.0, -2.0, 3.0),
                       friction=rrrt.Friction(0.3, 0.2, 0.05, 0.02, smoothing=0.05))
    p, pd, pdd = STATES[1]
    assert not np.allclose(build.call("rrrt_ik", p, robot=other)[0], build.call("rrrt_ik", p)[0])
    theta1, status = build.call("rrrt_ik", p, robot=other)
    assert status.tolist() == python_status(other, p)
    assert_close(theta1.reshape(3, 2), python_theta1(other, p), "theta1")
    actuated = rrrt.inverse_kinematics(other, p).actuated()
    assert_close(build.call("rrrt_jacobian", p, actuated, robot=other)[0].reshape(3, 3),
                 rrrt.jacobian(other, p).J, "J")
    start = np.add(p, [0.03, -0.02, 0.05])
    assert_close(build.call("rrrt_fk", start, actuated, robot=other)[0],
                 rrrt.forward_kinematics(other, actuated, guess=start).p, "FK")
    *outputs, status = build.call("rrrt_inverse_dynamics_reactions", p, pd, pdd, robot=other)
    expected = inverse_dynamics_at(other, p, pd, pdd).values
    for name, value in zip(OUTPUT_NAMES, outputs):
        assert_close(value, expected[name].reshape(-1), name)


def test_baked_dynamics_carry_the_robots_friction():
    """The baked functions of a robot with friction give the runtime's torques with friction, which
    differ from the frictionless robot's (so the friction is really there)."""
    servo = rrrt.preset("thesis-dynamics-servo")
    assert servo.friction is not None and not servo.friction.load_dependent
    for state in STATES[:2]:
        tau = functions(servo)["rrrt_inverse_dynamics"](*state)[0].full().ravel()
        expected = inverse_dynamics_at(servo, *state).tau
        assert_close(tau, expected, f"tau with friction at {state}")
        frictionless = inverse_dynamics_at(dataclasses.replace(servo, friction=None), *state).tau
        assert np.abs(expected - frictionless).max() > 1e3 * RTOL * np.abs(expected).max()


def test_load_dependent_friction_is_refused(tmp_path):
    robot = dataclasses.replace(rrrt.preset("thesis-dynamics"), friction=rrrt.Friction(mu=0.1, pin_radius=0.01))
    with pytest.raises(InputError, match="load-dependent friction .* and the C export cannot"):
        export_c(robot, tmp_path)
    assert list(tmp_path.iterdir()) == []


# --- the example's command line -----------------------------------------------------------------------

@pytest.mark.parametrize("args, fragment", [
    ((), "expected a command"),
    (("fk", 1, 2, 3), "unknown command 'fk'"),
    (("ik", 1, 2), "ik takes 3 numbers"),
    (("ik", 1, 2, "z"), "expected a finite number, got 'z'"),
    (("ik", 1, 2, "nan"), "expected a finite number, got 'nan'"),
    (("id", *[0.1] * 8), "id takes 9 numbers"),
    (("id", *[0.1] * 8, "1e999"), "expected a finite number, got '1e999'"),
])
def test_example_refuses_bad_arguments(build, args, fragment):
    proc = build.example(*args)
    assert proc.returncode == 2 and proc.stdout == ""
    assert fragment in proc.stderr and "usage: example ik X Y Z" in proc.stderr


# --- writing files -------------------------------------------------------------------------------------

def test_existing_files_are_kept_without_force(tmp_path):
    robot = rrrt.preset("thesis-dynamics")
    (tmp_path / "rrrt.h").write_text("mine")
    with pytest.raises(InputError, match="rrrt.h exist") as exc:
        export_c(robot, tmp_path)
    assert exc.value.topic == "exists"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rrrt.h"]  # nothing else written either
    assert (tmp_path / "rrrt.h").read_text() == "mine"
    written = export_c(robot, tmp_path, force=True)
    assert [p.name for p in written] == list(FILES)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FILES)  # no temporary file left
    assert "rrrt_inverse_dynamics_reactions" in (tmp_path / "rrrt.h").read_text()


def test_output_that_is_a_file_or_holds_a_directory_is_refused(tmp_path):
    robot = rrrt.preset("thesis-dynamics")
    (tmp_path / "file").write_text("")
    with pytest.raises(InputError, match="is not a directory"):
        export_c(robot, tmp_path / "file")
    (tmp_path / "dir" / "Makefile").mkdir(parents=True)
    with pytest.raises(InputError, match="Makefile is a directory"):
        export_c(robot, tmp_path / "dir", force=True)


def test_bad_parameter_mode_and_format_are_refused(tmp_path):
    robot = rrrt.preset("thesis-dynamics")
    with pytest.raises(InputError, match="parameters must be one of baked, argument, got 'both'"):
        export_c(robot, tmp_path, parameters="both")
    with pytest.raises(InputError, match="unknown export format 'sdf'; expected one of c, mjcf, urdf"):
        export(robot, tmp_path, "sdf")
    assert list(tmp_path.iterdir()) == []


# --- a robot without masses: the kinematics only ----------------------------------------------------

@pytest.mark.parametrize("p", KINEMATICS_POSES)
def test_kinematics_only_ik_matches_python(kinematics_build, p):
    check_ik(kinematics_build, p)


@pytest.mark.parametrize("elbow", ELBOWS)
@pytest.mark.parametrize("p", KINEMATICS_POSES)
def test_kinematics_only_jacobian_matches_python(kinematics_build, p, elbow):
    check_jacobian(kinematics_build, p, elbow)


@pytest.mark.parametrize("offset", KINEMATICS_FK_OFFSETS)
@pytest.mark.parametrize("p", KINEMATICS_POSES)
def test_kinematics_only_fk_matches_python(kinematics_build, p, offset):
    check_fk(kinematics_build, p, offset)


def test_kinematics_only_export_says_the_dynamics_are_left_out(kinematics_build):
    directory = kinematics_build.directory
    header = (directory / "rrrt.h").read_text()
    assert LEFT_OUT in " ".join(header.replace(" * ", " ").split())  # the comment's wrapping undone
    assert "int rrrt_inverse_dynamics" not in header and "params layout" not in header
    for name in ("README.md", "Makefile"):
        assert LEFT_OUT in " ".join((directory / name).read_text().replace("# ", " ").split()), name
    proc = kinematics_build.example("id", *[0.1] * 9)
    assert proc.returncode == 2 and proc.stdout == ""
    assert "id is not available: the robot has no inertial data" in proc.stderr


def test_cli_exports_a_robot_without_masses_and_says_what_is_left_out(tmp_path, capsys):
    out = tmp_path / "c"
    assert cli.main(["export", "--format", "c", "--preset", "thesis-kinematics", "--output", str(out)]) == 0
    assert LEFT_OUT in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "c"
    assert cli.main(["export", "--format", "c", "--output", str(out), "--parameters", "argument", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["format"] == "c" and data["parameters"] == "argument"
    assert data["files"] == [str(out / name) for name in FILES]
    assert "params layout" in (out / "rrrt.h").read_text()
    assert cli.main(["export", "--format", "c", "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "rrrt.c exists; not overwriting it (use --force to replace it)" in err
    assert cli.main(["export", "--format", "c", "--output", str(out), "--force"]) == 0
    assert "params layout" not in (out / "rrrt.h").read_text()  # baked now


def test_write_failure_is_an_input_error_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(InputError, match="cannot write .*rrrt.c: Permission denied"):
        export_c(rrrt.preset("thesis-dynamics"), tmp_path)
    assert list(tmp_path.iterdir()) == []


# --- every export's output passes the checks of the other outputs (files.check_output) -------------

def _file_output(tmp_path, format):
    """Where `format` writes one of its files when given `tmp_path / "out"` (c: a file in the directory)."""
    out = tmp_path / "out"
    return out, (out / "rrrt.c" if format == "c" else out)


@pytest.mark.parametrize("format", ["c", "mjcf", "urdf"])
def test_export_refuses_a_device_or_pipe_even_with_force(tmp_path, format):
    robot = rrrt.preset("thesis-dynamics")
    out, path = _file_output(tmp_path, format)
    out.parent.mkdir(exist_ok=True)
    if format == "c":
        out.mkdir()
    for make in (lambda p: p.symlink_to(os.devnull), lambda p: os.mkfifo(p)):
        make(path)
        with pytest.raises(InputError, match="not a regular file"):
            export(robot, out, format, force=True)
        assert path.is_symlink() or path.is_fifo()  # not replaced by a regular file
        assert sorted(os.listdir(path.parent)) == [path.name]  # nothing else written either
        path.unlink()


@pytest.mark.parametrize("format", ["c", "mjcf", "urdf"])
def test_export_follows_a_link_to_a_file_and_keeps_the_link(tmp_path, format):
    robot = rrrt.preset("thesis-dynamics")
    out, path = _file_output(tmp_path, format)
    if format == "c":
        out.mkdir()
    target = tmp_path / "target"
    target.write_text("old")
    path.symlink_to(target)
    export(robot, out, format, force=True)
    assert path.is_symlink() and target.read_text() != "old"


@pytest.mark.parametrize("format", ["c", "mjcf", "urdf"])
def test_export_creates_missing_parent_folders(tmp_path, format):
    out = tmp_path / "deep" / "a" / ("c" if format == "c" else "r.xml")
    written = export(rrrt.preset("thesis-dynamics"), out, format)
    if format == "c":
        assert [p.name for p in written] == list(FILES) and sorted(os.listdir(out)) == sorted(FILES)
    else:
        assert out.is_file()
    (tmp_path / "file").write_text("mine")
    with pytest.raises(InputError, match="in the way and is not a directory"):
        export(rrrt.preset("thesis-dynamics"), tmp_path / "file" / "sub" / ("c" if format == "c" else "r.xml"), format)
    assert (tmp_path / "file").read_text() == "mine"


@pytest.mark.parametrize("format", ["mjcf", "urdf"])
def test_cli_export_refuses_the_robot_file_as_output(tmp_path, capsys, format):
    robot_file = tmp_path / "rob.toml"
    shutil.copy(os.path.join(os.path.dirname(rrrt.__file__), "presets", "thesis-dynamics.toml"), robot_file)
    before = robot_file.read_text()
    link = tmp_path / "link.xml"
    link.symlink_to(robot_file)
    for output in (robot_file, link):
        assert cli.main(["export", "--format", format, "--robot", str(robot_file), "--output", str(output),
                         "--force"]) == 2
        assert "is a file this command reads" in capsys.readouterr().err
    assert robot_file.read_text() == before
