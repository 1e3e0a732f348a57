"""`robot-dynamics launch`: real processes started from a ROS 2 YAML launch file, their output
prefixed, stopped as groups on a signal, a death or the end of `--duration`; DDS isolation filled
in where the environment sets nothing, an exported setting kept; no temporary folder left."""
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml
from sensor_msgs.msg import JointState

from robot_dynamics.apps import launcher
from robot_dynamics.paths import ament_prefix, dds_profile, launch_dir, share_dir
from robot_dynamics.testing import executable

ISOLATION_VARS = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE')

TALKER = '''
import os, sys, time
print('talker up', ' '.join(sys.argv[1:]), flush=True)
try:
    while True:
        time.sleep(0.05)
except KeyboardInterrupt:
    print('talker stopping', flush=True)
'''

DIER = '''
import sys, time
print('about to fail', flush=True)
time.sleep(0.5)
sys.exit(3)
'''

SPAWNER = '''
import subprocess, sys, time
child = subprocess.Popen(['sleep', '300'])
print('grandchild', child.pid, flush=True)
while True:
    time.sleep(0.05)
'''

STUBBORN = '''
import signal, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('ignoring SIGINT and SIGTERM', flush=True)
while True:
    time.sleep(0.05)
'''

ENV_PRINTER = '''
import os
for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTDDS_DEFAULT_PROFILES_FILE', 'MY_VAR'):
    print(f'{k}={os.environ.get(k, "<unset>")}', flush=True)
'''


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its parent) is not alive
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] != 'Z'
    except OSError:
        return False


