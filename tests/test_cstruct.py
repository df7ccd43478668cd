"""ctypes mirrors read from C (compute/cstruct.py) against the C compiler's own layout."""
import ctypes
import shutil
import subprocess

import pytest

from rrrt_runtime.compute.cstruct import structure
from rrrt_runtime.design import design_kernel

SOURCE = """
typedef int (*callback)(const double **in, long n);
typedef struct {
    callback f;                 /* a function pointer */
    const double **in;
    long N;
    int a, b, c;                // several on a line
    const long *k, *r;
    double x;
    char *name;
    int last;
} sample;
"""


def test_layout_is_the_compilers(tmp_path):
    """offsetof and sizeof, as gcc lays the struct out, equal ctypes' offsets of the mirror."""
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    mirror = structure(SOURCE, "sample")
    names = [name for name, _ in mirror._fields_]
    assert names == ["f", "in", "N", "a", "b", "c", "k", "r", "x", "name", "last"]
    offsets = ", ".join(f"offsetof(sample, {name})" for name in names)
    (tmp_path / "s.c").write_text(f"#include <stddef.h>\n{SOURCE}\nlong layout[] = {{{offsets}, sizeof(sample)}};\n")
    subprocess.run(["gcc", "-shared", "-fPIC", "s.c", "-o", "s.so"], cwd=tmp_path, check=True)
    layout = (ctypes.c_long * (len(names) + 1)).in_dll(ctypes.CDLL(str(tmp_path / "s.so")), "layout")
    assert list(layout) == [getattr(mirror, name).offset for name in names] + [ctypes.sizeof(mirror)]


def test_the_design_struct_matches_its_library():
    """The design kernel's mirror has the size of design_solve.c's struct as compiled (when it can be)."""
    try:
        lib, _ = design_kernel._native()
    except design_kernel.InputError as exc:
        pytest.skip(str(exc))
    assert lib.rrrt_design_size() == ctypes.sizeof(design_kernel._Design)
    assert [name for name, _ in design_kernel._Design._fields_][:2] == ["kernel", "inputs"]


@pytest.mark.parametrize("source, message", [
    ("typedef struct { int a; } other;", "no `typedef struct"),
    ("typedef struct { float a; } sample;", "field 'a' of type 'float'; expected a pointer or one of int"),
    ("typedef struct { int a[3]; } sample;", "field 'a[3]'"),
])
def test_what_it_cannot_read_is_named(source, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        structure(source, "sample")
