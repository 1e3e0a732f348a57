"""``robot-dynamics launch [PACKAGE] FILE.launch.yaml [NAME:=VALUE ...]``: start the nodes of a
ROS 2 YAML launch file as separate processes, where ``ros2 launch`` is not installed.

The file is ROS 2's own YAML launch format (the ``launch_yaml`` frontend with ``launch_ros``'s
``node``), so the same file runs with ``ros2 launch robot_dynamics FILE.launch.yaml`` on a full ROS
install. This module reads the subset the package needs, with the same rules (an unknown key or
entity is refused, as ``ros2 launch`` refuses it)::

    launch:
      - arg: {name: law, default: computed_torque, description: ...}   # NAME:=VALUE overrides
      - arg: {name: mode, default: a, choice: [{value: a}, {value: b}]}
      - let: {name: tour, value: $(find-pkg-share robot_dynamics)/config/trajectories/ur5e_tour.yaml}
      - set_env: {name: MY_VAR, value: x}          # for every process started after it
      - node:
          pkg: robot_dynamics                       # the executable: <pkg prefix>/lib/<pkg>/<exec>
          exec: simulated_plant
          name: plant                               # ROS node name (-r __node:=) and output prefix
          namespace: /arm
          param:
            - {name: dt, value: $(var dt)}          # one parameter ...
            - {from: $(dirname)/plant.yaml}         # ... or a ROS 2 parameters file
          remap:
            - {from: joint_states, to: joint_states_plant}
          args: --flag value                        # before --ros-args (shell-like split)
          ros_args: --log-level debug               # after --ros-args
          env: [{name: MY_VAR, value: y}]
          output: screen                            # accepted; output is always echoed and logged
          on_exit: shutdown                         # when it exits (even cleanly), stop the others
          if: $(var record)                         # (or unless:) true/false/1/0
      - executable: {cmd: python3 my_tool.py --x, name: tool}    # any command, no ROS arguments

Substitutions: ``$(var NAME)``, ``$(env NAME [DEFAULT])``, ``$(optenv NAME [DEFAULT])``,
``$(dirname)``, ``$(filename)``, ``$(find-pkg-share PKG)``, ``$(find-pkg-prefix PKG)``. Every
launch argument is a string (``default:`` must be quoted where YAML would read a number); a
parameter value that is a string is substituted, then read with YAML rules as ``ros2 launch``
does (``'0.001'`` is a double, ``'[400.0]'`` a double array, ``ur5e`` a string). Doubles need a
decimal point: ROS refuses an integer for a double parameter.

What the ROS format has no key for is a command-line option: ``--duration`` (wall s, then stop
everything), ``--stop-timeout`` (SIGINT, SIGTERM at half of it, SIGKILL at its end), ``--log-dir``. Each node runs in its own
session (signalled as a group, children included) with its parameters in a ROS parameters file
in the log folder; every line it prints is echoed with a ``[name]`` prefix. Ctrl-C / SIGTERM,
``--duration``, a node dying or an ``on_exit: shutdown`` node ending stops them all. The exit
status is 1 if any node died (exited non-zero, or did not stop when asked), else 0. Logs and
parameter files go to ``--log-dir``, by default a folder in ROS's log directory
(``$ROS_LOG_DIR``, ``$ROS_HOME/log`` or ``~/.ros/log``), as ``ros2 launch`` does.

DDS: an exported (or ``set_env``) ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and Fast DDS
profile (``FASTDDS_DEFAULT_PROFILES_FILE``) are used as they are; what is not set is filled in to
keep DDS on this machine: a private random ``ROS_DOMAIN_ID`` (1-101), discovery range
``LOCALHOST`` and the shipped loopback profile
(:func:`robot_dynamics.ros_env.localhost_environment`). ``--domain-id N`` sets the domain;
``--no-localhost`` and ``--no-private-domain`` leave those variables to the environment (ROS's
defaults where unset). The values used, and where each came from, are printed.
"""
from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from robot_dynamics.cli.errors import ArgumentParser, runtime_error, usage_error
from robot_dynamics.exceptions import RobotDynamicsError
from robot_dynamics.paths import PACKAGE, ExecutableNotFound, ament_prefix, dds_profile, find_executable
from robot_dynamics.ros_env import pick_domain_id
from robot_dynamics.yaml_io import YAMLInputError, load_yaml_file, load_yaml_text

