"""Fast evaluation of a CasADi Function over many samples.

Generate, build and load are separate steps (as PyBaMM does): CasADi writes C for the Function,
a small driver loops over the samples with OpenMP, a C compiler builds a shared library into a
cache directory, and ctypes calls it on NumPy arrays without copies. Whenever no library can be
had, CasADi's own threaded map (the interpreter, slower) is used instead, with one warning per
process on the "rrrt.batch" logger (a single line on stderr when logging is not configured).

Environment:

- RRRT_CACHE_DIR: the cache directory, an absolute path (``~`` is expanded), created if missing;
  default ``~/.cache/rrrt``. If it is empty, relative (it would depend on the working directory),
  a file, under a file, or cannot be created or written, a private temporary directory is used
  for the rest of the process (removed at exit), so evaluators are compiled again on every run.
- RRRT_THREADS: threads per batch, a whole number from 1 to MAX_THREADS; default: all CPUs.
  Anything else raises InputError when a batch runs.
- CC: the compiler command, split like shell words (e.g. ``ccache gcc``); unset or empty: gcc.
  One that is missing, or fails or hangs on ``--version`` (VERSION_TIMEOUT), is not used.

Cache entries are ``<function>-<key>.so`` with ``<function>-<key>.sum`` beside it (the library's
SHA-256, size and mtime). The key hashes the serialized Function, the driver, the compiler
command and the first line of its ``--version``, the flags, CasADi's version and the platform, so
a change to any of them builds a new entry. An entry is used only if its size matches the .sum
and so do its mtime or else its SHA-256 (a hit hashes nothing), and, once loaded, its embedded
``rrrt_signature()`` returns the key. A bad entry is rebuilt once. A build runs in a
``rrrt-build-*`` folder in the cache, limited to COMPILE_TIMEOUT, with -fopenmp and then, if that
fails, without it (single-threaded); the result is loaded and checked before it replaces the
entry atomically, so concurrent builders are safe. A failed build leaves
``<function>-<key>.failed`` (the compiler's output) so that later runs go straight to the
interpreter, until the key changes or the marker is removed (``clear_cache``). Build folders
older than STALE_BUILD_SECONDS, left by a killed process, are removed by the next build.
``cache_info`` and ``clear_cache`` serve the ``rrrt cache`` command.

The same cache, by the same rules, holds the compiled twins of Functions that NLPs differentiate
(``differentiable``: ``<function>_derivatives-<key>.so``) and whole compiled NLPs
(``compiled_library``, the motion planner's).
"""
import atexit
import ctypes
import hashlib
import logging
import os
import platform
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..core.errors import InputError, describe
from ..core.types import FloatArray
from ..core.progress import current
from . import kernel

OPENMP = "-fopenmp"
# -fno-semantic-interposition: CasADi's helpers (casadi_sq, ...) are global functions, which -fPIC
# would otherwise call through the PLT instead of inlining. -fopenmp-simd: kernel.py's `omp simd`
# loop also without OpenMP. -fno-trapping-math lets GCC turn selects into blends (FP exceptions are
# never read here); -ffp-contract=off rounds every product and sum as CasADi's own code does (no
# FMA), so that flags computed from them do not move.
CFLAGS = ("-O3", "-fPIC", "-shared", "-fno-semantic-interposition", OPENMP, "-fopenmp-simd", "-fno-math-errno",
          "-fno-trapping-math", "-ffp-contract=off")
#: In place of -O3 for `quick` batches of long straight-line code (tens of thousands of instructions),
#: where GCC's register allocation takes most of the time: measured on the 17 000-instruction design
#: kernel of L3, 20 s at -O3 and 5 s with these (still vectorised).
QUICK_OPTIMISATION = ("-O1", "-fira-region=one", "-fira-algorithm=priority")
#: (CPU flags needed, compiler flags): the first whose needs /proc/cpuinfo lists is used.
VECTOR_ISA = ((("avx512f", "avx512dq"), ("-mavx512f", "-mavx512dq", "-mprefer-vector-width=512")),
              (("avx2", "fma"), ("-mavx2", "-mfma")))
