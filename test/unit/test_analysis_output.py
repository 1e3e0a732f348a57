"""What a user of ``robot-dynamics analyze`` sees (issue 14): a progress line per phase on stderr
(silenced by -q), one colour per term in terms.png, the commanded-minus-applied torque, a log axis
that starts at the data, and report.md tables whose headers hold a ``|``."""
from __future__ import annotations

import re

import numpy as np
import pytest

from robot_dynamics.analysis import write_run_bag
from robot_dynamics.cli.analyze import main as analyze_main

DT_NS = 1_000_000
EPOCH = 1_750_000_000_000_000_000
JOINTS = ['joint1', 'joint2']
N = 400


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    """A 2-joint run with controller terms: `feedback` acts on both joints, `gravity` only on joint 2
    (and comes first, so a per-panel colour cycle would give `feedback` a different colour in each
    panel); the plant applies the command one sample late, minus 0.5 N m on joint 1 after t = 0.2 s."""
    path = tmp_path_factory.mktemp('analysis') / 'run'
    t = np.arange(N) * 1e-3
    q_d = np.column_stack([np.where(t > 0.05, 0.3, 0.0), 0.2 * np.sin(4 * t)])
    q = q_d - 0.01 * np.exp(-t)[:, None]
    q[0] = q_d[0]                                   # zero error at the start: the log axis must not care
    qd = np.gradient(q, t, axis=0)
    cmd = np.column_stack([2.0 + np.sin(10 * t), -1.0 + 0.5 * np.cos(10 * t)])
    applied = np.vstack([cmd[:1], cmd[:-1]])        # state k carries the torque of the answer to k - 1
    applied[t > 0.2, 0] -= 0.5
    terms = {'gravity': np.column_stack([np.zeros(N), np.full(N, -1.5)]),
             'feedback': np.column_stack([np.full(N, 1.0), np.full(N, 0.8)])}
    stamp = np.arange(N, dtype=np.int64) * DT_NS
    write_run_bag(path, joints=JOINTS, stamp_ns=stamp, q=q, qd=qd, tau=applied, log_ns=EPOCH + stamp, q_d=q_d,
                  qd_d=np.gradient(q_d, t, axis=0), tau_cmd=cmd, cs_log_ns=EPOCH + stamp + 200_000,
                  terms=terms, model='planar_2r')
    return path


@pytest.fixture(scope='module')
def report(run_bag, tmp_path_factory):
    out = tmp_path_factory.mktemp('report')
    assert analyze_main([str(run_bag), '-o', str(out), '-q']) == 0
    return out


def test_every_phase_has_a_progress_line_on_stderr_and_q_silences_it(run_bag, tmp_path, capsys):
    assert analyze_main([str(run_bag), '-o', str(tmp_path / 'a')]) == 0
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert all(re.match(r'analyze \[ *\d+\.\d s\] ', line) for line in lines), err
    text = ' '.join(lines)
    for phase in ('reading', 'figures', 'model residual', 'plots', 'report', 'done'):
        assert phase in text, f'no progress line for {phase}: {err}'
    assert 'tracking RMS' in out and 'analyze [' not in out
    assert analyze_main([str(run_bag), str(run_bag), '--labels', 'x', 'y', '--compare', '-o',
                         str(tmp_path / 'b'), '--no-plots']) == 0
    err = capsys.readouterr().err
    assert err.count('reading') == 2 and 'comparison of 2 runs' in err
    assert analyze_main([str(run_bag), '-o', str(tmp_path / 'c'), '-q', '--no-plots']) == 0
    assert capsys.readouterr().err == ''


def _line_colours(png, x_fraction=0.3):
    """Top to bottom, the most saturated pixel of each run of saturated pixels in one column."""
    import matplotlib.image
    img = matplotlib.image.imread(png)[..., :3]
    col = img[:, int(img.shape[1] * x_fraction)]
    sat = col.max(axis=1) - col.min(axis=1)
    runs, current = [], []
    for y, s in enumerate(sat):
        if s > 0.25:
            current.append(y)
        elif current:
            runs.append(current)
            current = []
    return [col[max(r, key=lambda y: sat[y])] for r in runs]