_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
_SUBST_RE = re.compile(r'\$\(([^()]*)\)')
# exit codes that mean "stopped by the signal we sent" (negative: killed by it; 128+n: shell style)
_CLEAN_STOP = {0, -signal.SIGINT, -signal.SIGTERM, 128 + signal.SIGINT, 128 + signal.SIGTERM}
ENTITIES = ('arg', 'let', 'set_env', 'node', 'executable')
_CONDITION_KEYS = {'if', 'unless'}
_NODE_KEYS = {'pkg', 'exec', 'name', 'namespace', 'param', 'remap', 'args', 'ros_args', 'env', 'output',
              'on_exit'} | _CONDITION_KEYS
_EXECUTABLE_KEYS = {'cmd', 'name', 'env', 'output', 'on_exit', 'cwd'} | _CONDITION_KEYS
_OUTPUTS = ('screen', 'log', 'both')
DOMAIN = 'ROS_DOMAIN_ID'
RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
PROFILE = 'FASTDDS_DEFAULT_PROFILES_FILE'
PROFILE_OLD = 'FASTRTPS_DEFAULT_PROFILES_FILE'     # the name Fast DDS 2.x also reads


class LaunchError(RobotDynamicsError, ValueError):
    """A launch file that cannot be run: the message names the file, the entity and the field."""


class LaunchArgumentError(LaunchError):
    """The command line's launch arguments (NAME:=VALUE) do not fit the file."""


@dataclass
class NodeSpec:
    """One process to start.

    ``params`` holds the node's ``param`` entries in file order: a dict of values or the Path of a
    parameters file; later entries override earlier ones, as with ``ros2 launch``.
    """

    name: str                         # output prefix (and -r __node:= when node_name is set)
    command: list                     # argv before the ROS arguments
    params: list = field(default_factory=list)
    remaps: dict = field(default_factory=dict)
    namespace: str = ''
    required: bool = False            # on_exit: shutdown
    ros_args: bool = True             # a `node` (True) or an `executable` (False)
    environment: dict = field(default_factory=dict)
    node_name: str | None = None
    extra_ros_args: list = field(default_factory=list)
    cwd: str | None = None

    def __post_init__(self):
        if self.node_name is None and self.ros_args:
            self.node_name = self.name

    @property
    def parameters(self) -> dict:
        """The values given in the file (parameters files not read), later entries winning."""
        out = {}
        for p in self.params:
            if isinstance(p, dict):
                out.update(p)
        return out

    def params_files(self, params_dir) -> list:
        """[(path, YAML text or None for a given file)] in order: a file per values entry."""
        files, k = [], 0
        for p in self.params:
            if isinstance(p, dict):
                k += 1
                path = Path(params_dir) / f'{self.name}.params{"" if k == 1 else f"-{k}"}.yaml'
                files.append((path, yaml.safe_dump({'/**': {'ros__parameters': p}}, sort_keys=False)))
            else:
                files.append((Path(p), None))
        return files

    def argv(self, params_dir, write=True) -> list:
        """The full command line; the parameter values go to files in ``params_dir`` (written
        only when ``write``)."""
        cmd = list(self.command)
        if not self.ros_args:
            return cmd
        cmd += ['--ros-args']
        if self.node_name:
            cmd += ['-r', f'__node:={self.node_name}']
        if self.namespace:
            cmd += ['-r', f'__ns:={self.namespace}']
        for path, text in self.params_files(params_dir):
            if text is not None and write:
                path.write_text(text)
            cmd += ['--params-file', str(path)]
        for src, dst in self.remaps.items():
            cmd += ['-r', f'{src}:={dst}']
        return cmd + list(self.extra_ros_args)


@dataclass
class LaunchSpec:
    nodes: list
    environment: dict = field(default_factory=dict)     # set_env entries, in effect for every node
    arguments: dict = field(default_factory=dict)       # {name: (value, description)} of every `arg`
    source: str = '<launch>'
    stop_timeout: float = 10.0


# --- the file -------------------------------------------------------------------------------

