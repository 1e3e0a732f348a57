"""The `bag_player` node: not built yet (placeholder so the executable exists; see the issues)."""
import sys


def main(argv=None) -> int:
    print('bag_player: not built yet', file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