def wait_for(predicate, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return bool(predicate())


class LauncherRun:
    """`robot-dynamics launch ...` as a process, its output in a file."""

    def __init__(self, tmp_path, spec, *args, env=None, scripts=None):
        for name, body in (scripts or {}).items():
            (tmp_path / name).write_text(textwrap.dedent(body))
        self.file = tmp_path / 'launch.yaml'
        self.file.write_text(yaml.safe_dump(spec, sort_keys=False))
        self.out_path = tmp_path / 'launcher.out'
        self._out = open(self.out_path, 'wb')
        log_dir = ['--log-dir', str(tmp_path / 'logs')] if '--log-dir' not in args else []
        self.proc = subprocess.Popen([executable('robot-dynamics'), 'launch', str(self.file), *log_dir, *args],
                                     stdout=self._out, stderr=subprocess.STDOUT, start_new_session=True,
                                     env=dict(os.environ if env is None else env))

    def output(self):
        return self.out_path.read_text(errors='replace')

    def wait_for(self, text, timeout=60):
        return wait_for(lambda: text in self.output() or self.proc.poll() is not None, timeout) and text in self.output()

    def pids(self):
        return {m.group(1): int(m.group(2)) for m in re.finditer(r'started (\w+) \(pid (\d+)\)', self.output())}

    def wait(self, timeout=90):
        try:
            return self.proc.wait(timeout)
        finally:
            self._out.close()

    def close(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(30)
        self._out.close()


@pytest.fixture
def run_launcher(tmp_path):
    runs = []

    def start(spec, *args, **kw):
        r = LauncherRun(tmp_path, spec, *args, **kw)
        runs.append(r)
        return r

    yield start
    for r in runs:
        r.close()


def same_domain():
    return ['--domain-id', os.environ['ROS_DOMAIN_ID']]


def arg(name, default):
    return {'arg': {'name': name, 'default': default}}


def script(name, cmd, **extra):
    """An `executable` entity running a Python script of the test (cmd: after `python`)."""
    return {'executable': {'cmd': f'python {cmd}', 'name': name, 'output': 'screen', **extra}}


def launch_file(*entities):
    return {'launch': list(entities)}


def test_nodes_run_with_their_parameters_remaps_and_prefixed_output(run_launcher, probe, tmp_path):
    params = {'joints': ['a', 'b'], 'trajectory_type': 'sine', 'amplitude': [0.1], 'frequency': [0.5],
              'duration': 10.0, 'rate_hz': '$(var rate)'}
    spec = launch_file(arg('rate', '10.0'),
                       {'node': {'pkg': 'robot_dynamics', 'exec': 'setpoint_generator', 'name': 'gen',
                                 'namespace': '/arm', 'param': [{'name': k, 'value': v} for k, v in params.items()],
                                 'remap': [{'from': 'setpoint', 'to': 'moved'}]}},
                       script('talker', '$(dirname)/talker.py hello'))
    got = probe.collect(JointState, '/arm/moved')
    run = run_launcher(spec, 'rate:=50.0', *same_domain(), scripts={'talker.py': TALKER})
    assert probe.wait_until(lambda: len(got) >= 20, 60), run.output()
    assert list(got[0].name) == ['a', 'b']
    # 50 Hz from the command-line override, not the file's 10 Hz
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got]
    assert sorted(stamps[-10:])[-1] - sorted(stamps[-10:])[0] == pytest.approx(9 / 50.0, rel=0.5)
    pids = run.pids()
    assert set(pids) == {'gen', 'talker'}
    run.proc.send_signal(signal.SIGINT)          # Ctrl-C
    assert run.wait(60) == 0, run.output()
    out = run.output()
    assert re.search(r'^\[talker\] +talker up hello$', out, re.M), out
    assert re.search(r'^\[talker\] +talker stopping$', out, re.M), out      # it got SIGINT, cleanly
    assert re.search(r'^\[gen\] +\[INFO\].*\[arm\.gen\]: 1 segments', out, re.M), out   # renamed, in its namespace
    assert not any(alive(p) for p in pids.values())


def test_a_node_that_dies_stops_the_others_and_the_exit_status_says_so(run_launcher):
    spec = launch_file(script('talker', '$(dirname)/talker.py'), script('dier', '$(dirname)/dier.py'))
    run = run_launcher(spec, '--duration', '120', scripts={'talker.py': TALKER, 'dier.py': DIER})
    assert run.wait(90) == 1, run.output()
    out = run.output()
    assert 'dier died (exited with status 3)' in out
    assert 'FAILED dier: exited with status 3' in out and 'exit status 1: dier' in out
    assert 'talker stopping' in out
    assert not any(alive(p) for p in run.pids().values())


def test_sigterm_stops_every_process_group_grandchildren_included(run_launcher):
    spec = launch_file(script('spawner', '$(dirname)/spawner.py'), script('talker', '$(dirname)/talker.py'))
    run = run_launcher(spec, scripts={'spawner.py': SPAWNER, 'talker.py': TALKER})
    assert run.wait_for('talker up') and run.wait_for('grandchild '), run.output()
    grandchild = int(re.search(r'grandchild (\d+)', run.output()).group(1))
    assert alive(grandchild)
    run.proc.send_signal(signal.SIGTERM)
    assert run.wait(60) == 0, run.output()
    assert wait_for(lambda: not alive(grandchild), 10)
    assert not any(alive(p) for p in run.pids().values())


def test_duration_ends_the_launch_and_a_node_that_ignores_sigint_is_killed_and_reported(run_launcher):
    spec = launch_file(script('stubborn', '$(dirname)/stubborn.py'))
    run = run_launcher(spec, '--duration', '3', '--stop-timeout', '1', scripts={'stubborn.py': STUBBORN})
    assert run.wait(90) == 1, run.output()
    out = run.output()
    assert 'duration 3 s reached' in out
    assert 'stubborn did not stop within 0.5 s of SIGINT: SIGTERM' in out
    assert 'stubborn did not stop within 1 s of SIGINT: SIGKILL' in out
    assert not alive(run.pids()['stubborn'])


def test_a_required_node_that_exits_ends_the_launch_cleanly(run_launcher, tmp_path):
    spec = launch_file(script('talker', '$(dirname)/talker.py'),
                       script('once', """-c 'print("done")'""", on_exit='shutdown'))
    run = run_launcher(spec, scripts={'talker.py': TALKER})
    assert run.wait(90) == 0, run.output()
    assert 'once (required) exited' in run.output()


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ISOLATION_VARS + ('ROS_DOMAIN_ID',)}
    env.update(extra)
    return env


