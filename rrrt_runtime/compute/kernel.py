"""C for a vectorised loop over the samples of a CasADi SX Function (used by batch.py).

CasADi's code generator writes one call per sample, through pointer arrays, which no compiler
vectorises. Here the Function's instructions become the body of one `#pragma omp simd` loop:
locals for the work slots, batched inputs and outputs at fixed strides (rows of (N, size)
arrays), shared inputs read once. GCC then evaluates 2, 4 or 8 samples per instruction, with the
math functions from glibc's libmvec (declared `omp declare simd` here, since glibc declares them
so only under -ffast-math). The arithmetic is the Function's own, operation for operation (no
reassociation, no contraction: see batch.CFLAGS), so comparisons and selects, hence every flag,
are those of CasADi's code; only libmvec's transcendentals may differ from libm's in the last
bits (glibc documents at most 4 ulp).

`source` returns None for a Function it cannot write this way (MX, or an operation missing from
_OPS); batch.py then uses CasADi's code generator and its per-sample driver.
"""
import math
import re
from collections.abc import Callable, Sequence

import casadi as ca

#: Flags for this C (batch.py adds them): sin and cos of one angle as separate calls, each with its
#: vector variant, not one sincos, which returns a complex double that no loop vectorises.
CFLAGS = ("-fno-builtin-sin", "-fno-builtin-cos")

# C for each operation: {0}, {1} are the operands. fmin/fmax are written out with C's
# NaN-ignoring semantics, which maxpd/minpd lack, so that they vectorise without -ffast-math.
_OPS = {
    ca.OP_ASSIGN: "{0}", ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}",
    ca.OP_DIV: "{0} / {1}", ca.OP_NEG: "-{0}", ca.OP_TWICE: "2. * {0}", ca.OP_SQ: "{0} * {0}",
    ca.OP_INV: "1. / {0}", ca.OP_SQRT: "sqrt({0})", ca.OP_FABS: "fabs({0})",
    ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})", ca.OP_POW: "pow({0}, {1})", ca.OP_CONSTPOW: "pow({0}, {1})",
    ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})", ca.OP_ASIN: "asin({0})",
    ca.OP_ACOS: "acos({0})", ca.OP_ATAN: "atan({0})", ca.OP_ATAN2: "atan2({0}, {1})",
    ca.OP_SINH: "sinh({0})", ca.OP_COSH: "cosh({0})", ca.OP_TANH: "tanh({0})",
    ca.OP_FLOOR: "floor({0})", ca.OP_CEIL: "ceil({0})", ca.OP_FMOD: "fmod({0}, {1})",
    # Comparisons and logic as double selects: integer and boolean temporaries of mixed widths
    # stop GCC's vectoriser.
    ca.OP_LT: "{0} < {1} ? 1. : 0.", ca.OP_LE: "{0} <= {1} ? 1. : 0.", ca.OP_EQ: "{0} == {1} ? 1. : 0.",
    ca.OP_NE: "{0} != {1} ? 1. : 0.", ca.OP_NOT: "{0} == 0. ? 1. : 0.",
    ca.OP_AND: "{0} != 0. ? ({1} != 0. ? 1. : 0.) : 0.", ca.OP_OR: "{0} != 0. ? 1. : ({1} != 0. ? 1. : 0.)",
    ca.OP_IF_ELSE_ZERO: "{0} != 0. ? {1} : 0.", ca.OP_COPYSIGN: "copysign({0}, {1})",
    ca.OP_SIGN: "{0} > 0. ? 1. : ({0} < 0. ? -1. : {0})",
    ca.OP_FMIN: "rrrt_fmin({0}, {1})", ca.OP_FMAX: "rrrt_fmax({0}, {1})",
}

