"""A rig for hostile-input tests (issue 16): torque_controller processes (pd_gravity and
computed_torque) and a simulated_plant process, each in its own namespace so that no message of
one reaches another, and a probe that publishes typed messages or raw bytes to them, collects
every output and reads their /diagnostics counters.

Synchronisation never sleeps a fixed time: after sending, :meth:`Rig.settle` waits until a
node's ``*.received`` counters (in a /diagnostics report published after the messages were sent)
have grown by the number of messages sent on each topic, so every message has been handled.
"""
from __future__ import annotations

import math

from robot_dynamics.testing import NodeProcess, RosProbe

DEADLINE = 30.0
PLANAR = ['joint1', 'joint2']
LIMITS = [80.0, 40.0]                  # planar_2r's effort limits, N m
DIAG_PERIOD = 0.05

CONTROLLERS = {'pd': 'pd_gravity', 'ct': 'computed_torque'}
PLANT_NS = '/hz_plant'


def js(names=PLANAR, position=(), velocity=(), effort=(), sec=0, nanosec=0):
    from sensor_msgs.msg import JointState
    m = JointState()
    m.name = list(names)
    m.position = [float(x) for x in position]
    m.velocity = [float(x) for x in velocity]
    m.effort = [float(x) for x in effort]
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nanosec)
    return m


class Node:
    """One node process under test, its topics and its /diagnostics counters."""

    def __init__(self, rig, ns, executable, params, topics_in, topics_out, diag_name=None):
        self.rig, self.ns = rig, ns
        self.proc = NodeProcess(executable, params=dict(params, diagnostics_period=DIAG_PERIOD),
                                remaps={'__ns': ns}, log_dir=rig.log_dir)
        self.fq = diag_name or f'{ns}/{executable}'   # the prefix of its /diagnostics status names
        node = rig.probe.node
        self.pubs = {t: node.create_publisher(typ, f'{ns}/{t}', 10) for t, typ in topics_in.items()}
        self.out = {t: [] for t in topics_out}
        self.subs = [node.create_subscription(typ, f'{ns}/{t}', self.out[t].append, 100)
                     for t, typ in topics_out.items()]
        self.sent = dict.fromkeys(topics_in, 0)

    def matched(self):
        return (all(p.get_subscription_count() >= 1 for p in self.pubs.values())
                and all(s.get_publisher_count() >= 1 for s in self.subs))

    def publish(self, topic, msg):
        """A typed message or raw serialized bytes (rclpy's publish takes both)."""
        self.pubs[topic].publish(msg)
        self.sent[topic] += 1

    def counters(self, newer_than=0):
        """{key: value} (numbers as float) of this node's latest /diagnostics statuses."""
        for arr in reversed(self.rig.diag[newer_than:]):
            mine = [s for s in arr.status if s.name.startswith(self.fq + ':')]
            if mine:
                out = {}
                for s in mine:
                    for kv in s.values:
                        try:
                            out[kv.key] = float(kv.value)
                        except ValueError:
                            out[kv.key] = kv.value
                return out
        return None

    def alive(self):
        return self.proc.returncode is None


class Rig:
    def __init__(self, log_dir):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.log_dir = log_dir
        self.probe = RosProbe('rd_hostile_probe')
        self.diag = []
        self.probe.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 100)
        self.ctl = {}
        for key, law in CONTROLLERS.items():
            self.ctl[key] = Node(self, f'/hz_{key}', 'torque_controller',
                                 dict(model='planar_2r', control_law=law, state_timeout=0.0, kp=[100.0], kd=[20.0]),
                                 {'joint_states': JointState, 'setpoint': JointState, 'wrench': WrenchStamped},
                                 {'effort_commands': Float64MultiArray, 'controller_state': JointState,
                                  'controller_terms': JointState})
        self.plant = Node(self, PLANT_NS, 'simulated_plant',
                          dict(model='planar_2r', mode='realtime', publish_rate=100.0, command_timeout=0.05,
                               publish_clock=False),
                          {'effort_commands': Float64MultiArray}, {'joint_states': JointState},
                          diag_name='simulated_plant')   # the plant names its status without namespace
        self.nodes = [*self.ctl.values(), self.plant]

    def ready(self):
        ok = self.probe.wait_until(lambda: all(n.matched() or not n.alive() for n in self.nodes)
                                   and all(n.counters() is not None or not n.alive() for n in self.nodes),
                                   DEADLINE)
        for n in self.nodes:
            assert n.alive(), f'{n.fq} exited:\n{n.proc.output()}'
        assert ok, 'the nodes did not come up: ' + ', '.join(n.fq for n in self.nodes if not n.matched())

    def settle(self, node, received_keys, base, timeout=DEADLINE):
        """Wait until ``node`` reports (in a /diagnostics message received after this call) that
        it has received everything sent on each topic since ``base`` (counters then, and the
        ``sent`` counts then: ``base = (counters, dict(node.sent))``). Returns the counters."""
        start = len(self.diag)
        counters0, sent0 = base

        def done():
            c = node.counters(newer_than=start)
            return c is not None and all(c[k] - counters0[k] >= node.sent[t] - sent0[t]
                                         for t, k in received_keys.items())
        ok = self.probe.wait_until(lambda: done() or not node.alive(), timeout)
        assert node.alive(), f'{node.fq} exited with {node.proc.returncode}:\n{node.proc.output()[-5000:]}'
        c = node.counters(newer_than=start)
        assert ok, f'{node.fq} did not receive everything: sent {node.sent} since {sent0}, counters {c}'
        return c

    def base(self, node):
        """A fresh counters snapshot (from a report received after this call) and the sent counts."""
        start = len(self.diag)
        assert self.probe.wait_until(lambda: node.counters(newer_than=start) is not None or not node.alive(),
                                     DEADLINE)
        assert node.alive(), node.proc.output()[-5000:]
        return node.counters(newer_than=start), dict(node.sent)

    def close(self):
        codes = {}
        for n in self.nodes:
            codes[n.fq] = n.proc.stop()
        self.probe.close()
        return codes


CONTROLLER_RECEIVED = {'joint_states': 'joint_states.received', 'setpoint': 'setpoint.received',
                       'wrench': 'wrench.received'}
PLANT_RECEIVED = {'effort_commands': 'commands_received'}


def rejected(counters, topic):
    """The sum of a controller's ``<topic>.rejected.*`` counters."""
    return sum(v for k, v in counters.items() if k.startswith(f'{topic}.rejected.'))


def all_finite(messages, fields):
    return all(math.isfinite(x) for m in messages for f in fields for x in getattr(m, f))