def _printed(out):
    return dict(re.findall(r'^\[show\] +(\w+)=(.*)$', out, re.M))


SHOW = launch_file(script('show', '$(dirname)/env.py', on_exit='shutdown'))


def test_dds_stays_on_loopback_with_a_private_domain_by_default(run_launcher):
    spec = launch_file({'set_env': {'name': 'MY_VAR', 'value': 'from-file'}},
                       script('show', '$(dirname)/env.py', on_exit='shutdown'))
    run = run_launcher(spec, env=_clean_env(), scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    # the shipped profile (of the launcher's own install: under colcon test, the install space's)
    assert Path(seen['FASTDDS_DEFAULT_PROFILES_FILE']).read_text() == dds_profile().read_text()
    assert 1 <= int(seen['ROS_DOMAIN_ID']) <= 101            # never the default 0
    assert seen['MY_VAR'] == 'from-file'
    assert f"ROS_DOMAIN_ID={seen['ROS_DOMAIN_ID']} (private, random)" in run.output()


def test_an_exported_domain_discovery_range_and_profile_win_and_are_printed(run_launcher, tmp_path):
    """What the user exported is what the nodes get (the launcher used to replace it)."""
    profile = tmp_path / 'my_profile.xml'
    profile.write_text((dds_profile()).read_text())
    run = run_launcher(SHOW, env=_clean_env(ROS_DOMAIN_ID='0', ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
                                            FASTDDS_DEFAULT_PROFILES_FILE=str(profile)),
                       scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen == {'ROS_DOMAIN_ID': '0', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                    'FASTDDS_DEFAULT_PROFILES_FILE': str(profile), 'MY_VAR': '<unset>'}, run.output()
    out = run.output()
    assert 'ROS_DOMAIN_ID=0 (exported)' in out and 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (exported)' in out
    assert f'FASTDDS_DEFAULT_PROFILES_FILE={profile} (exported)' in out
    # an exported range other than LOCALHOST gets no loopback-only profile imposed on it
    run = run_launcher(SHOW, env=_clean_env(ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET'), scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    assert _printed(run.output())['FASTDDS_DEFAULT_PROFILES_FILE'] == '<unset>'
    # --domain-id still sets the domain
    run = run_launcher(SHOW, '--domain-id', '42', env=_clean_env(ROS_DOMAIN_ID='3'), scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    assert _printed(run.output())['ROS_DOMAIN_ID'] == '42' and 'ROS_DOMAIN_ID=42 (--domain-id)' in run.output()


def test_isolation_can_be_turned_off_for_a_multi_machine_setup(run_launcher):
    spec = SHOW
    run = run_launcher(spec, '--no-localhost', '--no-private-domain', env=_clean_env(ROS_DOMAIN_ID='7'),
                       scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_DOMAIN_ID'] == '7'
    assert seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == '<unset>'
    assert seen['FASTDDS_DEFAULT_PROFILES_FILE'] == '<unset>'
    assert 'DDS as the environment configures it' in run.output()
    # and the same from the file itself (set_env: the file's choice, kept like an exported one)
    in_file = launch_file({'set_env': {'name': 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'value': 'SUBNET'}}, *SHOW['launch'])
    run = run_launcher(in_file, env=_clean_env(ROS_DOMAIN_ID='9'), scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_DOMAIN_ID'] == '9' and seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert seen['FASTDDS_DEFAULT_PROFILES_FILE'] == '<unset>'
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (set in the launch file)' in run.output()
    # loopback kept, the environment's domain used
    run = run_launcher(spec, env=_clean_env(ROS_DOMAIN_ID='11'),
                       scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_DOMAIN_ID'] == '11' and seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


# --- the file: parsed in this process -----------------------------------------------------------

def node(exec_name='setpoint_generator', **attrs):
    return {'node': {'pkg': 'robot_dynamics', 'exec': exec_name, **attrs}}


def test_substitutions(tmp_path, monkeypatch):
    monkeypatch.setenv('RD_TEST_VALUE', 'abc')
    params = {'dt': '$(var dt)', 'model': '$(var model)', 'label': 'm=$(var model)', 'env': '$(env RD_TEST_VALUE)',
              'fallback': '$(env RD_NOT_SET_ANYWHERE x)', 'empty': '$(optenv RD_NOT_SET_ANYWHERE)',
              'file': '$(dirname)/t.yaml', 'share': '$(find-pkg-share robot_dynamics)/config',
              'gains': '$(var kp)', 'flag': '$(var flag)', 'let': '$(var both)', 'plain': 2.5,
              'names': ['$(var model)', 'b']}
    data = launch_file(arg('dt', '0.001'), arg('model', 'ur5e'), arg('kp', '[400.0]'), arg('flag', 'false'),
                       {'let': {'name': 'both', 'value': '$(var model)-$(var dt)'}},
                       node(name='n', param=[{'name': k, 'value': v} for k, v in params.items()]))
    spec = launcher.parse_launch(data, dirname=tmp_path, arguments={'dt': '0.002'})
    p = spec.nodes[0].parameters
    # launch arguments are strings; a parameter value is read with YAML rules after the substitutions
    assert p['dt'] == 0.002 and isinstance(p['dt'], float)
    assert p['model'] == 'ur5e' and p['label'] == 'm=ur5e'
    assert p['env'] == 'abc' and p['fallback'] == 'x' and p['empty'] == ''
    assert p['file'] == f'{tmp_path}/t.yaml'
    # the ament index's share folder (colcon test: the install space's), else the checkout's
    prefix = ament_prefix()
    assert p['share'] == f'{share_dir() if prefix is None else prefix / "share" / "robot_dynamics"}/config'
    assert p['gains'] == [400.0] and p['flag'] is False and p['let'] == 'ur5e-0.002' and p['plain'] == 2.5
    assert p['names'] == ['ur5e', 'b']
    argv = spec.nodes[0].argv(tmp_path)
    assert argv[0] == executable('setpoint_generator') and argv[1:4] == ['--ros-args', '-r', '__node:=n']
    written = yaml.safe_load(Path(argv[argv.index('--params-file') + 1]).read_text())
    assert written['/**']['ros__parameters']['dt'] == 0.002


def test_param_files_remaps_args_namespace_and_conditions(tmp_path):
    (tmp_path / 'p.yaml').write_text('/**:\n  ros__parameters:\n    rate_hz: 5.0\n')
    data = launch_file(arg('with_b', 'false'),
                       node(name='a', namespace='arm', args='--x "y z"', ros_args='--log-level debug',
                            param=[{'name': 'model', 'value': 'ur5e'}, {'from': '$(dirname)/p.yaml'},
                                   {'name': 'loop', 'value': True}],
                            remap=[{'from': 'setpoint', 'to': 'moved'}], env=[{'name': 'K', 'value': 'v'}]),
                       node(name='b', **{'if': '$(var with_b)'}), node(name='c', unless='$(var with_b)'))
    spec = launcher.parse_launch(data, dirname=tmp_path)
    assert [n.name for n in spec.nodes] == ['a', 'c']
    argv = spec.nodes[0].argv(tmp_path, write=False)
    files = [argv[i + 1] for i, a in enumerate(argv) if a == '--params-file']
    # in file order: the values before the file, the file, the values after it (later wins)
    assert files == [str(tmp_path / 'a.params.yaml'), str(tmp_path / 'p.yaml'), str(tmp_path / 'a.params-2.yaml')]
    assert not (tmp_path / 'a.params.yaml').exists()          # write=False writes nothing
    assert argv[1:3] == ['--x', 'y z'] and argv[-2:] == ['--log-level', 'debug']
    assert ['-r', '__ns:=/arm'] == argv[argv.index('__ns:=/arm') - 1:argv.index('__ns:=/arm') + 1]
    assert '-r' in argv and 'setpoint:=moved' in argv and spec.nodes[0].environment == {'K': 'v'}
    assert launcher.parse_launch(data, dirname=tmp_path, arguments={'with_b': 'true'}).nodes[1].name == 'b'


def test_the_ros_documentation_example_subset_parses_the_same():
    """The node part of the YAML example of ROS 2's "Using XML, YAML, and Python for ROS 2 launch
    files" guide (args with quoted defaults, a namespaced node with params from launch arguments,
    remaps), with turtlesim resolved as a package would be: the command lines ros2 launch builds."""
    text = textwrap.dedent("""
        launch:
        - arg:
            name: "background_r"
            default: "0"
        - arg:
            name: "chatter_ns"
            default: "my/chatter/ns"
        - node:
            pkg: "robot_dynamics"
            exec: "setpoint_generator"
            name: "sim"
            namespace: "turtlesim2"
            param:
            -
              name: "background_r"
              value: "$(var background_r)"
        - node:
            pkg: "robot_dynamics"
            exec: "torque_controller"
            name: "mimic"
            remap:
            -
                from: "/input/pose"
                to: "/turtlesim1/turtle1/pose"
        """)
    spec = launcher.parse_launch(yaml.safe_load(text), arguments={'background_r': '255'})
    sim, mimic = spec.nodes
    assert sim.parameters == {'background_r': 255} and sim.namespace == '/turtlesim2'
    assert '__node:=sim' in sim.argv('.', write=False) and '__ns:=/turtlesim2' in sim.argv('.', write=False)
    assert mimic.remaps == {'/input/pose': '/turtlesim1/turtle1/pose'}


@pytest.mark.parametrize('data, match', [
    ({'nodes': []}, 'one root key, `launch:`'),
    (launch_file(), 'no node or executable'),
    (launch_file(node('no_such_exe_anywhere')), "executable 'no_such_exe_anywhere' not found: looked at"),
    (launch_file(node(colour=1)), r"unknown attribute\(s\) \['colour'\] of `node`"),
    (launch_file(node(name='a'), node(name='a')), 'used twice'),
    (launch_file(node(name='1a')), 'must be a ROS node name'),
    (launch_file({'node': {'pkg': 'robot_dynamics'}}), '`exec` is required'),
    (launch_file(node(param=[{'name': 'x', 'value': '$(var y)'}])), r'\$\(var y\) is not defined'),
    (launch_file({'arg': {'name': 'a', 'default': 1.0}}), r'must be a string, got 1.0 \(quote it'),
    (launch_file({'arg': {'name': 'a'}}, node()), "launch argument 'a' has no default and was not given"),
    (launch_file({'arg': {'name': 'a', 'default': 'x', 'choice': [{'value': 'y'}]}}, node()), "not one of \\['y'\\]"),
    (launch_file(node(param=[{'from': 'nope.yaml'}])), "parameters file 'nope.yaml' not found"),
    (launch_file(node(param=[{'name': 'x', 'value': [1.0, 'a']}])), 'values of one type'),
    (launch_file(node(on_exit='restart')), 'on_exit must be `shutdown`'),
    (launch_file(node(**{'if': 'maybe'})), 'must come out as true, false, 1 or 0'),
    (launch_file({'include': {'file': 'x.launch.yaml'}}), '`include` is not supported by robot-dynamics launch'),
    (launch_file({'executable': {'cmd': 'echo $(shout x)'}}), r'unknown substitution \$\(shout x\)'),
    (launch_file(node(args='$(find-pkg-share no_such_package_xyz)')), "package 'no_such_package_xyz' is not in the"),
])
def test_bad_launch_files_are_refused_with_a_reason(tmp_path, data, match):
    with pytest.raises(launcher.LaunchError, match=match):
        launcher.parse_launch(data, source='bad.yaml', dirname=tmp_path)


def test_cli_errors_exit_2_or_1_with_one_line(tmp_path, capsys):
    """Usage mistakes (the command line) exit 2, an unusable launch file 1; one line each."""
    path = tmp_path / 'l.launch.yaml'
    path.write_text(yaml.safe_dump(launch_file(arg('a', '1'), {'executable': {'cmd': 'true', 'name': 'x'}})))
    assert launcher.main([str(path), 'b:=2']) == 2
    err = capsys.readouterr().err
    assert "argument(s) 'b' given on the command line are not declared" in err and len(err.splitlines()) == 1
    assert launcher.main([str(path), 'b=2']) == 2
    assert 'expected NAME:=VALUE' in capsys.readouterr().err
    required = tmp_path / 'required.launch.yaml'
    required.write_text(yaml.safe_dump(launch_file({'arg': {'name': 'a'}}, {'executable': {'cmd': 'true'}})))
    assert launcher.main([str(required)]) == 2
    assert "launch argument 'a' has no default and was not given: pass a:=VALUE" in capsys.readouterr().err
    assert launcher.main([str(tmp_path / 'missing.yaml')]) == 1
    err = capsys.readouterr().err
    assert 'cannot read the launch file' in err and len(err.splitlines()) == 1
    assert launcher.main(['robot_dynamics', 'no_such.launch.yaml']) == 1
    assert "no launch file 'no_such.launch.yaml'" in capsys.readouterr().err


def test_print_shows_the_command_lines_and_the_environment_and_writes_nothing(tmp_path, capsys, monkeypatch):
    path = tmp_path / 'l.launch.yaml'
    path.write_text(yaml.safe_dump(launch_file(
        arg('rate', '1.0'), node(name='gen', param=[{'name': 'rate_hz', 'value': '$(var rate)'}],
                                 remap=[{'from': 'setpoint', 'to': 'x'}]))))
    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    monkeypatch.setenv('TMPDIR', str(tmp))      # where a temporary folder would go
    monkeypatch.setenv('ROS_LOG_DIR', str(tmp_path / 'ros_log'))
    # NAME:=VALUE may come after the options too
    assert launcher.main([str(path), '--print', '--domain-id', '42', 'rate:=7.5']) == 0
    out = capsys.readouterr().out
    assert 'gen: ' in out and '-r __node:=gen' in out and '-r setpoint:=x' in out
    assert 'ROS_DOMAIN_ID=42' in out and 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in out
    params_file = re.search(r'--params-file (\S+)', out).group(1)
    block = out.split(f'  {params_file}:\n', 1)[1].split('\nROS_DOMAIN_ID', 1)[0]
    assert yaml.safe_load(textwrap.dedent(block))['/**']['ros__parameters'] == {'rate_hz': 7.5}
    # nothing written: no temporary folder (it used to leave /tmp/rd_launch_print_*), no log folder
    assert list(tmp.iterdir()) == [] and not (tmp_path / 'ros_log').exists()


def test_a_run_leaves_its_logs_in_the_ros_log_dir_and_no_temporary_folder(tmp_path):
    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp), ROS_LOG_DIR=str(tmp_path / 'ros_log'))
    path = tmp_path / 'l.launch.yaml'
    path.write_text(yaml.safe_dump(launch_file(
        node(name='gen', param=[{'name': 'model', 'value': 'planar_2r'}, {'name': 'trajectory_type', 'value': 'hold'}]),
        {'executable': {'cmd': 'python -c "print(42)"', 'name': 'once', 'on_exit': 'shutdown'}})))
    out = subprocess.run([executable('robot-dynamics'), 'launch', str(path), '--duration', '60'], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert list(tmp.iterdir()) == []
    logs = list((tmp_path / 'ros_log').glob('robot_dynamics_launch_*'))
    assert len(logs) == 1 and (logs[0] / 'once.log').read_text().strip() == '42', out.stdout
    assert yaml.safe_load((logs[0] / 'gen.params.yaml').read_text())['/**']['ros__parameters']['model'] == 'planar_2r'
    assert f'logs in {logs[0]}' in out.stdout


def test_a_process_deaf_to_sigint_is_stopped_by_sigterm_before_sigkill(tmp_path):
    """The stop order of launch_ros: SIGINT, SIGTERM after half of --stop-timeout, SIGKILL at its
    end. A node that lost its SIGINT (one that came while Python was still importing, before
    rclpy's handler: seen in CI) stops cleanly on the SIGTERM."""
    deaf = ('import signal, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
            'signal.signal(signal.SIGTERM, lambda *a: sys.exit(0)); print("ready", flush=True); time.sleep(60)')
    path = tmp_path / 'l.launch.yaml'
    path.write_text(yaml.safe_dump(launch_file(
        {'executable': {'cmd': f"python -c '{deaf}'", 'name': 'deaf'}},
        {'executable': {'cmd': 'python -c "import time; time.sleep(1)"', 'name': 'once', 'on_exit': 'shutdown'}})))
    t0 = time.monotonic()
    out = subprocess.run([executable('robot-dynamics'), 'launch', str(path), '--duration', '60', '--stop-timeout', '4',
                          '--log-dir', str(tmp_path / 'logs')], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'deaf did not stop within 2 s of SIGINT: SIGTERM' in out.stdout, out.stdout
    assert 'SIGKILL' not in out.stdout and time.monotonic() - t0 < 30, out.stdout


def test_shipped_launch_files_parse():
    files = sorted(launch_dir().glob('*.launch.yaml'))
    assert {f.name for f in files} >= {'ur5e_loop.launch.yaml', 'setpoints_ur5e.launch.yaml'}, files
    for f in files:
        spec = launcher.load_launch_file(f)
        assert spec.nodes and all(n.command[0] for n in spec.nodes)
    assert not (REPO_ROOT / 'launch' / 'ur5e_loop.launch.py').exists(), 'the hand-synced Python twin is back'
    assert not (REPO_ROOT / 'config' / 'launch').exists(), 'the launcher-only schema files are back'


REPO_ROOT = Path(__file__).resolve().parents[2]


def test_help():
    out = subprocess.run([sys.executable, '-m', 'robot_dynamics.cli.main', 'launch', '--help'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and '--no-localhost' in out.stdout and '--no-private-domain' in out.stdout


def test_the_shipped_ur5e_loop_runs_and_records(tmp_path):
    """launch/ur5e_loop.launch.yaml end to end, found the ros2 launch way (PACKAGE FILE): plant,
    relaying generator, controller, recorder."""
    from robot_dynamics.bag.reader import open_bag
    from robot_dynamics.ros.serialization import decoded
    bag = tmp_path / 'loop_bag'
    out = subprocess.run([executable('robot-dynamics'), 'launch', 'robot_dynamics', 'ur5e_loop.launch.yaml',
                          '--duration', '10', f'bag:={bag}', '--log-dir', str(tmp_path / 'logs')],
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stdout + out.stderr
    with open_bag(bag) as b:
        counts = {t.name: t.message_count for t in b.topics.values()}
        assert b.closed
        published = Counter(m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                            for _, m in decoded(b, ['/joint_states']))
        answered = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                    for _, m in decoded(b, ['/controller_state'])]
    states = set(published)
    for topic in ('/joint_states', '/setpoint', '/effort_commands', '/controller_state'):
        assert counts.get(topic, 0) > 100, counts
    assert counts['/trajectory'] == 1
    # one answer per state published, in order, each naming a state the plant published at its
    # 1 ms step. The lock-step plant publishes a state again when no answer comes in time: that
    # state is answered as often as it was published. The recorder may join a few states late
    # (it may then hold one copy of the first state, published again while the loop closed, and
    # both answers) and, under load, lose a few: its summary counts them
    assert answered == sorted(answered)
    first = answered[0]
    extra = [(s, n, published[s]) for s, n in Counter(answered).items()
             if n > max(published[s], 1) and s != first]
    assert not extra, extra
    assert all(s % 1_000_000 == 0 for s in answered)
    assert len(set(answered) & states) >= 0.9 * len(answered)
