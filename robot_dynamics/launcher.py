"""``robot-dynamics launch FILE.yaml``: start a set of nodes as separate processes.

Each node runs as its own process in its own session (so it is signalled as a group, children
included), with its parameters (written to a ROS parameters file), remaps and namespace. Every
line it prints is echoed with a ``[name]`` prefix. Ctrl-C / SIGTERM, or the end of ``duration``,
stops them all (SIGINT to each group, SIGKILL after ``stop_timeout``). The exit status is 1 if any
node died (exited non-zero, or did not stop when asked), else 0. No ROS import here: this is the
lightweight replacement for ``ros2 launch`` that the PyPI wheels lack; ``launch/*.launch.py``
holds the same launches for a full ROS install.

By default every node keeps DDS on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the
shipped Fast DDS profile) with a private, random ``ROS_DOMAIN_ID``
(:func:`robot_dynamics.ros_env.localhost_environment`). For a real multi-machine setup turn either
off: ``--no-localhost`` (DDS as the environment configures it) and ``--no-private-domain`` (the
environment's ``ROS_DOMAIN_ID``, ROS's default 0 if unset) or ``--domain-id N``; or in the file,
``localhost: false`` / ``private_domain: false``.

The launch file (YAML)::

    arguments: {model: ur5e}          # defaults of $(var NAME); override with NAME:=VALUE
    duration: 30.0                    # optional, s of wall time, then stop everything
    stop_timeout: 10.0                # s to wait after SIGINT before SIGKILL
    localhost: true                   # keep DDS on loopback (default)
    private_domain: true              # a random ROS_DOMAIN_ID (default)
    environment: {MY_VAR: value}      # added to every node's environment
    nodes:
      - name: plant                   # output prefix and ROS node name (-r __node:=plant)
        executable: simulated_plant   # a console script (next to this Python, or on PATH) ...
        # command: [python3, my_node.py, --flag]   # ... or any command line
        parameters: {model: $(var model), mode: lockstep, dt: 0.001}
        parameters_file: $(dirname)/plant.yaml     # optional, a ROS 2 parameters file
        remaps: {effort_commands: /arm/effort}
        namespace: /arm
        args: []                      # extra arguments before --ros-args
        required: false               # true: when it exits (even cleanly), stop the others
        ros_args: true                # append --ros-args (default: true for executable, false for command)

Substitutions in any string: ``$(var NAME)``, ``$(env NAME)`` / ``$(env NAME default)``,
``$(dirname)`` (the launch file's folder), ``$(find-pkg-share robot_dynamics)``. A string that is a
single substitution takes the value's type (``dt:=0.002`` stays a float). Doubles need a decimal
point (``1.0``, not ``1``): ROS refuses an integer for a double parameter.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from robot_dynamics.cli.errors import ArgumentParser, runtime_error, usage_error
from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.ros_env import localhost_environment
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file, load_yaml_text

_NODE_KEYS = {'name', 'executable', 'command', 'parameters', 'parameters_file', 'remaps', 'namespace',
              'args', 'required', 'ros_args', 'environment'}
_TOP_KEYS = {'arguments', 'duration', 'stop_timeout', 'localhost', 'private_domain', 'environment',
             'nodes', 'description'}
_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_SUBST_RE = re.compile(r'\$\(([^()]*)\)')
# exit codes that mean "stopped by the signal we sent" (negative: killed by it; 128+n: shell style)
_CLEAN_STOP = {0, -signal.SIGINT, -signal.SIGTERM, 128 + signal.SIGINT, 128 + signal.SIGTERM}


class LaunchError(RobotDynamicsError, ValueError):
    """A launch file that cannot be run: the message names the file, the node and the field."""


@dataclass
class NodeSpec:
    """One process to start."""

    name: str
    command: list                     # argv before the ROS arguments
    parameters: dict = field(default_factory=dict)
    parameters_files: list = field(default_factory=list)
    remaps: dict = field(default_factory=dict)
    namespace: str = ''
    required: bool = False
    ros_args: bool = True
    environment: dict = field(default_factory=dict)

    def argv(self, params_dir) -> list:
        """The full command line; the parameters go to a file in ``params_dir``."""
        cmd = list(self.command)
        if not self.ros_args:
            return cmd
        cmd += ['--ros-args', '-r', f'__node:={self.name}']
        if self.namespace:
            cmd += ['-r', f'__ns:={self.namespace}']
        for path in self.parameters_files:
            cmd += ['--params-file', str(path)]
        if self.parameters:
            path = Path(params_dir) / f'{self.name}.params.yaml'
            path.write_text(yaml.safe_dump({'/**': {'ros__parameters': self.parameters}}, sort_keys=False))
            cmd += ['--params-file', str(path)]
        for src, dst in self.remaps.items():
            cmd += ['-r', f'{src}:={dst}']
        return cmd


@dataclass
class LaunchSpec:
    nodes: list
    duration: float | None = None
    stop_timeout: float = 10.0
    localhost: bool = True
    private_domain: bool = True
    environment: dict = field(default_factory=dict)
    source: str = '<launch>'


# --- the file -------------------------------------------------------------------------------

def _substitute(value, variables, dirname, where):
    """Apply $(...) substitutions to every string inside ``value``."""
    if isinstance(value, dict):
        return {k: _substitute(v, variables, dirname, f'{where}.{k}') for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, variables, dirname, f'{where}[{i}]') for i, v in enumerate(value)]
    if not isinstance(value, str) or '$(' not in value:
        return value

    def one(expr):
        parts = expr.split()
        if not parts:
            raise LaunchError(f'{where}: empty substitution $()')
        kind, args = parts[0], parts[1:]
        if kind == 'var' and len(args) == 1:
            if args[0] not in variables:
                raise LaunchError(f'{where}: $(var {args[0]}) is not defined; add it under `arguments:` '
                                  f'or pass {args[0]}:=VALUE (defined: {", ".join(sorted(variables)) or "none"})')
            return variables[args[0]]
        if kind == 'env' and len(args) in (1, 2):
            if args[0] in os.environ:
                return os.environ[args[0]]
            if len(args) == 2:
                return args[1]
            raise LaunchError(f'{where}: environment variable {args[0]} is not set (use $(env {args[0]} DEFAULT))')
        if kind == 'dirname' and not args:
            return str(dirname)
        if kind == 'find-pkg-share' and args == ['robot_dynamics']:
            from robot_dynamics.paths import share_dir
            return str(share_dir())
        raise LaunchError(f'{where}: unknown substitution $({expr}) (known: $(var NAME), $(env NAME [DEFAULT]), '
                          f'$(dirname), $(find-pkg-share robot_dynamics))')

    whole = _SUBST_RE.fullmatch(value)
    if whole:
        return one(whole.group(1))        # keeps the value's type
    return _SUBST_RE.sub(lambda m: str(one(m.group(1))), value)


def _resolve_executable(name, where):
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if found:
        return found
    raise LaunchError(f'{where}: executable {name!r} not found next to {sys.executable} nor on PATH '
                      f'(robot_dynamics executables: torque_controller, simulated_plant, setpoint_generator, '
                      f'mcap_recorder, bag_player; or give `command: [...]`)')


def _bool(value, where):
    if not isinstance(value, bool):
        raise LaunchError(f'{where}: must be true or false, got {value!r}')
    return value


def _mapping(value, where):
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise LaunchError(f'{where}: must be a mapping, got {value!r}')
    return value


def parse_launch(data, *, source='<launch>', dirname='.', arguments=None) -> LaunchSpec:
    """A :class:`LaunchSpec` from the launch file's mapping (format: module docstring).

    ``arguments`` ({name: value}) override the file's ``arguments:`` defaults.
    """
    if not isinstance(data, dict):
        raise LaunchError(f'{source}: a launch file must be a mapping with a `nodes:` list')
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise LaunchError(f'{source}: unknown keys {sorted(unknown)} (allowed: {", ".join(sorted(_TOP_KEYS))})')
    variables = dict(_mapping(data.get('arguments'), f'{source}: arguments'))
    for k, v in (arguments or {}).items():
        if k not in variables:
            raise LaunchError(f'{source}: argument {k!r} given on the command line is not declared under '
                              f'`arguments:` (declared: {", ".join(sorted(variables)) or "none"})')
        variables[k] = v
    data = _substitute({k: v for k, v in data.items() if k != 'arguments'}, variables, dirname, source)
    nodes_raw = data.get('nodes')
    if not isinstance(nodes_raw, list) or not nodes_raw:
        raise LaunchError(f'{source}: `nodes:` must be a non-empty list')
    nodes, names = [], set()
    for i, raw in enumerate(nodes_raw, start=1):
        where = f'{source}: node {i}'
        if not isinstance(raw, dict):
            raise LaunchError(f'{where}: must be a mapping with name and executable (or command)')
        if raw.get('name'):
            where = f'{source}: node {raw["name"]!r}'
        extra = set(raw) - _NODE_KEYS
        if extra:
            raise LaunchError(f'{where}: unknown keys {sorted(extra)} (allowed: {", ".join(sorted(_NODE_KEYS))})')
        name = raw.get('name')
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise LaunchError(f'{where}: `name` must be a ROS node name (letters, digits, _; starting '
                              f'with a letter), got {name!r}')
        if name in names:
            raise LaunchError(f'{where}: the name {name!r} is used twice')
        names.add(name)
        has_exe, has_cmd = 'executable' in raw, 'command' in raw
        if has_exe == has_cmd:
            raise LaunchError(f'{where}: give exactly one of `executable` (a console script) or `command` (a list)')
        if has_exe:
            if not isinstance(raw['executable'], str):
                raise LaunchError(f'{where}: executable must be a string, got {raw["executable"]!r}')
            command = [_resolve_executable(raw['executable'], where)]
        else:
            cmd = raw['command']
            if isinstance(cmd, str):
                cmd = cmd.split()
            if not isinstance(cmd, list) or not cmd:
                raise LaunchError(f'{where}: command must be a non-empty list, got {raw["command"]!r}')
            command = [str(c) for c in cmd]
            if command[0] in ('python', 'python3'):
                command[0] = sys.executable      # this venv's Python
        args = raw.get('args', [])
        if not isinstance(args, list):
            raise LaunchError(f'{where}: args must be a list, got {args!r}')
        command += [str(a) for a in args]
        ros_args = _bool(raw.get('ros_args', has_exe), f'{where}: ros_args')
        parameters = _mapping(raw.get('parameters'), f'{where}: parameters')
        remaps = {str(k): str(v) for k, v in _mapping(raw.get('remaps'), f'{where}: remaps').items()}
        pfiles = raw.get('parameters_file', [])
        pfiles = [pfiles] if isinstance(pfiles, str) else list(pfiles)
        resolved = []
        for p in pfiles:
            path = Path(p) if Path(p).is_absolute() else Path(dirname) / p
            if not path.is_file():
                raise LaunchError(f'{where}: parameters_file {str(p)!r} not found (looked at {path})')
            resolved.append(path)
        namespace = raw.get('namespace', '') or ''
        if (parameters or remaps or resolved or namespace) and not ros_args:
            raise LaunchError(f'{where}: parameters, remaps and namespace need ros_args: true')
        env = {str(k): str(v) for k, v in _mapping(raw.get('environment'), f'{where}: environment').items()}
        nodes.append(NodeSpec(name=name, command=command, parameters=parameters, parameters_files=resolved,
                              remaps=remaps, namespace=str(namespace),
                              required=_bool(raw.get('required', False), f'{where}: required'),
                              ros_args=ros_args, environment=env))
    duration = data.get('duration')
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float)) or duration <= 0):
        raise LaunchError(f'{source}: duration must be a number of seconds > 0, got {duration!r}')
    stop_timeout = data.get('stop_timeout', 10.0)
    if isinstance(stop_timeout, bool) or not isinstance(stop_timeout, (int, float)) or stop_timeout <= 0:
        raise LaunchError(f'{source}: stop_timeout must be a number of seconds > 0, got {stop_timeout!r}')
    return LaunchSpec(nodes=nodes, duration=None if duration is None else float(duration),
                      stop_timeout=float(stop_timeout),
                      localhost=_bool(data.get('localhost', True), f'{source}: localhost'),
                      private_domain=_bool(data.get('private_domain', True), f'{source}: private_domain'),
                      environment={str(k): str(v) for k, v in
                                   _mapping(data.get('environment'), f'{source}: environment').items()},
                      source=source)


def load_launch_file(path, arguments=None) -> LaunchSpec:
    p = Path(path)
    try:
        data = load_yaml_file(p)
    except OSError as exc:
        raise LaunchError(f'{p}: cannot read the launch file ({exc.strerror})') from None
    except YAMLInputError as exc:   # one line that starts with the file name
        raise LaunchError(str(exc)) from None
    return parse_launch(data, source=str(p), dirname=p.resolve().parent, arguments=arguments)


def launch_environment(base=None, *, localhost=True, private_domain=True, domain_id=None) -> dict:
    """The environment the nodes run in.

    localhost: DDS on loopback (:func:`robot_dynamics.ros_env.localhost_environment`);
    private_domain: a fresh random ROS_DOMAIN_ID; otherwise the base's (unset: ROS's default 0);
    domain_id: this ROS_DOMAIN_ID, whatever the other two say.
    """
    env = dict(os.environ if base is None else base)
    if domain_id is None and not private_domain:
        domain_id = int(env['ROS_DOMAIN_ID']) if env.get('ROS_DOMAIN_ID') else None
        if not localhost:
            return env
        if domain_id is None:
            domain_id = 0
    if localhost:
        return localhost_environment(env, domain_id=domain_id)
    if domain_id is None:
        from robot_dynamics.ros_env import pick_domain_id
        domain_id = pick_domain_id()
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    return env


# --- running --------------------------------------------------------------------------------

class _Echo:
    """Writes each process's lines with a padded ``[name]`` prefix, one line at a time."""

    COLOURS = ['36', '33', '35', '32', '34', '31']

    def __init__(self, stream, names, colour=None):
        self.stream = stream
        self.width = max((len(n) for n in names), default=0)
        self.lock = threading.Lock()
        self.colour = stream is not None and (colour if colour is not None else
                                              (hasattr(stream, 'isatty') and stream.isatty()))
        self.codes = {n: self.COLOURS[i % len(self.COLOURS)] for i, n in enumerate(names)}

    def line(self, name, text):
        if self.stream is None:
            return
        prefix = f'[{name}]'.ljust(self.width + 2)
        if self.colour and name in self.codes:
            prefix = f'\033[{self.codes[name]}m{prefix}\033[0m'
        with self.lock:
            self.stream.write(f'{prefix} {text}\n')
            self.stream.flush()


