"""The public API: one front door, layers that run one way, and the single-state inverse dynamics.

- `import rrrt_runtime as rrrt` exposes every name of __all__, __version__ is the installed one,
  `python -m rrrt_runtime` is the `rrrt` command;
- each layer (subpackage) imports only itself and the layers below it, so no module of the library
  imports the CLI, and no import circle exists anywhere in the package (read from the source with
  `ast`, function-level imports included);
- `inverse_dynamics_at` agrees with the virtual-work reference (tests/reference/), which shares no
  code with the runtime, and with `inverse_dynamics` along a trajectory;
- the README's Python example runs as printed, and the CasADi example's optimum is the least static torque.
"""
import ast
import functools
import importlib.metadata
import inspect
import json
import re
import shlex
import runpy
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import rrrt_runtime as rrrt
from rrrt_runtime.model.dynamics import OUTPUT_NAMES, DynamicsOutputs
from rrrt_runtime._generated.layout import GEOMETRY

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "rrrt_runtime"
_REFERENCE = str(Path(__file__).resolve().parent / "reference")
if _REFERENCE not in sys.path:
    sys.path.insert(0, _REFERENCE)
import virtual_work as vw_ref  # noqa: E402

# --- the front door --------------------------------------------------------------------------------

def test_every_public_name_is_exported_and_documented():
    assert len(set(rrrt.__all__)) == len(rrrt.__all__)
    for name in rrrt.__all__:
        obj = getattr(rrrt, name)
        if callable(obj):
            assert obj.__doc__ and obj.__doc__.strip(), f"{name} has no docstring"


#: Modules whose public functions do not have numpydoc sections yet (issue 23: after the design rewrite).
_NUMPYDOC_PENDING: tuple[str, ...] = ()
_NUMPYDOC = sorted(name for module, names in rrrt._EXPORTS.items() if not module.startswith(_NUMPYDOC_PENDING)
                   for name in names if inspect.isfunction(getattr(rrrt, name)))


@pytest.mark.parametrize("name", _NUMPYDOC)
def test_public_functions_have_numpydoc_sections_naming_every_parameter(name):
    # Parsed as the docs site parses them (griffe, mkdocstrings' numpy style).
    griffe = pytest.importorskip("griffe")
    function = inspect.unwrap(getattr(rrrt, name))
    sections = {s.kind.value: s.value for s in griffe.Docstring(function.__doc__, parser="numpy").parse()}
    assert {"parameters", "returns", "raises"} <= set(sections), f"{name}: sections {sorted(sections)}"
    documented = [n.strip() for p in sections["parameters"] for n in p.name.split(",")]
    assert documented == list(inspect.signature(function).parameters), f"{name} documents {documented}"


def test_version_is_single_sourced():
    assert rrrt.__version__ == importlib.metadata.version("rrrt")


def test_python_dash_m_is_the_rrrt_command():
    args = ["ik", "0", "0", "1", "--json"]
    module = subprocess.run([sys.executable, "-m", "rrrt_runtime", *args], capture_output=True, text=True,
                            timeout=60, cwd="/")
    script = subprocess.run([Path(sys.executable).with_name("rrrt"), *args], capture_output=True, text=True,
                            timeout=60, cwd="/")
    assert module.returncode == script.returncode == 0, module.stderr + script.stderr
    assert json.loads(module.stdout) == json.loads(script.stdout)


# --- layers ----------------------------------------------------------------------------------------

def _module_name(path):
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules():
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


@functools.cache
def _tree(path):
    """The syntax tree of a module's source, parsed once per process: the import tests read every module."""
    return ast.parse(path.read_text(), str(path))


