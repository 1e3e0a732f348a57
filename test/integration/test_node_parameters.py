"""The nodes as a ROS 2 user runs them: their parameter services (what ``ros2 param
list/get/dump/describe/set`` call), their command lines (usage errors, misspelled overrides,
``--help``) and the README's closed loop by hand, each node a real process.

Three nodes (controller, plant, generator) serve the service tests, started once for the module
in their own namespace; the command-line tests start short-lived processes.
"""
import re
import shlex
import subprocess
from pathlib import Path

import pytest
from rclpy.parameter import Parameter

from robot_dynamics.nodes import setpoint_generator, simulated_plant, torque_controller
from robot_dynamics.ros.params import Range, Type
from robot_dynamics.testing import NodeProcess, RosProbe, executable, write_params_file

REPO = Path(__file__).resolve().parents[2]
DEADLINE = 30.0
NS = '/params'
NODES = {   # console script: (SPECS, parameters given)
    'torque_controller': (torque_controller.SPECS, {'model': 'planar_2r'}),
    # no /clock from this plant: the README loop below runs on /clock while these are up
    'simulated_plant': (simulated_plant.SPECS, {'model': 'planar_2r', 'mode': 'lockstep',
                                                'publish_clock': False}),
    'setpoint_generator': (setpoint_generator.SPECS, {'joints': ['a']}),
}
CONTROLLER = f'{NS}/torque_controller'
PLANT = f'{NS}/simulated_plant'


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp('param_nodes')
    procs = {name: NodeProcess(name, params=params, remaps={'__ns': NS}, log_dir=log_dir)
             for name, (_, params) in NODES.items()}
    probe = RosProbe()
    try:
        yield probe, procs
    finally:
        probe.close()
        for p in procs.values():
            p.stop()


def alive(proc):
    assert proc.returncode is None, f'{proc.name} died:\n{proc.output()[-3000:]}'


@pytest.mark.parametrize('name', list(NODES))
def test_every_parameter_has_a_value_and_its_descriptor(rig, name):
    """ros2 param dump: one get_parameters request naming every listed parameter; it used to
    answer nothing at all, because the empty-list parameters had no value."""
    probe, procs = rig
    specs, given = NODES[name]
    fqn = f'{NS}/{name}'
    names = probe.list_parameters(fqn, DEADLINE)
    assert {s.name for s in specs} <= set(names), names
    values = probe.get_parameters(fqn, names)
    assert set(values) == set(names), f'get_parameters answered {sorted(values)} for {names}'
    for s in specs:
        expected = given.get(s.name, s.default)
        assert values[s.name] == (list(expected) if isinstance(expected, (list, tuple)) else expected), s.name
    described = probe.describe_parameters(fqn, [s.name for s in specs])
    for s in specs:
        d = described[s.name]
        assert (d.type, d.read_only, d.description) == (s.type.value, s.read_only, s.description), s.name
        if isinstance(s.validate, Range):
            rng = d.floating_point_range if s.type == Type.DOUBLE else d.integer_range
            assert [(r.from_value, r.to_value) for r in rng] == [s.validate.descriptor_bounds], s.name
    alive(procs[name])


@pytest.mark.parametrize('node, name, value, why', [
    (CONTROLLER, 'state_timeout', 1e300, 'at most 1e+06 s (0 = off, else at least 1e-06 s), got 1e+300'),
    (CONTROLLER, 'setpoint_hold_ahead', 1e300, 'at most 1e+06 s'),
    (CONTROLLER, 'wrench_timeout', 1e300, 'at most 1e+06 s'),
    (CONTROLLER, 'setpoint_timeout', 1e-12, '(0 = off, else at least 1e-06 s), got 1e-12'),
    (CONTROLLER, 'singularity_threshold', float('nan'), 'a finite number >= 0 and at most 1000, got nan'),
    (PLANT, 'command_timeout', 1e300, 'from 1e-06 to 1e+06 s), got 1e+300'),
    (PLANT, 'lockstep_timeout', 1e300, 'from 0.001 to 1e+06 s), got 1e+300'),
])
def test_set_parameters_refuses_a_value_out_of_range_and_the_node_lives(rig, node, name, value, why):
    probe, procs = rig
    before = probe.get_parameters(node, [name], DEADLINE)[name]
    [res] = probe.set_parameters(node, {name: value}, DEADLINE)
    assert not res.successful and name in res.reason and why in res.reason, res.reason
    assert probe.get_parameters(node, [name], DEADLINE)[name] == before       # still answering
    alive(procs[node.rsplit('/', 1)[1]])


