"""A rig for hostile-input tests (issue 16): torque_controller processes (pd_gravity and
computed_torque; the fuzz adds cartesian_impedance) and a simulated_plant process, each in its own namespace so that no message of
one reaches another, and a probe that publishes typed messages or raw bytes to them, collects
every output and reads their /diagnostics counters.

Synchronisation never sleeps a fixed time: after sending, :meth:`Rig.settle` waits until a
node's ``*.received`` counters (in a /diagnostics report published after the messages were sent)
equal the number of messages sent to it on each topic, so every message has been handled.
"""
from __future__ import annotations

import math

from robot_dynamics.testing import NodeProcess, RosProbe

DEADLINE = 30.0
PLANAR = ['joint1', 'joint2']
LIMITS = [80.0, 40.0]                  # planar_2r's effort limits, N m
DIAG_PERIOD = 0.05

CONTROLLERS = {'pd': 'pd_gravity', 'ct': 'computed_torque'}
CARTESIAN = {'ci': 'cartesian_impedance'}     # a third controller, for the task-space inputs' fuzz
CONTROLLER_RECEIVED = {'joint_states': 'joint_states.received', 'setpoint': 'setpoint.received',
                       'wrench': 'wrench.received', 'joint_trajectory': 'joint_trajectory.received',
                       'pose_setpoint': 'pose_setpoint.received', 'twist_setpoint': 'twist_setpoint.received'}
# topics under the node's name (``~/...``) rather than its namespace
PRIVATE = {'joint_trajectory': 'torque_controller/joint_trajectory'}
PLANT_RECEIVED = {'effort_commands': 'commands_received', 'external_wrench': 'external_wrench_received'}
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