class _Context:
    """What the entities read so far have defined: launch configurations and environment."""

    def __init__(self, source, dirname, filename, given, base_env):
        self.source = source
        self.dirname = str(dirname)
        self.filename = filename
        self.given = dict(given)              # NAME:=VALUE from the command line
        self.configs = {}                     # launch configurations ($(var NAME)), all strings
        self.env = dict(os.environ if base_env is None else base_env)
        self.set_env = {}
        self.declared = {}

    def expand(self, text, where) -> str:
        """``text`` with every ``$(...)`` replaced (the result is a string)."""
        if not isinstance(text, str):
            raise LaunchError(f'{where}: must be a string, got {text!r} (quote it in the YAML)')
        return _SUBST_RE.sub(lambda m: self._one(m.group(1), where), text)

    def _one(self, expr, where) -> str:
        try:
            parts = shlex.split(expr)
        except ValueError as exc:
            raise LaunchError(f'{where}: cannot read the substitution $({expr}) ({exc})') from None
        if not parts:
            raise LaunchError(f'{where}: empty substitution $()')
        kind, args = parts[0], parts[1:]
        if kind == 'var' and len(args) == 1:
            if args[0] not in self.configs:
                known = ', '.join(sorted(self.configs)) or 'none'
                raise LaunchError(f'{where}: $(var {args[0]}) is not defined; declare it with an `arg` (or `let`) '
                                  f'before this entity, or pass {args[0]}:=VALUE (defined: {known})')
            return self.configs[args[0]]
        if kind in ('env', 'optenv') and len(args) in (1, 2):
            if args[0] in self.env:
                return self.env[args[0]]
            if len(args) == 2:
                return args[1]
            if kind == 'optenv':
                return ''
            raise LaunchError(f'{where}: environment variable {args[0]} is not set '
                              f'(use $(env {args[0]} DEFAULT) or $(optenv {args[0]}))')
        if kind == 'dirname' and not args:
            return self.dirname
        if kind == 'filename' and not args:
            return self.filename
        if kind in ('find-pkg-share', 'find-pkg-prefix') and len(args) == 1:
            return str(_package_dir(args[0], share=kind == 'find-pkg-share', where=where))
        raise LaunchError(f'{where}: unknown substitution $({expr}) (known: $(var NAME), $(env NAME [DEFAULT]), '
                          f'$(optenv NAME [DEFAULT]), $(dirname), $(filename), $(find-pkg-share PKG), '
                          f'$(find-pkg-prefix PKG))')


def _package_dir(package, share, where) -> Path:
    """``$(find-pkg-share PKG)`` / ``$(find-pkg-prefix PKG)``: from the ament index; for this
    package also without one (a source checkout or a pip install)."""
    prefix = ament_prefix(package)
    if prefix is not None:
        return prefix / 'share' / package if share else prefix
    if package == PACKAGE:
        from robot_dynamics.paths import share_dir
        shared = share_dir()
        return shared if share else (shared.parents[1] if shared.parent.name == 'share' else Path(sys.prefix))
    raise LaunchError(f'{where}: package {package!r} is not in the ament index '
                      f'(AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "") or "unset"}); '
                      f'source its install/setup.bash')


def _typed(text):
    """A parameter value given as a string, read with YAML rules (as ``ros2 launch`` does)."""
    try:
        value = load_yaml_text(text, 'a parameter value')
    except YAMLInputError:
        return text
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, list) and all(isinstance(v, (bool, int, float, str)) for v in value):
        return value
    return text


def _param_value(raw, ctx, where):
    if isinstance(raw, str):
        return _typed(ctx.expand(raw, where))
    if isinstance(raw, (bool, int, float)):
        return raw
    if isinstance(raw, list):
        out = [_typed(ctx.expand(v, f'{where}[{i}]')) if isinstance(v, str) else v for i, v in enumerate(raw)]
        kinds = {type(v) for v in out}
        if any(k not in (bool, int, float, str) for k in kinds) or len(kinds) > 1:
            raise LaunchError(f'{where}: a list parameter must hold values of one type (all doubles, '
                              f'all integers, all strings or all booleans), got {out!r}')
        return out
    raise LaunchError(f'{where}: value must be a scalar or a list, got {raw!r}')


def _keys(body, allowed, where, entity):
    if not isinstance(body, dict):
        raise LaunchError(f'{where}: `{entity}` must be a mapping of attributes, got {body!r}')
    extra = set(body) - allowed
    if extra:
        raise LaunchError(f'{where}: unknown attribute(s) {sorted(extra)} of `{entity}` '
                          f'(allowed: {", ".join(sorted(allowed))})')


