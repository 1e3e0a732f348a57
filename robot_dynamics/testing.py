"""Helpers for topic-level tests against robot_dynamics nodes (used by this package's tests, and
importable by users who test their own code against the nodes).

* :func:`isolate_ros` sets this process up to keep DDS on loopback with a private domain id;
* :class:`NodeProcess` starts a node's console script as its own process (own session, so it can
  be signalled as a group), with a parameters file and remaps, and stops it;
* :class:`RosProbe` is an in-process rclpy node on a private context with bounded spinning:
  publishers, message collectors and ``wait_until(predicate, timeout)``.

Nothing here sleeps a fixed time: every wait polls a condition under a deadline.
"""
from __future__ import annotations

import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import yaml

from robot_dynamics.paths import find_executable
from robot_dynamics.ros_env import localhost_environment


def isolate_ros(domain_id=None) -> dict:
    """Put this process's environment on loopback DDS with a private ``ROS_DOMAIN_ID`` (kept if
    one is already set by an outer fixture). Call before the first ``rclpy.init``."""
    env = localhost_environment(domain_id=domain_id, keep_domain=domain_id is None)
    os.environ.update(env)
    return env


def executable(name) -> str:
    """Path of one of the package's executables, found where ROS, pip or PATH put it
    (:func:`robot_dynamics.paths.find_executable`: the ament index's ``lib/robot_dynamics``
    first, so under ``colcon test`` the nodes of the install space run)."""
    return str(find_executable(name))


def write_params_file(params: dict, directory=None, node_name='/**') -> str:
    """A ROS 2 parameters YAML for ``params`` (all nodes match ``/**``)."""
    fd, path = tempfile.mkstemp(prefix='params_', suffix='.yaml', dir=directory)
    with os.fdopen(fd, 'w') as f:
        yaml.safe_dump({node_name: {'ros__parameters': params}}, f)
    return path