_PRELUDE = """\
#include <math.h>
/* Vector variants of libm for `omp simd` loops: glibc's libmvec (acos..tanh since 2.35); `const`
 * since -fno-builtin-sin/cos (kernel.CFLAGS) takes away what GCC knows of them. */
#if defined(__x86_64__) && defined(__GLIBC__)
#pragma omp declare simd notinbranch
__attribute__((const)) double sin(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double cos(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double exp(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double log(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double pow(double, double);
#if __GLIBC_PREREQ(2, 35)
#pragma omp declare simd notinbranch
__attribute__((const)) double atan2(double, double);
#pragma omp declare simd notinbranch
__attribute__((const)) double tan(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double asin(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double acos(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double atan(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double sinh(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double cosh(double);
#pragma omp declare simd notinbranch
__attribute__((const)) double tanh(double);
#endif
#endif
static inline double rrrt_fmax(double x, double y) { return x >= y ? x : (y != y ? x : y); }
static inline double rrrt_fmin(double x, double y) { return x <= y ? x : (y != y ? x : y); }
"""


def _constant(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return f"{x.hex()}"  # exact


#: Batches of fewer samples than this run the scalar loop, whatever the function's block: the same
#: samples take the same path (and round alike) in every function, e.g. an output subset's and the whole's.
VECTOR_FROM = 64


def _block(doubles: int) -> int:
    """Samples per block: the block's inputs and outputs fit in 32 KiB (L1), 8 to 64 of them."""
    return max(8, min(64, 4096 // max(doubles, 1) // 8 * 8))


#: The libm functions the prelude gives vector variants (libmvec rounds them otherwise than libm): the
#: scalar loop calls them under other names without (asm labels), so that they stay libm's.
_VECTOR_MATH = ("sin", "cos", "exp", "log", "pow", "atan2", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh")
_VECTOR_CALL = re.compile(r"\b(" + "|".join(_VECTOR_MATH) + r")\(")


def _scalar_libm() -> str:
    return "".join(f"double rrrt_libm_{name}({'double, double' if name in ('pow', 'atan2') else 'double'})"
                   f' __asm__("{name}");\n' for name in _VECTOR_MATH)


def _body(f: ca.Function, operand: Callable[[int, int], str], result: Callable[[int, int], str],
          constant_input: Callable[[int], bool]) -> list[str] | None:
    """The instructions of `f` as C statements on locals w<slot>; operand(j, nz) and result(j, nz) are
    where input and output nonzeros live; constant_input(j) says whether input j is shared."""
    lines = []
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        if op == ca.OP_INPUT:
            (slot,), (j, nz) = f.instruction_output(k), f.instruction_input(k)
            lines.append(f"w{slot} = {f's{j}_{nz}' if constant_input(j) else operand(j, nz)};")
        elif op == ca.OP_OUTPUT:
            (slot,), (j, nz) = f.instruction_input(k), f.instruction_output(k)
            lines.append(f"{result(j, nz)} = w{slot};")
        elif op == ca.OP_CONST:
            lines.append(f"w{f.instruction_output(k)[0]} = {_constant(f.instruction_constant(k))};")
        elif op in _OPS:
            args = [f"w{a}" for a in f.instruction_input(k)]
            lines.append(f"w{f.instruction_output(k)[0]} = {_OPS[op].format(*args)};")
        else:
            return None
    slots = max([f.instruction_output(k)[0] for k in range(f.n_instructions())
                 if f.instruction_id(k) != ca.OP_OUTPUT] + [0]) + 1
    return [f"double {', '.join(f'w{s}' for s in range(slots))};"] + lines


def source(function: ca.Function, shared: Sequence[bool], signature: str, scalar: bool = True) -> str | None:
    """The C of `rrrt_batch` (batch_driver.c's interface) for an SX `function`, or None.

    shared: per input, whether it is the same for every sample (stride 0). Batches of VECTOR_FROM
    samples or more go in blocks of B (8 to 64): a block's batched inputs are copied into arrays of
    one value per sample (unit stride), the vectorised loop writes the outputs likewise, and they
    are copied out to the rows of the output arrays (GCC vectorises no strided stores of 5 or 15
    values per sample); a short last block is padded, so that every sample takes the vector path.
    Smaller batches (a single pose or state) run a scalar loop on libm, which rounds as CasADi's
    own C and hence as the standalone C export; without `scalar`, they take the vector path too
    (half the C to compile, for large functions that only ever see whole batches)."""
    if not function.is_a("SXFunction"):
        return None
    f = function
    sizes_in = [f.nnz_in(i) for i in range(f.n_in())]
    sizes_out = [f.nnz_out(i) for i in range(f.n_out())]
    if sizes_in != [f.numel_in(i) for i in range(f.n_in())] or sizes_out != [f.numel_out(i) for i in range(f.n_out())]:
        return None  # sparse inputs or outputs: Batch's arrays are dense
    batched = [j for j in range(f.n_in()) if not shared[j]]
    block = _block(sum(sizes_in[j] for j in batched) + sum(sizes_out))
    is_shared = shared.__getitem__
    vector = _body(f, lambda j, nz: f"x{j}[{nz * block} + b]", lambda j, nz: f"y{j}[{nz * block} + b]", is_shared)
    scalar_lines = _body(f, lambda j, nz: f"in{j}[i * {sizes_in[j]} + {nz}]",
                         lambda j, nz: f"out{j}[i * {sizes_out[j]} + {nz}]", is_shared) if scalar else []
    if vector is None or scalar_lines is None:  # both None or neither: the same instructions
        return None
    scalar_lines = [_VECTOR_CALL.sub(r"rrrt_libm_\1(", line) for line in scalar_lines]
    hoisted = sorted({f"  const double s{f.instruction_input(k)[0]}_{f.instruction_input(k)[1]} = "
                      f"in[{f.instruction_input(k)[0]}][{f.instruction_input(k)[1]}];"
                      for k in range(f.n_instructions())
                      if f.instruction_id(k) == ca.OP_INPUT and shared[f.instruction_input(k)[0]]})
    pointers = ([f"  const double *restrict in{j} = in[{j}];" for j in batched]
                + [f"  double *restrict out{j} = out[{j}];" for j in range(f.n_out())])
    arrays = ([f"    double x{j}[{sizes_in[j] * block}];" for j in batched]
              + [f"    double y{j}[{max(sizes_out[j], 1) * block}];" for j in range(f.n_out())])
    copy_in = [f"      for (int k = 0; k < {sizes_in[j]}; ++k) x{j}[k * B + b] = in{j}[src * {sizes_in[j]} + k];"
               for j in batched]
    copy_out = [f"      for (int k = 0; k < {sizes_out[j]}; ++k) out{j}[(i0 + b) * {sizes_out[j]} + k] = y{j}[k * B + b];"
                for j in range(f.n_out())]
    return (f"/* {f.name()}: {f.n_instructions()} instructions per sample, vectorised over the samples. */\n"
            + _PRELUDE + _scalar_libm()
            + f'const char *rrrt_signature(void) {{ return "rrrt-signature:{signature}"; }}\n\n'
            "int rrrt_batch(const double **in, const long *in_stride, double **out, const long *out_stride,\n"
            "               long n, int threads) {\n"
            "  (void)in_stride; (void)out_stride; /* rows of (N, size) arrays: the sizes are fixed here */\n"
            f"  enum {{ B = {block} }};\n"
            + "\n".join(pointers + hoisted) + "\n"
            + (f"  if (n < {VECTOR_FROM}) {{\n"
               "    for (long i = 0; i < n; ++i) {\n"
               + "\n".join("      " + line for line in scalar_lines) + "\n"
               "    }\n"
               "    return 0;\n"
               "  }\n" if scalar else "")
            + "#pragma omp parallel for schedule(static) num_threads(threads)\n"
            "  for (long i0 = 0; i0 < n; i0 += B) {\n"
            + "\n".join(arrays) + "\n"
            "    const long m = n - i0 < B ? n - i0 : B;\n"
            "    for (long b = 0; b < B; ++b) {\n"
            "      const long src = i0 + (b < m ? b : m - 1); /* a short block repeats its last sample */\n"
            + "\n".join(copy_in) + "\n"
            "    }\n"
            "#pragma omp simd\n"
            "    for (long b = 0; b < B; ++b) {\n"
            + "\n".join("      " + line for line in vector) + "\n"
            "    }\n"
            "    for (long b = 0; b < m; ++b) {\n"
            + "\n".join(copy_out) + "\n"
            "    }\n"
            "  }\n"
            "  return 0;\n"
            "}\n")