#: Fewer samples than this per thread cost more in thread start-up than they gain (default of
#: Batch's samples_per_thread, for functions of a microsecond or less a sample).
MIN_SAMPLES_PER_THREAD = 2000
#: Inputs of at most this many values in all are copied into one array before a call.
PACK_INPUTS = 4096
#: More threads than this in RRRT_THREADS is taken for a mistake.
MAX_THREADS = 1024
#: Seconds; the largest evaluator compiles in about 1 s on one core.
COMPILE_TIMEOUT = 120
VERSION_TIMEOUT = 10
#: Build folders older than this (well above COMPILE_TIMEOUT) belong to no running build.
STALE_BUILD_SECONDS = 600
BUILD_PREFIX = "rrrt-build-"
SIGNATURE_PREFIX = b"rrrt-signature:"
#: Files rrrt writes into the cache directory; `clear_cache` removes these and nothing else.
ENTRY = re.compile(r"(?P<name>\w+)-(?P<key>[0-9a-f]{20})\.(?P<kind>so|sum|failed)")
log = logging.getLogger("rrrt.batch")


class _Process:
    """What is worked out once per process: tests replace it to simulate a new run."""

    def __init__(self) -> None:
        self.warned: set[str] = set()
        self.compilers: dict[str, tuple[tuple[str, ...], str] | None] = {}  # CC value -> (argv, version line) or None
        self.locations: dict[str | None, tuple[Path | None, bool]] = {}  # RRRT_CACHE_DIR value -> (directory or None, is the fallback)
        self.private: Path | None = None
        self.differentiable: dict[int, tuple[ca.Function, ca.Function]] = {}  # id(Function) -> (Function, its compiled twin or the Function itself)


_process = _Process()


def _warn(topic: str, message: str) -> None:
    """Log `message` unless a warning on `topic` was already given in this process."""
    if topic not in _process.warned:
        _process.warned.add(topic)
        log.warning("rrrt: warning: %s", message)


def default_threads() -> int:
    """RRRT_THREADS, or the number of CPUs when it is unset; InputError unless 1..MAX_THREADS."""
    value = os.environ.get("RRRT_THREADS")
    if value is None:
        return _cpus()
    if re.fullmatch(r"\s*[0-9]+\s*", value) and 1 <= int(value) <= MAX_THREADS:
        return int(value)
    raise InputError(f"RRRT_THREADS must be a whole number of threads from 1 to {MAX_THREADS}, got {value!r}")


@cache
def _cpus() -> int:
    return os.cpu_count() or 1


def as_threads(value: object) -> int:
    """A thread count given to the API: a whole number from 1 to MAX_THREADS, else InputError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_THREADS:
        raise InputError(f"threads must be a whole number from 1 to {MAX_THREADS} (or None: all cores), "
                         f"got {describe(value)}")
    return int(value)


def cache_dir() -> Path | None:
    """The cache directory in use (see the module docstring); None if not even a temporary one can be made."""
    return _cache_location()[0]


def _cache_location() -> tuple[Path | None, bool]:
    value = os.environ.get("RRRT_CACHE_DIR")
    if value not in _process.locations:
        _process.locations[value] = _resolve_cache(value)
    return _process.locations[value]


def _resolve_cache(value: str | None) -> tuple[Path | None, bool]:
    path: Path | None = None
    problem: str | None
    if value is None:
        try:
            path = Path.home() / ".cache" / "rrrt"
        except RuntimeError:
            problem = "the home directory is unknown, so there is no default cache directory"
    elif not value:
        problem = "RRRT_CACHE_DIR is set but empty"
    else:
        try:
            path = Path(value).expanduser()
        except RuntimeError:  # ~user of an unknown user
            problem = f"RRRT_CACHE_DIR={value!r} names the home directory of an unknown user"
        else:
            if not path.is_absolute():
                path, problem = None, f"RRRT_CACHE_DIR={value!r} is a relative path"
    if path is not None:
        problem = _unusable(path, f"RRRT_CACHE_DIR={value}" if value else f"the default cache directory {path}")
        if problem is None:
            return path, False
    private = _private_cache()
    then = (f"compiled evaluators go to the private temporary cache {private} for this process and are compiled "
            "again on every run" if private else "no temporary directory can be made either, so batch evaluation "
                                                 "uses CasADi's interpreter (slower)")
    _warn("cache", f"{problem}; expected an absolute path to a writable directory; {then}")
    return private, True


def _unusable(path: Path, label: str) -> str | None:
    """Why `path` cannot hold the cache, or None if it can (it is created and written to)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        os.rmdir(tempfile.mkdtemp(prefix=BUILD_PREFIX, dir=path))
    except OSError as exc:
        existing = next(p for p in (path, *path.parents) if p.exists())
        if existing.is_dir():
            return f"{label} cannot be used ({exc.strerror or exc})"
        return f"{label} is a file" if existing == path else f"{label} is under the file {existing}"
    return None


def _private_cache() -> Path | None:
    if _process.private is None:
        try:
            _process.private = Path(tempfile.mkdtemp(prefix="rrrt-cache-"))
        except OSError:
            return None
        atexit.register(shutil.rmtree, _process.private, ignore_errors=True)
    return _process.private


