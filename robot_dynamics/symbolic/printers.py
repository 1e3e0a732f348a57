r"""Printers for a :class:`~robot_dynamics.symbolic.derivation.Derivation`.

* :func:`to_text` — one ``name = expression`` line per term, SymPy syntax (the default output).
* :func:`to_latex` — the same lines in LaTeX: ``d_{22} = I_{2} + a_{c2}^{2} m_{2}``; q̇, q̈ print as
  ``\dot{q}_{k}``, ``\ddot{q}_{k}``; symmetric entries share a line (``d_{12} = d_{21} = ...``,
  ``c_{121} = c_{211} = ...``).
* :func:`to_python` — a self-contained Python module (math, NumPy for the arrays returned) with
  ``PARAMETERS`` and the functions
  ``mass_matrix(q)``, ``coriolis_matrix(q, qd)``, ``gravity_torque(q)``,
  ``inverse_dynamics(q, qd, qdd)`` (each also takes ``params``, a mapping overriding values). Each
  function computes its common subexpressions once (``sympy.cse``: sin q_k, cos q_k and the products
  the entries share), so it runs 10–20× faster than evaluating the expanded expressions
  (bench/bench_symbolic.py measures it).
* :func:`to_json` — one object: ``mass_matrix`` (n × n strings), ``coriolis_matrix`` (n × n),
  ``gravity_torque`` (n), ``christoffel`` (n × n × n: ``christoffel[i-1][j-1][k-1]`` is c_ijk),
  ``inverse_dynamics`` (n) and ``parameters`` (name → nominal value).
  Each string is SymPy syntax over ``q1..qn``, ``qd1..qdn``, ``qdd1..qddn`` and the parameter
  names; parse it with ``sympy.parse_expr(s, local_dict={name: sympy.Symbol(name) ...})``
  (a local dict, so that a name such as ``gamma`` stays a symbol).

Lines are terms of τ = D(q) q̈ + C(q, q̇) q̇ + g(q) (+ damping q̇ + friction sign q̇), with
d_ij = D[i, j], c_ijk the Christoffel symbols (C_kj = Σ_i c_ijk q̇_i), g_k = ∂P/∂q_k.
Numbers print as in :func:`~robot_dynamics.symbolic.simplify.for_display`.
"""
from __future__ import annotations

import json

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from robot_dynamics.symbolic.simplify import for_display


def display(expr) -> sp.Expr:
    """The expression as printed: decimals for awkward rationals, and the sines and cosines of
    numeric angles (e.g. sin(3/10)) evaluated to 15 digits."""
    expr = for_display(expr)
    trig = {f: sp.Float(f.evalf(15), 15) for f in expr.atoms(sp.sin, sp.cos, sp.tan)
            if f.args[0].is_number}
    return expr.xreplace(trig) if trig else expr


def _index(*ks, n):
    sep = ',' if n >= 10 else ''
    return sep.join(str(k) for k in ks)


def _groups(der):
    """[(kind, [index tuples (1-based)], expr)] in print order: d (i ≤ j), c (i ≤ j, non-zero),
    C, g, tau."""
    n = der.dof
    out = []
    for i in range(n):
        for j in range(i, n):
            idx = [(i + 1, j + 1)] + ([(j + 1, i + 1)] if i != j else [])
            out.append(('d', idx, der.mass_matrix[i, j]))
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                e = der.christoffel[i][j][k]
                if e != 0:
                    idx = [(i + 1, j + 1, k + 1)] + ([(j + 1, i + 1, k + 1)] if i != j else [])
                    out.append(('c', idx, e))
    for k in range(n):
        for j in range(n):
            out.append(('C', [(k + 1, j + 1)], der.coriolis_matrix[k, j]))
    for k in range(n):
        out.append(('g', [(k + 1,)], der.gravity_torque[k]))
    for k in range(n):
        out.append(('tau', [(k + 1,)], der.inverse_dynamics[k]))
    return out


def _header(der, comment):
    m = der.model
    n = der.dof
    kinds = ', '.join(f'{lk.joint_name} ({lk.joint})' for lk in m.links)
    lines = [f'{m.name}: symbolic equations of motion ({m.convention} DH, {n} joint(s): {kinds})',
             'tau = D(q) qdd + C(q, qd) qd + g(q) + damping qd + friction sign(qd)',
             'd_ij = D[i, j]; c_ijk = 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k); '
             'C_kj = sum_i c_ijk qd_i; g_k = dP/dq_k',
             (f'symbols: q1..q{n} (rad or m), qd1..qd{n}, qdd1..qdd{n}' if n > 1 else
              'symbols: q1 (rad or m), qd1, qdd1')
             + ('' if der.simplified else '; not simplified (add --simplify for the compact form)')]
    if m.parameters:
        lines.append('parameters (nominal): ' + ', '.join(f'{k} = {v:g}' for k, v in m.parameters.items()))
    return [f'{comment} {line}' for line in lines]


def to_text(der) -> str:
    """Plain lines ``d12 = d21 = expression`` in SymPy syntax."""
    lines = _header(der, '#')
    for kind, idx, e in _groups(der):
        names = ' = '.join(kind + _index(*ix, n=der.dof) for ix in idx)
        lines.append(f'{names} = {sp.sstr(display(e), full_prec=False)}')
    return '\n'.join(lines) + '\n'


