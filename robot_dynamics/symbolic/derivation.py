r"""Symbolic equations of motion of a DH model, derived the way the lecture notes do it.

For a chain of n links with DH transforms A_i(q_i) (``doc/conventions.md``):

1. **Forward kinematics.** T_i = A_1 ⋯ A_i gives the rotation R_i and origin o_i of DH frame i;
   the centre of mass of link i is p_ci = R_i r_ci + o_i (``com`` r_ci is given in frame i).
2. **COM Jacobians.** Joint j (axis z, through point o: z_{j−1}, o_{j−1} for standard DH, z_j, o_j
   for modified DH) contributes column j ≤ i of
   J_vci: z × (p_ci − o) (revolute) or z (prismatic), and of J_ωi: z (revolute) or 0 (prismatic).
3. **Inertia matrix.** D(q) = Σ_i m_i J_vciᵀ J_vci + J_ωiᵀ R_i I_i R_iᵀ J_ωi (+ armature r²J_m on
   the diagonal), I_i about the COM in frame-i axes. The products are formed with the Jacobians
   in frame-i coordinates, RᵢᵀJ_vci and RᵢᵀJ_ωi (the same numbers: a rotation changes neither
   J_vᵀJ_v nor J_ωᵀ R I Rᵀ J_ω), which keeps the expressions short.
4. **Christoffel symbols.** c_ijk = ½(∂d_kj/∂q_i + ∂d_ki/∂q_j − ∂d_ij/∂q_k); C_kj = Σ_i c_ijk q̇_i.
5. **Potential energy and gravity.** P = −Σ_i m_i gravityᵀ p_ci, g_k = ∂P/∂q_k (the torque that
   holds the arm at rest).
6. **Equations of motion.** τ_k = Σ_j d_kj q̈_j + Σ_ij c_ijk q̇_i q̇_j + g_k (+ damping_k q̇_k
   + friction_k sign q̇_k).

Symbols: joint variables ``q1..qn``, velocities ``qd1..qdn``, accelerations ``qdd1..qddn`` and the
file's parameter names (all real). Numbers of the file enter exactly (see
:func:`robot_dynamics.symbolic.simplify.exact`). Every step runs on exact polynomials in
sin q_k, cos q_k (:mod:`robot_dynamics.symbolic.trigpoly`), kept in the canonical expanded form of
:func:`~robot_dynamics.symbolic.simplify.trig_normal_form` (products of sin q_k, cos q_k of single
angles, sin q_k at most to the first power): exact, zero tests are exact, and a 6-joint arm derives
in seconds. With ``simplify=True`` every printed entry is then put in the compact textbook form
(:func:`~robot_dynamics.symbolic.simplify.tidy`: sin² + cos² = 1, sums of angles, common factors;
above 3 joints only sums of at most ``TIDY_MAX_TERMS`` terms are trigsimp'ed, the longer ones get
their common factors pulled out).

Pure (SymPy); no rclpy, no Pinocchio.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from robot_dynamics.exceptions import ModelLoadError
from robot_dynamics.model.expressions import parameter_symbol
from robot_dynamics.symbolic.simplify import TIDY_MAX_TERMS, exact, rationalize, tidy
from robot_dynamics.symbolic.trigpoly import TrigRing

INERTIA_INDEX = {'ixx': (0, 0), 'iyy': (1, 1), 'izz': (2, 2), 'ixy': (0, 1), 'ixz': (0, 2), 'iyz': (1, 2)}


def joint_symbols(n: int):
    """(q, qd, qdd): tuples of the real symbols q1..qn, qd1..qdn, qdd1..qddn."""
    q = tuple(sp.Symbol(f'q{i}', real=True) for i in range(1, n + 1))
    qd = tuple(sp.Symbol(f'qd{i}', real=True) for i in range(1, n + 1))
    qdd = tuple(sp.Symbol(f'qdd{i}', real=True) for i in range(1, n + 1))
    return q, qd, qdd


@dataclass(frozen=True)
class SymbolicLink:
    """One DH row with its inertial data, every field a SymPy expression."""

    name: str
    joint_name: str
    joint: str              # 'revolute' | 'prismatic'
    theta: sp.Expr
    d: sp.Expr
    a: sp.Expr
    alpha: sp.Expr
    mass: sp.Expr
    com: sp.Matrix          # 3 x 1, frame i
    inertia: sp.Matrix      # 3 x 3 about the COM, frame-i axes
    damping: sp.Expr
    friction: sp.Expr
    armature: sp.Expr


@dataclass(frozen=True)
class SymbolicDH:
    """A DH model with symbolic fields: the file's expressions where it gave strings, exact
    numbers elsewhere. ``parameters`` maps each parameter name to its nominal value."""

    name: str
    convention: str
    gravity: sp.Matrix      # 3 x 1, base frame
    links: tuple
    parameters: dict
    source: str = '<dict>'

    @property
    def dof(self) -> int:
        return len(self.links)

    def parameter_symbols(self) -> dict:
        """name -> SymPy symbol, in file order."""
        return {n: parameter_symbol(n) for n in self.parameters}


def symbolic_dh(dh) -> SymbolicDH:
    """The symbolic view of a parsed :class:`~robot_dynamics.model.dh.DHModel`."""
    exprs = dh.expressions

    def value(index, name, number, angle=False):
        e = exprs.get((index, name))
        return rationalize(e) if e is not None else exact(number, angle)

    links = []
    for i, lk in enumerate(dh.links):
        com = sp.Matrix([value(i, f'com[{k}]', lk.com[k]) for k in range(3)])
        I = sp.zeros(3, 3)
        for r in range(3):
            for c in range(3):
                I[r, c] = exact(lk.inertia[r, c])
        for key, (r, c) in INERTIA_INDEX.items():          # dict form: ixy fills both entries
            e = exprs.get((i, f'inertia.{key}'))
            if e is not None:
                I[r, c] = I[c, r] = rationalize(e)
        for r in range(3):                                  # 3x3 list form
            for c in range(3):
                e = exprs.get((i, f'inertia[{r}][{c}]'))
                if e is not None:
                    I[r, c] = rationalize(e)
        if any(sp.simplify(I[r, c] - I[c, r]) != 0 for r in range(3) for c in range(r + 1, 3)):
            raise ModelLoadError('the inertia tensor\'s expressions are not symmetric '
                                 f'({I.tolist()}); give ixy, ixz, iyz once (dict form)',
                                 source=dh.source, link=lk.name, field='inertia')
        links.append(SymbolicLink(
            name=lk.name, joint_name=lk.joint_name, joint=lk.joint,
            theta=value(i, 'theta', lk.theta, angle=True), d=value(i, 'd', lk.d),
            a=value(i, 'a', lk.a), alpha=value(i, 'alpha', lk.alpha, angle=True),
            mass=value(i, 'mass', lk.mass), com=com, inertia=I,
            damping=value(i, 'damping', lk.damping), friction=value(i, 'friction', lk.friction),
            armature=value(i, 'armature', lk.armature)))
    gravity = sp.Matrix([value(None, f'gravity[{k}]', dh.gravity[k]) for k in range(3)])
    return SymbolicDH(name=dh.name, convention=dh.convention, gravity=gravity, links=tuple(links),
                      parameters=dict(dh.parameters), source=dh.source)


def load_symbolic(source) -> SymbolicDH:
    """A :class:`SymbolicDH` from a DH file path, a bundled model name, a DH mapping, a
    ``DHModel``, a ``RobotModel`` built from a DH table, or a ``SymbolicDH``.

    Raises:
        ModelLoadError: for a URDF model (it has no DH table) or an unknown source.
    """
    from robot_dynamics.model import dh as dhmod
    if isinstance(source, SymbolicDH):
        return source
    if isinstance(source, dhmod.DHModel):
        return symbolic_dh(source)
    if isinstance(source, dict):
        return symbolic_dh(dhmod.parse_dh(source))
    if hasattr(source, 'dh') and hasattr(source, 'joint_names'):          # a RobotModel
        if source.dh is None:
            raise ModelLoadError('derive needs a DH model; this one was built from a URDF '
                                 '(give the DH YAML file instead)', source=source.source)
        return symbolic_dh(source.dh)
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            from robot_dynamics.model.loader import bundled_models
            bundled = bundled_models()
            if str(source) not in bundled:
                raise ModelLoadError('no such file and not a bundled model name; bundled models: '
                                     + ', '.join(bundled), source=str(source))
            path = bundled[str(source)]
        if path.suffix not in ('.yaml', '.yml'):
            raise ModelLoadError('derive needs a DH model file (.yaml); URDF models have no DH '
                                 'table', source=str(path))
        return symbolic_dh(dhmod.load_dh_file(path))
    raise ModelLoadError(f'expected a DH file, a bundled model name or a DH mapping, got '
                         f'{type(source).__name__}')


# --- the symbolic DH transforms -----------------------------------------------------------

def _rot_z(t):
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])


def _rot_x(t):
    c, s = sp.cos(t), sp.sin(t)
    return sp.Matrix([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _trans(x, y, z):
    T = sp.eye(4)
    T[0, 3], T[1, 3], T[2, 3] = x, y, z
    return T


def dh_transform(link: SymbolicLink, convention: str, q) -> sp.Matrix:
    """A_i(q): standard Rz(θ) Tz(d) Tx(a) Rx(α); modified Rx(α) Tx(a) Rz(θ) Tz(d), with q added
    to θ (revolute) or d (prismatic)."""
    theta = link.theta + q if link.joint == 'revolute' else link.theta
    d = link.d + q if link.joint == 'prismatic' else link.d
    if convention == 'standard':
        return _rot_z(theta) * _trans(0, 0, d) * _trans(link.a, 0, 0) * _rot_x(link.alpha)
    return _rot_x(link.alpha) * _trans(link.a, 0, 0) * _rot_z(theta) * _trans(0, 0, d)


# --- the derivation -------------------------------------------------------------------------

@dataclass
class Derivation:
    """Everything the derivation produced. Indices are 0-based here (q[0] is q1);
    ``christoffel[i][j][k]`` is c_(i+1)(j+1)(k+1)."""

    model: SymbolicDH
    q: tuple
    qd: tuple
    qdd: tuple
    simplified: bool
    transforms: list = field(default_factory=list)       # T_i (4 x 4), i = 1..n
    com_positions: list = field(default_factory=list)    # p_ci (3 x 1), base frame
    # (J_vci, J_ωi), 3 x n each, base axes; built from the (simplified) kinematics, not simplified
    # themselves: D uses them in frame-i coordinates, RᵢᵀJ, which are simplified
    com_jacobians: list = field(default_factory=list)
    mass_matrix: sp.Matrix = None                         # D(q), n x n
    christoffel: list = None                              # n x n x n nested lists
    coriolis_matrix: sp.Matrix = None                     # C(q, q̇), n x n
    potential_energy: sp.Expr = None                      # P(q)
    gravity_torque: sp.Matrix = None                      # g(q), n x 1
    inverse_dynamics: sp.Matrix = None                    # τ(q, q̇, q̈), n x 1
    timings: dict = field(default_factory=dict)           # step -> seconds

    @property
    def dof(self) -> int:
        return len(self.q)

    def nonzero_christoffel(self):
        """[((i, j, k) 1-based, c_ijk)] of every non-zero symbol, in i, j, k order."""
        n = self.dof
        return [((i + 1, j + 1, k + 1), self.christoffel[i][j][k])
                for i in range(n) for j in range(n) for k in range(n) if self.christoffel[i][j][k] != 0]

    def parameter_symbols(self) -> dict:
        return self.model.parameter_symbols()


def derive(source, simplify: bool = False, progress=None) -> Derivation:
    """Derive D(q), the Christoffel symbols, C(q, q̇), P(q), g(q) and τ of a DH model
    symbolically (module docstring). ``source``: see :func:`load_symbolic`. ``progress``: an
    optional callable taking one message string, called before each step."""
    model = load_symbolic(source)
    say = progress or (lambda message: None)
    n = model.dof
    q, qd, qdd = joint_symbols(n)
    params = list(model.parameter_symbols().values())
    links = model.links
    result = Derivation(model=model, q=q, qd=qd, qdd=qdd, simplified=simplify)
    clock = time.perf_counter()

    def step(name):
        nonlocal clock
        now = time.perf_counter()
        result.timings[name] = now - clock
        clock = now

    # the ring: which field values and constant angles need a variable of their own (trigpoly)
    atom_values, atom_angles = {}, []

    def is_plain(e):                  # a polynomial over the rationals in the parameters
        if e.is_Rational:
            return True
        if not params or e.free_symbols - set(params):
            return False
        try:
            sp.Poly(e, *params, domain='QQ')
        except (sp.PolynomialError, sp.CoercionFailed, sp.GeneratorsNeeded):
            return False
        return True

    def plan_value(e):
        if not is_plain(e) and e not in atom_values.values():
            atom_values[sp.Dummy(f'field{len(atom_values) + 1}', real=True)] = e

    def plan_angle(a):
        s, c = sp.sin(a), sp.cos(a)
        if not (s.is_Rational and c.is_Rational) and a not in atom_angles:
            atom_angles.append(a)

    for lk in links:
        for e in (lk.d if lk.joint == 'revolute' else None, lk.a, lk.mass, lk.damping, lk.friction,
                  lk.armature, *lk.com, *lk.inertia):
            if e is not None:
                plan_value(e)
        plan_angle(lk.theta)
        plan_angle(lk.alpha)
        if lk.joint == 'prismatic':
            plan_value(lk.d)
    for e in model.gravity:
        plan_value(e)
    signs = [sp.Dummy(f'sign_qd{k + 1}') for k in range(n)]
    R = TrigRing(q, [lk.joint == 'revolute' for lk in links], extra=[*qd, *qdd, *signs, *params],
                 atom_angles=atom_angles, atom_values=atom_values)
    R.expr_of.update({s: sp.sign(v) for s, v in zip(signs, qd)})
    value_atom = {e: R.gen(d) for d, e in atom_values.items()}

    def val(e):
        return value_atom[e] if e in value_atom else R.from_expr(e)

    def trig(a):                      # (sin a, cos a) of a constant angle
        if a in R.sin_sym:
            return R.sin(a), R.cos(a)
        return R.from_expr(sp.sin(a)), R.from_expr(sp.cos(a))

    def transform(lk, k):
        st, ct = trig(lk.theta)
        if lk.joint == 'revolute':     # sin, cos of q_k + theta
            sq, cq = R.sin(q[k]), R.cos(q[k])
            st, ct = R.reduce(sq * ct + cq * st), R.reduce(cq * ct - sq * st)
            d = val(lk.d)
        else:
            d = val(lk.d) + R.gen(q[k])
        sa, ca = trig(lk.alpha)
        a, Z, One = val(lk.a), R.zero, R.one
        rz = [[ct, -st, Z, Z], [st, ct, Z, Z], [Z, Z, One, Z], [Z, Z, Z, One]]
        tz = [[One, Z, Z, Z], [Z, One, Z, Z], [Z, Z, One, d], [Z, Z, Z, One]]
        tx = [[One, Z, Z, a], [Z, One, Z, Z], [Z, Z, One, Z], [Z, Z, Z, One]]
        rx = [[One, Z, Z, Z], [Z, ca, -sa, Z], [Z, sa, ca, Z], [Z, Z, Z, One]]
        seq = (rz, tz, tx, rx) if model.convention == 'standard' else (rx, tx, rz, tz)
        A = seq[0]
        for B in seq[1:]:
            A = R.matmul(A, B)
        return A

    def cross(u, v):
        return [R.reduce(u[1] * v[2] - u[2] * v[1]), R.reduce(u[2] * v[0] - u[0] * v[2]),
                R.reduce(u[0] * v[1] - u[1] * v[0])]

    say(f'forward kinematics: T_1 .. T_{n} ({model.convention} DH)')
    T = [[[R.one if r == c else R.zero for c in range(4)] for r in range(4)]]
    for k, lk in enumerate(links):
        T.append(R.matmul(T[-1], transform(lk, k)))
    step('kinematics')

    say(f'COM Jacobians J_vc, J_w of {n} link(s)')
    D = [[val(links[r].armature) if r == c else R.zero for c in range(n)] for r in range(n)]
    pcs, jacobians = [], []
    for i, lk in enumerate(links):
        Ti = T[i + 1]
        Rot = [row[:3] for row in Ti[:3]]
        pc = [R.reduce(sum((Rot[r][c] * val(lk.com[c]) for c in range(3)), R.zero) + Ti[r][3])
              for r in range(3)]
        Jv = [[R.zero] * n for _ in range(3)]
        Jw = [[R.zero] * n for _ in range(3)]
        for j in range(i + 1):
            F = T[j] if model.convention == 'standard' else T[j + 1]
            z, o = [F[r][2] for r in range(3)], [F[r][3] for r in range(3)]
            if links[j].joint == 'revolute':
                col = cross(z, [pc[r] - o[r] for r in range(3)])
                for r in range(3):
                    Jv[r][j], Jw[r][j] = col[r], z[r]
            else:
                for r in range(3):
                    Jv[r][j] = z[r]
        RT = [[Rot[c][r] for c in range(3)] for r in range(3)]
        Jv_i, Jw_i = R.matmul(RT, Jv), R.matmul(RT, Jw)
        I = [[val(lk.inertia[r, c]) for c in range(3)] for r in range(3)]
        IJ = R.matmul(I, Jw_i)
        m = val(lk.mass)
        for r in range(n):
            for c in range(r, n):
                v = sum((Jv_i[t][r] * Jv_i[t][c] for t in range(3)), R.zero)
                w = sum((Jw_i[t][r] * IJ[t][c] for t in range(3)), R.zero)
                D[r][c] = D[r][c] + R.reduce(m * R.reduce(v) + w)
        pcs.append(pc)
        jacobians.append((Jv, Jw))
    step('jacobians')

    say(f'inertia matrix D(q): {n * (n + 1) // 2} entries')
    for r in range(n):
        for c in range(r, n):
            D[r][c] = R.reduce(D[r][c])
            D[c][r] = D[r][c]
    step('mass_matrix')

    say(f'Christoffel symbols c_ijk: {n * n * (n + 1) // 2} distinct')
    dD = [[[R.diff(D[r][c], q[k]) if c >= r else None for k in range(n)] for c in range(n)] for r in range(n)]

    def dd(r, c, k):
        return dD[r][c][k] if c >= r else dD[c][r][k]
    half = R.from_expr(sp.Rational(1, 2))
    ch = [[[None] * n for _ in range(n)] for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                ch[i][j][k] = ch[j][i][k] = (dd(k, j, i) + dd(k, i, j) - dd(i, j, k)) * half
    Cm = [[sum((ch[i][j][k] * R.gen(qd[i]) for i in range(n)), R.zero) for j in range(n)] for k in range(n)]
    step('christoffel')

    say('potential energy P(q) and gravity torque g(q)')
    grav = [val(e) for e in model.gravity]
    P = R.zero
    for lk, pc in zip(links, pcs):
        P = P - val(lk.mass) * R.reduce(sum((grav[r] * pc[r] for r in range(3)), R.zero))
    P = R.reduce(P)
    g = [R.diff(P, qk) for qk in q]
    step('gravity')

    # --simplify: the lecture's compact form; above 3 joints trigsimp only the shorter sums (tidy)
    max_terms = None if n <= 3 else TIDY_MAX_TERMS

    def clean(e):
        return tidy(e, max_terms) if simplify else e
    how = ' (simplifying)' if simplify else ''
    say(f'SymPy expressions{how}: T_i, p_ci, J_vc, J_w, D(q)')
    result.transforms = [R.to_matrix(Ti) for Ti in T[1:]]
    result.com_positions = [sp.Matrix([R.to_expr(p) for p in pc]) for pc in pcs]
    result.com_jacobians = [(R.to_matrix(Jv), R.to_matrix(Jw)) for Jv, Jw in jacobians]
    Dm = sp.zeros(n, n)
    for r in range(n):
        for c in range(r, n):
            Dm[r, c] = Dm[c, r] = clean(R.to_expr(D[r][c]))
    result.mass_matrix = Dm
    say(f'SymPy expressions{how}: c_ijk')
    c = [[[sp.Integer(0)] * n for _ in range(n)] for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                c[i][j][k] = c[j][i][k] = clean(R.to_expr(ch[i][j][k]))
    result.christoffel = c
    say(f'SymPy expressions{how}: C(q, qd), P(q), g(q)')
    result.coriolis_matrix = sp.Matrix(n, n, lambda k, j: clean(R.to_expr(Cm[k][j])))
    result.potential_energy = clean(R.to_expr(P))
    result.gravity_torque = sp.Matrix([clean(R.to_expr(gk)) for gk in g])
    step('to_sympy')

    say('equations of motion tau_k')
    # τ_k = Σ_j d_kj q̈_j + Σ_i≤j (2 − δ_ij) c_ijk q̇_i q̇_j + g_k + damping_k q̇_k + friction_k sign q̇_k,
    # assembled from the (already simplified) terms, grouped by q̈_j and q̇_i q̇_j
    tau = []
    for k, link in enumerate(links):
        terms = [Dm[k, j] * qdd[j] for j in range(n)]
        terms += [(c[i][j][k] if i == j else 2 * c[i][j][k]) * qd[i] * qd[j]
                  for i in range(n) for j in range(i, n)]
        terms += [result.gravity_torque[k], link.damping * qd[k], link.friction * sp.sign(qd[k])]
        tau.append(sp.Add(*terms))
    result.inverse_dynamics = sp.Matrix(tau)
    step('inverse_dynamics')
    return result
