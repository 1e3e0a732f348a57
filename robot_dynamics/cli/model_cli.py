r"""The model subcommands of ``robot-dynamics``: ``terms``, ``inspect``, ``export-urdf``, ``models``.

Each ``*_main(argv) -> int`` parses its own arguments (``--help`` on each) and returns an exit
status; none of them calls ``sys.exit``, so they can be run in-process.

Exit status (all four):

* 0 — success (and ``--help``);
* 2 — bad command-line arguments: an unknown option, a vector that is not numbers, a vector of the
  wrong length (the message names the expected count and the joint order), a MODEL that is neither
  a file nor a bundled model name, ``export-urdf`` of a model that is not a DH table;
* 1 — a model **file** that exists but cannot be loaded (the one-line message names the file and,
  for DH files, the link and the field), or an internal consistency check that failed
  (``terms --explain``: the textbook terms do not add up to ``inverse_dynamics``).

Every error is one line on stderr: ``robot-dynamics <command>: error: ...``.

Vectors (``--q``, ``--qd``, ``--qdd``, ``--gravity``) are comma-separated numbers in the model's
joint order; each entry may use ``pi`` and ``+ - * /`` (``--q 0,pi/4,pi,0,pi/4,0``). Negative
values work in both spellings, ``--q=-0.5,1`` and ``--q -0.5,1``.

No rclpy here.
"""
from __future__ import annotations

import argparse
import ast
import json
import math
import operator
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

PROG = 'robot-dynamics'
VECTOR_OPTIONS = ('--q', '--qd', '--qdd', '--gravity')
_NEGATIVE_VALUE = re.compile(r'^-\s*(\d|\.\d|pi\b|\()')
# relative tolerance of the --explain check: textbook terms against Pinocchio's RNEA
EXPLAIN_RTOL = 1e-9


