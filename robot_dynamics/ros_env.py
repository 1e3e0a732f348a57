"""The environment every ROS process started by robot_dynamics runs in (no rclpy import).

DDS stays on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` plus the shipped Fast DDS
profile (shared memory + UDPv4 on 127.0.0.1 only, builtin transports off), and a private
``ROS_DOMAIN_ID`` so other ROS users on the machine are neither heard nor disturbed.
The launcher, the demo, the test fixtures and the benchmarks all use :func:`localhost_environment`.
"""
from __future__ import annotations

import os
import random

from robot_dynamics.paths import dds_profile

# ROS 2 allows domain ids 0..101 on Linux with the default port mapping; 0 is everybody's default.
DOMAIN_ID_RANGE = (1, 101)


def pick_domain_id(rng=None) -> int:
    """A random domain id in 1..101 (never 0, the default every other ROS process uses)."""
    rng = rng or random.SystemRandom()
    return rng.randint(*DOMAIN_ID_RANGE)


def localhost_environment(base=None, domain_id=None, keep_domain=False) -> dict:
    """A copy of ``base`` (default ``os.environ``) set up to keep DDS on loopback.

    Args:
        base: the environment to start from.
        domain_id: the ``ROS_DOMAIN_ID`` to use; default: a fresh random one unless
            ``keep_domain`` is set and ``base`` already has one.
        keep_domain: keep an existing ``ROS_DOMAIN_ID`` from ``base``.
    """
    env = dict(os.environ if base is None else base)
    profile = str(dds_profile())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['FASTDDS_DEFAULT_PROFILES_FILE'] = profile
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = profile
    env['RMW_IMPLEMENTATION'] = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if domain_id is None:
        domain_id = int(env['ROS_DOMAIN_ID']) if keep_domain and env.get('ROS_DOMAIN_ID') else pick_domain_id()
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    if not any(env.get(k) for k in ('HOME', 'ROS_HOME', 'ROS_LOG_DIR')):
        env['ROS_LOG_DIR'] = os.path.join(os.getcwd(), 'log')   # rclpy.init() needs one of them
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def apply_localhost_environment(domain_id=None, keep_domain=True) -> dict:
    """Set up ``os.environ`` of this process (before ``rclpy.init``) to keep DDS on loopback."""
    env = localhost_environment(domain_id=domain_id, keep_domain=keep_domain)
    os.environ.update(env)
    return env
