"""`robot-dynamics launch`: real processes started from a YAML file, their output prefixed,
stopped as groups on a signal, a death or the end of `duration`, DDS isolation on or off."""
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml
from sensor_msgs.msg import JointState

from robot_dynamics import launcher
from robot_dynamics.paths import dds_profile, share_dir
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
print('ignoring SIGINT', flush=True)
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
        self.proc = subprocess.Popen([executable('robot-dynamics'), 'launch', str(self.file), *args],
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


def test_nodes_run_with_their_parameters_remaps_and_prefixed_output(run_launcher, probe, tmp_path):
    spec = {'arguments': {'rate': 10.0},
            'nodes': [{'name': 'gen', 'executable': 'setpoint_generator', 'namespace': '/arm',
                       'parameters': {'joints': ['a', 'b'], 'trajectory_type': 'sine', 'amplitude': [0.1],
                                      'frequency': [0.5], 'duration': 10.0, 'rate_hz': '$(var rate)'},
                       'remaps': {'setpoint': 'moved'}},
                      {'name': 'talker', 'command': ['python', '$(dirname)/talker.py', 'hello']}]}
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
    spec = {'duration': 120.0,
            'nodes': [{'name': 'talker', 'command': ['python', '$(dirname)/talker.py']},
                      {'name': 'dier', 'command': ['python', '$(dirname)/dier.py']}]}
    run = run_launcher(spec, scripts={'talker.py': TALKER, 'dier.py': DIER})
    assert run.wait(90) == 1, run.output()
    out = run.output()
    assert 'dier died (exited with status 3)' in out
    assert 'FAILED dier: exited with status 3' in out and 'exit status 1: dier' in out
    assert 'talker stopping' in out
    assert not any(alive(p) for p in run.pids().values())


def test_sigterm_stops_every_process_group_grandchildren_included(run_launcher):
    spec = {'nodes': [{'name': 'spawner', 'command': ['python', '$(dirname)/spawner.py']},
                      {'name': 'talker', 'command': ['python', '$(dirname)/talker.py']}]}
    run = run_launcher(spec, scripts={'spawner.py': SPAWNER, 'talker.py': TALKER})
    assert run.wait_for('talker up') and run.wait_for('grandchild '), run.output()
    grandchild = int(re.search(r'grandchild (\d+)', run.output()).group(1))
    assert alive(grandchild)
    run.proc.send_signal(signal.SIGTERM)
    assert run.wait(60) == 0, run.output()
    assert wait_for(lambda: not alive(grandchild), 10)
    assert not any(alive(p) for p in run.pids().values())


def test_duration_ends_the_launch_and_a_node_that_ignores_sigint_is_killed_and_reported(run_launcher):
    spec = {'duration': 3.0, 'stop_timeout': 1.0,
            'nodes': [{'name': 'stubborn', 'command': ['python', '$(dirname)/stubborn.py']}]}
    run = run_launcher(spec, scripts={'stubborn.py': STUBBORN})
    assert run.wait(90) == 1, run.output()
    out = run.output()
    assert 'duration 3 s reached' in out
    assert 'stubborn did not stop within 1 s of SIGINT: SIGKILL' in out
    assert not alive(run.pids()['stubborn'])


def test_a_required_node_that_exits_ends_the_launch_cleanly(run_launcher, tmp_path):
    spec = {'nodes': [{'name': 'talker', 'command': ['python', '$(dirname)/talker.py']},
                      {'name': 'once', 'command': ['python', '-c', 'print("done")'], 'required': True}]}
    run = run_launcher(spec, scripts={'talker.py': TALKER})
    assert run.wait(90) == 0, run.output()
    assert 'once (required) exited' in run.output()


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ISOLATION_VARS + ('ROS_DOMAIN_ID',)}
    env.update(extra)
    return env


def _printed(out):
    return dict(re.findall(r'^\[show\] +(\w+)=(.*)$', out, re.M))