def _str_attr(body, key, ctx, where, required=False):
    if key not in body:
        if required:
            raise LaunchError(f'{where}: `{key}` is required')
        return None
    return ctx.expand(body[key], f'{where}: {key}')


def _entries(body, key, where, attrs):
    """A list-of-mappings attribute (param, remap, env, choice)."""
    items = body.get(key, [])
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise LaunchError(f'{where}: `{key}` must be a list of mappings ({", ".join(attrs)}), got {items!r}')
    return items


def _condition(body, ctx, where) -> bool:
    """The entity's ``if`` / ``unless``: True when it is to be run."""
    for key, want in (('if', True), ('unless', False)):
        if key in body:
            text = ctx.expand(body[key], f'{where}: {key}').strip().lower()
            if text not in ('true', 'false', '1', '0'):
                raise LaunchError(f'{where}: `{key}` must come out as true, false, 1 or 0, got {text!r}')
            if (text in ('true', '1')) != want:
                return False
    return True


def _env_entries(body, ctx, where) -> dict:
    out = {}
    for i, e in enumerate(_entries(body, 'env', where, ('name', 'value')), start=1):
        w = f'{where}: env {i}'
        _keys(e, {'name', 'value'}, w, 'env')
        out[_str_attr(e, 'name', ctx, w, True)] = _str_attr(e, 'value', ctx, w, True)
    return out


def _on_exit(body, ctx, where) -> bool:
    value = _str_attr(body, 'on_exit', ctx, where)
    if value not in (None, 'shutdown'):
        raise LaunchError(f'{where}: on_exit must be `shutdown` (the only value ros2 launch knows), got {value!r}')
    return value == 'shutdown'


def _output(body, ctx, where):
    value = _str_attr(body, 'output', ctx, where)
    if value is not None and value not in _OUTPUTS:
        raise LaunchError(f'{where}: output must be one of {", ".join(_OUTPUTS)}, got {value!r}')


def _node(body, ctx, where) -> NodeSpec | None:
    _keys(body, _NODE_KEYS, where, 'node')
    if not _condition(body, ctx, where):
        return None
    exe = _str_attr(body, 'exec', ctx, where, required=True)
    pkg = _str_attr(body, 'pkg', ctx, where)
    name = _str_attr(body, 'name', ctx, where)
    if name is not None and not _NAME_RE.match(name):
        raise LaunchError(f'{where}: `name` must be a ROS node name (letters, digits, _; starting with a '
                          f'letter), got {name!r}')
    where = f'{ctx.source}: node {name or exe!r}'
    try:
        command = [str(find_executable(exe, pkg))]
    except ExecutableNotFound as exc:
        raise LaunchError(f'{where}: {exc}') from None
    command += shlex.split(_str_attr(body, 'args', ctx, where) or '')
    namespace = _str_attr(body, 'namespace', ctx, where) or ''
    if namespace and not namespace.startswith('/'):
        namespace = '/' + namespace          # ros2 launch makes it absolute too
    params = []
    for i, entry in enumerate(_entries(body, 'param', where, ('name', 'value', 'from')), start=1):
        w = f'{where}: param {i}'
        if 'from' in entry:
            _keys(entry, {'from'}, w, 'param (from a file)')
            path = Path(ctx.expand(entry['from'], f'{w}: from'))
            if not path.is_file():
                raise LaunchError(f'{w}: parameters file {str(path)!r} not found (a relative path is read from '
                                  f'the current folder; $(dirname)/FILE is beside the launch file)')
            params.append(path)
        else:
            _keys(entry, {'name', 'value'}, w, 'param')
            pname = _str_attr(entry, 'name', ctx, w, required=True)
            if 'value' not in entry:
                raise LaunchError(f'{w}: param {pname!r} needs a `value` (or use `from:` for a parameters file)')
            value = _param_value(entry['value'], ctx, f'{w} ({pname}): value')
            if params and isinstance(params[-1], dict):
                params[-1][pname] = value
            else:
                params.append({pname: value})
    remaps = {}
    for i, entry in enumerate(_entries(body, 'remap', where, ('from', 'to')), start=1):
        w = f'{where}: remap {i}'
        _keys(entry, {'from', 'to'}, w, 'remap')
        remaps[_str_attr(entry, 'from', ctx, w, True)] = _str_attr(entry, 'to', ctx, w, True)
    _output(body, ctx, where)
    return NodeSpec(name=name or Path(exe).name, command=command, params=params, remaps=remaps,
                    namespace=namespace, required=_on_exit(body, ctx, where), ros_args=True,
                    environment=_env_entries(body, ctx, where), node_name=name or '',
                    extra_ros_args=shlex.split(_str_attr(body, 'ros_args', ctx, where) or ''))