def jt(names=PLANAR, points=(), sec=0, nanosec=0):
    """A JointTrajectory; ``points``: (positions, velocities, accelerations, (sec, nanosec))."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    m = JointTrajectory()
    m.joint_names = list(names)
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nanosec)
    for p, v, a, (ts, tn) in points:
        pt = JointTrajectoryPoint(positions=[float(x) for x in p], velocities=[float(x) for x in v],
                                  accelerations=[float(x) for x in a])
        pt.time_from_start.sec, pt.time_from_start.nanosec = int(ts), int(tn)
        m.points.append(pt)
    return m


def pose(frame_id='', position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0), sec=0, nanosec=0):
    """A PoseStamped; ``orientation`` a quaternion (x, y, z, w)."""
    from geometry_msgs.msg import PoseStamped
    m = PoseStamped()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nanosec)
    p, o = m.pose.position, m.pose.orientation
    p.x, p.y, p.z = (float(x) for x in position)
    o.x, o.y, o.z, o.w = (float(x) for x in orientation)
    return m


def twist(frame_id='', values=(0.0,) * 6, sec=0, nanosec=0):
    """A TwistStamped; ``values`` [vx, vy, vz, wx, wy, wz]."""
    from geometry_msgs.msg import TwistStamped
    m = TwistStamped()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nanosec)
    v, w = m.twist.linear, m.twist.angular
    v.x, v.y, v.z, w.x, w.y, w.z = (float(x) for x in values)
    return m


def wrench_stamped(frame_id='', values=(0.0,) * 6, sec=0, nanosec=0):
    """A WrenchStamped; ``values`` [fx, fy, fz, mx, my, mz]."""
    from geometry_msgs.msg import WrenchStamped
    m = WrenchStamped()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec), int(nanosec)
    f, t = m.wrench.force, m.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(x) for x in values)
    return m


class Node:
    """One node process under test, its topics and its /diagnostics counters."""

    def __init__(self, rig, ns, executable, params, topics_in, topics_out, diag_name=None, received=None):
        self.rig, self.ns = rig, ns
        # a log directory per node: two processes of one executable would write one file, over each other
        self._start = lambda: NodeProcess(executable, params=dict(params, diagnostics_period=DIAG_PERIOD),
                                          remaps={'__ns': ns}, log_dir=rig.log_dir / ns.strip('/'))
        self.proc = self._start()
        self.exits = []                # (exit code, the end of the output) of every process that died
        self.fq = diag_name or f'{ns}/{executable}'   # the prefix of its /diagnostics status names
        node = rig.probe.node
        self.pubs = {t: node.create_publisher(typ, f'{ns}/{PRIVATE.get(t, t)}', 10)
                     for t, typ in topics_in.items()}
        self.out = {t: [] for t in topics_out}
        self.subs = [node.create_subscription(typ, f'{ns}/{t}', self.out[t].append, 100)
                     for t, typ in topics_out.items()]
        self.sent = dict.fromkeys(topics_in, 0)      # since the process started
        self.received_keys = {t: received[t] for t in topics_in}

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

    def restart(self):
        """A new process after this one died (keeps the probe's endpoints; counters start at 0)."""
        self.exits.append((self.proc.stop(), self.proc.output()[-3000:]))
        self.proc = self._start()
        self.sent = dict.fromkeys(self.sent, 0)
        start = len(self.rig.diag)
        ok = self.rig.probe.wait_until(lambda: not self.alive() or (
            self.matched() and self.counters(newer_than=start) is not None), DEADLINE)
        assert ok and self.alive(), f'{self.fq} did not restart:\n{self.proc.output()[-3000:]}'
        self.rig.prime(self)


class Rig:
    """``controllers``: {key: control_law} of the torque_controller processes (planar_2r)."""

    def __init__(self, log_dir, controllers=CONTROLLERS):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory

        self.log_dir = log_dir
        self.probe = RosProbe('rd_hostile_probe')
        self.diag = []
        self.probe.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 100)
        self.ctl = {}
        for key, law in controllers.items():
            gains = {} if law == 'cartesian_impedance' else dict(kp=[100.0], kd=[20.0])
            self.ctl[key] = Node(self, f'/hz_{key}', 'torque_controller',
                                 dict(model='planar_2r', control_law=law, state_timeout=0.0, **gains),
                                 {'joint_states': JointState, 'setpoint': JointState, 'wrench': WrenchStamped,
                                  'joint_trajectory': JointTrajectory, 'pose_setpoint': PoseStamped,
                                  'twist_setpoint': TwistStamped},
                                 {'effort_commands': Float64MultiArray, 'controller_state': JointState,
                                  'controller_terms': JointState}, received=CONTROLLER_RECEIVED)
        self.plant = Node(self, PLANT_NS, 'simulated_plant',
                          dict(model='planar_2r', mode='realtime', publish_rate=100.0, command_timeout=0.05,
                               publish_clock=False),
                          {'effort_commands': Float64MultiArray, 'external_wrench': WrenchStamped},
                          {'joint_states': JointState}, received=PLANT_RECEIVED)
        self.nodes = [*self.ctl.values(), self.plant]

    def ready(self):
        ok = self.probe.wait_until(lambda: all(n.matched() or not n.alive() for n in self.nodes)
                                   and all(n.counters() is not None or not n.alive() for n in self.nodes),
                                   DEADLINE)
        for n in self.nodes:
            assert n.alive(), f'{n.fq} exited:\n{n.proc.output()}'
        assert ok, 'the nodes did not come up: ' + ', '.join(n.fq for n in self.nodes if not n.matched())
        for n in self.nodes:
            self.prime(n)

    def prime(self, node):
        """Make sure both directions of every path between the probe and ``node`` are matched.

        Matched as the probe sees it is not yet matched as the node sees it (discovery is not
        symmetric). Towards the node, a message sent before is delivered seconds later (the
        reliable writer repairs it once the node's reader has matched): one malformed message
        (one byte) per input, waited for, ends that window. From the node, a one-shot answer sent
        before its writer has matched the probe's reader is lost for good: a controller is sent
        valid joint_states (a fresh stamp each, harmless) again until every one of its outputs
        has answered; the plant's joint_states are periodic and need nothing."""
        for topic in node.pubs:
            node.publish(topic, b'\x00')
        self.settle(node)
        if node is self.plant:
            return
        step, seen = [0], {t: len(v) for t, v in node.out.items()}     # a restarted node keeps its lists

        def send():
            step[0] += 1
            node.publish('joint_states', js(PLANAR, [0.1, 0.2], [0.0, 0.0], sec=1, nanosec=step[0]))
        answered = lambda: all(len(v) > seen[t] for t, v in node.out.items())
        heard = self.probe.send_until(send, lambda: answered() or not node.alive(), DEADLINE)
        assert node.alive(), f'{node.fq} exited:\n{node.proc.output()[-5000:]}'
        assert heard, f'{node.fq} did not answer joint_states on all of {list(node.out)}'
        self.settle(node)

    def settle(self, node, timeout=DEADLINE):
        """Wait until ``node`` reports, in a /diagnostics message received after this call, that
        it has received every message sent to it since it started (its ``*.received``
        counters against ``node.sent``), and return those counters. The counts are absolute, so
        messages still in flight from a failed check are waited for too."""
        keys = node.received_keys
        start = len(self.diag)

        def done():
            c = node.counters(newer_than=start)
            return c is not None and all(c[k] >= node.sent[t] for t, k in keys.items())
        ok = self.probe.wait_until(lambda: done() or not node.alive(), timeout)
        assert node.alive(), f'{node.fq} exited with {node.proc.returncode}:\n{node.proc.output()[-5000:]}'
        c = node.counters(newer_than=start)
        assert ok, f'{node.fq} did not receive everything within {timeout} s: sent {node.sent}, counters {c}'
        return c

    def base(self, node, timeout=DEADLINE):
        """(counters, sent counts) once everything sent so far has been handled."""
        return self.settle(node, timeout=timeout), dict(node.sent)

    def close(self):
        codes = {}
        for n in self.nodes:
            codes[n.fq] = n.proc.stop()
        self.probe.close()
        return codes




def rejected(counters, topic):
    """The sum of a controller's ``<topic>.rejected.*`` counters."""
    return sum(v for k, v in counters.items() if k.startswith(f'{topic}.rejected.'))


def all_finite(messages, fields):
    return all(math.isfinite(x) for m in messages for f in fields for x in getattr(m, f))
