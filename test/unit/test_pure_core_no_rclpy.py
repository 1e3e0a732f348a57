"""The pure core never imports rclpy (or any ROS message package) at import time.

Every module of robot_dynamics outside the ROS glue is discovered with pkgutil (so new modules
are covered as they are added) and imported in a fresh interpreter where rclpy, rosidl/rcl
runtime packages and every ``*_msgs`` / ``*_interfaces`` package are made unimportable. A second
interpreter imports the same modules normally and checks that rclpy was not loaded anyway
(a ``try: import rclpy`` fallback would pass the first check and fail this one).

ROS-side modules, allowed to use rclpy: ``robot_dynamics.ros``, ``robot_dynamics.nodes`` (thin
nodes) and ``robot_dynamics.testing`` (the test helpers' RosProbe; it imports rclpy lazily).
"""
from __future__ import annotations

import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import robot_dynamics

REPO = Path(__file__).resolve().parents[2]
# subpackages and modules that are ROS glue by design
ROS_SIDE = ('robot_dynamics.ros', 'robot_dynamics.nodes', 'robot_dynamics.testing')
# Modules of the pure core that may need rclpy at import time, each with its reason. Keep it
# empty: a pure module that needs rclpy serialisation imports it inside the function that
# serialises (e.g. robot_dynamics.bag.writer), so importing the module stays ROS-free.
EXEMPT: dict[str, str] = {}
# the pure subpackages named by the architecture; each must exist and be covered
PURE_SUBPACKAGES = ('model', 'control', 'sim', 'bag', 'analysis', 'symbolic', 'trajectory', 'identification')


def is_ros_side(name: str) -> bool:
    return any(name == r or name.startswith(r + '.') for r in ROS_SIDE)


def pure_modules() -> list[str]:
    """Every importable module of robot_dynamics (pkgutil walk), ROS glue and exemptions left out."""
    names = ['robot_dynamics']
    for info in pkgutil.walk_packages(robot_dynamics.__path__, 'robot_dynamics.',
                                      onerror=lambda name: None):
        names.append(info.name)
    return sorted(n for n in names if not is_ros_side(n) and n not in EXEMPT)


# Runs in the child. Blocks rclpy and ROS message/runtime packages with a meta-path finder
# (sys.modules[name] = None for the top-level names makes `import name` raise ImportError too).
CHILD = r'''
import importlib, importlib.abc, json, sys, traceback

BLOCK_EXACT = {"rclpy", "rosidl_runtime_py", "rosidl_parser", "rosidl_pycommon", "rpyutils",
               "rcl_interfaces", "builtin_interfaces", "unique_identifier_msgs", "rosgraph_msgs",
               "action_msgs", "lifecycle_msgs", "type_description_interfaces", "service_msgs",
               "statistics_msgs", "rmw_dds_common", "rosbag2_py", "rclpy_message_converter"}

def blocked(name):
    top = name.split(".")[0]
    return top in BLOCK_EXACT or top.endswith("_msgs") or top.endswith("_interfaces") or top.startswith("rosidl_")

class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if blocked(name):
            raise ImportError(f"{name} is blocked: the pure core must not import ROS packages")
        return None

if BLOCK:
    sys.meta_path.insert(0, Blocker())
    sys.modules["rclpy"] = None
    for probe in ("rclpy", "std_msgs.msg", "sensor_msgs.msg", "builtin_interfaces.msg"):
        try:
            importlib.import_module(probe)
        except ImportError:
            pass
        else:
            raise SystemExit(f"the blocker failed: {probe} imported")

failures = {}
for name in MODULES:
    try:
        importlib.import_module(name)
    except BaseException:
        failures[name] = traceback.format_exc()
ros_loaded = sorted(m for m, v in sys.modules.items() if v is not None and blocked(m))
print(json.dumps({"failures": failures, "ros_loaded": ros_loaded}))
'''


def start_child(modules: list[str], block: bool) -> subprocess.Popen:
    code = f'BLOCK = {block!r}\nMODULES = {modules!r}\n' + CHILD
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO)] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    return subprocess.Popen([sys.executable, '-c', code], cwd=str(REPO), env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


@pytest.fixture(scope='module')
def children():
    """Both interpreters (blocked, normal), started together: each imports sympy, pinocchio,
    matplotlib... once, so running them side by side halves the wall time on two cores."""
    modules = pure_modules()
    procs = {'blocked': start_child(modules, True), 'normal': start_child(modules, False)}
    results = {}
    for key, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        assert proc.returncode == 0, f'{key} child failed ({proc.returncode}):\n{out}\n{err}'
        results[key] = json.loads(out.strip().splitlines()[-1])
    return results


def test_discovery_covers_the_pure_subpackages():
    modules = pure_modules()
    for sub in PURE_SUBPACKAGES:
        assert f'robot_dynamics.{sub}' in modules, f'robot_dynamics.{sub} is missing'
    for name in ('robot_dynamics.model.robot_model', 'robot_dynamics.model.dh',
                 'robot_dynamics.model.lagrange', 'robot_dynamics.exceptions', 'robot_dynamics.paths',
                 'robot_dynamics.ros_env', 'robot_dynamics.cli.main'):
        assert name in modules
    assert not any(is_ros_side(m) for m in modules)
    # the exemptions are real modules and few
    assert len(EXEMPT) <= 3
    for name, reason in EXEMPT.items():
        assert reason and not is_ros_side(name)


def test_pure_core_imports_with_rclpy_blocked(children):
    result = children['blocked']
    assert not result['failures'], 'modules that need ROS packages at import time:\n' + '\n'.join(
        f'--- {name}\n{tb}' for name, tb in result['failures'].items())


def test_pure_core_does_not_load_rclpy_when_available(children):
    result = children['normal']
    assert not result['failures'], '\n'.join(f'--- {n}\n{tb}' for n, tb in result['failures'].items())
    assert result['ros_loaded'] == [], f'imported by the pure core: {result["ros_loaded"]}'