def _executable(body, ctx, where) -> NodeSpec | None:
    _keys(body, _EXECUTABLE_KEYS, where, 'executable')
    if not _condition(body, ctx, where):
        return None
    command = shlex.split(_str_attr(body, 'cmd', ctx, where, required=True))
    if not command:
        raise LaunchError(f'{where}: `cmd` is empty')
    if command[0] in ('python', 'python3'):
        command[0] = sys.executable          # this environment's Python
    name = _str_attr(body, 'name', ctx, where) or Path(command[0]).name
    _output(body, ctx, where)
    return NodeSpec(name=name, command=command, required=_on_exit(body, ctx, where), ros_args=False,
                    environment=_env_entries(body, ctx, where), cwd=_str_attr(body, 'cwd', ctx, where))


def parse_launch(data, *, source='<launch>', dirname='.', filename='', arguments=None, env=None) -> LaunchSpec:
    """A :class:`LaunchSpec` from a parsed ROS 2 YAML launch file (format: module docstring).

    ``arguments`` ({name: value}, from NAME:=VALUE) set the `arg` entities; ``env`` is the
    environment ``$(env ...)`` reads (default: this process's).
    """
    if not isinstance(data, dict) or set(data) != {'launch'}:
        raise LaunchError(f'{source}: a ROS 2 YAML launch file has one root key, `launch:`, holding a list of '
                          f'entities ({", ".join(ENTITIES)}); got {sorted(data) if isinstance(data, dict) else data!r}')
    items = data['launch']
    if isinstance(items, dict) and set(items) == {'children'}:
        items = items['children']
    if not isinstance(items, list):
        raise LaunchError(f'{source}: `launch:` must be a list of entities')
    ctx = _Context(source, dirname, filename, {k: str(v) for k, v in (arguments or {}).items()}, env)
    nodes = []
    for i, item in enumerate(items, start=1):
        where = f'{source}: entity {i}'
        if not isinstance(item, dict) or len(item) != 1:
            raise LaunchError(f'{where}: each entity is a mapping with one key, its type '
                              f'({", ".join(ENTITIES)}), got {item!r}')
        (kind, body), = item.items()
        where = f'{source}: {kind} (entity {i})'
        if kind == 'arg':
            _keys(body, {'name', 'default', 'description', 'choice'}, where, 'arg')
            name = body.get('name')
            if not isinstance(name, str):
                raise LaunchError(f'{where}: `name` (a string) is required')
            if name in ctx.given:
                value = ctx.given[name]
            elif 'default' in body:
                value = ctx.expand(body['default'], f'{where}: default')
            else:
                raise LaunchArgumentError(f'{source}: launch argument {name!r} has no default and was not given: '
                                          f'pass {name}:=VALUE')
            choices = [c.get('value') for c in _entries(body, 'choice', where, ('value',))]
            if choices and value not in choices:
                error = LaunchArgumentError if name in ctx.given else LaunchError
                raise error(f'{source}: launch argument {name!r} is {value!r}, not one of {choices}')
            ctx.configs[name] = value
            ctx.declared[name] = (value, body.get('description', ''))
        elif kind == 'let':
            _keys(body, {'name', 'value'}, where, 'let')
            name = _str_attr(body, 'name', ctx, where, True)
            ctx.configs[name] = _str_attr(body, 'value', ctx, where, True)
        elif kind == 'set_env':
            _keys(body, {'name', 'value'}, where, 'set_env')
            name = _str_attr(body, 'name', ctx, where, True)
            ctx.env[name] = ctx.set_env[name] = _str_attr(body, 'value', ctx, where, True)
        elif kind in ('node', 'executable'):
            spec = (_node if kind == 'node' else _executable)(body, ctx, where)
            if spec is not None:
                # set_env applies to what comes after it; a node's own env wins
                spec.environment = {**{k: v for k, v in ctx.set_env.items()}, **spec.environment}
                nodes.append(spec)
        else:
            raise LaunchError(f'{where}: `{kind}` is not supported by robot-dynamics launch (it reads '
                              f'{", ".join(ENTITIES)}); use ros2 launch for the rest of the format')
    undeclared = sorted(set(ctx.given) - set(ctx.declared))
    if undeclared:
        raise LaunchArgumentError(f'{source}: argument(s) {", ".join(map(repr, undeclared))} given on the command line '
                          f'are not declared by an `arg` (declared: {", ".join(sorted(ctx.declared)) or "none"})')
    if not nodes:
        raise LaunchError(f'{source}: no node or executable to start')
    names = set()
    for n in nodes:
        if n.name in names:
            raise LaunchError(f'{source}: the name {n.name!r} is used twice (give each node its own `name`)')
        names.add(n.name)
    return LaunchSpec(nodes=nodes, environment=dict(ctx.set_env), arguments=ctx.declared, source=source)