class NodeProcess:
    """A node's console script running as its own process.

    Args:
        name: the console script (``torque_controller``, ``simulated_plant``...).
        params: parameters, written to a params file (floats stay floats).
        remaps: {from: to} topic remaps.
        args: extra arguments before ``--ros-args``.
        env: environment (default: the current one, which :func:`isolate_ros` set up).
        log_dir: where stdout/stderr go (``<log_dir>/<name>.log``).
        cwd: the working directory (default: this process's).
        prefix: a command that runs the node, e.g. ``['ip', 'netns', 'exec', 'hostA']`` (it must
            exec the node, so that signals reach it).
    """

    def __init__(self, name, params=None, remaps=None, args=(), env=None, log_dir=None,
                 node_name=None, cwd=None, prefix=()):
        self.name = name
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix='rd_node_'))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = self.log_dir / f'{node_name or name}.log'
        cmd = [*prefix, executable(name), *args, '--ros-args']
        if params:
            cmd += ['--params-file', write_params_file(params, self.log_dir)]
        if node_name:
            cmd += ['-r', f'__node:={node_name}']
        for src, dst in (remaps or {}).items():
            cmd += ['-r', f'{src}:={dst}']
        self.cmd = cmd
        self._log = open(self.log_path, 'wb')
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=dict(os.environ if env is None else env),
                                     start_new_session=True, cwd=cwd)

    @property
    def returncode(self):
        return self.proc.poll()

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def wait_for_output(self, text, timeout=10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.proc.poll() is not None:
                return text in self.output()
            time.sleep(0.02)
        return False

    def stop(self, timeout=5.0) -> int:
        """SIGINT to the process group, then SIGKILL after ``timeout``; returns the exit code."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout)
        self._log.close()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


class RosProbe:
    """An in-process test node on its own rclpy context, spun only in bounded steps."""

    def __init__(self, name='rd_probe', domain_id=None):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = Context()
        domain = int(os.environ.get('ROS_DOMAIN_ID', '0')) if domain_id is None else domain_id
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}

    def publisher(self, msg_type, topic, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def collect(self, msg_type, topic, qos=10):
        """Subscribe and keep every message in ``self.received[topic]`` (a list)."""
        bucket = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_type, topic, bucket.append, qos)
        return bucket

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def wait_until(self, predicate, timeout=10.0) -> bool:
        """Spin until ``predicate()`` is true or ``timeout`` passes; returns the last value."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return bool(predicate())

    def send_until(self, send, predicate, timeout=10.0, every=0.5) -> bool:
        """Call ``send()`` now and again every ``every`` seconds until ``predicate()`` is true or
        ``timeout`` passes. For the first message to a new node when its effect is an answer: that
        the probe's writer has matched the node's reader says nothing of the node's writer of the
        answer, and an answer sent before that writer matched the probe's reader is lost for good
        (the message itself is not: the node's reader asks for it once it matches, so it may only
        arrive late, and more than once when sent again)."""
        deadline = time.monotonic() + timeout
        while True:
            send()
            if self.wait_until(predicate, min(every, max(0.0, deadline - time.monotonic()))):
                return True
            if time.monotonic() >= deadline:
                return False

    def wait_for_subscribers(self, publisher, count=1, timeout=10.0) -> bool:
        return self.wait_until(lambda: publisher.get_subscription_count() >= count, timeout)

    def wait_for_publishers(self, topic, count=1, timeout=10.0) -> bool:
        return self.wait_until(lambda: self.node.count_publishers(topic) >= count, timeout)

    def _call(self, srv_type, node_name, service, request, timeout):
        name = f'{node_name.rstrip("/")}/{service}'
        client = self.node.create_client(srv_type, name)
        try:
            if not self.wait_until(client.service_is_ready, timeout):
                raise TimeoutError(f'{name} is not available after {timeout} s')
            future = client.call_async(request)
            if not self.wait_until(future.done, timeout):
                raise TimeoutError(f'{name} did not answer in {timeout} s')
            return future.result()
        finally:
            self.node.destroy_client(client)

    @staticmethod
    def _messages(params):
        from rclpy.parameter import Parameter
        if isinstance(params, dict):
            return [Parameter(k, value=v).to_parameter_msg() for k, v in params.items()]
        return [p.to_parameter_msg() for p in params]

    def set_parameters(self, node_name, params, timeout=10.0):
        """Set parameters of another node through its ``set_parameters`` service (rclpy applies
        them one by one); returns the list of SetParametersResult (``successful``, ``reason``).
        ``params``: {name: value}, or a list of rclpy ``Parameter`` (e.g. a typed empty list)."""
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request(parameters=self._messages(params))
        return list(self._call(SetParameters, node_name, 'set_parameters', req, timeout).results)

    def set_parameters_atomically(self, node_name, params, timeout=10.0):
        """The ``set_parameters_atomically`` service: all of ``params`` or none; one result."""
        from rcl_interfaces.srv import SetParametersAtomically
        req = SetParametersAtomically.Request(parameters=self._messages(params))
        res = self._call(SetParametersAtomically, node_name, 'set_parameters_atomically', req, timeout)
        return res.result

    def list_parameters(self, node_name, timeout=10.0) -> list:
        """Every parameter name the node declares (``ros2 param list``)."""
        from rcl_interfaces.srv import ListParameters
        res = self._call(ListParameters, node_name, 'list_parameters', ListParameters.Request(), timeout)
        return list(res.result.names)

    def get_parameters(self, node_name, names, timeout=10.0) -> dict:
        """{name: value} from the ``get_parameters`` service, asked for ``names`` in one request as
        ``ros2 param dump`` does (rclpy answers with no values at all if one has none)."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python
        res = self._call(GetParameters, node_name, 'get_parameters', GetParameters.Request(names=list(names)),
                         timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def describe_parameters(self, node_name, names, timeout=10.0) -> dict:
        """{name: rcl_interfaces/ParameterDescriptor} (``ros2 param describe``)."""
        from rcl_interfaces.srv import DescribeParameters
        res = self._call(DescribeParameters, node_name, 'describe_parameters',
                         DescribeParameters.Request(names=list(names)), timeout)
        return {d.name: d for d in res.descriptors}

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
