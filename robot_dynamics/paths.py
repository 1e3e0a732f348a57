"""Where the package's shared files (config/: bundled robots, DDS profile) live.

The same code runs from a source checkout (editable install), from a pip install
(data in ``<prefix>/share/robot_dynamics``) and from a colcon install space
(``install/robot_dynamics/share/robot_dynamics``). No ROS import here.
"""
import os
import sys
from pathlib import Path

PACKAGE = 'robot_dynamics'


def share_dir() -> Path:
    """The folder that holds ``config/`` (and ``package.xml``).

    Looked up, in order: ``$ROBOT_DYNAMICS_SHARE``; the source checkout beside this module;
    ``share/robot_dynamics`` above this module (colcon install, pip prefix); ``sys.prefix``;
    every prefix on ``$AMENT_PREFIX_PATH``.
    """
    candidates = []
    env = os.environ.get('ROBOT_DYNAMICS_SHARE')
    if env:
        candidates.append(Path(env))
    here = Path(__file__).resolve().parent
    candidates.append(here.parent)  # source checkout: <repo>/robot_dynamics/paths.py
    for parent in here.parents:
        candidates.append(parent / 'share' / PACKAGE)
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / PACKAGE)
    for c in candidates:
        if (c / 'config' / 'robots').is_dir():
            return c
    raise FileNotFoundError(
        'robot_dynamics: cannot find the package share folder (config/robots); '
        'set ROBOT_DYNAMICS_SHARE to the folder that holds config/')


def config_path(*parts) -> Path:
    """A path under the package's ``config/`` folder."""
    return share_dir().joinpath('config', *parts)


def robots_dir() -> Path:
    """``config/robots``: the bundled models."""
    return config_path('robots')


def dds_profile() -> Path:
    """The Fast DDS profile that keeps DDS on loopback and shared memory."""
    return config_path('dds', 'fastdds_localhost.xml')