class Batch:
    """Evaluate `function` sample by sample; inputs named in `shared` are the same for every sample.

    Batched inputs are arrays of shape (N, *input_shape); outputs come back as (N, *output_shape),
    with the matrix layout of the Function's outputs (rows, cols), squeezed for column vectors.
    An SX Function runs as kernel.py's vectorised loop, others (and all with `sequential`, for
    `scan`) through CasADi's C and batch_driver.c. A batch uses up to RRRT_THREADS threads, each
    with at least `samples_per_thread` samples. `quick`: a large function compiled at
    QUICK_OPTIMISATION with the vector loop alone (kernel.source without `scalar`). A build is a phase
    of core.progress.current().

    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 2)
    >>> Batch(ca.Function("f", [x], [ca.sumsqr(x)]))(np.ones((4, 2)))[0].shape
    (4,)
    """

    def __init__(self, function: ca.Function, shared: Collection[str] = (), sequential: bool = False,
                 samples_per_thread: int = MIN_SAMPLES_PER_THREAD, quick: bool = False) -> None:
        self.function = function
        self.samples_per_thread = samples_per_thread
        self.shared = tuple(function.name_in(i) in shared for i in range(function.n_in()))
        self._in_sizes = [function.numel_in(i) for i in range(function.n_in())]
        self._in_shapes = [function.size_in(i) for i in range(function.n_in())]
        self._out_shapes = [function.size_out(i) for i in range(function.n_out())]
        self._out_sizes = [r * c for r, c in self._out_shapes]
        #: Output values per sample (all outputs).
        self.out_size = sum(self._out_sizes)
        # scan() needs the per-sample driver; kernel.py's loop runs the samples in parallel.
        self._lib = _build(function, self.shared, vectorise=not sequential, quick=quick)
        # The strides never change: built once, as ctypes arrays (a call costs microseconds as it is).
        self._in_stride = (ctypes.c_long * len(self.shared))(*[0 if s else n for s, n in zip(self.shared,
                                                                                           self._in_sizes)])
        self._out_stride = (ctypes.c_long * len(self._out_sizes))(*self._out_sizes)
        self._in_total = sum(self._in_sizes)

    def __call__(self, *args: ArrayLike, threads: int | None = None, out: FloatArray | None = None
                 ) -> tuple[FloatArray, ...]:
        """The outputs at the samples. out: a float64 array of at least n * out_size values to write them
        into (e.g. the last one's, so that chunks of a long run reuse one buffer; the outputs are then
        views of it, overwritten by the next call), sharing no memory with the inputs; default a new one."""
        arrays, n = self._inputs(args)
        # One buffer for every output, each a contiguous (n, size) block of it.
        if out is None:
            buffer = np.empty(n * self.out_size)
        elif not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.flags.c_contiguous
                  and out.flags.writeable and out.size >= n * self.out_size):
            got = (f"a {'read-only ' if not out.flags.writeable else ''}{out.dtype} array of shape {out.shape}"
                   f"{'' if out.flags.c_contiguous else ' (not contiguous)'}" if isinstance(out, np.ndarray)
                   else describe(out))
            raise InputError(f"out must be a writeable C-contiguous float64 array of at least {n * self.out_size} "
                             f"values ({self.out_size} per sample), got {got}")
        elif any(np.may_share_memory(out, a) for a in arrays):
            raise InputError("out must not share memory with the inputs: they would be overwritten as they are read")
        else:
            buffer = out.reshape(-1)[:n * self.out_size]
        outs, offset = [], 0
        for size in self._out_sizes:
            outs.append(buffer[offset:offset + n * size].reshape(n, size))
            offset += n * size
        threads = self.threads(n, threads)
        if n:
            if self._lib is not None:
                self._run_compiled(arrays, buffer, outs, n, threads)
            else:
                self._run_casadi(arrays, outs, n, threads)
        return tuple(_shape(o, rc) for o, rc in zip(outs, self._out_shapes))

    def threads(self, n: int, threads: int | None = None) -> int:
        """The threads a batch of n samples runs on: `threads` (default RRRT_THREADS), each with at
        least samples_per_thread samples."""
        return max(1, min(default_threads() if threads is None else as_threads(threads), n // self.samples_per_thread))

    @property
    def compiled_loop(self) -> tuple[int | None, ctypes.Array[ctypes.c_long], ctypes.Array[ctypes.c_long]] | None:
        """(the address of the compiled rrrt_batch(in, in_stride, out, out_stride, n, threads), in_stride,
        out_stride (ctypes arrays: values per sample, 0 for shared inputs)), for C that calls it
        directly on buffers laid out as __call__ lays them (matrices column-major); None if interpreted."""
        if self._lib is None:
            return None
        return ctypes.cast(self._lib.rrrt_batch, ctypes.c_void_p).value, self._in_stride, self._out_stride

    def scan(self, *args: ArrayLike) -> tuple[FloatArray, ...]:
        """The samples in order, each one's input 0 the output 0 of the sample before (same size); input 0
        (shared) is the first sample's. Outputs as __call__'s; needs `sequential` (at construction)."""
        arrays, n = self._inputs(args)
        outs = [np.empty((n, size)) for size in self._out_sizes]
        if n and self._lib is not None:
            in_ptr = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
            out_ptr = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
            if self._lib.rrrt_scan(in_ptr, self._in_stride, out_ptr, self._out_stride, ctypes.c_long(n)):
                raise RuntimeError(f"{self.function.name()} failed on some sample")
        elif n:
            accumulated = self._vectors().mapaccum(n)
            results = accumulated.call([a.reshape(-1, 1) if j == 0 else np.tile(a.reshape(-1, 1), n) if s else a.T
                                        for j, (a, s) in enumerate(zip(arrays, self.shared))])
            for o, r in zip(outs, results):
                o[:] = np.asarray(r).T
        return tuple(_shape(o, rc) for o, rc in zip(outs, self._out_shapes))

    def _inputs(self, args: Sequence[ArrayLike]) -> tuple[list[FloatArray], int]:
        if len(args) != len(self._in_sizes):
            raise TypeError(f"{self.function.name()} takes {len(self._in_sizes)} inputs, got {len(args)}")
        n = None
        arrays = []
        for i, (a, size, shared, (r, c)) in enumerate(zip(args, self._in_sizes, self.shared, self._in_shapes)):
            a = np.asarray(a, dtype=float)
            if shared:
                # Matrices are column-major in CasADi.
                a = np.ascontiguousarray(a.reshape(r, c).T.reshape(size)) if c > 1 else a.reshape(size)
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

    def _run_compiled(self, arrays: list[FloatArray], buffer: FloatArray, outs: list[FloatArray], n: int,
                      threads: int) -> None:
        if n * self._in_total <= PACK_INPUTS:  # one address to look up (a microsecond each), not one per input
            packed = np.concatenate([a.reshape(-1) for a in arrays])
            addresses, address = [], packed.ctypes.data
            for a in arrays:
                addresses.append(address)
                address += 8 * a.size
            in_ptr = (ctypes.c_void_p * len(arrays))(*addresses)
        else:
            in_ptr = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
        out_ptr = (ctypes.c_void_p * len(outs))(*_offsets(buffer.ctypes.data, self._out_sizes, n))
        assert self._lib is not None  # __call__ runs the compiled loop only when there is one
        if self._lib.rrrt_batch(in_ptr, self._in_stride, out_ptr, self._out_stride, ctypes.c_long(n),
                                ctypes.c_int(threads)):
            raise RuntimeError(f"{self.function.name()} failed on some sample")

    def _vectors(self) -> ca.Function:
        """The Function with vectors in and out, so that a map's column-per-sample layout fits every input."""
        f = self.function
        xs = [ca.MX.sym(f.name_in(i), f.numel_in(i)) for i in range(f.n_in())]
        ys = f.call([ca.reshape(x, f.size_in(i)) for i, x in enumerate(xs)])
        return ca.Function(f.name(), xs, [ca.vec(y) for y in ys])

    def _run_casadi(self, arrays: list[FloatArray], outs: list[FloatArray], n: int, threads: int) -> None:
        mapped = self._vectors().map(n, "thread", threads)
        results = mapped.call([a.reshape(-1, 1) if s else a.T for a, s in zip(arrays, self.shared)])
        for o, r in zip(outs, results):
            o[:] = np.asarray(r).T


def _offsets(base: int, sizes: Sequence[int], n: int) -> list[int]:
    """Addresses of the outputs in one buffer at `base`: each n * size doubles after the last."""
    out, address = [], base
    for size in sizes:
        out.append(address)
        address += 8 * n * size
    return out


def _shape(flat: FloatArray, rc: tuple[int, int]) -> FloatArray:
    r, c = rc
    n = flat.shape[0]
    if c == 1:
        return flat.reshape(n) if r == 1 else flat
    return flat.reshape(n, c, r).transpose(0, 2, 1)


def _write_source(payload: tuple[ca.Function, Sequence[bool], bool, bool], key: str, folder: Path
                  ) -> tuple[tuple[str, ...], ...]:
    """Write `<name>.c` into `folder`, signed with `key`: the vectorised loop of kernel.source, or
    else CasADi's C for the function and the per-sample driver; the flag sets to try, in turn."""
    function, shared, vectorise, quick = payload
    name = function.name()
    vectorised = kernel.source(function, shared, key, scalar=not quick) if vectorise else None
    if vectorised is not None:
        (folder / f"{name}.c").write_text(vectorised)
        flags = _cflags(quick) + kernel.CFLAGS
    else:
        _generate(name, [function], folder)
        with open(folder / f"{name}.c", "a") as f:
            f.write(f"\n#define RRRT_FN {name}\n#define RRRT_N_IN {function.n_in()}\n"
                    f"#define RRRT_N_OUT {function.n_out()}\n#define RRRT_SIGNATURE \"{key}\"\n{_driver()}")
        flags = _cflags(quick)
    return flags, tuple(f for f in flags if f != OPENMP)


def _generate(name: str, functions: Sequence[ca.Function], folder: Path) -> None:
    """CasADi's C for `functions` as `<name>.c` in `folder`."""
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for function in functions:
        gen.add(function)
    gen.generate(f"{folder}{os.sep}")


@cache
def _driver() -> str:
    return resources.files(__package__).joinpath("batch_driver.c").read_text()


@cache
def _kernel_source() -> str:
    return resources.files(__package__).joinpath("kernel.py").read_text()


@cache
def _cflags(quick: bool = False) -> tuple[str, ...]:
    """CFLAGS (-O3 replaced by QUICK_OPTIMISATION if `quick`) and the widest vector instructions this CPU
    has that GCC's libmvec variants use (read from /proc/cpuinfo, so that the flags, hence the cache
    key, say what the library needs)."""
    try:
        with open("/proc/cpuinfo") as f:
            words = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        words = []
    base = QUICK_OPTIMISATION + tuple(f for f in CFLAGS if f != "-O3") if quick else CFLAGS
    return base + next((isa for need, isa in VECTOR_ISA if set(need) <= set(words)), ())


def _open_batch(path: Path, key: str, payload: object) -> ctypes.CDLL | None:
    """The batch library at `path` if it loads and carries the signature of `key`, else None."""
    lib = _signed(path, key, "rrrt_batch")
    if lib is not None:
        lib.rrrt_batch.restype = ctypes.c_int
    return lib


@dataclass(frozen=True)
class _Target:
    """A kind of library the cache builds from a payload (a Function, say): how its C is written
    (write(payload, key, folder) writes `<entry>.c`, signed with the key, and returns the flag sets
    to try in turn), how it is loaded (load(path, key, payload) -> object or None), what is used
    where no library can be had, and what a build with a later flag set loses."""

    write: Callable[[Any, str, Path], tuple[tuple[str, ...], ...]]
    load: Callable[[Path, str, Any], Any]
    fallback: str
    degraded: str = ""


#: Batch evaluators: a vectorised loop or the Function and the OpenMP driver, with OpenMP and then without.
BATCH = _Target(_write_source, _open_batch, "batch evaluation uses CasADi's interpreter (slower)",
                f"cannot compile with {OPENMP}; compiled batch evaluation runs single-threaded")


#: -O0: the dynamics' derivative functions (0.8 MB of C) compile about five times faster than at -O1,
#: and the design NLP then solves about 1.4 times slower, still about three times faster than interpreted.
DERIVATIVE_CFLAGS = ("-O0", "-fPIC", "-shared", "-fno-math-errno")


def _write_derivatives(function: ca.Function, key: str, folder: Path) -> tuple[tuple[str, ...], ...]:
    """`<name>_derivatives.c`: `function` with the derivatives an NLP asks of it (forward, reverse and
    forward-over-reverse, one direction each; CasADi repeats them for more), signed with `key`."""
    name = function.name() + DERIVATIVES_SUFFIX
    _generate(name, [function, function.forward(1), function.reverse(1), function.reverse(1).forward(1)], folder)
    _sign(folder / f"{name}.c", key)
    return (DERIVATIVE_CFLAGS,)


def _sign(source: Path, key: str) -> None:
    """Append `rrrt_signature()`, which returns the key, to the C file `source`."""
    with open(source, "a") as f:
        f.write(f'\nconst char *rrrt_signature(void) {{ return "{SIGNATURE_PREFIX.decode()}{key}"; }}\n')


def _load_derivatives(path: Path, key: str, function: ca.Function) -> ca.Function | None:
    """The compiled `function` with its derivatives (casadi.external) if the library at `path` is signed for `key`."""
    if _signed(path, key) is None:
        return None
    try:
        return ca.external(function.name(), str(path))
    except RuntimeError:
        return None


#: Compiled twins of Functions for NLPs: CasADi's derivative functions come from the library.
DERIVATIVES = _Target(_write_derivatives, _load_derivatives, "NLPs differentiate in CasADi's interpreter (slower)")
DERIVATIVES_SUFFIX = "_derivatives"


def differentiable(function: ca.Function) -> ca.Function:
    """`function` compiled with its derivatives, for symbolic use in an NLP (map it, differentiate it:
    CasADi calls the compiled derivatives); `function` itself where no library can be had (warned).

    The library depends on the Function alone, not on the problem it serves, so one compile serves
    every design problem and plan that uses it.
    """
    entry = _process.differentiable.get(id(function))
    if entry is None:
        built = _build_entry(function.name() + DERIVATIVES_SUFFIX, (function.serialize(), *DERIVATIVE_CFLAGS),
                             DERIVATIVES, function)
        entry = _process.differentiable[id(function)] = (function, built or function)
    return entry[1]


def _key(source: Sequence[str], compiler: tuple[Sequence[str], str]) -> str:
    """What the library must be rebuilt for: `source` (strings that determine its C and flags, such as a
    serialized Function, cheaper than the C), the compiler, CasADi's version, the platform."""
    argv, version = compiler
    parts = (*source, *argv, version, ca.__version__, sys.platform, platform.machine())  # type: ignore[attr-defined]  # casadi's stubs omit it
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def _run(argv: Sequence[str], timeout: float, cwd: Path | None = None) -> tuple[int, str]:
    """(exit status, output) of `argv`; the whole process group is killed on a timeout (gcc runs cc1, as, ld)."""
    with subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, errors="replace", start_new_session=True) as proc:
        try:
            out, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            raise
    return proc.returncode, out


def _compiler() -> tuple[tuple[str, ...], str] | None:
    """(argv, first line of `--version`) for $CC, probed once per process; None (warned) if it is unusable."""
    value = os.environ.get("CC", "").strip() or "gcc"
    if value not in _process.compilers:
        _process.compilers[value] = _probe(value)
    return _process.compilers[value]


def _probe(value: str) -> tuple[tuple[str, ...], str] | None:
    try:
        argv = shlex.split(value)
        status, out = _run([*argv, "--version"], VERSION_TIMEOUT)
        version = out.strip().splitlines()[0] if out.strip() else ""
        problem = None if status == 0 and version else f"`{value} --version` exited with status {status}{_last_line(out)}"
    except ValueError as exc:
        problem = f"it cannot be split into words ({exc})"
    except OSError as exc:
        problem = f"it cannot be run ({exc.strerror or exc})"
    except subprocess.TimeoutExpired:
        problem = f"`{value} --version` did not finish within {VERSION_TIMEOUT} s"
    if problem is None:
        return tuple(argv), version
    _warn("compiler", f"C compiler CC={value!r} is not usable: {problem}; expected a C compiler such as gcc or clang; "
                      "batch evaluation uses CasADi's interpreter (slower)")
    return None


def _last_line(output: str) -> str:
    lines = output.strip().splitlines()
    return f": {lines[-1][:200]}" if lines else " and printed nothing"


def _build(function: ca.Function, shared: Sequence[bool], vectorise: bool = True, quick: bool = False
           ) -> ctypes.CDLL | None:
    """The loaded batch library for `function` from the cache, built if need be; None (warned) for the
    interpreter. Its key: the Function (serialized, cheaper than its C), which inputs are shared, the
    code generators (driver and kernel.py) and the flags (which say `quick`) with the vector instruction set."""
    source = (function.serialize(), str(shared), str(vectorise), _driver(), _kernel_source(), *_cflags(quick))
    return _build_entry(function.name(), source, BATCH, (function, shared, vectorise, quick))


def _build_entry(name: str, source: Sequence[str], target: _Target, payload: Any) -> Any:
    """The loaded entry `<name>-<key>.so` (key from `source`) from the cache, built by `target` from
    `payload` if need be (a phase of core.progress.current(): it takes seconds); None (warned) for the
    fallback."""
    compiler = _compiler()
    if compiler is None:
        return None
    cache = cache_dir()
    if cache is None:
        return None
    key = _key(source, compiler)
    lib_path = cache / f"{name}-{key}.so"
    lib = _load_entry(lib_path, key, target, payload)
    if lib is not None:
        return lib
    marker = lib_path.with_suffix(".failed")
    if marker.exists():
        _warn("compiler", f"{name} failed to compile on an earlier run (see {marker}; remove it or clear the cache "
                          f"to retry); {target.fallback}")
        return None
    with current().start(f"compiling {name} into {cache} (once)", unit=None):
        return _rebuild(compiler[0], payload, lib_path, key, target)


def _load_entry(lib_path: Path, key: str, target: _Target, payload: Any) -> Any:
    """The cached library at `lib_path` if it is intact and is the one for `key`, else None."""
    try:
        st = lib_path.stat()
        digest, size, mtime = lib_path.with_suffix(".sum").read_text().split()
        if st.st_size != int(size) or (st.st_mtime_ns != int(mtime) and _sha256(lib_path) != digest):
            return None
    except (OSError, ValueError):  # missing, unreadable or malformed: not a usable entry
        return None
    return target.load(lib_path, key, payload)


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _signed(path: Path, key: str, *symbols: str) -> ctypes.CDLL | None:
    """The library at `path` (ctypes) if it loads, carries the signature of `key` and defines `symbols`, else None."""
    # Idle OpenMP threads must not spin on a shared 2-core machine. libgomp reads this once, when the
    # first library built with -fopenmp loads it, here: none that the runtime loads otherwise links it.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    try:
        lib = ctypes.CDLL(str(path))
        signature = lib.rrrt_signature
        for symbol in symbols:  # ctypes resolves a symbol when it is looked up: AttributeError if missing
            getattr(lib, symbol)
    except (OSError, AttributeError):
        return None
    signature.restype = ctypes.c_char_p
    if signature() != SIGNATURE_PREFIX + key.encode():
        return None
    return lib


def _rebuild(argv: Sequence[str], payload: Any, lib_path: Path, key: str, target: _Target) -> Any:
    """Build `lib_path` from `payload` by `target` (its flag sets in turn); None and a .failed marker on failure."""
    cache, name = lib_path.parent, lib_path.name.rsplit("-", 1)[0]
    _remove_stale_builds(cache)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=BUILD_PREFIX, dir=cache))
    except OSError as exc:
        _warn("cache", f"cannot build in the cache directory {cache} ({exc.strerror or exc}); {target.fallback}")
        return None
    try:
        failures: list[tuple[str, str, str]] = []
        for flags in target.write(payload, key, tmp):
            # Relative paths: the build folder's name must not end up in the library.
            command = [*argv, *flags, f"{name}.c", "-o", lib_path.name, "-lm"]
            problem, hung, output = _compile(command, tmp / lib_path.name)
            # Loaded from the build folder: a bad library once loaded from lib_path would shadow the new one.
            lib = target.load(tmp / lib_path.name, key, payload) if problem is None else None
            if lib is not None:
                if failures:
                    _warn("openmp", f"`{shlex.join(argv)}` {target.degraded} ({failures[0][1]})")
                try:
                    _publish(tmp / lib_path.name, lib_path)
                except OSError as exc:  # the library is loaded; only later runs lose it
                    _warn("cache", f"cannot store {lib_path.name} in the cache directory {cache} "
                                   f"({exc.strerror or exc}); it will be compiled again on the next run")
                    if isinstance(lib, Path):  # a path is only good once published
                        return None
                return lib_path if isinstance(lib, Path) else lib
            failures.append((shlex.join(command), problem or "it wrote no loadable library with the expected "
                                                                "signature", output))
            if hung:
                break  # a hanging compiler would only hang again
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    marker = lib_path.with_suffix(".failed")
    try:
        lib_path.unlink(missing_ok=True)  # a bad entry must not be checked again on every run
        # The first line is the summary cache_info() reports.
        marker.write_text(f"{failures[0][0]}: {failures[0][1]}\n" +
                          "".join(f"\n$ {command}\n{output}" for command, _, output in failures))
    except OSError:
        pass  # the warning below says what happened; only the retry on the next run is not avoided
    _warn("compiler", f"compiling {name} with `{shlex.join(argv)}` failed: {failures[0][1]} (details in {marker}); "
                      f"{target.fallback}")
    return None


