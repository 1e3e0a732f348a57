"""Message definitions and type hashes, found the way rosbag2 finds them.

A bag stores, for every message type, the *complete* ``ros2msg`` definition (rosbag2's
``LocalMessageDefinitionSource``): the type's own ``.msg`` text first, then every type it uses,
depth first, each introduced by a line of 80 ``=`` and a line ``MSG: pkg/Type``; a dependency
appears once, in the order of a sorted set of the names as written in the ``.msg`` files
(``std_msgs/Header``, or ``pkg/Type`` for a type of the same package written without its
package). The files are looked up in the ament index: ``<prefix>/share/<pkg>/msg/<Type>.msg``,
and the type hash ``RIHS01_<sha256 hex>`` in ``<Type>.json`` beside it, for every prefix on
``$AMENT_PREFIX_PATH``, then this Python's prefix (the PyPI ROS wheels install the venv as an
ament prefix). No rclpy here.
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from robot_dynamics.bag.errors import UnknownMessageType

DELIMITER = '=' * 80
PRIMITIVE_TYPES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
                             'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# rosbag2's MSG_FIELD_TYPE_REGEX: the type at the start of a line ("foo_msgs/Bar" in "foo_msgs/Bar[] bar")
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_2 = re.compile(rf'^({_NAME})/({_NAME})$')
_TYPE_3 = re.compile(rf'^({_NAME})/({_NAME})/({_NAME})$')
HASH_PATTERN = re.compile(r'^RIHS01_[0-9a-f]{64}$')


def split_type(type_name: str):
    """``'sensor_msgs/msg/JointState'`` or ``'sensor_msgs/JointState'`` -> ``('sensor_msgs', 'msg',
    'JointState')``. Raises UnknownMessageType for anything else."""
    m = _TYPE_3.match(type_name or '')
    if m:
        return m.group(1), m.group(2), m.group(3)
    m = _TYPE_2.match(type_name or '')
    if m:
        return m.group(1), 'msg', m.group(2)
    raise UnknownMessageType(f'not a ROS message type name: {type_name!r} (expected pkg/msg/Type)')


def normalize_type(type_name: str) -> str:
    """The full ``pkg/msg/Type`` form of a type name."""
    return '/'.join(split_type(type_name))


def ament_prefixes() -> list:
    """Install prefixes searched for interface files: ``$AMENT_PREFIX_PATH``, then ``sys.prefix``
    and ``$VIRTUAL_ENV`` (duplicates removed, order kept)."""
    found = []
    for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) + [sys.prefix,
                                                                          os.environ.get('VIRTUAL_ENV', '')]:
        if p and Path(p) not in found:
            found.append(Path(p))
    return found


@functools.lru_cache(maxsize=None)
def share_dir(package: str) -> Path:
    """``<prefix>/share/<package>`` of the first prefix that has the package in its ament index
    (or at least the folder)."""
    candidates = ament_prefixes()
    for prefix in candidates:
        if (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).exists():
            return prefix / 'share' / package
    for prefix in candidates:
        if (prefix / 'share' / package).is_dir():
            return prefix / 'share' / package
    raise UnknownMessageType(f'package {package!r} is not installed in any ament prefix '
                             f'({", ".join(str(p) for p in candidates)}); source its workspace or set '
                             f'AMENT_PREFIX_PATH')


def interface_file(type_name: str, extension: str = '.msg') -> Path:
    """The interface file of a type, e.g. ``.../share/sensor_msgs/msg/JointState.msg``."""
    pkg, ns, name = split_type(type_name)
    path = share_dir(pkg) / ns / f'{name}{extension}'
    if not path.is_file():
        raise UnknownMessageType(f'{type_name}: no {path}')
    return path


def msg_dependencies(text: str, package: str) -> list:
    """The non-primitive field types a ``.msg`` text uses, as rosbag2 collects them (a sorted
    set of the names as written; a name without a package gets ``package/``)."""
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of a type, byte for byte as rosbag2 writes it."""
    seen = set()

    def text_of(name, depth):
        if depth <= 0:
            raise UnknownMessageType(f'{type_name}: message definitions nest too deep (cycle?)')
        text = interface_file(name).read_text(encoding='utf-8')
        pkg = split_type(name)[0]
        out = text
        for dep in msg_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + DELIMITER + '\nMSG: ' + dep + '\n' + text_of(dep, depth - 1)
        return out

    return text_of(normalize_type(type_name), 50)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The type description hash ``RIHS01_<hex>`` of a type, from its ``.json`` description."""
    full = normalize_type(type_name)
    path = interface_file(full, '.json')
    try:
        entries = json.loads(path.read_text(encoding='utf-8'))['type_hashes']
    except (ValueError, KeyError) as exc:
        raise UnknownMessageType(f'{path}: no type_hashes list ({exc})') from exc
    for entry in entries:
        if entry.get('type_name') == full:
            return entry['hash_string']
    raise UnknownMessageType(f'{path}: no hash for {full}')


def type_name_of(msg_or_class) -> str:
    """``pkg/msg/Type`` of a message instance or class (from its module path)."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    parts = cls.__module__.split('.')
    return f'{parts[0]}/{parts[1]}/{cls.__name__}'