def test_dds_stays_on_loopback_with_a_private_domain_by_default(run_launcher):
    spec = {'environment': {'MY_VAR': 'from-file'},
            'nodes': [{'name': 'show', 'command': ['python', '$(dirname)/env.py'], 'required': True}]}
    run = run_launcher(spec, env=_clean_env(ROS_DOMAIN_ID='0'), scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert Path(seen['FASTDDS_DEFAULT_PROFILES_FILE']) == dds_profile()
    assert 1 <= int(seen['ROS_DOMAIN_ID']) <= 101            # never the default 0
    assert seen['MY_VAR'] == 'from-file'


def test_isolation_can_be_turned_off_for_a_multi_machine_setup(run_launcher):
    spec = {'nodes': [{'name': 'show', 'command': ['python', '$(dirname)/env.py'], 'required': True}]}
    run = run_launcher(spec, '--no-localhost', '--no-private-domain', env=_clean_env(ROS_DOMAIN_ID='7'),
                       scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_DOMAIN_ID'] == '7'
    assert seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == '<unset>'
    assert seen['FASTDDS_DEFAULT_PROFILES_FILE'] == '<unset>'
    assert 'DDS as the environment configures it' in run.output()
    # and the same from the file itself
    spec.update(localhost=False, private_domain=False)
    run = run_launcher(spec, env=_clean_env(ROS_DOMAIN_ID='9'), scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    assert _printed(run.output())['ROS_DOMAIN_ID'] == '9'
    # loopback kept, the environment's domain used
    run = run_launcher(spec | {'localhost': True}, env=_clean_env(ROS_DOMAIN_ID='11'),
                       scripts={'env.py': ENV_PRINTER})
    assert run.wait(90) == 0, run.output()
    seen = _printed(run.output())
    assert seen['ROS_DOMAIN_ID'] == '11' and seen['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


# --- the file: parsed in this process -----------------------------------------------------------

def test_substitutions(tmp_path, monkeypatch):
    monkeypatch.setenv('RD_TEST_VALUE', 'abc')
    data = {'arguments': {'dt': 0.001, 'model': 'ur5e'},
            'nodes': [{'name': 'n', 'executable': 'setpoint_generator',
                       'parameters': {'dt': '$(var dt)', 'model': '$(var model)', 'label': 'm=$(var model)',
                                      'env': '$(env RD_TEST_VALUE)', 'fallback': '$(env RD_NOT_SET_ANYWHERE x)',
                                      'file': '$(dirname)/t.yaml',
                                      'share': '$(find-pkg-share robot_dynamics)/config'}}]}
    spec = launcher.parse_launch(data, dirname=tmp_path, arguments={'dt': 0.002})
    p = spec.nodes[0].parameters
    assert p['dt'] == 0.002 and isinstance(p['dt'], float)
    assert p['model'] == 'ur5e' and p['label'] == 'm=ur5e'
    assert p['env'] == 'abc' and p['fallback'] == 'x'
    assert p['file'] == f'{tmp_path}/t.yaml'
    assert p['share'] == f'{share_dir()}/config'
    argv = spec.nodes[0].argv(tmp_path)
    assert argv[0] == executable('setpoint_generator') and argv[1:4] == ['--ros-args', '-r', '__node:=n']
    written = yaml.safe_load(Path(argv[argv.index('--params-file') + 1]).read_text())
    assert written['/**']['ros__parameters']['dt'] == 0.002


@pytest.mark.parametrize('data, match', [
    ({'nodes': []}, 'non-empty list'),
    ({'nodes': [{'name': 'a', 'executable': 'no_such_exe_anywhere'}]}, "executable 'no_such_exe_anywhere' not found"),
    ({'nodes': [{'name': 'a', 'executable': 'setpoint_generator', 'colour': 1}]}, r"unknown keys \['colour'\]"),
    ({'nodes': [{'name': 'a', 'executable': 'setpoint_generator'},
                {'name': 'a', 'executable': 'setpoint_generator'}]}, 'used twice'),
    ({'nodes': [{'name': '1a', 'executable': 'setpoint_generator'}]}, 'must be a ROS node name'),
    ({'nodes': [{'name': 'a'}]}, 'exactly one of `executable`'),
    ({'nodes': [{'name': 'a', 'executable': 'setpoint_generator', 'parameters': {'x': '$(var y)'}}]},
     r'\$\(var y\) is not defined'),
    ({'nodes': [{'name': 'a', 'command': ['true'], 'parameters': {'x': 1}}]}, 'need ros_args: true'),
    ({'duration': -1, 'nodes': [{'name': 'a', 'command': ['true']}]}, 'duration must be'),
    ({'nodes': [{'name': 'a', 'command': ['true'], 'parameters_file': 'nope.yaml'}]}, "parameters_file 'nope.yaml' not found"),
    ({'nodes': [{'name': 'a', 'command': ['echo', '$(shout x)']}]}, r'unknown substitution \$\(shout x\)'),
])
def test_bad_launch_files_are_refused_with_a_reason(tmp_path, data, match):
    with pytest.raises(launcher.LaunchError, match=match):
        launcher.parse_launch(data, source='bad.yaml', dirname=tmp_path)


def test_cli_errors_exit_2_or_1_with_one_line(tmp_path, capsys):
    """Usage mistakes (the command line) exit 2, an unusable launch file 1; one line each."""
    path = tmp_path / 'l.yaml'
    path.write_text(yaml.safe_dump({'arguments': {'a': 1}, 'nodes': [{'name': 'x', 'command': ['true']}]}))
    assert launcher.main([str(path), 'b:=2']) == 2
    err = capsys.readouterr().err
    assert "argument 'b' given on the command line is not declared" in err and len(err.splitlines()) == 1
    assert launcher.main([str(path), 'b=2']) == 2
    assert 'expected NAME:=VALUE' in capsys.readouterr().err
    assert launcher.main([str(tmp_path / 'missing.yaml')]) == 1
    err = capsys.readouterr().err
    assert 'cannot read the launch file' in err and len(err.splitlines()) == 1


def test_print_shows_the_command_lines_and_the_environment(tmp_path, capsys):
    path = tmp_path / 'l.yaml'
    path.write_text(yaml.safe_dump({'arguments': {'rate': 1.0},
                                    'nodes': [{'name': 'gen', 'executable': 'setpoint_generator',
                                               'parameters': {'rate_hz': '$(var rate)'}, 'remaps': {'setpoint': 'x'}}]}))
    # NAME:=VALUE may come after the options too
    assert launcher.main([str(path), '--print', '--domain-id', '42', 'rate:=7.5']) == 0
    out = capsys.readouterr().out
    assert 'gen: ' in out and '-r __node:=gen' in out and '-r setpoint:=x' in out
    assert 'ROS_DOMAIN_ID=42' in out and 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in out
    params_file = re.search(r'--params-file (\S+)', out).group(1)
    assert yaml.safe_load(Path(params_file).read_text())['/**']['ros__parameters'] == {'rate_hz': 7.5}


def test_shipped_launch_files_parse():
    files = sorted((share_dir() / 'config' / 'launch').glob('*.yaml'))
    assert files, 'config/launch/*.yaml missing'
    for f in files:
        spec = launcher.load_launch_file(f)
        assert spec.nodes


def test_help():
    out = subprocess.run([sys.executable, '-m', 'robot_dynamics.cli.main', 'launch', '--help'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and '--no-localhost' in out.stdout and '--no-private-domain' in out.stdout


def test_the_shipped_ur5e_loop_runs_and_records(tmp_path):
    """config/launch/ur5e_loop.yaml end to end: plant, relaying generator, controller, recorder."""
    from robot_dynamics.bag.reader import open_bag
    bag = tmp_path / 'loop_bag'
    out = subprocess.run([executable('robot-dynamics'), 'launch', str(share_dir() / 'config' / 'launch' / 'ur5e_loop.yaml'),
                          '--duration', '10', f'bag:={bag}'], capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stdout + out.stderr
    with open_bag(bag) as b:
        counts = {t.name: t.message_count for t in b.topics.values()}
        assert b.closed
        states = {m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                  for _, m in b.decoded(['/joint_states'])}
        answered = [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                    for _, m in b.decoded(['/controller_state'])]
    for topic in ('/joint_states', '/setpoint', '/effort_commands', '/controller_state'):
        assert counts.get(topic, 0) > 100, counts
    assert counts['/trajectory'] == 1
    # one answer per state, each naming a state the plant published at its 1 ms step (the recorder
    # may join a few states late and, under load, lose a few: its summary counts them)
    assert answered == sorted(set(answered))
    assert all(s % 1_000_000 == 0 for s in answered)
    assert len(set(answered) & states) >= 0.9 * len(answered)