def _compile(command: Sequence[str], library: Path) -> tuple[str | None, bool, str]:
    """(what went wrong in one line, or None if `library` was written; whether it hung; the compiler's output).

    Runs in the library's folder."""
    try:
        status, out = _run(command, COMPILE_TIMEOUT, cwd=library.parent)
    except OSError as exc:
        return f"it cannot be run ({exc.strerror or exc})", False, ""
    except subprocess.TimeoutExpired:
        return f"it did not finish within {COMPILE_TIMEOUT} s", True, ""
    if status:
        return f"it exited with status {status}{_last_line(out)}", False, out
    if not library.is_file():
        return "it exited with status 0 but wrote no library", False, out
    return None, False, out


def _publish(built: Path, lib_path: Path) -> None:
    """Move a checked library into the cache with its .sum; atomic renames, so readers never see half a file."""
    st = built.stat()
    summary = built.with_suffix(".sum")
    summary.write_text(f"{_sha256(built)} {st.st_size} {st.st_mtime_ns}\n")
    os.replace(built, lib_path)  # keeps the mtime recorded above
    os.replace(summary, lib_path.with_suffix(".sum"))


def _remove_stale_builds(cache: Path) -> None:
    cutoff = time.time() - STALE_BUILD_SECONDS
    for path in cache.glob(BUILD_PREFIX + "*"):
        try:
            if path.is_dir() and path.stat().st_mtime < cutoff:
                shutil.rmtree(path, ignore_errors=True)
        except OSError:
            pass  # removed meanwhile by another process


