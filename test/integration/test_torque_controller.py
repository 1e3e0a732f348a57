"""The torque_controller node as its own process (its console script), driven over topics.

Three controller processes serve the whole module, started together (each in its namespace):
* ``/a``: planar_2r, ``joints`` reversed (joint2, joint1), timeouts off: laws, joint orders,
  parameter service, bad input;
* ``/b``: Panda (URDF path, 7 arm joints, fingers locked), short timeouts: stale state and
  setpoint, wrench frames;
* ``/c``: planar_2r with ``use_sim_time``: timeouts follow /clock, published by the test;
* ``/d``: Panda from ``robot_description`` (URDF XML), ``gravity`` law, ``rate_hz`` timer.
Every expected effort is the pure law (robot_dynamics.control) computed here. No fixed sleeps:
each wait polls a condition under a generous deadline; the only fixed windows are the
"nothing is published for a while" checks, which cannot be observed any other way.
"""
import math

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.control import Setpoint, State, make_law
from robot_dynamics.control.laws import TERMS
from robot_dynamics.paths import example_robot_urdf
from robot_dynamics.testing import NodeProcess, RosProbe

DEADLINE = 30.0         # generous: a loaded 2-core machine, discovery up to ~3 s
PLANAR = ['joint1', 'joint2']
OUT_A = ['joint2', 'joint1']          # the `joints` parameter of /a: not the model order
KP_A, KD_A = [40.0, 30.0], [4.0, 3.0]   # in OUT_A order
PANDA = [f'panda_joint{i}' for i in range(1, 8)]


def panda_urdf():
    try:
        return example_robot_urdf()
    except FileNotFoundError as exc:
        pytest.skip(str(exc))


def js(names, position, velocity=(), effort=(), stamp=None):
    from sensor_msgs.msg import JointState
    m = JointState()
    m.name = list(names)
    m.position = [float(x) for x in position]
    m.velocity = [float(x) for x in velocity]
    m.effort = [float(x) for x in effort]
    if stamp is not None:
        m.header.stamp.sec, m.header.stamp.nanosec = int(stamp), int(round((stamp % 1) * 1e9))
    return m