class Process:
    """One started node: its Popen, the thread copying its output, its fate."""

    def __init__(self, spec: NodeSpec, proc, log_path):
        self.spec = spec
        self.proc = proc
        self.log_path = log_path
        self.started = time.monotonic()
        self.ended = None
        self.returncode = None
        self.stopped_by_us = False
        self.killed = False
        self.thread = None

    @property
    def name(self):
        return self.spec.name

    @property
    def pid(self):
        return self.proc.pid

    def describe(self) -> str:
        rc = self.returncode
        if rc is None:
            return 'running'
        if self.killed:
            return f'killed (did not stop within the timeout; status {rc})'
        when = ' while stopping' if self.stopped_by_us and rc not in _CLEAN_STOP else ''
        if rc < 0:
            return f'ended by signal {signal.Signals(-rc).name}{when}'
        return f'exited with status {rc}{when}'

    @property
    def failed(self) -> bool:
        """Died on its own with a non-zero status, or did not stop cleanly when asked."""
        rc = self.returncode
        if rc is None:
            return False
        if self.killed:
            return True
        if self.stopped_by_us:
            return rc not in _CLEAN_STOP
        return rc != 0


class Launch:
    """Starts :class:`NodeSpec` processes, watches them, stops them all (process groups).

    Args:
        nodes: the NodeSpecs.
        env: the environment of every node (each adds its own ``environment``).
        output: a text stream for the prefixed output (None: only the log files).
        log_dir: where ``<name>.log`` files (raw output) and parameter files go (default: a
            temporary folder).
        stop_timeout: s between SIGINT and SIGKILL.
    """

    def __init__(self, nodes, env=None, output=sys.stdout, log_dir=None, stop_timeout=10.0, colour=None):
        self.nodes = list(nodes)
        self.env = dict(os.environ if env is None else env)
        self.log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix='rd_launch_'))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.stop_timeout = float(stop_timeout)
        self.echo = _Echo(output, [n.name for n in self.nodes] + ['launch'], colour)
        self.processes: list[Process] = []

    def say(self, text):
        self.echo.line('launch', text)

    def start(self):
        for spec in self.nodes:
            self.start_one(spec)
        return self

    def start_one(self, spec: NodeSpec) -> Process:
        argv = spec.argv(self.log_dir)
        env = dict(self.env)
        env.update(spec.environment)
        env.setdefault('PYTHONUNBUFFERED', '1')
        log_path = self.log_dir / f'{spec.name}.log'
        try:
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                    env=env, start_new_session=True)
        except OSError as exc:
            raise LaunchError(f'node {spec.name!r}: cannot start {argv[0]} ({exc.strerror})') from None
        p = Process(spec, proc, log_path)
        p.thread = threading.Thread(target=self._pump, args=(p,), daemon=True, name=f'echo-{spec.name}')
        p.thread.start()
        self.processes.append(p)
        return p

    def _pump(self, p: Process):
        with open(p.log_path, 'wb') as log:
            for raw in iter(p.proc.stdout.readline, b''):
                log.write(raw)
                log.flush()
                self.echo.line(p.name, raw.decode(errors='replace').rstrip('\n'))
        p.proc.stdout.close()

    def poll(self) -> list:
        """Processes that have ended since the last poll."""
        ended = []
        for p in self.processes:
            if p.returncode is None:
                rc = p.proc.poll()
                if rc is not None:
                    p.returncode = rc
                    p.ended = time.monotonic()
                    ended.append(p)
        return ended

    @property
    def running(self) -> list:
        return [p for p in self.processes if p.returncode is None and p.proc.poll() is None]

    def _signal(self, p: Process, sig):
        try:
            os.killpg(p.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def stop(self):
        """SIGINT to every running group, SIGKILL to what is left after ``stop_timeout``;
        wait for everything, return {name: returncode}."""
        alive = [p for p in self.processes if p.proc.poll() is None]
        for p in alive:
            p.stopped_by_us = True
            self._signal(p, signal.SIGINT)
        deadline = time.monotonic() + self.stop_timeout
        for p in alive:
            try:
                p.proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.killed = True
                self.say(f'{p.name} did not stop within {self.stop_timeout:g} s of SIGINT: SIGKILL')
                self._signal(p, signal.SIGKILL)
                p.proc.wait()
        for p in self.processes:
            # whatever the node started in its session goes too (a group outlives its leader)
            self._signal(p, signal.SIGKILL)
        self.poll()
        for p in self.processes:
            if p.thread is not None:
                p.thread.join(timeout=5.0)
        return {p.name: p.returncode for p in self.processes}

    @property
    def failures(self) -> list:
        return [p for p in self.processes if p.failed]


def run(spec: LaunchSpec, env, *, output=sys.stdout, log_dir=None, duration=None, stop_event=None,
        colour=None) -> int:
    """Start everything, wait for the end (duration, a required node ending, a death, or
    ``stop_event``), stop everything; return the exit status (0 or 1)."""
    launch = Launch(spec.nodes, env, output=output, log_dir=log_dir, stop_timeout=spec.stop_timeout,
                    colour=colour)
    duration = spec.duration if duration is None else duration
    stop_event = stop_event or threading.Event()
    launch.say(f'{len(spec.nodes)} nodes from {spec.source}; ROS_DOMAIN_ID={env.get("ROS_DOMAIN_ID", "(unset: 0)")}, '
               + ('DDS on loopback' if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
                  else 'DDS as the environment configures it')
               + (f', stopping after {duration:g} s' if duration else ', Ctrl-C to stop')
               + f'; logs in {launch.log_dir}')
    t0 = time.monotonic()
    reason = None
    try:
        launch.start()
        for p in launch.processes:
            launch.say(f'started {p.name} (pid {p.pid}): {" ".join(p.proc.args)}')
        while reason is None:
            for p in launch.poll():
                if p.returncode != 0:
                    reason = f'{p.name} died ({p.describe()}) after {p.ended - p.started:.1f} s'
                elif p.spec.required:
                    reason = f'{p.name} (required) exited'
                else:
                    launch.say(f'{p.name} exited with status 0')
            if reason:
                break
            if not launch.running:
                reason = 'every node has exited'
                break
            if duration and time.monotonic() - t0 >= duration:
                reason = f'duration {duration:g} s reached'
                break
            if stop_event.wait(0.05):
                reason = 'asked to stop'
    except LaunchError as exc:
        reason = str(exc)
        launch.say(f'error: {exc}')
    finally:
        launch.say(f'{reason}: stopping {len(launch.running)} running node(s)')
        launch.stop()
    for p in launch.processes:
        mark = 'FAILED ' if p.failed else ''
        launch.say(f'{mark}{p.name}: {p.describe()}')
    if launch.failures or len(launch.processes) < len(spec.nodes):
        launch.say(f'exit status 1: {", ".join(p.name for p in launch.failures) or "start failed"}')
        return 1
    return 0


def _parse_arguments(items):
    out = {}
    for item in items:
        if ':=' not in item:
            raise LaunchError(f'argument {item!r}: expected NAME:=VALUE')
        k, v = item.split(':=', 1)
        try:
            out[k] = load_yaml_text(v, f'argument {k}') if v != '' else ''
        except YAMLInputError:
            out[k] = v
        if out[k] is None:
            out[k] = v
    return out


def build_parser():
    parser = ArgumentParser(
        prog='robot-dynamics launch',
        description='Start the nodes of a YAML launch file as separate processes, echo their output '
                    'with a [name] prefix, stop them all on Ctrl-C/SIGTERM or after --duration. Exit '
                    'status 1 if any node died. By default DDS stays on loopback with a private '
                    'ROS_DOMAIN_ID; --no-localhost and --no-private-domain (or --domain-id) turn that '
                    'off for a multi-machine setup.',
        epilog='Launch file format: see `python -c "import robot_dynamics.launcher as l; print(l.__doc__)"` '
               'or doc/demo.md. Example: robot-dynamics launch config/launch/ur5e_loop.yaml law:=pd_gravity')
    parser.add_argument('file', help='the launch file (YAML)')
    parser.add_argument('arguments', nargs='*', metavar='NAME:=VALUE', help='override an `arguments:` default')
    parser.add_argument('--duration', type=float, help='stop everything after this many seconds (wall time)')
    parser.add_argument('--no-localhost', action='store_true',
                        help='do not restrict DDS to loopback (for nodes on several machines)')
    parser.add_argument('--no-private-domain', action='store_true',
                        help="use the environment's ROS_DOMAIN_ID (ROS default 0 if unset) instead of a random one")
    parser.add_argument('--domain-id', type=int, help='use this ROS_DOMAIN_ID (0-232; 0-101 keeps the default port mapping)')
    parser.add_argument('--log-dir', help='where <node>.log files and parameter files go (default: a temp folder)')
    parser.add_argument('--stop-timeout', type=float, help='seconds from SIGINT to SIGKILL (default: the file, else 10)')
    parser.add_argument('--print', dest='print_only', action='store_true',
                        help='print the command lines and environment, start nothing')
    return parser


def main(argv=None) -> int:
    prog = 'robot-dynamics launch'
    args = build_parser().parse_intermixed_args(sys.argv[1:] if argv is None else argv)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        return usage_error(prog, f'--domain-id must be 0..232, got {args.domain_id}')
    try:
        overrides = _parse_arguments(args.arguments)
    except LaunchError as exc:                       # the command line: a usage mistake
        return usage_error(prog, exc)
    try:
        spec = load_launch_file(args.file)           # the file alone: a runtime failure if it is unusable
    except LaunchError as exc:
        return runtime_error(prog, exc)
    if overrides:
        try:
            spec = load_launch_file(args.file, overrides)
        except LaunchError as exc:                   # it is the command line's NAME:=VALUE that breaks it
            return usage_error(prog, exc)
    if args.stop_timeout is not None:
        spec.stop_timeout = args.stop_timeout
    env_base = dict(os.environ)
    env_base.update(spec.environment)
    env = launch_environment(env_base, localhost=spec.localhost and not args.no_localhost,
                             private_domain=spec.private_domain and not args.no_private_domain,
                             domain_id=args.domain_id)
    if args.print_only:
        tmp = Path(tempfile.mkdtemp(prefix='rd_launch_print_'))
        for n in spec.nodes:
            print(f'{n.name}: {" ".join(n.argv(tmp))}')
        for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
            print(f'{k}={env.get(k, "")}')
        return 0
    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run(spec, env, duration=args.duration, stop_event=stop, log_dir=args.log_dir)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


if __name__ == '__main__':
    sys.exit(main())
