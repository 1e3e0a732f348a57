r"""Simplification helpers for the symbolic equations of motion.

* :func:`exact` turns a number of a DH file into an exact SymPy number: integers stay integers,
  angles that are multiples of π/4 or π/6 (to 1e-12 rad) become e.g. ``pi/2``, every other float becomes
  the exact rational of its shortest decimal form (``0.45`` → ``9/20``), so the derivation runs
  in exact arithmetic and cancellations are exact (no ``1e-17*sin(q2)`` residue). (Only multiples
  of π/4 and π/6 are recognised: their sines are SymPy numbers such as √2/2.)
* :func:`trig_normal_form` is a canonical form of a polynomial in sin q_k, cos q_k: expand every
  trigonometric function of a sum into single angles, then reduce modulo sin² + cos² = 1 (no
  sin q_k above the first power). Two expressions are equal iff their normal forms are, so
  :func:`is_zero` is exact for the expressions a DH chain produces.
* :func:`tidy` is the readable form printed with ``--simplify``: expand, ``trigsimp``
  (sin² + cos² = 1, products into sums of angles; only for sums of at most ``TIDY_MAX_TERMS``
  terms, its cost grows steeply), then ``factor_terms`` (common factors).
* :func:`for_display` prints rationals with a denominator above 12 as decimals (9/20 → 0.45)
  and keeps small fractions such as 1/2 exact.
"""
from __future__ import annotations

import math

import sympy as sp

# an angle within this of k*pi/12 is read as exactly k*pi/12
ANGLE_TOLERANCE = 1e-12
# rationals with a larger denominator are printed as decimals
MAX_DISPLAY_DENOMINATOR = 12


def exact(value, angle: bool = False) -> sp.Expr:
    """An exact SymPy number for a float read from a DH file (see the module docstring)."""
    x = float(value)
    if x == int(x) and abs(x) < 1e15:
        return sp.Integer(int(x))
    if angle:
        k = round(x * 12.0 / math.pi)
        if (k % 2 == 0 or k % 3 == 0) and abs(x - k * math.pi / 12.0) <= ANGLE_TOLERANCE:
            return sp.Rational(k, 12) * sp.pi
    return sp.Rational(repr(x))


def rationalize(expr: sp.Expr) -> sp.Expr:
    """Replace every Float in ``expr`` by the exact rational of its decimal form."""
    floats = expr.atoms(sp.Float)
    if not floats:
        return expr
    return expr.xreplace({f: sp.Rational(str(f)) for f in floats})


def trig_normal_form(expr, angles) -> sp.Expr:
    """Canonical form of ``expr`` as a polynomial in sin(a), cos(a) of the given angle symbols,
    with every power of sin(a) reduced below 2 using sin² = 1 − cos²."""
    expr = sp.expand(sp.expand_trig(sp.sympify(expr)))
    if expr == 0:
        return expr
    sins = [sp.Dummy(f's{k}') for k in range(len(angles))]
    coss = [sp.Dummy(f'c{k}') for k in range(len(angles))]
    forward = {}
    for a, s, c in zip(angles, sins, coss):
        forward[sp.sin(a)] = s
        forward[sp.cos(a)] = c
    poly_expr = expr.xreplace(forward)
    gens = [g for g in sins + coss if poly_expr.has(g)]
    if not gens:
        return expr
    try:
        poly = sp.Poly(poly_expr, *gens)
    except sp.PolynomialError:
        return expr           # not polynomial in sin/cos: leave it (never happens for a DH chain)
    index = {g: i for i, g in enumerate(gens)}
    result = []
    for monomial, coeff in poly.terms():
        term = coeff
        for s, c in zip(sins, coss):
            es = monomial[index[s]] if s in index else 0
            ec = monomial[index[c]] if c in index else 0
            term = term * s ** (es % 2) * (1 - c ** 2) ** (es // 2) * c ** ec
        result.append(term)
    reduced = sp.expand(sp.Add(*result))
    back = {}
    for a, s, c in zip(angles, sins, coss):
        back[s] = sp.sin(a)
        back[c] = sp.cos(a)
    return reduced.xreplace(back)


def is_zero(expr, angles) -> bool:
    """True if ``expr`` is identically zero (exact for polynomials in sin/cos of ``angles``)."""
    if expr == 0:
        return True
    return trig_normal_form(expr, angles) == 0


# trigsimp's cost grows steeply with the number of terms (a 52-term entry of the Puma 560 takes
# 5-10 s, the 6-joint arms have hundreds of such entries): longer sums only get their common factors
TIDY_MAX_TERMS = 12


def tidy(expr, max_terms=TIDY_MAX_TERMS) -> sp.Expr:
    """Readable simplified form: expand, trigsimp (sums of at most ``max_terms`` terms; None: any),
    then pull out common factors."""
    expr = sp.expand(expr)
    if expr == 0:
        return expr
    if max_terms is None or not expr.is_Add or len(expr.args) <= max_terms:
        expr = sp.trigsimp(expr)
    return sp.factor_terms(expr)


def for_display(expr) -> sp.Expr:
    """Rationals with a denominator above 12 become 15-digit decimals; the rest is unchanged."""
    expr = sp.sympify(expr)
    big = {r: sp.Float(r, 15) for r in expr.atoms(sp.Rational)
           if not r.is_Integer and r.q > MAX_DISPLAY_DENOMINATOR}
    return expr.xreplace(big) if big else expr
