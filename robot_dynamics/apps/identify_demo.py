r"""``robot-dynamics demo --identify``: the loop closed — excite, record, identify, control better.

On the UR5e (or ``--model``):

1. **The plant** is the nominal model plus what the controller does not know: a payload of
   ``--payload-mass`` (2 kg) at ``--payload-com`` (0, 0, 0.1) m in the tool (flange) frame, and
   viscous friction in every joint (``PLANT_DAMPING``, N m s/rad).
2. **Excitation run**: computed torque with the nominal model tracks the Fourier excitation
   ``config/trajectories/<model>_excitation.yaml`` (designed by ``robot-dynamics excite``; designed
   here when there is none); the run is written as a bag (joint_states with the applied effort,
   as ``simulated_plant`` publishes it: the torque applied over the step that led to the state).
3. **Identification** of that bag (``robot-dynamics identify``, the same code), written to
   ``<output>/identification/`` (identified.yaml, report.md, plots).
4. **The tour** (the demo's) under computed torque three times: with the nominal model, with the
   identified one, and with the true plant model (the best any model can do); tracking RMS of each.

The loops run in this process on the package's own simulator (:class:`robot_dynamics.sim.Simulator`,
semi-implicit Euler, 1 ms) and control law (:mod:`robot_dynamics.control.laws`), the controller
answering each state with the reference at its stamp (as the demo's lock-step loop does), so the
result is deterministic and takes seconds, without ROS processes. No rclpy here.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

PLANT_DAMPING = (4.0, 4.0, 3.0, 1.0, 1.0, 0.5)      # N m s/rad, the plant's viscous friction (ur5e)
DEFAULT_PAYLOAD = 2.0                                # kg
DEFAULT_PAYLOAD_COM = (0.0, 0.0, 0.1)                # m, in the tool frame (the flange)


def plant_model(nominal, payload_mass, payload_com, damping):
    """The nominal model with the payload (RobotModel.scaled, as the plant's ``payload_mass``) and damping."""
    from robot_dynamics.model.robot_model import RobotModel
    m = nominal.scaled(1.0, payload_mass, payload_com)
    pm = m.model
    d = np.zeros(nominal.dof)
    d[:min(len(damping), nominal.dof)] = damping[:nominal.dof]
    pm.damping = d
    return RobotModel(pm, name=m.name, link_names=m.link_names, tool_frame=m.tool_frame, limits=m.limits,
                      source=m.source, dh=m.dh, urdf_xml=m.urdf_xml)


def run_loop(plant, controller_model, trajectory, duration, *, dt=1e-3, bandwidth=20.0, q0=None):
    """Computed torque with ``controller_model`` on a simulated ``plant`` following ``trajectory``.
    Returns arrays: t, q, qd, tau (applied, reported with the state it led to), q_d, qd_d."""
    from robot_dynamics.control.laws import Setpoint, State, make_law
    from robot_dynamics.sim.simulator import Simulator
    w = float(bandwidth)
    law = make_law('computed_torque', controller_model, kp=w * w, kd=2 * w)
    start = trajectory.sample(0.0)[0] if q0 is None else q0
    sim = Simulator(plant, dt=dt, q0=start)
    steps = int(round(duration / dt)) + 1
    n = plant.dof
    out = {k: np.zeros((steps, n)) for k in ('q', 'qd', 'tau', 'q_d', 'qd_d')}
    t = np.arange(steps) * dt
    qs, qds, qdds = trajectory.sample_many(t)
    last_tau = np.zeros(n)
    for k in range(steps):
        q, qd = sim.q.copy(), sim.qd.copy()
        out['q'][k], out['qd'][k], out['tau'][k] = q, qd, last_tau
        out['q_d'][k], out['qd_d'][k] = qs[k], qds[k]
        cmd = law.compute(State(q, qd), Setpoint(qs[k], qds[k], qdds[k]))
        if not sim.step(cmd.effort):
            raise RuntimeError(f'the simulated plant stopped: {sim.fault}')
        last_tau = np.array(sim.applied_torque, float)
    out['t'] = t
    return out


def tracking_rms(run) -> float:
    e = run['q_d'] - run['q']
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


def write_bag(path, model, run):
    from robot_dynamics.analysis.synthetic import write_run_bag
    stamps = np.round(run['t'] * 1e9).astype(np.int64)
    return write_run_bag(path, joints=list(model.joint_names), stamp_ns=stamps, q=run['q'], qd=run['qd'],
                         tau=run['tau'], model=str(model.source), model_joints=list(model.joint_names),
                         overwrite=True)


def excitation_trajectory(model, out_dir, stream):
    from robot_dynamics.paths import config_path
    from robot_dynamics.trajectory import load_trajectory
    shipped = config_path('trajectories', f'{model.name}_excitation.yaml')
    if shipped.is_file():
        return load_trajectory(shipped, model=model), str(shipped)
    from robot_dynamics.identification.excitation import design_excitation
    print(f'no shipped excitation for {model.name}: designing one (robot-dynamics excite)...', file=stream)
    res = design_excitation(model, max_seconds=30.0)
    path = res.write(Path(out_dir) / f'{model.name}_excitation.yaml')
    return load_trajectory(path, model=model), str(path)


def build_parser():
    p = argparse.ArgumentParser(
        prog='robot-dynamics demo --identify',
        description='Excite, record, identify, control better: a plant with a payload and joint friction the '
                    'controller does not know; an excitation run recorded; the model identified from the '
                    'bag; '
                    'then the tour under computed torque with the nominal, the identified and the true '
                    'model.')
    p.add_argument('--identify', action='store_true', help=argparse.SUPPRESS)
    p.add_argument('--model', default='ur5e', help='bundled model name or model file (default ur5e)')
    p.add_argument('--output', default='demo_output', help='output folder (default demo_output; results in '
                                                           '<output>/identify/)')
    p.add_argument('--payload-mass', type=float, default=DEFAULT_PAYLOAD, help='kg (default 2)')
    p.add_argument('--payload-com', default=','.join(str(x) for x in DEFAULT_PAYLOAD_COM),
                   help='m, in the tool frame (default 0,0,0.1)')
    p.add_argument('--bandwidth', type=float, default=20.0, help='rad/s of computed torque (default 20)')
    p.add_argument('--duration', type=float, default=None, help='s of the tour (default: the whole tour)')
    p.add_argument('--quiet', action='store_true')
    return p


def main(argv=None) -> int:
    o = build_parser().parse_args(argv)
    stream = sys.stdout
    from robot_dynamics.cli.identify import run_identify
    from robot_dynamics.exceptions import RobotDynamicsError
    from robot_dynamics.identification.identify import Options
    from robot_dynamics.identification.parameters import IdentificationError
    from robot_dynamics.model.loader import model_and_source
    from robot_dynamics.trajectory import build_trajectory
    from robot_dynamics.trajectory.tour import choose_trajectory
    t_wall = time.perf_counter()
    try:
        com = tuple(float(x) for x in o.payload_com.split(','))
        nominal, _src = model_and_source(o.model)
        plant = plant_model(nominal, o.payload_mass, com, PLANT_DAMPING)
        out = Path(o.output) / 'identify'
        out.mkdir(parents=True, exist_ok=True)
        excite, excite_src = excitation_trajectory(nominal, out, stream)
        say = (lambda *a: None) if o.quiet else (lambda *a: print(*a, file=stream, flush=True))
        say(f'plant: {nominal.name} + {o.payload_mass:g} kg at {com} m (tool frame) + viscous friction '
            f'{list(PLANT_DAMPING[:nominal.dof])} N m s/rad; the controller knows neither')
        say(f'1/4 excitation run ({excite.duration:.1f} s, {excite_src}), computed torque with the nominal '
            'model')
        run = run_loop(plant, nominal, excite, excite.duration, bandwidth=o.bandwidth)
        bag = out / 'excitation_bag'
        write_bag(bag, nominal, run)
        say('2/4 identification of the bag (robot-dynamics identify)')
        ident, summary = run_identify(bag, nominal, out / 'identification', Options(),
                                      stream=None if o.quiet else stream)
        spec, tour_src = choose_trajectory(nominal)
        tour = build_trajectory(spec, model=nominal, source=tour_src)
        duration = tour.duration if o.duration is None else min(o.duration, tour.duration)
        say(f'3/4 the tour ({duration:.1f} s) under computed torque: nominal, identified and true model')
        from robot_dynamics import load_model
        identified = load_model(summary['written'])        # the written file, as the controller reads it
        runs = {'nominal model': run_loop(plant, nominal, tour, duration, bandwidth=o.bandwidth),
                'identified model': run_loop(plant, identified, tour, duration, bandwidth=o.bandwidth),
                'true plant model': run_loop(plant, plant, tour, duration, bandwidth=o.bandwidth)}
        for label, r in runs.items():
            write_bag(out / f'tour_{label.split()[0]}_bag', nominal, r)
    except (IdentificationError, RobotDynamicsError, ValueError, RuntimeError) as exc:
        print(f'robot-dynamics demo --identify: error: {exc}', file=sys.stderr)
        return 1
    rms = {k: tracking_rms(r) for k, r in runs.items()}
    ratio = rms['nominal model'] / rms['identified model']
    vs_true = rms['identified model'] / rms['true plant model']
    table = comparison_table(nominal, plant, ident)
    lines = ['', '4/4 tracking of the tour under computed torque (RMS of |q_d - q|, rad)', '']
    lines += [f'  {k:<18} {v:.4g}' for k, v in rms.items()]
    lines += ['', f'identified model tracks {ratio:.1f}x better than the nominal model; '
              f'{vs_true:.2f}x the error with the true plant model', '', table,
              '', f'report: {out / "report.md"} (identification: {out / "identification" / "report.md"}); '
              f'{time.perf_counter() - t_wall:.0f} s wall']
    print('\n'.join(lines), file=stream)
    write_demo_report(out, o, rms, ratio, vs_true, table, summary, excite_src)
    return 0


def comparison_table(nominal, plant, ident, rows=6) -> str:
    """Identified vs true: the base parameters the payload changed most (only base combinations are
    identifiable: the last link's mass alone, for instance, is not), and the joint damping."""
    from robot_dynamics.identification.parameters import model_parameters
    L, base = ident.layout, ident.base
    nom_b, true_b = base.of(ident.theta_nominal), base.of(model_parameters(plant, L))
    got_b = base.of(ident.theta)
    inertial = [i for i, k in enumerate(base.K) if not np.any(k[10 * L.n:])]
    change = np.abs(true_b - nom_b) / np.maximum(np.abs(nom_b), 1e-3 * np.abs(nom_b).max())
    top = [i for i in np.argsort(-change) if i in inertial][:rows]
    out = [f'{"parameter":<52} {"nominal":>10} {"identified":>11} {"true":>10}']
    for i in top:
        name = base.names[i] if len(base.names[i]) <= 50 else base.names[i][:47] + '...'
        out.append(f'{name:<52} {nom_b[i]:>10.4g} {got_b[i]:>11.4g} {true_b[i]:>10.4g}')
    for j, name in enumerate(nominal.joint_names):
        out.append(f'{"damping " + name + " [N m s/rad]":<52} {nominal.damping[j]:>10.4g} '
                   f'{ident.model.damping[j]:>11.4g} {plant.damping[j]:>10.4g}')
    return '\n'.join(out)


def write_demo_report(out, o, rms, ratio, vs_true, table, summary, excite_src):
    lines = ['# demo --identify', '',
             f'Plant: {o.model} + {o.payload_mass:g} kg payload at ({o.payload_com}) m in the tool frame + '
             'viscous '
             f'friction; the controller\'s nominal model has neither. Excitation: `{excite_src}`.', '',
             '| computed torque with | tracking RMS [rad] |', '|---|---|']
    lines += [f'| {k} | {v:.4g} |' for k, v in rms.items()]
    lines += ['', f'The identified model tracks **{ratio:.1f}×** better than the nominal one and within '
              f'{vs_true:.2f}× of the true plant model.', '', '```', table, '```', '',
              'Identification report: [identification/report.md](identification/report.md).', '']
    (out / 'report.md').write_text('\n'.join(lines))
    (out / 'summary.json').write_text(json.dumps({'tracking_rms': rms, 'ratio_nominal_to_identified': ratio,
                                                  'identified_over_true': vs_true,
                                                  'identification': {k: summary[k] for k in (
                                                      'condition_number', 'base_parameters', 'rms_before',
                                                      'rms_after', 'effort_lag')}}, indent=1) + '\n')