def test_set_parameters_applies_per_parameter_atomically_all_or_nothing(rig):
    probe, procs = rig
    KP = probe.get_parameters(CONTROLLER, ['kp'], DEADLINE)['kp']
    assert probe.set_parameters(CONTROLLER, {'wrench_timeout': 0.0}, DEADLINE)[0].successful
    # set_parameters (ros2 param set): each parameter on its own, the good one applied
    good, bad = probe.set_parameters(CONTROLLER, {'wrench_timeout': 2.0, 'kp': [-1.0]}, DEADLINE)
    assert good.successful and not bad.successful and '>= 0' in bad.reason
    assert probe.get_parameters(CONTROLLER, ['wrench_timeout', 'kp']) == {'wrench_timeout': 2.0, 'kp': KP}
    # set_parameters_atomically: the whole batch refused, nothing applied
    res = probe.set_parameters_atomically(CONTROLLER, {'wrench_timeout': 3.0, 'kp': [-1.0]}, DEADLINE)
    assert not res.successful and '>= 0' in res.reason
    assert probe.get_parameters(CONTROLLER, ['wrench_timeout', 'kp']) == {'wrench_timeout': 2.0, 'kp': KP}
    res = probe.set_parameters_atomically(CONTROLLER, {'wrench_timeout': 3.0, 'kp': [50.0]}, DEADLINE)
    assert res.successful, res.reason
    assert probe.get_parameters(CONTROLLER, ['wrench_timeout', 'kp']) == {'wrench_timeout': 3.0, 'kp': [50.0]}
    # back to "the model's" with a typed empty list
    assert probe.set_parameters(CONTROLLER, [Parameter('effort_limits', Type.DOUBLE_ARRAY, [])])[0].successful
    alive(procs['torque_controller'])


# the short-lived command lines, all started at once (each costs ~0.6 s of CPU, mostly imports)
USAGE = {   # id: (console script, arguments, what the one line says); run in the repository root
    'unknown_argument': ('torque_controller', ['--bogus'], 'unrecognized argument(s) --bogus'),
    'unknown_ros_argument': ('torque_controller', ['--ros-args', '--bogus'],
                             "unknown ROS argument(s) ['--bogus']"),
    'missing_params_file': ('torque_controller', ['--ros-args', '--params-file', 'no_such.yaml'],
                            'no_such.yaml: no such file'),
    'bad_remap': ('torque_controller', ['--ros-args', '-r', 'joint_states'], 'a remap is -r FROM:=TO'),
    'malformed_params_file': ('simulated_plant', ['--ros-args', '--params-file', '{malformed}'],
                              'not a ROS 2 parameters file'),
    'launch_file_as_params_file': ('setpoint_generator', ['--ros-args', '--params-file',
                                                          'launch/setpoints_ur5e.launch.yaml', '-p',
                                                          'use_sim_time:=true'],
                                   'run it with `robot-dynamics launch launch/setpoints_ur5e.launch.yaml`'),
    'recorder_missing_params_file': ('mcap_recorder', ['--ros-args', '--params-file', 'no_such.yaml'],
                                     'no such file'),
}
START = {   # id: (console script, parameters, what the one line says)
    'state_timeout_huge': ('torque_controller', {'model': 'planar_2r', 'state_timeout': 1e300},
                           "'state_timeout' must be a finite number >= 0 and at most 1e+06 s"),
    'setpoint_timeout_tiny': ('torque_controller', {'model': 'planar_2r', 'setpoint_timeout': 1e-12},
                              "'setpoint_timeout' must be a finite number >= 0 and at most 1e+06 s "
                              '(0 = off, else at least 1e-06 s), got 1e-12'),
    'command_timeout_huge': ('simulated_plant', {'model': 'planar_2r', 'command_timeout': 1e300},
                             "'command_timeout' must be a finite number > 0"),
    'start_delay_huge': ('setpoint_generator', {'joints': ['a'], 'start_delay': 1e300},
                         "'start_delay' must be a finite number >= 0 and at most 1e+06 s"),
}


