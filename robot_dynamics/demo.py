"""The one-command demo (``make demo``). Not built yet: see the demo issue."""
import sys


def main(argv=None) -> int:
    print('demo not built yet', file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
