"""The one ``main()`` every node uses (Jazzy form), with ``--help`` and clean failure."""
from __future__ import annotations

import os
import re
import sys

from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.ros.params import report_unused_overrides

USAGE_ERROR = 2      # a command line that cannot run (as argparse and the model commands)


def split_arguments(argv) -> tuple[list, list]:
    """(the node's own arguments, the command line for ``rclpy.init``) of ``argv`` (program name
    first): the own ones are those before the first ``--ros-args``; rclpy gets the program name
    and everything from ``--ros-args`` on (checked with :func:`ros_args_error`).

    Not rclpy's ``remove_ros_args`` for the own part: rcl still reads the deprecated remap syntax
    ``FROM:=TO`` outside ``--ros-args``, so it would take the values of the player's own
    ``--remap effort_commands:=/replay/effort_commands`` for ROS remaps (and ``rclpy.init``
    would apply them)."""
    argv = list(argv)
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    return argv[1:cut], argv[:1] + argv[cut:]


def ros_args_error(argv) -> str | None:
    """Why rcl refuses the command line ``argv`` (a missing or malformed params file, a bad remap
    or ``-p`` rule, an unknown ROS argument, an argument outside ``--ros-args``), in one line; None
    if it is fine (rclpy's ``remove_ros_args`` decides). Checked before ``rclpy.init``, which would
    raise a traceback instead."""
    from rclpy.utilities import remove_ros_args

    try:
        own = remove_ros_args(list(argv))
    except RuntimeError as exc:     # RCLInvalidROSArgsError, UnknownROSArgsError (rclpy's C module)
        text = str(exc)
        if type(exc).__name__ == 'UnknownROSArgsError':
            return (f'unknown ROS argument(s) {text}: after --ros-args come -p NAME:=VALUE, '
                    '--params-file FILE, -r FROM:=TO, --log-level LEVEL, ... (see --help)')
        text = re.sub(r',? at /\S+:\d+', '', text).replace('Failed to parse ROS arguments: ', '')
        m = re.search(r"'--params-file (.+?)'", text)
        if m:
            path = m.group(1)
            if not os.path.exists(path):
                return f'--params-file {path}: no such file'
            hint = ('a ROS 2 parameters file maps a node name (or /**) to ros__parameters: '
                    '{NAME: VALUE, ...}')
            try:
                from robot_dynamics.yaml_io import load_yaml_file
                data = load_yaml_file(path)
                if isinstance(data, dict) and 'launch' in data:
                    hint = ('this is a ROS 2 launch file: run it with '
                            f'`robot-dynamics launch {path}` (or ros2 launch); ' + hint)
            except Exception:        # not YAML at all: rcl's reason says so
                pass
            reason = ' '.join(text.split('Error: ', 1)[-1].split())
            return f'--params-file {path}: not a ROS 2 parameters file ({reason}); {hint}'
        if 'remap rule' in text:
            text += ' (a remap is -r FROM:=TO, e.g. -r joint_states:=/arm/joint_states)'
        elif 'parameter override rule' in text:
            text += ' (an override is -p NAME:=VALUE, e.g. -p model:=ur5e)'
        return text[0].lower() + text[1:] if text else 'bad ROS arguments'
    extra = own[1:]
    if extra:
        return (f'unrecognized argument(s) {" ".join(extra)}: this node takes --help, and ROS arguments '
                'after --ros-args (e.g. --ros-args -p NAME:=VALUE --params-file FILE)')
    return None


def run_node(make_node, argv=None, help_text=None, name='node') -> int:
    """Create the node, spin it until Ctrl-C/SIGTERM/shutdown, clean up; return an exit code.

    The node is served by :func:`robot_dynamics.ros.spin.spin`: rclpy's ``EventsExecutor``
    (public API), chosen by ``bench/bench_controller_latency.py``.

    A command line that cannot run (an unknown argument, a missing or malformed params file, a
    bad remap) is refused with one line and exit status 2; a configuration error raised while
    constructing the node (bad model, bad parameter) is printed as one line naming the problem,
    and the exit status is 1. Overrides that set nothing (a misspelled ``-p`` name, a params file
    keyed to another node) are logged as warnings.
    """
    argv = list(sys.argv if argv is None else argv)
    own, _ros = split_arguments(argv)
    if '-h' in own or '--help' in own:
        try:
            print(help_text() if callable(help_text) else (help_text or f'{name}: a robot_dynamics node'))
            sys.stdout.flush()
        except BrokenPipeError:          # `node --help | head`
            sys.stdout = None
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from robot_dynamics.ros.spin import spin

    error = ros_args_error(argv)
    if error:
        print(f'{name}: error: {error}', file=sys.stderr, flush=True)
        return USAGE_ERROR
    rclpy.init(args=argv)
    report_unused_overrides(argv)       # warnings from params.declare, before any model error
    node = None
    status = 0
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RobotDynamicsError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr, flush=True)
        status = 1
    except Exception:
        # A callback that was running when SIGINT/SIGTERM shut the context down can raise
        # (RCLError, RuntimeError: "context is not valid"): that is a clean stop, not a failure.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            for step in (getattr(node, 'close', None), node.destroy_node):
                if not callable(step):
                    continue
                try:
                    step()
                except Exception as exc:   # cleanup after a signal may find the context gone
                    if rclpy.ok():
                        print(f'{name}: error while stopping: {exc}', file=sys.stderr, flush=True)
                        status = status or 1
        rclpy.try_shutdown()
    if getattr(node, 'failed', False):      # the node stopped on an error of its own (the recorder's disk)
        status = status or 1
    return status