@pytest.fixture(scope='module')
def command_lines(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('command_lines')
    malformed = tmp / 'malformed.yaml'
    malformed.write_text('simulated_plant:\n  ros__parameters:\n    dt: [0.001\n')
    cmds = {k: [executable(n), *[a.format(malformed=malformed) for a in args]]
            for k, (n, args, _) in USAGE.items()}
    cmds.update({k: [executable(n), '--ros-args', '--params-file', write_params_file(params, tmp)]
                 for k, (n, params, _) in START.items()})
    cmds['help'] = [executable('simulated_plant'), '-h']
    procs = {k: subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
             for k, c in cmds.items()}
    out = {}
    for k, p in procs.items():
        try:
            stdout, stderr = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:          # it ran instead of refusing the command line
            p.kill()
            stdout, stderr = p.communicate()
        out[k] = subprocess.CompletedProcess(cmds[k], p.returncode, stdout, stderr)
    return out


def one_line_error(proc, name, status):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == status, (proc.returncode, proc.stderr)
    assert len(lines) == 1 and lines[0].startswith(f'{name}: error: '), proc.stderr
    return lines[0]


@pytest.mark.parametrize('case', list(USAGE))
def test_a_command_line_that_cannot_run_gets_one_line_and_status_2(command_lines, case):
    name, _, expected = USAGE[case]
    assert expected in one_line_error(command_lines[case], name, 2)


@pytest.mark.parametrize('case', list(START))
def test_a_time_out_of_range_at_start_is_a_one_line_error(command_lines, case):
    name, _, expected = START[case]
    assert expected in one_line_error(command_lines[case], name, 1)


def test_help_is_plain_text(command_lines):
    """simulated_plant -h printed its docstring's Sphinx markup; every node's help goes through
    the same help_text, checked in-process for the others."""
    from robot_dynamics.nodes import bag_player, mcap_recorder
    proc = command_lines['help']
    assert proc.returncode == 0 and 'Parameters' in proc.stdout, proc.stderr
    texts = [proc.stdout, torque_controller.make_help(), setpoint_generator.node_help(),
             mcap_recorder._param_help(), bag_player.node_help()]
    for text in texts:
        for markup in ('``', ':class:', ':mod:', ':func:', ':meth:'):
            assert markup not in text, (markup, text)


def test_overrides_that_set_nothing_are_warned_about(launch, tmp_path):
    other = write_params_file({'rate_hz': 5.0}, tmp_path, node_name='setpoint_generator')
    node = launch('torque_controller', params={'model': 'planar_2r', 'kp': [50.0]},
                  args=['--ros-args', '-p', 'contol_law:=pd', '--params-file', other])
    for text in (f'params file {other} has no section for /torque_controller '
                 '(its sections: /setpoint_generator)',
                 "parameter 'contol_law' (-p contol_law:=pd) is not a parameter of /torque_controller: "
                 'ignored (did you mean control_law?)'):
        assert node.wait_for_output(text, DEADLINE), (text, node.output())
    out = node.output()
    assert node.returncode is None and 'kp' not in re.findall(r"parameter '(\w+)'", out)


def readme_loop_commands():
    """The argument lists of the README's "closed loop by hand" code block."""
    text = (REPO / 'README.md').read_text()
    block = re.search(r'A closed loop by hand.*?```bash\n(.*?)```', text, re.S).group(1)
    return [shlex.split(line) for line in block.replace('\\\n', ' ').splitlines() if line.strip()]


def test_the_readme_closed_loop_by_hand_runs(probe, tmp_path):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    commands = readme_loop_commands()
    assert [c[0] for c in commands] == ['simulated_plant', 'torque_controller', 'setpoint_generator']
    states = probe.collect(JointState, 'joint_states')
    commands_seen = probe.collect(Float64MultiArray, 'effort_commands')
    setpoints = probe.collect(JointState, 'setpoint')
    nodes = [NodeProcess(c[0], args=c[1:], cwd=REPO, log_dir=tmp_path) for c in commands]
    try:
        ok = probe.wait_until(lambda: any(n.returncode is not None for n in nodes) or (
            len(setpoints) >= 5 and len(commands_seen) >= 50 and len(states) >= 50), 2 * DEADLINE)
        logs = '\n'.join(f'--- {n.name}\n{n.output()[-2000:]}' for n in nodes)
        assert ok and all(n.returncode is None for n in nodes), logs
        assert 'error' not in logs.lower(), logs
        assert 'is not a parameter' not in logs and 'no section' not in logs, logs
        assert states[-1].header.stamp.sec * 10**9 + states[-1].header.stamp.nanosec > 0   # sim time runs
    finally:
        for n in nodes:
            n.stop()
