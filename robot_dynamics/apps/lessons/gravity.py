r"""The plain-PD lesson: why a PD controller without gravity compensation misses its setpoint.

The lecture's geared single link (``config/robots/single_link.yaml``)

    J q̈ + B q̇ + g(q) = τ,   J = r² J_m + J_l,   g(q) = m g₀ l_c cos q,

is closed once with ``pd`` (τ = K_p e + K_d ė, e = q_d − q) and once with ``pd_gravity``
(τ = K_p e + K_d ė + g(q)), each in the pure simulator (:class:`robot_dynamics.sim.Simulator`,
semi-implicit Euler) driven by the controller's laws (:mod:`robot_dynamics.control.laws`), from
rest at q₀ to a constant setpoint q_d. At rest q̇ = q̈ = 0, so

* with ``pd``: K_p (q_d − q_ss) = g(q_ss) — the arm sags below the setpoint by the steady-state
  error e_ss = g(q_ss)/K_p, which grows with the load and shrinks only as K_p grows;
* with ``pd_gravity``: K_p (q_d − q_ss) = 0, so q_ss = q_d for any K_p > 0.

:func:`run_lesson` simulates both and solves the equilibrium equation independently
(:func:`pd_equilibrium`); :func:`plot_lesson` draws them side by side with e_ss marked;
:func:`main` is ``robot-dynamics demo --lesson gravity`` (also ``python -m
robot_dynamics.apps.lessons.gravity``). Works for any model (one setpoint per joint); the lesson's
numbers are for the single link. No rclpy here.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

DEFAULT_MODEL = 'single_link'
DEFAULT_SETPOINT = 45.0        # deg
DEFAULT_KP = 20.0              # N m/rad
DEFAULT_KD = 2.0               # N m s/rad
DEFAULT_DURATION = 3.0         # s
DEFAULT_DT = 1e-3              # s
LAWS = ('pd', 'pd_gravity')


@dataclass
class Trace:
    """One closed-loop run: time (s), q (rad), q̇ (rad/s), the commanded torque (N m), per step."""

    law: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray

    @property
    def q_final(self) -> np.ndarray:
        return self.q[-1]


@dataclass
class LessonResult:
    """Both runs and what the statics predict."""

    model_name: str
    q_d: np.ndarray                  # setpoint (rad)
    kp: np.ndarray
    kd: np.ndarray
    q0: np.ndarray
    traces: dict = field(default_factory=dict)          # law -> Trace
    q_ss_predicted: dict = field(default_factory=dict)  # law -> q where the statics balance
    gravity_at_ss: dict = field(default_factory=dict)   # law -> g(q_ss predicted) (N m)

    def steady_state_error(self, law) -> np.ndarray:
        """e_ss = q_d − q at the end of the run (rad)."""
        return self.q_d - self.traces[law].q_final

    def summary(self) -> dict:
        rows = {}
        for law, tr in self.traces.items():
            rows[law] = {
                'q_final_deg': np.degrees(tr.q_final).tolist(),
                'q_ss_predicted_deg': np.degrees(self.q_ss_predicted[law]).tolist(),
                'steady_state_error_deg': np.degrees(self.steady_state_error(law)).tolist(),
                'kp_times_error_Nm': (self.kp * self.steady_state_error(law)).tolist(),
                'gravity_at_final_Nm': self.gravity_at_ss[law].tolist(),
                'final_speed_rad_s': tr.qd[-1].tolist(),
            }
        return {'model': self.model_name, 'q_d_deg': np.degrees(self.q_d).tolist(), 'kp': self.kp.tolist(),
                'kd': self.kd.tolist(), 'q0_deg': np.degrees(self.q0).tolist(), 'laws': rows}


def pd_equilibrium(model, q_d, kp, q_start=None) -> np.ndarray:
    """The rest point of plain PD: the q with K_p (q_d − q) = g(q), by Newton's method from
    ``q_start`` (default q_d) with the Jacobian ∂g/∂q by central differences. Raises
    RuntimeError if it does not converge (K_p too small for a unique nearby rest point)."""
    q_d, kp = np.asarray(q_d, float), np.asarray(kp, float)
    q = np.array(q_d if q_start is None else q_start, dtype=float)
    n = len(q)
    h = 1e-6
    for _ in range(100):
        r = kp * (q_d - q) - model.gravity_torque(q)
        if np.max(np.abs(r)) < 1e-13 * max(1.0, float(np.max(np.abs(kp * q_d)))):
            return q
        Jg = np.empty((n, n))
        for j in range(n):
            dq = np.zeros(n)
            dq[j] = h
            Jg[:, j] = (model.gravity_torque(q + dq) - model.gravity_torque(q - dq)) / (2 * h)
        q = q - np.linalg.solve(-np.diag(kp) - Jg, r)
    raise RuntimeError(f'pd_equilibrium: no convergence from {q_start!r} (K_p = {kp.tolist()})')


def simulate(model, law_name, q_d, kp, kd, q0, duration=DEFAULT_DURATION, dt=DEFAULT_DT) -> Trace:
    """Close the loop of the pure simulator with one of the controller's laws (constant setpoint
    q_d, zero velocity and acceleration setpoints) for ``duration`` s from rest at ``q0``."""
    from robot_dynamics.control.laws import Setpoint, State, make_law
    from robot_dynamics.sim import Simulator

    law = make_law(law_name, model.copy(), kp=kp, kd=kd)
    sim = Simulator(model.copy(), dt=dt, q0=q0)
    n = model.dof
    setpoint = Setpoint(q=np.asarray(q_d, float), qd=np.zeros(n), qdd=np.zeros(n))
    steps = int(round(duration / dt))
    t, q, qd, tau = np.empty(steps + 1), np.empty((steps + 1, n)), np.empty((steps + 1, n)), np.empty((steps + 1, n))
    for k in range(steps + 1):
        t[k], q[k], qd[k] = sim.t, sim.q, sim.qd
        command = law.compute(State(q[k], qd[k]), setpoint)
        tau[k] = command.effort
        if k < steps and not sim.step(command.effort):
            raise RuntimeError(f'{law_name}: the simulator stopped: {sim.fault}')
    return Trace(law_name, t, q, qd, tau)


def run_lesson(model=DEFAULT_MODEL, q_d=None, kp=DEFAULT_KP, kd=DEFAULT_KD, q0=None,
               duration=DEFAULT_DURATION, dt=DEFAULT_DT) -> LessonResult:
    """Simulate ``pd`` and ``pd_gravity`` on ``model`` (a RobotModel or anything ``load_model``
    takes) and predict their rest points. ``q_d`` default: 45° on every joint; ``q0`` default: 0."""
    from robot_dynamics import load_model
    m = load_model(model) if not hasattr(model, 'gravity_torque') else model
    n = m.dof
    q_d = np.full(n, math.radians(DEFAULT_SETPOINT)) if q_d is None else np.broadcast_to(
        np.asarray(q_d, float), (n,)).copy()
    kp_v = np.broadcast_to(np.asarray(kp, float), (n,)).copy()
    kd_v = np.broadcast_to(np.asarray(kd, float), (n,)).copy()
    q0 = np.zeros(n) if q0 is None else np.broadcast_to(np.asarray(q0, float), (n,)).copy()
    result = LessonResult(m.name, q_d, kp_v, kd_v, q0)
    for law in LAWS:
        result.traces[law] = simulate(m, law, q_d, kp_v, kd_v, q0, duration, dt)
    result.q_ss_predicted['pd'] = pd_equilibrium(m, q_d, kp_v)
    result.q_ss_predicted['pd_gravity'] = q_d.copy()
    for law in LAWS:
        result.gravity_at_ss[law] = m.gravity_torque(result.traces[law].q_final)
    return result


def plot_lesson(result: LessonResult, path) -> Path:
    """Side by side: q(t) under ``pd`` and under ``pd_gravity`` (degrees), the setpoint, the
    predicted rest point and the steady-state error marked; below, the torques with g(q_ss)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    titles = {'pd': 'PD:  τ = K_p e + K_d ė', 'pd_gravity': 'PD + gravity:  τ = K_p e + K_d ė + g(q)'}
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True, sharey='row', constrained_layout=True)
    for col, law in enumerate(LAWS):
        tr = result.traces[law]
        ax, axt = axes[0, col], axes[1, col]
        for j in range(tr.q.shape[1]):
            label = f'q{j + 1}' if tr.q.shape[1] > 1 else 'q'
            ax.plot(tr.t, np.degrees(tr.q[:, j]), lw=2, label=label)
            ax.axhline(math.degrees(result.q_d[j]), color='k', ls='--', lw=1,
                       label='setpoint q_d' if j == 0 else None)
            e = result.steady_state_error(law)[j]
            q_end = math.degrees(tr.q_final[j])
            t_mark = tr.t[-1] * 0.85
            box = dict(boxstyle='round', fc='white', alpha=0.9)
            if abs(math.degrees(e)) > 0.05:
                ax.annotate('', xy=(t_mark, q_end), xytext=(t_mark, math.degrees(result.q_d[j])),
                            arrowprops=dict(arrowstyle='<->', color='C3', lw=1.5))
                ax.annotate(f'steady-state error e_ss = {math.degrees(e):.2f}°\n'
                            f'K_p e_ss = {result.kp[j] * e:.3f} N m = g(q_ss) = '
                            f'{result.gravity_at_ss[law][j]:.3f} N m',
                            xy=(t_mark, 0.5 * (q_end + math.degrees(result.q_d[j]))),
                            xytext=(0.97, 0.45 - 0.15 * j), textcoords='axes fraction',
                            ha='right', va='center', fontsize=9, color='C3',
                            bbox=dict(box, ec='C3'), arrowprops=dict(arrowstyle='->', color='C3'))
                ax.axhline(math.degrees(result.q_ss_predicted[law][j]), color='C3', ls=':', lw=1,
                           label='predicted rest: K_p(q_d − q) = g(q)' if j == 0 else None)
            else:
                ax.annotate(f'e_ss = {math.degrees(e):.1e}° (at the setpoint)',
                            xy=(t_mark, q_end), xytext=(0.97, 0.45 - 0.15 * j), textcoords='axes fraction',
                            ha='right', va='center', fontsize=9, color='C2', bbox=dict(box, ec='C2'),
                            arrowprops=dict(arrowstyle='->', color='C2'))
        ax.set_title(titles[law])
        ax.set_ylabel('joint angle (deg)')
        ax.grid(alpha=0.3)
        ax.legend(loc='lower right', fontsize=8)
        for j in range(tr.tau.shape[1]):
            axt.plot(tr.t, tr.tau[:, j], lw=1.5, label=f'τ{j + 1}' if tr.tau.shape[1] > 1 else 'τ commanded')
            axt.axhline(result.gravity_at_ss[law][j], color='C1', ls=':', lw=1,
                        label='g(q_ss)' if j == 0 else None)
        axt.set_xlabel('time (s)')
        axt.set_ylabel('torque (N m)')
        axt.grid(alpha=0.3)
        axt.legend(loc='upper right', fontsize=8)
    fig.suptitle(f'{result.model_name}: plain PD leaves e_ss = g(q_ss)/K_p; gravity compensation '
                 f'removes it (K_p = {result.kp[0]:g} N m/rad, K_d = {result.kd[0]:g} N m s/rad)')
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def format_summary(result: LessonResult) -> str:
    lines = [f'{result.model_name}: setpoint q_d = {np.round(np.degrees(result.q_d), 3).tolist()} deg, '
             f'K_p = {result.kp.tolist()} N m/rad, K_d = {result.kd.tolist()} N m s/rad',
             f'{"law":12} {"q_final deg":>12} {"predicted":>10} {"e_ss deg":>10} {"K_p e_ss":>10} {"g(q_ss)":>10}']
    for law in LAWS:
        tr = result.traces[law]
        for j in range(len(result.q_d)):
            e = result.steady_state_error(law)[j]
            lines.append(f'{law if j == 0 else "":12} {math.degrees(tr.q_final[j]):12.4f} '
                         f'{math.degrees(result.q_ss_predicted[law][j]):10.4f} {math.degrees(e):10.4f} '
                         f'{result.kp[j] * e:10.4f} {result.gravity_at_ss[law][j]:10.4f}')
    lines.append('plain PD rests where K_p e_ss = g(q_ss); PD + gravity rests at the setpoint.')
    return '\n'.join(lines)