def _imports(name, path, modules, typing=True):
    """The package modules that `name` imports explicitly (anywhere in its source; without `typing`,
    not those under `if TYPE_CHECKING:`, which the type checker alone reads)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    tree = _tree(path)
    checking = {id(inner) for node in ast.walk(tree) if isinstance(node, ast.If)
                and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"
                for statement in node.body for inner in ast.walk(statement)}
    for node in ast.walk(tree):
        if not typing and id(node) in checking:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            base = f"{base}.{node.module}" if node.level and node.module else (base if node.level else node.module)
            # `from . import x` imports the module x when there is one, else a name of the package
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in modules and t != name}
    return found


#: The layers, floor first: a module may import its own layer and the layers before it.
LAYERS = ("core", "compute", "model", "analysis", "design", "identify", "export", "present", "cli")
#: Modules at the package's top: the version is the floor, `python -m rrrt_runtime` runs the CLI; the
#: front door imports its names lazily (importlib), so it has no edge the graph could check.
TOP = {"rrrt_runtime._version": "core", "rrrt_runtime.__main__": "cli", "rrrt_runtime": "cli"}


def _layer(name):
    return TOP.get(name) or name.split(".")[1]


def test_each_layer_imports_only_the_layers_below_it():
    modules = _modules()
    assert {_layer(name) for name in modules} == set(LAYERS)  # every module is in a layer
    for name, path in modules.items():
        for imported in _imports(name, path, modules):
            assert LAYERS.index(_layer(imported)) <= LAYERS.index(_layer(name)), \
                f"{name} ({_layer(name)}) imports {imported} ({_layer(imported)}), a layer above it"


def test_no_module_imports_another_modules_private_names():
    """A name a module shares is public: `from .x import _name` reaches into x's insides."""
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ImportFrom) and node.level and node.module not in ("_version",):
                private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
                assert not private, f"{path.relative_to(ROOT)}:{node.lineno} imports {private} from {node.module}"


def test_the_library_never_imports_the_cli():
    modules = _modules()
    for name, path in modules.items():
        if not name.startswith("rrrt_runtime.cli") and name != "rrrt_runtime.__main__":
            cli = {m for m in _imports(name, path, modules) if m.startswith("rrrt_runtime.cli")}
            assert not cli, f"{name} imports {sorted(cli)}"


