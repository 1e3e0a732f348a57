"""Offline analysis of recorded runs (no ROS graph; no rclpy import).

* :func:`analyze_bag` (path, model=None, out_dir=None) -> :class:`Summary`: tracking error, step
  responses, torques and saturation, controller latency, loop period and jitter, power and
  energy, model residual; with ``out_dir`` also report.md, summary.json, series.csv and plots;
* :func:`compare_reports` (runs, out_dir, labels) -> path of comparison.md: runs side by side;
* :func:`write_run_bag`: a run held in numpy arrays as a bag (simulations, tests, benchmarks).
"""
from robot_dynamics.analysis.analyze import analyze_bag, analyze_run
from robot_dynamics.analysis.compare import compare_reports
from robot_dynamics.analysis.summary import Summary, format_table


def write_run_bag(path, **kwargs):
    """See :func:`robot_dynamics.analysis.synthetic.write_run_bag`."""
    from robot_dynamics.analysis.synthetic import write_run_bag as _write
    return _write(path, **kwargs)


__all__ = ['Summary', 'analyze_bag', 'analyze_run', 'compare_reports', 'format_table', 'write_run_bag']
