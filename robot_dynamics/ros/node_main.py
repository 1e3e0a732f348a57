"""The one ``main()`` every node uses (Jazzy form), with ``--help`` and clean failure."""
from __future__ import annotations

import sys

from robot_dynamics.exceptions import RobotDynamicsError


def run_node(make_node, argv=None, help_text=None, name='node') -> int:
    """Create the node, spin it until Ctrl-C/SIGTERM/shutdown, clean up; return an exit code.

    The node is served by :func:`robot_dynamics.ros.spin.spin` (rclpy's executor semantics for
    one node, without its per-callback wait-set rebuild).

    A configuration error raised while constructing the node (bad model, bad parameter) is
    printed as one line naming the problem, and the exit status is 1.
    """
    argv = list(sys.argv if argv is None else argv)
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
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

    rclpy.init(args=argv)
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
    return status
