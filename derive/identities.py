"""Trigonometric identities proved by polynomial reduction instead of `sp.simplify`.

After `expand_trig`, an expression in sines and cosines of symbols a is a rational function of
c_a = cos a and s_a = sin a. The binomials s_a² + c_a² − 1 are a Gröbner basis (their leading
terms s_a² are pairwise coprime), so the numerator's remainder modulo them is zero exactly when
the expression vanishes for every real value of the angles (where its denominator does not).
"""
import sympy as sp


def vanishes(expr):
    """True iff `expr` (in sin, cos, tan of sums of symbols) is identically zero."""
    expr = sp.expand_trig(expr.replace(sp.tan, lambda a: sp.sin(a) / sp.cos(a)))
    angles = sorted({f.args[0] for f in expr.atoms(sp.sin, sp.cos)}, key=sp.default_sort_key)
    if not all(a.is_Symbol for a in angles):
        raise ValueError(f"expand_trig left non-symbol angles in {angles}")
    cosines = [sp.Dummy(f"c_{a}") for a in angles]
    sines = [sp.Dummy(f"s_{a}") for a in angles]
    numerator = sp.expand(expr.xreplace({**{sp.cos(a): c for a, c in zip(angles, cosines)},
                                         **{sp.sin(a): s for a, s in zip(angles, sines)}}))
    if any(power.exp.is_negative for power in numerator.atoms(sp.Pow)):  # together() is the slow part
        numerator = sp.expand(sp.fraction(sp.together(numerator))[0])
    if numerator == 0 or not angles:  # most identities need no reduction
        return numerator == 0
    basis = [s**2 + c**2 - 1 for s, c in zip(sines, cosines)]
    return sp.reduced(numerator, basis, *sines, *cosines, order="lex")[1] == 0


def matrix_vanishes(mat):
    return all(vanishes(e) for e in mat)
