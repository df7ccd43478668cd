"""Fast evaluation of a CasADi Function over many samples.

Generate, build and load are separate steps (as PyBaMM does): CasADi writes C for the Function,
a small driver loops over the samples with OpenMP, gcc builds a shared library cached under
$RRRT_CACHE_DIR (default ~/.cache/rrrt) by a hash of the source, and ctypes calls it on NumPy
arrays without copies. Without a working C compiler, CasADi's own threaded map is used instead.
"""
import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

CFLAGS = ("-O3", "-fPIC", "-shared", "-fopenmp", "-fno-math-errno")
#: Fewer samples than this per thread cost more in thread start-up than they gain.
MIN_SAMPLES_PER_THREAD = 2000
# Idle OpenMP threads must not spin on a shared 2-core machine; read when libgomp loads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
_DOUBLE_PP = ctypes.POINTER(ctypes.POINTER(ctypes.c_double))


def cache_dir():
    return Path(os.environ.get("RRRT_CACHE_DIR", Path.home() / ".cache" / "rrrt"))


def default_threads():
    return int(os.environ.get("RRRT_THREADS", os.cpu_count() or 1))


class Batch:
    """Evaluate `function` sample by sample; inputs named in `shared` are the same for every sample.

    Batched inputs are arrays of shape (N, *input_shape); outputs come back as (N, *output_shape),
    with the matrix layout of the Function's outputs (rows, cols), squeezed for column vectors.

    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 2)
    >>> Batch(ca.Function("f", [x], [ca.sumsqr(x)]))(np.ones((4, 2)))[0].shape
    (4,)
    """

    def __init__(self, function, shared=()):
        self.function = function
        self.shared = tuple(function.name_in(i) in shared for i in range(function.n_in()))
        self._in_sizes = [function.numel_in(i) for i in range(function.n_in())]
        self._out_shapes = [function.size_out(i) for i in range(function.n_out())]
        self._lib = _build(function)

    def __call__(self, *args, threads=None):
        arrays, n = self._inputs(args)
        outs = [np.empty((n, r * c)) for r, c in self._out_shapes]
        threads = max(1, min(threads or default_threads(), n // MIN_SAMPLES_PER_THREAD))
        if n:
            if self._lib is not None:
                self._run_compiled(arrays, outs, n, threads)
            else:
                self._run_casadi(arrays, outs, n, threads)
        return tuple(_shape(o, rc) for o, rc in zip(outs, self._out_shapes))

    def _inputs(self, args):
        if len(args) != len(self._in_sizes):
            raise TypeError(f"{self.function.name()} takes {len(self._in_sizes)} inputs, got {len(args)}")
        n = None
        arrays = []
        for i, (a, size, shared) in enumerate(zip(args, self._in_sizes, self.shared)):
            a = np.asarray(a, dtype=float)
            r, c = self.function.size_in(i)
            if shared:
                # Matrices are column-major in CasADi.
                a = np.ascontiguousarray(a.reshape(r, c).T.reshape(size))
            else:
                if a.size != (len(a) if a.ndim > 1 else a.size // size) * size or a.size % size:
                    raise ValueError(f"input {self.function.name_in(i)} needs {size} values per sample")
                a = a.reshape(len(a) if a.ndim > 1 else -1, size)
                if n is not None and a.shape[0] != n:
                    raise ValueError("batched inputs have different numbers of samples")
                n = a.shape[0]
                if c > 1:
                    a = a.reshape(n, r, c).transpose(0, 2, 1).reshape(n, size)
                a = np.ascontiguousarray(a)
            arrays.append(a)
        if n is None:
            raise ValueError("at least one input must be batched")
        return arrays, n

    def _run_compiled(self, arrays, outs, n, threads):
        in_ptr = (ctypes.POINTER(ctypes.c_double) * len(arrays))(
            *[a.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for a in arrays])
        out_ptr = (ctypes.POINTER(ctypes.c_double) * len(outs))(
            *[o.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for o in outs])
        in_stride = (ctypes.c_long * len(arrays))(*[0 if s else a.shape[1] for a, s in zip(arrays, self.shared)])
        out_stride = (ctypes.c_long * len(outs))(*[o.shape[1] for o in outs])
        if self._lib.rrrt_batch(in_ptr, in_stride, out_ptr, out_stride, ctypes.c_long(n), ctypes.c_int(threads)):
            raise RuntimeError(f"{self.function.name()} failed on some sample")

    def _run_casadi(self, arrays, outs, n, threads):
        f = self.function
        # Vectors in and out, so that the map's column-per-sample layout fits every input.
        xs = [ca.MX.sym(f.name_in(i), f.numel_in(i)) for i in range(f.n_in())]
        ys = f.call([ca.reshape(x, f.size_in(i)) for i, x in enumerate(xs)])
        mapped = ca.Function(f.name(), xs, [ca.vec(y) for y in ys]).map(n, "thread", threads)
        results = mapped.call([a.reshape(-1, 1) if s else a.T for a, s in zip(arrays, self.shared)])
        for o, r in zip(outs, results):
            o[:] = np.asarray(r).T


def _shape(flat, rc):
    r, c = rc
    n = flat.shape[0]
    if c == 1:
        return flat.reshape(n) if r == 1 else flat
    return flat.reshape(n, c, r).transpose(0, 2, 1)


def _source(function):
    name = function.name()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(function)
        gen.generate(tmp + os.sep)
        code = Path(tmp, f"{name}.c").read_text()
    driver = resources.files(__package__).joinpath("batch_driver.c").read_text()
    return (f"{code}\n#define RRRT_FN {name}\n#define RRRT_N_IN {function.n_in()}\n"
            f"#define RRRT_N_OUT {function.n_out()}\n{driver}")


def _build(function):
    """The loaded library for `function`, compiled once per distinct source; None without a compiler."""
    compiler = os.environ.get("CC", "gcc")
    if shutil.which(compiler) is None:
        _warn_fallback(f"no C compiler '{compiler}' found")
        return None
    source = _source(function)
    key = hashlib.sha256("\0".join((source, compiler, *CFLAGS, ca.__version__)).encode()).hexdigest()[:20]
    lib_path = cache_dir() / f"{function.name()}-{key}.so"
    if not lib_path.exists():
        lib_path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib_path.parent) as tmp:
            c_path = Path(tmp, f"{function.name()}.c")
            c_path.write_text(source)
            tmp_lib = Path(tmp, lib_path.name)
            proc = subprocess.run([compiler, *CFLAGS, str(c_path), "-o", str(tmp_lib), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                _warn_fallback(f"compiling {function.name()} failed:\n{proc.stderr[-2000:]}")
                return None
            os.replace(tmp_lib, lib_path)  # atomic: concurrent builders never see half a file
    lib = ctypes.CDLL(str(lib_path))
    lib.rrrt_batch.restype = ctypes.c_int
    return lib


def _warn_fallback(reason):
    warnings.warn(f"{reason}; using CasADi's interpreter (slower)", RuntimeWarning, stacklevel=3)
    print(f"rrrt: {reason}; batch evaluation falls back to CasADi's interpreter", file=sys.stderr)
