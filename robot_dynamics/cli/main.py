"""``robot-dynamics``: one command line for the model, the bags, the launcher and the demo.

Each subcommand lives in its own module with a ``main(argv) -> int``; this file only dispatches,
so ``robot-dynamics --help`` stays fast and a subcommand's imports are paid only when it runs.
"""
from __future__ import annotations

import importlib
import sys

# name -> (module:function, one-line help)
SUBCOMMANDS = {
    'terms': ('robot_dynamics.cli.model_cli:terms_main',
              'D(q), C(q, qd), g(q) and tau at one state (--json, --explain)'),
    'inspect': ('robot_dynamics.cli.model_cli:inspect_main',
                'joints, DH table or URDF chain, masses and limits of a model'),
    'export-urdf': ('robot_dynamics.cli.model_cli:export_urdf_main',
                    'write a DH model as a URDF with the same dynamics'),
    'models': ('robot_dynamics.cli.model_cli:models_main', 'list the bundled models'),
    'derive': ('robot_dynamics.cli.derive:main',
               'symbolic D, C, g and tau of a DH model (LaTeX, Python or JSON)'),
    'record': ('robot_dynamics.nodes.mcap_recorder:record_main', 'record topics into a rosbag2 MCAP bag'),
    'play': ('robot_dynamics.nodes.bag_player:play_main', 'replay a bag onto its topics'),
    'bag': ('robot_dynamics.cli.bag:main', 'bag tools: `bag check BAG` validates a bag'),
    'analyze': ('robot_dynamics.cli.analyze:main', 'offline analysis of a bag: figures, plots, report'),
    'launch': ('robot_dynamics.apps.launcher:main', 'start the nodes of a ROS 2 YAML launch file (as ros2 launch)'),
    'dds-profile': ('robot_dynamics.dds_profile:main',
                    'write a Fast DDS profile confining DDS to one interface address (several hosts)'),
    'demo': ('robot_dynamics.apps.demo:main', 'closed-loop demo: plant + controller + recorder + report'),
    'excite': ('robot_dynamics.cli.identify:excite_main',
               'design a Fourier excitation trajectory (minimum condition number) for identification'),
    'identify': ('robot_dynamics.cli.identify:identify_main',
                 'identify the dynamic parameters from a bag; write the model (YAML/URDF) and a report'),
}


def usage() -> str:
    width = max(len(n) for n in SUBCOMMANDS)
    lines = ['usage: robot-dynamics <command> [options]   (robot-dynamics <command> --help)', '',
             'Manipulator dynamics for ROS 2 (robot_dynamics).', '', 'commands:']
    lines += [f'  {n.ljust(width)}  {h}' for n, (_, h) in SUBCOMMANDS.items()]
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Dispatch; the error contract of :mod:`robot_dynamics.cli.errors` holds for every command."""
    from robot_dynamics.cli import errors
    argv = list(sys.argv[1:] if argv is None else argv)
    name = argv[0] if argv else ''
    try:
        status = _dispatch(argv)
        sys.stdout.flush()                 # inside the try: a closed pipe is reported here, not at exit
        return status
    except BrokenPipeError:
        errors.silence_stdout()
        return errors.BROKEN_PIPE
    except KeyboardInterrupt:
        print(f'robot-dynamics {name}: interrupted', file=sys.stderr)
        return 130
    except Exception as exc:               # what a subcommand let through: one line, status 1
        from robot_dynamics.exceptions import RobotDynamicsError
        if isinstance(exc, RobotDynamicsError):
            return errors.runtime_error(f'robot-dynamics {name}', exc)
        if isinstance(exc, OSError):       # e.g. an output file that cannot be written
            where = f' ({exc.filename})' if exc.filename else ''
            return errors.runtime_error(f'robot-dynamics {name}', f'{exc.strerror or exc}{where}')
        raise


def _dispatch(argv) -> int:
    if not argv or argv[0] in ('-h', '--help', 'help'):
        print(usage())
        return 0 if argv else 2
    if argv[0] in ('--version', '-V'):
        from robot_dynamics.version import __version__
        print(f'robot-dynamics {__version__}')
        return 0
    name, rest = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        print(f'robot-dynamics: error: unknown command {name!r}; commands: {", ".join(SUBCOMMANDS)} '
              '(see robot-dynamics --help)', file=sys.stderr)
        return 2
    target, _ = SUBCOMMANDS[name]
    module_name, func_name = target.split(':')
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith('robot_dynamics'):
            print(f'robot-dynamics {name}: not built yet ({module_name} is missing)', file=sys.stderr)
            return 1
        raise
    return int(getattr(module, func_name)(rest) or 0)


if __name__ == '__main__':
    sys.exit(main())
