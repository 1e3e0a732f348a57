"""The one ``main()`` every node uses (Jazzy form), with ``--help`` and clean failure."""
from __future__ import annotations

import sys

from robot_dynamics.exceptions import RobotDynamicsError


def run_node(make_node, argv=None, help_text=None, name='node') -> int:
    """Create the node, spin it until Ctrl-C/SIGTERM/shutdown, clean up; return an exit code.

    A configuration error raised while constructing the node (bad model, bad parameter) is
    printed as one line naming the problem, and the exit status is 1.
    """
    argv = list(sys.argv if argv is None else argv)
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if '-h' in own or '--help' in own:
        print(help_text() if callable(help_text) else (help_text or f'{name}: a robot_dynamics node'))
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=argv)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RobotDynamicsError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr, flush=True)
        return 1
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
