"""The pure core never imports rclpy (or any ROS message package), at import or at call time.

Every module of robot_dynamics outside the ROS glue is discovered with pkgutil (so new modules
are covered as they are added) and imported in a fresh interpreter where rclpy, rosidl/rcl
runtime packages and every ``*_msgs`` / ``*_interfaces`` package are made unimportable. The same
interpreter then *calls* the pure code (:data:`WORKLOAD`: load a URDF and a DH model, the dynamics
terms, a control law, simulator steps, a trajectory sample, a symbolic derivation, a bag of raw
CDR bytes written, read, decoded from its schema and checked, an offline run bag written and
analysed). A second interpreter does the same with nothing blocked and checks that rclpy was
not loaded anyway (a ``try: import rclpy`` fallback would pass the first check and fail this one).

ROS-side modules, allowed to use rclpy: ``robot_dynamics.ros`` (glue, incl. rclpy's
(de)serialiser for bags, ``ros.serialization``), ``robot_dynamics.nodes`` (thin nodes),
``robot_dynamics.apps.demo`` and ``robot_dynamics.apps.soak`` (apps that start and watch nodes;
the other apps, the launcher, the lessons and the identification demo, are checked too) and
``robot_dynamics.testing`` (the test helpers' RosProbe). See README "Architecture".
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
ROS_SIDE = ('robot_dynamics.ros', 'robot_dynamics.nodes', 'robot_dynamics.testing',
            'robot_dynamics.apps.demo', 'robot_dynamics.apps.soak')
# Modules of the pure core that may need rclpy at import time, each with its reason. Keep it
# empty: what needs rclpy (message objects in and out of bags) lives in robot_dynamics.ros.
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
workload_error = None
try:
    exec(WORKLOAD, {})
except BaseException:
    workload_error = traceback.format_exc()
ros_loaded = sorted(m for m, v in sys.modules.items() if v is not None and blocked(m))
print(json.dumps({"failures": failures, "ros_loaded": ros_loaded, "workload_error": workload_error}))
'''

# What the child calls after the imports: every pure layer, end to end, on small inputs (about 3 s).
WORKLOAD = r'''
import tempfile
from pathlib import Path

import numpy as np

import robot_dynamics as rd
from robot_dynamics.analysis import analyze_bag, write_run_bag
from robot_dynamics.bag import BagWriter, cdr, check_bag, open_bag
from robot_dynamics.control.laws import Setpoint, State, make_law
from robot_dynamics.sim import Simulator
from robot_dynamics.symbolic.derivation import derive
from robot_dynamics.trajectory import build_trajectory

urdf = rd.load_model('ur5e')
q = np.linspace(0.1, 0.6, urdf.dof)
qd = np.full(urdf.dof, 0.2)
assert urdf.mass_matrix(q).shape == (urdf.dof, urdf.dof)
assert np.all(np.isfinite(urdf.inverse_dynamics(q, qd, qd)))

m = rd.load_model('planar_2r')                        # a DH table: the expression parser
q0 = np.array([0.3, -0.2])
law = make_law('computed_torque', m.copy(), kp=[40.0, 40.0], kd=[12.0, 12.0])
sim = Simulator(m.copy(), dt=1e-3, q0=q0)
setpoint = Setpoint(q=np.zeros(2), qd=np.zeros(2), qdd=np.zeros(2))
N = 200
stamps = 1_700_000_000_000_000_000 + np.arange(N, dtype=np.int64) * 1_000_000
Q, QD, TAU = np.empty((N, 2)), np.empty((N, 2)), np.empty((N, 2))
for k in range(N):
    Q[k], QD[k] = sim.q, sim.qd
    TAU[k] = law.compute(State(sim.q, sim.qd), setpoint).effort
    assert sim.step(TAU[k])
assert abs(Q[-1]).max() < abs(q0).max()

traj = build_trajectory({'joints': list(m.joint_names), 'start': [0.0, 0.0], 'max_velocity': 1.0,
                         'max_acceleration': 2.0, 'segments': [{'type': 'trapezoid', 'to': [0.5, 0.5]}]})
assert len(traj.sample(0.5)) == 3

assert derive('planar_2r').mass_matrix.shape == (2, 2)

with tempfile.TemporaryDirectory() as tmp:
    raw = [cdr.encode('sensor_msgs/msg/JointState', {'name': ['a'], 'position': [float(k)]}) for k in range(5)]
    with BagWriter(Path(tmp) / 'raw') as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k, data in enumerate(raw):
            w.write('/joint_states', data, int(stamps[k]))
    assert check_bag(Path(tmp) / 'raw') == []
    with open_bag(Path(tmp) / 'raw') as b:
        assert [x.data for x in b.messages()] == raw
        assert b.read_columns(['/joint_states'])['/joint_states'].column('position')[:, 0].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
        assert [float(msg.position[0]) for _m, msg in b.decoded()] == [0.0, 1.0, 2.0, 3.0, 4.0]
    write_run_bag(Path(tmp) / 'run', joints=list(m.joint_names), stamp_ns=stamps, q=Q, qd=QD, tau=TAU,
                  q_d=np.zeros((N, 2)), qd_d=np.zeros((N, 2)), tau_cmd=TAU, model='planar_2r')
    summary = analyze_bag(Path(tmp) / 'run', out_dir=Path(tmp) / 'report', plots=False)
    assert (Path(tmp) / 'report' / 'report.md').is_file() and summary is not None
'''


def start_child(modules: list[str], block: bool) -> subprocess.Popen:
    code = f'BLOCK = {block!r}\nMODULES = {modules!r}\nWORKLOAD = {WORKLOAD!r}\n' + CHILD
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


def test_pure_core_runs_with_rclpy_blocked(children):
    """The pure code, called (not only imported), with rclpy and the message packages unimportable."""
    assert children['blocked']['workload_error'] is None, children['blocked']['workload_error']


def test_pure_core_does_not_load_rclpy_when_called_with_rclpy_available(children):
    result = children['normal']
    assert result['workload_error'] is None, result['workload_error']
    assert result['ros_loaded'] == [], f'imported by the pure core: {result["ros_loaded"]}'
