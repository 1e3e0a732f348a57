"""Two hosts on one machine: Linux network namespaces joined by a veth pair (10.231.0.1/30 and
10.231.0.2/30, inside the namespaces only; created and removed here), each host's processes
with the profile `robot-dynamics dds-profile` writes for its address and
ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. Host A runs the plant and the recorder, host B the
setpoint generator (relaying A's states) and the computed-torque controller: the UR5e loop in
lock-step closes across the link and tracks a short quintic move as the same loop does on one
host (run alongside, every process in this namespace with the profile for 127.0.0.1). The round
trip state -> command (A -> B -> A: the plant's state to the controller's answer, both received
by the recorder on host A) is printed for both; it is a figure, not a bar. With nftables: 5 % of
host B's UDP dropped, and the link cut and restored, on the real-time loop with best-effort
state and commands.

Root only, and only where `ip netns` works (skipped with the reason otherwise). Nothing reaches a
real interface: a namespace sees only its own veth end and loopback."""
import bisect
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import robot_dynamics as rd
from robot_dynamics.bag.errors import BagError
from robot_dynamics.bag.reader import open_bag
from robot_dynamics.dds_profile import fastdds_profile_xml, host_environment
from robot_dynamics.ros.serialization import decoded
from robot_dynamics.testing import NodeProcess

ADDR_A, ADDR_B = '10.231.0.1', '10.231.0.2'
START = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
GOAL = [0.5, -1.2, 1.3, -1.8, -1.3, 0.4]
STEPS = 900                      # lock-step states (1 ms each) to record: the whole move and a hold
TOPICS = ['joint_states', 'setpoint', 'effort_commands', 'controller_state',
          'joint_states_plant']    # the plant's own states (its publisher appears last)


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check)


@pytest.fixture
def two_hosts(tmp_path):
    if os.geteuid() != 0:
        pytest.skip('network namespaces need root')
    if shutil.which('ip') is None or _ip('netns', 'list', check=False).returncode != 0:
        pytest.skip('`ip netns` is not available here')
    tag = f'{os.getpid() % 100000}'
    hosts = {'A': f'rd{tag}a', 'B': f'rd{tag}b'}
    veth = (f'rdv{tag}a', f'rdv{tag}b')
    try:
        for ns in hosts.values():
            _ip('netns', 'add', ns)
        _ip('link', 'add', veth[0], 'type', 'veth', 'peer', 'name', veth[1])
        for (ns, dev, addr) in ((hosts['A'], veth[0], ADDR_A), (hosts['B'], veth[1], ADDR_B)):
            _ip('link', 'set', dev, 'netns', ns)
            _ip('-n', ns, 'addr', 'add', f'{addr}/30', 'dev', dev)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            _ip('-n', ns, 'link', 'set', dev, 'up')
    except subprocess.CalledProcessError as exc:
        for ns in hosts.values():
            _ip('netns', 'del', ns, check=False)
        pytest.skip(f'cannot build the namespaces: {exc.stderr.strip()}')
    try:
        yield hosts, veth
    finally:
        for ns in hosts.values():
            for pid in _ip('netns', 'pids', ns, check=False).stdout.split():   # nothing may outlive it
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            _ip('netns', 'del', ns, check=False)      # takes the veth pair with it


def write_profile(tmp_path, name, address, peers=()):
    path = tmp_path / f'{name}.xml'
    path.write_text(fastdds_profile_xml(address, peers))
    return path


def trajectory_file(tmp_path):
    path = tmp_path / 'move.yaml'
    path.write_text(json.dumps({'name': 'two_host_move', 'start': START, 'segments': [
        {'type': 'hold', 'duration': 0.1}, {'type': 'quintic', 'to': GOAL, 'time': 0.7},
        {'type': 'hold', 'duration': 0.3}]}))
    return path


def joint_states_on_disk(bag):
    try:
        with open_bag(bag) as b:
            t = b.topics.get('/joint_states')
            return t.message_count if t else 0
    except BagError:
        return 0