class CommandError(Exception):
    """A failure reported as one line on stderr with an exit status (2: usage, 1: model/check)."""

    def __init__(self, message, status=2):
        super().__init__(' '.join(str(message).split()))
        self.status = status


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing usage and exiting, so errors stay one line."""

    def error(self, message):
        raise CommandError(f'{message} (see {self.prog} --help)', 2)


def _parser(command, description, epilog=None):
    return _Parser(prog=f'{PROG} {command}', description=description, epilog=epilog, allow_abbrev=False,
                   formatter_class=argparse.RawDescriptionHelpFormatter)


def _run(command, body, argv) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return int(body(_join_negative_values(argv)) or 0)
    except CommandError as exc:
        print(f'{PROG} {command}: error: {exc}', file=sys.stderr)
        return exc.status
    except SystemExit as exc:          # argparse --help
        return exc.code if isinstance(exc.code, int) else 0
    except BrokenPipeError:            # `... | head`: the reader has what it wanted
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())   # no second error when Python flushes at exit
        except (OSError, ValueError, AttributeError):
            pass
        return 0


def _join_negative_values(argv):
    """``--q -0.5,1`` -> ``--q=-0.5,1`` (argparse would take ``-0.5,1`` for an option)."""
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        if tok in VECTOR_OPTIONS and i + 1 < len(argv) and _NEGATIVE_VALUE.match(argv[i + 1]):
            out.append(f'{tok}={argv[i + 1]}')
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


# --- reading numbers ----------------------------------------------------------------------

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
_UNOPS = {ast.UAdd: operator.pos, ast.USub: operator.neg}


def _eval_number(node):
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == 'pi':
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return _BINOPS[type(node.op)](_eval_number(node.left), _eval_number(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
        return _UNOPS[type(node.op)](_eval_number(node.operand))
    raise ValueError


def parse_number(text: str, option: str) -> float:
    """One finite number; ``pi`` and ``+ - * /`` are allowed (``-pi/2``, ``2*pi/3``)."""
    try:
        value = _eval_number(ast.parse(text.strip(), mode='eval').body)
    except (SyntaxError, ValueError, ZeroDivisionError, TypeError):
        raise CommandError(f'{option}: cannot read {text.strip()!r} as a number '
                           '(numbers, pi and + - * / are allowed)') from None
    if not math.isfinite(value):
        raise CommandError(f'{option}: {text.strip()!r} is not a finite number')
    return value


def parse_vector(text: str, option: str, n=None, names=None) -> np.ndarray:
    """Comma-separated numbers; with ``n``, exactly n of them (in the order ``names``)."""
    items = [s for s in text.split(',')]
    if any(not s.strip() for s in items):
        raise CommandError(f'{option}: empty entry in {text!r}; give comma-separated numbers')
    values = np.array([parse_number(s, option) for s in items])
    if n is not None and len(values) != n:
        order = f' in joint order {", ".join(names)}' if names else ''
        raise CommandError(f'{option}: expected {n} values{order}, got {len(values)}')
    return values


# --- loading ------------------------------------------------------------------------------

def load(source, joints=None, gravity=None):
    """``load_model`` with CLI errors: status 1 for a file that fails to load, 2 otherwise."""
    from robot_dynamics import load_model
    from robot_dynamics.exceptions import ModelLoadError

    try:
        return load_model(source, joints=joints, gravity=gravity)
    except ModelLoadError as exc:
        raise CommandError(str(exc), 1 if Path(source).is_file() else 2) from None
    except ValueError as exc:          # e.g. a bad gravity vector
        raise CommandError(str(exc), 2) from None


def _add_model_arguments(p, gravity=True):
    p.add_argument('model', metavar='MODEL',
                   help='a bundled model name (see `robot-dynamics models`), a DH model .yaml '
                        'or a URDF file')
    p.add_argument('--joints', metavar='J1,J2,...',
                   help='URDF only: keep these joints (names), lock the others at 0 (e.g. Panda '
                        'fingers)')
    if gravity:
        p.add_argument('--gravity', metavar='GX,GY,GZ',
                       help="override the model's gravitational acceleration (m/s^2, base frame)")


def _model_from_args(args):
    joints = [j.strip() for j in args.joints.split(',')] if args.joints else None
    gravity = parse_vector(args.gravity, '--gravity', 3) if getattr(args, 'gravity', None) else None
    return load(args.model, joints=joints, gravity=gravity)


# --- formatting ---------------------------------------------------------------------------

def _f(x, prec):
    x = float(x)
    if x == 0.0:
        x = 0.0                    # no "-0"
    return f'{x:.{prec}g}'


def _table(rows, header=None, indent='  ', left=(0,)):
    """Columns in ``left`` left-aligned (default: the first), the others right-aligned."""
    allrows = ([header] if header else []) + rows
    widths = [max(len(str(r[c])) for r in allrows) for c in range(len(allrows[0]))]
    lines = []
    for r in allrows:
        cells = [str(v).ljust(w) if c in left else str(v).rjust(w) for c, (v, w) in enumerate(zip(r, widths))]
        lines.append(indent + '  '.join(cells).rstrip())
    return lines


# in the human-readable tables, entries below this fraction of the table's largest are round-off
# and shown as 0 (``--json`` keeps every value as computed)
DISPLAY_ZERO = 1e-13


def _denoise(rows):
    a = np.asarray(rows, dtype=float)
    big = float(np.max(np.abs(a))) if a.size else 0.0
    return np.where(np.abs(a) < DISPLAY_ZERO * big, 0.0, a)


def _matrix_lines(M, names, prec):
    M = _denoise(M)
    return _table([[n] + [_f(v, prec) for v in row] for n, row in zip(names, M)], [''] + list(names))


def _vector_rows(named, names, prec):
    values = _denoise([vec for _, vec in named])
    return _table([[label] + [_f(v, prec) for v in vec] for (label, _), vec in zip(named, values)],
                  [''] + list(names))


def _joint_units(model):
    """(position, velocity, effort, inertia) unit strings, e.g. 'rad' or 'rad|m' for mixed chains."""
    kinds = set(_joint_kinds(model))
    pick = lambda r, p: r if kinds == {'revolute'} else p if kinds == {'prismatic'} else f'{r} | {p}'  # noqa: E731
    return pick('rad', 'm'), pick('rad/s', 'm/s'), pick('N m', 'N'), pick('kg m^2', 'kg')


def _joint_kinds(model):
    if model.dh is not None:
        return [lk.joint for lk in model.dh.links]
    kinds = []
    for j in range(1, model.model.njoints):
        short = model.model.joints[j].shortname()
        kinds.append('prismatic' if ('Prismatic' in short or short[-2:-1] == 'P') else 'revolute')
    return kinds


# --- terms --------------------------------------------------------------------------------

TERMS_EPILOG = """\
tau = D(q) qdd + C(q, qd) qd + g(q) + damping qd + friction sign(qd)   (doc/conventions.md)
  D: mass matrix, armature (reflected rotor inertia) on its diagonal;
  C: Coriolis/centrifugal matrix in the Christoffel form (D_dot - 2C skew-symmetric);
  g: the torque that holds the arm at rest (dP/dq); tau: inverse_dynamics (RNEA).