def load_launch_file(path, arguments=None, env=None) -> LaunchSpec:
    p = Path(path)
    try:
        data = load_yaml_file(p)
    except OSError as exc:
        raise LaunchError(f'{p}: cannot read the launch file ({exc.strerror})') from None
    except YAMLInputError as exc:   # one line that starts with the file name
        raise LaunchError(str(exc)) from None
    return parse_launch(data, source=str(p), dirname=p.resolve().parent, filename=str(p.resolve()),
                        arguments=arguments, env=env)


def find_launch_file(package, name) -> Path:
    """``ros2 launch PACKAGE NAME``: the file under the package's share folder."""
    share = _package_dir(package, share=True, where=f'package {package!r}')
    found = [p for p in (share / 'launch' / name, share / name) if p.is_file()]
    if not found and share.is_dir():     # anywhere under share/PACKAGE, hidden folders (.venv) aside
        found = sorted(p for p in share.rglob(name)
                       if p.is_file() and not any(part.startswith('.') for part in p.relative_to(share).parts))
    if not found:
        raise LaunchError(f'no launch file {name!r} in {share} (package {package!r})')
    return found[0]


def launch_environment(base=None, *, localhost=True, private_domain=True, domain_id=None, file_env=None):
    """(env, origins): the environment the nodes run in, and where each DDS variable came from.

    An exported (in ``base``) ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE or Fast DDS profile is
    kept; ``domain_id`` sets the domain; what is unset is filled in: a random private domain
    (``private_domain``), LOCALHOST and the shipped loopback profile (``localhost``; the profile
    only where the range is LOCALHOST). ``file_env`` names the variables the launch file set.
    """
    env = dict(os.environ if base is None else base)
    file_env = file_env or {}

    def given(k):
        return 'set in the launch file' if k in file_env else 'exported'

    origins = {}
    if domain_id is not None:
        env[DOMAIN], origins[DOMAIN] = str(int(domain_id)), '--domain-id'
    elif env.get(DOMAIN):
        origins[DOMAIN] = given(DOMAIN)
    elif private_domain:
        env[DOMAIN], origins[DOMAIN] = str(pick_domain_id()), 'private, random'
    else:
        env.pop(DOMAIN, None)
        origins[DOMAIN] = 'unset: ROS default 0'
    if env.get(RANGE):
        origins[RANGE] = given(RANGE)
    elif localhost:
        env[RANGE], origins[RANGE] = 'LOCALHOST', 'launcher default'
    else:
        origins[RANGE] = 'unset'
    if env.get(PROFILE) or env.get(PROFILE_OLD):
        origins[PROFILE] = given(PROFILE if env.get(PROFILE) else PROFILE_OLD)
    elif localhost and env.get(RANGE) == 'LOCALHOST':
        env[PROFILE] = env[PROFILE_OLD] = str(dds_profile())
        origins[PROFILE] = 'launcher default: loopback only'
    else:
        origins[PROFILE] = 'unset'
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if not any(env.get(k) for k in ('HOME', 'ROS_HOME', 'ROS_LOG_DIR')):
        env['ROS_LOG_DIR'] = os.path.join(os.getcwd(), 'log')   # rclpy.init() needs one of them
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env, origins


