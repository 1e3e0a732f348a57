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


# example-robot-data (a data-only cmeel wheel pinned in requirements.txt): real robot URDFs
PANDA_URDF = 'panda_description/urdf/panda.urdf'


def example_robot_data_dir():
    """``site-packages/cmeel.prefix/share/example-robot-data/robots``, or None if not installed."""
    for entry in sys.path:
        p = Path(entry) / 'cmeel.prefix' / 'share' / 'example-robot-data' / 'robots'
        if p.is_dir():
            return p
    return None


def example_robot_urdf(relative: str = PANDA_URDF) -> Path:
    """A URDF of example-robot-data (default: the Franka Panda). Raises FileNotFoundError with
    the fix when the package or the file is not there."""
    root = example_robot_data_dir()
    path = None if root is None else root / relative
    if path is None or not path.is_file():
        raise FileNotFoundError(f'example-robot-data: {relative} is not installed '
                                f'(pip install -r requirements.txt)')
    return path
