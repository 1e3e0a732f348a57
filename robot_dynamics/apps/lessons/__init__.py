"""Lessons: short, self-contained experiments that make one point of the lecture visible.

* :mod:`robot_dynamics.apps.lessons.gravity` — plain PD vs PD + gravity compensation on the geared
  single link (``robot-dynamics demo --lesson gravity``).

No rclpy here.
"""