def test_no_import_circle():
    modules = _modules()
    # Annotations may name each other's types (objectives' Design, optimize's pieces): no import runs there.
    graph = {name: _imports(name, path, modules, typing=False) for name, path in modules.items()}
    state = {}

    def visit(node, stack):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                raise AssertionError("import circle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = "done"

    assert len(graph) > 20  # the walk sees the whole package
    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_the_import_graph_sees_known_edges():
    """The circle check is only as good as its graph: known imports must appear in it."""
    modules = _modules()
    assert "rrrt_runtime.model.kinematics" in _imports("rrrt_runtime.model.dynamics", modules["rrrt_runtime.model.dynamics"], modules)
    assert "rrrt_runtime.present.report" in _imports("rrrt_runtime.cli.demo", modules["rrrt_runtime.cli.demo"], modules)
    assert "rrrt_runtime.cli.common" in _imports("rrrt_runtime.cli.ik", modules["rrrt_runtime.cli.ik"], modules)


# --- inverse dynamics at one state ----------------------------------------------------------------

def test_output_fields_are_the_outputs():
    fields = [f for f in DynamicsOutputs.__dataclass_fields__]
    assert fields == list(OUTPUT_NAMES)


def test_inverse_dynamics_at_against_virtual_work(thesis_dynamics):
    # Table 3-1 as the reference's own parameters (slender rods are its documented default)
    vw_params = {"L1": 0.4, "L2": 0.1, "L3": 0.8, "R": 0.4, "r": 0.1, "m": [2.0, 0.5, 2.0], "mp": 3.0}
    rng = np.random.default_rng(7)
    for _ in range(5):
        p = np.array([0.15, -0.1, 1.0]) + rng.uniform(-0.05, 0.05, 3)
        pd, pdd = rng.normal(size=3), rng.normal(size=3)
        state = rrrt.inverse_dynamics_at(thesis_dynamics, p, pd, pdd)
        ref = vw_ref.inverse_dynamics(vw_params, p, pd, pdd)
        scale = np.abs(ref["tau"]).max()
        assert np.abs(state.tau - ref["tau"]).max() <= 1e-9 * scale
        np.testing.assert_array_equal(state.p, p)
        assert state.f.shape == (3, 5, 3) and state.q.shape == (3, 5)


def test_inverse_dynamics_at_is_the_trajectory_result_at_one_sample(thesis_dynamics):
    tr = rrrt.circle(samples=9)
    res = rrrt.inverse_dynamics(thesis_dynamics, tr)
    for i in (0, 4):
        state = rrrt.inverse_dynamics_at(thesis_dynamics, tr.p[i], tr.pd[i], tr.pdd[i])
        for name in OUTPUT_NAMES:
            np.testing.assert_allclose(getattr(state, name), getattr(res, name)[i], rtol=1e-13, atol=1e-13)


def test_results_are_read_only(thesis_dynamics):
    state = rrrt.inverse_dynamics_at(thesis_dynamics, [0.2, 0, 1], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError):
        state.tau[0] = 1.0


def test_inverse_dynamics_at_refuses_an_unreachable_state(thesis_dynamics):
    with pytest.raises(rrrt.UnreachableError, match="the state p = "):
        rrrt.inverse_dynamics_at(thesis_dynamics, [0, 0, 5], [0, 0, 0], [0, 0, 0])


# --- the README's example --------------------------------------------------------------------------

def test_readme_python_example_runs():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["optimum"].energy < namespace["result"].energies()["positive"]


def _shell_examples(page):
    """The `$ rrrt ...` lines of a page's code blocks, as argument lists (comments dropped)."""
    return [shlex.split(line[2:].split("#")[0])[1:] for line in (ROOT / page).read_text().splitlines()
            if line.startswith("$ rrrt ")]


@pytest.mark.parametrize("argv", [argv for page in ("README.md", "docs/getting-started.md")
                                  for argv in _shell_examples(page)], ids=" ".join)
def test_readme_and_getting_started_commands_run_as_written(argv, tmp_path):
    done = subprocess.run([Path(sys.executable).with_name("rrrt"), *argv], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() and "warning" not in done.stderr.lower(), done.stderr


def test_opti_example_finds_the_least_static_torque():
    """examples/casadi_functions.py's casadi.Opti problem: its optimum beats every point of a grid over
    the same disc."""
    best = runpy.run_path(str(ROOT / "examples" / "casadi_functions.py"))["best"]
    robot = rrrt.preset("thesis-dynamics")
    cost = lambda p: float(np.sum(rrrt.inverse_dynamics_at(robot, p, [0, 0, 0], [0, 0, 0]).tau ** 2))  # noqa: E731
    assert best[2] == pytest.approx(1.0) and np.hypot(*best[:2]) <= 0.3 + 1e-7
    grid = [(x, y, 1.0) for x in np.linspace(-0.3, 0.3, 13) for y in np.linspace(-0.3, 0.3, 13) if x * x + y * y <= 0.09]
    assert cost(best) <= min(cost(p) for p in grid) + 1e-9


def test_functions_are_the_runtimes_and_bind_the_robot(thesis_dynamics):
    unbound, bound = rrrt.functions(), rrrt.functions(thesis_dynamics)
    from rrrt_runtime.model import assembly as model
    from rrrt_runtime.model import dynamics

    assert unbound["inverse_dynamics"] is dynamics.inverse_dynamics_function()
    assert unbound["ik"] is model.robot_ik_above_base()  # the batch IK's: W+ only
    assert "params" in unbound["inverse_dynamics"].name_in() and "params" not in bound["inverse_dynamics"].name_in()
    state = ([0.15, -0.05, 1.0], [0.3, -0.2, 0.1], [1.0, 0.5, -2.0])
    expected = rrrt.inverse_dynamics_at(thesis_dynamics, *state)
    out = bound["inverse_dynamics"](p=state[0], pd=state[1], pdd=state[2], branch=rrrt.DEFAULT_BRANCH)
    for name in ("tau", "power", "wrench"):
        np.testing.assert_allclose(np.asarray(out[name]).reshape(getattr(expected, name).shape),
                                   getattr(expected, name), rtol=1e-12, atol=1e-12)
    # differentiable with respect to the design: dτ/dL3_1 by CasADi (the slender-rod COMs and
    # inertias follow the lengths through parameter_vector) against a central difference
    geom = ca.SX.sym("geom", len(GEOMETRY))
    tau = unbound["inverse_dynamics"](p=state[0], pd=state[1], pdd=state[2],
                                      params=rrrt.parameter_vector(thesis_dynamics, geom), branch=rrrt.DEFAULT_BRANCH)["tau"]
    d = ca.Function("d", [geom], [ca.jacobian(tau, geom[GEOMETRY.index("L3_1")])])(thesis_dynamics.geometry.vector())
    h = 1e-6
    plus = rrrt.inverse_dynamics_at(thesis_dynamics.with_geometry(L3=(0.8 + h, 0.8, 0.8)), *state).tau
    minus = rrrt.inverse_dynamics_at(thesis_dynamics.with_geometry(L3=(0.8 - h, 0.8, 0.8)), *state).tau
    np.testing.assert_allclose(np.asarray(d).ravel(), (plus - minus) / (2 * h), rtol=1e-6, atol=1e-6)