--explain adds each term per joint the textbook's way (Euler-Lagrange:
  tau_k = sum_j d_kj qdd_j + sum_ij c_ijk qd_i qd_j + g_k + friction_k), computed independently
  of Pinocchio, and checks that it adds up to inverse_dynamics.

examples:
  robot-dynamics terms planar_2r --q 0.3,-0.5 --qd 1,0.5
  robot-dynamics terms puma560 --q 0,pi/4,pi,0,pi/4,0 --qdd 1,2,3,1,2,3 --json
  robot-dynamics terms ur5e --q=-0.5,-1.2,1,0,0.4,0 --qd 0.1,0.2,0,0,0,0 --explain

exit status: 0 ok; 2 bad arguments (wrong count, not a number, unknown model); 1 a model file
that fails to load, or an --explain check that fails."""


def terms_main(argv=None) -> int:
    """``robot-dynamics terms MODEL --q ... [--qd ...] [--qdd ...] [--json] [--explain]``."""
    return _run('terms', _terms, argv)


def _terms(argv):
    p = _parser('terms', 'D(q), C(q, qd), g(q) and tau = inverse_dynamics(q, qd, qdd) at one state '
                '(SI units, joint order of the model).', TERMS_EPILOG)
    _add_model_arguments(p)
    p.add_argument('--q', required=True, metavar='Q1,Q2,...', help='joint positions (rad or m)')
    p.add_argument('--qd', metavar='QD1,...', help='joint velocities (rad/s or m/s), default 0')
    p.add_argument('--qdd', metavar='QDD1,...', help='joint accelerations (rad/s^2 or m/s^2), default 0')
    p.add_argument('--json', action='store_true', help='print one JSON object instead of tables')
    p.add_argument('--explain', action='store_true',
                   help="each torque term per joint in the textbook's notation, checked against RNEA")
    p.add_argument('--loads', action='store_true',
                   help='joint reaction forces and moments per link (Newton-Euler: f_i, n_i that '
                        'link i-1 exerts on link i, in frame i)')
    p.add_argument('--precision', type=int, default=6, metavar='N',
                   help='significant digits in the tables (default 6)')
    args = p.parse_args(argv)
    if not 1 <= args.precision <= 17:
        raise CommandError('--precision: expected 1..17 significant digits')
    model = _model_from_args(args)
    n, names = model.dof, list(model.joint_names)
    q = parse_vector(args.q, '--q', n, names)
    qd = parse_vector(args.qd, '--qd', n, names) if args.qd else np.zeros(n)
    qdd = parse_vector(args.qdd, '--qdd', n, names) if args.qdd else np.zeros(n)

    result = {
        'model': model.name,
        'source': str(model.source),
        'joint_names': names,
        'q': q.tolist(), 'qd': qd.tolist(), 'qdd': qdd.tolist(),
        'mass_matrix': model.mass_matrix(q).tolist(),
        'coriolis_matrix': model.coriolis_matrix(q, qd).tolist(),
        'coriolis_torque': model.coriolis_torque(q, qd).tolist(),
        'gravity_torque': model.gravity_torque(q).tolist(),
        'friction_torque': model.joint_friction_torque(qd).tolist(),
        'inverse_dynamics': model.inverse_dynamics(q, qd, qdd).tolist(),
        'kinetic_energy': model.kinetic_energy(q, qd),
        'potential_energy': model.potential_energy(q),
        'gravity': model.gravity.tolist(),
        'armature': model.armature.tolist(),
    }
    explain = _explain(model, q, qd, qdd) if args.explain else None
    if explain is not None:
        result['textbook_terms'] = {k: v.tolist() for k, v in explain['terms'].items()}
        result['textbook_max_abs_difference'] = explain['difference']
    ok = explain is None or explain['ok']
    loads = model.newton_euler(q, qd, qdd) if args.loads else None
    if loads is not None:
        result['joint_loads'] = loads.per_link()

    if args.json:
        result['units'] = dict(zip(('position', 'velocity', 'torque', 'mass_matrix'), _joint_units(model)))
        print(json.dumps(result, indent=2))
    else:
        print('\n'.join(_terms_text(model, result, args.precision)))
        if explain is not None:
            print('\n'.join(_explain_text(model, q, qd, qdd, explain, args.precision)))
        if loads is not None:
            from robot_dynamics.model.newton_euler import format_joint_loads
            print()
            print(format_joint_loads(loads, title=model.name))
    if not ok:
        raise CommandError(f'the textbook terms do not add up to inverse_dynamics: max difference '
                           f'{explain["difference"]:.3g} (tolerance {explain["tolerance"]:.3g})', 1)
    return 0


def _terms_text(model, r, prec):
    names = r['joint_names']
    pos, vel, eff, inert = _joint_units(model)
    acc = vel.replace('/s', '/s^2')
    lines = [f'{model.name}: {model.dof} joints, source {r["source"]}',
             f'gravity {r["gravity"]} m/s^2 (base frame)', '',
             f'state ({pos}, {vel}, {acc}):']
    lines += _vector_rows([('q', r['q']), ('qd', r['qd']), ('qdd', r['qdd'])], names, prec)
    lines += ['', f'D(q): mass matrix, armature included ({inert}):']
    lines += _matrix_lines(r['mass_matrix'], names, prec)
    lines += ['', f'C(q, qd): Coriolis/centrifugal matrix, Christoffel form, D_dot - 2C skew-symmetric '
              f'({inert}/s):']
    lines += _matrix_lines(r['coriolis_matrix'], names, prec)
    lines += ['', f'torques ({eff}):']
    lines += _vector_rows([('D qdd', np.asarray(r['mass_matrix']) @ np.asarray(r['qdd'])),
                           ('C qd', r['coriolis_torque']),
                           ('g(q)', r['gravity_torque']),
                           ('friction', r['friction_torque']),
                           ('tau', r['inverse_dynamics'])], names, prec)
    lines += ['  (tau = D qdd + C qd + g + damping qd + friction sign(qd) = inverse_dynamics, RNEA;',
              '   g = the torque that holds the arm at rest; entries below 1e-13 of the largest in a',
              '   table are round-off, shown as 0: --json gives every value as computed)',
              f'kinetic energy {_f(r["kinetic_energy"], prec)} J, potential energy '
              f'{_f(r["potential_energy"], prec)} J (zero with every COM at the base origin)']
    return lines


def _explain(model, q, qd, qdd):
    tb = model.textbook
    terms = tb.terms(q, qd, qdd)
    tau = model.inverse_dynamics(q, qd, qdd)
    diff = float(np.max(np.abs(terms['total'] - tau)))
    tol = EXPLAIN_RTOL * (1.0 + float(np.max(np.abs(tau))))
    return {'terms': terms, 'tau': tau, 'difference': diff, 'tolerance': tol, 'ok': diff <= tol,
            'D': tb.mass_matrix(q), 'c': tb.christoffel(q)}


def _sub(i):
    return str(i + 1)


def _explain_text(model, q, qd, qdd, ex, prec):
    n = model.dof
    terms, D, c = ex['terms'], ex['D'], ex['c']
    damping, friction = model.damping, model.friction
    _, _, eff, _ = _joint_units(model)
    scale = float(np.max(np.abs(ex['tau'])))     # products below 1e-12 of this are round-off
    lines = ['', "Textbook terms (Euler-Lagrange, computed without Pinocchio; Spong's notation):",
             '  tau_k = sum_j d_kj(q) qdd_j + sum_i sum_j c_ijk(q) qd_i qd_j + g_k(q)'
             ' + b_k qd_k + f_k sign(qd_k)',
             '  d_kj = D[k, j]; c_ijk = 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k); g_k = dP/dq_k;',
             '  b_k = damping, f_k = Coulomb friction; products below 1e-12 of the largest |tau_k| are not listed']
    for k, name in enumerate(model.joint_names):
        K = _sub(k)
        inertial = [(f'd_{K}{_sub(j)} qdd_{_sub(j)}', D[k, j] * qdd[j]) for j in range(n) if qdd[j] != 0.0]
        cor = []
        for i in range(n):
            for j in range(i, n):
                coeff = c[i, j, k] + (c[j, i, k] if j != i else 0.0)
                val = coeff * qd[i] * qd[j]
                label = (f'c_{_sub(i)}{_sub(i)}{K} qd_{_sub(i)}^2' if i == j else
                         f'2 c_{_sub(i)}{_sub(j)}{K} qd_{_sub(i)} qd_{_sub(j)}')
                cor.append((label, val))
        lines += ['', f'{name} (k = {K}), {eff}:']
        rows = [('inertial', f'sum_j d_{K}j qdd_j', terms['inertial'][k], inertial),
                ('Coriolis/centrifugal', f'sum_ij c_ij{K} qd_i qd_j', terms['coriolis'][k], cor),
                ('gravity', f'g_{K} = dP/dq_{K}', terms['gravity'][k], []),
                ('friction', f'b_{K} qd_{K} + f_{K} sign(qd_{K})', terms['friction'][k],
                 [(f'b_{K} qd_{K}', damping[k] * qd[k]), (f'f_{K} sign(qd_{K})', friction[k] * np.sign(qd[k]))]),
                ('total', f'tau_{K}', terms['total'][k], [])]
        w1 = max(len(r[0]) for r in rows)
        w2 = max(len(r[1]) for r in rows)
        width = w1 + w2 + 2
        for label, formula, value, parts in rows:
            lines.append(f'  {label.ljust(w1)}  {formula.ljust(w2)} = {_f(value, prec)}')
            big = max([abs(v) for _, v in parts] + [scale])
            shown = [(lb, v) for lb, v in parts if v != 0.0 and abs(v) >= 1e-12 * big]
            if len(shown) > 1 or (shown and label in ('inertial', 'Coriolis/centrifugal')):
                lines.append('      = ' + ' + '.join(f'({lb} = {_f(v, prec)})' for lb, v in shown))
        lines.append(f'  {"RNEA inverse_dynamics".ljust(width)} = {_f(ex["tau"][k], prec)}')
    verdict = 'agree' if ex['ok'] else 'DISAGREE'
    lines += ['', f'textbook total and inverse_dynamics (RNEA) {verdict}: max |difference| = '
              f'{ex["difference"]:.3g} (tolerance {ex["tolerance"]:.3g})']
    return lines


# --- inspect ------------------------------------------------------------------------------

INSPECT_EPILOG = """\
DH models: the DH table, masses, centres of mass and inertias (about the COM, frame i), limits,
damping/friction/armature and the tool frame. URDF models: the chain from the root to the tool
(joint, type, axis, parent -> child, origin), the lumped body of each movable joint (its mass, COM
and inertia in the joint's child-link frame), limits and joint dynamics.

examples:
  robot-dynamics inspect puma560
  robot-dynamics inspect panda.urdf --joints panda_joint1,panda_joint2,panda_joint3,panda_joint4,panda_joint5,panda_joint6,panda_joint7

exit status: 0 ok; 2 bad arguments or unknown model; 1 a model file that fails to load."""


def inspect_main(argv=None) -> int:
    """``robot-dynamics inspect MODEL``."""
    return _run('inspect', _inspect, argv)


def _inspect(argv):
    p = _parser('inspect', 'Joints, the DH table or URDF chain, masses, COMs, limits, joint dynamics '
                'and the tool frame of a model.', INSPECT_EPILOG)
    _add_model_arguments(p, gravity=False)
    p.add_argument('--precision', type=int, default=6, metavar='N', help='significant digits (default 6)')
    args = p.parse_args(argv)
    model = _model_from_args(args)
    print('\n'.join(inspect_lines(model, max(1, min(17, args.precision)))))
    return 0


def inspect_lines(model, prec=6):
    """The text ``robot-dynamics inspect`` prints."""
    f = lambda x: _f(x, prec)  # noqa: E731
    vec = lambda v: '[' + ', '.join(f(x) for x in v) + ']'  # noqa: E731
    desc = f' - {model.dh.description}' if model.dh is not None and model.dh.description else ''
    lines = [f'{model.name}{desc}', f'source: {model.source}',
             f'joints ({model.dof}): {", ".join(model.joint_names)}',
             f'gravity: {vec(model.gravity)} m/s^2 (base frame)']
    if model.dh is not None:
        lines += _inspect_dh(model, f, vec)
    else:
        lines += _inspect_urdf(model, f, vec)
    lim = model.limits
    lines += ['', 'limits (rad or m; rad/s or m/s; N m or N; inf = not given):']
    lines += _table([[n, f(lo), f(hi), f(v), f(e)] for n, lo, hi, v, e in
                     zip(model.joint_names, lim.lower, lim.upper, lim.velocity, lim.effort)],
                    ['joint', 'lower', 'upper', 'velocity', 'effort'])
    lines += ['', 'joint dynamics (tau_friction = damping qd + friction sign(qd); armature on the diagonal of D):']
    lines += _table([[n, f(d), f(c), f(a)] for n, d, c, a in
                     zip(model.joint_names, model.damping, model.friction, model.armature)],
                    ['joint', 'damping [N m s/rad]', 'friction [N m]', 'armature [kg m^2]'])
    T = model.link_pose(np.zeros(model.dof), None)
    last = model.link_names[-1]
    T_last = model.link_pose(np.zeros(model.dof), last)
    rel = np.linalg.solve(T_last, T)
    from robot_dynamics.model.urdf_export import rotation_to_rpy
    lines += ['', f"tool frame {model.tool_frame!r}: position {vec(rel[:3, 3])} m, rpy "
              f"{vec(rotation_to_rpy(rel[:3, :3]))} rad in the frame of {last!r}",
              f'  at q = 0: position {vec(T[:3, 3])} m in the base frame']
    return lines


def _inspect_dh(model, f, vec):
    dh = model.dh
    form = ('A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), frame i at the distal end of link i'
            if dh.convention == 'standard' else
            'A_i = Rx(alpha_i-1) Tx(a_i-1) Rz(theta_i) Tz(d_i), frame i at joint i (Craig)')
    lines = ['', f'DH table ({dh.convention}: {form}; q_i adds to theta (revolute) or d (prismatic)):']
    lines += _table([[str(i + 1), lk.name, lk.joint_name, lk.joint, f(lk.theta), f(lk.d), f(lk.a), f(lk.alpha)]
                     for i, lk in enumerate(dh.links)],
                    ['i', 'link', 'joint', 'type', 'theta [rad]', 'd [m]', 'a [m]', 'alpha [rad]'])
    lines += ['', 'masses, centres of mass (frame i) and inertias about the COM (frame-i axes, kg m^2):']
    lines += _table([[lk.name, f(lk.mass), vec(lk.com), f(lk.inertia[0, 0]), f(lk.inertia[1, 1]),
                      f(lk.inertia[2, 2]), f(lk.inertia[0, 1]), f(lk.inertia[0, 2]), f(lk.inertia[1, 2])]
                     for lk in dh.links],
                    ['link', 'mass [kg]', 'com [m]', 'ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz'])
    lines.append(f'  total mass {f(sum(lk.mass for lk in dh.links))} kg')
    return lines


def _urdf_chain(model):
    """[(joint element, status)] from the root link to the tool frame's link, in order."""
    try:
        root = ET.fromstring(model.urdf_xml)
    except ET.ParseError:
        return []
    by_child = {j.find('child').get('link'): j for j in root.findall('joint')
                if j.find('child') is not None and j.find('parent') is not None}
    chain, link, seen = [], model.tool_frame, set()
    if link not in by_child and link not in {lk.get('name') for lk in root.findall('link')}:
        link = model.link_names[-1]
    while link in by_child and link not in seen:
        seen.add(link)
        j = by_child[link]
        chain.append(j)
        link = j.find('parent').get('link')
    return list(reversed(chain))


def _inspect_urdf(model, f, vec):
    pm = model.model
    lines = ['', 'URDF chain, root -> tool (origin: pose of the joint frame in the parent link frame):']
    rows = []
    for j in _urdf_chain(model):
        name, jtype = j.get('name'), j.get('type')
        axis = j.find('axis').get('xyz') if j.find('axis') is not None else ('1 0 0' if jtype != 'fixed' else '')
        o = j.find('origin')
        xyz = o.get('xyz', '0 0 0') if o is not None else '0 0 0'
        rpy = o.get('rpy', '0 0 0') if o is not None else '0 0 0'
        if name in model.joint_names:
            status = f'#{model.joint_names.index(name) + 1}'
        elif jtype == 'fixed':
            status = 'fixed'
        else:
            status = 'locked'
        rows.append([status, name, jtype, axis if jtype != 'fixed' else '-',
                     f'{j.find("parent").get("link")} -> {j.find("child").get("link")}', f'xyz {xyz}  rpy {rpy}'])
    lines += _table(rows, ['', 'joint', 'type', 'axis', 'parent -> child', 'origin'], left=(1, 2, 3, 4, 5)) if rows else \
        ['  (chain not readable from the URDF text)']
    lines += ['', 'bodies moved by each joint (fixed children lumped in; COM and inertia about the COM '
              'in the frame of the link that joint moves):']
    body_rows = []
    for jid in range(1, pm.njoints):
        I = pm.inertias[jid]
        M = np.asarray(I.inertia)
        body_rows.append([pm.names[jid], model.link_names[jid - 1], f(I.mass), vec(I.lever), f(M[0, 0]),
                          f(M[1, 1]), f(M[2, 2]), f(M[0, 1]), f(M[0, 2]), f(M[1, 2])])
    lines += _table(body_rows, ['joint', 'link', 'mass [kg]', 'com [m]', 'ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz'])
    lines.append(f'  total moving mass {f(sum(pm.inertias[j].mass for j in range(1, pm.njoints)))} kg')
    return lines


# --- models -------------------------------------------------------------------------------

def models_main(argv=None) -> int:
    """``robot-dynamics models``: the bundled models with their one-line descriptions."""
    return _run('models', _models, argv)


def _models(argv):
    p = _parser('models', 'List the bundled models (config/robots): name, joints, description.',
                'exit status: 0 ok; 1 a bundled model file fails to load (named in the listing).')
    p.add_argument('--json', action='store_true', help='print a JSON list of {name, dof, joints, description, path}')
    args = p.parse_args(argv)
    from robot_dynamics import bundled_models

    entries, failed = [], []
    for name, path in bundled_models().items():
        try:
            m = load(path)
        except CommandError as exc:
            failed.append(name)
            entries.append({'name': name, 'dof': None, 'joints': [], 'description': f'FAILS TO LOAD: {exc}',
                            'path': str(path)})
            continue
        desc = m.dh.description if m.dh is not None else f'URDF model {m.name}'
        entries.append({'name': name, 'dof': m.dof, 'joints': list(m.joint_names), 'description': desc,
                        'path': str(path)})
    if args.json:
        print(json.dumps(entries, indent=2))
    else:
        print('\n'.join(_table([[e['name'], '-' if e['dof'] is None else str(e['dof']), e['description']]
                                for e in entries], ['name', 'dof', 'description'], indent='', left=(0, 2))))
    if failed:
        raise CommandError(f'bundled model(s) failing to load: {", ".join(failed)}', 1)
    return 0


# --- export-urdf --------------------------------------------------------------------------

EXPORT_EPILOG = """\
Every DH link becomes a URDF link whose frame is DH frame i, so <inertial> holds the DH COM and
inertia unchanged; a revolute standard-DH row with a != 0 also gets a massless link <link>_axis
(the joint frame on the joint axis); a fixed link 'tool' sits at the tool frame. Limits,
damping and Coulomb friction are written (<limit>, <dynamics damping friction>). URDF needs an
effort and a velocity in every <limit> and other tools read 0 as a real zero limit: a limit the
DH model does not give is written 1e10 (= none), with a comment on the joint and a note here.
Visuals for RViz: a cylinder along every DH a and d, a sphere at every joint.

Not representable in URDF: armature (reflected rotor inertia) and gravity. Both are written
into a <robot_dynamics> element that other URDF parsers ignore and load_model() reads, so the
URDF loads back into robot_dynamics with the same dynamics (D, C, g, tau, forward kinematics and
Jacobians of every DH link frame and of the tool, to ~1e-15). Other tools (RViz, a simulator,
Pinocchio alone) see D(q) without diag(armature) and use their own gravity: this command prints
a note when that applies.

examples:
  robot-dynamics export-urdf ur5e -o ur5e.urdf
  robot-dynamics export-urdf my_arm.yaml > my_arm.urdf

exit status: 0 ok; 2 bad arguments, unknown model, or a model that is not a DH table;
1 a model file that fails to load, or the output file cannot be written."""


def export_urdf_main(argv=None) -> int:
    """``robot-dynamics export-urdf MODEL [-o FILE]``."""
    return _run('export-urdf', _export_urdf, argv)


def _export_urdf(argv):
    p = _parser('export-urdf', 'Write a DH model as a URDF (for RViz and every URDF tool) that loads '
                'back into robot_dynamics with the same dynamics (see below).', EXPORT_EPILOG)
    p.add_argument('model', metavar='MODEL', help='a bundled DH model name or a DH model .yaml')
    p.add_argument('-o', '--output', metavar='FILE', help='write to FILE instead of standard output')
    args = p.parse_args(argv)
    model = load(args.model)
    if model.dh is None:
        raise CommandError(f'{args.model} is a URDF model already; export-urdf converts DH models '
                           '(a .yaml file or a bundled DH model)', 2)
    from robot_dynamics.model.urdf_export import DEFAULT_URDF_GRAVITY, UNBOUNDED, dh_to_urdf

    text = dh_to_urdf(model.dh)
    notes = []
    if np.any(model.armature != 0.0):
        notes.append(f'armature {model.armature.tolist()} kg m^2 has no URDF field: it is kept in '
                     'the <robot_dynamics> element, which only robot_dynamics reads; other tools '
                     'see D(q) without it')
    unbounded = [f'{j} ({", ".join(k for k, v in (("effort", e), ("velocity", w)) if not np.isfinite(v))})'
                 for j, e, w in zip(model.joint_names, model.limits.effort, model.limits.velocity)
                 if not (np.isfinite(e) and np.isfinite(w))]
    if unbounded:
        notes.append(f'no effort/velocity limit in the DH model for {", ".join(unbounded)}: written as '
                     f'{UNBOUNDED:g} (= none) because URDF requires one; add limits: {{effort: .., '
                     'velocity: ..}} to the DH file for limits that ros2_control and MoveIt can enforce')
    if not np.allclose(model.gravity, DEFAULT_URDF_GRAVITY, rtol=0.0, atol=0.0):
        notes.append(f'gravity {model.gravity.tolist()} is not a URDF field: it is kept in the '
                     '<robot_dynamics> element (load_model reads it); other tools assume their own')
    if args.output:
        try:
            Path(args.output).write_text(text)
        except OSError as exc:
            raise CommandError(f'cannot write {args.output}: {exc.strerror}', 1) from None
        print(f'{PROG} export-urdf: wrote {args.output} ({model.dof} joints, from {model.source})',
              file=sys.stderr)
    else:
        sys.stdout.write(text)
    for note in notes:
        print(f'{PROG} export-urdf: note: {note}', file=sys.stderr)
    return 0