def stamp_of(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class Controller:
    """One controller process and the probe's endpoints for it."""

    def __init__(self, probe, ns, params, log_dir):
        from diagnostic_msgs.msg import DiagnosticArray  # noqa: F401
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.probe = probe
        self.ns = ns
        self.name = f'{ns}/torque_controller'
        self.proc = NodeProcess('torque_controller', params=params, remaps={'__ns': ns}, log_dir=log_dir,
                                node_name=None)
        node = probe.node
        self.state_pub = node.create_publisher(JointState, f'{ns}/joint_states', 10)
        self.sp_pub = node.create_publisher(JointState, f'{ns}/setpoint', 10)
        self.wrench_pub = node.create_publisher(WrenchStamped, f'{ns}/wrench', 10)
        self.cmds, self.states, self.terms = [], [], []
        self.subs = [node.create_subscription(Float64MultiArray, f'{ns}/effort_commands', self.cmds.append, 10),
                     node.create_subscription(JointState, f'{ns}/controller_state', self.states.append, 10),
                     node.create_subscription(JointState, f'{ns}/controller_terms', self.terms.append, 10)]
        self._next_stamp = 1000.0
        # answered once: the node's controller_state/terms writers have matched the probe's readers
        self._answered = False
        self._setpoint_heard = False    # a setpoint in force once: the node's setpoint reader has matched

    def ready(self, timeout=DEADLINE):
        ok = self.probe.wait_until(lambda: self.proc.returncode is not None or (
            all(p.get_subscription_count() >= 1 for p in (self.state_pub, self.sp_pub, self.wrench_pub))
            and all(s.get_publisher_count() >= 1 for s in self.subs)), timeout)
        assert ok and self.proc.returncode is None, f'{self.name} did not come up:\n{self.proc.output()}'

    def stamp(self):
        self._next_stamp += 0.001
        return round(self._next_stamp, 3)

    def exchange(self, names, q, qd, effort=(), timeout=DEADLINE, retry=False):
        """Publish one joint_states (a fresh stamp) and return the controller_state and
        controller_terms that answer it (matched by stamp). Until this controller has answered
        once (or with ``retry``), the state is sent again, with a fresh stamp, every 0.5 s: an
        answer sent before the node's writers matched the probe's readers is lost."""
        t = [None]

        def send():
            t[0] = self.stamp()
            self.state_pub.publish(js(names, q, qd, effort, stamp=t[0]))
        answered = lambda: self._answer(t[0]) is not None or self.proc.returncode is not None
        if retry or not self._answered:
            self.probe.send_until(send, answered, timeout, every=0.5)
        else:
            send()
            self.probe.wait_until(answered, timeout)
        if self._answer(t[0]) is None:
            raise AssertionError(f'{self.name}: no answer to joint_states stamped {t[0]}:\n'
                                 f'{self.proc.output()[-3000:]}')
        self._answered = True
        return self._answer(t[0])

    def _answer(self, t):
        st = next((m for m in reversed(self.states) if abs(stamp_of(m) - t) < 1e-6), None)
        tm = next((m for m in reversed(self.terms) if abs(stamp_of(m) - t) < 1e-6), None)
        return (st, tm) if st is not None and tm is not None else None

    def set_setpoint(self, names, q, qd=(), effort=(), expect_q=None, stamp=None,
                     state=(PLANAR, [0.0, 0.0], [0.0, 0.0])):
        """Publish a setpoint and exchange states until the controller reports it as q_d. Until
        a setpoint has come in force on this controller, it is sent again (the same message)
        every half second until it is, under DEADLINE: the node's reader drops what comes before
        it has matched the probe's writer (repaired later, maybe after 200 exchanges)."""
        msg = js(names, q, qd, effort, stamp=stamp if stamp is not None else self.stamp())
        expect = list(expect_q)
        last = [None]

        def in_force():
            last[0], _ = self.exchange(*state)
            return np.allclose(last[0].position, expect, rtol=0, atol=1e-12)
        if not self._setpoint_heard:
            ok = self.probe.send_until(lambda: self.sp_pub.publish(msg), in_force, DEADLINE, every=0.5)
            assert ok, f'{self.name}: setpoint {expect} never became q_d'
            self._setpoint_heard = True
            return last[0]
        self.sp_pub.publish(msg)
        for _ in range(200):
            if in_force():
                return last[0]
        raise AssertionError(f'{self.name}: setpoint {expect} never became q_d')

    def diagnostics(self, probe, diag, newer_than=0, timeout=DEADLINE):
        """The next /diagnostics statuses of this node published after ``newer_than`` messages
        were collected: {suffix: (level, message, {key: value})}."""
        prefix = f'{self.name}: '

        def latest():
            for arr in reversed(diag[newer_than:]):
                mine = {s.name[len(prefix):]: (s.level, s.message, {kv.key: kv.value for kv in s.values})
                        for s in arr.status if s.name.startswith(prefix)}
                if mine:
                    return mine
            return None
        assert probe.wait_until(lambda: latest() is not None, timeout), f'no diagnostics from {self.name}'
        return latest()

    def fresh_diagnostics(self, probe, diag, n=2):
        """Diagnostics built after everything done so far (skip ``n`` reports)."""
        start = len(diag)
        mine = lambda: sum(1 for a in diag[start:] if any(s.name.startswith(f'{self.name}: ') for s in a.status))
        assert probe.wait_until(lambda: mine() >= n, DEADLINE)
        return self.diagnostics(probe, diag, newer_than=start)


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    log_dir = tmp_path_factory.mktemp('controllers')
    probe = RosProbe('rd_controller_probe')
    diag = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 50)
    common = {'diagnostics_period': 0.2}
    ctl = {}
    try:
        ctl['a'] = Controller(probe, '/a', dict(common, model='planar_2r', joints=OUT_A, control_law='pd_gravity',
                                                kp=KP_A, kd=KD_A, state_timeout=0.0, setpoint_timeout=0.0,
                                                reference_acceleration='zero'), log_dir)
        ctl['b'] = Controller(probe, '/b', dict(common, model=str(panda_urdf()), joints=PANDA,
                                                control_law='computed_torque', reference_acceleration='zero',
                                                state_timeout=1.0, setpoint_timeout=0.5), log_dir)
        ctl['c'] = Controller(probe, '/c', dict(common, model='planar_2r', use_sim_time=True, state_timeout=0.5),
                              log_dir)
        ctl['d'] = Controller(probe, '/d', dict(common, robot_description=panda_urdf().read_text(), joints=PANDA,
                                                control_law='gravity', rate_hz=20.0, state_timeout=0.0), log_dir)
        sim = {'t': 100.0}

        def tick():
            sec = int(sim['t'])
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = sec, int(round((sim['t'] - sec) * 1e9))
            clock_pub.publish(msg)
        clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
        probe.node.create_timer(0.05, tick)
        for c in ctl.values():
            c.ready()
        # /a: the very first state, before any setpoint (held by the law, checked below)
        first = ctl['a'].exchange(PLANAR, [0.3, -0.5], [0.2, 0.1], retry=True)
        yield {'probe': probe, 'diag': diag, 'first_a': first, 'sim': sim, 'clock_pub': clock_pub, **ctl}
    finally:
        codes = {k: c.proc.stop() for k, c in ctl.items()}
        probe.close()
    for k, code in codes.items():
        assert code == 0, f'controller {k} exited with {code}:\n{ctl[k].proc.output()}'