def run_loop(tmp_path, label, env_a, env_b, prefix_a=(), prefix_b=()):
    """The lock-step loop with the plant and the recorder on host A, generator and controller on
    host B; returns the bag it recorded."""
    logs = tmp_path / f'logs_{label}'
    bag = tmp_path / f'bag_{label}'
    procs = []

    def start(name, env, prefix, params=None, args=(), remaps=None):
        p = NodeProcess(name, params=params, args=args, remaps=remaps, env=env, log_dir=logs, prefix=prefix)
        procs.append(p)
        return p

    def logs_tail():
        return '\n'.join(f'--- {p.name}:\n{p.output()[-1500:]}' for p in procs)

    try:
        rec = start('mcap_recorder', env_a, prefix_a,
                    args=['-o', str(bag), *TOPICS, '--chunk-interval', '0.2', '--model', 'ur5e'])
        start('setpoint_generator', env_b, prefix_b, params={
            'model': 'ur5e', 'trajectory_file': str(trajectory_file(tmp_path)),
            'relay_states_from': 'joint_states_plant', 'relay_step': 0.001, 'qos_depth': 100})
        start('torque_controller', env_b, prefix_b, params={
            'model': 'ur5e', 'control_law': 'computed_torque', 'kp': [400.0], 'kd': [40.0],
            'state_timeout': 10.0, 'command_qos_depth': 100, 'output_qos_depth': 100})
        deadline = time.monotonic() + 30
        while not all(f'recording /{t} ' in rec.output() for t in TOPICS[:4]):    # discovery across the link
            assert time.monotonic() < deadline and all(p.returncode is None for p in procs), logs_tail()
            time.sleep(0.05)
        plant = start('simulated_plant', env_a, prefix_a, params={
            'model': 'ur5e', 'mode': 'lockstep', 'publish_clock': False, 'initial_positions': START,
            'diagnostics_period': 0.25, 'lockstep_subscribers': 2, 'qos_depth': 100},
            remaps={'joint_states': 'joint_states_plant'})
        deadline = time.monotonic() + 40
        while joint_states_on_disk(bag) < STEPS:
            assert time.monotonic() < deadline and all(p.returncode is None for p in procs), logs_tail()
            time.sleep(0.1)
        plant.stop()
        for p in procs[1:3]:
            p.stop()
        assert rec.stop(10) == 0, logs_tail()
    finally:
        for p in procs:
            p.stop()
    return bag


def figures(bag):
    """Tracking error (the package's analysis of the bag) and the round trips, ms."""
    from robot_dynamics.analysis.analyze import analyze_bag
    tracking = analyze_bag(bag, model='ur5e', plots=False).figures['tracking']
    trip = round_trips_ms(bag)
    return {'rms': tracking['overall_rms'], 'max': tracking['overall_max'], 'count': trip.size,
            'p50_ms': float(np.percentile(trip, 50)), 'p99_ms': float(np.percentile(trip, 99))}


def round_trips_ms(bag):
    """For each state the plant published: its receive time at the recorder (host A, shared memory)
    to the receive time, same recorder, of the controller_state answering it (same stamp; sent by
    host B with the command): plant -> generator -> controller -> back to host A."""
    sent, answered = {}, {}
    with open_bag(bag) as b:
        for m, msg in decoded(b, ['/joint_states_plant', '/controller_state']):
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            (sent if m.topic == '/joint_states_plant' else answered).setdefault(stamp, m.log_time)
    both = sorted(set(sent) & set(answered))
    return np.array([(answered[s] - sent[s]) / 1e6 for s in both])


def veth_bytes(ns, dev):
    out = _ip('netns', 'exec', ns, 'cat', f'/sys/class/net/{dev}/statistics/tx_bytes').stdout
    return int(out.strip())


