"""``robot-dynamics bag check|info|repair``: validate, describe and repair rosbag2 MCAP bags."""
from __future__ import annotations

import sys
from pathlib import Path

from robot_dynamics.bag.errors import BagError
from robot_dynamics.cli.errors import ArgumentParser, runtime_error, usage_error


def _parser():
    p = ArgumentParser(prog='robot-dynamics bag', description=(
        'Bag tools for rosbag2 MCAP bags (a folder NAME/ with NAME_0.mcap and metadata.yaml, or a bare '
        '.mcap file).'))
    sub = p.add_subparsers(dest='cmd', metavar='COMMAND')
    c = sub.add_parser('check', help='validate a bag against what rosbag2 reads (exit 1 on findings)',
                       description='Check metadata.yaml, MCAP structure, indexes, statistics, CRCs, schemas '
                                   'and channel metadata; one line per finding; exit status 1 if any.')
    c.add_argument('bag', help='bag folder, metadata.yaml or .mcap file')
    i = sub.add_parser('info', help='files, state, duration, topics with types, counts and QoS')
    i.add_argument('bag')
    r = sub.add_parser('repair', help='rewrite a bag that was not closed (killed recorder) as a closed bag',
                       description='Read every complete chunk of a bag that was not closed and write a new '
                                   'closed bag (summary, indexes, metadata.yaml). The original is not touched.')
    r.add_argument('bag')
    r.add_argument('-o', '--output', help='new bag folder (default: <bag>_repaired)')
    return p


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    args = parser.parse_args(argv)
    if args.cmd is None:
        return usage_error('robot-dynamics bag', 'give a command: check, info or repair')
    try:
        if args.cmd == 'check':
            return _check(args.bag)
        if args.cmd == 'info':
            return _info(args.bag)
        return _repair(args.bag, args.output)
    except BagError as exc:
        return runtime_error(f'robot-dynamics bag {args.cmd}', exc)


def _check(path) -> int:
    from robot_dynamics.bag.check import check_bag
    findings = check_bag(path)
    for line in findings:
        print(line)
    if findings:
        print(f'{path}: {len(findings)} finding(s)', file=sys.stderr)
        return 1
    from robot_dynamics.bag.reader import open_bag
    with open_bag(path) as bag:
        print(f'{path}: OK ({len(bag.topics)} topics, {bag.message_count} messages, '
              f'{bag.duration_s:.3f} s; metadata, structure, indexes, statistics, CRCs, schemas '
              f'and channel metadata checked)')
    return 0


def _info(path) -> int:
    from robot_dynamics.bag.reader import open_bag
    with open_bag(path) as bag:
        print(f'bag:       {bag.path}')
        print(f'files:     {", ".join(f"{f.path.name} ({f.size} bytes)" for f in bag.files)}')
        print(f'state:     {"closed" if bag.closed else "NOT CLOSED"}')
        print(f'duration:  {bag.duration_s:.3f} s   start: {bag.start_time} ns   messages: {bag.message_count}')
        comp = sorted({c.compression or 'none' for f in bag.files for c in f.chunks})
        print(f'chunks:    {sum(len(f.chunks) for f in bag.files)} ({", ".join(comp) or "-"})')
        width = max([len(t.name) for t in bag.topics.values()] + [5])
        print('topics:')
        for t in bag.topics.values():
            rel = {p['reliability'] for p in t.qos_profiles} or {'-'}
            print(f'  {t.name.ljust(width)}  {t.type}  {t.message_count} msgs  '
                  f'{len(t.qos_profiles)} publisher(s) {"/".join(sorted(rel))}')
        rd = bag.metadata_record('robot_dynamics')
        if rd:
            print('robot_dynamics record: ' + ', '.join(f'{k}={v if len(v) < 60 else v[:57] + "..."}'
                                                         for k, v in rd.items()))
        for p in bag.problems:
            print(f'problem:   {p}')
    return 0


def _repair(path, output) -> int:
    from robot_dynamics.bag.reader import open_bag
    from robot_dynamics.bag.writer import BagWriter
    src = Path(path)
    out = Path(output) if output else src.with_name(src.name.removesuffix('.mcap') + '_repaired')
    with open_bag(src) as bag:
        with BagWriter(out) as w:
            for t in bag.topics.values():
                w.add_topic(t.name, t.type, qos_profiles=t.qos_profiles, type_hash=t.type_hash or None,
                            definition=t.definition or None)
            for f in bag.files:
                for _off, rec in f.metadata:
                    if rec.name != 'rosbag2':
                        w.add_metadata(rec.name, rec.metadata)
            for m in bag.messages(order='file'):
                w.write(m.topic, m.data, m.log_time, m.publish_time, m.sequence)
        written = w.close()
        for p in bag.problems:
            print(f'source problem: {p}')
    print(f'wrote {written.path}: {written.message_count} messages, {written.duration_s:.3f} s '
          f'({", ".join(f"{k} {v}" for k, v in written.topics.items())})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