def planar():
    return rd.load_model('planar_2r')


def expected_a(law, q, qd, q_d, qd_d=(0.0, 0.0), ff=None, kp=KP_A, kd=KD_A, qdd=(0.0, 0.0)):
    """The pure law for /a, model order in, OUT_A order out (gains given in OUT_A order)."""
    rev = lambda v: np.asarray(v, dtype=float)[::-1]
    cmd = make_law(law, planar(), rev(kp), rev(kd)).compute(
        State(np.asarray(q, float), np.asarray(qd, float)),
        Setpoint(np.asarray(q_d, float), np.asarray(qd_d, float), np.asarray(qdd, float),
                 effort=None if ff is None else np.asarray(ff, float)))
    return cmd.effort[::-1], cmd.terms[:, ::-1]


def assert_command(ctl, answer, effort, terms=None, qdd_d=None):
    st, tm = answer
    np.testing.assert_allclose(st.effort, effort, rtol=1e-12, atol=1e-12)
    # the same numbers on effort_commands (joints order), among the last commands received
    assert ctl.probe.wait_until(lambda: any(np.allclose(c.data, effort, rtol=1e-12, atol=1e-12)
                                            for c in ctl.cmds[-5:]), DEADLINE)
    if terms is not None:
        # the torque terms, then the reference acceleration q̈_d (rad/s², not summed)
        assert list(tm.name) == [f'{t}/{j}' for t in TERMS + ('reference_acceleration',) for j in st.name]
        rows = np.reshape(tm.effort, (len(TERMS) + 1, len(st.name)))
        np.testing.assert_allclose(rows[:-1], terms, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(rows[:-1].sum(axis=0), st.effort, atol=1e-9)
        np.testing.assert_allclose(rows[-1], np.zeros(len(st.name)) if qdd_d is None else qdd_d, rtol=1e-12)


def test_holds_the_first_measured_position_before_any_setpoint(rig):
    st, tm = rig['first_a']
    assert list(st.name) == OUT_A
    np.testing.assert_array_equal(st.position, [-0.5, 0.3])      # q_d = first measured q (OUT_A order)
    np.testing.assert_array_equal(st.velocity, [0.0, 0.0])
    effort, terms = expected_a('pd_gravity', [0.3, -0.5], [0.2, 0.1], [0.3, -0.5])
    assert_command(rig['a'], rig['first_a'], effort, terms)
    assert rig['a'].proc.wait_for_output('holding the first measured position', timeout=DEADLINE)


@pytest.mark.parametrize('law', ['gravity', 'pd', 'pd_gravity', 'computed_torque'])
def test_each_law_matches_the_pure_law_with_differing_joint_orders(rig, law):
    a, probe = rig['a'], rig['probe']
    res = probe.set_parameters(a.name, {'control_law': law})
    assert res[0].successful, res[0].reason
    # setpoint in model order with feed-forward; state with an extra joint, in a third order
    q_d, qd_d, ff = [0.6, -0.2], [0.3, -0.4], [1.25, -0.75]
    a.set_setpoint(PLANAR, q_d, qd_d, ff, expect_q=q_d[::-1])
    q, qd = [0.1, 0.35], [-0.4, 0.9]
    answer = a.exchange(['joint2', 'gripper', 'joint1'], [q[1], 7.0, q[0]], [qd[1], 0.0, qd[0]])
    effort, terms = expected_a(law, q, qd, q_d, qd_d, ff)
    assert_command(a, answer, effort, terms)
    st, _ = answer
    np.testing.assert_array_equal(st.position, q_d[::-1])
    np.testing.assert_array_equal(st.velocity, qd_d[::-1])


def test_setpoints_come_in_force_at_their_stamps_whatever_the_arrival_order(rig):
    """Setpoints and states published back to back usually wait together for the controller, in
    either order: the state's command must use the setpoint stamped at or before the state, never
    one stamped for the next state (the lock-step relay sends that one just before)."""
    a, probe = rig['a'], rig['probe']
    assert probe.set_parameters(a.name, {'control_law': 'pd_gravity'})[0].successful
    state = (PLANAR, [0.1, 0.2], [0.0, 0.0])
    a.set_setpoint(PLANAR, [0.25, 0.5], expect_q=[0.5, 0.25], state=state)
    n = 60
    stamps = [a.stamp() for _ in range(2 * n + 2)]
    value = lambda k: [0.25 + 0.001 * k, 0.5]
    wrong = []

    def answered(k):
        assert probe.wait_until(lambda: a._answer(stamps[k]) is not None, DEADLINE), a.proc.output()[-2000:]
        st, _ = a._answer(stamps[k])
        if not np.array_equal(st.position, value(k)[::-1]):
            wrong.append((k, list(st.position), value(k)[::-1]))

    # 1. the relay's pattern: the next state's setpoint, then this state
    a.sp_pub.publish(js(PLANAR, value(0), stamp=stamps[0]))
    for k in range(n):
        a.sp_pub.publish(js(PLANAR, value(k + 1), stamp=stamps[k + 1]))
        a.state_pub.publish(js(*state, stamp=stamps[k]))
        answered(k)
    # 2. a setpoint stamped at the state's own time, just before it
    for k in range(n + 1, 2 * n + 1):
        a.sp_pub.publish(js(PLANAR, value(k), stamp=stamps[k]))
        a.state_pub.publish(js(*state, stamp=stamps[k]))
        answered(k)
    assert not wrong, f'{len(wrong)} of {2 * n} states answered with another setpoint: {wrong[:5]}'


def test_computed_torque_differentiates_the_velocity_setpoints(rig):
    a, probe = rig['a'], rig['probe']
    res = probe.set_parameters(a.name, {'control_law': 'computed_torque', 'reference_acceleration': 'differentiate'})
    assert all(r.successful for r in res), [r.reason for r in res]
    try:
        a.set_setpoint(PLANAR, [0.2, 0.2], [0.0, 0.0], expect_q=[0.2, 0.2], stamp=500.0)
        a.set_setpoint(PLANAR, [0.2, 0.3], [0.02, -0.01], expect_q=[0.3, 0.2], stamp=500.01)
        q, qd = [0.0, 0.0], [0.0, 0.0]
        answer = a.exchange(PLANAR, q, qd)
        qdd = (np.array([0.02, -0.01]) - 0.0) * (1e9 / 10_000_000)
        effort, terms = expected_a('computed_torque', q, qd, [0.2, 0.3], [0.02, -0.01], qdd=qdd)
        assert_command(a, answer, effort, terms, qdd_d=qdd[::-1])
        np.testing.assert_allclose(terms[TERMS.index('inertial')][::-1], planar().mass_matrix(np.zeros(2)) @ qdd)
    finally:
        probe.set_parameters(a.name, {'reference_acceleration': 'zero'})


def test_gain_change_through_the_parameter_service_and_refusals(rig):
    a, probe = rig['a'], rig['probe']
    assert probe.set_parameters(a.name, {'control_law': 'pd', 'kp': KP_A, 'kd': KD_A})[0].successful
    q_d = [0.5, 0.1]
    a.set_setpoint(PLANAR, q_d, expect_q=q_d[::-1])
    q, qd = [0.2, 0.3], [0.0, 0.0]
    before = a.exchange(PLANAR, q, qd)
    assert_command(a, before, expected_a('pd', q, qd, q_d)[0])
    # a new gain from another process: visible in the very next command
    res = probe.set_parameters(a.name, {'kp': [90.0]})
    assert res[0].successful, res[0].reason
    after = a.exchange(PLANAR, q, qd)
    assert_command(a, after, expected_a('pd', q, qd, q_d, kp=[90.0, 90.0])[0])
    assert not np.allclose(before[0].effort, after[0].effort)
    # refused, with a reason; the old value stays in force
    for params, why in [({'kp': [-1.0]}, '>= 0'), ({'kp': [1.0, 2.0, 3.0]}, '2 values'),
                        ({'kp': [math.nan]}, 'finite'), ({'control_law': 'pid'}, 'computed_torque'),
                        ({'effort_limits': [0.0]}, '> 0'), ({'state_timeout': -1.0}, '>= 0'),
                        ({'kp': 5.0}, 'DOUBLE_ARRAY'), ({'model': 'ur5e'}, 'read-only')]:
        res = probe.set_parameters(a.name, params)
        assert not all(r.successful for r in res), params
        assert any(why in r.reason for r in res), (params, [r.reason for r in res])
    still = a.exchange(PLANAR, q, qd)
    assert_command(a, still, expected_a('pd', q, qd, q_d, kp=[90.0, 90.0])[0])
    probe.set_parameters(a.name, {'kp': KP_A})


BAD_STATES = [
    ('non_finite', dict(names=PLANAR, q=[math.nan, 0.0], qd=[0.0, 0.0])),
    ('non_finite', dict(names=PLANAR, q=[0.0, 0.0], qd=[math.inf, 0.0])),
    ('non_finite', dict(names=PLANAR + ['gripper'], q=[0.0, 0.0, 0.0], qd=[0.0, 0.0, 0.0],
                        effort=[0.0, 0.0, -math.inf])),
    ('length_mismatch', dict(names=PLANAR, q=[0.0], qd=[0.0, 0.0])),
    ('length_mismatch', dict(names=PLANAR, q=[0.0, 0.0], qd=[0.0, 0.0, 0.0])),
    ('duplicate_joint', dict(names=['joint1', 'joint1'], q=[0.0, 0.0], qd=[0.0, 0.0])),
    ('missing_joint', dict(names=['joint1', 'gripper'], q=[0.0, 0.0], qd=[0.0, 0.0])),
    ('missing_velocity', dict(names=PLANAR, q=[0.0, 0.0], qd=[])),
]

BAD_SETPOINTS = [
    ('non_finite', dict(names=PLANAR, q=[math.nan, 0.0])),
    ('non_finite', dict(names=PLANAR, q=[0.0, 0.0], qd=[0.0, math.inf])),
    ('length_mismatch', dict(names=PLANAR, q=[0.0, 0.0, 0.0])),
    ('unknown_joint', dict(names=PLANAR + ['gripper'], q=[0.0, 0.0, 0.0])),
    ('duplicate_joint', dict(names=['joint2', 'joint2'], q=[0.0, 0.0])),
    ('missing_joint', dict(names=['joint2'], q=[0.0])),
    ('missing_position', dict(names=PLANAR, q=[])),
]


def test_bad_input_is_dropped_counted_logged_and_never_published(rig):
    a, probe, diag = rig['a'], rig['probe'], rig['diag']
    assert probe.set_parameters(a.name, {'control_law': 'pd_gravity'})[0].successful
    q_d = [0.4, 0.4]
    a.set_setpoint(PLANAR, q_d, expect_q=q_d)
    base = a.fresh_diagnostics(probe, diag)['inputs'][2]
    n_cmds = len(a.cmds)
    good = (PLANAR, [0.1, 0.2], [0.0, 0.0])
    for cause, bad in BAD_STATES:
        a.state_pub.publish(js(bad['names'], bad['q'], bad['qd'], bad.get('effort', ()), stamp=a.stamp()))
        a.exchange(*good)             # answered; the bad one before it was not
    # bytes that are no JointState at all (the controller reads joint_states serialized)
    a.state_pub.publish(b'\x00\x01\x00\x00\x07\x00\x00\x00')
    a.exchange(*good)
    for cause, bad in BAD_SETPOINTS:
        a.sp_pub.publish(js(bad['names'], bad['q'], bad.get('qd', ()), stamp=a.stamp()))
        st, _ = a.exchange(*good)
        np.testing.assert_array_equal(st.position, q_d)   # the setpoint in force did not change
    # setpoint outside the limits (joint2 in [-2.8, 2.8]): clamped, counted, tracked
    st = a.set_setpoint(PLANAR, [0.4, 3.5], [0.1, 0.7], expect_q=[2.8, 0.4])
    np.testing.assert_array_equal(st.velocity, [0.0, 0.1])     # the clamped joint's velocity is 0
    n_good = len(BAD_STATES) + 1 + len(BAD_SETPOINTS)
    after = a.fresh_diagnostics(probe, diag)
    inputs = after['inputs'][2]
    delta = {k: int(inputs[k]) - int(base[k]) for k in base if k.startswith(('joint_states.', 'setpoint.', 'commands'))}
    for cause in {c for c, _ in BAD_STATES}:
        assert delta[f'joint_states.rejected.{cause}'] == sum(1 for c, _ in BAD_STATES if c == cause), cause
    for cause in {c for c, _ in BAD_SETPOINTS}:
        assert delta[f'setpoint.rejected.{cause}'] == sum(1 for c, _ in BAD_SETPOINTS if c == cause), cause
    assert delta['setpoint.clamped'] == 1
    assert delta['joint_states.rejected.malformed'] == 1
    # exactly one effort_commands message per accepted joint_states message
    assert delta['joint_states.accepted'] == delta['commands'] == len(a.cmds) - n_cmds
    assert delta['joint_states.accepted'] >= n_good
    assert all(math.isfinite(x) for c in a.cmds for x in c.data)
    # a throttled warning per cause, naming the problem
    out = a.proc.output()
    for text in ('joint_states: non-finite value(s)', 'joint_states: 2 names but 1 positions',
                 "joint_states: duplicate joint name(s) ['joint1']", "joint_states: joint(s) ['joint2'] missing",
                 'joint_states: velocity is empty', 'joint_states: not a readable JointState',
                 "setpoint: unknown joint name(s) ['gripper']",
                 "setpoint: position of ['joint2'] outside the joint limits: clamped"):
        assert text in out, text
    # the reports of the periods with bad input said so (WARN, naming the counters)
    warned = [s for arr in diag for s in arr.status
              if s.name == f'{a.name}: inputs' and s.level == b'\x01']
    assert any('joint_states.rejected.non_finite' in s.message for s in warned)


def test_diagnostics_report_the_loop(rig):
    a, probe, diag = rig['a'], rig['probe'], rig['diag']
    for k in range(20):
        a.exchange(PLANAR, [0.1, 0.2 + 0.01 * k], [0.0, 0.0])
    d = a.fresh_diagnostics(probe, diag, n=1)
    level, message, loop = d['control loop']
    for key in ('compute_time_median_us', 'latency_stamp_to_publish_p99_ms', 'state_period_mean_ms',
                'state_jitter_std_ms', 'saturation_share/joint1', 'saturation_share_total/joint2'):
        assert key in loop, key
    assert float(loop['compute_time_median_us']) > 0
    assert loop['mode'] in ('tracking', 'holding')
    _, _, kin = d['kinematics']
    assert float(kin['manipulability']) > 0 and float(kin['smallest_singular_value']) > 0
    # the stretched-out planar arm is singular: WARN
    a.exchange(PLANAR, [0.1, 0.0], [0.0, 0.0])
    d = a.fresh_diagnostics(probe, diag, n=1)
    assert d['kinematics'][0] == b'\x01' and 'near a singularity' in d['kinematics'][1]


def test_panda_computed_torque_and_wrench_frames(rig):
    b, probe = rig['b'], rig['probe']
    from geometry_msgs.msg import WrenchStamped
    assert probe.set_parameters(b.name, {'setpoint_timeout': 0.0})[0].successful   # no stale setpoint here
    model = rd.load_model(panda_urdf(), joints=PANDA)
    q = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.6, 0.7])
    qd = np.array([0.1, 0.0, -0.2, 0.1, 0.0, 0.3, 0.0])
    names = PANDA + ['panda_finger_joint1', 'panda_finger_joint2']
    qf, qdf = list(q) + [0.02, 0.02], list(qd) + [0.0, 0.0]
    q_d = q + 0.05
    b.set_setpoint(PANDA, q_d, expect_q=q_d, state=(names, qf, qdf))
    W = np.array([0.0, 5.0, -10.0, 0.0, 0.3, 0.0])
    for frame in ('', 'panda_link0'):
        w = WrenchStamped()
        w.header.frame_id = frame
        w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = W[:3]
        w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = W[3:]
        b.wrench_pub.publish(w)
        ct = make_law('computed_torque', model, 400.0, 40.0)     # the default gains: omega 20 rad/s, zeta 1
        expected = ct.compute(State(q, qd), Setpoint(q_d, np.zeros(7), np.zeros(7), wrench=W))
        for _ in range(100):      # the wrench arrives on its own topic: wait until it is in force
            answer = b.exchange(names, qf, qdf)
            if np.allclose(answer[1].effort[TERMS.index('wrench') * 7:(TERMS.index('wrench') + 1) * 7],
                           expected.term('wrench'), rtol=1e-12, atol=1e-12):
                break
        assert_command(b, answer, expected.effort, expected.terms)
    w.header.frame_id = 'panda_hand'     # moves with the arm: refused
    b.wrench_pub.publish(w)
    assert probe.wait_until(lambda: 'not a frame fixed to the base' in b.proc.output(), DEADLINE)
    w = WrenchStamped()
    b.wrench_pub.publish(w)               # zeros clear it
    assert probe.set_parameters(b.name, {'setpoint_timeout': 0.5})[0].successful


