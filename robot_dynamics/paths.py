"""Where the package's shared files (config/: bundled robots, DDS profile; launch/) and its
executables live.

The same code runs from a source checkout (editable install), from a pip install
(data in ``<prefix>/share/robot_dynamics``, scripts in ``<prefix>/bin``) and from a colcon install
space (``install/robot_dynamics/share/robot_dynamics``, scripts in
``install/robot_dynamics/lib/robot_dynamics``). No rclpy import here.
"""
import os
import shutil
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


def ament_prefix(package: str = PACKAGE):
    """The install prefix of ``package`` in the ament index (``$AMENT_PREFIX_PATH``), or None."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:       # ament_index_python comes with rclpy; without it there is no index
        return None
    try:
        return Path(get_package_prefix(package))
    except (PackageNotFoundError, ValueError, OSError):     # OSError: AMENT_PREFIX_PATH unset
        return None


class ExecutableNotFound(FileNotFoundError):
    """No such executable where ROS, pip or PATH put them; the message lists where it looked."""


def executable_candidates(name: str, package: str | None = PACKAGE) -> list:
    """Where :func:`find_executable` looks for ``name``, in order."""
    places = []
    if package:
        prefix = ament_prefix(package)
        if prefix is not None:
            places.append(prefix / 'lib' / package / name)          # colcon / ROS install
    places.append(Path(sys.executable).parent / name)                 # pip / venv install
    return places


def find_executable(name: str, package: str | None = PACKAGE) -> Path:
    """Path of the executable ``name`` of ``package``, looked up as ``ros2 run`` does and then some:
    ``<ament prefix of package>/lib/<package>/<name>`` (a colcon or ROS install: the prefix comes
    from the ament index, ``$AMENT_PREFIX_PATH``), then next to this Python (a pip or venv
    install), then on ``$PATH``. Raises :class:`ExecutableNotFound` naming every place tried.
    The test helpers (:mod:`robot_dynamics.testing`), the launcher and the demo all use it."""
    places = executable_candidates(name, package)
    for path in places:
        if path.is_file() and os.access(path, os.X_OK):
            return path
    found = shutil.which(name)
    if found:
        return Path(found)
    where = ', '.join(str(p) for p in places)
    index = ('' if not package or ament_prefix(package) is not None else
             f'; {package} is not in the ament index (AMENT_PREFIX_PATH='
             f'{os.environ.get("AMENT_PREFIX_PATH", "") or "unset"}: `source install/setup.bash` after colcon build)')
    raise ExecutableNotFound(f'executable {name!r} not found: looked at {where} and on PATH{index}; '
                             f'install the package (`make venv`, `pip install .` or `colcon build`)')


def config_path(*parts) -> Path:
    """A path under the package's ``config/`` folder."""
    return share_dir().joinpath('config', *parts)


def launch_dir() -> Path:
    """``launch/``: the shipped launch files (``*.launch.yaml``, ROS 2's YAML launch format)."""
    return share_dir() / 'launch'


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
