"""The one YAML loader of robot_dynamics: safe and bounded (pure, no rclpy).

Every YAML document the package reads itself — DH model files, trajectory files, launch files,
a bag's ``metadata.yaml``, the QoS and model text stored inside a bag — goes through
:func:`load_yaml_file` or :func:`load_yaml_text`. Those files may come from anywhere (a bag from
another machine, a model from the web), so the loader bounds what it accepts:

* ``max_bytes``: the size of the text (a file is read no further than that);
* ``max_aliases``: the number of ``*alias`` references;
* ``max_depth``: the nesting of sequences and mappings;
* ``max_nodes``: the number of nodes *after* expanding the aliases. An alias costs nothing to
  parse but every later walk of the data (validation, an error message, a dump) visits what it
  points to again: nine levels of nine aliases ("billion laughs") are 10^9 nodes in 1 kB.

A document over a bound, or with an alias inside its own anchor (a cycle), is refused before it is
built, with one line naming the source and the limit (:class:`YAMLInputError`, a ``ValueError``);
so is a document that is not YAML (line and column of the problem). The limits are far above
what a real file of this package needs (a rosbag2 ``metadata.yaml`` of a bag split into a
thousand files has ~20 000 nodes and no alias).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from robot_dynamics.exceptions import RobotDynamicsError


@dataclass(frozen=True)
class YAMLLimits:
    """Bounds on one YAML document (see the module docstring)."""

    max_bytes: int = 2 * 1024 * 1024
    max_aliases: int = 1000
    max_depth: int = 64
    max_nodes: int = 250_000


DEFAULT_LIMITS = YAMLLimits()


class YAMLInputError(RobotDynamicsError, ValueError):
    """A YAML document that is not YAML or exceeds a bound; the message is one line naming it."""

    def __init__(self, message, *, source='<string>', limit=None):
        self.source = str(source)
        self.limit = limit
        super().__init__(f'{self.source}: {message}')


class _Refused(yaml.YAMLError):
    def __init__(self, message, limit):
        super().__init__(message)
        self.limit = limit


if getattr(yaml, '__with_libyaml__', False):     # libyaml's parser, ~10x faster than PyYAML's
    from yaml.cyaml import CParser as _Parser

    def _init_parser(loader, stream):
        _Parser.__init__(loader, stream)
else:                                            # pragma: no cover - PyYAML without libyaml
    from yaml.parser import Parser as _PyParser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _Parser(Reader, Scanner, _PyParser):
        pass

    def _init_parser(loader, stream):
        Reader.__init__(loader, stream)
        Scanner.__init__(loader)
        _PyParser.__init__(loader)


class _BoundedSafeLoader(yaml.composer.Composer, _Parser, yaml.constructor.SafeConstructor,
                         yaml.resolver.Resolver):
    """A safe loader that counts while it composes the node graph, before any object exists.

    The composer is PyYAML's (Python, so it can count); the parser is libyaml's when present.
    """

    def __init__(self, stream, limits: YAMLLimits):
        _init_parser(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self._limits = limits
        self._depth = 0
        self._aliases = 0
        self._sizes = {}      # id(node) -> number of nodes it expands to (itself included)

    def compose_node(self, parent, index):
        lim = self._limits
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > lim.max_aliases:
                raise _Refused(f'more than {lim.max_aliases} aliases (*name references)', 'max_aliases')
            node = super().compose_node(parent, index)
            if id(node) not in self._sizes:
                raise _Refused('an alias refers to its own anchor (a recursive structure)', 'recursive alias')
            return node
        self._depth += 1
        if self._depth > lim.max_depth:
            raise _Refused(f'nested deeper than {lim.max_depth} levels', 'max_depth')
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        size = 1
        if isinstance(node, yaml.SequenceNode):
            size += sum(self._sizes[id(c)] for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            size += sum(self._sizes[id(k)] + self._sizes[id(v)] for k, v in node.value)
        if size > lim.max_nodes:
            raise _Refused(f'more than {lim.max_nodes} nodes once its aliases are expanded', 'max_nodes')
        self._sizes[id(node)] = size
        return node


def _one_line(exc: yaml.YAMLError) -> str:
    """A PyYAML error as one line: the problem, where it is, and its context."""
    problem = getattr(exc, 'problem', None)
    if not problem:
        return ' '.join(str(exc).split())
    mark = getattr(exc, 'problem_mark', None)
    where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    context = getattr(exc, 'context', None)
    return f'{problem}{where}' + (f' ({context})' if context else '')


def load_yaml_text(text, source='<string>', limits: YAMLLimits = DEFAULT_LIMITS):
    """Parse one YAML document from ``text`` (str or bytes) within ``limits``.

    Raises:
        YAMLInputError: not YAML, or over a limit; one line that starts with ``source``.
    """
    size = len(text.encode('utf-8', 'surrogatepass') if isinstance(text, str) else text)
    if size > limits.max_bytes:
        raise YAMLInputError(f'refused: larger than {limits.max_bytes} bytes (max_bytes)',
                             source=source, limit='max_bytes')
    loader = _BoundedSafeLoader(text, limits)
    try:
        return loader.get_single_data()
    except _Refused as exc:
        raise YAMLInputError(f'refused: {exc}; limit {exc.limit} of robot_dynamics.yaml_io',
                             source=source, limit=exc.limit) from None
    except yaml.YAMLError as exc:
        raise YAMLInputError(f'not valid YAML: {_one_line(exc)}', source=source) from None
    except (ValueError, TypeError, RecursionError) as exc:
        # e.g. an integer of more digits than Python converts (sys.get_int_max_str_digits)
        raise YAMLInputError(f'not valid YAML: {" ".join(str(exc).split())}', source=source) from None
    finally:
        loader.dispose()


def read_bounded_text(path, limits: YAMLLimits = DEFAULT_LIMITS) -> str:
    """The text of ``path``, read no further than ``limits.max_bytes`` (a FIFO or /dev/zero too).

    Raises:
        OSError: the file cannot be read.
        YAMLInputError: larger than ``max_bytes`` or not UTF-8.
    """
    with open(path, 'rb') as f:
        data = f.read(limits.max_bytes + 1)
    if len(data) > limits.max_bytes:
        raise YAMLInputError(f'refused: larger than {limits.max_bytes} bytes (max_bytes)',
                             source=path, limit='max_bytes')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise YAMLInputError(f'not UTF-8 text (byte {exc.start})', source=path) from None


def load_yaml_file(path, limits: YAMLLimits = DEFAULT_LIMITS):
    """Parse the YAML file ``path`` within ``limits``.

    Raises:
        OSError: the file cannot be read (callers word this their way).
        YAMLInputError: not YAML, not UTF-8, or over a limit; one line naming the file.
    """
    path = Path(path)
    return load_yaml_text(read_bounded_text(path, limits), source=str(path), limits=limits)