def test_stale_joint_states_zero_effort_once_then_silence_then_resume(rig):
    b, probe = rig['b'], rig['probe']
    names = PANDA
    q = [0.0, -0.3, 0.0, -2.0, 0.0, 1.7, 0.7]
    b.exchange(names, q, [0.0] * 7)
    n = len(b.cmds)
    # no more states: after state_timeout (1 s) one zero command, then nothing
    assert probe.wait_until(lambda: len(b.cmds) > n, DEADLINE), b.proc.output()[-2000:]
    assert list(b.cmds[n].data) == [0.0] * 7
    assert b.proc.wait_for_output('joint_states stale', timeout=DEADLINE)
    probe.spin_for(1.5)
    assert len(b.cmds) == n + 1, 'commands published while stopped'
    d = b.fresh_diagnostics(probe, rig['diag'], n=1)
    assert d['control loop'][0] == b'\x02' and d['control loop'][2]['mode'] == 'stopped_stale_state'
    # fresh data: one command again, holding the position measured now
    q2 = [0.1, -0.2, 0.0, -1.9, 0.0, 1.6, 0.6]
    st, _ = b.exchange(names, q2, [0.0] * 7)
    np.testing.assert_array_equal(st.position, q2)
    assert b.proc.wait_for_output('resumed', timeout=DEADLINE)


