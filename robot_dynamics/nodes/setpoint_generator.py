"""The `setpoint_generator` node: not built yet (placeholder so the executable exists; see the issues)."""
import sys


def main(argv=None) -> int:
    print('setpoint_generator: not built yet', file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
