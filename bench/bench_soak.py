#!/usr/bin/env python3
"""Soak: the real-time loop and a recorder for 10 minutes (issue 16), as four processes:
``simulated_plant`` (realtime, 1 kHz, UR5e), ``torque_controller`` (computed torque, 10 rad/s:
see ``soak.KP``), ``setpoint_generator`` (the UR5e tour, looping) and ``mcap_recorder``
(joint_states, effort_commands, controller_state, /diagnostics). The harness is :mod:`robot_dynamics.apps.soak`
(``test/integration/test_soak.py`` runs it for 60 s).

Every ``--interval`` s: RSS (``/proc/PID/status`` VmRSS) and CPU share (``/proc/PID/stat``
utime + stime over the interval; 1.0 = one core) of each process; afterwards, from the bag: the
plant's on-time share per interval (answered cycles / cycles) and loop statistics, the
controller's compute time, and the recorder's losses (gaps in the publishers' sequence numbers).

Pass (exit status 0): every process's RSS grew at most 5 MB from the first sample at or after
``--growth-from`` s (default 60: the first minute is warm-up) to the end, no message lost on
joint_states / effort_commands / controller_state (reliable, publisher depth 1000, recorder depth
1000: the depths of doc/bags.md), every process alive, no plant fault, no non-finite value.
Timing figures (on-time share, jitter) are reported, not judged: they are the shared VM's.

Writes a table to stdout, bench/results/soak.json and bench/results/soak.png.

    python bench/bench_soak.py [--duration 600] [--interval 30] [--growth-from 60]
        [--json PATH] [--png PATH] [--keep-bag DIR]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))   # the source tree, when run from a checkout

from robot_dynamics.apps import soak  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--duration', type=float, default=600.0, help='s of soak after start-up (default 600)')
    p.add_argument('--interval', type=float, default=30.0, help='s between samples (default 30)')
    p.add_argument('--growth-from', type=float, default=60.0,
                   help='RSS growth is judged from the first sample at or after this time, s (default 60)')
    p.add_argument('--max-growth-mb', type=float, default=5.0, help='RSS growth limit per process, MB')
    p.add_argument('--kp', type=float, nargs='+', default=soak.KP, help='computed torque K_p, 1/s^2')
    p.add_argument('--kd', type=float, nargs='+', default=soak.KD, help='computed torque K_d, 1/s')
    p.add_argument('--json', default=str(HERE / 'results' / 'soak.json'))
    p.add_argument('--png', default=str(HERE / 'results' / 'soak.png'))
    p.add_argument('--keep-bag', metavar='DIR', help='keep the bag and node logs in DIR')
    a = p.parse_args(argv)
    if a.interval <= 0 or a.duration < a.interval:
        p.error('--interval must be > 0 and --duration at least one interval')
    if a.growth_from > a.duration:
        p.error(f'--growth-from {a.growth_from:g} is after the end of the run ({a.duration:g} s)')

    from robot_dynamics.testing import isolate_ros
    env = isolate_ros()
    print(f'soak: {a.duration:g} s, a sample every {a.interval:g} s, ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]}',
          flush=True)
    result = soak.run_soak(duration=a.duration, interval=a.interval, out_dir=a.keep_bag,
                           keep_bag=bool(a.keep_bag), log=lambda line: print(line, flush=True),
                           kp=a.kp, kd=a.kd)
    v = soak.verdicts(result, a.growth_from, a.max_growth_mb * 2**20)
    result['verdict'] = v
    result['growth_from_s'] = a.growth_from
    print(soak.table(result, a.growth_from))
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(result, indent=1, default=str))
    soak.plot(result, a.png)
    print(f'wrote {a.json}, {a.png}')
    return 0 if v['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())
