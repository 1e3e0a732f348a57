r"""Safe parsing of the expressions a DH model file may give for a numeric field.

A field such as ``a: "l1/2"`` or ``alpha: "-pi/2"`` is an arithmetic expression over the file's
named ``parameters`` (name → nominal value), the constant ``pi`` and the functions
``sin cos tan asin acos atan atan2 sqrt exp log``. Nothing else is accepted:

1. the text is parsed by Python's ``ast`` (no evaluation) and every node is checked against a
   whitelist: numbers, the allowed names, calls of the allowed functions, ``+ - * / ** ^`` and
   unary ``+ -`` (no attributes, subscripts, strings, keywords, lambdas, comprehensions);
2. only then is it handed to SymPy's parser (``parse_expr``) with a namespace that holds nothing
   but those names and SymPy's number classes, so the result is a SymPy expression.

The cost of evaluating an expression is bounded before SymPy sees it (SymPy evaluates numbers
exactly, so ``(((9**64)**64)**64)**64`` would be a 16-million-digit integer and
``exp(exp(exp(100)))`` a number no computer holds): exponents are limited (no nested powers in an
exponent, constants in an exponent at most 64 in magnitude), the nesting depth is at most
``MAX_DEPTH``, and a bound on the size of every intermediate value, in decimal digits of
max(|x|, 1/|x|) with the parameters at their nominal values, must stay within ``MAX_DIGITS``
(a double holds 1e±308). Such an expression is refused with the reason, before any evaluation.

No rclpy here. SymPy is imported only when an expression is actually parsed.
"""
from __future__ import annotations

import ast
import keyword
import math
import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # SymPy is imported where an expression is parsed, not here
    import sympy

FUNCTIONS = ('sin', 'cos', 'tan', 'asin', 'acos', 'atan', 'atan2', 'sqrt', 'exp', 'log')
CONSTANTS = ('pi',)
# names a parameter may not take: the joint symbols, the whitelist itself, and SymPy's
# single-letter singletons (I is the imaginary unit, E Euler's number, ...), which would change
# meaning when the printed expressions are parsed back with sympify
JOINT_SYMBOL = re.compile(r'^(q|qd|qdd)\d+$')
# (and the argument names of the generated Python code: q, qd, qdd, params, numpy)
RESERVED = set(FUNCTIONS) | set(CONSTANTS) | {'I', 'E', 'S', 'N', 'O', 'Q', 'oo', 'zoo', 'nan',
                                               'Symbol', 'Integer', 'Float', 'Rational',
                                               'q', 'qd', 'qdd', 'params', 'numpy', 'PARAMETERS'}
# a letter first: names starting with _ are left to generated code
NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
MAX_LENGTH = 500
MAX_EXPONENT = 64
MAX_DEPTH = 32
MAX_DIGITS = 300

_BINOPS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.BitXor)
_UNARY = (ast.UAdd, ast.USub)


class ExpressionError(ValueError):
    """An expression that is not allowed; the message says what and how to fix it."""


def check_parameter_name(name) -> str | None:
    """The reason ``name`` cannot be a parameter name, or None if it can."""
    if not isinstance(name, str) or not NAME.match(name):
        return (f'parameter name {name!r} is not an identifier starting with a letter '
                '(letters, digits and _ after it)')
    if keyword.iskeyword(name):
        return f'parameter name {name!r} is a Python keyword'
    if JOINT_SYMBOL.match(name):
        return f'parameter name {name!r} is reserved for the joint symbols q1.., qd1.., qdd1..'
    if name in RESERVED:
        return f'parameter name {name!r} is reserved (function, constant or SymPy singleton)'
    return None


def _check_tree(node, names, in_exponent=False):
    """Raise ExpressionError unless every node of the tree is whitelisted."""
    if isinstance(node, ast.Expression):
        return _check_tree(node.body, names, in_exponent)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f'only numbers are allowed as constants, not {node.value!r}')
        if in_exponent and abs(node.value) > MAX_EXPONENT:
            raise ExpressionError(f'exponent constant {node.value!r} is too large (at most {MAX_EXPONENT})')
        return
    if isinstance(node, ast.Name):
        if node.id in FUNCTIONS:
            raise ExpressionError(f'{node.id} is a function: call it, e.g. {node.id}(x)')
        if node.id not in names and node.id not in CONSTANTS:
            known = ', '.join(sorted(names)) or 'none declared'
            raise ExpressionError(f'unknown name {node.id!r} (parameters: {known}; constants: pi); '
                                  'declare it under the top-level parameters: map')
        return
    if isinstance(node, ast.BinOp):
        if not isinstance(node.op, _BINOPS):
            raise ExpressionError(f'operator {type(node.op).__name__} is not allowed (use + - * / **)')
        if isinstance(node.op, (ast.Pow, ast.BitXor)):
            if in_exponent:
                raise ExpressionError('nested powers (a**b**c) are not allowed')
            _check_tree(node.left, names, in_exponent)
            return _check_tree(node.right, names, True)
        _check_tree(node.left, names, in_exponent)
        return _check_tree(node.right, names, in_exponent)
    if isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, _UNARY):
            raise ExpressionError(f'operator {type(node.op).__name__} is not allowed')
        return _check_tree(node.operand, names, in_exponent)
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = node.func.id if isinstance(node.func, ast.Name) else type(node.func).__name__
            raise ExpressionError(f'function {what!r} is not allowed; allowed: {", ".join(FUNCTIONS)}')
        if node.keywords:
            raise ExpressionError('keyword arguments are not allowed')
        want = 2 if node.func.id == 'atan2' else 1
        if len(node.args) != want:
            raise ExpressionError(f'{node.func.id} takes {want} argument(s), got {len(node.args)}')
        for arg in node.args:
            _check_tree(arg, names, in_exponent)
        return
    raise ExpressionError(f'{type(node).__name__} is not allowed in an expression '
                          '(numbers, parameter names, pi, + - * / **, and the functions '
                          f'{", ".join(FUNCTIONS)} only)')