def test_loop_closes_across_two_hosts_as_on_one(two_hosts, tmp_path, record_property):
    hosts, veth = two_hosts
    env_a = host_environment(write_profile(tmp_path, 'dds_a', ADDR_A, [ADDR_B]))
    env_b = host_environment(write_profile(tmp_path, 'dds_b', ADDR_B, [ADDR_A]))
    sent_before = veth_bytes(hosts['B'], veth[1])
    t0 = time.monotonic()
    across = figures(run_loop(tmp_path, 'two_hosts', env_a, env_b, ('ip', 'netns', 'exec', hosts['A']),
                              ('ip', 'netns', 'exec', hosts['B'])))
    sent = veth_bytes(hosts['B'], veth[1]) - sent_before
    one = host_environment(write_profile(tmp_path, 'dds_lo', '127.0.0.1'))
    one['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    t1 = time.monotonic()
    local = figures(run_loop(tmp_path, 'one_host', one, one))
    t2 = time.monotonic()
    report = (f'two hosts (veth): tracking max {across["max"]:.3g} rad, rms {across["rms"]:.3g} rad; '
              f'round trip state->command p50 {across["p50_ms"]:.3f} ms, p99 {across["p99_ms"]:.3f} ms '
              f'({across["count"]} states); one host (127.0.0.1 profile): max {local["max"]:.3g} rad, '
              f'rms {local["rms"]:.3g} rad; '
              f'p50 {local["p50_ms"]:.3f} ms, p99 {local["p99_ms"]:.3f} ms; host B sent {sent / 1e6:.2f} MB '
              f'over the veth; wall {t1 - t0:.1f} s + {t2 - t1:.1f} s; '
              f'load {Path("/proc/loadavg").read_text().split()[0]}')
    print(report)
    record_property('two_hosts', report)
    # commands and relayed states crossed the link: > 200 bytes for each of the states at least
    assert sent > 200 * STEPS, report
    assert across['count'] >= STEPS * 0.9 and local['count'] >= STEPS * 0.9, report
    assert across['max'] < 1e-3, report                 # computed torque on a perfect model
    assert across['max'] <= 2 * local['max'] + 1e-5, report


def nft(ns, *args, check=True):
    return subprocess.run(['ip', 'netns', 'exec', ns, 'nft', *args], capture_output=True, text=True,
                          check=check)


class RealtimeLoop:
    """The real-time loop across the hosts, best-effort state and commands (depth 1): plant and
    recorder (joint_states, effort_commands, controller_state, /diagnostics) on host A,
    controller and setpoint generator on host B on the plant's /clock. controller_state (reliable,
    depth 1000: the monitoring side of doc/distributed.md) carries each command the controller
    sent, so the recorder has them all even when it misses best-effort effort_commands."""

    def __init__(self, tmp_path, hosts):
        self.env_a = host_environment(write_profile(tmp_path, 'dds_a', ADDR_A, [ADDR_B]))
        self.env_b = host_environment(write_profile(tmp_path, 'dds_b', ADDR_B, [ADDR_A]))
        self.in_a, self.in_b = ('ip', 'netns', 'exec', hosts['A']), ('ip', 'netns', 'exec', hosts['B'])
        self.logs, self.bag = tmp_path / 'logs', tmp_path / 'bag_realtime'
        self.move = trajectory_file(tmp_path)
        self.procs = []

    def _start(self, name, env, prefix, params=None, args=()):
        self.procs.append(NodeProcess(name, params=params, args=args, env=env, log_dir=self.logs,
                                      prefix=prefix))
        return self.procs[-1]

    def logs_tail(self):
        return '\n'.join(f'--- {p.name}:\n{p.output()[-1500:]}' for p in self.procs)

    def start(self):
        best_effort = {'state_qos_reliability': 'best_effort', 'state_qos_depth': 1,
                       'command_qos_reliability': 'best_effort', 'command_qos_depth': 1}
        self.rec = self._start('mcap_recorder', self.env_a, self.in_a, args=[
            '-o', str(self.bag), 'joint_states', 'effort_commands', 'controller_state', '/diagnostics',
            '--chunk-interval', '0.2'])
        self._start('torque_controller', self.env_b, self.in_b, params={
            'model': 'ur5e', 'control_law': 'computed_torque', 'kp': [400.0], 'kd': [40.0],
            'use_sim_time': True, 'diagnostics_period': 0.25, 'output_qos_depth': 1000, **best_effort})
        self._start('setpoint_generator', self.env_b, self.in_b, params={
            'model': 'ur5e', 'trajectory_file': str(self.move), 'use_sim_time': True})
        self.plant = self._start('simulated_plant', self.env_a, self.in_a, params={
            'model': 'ur5e', 'initial_positions': START, 'qos_reliability': 'best_effort', 'qos_depth': 1,
            'command_timeout': 0.1, 'diagnostics_period': 0.25})
        return self

    def wait_until(self, predicate, timeout=40, period=0.1):
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline and all(p.returncode is None for p in self.procs), \
                self.logs_tail()
            time.sleep(period)

    def stop(self):
        self.plant.stop()
        for p in self.procs[1:3]:
            p.stop()
        assert self.rec.stop(10) == 0, self.logs_tail()

    def kill_all(self):
        for p in self.procs:
            p.stop()

    def moving_under_command(self):
        """How many states on disk so far show the arm moving under a command (effort and velocity
        not zero) from 0.1 s after the first controller_state on: what phase 1 checks. Under CPU
        load the recorder matches the controller later and stalls brake the arm, so a count of
        joint_states alone does not say how many of them there are."""
        try:
            _commands, states, _diags, _sent, first_sent = self.read()
        except BagError:
            return 0
        if first_sent is None:
            return 0
        return sum(1 for t, e, _q, v in states if any(e) and any(v) and t > first_sent + 100_000_000)

    def read(self):
        """(commands {data: [receive times]} of effort_commands, [(receive time, effort, position,
        velocity)] of the states, [plant diagnostics dicts] in order, {efforts the controller
        sent}: controller_state's, and the receive time of the first), from the bag."""
        commands, states, diags, sent, first_sent = {}, [], [], set(), None
        # send times (publish_time: the publishers' source timestamps, one machine's clock): of
        # each state, and of each command (its controller_state, sent right after it, reliable)
        self.state_sent_at, self.command_sent_at = [], {}
        with open_bag(self.bag) as b:
            topics = ['/effort_commands', '/joint_states', '/controller_state', '/diagnostics']
            for m, msg in decoded(b, topics):
                if m.topic == '/effort_commands':
                    commands.setdefault(tuple(msg.data), []).append(m.log_time)
                elif m.topic == '/joint_states':
                    states.append((m.log_time, tuple(msg.effort), tuple(msg.position), tuple(msg.velocity)))
                    self.state_sent_at.append(m.publish_time)
                elif m.topic == '/controller_state':
                    sent.add(tuple(msg.effort))
                    self.command_sent_at.setdefault(tuple(msg.effort), m.publish_time)
                    first_sent = m.log_time if first_sent is None else first_sent
                else:
                    diags += [{kv.key: kv.value for kv in st.values} | {'_message': st.message}
                              for st in msg.status if st.name.endswith('simulated plant')]
        return commands, states, diags, sent, first_sent


def plant_diagnostics_on_disk(bag):
    try:
        with open_bag(bag) as b:
            return [{kv.key: kv.value for kv in st.values} for _m, msg in decoded(b, ['/diagnostics'])
                    for st in msg.status if st.name.endswith('simulated plant')]
    except BagError:
        return []


def command_age(t, times):
    """s since the latest arrival of that command (at the recorder, next to the plant; it may get
    its copy a little after the plant did) before the state was received."""
    k = bisect.bisect_right(times, t + 20_000_000)
    return (t - times[max(k - 1, 0)]) / 1e9


def applied_ages(loop, commands, rows):
    """For the states ``rows`` (indices) whose effort is a command: how long the plant had held it,
    bounded from above twice: by the recorder's receive times (command_age; a stall of the
    recorder between the command and the state inflates it) and by the send times (the state's
    minus the command's controller_state's; a stall of the plant or of the link inflates it). A
    real overrun of command_timeout exceeds both; the smaller is kept."""
    states, out = loop.states, []
    for i in rows:
        t, e = states[i][0], states[i][1]
        bounds = [command_age(t, commands[e])] if e in commands else []
        if e in loop.command_sent_at and loop.state_sent_at[i] > 0 and loop.command_sent_at[e] > 0:
            bounds.append((loop.state_sent_at[i] - loop.command_sent_at[e]) / 1e9)
        if bounds:
            out.append(min(bounds))
    return np.array(out)


def loss_rule(hosts, percent):
    """Drop ``percent`` % of host B's outgoing UDP (nftables, B's output chain); skip without nft."""
    if shutil.which('nft') is None:
        pytest.skip('nftables (nft) is not installed (apt-get install nftables)')
    r = nft(hosts['B'], 'add', 'table', 'inet', 'rdloss', check=False)
    if r.returncode != 0:
        pytest.skip(f'nft does not work here: {r.stderr.strip()}')
    nft(hosts['B'], 'add', 'chain', 'inet', 'rdloss', 'out', '{ type filter hook output priority 0; }')
    if percent:
        nft(hosts['B'], 'add', 'rule', 'inet', 'rdloss', 'out', 'meta', 'l4proto', 'udp',
            *(('numgen', 'random', 'mod', '100', '<', str(percent)) if percent < 100 else ()),
            'counter', 'drop')


def dropped(hosts):
    out = nft(hosts['B'], 'list', 'ruleset').stdout
    return int(out.split('counter packets ')[1].split()[0]) if 'counter packets ' in out else 0


def test_best_effort_loop_through_loss_and_a_link_cut(two_hosts, tmp_path):
    """The real-time loop, best-effort state and commands (depth 1), in three phases (one run, to
    keep the file short): 5 % of host B's UDP packets dropped (nftables in B's output chain:
    commands, relayed states, discovery alike); then every one (the link cut); then none.

    With loss the plant applies only commands the controller sent, each at most command_timeout
    old, never a non-finite one, and its /diagnostics count the steps that got no answer in time.
    Cut, it applies the last command for at most command_timeout, then its brakes hold the arm
    (on_command_timeout's default: at rest, where it was, effort the holding torque; said and
    counted), until the controller's commands arrive again and are applied, without a fault."""
    hosts, _veth = two_hosts
    loss_rule(hosts, 5)
    loop = RealtimeLoop(tmp_path, hosts)

    def on_disk(key):
        return max((int(d[key]) for d in plant_diagnostics_on_disk(loop.bag)), default=0)
    try:
        loop.start().wait_until(lambda: loop.moving_under_command() >= 1300, timeout=90, period=0.5)
        lost = dropped(hosts)
        timeouts_before = on_disk('commands_timeouts')
        t_cut = time.time_ns()        # the recorder's receive times are this clock too
        nft(hosts['B'], 'add', 'rule', 'inet', 'rdloss', 'out', 'meta', 'l4proto', 'udp', 'drop')
        loop.wait_until(lambda: on_disk('commands_timeouts') > timeouts_before)
        received = on_disk('commands_received')
        nft(hosts['B'], 'flush', 'chain', 'inet', 'rdloss', 'out')          # the link is back, no loss
        loop.wait_until(lambda: on_disk('commands_received') > received + 200)
        loop.stop()
    finally:
        loop.kill_all()
    assert lost > 0
    commands, states, diags, sent, first_sent = loop.read()
    loop.states = states
    assert all(np.isfinite(e).all() for _t, e, _q, _v in states)
    ur5e = rd.load_model('ur5e')

    # phase 1, 5 % loss: each applied torque is a command the controller sent (controller_state,
    # reliable, has them all once the recorder matched it); where the recorder also received that
    # effort_commands message itself (best effort: it misses some, more under CPU load), it was
    # at most command_timeout (0.1 s) + slack old. A machine stall longer than command_timeout
    # engages the brakes here too: those states (at rest, effort the brakes' g(q)) are no command
    assert first_sent is not None and sent
    # up to 0.5 s before the cut: a controller_state lost (5 %) in the last tens of ms before it was
    # never repaired after it (seen twice under load: seq 5088 and 5115 of a cut at 5153, in a bag
    # whose every other sample was there), so the recorder cannot vouch for those commands
    lossy = [i for i, (t, e, _q, v) in enumerate(states)
             if any(e) and any(v) and first_sent + 100_000_000 < t < t_cut - 500_000_000]
    unsent = [states[i][1] for i in lossy if states[i][1] not in sent]
    assert len(lossy) > 500 and not unsent, (len(unsent), len(lossy), unsent[:3])
    ages = applied_ages(loop, commands, lossy)
    assert ages.size >= 200, (ages.size, len(lossy), len(commands))
    assert ages.max() < 0.1 + 0.05, np.sort(ages)[-10:]
    at_cut = next(d for d in reversed(diags) if int(d['commands_timeouts']) <= timeouts_before)
    assert int(at_cut['commands_received']) < int(at_cut['steps']), at_cut
    assert int(at_cut['loop_answered']) < int(at_cut['loop_ticks']), at_cut      # counted, not hidden

    # phase 2, cut: the held command (<= command_timeout old), then the brakes until phase 3: at
    # rest, where they engaged, the effort their holding torque g(q)
    after_cut = next(i for i, s in enumerate(states) if s[0] >= t_cut)
    braked = next(i for i in range(after_cut, len(states)) if not any(states[i][3]))
    resumed = next(i for i in range(braked, len(states)) if any(states[i][3]))
    held = applied_ages(loop, commands, range(after_cut, braked))
    assert all(e in sent for _t, e, _q, _v in states[after_cut:braked])
    assert not held.size or held.max() < 0.1 + 0.05, np.sort(held)[-10:]
    q_brake = states[braked][2]
    g = ur5e.gravity_torque(np.array(q_brake))
    assert resumed - braked > 10
    for _t, e, q, v in states[braked:resumed]:
        assert q == q_brake and not any(v)
        np.testing.assert_allclose(e, g, rtol=1e-12, atol=1e-12)
    after = [(t, e) for t, e, _q, _v in states[resumed:] if any(e)]
    assert len(after) > 100 and sum(e in sent or e in commands for _t, e in after) >= 0.9 * len(after)
    messages = {d['_message'] for d in diags}
    assert 'no command: brakes engaged, joints held' in messages and 'no command: zero torque' not in messages
    final = diags[-1]
    assert final['fault'] == '' and final['commands_non_finite'] == '0' and final['commands_malformed'] == '0'
    assert int(final['commands_timeouts']) > timeouts_before, final
    assert int(final['timeouts_brake']) == int(final['commands_timeouts']), final
    cut = (states[resumed][0] - states[braked][0]) / 1e9
    print(f'5 % loss on host B: {lost} packets dropped; plant at the cut: {at_cut["steps"]} steps, '
          f'{at_cut["commands_received"]} commands received, answered share {at_cut["loop_answered_share"]}, '
          f'timeouts {at_cut["commands_timeouts"]}; {len(lossy)} applied torques, all sent by the '
          f'controller, '
          f'{ages.size} also recorded from effort_commands: age p50 {np.median(ages) * 1e3:.2f} ms, '
          f'max {ages.max() * 1e3:.2f} ms. Link cut: brakes held for {cut:.2f} s ({resumed - braked} '
          f'states), the held command before it at most {max(held, default=0) * 1e3:.1f} ms old; '
          f'{final["commands_timeouts"]} timeout(s) in all, fault: {final["fault"] or "none"}; '
          f'load {Path("/proc/loadavg").read_text().split()[0]}')