def test_stale_setpoint_holds_the_last_measured_position(rig):
    b, probe = rig['b'], rig['probe']
    q0 = [0.0, -0.3, 0.0, -2.0, 0.0, 1.7, 0.7]
    q_d = [0.2, -0.3, 0.0, -2.0, 0.0, 1.7, 0.7]
    b.set_setpoint(PANDA, q_d, expect_q=q_d, state=(PANDA, q0, [0.0] * 7))
    # keep the states coming (the arm "moves"); no more setpoints: after 0.5 s the controller
    # holds the position it measured at that moment
    held = None
    for k in range(2000):
        qk = list(q0)
        qk[0] = 0.001 * k
        st, _ = b.exchange(PANDA, qk, [0.0] * 7)
        if not np.allclose(st.position, q_d):
            held = qk
            break
        probe.spin_for(0.01)
    assert held is not None, 'the setpoint never went stale'
    np.testing.assert_array_equal(st.position, held)
    st, _ = b.exchange(PANDA, [0.5] + q0[1:], [0.0] * 7)
    np.testing.assert_array_equal(st.position, held)          # held, not followed
    assert b.proc.wait_for_output('setpoint older than setpoint_timeout', timeout=DEADLINE)


def test_use_sim_time_timeouts_follow_clock(rig):
    c, probe, sim = rig['c'], rig['probe'], rig['sim']
    clock_pub = rig['clock_pub']
    assert probe.wait_for_subscribers(clock_pub, 1, DEADLINE)
    probe.spin_for(0.5)                           # /clock at 100 s has reached the node
    c.exchange(PLANAR, [0.2, 0.2], [0.0, 0.0])
    probe.spin_for(0.3)
    st, _ = c.exchange(PLANAR, [0.2, 0.2], [0.0, 0.0])
    n = len(c.cmds)
    probe.spin_for(1.5)                           # wall time passes, /clock does not: not stale
    assert len(c.cmds) == n
    sim['t'] = 101.0                              # 1 s of simulated time: stale
    assert probe.wait_until(lambda: len(c.cmds) > n, DEADLINE), c.proc.output()[-2000:]
    assert list(c.cmds[n].data) == [0.0, 0.0]
    # the zero command's controller_state is stamped with the node clock: simulated time
    assert probe.wait_until(lambda: any(abs(stamp_of(m) - 101.0) < 0.2 for m in c.states), DEADLINE)


