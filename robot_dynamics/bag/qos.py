"""QoS profiles as rosbag2 (metadata version 9) writes them, without importing rclpy.

A bag records, per topic, the QoS profiles its publishers *offered* (one entry per publisher),
as a YAML list of mappings with string enums and ``{sec, nsec}`` durations::

    - history: unknown          # DDS does not tell a subscriber the publisher's history
      depth: 0
      reliability: reliable
      durability: volatile
      deadline: {sec: 9223372036, nsec: 854775807}      # infinite
      lifespan: {sec: 9223372036, nsec: 854775807}
      liveliness: automatic
      liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
      avoid_ros_namespace_conventions: false

In ``metadata.yaml`` that list is a YAML node; in the MCAP channel metadata
(``offered_qos_profiles``) it is the same list dumped to a string.
"""
from __future__ import annotations

import yaml

from robot_dynamics.yaml_io import load_yaml_text

# enum values of rmw (and rclpy's QoS policy enums) -> rmw_qos_*_policy_to_str names
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic', 4: 'unknown',
              5: 'best_available'}
POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY, 'liveliness': LIVELINESS}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
        'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
INFINITE_NS = 2**63 - 1          # RMW_DURATION_INFINITE
INFINITE = {'sec': INFINITE_NS // 10**9, 'nsec': INFINITE_NS % 10**9}


def _enum_value(x) -> int:
    return int(getattr(x, 'value', x))


def _duration(d) -> dict:
    if d is None:
        return dict(INFINITE)
    if isinstance(d, dict):
        return {'sec': int(d['sec']), 'nsec': int(d['nsec'])}
    ns = int(getattr(d, 'nanoseconds', d))
    if ns <= 0 or ns >= INFINITE_NS:      # rmw: 0 = "unspecified" (default), shown as infinite by Fast DDS
        return dict(INFINITE) if ns != 0 else {'sec': 0, 'nsec': 0}
    return {'sec': ns // 10**9, 'nsec': ns % 10**9}


def profile_dict(profile) -> dict:
    """A QoS profile (an rclpy ``QoSProfile`` or a mapping) as a rosbag2 v9 mapping."""
    if isinstance(profile, dict):
        out = {}
        for key in KEYS:
            if key not in profile:
                raise ValueError(f'QoS profile {profile!r} lacks {key!r}')
            value = profile[key]
            if key in POLICIES and not isinstance(value, str):
                value = POLICIES[key].get(int(value), 'unknown')
            elif key in DURATIONS:
                value = _duration(value)
            out[key] = value
        out['depth'] = int(out['depth'])
        out['avoid_ros_namespace_conventions'] = bool(out['avoid_ros_namespace_conventions'])
        return out
    return {
        'history': HISTORY.get(_enum_value(profile.history), 'unknown'),
        'depth': int(profile.depth),
        'reliability': RELIABILITY.get(_enum_value(profile.reliability), 'unknown'),
        'durability': DURABILITY.get(_enum_value(profile.durability), 'unknown'),
        'deadline': _duration(profile.deadline),
        'lifespan': _duration(profile.lifespan),
        'liveliness': LIVELINESS.get(_enum_value(profile.liveliness), 'unknown'),
        'liveliness_lease_duration': _duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def dump_profiles(profiles) -> str:
    """The channel-metadata string: the YAML list of offered profiles (``[]`` for none)."""
    items = [profile_dict(p) for p in profiles]
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False)


def parse_profiles(text_or_list) -> list:
    """Parse ``offered_qos_profiles`` (a YAML string or an already loaded list) into v9 mappings.
    Raises ValueError saying what is wrong."""
    if text_or_list in ('', None):
        return []
    items = (load_yaml_text(text_or_list, 'offered_qos_profiles') if isinstance(text_or_list, str)
             else text_or_list)
    if not isinstance(items, list):
        raise ValueError(f'offered_qos_profiles must be a YAML list, got {type(items).__name__}')
    out = []
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise ValueError(f'offered_qos_profiles[{i}] must be a mapping, got {item!r}')
        missing = [k for k in KEYS if k not in item]
        if missing:
            raise ValueError(f'offered_qos_profiles[{i}] lacks {", ".join(missing)}')
        for key, names in POLICIES.items():
            value = item[key]
            if isinstance(value, str) and value not in names.values():
                raise ValueError(f'offered_qos_profiles[{i}].{key}: unknown value {value!r} '
                                 f'(one of {", ".join(names.values())})')
        for key in DURATIONS:
            d = item[key]
            if not (isinstance(d, dict) and 'sec' in d and 'nsec' in d):
                raise ValueError(f'offered_qos_profiles[{i}].{key} must be {{sec, nsec}}, got {d!r}')
        out.append(profile_dict(item))
    return out


def adapted_request(profiles) -> dict:
    """What a recorder or player should use towards these offers (rosbag2's rule): reliable only
    if every offer is reliable, transient_local only if every offer is; otherwise the weaker one."""
    items = [profile_dict(p) for p in profiles]
    reliable = all(p['reliability'] == 'reliable' for p in items)     # no offers: reliable
    transient = bool(items) and all(p['durability'] == 'transient_local' for p in items)
    return {'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if transient else 'volatile'}
