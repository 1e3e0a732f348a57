"""``robot-dynamics derive MODEL [--latex | --python | --json] [--simplify]``.

Derives D(q), the Christoffel symbols c_ijk, C(q, q̇), g(q) and τ of a DH model symbolically
(see :mod:`robot_dynamics.symbolic.derivation`) and prints them. Progress goes to stderr, the
result to stdout (or ``--output FILE``). Exit status 0, 1 on a model error, 2 on a usage error
(one line on stderr each, :mod:`robot_dynamics.cli.errors`).
"""
from __future__ import annotations

import argparse
import sys
import time

from robot_dynamics.cli.errors import ArgumentParser, runtime_error

PROG = 'robot-dynamics derive'
DESCRIPTION = """\
Derive the equations of motion of a DH model symbolically, the lecture's way:
DH transforms -> COM Jacobians J_vc, J_w -> D(q) = sum m J_vc^T J_vc + J_w^T R I R^T J_w
-> Christoffel symbols c_ijk -> C(q, qd) -> P(q) -> g_k = dP/dq_k -> tau_k.

Symbols: q1..qn, qd1..qdn, qdd1..qddn and the model file's `parameters:` names (a field
may be an expression such as "a_c2 - a2"; see doc/textbook.md). Prints each d_ij, each
non-zero c_ijk, C_kj, g_k and tau_k."""

EPILOG = """\
examples:
  robot-dynamics derive planar_elbow --simplify            # readable lines
  robot-dynamics derive planar_elbow --simplify --latex    # d_{22} = I_{2} + a_{c2}^{2} m_{2} ...
  robot-dynamics derive my_arm.yaml --json > eom.json      # SymPy-parsable strings
  robot-dynamics derive my_arm.yaml --python -o my_arm_eom.py
Without --simplify every term is printed in an exact expanded form (fast, long: 2 s of CPU for
the Puma 560, 8-12 s for the UR5e); --simplify applies trigonometric simplification and pulls out
common factors (slower: about 9 s of CPU for a 3R spatial arm with 25 parameters, 18 s for the
Puma 560, 28 s for the UR5e; see bench/bench_symbolic.py)."""


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog=PROG, description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('model', metavar='MODEL', help='a DH model file (.yaml) or a bundled model name')
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument('--latex', dest='format', action='store_const', const='latex',
                     help='LaTeX, one equation per line')
    fmt.add_argument('--python', dest='format', action='store_const', const='python',
                     help='a Python module (NumPy) with mass_matrix, coriolis_matrix, gravity_torque, '
                          'inverse_dynamics')
    fmt.add_argument('--json', dest='format', action='store_const', const='json',
                     help='one JSON object: mass_matrix, coriolis_matrix, gravity_torque, christoffel '
                          '(c_ijk at [i-1][j-1][k-1]), inverse_dynamics (SymPy strings), parameters '
                          '(nominal values)')
    p.set_defaults(format='text')
    p.add_argument('--simplify', action='store_true',
                   help='trigonometric simplification and common factors (compact, slower)')
    p.add_argument('-o', '--output', metavar='FILE', help='write the result to FILE instead of stdout')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress messages on stderr')
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    from robot_dynamics.exceptions import RobotDynamicsError
    from robot_dynamics.symbolic.derivation import derive
    from robot_dynamics.symbolic.printers import FORMATS

    start = time.perf_counter()

    def progress(message):
        if not args.quiet:
            print(f'derive [{time.perf_counter() - start:5.1f} s] {message}', file=sys.stderr, flush=True)

    try:
        progress(f'loading {args.model}')
        result = derive(args.model, simplify=args.simplify, progress=progress)
    except RobotDynamicsError as exc:
        return runtime_error(PROG, exc)
    progress('printing')
    text = FORMATS[args.format](result)
    if args.output:
        try:
            with open(args.output, 'w', encoding='utf-8') as f:
                f.write(text)
        except OSError as exc:
            return runtime_error(PROG, f'cannot write {args.output}: {exc.strerror}')
    else:
        sys.stdout.write(text)
    progress(f'done ({result.dof} joint(s){", simplified" if args.simplify else ""})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