#: Flags of compiled_library: the derivatives of an NLP are long straight-line code, which -Og
#: compiles 2.5 times faster than -O1 and runs 15 % slower (-O0: 5 times faster, 3 times slower).
LIBRARY_CFLAGS = ("-Og", "-fPIC", "-shared", "-fno-math-errno")


def compiled_library(name: str, source: Sequence[str], write_source: Callable[[Path], None]) -> Path | None:
    """The path of a shared library `<name>-<key>.so` in the cache, built if need be (at LIBRARY_CFLAGS)
    from the C file `<name>.c` that `write_source(folder)` writes into `folder`, by the evaluators'
    rules (signed, checked, published atomically, a .failed marker after a failed build); None
    (warned) if no compiler or cache can be had or the build fails. `source`: strings that determine
    the C (e.g. a serialized Function). A build, which can take long, is a phase of
    core.progress.current()."""
    return _build_entry(name, (*source, *LIBRARY_CFLAGS), _LIBRARY, (name, write_source))


def _write_library(payload: tuple[str, Callable[[Path], None]], key: str, folder: Path) -> tuple[tuple[str, ...], ...]:
    name, write_source = payload
    write_source(folder)
    _sign(folder / f"{name}.c", key)
    return (LIBRARY_CFLAGS,)


def _library_path(path: Path, key: str, payload: object) -> Path | None:
    return path if _signed(path, key) is not None else None


