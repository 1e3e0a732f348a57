"""The loop closed: simulated_plant and torque_controller as two processes (UR5e unless said).

The plant runs in lockstep and the controller on its /clock (``use_sim_time``), so each state
is answered by a command computed from it and the runs are as fast as the two processes can
exchange messages. Measured on the figures below (2-core VM; the numbers in the docstrings are
from the pure simulation of the same loop, which the ROS runs reproduce):

* pd_gravity, step of up to 0.37 rad on every joint: within 1e-3 rad and 1e-2 rad/s of the
  setpoint after 1.5 s (the pure loop: 3.6e-4 rad after 1 s, 4.5e-6 rad after 2 s);
* computed_torque on a perfect model, 0.3 rad sine at 0.25 Hz on every joint: the tracking error
  stays below 1e-3 rad (measured 2.7e-4 to 4.4e-4; the pure loop: 3.7e-5 rad when every setpoint
  reaches the controller before the state of its time, 4.7e-4 rad when every one is a step
  late; the ROS run mixes the two, see tracking_error);
* the same with the plant 10 % heavier (mass_scale 1.1): 9.6e-3 rad (pure loop too), 22 to 35
  times the perfect-model error of the ROS runs; asserted: above 4e-3 rad and 5 times;
* the same lockstep run twice gives bit-identical joint states: the controller gets its step
  setpoint, and confirms it in its /diagnostics, before the plant starts, so nothing races.
"""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from test.integration.test_simulated_plant import PLANT, latest_diagnostics, stamp_ns, wait

CONTROLLER = 'torque_controller'
UR5E_START = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
UR5E_GOAL = [0.4, -1.2, 1.2, -1.2, -1.3, 0.3]
# per-joint PD gains for UR5e's inertias (shoulder ~2.6 kg m^2 ... wrist 3 ~2.6e-4 kg m^2)
UR5E_KP = [400.0, 400.0, 200.0, 40.0, 40.0, 10.0]
UR5E_KD = [40.0, 40.0, 20.0, 2.0, 2.0, 0.3]
SINE_AMPLITUDE, SINE_HZ = 0.3, 0.25


def controller_counter(messages, key, node=CONTROLLER):
    """A counter from the controller's 'inputs' diagnostics (None before the first)."""
    for msg in reversed(messages):
        for status in msg.status:
            if status.name.endswith(f'{node}: inputs'):
                for kv in status.values:
                    if kv.key == key:
                        return float(kv.value)
    return None


def start_controller(launch, probe, setpoint, **params):
    """The controller on /clock, given ``setpoint`` (position, velocity) before any state, and
    confirmed: its diagnostics count the setpoint as accepted."""
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    ctl = launch(CONTROLLER, params={'model': 'ur5e', 'use_sim_time': True, 'publish_terms': False,
                                     **params})
    pub = probe.publisher(JointState, 'setpoint')
    wait(probe, ctl, lambda: pub.get_subscription_count() >= 1, 60)
    msg = JointState(name=['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
                           'wrist_2_joint', 'wrist_3_joint'], position=list(setpoint[0]),
                     velocity=list(setpoint[1]))
    sent_until_accepted(probe, ctl, pub, msg, diags)
    return ctl, pub, msg


def sent_until_accepted(probe, ctl, pub, msg, diags):
    """``msg`` on ``pub`` again every second until the controller's diagnostics count a setpoint
    as accepted (the same setpoint: harmless): the node's reader drops what comes before it has
    matched the probe's writer, which 'matched' on the probe's side does not say."""
    accepted = lambda: (controller_counter(diags, 'setpoint.accepted') or 0) >= 1 or ctl.returncode is not None
    assert probe.send_until(lambda: pub.publish(msg), accepted, 30, every=1.0) and ctl.returncode is None, \
        ctl.output()


# The test process records every state of a lock-step run (~2000 states/s); a reliable writer
# with a short keep-last history overwrites what a slow reader has not acknowledged yet, so the
# plant's history and the recorder's queue are made deep enough for the whole run.
DEEP = 5000


def record_states(probe):
    states = []
    probe.node.create_subscription(
        JointState, 'joint_states',
        lambda m: states.append((stamp_ns(m.header.stamp), tuple(m.position), tuple(m.velocity),
                                 tuple(m.effort))), DEEP)
    return states


def step_response(launch, probe, steps=1700):
    """pd_gravity from UR5E_START to the step setpoint UR5E_GOAL, lockstep, 1.7 s."""
    ctl, _, _ = start_controller(launch, probe, (UR5E_GOAL, [0.0] * 6), control_law='pd_gravity',
                                 kp=UR5E_KP, kd=UR5E_KD)
    states = record_states(probe)
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'ur5e', 'initial_positions': UR5E_START,
                                  'qos_depth': DEEP, 'lockstep_subscribers': 2})   # controller + recorder
    wait(probe, plant, lambda: len(states) >= steps, 120)
    plant.stop()
    ctl.stop()
    return states[:steps]


def test_pd_gravity_settles_at_a_step_setpoint_and_repeats_bit_for_bit(launch, probe):
    first = step_response(launch, probe)
    goal = np.array(UR5E_GOAL)
    q = np.array([s[1] for s in first])
    qd = np.array([s[2] for s in first])
    t = np.array([s[0] for s in first]) * 1e-9
    assert t[-1] == pytest.approx(1.699)
    settled = t >= 1.5
    assert np.abs(q[settled] - goal).max() < 1e-3
    assert np.abs(qd[settled]).max() < 1e-2
    assert np.abs(q[0] - goal).max() > 0.3       # it did have somewhere to go
    # the same run again: every joint state identical, bit for bit
    second = step_response(launch, probe)
    assert first == second