def test_a_term_has_the_same_colour_in_every_panel_of_terms_png(report):
    colours = _line_colours(report / 'terms.png')
    # joint1's panel: feedback only; joint2's panel: feedback (0.8) above gravity (-1.5)
    assert len(colours) == 3, colours
    feedback_1, feedback_2, gravity_2 = colours
    np.testing.assert_allclose(feedback_1, feedback_2, atol=0.08)
    assert np.abs(feedback_2 - gravity_2).max() > 0.3


def test_torques_png_shows_commanded_minus_applied(run_bag):
    from robot_dynamics.analysis.analyze import analyze_bag
    from robot_dynamics.analysis.plots import command_minus_applied
    s = analyze_bag(run_bag)
    lag = s.derived['effort_lag']
    assert lag == 1
    diff = command_minus_applied(s.series, lag)
    t = s.series.t
    np.testing.assert_allclose(diff[(t > 0.21) & (t < 0.39), 0], 0.5, atol=1e-9)
    np.testing.assert_allclose(diff[(t < 0.19), 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(diff[:-1, 1], 0.0, atol=1e-9)
    assert np.isnan(diff[-1]).all()                 # no applied torque after the last state


def test_torques_png_draws_the_difference_in_its_own_colour(report):
    import matplotlib.image
    img = matplotlib.image.imread(report / 'torques.png')[..., :3]
    red = np.array([0.839, 0.153, 0.157])          # tab:red, the difference
    assert (np.abs(img - red).max(axis=2) < 0.05).sum() > 100


def test_the_log_axis_starts_where_the_data_is():
    from robot_dynamics.analysis.plots import log_floor
    v = np.concatenate([[0.0, 1e-21], np.geomspace(1e-4, 1e-2, 500)])
    floor = log_floor(v)
    assert 1e-5 < floor <= 1.1e-4
    assert log_floor([0.0, np.nan]) is None


def test_compare_errors_png_axis_does_not_reach_down_to_rounding_residue(run_bag, tmp_path):
    import matplotlib
    matplotlib.use('Agg', force=True)
    from robot_dynamics.analysis import analyze_bag
    from robot_dynamics.analysis.plots import write_comparison_plots
    s = analyze_bag(run_bag)
    s.derived['error'][1] = 1e-21                   # one rounding residue, as a real run has
    import matplotlib.pyplot as plt
    seen = []
    original = plt.Axes.set_ylim

    def spy(ax, *args, **kwargs):
        if 'bottom' in kwargs:
            seen.append(kwargs['bottom'])
        return original(ax, *args, **kwargs)
    plt.Axes.set_ylim = spy
    try:
        write_comparison_plots([s], ['run'], tmp_path)
    finally:
        plt.Axes.set_ylim = original
    assert len(seen) == 1 and seen[0] > 1e-8, seen


def test_report_tables_render_with_a_bar_in_a_header(report):
    md = (report / 'report.md').read_text()
    head = next(line for line in md.splitlines() if line.startswith('| events |'))
    cells = [c for c in re.split(r'(?<!\\)\|', head)[1:-1]]
    rule = md.splitlines()[md.splitlines().index(head) + 1]
    assert len(cells) == rule.count('---') == 8, head
    assert r'p99 \|dev\| [ms]' in head


def test_the_progress_bar_writes_to_the_stderr_of_the_call_not_of_the_import(capsys):
    """An in-process caller that swaps sys.stderr (pytest's capsys does) gets the progress there:
    the default stream was bound when the module was imported, the pattern that broke demo."""
    from robot_dynamics.cli.analyze import ProgressBar
    bar = ProgressBar('reading run_0.mcap', min_total=0)
    bar(1, 4)
    bar(4, 4)
    assert 'reading run_0.mcap' in capsys.readouterr().err