def describe_environment(env, origins) -> str:
    """One line: each DDS variable's value and where it came from."""
    def value(k):
        if k == PROFILE:
            return env.get(PROFILE) or env.get(PROFILE_OLD, '')
        return env.get(k, '')
    return ', '.join(f'{k}={value(k) or "(unset)"} ({origins[k]})' for k in (DOMAIN, RANGE, PROFILE))


def ros_log_dir(env=None) -> Path:
    """ROS's log directory: ``$ROS_LOG_DIR``, ``$ROS_HOME/log`` or ``~/.ros/log``."""
    env = os.environ if env is None else env
    if env.get('ROS_LOG_DIR'):
        return Path(env['ROS_LOG_DIR'])
    if env.get('ROS_HOME'):
        return Path(env['ROS_HOME']) / 'log'
    return Path(env.get('HOME') or Path.home()) / '.ros' / 'log'


def default_log_dir(env=None) -> Path:
    """A fresh folder for one launch in ROS's log directory (as ``ros2 launch`` makes one)."""
    stamp = time.strftime('%Y-%m-%d-%H-%M-%S')
    return ros_log_dir(env) / f'robot_dynamics_launch_{stamp}_{os.getpid()}'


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
        log_dir: where ``<name>.log`` files (raw output) and parameter files go (default: a new
            folder in ROS's log directory, :func:`default_log_dir`).
        stop_timeout: s between SIGINT and SIGKILL.
    """

    def __init__(self, nodes, env=None, output=sys.stdout, log_dir=None, stop_timeout=10.0, colour=None):
        self.nodes = list(nodes)
        self.env = dict(os.environ if env is None else env)
        self.log_dir = Path(log_dir) if log_dir else default_log_dir(self.env)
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
                                    env=env, start_new_session=True, cwd=spec.cwd)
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
        """SIGINT to every running group, SIGTERM to what still runs after half of
        ``stop_timeout`` and SIGKILL after all of it (the order of launch_ros: SIGINT, then
        SIGTERM, then SIGKILL); wait for everything, return {name: returncode}."""
        alive = [p for p in self.processes if p.proc.poll() is None]
        for p in alive:
            p.stopped_by_us = True
            self._signal(p, signal.SIGINT)
        start = time.monotonic()
        term_at, deadline = start + self.stop_timeout / 2, start + self.stop_timeout
        for p in alive:
            try:
                p.proc.wait(max(0.0, term_at - time.monotonic()))
                continue
            except subprocess.TimeoutExpired:
                # e.g. a SIGINT that came while Python was still importing, before rclpy's handler
                self.say(f'{p.name} did not stop within {self.stop_timeout / 2:g} s of SIGINT: SIGTERM')
                self._signal(p, signal.SIGTERM)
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
        colour=None, origins=None) -> int:
    """Start everything, wait for the end (duration, a required node ending, a death, or
    ``stop_event``), stop everything; return the exit status (0 or 1)."""
    launch = Launch(spec.nodes, env, output=output, log_dir=log_dir, stop_timeout=spec.stop_timeout,
                    colour=colour)
    stop_event = stop_event or threading.Event()
    launch.say(f'{len(spec.nodes)} nodes from {spec.source}; ROS_DOMAIN_ID={env.get("ROS_DOMAIN_ID", "(unset: 0)")}, '
               + ('DDS on loopback' if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
                  else 'DDS as the environment configures it')
               + (f', stopping after {duration:g} s' if duration else ', Ctrl-C to stop')
               + f'; logs in {launch.log_dir}')
    if origins:
        launch.say(describe_environment(env, origins))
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
    """NAME:=VALUE items: {name: value string} (launch arguments are strings, as in ros2 launch)."""
    out = {}
    for item in items:
        if ':=' not in item:
            raise LaunchArgumentError(f'argument {item!r}: expected NAME:=VALUE')
        k, v = item.split(':=', 1)
        out[k] = v
    return out


def build_parser():
    parser = ArgumentParser(
        prog='robot-dynamics launch',
        description='Start the nodes of a ROS 2 YAML launch file (the format `ros2 launch` reads: arg, let, '
                    'set_env, node, executable) as separate processes, echo their output with a [name] '
                    'prefix, stop them all on Ctrl-C/SIGTERM or after --duration. Exit status 1 if any node '
                    'died. An exported ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE or '
                    'FASTDDS_DEFAULT_PROFILES_FILE is used as it is; what is unset is filled in to keep DDS on '
                    'this machine (a private ROS_DOMAIN_ID, LOCALHOST, the shipped loopback profile); '
                    '--no-localhost and --no-private-domain leave them to the environment.',
        epilog='Format: doc/demo.md, or `python -c "import robot_dynamics.apps.launcher as l; print(l.__doc__)"`. '
               'Examples: robot-dynamics launch robot_dynamics ur5e_loop.launch.yaml law:=pd_gravity; '
               'robot-dynamics launch launch/ur5e_loop.launch.yaml --duration 30')
    parser.add_argument('file', help='the launch file (a path), or PACKAGE followed by the file name')
    parser.add_argument('arguments', nargs='*', metavar='NAME:=VALUE',
                        help='set a launch argument (an `arg` of the file)')
    parser.add_argument('--duration', type=float, help='stop everything after this many seconds (wall time)')
    parser.add_argument('--no-localhost', action='store_true',
                        help='do not fill in ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the loopback Fast DDS '
                             'profile where unset (for nodes on several machines)')
    parser.add_argument('--no-private-domain', action='store_true',
                        help='do not pick a random ROS_DOMAIN_ID where unset (ROS default 0)')
    parser.add_argument('--domain-id', type=int, help='use this ROS_DOMAIN_ID (0-232; 0-101 keeps the default port mapping)')
    parser.add_argument('--log-dir', help="where <node>.log files and parameter files go (default: a new folder "
                                          "in ROS's log directory, $ROS_LOG_DIR or ~/.ros/log)")
    parser.add_argument('--stop-timeout', type=float, default=10.0,
                        help='seconds from SIGINT to SIGKILL; SIGTERM at half of it (default: 10)')
    parser.add_argument('--print', dest='print_only', action='store_true',
                        help='print the command lines, parameters and environment; start nothing, write nothing')
    return parser


def _print_spec(spec, env, origins, log_dir, stream=None):
    stream = stream or sys.stdout
    where = Path(log_dir) if log_dir else Path('<log_dir>')
    for n in spec.nodes:
        stream.write(f'{n.name}: {" ".join(n.argv(where, write=False))}\n')
        for k, v in n.environment.items():
            stream.write(f'  env {k}={v}\n')
        for path, text in n.params_files(where):
            if text is not None:
                stream.write(f'  {path}:\n' + ''.join(f'    {line}\n' for line in text.splitlines()))
    for k in (DOMAIN, RANGE, PROFILE):
        stream.write(f'{k}={env.get(k, "")}\n')
    stream.write(f'# {describe_environment(env, origins)}\n')


def main(argv=None) -> int:
    prog = 'robot-dynamics launch'
    args = build_parser().parse_intermixed_args(sys.argv[1:] if argv is None else argv)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        return usage_error(prog, f'--domain-id must be 0..232, got {args.domain_id}')
    for name in ('duration', 'stop_timeout'):
        value = getattr(args, name)
        if value is not None and not value > 0:
            return usage_error(prog, f'--{name.replace("_", "-")} must be > 0, got {value}')
    path, items = args.file, list(args.arguments)
    try:
        if items and ':=' not in items[0] and not Path(path).is_file():
            path = find_launch_file(args.file, items.pop(0))      # PACKAGE FILE, as ros2 launch
        overrides = _parse_arguments(items)
    except LaunchArgumentError as exc:               # the command line: a usage mistake
        return usage_error(prog, exc)
    except LaunchError as exc:
        return runtime_error(prog, exc)
    try:
        spec = load_launch_file(path, overrides)
    except LaunchArgumentError as exc:               # NAME:=VALUE (or one missing): the command line's
        return usage_error(prog, exc)
    except LaunchError as exc:                       # the file: a runtime failure
        return runtime_error(prog, exc)
    spec.stop_timeout = args.stop_timeout
    env_base = dict(os.environ)
    env_base.update(spec.environment)
    env, origins = launch_environment(env_base, localhost=not args.no_localhost,
                                      private_domain=not args.no_private_domain, domain_id=args.domain_id,
                                      file_env=spec.environment)
    if args.print_only:
        _print_spec(spec, env, origins, args.log_dir)
        return 0
    stop = threading.Event()

    def on_signal(signum, _frame):
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run(spec, env, duration=args.duration, stop_event=stop, log_dir=args.log_dir, origins=origins)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


if __name__ == '__main__':
    sys.exit(main())