_LIBRARY = _Target(_write_library, _library_path, "CasADi's interpreter is used instead (slower)")


def cache_info() -> dict[str, Any]:
    """The cache for `rrrt cache`: location, whether it is the private fallback, entries, failure markers, size.

    Entries are valid when their .sum matches (the whole file is hashed) and they embed the
    signature of the key in their name. Build folders are those of running or killed builds.
    """
    location, fallback = _cache_location()
    info: dict[str, Any] = {"location": None if location is None else str(location), "fallback": fallback,
            "entries": [], "failed": [], "builds": [], "total_size": 0}
    for path in _own_files(location):
        try:
            st = path.stat()
            size = st.st_size if path.is_file() else sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
            item = {"name": path.name, "size": size, "mtime": st.st_mtime}
            m = ENTRY.fullmatch(path.name)
            if m is None:
                info["builds"].append(item)
            elif m["kind"] == "so":
                info["entries"].append({**item, "valid": _intact(path, m["key"])})
            elif m["kind"] == "failed":
                lines = path.read_text(errors="replace").splitlines()
                info["failed"].append({**item, "reason": lines[0] if lines else ""})
        except FileNotFoundError:
            continue  # a build that has just finished, or another process clearing the cache
        info["total_size"] += size
    return info


def _intact(lib_path: Path, key: str) -> bool:
    try:
        digest, size, _ = lib_path.with_suffix(".sum").read_text().split()
        data = lib_path.read_bytes()
    except (OSError, ValueError):
        return False
    return (len(data) == int(size) and hashlib.sha256(data).hexdigest() == digest
            and SIGNATURE_PREFIX + key.encode() in data)


def clear_cache() -> int:
    """Remove what rrrt put in the cache directory (libraries, .sum, .failed, build folders); the number removed."""
    removed = 0
    for path in _own_files(cache_dir()):
        try:
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()
        except FileNotFoundError:
            continue  # removed meanwhile by another process
        removed += 1
    return removed


def _own_files(location: Path | None) -> list[Path]:
    if location is None or not location.is_dir():
        return []
    return sorted(p for p in location.iterdir()
                  if (ENTRY.fullmatch(p.name) and p.is_file())
                  or (p.name.startswith(BUILD_PREFIX) and p.is_dir() and not p.is_symlink()))
