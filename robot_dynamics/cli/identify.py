"""``robot-dynamics identify BAG --model MODEL -o DIR`` and ``robot-dynamics excite MODEL``."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from robot_dynamics.cli.errors import ArgumentParser, runtime_error, usage_error
from robot_dynamics.identification.parameters import FRICTION_KINDS, IdentificationError

IDENTIFY = 'robot-dynamics identify'
EXCITE = 'robot-dynamics excite'


def identify_parser():
    p = ArgumentParser(
        prog=IDENTIFY,
        description='Identify the dynamic parameters of a model from a bag (joint_states with positions, '
                    'velocities and efforts): base parameters by least squares, a physically consistent full '
                    'set near the nominal model, written in the model\'s own format (DH YAML or URDF), with '
                    'report.md, summary.json and torque plots.')
    p.add_argument('bag', help='bag folder or .mcap with joint_states')
    p.add_argument('--model', required=True, help='nominal model: bundled name, DH .yaml or URDF')
    p.add_argument('-o', '--output', required=True, help='output folder')
    p.add_argument('--validate', metavar='BAG', help='a second bag to check the identified model on')
    p.add_argument('--qdd-from', choices=('velocity', 'position'), default='velocity',
                   help='differentiate q_dot (default) or q twice, by a Savitzky-Golay filter')
    p.add_argument('--window', type=int, help='filter window in samples (odd; default 11 from velocity, 21 '
                                              'from position)')
    p.add_argument('--every', type=int, default=1, help='use every k-th sample (after the filter)')
    for kind in FRICTION_KINDS:
        p.add_argument(f'--no-{kind}', action='store_true', help=f'leave out the {kind} term of every joint')
    p.add_argument('--ols', action='store_true', help='ordinary least squares (default: weighted per '
                                                      'joint)')
    p.add_argument('--effort-lag', type=int, help='samples by which effort trails its state (default: the '
                                                  'one of 0..3 that fits best)')
    p.add_argument('--qdd-shift', type=float, choices=(0.0, 0.5), default=None,
                   help='samples by which the q_ddot estimate is moved later: 0 (at the sample) or 0.5 '
                        '(the mean '
                        'over [k, k+1], as a semi-implicit Euler plant integrates it); default: the one that '
                        'fits better')
    p.add_argument('--qr-tolerance', type=float, default=None, help='relative tolerance of the '
                                                                    'base-parameter QR')
    p.add_argument('--max-condition', type=float, default=None,
                   help='refuse data whose column-scaled condition number is above this (default 1e7)')
    p.add_argument('--no-plots', action='store_true')
    return p


def options_from(args):
    from robot_dynamics.identification.identify import Options
    kw = {'friction': tuple(k for k in FRICTION_KINDS if not getattr(args, f'no_{k}')),
          'qdd_from': args.qdd_from, 'window': args.window, 'every': args.every, 'weighted': not args.ols,
          'effort_lag': args.effort_lag, 'qdd_shift': args.qdd_shift}
    if args.qr_tolerance is not None:
        kw['qr_tolerance'] = args.qr_tolerance
    if args.max_condition is not None:
        kw['max_condition'] = args.max_condition
    return Options(**kw)


STDOUT = 'stdout'        # run_identify's default stream: sys.stdout as it is at the call


def run_identify(bag, model_source, out_dir, options, validate=None, plots=True, stream=STDOUT):
    """The whole command; returns (Identification, summary dict). The summary goes to ``stream``
    (default: the sys.stdout of the call; None: nothing)."""
    if isinstance(stream, str) and stream == STDOUT:
        stream = sys.stdout
    from robot_dynamics import load_model
    from robot_dynamics.identification.bagdata import read_joint_states
    from robot_dynamics.identification.identify import identify_run
    from robot_dynamics.identification.model_io import write_identified
    from robot_dynamics.identification.report import (
        plot_torques,
        summary_dict,
        validation_figures,
        write_report,
    )
    seconds = {}
    t0 = time.perf_counter()
    model = load_model(model_source) if isinstance(model_source, (str, Path)) else model_source
    data = read_joint_states(bag, model)
    seconds['read'] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ident = identify_run(model, data.t, data.q, data.qd, data.tau, options)
    seconds['identify'] = time.perf_counter() - t0
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header = (f'Identified by `robot-dynamics identify` from {bag} (nominal model {model.source}).\n'
              f'Base parameters: {ident.base.count}; condition number {ident.estimate.condition:.4g}.')
    written = write_identified(ident.model, out_dir, header)
    val = None
    if validate:
        val = validation_figures(ident, read_joint_states(validate, model), options)
    pngs = []
    if plots:
        from robot_dynamics.identification.report import prediction_arrays
        pngs.append(plot_torques(out_dir / 'torques_identification.png', model.joint_names,
                                 prediction_arrays(ident, data, options),
                                 f'{Path(bag).name}: identification data'))
        if val is not None:
            pngs.append(plot_torques(out_dir / 'torques_validation.png', model.joint_names, val['arrays'],
                                     f'{Path(validate).name}: validation data'))
    info = {'model': str(model.source), 'bag': str(bag), 'written': str(written), 'seconds': seconds}
    write_report(out_dir, ident, info, val, pngs)
    summary = summary_dict(ident, info, val)
    if stream is not None:
        print(format_summary(ident, summary, val), file=stream)
    return ident, summary


def format_summary(ident, summary, val=None) -> str:
    e = ident.estimate
    lines = [f'{summary["samples"]} states, {ident.derivative}',
             f'effort lag {e.lag}; {summary["parameters"]} parameters, {summary["base_parameters"]} base '
             'parameters; '
             f'condition number {e.condition:.4g} (column-scaled {e.scaled_condition:.4g})',
             f'physical set: {ident.feasible.status} (base mismatch {ident.feasible.base_mismatch:.2g})',
             '', f'{"joint":<22} {"tau RMS":>9} {"nominal":>9} {"identified":>10}'
             + (f' {"val. nominal":>12} {"val. ident.":>11}' if val else '') + '   residual RMS [N m]']
    for j, name in enumerate(ident.nominal.joint_names):
        row = f'{name:<22} {e.tau_rms[j]:9.4g} {e.rms_before[j]:9.4g} {e.rms_after[j]:10.4g}'
        if val:
            row += f' {val["rms_before"][j]:12.4g} {val["rms_after"][j]:11.4g}'
        lines.append(row)
    lines += ['', f'wrote {summary["written"]}, report.md, summary.json']
    return '\n'.join(lines)


def identify_usage_mistake(args) -> str | None:
    """What is wrong with the options themselves (exit status 2), before any file is read."""
    if args.every < 1:
        return f'--every must be >= 1, got {args.every}'
    if args.window is not None and args.window < 3:
        return f'--window must be >= 3 samples, got {args.window}'
    for name in ('qr_tolerance', 'max_condition'):
        value = getattr(args, name)
        if value is not None and not value > 0:
            return f'--{name.replace("_", "-")} must be > 0, got {value}'
    return None


def identify_main(argv=None) -> int:
    """Usage mistakes: one line, status 2; a bag, model or output that cannot be used: one line,
    status 1 (the contract of :mod:`robot_dynamics.cli.errors`)."""
    args = identify_parser().parse_args(argv)
    mistake = identify_usage_mistake(args)
    if mistake:
        return usage_error(IDENTIFY, mistake)
    from robot_dynamics.exceptions import RobotDynamicsError
    try:
        run_identify(args.bag, args.model, args.output, options_from(args), validate=args.validate,
                     plots=not args.no_plots)
    except (IdentificationError, RobotDynamicsError) as exc:
        return runtime_error(IDENTIFY, exc)
    except OSError as exc:
        return runtime_error(IDENTIFY, f'{exc.strerror or exc} ({exc.filename or args.output})')
    return 0


# --- excite ----------------------------------------------------------------------------------

def excite_parser():
    p = ArgumentParser(
        prog=EXCITE,
        description='Design a Fourier-series excitation trajectory for identification: the coefficients that '
                    'minimise the condition number of the stacked base regressor over one period, within the '
                    'position, velocity and acceleration limits. Writes a trajectory file the setpoint '
                    'generator plays, and prints the condition number next to that of the demo\'s tour.')
    p.add_argument('model', help='bundled name, DH .yaml or URDF')
    p.add_argument('-o', '--output', default=None, help='trajectory file to write (default '
                                                        '<model>_excitation.yaml)')
    p.add_argument('--harmonics', type=int, default=5, help='harmonics per joint (default 5)')
    p.add_argument('--base-frequency', type=float, default=0.1, help='Hz (period 1/f; default 0.1)')
    p.add_argument('--periods', type=int, default=1, help='periods the trajectory plays (default 1)')
    p.add_argument('--center', help='q_0 of the series, comma-separated rad (default: the tour start or '
                                    'mid-range)')
    p.add_argument('--max-velocity', type=float, default=None, help='rad/s cap below the model limits')
    p.add_argument('--max-acceleration', type=float, default=3.0, help='rad/s^2 per joint (default 3)')
    p.add_argument('--range', type=float, default=None,
                   help='half-width of the allowed swing about the centre, rad (default 1.0)')
    for kind in FRICTION_KINDS:
        p.add_argument(f'--no-{kind}', action='store_true', help=f'design without the {kind} terms')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--max-seconds', type=float, default=45.0, help='optimisation time budget (default 45 s)')
    return p


def excite_usage_mistake(args) -> str | None:
    """What is wrong with the options themselves (exit status 2), before the model is loaded."""
    if args.harmonics < 2:
        return f'--harmonics must be >= 2 (the last one is fixed by starting at rest), got {args.harmonics}'
    for name in ('base_frequency', 'max_seconds', 'max_acceleration', 'max_velocity', 'range'):
        value = getattr(args, name)
        if value is not None and not value > 0:
            return f'--{name.replace("_", "-")} must be > 0, got {value}'
    if args.periods < 1:
        return f'--periods must be >= 1, got {args.periods}'
    if args.center:
        try:
            [float(x) for x in args.center.split(',')]
        except ValueError:
            return f'--center: expected comma-separated numbers in rad, got {args.center!r}'
    return None


def excite_main(argv=None) -> int:
    """Usage mistakes: one line, status 2; a model that cannot be used, limits that leave no room, an
    output that cannot be written: one line, status 1."""
    args = excite_parser().parse_args(argv)
    mistake = excite_usage_mistake(args)
    if mistake:
        return usage_error(EXCITE, mistake)
    from robot_dynamics import load_model
    from robot_dynamics.exceptions import RobotDynamicsError
    from robot_dynamics.identification.excitation import ExcitationError, design_excitation, tour_condition
    try:
        model = load_model(args.model)
        center = None if not args.center else np.array([float(x) for x in args.center.split(',')])
        res = design_excitation(model, harmonics=args.harmonics, base_frequency=args.base_frequency,
                                center=center, max_velocity=args.max_velocity,
                                max_acceleration=args.max_acceleration, swing=args.range,
                                friction=tuple(k for k in FRICTION_KINDS if not getattr(args, f'no_{k}')),
                                seed=args.seed, max_seconds=args.max_seconds)
        out = Path(args.output or f'{model.name}_excitation.yaml')
        res.write(out, periods=args.periods)
        tour = tour_condition(model, res.friction)
    except (ExcitationError, IdentificationError, RobotDynamicsError, ValueError) as exc:
        return runtime_error(EXCITE, exc)
    except OSError as exc:
        return runtime_error(EXCITE, f'{exc.strerror or exc} ({exc.filename or args.output})')
    print(f'{model.name}: {res.harmonics} harmonics at {res.base_frequency:g} Hz (period '
          f'{1 / res.base_frequency:g} s), '
          f'{res.base_count} base parameters, {res.seconds:.1f} s of optimisation')
    print(f'condition number of the base regressor over one period: {res.condition:.4g} '
          f'(start {res.initial_condition:.4g})')
    if tour is not None:
        print(f'the demo tour ({tour[1]}): {tour[0]:.4g}')
    v, a, lo, hi = res.peaks
    print('peak |q_dot| [rad/s]:  ' + ' '.join(f'{x:.3g}' for x in v))
    print('peak |q_ddot| [rad/s^2]: ' + ' '.join(f'{x:.3g}' for x in a))
    print(f'wrote {out} (play it: setpoint_generator --ros-args -p model:={args.model} -p '
          f'trajectory_file:={out})')
    return 0