def _namespace():
    import sympy
    space = {'__builtins__': {}, 'Symbol': sympy.Symbol, 'Integer': sympy.Integer,
             'Float': sympy.Float, 'Rational': sympy.Rational, 'pi': sympy.pi}
    for f in FUNCTIONS:
        space[f] = getattr(sympy, f)
    return space


def parameter_symbol(name: str):
    """The SymPy symbol of a model parameter (real-valued)."""
    import sympy
    return sympy.Symbol(name, real=True)


def _digits(node, values, depth=0) -> float:
    """An upper bound of log10 max(|x|, 1/|x|) over the values the (whitelisted) tree can take
    with the parameters at ``values`` (unknown ones count as 1e±6); raises ExpressionError past
    MAX_DIGITS or MAX_DEPTH (module docstring)."""
    if depth > MAX_DEPTH:
        raise ExpressionError(f'expression is nested deeper than {MAX_DEPTH} levels')
    if isinstance(node, ast.Expression):
        return _digits(node.body, values, depth)
    if isinstance(node, ast.Constant):
        x = abs(float(node.value))
        d = abs(math.log10(x)) if x and math.isfinite(x) else (0.0 if not x else math.inf)
    elif isinstance(node, ast.Name):
        v = values.get(node.id, math.pi if node.id == 'pi' else None)
        d = 6.0 if v is None else (abs(math.log10(abs(v))) if v else 0.0)
    elif isinstance(node, ast.UnaryOp):
        d = _digits(node.operand, values, depth + 1)
    elif isinstance(node, ast.BinOp):
        a, b = _digits(node.left, values, depth + 1), _digits(node.right, values, depth + 1)
        if isinstance(node.op, (ast.Pow, ast.BitXor)):
            d = a * 10.0 ** b if b < MAX_DIGITS else math.inf
        else:                     # a sum of rationals can have the digits of both denominators
            d = a + b + 1.0
    else:                         # ast.Call of a whitelisted function
        args = [_digits(x, values, depth + 1) for x in node.args]
        name = node.func.id
        if name == 'exp':
            d = 10.0 ** args[0] / math.log(10) if args[0] < 5 else math.inf
        elif name == 'sqrt':
            d = args[0] / 2
        elif name == 'log':
            d = math.log10(args[0] * math.log(10) + 1.0) + 1.0
        else:                     # sin cos tan asin acos atan atan2: bounded values (tan: a double)
            d = 20.0
    if d > MAX_DIGITS:
        raise ExpressionError(f'a value in it exceeds 1e{MAX_DIGITS} in magnitude (or 1e-{MAX_DIGITS}): '
                              'a dynamics parameter is a number of ordinary size; use smaller powers '
                              'and exponentials')
    return d


def parse_expression(text: str, names) -> 'sympy.Expr':
    """Parse ``text`` into a SymPy expression whose free symbols are among ``names``
    (real symbols, see :func:`parameter_symbol`; a mapping name -> nominal value sharpens the
    cost bound of the module docstring). Raises :class:`ExpressionError`."""
    if not isinstance(text, str):
        raise ExpressionError(f'expected an expression string, got {text!r}')
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f'expression is longer than {MAX_LENGTH} characters')
    if not text.strip():
        raise ExpressionError('empty expression')
    try:
        tree = ast.parse(text.strip(), mode='eval')
    except SyntaxError as exc:
        raise ExpressionError(f'not a valid expression: {text!r} ({exc.msg})') from None
    _check_tree(tree, set(names))
    # SymPy reads ^ as ** (convert_xor), with the precedence of **: bound that reading
    values = dict(names) if isinstance(names, dict) else {}
    _digits(ast.parse(text.strip().replace('^', '**'), mode='eval'), values)
    from sympy.parsing.sympy_parser import convert_xor, parse_expr, standard_transformations
    local = {n: parameter_symbol(n) for n in names}
    try:
        expr = parse_expr(text.strip(), local_dict=local, global_dict=_namespace(),
                          transformations=standard_transformations + (convert_xor,))
    except Exception as exc:   # SymPy's own refusal of something the whitelist let through
        raise ExpressionError(f'cannot parse {text!r}: {exc}') from None
    return expr


def nominal_value(expr, values: dict) -> float:
    """The float value of a parsed expression with each parameter at ``values[name]``.
    Raises :class:`ExpressionError` if it is not a finite real number."""
    import sympy
    subs = {parameter_symbol(n): sympy.Float(v) for n, v in values.items()}
    val = expr.xreplace(subs).evalf()
    try:
        x = float(val)
    except (TypeError, ValueError):
        raise ExpressionError(f'evaluates to {val}, not a real number') from None
    if not math.isfinite(x):
        raise ExpressionError(f'evaluates to {x}, not a finite number')
    return x