def sine(t):
    w = 2.0 * math.pi * SINE_HZ
    a = SINE_AMPLITUDE
    return np.array(UR5E_START) + a * math.sin(w * t), np.full(6, a * w * math.cos(w * t))


def tracking_error(launch, probe, mass_scale, seconds=3.0):
    """computed_torque following the sine; returns max |q_ref(t_k) − q_k| over the run. The
    plant starts on the trajectory (position and velocity).

    A setpoint stream from the test process on its own would fall behind a loop that runs at
    two thousand steps a second on two loaded cores. So the test sits on the state wire (the
    plant's joint_states is remapped to `plant_states` and passed on by the test): it publishes
    the setpoint of t_k, then passes state k on. The controller may still take the state before
    the setpoint (two topics), so each state is tracked against the setpoint of its own time or
    of the step before: a lag of at most one step, 4.7e-4 rad at this trajectory's top speed."""
    ctl, pub, msg = start_controller(launch, probe, sine(0.0), control_law='computed_torque',
                                     kp=[400.0], kd=[40.0])
    states = []
    relay = probe.publisher(JointState, 'joint_states', DEEP)

    def on_state(m):
        k_ns = stamp_ns(m.header.stamp)
        states.append((k_ns, np.array(m.position)))
        q_d, qd_d = sine(k_ns * 1e-9)
        msg.header.stamp = m.header.stamp
        msg.position, msg.velocity = q_d.tolist(), qd_d.tolist()
        pub.publish(msg)
        relay.publish(m)

    sub = probe.node.create_subscription(JointState, 'plant_states', on_state, DEEP)
    plant = launch(PLANT, params={'mode': 'lockstep', 'model': 'ur5e', 'mass_scale': mass_scale, 'qos_depth': DEEP,
                                  'initial_positions': sine(0.0)[0].tolist(),
                                  'initial_velocities': sine(0.0)[1].tolist()},
                   remaps={'joint_states': 'plant_states'})
    n = int(round(seconds / 1e-3))
    wait(probe, plant, lambda: len(states) >= n, 120)
    plant.stop()
    ctl.stop()
    probe.node.destroy_subscription(sub)
    probe.node.destroy_publisher(relay)
    return max(np.abs(sine(k * 1e-9)[0] - q).max() for k, q in states[:n])


def test_computed_torque_tracks_on_a_perfect_model_and_degrades_with_a_heavier_plant(launch, probe):
    perfect = tracking_error(launch, probe, mass_scale=1.0)
    assert perfect < 1e-3
    heavy = tracking_error(launch, probe, mass_scale=1.1)
    assert heavy > 4e-3 and heavy > 5.0 * perfect, (perfect, heavy)
    assert heavy < 3e-2                          # worse, not unstable


def test_realtime_closed_loop_settles(launch, probe):
    """Realtime plant (wall timer at 1 kHz), controller on the wall clock: each command answers
    the state before the step that applies it, so the loop carries a one-step delay; planar arm,
    pd_gravity with the default gains, step of 0.5 rad: within 2e-3 rad after 3 s of sim time."""
    diags = probe.collect(DiagnosticArray, '/diagnostics')
    ctl = launch(CONTROLLER, params={'model': 'planar_2r', 'control_law': 'pd_gravity', 'publish_terms': False})
    pub = probe.publisher(JointState, 'setpoint')
    wait(probe, ctl, lambda: pub.get_subscription_count() >= 1, 60)
    goal = [0.8, -0.9]
    sent_until_accepted(probe, ctl, pub, JointState(name=['joint1', 'joint2'], position=goal, velocity=[0.0, 0.0]),
                        diags)
    states = record_states(probe)
    plant = launch(PLANT, params={'model': 'planar_2r', 'initial_positions': [0.3, -0.4]})
    wait(probe, plant, lambda: states and states[-1][0] >= 3_000_000_000, 60)
    assert np.abs(np.array(states[-1][1]) - goal).max() < 2e-3, (states[-1], plant.output())
    wait(probe, plant, lambda: (d := latest_diagnostics(diags)) and int(d['loop_cycles']) > 1000, 10)
    d = latest_diagnostics(diags)
    # most commands answer the state just published (97-99 % on an idle machine)
    assert float(d['loop_answered_share']) > 0.5, d


@pytest.mark.parametrize('model', ['planar_2r', 'planar_elbow', 'single_link', 'puma560', 'ur5e'])
def test_default_parameters_close_a_stable_loop(launch, probe, model):
    """`simulated_plant -p model:=M -p mode:=lockstep` with `torque_controller -p model:=M`, every
    other parameter at its default (pd_gravity, gains from the 20 rad/s bandwidth at the first
    measured state): 2 s of simulated time without a plant fault, the arm held where it started.
    (The old defaults, K_p = 100 and K_d = 20 on every joint, faulted the UR5e plant after 11 ms.)"""
    ctl = launch(CONTROLLER, params={'model': model})
    states = record_states(probe)
    plant = launch(PLANT, params={'model': model, 'mode': 'lockstep', 'qos_depth': DEEP,
                                  'lockstep_subscribers': 2})       # the controller and this recorder
    wait(probe, plant, lambda: (states and states[-1][0] >= 2_000_000_000) or 'plant fault' in plant.output(),
         120)
    assert 'plant fault' not in plant.output(), plant.output()
    q = np.array([s[1] for s in states])
    qd = np.array([s[2] for s in states])
    assert np.abs(q - q[0]).max() < 5e-3, (model, np.abs(q - q[0]).max(axis=0))
    assert np.abs(qd[-100:]).max() < 1e-2, (model, qd[-1])
    assert wait(probe, ctl, lambda: 'from bandwidth 20 rad/s, damping ratio 1 with D(q0)' in ctl.output(), 10)