def build_parser():
    p = argparse.ArgumentParser(
        prog='robot-dynamics demo --lesson gravity',
        description='The plain-PD lesson: PD without and with gravity compensation on the lecture\'s '
                    'geared single link, closed in the pure simulator; plot with the steady-state error.',
        epilog='Writes <output>/lesson_gravity.png and lesson_gravity.json and prints the table.')
    p.add_argument('--model', default=DEFAULT_MODEL, help=f'model (default: {DEFAULT_MODEL})')
    p.add_argument('--setpoint', type=float, nargs='+', default=[DEFAULT_SETPOINT], metavar='DEG',
                   help=f'q_d in degrees, one value or one per joint (default: {DEFAULT_SETPOINT:g})')
    p.add_argument('--kp', type=float, default=DEFAULT_KP, help=f'K_p, N m/rad (default: {DEFAULT_KP:g})')
    p.add_argument('--kd', type=float, default=DEFAULT_KD, help=f'K_d, N m s/rad (default: {DEFAULT_KD:g})')
    p.add_argument('--duration', type=float, default=DEFAULT_DURATION, help=f's (default: {DEFAULT_DURATION:g})')
    p.add_argument('--dt', type=float, default=DEFAULT_DT, help=f'simulator step, s (default: {DEFAULT_DT:g})')
    p.add_argument('--output', default='demo_output', help='output folder (default: demo_output)')
    return p


def main(argv=None) -> int:
    """``robot-dynamics demo --lesson gravity [options]``: run, print the table, write the plot."""
    o = build_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    from robot_dynamics.exceptions import RobotDynamicsError
    try:
        result = run_lesson(o.model, q_d=np.radians(o.setpoint), kp=o.kp, kd=o.kd,
                            duration=o.duration, dt=o.dt)
    except (RobotDynamicsError, ValueError, RuntimeError) as exc:
        print(f'lesson gravity: {exc}', file=sys.stderr)
        return 1
    out = Path(o.output)
    png = plot_lesson(result, out / 'lesson_gravity.png')
    (out / 'lesson_gravity.json').write_text(json.dumps(result.summary(), indent=2))
    print(format_summary(result))
    print(f'plot: {png}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
