"""Run every benchmark in bench/ (bench_*.py) one after the other; each prints its table and
writes bench/results/<name>.json. Extra arguments (e.g. --quick, where a bench has it) are not
passed on: run a single bench directly for its own options (`python bench/bench_X.py --help`).
bench_soak.py is the 10-minute soak of the real-time loop and the recorder (issue 16; its 60 s
version is test/integration/test_soak.py); it alone takes ~11 minutes of the run.

Benchmarks measure this machine: run them on a quiet machine, and read every max and p99 as a
property of the VM (see ../shared/notes/performance-anchors.md)."""
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    scripts = sorted(HERE.glob('bench_*.py'))
    failed = []
    for script in scripts:
        print(f'=== {script.name}', flush=True)
        t0 = time.monotonic()
        rc = subprocess.call([sys.executable, str(script)])
        print(f'=== {script.name}: exit {rc} after {time.monotonic() - t0:.0f} s', flush=True)
        if rc != 0:
            failed.append(script.name)
    if failed:
        print(f'failed: {", ".join(failed)}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
