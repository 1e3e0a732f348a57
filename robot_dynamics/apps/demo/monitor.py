"""The demo's monitor: an in-process rclpy node on its own context that watches the loop's graph
(the plant's simulated time and fault from ``/diagnostics``, the ``trajectory`` plan's stamp)."""
from __future__ import annotations

import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from trajectory_msgs.msg import JointTrajectory

from robot_dynamics.nodes.setpoint_generator import PLAN_QOS


class Monitor:
    """A small rclpy node on its own context: follows the plant's ``/diagnostics`` (simulated time,
    steps, fault; a few times a second — cheaper than ``/clock`` at every step) and takes the
    ``trajectory`` plan's stamp (t = 0 of the trajectory, on the simulated clock)."""

    PLANT_STATUS = 'simulated plant'

    def __init__(self, domain_id, name='demo_monitor'):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.sim_ns = 0                 # the plant's simulated time, ns
        self.updated = time.monotonic()
        self.plant = {}                 # the plant's last diagnostics values
        self.plan = None
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.node.create_subscription(JointTrajectory, 'trajectory', self._on_plan, PLAN_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True, name='demo-monitor')
        self._thread.start()

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if self.PLANT_STATUS in status.name:
                values = {kv.key: kv.value for kv in status.values}
                self.plant = values
                try:
                    t = int(round(float(values.get('sim_time', 'nan')) * 1e9))
                except ValueError:
                    continue
                if t != self.sim_ns:
                    self.sim_ns = t
                    self.updated = time.monotonic()

    def _on_plan(self, msg):
        if self.plan is None:
            self.plan = msg

    @property
    def plan_start_ns(self):
        if self.plan is None:
            return None
        return self.plan.header.stamp.sec * 1_000_000_000 + self.plan.header.stamp.nanosec

    @property
    def fault(self) -> str:
        return self.plant.get('fault', '')

    def _spin(self):
        while not self._stop and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self._stop or not self.context.ok():
                    return
                raise

    def count_subscribers(self, topic):
        return self.node.count_subscribers(topic)

    def count_publishers(self, topic):
        return self.node.count_publishers(topic)

    def close(self):
        self._stop = True
        self._thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