def test_robot_description_and_the_rate_timer(rig):
    d, probe = rig['d'], rig['probe']
    model = rd.load_model(panda_urdf(), joints=PANDA)
    q = np.array([0.3, -0.6, 0.1, -2.1, 0.2, 1.4, 0.5])
    st, _ = d.exchange(PANDA, q, np.zeros(7))
    g = model.gravity_torque(q)
    np.testing.assert_allclose(st.effort, g, rtol=1e-12, atol=1e-12)
    n, t = len(d.cmds), stamp_of(st)
    # no more joint_states: the 20 Hz timer keeps commanding from the latest state
    assert probe.wait_until(lambda: len(d.cmds) >= n + 5, DEADLINE)
    for c in d.cmds[n:n + 5]:
        np.testing.assert_allclose(c.data, g, rtol=1e-12, atol=1e-12)
    assert all(abs(stamp_of(m) - t) < 1e-6 for m in d.states[-3:])   # stamped with the answered state


@pytest.mark.parametrize('params, expected', [
    ({'model': '/nonexistent/arm.urdf'}, ['/nonexistent/arm.urdf', 'no such file']),
    ({'model': 'BAD_DH'}, ['bad_arm.yaml', "field 'mass'", 'must be > 0']),
    ({'model': 'planar_2r', 'kp': [-1.0]}, ["parameter 'kp'", '>= 0']),
    ({'model': 'planar_2r', 'joints': ['joint1', 'elbow']}, ["unknown: ['elbow']"]),
])
def test_configuration_errors_exit_1_with_the_file_and_the_problem(launch, tmp_path, params, expected):
    if params.get('model') == 'BAD_DH':
        text = (rd.paths.robots_dir() / 'planar_2r.yaml').read_text().replace('mass: 2.0', 'mass: -2.0')
        (tmp_path / 'bad_arm.yaml').write_text(text)
        params = dict(params, model=str(tmp_path / 'bad_arm.yaml'))
    proc = launch('torque_controller', params=params)
    proc.proc.wait(timeout=60)
    out = proc.output()
    assert proc.returncode == 1, out
    assert 'torque_controller: error:' in out
    for text in expected:
        assert text in out, (text, out)
