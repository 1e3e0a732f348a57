r"""Exact polynomials in sin q_k, cos q_k: the fast arithmetic behind :func:`~robot_dynamics.symbolic.derive`.

Every quantity of a DH chain (transforms, COM positions, Jacobians, D, the Christoffel symbols,
g, τ) is a polynomial with rational coefficients in

* s_k = sin q_k and c_k = cos q_k of each revolute joint, q_k of each prismatic joint,
* qd_k, qdd_k and sign(qd_k) (for τ),
* the model file's parameters, and
* "atoms": s_a = sin a and c_a = cos a of every constant DH angle a whose sine is not rational
  (θ = 0.3, α = π/4 ...), and every field value that is not a polynomial over the rationals in the
  parameters (``mass: "1/m"``, ``a: "sqrt(l)"``): each is one more variable, put back at the end.

:class:`TrigRing` keeps such a polynomial in the canonical form of
:func:`~robot_dynamics.symbolic.simplify.trig_normal_form` (no s_k above the first power: s_k² is
replaced by 1 − c_k² after every product), so the arithmetic is exact, two quantities are equal iff
their polynomials are, and ``p == 0`` is an exact zero test. It works on SymPy's sparse
polynomials (:mod:`sympy.polys.rings`: dictionaries of exponent tuples), which are two orders of
magnitude faster than expanding and re-simplifying SymPy expressions, the cost that made a 6-joint
derivation take minutes. ∂/∂q_k of a revolute joint is c_k ∂/∂s_k − s_k ∂/∂c_k.

Pure (SymPy); no rclpy.
"""
from __future__ import annotations

from math import comb

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.rings import ring


class TrigRing:
    """The polynomial ring of one derivation (module docstring).

    Args:
        q: the joint symbols; ``revolute``: one bool per joint.
        extra: further plain variables (qd, qdd, sign(qd) stand-ins, parameter symbols).
        atom_angles: the constant angles given their own (s, c) pair.
        atom_values: {dummy symbol: expression} of non-polynomial field values.
    """

    def __init__(self, q, revolute, extra=(), atom_angles=(), atom_values=None):
        self.q = tuple(q)
        self.revolute = tuple(revolute)
        self.sin_sym, self.cos_sym, self.expr_of = {}, {}, {}
        gens = []
        for qk, rev in zip(self.q, self.revolute):
            if rev:
                s, c = sp.Dummy(f's_{qk}'), sp.Dummy(f'c_{qk}')
                self.sin_sym[qk], self.cos_sym[qk] = s, c
                self.expr_of[s], self.expr_of[c] = sp.sin(qk), sp.cos(qk)
                gens += [s, c]
            else:
                gens.append(qk)
        self.atom_angles = list(atom_angles)
        for i, a in enumerate(self.atom_angles):
            s, c = sp.Dummy(f's_angle{i}'), sp.Dummy(f'c_angle{i}')
            self.sin_sym[a], self.cos_sym[a] = s, c
            self.expr_of[s], self.expr_of[c] = sp.sin(a), sp.cos(a)
            gens += [s, c]
        self.atom_values = dict(atom_values or {})
        self.expr_of.update(self.atom_values)
        gens += [g for g in extra if g not in gens] + [d for d in self.atom_values if d not in gens]
        self.gens = gens
        self.R, *self._g = ring(gens, QQ)
        self._index = {g: i for i, g in enumerate(gens)}
        # (index of s, index of c) pairs for the reduction s^2 -> 1 - c^2
        self._pairs = [(self._index[self.sin_sym[k]], self._index[self.cos_sym[k]]) for k in self.sin_sym]
        self._sidx = [p[0] for p in self._pairs]
        self.zero, self.one = self.R.zero, self.R.one

    # --- building --------------------------------------------------------------------------------

    def gen(self, symbol):
        return self._g[self._index[symbol]]

    def sin(self, key):
        return self.gen(self.sin_sym[key])

    def cos(self, key):
        return self.gen(self.cos_sym[key])

    def from_expr(self, expr):
        """A polynomial from a SymPy expression in the ring's plain variables (ValueError if it is not
        one: rational coefficients, no functions)."""
        expr = sp.sympify(expr)
        if expr.is_Rational:
            return self.R(QQ(int(expr.p), int(expr.q)))
        return self.R.from_expr(expr)

    # --- arithmetic ------------------------------------------------------------------------------

    def reduce(self, p):
        """p with every s² replaced by 1 − c² (the canonical form)."""
        sidx = self._sidx
        if not any(m[i] >= 2 for m in p for i in sidx):
            return p
        out = {}
        for m, coeff in p.items():
            if not any(m[i] >= 2 for i in sidx):
                out[m] = out.get(m, 0) + coeff
                continue
            terms = {tuple(m): coeff}
            for si, ci in self._pairs:
                e = m[si]
                if e < 2:
                    continue
                h = e // 2
                new = {}
                for mono, cf in terms.items():
                    base = list(mono)
                    base[si] = e % 2
                    for j in range(h + 1):
                        mm = list(base)
                        mm[ci] += 2 * j
                        mm = tuple(mm)
                        new[mm] = new.get(mm, 0) + cf * comb(h, j) * (-1) ** j
                terms = new
            for mono, cf in terms.items():
                out[mono] = out.get(mono, 0) + cf
        r = self.R.zero.copy()
        for mono, cf in out.items():
            if cf:
                r[mono] = cf
        return r

    def mul(self, a, b):
        if not a or not b:
            return self.zero
        return self.reduce(a * b)

    def diff(self, p, qk):
        """∂p/∂q_k."""
        if not p:
            return self.zero
        if qk in self.sin_sym:
            s, c = self.sin(qk), self.cos(qk)
            return self.reduce(p.diff(s) * c - p.diff(c) * s)
        return p.diff(self.gen(qk))

    def matmul(self, A, B):
        """Product of two matrices given as lists of rows of polynomials."""
        n, m, k = len(A), len(B[0]), len(B)
        out = []
        for i in range(n):
            row = []
            for j in range(m):
                acc = self.zero
                for t in range(k):
                    if A[i][t] and B[t][j]:
                        acc = acc + A[i][t] * B[t][j]
                row.append(self.reduce(acc))
            out.append(row)
        return out

    # --- back to SymPy ---------------------------------------------------------------------------

    def to_expr(self, p):
        """The SymPy expression of p, with sin/cos and the atoms put back."""
        if not p:
            return sp.Integer(0)
        values = [self.expr_of.get(g, g) for g in self.gens]
        terms = []
        for mono, coeff in p.items():
            factors = [sp.Rational(int(coeff.numerator), int(coeff.denominator))]
            for v, e in zip(values, mono):
                if e:
                    factors.append(v ** e if e > 1 else v)
            terms.append(sp.Mul(*factors))
        return sp.Add(*terms)

    def to_matrix(self, rows):
        return sp.Matrix([[self.to_expr(p) for p in row] for row in rows])
