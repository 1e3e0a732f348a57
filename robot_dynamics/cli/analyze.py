"""``robot-dynamics analyze BAG [--model M] [-o DIR]``: figures, plots and a report of a run.

``robot-dynamics analyze A B --compare -o DIR`` analyses several bags and writes their
side-by-side comparison (``comparison.md``) next to one report folder per run.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from robot_dynamics.cli.errors import ArgumentParser, runtime_error, usage_error


class ProgressBar:
    """A progress bar on stderr for long reads (a line every 25 % when stderr is not a terminal)."""

    def __init__(self, label, stream=None, min_total=20 << 20):
        stream = stream if stream is not None else sys.stderr     # the stderr of the call, not of the import
        self.label, self.stream, self.min_total = label, stream, min_total
        self.tty = stream.isatty()
        self.last = -1
        self.t0 = time.monotonic()

    def __call__(self, done, total):
        if total < self.min_total:
            return
        share = done / total if total else 1.0
        if self.tty:
            pct = int(share * 100)
            if pct != self.last:
                bar = '#' * (pct // 4)
                print(f'\r{self.label} [{bar:<25}] {pct:3d} %  {time.monotonic() - self.t0:5.1f} s',
                      end='', file=self.stream, flush=True)
                self.last = pct
            if done >= total:
                print(file=self.stream, flush=True)
        else:
            quarter = int(share * 4)
            if quarter != self.last:
                self.last = quarter
                print(f'{self.label}: {quarter * 25} % ({time.monotonic() - self.t0:.1f} s)', file=self.stream,
                      flush=True)


def _parser():
    p = ArgumentParser(
        prog='robot-dynamics analyze', formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Analyse a recorded run (bag folder or .mcap): tracking error, step responses, torques '
                    'and saturation, controller latency, loop period and jitter, power and energy, model '
                    'residual. Prints the headline table; with -o writes report.md, summary.json, series.csv '
                    'and PNG plots.',
        epilog='Topics used: joint_states (needed), controller_state, controller_terms, setpoint, '
               'effort_commands, pose_setpoint.\nThe model (for the residual and effort limits): --model, else the one '
               'the recorder stored (robot-dynamics record --model).')
    p.add_argument('bags', nargs='+', metavar='BAG', help='bag folder(s) or .mcap file(s)')
    p.add_argument('--model', help='robot model (bundled name, DH YAML, URDF path); default: stored in the bag')
    p.add_argument('--model-joints', nargs='+', metavar='JOINT', help='URDF: the joints of the model')
    p.add_argument('-o', '--output', metavar='DIR', help='report folder (several bags: one sub-folder each)')
    p.add_argument('--compare', action='store_true', help='several bags: also write comparison.md into DIR')
    p.add_argument('--labels', nargs='+', help='names of the runs in the comparison')
    p.add_argument('--tool-frame', metavar='FRAME',
                   help="the frame whose pose is compared with pose_setpoint (default: the model's tool frame, "
                        "as the torque_controller's tool_frame parameter)")
    p.add_argument('--step-threshold', type=float, default=0.01, metavar='RAD',
                   help='a reference jump of at least this in one sample is a step (default 0.01)')
    p.add_argument('--qdd-window', type=int, default=11, metavar='N',
                   help='Savitzky-Golay window for the acceleration, samples (default 11)')
    p.add_argument('--effort-lag', type=int, metavar='N',
                   help='samples by which joint_states.effort trails its state (default: from the commands)')
    p.add_argument('--csv-rows', type=int, default=20000, metavar='N',
                   help='at most N rows in series.csv (every k-th state; 0: all)')
    p.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    p.add_argument('--json', action='store_true', help='print summary.json instead of the table')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress lines on stderr')
    return p


class Stages:
    """One progress line per phase on stderr: ``analyze [  1.2 s] figures: ...``."""

    def __init__(self, quiet=False, stream=None):
        self.quiet, self.stream = quiet, stream or sys.stderr
        self.t0 = time.monotonic()

    def __call__(self, message):
        if not self.quiet:
            print(f'analyze [{time.monotonic() - self.t0:5.1f} s] {message}', file=self.stream, flush=True)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    from robot_dynamics.analysis.analyze import analyze_bag
    from robot_dynamics.exceptions import RobotDynamicsError
    prog = 'robot-dynamics analyze'
    if args.labels and len(args.labels) != len(args.bags):
        return usage_error(prog, f'{len(args.labels)} labels for {len(args.bags)} bags')
    if args.compare and not args.output:
        return usage_error(prog, '--compare needs -o DIR')
    model = args.model
    if model and args.model_joints:
        from robot_dynamics import load_model
        try:
            model = load_model(model, joints=args.model_joints)
        except RobotDynamicsError as exc:
            return runtime_error(prog, exc)
    stage = Stages(args.quiet)
    summaries = []
    for i, bag in enumerate(args.bags):
        label = args.labels[i] if args.labels else Path(bag).name
        out = None
        if args.output:
            out = Path(args.output) if len(args.bags) == 1 else Path(args.output) / label
        try:
            s = analyze_bag(bag, model=model, out_dir=out, step_threshold=args.step_threshold,
                            qdd_window=args.qdd_window, effort_lag=args.effort_lag, plots=not args.no_plots,
                            csv_rows=args.csv_rows, label=label, stage=stage, tool_frame=args.tool_frame,
                            progress=None if args.quiet else ProgressBar(f'reading {Path(bag).name}'))
        except (RobotDynamicsError, ValueError) as exc:
            return runtime_error(prog, exc)
        except OSError as exc:
            return runtime_error(prog, f'{exc.strerror or exc} ({exc.filename or out})')
        summaries.append(s)
        if args.json:
            print(s.to_json())
        else:
            print(s.table())
            if out is not None:
                print(f'report: {out / "report.md"}  ({s.figures["timing"]["total_s"]:.2f} s)')
            print()
    if args.compare:
        from robot_dynamics.analysis.compare import compare_reports
        stage(f'comparison of {len(summaries)} runs: {Path(args.output) / "comparison.md"}')
        path = compare_reports(summaries, args.output, labels=[s.label for s in summaries],
                               plots=not args.no_plots, stage=stage)
        print(f'comparison: {path}')
    stage(f'done: {len(summaries)} run(s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
