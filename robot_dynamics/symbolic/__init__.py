"""Symbolic equations of motion of DH models (SymPy), the lecture's Euler–Lagrange route.

``derive(model, simplify=False)`` returns a :class:`~robot_dynamics.symbolic.derivation.Derivation`
(D, Christoffel symbols, C, P, g, τ as SymPy expressions); the printers in
:mod:`robot_dynamics.symbolic.printers` write it as text, LaTeX, Python/NumPy or JSON;
``robot-dynamics derive`` (:mod:`robot_dynamics.cli.derive`) is the command line.
:mod:`robot_dynamics.model.expressions` (the model layer) parses the expressions a DH file may give
for a field; this layer builds on the model, never the reverse.

Importing this package is cheap: SymPy is loaded only when a name below is first used. No rclpy here.
"""
from importlib import import_module

_LAZY = {
    'derive': 'robot_dynamics.symbolic.derivation',
    'Derivation': 'robot_dynamics.symbolic.derivation',
    'SymbolicDH': 'robot_dynamics.symbolic.derivation',
    'load_symbolic': 'robot_dynamics.symbolic.derivation',
    'joint_symbols': 'robot_dynamics.symbolic.derivation',
    'to_text': 'robot_dynamics.symbolic.printers',
    'to_latex': 'robot_dynamics.symbolic.printers',
    'to_python': 'robot_dynamics.symbolic.printers',
    'to_json': 'robot_dynamics.symbolic.printers',
}
__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