def latex_symbol_names(der) -> dict:
    """Symbol -> LaTeX name: \\dot{q}_{k}, \\ddot{q}_{k} for velocities and accelerations."""
    names = {}
    for k in range(der.dof):
        names[der.qd[k]] = rf'\dot{{q}}_{{{k + 1}}}'
        names[der.qdd[k]] = rf'\ddot{{q}}_{{{k + 1}}}'
    return names


def latex_line(der, kind, idx, expr) -> str:
    """One LaTeX line, e.g. ``d_{22} = I_{2} + a_{c2}^{2} m_{2}``."""
    head = {'d': 'd', 'c': 'c', 'C': 'C', 'g': 'g', 'tau': r'\tau'}[kind]
    names = ' = '.join(f'{head}_{{{_index(*ix, n=der.dof)}}}' for ix in idx)
    body = sp.latex(display(expr), symbol_names=latex_symbol_names(der))
    return f'{names} = {body}'


def to_latex(der) -> str:
    """LaTeX, one equation per line (``%`` comment header)."""
    lines = _header(der, '%')
    lines += [latex_line(der, kind, idx, e) for kind, idx, e in _groups(der)]
    return '\n'.join(lines) + '\n'


def to_json(der, indent=2) -> str:
    """The JSON object described in the module docstring."""
    n = der.dof

    def s(e):
        return sp.sstr(display(e), full_prec=False)

    obj = {
        'mass_matrix': [[s(der.mass_matrix[i, j]) for j in range(n)] for i in range(n)],
        'coriolis_matrix': [[s(der.coriolis_matrix[i, j]) for j in range(n)] for i in range(n)],
        'gravity_torque': [s(der.gravity_torque[k]) for k in range(n)],
        'christoffel': [[[s(der.christoffel[i][j][k]) for k in range(n)] for j in range(n)]
                        for i in range(n)],
        'inverse_dynamics': [s(der.inverse_dynamics[k]) for k in range(n)],
        'parameters': dict(der.model.parameters),
    }
    return json.dumps(obj, indent=indent) + '\n'


# --- Python / NumPy -------------------------------------------------------------------------

def _python_function(name, args, doc, exprs, shape, der, printer):
    """Source of one function returning ``exprs`` (flat list) as an array of ``shape``."""
    n = der.dof
    # generated names start with _ (parameter names may not), so they cannot clash
    subs, reduced = sp.cse([display(e) for e in exprs], symbols=sp.numbered_symbols('_x'))
    lines = [f'def {name}({", ".join(args)}, params=None):', f'    """{doc}"""',
             '    _p = PARAMETERS if params is None else {**PARAMETERS, **params}']
    unpack = {'q': der.q, 'qd': der.qd, 'qdd': der.qdd}
    for a in args:
        syms = ', '.join(str(s) for s in unpack[a])
        lines.append(f'    {syms}{"," if n == 1 else ""} = map(float, {a})')
    for p in der.model.parameters:
        lines.append(f'    {p} = _p[{p!r}]')
    for sym, e in subs:
        lines.append(f'    {sym} = {printer.doprint(e)}')
    body = [printer.doprint(e) for e in reduced]
    if len(shape) == 2:
        rows = [', '.join(body[r * shape[1]:(r + 1) * shape[1]]) for r in range(shape[0])]
        lines.append('    return numpy.array([' + ',\n                        '.join(f'[{r}]' for r in rows) + '])')
    else:
        lines.append('    return numpy.array([' + ', '.join(body) + '])')
    return '\n'.join(lines)


def to_python(der) -> str:
    """A Python module (NumPy) computing D, C, g and τ; see the module docstring."""
    n = der.dof
    # plain floats and the math module: a joint vector's entries are scalars, and math.sin of a float
    # is several times faster than numpy.sin of a numpy scalar
    printer = PythonCodePrinter({'fully_qualified_modules': True})
    head = '\n'.join('# ' + line[2:] for line in _header(der, '#'))
    parts = [
        f'"""Equations of motion of {der.model.name}, generated by `robot-dynamics derive --python`.',
        '',
        'tau = D(q) qdd + C(q, qd) qd + g(q) + damping qd + friction sign(qd). Joint vectors have',
        f'{n} entries in joint order ({", ".join(lk.joint_name for lk in der.model.links)}), SI units.',
        '`params` overrides entries of PARAMETERS (the nominal values of the model file).',
        '"""',
        head,
        'import math',
        '',
        'import numpy',
        '',
        f'PARAMETERS = {dict(der.model.parameters)!r}',
        '', '',
        _python_function('mass_matrix', ['q'], f'D(q), {n} x {n}.',
                         [der.mass_matrix[i, j] for i in range(n) for j in range(n)], (n, n), der, printer),
        '', '',
        _python_function('coriolis_matrix', ['q', 'qd'], f'C(q, qd) (Christoffel form), {n} x {n}.',
                         [der.coriolis_matrix[i, j] for i in range(n) for j in range(n)], (n, n), der, printer),
        '', '',
        _python_function('gravity_torque', ['q'], f'g(q) = dP/dq, ({n},).',
                         list(der.gravity_torque), (n,), der, printer),
        '', '',
        _python_function('inverse_dynamics', ['q', 'qd', 'qdd'],
                         f'tau = D qdd + C qd + g + damping qd + friction sign(qd), ({n},).',
                         list(der.inverse_dynamics), (n,), der, printer),
        '',
    ]
    return '\n'.join(parts)


FORMATS = {'text': to_text, 'latex': to_latex, 'python': to_python, 'json': to_json}
