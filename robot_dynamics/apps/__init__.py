"""The applications: what a user runs to see the package work, built on the core and the nodes.

* :mod:`~robot_dynamics.apps.demo` - ``robot-dynamics demo`` (``make demo``): the closed loop per
  control law, recorded, analysed and compared;
* :mod:`~robot_dynamics.apps.launcher` - ``robot-dynamics launch``: ROS 2 YAML launch files
  without ros2launch;
* :mod:`~robot_dynamics.apps.lessons` - ``robot-dynamics demo --lesson``: short lessons on the
  pure simulator;
* :mod:`~robot_dynamics.apps.identify_demo` - ``robot-dynamics demo --identify``: excite,
  record, identify, control better;
* :mod:`~robot_dynamics.apps.soak` - the long-run harness of ``bench/bench_soak.py``.

The command lines themselves are in :mod:`robot_dynamics.cli`.
"""
